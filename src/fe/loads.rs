//! Loads on the wing: the paper's half-sine tip pulse (Eqs. 13–14) and point stencils for the
//! general per-point load interface (the contact sandbox calls these every step).

use super::model::WingModel;
use super::params::WingParams;
use crate::error::{Error, Result};
use std::f64::consts::PI;

/// Consistent nodal weights of a transverse point force at one position on the wing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointStencil {
    pub dofs: [usize; 4],
    pub weights: [f64; 4],
}

impl PointStencil {
    pub fn at(model: &WingModel, x_m: f64) -> Result<Self> {
        let (e, xi) = model.locate(x_m).ok_or_else(|| {
            Error::invalid(
                "load",
                "x",
                format!(
                    "{x_m} m lies outside the wing [0, {}] m",
                    model.params.total_length_m()
                ),
            )
        })?;
        let el = &model.elements[e];
        Ok(PointStencil {
            dofs: el.dofs,
            weights: el.shape(xi),
        })
    }
    /// f += F·N(x).
    #[inline]
    pub fn add(&self, f: &mut [f64], force_n: f64) {
        for (d, w) in self.dofs.iter().zip(self.weights) {
            f[*d] += force_n * w;
        }
    }
    /// w(x) = N(x)·q.
    #[inline]
    pub fn interpolate(&self, q: &[f64]) -> f64 {
        self.dofs
            .iter()
            .zip(self.weights)
            .map(|(d, w)| q[*d] * w)
            .sum()
    }
}

/// Wingbeat frequency of the paper, 150 Hz (T_wb = 6.67 ms).
pub const PAPER_WINGBEAT_HZ: f64 = 150.0;

/// F(t) = −F_max sin(πt/T_d) on [0, T_d], acting at the tip in the −w direction (Eq. 13).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HalfSinePulse {
    pub f_max_n: f64,
    pub duration_s: f64,
    pub x_m: f64,
}

impl HalfSinePulse {
    /// The paper's pulse: T_d = frac·T_wb, F_max from (2T_d/π)·F_max·L = I0·ω with
    /// ω = 2π·f_wb and I0 the rigid wing's inertia about its root (Eq. 14).
    pub fn paper(wing: &WingParams, td_frac: f64, wingbeat_hz: f64) -> Self {
        let t_d = td_frac / wingbeat_hz;
        let l = wing.total_length_m();
        let omega = 2.0 * PI * wingbeat_hz;
        HalfSinePulse {
            f_max_n: PI * wing.root_inertia_kg_m2() * omega / (2.0 * t_d * l),
            duration_s: t_d,
            x_m: l,
        }
    }

    /// Signed transverse force at t (negative: the paper's load acts along −w).
    #[inline]
    pub fn force(&self, t: f64) -> f64 {
        if (0.0..=self.duration_s).contains(&t) {
            -self.f_max_n * (PI * t / self.duration_s).sin()
        } else {
            0.0
        }
    }

    /// Its linear impulse ∫F dt = −2T_d F_max/π.
    pub fn impulse(&self) -> f64 {
        -2.0 * self.duration_s * self.f_max_n / PI
    }
}
