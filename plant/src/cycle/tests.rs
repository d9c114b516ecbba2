//! The plant's cycle in-process, on an in-memory bus with a fake clock: the watchdog, late
//! commands, and lockstep waiting only for live agents.

use super::*;
use messages::plant_to_launch::{CommandSource, Frame};
use scenario::Scenario;
use std::collections::VecDeque;

const MS: u64 = 1_000_000;

/// An agent's answer to a sample: the wheel speeds, and how long after the sample it arrives.
type Responder = Box<dyn FnMut(RobotId, &Sensing) -> Option<(WheelSpeeds, u64)>>;

/// A bus whose clock moves only when the cycle waits, and whose agents answer by a script.
struct MemBus {
    now_ns: u64,
    ticks: VecDeque<Tick>,
    /// Commands on their way, with when they arrive.
    in_flight: Vec<(u64, WheelCommand)>,
    respond: Responder,
    present: Vec<bool>,
    frames: Vec<Frame>,
    waits_for_tick: usize,
    /// Realtime: each tick's command deadline, this long after it arrives. None: lockstep.
    deadline_after_ns: Option<u64>,
    /// From this tick on, this robot's agent stamps its commands with the next robot's id.
    impostor_from: Option<(RobotId, u64)>,
}

impl MemBus {
    fn new(ticks: impl IntoIterator<Item = Tick>, present: Vec<bool>, respond: Responder) -> Self {
        Self {
            now_ns: 1_000 * MS,
            ticks: ticks.into_iter().collect(),
            in_flight: Vec::new(),
            respond,
            present,
            frames: Vec::new(),
            waits_for_tick: 0,
            deadline_after_ns: None,
            impostor_from: None,
        }
    }
}

impl PlantBus for MemBus {
    fn wait(&mut self, timeout: Duration) -> Result<Wake, PlantError> {
        if self.frames.len() >= self.waits_for_tick {
            return Ok(Wake::Ready); // the next tick is there
        }
        let until = self.now_ns + timeout.as_nanos() as u64;
        let next = self.in_flight.iter().map(|(t, _)| *t).filter(|t| *t > self.now_ns).min();
        if !self.in_flight.iter().any(|(t, _)| *t <= self.now_ns) {
            self.now_ns = next.map_or(until, |t| t.min(until));
        }
        Ok(Wake::Ready)
    }

    fn take_tick(&mut self) -> Result<Option<(Tick, u64)>, PlantError> {
        // One tick per frame, as the launcher sends them; a stop once the script is done.
        if self.frames.len() < self.waits_for_tick {
            return Ok(None);
        }
        self.waits_for_tick += 1;
        let mut t = self.ticks.pop_front().unwrap_or(Tick::stop(u64::MAX, 0.0));
        if let Some(after) = self.deadline_after_ns {
            t.command_deadline_ns = self.now_ns + after;
        }
        Ok(Some((t, self.now_ns)))
    }

    fn drain_commands(&mut self, f: &mut dyn FnMut(RobotId, WheelCommand)) -> Result<(), PlantError> {
        let now = self.now_ns;
        self.in_flight.retain(|(t, c)| {
            if *t <= now {
                f(RobotId::from_index(c._reserved as usize), *c);
                false
            } else {
                true
            }
        });
        Ok(())
    }

    fn send_sensing(&mut self, robot: RobotId, s: Sensing) -> Result<(), PlantError> {
        if s.stop == 0
            && let Some((wheels, delay)) = (self.respond)(robot, &s)
        {
            let impostor = self.impostor_from.is_some_and(|(r, k)| r == robot && s.tick >= k);
            let c = WheelCommand {
                tick: s.tick,
                robot_id: robot.get() + u32::from(impostor),
                _reserved: robot.index() as u32, // the channel it travels on
                wheels,
                sensing_sent_ns: s.sent_ns,
                sensing_received_ns: s.sent_ns,
                sent_ns: self.now_ns + delay,
            };
            self.in_flight.push((self.now_ns + delay, c));
        }
        Ok(())
    }

    fn send_frame(&mut self, f: &Frame) -> Result<(), PlantError> {
        self.frames.push(*f);
        Ok(())
    }

    fn agents_present(&mut self, present: &mut [bool]) {
        present.copy_from_slice(&self.present);
    }

    fn recheck_agents(&mut self, present: &mut [bool]) {
        present.copy_from_slice(&self.present);
    }

    fn launcher_alive(&self) -> bool {
        true
    }

    fn now_ns(&self) -> u64 {
        self.now_ns
    }
}

fn config() -> RunConfig {
    Scenario::default_scenario().run_config(1)
}

fn realtime(bus: MemBus, ticks: u64) -> MemBus {
    MemBus { deadline_after_ns: Some(25 * MS), ticks: lockstep_ticks(ticks).into(), ..bus }
}

fn lockstep_ticks(n: u64) -> Vec<Tick> {
    (0..n).map(|k| Tick { sent_ns: 0, ..Tick::new(k, k as f64 * 0.05, 0, 0) }).collect()
}

fn sources(frames: &[Frame], robot: usize) -> Vec<CommandSource> {
    frames.iter().filter_map(|f| CommandSource::from_u8(f.robots()[robot].command)).collect()
}

const W: WheelSpeeds = WheelSpeeds { left_mps: 0.3, right_mps: 0.4 };

