//! The large-deflection wing: planar co-rotational Euler–Bernoulli elements (Crisfield; Battini)
//! in the inertial plane of the root (docs §2.8).
//!
//! DOFs: node j carries (u_j, w_j, θ_j), the displacements of its material point x_j along the
//! undeformed span (X) and across it (Y), and the absolute section rotation. The hinge node h
//! carries (θ⁻, u_h, w_h, θ⁺) in that order, which keeps the half-bandwidth at 5. Node 0 is the
//! clamp: u₀ = w₀ = 0 and θ₀ = ψ(t), the prescribed root rotation; its three DOFs stay in the
//! vectors (numbered first) and their rows give the clamp's reactions.
//!
//! Per element, with chord d = x_b − x_a (current positions), l = |d|, rigid rotation β:
//!   local strains  u_l = l − l₀,  θ̄_a = θ_a − β,  θ̄_b = θ_b − β,
//!   local forces   N = EA·u_l/l₀,  [M_a, M_b] = EI/l₀·[4 2; 2 4]·[θ̄_a, θ̄_b],
//!   global force   f = Bᵀ[N, M_a, M_b],  B = [r; e₃ − z/l; e₆ − z/l],
//!   tangent        K = BᵀDB + (N/l)·z zᵀ + ((M_a + M_b)/l²)·(r zᵀ + z rᵀ),
//! with r = (−c, −s, 0, c, s, 0), z = (s, −c, 0, −s, c, 0), (c, s) = d/l. The mass is the
//! element's consistent mass in its current frame (linear axial, Hermite transverse), exact for
//! rigid motions; its configuration derivative is left out (it vanishes with the element size).
//! Damping acts on deformation rates only: b·BᵀD·(B q̇) on the strain rates and a·M(q̇ − q̇_rig)
//! on the velocity relative to the root's rigid rotation, so a rigidly turning wing feels none;
//! in the small-deflection limit this is the paper's C = a·M + b·K.

use super::band::{BandLdltW, BandLuW, BandW, SymBandW};
use super::hinge::{HingeLaw, HingeState, WingCase};
use super::model::{DampingSpec, HingeDofs, Rayleigh, WingModel};
use super::params::WingParams;
use crate::error::{Error, Result};

/// Half-bandwidth of the co-rotational wing.
pub const BW_LARGE: usize = 5;
pub type Band5 = SymBandW<BW_LARGE>;
pub type Band5Ldlt = BandLdltW<BW_LARGE>;
/// The consistent (non-symmetric) Newton Jacobian of the co-rotational wing, and its LU.
pub type Band5Full = BandW<BW_LARGE>;
pub type Band5Lu = BandLuW<BW_LARGE>;

/// Clamped DOFs (u₀, w₀, θ₀), numbered first.
pub const FIXED_LARGE: usize = 3;
/// Index of the root rotation θ₀ (prescribed ψ): its row gives the clamp moment.
pub const ROOT_ROTATION_LARGE: usize = 2;

/// One co-rotational element.
#[derive(Debug, Clone, Copy)]
pub struct CorotElement {
    pub x0: f64,
    pub l0: f64,
    pub ea: f64,
    pub ei: f64,
    pub rho_a: f64,
    /// Outer-fibre stress per bending moment, (d/2)/I.
    pub stress_per_moment: [f64; 2],
    pub beam: usize,
    /// Global DOFs (u_a, w_a, θ_a, u_b, w_b, θ_b).
    pub dofs: [usize; 6],
}

/// The rigid rotation of every element, carried from step to step so that element angles stay
/// continuous through any number of turns: β and (cos β, sin β).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Frames {
    pub beta: Vec<f64>,
    pub dir: Vec<(f64, f64)>,
}

/// An element's current frame and local strains.
#[derive(Debug, Clone, Copy, Default, serde::Serialize, serde::Deserialize)]
pub struct Local {
    pub c: f64,
    pub s: f64,
    pub l: f64,
    pub beta: f64,
    pub u_l: f64,
    pub th_a: f64,
    pub th_b: f64,
}

/// Immutable co-rotational model of one wing case.
#[derive(Debug, Clone)]
pub struct CorotModel {
    pub params: WingParams,
    pub case: WingCase,
    pub law: HingeLaw,
    pub nodes_x: Vec<f64>,
    pub elements: Vec<CorotElement>,
    pub hinge: Option<HingeDofs>,
    /// (u, w) DOFs of every node.
    pub node_uw: Vec<[usize; 2]>,
    n_dofs: usize,
    /// Rayleigh coefficients per hinge state [intact, buckled] (from the unbuckled wing's
    /// first two modes, as in the small model), and the hinge stiffness inside each state's K_C.
    pub damping: [Rayleigh; 2],
    pub spring_in_damping: [f64; 2],
}

