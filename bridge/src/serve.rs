//! The bridge on the run's host (`bridge --serve`): a Zenoh router on the given endpoints that
//! describes the run to joining bridges, stands in for each live remote agent in the run's domain
//! (node `agent-<id>`, a subscriber on its sensing channel, its lock) so that the plant's liveness
//! logic works unchanged, forwards that agent's sensing samples out and its checked commands in,
//! announces the agents that run here, and forwards the end of the run.

use crate::access::{self, Access};
use crate::net::{self, Bind, keys};
use crate::{BridgeError, handshake, tokens, wire};
use ipc::Domain;
use ipc::{self, AgentLock, Ipc, LockHolder, Receiver, Wake};
use messages::RobotId;
use messages::plant_to_agent::Sensing;
use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::Wait;
use zenoh::qos::{CongestionControl, Priority};

/// What `bridge --serve` does.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    /// The run's domain on this host.
    pub domain: Domain,
    pub listen: Vec<String>,
    /// Who may join: `--key-file` (one key for all) or `--users` (one line per host).
    pub access: scenario::credentials::AccessFile,
    /// The robots whose agents run on other hosts.
    pub serve: Vec<u32>,
    pub lease: Duration,
    /// This host's name in liveliness keys and lock files.
    pub host: String,
    /// The run's restart policy, sent to joining bridges for the agents they start.
    pub restart: crate::agents::Restart,
    /// `--tls-ca`, `--tls-cert`, `--tls-key`, `--mtls` (for `tls/` endpoints).
    pub tls: scenario::tls::TlsFiles,
}

/// How often the domain's node registry is read for agents running here.
const LOCAL_SCAN: Duration = Duration::from_millis(100);
/// No sensing tick forwarded yet.
const NONE: u64 = u64::MAX;
/// The most binds (joining sessions) kept at once; past it the oldest that drives no robot goes.
pub const MAX_BINDS: usize = 256;

/// Why the serving bridge speaks only socket events.
const SOCKET_ONLY: &str = "the bridge waits on the ticks and on the sensing of every robot it stands in for at once \
     (an iceoryx2 WaitSet), which only socket events allow; start the run with --events socket";

/// A remote agent as the run's domain sees it.
struct Stand {
    host: String,
    instance: u64,
    pid: u32,
    sensing: Receiver<Sensing>,
    publisher: zenoh::pubsub::Publisher<'static>,
    key: String,
    bind: Bind,
    /// The agent token it stands for.
    token: String,
    /// The run's host's word to the other bridges that this session drives the robot.
    _owner: Option<zenoh::liveliness::LivelinessToken>,
    _lock: AgentLock,
    _node: ipc::IpcNode,
}

/// Who drives a robot: a joining session.
#[derive(Clone)]
struct Owner {
    host: String,
    bind: Bind,
}

/// The binds handed out, by instance, oldest first.
#[derive(Default)]
struct Binds {
    by_instance: HashMap<u64, Bind>,
    order: VecDeque<u64>,
}

impl Binds {
    /// Keeps a new bind, making room (the oldest bind that drives no robot goes).
    fn insert(&mut self, bind: Bind, in_use: &[Option<Owner>]) {
        while self.by_instance.len() >= MAX_BINDS {
            let used = |i: &u64| in_use.iter().flatten().any(|o| o.bind.instance == *i);
            let Some(pos) = self.order.iter().position(|i| !used(i)) else {
                return; // every bind drives a robot (more robots than MAX_BINDS cannot be)
            };
            if let Some(old) = self.order.remove(pos) {
                self.by_instance.remove(&old);
            }
        }
        self.order.push_back(bind.instance);
        self.by_instance.insert(bind.instance, bind);
    }
}

/// What the forwarding threads share: who drives each robot, and the newest tick sent to it.
struct Shared {
    owners: Mutex<Vec<Option<Owner>>>,
    binds: Mutex<Binds>,
    ticks: Vec<AtomicU64>,
    stop: AtomicBool,
}

