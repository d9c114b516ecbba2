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
use crate::run_folder::recording::{RecordError, RecordReader};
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

/// One robot's ticks of a recorded run, read one frame (or line) at a time: constant memory.
pub struct Samples {
    source: Source,
    robot: RobotId,
    config: RunConfig,
    params: String,
    scenario: String,
    mode: String,
}

enum Source {
    Record(Box<RecordReader>),
    /// A `launch export` file: its lines after the first, and the number of the next.
    Export {
        path: PathBuf,
        lines: std::io::Lines<std::io::BufReader<std::fs::File>>,
        line: u64,
    },
}

impl Samples {
    /// Robot `robot`'s ticks of the run at `run`: a run folder, its `run.bin`, or a file that
    /// `launch export` wrote (JSON lines: then `robot` must be the one exported). The
    /// configuration is the recorded scenario's, with `launcher_pid` 0.
    pub fn open(run: &Path, robot: u32) -> Result<Self, LaunchError> {
        let bin = if run.is_dir() { run.join(RUN_BIN) } else { run.to_path_buf() };
        if is_export(&bin) {
            return Self::open_export(&bin, robot);
        }
        let reader = RecordReader::open(&bin)?;
        let n = reader.header().scenario.robots.len() as u32;
        let robot = RobotId::new(robot, n).map_err(|_| LaunchError::BadReplay {
            flag: "--robot",
            value: robot.to_string(),
            why: format!("the run in {} has robots 1 to {n}", bin.display()),
        })?;
        let header = reader.header();
        let config = header.scenario.run_config(0);
        let params = header.scenario.robots[robot.index()].params.json().to_string();
        let scenario = header.scenario.name().to_string();
        let mode = header.mode.as_str().to_string();
        Ok(Self { source: Source::Record(Box::new(reader)), robot, config, params, scenario, mode })
    }

    fn open_export(path: &Path, robot: u32) -> Result<Self, LaunchError> {
        use std::io::BufRead as _;
        let file = crate::run_folder::atomic::open_no_follow(path).map_err(|source| RecordError::Io {
            what: "read",
            path: path.to_path_buf(),
            source,
        })?;
        let mut lines = std::io::BufReader::new(file).lines();
        let first = lines.next().transpose().map_err(|e| bad_export(path, 1, &e.to_string()))?;
        let first = first.unwrap_or_default();
        let not_header = |e: serde_json::Error| bad_export(path, 1, &format!("not a `launch export` header: {e}"));
        let head: Value = serde_json::from_str(&first).map_err(not_header)?;
        let numbers: Value = serde_json::from_str(&quote_numbers(&first)).map_err(not_header)?;
        let (config, exported) = config_from_json(&numbers).map_err(|why| bad_export(path, 1, &why))?;
        if exported != robot {
            return Err(LaunchError::BadReplay {
                flag: "--robot",
                value: robot.to_string(),
                why: format!("{} holds robot {exported}'s ticks", path.display()),
            });
        }
        let robot = RobotId::new(robot, config.robot_count)
            .map_err(|_| bad_export(path, 1, &format!("robot {robot} of {} robots", config.robot_count)))?;
        let text = |key: &str| head[key].as_str().unwrap_or_default().to_string();
        Ok(Self {
            source: Source::Export { path: path.to_path_buf(), lines, line: 2 },
            robot,
            config,
            params: head["params"].to_string(),
            scenario: text("scenario"),
            mode: text("mode"),
        })
    }

    /// The run's configuration (as the robot's agent read it from the blackboard).
    pub fn config(&self) -> &RunConfig {
        &self.config
    }

    /// The robot's own parameters, a JSON object's text (`{}` when it had none): what its agent
    /// got as `--params`.
    pub fn params_json(&self) -> &str {
        &self.params
    }

    /// The scenario's name.
    pub fn scenario_name(&self) -> &str {
        &self.scenario
    }

    /// How the run was paced: `realtime` or `lockstep`.
    pub fn mode(&self) -> &str {
        &self.mode
    }

    /// The robot.
    pub fn robot(&self) -> RobotId {
        self.robot
    }

    /// True once the recording ended inside a frame (a killed launcher): the ticks before it
    /// were yielded.
    pub fn truncated(&self) -> bool {
        match &self.source {
            Source::Record(r) => r.truncated(),
            Source::Export { .. } => false,
        }
    }
}

impl Iterator for Samples {
    type Item = Result<Sample, LaunchError>;

