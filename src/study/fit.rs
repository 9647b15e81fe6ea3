//! Parameter identification from the two static tests (paper §3, Table 1): E from the trimmed
//! wing, then k_T and α·k_T from the intact wing, θc bracketed by the last intact and the first
//! buckled step. The model is linear on each branch (F = s·ψ), so least squares on the model
//! is a regression through the origin per branch; standard errors by the delta method.

use super::static_test::Phase;
use crate::error::{Error, Result};
use crate::fe::WingParams;
use serde::Serialize;
use std::path::Path;

/// One measured point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    pub base_angle_deg: f64,
    pub force_n: f64,
    pub phase: Phase,
    /// Line in the file (1-based, header = 1).
    pub line: usize,
}

/// Reads `base_angle_deg,force_n,phase` (one header line, rows in test order).
pub fn read_measurements(path: &Path) -> Result<Vec<Measurement>> {
    let text = crate::util::read_input(path, "measurements")?;
    parse_measurements(&text, &path.display().to_string())
}

pub fn parse_measurements(text: &str, source: &str) -> Result<Vec<Measurement>> {
    let err = |line: usize, msg: String| Error::input(format!("{source}:{line}"), msg);
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let header = rdr
        .headers()
        .map_err(|e| err(1, format!("cannot read the header: {e}")))?
        .clone();
    let col = |name: &str| {
        header.iter().position(|h| h == name).ok_or_else(|| {
            err(
                1,
                format!("missing column `{name}` (need base_angle_deg,force_n,phase)"),
            )
        })
    };
    let (ca, cf, cp) = (col("base_angle_deg")?, col("force_n")?, col("phase")?);
    let mut out = vec![];
    for (i, rec) in rdr.records().enumerate() {
        let line = i + 2;
        let rec = rec.map_err(|e| err(line, e.to_string()))?;
        // a base angle in (−90, 90) deg and a load-cell force within ±1 N (insect wings: mN)
        let num = |c: usize, name: &str, bound: f64| -> Result<f64> {
            let s = rec.get(c).unwrap_or("");
            let v = s
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| err(line, format!("`{name}` is not a number: `{s}`")))?;
            if v.abs() >= bound {
                return Err(err(
                    line,
                    format!("`{name}` = {s} is outside (−{bound}, {bound})"),
                ));
            }
            Ok(v)
        };
        let phase = match rec.get(cp).unwrap_or("") {
            "loading" => Phase::Loading,
            "unloading" => Phase::Unloading,
            other => {
                return Err(err(
                    line,
                    format!("unknown phase `{other}` (loading or unloading)"),
                ))
            }
        };
        out.push(Measurement {
            base_angle_deg: num(ca, "base_angle_deg", 90.0)?,
            force_n: num(cf, "force_n", 1.0)?,
            phase,
            line,
        });
    }
    Ok(out)
}

/// Slope of F = s·ψ through the origin, its standard error and the residual RMS.
fn slope_through_origin(pts: &[(f64, f64)]) -> (f64, f64, f64) {
    let sxx: f64 = pts.iter().map(|p| p.0 * p.0).sum();
    let sxy: f64 = pts.iter().map(|p| p.0 * p.1).sum();
    let s = sxy / sxx;
    let ss: f64 = pts.iter().map(|p| (p.1 - s * p.0).powi(2)).sum();
    let n = pts.len() as f64;
    let se = if pts.len() > 1 {
        (ss / (n - 1.0) / sxx).sqrt()
    } else {
        f64::NAN
    };
    (s, se, (ss / n).sqrt())
}

#[derive(Debug, Clone, Serialize)]
pub struct FitResult {
    pub youngs_modulus: f64,
    pub youngs_modulus_stderr: f64,
    pub k_t: f64,
    pub k_t_stderr: f64,
    pub alpha: f64,
    pub alpha_stderr: f64,
    pub theta_c_deg: f64,
    pub theta_c_deg_stderr: f64,
    /// θc lies between the hinge angle of the last intact step and that of the first buckled step (before it buckles).
    pub theta_c_bracket_deg: [f64; 2],
    pub trimmed_residual_rms: f64,
    pub intact_residual_rms: f64,
    pub intact_points: usize,
    pub buckled_points: usize,
}

