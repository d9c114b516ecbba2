//! What the figures draw, gathered frame by frame in bounded memory: each line at most about
//! 4·[`BUCKETS`] points, decimated so that spikes stay visible (per bucket of ticks the first, the
//! last and the extreme points), the robot markers at most [`MAX_MARKERS`] per robot, the fault
//! spans at most one per bucket. A run of up to [`BUCKETS`] ticks keeps every point, so its figures
//! are drawn from every frame.

use crate::run_folder::recording::{Event, FrameRecord, Header};
use messages::Pose;
use messages::plant_to_launch::CommandSource;

/// Buckets over the run's ticks: about one per pixel column of a figure.
pub const BUCKETS: u64 = 1000;
/// The most robot triangles (and formation outlines, centroid dots) per robot.
pub const MAX_MARKERS: u64 = 200;
/// Seconds between the robot triangles of the trajectory plot (as in the paper's Fig. 3b).
pub const TRIANGLE_EVERY_S: f64 = 3.0;

/// A point of a line and the index of its frame.
type Indexed = (u64, (f64, f64));

/// The current bucket of a [`Decimated`] line: its first and last point and, for each of the
/// point's `keys` coordinates, its lowest and highest.
#[derive(Debug, Clone)]
struct Bucket {
    first: Indexed,
    last: Indexed,
    lo: [Indexed; 2],
    hi: [Indexed; 2],
}

/// A line of at most 4 (time series) or 6 (paths) points per bucket of `every` frames.
#[derive(Debug, Clone)]
pub struct Decimated {
    every: u64,
    /// 1: extremes of y only (a time series); 2: of x and y (a path in the plane).
    keys: usize,
    bucket: Option<Bucket>,
    points: Vec<(f64, f64)>,
}

impl Decimated {
    pub fn new(every: u64, keys: usize) -> Self {
        Self { every: every.max(1), keys: keys.clamp(1, 2), bucket: None, points: Vec::new() }
    }

    /// Coordinate `k` of `p` that the bucket keeps the extremes of: y, or x then y.
    fn key(keys: usize, p: (f64, f64), k: usize) -> f64 {
        if keys == 1 || k == 1 { p.1 } else { p.0 }
    }

    /// Adds the point of frame `index` (indices increase).
    pub fn push(&mut self, index: u64, p: (f64, f64)) {
        if self.bucket.as_ref().is_some_and(|b| b.first.0 / self.every != index / self.every) {
            self.flush();
        }
        let at = (index, p);
        let keys = self.keys;
        match &mut self.bucket {
            None => self.bucket = Some(Bucket { first: at, last: at, lo: [at; 2], hi: [at; 2] }),
            Some(b) => {
                b.last = at;
                for k in 0..2 {
                    let v = Self::key(keys, p, k);
                    if v < Self::key(keys, b.lo[k].1, k) {
                        b.lo[k] = at;
                    }
                    if v > Self::key(keys, b.hi[k].1, k) {
                        b.hi[k] = at;
                    }
                }
            }
        }
    }

    fn flush(&mut self) {
        let Some(b) = self.bucket.take() else { return };
        let mut picks = vec![b.first, b.last, b.lo[0], b.hi[0], b.lo[1], b.hi[1]];
        picks.sort_by_key(|&(i, _)| i);
        picks.dedup_by_key(|&mut (i, _)| i);
        self.points.extend(picks.into_iter().map(|(_, p)| p));
    }

    /// The points, in frame order.
    pub fn finish(mut self) -> Vec<(f64, f64)> {
        self.flush();
        self.points
    }
}

