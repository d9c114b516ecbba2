//! The run for Foxglove: the same channels in `run.mcap` ([`mcap`], written from the recording)
//! and on a live WebSocket server ([`live`], `launch --live`). Log times are simulation time,
//! t_k = k·dt in ns from 0.
//!
//! Channels: `/tf` (`foxglove.FrameTransforms`, `world` → `robot_<id>`), `/formation`
//! (`foxglove.SceneUpdate`), `/errors` and `/wheels` (JSON with a JSON Schema), `/log`
//! (`foxglove.Log`).

pub mod encode;
pub mod live;
pub mod mcap;
pub mod scene;

use crate::run_folder::recording::FrameRecord;
use encode::CommandLog;
use foxglove::messages::{FrameTransforms, Log, SceneUpdate};
use foxglove::{Channel, Context, FoxgloveError, PartialMetadata, RawChannel, Schema};
use scenario::Scenario;
use scene::SceneBuilder;
use std::sync::Arc;

pub const TF_TOPIC: &str = "/tf";
pub const FORMATION_TOPIC: &str = "/formation";
pub const ERRORS_TOPIC: &str = "/errors";
pub const WHEELS_TOPIC: &str = "/wheels";
pub const LOG_TOPIC: &str = "/log";

/// The five channels on one Foxglove context, and what turns a frame into their messages.
pub struct Channels {
    tf: Channel<FrameTransforms>,
    scene: Channel<SceneUpdate>,
    errors: Arc<RawChannel>,
    wheels: Arc<RawChannel>,
    log: Channel<Log>,
    builder: SceneBuilder,
    commands: CommandLog,
    rate_hz: f64,
}

impl Channels {
    pub fn new(ctx: &Arc<Context>, scenario: &Scenario) -> Result<Self, FoxgloveError> {
        let json = |topic: &str, name: &str, schema: &'static str| {
            ctx.channel_builder(topic)
                .message_encoding("json")
                .schema(Schema::new(name, "jsonschema", schema.as_bytes()))
                .build_raw()
        };
        Ok(Self {
            tf: ctx.channel_builder(TF_TOPIC).build(),
            scene: ctx.channel_builder(FORMATION_TOPIC).build(),
            errors: json(ERRORS_TOPIC, "formation.Errors", encode::ERRORS_SCHEMA)?,
            wheels: json(WHEELS_TOPIC, "formation.Wheels", encode::WHEELS_SCHEMA)?,
            log: ctx.channel_builder(LOG_TOPIC).build(),
            builder: SceneBuilder::new(scenario),
            commands: CommandLog::default(),
            rate_hz: scenario.rate_hz,
        })
    }

    /// Logs tick `rec` on every channel at t_k; returns t_k, ns.
    pub fn log(&mut self, rec: &FrameRecord) -> u64 {
        let t = encode::log_time_ns(rec.tick, self.rate_hz);
        self.tf.log_with_time(&encode::transforms(rec, t), t);
        self.scene.log_with_time(&self.builder.scene(rec, t), t);
        // Serialising these plain structs (numbers, strings, vectors) cannot fail.
        if let Ok(bytes) = serde_json::to_vec(&encode::errors(rec)) {
            self.errors.log_with_meta(&bytes, PartialMetadata::with_log_time(t));
        }
        if let Ok(bytes) = serde_json::to_vec(&encode::wheels(rec)) {
            self.wheels.log_with_meta(&bytes, PartialMetadata::with_log_time(t));
        }
        for line in self.commands.lines(rec, t) {
            self.log.log_with_time(&line, t);
        }
        t
    }
}

#[cfg(test)]
pub(crate) mod tests {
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
        }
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
