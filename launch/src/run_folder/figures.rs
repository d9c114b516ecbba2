//! The paper's Figure 3 from a recording: `errors.svg` (e_ij(t), Fig. 3a), `trajectories.svg`
//! (paths, robot triangles every 3 s and the centroid, Fig. 3b) and `wheels.svg` (v_L, v_R with
//! the ±v_m limits, Fig. 3c), each also as PNG. Ticks with held or stopped commands show as shaded
//! spans, agent exits and restarts as darker ones. Drawn from a [`FigureData`]: bounded series, so
//! that a figure of a long run costs what one of a short run does.

use crate::run_folder::atomic::{WriteError, write_atomic};
use crate::run_folder::series::FigureData;
use messages::Pose;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters_backend::DrawingErrorKind;
use plotters_bitmap::BitMapBackendError;
use std::path::{Path, PathBuf};

const SIZE: (u32, u32) = (1000, 640);
const TRAJECTORY_SIZE: (u32, u32) = (900, 900);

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

    /// The bitmap backend's error while drawing or saving the PNG at `path`: a file that could
    /// not be written names its I/O error, anything else says what failed in words.
    pub fn png(path: &Path, source: DrawingAreaErrorKind<BitMapBackendError>) -> Self {
        let path = path.to_path_buf();
        let backend = match source {
            DrawingAreaErrorKind::BackendError(DrawingErrorKind::DrawingError(e)) => e,
            other => return Self::Draw { path, source: Box::new(other) },
        };
        match backend {
            BitMapBackendError::IOError(source) => Self::Write(WriteError { path, source }),
            BitMapBackendError::InvalidBuffer => Self::Draw { path, source: Box::new(BitmapError::InvalidBuffer) },
        }
    }
}

/// What the bitmap backend failed at, in words (its own `Display` is its `Debug`).
#[derive(Debug, thiserror::Error)]
pub enum BitmapError {
    #[error("the pixel buffer does not fit the figure's size")]
    InvalidBuffer,
    #[error("cannot encode the PNG: {0}")]
    Encode(#[source] png::EncodingError),
}

/// What drawing on the backend `DB` fails with.
type DrawError<DB> = DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>;
type DrawResult<DB> = Result<(), DrawError<DB>>;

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
    data: &FigureData,
    y: (f64, f64),
) -> DrawResult<DB> {
    let (spans, restarts, width) = (&data.fault_spans, &data.restarts, data.restart_width_s);
    if !spans.is_empty() {
        chart
            .draw_series(
                spans.iter().map(|&(a, b)| Rectangle::new([(a, y.0), (b, y.1)], FAULT_SHADE.mix(0.35).filled())),
            )?
            .label("held or stopped command")
            .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 20, y + 5)], FAULT_SHADE.mix(0.35).filled()));
    }
    if !restarts.is_empty() {
        chart
            .draw_series(
                restarts.iter().map(|&t| Rectangle::new([(t, y.0), (t + width, y.1)], RESTART_SHADE.mix(0.5).filled())),
            )?
            .label("agent exit or restart")
            .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 20, y + 5)], RESTART_SHADE.mix(0.5).filled()));
    }
    Ok(())
}

fn title(data: &FigureData, what: &str) -> String {
    format!("{}: {what} ({} mode)", data.name, data.mode)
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
        .draw()?;
    root.present()
}

type TimeChart<'a, DB> =
    ChartContext<'a, DB, Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>>;

/// A chart over the run's time with its title, axes and the shaded fault spans.
fn time_chart<'a, DB: DrawingBackend>(
    root: &'a DrawingArea<DB, Shift>,
    data: &FigureData,
    what: &str,
    y_desc: &str,
    t_end: f64,
    y: (f64, f64),
) -> Result<TimeChart<'a, DB>, DrawError<DB>> {
    let mut chart = ChartBuilder::on(root)
        .caption(title(data, what), ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..t_end, y.0..y.1)?;
    chart.configure_mesh().light_line_style(RGBColor(238, 238, 238)).x_desc("time t [s]").y_desc(y_desc).draw()?;
    draw_shades(&mut chart, data, y)?;
    Ok(chart)
}

/// The y values of lines.
fn ys(lines: &[Vec<(f64, f64)>]) -> impl Iterator<Item = f64> + '_ {
    lines.iter().flatten().map(|p| p.1)
}

