//! The scenario fixtures: every file under `fixtures/good` loads and validates; every file under
//! `fixtures/bad` is refused with a message that contains each of its `# expect:` lines (the field
//! and the value).

use scenario::Scenario;
use std::path::{Path, PathBuf};

// Fixture helpers: a failed unwrap is a failed test.
#[allow(clippy::unwrap_used)]
fn fixtures(kind: &str) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures").join(kind);
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
}

/// The `# expect:` lines of a fixture.
#[allow(clippy::unwrap_used)]
pub fn expectations(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter_map(|l| l.strip_prefix("# expect: ").map(str::to_string))
        .collect()
}

#[test]
fn good_fixtures_validate() {
    let files = fixtures("good");
    assert!(files.len() >= 3);
    for f in files {
        let s = Scenario::load(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        assert!(s.robots.len() >= 3, "{}", f.display());
    }
}

#[test]
fn bad_fixtures_are_refused_naming_field_and_value() {
    let files = fixtures("bad");
    assert!(files.len() >= 20, "{} bad fixtures", files.len());
    for f in files {
        let expect = expectations(&f);
        assert!(!expect.is_empty(), "{} has no `# expect:` line", f.display());
        let err = match Scenario::load(&f) {
            Ok(_) => panic!("{} was accepted", f.display()),
            Err(e) => e.to_string(),
        };
        for e in &expect {
            assert!(err.contains(e.as_str()), "{}: message `{err}` lacks `{e}`", f.display());
        }
    }
}

#[test]
fn defaults_are_the_papers() {
    let s = Scenario::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/good/minimal.toml")).unwrap();
    assert_eq!((s.rate_hz, s.duration_s, s.gain, s.settle_tolerance, s.hold_ticks), (20.0, 20.0, 0.15, 0.05, 2));
    assert_eq!(s.velocity, [0.25, 0.25 * 3f64.sqrt()]);
    assert_eq!((s.robot.axle_track, s.robot.lookahead_m(), s.robot.max_wheel_speed), (0.331, 0.1655, 0.7));
    assert_eq!(s.name(), "minimal");
    // Today's plant: kinematic robots, an ideal world-frame sensor; the dynamic keys the P3-DX's.
    assert_eq!(s.plant, scenario::PlantSection::default());
    assert_eq!(s.plant.model, scenario::PlantModel::Kinematic);
    let p = (s.plant.mass_kg, s.plant.wheel_radius_m, s.plant.max_torque_nm, s.plant.substep_s);
    assert_eq!(p, (9.0, 0.0975, 3.0, 0.005));
    assert!((s.plant.yaw_inertia() - 9.0 * (0.455f64.powi(2) + 0.381f64.powi(2)) / 12.0).abs() < 1e-15);
    assert!(s.sensing.params().is_ideal());
    assert_eq!((s.sensing.heading_noise_std_rad, s.sensing.seed), (0.0, 0));
    // The shipped default is the paper's Section 4.
    let d = Scenario::default_scenario();
    let dist: Vec<_> = d.edges.iter().map(|e| e.distance).collect();
    assert_eq!(dist, vec![1.0, 2.0, 3f64.sqrt()]);
    assert_eq!(d.robot.max_wheel_speed, 0.7);
}

#[test]
#[allow(clippy::unwrap_used)]
fn only_a_regular_file_of_at_most_1_mib_is_read() {
    let max = scenario::limits::MAX_SCENARIO_BYTES;
    let dir = tempfile::tempdir().unwrap();
    // A device that never ends is not read (it would grow to gigabytes), nor is a folder or a FIFO
    // (opening a FIFO without a writer would block forever).
    let fifo = dir.path().join("fifo.toml");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    // SAFETY: a valid NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    for (path, kind) in
        [(Path::new("/dev/zero"), "a character device"), (dir.path(), "a directory"), (fifo.as_path(), "a FIFO")]
    {
        let e = Scenario::load(path).unwrap_err().to_string();
        assert!(e.contains(&path.display().to_string()) && e.contains(kind), "{e}");
    }
    // One byte over the limit: refused naming it; at the limit, read (and then parsed).
    let big = dir.path().join("big.toml");
    let default = DEFAULT.as_bytes();
    let mut text = default.to_vec();
    text.resize(max as usize + 1, b'\n');
    std::fs::write(&big, &text).unwrap();
    let e = Scenario::load(&big).unwrap_err();
    assert!(matches!(e, scenario::ScenarioError::TooLarge { .. }), "{e}");
    assert!(e.to_string().contains("larger than the limit of 1048576 bytes (1 MiB)"), "{e}");
    text.pop();
    std::fs::write(&big, &text).unwrap();
    assert_eq!(Scenario::load(&big).unwrap().robots.len(), 3);
}

const DEFAULT: &str = scenario::DEFAULT_SCENARIO_TOML;

#[test]
#[allow(clippy::unwrap_used)]
fn the_events_key_picks_the_runs_event_kind() {
    use messages::launch_to_all::EventKind;
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/good");
    let futex = Scenario::load(&dir.join("events_futex.toml")).unwrap();
    assert_eq!(futex.events, Some(EventKind::Futex));
    assert_eq!(futex.run_config(1).events(), Ok(EventKind::Futex));
    let default = Scenario::load(&dir.join("minimal.toml")).unwrap();
    assert_eq!(default.events, None);
    assert_eq!(default.run_config(1).events(), Ok(EventKind::Socket), "socket unless asked");
}

#[test]
#[allow(clippy::unwrap_used)]
fn range_bearing_model_is_chosen_by_its_key_and_crosses_to_the_wire() {
    use messages::launch_to_all::SensingConfig;
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/good/sensing_range_bearing.toml");
    let s = Scenario::load(&path).unwrap();
    assert_eq!(s.sensing.model, scenario::SensingModel::RangeBearing);
    let wire = s.run_config(0).sensing;
    assert_eq!((wire.model, wire.range_m, wire.fov_deg), (SensingConfig::RANGE_BEARING, 4.0, 120.0));
    // Without the key: the camera, with no range-and-bearing parameters on the wire.
    let d = Scenario::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/good/minimal.toml")).unwrap();
    let wire = d.run_config(0).sensing;
    assert_eq!((wire.model, wire.range_m, wire.fov_deg), (SensingConfig::CAMERA, 0.0, 0.0));
}

#[test]
#[allow(clippy::unwrap_used)]
fn every_plant_model_crosses_to_the_wire_with_its_own_parameters() {
    use messages::convert::PlantParams;
    use messages::launch_to_all::PlantConfig;
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/good");
    let s = Scenario::load(&dir.join("plant_external.toml")).unwrap();
    assert_eq!(s.plant.program.as_deref().unwrap()[1], "examples/python/kinematic_model.py");
    let c = s.run_config(0);
    assert_eq!((c.plant.model, c.plant.step_timeout_ms), (PlantConfig::EXTERNAL, 500));
    // The model is told the robots' dynamic parameters, the axle track the robot's.
    assert!(matches!(c.plant_params(), Ok(PlantParams::External(e)) if e.dynamics == s.plant.dynamics(0.331)));
    for (file, code) in [("minimal.toml", PlantConfig::KINEMATIC), ("dynamic.toml", PlantConfig::DYNAMIC)] {
        let c = Scenario::load(&dir.join(file)).unwrap().run_config(0);
        assert_eq!((c.plant.model, c.plant.step_timeout_ms), (code, 0), "{file}");
    }
    // Every model has its name both ways, and its figure rule.
    for m in scenario::PlantModel::ALL {
        assert_eq!(m.as_str().parse::<scenario::PlantModel>(), Ok(m));
    }
    assert!(!scenario::PlantModel::Kinematic.reports_wheels() && scenario::PlantModel::External.reports_wheels());
}
