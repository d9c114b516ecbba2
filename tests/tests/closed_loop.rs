//! The closed loop across real processes: one plant, three agents and the launcher over iceoryx2,
//! each test in its own domain (iceoryx2 prefix) and temp folder, under a watchdog, asserting on
//! what the run recorded.
// Tests: a failed unwrap is a failed test, with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use launch::run_folder::recording::{Recording, read_recording};
use std::path::Path;
use std::time::Duration;
use tests::*;

const WATCHDOG: Duration = Duration::from_secs(120);

fn run_lockstep(domain: &str, dir: &Path, extra: &[&str]) -> Finished {
    let out = dir.to_str().unwrap();
    let mut args = vec!["--mode", "lockstep", "--quiet", "--out", out];
    args.extend_from_slice(extra);
    let f = launch(&args, domain, WATCHDOG);
    assert!(f.status.success(), "launch failed: {:?}\nstdout:\n{}\nstderr:\n{}", f.status, f.stdout, f.stderr);
    f
}

fn recording(dir: &Path) -> Recording {
    read_recording(&dir.join("run.bin")).expect("run.bin reads")
}

fn assert_every_tick_once(rec: &Recording, expected: u64) {
    assert!(!rec.truncated);
    assert_eq!(rec.frames.len() as u64, expected, "frames recorded");
    for (k, f) in rec.frames.iter().enumerate() {
        assert_eq!(f.tick, k as u64, "frame {k} holds tick {}", f.tick);
        assert_eq!(f.robots.len(), 3);
        assert_eq!(f.edges.len(), 3);
    }
}

#[test]
fn default_run_settles_and_reaches_the_desired_velocity() {
    let _cpu = shared_cpu();
    let domain = unique_domain("default");
    let tmp = tempfile::tempdir().unwrap();
    let f = run_lockstep(&domain, tmp.path(), &[]);
    assert_domain_clean(&domain);
    assert!(f.stdout.contains("settled: yes"), "{}", f.stdout);

    let rec = recording(tmp.path());
    assert_every_tick_once(&rec, 401);
    let first = &rec.frames[0];
    assert!((3.5..4.5).contains(&first.max_abs_error_m()), "initial max error {}", first.max_abs_error_m());
    // Wheel speeds start saturated at v_m and settle at |v*| = 0.5 m/s.
    let w0 = first.robots.iter().map(|r| r.applied.max_abs_mps()).fold(0.0, f64::max);
    assert!((w0 - 0.7).abs() < 1e-12, "first wheel speed {w0}");
    let last = rec.frames.last().unwrap();
    for r in &last.robots {
        assert!((r.applied.left_mps - 0.5).abs() < 5e-3 && (r.applied.right_mps - 0.5).abs() < 5e-3, "{:?}", r.applied);
    }
    // Every robot moves with v* = [0.25, 0.25·√3] at the end (heading and speed, not just speed).
    let prev = &rec.frames[rec.frames.len() - 2];
    let dt = 0.05;
    for (a, b) in prev.robots.iter().zip(&last.robots) {
        let v = ((b.pose.x_m - a.pose.x_m) / dt, (b.pose.y_m - a.pose.y_m) / dt);
        assert!((v.0 - 0.25).abs() < 2e-3 && (v.1 - 0.25 * 3f64.sqrt()).abs() < 2e-3, "velocity {v:?}");
    }

    let s = summary(tmp.path());
    assert_eq!(s["ticks"], 401);
    assert_eq!(s["mode"], "lockstep");
    assert_eq!(s["settled"], true);
    let t = s["settling_time_s"].as_f64().unwrap();
    assert!((5.0..10.0).contains(&t), "settling time {t}");
    assert!(s["final_max_error_m"].as_f64().unwrap() < 1e-3);
    assert!((s["final_speed_mps"].as_f64().unwrap() - 0.5).abs() < 1e-3);
    assert_eq!(s["max_wheel_speed_mps"].as_f64().unwrap(), 0.7);
    assert_eq!(s["late_commands"], 0);

    // The CSVs hold one row per robot (edge) per tick.
    let poses = std::fs::read_to_string(tmp.path().join("poses.csv")).unwrap();
    let mut lines = poses.lines();
    assert_eq!(
        lines.next(),
        Some("tick,time_s,robot,x,y,theta,v_left,v_right,command,wheel_left,wheel_right,torque_left,torque_right")
    );
    assert_eq!(lines.count(), 3 * 401);
    let errors = std::fs::read_to_string(tmp.path().join("errors.csv")).unwrap();
    let mut lines = errors.lines();
    assert_eq!(lines.next(), Some("tick,time_s,i,j,distance,error"));
    assert_eq!(lines.count(), 3 * 401);
}

