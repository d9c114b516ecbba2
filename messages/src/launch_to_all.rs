//! The run's parameters, which the launcher puts on a blackboard so that the plant and any agent
//! can join a running system knowing only its domain (and, for an agent, its robot id).

use crate::Pose;
use crate::{MAX_EDGES, MAX_ROBOTS};
use iceoryx2::prelude::*;

/// One edge (i, j) of the formation graph with its desired distance.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, bincode::Encode, bincode::Decode)]
#[type_name("formation::launch_to_all::EdgeSpec")]
#[repr(C)]
pub struct EdgeSpec {
    /// Robot ids (1-based).
    pub i: u32,
    pub j: u32,
    /// d*_ij, m.
    pub distance_m: f64,
}

/// Everything the plant and the agents need of the scenario. The same type crosses hosts (the
/// bridge's run description, bincode of these fields) and is checked there by the launcher's
/// own rules (`scenario::check_run_config`).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, bincode::Encode, bincode::Decode)]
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

/// `[plant]` of the scenario: the model, the dynamic parameters (the dynamic model's, and what an
/// external model is told of the robots) and the external model's step timeout.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, bincode::Encode, bincode::Decode)]
#[type_name("formation::launch_to_all::PlantConfig")]
#[repr(C)]
pub struct PlantConfig {
    /// [`PlantConfig::KINEMATIC`] (a command is the wheels' speed at once),
    /// [`PlantConfig::DYNAMIC`] (`math::dynamics`) or [`PlantConfig::EXTERNAL`] (a program of the
    /// user's answers each step, `plant_to_model`).
    pub model: u8,
    pub _reserved: [u8; 3],
    /// The external model: the longest the plant waits for a step's reply, ms (0 for the others).
    pub step_timeout_ms: u32,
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
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, bincode::Encode, bincode::Decode)]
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
    /// [`SensingConfig::CAMERA`] or [`SensingConfig::RANGE_BEARING`] (`[sensing] model`).
    pub model: u8,
    pub _reserved: [u8; 2],
    /// The range-and-bearing model's range, m (0 for the others).
    pub range_m: f64,
    /// The range-and-bearing model's field of view, centred on the heading, degrees (0 for the
    /// others).
    pub fov_deg: f64,
}

impl PlantConfig {
    /// `model` of the kinematic plant.
    pub const KINEMATIC: u8 = 0;
    /// `model` of the torque-limited dynamic plant.
    pub const DYNAMIC: u8 = 1;
    /// `model` of a model program of the user's (`[plant] model = "external"`).
    pub const EXTERNAL: u8 = 2;
}

impl SensingConfig {
    /// `frame` of world-frame displacements.
    pub const WORLD: u8 = crate::common::frame::WORLD;
    /// `frame` of displacements in robot i's own frame.
    pub const BODY: u8 = crate::common::frame::BODY;
    /// `model` of the camera-like sensor (ideal when it adds nothing to the truth).
    pub const CAMERA: u8 = 0;
    /// `model` of the range-and-bearing sensor: the camera's, blind beyond `range_m` and
    /// outside `fov_deg`.
    pub const RANGE_BEARING: u8 = 1;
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

/// Builders for a unit test of a controller, or any program that needs a configuration
/// without a scenario file: start from [`RunConfig::paper`] and change what the test is about.
/// No `_reserved` field to fill in; the counts follow the slices given.
///
/// ```
/// use messages::Pose;
/// use messages::launch_to_all::RunConfig;
///
/// let c = RunConfig::paper();
/// assert_eq!((c.rate_hz, c.gain, c.robot_count, c.edges().len()), (20.0, 0.15, 3, 3));
///
/// // The same robots with a stronger gain, standing still, at 50 Hz.
/// let c = RunConfig::paper().with_gain(0.3).with_velocity([0.0, 0.0]).with_rate(50.0);
/// assert_eq!(c.dt_s(), 0.02);
///
/// // Two robots 1.5 m apart.
/// let c = RunConfig::paper().with_formation(&[Pose::new(0.0, 0.0, 0.0), Pose::new(3.0, 0.0, 0.0)], &[(1, 2, 1.5)]);
/// assert_eq!((c.robot_count, c.edges()[0].distance_m), (2, 1.5));
///
/// // What robot 2 senses there with an ideal sensor: p_1 − p_2 of the control points.
/// let s = c.ideal_sensing(2, 0);
/// assert_eq!((s.neighbours()[0].id, s.neighbours()[0].displacement_m), (1, [-3.0, 0.0]));
/// ```
impl RunConfig {
    /// The paper's section-4 configuration, as `scenarios/default.toml` gives it (a test in
    /// `launch::offline::samples` keeps the two equal): three Pioneer P3-DX robots (axle track
    /// l = 0.331 m, look-ahead c = l/2, wheel limit v_m = 0.7 m/s) at 20 Hz, K = 0.15,
    /// v* = (0.25, 0.25·√3) m/s, starting at (0, 0, 0), (5, 0, π/2) and (2.2, 5.3, π), the
    /// triangle d*_12 = 1 m, d*_23 = 2 m, d*_13 = √3 m; the plant watchdog holds a missing
    /// command 2 ticks; the kinematic plant (with the P3-DX's dynamic parameters of
    /// `math::dynamics`, unused by it) and an ideal world-frame sensor; socket events;
    /// `launcher_pid` 0.
    pub fn paper() -> Self {
        use math::dynamics;
        let mut initial_poses = [Pose::default(); MAX_ROBOTS];
        initial_poses[..3].copy_from_slice(&[
            Pose::new(0.0, 0.0, 0.0),
            Pose::new(5.0, 0.0, std::f64::consts::FRAC_PI_2),
            Pose::new(2.2, 5.3, std::f64::consts::PI),
        ]);
        let mut edges = [EdgeSpec::default(); MAX_EDGES];
        edges[..3].copy_from_slice(&[
            EdgeSpec { i: 1, j: 2, distance_m: 1.0 },
            EdgeSpec { i: 2, j: 3, distance_m: 2.0 },
            EdgeSpec { i: 1, j: 3, distance_m: 3f64.sqrt() },
        ]);
        Self {
            rate_hz: 20.0,
            gain: 0.15,
            velocity_mps: [0.25, 0.25 * 3f64.sqrt()],
            axle_track_m: 0.331,
            lookahead_m: 0.1655,
            max_wheel_speed_mps: 0.7,
            hold_ticks: 2,
            robot_count: 3,
            edge_count: 3,
            launcher_pid: 0,
            event_kind: EventKind::Socket.code(),
            _reserved: 0,
            initial_poses,
            edges,
            plant: PlantConfig {
                model: PlantConfig::KINEMATIC,
                _reserved: [0; 3],
                step_timeout_ms: 0,
                mass_kg: dynamics::P3DX_MASS_KG,
                yaw_inertia_kgm2: dynamics::box_yaw_inertia(
                    dynamics::P3DX_MASS_KG,
                    dynamics::P3DX_BODY_LENGTH_M,
                    dynamics::P3DX_BODY_WIDTH_M,
                ),
                wheel_radius_m: dynamics::P3DX_WHEEL_RADIUS_M,
                velocity_gain: dynamics::DEFAULT_VELOCITY_GAIN,
                max_torque_nm: dynamics::P3DX_MAX_TORQUE_NM,
                substep_s: dynamics::DEFAULT_SUBSTEP_S,
            },
            sensing: SensingConfig::default(),
        }
    }

