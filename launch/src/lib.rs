//! The launcher: validates the scenario, spawns the plant and one agent per robot as their own OS
//! processes, owns the clock (realtime: one tick per dt on absolute deadlines; lockstep: as fast as
//! the processes allow), records every frame, and leaves a run folder that `launch report`
//! rebuilds from `run.bin` alone. Its modules by role: [`run`], [`supervision`], [`run_folder`],
//! [`viz`] (Foxglove), [`remote`] (agents on other hosts through the bridge), [`montecarlo`], [`offline`] (replay,
//! resimulation); [`cli`], the command line of the `launch` binary.

mod say;

pub mod cli;
pub mod error;
pub mod montecarlo;
pub mod offline;
pub mod remote;
pub mod report;
pub mod run;
pub mod run_folder;
pub mod supervision;
pub mod viz;

pub use error::LaunchError;
pub use run::plan::{Kill, KillArg, Plan, RunOptions};
pub use run::{RunOutcome, run, run_plan};
pub use run_folder::recording::Mode;
