//! What a run leaves besides `run.bin`: `poses.csv`, `errors.csv`, `edges.csv` and `summary.json`,
//! computed from the frames alone (see [`crate::report`] for the order they are written in), so
//! that `launch report DIR` rebuilds exactly what the run wrote.

use crate::run_folder::recording::{FrameRecord, Recording};
use std::fmt::Write as _;
use std::path::Path;

pub use crate::run_folder::summary::{Summary, Tally};

pub use crate::run_folder::names::{EDGES_CSV, ERRORS_CSV, POSES_CSV, RESOURCES_JSON, RUN_BIN, SUMMARY_JSON};

/// Computes the summary of a recording read whole.
pub fn summarize(rec: &Recording) -> Summary {
    let mut tally = Tally::new(&rec.header);
    for f in &rec.frames {
        tally.push(f);
    }
    tally.finish(&rec.header)
}

/// The header line of `poses.csv`.
pub const POSES_HEADER: &str =
    "tick,time_s,robot,x,y,theta,v_left,v_right,command,wheel_left,wheel_right,torque_left,torque_right\n";
/// The header line of `errors.csv`.
pub const ERRORS_HEADER: &str = "tick,time_s,i,j,distance,error\n";

/// The rows of frame `f` in `poses.csv` (`tick,time_s,robot,x,y,theta,v_left,v_right,command,
/// wheel_left,wheel_right,torque_left,torque_right`, one per robot: the pose at t_k, the commanded
/// wheel speeds applied over [t_k, t_k + dt) and their source, the wheels' actual rim speeds (m/s)
/// and the motors' torques (N·m) at t_k), appended to `out`.
pub fn poses_rows(f: &FrameRecord, out: &mut String) {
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

/// The rows of frame `f` in `errors.csv` (`tick,time_s,i,j,distance,error`, one per edge;
/// `distance` is ‖p_i − p_j‖ and `error` = distance − d*_ij, on the control points, m), appended
/// to `out`.
pub fn errors_rows(f: &FrameRecord, out: &mut String) {
    for e in &f.edges {
        let _ = writeln!(out, "{},{},{},{},{},{}", f.tick, f.time_s, e.i, e.j, e.distance_m, e.error_m);
    }
}

/// `edges.csv`: `i,j,distance,source`, the formation graph the run used, in scenario order, each
/// edge named with i < j as `errors.csv` and `/errors` name it (`between = [3, 1]` is `1,3`);
/// `source` is `shape` when the launcher derived the edges from the scenario's shape, `scenario`
/// when it listed them.
pub fn edges_csv(s: &scenario::Scenario) -> String {
    let source = if s.derived_edges { "shape" } else { "scenario" };
    let mut out = String::from("i,j,distance,source\n");
    for e in &s.edges {
        let (i, j) = edge_pair(e.between);
        let _ = writeln!(out, "{i},{j},{},{source}", e.distance);
    }
    out
}

/// An edge's robots with the smaller id first: the one naming of an edge in every file and on
/// every channel (the plant reports its edges so too).
pub fn edge_pair(between: [u32; 2]) -> (u32, u32) {
    (between[0].min(between[1]), between[0].max(between[1]))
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
        scenario::name::printable(&s.scenario),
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
        if s.plant.parse::<scenario::PlantModel>().is_ok_and(scenario::PlantModel::reports_wheels) {
            format!("\n{} plant: largest |torque| {:.3} N·m", s.plant, s.max_torque_nm)
        } else {
            String::new()
        },
        scenario::name::printable(&dir.display().to_string())
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run_folder::recording::{EdgeRecord, TickTiming};
    use messages::plant_to_launch::CommandSource;
    use scenario::Scenario;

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
                logs: Vec::new(),
            })
            .collect();
        let header = crate::run_folder::recording::test_header();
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
    fn edges_csv_names_each_edge_with_the_smaller_id_first() {
        let s = Scenario::default_scenario();
        assert_eq!(s.edges[2].between, [3, 1], "the default scenario lists the third edge as [3, 1]");
        let text = edges_csv(&s);
        let pairs: Vec<_> = text.lines().skip(1).map(|l| l.split(',').take(2).collect::<Vec<_>>().join("-")).collect();
        assert_eq!(pairs, ["1-2", "2-3", "1-3"]);
        assert_eq!(crate::viz::encode::edge_names(&s), pairs);
    }

    fn robot(x: f64, command: CommandSource) -> crate::run_folder::recording::RobotRecord {
        crate::run_folder::recording::RobotRecord {
            pose: messages::Pose::new(x, -x, 0.25),
            applied: messages::WheelSpeeds::new(0.5, -0.125),
            wheels: messages::WheelSpeeds::new(0.5, -0.125),
            torque_nm: [0.0, 1.5],
            command,
            sensing_latency_ns: 0,
            command_latency_ns: 0,
            commanded: None,
            sensing: Default::default(),
        }
    }

    #[test]
    fn rows_follow_their_headers() {
        let mut f = recording(&[0.02]).frames.remove(0);
        f.tick = 7;
        f.time_s = 0.35;
        f.robots = vec![robot(1.5, CommandSource::Fresh), robot(-2.0, CommandSource::Rejected)];
        let mut poses = String::new();
        poses_rows(&f, &mut poses);
        assert_eq!(
            poses,
            "7,0.35,1,1.5,-1.5,0.25,0.5,-0.125,fresh,0.5,-0.125,0,1.5\n\
             7,0.35,2,-2,2,0.25,0.5,-0.125,rejected,0.5,-0.125,0,1.5\n"
        );
        for line in poses.lines() {
            assert_eq!(line.split(',').count(), POSES_HEADER.trim_end().split(',').count());
        }
        let mut errors = String::new();
        errors_rows(&f, &mut errors);
        assert_eq!(errors, "7,0.35,1,2,1.02,0.02\n");
        assert_eq!(errors.trim_end().split(',').count(), ERRORS_HEADER.trim_end().split(',').count());
    }

    #[test]
    fn commands_missing_at_their_deadline_are_counted_per_robot() {
        use CommandSource::*;
        let mut rec = recording(&[0.0; 4]);
        let by_tick = [[Fresh, Held], [Fresh, Held], [Rejected, Stopped], [Fresh, Fresh]];
        for (f, sources) in rec.frames.iter_mut().zip(by_tick) {
            f.robots = sources.iter().map(|c| robot(0.0, *c)).collect();
        }
        let s = summarize(&rec);
        assert_eq!(s.late_commands_per_robot, [1, 3]);
        assert_eq!(s.late_commands, 4);
        assert_eq!(s.held_ticks_per_robot, [0, 2]);
        assert_eq!(s.stopped_ticks_per_robot, [0, 1]);
        assert_eq!(s.rejected_commands_per_robot, [1, 0]);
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
