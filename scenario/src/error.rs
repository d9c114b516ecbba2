//! Why a scenario cannot be run: [`ScenarioError`], every variant naming the field and the value;
//! at the bottom of the scenario's modules.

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
    #[error("`{field}` must be a finite number, got {}", shown(*.value))]
    NotFinite { field: String, value: f64 },
    #[error("`robots[{index}].agent` = {argv:?}: {why}")]
    BadAgent { index: usize, argv: Vec<String>, why: String },
    #[error("`{field}` must be positive, got {}", shown(*.value))]
    NotPositive { field: String, value: f64 },
    #[error("`{field}` must not be negative, got {}", shown(*.value))]
    Negative { field: String, value: f64 },
    #[error("`{field}` must be at least 1, got {}", shown(*.value))]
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
    #[error("`{field}` must be in {range}, got {}", shown(*.value))]
    OutOfRange { field: String, value: f64, range: String },
    #[error("`plant.substep_s` = {substep_s} s is longer than the tick (1 / rate_hz = {dt_s} s)")]
    SubstepTooLong { substep_s: f64, dt_s: f64 },
    #[error(
        "`plant.substep_s` = {} s cuts the tick (1 / rate_hz = {dt_s} s) into {} sub-steps; at most {max} are allowed",
        shown(*.substep_s), shown(*.substeps)
    )]
    TooManySubsteps { substep_s: f64, dt_s: f64, substeps: f64, max: u32 },
    #[error(
        "`{field}` = {} s is shorter than two ticks (2 / rate_hz = {min} s): every agent would be killed as hung before it could answer",
        shown(*.value)
    )]
    HangTimeoutTooShort { field: String, value: f64, min: f64 },
    #[error(
        "`plant.velocity_gain` = {} N·m·s/rad with `plant.mass_kg` = {} kg gives the wheel loop a time constant of {} s, shorter than the sub-step of {} s (the tick cut into ⌈dt / plant.substep_s⌉ steps): the discrete loop would overshoot; lower the gain or `plant.substep_s`, or raise the mass",
        shown(*.gain), shown(*.mass_kg), shown(*.time_constant_s), shown(*.substep_s)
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
    /// A run configuration's plant model code (or step timeout) that no plant of this build runs.
    #[error(transparent)]
    PlantCode(#[from] messages::convert::UnknownPlantModel),
    /// A run configuration's sensor model code that no plant of this build runs.
    #[error(transparent)]
    SensorCode(#[from] messages::convert::UnknownSensorModel),
    /// A run configuration (from another host) that no launcher makes of a valid scenario.
    #[error("`{field}` = {value}: a launcher's run configuration holds {made} there")]
    NotLaunched { field: String, value: String, made: String },
}

/// A number as a message shows it: whole numbers below 10¹⁶ in full, very large or very small
/// ones in exponent form (`1e150`, not 151 digits).
pub fn shown(value: f64) -> String {
    let a = value.abs();
    if value.fract() == 0.0 && a < 1e16 {
        format!("{value}")
    } else if a != 0.0 && !(1e-4..1e7).contains(&a) {
        format!("{value:e}")
    } else {
        format!("{value}")
    }
}
