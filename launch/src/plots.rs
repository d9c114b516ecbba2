//! The paper's Figure 3 from a recording: `errors.svg` (e_ij(t), Fig. 3a), `trajectories.svg`
//! (paths, robot triangles every 3 s and the centroid, Fig. 3b) and `wheels.svg` (v_L, v_R with
//! the ±v_m limits, Fig. 3c), each also as PNG. Ticks with held or stopped commands show as shaded
//! spans, agent exits and restarts as darker ones.

use crate::files::{WriteError, write_atomic};
use crate::record::{Event, FrameRecord, Recording};
use plotters::coord::Shift;
use plotters::prelude::*;
use shared::messages::plant_to_launch::CommandSource;
use std::path::{Path, PathBuf};

const SIZE: (u32, u32) = (1000, 640);
const TRAJECTORY_SIZE: (u32, u32) = (900, 900);
/// Seconds between the robot triangles of the trajectory plot (as in the paper's Fig. 3b).
const TRIANGLE_EVERY_S: f64 = 3.0;

/// Colour of robot `i` (0-based): red, green, blue as in the paper, then a palette.
pub fn robot_colour(i: usize) -> RGBColor {
    match i {
        0 => RGBColor(214, 39, 40),
        1 => RGBColor(44, 160, 44),
        2 => RGBColor(31, 119, 180),
        _ => {
            let c = Palette99::pick(i + 7).to_rgba();
            RGBColor(c.0, c.1, c.2)
        }
    }
}

/// Colour of edge `k` (0-based, scenario order).
pub fn edge_colour(k: usize) -> RGBColor {
    const C: [RGBColor; 6] = [
        RGBColor(148, 103, 189),
        RGBColor(255, 127, 14),
        RGBColor(23, 190, 207),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(188, 189, 34),
    ];
    if k < C.len() {
        C[k]
    } else {
        let c = Palette99::pick(k).to_rgba();
        RGBColor(c.0, c.1, c.2)
    }
}

const FAULT_SHADE: RGBColor = RGBColor(255, 190, 120);
const RESTART_SHADE: RGBColor = RGBColor(200, 80, 80);

/// Why a figure could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// Plotters failed to draw or to save the figure at `path`.
    #[error("cannot draw the figure {}: {source}", path.display())]
    Draw {
        path: PathBuf,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    #[error(transparent)]
    Write(#[from] WriteError),
}

impl PlotError {
    /// Plotters' error `source` while drawing the figure at `path`.
    pub fn draw<E: std::error::Error + Send + Sync + 'static>(path: &Path, source: DrawingAreaErrorKind<E>) -> Self {
        Self::Draw { path: path.to_path_buf(), source: Box::new(source) }
    }
}

/// What drawing on the backend `DB` fails with.
type DrawError<DB> = DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>;
type DrawResult<DB> = Result<(), DrawError<DB>>;

/// Time spans [t_a, t_b) in which some robot's command was held or stopped, and the ticks at which
/// agents exited or restarted.
fn fault_spans(frames: &[FrameRecord], dt: f64) -> (Vec<(f64, f64)>, Vec<f64>) {
    let mut spans: Vec<(f64, f64)> = Vec::new();
    for f in frames {
        if f.robots.iter().any(|r| r.source() != CommandSource::Fresh) {
            match spans.last_mut() {
                Some(last) if (last.1 - f.time_s).abs() < dt * 0.5 => last.1 = f.time_s + dt,
                _ => spans.push((f.time_s, f.time_s + dt)),
            }
        }
    }
    let restarts = frames
        .iter()
        .filter(|f| f.events.iter().any(|e| matches!(e, Event::AgentRestarted { .. } | Event::AgentExited { .. })))
        .map(|f| f.time_s)
        .collect();
    (spans, restarts)
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-3);
    (lo - pad, hi + pad)
}