/// The fit. `wing` gives d, L1, L2 (and nothing else).
pub fn fit(
    wing: &WingParams,
    trimmed: &[Measurement],
    trimmed_x: f64,
    trimmed_src: &str,
    intact: &[Measurement],
    intact_x: f64,
    intact_src: &str,
) -> Result<FitResult> {
    wing.require_uniform(
        "fit",
        "the fit of Table 1 (F = 3EIψ/X² and the beam compliances)",
    )?;
    check_load_cells(wing, trimmed_x, intact_x)?;
    let l1 = wing.beam1.length_m;
    let i1 = wing.beam1.second_moment_m4();
    let (e, se_e, rms_t) = youngs_modulus(trimmed, trimmed_x, i1, trimmed_src)?;

    let (loading, split, intact_pts, buckled_pts) = split_at_buckling(intact, intact_src)?;
    let x = intact_x;
    let a = (x - l1).powi(2);
    let b = x.powi(3) / (3.0 * e * i1); // beam compliance at X
    let se_b = b * se_e / e;
    let spring = |pts: &[(f64, f64)]| -> Result<(f64, f64, f64)> {
        let (s, se_s, rms) = slope_through_origin(pts);
        let c = x / s;
        if c <= b {
            return Err(Error::input(intact_src, format!("the intact wing is stiffer than its beams alone (compliance {c:e} <= {b:e} m/N): inconsistent with the trimmed test")));
        }
        let k = a / (c - b);
        let dk_ds = a * x / (s * s * (c - b).powi(2));
        let dk_db = a / (c - b).powi(2);
        Ok((
            k,
            ((dk_ds * se_s).powi(2) + (dk_db * se_b).powi(2)).sqrt(),
            rms,
        ))
    };
    let (k1, se_k1, rms1) = spring(&intact_pts)?;
    let (k2, se_k2, rms2) = spring(&buckled_pts)?;
    let alpha = k2 / k1;
    let se_alpha = alpha * ((se_k1 / k1).powi(2) + (se_k2 / k2).powi(2)).sqrt();
    if !(k1.is_finite() && (1e-8..=1e3).contains(&k1) && (1e-4..=1.0).contains(&alpha)) {
        return Err(Error::input(intact_src, format!("the intact test gives k_T = {k1:e} N·m/rad and alpha = {alpha:e}, outside k_T in [1e-8, 1e3], alpha in [1e-4, 1]: not a costal break that softens when it buckles"
        )));
    }
    // θ = F (X − L1)/k on the intact branch: last intact step, and the first buckled step before it buckles
    let s1 = x / (a / k1 + b);
    let last = intact_pts[intact_pts.len() - 1];
    let first_buckled = loading[split].base_angle_deg.to_radians();
    let th_lo = (s1 * last.0 * (x - l1) / k1).to_degrees();
    let th_hi = (s1 * first_buckled * (x - l1) / k1).to_degrees();
    let n_int = intact_pts.len() as f64;
    let n_b = buckled_pts.len() as f64;
    let tc = 0.5 * (th_lo + th_hi);
    if !(tc.is_finite() && tc > 0.0 && tc <= 90.0) {
        return Err(Error::input(intact_src, format!("the intact test gives theta_c = {tc:e} deg, outside (0, 90] deg: the force drop is not a buckling of the costal break"
        )));
    }
    Ok(FitResult {
        youngs_modulus: e,
        youngs_modulus_stderr: se_e,
        k_t: k1,
        k_t_stderr: se_k1,
        alpha,
        alpha_stderr: se_alpha,
        theta_c_deg: 0.5 * (th_lo + th_hi),
        theta_c_deg_stderr: (th_hi - th_lo) / 12f64.sqrt(),
        theta_c_bracket_deg: [th_lo, th_hi],
        trimmed_residual_rms: rms_t,
        intact_residual_rms: ((rms1 * rms1 * n_int + rms2 * rms2 * n_b) / (n_int + n_b)).sqrt(),
        intact_points: intact_pts.len(),
        buckled_points: buckled_pts.len(),
    })
}

/// The trimmed cell on the inner beam, the intact cell distal of the break, each at least 1 %
/// of a beam from the root or the break (closer, k_T is not observable).
fn check_load_cells(wing: &WingParams, trimmed_x: f64, intact_x: f64) -> Result<()> {
    let l1 = wing.beam1.length_m;
    if !(trimmed_x > 0.0 && trimmed_x <= l1) {
        return Err(Error::invalid(
            "fit",
            "trimmed_load_cell_x",
            format!("{trimmed_x} m is not on the trimmed wing (0, {l1}] m"),
        ));
    }
    // at least 1 % of a beam from the hinge (and from the root): closer, k_T is not observable
    let (l2, gap1) = (wing.beam2.length_m, 0.01 * l1);
    if trimmed_x.is_nan() || trimmed_x < gap1 {
        return Err(Error::invalid(
            "fit",
            "trimmed_load_cell_x",
            format!("{trimmed_x} m is closer to the root than 1 % of the beam ({gap1} m)"),
        ));
    }
    if !(intact_x >= l1 + 0.01 * l2 && intact_x <= wing.total_length_m()) {
        return Err(Error::invalid(
            "fit",
            "intact_load_cell_x",
            format!(
                "{intact_x} m is not distal of the costal break by at least 1 % of the outer beam: [{}, {}] m",
                l1 + 0.01 * l2,
                wing.total_length_m()
            ),
        ));
    }
    Ok(())
}

