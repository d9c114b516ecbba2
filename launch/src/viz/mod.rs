//! The run for Foxglove: the same channels in `run.mcap` ([`mcap`], written from the recording)
//! and on a live WebSocket server ([`live`], `launch --live`). Log times are t_k = origin + k·dt
//! in ns: the origin is 0 (simulation time, the default) or the run's wall-clock start
//! (`--log-time wall`), as [`crate::run_folder::recording::LogTime`] in the recording's header
//! says.
//!
//! Channels ([`Topic`]): `/tf` (`foxglove.FrameTransforms`, `world` → `robot_<id>`), `/formation`
//! (`foxglove.SceneUpdate`), `/errors` and `/wheels` (JSON with a JSON Schema), `/log`
//! (`foxglove.Log`). [`Encoder`] turns frames into [`Message`]s for both.

pub mod encode;
pub mod live;
pub mod mcap;
pub mod scene;
mod ws;

use crate::run_folder::recording::{FrameRecord, Header};
use crate::run_folder::tables::Summary;
use encode::CommandLog;
use foxglove::messages::log::Level;
use foxglove::messages::{FrameTransforms, Log, SceneUpdate};
use foxglove::{Context, Encode, FoxgloveError, PartialMetadata, RawChannel, Schema};
use scene::SceneBuilder;
use std::sync::Arc;

pub const TF_TOPIC: &str = "/tf";
pub const FORMATION_TOPIC: &str = "/formation";
pub const ERRORS_TOPIC: &str = "/errors";
pub const WHEELS_TOPIC: &str = "/wheels";
pub const LOG_TOPIC: &str = "/log";

/// The five channels, in the order they are registered (`run.mcap`) and advertised (live, with
/// channel ids 1 to 5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Topic {
    Tf,
    Formation,
    Errors,
    Wheels,
    Log,
}

impl Topic {
    pub const ALL: [Topic; 5] = [Topic::Tf, Topic::Formation, Topic::Errors, Topic::Wheels, Topic::Log];

    pub fn name(self) -> &'static str {
        match self {
            Topic::Tf => TF_TOPIC,
            Topic::Formation => FORMATION_TOPIC,
            Topic::Errors => ERRORS_TOPIC,
            Topic::Wheels => WHEELS_TOPIC,
            Topic::Log => LOG_TOPIC,
        }
    }

    /// Its place in [`Topic::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// `protobuf` or `json`.
    pub fn message_encoding(self) -> String {
        match self {
            Topic::Tf => FrameTransforms::get_message_encoding(),
            Topic::Formation => SceneUpdate::get_message_encoding(),
            Topic::Log => Log::get_message_encoding(),
            Topic::Errors | Topic::Wheels => "json".into(),
        }
    }

    /// The schema: the SDK's protobuf descriptors, or our JSON Schemas.
    pub fn schema(self) -> Option<Schema> {
        match self {
            Topic::Tf => FrameTransforms::get_schema(),
            Topic::Formation => SceneUpdate::get_schema(),
            Topic::Log => Log::get_schema(),
            Topic::Errors => Some(Schema::new("formation.Errors", "jsonschema", encode::ERRORS_SCHEMA.as_bytes())),
            Topic::Wheels => Some(Schema::new("formation.Wheels", "jsonschema", encode::WHEELS_SCHEMA.as_bytes())),
        }
    }
}

/// One encoded message of the run on one channel.
#[derive(Debug, Clone, PartialEq)]
pub struct Message {
    pub topic: Topic,
    pub log_time_ns: u64,
    pub data: Vec<u8>,
}

/// What the launcher itself logs on `/log` under this name (the run's start, settling and end).
pub const RUN_LOG_NAME: &str = "launch";

