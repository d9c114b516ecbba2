//! The iceoryx2 side of the system: domains (one iceoryx2 prefix per run), the service names, and
//! channels (a publish-subscribe service paired with an event service of the same name) with the
//! same settings in every process, so that whoever opens a service first creates it right.

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use std::fmt::Debug;
use std::time::Duration;

use crate::MAX_ROBOTS;
use crate::ids::{Domain, RobotId};
use crate::messages::agent_to_plant::WheelCommand;
use crate::messages::launch_to_plant::Tick;
use crate::messages::plant_to_agent::Sensing;
use crate::messages::plant_to_launch::Frame;

/// The iceoryx2 service type of the whole system: shared memory between processes, events over
/// unix datagram sockets (iceoryx2's default). With the `semaphore-events` feature, events are
/// semaphores instead ([`crate::semaphore_service`]; measured slower where it counts, see there).
#[cfg(not(feature = "semaphore-events"))]
pub type Ipc = ipc::Service;
/// The iceoryx2 service type of the whole system, with semaphore events (`semaphore-events`).
#[cfg(feature = "semaphore-events")]
pub type Ipc = crate::semaphore_service::SemaphoreIpc;

/// The domain that runs use unless told otherwise.
pub const DEFAULT_DOMAIN: &str = "formation";

/// Service names; the domain is in the prefix, not in the name.
pub mod names {
    /// Blackboard with the run's [`RunConfig`](crate::messages::launch_to_all::RunConfig) (key 0).
    pub const CONFIG: &str = "formation/config";
    /// launch → plant ticks.
    pub const TICK: &str = "formation/tick";
    /// agents → plant wheel commands: the event service every agent notifies.
    pub const COMMAND: &str = "formation/command";
    /// agent `id` → plant wheel commands: one publish-subscribe service per robot, so that the
    /// plant knows whose a command is (it accepts on service `id` only commands for robot `id`).
    pub fn command(id: crate::ids::RobotId) -> String {
        format!("formation/command/{id}")
    }
    /// plant → launch frames.
    pub const FRAME: &str = "formation/frame";
    /// plant → agent `id` sensing samples.
    pub fn sensing(id: crate::ids::RobotId) -> String {
        format!("formation/sensing/{id}")
    }
}

/// How long the plant and an agent wait for a run to appear in their domain.
pub const JOIN_TIMEOUT: Duration = Duration::from_secs(10);

/// Whether the process `pid` still exists (the plant and the agents watch their launcher's).
pub fn process_alive(pid: u32) -> bool {
    // SAFETY: kill with signal 0 only checks for existence and permission.
    pid != 0 && unsafe { libc::kill(pid as libc::pid_t, 0) } == 0
}

/// The blackboard key under which the run's configuration is stored.
pub const CONFIG_KEY: u32 = 0;

/// The cause of an iceoryx2 failure: iceoryx2's own error value.
pub type IoxCause = Box<dyn std::error::Error + Send + Sync + 'static>;

/// What went wrong talking to iceoryx2.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// An iceoryx2 call failed; `what` says which, `source` why.
    #[error("cannot {what}: {source}")]
    Iceoryx {
        what: String,
        #[source]
        source: IoxCause,
    },
    /// A run of no robots has no command services.
    #[error("a run needs at least one robot")]
    NoRobots,
    /// A file of the domain (an agent lock) could not be used.
    #[error("cannot {what} {path}: {source}")]
    File {
        what: &'static str,
        path: String,
        #[source]
        source: std::io::Error,
    },
}

/// The iceoryx2 error `e` of the call described by `what` ("open service `formation/tick`").
pub fn iox<E: std::error::Error + Send + Sync + 'static>(what: impl Into<String>) -> impl FnOnce(E) -> IpcError {
    let what = what.into();
    move |e| IpcError::Iceoryx { what, source: Box::new(e) }
}

/// The iceoryx2 configuration of a domain: the default one with the domain's prefix.
pub fn config(domain: &Domain) -> Result<Config, IpcError> {
    let mut cfg = Config::default();
    cfg.global.prefix = FileName::new(domain.prefix().as_bytes()).map_err(iox("use the domain as iceoryx2 prefix"))?;
    Ok(cfg)
}

