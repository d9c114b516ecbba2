//! The plant and the agents of the benchmark's socket transports: the plant's [`Cycle`] and the
//! agent's [`serve`] loop, the same code as the system's, over a [`SocketPlantBus`] and a
//! [`SocketAgentBus`], each in its own `bench peer` process.

use super::sockets::{Endpoint, Peer, Transport, Wire, socket_dir};
use agents::{AgentBus, AgentError, PaperLaw, Step, serve};
use ipc::Domain;
use ipc::monotonic_ns;
use ipc::{self, JOIN_TIMEOUT, Wake};
use messages::RobotId;
use messages::agent_to_plant::WheelCommand;
use messages::launch_to_plant::Tick;
use messages::plant_to_agent::Sensing;
use messages::plant_to_launch::Frame;
use plant::PlantError;
use plant::bus::PlantBus;
use plant::cycle::Cycle;
use std::time::Duration;

/// Which process of the cycle a `bench-peer` plays.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PeerRole {
    Plant,
    Agent(u32),
}

/// Runs the plant or agent `role` of the run in `domain` with its samples on `transport`; the
/// run's configuration comes from the iceoryx2 blackboard as in the system.
pub fn run_peer(role: PeerRole, domain: &Domain, transport: Transport) -> Result<(), String> {
    match role {
        PeerRole::Plant if transport == Transport::Futex => {
            let (_node, config) = plant::join(domain).map_err(|e| e.to_string())?;
            let bus = super::futex::FutexPlantBus::new(domain, config.robot_count as usize, config.launcher_pid)
                .map_err(|e| e.to_string())?;
            Cycle::new(bus, &config).and_then(|mut c| c.run()).map_err(|e| e.to_string())
        }
        PeerRole::Agent(id) if transport == Transport::Futex => {
            let joined = agents::join(id, domain).map_err(|e| e.to_string())?;
            let bus = super::futex::FutexAgentBus::new(domain, joined.robot, joined.config.launcher_pid)
                .map_err(|e| e.to_string())?;
            serve(joined.robot, &joined.config, &mut PaperLaw::from_config(&joined.config), bus)
                .map_err(|e| e.to_string())
        }
        PeerRole::Plant => {
            let (_node, config) = plant::join(domain).map_err(|e| e.to_string())?;
            let bus = SocketPlantBus::new(domain, transport, config.launcher_pid).map_err(|e| e.to_string())?;
            Cycle::new(bus, &config).and_then(|mut c| c.run()).map_err(|e| e.to_string())
        }
        PeerRole::Agent(id) => {
            let joined = agents::join(id, domain).map_err(|e| e.to_string())?;
            let bus = SocketAgentBus::new(domain, transport, joined.robot, joined.config.launcher_pid)
                .map_err(|e| e.to_string())?;
            serve(joined.robot, &joined.config, &mut PaperLaw::from_config(&joined.config), bus)
                .map_err(|e| e.to_string())
        }
    }
}

/// The plant's end of a socket transport. A command's channel is its sender as the kernel names
/// it (the datagram's source socket, the connection that said hello), whatever robot it names.
/// An agent is there while the last sample sent to it went out and (stream sockets) while its
/// connection is open.
pub struct SocketPlantBus {
    transport: Transport,
    end: Endpoint,
    ticks: Vec<(Tick, u64)>,
    commands: Vec<(RobotId, WheelCommand)>,
    /// Robot i + 1's last sample could not be sent (its socket is gone).
    unreachable: [bool; messages::MAX_ROBOTS],
    launcher_pid: u32,
}

fn plant_err(transport: Transport, what: &'static str) -> impl FnOnce(std::io::Error) -> PlantError {
    move |source| PlantError::Bus { transport: transport.as_str(), what, source }
}

impl SocketPlantBus {
    pub fn new(domain: &Domain, transport: Transport, launcher_pid: u32) -> Result<Self, PlantError> {
        let end = Endpoint::plant(&socket_dir(domain), transport).map_err(plant_err(transport, "bind the plant"))?;
        let unreachable = [false; messages::MAX_ROBOTS];
        Ok(Self { transport, end, ticks: Vec::new(), commands: Vec::new(), unreachable, launcher_pid })
    }

    fn pump(&mut self) -> Result<(), PlantError> {
        let (ticks, commands) = (&mut self.ticks, &mut self.commands);
        self.end
            .drain_from(|from, m| match (from, m) {
                (_, Wire::Tick(t)) => ticks.push((t, monotonic_ns())),
                (Some(Peer::Agent(id)), Wire::Command(c)) => {
                    if let Ok(robot) = RobotId::new(id, messages::MAX_ROBOTS as u32) {
                        commands.push((robot, c));
                    }
                }
                // A command from no agent's socket is no robot's.
                _ => {}
            })
            .map_err(plant_err(self.transport, "receive"))
    }

