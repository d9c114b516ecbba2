//! Controllers of the user's own, run and supervised like ours: Python agents (`--agent
//! ID=PROGRAM`) give the all-Rust trajectories, are restarted when killed or when they raise, are
//! refused by the plant when they answer NaN, and counted late when slow; the Rust example
//! (`examples/rust-agent`) drives the default scenario and the hexagon without two bodies meeting.

use std::path::{Path, PathBuf};
use std::time::Duration;
use tests::*;

const WATCHDOG: Duration = Duration::from_secs(180);

fn ok(f: &Finished) {
    assert!(f.status.success(), "launch failed: {:?}\nstdout:\n{}\nstderr:\n{}", f.status, f.stdout, f.stderr);
}

fn paper_agent() -> String {
    let py = venv_python();
    format!("{} {}", py.display(), repo_root().join("examples/python/paper_agent.py").display())
}

/// A Python agent whose `control` is `body` (a function body of `s`), written into `dir`.
fn python_agent(dir: &Path, name: &str, body: &str) -> String {
    let path = dir.join(name);
    let code = format!(
        "import math, time\nimport formation\n\ndef control(s):\n{}\n\nformation.run_agent(control)\n",
        body.lines().map(|l| format!("    {l}")).collect::<Vec<_>>().join("\n")
    );
    std::fs::write(&path, code).unwrap();
    format!("{} {}", venv_python().display(), path.display())
}

/// x, y, theta of every (tick, robot) row of poses.csv.
fn positions(dir: &Path) -> Vec<[f64; 3]> {
    let text = std::fs::read_to_string(dir.join("poses.csv")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            [c[3].parse().unwrap(), c[4].parse().unwrap(), c[5].parse().unwrap()]
        })
        .collect()
}

fn run(args: &[&str], tag: &str) -> (tempfile::TempDir, Finished) {
    let domain = unique_domain(tag);
    let tmp = tempfile::tempdir().unwrap();
    let mut all = vec!["--quiet", "--no-plots", "--no-mcap", "--out", tmp.path().to_str().unwrap()];
    all.extend_from_slice(args);
    let f = launch(&all, &domain, WATCHDOG);
    assert_domain_clean(&domain);
    (tmp, f)
}

#[test]
fn python_agents_drive_the_robots_as_the_rust_ones_to_1e9_m() {
    let _cpu = shared_cpu();
    let (rust, f) = run(&["--mode", "lockstep"], "pyref");
    ok(&f);
    let reference = positions(rust.path());
    let p = paper_agent();
    let two = format!("2={p}");
    let all: Vec<String> = (1..=3).map(|i| format!("--agent={i}={p}")).collect();
    for (tag, extra) in [("py2", vec!["--agent", two.as_str()]), ("py123", all.iter().map(String::as_str).collect())] {
        let mut args = vec!["--mode", "lockstep"];
        args.extend(extra);
        let (dir, f) = run(&args, tag);
        ok(&f);
        let got = positions(dir.path());
        assert_eq!(got.len(), reference.len(), "{tag}: rows");
        let worst =
            got.iter().zip(&reference).flat_map(|(a, b)| (0..2).map(move |k| (a[k] - b[k]).abs())).fold(0.0, f64::max);
        assert!(worst <= 1e-9, "{tag}: a position differs by {worst} m");
        let s = summary(dir.path());
        assert!(s["agents"][1].as_str().unwrap().ends_with("paper_agent.py"), "{tag}: {}", s["agents"]);
    }
}

#[test]
fn a_python_agent_killed_or_raising_is_restarted_and_a_nan_one_is_refused() {
    let _cpu = shared_cpu();
    let tmp = tempfile::tempdir().unwrap();
    // Killed with -9 at tick 20: restarted once.
    let two = format!("2={}", paper_agent());
    let (dir, f) = run(
        &["--mode", "lockstep", "--duration", "5", "--kill", "2@20", "--restart-backoff", "0", "--agent", &two],
        "pykill",
    );
    ok(&f);
    let s = summary(dir.path());
    assert_eq!(s["restarts"][1], 1, "{s}");
    // Raising from its fifth sample on: it exits non-zero and is restarted (realtime, so that the
    // exit falls inside the run; a restarted one may raise again before the end).
    let raising = python_agent(
        tmp.path(),
        "raising.py",
        "global seen\ntry:\n    seen += 1\nexcept NameError:\n    seen = 1\nif seen > 5:\n    raise ZeroDivisionError('by design')\nreturn (0.0, 0.0)",
    );
    let arg = format!("2={raising}");
    let (dir, f) =
        run(&["--duration", "4", "--max-restarts", "2", "--restart-backoff", "0", "--agent", &arg], "pyraise");
    let s = summary(dir.path());
    assert!(s["restarts"][1].as_u64().unwrap() >= 1, "{s}\n{}", f.stderr);
    assert!(s["agent_exits"][1].as_u64().unwrap() >= 1, "{s}");
    assert!(f.stderr.contains("ZeroDivisionError: by design"), "the log names the exception:\n{}", f.stderr);
    // NaN wheel speeds: refused by the plant, every tick.
    let nan = python_agent(tmp.path(), "nan.py", "return (math.nan, math.nan)");
    let arg = format!("2={nan}");
    let (dir, f) = run(&["--mode", "lockstep", "--duration", "1", "--agent", &arg], "pynan");
    // Its robot was not driven: exit 1, said.
    assert_eq!(f.status.code(), Some(1), "{}", f.stderr);
    assert!(f.stderr.contains("robot 2 was not driven by its controller"), "{}", f.stderr);
    let s = summary(dir.path());
    assert_eq!(s["rejected_commands_per_robot"][1], 21, "{s}");
    assert_eq!(s["rejected_commands_per_robot"][0], 0, "{s}");
}

