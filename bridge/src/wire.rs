//! What travels between the hosts, and the checks a sample from the network passes before it is
//! published into a domain: the run's description, sensing samples and wheel commands.

use messages::Pose;
use messages::agent_to_plant::WheelCommand;
use messages::launch_to_all::{EventKind, RunConfig};
use messages::plant_to_agent::Sensing;
use messages::{MAX_NEIGHBOURS, MAX_ROBOTS};

/// Why bytes from the network were not accepted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WireError {
    #[error("cannot decode {what}: {detail}")]
    Decode { what: &'static str, detail: String },
    #[error("{what}: {field} = {value} is not finite")]
    NotFinite { what: &'static str, field: &'static str, value: f64 },
    #[error("{what}: {field} = {value} is out of range")]
    OutOfRange { what: &'static str, field: &'static str, value: u64 },
    #[error("{what} for robot {got} arrived on robot {expected}'s key")]
    WrongRobot { what: &'static str, expected: u32, got: u32 },
    #[error("{what} of tick {got}, expected tick {expected}")]
    WrongTick { what: &'static str, expected: u64, got: u64 },
    #[error("{what}: {source}")]
    Config {
        what: &'static str,
        #[source]
        source: scenario::ScenarioError,
    },
    #[error("{what} of {len} bytes is longer than the limit of {max} bytes")]
    TooLong { what: &'static str, len: usize, max: usize },
    #[error(
        "the run's description is of version {got}, this bridge's of version {VERSION}: run bridges of one version on all hosts"
    )]
    Version { got: u16 },
    #[error(
        "the run's description does not begin with `fRun` and a version: the run's host runs a bridge older than version {VERSION} of the description (or no bridge); run bridges of one version on all hosts"
    )]
    NoMark,
}

const BINCODE: bincode::config::Configuration = bincode::config::standard();

fn finite(what: &'static str, field: &'static str, value: f64) -> Result<(), WireError> {
    if value.is_finite() { Ok(()) } else { Err(WireError::NotFinite { what, field, value }) }
}

fn decode<T: bincode::Decode<()>>(what: &'static str, bytes: &[u8]) -> Result<T, WireError> {
    decode_with(what, bytes, BINCODE)
}

/// `bytes` as one `T` by bincode's `config`, nothing left over.
fn decode_with<T: bincode::Decode<()>, C: bincode::config::Config>(
    what: &'static str,
    bytes: &[u8],
    config: C,
) -> Result<T, WireError> {
    let (v, used) =
        bincode::decode_from_slice(bytes, config).map_err(|e| WireError::Decode { what, detail: e.to_string() })?;
    if used != bytes.len() {
        return Err(WireError::Decode { what, detail: format!("{} bytes left over", bytes.len() - used) });
    }
    Ok(v)
}

fn encode<T: bincode::Encode>(value: &T) -> Vec<u8> {
    // Encoding into a Vec cannot fail for these plain structs; an empty payload is refused on the
    // other side.
    bincode::encode_to_vec(value, BINCODE).unwrap_or_default()
}

pub fn encode_sensing(s: &Sensing) -> Vec<u8> {
    encode(s)
}

pub fn encode_command(c: &WheelCommand) -> Vec<u8> {
    encode(c)
}

/// A sensing sample for robot `id`, checked: right robot, a tick not older than `after` (the
/// newest one seen), every number finite, a valid neighbour count.
pub fn decode_sensing(bytes: &[u8], id: u32, after: Option<u64>) -> Result<Sensing, WireError> {
    const W: &str = "sensing sample";
    let s: Sensing = decode(W, bytes)?;
    if s.robot_id != id {
        return Err(WireError::WrongRobot { what: W, expected: id, got: s.robot_id });
    }
    if let Some(last) = after
        && s.tick <= last
    {
        // The next tick, saturating: a tick of 2^64 - 1 is refused, never wrapped to 0.
        return Err(WireError::WrongTick { what: W, expected: last.saturating_add(1), got: s.tick });
    }
    if s.neighbour_count as usize > MAX_NEIGHBOURS {
        return Err(WireError::OutOfRange { what: W, field: "neighbour_count", value: s.neighbour_count.into() });
    }
    finite(W, "time_s", s.time_s)?;
    finite(W, "heading_rad", s.heading_rad)?;
    check_pose(W, &s.pose)?;
    for n in s.neighbours() {
        finite(W, "neighbours.displacement_m", n.displacement_m[0])?;
        finite(W, "neighbours.displacement_m", n.displacement_m[1])?;
        finite(W, "neighbours.desired_distance_m", n.desired_distance_m)?;
    }
    Ok(s)
}

