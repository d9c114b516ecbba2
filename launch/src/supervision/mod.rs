//! Supervision: the launcher's children (spawning the plant and the agents as their own OS
//! processes, reaping them, ending only the ones it started, by pid, and what they started),
//! where they run (CPU
//! placement and realtime priority), which agents hang (decided from the recorded frames alone),
//! the restart policy's terms, and what the children write ([`output`]). Applying the policy to a
//! run (`--kill`, `--fault`, restarts after the back-off) is the run's: `run::restarts`.

pub mod children;
pub mod cpu_placement;
pub mod descendants;
pub(crate) mod hangs;
pub mod output;
pub mod policy;
pub mod role;

pub use role::Role;
