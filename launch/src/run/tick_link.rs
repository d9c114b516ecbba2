//! The launcher's end of the cycle over iceoryx2: send a tick, wait for the plant's frame of that
//! tick. The one wait-for-frame of the run and the benchmark.

use crate::error::LaunchError;
use ipc::monotonic_ns;
use ipc::{IpcError, Receiver, Sender, Wake};
use messages::launch_to_plant::Tick;
use messages::plant_to_launch::Frame;
use std::time::{Duration, Instant};

/// How long the tick in flight when SIGINT/SIGTERM ended the run is waited for: its frame is
/// recorded if it comes by then. A realtime plant answers by the tick's deadline, half a period
/// after its start, within a few ms on a quiet machine.
pub const IN_FLIGHT_LIMIT: Duration = Duration::from_millis(250);

/// The longest single wait on the waitset while a frame is awaited: between slices the caller's
/// `on_idle` runs (the run looks whether the plant is still alive).
pub const IDLE_SLICE: Duration = Duration::from_millis(100);

/// What waiting for a frame ended with.
// The frame stays by value: boxing it would allocate on every tick of the hot loop, and the
// value is moved once, straight into the recording.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Awaited {
    /// The frame of the tick, and when it was taken in (CLOCK_MONOTONIC ns).
    Frame { frame: Frame, received_ns: u64 },
    /// No frame of the tick within the limit.
    TimedOut,
    /// SIGINT or SIGTERM.
    Interrupted,
}

/// The launcher's side of the cycle: one tick out, one frame back.
pub trait TickLink {
    /// Sends `tick` to the plant.
    fn send_tick(&self, tick: Tick) -> Result<(), LaunchError>;
    /// Waits up to `limit` for the frame of tick `k`; frames of other ticks are dropped.
    /// `on_idle` runs after every [`IDLE_SLICE`] that passed without the frame and says whether
    /// the plant is paused: a slice in which it was does not count against `limit` (a paused
    /// plant is waited for however long the pause; one that is running but silent for `limit`
    /// is not). Nor does time the launcher itself spent paused.
    fn await_frame(
        &self,
        k: u64,
        limit: Duration,
        on_idle: impl FnMut() -> Result<bool, LaunchError>,
    ) -> Result<Awaited, LaunchError>;
    /// Whether a frame is in, without taking it (deferred frames: looked at before the next tick
    /// is sent, the frame copied after).
    fn frame_in(&self) -> Result<bool, LaunchError>;
    /// The frame of tick `k` and when it was taken in, if it is in, without waiting (also
    /// when termination was requested); frames of other ticks are dropped.
    fn take_frame(&self, k: u64) -> Result<Option<(Frame, u64)>, LaunchError>;
    /// The frame of tick `k` if it is in or comes within `within`, also after termination was
    /// requested: the tick in flight when a signal ended the run was sent, so the plant answers
    /// it, and its frame belongs in the recording (the bridges publish it too).
    fn last_frame(&self, k: u64, within: Duration) -> Result<Option<(Frame, u64)>, LaunchError>;
}

/// [`TickLink`] over iceoryx2: the tick sender and the frame receiver, waited on with its own
/// listener (one source: no WaitSet).
pub struct IoxTickLink {
    ticks: Sender<Tick>,
    frames: Receiver<Frame>,
}

impl IoxTickLink {
    /// Takes the tick sender and the frame receiver.
    pub fn new(ticks: Sender<Tick>, frames: Receiver<Frame>) -> Result<Self, IpcError> {
        ipc::catch_termination();
        Ok(Self { ticks, frames })
    }

    /// The frame of tick `k` if one is in; drops those of earlier ticks and leaves the ones after
    /// it buffered (a deferred frame is taken after the next tick is sent, whose frame may follow).
    fn take(&self, k: u64) -> Result<Option<(Frame, u64)>, IpcError> {
        let mut got = None;
        // Each frame looked at where it lies: only the one kept is copied (13.5 KB).
        self.frames.receive_until(|f| {
            if f.tick == k {
                got = Some((*f, monotonic_ns()));
            }
            f.tick >= k
        })?;
        Ok(got)
    }
}

impl TickLink for IoxTickLink {
    fn send_tick(&self, tick: Tick) -> Result<(), LaunchError> {
        Ok(self.ticks.send(tick)?)
    }

    fn await_frame(
        &self,
        k: u64,
        limit: Duration,
        mut on_idle: impl FnMut() -> Result<bool, LaunchError>,
    ) -> Result<Awaited, LaunchError> {
        let mut counted = Duration::ZERO;
        // Read first: the frame may be in with its notification already taken in (by
        // `take_frame`, which took a later frame's notification with its own).
        if let Some((frame, received_ns)) = self.take(k)? {
            return Ok(Awaited::Frame { frame, received_ns });
        }
        loop {
            if counted >= limit {
                return Ok(Awaited::TimedOut);
            }
            let slice = (limit - counted).min(IDLE_SLICE);
            let from = Instant::now();
            if ipc::wait_on(self.frames.listener(), slice)? == Wake::Terminate {
                return Ok(Awaited::Interrupted);
            }
            if let Some((frame, received_ns)) = self.take(k)? {
                return Ok(Awaited::Frame { frame, received_ns });
            }
            let took = from.elapsed();
            if took < slice {
                counted += took; // woken early (another tick's frame, a signal)
            } else if !on_idle()? {
                counted += slice_counted(took, slice);
            }
        }
    }

    fn frame_in(&self) -> Result<bool, LaunchError> {
        Ok(self.frames.has_samples()?)
    }

    fn take_frame(&self, k: u64) -> Result<Option<(Frame, u64)>, LaunchError> {
        // The notifications pending are taken in too (a socket event's datagram would queue up
        // otherwise); whether termination was requested is the caller's to look at.
        ipc::wait_on(self.frames.listener(), Duration::ZERO)?;
        Ok(self.take(k)?)
    }

    fn last_frame(&self, k: u64, within: Duration) -> Result<Option<(Frame, u64)>, LaunchError> {
        let until = Instant::now() + within;
        loop {
            if let Some(got) = self.take_frame(k)? {
                return Ok(Some(got));
            }
            let left = until.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            // Termination was requested: the wait still blocks until a notification or `left`
            // (only the signal's own arrival cut a wait short), and says so; that is known.
            ipc::wait_on(self.frames.listener(), left)?;
        }
    }
}

/// How much of a wait that took `took` for a `slice` counts against the frame limit: at most
/// twice the slice. A longer wait means that the launcher itself was paused or starved, which says
/// nothing about the plant.
fn slice_counted(took: Duration, slice: Duration) -> Duration {
    took.min(2 * slice)
}
