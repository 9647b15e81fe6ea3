//! Every command's options: the one place that names an option, its help, its default, its
//! range and its checks. The CLI derives its flags from these types (clap, behind the `cli`
//! feature: `--steps` is the field `steps`, its help the field's doc line, its default the
//! type's), Python and ensembles deserialise into them (serde, unknown fields refused), and
//! each type's `validate` (or the study spec it builds) runs on every path. A refused option is
//! named `<command>: field `<option>``.

use crate::error::{count_within, within, Error, Result};
use crate::fe::{Deflection, LoadDirection, SwitchMode, WingCase, WingParams};
use crate::study::{clearance, hinge_dissipation, pulse, static_test, tip_load};
use serde::{Deserialize, Serialize};

/// The beam theory of a study: the option, else the wing file's, else the paper's (small).
pub fn theory_of(option: Option<Deflection>, w: &WingParams) -> Deflection {
    Deflection::resolve(option, w, Deflection::STUDY_DEFAULT)
}

/// A value of a serde-named type from its name (the CLI's value parsers: the names are the
/// files' and Python's).
#[cfg(feature = "cli")]
fn by_name<T: for<'de> Deserialize<'de>>(s: &str) -> std::result::Result<T, String> {
    T::deserialize(serde::de::value::StrDeserializer::<serde::de::value::Error>::new(s))
        .map_err(|e| e.to_string())
}

#[cfg(feature = "cli")]
pub(crate) fn parse_case(s: &str) -> std::result::Result<WingCase, String> {
    by_name(s)
}
#[cfg(feature = "cli")]
pub(crate) fn parse_deflection(s: &str) -> std::result::Result<Deflection, String> {
    by_name(s)
}
/// X,Y,Z: three numbers separated by commas.
#[cfg(feature = "cli")]
fn parse_vec3(s: &str) -> std::result::Result<[f64; 3], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|c| c.trim().parse::<f64>().map_err(|e| format!("`{c}`: {e}")))
        .collect::<std::result::Result<_, _>>()?;
    <[f64; 3]>::try_from(v.as_slice())
        .map_err(|_| format!("three components X,Y,Z, got {} in `{s}`", v.len()))
}
#[cfg(feature = "cli")]
fn parse_static_kind(s: &str) -> std::result::Result<StaticKind, String> {
    by_name(s)
}
#[cfg(feature = "cli")]
fn parse_configuration(s: &str) -> std::result::Result<crate::study::modal::Configuration, String> {
    by_name(s)
}

/// Deserialises a number or a list of numbers as a list (a one-valued option may be written
/// either way).
fn one_or_many<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Vec<f64>, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum OneOrMany {
        One(f64),
        Many(Vec<f64>),
    }
    Ok(match OneOrMany::deserialize(d)? {
        OneOrMany::One(x) => vec![x],
        OneOrMany::Many(v) => v,
    })
}

// ----- modal, convergence, sweep ---------------------------------------------------------------

/// `modal`: natural frequencies (FE and exact) and mode shapes of the three wings (Fig. 7).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
#[serde(deny_unknown_fields)]
pub struct ModalOptions {
    /// Element count (default: the wing's, 100 for the preset).
    #[serde(default)]
    #[cfg_attr(feature = "cli", arg(long))]
    pub elements: Option<usize>,
    /// Modes listed per configuration.
    #[serde(default = "ModalOptions::default_modes")]
    #[cfg_attr(feature = "cli", arg(long, default_value_t = ModalOptions::default_modes()))]
    pub modes: usize,
    /// small (the paper's Euler-Bernoulli wing) or large (co-rotational); default: the wing
    /// file's, else small.
    #[serde(default)]
    #[cfg_attr(feature = "cli", arg(long, value_parser = parse_deflection))]
    pub deflection: Option<Deflection>,
}

impl ModalOptions {
    fn default_modes() -> usize {
        4
    }
    pub fn validate(&self) -> Result<()> {
        if let Some(n) = self.elements {
            count_within(
                "modal",
                "elements",
                n,
                (1, crate::fe::params::MAX_ELEMENTS),
                None,
            )?;
        }
        count_within("modal", "modes", self.modes, (1, 50), None)
    }
}

impl Default for ModalOptions {
    fn default() -> Self {
        ModalOptions {
            elements: None,
            modes: Self::default_modes(),
            deflection: None,
        }
    }
}

/// `convergence`: Fig. 3 and the dynamic convergence of a buckling run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
#[serde(deny_unknown_fields)]
pub struct ConvergenceOptions {
    /// small, large or spatial; default: the wing file's, else small.
    #[serde(default)]
    #[cfg_attr(feature = "cli", arg(long, value_parser = parse_deflection))]
    pub deflection: Option<Deflection>,
}

