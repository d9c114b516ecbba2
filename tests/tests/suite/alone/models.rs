//! The tests of `models` that hold `realtime()` or `exclusive()` (see `alone`): same_seed_same_run_in_both_modes_another_seed_another_run.

use tests::*;
#[allow(unused_imports)]
use crate::models::*;

#[test]
fn same_seed_same_run_in_both_modes_another_seed_another_run() {
    let _cpu = realtime();
    let tmp = tempfile::tempdir().unwrap();
    let seeded = scenario_with(tmp.path(), "camera5", &format!("{CAMERA}seed = 5"));
    let other = scenario_with(tmp.path(), "camera6", &format!("{CAMERA}seed = 6"));
    let dirs: Vec<_> = ["a", "b", "rt", "ls", "other"].iter().map(|n| tmp.path().join(n)).collect();
    run("lockstep", &seeded, &dirs[0], &[]);
    run("lockstep", &seeded, &dirs[1], &[]);
    assert_eq!(poses(&dirs[0]), poses(&dirs[1]), "lockstep twice");
    assert_eq!(summary(&dirs[0])["settled"], true, "{}", summary(&dirs[0]));

    run("realtime", &seeded, &dirs[2], &["--duration", "3"]);
    run("lockstep", &seeded, &dirs[3], &["--duration", "3"]);
    assert_eq!(summary(&dirs[2])["late_commands"], 0, "a late command makes the runs differ by design");
    assert_eq!(poses(&dirs[2]), poses(&dirs[3]), "realtime against lockstep");

    run("lockstep", &other, &dirs[4], &[]);
    assert_ne!(poses(&dirs[0]), poses(&dirs[4]), "another seed");
    // The runs start alike (tick 0's poses are the scenario's) and part later.
    assert_eq!(rows(&poses(&dirs[0]))[0][3..6], rows(&poses(&dirs[4]))[0][3..6]);
}
