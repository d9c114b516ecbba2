//! The ideal sensor: the true world-frame displacements p_j − p_i of now, for every neighbour.

use super::{Reading, Scene, Sense};
use math::Pose;
use math::kinematics::control_point;
use math::sensor::SensorFrame;
use messages::MAX_NEIGHBOURS;
use messages::plant_to_agent::Neighbour;

#[derive(Debug, Clone, Copy, Default)]
pub struct Ideal;

impl Sense for Ideal {
    fn frame(&self) -> SensorFrame {
        SensorFrame::World
    }

    fn read(&self, scene: &Scene<'_>, id: u32, _tick: u64) -> Reading {
        let i = id as usize - 1;
        let mut neighbours = [Neighbour::default(); MAX_NEIGHBOURS];
        let mut count = 0;
        let p_i = control_point(&scene.poses[i], scene.lookahead_m);
        for (slot, &(j, d)) in neighbours.iter_mut().zip(&scene.neighbours[i]) {
            let disp = control_point(&scene.poses[j as usize - 1], scene.lookahead_m) - p_i;
            *slot = Neighbour { id: j, _reserved: 0, displacement_m: [disp.x, disp.y], desired_distance_m: d };
            count += 1;
        }
        Reading { neighbours, count, heading_rad: scene.poses[i].theta_rad }
    }

    fn record(&mut self, _poses: &[Pose]) {}
}
