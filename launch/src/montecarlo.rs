//! `launch montecarlo`: many real closed-loop runs from random initial poses, to check the paper's
//! Proposition 1 (every non-collinear start settles) and Lemma 2 (the triangle does not flip: the
//! sign of det[p̃_12, p̃_23] at the end is the one at the start) on the robots the paper actually
//! runs (unicycles through the look-ahead transform, sampled, with saturated wheels), which its
//! proofs (single integrators, continuous time) do not cover.

use crate::error::LaunchError;
use crate::report::{ReportError, write_atomic};
use crate::run::plan::{Plan, RunOptions};
use crate::run::run_plan;
use crate::run_folder::figures::PlotError;
use crate::run_folder::recording::Mode;
use crate::run_folder::recording::{FrameRecord, RecordError, RecordReader};
use ipc::Domain;
use math::kinematics::control_point;
use math::stats::quantile;
use nalgebra::Vector2;
use rand::{Rng, SeedableRng};
use scenario::seconds::positive_seconds;
use scenario::{PlantModel, Scenario};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, MutexGuard, PoisonError};

/// Draws whose control points have |det[p̃_12, p̃_23]| below this (m²) are drawn again: nearly
/// collinear starts, outside Assumption 1.
pub const COLLINEAR_THRESHOLD_M2: f64 = 0.25;
/// Draws with two control points closer than this (m) are drawn again (robots overlap).
pub const MIN_SEPARATION_M: f64 = 0.5;

/// What to study: `launch montecarlo`'s flags (each field's doc comment is its help; `runs`,
/// `seed` and `out` have none).
#[derive(clap::Args, Debug, Clone)]
pub struct MonteCarloOptions {
    #[arg(long, default_value_t = 100)]
    pub runs: usize,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Base scenario (formation, gains); the paper's if not given.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    #[arg(long, default_value = "montecarlo")]
    pub out: PathBuf,
    /// Runs at once (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Initial axle mid-points uniform in [-B, B]² m.
    #[arg(long = "box", value_name = "BOX_HALF", default_value_t = 4.0)]
    pub box_half_m: f64,
    /// Override the control rate, Hz.
    #[arg(long = "rate", value_name = "RATE")]
    pub rate_hz: Option<f64>,
    /// Override the wheel limit v_m, m/s (a large value: no saturation).
    #[arg(long)]
    pub max_wheel_speed: Option<f64>,
    /// Override the simulated seconds of each run.
    #[arg(long = "duration", value_name = "DURATION")]
    pub duration_s: Option<f64>,
    /// Print a progress bar on stderr (always, from the command line).
    #[arg(skip = true)]
    pub progress: bool,
    /// Run only these indices of the seeded sequence (for example the runs that flipped in
    /// another case), instead of 0..runs.
    #[arg(long, value_delimiter = ',')]
    pub only: Vec<usize>,
    /// Sensor noise σ per displacement component, m (`[sensing] noise_std_m`).
    #[arg(long = "noise", value_name = "NOISE", allow_hyphen_values = true)]
    pub noise_std_m: Option<f64>,
    /// Sensor delay, ticks (`[sensing] delay_ticks`).
    #[arg(long = "delay", value_name = "DELAY")]
    pub delay_ticks: Option<u32>,
    /// Probability that a neighbour is missing from a sample (`[sensing] dropout`).
    #[arg(long, allow_hyphen_values = true)]
    pub dropout: Option<f64>,
    /// The plant model: kinematic or dynamic (`[plant] model`).
    #[arg(long)]
    pub plant: Option<PlantModel>,
}

impl MonteCarloOptions {
    /// Runs at once: `jobs`, or one per core.
    pub fn jobs(&self) -> usize {
        self.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(2, |n| n.get()))
    }
}

/// One run's outcome.
#[derive(Debug, Clone, Serialize)]
pub struct RunResult {
    pub index: usize,
    pub poses: Vec<[f64; 3]>,
    pub settled: bool,
    pub settling_time_s: Option<f64>,
    pub final_max_error_m: f64,
    pub det_start_m2: f64,
    pub det_end_m2: f64,
    pub flipped: bool,
    /// Largest |τ| of the run, N·m (0 on the kinematic plant).
    pub max_torque_nm: f64,
    /// The run's `[sensing] seed`.
    pub sensing_seed: u64,
}

