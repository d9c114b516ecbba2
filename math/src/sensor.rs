//! The sensor model (`[sensing]`): what a camera-like sensor on robot i reports of its neighbours:
//! displacements with Gaussian noise, measured some ticks ago, sometimes missing, in the world
//! frame or in robot i's own frame (with a noisy heading to rotate them back). Pure and seeded:
//! every random number is a hash of (seed, tick, robot, neighbour, stream), so a sample does not
//! depend on how many were drawn before it, on the process, or on the pacing of the run.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// The frame the displacements are reported in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SensorFrame {
    /// p_j − p_i in the world frame (what the plant always reported before `[sensing]`).
    #[default]
    World,
    /// R(θ_i)ᵀ (p_j − p_i): in robot i's frame, as a camera on the robot sees it.
    Body,
}

/// The sensor's parameters.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorParams {
    /// σ of the Gaussian noise on each displacement component, m (in the reported frame).
    pub noise_std_m: f64,
    /// The displacement reported at tick k is the one at tick k − delay (tick 0's before that).
    pub delay_ticks: u32,
    /// Probability that a neighbour is missing from a sample, in [0, 1).
    pub dropout: f64,
    pub frame: SensorFrame,
    /// σ of the Gaussian noise on the heading the agent rotates body-frame readings with, rad.
    pub heading_noise_std_rad: f64,
    pub seed: u64,
}

impl SensorParams {
    /// Whether the sensor reports the true world-frame displacements of now, unchanged.
    pub fn is_ideal(&self) -> bool {
        self.noise_std_m == 0.0 && self.delay_ticks == 0 && self.dropout == 0.0 && self.frame == SensorFrame::World
    }
}

/// A range-and-bearing sensor's view: robot i sees neighbour j when the displacement p_j − p_i
/// is at most `range_m` long and within `fov_deg / 2` of robot i's heading either side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldOfView {
    /// The longest distance seen, m (> 0).
    pub range_m: f64,
    /// The whole field of view, centred on the heading, degrees, in (0, 360].
    pub fov_deg: f64,
}

impl FieldOfView {
    /// Whether a neighbour at `world_m` (p_j − p_i, world frame) is seen by a robot heading
    /// `heading_rad`.
    pub fn sees(&self, world_m: Vector2<f64>, heading_rad: f64) -> bool {
        let r = world_m.norm();
        if r > self.range_m {
            return false;
        }
        if self.fov_deg >= 360.0 || r == 0.0 {
            return true;
        }
        let body = rotate(-heading_rad, world_m);
        body.y.atan2(body.x).abs() <= (self.fov_deg / 2.0).to_radians()
    }
}

/// The random streams, so that no two draws of one (tick, robot, neighbour) share a number.
#[derive(Debug, Clone, Copy)]
enum Stream {
    NoiseX = 1,
    NoiseY = 2,
    Dropout = 3,
    Heading = 4,
}

fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A hash of the draw's coordinates.
fn draw(seed: u64, tick: u64, robot: u32, other: u32, stream: Stream, half: u64) -> u64 {
    let mut h = splitmix64(seed);
    h = splitmix64(h ^ tick);
    h = splitmix64(h ^ (u64::from(robot) << 32 | u64::from(other)));
    splitmix64(h ^ ((stream as u64) << 1 | half))
}

