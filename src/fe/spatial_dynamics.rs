//! Implicit time integration of the spatial vein (docs §4.5): HHT-α on the rotation group, with
//! the hinge law and the energy ledger; the 3D counterpart of `large`.
//!
//! Nodes carry positions x and section rotations R, velocities v and spins ω (spatial, wing
//! frame), and their rates a and ω̇. A step t → t + h solves for (x₁, R₁):
//!   x₁ = x₀ + h v₀ + h²(½ − β) a₀ + βh² a₁,   R₁ = exp(ϑ)·R₀,  ϑ = h ω₀ + h²(½ − β) ω̇₀ + βh² ω̇₁,
//!   v₁ = v₀ + h(1 − γ) a₀ + γh a₁,            ω₁ = ω₀ + h(1 − γ) ω̇₀ + γh ω̇₁,
//!   M(q₁)·(a₁, ω̇₁) + (1 − α)·g₁ + α·g₀ = 0,   g = f_int + f_d − F,  β = (1 + α)²/4, γ = ½ + α,
//! by Newton on spins (R₁ ← exp(δψ)·R₁, then ϑ = log(R₁R₀ᵀ)) with the Jacobian
//! M/(βh²) + (1 − α)(K_t + γ/(βh)·C). In the plane (rotations about z) ϑ = θ₁ − θ₀ and this
//! is the planar scheme of `large`, term by term.
//!
//! Mass: each element's consistent mass (linear axial and torsion, Hermite bending in both
//! planes) in its co-rotated frame, as the planar wing's; its configuration derivative and the
//! sections' gyroscopic ω × (ρJ ω) are left out (ρJ·l is 10⁻⁸ of ρA·l³ for these veins).
//! Damping as the planar wing's: b·BᵀD·(B q̇) on the local strain rates, a·M(q̇ − q̇_rig) on the
//! motion relative to the root's rigid rotation, b·K_h and the dashpot on the hinge's relative
//! spin. The root: node 0 at the origin with R = exp(ψ(t)·ẑ), prescribed; its six DOFs stay
//! in the vectors (numbered first) and their rows give the clamp's reactions.
//!
//! DOFs: (x, ω) per node in node order; the hinge node carries (x, ω⁻, ω⁺), which keeps the
//! half-bandwidth at 14.

use super::band::{BandLuW, BandW};
use super::corot::CorotModel;
use super::formulation::{FormulationSpec, RootAttitude, RootPose};
use super::hinge::{HingeLaw, HingeState, WingCase};
use super::large::HhtAlpha;
use super::model::{Rayleigh, WingModel};
use super::newmark::{HingeEvent, StepReport, SwitchMode};
use super::params::WingParams;
use super::rotation::{
    add, cross, log_so3, mat_mul, mat_t_vec, mat_vec, scale, skew, sub, transpose, M3, V3,
};
use super::spatial::{ElementKernel, SpatialElement, SpatialHinge, SpatialShape, SpatialVein};
use crate::error::{Error, Result, Station};

/// Half-bandwidth of the spatial vein's Jacobian.
pub const BW_SPATIAL: usize = 14;
type Jac = BandW<BW_SPATIAL>;
type Lu = BandLuW<BW_SPATIAL>;
/// The root's DOFs (x₀, ω₀), numbered first; the clamp moment about the stroke axis is row 5.
pub const ROOT_DOFS: usize = 6;

/// The root's rotation, spin and spin rate at t (wing frame).
pub type SpatialRootMotion<'a> = &'a dyn Fn(f64) -> RootAttitude;

/// What a load sees and where it adds, in one evaluation: the time, the configuration and
/// velocities (DOF order), the force vector [N, N m] in DOF order (wing frame) and, while
/// Newton's Jacobian is built, (J, c_q, c_v): a configuration-dependent load adds
/// −(c_q·∂F/∂x + c_v·∂F/∂v) into J.
pub struct SpatialLoadInput<'a> {
    pub t: f64,
    pub x: &'a [V3],
    pub r: &'a [M3],
    pub vel: &'a [f64],
    pub f: &'a mut [f64],
    pub jac: Option<(&'a mut BandW<BW_SPATIAL>, f64, f64)>,
    /// DOF offsets of each node's position and of each rotation's spin.
    pub pos: &'a [usize],
    pub rot: &'a [usize],
}

/// External loads on the spatial vein.
pub trait SpatialLoad {
    fn add(&mut self, input: SpatialLoadInput<'_>);
}

/// Any closure `(t, f)` is a dead load given per node as [force, moment] (at the hinge node
/// the moment acts on the proximal section).
impl<F: FnMut(f64, &mut [[V3; 2]])> SpatialLoad for F {
    fn add(&mut self, input: SpatialLoadInput<'_>) {
        let mut nodal = vec![[[0.0; 3]; 2]; input.pos.len()];
        self(input.t, &mut nodal);
        for (j, [force, moment]) in nodal.iter().enumerate() {
            for k in 0..3 {
                input.f[input.pos[j] + k] += force[k];
                input.f[input.rot[j] + k] += moment[k];
            }
        }
    }
}

/// The ledger: W_loads + W_root = T + U_beams + U_spring + D_damping + D_hinge (trapezoidal
/// sums, closing to O(h²)).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SpatialLedger {
    pub work_of_loads: f64,
    /// Work the clamp does through the prescribed root rotation.
    pub work_of_root: f64,
    pub damping_dissipation: f64,
    /// ∫ k θ dθ of the fold: the hinge dissipation is this minus ½kθ².
    pub spring_work: f64,
    /// The hinge dashpot's share of `damping_dissipation`.
    pub hinge_damping_dissipation: f64,
    /// The loads' work over the last step, ½(F₀ + F₁)·Δq.
    #[serde(skip)]
    pub last_step_work_of_loads: f64,
}

/// The evolving state of the spatial vein.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct SpatialState {
    pub t: f64,
    pub x: Vec<V3>,
    pub r: Vec<M3>,
    /// (v, ω) and (a, ω̇) in DOF order.
    pub vel: Vec<f64>,
    pub acc: Vec<f64>,
    /// External load at t, in DOF order.
    pub f: Vec<f64>,
    /// The root's rotation, spin and spin rate at t.
    pub root: RootAttitude,
    pub hinge: HingeState,
    /// Reactions of the clamp on the wing (force, moment): the root rows of M a + g.
    pub clamp_reaction: [f64; 6],
    /// The damping forces f_d of every DOF, summed (force, moment about the root): nonzero for
    /// the mass-proportional part, whose reference is the root's rigid motion (a moving
    /// carrier takes them, see [`SpatialDynamics::carrier_reaction`]).
    #[serde(default)]
    pub damping_resultant: [f64; 6],
    pub ledger: SpatialLedger,
    /// T + U at the start (the ledger counts from there).
    pub initial_energy: f64,
    pub newton_iterations: usize,
    pub steps: usize,
    /// g = f_int + f_d − F and f_d at t; the fold moment k·θ at t.
    g: Vec<f64>,
    fd: Vec<f64>,
    spring_moment: f64,
}

impl SpatialState {
    /// The shape (positions and rotations).
    pub fn shape(&self) -> SpatialShape {
        SpatialShape {
            x: self.x.clone(),
            r: self.r.clone(),
        }
    }
}

/// What a trial step leaves: the end state's kinematics and forces.
struct Trial {
    x: Vec<V3>,
    r: Vec<M3>,
    vel: Vec<f64>,
    acc: Vec<f64>,
    f: Vec<f64>,
    g: Vec<f64>,
    fd: Vec<f64>,
    ma: Vec<f64>,
    root: RootAttitude,
    /// ϑ per rotation and x₁ − x₀ per node, in DOF order (the step's increments).
    delta: Vec<f64>,
    iterations: usize,
}

