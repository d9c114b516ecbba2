//! The ROS 2 bridge against real rclpy (Fast DDS) from the package registry: an rclpy subscriber
//! sees `/robotN/odom` equal to poses.csv, `/tf`, `/clock` and the separation errors; the example
//! node (`examples/ros2/paper_node.py`) drives robot 2 in lockstep as the all-Rust run does;
//! killing the node holds and then stops robot 2, a new node brings it back; a NaN or absurd
//! cmd_vel is refused. Each test has its own ROS domain id (a lock file per id) and discovers on
//! localhost only; rclpy logs into the test's temp folder. rclpy's nodes are ended by SIGINT and
//! must leave no Fast DDS shared-memory file; a node killed on purpose has its files removed once
//! it is gone, and so has the test's domain's port files (`bench::fastdds_shm`).

use bench::fastdds_shm;
use launch::run_folder::recording::RecordReader;
use messages::plant_to_launch::CommandSource;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;
use tests::*;

const WATCHDOG: Duration = Duration::from_secs(180);
/// How long an rclpy node may take to end after SIGINT (its shutdown, on a loaded machine).
const NODE_GRACE: Duration = Duration::from_secs(30);

fn shm() -> &'static Path {
    Path::new(fastdds_shm::SHM_DIR)
}

/// The Python of `target/ros-venv` (rclpy, the message packages, tf2_msgs built locally),
/// made once by `python/setup-ros-venv.sh` (which locks against a second caller).
fn ros_python() -> PathBuf {
    static PY: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    PY.get_or_init(|| {
        let root = repo_root();
        let venv = root.join("target/ros-venv");
        let out = Command::new("bash")
            .arg(root.join("python/setup-ros-venv.sh"))
            .arg(&venv)
            .output()
            .expect("run python/setup-ros-venv.sh");
        assert!(
            out.status.success(),
            "python/setup-ros-venv.sh failed ({}):\n{}\n{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        venv.join("bin/python")
    })
    .clone()
}

/// A ROS domain id no other test (of this run or another) uses while this is held: an exclusive
/// `flock` on `/tmp/formation-ros-domain-ID.lock`, ids 1 to 101 (0 is the users' default), the
/// search starting at a place derived from the test's iceoryx2 domain.
struct RosDomainId {
    id: u16,
    _lock: std::fs::File,
}

impl RosDomainId {
    fn take(iox_domain: &str) -> Self {
        use std::os::fd::AsRawFd;
        let start = iox_domain.bytes().fold(7u32, |h, b| h.wrapping_mul(31).wrapping_add(b as u32)) % 101;
        for attempt in 0..(101 * 20) {
            let id = ((start + attempt) % 101 + 1) as u16;
            let f = std::fs::OpenOptions::new()
                .create(true)
                .truncate(false)
                .write(true)
                .open(format!("/tmp/formation-ros-domain-{id}.lock"))
                .unwrap();
            // SAFETY: flock on a file descriptor we own.
            if unsafe { libc::flock(f.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } == 0 {
                return Self { id, _lock: f };
            }
            if attempt % 101 == 100 {
                std::thread::sleep(Duration::from_millis(100));
            }
        }
        panic!("no free ROS domain id in 1..=101");
    }

    /// The environment of every process of the test that speaks ROS 2.
    fn env(&self, cmd: &mut Command, tmp: &Path) {
        cmd.env("ROS_DOMAIN_ID", self.id.to_string())
            .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
            .env("ROS_LOG_DIR", tmp.join("ros-log"));
    }
}

/// A test's iceoryx2 domain, temp folder and ROS domain.
struct Setup {
    domain: String,
    tmp: tempfile::TempDir,
    ros: RosDomainId,
}

impl Setup {
    fn new(tag: &str) -> Self {
        let domain = unique_domain(tag);
        let ros = RosDomainId::take(&domain);
        Self { domain, tmp: tempfile::tempdir().unwrap(), ros }
    }

    fn out(&self, name: &str) -> PathBuf {
        self.tmp.path().join(name)
    }

    /// `launch ARGS` recording into `out(name)`, with the ROS environment (the bridge inherits it).
    fn launch(&self, name: &str, args: &[&str]) -> Watched {
        let mut cmd = Command::new(bin("launch"));
        cmd.args(["--quiet", "--no-plots", "--no-mcap", "--out"]).arg(self.out(name)).args(args);
        cmd.arg("--domain").arg(&self.domain);
        self.ros.env(&mut cmd, self.tmp.path());
        Watched::spawn(cmd, &format!("launch {}", args.join(" ")))
    }

    /// An rclpy script of `path` with `args`.
    fn python(&self, path: &Path, args: &[&str], what: &str) -> RosNode {
        let mut cmd = Command::new(ros_python());
        cmd.arg(path).args(args);
        self.ros.env(&mut cmd, self.tmp.path());
        RosNode { w: Some(Watched::spawn(cmd, what)), what: what.into() }
    }

    /// The example node driving robot 2.
    fn paper_node(&self) -> RosNode {
        self.python(&repo_root().join("examples/ros2/paper_node.py"), &[], "paper_node.py")
    }

    /// Once every process of the test has ended: removes the Fast DDS port files of the test's
    /// ROS domain (Fast DDS leaves them after their last listener), none of which a live process
    /// may still hold.
    fn assert_fastdds_clean(&self) {
        let r = fastdds_shm::remove_unheld(shm(), &[], Some(self.ros.id));
        assert!(r.held.is_empty(), "Fast DDS files of ROS domain {} still held by a live process: {:?}", self.ros.id, r.held);
    }

    /// The example node driving robot 2 with TwistStamped.
    fn stamped_paper_node(&self) -> RosNode {
        let args = ["--ros-args", "-p", "stamped:=true"];
        self.python(&repo_root().join("examples/ros2/paper_node.py"), &args, "paper_node.py stamped")
    }
}

impl Drop for Setup {
    /// Also when the test failed: the domain's port files, before its id is given up.
    fn drop(&mut self) {
        fastdds_shm::remove_unheld(shm(), &[], Some(self.ros.id));
    }
}

/// An rclpy process of the test. Ended by SIGINT, as a user ends a node, rclpy shuts down and
/// Fast DDS removes the node's shared-memory segment itself; killed (or left running by a failed
/// test, then ended here), its segments, read from `/proc` while it ran, are removed once it is
/// gone.
struct RosNode {
    w: Option<Watched>,
    what: String,
}

impl RosNode {
    fn pid(&self) -> u32 {
        self.w.as_ref().map_or(0, Watched::pid)
    }

    /// SIGINT: it must exit 0 within [`NODE_GRACE`] and leave none of its Fast DDS segments.
    fn end(mut self) -> Finished {
        let segments = fastdds_shm::segments_of(self.pid());
        let f = self.w.take().and_then(|w| w.end(libc::SIGINT, NODE_GRACE));
        let left: Vec<&String> = segments.iter().filter(|g| shm().join(g).exists()).collect();
        let held = fastdds_shm::remove_unheld(shm(), &segments, None).held;
        let f = f.unwrap_or_else(|| panic!("{} still running {NODE_GRACE:?} after SIGINT; killed it", self.what));
        ok(&f, &format!("{} after SIGINT", self.what));
        assert!(left.is_empty(), "{} ended by SIGINT left its Fast DDS segments {left:?} (held: {held:?})", self.what);
        f
    }

    /// Waits for a node that ends by itself; past `timeout` it is killed and the test fails.
    fn wait(mut self, timeout: Duration) -> Finished {
        self.w.take().expect("a running node").wait(timeout)
    }

    /// SIGKILL, as a crash: Fast DDS leaves the node's segments, which are removed once it is
    /// gone. Returns them.
    fn kill(mut self) -> Vec<String> {
        let segments = fastdds_shm::segments_of(self.pid());
        if let Some(w) = self.w.take() {
            let _ = w.end(libc::SIGKILL, NODE_GRACE);
        }
        let r = fastdds_shm::remove_unheld(shm(), &segments, None);
        assert!(r.held.is_empty(), "{}: its segments {:?} still held after it was killed", self.what, r.held);
        assert!(segments.iter().all(|g| !shm().join(g).exists()), "{}: {segments:?} not removed", self.what);
        segments
    }
}

impl Drop for RosNode {
    fn drop(&mut self) {
        if let Some(w) = self.w.take() {
            let segments = fastdds_shm::segments_of(w.pid());
            let _ = w.end(libc::SIGINT, NODE_GRACE);
            fastdds_shm::remove_unheld(shm(), &segments, None);
        }
    }
}

fn ok(f: &Finished, what: &str) {
    assert!(
        f.status.success(),
        "{what} failed: {:?}\nstdout:\n{}\nstderr:\n{}",
        f.status,
        f.stdout,
        tail(&f.stderr, 40)
    );
}

/// (tick, robot, x, y, theta, command) of every row of `dir/poses.csv`.
fn poses(dir: &Path) -> Vec<(u64, u32, f64, f64, f64, String)> {
    let text = std::fs::read_to_string(dir.join("poses.csv")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            (
                c[0].parse().unwrap(),
                c[2].parse().unwrap(),
                c[3].parse().unwrap(),
                c[4].parse().unwrap(),
                c[5].parse().unwrap(),
                c[8].to_string(),
            )
        })
        .collect()
}

/// Robot `robot`'s command source in every recorded frame of a live run's `dir/run.bin`.
fn sources(dir: &Path, robot: usize) -> Vec<CommandSource> {
    let Ok(mut r) = RecordReader::open(&dir.join("run.bin")) else { return Vec::new() };
    let mut out = Vec::new();
    while let Ok(Some(f)) = r.next_frame() {
        out.push(f.robots[robot - 1].source());
    }
    out
}

fn angle_diff(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(std::f64::consts::TAU);
    d.min(std::f64::consts::TAU - d)
}

#[test]
fn an_rclpy_subscriber_gets_odom_equal_to_poses_csv_and_tf_clock_and_errors_beside_a_killed_one() {
    // The venv first (made once, a minute): outside the CPU lock, as it is mostly downloads.
    let _ = ros_python();
    let _cpu = shared_cpu();
    let s = Setup::new("ros2odom");
    let rec = s.out("rec.json");
    let script = repo_root().join("tests/ros2/record.py");
    let recorder = s.python(&script, &[rec.to_str().unwrap(), "3", "90", "3"], "record.py");
    // A second, reliable subscriber that is killed mid-run: it stays matched until its lease (20 s)
    // ends and never acknowledges again; the first must still get every tick (a writer whose
    // window waited on it would stall every topic for everyone).
    let doomed_rec = s.out("doomed.json");
    let doomed = s.python(&script, &[doomed_rec.to_str().unwrap(), "3", "90", "3"], "record.py (killed)");
    // Realtime: the bridge joins a live run, and ROS 2 sees it from discovery on, which takes
    // seconds on a loaded machine. So the run is long, and the ticks are counted from the
    // recorder's first odom of every robot (its `.seen` file), not from the run's start; 60 ticks
    // later it is ended by SIGINT (the recording is written as at the end).
    let run = s.launch("run", &["--duration", "120"]);
    assert!(wait_until(Duration::from_secs(20), || recorded_ticks(&s.out("run")) >= 1), "the run did not start");
    let mut cmd = Command::new(bin("ros2-bridge"));
    cmd.arg("--domain").arg(&s.domain);
    s.ros.env(&mut cmd, s.tmp.path());
    let bridge = Watched::spawn(cmd, "ros2-bridge");
    let seen = std::path::PathBuf::from(format!("{}.seen", rec.display()));
    assert!(wait_until(Duration::from_secs(60), || seen.exists()), "no odom of every robot reached rclpy in 60 s");
    let from = recorded_ticks(&s.out("run"));
    wait_for_ticks(&s.out("run"), from + 30);
    doomed.kill();
    wait_for_ticks(&s.out("run"), from + 60);
    signal(run.pid(), libc::SIGINT);
    let f = run.wait(WATCHDOG);
    assert_eq!(f.status.code(), Some(130), "launch after SIGINT: {}", tail(&f.stderr, 30));
    let b = bridge.wait(Duration::from_secs(30));
    ok(&b, "ros2-bridge");
    assert!(b.stderr.contains("the run ended (stop)"), "{}", b.stderr);
    ok(&recorder.wait(WATCHDOG), "record.py");
    assert_domain_clean(&s.domain);
    s.assert_fastdds_clean();

    let got: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&rec).unwrap()).unwrap();
    let rows = poses(&s.out("run"));
    let last_tick = rows.iter().map(|r| r.0).max().unwrap();
    for robot in 1..=3u32 {
        let odom = got["odom"][robot.to_string()].as_array().unwrap();
        assert!(odom.len() >= 20, "robot {robot}: {} odom samples", odom.len());
        let first = odom[0]["stamp_ns"].as_u64().unwrap() / 50_000_000;
        // The run's rate: one sample per tick, every tick from the first received to the last.
        let ticks: Vec<u64> = odom.iter().map(|o| o["stamp_ns"].as_u64().unwrap()).collect();
        let last_odom = ticks.last().map(|t| t / 50_000_000);
        assert!(
            last_odom == Some(last_tick),
            "robot {robot}: the last odom is of tick {last_odom:?}, the recording's last tick is {last_tick}; launch: {}",
            tail(&f.stderr, 10)
        );
        let want: Vec<u64> = (first..=last_tick).map(|k| k * 50_000_000).collect();
        assert_eq!(ticks, want, "robot {robot}: stamps");
        for o in odom {
            let k = o["stamp_ns"].as_u64().unwrap() / 50_000_000;
            let r = rows.iter().find(|r| r.0 == k && r.1 == robot).unwrap();
            let (x, y, yaw) = (o["x"].as_f64().unwrap(), o["y"].as_f64().unwrap(), o["yaw"].as_f64().unwrap());
            assert!((x - r.2).abs() < 1e-9 && (y - r.3).abs() < 1e-9, "robot {robot} tick {k}: ({x}, {y}) vs {r:?}");
            assert!(angle_diff(yaw, r.4) < 1e-9, "robot {robot} tick {k}: yaw {yaw} vs {}", r.4);
            assert_eq!(
                (o["frame"].as_str(), o["child"].as_str()),
                (Some("odom"), Some(format!("robot{robot}/base_link").as_str()))
            );
            assert_eq!(o["cov"].as_array().unwrap().len(), 36);
        }
    }
    let tf = got["tf"].as_array().unwrap();
    assert!(tf.len() >= 20, "{} tf messages", tf.len());
    for t in tf {
        let children: Vec<&str> = t["children"].as_array().unwrap().iter().map(|c| c.as_str().unwrap()).collect();
        assert_eq!(children, ["robot1/base_link", "robot2/base_link", "robot3/base_link"]);
    }
    let clock = got["clock"].as_array().unwrap();
    assert!(clock.len() >= 20 && clock.windows(2).all(|w| w[1].as_u64() > w[0].as_u64()), "clock: {clock:?}");
    let errors = got["errors"].as_array().unwrap();
    assert!(errors.len() >= 20);
    assert_eq!(errors[0]["name"], serde_json::json!(["e_1_2", "e_2_3", "e_1_3"]));
}