/// Everything the three figures draw.
#[derive(Debug, Clone)]
pub struct FigureData {
    /// Frames drawn from.
    pub frames: u64,
    /// Scenario name and mode, for the titles.
    pub name: String,
    pub mode: &'static str,
    pub dt_s: f64,
    pub max_wheel_speed_mps: f64,
    pub axle_track_m: f64,
    /// The last frame's time plus dt, s.
    pub t_end_s: f64,
    /// (i, j) of each edge, scenario order.
    pub edges: Vec<(u32, u32)>,
    /// e_ij(t) per edge, (s, m).
    pub errors: Vec<Vec<(f64, f64)>>,
    /// The wheels' actual rim speeds v_L(t), v_R(t) per robot, (s, m/s).
    pub left: Vec<Vec<(f64, f64)>>,
    pub right: Vec<Vec<(f64, f64)>>,
    /// A plant model that reports the wheels' actual speeds (`scenario::PlantModel::reports_wheels`:
    /// dynamic, external): the commands differ from them.
    pub dynamic: bool,
    /// The commanded v_L(t), v_R(t) per robot, (s, m/s); gathered for the dynamic plant only
    /// (empty lines otherwise).
    pub command_left: Vec<Vec<(f64, f64)>>,
    pub command_right: Vec<Vec<(f64, f64)>>,
    /// (x, y) per robot, m.
    pub paths: Vec<Vec<(f64, f64)>>,
    pub centroid: Vec<(f64, f64)>,
    /// Every robot's pose at the marked frames (every 3 s, fewer on long runs).
    pub markers: Vec<Vec<Pose>>,
    /// [t_a, t_b) in which some robot's command was not fresh, s.
    pub fault_spans: Vec<(f64, f64)>,
    /// When agents exited or restarted, s, and the width to draw each, s.
    pub restarts: Vec<f64>,
    pub restart_width_s: f64,
}

/// Gathers [`FigureData`] from the frames of a recording whose length is known.
#[derive(Debug, Clone)]
pub struct FigureSeries {
    data: FigureData,
    every: u64,
    marker_every: u64,
    errors: Vec<Decimated>,
    left: Vec<Decimated>,
    right: Vec<Decimated>,
    command_left: Vec<Decimated>,
    command_right: Vec<Decimated>,
    paths: Vec<Decimated>,
    centroid: Decimated,
    index: u64,
}

impl FigureSeries {
    /// For a recording with `header` and `frames` frames.
    pub fn new(header: &Header, frames: u64) -> Self {
        let s = &header.scenario;
        let dt = s.dt_s();
        let every = frames.div_ceil(BUCKETS).max(1);
        let triangle_every = ((TRIANGLE_EVERY_S / dt).round() as u64).max(1);
        let marks = frames.div_ceil(triangle_every);
        let marker_every = triangle_every * marks.div_ceil(MAX_MARKERS).max(1);
        let data = FigureData {
            frames: 0,
            name: scenario::name::printable(s.name()),
            mode: header.mode.as_str(),
            dt_s: dt,
            max_wheel_speed_mps: s.robot.max_wheel_speed,
            axle_track_m: s.robot.axle_track,
            t_end_s: 1.0,
            edges: Vec::new(),
            errors: Vec::new(),
            left: Vec::new(),
            right: Vec::new(),
            dynamic: s.plant.model.reports_wheels(),
            command_left: Vec::new(),
            command_right: Vec::new(),
            paths: Vec::new(),
            centroid: Vec::new(),
            markers: Vec::new(),
            fault_spans: Vec::new(),
            restarts: Vec::new(),
            restart_width_s: every as f64 * dt,
        };
        Self {
            data,
            every,
            marker_every,
            errors: Vec::new(),
            left: Vec::new(),
            right: Vec::new(),
            command_left: Vec::new(),
            command_right: Vec::new(),
            paths: Vec::new(),
            centroid: Decimated::new(every, 2),
            index: 0,
        }
    }

