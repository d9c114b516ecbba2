//! Why the bridge stopped with an error: [`Ros2Error`], at the bottom of the bridge's modules.

use std::time::Duration;

/// Why the bridge stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum Ros2Error {
    /// Bad input: a flag or an environment variable.
    #[error("{0}")]
    Usage(String),
    #[error(transparent)]
    Ipc(#[from] ipc::IpcError),
    #[error(transparent)]
    Domain(#[from] ipc::InvalidDomain),
    #[error(transparent)]
    Agent(#[from] agents::AgentError),
    #[error("DDS: {0}")]
    Dds(String),
    #[error("no run is live in domain `{domain}` (waited {waited:?} for its launcher)")]
    NoRun { domain: String, waited: Duration },
    #[error("a ROS 2 bridge is already watching domain `{domain}` ({holder}); one domain has one")]
    Duplicate { domain: String, holder: ipc::LockHolder },
    #[error(
        "no ROS 2 node came on {topic} (a cmd_vel writer and a reader of the robot's sensing) within {waited:?}; is it running, with the same ROS_DOMAIN_ID?"
    )]
    NoNode { topic: String, waited: Duration },
}

impl Ros2Error {
    /// Bad input (exit 2) rather than a failure (exit 1).
    pub fn is_usage(&self) -> bool {
        matches!(self, Self::Usage(_) | Self::Domain(_))
    }
}
