//! An in-memory transport for tests, [`MemNet`]: the plant's end ([`MemBus`], a [`PlantBus`]),
//! every agent's ([`MemAgentBus`], an [`AgentBus`]) and the launcher's ([`MemLauncher`]) on one
//! shared state in one process. Built with the `testing` feature (and in this crate's own tests).
//!
//! Two ways to use it:
//! - **Real ends** ([`MemNet::new`]): each end used from its own thread, on CLOCK_MONOTONIC, as the
//!   processes of a run would. The conformance suite (`bench`) runs it beside iceoryx2, the socket
//!   transports and the futex board.
//! - **Scripted** ([`MemNet::scripted`]): the launcher hands out one tick per frame and the agents
//!   are a [`Responder`] called as their sample is sent; the clock is virtual and moves only when
//!   the plant waits. The cycle's unit tests use it: deadlines, late commands and the watchdog in
//!   virtual time, with no sleeping and no thread.
//!
//! A command travels on the channel of the robot whose end sent it (the robot a scripted answer
//! is for), whatever robot it names, as over iceoryx2's per-robot services.

use crate::error::PlantError;
use crate::bus::PlantBus;
use agents::{AgentBus, AgentError, Step};
use ipc::{Wake, monotonic_ns};
use messages::agent_to_plant::WheelCommand;
use messages::launch_to_plant::Tick;
use messages::plant_to_agent::Sensing;
use messages::plant_to_launch::Frame;
use messages::{RobotId, WheelSpeeds};
use std::collections::VecDeque;
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

/// A scripted agent's answer to a sample: the wheel speeds and how long after the sample (ns) the
/// command arrives; `None`: no answer.
pub type Responder = Box<dyn FnMut(RobotId, &Sensing) -> Option<(WheelSpeeds, u64)> + Send>;

/// Where the scripted clock starts, ns.
pub const SCRIPT_START_NS: u64 = 1_000_000_000;

/// One in-memory network: a plant, agents and a launcher (or a script of them).
#[derive(Clone)]
pub struct MemNet {
    shared: Arc<Shared>,
}

struct Shared {
    state: Mutex<State>,
    /// Rung on every change; each end waits on it for what concerns it.
    bell: Condvar,
}

struct State {
    /// The scripted clock, ns; `None`: CLOCK_MONOTONIC.
    virtual_ns: Option<u64>,
    ticks: VecDeque<Tick>,
    /// Each robot's samples not yet taken by its agent.
    sensing: Vec<VecDeque<Sensing>>,
    /// Commands on their way: when each arrives, the channel it travels on, the command.
    commands: Vec<(u64, RobotId, WheelCommand)>,
    /// Frames not yet taken by the launcher.
    frames: VecDeque<Frame>,
    /// Every frame the plant published, in order.
    published: Vec<Frame>,
    /// Which robots have an agent end (or, scripted, an agent that answers).
    agents: Vec<bool>,
    plant: bool,
    launcher: bool,
    script: Option<Script>,
}

/// The scripted launcher and agents.
struct Script {
    ticks: VecDeque<Tick>,
    /// Ticks handed to the plant so far.
    handed: usize,
    /// Realtime: each tick's deadline this long after the plant takes it. `None`: as scripted.
    deadline_after_ns: Option<u64>,
    respond: Responder,
    /// From this tick on, this robot's agent stamps its commands with the next robot's id.
    impostor_from: Option<(RobotId, u64)>,
}

impl State {
    fn now_ns(&self) -> u64 {
        self.virtual_ns.unwrap_or_else(monotonic_ns)
    }

    /// Whether the plant has something to take: a tick, or a command that has arrived.
    fn plant_pending(&self, now: u64) -> bool {
        let scripted_tick = self.script.as_ref().is_some_and(|s| self.published.len() >= s.handed);
        scripted_tick || !self.ticks.is_empty() || self.commands.iter().any(|(t, ..)| *t <= now)
    }
}

impl MemNet {
    /// A network of `robots` robots whose ends are all real, on CLOCK_MONOTONIC.
    pub fn new(robots: usize) -> Self {
        Self::with_state(State {
            virtual_ns: None,
            ticks: VecDeque::new(),
            sensing: vec![VecDeque::new(); robots],
            commands: Vec::new(),
            frames: VecDeque::new(),
            published: Vec::new(),
            agents: vec![false; robots],
            plant: false,
            launcher: false,
            script: None,
        })
    }

    /// A scripted network: the launcher hands the plant `ticks` one per frame (then a stop), the
    /// agents of the robots marked in `present` answer through `respond`, and the clock is
    /// virtual, from [`SCRIPT_START_NS`].
    pub fn scripted(ticks: impl IntoIterator<Item = Tick>, present: Vec<bool>, respond: Responder) -> Self {
        let net = Self::new(present.len());
        {
            let mut s = net.lock();
            s.virtual_ns = Some(SCRIPT_START_NS);
            s.agents = present;
            s.script = Some(Script {
                ticks: ticks.into_iter().collect(),
                handed: 0,
                deadline_after_ns: None,
                respond,
                impostor_from: None,
            });
        }
        net
    }

