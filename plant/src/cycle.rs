//! The plant's cycle over any [`PlantBus`]: per tick, which agents to expect, send the sensing,
//! collect the commands, step the world, publish the frame.

use crate::error::PlantError;
use crate::bus::PlantBus;
use crate::models::ModelFault;
use crate::world::World;
use ipc::Wake;
use messages::RobotId;
use messages::WheelSpeeds;
use messages::agent_to_plant::WheelCommand;
use messages::launch_to_all::RunConfig;
use messages::launch_to_plant::Tick;
use messages::plant_to_agent::Sensing;
use messages::plant_to_launch::CommandSource;
use std::time::Duration;

/// Lockstep mode: the longest the plant waits for a command before it counts it missing.
pub const LOCKSTEP_COMMAND_TIMEOUT: Duration = Duration::from_secs(2);
/// Lockstep: how long the plant waits for a missing command before it checks the agent's liveness.
pub const LIVENESS_SLICE: Duration = Duration::from_millis(5);
/// How long the plant waits for a tick before it checks that its launcher is still there.
const IDLE_CHECK: Duration = Duration::from_millis(500);

/// The plant's loop: one [`World`] driven by the ticks that arrive on a bus.
pub struct Cycle<B: PlantBus> {
    bus: B,
    world: World,
    /// Whose command this tick waits for (lockstep: live agents only; realtime: everyone's).
    expected: Vec<bool>,
    /// This tick's command of each robot, once in.
    pending: Vec<Option<WheelSpeeds>>,
    /// Each robot's (plant → agent, agent → plant) latency of this tick, ns.
    latency: Vec<(u64, u64)>,
    /// The commands of one drain, with the robot whose channel each came on (kept to avoid an
    /// allocation per tick).
    inbox: Vec<(RobotId, WheelCommand)>,
    /// Robots with a command refused this tick.
    rejected: Vec<bool>,
    /// This tick's command of each robot as it came (fresh or refused), before the saturation.
    commanded: Vec<WheelSpeeds>,
    /// The sample each robot was sent this tick (recorded in the frame, for replay).
    sent: Vec<Sensing>,
    /// The kinds of refusal already logged, per robot (the log names the first of each kind).
    logged: Vec<[bool; 2]>,
}

/// Why the plant refused a command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rejection {
    /// A wheel speed is NaN or infinite.
    NotFinite { left_mps: f64, right_mps: f64 },
    /// It came on robot `channel`'s service but names robot `claimed`.
    WrongRobot { claimed: u32 },
}

impl Rejection {
    /// Checks a command that came on `channel`'s service.
    pub fn check(channel: RobotId, c: &WheelCommand) -> Option<Self> {
        if c.robot_id != channel.get() {
            return Some(Self::WrongRobot { claimed: c.robot_id });
        }
        let w = c.wheels;
        (!(w.left_mps.is_finite() && w.right_mps.is_finite()))
            .then_some(Self::NotFinite { left_mps: w.left_mps, right_mps: w.right_mps })
    }

    fn kind(self) -> usize {
        match self {
            Self::NotFinite { .. } => 0,
            Self::WrongRobot { .. } => 1,
        }
    }
}

impl std::fmt::Display for Rejection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NotFinite { left_mps, right_mps } => {
                write!(f, "wheel speeds ({left_mps}, {right_mps}) m/s are not finite")
            }
            Self::WrongRobot { claimed } => write!(f, "it is stamped with robot {claimed}'s id"),
        }
    }
}

impl<B: PlantBus> Cycle<B> {
    pub fn new(mut bus: B, config: &RunConfig) -> Result<Self, PlantError> {
        let n = config.robot_count as usize;
        let link = bus.model_link();
        Ok(Self {
            bus,
            world: World::with_link(config, link)?,
            expected: vec![true; n],
            pending: vec![None; n],
            latency: vec![(0, 0); n],
            inbox: Vec::with_capacity(4 * n),
            rejected: vec![false; n],
            commanded: vec![WheelSpeeds::ZERO; n],
            sent: vec![Sensing::default(); n],
            logged: vec![[false; 2]; n],
        })
    }

    /// The bus, for tests that look at what was sent.
    pub fn bus(&self) -> &B {
        &self.bus
    }