/// The element and hinge terms of one evaluation, added into these vectors.
struct Terms<'a> {
    fint: &'a mut [f64],
    fd: &'a mut [f64],
    ma: &'a mut [f64],
}

/// The spatial vein's model for time integration: the vein, the hinge law, the planar wing's
/// Rayleigh coefficients and stress factors, the step and the DOF map.
#[derive(Debug, Clone)]
pub struct SpatialDynamics {
    pub vein: SpatialVein,
    case: WingCase,
    pub law: HingeLaw,
    damping: [Rayleigh; 2],
    spring_in_damping: [f64; 2],
    stress_per_moment: Vec<[f64; 2]>,
    h: f64,
    scheme: HhtAlpha,
    tolerance: f64,
    /// DOF offset of node j's position, of rotation k (the hinge's distal section last).
    pos: Vec<usize>,
    rot: Vec<usize>,
    n_dofs: usize,
    /// Residual rows in force units (moments per element length) and their round-off floor.
    row_weight: Vec<f64>,
    force_floor: f64,
}

impl SpatialDynamics {
    /// The two-beam wing of `params` (sections circular, G = E/(2(1 + ν))) with the case,
    /// damping, step, HHT-α and Newton tolerance of `spec` (default 1e-8 of the largest force
    /// term). Hinge switching at the end of each step; no snap.
    pub fn new(params: &WingParams, spec: &FormulationSpec, poisson_ratio: f64) -> Result<Self> {
        let corot = CorotModel::with_damping(params, spec.case, spec.damping)?;
        if spec.switch != SwitchMode::EndOfStep {
            return Err(Error::invalid(
                "spatial wing",
                "switch",
                "the spatial wing switches its hinge at the end of a step only: event location (which `convergence` compares with) is not built for it yet; use `large`",
            ));
        }
        if corot.law.snap_fraction > 0.0 && corot.law.can_buckle {
            return Err(Error::invalid(
                &params.name,
                "hinge.snap_fraction",
                "the spatial wing has no snap at buckling; set it to 0",
            ));
        }
        if !(spec.time_step_s.is_finite() && spec.time_step_s > 0.0) {
            return Err(Error::invalid(
                "spatial wing",
                "time_step_s",
                format!("must be positive and finite, not {}", spec.time_step_s),
            ));
        }
        let vein = SpatialVein::of_wing(params, spec.case, HingeState::Intact, poisson_ratio);
        let nn = vein.nodes();
        let hinge_node = vein.hinge.map(|h| h.node);
        let mut pos = vec![0; nn];
        let mut rot = vec![0; nn + usize::from(hinge_node.is_some())];
        let mut next = 0;
        for j in 0..nn {
            pos[j] = next;
            rot[j] = next + 3;
            next += 6;
            if Some(j) == hinge_node {
                rot[nn] = next;
                next += 3;
            }
        }
        let mut sd = SpatialDynamics {
            case: spec.case,
            law: corot.law,
            damping: corot.damping,
            spring_in_damping: corot.spring_in_damping,
            stress_per_moment: corot.elements.iter().map(|e| e.stress_per_moment).collect(),
            vein,
            h: spec.time_step_s,
            scheme: HhtAlpha {
                alpha: spec.hht_alpha,
            },
            tolerance: spec.newton_tolerance.unwrap_or(1e-8),
            pos,
            rot,
            n_dofs: next,
            row_weight: vec![],
            force_floor: 0.0,
        };
        sd.row_weight = sd.row_weights();
        sd.force_floor = sd.round_off_floor();
        Ok(sd)
    }

    pub fn time_step(&self) -> f64 {
        self.h
    }
    /// The wing's case (homog, cb, buckle).
    pub fn law_case(&self) -> WingCase {
        self.case
    }
    /// The Rayleigh coefficients of hinge state `s`.
    pub fn rayleigh(&self, s: HingeState) -> Rayleigh {
        self.damping[WingModel::state_index(s)]
    }
    pub fn n_dofs(&self) -> usize {
        self.n_dofs
    }
    /// DOF offset of node j's position block.
    pub fn position_dof(&self, j: usize) -> usize {
        self.pos[j]
    }
    /// DOF offset of rotation k's spin block (k = nodes(): the hinge's distal section).
    pub fn rotation_dof(&self, k: usize) -> usize {
        self.rot[k]
    }

    /// Element e's 12 DOFs (x_a, ω_a, x_b, ω_b).
    fn element_dofs(&self, e: usize) -> [usize; 12] {
        let [(pa, ra), (pb, rb)] = self.vein.ends(e);
        let mut d = [0; 12];
        for i in 0..3 {
            d[i] = self.pos[pa] + i;
            d[3 + i] = self.rot[ra] + i;
            d[6 + i] = self.pos[pb] + i;
            d[9 + i] = self.rot[rb] + i;
        }
        d
    }

    /// The hinge with the fold stiffness of state `s`.
    fn hinge_in(&self, s: HingeState) -> Option<SpatialHinge> {
        self.vein.hinge.map(|h| SpatialHinge {
            k_fold: self.law.stiffness(s),
            ..h
        })
    }

    /// f_int, f_d (state `s`, root spin ω₀) and M·acc at (x, R, vel) added into `out`, and with
    /// `jac` the Jacobian c_m·M + c_k·K_t + c_c·C (see [`NewtonJacobian`]). Returns the beams'
    /// strain energy (the hinge's two stiff relative rotations included).
    #[allow(clippy::too_many_arguments)]
    fn evaluate(
        &self,
        x: &[V3],
        r: &[M3],
        vel: &[f64],
        acc: &[f64],
        omega_root: V3,
        s: HingeState,
        out: Terms,
        mut jac: Option<NewtonJacobian>,
    ) -> f64 {
        let i = WingModel::state_index(s);
        let ray = self.damping[i];
        let mut energy = 0.0;
        for (e, el) in self.vein.elements.iter().enumerate() {
            let [(pa, ra), (pb, rb)] = self.vein.ends(e);
            let d = self.element_dofs(e);
            let er = el.resolved(x[pa], &r[ra], x[pb], &r[rb]);
            energy += el.energy(er.local());
            let mg = rotated_mass(&SpatialVein::element_mass(el), &er.local().frame);
            let ve: [f64; 12] = std::array::from_fn(|k| vel[d[k]]);
            let ae: [f64; 12] = std::array::from_fn(|k| acc[d[k]]);
            // the motion relative to the root's rigid rotation: v − ω₀ × x, ω − ω₀
            let mut vr = ve;
            for (node, xn) in [(0, x[pa]), (6, x[pb])] {
                let rigid = cross(omega_root, xn);
                for k in 0..3 {
                    vr[node + k] -= rigid[k];
                    vr[node + 3 + k] -= omega_root[k];
                }
            }
            // the strain-rate damping's local forces b·D·B·v and their nodal forces Bᵀ·(b·D·B·v)
            let sd = el
                .local_stiffness_apply(&er.strain_rates(&ve))
                .map(|v| ray.stiffness_coeff * v);
            let (elastic, damping) = (er.forces().blocks(), er.forces_of(&sd).blocks());
            for b in 0..4 {
                for k in 0..3 {
                    out.fint[d[3 * b + k]] += elastic[b][k];
                    out.fd[d[3 * b + k]] += damping[b][k];
                }
            }
            for p in 0..12 {
                let (mut m_a, mut m_v) = (0.0, 0.0);
                for c in 0..12 {
                    m_a += mg[p][c] * ae[c];
                    m_v += mg[p][c] * vr[c];
                }
                out.ma[d[p]] += m_a;
                out.fd[d[p]] += ray.mass_coeff * m_v;
            }
            if let Some(nj) = jac.as_mut() {
                let spins = [&nj.spin_map[ra], &nj.spin_map[rb]];
                let ker = er.kernel();
                let block =
                    element_jacobian(el, &ker, &mg, &ve, &sd, ray, omega_root, nj.coeffs, spins);
                nj.jac.add_block(&d, &block);
            }
        }
        if let Some(h) = self.hinge_in(s) {
            energy += self.add_hinge(h, r, vel, i, out, jac);
        }
        energy
    }

