//! Differential-drive kinematics: the control point (eq. 26), the transform from a control-point
//! velocity to wheel speeds (ERRATA §2), the wheel scaling (ERRATA §3), the per-wheel saturation of
//! eq. (25) and its exact integration over a sampling period. Pure functions.

use crate::pose::{Pose, WheelSpeeds};
use nalgebra::Vector2;

/// The robot's geometry and limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiffDrive {
    /// l, distance between the driving wheels, m.
    pub axle_track_m: f64,
    /// c, distance of the control point ahead of the axle mid-point, m.
    pub lookahead_m: f64,
    /// v_m, the largest wheel speed, m/s.
    pub max_wheel_speed_mps: f64,
}

/// p_i = (x + c cos θ, y + c sin θ), eq. (26), m, world frame.
///
/// ```
/// use math::{Pose, kinematics::control_point};
/// let p = control_point(&Pose::new(1.0, 2.0, std::f64::consts::FRAC_PI_2), 0.5);
/// assert!((p.x - 1.0).abs() < 1e-12 && (p.y - 2.5).abs() < 1e-12);
/// ```
pub fn control_point(pose: &Pose, lookahead_m: f64) -> Vector2<f64> {
    Vector2::new(pose.x_m + lookahead_m * pose.theta_rad.cos(), pose.y_m + lookahead_m * pose.theta_rad.sin())
}

/// The wheel speeds that move the control point with velocity `v` (m/s, world frame) at
/// heading `theta_rad`, ERRATA §2: v = cos θ v_x + sin θ v_y, ω = (−sin θ v_x + cos θ v_y) / c,
/// v_L = v − ω l / 2, v_R = v + ω l / 2.
///
/// ```
/// use math::kinematics::{DiffDrive, wheel_speeds_for_velocity};
/// use nalgebra::Vector2;
/// let robot = DiffDrive { axle_track_m: 0.4, lookahead_m: 0.2, max_wheel_speed_mps: 1.0 };
/// // Straight ahead along the heading: both wheels at the speed.
/// let w = wheel_speeds_for_velocity(0.0, Vector2::new(0.3, 0.0), &robot);
/// assert!((w.left_mps - 0.3).abs() < 1e-12 && (w.right_mps - 0.3).abs() < 1e-12);
/// ```
pub fn wheel_speeds_for_velocity(theta_rad: f64, v: Vector2<f64>, robot: &DiffDrive) -> WheelSpeeds {
    let (s, c) = theta_rad.sin_cos();
    let forward = c * v.x + s * v.y;
    let omega = (-s * v.x + c * v.y) / robot.lookahead_m;
    let half = 0.5 * omega * robot.axle_track_m;
    WheelSpeeds::new(forward - half, forward + half)
}

/// ERRATA §3 (the corrected eq. 29): both wheels scaled by s = min{1, v_m / max(|v'_L|, |v'_R|)}.
/// The ratio v_L : v_R, hence the curvature and the path, is kept; a command within the limit is
/// returned untouched.
///
/// ```
/// use math::{WheelSpeeds, kinematics::scale_to_limit};
/// // Both wheels scaled by 0.7 / 1.4: the ratio (the curvature) stays.
/// let w = scale_to_limit(WheelSpeeds::new(1.4, 0.7), 0.7);
/// assert_eq!((w.left_mps, w.right_mps), (0.7, 0.35));
/// ```
pub fn scale_to_limit(w: WheelSpeeds, max_wheel_speed_mps: f64) -> WheelSpeeds {
    let largest = w.max_abs_mps();
    if largest <= max_wheel_speed_mps {
        return w;
    }
    let s = max_wheel_speed_mps / largest;
    WheelSpeeds::new(s * w.left_mps, s * w.right_mps)
}

/// sat_{v_m} of eq. (25), wheel by wheel: what the motors can do whatever they are told.
///
/// ```
/// use math::{WheelSpeeds, kinematics::saturate_each};
/// let w = saturate_each(WheelSpeeds::new(1.4, -0.2), 0.7);
/// assert_eq!((w.left_mps, w.right_mps), (0.7, -0.2));
/// ```
pub fn saturate_each(w: WheelSpeeds, max_wheel_speed_mps: f64) -> WheelSpeeds {
    let sat = |v: f64| v.clamp(-max_wheel_speed_mps, max_wheel_speed_mps);
    WheelSpeeds::new(sat(w.left_mps), sat(w.right_mps))
}

