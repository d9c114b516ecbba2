//! The bridge on an agents' host (`bridge --connect`): a Zenoh client of the run's host. It
//! proves its key (Zenoh user/password), checks that the run's host holds the same key, writes
//! the run's configuration into its own domain (with its own pid as the launcher's, so the
//! unchanged agents watch the bridge), forwards sensing in and commands out, announces its live
//! agents with liveliness tokens and holds the locks of robots driven elsewhere.

use crate::net::{self, KeyFile, Side, keys};
use crate::{BridgeError, domain, wire};
use ipc::Domain;
use ipc::{self, AgentLock, Channel, LockHolder, Wake};
use messages::RobotId;
use messages::plant_to_agent::{Neighbour, Sensing};
use messages::{MAX_NEIGHBOURS, MAX_ROBOTS};
use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use zenoh::Wait;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::sample::SampleKind;

/// What `bridge --connect` does.
#[derive(Debug, Clone)]
pub struct JoinOptions {
    /// This host's domain, where its agents run.
    pub domain: Domain,
    pub connect: Vec<String>,
    pub key_file: PathBuf,
    pub lease: Duration,
    pub host: String,
    /// How long to wait for the run's host to answer.
    pub join_timeout: Duration,
    /// How long the agents are kept waiting when the run's host has gone silent (network loss)
    /// before the bridge gives up and ends them.
    pub rejoin: Duration,
}

/// How the joining bridge ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum JoinEnd {
    /// The run's host said the run is over (or its launcher is gone); why.
    Ended(String),
    /// SIGINT or SIGTERM.
    Terminated,
    /// The run's host was silent for longer than `--rejoin`.
    Lost(Duration),
}

const MAIN_PERIOD: Duration = Duration::from_millis(50);

fn z(what: &str) -> impl FnOnce(zenoh::Error) -> BridgeError {
    let what = what.to_string();
    move |e| BridgeError::Zenoh { what, detail: e.to_string() }
}

/// Runs the joining bridge until the run ends, the run's host is lost, or SIGINT/SIGTERM.
pub fn run(opts: &JoinOptions) -> Result<JoinEnd, BridgeError> {
    opts.connect.iter().try_for_each(|e| net::check_endpoint("--connect", e))?;
    net::check_host(&opts.host)?;
    let key = KeyFile::load(&opts.key_file)?;
    let _lock = crate::lock_bridge(&opts.domain)?;
    domain::claim(&opts.domain)?;
    let result = {
        let node = ipc::node(&opts.domain, "bridge", ipc::EventKind::Socket)?;
        serve_agents(opts, &key, &node)
    };
    domain::release(&opts.domain);
    result
}

fn serve_agents(opts: &JoinOptions, key: &KeyFile, node: &ipc::IpcNode) -> Result<JoinEnd, BridgeError> {
    let Some(session) = connect(opts, key, node)? else {
        return Ok(JoinEnd::Terminated);
    };
    let Some(info) = fetch_run(opts, key, &session, node)? else {
        let _ = session.close().wait();
        return Ok(JoinEnd::Terminated);
    };
    eprintln!(
        "bridge: joined the run of host {} (domain `{}`, robots 1 to {}, remote {:?})",
        info.host, info.domain, info.config.robot_count, info.remote
    );
    let n = info.config.robot_count;
    let agents = session
        .liveliness()
        .declare_subscriber(keys::AGENT_TOKENS)
        .history(true)
        .wait()
        .map_err(z("subscribe to agent tokens"))?;
    let runs = session
        .liveliness()
        .declare_subscriber(keys::RUN_TOKENS)
        .history(true)
        .wait()
        .map_err(z("subscribe to run tokens"))?;
    let ends = session.declare_subscriber(keys::END).wait().map_err(z("subscribe to the end"))?;
    let mut state = State { opts, session: &session, remote: HashMap::new(), local: HashMap::new() };
    // The robots driven elsewhere now, before any agent here can read the configuration.
    let current = session
        .liveliness()
        .get(keys::AGENT_TOKENS)
        .timeout(Duration::from_secs(2))
        .wait()
        .map_err(z("query agent tokens"))?;
    while let Ok(reply) = current.recv() {
        if let Ok(sample) = reply.result() {
            state.on_agent_token(sample.key_expr().as_str(), SampleKind::Put, n);
        }
    }
    let stop = Arc::new(AtomicBool::new(false));
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let threads = [
        spawn(&opts.domain, &session, &stop, &ready_tx, n, opts.host.clone(), Direction::Sensing),
        spawn(&opts.domain, &session, &stop, &ready_tx, n, opts.host.clone(), Direction::Commands),
    ];
    for _ in 0..threads.len() {
        let _ = ready_rx.recv_timeout(Duration::from_secs(5));
    }
    let config = messages::launch_to_all::RunConfig { launcher_pid: std::process::id(), ..info.config };
    let board = ipc::create_config_board(node, config);
    let sensing = RobotId::all(n as usize).map(|r| ipc::sensing_channel(node, r)).collect::<Result<Vec<_>, _>>();
    let end = match (board, sensing) {
        (Ok(_board), Ok(sensing)) => state.watch(node, &info, &sensing, &agents, &runs, &ends, &threads),
        (Err(e), _) | (_, Err(e)) => Err(e.into()),
    };
    stop.store(true, Ordering::Relaxed);
    let joined: Vec<_> = threads.into_iter().map(|t| t.join()).collect();
    drop(state);
    let _ = session.close().wait();
    let end = end?;
    for j in joined {
        j.map_err(|_| BridgeError::Zenoh { what: "forwarding thread".into(), detail: "it panicked".into() })??;
    }
    Ok(end)
}