/// atan(t) for the small per-step increments of element angles (series below 0.05, exact above).
#[inline]
fn atan_small(y: f64, x: f64) -> f64 {
    let t = y / x;
    if x > 0.0 && t.abs() < 0.05 {
        let t2 = t * t;
        // t − t³/3 + t⁵/5 − … to t¹³ (error < 0.05¹⁵/15 ≈ 2e-21)
        t * (1.0
            - t2 * (1.0 / 3.0
                - t2 * (1.0 / 5.0
                    - t2 * (1.0 / 7.0 - t2 * (1.0 / 9.0 - t2 * (1.0 / 11.0 - t2 * (1.0 / 13.0)))))))
    } else {
        y.atan2(x)
    }
}

impl CorotModel {
    /// The paper's damping (ζ = 10 % on modes 1–2 of the unbuckled wing).
    pub fn new(params: &WingParams, case: WingCase) -> Result<Self> {
        Self::with_damping(params, case, DampingSpec::of_wing(params))
    }

    /// Same mesh, element split and Rayleigh coefficients as [`WingModel::with_damping`].
    pub fn with_damping(params: &WingParams, case: WingCase, damping: DampingSpec) -> Result<Self> {
        let small = WingModel::with_damping(params, case, damping)?;
        let hinged = small.hinge.is_some();
        let hinge_node = small.hinge.map(|h| h.node);
        let nn = small.nodes_x.len();
        // DOF numbering: (u, w, θ) per node; (θ⁻, u, w, θ⁺) at the hinge
        let mut node_uw = Vec::with_capacity(nn);
        let mut theta_end = Vec::with_capacity(nn);
        let mut theta_start = Vec::with_capacity(nn);
        let mut next = 0usize;
        for j in 0..nn {
            if Some(j) == hinge_node {
                theta_end.push(next);
                node_uw.push([next + 1, next + 2]);
                theta_start.push(next + 3);
                next += 4;
            } else {
                node_uw.push([next, next + 1]);
                theta_end.push(next + 2);
                theta_start.push(next + 2);
                next += 3;
            }
        }
        let elements = small
            .elements
            .iter()
            .enumerate()
            .map(|(e, el)| {
                let sec = params.beam(el.beam);
                CorotElement {
                    x0: el.x0,
                    l0: el.length,
                    // a tapered beam's element: the area at its middle, ρA/ρ
                    ea: if sec.is_uniform() {
                        sec.youngs_modulus_pa * sec.area_m2()
                    } else {
                        sec.youngs_modulus_pa * el.rho_a / sec.density_kg_m3
                    },
                    ei: el.ei,
                    rho_a: el.rho_a,
                    stress_per_moment: el.stress_per_moment,
                    beam: el.beam,
                    dofs: [
                        node_uw[e][0],
                        node_uw[e][1],
                        theta_start[e],
                        node_uw[e + 1][0],
                        node_uw[e + 1][1],
                        theta_end[e + 1],
                    ],
                }
            })
            .collect();
        let hinge = hinge_node.map(|h| HingeDofs {
            node: h,
            theta_minus: theta_end[h],
            theta_plus: theta_start[h],
        });
        let kc_buckled = small.damping_stiffness[1] != small.damping_stiffness[0];
        let ks = |s: HingeState| if hinged { small.law.stiffness(s) } else { 0.0 };
        Ok(CorotModel {
            params: small.params.clone(),
            case,
            law: small.law,
            nodes_x: small.nodes_x.clone(),
            elements,
            hinge,
            node_uw,
            n_dofs: next,
            damping: small.damping,
            spring_in_damping: [
                ks(HingeState::Intact),
                if kc_buckled {
                    ks(HingeState::Buckled { positive: true })
                } else {
                    ks(HingeState::Intact)
                },
            ],
        })
    }

    pub fn n_dofs(&self) -> usize {
        self.n_dofs
    }

    /// The undeformed wing's frames (β = 0).
    pub fn initial_frames(&self) -> Frames {
        Frames {
            beta: vec![0.0; self.elements.len()],
            dir: vec![(1.0, 0.0); self.elements.len()],
        }
    }

    /// The undeformed wing turned rigidly about the root by ψ: node positions R(ψ)·(x, 0),
    /// every section rotation ψ.
    pub fn rigidly_turned(&self, psi: f64) -> Vec<f64> {
        let mut q = vec![0.0; self.n_dofs];
        let (c, s) = (psi.cos(), psi.sin());
        for (j, uw) in self.node_uw.iter().enumerate() {
            let x = self.nodes_x[j];
            q[uw[0]] = x * c - x;
            q[uw[1]] = x * s;
        }
        for el in &self.elements {
            q[el.dofs[2]] = psi;
            q[el.dofs[5]] = psi;
        }
        q
    }