#[test]
fn the_example_node_drives_robot_2_in_lockstep_as_the_all_rust_run_to_1e9_m() {
    let _ = ros_python();
    let _cpu = shared_cpu();
    let s = Setup::new("ros2drive");
    let reference = s.launch("rust", &["--mode", "lockstep", "--duration", "5"]);
    ok(&reference.wait(WATCHDOG), "the all-Rust run");
    let a = poses(&s.out("rust"));
    assert_eq!(a.len(), 101 * 3);
    let driven = ["--mode", "lockstep", "--duration", "5", "--agent", "2=ros2", "--connect-timeout", "60"];
    // Twist (the first after the sample answers it), then TwistStamped (the sample's stamp does).
    for (name, stamped) in [("ros", false), ("stamped", true)] {
        let node = if stamped { s.stamped_paper_node() } else { s.paper_node() };
        let mut args = driven.to_vec();
        if stamped {
            args.extend(["--param", "2.cmd_vel=stamped"]);
        }
        let f = s.launch(name, &args).wait(WATCHDOG);
        node.end();
        ok(&f, &format!("launch {}", args.join(" ")));
        assert_domain_clean(&s.domain);
        s.assert_fastdds_clean();
        let b = poses(&s.out(name));
        assert_eq!(a.len(), b.len(), "{name}");
        for (x, y) in a.iter().zip(&b) {
            assert_eq!((x.0, x.1), (y.0, y.1));
            let same = (x.2 - y.2).abs() < 1e-9 && (x.3 - y.3).abs() < 1e-9 && angle_diff(x.4, y.4) < 1e-9;
            assert!(same, "{name}: {x:?} vs {y:?}");
        }
        assert!(b.iter().filter(|r| r.1 == 2).all(|r| r.5 == "fresh"), "{name}: robot 2 not fresh on every tick");
    }
}

