//! Procedural meadows (`[meadow]`): stems on a rectangular patch of ground at a density per m²,
//! uniform or clustered (a Thomas process: cluster centres uniform, stems normal about them),
//! with distributed height, radius, modulus and density; seeded and reproducible. Meadow stems
//! start dormant (see `world.rs`), so a patch of 10⁵ costs memory, not solver steps.

use super::scene::StemSpec;
use crate::error::{within, Error, Result};
use crate::util::{Distribution, Stream};
use serde::Deserialize;

/// A stem property: a number, or a distribution drawn per stem.
#[derive(Debug, Clone)]
pub enum StemProperty {
    Fixed(f64),
    Drawn(Distribution),
}

impl<'de> Deserialize<'de> for StemProperty {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        use serde::de::Error as _;
        match toml::Value::deserialize(d)? {
            toml::Value::Float(x) => Ok(StemProperty::Fixed(x)),
            toml::Value::Integer(i) => Ok(StemProperty::Fixed(i as f64)),
            toml::Value::Table(t) => MeadowDistribution::deserialize(toml::Value::Table(t))
                .map(|m| StemProperty::Drawn(m.into()))
                .map_err(|e| D::Error::custom(format!("a meadow distribution: {e}"))),
            _ => Err(D::Error::custom(
                "a meadow stem property is a number or a distribution { kind = \"uniform\" | \"normal\" | \"lognormal\", … }",
            )),
        }
    }
}

/// A meadow file's spelling of a distribution (`kind`, and `min`/`max` for a uniform one).
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields, tag = "kind", rename_all = "lowercase")]
enum MeadowDistribution {
    Uniform {
        min: f64,
        max: f64,
    },
    Normal {
        mean: f64,
        sd: f64,
        min: f64,
        max: f64,
    },
    Lognormal {
        median: f64,
        sigma: f64,
        min: f64,
        max: f64,
    },
}

impl From<MeadowDistribution> for Distribution {
    fn from(m: MeadowDistribution) -> Self {
        match m {
            MeadowDistribution::Uniform { min, max } => Distribution::Uniform {
                low: min,
                high: max,
            },
            MeadowDistribution::Normal { mean, sd, min, max } => {
                Distribution::Normal { mean, sd, min, max }
            }
            MeadowDistribution::Lognormal {
                median,
                sigma,
                min,
                max,
            } => Distribution::Lognormal {
                median,
                sigma,
                min,
                max,
            },
        }
    }
}

impl StemProperty {
    fn draw(&self, rng: &mut Stream) -> f64 {
        match self {
            StemProperty::Fixed(v) => *v,
            StemProperty::Drawn(d) => d.draw_clamped(rng),
        }
    }

    /// The range a drawn value can take.
    fn range(&self) -> (f64, f64) {
        match self {
            StemProperty::Fixed(v) => (*v, *v),
            StemProperty::Drawn(d) => d.range(),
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
            StemProperty::Drawn(Distribution::Normal { mean, sd, .. }) => {
                within(src, &format!("{field}.mean"), mean, a, b)?;
                within(
                    src,
                    &format!("{field}.sd"),
                    sd,
                    0.0,
                    b - a + f64::MIN_POSITIVE,
                )?;
            }
            StemProperty::Drawn(Distribution::Lognormal { median, sigma, .. }) => {
                within(src, &format!("{field}.median"), median, a, b)?;
                within(src, &format!("{field}.sigma"), sigma, 0.0, 3.0)?;
            }
            _ => {}
        }
        Ok(())
    }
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
    pub height_m: StemProperty,
    pub radius_m: StemProperty,
    pub youngs_modulus_pa: StemProperty,
    pub density_kg_m3: StemProperty,
    #[serde(default = "super::scene::default_links")]
    pub links: usize,
    #[serde(default = "super::scene::default_stem_zeta")]
    pub damping_ratio: f64,
}

