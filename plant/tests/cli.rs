//! The `plant` binary's command line. (Having an integration test also makes `cargo test` build
//! the binary that the tests across processes spawn.)

use std::process::Command;

#[test]
fn a_bad_domain_is_refused_with_its_name() {
    let long = "x".repeat(40);
    let out = Command::new(env!("CARGO_BIN_EXE_plant")).args(["--domain", &long]).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(&format!("domain `{long}` is not valid")), "{err}");
}
