//! The launcher's tick clock: when each tick starts. Realtime: tick k starts at t0 + k·dt on
//! absolute deadlines (no drift however late a wake-up was); lockstep: at once. The time source
//! is a trait so that the pacing is tested with a fake clock (copper-rs' `LoopRateLimiter`).
//!
//! A launcher that wakes up late (paused by `kill -STOP`, Ctrl-Z or a debugger, starved, or held
//! up by a paused plant) keeps its absolute schedule rather than re-anchoring it: the ticks whose
//! time has passed start at once, one after the other, none skipped (tick k still has
//! t_k = k·dt), each with its full command window from when it actually starts, until the clock
//! has caught up. How late each started is in its recorded timing (`tick_sent_ns −
//! scheduled_ns`); the summary counts the ticks one period or more late as `overruns`.

use crate::run_folder::recording::Mode;
use ipc::{IpcError, Wake};
use std::time::Duration;

/// How far ahead of a realtime tick the coarse, interruptible sleep ends; the rest is slept on an
/// absolute `clock_nanosleep`.
const FINE_SLEEP_NS: u64 = 1_000_000;
/// A coarse sleep is taken only when the tick is further away than this.
const COARSE_MIN_NS: u64 = 2_000_000;
/// Tick 0 starts this long after the clock is made.
const START_DELAY_NS: u64 = 1_000_000;
/// Lockstep: how long the launcher waits for a frame before it declares the plant stuck.
pub const LOCKSTEP_FRAME_TIMEOUT: Duration = Duration::from_secs(10);
/// Realtime: how much longer than one dt the launcher waits for a frame. Only time in which the
/// plant was running counts (see [`crate::run::tick_link::TickLink::await_frame`]): a paused plant is
/// waited for.
pub const REALTIME_FRAME_SLACK: Duration = Duration::from_secs(1);

/// What the clock reads and how it sleeps.
pub trait TimeSource {
    /// CLOCK_MONOTONIC, ns.
    fn now_ns(&self) -> u64;
    /// Sleeps up to `d`, waking early for SIGINT/SIGTERM (then [`Wake::Terminate`]).
    fn nap(&mut self, d: Duration) -> Result<Wake, IpcError>;
    /// Sleeps until the clock reads `deadline_ns` (at once if it passed); `false` when a signal
    /// cut the sleep short.
    fn sleep_until(&mut self, deadline_ns: u64) -> bool;
    /// SIGINT or SIGTERM arrived.
    fn termination_requested(&self) -> bool;
}

/// When a tick starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TickStart {
    /// When the tick should have started (realtime) or did (lockstep), CLOCK_MONOTONIC ns.
    pub scheduled_ns: u64,
    /// The plant's deadline for the agents' commands of this tick, ns; 0 in lockstep (none).
    pub deadline_ns: u64,
}

/// What pacing a tick ended with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Paced {
    /// Start the tick.
    Start(TickStart),
    /// SIGINT or SIGTERM came while waiting: end the run.
    Interrupted,
}

/// Decides when each tick starts.
pub trait Pacer {
    /// Waits for the start of tick `k`.
    fn pace(&mut self, k: u64) -> Result<Paced, IpcError>;
    /// How long to wait for the frame of a tick before the plant counts as silent.
    fn frame_limit(&self) -> Duration;
}

/// The realtime or lockstep clock over a [`TimeSource`].
pub struct TickClock<T: TimeSource> {
    mode: Mode,
    source: T,
    /// When tick 0 starts, ns.
    t0_ns: u64,
    /// The tick period, ns.
    dt_ns: f64,
    /// Whether a realtime tick is slept in two parts, waking 1 ms before it (see `realtime`).
    pre_wake: bool,
}

impl<T: TimeSource> TickClock<T> {
    /// A clock of period 1/`rate_hz` s whose tick 0 starts about 1 ms from now.
    pub fn new(mode: Mode, rate_hz: f64, source: T) -> Self {
        let t0_ns = source.now_ns() + START_DELAY_NS;
        Self { mode, source, t0_ns, dt_ns: 1e9 / rate_hz, pre_wake: true }
    }

