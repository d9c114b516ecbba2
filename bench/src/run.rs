//! One `launch bench`: its sections in order, each measured by its own module, into one
//! [`BenchReport`] written as `bench.json` and `bench.svg`; and, whatever it ends with, the
//! removal of every file of its domains.

use crate::error::BenchError;
use crate::options::BenchOptions;
use crate::report::{BenchReport, PayloadPoint, ScalePoint, machine};
use crate::rounds::measure_cycles;
use crate::sockets::{self, Transport};
use crate::stats::TRANSPORTS;
use crate::{figure, futex, load, paced, payload, placements, realtime};
use ipc::Domain;
use launch::LaunchError;
use launch::report::write_atomic;
use launch::supervision::children::bin_dir;
use math::stats::Percentiles;
use realtime::RealtimeStats;
use scenario::Scenario;
use std::path::Path;

/// The sizes of the payload sweep, bytes: from a small message to a camera frame.
const PAYLOAD_SIZES: [usize; 5] = [64, 4 * 1024, 64 * 1024, 1024 * 1024, 4 * 1024 * 1024];

/// Runs the benchmark, prints the table, writes `bench.json` and `bench.svg` into `opts.out`.
/// Whatever it ends with, no file of its domains is left behind once its processes have ended.
pub fn run_bench(opts: &BenchOptions) -> Result<BenchReport, BenchError> {
    // Checked before minutes of measuring, not when the realtime run finally starts.
    if let Some(r) = opts.realtime_s {
        scenario::seconds::positive_seconds("--realtime", r)?;
    }
    let tag = format!("bench{}", std::process::id());
    let result = bench(opts, &tag);
    sweep(&tag, opts);
    result
}

/// Removes every file of the bench's domains (each system removes its own when it stops; this
/// catches what a failure or a slow exit left).
fn sweep(tag: &str, opts: &BenchOptions) {
    let mut domains: Vec<String> = ["payload", "rt", "rt-short", "rtfx", "rtfx-short", "x-rt", "x-rt-short"]
        .iter()
        .map(|d| format!("{tag}-{d}"))
        .collect();
    let mut prefixes: Vec<String> = opts.robots.iter().map(|n| format!("{tag}-n{n}-")).collect();
    prefixes.extend(placements::PLACEMENTS.iter().map(|(_, short)| format!("{tag}-{short}-")));
    prefixes.push(format!("{tag}-pc-"));
    for p in prefixes {
        for t in TRANSPORTS {
            domains.push(format!("{p}{}", t.as_str()));
        }
    }
    for d in domains.iter().filter_map(|d| Domain::new(d).ok()) {
        let _ = ipc::remove_dead_nodes(&d, ipc::EventKind::Socket);
        let _ = ipc::remove_dead_nodes(&d, ipc::EventKind::Futex);
        let _ = ipc::remove_domain_files(&d);
        let _ = std::fs::remove_dir_all(sockets::socket_dir(&d));
        futex::remove_board(&d);
    }
}

/// The sections in order: (1)–(3) the cycle, its hops and the placements, the cycle by formation
/// size, (4) the payload sweep, (5) the realtime runs, (6) the paced cycle; then the files.
fn bench(opts: &BenchOptions, tag: &str) -> Result<BenchReport, BenchError> {
    let scenario = match &opts.scenario {
        Some(p) => Scenario::load(p)?,
        None => Scenario::default_scenario(),
    };
    std::fs::create_dir_all(&opts.out)
        .map_err(|source| LaunchError::OutDir { path: opts.out.display().to_string(), source })?;
    let bins = bin_dir();
    let (warmup, rounds, block) = if opts.quick { (300, 2, 1500) } else { (1000, 5, 2500) };

    // (1)–(3): the four systems side by side, alternated block by block, in both placements.
    let (placements, (cycle_stats, hop_stats, cycles)) =
        placements::measure(&scenario, tag, (warmup, rounds, block), &bins)?;
    let ratios = placements::ratios(&cycle_stats);
    let scaling = scaling(opts, &scenario, tag, &bins)?;
    let payload = payload_sweep(opts.quick, tag, &bins)?;
    let rt = realtime_runs(opts, &scenario, tag, &bins)?;
    let paced = paced_cycle(opts.quick, &scenario, tag, &bins)?;

    let report = BenchReport {
        quick: opts.quick,
        robots: scenario.robots.len(),
        machine: machine(),
        cycle: cycle_stats,
        placements,
        ratios,
        hops: hop_stats,
        scaling,
        payload,
        realtime: rt.socket,
        realtime_futex: rt.futex,
        realtime_other_agent: rt.other_agent,
        realtime_loaded: rt.loaded,
        paced,
    };
    write_files(&opts.out, &report, &cycles)?;
    Ok(report)
}

