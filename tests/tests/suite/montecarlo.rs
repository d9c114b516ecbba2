//! `launch montecarlo`: a few dozen real three-robot runs from seeded random starts; every one
//! settles, and the report is consistent with its runs.

use std::time::Duration;
use tests::*;

#[test]
fn a_few_dozen_random_starts_all_settle() {
    let _cpu = shared_cpu();
    let tmp = tempfile::tempdir().unwrap();
    let mut cmd = std::process::Command::new(bin("launch"));
    cmd.args(["montecarlo", "--runs", "24", "--seed", "1", "--jobs", "2", "--out"]).arg(tmp.path());
    let run = Watched::spawn(cmd, "launch montecarlo");
    let pid = run.pid();
    let f = run.wait(Duration::from_secs(300));
    assert!(f.status.success(), "{}\n{}", f.stdout, f.stderr);
    for job in 0..2 {
        assert_domain_clean(&format!("mc{pid}-{job}"));
    }
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(tmp.path().join("montecarlo.json")).unwrap()).unwrap();
    assert_eq!(j["runs"], 24);
    assert_eq!(j["settled"], 24, "every non-collinear start settles (Proposition 1)");
    let results = j["results"].as_array().unwrap();
    assert_eq!(results.len(), 24);
    let flips = results.iter().filter(|r| r["flipped"] == true).count();
    assert_eq!(j["flips"], flips as u64);
    for r in results {
        let (a, b) = (r["det_start_m2"].as_f64().unwrap(), r["det_end_m2"].as_f64().unwrap());
        assert!(a.abs() >= j["collinear_threshold_m2"].as_f64().unwrap(), "a start below the collinearity threshold");
        assert_eq!(r["flipped"] == true, a.signum() != b.signum());
        assert!(r["final_max_error_m"].as_f64().unwrap() < 0.05);
    }
    let t = &j["settling_time_s"];
    let (p50, p90, max) = (t["p50"].as_f64().unwrap(), t["p90"].as_f64().unwrap(), t["max"].as_f64().unwrap());
    assert!(0.0 < p50 && p50 <= p90 && p90 <= max && max <= 20.0, "{t}");
    let svg = std::fs::read_to_string(tmp.path().join("settling.svg")).unwrap();
    roxmltree::Document::parse(&svg).expect("settling.svg is well-formed");
    // The work folder of the runs is gone; only the report is left.
    let left: Vec<_> = std::fs::read_dir(tmp.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(left.len(), 2, "{left:?}");
}

#[test]
fn a_kinematic_study_above_200_hz_runs() {
    // The dynamic plant's sub-step (5 ms by default) is no concern of the kinematic plant: a run at
    // 1 kHz, whose tick is shorter than the sub-step, is not refused.
    let _cpu = shared_cpu();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("mc");
    let mut cmd = std::process::Command::new(bin("launch"));
    cmd.args(["montecarlo", "--runs", "1", "--seed", "1", "--rate", "1000", "--duration", "2", "--out"]).arg(&out);
    let run = Watched::spawn(cmd, "launch montecarlo --rate 1000");
    let pid = run.pid();
    let f = run.wait(Duration::from_secs(300));
    assert!(f.status.success(), "{}\n{}", f.stdout, f.stderr);
    assert_domain_clean(&format!("mc{pid}-0"));
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("montecarlo.json")).unwrap()).unwrap();
    assert_eq!((j["runs"].as_u64(), j["rate_hz"].as_f64()), (Some(1), Some(1000.0)), "{j}");
    assert_eq!(j["results"].as_array().unwrap().len(), 1);
}
