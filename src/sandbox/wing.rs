//! The sandbox's FE wing, either formulation, behind one interface: node positions in the
//! stroke plane for the proxies, one FE substep under the detected contacts, and the outputs.
//!
//! - `small`: the paper's Hermite wing in the root's rotating frame, with the inertial load
//!   −ρA·x·ψ̈; the contact force is explicit, against the Newmark predictor.
//! - `large`: the co-rotational wing in the inertial stroke plane, root clamped at the prescribed
//!   angle ψ(t); each contact enters the Newton residual of the substep with its tangent, its gap
//!   linearised about the detection at the predicted configuration (normal and material point
//!   fixed over the substep, obstacle side explicit).

use super::contact::{ContactForce, ContactGeom, ContactLaw};
use super::units::*;
use crate::error::{Error, Result};
use crate::fe::corot::{Band5Full, CorotModel};
use crate::fe::large::{HhtAlpha, LargeIntegrator, LargeLoad, LargeState};
use crate::fe::newmark::{NewmarkScheme, SwitchMode};
use crate::fe::{
    DampingSpec, Deflection, Integrator, PointStencil, WingCase, WingModel, WingParams, WingState,
};
use rapier3d_f64::prelude::*;

/// The stroke plane in the world (SI): the root, e₁ = span direction at zero stroke angle,
/// e₂ = axis × e₁, and the stroke axis. A point (p₁, p₂) of the plane is root + p₁e₁ + p₂e₂.
#[derive(Debug, Clone, Copy)]
pub struct StrokePlane {
    pub root_m: Vector,
    pub e1: Vector,
    pub e2: Vector,
    pub axis: Vector,
}

impl StrokePlane {
    /// `axis` and `span0` need not be unit; `span0` ⟂ `axis` (checked on scene load).
    pub fn new(root_m: [f64; 3], axis: [f64; 3], span0: [f64; 3]) -> Self {
        let axis = Vector::new(axis[0], axis[1], axis[2]).normalize();
        let e1 = Vector::new(span0[0], span0[1], span0[2]).normalize();
        StrokePlane {
            root_m: Vector::new(root_m[0], root_m[1], root_m[2]),
            e1,
            e2: axis.cross(e1),
            axis,
        }
    }
    /// The plane with its root moved by `d` [m] (a body in flight).
    pub fn translated(&self, d: Vector) -> StrokePlane {
        StrokePlane {
            root_m: self.root_m + d,
            ..*self
        }
    }
    /// A plane point [m] in the Rapier world [mm].
    #[inline]
    pub fn world_mm(&self, p: [f64; 2]) -> Vector {
        (self.root_m + self.e1 * p[0] + self.e2 * p[1]) * MM_PER_M
    }
    /// Span direction e_s(ψ) = cos ψ e₁ + sin ψ e₂ of the root at angle ψ.
    pub fn span_dir(&self, psi: f64) -> Vector {
        self.e1 * psi.cos() + self.e2 * psi.sin()
    }
    /// Transverse direction e_w(ψ) = axis × e_s(ψ).
    pub fn transverse_dir(&self, psi: f64) -> Vector {
        self.e2 * psi.cos() - self.e1 * psi.sin()
    }
}

/// The root at one instant: total angle ψ about the stroke axis (stroke + body) [rad], its rate
/// [rad/s] and acceleration [rad/s²].
#[derive(Debug, Clone, Copy, Default)]
pub struct RootPose {
    pub angle: f64,
    pub rate: f64,
    pub acc: f64,
    /// The body's displacement from its start [m] and velocity [m/s] (a body in flight).
    pub offset_m: Vector,
    pub velocity_m_s: Vector,
}

/// A detected contact handed to the wing: parry's geometry [mm] with the obstacle at its pose
/// at `obstacle_time_s`, and the obstacle point's velocity [m/s] (from Rapier, held over the
/// coupled step: the obstacle moves on at it until the next Rapier step).
#[derive(Debug, Clone, Copy)]
pub struct WingContact {
    pub geom: ContactGeom,
    pub v_obstacle: Vector,
    pub obstacle_time_s: f64,
}