fn draw_errors<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, data: &FigureData) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let t_end = data.t_end_s;
    let y = range(ys(&data.errors).chain([0.0]));
    let mut chart = time_chart(root, data, "formation separation errors e_ij(t)", "separation error [m]", t_end, y)?;
    for (k, (&(i, j), line)) in data.edges.iter().zip(&data.errors).enumerate() {
        let colour = edge_colour(k);
        chart
            .draw_series(LineSeries::new(line.iter().copied(), colour.stroke_width(2)))?
            .label(format!("e_{i}{j}"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
    }
    finish(&mut chart, root)
}

fn draw_wheels<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, data: &FigureData) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let vm = data.max_wheel_speed_mps;
    let t_end = data.t_end_s;
    let y = range(
        ys(&data.left)
            .chain(ys(&data.right))
            .chain(ys(&data.command_left))
            .chain(ys(&data.command_right))
            .chain([vm, -vm]),
    );
    let title = if data.dynamic {
        "wheel speeds v_L, v_R: actual (thick), commanded (thin)"
    } else {
        "wheel speeds v_L, v_R (kinematic plant: actual = commanded)"
    };
    let mut chart = time_chart(root, data, title, "wheel speed [m/s]", t_end, y)?;
    for (sign, name) in [(1.0, "+v_m"), (-1.0, "-v_m")] {
        let s = chart.draw_series(DashedLineSeries::new(
            [(0.0, sign * vm), (t_end, sign * vm)],
            8,
            6,
            BLACK.stroke_width(1),
        ))?;
        if sign > 0.0 {
            s.label(format!("{name}, -v_m = ±{vm} m/s"))
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(1)));
        }
    }
    for (i, (left, right)) in data.left.iter().zip(&data.right).enumerate() {
        let colour = robot_colour(i);
        if data.dynamic {
            // The commands, thin and pale under the wheels' actual speeds.
            for line in [&data.command_left[i], &data.command_right[i]] {
                chart.draw_series(LineSeries::new(line.iter().copied(), colour.mix(0.5).stroke_width(1)))?;
            }
        }
        chart
            .draw_series(LineSeries::new(left.iter().copied(), colour.stroke_width(2)))?
            .label(format!("robot {} v_L", i + 1))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
        chart
            .draw_series(DashedLineSeries::new(right.iter().copied(), 6, 4, colour.stroke_width(2)))?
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

/// The centroid of the robots' axle mid-points, m.
fn centroid(poses: &[Pose]) -> (f64, f64) {
    let k = poses.len().max(1) as f64;
    (poses.iter().map(|p| p.x_m).sum::<f64>() / k, poses.iter().map(|p| p.y_m).sum::<f64>() / k)
}

fn draw_trajectories<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, data: &FigureData) -> DrawResult<DB> {
    let xs = range(data.paths.iter().flatten().map(|p| p.0));
    let ys = range(data.paths.iter().flatten().map(|p| p.1));
    let build = |xr: (f64, f64), yr: (f64, f64)| {
        ChartBuilder::on(root)
            .caption(title(data, "trajectories"), ("sans-serif", 22))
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
    chart.configure_mesh().light_line_style(RGBColor(238, 238, 238)).x_desc("x [m]").y_desc("y [m]").draw()?;

    let size = 0.25 * data.axle_track_m / 0.331;
    for (i, path) in data.paths.iter().enumerate() {
        let colour = robot_colour(i);
        chart
            .draw_series(LineSeries::new(path.iter().copied(), colour.stroke_width(2)))?
            .label(format!("robot {}", i + 1))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
        chart.draw_series(
            data.markers
                .iter()
                .filter_map(|m| m.get(i))
                .map(|p| Polygon::new(robot_triangle(p.x_m, p.y_m, p.theta_rad, size), colour.mix(0.8).filled())),
        )?;
    }
    // The formation triangle (robots joined in order) and the centroid, every 3 s.
    chart.draw_series(data.markers.iter().filter(|m| !m.is_empty()).map(|m| {
        let mut pts: Vec<_> = m.iter().map(|p| (p.x_m, p.y_m)).collect();
        pts.push(pts[0]);
        PathElement::new(pts, BLACK.mix(0.35).stroke_width(1))
    }))?;
    chart
        .draw_series(LineSeries::new(data.centroid.iter().copied(), BLACK.stroke_width(2)))?
        .label("centroid")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    chart.draw_series(data.markers.iter().map(|m| Circle::new(centroid(m), 5, BLACK.filled())))?;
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

    fn draw<DB: DrawingBackend>(self, root: &DrawingArea<DB, Shift>, data: &FigureData) -> DrawResult<DB> {
        match self {
            Figure::Errors => draw_errors(root, data),
            Figure::Trajectories => draw_trajectories(root, data),
            Figure::Wheels => draw_wheels(root, data),
        }
    }
}

/// Draws `fig` as SVG, into a string written atomically.
fn render_svg(dir: &Path, fig: Figure, data: &FigureData) -> Result<(), PlotError> {
    let path = dir.join(format!("{}.svg", fig.name()));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, fig.size()).into_drawing_area();
        fig.draw(&root, data).map_err(|e| PlotError::draw(&path, e))?;
    }
    Ok(write_atomic(&path, svg.as_bytes())?)
}