    /// Runs ticks until the stop tick, SIGINT/SIGTERM, or the launcher's disappearance.
    pub fn run(&mut self) -> Result<(), PlantError> {
        while let Some((tick, received_ns)) = self.next_tick()? {
            if tick.stop != 0 {
                return self.send_stop(&tick);
            }
            let lockstep = tick.command_deadline_ns == 0;
            self.expect_agents(lockstep);
            self.send_sensing(&tick)?;
            if !self.collect_commands(&tick, received_ns, lockstep)? {
                return Ok(());
            }
            if !self.step_and_publish(&tick, received_ns)? {
                return Ok(());
            }
        }
        Ok(())
    }

    /// Waits for the next tick; `None` when the plant should end (SIGINT/SIGTERM, launcher gone).
    fn next_tick(&mut self) -> Result<Option<(Tick, u64)>, PlantError> {
        loop {
            if self.bus.wait(IDLE_CHECK)? == Wake::Terminate {
                return Ok(None);
            }
            if let Some(t) = self.bus.take_tick()? {
                return Ok(Some(t));
            }
            // Commands that came too late for their tick wake us too: drop them.
            self.bus.drain_commands(&mut |_, _| ())?;
            if !self.bus.launcher_alive() {
                return Ok(None);
            }
        }
    }

    /// The end of the run: every agent is told, then the plant leaves.
    fn send_stop(&mut self, tick: &Tick) -> Result<(), PlantError> {
        self.world.end(tick.tick);
        for robot in RobotId::all(self.world.robot_count()) {
            let s = self.world.sensing(robot.get(), tick.tick, tick.time_s);
            self.bus.send_sensing(robot, Sensing { stop: 1, ..s })?;
        }
        Ok(())
    }

    /// Lockstep waits only for agents that are alive and subscribed when their sample goes out;
    /// the watchdog covers the others (a dead agent must never stall a lockstep run). Realtime
    /// waits for everyone until the deadline.
    fn expect_agents(&mut self, lockstep: bool) {
        if lockstep {
            self.bus.agents_present(&mut self.expected);
        } else {
            self.expected.iter_mut().for_each(|e| *e = true);
        }
    }

    fn send_sensing(&mut self, tick: &Tick) -> Result<(), PlantError> {
        for robot in RobotId::all(self.world.robot_count()) {
            let mut sample = self.world.sensing(robot.get(), tick.tick, tick.time_s);
            sample.sent_ns = self.bus.now_ns();
            self.sent[robot.index()] = sample;
            self.bus.send_sensing(robot, sample)?;
        }
        Ok(())
    }

    /// Collects this tick's commands until every expected one is in or the deadline passes.
    /// False: SIGINT/SIGTERM came while waiting.
    fn collect_commands(&mut self, tick: &Tick, received_ns: u64, lockstep: bool) -> Result<bool, PlantError> {
        self.pending.iter_mut().for_each(|p| *p = None);
        self.rejected.iter_mut().for_each(|r| *r = false);
        self.commanded.iter_mut().for_each(|c| *c = WheelSpeeds::ZERO);
        let deadline_ns = if lockstep {
            self.bus.now_ns() + LOCKSTEP_COMMAND_TIMEOUT.as_nanos() as u64
        } else {
            realtime_deadline_ns(tick, received_ns)
        };
        let mut missing = self.expected.iter().filter(|e| **e).count();
        // No sched_yield here to let the agents just woken answer first: on one core it saved a
        // plant wake-up per cycle (15 % of the cycle), but on a loaded machine it handed the CPU
        // to whatever else was runnable for a whole slice every tick (BENCHMARKS.md, run D).
        // Wait first, then read: a command already in makes the wait return at once.
        while missing > 0 {
            let now = self.bus.now_ns();
            if now >= deadline_ns {
                // What is in by now counts, even when the plant only looks now (it was paused).
                self.take_commands(tick.tick)?;
                break;
            }
            let left = Duration::from_nanos(deadline_ns - now);
            let slice = if lockstep { LIVENESS_SLICE.min(left) } else { left };
            if self.bus.wait(slice)? == Wake::Terminate {
                return Ok(false);
            }
            let arrived = self.take_commands(tick.tick)?;
            missing -= arrived;
            if lockstep && arrived == 0 && self.bus.now_ns() >= now + slice.as_nanos() as u64 {
                missing -= self.forget_dead_agents();
            }
        }
        Ok(true)
    }

