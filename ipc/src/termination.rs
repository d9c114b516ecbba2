//! The process's termination request, kept until the process ends: SIGINT, SIGTERM and SIGHUP
//! each set it, and no later signal (SIGCONT, as `timeout` sends after SIGTERM) and no reader
//! clears it. iceoryx2's own handler keeps only the last signal and clears it when read, so a
//! request it held could be overwritten or taken by one reader and missed by the next; every
//! wait of the system asks here instead ([`termination_requested`]).
//!
//! [`catch_termination`] installs the handler once per process, after iceoryx2's (which it
//! chains to, so that iceoryx2's WaitSet still returns its termination result at once). The
//! handler only stores an atomic and calls the previous handler: async-signal-safe.
//!
//! The kernel hands a signal sent to a process to any one of its threads that does not block it.
//! A helper thread that took it would run the handler, but the thread that waits (the launcher's
//! tick loop) would sleep on, its wait not cut short; so a process's helper threads are started
//! with [`spawn_without_termination_signals`], and the signals always reach its main thread.

use iceoryx2_bb_posix::signal::SignalHandler;
use std::sync::Once;
use std::sync::atomic::{AtomicI32, AtomicU32, AtomicUsize, Ordering};

/// The first termination signal received (0: none).
static REQUESTED: AtomicI32 = AtomicI32::new(0);
/// How many termination signals came.
static COUNT: AtomicU32 = AtomicU32::new(0);
/// The handlers installed before ours, for SIGINT, SIGTERM and SIGHUP (0: none to call).
static PREVIOUS: [AtomicUsize; 3] = [const { AtomicUsize::new(0) }; 3];
const SIGNALS: [libc::c_int; 3] = [libc::SIGINT, libc::SIGTERM, libc::SIGHUP];

extern "C" fn on_termination(signal: libc::c_int) {
    let _ = REQUESTED.compare_exchange(0, signal, Ordering::SeqCst, Ordering::SeqCst);
    COUNT.fetch_add(1, Ordering::SeqCst);
    // A hang-up reaches iceoryx2 as SIGTERM: its handler knows only SIGINT and SIGTERM as
    // termination.
    let (slot, as_signal) = match signal {
        libc::SIGINT => (0, libc::SIGINT),
        libc::SIGTERM => (1, libc::SIGTERM),
        _ => (1, libc::SIGTERM),
    };
    let previous = PREVIOUS[slot].load(Ordering::SeqCst);
    if previous != 0 {
        // SAFETY: `previous` is a handler function that sigaction reported as installed for this
        // signal (never SIG_DFL or SIG_IGN, which are not stored); calling it with a signal
        // number is what the kernel would have done.
        let f: extern "C" fn(libc::c_int) = unsafe { std::mem::transmute(previous) };
        f(as_signal);
    }
}

/// Makes SIGINT, SIGTERM and SIGHUP request termination instead of ending the process at once,
/// so that it ends in order: its files written, its shared memory released. Idempotent; call it
/// first thing in `main` (a signal before it has its default action).
pub fn catch_termination() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // iceoryx2's handler first (its first use installs it), then ours in front of it.
        let _ = SignalHandler::last_signal();
        for (i, &signal) in SIGNALS.iter().enumerate() {
            // SAFETY: an all-zero sigaction is valid; no SA_RESTART, so that a wait interrupted
            // by the signal returns EINTR and looks at the request at once. The handler only
            // stores atomics and calls the async-signal-safe handler before it.
            unsafe {
                let mut action: libc::sigaction = std::mem::zeroed();
                action.sa_sigaction = on_termination as *const () as libc::sighandler_t;
                libc::sigemptyset(&mut action.sa_mask);
                let mut old: libc::sigaction = std::mem::zeroed();
                if libc::sigaction(signal, &action, &mut old) == 0
                    && old.sa_sigaction != libc::SIG_DFL
                    && old.sa_sigaction != libc::SIG_IGN
                    && old.sa_flags & libc::SA_SIGINFO == 0
                {
                    PREVIOUS[i].store(old.sa_sigaction, Ordering::SeqCst);
                }
            }
        }
        // SIGHUP was never iceoryx2's (its default ends the process): the handler passes it on
        // to the SIGTERM handler before ours.
    });
}

/// Whether SIGINT, SIGTERM or SIGHUP has come since [`catch_termination`]. Stays true: every
/// reader sees it, however many signals come after.
pub fn termination_requested() -> bool {
    REQUESTED.load(Ordering::SeqCst) != 0
}

/// How many termination signals have come: a phase that began after the request that ended the
/// one before (the launcher writing the folder of an interrupted run) stops on the next one.
pub fn termination_count() -> u32 {
    COUNT.load(Ordering::SeqCst)
}

/// The first termination signal received, if any.
pub fn termination_signal() -> Option<i32> {
    match REQUESTED.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}

