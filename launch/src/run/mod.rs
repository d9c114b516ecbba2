//! The run: the checked [`plan::Plan`] (scenario and command line, parsed once), the tick clock
//! ([`pacer`]: realtime absolute deadlines or lockstep), the launcher's iceoryx2 end of the cycle
//! ([`tick_link`]: send a tick, await its frame), and the [`driver::Driver`] that paces,
//! supervises, sends, awaits, records and reports each tick. This module starts the processes,
//! drives the run, shuts down and cleans up.

pub mod driver;
pub mod exits;
pub mod options;
pub mod pacer;
pub mod plan;
pub(crate) mod restarts;
pub mod tick_link;

use crate::remote::RemoteOptions;
use crate::run::driver::{Driver, End};
use crate::run::pacer::{Monotonic, TickClock, fine_timer_slack};
use crate::run::plan::{LogTimeArg, Plan, RunOptions};
use crate::run::tick_link::IoxTickLink;
use crate::report::{self as rebuild, ReportError};
use crate::run_folder::recording::{FORMAT_VERSION, Header, LogTime, MAGIC, Mode, RecordWriter};
use crate::run_folder::tables::{self, Summary};
use crate::supervision::children::{self, Children, Role};
use crate::run::restarts::Supervisor;
use ipc::Domain;
use ipc::{self, Channel, ConfigBoard, EventKind, IpcNode};
use messages::agent_to_plant::WheelCommand;
use messages::launch_to_plant::Tick;
use messages::plant_to_agent::Sensing;
use messages::plant_to_launch::Frame;
use messages::plant_to_model::{ModelReply, ModelRequest};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Kept here too for the code that names it `run::LaunchError`.
pub use crate::error::LaunchError;

/// How a run ended that produced a recording.
#[derive(Debug)]
pub struct RunOutcome {
    pub dir: PathBuf,
    pub summary: Summary,
    /// SIGINT or SIGTERM stopped the run before its last tick.
    pub interrupted: bool,
    /// CPU time and peak RSS of every process of the run: the launcher, then each child as it
    /// exited (an agent that was restarted appears once per process).
    pub processes: Vec<ProcessUsage>,
    /// The files of the run folder that could not be written, each with why, in the order they
    /// were tried (`summary.json`, `resources.json`, the CSVs, `run.mcap`, the figures); `launch report`
    /// rebuilds all but `resources.json`.
    pub unwritten: Vec<ReportError>,
}

/// What one process of the run used.
#[derive(Debug, Clone, PartialEq)]
pub struct ProcessUsage {
    /// `launch`, `plant` or `agent N`.
    pub name: String,
    pub pid: u32,
    pub usage: children::Usage,
}

/// How long the children may take to connect unless `--connect-timeout` says otherwise.
pub const READY_TIMEOUT: Duration = Duration::from_secs(10);
/// How long the children get to exit by themselves at the end.
const SHUTDOWN_GRACE: Duration = Duration::from_secs(2);

fn default_out(plan: &Plan) -> PathBuf {
    let stamp = chrono::Local::now().format("%Y%m%d-%H%M%S");
    // The name is the file's text: one safe path component of it (no `..`, `/`, NUL).
    PathBuf::from("runs").join(format!("{}-{stamp}", scenario::name::folder_name(plan.scenario.name())))
}

/// Runs a scenario to its end (or to SIGINT/SIGTERM) and writes the run folder.
pub fn run(opts: &RunOptions) -> Result<RunOutcome, LaunchError> {
    run_plan(&Plan::new(opts)?)
}

fn header(plan: &Plan) -> Header {
    let now = chrono::Local::now();
    let monotonic_ns = ipc::monotonic_ns();
    // Nanoseconds since 1970 fit an i64 until 2262.
    let wall_ns = now.timestamp_nanos_opt().and_then(|ns| u64::try_from(ns).ok()).unwrap_or(0);
    let log_time = match plan.log_time {
        LogTimeArg::Sim => LogTime::Sim,
        LogTimeArg::Wall => LogTime::Wall { wall_ns, monotonic_ns },
    };
    Header {
        magic: MAGIC.into(),
        format_version: FORMAT_VERSION,
        program: "launch".into(),
        program_version: env!("CARGO_PKG_VERSION").into(),
        scenario: plan.scenario.clone(),
        mode: plan.mode,
        duration_s: plan.scenario.duration_s,
        domain: plan.domain.to_string(),
        started_at: now.to_rfc3339(),
        log_time,
    }
}

