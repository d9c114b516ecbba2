//! The `ros2-bridge` binary's command line: bad input is exit 2 naming the flag and the value,
//! before any DDS participant or iceoryx2 node exists. (Having an integration test also makes
//! `cargo test` build the binary that `launch --agent N=ros2` and the tests across processes
//! start.)

use std::process::Command;

fn ros2_bridge(args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_ros2-bridge"))
        .args(args)
        .env_remove("ROS_DOMAIN_ID")
        .env_remove("ROS_AUTOMATIC_DISCOVERY_RANGE")
        .output()
        .unwrap_or_else(|e| panic!("cannot run ros2-bridge: {e}"));
    (out.status.code(), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn bad_values_are_exit_2_naming_flag_and_value() {
    let (code, err) = ros2_bridge(&["--domain", "r2cli", "--id", "2", "--cmd-vel-timeout", "0"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--cmd-vel-timeout 0"), "{err}");
    let (code, err) = ros2_bridge(&["--domain", "r2cli", "--id", "2", "--params", r#"{"cmd_vel": "polar"}"#]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("polar"), "{err}");
    let (code, err) = ros2_bridge(&["--domain", "r2cli", "--id", "17"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("17"), "{err}");
}
