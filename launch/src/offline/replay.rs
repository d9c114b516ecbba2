//! `launch replay RUN --agent ID=PROGRAM`: robot ID's recorded sensing samples, tick by tick, to
//! a controller (ours, or any program that speaks the agent's side), with no plant and lockstep
//! pacing; its commands are compared with the recorded ones into `replay.csv`.

use crate::error::LaunchError;
use crate::run_folder::recording::{RecordReader, RobotRecord};
use crate::run_folder::tables;
use crate::supervision::children::{self, Children, Role};
use ipc::{Domain, Wake};
use messages::plant_to_agent::Sensing;
use messages::{RobotId, WheelSpeeds};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// How long the controller may take to connect (as a run's processes).
pub const CONNECT_TIMEOUT: Duration = Duration::from_secs(10);
/// How long the controller may take to answer one sample before the replay fails naming the tick.
pub const ANSWER_TIMEOUT: Duration = Duration::from_secs(10);
/// The exit code of a replay whose commands differ from the recorded ones by more than the
/// tolerance (0: equal; 1: the replay failed; 2: bad input; 130: interrupted).
pub const EXIT_DIFFERS: u8 = 3;

/// What to replay.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// The run folder (its `run.bin`).
    pub run: PathBuf,
    /// The robot whose samples are fed.
    pub robot: u32,
    /// The controller's argv; our `agent` when `None`.
    pub program: Option<Vec<String>>,
    /// The largest difference per wheel, m/s, still counted equal (0: bit for bit).
    pub tolerance: f64,
    /// Where `replay.csv` goes; `RUN/replay.csv` when `None`.
    pub out: Option<PathBuf>,
    /// The iceoryx2 domain the controller is run in (no run may be live there).
    pub domain: Domain,
}

/// What the replay found.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayOutcome {
    pub csv: PathBuf,
    /// Ticks fed to the controller.
    pub ticks: u64,
    /// Ticks with a recorded command to compare with (the others had none: late or dead agent).
    pub compared: u64,
    /// The first tick whose difference exceeds the tolerance, with that difference.
    pub first_difference: Option<(u64, f64)>,
    /// The largest difference and its tick (over the compared ticks).
    pub largest: Option<(u64, f64)>,
    /// SIGINT/SIGTERM/SIGHUP ended the replay early (the CSV holds the ticks before).
    pub interrupted: bool,
}

impl ReplayOutcome {
    /// Equal within the tolerance over every compared tick (and the replay ran to its end).
    pub fn equal(&self) -> bool {
        self.first_difference.is_none() && !self.interrupted
    }
}

/// The difference of two commands: the larger of the wheels' |a − b|, 0 for bit-equal values
/// (NaN included), +inf when one is NaN and the other is not.
pub fn difference(a: WheelSpeeds, b: WheelSpeeds) -> f64 {
    let one = |x: f64, y: f64| {
        if x.to_bits() == y.to_bits() {
            0.0
        } else if x.is_nan() || y.is_nan() {
            f64::INFINITY
        } else {
            (x - y).abs()
        }
    };
    one(a.left_mps, b.left_mps).max(one(a.right_mps, b.right_mps))
}

/// Runs the replay.
pub fn replay(opts: &ReplayOptions) -> Result<ReplayOutcome, LaunchError> {
    let bad = |why: String| LaunchError::BadAgent { robot: opts.robot, why };
    if !(opts.tolerance.is_finite() && opts.tolerance >= 0.0) {
        return Err(LaunchError::BadReplay {
            flag: "--tolerance",
            value: scenario::limits::shown(opts.tolerance),
            why: "it must be a finite number of m/s, 0 or more".into(),
        });
    }
    let bin = opts.run.join(tables::RUN_BIN);
    let mut reader = RecordReader::open(&bin)?;
    let scenario = reader.header().scenario.clone();
    let n = scenario.robots.len() as u32;
    let robot = RobotId::new(opts.robot, n).map_err(|_| bad(format!("the run has robots 1 to {n}")))?;
    if let Some(argv) = &opts.program
        && let Some(why) = crate::run::plan::program_problem(&argv[0])
    {
        return Err(bad(why));
    }
    let bins = children::bin_dir();
    if opts.program.is_none() && !bins.join("agent").is_file() {
        let path = bins.join("agent").display().to_string();
        return Err(LaunchError::MissingBinary { name: "agent".into(), path });
    }
    let csv = opts.out.clone().unwrap_or_else(|| opts.run.join("replay.csv"));
    let mut out = crate::run_folder::atomic::AtomicFile::create(&csv).map_err(LaunchError::from)?;
    out.write_all(b"tick,recorded_left,recorded_right,replayed_left,replayed_right,difference\n");

    let events = scenario.events.unwrap_or_default();
    crate::run::claim_domain(&opts.domain, events)?;
    crate::supervision::descendants::become_subreaper();
    let mut kids = Children::default();
    kids.output = Some(crate::supervision::output::Output::new(None));
    if let Some(argv) = &opts.program {
        kids.programs.insert(robot.get(), argv.clone());
    }
    let fed = feed(opts, robot, &scenario, &mut reader, &mut kids, &bins, &mut out);
    kids.shutdown(if fed.is_ok() { Duration::from_secs(2) } else { Duration::ZERO });
    if let Some(o) = &kids.output {
        o.finish(Duration::from_secs(1));
    }
    crate::run::release_domain(&opts.domain, events);
    let mut outcome = fed?;
    out.commit().map_err(LaunchError::from)?;
    outcome.csv = csv;
    Ok(outcome)
}