fn check_binaries(bins: &Path, remote: bool) -> Result<(), LaunchError> {
    let bridge: &[&str] = if remote { &["bridge"] } else { &[] };
    for name in ["plant", "agent"].iter().chain(bridge) {
        let path = bins.join(name);
        if !path.is_file() {
            return Err(LaunchError::MissingBinary { name: name.to_string(), path: path.display().to_string() });
        }
    }
    Ok(())
}

/// Runs a checked plan: the processes, the ticks, the run folder.
pub fn run_plan(plan: &Plan) -> Result<RunOutcome, LaunchError> {
    let bins = children::bin_dir();
    check_binaries(&bins, plan.remote.is_some())?;
    let header = header(plan);
    // Before anything of the run exists: a busy --live address fails here. The live view is
    // stopped last, after the run folder is written (at most 1 s, whatever its clients do).
    let live = crate::viz::live::Live::start(plan.live.as_deref(), &header)?;
    claim_domain(&plan.domain, plan.events)?;
    // Held to the end of the run: no other run or report writes this folder meanwhile.
    let (dir, _folder) = crate::run_folder::folder::claim(plan.out.as_deref(), default_out(plan))?;

    // No descendant of a child outlives the run: orphans come to the launcher, not to init.
    crate::supervision::descendants::become_subreaper();
    // Placement first: every child inherits it and takes it on again before exec.
    let placement = plan.placement.apply_to_self()?;
    // Under SCHED_FIFO, memory locked before anything of the run is mapped; the children lock
    // theirs the same way, under the same limits, so a refusal is said once, here.
    if let Err(e) = ipc::realtime::lock_memory_if_fifo() {
        eprintln!("{}", ipc::realtime::not_locked("launch", &e));
    }
    let mut kids = Children::default();
    kids.output = Some(crate::supervision::output::Output::new(Some(&dir)));
    kids.placement = placement.for_children();
    kids.programs = plan
        .scenario
        .robots
        .iter()
        .enumerate()
        .filter_map(|(i, r)| r.agent.clone().map(|argv| (i as u32 + 1, argv)))
        .collect();
    kids.model_program = model_program(&plan.scenario);
    let driven = drive(plan, &header, &dir, &bins, &mut kids, &live).map_err(|e| match (e, &kids.model_program) {
        (LaunchError::PlantSilent { tick, waited, recorded }, Some(argv)) => {
            LaunchError::PlantModelSilent { program: children::shown(argv), tick, waited, recorded }
        }
        (e, _) => e,
    });
    // Every iceoryx2 object of the launcher is gone here; end the children, then their files.
    // After a clean end the children got the stop and leave by themselves; after a failure (the
    // plant died, so the agents hear nothing) they are told with SIGTERM at once.
    kids.shutdown(if driven.is_ok() { SHUTDOWN_GRACE } else { Duration::ZERO });
    // Their last lines (an agent's error as it left) reach the terminal and the logs before ours.
    if let Some(o) = &kids.output {
        o.finish(Duration::from_secs(1));
    }
    release_domain(&plan.domain, plan.events);

    // The writing of the folder begins: a request that came before ended the run (and limits the
    // writing to a few seconds); the next one stops it.
    crate::run_folder::cancel::begin_writing(matches!(driven, Ok(End::Interrupted)) || ipc::termination_requested());
    // The folder is no robot's deadline: written on the normal scheduler, so that under SCHED_FIFO
    // (where RT throttling is off, nothing else would get the core) it starves nothing.
    crate::supervision::cpu_placement::leave_fifo();
    let processes = processes(&kids);
    let resources = resources_json(&processes, &placed(&kids, &placement));
    let placement = crate::run_folder::resources::summary_placement(&resources);
    // resources.json after the summary, also when the run failed (a full disk): a file that
    // cannot be written is said, never silently missing.
    let write_resources = || {
        // A `Value`'s alternate display is its pretty JSON (and cannot fail).
        rebuild::write_atomic(&dir.join(tables::RESOURCES_JSON), format!("{resources:#}\n").as_bytes())
    };
    let interrupted = match driven {
        Ok(end) => end == End::Interrupted,
        Err(e) => {
            // What the recording holds so far is still worth its summary; the run's error is
            // what the launcher ends with, the files it could not write are said before it.
            // (The summary without the placement: `launch report` makes the same one from run.bin,
            // whether resources.json fits on the disk or not.)
            let out = rebuild::write_outputs(&dir, plan.plots, plan.mcap, None, write_resources);
            match &out {
                Ok(o) => o.unwritten.iter().for_each(|u| eprintln!("launch: error: {u}")),
                Err(w) => eprintln!("launch: error: {w}"),
            }
            live.finish(out.as_ref().ok().map(|o| &o.summary));
            return Err(e);
        }
    };
    let out = rebuild::write_outputs(&dir, plan.plots, plan.mcap, placement.as_ref(), write_resources)?;
    live.finish(Some(&out.summary));
    Ok(RunOutcome { dir, summary: out.summary, interrupted, processes, unwritten: out.unwritten })
}

