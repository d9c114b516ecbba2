//! Service names; the domain is in the prefix, not in the name.

/// Blackboard with the run's [`RunConfig`](messages::launch_to_all::RunConfig) (key 0).
pub const CONFIG: &str = "formation/config";
/// launch → plant ticks.
pub const TICK: &str = "formation/tick";
/// agents → plant wheel commands: the event service every agent notifies.
pub const COMMAND: &str = "formation/command";
/// agent `id` → plant wheel commands: one publish-subscribe service per robot, so that the
/// plant knows whose a command is (it accepts on service `id` only commands for robot `id`).
pub fn command(id: messages::RobotId) -> String {
    format!("formation/command/{id}")
}
/// plant → launch frames.
pub const FRAME: &str = "formation/frame";
/// plant → external plant model: the step requests (`[plant] model = "external"`).
pub const MODEL_REQUEST: &str = "formation/model/request";
/// external plant model → plant: the step replies.
pub const MODEL_REPLY: &str = "formation/model/reply";
/// plant → agent `id` sensing samples.
pub fn sensing(id: messages::RobotId) -> String {
    format!("formation/sensing/{id}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use messages::{MAX_ROBOTS, RobotId};

    #[test]
    fn every_service_of_a_full_run_has_its_own_valid_name() {
        let mut all = vec![
            CONFIG.to_string(),
            TICK.into(),
            COMMAND.into(),
            FRAME.into(),
            MODEL_REQUEST.into(),
            MODEL_REPLY.into(),
        ];
        for id in RobotId::all(MAX_ROBOTS) {
            all.push(command(id));
            all.push(sensing(id));
        }
        let mut unique = all.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), 6 + 2 * MAX_ROBOTS, "no two services share a name");
        for name in &all {
            assert!(crate::service::service_name(name).is_ok(), "`{name}` is an iceoryx2 service name");
        }
        // Named by the 1-based id, as the processes' command lines and files are.
        assert_eq!(command(RobotId::from_index(0)), "formation/command/1");
        assert_eq!(sensing(RobotId::from_index(15)), "formation/sensing/16");
    }
}
