//! Rigidity of formation graphs (pure): the rank of the rigidity matrix at a generic realisation,
//! Laman's edge count, a Henneberg order (each robot after the first two joins two placed ones),
//! placing the robots along it to check that the distances are realizable, the minimally rigid
//! edge set of a target shape, and the distance of a formation to its shape up to rotation,
//! translation and reflection.

use nalgebra::{DMatrix, Vector2};

/// A formation edge on 0-based robot indices with its desired distance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Edge {
    pub i: usize,
    pub j: usize,
    pub d: f64,
}

/// Why a graph or its distances do not make a formation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RigidityError {
    #[error("{n} robots need at least 2·{n} − 3 = {need} edges to be rigid (Laman's count); `edges` has {m}")]
    TooFewEdges { n: usize, m: usize, need: usize },
    #[error(
        "the graph is not rigid: its rigidity matrix has rank {rank} at a generic placement, rigid needs 2·{n} − 3 = {need}"
    )]
    NotRigid { n: usize, rank: usize, need: usize },
    #[error(
        "the distances cannot be checked: the graph has no Henneberg order (each robot after the first two joined to two placed ones)"
    )]
    NoHennebergOrder,
    #[error(
        "the distances are not realizable: placing robot {robot} from robots {a} and {b} needs |d_{robot}{a} − d_{robot}{b}| < d_{a}{b} < d_{robot}{a} + d_{robot}{b}, got d_{robot}{a} = {da}, d_{robot}{b} = {db}, d_{a}{b} = {dab}"
    )]
    NotRealizable { robot: usize, a: usize, b: usize, da: f64, db: f64, dab: f64 },
    #[error(
        "the distances are not realizable: with robots placed by the others, robots {a} and {b} are {actual} m apart, not d_{a}{b} = {d} m"
    )]
    Inconsistent { a: usize, b: usize, actual: f64, d: f64 },
}

/// Rank of the rigidity matrix of `edges` at `points` (rows: edges; columns: x, y of each robot).
pub fn rigidity_rank(n: usize, edges: &[Edge], points: &[Vector2<f64>]) -> usize {
    if edges.is_empty() {
        return 0;
    }
    let mut r = DMatrix::<f64>::zeros(edges.len(), 2 * n);
    for (row, e) in edges.iter().enumerate() {
        let d = points[e.i] - points[e.j];
        r[(row, 2 * e.i)] = d.x;
        r[(row, 2 * e.i + 1)] = d.y;
        r[(row, 2 * e.j)] = -d.x;
        r[(row, 2 * e.j + 1)] = -d.y;
    }
    r.rank(1e-9)
}

/// Points in general position from a fixed seed: generic for the rank test, and reproducible.
pub fn generic_points(n: usize) -> Vec<Vector2<f64>> {
    let mut s: u64 = 0x2545_f491_4f6c_dd1d;
    let mut next = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n).map(|_| Vector2::new(next(), next())).collect()
}

/// Checks that `edges` make a rigid graph on `n` robots: Laman's count (at least 2n − 3 edges),
/// then the rank of the rigidity matrix at a generic realisation (2n − 3).
pub fn check_rigid(n: usize, edges: &[Edge]) -> Result<(), RigidityError> {
    if n < 2 {
        return Ok(());
    }
    let need = 2 * n - 3;
    if edges.len() < need {
        return Err(RigidityError::TooFewEdges { n, m: edges.len(), need });
    }
    let rank = rigidity_rank(n, edges, &generic_points(n));
    if rank < need {
        return Err(RigidityError::NotRigid { n, rank, need });
    }
    Ok(())
}

/// A Henneberg order: the first two robots are joined; each later robot has at least two
/// neighbours placed before it (listed with it). `None` if the graph has none.
pub fn henneberg_order(n: usize, edges: &[Edge]) -> Option<Vec<(usize, Vec<usize>)>> {
    let adjacent = |a: usize, b: usize| edges.iter().any(|e| (e.i == a && e.j == b) || (e.i == b && e.j == a));
    for first in edges {
        let mut placed = vec![first.i, first.j];
        let mut order = vec![(first.i, vec![]), (first.j, vec![first.i])];
        while placed.len() < n {
            let next = (0..n).filter(|v| !placed.contains(v)).find_map(|v| {
                let nb: Vec<usize> = placed.iter().copied().filter(|&p| adjacent(v, p)).collect();
                (nb.len() >= 2).then_some((v, nb))
            });
            match next {
                Some((v, nb)) => {
                    placed.push(v);
                    order.push((v, nb));
                }
                None => break,
            }
        }
        if placed.len() == n {
            return Some(order);
        }
    }
    None
}

