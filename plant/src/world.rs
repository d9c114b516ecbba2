//! The simulated world: the robots' poses, what each robot senses (through a [`Sensor`] model),
//! and one tick of the robots (through a plant [`Model`]) with the plant's command watchdog.
//! Pure: no I/O, no clock. The wire types meet the math's here and only here.

use crate::models::{Model, ModelFault, StepLink};
use crate::sensors::{Scene, Sensor};
use math::kinematics::{self, DiffDrive, control_point};
use math::{Pose, WheelSpeeds};
use messages::convert::frame_code;
use messages::launch_to_all::RunConfig;
use messages::plant_to_agent::Sensing;
use messages::plant_to_launch::{CommandSource, EdgeState, Frame, RobotState};
use messages::{MAX_EDGES, MAX_ROBOTS};

/// The robots and their last applied commands.
#[derive(Debug)]
pub struct World {
    config: RunConfig,
    robot: DiffDrive,
    poses: Vec<Pose>,
    last_applied: Vec<WheelSpeeds>,
    /// Consecutive ticks each robot's command has been missing.
    missing_streak: Vec<u32>,
    /// For each robot, its neighbours (id, d*).
    neighbours: Vec<Vec<(u32, f64)>>,
    model: Model,
    sensor: Sensor,
}

impl World {
    /// The world at t = 0, as the configuration places it; refused when the configuration names
    /// a plant or sensor model this build does not have, or the external model (which needs a
    /// link to its program: [`World::with_link`]).
    pub fn new(config: &RunConfig) -> Result<Self, crate::error::PlantError> {
        Self::with_link(config, None)
    }

    /// [`World::new`] with the link to an external model's program, if the plant has one.
    pub fn with_link(config: &RunConfig, link: Option<Box<dyn StepLink>>) -> Result<Self, crate::error::PlantError> {
        let n = config.robot_count as usize;
        let mut neighbours = vec![Vec::new(); n];
        for e in config.edges() {
            neighbours[e.i as usize - 1].push((e.j, e.distance_m));
            neighbours[e.j as usize - 1].push((e.i, e.distance_m));
        }
        let poses: Vec<Pose> = config.initial_poses().iter().map(|p| Pose::from(*p)).collect();
        Ok(Self {
            config: *config,
            robot: config.robot(),
            model: Model::new(&config.plant_params()?, config.axle_track_m, &poses, link)
                .ok_or(crate::error::PlantError::NoModelLink)?,
            sensor: Sensor::new(&config.sensor_model()?, config.sensor(), &poses),
            poses,
            last_applied: vec![WheelSpeeds::ZERO; n],
            missing_streak: vec![0; n],
            neighbours,
        })
    }

    pub fn robot_count(&self) -> usize {
        self.poses.len()
    }

    fn point(&self, index: usize) -> nalgebra::Vector2<f64> {
        control_point(&self.poses[index], self.robot.lookahead_m)
    }

    /// What robot `id` senses now: its pose and p_j − p_i for each neighbour j (exactly, or as
    /// the `[sensing]` model reports it).
    pub fn sensing(&self, id: u32, tick: u64, time_s: f64) -> Sensing {
        let scene = Scene { poses: &self.poses, neighbours: &self.neighbours, lookahead_m: self.robot.lookahead_m };
        let sense = self.sensor.sense();
        let reading = sense.read(&scene, id, tick);
        Sensing {
            tick,
            time_s,
            robot_id: id,
            neighbour_count: reading.count as u32,
            pose: self.poses[id as usize - 1].into(),
            neighbours: reading.neighbours,
            heading_rad: reading.heading_rad,
            sent_ns: 0,
            stop: 0,
            frame: frame_code(sense.frame()),
            _reserved: [0; 6],
        }
    }

    /// Runs tick `tick`: `commands[i]` is robot i+1's command of this tick, `None` if it did not
    /// arrive. A missing command is replaced by the robot's last one for up to `hold_ticks` ticks,
    /// then by zero wheel speeds. Every command passes the motors' per-wheel saturation (eq. 25).
    /// Returns the frame (poses and errors at t_k, the commands applied over [t_k, t_k + dt)) and
    /// moves the world to t_{k+1} through the plant model; a model that fails (an external one)
    /// says why, and the run ends.
    pub fn step(
        &mut self,
        tick: u64,
        time_s: f64,
        commands: &[Option<messages::WheelSpeeds>],
    ) -> Result<Frame, ModelFault> {
        let n = self.robot_count();
        let mut robots = [RobotState::default(); MAX_ROBOTS];
        for (i, slot) in robots.iter_mut().enumerate().take(n) {
            let (applied, source) = match commands.get(i).copied().flatten() {
                Some(w) => {
                    self.missing_streak[i] = 0;
                    (kinematics::saturate_each(w.into(), self.robot.max_wheel_speed_mps), CommandSource::Fresh)
                }
                None => {
                    self.missing_streak[i] += 1;
                    if self.missing_streak[i] <= self.config.hold_ticks {
                        (self.last_applied[i], CommandSource::Held)
                    } else {
                        (WheelSpeeds::ZERO, CommandSource::Stopped)
                    }
                }
            };
            self.last_applied[i] = applied;
            *slot = RobotState {
                pose: self.poses[i].into(),
                applied: applied.into(),
                wheels: applied.into(),
                command: source as u8,
                ..Default::default()
            };
        }
        let mut edges = [EdgeState::default(); MAX_EDGES];
        for (slot, e) in edges.iter_mut().zip(self.config.edges()) {
            let distance = (self.point(e.i as usize - 1) - self.point(e.j as usize - 1)).norm();
            *slot = EdgeState { i: e.i, j: e.j, distance_m: distance, error_m: distance - e.distance_m };
        }
        self.model.motion().advance(tick, &mut self.poses, &self.last_applied, self.config.dt_s(), &mut robots[..n])?;
        self.sensor.sense_mut().record(&self.poses);
        Ok(Frame {
            tick,
            time_s,
            robot_count: n as u32,
            edge_count: self.config.edge_count,
            robots,
            edges,
            tick_received_ns: 0,
            sent_ns: 0,
            sensing: [Sensing::default(); MAX_ROBOTS],
        })
    }

