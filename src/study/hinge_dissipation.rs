//! What a rate-dependent costal break would change (paper §1 (3), §5): the Fig. 8 pulses
//! (T_d = 1, 2, 10 % T_wb) and one clearance case, run with the hinge dashpot at
//! c = ζ_h·2√(k_T I₂) (I₂ = ρA₂L₂³/3, the distal beam turning about the hinge) and the snap at
//! buckling taking a fraction f of ½(1 − α)k_Tθc² from the wing's motion. Every run is beside
//! the homogeneous wing, as in Fig. 8: ΔL and M_peak reductions, σ_peak increase [%], and the
//! buckling time. The `cb` wing gets the dashpot too (it never buckles, so the snap does not
//! touch it); as ζ_h → ∞ the dashpot locks the hinge and `cb` tends to `homog`.

use super::clearance::{run_case, ClearanceCase, ClearanceSpec};
use super::pulse::{run_pulse, PulseSpec};
use super::sweep::{change_against_homog, SWEEP_TD_FRACS};
use crate::error::{within, Result};
use crate::fe::{Deflection, WingCase, WingParams};
use rayon::prelude::*;
use serde::Serialize;

/// What to run.
#[derive(Debug, Clone)]
pub struct HingeDissipationSpec {
    /// θc of the buckling wing in the pulses [deg] (the wing's own may not buckle at all).
    pub theta_c_deg: f64,
    /// Hinge dashpot ratios ζ_h (fractions of the hinge mode's critical damping).
    pub damping_ratios: Vec<f64>,
    /// Snap fractions f of the spring energy released at buckling.
    pub snap_fractions: Vec<f64>,
    pub steps: usize,
    pub deflection: Deflection,
    /// The clearance case (large deflection) and its θc [deg]; None: pulses only.
    pub clearance: Option<(ClearanceSpec, f64)>,
}

impl Default for HingeDissipationSpec {
    fn default() -> Self {
        HingeDissipationSpec {
            theta_c_deg: 2.0,
            damping_ratios: vec![0.0, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0],
            snap_fractions: vec![0.0, 0.5, 1.0],
            steps: 500,
            deflection: Deflection::STUDY_DEFAULT,
            clearance: Some((ClearanceSpec::default(), 6.0)),
        }
    }
}

/// One pulse run, beside the homogeneous wing of the same T_d.
#[derive(Debug, Clone, Serialize)]
pub struct DissipationPulsePoint {
    pub td_frac: f64,
    pub case: WingCase,
    pub damping_ratio: f64,
    pub damping_nms_per_rad: f64,
    pub snap_fraction: f64,
    pub angular_impulse: f64,
    pub peak_moment: f64,
    pub peak_stress: f64,
    pub peak_stress_x: f64,
    /// (|homog| − |this|)/|homog|·100 (positive: a reduction), as Fig. 8.
    pub angular_impulse_reduction_pct: f64,
    pub peak_moment_reduction_pct: f64,
    /// (this − homog)/homog·100 (positive: an increase).
    pub peak_stress_increase_pct: f64,
    /// Time of the buckling from the pulse's start [s] (None: did not buckle).
    pub buckling_time_s: Option<f64>,
    pub max_hinge_angle: f64,
    /// Energy the dashpot and the snap took over the pulse, and the work of the load [J].
    pub hinge_damping_dissipation: f64,
    pub snap_dissipation: f64,
    pub work_of_load: f64,
    pub energy_error: f64,
}

/// One clearance run with its dissipation options.
#[derive(Debug, Clone, Serialize)]
pub struct DissipationClearancePoint {
    pub damping_ratio: f64,
    pub snap_fraction: f64,
    #[serde(flatten)]
    pub result: ClearanceCase,
}

#[derive(Debug, Clone, Serialize)]
pub struct HingeDissipationStudy {
    pub theta_c_deg: f64,
    pub deflection: Deflection,
    /// The hinge mode's critical damping 2√(k_T I₂) [N·m·s/rad].
    pub critical_damping_nms_per_rad: f64,
    /// Its undamped frequency √(k_T/I₂)/2π [Hz] with the proximal beam held.
    pub hinge_mode_hz: f64,
    pub pulses: Vec<DissipationPulsePoint>,
    pub clearance_theta_c_deg: Option<f64>,
    pub clearance: Vec<DissipationClearancePoint>,
}

/// The (case, ζ_h, f) grid: homog once, cb over ζ_h, buckle over ζ_h × f.
fn grid(spec: &HingeDissipationSpec) -> Vec<(WingCase, f64, f64)> {
    let mut g = vec![(WingCase::Homog, 0.0, 0.0)];
    g.extend(spec.damping_ratios.iter().map(|&z| (WingCase::Cb, z, 0.0)));
    for &z in &spec.damping_ratios {
        g.extend(
            spec.snap_fractions
                .iter()
                .map(|&f| (WingCase::Buckle, z, f)),
        );
    }
    g
}

