//! `launch bench`: latency of the real system and of what it is built on, with figures a user can
//! reproduce. Sections: (1) the lockstep cycle over iceoryx2, (2) the hops inside it, (3) the same
//! cycle, processes and samples over the socket `baseline` and `floor`, alternated block by block
//! with iceoryx2 so that drift of the machine hits all three alike, (4) a payload sweep of one hop,
//! (5) a realtime 20 Hz run: tick jitter, deadline misses, CPU and memory of every process.
//!
//! ```
//! use bench::sockets::Transport;
//!
//! // The transports a cycle is measured over, by the names bench.json gives them.
//! let t: Transport = "futex_floor".parse().unwrap();
//! assert_eq!((t, t.as_str()), (Transport::Futex, "futex_floor"));
//! assert!("tcp".parse::<Transport>().unwrap_err().contains("`tcp` is not a transport"));
//! ```

#[cfg(test)]
mod conformance;
pub mod cycle;
pub mod error;
mod figure;
pub mod futex;
pub mod load;
pub mod paced;
pub mod payload;
pub mod peers;
pub mod placements;
mod realtime;
pub mod remote;
pub mod ros2;
pub mod sockets;
pub mod switches;

pub use error::BenchError;

use ipc::Domain;
use launch::LaunchError;
use launch::report::write_atomic;
use launch::supervision::children::bin_dir;
use launch::supervision::children::{Children, Role};
use math::stats::Percentiles;
use scenario::Scenario;
use serde::Serialize;
use sockets::Transport;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// What to measure.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    /// Small counts: finishes in under 30 s (for CI: the output, not the figures, is checked).
    pub quick: bool,
    /// Where bench.json, bench.svg and the realtime run go.
    pub out: PathBuf,
    /// Seconds of the realtime run; 3 with `quick`, 60 otherwise.
    pub realtime_s: Option<f64>,
    /// The formation to cycle; the default scenario when `None`.
    pub scenario: Option<PathBuf>,
    /// Formation sizes to measure the cycle for besides the scenario's (robots on a circle with a
    /// derived minimally rigid graph).
    pub robots: Vec<usize>,
    /// `--agent ID=PROGRAM` of a second realtime run with another agent beside ours (the Python
    /// agent: `2=target/py-venv/bin/python examples/python/paper_agent.py`); `None`: no such run.
    pub other_agent: Option<String>,
}

/// The other agent's realtime row when its program is there: the Python paper agent in the
/// virtual environment `python/setup-venv.sh` makes, from the repository root.
pub fn default_other_agent() -> Option<String> {
    let (py, script) = (Path::new("target/py-venv/bin/python"), Path::new("examples/python/paper_agent.py"));
    (py.is_file() && script.is_file()).then(|| format!("2={} {}", py.display(), script.display()))
}

/// The cycle's figures on one transport.
#[derive(Debug, Clone, Serialize)]
pub struct CycleStats {
    #[serde(flatten)]
    pub latency: Percentiles,
    pub cycles: usize,
    pub cycles_per_s: f64,
    /// Context switches per cycle of the measured blocks, by process.
    pub switches_per_cycle: switches::PerCycle,
}

/// The hops inside the cycle on one transport.
#[derive(Debug, Clone, Serialize)]
pub struct HopStats {
    pub plant_to_agent: Percentiles,
    pub agent_to_plant: Percentiles,
}

/// The cycle with `robots` robots.
#[derive(Debug, Clone, Serialize)]
pub struct ScalePoint {
    pub robots: usize,
    pub cycle: BTreeMap<String, CycleStats>,
    /// iceoryx2 p50 / floor p50 at this size.
    pub p50_vs_floor: f64,
}

/// One size of the payload sweep.
#[derive(Debug, Clone, Serialize)]
pub struct PayloadPoint {
    pub bytes: usize,
    pub iceoryx2: Percentiles,
    pub baseline: Percentiles,
    /// baseline p50 / iceoryx2 p50.
    pub speedup_p50: f64,
}

pub use realtime::RealtimeStats;