impl Shared {
    /// Nobody drives any of `n` robots yet; no tick sent.
    fn new(n: u32) -> Self {
        Self {
            owners: Mutex::new(vec![None; n as usize]),
            binds: Mutex::new(Binds::default()),
            ticks: (0..n).map(|_| AtomicU64::new(NONE)).collect(),
            stop: AtomicBool::new(false),
        }
    }
}

/// Runs the serving bridge until the run ends, the launcher is gone, or SIGINT/SIGTERM; returns
/// which (`stop`, `launcher gone`, `terminated`).
pub fn run(opts: &ServeOptions) -> Result<String, BridgeError> {
    opts.listen.iter().try_for_each(|e| net::check_endpoint("--listen", e))?;
    net::check_host(&opts.host)?;
    let access = Access::load(&opts.access, &opts.serve)?;
    let tls = opts.tls.load(scenario::tls::TlsSide::Listen, "--listen", &opts.listen)?;
    let _ = handshake::counts();
    let lock = crate::lock_bridge(&opts.domain)?;
    let ran = serve(opts, Arc::new(access), tls.as_ref());
    // Every iceoryx2 object of ours is gone: a serving bridge that found no run leaves nothing
    // behind.
    if matches!(ran, Err(BridgeError::NoRun { .. })) {
        ipc::release_domain_if_unused(&opts.domain);
    }
    drop(lock);
    ran
}