/// Draws `fig` as PNG: into a pixel buffer, encoded in memory and written atomically (never by
/// the image library straight to a path, which would follow a link planted there).
fn render_png(dir: &Path, fig: Figure, data: &FigureData) -> Result<(), PlotError> {
    let png = dir.join(format!("{}.png", fig.name()));
    let (w, h) = fig.size();
    let mut pixels = vec![0u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, (w, h)).into_drawing_area();
        fig.draw(&root, data).map_err(|e| PlotError::png(&png, e))?;
        root.present().map_err(|e| PlotError::png(&png, e))?;
    }
    let bytes = encode_png(&pixels, w, h)
        .map_err(|e| PlotError::Draw { path: png.clone(), source: Box::new(BitmapError::Encode(e)) })?;
    Ok(write_atomic(&png, &bytes)?)
}

/// `pixels` (RGB, 8 bits a channel, `w` × `h`) as the bytes of a PNG file.
fn encode_png(pixels: &[u8], w: u32, h: u32) -> Result<Vec<u8>, png::EncodingError> {
    let mut bytes = Vec::new();
    let mut encoder = png::Encoder::new(&mut bytes, w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(pixels)?;
    writer.finish()?;
    Ok(bytes)
}

/// Writes the three figures, SVG then PNG each, into `dir`: every one is tried; the ones that
/// could not be made are returned, in order.
pub fn write_plots(dir: &Path, data: &FigureData) -> Vec<PlotError> {
    let mut failed = Vec::new();
    if data.frames == 0 {
        return failed;
    }
    for fig in [Figure::Errors, Figure::Trajectories, Figure::Wheels] {
        failed.extend(render_svg(dir, fig, data).err());
        failed.extend(render_png(dir, fig, data).err());
    }
    failed
}

#[cfg(test)]
mod tests {
    use super::*;

    fn backend(e: BitMapBackendError) -> DrawingAreaErrorKind<BitMapBackendError> {
        DrawingAreaErrorKind::BackendError(DrawingErrorKind::DrawingError(e))
    }

    #[test]
    fn pixels_become_a_png_of_their_size_that_decodes_to_them() {
        let pixels = [255, 0, 0, 0, 255, 0, 0, 0, 255, 10, 20, 30, 40, 50, 60, 70, 80, 90];
        let bytes = encode_png(&pixels, 3, 2).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        let mut reader = png::Decoder::new(std::io::Cursor::new(bytes)).read_info().unwrap();
        let mut out = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut out).unwrap();
        assert_eq!((info.width, info.height, info.color_type), (3, 2, png::ColorType::Rgb));
        assert_eq!(&out[..info.buffer_size()], &pixels);
        // A buffer that does not fit the size is refused, not padded.
        assert!(encode_png(&pixels[1..], 3, 2).is_err());
    }

    #[test]
    fn png_errors_read_as_sentences_naming_the_file() {
        let path = Path::new("/run/errors.png");
        let full = || std::io::Error::from_raw_os_error(libc::ENOSPC);
        let direct = PlotError::png(path, backend(BitMapBackendError::IOError(full())));
        assert_eq!(direct.to_string(), "cannot write /run/errors.png: no space left on device");
        let odd = PlotError::png(path, backend(BitMapBackendError::InvalidBuffer));
        assert_eq!(
            odd.to_string(),
            "cannot draw the figure /run/errors.png: the pixel buffer does not fit the figure's size"
        );
    }
}