    /// The hinge's moments, its damping (b·K_h on the relative spin, in the proximal section's
    /// axes, and the dashpot on the fold) and their Jacobian. Returns the energy of its two
    /// stiff relative rotations.
    fn add_hinge(
        &self,
        h: SpatialHinge,
        r: &[M3],
        vel: &[f64],
        i: usize,
        out: Terms,
        jac: Option<NewtonJacobian>,
    ) -> f64 {
        let nn = self.vein.nodes();
        let (rm, rp) = (&r[h.node], &r[nn]);
        let (om, op) = (self.rot[h.node], self.rot[nn]);
        let (m_plus, phi) = h.moment(rm, rp);
        let rel = [
            vel[op] - vel[om],
            vel[op + 1] - vel[om + 1],
            vel[op + 2] - vel[om + 2],
        ];
        let br = self.damping[i].stiffness_coeff;
        // C = c_o·I + (c_f − c_o)·a aᵀ in the proximal frame: the fold's and the others'
        let damper = SpatialHinge {
            k_fold: br * self.spring_in_damping[i] + self.law.dashpot,
            k_other: br * h.k_other,
            ..h
        };
        let md = mat_vec(rm, damper.stiffness_times(mat_t_vec(rm, rel)));
        for k in 0..3 {
            out.fint[om + k] -= m_plus[k];
            out.fint[op + k] += m_plus[k];
            out.fd[om + k] -= md[k];
            out.fd[op + k] += md[k];
        }
        if let Some(NewtonJacobian {
            jac: jm,
            coeffs: [_, ck, cc],
            spin_map,
        }) = jac
        {
            let kt = h.tangent(rm, rp);
            // C_h = R⁻·C·R⁻ᵀ on (ω⁺ − ω⁻), column by column
            let cols: [V3; 3] = std::array::from_fn(|b| {
                let mut e = [0.0; 3];
                e[b] = 1.0;
                mat_vec(rm, damper.stiffness_times(mat_t_vec(rm, e)))
            });
            let ch: M3 = std::array::from_fn(|a| std::array::from_fn(|b| cols[b][a]));
            // the relative spin's rate per spin correction of each side: C_h·T⁻¹(ϑ)
            let (chm, chp) = (mat_mul(&ch, &spin_map[h.node]), mat_mul(&ch, &spin_map[nn]));
            let d: [usize; 6] = std::array::from_fn(|k| if k < 3 { om + k } else { op + k - 3 });
            let block: [[f64; 6]; 6] = std::array::from_fn(|p| {
                std::array::from_fn(|c| {
                    let sign = if (p < 3) == (c < 3) { 1.0 } else { -1.0 };
                    let chs = if c < 3 { &chm } else { &chp };
                    ck * kt[p][c] + cc * sign * chs[p % 3][c % 3]
                })
            });
            jm.add_block(&d, &block);
        }
        0.5 * h.k_other * h.split(phi).1
    }

    /// The root's DOFs at its attitude: x₀ = 0, R₀, v₀ = 0, ω₀, a₀ = 0, ω̇₀.
    fn set_root(
        &self,
        root: &RootAttitude,
        x: &mut [V3],
        r: &mut [M3],
        vel: &mut [f64],
        acc: &mut [f64],
    ) {
        x[0] = [0.0; 3];
        r[0] = root.rotation;
        set_root_rates(root, vel, acc);
    }

    /// The load in DOF order (zeroed first), with its tangent into `jac` when given.
    #[allow(clippy::too_many_arguments)]
    fn load_vector(
        &self,
        t: f64,
        x: &[V3],
        r: &[M3],
        vel: &[f64],
        load: &mut dyn SpatialLoad,
        f: &mut [f64],
        jac: Option<(&mut Jac, f64, f64)>,
    ) {
        f.iter_mut().for_each(|v| *v = 0.0);
        load.add(SpatialLoadInput {
            t,
            x,
            r,
            vel,
            f,
            jac,
            pos: &self.pos,
            rot: &self.rot,
        });
    }

    /// The wing at rest relative to its root at t = 0 (the wing turned rigidly to the root's
    /// rotation, with the rigid velocities ω₀ × x and spins ω₀), the accelerations from
    /// equilibrium.
    pub fn rest_state(
        &self,
        root: RootAttitude,
        load: &mut dyn SpatialLoad,
    ) -> Result<SpatialState> {
        let n = self.n_dofs;
        let straight = self.vein.straight();
        let r0 = root.rotation;
        let x: Vec<V3> = straight.x.iter().map(|p| mat_vec(&r0, *p)).collect();
        let r: Vec<M3> = straight.r.iter().map(|m| mat_mul(&r0, m)).collect();
        let mut vel = vec![0.0; n];
        for (j, p) in x.iter().enumerate() {
            let v = cross(root.omega, *p);
            vel[self.pos[j]..self.pos[j] + 3].copy_from_slice(&v);
        }
        for &k in &self.rot {
            vel[k..k + 3].copy_from_slice(&root.omega);
        }
        let mut st = SpatialState {
            t: 0.0,
            x,
            r,
            vel,
            acc: vec![0.0; n],
            f: vec![0.0; n],
            root,
            hinge: HingeState::Intact,
            clamp_reaction: [0.0; 6],
            damping_resultant: [0.0; 6],
            ledger: SpatialLedger::default(),
            initial_energy: 0.0,
            newton_iterations: 0,
            steps: 0,
            g: vec![0.0; n],
            fd: vec![0.0; n],
            spring_moment: 0.0,
        };
        self.restart(&mut st, load)?;
        st.initial_energy = self.kinetic_energy(&st) + self.strain_energy(&st).iter().sum::<f64>();
        Ok(st)
    }

    /// The accelerations of the state from M a = −g (root accelerations prescribed), the
    /// clamp's reactions and the fold moment.
    fn restart(&self, st: &mut SpatialState, load: &mut dyn SpatialLoad) -> Result<()> {
        let n = self.n_dofs;
        let root = st.root;
        self.set_root(&root, &mut st.x, &mut st.r, &mut st.vel, &mut st.acc);
        for a in st.acc[ROOT_DOFS..].iter_mut() {
            *a = 0.0;
        }
        self.load_vector(st.t, &st.x, &st.r, &st.vel, load, &mut st.f, None);
        let (mut fint, mut fd, mut ma) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let mut jm = Jac::zeros(n);
        self.evaluate(
            &st.x,
            &st.r,
            &st.vel,
            &st.acc,
            root.omega,
            st.hinge,
            Terms {
                fint: &mut fint,
                fd: &mut fd,
                ma: &mut ma,
            },
            Some(NewtonJacobian {
                jac: &mut jm,
                coeffs: [1.0, 0.0, 0.0],
                spin_map: &vec![super::rotation::IDENTITY; self.rot.len()],
            }),
        );
        for j in 0..n {
            st.g[j] = fint[j] + fd[j] - st.f[j];
        }
        st.fd = fd;
        self.add_root_inertia(&st.x, &st.r, &root, &mut ma);
        let mut rhs: Vec<f64> = (ROOT_DOFS..n).map(|j| -st.g[j] - ma[j]).collect();
        let lu = factor_free(&jm, "the spatial vein's mass matrix")?;
        lu.solve_in_place(&mut rhs);
        st.acc[ROOT_DOFS..].copy_from_slice(&rhs);
        let mut ma = vec![0.0; n];
        self.mass_times(&st.x, &st.r, &st.acc, &mut ma);
        self.add_root_inertia(&st.x, &st.r, &root, &mut ma);
        for (k, c) in st.clamp_reaction.iter_mut().enumerate() {
            *c = ma[k] + st.g[k];
        }
        st.spring_moment = self.law.stiffness(st.hinge) * self.vein.hinge_angle(&st.shape());
        Ok(())
    }