/// Turns the frames of a run into its messages, the same for `run.mcap` and the live view: per
/// tick `/tf`, `/formation`, `/errors`, `/wheels` and the tick's `/log` lines; on `/log` also the
/// run's start (at tick 0), the time it settled, and its end ([`Encoder::end`]).
pub struct Encoder {
    builder: SceneBuilder,
    commands: CommandLog,
    rate_hz: f64,
    /// The log time of tick 0, once the first frame said it ([`LogTime::origin_for`]).
    origin_ns: Option<u64>,
    log_time: crate::run_folder::recording::LogTime,
    /// The `/log` line of tick 0.
    start_line: String,
    /// The settling time, when the summary is known before the frames (`run.mcap`): then the
    /// settled line is logged at the tick it names, not at the end.
    settling_ahead: Option<Option<f64>>,
    /// The settle tolerance, m.
    tolerance_m: f64,
    last_tick: Option<u64>,
}

impl Encoder {
    /// The encoder of the recording with `header`.
    pub fn new(header: &Header) -> Self {
        let s = &header.scenario;
        let start_line = format!(
            "run started: scenario `{}`, {} robots, {} mode, {} s at {} Hz (ticks 0 to {}), {} ({} log times)",
            s.name(),
            s.robots.len(),
            header.mode.as_str(),
            header.duration_s,
            s.rate_hz,
            s.last_tick(header.duration_s),
            header.started_at,
            header.log_time.as_str(),
        );
        Self {
            builder: SceneBuilder::new(s),
            commands: CommandLog::default(),
            rate_hz: s.rate_hz,
            origin_ns: None,
            log_time: header.log_time,
            start_line,
            settling_ahead: None,
            tolerance_m: s.settle_tolerance,
            last_tick: None,
        }
    }

    /// Knows the run's summary before its frames (`run.mcap` is written after the run): the
    /// settled line is then logged at the tick it settled.
    pub fn with_summary_ahead(mut self, summary: &Summary) -> Self {
        self.settling_ahead = Some(summary.settling_time_s);
        self
    }

    /// The log time of tick k: origin + k·dt, ns (the origin 0 before the first frame).
    pub fn log_time(&self, tick: u64) -> u64 {
        self.origin_ns.unwrap_or(0).saturating_add(encode::log_time_ns(tick, self.rate_hz))
    }

    /// The messages of tick `rec`, appended to `out`.
    pub fn frame(&mut self, rec: &FrameRecord, out: &mut Vec<Message>) {
        if self.origin_ns.is_none() {
            self.origin_ns = Some(self.log_time.origin_for(rec, self.rate_hz));
        }
        let t = self.log_time(rec.tick);
        if rec.tick == 0 {
            out.push(log_message(t, Level::Info, RUN_LOG_NAME, self.start_line.clone()));
        }
        out.push(encoded(Topic::Tf, t, &encode::transforms(rec, t)));
        out.push(encoded(Topic::Formation, t, &self.builder.scene(rec, t)));
        // Serialising these plain structs (numbers, strings, vectors) cannot fail.
        if let Ok(data) = serde_json::to_vec(&encode::errors(rec)) {
            out.push(Message { topic: Topic::Errors, log_time_ns: t, data });
        }
        if let Ok(data) = serde_json::to_vec(&encode::wheels(rec)) {
            out.push(Message { topic: Topic::Wheels, log_time_ns: t, data });
        }
        for line in self.commands.lines(rec, t) {
            out.push(encoded(Topic::Log, t, &line));
        }
        if let Some(Some(s)) = self.settling_ahead
            && s.to_bits() == rec.time_s.to_bits()
        {
            out.push(log_message(t, Level::Info, RUN_LOG_NAME, settled_line(s, self.tolerance_m)));
        }
        self.last_tick = Some(rec.tick);
    }

    /// The `/log` lines of the run's end, at the last tick's log time: whether it settled (when
    /// not logged at its tick already) and how it ended.
    pub fn end(&self, summary: &Summary) -> Vec<Message> {
        let last = self.last_tick.unwrap_or(summary.ticks.saturating_sub(1));
        let t = self.log_time(last);
        let tol = summary.settle_tolerance_m;
        let mut out = Vec::new();
        match summary.settling_time_s {
            Some(s) if self.settling_ahead.is_none() => {
                out.push(log_message(t, Level::Info, RUN_LOG_NAME, settled_line(s, tol)))
            }
            Some(_) => {}
            None => out.push(log_message(
                t,
                Level::Warning,
                RUN_LOG_NAME,
                format!(
                    "did not settle: |e_ij| < {tol} m was not held to the end (max |e_ij| = {:.4} m at the end)",
                    summary.final_max_error_m
                ),
            )),
        }
        let time_s = encode::log_time_ns(last, self.rate_hz) as f64 / 1e9;
        let (level, line) = if summary.complete {
            (Level::Info, format!("run ended at tick {last} (t = {time_s:.2} s): all {} ticks", summary.ticks))
        } else {
            (
                Level::Warning,
                format!(
                    "run ended early at tick {last} (t = {time_s:.2} s): {} of {} ticks (stopped by a signal or a failure)",
                    summary.ticks, summary.expected_ticks
                ),
            )
        };
        out.push(log_message(t, level, RUN_LOG_NAME, line));
        out
    }
}

