//! The plant models and the sensor model across real processes: a noisy, late, lossy body-frame
//! sensor gives the same run bit for bit for the same scenario and seed (lockstep twice, and
//! realtime against lockstep) and another run for another seed; the dynamic plant settles within
//! its torque limit; the default scenario is today's kinematic plant with an ideal sensor.

use std::path::{Path, PathBuf};
use std::time::Duration;
use tests::*;

pub(crate) const WATCHDOG: Duration = Duration::from_secs(120);

pub(crate) fn scenarios_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios")
}

/// The paper's scenario with `extra` (TOML tables) appended, written into `dir`.
pub(crate) fn scenario_with(dir: &Path, name: &str, extra: &str) -> PathBuf {
    let base = std::fs::read_to_string(scenarios_dir().join("default.toml")).unwrap();
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, format!("{base}\n{extra}\n")).unwrap();
    path
}

pub(crate) fn run(mode: &str, scenario: &Path, out: &Path, extra: &[&str]) -> Finished {
    let domain = unique_domain(mode);
    let mut args = vec![
        "--mode",
        mode,
        "--quiet",
        "--no-plots",
        "--scenario",
        scenario.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let f = launch(&args, &domain, WATCHDOG);
    assert!(f.status.success(), "launch failed: {:?}\nstdout:\n{}\nstderr:\n{}", f.status, f.stdout, f.stderr);
    assert_domain_clean(&domain);
    f
}

pub(crate) fn poses(dir: &Path) -> String {
    std::fs::read_to_string(dir.join("poses.csv")).unwrap()
}

/// The rows of poses.csv as fields, without the header.
pub(crate) fn rows(csv: &str) -> Vec<Vec<String>> {
    csv.lines().skip(1).map(|l| l.split(',').map(str::to_string).collect()).collect()
}

pub(crate) fn f(s: &str) -> f64 {
    s.parse().unwrap_or_else(|e| panic!("`{s}`: {e}"))
}

pub(crate) const CAMERA: &str =
    "[sensing]\nnoise_std_m = 0.03\ndelay_ticks = 2\ndropout = 0.2\nframe = \"body\"\nheading_noise_std_rad = 0.02\n";

#[test]
fn dynamic_plant_settles_within_the_torque_limit() {
    let _cpu = shared_cpu();
    let tmp = tempfile::tempdir().unwrap();
    run("lockstep", &scenarios_dir().join("dynamic.toml"), tmp.path(), &[]);
    let s = summary(tmp.path());
    assert_eq!(s["plant"], "dynamic");
    assert_eq!(s["settled"], true);
    let t = s["settling_time_s"].as_f64().unwrap();
    assert!((5.0..12.0).contains(&t), "settles at {t} s");
    let rows = rows(&poses(tmp.path()));
    assert_eq!(rows.len(), 3 * 401);
    let torques: Vec<f64> = rows.iter().flat_map(|r| [f(&r[11]), f(&r[12])]).collect();
    let max = torques.iter().map(|t| t.abs()).fold(0.0, f64::max);
    assert!(max <= 3.0, "largest |torque| {max} N·m");
    assert_eq!(max, 3.0, "the start's large step reaches the limit");
    assert_eq!(s["max_torque_nm"].as_f64().unwrap(), max);
    // The wheels lag their commands: at tick 0 they are at rest.
    assert!(rows.iter().take(3).all(|r| f(&r[9]) == 0.0 && f(&r[10]) == 0.0));
    assert!(rows.iter().take(3).any(|r| f(&r[6]) != 0.0));
    // Once settled they turn at the commanded speed, 0.5 m/s.
    let last = &rows[rows.len() - 1];
    assert!((f(&last[9]) - f(&last[6])).abs() < 1e-3 && (f(&last[9]) - 0.5).abs() < 1e-3, "{last:?}");
}

#[test]
fn default_scenario_is_the_kinematic_plant_with_an_ideal_sensor() {
    let _cpu = shared_cpu();
    let tmp = tempfile::tempdir().unwrap();
    let explicit = scenario_with(
        tmp.path(),
        "explicit",
        "[plant]\nmodel = \"kinematic\"\n\n[sensing]\nnoise_std_m = 0.0\ndelay_ticks = 0\ndropout = 0.0\nframe = \"world\"\nseed = 99\n",
    );
    let (a, b) = (tmp.path().join("default"), tmp.path().join("explicit"));
    run("lockstep", &scenarios_dir().join("default.toml"), &a, &[]);
    run("lockstep", &explicit, &b, &[]);
    assert_eq!(poses(&a), poses(&b));
    assert_eq!(std::fs::read(a.join("errors.csv")).unwrap(), std::fs::read(b.join("errors.csv")).unwrap());
    let s = summary(&a);
    assert_eq!((s["plant"].as_str(), s["max_torque_nm"].as_f64()), (Some("kinematic"), Some(0.0)));
    assert_eq!(s["settling_time_s"].as_f64(), Some(7.55));
    // Kinematic: the wheels are the command, the torques 0.
    for r in rows(&poses(&a)) {
        assert_eq!((&r[9], &r[10], &r[11], &r[12]), (&r[6], &r[7], &"0".to_string(), &"0".to_string()), "{r:?}");
    }
}

#[test]
fn bad_study_flags_are_refused_naming_the_flag() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("mc");
    let montecarlo = |extra: &[&str]| {
        let mut cmd = std::process::Command::new(bin("launch"));
        cmd.args(["montecarlo", "--runs", "2", "--out"]).arg(&out).args(extra);
        Watched::spawn(cmd, "launch montecarlo").wait(WATCHDOG)
    };
    for (flag, value, expect) in [
        // Each names its flag, not the scenario key it overrides.
        ("--dropout", "1.5", "`--dropout` must be in [0, 1), got 1.5"),
        ("--noise", "-0.1", "`--noise` must not be negative, got -0.1"),
        ("--delay", "5000", "`--delay` must be in [0, 1000], got 5000"),
        ("--plant", "bullet", "`bullet` is not a plant model"),
        // The box the starts are drawn from: an empty or absurd one is refused, not a panic.
        ("--box", "0", "`--box` must be positive, got 0"),
        ("--box", "1e9", "`--box` must be in (0, 10000], got 1000000000"),
        ("--rate", "1e6", "`--rate` must be in (0, 10000], got 1000000"),
        ("--max-wheel-speed", "nan", "`--max-wheel-speed` must be a finite number, got NaN"),
    ] {
        let f = montecarlo(&[flag, value]);
        assert_eq!(f.status.code(), Some(2), "{flag} {value}: {}", f.stderr);
        assert!(f.stderr.contains(expect), "{flag} {value}: {}", f.stderr);
        assert!(!out.exists(), "{flag} {value}: nothing written");
    }
}