/// A wheel command of robot `id` answering the sensing sample of tick `tick`, checked.
pub fn decode_command(bytes: &[u8], id: u32, tick: Option<u64>) -> Result<WheelCommand, WireError> {
    const W: &str = "wheel command";
    let c: WheelCommand = decode(W, bytes)?;
    if c.robot_id != id {
        return Err(WireError::WrongRobot { what: W, expected: id, got: c.robot_id });
    }
    if let Some(t) = tick
        && c.tick != t
    {
        return Err(WireError::WrongTick { what: W, expected: t, got: c.tick });
    }
    finite(W, "wheels.left_mps", c.wheels.left_mps)?;
    finite(W, "wheels.right_mps", c.wheels.right_mps)?;
    Ok(c)
}

fn check_pose(what: &'static str, p: &Pose) -> Result<(), WireError> {
    finite(what, "pose.x_m", p.x_m)?;
    finite(what, "pose.y_m", p.y_m)?;
    finite(what, "pose.theta_rad", p.theta_rad)
}

/// The run as the serving bridge describes it to the joining ones: on the wire [`MARK`],
/// [`VERSION`] (2 bytes, little-endian) and bincode of these fields, the run's configuration as
/// `messages` defines it for every process of the run.
#[derive(Debug, Clone, PartialEq, bincode::Encode, bincode::Decode)]
pub struct RunInfo {
    /// The serving host's name, as in its liveliness keys.
    pub host: String,
    /// The serving bridge's instance id (its name and this id are the host).
    pub instance: u64,
    /// The run's domain on the serving host.
    pub domain: String,
    /// The robots whose agents are expected on other hosts.
    pub remote: Vec<u32>,
    /// The run's configuration (its `launcher_pid` is the serving host's launcher).
    pub config: RunConfig,
    /// The run's restart policy, for the agents a joining bridge starts (`bridge --agent`).
    pub restart: crate::agents::Restart,
}

/// The first bytes of a run description. A description of version 1 (a hand-written field list)
/// had none: it began with the host name's length, never these bytes.
pub const MARK: [u8; 4] = *b"fRun";
/// The run description's version, after [`MARK`]: 2 is bincode of [`RunInfo`].
pub const VERSION: u16 = 2;
/// The longest run description read, bytes: the largest run's (16 robots, every edge, host and
/// domain names of the longest) is about 2 KiB. Longer ones are refused before any decoding, and
/// no length inside one makes the decoder hold more.
pub const MAX_RUN_INFO: usize = 4096;

/// The run description's bincode: lengths inside it are bounded by [`MAX_RUN_INFO`].
const RUN_BINCODE: bincode::config::Configuration<
    bincode::config::LittleEndian,
    bincode::config::Varint,
    bincode::config::Limit<MAX_RUN_INFO>,
> = bincode::config::standard().with_limit::<MAX_RUN_INFO>();

const RUN: &str = "run description";

impl RunInfo {
    pub fn encode(&self) -> Vec<u8> {
        let mut bytes = [&MARK[..], &VERSION.to_le_bytes()].concat();
        // Encoding into a Vec cannot fail for these fields; an empty body is refused on the other
        // side.
        bytes.extend(bincode::encode_to_vec(self, RUN_BINCODE).unwrap_or_default());
        bytes
    }