/// The wing with the dashpot at ζ_h and the snap at f.
fn with_options(wing: &WingParams, zeta: f64, snap: f64) -> WingParams {
    let mut w = wing.clone();
    w.hinge.damping_nms_per_rad = zeta * wing.hinge_critical_damping();
    w.hinge.snap_fraction = snap;
    w
}

pub fn run_hinge_dissipation(
    wing: &WingParams,
    spec: &HingeDissipationSpec,
    progress: &(dyn Fn() + Sync),
) -> Result<HingeDissipationStudy> {
    let src = "hinge-dissipation";
    within(src, "theta_c_deg", spec.theta_c_deg, 1e-3, 90.0)?;
    for &z in &spec.damping_ratios {
        within(src, "damping_ratio", z, 0.0, 1e4)?;
    }
    for &f in &spec.snap_fractions {
        within(src, "snap_fraction", f, 0.0, 1.0)?;
    }
    if let Some((_, tc)) = &spec.clearance {
        within(src, "clearance_theta_c_deg", *tc, 1e-3, 90.0)?;
    }
    let cases = grid(spec);
    let pulses = SWEEP_TD_FRACS
        .par_iter()
        .map(|&td| {
            let run = |&(case, zeta, snap): &(WingCase, f64, f64)| {
                let mut s = PulseSpec::paper(case, td);
                s.steps = spec.steps;
                s.deflection = spec.deflection;
                s.theta_c_rad = Some(spec.theta_c_deg.to_radians());
                let r = run_pulse(&with_options(wing, zeta, snap), &s);
                progress();
                r.map(|r| (case, zeta, snap, r))
            };
            let runs = cases.par_iter().map(run).collect::<Result<Vec<_>>>()?;
            let homog = runs[0].3.clone();
            Ok(runs
                .into_iter()
                .map(|(case, zeta, snap, r)| {
                    let [dl, mp, sg] = change_against_homog(&r, &homog);
                    DissipationPulsePoint {
                        td_frac: td,
                        case,
                        damping_ratio: zeta,
                        damping_nms_per_rad: zeta * wing.hinge_critical_damping(),
                        snap_fraction: snap,
                        angular_impulse: r.angular_impulse,
                        peak_moment: r.peak_moment,
                        peak_stress: r.peak_stress,
                        peak_stress_x: r.peak_stress_x,
                        angular_impulse_reduction_pct: dl,
                        peak_moment_reduction_pct: mp,
                        peak_stress_increase_pct: sg,
                        buckling_time_s: r
                            .buckled_at_frac
                            .map(|f| f * td / crate::fe::loads::PAPER_WINGBEAT_HZ),
                        max_hinge_angle: r.max_hinge_angle,
                        hinge_damping_dissipation: r.hinge_damping_dissipation,
                        snap_dissipation: r.snap_dissipation,
                        work_of_load: r.work_of_load,
                        energy_error: r.energy_error,
                    }
                })
                .collect::<Vec<_>>())
        })
        .collect::<Result<Vec<_>>>()?
        .into_iter()
        .flatten()
        .collect();
    let clearance = match &spec.clearance {
        None => vec![],
        Some((cs, tc)) => cases
            .iter()
            .filter(|c| c.2 == 0.0)
            .collect::<Vec<_>>()
            .par_iter()
            .map(|&&(case, zeta, snap)| {
                let r = run_case(
                    &with_options(wing, zeta, snap),
                    case,
                    Some(tc.to_radians()),
                    cs,
                );
                progress();
                r.map(|result| DissipationClearancePoint {
                    damping_ratio: zeta,
                    snap_fraction: snap,
                    result,
                })
            })
            .collect::<Result<Vec<_>>>()?,
    };
    let i2 = wing.distal_inertia_kg_m2();
    Ok(HingeDissipationStudy {
        theta_c_deg: spec.theta_c_deg,
        deflection: spec.deflection,
        critical_damping_nms_per_rad: wing.hinge_critical_damping(),
        hinge_mode_hz: (wing.hinge.k_t_nm_per_rad / i2).sqrt() / std::f64::consts::TAU,
        pulses,
        clearance_theta_c_deg: spec.clearance.as_ref().map(|c| c.1),
        clearance,
    })
}

impl HingeDissipationSpec {
    /// Runs in the study (for a progress bar).
    pub fn run_count(&self) -> usize {
        let n = grid(self).len();
        let no_snap = grid(self).iter().filter(|c| c.2 == 0.0).count();
        n * SWEEP_TD_FRACS.len() + self.clearance.as_ref().map_or(0, |_| no_snap)
    }
}

