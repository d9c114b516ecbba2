//! The memory of a realtime process: under SCHED_FIFO (`launch --rt-priority`), every page it has
//! and will map is locked (`mlockall`) and its stack touched ahead, so that no tick waits on a
//! page fault or a page written out.

/// Bytes of stack touched ahead: more than a tick of any process of the run uses.
pub const STACK_PREFAULT_BYTES: usize = 256 * 1024;

/// Whether this process runs under SCHED_FIFO.
pub fn is_fifo() -> bool {
    // SAFETY: sched_getscheduler(0) only reads the calling process's policy.
    unsafe { libc::sched_getscheduler(0) == libc::SCHED_FIFO }
}

/// Under SCHED_FIFO, locks the process's memory (`mlockall(MCL_CURRENT | MCL_FUTURE)`: what is
/// mapped now and whatever is mapped later, iceoryx2's segments included, stays resident) and
/// touches [`STACK_PREFAULT_BYTES`] of stack. `Ok(false)`: not realtime, nothing done. The error
/// is mlockall's (no CAP_IPC_LOCK and an RLIMIT_MEMLOCK below the process's size); the process
/// runs on unlocked, and its caller says so.
pub fn lock_memory_if_fifo() -> std::io::Result<bool> {
    if !is_fifo() {
        return Ok(false);
    }
    // SAFETY: mlockall takes flags only.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    touch_stack();
    Ok(true)
}

/// The sentence a process prints when [`lock_memory_if_fifo`] failed.
pub fn not_locked(who: &str, e: &std::io::Error) -> String {
    format!(
        "{who}: SCHED_FIFO without locked memory ({e}): mlockall needs CAP_IPC_LOCK or an RLIMIT_MEMLOCK (`ulimit -l`) above the process's size; a page fault can delay a tick"
    )
}

#[inline(never)]
fn touch_stack() {
    let mut pages = [0u8; STACK_PREFAULT_BYTES];
    // Written and observed, so that every page of it is faulted in now (and locked, MCL_FUTURE).
    std::hint::black_box(&mut pages);
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn a_normal_process_is_left_alone() {
        // The test harness runs under the normal scheduler (CFS).
        assert!(!is_fifo());
        assert!(!lock_memory_if_fifo().unwrap());
    }

    #[test]
    fn the_refusal_names_the_limit_to_raise() {
        let e = std::io::Error::from_raw_os_error(libc::ENOMEM);
        let s = not_locked("plant", &e);
        assert!(s.starts_with("plant: ") && s.contains("CAP_IPC_LOCK") && s.contains("ulimit -l"), "{s}");
    }
}
