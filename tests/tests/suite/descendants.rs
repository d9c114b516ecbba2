//! A controller's children end with it (issue 26, item 3): a script that starts `sleep &` in its
//! process group and a `setsid sleep &` outside it, then execs the agent, drives robot 2; killed
//! once and restarted, it leaves nothing behind after the run, nor after a run stopped by SIGTERM.
//! (A launcher killed with SIGKILL cannot: docs/supervision.md says what can.)

use std::path::{Path, PathBuf};
use std::time::Duration;
use tests::*;

const WATCHDOG: Duration = Duration::from_secs(120);

/// `sleep` processes whose argument carries `tag`: this test's own, by construction.
fn sleepers(tag: &str) -> Vec<u32> {
    let mut found = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else { continue };
        let Ok(cmd) = std::fs::read(e.path().join("cmdline")) else { continue };
        if String::from_utf8_lossy(&cmd).contains(tag) {
            found.push(pid);
        }
    }
    found
}

/// A controller script that leaves two sleepers behind, then runs our agent.
fn orphaning_agent(dir: &Path, tag: &str) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let path = dir.join("orphan.sh");
    let script =
        format!("#!/bin/sh\nsleep 4001.{tag} &\nsetsid sleep 4002.{tag} &\nexec {} \"$@\"\n", bin("agent").display());
    std::fs::write(&path, script).unwrap();
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).unwrap();
    path
}

/// Ends the test's own sleepers whatever the test found (they are this test's: the tag is its).
struct Sweep(String);

impl Drop for Sweep {
    fn drop(&mut self) {
        for pid in sleepers(&self.0) {
            signal(pid, libc::SIGKILL);
        }
    }
}

#[test]
fn what_a_controller_started_ends_with_it_in_its_group_or_not() {
    let _cpu = shared_cpu();
    let domain = unique_domain("orphans");
    let tmp = tempfile::tempdir().unwrap();
    let tag = format!("{}{}", std::process::id(), 1);
    let _sweep = Sweep(tag.clone());
    let agent = orphaning_agent(tmp.path(), &tag);
    let out = tmp.path().join("run");
    let program = format!("2={}", agent.display());
    let args = ["--mode", "lockstep", "--duration", "3", "--agent", &program, "--kill", "2@20", "--quiet"];
    let f =
        launch(&[&args[..], &["--no-plots", "--no-mcap", "--out", out.to_str().unwrap()]].concat(), &domain, WATCHDOG);
    assert!(f.status.success(), "{}", tail(&f.stderr, 20));
    assert_eq!(summary(&out)["restarts"][1], 1, "the agent was killed once and restarted");
    assert_domain_clean(&domain);
    // Both generations' sleepers, in the agent's group and in a session of their own, are gone.
    let left = sleepers(&tag);
    assert!(left.is_empty(), "left running after the run: {left:?}");
}

#[test]
fn a_run_stopped_by_sigterm_ends_its_controllers_children_too() {
    let _cpu = shared_cpu();
    let domain = unique_domain("orphankill");
    let tmp = tempfile::tempdir().unwrap();
    let tag = format!("{}{}", std::process::id(), 2);
    let _sweep = Sweep(tag.clone());
    let agent = orphaning_agent(tmp.path(), &tag);
    let out = tmp.path().join("run");
    let program = format!("2={}", agent.display());
    let run =
        start_launch(&["--duration", "20", "--agent", &program, "--quiet", "--out", out.to_str().unwrap()], &domain);
    wait_for_ticks(&out, 5);
    assert!(wait_until(Duration::from_secs(10), || sleepers(&tag).len() == 2), "{:?}", sleepers(&tag));
    signal(run.pid(), libc::SIGTERM);
    let f = run.wait(WATCHDOG);
    assert_eq!(f.status.code(), Some(130), "{}", tail(&f.stderr, 20));
    assert_domain_clean(&domain);
    let left = sleepers(&tag);
    assert!(left.is_empty(), "left running after the run: {left:?}");
}
