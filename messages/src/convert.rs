//! The one place where wire values become the math's values and back: poses and wheel speeds,
//! the sensor frame's code, and the run's configuration as the parameters of the law, the robot,
//! the plant model and the sensor model.

use crate::launch_to_all::{PlantConfig, RunConfig, SensingConfig};
use crate::{Pose, WheelSpeeds};
use math::control::LawParams;
use math::dynamics::DynamicsParams;
use math::kinematics::DiffDrive;
use math::sensor::{FieldOfView, SensorFrame, SensorParams};

impl From<Pose> for math::Pose {
    fn from(p: Pose) -> Self {
        Self { x_m: p.x_m, y_m: p.y_m, theta_rad: p.theta_rad }
    }
}

impl From<math::Pose> for Pose {
    fn from(p: math::Pose) -> Self {
        Self { x_m: p.x_m, y_m: p.y_m, theta_rad: p.theta_rad }
    }
}

impl From<WheelSpeeds> for math::WheelSpeeds {
    fn from(w: WheelSpeeds) -> Self {
        Self { left_mps: w.left_mps, right_mps: w.right_mps }
    }
}

impl From<math::WheelSpeeds> for WheelSpeeds {
    fn from(w: math::WheelSpeeds) -> Self {
        Self { left_mps: w.left_mps, right_mps: w.right_mps }
    }
}

/// The wire code of a sensor frame (`Sensing::frame`, `SensingConfig::frame`).
///
/// ```
/// use math::sensor::SensorFrame;
/// use messages::convert::{frame_code, frame_of_code};
/// assert_eq!(frame_of_code(frame_code(SensorFrame::Body)), SensorFrame::Body);
/// assert_eq!(frame_of_code(7), SensorFrame::World);
/// ```
pub fn frame_code(frame: SensorFrame) -> u8 {
    match frame {
        SensorFrame::World => SensingConfig::WORLD,
        SensorFrame::Body => SensingConfig::BODY,
    }
}

/// The sensor frame of a wire code; anything but [`SensingConfig::BODY`] is the world frame.
pub fn frame_of_code(code: u8) -> SensorFrame {
    if code == SensingConfig::BODY { SensorFrame::Body } else { SensorFrame::World }
}

/// How the plant moves the robots, as the run's configuration says.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PlantParams {
    /// A command is the wheels' speed at once; the robots follow exact arcs.
    Kinematic,
    /// Rigid bodies with torque-limited wheel motors (`math::dynamics`).
    Dynamic(DynamicsParams),
    /// A program of the user's answers each step (`plant_to_model`).
    External(ExternalParams),
}

/// The external model's parameters: the robots' dynamic parameters it is told (it may use them
/// or its own), and the longest the plant waits for a step's reply.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExternalParams {
    pub dynamics: DynamicsParams,
    pub step_timeout_ms: u32,
}

/// The most a step's reply may be waited for, ms (`plant.step_timeout_s` at most 8 s): the
/// launcher waits 10 s for a lockstep frame, of which the plant may spend 2 s on the commands, so
/// that a silent model is named by the plant, not only by a silent plant.
pub const MAX_STEP_TIMEOUT_MS: u32 = 8_000;

/// A plant model code this build does not know (a launcher newer than the plant), or an
/// external model's step timeout out of (0, [`MAX_STEP_TIMEOUT_MS`]].
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error(
    "`plant.model` = {code} (step timeout {step_timeout_ms} ms) is not a plant model this build knows (0 kinematic, 1 dynamic, 2 external with a step timeout of 1 to 8000 ms)"
)]
pub struct UnknownPlantModel {
    pub code: u8,
    pub step_timeout_ms: u32,
}

/// Which sensor model plays robot i's sensor, with the model's own parameters (the camera's,
/// [`SensorParams`], are common to both).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SensorModel {
    /// The camera-like sensor (`plant::sensors::Camera`; the ideal one when it adds nothing).
    Camera,
    /// The camera's, blind beyond a range and outside a field of view (`math::sensor::FieldOfView`).
    RangeBearing(FieldOfView),
}

/// A sensor model code this build does not know (a launcher newer than the plant).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("`sensing.model` = {code} is not a sensor model this build knows (0 camera, 1 range_bearing)")]
pub struct UnknownSensorModel {
    pub code: u8,
}

impl RunConfig {
    /// The control law's parameters: K and v*.
    pub fn law(&self) -> LawParams {
        LawParams { gain: self.gain, velocity_mps: nalgebra::Vector2::from(self.velocity_mps) }
    }

    /// The robot's geometry and wheel-speed limit.
    pub fn robot(&self) -> DiffDrive {
        DiffDrive {
            axle_track_m: self.axle_track_m,
            lookahead_m: self.lookahead_m,
            max_wheel_speed_mps: self.max_wheel_speed_mps,
        }
    }

