//! The plant's report of one tick to the launcher: poses, applied commands, errors, lateness.

use crate::plant_to_agent::Sensing;
use crate::{MAX_EDGES, MAX_ROBOTS};
use crate::{Pose, WheelSpeeds};
use iceoryx2::prelude::*;

/// Where the wheel speeds applied over a tick came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum CommandSource {
    /// The agent's command of this tick arrived in time.
    Fresh = 0,
    /// It was missing (late or dead agent): the robot's previous command was held.
    Held = 1,
    /// It was missing for longer than `hold_ticks`: the wheels were stopped.
    Stopped = 2,
    /// A command came but was refused (wheel speeds not finite, or stamped with another robot's
    /// id): the watchdog held or stopped the wheels as for a missing one.
    Rejected = 3,
}

impl CommandSource {
    pub fn from_u8(value: u8) -> Option<Self> {
        match value {
            0 => Some(Self::Fresh),
            1 => Some(Self::Held),
            2 => Some(Self::Stopped),
            3 => Some(Self::Rejected),
            _ => None,
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Self::Fresh => "fresh",
            Self::Held => "held",
            Self::Stopped => "stopped",
            Self::Rejected => "rejected",
        }
    }
}

/// Robot i in the frame of tick k.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, bincode::Encode, bincode::Decode)]
#[type_name("formation::plant_to_launch::RobotState")]
#[repr(C)]
pub struct RobotState {
    /// q_i(t_k), world frame.
    pub pose: Pose,
    /// The wheel speeds applied over [t_k, t_k + dt), m/s: the command after the motors'
    /// saturation, or the watchdog's substitute.
    pub applied: WheelSpeeds,
    /// The wheels' actual rim speeds at t_k, m/s (the kinematic plant: `applied`).
    pub wheels: WheelSpeeds,
    /// The motors' torques at t_k, [left, right], N·m (the kinematic plant: 0).
    pub torque_nm: [f64; 2],
    /// Where `applied` came from: [`CommandSource`] as u8 (fresh, held or stopped).
    pub command: u8,
    pub _reserved: [u8; 7],
    /// Plant → agent latency of this tick's sensing sample, ns (0 if the command was late).
    pub sensing_latency_ns: u64,
    /// Agent → plant latency of this tick's command, ns (0 if the command was late).
    pub command_latency_ns: u64,
    /// The command as the agent sent it, before the motors' saturation: valid when `command` is
    /// fresh, or rejected (then the refused values); zero otherwise.
    pub commanded: WheelSpeeds,
}

/// Edge (i, j) in the frame of tick k, on the control points.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, bincode::Encode, bincode::Decode)]
#[type_name("formation::plant_to_launch::EdgeState")]
#[repr(C)]
pub struct EdgeState {
    /// Robot ids (1-based), i < j.
    pub i: u32,
    pub j: u32,
    /// ‖p_i − p_j‖ at t_k, m.
    pub distance_m: f64,
    /// e_ij = ‖p_i − p_j‖ − d*_ij at t_k, m.
    pub error_m: f64,
}

/// The frame of tick k.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, bincode::Encode, bincode::Decode)]
#[type_name("formation::plant_to_launch::Frame")]
#[repr(C)]
pub struct Frame {
    /// Tick number k.
    pub tick: u64,
    /// Simulated time t_k, s.
    pub time_s: f64,
    /// Valid entries of `robots` (robot i is `robots[i - 1]`).
    pub robot_count: u32,
    /// Valid entries of `edges`, in scenario order.
    pub edge_count: u32,
    pub robots: [RobotState; MAX_ROBOTS],
    pub edges: [EdgeState; MAX_EDGES],
    /// When the plant received the tick sample, CLOCK_MONOTONIC ns.
    pub tick_received_ns: u64,
    /// When the plant published this frame, CLOCK_MONOTONIC ns.
    pub sent_ns: u64,
    /// The sample each robot's agent was sent for this tick, as the sensor delivered it (noise,
    /// delay, dropouts): what `launch replay` feeds a controller again.
    pub sensing: [Sensing; MAX_ROBOTS],
}

impl Frame {
    pub fn robots(&self) -> &[RobotState] {
        &self.robots[..(self.robot_count as usize).min(MAX_ROBOTS)]
    }

    pub fn edges(&self) -> &[EdgeState] {
        &self.edges[..(self.edge_count as usize).min(MAX_EDGES)]
    }
}
