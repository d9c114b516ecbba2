//! The iceoryx2 layer of the system: domains (one iceoryx2 prefix per run, [`domain`]), the service
//! names ([`names`]), the run's event kind and the nodes of it ([`kind`]), channels ([`channel`]),
//! the run's configuration blackboard ([`board`]), the nodes of a domain and their files
//! ([`registry`]), locks of unique roles ([`lock`]), waits ([`wait`]) and the process's termination
//! request ([`termination`]); a realtime process's locked memory ([`realtime`]). The plant, the agents,
//! the launcher and the bridge open iceoryx2 only through here. Events are unix datagram sockets
//! (iceoryx2's default) or futex words ([`futex_event`], [`FutexIpc`]), chosen per run.
//!
//! ```
//! use ipc::Domain;
//!
//! // A run's domain is its iceoryx2 prefix: runs in two domains never see each other.
//! let d = Domain::new("lab-2").unwrap();
//! assert_eq!(d.prefix(), "iox2_lab-2.");
//! // A name that could be mistaken for a path or another domain's prefix is refused, named.
//! let e = Domain::new("../x").unwrap_err();
//! assert!(e.to_string().contains("../x"), "{e}");
//! ```

pub mod board;
pub mod channel;
pub mod cli;
pub mod domain;
pub mod futex_event;
pub mod futex_service;
pub mod kind;
pub mod lock;
pub mod names;
pub mod realtime;
pub mod registry;
mod sys;
pub mod termination;
pub mod wait;

pub use board::*;
pub use channel::*;
pub use domain::{DEFAULT_DOMAIN, Domain, InvalidDomain};
pub use futex_service::FutexIpc;
pub use kind::{EventKind, IpcNode, UnknownEventKind, join, node};
pub use lock::*;
pub use registry::*;
pub use sys::{host_name, monotonic_ns, process_alive, sleep_until_ns};
pub use termination::{catch_termination, termination_count, termination_requested, termination_signal};
pub use wait::*;

use iceoryx2::prelude::*;
use std::time::Duration;

/// The iceoryx2 service type of socket events: shared memory between processes, events over
/// unix datagram sockets (iceoryx2's default). The other kind a run may choose is [`FutexIpc`]
/// ([`EventKind`]).
pub type Ipc = ipc::Service;

/// How long the plant and an agent wait for a run to appear in their domain.
pub const JOIN_TIMEOUT: Duration = Duration::from_secs(10);

/// The blackboard key under which the run's configuration is stored.
pub const CONFIG_KEY: u32 = 0;

/// The cause of an iceoryx2 failure: iceoryx2's own error value.
pub type IoxCause = Box<dyn std::error::Error + Send + Sync + 'static>;

/// What went wrong talking to iceoryx2.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// An iceoryx2 call failed; `what` says which, `source` why.
    #[error("cannot {what}: {source}")]
    Iceoryx {
        what: String,
        #[source]
        source: IoxCause,
    },
    /// A run of no robots has no command services.
    #[error("a run needs at least one robot")]
    NoRobots,
    /// The run uses events this process cannot speak.
    #[error("the run in domain `{domain}` uses {kind} events, which this process cannot speak: {why}")]
    EventKind { domain: Domain, kind: EventKind, why: String },
    /// The run says an event kind this build does not know.
    #[error("the run in domain `{domain}`: {source}")]
    UnknownEventKind {
        domain: Domain,
        #[source]
        source: UnknownEventKind,
    },
    /// A futex listener was to be attached to a WaitSet.
    #[error("a futex-event listener has no file descriptor and cannot be attached to a WaitSet")]
    NotMultiplexable,
    /// A file of the domain (an agent lock) could not be used.
    #[error("cannot {what} {path}: {source}")]
    File {
        what: &'static str,
        path: String,
        #[source]
        source: std::io::Error,
    },
}

/// The iceoryx2 error `e` of the call described by `what` ("open service `formation/tick`").
pub fn iox<E: std::error::Error + Send + Sync + 'static>(what: impl Into<String>) -> impl FnOnce(E) -> IpcError {
    let what = what.into();
    move |e| IpcError::Iceoryx { what, source: Box::new(e) }
}

/// The iceoryx2 configuration of a domain: the default one with the domain's prefix.
pub fn config(domain: &Domain) -> Result<Config, IpcError> {
    let mut cfg = Config::default();
    cfg.global.prefix = FileName::new(domain.prefix().as_bytes()).map_err(iox("use the domain as iceoryx2 prefix"))?;
    Ok(cfg)
}

pub(crate) fn service_name(name: &str) -> Result<ServiceName, IpcError> {
    name.try_into().map_err(iox(format!("use `{name}` as a service name")))
}
