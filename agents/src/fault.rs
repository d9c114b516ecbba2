//! Fault injection for experiments and tests: an agent that, from a given tick on, sends wheel
//! speeds of NaN (`nan`) or stamps its commands with the next robot's id (`impostor`). The plant
//! must refuse both and drive the other robots on.

use messages::WheelSpeeds;
use messages::agent_to_plant::WheelCommand;

pub use ipc::cli::FaultKind;

/// A fault and the first tick it applies to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fault {
    pub kind: FaultKind,
    pub from_tick: u64,
}

impl Fault {
    /// `command` as the faulty agent sends it, in a run of `robots` robots.
    pub fn apply(&self, mut command: WheelCommand, robots: u32) -> WheelCommand {
        if command.tick < self.from_tick {
            return command;
        }
        match self.kind {
            FaultKind::Nan => command.wheels = WheelSpeeds::new(f64::NAN, f64::NAN),
            FaultKind::Impostor => command.robot_id = command.robot_id % robots.max(1) + 1,
        }
        command
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn command(tick: u64, robot_id: u32) -> WheelCommand {
        WheelCommand {
            tick,
            robot_id,
            _reserved: 0,
            wheels: WheelSpeeds::new(0.1, 0.2),
            sensing_sent_ns: 0,
            sensing_received_ns: 0,
            sent_ns: 0,
        }
    }

    #[test]
    fn faults_start_at_their_tick() {
        let nan = Fault { kind: FaultKind::Nan, from_tick: 100 };
        assert_eq!(nan.apply(command(99, 2), 3), command(99, 2));
        assert!(nan.apply(command(100, 2), 3).wheels.left_mps.is_nan());
        let imp = Fault { kind: FaultKind::Impostor, from_tick: 100 };
        assert_eq!(imp.apply(command(100, 2), 3).robot_id, 3);
        assert_eq!(imp.apply(command(100, 3), 3).robot_id, 1);
        assert_eq!(imp.apply(command(99, 3), 3).robot_id, 3);
    }
}
