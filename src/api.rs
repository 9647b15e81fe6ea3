//! The library's front door: one function per command of the CLI (modal, convergence, pulse,
//! sweep, static, fit, paper, clearance, hinge dissipation, spin-up, run a scene, compare,
//! ensemble, merge). Plain options in (SI, angles in degrees where the CLI takes degrees, every
//! default the CLI's), plain serialisable results out, and the CLI's files written into `out`
//! when one is given. The CLI and the Python bindings are two clients of it; every check of an
//! input lives here or below, so both refuse the same input with the same message. An option
//! refused here is named `<function>: field `<option>``  (the CLI says `--<option>`).
//!
//! ```no_run
//! use wingstrike::api::{self, PulseOptions, WingSource};
//! use wingstrike::fe::WingCase;
//! let wing = api::load_wing(&WingSource::Preset("yellowjacket-dried"))?;
//! let r = api::pulse(&wing, &PulseOptions::new(WingCase::Buckle, 0.02), None)?;
//! println!("ΔL = {:.3e} N m s", r.angular_impulse);
//! # Ok::<(), wingstrike::Error>(())
//! ```

use crate::ensemble::{shard, summary, Ensemble};
use crate::error::{count_within, Error, Result};
use crate::fe::{Deflection, LoadDirection, SwitchMode, WingCase, WingParams};
use crate::report::{OutDir, OutputStatus};
use crate::sandbox::checkpoint::CheckpointMeta;
use crate::sandbox::{self, run::RunSummary, run::Sandbox, scene::Scene};
use crate::study::{
    clearance, convergence, figures, fit, hinge_dissipation, modal, output, paper, pulse, spinup,
    static_dynamic, static_test, sweep, tip_load,
};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Where a wing comes from.
#[derive(Debug, Clone, Copy)]
pub enum WingSource<'a> {
    /// A built-in wing (`WingParams::PRESETS`).
    Preset(&'a str),
    /// A TOML wing file.
    File(&'a Path),
    /// TOML text; `source` names it in errors.
    Text { toml: &'a str, source: &'a str },
}

/// The wing of `src`, validated.
pub fn load_wing(src: &WingSource) -> Result<WingParams> {
    match *src {
        WingSource::File(p) => WingParams::from_toml_file(p),
        WingSource::Text { toml, source } => WingParams::from_toml_str(toml, source),
        WingSource::Preset(name) => WingParams::preset(name).ok_or_else(|| {
            Error::invalid(
                "wing",
                "preset",
                format!(
                    "unknown preset `{name}`; known: {}",
                    WingParams::PRESETS.join(", ")
                ),
            )
        }),
    }
}

/// `homog`, `cb` or `buckle`.
pub fn wing_case(source: &str, field: &str, name: &str) -> Result<WingCase> {
    match name {
        "homog" => Ok(WingCase::Homog),
        "cb" => Ok(WingCase::Cb),
        "buckle" => Ok(WingCase::Buckle),
        _ => Err(Error::invalid(
            source,
            field,
            format!("unknown wing case `{name}`; known: homog, cb, buckle"),
        )),
    }
}

/// `small` or `large`.
pub fn deflection(source: &str, field: &str, name: &str) -> Result<Deflection> {
    match name {
        "small" => Ok(Deflection::Small),
        "large" => Ok(Deflection::Large),
        _ => Err(Error::invalid(
            source,
            field,
            format!("unknown beam theory `{name}`; known: small, large"),
        )),
    }
}

/// The beam theory of a study: the option, else the wing file's, else small.
pub fn theory_of(option: Option<Deflection>, w: &WingParams) -> Deflection {
    option.or(w.deflection).unwrap_or(Deflection::Small)
}

/// Runs `f` and then finishes every output directory it opened (on this thread): published
/// with a `complete` manifest when it succeeded; discarded (the old directory kept) when it
/// failed; left as it is, checkpoint and all, when a run was stopped to be resumed. Every
/// function here that writes into `out` runs so: its directory is final when it returns. (A
/// scene run that failed on the way publishes its partial results itself, `failed`.)
pub fn finishing_outputs<T>(f: impl FnOnce() -> Result<T>) -> Result<T> {
    let r = f();
    match &r {
        Err(Error::Interrupted { .. }) => crate::report::abandon_outputs(),
        Err(_) => crate::report::discard_outputs()?,
        Ok(_) => crate::report::finish_outputs(OutputStatus::Complete)?,
    }
    r
}

fn open(out: Option<&Path>) -> Result<Option<OutDir>> {
    out.map(OutDir::create).transpose()
}

/// A progress callback that does nothing.
pub fn no_progress() {}

// ----- modal and convergence (Figs. 3, 7) ------------------------------------------------------

#[derive(Debug, Clone)]
pub struct ModalOptions {
    /// Element count (None: the wing's).
    pub elements: Option<usize>,
    pub modes: usize,
    /// None: the wing file's theory, else small.
    pub deflection: Option<Deflection>,
}

impl Default for ModalOptions {
    fn default() -> Self {
        ModalOptions {
            elements: None,
            modes: 4,
            deflection: None,
        }
    }
}

/// FE and exact natural frequencies and mode shapes of the three wings (Fig. 7); `out`: the
/// modal CSVs and Fig. 7.
pub fn modal(w: &WingParams, o: &ModalOptions, out: Option<&Path>) -> Result<modal::ModalStudy> {
    finishing_outputs(|| {
        let mut w = w.clone();
        if o.elements == Some(0) {
            return Err(Error::invalid("modal", "elements", "must be at least 1"));
        }
        count_within("modal", "modes", o.modes, (1, 50), None)?;
        w.elements = o.elements.unwrap_or(w.elements);
        let m = modal::run_modal(&w, o.modes, theory_of(o.deflection, &w))?;
        if let Some(dir) = open(out)? {
            output::write_modal(&m, &dir)?;
            figures::fig7(&m, &dir)?;
        }
        Ok(m)
    })
}

/// Fig. 3: frequencies against element count, and the dynamic convergence of a buckling run.
#[derive(Debug, Clone, Serialize)]
pub struct ConvergenceStudy {
    pub dynamics: convergence::DynamicConvergence,
    pub frequencies: Vec<convergence::FrequencySeries>,
}

impl ConvergenceStudy {
    pub fn table(&self) -> String {
        format!(
            "{}\n{}",
            output::frequency_convergence_table(&self.frequencies),
            output::dynamic_convergence_table(&self.dynamics)
        )
    }
}

pub fn convergence(
    w: &WingParams,
    deflection: Option<Deflection>,
    out: Option<&Path>,
) -> Result<ConvergenceStudy> {
    finishing_outputs(|| {
        let deflection = theory_of(deflection, w);
        let frequencies = convergence::frequency_convergence(w, 4, deflection)?;
        let dynamics = convergence::dynamic_convergence(
            w,
            paper::FIG9_TD_FRAC,
            paper::FIG9_THETA_C_DEG.to_radians(),
            deflection,
        )?;
        if let Some(dir) = open(out)? {
            output::write_frequency_convergence(&frequencies, &dir)?;
            output::write_dynamic_convergence(&dynamics, &dir)?;
            figures::fig3(&frequencies, &dir)?;
        }
        Ok(ConvergenceStudy {
            frequencies,
            dynamics,
        })
    })
}

// ----- one pulse, the sweep (§4.2, Figs. 8-10) -------------------------------------------------

#[derive(Debug, Clone)]
pub struct PulseOptions {
    pub case: WingCase,
    /// T_d / T_wb.
    pub td_frac: f64,
    /// None: the wing's θc.
    pub theta_c_deg: Option<f64>,
    pub steps: usize,
    pub elements: Option<usize>,
    /// Locate hinge transitions inside a step.
    pub event_location: bool,
    pub deflection: Option<Deflection>,
    /// Large deflection: the tip load turns with the tip section.
    pub follower: bool,
    /// Large deflection: HHT-α in [0, 1/3].
    pub hht_alpha: f64,
    /// Keep the time series and the stress map in the result (always, when writing `out`).
    pub record: bool,
}

impl PulseOptions {
    /// The CLI's defaults for a case and a pulse duration.
    pub fn new(case: WingCase, td_frac: f64) -> Self {
        PulseOptions {
            case,
            td_frac,
            theta_c_deg: None,
            steps: 500,
            elements: None,
            event_location: false,
            deflection: None,
            follower: false,
            hht_alpha: 0.0,
            record: false,
        }
    }

    /// The study's spec on wing `w`.
    pub fn spec(&self, w: &WingParams) -> Result<pulse::PulseSpec> {
        let mut spec = pulse::PulseSpec::paper(self.case, self.td_frac);
        spec.deflection = theory_of(self.deflection, w);
        spec.hht_alpha = self.hht_alpha;
        if self.follower {
            if spec.deflection == Deflection::Small {
                return Err(Error::invalid(
                    "pulse",
                    "follower",
                    "a follower load needs deflection large (the small wing's load never turns)",
                ));
            }
            spec.direction = LoadDirection::Follower;
        }
        spec.theta_c_rad = self.theta_c_deg.map(f64::to_radians);
        spec.steps = self.steps;
        spec.elements = self.elements;
        spec.switch = if self.event_location {
            SwitchMode::EventLocation
        } else {
            SwitchMode::EndOfStep
        };
        Ok(spec)
    }
}

/// One half-sine tip pulse (§4.2); `out`: the time series, Figs. 9-10 and `summary.json`.
pub fn pulse(w: &WingParams, o: &PulseOptions, out: Option<&Path>) -> Result<pulse::PulseResult> {
    finishing_outputs(|| {
        let mut spec = o.spec(w)?;
        spec.record = o.record || out.is_some();
        let mut r = pulse::run_pulse(w, &spec)?;
        if let Some(dir) = open(out)? {
            output::write_pulse_series(&r, &dir, "")?;
            figures::fig9(&[&r], &dir, "base_moment")?;
            figures::fig10(&[&r], &dir, "stress_map")?;
            // the summary is the result without its series
            let series = r.series.take();
            dir.write_json("summary.json", &r)?;
            r.series = series;
        }
        Ok(r)
    })
}

/// Fig. 8: the θc sweep for T_d = 1, 2, 10 % with the cb and homog wings; `progress` after
/// each run.
pub fn sweep(
    w: &WingParams,
    steps: usize,
    deflection: Option<Deflection>,
    out: Option<&Path>,
    progress: &(dyn Fn() + Sync),
) -> Result<sweep::Sweep> {
    finishing_outputs(|| {
        if steps == 0 {
            return Err(Error::invalid("sweep", "steps", "must be at least 1"));
        }
        let s = sweep::run_sweep_with(w, steps, theory_of(deflection, w), progress)?;
        if let Some(dir) = open(out)? {
            output::write_sweep(&s, &dir)?;
            figures::fig8(&s, &dir)?;
        }
        Ok(s)
    })
}

// ----- static tests (Fig. 6, a tip load) -------------------------------------------------------

/// Which static test.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StaticKind {
    /// Fig. 6, the wing trimmed at the costal break.
    Trimmed,
    /// Fig. 6, the intact wing.
    Intact,
    /// A dead tip force beside the exact solution.
    TipLoad,
}

