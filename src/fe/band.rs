//! Banded matrices of half-bandwidth `W`: symmetric ones with their LDLᵀ factorisation, and
//! general ones with their LU factorisation
//! (`W` = 4 for the Hermite wing, 5 for the co-rotational wing).
//!
//! Storage is by diagonals, `diag[k][i] = A[i][i−k]`, so mat-vecs run one diagonal at a time
//! over contiguous slices. The factorisation keeps L by rows (forward sweep) and by columns
//! (back sweep) and 1/d, and the sweeps carry the last solved values in registers
//! (docs §11: the sweeps are a chain of dependent rows).

/// Half-bandwidth of the Hermite wing: 3 for a plain beam, 4 with the hinge's extra rotation.
pub const BW: usize = 4;

/// The Hermite wing's band matrix and factorisation.
pub type SymBand = SymBandW<BW>;
pub type BandLdlt = BandLdltW<BW>;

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

/// Symmetric band matrix of order n, half-bandwidth `W`: `diag[k][i] = A[i][i−k]`, k = 0..=W.
#[derive(Debug, Clone, PartialEq)]
pub struct SymBandW<const W: usize> {
    n: usize,
    diag: Vec<Vec<f64>>,
}

impl<const W: usize> SymBandW<W> {
    pub fn zeros(n: usize) -> Self {
        SymBandW {
            n,
            diag: (0..=W).map(|_| vec![0.0; n]).collect(),
        }
    }

    /// Sets every entry to zero (keeps the storage).
    pub fn clear(&mut self) {
        self.diag.iter_mut().for_each(|d| d.fill(0.0));
    }

    /// Diagonal k (entries A[i][i−k] at index i).
    #[inline]
    pub fn diagonal_mut(&mut self, k: usize) -> &mut [f64] {
        &mut self.diag[k]
    }

    pub fn order(&self) -> usize {
        self.n
    }

    /// A[i][j] (zero outside the band).
    pub fn get(&self, i: usize, j: usize) -> f64 {
        let (i, j) = if i >= j { (i, j) } else { (j, i) };
        let k = i - j;
        if k > W {
            0.0
        } else {
            self.diag[k][i]
        }
    }

    /// A[i][j] += v (and A[j][i], by symmetry).
    pub fn add(&mut self, i: usize, j: usize, v: f64) {
        let (i, j) = if i >= j { (i, j) } else { (j, i) };
        let k = i - j;
        assert!(k <= W, "entry ({i},{j}) is outside the band");
        self.diag[k][i] += v;
    }

    /// A[i][j] += v for a pair known to lie in the band, either order (the element scatter).
    #[inline(always)]
    pub fn add_ordered(&mut self, i: usize, j: usize, v: f64) {
        let (i, j) = if i >= j { (i, j) } else { (j, i) };
        debug_assert!(i - j <= W, "entry ({i},{j}) is outside the band");
        self.diag[i - j][i] += v;
    }

    /// α·A + β·B.
    pub fn lin_comb(alpha: f64, a: &Self, beta: f64, b: &Self) -> Self {
        assert_eq!(a.n, b.n);
        SymBandW {
            n: a.n,
            diag: (0..=W)
                .map(|k| {
                    a.diag[k]
                        .iter()
                        .zip(&b.diag[k])
                        .map(|(x, y)| alpha * x + beta * y)
                        .collect()
                })
                .collect(),
        }
    }

    /// The trailing block A[off.., off..] (drops constrained leading DOFs).
    pub fn trailing(&self, off: usize) -> Self {
        SymBandW {
            n: self.n - off,
            diag: (0..=W)
                .map(|k| {
                    let mut d: Vec<f64> = self.diag[k][off..].to_vec();
                    // the first k entries of diagonal k couple to the removed rows
                    d.iter_mut().take(k).for_each(|v| *v = 0.0);
                    d
                })
                .collect(),
        }
    }

