//! The launcher's children: spawning the plant and the agents as their own OS processes, reaping
//! them, and ending them (only the ones it started, by pid).

use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus};
use std::time::{Duration, Instant};

/// Which process a child is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Role {
    Plant,
    Agent(u32),
}

impl std::fmt::Display for Role {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Role::Plant => write!(f, "plant"),
            Role::Agent(id) => write!(f, "agent {id}"),
        }
    }
}

/// Where the `plant` and `agent` binaries are: `$FORMATION_BIN_DIR` if set, else the folder of
/// the running `launch` binary (cargo puts all three in the same `target/<profile>/`).
pub fn bin_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("FORMATION_BIN_DIR") {
        return dir.into();
    }
    std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(Path::to_path_buf))
        .unwrap_or_else(|| PathBuf::from("."))
}

/// Describes an exit status: "exit code 1" or "signal 9 (SIGKILL)".
pub fn describe(status: ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    if let Some(code) = status.code() {
        return format!("exit code {code}");
    }
    match status.signal() {
        Some(sig) => {
            let name = match sig {
                libc::SIGKILL => " (SIGKILL)",
                libc::SIGTERM => " (SIGTERM)",
                libc::SIGINT => " (SIGINT)",
                libc::SIGSEGV => " (SIGSEGV)",
                libc::SIGABRT => " (SIGABRT)",
                _ => "",
            };
            format!("signal {sig}{name}")
        }
        None => format!("{status}"),
    }
}

/// How long a child gets to exit after SIGTERM before SIGKILL.
pub const TERM_GRACE: Duration = Duration::from_secs(1);

/// The processes this launcher started. Dropping it ends and reaps every one still running.
#[derive(Default)]
pub struct Children {
    list: Vec<(Role, Child)>,
}

impl Children {
    /// Starts `role` in `domain`. The child gets its own process group (a Ctrl-C at the terminal
    /// reaches only the launcher, which then stops the run in order) and SIGTERM when the launcher
    /// dies (Linux parent-death signal).
    pub fn spawn(&mut self, role: Role, bin_dir: &Path, domain: &str) -> std::io::Result<u32> {
        let mut cmd = match role {
            Role::Plant => Command::new(bin_dir.join("plant")),
            Role::Agent(id) => {
                let mut c = Command::new(bin_dir.join("agent"));
                c.arg("--id").arg(id.to_string());
                c
            }
        };
        cmd.arg("--domain").arg(domain).process_group(0);
        let parent = std::process::id() as libc::pid_t;
        // SAFETY: only async-signal-safe calls (prctl, getppid, _exit) between fork and exec.
        unsafe {
            cmd.pre_exec(move || {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
                if libc::getppid() != parent {
                    libc::_exit(1); // the launcher died before we got here
                }
                Ok(())
            });
        }
        let child = cmd.spawn()?;
        let pid = child.id();
        self.list.push((role, child));
        Ok(pid)
    }

    /// Reaps children that have exited; returns them with their status.
    pub fn reap(&mut self) -> Vec<(Role, ExitStatus)> {
        let mut exited = Vec::new();
        self.list
            .retain_mut(|(role, child)| match child.try_wait() {
                Ok(Some(status)) => {
                    exited.push((*role, status));
                    false
                }
                _ => true,
            });
        exited
    }

    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }

    pub fn pid_of(&self, role: Role) -> Option<u32> {
        self.list
            .iter()
            .find(|(r, _)| *r == role)
            .map(|(_, c)| c.id())
    }

    /// Sends `signal` to the running child `role`; returns its pid, `None` if it is not running.
    pub fn signal(&self, role: Role, signal: libc::c_int) -> Option<u32> {
        let pid = self.pid_of(role)?;
        // SAFETY: the pid is our own unreaped child, so it cannot have been reused.
        unsafe { libc::kill(pid as libc::pid_t, signal) };
        Some(pid)
    }

    /// Waits up to `grace` for every child to exit by itself, then sends SIGTERM, waits up to
    /// [`TERM_GRACE`] again, then SIGKILL. Returns the children that had to be signalled.
    pub fn shutdown(&mut self, grace: Duration) -> Vec<Role> {
        let mut signalled = Vec::new();
        for (signal, grace) in [
            (None, grace),
            (Some(libc::SIGTERM), TERM_GRACE),
            (Some(libc::SIGKILL), TERM_GRACE),
        ] {
            if let Some(sig) = signal {
                for (role, child) in &self.list {
                    // SAFETY: the pid is our own unreaped child, so it cannot have been reused.
                    unsafe { libc::kill(child.id() as libc::pid_t, sig) };
                    if !signalled.contains(role) {
                        signalled.push(*role);
                    }
                }
            }
            let start = Instant::now();
            while !self.list.is_empty() && start.elapsed() < grace {
                self.reap();
                if !self.list.is_empty() {
                    std::thread::sleep(Duration::from_millis(5));
                }
            }
            if self.list.is_empty() {
                break;
            }
        }
        for (_, child) in &mut self.list {
            let _ = child.wait();
        }
        self.list.clear();
        signalled
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        if !self.list.is_empty() {
            self.shutdown(Duration::from_millis(500));
        }
    }
}
