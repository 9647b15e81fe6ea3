//! Lowest eigenpairs of K φ = λ M φ for banded K, M (paper §4.1).
//!
//! Sturm-sequence bisection: the number of negative pivots of LDLᵀ(K − σM) is the number of
//! eigenvalues below σ. Bisection isolates each eigenvalue; shifted inverse iteration then
//! gives its vector, and the Rayleigh quotient its value to round-off.

use super::band::{BandLdltW, SymBandW};
use crate::error::{Error, Result};

/// One eigenpair, λ = ω², φ normalised to φᵀMφ = 1.
#[derive(Debug, Clone)]
pub struct Mode {
    pub lambda: f64,
    pub shape: Vec<f64>,
}

impl Mode {
    pub fn omega(&self) -> f64 {
        self.lambda.sqrt()
    }
    pub fn frequency_hz(&self) -> f64 {
        self.omega() / (2.0 * std::f64::consts::PI)
    }
}

fn shifted<const W: usize>(k: &SymBandW<W>, m: &SymBandW<W>, sigma: f64) -> Result<BandLdltW<W>> {
    let mut s = sigma;
    for _ in 0..8 {
        if let Ok(f) = BandLdltW::factor(&SymBandW::lin_comb(1.0, k, -s, m)) {
            return Ok(f);
        }
        s *= 1.0 + 1e-13; // landed exactly on an eigenvalue: step off it
    }
    Err(Error::Singular {
        what: format!("the eigen solver's K − σM at σ = {sigma}"),
        row: None,
    })
}

fn count_below<const W: usize>(k: &SymBandW<W>, m: &SymBandW<W>, sigma: f64) -> Result<usize> {
    Ok(shifted(k, m, sigma)?.negative_pivots())
}

/// The `count` lowest eigenvalues, ascending.
pub fn lowest_eigenvalues<const W: usize>(
    k: &SymBandW<W>,
    m: &SymBandW<W>,
    count: usize,
) -> Result<Vec<f64>> {
    Ok(lowest_modes(k, m, count)?
        .into_iter()
        .map(|md| md.lambda)
        .collect())
}

/// The `count` lowest eigenpairs of K φ = λ M φ (K, M symmetric positive definite).
pub fn lowest_modes<const W: usize>(
    k: &SymBandW<W>,
    m: &SymBandW<W>,
    count: usize,
) -> Result<Vec<Mode>> {
    let n = k.order();
    let count = count.min(n);
    if count == 0 {
        return Ok(vec![]);
    }
    if count_below(k, m, 0.0)? != 0 {
        return Err(Error::Singular {
            what: "the eigen solver's stiffness (not positive definite: a wing free to move)"
                .into(),
            row: None,
        });
    }
    // upper bracket
    let mut hi = 1.0;
    let mut c_hi = count_below(k, m, hi)?;
    while c_hi < count {
        hi *= 16.0;
        c_hi = count_below(k, m, hi)?;
        if !hi.is_finite() {
            return Err(Error::Other(
                "the eigen solver found no upper bound for the spectrum (a non-finite matrix)"
                    .into(),
            ));
        }
    }
    // samples (σ, count) shared by every eigenvalue's bracket
    let mut samples: Vec<(f64, usize)> = vec![(0.0, 0), (hi, c_hi)];
    let mut modes = Vec::with_capacity(count);
    for j in 0..count {
        // bracket [lo, hi]: count(lo) ≤ j < count(hi)
        let mut lo = samples
            .iter()
            .filter(|s| s.1 <= j)
            .map(|s| s.0)
            .fold(0.0, f64::max);
        let mut hi = samples
            .iter()
            .filter(|s| s.1 > j)
            .map(|s| s.0)
            .fold(f64::INFINITY, f64::min);
        let isolated = |samples: &[(f64, usize)], lo: f64, hi: f64| {
            let cl = samples.iter().find(|s| s.0 == lo).map(|s| s.1);
            let ch = samples.iter().find(|s| s.0 == hi).map(|s| s.1);
            cl == Some(j) && ch == Some(j + 1)
        };
        while !(isolated(&samples, lo, hi) && hi - lo <= 1e-3 * hi) && hi - lo > 1e-15 * hi {
            let mid = if lo > 0.0 { (lo * hi).sqrt() } else { hi / 8.0 };
            let mid = if mid <= lo || mid >= hi {
                0.5 * (lo + hi)
            } else {
                mid
            };
            let c = count_below(k, m, mid)?;
            samples.push((mid, c));
            if c <= j {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let mode = inverse_iteration(k, m, 0.5 * (lo + hi))?;
        let lambda = if mode.lambda >= lo && mode.lambda <= hi {
            mode.lambda
        } else {
            // inverse iteration wandered: finish by bisection
            while hi - lo > 1e-15 * hi {
                let mid = 0.5 * (lo + hi);
                if count_below(k, m, mid)? <= j {
                    lo = mid
                } else {
                    hi = mid
                }
            }
            0.5 * (lo + hi)
        };
        modes.push(Mode {
            lambda,
            shape: mode.shape,
        });
    }
    Ok(modes)
}

/// Shifted inverse iteration x ← (K − σM)⁻¹ M x, then λ = xᵀKx / xᵀMx.
fn inverse_iteration<const W: usize>(k: &SymBandW<W>, m: &SymBandW<W>, sigma: f64) -> Result<Mode> {
    let n = k.order();
    let f = shifted(k, m, sigma)?;
    let mut x: Vec<f64> = (0..n)
        .map(|i| 1.0 + 0.1 * ((i as f64) * 0.37).sin())
        .collect();
    let mut lambda = sigma;
    for it in 0..30 {
        let mut y = vec![0.0; n];
        m.mul_acc(&x, &mut y);
        f.solve_in_place(&mut y);
        let my = {
            let mut t = vec![0.0; n];
            m.mul_acc(&y, &mut t);
            t
        };
        let ymy: f64 = y.iter().zip(&my).map(|(a, b)| a * b).sum();
        let norm = ymy.sqrt();
        y.iter_mut().for_each(|v| *v /= norm);
        let new_lambda = k.bilinear(&y, &y);
        x = y;
        let done = it >= 2 && (new_lambda - lambda).abs() <= 1e-15 * new_lambda.abs();
        lambda = new_lambda;
        if done {
            break;
        }
    }
    Ok(Mode { lambda, shape: x })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::band::SymBand;

    #[test]
    fn matches_dense_generalized_eigenvalues() {
        let n = 40;
        let mut k = SymBand::zeros(n);
        let mut m = SymBand::zeros(n);
        for i in 0..n {
            k.add(i, i, 2.0 + 0.01 * i as f64);
            m.add(i, i, 1.0 + 0.3 * ((i as f64).sin()).abs());
            if i > 0 {
                k.add(i, i - 1, -1.0);
                m.add(i, i - 1, 0.1);
            }
            if i > 3 {
                k.add(i, i - 4, 0.05);
            }
        }
        let got = lowest_eigenvalues(&k, &m, 6).unwrap();
        // dense reference: L⁻¹ K L⁻ᵀ with M = L Lᵀ
        let l = m.to_dense().cholesky().unwrap().l();
        let li = l.clone().try_inverse().unwrap();
        let a = &li * k.to_dense() * li.transpose();
        let mut ev: Vec<f64> = a.symmetric_eigenvalues().iter().copied().collect();
        ev.sort_by(|a, b| a.partial_cmp(b).unwrap());
        for j in 0..6 {
            assert!(
                (got[j] - ev[j]).abs() < 1e-12 * ev[j],
                "λ{j}: {} vs {}",
                got[j],
                ev[j]
            );
        }
    }
}
