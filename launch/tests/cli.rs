//! The `launch` binary's command line and its report of unreadable input. (Having an integration
//! test also makes `cargo test` build the binary that the tests across processes spawn.)

use std::process::Command;

#[test]
fn a_missing_scenario_file_is_named() {
    let out = Command::new(env!("CARGO_BIN_EXE_launch"))
        .args(["--scenario", "/nonexistent/dir/s.toml", "--domain", "cli-missing-scenario"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("cannot read scenario file /nonexistent/dir/s.toml"), "{err}");
}

#[test]
fn report_of_a_folder_without_recording_fails_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_launch")).arg("report").arg(dir.path()).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(&dir.path().join("run.bin").display().to_string()), "{err}");
}

#[test]
fn report_of_a_file_that_is_not_a_recording_says_so() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("run.bin"), b"hello, this is not bincode").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_launch")).arg("report").arg(dir.path()).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("not a readable recording"), "{err}");
}
