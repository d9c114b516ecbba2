//! The paper's law as a [`Controller`]: Algorithm 1 (the gradient law (13), ERRATA §1) through
//! the look-ahead transform (ERRATA §2) and the curvature-preserving wheel scaling (ERRATA §3).
//! A pure struct: the sample and the run's parameters in, wheel speeds out.

use crate::controller::Controller;
use math::control::{ControlError, LawParams, NeighbourSense, algorithm1};
use math::kinematics::DiffDrive;
use math::sensor::{SensorFrame, to_world};
use messages::convert::frame_of_code;
use messages::launch_to_all::RunConfig;
use messages::plant_to_agent::Sensing;
use messages::{MAX_NEIGHBOURS, WheelSpeeds};
use nalgebra::Vector2;

/// The paper's law with the run's parameters.
#[derive(Debug, Clone, Copy)]
pub struct PaperLaw {
    pub law: LawParams,
    pub robot: DiffDrive,
}

impl PaperLaw {
    pub fn from_config(config: &RunConfig) -> Self {
        Self { law: config.law(), robot: config.robot() }
    }

    /// The wheel command for one sensing sample. Outside the law's domain (a neighbour's control
    /// point on top of this robot's, or a non-finite reading) the robot stops.
    pub fn command(&self, sensing: &Sensing) -> Result<WheelSpeeds, ControlError> {
        let mut buf =
            [NeighbourSense { id: 0, displacement_m: Vector2::zeros(), desired_distance_m: 0.0 }; MAX_NEIGHBOURS];
        let neighbours = sensing.neighbours();
        // A body-frame reading is rotated into the world frame with the heading the robot
        // believes it has, which also steers the transform to wheel speeds ([sensing]).
        let frame = frame_of_code(sensing.frame);
        let pose = match frame {
            SensorFrame::Body => math::Pose { theta_rad: sensing.heading_rad, ..sensing.pose.into() },
            SensorFrame::World => sensing.pose.into(),
        };
        for (slot, n) in buf.iter_mut().zip(neighbours) {
            *slot = NeighbourSense {
                id: n.id,
                displacement_m: to_world(frame, pose.theta_rad, Vector2::from(n.displacement_m)),
                desired_distance_m: n.desired_distance_m,
            };
        }
        algorithm1(&pose, &buf[..neighbours.len()], &self.law, &self.robot).map(WheelSpeeds::from)
    }
}

impl Controller for PaperLaw {
    /// Outside the law's domain the robot stops, and the agent says why on stderr.
    fn command(&mut self, sensing: &Sensing, _config: &RunConfig) -> WheelSpeeds {
        PaperLaw::command(self, sensing).unwrap_or_else(|e| {
            eprintln!("agent {}: tick {}: {e}; stopping the robot", sensing.robot_id, sensing.tick);
            WheelSpeeds::ZERO
        })
    }
}
