//! Replay and resimulation across real processes: `launch replay` feeds a recorded robot's
//! sensing to our agent, a departing one and a Python one; `launch resim` reruns a lockstep
//! recording unchanged (byte for byte) and changed (its comparison). All lockstep.

use std::path::Path;
use std::time::Duration;
use tests::*;

const WATCHDOG: Duration = Duration::from_secs(120);

/// A lockstep run of the paper's scenario with a noisy, late and dropping sensor, 4 s.
fn noisy_run(dir: &Path, domain: &str) {
    let scenario = dir.join("noisy.toml");
    let base = std::fs::read_to_string(repo_root().join("scenarios/default.toml")).unwrap();
    let text = format!("{base}\n[sensing]\nnoise_std_m = 0.02\ndelay_ticks = 2\ndropout = 0.1\nseed = 11\n");
    std::fs::write(&scenario, text).unwrap();
    let out = dir.join("run");
    let args = [
        "--scenario",
        scenario.to_str().unwrap(),
        "--mode",
        "lockstep",
        "--duration",
        "4",
        "--quiet",
        "--no-plots",
        "--no-mcap",
        "--out",
        out.to_str().unwrap(),
    ];
    let f = launch(&args, domain, WATCHDOG);
    assert!(f.status.success(), "the recorded run failed: {}", tail(&f.stderr, 20));
}

/// `replay.csv`'s rows: (tick, difference or None).
fn rows(csv: &Path) -> Vec<(u64, Option<f64>)> {
    let text = std::fs::read_to_string(csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("tick,recorded_left,recorded_right,replayed_left,replayed_right,difference"));
    lines
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            assert_eq!(cells.len(), 6, "{l}");
            (cells[0].parse().unwrap(), cells[5].parse().ok())
        })
        .collect()
}

#[test]
fn replay_of_our_agent_on_its_noisy_delayed_run_is_bit_for_bit_and_a_departing_one_is_named() {
    let _cpu = shared_cpu();
    let tmp = tempfile::tempdir().unwrap();
    let domain = unique_domain("replay");
    noisy_run(tmp.path(), &domain);
    let run = tmp.path().join("run");
    let same = launch(&["replay", run.to_str().unwrap(), "--agent", "2"], &domain, WATCHDOG);
    assert_eq!(same.status.code(), Some(0), "{}\n{}", same.stdout, tail(&same.stderr, 20));
    assert!(same.stdout.contains("equal within 0 m/s"), "{}", same.stdout);
    let r = rows(&run.join("replay.csv"));
    assert_eq!(r.len(), 81, "one row per recorded tick");
    assert!(r.iter().enumerate().all(|(k, (t, d))| *t == k as u64 && *d == Some(0.0)), "{r:?}");
    assert_domain_clean(&domain);

    // A controller that departs from the law at tick 30 (our agent with NaN wheel speeds from
    // then on): exit 3, the tick named, and the rows before it equal.
    let agent = bin("agent");
    let departing = format!("2={} --fault nan --fault-from 30", agent.display());
    let csv = tmp.path().join("departing.csv");
    let args = ["replay", run.to_str().unwrap(), "--agent", &departing, "--out", csv.to_str().unwrap()];
    let differs = launch(&args, &domain, WATCHDOG);
    assert_eq!(differs.status.code(), Some(3), "{}\n{}", differs.stdout, tail(&differs.stderr, 20));
    assert!(differs.stdout.contains("first difference over 0 m/s: tick 30"), "{}", differs.stdout);
    let r = rows(&csv);
    assert!(r[..30].iter().all(|(_, d)| *d == Some(0.0)) && r[30].1 == Some(f64::INFINITY), "{r:?}");
    assert_domain_clean(&domain);
}

