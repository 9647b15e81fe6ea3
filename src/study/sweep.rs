//! The θc sweep of Fig. 8: for T_d ∈ {1, 2, 10} % T_wb, θc from 0.5° in 0.25° steps until
//! the wing no longer buckles, with the `cb` and `homog` wings beside.

use super::pulse::{run_pulse, PulseResult, PulseSpec};
use crate::error::Result;
use crate::fe::{WingCase, WingParams};
use rayon::prelude::*;
use serde::Serialize;

pub const SWEEP_TD_FRACS: [f64; 3] = [0.01, 0.02, 0.10];
pub const THETA_C_START_DEG: f64 = 0.5;
pub const THETA_C_STEP_DEG: f64 = 0.25;

/// One buckling run of the sweep and its change against the homogeneous wing [%].
#[derive(Debug, Clone, Serialize)]
pub struct SweepPoint {
    pub theta_c_deg: f64,
    pub buckled: bool,
    pub angular_impulse: f64,
    pub peak_moment: f64,
    pub peak_stress: f64,
    pub peak_stress_x: f64,
    /// (|homog| − |buckle|)/|homog|·100: positive is a reduction.
    pub angular_impulse_reduction_pct: f64,
    pub peak_moment_reduction_pct: f64,
    /// (buckle − homog)/homog·100: positive is an increase.
    pub peak_stress_increase_pct: f64,
    pub buckled_at_frac: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct SweepSeries {
    pub td_frac: f64,
    pub homog: PulseResult,
    pub cb: PulseResult,
    pub points: Vec<SweepPoint>,
    /// The largest θc of the grid at which the wing buckles (None if none does).
    pub largest_buckling_theta_c_deg: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Sweep {
    pub steps: usize,
    pub series: Vec<SweepSeries>,
}

/// Fig. 8's changes of a run against the homogeneous wing [%]: the reductions of |ΔL| and
/// |M_peak|, (|homog| − |run|)/|homog|·100, and the increase of σ_peak, (run − homog)/homog·100.
pub fn change_against_homog(r: &PulseResult, homog: &PulseResult) -> [f64; 3] {
    let reduction = |a: f64, b: f64| (b.abs() - a.abs()) / b.abs() * 100.0;
    [
        reduction(r.angular_impulse, homog.angular_impulse),
        reduction(r.peak_moment, homog.peak_moment),
        (r.peak_stress - homog.peak_stress) / homog.peak_stress * 100.0,
    ]
}

/// Runs the sweep; `progress` is called once per finished run.
pub fn run_sweep(wing: &WingParams, steps: usize, progress: &(dyn Fn() + Sync)) -> Result<Sweep> {
    run_sweep_with(wing, steps, crate::fe::Deflection::STUDY_DEFAULT, progress)
}

/// The sweep with a chosen beam theory.
pub fn run_sweep_with(
    wing: &WingParams,
    steps: usize,
    deflection: crate::fe::Deflection,
    progress: &(dyn Fn() + Sync),
) -> Result<Sweep> {
    let series = SWEEP_TD_FRACS
        .par_iter()
        .map(|&td| {
            let spec = |case, tc: Option<f64>| {
                let mut s = PulseSpec::paper(case, td);
                s.deflection = deflection;
                s.steps = steps;
                s.theta_c_rad = tc.map(f64::to_radians);
                s
            };
            let homog = run_pulse(wing, &spec(WingCase::Homog, None))?;
            let cb = run_pulse(wing, &spec(WingCase::Cb, None))?;
            progress();
            progress();
            // Until it buckles the buckling wing follows the cb wing exactly, so it buckles at
            // θc iff the cb wing's hinge angle exceeds θc on the grid: the grid ends at the
            // first θc at or above max|θ_cb| (the first that does not buckle).
            let theta_max_deg = cb.max_hinge_angle.to_degrees();
            let mut grid = vec![];
            let mut k = 0;
            loop {
                let tc = THETA_C_START_DEG + THETA_C_STEP_DEG * k as f64;
                grid.push(tc);
                if tc >= theta_max_deg || k > 10_000 {
                    break;
                }
                k += 1;
            }
            let points = grid
                .par_iter()
                .map(|&tc| {
                    let r = run_pulse(wing, &spec(WingCase::Buckle, Some(tc)))?;
                    progress();
                    let [dl, mp, sg] = change_against_homog(&r, &homog);
                    Ok(SweepPoint {
                        theta_c_deg: tc,
                        buckled: r.buckled_at_frac.is_some(),
                        angular_impulse: r.angular_impulse,
                        peak_moment: r.peak_moment,
                        peak_stress: r.peak_stress,
                        peak_stress_x: r.peak_stress_x,
                        angular_impulse_reduction_pct: dl,
                        peak_moment_reduction_pct: mp,
                        peak_stress_increase_pct: sg,
                        buckled_at_frac: r.buckled_at_frac,
                    })
                })
                .collect::<Result<Vec<_>>>()?;
            let largest = points
                .iter()
                .filter(|p| p.buckled)
                .map(|p| p.theta_c_deg)
                .fold(None, |a: Option<f64>, b| Some(a.map_or(b, |a| a.max(b))));
            Ok(SweepSeries {
                td_frac: td,
                homog,
                cb,
                points,
                largest_buckling_theta_c_deg: largest,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(Sweep { steps, series })
}
