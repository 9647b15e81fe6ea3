//! Shared math below every layer: the seeded random stream, the distributions drawn from it
//! (ensembles and meadows), and the smooth spin-up ramp of the root (scenes and the spin-up
//! study).

use serde::Serialize;
use std::f64::consts::PI;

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

impl Distribution {
    /// One draw; a truncated one that misses MAX_REJECTIONS times in a row gives its last
    /// draw clamped into [min, max] (for a property that must get a value).
    pub fn draw_clamped(&self, s: &mut Stream) -> f64 {
        match self.draw(s) {
            Some(Drawn::Real(x)) => x,
            Some(Drawn::Int(n)) => n as f64,
            None => match *self {
                Distribution::Normal { mean, min, max, .. } => mean.clamp(min, max),
                Distribution::Lognormal {
                    median, min, max, ..
                } => median.clamp(min, max),
                Distribution::Uniform { low, .. } => low,
                Distribution::Integer { low, .. } => low as f64,
            },
        }
    }

    /// The least and greatest value a draw can take.
    pub fn range(&self) -> (f64, f64) {
        match *self {
            Distribution::Uniform { low, high } => (low, high),
            Distribution::Normal { min, max, .. } | Distribution::Lognormal { min, max, .. } => {
                (min, max)
            }
            Distribution::Integer { low, high } => (low as f64, high as f64),
        }
    }
}

/// The spin-up ramp: φ̇ = (Ω/T)(t − (T/2π) sin(2πt/T)) for 0 ≤ t ≤ T, then Ω; φ(0) = φ₀.
pub fn ramp(start: f64, omega: f64, ramp_s: f64, t: f64) -> (f64, f64, f64) {
    let w = 2.0 * PI / ramp_s;
    if t <= 0.0 {
        (start, 0.0, 0.0)
    } else if t <= ramp_s {
        (
            start + omega / ramp_s * (t * t / 2.0 + ((w * t).cos() - 1.0) / (w * w)),
            omega / ramp_s * (t - (w * t).sin() / w),
            omega / ramp_s * (1.0 - (w * t).cos()),
        )
    } else {
        (
            start + omega * ramp_s / 2.0 + omega * (t - ramp_s),
            omega,
            0.0,
        )
    }
}

/// Largest input file read (scenes, wing files, ensembles, tables, measurements) [bytes]: a
/// larger one (or a device that never ends) is refused before it fills memory.
pub const MAX_INPUT_BYTES: u64 = 64 << 20;

/// The text of input file `path` (`what` it is, for the message), refused past
/// [`MAX_INPUT_BYTES`] or when it is not UTF-8.
pub fn read_input(path: &std::path::Path, what: &str) -> crate::Result<String> {
    use std::io::Read;
    let err = |m: String| crate::Error::file(path, m);
    let f = std::fs::File::open(path).map_err(|e| err(format!("cannot read {what}: {e}")))?;
    let mut bytes = vec![];
    f.take(MAX_INPUT_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| err(format!("cannot read {what}: {e}")))?;
    if bytes.len() as u64 > MAX_INPUT_BYTES {
        return Err(err(format!(
            "{what} is larger than {} MiB: not an input file",
            MAX_INPUT_BYTES >> 20
        )));
    }
    String::from_utf8(bytes).map_err(|e| {
        err(format!(
            "{what} is not UTF-8 text (byte {})",
            e.utf8_error().valid_up_to()
        ))
    })
}

/// At most `n` characters of `s` for a message (control characters shown escaped), "…" when cut.
pub fn excerpt(s: &str, n: usize) -> String {
    let mut out: String = s.chars().take(n).flat_map(char::escape_default).collect();
    if s.chars().nth(n).is_some() {
        out.push('…');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ramp_is_smooth_and_reaches_its_rate() {
        let (om, tr) = (4.0, 15.0);
        for t in [0.0, 3.0, 7.5, 15.0, 20.0] {
            let h = 1e-5;
            let (p0, v0, _) = ramp(0.0, om, tr, t - h);
            let (p1, v1, _) = ramp(0.0, om, tr, t + h);
            let (_, v, a) = ramp(0.0, om, tr, t);
            if t > 0.0 {
                assert!(((p1 - p0) / (2.0 * h) - v).abs() < 1e-6, "{t}");
                assert!(((v1 - v0) / (2.0 * h) - a).abs() < 1e-5, "{t}");
            }
        }
        assert_eq!(ramp(0.0, om, tr, 20.0).1, om);
        assert!((ramp(0.0, om, tr, tr).0 - om * tr / 2.0).abs() < 1e-12);
    }
}
