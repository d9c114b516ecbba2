//! `launch bench --remote`: what the Zenoh bridge costs. The lockstep cycle with agents 2 and 3
//! behind a bridge pair over loopback TCP (two domains on this machine stand for two hosts), and
//! with `--tls DIR` a second pair over loopback TLS, alternated block by block with the local
//! cycle; then a realtime 20 Hz run with the two remote agents: late commands, and the extra
//! latency of each hop against the local agent's.

use crate::cycle::{Cycle, System};
use crate::error::BenchError;
use crate::sockets::Transport;
use launch::LaunchError;
use launch::report::write_atomic;
use launch::run::tick_link::{Awaited, IoxTickLink, TickLink};
use launch::run_folder::recording::read_recording;
use launch::supervision::children::{Children, Role, bin_dir};
use math::stats::Percentiles;
use serde::Serialize;

use ipc::Domain;
use ipc::{self, ConfigBoard, IpcNode};
use messages::RobotId;
use messages::launch_to_plant::Tick;
use messages::plant_to_launch::CommandSource;
use scenario::Scenario;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// What `launch bench --remote` measures.
#[derive(Debug, Clone)]
pub struct RemoteBenchOptions {
    pub quick: bool,
    pub out: PathBuf,
    /// Seconds of the realtime run; 3 with `quick`, 60 otherwise.
    pub realtime_s: Option<f64>,
    /// `--tls DIR`: also over TLS, with `DIR/ca.pem`, and `DIR/host.pem` and `DIR/host.key` (a
    /// certificate the CA signed that names 127.0.0.1) for the serving bridge.
    pub tls: Option<PathBuf>,
}

/// The robots whose agents run behind the bridge.
const REMOTE: [u32; 2] = [2, 3];

/// One hop (plant → agent or agent → plant), local agent against remote ones.
#[derive(Debug, Clone, Serialize)]
pub struct HopCompare {
    pub local: Percentiles,
    pub remote: Percentiles,
    /// remote − local at p50 and p99, µs: what the two bridges and the TCP link add.
    pub extra_p50_us: f64,
    pub extra_p99_us: f64,
}

impl HopCompare {
    fn of(local: &mut [u64], remote: &mut [u64]) -> Self {
        let (local, remote) = (Percentiles::of(local), Percentiles::of(remote));
        Self { extra_p50_us: remote.p50_us - local.p50_us, extra_p99_us: remote.p99_us - local.p99_us, local, remote }
    }
}

/// `bench-remote.json`.
#[derive(Debug, Clone, Serialize)]
pub struct RemoteBenchReport {
    pub quick: bool,
    /// The lockstep cycle with every agent local, and with agents 2 and 3 behind the bridge.
    pub cycle_local: Percentiles,
    pub cycle_remote: Percentiles,
    pub lockstep_plant_to_agent: HopCompare,
    pub lockstep_agent_to_plant: HopCompare,
    /// With `--tls`: the same over a bridge pair on loopback TLS (alternated with the others).
    pub cycle_remote_tls: Option<Percentiles>,
    pub lockstep_plant_to_agent_tls: Option<HopCompare>,
    pub lockstep_agent_to_plant_tls: Option<HopCompare>,
    pub realtime_s: f64,
    pub realtime_ticks: usize,
    /// Commands of the remote agents that missed the deadline t_k + dt/2 (held or stopped).
    pub realtime_late_remote: usize,
    pub realtime_late_local: usize,
    pub realtime_plant_to_agent: HopCompare,
    pub realtime_agent_to_plant: HopCompare,
}

/// A key file for the bench's bridges, mode 600, with a fresh random password.
fn key_file(dir: &Path) -> Result<PathBuf, BenchError> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    let path = dir.join("bench-key");
    let _ = std::fs::remove_file(&path);
    let mut bytes = [0u8; 16];
    // SAFETY: getrandom writes at most bytes.len() bytes into our buffer.
    unsafe { libc::getrandom(bytes.as_mut_ptr().cast(), bytes.len(), 0) };
    let password: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
    let io = |e: std::io::Error| BenchError::Failed { what: format!("key file: {e}") };
    let mut f = std::fs::OpenOptions::new().write(true).create_new(true).mode(0o600).open(&path).map_err(io)?;
    writeln!(f, "bench:{password}").map_err(io)?;
    Ok(path)
}

fn free_port() -> Result<u16, BenchError> {
    let l = std::net::TcpListener::bind("127.0.0.1:0").map_err(|e| BenchError::Failed { what: e.to_string() })?;
    Ok(l.local_addr().map_err(|e| BenchError::Failed { what: e.to_string() })?.port())
}