fn draw_shades<DB: DrawingBackend>(
    chart: &mut ChartContext<
        '_,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    frames: &[FrameRecord],
    dt: f64,
    y: (f64, f64),
) -> DrawResult<DB> {
    let (spans, restarts) = fault_spans(frames, dt);
    if !spans.is_empty() {
        chart
            .draw_series(
                spans.iter().map(|&(a, b)| Rectangle::new([(a, y.0), (b, y.1)], FAULT_SHADE.mix(0.35).filled())),
            )
            ?
            .label("held or stopped command")
            .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 20, y + 5)], FAULT_SHADE.mix(0.35).filled()));
    }
    if !restarts.is_empty() {
        chart
            .draw_series(
                restarts.iter().map(|&t| Rectangle::new([(t, y.0), (t + dt, y.1)], RESTART_SHADE.mix(0.5).filled())),
            )
            ?
            .label("agent exit or restart")
            .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 20, y + 5)], RESTART_SHADE.mix(0.5).filled()));
    }
    Ok(())
}

fn title(rec: &Recording, what: &str) -> String {
    format!("{}: {what} ({} mode)", rec.header.scenario.name(), rec.header.mode.as_str())
}

/// Draws the legend (upper right) and writes the figure out.
fn finish<'a, DB: DrawingBackend + 'a, X: Ranged, Y: Ranged>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    root: &DrawingArea<DB, Shift>,
) -> DrawResult<DB> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        ?;
    root.present()
}

type TimeChart<'a, DB> =
    ChartContext<'a, DB, Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>>;

/// A chart over the run's time with its title, axes and the shaded fault spans.
fn time_chart<'a, DB: DrawingBackend>(
    root: &'a DrawingArea<DB, Shift>,
    rec: &Recording,
    what: &str,
    y_desc: &str,
    t_end: f64,
    y: (f64, f64),
) -> Result<TimeChart<'a, DB>, DrawError<DB>> {
    let mut chart = ChartBuilder::on(root)
        .caption(title(rec, what), ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..t_end, y.0..y.1)
        ?;
    chart
        .configure_mesh()
        .light_line_style(RGBColor(238, 238, 238))
        .x_desc("time t [s]")
        .y_desc(y_desc)
        .draw()
        ?;
    draw_shades(&mut chart, &rec.frames, rec.header.scenario.dt_s(), y)?;
    Ok(chart)
}