/// Uniform in (0, 1]: 53 random bits.
fn uniform(bits: u64) -> f64 {
    ((bits >> 11) + 1) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// A standard normal number for the draw's coordinates (Box–Muller).
fn normal(seed: u64, tick: u64, robot: u32, other: u32, stream: Stream) -> f64 {
    let u1 = uniform(draw(seed, tick, robot, other, stream, 0));
    let u2 = uniform(draw(seed, tick, robot, other, stream, 1));
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Whether robot `robot`'s sample of tick `tick` is missing neighbour `other`.
pub fn dropped(p: &SensorParams, tick: u64, robot: u32, other: u32) -> bool {
    p.dropout > 0.0 && uniform(draw(p.seed, tick, robot, other, Stream::Dropout, 0)) <= p.dropout
}

/// What robot `robot` reports at tick `tick` of neighbour `other`, whose true displacement at the
/// time of measurement was `world_m` (p_j − p_i, world frame, m) while robot `robot`'s heading was
/// `heading_then_rad`: rotated into the body frame if asked, plus noise. `None` when dropped.
pub fn measure(
    p: &SensorParams,
    tick: u64,
    robot: u32,
    other: u32,
    world_m: Vector2<f64>,
    heading_then_rad: f64,
) -> Option<Vector2<f64>> {
    if dropped(p, tick, robot, other) {
        return None;
    }
    let mut d = match p.frame {
        SensorFrame::World => world_m,
        SensorFrame::Body => rotate(-heading_then_rad, world_m),
    };
    if p.noise_std_m > 0.0 {
        d.x += p.noise_std_m * normal(p.seed, tick, robot, other, Stream::NoiseX);
        d.y += p.noise_std_m * normal(p.seed, tick, robot, other, Stream::NoiseY);
    }
    Some(d)
}

/// The heading robot `robot` believes it has at tick `tick`: the true one plus noise, rad.
pub fn measured_heading(p: &SensorParams, tick: u64, robot: u32, theta_rad: f64) -> f64 {
    if p.heading_noise_std_rad > 0.0 {
        theta_rad + p.heading_noise_std_rad * normal(p.seed, tick, robot, 0, Stream::Heading)
    } else {
        theta_rad
    }
}

/// R(angle) v.
pub fn rotate(angle_rad: f64, v: Vector2<f64>) -> Vector2<f64> {
    let (s, c) = angle_rad.sin_cos();
    Vector2::new(c * v.x - s * v.y, s * v.x + c * v.y)
}

/// The agent's side: a reported displacement in the world frame, rotating a body-frame one by
/// the heading the robot believes it has.
pub fn to_world(frame: SensorFrame, heading_rad: f64, reported_m: Vector2<f64>) -> Vector2<f64> {
    match frame {
        SensorFrame::World => reported_m,
        SensorFrame::Body => rotate(heading_rad, reported_m),
    }
}

/// The plant's memory of past states for a delayed sensor: the last `delay + 1` entries.
#[derive(Debug, Clone)]
pub struct History<T> {
    delay: usize,
    ring: VecDeque<T>,
}

impl<T> History<T> {
    pub fn new(delay_ticks: u32) -> Self {
        Self { delay: delay_ticks as usize, ring: VecDeque::with_capacity(delay_ticks as usize + 1) }
    }

    /// Records the state of the next tick.
    pub fn push(&mut self, state: T) {
        if self.ring.len() > self.delay {
            self.ring.pop_front();
        }
        self.ring.push_back(state);
    }

    /// The state `delay` ticks before the newest (the oldest kept while fewer were pushed).
    pub fn delayed(&self) -> Option<&T> {
        self.ring.front()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mean_std(xs: &[f64]) -> (f64, f64) {
        let n = xs.len() as f64;
        let m = xs.iter().sum::<f64>() / n;
        (m, (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt())
    }

    #[test]
    fn noise_has_zero_mean_and_the_given_spread() {
        let p = SensorParams { noise_std_m: 0.02, seed: 7, ..Default::default() };
        let truth = Vector2::new(1.0, -2.0);
        let (mut xs, mut ys) = (Vec::new(), Vec::new());
        for tick in 0..20_000u64 {
            let d = measure(&p, tick, 1 + (tick % 3) as u32, 2, truth, 0.3).unwrap_or_default();
            xs.push(d.x - truth.x);
            ys.push(d.y - truth.y);
        }
        let n = xs.len() as f64;
        for (m, s) in [mean_std(&xs), mean_std(&ys)] {
            // The mean's standard error is σ/√n = 1.4e-4; the spread's about σ/√(2n) = 1e-4.
            assert!(m.abs() < 4.0 * 0.02 / n.sqrt(), "mean {m}");
            assert!((s - 0.02).abs() < 5.0 * 0.02 / (2.0 * n).sqrt(), "std {s}");
        }
        // The two components are independent draws.
        let corr = xs.iter().zip(&ys).map(|(a, b)| a * b).sum::<f64>() / (n * 0.02 * 0.02);
        assert!(corr.abs() < 0.05, "correlation {corr}");
        // About 68.3 % within one σ.
        let within = xs.iter().filter(|x| x.abs() < 0.02).count() as f64 / n;
        assert!((within - 0.6827).abs() < 0.015, "{within}");
    }

    #[test]
    fn seeded_and_deterministic() {
        let p = SensorParams { noise_std_m: 0.05, dropout: 0.3, seed: 42, ..Default::default() };
        let v = Vector2::new(0.5, 0.5);
        let a: Vec<_> = (0..100).map(|k| measure(&p, k, 2, 3, v, 0.0)).collect();
        let b: Vec<_> = (0..100).rev().map(|k| measure(&p, k, 2, 3, v, 0.0)).rev().collect();
        assert_eq!(a, b, "independent of the order of the draws");
        let other = SensorParams { seed: 43, ..p };
        let c: Vec<_> = (0..100).map(|k| measure(&other, k, 2, 3, v, 0.0)).collect();
        assert_ne!(a, c);
        // Another robot or neighbour draws other numbers.
        let noisy = SensorParams { dropout: 0.0, ..p };
        assert_ne!(measure(&noisy, 5, 2, 3, v, 0.0), measure(&noisy, 5, 3, 2, v, 0.0));
    }

    #[test]
    fn dropout_rate() {
        for rate in [0.1, 0.5, 0.9] {
            let p = SensorParams { dropout: rate, seed: 3, ..Default::default() };
            let n = 30_000u64;
            let missing = (0..n).filter(|&k| measure(&p, k, 1, 2, Vector2::new(1.0, 0.0), 0.0).is_none()).count();
            let share = missing as f64 / n as f64;
            let se = (rate * (1.0 - rate) / n as f64).sqrt();
            assert!((share - rate).abs() < 4.0 * se, "rate {rate}: {share}");
        }
        let none = SensorParams::default();
        assert!((0..1000).all(|k| !dropped(&none, k, 1, 2)));
    }

    #[test]
    fn ideal_sensor_is_exact_and_body_frame_rotates() {
        let v = Vector2::new(0.3, -0.7);
        let ideal = SensorParams::default();
        assert!(ideal.is_ideal());
        assert_eq!(measure(&ideal, 9, 1, 2, v, 1.0), Some(v));
        assert_eq!(measured_heading(&ideal, 9, 1, 1.0), 1.0);
        // Heading +y: a neighbour 1 m ahead in the world's +y is 1 m along the body's x.
        let body = SensorParams { frame: SensorFrame::Body, ..ideal };
        let d = measure(&body, 0, 1, 2, Vector2::new(0.0, 1.0), std::f64::consts::FRAC_PI_2).unwrap_or_default();
        assert!((d.x - 1.0).abs() < 1e-15 && d.y.abs() < 1e-15, "{d}");
        // Rotated back with the true heading it is the world displacement again.
        let back = to_world(SensorFrame::Body, 0.8, measure(&body, 0, 1, 2, v, 0.8).unwrap_or_default());
        assert!((back - v).norm() < 1e-15);
    }

    #[test]
    fn heading_noise_statistics() {
        let p = SensorParams { frame: SensorFrame::Body, heading_noise_std_rad: 0.05, seed: 11, ..Default::default() };
        let errs: Vec<_> = (0..20_000).map(|k| measured_heading(&p, k, 2, 1.0) - 1.0).collect();
        let (m, s) = mean_std(&errs);
        assert!(m.abs() < 4.0 * 0.05 / 20_000f64.sqrt() && (s - 0.05).abs() < 0.002, "{m} {s}");
    }

    #[test]
    fn field_of_view_hides_what_is_behind_or_beyond_range() {
        use std::f64::consts::PI;
        let fov = FieldOfView { range_m: 3.0, fov_deg: 90.0 };
        // Heading +x: 2 m ahead is seen, 2 m behind and 4 m ahead are not.
        assert!(fov.sees(Vector2::new(2.0, 0.0), 0.0));
        assert!(!fov.sees(Vector2::new(-2.0, 0.0), 0.0));
        assert!(!fov.sees(Vector2::new(4.0, 0.0), 0.0));
        // 45° either side is the edge; 50° is outside.
        let at = |deg: f64| Vector2::new(deg.to_radians().cos(), deg.to_radians().sin());
        assert!(fov.sees(at(44.9), 0.0) && fov.sees(at(-44.9), 0.0));
        assert!(!fov.sees(at(50.0), 0.0) && !fov.sees(at(-50.0), 0.0));
        // The field turns with the heading: heading −x, the one behind is in front.
        assert!(fov.sees(Vector2::new(-2.0, 0.0), PI) && !fov.sees(Vector2::new(2.0, 0.0), PI));
        // A full circle sees everything within range.
        let all = FieldOfView { range_m: 3.0, fov_deg: 360.0 };
        assert!(all.sees(Vector2::new(-2.0, 0.1), 0.0) && !all.sees(Vector2::new(-3.1, 0.0), 0.0));
    }

    #[test]
    fn delay_is_exact() {
        let mut h = History::new(3);
        h.push(0u64);
        assert_eq!(h.delayed(), Some(&0)); // before tick 3: tick 0's
        for k in 1..20u64 {
            h.push(k);
            assert_eq!(h.delayed(), Some(&k.saturating_sub(3)), "tick {k}");
        }
        let mut none = History::new(0);
        for k in 0..5u64 {
            none.push(k);
            assert_eq!(none.delayed(), Some(&k));
        }
    }
}