    /// The control rate, Hz.
    pub fn with_rate(self, rate_hz: f64) -> Self {
        Self { rate_hz, ..self }
    }

    /// K of eq. (11).
    pub fn with_gain(self, gain: f64) -> Self {
        Self { gain, ..self }
    }

    /// v*, m/s, world frame.
    pub fn with_velocity(self, velocity_mps: [f64; 2]) -> Self {
        Self { velocity_mps, ..self }
    }

    /// The robots' geometry and wheel limit: l, c and v_m, m and m/s.
    pub fn with_robot(self, axle_track_m: f64, lookahead_m: f64, max_wheel_speed_mps: f64) -> Self {
        Self { axle_track_m, lookahead_m, max_wheel_speed_mps, ..self }
    }

    /// The formation: robot i starts at `poses[i − 1]`, and `edges` are (i, j, d*_ij in m).
    ///
    /// # Panics
    /// With more than [`MAX_ROBOTS`] poses or [`MAX_EDGES`] edges (no run has them).
    pub fn with_formation(mut self, poses: &[Pose], edges: &[(u32, u32, f64)]) -> Self {
        assert!(poses.len() <= MAX_ROBOTS, "RunConfig::with_formation: {} robots, at most {MAX_ROBOTS}", poses.len());
        assert!(edges.len() <= MAX_EDGES, "RunConfig::with_formation: {} edges, at most {MAX_EDGES}", edges.len());
        self.initial_poses = [Pose::default(); MAX_ROBOTS];
        self.initial_poses[..poses.len()].copy_from_slice(poses);
        self.edges = [EdgeSpec::default(); MAX_EDGES];
        for (slot, &(i, j, distance_m)) in self.edges.iter_mut().zip(edges) {
            *slot = EdgeSpec { i, j, distance_m };
        }
        self.robot_count = poses.len() as u32;
        self.edge_count = edges.len() as u32;
        self
    }

    /// `[plant]`.
    pub fn with_plant(self, plant: PlantConfig) -> Self {
        Self { plant, ..self }
    }

    /// `[sensing]`.
    pub fn with_sensing(self, sensing: SensingConfig) -> Self {
        Self { sensing, ..self }
    }

    /// What an ideal world-frame sensor sends robot `robot_id` at `tick` (time tick / rate_hz)
    /// when the robots stand at their initial poses: its pose, and for each edge of the
    /// formation that has it, p_j − p_i of the control points (look-ahead c), in the order of
    /// the edges, as the plant's ideal sensor sends them. Change `initial_poses` (or use
    /// [`RunConfig::with_formation`]) to place the robots elsewhere. An id outside
    /// 1..=robot_count gives a sample without a pose or neighbours.
    pub fn ideal_sensing(&self, robot_id: u32, tick: u64) -> crate::plant_to_agent::Sensing {
        use crate::plant_to_agent::Sensing;
        let poses = self.initial_poses();
        let point = |p: &Pose| math::kinematics::control_point(&math::Pose::from(*p), self.lookahead_m);
        let mut s = Sensing::of_robot(robot_id).at(tick, tick as f64 / self.rate_hz);
        let Some(me) = (robot_id as usize).checked_sub(1).and_then(|i| poses.get(i)) else {
            return s;
        };
        s = s.with_pose(*me);
        let here = point(me);
        for e in self.edges() {
            let other = if e.i == robot_id {
                e.j
            } else if e.j == robot_id {
                e.i
            } else {
                continue;
            };
            if let Some(p) = (other as usize).checked_sub(1).and_then(|i| poses.get(i)) {
                let d = point(p) - here;
                s = s.with_neighbour(other, [d.x, d.y], e.distance_m);
            }
        }
        s
    }
}
