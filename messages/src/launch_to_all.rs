//! The run's parameters, which the launcher puts on a blackboard so that the plant and any agent
//! can join a running system knowing only its domain (and, for an agent, its robot id).

use crate::Pose;
use crate::{MAX_EDGES, MAX_ROBOTS};
use iceoryx2::prelude::*;

/// One edge (i, j) of the formation graph with its desired distance.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("formation::launch_to_all::EdgeSpec")]
#[repr(C)]
pub struct EdgeSpec {
    /// Robot ids (1-based).
    pub i: u32,
    pub j: u32,
    /// d*_ij, m.
    pub distance_m: f64,
}

/// Everything the plant and the agents need of the scenario.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("formation::launch_to_all::RunConfig")]
#[repr(C)]
pub struct RunConfig {
    /// Control cycle, Hz (dt = 1 / rate_hz).
    pub rate_hz: f64,
    /// K of eq. (11), 1/m² · 1/s (ρ_ij has units 1/s).
    pub gain: f64,
    /// v*, the common desired velocity, m/s, world frame.
    pub velocity_mps: [f64; 2],
    /// l, distance between the driving wheels, m.
    pub axle_track_m: f64,
    /// c, look-ahead of the control point ahead of the axle mid-point, m.
    pub lookahead_m: f64,
    /// v_m, the largest wheel speed, m/s.
    pub max_wheel_speed_mps: f64,
    /// Plant watchdog: ticks a missing command is replaced by the last one before the robot stops.
    pub hold_ticks: u32,
    /// Number of robots; ids are 1..=robot_count.
    pub robot_count: u32,
    /// Valid entries of `edges`.
    pub edge_count: u32,
    /// Process id of the launcher that owns the run.
    pub launcher_pid: u32,
    /// q_i(0) of robot i at `initial_poses[i - 1]`, world frame.
    pub initial_poses: [Pose; MAX_ROBOTS],
    /// The formation graph.
    pub edges: [EdgeSpec; MAX_EDGES],
    /// How the plant moves the robots (`[plant]`).
    pub plant: PlantConfig,
    /// What each robot's sensor reports (`[sensing]`).
    pub sensing: SensingConfig,
}

/// `[plant]` of the scenario: the model and the dynamic model's parameters.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("formation::launch_to_all::PlantConfig")]
#[repr(C)]
pub struct PlantConfig {
    /// [`PlantConfig::KINEMATIC`] (a command is the wheels' speed at once) or
    /// [`PlantConfig::DYNAMIC`] (`math::dynamics`).
    pub model: u8,
    pub _reserved: [u8; 7],
    /// m, kg.
    pub mass_kg: f64,
    /// I about the axle mid-point, kg·m².
    pub yaw_inertia_kgm2: f64,
    /// r, m.
    pub wheel_radius_m: f64,
    /// k_v, N·m per rad/s of wheel-speed error.
    pub velocity_gain: f64,
    /// τ_max per wheel, N·m.
    pub max_torque_nm: f64,
    /// Longest dynamics sub-step, s.
    pub substep_s: f64,
}

/// `[sensing]` of the scenario.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("formation::launch_to_all::SensingConfig")]
#[repr(C)]
pub struct SensingConfig {
    /// σ per displacement component, m.
    pub noise_std_m: f64,
    /// Probability that a neighbour is missing from a sample.
    pub dropout: f64,
    /// σ of the heading the agent rotates body-frame readings with, rad.
    pub heading_noise_std_rad: f64,
    pub seed: u64,
    /// Ticks between measurement and report.
    pub delay_ticks: u32,
    /// 0: world frame; 1: robot i's frame ([`SensorFrame`]).
    pub frame: u8,
    pub _reserved: [u8; 3],
}

impl PlantConfig {
    /// `model` of the kinematic plant.
    pub const KINEMATIC: u8 = 0;
    /// `model` of the torque-limited dynamic plant.
    pub const DYNAMIC: u8 = 1;
}

impl SensingConfig {
    /// `frame` of world-frame displacements.
    pub const WORLD: u8 = 0;
    /// `frame` of displacements in robot i's own frame.
    pub const BODY: u8 = 1;
}

impl RunConfig {
    pub fn edges(&self) -> &[EdgeSpec] {
        &self.edges[..(self.edge_count as usize).min(MAX_EDGES)]
    }

    pub fn initial_poses(&self) -> &[Pose] {
        &self.initial_poses[..(self.robot_count as usize).min(MAX_ROBOTS)]
    }

    /// dt = 1 / rate_hz, s.
    pub fn dt_s(&self) -> f64 {
        1.0 / self.rate_hz
    }
}