impl WingContact {
    /// Depth [m] at time t: the detected one less the obstacle's approach since its pose.
    pub fn depth_at(&self, t: f64) -> f64 {
        mm_to_m(self.geom.depth)
            - self.geom.normal.dot(self.v_obstacle) * (t - self.obstacle_time_s)
    }
}

/// A contact's force at the end of the substep (SI), where it acts along the span [m], and the
/// velocity of the frame the wing's energy ledger is kept in, at the obstacle point [m/s].
#[derive(Debug, Clone, Copy)]
pub struct ContactResult {
    pub contact: usize,
    pub force: ContactForce,
    pub x_m: f64,
    pub frame_velocity: Vector,
}

/// Obstacle contacts within this distance of the vein (a fraction of the vein radius) enter the
/// large wing's Newton step, which switches them on and off by the linearised gap.
pub const LARGE_CONTACT_MARGIN: f64 = 0.5;

/// Newton tolerance of the large wing in scenes, on the residual relative to the largest force
/// term (the studies use 1e-8): on single-stem it changes strike impulses, peak moments and
/// stresses by less than 1e-8 relative against 1e-8, for 1.8 instead of 2.8 iterations per step.
pub const SANDBOX_NEWTON_TOLERANCE: f64 = 1e-6;

/// The FE wing of a sandbox.
#[allow(clippy::large_enum_variant)]
pub enum CoupledWing {
    Small(SmallWing),
    Large(LargeWing),
}

/// The paper's wing in the rotating root frame.
pub struct SmallWing {
    pub integ: Integrator,
    pub state: WingState,
    /// −ρA·x per unit root angular acceleration, along e_w.
    inertial_load: Vec<f64>,
    q_pred: Vec<f64>,
    v_pred: Vec<f64>,
    contact_load: Vec<(PointStencil, f64)>,
    track_energy: bool,
}

/// The co-rotational wing in the inertial stroke plane.
pub struct LargeWing {
    pub integ: LargeIntegrator,
    pub state: LargeState,
    q_pred: Vec<f64>,
    load: SegmentContacts,
    /// Contact nodal load at the end of the last substep, for the work on the wing.
    f_prev: Vec<f64>,
    f_now: Vec<f64>,
    q_before: Vec<f64>,
    track_energy: bool,
}

impl CoupledWing {
    /// (energy the hinge snaps took, energy they were set to take but could not) [J].
    pub fn snap_energies(&self) -> (f64, f64) {
        match self {
            CoupledWing::Small(w) => (
                w.state.energy.snap_dissipation,
                w.state.energy.snap_shortfall,
            ),
            CoupledWing::Large(w) => (
                w.state.energy.snap_dissipation,
                w.state.energy.snap_shortfall,
            ),
        }
    }

    /// The wing at rest in the root frame at t = 0 (the root may already be turning: then the
    /// large wing turns rigidly with it).
    pub fn new(
        wing: &WingParams,
        case: WingCase,
        damping_ratio: f64,
        deflection: Deflection,
        h_fe: f64,
        track_energy: bool,
        root0: RootPose,
    ) -> Result<Self> {
        let damping = DampingSpec::ModalRatio {
            zeta: damping_ratio,
            recompute_on_buckle: false,
        };
        Ok(match deflection {
            Deflection::Small => {
                let model = WingModel::with_damping(wing, case, damping)?;
                let integ =
                    Integrator::new(model, h_fe, NewmarkScheme::default(), SwitchMode::EndOfStep)?
                        .with_energy_tracking(track_energy);
                let m = integ.model();
                let mut inertial_load = vec![0.0; m.n_dofs()];
                m.add_distributed_force(&mut inertial_load, |x| -wing.rho_a_along(x) * x);
                let n = m.n_dofs();
                let state = integ.rest_state(&mut |_, _| {});
                CoupledWing::Small(SmallWing {
                    integ,
                    state,
                    inertial_load,
                    q_pred: vec![0.0; n],
                    v_pred: vec![0.0; n],
                    contact_load: vec![],
                    track_energy,
                })
            }
            Deflection::Large => {
                let model = CorotModel::with_damping(wing, case, damping)?;
                let integ = LargeIntegrator::new(
                    model,
                    h_fe,
                    HhtAlpha::AVERAGE_ACCELERATION,
                    SwitchMode::EndOfStep,
                )?
                .with_energy_tracking(track_energy);
                let mut integ = integ;
                integ.tolerance = SANDBOX_NEWTON_TOLERANCE;
                let root = move |_t: f64| [root0.angle, root0.rate, root0.acc];
                let mut none = SegmentContacts::default();
                let state = integ.rest_state(&root, &mut none)?;
                let n = integ.model().n_dofs();
                CoupledWing::Large(LargeWing {
                    integ,
                    state,
                    q_pred: vec![0.0; n],
                    load: none,
                    f_prev: vec![0.0; n],
                    f_now: vec![0.0; n],
                    q_before: vec![0.0; n],
                    track_energy,
                })
            }
        })
    }

