//! The physical ranges a scenario's values must lie in (docs/scenarios.md lists them with the
//! keys). A finite value far outside them (`gain = 1e308`, a pose 1e100 m away) is a typo or an
//! attack, not an experiment: it would overflow the law's arithmetic, lose every digit of
//! precision, or make a run that never ends, so it is refused with exit 2 like a NaN.

use crate::ScenarioError;

/// The largest scenario file read, bytes (1 MiB; the 16-robot examples are about 2 KiB).
pub const MAX_SCENARIO_BYTES: u64 = 1 << 20;
/// The fastest control cycle, Hz.
pub const MAX_RATE_HZ: f64 = 10_000.0;
/// The largest position coordinate, distance, tolerance or noise, m (10 km).
pub const MAX_LENGTH_M: f64 = 1e4;
/// The largest |θ| of an initial heading, rad (about 160 turns).
pub const MAX_HEADING_RAD: f64 = 1e3;
/// The largest heading noise σ, rad.
pub const MAX_HEADING_NOISE_RAD: f64 = 10.0;
/// The largest gain K of eq. (11), 1/s.
pub const MAX_GAIN: f64 = 1e3;
/// The largest speed (a wheel's limit, a component of v*), m/s.
pub const MAX_SPEED_MPS: f64 = 1e3;
/// The largest axle track or look-ahead, m.
pub const MAX_ROBOT_SIZE_M: f64 = 100.0;
/// The largest wheel radius, m.
pub const MAX_WHEEL_RADIUS_M: f64 = 10.0;
/// The largest mass, kg, and yaw inertia, kg·m².
pub const MAX_MASS_KG: f64 = 1e4;
pub const MAX_YAW_INERTIA_KGM2: f64 = 1e4;
/// The largest wheel-loop gain, N·m·s/rad, and motor torque, N·m.
pub const MAX_VELOCITY_GAIN: f64 = 1e4;
pub const MAX_TORQUE_NM: f64 = 1e4;
/// The longest dynamics sub-step, s.
pub const MAX_SUBSTEP_S: f64 = 1.0;
/// The most dynamics sub-steps per tick (⌈dt / plant.substep_s⌉).
pub const MAX_SUBSTEPS: u32 = 1000;
/// The most ticks a missing command is held.
pub const MAX_HOLD_TICKS: u32 = 1_000_000;
/// The most restarts per robot.
pub const MAX_RESTARTS: u32 = 1_000_000;
/// The longest restart back-off, s (an hour).
pub const MAX_BACKOFF_S: f64 = 3600.0;
/// The shortest hang timeout, ticks: a shorter one kills every agent before it can answer.
pub const MIN_HANG_TIMEOUT_TICKS: f64 = 2.0;

/// `value` finite and in (0, max].
pub fn positive_at_most(field: &str, value: f64, max: f64) -> Result<(), ScenarioError> {
    crate::positive(field, value)?;
    if value > max {
        return Err(out_of_range(field, value, format!("(0, {max}]")));
    }
    Ok(())
}

/// `value` finite and in [0, max].
pub fn non_negative_at_most(field: &str, value: f64, max: f64) -> Result<(), ScenarioError> {
    crate::finite(field, value)?;
    if value < 0.0 {
        return Err(ScenarioError::Negative { field: field.into(), value });
    }
    if value > max {
        return Err(out_of_range(field, value, format!("[0, {max}]")));
    }
    Ok(())
}

/// `value` finite and in [−max, max].
pub(crate) fn within(field: &str, value: f64, max: f64) -> Result<(), ScenarioError> {
    crate::finite(field, value)?;
    if value.abs() > max {
        return Err(out_of_range(field, value, format!("[-{max}, {max}]")));
    }
    Ok(())
}

/// A count at most `max`.
pub fn count_at_most(field: &str, value: u32, max: u32) -> Result<(), ScenarioError> {
    if value > max {
        return Err(out_of_range(field, f64::from(value), format!("[0, {max}]")));
    }
    Ok(())
}

pub fn out_of_range(field: &str, value: f64, range: String) -> ScenarioError {
    ScenarioError::OutOfRange { field: field.into(), value, range }
}

/// A number as a message shows it: whole numbers below 10¹⁶ in full, very large or very small
/// ones in exponent form (`1e150`, not 151 digits).
pub fn shown(value: f64) -> String {
    let a = value.abs();
    if value.fract() == 0.0 && a < 1e16 {
        format!("{value}")
    } else if a != 0.0 && !(1e-4..1e7).contains(&a) {
        format!("{value:e}")
    } else {
        format!("{value}")
    }
}
