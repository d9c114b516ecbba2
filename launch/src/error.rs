//! Why a run or a study could not be done: [`LaunchError`], and which of its causes
//! are bad input (exit code 2).

use crate::run_folder::recording::RecordError;
use crate::report::ReportError;
use crate::supervision::role::Role;
use ipc::Domain;
use ipc::IpcError;
use scenario::ScenarioError;
use scenario::seconds::SecondsError;
use std::time::Duration;

/// Why a run could not be done.
#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error(transparent)]
    Seconds(#[from] SecondsError),
    #[error("`--kill {robot}@{tick}`: {why}")]
    BadKill { robot: u32, tick: u64, why: String },
    #[error(transparent)]
    Placement(#[from] crate::supervision::cpu_placement::PlacementError),
    /// A `--param` (the text names it).
    #[error("{why}")]
    BadParam { why: String },
    #[error("agent {robot} refused its input before the run started ({status}; its message is above)")]
    AgentBadInput { robot: u32, status: String },
    #[error("`--agent {robot}=…`: {why}")]
    BadAgent { robot: u32, why: String },
    #[error("`--fault {robot}:{kind}@{tick}`: {why}")]
    BadFault { robot: u32, kind: &'static str, tick: u64, why: String },
    #[error(transparent)]
    InvalidDomain(#[from] ipc::InvalidDomain),
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error(transparent)]
    Record(#[from] RecordError),
    #[error(transparent)]
    Report(#[from] ReportError),
    #[error(transparent)]
    Live(#[from] crate::viz::live::LiveError),
    #[error(transparent)]
    Folder(#[from] crate::run_folder::folder::FolderError),
    #[error("cannot create the run folder {path}: {}", crate::run_folder::atomic::words(source))]
    OutDir {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error(
        "cannot find the `{name}` binary at {path}: build it first (`cargo build --release --workspace`; `bridge` and `bench` are outside the default build) or set FORMATION_BIN_DIR"
    )]
    MissingBinary { name: String, path: String },
    #[error("cannot start the {role}: {}", crate::run_folder::atomic::words(source))]
    Spawn {
        role: Role,
        #[source]
        source: std::io::Error,
    },
    #[error("a run is live in domain `{domain}`: {node} (pid {pid}); stop it or choose another --domain")]
    DomainBusy { domain: Domain, node: String, pid: u32 },
    #[error("the {role} exited before the run started ({status})")]
    ExitedAtStart { role: Role, status: String },
    #[error("the bridge refused its input before the run started ({status}; its message is above)")]
    BridgeBadInput { status: String },
    #[error(
        "the processes were not connected within {waited:?}: {missing} (a slow start needs a longer --connect-timeout)"
    )]
    NotReady { waited: Duration, missing: String },
    #[error("`{flag} {value}`: {why}")]
    BadReplay { flag: &'static str, value: String, why: String },
    #[error(transparent)]
    Write(#[from] crate::run_folder::atomic::WriteError),
    #[error("{path} holds no frame to replay")]
    NothingToReplay { path: String },
    #[error("the controller exited at tick {tick} of the replay ({status})")]
    ReplayAgentExited { tick: u64, status: String },
    #[error("the controller answered nothing for tick {tick} within {waited:?}")]
    ReplayAgentSilent { tick: u64, waited: Duration },
    #[error("`{flag} {value}`: {why}")]
    BadRemote { flag: &'static str, value: String, why: String },
    #[error(
        "remote {missing} did not join within {waited:?}: start `bridge --connect` and the agent on its host, with the run's key file (or, with --users, that host's own line of it)"
    )]
    RemoteNotJoined { missing: String, waited: Duration },
    #[error("the bridge exited during tick {tick} ({status}); the recording holds the {recorded} frames before it")]
    BridgeExited { tick: u64, status: String, recorded: usize },
    #[error("the plant exited during tick {tick} ({status}); the recording holds the {recorded} frames before it")]
    PlantExited { tick: u64, status: String, recorded: usize },
    #[error(
        "the plant model program `{program}` exited during tick {tick} ({status}); the recording holds the {recorded} frames before it"
    )]
    PlantModelExited { program: String, tick: u64, status: String, recorded: usize },
    #[error(
        "the plant model program `{program}` failed during tick {tick}: the plant stopped ({status}) on what it answered or did not (the plant's error above says which); the recording holds the {recorded} frames before it"
    )]
    PlantModelFailed { program: String, tick: u64, status: String, recorded: usize },
    #[error(
        "the plant sent no frame for tick {tick} within {waited:?} while its model program `{program}` stepped (it hangs, or is too slow for the run's rate); the recording holds the {recorded} frames before it"
    )]
    PlantModelSilent { program: String, tick: u64, waited: Duration, recorded: usize },
    #[error("`plant.program` {why}")]
    BadPlantModel { why: String },
    #[error(
        "the plant sent no frame for tick {tick} within {waited:?}; the recording holds the {recorded} frames before it"
    )]
    PlantSilent { tick: u64, waited: Duration, recorded: usize },
}

impl LaunchError {
    /// Bad input (the scenario, a command-line value): the launcher exits with code 2.
    pub fn is_bad_input(&self) -> bool {
        matches!(
            self,
            LaunchError::Scenario(_)
                | LaunchError::Seconds(_)
                | LaunchError::BadKill { .. }
                | LaunchError::BadFault { .. }
                | LaunchError::BadAgent { .. }
                | LaunchError::BadPlantModel { .. }
                | LaunchError::BadRemote { .. }
                | LaunchError::BadReplay { .. }
                | LaunchError::BadParam { .. }
                | LaunchError::AgentBadInput { .. }
                | LaunchError::BridgeBadInput { .. }
                | LaunchError::InvalidDomain(_)
                | LaunchError::Live(
                    crate::viz::live::LiveError::Address { .. } | crate::viz::live::LiveError::Bind { .. }
                )
        ) || matches!(self, LaunchError::Folder(f) if f.is_bad_input())
            || matches!(self, LaunchError::Placement(p) if p.is_bad_input())
    }
}
