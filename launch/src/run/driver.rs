//! The launcher's tick loop as its steps: pace, supervise, send the tick, await the frame, record,
//! report the status. Generic over the clock, the link to the plant and the supervision, so that
//! it runs in tests on a fake clock and an in-memory link.

use crate::error::LaunchError;
use crate::run::pacer::{Paced, Pacer, TickStart};
use crate::run::tick_link::{Awaited, IN_FLIGHT_LIMIT, TickLink};
use crate::run_folder::recording::{Event, FrameRecord, RecordWriter, TickTiming};
use messages::launch_to_plant::Tick;
use messages::plant_to_launch::{CommandSource, Frame};
use scenario::Scenario;
use std::time::{Duration, Instant};

/// How a run that did not fail ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum End {
    /// Every tick was run.
    Completed,
    /// SIGINT or SIGTERM stopped it first.
    Interrupted,
}

/// What the loop asks of the supervision of the processes.
pub trait Supervise {
    /// Reaps exited children; a dead plant is an error. `recorded` frames are in so far.
    fn reap(&mut self, tick: u64, recorded: usize) -> Result<(), LaunchError>;
    /// At the start of tick `tick`: due restarts and `--kill`s.
    fn on_tick(&mut self, tick: u64) -> Result<(), LaunchError>;
    /// The events since the last call, for the next frame.
    fn take_events(&mut self) -> Vec<Event>;
    /// The processes' lines since the last call, for the next frame.
    fn take_logs(&mut self) -> Vec<crate::run_folder::recording::LogRecord> {
        Vec::new()
    }
    /// A frame was recorded (the supervision watches for hung agents on the frames).
    fn on_frame(&mut self, _frame: &FrameRecord) {}
    /// Whether the plant is paused (stopped by a signal): waiting for its frame does not count
    /// against the frame limit meanwhile.
    fn plant_paused(&mut self) -> bool {
        false
    }
}

/// The live status line, printed about once a second.
struct Status {
    next: Instant,
    /// Commands missing at their deadline so far.
    late_total: u64,
}

/// Runs ticks 0..=last: one [`Driver::tick`] after the other.
pub struct Driver<'a, P: Pacer, L: TickLink, S: Supervise> {
    pub clock: P,
    pub link: &'a L,
    pub sup: S,
    pub writer: RecordWriter,
    /// Frames recorded so far (in `run.bin`; the loop keeps none in memory).
    pub recorded: usize,
    /// `--live`: each recorded frame is offered to the Foxglove live view (none by default).
    pub live: Option<&'a crate::viz::live::Live>,
    scenario: &'a Scenario,
    last: u64,
    /// `None` when quiet.
    status: Option<Status>,
    /// Whether a child may have exited since the last tick: the tick's reaping looks child by
    /// child only then (the real run: [`crate::run::exits::child_exited`]; by default always).
    exit_check: fn() -> bool,
    /// Whether a tick's frame is taken in when the clock wakes the launcher for the next tick
    /// (realtime) instead of by a wake-up of its own ([`Driver::taking_frames_at_the_next_tick`]).
    defer: bool,
    /// The tick sent whose frame is to be taken in at the start of the next one.
    in_flight: Option<InFlight>,
}

/// A tick sent, its frame not yet taken in.
#[derive(Debug, Clone, Copy)]
struct InFlight {
    k: u64,
    start: TickStart,
    sent_ns: u64,
}

/// The previous tick's frame at the start of a tick (deferred frames).
enum Previous {
    /// Waited for (it was late): taken in (boxed: only a late frame allocates).
    Taken(Box<Taken>),
    /// In, to be copied once this tick is sent; the events and lines of its record.
    In { f: InFlight, events: Vec<Event>, logs: Vec<crate::run_folder::recording::LogRecord> },
}

/// A frame taken in, with what goes into its record beside it.
struct Taken {
    frame: Frame,
    timing: TickTiming,
    events: Vec<Event>,
    logs: Vec<crate::run_folder::recording::LogRecord>,
}

