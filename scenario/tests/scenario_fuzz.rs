//! A generative test of the scenario reader: random and mutated TOML never panics the parser or
//! the validation, and every refusal names a field (in backticks) or a line of the file.

use proptest::prelude::*;
use scenario::{DEFAULT_SCENARIO_TOML, Scenario};

/// Keys and values a mutation splices in.
const KEYS: &[&str] = &[
    "rate_hz",
    "duration_s",
    "gain",
    "velocity",
    "settle_tolerance",
    "hold_ticks",
    "restart",
    "max_restarts",
    "restart_backoff_s",
    "hang_timeout_s",
    "name",
    "shape",
    "robot",
    "robots",
    "edges",
    "between",
    "distance",
    "pose",
    "axle_track",
    "lookahead",
    "max_wheel_speed",
    "bogus",
];
const VALUES: &[&str] = &[
    "0",
    "-1",
    "1e300",
    "-1e300",
    "nan",
    "inf",
    "-inf",
    "0.0",
    "1",
    "20",
    "\"x\"",
    "[]",
    "[1]",
    "[1, 2]",
    "[0.0, 0.0, 0.0]",
    "[1e308, 1e308, 0]",
    "true",
    "{}",
    "4294967296",
    "-0.0",
    "1e-320",
];

fn check(text: &str) -> Result<(), TestCaseError> {
    let result = std::panic::catch_unwind(|| {
        let mut s = Scenario::from_toml_str(text, "fuzz.toml")?;
        s.resolve()?;
        s.validate()
    });
    let Ok(outcome) = result else {
        return Err(TestCaseError::fail(format!("panicked on:\n{text}")));
    };
    if let Err(e) = outcome {
        let msg = e.to_string();
        let names_something = msg.contains('`') || msg.contains("line ") || msg.contains("fuzz.toml");
        prop_assert!(names_something, "the message names neither a field nor a line: {msg}\n---\n{text}");
    }
    Ok(())
}

/// A mutation of the default scenario: a line replaced, deleted, duplicated, or a key set.
fn mutated() -> impl Strategy<Value = String> {
    let lines: Vec<String> = DEFAULT_SCENARIO_TOML.lines().map(str::to_string).collect();
    let n = lines.len();
    prop::collection::vec((0..n, 0..4usize, 0..KEYS.len(), 0..VALUES.len()), 1..4).prop_map(move |edits| {
        let mut l = lines.clone();
        for (at, op, k, v) in edits {
            let at = at.min(l.len().saturating_sub(1));
            let line = format!("{} = {}", KEYS[k], VALUES[v]);
            match op {
                0 if !l.is_empty() => l[at] = line,
                1 if !l.is_empty() => {
                    l.remove(at);
                }
                2 if !l.is_empty() => {
                    let dup = l[at].clone();
                    l.insert(at, dup);
                }
                _ => l.insert(at, line),
            }
        }
        l.join("\n")
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 8_000, failure_persistence: None, ..ProptestConfig::default() })]
    #[test]
    fn mutated_scenarios_never_panic_and_name_the_field(text in mutated()) {
        check(&text)?;
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2_000, failure_persistence: None, ..ProptestConfig::default() })]
    #[test]
    fn random_text_never_panics(text in "[a-z_\\[\\]=.0-9 \"\\n-]{0,200}") {
        check(&text)?;
    }
}