/// `sweep`: Fig. 8, the θc sweep for T_d = 1, 2, 10 % with the cb and homog wings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
#[serde(deny_unknown_fields)]
pub struct SweepOptions {
    /// Time steps over each pulse.
    #[serde(default = "PulseOptions::default_steps")]
    #[cfg_attr(feature = "cli", arg(long, default_value_t = PulseOptions::default_steps()))]
    pub steps: usize,
    /// small, large or spatial; default: the wing file's, else small.
    #[serde(default)]
    #[cfg_attr(feature = "cli", arg(long, value_parser = parse_deflection))]
    pub deflection: Option<Deflection>,
}

impl SweepOptions {
    pub fn validate(&self) -> Result<()> {
        count_within(
            "sweep",
            "steps",
            self.steps,
            (1, pulse::MAX_PULSE_STEPS),
            None,
        )
    }
}

impl Default for SweepOptions {
    fn default() -> Self {
        SweepOptions {
            steps: PulseOptions::default_steps(),
            deflection: None,
        }
    }
}

// ----- one pulse ---------------------------------------------------------------------------------

/// `pulse` (and an ensemble's `[base.pulse]`): one half-sine tip pulse (paper §4.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
#[serde(deny_unknown_fields)]
pub struct PulseOptions {
    /// homog (no costal break), cb (never buckles) or buckle.
    #[cfg_attr(feature = "cli", arg(long, value_parser = parse_case))]
    pub case: WingCase,
    /// Pulse duration T_d as a fraction of the wingbeat period T_wb (0.02 = 2 %).
    #[cfg_attr(feature = "cli", arg(long, allow_negative_numbers = true))]
    pub td_frac: f64,
    /// Critical hinge angle [deg] (default: the wing's).
    #[serde(default)]
    #[cfg_attr(feature = "cli", arg(long, allow_negative_numbers = true))]
    pub theta_c_deg: Option<f64>,
    /// Time steps over the pulse (the paper's grid: 500).
    #[serde(default = "PulseOptions::default_steps")]
    #[cfg_attr(feature = "cli", arg(long, default_value_t = PulseOptions::default_steps()))]
    pub steps: usize,
    /// Element count (default: the wing's, 100 for the preset).
    #[serde(default)]
    #[cfg_attr(feature = "cli", arg(long))]
    pub elements: Option<usize>,
    /// Locate hinge transitions inside a step instead of switching at its end.
    #[serde(default)]
    #[cfg_attr(feature = "cli", arg(long))]
    pub event_location: bool,
    /// small (the paper's Euler-Bernoulli wing) or large (co-rotational); default: the wing
    /// file's, else small.
    #[serde(default)]
    #[cfg_attr(feature = "cli", arg(long, value_parser = parse_deflection))]
    pub deflection: Option<Deflection>,
    /// The tip load turns with the tip section (default: dead, along -w of the undeformed
    /// wing); a wing whose sections turn (large deflection).
    #[serde(default)]
    #[cfg_attr(feature = "cli", arg(long))]
    pub follower: bool,
    /// HHT-alpha numerical dissipation in [0, 1/3] of a nonlinear wing (0: average
    /// acceleration).
    #[serde(default)]
    #[cfg_attr(
        feature = "cli",
        arg(long, default_value_t = 0.0, allow_negative_numbers = true)
    )]
    pub hht_alpha: f64,
}

impl PulseOptions {
    pub(crate) fn default_steps() -> usize {
        500
    }

    /// The defaults for a case and a pulse duration.
    pub fn new(case: WingCase, td_frac: f64) -> Self {
        PulseOptions {
            case,
            td_frac,
            theta_c_deg: None,
            steps: Self::default_steps(),
            elements: None,
            event_location: false,
            deflection: None,
            follower: false,
            hht_alpha: 0.0,
        }
    }

