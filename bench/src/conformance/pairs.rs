//! The transports under test, each a [`BusPair`]: iceoryx2 (the system's own ends) with socket
//! and with futex events, the socket `baseline` and `floor`, the futex board, and the in-memory
//! network.

use super::{BusPair, LauncherEnd};
use crate::futex::{FutexAgentBus, FutexLink, FutexPlantBus, board_path, remove_board};
use crate::peers::{SocketAgentBus, SocketPlantBus};
use crate::sockets::{Endpoint, Peer, Transport, Wire, socket_dir};
use agents::{AgentBus, AgentError, IoxAgentBus, Step};
use ipc::{Domain, EventKind, IpcNode, Wake};
use launch::run::tick_link::{Awaited, IoxTickLink, TickLink};
use messages::RobotId;
use messages::agent_to_plant::WheelCommand;
use messages::launch_to_all::RunConfig;
use messages::launch_to_plant::Tick;
use messages::plant_to_agent::Sensing;
use messages::plant_to_launch::Frame;
use plant::PlantError;
use plant::bus::{IoxPlantBus, PlantBus};
use plant::testing::{MemAgentBus, MemBus, MemLauncher, MemNet};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// A bus and what must outlive it (its iceoryx2 node), dropped after it.
pub struct Kept<B> {
    bus: B,
    _node: IpcNode,
}

impl<B: PlantBus> PlantBus for Kept<B> {
    fn wait(&mut self, timeout: Duration) -> Result<Wake, PlantError> {
        self.bus.wait(timeout)
    }
    fn take_tick(&mut self) -> Result<Option<(Tick, u64)>, PlantError> {
        self.bus.take_tick()
    }
    fn drain_commands(&mut self, f: &mut dyn FnMut(RobotId, WheelCommand)) -> Result<(), PlantError> {
        self.bus.drain_commands(f)
    }
    fn send_sensing(&mut self, robot: RobotId, s: Sensing) -> Result<(), PlantError> {
        self.bus.send_sensing(robot, s)
    }
    fn send_frame(&mut self, f: &Frame) -> Result<(), PlantError> {
        self.bus.send_frame(f)
    }
    fn agents_present(&mut self, present: &mut [bool]) {
        self.bus.agents_present(present);
    }
    fn recheck_agents(&mut self, present: &mut [bool]) {
        self.bus.recheck_agents(present);
    }
    fn launcher_alive(&self) -> bool {
        self.bus.launcher_alive()
    }
    fn now_ns(&self) -> u64 {
        self.bus.now_ns()
    }
}

impl<B: AgentBus> AgentBus for Kept<B> {
    fn next(&mut self, timeout: Duration) -> Result<Step, AgentError> {
        self.bus.next(timeout)
    }
    fn send(&mut self, command: WheelCommand) -> Result<(), AgentError> {
        self.bus.send(command)
    }
    fn launcher_alive(&self) -> bool {
        self.bus.launcher_alive()
    }
}

/// iceoryx2: the plant's and the agents' own ends, each with its node (`plant`, `agent-<id>`,
/// `launch`) in a domain of the case's own; with socket events, or with futex events (`FUTEX`).
pub struct Iceoryx2<const FUTEX: bool> {
    domain: Domain,
    config: RunConfig,
}

impl<const FUTEX: bool> Iceoryx2<FUTEX> {
    const EVENTS: EventKind = if FUTEX { EventKind::Futex } else { EventKind::Socket };
}

impl LauncherEnd for Kept<IoxTickLink> {
    fn send_tick(&mut self, tick: Tick) {
        self.bus.send_tick(tick).expect("send a tick");
    }
    fn await_frame(&mut self, k: u64, limit: Duration) -> Option<Frame> {
        match self.bus.await_frame(k, limit, || Ok(false)).expect("await a frame") {
            Awaited::Frame { frame, .. } => Some(frame),
            Awaited::TimedOut | Awaited::Interrupted => None,
        }
    }
}

impl<const FUTEX: bool> BusPair for Iceoryx2<FUTEX> {
    const NAME: &'static str = if FUTEX { "ioxfx" } else { "iox" };
    type Launcher = Kept<IoxTickLink>;
    type Plant = Kept<IoxPlantBus>;
    type Agent = Kept<IoxAgentBus>;

