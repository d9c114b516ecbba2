//! The figures of a run (the paper's Fig. 3): they exist, are well-formed SVG, and hold one series
//! per edge or robot with one point per tick, checked through the SVG's structure; PNGs beside them.

use launch::run_folder::figures::{edge_colour, robot_colour};
use launch::run_folder::recording::read_recording;
use std::path::Path;
use std::time::Duration;
use tests::*;

fn hex(c: plotters::style::RGBColor) -> String {
    format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2)
}

struct Svg {
    /// (stroke colour, number of points) of every polyline.
    polylines: Vec<(String, usize)>,
    texts: Vec<String>,
    rect_fills: Vec<String>,
}

fn parse(path: &Path) -> Svg {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let doc =
        roxmltree::Document::parse(&text).unwrap_or_else(|e| panic!("{} is not well-formed: {e}", path.display()));
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    let mut svg = Svg { polylines: Vec::new(), texts: Vec::new(), rect_fills: Vec::new() };
    for n in doc.descendants() {
        match n.tag_name().name() {
            "polyline" => svg.polylines.push((
                n.attribute("stroke").unwrap_or_default().to_string(),
                n.attribute("points").unwrap_or_default().split_whitespace().count(),
            )),
            "text" => svg.texts.push(n.text().unwrap_or_default().trim().to_string()),
            "rect" => svg.rect_fills.push(n.attribute("fill").unwrap_or_default().to_string()),
            _ => {}
        }
    }
    svg
}

impl Svg {
    /// The series of colour `c`: polylines of that colour with more than a legend's two points.
    fn series(&self, c: &str) -> Vec<usize> {
        self.polylines.iter().filter(|(s, n)| s == c && *n > 2).map(|(_, n)| *n).collect()
    }

    fn has_text(&self, t: &str) -> bool {
        self.texts.iter().any(|x| x.contains(t))
    }
}

fn check_figures(dir: &Path, ticks: usize, faults: bool) {
    let name = "paper-section-4";
    let errors = parse(&dir.join("errors.svg"));
    for (k, label) in ["e_12", "e_23", "e_13"].iter().enumerate() {
        assert_eq!(errors.series(&hex(edge_colour(k))), vec![ticks], "errors.svg: the series of {label}");
        assert!(errors.has_text(label), "errors.svg: legend {label}");
    }
    assert!(errors.has_text(name) && errors.has_text("time t [s]") && errors.has_text("separation error [m]"));

    let traj = parse(&dir.join("trajectories.svg"));
    for i in 0..3 {
        assert_eq!(traj.series(&hex(robot_colour(i))), vec![ticks], "trajectories.svg: robot {}", i + 1);
        assert!(traj.has_text(&format!("robot {}", i + 1)));
    }
    assert_eq!(traj.series("#000000").iter().filter(|n| **n == ticks).count(), 1, "the centroid's path");
    assert!(traj.has_text("centroid") && traj.has_text("x [m]") && traj.has_text("y [m]") && traj.has_text(name));

    let wheels = parse(&dir.join("wheels.svg"));
    for i in 0..3 {
        // v_L solid (one polyline of every tick); v_R dashed (many short pieces).
        assert_eq!(wheels.series(&hex(robot_colour(i))).iter().filter(|n| **n == ticks).count(), 1);
        assert!(wheels.has_text(&format!("robot {} v_L", i + 1)) && wheels.has_text(&format!("robot {} v_R", i + 1)));
    }
    assert!(wheels.has_text("±0.7 m/s") && wheels.has_text("wheel speed [m/s]"));

    let shaded = errors.rect_fills.iter().any(|f| f == "#FFBE78");
    assert_eq!(shaded, faults, "shaded spans for held or stopped commands");
    assert_eq!(errors.has_text("held or stopped command"), faults);

    for f in ["errors.png", "trajectories.png", "wheels.png"] {
        let bytes = std::fs::read(dir.join(f)).unwrap();
        assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n") && bytes.len() > 10_000, "{f}");
    }
}

#[test]
fn a_run_draws_the_three_figures() {
    let domain = unique_domain("figs");
    let tmp = tempfile::tempdir().unwrap();
    let f = launch(
        &["--mode", "lockstep", "--quiet", "--out", tmp.path().to_str().unwrap()],
        &domain,
        Duration::from_secs(120),
    );
    assert!(f.status.success(), "{}", f.stderr);
    assert_domain_clean(&domain);
    check_figures(tmp.path(), 401, false);

    // With a fault the held and stopped ticks show as shaded spans.
    let domain = unique_domain("figsfault");
    let tmp = tempfile::tempdir().unwrap();
    let f = launch(
        &["--mode", "lockstep", "--quiet", "--duration", "10", "--kill", "1@50", "--out", tmp.path().to_str().unwrap()],
        &domain,
        Duration::from_secs(120),
    );
    assert!(f.status.success(), "{}", f.stderr);
    assert_domain_clean(&domain);
    check_figures(tmp.path(), 201, true);
}

#[test]
fn no_plots_skips_them_and_report_draws_them_from_a_truncated_recording() {
    let domain = unique_domain("noplots");
    let tmp = tempfile::tempdir().unwrap();
    let f = launch(
        &["--mode", "lockstep", "--quiet", "--no-plots", "--out", tmp.path().to_str().unwrap()],
        &domain,
        Duration::from_secs(120),
    );
    assert!(f.status.success(), "{}", f.stderr);
    assert_domain_clean(&domain);
    assert!(!tmp.path().join("errors.svg").exists());

    let bin = tmp.path().join("run.bin");
    let full = std::fs::read(&bin).unwrap();
    std::fs::write(&bin, &full[..full.len() / 2]).unwrap();
    let frames = read_recording(&bin).unwrap().frames.len();
    assert!(frames > 50 && frames < 401);
    let r = report(tmp.path());
    assert!(r.status.success(), "{}", r.stderr);
    check_figures(tmp.path(), frames, false);
    // And `report --no-plots` leaves them alone.
    for f in ["errors.svg", "trajectories.svg", "wheels.svg"] {
        std::fs::remove_file(tmp.path().join(f)).unwrap();
    }
    let mut cmd = std::process::Command::new(bin_dir().join("launch"));
    cmd.arg("report").arg("--no-plots").arg(tmp.path());
    let r = Watched::spawn(cmd, "launch report --no-plots").wait(Duration::from_secs(60));
    assert!(r.status.success(), "{}", r.stderr);
    assert!(!tmp.path().join("errors.svg").exists());
}
