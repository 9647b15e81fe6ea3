//! The quasi-static force–deflection tests of paper §3 (Figs. 4–6): the clamp turns the base
//! in steps into a load cell at x = X, first until the hinge buckles (or a maximum angle),
//! then back to 0°. Each step is a static equilibrium of the FE wing with the load cell as a
//! unilateral frictionless point support (it pushes, never pulls; the vein may slide along it),
//! solved by the formulation (the small wing's is closed-form: F = ψ·X / c(X), c the clamped
//! wing's compliance at X); the hinge law is applied after each equilibrium. One protocol for
//! every beam theory.

use crate::error::{Error, Result};
use crate::fe::formulation::{self, Formulation, PointSupport};
use crate::fe::{Deflection, FormulationSpec, HingeState, WingCase, WingParams};
use serde::Serialize;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum StaticTest {
    /// Wing trimmed at the costal break: beam 1 alone.
    Trimmed,
    /// Intact wing, load cell distal of the costal break.
    Intact,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Phase {
    Loading,
    Unloading,
}

impl Phase {
    pub fn name(self) -> &'static str {
        match self {
            Phase::Loading => "loading",
            Phase::Unloading => "unloading",
        }
    }
}

pub fn test_label(t: StaticTest) -> &'static str {
    match t {
        StaticTest::Trimmed => "trimmed",
        StaticTest::Intact => "intact",
    }
}

/// Base angles above this make the linear (small-angle) model doubtful: tan ψ / ψ − 1 > 1 %.
pub use crate::fe::small_wing::SMALL_ANGLE_LIMIT_DEG;

#[derive(Debug, Clone)]
pub struct StaticSpec {
    pub test: StaticTest,
    pub load_cell_x_m: f64,
    pub max_angle_deg: f64,
    pub step_deg: f64,
    pub deflection: Deflection,
}

#[derive(Debug, Clone, Serialize)]
pub struct StaticStep {
    pub base_angle_deg: f64,
    pub phase: Phase,
    /// Force the load cell measures [N] (≥ 0).
    pub force_n: f64,
    pub hinge_angle_rad: f64,
    pub hinge_buckled: bool,
    /// The hinge buckled at this step (the force is the one after buckling).
    pub buckled_here: bool,
    /// The wing would pull away from the load cell (force clipped to 0).
    pub lift_off: bool,
    pub small_angle_ok: bool,
}

#[derive(Debug, Clone, Serialize)]
pub struct StaticResult {
    pub test: StaticTest,
    pub load_cell_x_m: f64,
    pub steps: Vec<StaticStep>,
    pub buckled_at_base_angle_deg: Option<f64>,
    /// Large deflection: the base angle at which the wing slid off the cell past its tip (the
    /// test ends there; the unloading rows then carry no force).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub slipped_off_at_base_angle_deg: Option<f64>,
    /// Compliance of the clamped wing at X [m/N], intact and buckled hinge.
    pub compliance_intact: f64,
    pub compliance_buckled: f64,
    /// Any step outside the small-angle range.
    pub beyond_small_angle: bool,
}

/// The wing of a test and its case: the trimmed wing is beam 1 alone (two halves of its section,
/// no hinge).
pub fn test_wing(wing: &WingParams, test: StaticTest) -> (WingParams, WingCase) {
    match test {
        StaticTest::Intact => (wing.clone(), WingCase::Buckle),
        StaticTest::Trimmed => {
            let mut w = wing.clone();
            w.beam1.length_m = wing.beam1.length_m / 2.0;
            w.beam2 = w.beam1;
            w.elements = (wing.element_split().0).max(2);
            (w, WingCase::Homog)
        }
    }
}

/// The formulation of a test (undamped for the trimmed wing; statics do not see damping).
pub fn test_formulation(
    wing: &WingParams,
    test: StaticTest,
    d: Deflection,
) -> Result<Box<dyn Formulation>> {
    let (w, case) = test_wing(wing, test);
    let spec = match test {
        StaticTest::Intact => FormulationSpec::new(&w, case, 1.0),
        StaticTest::Trimmed => FormulationSpec::undamped(case),
    };
    formulation::build(d, &w, &spec)
}

