//! Rigid-body dynamics of a differential-drive robot with torque-limited, velocity-controlled
//! wheel motors (the `dynamic` plant). Pure: state, parameters and dt in, next state out.
//!
//! The model. The robot is a rigid body on a flat floor with mass m and yaw inertia I about the
//! mid-point of its wheel axle, on two driven wheels of radius r, a distance l apart, that roll
//! without slipping (so the unicycle constraint of eq. 25 holds: the body moves along its heading
//! with v = (v_L + v_R)/2 and turns with ω = (v_R − v_L)/l; casters carry no load and no friction).
//! Wheel inertia is neglected. Each wheel's motor is V-REP's velocity-controlled joint with a
//! torque limit: a proportional loop on the wheel's angular speed,
//! τ = clamp(k_v (u/r − v_wheel/r), −τ_max, τ_max), where u is the commanded rim speed (m/s),
//! recomputed at every sub-step h and held over it (as the simulator's dynamics step does).
//! The rim forces τ/r give
//!
//! m v̇ = (τ_L + τ_R)/r,   I ω̇ = (τ_R − τ_L) l / (2 r).
//!
//! With no limit the two modes are first-order lags towards the command:
//! v → ū with T_v = m r² / (2 k_v) and ω → u_ω with T_ω = 2 I r² / (k_v l²). Within a sub-step the
//! torques are constant, so v and ω change linearly; the pose follows the exact arc of the mean
//! wheel speeds over the sub-step (second order in h).
//!
//! The default yaw inertia is a uniform box of the P3-DX's footprint (455 mm × 381 mm) and mass:
//! I = m (L² + W²) / 12 = 0.2641 kg·m² for 9 kg.

use crate::kinematics;
use crate::pose::{Pose, WheelSpeeds};

/// Pioneer P3-DX mass, kg.
pub const P3DX_MASS_KG: f64 = 9.0;
/// Pioneer P3-DX wheel radius, m (195 mm wheels).
pub const P3DX_WHEEL_RADIUS_M: f64 = 0.0975;
/// Pioneer P3-DX body length and width, m (the box the default yaw inertia is computed from).
pub const P3DX_BODY_LENGTH_M: f64 = 0.455;
pub const P3DX_BODY_WIDTH_M: f64 = 0.381;
/// The paper's motor torque limit, N·m (Section 4).
pub const P3DX_MAX_TORQUE_NM: f64 = 3.0;
/// Default wheel-loop gain, N·m per rad/s of wheel-speed error (T_v ≈ 21 ms, T_ω ≈ 23 ms).
pub const DEFAULT_VELOCITY_GAIN: f64 = 2.0;
/// V-REP's default dynamics step, s.
pub const DEFAULT_SUBSTEP_S: f64 = 0.005;

/// Yaw inertia of a uniform box of mass `mass_kg`, `length_m` × `width_m`, about its centre, kg·m².
pub fn box_yaw_inertia(mass_kg: f64, length_m: f64, width_m: f64) -> f64 {
    mass_kg * (length_m * length_m + width_m * width_m) / 12.0
}

/// The body, wheels and motors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DynamicsParams {
    /// m, kg.
    pub mass_kg: f64,
    /// I about the axle mid-point, kg·m².
    pub yaw_inertia_kgm2: f64,
    /// r, m.
    pub wheel_radius_m: f64,
    /// l, m.
    pub axle_track_m: f64,
    /// k_v, N·m per rad/s of wheel angular-speed error.
    pub velocity_gain: f64,
    /// τ_max, N·m, per wheel.
    pub max_torque_nm: f64,
    /// The longest sub-step, s; a tick is cut into ⌈dt / substep⌉ equal sub-steps.
    pub substep_s: f64,
}

impl DynamicsParams {
    /// The Pioneer P3-DX of the paper's Section 4.
    pub fn p3dx() -> Self {
        Self {
            mass_kg: P3DX_MASS_KG,
            yaw_inertia_kgm2: box_yaw_inertia(P3DX_MASS_KG, P3DX_BODY_LENGTH_M, P3DX_BODY_WIDTH_M),
            wheel_radius_m: P3DX_WHEEL_RADIUS_M,
            axle_track_m: 0.331,
            velocity_gain: DEFAULT_VELOCITY_GAIN,
            max_torque_nm: P3DX_MAX_TORQUE_NM,
            substep_s: DEFAULT_SUBSTEP_S,
        }
    }

    /// T_v = m r² / (2 k_v), s: the forward mode's time constant without the limit.
    pub fn forward_time_constant_s(&self) -> f64 {
        self.mass_kg * self.wheel_radius_m.powi(2) / (2.0 * self.velocity_gain)
    }

