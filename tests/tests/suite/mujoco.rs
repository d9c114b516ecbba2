//! MuJoCo as the plant's model (`examples/mujoco`): its own pytest file, which replays the built-in
//! dynamic plant's recorded 20 s paper run tick by tick into the MuJoCo robots and finds every
//! robot within 5 mm of the plant.

use std::process::Command;
use std::time::Duration;
use tests::*;

const RUN_TIMEOUT: Duration = Duration::from_secs(120);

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
    assert!(out.stdout.contains("4 passed") && !out.stdout.contains("skipped"), "{}", out.stdout);
    // The figure, for the test's output (`-- --nocapture`).
    if let Some(line) = out.stdout.lines().find(|l| l.contains("max pose difference")) {
        eprintln!("mujoco: {}", line.trim_start_matches('.'));
    }
    assert_domain_clean(&domain);
}
