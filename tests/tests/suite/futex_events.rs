//! Futex events (`--events futex`, issue 21) across real processes: the same trajectories as
//! socket events, bit for bit, in lockstep and in realtime; an agent killed with -9 while it
//! sleeps in its futex wait, a paused agent, SIGTERM to the launcher; the processes that cannot
//! speak futex events refused with a sentence, not a timeout (a serving bridge; `--remote`). The
//! domain is clean after each. (The whole suite runs over futex events with
//! `FORMATION_TEST_EVENTS=futex`.)

use launch::run_folder::recording::{Event, Recording, read_recording};
use messages::plant_to_launch::CommandSource;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};
use tests::*;

pub(crate) const WATCHDOG: Duration = Duration::from_secs(120);

pub(crate) fn recording(dir: &Path) -> Recording {
    read_recording(&dir.join("run.bin")).expect("run.bin reads")
}

pub(crate) fn ok(f: &Finished) {
    assert!(f.status.success(), "launch failed: {:?}\nstdout:\n{}\nstderr:\n{}", f.status, f.stdout, f.stderr);
}

/// Poses, applied commands, command sources and edge errors of every frame: what must be the
/// same bits whatever wakes the processes.
pub(crate) fn trajectory(rec: &Recording) -> Vec<(u64, String)> {
    rec.frames
        .iter()
        .map(|f| {
            (
                f.tick,
                format!(
                    "{:?} {:?}",
                    f.robots.iter().map(|r| (r.pose, r.applied, r.command)).collect::<Vec<_>>(),
                    f.edges
                ),
            )
        })
        .collect()
}

pub(crate) fn run(mode: &str, events: &str, duration: &str) -> (Recording, serde_json::Value) {
    let domain = unique_domain(&format!("{mode}{events}"));
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().to_str().unwrap();
    let f = launch(
        &["--mode", mode, "--events", events, "--duration", duration, "--quiet", "--out", out],
        &domain,
        WATCHDOG,
    );
    ok(&f);
    assert_domain_clean(&domain);
    (recording(tmp.path()), summary(tmp.path()))
}

#[test]
fn an_agent_killed_while_it_sleeps_in_its_futex_wait_is_restarted_and_the_run_goes_on() {
    let _cpu = shared_cpu();
    let domain = unique_domain("futexkill");
    let tmp = tempfile::tempdir().unwrap();
    // Realtime: between ticks every agent sleeps in FUTEX_WAIT_BITSET; --kill lands there.
    let args =
        ["--events", "futex", "--duration", "4", "--kill", "2@30", "--quiet", "--out", tmp.path().to_str().unwrap()];
    let f = launch(&args, &domain, WATCHDOG);
    ok(&f);
    assert_domain_clean(&domain);
    let rec = recording(tmp.path());
    assert_eq!(rec.frames.len(), 81);
    let ev: Vec<_> = rec.frames.iter().flat_map(|f| f.events.iter().map(move |e| (f.tick, e.clone()))).collect();
    assert!(ev.iter().any(|(_, e)| matches!(e, Event::AgentRestarted { robot: 2, attempt: 1, .. })), "{ev:?}");
    let back =
        rec.frames[31..].iter().position(|f| f.robots[1].source() == CommandSource::Fresh).expect("robot 2 back");
    assert!(back < 20, "robot 2 fresh again only {back} ticks after its restart");
    // The others drove on: never stopped (two commands missed in a row), and a late command (held,
    // which a loaded machine can cause) is rare.
    for r in [0, 2] {
        let s: Vec<CommandSource> = rec.frames.iter().map(|f| f.robots[r].source()).collect();
        let fresh = s.iter().filter(|s| **s == CommandSource::Fresh).count();
        assert!(!s.contains(&CommandSource::Stopped) && 10 * fresh >= 9 * s.len(), "robot {}: {s:?}", r + 1);
    }
}

#[test]
fn sigterm_ends_a_futex_run_cleanly() {
    let _cpu = shared_cpu();
    let domain = unique_domain("futexterm");
    let tmp = tempfile::tempdir().unwrap();
    let run = start_launch(
        &["--events", "futex", "--duration", "30", "--quiet", "--out", tmp.path().to_str().unwrap()],
        &domain,
    );
    wait_for_live_run(&domain);
    let start = Instant::now();
    signal(run.pid(), libc::SIGTERM);
    let f = run.wait(WATCHDOG);
    assert_eq!(f.status.code(), Some(130), "{}", f.stderr);
    assert!(start.elapsed() < Duration::from_secs(10), "took {:?}", start.elapsed());
    assert_domain_clean(&domain);
    assert!(!recording(tmp.path()).frames.is_empty());
}

#[test]
fn a_serving_bridge_refuses_a_futex_run_with_a_sentence() {
    let _cpu = shared_cpu();
    let domain = unique_domain("futexbridge");
    let tmp = tempfile::tempdir().unwrap();
    let run = start_launch(
        &["--events", "futex", "--duration", "30", "--quiet", "--out", tmp.path().join("run").to_str().unwrap()],
        &domain,
    );
    wait_for_live_run(&domain);
    let key = tmp.path().join("key");
    std::fs::write(&key, "formation:a-long-enough-secret\n").unwrap();
    std::fs::set_permissions(&key, std::os::unix::fs::PermissionsExt::from_mode(0o600)).unwrap();
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let mut cmd = Command::new(bin("bridge"));
    cmd.args(["--domain", &domain, "--serve", "2", "--listen", &format!("tcp/127.0.0.1:{port}"), "--key-file"])
        .arg(&key);
    let start = Instant::now();
    let b = Watched::spawn(cmd, "bridge --serve").wait(Duration::from_secs(30));
    assert_eq!(b.status.code(), Some(1), "{}", b.stderr);
    assert!(start.elapsed() < Duration::from_secs(5), "refused after {:?}, not at once", start.elapsed());
    let sentence = format!(
        "the run in domain `{domain}` uses futex events, which this process cannot speak: the bridge waits on the ticks \
         and on the sensing of every robot it stands in for at once (an iceoryx2 WaitSet), which only socket events \
         allow; start the run with --events socket"
    );
    assert!(b.stderr.contains(&sentence), "{}", b.stderr);
    // The run is not disturbed.
    signal(run.pid(), libc::SIGTERM);
    let f = run.wait(WATCHDOG);
    assert_eq!(f.status.code(), Some(130), "{}", f.stderr);
    assert_domain_clean(&domain);
}

#[test]
fn remote_agents_with_futex_events_are_refused_before_anything_starts() {
    let domain = unique_domain("futexremote");
    let tmp = tempfile::tempdir().unwrap();
    let key = tmp.path().join("key");
    std::fs::write(&key, "formation:a-long-enough-secret\n").unwrap();
    std::fs::set_permissions(&key, std::os::unix::fs::PermissionsExt::from_mode(0o600)).unwrap();
    let out = tmp.path().join("run");
    let args = [
        "--events",
        "futex",
        "--remote",
        "2",
        "--listen",
        "tcp/127.0.0.1:9",
        "--key-file",
        key.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    let f = launch(&args, &domain, WATCHDOG);
    assert_eq!(f.status.code(), Some(2), "{}", f.stderr);
    assert!(f.stderr.contains("`--remote 2`: remote agents join through the bridge"), "{}", f.stderr);
    assert!(f.stderr.contains("run with --events socket"), "{}", f.stderr);
    assert_domain_clean(&domain);
}
