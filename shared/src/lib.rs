//! Shared by every process of the formation runtime: message types, the scenario, the control
//! law and the robot kinematics, and the names and settings of the iceoryx2 services.
//!
//! The math modules ([`control`], [`kinematics`]) are pure: state, parameters and `dt` in,
//! command or next state out; no I/O and no clock.

pub mod cli;
pub mod clock;
pub mod control;
pub mod dynamics;
pub mod ids;
pub mod ipc;
pub mod kinematics;
pub mod listen;
pub mod messages;
pub mod placement;
pub mod rigidity;
pub mod scenario;
pub mod semaphore_service;
pub mod seconds;
pub mod sensor;

/// The largest formation the message types are sized for.
pub const MAX_ROBOTS: usize = 16;
/// The most neighbours one robot can have (every other robot).
pub const MAX_NEIGHBOURS: usize = MAX_ROBOTS - 1;
/// The most edges a formation can have (the complete graph on [`MAX_ROBOTS`]).
pub const MAX_EDGES: usize = MAX_ROBOTS * (MAX_ROBOTS - 1) / 2;
