//! Helpers for the tests across processes: find the built binaries, give each test its own
//! iceoryx2 domain (prefix) and temp folder, run `launch` under a watchdog, and check that a run
//! left no process and no iceoryx2 file behind.
// Test support: a failed unwrap here is a failed test, with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

/// `target/<profile>/`, where cargo put `launch`, `plant` and `agent`.
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("current exe");
    let dir = exe.parent().and_then(Path::parent).expect("target/<profile>/deps/<test>").to_path_buf();
    for name in ["launch", "plant", "agent", "bridge"] {
        assert!(
            dir.join(name).is_file(),
            "{} is missing: run the tests with `cargo test --release --workspace`, which builds them",
            dir.join(name).display()
        );
    }
    dir
}

pub fn bin(name: &str) -> PathBuf {
    bin_dir().join(name)
}

/// A domain no other test uses: `t<pid>-<tag>-<n>` (at most 32 characters).
pub fn unique_domain(tag: &str) -> String {
    static N: AtomicU32 = AtomicU32::new(0);
    let n = N.fetch_add(1, Ordering::Relaxed);
    let tag: String = tag.chars().filter(|c| c.is_ascii_alphanumeric()).take(14).collect();
    format!("t{}-{tag}-{n}", std::process::id())
}

/// Output of a watched process.
#[derive(Debug)]
pub struct Finished {
    pub status: ExitStatus,
    pub stdout: String,
    pub stderr: String,
}

/// Kills the child (by its pid, which is ours) if the test ends while it still runs. When the
/// test fails (a panic, the watchdog's too), the processes of the child's domain go as well and
/// its iceoryx2 files are removed, so that a failed test leaves nothing behind either.
pub struct Watched {
    child: Option<Child>,
    what: String,
    /// `--domain D` of the command, if it has one.
    domain: Option<String>,
}

impl Watched {
    pub fn spawn(mut cmd: Command, what: &str) -> Self {
        cmd.stdout(Stdio::piped()).stderr(Stdio::piped()).stdin(Stdio::null());
        let args: Vec<String> = cmd.get_args().map(|a| a.to_string_lossy().into_owned()).collect();
        let domain = args.windows(2).find(|w| w[0] == "--domain").map(|w| w[1].clone());
        if FIFO_CHILDREN.get() {
            use std::os::unix::process::CommandExt;
            // SAFETY: between fork and exec only the launcher's `set_fifo` (sched_setscheduler,
            // async-signal-safe); a refusal leaves the child on the normal scheduler (the probe
            // said it is permitted).
            unsafe {
                cmd.pre_exec(|| {
                    let _ = launch::supervision::cpu_placement::set_fifo(0, TEST_RT_PRIORITY);
                    Ok(())
                });
            }
        }
        let child = cmd.spawn().unwrap_or_else(|e| panic!("cannot start {what}: {e}"));
        Self { child: Some(child), what: what.into(), domain }
    }

    pub fn pid(&self) -> u32 {
        self.child.as_ref().map_or(0, |c| c.id())
    }

    /// Waits for the process to end; past `timeout` it is killed and the test fails.
    pub fn wait(mut self, timeout: Duration) -> Finished {
        let f = self.collect(timeout);
        f.unwrap_or_else(|| panic!("watchdog: {} still running after {timeout:?}; killed it", self.what))
    }

    /// Sends `sig`, then waits up to `grace` for the process to end: its output, or `None` if it
    /// was still running (it is then killed). It never panics, so that a `Drop` may call it.
    pub fn end(mut self, sig: i32, grace: Duration) -> Option<Finished> {
        let pid = self.pid();
        if pid == 0 {
            return None;
        }
        signal(pid, sig);
        self.collect(grace)
    }

    /// The process's output once it ends within `timeout`; past it, the process is killed and its
    /// output is not waited for (a child of it may still hold the pipes).
    fn collect(&mut self, timeout: Duration) -> Option<Finished> {
        let start = Instant::now();
        let mut child = self.child.take().expect("child");
        // Read the pipes on threads so that a chatty child never blocks on a full pipe.
        let mut out = child.stdout.take().unwrap();
        let mut err = child.stderr.take().unwrap();
        let t_out = std::thread::spawn(move || {
            let mut s = String::new();
            std::io::Read::read_to_string(&mut out, &mut s).ok();
            s
        });
        let t_err = std::thread::spawn(move || {
            let mut s = String::new();
            std::io::Read::read_to_string(&mut err, &mut s).ok();
            s
        });
        let status = loop {
            if let Ok(Some(status)) = child.try_wait() {
                break status;
            }
            if start.elapsed() > timeout {
                let _ = child.kill();
                let _ = child.wait();
                return None;
            }
            std::thread::sleep(Duration::from_millis(10));
        };
        Some(Finished { status, stdout: t_out.join().unwrap_or_default(), stderr: t_err.join().unwrap_or_default() })
    }
}