    /// The plant model and its parameters (refused: a model code this build does not know, an
    /// external model's step timeout out of range).
    pub fn plant_params(&self) -> Result<PlantParams, UnknownPlantModel> {
        let p = &self.plant;
        let dynamics = DynamicsParams {
            mass_kg: p.mass_kg,
            yaw_inertia_kgm2: p.yaw_inertia_kgm2,
            wheel_radius_m: p.wheel_radius_m,
            axle_track_m: self.axle_track_m,
            velocity_gain: p.velocity_gain,
            max_torque_nm: p.max_torque_nm,
            substep_s: p.substep_s,
        };
        let unknown = UnknownPlantModel { code: p.model, step_timeout_ms: p.step_timeout_ms };
        match p.model {
            PlantConfig::KINEMATIC => Ok(PlantParams::Kinematic),
            PlantConfig::DYNAMIC => Ok(PlantParams::Dynamic(dynamics)),
            PlantConfig::EXTERNAL if (1..=MAX_STEP_TIMEOUT_MS).contains(&p.step_timeout_ms) => {
                Ok(PlantParams::External(ExternalParams { dynamics, step_timeout_ms: p.step_timeout_ms }))
            }
            _ => Err(unknown),
        }
    }

    /// The sensor model and its own parameters.
    pub fn sensor_model(&self) -> Result<SensorModel, UnknownSensorModel> {
        let s = &self.sensing;
        match s.model {
            SensingConfig::CAMERA => Ok(SensorModel::Camera),
            SensingConfig::RANGE_BEARING => {
                Ok(SensorModel::RangeBearing(FieldOfView { range_m: s.range_m, fov_deg: s.fov_deg }))
            }
            code => Err(UnknownSensorModel { code }),
        }
    }

    /// The sensor's common parameters (noise, delay, dropout, frame, seed).
    pub fn sensor(&self) -> SensorParams {
        let s = &self.sensing;
        SensorParams {
            noise_std_m: s.noise_std_m,
            delay_ticks: s.delay_ticks,
            dropout: s.dropout,
            frame: frame_of_code(s.frame),
            heading_noise_std_rad: s.heading_noise_std_rad,
            seed: s.seed,
        }
    }
}

impl PlantConfig {
    /// The wire form of a plant model (the dynamic parameters but the axle track, which
    /// [`RunConfig`] carries).
    pub fn from_params(params: &PlantParams) -> Self {
        match params {
            PlantParams::Kinematic => Self { model: Self::KINEMATIC, ..Self::default() },
            PlantParams::Dynamic(d) => Self::with_dynamics(Self::DYNAMIC, d),
            PlantParams::External(e) => {
                Self { step_timeout_ms: e.step_timeout_ms, ..Self::with_dynamics(Self::EXTERNAL, &e.dynamics) }
            }
        }
    }

    /// Model `model` with the dynamic parameters `d` (the kinematic model carries them unused, as
    /// the scenario's run configuration always has).
    pub fn with_dynamics(model: u8, d: &DynamicsParams) -> Self {
        Self {
            model,
            _reserved: [0; 3],
            step_timeout_ms: 0,
            mass_kg: d.mass_kg,
            yaw_inertia_kgm2: d.yaw_inertia_kgm2,
            wheel_radius_m: d.wheel_radius_m,
            velocity_gain: d.velocity_gain,
            max_torque_nm: d.max_torque_nm,
            substep_s: d.substep_s,
        }
    }
}

impl SensingConfig {
    /// The wire form of the sensor model's parameters.
    pub fn from_params(s: &SensorParams) -> Self {
        Self {
            noise_std_m: s.noise_std_m,
            dropout: s.dropout,
            heading_noise_std_rad: s.heading_noise_std_rad,
            seed: s.seed,
            delay_ticks: s.delay_ticks,
            frame: frame_code(s.frame),
            model: Self::CAMERA,
            _reserved: [0; 2],
            range_m: 0.0,
            fov_deg: 0.0,
        }
    }

