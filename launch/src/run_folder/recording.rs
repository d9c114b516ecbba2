//! The recording, `run.bin`: a bincode header (scenario, program version, mode) then one frame per
//! tick, each appended and flushed as the run goes, so that a killed launcher leaves a readable
//! prefix.

use crate::run_folder::codec;
use messages::plant_to_agent::{Neighbour, Sensing};
use messages::plant_to_launch::{CommandSource, Frame};
use messages::{MAX_NEIGHBOURS, Pose, WheelSpeeds};
use scenario::Scenario;
use serde::{Deserialize, Serialize};
use std::fs::File;
use std::io::{BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Written first in every recording, so that a reader can tell what it is reading.
pub const MAGIC: &str = "formation-run";
/// Bumped whenever the layout of [`Header`] or [`FrameRecord`] changes.
pub const FORMAT_VERSION: u32 = 7; // 2: plant models (wheels, torques); 3: hang_timeout_s, Event::AgentHung; 4: Header::log_time; 5: sensing samples and commands as sent; 6: `[sensing] model` and `[sensing.range_bearing]`; 7: `[plant] program`, `step_timeout_s` (the external model)

/// A header for tests: the default scenario, lockstep, domain `test`.
#[cfg(test)]
pub(crate) fn test_header() -> Header {
    let scenario = scenario::Scenario::default_scenario();
    Header {
        magic: MAGIC.into(),
        format_version: FORMAT_VERSION,
        program: "launch".into(),
        program_version: "test".into(),
        duration_s: scenario.duration_s,
        scenario,
        mode: Mode::Lockstep,
        domain: "test".into(),
        started_at: String::new(),
        log_time: LogTime::Sim,
    }
}

/// t_k = k · dt in nanoseconds from 0: the log time of every message of tick k in simulation time
/// (with `--log-time wall` tick 0's wall-clock time is added, see [`LogTime::origin_for`]).
pub fn log_time_ns(tick: u64, rate_hz: f64) -> u64 {
    (tick as f64 * 1e9 / rate_hz).round() as u64
}

/// What the log times of `run.mcap` and of the live view count from (`--log-time`): tick k is
/// logged at origin + k·dt.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum LogTime {
    /// Simulation time: the origin is 0 (`--log-time sim`, the default).
    #[default]
    Sim,
    /// Wall-clock time (`--log-time wall`), so that the app's timeline shows the date and time of
    /// the run: the header holds the wall clock (ns since the Unix epoch) and CLOCK_MONOTONIC
    /// read at one instant, and tick 0 is logged at the wall-clock time it was sent
    /// ([`LogTime::origin_for`]), not when the header was written (the processes start between).
    Wall { wall_ns: u64, monotonic_ns: u64 },
}

impl LogTime {
    /// The log time of tick 0, ns, for a recording whose first frame is `first` at `rate_hz`.
    pub fn origin_for(self, first: &FrameRecord, rate_hz: f64) -> u64 {
        match self {
            LogTime::Sim => 0,
            LogTime::Wall { wall_ns, monotonic_ns } => {
                let sent = wall_ns.saturating_add(first.timing.tick_sent_ns.saturating_sub(monotonic_ns));
                sent.saturating_sub(log_time_ns(first.tick, rate_hz))
            }
        }
    }

    /// `sim` or `wall`, as the command line says it.
    pub fn as_str(self) -> &'static str {
        match self {
            LogTime::Sim => "sim",
            LogTime::Wall { .. } => "wall",
        }
    }
}

/// How the launcher paced the ticks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// One tick every dt of wall time, on absolute deadlines.
    Realtime,
    /// The next tick as soon as the frame of the last one is in.
    Lockstep,
}

impl Mode {
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Realtime => "realtime",
            Mode::Lockstep => "lockstep",
        }
    }
}

/// The head of a recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub magic: String,
    pub format_version: u32,
    /// `launch` and its version.
    pub program: String,
    pub program_version: String,
    /// The scenario as run (after command-line overrides).
    pub scenario: Scenario,
    pub mode: Mode,
    /// Simulated time of the run, s; ticks 0..=duration·rate.
    pub duration_s: f64,
    pub domain: String,
    /// Wall-clock start, RFC 3339.
    pub started_at: String,
    /// What the Foxglove log times count from (`--log-time`).
    pub log_time: LogTime,
}

