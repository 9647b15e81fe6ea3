//! The spatial vein's element: a 3D co-rotational Euler–Bernoulli beam (Crisfield 1990;
//! Battini & Pacoste 2002), the planar co-rotational element of `corot` extended to torsion and
//! bending about both section axes. Nodes carry positions x and section rotations R (root frame
//! to section frame), updated multiplicatively by spatial spins.
//!
//! Per element, current chord d = x_b − x_a, l = |d|:
//!   co-rotated frame  e₁ = d/l,  q = ½(R_a + R_b)·ŷ,  e₃ = e₁ × q/|e₁ × q|,  e₂ = e₃ × e₁,
//!                     R_r = [e₁ e₂ e₃];
//!   local strains     ū = l − l₀,  θ̄_a = log(R_rᵀR_a),  θ̄_b = log(R_rᵀR_b);
//!   local forces      N = EA·ū/l₀,  T = GJ·(θ̄_b1 − θ̄_a1)/l₀,
//!                     [M_a, M_b]_k = EI_k/l₀·[4 2; 2 4]·[θ̄_ak, θ̄_bk]  (k = 2, 3);
//!   spin moments      m̃ = T(θ̄)⁻ᵀ·m̄  (δθ̄ = T⁻¹·R_rᵀ(δw − δw_r), see `rotation`);
//!   global forces     f_b = N e₁ + (S₁η e₃ + S₂ e₃ − S₃ e₂)/l = −f_a,
//!                     m_i = R_r m̃_i + ½S₁·(e₃ × q_i)/(q·e₂),
//! with S = m̃_a + m̃_b, q_i = R_i ŷ and η = (q·e₁)/(q·e₂): the variation of U over δx and
//! the nodal spins, the reference frame's own spin included. In planar motion (rotations about
//! e₃ only) θ̄ reduces to the planar element's θ − β and the forces to its forces.

use super::rotation::{
    add, cross, dexp_inv, dot, log_so3, mat_t_vec, mat_vec, norm, scale, sub, M3, V3,
};
use crate::error::{Error, Result, Station};

/// The section stiffnesses and reference length of one element.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpatialElement {
    pub l0: f64,
    /// EA [N], GJ [N m²], EI about the section's y and z axes [N m²].
    pub ea: f64,
    pub gj: f64,
    pub ei_y: f64,
    pub ei_z: f64,
    /// Mass per length ρA [kg/m] and polar mass moment per length ρJ [kg m] (the torsional
    /// inertia; the sections' bending rotary inertia is left out, as in the planar wing).
    pub rho_a: f64,
    pub rho_j: f64,
}

impl SpatialForces {
    /// (f_a, m_a, f_b, m_b): the element's 12 nodal forces in blocks of 3.
    pub fn blocks(&self) -> [V3; 4] {
        [self.force_a, self.moment_a, self.force_b, self.moment_b]
    }
}

pub use super::formulation::ModeKind;

/// A linear mode of the straight vein.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SpatialMode {
    pub frequency_hz: f64,
    pub kind: ModeKind,
}

/// An element's co-rotated frame and local strains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpatialLocal {
    /// R_r, columns e₁, e₂, e₃.
    pub frame: M3,
    pub l: f64,
    pub u_bar: f64,
    pub theta_a: V3,
    pub theta_b: V3,
}

/// The internal forces of an element: on node a and b, force [N] and moment [N m], global
/// components, conjugate to δx and the spatial spins δw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpatialForces {
    pub force_a: V3,
    pub moment_a: V3,
    pub force_b: V3,
    pub moment_b: V3,
    /// Local forces: N, torsion T, and the bending moments at a and b about e₂ and e₃.
    pub axial: f64,
    pub torsion: f64,
    pub bending_a: [f64; 2],
    pub bending_b: [f64; 2],
}

/// Column j of a matrix.
#[inline]
fn col(m: &M3, j: usize) -> V3 {
    [m[0][j], m[1][j], m[2][j]]
}

/// R_rᵀ·R.
fn relative(frame: &M3, r: &M3) -> M3 {
    let mut out = [[0.0; 3]; 3];
    for (i, row) in out.iter_mut().enumerate() {
        let ei = col(frame, i);
        for (j, v) in row.iter_mut().enumerate() {
            *v = dot(ei, col(r, j));
        }
    }
    out
}

impl SpatialElement {
    /// One of `n` equal elements of a uniform beam, its circular section's G = E/(2(1 + ν)),
    /// J = 2I and ρJ = ρ·2I.
    pub fn of_beam(b: &super::params::BeamSection, n: usize, poisson_ratio: f64) -> Self {
        let i = b.second_moment_m4();
        let rho = b.rho_a() / b.area_m2();
        SpatialElement {
            l0: b.length_m / n as f64,
            ea: b.youngs_modulus_pa * b.area_m2(),
            gj: b.youngs_modulus_pa / (2.0 * (1.0 + poisson_ratio)) * 2.0 * i,
            ei_y: b.ei(),
            ei_z: b.ei(),
            rho_a: b.rho_a(),
            rho_j: rho * 2.0 * i,
        }
    }

    /// The co-rotated frame and the local strains at nodes (x_a, R_a), (x_b, R_b).
    pub fn local(&self, xa: V3, ra: &M3, xb: V3, rb: &M3) -> SpatialLocal {
        let d = sub(xb, xa);
        let l = norm(d);
        let e1 = scale(1.0 / l, d);
        let q = scale(0.5, add(col(ra, 1), col(rb, 1)));
        let n = cross(e1, q);
        let e3 = scale(1.0 / norm(n), n);
        let e2 = cross(e3, e1);
        let frame = [
            [e1[0], e2[0], e3[0]],
            [e1[1], e2[1], e3[1]],
            [e1[2], e2[2], e3[2]],
        ];
        SpatialLocal {
            frame,
            l,
            u_bar: l - self.l0,
            theta_a: log_so3(&relative(&frame, ra)),
            theta_b: log_so3(&relative(&frame, rb)),
        }
    }

    /// The local moments of local rotations (θ̄_a, θ̄_b): T, m̄_a, m̄_b (components in the
    /// co-rotated frame). Linear, so it also maps their increments.
    fn local_moments(&self, a: V3, b: V3) -> (f64, V3, V3) {
        let t = self.gj * (b[0] - a[0]) / self.l0;
        let (ky, kz) = (self.ei_y / self.l0, self.ei_z / self.l0);
        let ma = [
            -t,
            ky * (4.0 * a[1] + 2.0 * b[1]),
            kz * (4.0 * a[2] + 2.0 * b[2]),
        ];
        let mb = [
            t,
            ky * (2.0 * a[1] + 4.0 * b[1]),
            kz * (2.0 * a[2] + 4.0 * b[2]),
        ];
        (t, ma, mb)
    }

    /// Everything the forces and the tangent read at (x_a, R_a), (x_b, R_b).
    fn resolve(&self, xa: V3, ra: &M3, xb: V3, rb: &M3) -> Resolved {
        let loc = self.local(xa, ra, xb, rb);
        let n = self.ea * loc.u_bar / self.l0;
        let (t, ma_bar, mb_bar) = self.local_moments(loc.theta_a, loc.theta_b);
        let (tia, tib) = (dexp_inv(loc.theta_a), dexp_inv(loc.theta_b));
        // m̃ = T⁻ᵀ m̄: the local moments conjugate to the local spins
        let (ma_t, mb_t) = (mat_t_vec(&tia, ma_bar), mat_t_vec(&tib, mb_bar));
        let fr = &loc.frame;
        let e = [col(fr, 0), col(fr, 1), col(fr, 2)];
        let (qa, qb) = (col(ra, 1), col(rb, 1));
        let q = scale(0.5, add(qa, qb));
        Resolved {
            n,
            t,
            ma_bar,
            mb_bar,
            tia,
            tib,
            ma_t,
            mb_t,
            s: add(ma_t, mb_t),
            e,
            qa,
            qb,
            q,
            qe1: dot(q, e[0]),
            nu: dot(q, e[1]),
            loc,
        }
    }