    /// The study's spec on wing `w`, every option checked (and the spec's own checks, with
    /// [`pulse::PulseSpec::wing`]).
    pub fn spec(&self, w: &WingParams) -> Result<pulse::PulseSpec> {
        let mut spec = pulse::PulseSpec::paper(self.case, self.td_frac);
        spec.deflection = theory_of(self.deflection, w);
        within("pulse", "hht_alpha", self.hht_alpha, 0.0, 1.0 / 3.0)?;
        spec.hht_alpha = self.hht_alpha;
        if self.follower {
            if crate::fe::formulation::info(spec.deflection).transverse_only {
                return Err(Error::invalid(
                    "pulse",
                    "follower",
                    format!(
                        "a follower load turns with the loaded section, and the {} wing's sections do not turn (its points move only across the span): use deflection large",
                        spec.deflection.name()
                    ),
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
        spec.wing(w)?;
        Ok(spec)
    }
}

// ----- static tests ------------------------------------------------------------------------------

/// Which static test.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StaticKind {
    /// Fig. 6, the wing trimmed at the costal break.
    Trimmed,
    /// Fig. 6, the intact wing.
    Intact,
    /// A dead tip force beside the exact solution.
    TipLoad,
}

impl StaticKind {
    pub fn name(self) -> &'static str {
        match self {
            StaticKind::Trimmed => "trimmed",
            StaticKind::Intact => "intact",
            StaticKind::TipLoad => "tip-load",
        }
    }
}

/// `static`: Fig. 6 (trimmed, intact: the base turned in steps into a load cell, loading then
/// unloading) and tip-load (a dead tip force, beside the exact solution).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
#[serde(deny_unknown_fields)]
pub struct StaticOptions {
    /// trimmed, intact (Fig. 6) or tip-load.
    #[cfg_attr(feature = "cli", arg(long, value_parser = parse_static_kind))]
    pub test: StaticKind,
    /// Fig. 6: load-cell position X [m] along the wing (trimmed: 0 < X <= L1; intact:
    /// L1 < X <= L).
    #[serde(default)]
    #[cfg_attr(feature = "cli", arg(long, allow_negative_numbers = true))]
    pub load_cell_x: Option<f64>,
    /// tip-load: the force [N] across the undeformed span (positive along -w).
    #[serde(default)]
    #[cfg_attr(feature = "cli", arg(long, allow_negative_numbers = true))]
    pub tip_force_n: Option<f64>,
    /// tip-load, spatial: the force's direction X,Y,Z in the root frame (x along the span, y
    /// across it in the stroke plane, z along the stroke axis); P = tip_force_n along it.
    #[serde(default)]
    #[cfg_attr(feature = "cli", arg(long, allow_negative_numbers = true, value_parser = parse_vec3))]
    pub tip_force_dir: Option<[f64; 3]>,
    /// tip-load, spatial: a dead tip moment X,Y,Z [N m] in the root frame.
    #[serde(default)]
    #[cfg_attr(feature = "cli", arg(long, allow_negative_numbers = true, value_parser = parse_vec3))]
    pub tip_moment_nm: Option<[f64; 3]>,
    /// tip-load: homog, cb (intact hinge) or buckled (hinge at alpha k_T).
    #[serde(default)]
    #[cfg_attr(feature = "cli", arg(long, value_parser = parse_configuration))]
    pub case: Option<crate::study::modal::Configuration>,
    /// small, large or spatial; default: the wing file's, else small.
    #[serde(default)]
    #[cfg_attr(feature = "cli", arg(long, value_parser = parse_deflection))]
    pub deflection: Option<Deflection>,
    /// Largest base angle [deg] if the hinge does not buckle first.
    #[serde(default = "StaticOptions::default_max_angle_deg")]
    #[cfg_attr(feature = "cli", arg(long, allow_negative_numbers = true, default_value_t = StaticOptions::default_max_angle_deg()))]
    pub max_angle_deg: f64,
    /// The base's step [deg].
    #[serde(default = "StaticOptions::default_step_deg")]
    #[cfg_attr(feature = "cli", arg(long, allow_negative_numbers = true, default_value_t = StaticOptions::default_step_deg()))]
    pub step_deg: f64,
    /// intact: run the protocol dynamically, the base turning at this rate [deg/s] (a wing
    /// that takes a spring load cell: small; with the wing file's hinge dashpot); the slow limit
    /// is the static test.
    #[serde(default)]
    #[cfg_attr(feature = "cli", arg(long, allow_negative_numbers = true))]
    pub rate_deg_per_s: Option<f64>,
}

/// A 3D tip load: configuration, force [N] and moment [N m] in the root frame.
pub type TipLoad3d = (crate::study::modal::Configuration, [f64; 3], [f64; 3]);

impl StaticOptions {
    fn default_max_angle_deg() -> f64 {
        30.0
    }
    fn default_step_deg() -> f64 {
        1.0
    }

    pub fn new(test: StaticKind) -> Self {
        StaticOptions {
            test,
            load_cell_x: None,
            tip_force_n: None,
            tip_force_dir: None,
            tip_moment_nm: None,
            case: None,
            deflection: None,
            max_angle_deg: Self::default_max_angle_deg(),
            step_deg: Self::default_step_deg(),
            rate_deg_per_s: None,
        }
    }

    /// The load cell's position, which the Fig. 6 tests need.
    pub fn load_cell(&self) -> Result<f64> {
        self.load_cell_x.ok_or_else(|| {
            Error::invalid(
                "static",
                "load_cell_x",
                format!("the {} test needs a load cell position X", self.test.name()),
            )
        })
    }

    /// The Fig. 6 protocol's spec on wing `w` (checked by the protocol).
    pub fn protocol(&self, w: &WingParams) -> Result<static_test::StaticSpec> {
        let test = match self.test {
            StaticKind::Trimmed => static_test::StaticTest::Trimmed,
            StaticKind::Intact => static_test::StaticTest::Intact,
            StaticKind::TipLoad => {
                return Err(Error::invalid(
                    "static",
                    "test",
                    "the tip-load test has no load cell protocol",
                ))
            }
        };
        let spec = static_test::StaticSpec {
            test,
            load_cell_x_m: self.load_cell()?,
            max_angle_deg: self.max_angle_deg,
            step_deg: self.step_deg,
            deflection: theory_of(self.deflection, w),
        };
        static_test::validate(w, &spec)?;
        Ok(spec)
    }

    /// The 3D tip load, when a direction or a moment is given: configuration, force [N] and
    /// moment [N m] in the root frame.
    pub fn tip_load_3d(&self) -> Result<Option<TipLoad3d>> {
        if self.tip_force_dir.is_none() && self.tip_moment_nm.is_none() {
            return Ok(None);
        }
        let cfg = self.tip_load_case()?;
        let moment = self.tip_moment_nm.unwrap_or([0.0; 3]);
        tip_load::check_vector("tip_moment_nm", moment, 1e3)?;
        let force = match (self.tip_force_dir, self.tip_force_n) {
            (None, None) => [0.0; 3],
            (None, Some(_)) => {
                return Err(Error::invalid(
                    "static",
                    "tip_force_dir",
                    "with a tip moment, a tip force needs its direction X,Y,Z",
                ))
            }
            (Some(_), None) => {
                return Err(Error::invalid(
                    "static",
                    "tip_force_n",
                    "a force direction needs the force P",
                ))
            }
            (Some(d), Some(p)) => {
                tip_load::check_force(p)?;
                tip_load::check_vector("tip_force_dir", d, f64::MAX)?;
                let n = crate::fe::rotation::norm(d);
                if !(n > 0.0 && n.is_finite()) {
                    return Err(Error::invalid(
                        "static",
                        "tip_force_dir",
                        format!("must be a direction of non-zero length, got {d:?}"),
                    ));
                }
                d.map(|c| p * c / n)
            }
        };
        Ok(Some((cfg, force, moment)))
    }

    /// The tip-load test's configuration.
    fn tip_load_case(&self) -> Result<crate::study::modal::Configuration> {
        self.case.ok_or_else(|| {
            Error::invalid(
                "static",
                "case",
                "the tip-load test needs case homog, cb or buckled",
            )
        })
    }

    /// The tip-load test's configuration and force.
    pub fn tip_load(&self) -> Result<(crate::study::modal::Configuration, f64)> {
        let p = self.tip_force_n.ok_or_else(|| {
            Error::invalid(
                "static",
                "tip_force_n",
                "the tip-load test needs a tip force P",
            )
        })?;
        let cfg = self.tip_load_case()?;
        tip_load::check_force(p)?;
        Ok((cfg, p))
    }
}

// ----- the clearance study -----------------------------------------------------------------------

/// `clearance` (and an ensemble's `[base.clearance]`, which is one `case`): the base turns the
/// wing into a post at r < L; does buckling clear it with a smaller base angle and a lower
/// peak stress?
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
#[serde(deny_unknown_fields)]
pub struct ClearanceOptions {
    /// Only this case (homog, cb or buckle; default: homog and cb once, buckle at each
    /// theta_c_deg).
    #[serde(default)]
    #[cfg_attr(feature = "cli", arg(long, value_parser = parse_case))]
    pub case: Option<WingCase>,
    /// Post position r/L along the span.
    #[serde(default = "ClearanceOptions::d_radius_frac")]
    #[cfg_attr(feature = "cli", arg(long, allow_negative_numbers = true, default_value_t = ClearanceOptions::d_radius_frac()))]
    pub radius_frac: f64,
    /// Post radius [m].
    #[serde(default = "ClearanceOptions::d_post_radius_m")]
    #[cfg_attr(feature = "cli", arg(long, allow_negative_numbers = true, default_value_t = ClearanceOptions::d_post_radius_m()))]
    pub post_radius_m: f64,
    /// Initial angle between the wing and the post's centre [deg].
    #[serde(default = "ClearanceOptions::d_post_angle_deg")]
    #[cfg_attr(feature = "cli", arg(long, allow_negative_numbers = true, default_value_t = ClearanceOptions::d_post_angle_deg()))]
    pub post_angle_deg: f64,
    /// Coulomb friction coefficient between wing and post.
    #[serde(default = "ClearanceOptions::d_friction")]
    #[cfg_attr(feature = "cli", arg(long, allow_negative_numbers = true, default_value_t = ClearanceOptions::d_friction()))]
    pub friction: f64,
    /// Adhesive tension per unit length of vein [N/m] the contact carries before it lets go
    /// (0: none).
    #[serde(default)]
    #[cfg_attr(
        feature = "cli",
        arg(long, allow_negative_numbers = true, default_value_t = 0.0)
    )]
    pub pull_off_n_per_m: f64,
    /// Line contact stiffness [N/m², force per length per metre of penetration] (default: the
    /// rigid design 30·EI/r⁴ of the vein, penetration under 1 % of its radius).
    #[serde(default)]
    #[cfg_attr(feature = "cli", arg(long, allow_negative_numbers = true))]
    pub stiffness_n_per_m2: Option<f64>,
    /// Contact normal damping per unit length [N s/m²] (0: none).
    #[serde(default)]
    #[cfg_attr(
        feature = "cli",
        arg(long, allow_negative_numbers = true, default_value_t = 0.0)
    )]
    pub damping_ns_per_m2: f64,
    /// Slip velocity of the regularised friction [m/s].
    #[serde(default = "ClearanceOptions::d_slip")]
    #[cfg_attr(feature = "cli", arg(long, allow_negative_numbers = true, default_value_t = ClearanceOptions::d_slip()))]
    pub slip_velocity_m_s: f64,
    /// Base rotation rate [rad/s] (default: the paper's 2π·150).
    #[serde(default)]
    #[cfg_attr(feature = "cli", arg(long, allow_negative_numbers = true))]
    pub rate_rad_per_s: Option<f64>,
    /// Critical angles [deg] of the buckling wing, comma-separated.
    #[serde(
        default = "ClearanceOptions::d_theta_c",
        deserialize_with = "one_or_many"
    )]
    #[cfg_attr(feature = "cli", arg(long, allow_negative_numbers = true, value_delimiter = ',', default_values_t = ClearanceOptions::d_theta_c()))]
    pub theta_c_deg: Vec<f64>,
    /// Time step [s].
    #[serde(default = "ClearanceOptions::d_time_step")]
    #[cfg_attr(feature = "cli", arg(long, allow_negative_numbers = true, default_value_t = ClearanceOptions::d_time_step()))]
    pub time_step_s: f64,
    /// Largest base rotation after first contact [deg].
    #[serde(default = "ClearanceOptions::d_max_base_angle")]
    #[cfg_attr(feature = "cli", arg(long, allow_negative_numbers = true, default_value_t = ClearanceOptions::d_max_base_angle()))]
    pub max_base_angle_deg: f64,
    /// Beam theory (large or spatial; default: the wing file's, else large).
    #[serde(default)]
    #[cfg_attr(feature = "cli", arg(long, value_parser = parse_deflection))]
    pub deflection: Option<Deflection>,
    /// The root's pitch about the span [deg], held; comma-separated, each case run at each
    /// (within ±80; non-zero needs deflection spatial).
    #[serde(
        default = "ClearanceOptions::d_pitch",
        deserialize_with = "one_or_many"
    )]
    #[cfg_attr(feature = "cli", arg(long, allow_negative_numbers = true, value_delimiter = ',', default_values_t = ClearanceOptions::d_pitch()))]
    pub pitch_deg: Vec<f64>,
    /// The post's tilt towards the oncoming wing [deg] (within ±60; non-zero needs deflection
    /// spatial): its axis leans from the stroke axis, its normal leaves the stroke plane.
    #[serde(default)]
    #[cfg_attr(
        feature = "cli",
        arg(long, allow_negative_numbers = true, default_value_t = 0.0)
    )]
    pub post_tilt_deg: f64,
}