fn distance(edges: &[Edge], a: usize, b: usize) -> Option<f64> {
    edges.iter().find(|e| (e.i == a && e.j == b) || (e.i == b && e.j == a)).map(|e| e.d)
}

/// Places the robots along a Henneberg order: the first at the origin, the second on the x axis,
/// each later one at one of the two intersections of the circles around its first two placed
/// neighbours (the strict triangle inequality says they meet in two points), which must agree with
/// its other placed neighbours; a choice that leads nowhere is undone (depth-first, at most 2^(n−2)
/// placements, fine for 16 robots). Robot indices are 0-based; errors name robots 1-based.
pub fn realize(n: usize, edges: &[Edge]) -> Result<Vec<Vector2<f64>>, RigidityError> {
    let order = henneberg_order(n, edges).ok_or(RigidityError::NoHennebergOrder)?;
    let mut p = vec![Vector2::zeros(); n];
    let (a0, b0) = (order[0].0, order[1].0);
    p[b0] = Vector2::new(distance(edges, a0, b0).unwrap_or(0.0), 0.0);
    let mut placed = vec![a0, b0];
    let mut deepest: Option<(usize, RigidityError)> = None;
    if place(2, &order, edges, &mut p, &mut placed, &mut deepest) {
        Ok(p)
    } else {
        Err(deepest.map(|d| d.1).unwrap_or(RigidityError::NoHennebergOrder))
    }
}

fn place(
    step: usize,
    order: &[(usize, Vec<usize>)],
    edges: &[Edge],
    p: &mut Vec<Vector2<f64>>,
    placed: &mut Vec<usize>,
    deepest: &mut Option<(usize, RigidityError)>,
) -> bool {
    let Some((v, nb)) = order.get(step) else { return true };
    let fail = |e: RigidityError, deepest: &mut Option<(usize, RigidityError)>| {
        if deepest.as_ref().is_none_or(|d| d.0 <= step) {
            *deepest = Some((step, e));
        }
    };
    let (a, b) = (nb[0], nb[1]);
    // `order` lists for each robot two earlier neighbours it has edges to, so both distances exist.
    let (Some(da), Some(db)) = (distance(edges, *v, a), distance(edges, *v, b)) else { return false };
    let dab = (p[a] - p[b]).norm();
    if !(dab < da + db && dab > (da - db).abs()) {
        fail(RigidityError::NotRealizable { robot: v + 1, a: a + 1, b: b + 1, da, db, dab }, deepest);
        return false;
    }
    let ex = (p[b] - p[a]) / dab;
    let x = (da * da - db * db + dab * dab) / (2.0 * dab);
    let h = (da * da - x * x).max(0.0).sqrt();
    let ey = Vector2::new(-ex.y, ex.x);
    for c in [p[a] + ex * x + ey * h, p[a] + ex * x - ey * h] {
        let bad = placed.iter().find_map(|&q| {
            let d = distance(edges, *v, q)?;
            let actual = (c - p[q]).norm();
            ((actual - d).abs() > 1e-6 * d.max(1.0)).then_some(RigidityError::Inconsistent {
                a: v + 1,
                b: q + 1,
                actual,
                d,
            })
        });
        if let Some(e) = bad {
            fail(e, deepest);
            continue;
        }
        p[*v] = c;
        placed.push(*v);
        if place(step + 1, order, edges, p, placed, deepest) {
            return true;
        }
        placed.pop();
    }
    false
}

