//! The run's event kind at run time. iceoryx2 types every node and port by its service type, and
//! the event kind is part of the service type ([`Ipc`], socket events; [`FutexIpc`], futex
//! events). Rather than making the plant, the agents, the launcher and the benchmark generic over
//! the service type (every struct that holds a port would take a type parameter, and each binary
//! would be compiled twice and dispatched at the top), the choice stays inside this crate: a
//! node and each port hold one of two values ([`ByKind`]), and every call matches on it and runs
//! the same generic code for either type ([`each_kind!`]). One predictable branch per call on the
//! hot path, against system calls that cost microseconds; the callers see no type parameter and
//! choose the kind once, when they create their node ([`node`]) or join a run
//! (`join`).

use crate::domain::Domain;
use crate::error::{IpcError, iox};
use crate::futex_service::FutexIpc;
use crate::service::{Ipc, config};
use crate::wake::{Wake, node_waited};
use iceoryx2::node::NodeWaitFailure;
use iceoryx2::prelude::*;
pub use messages::launch_to_all::{EventKind, UnknownEventKind};
use std::time::Duration;

/// One value of an iceoryx2 type for each event kind.
#[derive(Debug)]
pub(crate) enum ByKind<S, F> {
    Socket(S),
    Futex(F),
}

impl<S, F> ByKind<S, F> {
    pub(crate) fn kind(&self) -> EventKind {
        match self {
            Self::Socket(_) => EventKind::Socket,
            Self::Futex(_) => EventKind::Futex,
        }
    }
}

/// `each_kind!(value, x => expr)`: `expr` with `x` bound to whichever kind `value` holds (the
/// same code, type-checked for each service type).
macro_rules! each_kind {
    ($value:expr, $x:pat => $body:expr) => {
        match $value {
            $crate::kind::ByKind::Socket($x) => $body,
            $crate::kind::ByKind::Futex($x) => $body,
        }
    };
}

/// `map_kind!(value, x => expr)`: as [`each_kind!`], the result wrapped in the same kind.
macro_rules! map_kind {
    ($value:expr, $x:pat => $body:expr) => {
        match $value {
            $crate::kind::ByKind::Socket($x) => $crate::kind::ByKind::Socket($body),
            $crate::kind::ByKind::Futex($x) => $crate::kind::ByKind::Futex($body),
        }
    };
}

pub(crate) use {each_kind, map_kind};

/// A node of this process, of one event kind: every service it opens has that kind.
#[derive(Debug)]
pub struct IpcNode(pub(crate) ByKind<Node<Ipc>, Node<FutexIpc>>);

impl IpcNode {
    /// The event kind of the node's services.
    pub fn kind(&self) -> EventKind {
        self.0.kind()
    }

    /// iceoryx2's `Node::wait`: sleeps `d`, or less when a signal comes
    /// ([`NodeWaitFailure::TerminationRequest`] for SIGINT and SIGTERM).
    pub fn wait(&self, d: Duration) -> Result<(), NodeWaitFailure> {
        each_kind!(&self.0, n => n.wait(d))
    }

    /// Sleeps `d` (less when a signal comes) and says whether to go on: [`Wake::Terminate`]
    /// once termination was requested, whenever it came; any other signal (SIGCONT after a pause)
    /// is [`Wake::Ready`].
    pub fn nap(&self, d: Duration) -> Wake {
        node_waited(self.wait(d))
    }

    /// The node as iceoryx2's default (socket-event) type, if it is one: for the few places that
    /// build services of their own (the benchmark's payload sweep) or need a WaitSet.
    pub fn socket(&self) -> Option<&Node<Ipc>> {
        match &self.0 {
            ByKind::Socket(n) => Some(n),
            ByKind::Futex(_) => None,
        }
    }
}

fn node_of<S: iceoryx2::service::Service>(domain: &Domain, name: &str) -> Result<Node<S>, IpcError> {
    let cfg = config(domain)?;
    let node_name: NodeName = name.try_into().map_err(iox(format!("use `{name}` as a node name")))?;
    NodeBuilder::new()
        .name(&node_name)
        .config(&cfg)
        .create::<S>()
        .map_err(iox(format!("create node `{name}` in domain `{domain}`")))
}

/// A node of this process in `domain`, named `name` (for example `agent-2`), whose services have
/// events of `kind`.
pub fn node(domain: &Domain, name: &str, kind: EventKind) -> Result<IpcNode, IpcError> {
    Ok(IpcNode(match kind {
        EventKind::Socket => ByKind::Socket(node_of(domain, name)?),
        EventKind::Futex => ByKind::Futex(node_of(domain, name)?),
    }))
}
