//! One run of a case over a [`BusPair`]: the plant's cycle and the agents' loops on their threads,
//! the agents misbehaving as the case's [`Plan`] says, the launcher's ticks from the test's thread,
//! and everything the ends did recorded for the case's assertions.

use super::{BusPair, LauncherEnd};
use agents::{AgentBus, AgentError, Controller, Fault, FaultKind, Step};
use ipc::{Wake, monotonic_ns};
use messages::agent_to_plant::WheelCommand;
use messages::launch_to_all::RunConfig;
use messages::launch_to_plant::Tick;
use messages::plant_to_agent::Sensing;
use messages::plant_to_launch::{CommandSource, Frame};
use messages::{RobotId, WheelSpeeds};
use plant::PlantError;
use plant::bus::PlantBus;
use plant::cycle::Cycle;
use scenario::Scenario;
use std::ops::Range;
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The longest a frame, an end's start or a thread's end is waited for: a case that needs it
/// has failed.
const LIMIT: Duration = Duration::from_secs(30);

/// What the launcher makes of a tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mode {
    /// Deadline 0: the plant waits for every live agent.
    Lockstep,
    /// The commands are due this long after the tick is sent.
    Realtime(Duration),
}

/// How an agent misbehaves over some of its ticks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Act {
    /// Sends nothing.
    Silent,
    /// Sends a tick's command only once the next tick's sample is in.
    Late,
    /// Sends NaN wheel speeds.
    Nan,
    /// Stamps its commands with the next robot's id.
    Impostor,
}

/// One agent's part in a case.
#[derive(Debug, Clone, Default)]
pub struct Part {
    /// What it does instead of answering, on which ticks.
    pub act: Option<(Act, Range<u64>)>,
    /// After sending the command of this tick it ends (its `serve` returns, its end is dropped);
    /// the launcher sends the next tick only once it has.
    pub dies_after: Option<u64>,
}

/// A case: the launcher's ticks (then a stop) and each robot's part.
pub struct Plan {
    /// Names the place, with the transport.
    pub tag: &'static str,
    pub ticks: Vec<Mode>,
    /// Robot i + 1's part at index i; robots not listed answer every tick.
    pub parts: Vec<Part>,
}

/// What one agent saw and sent.
#[derive(Debug, Clone, Default)]
pub struct AgentLog {
    /// The tick of every sample it took, in order.
    pub samples: Vec<u64>,
    /// Every command it put on the wire, in order.
    pub sent: Vec<WheelCommand>,
    pub saw_stop: bool,
}

/// A command the plant took in: the tick it was serving then (`None` before the first), the
/// channel it came on, the command.
#[derive(Debug, Clone, Copy)]
pub struct Taken {
    pub serving: Option<u64>,
    pub channel: RobotId,
    pub command: WheelCommand,
}

/// Everything a case recorded.
#[derive(Debug)]
pub struct Record {
    pub config: RunConfig,
    /// The ticks sent, in order (without the stop).
    pub ticks: Vec<Tick>,
    /// The frame of each tick, in order.
    pub frames: Vec<Frame>,
    pub plant: Result<(), String>,
    pub agents: Vec<Result<(), String>>,
    pub logs: Vec<AgentLog>,
    pub taken: Vec<Taken>,
}

impl Record {
    /// Robot `robot`'s command source at each tick.
    pub fn sources(&self, robot: u32) -> Vec<CommandSource> {
        let i = RobotId::from_index(robot as usize - 1).index();
        self.frames.iter().map(|f| CommandSource::from_u8(f.robots()[i].command).expect("a known source")).collect()
    }

    /// Robot `robot`'s applied wheel speeds at each tick.
    pub fn applied(&self, robot: u32) -> Vec<WheelSpeeds> {
        self.frames.iter().map(|f| f.robots()[robot as usize - 1].applied).collect()
    }

    /// How long the plant spent on each tick, from taking it in to publishing its frame.
    pub fn plant_time(&self) -> Vec<Duration> {
        self.frames.iter().map(|f| Duration::from_nanos(f.sent_ns.saturating_sub(f.tick_received_ns))).collect()
    }

    /// The commands of robot `robot`'s channel the plant took in.
    pub fn taken_on(&self, robot: u32) -> Vec<Taken> {
        self.taken.iter().filter(|t| t.channel.get() == robot).copied().collect()
    }

    pub fn robots(&self) -> u32 {
        self.config.robot_count
    }
}

/// Robot `robot`'s fixed command: distinct per robot, within the wheels' limit, so that a command
/// applied to the wrong robot shows.
pub fn wheels_of(robot: RobotId) -> WheelSpeeds {
    let k = f64::from(robot.get());
    WheelSpeeds::new(0.1 * k, 0.05 + 0.1 * k)
}

/// A law that always says the same.
struct Fixed(WheelSpeeds);

impl Controller for Fixed {
    fn command(&mut self, _: &Sensing, _: &RunConfig) -> WheelSpeeds {
        self.0
    }
}