impl<'a, P: Pacer, L: TickLink, S: Supervise> Driver<'a, P, L, S> {
    /// A loop over ticks 0..=`last` of `scenario`; `status` prints the live status line.
    pub fn new(
        clock: P,
        link: &'a L,
        sup: S,
        writer: RecordWriter,
        scenario: &'a Scenario,
        last: u64,
        status: bool,
    ) -> Self {
        let status = status.then(|| Status { next: Instant::now() + Duration::from_secs(1), late_total: 0 });
        Self {
            clock,
            link,
            sup,
            writer,
            recorded: 0,
            live: None,
            scenario,
            last,
            status,
            exit_check: || true,
            defer: false,
            in_flight: None,
        }
    }

    /// The same loop, reaping at the start of a tick only when `exit_check` says that a child
    /// may have exited (the wait for a late frame still reaps every time it is idle).
    pub fn with_exit_check(self, exit_check: fn() -> bool) -> Self {
        Self { exit_check, ..self }
    }

    /// The same loop, taking each tick's frame in (but the last's) when the clock next wakes the
    /// launcher, for the next tick, rather than by a wake-up of its own: one wake-up per tick less
    /// (issue 30). A realtime run's frame comes within a millisecond or so, long before the next
    /// tick; one that has not come by then is waited for as before, and the next tick is sent
    /// once it is in. The record of a tick is written after the next tick is sent, with the
    /// events of its own supervision; the frame's `frame_received_ns` is when it was taken in.
    pub fn taking_frames_at_the_next_tick(self) -> Self {
        Self { defer: true, ..self }
    }

    /// Runs every tick, then tells the plant (and through it the agents) that the run is over,
    /// however it ended.
    pub fn run(&mut self) -> Result<End, LaunchError> {
        let end = self.ticks();
        // A tick sent whose frame was to be taken in at the next one (SIGINT came meanwhile):
        // recorded if it is in.
        let in_flight = self.record_in_flight();
        let stop = self.last + 1;
        let _ = self.link.send_tick(Tick::stop(stop, self.scenario.tick_time_s(stop)));
        // The frames still in the writer's buffer, however the run ended; a run that failed keeps
        // its own error.
        let flushed = self.writer.flush();
        let end = end?;
        in_flight?;
        flushed?;
        Ok(end)
    }

    fn ticks(&mut self) -> Result<End, LaunchError> {
        for k in 0..=self.last {
            if self.tick(k)? == End::Interrupted {
                return Ok(End::Interrupted);
            }
        }
        Ok(End::Completed)
    }

    /// One tick: its named steps.
    fn tick(&mut self, k: u64) -> Result<End, LaunchError> {
        let Paced::Start(start) = self.clock.pace(k)? else { return Ok(End::Interrupted) };
        let Some((previous, start)) = self.previous_frame(k, start)? else { return Ok(End::Interrupted) };
        let recorded = self.recorded + usize::from(previous.is_some());
        let sent = self.supervise(k, recorded).and_then(|()| self.send_tick(k, start));
        // The previous tick's frame is copied and recorded once this tick is out: off the span
        // between the clock's wake-up and the send (the tick's start jitter).
        if let Some(p) = previous {
            match p {
                Previous::Taken(taken) => self.keep(*taken)?,
                Previous::In { f, events, logs } => self.copy_and_keep(f, events, logs)?,
            }
        }
        let sent_ns = sent?.sent_ns;
        let f = InFlight { k, start, sent_ns };
        if self.defer && k < self.last {
            self.in_flight = Some(f);
            return Ok(End::Completed);
        }
        match self.take_in(f)? {
            Some(taken) => self.keep(taken)?,
            None => return Ok(End::Interrupted),
        }
        Ok(End::Completed)
    }

    /// Deferred frames: whether the previous tick's frame came while the launcher slept (it is
    /// then copied after this tick is sent), or else the frame, waited for, and this tick paced
    /// again, since it starts only once that frame is in (late, it gives the agents their window
    /// from then). `None` on SIGINT/SIGTERM.
    fn previous_frame(&mut self, k: u64, start: TickStart) -> Result<Option<(Option<Previous>, TickStart)>, LaunchError> {
        let Some(f) = self.in_flight.take() else { return Ok(Some((None, start))) };
        if self.link.frame_in()? {
            // Its record holds the events of its own tick's supervision, not of this one's.
            let (events, logs) = (self.sup.take_events(), self.sup.take_logs());
            return Ok(Some((Some(Previous::In { f, events, logs }), start)));
        }
        let Some(taken) = self.take_in(f)? else { return Ok(None) };
        match self.clock.pace(k)? {
            Paced::Start(again) => Ok(Some((Some(Previous::Taken(Box::new(taken))), again))),
            Paced::Interrupted => {
                self.keep(taken)?;
                Ok(None)
            }
        }
    }