    /// Takes the commands that arrived; returns how many of the expected ones are now in.
    fn take_commands(&mut self, tick: u64) -> Result<usize, PlantError> {
        let mut arrived = 0;
        let inbox = &mut self.inbox;
        self.bus.drain_commands(&mut |r, c| inbox.push((r, c)))?;
        let now = self.bus.now_ns();
        let n = self.pending.len();
        let mut inbox = std::mem::take(&mut self.inbox);
        for (robot, c) in inbox.drain(..) {
            let i = robot.index();
            // The first answer of a robot for this tick counts, good or bad.
            if i >= n || c.tick != tick || self.pending[i].is_some() || self.rejected[i] {
                continue;
            }
            if let Some(why) = Rejection::check(robot, &c) {
                self.commanded[i] = c.wheels;
                self.reject(robot, tick, why);
                // Its agent answered (badly): lockstep waits no longer for it.
                if self.expected[i] {
                    arrived += 1;
                } else {
                    self.expected[i] = true;
                }
                continue;
            }
            let (pending, expected, latency) = (&mut self.pending, &mut self.expected, &mut self.latency);
            pending[i] = Some(c.wheels);
            self.commanded[i] = c.wheels;
            if expected[i] {
                arrived += 1;
            } else {
                expected[i] = true;
            }
            latency[i] = (c.sensing_received_ns.saturating_sub(c.sensing_sent_ns), now.saturating_sub(c.sent_ns));
        }
        self.inbox = inbox;
        Ok(arrived)
    }

    /// Refuses robot `robot`'s command of `tick`; the log names the first refusal of each kind.
    fn reject(&mut self, robot: RobotId, tick: u64, why: Rejection) {
        self.rejected[robot.index()] = true;
        let logged = &mut self.logged[robot.index()][why.kind()];
        if !*logged {
            *logged = true;
            eprintln!(
                "plant: tick {tick}: rejected robot {robot}'s command: {why} (further such are counted, not logged)"
            );
        }
    }

    /// Nothing came for a while: stops expecting the missing agents that have died. Returns how
    /// many it stopped expecting.
    fn forget_dead_agents(&mut self) -> usize {
        let mut present = vec![false; self.expected.len()];
        self.bus.recheck_agents(&mut present);
        let mut forgotten = 0;
        for (i, e) in self.expected.iter_mut().enumerate() {
            if *e && self.pending[i].is_none() && !self.rejected[i] && !present[i] {
                *e = false;
                forgotten += 1;
            }
        }
        forgotten
    }

    /// Steps the world and publishes the frame. False: SIGINT/SIGTERM came while an external
    /// model's reply was awaited. A failed model step is an error: the run ends without the
    /// tick's frame.
    fn step_and_publish(&mut self, tick: &Tick, tick_received_ns: u64) -> Result<bool, PlantError> {
        let mut frame = match self.world.step(tick.tick, tick.time_s, &self.pending) {
            Ok(frame) => frame,
            Err(ModelFault::Interrupted) => return Ok(false),
            // Not told the run is over: the launcher, which sees the plant fail, ends it.
            Err(fault) => return Err(fault.into()),
        };
        for (i, r) in frame.robots.iter_mut().take(self.pending.len()).enumerate() {
            r.commanded = self.commanded[i];
            frame.sensing[i] = self.sent[i];
            if self.pending[i].is_some() {
                (r.sensing_latency_ns, r.command_latency_ns) = self.latency[i];
            } else if self.rejected[i] {
                r.command = CommandSource::Rejected as u8;
            }
        }
        frame.tick_received_ns = tick_received_ns;
        frame.sent_ns = self.bus.now_ns();
        self.bus.send_frame(&frame)?;
        Ok(true)
    }
}

/// The deadline of a realtime tick's commands: the launcher's, or, for a tick that reached the
/// plant only after it (the plant was paused), as long a window from its arrival as the launcher
/// gave from sending it, so that a pause of the plant does not count against the agents.
pub fn realtime_deadline_ns(tick: &Tick, received_ns: u64) -> u64 {
    if received_ns < tick.command_deadline_ns {
        return tick.command_deadline_ns;
    }
    received_ns + tick.command_deadline_ns.saturating_sub(tick.sent_ns)
}

#[cfg(test)]
mod tests;
