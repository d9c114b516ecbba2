//! Faults in lockstep repeat (issue 26, item 4): the restart back-off counts ticks, and the tick
//! of a restart waits for the new agent, so a `--kill` run is the same run on any machine at any
//! speed, as resimulation needs.

use launch::run_folder::recording::{Event, read_recording};
use messages::plant_to_launch::CommandSource;
use std::path::Path;
use std::time::Duration;
use tests::*;

const WATCHDOG: Duration = Duration::from_secs(120);

fn kill_run(out: &Path, extra: &[&str]) -> String {
    let domain = unique_domain("lockkill");
    let mut args = vec!["--mode", "lockstep", "--kill", "2@10", "--quiet", "--no-plots", "--no-mcap"];
    args.extend(extra);
    args.extend(["--out", out.to_str().unwrap()]);
    let f = launch(&args, &domain, WATCHDOG);
    assert!(f.status.success(), "{}", tail(&f.stderr, 20));
    assert_domain_clean(&domain);
    std::fs::read_to_string(out.join("poses.csv")).unwrap()
}

#[test]
fn a_lockstep_kill_restarts_after_the_backoff_in_ticks_and_the_run_repeats_bit_for_bit() {
    let _cpu = shared_cpu();
    let tmp = tempfile::tempdir().unwrap();
    // The default run (401 ticks at 20 Hz) and its default back-off, 0.1 s: two ticks.
    let first = kill_run(&tmp.path().join("a"), &[]);
    let rec = read_recording(&tmp.path().join("a/run.bin")).unwrap();
    let restarted: Vec<u64> = rec
        .frames
        .iter()
        .filter(|f| f.events.iter().any(|e| matches!(e, Event::AgentRestarted { robot: 2, .. })))
        .map(|f| f.tick)
        .collect();
    assert_eq!(restarted, [12], "killed at tick 10, restarted 2 ticks later");
    let s2: Vec<CommandSource> = rec.frames.iter().map(|f| f.robots[1].source()).collect();
    assert_eq!(&s2[10..12], &[CommandSource::Held, CommandSource::Held], "{:?}", &s2[8..14]);
    assert!(s2[..10].iter().chain(&s2[12..]).all(|s| *s == CommandSource::Fresh), "{:?}", &s2[8..14]);
    assert_eq!(summary(&tmp.path().join("a"))["settled"], true);
    // Again: the same trajectory to the last bit.
    assert!(kill_run(&tmp.path().join("b"), &[]) == first, "a second run differs");
    // A back-off of 1 s at 20 Hz is 20 ticks.
    kill_run(&tmp.path().join("c"), &["--restart-backoff", "1"]);
    let rec = read_recording(&tmp.path().join("c/run.bin")).unwrap();
    let at = rec.frames.iter().find(|f| f.events.iter().any(|e| matches!(e, Event::AgentRestarted { .. })));
    assert_eq!(at.map(|f| f.tick), Some(30));
}