/// A node of this process in `domain`, named `name` (for example `agent-2`).
pub fn node(domain: &Domain, name: &str) -> Result<Node<Ipc>, IpcError> {
    let cfg = config(domain)?;
    let node_name: NodeName = name.try_into().map_err(iox(format!("use `{name}` as a node name")))?;
    NodeBuilder::new()
        .name(&node_name)
        .config(&cfg)
        .create::<Ipc>()
        .map_err(iox(format!("create node `{name}` in domain `{domain}`")))
}

fn service_name(name: &str) -> Result<ServiceName, IpcError> {
    name.try_into().map_err(iox(format!("use `{name}` as a service name")))
}

/// Sizes of a channel.
#[derive(Debug, Clone, Copy)]
struct Sizes {
    publishers: usize,
    subscribers: usize,
    buffer: usize,
}

// Room for a restarted process whose predecessor's ports are not yet cleaned up.
const TICK_SIZES: Sizes = Sizes { publishers: 2, subscribers: 4, buffer: 4 };
const SENSING_SIZES: Sizes = Sizes { publishers: 2, subscribers: 4, buffer: 4 };
const COMMAND_SIZES: Sizes = Sizes { publishers: 4, subscribers: 4, buffer: 8 };
const FRAME_SIZES: Sizes = Sizes { publishers: 2, subscribers: 4, buffer: 64 };
const EVENT_PORTS: usize = 4 * MAX_ROBOTS;

/// A publish-subscribe service and its paired event service.
pub struct Channel<T: Debug + ZeroCopySend + 'static> {
    name: String,
    data: iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, T, ()>,
    event: iceoryx2::service::port_factory::event::PortFactory<Ipc>,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Channel<T> {
    fn open(node: &Node<Ipc>, name: &str, sizes: Sizes) -> Result<Self, IpcError> {
        Self::open_with_event(node, name, name, sizes)
    }

    /// The publish-subscribe service `name` paired with the event service `event_name`.
    fn open_with_event(node: &Node<Ipc>, name: &str, event_name: &str, sizes: Sizes) -> Result<Self, IpcError> {
        let sn = service_name(name)?;
        let en = service_name(event_name)?;
        let data = node
            .service_builder(&sn)
            .publish_subscribe::<T>()
            .max_publishers(sizes.publishers)
            .max_subscribers(sizes.subscribers)
            .subscriber_max_buffer_size(sizes.buffer)
            .history_size(0)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(iox(format!("open service `{name}`")))?;
        let event = node
            .service_builder(&en)
            .event()
            .max_notifiers(EVENT_PORTS)
            .max_listeners(EVENT_PORTS)
            .open_or_create()
            .map_err(iox(format!("open event service `{event_name}`")))?;
        Ok(Self { name: name.into(), data, event })
    }

    /// Publishers connected to the service now (all processes).
    pub fn publishers(&self) -> usize {
        use iceoryx2::service::port_factory::PortFactory;
        self.data.dynamic_config().number_of_publishers()
    }

    /// Subscribers connected to the service now (all processes).
    pub fn subscribers(&self) -> usize {
        use iceoryx2::service::port_factory::PortFactory;
        self.data.dynamic_config().number_of_subscribers()
    }

    /// A publisher with its notifier.
    pub fn sender(&self) -> Result<Sender<T>, IpcError> {
        let publisher = self.data.publisher_builder().create().map_err(iox(format!("create a publisher on `{}`", self.name)))?;
        let notifier = self.event.notifier_builder().create().map_err(iox(format!("create a notifier on `{}`", self.name)))?;
        Ok(Sender { name: self.name.clone(), publisher, notifier })
    }

    /// A subscriber without a listener, for a process that hears the channel's notifications on
    /// a listener it already has (the plant: ticks and commands share one event service).
    pub fn inbox(&self) -> Result<Inbox<T>, IpcError> {
        let subscriber =
            self.data.subscriber_builder().create().map_err(iox(format!("create a subscriber on `{}`", self.name)))?;
        Ok(Inbox { name: self.name.clone(), subscriber })
    }

    /// A subscriber with its listener. The listener comes first, so that whoever sees the
    /// subscriber connected may rely on the notification of its first sample being heard.
    pub fn receiver(&self) -> Result<Receiver<T>, IpcError> {
        let listener = self.event.listener_builder().create().map_err(iox(format!("create a listener on `{}`", self.name)))?;
        let subscriber =
            self.data.subscriber_builder().create().map_err(iox(format!("create a subscriber on `{}`", self.name)))?;
        Ok(Receiver { name: self.name.clone(), subscriber, listener })
    }
}