/// Everything `bench.json` holds.
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    pub quick: bool,
    pub robots: usize,
    pub machine: BTreeMap<String, String>,
    /// iceoryx2, baseline, floor, futex_floor, in the default placement (the scheduler's: the
    /// same measurement as `placements.spread`).
    pub cycle: BTreeMap<String, CycleStats>,
    /// The cycle with every process on one core (`one_core`) and spread by the scheduler
    /// (`spread`), from the same run.
    pub placements: BTreeMap<String, placements::PlacementStats>,
    /// iceoryx2 against the floor and the baseline, from the same run.
    pub ratios: BTreeMap<String, f64>,
    pub hops: BTreeMap<String, HopStats>,
    /// The cycle for other formation sizes (`--robots`).
    pub scaling: Vec<ScalePoint>,
    pub payload: Vec<PayloadPoint>,
    /// The realtime run with socket events (the default) and with futex events.
    pub realtime: RealtimeStats,
    pub realtime_futex: RealtimeStats,
    /// The same realtime run with another agent (`BenchOptions::other_agent`) beside ours.
    pub realtime_other_agent: Option<RealtimeStats>,
    /// The socket-events run under load, as a robot's computer has it: a busy loop per CPU
    /// (`load` "cpu") and, without `quick`, also memory and I/O pressure ("cpu+mem+io"); each
    /// with the normal scheduler and with `--rt-priority` ([`realtime::RT_PRIORITY`]; its
    /// `rt_priority` is `None` where SCHED_FIFO was not permitted).
    pub realtime_loaded: Vec<RealtimeStats>,
    /// The cycle paced at the scenario's rate: the CPU per tick of iceoryx2 (both event kinds)
    /// and of the futex floor, and of one idle wake-up.
    pub paced: paced::PacedReport,
}

const TRANSPORTS: [Transport; 5] =
    [Transport::Iceoryx2, Transport::Iceoryx2Futex, Transport::Baseline, Transport::Floor, Transport::Futex];
const PAYLOAD_SIZES: [usize; 5] = [64, 4 * 1024, 64 * 1024, 1024 * 1024, 4 * 1024 * 1024];

fn machine() -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    m.insert("cores".into(), std::thread::available_parallelism().map_or(0, |n| n.get()).to_string());
    if let Ok(cpu) = std::fs::read_to_string("/proc/cpuinfo")
        && let Some(model) = cpu.lines().find(|l| l.starts_with("model name"))
    {
        m.insert("cpu".into(), model.split(':').nth(1).unwrap_or("").trim().to_string());
    }
    if let Ok(k) = std::fs::read_to_string("/proc/sys/kernel/osrelease") {
        m.insert("kernel".into(), k.trim().to_string());
    }
    m
}

