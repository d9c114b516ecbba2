//! Arrays of an exact length in a scenario: `pose = [0, 0, 0, 99]` or `between = [1, 2, 3]` is
//! refused naming the field, where serde's fixed-size arrays would take the first elements and
//! ignore the rest (the TOML reader does not check a tuple's end). Read as tuples, as serde reads
//! arrays, so that the recording's bincode (`run.bin`) is the same as before.

use serde::Deserialize;
use serde::de::{self, Deserializer, IgnoredAny, SeqAccess, Visitor};
use std::marker::PhantomData;

/// Reads exactly `N` values, `expected` naming the field in the error.
struct Exact<T, const N: usize> {
    expected: &'static str,
    _t: PhantomData<T>,
}

impl<'de, T: Deserialize<'de> + Copy + Default, const N: usize> Visitor<'de> for Exact<T, N> {
    type Value = [T; N];

    fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.expected)
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[T; N], A::Error> {
        let mut out = [T::default(); N];
        for (i, slot) in out.iter_mut().enumerate() {
            *slot = seq.next_element()?.ok_or_else(|| de::Error::invalid_length(i, &self))?;
        }
        let mut extra = 0;
        while seq.next_element::<IgnoredAny>()?.is_some() {
            extra += 1;
        }
        if extra > 0 {
            return Err(de::Error::invalid_length(N + extra, &self));
        }
        Ok(out)
    }
}

fn exact<'de, D: Deserializer<'de>, T: Deserialize<'de> + Copy + Default, const N: usize>(
    d: D,
    expected: &'static str,
) -> Result<[T; N], D::Error> {
    d.deserialize_tuple(N, Exact::<T, N> { expected, _t: PhantomData })
}

/// `robots[*].pose`: [x m, y m, θ rad].
pub(crate) fn pose<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 3], D::Error> {
    exact(d, "`pose` as exactly 3 numbers [x m, y m, θ rad]")
}

/// `velocity`: [vx m/s, vy m/s].
pub(crate) fn velocity<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 2], D::Error> {
    exact(d, "`velocity` as exactly 2 numbers [vx m/s, vy m/s]")
}

/// `edges[*].between`: two robot ids.
pub(crate) fn between<'de, D: Deserializer<'de>>(d: D) -> Result<[u32; 2], D::Error> {
    exact(d, "`between` as exactly 2 robot ids")
}

/// One point of `shape`.
struct ShapePoint([f64; 2]);

impl<'de> Deserialize<'de> for ShapePoint {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        exact(d, "each point of `shape` as exactly 2 numbers [x m, y m]").map(ShapePoint)
    }
}

/// `shape`: points of exactly two numbers.
pub(crate) fn shape<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<[f64; 2]>>, D::Error> {
    Ok(Option::<Vec<ShapePoint>>::deserialize(d)?.map(|v| v.into_iter().map(|p| p.0).collect()))
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_recording_reads_as_before() {
        // bincode (the recording's codec) reads these fields as the plain arrays were written.
        let mut s = crate::spec::Scenario::default_scenario();
        s.shape = Some(vec![[0.0, 0.0], [1.0, 0.0], [0.5, 0.8]]);
        let cfg = bincode::config::standard();
        let bytes = bincode::serde::encode_to_vec(&s, cfg).unwrap();
        let (back, used): (crate::spec::Scenario, usize) = bincode::serde::decode_from_slice(&bytes, cfg).unwrap();
        assert_eq!((back, used), (s, bytes.len()));
    }
}
