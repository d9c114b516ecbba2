//! The scenario's types as the file gives them (serde, `deny_unknown_fields`), their defaults (the
//! paper's values) and what follows from them alone (dt, the ticks, the initial poses). Parsing
//! is [`crate::load`]'s, the checks [`crate::check`]'s, the run's configuration `wire`'s.

use crate::models::{PlantSection, SensingSection};
use crate::{exact, params};
use math::Pose;
use math::kinematics::DiffDrive;
use messages::launch_to_all::EventKind;
use serde::{Deserialize, Serialize};

/// The default scenario, the paper's Section 4 (also shipped as `scenarios/default.toml`).
pub const DEFAULT_SCENARIO_TOML: &str = include_str!("../../scenarios/default.toml");

/// A formation scenario, as the file gives it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// A name for titles and summaries; defaults to the file's stem.
    #[serde(default)]
    pub name: Option<String>,
    /// Control cycle, Hz.
    #[serde(default = "defaults::rate_hz")]
    pub rate_hz: f64,
    /// Simulated time, s.
    #[serde(default = "defaults::duration_s")]
    pub duration_s: f64,
    /// K of eq. (11).
    #[serde(default = "defaults::gain")]
    pub gain: f64,
    /// v*, m/s, world frame.
    #[serde(default = "defaults::velocity", deserialize_with = "exact::velocity")]
    pub velocity: [f64; 2],
    /// m: the formation has settled once every |e_ij| stays below this.
    #[serde(default = "defaults::settle_tolerance")]
    pub settle_tolerance: f64,
    /// Plant watchdog: ticks a missing command is replaced by the robot's last one before its
    /// wheels are stopped.
    #[serde(default = "defaults::hold_ticks")]
    pub hold_ticks: u32,
    /// What the launcher does when an agent exits: `on-failure`, `always` or `never`.
    #[serde(default)]
    pub restart: RestartPolicy,
    /// Restarts per robot before the launcher gives up on it.
    #[serde(default = "defaults::max_restarts")]
    pub max_restarts: u32,
    /// Wall-clock delay between an agent's exit and its restart, s.
    #[serde(default = "defaults::restart_backoff_s")]
    pub restart_backoff_s: f64,
    /// Wall-clock time an agent that is alive may answer nothing before the launcher kills it as
    /// hung (SIGKILL) and the restart policy takes over, s.
    #[serde(default = "defaults::hang_timeout_s")]
    pub hang_timeout_s: f64,
    /// The robot model, shared by all robots.
    #[serde(default)]
    pub robot: RobotModel,
    /// How the plant moves the robots (`[plant]`).
    #[serde(default)]
    pub plant: PlantSection,
    /// What each robot's sensor reports (`[sensing]`).
    #[serde(default)]
    pub sensing: SensingSection,
    /// The robots; ids 1, 2, 3, … in file order.
    pub robots: Vec<RobotStart>,
    /// The formation graph with its desired distances; derived from `shape` when that is given.
    #[serde(default)]
    pub edges: Vec<EdgeDef>,
    /// A target shape instead of `edges`: one [x m, y m] point per robot. The launcher derives a
    /// triangulated, minimally rigid edge set (each robot after the first two joins the two
    /// nearest earlier ones) and its distances.
    #[serde(default, deserialize_with = "exact::shape")]
    pub shape: Option<Vec<[f64; 2]>>,
    /// True when `edges` were derived from `shape` (set by [`Scenario::resolve`]). (No
    /// `skip_serializing_if` on these: the recording's bincode is not self-describing.)
    #[serde(default)]
    pub derived_edges: bool,
    /// Where the processes run (top-level `cpus`: `"auto"`, `"1"`, `"0,2-3"` or `[0, 1]`); the
    /// scheduler's choice when absent. Not part of the recording's scenario (`run.bin` keeps its
    /// layout): [`Scenario::from_toml_str`] takes it out of the text before the rest is read.
    #[serde(skip)]
    pub cpus: Option<crate::cpus::Cpus>,
    /// How the run's iceoryx2 events wake the processes (top-level `events`: `"socket"`, the
    /// default, or `"futex"`). Not part of the recording's scenario either (as `cpus`).
    #[serde(skip)]
    pub events: Option<EventKind>,
}

/// When the launcher restarts an agent that exited.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, bincode::Encode, bincode::Decode)]
#[serde(rename_all = "kebab-case")]
pub enum RestartPolicy {
    /// After a non-zero exit or a signal (a clean exit, for example after SIGTERM, is left alone).
    #[default]
    OnFailure,
    /// After any exit.
    Always,
    /// Never: the robot's command is held, then the robot stops; an agent started by hand rejoins.
    Never,
}

