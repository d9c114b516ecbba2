//! One run: start the processes, drive the tick cycle, record, shut down and clean up.

use crate::children::{self, Children, Role};
use crate::record::{
    FORMAT_VERSION, FrameRecord, Header, MAGIC, Mode, RecordError, RecordWriter, Recording, TickTiming,
};
use crate::report::{self, ReportError, Summary};
use crate::supervise::Supervisor;
use crate::link::{Awaited, FrameLink, TickLink};
use crate::clock::{Monotonic, Pacer, Paced, TickClock, fine_timer_slack};
use shared::ids::{Domain, RobotId};
use shared::ipc::{self, IpcError};
use shared::messages::launch_to_plant::Tick;
use shared::scenario::{RestartPolicy, Scenario, ScenarioError};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// What to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The scenario file; the built-in default (the paper's Section 4) when `None`.
    pub scenario: Option<PathBuf>,
    pub mode: Mode,
    /// Overrides the scenario's `duration_s`.
    pub duration_s: Option<f64>,
    /// The run folder; `runs/<scenario>-<local time>` when `None`.
    pub out: Option<PathBuf>,
    /// Names the run's iceoryx2 prefix: runs in different domains never meet.
    pub domain: Domain,
    /// Print the live status line about once a second.
    pub status: bool,
    /// Draw the figures (errors, trajectories, wheels) into the run folder at the end.
    pub plots: bool,
    /// Overrides the scenario's `restart`, `max_restarts`, `restart_backoff_s`.
    pub restart: Option<RestartPolicy>,
    pub max_restarts: Option<u32>,
    pub restart_backoff_s: Option<f64>,
    /// Fault injection: SIGKILL agent `robot` when tick `tick` starts.
    pub kills: Vec<Kill>,
}

/// `--kill ID@TICK`: the launcher sends SIGKILL to agent ID when tick TICK starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Kill {
    pub robot: u32,
    pub tick: u64,
}

impl std::str::FromStr for Kill {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let err = || format!("`{s}` is not ID@TICK (for example 2@100)");
        let (id, tick) = s.split_once('@').ok_or_else(err)?;
        Ok(Kill { robot: id.trim().parse().map_err(|_| err())?, tick: tick.trim().parse().map_err(|_| err())? })
    }
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            scenario: None,
            mode: Mode::Realtime,
            duration_s: None,
            out: None,
            domain: Domain::default_domain(),
            status: true,
            plots: true,
            restart: None,
            max_restarts: None,
            restart_backoff_s: None,
            kills: Vec::new(),
        }
    }
}

/// How a run ended that produced a recording.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    pub dir: PathBuf,
    pub summary: Summary,
    /// SIGINT or SIGTERM stopped the run before its last tick.
    pub interrupted: bool,
    /// CPU time and peak RSS of every process of the run: the launcher, then each child as it
    /// exited (an agent that was restarted appears once per process).
    pub processes: Vec<ProcessUsage>,
}

/// What one process of the run used.
#[derive(Debug, Clone, PartialEq)]
pub struct ProcessUsage {
    /// `launch`, `plant` or `agent N`.
    pub name: String,
    pub pid: u32,
    pub usage: children::Usage,
}

/// Why a run could not be done.
#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error("`--duration` must be a positive finite number of seconds, got {value}")]
    Duration { value: f64 },
    #[error("bench: {what}")]
    Bench { what: String },
    #[error("`--kill {robot}@{tick}`: {why}")]
    BadKill { robot: u32, tick: u64, why: String },
    #[error(transparent)]
    InvalidDomain(#[from] shared::ids::InvalidDomain),
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error(transparent)]
    Record(#[from] RecordError),
    #[error(transparent)]
    Report(#[from] ReportError),
    #[error("cannot create the run folder {path}: {source}")]
    OutDir { path: String, source: std::io::Error },
    #[error(
        "cannot find the `{name}` binary at {path}: build the workspace first (`cargo build --release`) or set FORMATION_BIN_DIR"
    )]
    MissingBinary { name: String, path: String },
    #[error("cannot start the {role}: {source}")]
    Spawn { role: Role, source: std::io::Error },
    #[error("a run is live in domain `{domain}`: {node} (pid {pid}); stop it or choose another --domain")]
    DomainBusy { domain: Domain, node: String, pid: u32 },
    #[error("the {role} exited before the run started ({status})")]
    ExitedAtStart { role: Role, status: String },
    #[error("the processes were not connected within {waited:?}: {missing}")]
    NotReady { waited: Duration, missing: String },
    #[error("the plant exited during tick {tick} ({status}); the recording holds the {recorded} frames before it")]
    PlantExited { tick: u64, status: String, recorded: usize },
    #[error(
        "the plant sent no frame for tick {tick} within {waited:?}; the recording holds the {recorded} frames before it"
    )]
    PlantSilent { tick: u64, waited: Duration, recorded: usize },
}