    /// Current position (X, Y) of node j.
    #[inline]
    pub fn node_position(&self, j: usize, q: &[f64]) -> (f64, f64) {
        let [u, w] = self.node_uw[j];
        (self.nodes_x[j] + q[u], q[w])
    }

    /// Frame and local strains of element e, its rotation found as an increment from `frames`.
    #[inline(always)]
    pub fn local(&self, e: usize, q: &[f64], frames: &Frames) -> Local {
        let el = &self.elements[e];
        let d = &el.dofs;
        let du = q[d[3]] - q[d[0]];
        let dw = q[d[4]] - q[d[1]];
        let dx = el.l0 + du;
        let l = (dx * dx + dw * dw).sqrt();
        let (c, s) = (dx / l, dw / l);
        let (cr, sr) = frames.dir[e];
        let beta = frames.beta[e] + atan_small(cr * s - sr * c, cr * c + sr * s);
        Local {
            c,
            s,
            l,
            beta,
            // l − l₀ without cancellation
            u_l: (2.0 * el.l0 * du + du * du + dw * dw) / (l + el.l0),
            th_a: q[d[2]] - beta,
            th_b: q[d[5]] - beta,
        }
    }

    /// Frames of configuration q, found from `frames` (a nearby configuration).
    pub fn frames_of(&self, q: &[f64], frames: &Frames, out: &mut Frames) {
        for e in 0..self.elements.len() {
            let loc = self.local(e, q, frames);
            out.beta[e] = loc.beta;
            out.dir[e] = (loc.c, loc.s);
        }
    }

    /// Local forces [N, M_a, M_b] of element e.
    #[inline]
    pub fn local_forces(&self, e: usize, loc: &Local) -> [f64; 3] {
        let el = &self.elements[e];
        let k = el.ei / el.l0;
        [
            el.ea * loc.u_l / el.l0,
            k * (4.0 * loc.th_a + 2.0 * loc.th_b),
            k * (2.0 * loc.th_a + 4.0 * loc.th_b),
        ]
    }

    /// Hinge angle θ = θ⁻ − θ⁺ (exact at any rotation in the plane); 0 without a hinge.
    #[inline]
    pub fn hinge_angle(&self, q: &[f64]) -> f64 {
        match self.hinge {
            Some(h) => q[h.theta_minus] - q[h.theta_plus],
            None => 0.0,
        }
    }

    /// Internal force f_int(q) (beams and hinge spring of stiffness `k_hinge`) added into `f`,
    /// and, when `tangent` is given, `scale`·K_t(q) added into it. Returns the strain energy of
    /// the beams. (The element kernel [`evaluate`](Self::evaluate) with q̇ = q̈ = 0.)
    pub fn internal_force(
        &self,
        q: &[f64],
        frames: &Frames,
        k_hinge: f64,
        f: &mut [f64],
        tangent: Option<(&mut Band5Full, f64)>,
    ) -> f64 {
        let z = vec![0.0; q.len()];
        let (mut fd, mut ma) = (z.clone(), z.clone());
        let locals = self.locals(q, frames);
        let jac = tangent.map(|(t, sc)| (t, [0.0, sc, 0.0, 0.0]));
        self.evaluate(
            &locals, q, &z, &z, 0.0, k_hinge, 0, f, &mut fd, &mut ma, jac,
        )
    }

    /// Element locals of q (allocating; for the paths outside the step).
    fn locals(&self, q: &[f64], frames: &Frames) -> Vec<Local> {
        let mut l = vec![Local::default(); self.elements.len()];
        self.locals_of(q, frames, &mut l);
        l
    }

    /// The element's consistent mass coefficients: axial ρAl/6·[2 1; 1 2] and Hermite
    /// transverse ρAl/420·[156 22l 54 −13l; …] in the local (u, w, θ) order.
    #[inline]
    fn local_mass(el: &CorotElement) -> ([f64; 2], [[f64; 4]; 4]) {
        let l = el.l0;
        let cu = el.rho_a * l / 6.0;
        let cw = el.rho_a * l / 420.0;
        (
            [2.0 * cu, cu],
            [
                [156.0 * cw, 22.0 * l * cw, 54.0 * cw, -13.0 * l * cw],
                [
                    22.0 * l * cw,
                    4.0 * l * l * cw,
                    13.0 * l * cw,
                    -3.0 * l * l * cw,
                ],
                [54.0 * cw, 13.0 * l * cw, 156.0 * cw, -22.0 * l * cw],
                [
                    -13.0 * l * cw,
                    -3.0 * l * l * cw,
                    -22.0 * l * cw,
                    4.0 * l * l * cw,
                ],
            ],
        )
    }

