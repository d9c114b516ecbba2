//! Why an agent stopped with an error: [`AgentError`], at the bottom of the agent's modules.

use ipc::{Domain, IpcError, LockHolder};
use messages::RobotId;
use std::time::Duration;

/// Why an agent stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error("no run is live in domain `{domain}` (waited {waited:?} for its launcher)")]
    NoRun { domain: Domain, waited: Duration },
    #[error("`--id {id}`: the run in domain `{domain}` has robots 1 to {count}")]
    UnknownId { id: u32, domain: Domain, count: u32 },
    #[error(
        "agent {id} is already running in domain `{domain}` ({holder}); two controllers must never drive one robot"
    )]
    Duplicate { id: RobotId, domain: Domain, holder: LockHolder },
    /// A transport other than iceoryx2 (another implementation of [`AgentBus`](crate::bus::AgentBus)) failed.
    #[error("{transport} transport: cannot {what}: {source}")]
    Bus {
        transport: &'static str,
        what: &'static str,
        #[source]
        source: std::io::Error,
    },
}
