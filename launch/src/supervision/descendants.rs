//! The processes a child started: ended when the child ends. Every child leads a process group
//! of its own, so a descendant that stayed in it (`sleep 1000 &` in a controller's script) is
//! ended with the group; one that left it (`setsid`, a daemon) is re-parented to the launcher,
//! which is the children's subreaper (`PR_SET_CHILD_SUBREAPER`), and ended as an adopted orphan.
//! Nothing else on the machine is touched: a process group that a child leads, or a process whose
//! parent is the launcher, is the run's by construction.

/// Makes the launcher the reaper of its descendants' orphans (instead of init), so that none of
/// them can outlive the run unseen. Idempotent; Linux only.
pub fn become_subreaper() {
    // SAFETY: prctl with PR_SET_CHILD_SUBREAPER only sets a flag of this process.
    let ok = unsafe { libc::prctl(libc::PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0) } == 0;
    SUBREAPER.store(ok, std::sync::atomic::Ordering::SeqCst);
}

/// Set once this process is a subreaper: only then is a child it did not start an adopted orphan
/// (a test process's other children are not).
static SUBREAPER: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Sends SIGKILL to the process group that the (exited, reaped or not) child `pid` led. The
/// kernel keeps a group's id from reuse while any member lives, so this reaches only what the
/// child left behind in it; a group with no member left gives ESRCH, which is ignored.
pub fn end_group(pid: u32) {
    // SAFETY: kill of the negative pid is a signal to the group the child `pid` created (each
    // child runs `setpgid(0, 0)` before exec, see `Children::spawn_program`).
    unsafe { libc::kill(-(pid as libc::pid_t), libc::SIGKILL) };
}

/// Every child that this process started and has not reaped yet, whichever run started it (the
/// runs of `launch montecarlo` share the process): none of them is an adopted orphan.
static STARTED: std::sync::Mutex<Vec<u32>> = std::sync::Mutex::new(Vec::new());

/// Starts `cmd` and notes its pid as one of ours, under the lock that [`end_adopted`] holds while
/// it looks for orphans (so a child just forked is never taken for one).
pub fn spawn(cmd: &mut std::process::Command) -> std::io::Result<u32> {
    let mut s = STARTED.lock().unwrap_or_else(|e| e.into_inner());
    // The std handle is dropped at once (that neither kills nor waits); we reap by pid.
    let pid = cmd.spawn()?.id();
    s.push(pid);
    Ok(pid)
}

/// [`spawn`], keeping the child's standard output and error pipes (when the command asked for
/// them).
pub fn spawn_piped(
    cmd: &mut std::process::Command,
) -> std::io::Result<(u32, Option<std::process::ChildStdout>, Option<std::process::ChildStderr>)> {
    let mut s = STARTED.lock().unwrap_or_else(|e| e.into_inner());
    let mut child = cmd.spawn()?;
    let (stdout, stderr) = (child.stdout.take(), child.stderr.take());
    let pid = child.id();
    s.push(pid);
    Ok((pid, stdout, stderr))
}

/// The child `pid` was reaped.
pub fn reaped(pid: u32) {
    STARTED.lock().unwrap_or_else(|e| e.into_inner()).retain(|p| *p != pid);
}

/// Ends and reaps this process's children that it did not start ([`started`]): orphans of its
/// children's descendants, adopted as their subreaper. Returns their pids.
pub fn end_adopted() -> Vec<u32> {
    if !SUBREAPER.load(std::sync::atomic::Ordering::SeqCst) {
        return Vec::new();
    }
    let me = std::process::id();
    // Held while the children are listed and signalled, so that no run starts one meanwhile
    // whose pid is not yet in the list (the spawns register under this lock too).
    let known = STARTED.lock().unwrap_or_else(|e| e.into_inner());
    let adopted: Vec<u32> = children_of(me).into_iter().filter(|p| !known.contains(p)).collect();
    for &pid in &adopted {
        // SAFETY: `pid` is this process's own child (it cannot be reused before we reap it).
        unsafe { libc::kill(pid as libc::pid_t, libc::SIGKILL) };
    }
    drop(known);
    for &pid in &adopted {
        let mut status = 0;
        // Bounded: a SIGKILLed process exits at once unless in uninterruptible sleep, which is
        // waited for at most about 200 ms and then left to the kernel (it stays our child).
        for _ in 0..100 {
            // SAFETY: wait on our own child's pid, writing into our valid status.
            let got = unsafe { libc::waitpid(pid as libc::pid_t, &mut status, libc::WNOHANG) };
            if got != 0 {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
    }
    adopted
}

/// The pids whose parent is `parent` (field 4 of `/proc/PID/stat`).
fn children_of(parent: u32) -> Vec<u32> {
    let Ok(entries) = std::fs::read_dir("/proc") else { return Vec::new() };
    entries
        .flatten()
        .filter_map(|e| e.file_name().to_str()?.parse::<u32>().ok())
        .filter(|pid| {
            std::fs::read_to_string(format!("/proc/{pid}/stat")).ok().and_then(|s| {
                s.rsplit_once(')').and_then(|(_, rest)| rest.split_whitespace().nth(1)?.parse::<u32>().ok())
            }) == Some(parent)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn children_of_finds_a_child_of_this_process_and_not_another() {
        let mut child = std::process::Command::new("sleep").arg("30").spawn().unwrap();
        assert!(children_of(std::process::id()).contains(&child.id()));
        assert!(!children_of(std::process::id()).contains(&std::process::id()));
        child.kill().unwrap();
        child.wait().unwrap();
    }
}