/// Most meadow stems of an ordinary run (about 1 kB each while dormant).
pub const MAX_MEADOW_STEMS: usize = 100_000;
/// Most stems (and clusters) of a meadow even with `time.allow_large` (before any allocation).
pub const MAX_MEADOW_STEMS_LARGE: usize = 10_000_000;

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
        let limit = if big {
            MAX_MEADOW_STEMS_LARGE
        } else {
            MAX_MEADOW_STEMS
        };
        // a count of stems or clusters past the limit, refused before anything is allocated
        let over = |field: &str, what: &str, k: f64| -> Result<()> {
            if k <= limit as f64 {
                return Ok(());
            }
            let hint = if big {
                ""
            } else {
                " (set time.allow_large = true)"
            };
            Err(Error::invalid(
                src,
                format!("meadow.{field}"),
                format!("{k:.3e} {what} on the patch: more than {limit}{hint}"),
            ))
        };
        over("density_per_m2", "stems", n as f64)?;
        if n == 0 {
            return Err(Error::invalid(
                src,
                "meadow.density_per_m2",
                format!(
                    "{:e} stems per m² on a patch of {:e} m² is no stem: raise the density or widen x_range_m and z_range_m",
                    self.density_per_m2,
                    self.area()
                ),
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
            over("clusters_per_m2", "clusters", (c * self.area()).round())?;
        }
        within(src, &f("clear_radius_m"), self.clear_radius_m, 0.0, 100.0)?;
        self.height_m.check(src, &f("height_m"), 1e-5, 10.0)?;
        self.radius_m.check(src, &f("radius_m"), 1e-7, 0.1)?;
        self.youngs_modulus_pa
            .check(src, &f("youngs_modulus_pa"), 1e3, 1e12)?;
        self.density_kg_m3
            .check(src, &f("density_kg_m3"), 1.0, 1e5)?;
        let lim = if big {
            super::scene::MAX_LINKS_LARGE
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

    /// The stems (bases in the patch, away from `root` by `clear_radius_m` in x–z); refused
    /// when the clear disc leaves no room for them.
    pub fn generate(&self, root: [f64; 3], src: &str) -> Result<Vec<StemSpec>> {
        let mut rng = Stream::of(self.seed, 0, 0);
        let [x0, x1] = self.x_range_m;
        let [z0, z1] = self.z_range_m;
        let on_patch = |x: f64, z: f64| (x0..=x1).contains(&x) && (z0..=z1).contains(&z);
        let clear = |x: f64, z: f64| (x - root[0]).hypot(z - root[2]) >= self.clear_radius_m;
        // tries that fell off the patch (a cluster's spread) and into the clear disc
        let (mut off_patch, mut in_disc) = (0usize, 0usize);
        let centres: Vec<(f64, f64)> = match (self.layout, self.clusters_per_m2) {
            (Layout::Clustered, Some(c)) => {
                let k = ((c * self.area()).round() as usize).max(1);
                (0..k)
                    .map(|_| {
                        (
                            x0 + (x1 - x0) * rng.uniform(),
                            z0 + (z1 - z0) * rng.uniform(),
                        )
                    })
                    .collect()
            }
            _ => vec![],
        };
        let n = self.count();
        let mut stems = Vec::with_capacity(n);
        for _ in 0..n {
            // a base inside the patch and clear of the root (1000 tries, then this stem is not
            // placed: a patch all but covered by the clear disc)
            let mut base = None;
            for _ in 0..1000 {
                let (x, z) = match (centres.is_empty(), self.cluster_radius_m) {
                    (false, Some(r)) => {
                        let c = centres[((rng.uniform() * centres.len() as f64) as usize)
                            .min(centres.len() - 1)];
                        (c.0 + r * rng.normal(), c.1 + r * rng.normal())
                    }
                    _ => (
                        x0 + (x1 - x0) * rng.uniform(),
                        z0 + (z1 - z0) * rng.uniform(),
                    ),
                };
                if !on_patch(x, z) {
                    off_patch += 1;
                } else if !clear(x, z) {
                    in_disc += 1;
                } else {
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
        // a patch all but covered by the clear disc: say so rather than place fewer stems
        if stems.len() < n && off_patch > in_disc && self.cluster_radius_m.is_some() {
            return Err(Error::invalid(
                src,
                "meadow.cluster_radius_m",
                format!(
                    "only {} of the {n} stems found a base on the patch: a cluster radius of {} m spreads most of them off it; shrink it or widen the patch",
                    stems.len(),
                    self.cluster_radius_m.unwrap_or(0.0)
                ),
            ));
        }
        if stems.len() < n {
            return Err(Error::invalid(
                src,
                "meadow.clear_radius_m",
                format!(
                    "only {} of the {n} stems found a base on the patch outside the clear disc of {} m around the root: shrink the disc or move the patch",
                    stems.len(),
                    self.clear_radius_m
                ),
            ));
        }
        Ok(stems)
    }
}
