//! The scenario's `[plant]` (kinematic, dynamic or external robots) and `[sensing]` (the sensor
//! model) sections, their defaults and their checks. Each plant model owns its keys, their checks
//! ([`PlantSection::validate`]), its wire form ([`PlantSection::wire`]) and its figure rules
//! ([`PlantModel::reports_wheels`]); every `match` on it is exhaustive. The defaults give the plant as it was before
//! these sections: kinematic robots and an ideal world-frame sensor.

use crate::error::ScenarioError;
use crate::limits::{self, non_negative_at_most, positive_at_most};
use math::dynamics::{self, DynamicsParams};
use math::sensor::{FieldOfView, SensorFrame, SensorParams};
use messages::convert::{ExternalParams, MAX_STEP_TIMEOUT_MS, PlantParams, SensorModel};
use messages::launch_to_all::PlantConfig;
use serde::{Deserialize, Serialize};

/// The most ticks a sensor may lag (the plant keeps that many past states).
pub const MAX_DELAY_TICKS: u32 = 1000;

/// How the plant moves the robots.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PlantModel {
    /// A wheel command is the wheel's speed at once (eq. 25, integrated exactly).
    #[default]
    Kinematic,
    /// Rigid bodies with torque-limited velocity-controlled wheel motors ([`math::dynamics`]).
    Dynamic,
    /// A program of the user's (`plant.program`) answers each step over iceoryx2: a simulator of
    /// one's own (MuJoCo, Gazebo, …) as the plant's model.
    External,
}

/// The external model's step timeout when `plant.step_timeout_s` is not given, s.
pub const DEFAULT_STEP_TIMEOUT_S: f64 = 2.0;

impl PlantModel {
    pub const ALL: [PlantModel; 3] = [Self::Kinematic, Self::Dynamic, Self::External];

    pub fn as_str(self) -> &'static str {
        match self {
            Self::Kinematic => "kinematic",
            Self::Dynamic => "dynamic",
            Self::External => "external",
        }
    }

    /// Whether the model reports the wheels' actual rim speeds, which the figures then draw
    /// beside the commands (the kinematic model's are the commands).
    pub fn reports_wheels(self) -> bool {
        match self {
            Self::Kinematic => false,
            Self::Dynamic => true,
            Self::External => true,
        }
    }
}

impl std::str::FromStr for PlantModel {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "kinematic" => Ok(Self::Kinematic),
            "dynamic" => Ok(Self::Dynamic),
            "external" => Ok(Self::External),
            _ => Err(format!("`{s}` is not a plant model: use kinematic, dynamic or external")),
        }
    }
}

/// `[plant]`. The dynamic model's keys are checked against their ranges whichever model is
/// chosen (an external model is told them); how `substep_s` and `velocity_gain` fit the tick only
/// for the dynamic model (the kinematic one integrates each tick exactly, in one step). `program`
/// and `step_timeout_s` are the external model's, refused with the others.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantSection {
    #[serde(default)]
    pub model: PlantModel,
    /// m, kg.
    #[serde(default = "defaults::mass_kg")]
    pub mass_kg: f64,
    /// I about the axle mid-point, kg·m²; when not given, a uniform box of the P3-DX's footprint
    /// (0.455 m × 0.381 m) and `mass_kg`.
    #[serde(default)]
    pub yaw_inertia_kgm2: Option<f64>,
    /// r, m.
    #[serde(default = "defaults::wheel_radius_m")]
    pub wheel_radius_m: f64,
    /// k_v of the wheel loop, N·m per rad/s of wheel-speed error.
    #[serde(default = "defaults::velocity_gain")]
    pub velocity_gain: f64,
    /// τ_max per wheel, N·m.
    #[serde(default = "defaults::max_torque_nm")]
    pub max_torque_nm: f64,
    /// Longest dynamics sub-step, s; a tick is cut into ⌈dt / substep_s⌉ equal sub-steps.
    #[serde(default = "defaults::substep_s")]
    pub substep_s: f64,
    /// The external model's program, as argv (`["python3", "examples/python/kinematic_model.py"]`);
    /// the launcher appends `--domain D`, and starts it as it starts a user's agent program.
    #[serde(default)]
    pub program: Option<Vec<String>>,
    /// The longest the plant waits for the external model's reply to a step, s, in
    /// [0.001, 8]; [`DEFAULT_STEP_TIMEOUT_S`] when not given.
    #[serde(default)]
    pub step_timeout_s: Option<f64>,
}