    /// Decodes and checks a run description: at most [`MAX_RUN_INFO`] bytes of this
    /// [`VERSION`], nothing left over; the configuration by the launcher's own rules
    /// (`scenario::check_run_config`), the restart policy by the scenario's
    /// (`scenario::check_restarts`), socket events, and remote robots of the run.
    pub fn decode(bytes: &[u8]) -> Result<Self, WireError> {
        if bytes.len() > MAX_RUN_INFO {
            return Err(WireError::TooLong { what: RUN, len: bytes.len(), max: MAX_RUN_INFO });
        }
        let body = match bytes.split_at_checked(MARK.len() + 2) {
            Some((head, body)) if head[..MARK.len()] == MARK => {
                let got = u16::from_le_bytes([head[MARK.len()], head[MARK.len() + 1]]);
                if got != VERSION {
                    return Err(WireError::Version { got });
                }
                body
            }
            _ => return Err(WireError::NoMark),
        };
        let info: Self = decode_with(RUN, body, RUN_BINCODE)?;
        info.check()?;
        Ok(info)
    }

    fn check(&self) -> Result<(), WireError> {
        let config = |source| WireError::Config { what: RUN, source };
        scenario::check_run_config(&self.config).map_err(config)?;
        if self.config.event_kind != EventKind::Socket.code() {
            // Only runs with socket events are served, and the joining host's domain has them too.
            let value = self.config.event_kind.into();
            return Err(WireError::OutOfRange { what: RUN, field: "config.event_kind", value });
        }
        scenario::check_restarts(self.restart.max_restarts, self.restart.backoff.as_secs_f64()).map_err(config)?;
        if self.remote.len() > MAX_ROBOTS {
            return Err(WireError::OutOfRange { what: RUN, field: "remote", value: self.remote.len() as u64 });
        }
        let n = self.config.robot_count;
        if let Some(bad) = self.remote.iter().find(|id| **id == 0 || **id > n) {
            return Err(WireError::OutOfRange { what: RUN, field: "remote", value: (*bad).into() });
        }
        Ok(())
    }
}