    pub fn deflection(&self) -> Deflection {
        match self {
            CoupledWing::Small(_) => Deflection::Small,
            CoupledWing::Large(_) => Deflection::Large,
        }
    }

    /// Material coordinates of the nodes [m].
    pub fn nodes_x(&self) -> &[f64] {
        match self {
            CoupledWing::Small(s) => &s.integ.model().nodes_x,
            CoupledWing::Large(l) => &l.integ.model().nodes_x,
        }
    }

    pub fn hinge_node(&self) -> Option<usize> {
        match self {
            CoupledWing::Small(s) => s.integ.model().hinge.map(|h| h.node),
            CoupledWing::Large(l) => l.integ.model().hinge.map(|h| h.node),
        }
    }

    /// The smallest element mass ρA·ℓ_e [kg] (the contact acts on the vein locally).
    pub fn min_element_mass_kg(&self) -> f64 {
        match self {
            CoupledWing::Small(s) => s
                .integ
                .model()
                .elements
                .iter()
                .map(|e| e.rho_a * e.length)
                .fold(f64::INFINITY, f64::min),
            CoupledWing::Large(l) => l
                .integ
                .model()
                .elements
                .iter()
                .map(|e| e.rho_a * e.l0)
                .fold(f64::INFINITY, f64::min),
        }
    }

    /// Whether the contact force is explicit on the wing side (then the FE step is bounded by
    /// the contact stiffness).
    pub fn contact_is_explicit(&self) -> bool {
        matches!(self, CoupledWing::Small(_))
    }

    /// Node positions in the stroke plane [m]: of the current state (root at `root`), or of the
    /// predictor at the end of the coming substep of length h (root at `root`, then).
    pub fn node_positions(&mut self, root: &RootPose, predicted: bool, out: &mut Vec<[f64; 2]>) {
        out.clear();
        match self {
            CoupledWing::Small(s) => {
                if predicted {
                    s.integ.predict(&s.state, &mut s.q_pred, &mut s.v_pred);
                }
                let q = if predicted { &s.q_pred } else { &s.state.q };
                let m = s.integ.model();
                let (c, sn) = (root.angle.cos(), root.angle.sin());
                for (j, x) in m.nodes_x.iter().enumerate() {
                    let w = if j == 0 {
                        0.0
                    } else {
                        q[m.elements[j - 1].dofs[2]]
                    };
                    out.push([x * c - w * sn, x * sn + w * c]);
                }
            }
            CoupledWing::Large(l) => {
                let st = &l.state;
                let q = if predicted {
                    let h = l.integ.time_step();
                    for j in 0..st.q.len() {
                        l.q_pred[j] = st.q[j] + h * st.v[j] + 0.5 * h * h * st.a[j];
                    }
                    &l.q_pred
                } else {
                    &st.q
                };
                let m = l.integ.model();
                out.extend((0..m.nodes_x.len()).map(|j| {
                    let (x, y) = m.node_position(j, q);
                    [x, y]
                }));
            }
        }
    }