    /// Strain energy U = ½EAū²/l₀ + ½GJ(Δθ̄₁)²/l₀ + Σ_k EI_k/l₀·(2θ̄_ak² + 2θ̄_akθ̄_bk + 2θ̄_bk²).
    pub fn energy(&self, loc: &SpatialLocal) -> f64 {
        let (a, b) = (loc.theta_a, loc.theta_b);
        let bend =
            |k: usize, ei: f64| ei / self.l0 * 2.0 * (a[k] * a[k] + a[k] * b[k] + b[k] * b[k]);
        let dt = b[0] - a[0];
        0.5 * self.ea * loc.u_bar * loc.u_bar / self.l0
            + 0.5 * self.gj * dt * dt / self.l0
            + bend(1, self.ei_y)
            + bend(2, self.ei_z)
    }

    /// The internal forces at nodes (x_a, R_a), (x_b, R_b) (see the module's text).
    pub fn forces(&self, xa: V3, ra: &M3, xb: V3, rb: &M3) -> (SpatialForces, SpatialLocal) {
        let r = self.resolve(xa, ra, xb, rb);
        (r.forces(), r.loc)
    }

    /// The element resolved once at (x_a, R_a), (x_b, R_b): what a residual reads (forces,
    /// B·v and Bᵀ·s from single variations).
    pub fn resolved(&self, xa: V3, ra: &M3, xb: V3, rb: &M3) -> ElementResolved {
        ElementResolved(self.resolve(xa, ra, xb, rb))
    }

    /// The element resolved once with its 12 unit variations: what a Newton evaluation with
    /// its Jacobian reads (see [`ElementResolved::kernel`]).
    pub fn kernel(&self, xa: V3, ra: &M3, xb: V3, rb: &M3) -> ElementKernel {
        self.resolved(xa, ra, xb, rb).kernel()
    }
}

/// One element resolved at its nodes (see [`SpatialElement::resolved`]).
pub struct ElementResolved(Resolved);

/// (δx_a, δw_a, δx_b, δw_b) of 12 nodal values in DOF order.
fn blocks_of(v: &[f64; 12]) -> [V3; 4] {
    std::array::from_fn(|k| [v[3 * k], v[3 * k + 1], v[3 * k + 2]])
}

impl ElementResolved {
    pub fn local(&self) -> &SpatialLocal {
        &self.0.loc
    }

    /// The elastic internal forces f_int = Bᵀ(N, m̄_a, m̄_b).
    pub fn forces(&self) -> SpatialForces {
        self.0.forces()
    }

    /// B·v: the local strain rates (l̇, θ̄̇_a, θ̄̇_b) of nodal velocities and spins v.
    pub fn strain_rates(&self, v: &[f64; 12]) -> [f64; 7] {
        self.0.variation(blocks_of(v)).strains()
    }

    /// Bᵀ·s: the nodal forces of local forces s = (N, m̄_a, m̄_b).
    pub fn forces_of(&self, s: &[f64; 7]) -> SpatialForces {
        self.0.carrying(s).forces()
    }

    /// With the 12 unit variations and B.
    pub fn kernel(self) -> ElementKernel {
        let r = self.0;
        let vars: [Variation; 12] = std::array::from_fn(|c| r.variation(unit_variation(c)));
        let mut b = [[0.0; 12]; 7];
        for (c, v) in vars.iter().enumerate() {
            for (row, e) in b.iter_mut().zip(v.strains()) {
                row[c] = e;
            }
        }
        ElementKernel { r, vars, b }
    }
}

/// The variation of DOF c alone (c = 3·block + axis; blocks δx_a, δw_a, δx_b, δw_b).
fn unit_variation(c: usize) -> [V3; 4] {
    let mut unit = [[0.0; 3]; 4];
    unit[c / 3][c % 3] = 1.0;
    unit
}

/// One element resolved for a Newton evaluation (see [`SpatialElement::kernel`]).
pub struct ElementKernel {
    r: Resolved,
    vars: [Variation; 12],
    /// B: the local strain rates (l̇, θ̄̇_a, θ̄̇_b) per nodal velocity and spin.
    pub b: [[f64; 12]; 7],
}

impl ElementKernel {
    /// ∂(Bᵀ(σ + s))/∂q, σ the elastic local forces: the consistent tangent whose geometric
    /// part also carries the local forces s (the strain-rate damping's), s held fixed.
    pub fn tangent(&self, el: &SpatialElement, s: &[f64; 7]) -> [[f64; 12]; 12] {
        let sigma = self.r.local_forces();
        let total = std::array::from_fn(|k| sigma[k] + s[k]);
        el.tangent_of(&self.r.carrying(&total), &self.vars)
    }

    /// ∂(B(q)·v)/∂q at fixed nodal velocities and spins v: how the strain rates of v change
    /// with the configuration (the strain-rate damping's share of the tangent, B's frame, δq̄,
    /// ω̄ and T⁻¹ varied along each unit variation).
    pub fn strain_rate_derivative(&self, v: &[f64; 12]) -> [[f64; 12]; 7] {
        let r = &self.r;
        let fr = &r.loc.frame;
        let [e1, e2, e3] = r.e;
        let l = r.loc.l;
        let [va, wa, vb, wb] = blocks_of(v);
        let ddx = sub(vb, va);
        let dq_v = scale(0.5, add(cross(wa, r.qa), cross(wb, r.qb)));
        let (e2d, e3d) = (dot(e2, ddx), dot(e3, ddx));
        let num1 = -r.qe1 * e3d / l + dot(dq_v, e3);
        let dwr_v = mat_vec(fr, [num1 / r.nu, -e3d / l, e2d / l]);
        let (ya, yb) = (sub(wa, dwr_v), sub(wb, dwr_v));
        let (ua, ub) = (mat_t_vec(fr, ya), mat_t_vec(fr, yb));
        let d_tinv_a = DexpInvTDerivative::new(scale(-1.0, r.loc.theta_a), ua);
        let d_tinv_b = DexpInvTDerivative::new(scale(-1.0, r.loc.theta_b), ub);
        let mut out = [[0.0; 12]; 7];
        for (c, vc) in self.vars.iter().enumerate() {
            let [_, dwa_c, _, dwb_c] = unit_variation(c);
            let (de1, de2, de3) = (cross(vc.dwr, e1), cross(vc.dwr, e2), cross(vc.dwr, e3));
            let dl = vc.dl;
            let d_dq_v = scale(
                0.5,
                add(cross(wa, cross(dwa_c, r.qa)), cross(wb, cross(dwb_c, r.qb))),
            );
            let dqe1 = dot(vc.dq, e1) + dot(r.q, de1);
            let dnu = dot(vc.dq, e2) + dot(r.q, de2);
            let (de2d, de3d) = (dot(de2, ddx), dot(de3, ddx));
            let dnum1 = -dqe1 * e3d / l - r.qe1 * de3d / l
                + r.qe1 * e3d * dl / (l * l)
                + dot(d_dq_v, e3)
                + dot(dq_v, de3);
            let dw_bar = [
                dnum1 / r.nu - num1 * dnu / (r.nu * r.nu),
                -de3d / l + e3d * dl / (l * l),
                de2d / l - e2d * dl / (l * l),
            ];
            let d_dwr_v = add(cross(vc.dwr, dwr_v), mat_vec(fr, dw_bar));
            // θ̄̇ = T⁻¹·R_rᵀ(w − δw_r(v)); T⁻¹(θ)·u varies as T⁻ᵀ(−θ)·u along −δθ
            let end = |y: V3, d_tinv: &DexpInvTDerivative, tinv: &M3, dtheta: V3| {
                let du = scale(-1.0, mat_t_vec(fr, add(cross(vc.dwr, y), d_dwr_v)));
                add(d_tinv.along(scale(-1.0, dtheta)), mat_vec(tinv, du))
            };
            let da = end(ya, &d_tinv_a, &r.tia, vc.dtha);
            let db = end(yb, &d_tinv_b, &r.tib, vc.dthb);
            out[0][c] = dot(de1, ddx);
            for i in 0..3 {
                out[1 + i][c] = da[i];
                out[4 + i][c] = db[i];
            }
        }
        out
    }
}

