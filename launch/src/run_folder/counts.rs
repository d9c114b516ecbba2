//! The robustness counts of `summary.json` (`overruns`, `hangs` per robot), from the frames alone
//! like the rest of the summary, so that `launch report` rebuilds them. One frame at a time: the
//! summary may be computed as the frames arrive.

use crate::run_folder::recording::{Event, FrameRecord, Mode};
use messages::RobotId;
use serde::{Deserialize, Serialize};

/// What the run survived: late realtime ticks and hung agents.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Robustness {
    /// Realtime ticks that started one period or more after their scheduled time t_0 + k·dt (the
    /// launcher was paused or starved, or a paused plant held it up): it ran them at once, in
    /// order, none skipped. Always 0 in lockstep. How late each tick started is in `run.bin`
    /// (`tick_sent_ns − scheduled_ns`).
    pub overruns: u64,
    /// Times the launcher killed each robot's agent as hung (alive but answering nothing for
    /// `hang_timeout_s`), robot i at index i − 1.
    pub hangs: Vec<u64>,
    /// Times the launcher killed each robot's agent as faulty: the plant refused its commands for
    /// as many ticks in a row as `hang_timeout_s` holds.
    pub refusals: Vec<u64>,
}

impl Robustness {
    /// No frame yet, for `robots` robots of a run in `mode` at `rate_hz`.
    pub fn new(robots: usize) -> Self {
        Self { overruns: 0, hangs: vec![0; robots], refusals: vec![0; robots] }
    }

    /// Counts one frame of a run in `mode` at `rate_hz`.
    pub fn add(&mut self, frame: &FrameRecord, mode: Mode, rate_hz: f64) {
        let period_ns = (1e9 / rate_hz) as u64;
        let t = &frame.timing;
        if mode == Mode::Realtime && t.tick_sent_ns >= t.scheduled_ns + period_ns {
            self.overruns += 1;
        }
        for e in &frame.events {
            let (counts, robot) = match e {
                Event::AgentHung { robot, .. } => (&mut self.hangs, *robot),
                Event::AgentRefused { robot, .. } => (&mut self.refusals, *robot),
                _ => continue,
            };
            if let Some(c) = RobotId::new(robot, counts.len() as u32).ok().and_then(|id| counts.get_mut(id.index())) {
                *c += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run_folder::recording::TickTiming;

    fn frame(late_ns: u64, events: Vec<Event>) -> FrameRecord {
        let timing = TickTiming { scheduled_ns: 1_000, tick_sent_ns: 1_000 + late_ns, ..TickTiming::default() };
        FrameRecord { tick: 0, time_s: 0.0, robots: Vec::new(), edges: Vec::new(), timing, events, logs: Vec::new() }
    }

    #[test]
    fn late_realtime_ticks_and_hangs_are_counted() {
        let mut r = Robustness::new(3);
        for late in [0, 49_999_999, 50_000_000, 2_000_000_000] {
            r.add(&frame(late, Vec::new()), Mode::Realtime, 20.0);
        }
        r.add(&frame(1 << 40, Vec::new()), Mode::Lockstep, 20.0);
        let hung = Event::AgentHung { robot: 2, pid: 7, silent_ms: 2000 };
        r.add(&frame(0, vec![hung.clone(), Event::AgentKilled { robot: 3, pid: 8 }]), Mode::Realtime, 20.0);
        r.add(&frame(0, vec![hung, Event::AgentHung { robot: 9, pid: 1, silent_ms: 1 }]), Mode::Realtime, 20.0);
        assert_eq!(r, Robustness { overruns: 2, hangs: vec![0, 2, 0], refusals: vec![0; 3] });
    }
}
