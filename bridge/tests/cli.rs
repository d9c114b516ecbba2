//! The `bridge` binary's command line. (Having an integration test also makes `cargo test` build
//! the binary that the tests across processes spawn.)

use std::process::Command;

#[test]
fn a_missing_key_file_is_refused_with_its_name() {
    let out = Command::new(env!("CARGO_BIN_EXE_bridge"))
        .args(["--domain", "bridgecli", "--connect", "tcp/127.0.0.1:9", "--key-file", "/nonexistent/formation.key"])
        .output()
        .unwrap_or_else(|e| panic!("cannot run bridge: {e}"));
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/nonexistent/formation.key"), "{err}");
}
