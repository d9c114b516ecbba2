//! The table `launch bench` prints ([`table`]): the cycle, its placements and hops, the payload
//! sweep, the cycle by formation size, and the realtime and paced runs.

use crate::paced;
use crate::realtime::RealtimeStats;
use crate::report::BenchReport;
use crate::stats::{CycleStats, TRANSPORTS};
use math::stats::Percentiles;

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
