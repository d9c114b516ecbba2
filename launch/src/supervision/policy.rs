//! The run's restart policy, checked: when and how often a dead agent is started again (the
//! launcher's supervision, and the serving bridge, which sends it to the joining ones).

use scenario::RestartPolicy;
use std::time::Duration;

/// When and how often a dead agent is started again.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Restart {
    pub policy: RestartPolicy,
    pub max_restarts: u32,
    pub backoff: Duration,
}
