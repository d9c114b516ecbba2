//! `launch bench --ros2`: the ROS 2 hop at 20 Hz. A realtime run of the real launcher with robot 2
//! driven by the example rclpy node (`launch --agent 2=ros2`, `examples/ros2/paper_node.py` in
//! `target/ros-venv`, on a ROS domain id of its own with localhost discovery), robots 1 and 3 by
//! our agents over iceoryx2 in the same run: each robot's hops from `run.bin`, the bridge's own
//! ROS 2 round trip from its log, and the plant's whole tick (sample out → last command in), which
//! bounds robot 2's loop from the plant's sample through rclpy back to the plant.

use crate::error::BenchError;
use crate::fastdds_shm;
use crate::stats::HopStats;
use ipc::Domain;
use launch::report::write_atomic;
use launch::run_folder::recording::read_recording;
use launch::run_folder::tables::RUN_BIN;
use launch::supervision::children::bin_dir;
use math::stats::Percentiles;
use messages::plant_to_launch::CommandSource;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// What `launch bench --ros2` measures.
#[derive(Debug, Clone)]
pub struct Ros2BenchOptions {
    pub out: PathBuf,
    /// Seconds of the realtime run; 3 with `quick`, 60 otherwise.
    pub realtime_s: Option<f64>,
    /// `--quick`: 3 s unless `realtime_s`.
    pub quick: bool,
    /// The Python of the ROS venv (`--ros-python`, default `target/ros-venv/bin/python`).
    pub python: PathBuf,
    /// The rclpy node driving robot 2 (`examples/ros2/paper_node.py`).
    pub node: PathBuf,
}

/// The robot the rclpy node drives.
pub const ROS_ROBOT: u32 = 2;

/// ROS domain ids the bench takes (the tests take 1 to 101), with the tests' lock files.
const ROS_IDS: std::ops::RangeInclusive<u16> = 102..=232;

/// The bridge's logged round trip: sensing published → the cmd_vel that answers it taken, µs.
#[derive(Debug, Clone, Serialize)]
pub struct RoundTrip {
    pub samples: usize,
    pub p50_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
}

/// `bench-ros2.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Ros2BenchReport {
    pub rate_hz: f64,
    pub realtime_s: f64,
    pub ticks: usize,
    /// The run's iceoryx2 domain and ROS domain id.
    pub domain: String,
    pub ros_domain_id: u16,
    /// What drove each robot (`agent`, or the program's argv).
    pub agents: Vec<String>,
    /// Robot 2's plant → bridge and bridge → plant (both over iceoryx2; the ROS 2 part is between).
    pub ros2_iceoryx2_hops: HopStats,
    /// The bridge's own figure: sensing published on DDS → its cmd_vel taken (two DDS hops over
    /// loopback and the node's callback). `None` when its log had no such line.
    pub ros2_round_trip: Option<RoundTrip>,
    /// Per tick with every robot fresh: the plant's sample sent → every command in and the frame
    /// sent. Robot 2's command comes last, so this bounds (from above, by the plant's step) its
    /// whole loop: plant → bridge → rclpy → bridge → plant.
    pub plant_tick_with_ros2: Percentiles,
    /// Robots 1 and 3 together (our agents over iceoryx2, the same run).
    pub iceoryx2_hops: HopStats,
    /// Every robot's hops (`robot 1`, …).
    pub hops_per_robot: BTreeMap<String, HopStats>,
    /// Robot-ticks whose command was not fresh at the deadline, per robot.
    pub late_commands_per_robot: Vec<usize>,
    /// The Zenoh bridge's realtime hops (remote agents), when `OUT/bench-remote.json` of a
    /// `launch bench --remote` is there: its `realtime_plant_to_agent` and `realtime_agent_to_plant`.
    pub zenoh_reference: Option<serde_json::Value>,
}

fn failed(what: impl std::fmt::Display) -> BenchError {
    BenchError::Failed { what: what.to_string() }
}

/// A ROS domain id no test or other bench uses while held (an exclusive `flock` on
/// `/tmp/formation-ros-domain-ID.lock`, as the tests take theirs).
struct RosDomainId {
    id: u16,
    _lock: std::fs::File,
}

