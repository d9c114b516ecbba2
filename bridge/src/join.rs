//! The bridge on an agents' host (`bridge --connect`): a Zenoh client of the run's host. It
//! proves its key (Zenoh user/password), checks that the run's host holds the same key, writes
//! the run's configuration into its own domain (with its own pid as the launcher's, so the
//! unchanged agents watch the bridge), forwards sensing in and commands out, announces its live
//! agents with liveliness tokens and holds the locks of robots driven elsewhere.

use crate::net::{self, Bind, KeyFile, Side, keys};
use crate::{BridgeError, domain, handshake, wire};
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
    /// The agents this bridge starts and supervises here (`--agent`).
    pub agents: Vec<crate::agents::AgentSpec>,
    /// `--tls-ca`, `--tls-cert`, `--tls-key` (for `tls/` endpoints).
    pub tls: scenario::tls::TlsFiles,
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
    let tls = opts.tls.load(scenario::tls::TlsSide::Connect, "--connect", &opts.connect)?;
    let _ = handshake::counts();
    let _lock = crate::lock_bridge(&opts.domain)?;
    domain::claim(&opts.domain)?;
    let result = {
        let node = ipc::node(&opts.domain, "bridge", ipc::EventKind::Socket)?;
        serve_agents(opts, &key, tls.as_ref(), &node)
    };
    domain::release(&opts.domain);
    result
}

