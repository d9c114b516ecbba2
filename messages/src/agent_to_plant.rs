//! An agent's output: robot i's wheel command for tick k.

use crate::WheelSpeeds;
use iceoryx2::prelude::*;

/// Wheel speeds for robot `robot_id`, to be held over [t_k, t_k + dt).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, bincode::Encode, bincode::Decode)]
#[type_name("formation::agent_to_plant::WheelCommand")]
#[repr(C)]
pub struct WheelCommand {
    /// The tick k whose sensing sample this command was computed from.
    pub tick: u64,
    /// Robot id i (1-based).
    pub robot_id: u32,
    pub _reserved: u32,
    /// The commanded wheel speeds, m/s, after the agent's wheel scaling (ERRATA §3).
    pub wheels: WheelSpeeds,
    /// `sent_ns` of the sensing sample this answers (plant clock stamp), CLOCK_MONOTONIC ns.
    pub sensing_sent_ns: u64,
    /// When the agent received that sensing sample, CLOCK_MONOTONIC ns.
    pub sensing_received_ns: u64,
    /// When the agent published this command, CLOCK_MONOTONIC ns.
    pub sent_ns: u64,
}
