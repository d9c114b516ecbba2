//! A ROS 2 node drives robot N: the bridge is robot N's agent in the run (its lock, its node
//! `agent-N`, its sensing and commands, started and supervised by the launcher as
//! `launch --agent N=ros2`), publishes each sensing sample to ROS 2 in the robot's frame and
//! answers it with the cmd_vel that answers it (the lockstep protocol: docs/ros2.md).

use crate::error::Ros2Error;
use crate::command::{self, Refused};
use crate::msgs::{Header, Pose, PoseArray, PoseStamped, Quaternion, Time, Twist, TwistStamped, Vector3, types};
use crate::ros::{self, Dropped, RosDomain};
use agents::{AgentBus, IoxAgentBus, Step};
use messages::agent_to_plant::WheelCommand;
use messages::launch_to_all::RunConfig;
use messages::launch_to_plant::Tick;
use messages::plant_to_agent::Sensing;
use ros2_client::Subscription;
use ros2_client::dds::rustdds::mio1;
use std::time::{Duration, Instant};

/// What `ros2-bridge --id N` does.
#[derive(Debug, Clone)]
pub struct DriveOptions {
    pub id: u32,
    pub domain: ipc::Domain,
    pub ros: RosDomain,
    /// A cmd_vel older than this is not held any more (realtime), and lockstep waits at most this
    /// long for the answer of a tick.
    pub cmd_vel_timeout: Duration,
    /// How long to wait for the ROS 2 node (its cmd_vel writer and sensing readers) before the
    /// bridge takes the robot's sensing.
    pub node_timeout: Duration,
    /// The type on `/robotN/cmd_vel`.
    pub cmd_vel: CmdVelType,
}

/// The type on `/robotN/cmd_vel`: one topic has one type (as ros2_control's diff-drive since
/// Jazzy). The `--params` of `launch --agent N=ros2 --param N.cmd_vel=stamped`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CmdVelType {
    /// geometry_msgs/Twist: the first one received after the sample went out answers it.
    #[default]
    Twist,
    /// geometry_msgs/TwistStamped: the one whose `header.stamp` is the sample's answers it.
    Stamped,
}

/// The driving bridge's parameters, from `--params` (the scenario's `[[robots]] params` or
/// `launch --param N.KEY=VALUE`).
#[derive(Debug, Clone, Copy, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriveParams {
    #[serde(default)]
    pub cmd_vel: CmdVelType,
}

/// The realtime answer is sent this long before the plant's deadline.
const ANSWER_MARGIN: Duration = Duration::from_millis(3);
/// The longest single wait on the cmd_vel reader (a termination request is seen within it).
const POLL_SLICE: Duration = Duration::from_millis(20);
/// The most cmd_vel samples taken in one pass (a flood cannot keep the bridge from its tick).
const MAX_TAKE: usize = 256;

/// The topics of robot `id`.
pub struct Topics {
    pub cmd_vel: String,
    pub neighbours: String,
    pub pose: String,
}

impl Topics {
    pub fn of(id: u32) -> Self {
        Self {
            cmd_vel: format!("/robot{id}/cmd_vel"),
            neighbours: format!("/robot{id}/sensing/neighbours"),
            pose: format!("/robot{id}/sensing/pose"),
        }
    }
}

/// Robot `id`'s neighbours in the order the plant lists them (the scenario's edges), with d*.
pub fn neighbour_order(config: &RunConfig, id: u32) -> Vec<u32> {
    let n = (config.edge_count as usize).min(config.edges.len());
    config.edges[..n]
        .iter()
        .filter_map(|e| {
            if e.i == id {
                Some(e.j)
            } else if e.j == id {
                Some(e.i)
            } else {
                None
            }
        })
        .collect()
}