/// `montecarlo.json`.
#[derive(Debug, Clone, Serialize)]
pub struct MonteCarloReport {
    pub runs: usize,
    pub settled: usize,
    pub flips: usize,
    pub settling_time_s: SettleStats,
    pub seed: u64,
    pub rate_hz: f64,
    pub max_wheel_speed_mps: f64,
    pub duration_s: f64,
    pub box_half_m: f64,
    pub collinear_threshold_m2: f64,
    pub min_separation_m: f64,
    /// Draws rejected as nearly collinear or overlapping.
    pub redraws: usize,
    /// The plant model and the sensor of every run.
    pub plant: String,
    pub noise_std_m: f64,
    pub delay_ticks: u32,
    pub dropout: f64,
    /// Median and largest final max |e_ij| over the runs, m.
    pub final_error_p50_m: Option<f64>,
    pub final_error_max_m: Option<f64>,
    /// Largest |τ| of any run, N·m.
    pub max_torque_nm: f64,
    pub wall_s: f64,
    pub results: Vec<RunResult>,
}

#[derive(Debug, Clone, Serialize)]
pub struct SettleStats {
    pub p50: Option<f64>,
    pub p90: Option<f64>,
    pub max: Option<f64>,
}

/// det[p̃_12, p̃_23] of three control points, m² (its sign is the triangle's orientation).
pub fn orientation(p: &[Vector2<f64>]) -> f64 {
    let (a, b) = (p[0] - p[1], p[1] - p[2]);
    a.x * b.y - a.y * b.x
}

/// Lemma 2's question: did the orientation change sign between the start and the end?
pub fn flipped(det_start: f64, det_end: f64) -> bool {
    det_start.signum() != det_end.signum()
}

/// Draws the initial poses of run `index`: uniform in the box, headings uniform, redrawn while
/// nearly collinear or overlapping. Returns the poses and how many draws were rejected.
pub fn draw_poses(seed: u64, index: usize, n: usize, half: f64, lookahead: f64) -> (Vec<[f64; 3]>, usize) {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed ^ (index as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15));
    let mut rejected = 0;
    loop {
        let poses: Vec<[f64; 3]> = (0..n)
            .map(|_| {
                [
                    rng.random_range(-half..half),
                    rng.random_range(-half..half),
                    rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
                ]
            })
            .collect();
        let pts: Vec<_> = poses.iter().map(|p| control_point(&math::Pose::new(p[0], p[1], p[2]), lookahead)).collect();
        let overlapping = (0..n).any(|a| (a + 1..n).any(|b| (pts[a] - pts[b]).norm() < MIN_SEPARATION_M));
        let collinear = n == 3 && orientation(&pts).abs() < COLLINEAR_THRESHOLD_M2;
        if !overlapping && !collinear {
            return (poses, rejected);
        }
        rejected += 1;
    }
}

fn control_points(poses: &[messages::Pose], c: f64) -> Vec<Vector2<f64>> {
    poses.iter().map(|p| control_point(&(*p).into(), c)).collect()
}

/// The base scenario of the study: the options' scenario with their overrides, no shape (the
/// formation is the edge set; initial poses are drawn), validated.
fn base_scenario(opts: &MonteCarloOptions) -> Result<Scenario, LaunchError> {
    check_flags(opts)?;
    let mut base = match &opts.scenario {
        Some(p) => Scenario::load(p)?,
        None => Scenario::default_scenario(),
    };
    if let Some(r) = opts.rate_hz {
        base.rate_hz = r;
    }
    if let Some(v) = opts.max_wheel_speed {
        base.robot.max_wheel_speed = v;
    }
    if let Some(d) = opts.duration_s {
        positive_seconds("--duration", d)?;
        base.duration_s = d;
    }
    if let Some(x) = opts.noise_std_m {
        base.sensing.noise_std_m = x;
    }
    if let Some(x) = opts.delay_ticks {
        base.sensing.delay_ticks = x;
    }
    if let Some(x) = opts.dropout {
        base.sensing.dropout = x;
    }
    if let Some(x) = opts.plant {
        base.plant.model = x;
    }
    base.shape = None;
    base.validate()?;
    Ok(base)
}

