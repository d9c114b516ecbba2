//! Exact percentiles of latency samples (nanoseconds in, microseconds out).

use serde::Serialize;

/// p50 … max of a set of latencies, µs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Percentiles {
    pub p50_us: f64,
    pub p90_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
    /// Samples the figures are computed from.
    pub samples: usize,
}

/// The value at quantile `q` of sorted `v` (nearest rank).
///
/// ```
/// use math::stats::quantile;
/// let sorted = [10, 20, 30, 40, 50];
/// assert_eq!(quantile(&sorted, 0.5), 30);
/// assert_eq!(quantile(&sorted, 1.0), 50);
/// ```
pub fn quantile(sorted: &[u64], q: f64) -> u64 {
    if sorted.is_empty() {
        return 0;
    }
    let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

impl Percentiles {
    /// From latencies in ns (sorted in place).
    pub fn of(ns: &mut [u64]) -> Self {
        ns.sort_unstable();
        let us = |q: f64| quantile(ns, q) as f64 / 1000.0;
        Self {
            p50_us: us(0.5),
            p90_us: us(0.9),
            p99_us: us(0.99),
            p999_us: us(0.999),
            max_us: ns.last().copied().unwrap_or(0) as f64 / 1000.0,
            samples: ns.len(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_percentiles() {
        let mut v: Vec<u64> = (1..=1000).rev().map(|x| x * 1000).collect();
        let p = Percentiles::of(&mut v);
        assert_eq!((p.p50_us, p.p90_us, p.p99_us, p.p999_us, p.max_us), (500.0, 900.0, 990.0, 999.0, 1000.0));
        assert_eq!(p.samples, 1000);
        assert_eq!(quantile(&[7], 0.999), 7);
        assert_eq!(Percentiles::of(&mut []).max_us, 0.0);
    }

    #[test]
    fn quantiles_at_and_beyond_the_ends() {
        let v = [3, 5, 8, 13];
        assert_eq!(quantile(&v, 0.0), 3, "rank at least 1");
        assert_eq!(quantile(&v, -1.0), 3);
        assert_eq!(quantile(&v, 0.25), 3);
        assert_eq!(quantile(&v, 0.2501), 5, "the next rank as soon as q passes k/n");
        assert_eq!(quantile(&v, 2.0), 13, "rank at most n");
        assert_eq!(quantile(&[], 0.5), 0);
        let p = Percentiles::of(&mut [2500]);
        assert_eq!((p.p50_us, p.p999_us, p.max_us, p.samples), (2.5, 2.5, 2.5, 1));
    }
}
