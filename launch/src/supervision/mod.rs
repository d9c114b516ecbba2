//! Supervision: the launcher's children (spawning the plant and the agents as their own OS
//! processes, reaping them, ending only the ones it started, by pid, and what they started),
//! where they run (CPU
//! placement and realtime priority), which agents hang (decided from the recorded frames alone),
//! and the restart policy with its back-off, `--kill` and `--fault` injection, and the events they
//! leave in the recording; what the children write ([`output`]).

pub mod children;
pub mod cpu_placement;
pub mod descendants;
pub(crate) mod hangs;
pub mod output;
pub mod policy;
pub(crate) mod restarts;
pub mod role;

pub use role::Role;
