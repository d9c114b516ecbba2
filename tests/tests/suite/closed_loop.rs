//! The closed loop across real processes: one plant, three agents and the launcher over iceoryx2,
//! each test in its own domain (iceoryx2 prefix) and temp folder, under a watchdog, asserting on
//! what the run recorded.

use launch::run_folder::recording::{Recording, read_recording};
use std::path::Path;
use std::time::Duration;
use tests::*;

pub(crate) const WATCHDOG: Duration = Duration::from_secs(120);

pub(crate) fn run_lockstep(domain: &str, dir: &Path, extra: &[&str]) -> Finished {
    let out = dir.to_str().unwrap();
    let mut args = vec!["--mode", "lockstep", "--quiet", "--out", out];
    args.extend_from_slice(extra);
    let f = launch(&args, domain, WATCHDOG);
    assert!(f.status.success(), "launch failed: {:?}\nstdout:\n{}\nstderr:\n{}", f.status, f.stdout, f.stderr);
    f
}

pub(crate) fn recording(dir: &Path) -> Recording {
    read_recording(&dir.join("run.bin")).expect("run.bin reads")
}

pub(crate) fn assert_every_tick_once(rec: &Recording, expected: u64) {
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

#[test]
fn report_on_a_crafted_recording_fails_naming_the_file_and_the_cause() {
    use launch::run_folder::recording::{FORMAT_VERSION, Header, MAGIC, Mode, RecordWriter};
    let tmp = tempfile::tempdir().unwrap();
    let bin = tmp.path().join("run.bin");
    let huge = |out: &mut Vec<u8>| {
        // A bincode varint of 2^62: what a text's or a list's length claims.
        out.push(0xfd);
        out.extend((1u64 << 62).to_le_bytes());
        out.extend([b'x'; 64]);
    };
    // The header's first text (the magic) claims 2^62 bytes: an error, not an aborting allocation.
    let mut bytes = Vec::new();
    huge(&mut bytes);
    std::fs::write(&bin, &bytes).unwrap();
    let r = report(tmp.path());
    assert_eq!(r.status.code(), Some(1), "{}", r.stderr);
    let said =
        format!("{} is not a readable recording (header): a length in it claims more than the 16 MiB", bin.display());
    assert!(r.stderr.contains(&said), "{}", r.stderr);
    // A good header, then a frame whose event's text claims 2^62 bytes.
    let scenario = scenario::Scenario::default_scenario();
    let header = Header {
        magic: MAGIC.into(),
        format_version: FORMAT_VERSION,
        program: "launch".into(),
        program_version: "test".into(),
        duration_s: scenario.duration_s,
        scenario,
        mode: Mode::Lockstep,
        domain: "test".into(),
        started_at: String::new(),
        log_time: launch::run_folder::recording::LogTime::Sim,
    };
    std::fs::remove_file(&bin).unwrap();
    drop(RecordWriter::create(&bin, &header).unwrap());
    let mut frame = vec![0u8]; // tick 0
    frame.extend(0f64.to_le_bytes()); // time_s
    frame.extend([0, 0]); // no robots, no edges
    frame.extend([0; 5]); // timing
    frame.extend([1, 0, 2]); // one event: AgentExited { robot: 2, status: … }
    huge(&mut frame);
    let mut bytes = std::fs::read(&bin).unwrap();
    bytes.extend(frame);
    std::fs::write(&bin, &bytes).unwrap();
    let r = report(tmp.path());
    assert_eq!(r.status.code(), Some(1), "{}", r.stderr);
    assert!(
        r.stderr.contains("is not a readable recording (frame 0): a length in it claims more than"),
        "{}",
        r.stderr
    );
    // Nothing was written from it.
    let names: Vec<_> = std::fs::read_dir(tmp.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names, ["run.bin"]);
    // Well-formed frames whose robot 2 has a wheel speed of +inf at tick 3 (the figures' axes
    // once spun on it for ever): refused at once, naming the tick and the field.
    use launch::run_folder::recording::{FrameRecord, RobotRecord, TickTiming};
    use messages::plant_to_launch::CommandSource;
    std::fs::remove_file(&bin).unwrap();
    let mut w = RecordWriter::create(&bin, &header).unwrap();
    for k in 0..5u64 {
        let mut robot = RobotRecord {
            pose: messages::Pose { x_m: 0.0, y_m: 0.0, theta_rad: 0.0 },
            applied: messages::WheelSpeeds { left_mps: 0.1, right_mps: 0.1 },
            wheels: messages::WheelSpeeds { left_mps: 0.1, right_mps: 0.1 },
            torque_nm: [0.0; 2],
            command: CommandSource::Fresh,
            sensing_latency_ns: 0,
            command_latency_ns: 0,
            commanded: None,
            sensing: Default::default(),
        };
        let mut robots = vec![robot.clone(); 3];
        if k == 3 {
            robot.wheels.right_mps = f64::INFINITY;
            robots[1] = robot;
        }
        let f = FrameRecord {
            tick: k,
            time_s: k as f64 * 0.05,
            robots,
            edges: Vec::new(),
            timing: TickTiming::default(),
            events: Vec::new(),
            logs: Vec::new(),
        };
        w.append(&f).unwrap();
    }
    drop(w);
    let r = report(tmp.path());
    assert_eq!(r.status.code(), Some(1), "{}", r.stderr);
    assert!(r.stderr.contains("tick 3 holds a value that is not finite (robot 2 wheel_right)"), "{}", r.stderr);
    let names: Vec<_> = std::fs::read_dir(tmp.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names, ["run.bin"]);
}

#[test]
fn out_takes_a_new_or_empty_folder_or_an_earlier_run_and_never_writes_through_a_link() {
    let _cpu = shared_cpu();
    let domain = unique_domain("outdir");
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    run_lockstep(&domain, &out, &["--duration", "1"]);
    assert!(out.join("errors.svg").is_file() && out.join("run.mcap").is_file());
    // A link planted where the next run writes poses.csv, and a killed report's temporary file.
    let precious = tmp.path().join("precious");
    std::fs::write(&precious, b"keep").unwrap();
    std::fs::remove_file(out.join("poses.csv")).unwrap();
    std::os::unix::fs::symlink(&precious, out.join("poses.csv")).unwrap();
    std::os::unix::fs::symlink(&precious, out.join(".summary.json.tmp-4194301")).unwrap();
    // Onto the earlier run, without figures or run.mcap: none of the earlier ones stays.
    run_lockstep(&domain, &out, &["--duration", "1", "--no-plots", "--no-mcap"]);
    assert_domain_clean(&domain);
    let mut left: Vec<String> =
        std::fs::read_dir(&out).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    left.sort();
    let expect = ["edges.csv", "errors.csv", "poses.csv", "resources.json", "run.bin", "summary.json"];
    assert_eq!(left, expect);
    assert_eq!(std::fs::read(&precious).unwrap(), b"keep", "written through a link");
    assert!(std::fs::symlink_metadata(out.join("poses.csv")).unwrap().file_type().is_file());
    assert_eq!(summary(&out)["ticks"], 21);
    let refused = |dir: &Path, expect: &str| {
        let f = launch(&["--mode", "lockstep", "--quiet", "--out", dir.to_str().unwrap()], &domain, WATCHDOG);
        assert_eq!(f.status.code(), Some(2), "{}: {}", dir.display(), f.stderr);
        assert!(f.stderr.contains(expect), "{}: `{expect}` not in {}", dir.display(), f.stderr);
    };
    // A folder that holds something else is no run folder: refused, and left as it was.
    let other = tmp.path().join("other");
    std::fs::create_dir(&other).unwrap();
    std::fs::write(other.join("notes.txt"), b"mine").unwrap();
    refused(&other, "holds files but no run (`notes.txt` among them)");
    let names: Vec<_> = std::fs::read_dir(&other).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names, ["notes.txt"]);
    // A linked run.bin is no run: the run it points to is not written through.
    let linked = tmp.path().join("linked");
    std::fs::create_dir(&linked).unwrap();
    std::os::unix::fs::symlink(out.join("run.bin"), linked.join("run.bin")).unwrap();
    let before = std::fs::read(out.join("run.bin")).unwrap();
    refused(&linked, "holds files but no run (`run.bin` among them)");
    assert_eq!(std::fs::read(out.join("run.bin")).unwrap(), before);
    // A file is no folder.
    refused(&precious, "it exists and is not a folder");
    assert_eq!(std::fs::read(&precious).unwrap(), b"keep");
    // `launch report` reads no linked run.bin either.
    let r = report(&linked);
    assert_eq!(r.status.code(), Some(1), "{}", r.stderr);
    assert!(r.stderr.contains("symbolic link"), "{}", r.stderr);
    assert_domain_clean(&domain);
}

