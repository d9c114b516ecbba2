//! What ROS 2 sees of a run: each frame of the plant as `/robotN/odom`, `/tf`, `/clock` and
//! `/formation/separation_errors`, all stamped with the frame's simulated time.

use crate::error::Ros2Error;
use crate::msgs::{self, Header, Odometry, Quaternion, Time, TransformStamped, Vector3, types};
use crate::ros::{self, Dropped, Ros};
use messages::launch_to_all::RunConfig;
use messages::plant_to_launch::Frame;
use ros2_client::Publisher;
use std::time::Duration;

/// The frame every pose is in: the world frame of the run.
pub const ODOM_FRAME: &str = "odom";
/// The separation errors' topic.
pub const ERRORS_TOPIC: &str = "/formation/separation_errors";

/// Robot `id`'s body frame (its axle mid-point, x forward): `robotN/base_link`.
pub fn base_link(id: u32) -> String {
    format!("robot{id}/base_link")
}

/// Robot `id`'s odometry in frame `k`: the pose q_i(t_k) exactly as `poses.csv` has it, the
/// twist of the wheel speeds applied over [t_k, t_k + dt) in the body frame; covariances 0 (a
/// simulation).
pub fn odometry(frame: &Frame, id: u32, axle_track_m: f64) -> Option<Odometry> {
    let r = frame.robots().get((id as usize).checked_sub(1)?)?;
    let stamp = Time::from_secs(frame.time_s);
    let (left, right) = (r.applied.left_mps, r.applied.right_mps);
    let mut odom = Odometry {
        header: Header { stamp, frame_id: ODOM_FRAME.into() },
        child_frame_id: base_link(id),
        ..Default::default()
    };
    odom.pose.pose.position = Vector3 { x: r.pose.x_m, y: r.pose.y_m, z: 0.0 };
    odom.pose.pose.orientation = Quaternion::yaw(r.pose.theta_rad);
    odom.twist.twist.linear.x = 0.5 * (left + right);
    odom.twist.twist.angular.z = (right - left) / axle_track_m;
    Some(odom)
}

/// Every robot's odom → robotN/base_link transform in frame `k`.
pub fn transforms(frame: &Frame) -> msgs::TfMessage {
    let stamp = Time::from_secs(frame.time_s);
    let transforms = frame
        .robots()
        .iter()
        .enumerate()
        .map(|(i, r)| TransformStamped {
            header: Header { stamp, frame_id: ODOM_FRAME.into() },
            child_frame_id: base_link(i as u32 + 1),
            transform: msgs::Transform {
                translation: Vector3 { x: r.pose.x_m, y: r.pose.y_m, z: 0.0 },
                rotation: Quaternion::yaw(r.pose.theta_rad),
            },
        })
        .collect();
    msgs::TfMessage { transforms }
}

/// The separation errors of frame `k` as a `sensor_msgs/JointState`: one entry per edge in the
/// scenario's order, named `e_I_J`; `position` e_ij (m), `velocity` ‖p_i − p_j‖ (m), no effort.
pub fn separation_errors(frame: &Frame) -> msgs::JointState {
    let edges = frame.edges();
    msgs::JointState {
        header: Header { stamp: Time::from_secs(frame.time_s), frame_id: String::new() },
        name: edges.iter().map(|e| format!("e_{}_{}", e.i, e.j)).collect(),
        position: edges.iter().map(|e| e.error_m).collect(),
        velocity: edges.iter().map(|e| e.distance_m).collect(),
        effort: Vec::new(),
    }
}

/// The telemetry writers of one run.
pub struct Telemetry {
    odom: Vec<(String, Publisher<Odometry>)>,
    tf: Publisher<msgs::TfMessage>,
    clock: Publisher<msgs::Clock>,
    errors: Publisher<msgs::JointState>,
    axle_track_m: f64,
    dropped: Dropped,
}

impl Telemetry {
    /// The writers for a run of `config`.
    pub fn new(ros: &mut Ros, config: &RunConfig) -> Result<Self, Ros2Error> {
        let qos = ros::telemetry_qos(ros::telemetry_depth(config.rate_hz));
        let mut odom = Vec::new();
        for id in 1..=config.robot_count.min(messages::MAX_ROBOTS as u32) {
            let topic = format!("/robot{id}/odom");
            let p = ros.publisher(&topic, types::ODOMETRY, qos.clone())?;
            odom.push((topic, p));
        }
        Ok(Self {
            odom,
            tf: ros.publisher("/tf", types::TF, qos.clone())?,
            clock: ros.publisher("/clock", types::CLOCK, qos.clone())?,
            errors: ros.publisher(ERRORS_TOPIC, types::JOINT_STATE, qos)?,
            axle_track_m: config.axle_track_m,
            dropped: Dropped::default(),
        })
    }

