//! The external plant model: a program of the user's (a simulator of one's own) steps the robots.
//! Each tick the plant sends it the applied wheel speeds and dt over a [`StepLink`] (iceoryx2 in
//! the plant process, `crate::bus::IoxModelLink`) and waits up to the step timeout for the poses,
//! the wheels' rim speeds and the torques at the end of the tick. Every reply is hostile input:
//! [`check_reply`] refuses a wrong tick, a wrong robot count, and any value not finite or out of
//! bounds; a refused or missing reply ends the run ([`ModelFault`]), it is never retried.

use super::Motion;
use math::{Pose, WheelSpeeds};
use messages::convert::ExternalParams;
use messages::plant_to_launch::RobotState;
use messages::plant_to_model::{ModelReply, ModelRequest};
use std::time::Duration;

/// The largest |x|, |y| a reply may give, m.
pub const MAX_POSITION_M: f64 = 1e6;
/// The largest |θ| a reply may give (an unwrapped heading may grow), rad.
pub const MAX_HEADING_RAD: f64 = 1e6;
/// The largest wheel rim speed a reply may give, m/s.
pub const MAX_WHEEL_SPEED_MPS: f64 = 1e3;
/// The largest motor torque a reply may give, N·m.
pub const MAX_TORQUE_NM: f64 = 1e6;

/// Why the external model's step failed: the run ends.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelFault {
    #[error("the external plant model did not answer tick {tick} within {waited_ms} ms (it hangs, or is too slow for `plant.step_timeout_s`)")]
    Silent { tick: u64, waited_ms: u32 },
    #[error("the external plant model's reply to tick {tick} is refused: {why}")]
    Refused { tick: u64, why: String },
    #[error("the link to the external plant model failed at tick {tick}: {why}")]
    Link { tick: u64, why: String },
    /// SIGINT/SIGTERM came while the plant waited: it ends (not an error of the model's).
    #[error("interrupted while waiting for the external plant model")]
    Interrupted,
}

/// The plant's end of the exchange with the model program.
pub trait StepLink {
    /// Sends `request` and returns the first reply that comes within `timeout`; `None` if none
    /// does. [`ModelFault::Interrupted`] on SIGINT/SIGTERM.
    fn exchange(&mut self, request: &ModelRequest, timeout: Duration) -> Result<Option<ModelReply>, ModelFault>;
    /// Tells the program that the run is over (best effort).
    fn stop(&mut self, tick: u64);
}

/// The external model of a run.
pub struct External {
    params: ExternalParams,
    link: Box<dyn StepLink>,
    /// Each robot's wheel rim speeds at t_k as the model last said (at rest before tick 0).
    wheels: Vec<messages::WheelSpeeds>,
}

impl std::fmt::Debug for External {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("External").field("params", &self.params).field("wheels", &self.wheels).finish()
    }
}

impl External {
    pub fn new(params: ExternalParams, link: Box<dyn StepLink>, robots: usize) -> Self {
        Self { params, link, wheels: vec![messages::WheelSpeeds::ZERO; robots] }
    }
}

/// Checks the model's reply to the request of `tick` for `robots` robots: the tick and count
/// echoed, every number finite and within its bound. The first problem found, named.
pub fn check_reply(reply: &ModelReply, tick: u64, robots: usize) -> Result<(), ModelFault> {
    let refuse = |why: String| Err(ModelFault::Refused { tick, why });
    if reply.tick != tick {
        return refuse(format!("it answers tick {}, not {tick}", reply.tick));
    }
    if reply.robot_count as usize != robots {
        return refuse(format!("it gives {} robots; the run has {robots}", reply.robot_count));
    }
    for (i, r) in reply.robots.iter().take(robots).enumerate() {
        let values = [
            ("pose.x_m", r.pose.x_m, MAX_POSITION_M),
            ("pose.y_m", r.pose.y_m, MAX_POSITION_M),
            ("pose.theta_rad", r.pose.theta_rad, MAX_HEADING_RAD),
            ("applied.left_mps", r.applied.left_mps, MAX_WHEEL_SPEED_MPS),
            ("applied.right_mps", r.applied.right_mps, MAX_WHEEL_SPEED_MPS),
            ("torque_nm[0]", r.torque_nm[0], MAX_TORQUE_NM),
            ("torque_nm[1]", r.torque_nm[1], MAX_TORQUE_NM),
        ];
        for (field, value, max) in values {
            if !value.is_finite() || value.abs() > max {
                return refuse(format!("robot {}'s {field} = {value} is not a finite number within ±{max}", i + 1));
            }
        }
    }
    Ok(())
}

