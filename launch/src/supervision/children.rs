//! The launcher's children: spawning the plant and the agents as their own OS processes, reaping
//! them, and ending them (only the ones it started, by pid, and what they left behind).

use ipc::Domain;
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Command, ExitStatus};
use std::time::{Duration, Instant};

pub use super::role::Role;

pub use ipc::cli::bin_dir;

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

/// A program's argv as the launcher names it in a message: shell words, control characters
/// escaped.
pub fn shown(argv: &[String]) -> String {
    scenario::name::printable(&shlex::try_join(argv.iter().map(String::as_str)).unwrap_or_else(|_| argv.join(" ")))
}

/// How long a child gets to exit after SIGTERM before SIGKILL.
pub const TERM_GRACE: Duration = Duration::from_secs(1);

/// What an exited child used, from `wait4`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Usage {
    /// User plus system CPU time, s.
    pub cpu_s: f64,
    /// Peak resident set size, KiB.
    pub max_rss_kib: u64,
    /// Context switches: voluntary (the process slept: one per wait that blocked) and
    /// involuntary (the scheduler took the CPU away), over its life.
    pub voluntary_switches: u64,
    pub involuntary_switches: u64,
    /// Page faults over its life: minor (the page was in memory: a first touch, a copy on
    /// write) and major (it had to be read in).
    pub minor_faults: u64,
    pub major_faults: u64,
}

impl Usage {
    fn from_rusage(r: &libc::rusage) -> Self {
        let t = |tv: libc::timeval| tv.tv_sec as f64 + tv.tv_usec as f64 * 1e-6;
        Self {
            cpu_s: t(r.ru_utime) + t(r.ru_stime),
            max_rss_kib: r.ru_maxrss.max(0) as u64,
            voluntary_switches: r.ru_nvcsw.max(0) as u64,
            involuntary_switches: r.ru_nivcsw.max(0) as u64,
            minor_faults: r.ru_minflt.max(0) as u64,
            major_faults: r.ru_majflt.max(0) as u64,
        }
    }

    /// This process's own usage so far (`getrusage(RUSAGE_SELF)`). Its peak RSS is this program's
    /// own (`VmHWM` of `/proc/self/status`): `ru_maxrss` keeps across `execve` the peak of the
    /// process image it replaced, so a launcher forked from a large parent (a test harness of
    /// 40–90 MB) would report the parent's size as its own.
    pub fn of_self() -> Self {
        // SAFETY: an all-zero rusage is valid, and getrusage fills it.
        let mut r: libc::rusage = unsafe { std::mem::zeroed() };
        // SAFETY: getrusage writes into our valid rusage.
        unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut r) };
        let mut usage = Self::from_rusage(&r);
        if let Some(kib) = own_peak_rss_kib() {
            usage.max_rss_kib = kib;
        }
        usage
    }
}

/// `VmHWM` of `/proc/self/status`, KiB: the peak RSS of this process image since its exec.
fn own_peak_rss_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// A child that exited.
#[derive(Debug, Clone, Copy)]
pub struct Exited {
    pub role: Role,
    pub pid: u32,
    pub status: ExitStatus,
    pub usage: Usage,
}

/// The processes this launcher started, by pid. Dropping it ends and reaps every one still
/// running.
#[derive(Default)]
pub struct Children {
    list: Vec<(Role, u32)>,
    /// Every child reaped so far, with what it used.
    pub exited: Vec<Exited>,
    /// The CPU affinity and scheduling every child (restarted agents too) takes on before exec.
    pub placement: crate::supervision::cpu_placement::ChildPlacement,
    /// Each child's CPU list as the kernel reported it right after its start, by pid.
    pub cpus_of: std::collections::HashMap<u32, String>,
    /// The robots driven by a program of the user's instead of our `agent`: its argv, by robot id.
    pub programs: std::collections::HashMap<u32, Vec<String>>,
    /// The external plant model's program, as argv (`[plant] program`), if the run has one.
    pub model_program: Option<Vec<String>>,
    /// Children sent SIGKILL and not reaped yet: dying, no longer running their role.
    killed: Vec<u32>,
    /// Where the children's standard output and error go, line by line; `None`: inherited.
    pub output: Option<super::output::Output>,
}

/// What a non-blocking `wait4` on a child found.
enum Waited {
    Exited(ExitStatus, Usage),
    Running,
    /// Not ours to wait for any more (ECHILD).
    Gone,
}