#[test]
fn replay_of_the_python_agent_matches_and_bad_input_is_refused_naming_it() {
    let python = venv_python();
    let _cpu = shared_cpu();
    let tmp = tempfile::tempdir().unwrap();
    let domain = unique_domain("replayPy");
    noisy_run(tmp.path(), &domain);
    let run = tmp.path().join("run");
    let agent = format!("3={} {}", python.display(), repo_root().join("examples/python/paper_agent.py").display());
    let py = launch(&["replay", run.to_str().unwrap(), "--agent", &agent], &domain, WATCHDOG);
    assert_eq!(py.status.code(), Some(0), "{}\n{}", py.stdout, tail(&py.stderr, 20));
    assert!(rows(&run.join("replay.csv")).iter().all(|(_, d)| *d == Some(0.0)));
    assert_domain_clean(&domain);
    for (agent, named) in
        [("7", "the run has robots 1 to 3"), ("2=/nonexistent/prog", "/nonexistent/prog"), ("x", "is not ID")]
    {
        let f = launch(&["replay", run.to_str().unwrap(), "--agent", agent], &domain, WATCHDOG);
        assert_eq!(f.status.code(), Some(2), "--agent {agent}: {}", f.stderr);
        assert!(f.stderr.contains(named), "--agent {agent}: {}", f.stderr);
    }
    let f = launch(&["replay", run.to_str().unwrap(), "--agent", "2", "--tolerance", "-1"], &domain, WATCHDOG);
    assert_eq!(f.status.code(), Some(2), "{}", f.stderr);
    assert!(f.stderr.contains("--tolerance"), "{}", f.stderr);
    assert_domain_clean(&domain);
}

#[test]
fn resim_of_a_lockstep_run_is_byte_for_byte_and_a_changed_one_writes_its_comparison() {
    let _cpu = shared_cpu();
    let tmp = tempfile::tempdir().unwrap();
    let domain = unique_domain("resim");
    noisy_run(tmp.path(), &domain);
    let run = tmp.path().join("run");
    let again = tmp.path().join("again");
    let mut args = vec!["resim", run.to_str().unwrap(), "--out", again.to_str().unwrap(), "--no-plots", "--no-mcap"];
    let f = launch(&args, &domain, WATCHDOG);
    assert!(f.status.success(), "{}", tail(&f.stderr, 20));
    let (a, b) = (std::fs::read(run.join("poses.csv")).unwrap(), std::fs::read(again.join("poses.csv")).unwrap());
    assert!(a == b, "the unchanged resimulation's poses.csv differs from the recording's");
    assert!(!again.join("resim.json").exists(), "nothing changed, nothing to compare");

    // Robot 2 driven by a controller that fails from tick 40 (NaN wheel speeds, refused: the robot
    // is held, then stopped), with a noisier sensor: the comparison says where they part.
    let changed = tmp.path().join("changed");
    args = vec!["resim", run.to_str().unwrap(), "--out", changed.to_str().unwrap(), "--no-plots", "--no-mcap"];
    let agent = format!("2={} --fault nan --fault-from 40", bin("agent").display());
    args.extend(["--agent", &agent, "--set", "sensing.noise_std_m=0.03"]);
    let f = launch(&args, &domain, WATCHDOG);
    assert!(f.status.success(), "{}", tail(&f.stderr, 20));
    let c: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(changed.join("resim.json")).unwrap()).unwrap();
    assert_eq!(c["ticks"], 81, "{c}");
    let robots = c["robots"].as_array().unwrap();
    assert_eq!(robots.len(), 3, "{c}");
    assert!(robots.iter().all(|r| r["max_deviation_m"].as_f64().is_some_and(|d| d >= 0.0)), "{c}");
    let first = robots[1]["first_tick_over_1mm"].as_u64();
    assert!(robots[1]["max_deviation_m"].as_f64().unwrap() > 1e-3 && first.is_some_and(|t| t <= 80), "{c}");
    assert!(c["original_settling_time_s"].is_number() || c["original_settling_time_s"].is_null(), "{c}");
    assert!(f.stdout.contains("robot 2: largest deviation"), "{}", f.stdout);

    // A key the scenario does not have is bad input, named, and no folder is made.
    let bad = tmp.path().join("bad");
    let f =
        launch(&["resim", run.to_str().unwrap(), "--out", bad.to_str().unwrap(), "--set", "gian=2"], &domain, WATCHDOG);
    assert_eq!(f.status.code(), Some(2), "{}", f.stderr);
    assert!(f.stderr.contains("gian"), "{}", f.stderr);
    assert!(!bad.join("run.bin").exists());
    assert_domain_clean(&domain);
}