impl Drop for Watched {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
        if std::thread::panicking()
            && let Some(d) = self.domain.take()
        {
            clean_failed_domain(&d);
        }
    }
}

/// After a failed test: ends what still runs in `domain` (a unique test domain, so every such
/// process is this test's), then removes the domain's iceoryx2 files.
fn clean_failed_domain(domain: &str) {
    for pid in processes_of(domain) {
        signal(pid, libc::SIGKILL);
    }
    wait_until(Duration::from_secs(5), || processes_of(domain).is_empty());
    if let Ok(d) = ipc::Domain::new(domain) {
        for kind in [ipc::EventKind::Socket, ipc::EventKind::Futex] {
            let _ = ipc::remove_dead_nodes(&d, kind);
        }
        let _ = ipc::remove_domain_files(&d);
    }
}

/// The event kind the suite runs the system with: `FORMATION_TEST_EVENTS` (`socket` or `futex`;
/// socket, the launcher's default, when unset), so that every test across processes can be run
/// over futex events: `FORMATION_TEST_EVENTS=futex cargo test --release -p tests`.
pub fn test_events() -> Option<String> {
    std::env::var("FORMATION_TEST_EVENTS").ok().filter(|k| !k.is_empty())
}

/// `launch ARGS --domain DOMAIN`, with `--events` of [`test_events`] unless the arguments choose
/// the kind themselves, or need socket events (`--remote`: the bridge; a run of a subcommand).
pub fn launch_command(args: &[&str], domain: &str) -> Command {
    let mut cmd = Command::new(bin("launch"));
    cmd.args(args).arg("--domain").arg(domain);
    let subcommand = args.first().is_some_and(|a| !a.starts_with('-'));
    if let Some(kind) = test_events()
        && !subcommand
        && !args.iter().any(|a| *a == "--events" || *a == "--remote")
    {
        cmd.arg("--events").arg(kind);
    }
    cmd
}

/// Runs `launch ARGS` with `--domain DOMAIN` under a watchdog.
pub fn launch(args: &[&str], domain: &str, timeout: Duration) -> Finished {
    Watched::spawn(launch_command(args, domain), &format!("launch {}", args.join(" "))).wait(timeout)
}

/// Runs `launch report DIR` under a watchdog.
pub fn report(dir: &Path) -> Finished {
    let mut cmd = Command::new(bin("launch"));
    cmd.arg("report").arg(dir);
    Watched::spawn(cmd, "launch report").wait(Duration::from_secs(60))
}

/// Pids of the processes started with `--domain DOMAIN`: the run's, whatever program they run.
pub fn processes_of(domain: &str) -> Vec<u32> {
    let mut found = Vec::new();
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return found;
    };
    for e in entries.flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(cmdline) = std::fs::read(e.path().join("cmdline")) else {
            continue;
        };
        let args: Vec<String> = cmdline.split(|b| *b == 0).map(|a| String::from_utf8_lossy(a).into_owned()).collect();
        let in_domain = args.windows(2).any(|w| w[0] == "--domain" && w[1] == domain);
        // Every process of the run takes `--domain DOMAIN` (ours, a user's agent, a bridge behind
        // `ip netns exec`). A zombie has an empty cmdline, so it is not counted: it is no longer
        // running.
        if in_domain {
            found.push(pid);
        }
    }
    found
}

/// The iceoryx2 files of `domain` still in /dev/shm or the iceoryx2 root folder.
pub fn files_of(domain: &str) -> Vec<PathBuf> {
    let domain = ipc::Domain::new(domain).unwrap();
    let prefix = domain.prefix();
    let mut found = Vec::new();
    let mut stack: Vec<PathBuf> = vec!["/dev/shm".into()];
    stack.extend(ipc::resource_dirs(&domain).unwrap().into_iter().skip(1).take(1));
    while let Some(dir) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in entries.flatten() {
            let t = e.file_type().unwrap();
            if t.is_dir() && dir != Path::new("/dev/shm") {
                stack.push(e.path());
            } else if e.file_name().to_string_lossy().starts_with(&prefix) {
                found.push(e.path());
            }
        }
    }
    found
}