impl HingeDissipationStudy {
    pub fn table(&self) -> String {
        let mut s = format!(
            "Hinge dissipation ({} deflection): theta_c = {} deg, hinge mode {:.0} Hz, critical damping {:.3e} N m s/rad\n",
            self.deflection.name(),
            self.theta_c_deg,
            self.hinge_mode_hz,
            self.critical_damping_nms_per_rad
        );
        let head = |s: &mut String, first: &str| {
            *s += &format!(
                "{first:<8}{:<8}{:>7}{:>6}{:>12}{:>12}{:>12}{:>12}{:>12}{:>10}\n",
                "case",
                "ζ_h",
                "snap",
                "ΔL red%",
                "M_pk red%",
                "σ_pk inc%",
                "t_b [µs]",
                "θmax [°]",
                "D_h/W"
            );
        };
        head(&mut s, "T_d");
        for p in &self.pulses {
            s += &format!(
                "{:<8}{:<8}{:>7}{:>6}{:>12.2}{:>12.2}{:>12.2}{:>12}{:>12.3}{:>10.4}\n",
                format!("{}%", p.td_frac * 100.0),
                p.case.name(),
                p.damping_ratio,
                if p.case == WingCase::Buckle {
                    format!("{}", p.snap_fraction)
                } else {
                    "-".into()
                },
                p.angular_impulse_reduction_pct,
                p.peak_moment_reduction_pct,
                p.peak_stress_increase_pct,
                p.buckling_time_s
                    .map_or("-".into(), |t| format!("{:.2}", t * 1e6)),
                p.max_hinge_angle.to_degrees(),
                (p.hinge_damping_dissipation + p.snap_dissipation) / p.work_of_load.abs(),
            );
        }
        if let Some(tc) = self.clearance_theta_c_deg {
            s += &format!(
                "\nClearance (large deflection), buckle at theta_c = {tc} deg\n{:<8}{:>7}{:>6}{:>9}{:>12}{:>13}{:>15}{:>10}\n",
                "case", "ζ_h", "snap", "cleared", "angle [°]", "σ_pk [MPa]", "M_pk [mN·mm]", "θmax [°]"
            );
            for c in &self.clearance {
                let r = &c.result;
                s += &format!(
                    "{:<8}{:>7}{:>6}{:>9}{:>12.2}{:>13.3}{:>15.4}{:>10.2}\n",
                    r.case.name(),
                    c.damping_ratio,
                    if r.case == WingCase::Buckle {
                        format!("{}", c.snap_fraction)
                    } else {
                        "-".into()
                    },
                    if r.cleared { "yes" } else { "no" },
                    r.clear_base_angle_deg,
                    r.peak_stress * 1e-6,
                    r.peak_moment * 1e6,
                    r.max_hinge_angle.to_degrees(),
                );
            }
        }
        s
    }
}

impl HingeDissipationStudy {
    /// `hinge_dissipation_pulses.csv` and `hinge_dissipation_clearance.csv` (SI; empty cells
    /// where a value does not apply).
    pub fn write_csv(&self, out: &crate::report::OutDir) -> Result<()> {
        let n = |v: f64| v.to_string();
        let opt = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
        out.write_csv_strings(
            "hinge_dissipation_pulses.csv",
            &[
                "td_frac",
                "case",
                "damping_ratio",
                "damping_nms_per_rad",
                "snap_fraction",
                "angular_impulse_nms",
                "peak_moment_nm",
                "peak_stress_pa",
                "peak_stress_x_m",
                "angular_impulse_reduction_pct",
                "peak_moment_reduction_pct",
                "peak_stress_increase_pct",
                "buckling_time_s",
                "max_hinge_angle_rad",
                "hinge_damping_dissipation_j",
                "snap_dissipation_j",
                "work_of_load_j",
            ],
            self.pulses.iter().map(|p| {
                vec![
                    n(p.td_frac),
                    p.case.name().into(),
                    n(p.damping_ratio),
                    n(p.damping_nms_per_rad),
                    n(p.snap_fraction),
                    n(p.angular_impulse),
                    n(p.peak_moment),
                    n(p.peak_stress),
                    n(p.peak_stress_x),
                    n(p.angular_impulse_reduction_pct),
                    n(p.peak_moment_reduction_pct),
                    n(p.peak_stress_increase_pct),
                    opt(p.buckling_time_s),
                    n(p.max_hinge_angle),
                    n(p.hinge_damping_dissipation),
                    n(p.snap_dissipation),
                    n(p.work_of_load),
                ]
            }),
        )?;
        if self.clearance.is_empty() {
            return Ok(());
        }
        out.write_csv_strings(
            "hinge_dissipation_clearance.csv",
            &[
                "case",
                "theta_c_deg",
                "damping_ratio",
                "snap_fraction",
                "cleared",
                "clear_base_angle_deg",
                "contact_duration_s",
                "peak_stress_pa",
                "peak_stress_x_m",
                "peak_moment_nm",
                "angular_impulse_nms",
                "clamp_angular_impulse_nms",
                "max_hinge_angle_rad",
                "buckled",
            ],
            self.clearance.iter().map(|c| {
                let r = &c.result;
                vec![
                    r.case.name().into(),
                    n(r.theta_c_deg),
                    n(c.damping_ratio),
                    n(c.snap_fraction),
                    r.cleared.to_string(),
                    n(r.clear_base_angle_deg),
                    n(r.contact_duration),
                    n(r.peak_stress),
                    n(r.peak_stress_x),
                    n(r.peak_moment),
                    n(r.angular_impulse),
                    n(r.clamp_angular_impulse),
                    n(r.max_hinge_angle),
                    r.buckled.to_string(),
                ]
            }),
        )
    }
}
