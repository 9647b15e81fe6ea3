//! Symmetric banded matrices (half-bandwidth `BW` = 4) and their LDLᵀ factorisation.
//!
//! Storage is by diagonals, `diag[k][i] = A[i][i−k]`, so mat-vecs run one diagonal at a time
//! over contiguous slices. The factorisation keeps L by rows (forward sweep) and by columns
//! (back sweep) and 1/d, and the sweeps carry the last solved values in registers
//! (see PERFORMANCE-NOTES: the sweeps are a chain of dependent rows).

/// Half-bandwidth: 3 for a plain Hermite beam, 4 with the hinge's extra rotation.
pub const BW: usize = 4;

/// a·b + c, fused where the target has FMA (without it `mul_add` is a slow library call).
#[inline(always)]
pub fn fma(a: f64, b: f64, c: f64) -> f64 {
    #[cfg(target_feature = "fma")]
    {
        a.mul_add(b, c)
    }
    #[cfg(not(target_feature = "fma"))]
    {
        a * b + c
    }
}

/// Symmetric band matrix of order n, half-bandwidth `BW`.
#[derive(Debug, Clone, PartialEq)]
pub struct SymBand {
    n: usize,
    diag: [Vec<f64>; BW + 1],
}

impl SymBand {
    pub fn zeros(n: usize) -> Self {
        SymBand {
            n,
            diag: std::array::from_fn(|_| vec![0.0; n]),
        }
    }

    pub fn order(&self) -> usize {
        self.n
    }

    /// A[i][j] (zero outside the band).
    pub fn get(&self, i: usize, j: usize) -> f64 {
        let (i, j) = if i >= j { (i, j) } else { (j, i) };
        let k = i - j;
        if k > BW {
            0.0
        } else {
            self.diag[k][i]
        }
    }

    /// A[i][j] += v (and A[j][i], by symmetry).
    pub fn add(&mut self, i: usize, j: usize, v: f64) {
        let (i, j) = if i >= j { (i, j) } else { (j, i) };
        let k = i - j;
        assert!(k <= BW, "entry ({i},{j}) is outside the band");
        self.diag[k][i] += v;
    }

    /// α·A + β·B.
    pub fn lin_comb(alpha: f64, a: &SymBand, beta: f64, b: &SymBand) -> SymBand {
        assert_eq!(a.n, b.n);
        SymBand {
            n: a.n,
            diag: std::array::from_fn(|k| {
                a.diag[k]
                    .iter()
                    .zip(&b.diag[k])
                    .map(|(x, y)| alpha * x + beta * y)
                    .collect()
            }),
        }
    }

    /// The trailing block A[off.., off..] (drops constrained leading DOFs).
    pub fn trailing(&self, off: usize) -> SymBand {
        SymBand {
            n: self.n - off,
            diag: std::array::from_fn(|k| {
                let mut d: Vec<f64> = self.diag[k][off..].to_vec();
                // the first k entries of diagonal k couple to the removed rows
                d.iter_mut().take(k).for_each(|v| *v = 0.0);
                d
            }),
        }
    }

    /// y += A·x.
    pub fn mul_acc(&self, x: &[f64], y: &mut [f64]) {
        let n = self.n;
        assert!(x.len() == n && y.len() == n);
        for ((yi, a), xi) in y.iter_mut().zip(&self.diag[0]).zip(x) {
            *yi = fma(*a, *xi, *yi);
        }
        for k in 1..=BW.min(n.saturating_sub(1)) {
            let d = &self.diag[k][k..];
            for ((yi, a), xi) in y[k..].iter_mut().zip(d).zip(&x[..n - k]) {
                *yi = fma(*a, *xi, *yi);
            }
            for ((yi, a), xi) in y[..n - k].iter_mut().zip(d).zip(&x[k..]) {
                *yi = fma(*a, *xi, *yi);
            }
        }
    }