/// Connects to the run's host, telling a refused key from an absent listener. `None`: SIGINT or
/// SIGTERM while waiting.
fn connect(opts: &JoinOptions, key: &KeyFile, node: &ipc::IpcNode) -> Result<Option<zenoh::Session>, BridgeError> {
    let start = Instant::now();
    let mut refusals = 0;
    loop {
        let cfg = net::zenoh_config(&Side::Join { connect: opts.connect.clone() }, key, opts.lease)?;
        if let Ok(s) = net::open(cfg) {
            return Ok(Some(s));
        }
        // The listener took the TCP connection but not the session: our key was refused. Twice
        // in a row, in case the listener was just starting.
        match opts.connect.iter().find(|e| net::tcp_reachable(e)) {
            Some(e) => {
                refusals += 1;
                if refusals >= 2 {
                    return Err(BridgeError::KeyRefused { endpoint: e.clone() });
                }
            }
            None => refusals = 0,
        }
        if start.elapsed() > opts.join_timeout {
            return Err(BridgeError::NotReached { endpoints: opts.connect.join(", "), waited: opts.join_timeout });
        }
        if node.wait(Duration::from_millis(200)).is_err() {
            return Ok(None);
        }
    }
}

/// Asks the run's host for the run's description and checks its proof of the key.
fn fetch_run(
    opts: &JoinOptions,
    key: &KeyFile,
    session: &zenoh::Session,
    node: &ipc::IpcNode,
) -> Result<Option<wire::RunInfo>, BridgeError> {
    let endpoint = opts.connect.join(", ");
    let start = Instant::now();
    loop {
        let nonce = nonce();
        let replies = session
            .get(keys::RUN)
            .payload(nonce.to_vec())
            .timeout(Duration::from_secs(1))
            .wait()
            .map_err(z("ask for the run"))?;
        while let Ok(reply) = replies.recv() {
            let Ok(sample) = reply.result() else {
                continue;
            };
            let bytes = sample.payload().to_bytes();
            let proof_len = key.proof(b"").len();
            let unproven = |why: &str| BridgeError::ServerUnproven { endpoint: endpoint.clone(), why: why.into() };
            if bytes.len() < proof_len {
                return Err(unproven("its answer is too short"));
            }
            let (proof, info) = bytes.split_at(proof_len);
            if key.proof(&[nonce.as_slice(), info].concat()) != proof {
                return Err(unproven("the proof does not match: the two hosts' key files differ"));
            }
            return wire::RunInfo::decode(info)
                .map(Some)
                .map_err(|source| BridgeError::BadRun { endpoint: endpoint.clone(), source });
        }
        if start.elapsed() > opts.join_timeout {
            return Err(BridgeError::NotReached { endpoints: endpoint, waited: opts.join_timeout });
        }
        if node.wait(Duration::from_millis(100)).is_err() {
            return Ok(None);
        }
    }
}

/// 16 random bytes from the kernel (a clock-derived fallback if getrandom fails).
fn nonce() -> [u8; 16] {
    let mut buf = [0u8; 16];
    // SAFETY: getrandom writes at most buf.len() bytes into our buffer.
    let got = unsafe { libc::getrandom(buf.as_mut_ptr().cast(), buf.len(), 0) };
    if got != buf.len() as isize {
        buf[..8].copy_from_slice(&ipc::monotonic_ns().to_le_bytes());
        buf[8..12].copy_from_slice(&std::process::id().to_le_bytes());
    }
    buf
}

type Fifo<T> = zenoh::handlers::FifoChannelHandler<T>;
type Sub = zenoh::pubsub::Subscriber<Fifo<zenoh::sample::Sample>>;

