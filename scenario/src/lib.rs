//! The scenario file (TOML): what to run. Parsed with serde (`deny_unknown_fields`), then
//! [`Scenario::validate`] rejects every value the system cannot run, naming the field and value.
//!
//! A missing top-level or `[robot]` key takes the paper's value (Section 4 with ERRATA §4–5):
//! `rate_hz = 20`, `duration_s = 20`, `gain = 0.15`, `velocity = [0.25, 0.25·√3]`,
//! `settle_tolerance = 0.05`, `hold_ticks = 2`, `restart = "on-failure"`, `max_restarts = 10`,
//! `restart_backoff_s = 0.1`, `hang_timeout_s = 2`, `robot.axle_track = 0.331` (Pioneer P3-DX),
//! `robot.lookahead = axle_track / 2`, `robot.max_wheel_speed = 0.7`. `robots` and `edges` are
//! required. `[plant]` and `[sensing]` ([`models`]) default to today's plant: kinematic robots and
//! an ideal world-frame sensor.
//!
//! ```
//! use scenario::Scenario;
//!
//! // The paper's scenario parses, validates, and becomes the run's configuration.
//! let s = Scenario::from_toml_str(scenario::DEFAULT_SCENARIO_TOML, "default").unwrap();
//! s.validate().unwrap();
//! assert_eq!((s.run_config(0).robot_count, s.run_config(0).rate_hz), (3, 20.0));
//!
//! // A bad value is refused naming the field and the value.
//! let bad = scenario::DEFAULT_SCENARIO_TOML.replace("gain = 0.15", "gain = -1.0");
//! let e = Scenario::from_toml_str(&bad, "bad.toml").unwrap().validate().unwrap_err();
//! assert!(e.to_string().contains("gain") && e.to_string().contains("-1"), "{e}");
//! ```

pub mod cpus;
pub mod credentials;
mod exact;
pub mod limits;
pub mod models;
pub mod name;
pub mod params;
pub mod seconds;
pub mod tls;

use math::Pose;
use math::kinematics::{DiffDrive, control_point};
use messages::launch_to_all::{EdgeSpec, EventKind, RunConfig, SensingConfig};
use messages::{MAX_EDGES, MAX_ROBOTS};
pub use models::{PlantModel, PlantSection, RangeBearingSection, SensingModel, SensingSection};
use serde::{Deserialize, Serialize};
use std::path::Path;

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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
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

/// The most arguments of a robot's `agent` program, and the longest one, bytes.
pub const MAX_AGENT_ARGS: usize = 64;
pub const MAX_AGENT_ARG_LEN: usize = 4096;

/// Why a robot's `agent` program cannot be run as given; `None` when it can.
pub fn agent_program_problem(argv: &[String]) -> Option<String> {
    if argv.is_empty() || argv[0].is_empty() {
        return Some("the program is empty: give its argv, such as [\"python3\", \"my_agent.py\"]".into());
    }
    if argv.len() > MAX_AGENT_ARGS {
        return Some(format!("{} arguments; at most {MAX_AGENT_ARGS}", argv.len()));
    }
    if let Some(a) = argv.iter().find(|a| a.len() > MAX_AGENT_ARG_LEN) {
        return Some(format!("an argument of {} bytes; at most {MAX_AGENT_ARG_LEN}", a.len()));
    }
    if argv.iter().any(|a| a.contains('\0')) {
        return Some("an argument holds a NUL character".into());
    }
    None
}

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

