//! The benchmark's realtime section: the real launcher at the scenario's rate, as a user starts
//! it (`--cpus auto`), for the tick jitter, deadline misses, CPU and memory; a second, shorter run
//! subtracted from it gives each process's CPU per tick in the steady state (start-up and
//! shutdown cancel out); and the hops a robot at 20 Hz actually sees (each sample after 50 ms
//! idle, which lockstep never shows).

use super::HopStats;
use crate::BenchError;
use ipc::Domain;
use launch::run_folder::recording::read_recording;
use math::stats::Percentiles;
use messages::plant_to_launch::CommandSource;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// The placement of the realtime runs.
pub const PLACEMENT: &str = "auto";

/// The realtime run.
#[derive(Debug, Clone, Serialize)]
pub struct RealtimeStats {
    pub rate_hz: f64,
    pub duration_s: f64,
    pub ticks: usize,
    /// `--cpus` of the runs.
    pub cpus: String,
    /// Start of each tick (tick sent) against its schedule t_0 + k·dt, µs.
    pub jitter_p50_us: f64,
    pub jitter_p99_us: f64,
    pub jitter_max_us: f64,
    /// Ticks with a command that missed the plant's deadline, or whose frame came after the next
    /// tick was due.
    pub deadline_misses: usize,
    /// CPU time of all processes together over the run's duration, % of one core.
    pub cpu_percent: f64,
    /// Each process's CPU time per tick in the steady state, µs (`total`: all together): the
    /// long run's CPU minus the short run's, over the ticks between them.
    pub cpu_us_per_tick: BTreeMap<String, f64>,
    /// Ticks of the short run subtracted.
    pub short_run_ticks: usize,
    /// Plant → agent and agent → plant of every fresh sample of the long run.
    pub hops: HopStats,
    /// The same, robot by robot (`robot 2`, …): an agent of another kind beside ours.
    pub hops_per_robot: BTreeMap<String, HopStats>,
    /// What drove each robot (`agent`, or a program's argv), as `summary.json` says.
    pub agents: Vec<String>,
    /// The largest peak RSS of one process, KiB.
    pub peak_rss_kib: u64,
    /// Each process: name, CPU % of one core, peak RSS KiB, CPUs.
    pub processes: Vec<serde_json::Value>,
}

/// One realtime run's recording and resources.
struct Run {
    rec: launch::run_folder::recording::Recording,
    /// name → (CPU s, peak RSS KiB, CPUs).
    processes: Vec<(String, f64, u64, String)>,
}

/// Runs `seconds` and a quarter of it (at least 1 s), both realtime, and derives the figures.
pub fn measure(
    out: &Path,
    scenario: Option<&Path>,
    seconds: f64,
    tag: &str,
    bins: &Path,
    agent: Option<&str>,
) -> Result<RealtimeStats, BenchError> {
    let name = if agent.is_some() { "realtime-agent" } else { "realtime" };
    let short_s = (seconds / 4.0).max(1.0).min(seconds);
    let short_dir = out.join(format!("{name}-short"));
    let short = run(&short_dir, scenario, short_s, &Domain::new(&format!("{tag}-rt-short"))?, bins, agent)?;
    let long_dir = out.join(format!("{name}-run"));
    let long = run(&long_dir, scenario, seconds, &Domain::new(&format!("{tag}-rt"))?, bins, agent)?;
    let _ = std::fs::remove_dir_all(short_dir);
    Ok(stats(&long, &short))
}