#[test]
fn killing_the_node_holds_then_stops_robot_2_and_a_new_node_brings_it_back() {
    let _ = ros_python();
    let _cpu = shared_cpu();
    let s = Setup::new("ros2kill");
    let node = s.paper_node();
    // Realtime, long enough for a hang, the bridge's restart and the new node's discovery on a
    // loaded machine; ended by SIGINT once robot 2 is back (the recording is written as at the end).
    let run = s.launch("run", &["--duration", "120", "--agent", "2=ros2", "--connect-timeout", "60"]);
    let dir = s.out("run");
    let fresh_from = |from: usize| {
        let dir = dir.clone();
        move || sources(&dir, 2).iter().skip(from).any(|c| *c == CommandSource::Fresh)
    };
    assert!(
        wait_until(Duration::from_secs(60), fresh_from(0)),
        "robot 2 never driven: {:?}",
        sources(&s.out("run"), 2)
    );
    let segments = node.kill();
    // The node had its segment (so `kill` was seen to remove what Fast DDS leaves of a killed node).
    assert!(!segments.is_empty(), "the node had no Fast DDS segment in /dev/shm");
    let killed_at = sources(&s.out("run"), 2).len();
    let stopped = wait_until(Duration::from_secs(60), || {
        sources(&dir, 2).iter().skip(killed_at).any(|c| *c == CommandSource::Stopped)
    });
    assert!(stopped, "robot 2 not stopped after its node was killed: {:?}", &sources(&dir, 2)[killed_at..]);
    let stopped_at = sources(&dir, 2).len();
    let node = s.paper_node();
    let back = wait_until(Duration::from_secs(60), fresh_from(stopped_at));
    assert!(back, "robot 2 not driven again by a new node: {:?}", &sources(&s.out("run"), 2)[stopped_at..]);
    signal(run.pid(), libc::SIGINT);
    let f = run.wait(WATCHDOG);
    node.end();
    assert_eq!(f.status.code(), Some(130), "launch after SIGINT: {}", tail(&f.stderr, 30));
    assert_domain_clean(&s.domain);
    s.assert_fastdds_clean();
    let robot2: Vec<String> = poses(&s.out("run")).into_iter().filter(|r| r.1 == 2).map(|r| r.5).collect();
    let after_kill = &robot2[killed_at..];
    let held = after_kill.iter().position(|c| c == "held");
    let stopped = after_kill.iter().position(|c| c == "stopped");
    assert!(held.is_some() && stopped.is_some() && held < stopped, "held, then stopped: {after_kill:?}");
    assert!(after_kill[stopped.unwrap()..].iter().any(|c| c == "fresh"), "back: {after_kill:?}");
    // The other robots went on with their own agents throughout (never stopped by the outage:
    // late commands on a loaded machine are held, not missing for long).
    let others: Vec<String> = poses(&s.out("run")).into_iter().filter(|r| r.1 != 2 && r.0 > 0).map(|r| r.5).collect();
    let fresh = others.iter().filter(|c| *c == "fresh").count();
    assert!(2 * fresh > others.len(), "robots 1 and 3: {fresh} of {} fresh", others.len());
}

