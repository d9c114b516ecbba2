//! The distance-based formation control law of the paper: ρ_ij (eq. 12) and the gradient law
//! (eq. 13), and Algorithm 1 (law, transform, wheel scaling) for one robot. Pure functions.

use crate::kinematics::{self, DiffDrive};
use crate::pose::{Pose, WheelSpeeds};
use nalgebra::Vector2;

/// The law's parameters, shared by all robots.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawParams {
    /// K of eq. (11), > 0.
    pub gain: f64,
    /// v*, the common desired velocity, m/s, world frame.
    pub velocity_mps: Vector2<f64>,
}

/// What robot i knows of one neighbour j.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NeighbourSense {
    /// Robot id j, for error messages.
    pub id: u32,
    /// p_j − p_i, m, world frame (as the sensor reports it).
    pub displacement_m: Vector2<f64>,
    /// d*_ij, m.
    pub desired_distance_m: f64,
}

/// Why the law has no value.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// β_ij = 0: the control points of i and j coincide, outside the domain of ρ (eq. 12).
    #[error("the control point of neighbour {neighbour} coincides with this robot's (beta_ij = 0)")]
    Coincident { neighbour: u32 },
    /// A sensed value is NaN or infinite.
    #[error("the sensed displacement of neighbour {neighbour} is not finite")]
    NotFinite { neighbour: u32 },
}

/// ρ_ij = K (β_ij² − d_ij⁴) / β_ij², eq. (12), with β_ij = ‖p_i − p_j‖² in m².
/// Below K always; zero at β_ij = d_ij²; → −∞ as β_ij → 0 (repulsion).
///
/// ```
/// use math::control::rho;
/// assert_eq!(rho(0.5, 4.0, 2.0), 0.0); // at the desired distance: β = d²
/// assert!(rho(0.5, 1.0, 2.0) < 0.0); // too close: repulsion
/// ```
pub fn rho(gain: f64, beta_m2: f64, desired_distance_m: f64) -> f64 {
    let d2 = desired_distance_m * desired_distance_m;
    gain * (beta_m2 * beta_m2 - d2 * d2) / (beta_m2 * beta_m2)
}

/// The gradient law (13): v_i = v* − Σ_{j ∈ N_i} ρ_ij (p_i − p_j), m/s, world frame.
///
/// ```
/// use math::control::{LawParams, NeighbourSense, gradient_law};
/// use nalgebra::Vector2;
/// let law = LawParams { gain: 0.15, velocity_mps: Vector2::new(0.25, 0.0) };
/// // A neighbour at exactly its desired distance adds nothing: v = v*.
/// let n = NeighbourSense { id: 2, displacement_m: Vector2::new(1.0, 0.0), desired_distance_m: 1.0 };
/// assert_eq!(gradient_law(&law, &[n]), Ok(Vector2::new(0.25, 0.0)));
/// ```
pub fn gradient_law(params: &LawParams, neighbours: &[NeighbourSense]) -> Result<Vector2<f64>, ControlError> {
    let mut v = params.velocity_mps;
    for n in neighbours {
        if !n.displacement_m.iter().all(|c| c.is_finite()) {
            return Err(ControlError::NotFinite { neighbour: n.id });
        }
        // p̃_ij = p_i − p_j = −(p_j − p_i).
        let p_ij = -n.displacement_m;
        let beta = p_ij.norm_squared();
        if beta == 0.0 {
            return Err(ControlError::Coincident { neighbour: n.id });
        }
        v -= rho(params.gain, beta, n.desired_distance_m) * p_ij;
    }
    Ok(v)
}

/// Algorithm 1 for robot i: the law (13) for the control point, the transform to wheel speeds
/// (ERRATA §2) at the robot's heading, then the curvature-preserving scaling (ERRATA §3).
pub fn algorithm1(
    pose: &Pose,
    neighbours: &[NeighbourSense],
    law: &LawParams,
    robot: &DiffDrive,
) -> Result<WheelSpeeds, ControlError> {
    let v = gradient_law(law, neighbours)?;
    let raw = kinematics::wheel_speeds_for_velocity(pose.theta_rad, v, robot);
    Ok(kinematics::scale_to_limit(raw, robot.max_wheel_speed_mps))
}

#[cfg(test)]
mod tests {
    use super::*;

    const K: f64 = 0.15;

    #[test]
    fn rho_by_hand() {
        // β = d²: zero. β = 4, d = 1: K (16 − 1) / 16.
        assert_eq!(rho(K, 1.0, 1.0), 0.0);
        assert!((rho(K, 4.0, 1.0) - K * 15.0 / 16.0).abs() < 1e-15);
        // β = 1/4, d = 1: K (1/16 − 1) / (1/16) = −15 K (repulsion).
        assert!((rho(K, 0.25, 1.0) + 15.0 * K).abs() < 1e-12);
        // Bounded above by K, unbounded below.
        assert!(rho(K, 1e6, 1.0) < K);
        assert!(rho(K, 1e-4, 1.0) < -1e6);
    }

    fn law() -> LawParams {
        LawParams { gain: K, velocity_mps: Vector2::new(0.25, 0.25 * 3f64.sqrt()) }
    }