    /// y += M(q)·x, the mass of every element in its current frame.
    pub fn mass_mul_acc(&self, q: &[f64], frames: &Frames, x: &[f64], y: &mut [f64]) {
        let z = vec![0.0; q.len()];
        let (mut fi, mut fd) = (z.clone(), z.clone());
        let locals = self.locals(q, frames);
        self.evaluate(&locals, q, &z, x, 0.0, 0.0, 0, &mut fi, &mut fd, y, None);
    }

    /// out += scale·M(q) (assembled in the band).
    pub fn add_mass(&self, q: &[f64], frames: &Frames, scale: f64, out: &mut Band5Full) {
        let z = vec![0.0; q.len()];
        let (mut fi, mut fd, mut ma) = (z.clone(), z.clone(), z.clone());
        let locals = self.locals(q, frames);
        self.evaluate(
            &locals,
            q,
            &z,
            &z,
            0.0,
            0.0,
            0,
            &mut fi,
            &mut fd,
            &mut ma,
            Some((out, [scale, 0.0, 0.0, 0.0])),
        );
    }

    /// Tᵀ M_local T for an element with direction e = (c, s), normal n = (−s, c): the
    /// translation blocks m_u·e eᵀ + m_w·n nᵀ, translation–rotation m_wθ·n, rotation m_θθ.
    fn element_mass_global(el: &CorotElement, c: f64, s: f64) -> [[f64; 6]; 6] {
        let (mu, mw) = Self::local_mass(el);
        let (ee, nn) = ([c * c, s * s, c * s], [s * s, c * c, -c * s]);
        let mut g = [[0.0; 6]; 6];
        // node pairs (p, r) ∈ {a, b}²: local transverse indices 0 (w_a), 2 (w_b), rotations 1, 3
        for p in 0..2 {
            for r in 0..2 {
                let m_u = if p == r { mu[0] } else { mu[1] };
                let m_w = mw[2 * p][2 * r];
                let (i, j) = (3 * p, 3 * r);
                g[i][j] = m_u * ee[0] + m_w * nn[0];
                g[i + 1][j + 1] = m_u * ee[1] + m_w * nn[1];
                let off = m_u * ee[2] + m_w * nn[2];
                g[i][j + 1] = off;
                g[i + 1][j] = off;
                // translation of node p with rotation of node r: m_wθ·n
                let m_wt = mw[2 * p][2 * r + 1];
                g[i][j + 2] = -s * m_wt;
                g[i + 1][j + 2] = c * m_wt;
                let m_tw = mw[2 * p + 1][2 * r];
                g[i + 2][j] = -s * m_tw;
                g[i + 2][j + 1] = c * m_tw;
                g[i + 2][j + 2] = mw[2 * p + 1][2 * r + 1];
            }
        }
        g
    }

    /// The velocity of the root's rigid rotation at rate ψ̇ (about the root at the origin).
    pub fn rigid_velocity(&self, q: &[f64], psi_dot: f64, out: &mut [f64]) {
        out.iter_mut().for_each(|x| *x = 0.0);
        for (j, uw) in self.node_uw.iter().enumerate() {
            let (x, y) = self.node_position(j, q);
            out[uw[0]] = -psi_dot * y;
            out[uw[1]] = psi_dot * x;
        }
        for el in &self.elements {
            out[el.dofs[2]] = psi_dot;
            out[el.dofs[5]] = psi_dot;
        }
    }

    /// Deformation-rate damping f_d = a·M(q)(v − v_rig) + b·Bᵀ D B v + b·k_C·θ̇ (state index i)
    /// added into `f`. With `tangent`, `scale`·(a·M + b·BᵀDB + b·k_C) is added.
    #[allow(clippy::too_many_arguments)]
    pub fn damping_force(
        &self,
        i: usize,
        q: &[f64],
        frames: &Frames,
        v: &[f64],
        psi_dot: f64,
        f: &mut [f64],
        tangent: Option<(&mut Band5Full, f64)>,
    ) {
        let z = vec![0.0; q.len()];
        let (mut fi, mut ma) = (z.clone(), z.clone());
        let locals = self.locals(q, frames);
        let jac = tangent.map(|(t, sc)| (t, [0.0, 0.0, sc, 0.0]));
        self.evaluate(&locals, q, v, &z, psi_dot, 0.0, i, &mut fi, f, &mut ma, jac);
    }

    /// Every element's frame and local strains for configuration q (rotations found as
    /// increments from `frames`).
    pub fn locals_of(&self, q: &[f64], frames: &Frames, out: &mut [Local]) {
        for (e, o) in out.iter_mut().enumerate() {
            *o = self.local(e, q, frames);
        }
    }

    /// Frames from the element locals.
    pub fn frames_from(locals: &[Local], out: &mut Frames) {
        for (e, l) in locals.iter().enumerate() {
            out.beta[e] = l.beta;
            out.dir[e] = (l.c, l.s);
        }
    }

