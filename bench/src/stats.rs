//! The figures of the lockstep cycle on one transport ([`CycleStats`], [`HopStats`]), and the
//! transports it is measured over, in the order the tables and `bench.svg` show them.

use crate::sockets::Transport;
use crate::switches;
use math::stats::Percentiles;
use serde::Serialize;
use std::collections::BTreeMap;

/// Every transport the cycle is measured over: iceoryx2 with either event kind, the socket
/// baseline and floor, and the futex floor.
pub(crate) const TRANSPORTS: [Transport; 5] =
    [Transport::Iceoryx2, Transport::Iceoryx2Futex, Transport::Baseline, Transport::Floor, Transport::Futex];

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

/// The cycle and its hops by transport, and each transport's sorted cycle latencies, ns (in the
/// order of [`TRANSPORTS`]).
pub(crate) type Measured = (BTreeMap<String, CycleStats>, BTreeMap<String, HopStats>, Vec<Vec<u64>>);