/// The locks and tokens the joining bridge holds.
struct State<'a> {
    opts: &'a JoinOptions,
    session: &'a zenoh::Session,
    /// Locks of robots whose agent runs on another host, by robot id: (host, pid, lock).
    remote: HashMap<u32, (String, u32, AgentLock)>,
    /// Tokens of the agents running here, by (robot id, pid).
    local: HashMap<(u32, u32), zenoh::liveliness::LivelinessToken>,
}

impl State<'_> {
    #[allow(clippy::too_many_arguments)]
    fn watch(
        &mut self,
        node: &ipc::IpcNode,
        info: &wire::RunInfo,
        sensing: &[Channel<Sensing>],
        agents: &Sub,
        runs: &Sub,
        ends: &Sub,
        threads: &[std::thread::JoinHandle<Result<(), BridgeError>>],
    ) -> Result<JoinEnd, BridgeError> {
        let n = info.config.robot_count;
        let run_token = keys::run_token(&info.host);
        let mut lost_since: Option<Instant> = None;
        loop {
            if node.wait(MAIN_PERIOD).is_err() {
                return Ok(JoinEnd::Terminated);
            }
            if let Ok(Some(end)) = ends.try_recv() {
                let why = end.payload().try_to_string().map(|s| s.to_string()).unwrap_or_default();
                return Ok(JoinEnd::Ended(why));
            }
            while let Ok(Some(t)) = runs.try_recv() {
                if t.key_expr().as_str() == run_token {
                    lost_since = match t.kind() {
                        SampleKind::Delete => Some(lost_since.unwrap_or_else(Instant::now)),
                        SampleKind::Put => None,
                    };
                    if lost_since.is_some() {
                        eprintln!(
                            "bridge: lost the run's host {}; waiting up to {:?} for it",
                            info.host, self.opts.rejoin
                        );
                    }
                }
            }
            if lost_since.is_some_and(|t| t.elapsed() > self.opts.rejoin) {
                return Ok(JoinEnd::Lost(self.opts.rejoin));
            }
            while let Ok(Some(t)) = agents.try_recv() {
                self.on_agent_token(t.key_expr().as_str(), t.kind(), n);
            }
            self.scan_local(sensing)?;
            if threads.iter().any(|t| t.is_finished()) {
                return Ok(JoinEnd::Terminated); // the thread's error is reported by the caller
            }
        }
    }

    /// Holds robot `id`'s lock here while its agent runs on another host.
    fn on_agent_token(&mut self, key: &str, kind: SampleKind, n: u32) {
        let Some((id, host, pid)) = keys::parse_agent(key) else {
            return;
        };
        if host == self.opts.host || id == 0 || id > n {
            return;
        }
        match kind {
            SampleKind::Put => {
                if self.remote.contains_key(&id) || self.local.keys().any(|(i, _)| *i == id) {
                    return;
                }
                match ipc::lock_agent_for(
                    &self.opts.domain,
                    RobotId::from_index(id as usize - 1),
                    &LockHolder { pid, host: host.clone() },
                ) {
                    Ok(Ok(lock)) => {
                        self.remote.insert(id, (host, pid, lock));
                    }
                    Ok(Err(_)) => {} // an agent here has it: the run's host decides who drives
                    Err(e) => eprintln!("bridge: cannot hold agent {id}'s lock: {e}"),
                }
            }
            SampleKind::Delete => {
                if self.remote.get(&id).is_some_and(|(h, p, _)| *h == host && *p == pid) {
                    self.remote.remove(&id);
                }
            }
        }
    }

    /// Declares a token for each agent here that is live and subscribed to its sensing channel.
    fn scan_local(&mut self, sensing: &[Channel<Sensing>]) -> Result<(), BridgeError> {
        let me = std::process::id();
        let live: Vec<(u32, u32)> = ipc::list_nodes(&self.opts.domain)?
            .into_iter()
            .filter(|node| node.alive && node.pid != me)
            .filter_map(|node| Some((node.name.strip_prefix("agent-")?.parse::<u32>().ok()?, node.pid)))
            .filter(|(id, _)| (1..=sensing.len() as u32).contains(id) && sensing[*id as usize - 1].subscribers() > 0)
            .filter(|(id, _)| !self.remote.contains_key(id))
            .collect();
        self.local.retain(|k, _| live.contains(k));
        for (id, pid) in live {
            if let std::collections::hash_map::Entry::Vacant(e) = self.local.entry((id, pid)) {
                let t = self
                    .session
                    .liveliness()
                    .declare_token(keys::agent_token(id, &self.opts.host, pid))
                    .wait()
                    .map_err(z("declare an agent token"))?;
                e.insert(t);
            }
        }
        Ok(())
    }
}

