//! A controller's own parameters across real processes: `[[robots]] params` and `--param
//! ID.KEY=VALUE` reach a Rust controller (typed, by serde) and a Python one (a dict), are recorded
//! and replayed; an unknown key is exit 2 naming it; a Python controller's bad return value is
//! named. All lockstep.

use std::path::Path;
use std::time::Duration;
use tests::*;

const WATCHDOG: Duration = Duration::from_secs(120);

fn run(args: &[&str], out: &Path, domain: &str) -> Finished {
    let mut all = vec!["--mode", "lockstep", "--duration", "6", "--quiet", "--no-plots", "--no-mcap"];
    all.extend_from_slice(args);
    all.extend(["--out", out.to_str().unwrap()]);
    launch(&all, domain, WATCHDOG)
}

#[test]
fn parameters_reach_a_rust_controller_from_the_scenario_and_the_command_line_and_a_bad_key_is_exit_2() {
    let _cpu = shared_cpu();
    let tmp = tempfile::tempdir().unwrap();
    let domain = unique_domain("params");
    let agent = format!("2={}", bin("rust-agent").display());
    let (default, flag, file) = (tmp.path().join("default"), tmp.path().join("flag"), tmp.path().join("file"));
    let f = run(&["--agent", &agent], &default, &domain);
    assert!(f.status.success(), "{}", tail(&f.stderr, 20));
    let f = run(&["--agent", &agent, "--param", "2.safe_distance_m=3.0", "--param", "2.gain_m2ps=1"], &flag, &domain);
    assert!(f.status.success(), "{}", tail(&f.stderr, 20));
    let read = |dir: &Path| std::fs::read(dir.join("poses.csv")).unwrap();
    assert!(read(&default) != read(&flag), "the parameters changed nothing");
    // The same parameters from the scenario file give the same run.
    let base = std::fs::read_to_string(repo_root().join("scenarios/default.toml")).unwrap();
    let marker = "[[robots]]";
    let second = base.match_indices(marker).nth(1).map(|(i, _)| i).expect("a second robot");
    let end = base[second + marker.len()..].find(marker).map_or(base.len(), |j| second + marker.len() + j);
    let robot2 = format!("{}\nparams = {{ safe_distance_m = 3.0, gain_m2ps = 1.0 }}\n", base[second..end].trim_end());
    let scenario = tmp.path().join("params.toml");
    std::fs::write(&scenario, format!("{}{robot2}\n{}", &base[..second], &base[end..])).unwrap();
    let f = run(&["--scenario", scenario.to_str().unwrap(), "--agent", &agent], &file, &domain);
    assert!(f.status.success(), "{}", tail(&f.stderr, 20));
    assert!(read(&file) == read(&flag), "the scenario's params and --param differ");
    // Recorded, so that replay gives them again: bit for bit.
    let rec = launch::run_folder::recording::read_recording(&flag.join("run.bin")).unwrap();
    assert_eq!(rec.header.scenario.robots[1].params.json(), r#"{"gain_m2ps":1,"safe_distance_m":3.0}"#);
    let r = launch(&["replay", flag.to_str().unwrap(), "--agent", &agent], &domain, WATCHDOG);
    assert_eq!(r.status.code(), Some(0), "{}\n{}", r.stdout, tail(&r.stderr, 20));

    // A key the controller does not have: the agent says which, the launcher exits 2.
    let bad = tmp.path().join("bad");
    let f = run(&["--agent", &agent, "--param", "2.safe_distanc=3.0"], &bad, &domain);
    assert_eq!(f.status.code(), Some(2), "{}", tail(&f.stderr, 20));
    assert!(f.stderr.contains("unknown field `safe_distanc`"), "{}", f.stderr);
    assert!(!f.stderr.contains("no run is live"), "the other processes' lines mislead: {}", f.stderr);
    // Our agent takes none; a robot the run does not have is named before anything starts.
    let f = run(&["--param", "3.damping=0.3"], &bad, &domain);
    assert_eq!(f.status.code(), Some(2), "{}", tail(&f.stderr, 20));
    assert!(f.stderr.contains("unknown field `damping`"), "{}", f.stderr);
    let f = run(&["--param", "9.damping=0.3"], &bad, &domain);
    assert_eq!(f.status.code(), Some(2), "{}", f.stderr);
    assert!(f.stderr.contains("`--param 9.damping=0.3`: the run has robots 1 to 3"), "{}", f.stderr);
    assert_domain_clean(&domain);
}

#[test]
fn parameters_reach_a_python_controller_as_a_dict_and_a_bad_return_value_is_named() {
    let python = venv_python();
    let _cpu = shared_cpu();
    let tmp = tempfile::tempdir().unwrap();
    let domain = unique_domain("paramsPy");
    let script = tmp.path().join("creep.py");
    std::fs::write(
        &script,
        "from formation import run_agent\n\
         def control(s):\n    k = s.config.params['speed']\n    return (k, k) if s.tick < 10 else s.config.params['then']\n\
         run_agent(control)\n",
    )
    .unwrap();
    let agent = format!("2={} {}", python.display(), script.display());
    let out = tmp.path().join("run");
    let args = ["--agent", &agent, "--param", "2.speed=0.25", "--param", "2.then=\"12\"", "--restart", "never"];
    let f = run(&args, &out, &domain);
    // From tick 10 it returns the string "12": named, the agent exits 1, the robot stops.
    assert!(f.stderr.contains("tick 10: control returned '12', not two real numbers"), "{}", tail(&f.stderr, 20));
    let rec = launch::run_folder::recording::read_recording(&out.join("run.bin")).unwrap();
    for frame in &rec.frames[..10] {
        let r = &frame.robots[1];
        assert_eq!((r.applied.left_mps, r.applied.right_mps), (0.25, 0.25), "tick {}", frame.tick);
    }
    assert!(rec.frames[10..].iter().all(|f| f.robots[1].commanded.is_none()), "a command came after the bad one");
    assert_domain_clean(&domain);
}
