//! The kinematic plant: a command is the wheels' speed at once, and each robot follows the exact
//! arc of eq. (25) over the tick.

use super::{ModelFault, Motion};
use math::kinematics;
use math::{Pose, WheelSpeeds};
use messages::plant_to_launch::RobotState;

#[derive(Debug, Clone)]
pub struct Kinematic {
    axle_track_m: f64,
}

impl Kinematic {
    pub fn new(axle_track_m: f64) -> Self {
        Self { axle_track_m }
    }
}

impl Motion for Kinematic {
    fn advance(
        &mut self,
        _tick: u64,
        poses: &mut [Pose],
        applied: &[WheelSpeeds],
        dt_s: f64,
        _robots: &mut [RobotState],
    ) -> Result<(), ModelFault> {
        for (pose, w) in poses.iter_mut().zip(applied) {
            *pose = kinematics::integrate_arc(pose, *w, self.axle_track_m, dt_s);
        }
        Ok(())
    }
}