impl RosDomainId {
    fn take() -> Result<Self, BenchError> {
        use std::os::fd::AsRawFd;
        for id in ROS_IDS {
            let path = format!("/tmp/formation-ros-domain-{id}.lock");
            let f = std::fs::OpenOptions::new()
                .create(true)
                .truncate(false)
                .write(true)
                .open(&path)
                .map_err(|e| failed(format!("{path}: {e}")))?;
            // SAFETY: flock on a file descriptor we own.
            if unsafe { libc::flock(f.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } == 0 {
                return Ok(Self { id, _lock: f });
            }
        }
        Err(failed(format!("no free ROS domain id in {}..={}", ROS_IDS.start(), ROS_IDS.end())))
    }

    /// The environment of every process that speaks ROS 2.
    fn env(&self, cmd: &mut Command, out: &Path) {
        cmd.env("ROS_DOMAIN_ID", self.id.to_string())
            .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
            .env("ROS_LOG_DIR", out.join("ros2-log"));
    }
}

/// A child of the bench, ended on drop: SIGINT (what the node and the launcher end cleanly on),
/// then SIGKILL after `grace`; always waited for.
struct Owned {
    child: Child,
    grace: Duration,
}

impl Owned {
    fn spawn(mut cmd: Command, log: &Path, what: &str, grace: Duration) -> Result<Self, BenchError> {
        let file = std::fs::File::create(log).map_err(|e| failed(format!("{}: {e}", log.display())))?;
        let err = file.try_clone().map_err(|e| failed(format!("{}: {e}", log.display())))?;
        cmd.stdin(Stdio::null()).stdout(file).stderr(err);
        let child = cmd.spawn().map_err(|e| failed(format!("cannot start {what}: {e}")))?;
        Ok(Self { child, grace })
    }