impl ClearanceOptions {
    fn d() -> clearance::ClearanceSpec {
        clearance::ClearanceSpec::default()
    }
    fn d_radius_frac() -> f64 {
        Self::d().radius_frac
    }
    fn d_post_radius_m() -> f64 {
        Self::d().post_radius_m
    }
    fn d_post_angle_deg() -> f64 {
        Self::d().post_angle_rad.to_degrees()
    }
    fn d_friction() -> f64 {
        Self::d().friction
    }
    fn d_slip() -> f64 {
        Self::d().slip_velocity_m_s
    }
    fn d_theta_c() -> Vec<f64> {
        vec![2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 15.0, 19.1]
    }
    fn d_time_step() -> f64 {
        Self::d().time_step_s
    }
    fn d_max_base_angle() -> f64 {
        70.0
    }
    fn d_pitch() -> Vec<f64> {
        vec![0.0]
    }

    /// The study's spec on wing `w`, checked.
    pub fn spec(&self, w: &WingParams) -> Result<clearance::ClearanceSpec> {
        let d = Self::d();
        let s = clearance::ClearanceSpec {
            radius_frac: self.radius_frac,
            post_radius_m: self.post_radius_m,
            post_angle_rad: if self.post_angle_deg == Self::d_post_angle_deg() {
                d.post_angle_rad
            } else {
                self.post_angle_deg.to_radians()
            },
            friction: self.friction,
            pull_off_n_per_m: self.pull_off_n_per_m,
            stiffness_n_per_m2: self.stiffness_n_per_m2,
            damping_ns_per_m2: self.damping_ns_per_m2,
            slip_velocity_m_s: self.slip_velocity_m_s,
            rate_rad_per_s: self.rate_rad_per_s.unwrap_or(d.rate_rad_per_s),
            time_step_s: self.time_step_s,
            max_base_angle_rad: self.max_base_angle_deg.to_radians(),
            deflection: Deflection::resolve(self.deflection, w, Deflection::LARGE_ROTATION),
            pitch_rad: self.pitch_deg.first().copied().unwrap_or(0.0).to_radians(),
            post_tilt_rad: self.post_tilt_deg.to_radians(),
            ..d
        };
        s.validate(w)?;
        clearance::check_theta_c(&self.theta_c_deg)?;
        if self.pitch_deg.is_empty() || self.pitch_deg.len() > clearance::MAX_PITCHES {
            return Err(Error::invalid(
                "clearance",
                "pitch_deg",
                format!("give 1 to {} pitches", clearance::MAX_PITCHES),
            ));
        }
        for p in &self.pitch_deg {
            clearance::check_pitch_deg(*p, s.deflection)?;
        }
        Ok(s)
    }

