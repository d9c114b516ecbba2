//! `bench.svg`: the cycle's latency distribution on each transport (left) and the payload sweep's
//! medians (right).

use crate::report::{BenchReport, PayloadPoint};
use launch::report::{ReportError, write_atomic};
use launch::run_folder::figures::PlotError;
use plotters::prelude::*;
use std::path::Path;

fn colour(t: &str) -> RGBColor {
    match t {
        "iceoryx2" => RGBColor(31, 119, 180),
        "iceoryx2_futex" => RGBColor(44, 160, 44),
        "futex_floor" => RGBColor(148, 103, 189),
        "baseline" => RGBColor(214, 39, 40),
        _ => RGBColor(90, 90, 90),
    }
}

/// What drawing on the SVG backend fails with.
type DrawError = DrawingAreaErrorKind<std::io::Error>;

fn draw(svg: &mut String, r: &BenchReport, cycles: &[(&str, &[u64])]) -> Result<(), DrawError> {
    let root = SVGBackend::with_string(svg, (1300, 560)).into_drawing_area();
    root.fill(&WHITE)?;
    let (left, right) = root.split_horizontally(680);

    let all = cycles.iter().flat_map(|(_, v)| v.iter().copied());
    let (lo, hi) = all.fold((u64::MAX, 0), |(lo, hi), v| (lo.min(v), hi.max(v)));
    let (lo, hi) = ((lo.max(1) as f64 / 1000.0) * 0.8, (hi.max(2) as f64 / 1000.0) * 1.2);
    let mut chart = ChartBuilder::on(&left)
        .caption(format!("lockstep cycle, {} robots: latency distribution", r.robots), ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d((lo..hi).log_scale(), 0.0..100.0)?;
    chart
        .configure_mesh()
        .light_line_style(RGBColor(238, 238, 238))
        .x_desc("cycle latency [µs] (log)")
        .y_desc("cycles at or below [%]")
        .draw()?;
    for (name, sorted) in cycles {
        let n = sorted.len().max(1);
        let step = (n / 600).max(1);
        let pts =
            (0..n).step_by(step).chain([n - 1]).map(|i| (sorted[i] as f64 / 1000.0, 100.0 * (i + 1) as f64 / n as f64));
        let c = colour(name);
        let p50 = r.cycle[*name].latency.p50_us;
        chart
            .draw_series(LineSeries::new(pts, c.stroke_width(2)))?
            .label(format!("{name} (p50 {p50:.1} µs)"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .border_style(BLACK)
        .background_style(WHITE)
        .draw()?;

    let bytes: Vec<f64> = r.payload.iter().map(|p| p.bytes as f64).collect();
    let lat =
        r.payload.iter().flat_map(|p| [p.iceoryx2.p50_us, p.baseline.p50_us, p.iceoryx2.p99_us, p.baseline.p99_us]);
    let (ylo, yhi) = lat.fold((f64::INFINITY, 0.0f64), |(lo, hi), v| (lo.min(v), hi.max(v)));
    let (xlo, xhi) = (bytes.first().copied().unwrap_or(64.0) * 0.7, bytes.last().copied().unwrap_or(4e6) * 1.4);
    let mut chart = ChartBuilder::on(&right)
        .caption("payload sweep, one hop: p50 (solid) and p99 (dashed)", ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d((xlo..xhi).log_scale(), ((ylo.max(0.1)) * 0.7..yhi * 1.4).log_scale())?;
    chart
        .configure_mesh()
        .light_line_style(RGBColor(238, 238, 238))
        .x_desc("payload [bytes] (log)")
        .y_desc("latency [µs] (log)")
        .draw()?;
    for name in ["iceoryx2", "baseline"] {
        let c = colour(name);
        let pick = |p: &PayloadPoint, q99: bool| {
            let s = if name == "iceoryx2" { &p.iceoryx2 } else { &p.baseline };
            (p.bytes as f64, if q99 { s.p99_us } else { s.p50_us })
        };
        chart
            .draw_series(LineSeries::new(r.payload.iter().map(|p| pick(p, false)), c.stroke_width(2)))?
            .label(name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        chart.draw_series(DashedLineSeries::new(r.payload.iter().map(|p| pick(p, true)), 6, 4, c.stroke_width(1)))?;
        chart.draw_series(r.payload.iter().map(|p| Circle::new(pick(p, false), 4, c.filled())))?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .border_style(BLACK)
        .background_style(WHITE)
        .draw()?;
    root.present()
}

/// Writes the figure; `cycles` are the sorted cycle latencies of each transport, ns.
pub fn write(path: &Path, r: &BenchReport, cycles: &[(&str, &[u64])]) -> Result<(), ReportError> {
    let mut svg = String::new();
    draw(&mut svg, r, cycles).map_err(|e| PlotError::draw(path, e))?;
    write_atomic(path, svg.as_bytes())
}