impl Motion for External {
    fn advance(
        &mut self,
        tick: u64,
        poses: &mut [Pose],
        applied: &[WheelSpeeds],
        dt_s: f64,
        robots: &mut [RobotState],
    ) -> Result<(), ModelFault> {
        let n = poses.len();
        let mut request = ModelRequest { tick, dt_s, robot_count: n as u32, ..ModelRequest::default() };
        for (slot, w) in request.wheels.iter_mut().zip(applied) {
            *slot = (*w).into();
        }
        let waited_ms = self.params.step_timeout_ms;
        let timeout = Duration::from_millis(waited_ms.into());
        let reply = self.link.exchange(&request, timeout)?.ok_or(ModelFault::Silent { tick, waited_ms })?;
        check_reply(&reply, tick, n)?;
        for (i, ((pose, r), got)) in poses.iter_mut().zip(robots.iter_mut()).zip(&reply.robots).enumerate() {
            r.wheels = self.wheels[i];
            r.torque_nm = got.torque_nm;
            *pose = got.pose.into();
            self.wheels[i] = got.applied;
        }
        Ok(())
    }

    fn end(&mut self, tick: u64) {
        self.link.stop(tick);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use messages::plant_to_model::ModelRobot;

    fn good(tick: u64, n: usize) -> ModelReply {
        let mut r = ModelReply { tick, robot_count: n as u32, ..ModelReply::default() };
        r.robots[0] = ModelRobot { pose: messages::Pose::new(1.0, 2.0, 0.5), ..ModelRobot::default() };
        r
    }

    #[test]
    fn replies_are_checked_as_hostile_input() {
        assert_eq!(check_reply(&good(4, 3), 4, 3), Ok(()));
        let why = |r: ModelReply| match check_reply(&r, 4, 3) {
            Err(ModelFault::Refused { tick: 4, why }) => why,
            other => panic!("{other:?}"),
        };
        assert_eq!(why(good(3, 3)), "it answers tick 3, not 4");
        assert_eq!(why(good(4, 2)), "it gives 2 robots; the run has 3");
        let mut r = good(4, 3);
        r.robots[1].pose.y_m = f64::NAN;
        assert!(why(r).starts_with("robot 2's pose.y_m = NaN"), "{}", why(r));
        let mut r = good(4, 3);
        r.robots[2].torque_nm[1] = f64::INFINITY;
        assert!(why(r).starts_with("robot 3's torque_nm[1] = inf"));
        let mut r = good(4, 3);
        r.robots[0].applied.left_mps = 2e3;
        assert!(why(r).starts_with("robot 1's applied.left_mps = 2000"));
        // Robots beyond the count are not looked at.
        let mut r = good(4, 3);
        r.robots[3].pose.x_m = f64::NAN;
        assert_eq!(check_reply(&r, 4, 3), Ok(()));
    }

    /// A link that answers from a script, recording the requests.
    struct Scripted {
        replies: Vec<Option<ModelReply>>,
        requests: std::rc::Rc<std::cell::RefCell<Vec<ModelRequest>>>,
    }

    impl StepLink for Scripted {
        fn exchange(&mut self, request: &ModelRequest, _: Duration) -> Result<Option<ModelReply>, ModelFault> {
            self.requests.borrow_mut().push(*request);
            Ok(if self.replies.is_empty() { None } else { self.replies.remove(0) })
        }
        fn stop(&mut self, _: u64) {}
    }

    #[test]
    fn the_reply_moves_the_robots_and_silence_is_a_fault() {
        let requests: std::rc::Rc<std::cell::RefCell<Vec<ModelRequest>>> = std::rc::Rc::default();
        let link = Scripted { replies: vec![Some(good(0, 2))], requests: std::rc::Rc::clone(&requests) };
        let params = ExternalParams { dynamics: math::dynamics::DynamicsParams::p3dx(), step_timeout_ms: 250 };
        let mut m = External::new(params, Box::new(link), 2);
        let mut poses = vec![Pose::default(); 2];
        let applied = [WheelSpeeds { left_mps: 0.1, right_mps: 0.2 }, WheelSpeeds::ZERO];
        let mut robots = [RobotState::default(); 2];
        m.advance(0, &mut poses, &applied, 0.05, &mut robots).unwrap();
        assert_eq!(poses[0], Pose::new(1.0, 2.0, 0.5));
        let sent = requests.borrow()[0];
        assert_eq!((sent.tick, sent.dt_s, sent.robot_count, sent.wheels[0].right_mps), (0, 0.05, 2, 0.2));
        let silent = m.advance(1, &mut poses, &applied, 0.05, &mut robots);
        assert_eq!(silent, Err(ModelFault::Silent { tick: 1, waited_ms: 250 }));
    }
}
