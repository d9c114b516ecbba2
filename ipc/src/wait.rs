//! Lean waits on iceoryx2: a process that waits on one source blocks in that listener's own wait
//! (one system call per wake-up) instead of a WaitSet (epoll plus its bookkeeping per wake-up).
//! Only SIGINT and SIGTERM end a wait for good; any other signal that interrupts it (SIGCONT after
//! a pause, a debugger) comes back as [`Wake::Ready`] and the caller's loop waits again (a futex
//! listener does not even return: it sleeps on to its deadline, see [`crate::futex_event`]). A
//! process that waits on several sources at once (the bridge) uses a WaitSet ([`wait`]), which
//! only socket events allow.

use crate::kind::ByKind;
use crate::{AnyListener, Ipc, IpcError, iox};
use iceoryx2::port::listener::ListenerWaitError;
use iceoryx2::prelude::*;
use iceoryx2_bb_posix::signal::SignalHandler;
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
        Ok(_) => Ok(Wake::Ready),
        Err(ListenerWaitError::InterruptSignal) => Ok(match &listener.0 {
            ByKind::Socket(_) => interrupted(),
            // A futex listener reports a signal only for a termination request (which it took
            // from iceoryx2's signal handler: asking again would say no).
            ByKind::Futex(_) => Wake::Terminate,
        }),
        Err(e) => Err(iox("wait on a listener")(e)),
    }
}

/// What a wait cut short by a signal means: [`Wake::Terminate`] for SIGINT/SIGTERM, else
/// [`Wake::Ready`] (look again, then wait again).
pub fn interrupted() -> Wake {
    if SignalHandler::termination_requested() { Wake::Terminate } else { Wake::Ready }
}

/// Makes iceoryx2 catch SIGINT and SIGTERM in this process (instead of the default action, which
/// ends it at once), so that a wait interrupted by them reports [`Wake::Terminate`]. Call it
/// before the first wait.
pub fn catch_termination() {
    // The first use of the handler installs it; a signal caught before is not lost for the
    // caller's purpose (nothing waited yet).
    let _ = SignalHandler::last_signal();
}

/// [`catch_termination`], and SIGHUP (the terminal closed, `kill -HUP`) taken as SIGTERM: the
/// process ends in order, its files written and its shared memory released, instead of at once
/// (exit 129) with everything left behind. Call it first thing in `main`.
pub fn catch_termination_and_hangup() {
    catch_termination();
    crate::sys::hangup_raises_termination();
}

/// What a wait ended with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// A notification arrived, the timeout passed, or a signal other than SIGINT/SIGTERM
    /// interrupted the wait: look for samples.
    Ready,
    /// SIGINT or SIGTERM: shut down.
    Terminate,
}

/// Blocks on a waitset until one of its attachments is notified or `timeout` passes: for a process
/// that waits on several sources at once (the bridge); one source waits in its listener
/// ([`wait_on`]).
pub fn wait(waitset: &WaitSet<Ipc>, timeout: Duration) -> Result<Wake, IpcError> {
    let result = waitset
        .wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, timeout)
        .map_err(iox("wait on the waitset"))?;
    Ok(match result {
        // Only SIGINT and SIGTERM end a process; any other interrupting signal (SIGCONT after a
        // pause) is retried by the caller's loop.
        iceoryx2::waitset::WaitSetRunResult::TerminationRequest => Wake::Terminate,
        iceoryx2::waitset::WaitSetRunResult::Interrupt => interrupted(),
        _ => Wake::Ready,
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