#[cfg(test)]
// Tests: a failed unwrap is a failed test, with its message.
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use messages::WheelSpeeds;

    fn info() -> RunInfo {
        let config = scenario::Scenario::default_scenario().run_config(4242);
        RunInfo {
            host: "a".into(),
            instance: u64::MAX - 5,
            domain: "run".into(),
            remote: vec![2, 3],
            config,
            restart: crate::agents::Restart {
                policy: scenario::RestartPolicy::Always,
                max_restarts: 7,
                backoff: std::time::Duration::from_millis(250),
            },
        }
    }

    #[test]
    fn a_run_description_comes_back_as_it_went() {
        let i = info();
        assert_eq!(RunInfo::decode(&i.encode()).unwrap(), i);
    }

    /// The error of decoding `i`'s description, as text.
    fn refusal(i: &RunInfo) -> String {
        RunInfo::decode(&i.encode()).unwrap_err().to_string()
    }

    #[test]
    fn a_cut_or_bad_run_description_is_refused() {
        let bytes = info().encode();
        let e = RunInfo::decode(&bytes[..bytes.len() - 1]).unwrap_err();
        assert!(matches!(e, WireError::Decode { what: "run description", .. }), "{e}");
        let e = RunInfo::decode(&[bytes.as_slice(), &[0]].concat()).unwrap_err();
        assert!(e.to_string().contains("1 bytes left over"), "{e}");
        let mut bad = info();
        bad.config.gain = f64::NAN;
        let e = RunInfo::decode(&bad.encode()).unwrap_err();
        assert!(
            matches!(&e, WireError::Config { source: scenario::ScenarioError::NotFinite { field, .. }, .. } if field == "gain"),
            "{e}"
        );
        let mut bad = info();
        bad.remote = vec![9];
        assert!(matches!(RunInfo::decode(&bad.encode()), Err(WireError::OutOfRange { field: "remote", value: 9, .. })));
    }

    #[test]
    fn an_oversized_unmarked_or_other_version_description_is_refused_before_decoding() {
        let e = RunInfo::decode(&[0; MAX_RUN_INFO + 1]).unwrap_err();
        assert_eq!(e, WireError::TooLong { what: "run description", len: MAX_RUN_INFO + 1, max: MAX_RUN_INFO });
        // Version 1 began with the host name's length.
        let old = [&1u32.to_le_bytes()[..], b"a"].concat();
        assert_eq!(RunInfo::decode(&old), Err(WireError::NoMark));
        assert_eq!(RunInfo::decode(b"fRu"), Err(WireError::NoMark));
        let mut v1 = info().encode();
        v1[MARK.len()] = 1;
        let e = RunInfo::decode(&v1).unwrap_err();
        assert_eq!(e, WireError::Version { got: 1 });
        assert!(e.to_string().contains("version 1, this bridge's of version 2"), "{e}");
        // A host name that claims 4 GiB: refused by the limit, nothing allocated.
        let huge = [&MARK[..], &VERSION.to_le_bytes(), &[252], &u32::MAX.to_le_bytes()].concat();
        let e = RunInfo::decode(&huge).unwrap_err().to_string();
        assert!(e.contains("cannot decode run description") && e.contains("imit"), "{e}");
    }

    #[test]
    fn a_configuration_is_checked_by_the_launchers_rules_naming_field_and_value() {
        // An impossible formation, as the launcher refuses it: two robots on one spot.
        let mut bad = info();
        bad.config.initial_poses[1] = bad.config.initial_poses[0];
        let e = refusal(&bad);
        assert!(e.contains("robots[0].pose") && e.contains("coincide"), "{e}");
        let mut bad = info();
        bad.config.max_wheel_speed_mps = 1e9;
        assert!(refusal(&bad).contains("robot.max_wheel_speed"), "{}", refusal(&bad));
        let mut bad = info();
        bad.config.edges[0].j = 1;
        assert!(refusal(&bad).contains("joins robot 1 to itself"), "{}", refusal(&bad));
        let mut bad = info();
        bad.config.robot_count = 17;
        assert!(refusal(&bad).contains("17 robots; at most 16"), "{}", refusal(&bad));
        let mut bad = info();
        bad.config.sensing.delay_ticks = 5000;
        assert!(refusal(&bad).contains("`sensing.delay_ticks` must be at most 1000, got 5000"), "{}", refusal(&bad));
        let mut bad = info();
        bad.restart.max_restarts = u32::MAX;
        assert!(refusal(&bad).contains("max_restarts"), "{}", refusal(&bad));
        let mut bad = info();
        bad.restart.backoff = std::time::Duration::from_secs(1 << 40);
        assert!(refusal(&bad).contains("restart_backoff_s"), "{}", refusal(&bad));
        let mut bad = info();
        bad.config.event_kind = messages::launch_to_all::EventKind::Futex.code();
        assert!(matches!(
            RunInfo::decode(&bad.encode()),
            Err(WireError::OutOfRange { field: "config.event_kind", .. })
        ));
        bad.config.event_kind = 9;
        assert!(refusal(&bad).contains("`events` = 9"), "{}", refusal(&bad));
    }

    #[test]
    fn what_no_launcher_makes_is_refused_naming_the_field() {
        type Change = fn(&mut RunConfig);
        let cases: [(&str, Change); 6] = [
            ("`edges[3]` = EdgeSpec { i: 1, j: 2", |c| c.edges[3] = c.edges[0]),
            ("`edges[0]` = EdgeSpec { i: 2, j: 1", |c| (c.edges[0].i, c.edges[0].j) = (2, 1)),
            ("`initial_poses[5]`", |c| c.initial_poses[5].x_m = 1.0),
            ("`plant._reserved` = [0, 7, 0]", |c| c.plant._reserved[1] = 7),
            ("`sensing.frame` = 7", |c| c.sensing.frame = 7),
            ("`sensing.range_m` = 3.0", |c| c.sensing.range_m = 3.0),
        ];
        for (want, change) in cases {
            let mut bad = info();
            change(&mut bad.config);
            let e = refusal(&bad);
            assert!(e.contains(want), "{want}: {e}");
        }
    }

    #[test]
    fn every_plant_and_sensor_model_crosses_and_an_unknown_one_is_refused_by_the_plants_rules() {
        use messages::launch_to_all::{PlantConfig, SensingConfig};
        for (code, ms) in [(PlantConfig::KINEMATIC, 0), (PlantConfig::DYNAMIC, 0), (PlantConfig::EXTERNAL, 500)] {
            let mut i = info();
            (i.config.plant.model, i.config.plant.step_timeout_ms) = (code, ms);
            assert_eq!(RunInfo::decode(&i.encode()).unwrap(), i);
        }
        for (code, ms) in [(3, 0), (PlantConfig::EXTERNAL, 0)] {
            let mut bad = info();
            (bad.config.plant.model, bad.config.plant.step_timeout_ms) = (code, ms);
            let e = refusal(&bad);
            assert!(e.contains("`plant.model`") && e.contains(&format!("= {code}")), "{e}");
        }
        let mut i = info();
        let rb = SensingConfig { model: SensingConfig::RANGE_BEARING, range_m: 4.0, fov_deg: 90.0, ..i.config.sensing };
        i.config.sensing = rb;
        assert_eq!(RunInfo::decode(&i.encode()).unwrap(), i);
        i.config.sensing.model = 2;
        assert!(refusal(&i).contains("`sensing.model` = 2"), "{}", refusal(&i));
    }

    fn command(robot_id: u32, tick: u64, left: f64) -> WheelCommand {
        WheelCommand {
            tick,
            robot_id,
            _reserved: 0,
            wheels: WheelSpeeds::new(left, 0.1),
            sensing_sent_ns: 1,
            sensing_received_ns: 2,
            sent_ns: 3,
        }
    }

    #[test]
    fn commands_are_checked_for_robot_tick_and_finite_speeds() {
        let c = command(2, 7, 0.2);
        assert_eq!(decode_command(&encode_command(&c), 2, Some(7)).unwrap(), c);
        assert!(matches!(decode_command(&encode_command(&c), 3, Some(7)), Err(WireError::WrongRobot { .. })));
        assert!(matches!(decode_command(&encode_command(&c), 2, Some(8)), Err(WireError::WrongTick { .. })));
        let nan = command(2, 7, f64::INFINITY);
        assert!(matches!(decode_command(&encode_command(&nan), 2, Some(7)), Err(WireError::NotFinite { .. })));
        assert!(decode_command(&[1, 2, 3], 2, None).is_err());
    }

    #[test]
    fn sensing_samples_are_checked_for_robot_order_and_finite_numbers() {
        let mut s = Sensing {
            tick: 5,
            time_s: 0.25,
            robot_id: 1,
            neighbour_count: 0,
            pose: Pose::new(1.0, 2.0, 0.5),
            neighbours: [Default::default(); MAX_NEIGHBOURS],
            heading_rad: 0.5,
            sent_ns: 9,
            stop: 0,
            frame: 0,
            _reserved: [0; 6],
        };
        assert_eq!(decode_sensing(&encode_sensing(&s), 1, Some(4)).unwrap(), s);
        assert!(matches!(decode_sensing(&encode_sensing(&s), 1, Some(5)), Err(WireError::WrongTick { .. })));
        assert!(matches!(decode_sensing(&encode_sensing(&s), 2, None), Err(WireError::WrongRobot { .. })));
        // After the last tick there is none: no wrap, no panic.
        let max = Sensing { tick: u64::MAX, ..s };
        assert!(matches!(
            decode_sensing(&encode_sensing(&max), 1, Some(u64::MAX)),
            Err(WireError::WrongTick { expected: u64::MAX, .. })
        ));
        s.pose.x_m = f64::NAN;
        assert!(matches!(decode_sensing(&encode_sensing(&s), 1, None), Err(WireError::NotFinite { .. })));
        s.pose.x_m = 0.0;
        s.neighbour_count = 99;
        assert!(matches!(decode_sensing(&encode_sensing(&s), 1, None), Err(WireError::OutOfRange { .. })));
    }
}