#[test]
fn a_nan_or_absurd_cmd_vel_is_refused() {
    let _ = ros_python();
    let _cpu = shared_cpu();
    let s = Setup::new("ros2nan");
    let script = repo_root().join("tests/ros2/nan_node.py");
    for (value, name) in [("nan", "nan"), ("1e6", "absurd")] {
        let node = s.python(&script, &["2", value], "nan_node.py");
        let run =
            s.launch(name, &["--mode", "lockstep", "--duration", "1", "--agent", "2=ros2", "--connect-timeout", "60"]);
        let f = run.wait(WATCHDOG);
        node.end();
        // Its robot was not driven: exit 1, said (as for an agent of ours that answers NaN).
        assert_eq!(f.status.code(), Some(1), "{value}: {}", tail(&f.stderr, 20));
        assert!(f.stderr.contains("robot 2 was not driven by its controller"), "{value}: {}", tail(&f.stderr, 20));
        assert_domain_clean(&s.domain);
        s.assert_fastdds_clean();
        let rows = poses(&s.out(name));
        assert_eq!(rows.len(), 21 * 3, "{value}: the whole run");
        let robot2: Vec<&str> = rows.iter().filter(|r| r.1 == 2).map(|r| r.5.as_str()).collect();
        assert!(robot2.iter().all(|c| *c == "rejected"), "{value}: {robot2:?}");
        assert!(f.stderr.contains("cmd_vel refused"), "{value}: {}", tail(&f.stderr, 20));
    }
}

