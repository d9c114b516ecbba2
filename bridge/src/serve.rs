//! The bridge on the run's host (`bridge --serve`): a Zenoh router on the given endpoints that
//! describes the run to joining bridges, stands in for each live remote agent in the run's domain
//! (node `agent-<id>`, a subscriber on its sensing channel, its lock) so that the plant's liveness
//! logic works unchanged, forwards that agent's sensing samples out and its checked commands in,
//! announces the agents that run here, and forwards the end of the run.

use crate::net::{self, KeyFile, Side, keys};
use crate::{BridgeError, wire};
use ipc::Domain;
use ipc::{self, AgentLock, Ipc, LockHolder, Receiver, Wake};
use messages::RobotId;
use messages::plant_to_agent::Sensing;
use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::Wait;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::sample::SampleKind;

/// What `bridge --serve` does.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    /// The run's domain on this host.
    pub domain: Domain,
    pub listen: Vec<String>,
    pub key_file: PathBuf,
    /// The robots whose agents run on other hosts.
    pub serve: Vec<u32>,
    pub lease: Duration,
    /// This host's name in liveliness keys and lock files.
    pub host: String,
}

/// How often the domain's node registry is read for agents running here.
const LOCAL_SCAN: Duration = Duration::from_millis(100);
/// No sensing tick forwarded yet.
const NONE: u64 = u64::MAX;

/// Why the serving bridge speaks only socket events.
const SOCKET_ONLY: &str = "the bridge waits on the ticks and on the sensing of every robot it stands in for at once \
     (an iceoryx2 WaitSet), which only socket events allow; start the run with --events socket";

/// A remote agent as the run's domain sees it.
struct Stand {
    host: String,
    pid: u32,
    sensing: Receiver<Sensing>,
    _lock: AgentLock,
    _node: ipc::IpcNode,
}

/// What the forwarding threads share: who drives each robot, and the newest tick sent to it.
struct Shared {
    owners: Mutex<Vec<Option<String>>>,
    ticks: Vec<AtomicU64>,
    stop: AtomicBool,
}

/// Runs the serving bridge until the run ends, the launcher is gone, or SIGINT/SIGTERM; returns
/// which (`stop`, `launcher gone`, `terminated`).
pub fn run(opts: &ServeOptions) -> Result<String, BridgeError> {
    opts.listen.iter().try_for_each(|e| net::check_endpoint("--listen", e))?;
    net::check_host(&opts.host)?;
    let key = KeyFile::load(&opts.key_file)?;
    let lock = crate::lock_bridge(&opts.domain)?;
    let ran = serve(opts, key);
    // Every iceoryx2 object of ours is gone: a serving bridge that found no run leaves nothing
    // behind.
    if matches!(ran, Err(BridgeError::NoRun { .. })) {
        ipc::release_domain_if_unused(&opts.domain);
    }
    drop(lock);
    ran
}

fn serve(opts: &ServeOptions, key: KeyFile) -> Result<String, BridgeError> {
    let (node, config) = ipc::join(&opts.domain, "bridge", ipc::JOIN_TIMEOUT, &[ipc::EventKind::Socket], SOCKET_ONLY)?
        .ok_or_else(|| BridgeError::NoRun { domain: opts.domain.to_string(), waited: ipc::JOIN_TIMEOUT })?;
    let n = config.robot_count;
    if let Some(&id) = opts.serve.iter().find(|id| **id == 0 || **id > n) {
        return Err(BridgeError::BadServe { id, count: n });
    }
    let session = net::open(net::zenoh_config(&Side::Serve { listen: opts.listen.clone() }, &key, opts.lease)?)?;
    let shared = Arc::new(Shared {
        owners: Mutex::new(vec![None; n as usize]),
        ticks: (0..n).map(|_| AtomicU64::new(NONE)).collect(),
        stop: AtomicBool::new(false),
    });
    // Commands are subscribed to before the run is described, so no joining bridge can send one
    // before we listen.
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let commands = {
        let (domain, session, shared) = (opts.domain.clone(), session.clone(), shared.clone());
        std::thread::spawn(move || forward_commands(&domain, &session, &shared, ready_tx))
    };
    let _ = ready_rx.recv_timeout(Duration::from_secs(5));
    let info =
        wire::RunInfo { host: opts.host.clone(), domain: opts.domain.to_string(), remote: opts.serve.clone(), config };
    let _queryable = describe_run(&session, key, info.encode())?;
    let _run_token =
        session.liveliness().declare_token(keys::run_token(&opts.host)).wait().map_err(z("declare the run token"))?;
    let tokens = session
        .liveliness()
        .declare_subscriber(keys::AGENT_TOKENS)
        .history(true)
        .wait()
        .map_err(z("subscribe to agent tokens"))?;
    let mut publishers = HashMap::new();
    for &id in &opts.serve {
        let p = session
            .declare_publisher(keys::sensing(id))
            .express(true)
            .priority(Priority::RealTime)
            .congestion_control(CongestionControl::Drop)
            .wait()
            .map_err(z("declare a sensing publisher"))?;
        publishers.insert(id, p);
    }
    let ticks = ipc::tick_channel(&node)?.receiver()?;
    let mut cycle = Cycle { opts, session: &session, shared: &shared, stands: HashMap::new(), local: HashMap::new() };
    let why = cycle.run(&ticks, &tokens, &publishers, config.launcher_pid);
    let _ = session.put(keys::END, why.as_deref().unwrap_or("error").to_string()).wait();
    shared.stop.store(true, Ordering::Relaxed);
    let forwarded = commands.join();
    drop(cycle);
    let _ = session.close().wait();
    let why = why?;
    match forwarded {
        Ok(r) => r.map(|()| why),
        Err(_) => Err(BridgeError::Zenoh { what: "command thread".into(), detail: "it panicked".into() }),
    }
}