/// Why a scenario cannot be run. Every variant names the field and the value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    #[error("cannot read scenario file {path}: {message}")]
    Read { path: String, message: String },
    #[error("scenario file {path} is larger than the limit of {max} bytes (1 MiB)")]
    TooLarge { path: String, max: u64 },
    #[error("scenario file {path} is not a regular file (it is {kind})")]
    NotAFile { path: String, kind: &'static str },
    #[error("scenario {origin}: {message}")]
    Parse { origin: String, message: String },
    #[error("`{field}` must be a finite number, got {}", limits::shown(*.value))]
    NotFinite { field: String, value: f64 },
    #[error("`robots[{index}].agent` = {argv:?}: {why}")]
    BadAgent { index: usize, argv: Vec<String>, why: String },
    #[error("`{field}` must be positive, got {}", limits::shown(*.value))]
    NotPositive { field: String, value: f64 },
    #[error("`{field}` must not be negative, got {}", limits::shown(*.value))]
    Negative { field: String, value: f64 },
    #[error("`{field}` must be at least 1, got {}", limits::shown(*.value))]
    TooFewTicks { field: String, value: f64 },
    #[error("`robots` lists {count} robot(s); a formation needs at least 2")]
    TooFewRobots { count: usize },
    #[error("`robots` lists {count} robots; at most {max} are supported")]
    TooManyRobots { count: usize, max: usize },
    #[error("neither `edges` nor `shape` is given: a formation needs its graph")]
    NoEdges,
    #[error("`edges` lists {count} edges; at most {max} are supported")]
    TooManyEdges { count: usize, max: usize },
    #[error("`edges[{index}].between` = [{a}, {b}] names robot {id}, but the scenario has robots 1 to {count}")]
    UnknownRobot { index: usize, a: u32, b: u32, id: u32, count: usize },
    #[error("`edges[{index}].between` = [{id}, {id}] joins robot {id} to itself")]
    SelfEdge { index: usize, id: u32 },
    #[error("`edges[{index}].between` = [{a}, {b}] repeats the pair of `edges[{first}]`")]
    DuplicateEdge { index: usize, a: u32, b: u32, first: usize },
    #[error("`edges` does not join robot {id} to the others; the formation graph must be connected")]
    Disconnected { id: u32 },
    #[error("three robots need the three edges of the triangle; `edges` has no edge between robots {a} and {b}")]
    MissingTriangleEdge { a: u32, b: u32 },
    #[error(
        "`edges` distances are not realizable: d_{i}{j} = {d_ij} is not below d_{i}{k} + d_{j}{k} = {sum} (strict triangle inequality)"
    )]
    NotRealizable { i: u32, j: u32, k: u32, d_ij: f64, sum: f64 },
    #[error(
        "`robots[*].pose`: the initial control points of robots 1, 2, 3 are collinear (det[p12, p23] = {det:e} m²); Assumption 1 needs a proper triangle"
    )]
    Collinear { det: f64 },
    #[error(
        "`robots[{a_index}].pose` and `robots[{b_index}].pose`: the initial control points of robots {a} and {b} coincide (at [{x}, {y}])"
    )]
    Coinciding { a: u32, b: u32, a_index: usize, b_index: usize, x: f64, y: f64 },
    #[error("`edges`: {0}")]
    Rigidity(#[from] math::rigidity::RigidityError),
    #[error(transparent)]
    Seconds(#[from] crate::seconds::SecondsError),
    #[error("`cpus` = {value}: {why} (use \"auto\", or CPU numbers and ranges such as \"1\", \"0,2-3\" or [0, 1])")]
    Cpus { value: String, why: String },
    #[error("`events` = {value}: {why}")]
    Events { value: String, why: String },
    #[error("give either `edges` or `shape`, not both")]
    ShapeAndEdges,
    #[error("`shape` has {points} points, but `robots` lists {robots} robots")]
    ShapeLength { points: usize, robots: usize },
    #[error(
        "`shape[{index}]` cannot be joined to two earlier points off one line with it: the shape is collinear there"
    )]
    ShapeCollinear { index: usize },
    #[error("`shape[{a}]` and `shape[{b}]` coincide")]
    ShapeCoinciding { a: usize, b: usize },
    #[error(
        "`velocity` = [{vx}, {vy}] has |v*| = {norm} m/s, not below `robot.max_wheel_speed` = {max} m/s: no robot can travel that fast and the formation would never settle (ERRATA §4)"
    )]
    VelocityTooFast { vx: f64, vy: f64, norm: f64, max: f64 },
    #[error("`{field}` must be in {range}, got {}", limits::shown(*.value))]
    OutOfRange { field: String, value: f64, range: String },
    #[error("`plant.substep_s` = {substep_s} s is longer than the tick (1 / rate_hz = {dt_s} s)")]
    SubstepTooLong { substep_s: f64, dt_s: f64 },
    #[error(
        "`plant.substep_s` = {} s cuts the tick (1 / rate_hz = {dt_s} s) into {} sub-steps; at most {max} are allowed",
        limits::shown(*.substep_s), limits::shown(*.substeps)
    )]
    TooManySubsteps { substep_s: f64, dt_s: f64, substeps: f64, max: u32 },
    #[error(
        "`{field}` = {} s is shorter than two ticks (2 / rate_hz = {min} s): every agent would be killed as hung before it could answer",
        limits::shown(*.value)
    )]
    HangTimeoutTooShort { field: String, value: f64, min: f64 },
    #[error(
        "`plant.velocity_gain` = {} N·m·s/rad with `plant.mass_kg` = {} kg gives the wheel loop a time constant of {} s, shorter than the sub-step of {} s (the tick cut into ⌈dt / plant.substep_s⌉ steps): the discrete loop would overshoot; lower the gain or `plant.substep_s`, or raise the mass",
        limits::shown(*.gain), limits::shown(*.mass_kg), limits::shown(*.time_constant_s), limits::shown(*.substep_s)
    )]
    LoopTooStiff { gain: f64, mass_kg: f64, time_constant_s: f64, substep_s: f64 },
    #[error("`sensing.delay_ticks` must be at most {max}, got {value}")]
    DelayTooLong { value: u32, max: u32 },
    #[error(
        "`sensing.heading_noise_std_rad` = {value}: heading noise only acts with `sensing.frame = \"body\"` (in the world frame the agent rotates nothing)"
    )]
    HeadingNoiseInWorldFrame { value: f64 },
    #[error(
        "`sensing.model` = \"{model}\" {}",
        if *.given { "takes no `[sensing.range_bearing]` table (its keys are the range_bearing model's: set `model = \"range_bearing\"` or remove it)" }
        else { "needs a `[sensing.range_bearing]` table with `range_m` and `fov_deg`" }
    )]
    SensingModelTable { model: &'static str, given: bool },
    #[error(
        "`plant.{key}` is given but `plant.model` = \"{model}\": it is a key of the external model (set `model = \"external\"` or remove it)"
    )]
    ExternalKey { key: &'static str, model: &'static str },
    #[error(
        "`plant.model` = \"external\" needs `plant.program`, the model program's argv (such as [\"python3\", \"examples/python/kinematic_model.py\"]), or `launch --plant-model PROGRAM`"
    )]
    NoPlantProgram,
    #[error("`plant.program` = {argv:?}: {why}")]
    BadPlantProgram { argv: Vec<String>, why: String },
}