    /// T_ω = 2 I r² / (k_v l²), s: the turning mode's time constant without the limit.
    pub fn turn_time_constant_s(&self) -> f64 {
        2.0 * self.yaw_inertia_kgm2 * self.wheel_radius_m.powi(2) / (self.velocity_gain * self.axle_track_m.powi(2))
    }

    /// How many sub-steps a tick of `dt_s` is cut into: ⌈dt / substep⌉ (at least 1), so that the
    /// sub-step used, dt / count, is never longer than `substep_s`.
    pub fn substeps(&self, dt_s: f64) -> u32 {
        ((dt_s / self.substep_s) - 1e-9).ceil().max(1.0) as u32
    }
}

/// The body's state: pose and velocities.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyState {
    pub pose: Pose,
    /// v, m/s, along the heading.
    pub forward_mps: f64,
    /// ω, rad/s, counter-clockwise.
    pub yaw_rate_radps: f64,
}

impl BodyState {
    /// At rest at `pose`.
    pub fn at_rest(pose: Pose) -> Self {
        Self { pose, forward_mps: 0.0, yaw_rate_radps: 0.0 }
    }

    /// The wheels' rim speeds, m/s: v ∓ ω l/2.
    pub fn wheels(&self, axle_track_m: f64) -> WheelSpeeds {
        let half = 0.5 * self.yaw_rate_radps * axle_track_m;
        WheelSpeeds::new(self.forward_mps - half, self.forward_mps + half)
    }
}

/// Wheel torques, N·m (positive drives the robot forwards).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Torques {
    pub left_nm: f64,
    pub right_nm: f64,
}

impl Torques {
    pub fn max_abs_nm(&self) -> f64 {
        self.left_nm.abs().max(self.right_nm.abs())
    }
}

/// The motors' torques for the command `command` (rim speeds, m/s) at the state `state`.
pub fn motor_torques(state: &BodyState, command: WheelSpeeds, p: &DynamicsParams) -> Torques {
    let actual = state.wheels(p.axle_track_m);
    let loop_torque =
        |u: f64, v: f64| (p.velocity_gain * (u - v) / p.wheel_radius_m).clamp(-p.max_torque_nm, p.max_torque_nm);
    Torques {
        left_nm: loop_torque(command.left_mps, actual.left_mps),
        right_nm: loop_torque(command.right_mps, actual.right_mps),
    }
}

/// One sub-step of `h_s` with the torques `t` held: velocities by the rigid-body equations, the
/// pose along the arc of the mean wheel speeds.
pub fn substep(state: &BodyState, t: Torques, p: &DynamicsParams, h_s: f64) -> BodyState {
    let accel = (t.left_nm + t.right_nm) / (p.mass_kg * p.wheel_radius_m);
    let yaw_accel = (t.right_nm - t.left_nm) * p.axle_track_m / (2.0 * p.wheel_radius_m * p.yaw_inertia_kgm2);
    let next_v = state.forward_mps + h_s * accel;
    let next_w = state.yaw_rate_radps + h_s * yaw_accel;
    let mean = BodyState {
        pose: state.pose,
        forward_mps: 0.5 * (state.forward_mps + next_v),
        yaw_rate_radps: 0.5 * (state.yaw_rate_radps + next_w),
    };
    let pose = kinematics::integrate_arc(&state.pose, mean.wheels(p.axle_track_m), p.axle_track_m, h_s);
    BodyState { pose, forward_mps: next_v, yaw_rate_radps: next_w }
}

/// What one tick did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickOutcome {
    /// The state at t_{k+1}.
    pub next: BodyState,
    /// The torques of the tick's first sub-step, at t_k, N·m.
    pub torques_at_start: Torques,
    /// The largest |τ| of any sub-step of the tick, N·m.
    pub peak_torque_nm: f64,
}