    /// The spec of each pitch of `pitch_deg`, in order.
    pub fn specs(&self, w: &WingParams) -> Result<Vec<clearance::ClearanceSpec>> {
        let s = self.spec(w)?;
        Ok(self
            .pitch_deg
            .iter()
            .map(|p| clearance::ClearanceSpec {
                pitch_rad: p.to_radians(),
                ..s.clone()
            })
            .collect())
    }

    /// The one case of an ensemble run: its case and θc [rad].
    pub fn one_case(&self) -> Result<(WingCase, Option<f64>)> {
        let case = self.case.ok_or_else(|| {
            Error::invalid(
                "clearance",
                "case",
                "a clearance run of an ensemble is one case: give case = \"homog\", \"cb\" or \"buckle\"",
            )
        })?;
        if self.pitch_deg.len() > 1 {
            return Err(Error::invalid(
                "clearance",
                "pitch_deg",
                "a clearance run of an ensemble has one pitch (a number)",
            ));
        }
        let tc = match self.theta_c_deg.as_slice() {
            [] => None,
            [x] => Some(x.to_radians()),
            _ if self.theta_c_deg == Self::d_theta_c() => None,
            _ => {
                return Err(Error::invalid(
                    "clearance",
                    "theta_c_deg",
                    "a clearance run of an ensemble has one critical angle (a number)",
                ))
            }
        };
        Ok((case, tc))
    }
}