impl StaticKind {
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "trimmed" => Ok(StaticKind::Trimmed),
            "intact" => Ok(StaticKind::Intact),
            "tip-load" => Ok(StaticKind::TipLoad),
            _ => Err(Error::invalid(
                "static",
                "test",
                format!("unknown test `{name}`; known: trimmed, intact, tip-load"),
            )),
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            StaticKind::Trimmed => "trimmed",
            StaticKind::Intact => "intact",
            StaticKind::TipLoad => "tip-load",
        }
    }
}

#[derive(Debug, Clone)]
pub struct StaticOptions {
    pub test: StaticKind,
    /// Fig. 6: the load cell's position along the wing [m].
    pub load_cell_x_m: Option<f64>,
    /// tip-load: the force across the undeformed span [N] (positive along −w).
    pub tip_force_n: Option<f64>,
    /// tip-load: `homog`, `cb` (intact hinge) or `buckled`.
    pub tip_case: Option<String>,
    pub deflection: Option<Deflection>,
    pub max_angle_deg: f64,
    pub step_deg: f64,
    /// intact, small wing: run the protocol dynamically at this base rate [deg/s].
    pub rate_deg_per_s: Option<f64>,
}

impl StaticOptions {
    pub fn new(test: StaticKind) -> Self {
        StaticOptions {
            test,
            load_cell_x_m: None,
            tip_force_n: None,
            tip_case: None,
            deflection: None,
            max_angle_deg: 30.0,
            step_deg: 1.0,
            rate_deg_per_s: None,
        }
    }
}