    /// The inertia of the root's translation: `ma` += M(q)·ā with ā = a₀ on every node's
    /// position DOFs (the d'Alembert load −M·ā of the frame that translates with the root).
    fn add_root_inertia(&self, x: &[V3], r: &[M3], root: &RootAttitude, ma: &mut [f64]) {
        if let Some(mab) = self.root_inertia(x, r, root) {
            ma.iter_mut().zip(mab).for_each(|(m, b)| *m += b);
        }
    }

    /// M(q)·ā of [`add_root_inertia`](Self::add_root_inertia) (None while a₀ = 0).
    fn root_inertia(&self, x: &[V3], r: &[M3], root: &RootAttitude) -> Option<Vec<f64>> {
        if root.acceleration == [0.0; 3] {
            return None;
        }
        let mut abar = vec![0.0; self.n_dofs];
        for &o in &self.pos {
            abar[o..o + 3].copy_from_slice(&root.acceleration);
        }
        let mut mab = vec![0.0; self.n_dofs];
        self.mass_times(x, r, &abar, &mut mab);
        Some(mab)
    }

    /// y = M(q)·v.
    fn mass_times(&self, x: &[V3], r: &[M3], v: &[f64], y: &mut [f64]) {
        y.iter_mut().for_each(|e| *e = 0.0);
        for (e, el) in self.vein.elements.iter().enumerate() {
            let [(pa, ra), (pb, rb)] = self.vein.ends(e);
            let loc = el.local(x[pa], &r[ra], x[pb], &r[rb]);
            let mg = rotated_mass(&SpatialVein::element_mass(el), &loc.frame);
            let d = self.element_dofs(e);
            for p in 0..12 {
                y[d[p]] += (0..12).map(|c| mg[p][c] * v[d[c]]).sum::<f64>();
            }
        }
    }

    /// One step t → t + h with the hinge law at its end. A step whose Newton iterations fail is
    /// taken as two halves (down to h/64) before giving up.
    pub fn step(
        &self,
        st: &mut SpatialState,
        root: SpatialRootMotion,
        load: &mut dyn SpatialLoad,
    ) -> Result<StepReport> {
        self.step_span(st, self.h, root, load, 1)
    }

    /// One step t → t + span (any span > 0) in `pieces` equal steps, each halved where Newton
    /// fails; the ledger's last-step work of loads covers the whole span.
    pub fn step_span(
        &self,
        st: &mut SpatialState,
        span: f64,
        root: SpatialRootMotion,
        load: &mut dyn SpatialLoad,
        pieces: u32,
    ) -> Result<StepReport> {
        let pieces = pieces.max(1);
        let (t0, work0) = (st.t, st.ledger.work_of_loads);
        let mut report = StepReport::default();
        for k in 1..=pieces {
            let h = if pieces == 1 {
                span
            } else if k == pieces {
                t0 + span - st.t
            } else {
                t0 + span * k as f64 / pieces as f64 - st.t
            };
            self.advance(st, h, 0, root, load, &mut report)?;
        }
        st.ledger.last_step_work_of_loads = st.ledger.work_of_loads - work0;
        Ok(report)
    }

    fn advance(
        &self,
        st: &mut SpatialState,
        h: f64,
        depth: u32,
        root: SpatialRootMotion,
        load: &mut dyn SpatialLoad,
        report: &mut StepReport,
    ) -> Result<()> {
        let tried = self
            .trial(st, h, root, load, Predictor::ConstantAcceleration)
            .or_else(|e| match e {
                Error::NewtonFailed { .. } => {
                    self.trial(st, h, root, load, Predictor::ConstantVelocity)
                }
                e => Err(e),
            });
        match tried {
            Ok(tr) => {
                self.accept(st, tr, h, report);
                Ok(())
            }
            Err(Error::NewtonFailed { .. }) if depth < 6 => {
                self.advance(st, 0.5 * h, depth + 1, root, load, report)?;
                self.advance(st, 0.5 * h, depth + 1, root, load, report)
            }
            Err(e) => Err(e),
        }
    }

    /// Newton's stop: below the tolerance of the force scale, at the round-off floor of the
    /// nodal forces, or stagnant (no longer falling by 4×) within 1e-7 of the scale or 64 floors.
    fn converged(&self, worst: f64, prev: f64, scale_f: f64, floor: f64) -> bool {
        worst <= (self.tolerance * scale_f).max(floor)
            || (worst <= (1e-7 * scale_f).max(64.0 * floor) && worst > 0.25 * prev)
    }

    /// Applies a Newton correction `delta` (free DOFs): positions added, rotations spun.
    fn correct(&self, tr: &mut Trial, delta: &[f64]) {
        for j in 1..self.vein.nodes() {
            let o = self.pos[j] - ROOT_DOFS;
            tr.x[j] = add(tr.x[j], [delta[o], delta[o + 1], delta[o + 2]]);
        }
        for k in 1..tr.r.len() {
            let o = self.rot[k] - ROOT_DOFS;
            tr.r[k] = super::rotation::spun([delta[o], delta[o + 1], delta[o + 2]], &tr.r[k]);
        }
    }

