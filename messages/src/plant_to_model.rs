//! The plant's exchange with an external plant model (`[plant] model = "external"`): each tick the
//! plant asks the model program for the step ([`ModelRequest`]) and the program answers
//! ([`ModelReply`]). The plant checks every reply as hostile input (`plant::models::external`).

use crate::{MAX_ROBOTS, Pose, WheelSpeeds};
use iceoryx2::prelude::*;

/// Step the robots over [t_k, t_k + dt) with these wheel speeds (or: the run is over).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("formation::plant_to_model::ModelRequest")]
#[repr(C)]
pub struct ModelRequest {
    /// Tick k; the reply must carry it.
    pub tick: u64,
    /// dt, s.
    pub dt_s: f64,
    /// Valid entries of `wheels`.
    pub robot_count: u32,
    /// 1: the run is over; the model program leaves (exit 0). 0: step.
    pub stop: u8,
    pub _reserved: [u8; 3],
    /// Robot i+1's wheel rim speeds applied over the tick (already saturated, watchdog-held), m/s.
    pub wheels: [WheelSpeeds; MAX_ROBOTS],
}

impl Default for ModelRequest {
    fn default() -> Self {
        Self { tick: 0, dt_s: 0.0, robot_count: 0, stop: 0, _reserved: [0; 3], wheels: [WheelSpeeds::ZERO; MAX_ROBOTS] }
    }
}

/// Robot i at the end of the tick, as the model has it.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("formation::plant_to_model::ModelRobot")]
#[repr(C)]
pub struct ModelRobot {
    /// q_i(t_k + dt), world frame.
    pub pose: Pose,
    /// The wheels' actual rim speeds at t_k + dt, m/s.
    pub applied: WheelSpeeds,
    /// The motors' torques over the tick, [left, right], N·m (0 for a kinematic model).
    pub torque_nm: [f64; 2],
}

/// The model program's answer to the request of `tick`.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("formation::plant_to_model::ModelReply")]
#[repr(C)]
pub struct ModelReply {
    /// The request's tick.
    pub tick: u64,
    /// Valid entries of `robots`: the run's robot count.
    pub robot_count: u32,
    pub _reserved: u32,
    pub robots: [ModelRobot; MAX_ROBOTS],
}

impl Default for ModelReply {
    fn default() -> Self {
        Self { tick: 0, robot_count: 0, _reserved: 0, robots: [ModelRobot::default(); MAX_ROBOTS] }
    }
}