    /// The one element kernel of a Newton iteration, in one pass over the elements:
    /// f_int(q) into `fint`, the damping force f_d(q, v) (state index i) into `fd`, M(q)·acc
    /// into `ma` (all added), and, with `jac = (J, [c_m, c_k, c_c, c_mq])`, the consistent
    /// derivative c_m·M + c_k·∂(f_int + f_d)/∂q + c_c·∂f_d/∂q̇ + c_mq·∂(M(q)·acc)/∂q added into J
    /// (not symmetric: the mass and the damping turn with the element frames). Returns the
    /// beams' strain energy.
    #[allow(clippy::too_many_arguments)]
    pub fn evaluate(
        &self,
        locals: &[Local],
        q: &[f64],
        v: &[f64],
        acc: &[f64],
        psi_dot: f64,
        k_hinge: f64,
        i: usize,
        fint: &mut [f64],
        fd: &mut [f64],
        ma: &mut [f64],
        mut jac: Option<(&mut Band5Full, [f64; 4])>,
    ) -> f64 {
        let rayleigh = self.damping[i];
        let mut energy = 0.0;
        for (el, loc) in self.elements.iter().zip(locals) {
            let ev = ElementEval::new(el, loc, q, v, acc, psi_dot, rayleigh);
            energy += ev.strain_energy;
            ev.add_forces(&el.dofs, fint, fd, ma);
            if let Some((jm, coeffs)) = jac.as_mut() {
                jm.add_block(&el.dofs, &ev.jacobian(el, *coeffs));
            }
        }
        self.add_hinge(q, v, k_hinge, i, fint, fd, jac);
        energy
    }