    /// Newton on the step's end state (see the module's text).
    fn trial(
        &self,
        st: &SpatialState,
        h: f64,
        root: SpatialRootMotion,
        load: &mut dyn SpatialLoad,
        predictor: Predictor,
    ) -> Result<Trial> {
        let n = self.n_dofs;
        let (beta, gamma, alpha) = (self.scheme.beta(), self.scheme.gamma(), self.scheme.alpha);
        let (bh2, gh) = (beta * h * h, gamma * h);
        let t1 = st.t + h;
        let root1 = root(t1);
        let (mut tr, known) = self.predicted(st, h, root1, predictor);
        let weight = &self.row_weight;
        let mut jm = Jac::default();
        let coeffs = [1.0 / bh2, 1.0 - alpha, (1.0 - alpha) * gh / bh2];
        let mut spin_map = vec![super::rotation::IDENTITY; self.rot.len()];
        let mut lu: Option<Lu> = None;
        let (mut worst, mut scale_f, mut at_jacobian) = (f64::INFINITY, 0.0, f64::INFINITY);
        let floor = self.force_floor;
        // whether the last correction came from a Jacobian of its own iterate: only then does
        // a stalled residual mean round-off (a reused factorisation stalls on its own)
        let mut full_step = false;
        // the last correction and the iterate before it
        let mut before: Option<Correction> = None;
        for it in 0..30 {
            let prev = if full_step { worst } else { f64::INFINITY };
            // modified Newton: the step's last factorisation while the residual falls by 10x
            // per correction, else a fresh Jacobian; a correction that raised the residual (a
            // contact coming on, a friction state overshot) is halved where it was a full
            // Newton step, and taken back whole where the factorisation was an older one
            let mut fresh = lu.is_none();
            let last = worst;
            let mut backtracks = 0;
            let mut res = loop {
                if fresh {
                    self.spin_maps(&tr, &mut spin_map);
                    if jm.order() != n {
                        jm = Jac::zeros(n);
                    }
                }
                let jac = fresh.then(|| NewtonJacobian {
                    jac: &mut jm,
                    coeffs,
                    spin_map: &spin_map,
                });
                let res;
                (worst, scale_f, res) = self.residual(st, &mut tr, t1, load, weight, jac);
                let rose = worst > last && !fresh;
                if let Some(c) = before.as_mut().filter(|c| rose && c.full) {
                    if backtracks < MAX_BACKTRACKS {
                        backtracks += 1;
                        c.fraction *= 0.5;
                        (tr.x, tr.r) = (c.x.clone(), c.r.clone());
                        let part: Vec<f64> = c.delta.iter().map(|d| c.fraction * d).collect();
                        self.correct(&mut tr, &part);
                        self.kinematics_from_place(st, &known, bh2, gh, h, &mut tr);
                        continue;
                    }
                }
                let stalled = worst > 0.1 * last.min(at_jacobian);
                if fresh || !stalled || self.converged(worst, prev, scale_f, floor) {
                    break res;
                }
                if let Some(c) = before.take().filter(|c| rose && !c.full) {
                    (tr.x, tr.r) = (c.x, c.r);
                    self.kinematics_from_place(st, &known, bh2, gh, h, &mut tr);
                }
                fresh = true;
            };
            tr.iterations = it;
            if self.converged(worst, prev, scale_f, floor) {
                return Ok(tr);
            }
            if fresh {
                lu = Some(factor_free(&jm, "the spatial vein's Newton Jacobian")?);
                at_jacobian = worst;
            }
            if let Some(lu) = &lu {
                lu.solve_in_place(&mut res);
            }
            full_step = fresh;
            let (x, r) = (tr.x.clone(), tr.r.clone());
            self.correct(&mut tr, &res);
            self.kinematics_from_place(st, &known, bh2, gh, h, &mut tr);
            before = Some(Correction {
                x,
                r,
                full: fresh,
                fraction: 1.0,
                delta: res,
            });
        }
        Err(Error::NewtonFailed {
            solver: "the spatial vein's Newton iteration".into(),
            at: Station::Time(t1),
            iterations: 30,
            residual: worst,
            scale: scale_f,
            remedy: "take a smaller time step".into(),
        })
    }

    /// The trial at the predictor, and the part of each increment known at the start,
    /// h v₀ + h²(½ − β) a₀.
    fn predicted(
        &self,
        st: &SpatialState,
        h: f64,
        root1: RootAttitude,
        predictor: Predictor,
    ) -> (Trial, Vec<f64>) {
        let n = self.n_dofs;
        let beta = self.scheme.beta();
        let (bh2, gh) = (beta * h * h, self.scheme.gamma() * h);
        let known: Vec<f64> = (0..n)
            .map(|j| h * st.vel[j] + h * h * (0.5 - beta) * st.acc[j])
            .collect();
        let mut tr = Trial {
            x: st.x.clone(),
            r: st.r.clone(),
            vel: vec![0.0; n],
            acc: st.acc.clone(),
            f: vec![0.0; n],
            g: vec![0.0; n],
            fd: vec![0.0; n],
            ma: vec![0.0; n],
            root: root1,
            delta: vec![0.0; n],
            iterations: 0,
        };
        for (((d, k), a), v) in tr.delta.iter_mut().zip(&known).zip(&tr.acc).zip(&st.vel) {
            *d = match predictor {
                Predictor::ConstantAcceleration => k + bh2 * a,
                Predictor::ConstantVelocity => h * v,
            };
        }
        self.place(st, &mut tr);
        self.kinematics_from_place(st, &known, bh2, gh, h, &mut tr);
        (tr, known)
    }

    /// T⁻¹(ϑ) of each rotation's increment over the step so far (see [`NewtonJacobian`]).
    fn spin_maps(&self, tr: &Trial, out: &mut [M3]) {
        for (k, &o) in self.rot.iter().enumerate() {
            out[k] = super::rotation::dexp_inv([tr.delta[o], tr.delta[o + 1], tr.delta[o + 2]]);
        }
    }

    /// The trial's residual: its forces into `tr` (g = f_int + f_d − f, f_d, M·a), and the
    /// largest weighted free residual, the force scale and −r on the free DOFs; the Jacobian
    /// into `jac` when given (cleared first).
    fn residual(
        &self,
        st: &SpatialState,
        tr: &mut Trial,
        t1: f64,
        load: &mut dyn SpatialLoad,
        weight: &[f64],
        mut jac: Option<NewtonJacobian>,
    ) -> (f64, f64, Vec<f64>) {
        let n = self.n_dofs;
        let alpha = self.scheme.alpha;
        let [_, ck, cc] = jac.as_ref().map_or([0.0; 3], |j| j.coeffs);
        if let Some(j) = jac.as_mut() {
            j.jac.clear();
        }
        let load_jac = jac.as_mut().map(|j| (&mut *j.jac, ck, cc));
        self.load_vector(t1, &tr.x, &tr.r, &tr.vel, load, &mut tr.f, load_jac);
        let (mut fint, mut fd, mut ma) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let root1 = tr.root;
        self.evaluate(
            &tr.x,
            &tr.r,
            &tr.vel,
            &tr.acc,
            root1.omega,
            st.hinge,
            Terms {
                fint: &mut fint,
                fd: &mut fd,
                ma: &mut ma,
            },
            jac,
        );
        self.add_root_inertia(&tr.x, &tr.r, &root1, &mut ma);
        let mut res = vec![0.0; n - ROOT_DOFS];
        let (mut worst, mut scale_f) = (0.0f64, 0.0f64);
        for j in 0..n {
            tr.g[j] = fint[j] + fd[j] - tr.f[j];
            if j >= ROOT_DOFS {
                let rj = ma[j] + (1.0 - alpha) * tr.g[j] + alpha * st.g[j];
                res[j - ROOT_DOFS] = -rj;
                worst = worst.max(rj.abs() * weight[j]);
                let terms = [ma[j], fint[j], fd[j], tr.f[j]];
                scale_f = terms
                    .iter()
                    .fold(scale_f, |s, v| s.max(v.abs() * weight[j]));
            }
        }
        tr.fd = fd;
        tr.ma = ma;
        (worst, scale_f, res)
    }

    /// The round-off floor of the nodal forces: positions are absolute, so a chord of l₀ is
    /// known to ε·L in length and ε·L/l₀ in direction, N to ε·EA·L/l₀ and the bending shear to
    /// ε·(12EI/l₀²)·L/l₀; 32 times their sum [N] (a converged 100-element step's residual
    /// sits at 18–26 times, so the floor stops Newton at round-off, not above it).
    fn round_off_floor(&self) -> f64 {
        let length: f64 = self.vein.elements.iter().map(|e| e.l0).sum();
        self.vein
            .elements
            .iter()
            .map(|e| {
                let bending = 12.0 * e.ei_y.max(e.ei_z) / (e.l0 * e.l0);
                32.0 * f64::EPSILON * (e.ea + bending) * length / e.l0
            })
            .fold(0.0, f64::max)
    }

