//! The examples as their users have them: `examples/rust-agent` copied out of this repository
//! builds against the workspace's lock file and drives a robot under `launch --agent`, and
//! `examples/python`'s own pytest file (a recorded run replayed through the agent in process)
//! passes.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};
use tests::*;

/// A cold out-of-tree build compiles iceoryx2 and the runtime's crates again (about 90 s on this
/// 2-core machine); a warm one, seconds.
const BUILD_TIMEOUT: Duration = Duration::from_secs(900);
const RUN_TIMEOUT: Duration = Duration::from_secs(120);

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_dir(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), &target).unwrap();
        }
    }
}

/// (name, version) of every package of a Cargo.lock.
fn locked(path: &Path) -> Vec<(String, String)> {
    let lock: toml::Table = std::fs::read_to_string(path).unwrap().parse().unwrap();
    lock["package"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| (p["name"].as_str().unwrap().to_string(), p["version"].as_str().unwrap().to_string()))
        .collect()
}

/// Ignored in the README's test command: a cold build of the copy compiles iceoryx2 and the
/// runtime's crates again (100–150 s of CPU; under load it starved the tests that hold
/// [`exclusive`] for minutes). `.ci/run` runs it in a process of its own beside the tests, at
/// nice 19: `cargo test --release --workspace --test suite -- --ignored`.
#[test]
#[ignore = "a cold cargo build of the copied example: .ci/run runs it beside the suite, at nice 19 (-- --ignored)"]
fn the_rust_example_builds_outside_the_workspace_and_drives_a_robot() {
    let root = repo_root();
    let tmp = tempfile::tempdir().unwrap();
    assert!(!tmp.path().starts_with(&root), "the copy must be outside the workspace: {}", tmp.path().display());
    let crate_dir = tmp.path().join("rust-agent");
    copy_dir(&root.join("examples/rust-agent"), &crate_dir);
    // What a user does: point the path dependencies at their checkout.
    let manifest = crate_dir.join("Cargo.toml");
    let text = std::fs::read_to_string(&manifest).unwrap();
    let inherits = text
        .lines()
        .filter(|l| !l.trim_start().starts_with('#'))
        .find(|l| l.contains(".workspace") || l.contains("workspace = true"));
    assert_eq!(inherits, None, "it inherits from the workspace");
    let text = text.replace("path = \"../../", &format!("path = \"{}/", root.display()));
    std::fs::write(&manifest, text).unwrap();
    std::fs::copy(root.join("Cargo.lock"), crate_dir.join("Cargo.lock")).unwrap();

    // Its own target folder inside the workspace's (kept between runs, so a second build is
    // warm): nothing of the workspace's build is reused anyway, since the features cargo unifies
    // over the workspace make other artifacts than the example's alone.
    let target = root.join("target/out-of-tree");
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let mut build = Command::new(cargo);
    build.args(["build", "--release", "--offline"]).current_dir(&crate_dir).env("CARGO_TARGET_DIR", &target);
    let start = Instant::now();
    let built = {
        // A build keeps both cores busy: not beside the tests that count deadlines.
        let _cpu = shared_cpu();
        Watched::spawn(build, "cargo build of the copied example").wait(BUILD_TIMEOUT)
    };
    assert!(built.status.success(), "the copied example does not build:\n{}", tail(&built.stderr, 40));
    eprintln!("examples: the out-of-tree build took {:.1} s", start.elapsed().as_secs_f64());

    // Built against the workspace's lock: every package at the version the workspace has.
    let workspace = locked(&root.join("Cargo.lock"));
    for package in locked(&crate_dir.join("Cargo.lock")) {
        assert!(workspace.contains(&package), "{} {} is not the workspace's version", package.0, package.1);
    }

    let program: PathBuf = target.join("release/rust-agent");
    let out = tmp.path().join("run");
    let domain = unique_domain("outoftree");
    let agent = format!("2={}", program.display());
    let f = {
        let _cpu = shared_cpu();
        launch(
            &[
                "--mode",
                "lockstep",
                "--duration",
                "2",
                "--quiet",
                "--no-plots",
                "--no-mcap",
                "--out",
                out.to_str().unwrap(),
                "--agent",
                &agent,
                "--param",
                "2.safe_distance_m=0.8",
            ],
            &domain,
            RUN_TIMEOUT,
        )
    };
    assert!(f.status.success(), "launch failed: {:?}\n{}\n{}", f.status, f.stdout, f.stderr);
    assert_domain_clean(&domain);
    let s = summary(&out);
    assert_eq!(s["agents"][1], program.display().to_string(), "{s}");
    assert_eq!(s["agent_exits"][1], 0, "{s}");
    assert_eq!(s["restarts"].as_array().map(|r| r.iter().filter(|n| **n != 0).count()), Some(0), "{s}");
}

#[test]
fn the_python_example_passes_its_tests() {
    let python = venv_python();
    let domain = unique_domain("pyexample");
    let root = repo_root();
    let out = {
        let _cpu = shared_cpu();
        let mut cmd = Command::new(python);
        cmd.args(["-m", "pytest", "-q", "-p", "no:cacheprovider", "examples/python"])
            .current_dir(&root)
            .env("FORMATION_BIN_DIR", bin_dir())
            .env("FORMATION_EXAMPLE_DOMAIN", &domain);
        Watched::spawn(cmd, "pytest examples/python").wait(RUN_TIMEOUT)
    };
    assert!(out.status.success(), "pytest failed:\n{}\n{}", out.stdout, out.stderr);
    assert!(out.stdout.contains("3 passed") && !out.stdout.contains("skipped"), "{}", out.stdout);
    assert_domain_clean(&domain);
}