/// Starts `role` of a system on `transport`: the real `plant` or `agent` binary over iceoryx2, or
/// `bench peer` running the same loops over a socket transport.
pub(crate) fn spawn_peer(
    kids: &mut Children,
    role: Role,
    bins: &Path,
    domain: &Domain,
    transport: Transport,
) -> std::io::Result<u32> {
    if matches!(transport, Transport::Iceoryx2 | Transport::Iceoryx2Futex) {
        // The real binaries: they read the event kind from the run's board.
        return kids.spawn(role, bins, domain);
    }
    let who = match role {
        Role::Plant => "plant".to_string(),
        Role::Agent(id) => format!("agent:{id}"),
        // The bridge has no socket transport: the benchmark starts it only over iceoryx2.
        Role::Bridge => "bridge".to_string(),
        // A model program of the user's speaks only iceoryx2.
        Role::Model => "plant-model".to_string(),
    };
    let args = ["peer", "--role", &who, "--transport", transport.as_str(), "--domain", domain.as_str()];
    kids.spawn_program(role, &bins.join("bench"), &args.map(String::from))
}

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

    // Scale: the same cycle for more robots, against the floor at each size.
    let mut scaling = Vec::new();
    for &n in opts.robots.iter().filter(|&&n| n != scenario.robots.len()) {
        let (w, r, b) = if opts.quick { (100, 1, 500) } else { (300, 2, 1500) };
        eprintln!("bench: cycle with {n} robots, {r} rounds of {b} cycles per transport");
        let sc = generated_scenario(n)?;
        let (stats, _, _) = measure_cycles(&sc, &format!("{tag}-n{n}-"), w, r, b, &bins)?;
        let p50_vs_floor = stats["iceoryx2"].latency.p50_us / stats["floor"].latency.p50_us;
        scaling.push(ScalePoint { robots: n, p50_vs_floor, cycle: stats });
    }

    // (4): the payload sweep.
    let (p_warm, p_count) = if opts.quick { (20, 200) } else { (100, 2000) };
    let mut payload = Vec::new();
    for bytes in PAYLOAD_SIZES {
        let count = if bytes >= 1024 * 1024 { p_count / 4 } else { p_count };
        eprintln!("bench: payload {bytes} B, {count} messages per transport");
        let domain = Domain::new(&format!("{tag}-payload"))?;
        let iox = payload::sweep_point(Transport::Iceoryx2, bytes, p_warm, count, &domain, &bins);
        let _ = ipc::remove_dead_nodes(&domain, ipc::EventKind::Socket);
        let _ = ipc::remove_domain_files(&domain);
        let base = payload::sweep_point(Transport::Baseline, bytes, p_warm, count, &domain, &bins);
        let _ = std::fs::remove_dir_all(sockets::socket_dir(&domain));
        let (iox, base) = (Percentiles::of(&mut iox?), Percentiles::of(&mut base?));
        payload.push(PayloadPoint { bytes, speedup_p50: base.p50_us / iox.p50_us, iceoryx2: iox, baseline: base });
    }

    // (5): a realtime run of the real launcher, as a user starts it.
    let realtime_s = opts.realtime_s.unwrap_or(if opts.quick { 3.0 } else { 60.0 });
    use ipc::EventKind::{Futex, Socket};
    eprintln!("bench: realtime {} Hz for {realtime_s} s, socket events", scenario.rate_hz);
    let quiet = realtime::Conditions::quiet;
    let realtime = realtime::measure(&opts.out, opts.scenario.as_deref(), realtime_s, tag, &bins, quiet(Socket))?;
    eprintln!("bench: realtime {} Hz for {realtime_s} s, futex events", scenario.rate_hz);
    let realtime_futex = realtime::measure(&opts.out, opts.scenario.as_deref(), realtime_s, tag, &bins, quiet(Futex))?;
    // The other agent may be a Python one: iceoryx2's Python binding has socket events only.
    let realtime_other_agent = match &opts.other_agent {
        Some(a) => {
            eprintln!("bench: realtime {} Hz for {realtime_s} s with --agent {a}", scenario.rate_hz);
            let tag = format!("{tag}-x");
            let c = realtime::Conditions { agent: Some(a), ..quiet(Socket) };
            Some(realtime::measure(&opts.out, opts.scenario.as_deref(), realtime_s, &tag, &bins, c)?)
        }
        None => None,
    };
    let loads: &[load::LoadKind] =
        if opts.quick { &[load::LoadKind::Cpu] } else { &[load::LoadKind::Cpu, load::LoadKind::CpuMemIo] };
    let mut realtime_loaded = Vec::new();
    for &kind in loads {
        for rt_priority in [None, Some(realtime::RT_PRIORITY)] {
            let how = rt_priority.map_or("the normal scheduler".to_string(), |p| format!("--rt-priority {p}"));
            eprintln!("bench: realtime {} Hz for {realtime_s} s under {} load, {how}", scenario.rate_hz, kind.as_str());
            let c = realtime::Conditions { load: Some(kind), rt_priority, ..quiet(Socket) };
            realtime_loaded.push(realtime::measure(&opts.out, opts.scenario.as_deref(), realtime_s, tag, &bins, c)?);
        }
    }

    // (6): the cycle paced at the rate, against the futex floor paced and an idle wake-up.
    let paced_ticks = if opts.quick { 20 } else { 400 };
    eprintln!("bench: the cycle paced at {} Hz, {paced_ticks} ticks per system", scenario.rate_hz);
    let paced = paced::measure(&scenario, tag, paced_ticks, &bins)?;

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
        realtime,
        realtime_futex,
        realtime_other_agent,
        realtime_loaded,
        paced,
    };
    let json = serde_json::to_string_pretty(&report)
        .map_err(|e| BenchError::Failed { what: format!("cannot encode bench.json: {e}") })?
        + "\n";
    write_atomic(&opts.out.join("bench.json"), json.as_bytes())?;
    let sorted: Vec<(&str, &[u64])> = TRANSPORTS.iter().zip(&cycles).map(|(t, c)| (t.as_str(), c.as_slice())).collect();
    figure::write(&opts.out.join("bench.svg"), &report, &sorted)?;
    Ok(report)
}

pub(crate) type Measured = (BTreeMap<String, CycleStats>, BTreeMap<String, HopStats>, Vec<Vec<u64>>);