/// Robot i at tick k.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotRecord {
    /// q_i(t_k), world frame.
    pub pose: Pose,
    /// Wheel speeds applied over [t_k, t_k + dt), m/s (the command).
    pub applied: WheelSpeeds,
    /// The wheels' actual rim speeds at t_k, m/s (kinematic plant: `applied`).
    pub wheels: WheelSpeeds,
    /// The motors' torques at t_k, [left, right], N·m (kinematic plant: 0).
    pub torque_nm: [f64; 2],
    /// Where `applied` came from: fresh, held, stopped or rejected (stored as its `u8`).
    #[serde(with = "command_source")]
    pub command: CommandSource,
    /// Plant → agent and agent → plant latency of this tick's samples, ns (0 when not fresh).
    pub sensing_latency_ns: u64,
    pub command_latency_ns: u64,
    /// The command as the agent sent it, before the motors' saturation: for a fresh command, and
    /// for a rejected one (its refused values); `None` when none came in time.
    pub commanded: Option<WheelSpeeds>,
    /// The sample the robot's agent was sent for this tick, as the sensor delivered it.
    pub sensing: SensingRecord,
}

/// A sensing sample as delivered (`plant_to_agent::Sensing` without the tick, the time and the
/// clock stamps, which the frame holds): what `launch replay` feeds a controller again.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SensingRecord {
    pub pose: Pose,
    pub heading_rad: f64,
    /// `Sensing::frame`: 0 world, 1 the robot's own.
    pub frame: u8,
    /// The neighbours the sensor saw (a dropped one is missing).
    pub neighbours: Vec<NeighbourRecord>,
}

/// One neighbour in a [`SensingRecord`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NeighbourRecord {
    pub id: u32,
    pub displacement_m: [f64; 2],
    pub desired_distance_m: f64,
}

impl SensingRecord {
    pub fn of(s: &Sensing) -> Self {
        Self {
            pose: s.pose,
            heading_rad: s.heading_rad,
            frame: s.frame,
            neighbours: s
                .neighbours()
                .iter()
                .map(|n| NeighbourRecord {
                    id: n.id,
                    displacement_m: n.displacement_m,
                    desired_distance_m: n.desired_distance_m,
                })
                .collect(),
        }
    }

    /// The sample again, for robot `robot_id` at `tick` and `time_s` (at most
    /// [`MAX_NEIGHBOURS`] neighbours: the reader refuses more).
    pub fn sample(&self, robot_id: u32, tick: u64, time_s: f64) -> Sensing {
        let mut s = Sensing {
            tick,
            time_s,
            robot_id,
            pose: self.pose,
            heading_rad: self.heading_rad,
            frame: self.frame,
            ..Sensing::default()
        };
        for (slot, n) in s.neighbours.iter_mut().zip(&self.neighbours) {
            *slot = Neighbour {
                id: n.id,
                _reserved: 0,
                displacement_m: n.displacement_m,
                desired_distance_m: n.desired_distance_m,
            };
        }
        s.neighbour_count = self.neighbours.len().min(MAX_NEIGHBOURS) as u32;
        s
    }
}

impl RobotRecord {
    pub fn source(&self) -> CommandSource {
        self.command
    }
}

/// [`CommandSource`] in `run.bin`: its `u8` (0 fresh, 1 held, 2 stopped, 3 rejected), as in the frame on the
/// wire, so that the format is the one of version 1.
mod command_source {
    use messages::plant_to_launch::CommandSource;
    use serde::{Deserialize, Deserializer, Serializer, de::Error as _};

    pub fn serialize<S: Serializer>(c: &CommandSource, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_u8(*c as u8)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<CommandSource, D::Error> {
        let v = u8::deserialize(d)?;
        CommandSource::from_u8(v).ok_or_else(|| D::Error::custom(format!("command source {v} is not 0 to 3")))
    }
}

/// The plant's `u8` command source as its enum; a value the plant never sends reads as stopped
/// (the wheels the plant reported are what was applied either way).
fn source_of(command: u8) -> CommandSource {
    CommandSource::from_u8(command).unwrap_or(CommandSource::Stopped)
}

/// Edge (i, j) at tick k, on the control points.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EdgeRecord {
    pub i: u32,
    pub j: u32,
    /// ‖p_i − p_j‖, m.
    pub distance_m: f64,
    /// e_ij = ‖p_i − p_j‖ − d*_ij, m.
    pub error_m: f64,
}