#[test]
fn realtime_and_lockstep_give_the_same_trajectory() {
    let _cpu = exclusive();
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
    // Realtime ticks start on their schedule: tick 60 no earlier than 3 s after tick 0.
    let span = a.frames[60].timing.tick_sent_ns - a.frames[0].timing.tick_sent_ns;
    assert!(span >= 2_999_000_000, "60 realtime ticks took {span} ns");
    let poses = |d: &Path| std::fs::read_to_string(d.join("poses.csv")).unwrap();
    assert_eq!(poses(t1.path()), poses(t2.path()));
}

#[test]
fn report_rebuilds_identical_files() {
    let _cpu = shared_cpu();
    let domain = unique_domain("report");
    let tmp = tempfile::tempdir().unwrap();
    run_lockstep(&domain, tmp.path(), &["--duration", "5"]);
    assert_domain_clean(&domain);
    let names = ["poses.csv", "errors.csv", "summary.json"];
    let before: Vec<Vec<u8>> = names.iter().map(|n| std::fs::read(tmp.path().join(n)).unwrap()).collect();
    for n in names {
        std::fs::remove_file(tmp.path().join(n)).unwrap();
    }
    let r = report(tmp.path());
    assert!(r.status.success(), "{}", r.stderr);
    for (n, b) in names.iter().zip(&before) {
        assert_eq!(&std::fs::read(tmp.path().join(n)).unwrap(), b, "{n} differs after report");
    }
}

#[test]
fn a_truncated_recording_still_reports_its_prefix() {
    let _cpu = shared_cpu();
    let domain = unique_domain("trunc");
    let tmp = tempfile::tempdir().unwrap();
    run_lockstep(&domain, tmp.path(), &["--duration", "2"]);
    assert_domain_clean(&domain);
    let bin = tmp.path().join("run.bin");
    let full = std::fs::read(&bin).unwrap();
    // Cut inside a frame, as a killed launcher would leave it.
    std::fs::write(&bin, &full[..full.len() * 2 / 3]).unwrap();
    let rec = recording(tmp.path());
    assert!(rec.truncated);
    assert!(rec.frames.len() > 5 && rec.frames.len() < 41, "{} frames", rec.frames.len());
    let r = report(tmp.path());
    assert!(r.status.success(), "{}", r.stderr);
    assert!(r.stdout.contains("ends inside a frame"), "{}", r.stdout);
    let s = summary(tmp.path());
    assert_eq!(s["ticks"], rec.frames.len() as u64);
    assert_eq!(s["complete"], false);
}

#[test]
fn invalid_scenarios_are_refused_before_any_process_starts() {
    let fixtures = bad_fixtures();
    assert!(fixtures.len() >= 20);
    for (path, expect) in fixtures {
        let domain = unique_domain("bad");
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("run");
        let f = launch(
            &["--scenario", path.to_str().unwrap(), "--mode", "lockstep", "--out", out.to_str().unwrap()],
            &domain,
            Duration::from_secs(30),
        );
        assert_eq!(f.status.code(), Some(2), "{}: {:?} {}", path.display(), f.status, f.stderr);
        for e in &expect {
            assert!(f.stderr.contains(e.as_str()), "{}: stderr `{}` lacks `{e}`", path.display(), f.stderr);
        }
        assert!(!out.exists(), "{}: a run folder was created", path.display());
        assert_domain_clean(&domain);
    }
}