impl Default for ClearanceOptions {
    fn default() -> Self {
        ClearanceOptions {
            case: None,
            radius_frac: Self::d_radius_frac(),
            post_radius_m: Self::d_post_radius_m(),
            post_angle_deg: Self::d_post_angle_deg(),
            friction: Self::d_friction(),
            pull_off_n_per_m: 0.0,
            stiffness_n_per_m2: None,
            damping_ns_per_m2: 0.0,
            slip_velocity_m_s: Self::d_slip(),
            rate_rad_per_s: None,
            theta_c_deg: Self::d_theta_c(),
            time_step_s: Self::d_time_step(),
            deflection: None,
            pitch_deg: Self::d_pitch(),
            post_tilt_deg: 0.0,
            max_base_angle_deg: Self::d_max_base_angle(),
        }
    }
}

// ----- the hinge dissipation study, the spin-up --------------------------------------------------

/// `hinge-dissipation`: the Fig. 8 pulses and a clearance case with the hinge dashpot
/// (zeta_h of the hinge mode's critical damping) and the snap at buckling.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
#[serde(deny_unknown_fields)]
pub struct HingeDissipationOptions {
    /// Critical hinge angle of the buckling wing in the pulses [deg].
    #[serde(default = "HingeDissipationOptions::d_theta_c")]
    #[cfg_attr(feature = "cli", arg(long, allow_negative_numbers = true, default_value_t = HingeDissipationOptions::d_theta_c()))]
    pub theta_c_deg: f64,
    /// Hinge dashpot ratios zeta_h, comma-separated.
    #[serde(
        default = "HingeDissipationOptions::d_damping",
        deserialize_with = "one_or_many"
    )]
    #[cfg_attr(feature = "cli", arg(long, allow_negative_numbers = true, value_delimiter = ',', default_values_t = HingeDissipationOptions::d_damping()))]
    pub damping_ratio: Vec<f64>,
    /// Snap fractions of the spring energy released at buckling, comma-separated.
    #[serde(
        default = "HingeDissipationOptions::d_snap",
        deserialize_with = "one_or_many"
    )]
    #[cfg_attr(feature = "cli", arg(long, allow_negative_numbers = true, value_delimiter = ',', default_values_t = HingeDissipationOptions::d_snap()))]
    pub snap_fraction: Vec<f64>,
    /// Time steps over each pulse.
    #[serde(default = "PulseOptions::default_steps")]
    #[cfg_attr(feature = "cli", arg(long, default_value_t = PulseOptions::default_steps()))]
    pub steps: usize,
    /// Critical angle of the buckling wing in the clearance case [deg].
    #[serde(default = "HingeDissipationOptions::d_clearance_theta_c")]
    #[cfg_attr(feature = "cli", arg(long, allow_negative_numbers = true, default_value_t = HingeDissipationOptions::d_clearance_theta_c()))]
    pub clearance_theta_c_deg: f64,
    /// Pulses only.
    #[serde(default)]
    #[cfg_attr(feature = "cli", arg(long))]
    pub no_clearance: bool,
    /// small, large or spatial; default: the wing file's, else small.
    #[serde(default)]
    #[cfg_attr(feature = "cli", arg(long, value_parser = parse_deflection))]
    pub deflection: Option<Deflection>,
}

