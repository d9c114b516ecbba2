//! The external plant model (`[plant] model = "external"`, `launch --plant-model`) across real
//! processes, with the Python reference model `examples/python/kinematic_model.py`: it gives the
//! built-in kinematic plant's poses; a model program that exits, hangs, answers NaN or the wrong
//! tick ends the run with exit 1 naming it, the run folder complete to the last good tick; bad
//! `[plant]` keys are refused naming field and value. All lockstep, 2 s of simulated time.

use crate::models::{WATCHDOG, f, poses, rows, scenario_with};
use std::path::{Path, PathBuf};
use tests::*;

fn model_script() -> PathBuf {
    repo_root().join("examples/python/kinematic_model.py")
}

/// `launch` in lockstep for 2 s with `extra`, socket events (the Python binding's only kind).
fn run(scenario: Option<&Path>, out: &Path, extra: &[&str]) -> Finished {
    let domain = unique_domain("extmodel");
    let mut args = vec!["--mode", "lockstep", "--quiet", "--no-plots", "--no-mcap", "--duration", "2"];
    args.extend(["--events", "socket", "--out", out.to_str().unwrap()]);
    if let Some(s) = scenario {
        args.extend(["--scenario", s.to_str().unwrap()]);
    }
    args.extend_from_slice(extra);
    let done = launch(&args, &domain, WATCHDOG);
    assert_domain_clean(&domain);
    done
}

/// The `--plant-model` value of the reference model with `args`.
fn plant_model(args: &str) -> String {
    format!("{} {} {args}", venv_python().display(), model_script().display())
}

#[test]
fn the_external_kinematic_model_gives_the_built_in_kinematic_poses() {
    let _cpu = shared_cpu();
    let tmp = tempfile::tempdir().unwrap();
    let (built_in, external) = (tmp.path().join("built-in"), tmp.path().join("external"));
    let done = run(None, &built_in, &[]);
    assert!(done.status.success(), "{}", done.stderr);
    let done = run(None, &external, &["--plant-model", &plant_model("")]);
    assert!(done.status.success(), "{}", done.stderr);
    let s = summary(&external);
    assert_eq!((s["plant"].as_str(), s["ticks"].as_u64(), s["complete"].as_bool()), (Some("external"), Some(41), Some(true)));
    let (a, b) = (rows(&poses(&built_in)), rows(&poses(&external)));
    assert_eq!(a.len(), 41 * 3);
    assert_eq!(a.len(), b.len());
    let mut largest: f64 = 0.0;
    for (ra, rb) in a.iter().zip(&b) {
        assert_eq!(ra[..3], rb[..3], "tick, time and robot");
        // x, y, θ; and the commands applied (the same poses give the same sensing and commands).
        for k in [3, 4, 5, 6, 7] {
            largest = largest.max((f(&ra[k]) - f(&rb[k])).abs());
        }
    }
    assert!(largest <= 1e-9, "the external model's poses differ from the built-in ones by {largest}");
    // The model did move the robots: the formation is well on its way after 2 s.
    assert!(f(&b[b.len() - 1][3]) != f(&b[2][3]));
}

#[test]
fn a_model_that_exits_hangs_or_answers_garbage_ends_the_run_naming_it() {
    let _cpu = shared_cpu();
    let tmp = tempfile::tempdir().unwrap();
    let good = tmp.path().join("good");
    let done = run(None, &good, &["--plant-model", &plant_model("")]);
    assert!(done.status.success(), "{}", done.stderr);
    let good_rows = rows(&poses(&good));
    let python = venv_python();
    for (fault, plant_says, launch_says) in [
        ("exit@5", None, "exited during tick 5 (exit code 3)"),
        ("hang@5", Some("did not answer tick 5 within 300 ms"), "failed during tick 5"),
        ("nan@5", Some("robot 1's pose.x_m = NaN is not a finite number"), "failed during tick 5"),
        ("tick@5", Some("it answers tick 6, not 5"), "failed during tick 5"),
    ] {
        let program = format!(
            "[plant]\nmodel = \"external\"\nprogram = [{:?}, {:?}, \"--fault\", {fault:?}]\nstep_timeout_s = 0.3\n",
            python.display().to_string(),
            model_script().display().to_string()
        );
        let scenario = scenario_with(tmp.path(), &fault.replace('@', "-"), &program);
        let out = tmp.path().join(fault.replace('@', "-"));
        let done = run(Some(&scenario), &out, &[]);
        assert_eq!(done.status.code(), Some(1), "{fault}: {}", done.stderr);
        let line = done.stderr.lines().find(|l| l.starts_with("launch: error:")).unwrap_or_default();
        assert!(line.contains("plant model program") && line.contains("kinematic_model.py"), "{fault}: {}", done.stderr);
        assert!(line.contains(launch_says) && line.contains("holds the 5 frames"), "{fault}: {}", done.stderr);
        if let Some(says) = plant_says {
            assert!(done.stderr.contains(says), "{fault}: {}", done.stderr);
        }
        // The run folder: complete up to the last good tick, and says that it is not complete.
        let s = summary(&out);
        assert_eq!((s["ticks"].as_u64(), s["complete"].as_bool()), (Some(5), Some(false)), "{fault}");
        assert_eq!(recorded_ticks(&out), 5, "{fault}");
        assert_eq!(rows(&poses(&out)), good_rows[..15], "{fault}: the good ticks are the good run's");
    }
}

#[test]
fn bad_plant_keys_and_programs_are_refused_naming_field_and_value() {
    let tmp = tempfile::tempdir().unwrap();
    let refused = |extra: &str, args: &[&str], expect: &[&str]| {
        let scenario = scenario_with(tmp.path(), "bad", extra);
        let done = run(Some(&scenario), &tmp.path().join("out"), args);
        assert_eq!(done.status.code(), Some(2), "{extra} {args:?}: {}", done.stderr);
        for e in expect {
            assert!(done.stderr.contains(e), "{extra} {args:?}: wanted {e}: {}", done.stderr);
        }
    };
    refused("[plant]\nmodel = \"external\"\n", &[], &["`plant.model` = \"external\" needs `plant.program`"]);
    refused("[plant]\nmodel = \"mujoco\"\n", &[], &["model", "unknown variant `mujoco`"]);
    refused(
        "[plant]\nprogram = [\"python3\", \"m.py\"]\n",
        &[],
        &["`plant.program` is given but `plant.model` = \"kinematic\""],
    );
    refused(
        "[plant]\nmodel = \"external\"\nprogram = [\"no-such-model-program\"]\n",
        &[],
        &["`plant.program` = [\"no-such-model-program\"]", "is in no folder of PATH"],
    );
    refused(
        "[plant]\nmodel = \"external\"\nprogram = [\"python3\"]\nstep_timeout_s = -1.0\n",
        &[],
        &["`plant.step_timeout_s` must be positive, got -1"],
    );
    refused("", &["--plant-model", "/no/such/model"], &["`plant.program`", "/no/such/model", "cannot be started"]);
    refused("", &["--plant-model", ""], &["`plant.program` = []", "the program is empty"]);
}