/// How long the children may take to connect.
const READY_TIMEOUT: Duration = Duration::from_secs(10);
/// How long the children get to exit by themselves at the end.
const SHUTDOWN_GRACE: Duration = Duration::from_secs(2);

/// Loads the scenario and applies the command line's overrides; validates everything.
pub fn prepare_scenario(opts: &RunOptions) -> Result<Scenario, LaunchError> {
    let mut s = match &opts.scenario {
        Some(p) => Scenario::load(p)?,
        None => Scenario::default_scenario(),
    };
    if let Some(d) = opts.duration_s {
        if !(d.is_finite() && d > 0.0) {
            return Err(LaunchError::Duration { value: d });
        }
        s.duration_s = d;
    }
    if let Some(p) = opts.restart {
        s.restart = p;
    }
    if let Some(m) = opts.max_restarts {
        s.max_restarts = m;
    }
    if let Some(b) = opts.restart_backoff_s {
        s.restart_backoff_s = b;
    }
    s.validate()?;
    let last = s.last_tick(s.duration_s);
    for k in &opts.kills {
        if k.robot == 0 || k.robot as usize > s.robots.len() {
            let why = format!("the scenario has robots 1 to {}", s.robots.len());
            return Err(LaunchError::BadKill { robot: k.robot, tick: k.tick, why });
        }
        if k.tick > last {
            let why = format!("the run has ticks 0 to {last}");
            return Err(LaunchError::BadKill { robot: k.robot, tick: k.tick, why });
        }
    }
    Ok(s)
}

fn default_out(s: &Scenario) -> PathBuf {
    let stamp = chrono::Local::now().format("%Y%m%d-%H%M%S");
    PathBuf::from("runs").join(format!("{}-{stamp}", s.name()))
}

/// Runs a scenario to its end (or to SIGINT/SIGTERM) and writes the run folder.
pub fn run(opts: &RunOptions) -> Result<RunOutcome, LaunchError> {
    let scenario = prepare_scenario(opts)?;
    run_scenario(scenario, opts)
}

/// [`run`] with a scenario already loaded and validated (`opts.scenario` and the overrides are not
/// looked at); the Monte-Carlo study draws its scenarios this way.
pub fn run_scenario(scenario: Scenario, opts: &RunOptions) -> Result<RunOutcome, LaunchError> {
    let bins = children::bin_dir();
    for name in ["plant", "agent"] {
        let path = bins.join(name);
        if !path.is_file() {
            return Err(LaunchError::MissingBinary { name: name.into(), path: path.display().to_string() });
        }
    }
    claim_domain(&opts.domain)?;
    let dir = opts.out.clone().unwrap_or_else(|| default_out(&scenario));
    std::fs::create_dir_all(&dir).map_err(|source| LaunchError::OutDir { path: dir.display().to_string(), source })?;

    let header = Header {
        magic: MAGIC.into(),
        format_version: FORMAT_VERSION,
        program: "launch".into(),
        program_version: env!("CARGO_PKG_VERSION").into(),
        scenario: scenario.clone(),
        mode: opts.mode,
        duration_s: scenario.duration_s,
        domain: opts.domain.to_string(),
        started_at: chrono::Local::now().to_rfc3339(),
    };

    let mut kids = Children::default();
    let mut frames = Vec::new();
    let driven = drive(&scenario, &header, opts, &dir, &bins, &mut kids, &mut frames);
    // Every iceoryx2 object of the launcher is gone here; end the children, then their files.
    // After a clean end the children got the stop and leave by themselves; after a failure (the
    // plant died, so the agents hear nothing) they are told with SIGTERM at once.
    kids.shutdown(if driven.is_ok() { SHUTDOWN_GRACE } else { Duration::ZERO });
    release_domain(&opts.domain);

    let interrupted = match driven {
        Ok(End::Completed) => false,
        Ok(End::Interrupted) => true,
        Err(e) => {
            if !frames.is_empty() {
                let rec = Recording { header, frames, truncated: false };
                let _ = report::write_report(&dir, &rec, opts.plots);
            }
            return Err(e);
        }
    };
    let mut processes =
        vec![ProcessUsage { name: "launch".into(), pid: std::process::id(), usage: children::Usage::of_self() }];
    processes.extend(kids.exited.iter().map(|e| ProcessUsage { name: e.role.to_string(), pid: e.pid, usage: e.usage }));
    write_resources(&dir, &processes)?;
    let rec = Recording { header, frames, truncated: false };
    let summary =
        if rec.frames.is_empty() { report::summarize(&rec) } else { report::write_report(&dir, &rec, opts.plots)? };
    Ok(RunOutcome { dir, summary, interrupted, processes })
}