/// An element's configuration resolved for its forces and tangent: the local state, N, T and
/// the local moments m̄ and m̃ = T⁻ᵀm̄ with T⁻¹ at both ends, S = m̃_a + m̃_b, the frame
/// e₁, e₂, e₃, the sections' y axes q_a, q_b, their mean q, q·e₁ and ν = q·e₂.
#[derive(Clone, Copy)]
struct Resolved {
    loc: SpatialLocal,
    n: f64,
    t: f64,
    ma_bar: V3,
    mb_bar: V3,
    tia: M3,
    tib: M3,
    ma_t: V3,
    mb_t: V3,
    s: V3,
    e: [V3; 3],
    qa: V3,
    qb: V3,
    q: V3,
    qe1: f64,
    nu: f64,
}

impl Resolved {
    /// Its local forces σ = (N, m̄_a, m̄_b).
    fn local_forces(&self) -> [f64; 7] {
        let (a, b) = (self.ma_bar, self.mb_bar);
        [self.n, a[0], a[1], a[2], b[0], b[1], b[2]]
    }

    /// The same configuration carrying the local forces s = (N, m̄_a, m̄_b) instead.
    fn carrying(&self, s: &[f64; 7]) -> Resolved {
        let (ma_bar, mb_bar) = ([s[1], s[2], s[3]], [s[4], s[5], s[6]]);
        let (ma_t, mb_t) = (mat_t_vec(&self.tia, ma_bar), mat_t_vec(&self.tib, mb_bar));
        Resolved {
            n: s[0],
            ma_bar,
            mb_bar,
            ma_t,
            mb_t,
            s: add(ma_t, mb_t),
            ..*self
        }
    }

    /// The internal forces of the resolved stresses (see the module's text).
    fn forces(&self) -> SpatialForces {
        let fb = add(
            scale(self.n, self.e[0]),
            scale(1.0 / self.loc.l, self.bending_force()),
        );
        let [moment_a, moment_b] = self.moments();
        SpatialForces {
            force_a: scale(-1.0, fb),
            moment_a,
            force_b: fb,
            moment_b,
            axial: self.n,
            torsion: self.t,
            bending_a: [self.ma_bar[1], self.ma_bar[2]],
            bending_b: [self.mb_bar[1], self.mb_bar[2]],
        }
    }

    /// η = (q·e₁)/(q·e₂).
    fn eta(&self) -> f64 {
        self.qe1 / self.nu
    }
    /// (S₁η + S₂)e₃ − S₃e₂: l times f_b's bending part.
    fn bending_force(&self) -> V3 {
        let s = self.s;
        sub(
            scale(s[0] * self.eta() + s[1], self.e[2]),
            scale(s[2], self.e[1]),
        )
    }
    /// ½S₁/(q·e₂), the weight of e₃ × q_i in m_i.
    fn k(&self) -> f64 {
        0.5 * self.s[0] / self.nu
    }
    /// m_i = R_r m̃_i + k·(e₃ × q_i) at a and b.
    fn moments(&self) -> [V3; 2] {
        let fr = &self.loc.frame;
        let k = self.k();
        [
            add(mat_vec(fr, self.ma_t), scale(k, cross(self.e[2], self.qa))),
            add(mat_vec(fr, self.mb_t), scale(k, cross(self.e[2], self.qb))),
        ]
    }
}

/// The first variation of an element's frame and local strains along (δx_a, δw_a, δx_b, δw_b):
/// the mean y axis δq, the frame's spin δw_r, δl and δθ̄ at both ends.
#[derive(Clone, Copy)]
struct Variation {
    dq: V3,
    dwr: V3,
    dl: f64,
    dtha: V3,
    dthb: V3,
}

impl Variation {
    /// The local strains' variation (δl, δθ̄_a, δθ̄_b): a column of B.
    fn strains(&self) -> [f64; 7] {
        let (a, b) = (self.dtha, self.dthb);
        [self.dl, a[0], a[1], a[2], b[0], b[1], b[2]]
    }
}

impl Resolved {
    /// δw_r = R_r·ω̄ with ω̄₁ = (−(q·e₁)(e₃·Δδx)/l + e₃·δq)/(q·e₂), ω̄₂ = −e₃·Δδx/l,
    /// ω̄₃ = e₂·Δδx/l; δl = e₁·Δδx; δθ̄ = T⁻¹R_rᵀ(δw − δw_r).
    fn variation(&self, [dxa, dwa, dxb, dwb]: [V3; 4]) -> Variation {
        let fr = &self.loc.frame;
        let [e1, e2, e3] = self.e;
        let l = self.loc.l;
        let ddx = sub(dxb, dxa);
        let dq = scale(0.5, add(cross(dwa, self.qa), cross(dwb, self.qb)));
        let w_bar = [
            (-self.qe1 * dot(e3, ddx) / l + dot(dq, e3)) / self.nu,
            -dot(e3, ddx) / l,
            dot(e2, ddx) / l,
        ];
        let dwr = mat_vec(fr, w_bar);
        Variation {
            dq,
            dwr,
            dl: dot(e1, ddx),
            dtha: mat_vec(&self.tia, mat_t_vec(fr, sub(dwa, dwr))),
            dthb: mat_vec(&self.tib, mat_t_vec(fr, sub(dwb, dwr))),
        }
    }
}

/// ∂(T(θ)⁻ᵀ·m)/∂θ along δθ, m fixed: T⁻ᵀm = m + ½θ×m + c(|θ|)·θ×(θ×m) with
/// c(t) = (1 − (t/2)cot(t/2))/t² (see `rotation::dexp_inv`).
fn d_dexp_inv_t(theta: V3, m: V3, d_theta: V3) -> V3 {
    DexpInvTDerivative::new(theta, m).along(d_theta)
}

/// [`d_dexp_inv_t`] at fixed θ and m, its coefficients computed once for many δθ.
#[derive(Clone, Copy)]
struct DexpInvTDerivative {
    theta: V3,
    m: V3,
    txm: V3,
    c: f64,
    dc_over_t: f64,
}

impl DexpInvTDerivative {
    fn new(theta: V3, m: V3) -> Self {
        let t2 = dot(theta, theta);
        let (c, dc_over_t) = if t2 < 1e-4 {
            (
                1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0,
                1.0 / 360.0 + t2 / 7560.0 + t2 * t2 / 201600.0,
            )
        } else {
            let t = t2.sqrt();
            let h = 0.5 * t;
            let cot = h.cos() / h.sin();
            let c = (1.0 - h * cot) / t2;
            let dc =
                -(cot - h / (h.sin() * h.sin())) / (2.0 * t2) - 2.0 * (1.0 - h * cot) / (t2 * t);
            (c, dc / t)
        };
        DexpInvTDerivative {
            theta,
            m,
            txm: cross(theta, m),
            c,
            dc_over_t,
        }
    }

    fn along(&self, d_theta: V3) -> V3 {
        let (theta, m) = (self.theta, self.m);
        let dc = self.dc_over_t * dot(theta, d_theta);
        add(
            add(
                scale(0.5, cross(d_theta, m)),
                scale(dc, cross(theta, self.txm)),
            ),
            scale(
                self.c,
                add(cross(d_theta, self.txm), cross(theta, cross(d_theta, m))),
            ),
        )
    }
}

impl SpatialElement {
    /// The consistent tangent: ∂(f_a, m_a, f_b, m_b)/∂(δx_a, δw_a, δx_b, δw_b), rotations
    /// varied by spatial spins (the Jacobian of the Newton update R ← exp(δψ̂)R), by the exact
    /// directional derivative of [`forces`](Self::forces) along each of the 12 unit variations
    /// (the frame's spin δw_r = R_r·ω̄ with ω̄₁ = (−(q·e₁)(e₃·Δδx)/l + e₃·δq)/(q·e₂),
    /// ω̄₂ = −e₃·Δδx/l, ω̄₃ = e₂·Δδx/l; δθ̄ = T⁻¹R_rᵀ(δw − δw_r)). Not symmetric away from
    /// equilibrium.
    pub fn tangent(&self, xa: V3, ra: &M3, xb: V3, rb: &M3) -> [[f64; 12]; 12] {
        self.kernel(xa, ra, xb, rb).tangent(self, &[0.0; 7])
    }

