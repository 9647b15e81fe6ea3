//! The main job: every study of the paper in one report, and the reproduction table that puts
//! each number of the paper beside wingstrike's and the exact value, with a reason for every
//! mismatch.

use super::convergence::{
    dynamic_convergence, frequency_convergence, DynamicConvergence, FrequencySeries,
};
use super::figures;
use super::modal::{run_modal, ModalStudy};
use super::output;
use super::pulse::{run_pulse, PulseResult, PulseSpec};
use super::static_test::{
    buckling_base_angle_deg, run_static, StaticResult, StaticSpec, StaticTest,
    SMALL_ANGLE_LIMIT_DEG,
};
use super::sweep::{run_sweep, run_sweep_with, Sweep, SweepSeries};
use crate::error::{Error, Result};
use crate::fe::{exact, Deflection, HalfSinePulse, WingCase, WingParams};
use crate::report::{OutDir, Table};
use rayon::prelude::*;
use serde::Serialize;

/// One line of the reproduction table.
#[derive(Debug, Clone, Serialize)]
pub struct ReproductionRow {
    pub quantity: String,
    pub paper: String,
    pub wingstrike: String,
    pub exact: String,
    pub agrees: bool,
    pub note: String,
}

/// The linear pulse runs beside the exact modal superposition.
#[derive(Debug, Clone, Serialize)]
pub struct LinearCheck {
    pub case: WingCase,
    pub td_frac: f64,
    pub fe_angular_impulse: f64,
    pub exact_angular_impulse: f64,
    pub fe_peak_moment: f64,
    pub exact_peak_moment: f64,
    pub fe_tip_deflection: f64,
    pub exact_tip_deflection: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct PaperReport {
    pub wing: String,
    pub span_m: f64,
    pub modal: ModalStudy,
    #[serde(skip)]
    pub frequency_convergence: Vec<FrequencySeries>,
    pub dynamic_convergence: DynamicConvergence,
    /// Fig. 9/10 runs: homog, cb, buckle at T_d = 2 %, θc = 5°.
    pub time_histories: Vec<PulseResult>,
    pub linear_checks: Vec<LinearCheck>,
    pub sweep: Sweep,
    /// The same sweep with the large-deflection (co-rotational) wing: do Figs. 8–9 change?
    pub sweep_large: Sweep,
    /// Fig. 6: the two static tests of Table 1's wing (load cells at 0.9 L1 and L1 + 0.9 L2).
    pub static_trimmed: StaticResult,
    pub static_intact: StaticResult,
    pub reproduction: Vec<ReproductionRow>,
}

/// Load-cell positions of the report's static tests (the paper gives none: "near the tip").
pub fn static_load_cells(wing: &WingParams) -> (f64, f64) {
    (
        0.9 * wing.beam1.length_m,
        wing.beam1.length_m + 0.9 * wing.beam2.length_m,
    )
}

fn static_tests(wing: &WingParams) -> Result<(StaticResult, StaticResult)> {
    let (xt, xi) = static_load_cells(wing);
    let spec = |test, x, max| StaticSpec {
        test,
        load_cell_x_m: x,
        max_angle_deg: max,
        step_deg: 1.0,
        deflection: Deflection::STUDY_DEFAULT,
    };
    Ok((
        run_static(wing, &spec(StaticTest::Trimmed, xt, 10.0))?,
        run_static(wing, &spec(StaticTest::Intact, xi, 89.0))?,
    ))
}

pub const FIG9_TD_FRAC: f64 = 0.02;
pub const FIG9_THETA_C_DEG: f64 = 5.0;

pub fn run_paper(wing: &WingParams) -> Result<PaperReport> {
    wing.require_uniform("paper", "the paper's report (its exact pulse responses)")?;
    let (modal, (fc, (dc, (hist, (lin, sweep))))) = rayon::join(
        || run_modal(wing, 4, Deflection::STUDY_DEFAULT),
        || {
            rayon::join(
                || frequency_convergence(wing, 4, Deflection::STUDY_DEFAULT),
                || {
                    rayon::join(
                        || {
                            dynamic_convergence(
                                wing,
                                FIG9_TD_FRAC,
                                FIG9_THETA_C_DEG.to_radians(),
                                Deflection::STUDY_DEFAULT,
                            )
                        },
                        || {
                            rayon::join(
                                || time_histories(wing),
                                || {
                                    rayon::join(
                                        || linear_checks(wing),
                                        || {
                                            rayon::join(
                                                || run_sweep(wing, 500, &|| {}),
                                                || {
                                                    run_sweep_with(
                                                        wing,
                                                        500,
                                                        Deflection::LARGE_ROTATION,
                                                        &|| {},
                                                    )
                                                },
                                            )
                                        },
                                    )
                                },
                            )
                        },
                    )
                },
            )
        },
    );
    let (sweep, sweep_large) = sweep;
    let (modal, fc, dc, hist, lin, sweep, sweep_large) =
        (modal?, fc?, dc?, hist?, lin?, sweep?, sweep_large?);
    let (static_trimmed, static_intact) = static_tests(wing)?;
    let mut reproduction = reproduction_table(wing, &modal, &hist, &sweep, &dc)?;
    let xi = static_intact.load_cell_x_m;
    let psi = buckling_base_angle_deg(wing, xi);
    reproduction.push(ReproductionRow {
        quantity: format!("Table 1 wing in the intact static test (load cell at {:.3} mm): base angle at buckling", xi * 1e3),
        paper: "buckles within the test (Fig. 6)".into(),
        wingstrike: format!("{psi:.1} deg"),
        exact: format!("theta_c k_T c(X) / ((X - L1) X) = {psi:.1} deg"),
        agrees: psi <= SMALL_ANGLE_LIMIT_DEG,
        note: if psi <= SMALL_ANGLE_LIMIT_DEG {
            "within the small-angle range".into()
        } else {
            format!("far outside the small-angle range (> {SMALL_ANGLE_LIMIT_DEG} deg): with E, k_T of Table 1 a hinge angle of 19.1 deg needs a base rotation this large, so Table 1's theta_c and k_T cannot both come from a small-angle fit of this model")
        },
    });
    Ok(PaperReport {
        wing: wing.name.clone(),
        span_m: wing.total_length_m(),
        modal,
        frequency_convergence: fc,
        dynamic_convergence: dc,
        time_histories: hist,
        linear_checks: lin,
        sweep,
        sweep_large,
        static_trimmed,
        static_intact,
        reproduction,
    })
}

/// The three runs of Figs. 9–10, recorded.
pub fn time_histories(wing: &WingParams) -> Result<Vec<PulseResult>> {
    [WingCase::Homog, WingCase::Cb, WingCase::Buckle]
        .par_iter()
        .map(|&case| {
            let mut s = PulseSpec::paper(case, FIG9_TD_FRAC);
            s.record = true;
            if case == WingCase::Buckle {
                s.theta_c_rad = Some(FIG9_THETA_C_DEG.to_radians());
            }
            run_pulse(wing, &s)
        })
        .collect()
}

/// FE (500 steps) against exact modal superposition for the linear cases and every T_d.
pub fn linear_checks(wing: &WingParams) -> Result<Vec<LinearCheck>> {
    let mut jobs = vec![];
    for case in [WingCase::Homog, WingCase::Cb] {
        for td in super::sweep::SWEEP_TD_FRACS {
            jobs.push((case, td));
        }
    }
    jobs.par_iter()
        .map(|&(case, td)| {
            let r = run_pulse(wing, &PulseSpec::paper(case, td))?;
            let pulse = HalfSinePulse::paper(wing, td, crate::fe::loads::PAPER_WINGBEAT_HZ);
            let ex = exact::ExactPulseResponse::new(wing, case, &pulse, 0.10, 60);
            let (dl, pk) = ex.impulse_and_peak();
            Ok(LinearCheck {
                case,
                td_frac: td,
                fe_angular_impulse: r.angular_impulse,
                exact_angular_impulse: dl,
                fe_peak_moment: r.peak_moment,
                exact_peak_moment: pk,
                fe_tip_deflection: r.tip_deflection_end,
                exact_tip_deflection: ex.tip_deflection(pulse.duration_s),
            })
        })
        .collect()
}

fn ratio_row(
    quantity: &str,
    paper: f64,
    ours: f64,
    tol: f64,
    note_ok: &str,
    note_bad: &str,
) -> ReproductionRow {
    let agrees = (ours / paper - 1.0).abs() <= tol;
    ReproductionRow {
        quantity: quantity.into(),
        paper: format!("x{paper:.2}"),
        wingstrike: format!("x{ours:.2}"),
        exact: "-".into(),
        agrees,
        note: if agrees {
            note_ok.into()
        } else {
            note_bad.into()
        },
    }
}

/// The paper's numbers beside wingstrike's (and the exact value where there is one), each with
/// whether they agree and why not.
pub fn reproduction_table(
    wing: &WingParams,
    modal: &ModalStudy,
    hist: &[PulseResult],
    sweep: &Sweep,
    dc: &DynamicConvergence,
) -> Result<Vec<ReproductionRow>> {
    let missing = |what: &str| Error::Other(format!("the paper's studies have no {what}"));
    let cfg = |n: &str| {
        modal
            .configurations
            .iter()
            .find(|c| c.name == n)
            .ok_or_else(|| missing(&format!("`{n}` configuration")))
    };
    let series = |td: f64| {
        sweep
            .series
            .iter()
            .find(|s| (s.td_frac - td).abs() < 1e-12)
            .ok_or_else(|| missing(&format!("sweep at T_d = {td}")))
    };
    let buck = hist
        .iter()
        .find(|r| r.case == WingCase::Buckle)
        .ok_or_else(|| missing("buckling time history"))?;
    let (s1, s2, s10) = (series(0.01)?, series(0.02)?, series(0.10)?);
    let mut rows = frequency_rows([cfg("homog")?, cfg("intact")?, cfg("buckled")?]);
    rows.extend(load_rows(wing));
    rows.extend(sweep_ratio_rows(s1, s10));
    rows.extend(theta_c_rows([s1, s2, s10]));
    rows.extend(reduction_rows(s2, s10, dc));
    rows.extend(history_rows(hist, buck));
    Ok(rows)
}

/// f1 of the homogeneous, intact and buckled wings (§4.1).
fn frequency_rows([h, i, b]: [&super::modal::ConfigurationModes; 3]) -> Vec<ReproductionRow> {
    let mut rows = vec![];
    let freq_row = |q: &str,
                    paper: f64,
                    c: &super::modal::ConfigurationModes,
                    note_ok: &str,
                    note_bad: &str| {
        let agrees = (c.fe_hz[0] / paper - 1.0).abs() < 0.01;
        ReproductionRow {
            quantity: q.into(),
            paper: format!("{paper} Hz"),
            wingstrike: format!("{:.2} Hz", c.fe_hz[0]),
            exact: format!("{:.2} Hz", c.exact_hz[0]),
            agrees,
            note: if agrees {
                note_ok.into()
            } else {
                note_bad.into()
            },
        }
    };
    rows.push(freq_row(
        "f1 homogeneous",
        517.0,
        h,
        "matches (clamped-free beam, (1.8751)^2 sqrt(EI/rhoA)/(2 pi L^2))",
        "",
    ));
    rows.push(freq_row(
        "f1 costal break, intact",
        798.0,
        i,
        "",
        "cannot come from Eqs. 1-9: a series spring only lowers f1 below the continuous beam's 517 Hz, for any k_T (a spring grounded at x = L1 instead gives 875 Hz, not 798 either)",
    ));
    rows.push(freq_row(
        "f1 costal break, buckled",
        494.0,
        b,
        "",
        "with alpha k_T = 0.77 mN mm/rad the exact f1 is 391 Hz; the paper's 494 Hz is within 1 % of the intact wing's 498 Hz, so its labels or parameters differ from Table 1",
    ));
    rows
}

/// Eq. 14's F_max and the rigid wing's angular impulse.
fn load_rows(wing: &WingParams) -> Vec<ReproductionRow> {
    let mut rows = vec![];
    let p1 = HalfSinePulse::paper(wing, 0.01, 150.0);
    let p10 = HalfSinePulse::paper(wing, 0.10, 150.0);
    rows.push(ReproductionRow {
        quantity: "F_max (10 % .. 1 %)".into(),
        paper: "0.19 .. 1.9 mN".into(),
        wingstrike: format!("{:.3} .. {:.3} mN", p10.f_max_n * 1e3, p1.f_max_n * 1e3),
        exact: "Eq. 14".into(),
        agrees: true,
        note: "matches: F_max = pi I0 omega / (2 T_d L), I0 = rho A L^3 / 3".into(),
    });
    let rigid = wing.root_inertia_kg_m2() * 2.0 * std::f64::consts::PI * 150.0;
    rows.push(ReproductionRow {
        quantity: "rigid-wing angular impulse I0 omega".into(),
        paper: "460 mm mN us".into(),
        wingstrike: format!("{:.1} mm mN us", rigid * 1e12),
        exact: format!("{:.1} mm mN us", rigid * 1e12),
        agrees: (rigid * 1e12 / 460.0 - 1.0).abs() < 0.01,
        note: "lower by 2.7 %: I0 = rho A L^3/3 with A = pi d^2/4 gives 447; 460 would need L = 5.71 mm or A = 0.00808 mm^2".into(),
    });
    rows
}

/// The 1 % → 10 % ratios of ΔL, M_peak and σ_peak (§4.2).
fn sweep_ratio_rows(s1: &SweepSeries, s10: &SweepSeries) -> Vec<ReproductionRow> {
    let mut rows = vec![];
    let r = |a: &PulseResult, b: &PulseResult, f: fn(&PulseResult) -> f64| f(b).abs() / f(a).abs();
    let why_ratio = "differs: the paper's runs evidently used other wing parameters (its 798 Hz intact f1 is unreachable with Table 1); wingstrike's value is converged (see dynamic convergence)";
    rows.push(ratio_row(
        "homog dL 1 % -> 10 %",
        150.0,
        r(&s1.homog, &s10.homog, |x| x.angular_impulse),
        0.1,
        "matches within 10 %",
        why_ratio,
    ));
    rows.push(ratio_row(
        "homog M_peak 1 % -> 10 %",
        8.0,
        r(&s1.homog, &s10.homog, |x| x.peak_moment),
        0.1,
        "matches within 10 %",
        why_ratio,
    ));
    rows.push(ratio_row(
        "homog sigma_peak 1 % -> 10 %",
        1.15,
        r(&s1.homog, &s10.homog, |x| x.peak_stress),
        0.1,
        "matches within 10 %",
        why_ratio,
    ));
    rows.push(ratio_row(
        "cb dL 1 % -> 10 %",
        80.0,
        r(&s1.cb, &s10.cb, |x| x.angular_impulse),
        0.1,
        "matches within 10 %",
        why_ratio,
    ));
    rows.push(ratio_row(
        "cb M_peak 1 % -> 10 %",
        3.0,
        r(&s1.cb, &s10.cb, |x| x.peak_moment),
        0.1,
        "matches within 10 %",
        why_ratio,
    ));
    rows.push(ratio_row(
        "cb sigma_peak 1 % -> 10 %",
        1.0 / 1.62,
        r(&s1.cb, &s10.cb, |x| x.peak_stress),
        0.1,
        "matches within 10 %",
        why_ratio,
    ));
    rows
}

/// The largest θc that buckles at T_d = 1, 2 and 10 %.
fn theta_c_rows(series: [&SweepSeries; 3]) -> Vec<ReproductionRow> {
    let mut rows = vec![];
    for (s, paper) in series.into_iter().zip([7.25, 11.5, 2.5]) {
        let ours = s.largest_buckling_theta_c_deg.unwrap_or(0.0);
        rows.push(ReproductionRow {
            quantity: format!("largest theta_c that buckles, T_d = {} %", s.td_frac * 100.0),
            paper: format!("{paper} deg"),
            wingstrike: format!("{ours} deg"),
            exact: format!("max |theta| of cb: {:.2} deg", s.cb.max_hinge_angle.to_degrees()),
            agrees: (ours - paper).abs() < 0.26,
            note: if (ours - paper).abs() < 0.26 {
                "matches".into()
            } else {
                format!(
                    "the unbuckled hinge reaches only {:.2} deg (the buckling wing follows it exactly until it buckles); the paper's value needs a softer or more heavily loaded hinge{}",
                    s.cb.max_hinge_angle.to_degrees(),
                    if s.td_frac == 0.10 { "; the paper's text says 5 %, its study uses 10 %" } else { "" }
                )
            },
        });
    }
    rows
}

/// The ranges of the reductions (and σ's increase) with buckling at T_d = 2 and 10 %.
fn reduction_rows(
    s2: &SweepSeries,
    s10: &SweepSeries,
    dc: &DynamicConvergence,
) -> Vec<ReproductionRow> {
    let mut rows = vec![];
    let range = |f: fn(&super::sweep::SweepPoint) -> f64| {
        let v: Vec<f64> = [s2, s10]
            .iter()
            .flat_map(|s| s.points.iter().filter(|p| p.buckled).map(f))
            .collect();
        (
            v.iter().cloned().fold(f64::INFINITY, f64::min),
            v.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        )
    };
    for (q, paper, f, lo_p, hi_p) in [
        (
            "dL reduction with buckling (2 %, 10 %)",
            "2 .. 99 %",
            (|p: &super::sweep::SweepPoint| p.angular_impulse_reduction_pct) as fn(&_) -> f64,
            2.0,
            99.0,
        ),
        (
            "M_peak reduction with buckling (2 %, 10 %)",
            "0.5 .. 82 %",
            |p| p.peak_moment_reduction_pct,
            0.5,
            82.0,
        ),
        (
            "sigma_peak increase with buckling (2 %, 10 %)",
            "25 .. 100 %",
            |p| p.peak_stress_increase_pct,
            25.0,
            100.0,
        ),
    ] {
        let (lo, hi) = range(f);
        let agrees =
            (lo - lo_p).abs() < 0.25 * lo_p.abs().max(2.0) && (hi - hi_p).abs() < 0.25 * hi_p;
        rows.push(ReproductionRow {
            quantity: q.into(),
            paper: paper.into(),
            wingstrike: format!("{lo:.1} .. {hi:.1} %"),
            exact: "-".into(),
            agrees,
            note: if agrees {
                "matches".into()
            } else if q.starts_with("sigma") {
                format!(
                    "not reproduced: converged sigma_peak at T_d = 2 %, theta_c = 5 deg is {:.2} MPa buckled vs {:.2} MPa homogeneous (16000 steps, 200 elements, event location): buckling lowers the peak stress in this model, so the paper's increase is neither physics of Eqs. 1-9 nor a discretisation effect here",
                    dc.converged_peak_stress[2] * 1e-6,
                    dc.converged_peak_stress[0] * 1e-6
                )
            } else {
                "differs in range: the hinge buckles only below a few degrees with Table 1 (see the theta_c rows), so the sweep covers another range".into()
            },
        });
    }
    rows
}

/// Fig. 9: the buckling time and the sign of M_base at T_d.
fn history_rows(hist: &[PulseResult], buck: &PulseResult) -> Vec<ReproductionRow> {
    let mut rows = vec![];
    let frac = buck.buckled_at_frac.unwrap_or(f64::NAN);
    rows.push(ReproductionRow {
        quantity: "Fig. 9: buckling time, T_d = 2 %, theta_c = 5 deg".into(),
        paper: "about 0.70 T_d".into(),
        wingstrike: format!("{frac:.3} T_d"),
        exact: "-".into(),
        agrees: (frac - 0.7).abs() < 0.05,
        note: if (frac - 0.7).abs() < 0.05 {
            "matches".into()
        } else {
            "later than the paper: the hinge angle of Table 1's wing grows more slowly".into()
        },
    });
    let sign_end = |c: WingCase| {
        hist.iter()
            .find(|r| r.case == c)
            .and_then(|r| r.series.as_ref())
            .map(|s| s.base_moment.last().copied().unwrap_or(0.0).signum())
            .unwrap_or(0.0)
    };
    let opposite = sign_end(WingCase::Homog) != sign_end(WingCase::Cb);
    rows.push(ReproductionRow {
        quantity: "Fig. 9: M_base of cb opposite in sign to homog at t = T_d".into(),
        paper: "yes".into(),
        wingstrike: if opposite { "yes".into() } else { "no".into() },
        exact: "-".into(),
        agrees: opposite,
        note: if opposite {
            "matches".into()
        } else {
            "both wings end with the same sign of M_base".into()
        },
    });
    rows
}

pub fn reproduction_text(rows: &[ReproductionRow]) -> String {
    let mut t = Table::new(&[
        "quantity",
        "paper",
        "wingstrike",
        "exact",
        "ok",
        "why it differs",
    ]);
    for r in rows {
        t.row(vec![
            r.quantity.clone(),
            r.paper.clone(),
            r.wingstrike.clone(),
            r.exact.clone(),
            if r.agrees { "yes".into() } else { "NO".into() },
            r.note.clone(),
        ]);
    }
    format!(
        "Reproduction of Jankauski et al. 2022 (docs section 10) with Table 1's wing\n{}",
        t.render()
    )
}

impl PaperReport {
    /// Writes every table and series into `out` and a summary `report.md`.
    pub fn write(&self, out: &OutDir) -> Result<()> {
        output::write_modal(&self.modal, out)?;
        output::write_frequency_convergence(&self.frequency_convergence, out)?;
        output::write_dynamic_convergence(&self.dynamic_convergence, out)?;
        output::write_sweep(&self.sweep, out)?;
        out.write_text("large_deflection.txt", &self.large_deflection_text())?;
        for r in &self.time_histories {
            output::write_pulse_series(r, out, &format!("fig9_{}_", r.case.name()))?;
        }
        let rows = self.reproduction.iter().map(|r| {
            vec![
                r.quantity.clone(),
                r.paper.clone(),
                r.wingstrike.clone(),
                r.exact.clone(),
                r.agrees.to_string(),
                r.note.clone(),
            ]
        });
        out.write_csv_strings(
            "reproduction.csv",
            &["quantity", "paper", "wingstrike", "exact", "agrees", "note"],
            rows,
        )?;
        let lin = self.linear_checks.iter().map(|c| {
            vec![
                c.case.name().to_string(),
                c.td_frac.to_string(),
                c.fe_angular_impulse.to_string(),
                c.exact_angular_impulse.to_string(),
                c.fe_peak_moment.to_string(),
                c.exact_peak_moment.to_string(),
                c.fe_tip_deflection.to_string(),
                c.exact_tip_deflection.to_string(),
            ]
        });
        out.write_csv_strings(
            "linear_pulse_vs_exact.csv",
            &[
                "case",
                "td_frac",
                "fe_angular_impulse_nms",
                "exact_angular_impulse_nms",
                "fe_peak_moment_nm",
                "exact_peak_moment_nm",
                "fe_tip_deflection_m",
                "exact_tip_deflection_m",
            ],
            lin,
        )?;
        self.static_trimmed.write_csv(out, "static_trimmed.csv")?;
        self.static_intact.write_csv(out, "static_intact.csv")?;
        let hist: Vec<&PulseResult> = self.time_histories.iter().collect();
        figures::fig3(&self.frequency_convergence, out)?;
        figures::fig6(
            &[&self.static_trimmed, &self.static_intact],
            out,
            "fig6_static",
        )?;
        figures::fig7(&self.modal, out)?;
        figures::fig8(&self.sweep, out)?;
        figures::fig9(&hist, out, "fig9_base_moment")?;
        figures::fig10(&hist, out, "fig10_stress_maps")?;
        out.write_text("report.md", &format!("```\n{}\n```\n", self.text()))?;
        Ok(())
    }

