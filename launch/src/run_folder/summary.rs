//! `summary.json`: the [`Summary`] of a recording, computed frame by frame by a [`Tally`] in
//! constant memory, so that a run of any length is summarized from a stream of frames.

use crate::run_folder::counts::Robustness;
use crate::run_folder::recording::{Event, FrameRecord, Header, Mode};
use messages::RobotId;
use messages::plant_to_launch::CommandSource;
use serde::{Deserialize, Serialize};

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub scenario: String,
    pub program_version: String,
    pub mode: String,
    pub rate_hz: f64,
    pub duration_s: f64,
    /// Frames recorded.
    pub ticks: u64,
    /// Frames a complete run records: duration·rate + 1.
    pub expected_ticks: u64,
    /// Every tick 0..=N recorded exactly once, in order.
    pub complete: bool,
    pub settle_tolerance_m: f64,
    pub settled: bool,
    /// The first t from which every |e_ij| stays below the tolerance to the end; null if never.
    pub settling_time_s: Option<f64>,
    pub initial_max_error_m: f64,
    pub final_max_error_m: f64,
    /// Mean forward speed (v_L + v_R)/2 of the robots at the last tick, m/s.
    pub final_speed_mps: f64,
    /// Largest |v_L|, |v_R| applied over the run, m/s.
    pub max_wheel_speed_mps: f64,
    /// `kinematic`, `dynamic` or `external` (`[plant] model`).
    pub plant: String,
    /// Largest |τ| of any wheel at any tick, N·m (0 for the kinematic plant).
    pub max_torque_nm: f64,
    /// Commands missing at their deadline (held or stopped), all robots.
    pub late_commands: u64,
    /// The same per robot, robot i at index i − 1.
    pub late_commands_per_robot: Vec<u64>,
    /// Ticks on which the plant held a robot's last command, per robot.
    pub held_ticks_per_robot: Vec<u64>,
    /// Ticks on which the plant's watchdog stopped a robot, per robot.
    pub stopped_ticks_per_robot: Vec<u64>,
    /// Ticks on which the plant refused a robot's command (not finite, or another robot's id),
    /// per robot; counted in `late_commands` too.
    pub rejected_commands_per_robot: Vec<u64>,
    /// Times the launcher restarted each robot's agent.
    pub restarts: Vec<u64>,
    /// Times each robot's agent exited (killed, crashed or ended).
    pub agent_exits: Vec<u64>,
    /// Per robot, 1 when the launcher gave its agent up: it exited again after `max_restarts`
    /// restarts, so the robot stood still from then on (the run then exits 1).
    pub given_up: Vec<u64>,
    /// The robots not driven by their controller over the run's last second: fewer than half of
    /// its ticks (of the last `rate_hz` recorded, or of all if fewer) had a fresh command (the
    /// run then exits 1: docs/supervision.md, "Exit codes").
    pub not_driven_at_end: Vec<u32>,
    /// `overruns` and `hangs` (see [`crate::run_folder::counts`]).
    #[serde(flatten)]
    pub robustness: crate::run_folder::counts::Robustness,
    /// With a `shape`: RMS distance, m, of the control points at the last tick to the shape after
    /// the best rotation, translation and reflection. Null without a shape.
    pub shape_error_m: Option<f64>,
    /// What drove each robot, robot 1 first: `agent` (ours), or the argv of the user's program
    /// joined with spaces.
    pub agents: Vec<String>,
}

/// Per-robot counts, robot i at index i − 1.
#[derive(Debug, Clone, Default)]
struct Counts {
    held: Vec<u64>,
    stopped: Vec<u64>,
    rejected: Vec<u64>,
    restarts: Vec<u64>,
    exits: Vec<u64>,
    given_up: Vec<u64>,
}

/// The summary so far: fed one frame at a time with [`Tally::push`], read with [`Tally::finish`].
#[derive(Debug, Clone)]
pub struct Tally {
    frames: u64,
    /// Every frame so far had its index as its tick.
    in_order: bool,
    /// The robots of the first frame: the counts cover those.
    robots: usize,
    counts: Counts,
    max_wheel_mps: f64,
    max_torque_nm: f64,
    /// Overruns and hangs, fed frame by frame too.
    robustness: Robustness,
    mode: Mode,
    rate_hz: f64,
    initial_max_error_m: Option<f64>,
    /// The frame after the last one with some |e_ij| ≥ tolerance: `Some(time)` while every frame
    /// since stayed inside, `None` after a frame outside (or before the first frame).
    inside_since_s: Option<f64>,
    /// The last frame (its robots for the final speed and the shape error).
    last: Option<FrameRecord>,
    /// Per robot, whether its command was fresh in each of the last ticks (at most one second's
    /// worth, the newest last).
    recent_fresh: std::collections::VecDeque<Vec<bool>>,
    tolerance_m: f64,
}

impl Tally {
    /// An empty tally for a recording with this header.
    pub fn new(header: &Header) -> Self {
        Self {
            frames: 0,
            in_order: true,
            robots: 0,
            counts: Counts::default(),
            max_wheel_mps: 0.0,
            max_torque_nm: 0.0,
            robustness: Robustness::default(),
            mode: header.mode,
            rate_hz: header.scenario.rate_hz,
            initial_max_error_m: None,
            inside_since_s: None,
            last: None,
            recent_fresh: std::collections::VecDeque::new(),
            tolerance_m: header.scenario.settle_tolerance,
        }
    }

