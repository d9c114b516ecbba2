//! What the plant's cycle needs of a transport, over iceoryx2 (the system) and over the
//! benchmark's sockets.

use crate::PlantError;
use shared::clock::monotonic_ns;
use shared::ipc::{self, Channel, Ipc, Receiver, Sender, Wake};
use shared::messages::agent_to_plant::WheelCommand;
use shared::messages::launch_to_all::RunConfig;
use shared::messages::launch_to_plant::Tick;
use shared::messages::plant_to_agent::Sensing;
use shared::messages::plant_to_launch::Frame;
use shared::sockets::{Endpoint, Peer, Transport, Wire, socket_dir};
use std::time::Duration;

/// The plant's side of the cycle.
pub trait PlantBus {
    /// Blocks until something may have arrived or `timeout` passes.
    fn wait(&mut self, timeout: Duration) -> Result<Wake, PlantError>;
    /// The newest tick received since the last call, with when it was received (ns).
    fn take_tick(&mut self) -> Result<Option<(Tick, u64)>, PlantError>;
    /// Hands every command received to `f`.
    fn drain_commands(&mut self, f: &mut dyn FnMut(WheelCommand)) -> Result<(), PlantError>;
    /// Sends robot `index + 1` its sample.
    fn send_sensing(&mut self, index: usize, s: Sensing) -> Result<(), PlantError>;
    fn send_frame(&mut self, f: &Frame) -> Result<(), PlantError>;
    /// Whether the agent of robot `index + 1` receives what is sent to it now.
    fn agent_connected(&self, index: usize) -> bool;
}

/// The system's transport: iceoryx2 publish-subscribe with events, waited on with a WaitSet.
pub struct IoxBus {
    ticks: Receiver<Tick>,
    commands: Receiver<WheelCommand>,
    frames: Sender<Frame>,
    sensing_channels: Vec<Channel<Sensing>>,
    sensing: Vec<Sender<Sensing>>,
    waitset: iceoryx2::prelude::WaitSet<Ipc>,
}

impl IoxBus {
    pub fn new(node: &iceoryx2::prelude::Node<Ipc>, config: &RunConfig) -> Result<Self, PlantError> {
        let sensing_channels =
            (1..=config.robot_count).map(|id| ipc::sensing_channel(node, id)).collect::<Result<Vec<_>, _>>()?;
        let sensing = sensing_channels.iter().map(|c| c.sender()).collect::<Result<Vec<_>, _>>()?;
        let bus = Self {
            ticks: ipc::tick_channel(node)?.receiver()?,
            commands: ipc::command_channel(node)?.receiver()?,
            frames: ipc::frame_channel(node)?.sender()?,
            sensing_channels,
            sensing,
            waitset: ipc::waitset()?,
        };
        ipc::attach_for_life(&bus.waitset, bus.ticks.listener())?;
        ipc::attach_for_life(&bus.waitset, bus.commands.listener())?;
        Ok(bus)
    }
}

impl PlantBus for IoxBus {
    fn wait(&mut self, timeout: Duration) -> Result<Wake, PlantError> {
        Ok(ipc::wait(&self.waitset, timeout)?)
    }

    fn take_tick(&mut self) -> Result<Option<(Tick, u64)>, PlantError> {
        let mut tick = None;
        self.ticks.drain(|t| tick = Some((t, monotonic_ns())))?;
        Ok(tick)
    }

    fn drain_commands(&mut self, f: &mut dyn FnMut(WheelCommand)) -> Result<(), PlantError> {
        Ok(self.commands.drain(f)?)
    }

    fn send_sensing(&mut self, index: usize, s: Sensing) -> Result<(), PlantError> {
        Ok(self.sensing[index].send(s)?)
    }

    fn send_frame(&mut self, f: &Frame) -> Result<(), PlantError> {
        Ok(self.frames.send(*f)?)
    }

    fn agent_connected(&self, index: usize) -> bool {
        self.sensing_channels[index].subscribers() > 0
    }
}

/// The benchmark's socket transports (`baseline`, `floor`).
pub struct SocketBus {
    transport: Transport,
    end: Endpoint,
    ticks: Vec<(Tick, u64)>,
    commands: Vec<WheelCommand>,
}

impl SocketBus {
    pub fn new(domain: &str, transport: Transport) -> Result<Self, PlantError> {
        let end = Endpoint::plant(&socket_dir(domain), transport).map_err(|e| sock(transport, e))?;
        Ok(Self { transport, end, ticks: Vec::new(), commands: Vec::new() })
    }

    fn pump(&mut self) -> Result<(), PlantError> {
        let (ticks, commands) = (&mut self.ticks, &mut self.commands);
        self.end
            .drain(|m| match m {
                Wire::Tick(t) => ticks.push((t, monotonic_ns())),
                Wire::Command(c) => commands.push(c),
                _ => {}
            })
            .map_err(|e| sock(self.transport, e))
    }
}

fn sock(t: Transport, e: std::io::Error) -> PlantError {
    PlantError::Socket { transport: t.as_str(), message: e.to_string() }
}

impl PlantBus for SocketBus {
    fn wait(&mut self, timeout: Duration) -> Result<Wake, PlantError> {
        if !self.ticks.is_empty() || !self.commands.is_empty() {
            return Ok(Wake::Ready);
        }
        match self.end.wait(timeout) {
            Ok(()) => Ok(Wake::Ready),
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => Ok(Wake::Terminate),
            Err(e) => Err(sock(self.transport, e)),
        }
    }

    fn take_tick(&mut self) -> Result<Option<(Tick, u64)>, PlantError> {
        self.pump()?;
        Ok(self.ticks.drain(..).next_back())
    }

    fn drain_commands(&mut self, f: &mut dyn FnMut(WheelCommand)) -> Result<(), PlantError> {
        self.pump()?;
        self.commands.drain(..).for_each(f);
        Ok(())
    }

    fn send_sensing(&mut self, index: usize, s: Sensing) -> Result<(), PlantError> {
        let to = Peer::Agent(index as u32 + 1);
        if !self.end.connected(to) {
            self.pump()?; // a stream agent may have connected since
        }
        // An agent that is not (yet) there misses its sample, as over iceoryx2; the watchdog
        // covers it.
        let _ = self.end.send(to, &Wire::Sensing(s));
        Ok(())
    }

    fn send_frame(&mut self, f: &Frame) -> Result<(), PlantError> {
        self.end.send(Peer::Launch, &Wire::Frame(Box::new(*f))).map_err(|e| sock(self.transport, e))
    }

    fn agent_connected(&self, index: usize) -> bool {
        self.end.connected(Peer::Agent(index as u32 + 1))
    }
}
