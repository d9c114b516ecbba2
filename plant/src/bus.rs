//! What the plant's cycle needs of a transport ([`PlantBus`]), and the system's own: iceoryx2
//! ([`IoxPlantBus`]), which also answers which agents are alive from the domain's node registry,
//! and the external plant model's link to its program ([`IoxModelLink`]).

use crate::error::PlantError;
use crate::models::{ModelFault, StepLink};
use ipc::Domain;
use ipc::monotonic_ns;
use ipc::{self, Channel, EventKind, IpcNode, Sender, Wake};
use messages::RobotId;
use messages::agent_to_plant::WheelCommand;
use messages::launch_to_all::RunConfig;
use messages::launch_to_plant::Tick;
use messages::plant_to_agent::Sensing;
use messages::convert::PlantParams;
use messages::plant_to_launch::Frame;
use messages::plant_to_model::{ModelReply, ModelRequest};
use std::time::{Duration, Instant};

/// The plant's side of the cycle.
pub trait PlantBus {
    /// Blocks until something may have arrived or `timeout` passes.
    fn wait(&mut self, timeout: Duration) -> Result<Wake, PlantError>;
    /// The newest tick received since the last call, with when it was received (ns).
    fn take_tick(&mut self) -> Result<Option<(Tick, u64)>, PlantError>;
    /// Hands every command received to `f`, with the robot whose channel it came on (on a bus
    /// without per-robot channels, the robot it names).
    fn drain_commands(&mut self, f: &mut dyn FnMut(RobotId, WheelCommand)) -> Result<(), PlantError>;
    /// Sends `robot` its sample.
    fn send_sensing(&mut self, robot: RobotId, s: Sensing) -> Result<(), PlantError>;
    fn send_frame(&mut self, f: &Frame) -> Result<(), PlantError>;
    /// Which agents are there to answer a sample sent now (`present[i]` for robot i + 1), as far
    /// as the bus knows cheaply (it runs every lockstep tick: no system call while all are
    /// there). Lockstep waits only for these. By default every agent is (a bus that cannot tell;
    /// then lockstep waits the whole [`LOCKSTEP_COMMAND_TIMEOUT`](crate::cycle::LOCKSTEP_COMMAND_TIMEOUT)
    /// for a dead agent's command, which the conformance suite in `bench` refuses).
    fn agents_present(&mut self, present: &mut [bool]) {
        present.iter_mut().for_each(|p| *p = true);
    }
    /// As [`agents_present`](Self::agents_present), but looking again (a missing command: has its
    /// agent died?).
    fn recheck_agents(&mut self, present: &mut [bool]) {
        self.agents_present(present);
    }
    /// Whether the launcher of the run is still there.
    fn launcher_alive(&self) -> bool;
    /// CLOCK_MONOTONIC now, ns (the deadlines of the cycle are on this clock).
    fn now_ns(&self) -> u64 {
        monotonic_ns()
    }
    /// The link to the run's external plant model program, once (`None`: the run's model is a
    /// built-in one, or this bus has no such link).
    fn model_link(&mut self) -> Option<Box<dyn StepLink>> {
        None
    }
}

/// How often the plant re-reads the node registry while an agent is believed dead, to notice its
/// return. (While all are alive it reads it only when a command is missing: reading the registry
/// costs hundreds of system calls.)
const REFRESH_DEAD: Duration = Duration::from_millis(5);

/// Which agents have a live iceoryx2 node (`agent-<id>`), from the domain's node registry.
struct Liveness {
    domain: Domain,
    /// The run's event kind: the dead agents' ports are removed as ports of this kind.
    kind: EventKind,
    alive: Vec<bool>,
    checked: Instant,
}

impl Liveness {
    fn new(domain: &Domain, kind: EventKind, n: usize) -> Self {
        Self { domain: domain.clone(), kind, alive: vec![true; n], checked: Instant::now() }
    }

    fn refresh_if_due(&mut self) {
        if !self.alive.iter().all(|a| *a) && self.checked.elapsed() >= REFRESH_DEAD {
            self.refresh();
        }
    }

    fn refresh(&mut self) {
        self.checked = Instant::now();
        let Ok(nodes) = ipc::list_nodes(&self.domain) else {
            return;
        };
        self.alive.iter_mut().for_each(|a| *a = false);
        let mut dead = false;
        for node in nodes {
            let Some(id) = node.name.strip_prefix("agent-").and_then(|s| s.parse::<u32>().ok()) else {
                continue;
            };
            if let Ok(robot) = RobotId::new(id, self.alive.len() as u32)
                && node.alive
            {
                self.alive[robot.index()] = true;
            }
            dead |= !node.alive;
        }
        if dead {
            // Remove the dead agents' ports, so that a subscriber count means a live subscriber.
            let _ = ipc::remove_dead_nodes(&self.domain, self.kind);
        }
    }
}

/// The system's transport: iceoryx2 publish-subscribe with events. Ticks and commands notify one
/// event service, so the plant waits on that one listener (no WaitSet).
pub struct IoxPlantBus {
    ticks: ipc::Inbox<Tick>,
    commands: ipc::CommandInbox,
    frames: Sender<Frame>,
    sensing_channels: Vec<Channel<Sensing>>,
    sensing: Vec<Sender<Sensing>>,
    liveness: Liveness,
    launcher_pid: u32,
    /// The external model's link, until the cycle takes it.
    model: Option<IoxModelLink>,
}