    /// Residual rows in force units: moments per element length.
    fn row_weights(&self) -> Vec<f64> {
        let l = self.vein.elements[0].l0;
        let mut w = vec![1.0; self.n_dofs];
        for k in &self.rot {
            for i in 0..3 {
                w[k + i] = 1.0 / l;
            }
        }
        w
    }

    /// x₁ = x₀ + Δ and R₁ = exp(ϑ)R₀ from the increments in `tr.delta`.
    fn place(&self, st: &SpatialState, tr: &mut Trial) {
        for j in 0..self.vein.nodes() {
            let o = self.pos[j];
            tr.x[j] = add(st.x[j], [tr.delta[o], tr.delta[o + 1], tr.delta[o + 2]]);
        }
        for (k, &o) in self.rot.iter().enumerate() {
            let theta = [tr.delta[o], tr.delta[o + 1], tr.delta[o + 2]];
            tr.r[k] = super::rotation::spun(theta, &st.r[k]);
        }
    }

    /// The increments, accelerations and velocities of the trial's (x₁, R₁), the root's
    /// prescribed.
    fn kinematics_from_place(
        &self,
        st: &SpatialState,
        known: &[f64],
        bh2: f64,
        gh: f64,
        h: f64,
        tr: &mut Trial,
    ) {
        let root1 = tr.root;
        self.set_root(&root1, &mut tr.x, &mut tr.r, &mut tr.vel, &mut tr.acc);
        for j in 0..self.vein.nodes() {
            let d = sub(tr.x[j], st.x[j]);
            tr.delta[self.pos[j]..self.pos[j] + 3].copy_from_slice(&d);
        }
        for (k, &o) in self.rot.iter().enumerate() {
            let theta = log_so3(&mat_mul(&tr.r[k], &transpose(&st.r[k])));
            tr.delta[o..o + 3].copy_from_slice(&theta);
        }
        let (beta_h2, one_minus_gamma_h) = (bh2, h - gh);
        for ((a, d), k) in tr.acc.iter_mut().zip(&tr.delta).zip(known).skip(ROOT_DOFS) {
            *a = (d - k) / beta_h2;
        }
        for j in 0..self.n_dofs {
            tr.vel[j] = st.vel[j] + one_minus_gamma_h * st.acc[j] + gh * tr.acc[j];
        }
        // the root's velocity and acceleration are prescribed, not integrated
        set_root_rates(&root1, &mut tr.vel, &mut tr.acc);
    }

    /// Commits a converged trial (the ledger's step terms), then the hinge law on its end.
    fn accept(&self, st: &mut SpatialState, tr: Trial, h: f64, report: &mut StepReport) {
        let n = self.n_dofs;
        let theta0 = self.vein.hinge_angle(&st.shape());
        let mut reaction = [0.0; 6];
        for (k, v) in reaction.iter_mut().enumerate() {
            *v = tr.ma[k] + tr.g[k];
        }
        let (mut work, mut diss) = (0.0, 0.0);
        for j in 0..n {
            if j >= ROOT_DOFS {
                work += tr.delta[j] * 0.5 * (st.f[j] + tr.f[j]);
            }
            diss += 0.25 * h * (st.vel[j] + tr.vel[j]) * (st.fd[j] + tr.fd[j]);
        }
        let led = &mut st.ledger;
        led.work_of_loads += work;
        led.last_step_work_of_loads = work;
        led.damping_dissipation += diss;
        if let (Some(hg), true) = (self.vein.hinge, self.law.dashpot > 0.0) {
            let (om, op) = (self.rot[hg.node], self.rot[self.vein.nodes()]);
            // the fold rate about the proximal section's fold axis
            let rate = |vel: &[f64], r: &M3| {
                let rel = [
                    vel[op] - vel[om],
                    vel[op + 1] - vel[om + 1],
                    vel[op + 2] - vel[om + 2],
                ];
                super::rotation::dot(hg.fold_axis, mat_t_vec(r, rel))
            };
            let w = rate(&st.vel, &st.r[hg.node]) + rate(&tr.vel, &tr.r[hg.node]);
            led.hinge_damping_dissipation += 0.25 * h * self.law.dashpot * w * w;
        }
        // the clamp's moment through the root's turn ϑ = log(R₁R₀ᵀ) (Δψ·M_z in the plane)
        let turn = log_so3(&mat_mul(&tr.root.rotation, &transpose(&st.root.rotation)));
        led.work_of_root += (0..3)
            .map(|k| turn[k] * 0.5 * (st.clamp_reaction[3 + k] + reaction[3 + k]))
            .sum::<f64>();
        // and the d'Alembert load −M·ā of the root's translation through the step
        let b0 = self.root_inertia(&st.x, &st.r, &st.root);
        let b1 = self.root_inertia(&tr.x, &tr.r, &tr.root);
        if b0.is_some() || b1.is_some() {
            let (b0, b1) = (b0.unwrap_or(vec![0.0; n]), b1.unwrap_or(vec![0.0; n]));
            led.work_of_root -= (ROOT_DOFS..n)
                .map(|j| tr.delta[j] * 0.5 * (b0[j] + b1[j]))
                .sum::<f64>();
        }
        st.x = tr.x;
        st.r = tr.r;
        st.vel = tr.vel;
        st.acc = tr.acc;
        st.f = tr.f;
        st.g = tr.g;
        st.fd = tr.fd;
        st.root = tr.root;
        st.clamp_reaction = reaction;
        st.damping_resultant = self.resultant_about_root(st, &st.fd);
        st.t += h;
        st.steps += 1;
        st.newton_iterations += tr.iterations;
        let theta1 = self.vein.hinge_angle(&st.shape());
        let m1 = self.law.stiffness(st.hinge) * theta1;
        st.ledger.spring_work += (theta1 - theta0) * 0.5 * (st.spring_moment + m1);
        st.spring_moment = m1;
        let from = st.hinge;
        let next = self.law.next_state(from, theta1);
        if next != from {
            // the paper's fixed grid: the next step takes the new stiffness from this state,
            // its acceleration kept (the fold moment jumps; the ledger's spring work keeps
            // the moment before the switch, so D_hinge takes ½(k₀ − k₁)θ²)
            st.hinge = next;
            report.events.push(HingeEvent {
                t: st.t,
                from,
                to: next,
                hinge_angle: theta1,
                base_moment: self.base_moment(st)[2],
                clamp_moment: st.clamp_reaction[5],
                clamp_moment_before: reaction[5],
                peak_stress: self.peak_stress(st),
                angular_momentum: self.angular_momentum(st)[2],
                load_moment: self.load_moment(st)[2],
            });
        }
    }

    /// The section moment at the root, M_base = −R_r·m̄_a of the first element [N m] (wing
    /// frame; its z component is the planar wing's E₁I₁κ(0⁺)).
    pub fn base_moment(&self, st: &SpatialState) -> V3 {
        let el = &self.vein.elements[0];
        let [(pa, ra), (pb, rb)] = self.vein.ends(0);
        let (f, loc) = el.forces(st.x[pa], &st.r[ra], st.x[pb], &st.r[rb]);
        let m_bar = [-f.torsion, f.bending_a[0], f.bending_a[1]];
        scale(-1.0, mat_vec(&loc.frame, m_bar))
    }

    /// Largest outer-fibre bending stress from the resultant moment √(M_y² + M_z²) over the
    /// element ends, and its material coordinate: (|σ| [Pa], x [m]).
    pub fn peak_stress(&self, st: &SpatialState) -> (f64, f64) {
        self.peak_stresses(&st.x, &st.r)[0]
    }