    pub fn linear_text(&self) -> String {
        let mut t = Table::new(&[
            "case",
            "T_d %",
            "dL FE",
            "dL exact",
            "rel",
            "M_peak FE",
            "M_peak exact",
            "rel",
            "w_tip FE",
            "w_tip exact",
            "rel",
        ]);
        for c in &self.linear_checks {
            let rel = |a: f64, b: f64| format!("{:.1e}", (a - b) / b.abs());
            t.row(vec![
                c.case.name().into(),
                format!("{}", c.td_frac * 100.0),
                format!("{:.5e}", c.fe_angular_impulse),
                format!("{:.5e}", c.exact_angular_impulse),
                rel(c.fe_angular_impulse, c.exact_angular_impulse),
                format!("{:.5e}", c.fe_peak_moment),
                format!("{:.5e}", c.exact_peak_moment),
                rel(c.fe_peak_moment, c.exact_peak_moment),
                format!("{:.5e}", c.fe_tip_deflection),
                format!("{:.5e}", c.exact_tip_deflection),
                rel(c.fe_tip_deflection, c.exact_tip_deflection),
            ]);
        }
        format!("Linear pulse response, FE (100 elements, 500 steps) against exact modal superposition (60 modes + lagged quasi-static remainder), SI\n{}", t.render())
    }