fn positive(field: &str, value: f64) -> Result<(), ScenarioError> {
    if !value.is_finite() {
        return Err(ScenarioError::NotFinite { field: field.into(), value });
    }
    if value <= 0.0 {
        return Err(ScenarioError::NotPositive { field: field.into(), value });
    }
    Ok(())
}

fn finite(field: &str, value: f64) -> Result<(), ScenarioError> {
    if !value.is_finite() {
        return Err(ScenarioError::NotFinite { field: field.into(), value });
    }
    Ok(())
}

/// A key taken out of a scenario's text: the text without it, and its value (parsed, and as
/// written); the error is the value as written and why it does not parse.
type Taken<'t> = Result<(std::borrow::Cow<'t, str>, Option<(toml::Value, String)>), (String, String)>;

/// Takes the top-level key `name` out of a scenario's text: its value (as TOML), and the text with
/// the key and value blanked (spaces, newlines kept, so that error positions in the rest stay
/// right). Text that does not parse is handed on untouched for the scenario parser to report.
fn take_key<'t>(text: &'t str, name: &str) -> Taken<'t> {
    let Ok(doc) = toml::de::DeTable::parse(text) else { return Ok((text.into(), None)) };
    let Some((key, value)) = doc.get_ref().iter().find(|(k, _)| k.get_ref().as_ref() == name) else {
        return Ok((text.into(), None));
    };
    let (span, value_span) = (key.span().start..value.span().end, value.span());
    let shown = text[value_span.clone()].to_string();
    let mut parsed: toml::Table = format!("{name} = {shown}").parse().map_err(|e| (shown.clone(), format!("{e}")))?;
    let value = parsed.remove(name).ok_or_else(|| (shown.clone(), format!("no value for `{name}`")))?;
    let mut blanked = text.to_string();
    let spaces: String = text[span.clone()].chars().map(|c| if c == '\n' { '\n' } else { ' ' }).collect();
    blanked.replace_range(span, &spaces);
    Ok((blanked.into(), Some((value, shown))))
}