/// Where the run's processes ran: the placement and each one's CPUs.
fn placed(
    kids: &Children,
    placement: &crate::supervision::cpu_placement::Placement,
) -> crate::run_folder::resources::Placed {
    let mut cpus = kids.cpus_of.clone();
    cpus.insert(std::process::id(), crate::supervision::cpu_placement::cpus_of(0));
    crate::run_folder::resources::Placed::new(placement.describe(), cpus)
}

/// The program of the run's plant model, if it is one of the user's.
pub(crate) fn model_program(scenario: &scenario::Scenario) -> Option<Vec<String>> {
    match scenario.plant.model {
        scenario::PlantModel::Kinematic | scenario::PlantModel::Dynamic => None,
        scenario::PlantModel::External => scenario.plant.program.clone(),
    }
}

/// The launcher's usage, then every child's as it exited.
fn processes(kids: &Children) -> Vec<ProcessUsage> {
    let me = ProcessUsage { name: "launch".into(), pid: std::process::id(), usage: children::Usage::of_self() };
    std::iter::once(me)
        .chain(kids.exited.iter().map(|e| ProcessUsage { name: e.role.to_string(), pid: e.pid, usage: e.usage }))
        .collect()
}

/// `resources.json`: CPU time and peak RSS of every process of the run (not in `run.bin`, so
/// `launch report` leaves it alone).
fn resources_json(processes: &[ProcessUsage], placed: &crate::run_folder::resources::Placed) -> serde_json::Value {
    let list: Vec<_> = processes
        .iter()
        .map(|p| {
            let cpus = placed.cpus_of(p.pid);
            serde_json::json!({
                "name": p.name,
                "pid": p.pid,
                "cpu_s": p.usage.cpu_s,
                "max_rss_kib": p.usage.max_rss_kib,
                "voluntary_ctxt_switches": p.usage.voluntary_switches,
                "nonvoluntary_ctxt_switches": p.usage.involuntary_switches,
                "minor_faults": p.usage.minor_faults,
                "major_faults": p.usage.major_faults,
                "cpus": cpus
            })
        })
        .collect();
    serde_json::json!({ "processes": list, "placement": placed.placement })
}

/// After the run: waits for agents started by hand to leave (the plant told them the run is
/// over), then removes every iceoryx2 file of the domain. Files of a node that is still alive are
/// left alone, with a warning.
pub(crate) fn release_domain(domain: &Domain, events: EventKind) {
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
    let _ = ipc::remove_dead_nodes(domain, events);
    let _ = ipc::remove_domain_files(domain);
}