/// Sensing sample `s` as ROS 2 sees it: every neighbour's p_j − p_i in robot i's frame
/// (`robotN/base_link`, rotated by the heading the robot believes it has), in the fixed order
/// `order` (a neighbour the sensor dropped is NaN), and the robot's pose with that heading.
pub fn sensing_messages(s: &Sensing, order: &[u32]) -> (PoseArray, PoseStamped) {
    let stamp = Time::from_secs(s.time_s);
    let (sin, cos) = s.heading_rad.sin_cos();
    let body = s.frame == messages::common::frame::BODY;
    let poses = order
        .iter()
        .map(|j| {
            let position = match s.neighbours().iter().find(|n| n.id == *j) {
                None => Vector3 { x: f64::NAN, y: f64::NAN, z: 0.0 },
                Some(n) if body => Vector3 { x: n.displacement_m[0], y: n.displacement_m[1], z: 0.0 },
                Some(n) => {
                    let [dx, dy] = n.displacement_m;
                    Vector3 { x: cos * dx + sin * dy, y: -sin * dx + cos * dy, z: 0.0 }
                }
            };
            Pose { position, orientation: Quaternion::default() }
        })
        .collect();
    let neighbours = PoseArray { header: Header { stamp, frame_id: crate::telemetry::base_link(s.robot_id) }, poses };
    let pose = PoseStamped {
        header: Header { stamp, frame_id: crate::telemetry::ODOM_FRAME.into() },
        pose: Pose {
            position: Vector3 { x: s.pose.x_m, y: s.pose.y_m, z: 0.0 },
            orientation: Quaternion::yaw(s.heading_rad),
        },
    };
    (neighbours, pose)
}

/// The newest cmd_vel and when it came.
#[derive(Debug, Clone, Copy)]
struct Newest {
    twist: Twist,
    at: Instant,
}

/// The cmd_vel reader of either type.
enum Reader {
    Plain(Subscription<Twist>),
    Stamped(Subscription<TwistStamped>),
}

/// The cmd_vel reader, waited on through mio, and which sample answers the current tick.
struct CmdVel {
    sub: Reader,
    poll: mio1::Poll,
    events: mio1::Events,
    newest: Option<Newest>,
    /// With TwistStamped: the stamp that answers the current tick.
    want: Option<Time>,
    /// The sample that answers the current tick, once taken.
    answer: Option<Newest>,
    bad_reads: u64,
}

impl CmdVel {
    fn new(mut sub: Reader) -> Result<Self, Ros2Error> {
        let poll = mio1::Poll::new().map_err(|e| Ros2Error::Dds(format!("create a poll: {e}")))?;
        let registered = match &mut sub {
            Reader::Plain(s) => poll.registry().register(s, mio1::Token(0), mio1::Interest::READABLE),
            Reader::Stamped(s) => poll.registry().register(s, mio1::Token(0), mio1::Interest::READABLE),
        };
        registered.map_err(|e| Ros2Error::Dds(format!("register the cmd_vel reader: {e}")))?;
        let events = mio1::Events::with_capacity(4);
        Ok(Self { sub, poll, events, newest: None, want: None, answer: None, bad_reads: 0 })
    }

    /// A new tick whose sample has stamp `stamp`: what comes from now on may answer it.
    fn begin(&mut self, stamp: Time) {
        self.take();
        self.answer = None;
        self.want = matches!(self.sub, Reader::Stamped(_)).then_some(stamp);
    }

    /// Takes what has come (at most [`MAX_TAKE`]).
    fn take(&mut self) {
        for _ in 0..MAX_TAKE {
            let taken = match &self.sub {
                Reader::Plain(s) => s.take().map(|m| m.map(|(t, _)| (t, None))),
                Reader::Stamped(s) => s.take().map(|m| m.map(|(t, _)| (t.twist, Some(t.header.stamp)))),
            };
            match taken {
                Ok(Some((twist, stamp))) => {
                    let n = Newest { twist, at: Instant::now() };
                    self.newest = Some(n);
                    if stamp == self.want {
                        self.answer = Some(n);
                    }
                }
                Ok(None) => break,
                Err(e) => {
                    self.bad_reads += 1;
                    if self.bad_reads.is_power_of_two() {
                        eprintln!("ros2-bridge: a cmd_vel sample could not be read ({} so far): {e}", self.bad_reads);
                    }
                }
            }
        }
    }