fn serve(opts: &ServeOptions, access: Arc<Access>, tls: Option<&scenario::tls::TlsPem>) -> Result<String, BridgeError> {
    let (node, config) = join_run(opts)?;
    net::raise_open_files(net::ACCEPT_PENDING as u64 + 512);
    let session = open_session(opts, &access, tls)?;
    let own = Bind::fresh();
    let shared = Arc::new(Shared::new(config.robot_count));
    // Commands are subscribed to before the run is described, so no joining bridge can send one
    // before we listen.
    let commands = start_forwarding_commands(opts, &session, &shared);
    let info = wire::RunInfo {
        host: opts.host.clone(),
        instance: own.instance,
        domain: opts.domain.to_string(),
        remote: opts.serve.clone(),
        config,
        restart: opts.restart,
    };
    let _queryable = describe_run(&session, access.clone(), own.clone(), info.encode(), shared.clone())?;
    let _run_token = session
        .liveliness()
        .declare_token(keys::run_token(&opts.host, own.instance))
        .wait()
        .map_err(z("declare the run token"))?;
    // Agent tokens into a note of the newest event per key, which never blocks Zenoh's threads.
    let inbox = Arc::new(tokens::Inbox::default());
    let _tokens = session
        .liveliness()
        .declare_subscriber(keys::AGENT_TOKENS)
        .history(true)
        .callback(inbox.callback())
        .wait()
        .map_err(z("subscribe to agent tokens"))?;
    let ticks = ipc::tick_channel(&node)?.receiver()?;
    let mut cycle = Cycle::new(opts, &session, &shared, own, inbox);
    let why = cycle.run(&ticks, config.launcher_pid);
    if let Some(line) = cycle.handshakes.report(Instant::now()) {
        eprintln!("{line}");
    }
    send_end(&session, &shared, why.as_deref().unwrap_or("error"));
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

/// Joins the run's domain (socket events only) and checks that every robot of `--serve` is one
/// of the run's.
fn join_run(opts: &ServeOptions) -> Result<(ipc::IpcNode, messages::launch_to_all::RunConfig), BridgeError> {
    let (node, config) = ipc::join(&opts.domain, "bridge", ipc::JOIN_TIMEOUT, &[ipc::EventKind::Socket], SOCKET_ONLY)?
        .ok_or_else(|| BridgeError::NoRun { domain: opts.domain.to_string(), waited: ipc::JOIN_TIMEOUT })?;
    let n = config.robot_count;
    if let Some(&id) = opts.serve.iter().find(|id| **id == 0 || **id > n) {
        return Err(BridgeError::BadServe { id, count: n });
    }
    Ok((node, config))
}

/// The Zenoh router on `--listen`, with the access rules of `access`.
fn open_session(
    opts: &ServeOptions,
    access: &Access,
    tls: Option<&scenario::tls::TlsPem>,
) -> Result<zenoh::Session, BridgeError> {
    // Zenoh reads a users file's dictionary as the session opens; then it is removed.
    let dictionary = match access {
        Access::Users(users) => Some(access::write_dictionary(users)?),
        Access::Shared(_) => None,
    };
    net::open(access.serve_config(&opts.listen, dictionary.as_ref().map(|d| d.path()), opts.lease, tls)?)
}

/// Starts the thread that forwards the joining sessions' commands into the domain, and waits
/// (at most 5 s) until it listens.
fn start_forwarding_commands(
    opts: &ServeOptions,
    session: &zenoh::Session,
    shared: &Arc<Shared>,
) -> std::thread::JoinHandle<Result<(), BridgeError>> {
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let commands = {
        let (domain, session, shared) = (opts.domain.clone(), session.clone(), shared.clone());
        std::thread::spawn(move || forward_commands(&domain, &session, &shared, ready_tx))
    };
    let _ = ready_rx.recv_timeout(Duration::from_secs(5));
    commands
}

/// The end of the run, to every joining session, each sealed under its own bind.
fn send_end(session: &zenoh::Session, shared: &Shared, why: &str) {
    let binds: Vec<Bind> = shared.binds.lock().map(|b| b.by_instance.values().cloned().collect()).unwrap_or_default();
    for b in binds {
        let key = keys::end(b.instance);
        let _ = session.put(&key, b.seal(&key, why.as_bytes())).wait();
    }
}

fn z(what: &str) -> impl FnOnce(zenoh::Error) -> BridgeError {
    let what = what.to_string();
    move |e| BridgeError::Zenoh { what, detail: e.to_string() }
}

/// Answers joining bridges' questions for the run's description. A question is a nonce of
/// [`net::NONCE`] bytes and the asking host's user; the answer: a fresh bind (an instance id and
/// a secret only the querier receives), the secret of the run's host's owner tokens, the
/// description, and the proof that we hold that user's key:
/// `HMAC(password; nonce ‖ body) ‖ body`, body = `bind ‖ owner secret ‖ description`.
fn describe_run(
    session: &zenoh::Session,
    access: Arc<access::Access>,
    owner: Bind,
    info: Vec<u8>,
    shared: Arc<Shared>,
) -> Result<zenoh::query::Queryable<()>, BridgeError> {
    session
        .declare_queryable(keys::RUN)
        .callback(move |query| {
            let question = query.payload().map(|p| p.to_bytes().to_vec()).unwrap_or_default();
            let Some((nonce, user)) = question.split_at_checked(net::NONCE) else {
                return;
            };
            // A user we do not know gets no answer (Zenoh let it in, so it cannot be one).
            let Some(password) = access.password(&String::from_utf8_lossy(user)) else {
                return;
            };
            let bind = Bind::fresh();
            // Lock order: owners, then binds.
            if let (Ok(owners), Ok(mut binds)) = (shared.owners.lock(), shared.binds.lock()) {
                binds.insert(bind.clone(), &owners);
            } else {
                return;
            }
            let body = net::answer_body(&bind, &owner, &info);
            let mut signed = net::proof(password, &[nonce, &body].concat());
            signed.extend_from_slice(&body);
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
    /// This bridge's own instance (its tokens carry it).
    own: Bind,
    /// The remote agents stood in for, by robot id.
    stands: HashMap<u32, Stand>,
    /// Tokens of the agents running here, by (robot id, pid).
    local: HashMap<(u32, u32), zenoh::liveliness::LivelinessToken>,
    tokens: Tokens,
    handshakes: handshake::Reporter,
}

/// The agent tokens of other hosts.
struct Tokens {
    /// As Zenoh's callback noted them.
    inbox: Arc<tokens::Inbox>,
    /// The live checked ones.
    known: tokens::Known,
    /// Agent tokens refused (no bind of ours, or a wrong tag, or no stand-in possible), and those
    /// ignored (their robot stood for another), for rate-limited messages.
    refused: u64,
    /// Tokens left out (too many keys at once) are said again when their count reaches this.
    left_out_next: u64,
    /// Agents joined and left so far: the first 16 are said, then every power of two.
    changes: u64,
    /// Each robot's recent stand-ins, and whether one waits for its budget.
    budget: tokens::Budget,
    deferred: bool,
}

impl Tokens {
    /// Whether to say the next agent that joined or left.
    fn say_change(&mut self) -> bool {
        self.changes += 1;
        self.changes <= 16 || self.changes.is_power_of_two()
    }
}

impl Tokens {
    /// Takes the token events that came into the live checked tokens; whether whom we stand in
    /// for must change (a stand's token went, or a robot with no stand has a live token and the
    /// budget of its stand-ins allows one).
    fn take(&mut self, shared: &Shared, own: u64, serve: &[u32], stands: &HashMap<u32, Stand>) -> bool {
        let events = self.inbox.take();
        if events.is_empty() && !self.deferred {
            return false;
        }
        let mut refused = self.refused;
        let new = self.known.apply(events, |k| {
            if k.instance == own || !serve.contains(&k.id) {
                return false;
            }
            // Only a session we handed a bind to can announce an agent, and only under its own
            // instance: the tag proves the bind's secret.
            let bind = shared.binds.lock().ok().and_then(|b| b.by_instance.get(&k.instance).cloned());
            let ok = bind.is_some_and(|b| b.token_tag(k.id, k.pid) == k.tag);
            if !ok {
                refused += 1;
                if refused.is_power_of_two() {
                    eprintln!(
                        "bridge: refused agent {}'s token from host {} (instance {}; {refused} so far): no session of this run holds that instance's secret",
                        k.id,
                        k.host,
                        keys::instance(k.instance),
                    );
                }
            }
            ok
        });
        for key in &new {
            let Some(l) = self.known.live.get(key) else {
                continue;
            };
            if let Some(s) = stands.get(&l.key.id) {
                refused += 1;
                if refused.is_power_of_two() {
                    eprintln!(
                        "bridge: agent {id} on host {host} (instance {}, pid {pid}) ignored: agent {id} runs on host {} (instance {}, pid {})",
                        keys::instance(l.key.instance),
                        s.host,
                        keys::instance(s.instance),
                        s.pid,
                        id = l.key.id,
                        host = l.key.host,
                        pid = l.key.pid,
                    );
                }
            }
        }
        let left_out = self.inbox.left_out.load(Ordering::Relaxed) + self.known.left_out;
        if left_out >= self.left_out_next {
            eprintln!("bridge: left out {left_out} agent tokens so far (at most {} keys at once)", tokens::MAX_KEYS);
            self.left_out_next = left_out.saturating_mul(2);
        }
        self.refused = refused;
        self.deferred = false;
        let now = Instant::now();
        let gone = stands.values().any(|s| !self.known.live.contains_key(&s.token));
        let mut due = false;
        for id in serve.iter().filter(|id| !stands.contains_key(id) && self.known.first_for(**id).is_some()) {
            let allowed = self.budget.allows(*id, now);
            self.deferred |= !allowed;
            due |= allowed;
        }
        gone || due
    }
}

impl<'a> Cycle<'a> {
    /// Standing in for no one yet; agent tokens come into `inbox`.
    fn new(
        opts: &'a ServeOptions,
        session: &'a zenoh::Session,
        shared: &'a Shared,
        own: Bind,
        inbox: Arc<tokens::Inbox>,
    ) -> Self {
        Self {
            opts,
            session,
            shared,
            own,
            stands: HashMap::new(),
            local: HashMap::new(),
            tokens: Tokens {
                inbox,
                known: tokens::Known::default(),
                refused: 0,
                left_out_next: 1,
                changes: 0,
                budget: tokens::Budget::default(),
                deferred: false,
            },
            handshakes: handshake::Reporter::new(net::ACCEPT_TIMEOUT, net::ACCEPT_PENDING),
        }
    }
}

impl Cycle<'_> {
    /// Forwards until the run ends; returns why it ended.
    fn run(
        &mut self,
        ticks: &Receiver<messages::launch_to_plant::Tick>,
        launcher_pid: u32,
    ) -> Result<String, BridgeError> {
        let mut next_scan = Instant::now();
        loop {
            // The waitset is rebuilt only when whom we stand in for changes.
            let waitset = ipc::waitset()?;
            let mut guards = vec![waitset.attach_notification(socket(ticks.listener())?).map_err(att)?];
            for s in self.stands.values() {
                guards.push(waitset.attach_notification(socket(s.sensing.listener())?).map_err(att)?);
            }
            loop {
                if ipc::wait(&waitset, Duration::from_millis(20))? == Wake::Terminate {
                    // A killed launcher's parent-death signal and the poll below race: the
                    // end is the launcher's either way, and says so.
                    let why = if ipc::process_alive(launcher_pid) { "terminated" } else { "launcher gone" };
                    return Ok(why.into());
                }
                for (id, s) in &self.stands {
                    s.sensing.drain(|sample| {
                        self.shared.ticks[*id as usize - 1].store(sample.tick, Ordering::Release);
                        let _ = s.publisher.put(s.bind.seal(&s.key, &wire::encode_sensing(&sample))).wait();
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
                // The tokens after the samples: what came since the last pass, the newest event
                // per key; however many, they change the stand-ins only when the tokens that stand
                // say so.
                if self.tokens.take(self.shared, self.own.instance, &self.opts.serve, &self.stands) {
                    break;
                }
                if Instant::now() >= next_scan {
                    next_scan = Instant::now() + LOCAL_SCAN;
                    scan_local(self.opts, self.session, &self.own, &mut self.local)?;
                    if let Some(line) = self.handshakes.due(Instant::now()) {
                        eprintln!("{line}");
                    }
                }
            }
            drop(guards);
            drop(waitset);
            self.reconcile();
        }
    }

    /// Drops the stand-ins whose token went, and stands in for each robot without one for its
    /// first live token (one that cannot be stood for is refused, saying so, and not tried again).
    fn reconcile(&mut self) {
        let gone: Vec<u32> = self
            .stands
            .iter()
            .filter(|(_, s)| !self.tokens.known.live.contains_key(&s.token))
            .map(|(id, _)| *id)
            .collect();
        for id in gone {
            if let Some(s) = self.stands.remove(&id) {
                if self.tokens.say_change() {
                    eprintln!(
                        "bridge: agent {id} on host {} (pid {}) left ({} joined or left so far)",
                        s.host, s.pid, self.tokens.changes
                    );
                }
                self.set_owner(id, None);
            }
        }
        for id in self.opts.serve.clone() {
            while !self.stands.contains_key(&id) {
                let Some((token, k)) = self.tokens.known.first_for(id).map(|(t, l)| (t.clone(), l.key.clone())) else {
                    break;
                };
                let now = Instant::now();
                if !self.tokens.budget.allows(id, now) {
                    self.tokens.deferred = true;
                    break;
                }
                self.tokens.budget.spend(id, now);
                let bind = self.shared.binds.lock().ok().and_then(|b| b.by_instance.get(&k.instance).cloned());
                let stood = match bind {
                    Some(bind) => self.stand_in(id, &k.host, k.pid, bind.clone(), token.clone()).map(|s| (s, bind)),
                    None => Err(BridgeError::Zenoh {
                        what: format!("agent {id}"),
                        detail: "its session's bind was given up (too many sessions asked for the run)".into(),
                    }),
                };
                match stood {
                    Ok((s, bind)) => {
                        if self.tokens.say_change() {
                            eprintln!(
                                "bridge: agent {id} joined from host {} (instance {}, pid {})",
                                k.host,
                                keys::instance(k.instance),
                                k.pid
                            );
                        }
                        self.set_owner(id, Some(Owner { host: k.host.clone(), bind }));
                        self.stands.insert(id, s);
                    }
                    Err(e) => {
                        if let Some(l) = self.tokens.known.live.get_mut(&token) {
                            l.refused = true;
                        }
                        self.tokens.refused += 1;
                        if self.tokens.refused.is_power_of_two() {
                            eprintln!("bridge: agent {id} on host {} (pid {}) refused: {e}", k.host, k.pid);
                        }
                    }
                }
            }
        }
    }

    fn set_owner(&self, id: u32, owner: Option<Owner>) {
        if let Ok(mut o) = self.shared.owners.lock() {
            o[id as usize - 1] = owner;
        }
    }

    /// Takes robot `id`'s lock for the remote agent and registers it in the domain.
    fn stand_in(&self, id: u32, host: &str, pid: u32, bind: Bind, token: String) -> Result<Stand, BridgeError> {
        let domain = &self.opts.domain;
        let robot = RobotId::from_index(id as usize - 1);
        let lock = ipc::lock_agent_for(domain, robot, &LockHolder { pid, host: host.into() })?.map_err(|h| {
            BridgeError::Zenoh { what: format!("agent {id}"), detail: format!("agent {id} already runs here ({h})") }
        })?;
        let node = ipc::node(domain, &format!("agent-{id}"), ipc::EventKind::Socket)?;
        let sensing = ipc::sensing_channel(&node, robot)?.receiver()?;
        // Robot `id`'s sensing goes to the session that drives it, on a key of its instance.
        let key = keys::sensing(id, bind.instance);
        let publisher = self
            .session
            .declare_publisher(key.clone())
            .express(true)
            .priority(Priority::RealTime)
            .congestion_control(CongestionControl::Drop)
            .wait()
            .map_err(z("declare a sensing publisher"))?;
        self.shared.ticks[id as usize - 1].store(NONE, Ordering::Release);
        let owner = keys::owner_token(&self.own, id, host, bind.instance, pid);
        let owner = self.session.liveliness().declare_token(owner).wait().ok();
        Ok(Stand {
            host: host.into(),
            instance: bind.instance,
            pid,
            sensing,
            publisher,
            key,
            bind,
            token,
            _owner: owner,
            _lock: lock,
            _node: node,
        })
    }
}

/// Declares an owner token for every agent that runs in this domain (not our stand-ins), so that
/// a second one elsewhere is refused.
fn scan_local(
    opts: &ServeOptions,
    session: &zenoh::Session,
    own: &Bind,
    local: &mut HashMap<(u32, u32), zenoh::liveliness::LivelinessToken>,
) -> Result<(), BridgeError> {
    let me = std::process::id();
    let live: Vec<(u32, u32)> = ipc::list_nodes(&opts.domain)?
        .into_iter()
        .filter(|n| n.alive && n.pid != me)
        .filter_map(|n| Some((n.name.strip_prefix("agent-")?.parse().ok()?, n.pid)))
        .collect();
    local.retain(|k, _| live.contains(k));
    for (id, pid) in live {
        if let std::collections::hash_map::Entry::Vacant(e) = local.entry((id, pid))
            && let Ok(t) =
                session.liveliness().declare_token(keys::owner_token(own, id, &opts.host, own.instance, pid)).wait()
        {
            e.insert(t);
        }
    }
    Ok(())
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
        let key = sample.key_expr().as_str();
        let Some((id, host, instance)) = keys::parse_command(key) else {
            continue;
        };
        if id == 0 || id as usize > shared.ticks.len() {
            continue;
        }
        let owner = shared.owners.lock().ok().and_then(|o| o.get(id as usize - 1).cloned().flatten());
        let bytes = sample.payload().to_bytes();
        // Only the session robot `id` is bound to can command it: its instance, its secret.
        let checked = match &owner {
            None => continue, // nobody drives it from elsewhere
            Some(o) if o.bind.instance != instance => Err(format!(
                "robot {id} is driven by host {} (instance {}), not instance {}",
                o.host,
                keys::instance(o.bind.instance),
                keys::instance(instance)
            )),
            Some(o) => match o.bind.open(key, &bytes) {
                None => Err(format!("its tag is not that of the session that drives robot {id}")),
                Some(payload) => {
                    let tick = shared.ticks[id as usize - 1].load(Ordering::Acquire);
                    wire::decode_command(payload, id, (tick != NONE).then_some(tick)).map_err(|e| e.to_string())
                }
            },
        };
        match checked {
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