/// What a static test returns: the Fig. 6 protocol, its dynamic run, or the tip load.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum StaticOutcome {
    Protocol(static_test::StaticResult),
    Dynamic(static_dynamic::DynamicStaticResult),
    TipLoad(tip_load::TipLoadResult),
}

impl StaticOutcome {
    pub fn table(&self) -> String {
        match self {
            StaticOutcome::Protocol(r) => r.table(),
            StaticOutcome::Dynamic(r) => r.table(),
            StaticOutcome::TipLoad(r) => r.table(),
        }
    }
}

/// A static test; `out`: its CSV or JSON (and Fig. 6 for the protocol).
pub fn static_test(w: &WingParams, o: &StaticOptions, out: Option<&Path>) -> Result<StaticOutcome> {
    finishing_outputs(|| {
        let deflection = theory_of(o.deflection, w);
        let load_cell = || {
            o.load_cell_x_m.ok_or_else(|| {
                Error::invalid(
                    "static",
                    "load_cell_x",
                    format!("the {} test needs a load cell position X", o.test.name()),
                )
            })
        };
        if let Some(rate) = o.rate_deg_per_s {
            if o.test != StaticKind::Intact {
                return Err(Error::invalid(
                    "static",
                    "rate_deg_per_s",
                    "the dynamic test runs the intact protocol: test intact",
                ));
            }
            let spec = static_dynamic::DynamicStaticSpec {
                load_cell_x_m: load_cell()?,
                deflection,
                rate_deg_per_s: rate,
                max_angle_deg: o.max_angle_deg,
                steps_per_period: 200,
            };
            let r = static_dynamic::run_dynamic_static(w, &spec)?;
            if let Some(dir) = open(out)? {
                let rows = r
                    .samples
                    .iter()
                    .map(|s| vec![s.0, s.1, s.2, s.3 as u8 as f64]);
                dir.write_csv(
                    "static_dynamic.csv",
                    &[
                        "base_angle_deg",
                        "force_n",
                        "hinge_angle_rad",
                        "hinge_buckled",
                    ],
                    rows,
                )?;
            }
            return Ok(StaticOutcome::Dynamic(r));
        }
        if o.test == StaticKind::TipLoad {
            let p = o.tip_force_n.ok_or_else(|| {
                Error::invalid(
                    "static",
                    "tip_force_n",
                    "the tip-load test needs a tip force P",
                )
            })?;
            let cfg = match o.tip_case.as_deref() {
                Some("homog") => modal::Configuration::Homog,
                Some("cb") => modal::Configuration::Intact,
                Some("buckled") => modal::Configuration::Buckled,
                _ => {
                    return Err(Error::invalid(
                        "static",
                        "case",
                        "the tip-load test needs case homog, cb or buckled",
                    ))
                }
            };
            let r = tip_load::run_tip_load(w, cfg, deflection, p)?;
            if let Some(dir) = open(out)? {
                dir.write_json("tip_load.json", &r)?;
            }
            return Ok(StaticOutcome::TipLoad(r));
        }
        let spec = static_test::StaticSpec {
            test: if o.test == StaticKind::Trimmed {
                static_test::StaticTest::Trimmed
            } else {
                static_test::StaticTest::Intact
            },
            load_cell_x_m: load_cell()?,
            max_angle_deg: o.max_angle_deg,
            step_deg: o.step_deg,
            deflection,
        };
        let r = static_test::run_static(w, &spec)?;
        if let Some(dir) = open(out)? {
            r.write_csv(&dir, "static.csv")?;
            figures::fig6(&[&r], &dir, "force_vs_base_angle")?;
        }
        Ok(StaticOutcome::Protocol(r))
    })
}