    /// Node positions in the root frame (along e_s(ψ), along e_w(ψ)) [m], for the viewer.
    pub fn nodes_in_root_frame(&self, psi: f64) -> Vec<[f64; 2]> {
        match self {
            CoupledWing::Small(s) => {
                let m = s.integ.model();
                (0..m.nodes_x.len())
                    .map(|j| {
                        let w = if j == 0 {
                            0.0
                        } else {
                            s.state.q[m.elements[j - 1].dofs[2]]
                        };
                        [m.nodes_x[j], w]
                    })
                    .collect()
            }
            CoupledWing::Large(l) => {
                let m = l.integ.model();
                let (c, sn) = (psi.cos(), psi.sin());
                (0..m.nodes_x.len())
                    .map(|j| {
                        let (x, y) = m.node_position(j, &l.state.q);
                        [x * c + y * sn, -x * sn + y * c]
                    })
                    .collect()
            }
        }
    }

    /// One FE substep t₀ → t₁ = t₀ + h under the contacts detected at the predicted configuration
    /// (call [`node_positions`](Self::node_positions) with `predicted` first) and an optional
    /// prescribed transverse force (x [m], F·e_w [N]). `root(t)` is the root's pose. Fills `out`
    /// with the forces of the contacts that push at the end of the substep and returns the
    /// contacts' work on the wing over the substep [J] (0 without energy tracking).
    #[allow(clippy::too_many_arguments)]
    pub fn substep(
        &mut self,
        plane: &StrokePlane,
        law: &ContactLaw,
        root: &dyn Fn(f64) -> RootPose,
        t0: f64,
        t1: f64,
        contacts: &[WingContact],
        prescribed: Option<(f64, f64)>,
        out: &mut Vec<ContactResult>,
    ) -> Result<f64> {
        out.clear();
        match self {
            CoupledWing::Small(s) => s.substep(plane, law, root, t0, t1, contacts, prescribed, out),
            CoupledWing::Large(l) => l.substep(plane, law, root, t1, contacts, prescribed, out),
        }
    }

    /// M_base and the peak bending stress (|σ| [Pa], x [m]) together (one pass over the
    /// elements).
    pub fn base_moment_and_peak_stress(&self) -> (f64, (f64, f64)) {
        match self {
            CoupledWing::Small(s) => {
                let m = s.integ.model();
                (m.base_moment(&s.state.q), m.peak_stress(&s.state.q))
            }
            CoupledWing::Large(l) => l.integ.base_moment_and_peak_stress(&l.state),
        }
    }

    /// Base reaction moment M_base = E₁I₁ κ(0⁺) [N m] (SPEC §6).
    pub fn base_moment(&self) -> f64 {
        match self {
            CoupledWing::Small(s) => s.integ.model().base_moment(&s.state.q),
            CoupledWing::Large(l) => l.integ.model().base_moment(&l.state.q, &l.state.frames),
        }
    }

    /// Clamp moment: the moment the root exerts on the wing about the stroke axis [N m].
    pub fn clamp_moment(&self) -> f64 {
        match self {
            CoupledWing::Small(s) => s.integ.clamp_moment(&s.state),
            CoupledWing::Large(l) => l.integ.clamp_moment(&l.state),
        }
    }

    /// Hinge angle θ = θ⁻ − θ⁺ [rad].
    pub fn hinge_angle(&self) -> f64 {
        match self {
            CoupledWing::Small(s) => s.integ.model().hinge_angle(&s.state.q),
            CoupledWing::Large(l) => l.integ.model().hinge_angle(&l.state.q),
        }
    }

    /// Hinge state code (0 intact, 1/2 buckled positive/negative).
    pub fn hinge_code(&self) -> u8 {
        match self {
            CoupledWing::Small(s) => s.state.hinge.code(),
            CoupledWing::Large(l) => l.state.hinge.code(),
        }
    }

    pub fn is_buckled(&self) -> bool {
        self.hinge_code() != 0
    }

    /// Tip displacement across the root's span direction, in the root frame [m].
    pub fn tip_deflection(&self, psi: f64) -> f64 {
        match self {
            CoupledWing::Small(s) => s.integ.model().tip_deflection(&s.state.q),
            CoupledWing::Large(l) => {
                let m = l.integ.model();
                let (x, y) = m.node_position(m.nodes_x.len() - 1, &l.state.q);
                -x * psi.sin() + y * psi.cos()
            }
        }
    }