    /// y += A·x.
    pub fn mul_acc(&self, x: &[f64], y: &mut [f64]) {
        let n = self.n;
        assert!(x.len() == n && y.len() == n);
        for ((yi, a), xi) in y.iter_mut().zip(&self.diag[0]).zip(x) {
            *yi = fma(*a, *xi, *yi);
        }
        for k in 1..=W.min(n.saturating_sub(1)) {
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
    pub fn mul2_acc(a: &Self, x: &[f64], b: &Self, z: &[f64], y: &mut [f64]) {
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
        for k in 1..=W.min(n.saturating_sub(1)) {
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

/// Forward sweep of a unit lower band factor stored by rows (`l_row[i][k-1] = L[i][i−k]`):
/// y_i = b_i − Σ_k L[i][i−k] y_{i−k}, in place; farthest term first, y_{i−1} last; the last W
/// solved values ride in `y` (registers once W is a constant). Shared by LDLᵀ and LU.
#[inline(always)]
fn forward_unit_lower<const W: usize>(l_row: &[[f64; W]], b: &mut [f64]) {
    let mut y = [0.0; W];
    for (bi, l) in b.iter_mut().zip(l_row) {
        let mut t = *bi;
        for k in (1..W).rev() {
            t = fma(-l[k], y[k], t);
        }
        let yi = fma(-l[0], y[0], t);
        *bi = yi;
        for k in (1..W).rev() {
            y[k] = y[k - 1];
        }
        y[0] = yi;
    }
}

/// The zero pivot that made a factorisation impossible.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SingularPivot {
    pub row: usize,
}

/// A = L·D·Lᵀ of a symmetric band matrix (no pivoting).
#[derive(Debug, Clone)]
pub struct BandLdltW<const W: usize> {
    n: usize,
    /// `l_row[i][k-1] = L[i][i−k]`, zero where i−k < 0.
    l_row: Vec<[f64; W]>,
    /// `l_col[i][k-1] = L[i+k][i]`, zero where i+k ≥ n.
    l_col: Vec<[f64; W]>,
    d_inv: Vec<f64>,
    negative_pivots: usize,
}

impl<const W: usize> BandLdltW<W> {
    /// Factorises A. For a definite A every pivot is positive; for A − σB the count of
    /// negative pivots is the number of eigenvalues below σ (Sylvester's law of inertia).
    pub fn factor(a: &SymBandW<W>) -> Result<Self, SingularPivot> {
        let mut f = Self::empty();
        f.refactor(a, 0)?;
        Ok(f)
    }

    /// Storage for a later [`refactor`](Self::refactor).
    pub fn empty() -> Self {
        BandLdltW {
            n: 0,
            l_row: vec![],
            l_col: vec![],
            d_inv: vec![],
            negative_pivots: 0,
        }
    }

    /// Factorises the trailing block A[off.., off..] into this storage (no allocation once the
    /// order is unchanged).
    pub fn refactor(&mut self, a: &SymBandW<W>, off: usize) -> Result<(), SingularPivot> {
        let n = a.n - off;
        self.n = n;
        self.l_row.clear();
        self.l_row.resize(n, [0.0; W]);
        self.l_col.clear();
        self.l_col.resize(n, [0.0; W]);
        self.d_inv.clear();
        self.d_inv.resize(n, 0.0);
        let (l_row, d) = (&mut self.l_row, &mut self.d_inv);
        // d holds the pivots until the end
        for i in 0..n {
            let j0 = i.saturating_sub(W);
            // u_j = L[i][j]·d[j] = A[i][j] − Σ_{m<j} u_m L[j][m], then L[i][j] = u_j / d[j]:
            // the sums run on u, so no division sits in their dependency chain
            let mut u = [0.0; W];
            for j in j0..i {
                let mut s = a.diag[i - j][i + off];
                for m in j0..j {
                    s -= u[i - m - 1] * l_row[j][j - m - 1];
                }
                u[i - j - 1] = s;
                l_row[i][i - j - 1] = s / d[j];
            }
            let mut s = a.diag[0][i + off];
            for m in j0..i {
                s -= u[i - m - 1] * l_row[i][i - m - 1];
            }
            if s == 0.0 || !s.is_finite() {
                return Err(SingularPivot { row: i });
            }
            d[i] = s;
        }
        for i in 0..n {
            for k in 1..=W {
                if i + k < n {
                    self.l_col[i][k - 1] = self.l_row[i + k][k - 1];
                }
            }
        }
        self.negative_pivots = self.d_inv.iter().filter(|x| **x < 0.0).count();
        self.d_inv.iter_mut().for_each(|x| *x = 1.0 / *x);
        Ok(())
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
        forward_unit_lower(&self.l_row, b);
        // backward: x_i = y_i/d_i − Σ_k L[i+k][i] x_{i+k}
        let mut x = [0.0; W];
        for ((bi, l), di) in b.iter_mut().zip(&self.l_col).zip(&self.d_inv).rev() {
            let mut t = *bi * di;
            for k in (1..W).rev() {
                t = fma(-l[k], x[k], t);
            }
            let xi = fma(-l[0], x[0], t);
            *bi = xi;
            for k in (1..W).rev() {
                x[k] = x[k - 1];
            }
            x[0] = xi;
        }
    }
}

/// General (non-symmetric) band matrix of order n, `W` diagonals below and above, stored by
/// rows: `rows[i·(2W+1) + W + j − i] = A[i][j]`. The co-rotational wing's consistent Newton
/// Jacobian (inertia and damping turn with the element frames, so it is not symmetric).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BandW<const W: usize> {
    n: usize,
    rows: Vec<f64>,
}

impl<const W: usize> BandW<W> {
    const STRIDE: usize = 2 * W + 1;

    pub fn zeros(n: usize) -> Self {
        BandW {
            n,
            rows: vec![0.0; n * Self::STRIDE],
        }
    }

    pub fn order(&self) -> usize {
        self.n
    }

    /// Sets every entry to zero (keeps the storage).
    pub fn clear(&mut self) {
        self.rows.fill(0.0);
    }

    /// A[i][j] (zero outside the band).
    pub fn get(&self, i: usize, j: usize) -> f64 {
        if i.abs_diff(j) > W || i >= self.n || j >= self.n {
            0.0
        } else {
            self.rows[i * Self::STRIDE + W + j - i]
        }
    }

    /// A[i][j] += v for an entry in the band.
    #[inline(always)]
    pub fn add(&mut self, i: usize, j: usize, v: f64) {
        debug_assert!(i.abs_diff(j) <= W, "entry ({i},{j}) is outside the band");
        self.rows[i * Self::STRIDE + W + j - i] += v;
    }

    /// A[d[p]][d[r]] += row[p][r] for an element's dense block on DOFs `d`: one range check for
    /// the block, then plain indexing (the element scatter of the Newton Jacobian).
    #[inline(always)]
    pub fn add_block<const N: usize>(&mut self, d: &[usize; N], block: &[[f64; N]; N]) {
        let (lo, hi) = d
            .iter()
            .fold((usize::MAX, 0), |(lo, hi), &x| (lo.min(x), hi.max(x)));
        assert!(
            hi < self.n && hi - lo <= W,
            "block {d:?} is outside the band"
        );
        // entry (i, j) sits at i·(2W+1) + W + j − i = i·2W + W + j; relative to lo·(2W+1):
        // (i − lo)·2W + W + (j − lo)
        let base = &mut self.rows[lo * (2 * W + 1)..hi * 2 * W + W + hi + 1];
        for (p, row) in block.iter().enumerate() {
            let off = (d[p] - lo) * 2 * W + W;
            for (r, v) in row.iter().enumerate() {
                base[off + d[r] - lo] += v;
            }
        }
    }

    /// A[i][j] += v and A[j][i] += v (once on the diagonal): a symmetric contribution.
    #[inline(always)]
    pub fn add_sym(&mut self, i: usize, j: usize, v: f64) {
        self.add(i, j, v);
        if i != j {
            self.add(j, i, v);
        }
    }

    /// The symmetric part ½(A + Aᵀ).
    pub fn symmetric_part(&self) -> SymBandW<W> {
        let mut s = SymBandW::zeros(self.n);
        for i in 0..self.n {
            for j in i.saturating_sub(W)..=i {
                s.diag[i - j][i] = 0.5 * (self.get(i, j) + self.get(j, i));
            }
        }
        s
    }

    /// y += A·x.
    pub fn mul_acc(&self, x: &[f64], y: &mut [f64]) {
        assert!(x.len() == self.n && y.len() == self.n);
        for (i, yi) in y.iter_mut().enumerate() {
            let j0 = i.saturating_sub(W);
            let j1 = (i + W).min(self.n - 1);
            let row = &self.rows[i * Self::STRIDE + W - (i - j0)..];
            for (a, xj) in row.iter().zip(&x[j0..=j1]) {
                *yi = fma(*a, *xj, *yi);
            }
        }
    }

    /// Dense copy (for tests).
    pub fn to_dense(&self) -> nalgebra::DMatrix<f64> {
        nalgebra::DMatrix::from_fn(self.n, self.n, |i, j| self.get(i, j))
    }
}

/// A = L·U of a band matrix (Doolittle, no pivoting: for the wing's Jacobians, which are the
/// mass matrix plus small terms, the pivots stay those of a definite matrix).
#[derive(Debug, Clone)]
pub struct BandLuW<const W: usize> {
    n: usize,
    /// `l_row[i][k-1] = L[i][i−k]` (unit diagonal), zero where i−k < 0.
    l_row: Vec<[f64; W]>,
    /// `u_row[i][k-1] = U[i][i+k]`, zero where i+k ≥ n.
    u_row: Vec<[f64; W]>,
    u_inv: Vec<f64>,
}

impl<const W: usize> Default for BandLuW<W> {
    fn default() -> Self {
        Self::empty()
    }
}

impl<const W: usize> BandLuW<W> {
    pub fn empty() -> Self {
        BandLuW {
            n: 0,
            l_row: vec![],
            u_row: vec![],
            u_inv: vec![],
        }
    }

    pub fn factor(a: &BandW<W>) -> Result<Self, SingularPivot> {
        let mut f = Self::empty();
        f.refactor(a, 0)?;
        Ok(f)
    }

    pub fn order(&self) -> usize {
        self.n
    }

    /// Factorises the trailing block A[off.., off..] into this storage.
    pub fn refactor(&mut self, a: &BandW<W>, off: usize) -> Result<(), SingularPivot> {
        let n = a.n - off;
        self.n = n;
        self.l_row.clear();
        self.l_row.resize(n, [0.0; W]);
        self.u_row.clear();
        self.u_row.resize(n, [0.0; W]);
        self.u_inv.clear();
        self.u_inv.resize(n, 0.0);
        let stride = BandW::<W>::STRIDE;
        for i in 0..n {
            let row = &a.rows[(i + off) * stride..(i + off + 1) * stride];
            if i >= W && i + W < n {
                // interior row: every loop has constant bounds (unrolled); m = i − W + mm
                let prev = &self.u_row[i - W..i];
                let u_inv = &self.u_inv[i - W..i];
                let mut l = [0.0; W];
                for jj in 0..W {
                    let mut s = row[jj];
                    for mm in 0..jj {
                        s -= l[W - 1 - mm] * prev[mm][jj - mm - 1];
                    }
                    l[W - 1 - jj] = s * u_inv[jj];
                }
                let mut s0 = row[W];
                for mm in 0..W {
                    s0 -= l[W - 1 - mm] * prev[mm][W - mm - 1];
                }
                if s0 == 0.0 || !s0.is_finite() {
                    return Err(SingularPivot { row: i });
                }
                let mut u = [0.0; W];
                for kk in 1..=W {
                    let mut s = row[W + kk];
                    for mm in kk..W {
                        s -= l[W - 1 - mm] * prev[mm][kk + W - mm - 1];
                    }
                    u[kk - 1] = s;
                }
                self.l_row[i] = l;
                self.u_row[i] = u;
                self.u_inv[i] = 1.0 / s0;
                continue;
            }
            let j0 = i.saturating_sub(W);
            // L[i][j] = (A[i][j] − Σ_{m<j} L[i][m] U[m][j]) / U[j][j], j = j0..i
            let mut l = [0.0; W];
            for j in j0..i {
                let mut s = row[W + j - i];
                for m in j0..j {
                    s -= l[i - m - 1] * self.u_row[m][j - m - 1];
                }
                l[i - j - 1] = s * self.u_inv[j];
            }
            // U[i][j] = A[i][j] − Σ_{m<i} L[i][m] U[m][j], j = i..i+W
            let mut s0 = row[W];
            for m in j0..i {
                s0 -= l[i - m - 1] * self.u_row[m][i - m - 1];
            }
            if s0 == 0.0 || !s0.is_finite() {
                return Err(SingularPivot { row: i });
            }
            let mut u = [0.0; W];
            for k in 1..=W {
                let j = i + k;
                if j >= n {
                    break;
                }
                let mut s = row[W + k];
                for m in j.saturating_sub(W).max(j0)..i {
                    s -= l[i - m - 1] * self.u_row[m][j - m - 1];
                }
                u[k - 1] = s;
            }
            self.l_row[i] = l;
            self.u_row[i] = u;
            self.u_inv[i] = 1.0 / s0;
        }
        Ok(())
    }

    /// Solves A·x = b in place.
    #[inline]
    pub fn solve_in_place(&self, b: &mut [f64]) {
        assert_eq!(b.len(), self.n);
        forward_unit_lower(&self.l_row, b);
        let mut x = [0.0; W];
        for ((bi, u), ui) in b.iter_mut().zip(&self.u_row).zip(&self.u_inv).rev() {
            let mut t = *bi;
            for k in (1..W).rev() {
                t = fma(-u[k], x[k], t);
            }
            let xi = fma(-u[0], x[0], t) * ui;
            *bi = xi;
            for k in (1..W).rev() {
                x[k] = x[k - 1];
            }
            x[0] = xi;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn random_spd<const W: usize>(n: usize, seed: u64) -> SymBandW<W> {
        let mut s = seed;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64) / ((1u64 << 53) as f64) - 0.5
        };
        let mut a = SymBandW::<W>::zeros(n);
        for i in 0..n {
            for k in 1..=W.min(i) {
                a.add(i, i - k, rnd());
            }
            a.add(i, i, 3.0 * W as f64);
        }
        a
    }

    #[test]
    fn ldlt_solves_against_dense() {
        for n in [1, 2, 5, 9, 40] {
            check_solve(random_spd::<4>(n, n as u64));
            check_solve(random_spd::<5>(n, n as u64));
        }
    }

    fn check_solve<const W: usize>(a: SymBandW<W>) {
        let n = a.order();
        {
            let f = BandLdltW::factor(&a).unwrap();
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
        let a = random_spd::<4>(n, 1);
        let b = random_spd::<4>(n, 2);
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
        let a = random_spd::<4>(n, 7);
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

    #[test]
    fn band_lu_solves_against_dense() {
        for n in [1, 2, 5, 9, 40] {
            let mut seed = 11 + n as u64;
            let mut rnd = || {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((seed >> 11) as f64) / ((1u64 << 53) as f64) - 0.5
            };
            let mut a = BandW::<5>::zeros(n + 2);
            for i in 0..n + 2 {
                for j in i.saturating_sub(5)..=(i + 5).min(n + 1) {
                    a.add(i, j, rnd());
                }
                a.add(i, i, 12.0);
            }
            let f = BandLuW::factor(&a).unwrap();
            let x_true: Vec<f64> = (0..n + 2).map(|i| (i as f64 * 0.7).sin() + 0.1).collect();
            let mut b = vec![0.0; n + 2];
            a.mul_acc(&x_true, &mut b);
            let dense = a.to_dense() * nalgebra::DVector::from_vec(x_true.clone());
            for i in 0..n + 2 {
                assert!((b[i] - dense[i]).abs() < 1e-12);
            }
            f.solve_in_place(&mut b);
            for i in 0..n + 2 {
                assert!((b[i] - x_true[i]).abs() < 1e-12, "n = {n}");
            }
            // the trailing block, as the wing factorises it past the clamp
            let mut f2 = BandLuW::empty();
            f2.refactor(&a, 2).unwrap();
            let t = a.to_dense().view((2, 2), (n, n)).clone_owned();
            let xt: Vec<f64> = (0..n).map(|i| 1.0 + i as f64).collect();
            let mut bt: Vec<f64> = (&t * nalgebra::DVector::from_vec(xt.clone()))
                .iter()
                .copied()
                .collect();
            f2.solve_in_place(&mut bt);
            for i in 0..n {
                assert!((bt[i] - xt[i]).abs() < 1e-11);
            }
        }
    }
}
