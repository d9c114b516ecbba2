//! The file names of a run folder, in one place: what the run writes, what `launch report`
//! rebuilds, and what an earlier run's folder may hold.

/// The recording.
pub const RUN_BIN: &str = "run.bin";
/// Where each process of the run ran and what it used (written by the run, read by the report).
pub const RESOURCES_JSON: &str = "resources.json";
pub const POSES_CSV: &str = "poses.csv";
pub const ERRORS_CSV: &str = "errors.csv";
pub const SUMMARY_JSON: &str = "summary.json";
pub const EDGES_CSV: &str = "edges.csv";
/// The run for Foxglove.
pub const RUN_MCAP: &str = "run.mcap";