    /// The tangent of a resolved configuration from its 12 unit variations.
    fn tangent_of(&self, r: &Resolved, vars: &[Variation; 12]) -> [[f64; 12]; 12] {
        let (loc, n, s, q, qa, qb) = (&r.loc, r.n, r.s, r.q, r.qa, r.qb);
        let (ma_bar, mb_bar, ma_t, mb_t, tia, tib) =
            (r.ma_bar, r.mb_bar, r.ma_t, r.mb_t, r.tia, r.tib);
        let fr = &loc.frame;
        let [e1, e2, e3] = r.e;
        let (nu, eta, l) = (r.nu, r.eta(), loc.l);
        let (big_ma, big_mb) = (mat_vec(fr, ma_t), mat_vec(fr, mb_t));
        let k = r.k();
        let fb_bend = r.bending_force();
        let d_ma_t = DexpInvTDerivative::new(loc.theta_a, ma_bar);
        let d_mb_t = DexpInvTDerivative::new(loc.theta_b, mb_bar);
        let mut out = [[0.0; 12]; 12];
        for (c, var) in vars.iter().enumerate() {
            let [_, dwa, _, dwb] = unit_variation(c);
            let Variation {
                dq,
                dwr,
                dl,
                dtha,
                dthb,
            } = *var;
            let (de1, de2, de3) = (cross(dwr, e1), cross(dwr, e2), cross(dwr, e3));
            let dn = self.ea * dl / self.l0;
            let (_, dma_bar, dmb_bar) = self.local_moments(dtha, dthb);
            let dma_t = add(mat_t_vec(&tia, dma_bar), d_ma_t.along(dtha));
            let dmb_t = add(mat_t_vec(&tib, dmb_bar), d_mb_t.along(dthb));
            let ds = add(dma_t, dmb_t);
            let dnu = dot(dq, e2) + dot(q, de2);
            let deta = (dot(dq, e1) + dot(q, de1)) / nu - eta * dnu / nu;
            let dfb_bend = sub(
                add(
                    scale(ds[0] * eta + s[0] * deta + ds[1], e3),
                    scale(s[0] * eta + s[1], de3),
                ),
                add(scale(ds[2], e2), scale(s[2], de2)),
            );
            let dfb = add(
                add(scale(dn, e1), scale(n, de1)),
                sub(scale(1.0 / l, dfb_bend), scale(dl / (l * l), fb_bend)),
            );
            let dk = 0.5 * ds[0] / nu - 0.5 * s[0] * dnu / (nu * nu);
            let dm = |big_m: V3, dm_t: V3, qi: V3, dwi: V3| {
                add(
                    add(cross(dwr, big_m), mat_vec(fr, dm_t)),
                    add(
                        scale(dk, cross(e3, qi)),
                        scale(k, add(cross(de3, qi), cross(e3, cross(dwi, qi)))),
                    ),
                )
            };
            let column = [
                scale(-1.0, dfb),
                dm(big_ma, dma_t, qa, dwa),
                dfb,
                dm(big_mb, dmb_t, qb, dwb),
            ];
            for (j, v) in column.iter().enumerate() {
                for i in 0..3 {
                    out[3 * j + i][c] = v[i];
                }
            }
        }
        out
    }

    /// B, the rates of the local strains (l̇, θ̄̇_a, θ̄̇_b) per nodal velocity and spin
    /// (columns δx_a, δw_a, δx_b, δw_b): f_int = Bᵀ(N, m̄_a, m̄_b).
    pub fn strain_rate_matrix(&self, xa: V3, ra: &M3, xb: V3, rb: &M3) -> [[f64; 12]; 7] {
        self.kernel(xa, ra, xb, rb).b
    }

    /// D·ε for local strain increments ε = (δl, δθ̄_a, δθ̄_b): (δN, δm̄_a, δm̄_b).
    pub fn local_stiffness_apply(&self, eps: &[f64; 7]) -> [f64; 7] {
        let (_, ma, mb) = self.local_moments([eps[1], eps[2], eps[3]], [eps[4], eps[5], eps[6]]);
        [
            self.ea * eps[0] / self.l0,
            ma[0],
            ma[1],
            ma[2],
            mb[0],
            mb[1],
            mb[2],
        ]
    }

    /// The same tangent by central differences of the exact forces (rotations perturbed by
    /// spins): the check of [`tangent`](Self::tangent).
    pub fn tangent_by_differences(&self, xa: V3, ra: &M3, xb: V3, rb: &M3) -> [[f64; 12]; 12] {
        let mut k = [[0.0; 12]; 12];
        let forces = |xa: V3, ra: &M3, xb: V3, rb: &M3| {
            let (f, _) = self.forces(xa, ra, xb, rb);
            let mut v = [0.0; 12];
            for (j, w) in f.blocks().iter().enumerate() {
                v[3 * j..3 * j + 3].copy_from_slice(w);
            }
            v
        };
        for c in 0..12usize {
            let h = if (c / 3).is_multiple_of(2) {
                1e-6 * self.l0
            } else {
                1e-6
            };
            let mut d = [0.0; 3];
            d[c % 3] = h;
            let at = |sign: f64| {
                let dv = scale(sign, d);
                match c / 3 {
                    0 => forces(add(xa, dv), ra, xb, rb),
                    1 => forces(xa, &super::rotation::spun(dv, ra), xb, rb),
                    2 => forces(xa, ra, add(xb, dv), rb),
                    _ => forces(xa, ra, xb, &super::rotation::spun(dv, rb)),
                }
            };
            let (p, m) = (at(1.0), at(-1.0));
            for (r, row) in k.iter_mut().enumerate() {
                row[c] = (p[r] - m[r]) / (2.0 * h);
            }
        }
        k
    }
}

/// The costal break of the spatial vein: a revolute joint at node `node` between the proximal
/// section (R⁻) and the distal one (R⁺), which share the node's position. With φ = log(R⁻ᵀR⁺)
/// (components in the proximal section's frame), the fold is about the unit axis a fixed in that
/// frame (default z, the chord at zero pitch): hinge angle θ = −a·φ (θ⁻ − θ⁺ of the planar
/// wing), energy ½k_fold·(a·φ)² + ½k_other·(|φ|² − (a·φ)²).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpatialHinge {
    pub node: usize,
    pub k_fold: f64,
    pub k_other: f64,
    /// The fold axis a (unit, proximal section frame).
    pub fold_axis: V3,
}

impl SpatialHinge {
    /// The moment on the distal section (the proximal one takes its opposite) and the
    /// rotation vector φ.
    pub fn moment(&self, r_minus: &M3, r_plus: &M3) -> (V3, V3) {
        let phi = log_so3(&relative_rotation(r_minus, r_plus));
        let g = self.stiffness_times(phi);
        (mat_vec(r_minus, mat_t_vec(&dexp_inv(phi), g)), phi)
    }

    /// K·v with K = k_fold·a aᵀ + k_other·(I − a aᵀ), summed by parts (k_other ≫ k_fold would
    /// cancel in k_other·v + (k_fold − k_other)(a·v)a).
    pub fn stiffness_times(&self, v: V3) -> V3 {
        let a = self.fold_axis;
        let f = dot(a, v);
        add(
            scale(self.k_fold * f, a),
            scale(self.k_other, sub(v, scale(f, a))),
        )
    }

    /// The fold part a·φ of a relative rotation and the rest's squared size |φ − (a·φ)a|².
    pub fn split(&self, phi: V3) -> (f64, f64) {
        let f = dot(self.fold_axis, phi);
        let rest = sub(phi, scale(f, self.fold_axis));
        (f, dot(rest, rest))
    }

    /// ∂(m⁻, m⁺)/∂(δw⁻, δw⁺), rotations varied by spatial spins.
    pub fn tangent(&self, r_minus: &M3, r_plus: &M3) -> [[f64; 6]; 6] {
        let (m_plus, phi) = self.moment(r_minus, r_plus);
        let ti = dexp_inv(phi);
        let g = self.stiffness_times(phi);
        let mut out = [[0.0; 6]; 6];
        for c in 0..6 {
            let mut unit = [[0.0; 3]; 2];
            unit[c / 3][c % 3] = 1.0;
            let [dw_minus, dw_plus] = unit;
            let d_phi = mat_vec(&ti, mat_t_vec(r_minus, sub(dw_plus, dw_minus)));
            let dg = self.stiffness_times(d_phi);
            let d_local = add(mat_t_vec(&ti, dg), d_dexp_inv_t(phi, g, d_phi));
            let dm_plus = add(cross(dw_minus, m_plus), mat_vec(r_minus, d_local));
            for i in 0..3 {
                out[i][c] = -dm_plus[i];
                out[3 + i][c] = dm_plus[i];
            }
        }
        out
    }
}

