//! Robustness across real processes (issue 10): a paused agent, plant or launcher (`kill -STOP`,
//! then `kill -CONT`) does not end the run; an agent stopped for good is killed as hung and
//! restarted; `--fault` agents are refused by the plant while the others drive on; bad `--fault`
//! and `--hang-timeout` values are refused with exit 2. Each test has its own domain, temp folder
//! and watchdog, continues what it stopped even when it fails, and asserts on the recording.

use launch::run_folder::recording::{Event, Recording, read_recording};
use messages::plant_to_launch::CommandSource;
use std::path::Path;
use std::time::Duration;
use tests::*;

pub(crate) const WATCHDOG: Duration = Duration::from_secs(120);
/// How long the pause tests keep a process stopped.
pub(crate) const PAUSE: Duration = Duration::from_millis(1500);

pub(crate) fn recording(dir: &Path) -> Recording {
    read_recording(&dir.join("run.bin")).expect("run.bin reads")
}

pub(crate) fn sources(rec: &Recording, robot: usize) -> Vec<CommandSource> {
    rec.frames.iter().map(|f| f.robots[robot - 1].source()).collect()
}

pub(crate) fn events(rec: &Recording) -> Vec<(u64, Event)> {
    rec.frames.iter().flat_map(|f| f.events.iter().map(move |e| (f.tick, e.clone()))).collect()
}

pub(crate) fn ok(f: &Finished) {
    assert!(f.status.success(), "launch failed: {:?}\nstdout:\n{}\nstderr:\n{}", f.status, f.stdout, f.stderr);
}

pub(crate) fn assert_complete(rec: &Recording) {
    let expected = rec.header.scenario.last_tick(rec.header.duration_s) + 1;
    assert_eq!(rec.frames.len() as u64, expected, "frames recorded");
    assert!(rec.frames.iter().enumerate().all(|(k, f)| f.tick == k as u64), "ticks out of order");
}

/// A process of this test stopped with SIGSTOP; continued with SIGCONT when dropped, so that a
/// failing test never leaves it stopped (a stopped process does not act on the SIGTERM that ends
/// it), and only while the pid still runs one of our binaries of the test's domain.
pub(crate) struct Stopped<'a> {
    pid: u32,
    domain: &'a str,
}

impl<'a> Stopped<'a> {
    pub(crate) fn new(pid: u32, domain: &'a str) -> Self {
        signal(pid, libc::SIGSTOP);
        assert!(
            wait_until(Duration::from_secs(5), || launch::supervision::children::process_stopped(pid)),
            "{pid} never stopped"
        );
        Self { pid, domain }
    }
}

impl Drop for Stopped<'_> {
    fn drop(&mut self) {
        if processes_of(self.domain).contains(&self.pid) {
            signal(self.pid, libc::SIGCONT);
        }
    }
}

/// The first tick scheduled at or after `ns`.
pub(crate) fn first_tick_after(rec: &Recording, ns: u64) -> usize {
    rec.frames.iter().position(|f| f.timing.scheduled_ns >= ns).expect("a tick after the instant")
}

/// `--fault 2:KIND@100` in lockstep for `duration` s (with more launch arguments `extra`): the
/// recording, the summary and the output.
pub(crate) fn faulty_run(kind: &str, duration: &str, extra: &[&str]) -> (Recording, serde_json::Value, Finished) {
    let _cpu = shared_cpu();
    let domain = unique_domain(&format!("fault{kind}"));
    let tmp = tempfile::tempdir().unwrap();
    let fault = format!("2:{kind}@100");
    let mut args = vec!["--mode", "lockstep", "--duration", duration, "--fault", &fault, "--quiet", "--no-plots"];
    args.extend(extra);
    args.extend(["--out", tmp.path().to_str().unwrap()]);
    let f = launch(&args, &domain, WATCHDOG);
    // Robot 2 is not driven at the end: the run says so and exits 1 (its folder is complete).
    assert_eq!(f.status.code(), Some(1), "{}", tail(&f.stderr, 20));
    assert!(f.stderr.contains("robot 2 was not driven by its controller over the run's last second"), "{}", f.stderr);
    assert_domain_clean(&domain);
    (recording(tmp.path()), summary(tmp.path()), f)
}

/// The launcher's kills of agent 2 as faulty (its commands refused 40 ticks in a row: the
/// default hang timeout, 2 s, at 20 Hz), with their ticks.
pub(crate) fn refusals(rec: &Recording) -> Vec<(u64, u64)> {
    events(rec)
        .into_iter()
        .filter_map(|(t, e)| match e {
            Event::AgentRefused { robot: 2, refused, .. } => Some((t, refused)),
            _ => None,
        })
        .collect()
}

