//! Procedural meadows (`[meadow]`): stems on a rectangular patch of ground at a density per m²,
//! uniform or clustered (a Thomas process: cluster centres uniform, stems normal about them),
//! with distributed height, radius, modulus and density; seeded and reproducible. Meadow stems
//! start dormant (see `world.rs`), so a patch of 10⁵ costs memory, not solver steps.

use super::scene::StemSpec;
use crate::error::{within, Error, Result};
use serde::Deserialize;

/// A seeded generator: a 64-bit LCG (Knuth's MMIX constants), 53-bit uniforms.
#[derive(Debug, Clone)]
pub struct Lcg(u64);

impl Lcg {
    pub fn new(seed: u64) -> Self {
        Lcg(seed.wrapping_add(0x9E37_79B9_7F4A_7C15))
    }
    /// Uniform on [0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64) / ((1u64 << 53) as f64)
    }
    /// Standard normal (Box–Muller, one of the pair).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// A stem property: a number, or a distribution drawn per stem.
#[derive(Debug, Clone, Copy)]
pub enum Distribution {
    Fixed(f64),
    Drawn(DrawnValue),
}

impl<'de> Deserialize<'de> for Distribution {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        use serde::de::Error as _;
        match toml::Value::deserialize(d)? {
            toml::Value::Float(x) => Ok(Distribution::Fixed(x)),
            toml::Value::Integer(i) => Ok(Distribution::Fixed(i as f64)),
            toml::Value::Table(t) => DrawnValue::deserialize(toml::Value::Table(t))
                .map(Distribution::Drawn)
                .map_err(|e| D::Error::custom(format!("a meadow distribution: {e}"))),
            _ => Err(D::Error::custom(
                "a meadow stem property is a number or a distribution { kind = \"uniform\" | \"normal\" | \"lognormal\", … }",
            )),
        }
    }
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields, tag = "kind", rename_all = "lowercase")]
pub enum DrawnValue {
    /// Uniform on [min, max].
    Uniform { min: f64, max: f64 },
    /// Normal, redrawn until inside [min, max].
    Normal {
        mean: f64,
        sd: f64,
        min: f64,
        max: f64,
    },
    /// ln X normal with median `median` and log-sd `sigma`, redrawn until inside [min, max].
    Lognormal {
        median: f64,
        sigma: f64,
        min: f64,
        max: f64,
    },
}

impl Distribution {
    fn draw(&self, rng: &mut Lcg) -> f64 {
        match *self {
            Distribution::Fixed(v) => v,
            Distribution::Drawn(d) => d.draw(rng),
        }
    }

    /// The range a drawn value can take.
    fn range(&self) -> (f64, f64) {
        match *self {
            Distribution::Fixed(v) => (v, v),
            Distribution::Drawn(
                DrawnValue::Uniform { min, max }
                | DrawnValue::Normal { min, max, .. }
                | DrawnValue::Lognormal { min, max, .. },
            ) => (min, max),
        }
    }

    /// Every value it can draw lies in [lo, hi], and its parameters are sane.
    fn check(&self, src: &str, field: &str, lo: f64, hi: f64) -> Result<()> {
        let (a, b) = self.range();
        within(src, &format!("{field} (least value)"), a, lo, hi)?;
        within(src, &format!("{field} (greatest value)"), b, lo, hi)?;
        if a > b {
            return Err(Error::invalid(src, field, "needs min <= max"));
        }
        match *self {
            Distribution::Drawn(DrawnValue::Normal { mean, sd, .. }) => {
                within(src, &format!("{field}.mean"), mean, a, b)?;
                within(
                    src,
                    &format!("{field}.sd"),
                    sd,
                    0.0,
                    b - a + f64::MIN_POSITIVE,
                )?;
            }
            Distribution::Drawn(DrawnValue::Lognormal { median, sigma, .. }) => {
                within(src, &format!("{field}.median"), median, a, b)?;
                within(src, &format!("{field}.sigma"), sigma, 0.0, 3.0)?;
            }
            _ => {}
        }
        Ok(())
    }
}

