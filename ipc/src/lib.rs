//! The iceoryx2 layer of the system: domains (one iceoryx2 prefix per run, [`domain`]), the service
//! names ([`names`]), channels ([`channel`]), the run's configuration blackboard ([`board`]), the
//! nodes of a domain and their files ([`registry`]), locks of unique roles ([`lock`]) and waits
//! ([`wait`]). The plant, the agents, the launcher and the bridge open iceoryx2 only through here.

pub mod board;
pub mod channel;
pub mod cli;
pub mod domain;
pub mod futex_event;
pub mod futex_service;
pub mod lock;
pub mod names;
pub mod registry;
mod sys;
pub mod wait;

pub use board::*;
pub use channel::*;
pub use domain::{DEFAULT_DOMAIN, Domain, InvalidDomain};
pub use futex_service::FutexIpc;
pub use lock::*;
pub use registry::*;
pub use sys::{host_name, monotonic_ns, process_alive, sleep_until_ns};
pub use wait::*;

use iceoryx2::prelude::*;
use std::time::Duration;

/// The iceoryx2 service type of the whole system: shared memory between processes, events over
/// unix datagram sockets (iceoryx2's default). `FutexIpc` is the same with futex events.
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

/// A node of this process in `domain`, named `name` (for example `agent-2`).
pub fn node(domain: &Domain, name: &str) -> Result<Node<Ipc>, IpcError> {
    let cfg = config(domain)?;
    let node_name: NodeName = name.try_into().map_err(iox(format!("use `{name}` as a node name")))?;
    NodeBuilder::new()
        .name(&node_name)
        .config(&cfg)
        .create::<Ipc>()
        .map_err(iox(format!("create node `{name}` in domain `{domain}`")))
}

pub(crate) fn service_name(name: &str) -> Result<ServiceName, IpcError> {
    name.try_into().map_err(iox(format!("use `{name}` as a service name")))
}