/// The agents' host: its bridge and agents 2 and 3, in domain `domain` (`tls`: the bridge's TLS
/// flags).
fn start_agents_host(
    kids: &mut Children,
    bins: &Path,
    domain: &Domain,
    endpoint: &str,
    key: &Path,
    tls: &[String],
) -> Result<(), BenchError> {
    let mut args = vec!["--connect".to_string(), endpoint.into(), "--host".into(), "bench-b".into()];
    args.extend(tls.iter().cloned());
    spawn_bridge(kids, bins, domain, &args, key)?;
    for id in REMOTE {
        let role = Role::Agent(id);
        kids.spawn(role, bins, domain).map_err(|source| LaunchError::Spawn { role, source })?;
    }
    Ok(())
}

/// `bridge ARGS --key-file KEY --domain DOMAIN` as a child.
fn spawn_bridge(
    kids: &mut Children,
    bins: &Path,
    domain: &Domain,
    args: &[String],
    key: &Path,
) -> Result<(), BenchError> {
    let mut args: Vec<String> = args.to_vec();
    args.extend(["--key-file".into(), key.display().to_string(), "--domain".into(), domain.to_string()]);
    kids.spawn_program(Role::Bridge, &bins.join("bridge"), &args)
        .map_err(|source| LaunchError::Spawn { role: Role::Bridge, source })?;
    Ok(())
}

/// The run's host with agent 1 local and 2, 3 behind the bridge, driven cycle by cycle.
struct RemoteSystem {
    link: IoxTickLink,
    _board: ConfigBoard,
    node: IpcNode,
    kids: Children,
    tick: u64,
}