    /// The costal-break spring k_h(θ⁻ − θ⁺), its share of the stiffness-proportional damping
    /// and the hinge dashpot c_h·θ̇, with their derivatives (coefficients c_k, c_c) into J.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn add_hinge(
        &self,
        q: &[f64],
        v: &[f64],
        k_hinge: f64,
        i: usize,
        fint: &mut [f64],
        fd: &mut [f64],
        jac: Option<(&mut Band5Full, [f64; 4])>,
    ) {
        let Some(h) = self.hinge else { return };
        let br = self.damping[i].stiffness_coeff;
        let (tm, tp) = (h.theta_minus, h.theta_plus);
        let m = k_hinge * (q[tm] - q[tp]);
        fint[tm] += m;
        fint[tp] -= m;
        let kc = self.spring_in_damping[i];
        let mut md = br * kc * (v[tm] - v[tp]);
        let ch = self.law.dashpot;
        if ch > 0.0 {
            md += ch * (v[tm] - v[tp]);
        }
        fd[tm] += md;
        fd[tp] -= md;
        if let Some((jm, [_, ck, cc, _])) = jac {
            let mut ks = ck * k_hinge + cc * br * kc;
            if ch > 0.0 {
                ks += cc * ch;
            }
            jm.add(tm, tm, ks);
            jm.add(tp, tp, ks);
            jm.add_sym(tm, tp, -ks);
        }
    }

    /// Base reaction moment M_base = E₁I₁·κ(0⁺) = −M_a of the first element (docs §2.8); equal to
    /// the Hermite E₁I₁·w''(0⁺) in the small-deflection limit.
    pub fn base_moment(&self, q: &[f64], frames: &Frames) -> f64 {
        let loc = self.local(0, q, frames);
        -self.local_forces(0, &loc)[1]
    }

    /// Bending moment at both ends of every element (−M_a, M_b): out[2e], out[2e+1].
    pub fn element_end_moments(&self, q: &[f64], frames: &Frames, out: &mut [f64]) {
        for e in 0..self.elements.len() {
            let loc = self.local(e, q, frames);
            let [_, ma, mb] = self.local_forces(e, &loc);
            out[2 * e] = -ma;
            out[2 * e + 1] = mb;
        }
    }

    /// Largest outer-fibre bending |σ| = |M|·(d/2)/I over all element ends: (|σ|, x).
    pub fn peak_stress(&self, q: &[f64], frames: &Frames) -> (f64, f64) {
        self.peak_stress_of((0..self.elements.len()).map(|e| self.local(e, q, frames)))
    }

    /// The same from element locals already at hand (one per element, in order).
    pub fn peak_stress_of(&self, locals: impl IntoIterator<Item = Local>) -> (f64, f64) {
        let mut best = (0.0f64, 0.0f64);
        for ((e, el), loc) in self.elements.iter().enumerate().zip(locals) {
            let [_, ma, mb] = self.local_forces(e, &loc);
            let sa = (ma * el.stress_per_moment[0]).abs();
            let sb = (mb * el.stress_per_moment[1]).abs();
            if sa > best.0 {
                best = (sa, el.x0);
            }
            if sb > best.0 {
                best = (sb, el.x0 + el.l0);
            }
        }
        best
    }

    /// Largest axial stress |N|/A over the elements [Pa].
    pub fn peak_axial_stress(&self, q: &[f64], frames: &Frames) -> f64 {
        self.elements
            .iter()
            .enumerate()
            .map(|(e, el)| {
                let loc = self.local(e, q, frames);
                let area = el.ea / self.params.beam(el.beam).youngs_modulus_pa;
                (self.local_forces(e, &loc)[0] / area).abs()
            })
            .fold(0.0, f64::max)
    }

    /// The tip node's (u, w, θ) DOFs.
    pub fn tip_dofs(&self) -> [usize; 3] {
        // the tip node is the last node; its DOFs the last three
        let n = self.n_dofs();
        [n - 3, n - 2, n - 1]
    }

    /// Element containing material coordinate x and the local ξ.
    pub fn locate(&self, x: f64) -> Option<(usize, f64)> {
        let l = self.params.total_length_m();
        if !(x.is_finite() && (0.0..=l * (1.0 + 1e-12)).contains(&x)) {
            return None;
        }
        let e = match self.nodes_x.binary_search_by(|p| p.total_cmp(&x)) {
            Ok(j) => j.saturating_sub(1).min(self.elements.len() - 1),
            Err(j) => (j - 1).min(self.elements.len() - 1),
        };
        let el = &self.elements[e];
        Some((e, ((x - el.x0) / el.l0).clamp(0.0, 1.0)))
    }

    /// Tangent stiffness and mass at the undeformed configuration (hinge state `s`), free block.
    pub fn linearized(&self, s: HingeState) -> (Band5, Band5) {
        let n = self.n_dofs;
        let q = vec![0.0; n];
        let fr = self.initial_frames();
        let mut k = Band5Full::zeros(n);
        let mut m = Band5Full::zeros(n);
        let mut f = vec![0.0; n];
        let kh = if self.hinge.is_some() {
            self.law.stiffness(s)
        } else {
            0.0
        };
        self.internal_force(&q, &fr, kh, &mut f, Some((&mut k, 1.0)));
        self.add_mass(&q, &fr, 1.0, &mut m);
        // at rest the tangent and the mass are symmetric
        (
            k.symmetric_part().trailing(FIXED_LARGE),
            m.symmetric_part().trailing(FIXED_LARGE),
        )
    }

    /// The lowest natural frequencies [Hz] of small vibration about the undeformed wing
    /// (bending and axial modes together, ascending).
    pub fn natural_frequencies_hz(&self, s: HingeState, count: usize) -> Result<Vec<f64>> {
        let (k, m) = self.linearized(s);
        Ok(super::modal::lowest_eigenvalues(&k, &m, count)?
            .iter()
            .map(|l| l.sqrt() / (2.0 * std::f64::consts::PI))
            .collect())
    }

    /// Factorises the free block (past the clamp) of a band matrix.
    pub fn factor_free(m: &Band5Full) -> Result<Band5Lu> {
        let mut f = Band5Lu::empty();
        f.refactor(m, FIXED_LARGE).map_err(|p| Error::Singular {
            what: "the co-rotational matrix (free block)".into(),
            row: Some(p.row),
        })?;
        Ok(f)
    }
}

/// One element's share of a Newton iteration at (q, q̇, q̈): its B rows, section forces and
/// their rates, the velocity relative to the root's rigid rotation, and its mass in its frame.
struct ElementEval {
    c: f64,
    s: f64,
    /// 1/l of the current chord
    il: f64,
    /// EI/l₀ and EA/l₀
    k: f64,
    ka: f64,
    /// B rows: r (axial), a = e₃ − z/l, b = e₆ − z/l
    r: [f64; 6],
    ba: [f64; 6],
    bb: [f64; 6],
    /// N, M_a, M_b and their stiffness-proportional damping terms
    n: f64,
    m_a: f64,
    m_b: f64,
    nd: f64,
    mad: f64,
    mbd: f64,
    /// ½(N u_l + M_a θ_a + M_b θ_b)
    strain_energy: f64,
    /// r·q̇ (the chord's stretching rate)
    ud: f64,
    ve: [f64; 6],
    /// q̇ − q̇_rig (ψ̇ e₃ × x at the nodes) and q̈ of the element's DOFs
    rel: [f64; 6],
    ae: [f64; 6],
    mu: [f64; 2],
    mw: [[f64; 4]; 4],
    rayleigh: Rayleigh,
    psi_dot: f64,
}

