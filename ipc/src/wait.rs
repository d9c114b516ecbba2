//! Lean waits on iceoryx2: a process that waits on one source blocks in that listener's own wait
//! (one system call per wake-up) instead of a WaitSet (epoll plus its bookkeeping per wake-up).
//! Only a termination request (SIGINT, SIGTERM, SIGHUP: [`crate::termination`]) ends a wait for
//! good, and it does so whenever it came, also between waits; any other signal that interrupts
//! one (SIGCONT after a pause, a debugger) comes back as [`Wake::Ready`] and the caller's loop waits again (a futex
//! listener does not even return: it sleeps on to its deadline, see [`crate::futex_event`]). A
//! process that waits on several sources at once (the bridge) uses a WaitSet ([`wait`]), which
//! only socket events allow.

use crate::channel::AnyListener;
use crate::error::{IpcError, iox};
use crate::kind::ByKind;
use crate::service::Ipc;
use crate::wake::{Wake, interrupted, unless_terminating};
use iceoryx2::port::listener::ListenerWaitError;
use iceoryx2::prelude::*;
use std::time::Duration;

/// The shortest timeout that blocks; a shorter one only takes in what is pending.
pub const MIN_BLOCKING_WAIT: Duration = Duration::from_micros(1);

/// Blocks until `listener` is notified or `timeout` passes; takes in every pending
/// notification.
pub fn wait_on(listener: &AnyListener, timeout: Duration) -> Result<Wake, IpcError> {
    // A datagram listener's timed wait sets SO_RCVTIMEO, a timeval: a timeout under 1 µs would
    // become 0, which the kernel reads as "block forever" (a plant near its deadline would then
    // sleep until the next tick). Under 1 µs, only look (for either kind, alike).
    let waited = crate::kind::each_kind!(&listener.0, l => {
        if timeout < MIN_BLOCKING_WAIT { l.try_wait(|_| ()) } else { l.timed_wait(|_| (), timeout) }
    });
    match waited {
        Ok(_) => Ok(unless_terminating(Wake::Ready)),
        Err(ListenerWaitError::InterruptSignal) => Ok(interrupted()),
        Err(e) => Err(iox("wait on a listener")(e)),
    }
}

/// [`catch_termination`](crate::termination::catch_termination), under the name the binaries
/// call first thing in `main`:
/// SIGINT, SIGTERM and SIGHUP (the terminal closed) each request termination, which every wait
/// then reports, so that the process ends in order, its files written and its shared memory
/// released, instead of at once (SIGHUP's default, exit 129) with everything left behind.
pub fn catch_termination_and_hangup() {
    crate::termination::catch_termination();
}

/// Blocks on a waitset until one of its attachments is notified or `timeout` passes: for a process
/// that waits on several sources at once (the bridge); one source waits in its listener
/// ([`wait_on`]).
pub fn wait(waitset: &WaitSet<Ipc>, timeout: Duration) -> Result<Wake, IpcError> {
    let result = waitset
        .wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, timeout)
        .map_err(iox("wait on the waitset"))?;
    Ok(match result {
        // Only SIGINT, SIGTERM and SIGHUP end a process; any other interrupting signal (SIGCONT
        // after a pause) is retried by the caller's loop.
        iceoryx2::waitset::WaitSetRunResult::TerminationRequest => Wake::Terminate,
        iceoryx2::waitset::WaitSetRunResult::Interrupt => interrupted(),
        _ => unless_terminating(Wake::Ready),
    })
}

/// Attaches `listener` to `waitset` for as long as both live. The guard iceoryx2 returns would
/// detach it when dropped, and it borrows both, which ties up whatever struct owns them; the
/// waitset keeps only the listener's file descriptor, so the guard is leaked instead (one per
/// attachment, for the life of the process) and the attachment ends when the waitset is dropped.
/// A futex listener has no file descriptor: [`IpcError::NotMultiplexable`].
pub fn attach_for_life(waitset: &WaitSet<Ipc>, listener: &AnyListener) -> Result<(), IpcError> {
    let ByKind::Socket(listener) = &listener.0 else { return Err(IpcError::NotMultiplexable) };
    let guard = waitset.attach_notification(listener).map_err(iox("attach a listener to the waitset"))?;
    std::mem::forget(guard);
    Ok(())
}

/// A waitset of socket events (the only kind a WaitSet can multiplex).
pub fn waitset() -> Result<WaitSet<Ipc>, IpcError> {
    WaitSetBuilder::new().create::<Ipc>().map_err(iox("create a waitset"))
}