/// Starts one system per transport for `scenario` and runs `rounds` rounds of `block` cycles on
/// each in turn (the starting transport rotating), after `warmup` cycles each. The cycle
/// latencies come back sorted.
pub(crate) fn measure_cycles(
    scenario: &Scenario,
    prefix: &str,
    warmup: usize,
    rounds: usize,
    block: usize,
    bins: &Path,
) -> Result<Measured, BenchError> {
    let mut systems = Vec::new();
    for t in TRANSPORTS {
        match cycle::System::start(scenario, t, Domain::new(&format!("{prefix}{}", t.as_str()))?, bins) {
            Ok(s) => systems.push(s),
            Err(e) => {
                systems.into_iter().for_each(cycle::System::stop);
                return Err(e);
            }
        }
    }
    let result = (|| {
        let n = TRANSPORTS.len();
        let mut cycles: Vec<Vec<u64>> = vec![Vec::new(); n];
        let mut hops: Vec<(Vec<u64>, Vec<u64>)> = vec![(Vec::new(), Vec::new()); n];
        let mut busy = vec![Duration::ZERO; n];
        let mut switched = vec![switches::CycleSwitches::default(); n];
        let robots = scenario.robots.len();
        for s in systems.iter_mut() {
            for _ in 0..warmup {
                s.cycle()?;
            }
        }
        for round in 0..rounds {
            for j in 0..n {
                let i = (round + j) % n;
                let start = Instant::now();
                let before = systems[i].switches(robots);
                for _ in 0..block {
                    let c = systems[i].cycle()?;
                    cycles[i].push(c.cycle_ns);
                    for h in &c.hops[..c.robots] {
                        hops[i].0.push(h.0);
                        hops[i].1.push(h.1);
                    }
                }
                busy[i] += start.elapsed();
                switched[i] += systems[i].switches(robots) - before;
            }
        }
        Ok::<_, BenchError>((cycles, hops, busy, switched))
    })();
    systems.into_iter().for_each(cycle::System::stop);
    let (mut cycles, mut hops, busy, switched) = result?;
    let mut cycle_stats = BTreeMap::new();
    let mut hop_stats = BTreeMap::new();
    for (i, t) in TRANSPORTS.iter().enumerate() {
        let n = cycles[i].len();
        cycle_stats.insert(
            t.as_str().to_string(),
            CycleStats {
                latency: Percentiles::of(&mut cycles[i]),
                cycles: n,
                cycles_per_s: n as f64 / busy[i].as_secs_f64(),
                switches_per_cycle: switches::PerCycle::of(&switched[i], n),
            },
        );
        hop_stats.insert(
            t.as_str().to_string(),
            HopStats {
                plant_to_agent: Percentiles::of(&mut hops[i].0),
                agent_to_plant: Percentiles::of(&mut hops[i].1),
            },
        );
    }
    Ok((cycle_stats, hop_stats, cycles))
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

/// The table `launch bench` prints.
pub fn table(r: &BenchReport) -> String {
    let mut s = String::new();
    cycle_table(&mut s, r);
    placements_table(&mut s, r);
    hops_table(&mut s, r);
    payload_table(&mut s, r);
    scaling_table(&mut s, r);
    realtime_table(&mut s, r);
    s
}

/// One row of percentiles, µs.
fn row(s: &mut String, name: &str, p: &Percentiles) {
    use std::fmt::Write;
    let _ =
        write!(s, "  {name:<16}{:>9.1}{:>9.1}{:>9.1}{:>9.1}{:>9.1}", p.p50_us, p.p90_us, p.p99_us, p.p999_us, p.max_us);
}

/// The lockstep cycle on each transport, with the ratios.
fn cycle_table(s: &mut String, r: &BenchReport) {
    use std::fmt::Write;
    let _ = writeln!(s, "cycle: lockstep, {} robots (launch → plant → agents → plant → launch), µs", r.robots);
    let _ = writeln!(
        s,
        "  {:<16}{:>9}{:>9}{:>9}{:>9}{:>9}{:>9}{:>11}{:>22}",
        "transport", "p50", "p90", "p99", "p99.9", "max", "cycles", "cycles/s", "wake-ups/cycle l+p+a"
    );
    for t in TRANSPORTS {
        let c = &r.cycle[t.as_str()];
        row(s, t.as_str(), &c.latency);
        let w = &c.switches_per_cycle;
        let wakes = format!("{:.2} = {:.2}+{:.2}+{:.2}", w.total, w.launch, w.plant, w.agents);
        let _ = writeln!(s, "{:>9}{:>11.0}{:>22}", c.cycles, c.cycles_per_s, wakes);
    }
    let _ = writeln!(
        s,
        "  iceoryx2 / floor: p50 {:.2}×, p99 {:.2}×;  iceoryx2 / baseline: p50 {:.2}×, p99 {:.2}×",
        r.ratios["p50_vs_floor"], r.ratios["p99_vs_floor"], r.ratios["p50_vs_baseline"], r.ratios["p99_vs_baseline"]
    );
    let _ = writeln!(
        s,
        "  iceoryx2 futex events / futex floor: p50 {:.2}×, p99 {:.2}×;  / socket events: p50 {:.2}×, p99 {:.2}×",
        r.ratios["futex_events_p50_vs_futex_floor"],
        r.ratios["futex_events_p99_vs_futex_floor"],
        r.ratios["futex_events_p50_vs_socket_events"],
        r.ratios["futex_events_p99_vs_socket_events"]
    );
    let _ = writeln!(s, "  (wake-ups: voluntary context switches of the launcher, plant and agents per cycle)");
}

/// The hops inside the cycle.
fn hops_table(s: &mut String, r: &BenchReport) {
    use std::fmt::Write;
    let _ = writeln!(s, "hops inside the cycle, µs");
    let _ = writeln!(s, "  {:<16}{:>9}{:>9}{:>9}{:>9}{:>9}", "", "p50", "p90", "p99", "p99.9", "max");
    for t in TRANSPORTS {
        let h = &r.hops[t.as_str()];
        row(s, &format!("{} p→a", t.as_str()), &h.plant_to_agent);
        s.push('\n');
        row(s, &format!("{} a→p", t.as_str()), &h.agent_to_plant);
        s.push('\n');
    }
}

/// The payload sweep.
fn payload_table(s: &mut String, r: &BenchReport) {
    use std::fmt::Write;
    let _ = writeln!(s, "payload, one hop, µs");
    let _ = writeln!(
        s,
        "  {:<10}{:>13}{:>13}{:>13}{:>13}{:>10}",
        "bytes", "iceoryx2 p50", "iceoryx2 p99", "baseline p50", "baseline p99", "speed-up"
    );
    for p in &r.payload {
        let _ = writeln!(
            s,
            "  {:<10}{:>13.1}{:>13.1}{:>13.1}{:>13.1}{:>9.1}×",
            p.bytes, p.iceoryx2.p50_us, p.iceoryx2.p99_us, p.baseline.p50_us, p.baseline.p99_us, p.speedup_p50
        );
    }
}

/// The cycle by formation size.
fn scaling_table(s: &mut String, r: &BenchReport) {
    use std::fmt::Write;
    if !r.scaling.is_empty() {
        let _ = writeln!(s, "cycle by formation size (p50 / p99 µs, cycles/s)");
        let _ =
            writeln!(s, "  {:<8}{:>24}{:>24}{:>24}{:>14}", "robots", "iceoryx2", "baseline", "floor", "iox/floor p50");
        let cell = |c: &CycleStats| format!("{:.1} / {:.1}, {:.0}", c.latency.p50_us, c.latency.p99_us, c.cycles_per_s);
        let _ = writeln!(
            s,
            "  {:<8}{:>24}{:>24}{:>24}{:>13.2}×",
            r.robots,
            cell(&r.cycle["iceoryx2"]),
            cell(&r.cycle["baseline"]),
            cell(&r.cycle["floor"]),
            r.ratios["p50_vs_floor"]
        );
        for p in &r.scaling {
            let _ = writeln!(
                s,
                "  {:<8}{:>24}{:>24}{:>24}{:>13.2}×",
                p.robots,
                cell(&p.cycle["iceoryx2"]),
                cell(&p.cycle["baseline"]),
                cell(&p.cycle["floor"]),
                p.p50_vs_floor
            );
        }
    }
}

/// The realtime runs: socket events, futex events, and socket events with another agent.
fn realtime_table(s: &mut String, r: &BenchReport) {
    realtime_rows(s, &r.realtime);
    realtime_rows(s, &r.realtime_futex);
    for rt in &r.realtime_loaded {
        realtime_rows(s, rt);
    }
    paced::table(s, &r.paced);
    if let Some(o) = &r.realtime_other_agent {
        use std::fmt::Write;
        let _ = writeln!(s, "with another agent: {}", o.agents.join(" | "));
        realtime_rows(s, o);
        for (robot, h) in &o.hops_per_robot {
            let _ = writeln!(
                s,
                "  {robot}: plant → agent p50 {:.0} µs, agent → plant p50 {:.0} µs",
                h.plant_to_agent.p50_us, h.agent_to_plant.p50_us
            );
        }
    }
}

/// One realtime run.
fn realtime_rows(s: &mut String, rt: &RealtimeStats) {
    use std::fmt::Write;
    let _ = writeln!(
        s,
        "realtime {} Hz, {} events{}, {:.0} s ({} ticks): start jitter p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs; deadline misses {}; late commands {}; CPU {:.2} % of one core; peak RSS {} KiB",
        rt.rate_hz,
        rt.events,
        conditions(rt),
        rt.duration_s,
        rt.ticks,
        rt.jitter_p50_us,
        rt.jitter_p99_us,
        rt.jitter_max_us,
        rt.deadline_misses,
        rt.late_commands,
        rt.cpu_percent,
        rt.peak_rss_kib
    );
    for p in &rt.processes {
        let name = p["name"].as_str().unwrap_or("");
        let _ = writeln!(
            s,
            "  {:<10} CPU {:.2} %, {:.1} µs and {:.2} wake-ups per tick (steady state), peak RSS {} KiB, CPUs {}",
            name,
            p["cpu_percent"].as_f64().unwrap_or(0.0),
            rt.cpu_us_per_tick.get(name).copied().unwrap_or(f64::NAN),
            rt.switches_per_tick.get(name).copied().unwrap_or(f64::NAN),
            p["peak_rss_kib"],
            p["cpus"].as_str().unwrap_or("?")
        );
    }
    let _ = writeln!(
        s,
        "  all processes: {:.1} µs of CPU, {:.2} wake-ups ({:.2} involuntary switches) and {:.2} page faults per tick (steady state: {} ticks minus a run of {})",
        rt.cpu_us_per_tick.get("total").copied().unwrap_or(f64::NAN),
        rt.switches_per_tick.get("total").copied().unwrap_or(f64::NAN),
        rt.involuntary_switches_per_tick.get("total").copied().unwrap_or(f64::NAN),
        rt.minor_faults_per_tick.get("total").copied().unwrap_or(f64::NAN)
            + rt.major_faults_per_tick.get("total").copied().unwrap_or(f64::NAN),
        rt.ticks,
        rt.short_run_ticks
    );
    let (pa, ap) = (&rt.hops.plant_to_agent, &rt.hops.agent_to_plant);
    let _ = writeln!(
        s,
        "  hops at {} Hz, µs: plant → agent p50 {:.1}, p99 {:.1}, max {:.1}; agent → plant p50 {:.1}, p99 {:.1}, max {:.1}",
        rt.rate_hz, pa.p50_us, pa.p99_us, pa.max_us, ap.p50_us, ap.p99_us, ap.max_us
    );
}

/// `, under cpu load, --rt-priority 10` (nothing for a quiet run with the normal scheduler).
fn conditions(rt: &RealtimeStats) -> String {
    let load = rt.load.as_ref().map_or(String::new(), |l| format!(", under {l} load"));
    let sched = match (rt.rt_priority_asked, rt.rt_priority) {
        (None, _) => String::new(),
        (Some(p), Some(_)) => format!(", --rt-priority {p}"),
        (Some(p), None) => format!(", --rt-priority {p} refused (normal scheduler)"),
    };
    load + &sched
}

/// The cycle in each placement, with iceoryx2's ratios against the floors.
fn placements_table(s: &mut String, r: &BenchReport) {
    use std::fmt::Write;
    let _ = writeln!(s, "cycle by placement (p50 / p99 µs, cycles/s)");
    let _ = write!(s, "  {:<22}", "placement");
    for t in TRANSPORTS {
        let _ = write!(s, "{:>24}", t.as_str());
    }
    let _ = writeln!(s, "{:>12}{:>12}{:>14}", "p50/floor", "p50/futex", "fx-ev/futex");
    for (name, p) in &r.placements {
        let _ = write!(s, "  {:<22}", format!("{name} (CPUs {})", p.cpus));
        for t in TRANSPORTS {
            let c = &p.cycle[t.as_str()];
            let _ = write!(
                s,
                "{:>24}",
                format!("{:.1} / {:.1}, {:.0}", c.latency.p50_us, c.latency.p99_us, c.cycles_per_s)
            );
        }
        let _ = writeln!(
            s,
            "{:>11.2}×{:>11.2}×{:>13.2}×",
            p.ratios["p50_vs_floor"], p.ratios["p50_vs_futex_floor"], p.ratios["futex_events_p50_vs_futex_floor"]
        );
    }
}