/// What `--fault 2:…@100` must do: every pose finite, robot 2 held at 100 and 101 and stopped from
/// 102 on, robots 1 and 3 fresh at every tick.
pub(crate) fn assert_robot_2_refused_from_100(rec: &Recording) {
    assert_complete(rec);
    for f in &rec.frames {
        assert!(
            f.robots.iter().all(|r| r.pose.x_m.is_finite() && r.pose.y_m.is_finite() && r.pose.theta_rad.is_finite())
        );
    }
    let s2 = sources(rec, 2);
    assert!(s2[..100].iter().all(|s| *s == CommandSource::Fresh));
    let wheels = |k: usize| rec.frames[k].robots[1].applied;
    assert_eq!((wheels(100), wheels(101)), (wheels(99), wheels(99)), "held at 100 and 101");
    assert_ne!(wheels(99), messages::WheelSpeeds::ZERO);
    assert!((102..rec.frames.len()).all(|k| wheels(k) == messages::WheelSpeeds::ZERO), "stopped from 102");
    for r in [1, 3] {
        assert!(sources(rec, r).iter().all(|s| *s == CommandSource::Fresh), "robot {r}");
    }
}

#[test]
fn fault_impostor_is_refused_and_the_others_drive_on() {
    let (rec, s, f) = faulty_run("impostor", "10", &[]);
    assert_robot_2_refused_from_100(&rec);
    assert!(!sources(&rec, 2)[100..].contains(&CommandSource::Fresh));
    assert!(
        f.stderr.contains("plant: tick 100: rejected robot 2's command: it is stamped with robot 3's id"),
        "{}",
        f.stderr
    );
    // A rejected command is an answer: its agent is not hung. But 40 refused in a row (ticks
    // 100 to 139) make it faulty: killed at the start of tick 140, and restarted by the policy.
    assert_eq!(s["hangs"], serde_json::json!([0, 0, 0]));
    let r = refusals(&rec);
    assert_eq!(r.first(), Some(&(140, 40)), "{r:?}");
    assert!(s["restarts"][1].as_u64().unwrap() >= 1 && s["refusals"][1].as_u64().unwrap() >= 1, "{s}");
    assert_eq!(s["not_driven_at_end"], serde_json::json!([2]), "{s}");
}

#[test]
fn fault_nan_is_refused_and_a_restarted_agent_keeps_its_fault() {
    let (rec, s, f) = faulty_run("nan", "10", &["--restart-backoff", "0"]);
    assert_robot_2_refused_from_100(&rec);
    let s2 = sources(&rec, 2);
    assert!(
        f.stderr.contains("plant: tick 100: rejected robot 2's command: wheel speeds (NaN, NaN) m/s are not finite"),
        "{}",
        f.stderr
    );
    // Killed as faulty after 40 refusals; the agent started again runs with the same fault and is
    // refused again from its first command (lockstep: the launcher waits for it to be up).
    let r = refusals(&rec);
    assert_eq!(r.first(), Some(&(140, 40)), "{r:?}");
    let ev = events(&rec);
    let restart = ev.iter().find(|(_, e)| matches!(e, Event::AgentRestarted { robot: 2, .. })).expect("restarted").0;
    let again = s2[restart as usize..].iter().position(|s| *s == CommandSource::Rejected).expect("refused again");
    assert!(s2[restart as usize + again..].iter().all(|s| *s != CommandSource::Fresh));
    assert!(!s2[100..].contains(&CommandSource::Fresh));
    assert!(s["restarts"][1].as_u64().unwrap() >= 1, "{s}");
    assert_eq!(s["restarts"][0], 0, "{s}");
}

#[test]
fn bad_fault_and_hang_timeout_values_are_refused_naming_them() {
    let _cpu = shared_cpu();
    let cases: &[(&[&str], &[&str])] = &[
        (&["--fault", "4:nan@10"], &["`--fault 4:nan@10`", "robots 1 to 3"]),
        (&["--fault", "2:nan@99999"], &["`--fault 2:nan@99999`", "ticks 0 to 400"]),
        (&["--fault", "2:bogus@10"], &["--fault", "nan or impostor"]),
        (&["--fault", "2@10"], &["--fault", "ID:KIND@TICK"]),
        (&["--fault", "1:nan@5", "--fault", "1:impostor@6"], &["one per robot"]),
        (&["--hang-timeout", "0"], &["`--hang-timeout`", "positive"]),
        (&["--hang-timeout", "-1"], &["`--hang-timeout`", "-1"]),
        (&["--hang-timeout", "nan"], &["`--hang-timeout`", "NaN"]),
        (&["--hang-timeout", "1e300"], &["`--hang-timeout`", "1e300"]),
        (&["--hang-timeout", "two"], &["--hang-timeout", "two"]),
    ];
    for (args, expect) in cases {
        let domain = unique_domain("badflag");
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("run");
        let mut all = vec!["--mode", "lockstep", "--out", out.to_str().unwrap()];
        all.extend(*args);
        let f = launch(&all, &domain, WATCHDOG);
        assert_eq!(f.status.code(), Some(2), "{args:?}: {}", f.stderr);
        for e in *expect {
            assert!(f.stderr.contains(e), "{args:?}: `{e}` not in: {}", f.stderr);
        }
        assert!(!out.exists(), "{args:?}: a run folder was made");
        assert_domain_clean(&domain);
    }
}