/// Refuses a domain in which a run is live; removes what a dead run left there.
pub(crate) fn claim_domain(domain: &Domain, events: EventKind) -> Result<(), LaunchError> {
    let nodes = ipc::list_nodes(domain)?;
    let live = nodes.iter().find(|n| n.alive && n.name == "launch").or_else(|| nodes.iter().find(|n| n.alive));
    if let Some(live) = live {
        let node = if live.name == "launch" { "its launcher".to_string() } else { format!("node `{}`", live.name) };
        return Err(LaunchError::DomainBusy { domain: domain.clone(), node, pid: live.pid });
    }
    if !nodes.is_empty() {
        // (as nodes of this run's kind; what a run of the other kind left goes with its files)
        ipc::remove_dead_nodes(domain, events)?;
    }
    // No process of the domain is alive: whatever files are left are stale.
    ipc::remove_domain_files(domain)?;
    Ok(())
}

/// The launcher's iceoryx2 node and the services of the cycle; they live as long as the run.
struct Ports {
    node: IpcNode,
    _board: ConfigBoard,
    ticks: Channel<Tick>,
    frames: Channel<Frame>,
    /// Each robot's commands (the plant subscribes to every one).
    commands: Vec<Channel<WheelCommand>>,
    sensing: Vec<Channel<Sensing>>,
    /// The external plant model's requests (the model program subscribes) and replies, if the
    /// run has one: made here, with the system's settings, before any process opens them.
    model: Option<(Channel<ModelRequest>, Channel<ModelReply>)>,
}

impl Ports {
    fn open(plan: &Plan) -> Result<Self, LaunchError> {
        let node = ipc::node(&plan.domain, "launch", plan.events)?;
        let _board = ipc::create_config_board(&node, plan.scenario.run_config(std::process::id()))?;
        let ticks = ipc::tick_channel(&node)?;
        let frames = ipc::frame_channel(&node)?;
        let commands = plan.robots().map(|id| ipc::command_channel(&node, id)).collect::<Result<Vec<_>, _>>()?;
        let sensing = plan.robots().map(|id| ipc::sensing_channel(&node, id)).collect::<Result<Vec<_>, _>>()?;
        let model = match model_program(&plan.scenario) {
            Some(_) => Some((ipc::model_request_channel(&node)?, ipc::model_reply_channel(&node)?)),
            None => None,
        };
        Ok(Self { node, _board, ticks, frames, commands, sensing, model })
    }

    /// The processes whose ports are not connected yet: local ones by name, remote agents by id.
    fn missing(&self, remote: Option<&RemoteOptions>) -> (Vec<String>, Vec<u32>) {
        let (mut missing, mut missing_remote) = (Vec::new(), Vec::new());
        let commands = self.commands.iter().all(|c| c.subscribers() >= 1);
        if self.ticks.subscribers() < 1 || self.frames.publishers() < 1 || !commands {
            missing.push("plant".to_string());
        }
        if self.model.as_ref().is_some_and(|(requests, _)| requests.subscribers() < 1) {
            missing.push("plant model".to_string());
        }
        for (i, c) in self.sensing.iter().enumerate() {
            let robot = messages::RobotId::from_index(i);
            if c.subscribers() < 1 {
                match remote.filter(|r| r.is_remote(robot.get())) {
                    Some(_) => missing_remote.push(robot.get()),
                    None => missing.push(format!("agent {robot}")),
                }
            }
        }
        (missing, missing_remote)
    }