/// p50 ≤ p99 ≤ max of a figure of `bench-ros2.json` (µs keys), with samples.
fn ordered_figure(v: &serde_json::Value, what: &str) {
    let vals: Vec<f64> = ["p50_us", "p99_us", "max_us"]
        .iter()
        .map(|k| v[*k].as_f64().unwrap_or_else(|| panic!("{what}: no {k} in {v}")))
        .collect();
    assert!(vals[0] > 0.0 && vals[0] <= vals[1] && vals[1] <= vals[2], "{what}: {vals:?}");
    assert!(v["samples"].as_u64().is_some_and(|n| n > 0), "{what}: samples {v}");
}

#[test]
fn bench_ros2_writes_the_ros2_hop_beside_the_iceoryx2_ones() {
    let py = ros_python();
    let _cpu = shared_cpu();
    let tmp = tempfile::tempdir().unwrap();
    let mut cmd = Command::new(bin("launch"));
    cmd.current_dir(repo_root()).args(["bench", "--ros2", "--realtime", "3", "--ros-python"]).arg(&py);
    cmd.arg("--out").arg(tmp.path());
    let f = Watched::spawn(cmd, "launch bench --ros2").wait(WATCHDOG);
    ok(&f, "launch bench --ros2");
    for line in ["iceoryx2: plant → agent (robots 1, 3)", "ROS 2 round trip", "robot 2's command in"] {
        assert!(f.stdout.contains(line), "table lacks `{line}`:\n{}", f.stdout);
    }
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(tmp.path().join("bench-ros2.json")).unwrap()).unwrap();
    assert_domain_clean(j["domain"].as_str().unwrap());
    // The bench ended its node by SIGINT and removed its ROS domain's Fast DDS port files.
    let left = fastdds_shm::port_files(shm(), j["ros_domain_id"].as_u64().unwrap() as u16);
    assert!(left.is_empty(), "the bench left Fast DDS files of its domain: {left:?}");
    assert!(j["agents"][1].as_str().unwrap().contains("ros2"), "{}", j["agents"]);
    assert!(j["ticks"].as_u64().unwrap() >= 60, "{}", j["ticks"]);
    for hop in ["plant_to_agent", "agent_to_plant"] {
        ordered_figure(&j["iceoryx2_hops"][hop], &format!("iceoryx2 {hop}"));
        ordered_figure(&j["ros2_iceoryx2_hops"][hop], &format!("robot 2 {hop}"));
        for robot in ["robot 1", "robot 2", "robot 3"] {
            ordered_figure(&j["hops_per_robot"][robot][hop], &format!("{robot} {hop}"));
        }
    }
    ordered_figure(&j["ros2_round_trip"], "the bridge's round trip");
    ordered_figure(&j["plant_tick_with_ros2"], "the plant's tick");
    assert_eq!(j["late_commands_per_robot"].as_array().unwrap().len(), 3);
}