/// Wall-clock facts of tick k (CLOCK_MONOTONIC ns); not part of the trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TickTiming {
    /// When the tick should have started (realtime), or did (lockstep).
    pub scheduled_ns: u64,
    /// When the launcher sent the tick.
    pub tick_sent_ns: u64,
    /// When the plant received it.
    pub tick_received_ns: u64,
    /// When the plant sent the frame.
    pub frame_sent_ns: u64,
    /// When the launcher took the frame in: in realtime, when the clock woke it for the next tick
    /// (or when the frame came, if later); in lockstep, when it came. Whether a frame was in time
    /// is `frame_sent_ns` against the next tick.
    pub frame_received_ns: u64,
}

/// What the launcher's supervision did; recorded in the frame of the first tick after it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum Event {
    /// Agent `robot` exited; `status` is "exit code N" or "signal N (NAME)".
    AgentExited { robot: u32, status: String, clean: bool },
    /// The launcher started agent `robot` again (`attempt` counts from 1).
    AgentRestarted { robot: u32, attempt: u32, pid: u32 },
    /// `--kill` fault injection: the launcher sent SIGKILL to agent `robot`.
    AgentKilled { robot: u32, pid: u32 },
    /// Agent `robot` exited again after `restarts` restarts, the most the policy allows.
    RestartsExhausted { robot: u32, restarts: u32 },
    /// Agent `robot` (pid `pid`) was alive but its robot got no command for `silent_ms` ms (at
    /// least `hang_timeout_s`): the launcher killed it with SIGKILL (see `supervise`).
    AgentHung { robot: u32, pid: u32, silent_ms: u64 },
    /// Agent `robot` (pid `pid`) answered, but the plant refused its last `refused` commands in a
    /// row (not finite, or another robot's id), as many as `hang_timeout_s` holds ticks: the
    /// launcher killed it with SIGKILL, as a hung one, and the restart policy goes on.
    AgentRefused { robot: u32, pid: u32, refused: u64 },
}

impl std::fmt::Display for Event {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Event::AgentExited { robot, status, .. } => {
                write!(f, "agent {robot} exited ({status})")
            }
            Event::AgentRestarted { robot, attempt, pid } => {
                write!(f, "agent {robot} restarted (restart {attempt}, pid {pid})")
            }
            Event::AgentKilled { robot, pid } => {
                write!(f, "agent {robot} killed with SIGKILL (--kill, pid {pid})")
            }
            Event::RestartsExhausted { robot, restarts } => {
                write!(f, "agent {robot} not restarted: it already was {restarts} times (max_restarts)")
            }
            Event::AgentRefused { robot, pid, refused } => {
                write!(f, "agent {robot} (pid {pid}): its last {refused} commands were refused: killed as faulty")
            }
            Event::AgentHung { robot, pid, silent_ms } => {
                write!(
                    f,
                    "agent {robot} (pid {pid}) answered nothing for {:.1} s: killed as hung",
                    *silent_ms as f64 / 1e3
                )
            }
        }
    }
}

/// One tick of the recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameRecord {
    pub tick: u64,
    pub time_s: f64,
    /// Robot i at index i − 1.
    pub robots: Vec<RobotRecord>,
    /// In scenario order.
    pub edges: Vec<EdgeRecord>,
    pub timing: TickTiming,
    /// Supervision events since the previous frame.
    pub events: Vec<Event>,
    /// The lines the processes wrote since the previous frame (the first frame: since they
    /// started), as far as each process's cap allows ([`crate::supervision::output`]).
    pub logs: Vec<LogRecord>,
}

/// One line a process of the run wrote to its standard output or error.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct LogRecord {
    /// `plant`, `agent 2`, `bridge`.
    pub process: String,
    pub level: LogLevel,
    /// The line, without its end and without the process's own `agent 2: ` prefix.
    pub text: String,
}

/// A line's level: from a `debug:`, `info:`, `warning:` or `error:` at its start (after the
/// process's own prefix), else info for standard output and warning for standard error.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum LogLevel {
    Debug,
    Info,
    Warning,
    Error,
}