fn z(what: &str) -> impl FnOnce(zenoh::Error) -> BridgeError {
    let what = what.to_string();
    move |e| BridgeError::Zenoh { what, detail: e.to_string() }
}

/// Answers joining bridges' questions for the run's description, with the proof that we hold the
/// key: HMAC(their nonce ‖ description).
fn describe_run(
    session: &zenoh::Session,
    key: KeyFile,
    info: Vec<u8>,
) -> Result<zenoh::query::Queryable<()>, BridgeError> {
    session
        .declare_queryable(keys::RUN)
        .callback(move |query| {
            let nonce = query.payload().map(|p| p.to_bytes().to_vec()).unwrap_or_default();
            let mut signed = key.proof(&[nonce.as_slice(), &info].concat());
            signed.extend_from_slice(&info);
            let _ = query.reply(keys::RUN, signed).wait();
        })
        .wait()
        .map_err(z("declare the run's queryable"))
}

/// The serving bridge's main loop and what it holds.
struct Cycle<'a> {
    opts: &'a ServeOptions,
    session: &'a zenoh::Session,
    shared: &'a Shared,
    /// The remote agents stood in for, by robot id.
    stands: HashMap<u32, Stand>,
    /// Tokens of the agents running here, by (robot id, pid).
    local: HashMap<(u32, u32), zenoh::liveliness::LivelinessToken>,
}

type Tokens = zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

impl Cycle<'_> {
    /// Forwards until the run ends; returns why it ended.
    fn run(
        &mut self,
        ticks: &Receiver<messages::launch_to_plant::Tick>,
        tokens: &Tokens,
        publishers: &HashMap<u32, zenoh::pubsub::Publisher<'_>>,
        launcher_pid: u32,
    ) -> Result<String, BridgeError> {
        loop {
            // The waitset is rebuilt whenever who we stand in for may change.
            let waitset = ipc::waitset()?;
            let mut guards = vec![waitset.attach_notification(socket(ticks.listener())?).map_err(att)?];
            for s in self.stands.values() {
                guards.push(waitset.attach_notification(socket(s.sensing.listener())?).map_err(att)?);
            }
            let until = Instant::now() + LOCAL_SCAN;
            while Instant::now() < until && tokens.is_empty() {
                if ipc::wait(&waitset, Duration::from_millis(20))? == Wake::Terminate {
                    return Ok("terminated".into());
                }
                for (id, s) in &self.stands {
                    s.sensing.drain(|sample| {
                        self.shared.ticks[*id as usize - 1].store(sample.tick, Ordering::Release);
                        if let Some(p) = publishers.get(id) {
                            let _ = p.put(wire::encode_sensing(&sample)).wait();
                        }
                    })?;
                }
                let mut stop = false;
                ticks.drain(|t| stop |= t.stop != 0)?;
                if stop {
                    return Ok("stop".into());
                }
                if !ipc::process_alive(launcher_pid) {
                    return Ok("launcher gone".into());
                }
            }
            drop(guards);
            drop(waitset);
            while let Ok(Some(sample)) = tokens.try_recv() {
                self.on_token(&sample);
            }
            self.scan_local()?;
        }
    }

    /// A remote agent appeared or left.
    fn on_token(&mut self, sample: &zenoh::sample::Sample) {
        let Some((id, host, pid)) = keys::parse_agent(sample.key_expr().as_str()) else {
            return;
        };
        if host == self.opts.host || !self.opts.serve.contains(&id) {
            return;
        }
        match sample.kind() {
            SampleKind::Put if !self.stands.contains_key(&id) => match self.stand_in(id, &host, pid) {
                Ok(s) => {
                    eprintln!("bridge: agent {id} joined from host {host} (pid {pid})");
                    self.set_owner(id, Some(host));
                    self.stands.insert(id, s);
                }
                Err(e) => eprintln!("bridge: agent {id} on host {host} (pid {pid}) refused: {e}"),
            },
            SampleKind::Put => {
                if let Some(s) = self.stands.get(&id) {
                    eprintln!(
                        "bridge: agent {id} on host {host} (pid {pid}) ignored: agent {id} runs on host {} (pid {})",
                        s.host, s.pid
                    );
                }
            }
            SampleKind::Delete => {
                if self.stands.get(&id).is_some_and(|s| s.host == host && s.pid == pid) {
                    eprintln!("bridge: agent {id} on host {host} (pid {pid}) left");
                    self.set_owner(id, None);
                    self.stands.remove(&id);
                }
            }
        }
    }

    fn set_owner(&self, id: u32, host: Option<String>) {
        if let Ok(mut o) = self.shared.owners.lock() {
            o[id as usize - 1] = host;
        }
    }

    /// Takes robot `id`'s lock for the remote agent and registers it in the domain.
    fn stand_in(&self, id: u32, host: &str, pid: u32) -> Result<Stand, BridgeError> {
        let domain = &self.opts.domain;
        let robot = RobotId::from_index(id as usize - 1);
        let lock = ipc::lock_agent_for(domain, robot, &LockHolder { pid, host: host.into() })?.map_err(|h| {
            BridgeError::Zenoh { what: format!("agent {id}"), detail: format!("agent {id} already runs here ({h})") }
        })?;
        let node = ipc::node(domain, &format!("agent-{id}"), ipc::EventKind::Socket)?;
        let sensing = ipc::sensing_channel(&node, robot)?.receiver()?;
        self.shared.ticks[id as usize - 1].store(NONE, Ordering::Release);
        Ok(Stand { host: host.into(), pid, sensing, _lock: lock, _node: node })
    }

    /// Declares a token for every agent that runs in this domain (not our stand-ins), so that a
    /// second one elsewhere is refused.
    fn scan_local(&mut self) -> Result<(), BridgeError> {
        let me = std::process::id();
        let live: Vec<(u32, u32)> = ipc::list_nodes(&self.opts.domain)?
            .into_iter()
            .filter(|n| n.alive && n.pid != me)
            .filter_map(|n| Some((n.name.strip_prefix("agent-")?.parse().ok()?, n.pid)))
            .collect();
        self.local.retain(|k, _| live.contains(k));
        for (id, pid) in live {
            if let std::collections::hash_map::Entry::Vacant(e) = self.local.entry((id, pid))
                && let Ok(t) =
                    self.session.liveliness().declare_token(keys::agent_token(id, &self.opts.host, pid)).wait()
            {
                e.insert(t);
            }
        }
        Ok(())
    }
}

