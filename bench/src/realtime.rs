//! The benchmark's realtime section: the real launcher at the scenario's rate, as a user starts
//! it (`--cpus auto`), for the tick jitter, deadline misses, CPU and memory; a second, shorter run
//! subtracted from it gives each process's CPU per tick in the steady state (start-up and
//! shutdown cancel out); and the hops a robot at 20 Hz actually sees (each sample after 50 ms
//! idle, which lockstep never shows). Once with socket events, once with futex events; each
//! process's context switches and page faults per tick in the steady state beside its CPU. Under
//! load ([`crate::load`]) with the normal scheduler and with `--rt-priority`, as a robot's
//! computer has it.

use crate::error::BenchError;
use crate::load::{Load, LoadKind};
use crate::stats::HopStats;
use ipc::Domain;
use launch::run_folder::recording::read_recording;
use math::stats::Percentiles;
use messages::plant_to_launch::CommandSource;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// The placement of the realtime runs.
pub const PLACEMENT: &str = "auto";

/// The SCHED_FIFO priority of the `--rt-priority` rows (below the kernel's threaded interrupts,
/// 50).
pub const RT_PRIORITY: u32 = 10;

/// What a realtime run is measured under.
#[derive(Debug, Clone, Copy)]
pub struct Conditions<'a> {
    pub events: ipc::EventKind,
    /// `--agent ID=PROGRAM` beside ours.
    pub agent: Option<&'a str>,
    /// Load beside both runs (the long one and the short one subtracted from it).
    pub load: Option<LoadKind>,
    /// `launch --rt-priority`.
    pub rt_priority: Option<u32>,
}

impl Conditions<'_> {
    /// Our agents, with `events`, nothing beside them, the normal scheduler.
    pub fn quiet(events: ipc::EventKind) -> Self {
        Self { events, agent: None, load: None, rt_priority: None }
    }

    /// The folder and domain names of its runs (the first rows keep the names they always had).
    fn names(&self) -> (String, String) {
        let rt = if self.rt_priority.is_some() { "-rt" } else { "" };
        match (self.load, self.agent, self.events) {
            (Some(l), _, _) => {
                let l = if l == LoadKind::Cpu { "cpu" } else { "mio" };
                (format!("realtime-load-{l}{rt}"), format!("ld{l}{rt}"))
            }
            (None, Some(_), _) => ("realtime-agent".into(), "rt".into()),
            (None, None, ipc::EventKind::Socket) => (format!("realtime{rt}"), format!("rt{rt}")),
            (None, None, ipc::EventKind::Futex) => (format!("realtime-futex{rt}"), format!("rtfx{rt}")),
        }
    }
}

