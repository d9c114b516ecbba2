//! Plant models: how the robots move over one tick under their applied wheel speeds. A model is
//! one file here implementing [`Motion`] and one variant of [`Model`]; [`Model::new`] picks it from
//! the run's configuration (`messages::convert::PlantParams`).

mod dynamic;
mod kinematic;

pub use dynamic::Dynamic;
pub use kinematic::Kinematic;

use math::{Pose, WheelSpeeds};
use messages::convert::PlantParams;
use messages::plant_to_launch::RobotState;

/// One tick of a plant model.
pub trait Motion {
    /// Moves robot i from `poses[i]` over `dt_s` with `applied[i]` (already saturated), and writes
    /// what the model knows of it at t_k into `robots[i]`: the wheels' rim speeds and the motor
    /// torques (a kinematic model leaves the wheels as applied and the torques zero).
    fn advance(&mut self, poses: &mut [Pose], applied: &[WheelSpeeds], dt_s: f64, robots: &mut [RobotState]);
}

/// The plant models this build has.
#[derive(Debug, Clone)]
pub enum Model {
    Kinematic(Kinematic),
    Dynamic(Dynamic),
}

impl Model {
    /// The model of `params` for robots of axle track `axle_track_m` starting at rest at `initial`.
    pub fn new(params: &PlantParams, axle_track_m: f64, initial: &[Pose]) -> Self {
        match params {
            PlantParams::Kinematic => Self::Kinematic(Kinematic::new(axle_track_m)),
            PlantParams::Dynamic(p) => Self::Dynamic(Dynamic::new(*p, initial)),
        }
    }

    pub fn motion(&mut self) -> &mut dyn Motion {
        match self {
            Self::Kinematic(m) => m,
            Self::Dynamic(m) => m,
        }
    }
}
