//! MuJoCo as the plant's model (`examples/mujoco`): its own pytest file (the built-in dynamic
//! plant's recorded 20 s paper run replayed tick by tick into the MuJoCo robots, every robot within
//! 5 mm); and across processes, `examples/mujoco/model.py` as the external model of a run: the
//! default formation settles on it, and the paper's run on it over 20 s at 3 N·m stays within 5 mm
//! of the same scenario on the built-in dynamic plant.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;
use tests::*;

const RUN_TIMEOUT: Duration = Duration::from_secs(120);
/// The goal: every robot within 5 mm of the built-in dynamic plant over the 20 s.
const AGREEMENT_M: f64 = 0.005;

/// `venv python examples/mujoco/model.py`, as one argv.
fn model_program() -> Vec<String> {
    let script = repo_root().join("examples/mujoco/model.py");
    vec![venv_python().display().to_string(), script.display().to_string()]
}

fn run(args: &[&str], out: &Path) -> Finished {
    let domain = unique_domain("mujoco");
    let mut all = vec!["--mode", "lockstep", "--quiet", "--no-plots", "--no-mcap", "--out", out.to_str().unwrap()];
    all.extend_from_slice(args);
    let f = launch(&all, &domain, RUN_TIMEOUT);
    assert!(f.status.success(), "launch failed: {:?}\nstdout:\n{}\nstderr:\n{}", f.status, f.stdout, f.stderr);
    assert_domain_clean(&domain);
    f
}

/// poses.csv's (tick, robot, x, y) per row.
fn poses(dir: &Path) -> Vec<(u64, u32, f64, f64)> {
    let text = std::fs::read_to_string(dir.join("poses.csv")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[0].parse().unwrap(), f[2].parse().unwrap(), f[3].parse().unwrap(), f[4].parse().unwrap())
        })
        .collect()
}

fn scenarios() -> PathBuf {
    repo_root().join("scenarios")
}

#[test]
fn the_mujoco_robots_agree_with_the_built_in_dynamic_plant_in_process() {
    let python = venv_python();
    let domain = unique_domain("mujocoex");
    let out = {
        let _cpu = shared_cpu();
        let mut cmd = Command::new(python);
        cmd.args(["-m", "pytest", "-q", "-s", "-p", "no:cacheprovider", "examples/mujoco"])
            .current_dir(repo_root())
            .env("FORMATION_BIN_DIR", bin_dir())
            .env("FORMATION_EXAMPLE_DOMAIN", &domain);
        Watched::spawn(cmd, "pytest examples/mujoco").wait(RUN_TIMEOUT)
    };
    assert!(out.status.success(), "pytest failed:\n{}\n{}", out.stdout, out.stderr);
    assert!(out.stdout.contains("6 passed") && !out.stdout.contains("skipped"), "{}", out.stdout);
    // The figure, for the test's output (`-- --nocapture`).
    if let Some(line) = out.stdout.lines().find(|l| l.contains("max pose difference")) {
        eprintln!("mujoco: {}", line.trim_start_matches('.'));
    }
    assert_domain_clean(&domain);
}

#[test]
fn the_default_formation_settles_on_the_mujoco_plant() {
    // The paper's default scenario with `[plant] model = "external"` running model.py: its
    // robots get the P3-DX's dynamic parameters (the keys' defaults), 3 N·m.
    let tmp = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(scenarios().join("default.toml")).unwrap();
    let program = model_program().iter().map(|a| format!("{a:?}")).collect::<Vec<_>>().join(", ");
    let scenario = tmp.path().join("mujoco.toml");
    std::fs::write(&scenario, format!("{base}\n[plant]\nmodel = \"external\"\nprogram = [{program}]\n")).unwrap();
    let out = tmp.path().join("run");
    {
        let _cpu = shared_cpu();
        run(&["--scenario", scenario.to_str().unwrap(), "--duration", "10"], &out);
    }
    let s = summary(&out);
    assert_eq!(s["plant"], "external", "{s}");
    assert_eq!(s["ticks"], 201, "{s}");
    assert_eq!(s["settled"], true, "{s}");
    let t = s["settling_time_s"].as_f64().unwrap();
    assert!((5.0..9.0).contains(&t), "settles at {t} s");
    // From 3.93 m at the start to below 2 cm after 10 s: 9.05 mm measured, as the built-in plants
    // (kinematic 9.14 mm, dynamic 9.04 mm after 10 s; 2e-5 m after 20 s).
    let e = s["final_max_error_m"].as_f64().unwrap();
    assert!(e < 0.02, "final max |e_ij| {e} m");
    assert!(s["initial_max_error_m"].as_f64().unwrap() > 3.9, "{s}");
    // The model's motors: the start's full step reaches the 3 N·m limit and never exceeds it.
    assert_eq!(s["max_torque_nm"].as_f64().unwrap(), 3.0, "{s}");
}

#[test]
fn over_20_s_at_3_nm_the_mujoco_plant_stays_within_5_mm_of_the_built_in_dynamic_plant() {
    // The same scenario (the paper's on the dynamic plant, 3 N·m) twice, closed loop: on the
    // built-in dynamic plant, and with `--plant-model` on MuJoCo, the controllers answering each.
    let tmp = tempfile::tempdir().unwrap();
    let scenario = scenarios().join("dynamic.toml");
    let (builtin, mujoco) = (tmp.path().join("builtin"), tmp.path().join("mujoco"));
    let program = model_program().join(" ");
    {
        let _cpu = shared_cpu();
        run(&["--scenario", scenario.to_str().unwrap()], &builtin);
        run(&["--scenario", scenario.to_str().unwrap(), "--plant-model", &program], &mujoco);
    }
    assert_eq!(summary(&builtin)["plant"], "dynamic");
    assert_eq!(summary(&mujoco)["plant"], "external");
    assert_eq!(summary(&mujoco)["settled"], true);
    let (a, b) = (poses(&builtin), poses(&mujoco));
    assert_eq!(a.len(), 3 * 401);
    assert_eq!(b.len(), a.len());
    let mut worst = 0.0f64;
    for (p, q) in a.iter().zip(&b) {
        assert_eq!((p.0, p.1), (q.0, q.1));
        worst = worst.max((p.2 - q.2).hypot(p.3 - q.3));
    }
    eprintln!("mujoco: the paper's 20 s closed loop, MuJoCo against the built-in dynamic plant: {:.3} mm", worst * 1e3);
    assert!(worst < AGREEMENT_M, "the robots part by {:.3} mm", worst * 1e3);
    // Not the same run twice: the two plants' trajectories differ.
    assert!(worst > 0.0);
}