    /// Largest von Mises stress √(σ² + 3τ²) over the element ends, σ from the resultant bending
    /// moment, τ = |T|·c/J with J = I_y + I_z (the polar moment; a circular section's torsion
    /// constant): (σ_vM [Pa], x [m]).
    pub fn peak_von_mises(&self, st: &SpatialState) -> (f64, f64) {
        self.peak_stresses(&st.x, &st.r)[1]
    }

    /// The peak bending stress and the peak von Mises stress of a shape (positions, rotations)
    /// in one pass over the element ends: [(σ, x), (σ_vM, x)] (see
    /// [`peak_stress`](Self::peak_stress), [`peak_von_mises`](Self::peak_von_mises)).
    pub fn peak_stresses(&self, x: &[V3], r: &[M3]) -> [(f64, f64); 2] {
        let mut best = [(0.0f64, 0.0f64); 2];
        let mut x0 = 0.0;
        for (e, el) in self.vein.elements.iter().enumerate() {
            let [(pa, ra), (pb, rb)] = self.vein.ends(e);
            let (f, _) = el.forces(x[pa], &r[ra], x[pb], &r[rb]);
            let spm = self.stress_per_moment[e];
            let share = el.ei_z / (el.ei_y + el.ei_z);
            for (end, m, at) in [(0, f.bending_a, x0), (1, f.bending_b, x0 + el.l0)] {
                let sigma = m[0].hypot(m[1]) * spm[end];
                let tau = f.torsion.abs() * spm[end] * share;
                let vm = (sigma * sigma + 3.0 * tau * tau).sqrt();
                for (b, v) in best.iter_mut().zip([sigma, vm]) {
                    if v > b.0 {
                        *b = (v, at);
                    }
                }
            }
            x0 += el.l0;
        }
        best
    }

    /// The bending moments about the stroke-plane normal at both ends of every element, signed
    /// as the planar wing's (−M_a, M_b about e₃): out[2e], out[2e + 1].
    pub fn element_end_moments(&self, st: &SpatialState, out: &mut [f64]) {
        for (e, el) in self.vein.elements.iter().enumerate() {
            let [(pa, ra), (pb, rb)] = self.vein.ends(e);
            let (f, _) = el.forces(st.x[pa], &st.r[ra], st.x[pb], &st.r[rb]);
            out[2 * e] = -f.bending_a[1];
            out[2 * e + 1] = f.bending_b[1];
        }
    }

    /// The nodes' positions at t + h by the step's predictor, x + h v + ½h²a [m].
    pub fn predicted_positions(&self, st: &SpatialState) -> Vec<V3> {
        let h = self.h;
        st.x.iter()
            .enumerate()
            .map(|(j, x)| {
                let o = self.pos[j];
                std::array::from_fn(|k| x[k] + h * st.vel[o + k] + 0.5 * h * h * st.acc[o + k])
            })
            .collect()
    }

    /// The hinge angle θ = −φ_z (0 without a hinge).
    pub fn hinge_angle(&self, st: &SpatialState) -> f64 {
        self.vein.hinge_angle(&st.shape())
    }

    /// The stroke plane's normal carried with the root's span s = R₀e_x: e_z − (e_z·s)s,
    /// normalised (= R_z(φ)R_y(−θ)e_z for R₀ = R_z(φ)R_y(−θ)R_x(α); e_z for a planar root).
    pub fn stroke_normal(&self, st: &SpatialState) -> V3 {
        let r = &st.root.rotation;
        let s = [r[0][0], r[1][0], r[2][0]];
        let n = sub([0.0, 0.0, 1.0], scale(s[2], s));
        scale(1.0 / super::rotation::norm(n).max(f64::MIN_POSITIVE), n)
    }

    /// The tip's position in the root frame [m].
    pub fn tip_position(&self, st: &SpatialState) -> V3 {
        self.tip_position_in(st, &st.root.rotation)
    }
    /// The tip's position in the frame of root rotation `r0` [m].
    pub fn tip_position_in(&self, st: &SpatialState, r0: &M3) -> V3 {
        mat_t_vec(r0, st.x[st.x.len() - 1])
    }

    /// The tip section's rotation in the root frame (rotation vector) [rad].
    pub fn tip_rotation(&self, st: &SpatialState) -> V3 {
        self.tip_rotation_in(st, &st.root.rotation)
    }
    /// The tip section's rotation in the frame of root rotation `r0` [rad].
    pub fn tip_rotation_in(&self, st: &SpatialState, r0: &M3) -> V3 {
        log_so3(&mat_mul(&transpose(r0), &st.r[self.vein.nodes() - 1]))
    }

    /// Momentum per DOF, p = M(q)·q̇.
    fn momentum(&self, st: &SpatialState) -> Vec<f64> {
        let mut p = vec![0.0; self.n_dofs];
        self.mass_times(&st.x, &st.r, &st.vel, &mut p);
        p
    }

    /// The wing's linear momentum [kg m/s] and angular momentum about the root [kg m²/s] in
    /// an inertial frame where the root moves at `root_velocity` [m/s]: p = M(q̇ + v̄₀).
    pub fn momenta(&self, st: &SpatialState, root_velocity: V3) -> (V3, V3) {
        let mut v = st.vel.clone();
        for &o in &self.pos {
            v[o..o + 3]
                .iter_mut()
                .zip(root_velocity)
                .for_each(|(a, b)| *a += b);
        }
        let mut p = vec![0.0; self.n_dofs];
        self.mass_times(&st.x, &st.r, &v, &mut p);
        (self.force_sum(&p), self.moment_about_root(st, &p))
    }

    /// Angular momentum about the root: Σ_j x_j × p_j + L_j [kg m²/s].
    pub fn angular_momentum(&self, st: &SpatialState) -> V3 {
        self.moment_about_root(st, &self.momentum(st))
    }

    /// What the wing passes to a carrier at its root (force [N], moment about the root [N m]):
    /// the clamp's reaction less the damping's resultant, R − Σf_d (the wing's momentum changes
    /// by R + F − Σf_d: the damping's reference moves with the carrier, which then takes it),
    /// so that the carrier and the wing together keep their momentum where no load acts.
    pub fn carrier_reaction(&self, st: &SpatialState) -> [f64; 6] {
        std::array::from_fn(|k| st.clamp_reaction[k] - st.damping_resultant[k])
    }

    /// The resultant of a DOF vector's forces and its moment about the root (with the rotation
    /// rows' moments): [force, moment].
    fn resultant_about_root(&self, st: &SpatialState, v: &[f64]) -> [f64; 6] {
        let (f, m) = (self.force_sum(v), self.moment_about_root(st, v));
        [f[0], f[1], f[2], m[0], m[1], m[2]]
    }

    /// Σ_j of a DOF vector's position rows.
    fn force_sum(&self, v: &[f64]) -> V3 {
        self.pos
            .iter()
            .fold([0.0; 3], |s, &o| add(s, [v[o], v[o + 1], v[o + 2]]))
    }

    /// Moment of the current load about the root [N m].
    pub fn load_moment(&self, st: &SpatialState) -> V3 {
        self.moment_about_root(st, &st.f)
    }

    fn moment_about_root(&self, st: &SpatialState, v: &[f64]) -> V3 {
        let mut out = [0.0; 3];
        for (j, xj) in st.x.iter().enumerate() {
            let o = self.pos[j];
            out = add(out, cross(*xj, [v[o], v[o + 1], v[o + 2]]));
        }
        for &o in &self.rot {
            out = add(out, [v[o], v[o + 1], v[o + 2]]);
        }
        out
    }

    /// Kinetic energy ½ q̇ᵀ M(q) q̇.
    pub fn kinetic_energy(&self, st: &SpatialState) -> f64 {
        0.5 * dot_n(&self.momentum(st), &st.vel)
    }