    /// The run is over after tick `tick`: the plant model is told (an external one's program).
    pub fn end(&mut self, tick: u64) {
        self.model.motion().end(tick);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use messages::WheelSpeeds;
    use scenario::Scenario;

    /// Runs the closed loop in one process (the same math the processes run), returning the
    /// largest |e_ij| and the mean forward speed of every tick.
    fn simulate(s: &Scenario) -> Vec<(f64, f64, f64)> {
        let config = s.run_config(0);
        let controller = agents::PaperLaw::from_config(&config);
        let mut world = World::new(&config).unwrap();
        let mut out = Vec::new();
        for k in 0..=s.last_tick(s.duration_s) {
            let t = s.tick_time_s(k);
            let cmds: Vec<_> = (1..=config.robot_count)
                .map(|id| Some(controller.command(&world.sensing(id, k, t)).unwrap()))
                .collect();
            let f = world.step(k, t, &cmds).unwrap();
            let max_e = f.edges().iter().map(|e| e.error_m.abs()).fold(0.0, f64::max);
            let speed = f.robots().iter().map(|r| r.applied.forward_mps()).sum::<f64>() / f.robot_count as f64;
            let wheel = f.robots().iter().map(|r| r.applied.max_abs_mps()).fold(0.0, f64::max);
            out.push((max_e, speed, wheel));
        }
        out
    }

    #[test]
    fn default_scenario_settles_in_process() {
        let s = Scenario::default_scenario();
        let trace = simulate(&s);
        let (e0, _, w0) = trace[0];
        assert!((3.5..4.5).contains(&e0), "initial error {e0}");
        assert!((w0 - 0.7).abs() < 1e-12, "starts saturated: {w0}");
        let settle = trace.iter().rposition(|x| x.0 >= s.settle_tolerance).map_or(0, |k| k + 1);
        let t = settle as f64 * s.dt_s();
        eprintln!("settles at {t} s");
        assert!((4.0..10.0).contains(&t), "settling time {t}");
        let (e_end, v_end, w_end) = *trace.last().unwrap();
        assert!(e_end < 1e-3 && (v_end - 0.5).abs() < 1e-3 && (w_end - 0.5).abs() < 1e-2, "{e_end} {v_end} {w_end}");
    }

    #[test]
    fn a_missing_command_is_held_then_stopped() {
        let s = Scenario::default_scenario();
        let config = s.run_config(0);
        let mut world = World::new(&config).unwrap();
        let w = WheelSpeeds::new(0.3, 0.2);
        let f = world.step(0, 0.0, &[Some(w), Some(w), Some(w)]).unwrap();
        assert_eq!(f.robots[1].command, CommandSource::Fresh as u8);
        let sources: Vec<_> = (1..=4)
            .map(|k| {
                let f = world.step(k, 0.0, &[Some(w), None, Some(w)]).unwrap();
                (f.robots[1].command, f.robots[1].applied)
            })
            .collect();
        assert_eq!(sources[0], (CommandSource::Held as u8, w));
        assert_eq!(sources[1], (CommandSource::Held as u8, w));
        assert_eq!(sources[2], (CommandSource::Stopped as u8, WheelSpeeds::ZERO));
        assert_eq!(sources[3], (CommandSource::Stopped as u8, WheelSpeeds::ZERO));
        let f = world.step(5, 0.0, &[Some(w), Some(w), Some(w)]).unwrap();
        assert_eq!((f.robots[1].command, f.robots[1].applied), (CommandSource::Fresh as u8, w));
    }

    #[test]
    fn sensing_reports_neighbour_displacements_of_the_control_points() {
        let s = Scenario::default_scenario();
        let config = s.run_config(0);
        let world = World::new(&config).unwrap();
        let sense = world.sensing(1, 0, 0.0);
        let c = config.lookahead_m;
        // Robot 1 at (0,0) heading +x: p_1 = (c, 0). Robot 2 at (5,0) heading +y: p_2 = (5, c).
        let n2 = sense.neighbours().iter().find(|n| n.id == 2).unwrap();
        assert!((n2.displacement_m[0] - (5.0 - c)).abs() < 1e-12 && (n2.displacement_m[1] - c).abs() < 1e-12);
        assert_eq!(n2.desired_distance_m, 1.0);
        assert_eq!(sense.neighbour_count, 2);
    }
}
