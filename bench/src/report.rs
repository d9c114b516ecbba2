//! Everything `bench.json` holds ([`BenchReport`]), with the machine it was measured on.

use crate::paced;
use crate::placements;
use crate::realtime::RealtimeStats;
use crate::stats::{CycleStats, HopStats};
use math::stats::Percentiles;
use serde::Serialize;
use std::collections::BTreeMap;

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
    /// with the normal scheduler and with `--rt-priority` ([`RT_PRIORITY`](crate::realtime::RT_PRIORITY); its
    /// `rt_priority` is `None` where SCHED_FIFO was not permitted).
    pub realtime_loaded: Vec<RealtimeStats>,
    /// The cycle paced at the scenario's rate: the CPU per tick of iceoryx2 (both event kinds)
    /// and of the futex floor, and of one idle wake-up.
    pub paced: paced::PacedReport,
}

/// The machine's cores, CPU model and kernel.
pub(crate) fn machine() -> BTreeMap<String, String> {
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
