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
    /// How the run's iceoryx2 events wake a process ([`EventKind::code`]): 0 unix datagram
    /// sockets (iceoryx2's default, every client can join), 1 futex words in shared memory. A
    /// process that cannot speak the run's kind refuses to join, saying so.
    pub event_kind: u32,
    pub _reserved: u32,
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

/// How a run's iceoryx2 events wake the process they notify.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EventKind {
    /// Unix datagram sockets, iceoryx2's default: every iceoryx2 client (the Python agents,
    /// iceoryx2's own tools) can join, and listeners can be multiplexed in a WaitSet.
    #[default]
    Socket,
    /// A futex word in the listener's shared memory (`ipc::futex_event`): a wake-up only when
    /// the listener sleeps, timed waits without polling; no file descriptor, so no WaitSet, and
    /// only processes built with this system's `ipc` crate can join.
    Futex,
}

/// An event-kind code this build does not know (a launcher newer than the process).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("event kind {code} is not one this build knows (0 socket, 1 futex)")]
pub struct UnknownEventKind {
    pub code: u32,
}

impl EventKind {
    pub const ALL: [EventKind; 2] = [EventKind::Socket, EventKind::Futex];

    /// The name on command lines, in scenarios and in reports.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Socket => "socket",
            Self::Futex => "futex",
        }
    }

    /// The code in [`RunConfig::event_kind`].
    pub const fn code(self) -> u32 {
        match self {
            Self::Socket => 0,
            Self::Futex => 1,
        }
    }

    pub fn from_code(code: u32) -> Result<Self, UnknownEventKind> {
        Self::ALL.into_iter().find(|k| k.code() == code).ok_or(UnknownEventKind { code })
    }
}

impl std::fmt::Display for EventKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for EventKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|k| k.as_str() == s)
            .ok_or_else(|| format!("`{s}` is not an event kind: use socket or futex"))
    }
}

impl RunConfig {
    /// The run's event kind.
    pub fn events(&self) -> Result<EventKind, UnknownEventKind> {
        EventKind::from_code(self.event_kind)
    }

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