/// The socket listener a WaitSet attaches (every port of a served run is one: [`SOCKET_ONLY`]).
fn socket(l: &ipc::AnyListener) -> Result<&iceoryx2::port::listener::Listener<Ipc>, BridgeError> {
    l.socket().ok_or(BridgeError::Ipc(ipc::IpcError::NotMultiplexable))
}

fn att(e: impl std::error::Error + Send + Sync + 'static) -> BridgeError {
    BridgeError::Ipc(ipc::iox("attach a listener to the waitset")(e))
}

/// The command thread: remote commands, checked, into the run's command channel.
fn forward_commands(
    domain: &Domain,
    session: &zenoh::Session,
    shared: &Shared,
    ready: std::sync::mpsc::Sender<()>,
) -> Result<(), BridgeError> {
    let node = ipc::node(domain, "bridge", ipc::EventKind::Socket)?;
    // Each robot's own command service (the plant takes on service `id` only robot `id`'s).
    let commands = RobotId::all(shared.ticks.len())
        .map(|r| ipc::command_channel(&node, r)?.sender())
        .collect::<Result<Vec<_>, _>>()?;
    let sub = session
        .declare_subscriber(keys::COMMANDS)
        .wait()
        .map_err(|e| BridgeError::Zenoh { what: "subscribe to commands".into(), detail: e.to_string() })?;
    let _ = ready.send(());
    let mut refused = 0u64;
    while !shared.stop.load(Ordering::Relaxed) {
        let Ok(Some(sample)) = sub.recv_timeout(Duration::from_millis(50)) else {
            continue;
        };
        let Some((id, host)) = keys::parse_command(sample.key_expr().as_str()) else {
            continue;
        };
        if id == 0 || id as usize > shared.ticks.len() {
            continue;
        }
        let owner = shared.owners.lock().ok().and_then(|o| o.get(id as usize - 1).cloned().flatten());
        if owner.as_deref() != Some(host.as_str()) {
            continue; // not the agent we stand in for
        }
        let tick = shared.ticks[id as usize - 1].load(Ordering::Acquire);
        match wire::decode_command(&sample.payload().to_bytes(), id, (tick != NONE).then_some(tick)) {
            Ok(c) => commands[id as usize - 1].send(c)?,
            Err(e) => {
                refused += 1;
                if refused.is_power_of_two() {
                    eprintln!("bridge: refused a command from host {host} ({refused} so far): {e}");
                }
            }
        }
    }
    Ok(())
}