// ----- Table 1 fit, the paper ------------------------------------------------------------------

/// One static test's measurements for the fit, and the file (or name) they came from.
#[derive(Debug, Clone)]
pub struct Measured {
    pub samples: Vec<fit::Measurement>,
    pub source: String,
    pub load_cell_x_m: f64,
}

impl Measured {
    /// Reads a `base_angle_deg,force_n,phase` CSV.
    pub fn from_csv(path: &Path, load_cell_x_m: f64) -> Result<Self> {
        Ok(Measured {
            samples: fit::read_measurements(path)?,
            source: path.display().to_string(),
            load_cell_x_m,
        })
    }
}

/// Table 1: E from the trimmed test, then k_T, α and θc from the intact test; `out`: fit.json.
pub fn fit(
    w: &WingParams,
    trimmed: &Measured,
    intact: &Measured,
    out: Option<&Path>,
) -> Result<fit::FitResult> {
    finishing_outputs(|| {
        let r = fit::fit(
            w,
            &trimmed.samples,
            trimmed.load_cell_x_m,
            &trimmed.source,
            &intact.samples,
            intact.load_cell_x_m,
            &intact.source,
        )?;
        if let Some(dir) = open(out)? {
            dir.write_json("fit.json", &r)?;
        }
        Ok(r)
    })
}

/// Every study and the reproduction table against the paper, written into `out`.
pub fn paper(w: &WingParams, out: &Path) -> Result<paper::PaperReport> {
    finishing_outputs(|| {
        let rep = paper::run_paper(w)?;
        rep.write(&OutDir::create(out)?)?;
        Ok(rep)
    })
}

// ----- clearance, hinge dissipation, spin-up ---------------------------------------------------