    /// y += A·x + B·z in one pass per diagonal (the Newmark right-hand side).
    pub fn mul2_acc(a: &SymBand, x: &[f64], b: &SymBand, z: &[f64], y: &mut [f64]) {
        let n = a.n;
        assert!(b.n == n && x.len() == n && z.len() == n && y.len() == n);
        for (((yi, (ai, bi)), xi), zi) in y
            .iter_mut()
            .zip(a.diag[0].iter().zip(&b.diag[0]))
            .zip(x)
            .zip(z)
        {
            *yi = fma(*ai, *xi, fma(*bi, *zi, *yi));
        }
        for k in 1..=BW.min(n.saturating_sub(1)) {
            let da = &a.diag[k][k..];
            let db = &b.diag[k][k..];
            for (((yi, (ai, bi)), xi), zi) in y[k..]
                .iter_mut()
                .zip(da.iter().zip(db))
                .zip(&x[..n - k])
                .zip(&z[..n - k])
            {
                *yi = fma(*ai, *xi, fma(*bi, *zi, *yi));
            }
            for (((yi, (ai, bi)), xi), zi) in y[..n - k]
                .iter_mut()
                .zip(da.iter().zip(db))
                .zip(&x[k..])
                .zip(&z[k..])
            {
                *yi = fma(*ai, *xi, fma(*bi, *zi, *yi));
            }
        }
    }

    /// xᵀ·A·y.
    pub fn bilinear(&self, x: &[f64], y: &[f64]) -> f64 {
        let mut ay = vec![0.0; self.n];
        self.mul_acc(y, &mut ay);
        x.iter().zip(&ay).map(|(a, b)| a * b).sum()
    }

    /// Dense copy (for tests and small eigenproblems).
    pub fn to_dense(&self) -> nalgebra::DMatrix<f64> {
        nalgebra::DMatrix::from_fn(self.n, self.n, |i, j| self.get(i, j))
    }
}

/// The zero pivot that made a factorisation impossible.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SingularPivot {
    pub row: usize,
}

/// A = L·D·Lᵀ of a symmetric band matrix (no pivoting).
#[derive(Debug, Clone)]
pub struct BandLdlt {
    n: usize,
    /// `l_row[i][k-1] = L[i][i−k]`, zero where i−k < 0.
    l_row: Vec<[f64; BW]>,
    /// `l_col[i][k-1] = L[i+k][i]`, zero where i+k ≥ n.
    l_col: Vec<[f64; BW]>,
    d_inv: Vec<f64>,
    negative_pivots: usize,
}

impl BandLdlt {
    /// Factorises A. For a definite A every pivot is positive; for A − σB the count of
    /// negative pivots is the number of eigenvalues below σ (Sylvester's law of inertia).
    pub fn factor(a: &SymBand) -> Result<Self, SingularPivot> {
        let n = a.n;
        let mut l_row = vec![[0.0; BW]; n];
        let mut d = vec![0.0; n];
        for i in 0..n {
            let j0 = i.saturating_sub(BW);
            for j in j0..i {
                // L[i][j] = (A[i][j] − Σ_{m<j} L[i][m] d[m] L[j][m]) / d[j]
                let mut s = a.diag[i - j][i];
                for m in j0.max(j.saturating_sub(BW))..j {
                    s -= l_row[i][i - m - 1] * d[m] * l_row[j][j - m - 1];
                }
                l_row[i][i - j - 1] = s / d[j];
            }
            let mut s = a.diag[0][i];
            for m in j0..i {
                let l = l_row[i][i - m - 1];
                s -= l * l * d[m];
            }
            if s == 0.0 || !s.is_finite() {
                return Err(SingularPivot { row: i });
            }
            d[i] = s;
        }
        let mut l_col = vec![[0.0; BW]; n];
        for i in 0..n {
            for k in 1..=BW {
                if i + k < n {
                    l_col[i][k - 1] = l_row[i + k][k - 1];
                }
            }
        }
        let negative_pivots = d.iter().filter(|x| **x < 0.0).count();
        Ok(BandLdlt {
            n,
            l_row,
            l_col,
            d_inv: d.iter().map(|x| 1.0 / x).collect(),
            negative_pivots,
        })
    }