/// The top-level `cpus` key, taken out of the text (see [`take_key`]).
fn take_cpus(text: &str) -> Result<(std::borrow::Cow<'_, str>, Option<crate::cpus::Cpus>), ScenarioError> {
    let bad = |value: &str, why: String| ScenarioError::Cpus { value: value.to_string(), why };
    let (text, found) = take_key(text, "cpus").map_err(|(value, why)| bad(&value, why))?;
    let Some((value, shown)) = found else { return Ok((text, None)) };
    let cpus = crate::cpus::from_toml(&value).map_err(|e| bad(&shown, e.why))?;
    Ok((text, Some(cpus)))
}

/// The top-level `events` key, taken out of the text (see [`take_key`]).
fn take_events(text: &str) -> Result<(std::borrow::Cow<'_, str>, Option<EventKind>), ScenarioError> {
    let bad = |value: &str, why: String| ScenarioError::Events { value: value.to_string(), why };
    let (text, found) = take_key(text, "events").map_err(|(value, why)| bad(&value, why))?;
    let Some((value, shown)) = found else { return Ok((text, None)) };
    let kind = value.as_str().ok_or_else(|| bad(&shown, "not a string".into()))?;
    let kind = kind.parse::<EventKind>().map_err(|why| bad(&shown, why))?;
    Ok((text, Some(kind)))
}

/// The restart back-off, from the scenario or `--restart-backoff` (`field` names which): a time of
/// at most [`limits::MAX_BACKOFF_S`].
pub fn check_backoff(field: &str, value: f64) -> Result<(), ScenarioError> {
    crate::seconds::seconds(field, value)?;
    if value > limits::MAX_BACKOFF_S {
        return Err(limits::out_of_range(field, value, format!("[0, {}] s", limits::MAX_BACKOFF_S)));
    }
    Ok(())
}

/// The hang timeout, from the scenario or `--hang-timeout` (`field` names which): a time of at
/// least two ticks of `rate_hz`.
pub fn check_hang_timeout(field: &str, value: f64, rate_hz: f64) -> Result<(), ScenarioError> {
    crate::seconds::positive_seconds(field, value)?;
    let min = limits::MIN_HANG_TIMEOUT_TICKS / rate_hz;
    if value < min {
        return Err(ScenarioError::HangTimeoutTooShort { field: field.into(), value, min });
    }
    Ok(())
}

/// Control points closer than this count as coinciding, m.
pub const COINCIDENT_TOLERANCE_M: f64 = 1e-6;
/// |det[p12, p23]| / (‖p12‖ ‖p23‖) below this counts as collinear (the sine of the angle).
pub const COLLINEAR_TOLERANCE: f64 = 1e-9;