    /// Newton iterations per FE step so far (1 for the small wing's single solve).
    pub fn newton_iterations_per_step(&self) -> f64 {
        match self {
            CoupledWing::Small(_) => 1.0,
            CoupledWing::Large(l) => {
                l.state.newton_iterations as f64 / (l.state.steps.max(1)) as f64
            }
        }
    }
}

impl SmallWing {
    #[allow(clippy::too_many_arguments)]
    fn substep(
        &mut self,
        plane: &StrokePlane,
        law: &ContactLaw,
        root: &dyn Fn(f64) -> RootPose,
        t0: f64,
        t1: f64,
        contacts: &[WingContact],
        prescribed: Option<(f64, f64)>,
        out: &mut Vec<ContactResult>,
    ) -> Result<f64> {
        let l = self.integ.model().params.total_length_m();
        let (r0, r1) = (root(t0), root(t1));
        let plane = &plane.translated(r1.offset_m);
        let omega = plane.axis * r1.rate;
        let (es, ew) = (plane.span_dir(r1.angle), plane.transverse_dir(r1.angle));
        self.contact_load.clear();
        for (i, c) in contacts.iter().enumerate() {
            let p_m = c.geom.point_wing / MM_PER_M;
            let x = (p_m - plane.root_m).dot(es).clamp(0.0, l);
            let stencil = PointStencil::at(self.integ.model(), x)?;
            let wdot = stencil.interpolate(&self.v_pred);
            let v_wing = omega.cross(p_m - plane.root_m) + ew * wdot + r1.velocity_m_s;
            let f = law.force(c.depth_at(t1), c.geom.normal, v_wing, c.v_obstacle);
            if f.normal_force > 0.0 {
                self.contact_load.push((stencil, f.on_wing.dot(ew)));
                out.push(ContactResult {
                    contact: i,
                    force: f,
                    x_m: x,
                    frame_velocity: omega.cross(c.geom.point_obstacle / MM_PER_M - plane.root_m)
                        + r1.velocity_m_s,
                });
            }
        }
        if let Some((x, fe)) = prescribed {
            let stencil = PointStencil::at(self.integ.model(), x.clamp(0.0, l))?;
            self.contact_load.push((stencil, fe));
        }
        let (acc0, acc1) = (r0.acc, r1.acc);
        // the inertial load's work, to separate the contact's share of the ledger
        let g_q0 = if self.track_energy {
            dot(&self.inertial_load, &self.state.q)
        } else {
            0.0
        };
        let inertial = &self.inertial_load;
        let cl = &self.contact_load;
        let mut load = |_t: f64, f: &mut [f64]| {
            for (fi, g) in f.iter_mut().zip(inertial) {
                *fi += acc1 * g;
            }
            for (s, fe) in cl {
                s.add(f, *fe);
            }
        };
        let w_before = self.state.energy.work_of_loads;
        self.integ.step(&mut self.state, &mut load);
        Ok(if self.track_energy {
            let w_inertial = 0.5 * (acc0 + acc1) * (dot(&self.inertial_load, &self.state.q) - g_q0);
            self.state.energy.work_of_loads - w_before - w_inertial
        } else {
            0.0
        })
    }
}