/// The post, the contact and the base motion of the clearance study (the large wing).
#[derive(Debug, Clone)]
pub struct ClearanceOptions {
    /// Post position r/L along the span.
    pub radius_frac: f64,
    pub post_radius_m: f64,
    /// Coulomb friction between wing and post.
    pub friction: f64,
    /// Adhesive pull-off force per node [N] (0: none).
    pub pull_off_n: f64,
    pub stiffness_n_per_m: f64,
    /// Base rotation rate (None: the paper's 2π·150 rad/s).
    pub rate_rad_per_s: Option<f64>,
    /// θc of the buckling wings [deg].
    pub theta_c_deg: Vec<f64>,
    pub time_step_s: f64,
    /// Largest base rotation after first contact.
    pub max_base_angle_deg: f64,
}

impl Default for ClearanceOptions {
    fn default() -> Self {
        let s = clearance::ClearanceSpec::default();
        ClearanceOptions {
            radius_frac: s.radius_frac,
            post_radius_m: s.post_radius_m,
            friction: s.friction,
            pull_off_n: s.pull_off_n,
            stiffness_n_per_m: s.stiffness_n_per_m,
            rate_rad_per_s: None,
            theta_c_deg: vec![2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 15.0, 19.1],
            time_step_s: s.time_step_s,
            max_base_angle_deg: 70.0,
        }
    }
}

impl ClearanceOptions {
    pub fn spec(&self) -> clearance::ClearanceSpec {
        let d = clearance::ClearanceSpec::default();
        clearance::ClearanceSpec {
            radius_frac: self.radius_frac,
            post_radius_m: self.post_radius_m,
            friction: self.friction,
            pull_off_n: self.pull_off_n,
            stiffness_n_per_m: self.stiffness_n_per_m,
            rate_rad_per_s: self.rate_rad_per_s.unwrap_or(d.rate_rad_per_s),
            time_step_s: self.time_step_s,
            max_base_angle_rad: self.max_base_angle_deg.to_radians(),
            ..d
        }
    }
}

/// §5's open question: does buckling clear a post with a smaller base angle and a lower peak
/// stress? `out`: clearance.json and its figure.
pub fn clearance(
    w: &WingParams,
    o: &ClearanceOptions,
    out: Option<&Path>,
) -> Result<clearance::ClearanceStudy> {
    finishing_outputs(|| {
        let r = clearance::run_clearance(w, &o.spec(), &o.theta_c_deg)?;
        if let Some(dir) = open(out)? {
            dir.write_json("clearance.json", &r)?;
            figures::clearance(&r, &dir)?;
        }
        Ok(r)
    })
}

/// The rate-dependent costal break: Fig. 8's pulses and a clearance case over the hinge dashpot
/// and the snap; `progress` after each run.
pub fn hinge_dissipation(
    w: &WingParams,
    spec: &hinge_dissipation::HingeDissipationSpec,
    out: Option<&Path>,
    progress: &(dyn Fn() + Sync),
) -> Result<hinge_dissipation::HingeDissipationStudy> {
    finishing_outputs(|| {
        let r = hinge_dissipation::run_hinge_dissipation(w, spec, progress)?;
        if let Some(dir) = open(out)? {
            dir.write_json("hinge_dissipation.json", &r)?;
            r.write_csv(&dir)?;
            figures::hinge_dissipation(&r, &dir)?;
        }
        Ok(r)
    })
}

/// One rate of the spin-up: the largest tip deflection, and whether the linear model diverged.
#[derive(Debug, Clone, Serialize)]
pub struct SpinupSummary {
    pub corotational_max_tip_m: f64,
    pub linear_diverged: bool,
    pub omega_rad_per_s: f64,
}

