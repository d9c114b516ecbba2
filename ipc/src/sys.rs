//! Every libc call of the crate: CLOCK_MONOTONIC time stamps (comparable across the processes of
//! one machine), absolute sleeps, process existence, the host name and `flock`.

/// Nanoseconds on CLOCK_MONOTONIC. Every process of the machine reads the same clock, so a stamp
/// taken in one process and compared in another gives a one-way latency.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Sleeps until CLOCK_MONOTONIC reads `deadline_ns` (an absolute deadline, so a periodic loop
/// that adds its period to the deadline does not drift). Returns at once if the deadline passed.
/// Returns false when a signal handler interrupted the sleep before the deadline.
pub fn sleep_until_ns(deadline_ns: u64) -> bool {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    // SAFETY: `ts` is a valid timespec; the remaining-time pointer may be null with TIMER_ABSTIME.
    let rc = unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &ts, std::ptr::null_mut()) };
    rc != libc::EINTR
}

/// Whether the process `pid` still exists and has not exited (the plant and the agents watch
/// their launcher's). One that has exited but is not yet reaped by its parent (a zombie) counts
/// as gone: a killed launcher whose parent has not waited for it yet must not keep its run's
/// processes waiting, which could be for ever where that parent waits for their output to end.
pub fn process_alive(pid: u32) -> bool {
    // SAFETY: kill with signal 0 only checks for existence and permission.
    pid != 0 && unsafe { libc::kill(pid as libc::pid_t, 0) } == 0 && !exited(pid)
}

/// Whether `/proc/PID/stat` says the process has exited (Z zombie, X dead).
fn exited(pid: u32) -> bool {
    // "pid (comm) S …": the command may hold ')' itself, so the state follows the last one.
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .ok()
        .and_then(|s| s.rsplit_once(')').map(|(_, rest)| rest.trim_start().starts_with(['Z', 'X'])))
        .unwrap_or(false)
}

/// This machine's host name (empty if it cannot be read).
pub fn host_name() -> String {
    let mut buf = [0u8; 256];
    // SAFETY: gethostname writes at most buf.len() bytes into our buffer.
    if unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len()) } != 0 {
        return String::new();
    }
    let end = buf.iter().position(|b| *b == 0).unwrap_or(buf.len());
    String::from_utf8_lossy(&buf[..end]).into_owned()
}

/// Takes an exclusive, non-blocking `flock` on `fd`; false when another open file holds it.
pub fn try_lock_exclusive(fd: std::os::fd::RawFd) -> bool {
    // SAFETY: flock only reads the descriptor number; a closed or invalid one gives EBADF.
    unsafe { libc::flock(fd, libc::LOCK_EX | libc::LOCK_NB) == 0 }
}

#[cfg(test)]
// Tests: a failed unwrap is a failed test, with its message.
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn an_exited_child_not_yet_reaped_is_not_alive() {
        let mut running = std::process::Command::new("sleep").arg("30").spawn().unwrap();
        assert!(process_alive(running.id()));
        let mut done = std::process::Command::new("true").spawn().unwrap();
        // It exits at once; it stays a zombie until we wait for it.
        let start = std::time::Instant::now();
        while process_alive(done.id()) && start.elapsed() < std::time::Duration::from_secs(10) {
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        assert!(!process_alive(done.id()), "a zombie counted as alive");
        assert!(std::fs::metadata(format!("/proc/{}", done.id())).is_ok(), "still a zombie, not reaped");
        done.wait().unwrap();
        running.kill().unwrap();
        running.wait().unwrap();
        assert!(!process_alive(running.id()) && !process_alive(0));
    }
}