    fn next(&mut self) -> Option<Self::Item> {
        match &mut self.source {
            Source::Record(reader) => loop {
                let frame = match reader.next_frame() {
                    Ok(Some(f)) => f,
                    Ok(None) => return None,
                    Err(e) => return Some(Err(e.into())),
                };
                // A frame without the robot (which the reader's checks do not produce) is skipped.
                if let Some(r) = frame.robots.get(self.robot.index()) {
                    let sensing = r.sensing.sample(self.robot.get(), frame.tick, frame.time_s);
                    return Some(Ok((sensing, self.config, r.commanded)));
                }
            },
            Source::Export { path, lines, line } => {
                let number = *line;
                *line += 1;
                let text = match lines.next()? {
                    Ok(t) => t,
                    Err(e) => return Some(Err(bad_export(path, number, &e.to_string()))),
                };
                let sample = serde_json::from_str::<Value>(&quote_numbers(&text))
                    .map_err(|e| e.to_string())
                    .and_then(|v| sample_from_json(&v, self.robot.get()))
                    .map_err(|why| bad_export(path, number, &why));
                Some(sample.map(|(s, recorded)| (s, self.config, recorded)))
            }
        }
    }
}

/// A file that starts with `{`: an export (a recording starts with its bincode header).
fn is_export(path: &Path) -> bool {
    use std::io::Read as _;
    let mut first = [0u8; 1];
    std::fs::File::open(path).and_then(|mut f| f.read_exact(&mut first)).is_ok() && first[0] == b'{'
}

fn bad_export(path: &Path, line: u64, why: &str) -> LaunchError {
    let source = std::io::Error::new(std::io::ErrorKind::InvalidData, format!("line {line}: {why}"));
    RecordError::Io { what: "read the export", path: path.to_path_buf(), source }.into()
}

/// Every number of a JSON text as a string (`1.5` → `"1.5"`), so that it is read with Rust's
/// own `str::parse`, which rounds correctly: serde_json's default number parser can be one unit
/// in the last place off, and an export is read back to the last bit.
fn quote_numbers(text: &str) -> String {
    let mut out = String::with_capacity(text.len() + text.len() / 4);
    let mut chars = text.chars().peekable();
    let (mut in_string, mut escaped) = (false, false);
    while let Some(c) = chars.next() {
        if in_string {
            out.push(c);
            match (escaped, c) {
                (true, _) => escaped = false,
                (false, '\\') => escaped = true,
                (false, '"') => in_string = false,
                _ => {}
            }
        } else if c == '"' {
            in_string = true;
            out.push(c);
        } else if c == '-' || c.is_ascii_digit() {
            out.push('"');
            out.push(c);
            while let Some(&d) = chars.peek() {
                if !(d.is_ascii_digit() || matches!(d, '.' | 'e' | 'E' | '+' | '-')) {
                    break;
                }
                out.push(d);
                chars.next();
            }
            out.push('"');
        } else {
            out.push(c);
        }
    }
    out
}

/// A number of an export (as [`quote_numbers`] leaves it): its text, or `"NaN"`, `"inf"`, `"-inf"`.
fn f64_of(v: &Value, what: &str) -> Result<f64, String> {
    match v {
        Value::Number(n) => n.as_f64().ok_or_else(|| format!("{what}: {n} is no f64")),
        Value::String(s) => s.parse::<f64>().map_err(|_| format!("{what}: {s} is not a number")),
        other => Err(format!("{what}: {other} is not a number")),
    }
}

/// A number an older export may lack (0 then).
fn optional_f64(v: &Value, what: &str) -> Result<f64, String> {
    if v.is_null() { Ok(0.0) } else { f64_of(v, what) }
}

fn u64_of(v: &Value, what: &str) -> Result<u64, String> {
    let n = match v {
        Value::String(s) => s.parse::<u64>().ok(),
        other => other.as_u64(),
    };
    n.ok_or_else(|| format!("{what}: {} is not a whole number", v.as_str().map_or(v.to_string(), str::to_string)))
}

fn u32_of(v: &Value, what: &str) -> Result<u32, String> {
    u32::try_from(u64_of(v, what)?).map_err(|_| format!("{what}: {v} is too large"))
}

fn array_of<'a>(v: &'a Value, what: &str, len: Option<usize>) -> Result<&'a Vec<Value>, String> {
    let a = v.as_array().ok_or_else(|| format!("{what}: {v} is not a list"))?;
    match len {
        Some(n) if a.len() != n => Err(format!("{what}: {v} has {} entries, not {n}", a.len())),
        _ => Ok(a),
    }
}