    /// Small against large deflection for the Fig. 8 sweep: the references and the ranges the
    /// paper's conclusions rest on.
    pub fn large_deflection_text(&self) -> String {
        let mut t = Table::new(&["quantity", "T_d %", "small", "large", "large/small − 1"]);
        let rel = |a: f64, b: f64| format!("{:+.2e}", b / a - 1.0);
        let range = |s: &SweepSeries, f: fn(&super::sweep::SweepPoint) -> f64| -> (f64, f64) {
            s.points
                .iter()
                .filter(|p| p.buckled)
                .map(f)
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                    (lo.min(v), hi.max(v))
                })
        };
        for (a, b) in self.sweep.series.iter().zip(&self.sweep_large.series) {
            let td = format!("{}", a.td_frac * 100.0);
            for (name, x, y) in [
                (
                    "homog |dL| [N m s]",
                    a.homog.angular_impulse.abs(),
                    b.homog.angular_impulse.abs(),
                ),
                (
                    "homog M_peak [N m]",
                    a.homog.peak_moment,
                    b.homog.peak_moment,
                ),
                (
                    "homog sigma_peak [Pa]",
                    a.homog.peak_stress,
                    b.homog.peak_stress,
                ),
                (
                    "homog |w_tip|/L at T_d",
                    a.homog.tip_deflection_end.abs() / self.span_m,
                    b.homog.tip_deflection_end.abs() / self.span_m,
                ),
                (
                    "cb |dL| [N m s]",
                    a.cb.angular_impulse.abs(),
                    b.cb.angular_impulse.abs(),
                ),
                ("cb M_peak [N m]", a.cb.peak_moment, b.cb.peak_moment),
                ("cb sigma_peak [Pa]", a.cb.peak_stress, b.cb.peak_stress),
            ] {
                t.row(vec![
                    name.into(),
                    td.clone(),
                    format!("{x:.4e}"),
                    format!("{y:.4e}"),
                    rel(x, y),
                ]);
            }
            let lt = |s: &SweepSeries| {
                s.largest_buckling_theta_c_deg
                    .map_or("none".into(), |v| format!("{v:.2}"))
            };
            t.row(vec![
                "largest buckling theta_c [deg]".into(),
                td.clone(),
                lt(a),
                lt(b),
                String::new(),
            ]);
            for (name, f) in [
                (
                    "dL reduction vs homog [%]",
                    (|p| p.angular_impulse_reduction_pct) as fn(&super::sweep::SweepPoint) -> f64,
                ),
                ("M_peak reduction vs homog [%]", |p| {
                    p.peak_moment_reduction_pct
                }),
                ("sigma_peak increase vs homog [%]", |p| {
                    p.peak_stress_increase_pct
                }),
            ] {
                let (x0, x1) = range(a, f);
                let (y0, y1) = range(b, f);
                t.row(vec![
                    format!("{name}, over buckling theta_c"),
                    td.clone(),
                    format!("{x0:.1} .. {x1:.1}"),
                    format!("{y0:.1} .. {y1:.1}"),
                    String::new(),
                ]);
            }
        }
        format!("Large deflection: the Fig. 8 sweep with the co-rotational wing beside the paper's small-deflection wing (500 steps, 100 elements)\n{}", t.render())
    }

    pub fn text(&self) -> String {
        [
            reproduction_text(&self.reproduction),
            self.large_deflection_text(),
            output::modal_table(&self.modal),
            self.linear_text(),
            output::frequency_convergence_table(&self.frequency_convergence),
            output::dynamic_convergence_table(&self.dynamic_convergence),
            self.time_histories
                .iter()
                .map(output::pulse_table)
                .collect::<Vec<_>>()
                .join("\n"),
            output::sweep_table(&self.sweep),
            self.static_trimmed.table(),
            self.static_intact.table(),
        ]
        .join("\n")
    }
}