impl ElementEval {
    #[inline(always)]
    fn new(
        el: &CorotElement,
        loc: &Local,
        q: &[f64],
        v: &[f64],
        acc: &[f64],
        psi_dot: f64,
        rayleigh: Rayleigh,
    ) -> Self {
        let d = &el.dofs;
        let br = rayleigh.stiffness_coeff;
        let (c, s, il) = (loc.c, loc.s, 1.0 / loc.l);
        let k = el.ei / el.l0;
        let ka = el.ea / el.l0;
        // z/l = (s, −c, 0, −s, c, 0)/l
        let (zs, zc) = (s * il, c * il);
        let r = [-c, -s, 0.0, c, s, 0.0];
        let zl = [zs, -zc, 0.0, -zs, zc, 0.0];
        let ba = [-zs, zc, 1.0, zs, -zc, 0.0];
        let bb = [-zs, zc, 0.0, zs, -zc, 1.0];
        let n = ka * loc.u_l;
        let m_a = k * (4.0 * loc.th_a + 2.0 * loc.th_b);
        let m_b = k * (2.0 * loc.th_a + 4.0 * loc.th_b);
        // deformation rates (B v)
        let ve = [v[d[0]], v[d[1]], v[d[2]], v[d[3]], v[d[4]], v[d[5]]];
        let mut ud = 0.0;
        let mut tha = ve[2];
        let mut thb = ve[5];
        for m in 0..6 {
            ud += r[m] * ve[m];
            tha -= zl[m] * ve[m];
            thb -= zl[m] * ve[m];
        }
        let pa = (el.x0 + q[d[0]], q[d[1]]);
        let pb = (el.x0 + el.l0 + q[d[3]], q[d[4]]);
        let (mu, mw) = CorotModel::local_mass(el);
        ElementEval {
            c,
            s,
            il,
            k,
            ka,
            r,
            ba,
            bb,
            n,
            m_a,
            m_b,
            nd: br * ka * ud,
            mad: br * k * (4.0 * tha + 2.0 * thb),
            mbd: br * k * (2.0 * tha + 4.0 * thb),
            strain_energy: 0.5 * (n * loc.u_l + m_a * loc.th_a + m_b * loc.th_b),
            ud,
            ve,
            rel: [
                ve[0] + psi_dot * pa.1,
                ve[1] - psi_dot * pa.0,
                ve[2] - psi_dot,
                ve[3] + psi_dot * pb.1,
                ve[4] - psi_dot * pb.0,
                ve[5] - psi_dot,
            ],
            ae: [
                acc[d[0]], acc[d[1]], acc[d[2]], acc[d[3]], acc[d[4]], acc[d[5]],
            ],
            mu,
            mw,
            rayleigh,
            psi_dot,
        }
    }

    /// Bᵀ(N, M_a, M_b) into f_int, the strain-rate and mass-proportional damping into f_d,
    /// M(β)·q̈ into `ma`.
    #[inline(always)]
    fn add_forces(&self, d: &[usize; 6], fint: &mut [f64], fd: &mut [f64], ma: &mut [f64]) {
        for m in 0..6 {
            fint[d[m]] += self.n * self.r[m] + self.m_a * self.ba[m] + self.m_b * self.bb[m];
            fd[d[m]] += self.nd * self.r[m] + self.mad * self.ba[m] + self.mbd * self.bb[m];
        }
        let fa = self.mass_apply(&self.ae);
        for m in 0..6 {
            ma[d[m]] += fa[m];
        }
        let ar = self.rayleigh.mass_coeff;
        if ar != 0.0 {
            let fr = self.mass_apply(&self.rel);
            for m in 0..6 {
                fd[d[m]] += ar * fr[m];
            }
        }
    }

    /// M_l on local (u, w, θ) of both nodes.
    #[inline(always)]
    fn m_local(&self, y: [f64; 6]) -> [f64; 6] {
        let (mu, mw) = (&self.mu, &self.mw);
        let w4 = [y[1], y[2], y[4], y[5]];
        let mut fw = [0.0; 4];
        for (p, row) in mw.iter().enumerate() {
            fw[p] = row[0] * w4[0] + row[1] * w4[1] + row[2] * w4[2] + row[3] * w4[3];
        }
        [
            mu[0] * y[0] + mu[1] * y[3],
            fw[0],
            fw[1],
            mu[1] * y[0] + mu[0] * y[3],
            fw[2],
            fw[3],
        ]
    }

    /// T x: global components to the element frame's.
    #[inline(always)]
    fn to_local(&self, x: &[f64; 6]) -> [f64; 6] {
        let (c, s) = (self.c, self.s);
        [
            c * x[0] + s * x[1],
            -s * x[0] + c * x[1],
            x[2],
            c * x[3] + s * x[4],
            -s * x[3] + c * x[4],
            x[5],
        ]
    }

