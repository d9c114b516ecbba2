//! `/formation` (pure): the 3D scene of one tick as a `foxglove.SceneUpdate`: each robot's body
//! with an arrow along its heading to its control point, the control points, the formation's edges
//! coloured by |e_ij|, and the desired shape placed on the control points' centroid at its best
//! rotation.

use super::encode::{WORLD_FRAME, timestamp, yaw_quaternion};
use crate::run_folder::recording::FrameRecord;
use foxglove::messages::{
    ArrowPrimitive, Color, CubePrimitive, LinePrimitive, Point3, Pose, Quaternion, SceneEntity, SceneUpdate,
    SpherePrimitive, TextPrimitive, Vector3, line_primitive,
};
use math::kinematics::control_point;
use math::rigidity;
use nalgebra::Vector2;
use scenario::Scenario;

/// What the scene needs of the scenario, computed once.
#[derive(Debug, Clone)]
pub struct SceneBuilder {
    /// c, m: axle mid-point to control point.
    lookahead_m: f64,
    axle_track_m: f64,
    /// Edges on 0-based robot indices.
    edges: Vec<(usize, usize)>,
    /// The desired control-point positions (any placement), if they can be had.
    shape: Option<Vec<Vector2<f64>>>,
    /// Below this |e_ij| an edge is green, m.
    tolerance_m: f64,
}

/// Length of the heading arrow's head, m.
const ARROW_HEAD_M: f64 = 0.06;

/// |e_ij| at which an edge is fully red, in settle tolerances.
pub const RED_AT_TOLERANCES: f64 = 10.0;

impl SceneBuilder {
    pub fn new(s: &Scenario) -> Self {
        let n = s.robots.len();
        let edges: Vec<(usize, usize)> =
            s.edges.iter().map(|e| (e.between[0] as usize - 1, e.between[1] as usize - 1)).collect();
        let shape = s.shape_points().or_else(|| {
            let defs: Vec<_> = s
                .edges
                .iter()
                .map(|e| rigidity::Edge { i: e.between[0] as usize - 1, j: e.between[1] as usize - 1, d: e.distance })
                .collect();
            rigidity::realize(n, &defs).ok()
        });
        Self {
            lookahead_m: s.robot.lookahead_m(),
            axle_track_m: s.robot.axle_track,
            edges,
            shape,
            tolerance_m: s.settle_tolerance,
        }
    }

    /// The scene of tick `rec` at log time `t_ns`.
    pub fn scene(&self, rec: &FrameRecord, t_ns: u64) -> SceneUpdate {
        let points: Vec<Vector2<f64>> =
            rec.robots.iter().map(|r| control_point(&r.pose.into(), self.lookahead_m)).collect();
        let mut entities: Vec<SceneEntity> =
            rec.robots.iter().enumerate().map(|(i, r)| self.robot(i, &r.pose, t_ns)).collect();
        entities.push(SceneEntity {
            spheres: points
                .iter()
                .enumerate()
                .map(|(i, p)| SpherePrimitive {
                    pose: Some(pose(p.x, p.y, 0.11, identity())),
                    size: Some(Vector3 { x: 0.06, y: 0.06, z: 0.06 }),
                    color: Some(robot_colour(i, 1.0)),
                })
                .collect(),
            ..entity("control_points".into(), t_ns)
        });
        let lines = rec
            .edges
            .iter()
            .filter_map(|e| {
                let (a, b) = (points.get(e.i as usize - 1)?, points.get(e.j as usize - 1)?);
                Some(line(&[(*a, *b)], 0.025, error_colour(e.error_m.abs(), self.tolerance_m)))
            })
            .collect();
        entities.push(SceneEntity { lines, ..entity("edges".into(), t_ns) });
        if let Some(shape) = self.shape.as_ref().filter(|s| s.len() == points.len()) {
            let placed = aligned_shape(&points, shape);
            let pairs: Vec<_> =
                self.edges.iter().filter_map(|&(i, j)| Some((*placed.get(i)?, *placed.get(j)?))).collect();
            let ghost = rgba(0.6, 0.8, 1.0, 0.45);
            entities.push(SceneEntity {
                lines: vec![line(&pairs, 0.012, ghost)],
                spheres: placed
                    .iter()
                    .map(|p| SpherePrimitive {
                        pose: Some(pose(p.x, p.y, 0.1, identity())),
                        size: Some(Vector3 { x: 0.08, y: 0.08, z: 0.08 }),
                        color: Some(ghost),
                    })
                    .collect(),
                ..entity("desired_shape".into(), t_ns)
            });
        }
        SceneUpdate { deletions: vec![], entities }
    }