    /// Copies in the frame of `f`, which [`TickLink::frame_in`] said had come, and records it
    /// (waiting for it after all if what had come was another tick's).
    fn copy_and_keep(
        &mut self,
        f: InFlight,
        events: Vec<Event>,
        logs: Vec<crate::run_folder::recording::LogRecord>,
    ) -> Result<(), LaunchError> {
        let (frame, received_ns) = match self.link.take_frame(f.k)? {
            Some(got) => got,
            None => match self.await_frame(f.k)? {
                Some(got) => got,
                None => return Ok(()),
            },
        };
        let timing = self.timing(f, &frame, received_ns);
        self.keep(Taken { frame, timing, events, logs })
    }

    fn supervise(&mut self, k: u64, recorded: usize) -> Result<(), LaunchError> {
        if (self.exit_check)() {
            self.sup.reap(k, recorded)?;
        }
        self.sup.on_tick(k)
    }

    fn send_tick(&mut self, k: u64, start: TickStart) -> Result<Tick, LaunchError> {
        let tick = Tick::new(k, self.scenario.tick_time_s(k), start.deadline_ns, ipc::monotonic_ns());
        self.link.send_tick(tick)?;
        Ok(tick)
    }

    /// The frame of `f` (waited for if it is not in yet) with the events and log lines that go
    /// into its record; `None` on SIGINT/SIGTERM, `f` then kept in flight: it was sent, so its
    /// frame is still recorded if it comes ([`Self::record_in_flight`]).
    fn take_in(&mut self, f: InFlight) -> Result<Option<Taken>, LaunchError> {
        let Some((frame, received_ns)) = self.await_frame(f.k)? else {
            self.in_flight = Some(f);
            return Ok(None);
        };
        Ok(Some(self.taken(f, frame, received_ns)))
    }

    fn taken(&mut self, f: InFlight, frame: Frame, received_ns: u64) -> Taken {
        let timing = self.timing(f, &frame, received_ns);
        Taken { frame, timing, events: self.sup.take_events(), logs: self.sup.take_logs() }
    }

    fn timing(&self, f: InFlight, frame: &Frame, received_ns: u64) -> TickTiming {
        TickTiming {
            scheduled_ns: f.start.scheduled_ns,
            tick_sent_ns: f.sent_ns,
            tick_received_ns: frame.tick_received_ns,
            frame_sent_ns: frame.sent_ns,
            frame_received_ns: received_ns,
        }
    }

    /// The frame of the tick in flight when SIGINT/SIGTERM ended the run, recorded if it is in
    /// or comes within [`IN_FLIGHT_LIMIT`] (the frame limit, if shorter).
    fn record_in_flight(&mut self) -> Result<(), LaunchError> {
        let Some(f) = self.in_flight.take() else { return Ok(()) };
        match self.link.last_frame(f.k, IN_FLIGHT_LIMIT.min(self.clock.frame_limit()))? {
            Some((frame, received_ns)) => {
                let taken = self.taken(f, frame, received_ns);
                self.keep(taken)
            }
            None => Ok(()),
        }
    }

    /// The frame of tick `k` and when it came; `None` on SIGINT/SIGTERM. While none comes, looks
    /// whether the plant is still alive, and whether it is paused (then the wait does not count).
    fn await_frame(&mut self, k: u64) -> Result<Option<(Frame, u64)>, LaunchError> {
        let limit = self.clock.frame_limit();
        let recorded = self.recorded;
        let sup = &mut self.sup;
        let on_idle = || {
            sup.reap(k, recorded)?;
            Ok(sup.plant_paused())
        };
        match self.link.await_frame(k, limit, on_idle)? {
            Awaited::Frame { frame, received_ns } => Ok(Some((frame, received_ns))),
            Awaited::Interrupted => Ok(None),
            Awaited::TimedOut => Err(LaunchError::PlantSilent { tick: k, waited: limit, recorded }),
        }
    }