    /// Counts frame `f`, the next of the recording.
    pub fn push(&mut self, f: &FrameRecord) {
        if self.frames == 0 {
            self.robots = f.robots.len();
            let zeros = vec![0u64; self.robots];
            self.counts = Counts {
                held: zeros.clone(),
                stopped: zeros.clone(),
                rejected: zeros.clone(),
                restarts: zeros.clone(),
                exits: zeros.clone(),
                given_up: zeros,
            };
            self.initial_max_error_m = Some(f.max_abs_error_m());
            self.robustness = Robustness::new(self.robots);
        }
        self.in_order &= f.tick == self.frames;
        let n = self.robots;
        for (i, r) in f.robots.iter().enumerate().take(n) {
            match r.source() {
                CommandSource::Fresh => {}
                CommandSource::Held => self.counts.held[i] += 1,
                CommandSource::Stopped => self.counts.stopped[i] += 1,
                CommandSource::Rejected => self.counts.rejected[i] += 1,
            }
            self.max_wheel_mps = self.max_wheel_mps.max(r.applied.max_abs_mps());
            self.max_torque_nm = self.max_torque_nm.max(r.torque_nm[0].abs()).max(r.torque_nm[1].abs());
        }
        for e in &f.events {
            let (counter, robot) = match e {
                Event::AgentRestarted { robot, .. } => (&mut self.counts.restarts, *robot),
                Event::AgentExited { robot, .. } => (&mut self.counts.exits, *robot),
                Event::RestartsExhausted { robot, .. } => (&mut self.counts.given_up, *robot),
                _ => continue,
            };
            if let Some(c) = RobotId::new(robot, n as u32).ok().and_then(|id| counter.get_mut(id.index())) {
                *c += 1;
            }
        }
        self.robustness.add(f, self.mode, self.rate_hz);
        // Settled from the first frame after the last one outside the band.
        if f.max_abs_error_m() >= self.tolerance_m {
            self.inside_since_s = None;
        } else if self.inside_since_s.is_none() {
            self.inside_since_s = Some(f.time_s);
        }
        let window = (self.rate_hz.round() as usize).max(1);
        if self.recent_fresh.len() == window {
            self.recent_fresh.pop_front();
        }
        self.recent_fresh.push_back(f.robots.iter().take(n).map(|r| r.source() == CommandSource::Fresh).collect());
        self.frames += 1;
        self.last = Some(f.clone());
    }

    /// Frames counted so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// The summary of the frames pushed, for the recording with `header`.
    pub fn finish(&self, header: &Header) -> Summary {
        let s = &header.scenario;
        let expected = s.last_tick(header.duration_s) + 1;
        let c = &self.counts;
        let late: Vec<u64> = (0..self.robots).map(|i| c.held[i] + c.stopped[i] + c.rejected[i]).collect();
        let last = self.last.as_ref();
        Summary {
            scenario: s.name().to_string(),
            program_version: header.program_version.clone(),
            mode: header.mode.as_str().to_string(),
            rate_hz: s.rate_hz,
            duration_s: header.duration_s,
            ticks: self.frames,
            expected_ticks: expected,
            complete: self.frames == expected && self.in_order,
            settle_tolerance_m: self.tolerance_m,
            settled: self.inside_since_s.is_some(),
            settling_time_s: self.inside_since_s,
            initial_max_error_m: self.initial_max_error_m.unwrap_or(f64::NAN),
            final_max_error_m: last.map_or(f64::NAN, FrameRecord::max_abs_error_m),
            final_speed_mps: last.map_or(f64::NAN, FrameRecord::mean_speed_mps),
            max_wheel_speed_mps: self.max_wheel_mps,
            plant: s.plant.model.as_str().to_string(),
            max_torque_nm: self.max_torque_nm,
            late_commands: late.iter().sum(),
            late_commands_per_robot: late,
            held_ticks_per_robot: c.held.clone(),
            stopped_ticks_per_robot: c.stopped.clone(),
            rejected_commands_per_robot: c.rejected.clone(),
            restarts: c.restarts.clone(),
            agent_exits: c.exits.clone(),
            given_up: c.given_up.clone(),
            not_driven_at_end: (0..self.robots)
                .filter(|&i| {
                    let fresh = self.recent_fresh.iter().filter(|t| t.get(i).copied().unwrap_or(false)).count();
                    2 * fresh < self.recent_fresh.len()
                })
                .map(|i| i as u32 + 1)
                .collect(),
            robustness: self.robustness.clone(),
            shape_error_m: s.shape_points().zip(last).map(|(shape, f)| {
                let c = s.robot.lookahead_m();
                let pts: Vec<_> = f.robots.iter().map(|r| math::kinematics::control_point(&r.pose.into(), c)).collect();
                math::rigidity::shape_error(&pts, &shape)
            }),
            agents: s
                .robots
                .iter()
                .map(|r| r.agent.as_ref().map_or_else(|| "agent".to_string(), |a| a.join(" ")))
                .collect(),
        }
    }
}
