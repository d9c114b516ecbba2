//! The one check every seconds value passes, from a scenario or a command line, before it becomes
//! a [`Duration`]: finite, not negative, and at most [`MAX_SECONDS`].

use std::time::Duration;

/// The longest time any setting may be: 10⁹ s, about 31.7 years. Far above any sensible run or
/// back-off, far below what a [`Duration`] holds (about 5.8·10¹¹ years), so every accepted value
/// converts without loss of meaning or a panic.
pub const MAX_SECONDS: f64 = 1e9;

/// A seconds value that no setting may take.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SecondsError {
    #[error("`{field}` must be a finite number of seconds, got {value}")]
    NotFinite { field: String, value: f64 },
    #[error("`{field}` must not be negative, got {value} s")]
    Negative { field: String, value: f64 },
    #[error("`{field}` must be positive, got {value} s")]
    NotPositive { field: String, value: f64 },
    #[error("`{field}` = {value:e} s is longer than the longest time allowed, {MAX_SECONDS:e} s")]
    TooLong { field: String, value: f64 },
}

/// `value` seconds as a [`Duration`], or the reason it cannot be one; `field` names the setting
/// (`restart_backoff_s`, `--hang-timeout`, …) in the error. Zero is allowed.
pub fn seconds(field: &str, value: f64) -> Result<Duration, SecondsError> {
    if !value.is_finite() {
        return Err(SecondsError::NotFinite { field: field.into(), value });
    }
    if value < 0.0 {
        return Err(SecondsError::Negative { field: field.into(), value });
    }
    if value > MAX_SECONDS {
        return Err(SecondsError::TooLong { field: field.into(), value });
    }
    Ok(Duration::from_secs_f64(value))
}

/// [`seconds`] for a setting that must be above zero.
pub fn positive_seconds(field: &str, value: f64) -> Result<Duration, SecondsError> {
    let d = seconds(field, value)?;
    if value == 0.0 {
        return Err(SecondsError::NotPositive { field: field.into(), value });
    }
    Ok(d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accepts_what_a_duration_holds_and_names_the_field_otherwise() {
        assert_eq!(seconds("a", 0.0), Ok(Duration::ZERO));
        assert_eq!(seconds("a", 0.1), Ok(Duration::from_millis(100)));
        assert_eq!(seconds("a", MAX_SECONDS), Ok(Duration::from_secs(1_000_000_000)));
        let e = seconds("restart_backoff_s", 1e300).unwrap_err();
        assert_eq!(e, SecondsError::TooLong { field: "restart_backoff_s".into(), value: 1e300 });
        assert!(e.to_string().contains("restart_backoff_s"), "{e}");
        assert!(matches!(seconds("a", f64::NAN), Err(SecondsError::NotFinite { .. })));
        assert!(matches!(seconds("a", f64::INFINITY), Err(SecondsError::NotFinite { .. })));
        assert!(matches!(seconds("a", -1e-9), Err(SecondsError::Negative { .. })));
        assert!(matches!(positive_seconds("a", 0.0), Err(SecondsError::NotPositive { .. })));
        assert_eq!(positive_seconds("a", 2.0), Ok(Duration::from_secs(2)));
    }
}
