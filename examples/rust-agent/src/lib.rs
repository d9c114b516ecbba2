//! The paper's gradient law (13) plus a repulsive term that keeps the robots' bodies apart: a
//! law of one's own over the runtime, as a pure struct ([`SpacedLaw`]) that the agent's life in
//! `agents::main` runs. For every sensed neighbour j closer than `safe_distance_m` (control
//! points), the control point is pushed away along p_i − p_j with speed
//! k_r (1/‖p_ij‖ − 1/r_s) (the gradient of a barrier that is zero at r_s and grows without bound
//! as the points meet). The sum then goes through the same look-ahead transform and
//! curvature-preserving scaling as the paper's law.
//!
//! ```
//! use messages::launch_to_all::RunConfig;
//! use rust_agent::{SpacedLaw, Spacing};
//!
//! // Far apart (the paper's start), the spacing term is zero; one neighbour 0.3 m away pushes.
//! let law = SpacedLaw::new(&RunConfig::paper(), Spacing::default());
//! let far = law.repulsion([nalgebra::Vector2::new(3.0, 0.0)].into_iter());
//! assert_eq!(far, nalgebra::Vector2::zeros());
//! let near = law.repulsion([nalgebra::Vector2::new(0.3, 0.0)].into_iter());
//! assert!(near.x < 0.0 && near.y == 0.0, "pushed away from the neighbour: {near}");
//! // The wheels it sends robot 2 at the start, as the run's ideal sensor sees it.
//! let w = law.wheels(&RunConfig::paper().ideal_sensing(2, 0));
//! assert!(w.left_mps.is_finite() && w.right_mps.is_finite());
//! ```

use agents::Controller;
use math::control::{LawParams, NeighbourSense, gradient_law};
use math::kinematics::{self, DiffDrive};
use math::sensor::{SensorFrame, to_world};
use messages::WheelSpeeds;
use messages::convert::frame_of_code;
use messages::launch_to_all::RunConfig;
use messages::plant_to_agent::Sensing;
use nalgebra::Vector2;

/// The repulsive term's parameters: the controller's own, from the scenario's
/// `[[robots]] params = { safe_distance_m = 0.8 }` or `launch --param 2.gain_m2ps=0.5`; a key
/// left out keeps its default, a key it does not have is refused (the agent exits 2).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Spacing {
    /// r_s: below this distance between control points the robots push apart, m.
    pub safe_distance_m: f64,
    /// k_r, m²/s.
    pub gain_m2ps: f64,
}

impl Default for Spacing {
    /// 0.6 m (a Pioneer P3-DX is about 0.45 m long, 0.38 m wide) and 0.2 m²/s.
    fn default() -> Self {
        Self { safe_distance_m: 0.6, gain_m2ps: 0.2 }
    }
}

/// The gradient law with body spacing, for one robot of a run.
#[derive(Debug, Clone, Copy)]
pub struct SpacedLaw {
    law: LawParams,
    robot: DiffDrive,
    spacing: Spacing,
}

impl SpacedLaw {
    pub fn new(config: &RunConfig, spacing: Spacing) -> Self {
        Self { law: config.law(), robot: config.robot(), spacing }
    }

    /// The repulsion on robot i's control point from the neighbours at `displacements` (p_j − p_i,
    /// world frame), m/s.
    pub fn repulsion(&self, displacements: impl Iterator<Item = Vector2<f64>>) -> Vector2<f64> {
        let Spacing { safe_distance_m: r_s, gain_m2ps: k } = self.spacing;
        displacements
            .filter_map(|d| {
                let r = d.norm();
                (r > 0.0 && r < r_s).then(|| -d / r * k * (1.0 / r - 1.0 / r_s))
            })
            .sum()
    }

    /// Wheel speeds for one sample; the robot stops outside the law's domain.
    pub fn wheels(&self, s: &Sensing) -> WheelSpeeds {
        let frame = frame_of_code(s.frame);
        let heading = if frame == SensorFrame::Body { s.heading_rad } else { s.pose.theta_rad };
        let neighbours: Vec<NeighbourSense> = s
            .neighbours()
            .iter()
            .map(|n| NeighbourSense {
                id: n.id,
                displacement_m: to_world(frame, heading, Vector2::from(n.displacement_m)),
                desired_distance_m: n.desired_distance_m,
            })
            .collect();
        let Ok(v) = gradient_law(&self.law, &neighbours) else {
            return WheelSpeeds::ZERO;
        };
        let v = v + self.repulsion(neighbours.iter().map(|n| n.displacement_m));
        let raw = kinematics::wheel_speeds_for_velocity(heading, v, &self.robot);
        kinematics::scale_to_limit(raw, self.robot.max_wheel_speed_mps).into()
    }
}

impl Controller for SpacedLaw {
    fn command(&mut self, sensing: &Sensing, _config: &RunConfig) -> WheelSpeeds {
        self.wheels(sensing)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn law() -> SpacedLaw {
        SpacedLaw {
            law: LawParams { gain: 0.15, velocity_mps: Vector2::zeros() },
            robot: DiffDrive { axle_track_m: 0.331, lookahead_m: 0.1655, max_wheel_speed_mps: 0.7 },
            spacing: Spacing::default(),
        }
    }

    #[test]
    fn no_push_beyond_the_safe_distance() {
        let l = law();
        assert_eq!(l.repulsion([Vector2::new(0.6, 0.0), Vector2::new(0.0, 2.0)].into_iter()), Vector2::zeros());
    }

    #[test]
    fn pushes_away_from_a_close_neighbour_and_harder_when_closer() {
        let l = law();
        let near = l.repulsion(std::iter::once(Vector2::new(0.3, 0.0)));
        let nearer = l.repulsion(std::iter::once(Vector2::new(0.1, 0.0)));
        assert!(near.x < 0.0 && near.y == 0.0, "{near}");
        assert!(nearer.x < near.x, "{nearer} vs {near}");
        // k (1/r − 1/r_s) at r = 0.3: 0.2 · (1/0.3 − 1/0.6).
        assert!((near.x + 0.2 * (1.0 / 0.3 - 1.0 / 0.6)).abs() < 1e-12);
    }
}