/// launch → plant ticks, notified on the command event: the plant waits on one listener for
/// ticks and commands alike.
pub fn tick_channel(node: &Node<Ipc>) -> Result<Channel<Tick>, IpcError> {
    Channel::open_with_event(node, names::TICK, names::COMMAND, TICK_SIZES)
}

pub fn sensing_channel(node: &Node<Ipc>, id: RobotId) -> Result<Channel<Sensing>, IpcError> {
    Channel::open(node, &names::sensing(id), SENSING_SIZES)
}

/// Robot `robot`'s commands (its own service), notified on the one command event.
pub fn command_channel(node: &Node<Ipc>, robot: RobotId) -> Result<Channel<WheelCommand>, IpcError> {
    Channel::open_with_event(node, &names::command(robot), names::COMMAND, COMMAND_SIZES)
}

/// The plant's end of every robot's commands: one subscriber per robot and one listener for the
/// command event they all notify.
pub struct CommandInbox {
    subscribers: Vec<Subscriber<Ipc, WheelCommand, ()>>,
    listener: Listener<Ipc>,
}

impl CommandInbox {
    /// The inbox of the `robots` robots of a run. The listener comes first (see
    /// [`Channel::receiver`]).
    pub fn new(node: &Node<Ipc>, robots: usize) -> Result<Self, IpcError> {
        let channels = RobotId::all(robots).map(|r| command_channel(node, r)).collect::<Result<Vec<_>, _>>()?;
        let mut listener = None;
        let mut subscribers = Vec::with_capacity(robots);
        for c in &channels {
            if listener.is_none() {
                listener = Some(c.event.listener_builder().create().map_err(iox("create the command listener"))?);
            }
            subscribers.push(
                c.data.subscriber_builder().create().map_err(iox(format!("create a subscriber on `{}`", c.name)))?,
            );
        }
        let listener = listener.ok_or_else(|| IpcError::NoRobots)?;
        Ok(Self { subscribers, listener })
    }

    pub fn listener(&self) -> &Listener<Ipc> {
        &self.listener
    }

    /// Consumes the pending notifications, then hands every command to `f` with the robot whose
    /// service it came on.
    pub fn drain(&self, f: &mut dyn FnMut(RobotId, WheelCommand)) -> Result<(), IpcError> {
        self.listener.try_wait(|_| ()).map_err(iox("take the command notifications"))?;
        self.receive_all(f)
    }

    /// Hands every command to `f` with its robot, leaving the notifications alone (after a wait
    /// on the listener, which took them in).
    pub fn receive_all(&self, f: &mut dyn FnMut(RobotId, WheelCommand)) -> Result<(), IpcError> {
        for (i, s) in self.subscribers.iter().enumerate() {
            while let Some(sample) = s.receive().map_err(iox("receive a command"))? {
                f(RobotId::from_index(i), *sample);
            }
        }
        Ok(())
    }
}

pub fn frame_channel(node: &Node<Ipc>) -> Result<Channel<Frame>, IpcError> {
    Channel::open(node, names::FRAME, FRAME_SIZES)
}

/// Receives samples whose notifications another listener takes in (see [`Channel::inbox`]).
pub struct Inbox<T: Debug + ZeroCopySend + 'static> {
    name: String,
    subscriber: Subscriber<Ipc, T, ()>,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Inbox<T> {
    /// Hands every buffered sample to `f`, oldest first.
    pub fn drain(&self, mut f: impl FnMut(T)) -> Result<(), IpcError> {
        while let Some(sample) = self.subscriber.receive().map_err(|e| iox(format!("receive on `{}`", self.name))(e))? {
            f(*sample);
        }
        Ok(())
    }
}