    /// The same clock sleeping to each tick in one absolute sleep: one wake-up a tick less. For
    /// a launcher under SCHED_FIFO, which the scheduler wakes at once (BENCHMARKS.md, issue 30).
    pub fn without_pre_wake(self) -> Self {
        Self { pre_wake: false, ..self }
    }

    /// When realtime tick `k` should start: t0 + k·dt, from t0 every time (no accumulated drift).
    pub fn scheduled_ns(&self, k: u64) -> u64 {
        self.t0_ns + (k as f64 * self.dt_ns).round() as u64
    }

    fn realtime(&mut self, k: u64) -> Result<Paced, IpcError> {
        // A request that came while the launcher was not sleeping (computing, writing, or handed
        // to another thread) cut no sleep short: looked at once per tick, whatever woke it.
        if self.source.termination_requested() {
            return Ok(Paced::Interrupted);
        }
        let scheduled = self.scheduled_ns(k);
        // Sleep on the waitset until 1 ms before the tick (it wakes for SIGINT/SIGTERM), then to
        // the tick on an absolute clock_nanosleep: a single long sleep was measured to start
        // ticks later (the vCPU wakes from a deeper idle).
        let now = self.source.now_ns();
        if self.pre_wake
            && scheduled > now + COARSE_MIN_NS
            && self.source.nap(Duration::from_nanos(scheduled - now - FINE_SLEEP_NS))? == Wake::Terminate
        {
            return Ok(Paced::Interrupted);
        }
        while !self.source.sleep_until(scheduled) {
            if self.source.termination_requested() {
                return Ok(Paced::Interrupted);
            }
        }
        // A tick that starts late still gives the agents half a period from its start.
        let deadline_ns = scheduled.max(self.source.now_ns()) + (0.5 * self.dt_ns) as u64;
        Ok(Paced::Start(TickStart { scheduled_ns: scheduled, deadline_ns }))
    }
}

impl<T: TimeSource> Pacer for TickClock<T> {
    fn pace(&mut self, k: u64) -> Result<Paced, IpcError> {
        match self.mode {
            Mode::Realtime => self.realtime(k),
            // No wait to cut short: a termination request that came during the last tick (or
            // before it, with a SIGCONT after) is looked at here, once per tick.
            Mode::Lockstep if self.source.termination_requested() => Ok(Paced::Interrupted),
            Mode::Lockstep => Ok(Paced::Start(TickStart { scheduled_ns: self.source.now_ns(), deadline_ns: 0 })),
        }
    }

    fn frame_limit(&self) -> Duration {
        match self.mode {
            Mode::Realtime => Duration::from_nanos(self.dt_ns as u64) + REALTIME_FRAME_SLACK,
            Mode::Lockstep => LOCKSTEP_FRAME_TIMEOUT,
        }
    }
}

/// The machine's CLOCK_MONOTONIC; its naps are `clock_nanosleep`s, which SIGINT/SIGTERM cut
/// short (see [`ipc::catch_termination`]).
#[derive(Debug, Default)]
pub struct Monotonic;

impl Monotonic {
    /// The system clock. For realtime, call [`fine_timer_slack`] once too.
    pub fn new() -> Self {
        ipc::catch_termination();
        Self
    }
}

/// Sets this thread's timer slack to 1 ns: the default (50 µs) would make every realtime tick
/// start up to 50 µs late.
pub fn fine_timer_slack() {
    // SAFETY: prctl(PR_SET_TIMERSLACK) only changes this thread's timer slack.
    unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong) };
}

impl TimeSource for Monotonic {
    fn now_ns(&self) -> u64 {
        ipc::monotonic_ns()
    }

    fn nap(&mut self, d: Duration) -> Result<Wake, IpcError> {
        // Slept through or cut short, the request is looked at: it may have come to another
        // thread, or before the nap.
        let _ = ipc::sleep_until_ns(ipc::monotonic_ns() + d.as_nanos() as u64);
        Ok(ipc::interrupted())
    }