/// The study's own flags and its overrides, checked naming the flag (the scenario's checks would
/// name the key it overrides).
fn check_flags(opts: &MonteCarloOptions) -> Result<(), LaunchError> {
    use scenario::limits::{self, non_negative_at_most, positive_at_most};
    positive_at_most("--box", opts.box_half_m, limits::MAX_LENGTH_M)?;
    if let Some(r) = opts.rate_hz {
        positive_at_most("--rate", r, limits::MAX_RATE_HZ)?;
    }
    if let Some(v) = opts.max_wheel_speed {
        positive_at_most("--max-wheel-speed", v, limits::MAX_SPEED_MPS)?;
    }
    if let Some(x) = opts.noise_std_m {
        non_negative_at_most("--noise", x, limits::MAX_LENGTH_M)?;
    }
    if let Some(x) = opts.dropout
        && !(0.0..1.0).contains(&x)
    {
        return Err(limits::out_of_range("--dropout", x, "[0, 1)".into()).into());
    }
    if let Some(x) = opts.delay_ticks {
        limits::count_at_most("--delay", x, scenario::models::MAX_DELAY_TICKS)?;
    }
    Ok(())
}

/// Locks `m`; a worker that panicked leaves its data as it was, which is still worth reading.
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// The shared state of the study's worker threads.
struct Study<'a> {
    opts: &'a MonteCarloOptions,
    base: &'a Scenario,
    work: &'a Path,
    /// Runs to do.
    total: usize,
    next: AtomicUsize,
    done: AtomicUsize,
    redraws: AtomicUsize,
    results: Mutex<Vec<RunResult>>,
    failure: Mutex<Option<LaunchError>>,
}

impl Study<'_> {
    /// Takes runs until none is left or one failed; `job` names the worker's domain.
    fn worker(&self, job: usize) {
        loop {
            let k = self.next.fetch_add(1, Ordering::Relaxed);
            if k >= self.total || lock(&self.failure).is_some() {
                return;
            }
            let i = if self.opts.only.is_empty() { k } else { self.opts.only[k] };
            match self.run_one(i, job) {
                Ok(r) => lock(&self.results).push(r),
                Err(e) => {
                    *lock(&self.failure) = Some(e);
                    return;
                }
            }
            self.progress();
        }
    }

    /// Run `i` of the seeded sequence, in a run folder of its own that is removed after.
    fn run_one(&self, i: usize, job: usize) -> Result<RunResult, LaunchError> {
        let n = self.base.robots.len();
        let c = self.base.robot.lookahead_m();
        let (poses, rejected) = draw_poses(self.opts.seed, i, n, self.opts.box_half_m, c);
        self.redraws.fetch_add(rejected, Ordering::Relaxed);
        let mut s = self.base.clone();
        s.name = Some(format!("montecarlo-{i}"));
        for (r, p) in s.robots.iter_mut().zip(&poses) {
            r.pose = *p;
        }
        let sensing_seed = run_sensing_seed(self.base.sensing.seed, self.opts.seed, i);
        s.sensing.seed = sensing_seed;
        let dir = self.work.join(format!("run-{i}"));
        let run_opts = RunOptions {
            mode: Mode::Lockstep,
            out: Some(dir.clone()),
            // "mc" and two numbers of at most 10 and 20 digits: always a valid domain.
            domain: Domain::new(&format!("mc{}-{job}", std::process::id()))
                .unwrap_or_else(|_| Domain::default_domain()),
            quiet: true,
            no_plots: true,
            no_mcap: true,
            ..RunOptions::default()
        };
        let outcome = Plan::from_scenario(s, &run_opts)
            .and_then(|plan| run_plan(&plan))
            .and_then(|o| Ok((o, first_and_last(&dir.join(crate::run_folder::tables::RUN_BIN))?)));
        let _ = std::fs::remove_dir_all(&dir);
        let (o, rec) = outcome?;
        let ends = |f: Option<&crate::run_folder::recording::FrameRecord>| -> Vec<_> {
            f.map(|f| f.robots.iter().map(|r| r.pose).collect()).unwrap_or_default()
        };
        let (first, last) = (ends(rec.0.as_ref()), ends(rec.1.as_ref()));
        let (ds, de) = if n == 3 {
            (orientation(&control_points(&first, c)), orientation(&control_points(&last, c)))
        } else {
            (f64::NAN, f64::NAN)
        };
        Ok(RunResult {
            index: i,
            poses,
            settled: o.summary.settled,
            settling_time_s: o.summary.settling_time_s,
            final_max_error_m: o.summary.final_max_error_m,
            det_start_m2: ds,
            det_end_m2: de,
            flipped: n == 3 && flipped(ds, de),
            max_torque_nm: o.summary.max_torque_nm,
            sensing_seed,
        })
    }

    fn progress(&self) {
        let d = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        if self.opts.progress {
            let width = 40;
            let filled = d * width / self.total.max(1);
            eprint!("\r[{}{}] {d}/{} runs", "#".repeat(filled), " ".repeat(width - filled), self.total);
        }
    }
}