#[test]
fn range_bearing_sensor_hides_the_neighbours_out_of_range_or_out_of_view() {
    use math::kinematics::control_point;
    use math::sensor::FieldOfView;
    let _cpu = shared_cpu();
    let tmp = tempfile::tempdir().unwrap();
    let (range_m, fov_deg) = (6.0, 120.0);
    let scenario = scenario_with(
        tmp.path(),
        "range-bearing",
        &format!(
            "[sensing]\nmodel = \"range_bearing\"\n\n[sensing.range_bearing]\nrange_m = {range_m}\nfov_deg = {fov_deg}\n"
        ),
    );
    let out = tmp.path().join("run");
    run("lockstep", &scenario, &out, &[]);
    let rec = launch::run_folder::recording::read_recording(&out.join("run.bin")).unwrap();
    assert_eq!(rec.header.scenario.sensing.model, scenario::SensingModel::RangeBearing);
    let view = FieldOfView { range_m, fov_deg };
    let c = rec.header.scenario.robot.lookahead_m();
    let neighbours = |i: u32| -> Vec<u32> {
        rec.header
            .scenario
            .edges
            .iter()
            .filter_map(|e| match e.between {
                [a, b] if a == i => Some(b),
                [a, b] if b == i => Some(a),
                _ => None,
            })
            .collect()
    };
    let (mut hidden, mut present) = (0, 0);
    for frame in &rec.frames {
        let point = |id: u32| control_point(&math::Pose::from(frame.robots[id as usize - 1].sensing.pose), c);
        for (index, r) in frame.robots.iter().enumerate() {
            let i = index as u32 + 1;
            let heading = r.sensing.pose.theta_rad;
            let got: Vec<u32> = r.sensing.neighbours.iter().map(|n| n.id).collect();
            for j in neighbours(i) {
                let d = point(j) - point(i);
                // Far from the edges of the view, where rounding cannot decide.
                let bearing = math::sensor::rotate(-heading, d);
                let angle = bearing.y.atan2(bearing.x).abs().to_degrees();
                if (d.norm() - range_m).abs() < 1e-6 || (angle - fov_deg / 2.0).abs() < 1e-6 {
                    continue;
                }
                let seen = view.sees(d, heading);
                assert_eq!(
                    got.contains(&j),
                    seen,
                    "tick {} robot {i} neighbour {j}: {:.3} m at {angle:.1}°",
                    frame.tick,
                    d.norm()
                );
                if seen { present += 1 } else { hidden += 1 }
            }
        }
    }
    // At the start robot 1 (at the origin, heading +x) sees robot 2 (5 m ahead) but not robot 3
    // (5.7 m away, 69° to its left).
    let first: Vec<u32> = rec.frames[0].robots[0].sensing.neighbours.iter().map(|n| n.id).collect();
    assert_eq!(first, [2]);
    assert!(hidden > 0 && present > 0, "{hidden} hidden, {present} present");
}

#[test]
fn bad_range_bearing_keys_are_refused_naming_field_and_value() {
    let tmp = tempfile::tempdir().unwrap();
    for (keys, expect) in [
        ("range_m = 3.0\nfov_deg = 0.0", "`sensing.range_bearing.fov_deg` must be positive, got 0"),
        ("range_m = 3.0\nfov_deg = 400.0", "`sensing.range_bearing.fov_deg` must be in (0, 360], got 400"),
        ("range_m = 0.0\nfov_deg = 90.0", "`sensing.range_bearing.range_m` must be positive, got 0"),
        ("range_m = -1.0\nfov_deg = 90.0", "`sensing.range_bearing.range_m` must be positive, got -1"),
    ] {
        let path = scenario_with(
            tmp.path(),
            "bad",
            &format!("[sensing]\nmodel = \"range_bearing\"\n\n[sensing.range_bearing]\n{keys}\n"),
        );
        let mut cmd = std::process::Command::new(bin("launch"));
        cmd.args(["--mode", "lockstep", "--quiet", "--no-plots", "--scenario"])
            .arg(&path)
            .arg("--out")
            .arg(tmp.path().join("out"));
        let f = Watched::spawn(cmd, "launch").wait(WATCHDOG);
        assert_eq!(f.status.code(), Some(2), "{keys}: {}", f.stderr);
        assert!(f.stderr.contains(expect), "{keys}: {}", f.stderr);
    }
}