impl DrawnValue {
    fn draw(&self, rng: &mut Lcg) -> f64 {
        match *self {
            DrawnValue::Uniform { min, max } => min + (max - min) * rng.uniform(),
            DrawnValue::Normal { mean, sd, min, max } => {
                truncated(rng, min, max, |r| mean + sd * r.normal())
            }
            DrawnValue::Lognormal {
                median,
                sigma,
                min,
                max,
            } => truncated(rng, min, max, |r| median * (sigma * r.normal()).exp()),
        }
    }
}

/// A draw inside [min, max] by rejection (the checked parameters put the mean or median inside,
/// so at least a fair share of draws land; after 1001 misses, the last clamped to the bounds).
fn truncated(rng: &mut Lcg, min: f64, max: f64, f: impl FnMut(&mut Lcg) -> f64) -> f64 {
    crate::ensemble::sample::first_within(rng, 1001, (min, max), f)
        .unwrap_or_else(|last| last.clamp(min, max))
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Layout {
    #[default]
    Uniform,
    Clustered,
}

/// `[meadow]`: a patch x ∈ x_range_m, z ∈ z_range_m of ground at height base_y_m.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeadowSpec {
    pub seed: u64,
    pub x_range_m: [f64; 2],
    pub z_range_m: [f64; 2],
    pub base_y_m: f64,
    /// Stems per m² of the patch (their number is the nearest integer to density × area).
    pub density_per_m2: f64,
    #[serde(default)]
    pub layout: Layout,
    /// Clustered: cluster centres per m², and the sd of a stem's offset from its centre [m].
    pub clusters_per_m2: Option<f64>,
    pub cluster_radius_m: Option<f64>,
    /// No stem base within this distance [m] of the root's start, across the stroke axis
    /// (room for the wing at t = 0).
    #[serde(default)]
    pub clear_radius_m: f64,
    pub height_m: Distribution,
    pub radius_m: Distribution,
    pub youngs_modulus_pa: Distribution,
    pub density_kg_m3: Distribution,
    #[serde(default = "super::scene::default_links")]
    pub links: usize,
    #[serde(default = "super::scene::default_stem_zeta")]
    pub damping_ratio: f64,
}

/// Most meadow stems of an ordinary run (about 1 kB each while dormant).
pub const MAX_MEADOW_STEMS: usize = 100_000;

impl MeadowSpec {
    /// Checks the fields (`big`: `time.allow_large`) and the ranges of what can be drawn: stem
    /// properties in the ranges of a `[[stem]]`.
    pub fn check(&self, src: &str, big: bool) -> Result<()> {
        let f = |n: &str| format!("meadow.{n}");
        for (name, r) in [("x_range_m", self.x_range_m), ("z_range_m", self.z_range_m)] {
            within(src, &f(name), r[0], -100.0, 100.0)?;
            within(src, &f(name), r[1], r[0], 100.0)?;
        }
        within(src, &f("base_y_m"), self.base_y_m, -100.0, 100.0)?;
        within(src, &f("density_per_m2"), self.density_per_m2, 0.0, 1e8)?;
        let n = self.count();
        let limit = if big { usize::MAX } else { MAX_MEADOW_STEMS };
        if n as f64 > limit as f64 {
            return Err(Error::invalid(
                src,
                "meadow.density_per_m2",
                format!("{n:.3e} stems on the patch: more than {MAX_MEADOW_STEMS} (set time.allow_large = true)"),
            ));
        }
        if self.layout == Layout::Clustered {
            let (Some(c), Some(r)) = (self.clusters_per_m2, self.cluster_radius_m) else {
                return Err(Error::invalid(
                    src,
                    "meadow.layout",
                    "\"clustered\" needs clusters_per_m2 and cluster_radius_m",
                ));
            };
            within(src, &f("clusters_per_m2"), c, 1e-6, 1e8)?;
            within(src, &f("cluster_radius_m"), r, 1e-6, 100.0)?;
        }
        within(src, &f("clear_radius_m"), self.clear_radius_m, 0.0, 100.0)?;
        self.height_m.check(src, &f("height_m"), 1e-5, 10.0)?;
        self.radius_m.check(src, &f("radius_m"), 1e-7, 0.1)?;
        self.youngs_modulus_pa
            .check(src, &f("youngs_modulus_pa"), 1e3, 1e12)?;
        self.density_kg_m3
            .check(src, &f("density_kg_m3"), 1.0, 1e5)?;
        let lim = if big {
            usize::MAX
        } else {
            super::scene::MAX_LINKS
        };
        crate::error::count_within(
            src,
            &f("links"),
            self.links,
            (1, lim),
            Some("set time.allow_large = true"),
        )?;
        within(src, &f("damping_ratio"), self.damping_ratio, 0.0, 10.0)?;
        if 2.0 * self.radius_m.range().1 >= self.height_m.range().0 / self.links as f64 {
            return Err(Error::invalid(
                src,
                "meadow.radius_m",
                "links must be longer than the stems are thick (fewer links, thinner or taller stems)",
            ));
        }
        Ok(())
    }

