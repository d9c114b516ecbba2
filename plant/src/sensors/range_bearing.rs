//! The range-and-bearing sensor (`[sensing] model = "range_bearing"`, `math::sensor::FieldOfView`):
//! the camera-like sensor's readings (noise, delay, dropout, frame), blind beyond `range_m` and
//! outside `fov_deg` centred on robot i's heading. A neighbour it does not see is missing from
//! the sample, as a dropped one is; whether it is seen is decided on the true poses of the time
//! of measurement.

use super::{Camera, Reading, Scene, Sense};
use math::Pose;
use math::sensor::{FieldOfView, SensorFrame, SensorParams};

#[derive(Debug, Clone)]
pub struct RangeBearing {
    camera: Camera,
    view: FieldOfView,
}

impl RangeBearing {
    pub fn new(view: FieldOfView, params: SensorParams, initial: &[Pose]) -> Self {
        Self { camera: Camera::new(params, initial), view }
    }
}

impl Sense for RangeBearing {
    fn frame(&self) -> SensorFrame {
        self.camera.frame()
    }

    fn read(&self, scene: &Scene<'_>, id: u32, tick: u64) -> Reading {
        self.camera.read_seen(scene, id, tick, |world, heading| self.view.sees(world, heading))
    }

    fn record(&mut self, poses: &[Pose]) {
        self.camera.record(poses);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Robot 1 at the origin heading +x; robot 2 1.5 m ahead, robot 3 1.5 m behind, robot 4 5 m
    /// ahead: all neighbours of robot 1.
    fn scene_poses() -> Vec<Pose> {
        vec![
            Pose { x_m: 0.0, y_m: 0.0, theta_rad: 0.0 },
            Pose { x_m: 1.5, y_m: 0.0, theta_rad: 0.0 },
            Pose { x_m: -1.5, y_m: 0.0, theta_rad: 0.0 },
            Pose { x_m: 5.0, y_m: 0.0, theta_rad: 0.0 },
        ]
    }

    fn ids(r: &Reading) -> Vec<u32> {
        r.neighbours[..r.count].iter().map(|n| n.id).collect()
    }

    #[test]
    fn hides_the_neighbours_behind_and_beyond_range() {
        let poses = scene_poses();
        let neighbours = vec![vec![(2, 1.0), (3, 1.0), (4, 1.0)], vec![], vec![], vec![]];
        let scene = Scene { poses: &poses, neighbours: &neighbours, lookahead_m: 0.0 };
        let view = FieldOfView { range_m: 3.0, fov_deg: 90.0 };
        let s = RangeBearing::new(view, SensorParams::default(), &poses);
        let r = s.read(&scene, 1, 0);
        assert_eq!(ids(&r), [2], "in front within range: present; behind or beyond range: missing");
        assert_eq!(r.neighbours[0].displacement_m, [1.5, 0.0]);
        // Turned around, robot 1 sees the one behind instead.
        let mut turned = poses.clone();
        turned[0].theta_rad = std::f64::consts::PI;
        let scene = Scene { poses: &turned, ..scene };
        assert_eq!(ids(&s.read(&scene, 1, 0)), [3]);
        // The camera alone reports all three.
        let camera = Camera::new(SensorParams::default(), &poses);
        assert_eq!(ids(&camera.read(&scene, 1, 0)), [2, 3, 4]);
        // A full circle and a long range see everything.
        let all = RangeBearing::new(FieldOfView { range_m: 10.0, fov_deg: 360.0 }, SensorParams::default(), &poses);
        assert_eq!(ids(&all.read(&scene, 1, 0)), [2, 3, 4]);
    }
}
