//! What travels between the hosts, and the checks a sample from the network passes before it is
//! published into a domain: the run's description, sensing samples and wheel commands.

use messages::Pose;
use messages::agent_to_plant::WheelCommand;
use messages::launch_to_all::{EdgeSpec, PlantConfig, RunConfig, SensingConfig};
use messages::plant_to_agent::Sensing;
use messages::{MAX_EDGES, MAX_NEIGHBOURS, MAX_ROBOTS};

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
}

const BINCODE: bincode::config::Configuration = bincode::config::standard();

fn finite(what: &'static str, field: &'static str, value: f64) -> Result<(), WireError> {
    if value.is_finite() { Ok(()) } else { Err(WireError::NotFinite { what, field, value }) }
}

fn decode<T: bincode::Decode<()>>(what: &'static str, bytes: &[u8]) -> Result<T, WireError> {
    let (v, used) =
        bincode::decode_from_slice(bytes, BINCODE).map_err(|e| WireError::Decode { what, detail: e.to_string() })?;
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

/// The run as the serving bridge describes it to the joining ones.
#[derive(Debug, Clone, PartialEq)]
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

/// The wire code of a restart policy.
fn policy_code(p: scenario::RestartPolicy) -> u32 {
    match p {
        scenario::RestartPolicy::OnFailure => 0,
        scenario::RestartPolicy::Always => 1,
        scenario::RestartPolicy::Never => 2,
    }
}

struct Writer(Vec<u8>);

impl Writer {
    fn f(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn s(&mut self, v: &str) {
        self.u(v.len() as u32);
        self.0.extend_from_slice(v.as_bytes());
    }
}

struct Reader<'a>(&'a [u8]);

impl Reader<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8], WireError> {
        if self.0.len() < n {
            return Err(WireError::Decode { what: "run description", detail: "it ends early".into() });
        }
        let (head, tail) = self.0.split_at(n);
        self.0 = tail;
        Ok(head)
    }
    fn f(&mut self, field: &'static str) -> Result<f64, WireError> {
        let mut b = [0u8; 8];
        b.copy_from_slice(self.take(8)?);
        let v = f64::from_le_bytes(b);
        finite("run description", field, v)?;
        Ok(v)
    }
    fn u(&mut self) -> Result<u32, WireError> {
        let mut b = [0u8; 4];
        b.copy_from_slice(self.take(4)?);
        Ok(u32::from_le_bytes(b))
    }
    fn s(&mut self) -> Result<String, WireError> {
        let n = self.u()? as usize;
        let bytes = self.take(n)?.to_vec();
        String::from_utf8(bytes).map_err(|e| WireError::Decode { what: "run description", detail: e.to_string() })
    }
}

fn range(field: &'static str, value: u32, max: usize) -> Result<usize, WireError> {
    if value as usize > max {
        return Err(WireError::OutOfRange { what: "run description", field, value: value.into() });
    }
    Ok(value as usize)
}

/// The `[plant]` and `[sensing]` parts of a run description.
fn decode_models(r: &mut Reader<'_>) -> Result<(PlantConfig, SensingConfig), WireError> {
    // The model code and its step timeout are checked with the configuration, by the plant's
    // own rules (`RunConfig::plant_params`): no copy of the list of models here.
    let plant = PlantConfig {
        model: range("plant.model", r.u()?, u8::MAX.into())? as u8,
        _reserved: [0; 3],
        step_timeout_ms: r.u()?,
        mass_kg: r.f("plant.mass_kg")?,
        yaw_inertia_kgm2: r.f("plant.yaw_inertia_kgm2")?,
        wheel_radius_m: r.f("plant.wheel_radius_m")?,
        velocity_gain: r.f("plant.velocity_gain")?,
        max_torque_nm: r.f("plant.max_torque_nm")?,
        substep_s: r.f("plant.substep_s")?,
    };
    let sensing = SensingConfig {
        noise_std_m: r.f("sensing.noise_std_m")?,
        dropout: r.f("sensing.dropout")?,
        heading_noise_std_rad: r.f("sensing.heading_noise_std_rad")?,
        seed: u64::from(r.u()?) | (u64::from(r.u()?) << 32),
        delay_ticks: r.u()?,
        frame: range("sensing.frame", r.u()?, 1)? as u8,
        model: range("sensing.model", r.u()?, SensingConfig::RANGE_BEARING.into())? as u8,
        _reserved: [0; 2],
        range_m: r.f("sensing.range_m")?,
        fov_deg: r.f("sensing.fov_deg")?,
    };
    Ok((plant, sensing))
}