    /// Its exit status within `timeout`, or `None` (still running).
    fn wait_for(&mut self, timeout: Duration) -> Option<std::process::ExitStatus> {
        let start = Instant::now();
        loop {
            match self.child.try_wait() {
                Ok(Some(s)) => return Some(s),
                Ok(None) if start.elapsed() < timeout => std::thread::sleep(Duration::from_millis(50)),
                _ => return None,
            }
        }
    }
}

impl Drop for Owned {
    fn drop(&mut self) {
        if matches!(self.child.try_wait(), Ok(Some(_))) {
            return;
        }
        // Its Fast DDS segments (an rclpy node's), read while it runs: a clean end removes them,
        // a kill leaves them, and they are removed here once it is gone.
        let segments = fastdds_shm::segments_of(self.child.id());
        // SAFETY: a signal to our own child, which is not yet waited for (its pid is not reused).
        unsafe { libc::kill(self.child.id() as libc::pid_t, libc::SIGINT) };
        if self.wait_for(self.grace).is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
        fastdds_shm::remove_unheld(Path::new(fastdds_shm::SHM_DIR), &segments, None);
    }
}

/// The run's seconds, or what is wrong with the options (bad input: exit 2), naming the flag.
pub fn check(opts: &Ros2BenchOptions) -> Result<f64, String> {
    for (flag, path) in [("--ros-python", &opts.python), ("the node", &opts.node)] {
        if !path.is_file() {
            return Err(format!(
                "{flag} {}: no such file (python/setup-ros-venv.sh makes target/ros-venv; run from the repository root)",
                path.display()
            ));
        }
    }
    let seconds = opts.realtime_s.unwrap_or(if opts.quick { 3.0 } else { 60.0 });
    if !(seconds.is_finite() && (1.0..=3600.0).contains(&seconds)) {
        return Err(format!("--realtime {seconds}: give 1 to 3600 seconds with --ros2"));
    }
    Ok(seconds)
}

/// Runs the ROS 2 bench; writes `bench-ros2.json` into `opts.out`.
pub fn run(opts: &Ros2BenchOptions) -> Result<Ros2BenchReport, BenchError> {
    let seconds = check(opts).map_err(failed)?;
    std::fs::create_dir_all(&opts.out)
        .map_err(|e| failed(format!("--out {}: cannot create it: {e}", opts.out.display())))?;
    let ros = RosDomainId::take()?;
    let domain = Domain::new(&format!("bros2{}", std::process::id()))?;
    eprintln!("bench --ros2: realtime 20 Hz for {seconds} s, robot 2 driven by rclpy (ROS domain id {})", ros.id);
    let dir = opts.out.join("ros2-realtime-run");
    let result = realtime(opts, seconds, &domain, &ros, &dir);
    let _ = ipc::remove_dead_nodes(&domain, ipc::EventKind::Socket);
    let _ = ipc::remove_domain_files(&domain);
    // The port files Fast DDS leaves after its last listener, of the domain id only we hold.
    fastdds_shm::remove_unheld(Path::new(fastdds_shm::SHM_DIR), &[], Some(ros.id));
    result?;
    let mut report = figures(&dir, seconds, &domain, ros.id)?;
    report.zenoh_reference = zenoh_reference(&opts.out.join("bench-remote.json"));
    let json = serde_json::to_string_pretty(&report).map_err(failed)? + "\n";
    write_atomic(&opts.out.join("bench-ros2.json"), json.as_bytes())?;
    Ok(report)
}

/// The realtime run into `dir`: the node first, then the launcher, both ended by pid however this
/// returns.
fn realtime(
    opts: &Ros2BenchOptions,
    seconds: f64,
    domain: &Domain,
    ros: &RosDomainId,
    dir: &Path,
) -> Result<(), BenchError> {
    let _ = std::fs::remove_dir_all(dir);
    let mut node = Command::new(&opts.python);
    node.arg(&opts.node).args(["--ros-args", "-p", &format!("robot:={ROS_ROBOT}")]);
    ros.env(&mut node, &opts.out);
    let node = Owned::spawn(node, &opts.out.join("ros2-node.log"), "the rclpy node", Duration::from_secs(5))?;
    let mut cmd = Command::new(bin_dir().join("launch"));
    cmd.args(["--mode", "realtime", "--quiet", "--no-plots", "--no-mcap", "--duration", &seconds.to_string()]);
    cmd.args(["--domain", domain.as_str(), "--agent", &format!("{ROS_ROBOT}=ros2"), "--connect-timeout", "60"]);
    cmd.arg("--out").arg(dir);
    ros.env(&mut cmd, &opts.out);
    let log = opts.out.join("ros2-launch.log");
    let mut launch = Owned::spawn(cmd, &log, "launch", Duration::from_secs(15))?;
    // Discovery (up to the connect timeout), the run, its shutdown.
    let status = launch.wait_for(Duration::from_secs_f64(seconds + 90.0));
    drop(launch);
    drop(node);
    let text = std::fs::read_to_string(&log).unwrap_or_default();
    let tail: Vec<&str> = text.lines().rev().take(20).collect::<Vec<_>>().into_iter().rev().collect();
    match status {
        Some(s) if s.success() => Ok(()),
        Some(s) => Err(failed(format!("the ROS 2 realtime run failed ({s}):\n{}", tail.join("\n")))),
        None => Err(failed(format!("the ROS 2 realtime run did not end within {} s (stopped)", seconds + 90.0))),
    }
}

fn hop_stats(p2a: &mut [u64], a2p: &mut [u64]) -> HopStats {
    HopStats { plant_to_agent: Percentiles::of(p2a), agent_to_plant: Percentiles::of(a2p) }
}

/// The figures of the run in `dir`.
fn figures(dir: &Path, seconds: f64, domain: &Domain, ros_domain_id: u16) -> Result<Ros2BenchReport, BenchError> {
    let rec = read_recording(&dir.join(RUN_BIN))?;
    let n = rec.frames.first().map_or(0, |f| f.robots.len());
    let (mut per, mut late) = (vec![(Vec::new(), Vec::new()); n], vec![0; n]);
    let mut tick_ns = Vec::new();
    for f in &rec.frames {
        for (i, r) in f.robots.iter().enumerate() {
            if r.source() == CommandSource::Fresh {
                per[i].0.push(r.sensing_latency_ns);
                per[i].1.push(r.command_latency_ns);
            } else {
                late[i] += 1;
            }
        }
        if f.robots.iter().all(|r| r.source() == CommandSource::Fresh) {
            tick_ns.push(f.timing.frame_sent_ns.saturating_sub(f.timing.tick_received_ns));
        }
    }
    let r2 = ROS_ROBOT as usize - 1;
    if n <= r2 {
        return Err(failed(format!("the ROS 2 run has {n} robots, no robot {ROS_ROBOT}")));
    }
    let (mut ours_p2a, mut ours_a2p) = (Vec::new(), Vec::new());
    for (_, (p, a)) in per.iter().enumerate().filter(|(i, _)| *i != r2) {
        ours_p2a.extend_from_slice(p);
        ours_a2p.extend_from_slice(a);
    }
    let hops_per_robot =
        per.iter_mut().enumerate().map(|(i, (p, a))| (format!("robot {}", i + 1), hop_stats(p, a))).collect();
    let (p, a) = &mut per[r2];
    let log = std::fs::read_to_string(dir.join("logs").join(format!("agent-{ROS_ROBOT}.log"))).unwrap_or_default();
    Ok(Ros2BenchReport {
        rate_hz: rec.header.scenario.rate_hz,
        realtime_s: seconds,
        ticks: rec.frames.len(),
        domain: domain.to_string(),
        ros_domain_id,
        agents: rec
            .header
            .scenario
            .robots
            .iter()
            .map(|r| r.agent.as_ref().map_or_else(|| "agent".into(), |a| a.join(" ")))
            .collect(),
        ros2_iceoryx2_hops: hop_stats(p, a),
        ros2_round_trip: log.lines().rev().find_map(round_trip),
        plant_tick_with_ros2: Percentiles::of(&mut tick_ns),
        iceoryx2_hops: hop_stats(&mut ours_p2a, &mut ours_a2p),
        hops_per_robot,
        late_commands_per_robot: late,
        zenoh_reference: None,
    })
}

/// The bridge's line "… ROS 2 round trip (…) over N ticks: p50 X us, p99 Y us, max Z us".
fn round_trip(line: &str) -> Option<RoundTrip> {
    let rest = line.split("ROS 2 round trip").nth(1)?.split(" over ").nth(1)?;
    let (count, rest) = rest.split_once(" ticks: ")?;
    let mut v = rest.split(", ").map(|f| f.split(' ').nth(1).and_then(|x| x.parse::<f64>().ok()));
    let (p50_us, p99_us, max_us) = (v.next()??, v.next()??, v.next()??);
    Some(RoundTrip { samples: count.trim().parse().ok()?, p50_us, p99_us, max_us })
}

/// The realtime hops of `launch bench --remote`'s JSON, when it is there.
fn zenoh_reference(path: &Path) -> Option<serde_json::Value> {
    let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()?;
    let hop = |k: &str| j.get(k).cloned();
    Some(serde_json::json!({
        "file": path.display().to_string(),
        "realtime_s": hop("realtime_s")?,
        "realtime_plant_to_agent": hop("realtime_plant_to_agent")?,
        "realtime_agent_to_plant": hop("realtime_agent_to_plant")?,
    }))
}

/// The table `launch bench --ros2` prints.
pub fn table(r: &Ros2BenchReport) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "realtime {} Hz, {} s, {} ticks: robot 2 driven by rclpy through ros2-bridge, robots 1 and 3 by our agents, µs",
        r.rate_hz, r.realtime_s, r.ticks
    );
    let _ = writeln!(s, "  {:<52}{:>9}{:>9}{:>9}{:>8}", "hop", "p50", "p99", "max", "n");
    let row = |s: &mut String, name: &str, p: &Percentiles| {
        let _ = writeln!(s, "  {name:<52}{:>9.1}{:>9.1}{:>9.1}{:>8}", p.p50_us, p.p99_us, p.max_us, p.samples);
    };
    row(&mut s, "iceoryx2: plant → agent (robots 1, 3)", &r.iceoryx2_hops.plant_to_agent);
    row(&mut s, "iceoryx2: agent → plant (robots 1, 3)", &r.iceoryx2_hops.agent_to_plant);
    row(&mut s, "robot 2: plant → ros2-bridge (iceoryx2)", &r.ros2_iceoryx2_hops.plant_to_agent);
    row(&mut s, "robot 2: ros2-bridge → plant (iceoryx2)", &r.ros2_iceoryx2_hops.agent_to_plant);
    if let Some(t) = &r.ros2_round_trip {
        let _ = writeln!(
            s,
            "  {:<52}{:>9.1}{:>9.1}{:>9.1}{:>8}",
            "ROS 2 round trip: bridge → rclpy node → bridge", t.p50_us, t.p99_us, t.max_us, t.samples
        );
    }
    row(&mut s, "plant: sample out → robot 2's command in (≤, per tick)", &r.plant_tick_with_ros2);
    if let Some(z) = &r.zenoh_reference {
        let f = |k: &str, q: &str| z[k]["remote"][q].as_f64().unwrap_or(f64::NAN);
        let _ = writeln!(
            s,
            "  {:<52}{:>9.1}{:>9.1}",
            "Zenoh bridge: plant → remote agent (bench-remote.json)",
            f("realtime_plant_to_agent", "p50_us"),
            f("realtime_plant_to_agent", "p99_us")
        );
        let _ = writeln!(
            s,
            "  {:<52}{:>9.1}{:>9.1}",
            "Zenoh bridge: remote agent → plant (bench-remote.json)",
            f("realtime_agent_to_plant", "p50_us"),
            f("realtime_agent_to_plant", "p99_us")
        );
    }
    let late: Vec<String> = r.late_commands_per_robot.iter().map(usize::to_string).collect();
    let _ = writeln!(s, "  late commands per robot: {}", late.join(", "));
    s
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_bridges_round_trip_line_is_read() {
        let line = "ros2-bridge: robot 2: ROS 2 round trip (sensing published -> its cmd_vel taken) over 401 ticks: p50 1836.2 us, p99 5610.0 us, max 6274.5 us";
        let t = super::round_trip(line).unwrap();
        assert_eq!((t.samples, t.p50_us, t.p99_us, t.max_us), (401, 1836.2, 5610.0, 6274.5));
        assert!(super::round_trip("agent 2: something else").is_none());
    }
}
