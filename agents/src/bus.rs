//! What the agent's loop needs of a transport ([`AgentBus`]), and the system's own: iceoryx2
//! ([`IoxAgentBus`]).

use crate::error::AgentError;
use ipc::monotonic_ns;
use ipc::{self, IpcNode, Receiver, Sender, Wake};
use messages::RobotId;
use messages::agent_to_plant::WheelCommand;
use messages::plant_to_agent::Sensing;
use std::time::Duration;

/// What one wait of the agent brought.
// Returned once per tick by value; boxing the sample would allocate per tick.
#[allow(clippy::large_enum_variant)]
pub enum Step {
    /// The newest sensing sample, with when it was received (CLOCK_MONOTONIC ns).
    Sample(Sensing, u64),
    /// Nothing yet.
    Idle,
    /// SIGINT or SIGTERM.
    Terminate,
}

/// The agent's side of the cycle.
pub trait AgentBus {
    /// Waits up to `timeout` for samples and returns the newest.
    fn next(&mut self, timeout: Duration) -> Result<Step, AgentError>;
    /// Sends a command to the plant.
    fn send(&mut self, command: WheelCommand) -> Result<(), AgentError>;
    /// Whether the launcher of the run is still there.
    fn launcher_alive(&self) -> bool;
}

/// The system's transport: the robot's sensing subscriber (waited on with its own listener: one
/// source, so no WaitSet) and a command publisher.
pub struct IoxAgentBus {
    commands: Sender<WheelCommand>,
    sensing: Receiver<Sensing>,
    launcher_pid: u32,
}

impl IoxAgentBus {
    pub fn new(node: &IpcNode, robot: RobotId, launcher_pid: u32) -> Result<Self, AgentError> {
        // The publisher first: once the plant sees our subscriber it expects our commands.
        let commands = ipc::command_channel(node, robot)?.sender()?;
        let sensing = ipc::sensing_channel(node, robot)?.receiver()?;
        ipc::catch_termination();
        Ok(Self { commands, sensing, launcher_pid })
    }
}

impl AgentBus for IoxAgentBus {
    fn next(&mut self, timeout: Duration) -> Result<Step, AgentError> {
        if ipc::wait_on(self.sensing.listener(), timeout)? == Wake::Terminate {
            return Ok(Step::Terminate);
        }
        let mut latest: Option<(Sensing, u64)> = None;
        self.sensing.receive_all(|s| latest = Some((s, monotonic_ns())))?;
        Ok(latest.map_or(Step::Idle, |(s, t)| Step::Sample(s, t)))
    }

    fn send(&mut self, command: WheelCommand) -> Result<(), AgentError> {
        Ok(self.commands.send(command)?)
    }

    fn launcher_alive(&self) -> bool {
        ipc::process_alive(self.launcher_pid)
    }
}