/// Publishes samples and wakes the listeners of the channel.
pub struct Sender<T: Debug + ZeroCopySend + 'static> {
    name: String,
    publisher: Publisher<Ipc, T, ()>,
    notifier: Notifier<Ipc>,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Sender<T> {
    /// Writes `value` into a loaned shared-memory sample, sends it and notifies.
    pub fn send(&self, value: T) -> Result<(), IpcError> {
        // Error texts are built only on failure: this is the hot path of the cycle.
        let sample = self.publisher.loan_uninit().map_err(|e| self.fail("loan", e))?;
        sample.write_payload(value).send().map_err(|e| self.fail("send", e))?;
        self.notifier.notify().map_err(|e| self.fail("notify", e))?;
        Ok(())
    }

    fn fail(&self, what: &str, e: impl std::error::Error + Send + Sync + 'static) -> IpcError {
        IpcError::Iceoryx { what: format!("{what} on `{}`", self.name), source: Box::new(e) }
    }
}

/// Receives samples; its listener is what a [`WaitSet`] waits on.
pub struct Receiver<T: Debug + ZeroCopySend + 'static> {
    name: String,
    subscriber: Subscriber<Ipc, T, ()>,
    listener: Listener<Ipc>,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Receiver<T> {
    pub fn listener(&self) -> &Listener<Ipc> {
        &self.listener
    }

    /// Hands every buffered sample to `f`, oldest first, leaving the notifications alone (after
    /// a wait on the listener, which took them in).
    pub fn receive_all(&self, mut f: impl FnMut(T)) -> Result<(), IpcError> {
        while let Some(sample) =
            self.subscriber.receive().map_err(|e| iox(format!("receive on `{}`", self.name))(e))?
        {
            f(*sample);
        }
        Ok(())
    }

    /// Consumes the pending notifications, then hands every buffered sample to `f`, oldest first.
    pub fn drain(&self, mut f: impl FnMut(T)) -> Result<(), IpcError> {
        self.listener.try_wait(|_| ()).map_err(|e| iox(format!("take the notifications of `{}`", self.name))(e))?;
        while let Some(sample) =
            self.subscriber.receive().map_err(|e| iox(format!("receive on `{}`", self.name))(e))?
        {
            f(*sample);
        }
        Ok(())
    }
}

/// What a wait ended with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// A notification arrived, the timeout passed, or a signal other than SIGINT/SIGTERM
    /// interrupted the wait: look for samples.
    Ready,
    /// SIGINT or SIGTERM: shut down.
    Terminate,
}

// Waiting: one listener's own wait, in `crate::listen` (the events are semaphores, which a
// WaitSet cannot multiplex).

/// The run's configuration blackboard, as the launcher creates it.
pub fn create_config_board(
    node: &Node<Ipc>,
    config: crate::messages::launch_to_all::RunConfig,
) -> Result<iceoryx2::service::port_factory::blackboard::PortFactory<Ipc, u32>, IpcError> {
    node.service_builder(&service_name(names::CONFIG)?)
        .blackboard_creator::<u32>()
        .max_readers(4 * MAX_ROBOTS)
        .max_nodes(4 * MAX_ROBOTS)
        .add::<crate::messages::launch_to_all::RunConfig>(CONFIG_KEY, config)
        .create()
        .map_err(iox("create the configuration blackboard (is a run already live in this domain?)"))
}

/// Reads the run's configuration from the blackboard, waiting up to `timeout` for a launcher to
/// create it. `None` when no run appeared in time.
pub fn read_config(
    node: &Node<Ipc>,
    timeout: Duration,
) -> Result<Option<crate::messages::launch_to_all::RunConfig>, IpcError> {
    let sn = service_name(names::CONFIG)?;
    let start = std::time::Instant::now();
    loop {
        match node
            .service_builder(&sn)
            .blackboard_opener::<u32>()
            .max_readers(4 * MAX_ROBOTS)
            .max_nodes(4 * MAX_ROBOTS)
            .open()
        {
            Ok(board) => {
                let reader = board.reader_builder().create().map_err(iox("create a reader of the configuration blackboard"))?;
                let entry = reader
                    .entry::<crate::messages::launch_to_all::RunConfig>(&CONFIG_KEY)
                    .map_err(iox("read the configuration entry of the blackboard"))?;
                return Ok(Some(*entry.get()));
            }
            Err(_) if start.elapsed() < timeout => {
                if let Err(iceoryx2::node::NodeWaitFailure::TerminationRequest) = node.wait(Duration::from_millis(20)) {
                    return Ok(None);
                }
            }
            Err(_) => return Ok(None),
        }
    }
}