fn settled_line(settling_time_s: f64, tolerance_m: f64) -> String {
    format!("settled at t = {settling_time_s:.2} s: every |e_ij| < {tolerance_m} m from then to the end")
}

fn log_message(t: u64, level: Level, name: &str, line: String) -> Message {
    encoded(Topic::Log, t, &encode::log(t, level, name, line))
}

fn encoded(topic: Topic, t: u64, msg: &impl Encode) -> Message {
    let mut data = Vec::with_capacity(msg.encoded_len().unwrap_or(256));
    // Into a growing Vec, protobuf encoding cannot run out of room, its only failure.
    let _ = msg.encode(&mut data);
    Message { topic, log_time_ns: t, data }
}

/// The five channels on one Foxglove context (the `run.mcap` writer's), as raw channels that log
/// [`Message`]s.
pub struct Channels {
    raw: Vec<Arc<RawChannel>>,
}

impl Channels {
    pub fn new(ctx: &Arc<Context>) -> Result<Self, FoxgloveError> {
        let raw = Topic::ALL
            .iter()
            .map(|t| {
                ctx.channel_builder(t.name()).message_encoding(t.message_encoding()).schema(t.schema()).build_raw()
            })
            .collect::<Result<_, _>>()?;
        Ok(Self { raw })
    }