impl Default for PlantSection {
    fn default() -> Self {
        Self {
            model: PlantModel::default(),
            mass_kg: defaults::mass_kg(),
            yaw_inertia_kgm2: None,
            wheel_radius_m: defaults::wheel_radius_m(),
            velocity_gain: defaults::velocity_gain(),
            max_torque_nm: defaults::max_torque_nm(),
            substep_s: defaults::substep_s(),
            program: None,
            step_timeout_s: None,
        }
    }
}

impl PlantSection {
    pub fn yaw_inertia(&self) -> f64 {
        self.yaw_inertia_kgm2.unwrap_or_else(|| {
            dynamics::box_yaw_inertia(self.mass_kg, dynamics::P3DX_BODY_LENGTH_M, dynamics::P3DX_BODY_WIDTH_M)
        })
    }

    pub fn dynamics(&self, axle_track_m: f64) -> DynamicsParams {
        DynamicsParams {
            mass_kg: self.mass_kg,
            yaw_inertia_kgm2: self.yaw_inertia(),
            wheel_radius_m: self.wheel_radius_m,
            axle_track_m,
            velocity_gain: self.velocity_gain,
            max_torque_nm: self.max_torque_nm,
            substep_s: self.substep_s,
        }
    }

    /// The model with its own parameters, as the plant gets it (the section must be valid).
    pub fn params(&self, axle_track_m: f64) -> PlantParams {
        match self.model {
            PlantModel::Kinematic => PlantParams::Kinematic,
            PlantModel::Dynamic => PlantParams::Dynamic(self.dynamics(axle_track_m)),
            PlantModel::External => PlantParams::External(ExternalParams {
                dynamics: self.dynamics(axle_track_m),
                step_timeout_ms: self.step_timeout_ms(),
            }),
        }
    }

    /// The external model's step timeout, ms (rounded, at least 1).
    pub fn step_timeout_ms(&self) -> u32 {
        let s = self.step_timeout_s.unwrap_or(DEFAULT_STEP_TIMEOUT_S);
        ((s * 1000.0).round() as u32).clamp(1, MAX_STEP_TIMEOUT_MS)
    }

    /// The wire form: the model's own parameters, and the dynamic ones whichever model it is (the
    /// kinematic model carries them unused, as the run configuration always has).
    pub fn wire(&self, axle_track_m: f64) -> PlantConfig {
        let d = self.dynamics(axle_track_m);
        match self.params(axle_track_m) {
            PlantParams::Kinematic => PlantConfig::with_dynamics(PlantConfig::KINEMATIC, &d),
            p @ (PlantParams::Dynamic(_) | PlantParams::External(_)) => PlantConfig::from_params(&p),
        }
    }

    /// Checks every key but the external model's program ([`PlantSection::validate_program`],
    /// which runs on the run's host only and is not part of the run's configuration); `dt_s` is
    /// the tick, `axle_track_m` the robot's.
    pub fn validate(&self, dt_s: f64, axle_track_m: f64) -> Result<(), ScenarioError> {
        limits::in_range("plant.mass_kg", self.mass_kg, limits::MIN_MASS_KG, limits::MAX_MASS_KG)?;
        if let Some(i) = self.yaw_inertia_kgm2 {
            limits::in_range("plant.yaw_inertia_kgm2", i, limits::MIN_YAW_INERTIA_KGM2, limits::MAX_YAW_INERTIA_KGM2)?;
        }
        limits::in_range(
            "plant.wheel_radius_m",
            self.wheel_radius_m,
            limits::MIN_WHEEL_RADIUS_M,
            limits::MAX_WHEEL_RADIUS_M,
        )?;
        positive_at_most("plant.velocity_gain", self.velocity_gain, limits::MAX_VELOCITY_GAIN)?;
        positive_at_most("plant.max_torque_nm", self.max_torque_nm, limits::MAX_TORQUE_NM)?;
        positive_at_most("plant.substep_s", self.substep_s, limits::MAX_SUBSTEP_S)?;
        match self.model {
            PlantModel::Kinematic => self.refuse_external_keys(),
            PlantModel::Dynamic => {
                self.refuse_external_keys()?;
                self.validate_dynamic(dt_s, axle_track_m)
            }
            PlantModel::External => self.validate_external(),
        }
    }

