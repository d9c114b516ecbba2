//! The tests of `faults` that hold `realtime()` or `exclusive()` (see `alone`), directly or through `kill_agent_2_and_check`: a_second_agent_and_an_unknown_id_are_refused_and_so_is_a_second_run.

use std::time::Duration;
use tests::*;
#[allow(unused_imports)]
use crate::faults::*;

#[test]
fn a_second_agent_and_an_unknown_id_are_refused_and_so_is_a_second_run() {
    let _cpu = realtime();
    let domain = unique_domain("dup");
    let tmp = tempfile::tempdir().unwrap();
    let run = start_launch(&["--duration", "5", "--quiet", "--out", tmp.path().to_str().unwrap()], &domain);
    let launcher = run.pid();
    wait_for_live_run(&domain);
    let pid2 = pid_of(&domain, "agent", Some(2)).unwrap();

    let dup = start_agent(2, &domain).wait(Duration::from_secs(30));
    assert_eq!(dup.status.code(), Some(1));
    assert!(
        dup.stderr.contains("agent 2 is already running") && dup.stderr.contains(&format!("pid {pid2}")),
        "{}",
        dup.stderr
    );
    let unknown = start_agent(4, &domain).wait(Duration::from_secs(30));
    assert_eq!(unknown.status.code(), Some(1));
    assert!(unknown.stderr.contains("`--id 4`") && unknown.stderr.contains("robots 1 to 3"), "{}", unknown.stderr);
    let other = tempfile::tempdir().unwrap();
    let second = launch(&["--mode", "lockstep", "--out", other.path().to_str().unwrap()], &domain, WATCHDOG);
    assert_eq!(second.status.code(), Some(1));
    assert!(
        second.stderr.contains(&format!("a run is live in domain `{domain}`: its launcher (pid {launcher})")),
        "{}",
        second.stderr
    );

    let f = run.wait(WATCHDOG);
    ok(&f);
    assert_domain_clean(&domain);
    let s = summary(tmp.path());
    assert_eq!(s["late_commands"], 0, "the refused processes disturbed the run: {s}");
    assert_eq!(s["complete"], true);
}

#[test]
fn agent_killed_in_lockstep_is_restarted_and_the_formation_settles_again() {
    // Killed at 15 s, after the formation has settled (7.55 s): the errors grow, then settle again.
    kill_agent_2_and_check("lockstep", "60", 300);
}

#[test]
fn agent_killed_in_realtime_is_restarted_and_the_formation_settles() {
    kill_agent_2_and_check("realtime", "12", 60);
}
