//! A recorded run as a controller's input, in process: [`Samples`] iterates over one robot's
//! ticks of a `run.bin` and yields, per tick, the sensing sample as delivered, the run's
//! configuration and the command the robot's agent sent (`None` when none came in time), so that
//! a unit test feeds a whole run through a `Controller` without a process. [`export`] writes the
//! same as JSON lines (`launch export RUN --robot ID`), which `formation.testing` reads in Python.
//!
//! ```no_run
//! # fn main() -> Result<(), launch::LaunchError> {
//! use launch::offline::samples::Samples;
//! // A controller of one's own (here: one that always answers 0.1 m/s on both wheels).
//! let command = |_s: &messages::plant_to_agent::Sensing, _c: &messages::launch_to_all::RunConfig| {
//!     messages::WheelSpeeds::new(0.1, 0.1)
//! };
//! for sample in Samples::open("runs/my-run".as_ref(), 2)? {
//!     let (sensing, config, recorded) = sample?;
//!     let mine = command(&sensing, &config);
//!     if recorded.is_some_and(|r| r != mine) {
//!         println!("tick {}: recorded {recorded:?}, now {mine:?}", sensing.tick);
//!     }
//! }
//! # Ok(()) }
//! ```
//!
//! (`examples/rust-agent/tests/replay.rs` does it with a `Controller` and a recorded run.)

use crate::error::LaunchError;
use crate::run_folder::atomic::{AtomicFile, WriteError};
use crate::run_folder::recording::{Header, RecordReader};
use crate::run_folder::tables::RUN_BIN;
use messages::launch_to_all::{RunConfig, SensingConfig};
use messages::plant_to_agent::Sensing;
use messages::{RobotId, WheelSpeeds};
use serde_json::{Value, json};
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// One tick of a robot: the sample as delivered, the run's configuration, the command as its
/// agent sent it (before the plant's clipping; a rejected command's refused values too), or
/// `None` when no command came in time.
pub type Sample = (Sensing, RunConfig, Option<WheelSpeeds>);

/// One robot's ticks of a recorded run, read one frame at a time (constant memory).
pub struct Samples {
    reader: RecordReader,
    robot: RobotId,
    config: RunConfig,
}

impl Samples {
    /// Robot `robot`'s ticks of the run at `run`: a run folder, or its `run.bin`. The
    /// configuration is the recorded scenario's, with `launcher_pid` 0.
    pub fn open(run: &Path, robot: u32) -> Result<Self, LaunchError> {
        let bin = if run.is_dir() { run.join(RUN_BIN) } else { run.to_path_buf() };
        let reader = RecordReader::open(&bin)?;
        let n = reader.header().scenario.robots.len() as u32;
        let robot = RobotId::new(robot, n).map_err(|_| LaunchError::BadReplay {
            flag: "--robot",
            value: robot.to_string(),
            why: format!("the run in {} has robots 1 to {n}", bin.display()),
        })?;
        let config = reader.header().scenario.run_config(0);
        Ok(Self { reader, robot, config })
    }

    /// The run's configuration (as the robot's agent read it from the blackboard).
    pub fn config(&self) -> &RunConfig {
        &self.config
    }

    /// The robot's own parameters, a JSON object's text (`{}` when it had none): what its agent
    /// got as `--params`.
    pub fn params_json(&self) -> &str {
        self.header().scenario.robots[self.robot.index()].params.json()
    }

    /// The recording's header (the scenario as run, the mode, …).
    pub fn header(&self) -> &Header {
        self.reader.header()
    }

    /// The robot.
    pub fn robot(&self) -> RobotId {
        self.robot
    }

    /// True once the recording ended inside a frame (a killed launcher): the ticks before it
    /// were yielded.
    pub fn truncated(&self) -> bool {
        self.reader.truncated()
    }
}

impl Iterator for Samples {
    type Item = Result<Sample, LaunchError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            let frame = match self.reader.next_frame() {
                Ok(Some(f)) => f,
                Ok(None) => return None,
                Err(e) => return Some(Err(e.into())),
            };
            // A frame without the robot (which the reader's checks do not produce) is skipped.
            if let Some(r) = frame.robots.get(self.robot.index()) {
                let sensing = r.sensing.sample(self.robot.get(), frame.tick, frame.time_s);
                return Some(Ok((sensing, self.config, r.commanded)));
            }
        }
    }
}