    /// `program` and `step_timeout_s` belong to the external model.
    fn refuse_external_keys(&self) -> Result<(), ScenarioError> {
        let given = [("program", self.program.is_some()), ("step_timeout_s", self.step_timeout_s.is_some())];
        match given.into_iter().find(|(_, g)| *g) {
            Some((key, _)) => Err(ScenarioError::ExternalKey { key, model: self.model.as_str() }),
            None => Ok(()),
        }
    }

    fn validate_external(&self) -> Result<(), ScenarioError> {
        if let Some(t) = self.step_timeout_s {
            let max = f64::from(MAX_STEP_TIMEOUT_MS) / 1000.0;
            limits::in_range("plant.step_timeout_s", t, limits::MIN_STEP_TIMEOUT_S, max)?;
        }
        Ok(())
    }

    /// The external model's program: given, and one that can be run (the other models have none,
    /// as [`PlantSection::validate`] checks).
    pub fn validate_program(&self) -> Result<(), ScenarioError> {
        if self.model != PlantModel::External {
            return Ok(());
        }
        let Some(argv) = &self.program else { return Err(ScenarioError::NoPlantProgram) };
        if let Some(why) = crate::program::agent_program_problem(argv) {
            return Err(ScenarioError::BadPlantProgram { argv: argv.clone(), why });
        }
        Ok(())
    }

    /// How the sub-step and the wheel loop fit the tick.
    fn validate_dynamic(&self, dt_s: f64, axle_track_m: f64) -> Result<(), ScenarioError> {
        if self.substep_s > dt_s {
            return Err(ScenarioError::SubstepTooLong { substep_s: self.substep_s, dt_s });
        }
        // ⌈dt / substep_s⌉ as the plant computes it, in f64: a tiny sub-step overflows a u32.
        let substeps = ((dt_s / self.substep_s) - 1e-9).ceil().max(1.0);
        if substeps > f64::from(limits::MAX_SUBSTEPS) {
            let max = limits::MAX_SUBSTEPS;
            return Err(ScenarioError::TooManySubsteps { substep_s: self.substep_s, dt_s, substeps, max });
        }
        let p = self.dynamics(axle_track_m);
        let h = dt_s / f64::from(p.substeps(dt_s));
        let tc = p.forward_time_constant_s().min(p.turn_time_constant_s());
        if h > tc {
            return Err(ScenarioError::LoopTooStiff {
                gain: self.velocity_gain,
                mass_kg: self.mass_kg,
                time_constant_s: tc,
                substep_s: h,
            });
        }
        Ok(())
    }
}

/// `[sensing] model`: which sensor model plays the robots' sensor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SensingModel {
    /// The camera-like sensor: noise, delay, dropout, frame (ideal when all are off).
    #[default]
    Camera,
    /// The camera's, blind beyond `range_m` and outside `fov_deg` (`[sensing.range_bearing]`).
    RangeBearing,
}

impl SensingModel {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Camera => "camera",
            Self::RangeBearing => "range_bearing",
        }
    }
}

/// `[sensing.range_bearing]`: the range-and-bearing model's own keys, both required.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RangeBearingSection {
    /// The longest distance seen, m, in (0, 10 000].
    pub range_m: f64,
    /// The whole field of view, centred on the robot's heading, degrees, in (0, 360].
    pub fov_deg: f64,
}

impl RangeBearingSection {
    pub fn validate(&self) -> Result<(), ScenarioError> {
        positive_at_most("sensing.range_bearing.range_m", self.range_m, limits::MAX_LENGTH_M)?;
        positive_at_most("sensing.range_bearing.fov_deg", self.fov_deg, 360.0)
    }

