//! The physical ranges a scenario's values must lie in (docs/scenarios.md lists them with the
//! keys). A finite value far outside them (`gain = 1e308`, a pose 1e100 m away) is a typo or an
//! attack, not an experiment: it would overflow the law's arithmetic, lose every digit of
//! precision, or make a run that never ends, so it is refused with exit 2 like a NaN.

pub use crate::error::shown;
use crate::error::ScenarioError;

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
/// The smallest axle track, m: a narrower one turns a robot in place at any wheel speed
/// difference (1e-300 m ran, spinning).
pub const MIN_ROBOT_SIZE_M: f64 = 0.01;
/// The largest wheel radius, m.
pub const MAX_WHEEL_RADIUS_M: f64 = 10.0;
/// The smallest wheel radius, m.
pub const MIN_WHEEL_RADIUS_M: f64 = 1e-3;
/// The largest mass, kg, and yaw inertia, kg·m².
pub const MAX_MASS_KG: f64 = 1e4;
pub const MAX_YAW_INERTIA_KGM2: f64 = 1e4;
/// The lightest body the dynamic plant integrates, kg (a gram's loop time constant is far
/// below any sub-step), and its least yaw inertia, kg·m².
pub const MIN_MASS_KG: f64 = 0.01;
pub const MIN_YAW_INERTIA_KGM2: f64 = 1e-6;
/// The largest wheel-loop gain, N·m·s/rad, and motor torque, N·m.
pub const MAX_VELOCITY_GAIN: f64 = 1e4;
pub const MAX_TORQUE_NM: f64 = 1e4;
/// The longest dynamics sub-step, s.
pub const MAX_SUBSTEP_S: f64 = 1.0;
/// The most dynamics sub-steps per tick (⌈dt / plant.substep_s⌉).
pub const MAX_SUBSTEPS: u32 = 1000;
/// The shortest external model step timeout, s (`plant.step_timeout_s`; the longest is 8 s,
/// `messages::convert::MAX_STEP_TIMEOUT_MS`).
pub const MIN_STEP_TIMEOUT_S: f64 = 0.001;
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
    positive(field, value)?;
    if value > max {
        return Err(out_of_range(field, value, format!("(0, {max}]")));
    }
    Ok(())
}

/// `value` finite and in [min, max] (min > 0), named with the range when it is not.
pub fn in_range(field: &str, value: f64, min: f64, max: f64) -> Result<(), ScenarioError> {
    positive(field, value)?;
    if !(min..=max).contains(&value) {
        return Err(out_of_range(field, value, format!("[{}, {}]", shown(min), shown(max))));
    }
    Ok(())
}

/// `value` finite and in [0, max].
pub fn non_negative_at_most(field: &str, value: f64, max: f64) -> Result<(), ScenarioError> {
    finite(field, value)?;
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
    finite(field, value)?;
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

/// `value` is a finite number above 0, or the error naming `field`.
pub(crate) fn positive(field: &str, value: f64) -> Result<(), ScenarioError> {
    if !value.is_finite() {
        return Err(ScenarioError::NotFinite { field: field.into(), value });
    }
    if value <= 0.0 {
        return Err(ScenarioError::NotPositive { field: field.into(), value });
    }
    Ok(())
}

/// `value` is a finite number, or the error naming `field`.
pub(crate) fn finite(field: &str, value: f64) -> Result<(), ScenarioError> {
    if !value.is_finite() {
        return Err(ScenarioError::NotFinite { field: field.into(), value });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn positive_at_most_takes_the_upper_end_and_names_the_range() {
        assert_eq!(positive_at_most("gain", MAX_GAIN, MAX_GAIN), Ok(()));
        assert_eq!(positive_at_most("gain", f64::MIN_POSITIVE, MAX_GAIN), Ok(()));
        assert_eq!(
            positive_at_most("gain", 1e308, MAX_GAIN),
            Err(ScenarioError::OutOfRange { field: "gain".into(), value: 1e308, range: "(0, 1000]".into() })
        );
        assert_eq!(
            positive_at_most("gain", 0.0, 1.0),
            Err(ScenarioError::NotPositive { field: "gain".into(), value: 0.0 })
        );
        assert!(matches!(positive_at_most("gain", f64::NAN, 1.0), Err(ScenarioError::NotFinite { .. })));
        assert!(matches!(positive_at_most("gain", f64::INFINITY, 1.0), Err(ScenarioError::NotFinite { .. })));
    }

    #[test]
    fn non_negative_within_and_counts() {
        assert_eq!(non_negative_at_most("sensing.dropout", 0.0, 1.0), Ok(()));
        assert_eq!(non_negative_at_most("sensing.dropout", -0.0, 1.0), Ok(()), "−0 is not negative");
        assert_eq!(
            non_negative_at_most("sensing.dropout", -1e-9, 1.0),
            Err(ScenarioError::Negative { field: "sensing.dropout".into(), value: -1e-9 })
        );
        assert!(
            matches!(non_negative_at_most("x", 1.5, 1.0), Err(ScenarioError::OutOfRange { range, .. }) if range == "[0, 1]")
        );
        assert_eq!(within("pose", -MAX_LENGTH_M, MAX_LENGTH_M), Ok(()));
        assert!(
            matches!(within("pose", -1e5, MAX_LENGTH_M), Err(ScenarioError::OutOfRange { range, .. }) if range == "[-10000, 10000]")
        );
        assert!(matches!(within("pose", f64::NEG_INFINITY, 1.0), Err(ScenarioError::NotFinite { .. })));
        assert_eq!(count_at_most("hold_ticks", MAX_HOLD_TICKS, MAX_HOLD_TICKS), Ok(()));
        assert!(
            matches!(count_at_most("hold_ticks", MAX_HOLD_TICKS + 1, MAX_HOLD_TICKS), Err(ScenarioError::OutOfRange { value, .. }) if value == 1_000_001.0)
        );
    }

    #[test]
    fn numbers_are_shown_short() {
        assert_eq!(shown(12.0), "12");
        assert_eq!(shown(-3.0), "-3");
        assert_eq!(shown(0.0), "0");
        assert_eq!(shown(0.5), "0.5");
        assert_eq!(shown(1e150), "1e150");
        assert_eq!(shown(1e16), "1e16");
        assert_eq!(shown(9_999_999_999_999_998.0), "9999999999999998");
        assert_eq!(shown(1e-5), "1e-5");
        assert_eq!(shown(12_345_678.5), "1.23456785e7");
        assert_eq!(shown(-2.5e-7), "-2.5e-7");
    }
}