#[test]
fn report_removes_what_a_killed_report_left_and_waits_for_no_other_writer() {
    let _cpu = shared_cpu();
    let domain = unique_domain("stale");
    let tmp = tempfile::tempdir().unwrap();
    run_lockstep(&domain, tmp.path(), &["--duration", "1", "--no-plots", "--no-mcap"]);
    assert_domain_clean(&domain);
    // What a report killed while it wrote leaves: hidden temporary files of the run's files.
    for stale in [".poses.csv.tmp-4194301", ".errors.png.tmp-4194302.png", ".summary.json.tmp-1"] {
        std::fs::write(tmp.path().join(stale), b"half").unwrap();
    }
    std::fs::write(tmp.path().join(".notes.tmp-1"), b"not ours").unwrap();
    let r = report(tmp.path());
    assert!(r.status.success(), "{}", r.stderr);
    let hidden: Vec<String> = std::fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert_eq!(hidden, [".notes.tmp-1"]);
    // A folder another process writes (here: holds the lock of) is not written.
    let held = launch::run_folder::folder::lock(tmp.path()).unwrap();
    let r = report(tmp.path());
    assert_eq!(r.status.code(), Some(1), "{}", r.stderr);
    let said = format!("is being written by another run or report (pid {})", std::process::id());
    assert!(r.stderr.contains(&said), "{}", r.stderr);
    drop(held);
}

