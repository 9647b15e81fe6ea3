//! Root kinematics beyond the closed forms: measured stroke angles from a table, interpolated
//! C² by a natural cubic spline. (The smooth spin-up ramp, φ̇ = (Ω/T)(t − (T/2π) sin(2πt/T))
//! for t ≤ T, then Ω (Simo & Vu-Quoc 1986), is `util::ramp`.)

use crate::error::{Error, Result};
use std::path::Path;

/// A natural cubic spline through (t_i, φ_i): φ, φ̇, φ̈ continuous, φ̈ = 0 at both ends.
#[derive(Debug, Clone, PartialEq)]
pub struct CubicSpline {
    t: Vec<f64>,
    y: Vec<f64>,
    /// Second derivatives at the knots.
    m: Vec<f64>,
}

/// Most rows a kinematics table may have.
pub const MAX_TABLE_ROWS: usize = 1_000_000;
/// Largest stroke angle a table may give [rad] (a thousand turns: a spinning root).
pub const MAX_TABLE_ANGLE_RAD: f64 = 1.0e4;

impl CubicSpline {
    /// Knots strictly increasing in t, at least 2, all finite.
    pub fn new(t: Vec<f64>, y: Vec<f64>, source: &str) -> Result<Self> {
        let n = t.len();
        if n < 2 || n != y.len() {
            return Err(Error::invalid(
                source,
                "t_s",
                "a table needs at least 2 rows",
            ));
        }
        for i in 0..n {
            if !(t[i].is_finite() && y[i].is_finite()) {
                return Err(Error::invalid(
                    source,
                    format!("row {}", i + 2),
                    "t_s and angle_rad must be finite numbers",
                ));
            }
            if i > 0 && t[i] <= t[i - 1] {
                return Err(Error::invalid(
                    source,
                    format!("row {}", i + 2),
                    format!("t_s must increase strictly ({} after {})", t[i], t[i - 1]),
                ));
            }
        }
        // tridiagonal system for the knot curvatures, natural ends (Thomas algorithm)
        let mut m = vec![0.0; n];
        if n > 2 {
            let mut c = vec![0.0; n];
            let mut d = vec![0.0; n];
            for i in 1..n - 1 {
                let (h0, h1) = (t[i] - t[i - 1], t[i + 1] - t[i]);
                let a = h0;
                let b = 2.0 * (h0 + h1);
                let cc = h1;
                let r = 6.0 * ((y[i + 1] - y[i]) / h1 - (y[i] - y[i - 1]) / h0);
                let denom = b - a * c[i - 1];
                c[i] = cc / denom;
                d[i] = (r - a * d[i - 1]) / denom;
            }
            for i in (1..n - 1).rev() {
                m[i] = d[i] - c[i] * m[i + 1];
            }
        }
        Ok(CubicSpline { t, y, m })
    }

    /// Reads a CSV with the header `t_s,angle_rad` (at most [`MAX_TABLE_ROWS`] rows, angles
    /// within ±[`MAX_TABLE_ANGLE_RAD`]).
    pub fn from_csv(path: &Path) -> Result<Self> {
        let src = path.display().to_string();
        let text = crate::util::read_input(path, "kinematics table")?;
        let mut rd = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        let h = rd
            .headers()
            .map_err(|e| Error::file(path, format!("bad header: {e}")))?
            .clone();
        if h.len() != 2 || &h[0] != "t_s" || &h[1] != "angle_rad" {
            return Err(Error::invalid(
                &src,
                "header",
                format!(
                    "must be `t_s,angle_rad`, got `{}`",
                    crate::util::excerpt(&h.iter().collect::<Vec<_>>().join(","), 60)
                ),
            ));
        }
        let (mut t, mut y) = (vec![], vec![]);
        for (i, rec) in rd.records().enumerate() {
            let rec =
                rec.map_err(|e| Error::invalid(&src, format!("row {}", i + 2), e.to_string()))?;
            if t.len() >= MAX_TABLE_ROWS {
                return Err(Error::invalid(
                    &src,
                    "rows",
                    format!("more than {MAX_TABLE_ROWS} rows"),
                ));
            }
            let num = |k: usize, name: &str| -> Result<f64> {
                rec.get(k)
                    .and_then(|s| s.parse::<f64>().ok())
                    .ok_or_else(|| {
                        Error::invalid(&src, format!("row {} {name}", i + 2), "not a number")
                    })
            };
            t.push(num(0, "t_s")?);
            let angle = num(1, "angle_rad")?;
            if angle.is_nan() || angle.abs() > MAX_TABLE_ANGLE_RAD {
                return Err(Error::invalid(
                    &src,
                    format!("row {} angle_rad", i + 2),
                    format!(
                        "{angle:e} is not a stroke angle (|angle| <= {MAX_TABLE_ANGLE_RAD} rad)"
                    ),
                ));
            }
            y.push(angle);
        }
        Self::new(t, y, &src)
    }

