//! What to run, as the command line gives it ([`RunOptions`], parsed by clap as `launch`'s own
//! flags, and built by the Monte-Carlo study and the resimulation with [`Default`] for the rest),
//! and the flags' values as written ([`KillArg`], [`FaultArg`], [`AgentArg`], [`ProgramArg`],
//! [`ParamArg`]). Nothing here is checked against a scenario: [`Plan`](crate::run::plan::Plan) does that.

use crate::remote::RemoteArgs;
use crate::run_folder::recording::Mode;
use ipc::cli::FaultKind;
use ipc::{Domain, EventKind};
use scenario::RestartPolicy;
use std::path::PathBuf;

/// What to run, as given: not yet checked. Each field is one flag of `launch` (its doc comment is
/// the flag's help); `remote` flattens `--remote` and its companions.
#[derive(clap::Args, Debug, Clone)]
pub struct RunOptions {
    /// Scenario file (TOML); the built-in paper scenario (scenarios/default.toml) if not given.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// realtime: one tick every 1/rate_hz s of wall time; lockstep: as fast as the processes allow.
    #[arg(long, value_enum, default_value_t = Mode::Realtime)]
    pub mode: Mode,
    /// Simulated seconds to run (overrides the scenario's duration_s).
    #[arg(long = "duration", value_name = "DURATION", allow_hyphen_values = true)]
    pub duration_s: Option<f64>,
    /// Run folder (created if missing); default runs/<scenario>-<date>-<time>.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Names the run's iceoryx2 prefix; runs in different domains never meet.
    #[arg(long, default_value = ipc::DEFAULT_DOMAIN)]
    pub domain: Domain,
    /// No live status line.
    #[arg(long)]
    pub quiet: bool,
    /// Skip the figures (errors.svg, trajectories.svg, wheels.svg and their PNGs).
    #[arg(long)]
    pub no_plots: bool,
    /// Restart an agent that exits: on-failure (non-zero exit or signal), always, never
    /// (overrides the scenario's `restart`, default on-failure).
    #[arg(long, value_parser = clap::value_parser!(RestartPolicy))]
    pub restart: Option<RestartPolicy>,
    /// Restarts per robot before giving up (overrides `max_restarts`, default 10).
    #[arg(long)]
    pub max_restarts: Option<u32>,
    /// Seconds between an agent's exit and its restart (overrides `restart_backoff_s`, default 0.1).
    #[arg(long = "restart-backoff", value_name = "RESTART_BACKOFF", allow_hyphen_values = true)]
    pub restart_backoff_s: Option<f64>,
    /// Fault injection: SIGKILL agent ID when tick TICK starts, as in `--kill 2@100` (repeatable).
    #[arg(long = "kill", value_name = "ID@TICK")]
    pub kills: Vec<KillArg>,
    /// CPUs every process of the run may use: `auto` (all on one core, measured fastest for the
    /// sequential cycle), or a list such as `1` or `0,2-3` (overrides the scenario's `cpus`).
    #[arg(long, value_name = "LIST|auto")]
    pub cpus: Option<scenario::cpus::Cpus>,
    /// Run every process under SCHED_FIFO at this priority (1–99) where permitted; a message and
    /// the normal scheduler where not.
    #[arg(long, value_name = "N")]
    pub rt_priority: Option<u32>,
    /// Fault injection: agent ID misbehaves from tick TICK on (KIND `nan`: NaN wheel speeds,
    /// `impostor`: commands stamped with the next robot's id), as in `--fault 2:nan@100`
    /// (repeatable, one per robot). The plant refuses such commands.
    #[arg(long = "fault", value_name = "ID:KIND@TICK")]
    pub faults: Vec<FaultArg>,
    /// Robot ID is driven by PROGRAM instead of our agent, as in
    /// `--agent '2=python3 examples/python/paper_agent.py'` (repeatable; split like shell words;
    /// the launcher appends `--id ID --domain D`; overrides the scenario's `agent` key).
    #[arg(long = "agent", value_name = "ID=PROGRAM")]
    pub agents: Vec<AgentArg>,
    /// The plant's model is PROGRAM, a simulator of one's own, as in
    /// `--plant-model 'python3 examples/python/kinematic_model.py'` (split like shell words; the
    /// launcher appends `--domain D`; sets `[plant] model = "external"` and its `program`).
    #[arg(long, value_name = "PROGRAM")]
    pub plant_model: Option<ProgramArg>,
    /// Robot ID's controller gets parameter KEY = VALUE (TOML; a bare word is a string), as in
    /// `--param 2.damping=0.3` (repeatable; overrides the scenario's `[[robots]] params`). The
    /// agent gets its robot's parameters as `--params JSON`.
    #[arg(long = "param", value_name = "ID.KEY=VALUE")]
    pub params: Vec<ParamArg>,
    /// Seconds the plant and the agents may take to connect before tick 0 (default 10; 0.1 to
    /// 3600): a controller with a slow start (a heavy import) needs more.
    #[arg(long = "connect-timeout", value_name = "S", allow_hyphen_values = true)]
    pub connect_timeout_s: Option<f64>,
    /// Seconds an agent that is alive may answer nothing before it is killed as hung (SIGKILL)
    /// and restarted by the restart policy (overrides `hang_timeout_s`, default 2).
    #[arg(long = "hang-timeout", value_name = "HANG_TIMEOUT", allow_hyphen_values = true)]
    pub hang_timeout_s: Option<f64>,
    /// Skip run.mcap (the run for Foxglove).
    #[arg(long)]
    pub no_mcap: bool,
    /// Serve the run live to Foxglove over a WebSocket at ADDR (HOST:PORT, default
    /// 127.0.0.1:8765; port 0 picks a free one). The address must be free, or the run does not start.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = crate::viz::live::DEFAULT_LIVE_ADDR)]
    pub live: Option<String>,
    /// What the log times of run.mcap and the live view count from: sim (simulation time from 0,
    /// which the Foxglove app shows as 1970) or wall (from the run's wall-clock start).
    #[arg(long, value_enum, default_value_t = LogTimeArg::Sim)]
    pub log_time: LogTimeArg,
    #[command(flatten)]
    pub remote: RemoteArgs,
    /// How iceoryx2 events wake the processes: socket (unix datagrams, iceoryx2's default; every
    /// iceoryx2 client can join) or futex (a futex word in shared memory: fewer system calls, no
    /// polling; only this system's Rust processes can join). Overrides the scenario's `events`.
    #[arg(long, value_name = "socket|futex")]
    pub events: Option<EventKind>,
}

