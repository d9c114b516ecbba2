//! What a run leaves besides `run.bin`: `poses.csv`, `errors.csv` and `summary.json`, computed from
//! the frames alone, so that `launch report DIR` rebuilds exactly what the run wrote.

use crate::files::WriteError;
use crate::plots::PlotError;
use crate::record::{Event, FrameRecord, RecordError, Recording, read_recording};
use serde::{Deserialize, Serialize};
use shared::ids::RobotId;
use shared::messages::plant_to_launch::CommandSource;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The file names of a run folder.
pub const RUN_BIN: &str = "run.bin";
pub const POSES_CSV: &str = "poses.csv";
pub const ERRORS_CSV: &str = "errors.csv";
pub const SUMMARY_JSON: &str = "summary.json";
pub const EDGES_CSV: &str = "edges.csv";

/// Why a report could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error(transparent)]
    Record(#[from] RecordError),
    #[error(transparent)]
    Write(#[from] WriteError),
    #[error("{}: the recording holds no frame", path.display())]
    Empty { path: PathBuf },
    #[error(transparent)]
    Figure(#[from] PlotError),
    #[error("cannot encode {what}: {source}")]
    Json {
        what: &'static str,
        #[source]
        source: serde_json::Error,
    },
    /// The benchmark's figure (`bench/figure.rs`), until it draws with [`PlotError`] too.
    #[error("{path}: cannot draw the figure: {message}")]
    Plot { path: String, message: String },
    #[error(transparent)]
    Mcap(#[from] crate::viz::mcap::McapError),
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub scenario: String,
    pub program_version: String,
    pub mode: String,
    pub rate_hz: f64,
    pub duration_s: f64,
    /// Frames recorded.
    pub ticks: u64,
    /// Frames a complete run records: duration·rate + 1.
    pub expected_ticks: u64,
    /// Every tick 0..=N recorded exactly once, in order.
    pub complete: bool,
    pub settle_tolerance_m: f64,
    pub settled: bool,
    /// The first t from which every |e_ij| stays below the tolerance to the end; null if never.
    pub settling_time_s: Option<f64>,
    pub initial_max_error_m: f64,
    pub final_max_error_m: f64,
    /// Mean forward speed (v_L + v_R)/2 of the robots at the last tick, m/s.
    pub final_speed_mps: f64,
    /// Largest |v_L|, |v_R| applied over the run, m/s.
    pub max_wheel_speed_mps: f64,
    /// `kinematic` or `dynamic` (`[plant] model`).
    pub plant: String,
    /// Largest |τ| of any wheel at any tick, N·m (0 for the kinematic plant).
    pub max_torque_nm: f64,
    /// Commands missing at their deadline (held or stopped), all robots.
    pub late_commands: u64,
    /// The same per robot, robot i at index i − 1.
    pub late_commands_per_robot: Vec<u64>,
    /// Ticks on which the plant held a robot's last command, per robot.
    pub held_ticks_per_robot: Vec<u64>,
    /// Ticks on which the plant's watchdog stopped a robot, per robot.
    pub stopped_ticks_per_robot: Vec<u64>,
    /// Ticks on which the plant refused a robot's command (not finite, or another robot's id),
    /// per robot; counted in `late_commands` too.
    pub rejected_commands_per_robot: Vec<u64>,
    /// Times the launcher restarted each robot's agent.
    pub restarts: Vec<u64>,
    /// Times each robot's agent exited (killed, crashed or ended).
    pub agent_exits: Vec<u64>,
    /// `overruns` and `hangs` (see [`crate::tally`]).
    #[serde(flatten)]
    pub robustness: crate::tally::Robustness,
    /// With a `shape`: RMS distance, m, of the control points at the last tick to the shape after
    /// the best rotation, translation and reflection. Null without a shape.
    pub shape_error_m: Option<f64>,
}

/// Computes the summary of a recording.
pub fn summarize(rec: &Recording) -> Summary {
    let s = &rec.header.scenario;
    let frames = &rec.frames;
    let tol = s.settle_tolerance;
    let expected = s.last_tick(rec.header.duration_s) + 1;
    let complete = frames.len() as u64 == expected && frames.iter().enumerate().all(|(k, f)| f.tick == k as u64);
    let settling_index = match frames.iter().rposition(|f| f.max_abs_error_m() >= tol) {
        None if !frames.is_empty() => Some(0),
        None => None,
        Some(last) if last + 1 < frames.len() => Some(last + 1),
        Some(_) => None,
    };
    let n = frames.first().map_or(0, |f| f.robots.len());
    let mut held = vec![0u64; n];
    let mut stopped = vec![0u64; n];
    let mut rejected = vec![0u64; n];
    let mut restarts = vec![0u64; n];
    let mut exits = vec![0u64; n];
    let mut max_wheel: f64 = 0.0;
    let mut max_torque: f64 = 0.0;
    for f in frames {
        for (i, r) in f.robots.iter().enumerate().take(n) {
            match r.source() {
                CommandSource::Fresh => {}
                CommandSource::Held => held[i] += 1,
                CommandSource::Stopped => stopped[i] += 1,
                CommandSource::Rejected => rejected[i] += 1,
            }
            max_wheel = max_wheel.max(r.applied.max_abs_mps());
            max_torque = max_torque.max(r.torque_nm[0].abs()).max(r.torque_nm[1].abs());
        }
        for e in &f.events {
            let (counter, robot) = match e {
                Event::AgentRestarted { robot, .. } => (&mut restarts, *robot),
                Event::AgentExited { robot, .. } => (&mut exits, *robot),
                _ => continue,
            };
            if let Some(c) = RobotId::new(robot, n as u32).ok().and_then(|id| counter.get_mut(id.index())) {
                *c += 1;
            }
        }
    }
    let late: Vec<u64> = (0..n).map(|i| held[i] + stopped[i] + rejected[i]).collect();
    Summary {
        scenario: s.name().to_string(),
        program_version: rec.header.program_version.clone(),
        mode: rec.header.mode.as_str().to_string(),
        rate_hz: s.rate_hz,
        duration_s: rec.header.duration_s,
        ticks: frames.len() as u64,
        expected_ticks: expected,
        complete,
        settle_tolerance_m: tol,
        settled: settling_index.is_some(),
        settling_time_s: settling_index.map(|k| frames[k].time_s),
        initial_max_error_m: frames.first().map_or(f64::NAN, FrameRecord::max_abs_error_m),
        final_max_error_m: frames.last().map_or(f64::NAN, FrameRecord::max_abs_error_m),
        final_speed_mps: frames.last().map_or(f64::NAN, FrameRecord::mean_speed_mps),
        max_wheel_speed_mps: max_wheel,
        plant: s.plant.model.as_str().to_string(),
        max_torque_nm: max_torque,
        late_commands: late.iter().sum(),
        late_commands_per_robot: late,
        held_ticks_per_robot: held,
        stopped_ticks_per_robot: stopped,
        rejected_commands_per_robot: rejected,
        restarts,
        agent_exits: exits,
        robustness: frames.iter().fold(crate::tally::Robustness::new(n), |mut t, f| {
            t.add(f, rec.header.mode, s.rate_hz);
            t
        }),
        shape_error_m: s.shape_points().zip(frames.last()).map(|(shape, f)| {
            let c = s.robot.lookahead_m();
            let pts: Vec<_> = f.robots.iter().map(|r| shared::kinematics::control_point(&r.pose, c)).collect();
            shared::rigidity::shape_error(&pts, &shape)
        }),
    }
}

/// `poses.csv`: `tick,time_s,robot,x,y,theta,v_left,v_right,command,wheel_left,wheel_right,
/// torque_left,torque_right`, one row per robot per tick: the pose at t_k, the commanded wheel
/// speeds applied over [t_k, t_k + dt) and their source, the wheels' actual rim speeds (m/s) and
/// the motors' torques (N·m) at t_k.
pub fn poses_csv(frames: &[FrameRecord]) -> String {
    let mut out = String::from(
        "tick,time_s,robot,x,y,theta,v_left,v_right,command,wheel_left,wheel_right,torque_left,torque_right\n",
    );
    for f in frames {
        for (i, r) in f.robots.iter().enumerate() {
            let _ = writeln!(
                out,
                "{},{},{},{},{},{},{},{},{},{},{},{},{}",
                f.tick,
                f.time_s,
                i + 1,
                r.pose.x_m,
                r.pose.y_m,
                r.pose.theta_rad,
                r.applied.left_mps,
                r.applied.right_mps,
                r.source().as_str(),
                r.wheels.left_mps,
                r.wheels.right_mps,
                r.torque_nm[0],
                r.torque_nm[1]
            );
        }
    }
    out
}

/// `errors.csv`: `tick,time_s,i,j,distance,error`, one row per edge per tick; `distance` is
/// ‖p_i − p_j‖ and `error` = distance − d*_ij, on the control points, m.
pub fn errors_csv(frames: &[FrameRecord]) -> String {
    let mut out = String::from("tick,time_s,i,j,distance,error\n");
    for f in frames {
        for e in &f.edges {
            let _ = writeln!(out, "{},{},{},{},{},{}", f.tick, f.time_s, e.i, e.j, e.distance_m, e.error_m);
        }
    }
    out
}

/// `edges.csv`: `i,j,distance,source`, the formation graph the run used; `source` is `shape`
/// when the launcher derived the edges from the scenario's shape, `scenario` when it listed them.
pub fn edges_csv(s: &shared::scenario::Scenario) -> String {
    let source = if s.derived_edges { "shape" } else { "scenario" };
    let mut out = String::from("i,j,distance,source\n");
    for e in &s.edges {
        let _ = writeln!(out, "{},{},{},{source}", e.between[0], e.between[1], e.distance);
    }
    out
}

/// [`crate::files::write_atomic`] for the code that writes through the report.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ReportError> {
    Ok(crate::files::write_atomic(path, bytes)?)
}

/// Writes the CSVs, the summary, (with `plots`) the figures and (with `mcap`) `run.mcap` of `rec`
/// into `dir`; returns the summary.
pub fn write_report(dir: &Path, rec: &Recording, plots: bool, mcap: bool) -> Result<Summary, ReportError> {
    let summary = summarize(rec);
    if plots {
        crate::plots::write_plots(dir, rec)?;
    }
    write_atomic(&dir.join(POSES_CSV), poses_csv(&rec.frames).as_bytes())?;
    write_atomic(&dir.join(ERRORS_CSV), errors_csv(&rec.frames).as_bytes())?;
    write_atomic(&dir.join(EDGES_CSV), edges_csv(&rec.header.scenario).as_bytes())?;
    let json =
        serde_json::to_string_pretty(&summary).map_err(|source| ReportError::Json { what: SUMMARY_JSON, source })? + "\n";
    write_atomic(&dir.join(SUMMARY_JSON), json.as_bytes())?;
    if mcap {
        crate::viz::mcap::write_mcap(&dir.join(crate::viz::mcap::RUN_MCAP), rec, &json)?;
    }
    Ok(summary)
}

/// `launch report DIR`: rebuilds the CSVs, the summary, (with `plots`) the figures and (with
/// `mcap`) `run.mcap` from `DIR/run.bin` alone.
pub fn rebuild(dir: &Path, plots: bool, mcap: bool) -> Result<(Summary, Recording), ReportError> {
    let path: PathBuf = dir.join(RUN_BIN);
    let rec = read_recording(&path)?;
    if rec.frames.is_empty() {
        return Err(ReportError::Empty { path });
    }
    let summary = write_report(dir, &rec, plots, mcap)?;
    Ok((summary, rec))
}

/// The lines printed at the end of a run or a report.
pub fn summary_text(s: &Summary, dir: &Path) -> String {
    let settled = match s.settling_time_s {
        Some(t) => format!("yes, from t = {t:.2} s (every |e_ij| < {} m to the end)", s.settle_tolerance_m),
        None => format!("no (|e_ij| < {} m not held to the end)", s.settle_tolerance_m),
    };
    format!(
        "run {}: {} mode, {} of {} ticks{}\n\
         settled: {settled}\n\
         max |e_ij|: {:.3} m at the start, {:.6} m at the end{}\n\
         final mean speed: {:.4} m/s; largest wheel speed: {:.4} m/s; late commands: {}; restarts: {}{}\n\
         run folder: {}",
        s.scenario,
        s.mode,
        s.ticks,
        s.expected_ticks,
        if s.complete { "" } else { " (incomplete)" },
        s.initial_max_error_m,
        s.final_max_error_m,
        s.shape_error_m.map_or(String::new(), |e| format!("; shape error {e:.4} m")),
        s.final_speed_mps,
        s.max_wheel_speed_mps,
        s.late_commands,
        s.restarts.iter().sum::<u64>(),
        if s.plant == "dynamic" {
            format!("\ndynamic plant: largest |torque| {:.3} N·m", s.max_torque_nm)
        } else {
            String::new()
        },
        dir.display()
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::{EdgeRecord, FORMAT_VERSION, Header, MAGIC, Mode, TickTiming};
    use shared::scenario::Scenario;

    /// A recording whose frame k has the one edge error `errors[k]`, m.
    fn recording(errors: &[f64]) -> Recording {
        let scenario = Scenario::default_scenario();
        let dt = scenario.dt_s();
        let frames = errors
            .iter()
            .enumerate()
            .map(|(k, &e)| FrameRecord {
                tick: k as u64,
                time_s: k as f64 * dt,
                robots: Vec::new(),
                edges: vec![EdgeRecord { i: 1, j: 2, distance_m: 1.0 + e, error_m: e }],
                timing: TickTiming::default(),
                events: Vec::new(),
            })
            .collect();
        let header = Header {
            magic: MAGIC.into(),
            format_version: FORMAT_VERSION,
            program: "launch".into(),
            program_version: "test".into(),
            duration_s: scenario.duration_s,
            scenario,
            mode: Mode::Lockstep,
            domain: "test".into(),
            started_at: String::new(),
        };
        Recording { header, frames, truncated: false }
    }

    fn settling(errors: &[f64]) -> (bool, Option<f64>) {
        let s = summarize(&recording(errors));
        (s.settled, s.settling_time_s)
    }

    #[test]
    fn settling_time_at_the_edges() {
        let tol = Scenario::default_scenario().settle_tolerance;
        let dt = Scenario::default_scenario().dt_s();
        let (inside, outside) = (0.5 * tol, 2.0 * tol);
        // Inside the band from the first tick: settled at t = 0.
        assert_eq!(settling(&[inside, -inside, inside]), (true, Some(0.0)));
        // Outside at the last tick: never settled, whatever came before.
        assert_eq!(settling(&[inside, inside, outside]), (false, None));
        assert_eq!(settling(&[outside; 4]), (false, None));
        // Settled, left the band (an error of either sign), came back: the second entry counts.
        assert_eq!(settling(&[outside, inside, inside, -outside, inside, inside]), (true, Some(4.0 * dt)));
        // Exactly the tolerance is outside the band.
        assert_eq!(settling(&[outside, tol, inside]), (true, Some(2.0 * dt)));
        // Inside only at the last tick: settled from the last tick.
        assert_eq!(settling(&[outside, outside, inside]), (true, Some(2.0 * dt)));
        // No frame: nothing settled.
        assert_eq!(settling(&[]), (false, None));
    }

    #[test]
    fn completeness_counts_every_tick_once_in_order() {
        let s = summarize(&recording(&[0.0; 3]));
        assert_eq!((s.ticks, s.expected_ticks, s.complete), (3, 401, false));
        let full = recording(&vec![0.0; 401]);
        assert!(summarize(&full).complete);
        let mut swapped = full;
        swapped.frames.swap(3, 4);
        assert!(!summarize(&swapped).complete);
    }
}
