//! When the writing of a run folder stops short: on a termination request that came after the
//! writing began (the request that ended the run itself does not count), and, for a run that a
//! signal ended, past [`INTERRUPTED_WRITE_LIMIT`] from the start of the writing. The launcher and
//! `launch report` then leave the file being written and the ones after it unwritten (no partial
//! file: each is written through a temporary file) and say so; `launch report DIR` makes them
//! later from `run.bin`. Every pass over the frames asks [`stop_requested`] once per frame.
//! (It names no error type of its own: the writers say what they left unwritten.)

use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};

/// How long the launcher goes on writing the folder of a run that a signal ended: long enough
/// for every file of a run of some minutes, short enough that `timeout` or a service manager
/// sees the process end soon after its signal.
pub const INTERRUPTED_WRITE_LIMIT: std::time::Duration = std::time::Duration::from_secs(5);

/// Termination requests counted when the writing began (the ones before do not stop it).
static SEEN: AtomicU32 = AtomicU32::new(0);
/// CLOCK_MONOTONIC ns past which the writing stops (0: no limit).
static DEADLINE_NS: AtomicU64 = AtomicU64::new(0);

/// The writing of a run folder begins: the requests so far ended the run, not the writing; a run
/// that a signal ended gets [`INTERRUPTED_WRITE_LIMIT`] for its files.
pub fn begin_writing(run_interrupted: bool) {
    SEEN.store(ipc::termination_count(), Ordering::SeqCst);
    let deadline = if run_interrupted { ipc::monotonic_ns() + INTERRUPTED_WRITE_LIMIT.as_nanos() as u64 } else { 0 };
    DEADLINE_NS.store(deadline, Ordering::SeqCst);
}

/// Whether the writing should stop now.
pub fn stop_requested() -> bool {
    should_stop(
        ipc::termination_count(),
        SEEN.load(Ordering::SeqCst),
        DEADLINE_NS.load(Ordering::Relaxed),
        ipc::monotonic_ns(),
    )
}

/// A request after the `seen` ones, or a `deadline_ns` (0: none) passed at `now_ns`.
fn should_stop(count: u32, seen: u32, deadline_ns: u64, now_ns: u64) -> bool {
    count > seen || (deadline_ns != 0 && now_ns > deadline_ns)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_request_after_the_start_or_the_time_limit_stops_the_writing() {
        // The request that ended the run (seen) does not stop the writing; the next one does.
        assert!(!should_stop(1, 1, 0, 10));
        assert!(should_stop(2, 1, 0, 10));
        // The limit of an interrupted run's writing.
        assert!(!should_stop(1, 1, 100, 100));
        assert!(should_stop(1, 1, 100, 101));
        // No request in this test process: the writing goes on.
        begin_writing(false);
        assert!(!stop_requested());
    }
}
