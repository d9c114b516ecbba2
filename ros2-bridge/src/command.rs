//! A cmd_vel as wheel speeds: the differential-drive kinematics with the run's axle track, the
//! curvature-preserving scaling to the wheel limit, and the refusal of a non-finite or absurd one.

use crate::msgs::Twist;
use messages::WheelSpeeds;
use messages::launch_to_all::RunConfig;

/// A Twist faster than this many times the wheel limit (`|v|`, or `|ω| l / 2`) is absurd and
/// refused, as a non-finite one is.
pub const ABSURD_FACTOR: f64 = 100.0;

/// Why a cmd_vel was refused.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Refused {
    NotFinite,
    Absurd,
}

/// The wheel speeds for `twist` (REP 103: `linear.x` forward along the robot's x axis, the
/// axle mid-point `robotN/base_link`; `angular.z` counter-clockwise), as our agent computes them
/// after the look-ahead transform: `half = ω l / 2`, `(v − half, v + half)`, then both scaled by
/// `min{1, v_m / max |v_wheel|}`. `linear.y`, `linear.z`, `angular.x`, `angular.y` are ignored
/// (a differential drive cannot follow them), but must be finite.
pub fn wheels(twist: &Twist, config: &RunConfig) -> Result<WheelSpeeds, Refused> {
    let all = [twist.linear.x, twist.linear.y, twist.linear.z, twist.angular.x, twist.angular.y, twist.angular.z];
    if !all.iter().all(|v| v.is_finite()) {
        return Err(Refused::NotFinite);
    }
    let (v, omega) = (twist.linear.x, twist.angular.z);
    let half = 0.5 * omega * config.axle_track_m;
    let limit = ABSURD_FACTOR * config.max_wheel_speed_mps;
    if v.abs() > limit || half.abs() > limit {
        return Err(Refused::Absurd);
    }
    let w = math::kinematics::scale_to_limit(math::WheelSpeeds::new(v - half, v + half), config.max_wheel_speed_mps);
    Ok(WheelSpeeds::new(w.left_mps, w.right_mps))
}

/// What the plant is sent for a refused cmd_vel: NaN wheels, which it refuses as it refuses a bad
/// agent's command (`rejected` in the recording; the robot held, then stopped).
pub const REFUSED: WheelSpeeds = WheelSpeeds { left_mps: f64::NAN, right_mps: f64::NAN };

#[cfg(test)]
// Tests: a failed unwrap is a failed test, with its message.
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::msgs::Vector3;

    fn twist(v: f64, w: f64) -> Twist {
        Twist { linear: Vector3 { x: v, y: 0.0, z: 0.0 }, angular: Vector3 { x: 0.0, y: 0.0, z: w } }
    }

    #[test]
    fn a_twist_is_the_agents_arithmetic_after_the_look_ahead() {
        let c = RunConfig::paper();
        // math::kinematics::wheel_speeds_for_velocity, then scale_to_limit, written out.
        let (theta, vx, vy) = (0.3_f64, 0.2, -0.1);
        let (s, co) = theta.sin_cos();
        let (v, omega) = (co * vx + s * vy, (-s * vx + co * vy) / c.lookahead_m);
        let half = 0.5 * omega * c.axle_track_m;
        let ours = math::kinematics::scale_to_limit(math::WheelSpeeds::new(v - half, v + half), c.max_wheel_speed_mps);
        let w = wheels(&twist(v, omega), &c).unwrap();
        assert_eq!((w.left_mps, w.right_mps), (ours.left_mps, ours.right_mps));
    }

    #[test]
    fn a_fast_twist_keeps_its_curvature_and_a_bad_one_is_refused() {
        let c = RunConfig::paper();
        let w = wheels(&twist(2.0, 0.0), &c).unwrap();
        assert_eq!((w.left_mps, w.right_mps), (0.7, 0.7));
        assert_eq!(wheels(&twist(f64::NAN, 0.0), &c), Err(Refused::NotFinite));
        let mut t = twist(0.1, 0.0);
        t.linear.y = f64::INFINITY;
        assert_eq!(wheels(&t, &c), Err(Refused::NotFinite));
        assert_eq!(wheels(&twist(1e6, 0.0), &c), Err(Refused::Absurd));
        assert_eq!(wheels(&twist(0.0, 1e6), &c), Err(Refused::Absurd));
    }
}