/// Scale: the same cycle for more robots (`--robots`), against the floor at each size.
fn scaling(opts: &BenchOptions, scenario: &Scenario, tag: &str, bins: &Path) -> Result<Vec<ScalePoint>, BenchError> {
    let mut scaling = Vec::new();
    for &n in opts.robots.iter().filter(|&&n| n != scenario.robots.len()) {
        let (w, r, b) = if opts.quick { (100, 1, 500) } else { (300, 2, 1500) };
        eprintln!("bench: cycle with {n} robots, {r} rounds of {b} cycles per transport");
        let sc = generated_scenario(n)?;
        let (stats, _, _) = measure_cycles(&sc, &format!("{tag}-n{n}-"), w, r, b, bins)?;
        let p50_vs_floor = stats["iceoryx2"].latency.p50_us / stats["floor"].latency.p50_us;
        scaling.push(ScalePoint { robots: n, p50_vs_floor, cycle: stats });
    }
    Ok(scaling)
}

/// (4): the payload sweep, one hop of each size over iceoryx2 and over the socket baseline.
fn payload_sweep(quick: bool, tag: &str, bins: &Path) -> Result<Vec<PayloadPoint>, BenchError> {
    let (p_warm, p_count) = if quick { (20, 200) } else { (100, 2000) };
    let mut payload = Vec::new();
    for bytes in PAYLOAD_SIZES {
        let count = if bytes >= 1024 * 1024 { p_count / 4 } else { p_count };
        eprintln!("bench: payload {bytes} B, {count} messages per transport");
        let domain = Domain::new(&format!("{tag}-payload"))?;
        let iox = payload::sweep_point(Transport::Iceoryx2, bytes, p_warm, count, &domain, bins);
        let _ = ipc::remove_dead_nodes(&domain, ipc::EventKind::Socket);
        let _ = ipc::remove_domain_files(&domain);
        let base = payload::sweep_point(Transport::Baseline, bytes, p_warm, count, &domain, bins);
        let _ = std::fs::remove_dir_all(sockets::socket_dir(&domain));
        let (iox, base) = (Percentiles::of(&mut iox?), Percentiles::of(&mut base?));
        payload.push(PayloadPoint { bytes, speedup_p50: base.p50_us / iox.p50_us, iceoryx2: iox, baseline: base });
    }
    Ok(payload)
}

/// The realtime runs of section (5), as `bench.json` keeps them.
struct RealtimeRuns {
    socket: RealtimeStats,
    futex: RealtimeStats,
    other_agent: Option<RealtimeStats>,
    loaded: Vec<RealtimeStats>,
}