/// The smallest of the 2n − 3 leading singular values of the rigidity matrix with unit rows: how
/// far `edges` at `points` are from flexing (0: infinitesimally flexible there).
pub fn rigidity_margin(n: usize, edges: &[Edge], points: &[Vector2<f64>]) -> f64 {
    if n < 2 || edges.is_empty() {
        return 0.0;
    }
    let mut r = DMatrix::<f64>::zeros(edges.len(), 2 * n);
    for (row, e) in edges.iter().enumerate() {
        let d = points[e.i] - points[e.j];
        let d = d / d.norm().max(f64::MIN_POSITIVE);
        r[(row, 2 * e.i)] = d.x;
        r[(row, 2 * e.i + 1)] = d.y;
        r[(row, 2 * e.j)] = -d.x;
        r[(row, 2 * e.j + 1)] = -d.y;
    }
    let mut sv: Vec<f64> = r.singular_values().iter().copied().collect();
    sv.sort_by(|a, b| b.total_cmp(a));
    sv.get(2 * n - 4).copied().unwrap_or(0.0)
}

/// The minimally rigid, triangulated edge set of a target shape (a Henneberg sequence): robots 1
/// and 2 are joined, and each later robot k joins two earlier robots not on one line with it;
/// of all such pairs it takes the one that leaves the framework furthest from flexing (the
/// largest [`rigidity_margin`] at the shape), so that small distance errors cannot hide a large
/// shape error. Distances are those of the shape. `Err(k)`: robot k (0-based) is on one line with
/// every earlier pair.
pub fn shape_edges(shape: &[Vector2<f64>]) -> Result<Vec<Edge>, usize> {
    let mut edges = Vec::new();
    if shape.len() < 2 {
        return Ok(edges);
    }
    let edge = |i: usize, j: usize| Edge { i, j, d: (shape[i] - shape[j]).norm() };
    edges.push(edge(0, 1));
    for k in 2..shape.len() {
        let mut best: Option<(f64, usize, usize)> = None;
        for a in 0..k {
            for b in a + 1..k {
                let (u, w) = (shape[a] - shape[k], shape[b] - shape[k]);
                if (u.x * w.y - u.y * w.x).abs() <= 1e-6 * u.norm() * w.norm() {
                    continue;
                }
                let mut trial = edges.clone();
                trial.push(edge(a, k));
                trial.push(edge(b, k));
                let m = rigidity_margin(k + 1, &trial, shape);
                if best.is_none_or(|(bm, _, _)| m > bm + 1e-12) {
                    best = Some((m, a, b));
                }
            }
        }
        let (_, a, b) = best.ok_or(k)?;
        edges.push(edge(a, k));
        edges.push(edge(b, k));
    }
    Ok(edges)
}