/// `resources.json`: CPU time and peak RSS of every process of the run (not in `run.bin`, so
/// `launch report` leaves it alone).
fn write_resources(dir: &Path, processes: &[ProcessUsage]) -> Result<(), LaunchError> {
    let list: Vec<_> = processes
        .iter()
        .map(|p| serde_json::json!({"name": p.name, "pid": p.pid, "cpu_s": p.usage.cpu_s, "max_rss_kib": p.usage.max_rss_kib}))
        .collect();
    let text = serde_json::to_string_pretty(&serde_json::json!({ "processes": list })).expect("json") + "\n";
    Ok(report::write_atomic(&dir.join(RESOURCES_JSON), text.as_bytes())?)
}

/// The file name of the run's resource usage.
pub const RESOURCES_JSON: &str = "resources.json";

/// After the run: waits for agents started by hand to leave (the plant told them the run is
/// over), then removes every iceoryx2 file of the domain. Files of a node that is still alive are
/// left alone, with a warning.
fn release_domain(domain: &Domain) {
    let start = Instant::now();
    loop {
        let alive: Vec<_> = ipc::list_nodes(domain).unwrap_or_default().into_iter().filter(|n| n.alive).collect();
        if alive.is_empty() {
            break;
        }
        if start.elapsed() > SHUTDOWN_GRACE {
            for n in alive {
                eprintln!(
                    "launch: node `{}` (pid {}) is still alive in domain `{domain}`; its iceoryx2 files stay",
                    n.name, n.pid
                );
            }
            return;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let _ = ipc::remove_dead_nodes(domain);
    let _ = ipc::remove_domain_files(domain);
}

/// Refuses a domain in which a run is live; removes what a dead run left there.
fn claim_domain(domain: &Domain) -> Result<(), LaunchError> {
    let nodes = ipc::list_nodes(domain)?;
    let live = nodes.iter().find(|n| n.alive && n.name == "launch").or_else(|| nodes.iter().find(|n| n.alive));
    if let Some(live) = live {
        let node = if live.name == "launch" { "its launcher".to_string() } else { format!("node `{}`", live.name) };
        return Err(LaunchError::DomainBusy { domain: domain.clone(), node, pid: live.pid });
    }
    if !nodes.is_empty() {
        ipc::remove_dead_nodes(domain)?;
    }
    // No process of the domain is alive: whatever files are left are stale.
    ipc::remove_domain_files(domain)?;
    Ok(())
}

enum End {
    Completed,
    Interrupted,
}

#[allow(clippy::too_many_arguments)]
fn drive(
    scenario: &Scenario,
    header: &Header,
    opts: &RunOptions,
    dir: &Path,
    bins: &Path,
    kids: &mut Children,
    frames: &mut Vec<FrameRecord>,
) -> Result<End, LaunchError> {
    let domain = &opts.domain;
    let node = ipc::node(domain, "launch")?;
    let _board = ipc::create_config_board(&node, scenario.run_config(std::process::id()))?;
    let tick_channel = ipc::tick_channel(&node)?;
    let frame_channel = ipc::frame_channel(&node)?;
    let command_channel = ipc::command_channel(&node)?;
    let n = scenario.robots.len() as u32;
    let sensing_channels =
        RobotId::all(n as usize).map(|id| ipc::sensing_channel(&node, id)).collect::<Result<Vec<_>, _>>()?;
    let link = FrameLink::new(tick_channel.sender()?, frame_channel.receiver()?)?;
    let mut writer = RecordWriter::create(&dir.join(report::RUN_BIN), header)?;

    for role in std::iter::once(Role::Plant).chain((1..=n).map(Role::Agent)) {
        kids.spawn(role, bins, domain).map_err(|source| LaunchError::Spawn { role, source })?;
    }

    // Wait until every port of the cycle is connected, so that tick 0 reaches everyone.
    let start = Instant::now();
    loop {
        if let Some((role, status)) = kids.reap().into_iter().next() {
            return Err(LaunchError::ExitedAtStart { role, status: children::describe(status) });
        }
        let mut missing = Vec::new();
        if tick_channel.subscribers() < 1 || frame_channel.publishers() < 1 || command_channel.subscribers() < 1 {
            missing.push("plant".to_string());
        }
        for (i, c) in sensing_channels.iter().enumerate() {
            if c.subscribers() < 1 {
                missing.push(format!("agent {}", i + 1));
            }
        }
        if missing.is_empty() {
            break;
        }
        if start.elapsed() > READY_TIMEOUT {
            return Err(LaunchError::NotReady { waited: READY_TIMEOUT, missing: missing.join(", ") });
        }
        if node.wait(Duration::from_millis(5)).is_err() {
            return Ok(End::Interrupted);
        }
    }


    let mut sup = Supervisor::new(scenario, opts, bins);
    let last = scenario.last_tick(scenario.duration_s);
    let realtime = opts.mode == Mode::Realtime;
    if realtime {
        fine_timer_slack();
    }
    let mut clock = TickClock::new(opts.mode, scenario.rate_hz, Monotonic::new(link.waitset()));
    let mut next_status = Instant::now() + Duration::from_secs(1);
    let mut late_total = 0u64;

    let mut run_ticks = || -> Result<End, LaunchError> {
        for k in 0..=last {
            let (scheduled, deadline) = match clock.pace(k)? {
                Paced::Start(s) => (s.scheduled_ns, s.deadline_ns),
                Paced::Interrupted => return Ok(End::Interrupted),
            };
            sup.reap(kids, k, frames.len())?;
            sup.on_tick(kids, k)?;
            let tick = Tick::new(k, scenario.tick_time_s(k), deadline);
            link.send_tick(tick)?;

            let limit = clock.frame_limit();
            // No frame for a while: is the plant still there?
            let idle = || sup.reap(kids, k, frames.len());
            let (frame, received_ns) = match link.await_frame(k, limit, idle)? {
                Awaited::Frame { frame, received_ns } => (frame, received_ns),
                Awaited::Interrupted => return Ok(End::Interrupted),
                Awaited::TimedOut => {
                    return Err(LaunchError::PlantSilent { tick: k, waited: limit, recorded: frames.len() });
                }
            };
            let timing = TickTiming {
                scheduled_ns: scheduled,
                tick_sent_ns: tick.sent_ns,
                tick_received_ns: frame.tick_received_ns,
                frame_sent_ns: frame.sent_ns,
                frame_received_ns: received_ns,
            };
            let record = FrameRecord::from_frame(&frame, timing, std::mem::take(&mut sup.events));
            writer.append(&record)?;
            late_total += record.robots.iter().filter(|r| r.command != 0).count() as u64;
            if opts.status && (k == 0 || Instant::now() >= next_status || k == last) {
                next_status += Duration::from_secs(1);
                println!(
                    "tick {k:>6}/{last}  t = {:7.2} s  max|e_ij| = {:8.4} m  mean speed = {:6.3} m/s  late = {late_total}",
                    record.time_s,
                    record.max_abs_error_m(),
                    record.mean_speed_mps()
                );
            }
            frames.push(record);
        }
        Ok(End::Completed)
    };
    let end = run_ticks();
    // Tell the plant (and through it the agents) that the run is over, however it ended.
    let _ = link.send_tick(Tick::stop(last + 1, scenario.tick_time_s(last + 1)));
    end
}
