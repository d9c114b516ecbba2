//! The plant playing the sensor: what robot i sees at tick k (its pose and its neighbours).

use crate::MAX_NEIGHBOURS;
use crate::Pose;
use iceoryx2::prelude::*;

/// One neighbour j of robot i as robot i senses it.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, bincode::Encode, bincode::Decode)]
#[type_name("formation::plant_to_agent::Neighbour")]
#[repr(C)]
pub struct Neighbour {
    /// Robot id j (1-based).
    pub id: u32,
    pub _reserved: u32,
    /// p_j − p_i: j's control point relative to i's, m, in the frame `Sensing::frame` says
    /// (world, or robot i's own), as the sensor measured it (noise, delay: `[sensing]`).
    pub displacement_m: [f64; 2],
    /// d*_ij, the desired distance between the control points, m.
    pub desired_distance_m: f64,
}

/// The sample robot i's controller computes its command from (Algorithm 1's input). The default
/// is all zero: tick 0, no neighbours, the world frame.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, bincode::Encode, bincode::Decode)]
#[type_name("formation::plant_to_agent::Sensing")]
#[repr(C)]
pub struct Sensing {
    /// Tick number k this sample belongs to.
    pub tick: u64,
    /// Simulated time t_k, s.
    pub time_s: f64,
    /// Robot id i (1-based).
    pub robot_id: u32,
    /// How many entries of `neighbours` are valid.
    pub neighbour_count: u32,
    /// q_i(t_k): robot i's pose, world frame.
    pub pose: Pose,
    /// The neighbours j ∈ N_i the sensor saw this tick (a dropped one is left out); only the first
    /// `neighbour_count` are valid.
    pub neighbours: [Neighbour; MAX_NEIGHBOURS],
    /// The heading robot i believes it has, rad (with `[sensing] heading_noise_std_rad`): what it
    /// rotates body-frame displacements into the world frame with. `pose.theta_rad` in the world
    /// frame.
    pub heading_rad: f64,
    /// When the plant published this sample, CLOCK_MONOTONIC ns.
    pub sent_ns: u64,
    /// 1: the run is over, the agent exits. 0: compute the command of `tick`.
    pub stop: u8,
    /// The frame of the displacements: 0 world, 1 robot i's own (`math::sensor::SensorFrame`).
    pub frame: u8,
    /// Explicit padding: these samples are also sent as raw bytes (the benchmark's floor).
    pub _reserved: [u8; 6],
}

impl Sensing {
    /// The valid neighbours.
    pub fn neighbours(&self) -> &[Neighbour] {
        &self.neighbours[..(self.neighbour_count as usize).min(MAX_NEIGHBOURS)]
    }
}