/// The launcher's side for one robot: the run's configuration, the robot's sensing, every
/// robot's command inbox (the plant's end).
fn feed(
    opts: &ReplayOptions,
    robot: RobotId,
    scenario: &scenario::Scenario,
    reader: &mut RecordReader,
    kids: &mut Children,
    bins: &Path,
    out: &mut crate::run_folder::atomic::AtomicFile,
) -> Result<ReplayOutcome, LaunchError> {
    let events = scenario.events.unwrap_or_default();
    let node = ipc::node(&opts.domain, "launch", events)?;
    let _board = ipc::create_config_board(&node, scenario.run_config(std::process::id()))?;
    let commands = ipc::CommandInbox::new(&node, scenario.robots.len())?;
    let sensing_channel = ipc::sensing_channel(&node, robot)?;
    let sensing = sensing_channel.sender()?;
    let role = Role::Agent(robot.get());
    // The controller gets its recorded parameters, as in the run.
    let args = crate::run::restarts::agent_args(&[], &scenario.robots[robot.index()].params, robot);
    kids.spawn_with(role, bins, &opts.domain, &args).map_err(|source| LaunchError::Spawn { role, source })?;
    let start = Instant::now();
    while sensing_channel.subscribers() < 1 {
        if let Some((role, status)) = kids.reap().into_iter().next() {
            return Err(LaunchError::ExitedAtStart { role, status: children::describe(status) });
        }
        if start.elapsed() > CONNECT_TIMEOUT {
            return Err(LaunchError::NotReady { waited: CONNECT_TIMEOUT, missing: format!("agent {robot}") });
        }
        if node.nap(Duration::from_millis(5)) == Wake::Terminate {
            return Ok(outcome(0, 0, None, None, true));
        }
    }
    let (mut ticks, mut compared, mut first, mut largest) = (0u64, 0u64, None, None::<(u64, f64)>);
    let mut last = Sensing::default();
    while let Some(frame) = reader.next_frame()? {
        let Some(r) = frame.robots.get(robot.index()) else { continue };
        let mut sample = r.sensing.sample(robot.get(), frame.tick, frame.time_s);
        sample.sent_ns = ipc::monotonic_ns();
        last = sample;
        sensing.send(sample)?;
        let Some(replayed) = answer(&commands, robot, frame.tick, kids)? else {
            return Ok(outcome(ticks, compared, first, largest, true));
        };
        ticks += 1;
        let d = r.commanded.map(|c| difference(c, replayed));
        if let Some(d) = d {
            compared += 1;
            if largest.is_none_or(|(_, l)| d > l) {
                largest = Some((frame.tick, d));
            }
            if first.is_none() && d > opts.tolerance {
                first = Some((frame.tick, d));
            }
        }
        out.write_all(row(frame.tick, r, replayed, d).as_bytes());
    }
    // The end, as a run ends: the controller is told to stop.
    sensing.send(Sensing { stop: 1, ..last })?;
    if ticks == 0 {
        return Err(LaunchError::NothingToReplay { path: opts.run.join(tables::RUN_BIN).display().to_string() });
    }
    Ok(outcome(ticks, compared, first, largest, false))
}

fn outcome(
    ticks: u64,
    compared: u64,
    first_difference: Option<(u64, f64)>,
    largest: Option<(u64, f64)>,
    interrupted: bool,
) -> ReplayOutcome {
    ReplayOutcome { csv: PathBuf::new(), ticks, compared, first_difference, largest, interrupted }
}

/// One line of `replay.csv` (the recorded command empty when there was none).
fn row(tick: u64, r: &RobotRecord, replayed: WheelSpeeds, d: Option<f64>) -> String {
    let (rl, rr) =
        r.commanded.map_or((String::new(), String::new()), |c| (c.left_mps.to_string(), c.right_mps.to_string()));
    let d = d.map_or(String::new(), |d| d.to_string());
    format!("{tick},{rl},{rr},{},{},{d}\n", replayed.left_mps, replayed.right_mps)
}

/// Waits for robot `robot`'s command of `tick`; `None` on SIGINT/SIGTERM/SIGHUP.
fn answer(
    commands: &ipc::CommandInbox,
    robot: RobotId,
    tick: u64,
    kids: &mut Children,
) -> Result<Option<WheelSpeeds>, LaunchError> {
    let start = Instant::now();
    loop {
        let mut got = None;
        commands.receive_all(&mut |r, c| {
            if r == robot && c.tick == tick && got.is_none() {
                got = Some(c.wheels);
            }
        })?;
        if got.is_some() {
            return Ok(got);
        }
        if let Some((_, status)) = kids.reap().into_iter().next() {
            return Err(LaunchError::ReplayAgentExited { tick, status: children::describe(status) });
        }
        if start.elapsed() > ANSWER_TIMEOUT {
            return Err(LaunchError::ReplayAgentSilent { tick, waited: ANSWER_TIMEOUT });
        }
        if ipc::wait_on(commands.listener(), Duration::from_millis(50))? == Wake::Terminate
            || ipc::termination_requested()
        {
            return Ok(None);
        }
    }
}