    /// Records a frame taken in, offers it to the live view and the supervision, and reports it.
    fn keep(&mut self, t: Taken) -> Result<(), LaunchError> {
        let record = FrameRecord::from_frame(&t.frame, t.timing, t.events, t.logs);
        self.writer.append(&record)?;
        if let Some(live) = self.live {
            live.offer(&record);
        }
        self.sup.on_frame(&record);
        let k = record.tick;
        self.report_status(k, &record);
        self.recorded += 1;
        Ok(())
    }

    fn report_status(&mut self, k: u64, record: &FrameRecord) {
        let Some(status) = &mut self.status else { return };
        status.late_total += record.robots.iter().filter(|r| r.command != CommandSource::Fresh).count() as u64;
        if k == 0 || Instant::now() >= status.next || k == self.last {
            status.next += Duration::from_secs(1);
            crate::say!(
                "tick {k:>6}/{}  t = {:7.2} s  max|e_ij| = {:8.4} m  mean speed = {:6.3} m/s  late = {}",
                self.last,
                record.time_s,
                record.max_abs_error_m(),
                record.mean_speed_mps(),
                status.late_total
            );
        }
    }
}

#[cfg(test)]
mod tests {
    //! The loop on a fake clock, an in-memory link and a scripted supervision: no process.

    use super::*;
    use crate::run::pacer::TickClock;
    use crate::run::pacer::fake::FakeTime;
    use crate::run_folder::recording::{FORMAT_VERSION, Header, MAGIC, Mode, read_recording};
    use messages::plant_to_launch::{EdgeState, RobotState};
    use messages::{MAX_EDGES, MAX_ROBOTS};
    use ipc::IpcError;
    use std::cell::RefCell;
    use std::collections::VecDeque;

    /// What the fake plant answers to one tick.
    #[derive(Debug, Clone, Copy)]
    enum Answer {
        Frame,
        /// A frame of another tick, then the right one.
        StaleThenFrame,
        Silent,
        Terminate,
        /// Not in when the next tick is due (none to take), then awaited.
        Late,
    }

    /// The plant's side in memory: records the ticks, answers from a script (then with frames).
    #[derive(Default)]
    struct FakeLink {
        sent: RefCell<Vec<Tick>>,
        script: RefCell<VecDeque<Answer>>,
        /// How often `on_idle` ran.
        idles: RefCell<u32>,
        /// What the loop did, in order: `send k`, `await k`, `take k` (and `pace k`, from
        /// [`LoggedClock`]).
        calls: std::rc::Rc<RefCell<Vec<String>>>,
    }

    /// A realtime fake clock that logs each pace into the link's calls and reports SIGTERM at
    /// tick `interrupt_at`.
    struct LoggedClock {
        clock: TickClock<FakeTime>,
        calls: std::rc::Rc<RefCell<Vec<String>>>,
        interrupt_at: Option<u64>,
    }

    impl Pacer for LoggedClock {
        fn pace(&mut self, k: u64) -> Result<Paced, IpcError> {
            self.calls.borrow_mut().push(format!("pace {k}"));
            if self.interrupt_at == Some(k) {
                return Ok(Paced::Interrupted);
            }
            self.clock.pace(k)
        }
        fn frame_limit(&self) -> Duration {
            self.clock.frame_limit()
        }
    }

    fn frame(tick: u64) -> Frame {
        let mut robots = [RobotState::default(); MAX_ROBOTS];
        robots[1].command = CommandSource::Held as u8;
        let mut edges = [EdgeState::default(); MAX_EDGES];
        edges[0] = EdgeState { i: 1, j: 2, distance_m: 1.0, error_m: 0.1 * tick as f64 };
        Frame {
            tick,
            time_s: 0.05 * tick as f64,
            robot_count: 3,
            edge_count: 1,
            robots,
            edges,
            tick_received_ns: 10 + tick,
            sent_ns: 20 + tick,
            sensing: [Default::default(); MAX_ROBOTS],
        }
    }