#[test]
fn bad_command_line_values_are_refused() {
    let domain = unique_domain("badcli");
    let f = launch(&["--duration", "-3", "--mode", "lockstep"], &domain, Duration::from_secs(30));
    assert_eq!(f.status.code(), Some(2), "{}", f.stderr);
    assert!(f.stderr.contains("`--duration`") && f.stderr.contains("-3"), "{}", f.stderr);
    let f = launch(&["--kill", "4@10", "--mode", "lockstep"], &domain, Duration::from_secs(30));
    assert_eq!(f.status.code(), Some(2), "{}", f.stderr);
    assert!(f.stderr.contains("`--kill 4@10`") && f.stderr.contains("robots 1 to 3"), "{}", f.stderr);
    let f = launch(&["--kill", "2@9999", "--mode", "lockstep"], &domain, Duration::from_secs(30));
    assert_eq!(f.status.code(), Some(2), "{}", f.stderr);
    assert!(f.stderr.contains("ticks 0 to 400"), "{}", f.stderr);
    // An override names its flag, not the scenario's key it overrides.
    let cases: &[(&[&str], &[&str])] = &[
        (&["--restart-backoff", "-1"], &["`--restart-backoff`", "-1"]),
        (&["--restart-backoff", "nan"], &["`--restart-backoff`", "NaN"]),
        (&["--max-restarts", "4000000000"], &["`--max-restarts`", "4000000000"]),
        // Shorter than two ticks: every agent would be killed as hung at tick 0.
        (&["--hang-timeout", "1e-300"], &["`--hang-timeout` = 1e-300 s", "shorter than two ticks"]),
        (&["--kill", "2@10", "--kill", "2@10"], &["`--kill 2@10`: given twice"]),
        // Files that are no scenario are not read: a device would grow to gigabytes, a FIFO block.
        (&["--scenario", "/dev/zero"], &["/dev/zero is not a regular file (it is a character device)"]),
        (&["--scenario", "/"], &["is not a regular file (it is a directory)"]),
    ];
    for (args, expect) in cases {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("run");
        let mut all = vec!["--mode", "lockstep", "--out", out.to_str().unwrap()];
        all.extend(*args);
        let f = launch(&all, &domain, Duration::from_secs(30));
        assert_eq!(f.status.code(), Some(2), "{args:?}: {}", f.stderr);
        for e in *expect {
            assert!(f.stderr.contains(e), "{args:?}: `{e}` not in: {}", f.stderr);
        }
        assert!(!out.exists(), "{args:?}: a run folder was made");
    }
    assert_domain_clean(&domain);
    let f = launch(&["--mode", "lockstep"], "no/slashes", Duration::from_secs(30));
    assert_eq!(f.status.code(), Some(2), "{}", f.stderr);
    assert!(f.stderr.contains("domain `no/slashes`"), "{}", f.stderr);
}

#[test]
fn six_and_ten_robot_shapes_settle() {
    let _cpu = shared_cpu();
    for (file, n, edges) in [("hexagon-6.toml", 6, 9), ("triangle-10.toml", 10, 17)] {
        let domain = unique_domain("shape");
        let tmp = tempfile::tempdir().unwrap();
        let scenario = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios").join(file);
        let f = run_lockstep(&domain, tmp.path(), &["--scenario", scenario.to_str().unwrap(), "--no-plots"]);
        assert_domain_clean(&domain);
        assert!(f.stdout.contains("settled: yes"), "{file}: {}", f.stdout);
        let rec = recording(tmp.path());
        assert!(rec.frames.iter().all(|fr| fr.robots.len() == n && fr.edges.len() == edges));
        let s = summary(tmp.path());
        assert_eq!(s["settled"], true);
        let err = s["shape_error_m"].as_f64().expect("a shape error");
        assert!(err < 0.05, "{file}: shape error {err}");
        assert_eq!(s["late_commands"], 0);
        // The derived edge set: minimally rigid (2n − 3 edges), written down in the run folder.
        let csv = std::fs::read_to_string(tmp.path().join("edges.csv")).unwrap();
        let mut lines = csv.lines();
        assert_eq!(lines.next(), Some("i,j,distance,source"));
        let rows: Vec<_> = lines.collect();
        assert_eq!(rows.len(), 2 * n - 3);
        assert!(rows.iter().all(|r| r.ends_with(",shape")));
    }
}