/// R⁻ᵀ·R⁺.
fn relative_rotation(r_minus: &M3, r_plus: &M3) -> M3 {
    super::rotation::mat_mul(&super::rotation::transpose(r_minus), r_plus)
}

/// A straight spatial vein clamped at the root (node 0 at the origin, sections aligned with the
/// root frame), nodes along x: its elements and, where it has one, its costal break.
#[derive(Debug, Clone, PartialEq)]
pub struct SpatialVein {
    pub elements: Vec<SpatialElement>,
    pub hinge: Option<SpatialHinge>,
}

/// A configuration of the vein: node positions [m] and section rotations (root frame); with a
/// hinge, `r` has one more: the distal section at the hinge node, last.
#[derive(Debug, Clone, PartialEq)]
pub struct SpatialShape {
    pub x: Vec<V3>,
    pub r: Vec<M3>,
}

impl SpatialVein {
    /// `n` equal elements of one section over `length_m`.
    pub fn uniform(length_m: f64, n: usize, section: SpatialElement) -> Self {
        let l0 = length_m / n as f64;
        SpatialVein {
            elements: vec![SpatialElement { l0, ..section }; n],
            hinge: None,
        }
    }

    /// The two-beam wing of `params` in `case`, on its `elements` split as the planar wings
    /// split them, sections circular with G = E/(2(1 + ν)); the costal break (cb, buckle) with
    /// its fold stiffness in hinge state `state` and the two other relative rotations
    /// 1000·k_T stiff.
    pub fn of_wing(
        params: &super::params::WingParams,
        case: super::hinge::WingCase,
        state: super::hinge::HingeState,
        poisson_ratio: f64,
    ) -> Self {
        let (n1, n2) = params.element_split();
        let section = |b, n| SpatialElement::of_beam(b, n, poisson_ratio);
        let mut elements = vec![section(&params.beam1, n1); n1];
        elements.extend(vec![section(&params.beam2, n2); n2]);
        let law = super::hinge::HingeLaw::of(params, case);
        SpatialVein {
            elements,
            hinge: case.has_hinge().then_some(SpatialHinge {
                node: n1,
                k_fold: law.stiffness(state),
                k_other: 1000.0 * law.k_t,
                fold_axis: params.hinge.fold_axis,
            }),
        }
    }

    pub fn nodes(&self) -> usize {
        self.elements.len() + 1
    }

    /// Free DOFs: 6 per node past the root, and 3 for the hinge's distal section.
    fn free_dofs(&self) -> usize {
        6 * self.elements.len() + if self.hinge.is_some() { 3 } else { 0 }
    }

    /// The free DOF offset of node j's position, of rotation k (None: clamped).
    fn pos_dof(j: usize) -> Option<usize> {
        (j > 0).then(|| 6 * (j - 1))
    }
    fn rot_dof(&self, k: usize) -> Option<usize> {
        if k == self.nodes() {
            Some(6 * self.elements.len())
        } else {
            (k > 0).then(|| 6 * (k - 1) + 3)
        }
    }

    /// Element e's (position, rotation) indices at its ends: the distal section of the hinge
    /// node is rotation `nodes()`.
    pub(crate) fn ends(&self, e: usize) -> [(usize, usize); 2] {
        let ra = match self.hinge {
            Some(h) if h.node == e => self.nodes(),
            _ => e,
        };
        [(e, ra), (e + 1, e + 1)]
    }

    /// The free DOF offsets of element e's four blocks (force a, moment a, force b, moment b).
    fn element_blocks(&self, e: usize) -> [Option<usize>; 4] {
        let [(pa, ra), (pb, rb)] = self.ends(e);
        [
            Self::pos_dof(pa),
            self.rot_dof(ra),
            Self::pos_dof(pb),
            self.rot_dof(rb),
        ]
    }

    /// The consistent mass of element e in the straight vein (node DOFs u_x, u_y, u_z, θ_x,
    /// θ_y, θ_z): linear axial and torsion (ρA, ρJ), Hermite bending in both planes (θ_z the
    /// slope of u_y, −θ_y the slope of u_z).
    pub(crate) fn element_mass(el: &SpatialElement) -> [[f64; 12]; 12] {
        let l = el.l0;
        let mut m = [[0.0; 12]; 12];
        let lin = [[2.0, 1.0], [1.0, 2.0]];
        for (dof, per_length) in [(0, el.rho_a), (3, el.rho_j)] {
            for a in 0..2 {
                for b in 0..2 {
                    m[6 * a + dof][6 * b + dof] += per_length * l / 6.0 * lin[a][b];
                }
            }
        }
        let h = [
            [156.0, 22.0 * l, 54.0, -13.0 * l],
            [22.0 * l, 4.0 * l * l, 13.0 * l, -3.0 * l * l],
            [54.0, 13.0 * l, 156.0, -22.0 * l],
            [-13.0 * l, -3.0 * l * l, -22.0 * l, 4.0 * l * l],
        ];
        // (DOF, sign) of (v_a, slope_a, v_b, slope_b) in each plane
        for plane in [
            [(1, 1.0), (5, 1.0), (7, 1.0), (11, 1.0)],
            [(2, 1.0), (4, -1.0), (8, 1.0), (10, -1.0)],
        ] {
            for (i, (di, si)) in plane.iter().enumerate() {
                for (j, (dj, sj)) in plane.iter().enumerate() {
                    m[*di][*dj] += el.rho_a * l / 420.0 * h[i][j] * si * sj;
                }
            }
        }
        m
    }

    /// Adds a block matrix `k` (rows and columns in blocks of 3 at `blocks`) into `out`.
    fn add_blocks<const N: usize>(
        out: &mut nalgebra::DMatrix<f64>,
        blocks: &[Option<usize>],
        k: &[[f64; N]; N],
    ) {
        for (a, row) in k.iter().enumerate() {
            let Some(ga) = blocks[a / 3] else { continue };
            for (b, v) in row.iter().enumerate() {
                if let Some(gb) = blocks[b / 3] {
                    out[(ga + a % 3, gb + b % 3)] += v;
                }
            }
        }
    }

    /// The internal forces on the free DOFs and, when asked, the consistent tangent.
    fn assemble(
        &self,
        s: &SpatialShape,
        f: &mut nalgebra::DVector<f64>,
        mut k: Option<&mut nalgebra::DMatrix<f64>>,
    ) {
        f.fill(0.0);
        if let Some(k) = k.as_deref_mut() {
            k.fill(0.0);
        }
        for (e, el) in self.elements.iter().enumerate() {
            let [(pa, ra), (pb, rb)] = self.ends(e);
            let blocks = self.element_blocks(e);
            let (fe, _) = el.forces(s.x[pa], &s.r[ra], s.x[pb], &s.r[rb]);
            for (b, v) in fe.blocks().iter().enumerate() {
                if let Some(g) = blocks[b] {
                    for i in 0..3 {
                        f[g + i] += v[i];
                    }
                }
            }
            if let Some(k) = k.as_deref_mut() {
                let ke = el.tangent(s.x[pa], &s.r[ra], s.x[pb], &s.r[rb]);
                Self::add_blocks(k, &blocks, &ke);
            }
        }
        if let Some(h) = self.hinge {
            let (minus, plus) = (&s.r[h.node], &s.r[self.nodes()]);
            let blocks = [self.rot_dof(h.node), self.rot_dof(self.nodes())];
            let (m_plus, _) = h.moment(minus, plus);
            for (b, sign) in [(0, -1.0), (1, 1.0)] {
                if let Some(g) = blocks[b] {
                    for i in 0..3 {
                        f[g + i] += sign * m_plus[i];
                    }
                }
            }
            if let Some(k) = k {
                Self::add_blocks(k, &blocks, &h.tangent(minus, plus));
            }
        }
    }