    /// Strain energy [beams (the hinge's stiff relative rotations included), fold spring ½kθ²].
    pub fn strain_energy(&self, st: &SpatialState) -> [f64; 2] {
        let mut beams = 0.0;
        for (e, el) in self.vein.elements.iter().enumerate() {
            let [(pa, ra), (pb, rb)] = self.vein.ends(e);
            beams += el.energy(&el.local(st.x[pa], &st.r[ra], st.x[pb], &st.r[rb]));
        }
        let mut spring = 0.0;
        if let Some(h) = self.hinge_in(st.hinge) {
            let (_, phi) = h.moment(&st.r[h.node], &st.r[self.vein.nodes()]);
            let (fold, rest) = h.split(phi);
            beams += 0.5 * h.k_other * rest;
            spring = 0.5 * h.k_fold * fold * fold;
        }
        [beams, spring]
    }

    /// Energy lost by buckling so far: spring work − ½kθ².
    pub fn hinge_dissipation(&self, st: &SpatialState) -> f64 {
        st.ledger.spring_work - self.strain_energy(st)[1]
    }

    /// W_loads + W_root + E₀ − (T + U + D_damping + D_hinge) [J].
    pub fn energy_residual(&self, st: &SpatialState) -> f64 {
        let [ub, us] = self.strain_energy(st);
        st.ledger.work_of_loads + st.ledger.work_of_root + st.initial_energy
            - (self.kinetic_energy(st)
                + ub
                + us
                + st.ledger.damping_dissipation
                + self.hinge_dissipation(st))
    }
}

/// The root's rows of (v, ω) and (a, ω̇): (0, ω₀) and (0, ω̇₀).
fn set_root_rates(root: &RootAttitude, vel: &mut [f64], acc: &mut [f64]) {
    vel[..3].fill(0.0);
    acc[..3].fill(0.0);
    vel[3..ROOT_DOFS].copy_from_slice(&root.omega);
    acc[3..ROOT_DOFS].copy_from_slice(&root.omega_dot);
}

/// The attitude of a root turning about the stroke axis by ψ (rate, acceleration).
pub fn planar_root(psi: [f64; 3]) -> RootAttitude {
    RootPose::planar(psi[0], psi[1], psi[2]).attitude()
}

/// Halvings of a full Newton correction that raised the residual, before a fresh Jacobian.
const MAX_BACKTRACKS: usize = 4;

/// A Newton correction (free DOFs), the iterate it was applied to, whether its factorisation
/// was made at that iterate, and the part of it taken.
struct Correction {
    x: Vec<V3>,
    r: Vec<M3>,
    delta: Vec<f64>,
    full: bool,
    fraction: f64,
}

/// Newton's starting point for a step. a₁ = a₀ suits smooth motion; where modes the step
/// cannot resolve ring (undamped, ωh ≫ 1) a₀ alternates from step to step and h²a₀/2 throws
/// the nodes far off, so a failed start is retried from x₀ + h·v₀ before the step is cut.
#[derive(Clone, Copy)]
enum Predictor {
    ConstantAcceleration,
    ConstantVelocity,
}

/// What one evaluation's Jacobian needs: J (cleared by the caller), the coefficients
/// [c_m, c_k, c_c] of M, K_t and C, and per rotation the map T⁻¹(ϑ) from a spin correction to
/// the change of the step's rotation increment ϑ (which the rates follow: δϑ = T⁻¹(ϑ)·δψ).
struct NewtonJacobian<'a> {
    jac: &'a mut Jac,
    coeffs: [f64; 3],
    spin_map: &'a [M3],
}

/// One element's block of c_m·M + c_k·∂(f_int + f_d)/∂q + c_c·∂f_d/∂q̇: the tangent with the
/// strain-rate damping's local forces `sd` in its geometric part, b·BᵀD·∂(B·v)/∂q, the
/// mass-proportional damping's rigid reference −a·M·[ω₀×] on the positions, and the rate
/// terms' rotation columns through T⁻¹(ϑ) of each end (`spins`).
#[allow(clippy::too_many_arguments)]
fn element_jacobian(
    el: &SpatialElement,
    ker: &ElementKernel,
    mg: &[[f64; 12]; 12],
    ve: &[f64; 12],
    sd: &[f64; 7],
    ray: Rayleigh,
    omega_root: V3,
    [cm, ck, cc]: [f64; 3],
    spins: [&M3; 2],
) -> [[f64; 12]; 12] {
    let kt = ker.tangent(el, sd);
    let q = ker.strain_rate_derivative(ve);
    let (b, br) = (&ker.b, ray.stiffness_coeff);
    // a rate term's rotation columns go through T⁻¹(ϑ) of their end: X̃ = X·diag(I, T_a, I, T_b)
    fn spun_columns<const R: usize>(x: &[[f64; 12]; R], spins: [&M3; 2]) -> [[f64; 12]; R] {
        let mut out = *x;
        for (row, src) in out.iter_mut().zip(x) {
            for (end, t) in spins.iter().enumerate() {
                let o = 6 * end + 3;
                for j in 0..3 {
                    row[o + j] = (0..3).map(|i| src[o + i] * t[i][j]).sum();
                }
            }
        }
        out
    }
    let (b_spun, mg_spun) = (spun_columns(b, spins), spun_columns(mg, spins));
    // E = b·D·(c_c·B̃ + c_k·∂(B·v)/∂q): the strain-rate damping's local forces, differentiated
    let mut e = [[0.0; 12]; 7];
    for c in 0..12 {
        let strain: [f64; 7] = std::array::from_fn(|k| br * (cc * b_spun[k][c] + ck * q[k][c]));
        for (k, v) in el.local_stiffness_apply(&strain).iter().enumerate() {
            e[k][c] = *v;
        }
    }
    let (mass, mass_ref) = (cm + cc * ray.mass_coeff, ck * ray.mass_coeff);
    let w = skew(omega_root);
    std::array::from_fn(|p| {
        std::array::from_fn(|c| {
            let (blk, j) = (c / 3, c % 3);
            let mut v = ck * kt[p][c] + mass * mg_spun[p][c];
            v += (0..7).map(|k| b[k][p] * e[k][c]).sum::<f64>();
            if blk % 2 == 0 {
                v -= mass_ref * (0..3).map(|i| mg[p][3 * blk + i] * w[i][j]).sum::<f64>();
            }
            v
        })
    })
}

/// M_g = T·M_loc·Tᵀ with T = diag(R_r, R_r, R_r, R_r).
fn rotated_mass(m: &[[f64; 12]; 12], frame: &M3) -> [[f64; 12]; 12] {
    let mut out = [[0.0; 12]; 12];
    for bi in 0..4 {
        for bj in 0..4 {
            let block: M3 =
                std::array::from_fn(|a| std::array::from_fn(|b| m[3 * bi + a][3 * bj + b]));
            let rotated = mat_mul(&mat_mul(frame, &block), &transpose(frame));
            for a in 0..3 {
                for b in 0..3 {
                    out[3 * bi + a][3 * bj + b] = rotated[a][b];
                }
            }
        }
    }
    out
}

/// The LU of the free block (past the root's DOFs).
fn factor_free(jm: &Jac, what: &str) -> Result<Lu> {
    let mut lu = Lu::empty();
    lu.refactor(jm, ROOT_DOFS).map_err(|p| Error::Singular {
        what: what.into(),
        row: Some(p.row + ROOT_DOFS),
    })?;
    Ok(lu)
}

fn dot_n(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}
