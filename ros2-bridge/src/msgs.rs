//! ROS 2 message types as serde structs, fields in the order of the `.msg` files (Kilted and
//! Jazzy), which is the CDR layout RustDDS writes; the topics' type names.

use serde::{Deserialize, Serialize};

/// builtin_interfaces/Time.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    /// The run's time t_k (s) as a ROS stamp: nanoseconds rounded, so that every topic of one
    /// tick has the same stamp and k·dt is exact to 1 ns. A negative or non-finite time is 0; one
    /// past i32 seconds is the largest stamp.
    pub fn from_secs(t: f64) -> Self {
        if !(t.is_finite() && t > 0.0) {
            return Self::default();
        }
        let ns = (t * 1e9).round().min(i32::MAX as f64 * 1e9) as i64;
        Self { sec: (ns / 1_000_000_000) as i32, nanosec: (ns % 1_000_000_000) as u32 }
    }
}

/// std_msgs/Header.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

/// geometry_msgs/Vector3 (and Point: the same three float64).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

pub type Point = Vector3;

/// geometry_msgs/Quaternion.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Quaternion {
    /// A rotation by `theta` about z (REP 103: z up).
    pub fn yaw(theta: f64) -> Self {
        let (s, c) = (0.5 * theta).sin_cos();
        Self { x: 0.0, y: 0.0, z: s, w: c }
    }
}

impl Default for Quaternion {
    fn default() -> Self {
        Self { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }
    }
}

/// geometry_msgs/Pose.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct Pose {
    pub position: Point,
    pub orientation: Quaternion,
}

/// float64[36]: serde's arrays stop at 32, so two fixed arrays that CDR writes back to back
/// with no length, as the fixed-size ROS array is.
pub type Cov36 = ([f64; 32], [f64; 4]);

/// geometry_msgs/PoseWithCovariance.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct PoseWithCovariance {
    pub pose: Pose,
    pub covariance: Cov36,
}

/// geometry_msgs/Twist.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct Twist {
    pub linear: Vector3,
    pub angular: Vector3,
}

/// geometry_msgs/TwistStamped.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct TwistStamped {
    pub header: Header,
    pub twist: Twist,
}

/// geometry_msgs/TwistWithCovariance.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct TwistWithCovariance {
    pub twist: Twist,
    pub covariance: Cov36,
}

/// nav_msgs/Odometry.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct Odometry {
    pub header: Header,
    pub child_frame_id: String,
    pub pose: PoseWithCovariance,
    pub twist: TwistWithCovariance,
}

/// geometry_msgs/Transform.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct Transform {
    pub translation: Vector3,
    pub rotation: Quaternion,
}

/// geometry_msgs/TransformStamped.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct TransformStamped {
    pub header: Header,
    pub child_frame_id: String,
    pub transform: Transform,
}

/// tf2_msgs/TFMessage.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct TfMessage {
    pub transforms: Vec<TransformStamped>,
}

/// rosgraph_msgs/Clock.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct Clock {
    pub clock: Time,
}

/// geometry_msgs/PoseArray.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct PoseArray {
    pub header: Header,
    pub poses: Vec<Pose>,
}

/// geometry_msgs/PoseStamped.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct PoseStamped {
    pub header: Header,
    pub pose: Pose,
}

/// sensor_msgs/JointState (the separation errors: one "joint" per edge).
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct JointState {
    pub header: Header,
    pub name: Vec<String>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub effort: Vec<f64>,
}

/// (package, type) as ROS names them; the DDS type name is `pkg::msg::dds_::Type_`.
pub mod types {
    pub const ODOMETRY: (&str, &str) = ("nav_msgs", "Odometry");
    pub const TF: (&str, &str) = ("tf2_msgs", "TFMessage");
    pub const CLOCK: (&str, &str) = ("rosgraph_msgs", "Clock");
    pub const TWIST: (&str, &str) = ("geometry_msgs", "Twist");
    pub const TWIST_STAMPED: (&str, &str) = ("geometry_msgs", "TwistStamped");
    pub const POSE_ARRAY: (&str, &str) = ("geometry_msgs", "PoseArray");
    pub const POSE_STAMPED: (&str, &str) = ("geometry_msgs", "PoseStamped");
    pub const JOINT_STATE: (&str, &str) = ("sensor_msgs", "JointState");
}

#[cfg(test)]
// Tests: a failed unwrap is a failed test, with its message.
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn a_stamp_is_the_run_time_rounded_to_the_nanosecond() {
        assert_eq!(Time::from_secs(0.0), Time { sec: 0, nanosec: 0 });
        assert_eq!(Time::from_secs(7.55), Time { sec: 7, nanosec: 550_000_000 });
        assert_eq!(Time::from_secs(3.0 * 0.05), Time { sec: 0, nanosec: 150_000_000 });
        assert_eq!(Time::from_secs(f64::NAN), Time::default());
        assert_eq!(Time::from_secs(-1.0), Time::default());
    }

    #[test]
    fn the_covariance_is_36_doubles_without_a_length() {
        let m = PoseWithCovariance::default();
        let bytes = cdr_len(&m);
        // 7 doubles of pose + 36 of covariance, no u32 count.
        assert_eq!(bytes, (7 + 36) * 8);
    }

    fn cdr_len<T: Serialize>(m: &T) -> usize {
        ros2_client::dds::rustdds::serialization::to_vec::<T, byteorder::LittleEndian>(m).unwrap().len()
    }
}