impl HingeDissipationOptions {
    fn d() -> hinge_dissipation::HingeDissipationSpec {
        hinge_dissipation::HingeDissipationSpec::default()
    }
    fn d_theta_c() -> f64 {
        Self::d().theta_c_deg
    }
    fn d_damping() -> Vec<f64> {
        Self::d().damping_ratios
    }
    fn d_snap() -> Vec<f64> {
        Self::d().snap_fractions
    }
    fn d_clearance_theta_c() -> f64 {
        Self::d().clearance.map_or(6.0, |c| c.1)
    }

    /// The study's spec on wing `w` (checked by the study).
    pub fn spec(&self, w: &WingParams) -> hinge_dissipation::HingeDissipationSpec {
        hinge_dissipation::HingeDissipationSpec {
            theta_c_deg: self.theta_c_deg,
            damping_ratios: self.damping_ratio.clone(),
            snap_fractions: self.snap_fraction.clone(),
            steps: self.steps,
            deflection: theory_of(self.deflection, w),
            clearance: (!self.no_clearance).then(|| {
                (
                    clearance::ClearanceSpec::default(),
                    self.clearance_theta_c_deg,
                )
            }),
        }
    }
}

impl Default for HingeDissipationOptions {
    fn default() -> Self {
        HingeDissipationOptions {
            theta_c_deg: Self::d_theta_c(),
            damping_ratio: Self::d_damping(),
            snap_fraction: Self::d_snap(),
            steps: PulseOptions::default_steps(),
            clearance_theta_c_deg: Self::d_clearance_theta_c(),
            no_clearance: false,
            deflection: None,
        }
    }
}

/// `spinup`: the spin-up of Simo & Vu-Quoc (1986), the large-deflection wing beside the
/// rotating-frame linear model without geometric stiffening.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
#[serde(deny_unknown_fields)]
pub struct SpinupOptions {
    /// Final rates Omega [rad/s], comma-separated (ramp time 15 s).
    #[serde(default = "SpinupOptions::d_omega", deserialize_with = "one_or_many")]
    #[cfg_attr(feature = "cli", arg(long, allow_negative_numbers = true, value_delimiter = ',', default_values_t = SpinupOptions::d_omega()))]
    pub omega: Vec<f64>,
    /// Simulated time [s].
    #[serde(default = "SpinupOptions::d_t_end")]
    #[cfg_attr(feature = "cli", arg(long, allow_negative_numbers = true, default_value_t = SpinupOptions::d_t_end()))]
    pub t_end_s: f64,
    /// Time step [s].
    #[serde(default = "SpinupOptions::d_step")]
    #[cfg_attr(feature = "cli", arg(long, allow_negative_numbers = true, default_value_t = SpinupOptions::d_step()))]
    pub time_step_s: f64,
    /// Elements of the beam.
    #[serde(default = "SpinupOptions::d_elements")]
    #[cfg_attr(feature = "cli", arg(long, default_value_t = SpinupOptions::d_elements()))]
    pub elements: usize,
}

impl SpinupOptions {
    fn d_omega() -> Vec<f64> {
        vec![4.0, 6.0, 10.0]
    }
    fn d_t_end() -> f64 {
        30.0
    }
    fn d_step() -> f64 {
        0.005
    }
    fn d_elements() -> usize {
        20
    }

    pub fn validate(&self) -> Result<()> {
        for om in &self.omega {
            if !(om.is_finite() && *om != 0.0 && om.abs() <= 100.0) {
                return Err(Error::invalid(
                    "spinup",
                    "omega",
                    format!("each rate must be non-zero and at most 100 rad/s, got {om}"),
                ));
            }
        }
        within("spinup", "t_end_s", self.t_end_s, 1e-6, 1e5)?;
        within("spinup", "time_step_s", self.time_step_s, 1e-9, 1.0)?;
        if self.t_end_s / self.time_step_s > 1e6 {
            return Err(Error::invalid(
                "spinup",
                "t_end_s",
                "at most 1e6 steps (t_end_s / time_step_s)",
            ));
        }
        count_within("spinup", "elements", self.elements, (2, 1000), None)
    }
}