#[test]
fn a_scenario_name_makes_one_safe_folder_and_prints_escaped() {
    let _cpu = shared_cpu();
    let domain = unique_domain("name");
    let tmp = tempfile::tempdir().unwrap();
    let base =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/default.toml")).unwrap();
    let body = base.lines().filter(|l| !l.starts_with("name")).collect::<Vec<_>>().join("\n");
    let scenario = tmp.path().join("hostile.toml");
    std::fs::write(&scenario, format!("name = \"../../escape\\u001b[2J/a/b\\u0000\"\n{body}\n")).unwrap();
    let work = tmp.path().join("work");
    std::fs::create_dir(&work).unwrap();
    let mut cmd = std::process::Command::new(bin("launch"));
    cmd.current_dir(&work).args(["--mode", "lockstep", "--duration", "1", "--no-plots", "--no-mcap", "--scenario"]);
    cmd.arg(&scenario).arg("--domain").arg(&domain);
    let f = Watched::spawn(cmd, "launch with a hostile name").wait(WATCHDOG);
    assert!(f.status.success(), "{}", f.stderr);
    assert_domain_clean(&domain);
    // One folder, inside runs/, of the safe characters only.
    let names = |d: &Path| -> Vec<String> {
        std::fs::read_dir(d).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect()
    };
    let mut top = names(tmp.path());
    top.sort();
    assert_eq!(top, ["hostile.toml", "work"], "written outside the working folder");
    assert_eq!(names(&work), ["runs"]);
    let runs = names(&work.join("runs"));
    assert_eq!(runs.len(), 1, "{runs:?}");
    let folder = &runs[0];
    assert!(folder.starts_with("_._.._escape__2J_a_b_-"), "{folder}");
    assert!(folder.bytes().all(|b| b.is_ascii_alphanumeric() || b"._-".contains(&b)), "{folder}");
    assert!(work.join("runs").join(folder).join("run.bin").is_file());
    // The name reaches the terminal with its control characters escaped, and summary.json whole.
    assert!(!f.stdout.contains('\u{1b}') && !f.stdout.contains('\0'), "{:?}", f.stdout);
    assert!(f.stdout.contains("run ../../escape\\u{1b}[2J/a/b\\u{0}: lockstep mode"), "{}", f.stdout);
    assert_eq!(summary(&work.join("runs").join(folder))["scenario"], "../../escape\u{1b}[2J/a/b\u{0}");
}