    fn sleep_until(&mut self, deadline_ns: u64) -> bool {
        ipc::sleep_until_ns(deadline_ns)
    }

    fn termination_requested(&self) -> bool {
        ipc::termination_requested()
    }
}

#[cfg(test)]
pub(crate) mod fake {
    //! A clock that moves only when slept on, for tests of the pacing and the launcher's loop.

    use super::*;

    /// A fake CLOCK_MONOTONIC: sleeping moves it to the deadline (plus `late_ns` of the next
    /// wake-up, to model a late scheduler), naps move it by the nap.
    #[derive(Debug, Default)]
    pub struct FakeTime {
        pub now_ns: u64,
        /// Added to the next wake-up of `sleep_until`, then reset.
        pub late_ns: u64,
        /// Every nap taken, ns.
        pub naps: Vec<u64>,
        /// Every absolute sleep, its deadline, ns.
        pub sleeps: Vec<u64>,
        /// The next nap reports SIGTERM.
        pub terminate: bool,
        /// Termination was requested while no wait was cut short (the signal went to another
        /// thread, or came between waits): only asking tells.
        pub requested: bool,
    }

    impl TimeSource for FakeTime {
        fn now_ns(&self) -> u64 {
            self.now_ns
        }

        fn nap(&mut self, d: Duration) -> Result<Wake, IpcError> {
            self.naps.push(d.as_nanos() as u64);
            if self.terminate {
                return Ok(Wake::Terminate);
            }
            self.now_ns += d.as_nanos() as u64;
            Ok(Wake::Ready)
        }

        fn sleep_until(&mut self, deadline_ns: u64) -> bool {
            self.sleeps.push(deadline_ns);
            self.now_ns = self.now_ns.max(deadline_ns) + std::mem::take(&mut self.late_ns);
            true
        }

        fn termination_requested(&self) -> bool {
            self.terminate || self.requested
        }
    }
}

#[cfg(test)]
mod tests {
    use super::fake::FakeTime;
    use super::*;

    fn start(p: Paced) -> TickStart {
        match p {
            Paced::Start(s) => s,
            Paced::Interrupted => panic!("interrupted"),
        }
    }

    #[test]
    fn realtime_ticks_start_on_absolute_deadlines_without_drift() {
        let mut clock = TickClock::new(Mode::Realtime, 20.0, FakeTime { now_ns: 5_000, ..FakeTime::default() });
        let t0 = 5_000 + START_DELAY_NS;
        for k in 0..1000 {
            let s = start(clock.pace(k).unwrap());
            assert_eq!(s.scheduled_ns, t0 + k * 50_000_000, "tick {k}");
            assert_eq!(s.deadline_ns, s.scheduled_ns + 25_000_000);
            // Some work happens within the tick.
            clock.source.now_ns += 3_000_000;
        }
        // The 1000th tick is exactly 999 periods after the first: nothing accumulated.
        assert_eq!(clock.source.sleeps.last().copied(), Some(t0 + 999 * 50_000_000));
        // Tick 0 is 1 ms away: no coarse nap; every later one naps to 1 ms before its tick.
        assert_eq!(clock.source.naps.len(), 999);
        assert!(clock.source.naps.iter().all(|&n| n == 50_000_000 - 3_000_000 - FINE_SLEEP_NS));
    }

    #[test]
    fn without_pre_wake_each_tick_is_one_absolute_sleep_on_the_same_schedule() {
        let mut clock =
            TickClock::new(Mode::Realtime, 20.0, FakeTime { now_ns: 5_000, ..FakeTime::default() }).without_pre_wake();
        let t0 = 5_000 + START_DELAY_NS;
        for k in 0..100 {
            let s = start(clock.pace(k).unwrap());
            assert_eq!(s.scheduled_ns, t0 + k * 50_000_000, "tick {k}");
            clock.source.now_ns += 3_000_000;
        }
        assert!(clock.source.naps.is_empty(), "{:?}", clock.source.naps);
        assert_eq!(clock.source.sleeps.len(), 100);
        assert_eq!(clock.source.sleeps.last().copied(), Some(t0 + 99 * 50_000_000));
    }

