//! Ensembles: many runs of one base (a scene, a pulse or a clearance case on a wing) with fields
//! varied by their path in the base, over grid axes (every run of a draw at each grid point, so
//! differences along an axis are paired) and random draws. A run is fully given by (ensemble file,
//! run id): `resolve` rebuilds its document. `sample` draws, `run` runs one and measures it,
//! `shard` keeps per-run records, shards and merges them, `summary` makes the statistics and
//! figures.

pub mod run;
pub mod sample;
pub mod shard;
pub mod summary;

use crate::error::{Error, Result};
use crate::sandbox::scene::Scene;
use sample::{range_values, Distribution, Drawn, Stream};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Most runs of one ensemble.
pub const MAX_RUNS: usize = 10_000_000;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct EnsembleFile {
    name: String,
    #[serde(default = "one")]
    draws: usize,
    #[serde(default)]
    seed: u64,
    base: BaseFile,
    #[serde(default)]
    axis: Vec<AxisFile>,
    #[serde(default)]
    vary: Vec<VaryFile>,
}

fn one() -> usize {
    1
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct BaseFile {
    /// A scene file (relative to the ensemble file).
    scene: Option<PathBuf>,
    /// A pulse run (`pulse` table) or a clearance case (`clearance` table) on a wing.
    pulse: Option<toml::Table>,
    clearance: Option<toml::Table>,
    /// The wing of a pulse or clearance base: a wing file, or a preset (default).
    wing: Option<PathBuf>,
    wing_preset: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct AxisFile {
    path: toml::Spanned<String>,
    values: Option<Vec<toml::Value>>,
    range: Option<RangeFile>,
    #[serde(default)]
    paired: bool,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RangeFile {
    start: f64,
    stop: f64,
    step: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct VaryFile {
    path: toml::Spanned<String>,
    distribution: String,
    low: Option<f64>,
    high: Option<f64>,
    mean: Option<f64>,
    sd: Option<f64>,
    median: Option<f64>,
    sigma: Option<f64>,
    min: Option<f64>,
    max: Option<f64>,
}

/// What each run is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BaseKind {
    Scene,
    Pulse,
    Clearance,
}

/// A grid axis: a field and its values.
#[derive(Debug, Clone)]
pub struct Axis {
    pub path: FieldPath,
    pub values: Vec<toml::Value>,
    pub paired: bool,
}

/// A randomly drawn field.
#[derive(Debug, Clone)]
pub struct Vary {
    pub path: FieldPath,
    pub distribution: Distribution,
}

/// A loaded, checked ensemble.
#[derive(Debug, Clone)]
pub struct Ensemble {
    pub name: String,
    /// The ensemble file as given (for messages) and its directory.
    pub source: String,
    pub draws: usize,
    pub seed: u64,
    pub kind: BaseKind,
    /// The base document (a scene, or `{pulse|clearance = …, wing = …}`).
    pub base: toml::Table,
    /// Directory the base's relative paths resolve against.
    pub base_dir: PathBuf,
    pub axes: Vec<Axis>,
    pub vary: Vec<Vary>,
    /// FNV-1a of the ensemble file, the base files and the wingstrike version (shards carry it).
    pub hash: String,
}

/// One run's coordinates and values.
#[derive(Debug, Clone)]
pub struct RunPoint {
    pub run_id: usize,
    pub draw: usize,
    /// Index into each axis's values.
    pub grid: Vec<usize>,
    /// The drawn value of each `vary` (None: its truncation rejected every draw).
    pub drawn: Vec<Option<Drawn>>,
}

/// A field's path in the base document: `wing.theta_c_deg`, `stem[0].base_m[1]`.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldPath {
    pub text: String,
    segs: Vec<(String, Vec<usize>)>,
    /// Line of the path in the ensemble file.
    pub line: usize,
}

impl FieldPath {
    fn parse(text: &str, line: usize, src: &str) -> Result<Self> {
        let bad = |why: &str| {
            Error::invalid(
                format!("{src}:{line}"),
                "path",
                format!("`{text}` is not a field path ({why}); write e.g. wing.theta_c_deg or stem[0].base_m[1]"),
            )
        };
        let mut segs = vec![];
        for part in text.split('.') {
            let (name, mut rest) = match part.find('[') {
                Some(i) => (&part[..i], &part[i..]),
                None => (part, ""),
            };
            if name.is_empty()
                || !name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
            {
                return Err(bad("a name of letters, digits, _ or - before each dot"));
            }
            let mut idx = vec![];
            while !rest.is_empty() {
                let close = rest.find(']').ok_or_else(|| bad("an unclosed ["))?;
                if !rest.starts_with('[') {
                    return Err(bad("text after ]"));
                }
                let n: usize = rest[1..close]
                    .parse()
                    .map_err(|_| bad("an index that is not a whole number"))?;
                idx.push(n);
                rest = &rest[close + 1..];
            }
            segs.push((name.to_string(), idx));
        }
        Ok(FieldPath {
            text: text.to_string(),
            segs,
            line,
        })
    }

    /// Sets the field in `doc` (missing tables on the way are made; indices must exist).
    pub fn set(
        &self,
        doc: &mut toml::Table,
        value: toml::Value,
    ) -> std::result::Result<(), String> {
        let mut table = doc;
        let last = self.segs.len() - 1;
        for (k, (name, idx)) in self.segs.iter().enumerate() {
            if idx.is_empty() && k == last {
                table.insert(name.clone(), value);
                return Ok(());
            }
            let entry = if idx.is_empty() {
                table
                    .entry(name.clone())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            } else {
                table
                    .get_mut(name)
                    .ok_or_else(|| format!("the base has no `{name}` to index"))?
            };
            let mut v = entry;
            for (j, &i) in idx.iter().enumerate() {
                let arr = v
                    .as_array_mut()
                    .ok_or_else(|| format!("`{name}` is not an array"))?;
                let len = arr.len();
                v = arr
                    .get_mut(i)
                    .ok_or_else(|| format!("`{name}` has {len} entries, no [{i}]"))?;
                if k == last && j == idx.len() - 1 {
                    *v = value;
                    return Ok(());
                }
            }
            table = v
                .as_table_mut()
                .ok_or_else(|| format!("`{name}` is not a table"))?;
        }
        Ok(())
    }
}

/// The product of axis lengths, saturating: a product past usize is over every limit, never a
/// wrapped small count.
pub fn grid_points(lens: impl IntoIterator<Item = usize>) -> usize {
    lens.into_iter().fold(1usize, |n, k| n.saturating_mul(k))
}

/// FNV-1a, 64 bits, as 16 hex digits.
pub fn fnv1a(parts: &[&[u8]]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for p in parts {
        for b in p.iter().chain(&[0xff]) {
            h ^= *b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    format!("{h:016x}")
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// The base of an ensemble: its kind, its document (the scene's, or `{pulse|clearance, wing}`)
/// and the directory its paths resolve against; the texts it read are pushed to `hashed`.
fn read_base(
    b: &BaseFile,
    source: &str,
    dir: &Path,
    hashed: &mut Vec<Vec<u8>>,
) -> Result<(BaseKind, toml::Table, PathBuf)> {
    let inv = |field: &str, why: &str| Error::invalid(source, field, why);
    let (kind, key, table) = match (&b.scene, &b.pulse, &b.clearance) {
        (Some(scene), None, None) => {
            if b.wing.is_some() || b.wing_preset.is_some() {
                return Err(inv(
                    "base.wing",
                    "a scene names its wing itself ([wing] in the scene); vary wing.* instead",
                ));
            }
            let p = dir.join(scene);
            let t = read(&p, "base scene")?;
            hashed.push(t.as_bytes().to_vec());
            let name = p.display().to_string();
            let doc: toml::Table = toml::from_str(&t).map_err(|e| Error::toml(&name, &t, &e))?;
            // the scene's own checks, once, before any run; the files it names (wing file,
            // kinematics table) are part of the ensemble's identity
            let scene = Scene::from_str_in(&t, &name, parent(&p))?;
            for f in scene.input_files() {
                hashed.push(read(&f, "file the base scene names")?.into_bytes());
            }
            return Ok((BaseKind::Scene, doc, parent(&p)));
        }
        (None, Some(p), None) => (BaseKind::Pulse, "pulse", p.clone()),
        (None, None, Some(c)) => (BaseKind::Clearance, "clearance", c.clone()),
        _ => {
            return Err(inv(
                "base",
                "give exactly one of scene = \"FILE\", [base.pulse] or [base.clearance]",
            ))
        }
    };
    let (wing_text, wing_source) = match (&b.wing, &b.wing_preset) {
        (Some(_), Some(_)) => return Err(inv("base.wing", "give wing or wing_preset, not both")),
        (Some(w), None) => {
            let p = dir.join(w);
            let t = read(&p, "wing file")?;
            let name = p.display().to_string();
            crate::fe::WingParams::from_toml_str(&t, &name)?;
            (t, name)
        }
        (None, preset) => {
            let name = preset.as_deref().unwrap_or("yellowjacket-dried");
            let w = crate::fe::WingParams::preset(name).ok_or_else(|| {
                inv(
                    "base.wing_preset",
                    &format!("no preset `{name}` (known: yellowjacket-dried)"),
                )
            })?;
            (w.to_toml()?, format!("preset {name}"))
        }
    };
    hashed.push(wing_text.as_bytes().to_vec());
    let wing: toml::Table =
        toml::from_str(&wing_text).map_err(|e| Error::toml(&wing_source, &wing_text, &e))?;
    let mut doc = toml::Table::new();
    doc.insert(key.into(), toml::Value::Table(table));
    doc.insert("wing".into(), toml::Value::Table(wing));
    Ok((kind, doc, dir.to_path_buf()))
}

fn read(path: &Path, what: &str) -> Result<String> {
    crate::util::read_input(path, what)
}

impl Ensemble {
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = read(path, "ensemble file")?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Self::from_str_in(&text, &path.display().to_string(), &dir)
    }

    /// Parses and checks an ensemble; relative paths resolve against `dir`.
    pub fn from_str_in(text: &str, source: &str, dir: &Path) -> Result<Self> {
        let f: EnsembleFile = toml::from_str(text).map_err(|e| Error::toml(source, text, &e))?;
        let inv = |field: &str, why: String| Error::invalid(source, field, why);
        if f.draws == 0 {
            return Err(inv("draws", "must be at least 1".into()));
        }
        if f.name.trim().is_empty() || f.name.chars().any(char::is_control) || f.name.len() > 200 {
            return Err(inv(
                "name",
                format!(
                    "`{}` is not a name: 1 to 200 characters, none of them control characters",
                    crate::util::excerpt(&f.name, 60)
                ),
            ));
        }
        let mut hashed: Vec<Vec<u8>> = vec![text.as_bytes().to_vec()];
        let (kind, base, base_dir) = read_base(&f.base, source, dir, &mut hashed)?;
        let mut axes = vec![];
        let mut paired = 0;
        for a in &f.axis {
            let line = line_of(text, a.path.span().start);
            let path = FieldPath::parse(a.path.get_ref(), line, source)?;
            let at = format!("{source}:{line}");
            let values = match (&a.values, &a.range) {
                (Some(v), None) if !v.is_empty() => v.clone(),
                (None, Some(r)) => range_values(r.start, r.stop, r.step)
                    .ok_or_else(|| {
                        Error::invalid(
                            &at,
                            "range",
                            "needs finite start <= stop and step > 0, at most 100000 values",
                        )
                    })?
                    .into_iter()
                    .map(toml::Value::Float)
                    .collect(),
                _ => {
                    return Err(Error::invalid(
                        &at,
                        "values",
                        format!(
                            "axis `{}` needs a non-empty `values` list or a `range`, not both",
                            path.text
                        ),
                    ))
                }
            };
            paired += a.paired as usize;
            axes.push(Axis {
                path,
                values,
                paired: a.paired,
            });
        }
        if paired > 1 {
            return Err(inv(
                "axis.paired",
                "at most one axis is the paired one".into(),
            ));
        }
        let mut vary = vec![];
        for v in &f.vary {
            let line = line_of(text, v.path.span().start);
            let path = FieldPath::parse(v.path.get_ref(), line, source)?;
            vary.push(Vary {
                distribution: distribution(v, &format!("{source}:{line}"), &path.text)?,
                path,
            });
        }
        let mut seen: Vec<&str> = vec![];
        for p in axes
            .iter()
            .map(|a| &a.path)
            .chain(vary.iter().map(|v| &v.path))
        {
            if seen.contains(&p.text.as_str()) {
                return Err(Error::invalid(
                    format!("{source}:{}", p.line),
                    "path",
                    format!("`{}` is varied twice", p.text),
                ));
            }
            seen.push(&p.text);
        }
        hash_axis_files(&axes, &base_dir, source, &mut hashed)?;
        hashed.push(env!("CARGO_PKG_VERSION").as_bytes().to_vec());
        let parts: Vec<&[u8]> = hashed.iter().map(Vec::as_slice).collect();
        let e = Ensemble {
            name: f.name,
            source: source.to_string(),
            draws: f.draws,
            seed: f.seed,
            kind,
            base,
            base_dir,
            axes,
            vary,
            hash: fnv1a(&parts),
        };
        if e.total_runs() > MAX_RUNS {
            return Err(inv(
                "draws",
                format!(
                    "{} runs (draws × grid points) is over the limit {MAX_RUNS}",
                    e.total_runs()
                ),
            ));
        }
        e.check_fields_take_effect()?;
        Ok(e)
    }

    /// Grid points: the product of the axes' lengths (see [`grid_points`]).
    pub fn grid_len(&self) -> usize {
        grid_points(self.axes.iter().map(|a| a.values.len()))
    }

    pub fn total_runs(&self) -> usize {
        self.draws.saturating_mul(self.grid_len())
    }

    /// Run `id`'s draw, grid point and drawn values.
    pub fn point(&self, run_id: usize) -> RunPoint {
        let g = self.grid_len();
        let draw = run_id / g;
        let lens: Vec<usize> = self.axes.iter().map(|a| a.values.len()).collect();
        RunPoint {
            run_id,
            draw,
            grid: sample::grid_digits(run_id % g, &lens),
            drawn: self
                .vary
                .iter()
                .enumerate()
                .map(|(k, v)| {
                    v.distribution
                        .draw(&mut Stream::of(self.seed, draw as u64, k as u64))
                })
                .collect(),
        }
    }

    /// The fully resolved document of a run: the base with every axis value and draw set.
    pub fn resolve(&self, p: &RunPoint) -> Result<toml::Table> {
        let mut doc = self.base.clone();
        for (a, &i) in self.axes.iter().zip(&p.grid) {
            self.set(&mut doc, &a.path, a.values[i].clone())?;
        }
        for (v, d) in self.vary.iter().zip(&p.drawn) {
            let value = match d {
                Some(Drawn::Real(x)) => toml::Value::Float(*x),
                Some(Drawn::Int(n)) => toml::Value::Integer(*n),
                None => {
                    return Err(Error::invalid(
                        format!("{}:{}", self.source, v.path.line),
                        v.path.text.clone(),
                        format!(
                            "its truncation bounds rejected {} draws in a row: widen min/max",
                            sample::MAX_REJECTIONS
                        ),
                    ))
                }
            };
            self.set(&mut doc, &v.path, value)?;
        }
        Ok(doc)
    }

    fn set(&self, doc: &mut toml::Table, path: &FieldPath, value: toml::Value) -> Result<()> {
        // an integer field (a seed, a count) given a whole float keeps its type
        let value = match value {
            toml::Value::Float(x)
                if x.fract() == 0.0 && x.abs() < 9e15 && self.is_integer_at(path) =>
            {
                toml::Value::Integer(x as i64)
            }
            v => v,
        };
        path.set(doc, value).map_err(|why| {
            Error::invalid(
                format!("{}:{}", self.source, path.line),
                path.text.clone(),
                why,
            )
        })
    }

    /// The base holds an integer at `path` (a seed, a count).
    fn is_integer_at(&self, path: &FieldPath) -> bool {
        lookup(&self.base, path).is_some_and(|v| v.is_integer())
    }

    /// The run as TOML text (what `--show-run` prints).
    pub fn show_run(&self, run_id: usize) -> Result<String> {
        if run_id >= self.total_runs() {
            return Err(Error::invalid(
                &self.source,
                "--show-run",
                format!(
                    "run {run_id} does not exist (runs 0..{})",
                    self.total_runs()
                ),
            ));
        }
        let doc = self.resolve(&self.point(run_id))?;
        let head = match self.kind {
            BaseKind::Scene => format!(
                "# run {run_id} of ensemble `{}`: a scene (relative paths resolve against {})\n",
                self.name,
                self.base_dir.display()
            ),
            _ => format!("# run {run_id} of ensemble `{}`\n", self.name),
        };
        Ok(head + &toml::to_string(&doc).map_err(|e| Error::Other(e.to_string()))?)
    }

    /// Each varied field must change the run it builds: two values are set in the base and the
    /// built runs compared (a field shadowed by another, or one the run ignores, is refused).
    fn check_fields_take_effect(&self) -> Result<()> {
        // the base as written must pass its own command's checks on every field the ensemble
        // does not vary (a follower load on a wing whose sections never turn, say)
        if let Err(Error::Invalid { field, reason, .. }) = run::build_fingerprint(self, &self.base)
        {
            let bare = field.trim_start_matches("--");
            let varied = self
                .axes
                .iter()
                .map(|a| &a.path.text)
                .chain(self.vary.iter().map(|v| &v.path.text))
                .any(|p| p.ends_with(bare));
            if !varied {
                return Err(Error::invalid(
                    &self.source,
                    format!("base.{bare}"),
                    format!("every run would be refused: {reason}"),
                ));
            }
        }
        let base_point = RunPoint {
            run_id: 0,
            draw: 0,
            grid: vec![0; self.axes.len()],
            drawn: vec![],
        };
        let mut base = self.base.clone();
        for (a, &i) in self.axes.iter().zip(&base_point.grid) {
            self.set(&mut base, &a.path, a.values[i].clone())?;
        }
        self.check_axis_values_read(&base)?;
        let probes: Vec<(&FieldPath, toml::Value, toml::Value)> = self
            .axes
            .iter()
            .filter(|a| a.values.len() > 1)
            .map(|a| (&a.path, a.values[0].clone(), a.values[1].clone()))
            .chain(self.vary.iter().map(|v| {
                let (x, y) = v.distribution.two_values();
                (&v.path, x, y)
            }))
            .collect();
        for (path, x, y) in probes {
            // a path the base cannot take is the file's error; a run that the value makes
            // invalid is that run's (it is refused when run)
            let mut docs = [base.clone(), base.clone()];
            self.set(&mut docs[0], path, x.clone())?;
            self.set(&mut docs[1], path, y.clone())?;
            let (a, b) = (
                run::build_fingerprint(self, &docs[0]),
                run::build_fingerprint(self, &docs[1]),
            );
            match (a, b) {
                (Ok(a), Ok(b)) if a == b => {
                    return Err(Error::invalid(
                        format!("{}:{}", self.source, path.line),
                        path.text.clone(),
                        format!("setting it to {x} or to {y} builds the same run: the field is shadowed (a beam's own value over the wing's, say) or not used by this base"),
                    ))
                }
                (Err(e), _) | (_, Err(e)) if !matches!(e, Error::Invalid { .. }) => {
                    return Err(Error::invalid(
                        format!("{}:{}", self.source, path.line),
                        path.text.clone(),
                        format!("the base with this field set does not build: {e}"),
                    ))
                }
                _ => {}
            }
        }
        Ok(())
    }
}

/// The contents of the files an axis names (wing.file, kinematics.file = [...]) into the
/// ensemble's identity; a file that cannot be read is refused, naming the axis.
fn hash_axis_files(
    axes: &[Axis],
    base_dir: &Path,
    source: &str,
    hashed: &mut Vec<Vec<u8>>,
) -> Result<()> {
    for a in axes.iter().filter(|a| a.path.text.ends_with(".file")) {
        for f in a.values.iter().filter_map(|v| v.as_str()) {
            let t = read(&base_dir.join(f), "file an axis names").map_err(|e| {
                Error::invalid(
                    format!("{source}:{}", a.path.line),
                    a.path.text.clone(),
                    format!("value `{f}`: {e}"),
                )
            })?;
            hashed.push(t.into_bytes());
        }
    }
    Ok(())
}

impl Ensemble {
    /// Every axis value can be read as its field (a known variant, the field's type): each
    /// string value and the first value of each other TOML type, set alone into the base at
    /// its first grid point. A value out of range only beside other values is left to its run.
    fn check_axis_values_read(&self, base: &toml::Table) -> Result<()> {
        for a in &self.axes {
            let mut kinds: Vec<&str> = vec![];
            for v in &a.values {
                if !v.is_str() {
                    if kinds.contains(&v.type_str()) {
                        continue;
                    }
                    kinds.push(v.type_str());
                }
                let mut doc = base.clone();
                self.set(&mut doc, &a.path, v.clone())?;
                if let Err(Error::Invalid { reason, .. }) = run::build_fingerprint(self, &doc) {
                    if reason.contains("TOML parse error") {
                        let why = reason.lines().last().unwrap_or("").trim().to_string();
                        return Err(Error::invalid(
                            format!("{}:{}", self.source, a.path.line),
                            a.path.text.clone(),
                            format!("value {v} cannot be read as this field: {why}"),
                        ));
                    }
                }
            }
        }
        Ok(())
    }
}

fn lookup<'a>(doc: &'a toml::Table, path: &FieldPath) -> Option<&'a toml::Value> {
    let mut t = doc;
    let last = path.segs.len() - 1;
    for (k, (name, idx)) in path.segs.iter().enumerate() {
        let mut v = t.get(name)?;
        for &i in idx {
            v = v.as_array()?.get(i)?;
        }
        if k == last {
            return Some(v);
        }
        t = v.as_table()?;
    }
    None
}

fn parent(p: &Path) -> PathBuf {
    p.parent().map(Path::to_path_buf).unwrap_or_default()
}

/// The distribution of one `[[vary]]`: the keys its kind needs, none it does not take, and a
/// truncation that keeps some of it.
fn distribution(v: &VaryFile, at: &str, path: &str) -> Result<Distribution> {
    let f = VaryFields { v, at, path };
    let d = match v.distribution.as_str() {
        "uniform" | "integer" => f.uniform_or_integer()?,
        "normal" => f.normal()?,
        "lognormal" => f.lognormal()?,
        other => {
            return Err(Error::invalid(
                at,
                "distribution",
                format!("`{other}` is not one of uniform, normal, lognormal, integer"),
            ))
        }
    };
    // a truncation that keeps almost nothing is refused now, not at run time
    let mut s = Stream::of(0, 0, 0);
    if d.draw(&mut s).is_none() {
        return Err(Error::invalid(
            at,
            "min",
            format!("`{path}`: the bounds [min, max] keep almost none of the distribution"),
        ));
    }
    Ok(d)
}

/// A `[[vary]]` table being read: its keys, where it is (`at`) and the field it varies.
struct VaryFields<'a> {
    v: &'a VaryFile,
    at: &'a str,
    path: &'a str,
}

impl VaryFields<'_> {
    fn need(&self, name: &str, x: Option<f64>) -> Result<f64> {
        match x {
            Some(x) if x.is_finite() => Ok(x),
            Some(x) => Err(Error::invalid(
                self.at,
                name,
                format!("must be finite, got {x}"),
            )),
            None => Err(Error::invalid(
                self.at,
                name,
                format!(
                    "`{}`: distribution `{}` needs `{name}`",
                    self.path, self.v.distribution
                ),
            )),
        }
    }

    fn unused(&self, names: &[(&str, Option<f64>)]) -> Result<()> {
        for (n, x) in names {
            if x.is_some() {
                return Err(Error::invalid(
                    self.at,
                    *n,
                    format!(
                        "`{}`: distribution `{}` takes no `{n}`",
                        self.path, self.v.distribution
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The truncation [min, max] (either side open).
    fn bounds(&self) -> Result<(f64, f64)> {
        let (lo, hi) = (
            self.v.min.unwrap_or(f64::NEG_INFINITY),
            self.v.max.unwrap_or(f64::INFINITY),
        );
        if lo.is_nan() || hi.is_nan() || lo >= hi {
            return Err(Error::invalid(
                self.at,
                "min",
                format!("`{}`: needs min < max, got {lo} and {hi}", self.path),
            ));
        }
        Ok((lo, hi))
    }

    fn uniform_or_integer(&self) -> Result<Distribution> {
        let (v, path) = (self.v, self.path);
        self.unused(&[
            ("mean", v.mean),
            ("sd", v.sd),
            ("median", v.median),
            ("sigma", v.sigma),
            ("min", v.min),
            ("max", v.max),
        ])?;
        let (low, high) = (self.need("low", v.low)?, self.need("high", v.high)?);
        if low >= high {
            return Err(Error::invalid(
                self.at,
                "high",
                format!("`{path}`: needs low < high, got {low} and {high}"),
            ));
        }
        if v.distribution == "uniform" {
            Ok(Distribution::Uniform { low, high })
        } else {
            if low.fract() != 0.0 || high.fract() != 0.0 {
                return Err(Error::invalid(
                    self.at,
                    "low",
                    format!("`{path}`: integer bounds must be whole numbers, got {low} and {high}"),
                ));
            }
            if low.abs() > 9e15 || high.abs() > 9e15 {
                return Err(Error::invalid(
                    self.at,
                    if low.abs() > 9e15 { "low" } else { "high" },
                    format!("`{path}`: integer bounds must lie within ±9e15 (where every whole number is exact), got {low} and {high}"),
                ));
            }
            Ok(Distribution::Integer {
                low: low as i64,
                high: high as i64,
            })
        }
    }

    fn normal(&self) -> Result<Distribution> {
        let (v, path) = (self.v, self.path);
        self.unused(&[
            ("low", v.low),
            ("high", v.high),
            ("median", v.median),
            ("sigma", v.sigma),
        ])?;
        let (mean, sd) = (self.need("mean", v.mean)?, self.need("sd", v.sd)?);
        if sd <= 0.0 {
            return Err(Error::invalid(
                self.at,
                "sd",
                format!("`{path}`: must be > 0, got {sd}"),
            ));
        }
        let (min, max) = self.bounds()?;
        Ok(Distribution::Normal { mean, sd, min, max })
    }

    fn lognormal(&self) -> Result<Distribution> {
        let (v, path) = (self.v, self.path);
        self.unused(&[
            ("low", v.low),
            ("high", v.high),
            ("mean", v.mean),
            ("sd", v.sd),
        ])?;
        let (median, sigma) = (self.need("median", v.median)?, self.need("sigma", v.sigma)?);
        if median <= 0.0 || sigma <= 0.0 {
            return Err(Error::invalid(
                self.at,
                "sigma",
                format!("`{path}`: median and sigma must be > 0, got {median} and {sigma}"),
            ));
        }
        let (min, max) = self.bounds()?;
        Ok(Distribution::Lognormal {
            median,
            sigma,
            min,
            max,
        })
    }
}

impl Distribution {
    /// Two distinct values inside the distribution (for the take-effect check).
    fn two_values(&self) -> (toml::Value, toml::Value) {
        use toml::Value::{Float, Integer};
        let clip = |x: f64, lo: f64, hi: f64| x.clamp(lo, hi);
        match *self {
            Distribution::Uniform { low, high } => (
                Float(low + 0.25 * (high - low)),
                Float(low + 0.75 * (high - low)),
            ),
            Distribution::Normal { mean, sd, min, max } => {
                let (a, b) = (
                    clip(mean - 0.5 * sd, min, max),
                    clip(mean + 0.5 * sd, min, max),
                );
                (
                    Float(a),
                    Float(if a == b {
                        0.5 * (a + max.min(a + sd))
                    } else {
                        b
                    }),
                )
            }
            Distribution::Lognormal {
                median,
                sigma,
                min,
                max,
            } => (
                Float(clip(median * (-0.5 * sigma).exp(), min, max)),
                Float(clip(median * (0.5 * sigma).exp(), min, max)),
            ),
            Distribution::Integer { low, high } => (Integer(low), Integer(high)),
        }
    }
}
