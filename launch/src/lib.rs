//! The launcher: validates the scenario, spawns the plant and one agent per robot as their own OS
//! processes, owns the clock (realtime: one tick per dt on absolute deadlines; lockstep: as fast as
//! the processes allow), records every frame, and leaves a run folder that `launch report`
//! rebuilds from `run.bin` alone.

pub mod bench;
pub mod children;
pub mod clock;
pub mod codec;
pub mod driver;
pub mod error;
pub mod files;
pub mod link;
pub mod montecarlo;
pub mod placement;
mod placement_report;
pub mod outputs;
pub mod plan;
pub mod plots;
pub mod record;
pub mod remote;
pub mod report;
pub mod run;
pub mod series;
pub mod summary;
pub mod tally;
mod hang;
mod supervise;
pub mod viz;

pub use error::LaunchError;
pub use plan::{Kill, KillArg, Plan, RunOptions};
pub use record::Mode;
pub use run::{RunOutcome, run, run_plan};

/// `println!` that ignores a closed standard output (`launch … | head`): the run goes on and
/// writes its folder; only what it would have printed is lost.
#[macro_export]
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}