    #[test]
    fn a_late_wake_up_does_not_move_the_later_ticks() {
        let mut clock = TickClock::new(Mode::Realtime, 10.0, FakeTime::default());
        let t0 = START_DELAY_NS;
        start(clock.pace(0).unwrap());
        // The wake-up into tick 1 comes 30 ms late …
        clock.source.late_ns = 30_000_000;
        assert_eq!(start(clock.pace(1).unwrap()).scheduled_ns, t0 + 100_000_000);
        assert_eq!(clock.source.now_ns, t0 + 130_000_000);
        // … and tick 2 is still at t0 + 2·dt: the nap is shorter by what was lost.
        assert_eq!(start(clock.pace(2).unwrap()).scheduled_ns, t0 + 200_000_000);
        assert_eq!(clock.source.naps.last().copied(), Some(70_000_000 - FINE_SLEEP_NS));
        // A tick whose time has passed is started at once, with no sleep at all, and its
        // deadline is half a period from when it starts.
        clock.source.now_ns = t0 + 450_000_000;
        let naps = clock.source.naps.len();
        let late = start(clock.pace(3).unwrap());
        assert_eq!((late.scheduled_ns, late.deadline_ns), (t0 + 300_000_000, t0 + 500_000_000));
        assert_eq!(clock.source.naps.len(), naps);
        assert_eq!(clock.source.now_ns, t0 + 450_000_000);
        // The ticks owed run back to back, then the schedule is t0 + k·dt again.
        assert_eq!(start(clock.pace(4).unwrap()).scheduled_ns, t0 + 400_000_000);
        assert_eq!(clock.source.now_ns, t0 + 450_000_000);
        assert_eq!(start(clock.pace(5).unwrap()).scheduled_ns, t0 + 500_000_000);
        assert_eq!(clock.source.now_ns, t0 + 500_000_000);
    }

    #[test]
    fn a_termination_while_napping_ends_the_pacing() {
        let mut clock = TickClock::new(Mode::Realtime, 20.0, FakeTime::default());
        start(clock.pace(0).unwrap());
        clock.source.terminate = true;
        assert_eq!(clock.pace(1).unwrap(), Paced::Interrupted);
    }

    #[test]
    fn a_termination_that_cut_no_sleep_short_ends_the_pacing_at_the_next_tick() {
        for pre_wake in [true, false] {
            let clock = TickClock::new(Mode::Realtime, 20.0, FakeTime::default());
            let mut clock = if pre_wake { clock } else { clock.without_pre_wake() };
            start(clock.pace(0).unwrap());
            clock.source.requested = true;
            assert_eq!(clock.pace(1).unwrap(), Paced::Interrupted, "pre-wake {pre_wake}");
            assert_eq!(clock.pace(2).unwrap(), Paced::Interrupted, "pre-wake {pre_wake}: it stays");
        }
    }

    #[test]
    fn lockstep_starts_now_with_no_deadline() {
        let mut clock = TickClock::new(Mode::Lockstep, 20.0, FakeTime { now_ns: 7, ..FakeTime::default() });
        assert_eq!(clock.pace(0).unwrap(), Paced::Start(TickStart { scheduled_ns: 7, deadline_ns: 0 }));
        clock.source.now_ns = 1_000_000_000;
        assert_eq!(clock.pace(500).unwrap(), Paced::Start(TickStart { scheduled_ns: 1_000_000_000, deadline_ns: 0 }));
        assert!(clock.source.naps.is_empty() && clock.source.sleeps.is_empty());
        assert_eq!(clock.frame_limit(), LOCKSTEP_FRAME_TIMEOUT);
        let rt = TickClock::new(Mode::Realtime, 20.0, FakeTime::default());
        assert_eq!(rt.frame_limit(), Duration::from_millis(50) + REALTIME_FRAME_SLACK);
    }
}
