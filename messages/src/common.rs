//! Value types that several messages carry: a robot's pose, a pair of wheel speeds, and the codes
//! of the frame a sensing sample's displacements are in.

use iceoryx2::prelude::*;
use serde::{Deserialize, Serialize};

/// A robot's pose: the mid-point of its wheel axle and its heading, world frame.
#[derive(
    Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, ZeroCopySend, bincode::Encode, bincode::Decode,
)]
#[type_name("formation::Pose")]
#[repr(C)]
pub struct Pose {
    /// x of the axle mid-point, m, world frame.
    pub x_m: f64,
    /// y of the axle mid-point, m, world frame.
    pub y_m: f64,
    /// Heading, rad, counter-clockwise from the world x axis, in (−π, π].
    pub theta_rad: f64,
}

impl Pose {
    pub fn new(x_m: f64, y_m: f64, theta_rad: f64) -> Self {
        Self { x_m, y_m, theta_rad }
    }
}

/// Linear speeds of the two driving wheels, m/s (positive drives the robot forwards).
#[derive(
    Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, ZeroCopySend, bincode::Encode, bincode::Decode,
)]
#[type_name("formation::WheelSpeeds")]
#[repr(C)]
pub struct WheelSpeeds {
    /// Left wheel, m/s.
    pub left_mps: f64,
    /// Right wheel, m/s.
    pub right_mps: f64,
}

impl WheelSpeeds {
    pub const ZERO: Self = Self { left_mps: 0.0, right_mps: 0.0 };

    pub fn new(left_mps: f64, right_mps: f64) -> Self {
        Self { left_mps, right_mps }
    }

    /// Forward speed of the axle mid-point, m/s ([`math::WheelSpeeds::forward_mps`]).
    pub fn forward_mps(&self) -> f64 {
        math::WheelSpeeds::from(*self).forward_mps()
    }

    /// The larger of |v_L| and |v_R|, m/s ([`math::WheelSpeeds::max_abs_mps`]).
    pub fn max_abs_mps(&self) -> f64 {
        math::WheelSpeeds::from(*self).max_abs_mps()
    }
}

/// The wire codes of the frame a sensing sample's displacements are in (`Sensing::frame`,
/// `SensingConfig::frame`).
pub mod frame {
    /// Displacements in the world frame.
    pub const WORLD: u8 = 0;
    /// Displacements in robot i's own frame.
    pub const BODY: u8 = 1;
}
