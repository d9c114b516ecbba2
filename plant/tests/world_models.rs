//! The world with the `[plant]` and `[sensing]` models, in one process (the math the processes
//! run): the dynamic plant settles within its torque limit; the sensor's delay, dropout and body
//! frame reach the agent as specified; the defaults are today's plant.
// Tests: a failed unwrap is a failed test, with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use math::sensor::SensorFrame;
use plant::world::World;
use scenario::{PlantModel, Scenario};

struct Trace {
    max_errors: Vec<f64>,
    max_torque: f64,
    robot1_wheels: Vec<(f64, f64)>,
}

fn simulate(s: &Scenario) -> Trace {
    let config = s.run_config(0);
    let controller = agents::PaperLaw::from_config(&config);
    let mut world = World::new(&config).unwrap();
    let mut t = Trace { max_errors: Vec::new(), max_torque: 0.0, robot1_wheels: Vec::new() };
    for k in 0..=s.last_tick(s.duration_s) {
        let time = s.tick_time_s(k);
        let cmds: Vec<_> =
            (1..=config.robot_count).map(|id| Some(controller.command(&world.sensing(id, k, time)).unwrap())).collect();
        let f = world.step(k, time, &cmds).unwrap();
        t.max_errors.push(f.edges().iter().map(|e| e.error_m.abs()).fold(0.0, f64::max));
        for r in f.robots() {
            t.max_torque = t.max_torque.max(r.torque_nm[0].abs()).max(r.torque_nm[1].abs());
        }
        t.robot1_wheels.push((f.robots[0].applied.left_mps, f.robots[0].wheels.left_mps));
    }
    t
}

fn settling_time(s: &Scenario, errors: &[f64]) -> f64 {
    errors.iter().rposition(|e| *e >= s.settle_tolerance).map_or(0, |k| k + 1) as f64 * s.dt_s()
}

#[test]
fn dynamic_plant_settles_within_the_torque_limit() {
    let mut s = Scenario::default_scenario();
    s.plant.model = PlantModel::Dynamic;
    s.validate().unwrap();
    let t = simulate(&s);
    let settle = settling_time(&s, &t.max_errors);
    assert!((5.0..12.0).contains(&settle), "settles at {settle} s");
    assert!(*t.max_errors.last().unwrap() < 1e-3);
    // The limit is reached (the start is a large step) and never exceeded.
    assert_eq!(t.max_torque, s.plant.max_torque_nm);
    // The wheels lag the command: at t = 0 robot 1's left wheel is at rest, commanded otherwise.
    let (cmd, actual) = t.robot1_wheels[1];
    assert!(actual != cmd, "{cmd} {actual}");
    let kinematic = simulate(&Scenario::default_scenario());
    assert_eq!(kinematic.max_torque, 0.0);
    assert!(kinematic.robot1_wheels.iter().all(|(c, a)| c == a));
}

#[test]
fn a_weaker_motor_settles_later() {
    let mut s = Scenario::default_scenario();
    s.plant.model = PlantModel::Dynamic;
    let strong = settling_time(&s, &simulate(&s).max_errors);
    s.plant.max_torque_nm = 0.1;
    s.validate().unwrap();
    let t = simulate(&s);
    assert!(t.max_torque <= 0.1);
    let weak = settling_time(&s, &t.max_errors);
    assert!(weak > strong, "{weak} vs {strong}");
}

#[test]
fn delayed_sensor_reports_the_displacements_of_delay_ticks_ago() {
    let ideal = Scenario::default_scenario();
    let mut late = ideal.clone();
    late.sensing.delay_ticks = 3;
    late.validate().unwrap();
    let (ci, cl) = (ideal.run_config(0), late.run_config(0));
    let (mut wi, mut wl) = (World::new(&ci).unwrap(), World::new(&cl).unwrap());
    let w = messages::WheelSpeeds::new(0.3, 0.5);
    let mut ideal_readings = Vec::new();
    for k in 0..10u64 {
        let (a, b) = (wi.sensing(2, k, 0.0), wl.sensing(2, k, 0.0));
        ideal_readings.push(a.neighbours);
        let expected = &ideal_readings[k.saturating_sub(3) as usize];
        assert_eq!(&b.neighbours, expected, "tick {k}");
        assert_eq!(b.pose, a.pose, "the robot's own pose is not delayed");
        wi.step(k, 0.0, &[Some(w); 3]).unwrap();
        wl.step(k, 0.0, &[Some(w); 3]).unwrap();
    }
}

#[test]
fn dropout_leaves_neighbours_out_and_the_law_uses_the_rest() {
    let mut s = Scenario::default_scenario();
    s.sensing.dropout = 0.5;
    s.sensing.seed = 9;
    s.validate().unwrap();
    let config = s.run_config(0);
    let world = World::new(&config).unwrap();
    let controller = agents::PaperLaw::from_config(&config);
    let counts: Vec<u32> = (0..400).map(|k| world.sensing(1, k, 0.0).neighbour_count).collect();
    let missing = counts.iter().map(|c| 2 - c).sum::<u32>() as f64 / 800.0;
    assert!((missing - 0.5).abs() < 0.08, "{missing}");
    let k = counts.iter().position(|c| *c == 0).unwrap() as u64;
    // With no neighbour seen the law is v*: robot 1 (heading +x) drives towards v*.
    let sample = world.sensing(1, k, 0.0);
    assert_eq!(sample.neighbours().len(), 0);
    let only_vstar = controller.command(&sample).unwrap();
    let v = math::kinematics::wheel_speeds_for_velocity(0.0, nalgebra::Vector2::from(s.velocity), &controller.robot);
    let v = math::kinematics::scale_to_limit(v, 0.7);
    assert_eq!(only_vstar, v.into());
}

#[test]
fn body_frame_with_the_true_heading_gives_the_world_frame_command() {
    let world_frame = Scenario::default_scenario();
    let mut body = world_frame.clone();
    body.sensing.frame = SensorFrame::Body;
    body.validate().unwrap();
    let (cw, cb) = (world_frame.run_config(0), body.run_config(0));
    let (ww, wb) = (World::new(&cw).unwrap(), World::new(&cb).unwrap());
    let controller = agents::PaperLaw::from_config(&cw);
    for id in 1..=3 {
        let (a, b) = (ww.sensing(id, 0, 0.0), wb.sensing(id, 0, 0.0));
        assert_eq!(b.frame, 1);
        // Robot 2 heads +y: its neighbours' body-frame x is the world's y.
        if id == 2 {
            let (aw, bb) = (a.neighbours[0].displacement_m, b.neighbours[0].displacement_m);
            assert!((bb[0] - aw[1]).abs() < 1e-12 && (bb[1] + aw[0]).abs() < 1e-12, "{aw:?} {bb:?}");
        }
        let (ca, cb) = (controller.command(&a).unwrap(), controller.command(&b).unwrap());
        assert!((ca.left_mps - cb.left_mps).abs() < 1e-12 && (ca.right_mps - cb.right_mps).abs() < 1e-12);
    }
    // Heading noise: only v* is turned by the heading error (the neighbour terms are measured
    // and applied in the body frame), so the formation still settles.
    body.sensing.heading_noise_std_rad = 0.05;
    body.validate().unwrap();
    let t = simulate(&body);
    assert!(settling_time(&body, &t.max_errors) < 15.0);
}