/// E from the trimmed wing, F = 3EIψ/X² (slope through the origin): E, its standard error
/// and the rms residual.
fn youngs_modulus(
    trimmed: &[Measurement],
    trimmed_x: f64,
    i1: f64,
    trimmed_src: &str,
) -> Result<(f64, f64, f64)> {
    let pts = |m: &[Measurement]| -> Vec<(f64, f64)> {
        m.iter()
            .filter(|p| p.base_angle_deg != 0.0)
            .map(|p| (p.base_angle_deg.to_radians(), p.force_n))
            .collect()
    };
    // E from the trimmed wing: F = 3EIψ/X²
    let tp = pts(trimmed);
    if tp.len() < 2 {
        return Err(Error::input(
            trimmed_src,
            format!(
                "{} points with a non-zero base angle; the fit of E needs at least 2",
                tp.len()
            ),
        ));
    }
    let (s, se_s, rms_t) = slope_through_origin(&tp);
    let e = s * trimmed_x * trimmed_x / (3.0 * i1);
    let se_e = se_s * trimmed_x * trimmed_x / (3.0 * i1);
    if !(e.is_finite() && (1e3..=1e13).contains(&e)) {
        return Err(Error::input(trimmed_src, format!("the trimmed test gives E = {e:e} Pa (slope {s:e} N/rad), outside [1e3, 1e13] Pa: are the forces in N and the angles in degrees?"
        )));
    }

    Ok((e, se_e, rms_t))
}

type Points = Vec<(f64, f64)>;

/// The intact test's loading branch split at the force drop of buckling: the loading steps,
/// the index of the first buckled one, the intact points and the buckled ones (ψ [rad], F [N]).
fn split_at_buckling<'a>(
    intact: &'a [Measurement],
    intact_src: &str,
) -> Result<(Vec<&'a Measurement>, usize, Points, Points)> {
    // intact: split the loading branch at the force drop of buckling
    let loading: Vec<&Measurement> = intact
        .iter()
        .filter(|m| m.phase == Phase::Loading && m.base_angle_deg != 0.0)
        .collect();
    let unloading: Vec<&Measurement> = intact
        .iter()
        .filter(|m| m.phase == Phase::Unloading && m.base_angle_deg != 0.0)
        .collect();
    let ratio = |m: &Measurement| m.force_n / m.base_angle_deg.to_radians();
    // buckling: the first loading step whose F/ψ falls below the mean of its predecessors by 10 %
    let mut split = None;
    for i in 1..loading.len() {
        let mean: f64 = loading[..i].iter().map(|m| ratio(m)).sum::<f64>() / i as f64;
        if ratio(loading[i]) < 0.9 * mean {
            split = Some(i);
            break;
        }
    }
    let Some(split) = split else {
        return Err(Error::input(intact_src, "no buckling in the intact test (no drop of F/angle while loading): alpha and theta_c cannot be identified"));
    };
    let intact_pts: Vec<(f64, f64)> = loading[..split]
        .iter()
        .map(|m| (m.base_angle_deg.to_radians(), m.force_n))
        .collect();
    let buckled_pts: Vec<(f64, f64)> = loading[split..]
        .iter()
        .chain(unloading.iter())
        .map(|m| (m.base_angle_deg.to_radians(), m.force_n))
        .collect();
    if intact_pts.len() < 2 || buckled_pts.len() < 2 {
        return Err(Error::input(
            intact_src,
            format!(
                "{} intact and {} buckled points; k_T and alpha need at least 2 of each",
                intact_pts.len(),
                buckled_pts.len()
            ),
        ));
    }
    Ok((loading, split, intact_pts, buckled_pts))
}

impl FitResult {
    pub fn table(&self) -> String {
        let mut t = crate::report::Table::new(&["parameter", "estimate", "std. error", "unit"]);
        t.row(vec![
            "E".into(),
            format!("{:.5e}", self.youngs_modulus),
            format!("{:.2e}", self.youngs_modulus_stderr),
            "Pa".into(),
        ]);
        t.row(vec![
            "k_T".into(),
            format!("{:.5e}", self.k_t),
            format!("{:.2e}", self.k_t_stderr),
            "N m/rad".into(),
        ]);
        t.row(vec![
            "alpha".into(),
            format!("{:.5}", self.alpha),
            format!("{:.2e}", self.alpha_stderr),
            "-".into(),
        ]);
        t.row(vec![
            "theta_c".into(),
            format!("{:.4}", self.theta_c_deg),
            format!("{:.2e}", self.theta_c_deg_stderr),
            "deg".into(),
        ]);
        format!(
            "Fit (E from the trimmed test, k_T and alpha from the intact test)\n{}theta_c bracket: [{:.4}, {:.4}] deg (last intact step, first buckled step)\nresidual RMS: trimmed {:.3e} N, intact {:.3e} N ({} intact, {} buckled points)\n",
            t.render(),
            self.theta_c_bracket_deg[0],
            self.theta_c_bracket_deg[1],
            self.trimmed_residual_rms,
            self.intact_residual_rms,
            self.intact_points,
            self.buckled_points
        )
    }
}
