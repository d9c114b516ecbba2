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

impl Neighbour {
    /// Neighbour `id` at `displacement_m` (p_j − p_i, m, in the sample's frame) with the desired
    /// distance `desired_distance_m`, m.
    pub fn new(id: u32, displacement_m: [f64; 2], desired_distance_m: f64) -> Self {
        Self { id, _reserved: 0, displacement_m, desired_distance_m }
    }
}

/// Builders for a sample in a unit test of a controller: start from [`Sensing::of_robot`] (or
/// `Sensing::default()`) and set only what the test is about; the rest stays zero (tick 0 at
/// 0 s, the world frame, no neighbours, `stop` 0), and there is no `_reserved` to fill in.
///
/// ```
/// use messages::Pose;
/// use messages::plant_to_agent::Sensing;
///
/// // Robot 2 at tick 10 (0.5 s), at (5, 0) heading +y, neighbour 1 at p_1 − p_2 = (−5, −0.1655)
/// // (control points) with d*_21 = 1 m and neighbour 3 with d*_23 = 2 m.
/// let s = Sensing::of_robot(2)
///     .at(10, 0.5)
///     .with_pose(Pose::new(5.0, 0.0, std::f64::consts::FRAC_PI_2))
///     .with_neighbour(1, [-5.0, -0.1655], 1.0)
///     .with_neighbour(3, [-2.8, 5.1345], 2.0);
/// assert_eq!((s.robot_id, s.tick, s.time_s), (2, 10, 0.5));
/// assert_eq!(s.neighbours().len(), 2);
/// assert_eq!(s.neighbours()[1].id, 3);
/// // In the world frame the heading the robot believes is its pose's.
/// assert_eq!(s.heading_rad, s.pose.theta_rad);
///
/// // A body-frame reading with a heading that is off by 0.01 rad.
/// let b = s.in_body_frame().with_heading(s.pose.theta_rad + 0.01);
/// assert_eq!(b.frame, messages::common::frame::BODY);
/// ```
impl Sensing {
    /// Robot `robot_id`'s sample (1-based): tick 0 at 0 s, at the origin heading +x, no
    /// neighbours, world frame.
    pub fn of_robot(robot_id: u32) -> Self {
        Self { robot_id, ..Self::default() }
    }

    /// The sample of tick `tick` at simulated time `time_s`, s.
    pub fn at(self, tick: u64, time_s: f64) -> Self {
        Self { tick, time_s, ..self }
    }

    /// The robot's pose (world frame); the heading it believes it has becomes `pose.theta_rad`
    /// (set another with [`Sensing::with_heading`] after this).
    pub fn with_pose(self, pose: crate::Pose) -> Self {
        Self { pose, heading_rad: pose.theta_rad, ..self }
    }

    /// The heading the robot believes it has, rad (body-frame sensing with heading noise).
    pub fn with_heading(self, heading_rad: f64) -> Self {
        Self { heading_rad, ..self }
    }

    /// Displacements in robot i's own frame (`frame` 1) instead of the world frame.
    pub fn in_body_frame(self) -> Self {
        Self { frame: crate::common::frame::BODY, ..self }
    }

    /// One more neighbour: `id` at `displacement_m` = p_j − p_i (control points, m, in the
    /// sample's frame) with desired distance `desired_distance_m`, m.
    ///
    /// # Panics
    /// When the sample already holds [`MAX_NEIGHBOURS`] neighbours (a test that builds a sample
    /// no sensor can send).
    pub fn with_neighbour(mut self, id: u32, displacement_m: [f64; 2], desired_distance_m: f64) -> Self {
        let n = self.neighbour_count as usize;
        assert!(
            n < MAX_NEIGHBOURS,
            "Sensing::with_neighbour: neighbour {id} would be number {}, at most {MAX_NEIGHBOURS} fit",
            n + 1
        );
        self.neighbours[n] = Neighbour::new(id, displacement_m, desired_distance_m);
        self.neighbour_count += 1;
        self
    }
}
