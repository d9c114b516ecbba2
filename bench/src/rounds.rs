//! The lockstep cycle measured on every transport at once: one system per transport, run in
//! rounds of blocks of cycles, the starting transport rotating, so that drift of the machine hits
//! every transport alike ([`measure_cycles`]).

use crate::cycle::System;
use crate::error::BenchError;
use crate::stats::{CycleStats, HopStats, Measured, TRANSPORTS};
use crate::switches::{self, CycleSwitches};
use ipc::Domain;
use math::stats::Percentiles;
use scenario::Scenario;
use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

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
    let mut systems = start_systems(scenario, prefix, bins)?;
    let result = run_rounds(&mut systems, scenario.robots.len(), warmup, rounds, block);
    systems.into_iter().for_each(System::stop);
    Ok(result?.figures())
}

/// One system per transport, in the order of [`TRANSPORTS`]; those started are stopped again if
/// one fails to start.
fn start_systems(scenario: &Scenario, prefix: &str, bins: &Path) -> Result<Vec<System>, BenchError> {
    let mut systems = Vec::new();
    for t in TRANSPORTS {
        match System::start(scenario, t, Domain::new(&format!("{prefix}{}", t.as_str()))?, bins) {
            Ok(s) => systems.push(s),
            Err(e) => {
                systems.into_iter().for_each(System::stop);
                return Err(e);
            }
        }
    }
    Ok(systems)
}

/// What the measured blocks gave, by transport (the index of [`TRANSPORTS`]).
struct Blocks {
    /// Each cycle's latency, ns.
    cycles: Vec<Vec<u64>>,
    /// Each robot's plant → agent and agent → plant hop of each cycle, ns.
    hops: Vec<(Vec<u64>, Vec<u64>)>,
    /// The wall time of the measured blocks.
    busy: Vec<Duration>,
    /// The context switches of the measured blocks.
    switched: Vec<CycleSwitches>,
}

/// `warmup` cycles on each system, then `rounds` rounds of one block of `block` cycles on each.
fn run_rounds(
    systems: &mut [System],
    robots: usize,
    warmup: usize,
    rounds: usize,
    block: usize,
) -> Result<Blocks, BenchError> {
    let n = systems.len();
    let mut b = Blocks {
        cycles: vec![Vec::new(); n],
        hops: vec![(Vec::new(), Vec::new()); n],
        busy: vec![Duration::ZERO; n],
        switched: vec![CycleSwitches::default(); n],
    };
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
                b.cycles[i].push(c.cycle_ns);
                for h in &c.hops[..c.robots] {
                    b.hops[i].0.push(h.0);
                    b.hops[i].1.push(h.1);
                }
            }
            b.busy[i] += start.elapsed();
            b.switched[i] += systems[i].switches(robots) - before;
        }
    }
    Ok(b)
}

impl Blocks {
    /// The figures by transport name, and the sorted cycle latencies.
    fn figures(self) -> Measured {
        let Self { mut cycles, mut hops, busy, switched } = self;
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
        (cycle_stats, hop_stats, cycles)
    }
}
