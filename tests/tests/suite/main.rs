//! The tests across processes, in one binary so that the workspace's crates link once: each
//! module is one concern (a file of the former per-concern binaries), its tests named
//! `MODULE::TEST` (`cargo test --release -p tests -- faults::`). Tests that start processes hold
//! [`tests::shared_cpu`], [`tests::realtime`] or [`tests::exclusive`], so that one that counts
//! realtime deadlines runs under SCHED_FIFO (or alone, where that is not permitted) however many
//! test threads run.
// Tests: a failed unwrap is a failed test, with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod live_support;
mod remote_support;

// First in name order: the realtime tests (two at a time) and the ones that run alone.
mod alone;

mod bench;
mod closed_loop;
mod descendants;
mod examples;
mod external_model;
mod faults;
mod figures;
mod foxglove;
mod futex_events;
mod live_limits;
mod lockstep_faults;
mod logs;
mod models;
mod montecarlo;
mod mujoco;
mod offline;
mod params;
mod placement;
mod python;
mod remote;
mod remote_limits;
mod remote_tls;
mod remote_users;
mod robustness;
mod robustness_disk;
mod ros2;
mod signals;
mod startup;
mod user_agents;
