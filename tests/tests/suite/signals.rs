//! Termination signals in every phase (issue 26, item 1): `timeout` (SIGTERM, then SIGCONT) and a
//! SIGTERM followed at once by SIGCONT stop a lockstep run, whose ticks never wait; a signal while
//! the launcher writes the run folder stops the writing, leaves no partial file, and `launch
//! report` writes the rest. Each test acts on what run.bin or the folder holds, never on a sleep.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};
use tests::*;

const WATCHDOG: Duration = Duration::from_secs(120);
/// docs/supervision.md's bound from a signal to the launcher's exit (a run's folder written in
/// at most 5 s, its children ended in at most 2 s), with room for a loaded machine.
const EXIT_BOUND: Duration = Duration::from_secs(10);

/// A lockstep run long enough that no test sees its end (2,000,001 ticks).
fn endless(out: &Path) -> Vec<String> {
    ["--mode", "lockstep", "--duration", "100000", "--quiet", "--no-plots", "--no-mcap", "--out"]
        .iter()
        .map(|s| s.to_string())
        .chain([out.display().to_string()])
        .collect()
}

fn names(dir: &Path) -> Vec<String> {
    let mut n: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    n.sort();
    n
}

/// The interrupted run's folder: its summary counts what run.bin holds, far short of the end.
fn assert_interrupted_folder(dir: &Path, f: &Finished) {
    let s = summary(dir);
    let frames = recorded_ticks(dir);
    assert_eq!(s["complete"], false, "{s}");
    assert_eq!(s["ticks"].as_u64().unwrap(), frames, "{s}");
    assert!((100..2_000_001).contains(&frames), "{frames} ticks: {}", tail(&f.stderr, 20));
    assert!(!names(dir).iter().any(|n| n.contains(".tmp")), "{:?}", names(dir));
}

#[test]
fn timeout_stops_a_lockstep_run_whose_ticks_never_wait() {
    let _cpu = shared_cpu();
    let domain = unique_domain("timeout");
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    // `timeout` sends SIGTERM, then SIGCONT: the pair that once left the run going.
    let mut cmd = Command::new("timeout");
    cmd.arg("3").arg(bin("launch")).args(endless(&out)).args(["--domain", &domain]);
    let f = Watched::spawn(cmd, "timeout 3 launch").wait(WATCHDOG);
    // 124: timeout's own code for a command it had to signal (and that then ended).
    assert_eq!(f.status.code(), Some(124), "{} {}", tail(&f.stdout, 5), tail(&f.stderr, 20));
    assert!(f.stdout.contains("interrupted"), "{}", tail(&f.stdout, 20));
    assert_domain_clean(&domain);
    assert_interrupted_folder(&out, &f);
}

#[test]
fn sigterm_then_sigcont_stops_a_lockstep_run_at_once() {
    let _cpu = shared_cpu();
    for (first, then) in [(libc::SIGTERM, libc::SIGCONT), (libc::SIGINT, libc::SIGCONT), (libc::SIGHUP, libc::SIGCONT)]
    {
        let domain = unique_domain("termcont");
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("run");
        let args = endless(&out);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let run = start_launch(&args, &domain);
        wait_for_ticks(&out, 100);
        signal(run.pid(), first);
        signal(run.pid(), then);
        let sent = Instant::now();
        let f = run.wait(WATCHDOG);
        let took = sent.elapsed();
        assert!(took < EXIT_BOUND, "signal {first}: took {took:?}:\n{}", tail(&f.stderr, 20));
        assert_eq!(f.status.code(), Some(130), "signal {first}: {}", tail(&f.stderr, 20));
        assert_domain_clean(&domain);
        assert_interrupted_folder(&out, &f);
    }
}

#[test]
fn a_signal_while_the_folder_is_written_stops_the_writing_and_report_writes_the_rest() {
    let _cpu = shared_cpu();
    let domain = unique_domain("writesig");
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    // 40,001 ticks of lockstep: its CSVs, run.mcap and figures take most of a second to write.
    let run =
        start_launch(&["--mode", "lockstep", "--duration", "2000", "--quiet", "--out", out.to_str().unwrap()], &domain);
    // summary.json is the first file written after the run; the CSVs, run.mcap and the figures
    // follow from two more passes over the 40,001 frames.
    assert!(
        wait_until(WATCHDOG, || out.join("summary.json").exists()),
        "no summary.json after {WATCHDOG:?}: {} ticks recorded",
        recorded_ticks(&out)
    );
    signal(run.pid(), libc::SIGTERM);
    let sent = Instant::now();
    let f = run.wait(WATCHDOG);
    let took = sent.elapsed();
    assert!(took < EXIT_BOUND, "took {took:?}:\n{}", tail(&f.stderr, 20));
    assert_eq!(f.status.code(), Some(130), "{}", tail(&f.stderr, 20));
    assert!(f.stderr.contains("not written: interrupted"), "{}", tail(&f.stderr, 20));
    assert_domain_clean(&domain);
    // The run was complete; what is there is whole, and no temporary file is left.
    assert_eq!(summary(&out)["complete"], true);
    let have = names(&out);
    assert!(have.contains(&"run.bin".to_string()) && !have.iter().any(|n| n.contains(".tmp")), "{have:?}");
    assert!(!have.contains(&"trajectories.png".to_string()), "the figures were written after the signal: {have:?}");
    // `launch report` writes the rest.
    let r = report(&out);
    assert!(r.status.success(), "{}", tail(&r.stderr, 20));
    for name in ["poses.csv", "errors.csv", "run.mcap", "trajectories.png"] {
        assert!(out.join(name).is_file(), "{name} missing after launch report: {:?}", names(&out));
    }
}
