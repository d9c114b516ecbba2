//! Whether any child of this process has exited and waits to be reaped: one `waitid` that
//! reaps nothing, so that the launcher's per-tick supervision looks at each child (two system
//! calls per child: 8 per tick for a plant and three agents) only when one of them has exited.

/// Whether a child of this process has exited and is not yet reaped; also `true` when the
/// kernel cannot say (no child at all, any error): the caller then looks child by child, as it
/// would without this check.
pub fn child_exited() -> bool {
    // SAFETY: an all-zero siginfo is valid; waitid with WNOWAIT only reports, it reaps nothing.
    let mut info: libc::siginfo_t = unsafe { std::mem::zeroed() };
    // SAFETY: as above, writing into our valid siginfo (P_ALL: the id is ignored).
    let rc = unsafe { libc::waitid(libc::P_ALL, 0, &mut info, libc::WEXITED | libc::WNOHANG | libc::WNOWAIT) };
    // SAFETY: si_pid is valid to read after a successful waitid (0 when nothing exited).
    rc != 0 || unsafe { info.si_pid() } != 0
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, Instant};

    #[test]
    fn an_exited_child_is_seen_until_it_is_reaped_and_the_look_reaps_nothing() {
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let start = Instant::now();
        while !child_exited() && start.elapsed() < Duration::from_secs(10) {
            std::thread::sleep(Duration::from_millis(5));
        }
        assert!(child_exited(), "the exited child is seen");
        // Looking did not reap it: its exit status is still there for the owner.
        assert!(child.wait().unwrap().success());
    }
}
