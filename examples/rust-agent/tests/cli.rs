//! The example agent's command line is the runtime's (`agents::main`): a robot id that no run can
//! have is refused at once, naming the flag and the value. (Having an integration test also makes
//! `cargo test` build the binary that the tests across processes drive the formation with.)
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;
use std::time::{Duration, Instant};

fn refused(id: &str) -> String {
    let start = Instant::now();
    let out = Command::new(env!("CARGO_BIN_EXE_rust-agent"))
        .args(["--id", id, "--domain", "rust-agent-cli"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    // Refused before waiting for a run (which would take ipc::JOIN_TIMEOUT, 10 s).
    assert!(start.elapsed() < Duration::from_secs(5), "took {:?}", start.elapsed());
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn robot_zero_is_refused_naming_flag_and_value() {
    let err = refused("0");
    assert!(err.contains("invalid value '0' for '--id <ID>'"), "{err}");
}

#[test]
fn a_robot_beyond_the_largest_formation_is_refused() {
    let err = refused("17");
    assert!(err.contains("invalid value '17' for '--id <ID>'") && err.contains("1..=16"), "{err}");
}