    /// Adds the next frame.
    pub fn push(&mut self, f: &FrameRecord) {
        let k = self.index;
        if k == 0 {
            let (n, m) = (f.robots.len(), f.edges.len());
            self.data.edges = f.edges.iter().map(|e| (e.i, e.j)).collect();
            self.errors = vec![Decimated::new(self.every, 1); m];
            self.left = vec![Decimated::new(self.every, 1); n];
            self.right = vec![Decimated::new(self.every, 1); n];
            self.command_left = vec![Decimated::new(self.every, 1); n];
            self.command_right = vec![Decimated::new(self.every, 1); n];
            self.paths = vec![Decimated::new(self.every, 2); n];
        }
        let t = f.time_s;
        for (line, e) in self.errors.iter_mut().zip(&f.edges) {
            line.push(k, (t, e.error_m));
        }
        for (i, r) in f.robots.iter().enumerate().take(self.paths.len()) {
            self.left[i].push(k, (t, r.wheels.left_mps));
            self.right[i].push(k, (t, r.wheels.right_mps));
            if self.data.dynamic {
                self.command_left[i].push(k, (t, r.applied.left_mps));
                self.command_right[i].push(k, (t, r.applied.right_mps));
            }
            self.paths[i].push(k, (r.pose.x_m, r.pose.y_m));
        }
        let n = f.robots.len().max(1) as f64;
        let centroid = (
            f.robots.iter().map(|r| r.pose.x_m).sum::<f64>() / n,
            f.robots.iter().map(|r| r.pose.y_m).sum::<f64>() / n,
        );
        self.centroid.push(k, centroid);
        if k.is_multiple_of(self.marker_every) {
            self.data.markers.push(f.robots.iter().map(|r| r.pose).collect());
        }
        self.mark_faults(k, f);
        self.data.t_end_s = t + self.data.dt_s;
        self.index += 1;
    }

    /// Shades the bucket of frame `k` (its tick alone when buckets are one frame) where some
    /// command was not fresh, and marks agent exits and restarts once per bucket.
    fn mark_faults(&mut self, k: u64, f: &FrameRecord) {
        let dt = self.data.dt_s;
        let width = self.every as f64 * dt;
        if f.robots.iter().any(|r| r.source() != CommandSource::Fresh) {
            let a = f.time_s - (k % self.every) as f64 * dt;
            match self.data.fault_spans.last_mut() {
                Some(last) if a < last.1 + dt * 0.5 => last.1 = last.1.max(a + width),
                _ => self.data.fault_spans.push((a, a + width)),
            }
        }
        let restart = f.events.iter().any(|e| matches!(e, Event::AgentRestarted { .. } | Event::AgentExited { .. }));
        let fresh_bucket = self.data.restarts.last().is_none_or(|&t| f.time_s >= t + width - dt * 0.5);
        if restart && fresh_bucket {
            self.data.restarts.push(f.time_s);
        }
    }

    /// Frames added so far.
    pub fn frames(&self) -> u64 {
        self.index
    }

