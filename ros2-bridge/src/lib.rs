//! The ROS 2 bridge: shows a run to ROS 2 over DDS as ROS 2 Kilted and Jazzy with Fast DDS speak
//! it (ros2-client over RustDDS, no ROS install), and lets a ROS 2 node drive a robot.
//!
//! - [`watch`]: joins a run's iceoryx2 domain as a reader of the plant's frames (node
//!   `ros2-bridge`, the domain's one ROS 2 bridge: [`lock_bridge`]) and publishes every frame as
//!   `/robotN/odom`, `/tf`, `/clock` and `/formation/separation_errors` ([`telemetry`]).
//! - [`drive::run`]: robot N's agent, started by the launcher for `launch --agent N=ros2`: its
//!   sensing out on `/robotN/sensing/*`, the answering `/robotN/cmd_vel` in ([`drive`],
//!   [`command`]).
//!
//! Topics, types, frames, QoS and the lockstep protocol: docs/ros2.md.

pub mod command;
pub mod drive;
pub mod error;
pub mod msgs;
pub mod ros;
pub mod telemetry;

pub use error::Ros2Error;


/// Takes the domain's ROS 2 bridge lock (one watching bridge per domain: two would publish every
/// topic twice), or says who holds it.
pub fn lock_bridge(domain: &ipc::Domain) -> Result<ipc::RoleLock, Ros2Error> {
    ipc::lock_role(domain, ipc::UniqueRole::Ros2Bridge)?
        .map_err(|holder| Ros2Error::Duplicate { domain: domain.to_string(), holder })
}

/// Publishes the run in `domain` to ROS 2 domain `ros` until it ends; returns why it ended.
/// Leaves nothing of the domain behind: when the launcher ended before us (a bridge started by
/// hand sees the stop with the plant), the domain's files go with the last node, ours.
pub fn watch(domain: &ipc::Domain, ros: ros::RosDomain) -> Result<String, Ros2Error> {
    let lock = lock_bridge(domain)?;
    let ran = match ipc::join(domain, "ros2-bridge", ipc::JOIN_TIMEOUT, &ipc::EventKind::ALL, "") {
        Ok(Some((node, config))) => {
            ros::open(ros, "formation_bridge").and_then(|mut r| telemetry::watch(&node, &config, &mut r))
        }
        Ok(None) => Err(Ros2Error::NoRun { domain: domain.to_string(), waited: ipc::JOIN_TIMEOUT }),
        Err(e) => Err(e.into()),
    };
    ipc::release_domain_if_unused(domain);
    drop(lock);
    ran
}