#[derive(Clone, Copy)]
enum Direction {
    Sensing,
    Commands,
}

fn spawn(
    domain: &Domain,
    session: &zenoh::Session,
    stop: &Arc<AtomicBool>,
    ready: &std::sync::mpsc::Sender<()>,
    n: u32,
    host: String,
    dir: Direction,
) -> std::thread::JoinHandle<Result<(), BridgeError>> {
    let (domain, session, stop, ready) = (domain.clone(), session.clone(), stop.clone(), ready.clone());
    std::thread::spawn(move || match dir {
        Direction::Sensing => forward_sensing(&domain, &session, &stop, &ready, n),
        Direction::Commands => forward_commands(&domain, &session, &stop, &ready, n, &host),
    })
}

/// Sensing samples from the run's host, checked, into this domain; at the end, the stop.
fn forward_sensing(
    domain: &Domain,
    session: &zenoh::Session,
    stop: &AtomicBool,
    ready: &std::sync::mpsc::Sender<()>,
    n: u32,
) -> Result<(), BridgeError> {
    let node = ipc::node(domain, "bridge", ipc::EventKind::Socket)?;
    let senders =
        RobotId::all(n as usize).map(|r| ipc::sensing_channel(&node, r)?.sender()).collect::<Result<Vec<_>, _>>()?;
    let sub = session.declare_subscriber(keys::SENSING).wait().map_err(z("subscribe to sensing"))?;
    let _ = ready.send(());
    let mut last: Vec<Option<u64>> = vec![None; n as usize];
    let mut refused = 0u64;
    while !stop.load(Ordering::Relaxed) {
        let Ok(Some(sample)) = sub.recv_timeout(MAIN_PERIOD) else {
            continue;
        };
        let Some(id) = keys::parse_sensing(sample.key_expr().as_str()).filter(|id| (1..=n).contains(id)) else {
            continue;
        };
        let i = id as usize - 1;
        match wire::decode_sensing(&sample.payload().to_bytes(), id, last[i]) {
            Ok(s) => {
                last[i] = Some(s.tick);
                senders[i].send(s)?;
            }
            Err(e) => {
                refused += 1;
                if refused.is_power_of_two() {
                    eprintln!("bridge: refused a sensing sample ({refused} so far): {e}");
                }
            }
        }
    }
    // However the bridge ends, its agents are told to leave.
    for (i, tx) in senders.iter().enumerate() {
        let tick = last[i].map_or(0, |t| t + 1);
        let _ = tx.send(stop_sample(i as u32 + 1, tick));
    }
    Ok(())
}

fn stop_sample(robot_id: u32, tick: u64) -> Sensing {
    Sensing {
        tick,
        time_s: 0.0,
        robot_id,
        neighbour_count: 0,
        pose: Default::default(),
        neighbours: [Neighbour::default(); MAX_NEIGHBOURS],
        heading_rad: 0.0,
        sent_ns: ipc::monotonic_ns(),
        stop: 1,
        frame: 0,
        _reserved: [0; 6],
    }
}

/// Commands of the agents here, checked, to the run's host.
fn forward_commands(
    domain: &Domain,
    session: &zenoh::Session,
    stop: &AtomicBool,
    ready: &std::sync::mpsc::Sender<()>,
    n: u32,
    host: &str,
) -> Result<(), BridgeError> {
    let node = ipc::node(domain, "bridge", ipc::EventKind::Socket)?;
    // Every robot's command service, as the plant subscribes to them.
    let commands = ipc::CommandInbox::new(&node, n as usize)?;
    let waitset = ipc::waitset()?;
    ipc::attach_for_life(&waitset, commands.listener())?;
    let mut publishers = Vec::with_capacity(MAX_ROBOTS);
    for id in 1..=n {
        let p = session
            .declare_publisher(keys::command(id, host))
            .express(true)
            .priority(Priority::RealTime)
            .congestion_control(CongestionControl::Drop)
            .wait()
            .map_err(z("declare a command publisher"))?;
        publishers.push(p);
    }
    let _ = ready.send(());
    while !stop.load(Ordering::Relaxed) {
        if ipc::wait(&waitset, MAIN_PERIOD)? == Wake::Terminate {
            std::thread::sleep(MAIN_PERIOD); // the main thread ends the bridge
            continue;
        }
        commands.drain(&mut |robot, c| {
            // A command counts only on its own robot's service, as at the plant.
            let ok = c.robot_id == robot.get() && c.wheels.left_mps.is_finite() && c.wheels.right_mps.is_finite();
            if ok {
                let _ = publishers[robot.index()].put(wire::encode_command(&c)).wait();
            }
        })?;
    }
    Ok(())
}
