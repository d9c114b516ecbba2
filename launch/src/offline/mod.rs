//! Debugging a controller offline from a recording: [`replay`] feeds one robot's recorded sensing
//! to a controller and compares its commands; [`resim`] reruns the closed loop in lockstep from
//! the recorded scenario, changed or not, and compares the trajectories.

pub mod replay;
pub mod resim;
pub mod samples;