/// Fails the test if any process or iceoryx2 file of `domain` is left (waiting up to 2 s for
/// processes that are on their way out).
pub fn assert_domain_clean(domain: &str) {
    let start = Instant::now();
    while !processes_of(domain).is_empty() && start.elapsed() < Duration::from_secs(2) {
        std::thread::sleep(Duration::from_millis(20));
    }
    let procs = processes_of(domain);
    let files = files_of(domain);
    for pid in &procs {
        // SAFETY: these pids run our binaries with this test's unique domain, so they are ours.
        unsafe { libc::kill(*pid as libc::pid_t, libc::SIGKILL) };
    }
    assert!(procs.is_empty(), "processes of domain {domain} left running: {procs:?}");
    assert!(files.is_empty(), "iceoryx2 files of domain {domain} left behind: {files:?}");
}

/// Parses `summary.json` of a run folder.
pub fn summary(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json");
    serde_json::from_str(&text).expect("summary.json is JSON")
}

/// The bad scenario fixtures, with their `# expect:` lines.
pub fn bad_fixtures() -> Vec<(PathBuf, Vec<String>)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenario/tests/fixtures/bad");
    let mut out: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| {
            let expect = std::fs::read_to_string(&p)
                .unwrap()
                .lines()
                .filter_map(|l| l.strip_prefix("# expect: ").map(str::to_string))
                .collect();
            (p, expect)
        })
        .collect();
    out.sort();
    out
}

/// The pid of the running `binary` (`plant`, `agent`, `launch`) of `domain`; for `agent`, the one
/// with `--id ID`.
pub fn pid_of(domain: &str, binary: &str, id: Option<u32>) -> Option<u32> {
    processes_of(domain).into_iter().find(|pid| {
        let Ok(cmdline) = std::fs::read(format!("/proc/{pid}/cmdline")) else {
            return false;
        };
        let args: Vec<String> = cmdline.split(|b| *b == 0).map(|a| String::from_utf8_lossy(a).into_owned()).collect();
        let name_ok = args.first().and_then(|a| Path::new(a).file_name()).is_some_and(|n| n == binary);
        let id_ok = id.is_none_or(|id| args.windows(2).any(|w| w[0] == "--id" && w[1] == id.to_string()));
        name_ok && id_ok
    })
}