    /// Robot i (0-based): its body, an arrow from the axle mid-point to the control point, its id.
    fn robot(&self, i: usize, p: &messages::Pose, t_ns: u64) -> SceneEntity {
        let pose = |z: f64| pose(p.x_m, p.y_m, z, yaw_quaternion(p.theta_rad));
        let l = self.axle_track_m;
        SceneEntity {
            cubes: vec![CubePrimitive {
                pose: Some(pose(0.05)),
                size: Some(Vector3 { x: 1.3 * l, y: l, z: 0.1 }),
                color: Some(robot_colour(i, 0.8)),
            }],
            arrows: vec![ArrowPrimitive {
                pose: Some(pose(0.11)),
                // Shaft and head end at the control point, c ahead of the axle mid-point.
                shaft_length: (self.lookahead_m - ARROW_HEAD_M).max(0.02),
                shaft_diameter: 0.03,
                head_length: ARROW_HEAD_M,
                head_diameter: 0.08,
                color: Some(rgba(1.0, 1.0, 1.0, 1.0)),
            }],
            texts: vec![TextPrimitive {
                pose: Some(pose(0.3)),
                billboard: true,
                font_size: 14.0,
                scale_invariant: true,
                color: Some(rgba(1.0, 1.0, 1.0, 1.0)),
                text: format!("{}", i + 1),
            }],
            ..entity(format!("robot_{}", i + 1), t_ns)
        }
    }
}

/// `shape` moved onto the centroid of `points` and turned (and mirrored, if that fits better) to
/// lie closest to them: 2-D Procrustes without scaling.
pub fn aligned_shape(points: &[Vector2<f64>], shape: &[Vector2<f64>]) -> Vec<Vector2<f64>> {
    let n = points.len().min(shape.len());
    if n == 0 {
        return Vec::new();
    }
    let mean = |v: &[Vector2<f64>]| v[..n].iter().sum::<Vector2<f64>>() / n as f64;
    let (cp, cs) = (mean(points), mean(shape));
    let place = |mirror: f64| -> (f64, Vec<Vector2<f64>>) {
        let local: Vec<_> = shape[..n].iter().map(|s| Vector2::new(mirror * (s.x - cs.x), s.y - cs.y)).collect();
        let (mut dot, mut cross) = (0.0, 0.0);
        for (a, p) in local.iter().zip(points) {
            let b = p - cp;
            dot += a.dot(&b);
            cross += a.x * b.y - a.y * b.x;
        }
        let (s, c) = cross.atan2(dot).sin_cos();
        let placed: Vec<_> = local.iter().map(|a| cp + Vector2::new(c * a.x - s * a.y, s * a.x + c * a.y)).collect();
        let cost = placed.iter().zip(points).map(|(q, p)| (q - p).norm_squared()).sum();
        (cost, placed)
    };
    let (a, b) = (place(1.0), place(-1.0));
    if b.0 < a.0 { b.1 } else { a.1 }
}

/// Green below the settle tolerance, then yellow to red at [`RED_AT_TOLERANCES`] tolerances.
pub fn error_colour(abs_error_m: f64, tolerance_m: f64) -> Color {
    if abs_error_m < tolerance_m {
        return rgba(0.1, 0.9, 0.2, 1.0);
    }
    let t = ((abs_error_m - tolerance_m) / ((RED_AT_TOLERANCES - 1.0) * tolerance_m)).clamp(0.0, 1.0);
    rgba(1.0, 0.9 * (1.0 - t), 0.1, 1.0)
}