    fn area(&self) -> f64 {
        (self.x_range_m[1] - self.x_range_m[0]) * (self.z_range_m[1] - self.z_range_m[0])
    }

    /// Number of stems on the patch.
    pub fn count(&self) -> usize {
        (self.density_per_m2 * self.area()).round() as usize
    }

    /// The stems (bases in the patch, away from `root` by `clear_radius_m` in x–z).
    pub fn generate(&self, root: [f64; 3]) -> Vec<StemSpec> {
        let mut rng = Lcg::new(self.seed);
        let [x0, x1] = self.x_range_m;
        let [z0, z1] = self.z_range_m;
        let inside = |x: f64, z: f64| {
            (x0..=x1).contains(&x)
                && (z0..=z1).contains(&z)
                && (x - root[0]).hypot(z - root[2]) >= self.clear_radius_m
        };
        let centres: Vec<(f64, f64)> = match self.layout {
            Layout::Uniform => vec![],
            Layout::Clustered => {
                let k = ((self.clusters_per_m2.unwrap() * self.area()).round() as usize).max(1);
                (0..k)
                    .map(|_| {
                        (
                            x0 + (x1 - x0) * rng.uniform(),
                            z0 + (z1 - z0) * rng.uniform(),
                        )
                    })
                    .collect()
            }
        };
        let n = self.count();
        let mut stems = Vec::with_capacity(n);
        for _ in 0..n {
            // a base inside the patch and clear of the root (1000 tries, then this stem is not
            // placed: a patch all but covered by the clear disc)
            let mut base = None;
            for _ in 0..1000 {
                let (x, z) = match self.layout {
                    Layout::Uniform => (
                        x0 + (x1 - x0) * rng.uniform(),
                        z0 + (z1 - z0) * rng.uniform(),
                    ),
                    Layout::Clustered => {
                        let c = centres[((rng.uniform() * centres.len() as f64) as usize)
                            .min(centres.len() - 1)];
                        let r = self.cluster_radius_m.unwrap();
                        (c.0 + r * rng.normal(), c.1 + r * rng.normal())
                    }
                };
                if inside(x, z) {
                    base = Some([x, self.base_y_m, z]);
                    break;
                }
            }
            let Some(base_m) = base else { continue };
            stems.push(StemSpec {
                base_m,
                height_m: self.height_m.draw(&mut rng),
                radius_m: self.radius_m.draw(&mut rng),
                youngs_modulus_pa: self.youngs_modulus_pa.draw(&mut rng),
                density_kg_m3: self.density_kg_m3.draw(&mut rng),
                links: self.links,
                damping_ratio: self.damping_ratio,
            });
        }
        stems
    }
}