/// A JSON number, or for NaN and ±∞ (which JSON has no numbers for) the strings `"NaN"`,
/// `"inf"`, `"-inf"`, which Python's `float()` reads back.
fn num(x: f64) -> Value {
    if x.is_finite() {
        json!(x)
    } else if x.is_nan() {
        json!("NaN")
    } else if x > 0.0 {
        json!("inf")
    } else {
        json!("-inf")
    }
}

/// The first line of an export: the robot, its parameters, and every field of the run's
/// configuration by its Rust name (only the valid poses and edges).
pub fn config_json(samples: &Samples) -> Value {
    let c = samples.config();
    let params: Value = serde_json::from_str(samples.params_json()).unwrap_or_else(|_| json!({}));
    json!({
        "robot": samples.robot().get(),
        "scenario": samples.header().scenario.name(),
        "mode": samples.header().mode.as_str(),
        "params": params,
        "config": {
            "rate_hz": num(c.rate_hz),
            "gain": num(c.gain),
            "velocity_mps": [num(c.velocity_mps[0]), num(c.velocity_mps[1])],
            "axle_track_m": num(c.axle_track_m),
            "lookahead_m": num(c.lookahead_m),
            "max_wheel_speed_mps": num(c.max_wheel_speed_mps),
            "hold_ticks": c.hold_ticks,
            "robot_count": c.robot_count,
            "edge_count": c.edge_count,
            "launcher_pid": c.launcher_pid,
            "event_kind": c.event_kind,
            "initial_poses": c.initial_poses().iter().map(|p| json!([num(p.x_m), num(p.y_m), num(p.theta_rad)])).collect::<Vec<_>>(),
            "edges": c.edges().iter().map(|e| json!([e.i, e.j, num(e.distance_m)])).collect::<Vec<_>>(),
            "plant": {
                "model": c.plant.model,
                "mass_kg": num(c.plant.mass_kg),
                "yaw_inertia_kgm2": num(c.plant.yaw_inertia_kgm2),
                "wheel_radius_m": num(c.plant.wheel_radius_m),
                "velocity_gain": num(c.plant.velocity_gain),
                "max_torque_nm": num(c.plant.max_torque_nm),
                "substep_s": num(c.plant.substep_s),
            },
            "sensing": {
                "noise_std_m": num(c.sensing.noise_std_m),
                "dropout": num(c.sensing.dropout),
                "heading_noise_std_rad": num(c.sensing.heading_noise_std_rad),
                "seed": c.sensing.seed,
                "delay_ticks": c.sensing.delay_ticks,
                "frame": c.sensing.frame,
            },
        },
    })
}

/// One tick of an export: `tick`, `time_s`, `pose` [x, y, θ], `heading_rad`, `frame` ("world"
/// or "body"), `neighbours` [[id, dx, dy, d*], …] and `recorded` [left, right] or null.
pub fn sample_json(s: &Sensing, recorded: Option<WheelSpeeds>) -> Value {
    let frame = if s.frame == SensingConfig::BODY { "body" } else { "world" };
    let neighbours: Vec<Value> = s
        .neighbours()
        .iter()
        .map(|n| json!([n.id, num(n.displacement_m[0]), num(n.displacement_m[1]), num(n.desired_distance_m)]))
        .collect();
    json!({
        "tick": s.tick,
        "time_s": num(s.time_s),
        "pose": [num(s.pose.x_m), num(s.pose.y_m), num(s.pose.theta_rad)],
        "heading_rad": num(s.heading_rad),
        "frame": frame,
        "neighbours": neighbours,
        "recorded": recorded.map(|w| json!([num(w.left_mps), num(w.right_mps)])),
    })
}

/// What [`export`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Exported {
    /// Tick lines written (after the configuration's line).
    pub ticks: u64,
    /// The file, or `None` for standard output.
    pub path: Option<PathBuf>,
    /// The recording ended inside a frame (the ticks before it were written).
    pub truncated: bool,
}