/// What `launch` runs with no flag given (the values clap gives: the unit tests hold the two
/// equal).
impl Default for RunOptions {
    fn default() -> Self {
        Self {
            scenario: None,
            mode: Mode::Realtime,
            duration_s: None,
            out: None,
            domain: Domain::default_domain(),
            quiet: false,
            no_plots: false,
            restart: None,
            max_restarts: None,
            restart_backoff_s: None,
            kills: Vec::new(),
            cpus: None,
            rt_priority: None,
            faults: Vec::new(),
            agents: Vec::new(),
            plant_model: None,
            params: Vec::new(),
            connect_timeout_s: None,
            hang_timeout_s: None,
            no_mcap: false,
            live: None,
            log_time: LogTimeArg::Sim,
            remote: RemoteArgs::default(),
            events: None,
        }
    }
}

/// The shortest and longest `--connect-timeout`, s.
pub const CONNECT_TIMEOUT_RANGE_S: (f64, f64) = (0.1, 3600.0);

/// `--kill ID@TICK` as written: the launcher sends SIGKILL to agent ID when tick TICK starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct KillArg {
    pub robot: u32,
    pub tick: u64,
}

impl std::str::FromStr for KillArg {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let err = || format!("`{s}` is not ID@TICK (for example 2@100)");
        let (id, tick) = s.split_once('@').ok_or_else(err)?;
        Ok(KillArg { robot: id.trim().parse().map_err(|_| err())?, tick: tick.trim().parse().map_err(|_| err())? })
    }
}

/// `--fault ID:KIND@TICK` as written: agent ID is started with `--fault KIND --fault-from TICK`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FaultArg {
    pub robot: u32,
    pub kind: FaultKind,
    pub tick: u64,
}