    /// The wire form of the sensor model and the common parameters `s`.
    pub fn from_model(model: &SensorModel, s: &SensorParams) -> Self {
        let common = Self::from_params(s);
        match model {
            SensorModel::Camera => common,
            SensorModel::RangeBearing(v) => {
                Self { model: Self::RANGE_BEARING, range_m: v.range_m, fov_deg: v.fov_deg, ..common }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::launch_to_all::EdgeSpec;
    use crate::{MAX_EDGES, MAX_ROBOTS};

    fn config() -> RunConfig {
        RunConfig {
            rate_hz: 20.0,
            gain: 1.0,
            velocity_mps: [0.0, 0.5],
            axle_track_m: 0.331,
            lookahead_m: 0.1,
            max_wheel_speed_mps: 0.7,
            hold_ticks: 2,
            robot_count: 3,
            edge_count: 3,
            launcher_pid: 0,
            event_kind: 0,
            _reserved: 0,
            initial_poses: [Pose::default(); MAX_ROBOTS],
            edges: [EdgeSpec::default(); MAX_EDGES],
            plant: PlantConfig::default(),
            sensing: SensingConfig::default(),
        }
    }

    #[test]
    fn plant_params_round_trip_and_unknown_codes_are_refused() {
        let d = DynamicsParams { axle_track_m: 0.5, ..DynamicsParams::p3dx() };
        let e = ExternalParams { dynamics: d, step_timeout_ms: 1500 };
        for params in [PlantParams::Kinematic, PlantParams::Dynamic(d), PlantParams::External(e)] {
            let mut c = config();
            c.axle_track_m = 0.5;
            c.plant = PlantConfig::from_params(&params);
            assert_eq!(c.plant_params(), Ok(params));
        }
        let mut c = config();
        c.plant.model = 9;
        assert_eq!(c.plant_params(), Err(UnknownPlantModel { code: 9, step_timeout_ms: 0 }));
        // An external model without a step timeout, or with one beyond the limit, is refused.
        for ms in [0, MAX_STEP_TIMEOUT_MS + 1] {
            c.plant = PlantConfig { step_timeout_ms: ms, ..PlantConfig::from_params(&PlantParams::External(e)) };
            assert_eq!(c.plant_params(), Err(UnknownPlantModel { code: PlantConfig::EXTERNAL, step_timeout_ms: ms }));
        }
    }

    #[test]
    fn sensor_params_round_trip() {
        let s = SensorParams {
            noise_std_m: 0.01,
            delay_ticks: 2,
            dropout: 0.1,
            frame: SensorFrame::Body,
            heading_noise_std_rad: 0.02,
            seed: 7,
        };
        let mut c = config();
        c.sensing = SensingConfig::from_params(&s);
        assert_eq!(c.sensor(), s);
    }

    #[test]
    fn sensor_models_round_trip_and_unknown_codes_are_refused() {
        let s = SensorParams { noise_std_m: 0.01, seed: 3, ..SensorParams::default() };
        let view = FieldOfView { range_m: 2.5, fov_deg: 120.0 };
        for model in [SensorModel::Camera, SensorModel::RangeBearing(view)] {
            let mut c = config();
            c.sensing = SensingConfig::from_model(&model, &s);
            assert_eq!(c.sensor(), s);
            assert_eq!(c.sensor_model(), Ok(model));
        }
        assert_eq!(SensingConfig::from_model(&SensorModel::Camera, &s), SensingConfig::from_params(&s));
        let mut c = config();
        c.sensing.model = 7;
        assert_eq!(c.sensor_model(), Err(UnknownSensorModel { code: 7 }));
    }

    #[test]
    fn event_kinds_round_trip_by_code_and_name() {
        use crate::launch_to_all::{EventKind, UnknownEventKind};
        for k in EventKind::ALL {
            assert_eq!(EventKind::from_code(k.code()), Ok(k));
            assert_eq!(k.as_str().parse::<EventKind>(), Ok(k));
        }
        assert_eq!(EventKind::from_code(7), Err(UnknownEventKind { code: 7 }));
        assert_eq!(config().events(), Ok(EventKind::Socket), "code 0 is the default, socket");
        assert_eq!("pipe".parse::<EventKind>(), Err("`pipe` is not an event kind: use socket or futex".to_string()));
    }

    #[test]
    fn law_and_robot_carry_the_run_s_values() {
        let c = config();
        let law = c.law();
        assert_eq!((law.gain, law.velocity_mps), (1.0, nalgebra::Vector2::new(0.0, 0.5)));
        assert_eq!(c.robot(), DiffDrive { axle_track_m: 0.331, lookahead_m: 0.1, max_wheel_speed_mps: 0.7 });
        assert_eq!(c.dt_s(), 0.05);
        // The kinematic plant's wire form carries no parameters; the dynamic one's axle track is
        // the robot's, not a second copy.
        assert_eq!(PlantConfig::from_params(&PlantParams::Kinematic), PlantConfig::default());
        let mut c = config();
        c.plant = PlantConfig::from_params(&PlantParams::Dynamic(DynamicsParams::p3dx()));
        c.axle_track_m = 0.4;
        assert!(matches!(c.plant_params(), Ok(PlantParams::Dynamic(d)) if d.axle_track_m == 0.4));
    }

    #[test]
    fn only_the_body_code_is_the_body_frame() {
        for code in 0..=u8::MAX {
            let frame = frame_of_code(code);
            assert_eq!(frame == SensorFrame::Body, code == SensingConfig::BODY, "code {code}");
        }
        for frame in [SensorFrame::World, SensorFrame::Body] {
            assert_eq!(frame_of_code(frame_code(frame)), frame);
        }
    }

    #[test]
    fn counts_beyond_the_arrays_are_cut_to_them() {
        let mut c = config();
        assert_eq!((c.edges().len(), c.initial_poses().len()), (3, 3));
        c.edge_count = u32::MAX;
        c.robot_count = 1000;
        assert_eq!((c.edges().len(), c.initial_poses().len()), (MAX_EDGES, MAX_ROBOTS));
        c.robot_count = 0;
        assert!(c.initial_poses().is_empty());
    }

    #[test]
    fn poses_convert_both_ways_exactly() {
        let p = Pose::new(1.5, -2.25, 0.125);
        assert_eq!(Pose::from(math::Pose::from(p)), p);
        let w = WheelSpeeds::new(0.1, -0.7);
        assert_eq!(WheelSpeeds::from(math::WheelSpeeds::from(w)), w);
    }
}