/// `launch export RUN --robot ID [--out FILE]`: robot `robot`'s ticks of the run as JSON lines,
/// into `out` (written whole or not at all) or to standard output: the first line
/// [`config_json`], then one [`sample_json`] per tick.
pub fn export(run: &Path, robot: u32, out: Option<&Path>) -> Result<Exported, LaunchError> {
    let mut samples = Samples::open(run, robot)?;
    let mut sink = match out {
        Some(path) => Sink::File(AtomicFile::create(path)?),
        None => Sink::Stdout(std::io::BufWriter::new(std::io::stdout().lock())),
    };
    sink.line(&config_json(&samples))?;
    let mut ticks = 0;
    for sample in &mut samples {
        let (s, _, recorded) = sample?;
        sink.line(&sample_json(&s, recorded))?;
        ticks += 1;
    }
    sink.finish()?;
    Ok(Exported { ticks, path: out.map(Path::to_path_buf), truncated: samples.truncated() })
}

/// Where an export goes.
enum Sink<'a> {
    File(AtomicFile),
    Stdout(std::io::BufWriter<std::io::StdoutLock<'a>>),
}

impl Sink<'_> {
    fn stdout_error(source: std::io::Error) -> WriteError {
        WriteError { path: "standard output".into(), source }
    }

    fn line(&mut self, v: &Value) -> Result<(), WriteError> {
        let mut text = v.to_string();
        text.push('\n');
        match self {
            // A failed write is reported by `finish` (the file is not put in place).
            Sink::File(f) => {
                f.write_all(text.as_bytes());
                Ok(())
            }
            Sink::Stdout(w) => w.write_all(text.as_bytes()).map_err(Self::stdout_error),
        }
    }

    fn finish(self) -> Result<(), WriteError> {
        match self {
            Sink::File(f) => f.commit(),
            Sink::Stdout(mut w) => w.flush().map_err(Self::stdout_error),
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use crate::run_folder::recording::{
        FORMAT_VERSION, FrameRecord, LogTime, MAGIC, Mode, RecordWriter, RobotRecord, SensingRecord, TickTiming,
    };
    use messages::Pose;

    /// A recording of the default scenario whose robot 2 sensed `k` as its x and commanded
    /// (k, −k), except at tick 1, where no command came.
    fn recording(dir: &Path, ticks: u64) -> PathBuf {
        let mut scenario = scenario::Scenario::default_scenario();
        scenario.robots[1].params =
            scenario::params::Params::from_object("params", serde_json::from_str(r#"{"gain":0.5}"#).unwrap()).unwrap();
        let header = Header {
            magic: MAGIC.into(),
            format_version: FORMAT_VERSION,
            program: "launch".into(),
            program_version: "test".into(),
            scenario,
            mode: Mode::Lockstep,
            duration_s: 1.0,
            domain: "test".into(),
            started_at: "2026-12-18T00:00:00Z".into(),
            log_time: LogTime::Sim,
        };
        let path = dir.join(RUN_BIN);
        let mut w = RecordWriter::create(&path, &header).unwrap();
        for k in 0..ticks {
            let robot = |id: u32| {
                let x = k as f64 + f64::from(id) / 10.0;
                let sent = Sensing::of_robot(id).with_pose(Pose::new(x, 0.0, 0.0)).with_neighbour(1, [1.0, x], 1.0);
                RobotRecord {
                    pose: Pose::new(x, 0.0, 0.0),
                    applied: WheelSpeeds::ZERO,
                    wheels: WheelSpeeds::ZERO,
                    torque_nm: [0.0; 2],
                    command: messages::plant_to_launch::CommandSource::Fresh,
                    sensing_latency_ns: 0,
                    command_latency_ns: 0,
                    commanded: (k != 1).then(|| WheelSpeeds::new(k as f64, -(k as f64))),
                    sensing: SensingRecord::of(&sent),
                }
            };
            let frame = FrameRecord {
                tick: k,
                time_s: k as f64 / 20.0,
                robots: (1..=3).map(robot).collect(),
                edges: vec![],
                timing: TickTiming::default(),
                events: vec![],
                logs: Vec::new(),
            };
            w.append(&frame).unwrap();
        }
        drop(w);
        path
    }

    #[test]
    fn yields_each_tick_s_sample_config_and_recorded_command() {
        let dir = tempfile::tempdir().unwrap();
        recording(dir.path(), 4);
        let samples = Samples::open(dir.path(), 2).unwrap();
        assert_eq!(samples.params_json(), r#"{"gain":0.5}"#);
        let all: Vec<Sample> = samples.map(Result::unwrap).collect();
        assert_eq!(all.len(), 4);
        for (k, (s, c, recorded)) in all.iter().enumerate() {
            let k = k as u64;
            assert_eq!((s.robot_id, s.tick, s.time_s), (2, k, k as f64 / 20.0));
            assert_eq!(s.pose.x_m, k as f64 + 0.2);
            assert_eq!(s.neighbours()[0].displacement_m, [1.0, k as f64 + 0.2]);
            assert_eq!(*c, scenario::Scenario::default_scenario().run_config(0));
            let expected = (k != 1).then(|| WheelSpeeds::new(k as f64, -(k as f64)));
            assert_eq!(*recorded, expected, "tick {k}");
        }
    }

    #[test]
    fn a_robot_the_run_does_not_have_is_named() {
        let dir = tempfile::tempdir().unwrap();
        recording(dir.path(), 1);
        let Err(e) = Samples::open(dir.path(), 4) else { panic!("robot 4 of 3 was accepted") };
        assert!(e.is_bad_input());
        assert!(
            e.to_string().starts_with("`--robot 4`: the run in ") && e.to_string().ends_with("has robots 1 to 3"),
            "{e}"
        );
    }

    #[test]
    fn the_export_is_one_line_of_configuration_then_one_per_tick() {
        let dir = tempfile::tempdir().unwrap();
        recording(dir.path(), 3);
        let out = dir.path().join("robot2.jsonl");
        let e = export(dir.path(), 2, Some(&out)).unwrap();
        assert_eq!((e.ticks, e.truncated), (3, false));
        let text = std::fs::read_to_string(&out).unwrap();
        let lines: Vec<Value> = text.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
        assert_eq!(lines.len(), 4);
        assert_eq!(lines[0]["robot"], 2);
        assert_eq!(lines[0]["params"], json!({"gain": 0.5}));
        assert_eq!(lines[0]["config"]["gain"], 0.15);
        assert_eq!(lines[0]["config"]["edges"][2], json!([1, 3, 3f64.sqrt()]));
        assert_eq!(lines[0]["config"]["initial_poses"][1], json!([5.0, 0.0, std::f64::consts::FRAC_PI_2]));
        assert_eq!(lines[1]["recorded"], json!([0.0, -0.0]));
        assert_eq!(lines[2]["recorded"], Value::Null);
        assert_eq!(lines[3]["neighbours"], json!([[1, 1.0, 2.2, 1.0]]));
        assert_eq!(lines[3]["frame"], "world");
        assert_eq!(lines[3]["pose"], json!([2.2, 0.0, 0.0]));
    }

    #[test]
    fn non_finite_values_are_strings_python_reads() {
        let v = sample_json(&Sensing::of_robot(1), Some(WheelSpeeds::new(f64::NAN, f64::NEG_INFINITY)));
        assert_eq!(v["recorded"], json!(["NaN", "-inf"]));
        assert_eq!(num(f64::INFINITY), json!("inf"));
    }

    /// The builders' defaults are the default scenario's configuration: `RunConfig::paper()` is
    /// `scenarios/default.toml`, and the ideal sensor's sample at the start is the plant's.
    #[test]
    fn the_paper_configuration_is_the_default_scenario_s() {
        let s = scenario::Scenario::default_scenario();
        assert_eq!(RunConfig::paper(), s.run_config(0));
        let world = plant::world::World::new(&RunConfig::paper()).unwrap();
        for id in 1..=3 {
            assert_eq!(RunConfig::paper().ideal_sensing(id, 0), world.sensing(id, 0, 0.0), "robot {id}");
        }
    }
}
