//! The samples the processes exchange over iceoryx2, one module per direction.
//!
//! Every type is `#[repr(C)]`, [`ZeroCopySend`](iceoryx2::prelude::ZeroCopySend) and carries an
//! explicit `#[type_name]`, so that processes built separately agree on the layout. Physical
//! quantities are f64 in SI units, named with their unit; frames are said in the doc comments.
//! Time stamps (`*_ns`) are CLOCK_MONOTONIC nanoseconds (see [`crate::clock`]).

pub mod agent_to_plant;
pub mod common;
pub mod launch_to_all;
pub mod launch_to_plant;
pub mod plant_to_agent;
pub mod plant_to_launch;

pub use common::{Pose, WheelSpeeds};