impl RestartPolicy {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::OnFailure => "on-failure",
            Self::Always => "always",
            Self::Never => "never",
        }
    }

    /// Whether an agent that exited (`clean`: with code 0) is to be restarted.
    pub fn restarts(self, clean: bool) -> bool {
        match self {
            Self::OnFailure => !clean,
            Self::Always => true,
            Self::Never => false,
        }
    }
}

impl std::str::FromStr for RestartPolicy {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "on-failure" => Ok(Self::OnFailure),
            "always" => Ok(Self::Always),
            "never" => Ok(Self::Never),
            _ => Err(format!("`{s}` is not a restart policy: use on-failure, always or never")),
        }
    }
}

/// The robot model (`[robot]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotModel {
    /// l, m.
    #[serde(default = "defaults::axle_track")]
    pub axle_track: f64,
    /// c, m; l / 2 when not given.
    #[serde(default)]
    pub lookahead: Option<f64>,
    /// v_m, m/s.
    #[serde(default = "defaults::max_wheel_speed")]
    pub max_wheel_speed: f64,
}

impl Default for RobotModel {
    fn default() -> Self {
        Self { axle_track: defaults::axle_track(), lookahead: None, max_wheel_speed: defaults::max_wheel_speed() }
    }
}

impl RobotModel {
    /// c, m.
    pub fn lookahead_m(&self) -> f64 {
        self.lookahead.unwrap_or(0.5 * self.axle_track)
    }

    pub fn diff_drive(&self) -> DiffDrive {
        DiffDrive {
            axle_track_m: self.axle_track,
            lookahead_m: self.lookahead_m(),
            max_wheel_speed_mps: self.max_wheel_speed,
        }
    }
}

/// One `[[robots]]` entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotStart {
    /// [x m, y m, θ rad] of the axle mid-point, world frame.
    #[serde(deserialize_with = "exact::pose")]
    pub pose: [f64; 3],
    /// The program that drives this robot instead of our `agent`, as argv (`["python3",
    /// "examples/python/paper_agent.py"]`); the launcher appends `--id N --domain D`. A program
    /// without a `/` is looked up in `PATH`; a relative path, and every relative argument, is taken
    /// from the folder the launcher runs in (the program starts there).
    #[serde(default)]
    pub agent: Option<Vec<String>>,
    /// The controller's own parameters (`params = { damping = 0.3 }`), handed to its agent as
    /// `--params JSON`; `launch --param ID.KEY=VALUE` overrides them. Empty: no `--params`.
    #[serde(default)]
    pub params: params::Params,
}

pub use crate::program::{MAX_AGENT_ARG_LEN, MAX_AGENT_ARGS, agent_program_problem};

/// One `[[edges]]` entry.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EdgeDef {
    /// The two robot ids.
    #[serde(deserialize_with = "exact::between")]
    pub between: [u32; 2],
    /// d*_ij, m.
    pub distance: f64,
}

mod defaults {
    pub fn rate_hz() -> f64 {
        20.0
    }
    pub fn duration_s() -> f64 {
        20.0
    }
    pub fn gain() -> f64 {
        0.15
    }
    pub fn velocity() -> [f64; 2] {
        [0.25, 0.25 * 3f64.sqrt()]
    }
    pub fn settle_tolerance() -> f64 {
        0.05
    }
    pub fn hold_ticks() -> u32 {
        2
    }
    pub fn max_restarts() -> u32 {
        10
    }
    pub fn restart_backoff_s() -> f64 {
        0.1
    }
    pub fn hang_timeout_s() -> f64 {
        2.0
    }
    pub fn axle_track() -> f64 {
        0.331
    }
    pub fn max_wheel_speed() -> f64 {
        0.7
    }
}

impl Scenario {
    /// The target shape as points, if the scenario gives one.
    pub fn shape_points(&self) -> Option<Vec<nalgebra::Vector2<f64>>> {
        self.shape.as_ref().map(|s| s.iter().map(|p| nalgebra::Vector2::new(p[0], p[1])).collect())
    }

    pub fn name(&self) -> &str {
        self.name.as_deref().unwrap_or("scenario")
    }

    /// dt = 1 / rate_hz, s.
    pub fn dt_s(&self) -> f64 {
        1.0 / self.rate_hz
    }

    /// t_k = k / rate_hz, s (k / rate rather than k · dt, so that t_151 at 20 Hz is 7.55, not
    /// 7.550000000000001).
    pub fn tick_time_s(&self, tick: u64) -> f64 {
        tick as f64 / self.rate_hz
    }

    /// The last tick N of a run of `duration_s`: ticks 0..=N are run.
    pub fn last_tick(&self, duration_s: f64) -> u64 {
        (duration_s * self.rate_hz + 1e-9).floor() as u64
    }

    pub fn initial_pose(&self, index: usize) -> Pose {
        let p = self.robots[index].pose;
        Pose::new(p[0], p[1], p[2])
    }
}