    pub fn start(&self) -> f64 {
        self.t[0]
    }
    pub fn end(&self) -> f64 {
        // a spline has at least two knots (`new` refuses fewer)
        self.t[self.t.len() - 1]
    }

    /// (φ, φ̇, φ̈) at t, clamped to the table's range.
    pub fn at(&self, t: f64) -> (f64, f64, f64) {
        let t = t.clamp(self.start(), self.end());
        let i = match self.t.binary_search_by(|x| x.total_cmp(&t)) {
            Ok(i) => i.min(self.t.len() - 2),
            Err(i) => (i.max(1) - 1).min(self.t.len() - 2),
        };
        let h = self.t[i + 1] - self.t[i];
        let (a, b) = ((self.t[i + 1] - t) / h, (t - self.t[i]) / h);
        let (m0, m1, y0, y1) = (self.m[i], self.m[i + 1], self.y[i], self.y[i + 1]);
        let y = a * y0 + b * y1 + ((a * a * a - a) * m0 + (b * b * b - b) * m1) * h * h / 6.0;
        let dy = (y1 - y0) / h + ((1.0 - 3.0 * a * a) * m0 + (3.0 * b * b - 1.0) * m1) * h / 6.0;
        let ddy = a * m0 + b * m1;
        (y, dy, ddy)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spline_reproduces_a_cubic_with_zero_end_curvature_exactly_and_a_sine_closely() {
        // a straight line: exact
        let t: Vec<f64> = (0..11).map(|i| i as f64 * 0.1).collect();
        let s =
            CubicSpline::new(t.clone(), t.iter().map(|x| 2.0 * x + 1.0).collect(), "x").unwrap();
        let (y, dy, ddy) = s.at(0.537);
        assert!((y - 2.074).abs() < 1e-14 && (dy - 2.0).abs() < 1e-13 && ddy.abs() < 1e-12);
        // a sine sampled at 200 points: value, rate and acceleration close, C² across knots
        let n = 200;
        let t: Vec<f64> = (0..=n).map(|i| i as f64 / n as f64).collect();
        let w = 2.0 * std::f64::consts::PI;
        let s =
            CubicSpline::new(t.clone(), t.iter().map(|x| (w * x).sin()).collect(), "x").unwrap();
        for x in [0.25, 0.4321, 0.61] {
            let (y, dy, ddy) = s.at(x);
            assert!((y - (w * x).sin()).abs() < 1e-7, "{x}");
            assert!((dy - w * (w * x).cos()).abs() < 1e-4, "{x}");
            assert!((ddy + w * w * (w * x).sin()).abs() < 1e-2, "{x}");
        }
        let k = t[77];
        let (a, b) = (s.at(k - 1e-12), s.at(k + 1e-12));
        assert!((a.2 - b.2).abs() < 1e-6);
    }

    #[test]
    fn bad_tables_are_refused() {
        assert!(CubicSpline::new(vec![0.0], vec![0.0], "x").is_err());
        assert!(CubicSpline::new(vec![0.0, 0.0], vec![0.0, 1.0], "x").is_err());
        assert!(CubicSpline::new(vec![0.0, f64::NAN], vec![0.0, 1.0], "x").is_err());
    }
}