fn draw_errors<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, rec: &Recording) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let frames = &rec.frames;
    let dt = rec.header.scenario.dt_s();
    let t_end = frames.last().map_or(1.0, |f| f.time_s + dt);
    let y = range(frames.iter().flat_map(|f| f.edges.iter().map(|e| e.error_m)).chain([0.0]));
    let mut chart = time_chart(root, rec, "formation separation errors e_ij(t)", "separation error [m]", t_end, y)?;
    let edges = frames.first().map_or(0, |f| f.edges.len());
    for k in 0..edges {
        let colour = edge_colour(k);
        let (i, j) = (frames[0].edges[k].i, frames[0].edges[k].j);
        chart
            .draw_series(LineSeries::new(frames.iter().map(|f| (f.time_s, f.edges[k].error_m)), colour.stroke_width(2)))
            ?
            .label(format!("e_{i}{j}"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
    }
    finish(&mut chart, root)
}

fn draw_wheels<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, rec: &Recording) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let frames = &rec.frames;
    let dt = rec.header.scenario.dt_s();
    let vm = rec.header.scenario.robot.max_wheel_speed;
    let t_end = frames.last().map_or(1.0, |f| f.time_s + dt);
    let y = range(
        frames
            .iter()
            .flat_map(|f| f.robots.iter().flat_map(|r| [r.applied.left_mps, r.applied.right_mps]))
            .chain([vm, -vm]),
    );
    let dynamic = rec.header.scenario.plant.model == shared::scenario::PlantModel::Dynamic;
    let title = if dynamic {
        "wheel speeds v_L, v_R: actual (thick), commanded (thin)"
    } else {
        "wheel speeds v_L, v_R (kinematic plant: actual = commanded)"
    };
    let mut chart = time_chart(root, rec, title, "wheel speed [m/s]", t_end, y)?;
    for (sign, name) in [(1.0, "+v_m"), (-1.0, "-v_m")] {
        let s = chart
            .draw_series(DashedLineSeries::new([(0.0, sign * vm), (t_end, sign * vm)], 8, 6, BLACK.stroke_width(1)))
            ?;
        if sign > 0.0 {
            s.label(format!("{name}, -v_m = ±{vm} m/s"))
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(1)));
        }
    }
    let n = frames.first().map_or(0, |f| f.robots.len());
    for i in 0..n {
        let colour = robot_colour(i);
        if dynamic {
            // The commands, thin and pale under the wheels' actual speeds.
            for side in [0, 1] {
                let speed = |f: &FrameRecord| {
                    let a = f.robots[i].applied;
                    if side == 0 { a.left_mps } else { a.right_mps }
                };
                chart.draw_series(LineSeries::new(
                    frames.iter().map(|f| (f.time_s, speed(f))),
                    colour.mix(0.5).stroke_width(1),
                ))?;
            }
        }
        chart
            .draw_series(LineSeries::new(
                frames.iter().map(|f| (f.time_s, f.robots[i].wheels.left_mps)),
                colour.stroke_width(2),
            ))
            ?
            .label(format!("robot {} v_L", i + 1))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
        chart
            .draw_series(DashedLineSeries::new(
                frames.iter().map(|f| (f.time_s, f.robots[i].wheels.right_mps)),
                6,
                4,
                colour.stroke_width(2),
            ))
            ?
            .label(format!("robot {} v_R (dashed)", i + 1))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 8, y)], colour.stroke_width(2)));
    }
    finish(&mut chart, root)
}

/// A triangle pointing along the robot's heading, around its axle mid-point, m.
fn robot_triangle(x: f64, y: f64, theta: f64, size: f64) -> Vec<(f64, f64)> {
    let (s, c) = theta.sin_cos();
    let p = |fx: f64, fy: f64| (x + fx * c - fy * s, y + fx * s + fy * c);
    vec![p(size, 0.0), p(-0.6 * size, 0.55 * size), p(-0.6 * size, -0.55 * size)]
}