/// The configuration and the robot of an export's first line ([`config_json`]'s inverse; its
/// numbers as [`quote_numbers`] leaves them, or JSON numbers).
pub fn config_from_json(head: &Value) -> Result<(RunConfig, u32), String> {
    use messages::Pose;
    use messages::launch_to_all::PlantConfig;
    let robot = u32_of(&head["robot"], "robot")?;
    let c = &head["config"];
    if !c.is_object() {
        return Err("no `config` object".into());
    }
    let f = |key: &str| f64_of(&c[key], key);
    let velocity = array_of(&c["velocity_mps"], "velocity_mps", Some(2))?;
    let mut poses = Vec::new();
    for (i, p) in array_of(&c["initial_poses"], "initial_poses", None)?.iter().enumerate() {
        let what = format!("initial_poses[{i}]");
        let p = array_of(p, &what, Some(3))?;
        poses.push(Pose::new(f64_of(&p[0], &what)?, f64_of(&p[1], &what)?, f64_of(&p[2], &what)?));
    }
    let mut edges = Vec::new();
    for (i, e) in array_of(&c["edges"], "edges", None)?.iter().enumerate() {
        let what = format!("edges[{i}]");
        let e = array_of(e, &what, Some(3))?;
        edges.push((u32_of(&e[0], &what)?, u32_of(&e[1], &what)?, f64_of(&e[2], &what)?));
    }
    if poses.len() > messages::MAX_ROBOTS || edges.len() > messages::MAX_EDGES {
        return Err(format!("{} robots and {} edges: more than a run can have", poses.len(), edges.len()));
    }
    let (p, s) = (&c["plant"], &c["sensing"]);
    let model = u32_of(&p["model"], "plant.model")?;
    let frame = u32_of(&s["frame"], "sensing.frame")?;
    // Exports from before `[sensing] model` have the camera, without its keys.
    let sensor_model = if s["model"].is_null() { 0 } else { u32_of(&s["model"], "sensing.model")? };
    let mut config = RunConfig::paper()
        .with_rate(f("rate_hz")?)
        .with_gain(f("gain")?)
        .with_velocity([f64_of(&velocity[0], "velocity_mps")?, f64_of(&velocity[1], "velocity_mps")?])
        .with_robot(f("axle_track_m")?, f("lookahead_m")?, f("max_wheel_speed_mps")?)
        .with_formation(&poses, &edges)
        .with_plant(PlantConfig {
            model: u8::try_from(model).map_err(|_| format!("plant.model: {model} is no model"))?,
            _reserved: [0; 3],
            // Exports from before the external model have none.
            step_timeout_ms: if p["step_timeout_ms"].is_null() {
                0
            } else {
                u32_of(&p["step_timeout_ms"], "plant.step_timeout_ms")?
            },
            mass_kg: f64_of(&p["mass_kg"], "plant.mass_kg")?,
            yaw_inertia_kgm2: f64_of(&p["yaw_inertia_kgm2"], "plant.yaw_inertia_kgm2")?,
            wheel_radius_m: f64_of(&p["wheel_radius_m"], "plant.wheel_radius_m")?,
            velocity_gain: f64_of(&p["velocity_gain"], "plant.velocity_gain")?,
            max_torque_nm: f64_of(&p["max_torque_nm"], "plant.max_torque_nm")?,
            substep_s: f64_of(&p["substep_s"], "plant.substep_s")?,
        })
        .with_sensing(SensingConfig {
            noise_std_m: f64_of(&s["noise_std_m"], "sensing.noise_std_m")?,
            dropout: f64_of(&s["dropout"], "sensing.dropout")?,
            heading_noise_std_rad: f64_of(&s["heading_noise_std_rad"], "sensing.heading_noise_std_rad")?,
            seed: u64_of(&s["seed"], "sensing.seed")?,
            delay_ticks: u32_of(&s["delay_ticks"], "sensing.delay_ticks")?,
            frame: u8::try_from(frame).map_err(|_| format!("sensing.frame: {frame} is no frame"))?,
            model: u8::try_from(sensor_model).map_err(|_| format!("sensing.model: {sensor_model} is no model"))?,
            _reserved: [0; 2],
            range_m: optional_f64(&s["range_m"], "sensing.range_m")?,
            fov_deg: optional_f64(&s["fov_deg"], "sensing.fov_deg")?,
        });
    config.hold_ticks = u32_of(&c["hold_ticks"], "hold_ticks")?;
    config.launcher_pid = u32_of(&c["launcher_pid"], "launcher_pid")?;
    config.event_kind = u32_of(&c["event_kind"], "event_kind")?;
    Ok((config, robot))
}