    /// The figures' data.
    pub fn finish(self) -> FigureData {
        let done = |lines: Vec<Decimated>| lines.into_iter().map(Decimated::finish).collect();
        FigureData {
            frames: self.index,
            errors: done(self.errors),
            left: done(self.left),
            right: done(self.right),
            command_left: done(self.command_left),
            command_right: done(self.command_right),
            paths: done(self.paths),
            centroid: self.centroid.finish(),
            ..self.data
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run_folder::recording::{EdgeRecord, RobotRecord, TickTiming};
    use messages::WheelSpeeds;

    fn header() -> Header {
        crate::run_folder::recording::test_header()
    }

    /// Frame k of a flapping run: robot 1 held on odd ticks, an agent restart every 1000 ticks.
    fn frame(k: u64) -> FrameRecord {
        let speeds = WheelSpeeds { left_mps: 0.5, right_mps: if k == 123_457 { -0.7 } else { 0.5 } };
        let robot = |i: u64| RobotRecord {
            pose: Pose { x_m: k as f64 * 0.01 + i as f64, y_m: (k as f64 * 0.001).sin(), theta_rad: 0.0 },
            applied: speeds,
            wheels: speeds,
            torque_nm: [0.0; 2],
            command: if i == 0 && !k.is_multiple_of(2) { CommandSource::Held } else { CommandSource::Fresh },
            sensing_latency_ns: 0,
            command_latency_ns: 0,
            commanded: None,
            sensing: Default::default(),
        };
        let restart = Event::AgentRestarted { robot: 1, attempt: 1, pid: 1 };
        FrameRecord {
            tick: k,
            time_s: k as f64 * 0.05,
            robots: (0..3).map(robot).collect(),
            edges: vec![EdgeRecord { i: 1, j: 2, distance_m: 1.0, error_m: 0.0 }],
            timing: TickTiming::default(),
            events: if k.is_multiple_of(1000) { vec![restart] } else { Vec::new() },
            logs: Vec::new(),
        }
    }

    fn gather(frames: u64) -> FigureData {
        let mut s = FigureSeries::new(&header(), frames);
        (0..frames).for_each(|k| s.push(&frame(k)));
        s.finish()
    }

    #[test]
    fn a_long_run_is_drawn_from_bounded_series_that_keep_its_spikes() {
        let d = gather(200_001);
        for line in d.errors.iter().chain(&d.left).chain(&d.right) {
            assert!(line.len() as u64 <= 4 * BUCKETS, "{} points", line.len());
        }
        for path in d.paths.iter().chain([&d.centroid]) {
            assert!(path.len() as u64 <= 6 * BUCKETS, "{} points", path.len());
        }
        assert!(d.right[0].contains(&(123_457.0 * 0.05, -0.7)), "the one-tick spike is kept");
        assert!(d.markers.len() as u64 <= MAX_MARKERS && d.markers.len() > 100, "{} markers", d.markers.len());
        assert!(d.fault_spans.len() as u64 <= BUCKETS, "{} spans", d.fault_spans.len());
        assert!(d.restarts.len() as u64 <= BUCKETS, "{} restarts", d.restarts.len());
        assert!((d.t_end_s - 200_001.0 * 0.05).abs() < 1e-9, "{}", d.t_end_s);
    }

    #[test]
    fn a_short_run_keeps_every_point_marker_and_span() {
        let d = gather(401);
        assert!(d.left.iter().chain(&d.errors).all(|l| l.len() == 401));
        assert_eq!(d.markers.len(), 7, "every 3 s of 20 s");
        assert_eq!(d.fault_spans.len(), 200, "each odd tick its own span");
        assert_eq!(d.fault_spans[0], (0.05, 0.1));
        assert_eq!(d.restarts, [0.0], "the restart at tick 0");
        assert_eq!(d.restart_width_s, 0.05);
    }

    fn line(every: u64, values: &[f64]) -> Vec<(f64, f64)> {
        let mut d = Decimated::new(every, 1);
        for (k, &v) in values.iter().enumerate() {
            d.push(k as u64, (k as f64, v));
        }
        d.finish()
    }

    #[test]
    fn one_frame_buckets_keep_every_point_once() {
        let v = [0.0, 1.0, 1.0, -2.0, 5.0];
        assert_eq!(line(1, &v), v.iter().enumerate().map(|(k, &y)| (k as f64, y)).collect::<Vec<_>>());
    }

    #[test]
    fn decimation_keeps_spikes_and_the_ends_in_order() {
        let mut v = vec![0.0; 10_000];
        v[4321] = 9.0;
        v[777] = -3.0;
        v[9_999] = 1.0;
        let pts = line(100, &v);
        assert!(pts.len() <= 4 * 100, "{} points", pts.len());
        assert!(pts.contains(&(4321.0, 9.0)) && pts.contains(&(777.0, -3.0)));
        assert_eq!(pts.first(), Some(&(0.0, 0.0)));
        assert_eq!(pts.last(), Some(&(9_999.0, 1.0)));
        assert!(pts.windows(2).all(|w| w[0].0 < w[1].0), "in frame order, no point twice");
    }

    #[test]
    fn a_path_keeps_its_extent() {
        let mut d = Decimated::new(50, 2);
        for k in 0..1000u64 {
            let x = if k == 600 { -7.0 } else { k as f64 };
            let y = if k == 333 { 5.0 } else { 0.0 };
            d.push(k, (x, y));
        }
        let pts = d.finish();
        assert!(pts.len() <= 6 * 20, "{} points", pts.len());
        assert!(pts.contains(&(-7.0, 0.0)), "the spike back in x");
        assert!(pts.contains(&(333.0, 5.0)), "the spike in y");
        assert_eq!((pts[0], pts[pts.len() - 1]), ((0.0, 0.0), (999.0, 0.0)));
    }
}