impl RemoteSystem {
    /// With `tls` (the folder of `--tls`), over loopback TLS.
    fn start(
        scenario: &Scenario,
        domains: [&Domain; 2],
        key: &Path,
        bins: &Path,
        tls: Option<&Path>,
    ) -> Result<Self, BenchError> {
        let [a, b] = domains;
        let scheme = if tls.is_some() { "tls" } else { "tcp" };
        let endpoint = format!("{scheme}/127.0.0.1:{}", free_port()?);
        let file = |name: &str| tls.map(|d| d.join(name).display().to_string()).unwrap_or_default();
        let (mut serve_args, mut join_tls) =
            (vec!["--serve".into(), "2,3".into(), "--listen".into(), endpoint.clone()], vec![]);
        if tls.is_some() {
            serve_args.extend(
                ["--tls-ca", "--tls-cert", "--tls-key"]
                    .into_iter()
                    .zip(["ca.pem", "host.pem", "host.key"])
                    .flat_map(|(f, n)| [f.to_string(), file(n)]),
            );
            join_tls.extend(["--tls-ca".to_string(), file("ca.pem")]);
        }
        let node = ipc::node(a, "launch", ipc::EventKind::Socket)?;
        let board = ipc::create_config_board(&node, scenario.run_config(std::process::id()))?;
        let link = IoxTickLink::new(ipc::tick_channel(&node)?.sender()?, ipc::frame_channel(&node)?.receiver()?)?;
        let mut kids = Children::default();
        for role in [Role::Plant, Role::Agent(1)] {
            kids.spawn(role, bins, a).map_err(|source| LaunchError::Spawn { role, source })?;
        }
        spawn_bridge(&mut kids, bins, a, &serve_args, key)?;
        start_agents_host(&mut kids, bins, b, &endpoint, key, &join_tls)?;
        let mut sys = Self { link, _board: board, node, kids, tick: 0 };
        let start = Instant::now();
        while !RobotId::all(3).all(|r| ipc::sensing_channel(&sys.node, r).is_ok_and(|c| c.subscribers() > 0)) {
            if start.elapsed() > Duration::from_secs(30) {
                return Err(BenchError::Failed { what: "remote: agents 2 and 3 did not join within 30 s".into() });
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let mut fresh = 0;
        while fresh < 20 {
            fresh = if sys.cycle()?.all_fresh { fresh + 1 } else { 0 };
        }
        Ok(sys)
    }

    fn cycle(&mut self) -> Result<Cycle, BenchError> {
        let k = self.tick;
        self.tick += 1;
        let tick = Tick::new(k, k as f64 * 0.05, 0, ipc::monotonic_ns());
        self.link.send_tick(tick)?;
        let (frame, received_ns) = match self.link.await_frame(k, Duration::from_secs(5), || Ok(false))? {
            Awaited::Frame { frame, received_ns } => (frame, received_ns),
            Awaited::TimedOut => {
                return Err(BenchError::Failed { what: format!("remote: no frame for tick {k} within 5 s") });
            }
            Awaited::Interrupted => return Err(BenchError::Failed { what: "interrupted".into() }),
        };
        let robots = frame.robots();
        let mut hops = [(0, 0); messages::MAX_ROBOTS];
        for (h, r) in hops.iter_mut().zip(robots) {
            *h = (r.sensing_latency_ns, r.command_latency_ns);
        }
        let all_fresh = robots.iter().all(|r| r.command == CommandSource::Fresh as u8);
        Ok(Cycle { cycle_ns: received_ns.saturating_sub(tick.sent_ns), hops, robots: robots.len(), all_fresh })
    }

    fn stop(mut self) {
        let _ = self.link.send_tick(Tick::stop(self.tick, self.tick as f64 * 0.05));
        self.kids.shutdown(Duration::from_secs(3));
    }
}

/// Hop latencies of robot 1 (local) and of the remote robots, from cycles or frames.
#[derive(Default)]
struct Hops {
    local: (Vec<u64>, Vec<u64>),
    remote: (Vec<u64>, Vec<u64>),
}

impl Hops {
    fn add(&mut self, robot: u32, sensing_ns: u64, command_ns: u64) {
        if sensing_ns == 0 && command_ns == 0 {
            return; // not fresh
        }
        let side = if REMOTE.contains(&robot) { &mut self.remote } else { &mut self.local };
        side.0.push(sensing_ns);
        side.1.push(command_ns);
    }

    fn compare(mut self) -> (HopCompare, HopCompare) {
        (HopCompare::of(&mut self.local.0, &mut self.remote.0), HopCompare::of(&mut self.local.1, &mut self.remote.1))
    }
}

fn sweep(domains: &[Domain]) {
    for d in domains {
        let _ = ipc::remove_dead_nodes(d, ipc::EventKind::Socket);
        let _ = ipc::remove_domain_files(d);
    }
}

/// Runs the remote benchmark; writes `bench-remote.json` into `opts.out`.
pub fn run(opts: &RemoteBenchOptions) -> Result<RemoteBenchReport, BenchError> {
    std::fs::create_dir_all(&opts.out)
        .map_err(|source| LaunchError::OutDir { path: opts.out.display().to_string(), source })?;
    let tag = format!("rbench{}", std::process::id());
    let domains = ["local", "a", "b", "rta", "rtb", "ta", "tb"]
        .iter()
        .map(|d| Domain::new(&format!("{tag}-{d}")))
        .collect::<Result<Vec<_>, _>>()?;
    let key = key_file(&opts.out)?;
    let result = measure(opts, &domains, &key);
    let _ = std::fs::remove_file(&key);
    sweep(&domains);
    let report = result?;
    let json = serde_json::to_string_pretty(&report).map_err(|e| BenchError::Failed { what: e.to_string() })? + "\n";
    write_atomic(&opts.out.join("bench-remote.json"), json.as_bytes())?;
    Ok(report)
}

/// The lockstep cycle local and behind the bridges (and over TLS with `--tls`), alternated block
/// by block, then the realtime run.
fn measure(opts: &RemoteBenchOptions, domains: &[Domain], key: &Path) -> Result<RemoteBenchReport, BenchError> {
    let scenario = Scenario::default_scenario();
    let bins = bin_dir();
    let (warmup, rounds, block) = if opts.quick { (100, 2, 300) } else { (500, 4, 2000) };
    eprintln!("bench --remote: lockstep cycle, {rounds} rounds of {block} cycles, local and remote alternated");
    let mut systems = Systems::start(&scenario, opts.tls.as_deref(), domains, key, &bins)?;
    let measured = systems.alternate(warmup, rounds, block);
    let tls = systems.over_tls.is_some();
    systems.stop();
    let Lockstep { mut local_ns, mut remote_ns, hops, mut tls_ns, tls_hops } = measured?;
    let (lock_p2a, lock_a2p) = hops.compare();
    let (tls_p2a, tls_a2p) = if tls {
        let (p, a) = tls_hops.compare();
        (Some(p), Some(a))
    } else {
        (None, None)
    };

    let seconds = opts.realtime_s.unwrap_or(if opts.quick { 3.0 } else { 60.0 });
    eprintln!("bench --remote: realtime 20 Hz for {seconds} s, agents 2 and 3 behind the bridge");
    let rt = realtime(&opts.out.join("remote-realtime-run"), seconds, [&domains[3], &domains[4]], key, &bins)?;
    Ok(RemoteBenchReport {
        quick: opts.quick,
        cycle_local: Percentiles::of(&mut local_ns),
        cycle_remote: Percentiles::of(&mut remote_ns),
        lockstep_plant_to_agent: lock_p2a,
        lockstep_agent_to_plant: lock_a2p,
        cycle_remote_tls: tls.then(|| Percentiles::of(&mut tls_ns)),
        lockstep_plant_to_agent_tls: tls_p2a,
        lockstep_agent_to_plant_tls: tls_a2p,
        realtime_s: seconds,
        realtime_ticks: rt.0,
        realtime_late_remote: rt.1,
        realtime_late_local: rt.2,
        realtime_plant_to_agent: rt.3,
        realtime_agent_to_plant: rt.4,
    })
}

/// The systems the lockstep section alternates: all local, agents 2 and 3 behind a bridge pair
/// over TCP, and (`--tls`) the same over TLS.
struct Systems {
    local: System,
    remote: RemoteSystem,
    over_tls: Option<RemoteSystem>,
}

/// The cycle latencies (ns) and the hops of the lockstep section, by system.
struct Lockstep {
    local_ns: Vec<u64>,
    remote_ns: Vec<u64>,
    hops: Hops,
    tls_ns: Vec<u64>,
    tls_hops: Hops,
}

impl Systems {
    /// Starts them in the domains `domains[0]` (local), `[1]`, `[2]` (remote) and `[5]`, `[6]`
    /// (TLS, with the certificates in `tls`); those started are stopped again if one fails.
    fn start(
        scenario: &Scenario,
        tls: Option<&Path>,
        domains: &[Domain],
        key: &Path,
        bins: &Path,
    ) -> Result<Self, BenchError> {
        let local = System::start(scenario, Transport::Iceoryx2, domains[0].clone(), bins)?;
        let remote = match RemoteSystem::start(scenario, [&domains[1], &domains[2]], key, bins, None) {
            Ok(r) => r,
            Err(e) => {
                local.stop();
                return Err(e);
            }
        };
        let over_tls = match tls.map(|d| RemoteSystem::start(scenario, [&domains[5], &domains[6]], key, bins, Some(d)))
        {
            Some(Err(e)) => {
                local.stop();
                remote.stop();
                return Err(e);
            }
            Some(Ok(t)) => Some(t),
            None => None,
        };
        Ok(Self { local, remote, over_tls })
    }

    /// `warmup` cycles on each, then `rounds` rounds of one block of `block` cycles on each in
    /// turn.
    fn alternate(&mut self, warmup: usize, rounds: usize, block: usize) -> Result<Lockstep, BenchError> {
        let mut m = Lockstep {
            local_ns: Vec::new(),
            remote_ns: Vec::new(),
            hops: Hops::default(),
            tls_ns: Vec::new(),
            tls_hops: Hops::default(),
        };
        for _ in 0..warmup {
            self.local.cycle()?;
            self.remote.cycle()?;
            if let Some(t) = self.over_tls.as_mut() {
                t.cycle()?;
            }
        }
        for _ in 0..rounds {
            for _ in 0..block {
                m.local_ns.push(self.local.cycle()?.cycle_ns);
            }
            remote_block(&mut self.remote, block, &mut m.remote_ns, &mut m.hops)?;
            if let Some(t) = self.over_tls.as_mut() {
                remote_block(t, block, &mut m.tls_ns, &mut m.tls_hops)?;
            }
        }
        Ok(m)
    }

    fn stop(self) {
        self.local.stop();
        self.remote.stop();
        if let Some(t) = self.over_tls {
            t.stop();
        }
    }
}

/// `block` cycles of `system`, their latencies into `ns` and each robot's hops into `hops`.
fn remote_block(system: &mut RemoteSystem, block: usize, ns: &mut Vec<u64>, hops: &mut Hops) -> Result<(), BenchError> {
    for _ in 0..block {
        let c = system.cycle()?;
        ns.push(c.cycle_ns);
        for (i, (s, k)) in c.hops.iter().take(c.robots).enumerate() {
            hops.add(i as u32 + 1, *s, *k);
        }
    }
    Ok(())
}

type Realtime = (usize, usize, usize, HopCompare, HopCompare);

/// A realtime run of the real launcher with `--remote 2,3`, its agents' host beside it.
fn realtime(dir: &Path, seconds: f64, domains: [&Domain; 2], key: &Path, bins: &Path) -> Result<Realtime, BenchError> {
    let _ = std::fs::remove_dir_all(dir);
    let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
    let mut cmd = std::process::Command::new(bins.join("launch"));
    cmd.args(["--mode", "realtime", "--quiet", "--no-plots", "--duration", &seconds.to_string()]);
    cmd.args(["--domain", domains[0].as_str(), "--remote", "2,3", "--listen", &endpoint, "--key-file"]).arg(key);
    cmd.arg("--out").arg(dir).stdout(std::process::Stdio::piped()).stderr(std::process::Stdio::piped());
    let child = cmd.spawn().map_err(|e| BenchError::Failed { what: format!("cannot start launch: {e}") })?;
    let mut kids = Children::default();
    let started = start_agents_host(&mut kids, bins, domains[1], &endpoint, key, &[]);
    let out = child.wait_with_output().map_err(|e| BenchError::Failed { what: e.to_string() })?;
    kids.shutdown(Duration::from_secs(3));
    started?;
    if !out.status.success() {
        let stderr = String::from_utf8_lossy(&out.stderr);
        return Err(BenchError::Failed { what: format!("the remote realtime run failed ({}): {stderr}", out.status) });
    }
    let rec = read_recording(&dir.join(launch::run_folder::tables::RUN_BIN))?;
    let mut hops = Hops::default();
    let (mut late_remote, mut late_local) = (0, 0);
    for f in &rec.frames {
        for (i, r) in f.robots.iter().enumerate() {
            let id = i as u32 + 1;
            if r.source() != CommandSource::Fresh {
                if REMOTE.contains(&id) { late_remote += 1 } else { late_local += 1 }
            }
            hops.add(id, r.sensing_latency_ns, r.command_latency_ns);
        }
    }
    let (p2a, a2p) = hops.compare();
    Ok((rec.frames.len(), late_remote, late_local, p2a, a2p))
}

/// The table `launch bench --remote` prints.
pub fn table(r: &RemoteBenchReport) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(s, "cycle: lockstep, 3 robots, agents 2 and 3 behind the Zenoh bridge over loopback TCP, µs");
    let _ = writeln!(s, "  {:<22}{:>9}{:>9}{:>9}{:>9}", "", "p50", "p99", "max", "cycles");
    let tls = r.cycle_remote_tls.as_ref().map(|p| ("remote over TLS", p));
    for (name, p) in [("local", &r.cycle_local), ("remote (2 bridges)", &r.cycle_remote)].into_iter().chain(tls) {
        let _ = writeln!(s, "  {name:<22}{:>9.1}{:>9.1}{:>9.1}{:>9}", p.p50_us, p.p99_us, p.max_us, p.samples);
    }
    let hop = |s: &mut String, name: &str, h: &HopCompare| {
        let _ = writeln!(
            s,
            "  {name:<22}{:>9.1}{:>9.1}{:>9.1}{:>9.1}{:>10.1}{:>10.1}",
            h.local.p50_us, h.local.p99_us, h.remote.p50_us, h.remote.p99_us, h.extra_p50_us, h.extra_p99_us
        );
    };
    let head = |s: &mut String, what: &str| {
        let _ = writeln!(s, "{what}, µs");
        let _ = writeln!(
            s,
            "  {:<22}{:>9}{:>9}{:>9}{:>9}{:>10}{:>10}",
            "hop", "local50", "local99", "rem50", "rem99", "extra50", "extra99"
        );
    };
    head(&mut s, "hops in the lockstep cycle (robot 1 local, robots 2 and 3 remote)");
    hop(&mut s, "plant → agent", &r.lockstep_plant_to_agent);
    hop(&mut s, "agent → plant", &r.lockstep_agent_to_plant);
    if let (Some(p2a), Some(a2p)) = (&r.lockstep_plant_to_agent_tls, &r.lockstep_agent_to_plant_tls) {
        head(&mut s, "hops in the lockstep cycle over TLS (robots 2 and 3 behind a bridge pair on loopback TLS)");
        hop(&mut s, "plant → agent", p2a);
        hop(&mut s, "agent → plant", a2p);
    }
    head(&mut s, &format!("realtime 20 Hz, {} s, {} ticks", r.realtime_s, r.realtime_ticks));
    hop(&mut s, "plant → agent", &r.realtime_plant_to_agent);
    hop(&mut s, "agent → plant", &r.realtime_agent_to_plant);
    let _ = writeln!(s, "  late commands: remote {}, local {}", r.realtime_late_remote, r.realtime_late_local);
    s
}
