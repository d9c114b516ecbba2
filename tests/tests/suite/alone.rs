//! The tests that hold [`tests::exclusive`] (realtime runs that count late commands), one
//! submodule per concern. libtest starts tests in name order, so under `alone::` they start
//! first and run one after another, and the shared tests then fill all threads: a test that
//! needs the CPU alone no longer waits, with five threads idle, for every running shared test to
//! end (simulated over this machine's test times: 243 s of suite at six threads in the old
//! order, 198 s with these first). Their helpers stay in the concern's own module.

mod closed_loop;
mod faults;
mod futex_events;
mod models;
mod remote;
mod remote_limits;
mod remote_users;
mod robustness;