/// A node of a domain, as iceoryx2's node registry lists it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeInfo {
    /// The node's name (`launch`, `plant`, `agent-2`, …); empty if its details are unreadable.
    pub name: String,
    pub pid: u32,
    /// False: the process is gone and left its resources behind.
    pub alive: bool,
}

/// The nodes registered in `domain`, alive and dead.
pub fn list_nodes(domain: &Domain) -> Result<Vec<NodeInfo>, IpcError> {
    use iceoryx2::node::NodeView;
    let cfg = config(domain)?;
    let mut out = Vec::new();
    Node::<Ipc>::list(&cfg, |state| {
        let (view_details, alive) = match &state {
            NodeState::Alive(v) => (v.details().clone(), true),
            NodeState::Dead(v) => (v.details().clone(), false),
            _ => return CallbackProgression::Continue,
        };
        let (name, pid) = match view_details {
            Some(d) => (d.name().to_string(), d.process_id().value() as u32),
            None => (String::new(), 0),
        };
        out.push(NodeInfo { name, pid, alive });
        CallbackProgression::Continue
    })
    .map_err(iox(format!("list the nodes of domain `{domain}`")))?;
    Ok(out)
}

/// Removes what dead nodes of `domain` left behind (their ports, connections, and the services
/// only they held). Returns how many dead nodes were cleaned up.
pub fn remove_dead_nodes(domain: &Domain) -> Result<usize, IpcError> {
    let cfg = config(domain)?;
    let mut dead = Vec::new();
    Node::<Ipc>::list(&cfg, |state| {
        if let NodeState::Dead(v) = state {
            dead.push(v);
        }
        CallbackProgression::Continue
    })
    .map_err(iox(format!("list the nodes of domain `{domain}`")))?;
    let mut cleaned = 0;
    for v in dead {
        if v.try_remove_stale_resources().is_ok() {
            cleaned += 1;
        }
    }
    Ok(cleaned)
}

/// The folders where iceoryx2 keeps the files of a domain: shared memory and its root folder.
pub fn resource_dirs(domain: &Domain) -> Result<Vec<std::path::PathBuf>, IpcError> {
    let cfg = config(domain)?;
    let root = std::path::PathBuf::from(cfg.global.root_path().to_string());
    Ok(vec!["/dev/shm".into(), root.clone(), root.join("services"), root.join("nodes")])
}

/// Deletes every file of `domain` that iceoryx2 left in /dev/shm and in its root folder (node
/// folders that end up empty go too). Call it only once every process of the domain has ended:
/// iceoryx2 keeps a small `…global_mgmt` file per prefix even after a clean exit.
/// Returns the paths removed.
pub fn remove_domain_files(domain: &Domain) -> Result<Vec<std::path::PathBuf>, IpcError> {
    let pre = domain.prefix();
    let mut removed = Vec::new();
    let dirs = resource_dirs(domain)?;
    let visit = |dir: &std::path::Path, removed: &mut Vec<std::path::PathBuf>| {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for e in entries.flatten() {
            let path = e.path();
            let is_file = e.file_type().map(|t| t.is_file()).unwrap_or(false);
            if is_file && e.file_name().to_string_lossy().starts_with(&pre) && std::fs::remove_file(&path).is_ok() {
                removed.push(path);
            }
        }
    };
    for d in &dirs {
        visit(d, &mut removed);
    }
    // Node folders (named by node id) hold prefixed files of their node.
    if let Some(nodes) = dirs.last()
        && let Ok(entries) = std::fs::read_dir(nodes)
    {
        for e in entries.flatten() {
            if e.file_type().map(|t| t.is_dir()).unwrap_or(false) {
                let before = removed.len();
                visit(&e.path(), &mut removed);
                if removed.len() > before {
                    let _ = std::fs::remove_dir(e.path()); // only succeeds when empty
                }
            }
        }
    }
    Ok(removed)
}

/// Held by the one agent process that drives robot `id` of a domain: an exclusive `flock` on
/// `<iceoryx2 root>/<prefix>agent-<id>.lock`, released by the kernel when the process ends, however
/// it ends. The file holds the owner's pid and host, for the message that refuses a second agent
/// (a bridge holds the lock of a robot whose agent runs on another host, naming that one).
#[derive(Debug)]
pub struct AgentLock {
    _file: std::fs::File,
}

