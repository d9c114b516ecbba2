//! An agent's whole life over iceoryx2, for any [`Controller`]: join the run, take the robot's
//! lock, read the run's parameters from the blackboard, answer every newest sample, obey the stop,
//! outlive pauses, end with the launcher or at SIGINT/SIGTERM.

use crate::bus::{AgentBus, IoxAgentBus, Step};
use crate::fault::Fault;
use crate::controller::Controller;
use crate::error::AgentError;
use ipc::{self, AgentLock, Domain, EventKind, IpcNode, JOIN_TIMEOUT, monotonic_ns};
use messages::RobotId;
use messages::agent_to_plant::WheelCommand;
use messages::launch_to_all::RunConfig;
use std::time::Duration;

/// An agent that has joined its run: its node, the run's configuration and its robot's lock.
pub struct Joined {
    pub robot: RobotId,
    /// Of the run's event kind (an agent speaks both).
    pub node: IpcNode,
    pub config: RunConfig,
    /// Held for the life of the agent: no second controller drives this robot.
    pub lock: AgentLock,
}

/// Joins the run in `domain` as agent `id`: reads the run's configuration (waiting up to
/// [`JOIN_TIMEOUT`]), checks the id, and takes the robot's lock.
pub fn join(id: u32, domain: &Domain) -> Result<Joined, AgentError> {
    let (node, config) = ipc::join(domain, &format!("agent-{id}"), JOIN_TIMEOUT, &EventKind::ALL, "")?
        .ok_or_else(|| AgentError::NoRun { domain: domain.clone(), waited: JOIN_TIMEOUT })?;
    let robot = RobotId::new(id, config.robot_count).map_err(|e| AgentError::UnknownId {
        id,
        domain: domain.clone(),
        count: e.count,
    })?;
    let lock = ipc::lock_agent(domain, robot)?.map_err(|holder| AgentError::Duplicate {
        id: robot,
        domain: domain.clone(),
        holder,
    })?;
    Ok(Joined { robot, node, config, lock })
}

/// Runs agent `id` in `domain` with the controller `make` builds from the run's parameters, until
/// the run ends, the launcher disappears, or SIGINT/SIGTERM; with `fault`, misbehaves from its
/// tick on (fault injection).
pub fn run<C: Controller>(
    id: u32,
    domain: &Domain,
    fault: Option<Fault>,
    make: impl FnOnce(&RunConfig) -> C,
) -> Result<(), AgentError> {
    // Under `--rt-priority`: no page fault on a tick (the launcher says it once if this fails).
    let _ = ipc::realtime::lock_memory_if_fifo();
    let ran = drive(id, domain, fault, make);
    // Every iceoryx2 object of ours is gone: an agent that found no run leaves nothing behind.
    if matches!(ran, Err(AgentError::NoRun { .. })) && ipc::leave_without_a_run(domain) {
        return Ok(());
    }
    ran
}

fn drive<C: Controller>(
    id: u32,
    domain: &Domain,
    fault: Option<Fault>,
    make: impl FnOnce(&RunConfig) -> C,
) -> Result<(), AgentError> {
    let joined = join(id, domain)?;
    let bus = IoxAgentBus::new(&joined.node, joined.robot, joined.config.launcher_pid)?;
    let mut controller = make(&joined.config);
    let config = joined.config;
    match fault {
        None => serve(joined.robot, &config, &mut controller, bus),
        Some(f) => serve(joined.robot, &config, &mut controller, Faulty { bus, fault: f, robots: config.robot_count }),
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

/// The agent's loop over any bus: answer every newest sample with the controller's command.
pub fn serve<B: AgentBus, C: Controller + ?Sized>(
    robot: RobotId,
    config: &RunConfig,
    controller: &mut C,
    mut bus: B,
) -> Result<(), AgentError> {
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
        let wheels = controller.command(&sample, config);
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
