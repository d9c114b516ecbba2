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
/// plant → agent `id` sensing samples.
pub fn sensing(id: messages::RobotId) -> String {
    format!("formation/sensing/{id}")
}