impl Scenario {
    /// Parses TOML text; `origin` names it in errors (a path, or "default"). Does not validate.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ScenarioError> {
        let (text, cpus) = take_cpus(text)?;
        let (text, events) = take_events(&text)?;
        let mut s: Scenario = toml::from_str(&text)
            // The message quotes the file: its control characters are escaped before it is printed.
            .map_err(|e| ScenarioError::Parse {
                origin: origin.into(),
                message: name::printable_lines(&e.to_string()),
            })?;
        s.cpus = cpus;
        s.events = events;
        if s.name.is_none() {
            s.name = Some(
                Path::new(origin)
                    .file_stem()
                    .map(|x| x.to_string_lossy().into_owned())
                    .unwrap_or_else(|| origin.into()),
            );
        }
        Ok(s)
    }

    /// Reads (at most [`limits::MAX_SCENARIO_BYTES`] of a regular file), parses, resolves and
    /// validates a scenario file.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let text = read_capped(path)?;
        let mut s = Self::from_toml_str(&text, &path.display().to_string())?;
        s.resolve()?;
        s.validate()?;
        Ok(s)
    }

    /// Derives `edges` from `shape` when the scenario gives a shape (once; a resolved scenario,
    /// such as a recording's, is left as it is).
    pub fn resolve(&mut self) -> Result<(), ScenarioError> {
        let Some(shape) = &self.shape else { return Ok(()) };
        if self.derived_edges {
            return Ok(());
        }
        if !self.edges.is_empty() {
            return Err(ScenarioError::ShapeAndEdges);
        }
        if shape.len() != self.robots.len() {
            return Err(ScenarioError::ShapeLength { points: shape.len(), robots: self.robots.len() });
        }
        for (k, p) in shape.iter().enumerate() {
            limits::within(&format!("shape[{k}][0]"), p[0], limits::MAX_LENGTH_M)?;
            limits::within(&format!("shape[{k}][1]"), p[1], limits::MAX_LENGTH_M)?;
        }
        let pts = self.shape_points().unwrap_or_default();
        for a in 0..pts.len() {
            for b in a + 1..pts.len() {
                if (pts[a] - pts[b]).norm() < COINCIDENT_TOLERANCE_M {
                    return Err(ScenarioError::ShapeCoinciding { a, b });
                }
            }
        }
        let edges = math::rigidity::shape_edges(&pts).map_err(|index| ScenarioError::ShapeCollinear { index })?;
        self.edges =
            edges.iter().map(|e| EdgeDef { between: [e.i as u32 + 1, e.j as u32 + 1], distance: e.d }).collect();
        self.derived_edges = true;
        Ok(())
    }

    /// The target shape as points, if the scenario gives one.
    pub fn shape_points(&self) -> Option<Vec<nalgebra::Vector2<f64>>> {
        self.shape.as_ref().map(|s| s.iter().map(|p| nalgebra::Vector2::new(p[0], p[1])).collect())
    }

    /// The paper's Section 4 scenario (ERRATA §5).
    // The default scenario is compiled in, and a unit test parses, resolves and validates it.
    #[allow(clippy::expect_used)]
    pub fn default_scenario() -> Self {
        let mut s = Self::from_toml_str(DEFAULT_SCENARIO_TOML, "default").expect("the default scenario parses");
        s.resolve().expect("the default scenario resolves");
        s.validate().expect("the default scenario is valid");
        s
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

    /// Checks every value; the first problem found is returned.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        use limits::*;
        positive_at_most("rate_hz", self.rate_hz, MAX_RATE_HZ)?;
        positive("duration_s", self.duration_s)?;
        crate::seconds::seconds("duration_s", self.duration_s)?;
        if self.duration_s * self.rate_hz < 1.0 {
            return Err(ScenarioError::TooFewTicks {
                field: "duration_s × rate_hz".into(),
                value: self.duration_s * self.rate_hz,
            });
        }
        positive_at_most("gain", self.gain, MAX_GAIN)?;
        within("velocity[0]", self.velocity[0], MAX_SPEED_MPS)?;
        within("velocity[1]", self.velocity[1], MAX_SPEED_MPS)?;
        positive_at_most("settle_tolerance", self.settle_tolerance, MAX_LENGTH_M)?;
        count_at_most("hold_ticks", self.hold_ticks, MAX_HOLD_TICKS)?;
        count_at_most("max_restarts", self.max_restarts, MAX_RESTARTS)?;
        check_backoff("restart_backoff_s", self.restart_backoff_s)?;
        check_hang_timeout("hang_timeout_s", self.hang_timeout_s, self.rate_hz)?;
        limits::in_range("robot.axle_track", self.robot.axle_track, limits::MIN_ROBOT_SIZE_M, MAX_ROBOT_SIZE_M)?;
        if let Some(c) = self.robot.lookahead {
            positive_at_most("robot.lookahead", c, MAX_ROBOT_SIZE_M)?;
        }
        positive_at_most("robot.max_wheel_speed", self.robot.max_wheel_speed, MAX_SPEED_MPS)?;
        self.plant.validate(self.dt_s(), self.robot.axle_track)?;
        self.sensing.validate()?;

        let n = self.robots.len();
        if n < 2 {
            return Err(ScenarioError::TooFewRobots { count: n });
        }
        if n > MAX_ROBOTS {
            return Err(ScenarioError::TooManyRobots { count: n, max: MAX_ROBOTS });
        }
        for (index, r) in self.robots.iter().enumerate() {
            for (k, v) in r.pose.iter().enumerate() {
                let max = if k == 2 { MAX_HEADING_RAD } else { MAX_LENGTH_M };
                within(&format!("robots[{index}].pose[{k}]"), *v, max)?;
            }
            if let Some(argv) = &r.agent
                && let Some(why) = agent_program_problem(argv)
            {
                return Err(ScenarioError::BadAgent { index, argv: argv.clone(), why });
            }
        }
        self.validate_edges()?;
        self.validate_initial_points()?;

        let norm = (self.velocity[0].powi(2) + self.velocity[1].powi(2)).sqrt();
        if norm >= self.robot.max_wheel_speed {
            return Err(ScenarioError::VelocityTooFast {
                vx: self.velocity[0],
                vy: self.velocity[1],
                norm,
                max: self.robot.max_wheel_speed,
            });
        }
        Ok(())
    }

    fn validate_edges(&self) -> Result<(), ScenarioError> {
        let n = self.robots.len();
        if self.edges.is_empty() {
            return Err(ScenarioError::NoEdges);
        }
        if self.edges.len() > MAX_EDGES {
            return Err(ScenarioError::TooManyEdges { count: self.edges.len(), max: MAX_EDGES });
        }
        for (index, e) in self.edges.iter().enumerate() {
            let [a, b] = e.between;
            for id in [a, b] {
                if id == 0 || id as usize > n {
                    return Err(ScenarioError::UnknownRobot { index, a, b, id, count: n });
                }
            }
            if a == b {
                return Err(ScenarioError::SelfEdge { index, id: a });
            }
            if let Some(first) = self.edges[..index].iter().position(|f| same_pair(f.between, e.between)) {
                return Err(ScenarioError::DuplicateEdge { index, a, b, first });
            }
            limits::positive_at_most(&format!("edges[{index}].distance"), e.distance, limits::MAX_LENGTH_M)?;
        }
        // Connected: a flood fill from robot 1.
        let mut reached = vec![false; n];
        reached[0] = true;
        let mut changed = true;
        while changed {
            changed = false;
            for e in &self.edges {
                let (a, b) = (e.between[0] as usize - 1, e.between[1] as usize - 1);
                if reached[a] != reached[b] {
                    reached[a] = true;
                    reached[b] = true;
                    changed = true;
                }
            }
        }
        if let Some(missing) = reached.iter().position(|r| !r) {
            return Err(ScenarioError::Disconnected { id: missing as u32 + 1 });
        }
        if n > 3 {
            // Rigid (Laman's count, then the rigidity matrix's rank) and realizable (placing the
            // robots one by one along a Henneberg order).
            let edges: Vec<_> = self
                .edges
                .iter()
                .map(|e| math::rigidity::Edge {
                    i: e.between[0] as usize - 1,
                    j: e.between[1] as usize - 1,
                    d: e.distance,
                })
                .collect();
            math::rigidity::check_rigid(n, &edges)?;
            math::rigidity::realize(n, &edges)?;
        }
        if n == 3 {
            let d = |a: u32, b: u32| {
                self.edges
                    .iter()
                    .find(|e| same_pair(e.between, [a, b]))
                    .map(|e| e.distance)
                    .ok_or(ScenarioError::MissingTriangleEdge { a, b })
            };
            let (d12, d23, d13) = (d(1, 2)?, d(2, 3)?, d(1, 3)?);
            for (i, j, k, dij, dik, djk) in
                [(1, 2, 3, d12, d13, d23), (2, 3, 1, d23, d12, d13), (1, 3, 2, d13, d12, d23)]
            {
                if dij >= dik + djk {
                    return Err(ScenarioError::NotRealizable { i, j, k, d_ij: dij, sum: dik + djk });
                }
            }
        }
        Ok(())
    }

    fn validate_initial_points(&self) -> Result<(), ScenarioError> {
        let c = self.robot.lookahead_m();
        let points: Vec<_> = (0..self.robots.len()).map(|i| control_point(&self.initial_pose(i), c)).collect();
        for a in 0..points.len() {
            for b in a + 1..points.len() {
                if (points[a] - points[b]).norm() < COINCIDENT_TOLERANCE_M {
                    return Err(ScenarioError::Coinciding {
                        a: a as u32 + 1,
                        b: b as u32 + 1,
                        a_index: a,
                        b_index: b,
                        x: points[a].x,
                        y: points[a].y,
                    });
                }
            }
        }
        if points.len() == 3 {
            let p12 = points[0] - points[1];
            let p23 = points[1] - points[2];
            let det = p12.x * p23.y - p12.y * p23.x;
            if det.abs() <= COLLINEAR_TOLERANCE * p12.norm() * p23.norm() {
                return Err(ScenarioError::Collinear { det });
            }
        }
        Ok(())
    }

    /// The run's parameters as the launcher publishes them (the scenario must be valid).
    pub fn run_config(&self, launcher_pid: u32) -> RunConfig {
        let mut initial_poses = [messages::Pose::default(); MAX_ROBOTS];
        for (i, p) in initial_poses.iter_mut().enumerate().take(self.robots.len()) {
            *p = self.initial_pose(i).into();
        }
        let mut edges = [EdgeSpec::default(); MAX_EDGES];
        for (slot, e) in edges.iter_mut().zip(&self.edges) {
            let (i, j) = (e.between[0].min(e.between[1]), e.between[0].max(e.between[1]));
            *slot = EdgeSpec { i, j, distance_m: e.distance };
        }
        RunConfig {
            rate_hz: self.rate_hz,
            gain: self.gain,
            velocity_mps: self.velocity,
            axle_track_m: self.robot.axle_track,
            lookahead_m: self.robot.lookahead_m(),
            max_wheel_speed_mps: self.robot.max_wheel_speed,
            hold_ticks: self.hold_ticks,
            robot_count: self.robots.len() as u32,
            edge_count: self.edges.len() as u32,
            launcher_pid,
            event_kind: self.events.unwrap_or_default().code(),
            _reserved: 0,
            initial_poses,
            edges,
            plant: self.plant.wire(self.robot.axle_track),
            sensing: SensingConfig::from_model(&self.sensing.model(), &self.sensing.params()),
        }
    }
}