    /// Robot i + 1's agent is there, as far as this end knows without a system call (datagram
    /// sockets) or from its connection (stream sockets).
    fn fill_present(&self, present: &mut [bool]) {
        for (i, p) in present.iter_mut().enumerate() {
            let connected = self.transport == Transport::Floor || self.end.connected(Peer::Agent(i as u32 + 1));
            *p = connected && !self.unreachable.get(i).copied().unwrap_or(true);
        }
    }
}

impl PlantBus for SocketPlantBus {
    fn wait(&mut self, timeout: Duration) -> Result<Wake, PlantError> {
        if !self.ticks.is_empty() || !self.commands.is_empty() {
            return Ok(Wake::Ready);
        }
        match self.end.wait(timeout) {
            Ok(()) => Ok(Wake::Ready),
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => Ok(Wake::Terminate),
            Err(e) => Err(plant_err(self.transport, "wait")(e)),
        }
    }

    fn take_tick(&mut self) -> Result<Option<(Tick, u64)>, PlantError> {
        self.pump()?;
        Ok(self.ticks.drain(..).next_back())
    }

    fn drain_commands(&mut self, f: &mut dyn FnMut(RobotId, WheelCommand)) -> Result<(), PlantError> {
        self.pump()?;
        for (robot, c) in self.commands.drain(..) {
            f(robot, c);
        }
        Ok(())
    }

    fn send_sensing(&mut self, robot: RobotId, s: Sensing) -> Result<(), PlantError> {
        let to = Peer::Agent(robot.get());
        if !self.end.connected(to) {
            self.pump()?; // a stream agent may have connected since
        }
        // An agent that is not (yet) there misses its sample, as over iceoryx2; the watchdog
        // covers it.
        let sent = self.end.send(to, &Wire::Sensing(s));
        if let Some(u) = self.unreachable.get_mut(robot.index()) {
            *u = sent.is_err();
        }
        Ok(())
    }

    fn send_frame(&mut self, f: &Frame) -> Result<(), PlantError> {
        self.end.send(Peer::Launch, &Wire::Frame(Box::new(*f))).map_err(plant_err(self.transport, "send a frame"))
    }

    fn agents_present(&mut self, present: &mut [bool]) {
        // Stream agents that connected since are taken in (only while some are not yet).
        let all = (1..=present.len() as u32).all(|id| self.end.connected(Peer::Agent(id)));
        if self.transport == Transport::Baseline && !all {
            let _ = self.pump();
        }
        self.fill_present(present);
    }

    fn recheck_agents(&mut self, present: &mut [bool]) {
        // Closed connections go; a datagram agent whose socket file is gone is gone.
        let _ = self.pump();
        self.fill_present(present);
        if self.transport == Transport::Floor {
            for (i, p) in present.iter_mut().enumerate() {
                *p &= self.end.connected(Peer::Agent(i as u32 + 1));
            }
        }
    }

    fn launcher_alive(&self) -> bool {
        ipc::process_alive(self.launcher_pid)
    }
}

/// An agent's end of a socket transport.
pub struct SocketAgentBus {
    transport: Transport,
    end: Endpoint,
    launcher_pid: u32,
}

impl SocketAgentBus {
    pub fn new(domain: &Domain, transport: Transport, robot: RobotId, launcher_pid: u32) -> Result<Self, AgentError> {
        let end = Endpoint::client(&socket_dir(domain), transport, Peer::Agent(robot.get()), JOIN_TIMEOUT)
            .map_err(|source| AgentError::Bus { transport: transport.as_str(), what: "connect", source })?;
        Ok(Self { transport, end, launcher_pid })
    }

    fn err(&self, what: &'static str) -> impl FnOnce(std::io::Error) -> AgentError + use<> {
        let transport = self.transport.as_str();
        move |source| AgentError::Bus { transport, what, source }
    }
}

impl AgentBus for SocketAgentBus {
    fn next(&mut self, timeout: Duration) -> Result<Step, AgentError> {
        match self.end.wait(timeout) {
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => return Ok(Step::Terminate),
            r => r.map_err(self.err("wait"))?,
        }
        let mut latest = None;
        let fail = self.err("receive");
        self.end
            .drain(|m| {
                if let Wire::Sensing(s) = m {
                    latest = Some((s, monotonic_ns()));
                }
            })
            .map_err(fail)?;
        Ok(latest.map_or(Step::Idle, |(s, t)| Step::Sample(s, t)))
    }

    fn send(&mut self, command: WheelCommand) -> Result<(), AgentError> {
        let fail = self.err("send a command");
        self.end.send(Peer::Plant, &Wire::Command(command)).map_err(fail)
    }

    fn launcher_alive(&self) -> bool {
        ipc::process_alive(self.launcher_pid)
    }
}
