//! The camera-like sensor (`[sensing]`, `math::sensor`): displacements with Gaussian noise,
//! measured `delay_ticks` ago, sometimes missing, in the world frame or in robot i's own frame
//! (with a noisy heading to rotate them back).

use super::{Reading, Scene, Sense};
use math::Pose;
use math::kinematics::control_point;
use math::sensor::{self, History, SensorFrame, SensorParams};
use messages::MAX_NEIGHBOURS;
use messages::plant_to_agent::Neighbour;

#[derive(Debug, Clone)]
pub struct Camera {
    params: SensorParams,
    /// The poses of the last `delay_ticks + 1` ticks.
    history: History<Vec<Pose>>,
}

impl Camera {
    pub fn new(params: SensorParams, initial: &[Pose]) -> Self {
        let mut history = History::new(params.delay_ticks);
        history.push(initial.to_vec());
        Self { params, history }
    }
}

impl Camera {
    /// What robot `id` reports at tick `tick` of the neighbours `seen` keeps (given p_j − p_i in
    /// the world frame and robot i's heading, both at the time of measurement); the others are
    /// missing from the sample, as a dropped one is.
    pub fn read_seen(
        &self,
        scene: &Scene<'_>,
        id: u32,
        tick: u64,
        seen: impl Fn(nalgebra::Vector2<f64>, f64) -> bool,
    ) -> Reading {
        let i = id as usize - 1;
        let mut neighbours = [Neighbour::default(); MAX_NEIGHBOURS];
        let mut count = 0;
        let then = match self.history.delayed() {
            Some(p) if self.params.delay_ticks > 0 => &p[..],
            _ => scene.poses,
        };
        let c = scene.lookahead_m;
        let p_i = control_point(&then[i], c);
        for &(j, d) in scene.neighbours[i].iter().take(MAX_NEIGHBOURS) {
            let world = control_point(&then[j as usize - 1], c) - p_i;
            if !seen(world, then[i].theta_rad) {
                continue;
            }
            if let Some(m) = sensor::measure(&self.params, tick, id, j, world, then[i].theta_rad) {
                neighbours[count] =
                    Neighbour { id: j, _reserved: 0, displacement_m: [m.x, m.y], desired_distance_m: d };
                count += 1;
            }
        }
        let theta = scene.poses[i].theta_rad;
        let heading_rad = match self.params.frame {
            SensorFrame::World => theta,
            SensorFrame::Body => sensor::measured_heading(&self.params, tick, id, theta),
        };
        Reading { neighbours, count, heading_rad }
    }
}

impl Sense for Camera {
    fn frame(&self) -> SensorFrame {
        self.params.frame
    }

    fn read(&self, scene: &Scene<'_>, id: u32, tick: u64) -> Reading {
        self.read_seen(scene, id, tick, |_, _| true)
    }

    fn record(&mut self, poses: &[Pose]) {
        if self.params.delay_ticks > 0 {
            self.history.push(poses.to_vec());
        }
    }
}
