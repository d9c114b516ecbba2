//! Plant models: how the robots move over one tick under their applied wheel speeds. A model is
//! one file here implementing [`Motion`] and one variant of [`Model`]; [`Model::new`] picks it from
//! the run's configuration (`messages::convert::PlantParams`).

mod dynamic;
pub mod external;
mod kinematic;

pub use dynamic::Dynamic;
pub use external::{External, ModelFault, StepLink};
pub use kinematic::Kinematic;

use math::{Pose, WheelSpeeds};
use messages::convert::PlantParams;
use messages::plant_to_launch::RobotState;

/// One tick of a plant model.
pub trait Motion {
    /// Moves robot i from `poses[i]` over `dt_s` with `applied[i]` (already saturated) in tick
    /// `tick`, and writes what the model knows of it at t_k into `robots[i]`: the wheels' rim
    /// speeds and the motor torques (a kinematic model leaves the wheels as applied and the
    /// torques zero). A model that can fail (an external one) says why; the run then ends.
    fn advance(
        &mut self,
        tick: u64,
        poses: &mut [Pose],
        applied: &[WheelSpeeds],
        dt_s: f64,
        robots: &mut [RobotState],
    ) -> Result<(), ModelFault>;

    /// The run is over after tick `tick`.
    fn end(&mut self, _tick: u64) {}
}

/// The plant models this build has.
#[derive(Debug)]
pub enum Model {
    Kinematic(Kinematic),
    Dynamic(Dynamic),
    External(External),
}

impl Model {
    /// The model of `params` for robots of axle track `axle_track_m` starting at rest at `initial`;
    /// `link` is the external model's link to its program (`None` without one: then an
    /// external model cannot be made, and this is `None`).
    pub fn new(
        params: &PlantParams,
        axle_track_m: f64,
        initial: &[Pose],
        link: Option<Box<dyn StepLink>>,
    ) -> Option<Self> {
        Some(match params {
            PlantParams::Kinematic => Self::Kinematic(Kinematic::new(axle_track_m)),
            PlantParams::Dynamic(p) => Self::Dynamic(Dynamic::new(*p, initial)),
            PlantParams::External(p) => Self::External(External::new(*p, link?, initial.len())),
        })
    }

    pub fn motion(&mut self) -> &mut dyn Motion {
        match self {
            Self::Kinematic(m) => m,
            Self::Dynamic(m) => m,
            Self::External(m) => m,
        }
    }
}
