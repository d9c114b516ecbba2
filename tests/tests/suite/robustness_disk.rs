//! Full disks and long runs: the run folder on a small tmpfs the test mounts (as root; skipped
//! with a message otherwise), where the launcher keeps what fits of the most valuable files, says
//! which it could not write and why, and exits 1, after which `launch report` on a copy makes the
//! rest; and a long lockstep run whose launcher does not grow with the run's length.

use launch::run_folder::recording::{EdgeRecord, FrameRecord, RobotRecord};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;
use tests::*;

const WATCHDOG: Duration = Duration::from_secs(120);

/// Every file a complete run folder has.
const ALL: [&str; 13] = [
    "run.bin",
    "summary.json",
    "resources.json",
    "poses.csv",
    "errors.csv",
    "edges.csv",
    "run.mcap",
    "errors.svg",
    "errors.png",
    "trajectories.svg",
    "trajectories.png",
    "wheels.svg",
    "wheels.png",
];

/// A tmpfs of `size` mounted on a fresh folder; unmounted (and the folder removed) on drop.
struct Tmpfs {
    dir: tempfile::TempDir,
}

impl Tmpfs {
    /// `None` (with a message) when this process may not mount.
    fn mount(size: &str) -> Option<Self> {
        // SAFETY: geteuid has no preconditions.
        if unsafe { libc::geteuid() } != 0 {
            eprintln!("skipped: mounting a tmpfs needs root");
            return None;
        }
        let dir = tempfile::tempdir().unwrap();
        let out = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(dir.path())
            .output();
        match out {
            Ok(o) if o.status.success() => Some(Self { dir }),
            Ok(o) => {
                eprintln!("skipped: mount -t tmpfs not permitted: {}", String::from_utf8_lossy(&o.stderr).trim());
                None
            }
            Err(e) => {
                eprintln!("skipped: cannot run mount: {e}");
                None
            }
        }
    }