/// The spin-up of Simo & Vu-Quoc (1986) at each final rate [rad/s]; `out`: a CSV per rate and
/// the figure.
pub fn spinup(
    omega: &[f64],
    t_end_s: f64,
    time_step_s: f64,
    elements: usize,
    out: Option<&Path>,
) -> Result<Vec<spinup::SpinUpRun>> {
    finishing_outputs(|| {
        for om in omega {
            if !(om.is_finite() && *om != 0.0 && om.abs() <= 100.0) {
                return Err(Error::invalid(
                    "spinup",
                    "omega",
                    format!("each rate must be non-zero and at most 100 rad/s, got {om}"),
                ));
            }
        }
        if !(t_end_s.is_finite()
            && t_end_s > 0.0
            && time_step_s.is_finite()
            && time_step_s > 0.0
            && t_end_s / time_step_s <= 1e6)
        {
            return Err(Error::invalid(
                "spinup",
                "t_end_s",
                "need t_end_s > 0, time_step_s > 0 and at most 1e6 steps",
            ));
        }
        if !(2..=1000).contains(&elements) {
            return Err(Error::invalid("spinup", "elements", "must lie in 2..=1000"));
        }
        let runs = omega
            .iter()
            .map(|om| spinup::run_spinup(*om, t_end_s, time_step_s, elements))
            .collect::<Result<Vec<_>>>()?;
        if let Some(dir) = open(out)? {
            for r in &runs {
                let rows = (0..r.t.len())
                    .map(|k| vec![r.t[k], r.corotational_tip_m[k], r.linear_tip_m[k]]);
                dir.write_csv(
                    &format!("spinup_{}.csv", r.omega_rad_per_s),
                    &["t_s", "corotational_tip_m", "linear_tip_m"],
                    rows,
                )?;
            }
            figures::spinup(&runs, &dir)?;
        }
        Ok(runs)
    })
}

/// The spin-up runs' summaries (what `spinup --json` prints).
pub fn spinup_summary(runs: &[spinup::SpinUpRun]) -> Vec<SpinupSummary> {
    runs.iter()
        .map(|r| SpinupSummary {
            omega_rad_per_s: r.omega_rad_per_s,
            corotational_max_tip_m: r.corotational_max_m,
            linear_diverged: r.linear_diverged,
        })
        .collect()
}

// ----- scenes ----------------------------------------------------------------------------------

/// Where a scene comes from.
#[derive(Debug, Clone, Copy)]
pub enum SceneSource<'a> {
    File(&'a Path),
    /// TOML text; `source` names it in errors, `dir` is where its files are read from.
    Text {
        toml: &'a str,
        source: &'a str,
        dir: &'a Path,
    },
}

pub fn load_scene(src: &SceneSource) -> Result<Scene> {
    match *src {
        SceneSource::File(p) => Scene::from_file(p),
        SceneSource::Text { toml, source, dir } => {
            Scene::from_str_in(toml, source, dir.to_path_buf())
        }
    }
}

/// A scene run: the sandbox as it ended, its summary, and the error that stopped it early (the
/// summary then says `failed`, and the files of `out` keep what the run had).
pub struct SceneRun {
    pub sandbox: Sandbox,
    pub summary: RunSummary,
    pub failure: Option<Error>,
}

/// How a scene run may be stopped and resumed.
#[derive(Debug, Clone, Default)]
pub struct RunControl {
    /// Wall time between checkpoints [s] (None: a checkpoint only when stopped).
    pub checkpoint_every_s: Option<f64>,
    /// Set (by a SIGTERM handler, say) to stop the run after its step with a checkpoint.
    pub stop: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
}

impl RunControl {
    pub fn validate(&self) -> Result<()> {
        if let Some(t) = self.checkpoint_every_s {
            crate::error::within("run", "checkpoint_every_s", t, 1e-3, 1e7)?;
        }
        Ok(())
    }
    fn stopped(&self) -> bool {
        self.stop
            .as_ref()
            .is_some_and(|s| s.load(std::sync::atomic::Ordering::Relaxed))
    }
}