/// Wraps an angle to (−π, π].
///
/// ```
/// use math::kinematics::wrap_angle;
/// use std::f64::consts::PI;
/// assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
/// assert!((wrap_angle(-0.5 * PI) + 0.5 * PI).abs() < 1e-12);
/// ```
pub fn wrap_angle(theta_rad: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut a = theta_rad.rem_euclid(two_pi); // [0, 2π)
    if a > std::f64::consts::PI {
        a -= two_pi;
    }
    a
}

/// sin(x)/x, continuous at 0.
fn sinc(x: f64) -> f64 {
    if x.abs() < 1e-4 {
        // Taylor series; the error is below x⁴/120 < 1e-18.
        1.0 - x * x / 6.0
    } else {
        x.sin() / x
    }
}

/// The exact solution of eq. (25) with the wheel speeds `w` held over `dt_s`: an arc of constant
/// curvature (a straight segment when v_L = v_R). With v = (v_L + v_R)/2, ω = (v_R − v_L)/l and
/// φ = ω dt, the chord is v dt · sinc(φ/2) long at heading θ + φ/2.
///
/// ```
/// use math::{Pose, WheelSpeeds, kinematics::integrate_arc};
/// // Equal wheels: a straight line, 0.5 m/s for 2 s.
/// let q = integrate_arc(&Pose::new(0.0, 0.0, 0.0), WheelSpeeds::new(0.5, 0.5), 0.331, 2.0);
/// assert!((q.x_m - 1.0).abs() < 1e-12 && q.y_m.abs() < 1e-12);
/// ```
pub fn integrate_arc(pose: &Pose, w: WheelSpeeds, axle_track_m: f64, dt_s: f64) -> Pose {
    let v = w.forward_mps();
    let omega = (w.right_mps - w.left_mps) / axle_track_m;
    let phi = omega * dt_s;
    let chord = v * dt_s * sinc(0.5 * phi);
    let mid = pose.theta_rad + 0.5 * phi;
    Pose::new(pose.x_m + chord * mid.cos(), pose.y_m + chord * mid.sin(), wrap_angle(pose.theta_rad + phi))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

    const P3DX: DiffDrive = DiffDrive { axle_track_m: 0.331, lookahead_m: 0.1655, max_wheel_speed_mps: 0.7 };

    #[test]
    fn transform_by_hand() {
        // Heading +x, velocity +x: both wheels at |v|. Velocity +y: turn left on the spot,
        // ω = v_y / c, v_L = −ω l/2 = −v_y l/(2c) = −v_y (c = l/2), v_R = +v_y.
        let w = wheel_speeds_for_velocity(0.0, Vector2::new(0.5, 0.0), &P3DX);
        assert!((w.left_mps - 0.5).abs() < 1e-15 && (w.right_mps - 0.5).abs() < 1e-15);
        let w = wheel_speeds_for_velocity(0.0, Vector2::new(0.0, 0.3), &P3DX);
        assert!((w.left_mps + 0.3).abs() < 1e-15 && (w.right_mps - 0.3).abs() < 1e-15);
        // Heading +y, velocity +y: forwards.
        let w = wheel_speeds_for_velocity(FRAC_PI_2, Vector2::new(0.0, 0.4), &P3DX);
        assert!((w.left_mps - 0.4).abs() < 1e-15 && (w.right_mps - 0.4).abs() < 1e-15);
        // The ERRATA's closed form, at an arbitrary heading and c ≠ l/2.
        let robot = DiffDrive { lookahead_m: 0.2, ..P3DX };
        let (th, vx, vy) = (0.7_f64, 0.3, -0.2);
        let k = robot.axle_track_m / (2.0 * robot.lookahead_m);
        let w = wheel_speeds_for_velocity(th, Vector2::new(vx, vy), &robot);
        let l = (th.cos() + k * th.sin()) * vx + (th.sin() - k * th.cos()) * vy;
        let r = (th.cos() - k * th.sin()) * vx + (th.sin() + k * th.cos()) * vy;
        assert!((w.left_mps - l).abs() < 1e-15 && (w.right_mps - r).abs() < 1e-15);
    }

    #[test]
    fn the_control_point_moves_with_the_commanded_velocity() {
        // Over a short step the control point's velocity is the commanded one (eq. 27).
        for &(th, vx, vy) in &[(0.3, 0.2, 0.1), (-2.0, -0.1, 0.25), (PI, 0.0, -0.3), (1.0, 0.05, 0.0)] {
            let pose = Pose::new(1.0, -2.0, th);
            let v = Vector2::new(vx, vy);
            let w = wheel_speeds_for_velocity(th, v, &P3DX);
            let dt = 1e-6;
            let next = integrate_arc(&pose, w, P3DX.axle_track_m, dt);
            let pv = (control_point(&next, P3DX.lookahead_m) - control_point(&pose, P3DX.lookahead_m)) / dt;
            assert!((pv - v).norm() < 1e-6, "theta {th}: {pv} vs {v}");
        }
    }

    #[test]
    fn scaling_keeps_the_ratio_and_caps_at_the_limit() {
        let w = scale_to_limit(WheelSpeeds::new(1.4, -0.35), 0.7);
        assert!((w.left_mps - 0.7).abs() < 1e-15 && (w.right_mps + 0.175).abs() < 1e-15);
        assert!((w.max_abs_mps() - 0.7).abs() < 1e-15);
        let w = scale_to_limit(WheelSpeeds::new(-2.0, -1.0), 0.7);
        assert!((w.left_mps + 0.7).abs() < 1e-15 && (w.left_mps / w.right_mps - 2.0).abs() < 1e-12);
        // Within the limit: untouched, bit for bit (the printed eq. 29 would scale it by 0.7).
        let inside = WheelSpeeds::new(0.5, -0.69);
        assert_eq!(scale_to_limit(inside, 0.7), inside);
        assert_eq!(scale_to_limit(WheelSpeeds::ZERO, 0.7), WheelSpeeds::ZERO);
    }

    #[test]
    fn saturation_clamps_each_wheel() {
        let w = saturate_each(WheelSpeeds::new(1.0, -0.3), 0.7);
        assert_eq!(w, WheelSpeeds::new(0.7, -0.3));
    }

    fn euler(pose: &Pose, w: WheelSpeeds, l: f64, dt: f64, steps: usize) -> Pose {
        let (v, omega) = (w.forward_mps(), (w.right_mps - w.left_mps) / l);
        let h = dt / steps as f64;
        let mut p = *pose;
        for _ in 0..steps {
            p.x_m += h * v * p.theta_rad.cos();
            p.y_m += h * v * p.theta_rad.sin();
            p.theta_rad += h * omega;
        }
        p.theta_rad = wrap_angle(p.theta_rad);
        p
    }

    #[test]
    fn exact_arc_matches_fine_euler() {
        let start = Pose::new(0.5, -1.0, 2.5);
        for &(l, r) in &[(0.7, 0.2), (-0.3, 0.6), (0.7, -0.7), (0.1, 0.1000001)] {
            let w = WheelSpeeds::new(l, r);
            let exact = integrate_arc(&start, w, 0.331, 0.05);
            let fine = euler(&start, w, 0.331, 0.05, 200_000);
            assert!((exact.x_m - fine.x_m).abs() < 1e-7, "{w:?}: {exact:?} vs {fine:?}");
            assert!((exact.y_m - fine.y_m).abs() < 1e-7, "{w:?}: {exact:?} vs {fine:?}");
            assert!(wrap_angle(exact.theta_rad - fine.theta_rad).abs() < 1e-9);
        }
        // A full circle comes back to the start: v = 0.35, ω = 0.7/0.331 rad/s, T = 2π/ω.
        let w = WheelSpeeds::new(0.0, 0.7);
        let period = 2.0 * PI * 0.331 / 0.7;
        let back = integrate_arc(&start, w, 0.331, period);
        assert!((back.x_m - start.x_m).abs() < 1e-12 && (back.y_m - start.y_m).abs() < 1e-12);
        // Half a circle: displaced by the diameter 2R = 2 v/ω = l, at right angles to the heading.
        let half = integrate_arc(&Pose::new(0.0, 0.0, 0.0), w, 0.331, 0.5 * period);
        assert!(half.x_m.abs() < 1e-12 && (half.y_m - 0.331).abs() < 1e-12);
    }

    #[test]
    fn straight_line() {
        let p = integrate_arc(&Pose::new(1.0, 2.0, FRAC_PI_4), WheelSpeeds::new(0.5, 0.5), 0.331, 2.0);
        let s = 1.0 / 2f64.sqrt();
        assert!((p.x_m - (1.0 + s)).abs() < 1e-15 && (p.y_m - (2.0 + s)).abs() < 1e-15);
        assert_eq!(p.theta_rad, FRAC_PI_4);
        let back = integrate_arc(&Pose::new(0.0, 0.0, PI), WheelSpeeds::new(-0.2, -0.2), 0.331, 1.0);
        assert!((back.x_m - 0.2).abs() < 1e-15 && back.y_m.abs() < 1e-15);
    }

    #[test]
    fn the_transform_inverts_the_control_point_velocity() {
        // ṗ = v (cos θ, sin θ) + c ω (−sin θ, cos θ) with v = (v_L + v_R)/2, ω = (v_R − v_L)/l:
        // the wheel speeds of a velocity give back that velocity, for any heading and c.
        let robot = DiffDrive { lookahead_m: 0.27, ..P3DX };
        for &(th, vx, vy) in &[(0.0, 0.3, 0.0), (2.9, -0.2, 0.15), (-1.3, 0.0, -0.4), (PI, 0.05, 0.05)] {
            let w = wheel_speeds_for_velocity(th, Vector2::new(vx, vy), &robot);
            let (v, omega) = (w.forward_mps(), (w.right_mps - w.left_mps) / robot.axle_track_m);
            let (s, c) = f64::sin_cos(th);
            let back = Vector2::new(v * c - robot.lookahead_m * omega * s, v * s + robot.lookahead_m * omega * c);
            assert!((back - Vector2::new(vx, vy)).norm() < 1e-14, "theta {th}: {back}");
        }
    }

    #[test]
    fn a_scaled_command_needs_no_saturation_and_scaling_is_idempotent() {
        for &(l, r) in &[(1.4, 0.7), (-3.0, 0.1), (0.69, -0.7), (0.0, -9.0), (2.0, 2.0)] {
            let scaled = scale_to_limit(WheelSpeeds::new(l, r), 0.7);
            assert!(scaled.max_abs_mps() <= 0.7 + 1e-15, "{scaled:?}");
            assert_eq!(saturate_each(scaled, 0.7), scaled, "scaled {l}, {r}");
            assert_eq!(scale_to_limit(scaled, 0.7), scaled);
        }
        // Saturation wheel by wheel changes the curvature where scaling keeps it.
        let w = WheelSpeeds::new(1.4, 0.35);
        let (sat, scaled) = (saturate_each(w, 0.7), scale_to_limit(w, 0.7));
        assert_eq!(sat, WheelSpeeds::new(0.7, 0.35));
        assert!((scaled.left_mps / scaled.right_mps - 4.0).abs() < 1e-12);
    }

    #[test]
    fn no_time_or_no_speed_is_no_motion() {
        let p = Pose::new(0.25, -4.0, 1.0);
        assert_eq!(integrate_arc(&p, WheelSpeeds::new(0.7, -0.3), 0.331, 0.0), p);
        assert_eq!(integrate_arc(&p, WheelSpeeds::ZERO, 0.331, 10.0), p);
        // A heading outside (−π, π] comes back wrapped even when nothing moves.
        let q = integrate_arc(&Pose::new(0.0, 0.0, 3.0 * PI), WheelSpeeds::ZERO, 0.331, 1.0);
        assert!((q.theta_rad - PI).abs() < 1e-12);
    }

    #[test]
    fn sinc_is_continuous_across_its_series_switch() {
        assert_eq!(sinc(0.0), 1.0);
        for x in [0.99e-4, 1e-4, 1.01e-4, -1e-4] {
            let exact = f64::sin(x) / x;
            assert!((sinc(x) - exact).abs() < 1e-15, "{x}: {} vs {exact}", sinc(x));
        }
        assert!((sinc(PI)).abs() < 1e-16);
        // A nearly straight arc matches the straight line to far below a micrometre.
        let arc = integrate_arc(&Pose::new(0.0, 0.0, 0.0), WheelSpeeds::new(0.5, 0.5 + 1e-12), 0.331, 1.0);
        assert!((arc.x_m - 0.5).abs() < 1e-12 && arc.y_m.abs() < 1e-12);
    }

    #[test]
    fn wrap() {
        assert_eq!(wrap_angle(PI), PI);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-15);
        assert!((wrap_angle(3.0 * PI / 2.0) + FRAC_PI_2).abs() < 1e-15);
        assert!((wrap_angle(0.1 + 4.0 * PI) - 0.1).abs() < 1e-12);
    }
}