/// Runs the command `command` (rim speeds, m/s) over a tick of `dt_s` from `state`.
pub fn step(state: &BodyState, command: WheelSpeeds, p: &DynamicsParams, dt_s: f64) -> TickOutcome {
    let n = p.substeps(dt_s);
    let h = dt_s / f64::from(n);
    let mut s = *state;
    let mut first = None;
    let mut peak: f64 = 0.0;
    for _ in 0..n {
        let t = motor_torques(&s, command, p);
        first.get_or_insert(t);
        peak = peak.max(t.max_abs_nm());
        s = substep(&s, t, p, h);
    }
    TickOutcome { next: s, torques_at_start: first.unwrap_or_default(), peak_torque_nm: peak }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(p: &DynamicsParams, start: BodyState, u: WheelSpeeds, dt: f64, ticks: usize) -> Vec<TickOutcome> {
        let mut s = start;
        (0..ticks)
            .map(|_| {
                let o = step(&s, u, p, dt);
                s = o.next;
                o
            })
            .collect()
    }

    #[test]
    fn p3dx_defaults_and_time_constants_by_hand() {
        let p = DynamicsParams::p3dx();
        // I = 9 (0.455² + 0.381²) / 12 = 0.2641395 kg·m².
        assert!((p.yaw_inertia_kgm2 - 0.2641395).abs() < 1e-7);
        // T_v = 9 · 0.0975² / 4 = 0.021389 s; T_ω = 2 · 0.2641395 · 0.0975² / (2 · 0.331²).
        assert!((p.forward_time_constant_s() - 9.0 * 0.0975f64.powi(2) / 4.0).abs() < 1e-15);
        assert!((p.turn_time_constant_s() - 0.2641395 * 0.0975f64.powi(2) / 0.331f64.powi(2)).abs() < 1e-8);
        assert_eq!(p.substeps(0.05), 10);
        assert_eq!(p.substeps(0.051), 11); // rounded up: never a sub-step longer than the key
        assert_eq!(DynamicsParams { substep_s: 1.0, ..p }.substeps(0.05), 1);
    }

    #[test]
    fn step_response_without_limit_matches_the_closed_form() {
        // No limit, fine sub-steps: v(t) = u (1 − e^{−t/T_v}); in sub-steps of h exactly
        // u (1 − (1 − h/T_v)^n). Straight (u_L = u_R), so ω stays 0.
        let p = DynamicsParams { max_torque_nm: 1e9, substep_s: 1e-4, ..DynamicsParams::p3dx() };
        let (u, dt) = (0.5, 0.01);
        let tv = p.forward_time_constant_s();
        let h = dt / f64::from(p.substeps(dt));
        let trace = run(&p, BodyState::default(), WheelSpeeds::new(u, u), dt, 10);
        for (k, o) in trace.iter().enumerate() {
            let t = (k + 1) as f64 * dt;
            let n = ((k + 1) * p.substeps(dt) as usize) as i32;
            let discrete = u * (1.0 - (1.0 - h / tv).powi(n));
            let continuous = u * (1.0 - (-t / tv).exp());
            assert!((o.next.forward_mps - discrete).abs() < 1e-12, "t {t}: {} vs {discrete}", o.next.forward_mps);
            assert!(
                (o.next.forward_mps - continuous).abs() < 0.003 * u,
                "t {t}: {} vs {continuous}",
                o.next.forward_mps
            );
            assert_eq!(o.next.yaw_rate_radps, 0.0);
        }
        // The turning mode likewise, towards u_ω = (u_R − u_L)/l with T_ω.
        let tw = p.turn_time_constant_s();
        let trace = run(&p, BodyState::default(), WheelSpeeds::new(-0.2, 0.2), dt, 5);
        let w_target = 0.4 / p.axle_track_m;
        for (k, o) in trace.iter().enumerate() {
            let t = (k + 1) as f64 * dt;
            let continuous = w_target * (1.0 - (-t / tw).exp());
            assert!((o.next.yaw_rate_radps - continuous).abs() < 0.003 * w_target);
            assert_eq!(o.next.forward_mps, 0.0);
        }
    }

    #[test]
    fn a_large_step_saturates_the_torque_then_accelerates_at_the_limit() {
        // 0 → 0.7 m/s straight: k_v u / r = 2 · 0.7 / 0.0975 = 14.4 N·m wanted, 3 given. Under the
        // limit the acceleration is 2 τ_max / (m r) = 6 / 0.8775 = 6.838 m/s².
        let p = DynamicsParams::p3dx();
        let o = step(&BodyState::default(), WheelSpeeds::new(0.7, 0.7), &p, 0.05);
        assert_eq!(o.torques_at_start, Torques { left_nm: 3.0, right_nm: 3.0 });
        assert_eq!(o.peak_torque_nm, 3.0);
        let a = 2.0 * 3.0 / (9.0 * 0.0975);
        // The limit holds while k_v (u − v)/r ≥ τ_max, i.e. v ≤ u − τ_max r / k_v = 0.55625 m/s,
        // reached after 0.0813 s: the whole first tick is at the limit.
        assert!((o.next.forward_mps - a * 0.05).abs() < 1e-12, "{}", o.next.forward_mps);
        assert!((o.next.pose.x_m - 0.5 * a * 0.05 * 0.05).abs() < 1e-12);
        let trace = run(&p, BodyState::default(), WheelSpeeds::new(0.7, 0.7), 0.05, 40);
        assert!(trace.iter().all(|o| o.peak_torque_nm <= 3.0));
        let last = trace.last().map(|o| o.next.forward_mps).unwrap_or_default();
        assert!((last - 0.7).abs() < 1e-9, "settles at the command: {last}");
        // Reversing at full speed: both wheels pinned at −τ_max at first.
        let fast = BodyState { forward_mps: 0.7, ..BodyState::default() };
        let o = step(&fast, WheelSpeeds::new(-0.7, -0.7), &p, 0.05);
        assert_eq!(o.torques_at_start, Torques { left_nm: -3.0, right_nm: -3.0 });
    }

    #[test]
    fn straight_line_keeps_heading_and_lateral_position() {
        let p = DynamicsParams::p3dx();
        let start = BodyState::at_rest(Pose::new(1.0, 2.0, 0.0));
        let trace = run(&p, start, WheelSpeeds::new(0.4, 0.4), 0.05, 60);
        let end = trace.last().map(|o| o.next).unwrap_or_default();
        assert_eq!(end.pose.theta_rad, 0.0);
        assert_eq!(end.pose.y_m, 2.0);
        assert_eq!(end.yaw_rate_radps, 0.0);
        // After the transient it moves at 0.4 m/s; it lags the kinematic robot by about
        // 0.4 · (the time lost accelerating), a few cm.
        assert!((end.forward_mps - 0.4).abs() < 1e-9);
        let lag = 1.0 + 0.4 * 3.0 - end.pose.x_m;
        assert!(lag > 0.0 && lag < 0.03, "lag {lag}");
    }

    #[test]
    fn no_error_no_torque_and_no_torque_no_change_of_speed() {
        let p = DynamicsParams::p3dx();
        // Moving exactly as commanded: the loops give no torque, the speeds stay, the pose runs on
        // the exact arc of the wheels.
        let s = BodyState { pose: Pose::new(1.0, 1.0, 0.5), forward_mps: 0.3, yaw_rate_radps: 0.4 };
        let w = s.wheels(p.axle_track_m);
        assert!((w.forward_mps() - 0.3).abs() < 1e-15 && ((w.right_mps - w.left_mps) / 0.331 - 0.4).abs() < 1e-12);
        assert_eq!(motor_torques(&s, w, &p), Torques::default());
        let o = step(&s, w, &p, 0.05);
        assert_eq!(o.peak_torque_nm, 0.0);
        assert!((o.next.forward_mps - 0.3).abs() < 1e-15 && (o.next.yaw_rate_radps - 0.4).abs() < 1e-12);
        let arc = kinematics::integrate_arc(&s.pose, w, p.axle_track_m, 0.05);
        assert!((o.next.pose.x_m - arc.x_m).abs() < 1e-12 && (o.next.pose.y_m - arc.y_m).abs() < 1e-12);
        // A tick shorter than a sub-step is one sub-step.
        assert_eq!(p.substeps(0.001), 1);
        assert_eq!(box_yaw_inertia(12.0, 1.0, 2.0), 5.0);
    }

    #[test]
    fn mirrored_commands_give_mirrored_motion() {
        // Swapping the wheels mirrors the turn: the same forward speed, the opposite yaw rate.
        let p = DynamicsParams::p3dx();
        let start = BodyState::at_rest(Pose::new(0.0, 0.0, 0.0));
        let a = run(&p, start, WheelSpeeds::new(0.2, 0.6), 0.05, 20);
        let b = run(&p, start, WheelSpeeds::new(0.6, 0.2), 0.05, 20);
        for (x, y) in a.iter().zip(&b) {
            assert!((x.next.forward_mps - y.next.forward_mps).abs() < 1e-12);
            assert!((x.next.yaw_rate_radps + y.next.yaw_rate_radps).abs() < 1e-12);
            assert!((x.next.pose.x_m - y.next.pose.x_m).abs() < 1e-12);
            assert!((x.next.pose.y_m + y.next.pose.y_m).abs() < 1e-12, "mirrored across the x axis");
            assert_eq!(x.torques_at_start.left_nm, y.torques_at_start.right_nm);
        }
    }

    #[test]
    fn turning_on_the_spot_keeps_the_axle_mid_point() {
        let p = DynamicsParams::p3dx();
        let start = BodyState::at_rest(Pose::new(-1.0, 0.5, 0.3));
        let trace = run(&p, start, WheelSpeeds::new(0.3, -0.3), 0.05, 40);
        let end = trace.last().map(|o| o.next).unwrap_or_default();
        assert_eq!((end.pose.x_m, end.pose.y_m), (-1.0, 0.5));
        assert_eq!(end.forward_mps, 0.0);
        // Turning clockwise at ω = −0.6 / l once the transient is over.
        assert!((end.yaw_rate_radps + 0.6 / 0.331).abs() < 1e-9);
        let w = end.wheels(p.axle_track_m);
        assert!((w.left_mps - 0.3).abs() < 1e-9 && (w.right_mps + 0.3).abs() < 1e-9);
        // Equal and opposite torques at the start.
        assert_eq!(trace[0].torques_at_start.left_nm, -trace[0].torques_at_start.right_nm);
    }
}
