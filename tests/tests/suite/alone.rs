//! The tests that hold [`tests::realtime`] (realtime runs that count late commands) or
//! [`tests::exclusive`] (a benchmark), one submodule per concern. They run one after another:
//! a realtime one under SCHED_FIFO beside the shared tests where that is permitted (as root, in
//! CI), alone elsewhere. libtest starts tests in name order, so under `alone::` they start first,
//! and their chain, the suite's floor, starts at once; where they run alone, a test that needs the
//! CPU alone does not wait, with five threads idle, for every running shared test to end
//! (simulated over this machine's test times: 243 s of suite at six threads in the old order, 198 s
//! with these first). Their helpers stay in the concern's own module.

mod closed_loop;
mod faults;
mod futex_events;
mod models;
mod remote;
mod remote_limits;
mod remote_users;
mod robustness;
