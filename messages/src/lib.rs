//! The samples the processes exchange over iceoryx2, one module per direction, and their
//! conversions to the parameters of the math ([`convert`]).
//!
//! Every type is `#[repr(C)]`, [`ZeroCopySend`](iceoryx2::prelude::ZeroCopySend) and carries an
//! explicit `#[type_name]`, so that processes built separately (and the Python package in
//! `python/`, whose layout a test pins) agree on the layout. Physical quantities are f64 in SI
//! units, named with their unit; frames are said in the doc comments. Time stamps (`*_ns`) are
//! CLOCK_MONOTONIC nanoseconds, comparable across the processes of one machine.
//!
//! ```
//! use messages::{MAX_ROBOTS, MAX_EDGES, MAX_NEIGHBOURS};
//! assert_eq!(MAX_EDGES, MAX_ROBOTS * MAX_NEIGHBOURS / 2);
//! ```

pub mod agent_to_plant;
pub mod common;
pub mod convert;
pub mod ids;
pub mod launch_to_all;
pub mod launch_to_plant;
pub mod plant_to_agent;
pub mod plant_to_launch;
pub mod plant_to_model;

pub use common::{Pose, WheelSpeeds};
pub use ids::{RobotId, UnknownRobot};

/// The largest formation the message types are sized for.
pub const MAX_ROBOTS: usize = 16;
/// The most neighbours one robot can have (every other robot).
pub const MAX_NEIGHBOURS: usize = MAX_ROBOTS - 1;
/// The most edges a formation can have (the complete graph on [`MAX_ROBOTS`]).
pub const MAX_EDGES: usize = MAX_ROBOTS * (MAX_ROBOTS - 1) / 2;