    pub fn order(&self) -> usize {
        self.n
    }

    /// Number of negative pivots of D.
    pub fn negative_pivots(&self) -> usize {
        self.negative_pivots
    }

    /// Solves A·x = b in place.
    #[inline]
    pub fn solve_in_place(&self, b: &mut [f64]) {
        assert_eq!(b.len(), self.n);
        // forward: y_i = b_i − Σ_k L[i][i−k] y_{i−k}; farthest term first, y_{i−1} last
        let (mut y1, mut y2, mut y3, mut y4) = (0.0, 0.0, 0.0, 0.0);
        for (bi, l) in b.iter_mut().zip(&self.l_row) {
            let t = fma(-l[3], y4, fma(-l[2], y3, fma(-l[1], y2, *bi)));
            let yi = fma(-l[0], y1, t);
            *bi = yi;
            y4 = y3;
            y3 = y2;
            y2 = y1;
            y1 = yi;
        }
        // backward: x_i = y_i/d_i − Σ_k L[i+k][i] x_{i+k}
        let (mut x1, mut x2, mut x3, mut x4) = (0.0, 0.0, 0.0, 0.0);
        for ((bi, l), di) in b.iter_mut().zip(&self.l_col).zip(&self.d_inv).rev() {
            let t = fma(-l[3], x4, fma(-l[2], x3, fma(-l[1], x2, *bi * di)));
            let xi = fma(-l[0], x1, t);
            *bi = xi;
            x4 = x3;
            x3 = x2;
            x2 = x1;
            x1 = xi;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn random_spd(n: usize, seed: u64) -> SymBand {
        let mut s = seed;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64) / ((1u64 << 53) as f64) - 0.5
        };
        let mut a = SymBand::zeros(n);
        for i in 0..n {
            for k in 1..=BW.min(i) {
                a.add(i, i - k, rnd());
            }
            a.add(i, i, 3.0 * BW as f64);
        }
        a
    }

    #[test]
    fn ldlt_solves_against_dense() {
        for n in [1, 2, 5, 9, 40] {
            let a = random_spd(n, n as u64);
            let f = BandLdlt::factor(&a).unwrap();
            let x_true: Vec<f64> = (0..n).map(|i| (i as f64 * 0.7).sin() + 0.1).collect();
            let mut b = vec![0.0; n];
            a.mul_acc(&x_true, &mut b);
            f.solve_in_place(&mut b);
            let err = b
                .iter()
                .zip(&x_true)
                .map(|(u, v)| (u - v).abs())
                .fold(0.0, f64::max);
            assert!(err < 1e-12, "n = {n}: error {err}");
            assert_eq!(f.negative_pivots(), 0);
        }
    }

    #[test]
    fn mul2_matches_two_products() {
        let n = 23;
        let a = random_spd(n, 1);
        let b = random_spd(n, 2);
        let x: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let z: Vec<f64> = (0..n).map(|i| (i as f64).cos()).collect();
        let mut y1 = vec![1.0; n];
        SymBand::mul2_acc(&a, &x, &b, &z, &mut y1);
        let dense = a.to_dense() * nalgebra::DVector::from_vec(x)
            + b.to_dense() * nalgebra::DVector::from_vec(z);
        for i in 0..n {
            assert!((y1[i] - 1.0 - dense[i]).abs() < 1e-10);
        }
    }

    #[test]
    fn inertia_counts_eigenvalues_below_shift() {
        let n = 30;
        let a = random_spd(n, 7);
        let eig = a.to_dense().symmetric_eigenvalues();
        for sigma in [5.0, 10.0, 11.7, 12.3, 14.0, 20.0] {
            let mut shifted = a.clone();
            for i in 0..n {
                shifted.add(i, i, -sigma);
            }
            let below = eig.iter().filter(|l| **l < sigma).count();
            assert_eq!(
                BandLdlt::factor(&shifted).unwrap().negative_pivots(),
                below,
                "σ = {sigma}"
            );
        }
    }
}