/// Spawns a thread with SIGINT, SIGTERM and SIGHUP blocked in it, so that a termination request
/// sent to the process always reaches a thread that does not block them (its main thread, whose
/// waits it cuts short) and never wakes only this one. A signal sent to this thread alone (by
/// `tgkill`) stays pending until it ends.
pub fn spawn_without_termination_signals<F, T>(
    builder: std::thread::Builder,
    f: F,
) -> std::io::Result<std::thread::JoinHandle<T>>
where
    F: FnOnce() -> T + Send + 'static,
    T: Send + 'static,
{
    // SAFETY: `set` and `old` are local signal sets initialised by sigemptyset/pthread_sigmask
    // before use; pthread_sigmask changes only the calling thread's mask, which the new thread
    // inherits, and the old mask is put back right after the spawn.
    let old = unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        let mut old: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        for signal in SIGNALS {
            libc::sigaddset(&mut set, signal);
        }
        libc::pthread_sigmask(libc::SIG_BLOCK, &set, &mut old);
        old
    };
    let spawned = builder.spawn(f);
    // SAFETY: `old` is the mask pthread_sigmask returned above.
    unsafe { libc::pthread_sigmask(libc::SIG_SETMASK, &old, std::ptr::null_mut()) };
    spawned
}

#[cfg(test)]
// Tests: a failed unwrap is a failed test, with its message.
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    /// Runs `test` in a child process of this test binary (the request is sticky for the whole
    /// process, which the other tests of the binary share).
    fn in_child(test: &str, body: impl FnOnce()) {
        if std::env::var_os("IPC_TERMINATION_CHILD").is_some() {
            body();
            return;
        }
        let out = std::process::Command::new(std::env::current_exe().unwrap())
            .args(["--exact", test, "--nocapture", "--test-threads", "1"])
            .env("IPC_TERMINATION_CHILD", "1")
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success() && text.contains("1 passed"), "{text}\n{}", String::from_utf8_lossy(&out.stderr));
    }

    #[test]
    fn a_request_survives_a_later_sigcont_and_every_reader_sees_it() {
        in_child("termination::tests::a_request_survives_a_later_sigcont_and_every_reader_sees_it", || {
            catch_termination();
            assert!(!termination_requested());
            // SAFETY: signals to this (child) test process itself, caught by the handler above.
            unsafe { libc::raise(libc::SIGTERM) };
            // iceoryx2's handler, chained to, saw it too (its WaitSet ends at once); its reader
            // takes it, ours stays.
            assert!(SignalHandler::termination_requested());
            assert!(termination_requested());
            // SAFETY: as above.
            unsafe { libc::raise(libc::SIGCONT) };
            // The SIGCONT that `timeout` sends after SIGTERM: iceoryx2's last signal is now
            // SIGCONT; the request stands.
            assert!(!SignalHandler::termination_requested());
            assert!(termination_requested());
            assert_eq!(termination_signal(), Some(libc::SIGTERM));
            assert_eq!(termination_count(), 1);
            // SAFETY: as above.
            unsafe { libc::raise(libc::SIGINT) };
            assert_eq!((termination_signal(), termination_count()), (Some(libc::SIGTERM), 2));
        });
    }

    /// Whether the calling thread blocks every termination signal (a thread of
    /// [`spawn_without_termination_signals`]).
    fn termination_signals_blocked() -> bool {
        // SAFETY: a null new set only reads the calling thread's mask into `now`, initialised first.
        unsafe {
            let mut now: libc::sigset_t = std::mem::zeroed();
            libc::sigemptyset(&mut now);
            libc::pthread_sigmask(libc::SIG_BLOCK, std::ptr::null(), &mut now);
            SIGNALS.iter().all(|&s| libc::sigismember(&now, s) == 1)
        }
    }

    #[test]
    fn a_helper_thread_blocks_the_termination_signals_and_its_spawner_keeps_its_mask() {
        let helper = std::thread::Builder::new().name("helper".into());
        let blocked = spawn_without_termination_signals(helper, termination_signals_blocked).unwrap();
        assert!(blocked.join().unwrap(), "the helper thread does not block SIGINT, SIGTERM and SIGHUP");
        assert!(!termination_signals_blocked(), "the spawning thread was left blocking them");
    }

    #[test]
    fn a_hangup_is_a_termination_request_that_iceoryx2_sees_as_sigterm() {
        in_child("termination::tests::a_hangup_is_a_termination_request_that_iceoryx2_sees_as_sigterm", || {
            catch_termination();
            // SAFETY: as above.
            unsafe { libc::raise(libc::SIGHUP) };
            assert_eq!(termination_signal(), Some(libc::SIGHUP));
            assert!(SignalHandler::termination_requested());
        });
    }
}
