//! The `bench` binary's refusals of bad input. (Having an integration test also makes
//! `cargo test` build the binary that `launch bench` and the tests across processes run.)

use std::process::Command;

#[test]
fn a_negative_realtime_duration_is_refused_naming_flag_and_value() {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_bench"))
        .args(["--quick", "--no-other-agent", "--realtime", "-3"])
        .arg("--out")
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--realtime") && err.contains("-3"), "{err}");
    // Refused before anything was measured or written.
    assert!(!dir.path().join("out").exists());
}

#[test]
fn an_unknown_peer_role_is_refused_naming_it() {
    let out = Command::new(env!("CARGO_BIN_EXE_bench"))
        .args(["peer", "--role", "juggler", "--transport", "floor", "--domain", "bench-cli-role"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("`--role juggler`"), "{err}");
}
