//! The dynamic plant: rigid bodies with torque-limited, velocity-controlled wheel motors
//! (`math::dynamics`), integrated in sub-steps over the tick.

use super::{ModelFault, Motion};
use math::dynamics::{self, BodyState, DynamicsParams};
use math::{Pose, WheelSpeeds};
use messages::plant_to_launch::RobotState;

#[derive(Debug, Clone)]
pub struct Dynamic {
    params: DynamicsParams,
    /// Each robot's body, velocities included.
    bodies: Vec<BodyState>,
}

impl Dynamic {
    /// Robots at rest at `initial`.
    pub fn new(params: DynamicsParams, initial: &[Pose]) -> Self {
        Self { params, bodies: initial.iter().map(|q| BodyState::at_rest(*q)).collect() }
    }
}

impl Motion for Dynamic {
    fn advance(
        &mut self,
        _tick: u64,
        poses: &mut [Pose],
        applied: &[WheelSpeeds],
        dt_s: f64,
        robots: &mut [RobotState],
    ) -> Result<(), ModelFault> {
        let l = self.params.axle_track_m;
        for (((r, body), pose), w) in robots.iter_mut().zip(&mut self.bodies).zip(poses).zip(applied) {
            r.wheels = body.wheels(l).into();
            let out = dynamics::step(body, *w, &self.params, dt_s);
            r.torque_nm = [out.torques_at_start.left_nm, out.torques_at_start.right_nm];
            *body = out.next;
            *pose = out.next.pose;
        }
        Ok(())
    }
}