fn robot_colour(i: usize, a: f64) -> Color {
    const PALETTE: [(f64, f64, f64); 6] = [
        (0.12, 0.47, 0.71),
        (1.0, 0.5, 0.05),
        (0.58, 0.4, 0.74),
        (0.55, 0.34, 0.29),
        (0.89, 0.47, 0.76),
        (0.09, 0.75, 0.81),
    ];
    let (r, g, b) = PALETTE[i % PALETTE.len()];
    rgba(r, g, b, a)
}

fn rgba(r: f64, g: f64, b: f64, a: f64) -> Color {
    Color { r, g, b, a }
}

fn identity() -> Quaternion {
    Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }
}

fn pose(x: f64, y: f64, z: f64, orientation: Quaternion) -> Pose {
    Pose { position: Some(Vector3 { x, y, z }), orientation: Some(orientation) }
}

fn line(pairs: &[(Vector2<f64>, Vector2<f64>)], thickness: f64, color: Color) -> LinePrimitive {
    let pt = |p: &Vector2<f64>| Point3 { x: p.x, y: p.y, z: 0.1 };
    LinePrimitive {
        r#type: line_primitive::Type::LineList as i32,
        pose: Some(pose(0.0, 0.0, 0.0, identity())),
        thickness,
        scale_invariant: false,
        points: pairs.iter().flat_map(|(a, b)| [pt(a), pt(b)]).collect(),
        color: Some(color),
        colors: vec![],
        indices: vec![],
    }
}

fn entity(id: String, t_ns: u64) -> SceneEntity {
    SceneEntity { timestamp: Some(timestamp(t_ns)), frame_id: WORLD_FRAME.into(), id, ..Default::default() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_turned_moved_triangle_is_placed_onto_itself() {
        let shape = [Vector2::new(0.0, 0.0), Vector2::new(2.0, 0.0), Vector2::new(0.5, 1.5)];
        let (s, c) = 0.7f64.sin_cos();
        let points: Vec<_> =
            shape.iter().map(|p| Vector2::new(c * p.x - s * p.y + 3.0, s * p.x + c * p.y - 1.0)).collect();
        for (q, p) in aligned_shape(&points, &shape).iter().zip(&points) {
            assert!((q - p).norm() < 1e-12, "{q} vs {p}");
        }
        // Mirrored: the reflection fits.
        let mirrored: Vec<_> = points.iter().map(|p| Vector2::new(-p.x, p.y)).collect();
        for (q, p) in aligned_shape(&mirrored, &shape).iter().zip(&mirrored) {
            assert!((q - p).norm() < 1e-12, "{q} vs {p}");
        }
    }

    #[test]
    fn colours_go_green_to_red() {
        assert_eq!(error_colour(0.01, 0.05).g, 0.9);
        assert_eq!(error_colour(0.01, 0.05).r, 0.1);
        let red = error_colour(1.0, 0.05);
        assert_eq!((red.r, red.g), (1.0, 0.0));
        let mid = error_colour(0.275, 0.05);
        assert!((mid.g - 0.45).abs() < 1e-12);
    }

    #[test]
    fn the_default_scene_has_every_part() {
        let s = Scenario::default_scenario();
        let b = SceneBuilder::new(&s);
        let rec = crate::viz::tests::record_of(&s, 0);
        let scene = b.scene(&rec, 0);
        let ids: Vec<_> = scene.entities.iter().map(|e| e.id.as_str()).collect();
        assert_eq!(ids, ["robot_1", "robot_2", "robot_3", "control_points", "edges", "desired_shape"]);
        assert_eq!(scene.entities[4].lines.len(), s.edges.len());
        assert_eq!(scene.entities[5].spheres.len(), 3);
    }
}
