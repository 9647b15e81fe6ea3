//! Static dead tip load (docs §4.1): the wing clamped at rest, a force P at the tip across the
//! undeformed span, in the homogeneous, intact or buckled configuration, by either beam theory,
//! beside the exact solution (the linear closed form for `small`, the extensible elastica for
//! `large`).

use super::modal::Configuration;
use crate::error::{Error, Result};
use crate::fe::formulation;
use crate::fe::{exact, Deflection, FormulationSpec, RootPose, WingParams};
use serde::Serialize;

/// The tip state under the load (SI; deflection along the load).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TipState {
    pub tip_deflection_m: f64,
    pub tip_shortening_m: f64,
    pub tip_rotation_rad: f64,
    pub hinge_angle_rad: f64,
    pub base_moment_nm: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct TipLoadResult {
    pub configuration: Configuration,
    pub deflection: Deflection,
    pub tip_force_n: f64,
    /// PL²/EI₁, the load parameter of the elastica.
    pub load_parameter: f64,
    pub elements: usize,
    #[serde(flatten)]
    pub fe: TipState,
    /// The exact solution of the same beam theory.
    pub exact: TipState,
    /// The other theory's exact answer, for the size of the nonlinearity.
    pub exact_other: TipState,
    /// `exact` is the linear closed form (a small-deflection FE wing), `exact_other` the
    /// elastica; or the other way round.
    #[serde(skip)]
    pub exact_is_linear: bool,
}

/// The linear closed form: with F = −P along w, M(x) = F(L − x), the hinge opens by
/// θ = −M(L₁)/k, and w'(L) = F[(L² − L₂²)/(2E₁I₁) + L₂/k + L₂²/(2E₂I₂)].
fn linear_exact(wing: &WingParams, cfg: Configuration, p: f64, k: Option<f64>) -> TipState {
    let (case, state) = cfg.case_and_state();
    let f = -p;
    let tip = exact::static_tip_load(wing, case, state.is_buckled(), f);
    let (l, l2) = (wing.total_length_m(), wing.beam2.length_m);
    let rot = f
        * ((l * l - l2 * l2) / (2.0 * wing.beam1.ei())
            + k.map_or(0.0, |k| l2 / k)
            + l2 * l2 / (2.0 * wing.beam2.ei()));
    TipState {
        tip_deflection_m: -tip.tip_deflection_m,
        tip_shortening_m: 0.0,
        tip_rotation_rad: rot,
        hinge_angle_rad: tip.hinge_angle_rad,
        base_moment_nm: tip.base_moment_nm,
    }
}

/// A tip force the test takes: finite, at most 1 kN.
pub fn check_force(p: f64) -> Result<()> {
    if !p.is_finite() || p.abs() > 1e3 {
        return Err(Error::invalid(
            "static",
            "tip_force_n",
            format!("must be a finite force of at most 1e3 N, got {p}"),
        ));
    }
    Ok(())
}

/// Runs the test with a tip force `p` [N] (positive: along −w) on `wing`.
pub fn run_tip_load(
    wing: &WingParams,
    cfg: Configuration,
    deflection: Deflection,
    p: f64,
) -> Result<TipLoadResult> {
    wing.require_uniform("static", "the tip-load test beside the elastica")?;
    check_force(p)?;
    wing.validate(&wing.name)?;
    let (case, state) = cfg.case_and_state();
    let k_hinge = match cfg {
        Configuration::Homog => None,
        Configuration::Intact => Some(wing.hinge.k_t_nm_per_rad),
        Configuration::Buckled => Some(wing.hinge.alpha * wing.hinge.k_t_nm_per_rad),
    };
    let l = wing.total_length_m();
    let lam = p * l * l / wing.beam1.ei();
    let sign = p.signum();
    let elastica = exact::elastica_tip_load(wing, k_hinge, p.abs(), true, 4000);
    let large_exact = TipState {
        tip_deflection_m: sign * elastica.tip_deflection_m,
        tip_shortening_m: elastica.tip_shortening_m,
        tip_rotation_rad: sign * elastica.tip_rotation_rad,
        hinge_angle_rad: sign * elastica.hinge_angle_rad,
        base_moment_nm: sign * elastica.base_moment_nm,
    };
    let small_exact = linear_exact(wing, cfg, p, k_hinge);
    let f = formulation::build(deflection, wing, &FormulationSpec::new(wing, case, 1.0))?;
    let d = f.static_dead_load(state, &[(l, [0.0, -p, 0.0])])?;
    let tip = f.tip_displacement(&d, &RootPose::REST);
    let fe = TipState {
        tip_deflection_m: 0.0 - tip[1],
        tip_shortening_m: 0.0 - tip[0],
        tip_rotation_rad: f.tip_rotation(&d, &RootPose::REST),
        hinge_angle_rad: f.hinge_angle(&d),
        base_moment_nm: f.base_moment(&d),
    };
    // the exact solution of the FE's theory, and of the other one
    let (exact, exact_other) = if f.info().transverse_only {
        (small_exact, large_exact)
    } else {
        (large_exact, small_exact)
    };
    Ok(TipLoadResult {
        configuration: cfg,
        deflection,
        tip_force_n: p,
        load_parameter: lam,
        elements: wing.elements,
        fe,
        exact,
        exact_other,
        exact_is_linear: f.info().transverse_only,
    })
}

impl TipLoadResult {
    pub fn table(&self) -> String {
        let mut s = format!(
            "Static tip load: {} wing, {} deflection, P = {:.4e} N (PL²/EI = {:.3}), {} elements\n",
            self.configuration.name(),
            self.deflection.name(),
            self.tip_force_n,
            self.load_parameter,
            self.elements
        );
        s += &format!(
            "{:<22}{:>16}{:>16}{:>16}\n",
            "quantity",
            "FE",
            "exact",
            if self.exact_is_linear {
                "exact (large)"
            } else {
                "exact (small)"
            }
        );
        for (name, a, b, c) in [
            (
                "tip deflection [m]",
                self.fe.tip_deflection_m,
                self.exact.tip_deflection_m,
                self.exact_other.tip_deflection_m,
            ),
            (
                "tip shortening [m]",
                self.fe.tip_shortening_m,
                self.exact.tip_shortening_m,
                self.exact_other.tip_shortening_m,
            ),
            (
                "tip rotation [rad]",
                self.fe.tip_rotation_rad,
                self.exact.tip_rotation_rad,
                self.exact_other.tip_rotation_rad,
            ),
            (
                "hinge angle [rad]",
                self.fe.hinge_angle_rad,
                self.exact.hinge_angle_rad,
                self.exact_other.hinge_angle_rad,
            ),
            (
                "base moment [N m]",
                self.fe.base_moment_nm,
                self.exact.base_moment_nm,
                self.exact_other.base_moment_nm,
            ),
        ] {
            s += &format!("{name:<22}{a:>16.6e}{b:>16.6e}{c:>16.6e}\n");
        }
        s
    }
}