/// Polls `cond` every 10 ms until it holds (true) or `timeout` passes (false).
pub fn wait_until(timeout: Duration, mut cond: impl FnMut() -> bool) -> bool {
    let start = Instant::now();
    loop {
        if cond() {
            return true;
        }
        if start.elapsed() > timeout {
            return false;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Starts `launch ARGS --domain DOMAIN` and returns it running, under a watchdog.
pub fn start_launch(args: &[&str], domain: &str) -> Watched {
    Watched::spawn(launch_command(args, domain), &format!("launch {}", args.join(" ")))
}

/// Starts `agent --id ID --domain DOMAIN` by hand, as a user would.
pub fn start_agent(id: u32, domain: &str) -> Watched {
    let mut cmd = Command::new(bin("agent"));
    cmd.arg("--id").arg(id.to_string()).arg("--domain").arg(domain);
    Watched::spawn(cmd, &format!("agent --id {id}"))
}

/// Waits until every process of a three-robot run in `domain` is up and connected (the agents hold
/// their locks and the first ticks have gone round).
pub fn wait_for_live_run(domain: &str) {
    assert!(
        wait_until(Duration::from_secs(20), || (1..=3).all(|i| pid_of(domain, "agent", Some(i)).is_some())
            && pid_of(domain, "plant", None).is_some()),
        "the run in {domain} did not come up"
    );
    std::thread::sleep(Duration::from_millis(500));
}

/// How many ticks `DIR/run.bin` holds now (0 before the launcher made it). The launcher flushes
/// each tick's frame, so a live run's file is a readable prefix.
pub fn recorded_ticks(dir: &Path) -> u64 {
    use launch::run_folder::recording::RecordReader;
    let Ok(mut r) = RecordReader::open(&dir.join("run.bin")) else {
        return 0;
    };
    while let Ok(Some(_)) = r.next_frame() {}
    r.frames_read()
}

/// Waits until the run recording into `dir` holds at least `n` ticks, so that a test acts (a
/// signal, a kill) on what the run did, never on how long it has had; fails naming what it saw.
pub fn wait_for_ticks(dir: &Path, n: u64) {
    let timeout = Duration::from_secs(60);
    let held = wait_until(timeout, || recorded_ticks(dir) >= n);
    assert!(held, "{} held {} ticks after {timeout:?}, not {n}", dir.join("run.bin").display(), recorded_ticks(dir));
}

/// The last `lines` lines of a process's output, for a failing test's message.
pub fn tail(text: &str, lines: usize) -> String {
    let all: Vec<&str> = text.lines().collect();
    all[all.len().saturating_sub(lines)..].join("\n")
}

/// The threads of process `pid` as (thread id, name, whether it blocks SIGINT, SIGTERM and
/// SIGHUP all three), from `/proc/PID/task/*/status`; the main thread's id is `pid`.
pub fn thread_signal_masks(pid: u32) -> Vec<(u32, String, bool)> {
    const TERMINATION: u64 = (1 << (libc::SIGHUP - 1)) | (1 << (libc::SIGINT - 1)) | (1 << (libc::SIGTERM - 1));
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else { return Vec::new() };
    let mut threads = Vec::new();
    for task in tasks.flatten() {
        let Some(tid) = task.file_name().to_str().and_then(|t| t.parse().ok()) else { continue };
        let Ok(status) = std::fs::read_to_string(task.path().join("status")) else { continue };
        let field = |name: &str| status.lines().find_map(|l| l.strip_prefix(name)).map(str::trim).unwrap_or("");
        let Ok(blocked) = u64::from_str_radix(field("SigBlk:"), 16) else { continue };
        threads.push((tid, field("Name:").to_string(), blocked & TERMINATION == TERMINATION));
    }
    threads.sort();
    threads
}

/// Sends `signal` to `pid` (a process of this test's own domain).
pub fn signal(pid: u32, signal: i32) {
    // SAFETY: the pid was found running one of our binaries with this test's unique domain.
    unsafe { libc::kill(pid as libc::pid_t, signal) };
}

static CPU: std::sync::RwLock<()> = std::sync::RwLock::new(());
/// How many [`realtime`] tests run under SCHED_FIFO at once. Two: their processes take a few %
/// of a core each (one tick's work is about 0.4 ms of CPU in 50 ms), so two runs under FIFO leave
/// each other's deadlines alone, and their chain, the suite's floor, takes half as long.
pub const FIFO_AT_ONCE: u32 = 2;
/// The [`realtime`] tests running under SCHED_FIFO now.
static FIFO: std::sync::Mutex<u32> = std::sync::Mutex::new(0);
static FIFO_FREED: std::sync::Condvar = std::sync::Condvar::new();

/// A place among the [`FIFO_AT_ONCE`] realtime tests that may run at once.
pub struct FifoPlace(());

impl FifoPlace {
    fn take() -> Self {
        let mut running = FIFO.lock().unwrap_or_else(|e| e.into_inner());
        while *running >= FIFO_AT_ONCE {
            running = FIFO_FREED.wait(running).unwrap_or_else(|e| e.into_inner());
        }
        *running += 1;
        Self(())
    }
}

impl Drop for FifoPlace {
    fn drop(&mut self) {
        let mut running = FIFO.lock().unwrap_or_else(|e| e.into_inner());
        *running -= 1;
        FIFO_FREED.notify_one();
    }
}
/// The SCHED_FIFO priority of the processes a [`realtime`] test starts.
pub const TEST_RT_PRIORITY: u32 = 10;

/// Held by a test that runs alone: one that keeps both cores busy or measures (the benchmarks),
/// or a [`realtime`] one where SCHED_FIFO cannot be had.
pub fn exclusive() -> std::sync::RwLockWriteGuard<'static, ()> {
    let start = Instant::now();
    let g = CPU.write().unwrap_or_else(|e| e.into_inner());
    note_lock_wait("exclusive", start);
    g
}

/// Held by every other test that starts processes: these may run together.
pub fn shared_cpu() -> std::sync::RwLockReadGuard<'static, ()> {
    let start = Instant::now();
    let g = CPU.read().unwrap_or_else(|e| e.into_inner());
    note_lock_wait("shared", start);
    g
}

/// What a [`realtime`] test holds.
pub enum Realtime {
    /// Every process the test's thread starts through [`Watched`] (its launcher, bridges and
    /// agents, and so all of theirs) runs under SCHED_FIFO, as `launch --rt-priority` runs a
    /// robot's: a busy shared test beside it cannot make them late. The test's own threads (an
    /// attacker, a token churner) stay on the normal scheduler.
    Fifo { _place: FifoPlace, _shared: std::sync::RwLockReadGuard<'static, ()> },
    /// SCHED_FIFO is not permitted (no CAP_SYS_NICE, `ulimit -r` 0): the test runs alone.
    Alone(std::sync::RwLockWriteGuard<'static, ()>),
}

thread_local! {
    /// Set while this thread holds [`Realtime::Fifo`].
    static FIFO_CHILDREN: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Held by a test that counts the late commands of a realtime run exactly: on a 2-core machine a
/// busy neighbour test could make an agent miss its 25 ms deadline, failing the test for a reason
/// that is not the system's. Where SCHED_FIFO is permitted (as root, in CI) the test's processes
/// run under it and it shares the cores with the other tests ([`FIFO_AT_ONCE`] realtime tests at a
/// time);
/// elsewhere, or with `FORMATION_TEST_FIFO=0`, it holds [`exclusive`] and runs alone.
pub fn realtime() -> Realtime {
    let start = Instant::now();
    if std::env::var_os("FORMATION_TEST_FIFO").is_none_or(|v| v != "0") && fifo_permitted() {
        let place = FifoPlace::take();
        let shared = CPU.read().unwrap_or_else(|e| e.into_inner());
        FIFO_CHILDREN.set(true);
        note_lock_wait("realtime", start);
        return Realtime::Fifo { _place: place, _shared: shared };
    }
    let g = CPU.write().unwrap_or_else(|e| e.into_inner());
    note_lock_wait("exclusive", start);
    Realtime::Alone(g)
}

impl Drop for Realtime {
    fn drop(&mut self) {
        FIFO_CHILDREN.set(false);
    }
}

/// Whether this process may put a thread under SCHED_FIFO (tried once, on a thread of its own).
fn fifo_permitted() -> bool {
    static PERMITTED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *PERMITTED.get_or_init(|| {
        std::thread::spawn(|| {
            let param = libc::sched_param { sched_priority: TEST_RT_PRIORITY as libc::c_int };
            // SAFETY: pthread_self() is this live thread, which ends right after.
            unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) == 0 }
        })
        .join()
        .unwrap_or(false)
    })
}

/// With `FORMATION_TEST_LOCK_LOG=FILE`, appends `TEST KIND WAITED_S` for each test's wait for the
/// CPU lock, so that `scripts/test-times` can tell a test's own time from its wait for others.
fn note_lock_wait(kind: &str, start: Instant) {
    let Some(path) = std::env::var_os("FORMATION_TEST_LOCK_LOG") else { return };
    let name = std::thread::current().name().unwrap_or("?").to_string();
    let line = format!("{name} {kind} {:.3}\n", start.elapsed().as_secs_f64());
    if let Ok(mut f) = std::fs::OpenOptions::new().create(true).append(true).open(path) {
        let _ = std::io::Write::write_all(&mut f, line.as_bytes());
    }
}

/// The Python of the test virtual environment (`target/py-venv`, made by `python/setup-venv.sh`
/// on first use: `iceoryx2==0.10.0` from the package registry, pytest and the `formation`
/// package), so that `cargo test` needs nothing set up by hand.
pub fn venv_python() -> PathBuf {
    static PY: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    PY.get_or_init(|| {
        let root = repo_root();
        let venv = root.join("target/py-venv");
        let out = Command::new("bash")
            .arg(root.join("python/setup-venv.sh"))
            .arg(&venv)
            .output()
            .expect("run python/setup-venv.sh");
        assert!(
            out.status.success(),
            "python/setup-venv.sh failed ({}):\n{}\n{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        venv.join("bin/python")
    })
    .clone()
}

/// The repository's root folder.
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("tests/ is in the repository").to_path_buf()
}
