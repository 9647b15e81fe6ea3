//! The ensemble's sampler: counter-based random streams (one per draw and varied field, so a
//! run's values depend on (seed, draw, field) alone, never on threads or shards), the
//! distributions of `[[vary]]`, and the grid of `[[axis]]`.

pub use crate::util::{first_within, Distribution, Drawn, Stream, MAX_REJECTIONS};

/// The mixed-radix digits of grid index `g` over axes of `lens` (the last axis fastest).
pub fn grid_digits(mut g: usize, lens: &[usize]) -> Vec<usize> {
    let mut d = vec![0; lens.len()];
    for (k, &n) in lens.iter().enumerate().rev() {
        d[k] = g % n;
        g /= n;
    }
    d
}

/// `start, start + step, …` up to `stop` inclusive (to 1e-9 of a step); values are computed as
/// start + k·step, so they do not accumulate round-off.
pub fn range_values(start: f64, stop: f64, step: f64) -> Option<Vec<f64>> {
    if !(start.is_finite() && stop.is_finite() && step.is_finite() && step > 0.0 && stop >= start) {
        return None;
    }
    // the count as a float first: a tiny step would saturate the cast and wrap the + 1
    let intervals = ((stop - start) / step + 1e-9).floor();
    if intervals.is_nan() || intervals >= 100_000.0 {
        return None;
    }
    let n = intervals as usize + 1;
    Some((0..n).map(|k| start + k as f64 * step).collect())
}