/// The first and the last frame of a recording, read as a stream.
fn first_and_last(bin: &Path) -> Result<(Option<FrameRecord>, Option<FrameRecord>), RecordError> {
    let mut reader = RecordReader::open(bin)?;
    let first = reader.next_frame()?;
    let mut last = None;
    while let Some(f) = reader.next_frame()? {
        last = Some(f);
    }
    // One frame: it is the first and the last.
    let last = last.or_else(|| first.clone());
    Ok((first, last))
}

/// Runs the study; writes `montecarlo.json` and `settling.svg` into `opts.out`.
pub fn run_montecarlo(opts: &MonteCarloOptions) -> Result<MonteCarloReport, LaunchError> {
    let base = base_scenario(opts)?;
    std::fs::create_dir_all(&opts.out)
        .map_err(|source| LaunchError::OutDir { path: opts.out.display().to_string(), source })?;
    let work = tempfile_dir(&opts.out)?;
    let started = std::time::Instant::now();
    let study = Study {
        opts,
        base: &base,
        work: &work,
        total: if opts.only.is_empty() { opts.runs } else { opts.only.len() },
        next: AtomicUsize::new(0),
        done: AtomicUsize::new(0),
        redraws: AtomicUsize::new(0),
        results: Mutex::new(Vec::new()),
        failure: Mutex::new(None),
    };
    std::thread::scope(|scope| {
        for job in 0..opts.jobs().max(1) {
            let study = &study;
            scope.spawn(move || study.worker(job));
        }
    });
    if opts.progress {
        eprintln!();
    }
    let _ = std::fs::remove_dir_all(&work);
    if let Some(e) = lock(&study.failure).take() {
        return Err(e);
    }
    let mut results = std::mem::take(&mut *lock(&study.results));
    results.sort_by_key(|r| r.index);
    let mut times: Vec<u64> =
        results.iter().filter_map(|r| r.settling_time_s).map(|t| (t * 1e6).round() as u64).collect();
    times.sort_unstable();
    let q = |x: f64| (!times.is_empty()).then(|| quantile(&times, x) as f64 / 1e6);
    let mut finals: Vec<u64> = results.iter().map(|r| (r.final_max_error_m * 1e9).round() as u64).collect();
    finals.sort_unstable();
    let report = MonteCarloReport {
        runs: results.len(),
        settled: results.iter().filter(|r| r.settled).count(),
        flips: results.iter().filter(|r| r.flipped).count(),
        settling_time_s: SettleStats { p50: q(0.5), p90: q(0.9), max: times.last().map(|t| *t as f64 / 1e6) },
        seed: opts.seed,
        rate_hz: base.rate_hz,
        max_wheel_speed_mps: base.robot.max_wheel_speed,
        duration_s: base.duration_s,
        box_half_m: opts.box_half_m,
        collinear_threshold_m2: COLLINEAR_THRESHOLD_M2,
        min_separation_m: MIN_SEPARATION_M,
        redraws: study.redraws.load(Ordering::Relaxed),
        plant: base.plant.model.as_str().to_string(),
        noise_std_m: base.sensing.noise_std_m,
        delay_ticks: base.sensing.delay_ticks,
        dropout: base.sensing.dropout,
        final_error_p50_m: (!finals.is_empty()).then(|| quantile(&finals, 0.5) as f64 / 1e9),
        final_error_max_m: finals.last().map(|e| *e as f64 / 1e9),
        max_torque_nm: results.iter().map(|r| r.max_torque_nm).fold(0.0, f64::max),
        wall_s: started.elapsed().as_secs_f64(),
        results,
    };
    let json = serde_json::to_string_pretty(&report)
        .map_err(|source| LaunchError::Report(ReportError::Json { what: "montecarlo.json", source }))?
        + "\n";
    write_atomic(&opts.out.join("montecarlo.json"), json.as_bytes())?;
    histogram(&opts.out.join("settling.svg"), &report, &times)?;
    Ok(report)
}

/// The line `launch montecarlo` prints at the end.
pub fn summary_line(r: &MonteCarloReport) -> String {
    let f = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.2}"));
    format!(
        "{} runs ({} plant, noise {} m, delay {} ticks, dropout {}; {} Hz, v_m = {} m/s, {} s each, starts in ±{} m, {:.0} s): {} settled, {} flips; settling time p50 {} s, p90 {} s, max {} s; final max |e| p50 {} m; max |torque| {:.3} N·m",
        r.runs,
        r.plant,
        r.noise_std_m,
        r.delay_ticks,
        r.dropout,
        r.rate_hz,
        r.max_wheel_speed_mps,
        r.duration_s,
        r.box_half_m,
        r.wall_s,
        r.settled,
        r.flips,
        f(r.settling_time_s.p50),
        f(r.settling_time_s.p90),
        f(r.settling_time_s.max),
        r.final_error_p50_m.map_or("-".to_string(), |v| format!("{v:.4}")),
        r.max_torque_nm
    )
}

