//! The tests of `closed_loop` that hold `realtime()` or `exclusive()` (see `alone`): realtime_and_lockstep_give_the_same_trajectory.

use std::path::Path;
use tests::*;
#[allow(unused_imports)]
use crate::closed_loop::*;

#[test]
fn realtime_and_lockstep_give_the_same_trajectory() {
    let _cpu = realtime();
    let (d1, d2) = (unique_domain("rt"), unique_domain("ls"));
    let (t1, t2) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let rt = launch(
        &["--mode", "realtime", "--duration", "3", "--quiet", "--out", t1.path().to_str().unwrap()],
        &d1,
        WATCHDOG,
    );
    assert!(rt.status.success(), "{}", rt.stderr);
    assert_domain_clean(&d1);
    run_lockstep(&d2, t2.path(), &["--duration", "3"]);
    assert_domain_clean(&d2);

    let (a, b) = (recording(t1.path()), recording(t2.path()));
    assert_every_tick_once(&a, 61);
    assert_every_tick_once(&b, 61);
    assert_eq!(summary(t1.path())["late_commands"], 0, "a late command makes the runs differ by design");
    assert_eq!(a.header.mode, launch::Mode::Realtime);
    for (fa, fb) in a.frames.iter().zip(&b.frames) {
        // Bit for bit: poses, applied commands and errors.
        assert_eq!(
            fa.robots.iter().map(|r| (r.pose, r.applied, r.command)).collect::<Vec<_>>(),
            fb.robots.iter().map(|r| (r.pose, r.applied, r.command)).collect::<Vec<_>>(),
            "tick {}",
            fa.tick
        );
        assert_eq!(fa.edges, fb.edges, "tick {}", fa.tick);
    }
    // Realtime ticks start on their schedule: tick 60 no earlier than 3 s after tick 0 was
    // scheduled (tick 0 itself may have been sent late on a loaded machine).
    let span = a.frames[60].timing.tick_sent_ns - a.frames[0].timing.scheduled_ns;
    assert!(span >= 2_999_000_000, "tick 60 was sent {span} ns after tick 0's schedule");
    let poses = |d: &Path| std::fs::read_to_string(d.join("poses.csv")).unwrap();
    assert_eq!(poses(t1.path()), poses(t2.path()));
}