impl FrameRecord {
    /// The first field that holds NaN or ±inf, named as in `poses.csv`/`errors.csv` (with the
    /// robot or edge), or `None` when every value is finite.
    pub fn non_finite_field(&self) -> Option<String> {
        if !self.time_s.is_finite() {
            return Some("time_s".into());
        }
        for (i, r) in self.robots.iter().enumerate() {
            let values = [
                ("x", r.pose.x_m),
                ("y", r.pose.y_m),
                ("theta", r.pose.theta_rad),
                ("v_left", r.applied.left_mps),
                ("v_right", r.applied.right_mps),
                ("wheel_left", r.wheels.left_mps),
                ("wheel_right", r.wheels.right_mps),
                ("torque_left", r.torque_nm[0]),
                ("torque_right", r.torque_nm[1]),
            ];
            if let Some((name, _)) = values.iter().find(|(_, v)| !v.is_finite()) {
                return Some(format!("robot {} {name}", i + 1));
            }
            // A refused command may be what made it refused; a fresh one is finite.
            if let (Some(c), CommandSource::Fresh) = (r.commanded, r.command)
                && !(c.left_mps.is_finite() && c.right_mps.is_finite())
            {
                return Some(format!("robot {} commanded", i + 1));
            }
            let s = &r.sensing;
            let sensed = [s.pose.x_m, s.pose.y_m, s.pose.theta_rad, s.heading_rad];
            let neighbours =
                s.neighbours.iter().flat_map(|n| [n.displacement_m[0], n.displacement_m[1], n.desired_distance_m]);
            if !sensed.into_iter().chain(neighbours).all(f64::is_finite) {
                return Some(format!("robot {} sensing", i + 1));
            }
        }
        for e in &self.edges {
            for (name, v) in [("distance", e.distance_m), ("error", e.error_m)] {
                if !v.is_finite() {
                    return Some(format!("edge {}-{} {name}", e.i, e.j));
                }
            }
        }
        None
    }

    pub fn from_frame(frame: &Frame, timing: TickTiming, events: Vec<Event>, logs: Vec<LogRecord>) -> Self {
        Self {
            tick: frame.tick,
            time_s: frame.time_s,
            robots: frame
                .robots()
                .iter()
                .enumerate()
                .map(|(i, r)| RobotRecord {
                    pose: r.pose,
                    applied: r.applied,
                    wheels: r.wheels,
                    torque_nm: r.torque_nm,
                    command: source_of(r.command),
                    sensing_latency_ns: r.sensing_latency_ns,
                    command_latency_ns: r.command_latency_ns,
                    commanded: matches!(source_of(r.command), CommandSource::Fresh | CommandSource::Rejected)
                        .then_some(r.commanded),
                    sensing: SensingRecord::of(&frame.sensing[i]),
                })
                .collect(),
            edges: frame
                .edges()
                .iter()
                .map(|e| EdgeRecord { i: e.i, j: e.j, distance_m: e.distance_m, error_m: e.error_m })
                .collect(),
            timing,
            events,
            logs,
        }
    }

    /// The largest |e_ij|, m.
    pub fn max_abs_error_m(&self) -> f64 {
        self.edges.iter().map(|e| e.error_m.abs()).fold(0.0, f64::max)
    }

    /// The mean forward speed (v_L + v_R)/2 over the robots, m/s.
    pub fn mean_speed_mps(&self) -> f64 {
        if self.robots.is_empty() {
            return 0.0;
        }
        self.robots.iter().map(|r| r.applied.forward_mps()).sum::<f64>() / self.robots.len() as f64
    }
}

/// Why a recording could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("cannot {what} {}: {}", path.display(), crate::run_folder::atomic::words(source))]
    Io {
        what: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot write {}: {}", path.display(), crate::run_folder::atomic::encode_words(source))]
    Encode {
        path: PathBuf,
        #[source]
        source: bincode::error::EncodeError,
    },
    #[error("{} is not a readable recording ({part}): {}", path.display(), codec::decode_words(source))]
    Decode {
        path: PathBuf,
        /// `header` or `frame N`.
        part: String,
        #[source]
        source: bincode::error::DecodeError,
    },
    #[error("{} is not a readable recording: tick {tick} holds a value that is not finite ({field})", path.display())]
    NonFinite { path: PathBuf, tick: u64, field: String },
    #[error("{} is not a readable recording: tick {tick} gives robot {robot} {count} sensed neighbours, at most {MAX_NEIGHBOURS} are possible", path.display())]
    TooManyNeighbours { path: PathBuf, tick: u64, robot: u32, count: usize },
    #[error("{} is not a recording: it starts with `{found}`, not `{MAGIC}`", path.display())]
    NotARecording { path: PathBuf, found: String },
    #[error("{}: format version {found}, this program reads version {FORMAT_VERSION}", path.display())]
    Version { path: PathBuf, found: u32 },
    #[error("{} is not a readable recording: the scenario in its header is not valid: {source}", path.display())]
    BadScenario {
        path: PathBuf,
        #[source]
        source: scenario::ScenarioError,
    },
}