    impl TickLink for FakeLink {
        fn send_tick(&self, tick: Tick) -> Result<(), LaunchError> {
            self.calls.borrow_mut().push(format!("send {}", tick.tick));
            self.sent.borrow_mut().push(tick);
            Ok(())
        }

        fn frame_in(&self) -> Result<bool, LaunchError> {
            let mut script = self.script.borrow_mut();
            if matches!(script.front(), Some(Answer::Late)) {
                // Late: not in now; when awaited, a plain frame.
                script.pop_front();
                script.push_front(Answer::Frame);
                return Ok(false);
            }
            Ok(matches!(script.front(), None | Some(Answer::Frame)))
        }

        /// The frame when the script's next answer is a plain frame (taken from the script);
        /// otherwise none, the answer left for [`TickLink::await_frame`].
        fn take_frame(&self, k: u64) -> Result<Option<(Frame, u64)>, LaunchError> {
            self.calls.borrow_mut().push(format!("take {k}"));
            let mut script = self.script.borrow_mut();
            if matches!(script.front(), None | Some(Answer::Frame)) {
                script.pop_front();
                return Ok(Some((frame(k), 30 + k)));
            }
            Ok(None)
        }

        /// The frame unless the script's next answer is a silent plant (or SIGTERM).
        fn last_frame(&self, k: u64, _within: Duration) -> Result<Option<(Frame, u64)>, LaunchError> {
            self.calls.borrow_mut().push(format!("last {k}"));
            match self.script.borrow_mut().pop_front() {
                Some(Answer::Silent | Answer::Terminate) => Ok(None),
                _ => Ok(Some((frame(k), 30 + k))),
            }
        }

        fn await_frame(
            &self,
            k: u64,
            _limit: Duration,
            mut on_idle: impl FnMut() -> Result<bool, LaunchError>,
        ) -> Result<Awaited, LaunchError> {
            self.calls.borrow_mut().push(format!("await {k}"));
            let answer = self.script.borrow_mut().pop_front().unwrap_or(Answer::Frame);
            let frame = |f: Frame| Awaited::Frame { frame: f, received_ns: 30 + f.tick };
            match answer {
                Answer::Frame => Ok(frame(self::frame(k))),
                Answer::StaleThenFrame => {
                    *self.idles.borrow_mut() += 1;
                    on_idle()?;
                    Ok(frame(self::frame(k)))
                }
                Answer::Silent => {
                    *self.idles.borrow_mut() += 1;
                    on_idle()?;
                    Ok(Awaited::TimedOut)
                }
                Answer::Terminate => Ok(Awaited::Interrupted),
                Answer::Late => Ok(frame(self::frame(k))),
            }
        }
    }

    /// Logs what the loop asked of it; an event at tick 2; the plant "dies" at `plant_dies_at`.
    #[derive(Default)]
    struct FakeSupervision {
        log: Vec<String>,
        pending: Vec<Event>,
        plant_dies_at: Option<u64>,
    }

    impl Supervise for FakeSupervision {
        fn reap(&mut self, tick: u64, recorded: usize) -> Result<(), LaunchError> {
            self.log.push(format!("reap {tick} {recorded}"));
            if self.plant_dies_at == Some(tick) {
                return Err(LaunchError::PlantExited { tick, status: "signal 9 (SIGKILL)".into(), recorded });
            }
            Ok(())
        }
        fn on_tick(&mut self, tick: u64) -> Result<(), LaunchError> {
            self.log.push(format!("on_tick {tick}"));
            if tick == 2 {
                self.pending.push(Event::AgentKilled { robot: 2, pid: 42 });
            }
            Ok(())
        }
        fn take_events(&mut self) -> Vec<Event> {
            std::mem::take(&mut self.pending)
        }
    }

    fn header(s: &Scenario) -> Header {
        Header {
            magic: MAGIC.into(),
            format_version: FORMAT_VERSION,
            program: "launch".into(),
            program_version: "test".into(),
            scenario: s.clone(),
            mode: Mode::Realtime,
            duration_s: s.duration_s,
            domain: "test".into(),
            started_at: String::new(),
            log_time: crate::run_folder::recording::LogTime::Sim,
        }
    }