/// Root-mean-square distance, m, between `points` and `shape` after the best rotation,
/// translation and reflection of the shape (2-D Procrustes without scaling).
pub fn shape_error(points: &[Vector2<f64>], shape: &[Vector2<f64>]) -> f64 {
    let n = points.len().min(shape.len());
    if n == 0 {
        return 0.0;
    }
    let mean = |v: &[Vector2<f64>]| v[..n].iter().sum::<Vector2<f64>>() / n as f64;
    let (cp, cs) = (mean(points), mean(shape));
    let best = |mirror: f64| {
        let (mut dot, mut cross) = (0.0, 0.0);
        for k in 0..n {
            let a = Vector2::new(mirror * (shape[k].x - cs.x), shape[k].y - cs.y);
            let b = points[k] - cp;
            dot += a.dot(&b);
            cross += a.x * b.y - a.y * b.x;
        }
        let theta = cross.atan2(dot);
        let (s, c) = theta.sin_cos();
        let sum: f64 = (0..n)
            .map(|k| {
                let a = Vector2::new(mirror * (shape[k].x - cs.x), shape[k].y - cs.y);
                let ra = Vector2::new(c * a.x - s * a.y, s * a.x + c * a.y);
                (ra - (points[k] - cp)).norm_squared()
            })
            .sum();
        (sum / n as f64).sqrt()
    };
    best(1.0).min(best(-1.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn e(i: usize, j: usize, d: f64) -> Edge {
        Edge { i, j, d }
    }

    #[test]
    fn triangle_and_square_with_a_diagonal_are_rigid_a_square_is_not() {
        assert_eq!(check_rigid(3, &[e(0, 1, 1.0), e(1, 2, 1.0), e(0, 2, 1.0)]), Ok(()));
        let square = [e(0, 1, 1.0), e(1, 2, 1.0), e(2, 3, 1.0), e(3, 0, 1.0)];
        assert_eq!(check_rigid(4, &square), Err(RigidityError::TooFewEdges { n: 4, m: 4, need: 5 }));
        let mut braced = square.to_vec();
        braced.push(e(0, 2, 2f64.sqrt()));
        assert_eq!(check_rigid(4, &braced), Ok(()));
        // Enough edges, wrongly placed: K4 on robots 0..3 plus robot 4 hanging on one edge, 7 edges
        // = 2·5 − 3, but robot 4 can swing: rank 6 < 7.
        let k4_plus =
            [e(0, 1, 1.0), e(0, 2, 1.0), e(0, 3, 1.0), e(1, 2, 1.0), e(1, 3, 1.0), e(2, 3, 1.0), e(3, 4, 1.0)];
        assert_eq!(check_rigid(5, &k4_plus), Err(RigidityError::NotRigid { n: 5, rank: 6, need: 7 }));
    }

    #[test]
    fn realizable_and_not() {
        let sq = [e(0, 1, 1.0), e(1, 2, 1.0), e(2, 3, 1.0), e(3, 0, 1.0), e(0, 2, 2f64.sqrt())];
        let p = realize(4, &sq).unwrap();
        for x in &sq {
            assert!(((p[x.i] - p[x.j]).norm() - x.d).abs() < 1e-12);
        }
        // A triangle that violates the triangle inequality.
        let bad = [e(0, 1, 1.0), e(1, 2, 1.0), e(0, 2, 3.0)];
        assert!(matches!(realize(3, &bad), Err(RigidityError::NotRealizable { robot: 3, .. })));
        // Both diagonals of a unit square, one of them wrong: placed by the others, it disagrees.
        let mut over = sq.to_vec();
        over.push(e(1, 3, 1.0));
        assert!(matches!(realize(4, &over), Err(RigidityError::Inconsistent { .. })));
        over.pop();
        over.push(e(1, 3, 2f64.sqrt()));
        assert!(realize(4, &over).is_ok());
    }

    #[test]
    fn shape_edges_are_minimally_rigid_and_keep_the_shape() {
        let hexagon: Vec<_> = (0..6)
            .map(|k| {
                let a = k as f64 * std::f64::consts::PI / 3.0;
                Vector2::new(a.cos(), a.sin())
            })
            .collect();
        let edges = shape_edges(&hexagon).unwrap();
        assert_eq!(edges.len(), 2 * 6 - 3);
        assert_eq!(check_rigid(6, &edges), Ok(()));
        let p = realize(6, &edges).unwrap();
        assert!(shape_error(&p, &hexagon) < 1e-9);
        // Collinear robots cannot be joined to two non-collinear earlier ones.
        let line = [Vector2::new(0.0, 0.0), Vector2::new(1.0, 0.0), Vector2::new(2.0, 0.0)];
        assert_eq!(shape_edges(&line), Err(2));
    }

    #[test]
    fn shape_error_ignores_rotation_translation_and_reflection() {
        let shape = [Vector2::new(0.0, 0.0), Vector2::new(2.0, 0.0), Vector2::new(0.0, 1.0)];
        let (s, c) = 0.7f64.sin_cos();
        let moved: Vec<_> =
            shape.iter().map(|p| Vector2::new(c * p.x - s * p.y + 5.0, s * p.x + c * p.y - 3.0)).collect();
        assert!(shape_error(&moved, &shape) < 1e-12);
        let mirrored: Vec<_> = moved.iter().map(|p| Vector2::new(-p.x, p.y)).collect();
        assert!(shape_error(&mirrored, &shape) < 1e-12);
        // One robot 0.3 m off: the RMS is positive and below 0.3.
        let mut off = moved.clone();
        off[2].x += 0.3;
        let err = shape_error(&off, &shape);
        assert!(err > 0.05 && err < 0.3, "{err}");
    }
}
