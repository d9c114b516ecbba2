//! The one trait a control law implements, [`Controller`], at the bottom of the agent's modules.

use messages::WheelSpeeds;
use messages::launch_to_all::RunConfig;
use messages::plant_to_agent::Sensing;

/// A control law: what one robot does with what it senses.
pub trait Controller {
    /// The wheel rim speeds (m/s) for one sensing sample; called once per tick. A non-finite
    /// value is sent as is, and the plant refuses it (the robot is held, then stopped).
    fn command(&mut self, sensing: &Sensing, config: &RunConfig) -> WheelSpeeds;
}