/// How long a recorded frame may wait in the writer's buffer before it is written to `run.bin`:
/// a quarter of a second (five ticks at 20 Hz). Writing each frame on its own was one `write`, and
/// ext4's update of the file's times, per tick on the tick's path (about 22 µs of the launcher's
/// 110, issue 30); a lockstep run wrote 40,001 times where it now writes a few dozen. A reader of
/// a live run (a test waiting for N ticks) sees each frame at most this late, and a launcher
/// killed with SIGKILL loses at most this much of the end (docs/run-folder.md). Every other end
/// of a run flushes the rest ([`RecordWriter::flush`]).
pub const FLUSH_EVERY: Duration = Duration::from_millis(250);

/// The writer's buffer: many frames (one is about 700 bytes with three robots, 10 KiB with 16).
const BUFFER_BYTES: usize = 64 << 10;

/// Appends frames to `run.bin`. The file is a readable prefix at any time: the frames written so
/// far, and at most one cut off (a reader keeps the ones before it). Frames reach the file at
/// least every [`FLUSH_EVERY`], and when the buffer is full.
pub struct RecordWriter {
    path: PathBuf,
    out: BufWriter<File>,
    /// When the buffer was last written out.
    flushed: Instant,
}

impl RecordWriter {
    /// Creates `path` new (never through a link; whatever was there is replaced) and writes
    /// `header`, at once.
    pub fn create(path: &Path, header: &Header) -> Result<Self, RecordError> {
        let io = |source| RecordError::Io { what: "create", path: path.to_path_buf(), source };
        let file = crate::run_folder::atomic::create_new_file(path).map_err(io)?;
        let out = BufWriter::with_capacity(BUFFER_BYTES, file);
        let mut w = Self { path: path.to_path_buf(), out, flushed: Instant::now() };
        w.encode(header)?;
        w.flush()?;
        Ok(w)
    }

    fn encode<T: Serialize>(&mut self, value: &T) -> Result<(), RecordError> {
        codec::write_serde(value, &mut self.out)
            .map(drop)
            .map_err(|source| RecordError::Encode { path: self.path.clone(), source })
    }

    /// Appends `frame`; writes the buffer out when [`FLUSH_EVERY`] has passed since the last time.
    pub fn append(&mut self, frame: &FrameRecord) -> Result<(), RecordError> {
        self.encode(frame)?;
        if self.flushed.elapsed() >= FLUSH_EVERY {
            self.flush()?;
        }
        Ok(())
    }

    /// Writes out every frame appended so far.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        self.out.flush().map_err(|source| RecordError::Io { what: "write", path: self.path.clone(), source })?;
        self.flushed = Instant::now();
        Ok(())
    }
}

/// A recording read back.
#[derive(Debug, Clone)]
pub struct Recording {
    pub header: Header,
    pub frames: Vec<FrameRecord>,
    /// True when the file ended inside a frame (a killed launcher): the frames before it are kept.
    pub truncated: bool,
}

/// The end of the file inside a value: a recording cut off there.
fn is_cut_off(e: &bincode::error::DecodeError) -> bool {
    match e {
        bincode::error::DecodeError::UnexpectedEnd { .. } => true,
        bincode::error::DecodeError::Io { inner, .. } => inner.kind() == std::io::ErrorKind::UnexpectedEof,
        _ => false,
    }
}

/// Reads `run.bin` one frame at a time: the header on opening, then [`RecordReader::next_frame`]
/// until `None`, so that a recording of any length is read in constant memory.
pub struct RecordReader {
    path: PathBuf,
    reader: CountingReader<BufReader<File>>,
    len: u64,
    header: Header,
    frames: u64,
    truncated: bool,
}

impl RecordReader {
    /// Opens `path` and reads its header.
    pub fn open(path: &Path) -> Result<Self, RecordError> {
        let io = |source| RecordError::Io { what: "read", path: path.to_path_buf(), source };
        let file = crate::run_folder::atomic::open_no_follow(path).map_err(io)?;
        let len = file.metadata().map_err(io)?.len();
        let mut reader = CountingReader { inner: BufReader::new(file), read: 0 };
        let header: Header = codec::read_serde(&mut reader).map_err(|source| RecordError::Decode {
            path: path.to_path_buf(),
            part: "header".into(),
            source,
        })?;
        if header.magic != MAGIC {
            return Err(RecordError::NotARecording { path: path.to_path_buf(), found: header.magic });
        }
        if header.format_version != FORMAT_VERSION {
            return Err(RecordError::Version { path: path.to_path_buf(), found: header.format_version });
        }
        // What the report computes and draws assumes a valid scenario (robots, rate, edges).
        header.scenario.validate().map_err(|source| RecordError::BadScenario { path: path.to_path_buf(), source })?;
        Ok(Self { path: path.to_path_buf(), reader, len, header, frames: 0, truncated: false })
    }

