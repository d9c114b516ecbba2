//! The DDS side: one participant and node in a ROS domain, the QoS of each topic, writers that
//! never block the bridge, and a cmd_vel reader woken through mio (no executor, no spinner).

use crate::error::Ros2Error;
use ros2_client::dds::rustdds::DomainParticipantBuilder;
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use ros2_client::{Context, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, QosProfile, Subscription};
use std::net::{IpAddr, Ipv4Addr};

/// Telemetry and sensing: reliable (so that reliable and best-effort subscribers both match),
/// volatile, and never blocking the bridge: a full window drops the sample (`WhenFull::Fail`)
/// instead of waiting. RustDDS's window is the history depth, and its frontier is the slowest
/// matched reader's: the depth must outlast a killed reader's DDS lease (Fast DDS: 20 s), or that
/// reader stalls the topic for every other.
pub const fn telemetry_qos(depth: usize) -> QosProfile {
    QosProfile::publisher_default()
        .reliability(Reliability::Reliable { when_full: WhenFull::Fail })
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth })
}

/// The depth of the reliable writers at `rate_hz`: 25 s of samples (a dead reader's lease and
/// some), at least 10, at most 2000.
pub fn telemetry_depth(rate_hz: f64) -> usize {
    let n = (25.0 * rate_hz).ceil();
    if n.is_finite() { (n as usize).clamp(10, 2000) } else { 10 }
}

/// cmd_vel as we read it: reliable, depth 10, volatile: rclpy's default publisher QoS, so that a
/// lockstep answer is never lost on a healthy link. A best-effort publisher does not match it.
pub const CMD_VEL_QOS: QosProfile = QosProfile::publisher_default()
    .reliability(Reliability::Reliable { when_full: WhenFull::Fail })
    .durability(Durability::Volatile)
    .history(History::KeepLast { depth: 10 });

/// A ROS 2 participant with one node.
pub struct Ros {
    pub ctx: Context,
    pub node: Node,
}

/// Where a participant looks for others.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RosDomain {
    /// ROS_DOMAIN_ID: 0 to 232 (as ROS 2 takes them with the default port mapping).
    pub id: u16,
    /// Only this host, over loopback (as `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`).
    pub localhost: bool,
}

impl RosDomain {
    /// The largest domain id.
    pub const MAX_ID: u16 = 232;

    /// The flags' values, checked.
    pub fn new(id: u16, localhost: bool) -> Result<Self, Ros2Error> {
        if id > Self::MAX_ID {
            return Err(Ros2Error::Usage(format!(
                "`--ros-domain-id {id}`: ROS 2 domain ids are 0 to {}",
                Self::MAX_ID
            )));
        }
        Ok(Self { id, localhost })
    }

    /// `$ROS_DOMAIN_ID` (absent or empty: 0) and `$ROS_AUTOMATIC_DISCOVERY_RANGE == LOCALHOST`,
    /// for a bridge that the launcher started with its own environment.
    pub fn from_env() -> Result<(u16, bool), Ros2Error> {
        let id = match std::env::var("ROS_DOMAIN_ID") {
            Ok(v) if !v.trim().is_empty() => v
                .trim()
                .parse()
                .map_err(|_| Ros2Error::Usage(format!("ROS_DOMAIN_ID={v}: not a domain id (0 to {})", Self::MAX_ID)))?,
            _ => 0,
        };
        let localhost = std::env::var("ROS_AUTOMATIC_DISCOVERY_RANGE").is_ok_and(|v| v == "LOCALHOST");
        Ok((id, localhost))
    }
}