impl RunInfo {
    pub fn encode(&self) -> Vec<u8> {
        let c = &self.config;
        let mut w = Writer(Vec::with_capacity(4096));
        w.s(&self.host);
        w.u(self.instance as u32);
        w.u((self.instance >> 32) as u32);
        w.s(&self.domain);
        w.u(self.remote.len() as u32);
        self.remote.iter().for_each(|id| w.u(*id));
        for v in [c.rate_hz, c.gain, c.velocity_mps[0], c.velocity_mps[1], c.axle_track_m, c.lookahead_m] {
            w.f(v);
        }
        w.f(c.max_wheel_speed_mps);
        for v in [c.hold_ticks, c.robot_count, c.edge_count, c.launcher_pid] {
            w.u(v);
        }
        for p in c.initial_poses() {
            [p.x_m, p.y_m, p.theta_rad].into_iter().for_each(|v| w.f(v));
        }
        for e in c.edges() {
            w.u(e.i);
            w.u(e.j);
            w.f(e.distance_m);
        }
        let (p, q) = (&c.plant, &c.sensing);
        w.u(p.model.into());
        w.u(p.step_timeout_ms);
        for v in [p.mass_kg, p.yaw_inertia_kgm2, p.wheel_radius_m, p.velocity_gain, p.max_torque_nm, p.substep_s] {
            w.f(v);
        }
        for v in [q.noise_std_m, q.dropout, q.heading_noise_std_rad] {
            w.f(v);
        }
        w.u(q.seed as u32);
        w.u((q.seed >> 32) as u32);
        w.u(q.delay_ticks);
        w.u(q.frame.into());
        w.u(q.model.into());
        w.f(q.range_m);
        w.f(q.fov_deg);
        w.u(policy_code(self.restart.policy));
        w.u(self.restart.max_restarts);
        w.f(self.restart.backoff.as_secs_f64());
        w.0
    }