/// Runs a scene to its end (`progress(done, total)` after each coupled step); `out`: the
/// time series (streamed), strikes, figures and viewer data; `view`: also the HTML viewer
/// (into `out`, else `<scene>-view.html` here).
pub fn run_scene(
    scene: Scene,
    out: Option<&Path>,
    view: bool,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<SceneRun> {
    if let Some(p) = out {
        OutDir::check(p)?;
    }
    let sb = Sandbox::new(scene)?;
    run_sandbox(sb, out, view, progress)
}

/// [`run_scene`] for a sandbox already built (its cost estimate printed, say).
pub fn run_sandbox(
    sb: Sandbox,
    out: Option<&Path>,
    view: bool,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<SceneRun> {
    run_controlled(sb, out, view, &RunControl::default(), None, progress)
}

/// [`run_sandbox`] with checkpoints into `out` every `control.checkpoint_every_s` and when
/// `control.stop` is set (then an [`Error::Interrupted`], the outputs left for
/// [`resume_scene`]).
pub fn run_controlled(
    mut sb: Sandbox,
    out: Option<&Path>,
    view: bool,
    control: &RunControl,
    resumed: Option<&CheckpointMeta>,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<SceneRun> {
    control.validate()?;
    finishing_outputs(|| {
        let dir = match (out, resumed) {
            (Some(p), None) => Some(OutDir::create(p)?),
            (Some(p), Some(_)) => Some(OutDir::resume(p)?),
            (None, _) => None,
        };
        if let Some(dir) = &dir {
            // the time series goes to disk as the run makes it
            let header = sb.timeseries_header();
            let sink = match resumed.and_then(|m| m.timeseries_bytes) {
                Some(bytes) => dir.resume_csv("timeseries.csv", bytes)?,
                None => dir.stream_csv("timeseries.csv", &header)?,
            };
            sb.stream_timeseries(Box::new(sink));
        }
        let options = sandbox::checkpoint::RunOptions {
            view,
            checkpoint_every_s: control.checkpoint_every_s,
        };
        let mut last = std::time::Instant::now();
        let mut after_step = |sb: &mut Sandbox| -> Result<()> {
            let stop = control.stopped();
            let due = control
                .checkpoint_every_s
                .is_some_and(|t| last.elapsed().as_secs_f64() >= t);
            let Some(dir) = &dir else {
                return Ok(());
            };
            if stop || due {
                let bytes = sb.timeseries_sink().map(|s| s.sync()).transpose()?;
                let meta = CheckpointMeta::of(sb, options, bytes)?;
                let path = dir.join(crate::report::CHECKPOINT);
                sandbox::checkpoint::save(&path, &meta, sb)?;
                last = std::time::Instant::now();
                if stop {
                    if let Some(s) = sb.timeseries_sink() {
                        s.keep_for_resume();
                    }
                    return Err(Error::Interrupted {
                        checkpoint: path,
                        out: out.map(Path::to_path_buf).unwrap_or_default(),
                        t_s: sb.data.t,
                        step: sb.data.steps_done,
                    });
                }
            }
            Ok(())
        };
        let (sb, summary, failure) = sandbox::run::run_sandbox_with(sb, progress, &mut after_step)?;
        write_run_outputs(&sb, &summary, dir.as_ref(), view)?;
        if failure.is_some() {
            // the files keep what the run had; their manifests say it failed
            crate::report::finish_outputs(OutputStatus::Failed)?;
        }
        Ok(SceneRun {
            sandbox: sb,
            summary,
            failure,
        })
    })
}

/// A scene run's files: strikes, summary, figures, viewer data (and the viewer).
fn write_run_outputs(
    sb: &Sandbox,
    summary: &RunSummary,
    dir: Option<&OutDir>,
    view: bool,
) -> Result<()> {
    if dir.is_none() && !view {
        return Ok(());
    }
    let vd = sandbox::view::ViewData::from_run(sb, summary);
    match dir {
        Some(dir) => {
            sandbox::output::write_run(sb, summary, dir)?;
            sandbox::figures::run_figure(sb, summary, dir)?;
            dir.write_text(
                "view_data.json",
                &serde_json::to_string(&vd).map_err(|e| Error::Other(e.to_string()))?,
            )?;
            if view {
                crate::report::viewer::write(&dir.join("view.html"), &vd)?;
            }
        }
        None => {
            crate::report::viewer::write(Path::new(&format!("{}-view.html", summary.scene)), &vd)?
        }
    }
    Ok(())
}

/// Resumes the scene run that was stopped while writing `out` from its last checkpoint (in
/// `out.partial`); it ends with the files of the run that was never stopped.
pub fn resume_scene(
    out: &Path,
    control: &RunControl,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<SceneRun> {
    let path = crate::report::partial_path(out).join(crate::report::CHECKPOINT);
    if !path.exists() {
        return Err(Error::file(
            &path,
            "no checkpoint: the run into this directory finished, or was stopped before its first checkpoint (run the scene again)",
        ));
    }
    let (meta, data) = sandbox::checkpoint::load(&path)?;
    let sb = sandbox::checkpoint::restore(&path, &meta, data)?;
    let control = RunControl {
        checkpoint_every_s: control
            .checkpoint_every_s
            .or(meta.options.checkpoint_every_s),
        stop: control.stop.clone(),
    };
    run_controlled(
        sb,
        Some(out),
        meta.options.view,
        &control,
        Some(&meta),
        progress,
    )
}

/// Each collision of a scene beside the half-sine pulse of the same impulse and duration
/// (what `compare --json` prints).
#[derive(Debug, Clone, Serialize)]
pub struct CompareReport {
    pub collisions: Vec<sandbox::compare::Comparison>,
    pub scene: String,
}

/// Runs the scene, then the same flapping without obstacles (for what the collision itself
/// adds), and sets each strike beside its half-sine pulse; `out`: compare.json and the force
/// histories' figure.
pub fn compare(
    scene: Scene,
    out: Option<&Path>,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<CompareReport> {
    finishing_outputs(|| {
        let inertia = (scene.body.kind == sandbox::scene::BodyKind::Free)
            .then(|| scene.body.inertia_kg_m2.unwrap());
        let case = scene.wing.case;
        let mut free = scene.clone();
        free.stems.clear();
        free.leaves.clear();
        free.shapes.clear();
        free.meadow_stems.clear();
        let (sb, summary) = sandbox::run::run_scene(scene, progress)?;
        let mut fsb = Sandbox::new(free)?;
        // its moments where the strikes were (memory in the strikes, not the duration)
        fsb.data
            .obs
            .keep_moments_within(summary.collisions.iter().map(|c| (c.start, c.end)));
        for _ in 0..sb.data.steps_done {
            fsb.step()?;
        }
        let collisions = sandbox::compare::compare(
            sb.wing(),
            case,
            sb.model.deflection,
            &summary.collisions,
            inertia,
            &fsb.data.obs.moment_history,
        )?;
        let r = CompareReport {
            collisions,
            scene: summary.scene,
        };
        if let Some(dir) = open(out)? {
            dir.write_json("compare.json", &r)?;
            let histories: Vec<Vec<(f64, f64)>> = summary
                .collisions
                .iter()
                .filter(|c| c.duration > 0.0 && c.impulse != 0.0)
                .map(|c| c.force_history.clone())
                .collect();
            sandbox::figures::compare_figure(&r.collisions, &histories, &dir)?;
        }
        Ok(r)
    })
}

/// Writes the HTML viewer of a run directory made by `run_scene(.., out)`; returns its path.
pub fn view(run_dir: &Path) -> Result<PathBuf> {
    finishing_outputs(|| {
        if let Some(m) = crate::report::read_manifest(run_dir)? {
            if m.status == OutputStatus::Incomplete {
                return Err(Error::file(
                run_dir.join(crate::report::MANIFEST),
                "the run that wrote this directory did not finish (status incomplete): run it again",
            ));
            }
        }
        let p = run_dir.join("view_data.json");
        let text = std::fs::read_to_string(&p).map_err(|e| {
            Error::file(
                &p,
                format!(
                    "cannot read (make it with `wingstrike run SCENE --out {}`): {e}",
                    run_dir.display()
                ),
            )
        })?;
        let vd: sandbox::view::ViewData = serde_json::from_str(&text)
            .map_err(|e| Error::file(&p, format!("not viewer data: {e}")))?;
        let out = run_dir.join("view.html");
        crate::report::viewer::write(&out, &vd)?;
        Ok(out)
    })
}

// ----- ensembles -------------------------------------------------------------------------------

/// An ensemble run, whole or one shard of it.
#[derive(Debug, Clone)]
pub struct EnsembleRun {
    pub shard: shard::Shard,
    /// This run's records (the shard's, or all), in run order.
    pub records: Vec<RunRecord>,
    /// The statistics (a whole run only: a shard's come from `merge`).
    pub summary: Option<summary::Summary>,
}

pub use crate::ensemble::run::RunRecord;

/// Runs an ensemble (or shard `sh` of it) into `dir`, in parallel, resuming what a killed run
/// left; a whole run also writes results.csv, the statistics and the figures. `ck`: the scene
/// runs' checkpoints (when to write them, and the flag that stops the shard: then an
/// [`Error::Interrupted`], and the shard's next start resumes the runs it was in).
pub fn ensemble(
    e: &Ensemble,
    dir: &Path,
    sh: shard::Shard,
    ck: &crate::ensemble::run::Checkpointing,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<EnsembleRun> {
    finishing_outputs(|| {
        OutDir::check(dir)?;
        let records = shard::run_shard(e, dir, sh, ck, progress)?;
        let summary = if sh == shard::Shard::WHOLE {
            let d = OutDir::in_place(dir)?;
            Some(summary::write_all(&d, &shard::Layout::of(e), &records)?)
        } else {
            None
        };
        Ok(EnsembleRun {
            shard: sh,
            records,
            summary,
        })
    })
}

/// Merges the shards in `dir` into its results and statistics (the bytes of one machine's run).
pub fn merge(dir: &Path) -> Result<(shard::Layout, Vec<RunRecord>, summary::Summary)> {
    finishing_outputs(|| {
        let (layout, records) = shard::collect(dir)?;
        let d = OutDir::in_place(dir)?;
        let s = summary::write_all(&d, &layout, &records)?;
        Ok((layout, records, s))
    })
}