/// The `[sensing] seed` of run `index`: each run its own sensor noise, reproducible from the
/// study's seed.
pub fn run_sensing_seed(base: u64, study_seed: u64, index: usize) -> u64 {
    base ^ study_seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ (index as u64).wrapping_mul(0xbf58_476d_1ce4_e5b9)
}

fn tempfile_dir(out: &Path) -> Result<PathBuf, LaunchError> {
    let dir = out.join(format!(".runs-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|source| LaunchError::OutDir { path: dir.display().to_string(), source })?;
    Ok(dir)
}

/// The settling-time histogram, `settling.svg`.
fn histogram(path: &Path, r: &MonteCarloReport, times_us: &[u64]) -> Result<(), LaunchError> {
    use plotters::prelude::*;
    let bins = 30usize;
    let max = times_us.last().map_or(1.0, |t| *t as f64 / 1e6).max(0.1);
    let width = max / bins as f64;
    let mut counts = vec![0usize; bins];
    for t in times_us {
        counts[(((*t as f64 / 1e6) / width) as usize).min(bins - 1)] += 1;
    }
    let mut svg = String::new();
    {
        let e = |err| LaunchError::Report(ReportError::Figure(PlotError::draw(path, err)));
        let root = SVGBackend::with_string(&mut svg, (900, 520)).into_drawing_area();
        root.fill(&WHITE).map_err(e)?;
        let top = counts.iter().copied().max().unwrap_or(1).max(1) as f64 * 1.1;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!(
                    "settling times: {} of {} runs settled, {} flips ({} Hz, v_m = {} m/s)",
                    r.settled, r.runs, r.flips, r.rate_hz, r.max_wheel_speed_mps
                ),
                ("sans-serif", 20),
            )
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..max * 1.02, 0.0..top)
            .map_err(e)?;
        chart.configure_mesh().x_desc("settling time [s]").y_desc("runs").draw().map_err(e)?;
        chart
            .draw_series(counts.iter().enumerate().map(|(k, c)| {
                Rectangle::new(
                    [(k as f64 * width, 0.0), ((k + 1) as f64 * width, *c as f64)],
                    RGBColor(31, 119, 180).mix(0.7).filled(),
                )
            }))
            .map_err(e)?;
    }
    write_atomic(path, svg.as_bytes())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flip_check_on_a_constructed_flip_and_non_flip() {
        let start = [Vector2::new(0.0, 0.0), Vector2::new(1.0, 0.0), Vector2::new(0.0, 1.0)];
        // The same triangle moved and turned keeps its orientation.
        let (s, c) = 2.0f64.sin_cos();
        let turned: Vec<_> =
            start.iter().map(|p| Vector2::new(c * p.x - s * p.y + 3.0, s * p.x + c * p.y - 1.0)).collect();
        // Robot 3 reflected across the edge 1–2: the orientation changes sign.
        let mirrored = [start[0], start[1], Vector2::new(0.0, -1.0)];
        let d0 = orientation(&start);
        assert!((orientation(&turned) - d0).abs() < 1e-12);
        assert!(!flipped(d0, orientation(&turned)));
        assert!(flipped(d0, orientation(&mirrored)));
        assert_eq!(orientation(&mirrored), -d0);
    }

    #[test]
    fn draws_are_reproducible_and_respect_the_thresholds() {
        let (a, _) = draw_poses(7, 3, 3, 4.0, 0.1655);
        let (b, _) = draw_poses(7, 3, 3, 4.0, 0.1655);
        assert_eq!(a, b);
        assert_ne!(a, draw_poses(7, 4, 3, 4.0, 0.1655).0);
        for i in 0..200 {
            let (p, _) = draw_poses(1, i, 3, 4.0, 0.1655);
            let pts: Vec<_> = p.iter().map(|q| control_point(&math::Pose::new(q[0], q[1], q[2]), 0.1655)).collect();
            assert!(orientation(&pts).abs() >= COLLINEAR_THRESHOLD_M2);
            assert!(p.iter().all(|q| q[0].abs() <= 4.0 && q[1].abs() <= 4.0));
        }
    }
}