/// An agent's bus that misbehaves by its [`Part`] and logs what the agent saw and sent.
struct Acting<B> {
    bus: B,
    robots: u32,
    part: Part,
    /// A late command, until the next sample.
    held: Option<WheelCommand>,
    dying: bool,
    log: Arc<Mutex<AgentLog>>,
}

impl<B: AgentBus> Acting<B> {
    fn put(&mut self, c: WheelCommand) -> Result<(), AgentError> {
        lock(&self.log).sent.push(c);
        self.bus.send(c)
    }
}

impl<B: AgentBus> AgentBus for Acting<B> {
    fn next(&mut self, timeout: Duration) -> Result<Step, AgentError> {
        if self.dying {
            return Ok(Step::Terminate);
        }
        let step = self.bus.next(timeout)?;
        if let Step::Sample(s, _) = &step {
            let mut log = lock(&self.log);
            log.samples.push(s.tick);
            log.saw_stop |= s.stop != 0;
            drop(log);
            if s.stop != 0 {
                self.held = None;
            } else if let Some(late) = self.held.take() {
                self.put(late)?;
            }
        }
        Ok(step)
    }

    fn send(&mut self, c: WheelCommand) -> Result<(), AgentError> {
        if self.part.dies_after == Some(c.tick) {
            self.dying = true;
        }
        let act = self.part.act.clone().and_then(|(act, ticks)| ticks.contains(&c.tick).then_some(act));
        match act {
            None => self.put(c),
            Some(Act::Silent) => Ok(()),
            Some(Act::Late) => {
                self.held = Some(c);
                Ok(())
            }
            Some(Act::Nan) => self.put(Fault { kind: FaultKind::Nan, from_tick: 0 }.apply(c, self.robots)),
            Some(Act::Impostor) => self.put(Fault { kind: FaultKind::Impostor, from_tick: 0 }.apply(c, self.robots)),
        }
    }

    fn launcher_alive(&self) -> bool {
        self.bus.launcher_alive()
    }
}

/// The plant's bus, logging every command the plant takes in.
struct Watched<P> {
    bus: P,
    serving: Option<u64>,
    taken: Arc<Mutex<Vec<Taken>>>,
}

impl<P: PlantBus> PlantBus for Watched<P> {
    fn wait(&mut self, timeout: Duration) -> Result<Wake, PlantError> {
        self.bus.wait(timeout)
    }

    fn take_tick(&mut self) -> Result<Option<(Tick, u64)>, PlantError> {
        let t = self.bus.take_tick()?;
        if let Some((tick, _)) = &t {
            self.serving = Some(tick.tick);
        }
        Ok(t)
    }

    fn drain_commands(&mut self, f: &mut dyn FnMut(RobotId, WheelCommand)) -> Result<(), PlantError> {
        let (serving, taken) = (self.serving, &self.taken);
        self.bus.drain_commands(&mut |channel, command| {
            lock(taken).push(Taken { serving, channel, command });
            f(channel, command);
        })
    }

    fn send_sensing(&mut self, robot: RobotId, s: Sensing) -> Result<(), PlantError> {
        self.bus.send_sensing(robot, s)
    }

    fn send_frame(&mut self, f: &Frame) -> Result<(), PlantError> {
        self.bus.send_frame(f)
    }

    fn agents_present(&mut self, present: &mut [bool]) {
        self.bus.agents_present(present);
    }

    fn recheck_agents(&mut self, present: &mut [bool]) {
        self.bus.recheck_agents(present);
    }

    fn launcher_alive(&self) -> bool {
        self.bus.launcher_alive()
    }