fn serve_agents(
    opts: &JoinOptions,
    key: &KeyFile,
    tls: Option<&scenario::tls::TlsPem>,
    node: &ipc::IpcNode,
) -> Result<JoinEnd, BridgeError> {
    let Some(session) = connect(opts, key, tls, node)? else {
        return Ok(JoinEnd::Terminated);
    };
    let Some((info, bind, owner)) = fetch_run(opts, key, &session, node)? else {
        let _ = session.close().wait();
        return Ok(JoinEnd::Terminated);
    };
    say_joined(opts, &info, &bind);
    let n = info.config.robot_count;
    let (owners, runs, ends) = subscribe(&session, &bind)?;
    let mut state =
        State { opts, owner, session: &session, bind: bind.clone(), remote: HashMap::new(), local: HashMap::new() };
    // The robots driven elsewhere now, before any agent here can read the configuration.
    state.learn_owners(n)?;
    // Each robot of `--agent` is ours to drive, or the bridge starts none: its lock is free (this
    // bridge holds those of the robots driven elsewhere; an agent here holds its own).
    if !check_agents(opts, n, &mut state, &owners, node)? {
        let _ = session.close().wait();
        return Ok(JoinEnd::Terminated);
    }
    let stop = Arc::new(AtomicBool::new(false));
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let threads = [
        spawn(&opts.domain, &session, &stop, &ready_tx, n, (opts.host.clone(), bind.clone()), Direction::Sensing),
        spawn(&opts.domain, &session, &stop, &ready_tx, n, (opts.host.clone(), bind.clone()), Direction::Commands),
    ];
    for _ in 0..threads.len() {
        let _ = ready_rx.recv_timeout(Duration::from_secs(5));
    }
    let config = messages::launch_to_all::RunConfig { launcher_pid: std::process::id(), ..info.config };
    let board = ipc::create_config_board(node, config);
    let sensing = RobotId::all(n as usize).map(|r| ipc::sensing_channel(node, r)).collect::<Result<Vec<_>, _>>();
    let end = match (board, sensing) {
        (Ok(_board), Ok(sensing)) => {
            let mut local = crate::agents::LocalAgents::start(&opts.agents, opts.domain.as_str(), info.restart);
            let end = state.watch(node, &info, &sensing, &owners, &runs, &ends, &threads, &mut local);
            // At the run's end the stop reaches them as a sample; otherwise they see the bridge go.
            local.stop(Duration::from_secs(2));
            end
        }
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

/// Says on stderr which run this bridge joined, and as whom.
fn say_joined(opts: &JoinOptions, info: &wire::RunInfo, bind: &Bind) {
    eprintln!(
        "bridge: joined the run of host {} (domain `{}`, robots 1 to {}, remote {:?}) as host {} instance {}",
        info.host,
        info.domain,
        info.config.robot_count,
        info.remote,
        opts.host,
        keys::instance(bind.instance)
    );
}

/// The run's host's owner tokens (who drives which robot, in its word, not any session's own
/// claim), its run tokens, and the end of the run sent to this session: (owners, runs, ends).
fn subscribe(session: &zenoh::Session, bind: &Bind) -> Result<(Sub, Sub, Sub), BridgeError> {
    let owners = session
        .liveliness()
        .declare_subscriber(keys::OWNER_TOKENS)
        .history(true)
        .wait()
        .map_err(z("subscribe to agent tokens"))?;
    let runs = session
        .liveliness()
        .declare_subscriber(keys::RUN_TOKENS)
        .history(true)
        .wait()
        .map_err(z("subscribe to run tokens"))?;
    let ends = session.declare_subscriber(keys::end(bind.instance)).wait().map_err(z("subscribe to the end"))?;
    Ok((owners, runs, ends))
}

/// Connects to the run's host, telling a refused key (the run's host closed the handshake at our
/// proof of the key) from a handshake that was not completed (the link closed without a word, or
/// no answer: too many handshakes pending there, or not a bridge) and from no listener at all.
/// `None`: SIGINT or SIGTERM while waiting.
fn connect(
    opts: &JoinOptions,
    key: &KeyFile,
    tls: Option<&scenario::tls::TlsPem>,
    node: &ipc::IpcNode,
) -> Result<Option<zenoh::Session>, BridgeError> {
    let start = Instant::now();
    let refusals = &handshake::counts().refused_ours;
    let mut reached: Option<String> = None;
    loop {
        let mut cfg = net::zenoh_config(&Side::Join { connect: opts.connect.clone() }, key, opts.lease)?;
        crate::tls::apply(&mut cfg, scenario::tls::TlsSide::Connect, tls)?;
        // One handshake waits no longer than what is left of --join-timeout (at least 0.5 s).
        let left =
            opts.join_timeout.saturating_sub(start.elapsed()).clamp(Duration::from_millis(500), net::OPEN_TIMEOUT);
        cfg.insert_json5("transport/unicast/open_timeout", &left.as_millis().to_string())
            .map_err(|e| BridgeError::Zenoh { what: "configuration `open_timeout`".into(), detail: e.to_string() })?;
        let before = refusals.load(Ordering::Relaxed);
        if let Ok(s) = net::open(cfg) {
            return Ok(Some(s));
        }
        let refused = refusals.load(Ordering::Relaxed) > before;
        if let Some(e) = opts.connect.iter().find(|e| net::tcp_reachable(e)) {
            if refused {
                return Err(BridgeError::KeyRefused { endpoint: e.clone() });
            }
            reached = Some(e.clone());
        }
        if start.elapsed() > opts.join_timeout {
            return Err(match reached {
                // A TLS handshake that fails looks from here like one never completed.
                Some(endpoint) if tls.is_some() => BridgeError::TlsIncomplete { endpoint, waited: opts.join_timeout },
                Some(endpoint) => BridgeError::HandshakeIncomplete { endpoint, waited: opts.join_timeout },
                None => BridgeError::NotReached { endpoints: opts.connect.join(", "), waited: opts.join_timeout },
            });
        }
        if node.nap(Duration::from_millis(200)) == ipc::Wake::Terminate {
            return Ok(None);
        }
    }
}

/// Asks the run's host for the run's description, this session's bind and the run's host's own
/// bind (whose secret its owner tokens are tagged under), and checks its proof of our key. Every
/// answer is heard (a queryable of someone else's on the run's key is not the run's host); an
/// answer without the proof is passed over.
fn fetch_run(
    opts: &JoinOptions,
    key: &KeyFile,
    session: &zenoh::Session,
    node: &ipc::IpcNode,
) -> Result<Option<(wire::RunInfo, Bind, Bind)>, BridgeError> {
    let endpoint = opts.connect.join(", ");
    let start = Instant::now();
    let proof_len = key.proof(b"").len();
    let mut unproven: Option<&'static str> = None;
    let mut passed_over = 0u64;
    loop {
        let nonce = nonce();
        let question = [&nonce[..], key.user.as_bytes()].concat();
        let replies = session
            .get(keys::RUN)
            .payload(question)
            .target(zenoh::query::QueryTarget::All)
            .consolidation(zenoh::query::ConsolidationMode::None)
            .timeout(Duration::from_secs(1))
            .wait()
            .map_err(z("ask for the run"))?;
        while let Ok(reply) = replies.recv() {
            let Ok(sample) = reply.result() else {
                continue;
            };
            let bytes = sample.payload().to_bytes();
            let why = if bytes.len() < proof_len + net::ANSWER_HEAD {
                "its answer is too short"
            } else {
                let (proof, body) = bytes.split_at(proof_len);
                match net::parse_answer_body(body) {
                    _ if key.proof(&[nonce.as_slice(), body].concat()) != proof => {
                        "the proof does not match: the two hosts' key files differ"
                    }
                    None => "its answer is too short",
                    Some((bind, owner, info)) => {
                        return wire::RunInfo::decode(info)
                            .map(|i| {
                                let owner = Bind { instance: i.instance, secret: owner };
                                Some((i, bind, owner))
                            })
                            .map_err(|source| BridgeError::BadRun { endpoint: endpoint.clone(), source });
                    }
                }
            };
            passed_over += 1;
            if passed_over.is_power_of_two() {
                eprintln!("bridge: passed over an answer for the run ({passed_over} so far): {why}");
            }
            unproven = Some(why);
        }
        if start.elapsed() > opts.join_timeout {
            return Err(match unproven {
                Some(why) => BridgeError::ServerUnproven { endpoint, why: why.into() },
                None => BridgeError::NotReached { endpoints: endpoint, waited: opts.join_timeout },
            });
        }
        if node.nap(Duration::from_millis(100)) == ipc::Wake::Terminate {
            return Ok(None);
        }
    }
}

/// Refuses `--agent ID` for a robot the run does not have, or whose lock stays held for longer
/// than the lease and a second: by this bridge for a robot driven on another host (the holder
/// named is that host's agent), or by an agent that runs here already. The wait lets the run's
/// host drop the robots of a session that just died (this host's bridge killed and started
/// again: its agents' tokens outlive it by up to the lease). A free lock is let go at once, for
/// the agent to take. `false`: SIGINT or SIGTERM came first.
fn check_agents(
    opts: &JoinOptions,
    n: u32,
    state: &mut State<'_>,
    owners: &Sub,
    node: &ipc::IpcNode,
) -> Result<bool, BridgeError> {
    let me = LockHolder { pid: std::process::id(), host: opts.host.clone() };
    if let Some(spec) = opts.agents.iter().find(|s| s.robot == 0 || s.robot > n) {
        return Err(BridgeError::BadAgent { id: spec.robot, count: n });
    }
    let deadline = Instant::now() + opts.lease + Duration::from_secs(1);
    loop {
        while let Ok(Some(t)) = owners.try_recv() {
            state.on_owner_token(t.key_expr().as_str(), t.kind(), n);
        }
        let mut held = None;
        for spec in &opts.agents {
            let robot = RobotId::from_index(spec.robot as usize - 1);
            if let Err(holder) = ipc::lock_agent_for(&opts.domain, robot, &me)? {
                held = Some((spec.robot, holder));
                break;
            }
        }
        match held {
            None => return Ok(true),
            Some((id, holder)) if Instant::now() >= deadline => return Err(BridgeError::AgentRunning { id, holder }),
            Some(_) => {}
        }
        if node.nap(MAIN_PERIOD) == ipc::Wake::Terminate {
            return Ok(false);
        }
    }
}

/// [`net::NONCE`] random bytes from the kernel.
fn nonce() -> [u8; net::NONCE] {
    let mut buf = [0u8; net::NONCE];
    net::random(&mut buf);
    buf
}

type Fifo<T> = zenoh::handlers::FifoChannelHandler<T>;
type Sub = zenoh::pubsub::Subscriber<Fifo<zenoh::sample::Sample>>;

/// The locks and tokens the joining bridge holds.
struct State<'a> {
    opts: &'a JoinOptions,
    /// The run's host's own bind: its owner tokens are tagged under its secret.
    owner: Bind,
    session: &'a zenoh::Session,
    /// This session's bind (our instance and secret).
    bind: Bind,
    /// Locks of robots whose agent runs on another host, by robot id: (instance, pid, lock).
    remote: HashMap<u32, (u64, u32, AgentLock)>,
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
        owners: &Sub,
        runs: &Sub,
        ends: &Sub,
        threads: &[std::thread::JoinHandle<Result<(), BridgeError>>],
        local: &mut crate::agents::LocalAgents,
    ) -> Result<JoinEnd, BridgeError> {
        let n = info.config.robot_count;
        let run_token = keys::run_token(&info.host, info.instance);
        let mut lost_since: Option<Instant> = None;
        let mut forged_ends = 0u64;
        loop {
            if node.nap(MAIN_PERIOD) == ipc::Wake::Terminate {
                return Ok(JoinEnd::Terminated);
            }
            // The end counts only under our bind (sealed by the run's host for this session).
            while let Ok(Some(end)) = ends.try_recv() {
                let bytes = end.payload().to_bytes();
                match self.bind.open(end.key_expr().as_str(), &bytes) {
                    Some(why) => return Ok(JoinEnd::Ended(String::from_utf8_lossy(why).into_owned())),
                    None => {
                        forged_ends += 1;
                        if forged_ends.is_power_of_two() {
                            eprintln!(
                                "bridge: ignored an end of the run that the run's host did not seal for this session ({forged_ends} so far)"
                            );
                        }
                    }
                }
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
            while let Ok(Some(t)) = owners.try_recv() {
                self.on_owner_token(t.key_expr().as_str(), t.kind(), n);
            }
            local.supervise();
            self.scan_local(sensing)?;
            if threads.iter().any(|t| t.is_finished()) {
                return Ok(JoinEnd::Terminated); // the thread's error is reported by the caller
            }
        }
    }

    /// Holds the locks of the robots driven on other hosts now, as the run's host's owner tokens
    /// say (of `n` robots).
    fn learn_owners(&mut self, n: u32) -> Result<(), BridgeError> {
        let current = self
            .session
            .liveliness()
            .get(keys::OWNER_TOKENS)
            .timeout(Duration::from_secs(2))
            .wait()
            .map_err(z("query agent tokens"))?;
        while let Ok(reply) = current.recv() {
            if let Ok(sample) = reply.result() {
                self.on_owner_token(sample.key_expr().as_str(), SampleKind::Put, n);
            }
        }
        Ok(())
    }

    /// Holds robot `id`'s lock here while its agent runs on another host, as the run's host says.
    fn on_owner_token(&mut self, key: &str, kind: SampleKind, n: u32) {
        let Some(k) = keys::parse_owner(key) else {
            return;
        };
        // Our own agents are known by our instance, not by the host name (hosts may share one).
        if k.instance == self.bind.instance || k.id == 0 || k.id > n {
            return;
        }
        if k.tag != self.owner.owner_tag(k.id, &k.host, k.instance, k.pid) {
            return; // not the run's host's word
        }
        let (id, host, pid) = (k.id, k.host, k.pid);
        match kind {
            SampleKind::Put => {
                if self.remote.contains_key(&id) || self.local.keys().any(|(i, _)| *i == id) {
                    return;
                }
                match ipc::lock_agent_for(
                    &self.opts.domain,
                    RobotId::from_index(id as usize - 1),
                    &LockHolder { pid, host },
                ) {
                    Ok(Ok(lock)) => {
                        self.remote.insert(id, (k.instance, pid, lock));
                    }
                    Ok(Err(_)) => {} // an agent here has it: the run's host decides who drives
                    Err(e) => eprintln!("bridge: cannot hold agent {id}'s lock: {e}"),
                }
            }
            SampleKind::Delete => {
                if self.remote.get(&id).is_some_and(|(i, p, _)| *i == k.instance && *p == pid) {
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
                    .declare_token(keys::agent_token(id, &self.opts.host, &self.bind, pid))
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
    (host, bind): (String, Bind),
    dir: Direction,
) -> std::thread::JoinHandle<Result<(), BridgeError>> {
    let (domain, session, stop, ready) = (domain.clone(), session.clone(), stop.clone(), ready.clone());
    std::thread::spawn(move || match dir {
        Direction::Sensing => forward_sensing(&domain, &session, &stop, &ready, n, &bind),
        Direction::Commands => forward_commands(&domain, &session, &stop, &ready, n, &host, &bind),
    })
}

/// Sensing samples from the run's host, sealed for this session and checked, into this domain;
/// at the end, the stop.
fn forward_sensing(
    domain: &Domain,
    session: &zenoh::Session,
    stop: &AtomicBool,
    ready: &std::sync::mpsc::Sender<()>,
    n: u32,
    bind: &Bind,
) -> Result<(), BridgeError> {
    let node = ipc::node(domain, "bridge", ipc::EventKind::Socket)?;
    let senders =
        RobotId::all(n as usize).map(|r| ipc::sensing_channel(&node, r)?.sender()).collect::<Result<Vec<_>, _>>()?;
    let sub = session.declare_subscriber(keys::sensing_for(bind.instance)).wait().map_err(z("subscribe to sensing"))?;
    let _ = ready.send(());
    let mut last: Vec<Option<u64>> = vec![None; n as usize];
    let mut refused = 0u64;
    while !stop.load(Ordering::Relaxed) {
        let Ok(Some(sample)) = sub.recv_timeout(MAIN_PERIOD) else {
            continue;
        };
        let key = sample.key_expr().as_str();
        let Some(id) = keys::parse_sensing(key)
            .filter(|(id, instance)| (1..=n).contains(id) && *instance == bind.instance)
            .map(|(id, _)| id)
        else {
            continue;
        };
        let i = id as usize - 1;
        let bytes = sample.payload().to_bytes();
        // Only the run's host holds our secret: a sample it did not seal for us is not its.
        let checked = match bind.open(key, &bytes) {
            Some(payload) => wire::decode_sensing(payload, id, last[i]).map_err(|e| e.to_string()),
            None => Err("not sealed by the run's host for this session".to_string()),
        };
        match checked {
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
        let tick = last[i].map_or(0, |t| t.saturating_add(1));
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
    bind: &Bind,
) -> Result<(), BridgeError> {
    let node = ipc::node(domain, "bridge", ipc::EventKind::Socket)?;
    // Every robot's command service, as the plant subscribes to them.
    let commands = ipc::CommandInbox::new(&node, n as usize)?;
    let waitset = ipc::waitset()?;
    ipc::attach_for_life(&waitset, commands.listener())?;
    let mut publishers = Vec::with_capacity(MAX_ROBOTS);
    for id in 1..=n {
        let key = keys::command(id, host, bind.instance);
        let p = session
            .declare_publisher(key.clone())
            .express(true)
            .priority(Priority::RealTime)
            .congestion_control(CongestionControl::Drop)
            .wait()
            .map_err(z("declare a command publisher"))?;
        publishers.push((key, p));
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
                let (key, p) = &publishers[robot.index()];
                let _ = p.put(bind.seal(key, &wire::encode_command(&c))).wait();
            }
        })?;
    }
    Ok(())
}
