//! The run's configuration as the launcher publishes it, built from a valid scenario.

use crate::spec::Scenario;
use messages::launch_to_all::{EdgeSpec, RunConfig, SensingConfig};
use messages::{MAX_EDGES, MAX_ROBOTS};

impl Scenario {
    /// The run's parameters as the launcher publishes them (the scenario must be valid).
    pub fn run_config(&self, launcher_pid: u32) -> RunConfig {
        let mut initial_poses = [messages::Pose::default(); MAX_ROBOTS];
        for (i, p) in initial_poses.iter_mut().enumerate().take(self.robots.len()) {
            *p = self.initial_pose(i).into();
        }
        let mut edges = [EdgeSpec::default(); MAX_EDGES];
        for (slot, e) in edges.iter_mut().zip(&self.edges) {
            let (i, j) = (e.between[0].min(e.between[1]), e.between[0].max(e.between[1]));
            *slot = EdgeSpec { i, j, distance_m: e.distance };
        }
        RunConfig {
            rate_hz: self.rate_hz,
            gain: self.gain,
            velocity_mps: self.velocity,
            axle_track_m: self.robot.axle_track,
            lookahead_m: self.robot.lookahead_m(),
            max_wheel_speed_mps: self.robot.max_wheel_speed,
            hold_ticks: self.hold_ticks,
            robot_count: self.robots.len() as u32,
            edge_count: self.edges.len() as u32,
            launcher_pid,
            event_kind: self.events.unwrap_or_default().code(),
            _reserved: 0,
            initial_poses,
            edges,
            plant: self.plant.wire(self.robot.axle_track),
            sensing: SensingConfig::from_model(&self.sensing.model(), &self.sensing.params()),
        }
    }
}