    fn now_ns(&self) -> u64 {
        self.bus.now_ns()
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// A process of the case, as its thread reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Who {
    Plant,
    Agent(usize),
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Event {
    Built(Who),
    Ended(Who),
}

/// Reports `Ended` when its thread ends, however (a panic included).
struct EndGuard(mpsc::Sender<Event>, Who);

impl Drop for EndGuard {
    fn drop(&mut self) {
        let _ = self.0.send(Event::Ended(self.1));
    }
}

/// The events of the case's threads.
struct Events {
    rx: mpsc::Receiver<Event>,
    seen: Vec<Event>,
}

impl Events {
    /// Waits until `who` has reported `want`, or ended (then its thread's panic is the test's).
    fn wait_for<T>(&mut self, want: Event, who: Who, thread: &mut Option<JoinHandle<T>>) {
        let until = Instant::now() + LIMIT;
        while !self.seen.contains(&want) {
            if self.seen.contains(&Event::Ended(who)) {
                if let Some(Err(panic)) = thread.take().map(JoinHandle::join) {
                    std::panic::resume_unwind(panic);
                }
                panic!("the {who:?} ended before {want:?}");
            }
            let left = until.saturating_duration_since(Instant::now());
            match self.rx.recv_timeout(left) {
                Ok(e) => self.seen.push(e),
                Err(_) => panic!("no {want:?} within {LIMIT:?}"),
            }
        }
    }
}

/// Ends the case's place however the case ends (a failed assertion included).
struct Place<F: BusPair>(Arc<F>);

impl<F: BusPair> Drop for Place<F> {
    fn drop(&mut self) {
        self.0.clean_up();
    }
}

/// A name no other case uses: `c<pid>-<tag>-<n>`.
fn unique_name(tag: &str) -> String {
    static N: AtomicU32 = AtomicU32::new(0);
    format!("c{}-{tag}-{}", std::process::id(), N.fetch_add(1, Ordering::Relaxed))
}

/// Runs `plan` over transport `F` and returns what was recorded, once every thread has ended and
/// the place is removed (asserted: nothing stale, nothing left).
pub fn run<F: BusPair>(plan: &Plan) -> Record {
    let config = Scenario::default_scenario().run_config(std::process::id());
    let n = config.robot_count as usize;
    let place = Place(Arc::new(F::new(&unique_name(&format!("{}-{}", F::NAME, plan.tag)), &config)));
    let (tx, rx) = mpsc::channel();
    let mut events = Events { rx, seen: Vec::new() };
    let taken = Arc::new(Mutex::new(Vec::new()));

    let mut plant = Some({
        let (pair, tx, taken) = (place.0.clone(), tx.clone(), taken.clone());
        std::thread::spawn(move || {
            let _end = EndGuard(tx.clone(), Who::Plant);
            let bus = Watched { bus: pair.plant(), serving: None, taken };
            let mut cycle = Cycle::new(bus, &config).map_err(|e| e.to_string())?;
            let _ = tx.send(Event::Built(Who::Plant));
            cycle.run().map_err(|e: PlantError| e.to_string())
        })
    });
    let mut launcher = place.0.launcher();
    events.wait_for(Event::Built(Who::Plant), Who::Plant, &mut plant);

    let logs: Vec<_> = (0..n).map(|_| Arc::new(Mutex::new(AgentLog::default()))).collect();
    let mut agents: Vec<_> = (0..n)
        .map(|i| {
            let (pair, tx, log) = (place.0.clone(), tx.clone(), logs[i].clone());
            let part = plan.parts.get(i).cloned().unwrap_or_default();
            let robots = config.robot_count;
            Some(std::thread::spawn(move || {
                let _end = EndGuard(tx.clone(), Who::Agent(i));
                let robot = RobotId::from_index(i);
                let bus = Acting { bus: pair.agent(robot), robots, part, held: None, dying: false, log };
                let _ = tx.send(Event::Built(Who::Agent(i)));
                agents::serve(robot, &config, &mut Fixed(wheels_of(robot)), bus).map_err(|e| e.to_string())
            }))
        })
        .collect();
    for (i, a) in agents.iter_mut().enumerate() {
        events.wait_for(Event::Built(Who::Agent(i)), Who::Agent(i), a);
    }

    let (ticks, frames) = drive(plan, &config, &mut launcher, &mut events);
    launcher.send_tick(Tick::stop(ticks.len() as u64, ticks.len() as f64 * config.dt_s()));

    events.wait_for(Event::Ended(Who::Plant), Who::Plant, &mut None::<JoinHandle<()>>);
    let plant = join(plant);
    let agents = agents
        .iter_mut()
        .enumerate()
        .map(|(i, a)| {
            events.wait_for(Event::Ended(Who::Agent(i)), Who::Agent(i), &mut None::<JoinHandle<()>>);
            join(a.take())
        })
        .collect();
    drop(launcher);

    let stale = place.0.stale();
    place.0.clean_up();
    let remains = place.0.remains();
    assert!(stale.is_empty(), "the ends left behind: {stale:?}");
    assert!(remains.is_empty(), "still there after the clean-up: {remains:?}");
    let taken = lock(&taken).clone();
    Record { config, ticks, frames, plant, agents, logs: logs.iter().map(|l| lock(l).clone()).collect(), taken }
}

/// The launcher's part of `plan`: each tick sent and its frame awaited (a dying agent gone first).
fn drive(
    plan: &Plan,
    config: &RunConfig,
    launcher: &mut impl LauncherEnd,
    events: &mut Events,
) -> (Vec<Tick>, Vec<Frame>) {
    let mut ticks = Vec::new();
    let mut frames = Vec::new();
    for (k, mode) in plan.ticks.iter().enumerate() {
        let k = k as u64;
        // A dying agent is gone before the next tick.
        for (i, part) in plan.parts.iter().enumerate() {
            if part.dies_after.is_some_and(|d| d < k) {
                events.wait_for(Event::Ended(Who::Agent(i)), Who::Agent(i), &mut None::<JoinHandle<()>>);
            }
        }
        let now = monotonic_ns();
        let deadline = match mode {
            Mode::Lockstep => 0,
            Mode::Realtime(window) => now + window.as_nanos() as u64,
        };
        let tick = Tick::new(k, k as f64 * config.dt_s(), deadline, now);
        launcher.send_tick(tick);
        let frame = launcher.await_frame(k, LIMIT).unwrap_or_else(|| panic!("no frame of tick {k} within {LIMIT:?}"));
        ticks.push(tick);
        frames.push(frame);
    }
    (ticks, frames)
}

fn join<T>(thread: Option<JoinHandle<T>>) -> T {
    match thread.expect("joined once").join() {
        Ok(t) => t,
        Err(panic) => std::panic::resume_unwind(panic),
    }
}
