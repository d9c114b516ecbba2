//! The launcher's clock: one sample per tick tells the plant to run tick k (or to stop).

use iceoryx2::prelude::*;

/// Start tick `tick` at simulated time `time_s = tick · dt`.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, bincode::Encode, bincode::Decode)]
#[type_name("formation::launch_to_plant::Tick")]
#[repr(C)]
pub struct Tick {
    /// Tick number k, from 0.
    pub tick: u64,
    /// Simulated time t_k = k · dt, s.
    pub time_s: f64,
    /// Realtime mode: CLOCK_MONOTONIC ns by which the plant must have the commands of this tick;
    /// a command that is not there by then is late. 0 in lockstep mode: wait for every command.
    pub command_deadline_ns: u64,
    /// When the launcher sent this sample, CLOCK_MONOTONIC ns.
    pub sent_ns: u64,
    /// 1: the run is over; the plant tells the agents and exits. 0: run the tick.
    pub stop: u8,
    /// Explicit padding: these samples are also sent as raw bytes (the benchmark's floor).
    pub _reserved: [u8; 7],
}

impl Tick {
    /// Tick `tick` at `time_s`, sent at `sent_ns` (CLOCK_MONOTONIC).
    pub fn new(tick: u64, time_s: f64, command_deadline_ns: u64, sent_ns: u64) -> Self {
        Self { tick, time_s, command_deadline_ns, sent_ns, stop: 0, _reserved: [0; 7] }
    }

    /// The end of the run.
    pub fn stop(tick: u64, time_s: f64) -> Self {
        Self { stop: 1, ..Self::new(tick, time_s, 0, 0) }
    }
}