#[test]
fn a_slow_python_agent_is_counted_late_held_then_stopped() {
    let _cpu = shared_cpu();
    let tmp = tempfile::tempdir().unwrap();
    let slow = python_agent(tmp.path(), "slow.py", "time.sleep(0.08)\nreturn (0.1, 0.1)");
    let arg = format!("2={slow}");
    let (dir, f) = run(&["--duration", "3", "--agent", &arg], "pyslow");
    // Never in time: not driven over the last second, exit 1.
    assert_eq!(f.status.code(), Some(1), "{}", f.stderr);
    assert_eq!(summary(dir.path())["not_driven_at_end"], serde_json::json!([2]));
    let s = summary(dir.path());
    // 80 ms per answer at 20 Hz: every answer misses its tick's deadline.
    assert!(s["held_ticks_per_robot"][1].as_u64().unwrap() >= 2, "{s}");
    assert!(s["stopped_ticks_per_robot"][1].as_u64().unwrap() >= 20, "{s}");
}

#[test]
fn our_fault_flag_is_refused_for_a_program_of_the_users() {
    let two = format!("2={}", paper_agent());
    let (_dir, f) = run(&["--mode", "lockstep", "--agent", &two, "--fault", "2:nan@5"], "pyfault");
    assert_eq!(f.status.code(), Some(2), "{}", f.stderr);
    assert!(f.stderr.contains("robot 2 is driven by its own program"), "{}", f.stderr);
}

fn rust_agent() -> PathBuf {
    bin_dir().join("rust-agent")
}

/// The smallest distance between two robots' axle mid-points over the run, m.
fn closest_approach(dir: &Path, robots: usize) -> f64 {
    let p = positions(dir);
    p.chunks(robots)
        .flat_map(|tick| {
            (0..robots).flat_map(move |a| {
                ((a + 1)..robots).map(move |b| (tick[a][0] - tick[b][0]).hypot(tick[a][1] - tick[b][1]))
            })
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn the_rust_example_keeps_bodies_apart_and_reaches_the_formation() {
    let _cpu = shared_cpu();
    assert!(rust_agent().is_file(), "cargo test builds examples/rust-agent");
    let r = rust_agent().display().to_string();
    for (scenario, n) in [(None, 3), (Some("scenarios/hexagon-6.toml"), 6)] {
        let agents: Vec<String> = (1..=n).map(|i| format!("--agent={i}={r}")).collect();
        let mut args = vec!["--mode", "lockstep"];
        let path = scenario.map(|s| repo_root().join(s).display().to_string());
        if let Some(p) = &path {
            args.extend(["--scenario", p.as_str()]);
        }
        args.extend(agents.iter().map(String::as_str));
        let (dir, f) = run(&args, "rustex");
        ok(&f);
        let s = summary(dir.path());
        assert_eq!(s["settled"], true, "{s}");
        // A Pioneer P3-DX body is about 0.45 m long: two axle mid-points closer than that overlap.
        let closest = closest_approach(dir.path(), n);
        assert!(closest > 0.45, "{scenario:?}: two bodies came within {closest} m");
        assert!(s["agents"][0].as_str().unwrap().ends_with("rust-agent"), "{}", s["agents"]);
    }
}

#[test]
fn a_program_that_cannot_be_started_is_refused_before_anything_starts() {
    use std::os::unix::fs::PermissionsExt;
    let _cpu = shared_cpu();
    let tmp = tempfile::tempdir().unwrap();
    let plain = tmp.path().join("not-executable.py");
    std::fs::write(&plain, "print('hi')\n").unwrap();
    std::fs::set_permissions(&plain, std::fs::Permissions::from_mode(0o644)).unwrap();
    let folder = tmp.path().display().to_string();
    let plain = plain.display().to_string();
    for (program, said) in [
        ("/nonexistent/prog", "the program `/nonexistent/prog` cannot be started"),
        (folder.as_str(), "is a folder"),
        (plain.as_str(), "is not executable"),
        ("no-such-program-of-formation", "the program `no-such-program-of-formation` is in no folder of PATH"),
    ] {
        let domain = unique_domain("badprog");
        let out = tmp.path().join("run");
        let agent = format!("2={program}");
        let f = launch(
            &["--mode", "lockstep", "--agent", &agent, "--quiet", "--out", out.to_str().unwrap()],
            &domain,
            WATCHDOG,
        );
        assert_eq!(f.status.code(), Some(2), "{program}: {}", tail(&f.stderr, 10));
        assert!(f.stderr.contains(said) && f.stderr.contains("`--agent 2="), "{program}: {}", f.stderr);
        // Nothing started, nothing written.
        assert!(!out.exists(), "{program}: {} was made", out.display());
        assert_domain_clean(&domain);
    }
}
