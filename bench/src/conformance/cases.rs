//! The cases, each generic over the transport ([`BusPair`]), on the default scenario's three
//! robots. Robot i answers every tick with its own fixed wheel speeds ([`wheels_of`]) unless the
//! case says otherwise.

use super::BusPair;
use super::harness::{Act, Mode, Part, Plan, Record, run, wheels_of};
use messages::plant_to_launch::CommandSource::{self, Fresh, Held, Rejected, Stopped};
use messages::{RobotId, WheelSpeeds};
use plant::cycle::LOCKSTEP_COMMAND_TIMEOUT;
use std::time::Duration;

/// The realtime window of the cases about deadlines: generous, so that a loaded machine still
/// answers in time; only the faulty robot misses it.
pub const REALTIME_WINDOW: Duration = Duration::from_secs(1);

const L: Mode = Mode::Lockstep;
const R: Mode = Mode::Realtime(REALTIME_WINDOW);

fn wheels(robot: u32) -> WheelSpeeds {
    wheels_of(RobotId::from_index(robot as usize - 1))
}

fn acting(act: Act, ticks: std::ops::Range<u64>) -> Part {
    Part { act: Some((act, ticks)), dies_after: None }
}

fn dying_after(tick: u64) -> Part {
    Part { act: None, dies_after: Some(tick) }
}

/// What every case ends with: the plant's cycle and every agent's loop returned Ok.
fn ended_well(r: &Record) {
    assert_eq!(r.plant, Ok(()), "the plant's cycle");
    for (i, a) in r.agents.iter().enumerate() {
        assert_eq!(a, &Ok(()), "agent {}'s serve", i + 1);
    }
}

/// Robots other than `faulty` drove on their own commands at every tick.
fn others_fresh(r: &Record, faulty: &[u32]) {
    for robot in (1..=r.robots()).filter(|id| !faulty.contains(id)) {
        assert_eq!(r.sources(robot), vec![Fresh; r.frames.len()], "robot {robot}");
        assert!(r.applied(robot).iter().all(|w| *w == wheels(robot)), "robot {robot} drove on its own command");
    }
}

/// The commands the plant took in for ticks it had already finished, per robot: late.
fn late_taken(r: &Record, robot: u32) -> Vec<(u64, u64)> {
    r.taken_on(robot)
        .iter()
        .filter(|t| t.serving.is_some_and(|s| s > t.command.tick))
        .map(|t| (t.command.tick, t.serving.unwrap_or(0)))
        .collect()
}

/// Commands missing at their deadline as the run's summary counts them (held, stopped, rejected).
fn late_count(sources: &[CommandSource]) -> usize {
    sources.iter().filter(|s| **s != Fresh).count()
}

/// Sensing out, command back, frame published with the right tick.
pub fn round_trip<F: BusPair>() {
    let r = run::<F>(&Plan { tag: "trip", ticks: vec![L], parts: vec![] });
    ended_well(&r);
    let f = &r.frames[0];
    assert_eq!((f.tick, f.time_s, f.robot_count), (0, 0.0, r.robots()));
    assert!(f.tick_received_ns >= r.ticks[0].sent_ns && f.sent_ns >= f.tick_received_ns, "frame times in order");
    for robot in 1..=r.robots() {
        let log = &r.logs[robot as usize - 1];
        assert_eq!(log.samples.first(), Some(&0), "robot {robot} got its sample of tick 0");
        assert_eq!(log.sent.len(), 1, "robot {robot} answered once");
        let taken = r.taken_on(robot);
        assert_eq!(taken.len(), 1, "the plant took robot {robot}'s one command");
        assert_eq!((taken[0].serving, taken[0].command.tick, taken[0].command.robot_id), (Some(0), 0, robot));
        assert_eq!(r.sources(robot), [Fresh]);
        assert_eq!(r.applied(robot), [wheels(robot)], "robot {robot}'s own command applied");
    }
    assert_eq!(r.frames[0].robots().len(), r.robots() as usize);
}

/// Robot 2 goes silent from tick 1 on (realtime ticks): held for `hold_ticks` (2), then stopped.
pub fn missing_command<F: BusPair>() {
    let plan = Plan { tag: "miss", ticks: vec![L, R, R, R], parts: vec![Part::default(), acting(Act::Silent, 1..99)] };
    let r = run::<F>(&plan);
    ended_well(&r);
    assert_eq!(r.config.hold_ticks, 2);
    assert_eq!(r.sources(2), [Fresh, Held, Held, Stopped]);
    let w = r.applied(2);
    assert_eq!(w, [wheels(2), wheels(2), wheels(2), WheelSpeeds::ZERO], "held = the last applied command");
    assert!(r.taken_on(2).iter().all(|t| t.command.tick == 0), "robot 2 sent nothing after tick 0");
    // Realtime: the plant waited for it until each deadline.
    for (t, f) in r.ticks.iter().zip(&r.frames).skip(1) {
        assert!(f.sent_ns >= t.command_deadline_ns, "tick {}: published before its deadline", t.tick);
    }
    others_fresh(&r, &[2]);
}