impl LargeWing {
    #[allow(clippy::too_many_arguments)]
    fn substep(
        &mut self,
        plane: &StrokePlane,
        law: &ContactLaw,
        root: &dyn Fn(f64) -> RootPose,
        t1: f64,
        contacts: &[WingContact],
        prescribed: Option<(f64, f64)>,
        out: &mut Vec<ContactResult>,
    ) -> Result<f64> {
        let m = self.integ.model();
        let l = m.params.total_length_m();
        let load = &mut self.load;
        load.law = *law;
        load.e = [plane.e1, plane.e2];
        load.frame_velocity = root(t1).velocity_m_s;
        load.contacts.clear();
        for (i, c) in contacts.iter().enumerate() {
            let g = &c.geom;
            let (a, b) = (g.segment, g.segment + 1);
            let xi = g.xi;
            let pa = m.node_position(a, &self.q_pred);
            let pb = m.node_position(b, &self.q_pred);
            let n = g.normal;
            load.contacts.push(LinearContact {
                contact: i,
                nodes: [a, b],
                uw: [m.node_uw[a], m.node_uw[b]],
                weights: [1.0 - xi, xi],
                normal: n,
                normal_in_plane: [n.dot(plane.e1), n.dot(plane.e2)],
                centre_pred: [(1.0 - xi) * pa.0 + xi * pb.0, (1.0 - xi) * pa.1 + xi * pb.1],
                depth_pred_m: c.depth_at(t1),
                v_obstacle: c.v_obstacle,
                x_m: (1.0 - xi) * m.nodes_x[a] + xi * m.nodes_x[b],
            });
        }
        load.prescribed = match prescribed {
            Some((x, fe)) => {
                let (e, xi) = m.locate(x.clamp(0.0, l)).expect("x clamped to the wing");
                let dir = plane.transverse_dir(root(t1).angle);
                Some(PrescribedPoint {
                    uw: [m.node_uw[e], m.node_uw[e + 1]],
                    weights: [1.0 - xi, xi],
                    force: [fe * dir.dot(plane.e1), fe * dir.dot(plane.e2)],
                })
            }
            None => None,
        };
        let root_fn = |t: f64| {
            let r = root(t);
            [r.angle, r.rate, r.acc]
        };
        if self.track_energy {
            self.q_before.copy_from_slice(&self.state.q);
        }
        self.integ
            .step(&mut self.state, &root_fn, &mut self.load)
            .map_err(|e| {
                Error::Other(format!(
                    "{e} (in contact with {} obstacles)",
                    contacts.len()
                ))
            })?;
        // the forces at the accepted state
        let st = &self.state;
        self.f_now.iter_mut().for_each(|x| *x = 0.0);
        let m = self.integ.model();
        self.load.results.clear();
        self.load.record = true;
        self.load.add(t1, m, &st.q, &st.v, &mut self.f_now, None);
        self.load.record = false;
        out.extend(self.load.results.iter().copied());
        let mut work = 0.0;
        if self.track_energy {
            for j in 0..st.q.len() {
                work += 0.5 * (self.f_prev[j] + self.f_now[j]) * (st.q[j] - self.q_before[j]);
            }
        }
        std::mem::swap(&mut self.f_prev, &mut self.f_now);
        Ok(work)
    }
}

/// A contact on the large wing for one substep: the material point at ξ on the segment between
/// two nodes, its gap linearised about the prediction, δ(q) = δ_pred + n·(c(q) − c_pred).
#[derive(Debug, Clone, Copy)]
struct LinearContact {
    contact: usize,
    nodes: [usize; 2],
    uw: [[usize; 2]; 2],
    weights: [f64; 2],
    /// From the wing into the obstacle (world).
    normal: Vector,
    normal_in_plane: [f64; 2],
    centre_pred: [f64; 2],
    depth_pred_m: f64,
    v_obstacle: Vector,
    x_m: f64,
}

#[derive(Debug, Clone, Copy)]
struct PrescribedPoint {
    uw: [[usize; 2]; 2],
    weights: [f64; 2],
    force: [f64; 2],
}

/// The contacts of one substep as a state-dependent load of the large wing.
#[derive(Debug, Clone)]
struct SegmentContacts {
    law: ContactLaw,
    e: [Vector; 2],
    /// The body's velocity [m/s]: the plane's coordinates move with it.
    frame_velocity: Vector,
    contacts: Vec<LinearContact>,
    prescribed: Option<PrescribedPoint>,
    record: bool,
    results: Vec<ContactResult>,
}

impl Default for SegmentContacts {
    fn default() -> Self {
        SegmentContacts {
            law: ContactLaw {
                stiffness_n_per_m: 0.0,
                damping_ns_per_m: 0.0,
                friction: 0.0,
                slip_velocity_m_s: 1e-3,
            },
            e: [Vector::X, Vector::Y],
            frame_velocity: Vector::ZERO,
            contacts: vec![],
            prescribed: None,
            record: false,
            results: vec![],
        }
    }
}

