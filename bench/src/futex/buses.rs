//! The plant's and an agent's end of the `futex_floor` transport: [`PlantBus`] and [`AgentBus`]
//! over the shared board, so that the system's own `Cycle` and `serve` run on it.

use super::{Mapped, PLANT};
use agents::{AgentBus, AgentError, Step};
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
use std::time::Duration;

const NAME: &str = "futex_floor";

/// The plant's end: ticks and commands in (one doorbell), sensing and frames out.
pub struct FutexPlantBus {
    map: Mapped,
    robots: usize,
    launcher_pid: u32,
}

impl FutexPlantBus {
    pub fn new(domain: &Domain, robots: usize, launcher_pid: u32) -> Result<Self, PlantError> {
        let map = Mapped::open(domain, JOIN_TIMEOUT).map_err(|source| PlantError::Bus {
            transport: NAME,
            what: "map the board",
            source,
        })?;
        ipc::catch_termination();
        map.set_ready(PLANT);
        Ok(Self { map, robots: robots.min(messages::MAX_ROBOTS), launcher_pid })
    }

    fn pending(&self) -> bool {
        let b = self.map.board();
        !b.ticks.is_empty() || b.commands[..self.robots].iter().any(|c| !c.is_empty())
    }
}

impl PlantBus for FutexPlantBus {
    fn wait(&mut self, timeout: Duration) -> Result<Wake, PlantError> {
        Ok(self.map.sleep(PLANT, timeout, || self.pending()))
    }

    fn take_tick(&mut self) -> Result<Option<(Tick, u64)>, PlantError> {
        let mut last = None;
        while let Some(t) = self.map.board().ticks.pop() {
            last = Some((t, monotonic_ns()));
        }
        Ok(last)
    }

    fn drain_commands(&mut self, f: &mut dyn FnMut(RobotId, WheelCommand)) -> Result<(), PlantError> {
        for (i, ring) in self.map.board().commands[..self.robots].iter().enumerate() {
            while let Some(c) = ring.pop() {
                f(RobotId::from_index(i), c);
            }
        }
        Ok(())
    }

    fn send_sensing(&mut self, robot: RobotId, s: Sensing) -> Result<(), PlantError> {
        // A full ring (the agent is not there to read) drops the sample, as over iceoryx2.
        self.map.board().sensing[robot.index()].push(s);
        self.map.ring(2 + robot.index());
        Ok(())
    }

    fn send_frame(&mut self, f: &Frame) -> Result<(), PlantError> {
        self.map.board().frames.push(*f);
        self.map.ring(super::LAUNCH);
        Ok(())
    }

    /// The agents whose end is open (their doorbell is set): atomic loads only.
    fn agents_present(&mut self, present: &mut [bool]) {
        for (i, p) in present.iter_mut().enumerate() {
            *p = i < self.robots && self.map.is_ready(2 + i);
        }
    }

    /// As [`agents_present`](Self::agents_present), and the owner's process still runs.
    fn recheck_agents(&mut self, present: &mut [bool]) {
        for (i, p) in present.iter_mut().enumerate() {
            *p = i < self.robots && self.map.owner_alive(2 + i);
        }
    }

    fn launcher_alive(&self) -> bool {
        ipc::process_alive(self.launcher_pid)
    }
}

impl Drop for FutexPlantBus {
    fn drop(&mut self) {
        self.map.clear_ready(PLANT);
    }
}

/// An agent's end: its sensing in, its commands out.
pub struct FutexAgentBus {
    map: Mapped,
    robot: RobotId,
    launcher_pid: u32,
}

impl FutexAgentBus {
    pub fn new(domain: &Domain, robot: RobotId, launcher_pid: u32) -> Result<Self, AgentError> {
        let map = Mapped::open(domain, JOIN_TIMEOUT).map_err(|source| AgentError::Bus {
            transport: NAME,
            what: "map the board",
            source,
        })?;
        ipc::catch_termination();
        map.set_ready(2 + robot.index());
        Ok(Self { map, robot, launcher_pid })
    }
}

impl Drop for FutexAgentBus {
    fn drop(&mut self) {
        // The plant stops expecting this robot's commands.
        self.map.clear_ready(2 + self.robot.index());
    }
}

impl AgentBus for FutexAgentBus {
    fn next(&mut self, timeout: Duration) -> Result<Step, AgentError> {
        let ring = &self.map.board().sensing[self.robot.index()];
        if self.map.sleep(2 + self.robot.index(), timeout, || !ring.is_empty()) == Wake::Terminate {
            return Ok(Step::Terminate);
        }
        let mut latest = None;
        while let Some(s) = ring.pop() {
            latest = Some((s, monotonic_ns()));
        }
        Ok(latest.map_or(Step::Idle, |(s, t)| Step::Sample(s, t)))
    }

    fn send(&mut self, command: WheelCommand) -> Result<(), AgentError> {
        self.map.board().commands[self.robot.index()].push(command);
        self.map.ring(PLANT);
        Ok(())
    }

    fn launcher_alive(&self) -> bool {
        ipc::process_alive(self.launcher_pid)
    }
}
