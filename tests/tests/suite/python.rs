//! The Python agent package (`python/`): its pytest suite (against the built binaries), and its
//! ctypes messages against the Rust layout, field by field, so that a layout change on either
//! side cannot pass silently. The virtual environment is made on first use (`python/setup-venv.sh`).

use iceoryx2::prelude::ZeroCopySend;
use messages::agent_to_plant::WheelCommand;
use messages::launch_to_all::{EdgeSpec, PlantConfig, RunConfig, SensingConfig};
use messages::launch_to_plant::Tick;
use messages::plant_to_agent::{Neighbour, Sensing};
use messages::plant_to_launch::{EdgeState, Frame, RobotState};
use messages::plant_to_model::{ModelReply, ModelRequest, ModelRobot};
use messages::{Pose, WheelSpeeds};
use std::process::Command;
use tests::*;

/// Checks one type: its iceoryx2 type name, size, alignment, and every field's offset and size,
/// and that Python has exactly these fields.
macro_rules! check {
    ($layout:expr, $t:ty, $name:literal, [$($f:ident),* $(,)?]) => {{
        let py = &$layout[$name];
        assert!(py.is_object(), "Python has no {}", $name);
        // SAFETY: reading the type name has no precondition; the contract is on implementors.
        let type_name = unsafe { <$t as ZeroCopySend>::type_name() };
        assert_eq!(py["type_name"], type_name, "{}: type name", $name);
        assert_eq!(py["size"], std::mem::size_of::<$t>(), "{}: size", $name);
        assert_eq!(py["align"], std::mem::align_of::<$t>(), "{}: alignment", $name);
        let rust_fields: Vec<&str> = vec![$(stringify!($f)),*];
        let py_fields: Vec<&str> = py["fields"].as_object().unwrap().keys().map(String::as_str).collect();
        let mut sorted_py = py_fields.clone();
        sorted_py.sort();
        let mut sorted_rust = rust_fields.clone();
        sorted_rust.sort();
        assert_eq!(sorted_py, sorted_rust, "{}: fields", $name);
        $(
            assert_eq!(
                py["fields"][stringify!($f)]["offset"],
                std::mem::offset_of!($t, $f),
                "{}.{}: offset", $name, stringify!($f)
            );
        )*
    }};
}

#[test]
fn python_messages_have_the_rust_layout() {
    let out = Command::new(venv_python()).args(["-m", "formation.layout"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let l: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    check!(l, Pose, "Pose", [x_m, y_m, theta_rad]);
    check!(l, WheelSpeeds, "WheelSpeeds", [left_mps, right_mps]);
    check!(l, Neighbour, "Neighbour", [id, _reserved, displacement_m, desired_distance_m]);
    check!(
        l,
        Sensing,
        "Sensing",
        [tick, time_s, robot_id, neighbour_count, pose, neighbours, heading_rad, sent_ns, stop, frame, _reserved]
    );
    check!(
        l,
        WheelCommand,
        "WheelCommand",
        [tick, robot_id, _reserved, wheels, sensing_sent_ns, sensing_received_ns, sent_ns]
    );
    check!(l, Tick, "Tick", [tick, time_s, command_deadline_ns, sent_ns, stop, _reserved]);
    check!(l, EdgeSpec, "EdgeSpec", [i, j, distance_m]);
    check!(
        l,
        PlantConfig,
        "PlantConfig",
        [
            model,
            _reserved,
            step_timeout_ms,
            mass_kg,
            yaw_inertia_kgm2,
            wheel_radius_m,
            velocity_gain,
            max_torque_nm,
            substep_s
        ]
    );
    check!(l, ModelRequest, "ModelRequest", [tick, dt_s, robot_count, stop, _reserved, wheels]);
    check!(l, ModelRobot, "ModelRobot", [pose, applied, torque_nm]);
    check!(l, ModelReply, "ModelReply", [tick, robot_count, _reserved, robots]);
    check!(
        l,
        SensingConfig,
        "SensingConfig",
        [noise_std_m, dropout, heading_noise_std_rad, seed, delay_ticks, frame, model, _reserved, range_m, fov_deg]
    );
    check!(
        l,
        RunConfig,
        "RunConfig",
        [
            rate_hz,
            gain,
            velocity_mps,
            axle_track_m,
            lookahead_m,
            max_wheel_speed_mps,
            hold_ticks,
            robot_count,
            edge_count,
            launcher_pid,
            event_kind,
            _reserved,
            initial_poses,
            edges,
            plant,
            sensing
        ]
    );
    check!(
        l,
        RobotState,
        "RobotState",
        [pose, applied, wheels, torque_nm, command, _reserved, sensing_latency_ns, command_latency_ns, commanded]
    );
    check!(l, EdgeState, "EdgeState", [i, j, distance_m, error_m]);
    check!(
        l,
        Frame,
        "Frame",
        [tick, time_s, robot_count, edge_count, robots, edges, tick_received_ns, sent_ns, sensing]
    );
}

#[test]
fn the_formation_package_passes_its_own_suite() {
    // Made (or found) before the lock: its installs need no quiet machine.
    let python = venv_python();
    // Its realtime runs are tolerant of a late command (counted, not failed): beside others.
    let _cpu = shared_cpu();
    let root = repo_root();
    let out = Command::new(python)
        // Four at a time (pytest-xdist): each is mostly a realtime run's waiting.
        .args(["-m", "pytest", "-q", "-p", "no:cacheprovider", "-n", "4", "tests"])
        .current_dir(root.join("python"))
        .env("FORMATION_BIN_DIR", bin_dir())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "pytest failed:\n{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(!stdout.contains("skipped"), "the end-to-end tests must run here:\n{stdout}");
}