    /// Waits until the answer of the current tick comes or `until`; the answer.
    fn wait_until(&mut self, until: Instant) -> Option<Newest> {
        loop {
            self.take();
            if self.answer.is_some() {
                return self.answer;
            }
            let now = Instant::now();
            if now >= until || ipc::termination_requested() {
                return None;
            }
            // EINTR and spurious wake-ups: take again, then wait again.
            let _ = self.poll.poll(&mut self.events, Some((until - now).min(POLL_SLICE)));
        }
    }
}

/// Runs robot `opts.id`'s stand-in until the run ends, the launcher is gone, or SIGINT/SIGTERM;
/// returns why.
pub fn run(opts: &DriveOptions) -> Result<String, Ros2Error> {
    let joined = agents::join(opts.id, &opts.domain)?;
    let config = joined.config;
    let topics = Topics::of(opts.id);
    let mut ros = ros::open(opts.ros, &format!("formation_robot{}", opts.id))?;
    let qos = ros::telemetry_qos(ros::telemetry_depth(config.rate_hz));
    let neighbours_pub = ros.publisher::<PoseArray>(&topics.neighbours, types::POSE_ARRAY, qos.clone())?;
    let pose_pub = ros.publisher::<PoseStamped>(&topics.pose, types::POSE_STAMPED, qos)?;
    let reader = match opts.cmd_vel {
        CmdVelType::Twist => Reader::Plain(ros.subscription(&topics.cmd_vel, types::TWIST, ros::CMD_VEL_QOS)?),
        CmdVelType::Stamped => {
            Reader::Stamped(ros.subscription(&topics.cmd_vel, types::TWIST_STAMPED, ros::CMD_VEL_QOS)?)
        }
    };
    let cmd = CmdVel::new(reader)?;
    // The robot's sensing is taken only once the ROS 2 node is there: until then the plant counts
    // robot N without an agent (the launcher waits for it before tick 0).
    let deadline = Instant::now() + opts.node_timeout;
    loop {
        let there = ros.node.publisher_count(&topics.cmd_vel) > 0 && ros.node.subscription_count(&topics.pose) > 0;
        if there {
            break;
        }
        if ipc::termination_requested() {
            return Ok("terminated".into());
        }
        if Instant::now() >= deadline || !ipc::process_alive(config.launcher_pid) {
            return Err(Ros2Error::NoNode { topic: topics.cmd_vel.clone(), waited: opts.node_timeout });
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    eprintln!("ros2-bridge: robot {}: a ROS 2 node is on {}", opts.id, topics.cmd_vel);
    let ticks = ipc::tick_channel(&joined.node)?.inbox()?;
    let mut bus = IoxAgentBus::new(&joined.node, joined.robot, config.launcher_pid)?;
    let order = neighbour_order(&config, opts.id);
    let mut stand = Stand {
        opts,
        config,
        cmd,
        dropped: Dropped::default(),
        refused: 0,
        unanswered: 0,
        last_tick: None,
        round_trips: Vec::new(),
    };
    let why = serve(&mut stand, &mut bus, &ticks, &order, &topics, (&neighbours_pub, &pose_pub));
    if let Some(line) = round_trip_line(opts.id, &mut stand.round_trips) {
        eprintln!("{line}");
    }
    why
}

/// The sensing writers of a driven robot: neighbours, pose.
type SensingWriters<'a> = (&'a ros2_client::Publisher<PoseArray>, &'a ros2_client::Publisher<PoseStamped>);

/// Answers every sample until the run ends; returns why it ended.
fn serve(
    stand: &mut Stand<'_>,
    bus: &mut IoxAgentBus,
    ticks: &ipc::Inbox<Tick>,
    order: &[u32],
    topics: &Topics,
    (neighbours_pub, pose_pub): SensingWriters<'_>,
) -> Result<String, Ros2Error> {
    let (opts, config) = (stand.opts, stand.config);
    loop {
        let (sample, received_ns) = match bus.next(Duration::from_millis(500))? {
            Step::Terminate => return Ok("terminated".into()),
            Step::Idle if ipc::process_alive(config.launcher_pid) => continue,
            Step::Idle => return Ok("launcher gone".into()),
            Step::Sample(s, t) => (s, t),
        };
        if sample.stop != 0 {
            return Ok("stop".into());
        }
        let mut tick = stand.last_tick;
        ticks.drain(|t: Tick| {
            if t.tick <= sample.tick {
                tick = Some(t)
            }
        })?;
        stand.last_tick = tick;
        let lockstep = tick.filter(|t| t.tick == sample.tick).is_some_and(|t| t.command_deadline_ns == 0);
        // What came before this sample went out answers an earlier one: it is only held.
        stand.cmd.begin(Time::from_secs(sample.time_s));
        let out = Instant::now();
        let (n, p) = sensing_messages(&sample, order);
        stand.dropped.send(neighbours_pub, n, &topics.neighbours);
        stand.dropped.send(pose_pub, p, &topics.pose);
        let sent = Instant::now();
        let answered = stand.answer(&sample, tick, lockstep, sent);
        if let Some(n) = stand.cmd.answer
            && stand.round_trips.len() < MAX_ROUND_TRIPS
        {
            stand.round_trips.push(n.at.saturating_duration_since(out).as_nanos() as u64);
        }
        if let Some(wheels) = answered {
            bus.send(WheelCommand {
                tick: sample.tick,
                robot_id: opts.id,
                _reserved: 0,
                wheels,
                sensing_sent_ns: sample.sent_ns,
                sensing_received_ns: received_ns,
                sent_ns: ipc::monotonic_ns(),
            })?;
        }
    }
}

/// The stand-in's state between ticks.
struct Stand<'a> {
    opts: &'a DriveOptions,
    config: RunConfig,
    cmd: CmdVel,
    dropped: Dropped,
    refused: u64,
    unanswered: u64,
    last_tick: Option<Tick>,
    /// Sensing published → its cmd_vel taken, ns, per answered tick (at most [`MAX_ROUND_TRIPS`]).
    round_trips: Vec<u64>,
}

/// The most round trips kept (a day at 20 Hz is 1.7 M: the first hour's are enough).
const MAX_ROUND_TRIPS: usize = 1 << 17;

/// "the ROS 2 round trip …: p50 …, p99 …" over `ns` (sorted in place), or none without any.
fn round_trip_line(id: u32, ns: &mut [u64]) -> Option<String> {
    if ns.is_empty() {
        return None;
    }
    ns.sort_unstable();
    let at = |q: f64| ns[((ns.len() - 1) as f64 * q).round() as usize] as f64 / 1e3;
    Some(format!(
        "ros2-bridge: robot {id}: ROS 2 round trip (sensing published -> its cmd_vel taken) over {} ticks: p50 {:.1} us, p99 {:.1} us, max {:.1} us",
        ns.len(),
        at(0.5),
        at(0.99),
        at(1.0)
    ))
}

impl Stand<'_> {
    /// The wheel speeds that answer `sample` (published at `sent`), or none (the plant's watchdog
    /// holds, then stops the robot).
    fn answer(
        &mut self,
        sample: &Sensing,
        tick: Option<Tick>,
        lockstep: bool,
        sent: Instant,
    ) -> Option<messages::WheelSpeeds> {
        let until = if lockstep {
            sent + self.opts.cmd_vel_timeout
        } else {
            // Realtime: by the plant's deadline for this tick, less a margin; without the tick,
            // half a period after the sample.
            let now_ns = ipc::monotonic_ns();
            let deadline_ns = match tick.filter(|t| t.tick == sample.tick && t.command_deadline_ns != 0) {
                Some(t) => t.command_deadline_ns,
                None => sample.sent_ns.saturating_add((0.5e9 / self.config.rate_hz.max(1.0)) as u64),
            };
            let left = deadline_ns.saturating_sub(now_ns).saturating_sub(ANSWER_MARGIN.as_nanos() as u64);
            Instant::now() + Duration::from_nanos(left)
        };
        // Lockstep takes only the answer; realtime holds the newest while it is young.
        let held = self.cmd.newest.filter(|n| !lockstep && n.at.elapsed() <= self.opts.cmd_vel_timeout);
        let Some(newest) = self.cmd.wait_until(until).or(held) else {
            self.unanswered += 1;
            if self.unanswered.is_power_of_two() {
                eprintln!(
                    "ros2-bridge: robot {}: tick {}: no cmd_vel answered ({} so far)",
                    self.opts.id, sample.tick, self.unanswered
                );
            }
            return None;
        };
        match command::wheels(&newest.twist, &self.config) {
            Ok(w) => Some(w),
            Err(why) => {
                self.refused += 1;
                if self.refused.is_power_of_two() {
                    let why = match why {
                        Refused::NotFinite => "not finite",
                        Refused::Absurd => "absurd (faster than 100 × the wheel limit)",
                    };
                    eprintln!(
                        "ros2-bridge: robot {}: tick {}: cmd_vel refused, {why} ({} so far)",
                        self.opts.id, sample.tick, self.refused
                    );
                }
                Some(command::REFUSED)
            }
        }
    }
}

