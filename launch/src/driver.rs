//! The launcher's tick loop as its steps: pace, supervise, send the tick, await the frame, record,
//! report the status. Generic over the clock, the link to the plant and the supervision, so that
//! it runs in tests on a fake clock and an in-memory link.

use crate::clock::{Pacer, Paced, TickStart};
use crate::error::LaunchError;
use crate::link::{Awaited, TickLink};
use crate::record::{Event, FrameRecord, RecordWriter, TickTiming};
use shared::messages::launch_to_plant::Tick;
use shared::messages::plant_to_launch::{CommandSource, Frame};
use shared::scenario::Scenario;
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
    /// Every frame recorded so far.
    pub frames: Vec<FrameRecord>,
    scenario: &'a Scenario,
    last: u64,
    /// `None` when quiet.
    status: Option<Status>,
}

impl<'a, P: Pacer, L: TickLink, S: Supervise> Driver<'a, P, L, S> {
    /// A loop over ticks 0..=`last` of `scenario`; `status` prints the live status line.
    pub fn new(clock: P, link: &'a L, sup: S, writer: RecordWriter, scenario: &'a Scenario, last: u64, status: bool) -> Self {
        let status = status.then(|| Status { next: Instant::now() + Duration::from_secs(1), late_total: 0 });
        Self { clock, link, sup, writer, frames: Vec::new(), scenario, last, status }
    }

    /// Runs every tick, then tells the plant (and through it the agents) that the run is over,
    /// however it ended.
    pub fn run(&mut self) -> Result<End, LaunchError> {
        let end = self.ticks();
        let stop = self.last + 1;
        let _ = self.link.send_tick(Tick::stop(stop, self.scenario.tick_time_s(stop)));
        end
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
        self.supervise(k)?;
        let tick = self.send_tick(k, start)?;
        let Some((frame, received_ns)) = self.await_frame(k)? else { return Ok(End::Interrupted) };
        let timing = TickTiming {
            scheduled_ns: start.scheduled_ns,
            tick_sent_ns: tick.sent_ns,
            tick_received_ns: frame.tick_received_ns,
            frame_sent_ns: frame.sent_ns,
            frame_received_ns: received_ns,
        };
        let record = self.record(&frame, timing)?;
        self.report_status(k, &record);
        self.frames.push(record);
        Ok(End::Completed)
    }

    fn supervise(&mut self, k: u64) -> Result<(), LaunchError> {
        self.sup.reap(k, self.frames.len())?;
        self.sup.on_tick(k)
    }

    fn send_tick(&mut self, k: u64, start: TickStart) -> Result<Tick, LaunchError> {
        let tick = Tick::new(k, self.scenario.tick_time_s(k), start.deadline_ns);
        self.link.send_tick(tick)?;
        Ok(tick)
    }

    /// The frame of tick `k` and when it came; `None` on SIGINT/SIGTERM. While none comes, looks
    /// whether the plant is still alive.
    fn await_frame(&mut self, k: u64) -> Result<Option<(Frame, u64)>, LaunchError> {
        let limit = self.clock.frame_limit();
        let recorded = self.frames.len();
        let sup = &mut self.sup;
        match self.link.await_frame(k, limit, || sup.reap(k, recorded))? {
            Awaited::Frame { frame, received_ns } => Ok(Some((frame, received_ns))),
            Awaited::Interrupted => Ok(None),
            Awaited::TimedOut => Err(LaunchError::PlantSilent { tick: k, waited: limit, recorded }),
        }
    }

    fn record(&mut self, frame: &Frame, timing: TickTiming) -> Result<FrameRecord, LaunchError> {
        let record = FrameRecord::from_frame(frame, timing, self.sup.take_events());
        self.writer.append(&record)?;
        Ok(record)
    }

    fn report_status(&mut self, k: u64, record: &FrameRecord) {
        let Some(status) = &mut self.status else { return };
        status.late_total += record.robots.iter().filter(|r| r.command != CommandSource::Fresh).count() as u64;
        if k == 0 || Instant::now() >= status.next || k == self.last {
            status.next += Duration::from_secs(1);
            println!(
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
