//! The cycle in both placements, every transport, in one run: `one_core` (every process on the
//! CPU `--cpus auto` picks) and `spread` (every process on every CPU the bench may use, placed by
//! the scheduler: the default). The bench process sets its own affinity before it starts a
//! placement's systems; their processes inherit it.

use crate::error::BenchError;
use crate::rounds::measure_cycles;
use crate::stats::{CycleStats, Measured, TRANSPORTS};
use launch::LaunchError;
use launch::supervision::cpu_placement::{Affinity, allowed_cpus, auto_cpus};
use scenario::Scenario;
use scenario::cpus::format_list;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// The placements measured, by their key in `bench.json`, with the domain tag of their systems.
pub const PLACEMENTS: [(&str, &str); 2] = [("one_core", "1c"), ("spread", "sp")];

/// The cycle in one placement.
#[derive(Debug, Clone, Serialize)]
pub struct PlacementStats {
    /// The CPUs every process could use.
    pub cpus: String,
    /// iceoryx2 (socket events), iceoryx2_futex (futex events), baseline, floor, futex_floor.
    pub cycle: BTreeMap<String, CycleStats>,
    /// iceoryx2 against the others, from the same run.
    pub ratios: BTreeMap<String, f64>,
}

/// The ratios of `cycle`: iceoryx2's p50/p99 against the baseline and both floors, and its
/// cycles/s against the floors', for socket events (the keys as they always were) and for futex
/// events (`futex_events_…`); and futex events against socket events.
pub fn ratios(cycle: &BTreeMap<String, CycleStats>) -> BTreeMap<String, f64> {
    let mut r = BTreeMap::new();
    for (system, key) in [("iceoryx2", ""), ("iceoryx2_futex", "futex_events_")] {
        let iox = &cycle[system];
        for t in TRANSPORTS.iter().skip(2) {
            let other = &cycle[t.as_str()];
            r.insert(format!("{key}p50_vs_{}", t.as_str()), iox.latency.p50_us / other.latency.p50_us);
            r.insert(format!("{key}p99_vs_{}", t.as_str()), iox.latency.p99_us / other.latency.p99_us);
        }
        r.insert(format!("{key}cycles_per_s_vs_floor"), iox.cycles_per_s / cycle["floor"].cycles_per_s);
        r.insert(format!("{key}cycles_per_s_vs_futex_floor"), iox.cycles_per_s / cycle["futex_floor"].cycles_per_s);
    }
    let (fx, so) = (&cycle["iceoryx2_futex"], &cycle["iceoryx2"]);
    r.insert("futex_events_p50_vs_socket_events".into(), fx.latency.p50_us / so.latency.p50_us);
    r.insert("futex_events_p99_vs_socket_events".into(), fx.latency.p99_us / so.latency.p99_us);
    r
}

/// Measures the cycle of `scenario` in each placement. Returns the placements and the spread
/// one's full measurement (the default placement: `cycle`, `hops` and the figure).
pub fn measure(
    scenario: &Scenario,
    tag: &str,
    (warmup, rounds, block): (usize, usize, usize),
    bins: &Path,
) -> Result<(BTreeMap<String, PlacementStats>, Measured), BenchError> {
    let allowed = allowed_cpus();
    let restore = Affinity::of(&allowed);
    let mut out = BTreeMap::new();
    let mut spread = None;
    for (name, short) in PLACEMENTS {
        let cpus = if name == "one_core" { auto_cpus(&allowed) } else { allowed.clone() };
        let shown = format_list(&cpus);
        Affinity::of(&cpus).apply_to_self().map_err(|source| {
            LaunchError::Placement(launch::supervision::cpu_placement::PlacementError::Affinity {
                cpus: shown.clone(),
                source,
            })
        })?;
        eprintln!("bench: cycle, placement {name} (CPUs {shown}), {rounds} rounds of {block} cycles per transport");
        let measured = measure_cycles(scenario, &format!("{tag}-{short}-"), warmup, rounds, block, bins);
        let _ = restore.apply_to_self();
        let measured = measured?;
        out.insert(
            name.to_string(),
            PlacementStats { cpus: shown, ratios: ratios(&measured.0), cycle: measured.0.clone() },
        );
        if name == "spread" {
            spread = Some(measured);
        }
    }
    let spread = spread.ok_or_else(|| BenchError::Failed { what: "the spread placement was not measured".into() })?;
    Ok((out, spread))
}