    #[test]
    fn law_at_the_desired_distance_is_the_desired_velocity() {
        let n = [NeighbourSense { id: 2, displacement_m: Vector2::new(0.6, 0.8), desired_distance_m: 1.0 }];
        let v = gradient_law(&law(), &n).unwrap();
        assert!((v - law().velocity_mps).norm() < 1e-15);
    }

    #[test]
    fn law_by_hand_two_neighbours() {
        // Neighbour 2 at (2, 0) with d = 1: p_i − p_j = (−2, 0), β = 4, ρ = 15K/16.
        // Neighbour 3 at (0, 0.5) with d = 1: p_i − p_j = (0, −0.5), β = 1/4, ρ = −15K.
        // v = v* − ρ_12 (−2, 0) − ρ_13 (0, −0.5) = v* + (30K/16, 0) + (0, −7.5K).
        let n = [
            NeighbourSense { id: 2, displacement_m: Vector2::new(2.0, 0.0), desired_distance_m: 1.0 },
            NeighbourSense { id: 3, displacement_m: Vector2::new(0.0, 0.5), desired_distance_m: 1.0 },
        ];
        let v = gradient_law(&law(), &n).unwrap();
        let expected = law().velocity_mps + Vector2::new(30.0 * K / 16.0, -7.5 * K);
        assert!((v - expected).norm() < 1e-12, "{v} vs {expected}");
        // Attraction towards the far neighbour (+x), repulsion from the near one (−y).
        assert!(v.x > law().velocity_mps.x && v.y < law().velocity_mps.y);
    }

    #[test]
    fn rho_grows_with_beta_and_changes_sign_at_the_desired_distance() {
        let betas: Vec<f64> = (1..200).map(|k| f64::from(k) * 0.05).collect();
        let rhos: Vec<f64> = betas.iter().map(|b| rho(K, *b, 1.5)).collect();
        assert!(rhos.windows(2).all(|w| w[0] < w[1]), "strictly increasing in beta");
        for (b, r) in betas.iter().zip(&rhos) {
            // β < d² = 2.25: repulsion; above: attraction, never K or more.
            assert_eq!(*r < 0.0, *b < 2.25, "beta {b}: rho {r}");
            assert!(*r < K);
        }
    }

    #[test]
    fn a_pair_corrects_in_opposite_directions() {
        // Without v*, robots i and j of one edge sense opposite displacements and get opposite
        // velocities: the pair's centroid does not move (the law is a gradient of a pair energy).
        let still = LawParams { gain: K, velocity_mps: Vector2::zeros() };
        for d in [Vector2::new(0.3, -0.2), Vector2::new(3.0, 1.0), Vector2::new(0.0, 1.0)] {
            let sense = |disp| [NeighbourSense { id: 2, displacement_m: disp, desired_distance_m: 1.0 }];
            let vi = gradient_law(&still, &sense(d)).unwrap();
            let vj = gradient_law(&still, &sense(-d)).unwrap();
            assert!((vi + vj).norm() < 1e-15, "{vi} vs {vj}");
            // Along the edge: towards j when too far, away when too close.
            assert_eq!(vi.dot(&d) > 0.0, d.norm() > 1.0);
        }
        assert_eq!(gradient_law(&law(), &[]), Ok(law().velocity_mps), "no neighbours: v*");
    }

    #[test]
    fn algorithm1_scales_a_fast_command_to_the_limit_and_passes_errors_on() {
        let robot = DiffDrive { axle_track_m: 0.331, lookahead_m: 0.1655, max_wheel_speed_mps: 0.7 };
        let pose = Pose::new(0.0, 0.0, 0.4);
        // A far neighbour with a large gain: the raw wheel speeds exceed the limit.
        let fast = LawParams { gain: 10.0, velocity_mps: Vector2::zeros() };
        let n = [NeighbourSense { id: 2, displacement_m: Vector2::new(5.0, 2.0), desired_distance_m: 1.0 }];
        let w = algorithm1(&pose, &n, &fast, &robot).unwrap();
        let raw = kinematics::wheel_speeds_for_velocity(pose.theta_rad, gradient_law(&fast, &n).unwrap(), &robot);
        assert!(raw.max_abs_mps() > 0.7);
        assert!((w.max_abs_mps() - 0.7).abs() < 1e-12);
        assert!((w.left_mps * raw.right_mps - w.right_mps * raw.left_mps).abs() < 1e-12, "same curvature");
        let coincident = [NeighbourSense { id: 4, displacement_m: Vector2::zeros(), desired_distance_m: 1.0 }];
        assert_eq!(algorithm1(&pose, &coincident, &law(), &robot), Err(ControlError::Coincident { neighbour: 4 }));
    }

    #[test]
    fn law_refuses_coincident_and_nan() {
        let n = [NeighbourSense { id: 3, displacement_m: Vector2::zeros(), desired_distance_m: 1.0 }];
        assert_eq!(gradient_law(&law(), &n), Err(ControlError::Coincident { neighbour: 3 }));
        let n = [NeighbourSense { id: 2, displacement_m: Vector2::new(f64::NAN, 0.0), desired_distance_m: 1.0 }];
        assert_eq!(gradient_law(&law(), &n), Err(ControlError::NotFinite { neighbour: 2 }));
    }
}