    pub fn log(&self, m: &Message) {
        if let Some(c) = self.raw.get(m.topic.index()) {
            c.log_with_meta(&m.data, PartialMetadata::with_log_time(m.log_time_ns));
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    /// Polls `cond` every 10 ms until it holds (true) or `timeout` passes (false).
    pub(crate) fn wait_until(timeout: std::time::Duration, mut cond: impl FnMut() -> bool) -> bool {
        let start = std::time::Instant::now();
        while !cond() {
            if start.elapsed() > timeout {
                return false;
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        true
    }

    use crate::run_folder::recording::{EdgeRecord, FrameRecord, RobotRecord, TickTiming};
    use messages::{Pose, WheelSpeeds};
    use scenario::Scenario;

    /// A made-up frame of `s` at tick k: the robots at their starts moved a little with k, values
    /// with long mantissas so that a rounding anywhere would show.
    pub(crate) fn record_of(s: &Scenario, k: u64) -> FrameRecord {
        let c = s.robot.lookahead_m();
        let robots: Vec<RobotRecord> = (0..s.robots.len())
            .map(|i| {
                let p = s.initial_pose(i);
                let f = k as f64 / 7.0 + i as f64 / 3.0;
                RobotRecord {
                    pose: Pose::new(p.x_m + 0.1 * f, p.y_m - f / 9.0, p.theta_rad + f.sin() / 10.0),
                    applied: WheelSpeeds { left_mps: 0.1 + f / 17.0, right_mps: 0.3 - f / 13.0 },
                    wheels: WheelSpeeds { left_mps: 0.1 + f / 17.0, right_mps: 0.3 - f / 13.0 },
                    torque_nm: [0.0; 2],
                    command: if i == 1 && (3..5).contains(&k) {
                        messages::plant_to_launch::CommandSource::Held
                    } else {
                        messages::plant_to_launch::CommandSource::Fresh
                    },
                    sensing_latency_ns: 0,
                    command_latency_ns: 0,
                    commanded: None,
                    sensing: Default::default(),
                }
            })
            .collect();
        let edges = s
            .edges
            .iter()
            .map(|e| {
                let (a, b) = (e.between[0] as usize - 1, e.between[1] as usize - 1);
                let pa = math::kinematics::control_point(&robots[a].pose.into(), c);
                let pb = math::kinematics::control_point(&robots[b].pose.into(), c);
                let d = (pa - pb).norm();
                EdgeRecord { i: e.between[0], j: e.between[1], distance_m: d, error_m: d - e.distance }
            })
            .collect();
        FrameRecord {
            tick: k,
            time_s: s.tick_time_s(k),
            robots,
            edges,
            timing: TickTiming::default(),
            events: Vec::new(),
            logs: Vec::new(),
        }
    }
}

#[cfg(test)]
mod encoder_tests {
    use super::*;
    use crate::run_folder::recording::{EdgeRecord, LogTime, test_header};
    use crate::run_folder::tables::Tally;
    use foxglove::Decode;

    /// Frames 0..n of the default scenario whose one edge error is `errors[k]`.
    fn frames(errors: &[f64]) -> Vec<FrameRecord> {
        let s = scenario::Scenario::default_scenario();
        errors
            .iter()
            .enumerate()
            .map(|(k, &e)| {
                let mut f = tests::record_of(&s, k as u64);
                f.time_s = s.tick_time_s(k as u64);
                f.edges = vec![EdgeRecord { i: 1, j: 2, distance_m: 1.0 + e, error_m: e }];
                f
            })
            .collect()
    }

    /// The launcher's own `/log` lines (not the plant's).
    fn logs(msgs: &[Message]) -> Vec<(u64, String)> {
        msgs.iter()
            .filter(|m| m.topic == Topic::Log)
            .map(|m| Log::decode(m.data.as_slice()).unwrap())
            .filter(|l| l.name == RUN_LOG_NAME)
            .map(|l| (l.timestamp.unwrap().total_nanos(), l.message))
            .collect()
    }

    /// Every message of `frames` and the end, as `run.mcap` (summary ahead) or live logs them.
    fn encode(header: &Header, frames: &[FrameRecord], ahead: bool) -> Vec<Message> {
        let mut tally = Tally::new(header);
        frames.iter().for_each(|f| tally.push(f));
        let summary = tally.finish(header);
        let mut enc = Encoder::new(header);
        if ahead {
            enc = enc.with_summary_ahead(&summary);
        }
        let mut out = Vec::new();
        frames.iter().for_each(|f| enc.frame(f, &mut out));
        out.extend(enc.end(&summary));
        out
    }

    #[test]
    fn the_log_has_the_start_the_settling_at_its_tick_and_the_end() {
        let h = test_header();
        let tol = h.scenario.settle_tolerance;
        // Outside, inside, outside again, then inside to the end: settled from tick 3.
        let f = frames(&[1.0, tol / 2.0, 2.0 * tol, tol / 3.0, tol / 4.0]);
        let l = logs(&encode(&h, &f, true));
        let dt = 50_000_000;
        assert_eq!(l.len(), 3, "{l:?}");
        assert!(
            l[0].0 == 0 && l[0].1.starts_with("run started: scenario `paper-section-4`, 3 robots, lockstep mode"),
            "{l:?}"
        );
        assert_eq!(
            (l[1].0, l[1].1.as_str()),
            (3 * dt, "settled at t = 0.15 s: every |e_ij| < 0.05 m from then to the end")
        );
        assert!(
            l[2].0 == 4 * dt && l[2].1.starts_with("run ended early at tick 4 (t = 0.20 s): 5 of 401 ticks"),
            "{l:?}"
        );
        // Live, the settling is known at the end only: logged there.
        let l = logs(&encode(&h, &f, false));
        assert_eq!(l.iter().map(|x| x.0).collect::<Vec<_>>(), [0, 4 * dt, 4 * dt]);
        assert!(l[1].1.starts_with("settled at t = 0.15 s"), "{l:?}");
        // Outside at the end: not settled, said at the end.
        let l = logs(&encode(&h, &frames(&[tol / 2.0, 1.0]), true));
        assert!(l[1].1.starts_with("did not settle: |e_ij| < 0.05 m was not held to the end"), "{l:?}");
    }

    #[test]
    fn a_complete_run_ends_with_all_its_ticks() {
        let h = test_header();
        let f = frames(&vec![1.0; 401]);
        let l = logs(&encode(&h, &f, true));
        let end = l.last().unwrap();
        assert_eq!(end.0, 400 * 50_000_000);
        assert_eq!(end.1, "run ended at tick 400 (t = 20.00 s): all 401 ticks");
    }

    #[test]
    fn wall_log_times_start_when_tick_0_was_sent() {
        // The header was written 0.7 s before tick 0 went out (the processes started between).
        let origin = 1_780_000_000_123_456_789;
        let h =
            Header { log_time: LogTime::Wall { wall_ns: origin - 700_000_000, monotonic_ns: 5_000 }, ..test_header() };
        let mut f = frames(&[1.0, 1.0, 1.0]);
        f[0].timing.tick_sent_ns = 5_000 + 700_000_000;
        let msgs = encode(&h, &f, true);
        for m in &msgs {
            assert!(m.log_time_ns >= origin && (m.log_time_ns - origin) % 50_000_000 == 0, "{m:?}");
        }
        let tf = msgs.iter().filter(|m| m.topic == Topic::Tf).nth(2).unwrap();
        assert_eq!(tf.log_time_ns, origin + 100_000_000);
        let stamp = FrameTransforms::decode(tf.data.as_slice()).unwrap().transforms[0].timestamp.unwrap();
        assert_eq!(stamp.total_nanos(), origin + 100_000_000);
        assert!(logs(&msgs)[0].1.ends_with("(wall log times)"));
    }
}

#[cfg(test)]
mod layout_tests {
    /// `docs/foxglove-layout.json` parses and names only this module's topics and frames.
    #[test]
    fn the_layout_names_our_topics() {
        let text = include_str!("../../../docs/foxglove-layout.json");
        let v: serde_json::Value = serde_json::from_str(text).unwrap();
        let panels = v["configById"].as_object().unwrap();
        assert_eq!(panels["3D!formation"]["followTf"], "robot_1");
        assert_eq!(panels["3D!formation"]["fixedFrame"], super::encode::WORLD_FRAME);
        assert!(panels["3D!formation"]["topics"][super::FORMATION_TOPIC]["visible"].as_bool().unwrap());
        for (panel, topic) in [("Plot!errors", super::ERRORS_TOPIC), ("Plot!wheels", super::WHEELS_TOPIC)] {
            let paths = panels[panel]["paths"].as_array().unwrap();
            assert!(!paths.is_empty());
            for p in paths {
                assert!(p["value"].as_str().unwrap().starts_with(&format!("{topic}.")), "{p}");
            }
        }
        assert_eq!(panels["RosOut!log"]["topicToRender"], super::LOG_TOPIC);
    }

    /// The layout uses the app's current names, and labels the error series with the edge names
    /// the run's files use (`1-2`, `2-3`, `1-3` for the default scenario).
    #[test]
    fn the_layout_uses_current_keys_and_the_edge_names() {
        let text = include_str!("../../../docs/foxglove-layout.json");
        let v: serde_json::Value = serde_json::from_str(text).unwrap();
        let panels = v["configById"].as_object().unwrap();
        let tf = &panels["3D!formation"]["scene"]["transforms"];
        assert!(tf["axisScale"].is_number() && tf.get("axisSize").is_none(), "{tf}");
        for panel in ["Plot!errors", "Plot!wheels"] {
            assert!(panels[panel]["foxglovePanelTitle"].is_string(), "{panel}");
            assert!(panels[panel].get("title").is_none(), "{panel}: `title` is deprecated");
        }
        let labels: Vec<_> =
            panels["Plot!errors"]["paths"].as_array().unwrap().iter().map(|p| p["label"].as_str().unwrap()).collect();
        let names = super::encode::edge_names(&scenario::Scenario::default_scenario());
        assert_eq!(labels, names);
        for (k, p) in panels["Plot!errors"]["paths"].as_array().unwrap().iter().enumerate() {
            assert_eq!(p["value"], format!("{}.errors_m[{k}]", super::ERRORS_TOPIC));
        }
    }
}