#[cfg(test)]
// Tests: a failed unwrap is a failed test, with its message.
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_are_summed_up_in_percentiles() {
        let mut ns: Vec<u64> = (1..=100).rev().map(|i| i * 1000).collect();
        let line = round_trip_line(2, &mut ns).unwrap();
        assert!(line.contains("over 100 ticks: p50 51.0 us, p99 99.0 us, max 100.0 us"), "{line}");
        assert!(round_trip_line(2, &mut []).is_none());
    }

    #[test]
    fn the_cmd_vel_type_is_a_parameter_checked_by_name() {
        let p: DriveParams = agents::parse_params(None).unwrap();
        assert_eq!(p.cmd_vel, CmdVelType::Twist);
        let p: DriveParams = agents::parse_params(Some(r#"{"cmd_vel": "stamped"}"#)).unwrap();
        assert_eq!(p.cmd_vel, CmdVelType::Stamped);
        let e = agents::parse_params::<DriveParams>(Some(r#"{"cmd_vel": "twisty"}"#)).unwrap_err();
        assert!(e.contains("twisty"), "{e}");
        let e = agents::parse_params::<DriveParams>(Some(r#"{"gain": 1}"#)).unwrap_err();
        assert!(e.contains("gain"), "{e}");
    }

    #[test]
    fn neighbours_come_in_the_scenarios_edge_order() {
        let c = RunConfig::paper();
        assert_eq!(neighbour_order(&c, 1), [2, 3]);
        assert_eq!(neighbour_order(&c, 2), [1, 3]);
        assert_eq!(neighbour_order(&c, 3), [2, 1]);
    }

    #[test]
    fn sensing_goes_out_in_the_robots_frame_with_a_dropped_neighbour_nan() {
        let s = Sensing::of_robot(2)
            .at(4, 0.2)
            .with_pose(messages::Pose::new(5.0, 0.0, std::f64::consts::FRAC_PI_2))
            .with_heading(std::f64::consts::FRAC_PI_2)
            .with_neighbour(3, [-2.0, 1.0], 2.0);
        let (n, p) = sensing_messages(&s, &[1, 3]);
        assert_eq!(n.header.frame_id, "robot2/base_link");
        assert_eq!(n.header.stamp, Time { sec: 0, nanosec: 200_000_000 });
        assert!(n.poses[0].position.x.is_nan() && n.poses[0].position.y.is_nan());
        // Heading +y: world (-2, 1) is 1 ahead and 2 to the left.
        let q = n.poses[1].position;
        assert!((q.x - 1.0).abs() < 1e-15 && (q.y - 2.0).abs() < 1e-15, "{q:?}");
        assert_eq!(p.header.frame_id, "odom");
        assert_eq!((p.pose.position.x, p.pose.position.y), (5.0, 0.0));
    }
}