    /// Tᵀ f: back to global components.
    #[inline(always)]
    fn to_global(&self, f: [f64; 6]) -> [f64; 6] {
        let (c, s) = (self.c, self.s);
        [
            c * f[0] - s * f[1],
            s * f[0] + c * f[1],
            f[2],
            c * f[3] - s * f[4],
            s * f[3] + c * f[4],
            f[5],
        ]
    }

    /// M(β)·x = Tᵀ M_l T x.
    #[inline(always)]
    fn mass_apply(&self, x: &[f64; 6]) -> [f64; 6] {
        self.to_global(self.m_local(self.to_local(x)))
    }

    /// ∂(M(β)·x)/∂β = Tᵀ(M_l Ĵ + Ĵᵀ M_l)T x, Ĵ = ∂T/∂β·Tᵀ: (u, w, θ) ↦ (w, −u, 0) per node.
    #[inline(always)]
    fn mass_dbeta(&self, x: &[f64; 6]) -> [f64; 6] {
        let y = self.to_local(x);
        let p1 = self.m_local([y[1], -y[0], 0.0, y[4], -y[3], 0.0]);
        let p2 = self.m_local(y);
        self.to_global([
            p1[0] - p2[1],
            p1[1] + p2[0],
            p1[2],
            p1[3] - p2[4],
            p1[4] + p2[3],
            p1[5],
        ])
    }

    /// The element's block of c_m·M + c_k·∂(f_int + f_d)/∂q + c_c·∂f_d/∂q̇ + c_mq·∂(M q̈)/∂q.
    #[inline(always)]
    fn jacobian(&self, el: &CorotElement, [cm, ck, cc, cmq]: [f64; 4]) -> [[f64; 6]; 6] {
        let Rayleigh {
            mass_coeff: ar,
            stiffness_coeff: br,
        } = self.rayleigh;
        let (c, s, il, k, ka) = (self.c, self.s, self.il, self.k, self.ka);
        let (r, ba, bb) = (&self.r, &self.ba, &self.bb);
        let c_mass = cm + cc * ar;
        let c_mat = ck + cc * br;
        // geometric terms of f_int and of the strain-rate damping Bᵀ(N_d, M_ad, M_bd)
        let g1 = ck * (self.n + self.nd) * il;
        let g2 = ck * (self.m_a + self.m_b + self.mad + self.mbd) * il * il;
        let z = [s, -c, 0.0, -s, c, 0.0];
        let mg = CorotModel::element_mass_global(el, c, s);
        // the frame turning under the mass: ∂(M(β)x)/∂q = (∂M/∂β·x) ⊗ z/l, for x = q̈
        // (coefficient c_mq) and x = q̇ − q̇_rig (damping, c_k·a); and the strain rates
        // B q̇ changing with q: ∂(r·q̇) = (z·q̇) z/l, ∂(θ̄̇) = ((r·q̇) z + (z·q̇) r)/l²
        let (rv, zv) = (self.ud, (0..6).map(|m| z[m] * self.ve[m]).sum::<f64>());
        let ga = self.mass_dbeta(&self.ae);
        let gr = if ar != 0.0 {
            self.mass_dbeta(&self.rel)
        } else {
            [0.0; 6]
        };
        let cd = ck * br;
        let mut col_z = [0.0; 6];
        let mut col_r = [0.0; 6];
        for p in 0..6 {
            let bsum = 6.0 * k * (ba[p] + bb[p]);
            col_z[p] = cmq * ga[p] + ck * ar * gr[p] + cd * (ka * zv * r[p] + bsum * rv * il);
            col_r[p] = cd * bsum * zv * il * il;
        }
        let cp = ck * ar * self.psi_dot;
        let mut block = [[0.0; 6]; 6];
        // every term is a sum of outer products: row p = c_mass·M_g[p] + cr·r + cba·b_a
        // + cbb·b_b + cz·z (the material part ka r rᵀ + k(4b_a + 2b_b) b_aᵀ
        // + k(2b_a + 4b_b) b_bᵀ)
        for p in 0..6 {
            let cr = c_mat * ka * r[p] + g2 * z[p] + col_r[p];
            let cba = c_mat * k * (4.0 * ba[p] + 2.0 * bb[p]);
            let cbb = c_mat * k * (2.0 * ba[p] + 4.0 * bb[p]);
            let cz = g1 * z[p] + g2 * r[p] + col_z[p] * il;
            let row = &mut block[p];
            for qq in 0..6 {
                row[qq] =
                    c_mass * mg[p][qq] + cr * r[qq] + cba * ba[qq] + cbb * bb[qq] + cz * z[qq];
            }
            // q̇_rig = ψ̇ e₃ × x moves with the nodes
            row[1] += cp * mg[p][0];
            row[0] -= cp * mg[p][1];
            row[4] += cp * mg[p][3];
            row[3] -= cp * mg[p][4];
        }
        block
    }
}