impl IoxPlantBus {
    pub fn new(node: &IpcNode, domain: &Domain, config: &RunConfig) -> Result<Self, PlantError> {
        let n = config.robot_count as usize;
        let sensing_channels =
            RobotId::all(n).map(|id| ipc::sensing_channel(node, id)).collect::<Result<Vec<_>, _>>()?;
        let sensing = sensing_channels.iter().map(|c| c.sender()).collect::<Result<Vec<_>, _>>()?;
        // The command listener (which hears the ticks too) before the tick subscriber: whoever
        // sees the subscriber may rely on its first tick being heard.
        let commands = ipc::CommandInbox::new(node, n)?;
        let model = match config.plant_params()? {
            PlantParams::External(_) => Some(IoxModelLink::new(node)?),
            PlantParams::Kinematic | PlantParams::Dynamic(_) => None,
        };
        ipc::catch_termination();
        let bus = Self {
            ticks: ipc::tick_channel(node)?.inbox()?,
            commands,
            frames: ipc::frame_channel(node)?.sender()?,
            sensing_channels,
            sensing,
            liveness: Liveness::new(domain, node.kind(), n),
            launcher_pid: config.launcher_pid,
            model,
        };
        Ok(bus)
    }

    fn fill_present(&self, present: &mut [bool]) {
        for (i, p) in present.iter_mut().enumerate() {
            *p = self.liveness.alive[i] && self.sensing_channels[i].subscribers() > 0;
        }
    }
}

impl PlantBus for IoxPlantBus {
    fn wait(&mut self, timeout: Duration) -> Result<Wake, PlantError> {
        Ok(ipc::wait_on(self.commands.listener(), timeout)?)
    }

    fn take_tick(&mut self) -> Result<Option<(Tick, u64)>, PlantError> {
        let mut tick = None;
        self.ticks.drain(|t| tick = Some((t, monotonic_ns())))?;
        Ok(tick)
    }

    fn drain_commands(&mut self, f: &mut dyn FnMut(RobotId, WheelCommand)) -> Result<(), PlantError> {
        Ok(self.commands.receive_all(f)?)
    }

    fn send_sensing(&mut self, robot: RobotId, s: Sensing) -> Result<(), PlantError> {
        Ok(self.sensing[robot.index()].send(s)?)
    }

    fn send_frame(&mut self, f: &Frame) -> Result<(), PlantError> {
        Ok(self.frames.send_ref(f)?)
    }

    fn agents_present(&mut self, present: &mut [bool]) {
        // A robot seen without its agent whose sensing has a subscriber again (a restarted
        // agent, which the launcher waits for in lockstep): look now, so that the agent counts
        // from the first tick it is there, not from when the timer says (a lockstep run with
        // restarts is then the same run every time).
        let back = (0..self.liveness.alive.len())
            .any(|i| !self.liveness.alive[i] && self.sensing_channels[i].subscribers() > 0);
        if back {
            self.liveness.refresh()
        } else {
            self.liveness.refresh_if_due()
        }
        self.fill_present(present);
    }

    fn recheck_agents(&mut self, present: &mut [bool]) {
        self.liveness.refresh();
        self.fill_present(present);
    }

    fn launcher_alive(&self) -> bool {
        ipc::process_alive(self.launcher_pid)
    }

    fn model_link(&mut self) -> Option<Box<dyn StepLink>> {
        self.model.take().map(|l| Box::new(l) as Box<dyn StepLink>)
    }
}

/// The plant's iceoryx2 end of the exchange with an external model program: it publishes each
/// step's request on `formation/model/request` and waits on `formation/model/reply`.
pub struct IoxModelLink {
    requests: Sender<ModelRequest>,
    replies: ipc::Receiver<ModelReply>,
}

impl IoxModelLink {
    pub fn new(node: &IpcNode) -> Result<Self, PlantError> {
        let replies = ipc::model_reply_channel(node)?.receiver()?;
        let requests = ipc::model_request_channel(node)?.sender()?;
        Ok(Self { requests, replies })
    }
}

impl StepLink for IoxModelLink {
    fn exchange(&mut self, request: &ModelRequest, timeout: Duration) -> Result<Option<ModelReply>, ModelFault> {
        let tick = request.tick;
        let link = |e: ipc::IpcError| ModelFault::Link { tick, why: e.to_string() };
        self.requests.send(*request).map_err(link)?;
        let deadline = Instant::now() + timeout;
        loop {
            // The first reply that came counts, whatever it says (a stale or unsolicited one
            // is refused by its tick).
            let mut first = None;
            self.replies.receive_all(|r| first = first.or(Some(r))).map_err(link)?;
            if first.is_some() {
                return Ok(first);
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(None);
            }
            if ipc::wait_on(self.replies.listener(), deadline - now).map_err(link)? == Wake::Terminate {
                return Err(ModelFault::Interrupted);
            }
        }
    }

    fn stop(&mut self, tick: u64) {
        let _ = self.requests.send(ModelRequest { tick, stop: 1, ..ModelRequest::default() });
    }
}