    fn new(name: &str, config: &RunConfig) -> Self {
        let config = RunConfig { event_kind: Self::EVENTS.code(), ..*config };
        Self { domain: Domain::new(name).expect("a valid domain"), config }
    }

    fn launcher(&self) -> Self::Launcher {
        let node = ipc::node(&self.domain, "launch", Self::EVENTS).expect("the launcher's node");
        let ticks = ipc::tick_channel(&node).and_then(|c| c.sender()).expect("the tick sender");
        let frames = ipc::frame_channel(&node).and_then(|c| c.receiver()).expect("the frame receiver");
        Kept { bus: IoxTickLink::new(ticks, frames).expect("the tick link"), _node: node }
    }

    fn plant(&self) -> Self::Plant {
        let node = ipc::node(&self.domain, "plant", Self::EVENTS).expect("the plant's node");
        Kept { bus: IoxPlantBus::new(&node, &self.domain, &self.config).expect("the plant's bus"), _node: node }
    }

    fn agent(&self, robot: RobotId) -> Self::Agent {
        let node = ipc::node(&self.domain, &format!("agent-{robot}"), Self::EVENTS).expect("the agent's node");
        let bus = IoxAgentBus::new(&node, robot, self.config.launcher_pid).expect("the agent's bus");
        Kept { bus, _node: node }
    }

    fn stale(&self) -> Vec<String> {
        let nodes = ipc::list_nodes(&self.domain).expect("list the domain's nodes");
        nodes.into_iter().map(|n| format!("node `{}` (alive: {})", n.name, n.alive)).collect()
    }

    fn clean_up(&self) {
        let _ = ipc::remove_dead_nodes(&self.domain, Self::EVENTS);
        let _ = ipc::remove_domain_files(&self.domain);
    }

    fn remains(&self) -> Vec<String> {
        let prefix = self.domain.prefix();
        let mut left = self.stale();
        for dir in ipc::resource_dirs(&self.domain).expect("the domain's folders") {
            let Ok(entries) = std::fs::read_dir(&dir) else { continue };
            for e in entries.flatten() {
                if e.file_name().to_string_lossy().starts_with(&prefix) {
                    left.push(e.path().display().to_string());
                }
            }
        }
        left
    }
}

/// The launcher's end of a socket transport.
pub struct SocketLauncher(Endpoint);

impl LauncherEnd for SocketLauncher {
    fn send_tick(&mut self, tick: Tick) {
        self.0.send(Peer::Plant, &Wire::Tick(tick)).expect("send a tick");
    }

    fn await_frame(&mut self, k: u64, limit: Duration) -> Option<Frame> {
        let until = Instant::now() + limit;
        loop {
            let mut got = None;
            self.0
                .drain(|m| {
                    if let Wire::Frame(f) = m
                        && f.tick == k
                    {
                        got = Some(*f);
                    }
                })
                .expect("receive frames");
            if got.is_some() {
                return got;
            }
            let left = until.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return None;
            }
            self.0.wait(left).expect("wait for a frame");
        }
    }
}

/// A socket transport in a folder of the case's own.
pub struct Sockets<const FLOOR: bool> {
    domain: Domain,
    launcher_pid: u32,
}

/// Unix stream sockets, length-prefixed bincode.
pub type Baseline = Sockets<false>;
/// Unix datagram sockets, raw bytes.
pub type Floor = Sockets<true>;

impl<const FLOOR: bool> Sockets<FLOOR> {
    const TRANSPORT: Transport = if FLOOR { Transport::Floor } else { Transport::Baseline };

    fn dir(&self) -> PathBuf {
        socket_dir(&self.domain)
    }
}

impl<const FLOOR: bool> BusPair for Sockets<FLOOR> {
    const NAME: &'static str = if FLOOR { "floor" } else { "base" };
    type Launcher = SocketLauncher;
    type Plant = SocketPlantBus;
    type Agent = SocketAgentBus;

    fn new(name: &str, config: &RunConfig) -> Self {
        Self { domain: Domain::new(name).expect("a valid domain"), launcher_pid: config.launcher_pid }
    }

