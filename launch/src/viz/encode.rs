//! One tick of the recording as Foxglove messages (pure: a [`FrameRecord`] and the scenario in,
//! messages out): `/tf` transforms, the `/errors` and `/wheels` JSON documents, and `/log` lines
//! for supervision events and for commands that were not fresh.

use crate::run_folder::recording::{Event, FrameRecord};
use foxglove::messages::{FrameTransform, FrameTransforms, Log, Quaternion, Timestamp, Vector3, log::Level};
use messages::plant_to_launch::CommandSource;
use scenario::Scenario;
use serde::Serialize;

/// The frame every pose is given in.
pub const WORLD_FRAME: &str = "world";

/// The frame of robot `id` (1-based).
pub fn robot_frame(id: usize) -> String {
    format!("robot_{id}")
}

/// t_k = k · dt in nanoseconds from 0 (defined beside [`LogTime`](crate::run_folder::recording::LogTime)).
pub use crate::run_folder::recording::log_time_ns;

/// A log time as a Foxglove timestamp (seconds and nanoseconds from the origin: 0, or the Unix
/// epoch for wall-clock log times).
pub fn timestamp(t_ns: u64) -> Timestamp {
    Timestamp::new((t_ns / 1_000_000_000) as u32, (t_ns % 1_000_000_000) as u32)
}

/// The rotation by `theta_rad` about z.
pub fn yaw_quaternion(theta_rad: f64) -> Quaternion {
    let (s, c) = (0.5 * theta_rad).sin_cos();
    Quaternion { x: 0.0, y: 0.0, z: s, w: c }
}

/// `/errors`: e_ij = ‖p_i − p_j‖ − d*_ij of every edge, in the order of `edges.csv`.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct ErrorsMsg {
    pub tick: u64,
    pub time_s: f64,
    /// e_ij, m.
    pub errors_m: Vec<f64>,
    /// ‖p_i − p_j‖, m.
    pub distances_m: Vec<f64>,
    /// `i-j` of each edge.
    pub edges: Vec<String>,
}

/// `/wheels`: the wheel speeds applied over [t_k, t_k + dt), robot i at index i − 1.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct WheelsMsg {
    pub tick: u64,
    pub time_s: f64,
    pub left_mps: Vec<f64>,
    pub right_mps: Vec<f64>,
    /// `fresh`, `held` or `stopped`, as in `poses.csv`.
    pub command: Vec<String>,
}

/// The JSON Schema of [`ErrorsMsg`] (channel `/errors`).
pub const ERRORS_SCHEMA: &str = r#"{"type":"object","title":"formation.Errors","properties":{"tick":{"type":"integer"},"time_s":{"type":"number"},"errors_m":{"type":"array","items":{"type":"number"}},"distances_m":{"type":"array","items":{"type":"number"}},"edges":{"type":"array","items":{"type":"string"}}}}"#;

/// The JSON Schema of [`WheelsMsg`] (channel `/wheels`).
pub const WHEELS_SCHEMA: &str = r#"{"type":"object","title":"formation.Wheels","properties":{"tick":{"type":"integer"},"time_s":{"type":"number"},"left_mps":{"type":"array","items":{"type":"number"}},"right_mps":{"type":"array","items":{"type":"number"}},"command":{"type":"array","items":{"type":"string"}}}}"#;

/// `/tf`: one transform per robot, `world` → `robot_<id>`, at the axle mid-point, yaw θ.
pub fn transforms(rec: &FrameRecord, t_ns: u64) -> FrameTransforms {
    let transforms = rec
        .robots
        .iter()
        .enumerate()
        .map(|(i, r)| FrameTransform {
            timestamp: Some(timestamp(t_ns)),
            parent_frame_id: WORLD_FRAME.into(),
            child_frame_id: robot_frame(i + 1),
            translation: Some(Vector3 { x: r.pose.x_m, y: r.pose.y_m, z: 0.0 }),
            rotation: Some(yaw_quaternion(r.pose.theta_rad)),
        })
        .collect();
    FrameTransforms { transforms }
}

pub fn errors(rec: &FrameRecord) -> ErrorsMsg {
    ErrorsMsg {
        tick: rec.tick,
        time_s: rec.time_s,
        errors_m: rec.edges.iter().map(|e| e.error_m).collect(),
        distances_m: rec.edges.iter().map(|e| e.distance_m).collect(),
        edges: rec.edges.iter().map(|e| format!("{}-{}", e.i, e.j)).collect(),
    }
}

pub fn wheels(rec: &FrameRecord) -> WheelsMsg {
    WheelsMsg {
        tick: rec.tick,
        time_s: rec.time_s,
        left_mps: rec.robots.iter().map(|r| r.applied.left_mps).collect(),
        right_mps: rec.robots.iter().map(|r| r.applied.right_mps).collect(),
        command: rec.robots.iter().map(|r| r.source().as_str().to_string()).collect(),
    }
}

/// Turns the command sources of successive ticks into `/log` lines: one when a robot's command
/// first goes missing (held), is refused by the plant (rejected), or is stopped by the watchdog,
/// and one when fresh commands return.
#[derive(Debug, Clone, Default)]
pub struct CommandLog {
    /// The source of each robot's previous tick, and since when it has not been fresh.
    prev: Vec<(CommandSource, u64)>,
}

