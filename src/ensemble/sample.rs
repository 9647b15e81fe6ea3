//! The ensemble's sampler: counter-based random streams (one per draw and varied field, so a
//! run's values depend on (seed, draw, field) alone, never on threads or shards), the
//! distributions of `[[vary]]`, and the grid of `[[axis]]`.

use serde::Serialize;

/// SplitMix64 (Steele, Lea & Flood 2014): a 64-bit state stepped by the golden gamma.
#[derive(Debug, Clone)]
pub struct Stream(u64);

fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Stream {
    /// The stream of `field` in `draw` under the ensemble's `seed`.
    pub fn of(seed: u64, draw: u64, field: u64) -> Self {
        Stream(mix(mix(seed ^ 0x5157_494E_4753_5452)
            ^ mix(draw.wrapping_add(1))
            ^ (field << 40)))
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        mix(self.0)
    }
    /// Uniform in (0, 1] (53 bits).
    pub fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) + 1) as f64 / (1u64 << 53) as f64
    }
    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// A distribution of a varied field.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "distribution", rename_all = "lowercase")]
pub enum Distribution {
    /// Uniform on [low, high].
    Uniform { low: f64, high: f64 },
    /// Normal(mean, sd), truncated to [min, max] by rejection.
    Normal {
        mean: f64,
        sd: f64,
        min: f64,
        max: f64,
    },
    /// median·exp(sigma·Z) (sigma of ln x), truncated to [min, max].
    Lognormal {
        median: f64,
        sigma: f64,
        min: f64,
        max: f64,
    },
    /// A uniform integer on [low, high] (seeds, counts).
    Integer { low: i64, high: i64 },
}

/// Truncation by rejection: the first of up to `tries` draws of `f` inside [min, max] (Ok), or
/// the last draw (Err) when none was. One rule for the ensemble's draws and a meadow's stems.
pub fn first_within<R>(
    rng: &mut R,
    tries: usize,
    (min, max): (f64, f64),
    mut f: impl FnMut(&mut R) -> f64,
) -> std::result::Result<f64, f64> {
    let mut v = f64::NAN;
    for _ in 0..tries {
        v = f(rng);
        if (min..=max).contains(&v) {
            return Ok(v);
        }
    }
    Err(v)
}

/// Most rejections of one truncated draw before the ensemble is refused.
pub const MAX_REJECTIONS: usize = 10_000;

/// A drawn value: a number, or an integer for `integer`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Drawn {
    Real(f64),
    Int(i64),
}

impl Distribution {
    /// One draw from `s`; None when a truncation rejected MAX_REJECTIONS draws in a row.
    pub fn draw(&self, s: &mut Stream) -> Option<Drawn> {
        let truncated = |min: f64, max: f64, s: &mut Stream, f: &dyn Fn(f64) -> f64| {
            first_within(s, MAX_REJECTIONS, (min, max), |s| f(s.normal()))
                .ok()
                .map(Drawn::Real)
        };
        match *self {
            Distribution::Uniform { low, high } => {
                Some(Drawn::Real(low + (high - low) * (1.0 - s.uniform())))
            }
            Distribution::Normal { mean, sd, min, max } => {
                truncated(min, max, s, &|z| mean + sd * z)
            }
            Distribution::Lognormal {
                median,
                sigma,
                min,
                max,
            } => truncated(min, max, s, &|z| median * (sigma * z).exp()),
            Distribution::Integer { low, high } => {
                let span = (high - low) as u64 + 1;
                Some(Drawn::Int(low + (s.next_u64() % span) as i64))
            }
        }
    }
}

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
    let n = ((stop - start) / step + 1e-9).floor() as usize + 1;
    (n <= 100_000).then(|| (0..n).map(|k| start + k as f64 * step).collect())
}