    /// Runs ticks 0..=last on a realtime fake clock; returns the end, the frames, the ticks sent.
    fn drive(
        last: u64,
        script: &[Answer],
        sup: FakeSupervision,
    ) -> (Result<End, LaunchError>, Vec<FrameRecord>, Vec<Tick>, FakeSupervision, u32) {
        let s = Scenario::default_scenario();
        let dir = tempfile::tempdir().unwrap();
        let writer = RecordWriter::create(&dir.path().join("run.bin"), &header(&s)).unwrap();
        let link = FakeLink { script: RefCell::new(script.iter().copied().collect()), ..FakeLink::default() };
        let clock = TickClock::new(Mode::Realtime, s.rate_hz, FakeTime::default());
        let mut d = Driver::new(clock, &link, sup, writer, &s, last, false);
        let end = d.run();
        let on_disk = read_recording(&dir.path().join("run.bin")).unwrap();
        assert_eq!(on_disk.frames.len(), d.recorded, "run.bin holds every frame the loop counted");
        let idles = *link.idles.borrow();
        let sent = link.sent.borrow().clone();
        (end, on_disk.frames, sent, d.sup, idles)
    }

    #[test]
    fn every_tick_is_paced_supervised_sent_awaited_and_recorded_in_order() {
        let (end, frames, sent, sup, _) = drive(4, &[], FakeSupervision::default());
        assert_eq!(end.unwrap(), End::Completed);
        assert_eq!(frames.iter().map(|f| f.tick).collect::<Vec<_>>(), [0, 1, 2, 3, 4]);
        // Ticks 0..=4, then the stop.
        assert_eq!(sent.iter().map(|t| t.tick).collect::<Vec<_>>(), [0, 1, 2, 3, 4, 5]);
        assert!(sent[4].stop == 0 && sent[5].stop == 1);
        // Realtime on absolute deadlines: 50 ms apart from t0, the deadline half a period later.
        let t0 = frames[0].timing.scheduled_ns;
        for (k, (f, t)) in frames.iter().zip(&sent).enumerate() {
            assert_eq!(f.timing.scheduled_ns, t0 + k as u64 * 50_000_000);
            assert_eq!(t.command_deadline_ns, f.timing.scheduled_ns + 25_000_000);
            assert_eq!(f.timing.tick_received_ns, 10 + k as u64);
            assert_eq!(f.timing.frame_received_ns, 30 + k as u64);
        }
        // Supervision comes before the tick is sent, with the frames recorded so far.
        assert_eq!(sup.log[..4], ["reap 0 0", "on_tick 0", "reap 1 1", "on_tick 1"]);
        // The event of tick 2 is in the frame of tick 2, and only there.
        let with_events: Vec<_> = frames.iter().filter(|f| !f.events.is_empty()).map(|f| f.tick).collect();
        assert_eq!(with_events, [2]);
        assert_eq!(frames[1].robots[1].command, CommandSource::Held);
        assert_eq!(frames[3].edges[0].error_m, 0.1 * 3.0);
    }

    #[test]
    fn with_the_exit_check_a_tick_reaps_only_when_a_child_may_have_exited() {
        let s = Scenario::default_scenario();
        let dir = tempfile::tempdir().unwrap();
        let writer = RecordWriter::create(&dir.path().join("run.bin"), &header(&s)).unwrap();
        // The plant "dies" before tick 3; only the check of tick 3 says that a child exited.
        let link = FakeLink { script: RefCell::new([Answer::Frame; 3].into_iter().collect()), ..FakeLink::default() };
        let clock = TickClock::new(Mode::Realtime, s.rate_hz, FakeTime::default());
        let sup = FakeSupervision { plant_dies_at: Some(3), ..FakeSupervision::default() };
        thread_local!(static LOOKS: std::cell::Cell<u32> = const { std::cell::Cell::new(0) });
        fn exited_before_tick_3() -> bool {
            LOOKS.with(|l| {
                l.set(l.get() + 1);
                l.get() == 4
            })
        }
        let mut d = Driver::new(clock, &link, sup, writer, &s, 10, false).with_exit_check(exited_before_tick_3);
        let end = d.run();
        assert!(matches!(end, Err(LaunchError::PlantExited { tick: 3, recorded: 3, .. })), "{end:?}");
        let reaps: Vec<_> = d.sup.log.iter().filter(|l| l.starts_with("reap")).cloned().collect();
        assert_eq!(reaps, ["reap 3 3"], "ticks 0-2 looked once each and did not reap");
        // Every tick's other supervision ran regardless.
        assert!(d.sup.log.starts_with(&["on_tick 0".into(), "on_tick 1".into(), "on_tick 2".into()]), "{:?}", d.sup.log);
    }