/// The text of the scenario file at `path`: a regular file of at most
/// [`limits::MAX_SCENARIO_BYTES`], read without blocking on a FIFO and without reading a device
/// (`/dev/zero` would never end).
fn read_capped(path: &Path) -> Result<String, ScenarioError> {
    use std::io::Read;
    use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
    let shown = || path.display().to_string();
    let read_err = |e: std::io::Error| ScenarioError::Read { path: shown(), message: e.to_string() };
    let file = std::fs::OpenOptions::new().read(true).custom_flags(libc::O_NONBLOCK).open(path).map_err(read_err)?;
    let kind = file.metadata().map_err(read_err)?.file_type();
    if !kind.is_file() {
        let kind = if kind.is_dir() {
            "a directory"
        } else if kind.is_fifo() {
            "a FIFO"
        } else if kind.is_char_device() {
            "a character device"
        } else if kind.is_block_device() {
            "a block device"
        } else if kind.is_socket() {
            "a socket"
        } else {
            "not a file"
        };
        return Err(ScenarioError::NotAFile { path: shown(), kind });
    }
    let mut bytes = Vec::new();
    file.take(limits::MAX_SCENARIO_BYTES + 1).read_to_end(&mut bytes).map_err(read_err)?;
    if bytes.len() as u64 > limits::MAX_SCENARIO_BYTES {
        return Err(ScenarioError::TooLarge { path: shown(), max: limits::MAX_SCENARIO_BYTES });
    }
    String::from_utf8(bytes)
        .map_err(|e| ScenarioError::Read { path: shown(), message: format!("it is not UTF-8 text ({e})") })
}

fn same_pair(a: [u32; 2], b: [u32; 2]) -> bool {
    (a[0] == b[0] && a[1] == b[1]) || (a[0] == b[1] && a[1] == b[0])
}