    pub fn header(&self) -> &Header {
        &self.header
    }

    /// The next frame; `None` at the end of the file or where it ends inside a frame (then
    /// [`RecordReader::truncated`] says so).
    pub fn next_frame(&mut self) -> Result<Option<FrameRecord>, RecordError> {
        if self.truncated || self.reader.read >= self.len {
            return Ok(None);
        }
        match codec::read_serde::<FrameRecord, _>(&mut self.reader) {
            Ok(f) => {
                // Nothing read back reaches the figures or the math unchecked: a non-finite
                // value (which no plant writes) would make an axis of no extent.
                if let Some(field) = f.non_finite_field() {
                    return Err(RecordError::NonFinite { path: self.path.clone(), tick: f.tick, field });
                }
                if let Some((i, r)) =
                    f.robots.iter().enumerate().find(|(_, r)| r.sensing.neighbours.len() > MAX_NEIGHBOURS)
                {
                    return Err(RecordError::TooManyNeighbours {
                        path: self.path.clone(),
                        tick: f.tick,
                        robot: i as u32 + 1,
                        count: r.sensing.neighbours.len(),
                    });
                }
                self.frames += 1;
                Ok(Some(f))
            }
            Err(e) if is_cut_off(&e) => {
                self.truncated = true;
                Ok(None)
            }
            Err(source) => {
                Err(RecordError::Decode { path: self.path.clone(), part: format!("frame {}", self.frames), source })
            }
        }
    }

    /// Frames read so far.
    pub fn frames_read(&self) -> u64 {
        self.frames
    }

    /// True once the reader met the end of the file inside a frame (a killed launcher).
    pub fn truncated(&self) -> bool {
        self.truncated
    }
}

/// Reads `run.bin` whole. A recording cut off inside a frame gives the frames before the cut.
/// For tests and short recordings: the run and `launch report` read with [`RecordReader`].
pub fn read_recording(path: &Path) -> Result<Recording, RecordError> {
    let mut reader = RecordReader::open(path)?;
    let mut frames = Vec::new();
    while let Some(f) = reader.next_frame()? {
        frames.push(f);
    }
    Ok(Recording { header: reader.header.clone(), frames, truncated: reader.truncated })
}

struct CountingReader<R> {
    inner: R,
    read: u64,
}

impl<R: std::io::Read> std::io::Read for CountingReader<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.read += n as u64;
        Ok(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(k: u64) -> FrameRecord {
        FrameRecord {
            tick: k,
            time_s: k as f64 * 0.05,
            robots: Vec::new(),
            edges: vec![EdgeRecord { i: 1, j: 2, distance_m: 1.0, error_m: 0.5 }],
            timing: TickTiming::default(),
            events: Vec::new(),
            logs: Vec::new(),
        }
    }

    #[test]
    fn a_live_recording_is_a_readable_prefix_and_a_flush_writes_every_frame_out() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.bin");
        let mut w = RecordWriter::create(&path, &test_header()).unwrap();
        // The header is in the file at once: a reader of the live run opens it.
        assert_eq!(read_recording(&path).unwrap().frames.len(), 0);
        for k in 0..3 {
            w.append(&frame(k)).unwrap();
        }
        let live = read_recording(&path).unwrap();
        assert!(live.frames.len() <= 3 && !live.truncated, "{} frames", live.frames.len());
        w.flush().unwrap();
        let ticks: Vec<u64> = read_recording(&path).unwrap().frames.iter().map(|f| f.tick).collect();
        assert_eq!(ticks, [0, 1, 2]);
        // More than the buffer holds goes out without a flush, whole frames and at most one cut.
        for k in 3..(3 + 2 * BUFFER_BYTES as u64 / 40) {
            w.append(&frame(k)).unwrap();
        }
        let live = read_recording(&path).unwrap();
        assert!(live.frames.len() > 3, "{} frames", live.frames.len());
        assert!(live.frames.iter().enumerate().all(|(i, f)| f.tick == i as u64));
    }
}
