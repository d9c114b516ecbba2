//! The agent: robot i's controller. It joins a running system knowing only its robot id and the
//! domain, takes the run's parameters from the launcher's blackboard, and answers every sensing
//! sample of its robot with a wheel command (Algorithm 1 of the paper). [`serve`] is that loop
//! over any [`bus::AgentBus`]; [`run`] runs it over iceoryx2.

pub mod bus;
pub mod fault;

use nalgebra::Vector2;
use shared::clock::monotonic_ns;
use shared::control::{LawParams, NeighbourSense, algorithm1};
use shared::ids::{Domain, RobotId};
use shared::ipc::{self, AgentLock, Ipc, IpcError, JOIN_TIMEOUT};
use shared::kinematics::DiffDrive;
use shared::messages::agent_to_plant::WheelCommand;
use shared::messages::launch_to_all::RunConfig;
use shared::messages::plant_to_agent::Sensing;
use shared::messages::{Pose, WheelSpeeds};
use shared::sensor::{SensorFrame, to_world};
use std::time::Duration;

pub use bus::{AgentBus, IoxAgentBus, Step};
pub use fault::{Fault, FaultKind};

/// Why an agent stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error("no run is live in domain `{domain}` (waited {waited:?} for its launcher)")]
    NoRun { domain: Domain, waited: Duration },
    #[error("`--id {id}`: the run in domain `{domain}` has robots 1 to {count}")]
    UnknownId { id: u32, domain: Domain, count: u32 },
    #[error(
        "agent {id} is already running in domain `{domain}` ({holder}); two controllers must never drive one robot"
    )]
    Duplicate { id: RobotId, domain: Domain, holder: ipc::LockHolder },
    /// A bus other than iceoryx2 failed (the benchmark's transports).
    #[error("{transport} transport: cannot {what}: {source}")]
    Transport {
        transport: &'static str,
        what: &'static str,
        #[source]
        source: std::io::Error,
    },
}

/// The controller's parameters, from the run's configuration.
#[derive(Debug, Clone, Copy)]
pub struct Controller {
    pub law: LawParams,
    pub robot: DiffDrive,
}

impl Controller {
    pub fn from_config(config: &RunConfig) -> Self {
        Self {
            law: LawParams { gain: config.gain, velocity_mps: Vector2::from(config.velocity_mps) },
            robot: DiffDrive::from_config(config),
        }
    }

    /// The wheel command for one sensing sample. Outside the law's domain (a neighbour's control
    /// point on top of this robot's, or a non-finite reading) the robot stops.
    pub fn command(&self, sensing: &Sensing) -> Result<WheelSpeeds, shared::control::ControlError> {
        let mut buf = [NeighbourSense { id: 0, displacement_m: Vector2::zeros(), desired_distance_m: 0.0 };
            shared::MAX_NEIGHBOURS];
        let neighbours = sensing.neighbours();
        // A body-frame reading is rotated into the world frame with the heading the robot
        // believes it has, which also steers the transform to wheel speeds ([sensing]).
        let frame = SensorFrame::from_u8(sensing.frame);
        let pose = match frame {
            SensorFrame::Body => Pose { theta_rad: sensing.heading_rad, ..sensing.pose },
            SensorFrame::World => sensing.pose,
        };
        for (slot, n) in buf.iter_mut().zip(neighbours) {
            *slot = NeighbourSense {
                id: n.id,
                displacement_m: to_world(frame, pose.theta_rad, Vector2::from(n.displacement_m)),
                desired_distance_m: n.desired_distance_m,
            };
        }
        algorithm1(&pose, &buf[..neighbours.len()], &self.law, &self.robot)
    }
}

/// An agent that has joined its run: its node, the run's configuration and its robot's lock.
pub struct Joined {
    pub robot: RobotId,
    pub node: iceoryx2::prelude::Node<Ipc>,
    pub config: RunConfig,
    /// Held for the life of the agent: no second controller drives this robot.
    pub lock: AgentLock,
}

/// Joins the run in `domain` as agent `id`: reads the run's configuration (waiting up to
/// [`JOIN_TIMEOUT`]), checks the id, and takes the robot's lock.
pub fn join(id: u32, domain: &Domain) -> Result<Joined, AgentError> {
    let node = ipc::node(domain, &format!("agent-{id}"))?;
    let config = ipc::read_config(&node, JOIN_TIMEOUT)?
        .ok_or_else(|| AgentError::NoRun { domain: domain.clone(), waited: JOIN_TIMEOUT })?;
    let robot = RobotId::new(id, config.robot_count).map_err(|e| AgentError::UnknownId {
        id,
        domain: domain.clone(),
        count: e.count,
    })?;
    let lock = ipc::lock_agent(domain, robot)?
        .map_err(|holder| AgentError::Duplicate { id: robot, domain: domain.clone(), holder })?;
    Ok(Joined { robot, node, config, lock })
}

/// Runs agent `id` in `domain` until the run ends, the launcher disappears, or SIGINT/SIGTERM;
/// with `fault`, misbehaves from its tick on (fault injection).
pub fn run(id: u32, domain: &Domain, fault: Option<Fault>) -> Result<(), AgentError> {
    let joined = join(id, domain)?;
    let bus = IoxAgentBus::new(&joined.node, joined.robot, joined.config.launcher_pid)?;
    let controller = Controller::from_config(&joined.config);
    match fault {
        None => serve(joined.robot, &controller, bus),
        Some(f) => serve(joined.robot, &controller, Faulty { bus, fault: f, robots: joined.config.robot_count }),
    }
}

/// A bus whose commands go out through a [`Fault`].
struct Faulty<B> {
    bus: B,
    fault: Fault,
    robots: u32,
}

impl<B: AgentBus> AgentBus for Faulty<B> {
    fn next(&mut self, timeout: Duration) -> Result<Step, AgentError> {
        self.bus.next(timeout)
    }

    fn send(&mut self, command: WheelCommand) -> Result<(), AgentError> {
        self.bus.send(self.fault.apply(command, self.robots))
    }

    fn launcher_alive(&self) -> bool {
        self.bus.launcher_alive()
    }
}

/// How long the agent waits for a sample before it checks that its launcher is still there.
const IDLE_CHECK: Duration = Duration::from_millis(500);

/// The agent's loop over any bus: answer every newest sample with a command.
pub fn serve<B: AgentBus>(robot: RobotId, controller: &Controller, mut bus: B) -> Result<(), AgentError> {
    loop {
        let (sample, received_ns) = match bus.next(IDLE_CHECK)? {
            Step::Terminate => return Ok(()),
            Step::Idle if bus.launcher_alive() => continue,
            Step::Idle => return Ok(()),
            Step::Sample(s, t) => (s, t),
        };
        if sample.stop != 0 {
            return Ok(());
        }
        let wheels = controller.command(&sample).unwrap_or_else(|e| {
            eprintln!("agent {robot}: tick {}: {e}; stopping the robot", sample.tick);
            WheelSpeeds::ZERO
        });
        bus.send(WheelCommand {
            tick: sample.tick,
            robot_id: robot.get(),
            _reserved: 0,
            wheels,
            sensing_sent_ns: sample.sent_ns,
            sensing_received_ns: received_ns,
            sent_ns: monotonic_ns(),
        })?;
    }
}