    #[test]
    fn a_silent_plant_ends_the_run_with_the_frames_before_it() {
        let script = [Answer::Frame, Answer::StaleThenFrame, Answer::Silent];
        let (end, frames, sent, sup, idles) = drive(10, &script, FakeSupervision::default());
        match end {
            Err(LaunchError::PlantSilent { tick: 2, recorded: 2, .. }) => {}
            other => panic!("{other:?}"),
        }
        assert_eq!(frames.len(), 2);
        // While waiting, the loop looked whether the plant was alive.
        assert_eq!(idles, 2);
        assert!(sup.log.contains(&"reap 2 2".to_string()));
        // The stop is sent however the run ended.
        assert!(sent.last().is_some_and(|t| t.stop == 1));
    }

    #[test]
    fn a_plant_that_dies_while_awaited_ends_the_run() {
        let script = [Answer::Frame, Answer::Silent];
        let sup = FakeSupervision { plant_dies_at: Some(1), ..FakeSupervision::default() };
        let (end, frames, _, _, _) = drive(10, &script, sup);
        // It died before tick 1's supervision: the reap at the start of the tick reports it.
        assert!(matches!(end, Err(LaunchError::PlantExited { tick: 1, recorded: 1, .. })), "{end:?}");
        assert_eq!(frames.len(), 1);
    }

    #[test]
    fn sigterm_while_awaiting_stops_the_run_as_interrupted_with_the_frame_of_the_tick_sent() {
        // Tick 2 was sent when SIGTERM came: its frame, when it comes, is the run's last record
        // (the bridges, which read the plant's frames themselves, publish it too).
        let script = [Answer::Frame, Answer::Frame, Answer::Terminate];
        let (end, frames, sent, _, _) = drive(10, &script, FakeSupervision::default());
        assert_eq!(end.unwrap(), End::Interrupted);
        assert_eq!(frames.iter().map(|f| f.tick).collect::<Vec<_>>(), [0, 1, 2]);
        assert_eq!(sent.iter().map(|t| t.tick).collect::<Vec<_>>(), [0, 1, 2, 11]);
        // A plant that never answers it: the run still ends, with the frames before.
        let script = [Answer::Frame, Answer::Frame, Answer::Terminate, Answer::Silent];
        let (end, frames, sent, _, _) = drive(10, &script, FakeSupervision::default());
        assert_eq!(end.unwrap(), End::Interrupted);
        assert_eq!(frames.len(), 2);
        assert_eq!(sent.iter().map(|t| t.tick).collect::<Vec<_>>(), [0, 1, 2, 11]);
    }

    /// Runs ticks 0..=`last` taking frames at the next tick, on a logged realtime fake clock that
    /// reports SIGTERM at `interrupt_at`; returns the end, the frames, the calls, the supervision.
    fn drive_deferred(
        last: u64,
        script: &[Answer],
        interrupt_at: Option<u64>,
    ) -> (Result<End, LaunchError>, Vec<FrameRecord>, Vec<String>, FakeSupervision) {
        let s = Scenario::default_scenario();
        let dir = tempfile::tempdir().unwrap();
        let writer = RecordWriter::create(&dir.path().join("run.bin"), &header(&s)).unwrap();
        let link = FakeLink { script: RefCell::new(script.iter().copied().collect()), ..FakeLink::default() };
        let clock = TickClock::new(Mode::Realtime, s.rate_hz, FakeTime::default());
        let clock = LoggedClock { clock, calls: link.calls.clone(), interrupt_at };
        let mut d = Driver::new(clock, &link, FakeSupervision::default(), writer, &s, last, false)
            .taking_frames_at_the_next_tick();
        let end = d.run();
        let on_disk = read_recording(&dir.path().join("run.bin")).unwrap();
        assert_eq!(on_disk.frames.len(), d.recorded, "run.bin holds every frame the loop counted");
        let calls = link.calls.borrow().clone();
        (end, on_disk.frames, calls, d.sup)
    }

