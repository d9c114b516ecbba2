//! Unit tests of the example's law as a user writes them: a sample and a configuration from the
//! builders of `messages` (`Sensing::of_robot`, `RunConfig::paper`), no process, no struct literal.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use agents::{Controller, PaperLaw};
use messages::Pose;
use messages::launch_to_all::RunConfig;
use messages::plant_to_agent::Sensing;
use rust_agent::{SpacedLaw, Spacing};

#[test]
fn far_apart_it_is_the_paper_s_law() {
    let config = RunConfig::paper();
    let mut mine = SpacedLaw::new(&config, Spacing::default());
    let mut paper = PaperLaw::from_config(&config);
    // Every robot at the start of the paper's run (about 4 m too far apart).
    for id in 1..=3 {
        let s = config.ideal_sensing(id, 0);
        assert_eq!(mine.command(&s, &config), Controller::command(&mut paper, &s, &config), "robot {id}");
    }
}

#[test]
fn a_neighbour_closer_than_the_safe_distance_pushes_it_away() {
    let config = RunConfig::paper().with_velocity([0.0, 0.0]);
    // Robot 1 heading +x with neighbour 2 0.3 m ahead, whose desired distance is 0.3 m too: the
    // gradient law asks for nothing, the spacing term backs the robot off.
    let s = Sensing::of_robot(1).with_pose(Pose::new(0.0, 0.0, 0.0)).with_neighbour(2, [0.3, 0.0], 0.3);
    let w = SpacedLaw::new(&config, Spacing::default()).command(&s, &config);
    assert!(w.left_mps < 0.0 && w.right_mps < 0.0, "{w:?}");
    let paper = Controller::command(&mut PaperLaw::from_config(&config), &s, &config);
    assert_eq!(paper, messages::WheelSpeeds::ZERO);
    // Beyond a smaller safe distance it stands still too.
    let tight = Spacing { safe_distance_m: 0.2, ..Spacing::default() };
    assert_eq!(SpacedLaw::new(&config, tight).command(&s, &config), messages::WheelSpeeds::ZERO);
}