fn draw_trajectories<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, rec: &Recording) -> DrawResult<DB> {
    let frames = &rec.frames;
    let n = frames.first().map_or(0, |f| f.robots.len());
    let xs = range(frames.iter().flat_map(|f| f.robots.iter().map(|r| r.pose.x_m)));
    let ys = range(frames.iter().flat_map(|f| f.robots.iter().map(|r| r.pose.y_m)));
    let build = |xr: (f64, f64), yr: (f64, f64)| {
        ChartBuilder::on(root)
            .caption(title(rec, "trajectories"), ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
    };
    // Equal scales on both axes: measure the plotting area, then widen the narrower range.
    root.fill(&WHITE)?;
    let (pw, ph) = build(xs, ys)?.plotting_area().dim_in_pixel();
    let m_per_px = ((xs.1 - xs.0) / pw as f64).max((ys.1 - ys.0) / ph as f64);
    let (cx, cy) = (0.5 * (xs.0 + xs.1), 0.5 * (ys.0 + ys.1));
    let (hx, hy) = (0.5 * m_per_px * pw as f64, 0.5 * m_per_px * ph as f64);
    root.fill(&WHITE)?;
    let mut chart = build((cx - hx, cx + hx), (cy - hy, cy + hy))?;
    chart
        .configure_mesh()
        .light_line_style(RGBColor(238, 238, 238))
        .x_desc("x [m]")
        .y_desc("y [m]")
        .draw()
        ?;

    let dt = rec.header.scenario.dt_s();
    let every = ((TRIANGLE_EVERY_S / dt).round() as usize).max(1);
    let size = 0.25 * rec.header.scenario.robot.axle_track / 0.331;
    for i in 0..n {
        let colour = robot_colour(i);
        chart
            .draw_series(LineSeries::new(
                frames.iter().map(|f| (f.robots[i].pose.x_m, f.robots[i].pose.y_m)),
                colour.stroke_width(2),
            ))
            ?
            .label(format!("robot {}", i + 1))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
        chart
            .draw_series(frames.iter().step_by(every).map(|f| {
                let p = f.robots[i].pose;
                Polygon::new(robot_triangle(p.x_m, p.y_m, p.theta_rad, size), colour.mix(0.8).filled())
            }))
            ?;
    }
    // The formation triangle (robots joined in order) and the centroid, every 3 s.
    chart
        .draw_series(frames.iter().step_by(every).map(|f| {
            let mut pts: Vec<_> = f.robots.iter().map(|r| (r.pose.x_m, r.pose.y_m)).collect();
            pts.push(pts[0]);
            PathElement::new(pts, BLACK.mix(0.35).stroke_width(1))
        }))
        ?;
    let centroid = |f: &FrameRecord| {
        let k = f.robots.len().max(1) as f64;
        (f.robots.iter().map(|r| r.pose.x_m).sum::<f64>() / k, f.robots.iter().map(|r| r.pose.y_m).sum::<f64>() / k)
    };
    chart
        .draw_series(LineSeries::new(frames.iter().map(centroid), BLACK.stroke_width(2)))
        ?
        .label("centroid")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    chart.draw_series(frames.iter().step_by(every).map(|f| Circle::new(centroid(f), 5, BLACK.filled())))?;
    finish(&mut chart, root)
}

#[derive(Debug, Clone, Copy)]
enum Figure {
    Errors,
    Trajectories,
    Wheels,
}

impl Figure {
    fn name(self) -> &'static str {
        match self {
            Figure::Errors => "errors",
            Figure::Trajectories => "trajectories",
            Figure::Wheels => "wheels",
        }
    }

    fn size(self) -> (u32, u32) {
        match self {
            Figure::Trajectories => TRAJECTORY_SIZE,
            _ => SIZE,
        }
    }

    fn draw<DB: DrawingBackend>(self, root: &DrawingArea<DB, Shift>, rec: &Recording) -> DrawResult<DB> {
        match self {
            Figure::Errors => draw_errors(root, rec),
            Figure::Trajectories => draw_trajectories(root, rec),
            Figure::Wheels => draw_wheels(root, rec),
        }
    }
}

/// Draws `fig` as SVG (into a string, written atomically) and as PNG (into a temporary file,
/// renamed into place).
fn render(dir: &Path, fig: Figure, rec: &Recording) -> Result<(), PlotError> {
    let name = fig.name();
    let svg_path = dir.join(format!("{name}.svg"));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, fig.size()).into_drawing_area();
        fig.draw(&root, rec).map_err(|e| PlotError::draw(&svg_path, e))?;
    }
    write_atomic(&svg_path, svg.as_bytes())?;
    let png = dir.join(format!("{name}.png"));
    let tmp = dir.join(format!(".{name}.tmp-{}.png", std::process::id()));
    let drawn = {
        let root = BitMapBackend::new(&tmp, fig.size()).into_drawing_area();
        fig.draw(&root, rec)
    };
    if let Err(e) = drawn {
        let _ = std::fs::remove_file(&tmp);
        return Err(PlotError::draw(&png, e));
    }
    std::fs::rename(&tmp, &png).map_err(|source| {
        let _ = std::fs::remove_file(&tmp);
        PlotError::Write(WriteError { path: png.clone(), source })
    })
}

/// Writes the three figures (SVG and PNG) of `rec` into `dir`.
pub fn write_plots(dir: &Path, rec: &Recording) -> Result<(), PlotError> {
    if rec.frames.is_empty() {
        return Ok(());
    }
    for fig in [Figure::Errors, Figure::Trajectories, Figure::Wheels] {
        render(dir, fig, rec)?;
    }
    Ok(())
}