impl std::str::FromStr for FaultArg {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let err = |why: &str| format!("`{s}` is not ID:KIND@TICK (for example 2:nan@100){why}");
        let (id, rest) = s.split_once(':').ok_or_else(|| err(""))?;
        let (kind, tick) = rest.split_once('@').ok_or_else(|| err(""))?;
        let kind = kind.trim().parse::<FaultKind>().map_err(|e| err(&format!(": {e}")))?;
        Ok(FaultArg {
            robot: id.trim().parse().map_err(|_| err(""))?,
            kind,
            tick: tick.trim().parse().map_err(|_| err(""))?,
        })
    }
}

/// `--agent ID=PROGRAM` as written: robot ID is driven by PROGRAM (split like a shell word list:
/// `--agent '2=python3 examples/python/paper_agent.py'`) instead of our `agent`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AgentArg {
    pub robot: u32,
    pub argv: Vec<String>,
}

impl std::str::FromStr for AgentArg {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let err = |why: &str| format!("`{s}` is not ID=PROGRAM (for example '2=python3 my_agent.py'){why}");
        let (id, program) = s.split_once('=').ok_or_else(|| err(""))?;
        let robot = id.trim().parse().map_err(|_| err(": the id is not a number"))?;
        let argv = shlex::split(program).ok_or_else(|| err(": unbalanced quotes in PROGRAM"))?;
        Ok(AgentArg { robot, argv })
    }
}

/// `--plant-model PROGRAM` as written: an argv, split like a shell word list.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ProgramArg(pub Vec<String>);

impl std::str::FromStr for ProgramArg {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let argv = shlex::split(s).ok_or_else(|| format!("`{s}`: unbalanced quotes in PROGRAM"))?;
        Ok(ProgramArg(argv))
    }
}

/// `--param ID.KEY=VALUE` as written: robot ID's controller gets KEY = VALUE (TOML; a bare word
/// is a string) among its parameters.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParamArg {
    pub robot: u32,
    pub key: String,
    pub value: String,
    /// As written, for errors.
    pub text: String,
}

impl std::str::FromStr for ParamArg {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let err = || format!("`{s}` is not ID.KEY=VALUE (for example 2.damping=0.3)");
        let (target, value) = s.split_once('=').ok_or_else(err)?;
        let (id, key) = target.split_once('.').ok_or_else(err)?;
        let robot = id.trim().parse().map_err(|_| err())?;
        Ok(ParamArg { robot, key: key.trim().to_string(), value: value.to_string(), text: s.to_string() })
    }
}

/// `--log-time sim|wall`: the log times of `run.mcap` and the live view are simulation time from
/// 0 (`sim`, the default), or start at the run's wall-clock start (`wall`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum LogTimeArg {
    #[default]
    Sim,
    Wall,
}

#[cfg(test)]
// Tests: a failed unwrap is a failed test, with its message.
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Flags {
        #[command(flatten)]
        run: RunOptions,
    }

    #[test]
    fn no_flag_gives_the_default_options() {
        let parsed = Flags::try_parse_from(["launch"]).unwrap().run;
        assert_eq!(format!("{parsed:?}"), format!("{:?}", RunOptions::default()));
    }

    #[test]
    fn each_flag_lands_in_its_field() {
        let o = Flags::try_parse_from([
            "launch",
            "--duration",
            "-3",
            "--quiet",
            "--no-plots",
            "--kill",
            "2@10",
            "--plant-model",
            "python3 m.py",
            "--restart-backoff",
            "0.5",
            "--hang-timeout",
            "1",
            "--connect-timeout",
            "20",
            "--no-mcap",
        ])
        .unwrap()
        .run;
        assert_eq!(
            (o.duration_s, o.restart_backoff_s, o.hang_timeout_s, o.connect_timeout_s),
            (Some(-3.0), Some(0.5), Some(1.0), Some(20.0))
        );
        assert!(o.quiet && o.no_plots && o.no_mcap);
        assert_eq!(o.kills, [KillArg { robot: 2, tick: 10 }]);
        assert_eq!(o.plant_model, Some(ProgramArg(vec!["python3".into(), "m.py".into()])));
        assert!(o.remote.options().is_none(), "no --remote: no remote agents");
    }
}