    fn launcher(&self) -> SocketLauncher {
        let end = Endpoint::client(&self.dir(), Self::TRANSPORT, Peer::Launch, Duration::from_secs(10));
        SocketLauncher(end.expect("the launcher's socket"))
    }

    fn plant(&self) -> SocketPlantBus {
        SocketPlantBus::new(&self.domain, Self::TRANSPORT, self.launcher_pid).expect("the plant's socket")
    }

    fn agent(&self, robot: RobotId) -> SocketAgentBus {
        SocketAgentBus::new(&self.domain, Self::TRANSPORT, robot, self.launcher_pid).expect("the agent's socket")
    }

    fn stale(&self) -> Vec<String> {
        let Ok(entries) = std::fs::read_dir(self.dir()) else { return Vec::new() };
        entries.flatten().map(|e| e.path().display().to_string()).collect()
    }

    fn clean_up(&self) {
        let _ = std::fs::remove_dir_all(self.dir());
    }

    fn remains(&self) -> Vec<String> {
        let dir = self.dir();
        if dir.exists() { vec![dir.display().to_string()] } else { Vec::new() }
    }
}

/// The futex board of the case's own domain.
pub struct Futex {
    domain: Domain,
    config: RunConfig,
}

impl LauncherEnd for FutexLink {
    fn send_tick(&mut self, tick: Tick) {
        assert!(FutexLink::send_tick(self, tick), "the tick ring is full");
    }
    fn await_frame(&mut self, k: u64, limit: Duration) -> Option<Frame> {
        FutexLink::await_frame(self, k, limit).ok().flatten().map(|(f, _)| f)
    }
}

impl BusPair for Futex {
    const NAME: &'static str = "futex";
    type Launcher = FutexLink;
    type Plant = FutexPlantBus;
    type Agent = FutexAgentBus;

    fn new(name: &str, config: &RunConfig) -> Self {
        Self { domain: Domain::new(name).expect("a valid domain"), config: *config }
    }

    fn launcher(&self) -> FutexLink {
        FutexLink::create(&self.domain).expect("the board")
    }

    fn plant(&self) -> FutexPlantBus {
        let n = self.config.robot_count as usize;
        FutexPlantBus::new(&self.domain, n, self.config.launcher_pid).expect("the plant's end of the board")
    }

    fn agent(&self, robot: RobotId) -> FutexAgentBus {
        FutexAgentBus::new(&self.domain, robot, self.config.launcher_pid).expect("the agent's end of the board")
    }

    fn stale(&self) -> Vec<String> {
        Vec::new() // the board is the launcher's, removed with the place
    }

    fn clean_up(&self) {
        remove_board(&self.domain);
    }

    fn remains(&self) -> Vec<String> {
        let path = board_path(&self.domain);
        if path.exists() { vec![path.display().to_string()] } else { Vec::new() }
    }
}

/// The in-memory network.
pub struct InMemory(MemNet);

impl LauncherEnd for MemLauncher {
    fn send_tick(&mut self, tick: Tick) {
        MemLauncher::send_tick(self, tick);
    }
    fn await_frame(&mut self, k: u64, limit: Duration) -> Option<Frame> {
        MemLauncher::await_frame(self, k, limit)
    }
}

impl BusPair for InMemory {
    const NAME: &'static str = "mem";
    type Launcher = MemLauncher;
    type Plant = MemBus;
    type Agent = MemAgentBus;

    fn new(_name: &str, config: &RunConfig) -> Self {
        Self(MemNet::new(config.robot_count as usize))
    }

    fn launcher(&self) -> MemLauncher {
        self.0.launcher()
    }

    fn plant(&self) -> MemBus {
        self.0.plant()
    }

    fn agent(&self, robot: RobotId) -> MemAgentBus {
        self.0.agent(robot)
    }

    fn stale(&self) -> Vec<String> {
        match self.0.open_ends() {
            0 => Vec::new(),
            n => vec![format!("{n} ends still open")],
        }
    }

    fn clean_up(&self) {}

    fn remains(&self) -> Vec<String> {
        self.stale()
    }
}