    fn path(&self) -> &Path {
        self.dir.path()
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(self.dir.path()).status();
    }
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

fn copy_folder(from: &Path, to: &Path) {
    for name in names(from) {
        std::fs::copy(from.join(&name), to.join(&name)).unwrap();
    }
}

/// Runs 41 lockstep ticks into a folder on a tmpfs of `size`; checks the exit, the messages, that
/// nothing is left of the run, and that `launch report` on a copy makes every file. Returns the
/// files the full disk kept and the launcher's stderr.
fn run_on_full_disk(size: &str, tag: &str) -> Option<(Vec<String>, String)> {
    let disk = Tmpfs::mount(size)?;
    let _cpu = shared_cpu();
    let domain = unique_domain(tag);
    let out: PathBuf = disk.path().join("run");
    let r = launch(
        &["--mode", "lockstep", "--duration", "2", "--quiet", "--out", out.to_str().unwrap()],
        &domain,
        WATCHDOG,
    );
    assert_domain_clean(&domain);
    assert_eq!(r.status.code(), Some(1), "a file not written is exit 1\nstdout:\n{}\nstderr:\n{}", r.stdout, r.stderr);
    let kept = names(&out);
    assert!(!kept.iter().any(|n| n.starts_with('.')), "no temporary file left: {kept:?}");
    // Every message names a file of the run folder and the cause, in words.
    let lines: Vec<&str> = r.stderr.lines().collect();
    assert!(!lines.is_empty());
    for l in &lines {
        let named = ALL.iter().any(|n| l.contains(&format!("{}/{n}", out.display())));
        assert!(named && l.ends_with(": no space left on device"), "{size}: {l:?}");
        assert!(!l.contains("os error") && !l.contains("IOError"), "{l:?}");
    }
    // What it could not write, it says; what it says, it did not write. (Not for run.bin, kept up
    // to the frame it could not write. resources.json is written after the summary, also after a
    // failed run.)
    for n in ALL.into_iter().filter(|&n| n != "run.bin") {
        let said = r.stderr.contains(&format!("{}/{n}:", out.display()));
        assert_eq!(said, !kept.contains(&n.to_string()), "{size}: {n} kept {kept:?}, stderr:\n{}", r.stderr);
    }
    // A copy in a roomy folder: `launch report` makes everything but resources.json from run.bin.
    let roomy = tempfile::tempdir().unwrap();
    copy_folder(&out, roomy.path());
    let rep = report(roomy.path());
    assert!(rep.status.success(), "{}", rep.stderr);
    for n in ALL.iter().filter(|&&n| n != "resources.json" || kept.contains(&n.to_string())) {
        assert!(roomy.path().join(n).is_file(), "{size}: {n} missing after report");
    }
    // What the full disk kept is what the report makes.
    for n in ["summary.json", "poses.csv", "errors.csv", "edges.csv"].iter().filter(|n| kept.contains(&n.to_string())) {
        assert_eq!(std::fs::read(out.join(n)).unwrap(), std::fs::read(roomy.path().join(n)).unwrap(), "{n}");
    }
    Some((kept, r.stderr))
}

#[test]
fn a_full_disk_keeps_the_summary_and_the_csvs_before_the_figures() {
    // 80 KiB: the recording, the summary and the CSVs fit (64 KiB), not all the figures.
    let Some((kept, stderr)) = run_on_full_disk("80k", "disk80") else { return };
    for n in ["run.bin", "summary.json", "resources.json", "poses.csv", "errors.csv", "edges.csv"] {
        assert!(kept.contains(&n.to_string()), "{n} not kept: {kept:?}\n{stderr}");
    }
    assert!(stderr.contains(".png: no space left on device"), "{stderr}");
    assert!(!stderr.contains("run.bin"), "{stderr}");
}

#[test]
fn a_fuller_disk_still_keeps_the_summary() {
    // 40 KiB: the recording (27 kB since it holds the sensing samples: 7 pages), the summary and
    // resources.json (a page each) fit, the 15 kB poses.csv does not.
    let Some((kept, stderr)) = run_on_full_disk("40k", "disk40") else { return };
    for n in ["run.bin", "summary.json"] {
        assert!(kept.contains(&n.to_string()), "{n} not kept: {kept:?}\n{stderr}");
    }
    assert!(stderr.contains("poses.csv: no space left on device"), "{stderr}");
}

#[test]
fn a_disk_full_before_the_end_stops_the_run_and_says_so() {
    // 8 KiB: run.bin itself fills the disk; the run ends there, with nothing left running.
    let Some((kept, stderr)) = run_on_full_disk("8k", "disk8") else { return };
    assert_eq!(kept, ["run.bin"], "{stderr}");
    assert!(stderr.lines().last().is_some_and(|l| l.ends_with("run.bin: no space left on device")), "{stderr}");
}

/// A lower bound of what keeping `ticks` frames of `robots` robots and `edges` edges in memory
/// takes: the frames' own size and their robots' and edges' arrays, without allocator overhead.
fn frames_in_memory_kib(ticks: u64, robots: usize, edges: usize) -> u64 {
    let per_frame = size_of::<FrameRecord>() + robots * size_of::<RobotRecord>() + edges * size_of::<EdgeRecord>();
    ticks * per_frame as u64 / 1024
}

fn launcher_rss_kib(dir: &Path) -> u64 {
    let text = std::fs::read_to_string(dir.join("resources.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["processes"].as_array().unwrap().iter().find(|p| p["name"] == "launch").unwrap()["max_rss_kib"].as_u64().unwrap()
}

#[test]
fn a_long_run_does_not_grow_the_launcher() {
    // Lockstep: no deadline to miss, so it runs beside others.
    let _cpu = shared_cpu();
    let run = |duration: &str, tag: &str| {
        let domain = unique_domain(tag);
        let tmp = tempfile::tempdir().unwrap();
        let args = ["--mode", "lockstep", "--duration", duration, "--quiet", "--no-plots", "--out"];
        let r = launch(&[&args[..], &[tmp.path().to_str().unwrap()]].concat(), &domain, WATCHDOG);
        assert_domain_clean(&domain);
        assert!(r.status.success(), "{}", r.stderr);
        assert_eq!(summary(tmp.path())["complete"], true);
        launcher_rss_kib(tmp.path())
    };
    let short = run("20", "rssshort");
    // 40,001 ticks (a few seconds in lockstep): a launcher holding every frame would need at least
    // `held` KiB more than for 401.
    let long = run("2000", "rsslong");
    let held = frames_in_memory_kib(40_001 - 401, 3, 3);
    println!(
        "launcher peak RSS: {short} KiB for 401 ticks, {long} KiB for 40,001; all frames held would add >= {held} KiB"
    );
    assert!(held > 8 * 1024, "the bound is meaningful: {held} KiB");
    assert!(long < short + held / 4, "the launcher grew by {} KiB over 39,600 ticks", long.saturating_sub(short));
}