    /// The lowest `count` linear modes of the straight vein clamped at the root (K from the
    /// consistent tangent at rest, M consistent), ascending, each with its kind.
    pub fn linear_modes(&self, count: usize) -> Result<Vec<SpatialMode>> {
        Ok(self
            .linear_modes_with_shapes(count)?
            .into_iter()
            .map(|(m, _)| m)
            .collect())
    }

    /// The same modes with each node's displacement and twist in the mode, [u_x, u_y, u_z, φ_x]
    /// (root frame, the root's zero; the hinge node's proximal section), M-normalised.
    pub fn linear_modes_with_shapes(
        &self,
        count: usize,
    ) -> Result<Vec<(SpatialMode, Vec<[f64; 4]>)>> {
        let n_free = self.free_dofs();
        let s = self.straight();
        let mut k = nalgebra::DMatrix::<f64>::zeros(n_free, n_free);
        let mut f = nalgebra::DVector::<f64>::zeros(n_free);
        self.assemble(&s, &mut f, Some(&mut k));
        let mut m = nalgebra::DMatrix::<f64>::zeros(n_free, n_free);
        for (e, el) in self.elements.iter().enumerate() {
            Self::add_blocks(&mut m, &self.element_blocks(e), &Self::element_mass(el));
        }
        // K at rest is symmetric up to round-off: symmetrise, then C = L⁻¹ K L⁻ᵀ with M = L Lᵀ
        let k = 0.5 * (&k + k.transpose());
        let singular = || Error::Singular {
            what: "the spatial vein's mass matrix".into(),
            row: None,
        };
        let chol = nalgebra::Cholesky::new(m).ok_or_else(singular)?;
        let li = chol.l().try_inverse().ok_or_else(singular)?;
        let c = &li * k * li.transpose();
        let c = 0.5 * (&c + c.transpose());
        let eig = nalgebra::SymmetricEigen::new(c);
        let mut order: Vec<usize> = (0..n_free).collect();
        order.sort_by(|a, b| eig.eigenvalues[*a].total_cmp(&eig.eigenvalues[*b]));
        let scale_l = self.elements[0].l0;
        Ok(order
            .into_iter()
            .take(count)
            .map(|i| {
                // the mode shape u = L⁻ᵀ y; its kind from the DOF type carrying most of it
                let u = li.transpose() * eig.eigenvectors.column(i);
                let mut by_dof = [0.0; 6];
                for (r, v) in u.iter().take(6 * self.elements.len()).enumerate() {
                    by_dof[r % 6] += v * v;
                }
                let l2 = scale_l * scale_l;
                let kinds = [
                    (by_dof[1] + by_dof[5] * l2, ModeKind::BendingZ),
                    (by_dof[2] + by_dof[4] * l2, ModeKind::BendingY),
                    (by_dof[3] * l2, ModeKind::Torsion),
                    (by_dof[0], ModeKind::Axial),
                ];
                let kind = kinds
                    .iter()
                    .max_by(|a, b| a.0.total_cmp(&b.0))
                    .map_or(ModeKind::Axial, |k| k.1);
                let mut shape = vec![[0.0; 4]];
                shape.extend((1..self.nodes()).map(|j| {
                    let o = 6 * (j - 1);
                    [u[o], u[o + 1], u[o + 2], u[o + 3]]
                }));
                (
                    SpatialMode {
                        frequency_hz: eig.eigenvalues[i].max(0.0).sqrt()
                            / (2.0 * std::f64::consts::PI),
                        kind,
                    },
                    shape,
                )
            })
            .collect())
    }

    /// The undeformed vein.
    pub fn straight(&self) -> SpatialShape {
        let mut x = vec![[0.0; 3]];
        for e in &self.elements {
            let last = x[x.len() - 1];
            x.push([last[0] + e.l0, 0.0, 0.0]);
        }
        let rotations = x.len() + usize::from(self.hinge.is_some());
        SpatialShape {
            r: vec![super::rotation::IDENTITY; rotations],
            x,
        }
    }

    /// The hinge angle θ = −φ_z of a shape (0 without a hinge).
    pub fn hinge_angle(&self, s: &SpatialShape) -> f64 {
        self.hinge.map_or(0.0, |h| {
            -h.split(h.moment(&s.r[h.node], &s.r[self.nodes()]).1).0
        })
    }

