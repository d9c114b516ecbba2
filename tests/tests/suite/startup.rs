//! The start of a run across real processes: a controller slower to start than
//! `--connect-timeout` ends the run with a summary of 0 ticks, a longer timeout lets it run, and a
//! program that cannot be executed is named with the folder it was run from. All lockstep.

use std::os::unix::fs::PermissionsExt;
use std::path::Path;
use std::time::Duration;
use tests::*;

const WATCHDOG: Duration = Duration::from_secs(120);

fn script(dir: &Path, name: &str, text: &str) -> String {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).unwrap();
    path.display().to_string()
}

#[test]
fn a_slow_starting_controller_needs_a_longer_connect_timeout_and_a_run_that_never_started_has_a_summary() {
    let _cpu = shared_cpu();
    let tmp = tempfile::tempdir().unwrap();
    let domain = unique_domain("slowstart");
    let slow =
        script(tmp.path(), "slow.sh", &format!("#!/bin/sh\nsleep 1.5\nexec {} \"$@\"\n", bin("agent").display()));
    let agent = format!("2={slow}");
    let run = |timeout: &str, out: &Path| {
        let args = ["--mode", "lockstep", "--duration", "1", "--quiet", "--no-plots", "--no-mcap", "--agent", &agent];
        let mut all = args.to_vec();
        all.extend(["--connect-timeout", timeout, "--out", out.to_str().unwrap()]);
        launch(&all, &domain, WATCHDOG)
    };
    let short = tmp.path().join("short");
    let f = run("0.5", &short);
    assert_eq!(f.status.code(), Some(1), "{}", tail(&f.stderr, 20));
    assert!(
        f.stderr.contains("not connected within 500ms: agent 2") && f.stderr.contains("--connect-timeout"),
        "{}",
        f.stderr
    );
    let s = summary(&short);
    assert_eq!((s["ticks"].as_u64(), s["complete"].as_bool()), (Some(0), Some(false)), "{s}");
    assert_domain_clean(&domain);
    let long = tmp.path().join("long");
    let f = run("30", &long);
    assert!(f.status.success(), "{}", tail(&f.stderr, 20));
    assert_eq!(summary(&long)["ticks"], 21);
    let f = run("0", &tmp.path().join("zero"));
    assert_eq!(f.status.code(), Some(2), "{}", f.stderr);
    assert!(f.stderr.contains("`--connect-timeout` must be positive, got 0"), "{}", f.stderr);
    assert_domain_clean(&domain);
}

#[test]
fn a_program_that_cannot_be_executed_is_named_with_the_folder_it_was_run_from() {
    let _cpu = shared_cpu();
    let tmp = tempfile::tempdir().unwrap();
    let domain = unique_domain("badinterp");
    // Executable, but its interpreter does not exist: exec fails with "no such file".
    let bad = script(tmp.path(), "bad.sh", "#!/nonexistent/interpreter\n");
    let agent = format!("2={bad}");
    let out = tmp.path().join("run");
    let f = launch(
        &["--mode", "lockstep", "--quiet", "--agent", &agent, "--out", out.to_str().unwrap()],
        &domain,
        WATCHDOG,
    );
    assert_eq!(f.status.code(), Some(1), "{}", f.stderr);
    let cwd = std::env::current_dir().unwrap();
    let named = format!("cannot start the agent 2: `{bad}` (run from {}): no such file or directory", cwd.display());
    assert!(f.stderr.contains(&named), "{}", f.stderr);
    assert_domain_clean(&domain);
}
