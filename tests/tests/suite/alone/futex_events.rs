//! The tests of `futex_events` that hold `realtime()` or `exclusive()` (see `alone`): futex_events_drive_the_same_trajectories_as_socket_events_bit_for_bit, a_paused_futex_agent_is_fresh_again_once_continued.

use messages::plant_to_launch::CommandSource;
use std::time::Duration;
use tests::*;
#[allow(unused_imports)]
use crate::futex_events::*;

#[test]
fn futex_events_drive_the_same_trajectories_as_socket_events_bit_for_bit() {
    let _cpu = realtime();
    let (socket, _) = run("lockstep", "socket", "5");
    let (futex, _) = run("lockstep", "futex", "5");
    assert_eq!(futex.frames.len(), 101);
    assert!(futex.frames.iter().all(|f| f.robots.iter().all(|r| r.source() == CommandSource::Fresh)));
    assert_eq!(trajectory(&socket), trajectory(&futex), "lockstep");
    let (realtime, s) = run("realtime", "futex", "3");
    assert_eq!(s["late_commands"], 0, "a late command makes the runs differ by design: {s}");
    let n = realtime.frames.len();
    assert_eq!(n, 61);
    assert_eq!(trajectory(&realtime), trajectory(&socket)[..n].to_vec(), "realtime futex against lockstep socket");
}

#[test]
fn a_paused_futex_agent_is_fresh_again_once_continued() {
    let _cpu = realtime();
    let domain = unique_domain("futexpause");
    let tmp = tempfile::tempdir().unwrap();
    let run = start_launch(
        &["--events", "futex", "--duration", "6", "--quiet", "--out", tmp.path().to_str().unwrap()],
        &domain,
    );
    wait_for_live_run(&domain);
    let pid2 = pid_of(&domain, "agent", Some(2)).unwrap();
    signal(pid2, libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(1000));
    signal(pid2, libc::SIGCONT);
    let f = run.wait(WATCHDOG);
    ok(&f);
    assert_domain_clean(&domain);
    let rec = recording(tmp.path());
    let s2: Vec<_> = rec.frames.iter().map(|f| f.robots[1].source()).collect();
    let gap = s2.iter().position(|s| *s != CommandSource::Fresh).expect("robot 2 missed ticks while stopped");
    let back = gap + s2[gap..].iter().position(|s| *s == CommandSource::Fresh).expect("robot 2 back");
    // Driving again from then on (realtime: under load a command may come late; most ticks are
    // fresh).
    let after = &s2[back..];
    let fresh = after.iter().filter(|s| **s == CommandSource::Fresh).count();
    assert!(2 * fresh > after.len(), "{fresh} of {} ticks fresh after the pause", after.len());
    let s = summary(tmp.path());
    assert_eq!(s["restarts"], serde_json::json!([0, 0, 0]), "the same process all along: {s}");
    assert_eq!(s["hangs"], serde_json::json!([0, 0, 0]));
}