    pub fn view(&self) -> FieldOfView {
        FieldOfView { range_m: self.range_m, fov_deg: self.fov_deg }
    }
}

/// `[sensing]`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensingSection {
    /// The sensor model (`camera` or `range_bearing`).
    #[serde(default)]
    pub model: SensingModel,
    /// The range-and-bearing model's keys (required with it, refused without it).
    #[serde(default)]
    pub range_bearing: Option<RangeBearingSection>,
    /// σ of the Gaussian noise on each displacement component, m.
    #[serde(default)]
    pub noise_std_m: f64,
    /// Ticks between a displacement's measurement and its report.
    #[serde(default)]
    pub delay_ticks: u32,
    /// Probability that a neighbour is missing from a sample, in [0, 1).
    #[serde(default)]
    pub dropout: f64,
    /// `world` or `body` (robot i's own frame).
    #[serde(default)]
    pub frame: SensorFrame,
    /// σ of the noise on the heading the agent rotates body-frame readings with, rad.
    #[serde(default)]
    pub heading_noise_std_rad: f64,
    /// The sensor's random seed.
    #[serde(default)]
    pub seed: u64,
}

impl SensingSection {
    pub fn params(&self) -> SensorParams {
        SensorParams {
            noise_std_m: self.noise_std_m,
            delay_ticks: self.delay_ticks,
            dropout: self.dropout,
            frame: self.frame,
            heading_noise_std_rad: self.heading_noise_std_rad,
            seed: self.seed,
        }
    }

    /// The chosen model with its own parameters (the section must be valid).
    pub fn model(&self) -> SensorModel {
        match (self.model, &self.range_bearing) {
            (SensingModel::Camera, _) => SensorModel::Camera,
            (SensingModel::RangeBearing, Some(rb)) => SensorModel::RangeBearing(rb.view()),
            // Refused by `validate`; a full circle of no range sees nothing.
            (SensingModel::RangeBearing, None) => {
                SensorModel::RangeBearing(FieldOfView { range_m: 0.0, fov_deg: 360.0 })
            }
        }
    }

    pub fn validate(&self) -> Result<(), ScenarioError> {
        match (self.model, &self.range_bearing) {
            (SensingModel::Camera, None) => {}
            (SensingModel::RangeBearing, Some(rb)) => rb.validate()?,
            (model, table) => {
                return Err(ScenarioError::SensingModelTable { model: model.as_str(), given: table.is_some() });
            }
        }
        non_negative_at_most("sensing.noise_std_m", self.noise_std_m, limits::MAX_LENGTH_M)?;
        non_negative_at_most(
            "sensing.heading_noise_std_rad",
            self.heading_noise_std_rad,
            limits::MAX_HEADING_NOISE_RAD,
        )?;
        limits::finite("sensing.dropout", self.dropout)?;
        if !(0.0..1.0).contains(&self.dropout) {
            return Err(limits::out_of_range("sensing.dropout", self.dropout, "[0, 1)".into()));
        }
        if self.delay_ticks > MAX_DELAY_TICKS {
            return Err(ScenarioError::DelayTooLong { value: self.delay_ticks, max: MAX_DELAY_TICKS });
        }
        if self.heading_noise_std_rad > 0.0 && self.frame == SensorFrame::World {
            return Err(ScenarioError::HeadingNoiseInWorldFrame { value: self.heading_noise_std_rad });
        }
        Ok(())
    }
}

mod defaults {
    use math::dynamics;
    pub fn mass_kg() -> f64 {
        dynamics::P3DX_MASS_KG
    }
    pub fn wheel_radius_m() -> f64 {
        dynamics::P3DX_WHEEL_RADIUS_M
    }
    pub fn velocity_gain() -> f64 {
        dynamics::DEFAULT_VELOCITY_GAIN
    }
    pub fn max_torque_nm() -> f64 {
        dynamics::P3DX_MAX_TORQUE_NM
    }
    pub fn substep_s() -> f64 {
        dynamics::DEFAULT_SUBSTEP_S
    }
}
