//! Which agents hang: alive, but their robot has had no command from them for the hang timeout.
//! Decided from the recorded frames alone (no clock of its own), so that a paused launcher, which
//! records nothing while it is paused, never takes its agents for hung.

use crate::run_folder::recording::FrameRecord;
use messages::RobotId;
use messages::plant_to_launch::CommandSource;

/// The silence of each robot's agent, measured on the frames' arrival times.
#[derive(Debug, Clone)]
pub(crate) struct HangWatch {
    timeout_ns: u64,
    /// Per robot: when its agent last answered (the arrival of the last frame in which its command
    /// was `fresh` or `rejected`), or when the agent was started if it has not answered since;
    /// `None` while the launcher runs no agent for it. CLOCK_MONOTONIC ns.
    answered_ns: Vec<Option<u64>>,
    /// When the newest frame arrived, ns.
    latest_ns: u64,
    /// Per robot: its commands refused in a row (0 after a fresh one, and at a start).
    refused: Vec<u64>,
    /// As many refusals in a row make an agent faulty: the ticks of the hang timeout.
    refused_limit: u64,
}

impl HangWatch {
    /// `robots` robots, none with an agent yet; hung after `timeout_ns` of silence.
    /// A robot whose agent's commands are refused `refused_limit` ticks in a row is faulty.
    pub(crate) fn new(robots: usize, timeout_ns: u64) -> Self {
        Self {
            timeout_ns,
            answered_ns: vec![None; robots],
            latest_ns: 0,
            refused: vec![0; robots],
            refused_limit: u64::MAX,
        }
    }

    /// Counts `limit` refused commands in a row (at least 1) as a faulty agent.
    pub(crate) fn with_refused_limit(mut self, limit: u64) -> Self {
        self.refused_limit = limit.max(1);
        self
    }

    /// The launcher started `robot`'s agent at `now_ns`: its silence counts from then.
    pub(crate) fn started(&mut self, robot: RobotId, now_ns: u64) {
        if let Some(a) = self.answered_ns.get_mut(robot.index()) {
            *a = Some(now_ns);
        }
        if let Some(r) = self.refused.get_mut(robot.index()) {
            *r = 0;
        }
    }

    /// `robot`'s agent is gone (exited, killed): nothing to watch until it is started again.
    pub(crate) fn ended(&mut self, robot: RobotId) {
        if let Some(a) = self.answered_ns.get_mut(robot.index()) {
            *a = None;
        }
        if let Some(r) = self.refused.get_mut(robot.index()) {
            *r = 0;
        }
    }

    /// A frame arrived: the robots whose command in it is fresh or rejected answered (a rejected
    /// command is an answer: its agent is alive and working, if badly).
    pub(crate) fn on_frame(&mut self, frame: &FrameRecord) {
        let at = frame.timing.frame_received_ns;
        self.latest_ns = self.latest_ns.max(at);
        for (a, r) in self.answered_ns.iter_mut().zip(&frame.robots) {
            if let Some(t) = a
                && matches!(r.source(), CommandSource::Fresh | CommandSource::Rejected)
            {
                *t = (*t).max(at);
            }
        }
        for (n, r) in self.refused.iter_mut().zip(&frame.robots) {
            match r.source() {
                CommandSource::Rejected => *n += 1,
                CommandSource::Fresh => *n = 0,
                // A missing command neither ends nor extends a run of refusals.
                CommandSource::Held | CommandSource::Stopped => {}
            }
        }
    }

    /// The robots whose running agent's last commands were all refused, as many as the limit
    /// or more, with how many.
    pub(crate) fn refusing(&self) -> Vec<(RobotId, u64)> {
        self.refused
            .iter()
            .zip(&self.answered_ns)
            .enumerate()
            .filter(|(_, (n, a))| a.is_some() && **n >= self.refused_limit)
            .map(|(i, (n, _))| (RobotId::from_index(i), *n))
            .collect()
    }

    /// The robots whose agent has been silent for the timeout or longer, with how long, ns.
    pub(crate) fn hung(&self) -> Vec<(RobotId, u64)> {
        self.answered_ns
            .iter()
            .enumerate()
            .filter_map(|(i, a)| {
                let silent = self.latest_ns.saturating_sub((*a)?);
                (silent >= self.timeout_ns).then_some((RobotId::from_index(i), silent))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run_folder::recording::{RobotRecord, TickTiming};
    use messages::{Pose, WheelSpeeds};

    fn frame(received_ns: u64, sources: [CommandSource; 3]) -> FrameRecord {
        let robots = sources
            .iter()
            .map(|s| RobotRecord {
                pose: Pose::default(),
                applied: WheelSpeeds::ZERO,
                wheels: WheelSpeeds::ZERO,
                torque_nm: [0.0; 2],
                command: *s,
                sensing_latency_ns: 0,
                command_latency_ns: 0,
                commanded: None,
                sensing: Default::default(),
            })
            .collect();
        let timing = TickTiming { frame_received_ns: received_ns, ..TickTiming::default() };
        FrameRecord { tick: 0, time_s: 0.0, robots, edges: Vec::new(), timing, events: Vec::new(), logs: Vec::new() }
    }

    const S: u64 = 1_000_000_000;

    #[test]
    fn refusals_in_a_row_up_to_the_limit_make_an_agent_faulty() {
        use CommandSource::{Fresh, Held, Rejected};
        let r = |i| RobotId::from_index(i);
        let mut w = HangWatch::new(3, 2 * S).with_refused_limit(3);
        for i in 0..3 {
            w.started(r(i), 0);
        }
        for (k, sources) in
            [[Rejected, Rejected, Fresh], [Rejected, Held, Fresh], [Fresh, Rejected, Fresh]].iter().enumerate()
        {
            w.on_frame(&frame(k as u64, *sources));
        }
        assert!(w.refusing().is_empty(), "robot 1's run ended with a fresh command; robot 2 has 2");
        w.on_frame(&frame(4, [Rejected, Rejected, Fresh]));
        assert_eq!(w.refusing(), [(r(1), 3)], "held ticks neither count nor break the run");
        w.ended(r(1));
        assert!(w.refusing().is_empty(), "an agent gone is not watched");
    }

    #[test]
    fn silence_counts_on_the_frames_from_the_last_answer_or_the_start() {
        use CommandSource::{Fresh, Held, Rejected, Stopped};
        let r = |i| RobotId::from_index(i);
        let mut w = HangWatch::new(3, 2 * S);
        for i in 0..3 {
            w.started(r(i), 0);
        }
        w.on_frame(&frame(S / 2, [Fresh, Held, Rejected]));
        w.on_frame(&frame(2 * S, [Fresh, Stopped, Rejected]));
        // Robot 2 has been silent since its start at 0: 2 s.
        assert_eq!(w.hung(), [(r(1), 2 * S)]);
        w.ended(r(1));
        assert!(w.hung().is_empty());
        // A launcher paused for 10 s records nothing meanwhile: no frame, no silence.
        w.started(r(1), 2 * S);
        w.on_frame(&frame(12 * S, [Fresh, Fresh, Fresh]));
        assert!(w.hung().is_empty());
        // Robot 3 not started again after it ended: never hung.
        w.ended(r(2));
        w.on_frame(&frame(20 * S, [Fresh, Fresh, Stopped]));
        assert!(w.hung().is_empty());
    }
}