fn stats(long: &Run, short: &Run) -> RealtimeStats {
    let rate = long.rec.header.scenario.rate_hz;
    let dt_ns = (1e9 / rate) as u64;
    let frames = &long.rec.frames;
    let mut jitter: Vec<u64> =
        frames.iter().map(|f| f.timing.tick_sent_ns.saturating_sub(f.timing.scheduled_ns)).collect();
    let misses = frames
        .iter()
        .filter(|f| {
            f.robots.iter().any(|r| r.source() != CommandSource::Fresh)
                || f.timing.frame_received_ns > f.timing.scheduled_ns + dt_ns
        })
        .count();
    let fresh = || frames.iter().flat_map(|f| f.robots.iter()).filter(|r| r.source() == CommandSource::Fresh);
    let mut p2a: Vec<u64> = fresh().map(|r| r.sensing_latency_ns).collect();
    let mut a2p: Vec<u64> = fresh().map(|r| r.command_latency_ns).collect();
    let j = Percentiles::of(&mut jitter);
    let duration = frames.len() as f64 / rate;
    let ticks = frames.len().saturating_sub(short.rec.frames.len()).max(1) as f64;
    let mut per_tick = BTreeMap::new();
    for (name, cpu, _, _) in &long.processes {
        let before: f64 = short.processes.iter().filter(|p| &p.0 == name).map(|p| p.1).sum();
        *per_tick.entry(name.clone()).or_insert(0.0) += 1e6 * (cpu - before) / ticks;
    }
    // An agent restarted in one run and not the other would show twice; the sum stays right.
    let total: f64 = per_tick.values().sum();
    per_tick.insert("total".into(), total);
    let processes = long
        .processes
        .iter()
        .map(|(n, cpu, rss, cpus)| serde_json::json!({"name": n, "cpu_percent": 100.0 * cpu / duration, "peak_rss_kib": rss, "cpus": cpus}))
        .collect();
    RealtimeStats {
        rate_hz: rate,
        duration_s: duration,
        ticks: frames.len(),
        cpus: PLACEMENT.into(),
        jitter_p50_us: j.p50_us,
        jitter_p99_us: j.p99_us,
        jitter_max_us: j.max_us,
        deadline_misses: misses,
        cpu_percent: 100.0 * long.processes.iter().map(|p| p.1).sum::<f64>() / duration,
        cpu_us_per_tick: per_tick,
        short_run_ticks: short.rec.frames.len(),
        hops: HopStats { plant_to_agent: Percentiles::of(&mut p2a), agent_to_plant: Percentiles::of(&mut a2p) },
        hops_per_robot: hops_per_robot(frames),
        agents: long
            .rec
            .header
            .scenario
            .robots
            .iter()
            .map(|r| r.agent.as_ref().map_or_else(|| "agent".into(), |a| a.join(" ")))
            .collect(),
        peak_rss_kib: long.processes.iter().map(|p| p.2).max().unwrap_or(0),
        processes,
    }
}

/// The hops of each robot's fresh samples.
fn hops_per_robot(frames: &[launch::run_folder::recording::FrameRecord]) -> BTreeMap<String, HopStats> {
    let n = frames.first().map_or(0, |f| f.robots.len());
    (0..n)
        .map(|i| {
            let fresh = || frames.iter().map(|f| &f.robots[i]).filter(|r| r.source() == CommandSource::Fresh);
            let mut p2a: Vec<u64> = fresh().map(|r| r.sensing_latency_ns).collect();
            let mut a2p: Vec<u64> = fresh().map(|r| r.command_latency_ns).collect();
            let h = HopStats { plant_to_agent: Percentiles::of(&mut p2a), agent_to_plant: Percentiles::of(&mut a2p) };
            (format!("robot {}", i + 1), h)
        })
        .collect()
}

fn bench_err(what: impl std::fmt::Display) -> BenchError {
    BenchError::Failed { what: what.to_string() }
}

/// One realtime run of the real launcher into `dir`.
fn run(
    dir: &Path,
    scenario: Option<&Path>,
    seconds: f64,
    domain: &Domain,
    bins: &Path,
    agent: Option<&str>,
) -> Result<Run, BenchError> {
    let _ = std::fs::remove_dir_all(dir);
    let mut cmd = std::process::Command::new(bins.join("launch"));
    cmd.args(["--mode", "realtime", "--quiet", "--no-plots", "--cpus", PLACEMENT]);
    cmd.args(["--duration", &seconds.to_string(), "--domain", domain.as_str()]);
    cmd.arg("--out").arg(dir);
    if let Some(s) = scenario {
        cmd.arg("--scenario").arg(s);
    }
    if let Some(a) = agent {
        cmd.arg("--agent").arg(a);
    }
    let out = cmd.output().map_err(|e| bench_err(format!("cannot start launch: {e}")))?;
    if !out.status.success() {
        return Err(bench_err(format!("the realtime run failed: {}", String::from_utf8_lossy(&out.stderr))));
    }
    let rec = read_recording(&dir.join(launch::run_folder::tables::RUN_BIN))?;
    let text = std::fs::read_to_string(dir.join(launch::run_folder::tables::RESOURCES_JSON)).map_err(bench_err)?;
    let resources: serde_json::Value = serde_json::from_str(&text).map_err(bench_err)?;
    let processes = resources["processes"]
        .as_array()
        .into_iter()
        .flatten()
        .map(|p| {
            (
                p["name"].as_str().unwrap_or("?").to_string(),
                p["cpu_s"].as_f64().unwrap_or(0.0),
                p["max_rss_kib"].as_u64().unwrap_or(0),
                p["cpus"].as_str().unwrap_or("?").to_string(),
            )
        })
        .collect();
    Ok(Run { rec, processes })
}