    /// Static equilibrium of the clamped vein under a dead tip force [N] and a dead tip moment
    /// [N m] (root frame), by Newton over `load_steps` equal load increments (rotations updated
    /// multiplicatively, the consistent tangent).
    pub fn static_tip_load(
        &self,
        force: V3,
        moment: V3,
        load_steps: usize,
    ) -> Result<SpatialShape> {
        let n_free = self.free_dofs();
        let n = self.elements.len();
        let length: f64 = self.elements.iter().map(|e| e.l0).sum();
        let scale_f = norm(force).max(norm(moment) / length);
        let mut s = self.straight();
        let mut r = nalgebra::DVector::<f64>::zeros(n_free);
        let mut kt = nalgebra::DMatrix::<f64>::zeros(n_free, n_free);
        // the weight of each free DOF in the convergence tests: moments and rotations per span
        let is_rot = |i: usize| i >= 6 * n || (i / 3) % 2 == 1;
        for step in 1..=load_steps {
            let lambda = step as f64 / load_steps as f64;
            let mut converged = false;
            let mut residual = f64::INFINITY;
            let mut last_step = f64::INFINITY;
            for _ in 0..60 {
                self.assemble(&s, &mut r, Some(&mut kt));
                for i in 0..3 {
                    r[6 * (n - 1) + i] -= lambda * force[i];
                    r[6 * (n - 1) + 3 + i] -= lambda * moment[i];
                }
                residual = (0..n_free)
                    .map(|i| {
                        if is_rot(i) {
                            r[i].abs() / length
                        } else {
                            r[i].abs()
                        }
                    })
                    .fold(0.0, f64::max);
                // converged: the residual at 1e-11 of the load, or the last correction at the
                // round-off of the coordinates (the residual's floor is ε·EA per node)
                if residual <= 1e-11 * scale_f.max(f64::MIN_POSITIVE) || last_step < 1e-13 {
                    converged = true;
                    break;
                }
                let delta = kt
                    .clone()
                    .lu()
                    .solve(&(-&r))
                    .ok_or_else(|| Error::Singular {
                        what: "the spatial vein's static tangent".into(),
                        row: None,
                    })?;
                last_step = (0..n_free)
                    .map(|i| {
                        if is_rot(i) {
                            delta[i].abs()
                        } else {
                            delta[i].abs() / length
                        }
                    })
                    .fold(0.0, f64::max);
                for j in 1..self.nodes() {
                    let o = 6 * (j - 1);
                    s.x[j] = add(s.x[j], [delta[o], delta[o + 1], delta[o + 2]]);
                }
                for k in 1..s.r.len() {
                    if let Some(o) = self.rot_dof(k) {
                        s.r[k] =
                            super::rotation::spun([delta[o], delta[o + 1], delta[o + 2]], &s.r[k]);
                    }
                }
            }
            if !converged {
                return Err(Error::NewtonFailed {
                    solver: "the spatial vein's static Newton iteration".into(),
                    at: Station::LoadFraction(lambda),
                    iterations: 60,
                    residual,
                    scale: scale_f,
                    remedy: "take more load steps".into(),
                });
            }
        }
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::super::rotation::{exp_so3, mat_mul, IDENTITY};
    use super::*;

    fn element() -> SpatialElement {
        // a vein of d = 0.1 mm, E = 6 GPa, ν = 0.3, one tenth of 10 mm
        let d: f64 = 1e-4;
        let (e, g) = (6e9, 6e9 / 2.6);
        let i = std::f64::consts::PI * d.powi(4) / 64.0;
        SpatialElement {
            l0: 1e-3,
            ea: e * std::f64::consts::PI * d * d / 4.0,
            gj: g * 2.0 * i,
            ei_y: e * i,
            // unequal axes, so that a swapped axis shows
            ei_z: 1.7 * e * i,
            rho_a: 1200.0 * std::f64::consts::PI * d * d / 4.0,
            rho_j: 1200.0 * 2.0 * i,
        }
    }

    /// A deformed configuration far from the reference: the element turned by a large
    /// rotation, stretched, bent about both axes and twisted.
    fn configuration(k: usize) -> (V3, M3, V3, M3) {
        let base = exp_so3([0.4 + 0.1 * k as f64, -1.1, 0.7]);
        let xa = [1e-3, -2e-4, 5e-4];
        let chord = mat_vec(&base, [1.0e-3 * (1.0 + 1e-3), 3e-5, -2e-5]);
        let ra = mat_mul(&exp_so3(mat_vec(&base, [0.02, 0.05, -0.08])), &base);
        let rb = mat_mul(&exp_so3(mat_vec(&base, [-0.07, -0.03, 0.11])), &base);
        (xa, ra, add(xa, chord), rb)
    }

    /// The forces are the variation of the energy: along each translation and each spatial
    /// spin of either node, by central differences of U (the frame's own spin included).
    #[test]
    fn the_forces_are_the_variation_of_the_strain_energy() {
        let el = element();
        for k in 0..4 {
            let (xa, ra, xb, rb) = configuration(k);
            let (f, _) = el.forces(xa, &ra, xb, &rb);
            let u = |xa: V3, ra: &M3, xb: V3, rb: &M3| el.energy(&el.local(xa, ra, xb, rb));
            let conj = f.blocks();
            let scales = [1e-7, 1e-6, 1e-7, 1e-6];
            for (node_dof, g) in conj.iter().enumerate() {
                for axis in 0..3 {
                    let mut v = [0.0; 3];
                    v[axis] = scales[node_dof];
                    let at = |s: f64| {
                        let dv = scale(s, v);
                        match node_dof {
                            0 => u(add(xa, dv), &ra, xb, &rb),
                            1 => u(xa, &mat_mul(&exp_so3(dv), &ra), xb, &rb),
                            2 => u(xa, &ra, add(xb, dv), &rb),
                            _ => u(xa, &ra, xb, &mat_mul(&exp_so3(dv), &rb)),
                        }
                    };
                    let fd = (at(1.0) - at(-1.0)) / (2.0 * scales[node_dof]);
                    let scale_f = conj.iter().map(|c| norm(*c)).fold(0.0, f64::max)
                        * if node_dof % 2 == 0 { 1.0 } else { 1e-3 };
                    assert!(
                        (fd - g[axis]).abs() < 1e-6 * scale_f,
                        "config {k}, node dof {node_dof}, axis {axis}: {fd:e} vs {:e}",
                        g[axis]
                    );
                }
            }
        }
    }

    /// The consistent tangent equals central differences of the forces, entry by entry, at
    /// large rotations, stretch, twist and both bendings (and at rest, where it is the linear
    /// frame element's stiffness).
    #[test]
    fn the_tangent_is_the_derivative_of_the_forces() {
        let el = element();
        for k in 0..5 {
            let (xa, ra, xb, rb) = if k < 4 {
                configuration(k)
            } else {
                ([0.0; 3], IDENTITY, [el.l0, 0.0, 0.0], IDENTITY)
            };
            let an = el.tangent(xa, &ra, xb, &rb);
            let fd = el.tangent_by_differences(xa, &ra, xb, &rb);
            // rows and columns in force/moment units: scale moments by 1/l0, spins by l0
            let w = |i: usize| dof_weight(&el, i);
            let big = (0..12)
                .flat_map(|r| (0..12).map(move |c| (r, c)))
                .map(|(r, c)| (fd[r][c] * w(r) / w(c)).abs())
                .fold(0.0, f64::max);
            // each entry to 1e-6 of itself or 1e-9 of the largest (the differences' own error)
            for r in 0..12 {
                for c in 0..12 {
                    let (a, b) = (an[r][c] * w(r) / w(c), fd[r][c] * w(r) / w(c));
                    assert!(
                        (a - b).abs() < 1e-6 * b.abs() + 1e-9 * big,
                        "config {k} [{r}][{c}]: {a:e} vs {b:e}"
                    );
                }
            }
        }
    }

    /// A DOF's weight into force units: 1 on translations, 1/l₀ on rotations.
    fn dof_weight(el: &SpatialElement, i: usize) -> f64 {
        if (i / 3).is_multiple_of(2) {
            1.0
        } else {
            1.0 / el.l0
        }
    }

    /// Central differences of `f` over the 12 variations (translations, spatial spins).
    fn differences<const N: usize>(
        el: &SpatialElement,
        (xa, ra, xb, rb): (V3, M3, V3, M3),
        f: impl Fn(V3, &M3, V3, &M3) -> [f64; N],
    ) -> [[f64; 12]; N] {
        use super::super::rotation::spun;
        let mut out = [[0.0; 12]; N];
        for c in 0..12usize {
            let h = if (c / 3) % 2 == 0 { 1e-6 * el.l0 } else { 1e-6 };
            let mut d = [0.0; 3];
            d[c % 3] = h;
            let at = |sign: f64| {
                let dv = scale(sign, d);
                match c / 3 {
                    0 => f(add(xa, dv), &ra, xb, &rb),
                    1 => f(xa, &spun(dv, &ra), xb, &rb),
                    2 => f(xa, &ra, add(xb, dv), &rb),
                    _ => f(xa, &ra, xb, &spun(dv, &rb)),
                }
            };
            let (p, m) = (at(1.0), at(-1.0));
            for (r, row) in out.iter_mut().enumerate() {
                row[c] = (p[r] - m[r]) / (2.0 * h);
            }
        }
        out
    }

    /// The strain-rate damping f = Bᵀ(q)·D·B(q)·v at fixed nodal velocities v: its
    /// configuration derivative, the tangent's geometric part of s = D·B·v plus Bᵀ·D·∂(B·v)/∂q,
    /// equals central differences, entry by entry (both parts checked apart too).
    #[test]
    fn the_damping_tangent_is_the_derivative_of_the_damping_force() {
        let el = element();
        // velocities of a deforming, turning element: 0.3 m/s, 200 rad/s, mixed directions
        let v: [f64; 12] = std::array::from_fn(|c| {
            let w = ((c * 7 + 3) as f64).sin();
            if (c / 3) % 2 == 0 {
                0.3 * w
            } else {
                200.0 * w
            }
        });
        for k in 0..4 {
            let cfg = configuration(k);
            let (xa, ra, xb, rb) = cfg;
            let ker = el.kernel(xa, &ra, xb, &rb);
            let s = el.local_stiffness_apply(&el.resolved(xa, &ra, xb, &rb).strain_rates(&v));
            let (with_s, without) = (ker.tangent(&el, &s), ker.tangent(&el, &[0.0; 7]));
            let q = ker.strain_rate_derivative(&v);
            let dq = {
                let mut dq = [[0.0; 12]; 7];
                for c in 0..12 {
                    let col = el.local_stiffness_apply(&std::array::from_fn(|p| q[p][c]));
                    for p in 0..7 {
                        dq[p][c] = col[p];
                    }
                }
                dq
            };
            let an: [[f64; 12]; 12] = std::array::from_fn(|r| {
                std::array::from_fn(|c| {
                    with_s[r][c] - without[r][c]
                        + (0..7).map(|p| ker.b[p][r] * dq[p][c]).sum::<f64>()
                })
            });
            let fd: [[f64; 12]; 12] = differences(&el, cfg, |xa, ra, xb, rb| {
                let ker = el.kernel(xa, ra, xb, rb);
                let s = el.local_stiffness_apply(&el.resolved(xa, ra, xb, rb).strain_rates(&v));
                std::array::from_fn(|r| (0..7).map(|p| ker.b[p][r] * s[p]).sum())
            });
            let rates = differences(&el, cfg, |xa, ra, xb, rb| {
                el.resolved(xa, ra, xb, rb).strain_rates(&v)
            });
            let w = |i: usize| dof_weight(&el, i);
            let big = (0..144)
                .map(|i| (fd[i / 12][i % 12] * w(i / 12) / w(i % 12)).abs())
                .fold(0.0, f64::max);
            for r in 0..12 {
                for c in 0..12 {
                    let (a, b) = (an[r][c] * w(r) / w(c), fd[r][c] * w(r) / w(c));
                    assert!(
                        (a - b).abs() < 1e-6 * b.abs() + 1e-8 * big,
                        "config {k} [{r}][{c}]: {a:e} vs {b:e}"
                    );
                }
            }
            let big_q = (0..84)
                .map(|i| (rates[i / 12][i % 12] / w(i % 12)).abs())
                .fold(0.0, f64::max);
            for p in 0..7 {
                for c in 0..12 {
                    let (a, b) = (q[p][c] / w(c), rates[p][c] / w(c));
                    assert!(
                        (a - b).abs() < 1e-6 * b.abs() + 1e-8 * big_q,
                        "config {k} dB.v [{p}][{c}]: {a:e} vs {b:e}"
                    );
                }
            }
        }
    }

    /// A residual's single variations give what the matrix B gives: B·v from one variation
    /// along v, Bᵀ·s as the forces of the local forces s (and Bᵀσ the elastic forces).
    #[test]
    fn single_variations_give_b_times_v_and_b_transpose_times_s() {
        let el = element();
        let v: [f64; 12] = std::array::from_fn(|c| ((c * 5 + 1) as f64).cos());
        let s: [f64; 7] = std::array::from_fn(|p| ((p * 3 + 2) as f64).sin() * 1e-3);
        for k in 0..4 {
            let (xa, ra, xb, rb) = configuration(k);
            let er = el.resolved(xa, &ra, xb, &rb);
            let (bv, f_s, f_int) = (er.strain_rates(&v), er.forces_of(&s), er.forces());
            let b = er.kernel().b;
            for p in 0..7 {
                let want: f64 = (0..12).map(|c| b[p][c] * v[c]).sum();
                let size: f64 = (0..12).map(|c| (b[p][c] * v[c]).abs()).sum();
                assert!((bv[p] - want).abs() <= 1e-12 * size, "config {k} B.v[{p}]");
            }
            let loc = el.local(xa, &ra, xb, &rb);
            let n = el.ea * loc.u_bar / el.l0;
            let (_, ma, mb) = el.local_moments(loc.theta_a, loc.theta_b);
            let sigma = [n, ma[0], ma[1], ma[2], mb[0], mb[1], mb[2]];
            for (got, local) in [(f_s, s), (f_int, sigma)] {
                let got = got.blocks();
                for c in 0..12 {
                    let want: f64 = (0..7).map(|p| b[p][c] * local[p]).sum();
                    let size: f64 = (0..7).map(|p| (b[p][c] * local[p]).abs()).sum();
                    let g = got[c / 3][c % 3];
                    assert!(
                        (g - want).abs() <= 1e-12 * size + 1e-300,
                        "config {k} f[{c}]"
                    );
                }
            }
        }
    }

    /// The hinge's tangent equals central differences of its moments at a large relative
    /// rotation (fold, twist and tilt together).
    #[test]
    fn the_hinge_tangent_is_the_derivative_of_its_moments() {
        use super::super::rotation::spun;
        let h = SpatialHinge {
            node: 3,
            k_fold: 2e-6,
            k_other: 2e-3,
            fold_axis: [0.36, -0.48, 0.8],
        };
        let rm = exp_so3([0.3, -0.7, 1.1]);
        let rp = mat_mul(&exp_so3([0.05, -0.02, 0.9]), &rm);
        let an = h.tangent(&rm, &rp);
        let moments = |rm: &M3, rp: &M3| {
            let (m, _) = h.moment(rm, rp);
            [-m[0], -m[1], -m[2], m[0], m[1], m[2]]
        };
        let big = an.iter().flatten().fold(0.0f64, |a, b| a.max(b.abs()));
        for c in 0..6 {
            let mut d = [0.0; 3];
            d[c % 3] = 1e-6;
            let at = |sign: f64| {
                let dv = scale(sign, d);
                if c < 3 {
                    moments(&spun(dv, &rm), &rp)
                } else {
                    moments(&rm, &spun(dv, &rp))
                }
            };
            let (p, m) = (at(1.0), at(-1.0));
            for r in 0..6 {
                let fd = (p[r] - m[r]) / 2e-6;
                assert!(
                    (an[r][c] - fd).abs() < 1e-6 * fd.abs() + 1e-9 * big,
                    "[{r}][{c}]: {} vs {fd}",
                    an[r][c]
                );
            }
        }
    }

    /// A rigidly moved element (any translation and finite rotation) has no strain and no
    /// force; its forces always balance (Σf = 0 and Σ(m + x × f) = 0).
    #[test]
    fn rigid_motions_load_nothing_and_the_forces_balance() {
        let el = element();
        let r = exp_so3([2.0, -0.5, 1.3]);
        let xa = [0.3, 0.1, -0.2];
        let (f, loc) = el.forces(xa, &r, add(xa, mat_vec(&r, [el.l0, 0.0, 0.0])), &r);
        // round-off only: the chord is a difference of coordinates 300 lengths from the origin
        assert!(el.energy(&loc) < 1e-24 * el.ea * el.l0, "{loc:?}");
        for v in [f.force_a, f.force_b] {
            assert!(norm(v) < 1e-9 * el.ea);
        }
        for k in 0..4 {
            let (xa, ra, xb, rb) = configuration(k);
            let (f, _) = el.forces(xa, &ra, xb, &rb);
            let sf = add(f.force_a, f.force_b);
            let sm = add(
                add(f.moment_a, f.moment_b),
                add(cross(xa, f.force_a), cross(xb, f.force_b)),
            );
            let fs = norm(f.force_b);
            assert!(norm(sf) < 1e-12 * fs);
            assert!(norm(sm) < 1e-12 * (fs * 1e-3 + norm(f.moment_a)), "{sm:?}");
        }
    }

    /// Small displacements from the straight element along x give the linear 12×12 frame
    /// element's forces: EA/l, GJ/l, and 12EI/l³ … for bending about y and z.
    #[test]
    fn small_displacements_give_the_linear_frame_element() {
        let el = element();
        let l = el.l0;
        let eps = 1e-7;
        // (w_b along y, θ_bz): the z-bending pair; (w_b along z, θ_by): the y-bending pair
        let cases: [(V3, V3); 4] = [
            ([0.0, eps * l, 0.0], [0.0; 3]),
            ([0.0, 0.0, 0.0], [0.0, 0.0, eps]),
            ([0.0, 0.0, eps * l], [0.0, 0.0, 0.0]),
            ([eps * l, 0.0, 0.0], [eps, 0.0, 0.0]),
        ];
        for (ub, thb) in cases {
            let (f, _) = el.forces([0.0; 3], &IDENTITY, add([l, 0.0, 0.0], ub), &exp_so3(thb));
            let (eiy, eiz) = (el.ei_y, el.ei_z);
            // the linear frame element's end forces for node-b displacements ub and rotations thb
            let fb = [
                el.ea / l * ub[0],
                eiz / l.powi(3) * 12.0 * ub[1] - eiz / (l * l) * 6.0 * thb[2],
                eiy / l.powi(3) * 12.0 * ub[2] + eiy / (l * l) * 6.0 * thb[1],
            ];
            let mb = [
                el.gj / l * thb[0],
                eiy / (l * l) * 6.0 * ub[2] + eiy / l * 4.0 * thb[1],
                -eiz / (l * l) * 6.0 * ub[1] + eiz / l * 4.0 * thb[2],
            ];
            let ma = [
                -el.gj / l * thb[0],
                eiy / (l * l) * 6.0 * ub[2] + eiy / l * 2.0 * thb[1],
                -eiz / (l * l) * 6.0 * ub[1] + eiz / l * 2.0 * thb[2],
            ];
            let scale_f = el.ea * eps + eiz / (l * l) * 12.0 * eps;
            let scale_m = scale_f * l;
            for i in 0..3 {
                assert!(
                    (f.force_b[i] - fb[i]).abs() < 1e-5 * scale_f,
                    "{ub:?} {thb:?} f{i}: {:e} vs {:e}",
                    f.force_b[i],
                    fb[i]
                );
                assert!(
                    (f.moment_b[i] - mb[i]).abs() < 1e-5 * scale_m,
                    "{ub:?} {thb:?} mb{i}: {:e} vs {:e}",
                    f.moment_b[i],
                    mb[i]
                );
                assert!(
                    (f.moment_a[i] - ma[i]).abs() < 1e-5 * scale_m,
                    "{ub:?} {thb:?} ma{i}: {:e} vs {:e}",
                    f.moment_a[i],
                    ma[i]
                );
            }
        }
    }
}
