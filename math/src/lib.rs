//! The pure math of distance-based formation control (the paper in `../shared/paper/`, as
//! corrected by its `ERRATA.md`): the gradient law (13) with the look-ahead transform and the
//! curvature-preserving wheel scaling ([`control`], [`kinematics`]), the torque-limited rigid-body
//! model ([`dynamics`]), rigidity of formation graphs ([`rigidity`]), the camera-like sensor
//! model ([`sensor`]) and exact percentiles ([`stats`]).
//!
//! Every function here is pure: state, parameters and `dt` in, command or next state out; no
//! I/O, no clock, no middleware. It depends on nalgebra and serde only.

pub mod control;
pub mod dynamics;
pub mod kinematics;
pub mod pose;
pub mod rigidity;
pub mod sensor;
pub mod stats;

pub use pose::{Pose, WheelSpeeds};