    #[test]
    fn a_deferred_frame_is_taken_in_when_the_clock_wakes_for_the_next_tick_and_recorded_as_its_own() {
        let (end, frames, calls, sup) = drive_deferred(3, &[], None);
        assert_eq!(end.unwrap(), End::Completed);
        // No wait for a frame between a tick's send and the next pace; the frame that came is
        // copied after the next tick is sent; the last tick's frame is awaited at once; then the
        // stop.
        let expected = [
            "pace 0", "send 0", "pace 1", "send 1", "take 0", "pace 2", "send 2", "take 1", "pace 3", "send 3",
            "take 2", "await 3", "send 4",
        ];
        assert_eq!(calls, expected);
        assert_eq!(frames.iter().map(|f| f.tick).collect::<Vec<_>>(), [0, 1, 2, 3]);
        // Each record holds its own tick's timing and its own supervision's events: the kill at
        // tick 2 is in frame 2, though frame 1 was recorded after tick 2's supervision.
        let t0 = frames[0].timing.scheduled_ns;
        for (k, f) in frames.iter().enumerate() {
            assert_eq!(f.timing.scheduled_ns, t0 + k as u64 * 50_000_000);
            assert_eq!(f.timing.frame_received_ns, 30 + k as u64);
        }
        let with_events: Vec<_> = frames.iter().filter(|f| !f.events.is_empty()).map(|f| f.tick).collect();
        assert_eq!(with_events, [2]);
        // Supervision counts the frame taken in before it as recorded.
        assert_eq!(sup.log[..4], ["reap 0 0", "on_tick 0", "reap 1 1", "on_tick 1"]);
    }

    #[test]
    fn sigterm_at_the_next_tick_still_records_the_frame_in_flight() {
        let (end, frames, calls, _) = drive_deferred(10, &[], Some(3));
        assert_eq!(end.unwrap(), End::Interrupted);
        // Frames 0 and 1 were taken in at ticks 1 and 2; frame 2, in flight when SIGTERM came,
        // is taken in (waited for a little, if it had not come yet) before the stop is sent.
        assert_eq!(frames.iter().map(|f| f.tick).collect::<Vec<_>>(), [0, 1, 2]);
        assert!(calls.ends_with(&["pace 3".into(), "last 2".into(), "send 11".into()]), "{calls:?}");
    }

    #[test]
    fn a_silent_plant_found_at_the_next_tick_ends_the_run_with_the_frames_before_it() {
        let script = [Answer::Frame, Answer::Silent];
        let (end, frames, calls, _) = drive_deferred(10, &script, None);
        assert!(matches!(end, Err(LaunchError::PlantSilent { tick: 1, recorded: 1, .. })), "{end:?}");
        assert_eq!(frames.iter().map(|f| f.tick).collect::<Vec<_>>(), [0]);
        // Tick 2 was never sent: the frame of tick 1 is awaited before it.
        assert!(!calls.contains(&"send 2".to_string()), "{calls:?}");
    }

    #[test]
    fn a_frame_not_in_when_the_next_tick_is_due_is_awaited_and_that_tick_paced_again() {
        let script = [Answer::Frame, Answer::Late];
        let (end, frames, calls, _) = drive_deferred(3, &script, None);
        assert_eq!(end.unwrap(), End::Completed);
        assert_eq!(frames.iter().map(|f| f.tick).collect::<Vec<_>>(), [0, 1, 2, 3]);
        // Tick 2 starts once frame 1 is in: paced again then (its agents' window from then).
        let i = calls.iter().position(|c| c == "await 1").unwrap();
        assert_eq!(calls[i - 1..i + 3], ["pace 2", "await 1", "pace 2", "send 2"], "{calls:?}");
    }
}