    /// Decodes and checks a run description: finite numbers, counts within the limits, robot ids
    /// of the robots.
    pub fn decode(bytes: &[u8]) -> Result<Self, WireError> {
        let mut r = Reader(bytes);
        let host = r.s()?;
        let instance = u64::from(r.u()?) | (u64::from(r.u()?) << 32);
        let domain = r.s()?;
        let remote_count = range("remote", r.u()?, MAX_ROBOTS)?;
        let remote = (0..remote_count).map(|_| r.u()).collect::<Result<Vec<_>, _>>()?;
        let rate_hz = r.f("rate_hz")?;
        let gain = r.f("gain")?;
        let velocity_mps = [r.f("velocity_mps")?, r.f("velocity_mps")?];
        let axle_track_m = r.f("axle_track_m")?;
        let lookahead_m = r.f("lookahead_m")?;
        let max_wheel_speed_mps = r.f("max_wheel_speed_mps")?;
        let hold_ticks = r.u()?;
        let robot_count = r.u()?;
        let n = range("robot_count", robot_count, MAX_ROBOTS)?;
        let edge_count = r.u()?;
        let m = range("edge_count", edge_count, MAX_EDGES)?;
        let launcher_pid = r.u()?;
        let mut initial_poses = [Pose::default(); MAX_ROBOTS];
        for p in initial_poses.iter_mut().take(n) {
            *p = Pose::new(r.f("initial_poses")?, r.f("initial_poses")?, r.f("initial_poses")?);
        }
        let mut edges = [EdgeSpec::default(); MAX_EDGES];
        for e in edges.iter_mut().take(m) {
            let (i, j) = (r.u()?, r.u()?);
            for id in [i, j] {
                if id == 0 || id > robot_count {
                    return Err(WireError::OutOfRange { what: "run description", field: "edges", value: id.into() });
                }
            }
            *e = EdgeSpec { i, j, distance_m: r.f("edges.distance_m")? };
        }
        let (plant, sensing) = decode_models(&mut r)?;
        let policy = match r.u()? {
            0 => scenario::RestartPolicy::OnFailure,
            1 => scenario::RestartPolicy::Always,
            2 => scenario::RestartPolicy::Never,
            v => return Err(WireError::OutOfRange { what: "run description", field: "restart", value: v.into() }),
        };
        let max_restarts = r.u()?;
        let backoff_s = r.f("restart_backoff_s")?;
        let backoff = scenario::seconds::seconds("restart_backoff_s", backoff_s).map_err(|_| WireError::NotFinite {
            what: "run description",
            field: "restart_backoff_s",
            value: backoff_s,
        })?;
        let restart = crate::agents::Restart { policy, max_restarts, backoff };
        if let Some(bad) = remote.iter().find(|id| **id == 0 || **id > robot_count) {
            return Err(WireError::OutOfRange { what: "run description", field: "remote", value: (*bad).into() });
        }
        if !r.0.is_empty() {
            return Err(WireError::Decode {
                what: "run description",
                detail: format!("{} bytes left over", r.0.len()),
            });
        }
        if rate_hz <= 0.0 {
            return Err(WireError::NotFinite { what: "run description", field: "rate_hz", value: rate_hz });
        }
        let config = RunConfig {
            rate_hz,
            gain,
            velocity_mps,
            axle_track_m,
            lookahead_m,
            max_wheel_speed_mps,
            hold_ticks,
            robot_count,
            edge_count,
            launcher_pid,
            // Only runs with socket events are served (the serving bridge refuses the others),
            // and the joining host's domain has socket events too.
            event_kind: messages::launch_to_all::EventKind::Socket.code(),
            _reserved: 0,
            initial_poses,
            edges,
            plant,
            sensing,
        };
        config.plant_params().map_err(|e| WireError::Decode { what: "run description", detail: e.to_string() })?;
        config.sensor_model().map_err(|e| WireError::Decode { what: "run description", detail: e.to_string() })?;
        Ok(Self { host, instance, domain, remote, config, restart })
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

    #[test]
    fn a_cut_or_bad_run_description_is_refused() {
        let bytes = info().encode();
        assert!(RunInfo::decode(&bytes[..bytes.len() - 1]).is_err());
        let mut bad = info();
        bad.config.gain = f64::NAN;
        let e = RunInfo::decode(&bad.encode()).unwrap_err();
        assert!(matches!(e, WireError::NotFinite { field: "gain", .. }), "{e}");
        let mut bad = info();
        bad.remote = vec![9];
        assert!(matches!(RunInfo::decode(&bad.encode()), Err(WireError::OutOfRange { field: "remote", .. })));
    }

    #[test]
    fn every_plant_model_crosses_and_an_unknown_one_is_refused_by_the_plants_rules() {
        use messages::launch_to_all::PlantConfig;
        for (code, ms) in [(PlantConfig::DYNAMIC, 0), (PlantConfig::EXTERNAL, 500)] {
            let mut i = info();
            (i.config.plant.model, i.config.plant.step_timeout_ms) = (code, ms);
            assert_eq!(RunInfo::decode(&i.encode()).unwrap(), i);
        }
        for (code, ms) in [(3, 0), (PlantConfig::EXTERNAL, 0)] {
            let mut bad = info();
            (bad.config.plant.model, bad.config.plant.step_timeout_ms) = (code, ms);
            let e = RunInfo::decode(&bad.encode()).unwrap_err().to_string();
            assert!(e.contains("`plant.model`") && e.contains(&format!("= {code}")), "{e}");
        }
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