#[test]
fn a_silent_agent_is_held_for_hold_ticks_then_stopped() {
    // Robot 2 answers only tick 0; realtime, deadlines 25 ms after each tick.
    let respond: Responder = Box::new(|r, s| (r.get() != 2 || s.tick == 0).then_some((W, MS)));
    let mut cycle = Cycle::new(realtime(MemBus::new([], vec![true; 3], respond), 5), &config()).unwrap();
    cycle.run().unwrap();
    let frames = &cycle.bus.frames;
    assert_eq!(frames.len(), 5);
    use CommandSource::*;
    assert_eq!(sources(frames, 1), [Fresh, Held, Held, Stopped, Stopped]);
    assert_eq!(sources(frames, 0), [Fresh; 5]);
    assert_eq!(frames[2].robots()[1].applied, frames[0].robots()[1].applied, "held = the last applied command");
    assert_eq!(frames[3].robots()[1].applied, WheelSpeeds::ZERO);
}

#[test]
fn a_command_after_the_deadline_is_dropped() {
    // Robot 3 answers 30 ms after its sample, the deadline is 25 ms after the tick.
    let respond: Responder = Box::new(|r, _| Some((W, if r.get() == 3 { 30 * MS } else { MS })));
    let mut cycle = Cycle::new(realtime(MemBus::new([], vec![true; 3], respond), 3), &config()).unwrap();
    cycle.run().unwrap();
    use CommandSource::*;
    // Tick 0 holds the robot's start command (zero wheels); the late answers never count.
    assert_eq!(sources(&cycle.bus.frames, 2), [Held, Held, Stopped]);
    assert_eq!(sources(&cycle.bus.frames, 0), [Fresh; 3]);
}

#[test]
fn lockstep_waits_only_for_live_agents() {
    // Robot 2's agent is not there: the plant must not wait the 2 s lockstep timeout for it.
    let respond: Responder = Box::new(|r, _| (r.get() != 2).then_some((W, MS)));
    let mut cycle = Cycle::new(MemBus::new(lockstep_ticks(4), vec![true, false, true], respond), &config()).unwrap();
    let start = cycle.bus.now_ns;
    cycle.run().unwrap();
    let frames = &cycle.bus.frames;
    assert_eq!(frames.len(), 4);
    assert!(cycle.bus.now_ns - start < 10 * MS, "waited {} ms", (cycle.bus.now_ns - start) / MS);
    use CommandSource::*;
    assert_eq!(sources(frames, 1), [Held, Held, Stopped, Stopped]);
    assert_eq!(sources(frames, 2), [Fresh; 4]);
}

#[test]
fn lockstep_waits_for_a_live_agent_up_to_the_timeout() {
    // Robot 1 is alive but answers 100 ms late: lockstep waits for it (the command is fresh).
    let respond: Responder = Box::new(|r, _| Some((W, if r.get() == 1 { 100 * MS } else { MS })));
    let mut cycle = Cycle::new(MemBus::new(lockstep_ticks(2), vec![true; 3], respond), &config()).unwrap();
    cycle.run().unwrap();
    use CommandSource::*;
    assert_eq!(sources(&cycle.bus.frames, 0), [Fresh, Fresh]);
    let applied = cycle.bus.frames[1].robots()[0].applied;
    assert_eq!(applied, messages::WheelSpeeds::from(math::kinematics::saturate_each(W.into(), 0.7)));
}

#[test]
fn nan_and_impostor_commands_are_rejected_and_the_others_drive_on() {
    // From tick 2, robot 2's agent sends NaN (ticks 2, 3) and then stamps robot 3's id (ticks 4, 5).
    let respond: Responder = Box::new(|r, s| {
        let w = if r.get() == 2 && (2..4).contains(&s.tick) { WheelSpeeds::new(f64::NAN, 0.1) } else { W };
        Some((w, MS))
    });
    let mut bus = MemBus::new(lockstep_ticks(6), vec![true; 3], respond);
    bus.impostor_from = Some((RobotId::from_index(1), 4));
    let mut cycle = Cycle::new(bus, &config()).unwrap();
    cycle.run().unwrap();
    let frames = &cycle.bus.frames;
    use CommandSource::*;
    assert_eq!(sources(frames, 1), [Fresh, Fresh, Rejected, Rejected, Rejected, Rejected]);
    assert_eq!(sources(frames, 0), [Fresh; 6]);
    assert_eq!(sources(frames, 2), [Fresh; 6], "robot 3 drives on its own agent's commands only");
    // Held for hold_ticks (2), then stopped; every pose finite.
    assert_eq!(frames[3].robots()[1].applied, frames[1].robots()[1].applied);
    assert_eq!(frames[4].robots()[1].applied, WheelSpeeds::ZERO);
    assert!(frames.iter().all(|f| f.robots().iter().all(|r| r.pose.x_m.is_finite() && r.pose.theta_rad.is_finite())));
    // Lockstep did not wait out the timeout for the bad answers.
    assert!(cycle.bus.now_ns - 1_000 * MS < 100 * MS);
}

#[test]
fn a_tick_that_arrives_after_its_deadline_gets_its_window_from_its_arrival() {
    let mut t = Tick::new(7, 0.35, 0, 0);
    t.sent_ns = 1_000 * MS;
    t.command_deadline_ns = 1_025 * MS;
    // On time: the launcher's deadline.
    assert_eq!(realtime_deadline_ns(&t, 1_000 * MS + 20_000), 1_025 * MS);
    assert_eq!(realtime_deadline_ns(&t, 1_024 * MS), 1_025 * MS);
    // The plant was paused and takes the tick 1.5 s later: 25 ms from then.
    assert_eq!(realtime_deadline_ns(&t, 2_500 * MS), 2_525 * MS);
}