pub fn validate(wing: &WingParams, spec: &StaticSpec) -> Result<()> {
    if spec.test == StaticTest::Trimmed {
        wing.require_uniform(
            "static",
            "the trimmed test (beam 1 split into two halves of its section)",
        )?;
    }
    let x = spec.load_cell_x_m;
    let (lo, hi) = match spec.test {
        StaticTest::Trimmed => (0.0, wing.beam1.length_m),
        StaticTest::Intact => (wing.beam1.length_m, wing.total_length_m()),
    };
    if !(x.is_finite() && x > lo && x <= hi * (1.0 + 1e-12)) {
        let where_ = match spec.test {
            StaticTest::Trimmed => "on the trimmed wing, 0 < X <= L1",
            StaticTest::Intact => "distal of the costal break, L1 < X <= L1 + L2",
        };
        return Err(Error::invalid(
            "static",
            "load_cell_x",
            format!("{x} m is not {where_} = ({lo}, {hi}] m"),
        ));
    }
    // a cell at the clamp measures the clamp: the force grows as 1/X² without bound (the fit
    // asks the same 1 % of the beam)
    if spec.test == StaticTest::Trimmed && x < 0.01 * hi {
        return Err(Error::invalid(
            "static",
            "load_cell_x",
            format!(
                "{} m is closer to the root than 1 % of the beam ({} m): the cell would measure the clamp (its force grows as 1/X^2)",
                crate::error::number(x),
                crate::error::number(0.01 * hi)
            ),
        ));
    }
    // at most 1e5 loading steps
    crate::error::within("static", "step_deg", spec.step_deg, 1e-3, 45.0)?;
    if !(spec.max_angle_deg.is_finite()
        && spec.max_angle_deg >= spec.step_deg
        && spec.max_angle_deg < 90.0)
    {
        return Err(Error::invalid(
            "static",
            "max_angle_deg",
            format!(
                "must be at least one step and below 90, got {}",
                spec.max_angle_deg
            ),
        ));
    }
    Ok(())
}

pub fn run_static(wing: &WingParams, spec: &StaticSpec) -> Result<StaticResult> {
    validate(wing, spec)?;
    let x = spec.load_cell_x_m;
    let f = test_formulation(wing, spec.test, spec.deflection)?;
    let (c_intact, _) = f.point_compliance(HingeState::Intact, x)?;
    let (c_buckled, _) = f.point_compliance(HingeState::Buckled { positive: true }, x)?;
    let law = test_law(wing, spec.test);
    let support = PointSupport { x_m: x };
    let angle_limit = f.info().static_angle_limit_deg;
    let mut shape = f.static_shape()?;
    let mut state = HingeState::Intact;
    let mut slipped_at: Option<f64> = None;
    let steps = protocol(spec, |psi_deg, phase| {
        let psi = psi_deg.to_radians();
        let mut changed = false;
        let reading = if slipped_at.is_some() {
            None
        } else {
            let mut r = f.support_equilibrium(&mut shape, psi, state, support)?;
            if r.slipped_off {
                slipped_at = Some(psi_deg);
            } else {
                let next = law.next_state(state, r.hinge_angle_rad);
                changed = next != state;
                if changed {
                    state = next;
                    r = f.support_equilibrium(&mut shape, psi, state, support)?;
                }
            }
            Some(r)
        };
        let (force_n, hinge_angle_rad, lift_off) = match reading {
            Some(r) => (r.force_n, r.hinge_angle_rad, r.lift_off),
            None => (0.0, f.hinge_angle(&shape), true),
        };
        let buckled_here = changed && state.is_buckled();
        let step = StaticStep {
            base_angle_deg: psi_deg,
            phase,
            force_n,
            hinge_angle_rad,
            hinge_buckled: state.is_buckled(),
            buckled_here,
            lift_off,
            small_angle_ok: angle_limit.is_none_or(|a| psi_deg <= a),
        };
        Ok((step, buckled_here || slipped_at == Some(psi_deg)))
    })?;
    let buckled_at = steps
        .iter()
        .find(|s| s.buckled_here && s.phase == Phase::Loading)
        .map(|s| s.base_angle_deg);
    Ok(StaticResult {
        test: spec.test,
        load_cell_x_m: x,
        beyond_small_angle: steps.iter().any(|s| !s.small_angle_ok),
        steps,
        buckled_at_base_angle_deg: buckled_at,
        slipped_off_at_base_angle_deg: slipped_at,
        compliance_intact: c_intact,
        compliance_buckled: c_buckled,
    })
}

/// The hinge law of a test's wing.
fn test_law(wing: &WingParams, test: StaticTest) -> crate::fe::hinge::HingeLaw {
    let (w, case) = test_wing(wing, test);
    crate::fe::hinge::HingeLaw::of(&w, case)
}