impl CommandLog {
    /// The `/log` lines of one tick: supervision events first, then command changes by robot.
    pub fn lines(&mut self, rec: &FrameRecord, t_ns: u64) -> Vec<Log> {
        let mut out: Vec<Log> = rec.events.iter().map(|e| log(t_ns, event_level(e), "launch", e.to_string())).collect();
        out.extend(rec.logs.iter().map(|l| log(t_ns, line_level(l.level), &l.process, l.text.clone())));
        if self.prev.len() != rec.robots.len() {
            self.prev = vec![(CommandSource::Fresh, 0); rec.robots.len()];
        }
        for (i, (r, prev)) in rec.robots.iter().zip(self.prev.iter_mut()).enumerate() {
            if r.command == prev.0 {
                continue;
            }
            let id = i + 1;
            let k = rec.tick;
            let line = match r.command {
                CommandSource::Held => {
                    (Level::Warning, format!("robot {id}: command late at tick {k}; the plant holds the last one"))
                }
                CommandSource::Stopped => {
                    (Level::Error, format!("robot {id}: no command at tick {k}; the watchdog stopped the wheels"))
                }
                CommandSource::Rejected => (
                    Level::Error,
                    format!("robot {id}: command rejected at tick {k} (not finite, or another robot's id)"),
                ),
                CommandSource::Fresh => {
                    let since = prev.1;
                    (Level::Info, format!("robot {id}: fresh commands again at tick {k} (late since tick {since})"))
                }
            };
            if prev.0 == CommandSource::Fresh {
                prev.1 = k;
            }
            prev.0 = r.command;
            out.push(log(t_ns, line.0, "plant", line.1));
        }
        out
    }
}

fn line_level(l: crate::run_folder::recording::LogLevel) -> Level {
    use crate::run_folder::recording::LogLevel;
    match l {
        LogLevel::Debug => Level::Debug,
        LogLevel::Info => Level::Info,
        LogLevel::Warning => Level::Warning,
        LogLevel::Error => Level::Error,
    }
}

fn event_level(e: &Event) -> Level {
    match e {
        Event::AgentExited { clean: true, .. } | Event::AgentRestarted { .. } => Level::Info,
        Event::AgentExited { clean: false, .. }
        | Event::AgentKilled { .. }
        | Event::AgentHung { .. }
        | Event::AgentRefused { .. } => Level::Warning,
        Event::RestartsExhausted { .. } => Level::Error,
    }
}

/// A `/log` entry at `t_ns`.
pub fn log(t_ns: u64, level: Level, name: &str, message: String) -> Log {
    Log {
        timestamp: Some(timestamp(t_ns)),
        level: level as i32,
        message,
        name: name.into(),
        file: String::new(),
        line: 0,
    }
}

/// `edges.csv`'s edge names for the scenario, `i-j` with i < j (as `/errors.edges` has them).
pub fn edge_names(s: &Scenario) -> Vec<String> {
    s.edges
        .iter()
        .map(|e| {
            let (i, j) = crate::run_folder::tables::edge_pair(e.between);
            format!("{i}-{j}")
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run_folder::recording::{RobotRecord, TickTiming};
    use messages::{Pose, WheelSpeeds};

    fn frame(tick: u64, commands: &[u8], events: Vec<Event>) -> FrameRecord {
        let source = |c: u8| CommandSource::from_u8(c).unwrap();
        let robots = commands
            .iter()
            .map(|&c| RobotRecord {
                pose: Pose::new(0.0, 0.0, 0.0),
                applied: WheelSpeeds::ZERO,
                wheels: WheelSpeeds::ZERO,
                torque_nm: [0.0; 2],
                command: source(c),
                sensing_latency_ns: 0,
                command_latency_ns: 0,
                commanded: None,
                sensing: Default::default(),
            })
            .collect();
        FrameRecord {
            tick,
            time_s: tick as f64 / 20.0,
            robots,
            edges: vec![],
            timing: TickTiming::default(),
            events,
            logs: Vec::new(),
        }
    }

    #[test]
    fn log_times_are_k_dt_in_ns() {
        assert_eq!(log_time_ns(0, 20.0), 0);
        assert_eq!(log_time_ns(151, 20.0), 7_550_000_000);
        assert_eq!(log_time_ns(3, 30.0), 100_000_000);
        let t = timestamp(7_550_000_001);
        assert_eq!((t.sec(), t.nsec()), (7, 550_000_001));
    }

    #[test]
    fn quaternion_is_the_yaw() {
        let q = yaw_quaternion(std::f64::consts::FRAC_PI_2);
        assert!((2.0 * q.z.atan2(q.w) - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
        assert_eq!((q.x, q.y), (0.0, 0.0));
    }

    #[test]
    fn command_changes_and_events_are_logged_once() {
        let mut log = CommandLog::default();
        let exit = Event::AgentExited { robot: 2, status: "signal 9 (SIGKILL)".into(), clean: false };
        assert!(log.lines(&frame(0, &[0, 0], vec![]), 0).is_empty());
        let l = log.lines(&frame(1, &[0, 1], vec![exit]), 50);
        assert_eq!(l.len(), 2);
        assert!(l[0].message.contains("agent 2 exited"), "{}", l[0].message);
        assert_eq!(l[0].level, Level::Warning as i32);
        assert!(l[1].message.contains("robot 2: command late at tick 1"), "{}", l[1].message);
        assert!(log.lines(&frame(2, &[0, 1], vec![]), 100).is_empty());
        let l = log.lines(&frame(3, &[0, 2], vec![]), 150);
        assert_eq!(l[0].level, Level::Error as i32);
        let l = log.lines(&frame(4, &[0, 0], vec![]), 200);
        assert!(l[0].message.contains("fresh commands again at tick 4 (late since tick 1)"), "{}", l[0].message);
        let l = log.lines(&frame(5, &[3, 0], vec![]), 250);
        assert!(l[0].message.contains("rejected"), "{}", l[0].message);
        assert_eq!(l[0].timestamp.map(|t| t.total_nanos()), Some(250));
    }
}
