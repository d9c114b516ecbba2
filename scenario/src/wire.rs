//! The run's configuration as the launcher publishes it, built from a valid scenario; and the
//! check of one from elsewhere by the same rules (the scenario it carries, validated, and made
//! into the same configuration).

use crate::error::ScenarioError;
use crate::models::{PlantModel, PlantSection, RangeBearingSection, SensingModel, SensingSection};
use crate::spec::{EdgeDef, RobotModel, RobotStart, Scenario};
use messages::convert::{PlantParams, SensorModel};
use messages::launch_to_all::{EdgeSpec, RunConfig, SensingConfig};
use messages::{MAX_EDGES, MAX_ROBOTS};

impl Scenario {
    /// The run's parameters as the launcher publishes them (the scenario must be valid).
    pub fn run_config(&self, launcher_pid: u32) -> RunConfig {
        let mut initial_poses = [messages::Pose::default(); MAX_ROBOTS];
        for (i, p) in initial_poses.iter_mut().enumerate().take(self.robots.len()) {
            *p = self.initial_pose(i).into();
        }
        let mut edges = [EdgeSpec::default(); MAX_EDGES];
        for (slot, e) in edges.iter_mut().zip(&self.edges) {
            let (i, j) = (e.between[0].min(e.between[1]), e.between[0].max(e.between[1]));
            *slot = EdgeSpec { i, j, distance_m: e.distance };
        }
        RunConfig {
            rate_hz: self.rate_hz,
            gain: self.gain,
            velocity_mps: self.velocity,
            axle_track_m: self.robot.axle_track,
            lookahead_m: self.robot.lookahead_m(),
            max_wheel_speed_mps: self.robot.max_wheel_speed,
            hold_ticks: self.hold_ticks,
            robot_count: self.robots.len() as u32,
            edge_count: self.edges.len() as u32,
            launcher_pid,
            event_kind: self.events.unwrap_or_default().code(),
            _reserved: 0,
            initial_poses,
            edges,
            plant: self.plant.wire(self.robot.axle_track),
            sensing: SensingConfig::from_model(&self.sensing.model(), &self.sensing.params()),
        }
    }
}

/// Checks a run configuration that did not come from this host's launcher (a joining bridge's,
/// from the run's host) by the launcher's own rules: the model codes as the plant reads them
/// ([`RunConfig::plant_params`], [`RunConfig::sensor_model`]), the event kind, the counts, then
/// the scenario it carries ([`Scenario::of_run_config`]) by [`Scenario::validate_run`], the
/// first part of the launcher's check; and last, that the launcher makes this configuration of
/// that scenario bit for bit ([`Scenario::run_config`]), so that nothing it does not carry (stray
/// entries past the counts, reserved bytes, an edge the wrong way round) is let through.
pub fn check_run_config(config: &RunConfig) -> Result<(), ScenarioError> {
    let scenario = Scenario::of_run_config(config)?;
    scenario.validate_run()?;
    same_as_made(config, &scenario.run_config(config.launcher_pid))
}

impl Scenario {
    /// The scenario a run configuration carries: its rate, law, robot, `[plant]` (without the
    /// external model's program, which stays on the run's host), `[sensing]`, robots and edges;
    /// the rest (duration, restarts, hang timeout, …) as the default scenario has it, unchecked
    /// by [`Scenario::validate_run`]. Refused: model codes no plant of this build runs, an event
    /// kind it does not know, more robots or edges than a configuration holds.
    pub fn of_run_config(c: &RunConfig) -> Result<Self, ScenarioError> {
        let events = c.events().map_err(|e| ScenarioError::Events { value: e.code.to_string(), why: e.to_string() })?;
        let plant = plant_section(c)?;
        let sensing = sensing_section(c)?;
        if c.robot_count as usize > MAX_ROBOTS {
            return Err(ScenarioError::TooManyRobots { count: c.robot_count as usize, max: MAX_ROBOTS });
        }
        if c.edge_count as usize > MAX_EDGES {
            return Err(ScenarioError::TooManyEdges { count: c.edge_count as usize, max: MAX_EDGES });
        }
        let robots = c
            .initial_poses()
            .iter()
            .map(|p| RobotStart { pose: [p.x_m, p.y_m, p.theta_rad], agent: None, params: Default::default() })
            .collect();
        let edges = c.edges().iter().map(|e| EdgeDef { between: [e.i, e.j], distance: e.distance_m }).collect();
        Ok(Self {
            rate_hz: c.rate_hz,
            gain: c.gain,
            velocity: c.velocity_mps,
            hold_ticks: c.hold_ticks,
            robot: RobotModel {
                axle_track: c.axle_track_m,
                lookahead: Some(c.lookahead_m),
                max_wheel_speed: c.max_wheel_speed_mps,
            },
            plant,
            sensing,
            robots,
            edges,
            shape: None,
            derived_edges: false,
            events: Some(events),
            ..Scenario::default_scenario()
        })
    }
}

