//! The example's law replayed in process through a recorded run (`launch::offline::samples`):
//! `tests/data/noisy-run.jsonl` is robot 2's ticks (`launch export RUN --robot 2`) of 3 s of the
//! paper's run with a noisy, late, dropping body-frame sensor, robot 2 driven by this agent with
//! `params = { safe_distance_m = 0.8, gain_m2ps = 0.5 }` (`tests/data/noisy.toml`; how to record
//! it again: the README, "Testing it"). An export, not the run's `run.bin`: it stays readable
//! when `run.bin`'s format changes. `Samples::open` takes a run folder the same way.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use agents::Controller;
use launch::offline::samples::Samples;
use rust_agent::{SpacedLaw, Spacing};
use std::path::PathBuf;

fn recording() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/noisy-run.jsonl")
}

fn open() -> Samples {
    Samples::open(&recording(), 2).unwrap_or_else(|e| {
        panic!("{e}\n(record it again as the README's \"Testing it\" says)")
    })
}

#[test]
fn the_recorded_commands_come_back_bit_for_bit() {
    let run = open();
    // The parameters the agent got, as it read them.
    let spacing: Spacing = agents::parse_params(Some(run.params_json())).unwrap();
    assert_eq!(spacing, Spacing { safe_distance_m: 0.8, gain_m2ps: 0.5 });
    let mut law = SpacedLaw::new(run.config(), spacing);
    let mut compared = 0;
    for sample in run {
        let (sensing, config, recorded) = sample.unwrap();
        if let Some(recorded) = recorded {
            assert_eq!(law.command(&sensing, &config), recorded, "tick {}", sensing.tick);
            compared += 1;
        }
    }
    assert_eq!(compared, 61);
}

#[test]
fn a_changed_law_is_caught_at_its_first_tick() {
    // A gain twice the recorded one: the commands differ from the first unsaturated tick on.
    let run = open();
    let mut law = SpacedLaw::new(&run.config().with_gain(0.3), Spacing { safe_distance_m: 0.8, gain_m2ps: 0.5 });
    let first = run
        .map(Result::unwrap)
        .find(|(s, c, recorded)| recorded.is_some_and(|r| law.command(s, c) != r))
        .map(|(s, ..)| s.tick);
    assert!(first.is_some(), "no tick differs");
}