/// Who holds an agent lock: the process and the host it runs on.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LockHolder {
    pub pid: u32,
    /// Empty when the lock file names no host.
    pub host: String,
}

impl std::fmt::Display for LockHolder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "pid {}", self.pid)?;
        if !self.host.is_empty() {
            write!(f, " on host {}", self.host)?;
        }
        Ok(())
    }
}

/// This machine's host name (empty if it cannot be read).
pub fn host_name() -> String {
    let mut buf = [0u8; 256];
    // SAFETY: gethostname writes at most buf.len() bytes into our buffer.
    if unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len()) } != 0 {
        return String::new();
    }
    let end = buf.iter().position(|b| *b == 0).unwrap_or(buf.len());
    String::from_utf8_lossy(&buf[..end]).into_owned()
}

/// Takes robot `id`'s lock in `domain` for this process on this host; `Ok(Err(holder))` when
/// someone holds it already.
pub fn lock_agent(domain: &Domain, id: RobotId) -> Result<Result<AgentLock, LockHolder>, IpcError> {
    lock_agent_for(domain, id, &LockHolder { pid: std::process::id(), host: host_name() })
}

/// [`lock_agent`] naming `holder` in the lock file (a bridge, for an agent on another host).
pub fn lock_agent_for(
    domain: &Domain,
    id: RobotId,
    holder: &LockHolder,
) -> Result<Result<AgentLock, LockHolder>, IpcError> {
    use std::io::{Read, Seek, Write};
    use std::os::fd::AsRawFd;
    let root = std::path::PathBuf::from(config(domain)?.global.root_path().to_string());
    let path = root.join(format!("{}agent-{id}.lock", domain.prefix()));
    let shown = path.display().to_string();
    let io = |what: &'static str| {
        let path = shown.clone();
        move |source: std::io::Error| IpcError::File { what, path, source }
    };
    std::fs::create_dir_all(&root).map_err(io("create the folder of"))?;
    let mut file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .map_err(io("open the agent lock file"))?;
    // SAFETY: flock on a file descriptor we own.
    if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } != 0 {
        let mut text = String::new();
        let _ = file.read_to_string(&mut text);
        let mut words = text.split_whitespace();
        let pid = words.next().and_then(|w| w.parse().ok()).unwrap_or(0);
        return Ok(Err(LockHolder { pid, host: words.next().unwrap_or("").to_string() }));
    }
    file.set_len(0).map_err(io("write the agent lock file"))?;
    file.rewind().map_err(io("write the agent lock file"))?;
    write!(file, "{} {}", holder.pid, holder.host).map_err(io("write the agent lock file"))?;
    Ok(Ok(AgentLock { _file: file }))
}

/// Blocks on a waitset until one of its attachments is notified or `timeout` passes: for a process
/// that waits on several sources at once (the bridge); one source waits in its listener
/// ([`crate::listen::wait_on`]).
pub fn wait(waitset: &WaitSet<Ipc>, timeout: Duration) -> Result<Wake, IpcError> {
    let result = waitset
        .wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, timeout)
        .map_err(iox("wait on the waitset"))?;
    Ok(match result {
        // Only SIGINT and SIGTERM end a process; any other interrupting signal (SIGCONT after a
        // pause) is retried by the caller's loop.
        iceoryx2::waitset::WaitSetRunResult::TerminationRequest => Wake::Terminate,
        iceoryx2::waitset::WaitSetRunResult::Interrupt => crate::listen::interrupted(),
        _ => Wake::Ready,
    })
}

/// Attaches `listener` to `waitset` for as long as both live. The guard iceoryx2 returns would
/// detach it when dropped, and it borrows both, which ties up whatever struct owns them; the
/// waitset keeps only the listener's file descriptor, so the guard is leaked instead (one per
/// attachment, for the life of the process) and the attachment ends when the waitset is dropped.
pub fn attach_for_life(waitset: &WaitSet<Ipc>, listener: &Listener<Ipc>) -> Result<(), IpcError> {
    let guard = waitset.attach_notification(listener).map_err(iox("attach a listener to the waitset"))?;
    std::mem::forget(guard);
    Ok(())
}

/// A waitset of this system's service type.
pub fn waitset() -> Result<WaitSet<Ipc>, IpcError> {
    WaitSetBuilder::new().create::<Ipc>().map_err(iox("create a waitset"))
}