/// The protocol's schedule: loading in steps of `step_deg` up to `max_angle_deg`, ending early at
/// the first step for which `step` says stop (it buckled, or the wing slipped off), then
/// unloading in the same steps back to 0. `step(ψ [deg], phase)` → (the step, stop).
pub fn protocol(
    spec: &StaticSpec,
    mut step: impl FnMut(f64, Phase) -> Result<(StaticStep, bool)>,
) -> Result<Vec<StaticStep>> {
    let n_max = (spec.max_angle_deg / spec.step_deg + 1e-9).floor() as usize;
    let mut steps = vec![];
    let mut k_top = n_max;
    for k in 1..=n_max {
        let (s, stop) = step(k as f64 * spec.step_deg, Phase::Loading)?;
        steps.push(s);
        if stop {
            k_top = k;
            break;
        }
    }
    for k in (0..k_top).rev() {
        steps.push(step(k as f64 * spec.step_deg, Phase::Unloading)?.0);
    }
    Ok(steps)
}

/// Base angle [deg] at which the hinge would buckle in the intact test (θ = θc on the intact branch).
pub fn buckling_base_angle_deg(wing: &WingParams, load_cell_x_m: f64) -> f64 {
    let l1 = wing.beam1.length_m;
    let k = wing.hinge.k_t_nm_per_rad;
    let c = crate::fe::exact::static_flexibility(
        wing,
        WingCase::Cb,
        false,
        load_cell_x_m,
        load_cell_x_m,
    );
    // θ = F (X − L1)/k and F = ψ X / c
    (wing.hinge.theta_c_rad * k / (load_cell_x_m - l1) * c / load_cell_x_m).to_degrees()
}

impl StaticResult {
    pub fn table(&self) -> String {
        let mut t = crate::report::Table::new(&[
            "base angle [deg]",
            "phase",
            "force [mN]",
            "hinge angle [deg]",
            "hinge",
            "note",
        ]);
        for s in &self.steps {
            let mut note = vec![];
            if s.buckled_here {
                note.push("buckled here");
            }
            if s.lift_off {
                note.push("lift-off");
            }
            if !s.small_angle_ok {
                note.push("beyond small-angle range");
            }
            t.row(vec![
                format!("{:.2}", s.base_angle_deg),
                s.phase.name().into(),
                format!("{:.5}", s.force_n * 1e3),
                format!("{:.4}", s.hinge_angle_rad.to_degrees()),
                if s.hinge_buckled {
                    "buckled".into()
                } else {
                    "intact".into()
                },
                note.join(", "),
            ]);
        }
        let head = format!(
            "Static test `{}`, load cell at X = {:.4} mm: compliance {:.5e} m/N intact, {:.5e} m/N buckled; buckled at base angle {}{}\n",
            test_label(self.test),
            self.load_cell_x_m * 1e3,
            self.compliance_intact,
            self.compliance_buckled,
            self.buckled_at_base_angle_deg.map_or("- (did not buckle)".into(), |a| format!("{a} deg")),
            if self.beyond_small_angle {
                format!("\nWARNING: base angles above {SMALL_ANGLE_LIMIT_DEG} deg are outside the small-angle range of this linear model")
            } else {
                String::new()
            }
        );
        format!("{head}{}", t.render())
    }

    /// CSV in the fit's input format: base_angle_deg,force_n,phase.
    pub fn write_csv(&self, out: &crate::report::OutDir, name: &str) -> Result<()> {
        let rows = self.steps.iter().map(|s| {
            vec![
                s.base_angle_deg.to_string(),
                s.force_n.to_string(),
                s.phase.name().to_string(),
            ]
        });
        out.write_csv_strings(name, &["base_angle_deg", "force_n", "phase"], rows)?;
        let rows = self.steps.iter().map(|s| {
            vec![
                s.base_angle_deg.to_string(),
                s.phase.name().to_string(),
                s.force_n.to_string(),
                s.hinge_angle_rad.to_string(),
                s.hinge_buckled.to_string(),
                s.lift_off.to_string(),
                s.small_angle_ok.to_string(),
            ]
        });
        out.write_csv_strings(
            &format!("{}_detail.csv", name.trim_end_matches(".csv")),
            &[
                "base_angle_deg",
                "phase",
                "force_n",
                "hinge_angle_rad",
                "hinge_buckled",
                "lift_off",
                "small_angle_ok",
            ],
            rows,
        )
    }
}