/// A tick of an export ([`sample_json`]'s inverse; numbers as in [`config_from_json`]) as robot
/// `robot_id`'s sample and its recorded command.
pub fn sample_from_json(t: &Value, robot_id: u32) -> Result<(Sensing, Option<WheelSpeeds>), String> {
    use messages::Pose;
    let pose = array_of(&t["pose"], "pose", Some(3))?;
    let mut s = Sensing::of_robot(robot_id)
        .at(u64_of(&t["tick"], "tick")?, f64_of(&t["time_s"], "time_s")?)
        .with_pose(Pose::new(f64_of(&pose[0], "pose")?, f64_of(&pose[1], "pose")?, f64_of(&pose[2], "pose")?))
        .with_heading(f64_of(&t["heading_rad"], "heading_rad")?);
    match t["frame"].as_str() {
        Some("world") => {}
        Some("body") => s = s.in_body_frame(),
        _ => return Err(format!("frame: {} is not \"world\" or \"body\"", t["frame"])),
    }
    let neighbours = array_of(&t["neighbours"], "neighbours", None)?;
    if neighbours.len() > messages::MAX_NEIGHBOURS {
        return Err(format!("{} neighbours, at most {}", neighbours.len(), messages::MAX_NEIGHBOURS));
    }
    for (i, n) in neighbours.iter().enumerate() {
        let what = format!("neighbours[{i}]");
        let n = array_of(n, &what, Some(4))?;
        let displacement = [f64_of(&n[1], &what)?, f64_of(&n[2], &what)?];
        s = s.with_neighbour(u32_of(&n[0], &what)?, displacement, f64_of(&n[3], &what)?);
    }
    let recorded = match &t["recorded"] {
        Value::Null => None,
        r => {
            let r = array_of(r, "recorded", Some(2))?;
            Some(WheelSpeeds::new(f64_of(&r[0], "recorded")?, f64_of(&r[1], "recorded")?))
        }
    };
    Ok((s, recorded))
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
        "scenario": samples.scenario_name(),
        "mode": samples.mode(),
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
                "step_timeout_ms": c.plant.step_timeout_ms,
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
                "model": c.sensing.model,
                "range_m": num(c.sensing.range_m),
                "fov_deg": num(c.sensing.fov_deg),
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
        FORMAT_VERSION, FrameRecord, Header, LogTime, MAGIC, Mode, RecordWriter, RobotRecord, SensingRecord, TickTiming,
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
    fn an_export_reads_back_as_the_recording_s_samples() {
        let dir = tempfile::tempdir().unwrap();
        recording(dir.path(), 4);
        let out = dir.path().join("robot2.jsonl");
        export(dir.path(), 2, Some(&out)).unwrap();
        let from_bin = Samples::open(dir.path(), 2).unwrap();
        let from_export = Samples::open(&out, 2).unwrap();
        assert_eq!(from_export.config(), from_bin.config());
        assert_eq!(from_export.params_json(), from_bin.params_json());
        assert_eq!((from_export.scenario_name(), from_export.mode()), ("paper-section-4", "lockstep"));
        let a: Vec<Sample> = from_bin.map(Result::unwrap).collect();
        let b: Vec<Sample> = from_export.map(Result::unwrap).collect();
        assert_eq!(a, b);
        // Another robot's ticks are not in it; a broken line is named.
        let Err(e) = Samples::open(&out, 3) else { panic!("robot 3 from robot 2's export") };
        assert!(e.to_string().ends_with("robot2.jsonl holds robot 2's ticks"), "{e}");
        let text = std::fs::read_to_string(&out).unwrap();
        std::fs::write(&out, text.replacen("\"tick\":2,", "\"tick\":-2,", 1)).unwrap();
        let e = Samples::open(&out, 2).unwrap().find_map(Result::err).unwrap();
        assert!(e.to_string().contains("line 4: tick: -2 is not a whole number"), "{e}");
    }

    #[test]
    fn numbers_are_read_to_the_last_bit() {
        assert_eq!(
            quote_numbers(r#"{"a":-1.5e-3,"b\"12":[0,0.09154904574840331],"c":"x1","d":null}"#),
            r#"{"a":"-1.5e-3","b\"12":["0","0.09154904574840331"],"c":"x1","d":null}"#
        );
        // One that serde_json's default parser reads a unit in the last place off.
        let v: Value = serde_json::from_str(&quote_numbers("[0.09154904574840331]")).unwrap();
        assert_eq!(f64_of(&v[0], "x").unwrap().to_bits(), 0.09154904574840331f64.to_bits());
        let v = sample_json(&Sensing::of_robot(1), Some(WheelSpeeds::new(0.09154904574840331, f64::NAN)));
        let (_, recorded) =
            sample_from_json(&serde_json::from_str(&quote_numbers(&v.to_string())).unwrap(), 1).unwrap();
        let recorded = recorded.unwrap();
        assert_eq!(recorded.left_mps.to_bits(), 0.09154904574840331f64.to_bits());
        assert!(recorded.right_mps.is_nan());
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
