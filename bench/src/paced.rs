//! The cycle paced at the scenario's rate, as a realtime run paces it, over iceoryx2 with both
//! event kinds and over the futex floor, on the CPUs `--cpus auto` picks: the CPU each process
//! spends per tick (the scheduler's own count, `/proc/PID/schedstat`), beside the CPU of a thread
//! that only sleeps to the next tick and wakes: what one wake-up from idle costs on this machine.
//! The futex floor paced is the floor of a realtime run's CPU per tick.

use crate::error::BenchError;
use crate::cycle::System;
use crate::sockets::Transport;
use crate::switches;
use ipc::Domain;
use launch::LaunchError;
use launch::supervision::cpu_placement::{Affinity, allowed_cpus, auto_cpus};
use scenario::Scenario;
use scenario::cpus::format_list;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// The systems measured paced, in this order.
pub const PACED: [Transport; 3] = [Transport::Iceoryx2Futex, Transport::Iceoryx2, Transport::Futex];

/// One system paced.
#[derive(Debug, Clone, Serialize)]
pub struct PacedStats {
    /// CPU per tick of every process together, and of each role (the agents together), µs.
    pub cpu_us_per_tick: f64,
    pub launch_us: f64,
    pub plant_us: f64,
    pub agents_us: f64,
    /// Voluntary context switches per tick, all processes (one per wake-up).
    pub wakeups_per_tick: f64,
    /// Every command of every tick was fresh.
    pub all_fresh: bool,
}

/// The paced measurement.
#[derive(Debug, Clone, Serialize)]
pub struct PacedReport {
    pub rate_hz: f64,
    pub ticks: usize,
    pub cpus: String,
    /// By transport name: iceoryx2_futex, iceoryx2, futex_floor.
    pub systems: BTreeMap<String, PacedStats>,
    /// The CPU of one wake-up of a thread that does nothing but sleep to the next tick, µs.
    pub idle_wakeup_us: f64,
    /// iceoryx2 against the futex floor, CPU per tick, and the futex floor's CPU per tick in idle
    /// wake-ups.
    pub ratios: BTreeMap<String, f64>,
}

/// Sleeps to `t0 + k·dt` (absolute, CLOCK_MONOTONIC).
fn sleep_to(t0_ns: u64, dt_ns: f64, k: usize) {
    let at = t0_ns + (k as f64 * dt_ns).round() as u64;
    while !ipc::sleep_until_ns(at) {}
}

/// What this thread spends per wake-up when it does nothing but sleep to the next tick.
fn idle_wakeup_ns(ticks: usize, dt_ns: f64) -> f64 {
    let t0 = ipc::monotonic_ns() + dt_ns as u64;
    sleep_to(t0, dt_ns, 0);
    let before = switches::cpu_ns_of_this_thread();
    for k in 1..=ticks {
        sleep_to(t0, dt_ns, k);
    }
    (switches::cpu_ns_of_this_thread().saturating_sub(before)) as f64 / ticks as f64
}

/// Runs `ticks` cycles of `system`, each at the start of its tick.
fn paced(system: &mut System, robots: usize, ticks: usize, dt_ns: f64) -> Result<PacedStats, BenchError> {
    // A few ticks first, so that the measured ones start from the steady state.
    let t0 = ipc::monotonic_ns() + dt_ns as u64;
    for k in 0..5 {
        sleep_to(t0, dt_ns, k);
        system.cycle()?;
    }
    let (cpu0, sw0) = (system.cpu_ns(robots), system.switches(robots));
    let mut all_fresh = true;
    for k in 5..5 + ticks {
        sleep_to(t0, dt_ns, k);
        all_fresh &= system.cycle()?.all_fresh;
    }
    let (cpu, sw) = (system.cpu_ns(robots) - cpu0, system.switches(robots) - sw0);
    let per_tick = |ns: u64| ns as f64 / 1e3 / ticks as f64;
    let wakeups = sw.launch.voluntary + sw.plant.voluntary + sw.agents.voluntary;
    Ok(PacedStats {
        cpu_us_per_tick: per_tick(cpu.launch + cpu.plant + cpu.agents),
        launch_us: per_tick(cpu.launch),
        plant_us: per_tick(cpu.plant),
        agents_us: per_tick(cpu.agents),
        wakeups_per_tick: wakeups as f64 / ticks as f64,
        all_fresh,
    })
}

/// Measures each of [`PACED`] for `ticks` ticks at the scenario's rate, one system after the
/// other, and the idle wake-up, with this process (and so the systems it starts) on the CPUs
/// `--cpus auto` picks, as the realtime runs are.
pub fn measure(scenario: &Scenario, tag: &str, ticks: usize, bins: &Path) -> Result<PacedReport, BenchError> {
    let allowed = allowed_cpus();
    let restore = Affinity::of(&allowed);
    let cpus = auto_cpus(&allowed);
    let shown = format_list(&cpus);
    Affinity::of(&cpus).apply_to_self().map_err(|source| LaunchError::Placement(launch::supervision::cpu_placement::PlacementError::Affinity { cpus: shown.clone(), source }))?;
    let result = measure_here(scenario, tag, ticks, bins, shown);
    let _ = restore.apply_to_self();
    result
}

fn measure_here(
    scenario: &Scenario,
    tag: &str,
    ticks: usize,
    bins: &Path,
    cpus: String,
) -> Result<PacedReport, BenchError> {
    let dt_ns = 1e9 / scenario.rate_hz;
    let robots = scenario.robots.len();
    let mut systems = BTreeMap::new();
    for t in PACED {
        let mut s = System::start(scenario, t, Domain::new(&format!("{tag}-pc-{}", t.as_str()))?, bins)?;
        let stats = paced(&mut s, robots, ticks, dt_ns);
        s.stop();
        systems.insert(t.as_str().to_string(), stats?);
    }
    let idle_wakeup_us = idle_wakeup_ns(ticks, dt_ns) / 1e3;
    let floor = systems[Transport::Futex.as_str()].cpu_us_per_tick;
    let mut ratios = BTreeMap::new();
    for t in [Transport::Iceoryx2Futex, Transport::Iceoryx2] {
        ratios.insert(format!("{}_cpu_vs_futex_floor", t.as_str()), systems[t.as_str()].cpu_us_per_tick / floor);
    }
    ratios.insert("futex_floor_cpu_in_idle_wakeups".into(), floor / idle_wakeup_us.max(1e-3));
    Ok(PacedReport { rate_hz: scenario.rate_hz, ticks, cpus, systems, idle_wakeup_us, ratios })
}

/// The paced rows of the printed table.
pub fn table(s: &mut String, p: &PacedReport) {
    use std::fmt::Write;
    let _ = writeln!(
        s,
        "paced {} Hz, {} ticks on CPUs {} (the bench is the launcher): CPU per tick, all | launch | plant | agents; wake-ups per tick",
        p.rate_hz, p.ticks, p.cpus
    );
    for (name, st) in &p.systems {
        let _ = writeln!(
            s,
            "  {:<15} {:>6.0} µs | {:>5.0} | {:>5.0} | {:>5.0}; {:.2} wake-ups{}",
            name,
            st.cpu_us_per_tick,
            st.launch_us,
            st.plant_us,
            st.agents_us,
            st.wakeups_per_tick,
            if st.all_fresh { "" } else { " (some command not fresh)" }
        );
    }
    let _ = writeln!(
        s,
        "  one idle wake-up (a thread that only sleeps to the next tick): {:.1} µs; the futex floor is {:.1} of them per tick",
        p.idle_wakeup_us, p.ratios["futex_floor_cpu_in_idle_wakeups"]
    );
}