    /// Publishes frame `k` on every topic: the clock first, then the poses, then the errors.
    pub fn publish(&mut self, frame: &Frame) {
        let d = &mut self.dropped;
        d.send(&self.clock, msgs::Clock { clock: Time::from_secs(frame.time_s) }, "/clock");
        for (i, (topic, p)) in self.odom.iter().enumerate() {
            if let Some(o) = odometry(frame, i as u32 + 1, self.axle_track_m) {
                d.send(p, o, topic);
            }
        }
        d.send(&self.tf, transforms(frame), "/tf");
        d.send(&self.errors, separation_errors(frame), ERRORS_TOPIC);
    }
}

/// Publishes every frame of the run in `domain` until it ends (a stop, the launcher gone, or
/// SIGINT/SIGTERM); returns why.
pub fn watch(node: &ipc::IpcNode, config: &RunConfig, ros: &mut Ros) -> Result<String, Ros2Error> {
    let frames = ipc::frame_channel(node)?.receiver()?;
    // The run's end: the stop tick (a subscriber without a listener: we never wait on it).
    let ticks = ipc::tick_channel(node)?.inbox()?;
    let mut telemetry = Telemetry::new(ros, config)?;
    // Every wait is bounded; the run's end comes as the launcher's exit or a signal.
    loop {
        if ipc::wait_on(frames.listener(), Duration::from_millis(100))? == ipc::Wake::Terminate {
            return Ok("terminated".into());
        }
        frames.receive_all(|f| telemetry.publish(&f))?;
        let mut stop = false;
        ticks.drain(|t| stop |= t.stop != 0)?;
        if stop {
            // The frames of the last ticks, then the end.
            frames.receive_all(|f| telemetry.publish(&f))?;
            return Ok("stop".into());
        }
        if !ipc::process_alive(config.launcher_pid) {
            return Ok("launcher gone".into());
        }
    }
}

#[cfg(test)]
// Tests: a failed unwrap is a failed test, with its message.
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use messages::plant_to_launch::{EdgeState, RobotState};

    fn frame() -> Frame {
        // SAFETY: Frame is plain numbers (repr(C)); all zero is a valid value.
        let mut f: Frame = unsafe { std::mem::zeroed() };
        f.tick = 3;
        f.time_s = 0.15;
        f.robot_count = 2;
        f.edge_count = 1;
        f.robots[1] = RobotState {
            pose: messages::Pose::new(5.0, -1.25, std::f64::consts::FRAC_PI_2),
            applied: messages::WheelSpeeds::new(0.2, 0.4),
            ..Default::default()
        };
        f.edges[0] = EdgeState { i: 1, j: 2, distance_m: 1.5, error_m: 0.5 };
        f
    }

    #[test]
    fn odometry_is_the_recorded_pose_with_the_applied_twist() {
        let o = odometry(&frame(), 2, 0.331).unwrap();
        assert_eq!(o.header, Header { stamp: Time { sec: 0, nanosec: 150_000_000 }, frame_id: "odom".into() });
        assert_eq!(o.child_frame_id, "robot2/base_link");
        assert_eq!((o.pose.pose.position.x, o.pose.pose.position.y), (5.0, -1.25));
        let q = o.pose.pose.orientation;
        assert!((2.0 * q.z.atan2(q.w) - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
        assert!((o.twist.twist.linear.x - 0.3).abs() < 1e-15);
        assert!((o.twist.twist.angular.z - 0.2 / 0.331).abs() < 1e-15);
        assert!(odometry(&frame(), 3, 0.331).is_none());
        assert!(odometry(&frame(), 0, 0.331).is_none());
    }

    #[test]
    fn tf_has_every_robot_and_the_errors_every_edge() {
        let tf = transforms(&frame());
        let children: Vec<_> = tf.transforms.iter().map(|t| t.child_frame_id.as_str()).collect();
        assert_eq!(children, ["robot1/base_link", "robot2/base_link"]);
        let e = separation_errors(&frame());
        assert_eq!((e.name, e.position, e.velocity), (vec!["e_1_2".to_string()], vec![0.5], vec![1.5]));
    }
}
