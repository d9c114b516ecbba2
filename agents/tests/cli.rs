//! The `agent` binary's command line. (Having an integration test also makes `cargo test` build
//! the binary that the tests across processes spawn.)

use std::process::Command;

#[test]
fn a_bad_domain_is_refused_with_its_name() {
    let out = Command::new(env!("CARGO_BIN_EXE_agent")).args(["--id", "1", "--domain", "a b"]).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("domain `a b` is not valid"), "{err}");
}

#[test]
fn the_id_is_required() {
    let out = Command::new(env!("CARGO_BIN_EXE_agent")).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--id"));
}