/// Robot 3 answers each tick from 1 on only after the next tick's sample: its commands reach the
/// plant after their tick and are dropped; the robot is held, then stopped, and counted late.
pub fn late_command<F: BusPair>() {
    let plan = Plan {
        tag: "late",
        ticks: vec![L, R, R, R],
        parts: vec![Part::default(), Part::default(), acting(Act::Late, 1..99)],
    };
    let r = run::<F>(&plan);
    ended_well(&r);
    assert_eq!(r.sources(3), [Fresh, Held, Held, Stopped]);
    assert_eq!(late_count(&r.sources(3)), 3, "counted late");
    let late = late_taken(&r, 3);
    assert!(late.iter().any(|(tick, _)| *tick == 1), "tick 1's command reached the plant late: {late:?}");
    // Every command of robot 3 after tick 0 came after its tick: none was applied.
    assert!(r.taken_on(3).iter().all(|t| t.command.tick == 0 || t.serving > Some(t.command.tick)));
    assert!(r.logs[2].sent.iter().any(|c| c.tick == 1), "the agent did send tick 1's command");
    others_fresh(&r, &[3]);
    for robot in [1, 2] {
        assert_eq!(late_count(&r.sources(robot)), 0);
    }
}

/// Robot 2's agent ends after tick 1: lockstep goes on without waiting for it (the lockstep
/// timeout is 2 s; no tick took that long), the robot held, then stopped.
pub fn dead_agent_in_lockstep<F: BusPair>() {
    let plan = Plan { tag: "deadls", ticks: vec![L; 6], parts: vec![Part::default(), dying_after(1)] };
    let r = run::<F>(&plan);
    ended_well(&r);
    assert_eq!(r.sources(2), [Fresh, Fresh, Held, Held, Stopped, Stopped]);
    assert_eq!(r.logs[1].samples, [0, 1], "the agent saw ticks 0 and 1, then ended");
    assert!(!r.logs[1].saw_stop);
    for (k, t) in r.plant_time().iter().enumerate() {
        assert!(*t < LOCKSTEP_COMMAND_TIMEOUT, "tick {k}: the plant waited {t:?} for a dead agent");
    }
    others_fresh(&r, &[2]);
}

/// Robot 2's agent ends after tick 1, then the ticks are realtime: the plant waits for it until
/// each deadline, holds the robot for `hold_ticks`, then stops it.
pub fn dead_agent_in_realtime<F: BusPair>() {
    let plan = Plan { tag: "deadrt", ticks: vec![L, L, R, R, R], parts: vec![Part::default(), dying_after(1)] };
    let r = run::<F>(&plan);
    ended_well(&r);
    assert_eq!(r.sources(2), [Fresh, Fresh, Held, Held, Stopped]);
    assert_eq!(r.applied(2)[2..], [wheels(2), wheels(2), WheelSpeeds::ZERO]);
    for (t, f) in r.ticks.iter().zip(&r.frames).skip(2) {
        assert!(f.sent_ns >= t.command_deadline_ns, "tick {}: realtime waits for every agent", t.tick);
    }
    others_fresh(&r, &[2]);
}

/// A stop after one tick: every agent's `serve` returns Ok at the stop sample, having sent nothing
/// more; the plant's cycle ends without a frame for it.
pub fn stop<F: BusPair>() {
    let r = run::<F>(&Plan { tag: "stop", ticks: vec![L], parts: vec![] });
    ended_well(&r);
    assert_eq!(r.frames.len(), 1);
    for (i, log) in r.logs.iter().enumerate() {
        assert!(log.saw_stop, "agent {} saw the stop sample", i + 1);
        assert_eq!(log.samples, [0, 1], "agent {}: tick 0, then the stop", i + 1);
        assert_eq!(log.sent.iter().map(|c| c.tick).collect::<Vec<_>>(), [0], "agent {}", i + 1);
    }
    assert!(r.taken.iter().all(|t| t.command.tick == 0));
}

/// Robot 2 sends NaN and robot 3 robot 1's id over ticks 1 to 3: both refused (lockstep does not
/// wait for them), held then stopped; robot 1 drives on its own commands only; all well again at
/// tick 4.
pub fn nan_and_impostor<F: BusPair>() {
    let plan = Plan {
        tag: "reject",
        ticks: vec![L; 5],
        parts: vec![Part::default(), acting(Act::Nan, 1..4), acting(Act::Impostor, 1..4)],
    };
    let r = run::<F>(&plan);
    ended_well(&r);
    for robot in [2, 3] {
        assert_eq!(r.sources(robot), [Fresh, Rejected, Rejected, Rejected, Fresh], "robot {robot}");
        let w = wheels(robot);
        assert_eq!(r.applied(robot), [w, w, w, WheelSpeeds::ZERO, w], "robot {robot}: held, then stopped");
    }
    let impostor = r.taken_on(3).into_iter().filter(|t| t.command.robot_id == 1).count();
    assert_eq!(impostor, 3, "the impostor's commands came on robot 3's channel, naming robot 1");
    assert!(r.taken_on(1).iter().all(|t| t.command.robot_id == 1));
    for (k, t) in r.plant_time().iter().enumerate() {
        assert!(*t < LOCKSTEP_COMMAND_TIMEOUT, "tick {k}: the plant waited {t:?} for a refused command");
    }
    others_fresh(&r, &[2, 3]);
}