    /// Waits until every port of the cycle is connected, so that tick 0 reaches everyone.
    fn wait_ready(
        &self,
        kids: &mut Children,
        remote: Option<&RemoteOptions>,
        ready_timeout: Duration,
    ) -> Result<End, LaunchError> {
        let start = Instant::now();
        loop {
            if let Some((role, status)) = kids.reap().into_iter().next() {
                // The bridge checks the key file's contents itself: its exit 2 is bad input here too.
                if role == Role::Bridge && status.code() == Some(2) {
                    return Err(LaunchError::BridgeBadInput { status: children::describe(status) });
                }
                // An agent that refuses its command line (its `--params`, say) is bad input too.
                if let (Role::Agent(robot), Some(2)) = (role, status.code()) {
                    return Err(LaunchError::AgentBadInput { robot, status: children::describe(status) });
                }
                if let (Role::Model, Some(argv)) = (role, &kids.model_program) {
                    let (program, status) = (children::shown(argv), children::describe(status));
                    return Err(LaunchError::PlantModelExited { program, tick: 0, status, recorded: 0 });
                }
                return Err(LaunchError::ExitedAtStart { role, status: children::describe(status) });
            }
            let (missing, missing_remote) = self.missing(remote);
            if missing.is_empty() && missing_remote.is_empty() {
                return Ok(End::Completed);
            }
            let join_timeout = remote.map_or(ready_timeout, RemoteOptions::join_timeout);
            if let Some(e) =
                crate::remote::overdue(missing, missing_remote, start.elapsed(), ready_timeout, join_timeout)
            {
                return Err(e);
            }
            // Only a termination request ends the wait; an interrupted one (SIGCONT after a pause)
            // goes on.
            if self.node.nap(Duration::from_millis(5)) == ipc::Wake::Terminate {
                return Ok(End::Interrupted);
            }
        }
    }
}

fn spawn_all(plan: &Plan, bins: &Path, kids: &mut Children) -> Result<(), LaunchError> {
    let spawn_err = |role| move |source| LaunchError::Spawn { role, source };
    kids.spawn(Role::Plant, bins, &plan.domain).map_err(spawn_err(Role::Plant))?;
    if kids.model_program.is_some() {
        kids.spawn(Role::Model, bins, &plan.domain).map_err(spawn_err(Role::Model))?;
    }
    let remote = plan.remote.as_ref();
    for robot in plan.robots().filter(|id| !remote.is_some_and(|r| r.is_remote(id.get()))) {
        let role = Role::Agent(robot.get());
        let args =
            crate::run::restarts::agent_args(&plan.faults, &plan.scenario.robots[robot.index()].params, robot);
        kids.spawn_with(role, bins, &plan.domain, &args).map_err(spawn_err(role))?;
    }
    if let Some(r) = remote {
        r.spawn_bridge(kids, bins, &plan.domain, &plan.restart)?;
        if plan.status {
            crate::say!("waiting up to {:?} for remote agents {:?} to join", r.join_timeout(), r.robots);
        }
    }
    Ok(())
}

/// Opens the ports, starts the processes, waits for them, then runs the ticks.
fn drive(
    plan: &Plan,
    header: &Header,
    dir: &Path,
    bins: &Path,
    kids: &mut Children,
    live: &crate::viz::live::Live,
) -> Result<End, LaunchError> {
    let ports = Ports::open(plan)?;
    let link = IoxTickLink::new(ports.ticks.sender()?, ports.frames.receiver()?)?;
    let writer = RecordWriter::create(&dir.join(tables::RUN_BIN), header)?;
    spawn_all(plan, bins, kids)?;
    if ports.wait_ready(kids, plan.remote.as_ref(), plan.connect_timeout)? == End::Interrupted {
        return Ok(End::Interrupted);
    }
    // A restarted agent is up once its robot's sensing has a subscriber again (lockstep waits
    // for it; the dead one's port was removed when it was reaped).
    let sensing = &ports.sensing;
    let sup = Supervisor::new(plan, kids, bins, Box::new(move |robot| sensing[robot.index()].subscribers() >= 1));
    if plan.mode == Mode::Realtime {
        fine_timer_slack();
    }
    let clock = TickClock::new(plan.mode, plan.scenario.rate_hz, Monotonic::new());
    let clock = if ipc::realtime::is_fifo() { clock.without_pre_wake() } else { clock };
    let driver = Driver::new(clock, &link, sup, writer, &plan.scenario, plan.last_tick, plan.status)
        .with_exit_check(exits::child_exited);
    // Realtime: a tick's frame is taken in when the clock wakes the launcher for the next tick.
    let mut driver = if plan.mode == Mode::Realtime { driver.taking_frames_at_the_next_tick() } else { driver };
    driver.live = Some(live);
    driver.run()
}