/// `[plant]` as a run configuration carries it.
fn plant_section(c: &RunConfig) -> Result<PlantSection, ScenarioError> {
    let (model, step_timeout_s) = match c.plant_params()? {
        PlantParams::Kinematic => (PlantModel::Kinematic, None),
        PlantParams::Dynamic(_) => (PlantModel::Dynamic, None),
        PlantParams::External(e) => (PlantModel::External, Some(f64::from(e.step_timeout_ms) / 1000.0)),
    };
    let p = &c.plant;
    Ok(PlantSection {
        model,
        mass_kg: p.mass_kg,
        yaw_inertia_kgm2: Some(p.yaw_inertia_kgm2),
        wheel_radius_m: p.wheel_radius_m,
        velocity_gain: p.velocity_gain,
        max_torque_nm: p.max_torque_nm,
        substep_s: p.substep_s,
        program: None,
        step_timeout_s,
    })
}

/// `[sensing]` as a run configuration carries it.
fn sensing_section(c: &RunConfig) -> Result<SensingSection, ScenarioError> {
    let (model, range_bearing) = match c.sensor_model()? {
        SensorModel::Camera => (SensingModel::Camera, None),
        SensorModel::RangeBearing(v) => {
            (SensingModel::RangeBearing, Some(RangeBearingSection { range_m: v.range_m, fov_deg: v.fov_deg }))
        }
    };
    let s = c.sensor();
    Ok(SensingSection {
        model,
        range_bearing,
        noise_std_m: s.noise_std_m,
        delay_ticks: s.delay_ticks,
        dropout: s.dropout,
        frame: s.frame,
        heading_noise_std_rad: s.heading_noise_std_rad,
        seed: s.seed,
    })
}

/// `got` is `made` (what the launcher makes of the scenario `got` carries), or the first field
/// that differs, named with both values.
fn same_as_made(got: &RunConfig, made: &RunConfig) -> Result<(), ScenarioError> {
    fn differ<T: PartialEq + std::fmt::Debug>(field: String, got: &T, made: &T) -> Result<(), ScenarioError> {
        if got == made {
            return Ok(());
        }
        Err(ScenarioError::NotLaunched { field, value: format!("{got:?}"), made: format!("{made:?}") })
    }
    for (k, (g, m)) in got.initial_poses.iter().zip(&made.initial_poses).enumerate() {
        differ(format!("initial_poses[{k}]"), g, m)?;
    }
    for (k, (g, m)) in got.edges.iter().zip(&made.edges).enumerate() {
        differ(format!("edges[{k}]"), g, m)?;
    }
    let (gp, mp, gs, ms) = (&got.plant, &made.plant, &got.sensing, &made.sensing);
    differ("_reserved".into(), &got._reserved, &made._reserved)?;
    differ("plant._reserved".into(), &gp._reserved, &mp._reserved)?;
    differ("plant.step_timeout_ms".into(), &gp.step_timeout_ms, &mp.step_timeout_ms)?;
    differ("sensing.frame".into(), &gs.frame, &ms.frame)?;
    differ("sensing._reserved".into(), &gs._reserved, &ms._reserved)?;
    differ("sensing.range_m".into(), &gs.range_m, &ms.range_m)?;
    differ("sensing.fov_deg".into(), &gs.fov_deg, &ms.fov_deg)?;
    // Nothing else can differ (each field was taken over as it is); should it, the whole says so.
    differ("run configuration".into(), got, made)
}
