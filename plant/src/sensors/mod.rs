//! Sensor models: what robot i's sensor reports of its neighbours each tick. A model is one file
//! here implementing [`Sense`] and one variant of [`Sensor`]; [`Sensor::new`] picks it from the
//! run's `[sensing] model` and parameters.

mod camera;
mod ideal;
mod range_bearing;

pub use camera::Camera;
pub use ideal::Ideal;
pub use range_bearing::RangeBearing;

use math::Pose;
use math::sensor::{SensorFrame, SensorParams};
use messages::MAX_NEIGHBOURS;
use messages::convert::SensorModel;
use messages::plant_to_agent::Neighbour;

/// What the sensors look at: the robots now, and the formation graph.
#[derive(Debug, Clone, Copy)]
pub struct Scene<'a> {
    /// Every robot's pose at t_k, world frame.
    pub poses: &'a [Pose],
    /// Robot i's neighbours (id, d*_ij) at index i.
    pub neighbours: &'a [Vec<(u32, f64)>],
    /// c, the look-ahead of the control points, m.
    pub lookahead_m: f64,
}

/// What robot `id`'s sensor reports at one tick.
#[derive(Debug, Clone, Copy)]
pub struct Reading {
    pub neighbours: [Neighbour; MAX_NEIGHBOURS],
    pub count: usize,
    /// The heading the robot believes it has, rad (its true one for a world-frame sensor).
    pub heading_rad: f64,
}

/// One sensor model.
pub trait Sense {
    /// The frame of the reported displacements.
    fn frame(&self) -> SensorFrame;
    /// What robot `id` (1-based) reports at tick `tick`.
    fn read(&self, scene: &Scene<'_>, id: u32, tick: u64) -> Reading;
    /// Called after every tick with the poses at t_{k+1} (a delayed sensor keeps them).
    fn record(&mut self, poses: &[Pose]);
}

/// The sensor models this build has.
#[derive(Debug, Clone)]
pub enum Sensor {
    Ideal(Ideal),
    Camera(Camera),
    RangeBearing(RangeBearing),
}

impl Sensor {
    /// The run's model: for the camera, the ideal sensor when `params` add nothing to the
    /// truth, else the camera-like one.
    pub fn new(model: &SensorModel, params: SensorParams, initial: &[Pose]) -> Self {
        match model {
            SensorModel::Camera if params.is_ideal() => Self::Ideal(Ideal),
            SensorModel::Camera => Self::Camera(Camera::new(params, initial)),
            SensorModel::RangeBearing(view) => Self::RangeBearing(RangeBearing::new(*view, params, initial)),
        }
    }

    pub fn sense(&self) -> &dyn Sense {
        match self {
            Self::Ideal(s) => s,
            Self::Camera(s) => s,
            Self::RangeBearing(s) => s,
        }
    }

    pub fn sense_mut(&mut self) -> &mut dyn Sense {
        match self {
            Self::Ideal(s) => s,
            Self::Camera(s) => s,
            Self::RangeBearing(s) => s,
        }
    }
}