impl Default for SpinupOptions {
    fn default() -> Self {
        SpinupOptions {
            omega: Self::d_omega(),
            t_end_s: Self::d_t_end(),
            time_step_s: Self::d_step(),
            elements: Self::d_elements(),
        }
    }
}

// ----- scenes and ensembles ----------------------------------------------------------------------

/// `run`: a scene run's options besides the scene and the output directory.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
#[serde(deny_unknown_fields)]
pub struct SceneRunOptions {
    /// Also write a self-contained HTML viewer (into --out, or <scene>-view.html here).
    #[serde(default)]
    #[cfg_attr(feature = "cli", arg(long))]
    pub view: bool,
    /// With --out: write a checkpoint into DIR.partial every T seconds of wall time (a SIGTERM
    /// or Ctrl-C always writes one, and exits 75).
    #[serde(default)]
    #[cfg_attr(feature = "cli", arg(long, value_name = "T"))]
    pub checkpoint_every_s: Option<f64>,
}

impl SceneRunOptions {
    pub fn validate(&self) -> Result<()> {
        if let Some(t) = self.checkpoint_every_s {
            within("run", "checkpoint_every_s", t, 1e-3, 1e7)?;
        }
        Ok(())
    }
}

/// `ensemble`'s sbatch script: the job array's shape on a cluster.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
#[serde(deny_unknown_fields)]
pub struct SlurmOptions {
    /// Slurm: the number of shards (array tasks).
    #[serde(default = "SlurmOptions::d_shards")]
    #[cfg_attr(feature = "cli", arg(long, default_value_t = SlurmOptions::d_shards()))]
    pub shards: usize,
    /// Slurm: partition (default: the cluster's).
    #[serde(default)]
    #[cfg_attr(feature = "cli", arg(long))]
    pub partition: Option<String>,
    /// Slurm: time limit per task (HH:MM:SS or D-HH:MM:SS).
    #[serde(default = "SlurmOptions::d_time")]
    #[cfg_attr(feature = "cli", arg(long, default_value_t = SlurmOptions::d_time()))]
    pub time: String,
    /// Slurm: account to charge (default: the user's).
    #[serde(default)]
    #[cfg_attr(feature = "cli", arg(long))]
    pub account: Option<String>,
    /// Slurm: CPUs per task (the shard's threads).
    #[serde(default = "SlurmOptions::d_cpus")]
    #[cfg_attr(feature = "cli", arg(long, default_value_t = SlurmOptions::d_cpus()))]
    pub cpus: usize,
}

impl SlurmOptions {
    fn d_shards() -> usize {
        4
    }
    fn d_time() -> String {
        "01:00:00".into()
    }
    fn d_cpus() -> usize {
        2
    }
}

impl Default for SlurmOptions {
    fn default() -> Self {
        SlurmOptions {
            shards: Self::d_shards(),
            partition: None,
            time: Self::d_time(),
            account: None,
            cpus: Self::d_cpus(),
        }
    }
}

/// The options of `command` given as a JSON object (Python's keyword arguments), its defaults
/// filled in, unknown keys refused naming them.
pub fn from_json<T: for<'de> Deserialize<'de>>(command: &str, json: &str) -> Result<T> {
    serde_json::from_str(json).map_err(|e| {
        let msg = e.to_string();
        // serde names the key in its message: `unknown field `x``, `missing field `y``,
        // `invalid type ... `
        let field = msg
            .split('`')
            .nth(1)
            .filter(|_| msg.contains("field"))
            .unwrap_or("options")
            .to_string();
        Error::invalid(command, field, msg)
    })
}

/// Every default of `command`'s options (for Python's signatures and docs).
pub fn defaults_json(command: &str) -> Result<String> {
    let v = match command {
        "modal" => serde_json::to_value(ModalOptions::default()),
        "convergence" => serde_json::to_value(ConvergenceOptions::default()),
        "sweep" => serde_json::to_value(SweepOptions::default()),
        "pulse" => serde_json::to_value(PulseOptions::new(WingCase::Buckle, 0.02)),
        "static" => serde_json::to_value(StaticOptions::new(StaticKind::Intact)),
        "clearance" => serde_json::to_value(ClearanceOptions::default()),
        "hinge-dissipation" => serde_json::to_value(HingeDissipationOptions::default()),
        "spinup" => serde_json::to_value(SpinupOptions::default()),
        "run" => serde_json::to_value(SceneRunOptions::default()),
        _ => {
            return Err(Error::invalid(
                "options",
                "command",
                format!("no options of `{command}`"),
            ))
        }
    };
    v.map(|v| v.to_string())
        .map_err(|e| Error::Other(e.to_string()))
}
