//! Why a benchmark could not be done: [`BenchError`], at the bottom of the benchmark's modules.

use launch::LaunchError;

/// Why a benchmark could not be done.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// A step of the benchmark failed; `what` says which and why.
    #[error("bench: {what}")]
    Failed { what: String },
    /// What a run of the launcher can fail with (spawning, iceoryx2, the scenario, files).
    #[error(transparent)]
    Launch(#[from] LaunchError),
}

/// The errors of the launcher's parts, through [`LaunchError`].
macro_rules! via_launch {
    ($($t:ty),*) => {$(
        impl From<$t> for BenchError {
            fn from(e: $t) -> Self {
                Self::Launch(e.into())
            }
        }
    )*};
}
via_launch!(
    ipc::IpcError,
    ipc::InvalidDomain,
    launch::run_folder::recording::RecordError,
    launch::report::ReportError,
    scenario::ScenarioError,
    scenario::seconds::SecondsError
);

impl BenchError {
    /// Bad input (exit code 2).
    pub fn is_bad_input(&self) -> bool {
        matches!(self, Self::Launch(e) if e.is_bad_input())
    }
}