/// (5): a realtime run of the real launcher, as a user starts it: with socket events, with futex
/// events, with the other agent beside ours, and under load with and without `--rt-priority`.
fn realtime_runs(opts: &BenchOptions, scenario: &Scenario, tag: &str, bins: &Path) -> Result<RealtimeRuns, BenchError> {
    let realtime_s = opts.realtime_s.unwrap_or(if opts.quick { 3.0 } else { 60.0 });
    use ipc::EventKind::{Futex, Socket};
    let measure = |tag: &str, c: realtime::Conditions<'_>| {
        realtime::measure(&opts.out, opts.scenario.as_deref(), realtime_s, tag, bins, c)
    };
    eprintln!("bench: realtime {} Hz for {realtime_s} s, socket events", scenario.rate_hz);
    let quiet = realtime::Conditions::quiet;
    let socket = measure(tag, quiet(Socket))?;
    eprintln!("bench: realtime {} Hz for {realtime_s} s, futex events", scenario.rate_hz);
    let futex = measure(tag, quiet(Futex))?;
    // The other agent may be a Python one: iceoryx2's Python binding has socket events only.
    let other_agent = match &opts.other_agent {
        Some(a) => {
            eprintln!("bench: realtime {} Hz for {realtime_s} s with --agent {a}", scenario.rate_hz);
            Some(measure(&format!("{tag}-x"), realtime::Conditions { agent: Some(a), ..quiet(Socket) })?)
        }
        None => None,
    };
    let loads: &[load::LoadKind] =
        if opts.quick { &[load::LoadKind::Cpu] } else { &[load::LoadKind::Cpu, load::LoadKind::CpuMemIo] };
    let mut loaded = Vec::new();
    for &kind in loads {
        for rt_priority in [None, Some(realtime::RT_PRIORITY)] {
            let how = rt_priority.map_or("the normal scheduler".to_string(), |p| format!("--rt-priority {p}"));
            eprintln!("bench: realtime {} Hz for {realtime_s} s under {} load, {how}", scenario.rate_hz, kind.as_str());
            loaded.push(measure(tag, realtime::Conditions { load: Some(kind), rt_priority, ..quiet(Socket) })?);
        }
    }
    Ok(RealtimeRuns { socket, futex, other_agent, loaded })
}

/// (6): the cycle paced at the rate, against the futex floor paced and an idle wake-up.
fn paced_cycle(quick: bool, scenario: &Scenario, tag: &str, bins: &Path) -> Result<paced::PacedReport, BenchError> {
    let paced_ticks = if quick { 20 } else { 400 };
    eprintln!("bench: the cycle paced at {} Hz, {paced_ticks} ticks per system", scenario.rate_hz);
    paced::measure(scenario, tag, paced_ticks, bins)
}

/// `bench.json` and `bench.svg` (the cycle's latency distribution by transport) into `out`.
fn write_files(out: &Path, report: &BenchReport, cycles: &[Vec<u64>]) -> Result<(), BenchError> {
    let json = serde_json::to_string_pretty(report)
        .map_err(|e| BenchError::Failed { what: format!("cannot encode bench.json: {e}") })?
        + "\n";
    write_atomic(&out.join("bench.json"), json.as_bytes())?;
    let sorted: Vec<(&str, &[u64])> = TRANSPORTS.iter().zip(cycles).map(|(t, c)| (t.as_str(), c.as_slice())).collect();
    figure::write(&out.join("bench.svg"), report, &sorted)?;
    Ok(())
}

/// `n` robots on a circle (about 1.2 m apart), their shape-derived minimally rigid graph, starting
/// on the circle enlarged by a fifth: what `--robots n` cycles.
pub fn generated_scenario(n: usize) -> Result<Scenario, BenchError> {
    use std::fmt::Write;
    let radius = (1.2 * n as f64 / std::f64::consts::TAU).max(1.0);
    let mut toml = format!("name = \"circle-{n}\"\nshape = [");
    let pts: Vec<(f64, f64)> = (0..n)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / n as f64;
            (radius * a.cos(), radius * a.sin())
        })
        .collect();
    for (x, y) in &pts {
        let _ = write!(toml, "[{x}, {y}],");
    }
    toml.push_str("]\n");
    for (x, y) in &pts {
        let _ = write!(toml, "[[robots]]\npose = [{}, {}, 0.0]\n", 1.2 * x, 1.2 * y);
    }
    let mut s = Scenario::from_toml_str(&toml, &format!("circle-{n}"))?;
    s.resolve()?;
    s.validate()?;
    Ok(s)
}