/// Opens a participant in `domain` with one node `name` (no rosout, no parameter services: those
/// need ros2-client's spinner, which this bridge does not run).
pub fn open(domain: RosDomain, name: &str) -> Result<Ros, Ros2Error> {
    let mut b = DomainParticipantBuilder::new(domain.id);
    if domain.localhost {
        // Locators and multicast only on loopback; RustDDS also sends its announcements to
        // 127.0.0.1's well-known ports, where Fast DDS in LOCALHOST mode listens.
        b = b.with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)]);
    }
    let dp = b.build().map_err(|e| Ros2Error::Dds(format!("create the DDS participant: {e}")))?;
    let ctx =
        Context::from_domain_participant(dp).map_err(|e| Ros2Error::Dds(format!("create the ROS 2 context: {e}")))?;
    let node_name = NodeName::new("/", name).map_err(|e| Ros2Error::Dds(format!("node name `{name}`: {e}")))?;
    let node = ctx
        .new_node(node_name, NodeOptions::new().enable_rosout(false).start_parameter_services(false))
        .map_err(|e| Ros2Error::Dds(format!("create the ROS 2 node: {e}")))?;
    Ok(Ros { ctx, node })
}

impl Ros {
    fn topic(
        &self,
        topic: &str,
        ty: (&str, &str),
        qos: &QosProfile,
    ) -> Result<ros2_client::dds::rustdds::Topic, Ros2Error> {
        let (ns, base) = split(topic);
        let name = Name::new(ns, base).map_err(|e| Ros2Error::Dds(format!("topic name `{topic}`: {e}")))?;
        self.node
            .create_topic(&name, MessageTypeName::new(ty.0, ty.1), qos)
            .map_err(|e| Ros2Error::Dds(format!("topic `{topic}`: {e}")))
    }

    /// A writer on the absolute ROS topic `topic` of type `ty`.
    pub fn publisher<M: serde::Serialize>(
        &mut self,
        topic: &str,
        ty: (&str, &str),
        qos: QosProfile,
    ) -> Result<Publisher<M>, Ros2Error> {
        let t = self.topic(topic, ty, &qos)?;
        self.node.create_publisher(&t, Some(qos)).map_err(|e| Ros2Error::Dds(format!("writer on `{topic}`: {e}")))
    }

    /// A reader on the absolute ROS topic `topic` of type `ty`.
    pub fn subscription<M: serde::de::DeserializeOwned + 'static>(
        &mut self,
        topic: &str,
        ty: (&str, &str),
        qos: QosProfile,
    ) -> Result<Subscription<M>, Ros2Error> {
        let t = self.topic(topic, ty, &qos)?;
        self.node.create_subscription(&t, Some(qos)).map_err(|e| Ros2Error::Dds(format!("reader on `{topic}`: {e}")))
    }
}

/// "/robot2/odom" → ("/robot2", "odom"); "/tf" → ("/", "tf").
fn split(topic: &str) -> (&str, &str) {
    match topic.rsplit_once('/') {
        Some(("", base)) => ("/", base),
        Some((ns, base)) => (ns, base),
        None => ("/", topic),
    }
}

/// Counts what a writer could not send (a full window: a stalled reader), and says so at powers
/// of two.
#[derive(Debug, Default)]
pub struct Dropped(pub u64);

impl Dropped {
    /// Publishes `m` on `p` without ever blocking.
    pub fn send<M: serde::Serialize>(&mut self, p: &Publisher<M>, m: M, topic: &str) {
        if let Err(e) = p.publish(m) {
            self.0 += 1;
            if self.0.is_power_of_two() {
                eprintln!("ros2-bridge: {topic}: a sample not sent ({} so far): {e}", self.0);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topics_split_into_namespace_and_name() {
        assert_eq!(split("/robot2/odom"), ("/robot2", "odom"));
        assert_eq!(split("/robot2/sensing/pose"), ("/robot2/sensing", "pose"));
        assert_eq!(split("/tf"), ("/", "tf"));
    }

    #[test]
    fn the_window_outlasts_a_dead_readers_lease() {
        assert_eq!(telemetry_depth(20.0), 500);
        assert_eq!(telemetry_depth(0.1), 10);
        assert_eq!(telemetry_depth(f64::NAN), 10);
        assert_eq!(telemetry_depth(1e6), 2000);
    }
}