fn try_wait(pid: u32) -> Waited {
    use std::os::unix::process::ExitStatusExt;
    // Exited but not yet reaped (its pid, and so its group's id, still reserved): what it left in
    // its process group goes first.
    // SAFETY: an all-zero siginfo is valid; waitid with WNOWAIT only reports on our own child.
    let mut info: libc::siginfo_t = unsafe { std::mem::zeroed() };
    // SAFETY: as above, writing into our valid siginfo.
    let peeked = unsafe { libc::waitid(libc::P_PID, pid, &mut info, libc::WEXITED | libc::WNOHANG | libc::WNOWAIT) };
    // SAFETY: si_pid is valid to read after a successful waitid (0 when nothing exited).
    if peeked == 0 && unsafe { info.si_pid() } == pid as libc::pid_t {
        super::descendants::end_group(pid);
    }
    let mut status = 0;
    // SAFETY: an all-zero rusage is valid.
    let mut r: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: wait4 on our own child's pid, writing into our valid status and rusage.
    let got = unsafe { libc::wait4(pid as libc::pid_t, &mut status, libc::WNOHANG, &mut r) };
    if got == pid as libc::pid_t {
        super::descendants::reaped(pid);
        Waited::Exited(ExitStatus::from_raw(status), Usage::from_rusage(&r))
    } else if got == 0 {
        Waited::Running
    } else {
        super::descendants::reaped(pid);
        Waited::Gone
    }
}

impl Children {
    /// Starts `role` in `domain`: `plant --domain D` or `agent --id N --domain D` from `bin_dir`.
    pub fn spawn(&mut self, role: Role, bin_dir: &Path, domain: &Domain) -> std::io::Result<u32> {
        self.spawn_with(role, bin_dir, domain, &[])
    }

    /// [`spawn`](Self::spawn) with `extra` arguments after the usual ones (an agent's `--fault`).
    pub fn spawn_with(
        &mut self,
        role: Role,
        bin_dir: &Path,
        domain: &Domain,
        extra: &[String],
    ) -> std::io::Result<u32> {
        let (program, mut args) = match role {
            Role::Plant => (bin_dir.join("plant"), vec!["--domain".to_string(), domain.to_string()]),
            Role::Bridge => (bin_dir.join("bridge"), vec!["--domain".to_string(), domain.to_string()]),
            Role::Model => match self.model_program.as_deref() {
                Some([first, rest @ ..]) => {
                    let mut args = rest.to_vec();
                    args.extend(["--domain".to_string(), domain.to_string()]);
                    (std::path::PathBuf::from(first), args)
                }
                _ => return Err(std::io::Error::other("the run has no plant model program")),
            },
            Role::Agent(id) => {
                ipc::cli::agent_command(self.programs.get(&id).map(Vec::as_slice), bin_dir, id, domain.as_str())
            }
        };
        args.extend(extra.iter().cloned());
        self.spawn_program(role, &program, &args)
    }

    /// Starts `program` with `args` as the child `role`. The child gets its own process group (a
    /// Ctrl-C at the terminal reaches only the launcher, which then stops the run in order; what
    /// the child starts in it is ended with it, see [`super::descendants`]) and SIGTERM when the
    /// launcher dies (Linux parent-death signal).
    pub fn spawn_program(&mut self, role: Role, program: &Path, args: &[String]) -> std::io::Result<u32> {
        let mut cmd = Command::new(program);
        cmd.args(args).process_group(0);
        let parent = std::process::id() as libc::pid_t;
        let placement = self.placement;
        // SAFETY: only async-signal-safe calls (prctl, getppid, _exit, sched_setaffinity,
        // sched_setscheduler) between fork and exec.
        unsafe {
            cmd.pre_exec(move || {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
                if libc::getppid() != parent {
                    libc::_exit(1); // the launcher died before we got here
                }
                placement.apply_in_child()
            });
        }
        // The error names the program and the folder a relative one was resolved from.
        if self.output.is_some() {
            cmd.stdout(std::process::Stdio::piped()).stderr(std::process::Stdio::piped());
        }
        let spawned = super::descendants::spawn_piped(&mut cmd).map_err(|e| {
            let from =
                std::env::current_dir().map_or_else(|_| "an unknown folder".to_string(), |d| d.display().to_string());
            let words = crate::run_folder::atomic::words(&e);
            std::io::Error::new(e.kind(), format!("`{}` (run from {from}): {words}", program.display()))
        })?;
        let (pid, stdout, stderr) = spawned;
        if let Some(out) = &self.output {
            if let Some(o) = stdout {
                out.attach(role.to_string(), o, false);
            }
            if let Some(e) = stderr {
                out.attach(role.to_string(), e, true);
            }
        }
        self.cpus_of.insert(pid, crate::supervision::cpu_placement::cpus_of(pid));
        self.list.push((role, pid));
        Ok(pid)
    }

    /// Reaps children that have exited (`wait4`, without blocking); returns them.
    pub fn reap(&mut self) -> Vec<(Role, ExitStatus)> {
        let mut exited = Vec::new();
        self.list.retain(|&(role, pid)| match try_wait(pid) {
            Waited::Exited(status, usage) => {
                exited.push(Exited { role, pid, status, usage });
                false
            }
            Waited::Running => true,
            Waited::Gone => false,
        });
        self.killed.retain(|pid| self.list.iter().any(|(_, p)| p == pid));
        if !exited.is_empty() {
            self.end_adopted();
        }
        let out = exited.iter().map(|e| (e.role, e.status)).collect();
        self.exited.extend(exited);
        out
    }

