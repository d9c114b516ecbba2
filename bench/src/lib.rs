//! `launch bench`: latency of the real system and of what it is built on, with figures a user can
//! reproduce. Sections: (1) the lockstep cycle over iceoryx2, (2) the hops inside it, (3) the same
//! cycle, processes and samples over the socket `baseline` and `floor`, alternated block by block
//! with iceoryx2 so that drift of the machine hits all three alike, (4) a payload sweep of one hop,
//! (5) a realtime 20 Hz run: tick jitter, deadline misses, CPU and memory of every process.
//!
//! ```
//! use bench::sockets::Transport;
//!
//! // The transports a cycle is measured over, by the names bench.json gives them.
//! let t: Transport = "futex_floor".parse().unwrap();
//! assert_eq!((t, t.as_str()), (Transport::Futex, "futex_floor"));
//! assert!("tcp".parse::<Transport>().unwrap_err().contains("`tcp` is not a transport"));
//! ```

#[cfg(test)]
mod conformance;
pub mod cycle;
pub mod error;
pub mod fastdds_shm;
mod figure;
pub mod futex;
pub mod load;
pub mod options;
pub mod paced;
pub mod payload;
pub mod peers;
pub mod placements;
mod realtime;
pub mod remote;
pub mod report;
pub mod ros2;
mod rounds;
mod run;
pub mod sockets;
pub mod stats;
pub mod switches;
mod table;

pub use error::BenchError;
pub use options::{BenchOptions, default_other_agent};
pub use realtime::RealtimeStats;
pub use report::{BenchReport, PayloadPoint, ScalePoint};
pub use run::{generated_scenario, run_bench};
pub use stats::{CycleStats, HopStats};
pub use table::table;