    fn with_state(state: State) -> Self {
        Self { shared: Arc::new(Shared { state: Mutex::new(state), bell: Condvar::new() }) }
    }

    /// Scripted: each tick becomes realtime, with its deadline `after_ns` after the plant takes it.
    pub fn with_deadline_after(self, after_ns: u64) -> Self {
        if let Some(s) = self.lock().script.as_mut() {
            s.deadline_after_ns = Some(after_ns);
        }
        self
    }

    /// Scripted: from tick `from` on, `robot`'s agent stamps its commands with the next robot's id.
    pub fn with_impostor(self, robot: RobotId, from: u64) -> Self {
        if let Some(s) = self.lock().script.as_mut() {
            s.impostor_from = Some((robot, from));
        }
        self
    }

    fn lock(&self) -> MutexGuard<'_, State> {
        self.shared.state.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// The plant's end.
    pub fn plant(&self) -> MemBus {
        self.lock().plant = true;
        MemBus { net: self.clone() }
    }

    /// Robot `robot`'s agent end; the plant sees the agent from now until the end is dropped.
    pub fn agent(&self, robot: RobotId) -> MemAgentBus {
        let mut s = self.lock();
        if let Some(a) = s.agents.get_mut(robot.index()) {
            *a = true;
        }
        drop(s);
        self.shared.bell.notify_all();
        MemAgentBus { net: self.clone(), robot }
    }

    /// The launcher's end: ticks out, frames in.
    pub fn launcher(&self) -> MemLauncher {
        self.lock().launcher = true;
        MemLauncher { net: self.clone() }
    }

    /// Every frame the plant published, in order.
    pub fn published(&self) -> Vec<Frame> {
        self.lock().published.clone()
    }

    /// The network's clock now, ns (the scripted one, or CLOCK_MONOTONIC).
    pub fn now_ns(&self) -> u64 {
        self.lock().now_ns()
    }

    /// How many ends (plant, launcher, agents) are open now.
    pub fn open_ends(&self) -> usize {
        let s = self.lock();
        usize::from(s.plant)
            + usize::from(s.launcher)
            + if s.script.is_some() { 0 } else { s.agents.iter().filter(|a| **a).count() }
    }

    /// Waits on the bell until `ready` holds or `timeout` passes (real clock); returns the guard.
    fn wait_until<'a>(
        &'a self,
        mut s: MutexGuard<'a, State>,
        timeout: Duration,
        ready: impl Fn(&State) -> bool,
    ) -> MutexGuard<'a, State> {
        let until = Instant::now() + timeout;
        while !ready(&s) {
            let left = until.saturating_duration_since(Instant::now());
            if left.is_zero() {
                break;
            }
            s = self.shared.bell.wait_timeout(s, left).unwrap_or_else(PoisonError::into_inner).0;
        }
        s
    }

    fn ring(&self) {
        self.shared.bell.notify_all();
    }
}

/// The plant's end of a [`MemNet`].
pub struct MemBus {
    net: MemNet,
}

impl MemBus {
    /// The network this end is on.
    pub fn net(&self) -> &MemNet {
        &self.net
    }
}

impl Drop for MemBus {
    fn drop(&mut self) {
        self.net.lock().plant = false;
        self.net.ring();
    }
}

impl PlantBus for MemBus {
    fn wait(&mut self, timeout: Duration) -> Result<Wake, PlantError> {
        let mut s = self.net.lock();
        let now = s.now_ns();
        if s.plant_pending(now) {
            return Ok(Wake::Ready);
        }
        if let Some(v) = s.virtual_ns {
            // Time jumps to the next arrival, or by the whole timeout.
            let until = v + timeout.as_nanos() as u64;
            let next = s.commands.iter().map(|(t, ..)| *t).filter(|t| *t > v).min();
            s.virtual_ns = Some(next.map_or(until, |t| t.min(until)));
            return Ok(Wake::Ready);
        }
        drop(self.net.wait_until(s, timeout, |s| s.plant_pending(monotonic_ns())));
        Ok(Wake::Ready)
    }

    fn take_tick(&mut self) -> Result<Option<(Tick, u64)>, PlantError> {
        let mut s = self.net.lock();
        let now = s.now_ns();
        let published = s.published.len();
        if let Some(script) = s.script.as_mut() {
            // One tick per frame, as a launcher sends them; a stop once the script is done.
            if published < script.handed {
                return Ok(None);
            }
            script.handed += 1;
            let mut t = script.ticks.pop_front().unwrap_or(Tick::stop(u64::MAX, 0.0));
            if let Some(after) = script.deadline_after_ns {
                t.command_deadline_ns = now + after;
            }
            return Ok(Some((t, now)));
        }
        let newest = s.ticks.drain(..).next_back();
        Ok(newest.map(|t| (t, now)))
    }