/// The realtime run.
#[derive(Debug, Clone, Serialize)]
pub struct RealtimeStats {
    /// The event kind of the runs (`--events`).
    pub events: String,
    /// The load beside it (`cpu`: a busy loop per CPU; `cpu+mem+io`), `None`: a quiet machine.
    pub load: Option<String>,
    /// `--rt-priority` asked for, and in force (`None` when SCHED_FIFO was not permitted: the
    /// run went on with the normal scheduler, as the launcher said).
    pub rt_priority_asked: Option<u32>,
    pub rt_priority: Option<u32>,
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
    /// Robot-ticks whose command was not fresh at the deadline (held, stopped or refused), as
    /// `summary.json`'s `late_commands`.
    pub late_commands: usize,
    /// CPU time of all processes together over the run's duration, % of one core.
    pub cpu_percent: f64,
    /// Each process's CPU time per tick in the steady state, µs (`total`: all together): the
    /// long run's CPU minus the short run's, over the ticks between them.
    pub cpu_us_per_tick: BTreeMap<String, f64>,
    /// Each process's voluntary context switches (wake-ups) per tick in the steady state
    /// (`total`: all together), as `cpu_us_per_tick`.
    pub switches_per_tick: BTreeMap<String, f64>,
    /// Involuntary context switches per tick, the same way.
    pub involuntary_switches_per_tick: BTreeMap<String, f64>,
    /// Minor and major page faults per tick in the steady state, the same way (the goal under
    /// `--rt-priority`, with locked memory: 0).
    pub minor_faults_per_tick: BTreeMap<String, f64>,
    pub major_faults_per_tick: BTreeMap<String, f64>,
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

/// One process of a realtime run, from the run's `resources.json`.
struct Process {
    name: String,
    cpu_s: f64,
    peak_rss_kib: u64,
    cpus: String,
    voluntary: f64,
    involuntary: f64,
    minor_faults: f64,
    major_faults: f64,
}

/// One realtime run's recording and resources.
struct Run {
    rec: launch::run_folder::recording::Recording,
    processes: Vec<Process>,
    /// `placement.rt_priority` of `resources.json`: the priority in force.
    rt_priority: Option<u32>,
}

/// Runs `seconds` and a quarter of it (at least 1 s), both realtime under `c`, and derives the
/// figures.
pub fn measure(
    out: &Path,
    scenario: Option<&Path>,
    seconds: f64,
    tag: &str,
    bins: &Path,
    c: Conditions<'_>,
) -> Result<RealtimeStats, BenchError> {
    let short_s = (seconds / 4.0).max(1.0).min(seconds);
    let (dir, domain) = c.names();
    let load = match c.load {
        Some(kind) => Some(Load::start(kind, out).map_err(|e| bench_err(format!("cannot start the load: {e}")))?),
        None => None,
    };
    let short_dir = out.join(format!("{dir}-short"));
    let short_domain = Domain::new(&format!("{tag}-{domain}-short"))?;
    let short = run(&short_dir, scenario, short_s, &short_domain, bins, &c)?;
    let long_domain = Domain::new(&format!("{tag}-{domain}"))?;
    let long = run(&out.join(format!("{dir}-run")), scenario, seconds, &long_domain, bins, &c)?;
    if let Some(l) = load {
        l.stop();
    }
    let _ = std::fs::remove_dir_all(short_dir);
    Ok(stats(&long, &short, &c))
}

/// Each process's `value` per tick between the short and the long run, and `total`.
fn per_tick(long: &Run, short: &Run, ticks: f64, value: impl Fn(&Process) -> f64) -> BTreeMap<String, f64> {
    let mut per_tick = BTreeMap::new();
    for p in &long.processes {
        let before: f64 = short.processes.iter().filter(|q| q.name == p.name).map(&value).sum();
        *per_tick.entry(p.name.clone()).or_insert(0.0) += (value(p) - before) / ticks;
    }
    // An agent restarted in one run and not the other would show twice; the sum stays right.
    let total: f64 = per_tick.values().sum();
    per_tick.insert("total".into(), total);
    per_tick
}

fn stats(long: &Run, short: &Run, c: &Conditions<'_>) -> RealtimeStats {
    let rate = long.rec.header.scenario.rate_hz;
    let dt_ns = (1e9 / rate) as u64;
    let frames = &long.rec.frames;
    let mut jitter: Vec<u64> =
        frames.iter().map(|f| f.timing.tick_sent_ns.saturating_sub(f.timing.scheduled_ns)).collect();
    let misses = frames
        .iter()
        .filter(|f| {
            f.robots.iter().any(|r| r.source() != CommandSource::Fresh)
                || f.timing.frame_sent_ns > f.timing.scheduled_ns + dt_ns
        })
        .count();
    let late = frames.iter().flat_map(|f| f.robots.iter()).filter(|r| r.source() != CommandSource::Fresh).count();
    let fresh = || frames.iter().flat_map(|f| f.robots.iter()).filter(|r| r.source() == CommandSource::Fresh);
    let mut p2a: Vec<u64> = fresh().map(|r| r.sensing_latency_ns).collect();
    let mut a2p: Vec<u64> = fresh().map(|r| r.command_latency_ns).collect();
    let j = Percentiles::of(&mut jitter);
    let duration = frames.len() as f64 / rate;
    let ticks = frames.len().saturating_sub(short.rec.frames.len()).max(1) as f64;
    let cpu_us_per_tick = per_tick(long, short, ticks, |p| 1e6 * p.cpu_s);
    let switches_per_tick = per_tick(long, short, ticks, |p| p.voluntary);
    let involuntary_switches_per_tick = per_tick(long, short, ticks, |p| p.involuntary);
    let minor_faults_per_tick = per_tick(long, short, ticks, |p| p.minor_faults);
    let major_faults_per_tick = per_tick(long, short, ticks, |p| p.major_faults);
    let processes = long
        .processes
        .iter()
        .map(|p| {
            serde_json::json!({
                "name": p.name,
                "cpu_percent": 100.0 * p.cpu_s / duration,
                "peak_rss_kib": p.peak_rss_kib,
                "cpus": p.cpus,
                "voluntary_ctxt_switches": p.voluntary,
                "nonvoluntary_ctxt_switches": p.involuntary
            })
        })
        .collect();
    RealtimeStats {
        events: c.events.as_str().into(),
        load: c.load.map(|l| l.as_str().into()),
        rt_priority_asked: c.rt_priority,
        rt_priority: long.rt_priority,
        rate_hz: rate,
        duration_s: duration,
        ticks: frames.len(),
        cpus: PLACEMENT.into(),
        jitter_p50_us: j.p50_us,
        jitter_p99_us: j.p99_us,
        jitter_max_us: j.max_us,
        deadline_misses: misses,
        late_commands: late,
        cpu_percent: 100.0 * long.processes.iter().map(|p| p.cpu_s).sum::<f64>() / duration,
        cpu_us_per_tick,
        switches_per_tick,
        involuntary_switches_per_tick,
        minor_faults_per_tick,
        major_faults_per_tick,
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
        peak_rss_kib: long.processes.iter().map(|p| p.peak_rss_kib).max().unwrap_or(0),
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
    c: &Conditions<'_>,
) -> Result<Run, BenchError> {
    let _ = std::fs::remove_dir_all(dir);
    let mut cmd = std::process::Command::new(bins.join("launch"));
    cmd.args(["--mode", "realtime", "--quiet", "--no-plots", "--cpus", PLACEMENT, "--events", c.events.as_str()]);
    cmd.args(["--duration", &seconds.to_string(), "--domain", domain.as_str()]);
    cmd.arg("--out").arg(dir);
    if let Some(s) = scenario {
        cmd.arg("--scenario").arg(s);
    }
    if let Some(a) = c.agent {
        cmd.arg("--agent").arg(a);
    }
    if let Some(p) = c.rt_priority {
        cmd.arg("--rt-priority").arg(p.to_string());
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
        .map(|p| Process {
            name: p["name"].as_str().unwrap_or("?").to_string(),
            cpu_s: p["cpu_s"].as_f64().unwrap_or(0.0),
            peak_rss_kib: p["max_rss_kib"].as_u64().unwrap_or(0),
            cpus: p["cpus"].as_str().unwrap_or("?").to_string(),
            voluntary: p["voluntary_ctxt_switches"].as_f64().unwrap_or(0.0),
            involuntary: p["nonvoluntary_ctxt_switches"].as_f64().unwrap_or(0.0),
            minor_faults: p["minor_faults"].as_f64().unwrap_or(0.0),
            major_faults: p["major_faults"].as_f64().unwrap_or(0.0),
        })
        .collect();
    let rt_priority = resources["placement"]["rt_priority"].as_u64().map(|p| p as u32);
    Ok(Run { rec, processes, rt_priority })
}