    /// Sends SIGKILL to the running child `role` and reaps it (a SIGKILL is delivered at once,
    /// even to a stopped process, but its exit takes a moment): so that the next tick's
    /// supervision finds it gone, never killed a second time while its exit is still on its way.
    /// Returns its pid and, once reaped within `timeout`, its exit status; `None` if `role` is not
    /// running (or was killed already and is still dying).
    pub fn kill_and_reap(&mut self, role: Role, timeout: Duration) -> Option<(u32, Option<ExitStatus>)> {
        let pid = self.pid_of(role)?;
        // SAFETY: the pid is our own unreaped child, so it cannot have been reused.
        unsafe { libc::kill(pid as libc::pid_t, libc::SIGKILL) };
        self.killed.push(pid);
        let start = Instant::now();
        loop {
            match try_wait(pid) {
                Waited::Exited(status, usage) => {
                    self.list.retain(|(_, p)| *p != pid);
                    self.killed.retain(|p| *p != pid);
                    self.exited.push(Exited { role, pid, status, usage });
                    self.end_adopted();
                    return Some((pid, Some(status)));
                }
                Waited::Gone => {
                    self.list.retain(|(_, p)| *p != pid);
                    self.killed.retain(|p| *p != pid);
                    return Some((pid, None));
                }
                Waited::Running if start.elapsed() >= timeout => return Some((pid, None)),
                Waited::Running => std::thread::sleep(Duration::from_micros(200)),
            }
        }
    }

    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }

    /// The pid of the running child `role` (not one already sent SIGKILL and dying).
    pub fn pid_of(&self, role: Role) -> Option<u32> {
        self.list.iter().find(|(r, pid)| *r == role && !self.killed.contains(pid)).map(|(_, pid)| *pid)
    }

    /// Whether the running child `role` is stopped (`kill -STOP`, Ctrl-Z, a debugger): state `T`
    /// or `t` in `/proc/<pid>/stat`. False when it is not running or the file cannot be read.
    pub fn is_stopped(&self, role: Role) -> bool {
        self.pid_of(role).is_some_and(process_stopped)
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
        for (signal, grace) in [(None, grace), (Some(libc::SIGTERM), TERM_GRACE), (Some(libc::SIGKILL), TERM_GRACE)] {
            if let Some(sig) = signal {
                for &(role, pid) in &self.list {
                    // SAFETY: the pid is our own unreaped child, so it cannot have been reused.
                    unsafe { libc::kill(pid as libc::pid_t, sig) };
                    if !signalled.contains(&role) {
                        signalled.push(role);
                    }
                }
            }
            let start = Instant::now();
            while !self.list.is_empty() && start.elapsed() < grace {
                self.reap();
                if !self.list.is_empty() {
                    std::thread::sleep(Duration::from_millis(2));
                }
            }
            self.reap();
            if self.list.is_empty() {
                break;
            }
        }
        self.end_adopted();
        signalled
    }

    /// Ends the orphans of the children's descendants that the launcher adopted as their
    /// subreaper ([`super::descendants`]).
    fn end_adopted(&self) {
        super::descendants::end_adopted();
    }
}

/// Whether process `pid` is stopped: the state after the command name in `/proc/<pid>/stat` is
/// `T` (stopped by a signal) or `t` (stopped by a tracer).
pub fn process_stopped(pid: u32) -> bool {
    let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else { return false };
    // `pid (comm) S …`: the name may hold spaces and parentheses, so look after the last `)`.
    let state = stat.rfind(')').and_then(|i| stat[i + 1..].split_whitespace().next());
    matches!(state, Some("T" | "t"))
}

impl Drop for Children {
    fn drop(&mut self) {
        if !self.list.is_empty() {
            self.shutdown(Duration::from_millis(500));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stopped_child_is_seen_stopped_and_a_continued_one_is_not() {
        let mut kids = Children::default();
        let role = Role::Agent(1);
        kids.spawn_program(role, Path::new("/bin/sleep"), &["30".to_string()]).unwrap();
        assert!(!kids.is_stopped(role));
        kids.signal(role, libc::SIGSTOP);
        let seen = (0..200).any(|_| {
            std::thread::sleep(Duration::from_millis(5));
            kids.is_stopped(role)
        });
        assert!(seen, "never seen stopped");
        kids.signal(role, libc::SIGCONT);
        let resumed = (0..200).any(|_| {
            std::thread::sleep(Duration::from_millis(5));
            !kids.is_stopped(role)
        });
        assert!(resumed, "never seen running again");
        kids.shutdown(Duration::ZERO);
        assert!(kids.is_empty());
        assert!(!process_stopped(u32::MAX));
    }
}