    fn drain_commands(&mut self, f: &mut dyn FnMut(RobotId, WheelCommand)) -> Result<(), PlantError> {
        let mut s = self.net.lock();
        let now = s.now_ns();
        s.commands.retain(|(t, robot, c)| {
            let arrived = *t <= now;
            if arrived {
                f(*robot, *c);
            }
            !arrived
        });
        Ok(())
    }

    fn send_sensing(&mut self, robot: RobotId, sample: Sensing) -> Result<(), PlantError> {
        let mut s = self.net.lock();
        let now = s.now_ns();
        let Some(present) = s.agents.get(robot.index()).copied() else { return Ok(()) };
        if let Some(script) = s.script.as_mut() {
            if sample.stop != 0 || !present {
                return Ok(());
            }
            if let Some((wheels, delay)) = (script.respond)(robot, &sample) {
                let impostor = script.impostor_from.is_some_and(|(r, k)| r == robot && sample.tick >= k);
                let c = WheelCommand {
                    tick: sample.tick,
                    robot_id: robot.get() + u32::from(impostor),
                    _reserved: 0,
                    wheels,
                    sensing_sent_ns: sample.sent_ns,
                    sensing_received_ns: sample.sent_ns,
                    sent_ns: now + delay,
                };
                s.commands.push((now + delay, robot, c));
            }
            return Ok(());
        }
        // An agent that is not there misses its sample, as over iceoryx2.
        if present {
            s.sensing[robot.index()].push_back(sample);
            drop(s);
            self.net.ring();
        }
        Ok(())
    }

    fn send_frame(&mut self, f: &Frame) -> Result<(), PlantError> {
        let mut s = self.net.lock();
        s.published.push(*f);
        if s.launcher {
            s.frames.push_back(*f);
        }
        drop(s);
        self.net.ring();
        Ok(())
    }

    fn agents_present(&mut self, present: &mut [bool]) {
        let s = self.net.lock();
        for (p, a) in present.iter_mut().zip(s.agents.iter().chain(std::iter::repeat(&false))) {
            *p = *a;
        }
    }

    fn launcher_alive(&self) -> bool {
        let s = self.net.lock();
        s.launcher || s.script.is_some()
    }

    fn now_ns(&self) -> u64 {
        self.net.now_ns()
    }
}

/// An agent's end of a [`MemNet`] (real clock only).
pub struct MemAgentBus {
    net: MemNet,
    robot: RobotId,
}

impl Drop for MemAgentBus {
    fn drop(&mut self) {
        let mut s = self.net.lock();
        if let Some(a) = s.agents.get_mut(self.robot.index()) {
            *a = false;
            s.sensing[self.robot.index()].clear();
        }
        drop(s);
        self.net.ring();
    }
}

impl AgentBus for MemAgentBus {
    fn next(&mut self, timeout: Duration) -> Result<Step, AgentError> {
        let i = self.robot.index();
        let s = self.net.lock();
        let mut s = self.net.wait_until(s, timeout, |s| s.sensing.get(i).is_some_and(|q| !q.is_empty()));
        let now = s.now_ns();
        let newest = s.sensing.get_mut(i).and_then(|q| q.drain(..).next_back());
        Ok(newest.map_or(Step::Idle, |sample| Step::Sample(sample, now)))
    }

    fn send(&mut self, command: WheelCommand) -> Result<(), AgentError> {
        let mut s = self.net.lock();
        let now = s.now_ns();
        s.commands.push((now, self.robot, command));
        drop(s);
        self.net.ring();
        Ok(())
    }

    fn launcher_alive(&self) -> bool {
        self.net.lock().launcher
    }
}

/// The launcher's end of a [`MemNet`] (real clock only).
pub struct MemLauncher {
    net: MemNet,
}

impl MemLauncher {
    pub fn send_tick(&self, tick: Tick) {
        self.net.lock().ticks.push_back(tick);
        self.net.ring();
    }

    /// The frame of tick `k`, waiting up to `limit`; frames of other ticks are dropped.
    pub fn await_frame(&self, k: u64, limit: Duration) -> Option<Frame> {
        let s = self.net.lock();
        let mut s = self.net.wait_until(s, limit, |s| s.frames.iter().any(|f| f.tick == k));
        let at = s.frames.iter().position(|f| f.tick == k)?;
        let frame = s.frames.get(at).copied();
        s.frames.drain(..=at);
        frame
    }
}

impl Drop for MemLauncher {
    fn drop(&mut self) {
        self.net.lock().launcher = false;
        self.net.ring();
    }
}