impl LargeLoad for SegmentContacts {
    fn add(
        &mut self,
        _t: f64,
        m: &CorotModel,
        q: &[f64],
        v: &[f64],
        f: &mut [f64],
        mut jac: Option<(&mut Band5Full, f64, f64)>,
    ) {
        let [e1, e2] = self.e;
        if let Some(p) = &self.prescribed {
            for (uw, w) in p.uw.iter().zip(p.weights) {
                f[uw[0]] += w * p.force[0];
                f[uw[1]] += w * p.force[1];
            }
        }
        let law = self.law;
        for c in &self.contacts {
            let [wa, wb] = c.weights;
            let [ua, ub] = c.uw;
            // the material point's position and velocity in the plane
            let (pa, pb) = (
                m.node_position(c.nodes[0], q),
                m.node_position(c.nodes[1], q),
            );
            let cx = wa * pa.0 + wb * pb.0;
            let cy = wa * pa.1 + wb * pb.1;
            let np = c.normal_in_plane;
            let depth =
                c.depth_pred_m + np[0] * (cx - c.centre_pred[0]) + np[1] * (cy - c.centre_pred[1]);
            if depth <= 0.0 {
                continue;
            }
            let vw = [wa * v[ua[0]] + wb * v[ub[0]], wa * v[ua[1]] + wb * v[ub[1]]];
            let v_wing = e1 * vw[0] + e2 * vw[1] + self.frame_velocity;
            let fc = law.force(depth, c.normal, v_wing, c.v_obstacle);
            if fc.normal_force <= 0.0 {
                continue;
            }
            let fp = [fc.on_wing.dot(e1), fc.on_wing.dot(e2)];
            for (uw, w) in c.uw.iter().zip(c.weights) {
                f[uw[0]] += w * fp[0];
                f[uw[1]] += w * fp[1];
            }
            if self.record {
                self.results.push(ContactResult {
                    contact: c.contact,
                    force: fc,
                    x_m: c.x_m,
                    frame_velocity: self.frame_velocity,
                });
            }
            if let Some((jm, cq, cv)) = jac.as_mut() {
                // F = −n F_n − μF_n v_t/s, s = √(|v_t|² + v_s²), F_n = kδ + c δ̇:
                // ∂F/∂c = g k nᵀ, ∂F/∂v = g c nᵀ − μF_n (P/s − v_t v_tᵀ/s³), g = −n − μ v_t/s
                let n = c.normal;
                let v_rel = v_wing - c.v_obstacle;
                let vt = v_rel - n * v_rel.dot(n);
                let s = (vt.length_squared() + law.slip_velocity_m_s.powi(2)).sqrt();
                let g = -n - vt * (law.friction / s);
                let g2 = [g.dot(e1), g.dot(e2)];
                let fric = |a: Vector, b: Vector| {
                    let pab = a.dot(b) - a.dot(n) * b.dot(n);
                    -law.friction
                        * fc.normal_force
                        * (pab / s - a.dot(vt) * b.dot(vt) / (s * s * s))
                };
                let ev = [e1, e2];
                let mut blk = [[0.0; 2]; 2];
                for (al, row) in blk.iter_mut().enumerate() {
                    for (be, x) in row.iter_mut().enumerate() {
                        let dq = law.stiffness_n_per_m * g2[al] * np[be];
                        let dv = law.damping_ns_per_m * g2[al] * np[be] + fric(ev[al], ev[be]);
                        *x = -(*cq * dq + *cv * dv);
                    }
                }
                // the whole block, friction's non-symmetric part included
                let dofs = [ua[0], ua[1], ub[0], ub[1]];
                let wts = [wa, wa, wb, wb];
                for p in 0..4 {
                    for r in 0..4 {
                        jm.add(dofs[p], dofs[r], wts[p] * wts[r] * blk[p % 2][r % 2]);
                    }
                }
            }
        }
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}
