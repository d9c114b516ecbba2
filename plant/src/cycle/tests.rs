//! The plant's cycle in-process, on the scripted in-memory bus ([`crate::testing`]), whose clock
//! moves only when the cycle waits: the watchdog, late commands, and lockstep waiting only for
//! live agents.

use super::*;
use crate::testing::{MemBus, MemNet, Responder, SCRIPT_START_NS};
use messages::plant_to_launch::{CommandSource, Frame};
use scenario::Scenario;

const MS: u64 = 1_000_000;

fn config() -> RunConfig {
    Scenario::default_scenario().run_config(1)
}

/// A realtime run of `ticks` ticks, each with its deadline 25 ms after the plant takes it.
fn realtime(ticks: u64, present: Vec<bool>, respond: Responder) -> MemNet {
    MemNet::scripted(lockstep_ticks(ticks), present, respond).with_deadline_after(25 * MS)
}

/// Runs the cycle over `net` to its end; the frames it published.
fn run(net: &MemNet) -> Vec<Frame> {
    let mut cycle: Cycle<MemBus> = Cycle::new(net.plant(), &config()).unwrap();
    cycle.run().unwrap();
    net.published()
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
    let frames = &run(&realtime(5, vec![true; 3], respond));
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
    let frames = run(&realtime(3, vec![true; 3], respond));
    use CommandSource::*;
    // Tick 0 holds the robot's start command (zero wheels); the late answers never count.
    assert_eq!(sources(&frames, 2), [Held, Held, Stopped]);
    assert_eq!(sources(&frames, 0), [Fresh; 3]);
}

#[test]
fn lockstep_waits_only_for_live_agents() {
    // Robot 2's agent is not there: the plant must not wait the 2 s lockstep timeout for it.
    let respond: Responder = Box::new(|r, _| (r.get() != 2).then_some((W, MS)));
    let net = MemNet::scripted(lockstep_ticks(4), vec![true, false, true], respond);
    let frames = &run(&net);
    assert_eq!(frames.len(), 4);
    let waited = net.now_ns() - SCRIPT_START_NS;
    assert!(waited < 10 * MS, "waited {} ms", waited / MS);
    use CommandSource::*;
    assert_eq!(sources(frames, 1), [Held, Held, Stopped, Stopped]);
    assert_eq!(sources(frames, 2), [Fresh; 4]);
}

#[test]
fn lockstep_waits_for_a_live_agent_up_to_the_timeout() {
    // Robot 1 is alive but answers 100 ms late: lockstep waits for it (the command is fresh).
    let respond: Responder = Box::new(|r, _| Some((W, if r.get() == 1 { 100 * MS } else { MS })));
    let frames = run(&MemNet::scripted(lockstep_ticks(2), vec![true; 3], respond));
    use CommandSource::*;
    assert_eq!(sources(&frames, 0), [Fresh, Fresh]);
    let applied = frames[1].robots()[0].applied;
    assert_eq!(applied, messages::WheelSpeeds::from(math::kinematics::saturate_each(W.into(), 0.7)));
}

#[test]
fn nan_and_impostor_commands_are_rejected_and_the_others_drive_on() {
    // From tick 2, robot 2's agent sends NaN (ticks 2, 3) and then stamps robot 3's id (ticks 4, 5).
    let respond: Responder = Box::new(|r, s| {
        let w = if r.get() == 2 && (2..4).contains(&s.tick) { WheelSpeeds::new(f64::NAN, 0.1) } else { W };
        Some((w, MS))
    });
    let net = MemNet::scripted(lockstep_ticks(6), vec![true; 3], respond).with_impostor(RobotId::from_index(1), 4);
    let frames = &run(&net);
    use CommandSource::*;
    assert_eq!(sources(frames, 1), [Fresh, Fresh, Rejected, Rejected, Rejected, Rejected]);
    assert_eq!(sources(frames, 0), [Fresh; 6]);
    assert_eq!(sources(frames, 2), [Fresh; 6], "robot 3 drives on its own agent's commands only");
    // Held for hold_ticks (2), then stopped; every pose finite.
    assert_eq!(frames[3].robots()[1].applied, frames[1].robots()[1].applied);
    assert_eq!(frames[4].robots()[1].applied, WheelSpeeds::ZERO);
    assert!(frames.iter().all(|f| f.robots().iter().all(|r| r.pose.x_m.is_finite() && r.pose.theta_rad.is_finite())));
    // Lockstep did not wait out the timeout for the bad answers.
    assert!(net.now_ns() - SCRIPT_START_NS < 100 * MS);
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
