//! The sandbox's FE wing: a formulation of the seam (`crate::fe::formulation`) and its state,
//! posed in the scene's stroke plane, loaded by the detected contacts.
//!
//! Each contact enters the substep as a load on a vein point (the segment and the place on it
//! where parry found it). An implicit formulation (Newton) takes its force with its tangent, its
//! gap linearised about the detection at the predicted configuration (normal and material point
//! fixed over the substep, obstacle side explicit); an explicit one takes the force at the
//! predictor.

use super::contact::{ContactForce, ContactGeom, ContactLaw};
use super::units::*;
use crate::error::{Error, Result};
use crate::fe::formulation::{self, Formulation, Load, LoadContext, VeinPoint};
use crate::fe::{Deflection, FormulationSpec, WingCase, WingData, WingParams};
use rapier3d_f64::prelude::*;

/// The stroke plane in the world (SI): the root, e₁ = span direction at zero stroke angle,
/// e₂ = axis × e₁, and the stroke axis. A point (p₁, p₂, p₃) of the wing frame is
/// root + p₁e₁ + p₂e₂ + p₃·axis.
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
    /// A wing-frame point [m] in the Rapier world [mm].
    #[inline]
    pub fn world_mm(&self, p: [f64; 3]) -> Vector {
        let mut w = self.root_m + self.e1 * p[0] + self.e2 * p[1];
        if p[2] != 0.0 {
            w += self.axis * p[2];
        }
        w * MM_PER_M
    }
    /// A world vector in wing-frame components.
    #[inline]
    pub fn components(&self, v: Vector) -> [f64; 3] {
        [v.dot(self.e1), v.dot(self.e2), v.dot(self.axis)]
    }
    /// A wing-frame vector in the world.
    #[inline]
    pub fn vector(&self, c: [f64; 3]) -> Vector {
        let v = self.e1 * c[0] + self.e2 * c[1];
        if c[2] != 0.0 {
            v + self.axis * c[2]
        } else {
            v
        }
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
/// [rad/s] and acceleration [rad/s²], and the body's displacement from its start [m] and
/// velocity [m/s] (a body in flight).
#[derive(Debug, Clone, Copy, Default)]
pub struct RootPose {
    pub angle: f64,
    pub rate: f64,
    pub acc: f64,
    pub offset_m: Vector,
    pub velocity_m_s: Vector,
}

impl RootPose {
    /// The rotation the FE wing sees.
    pub fn fe(&self) -> formulation::RootPose {
        formulation::RootPose {
            angle: self.angle,
            rate: self.rate,
            acc: self.acc,
        }
    }
}

/// A detected contact handed to the wing: parry's geometry [mm] with the obstacle at its pose
/// at `obstacle_time_s`, and the obstacle point's velocity [m/s] (from Rapier, held over the
/// coupled step: the obstacle moves on at it until the next Rapier step).
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize)]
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
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize)]
pub struct ContactResult {
    pub contact: usize,
    pub force: ContactForce,
    pub x_m: f64,
    pub frame_velocity: Vector,
}

/// Newton tolerance of an implicit wing in scenes, on the residual relative to the largest
/// force term (the studies use 1e-8): on single-stem it changes strike impulses, peak moments
/// and stresses by less than 1e-8 relative against 1e-8, for 1.8 instead of 2.8 iterations per
/// step.
pub const SANDBOX_NEWTON_TOLERANCE: f64 = 1e-6;

/// HHT-α of an implicit wing in scenes (`time.hht_alpha`): the trapezoidal rule (α = 0) keeps
/// forever the period-2 oscillation of q̇ and q̈ that each contact onset or release starts in the
/// stiffly damped section rotations (its amplification tends to −1 as λh → −∞); over hundreds of
/// wingbeats it grows until its inertia dominates Newton's residual scale and the run breaks
/// (docs §5.3). α = 0.01 takes it to −α/(1−α) per step and changes strikes by about 1e-5.
pub const SANDBOX_HHT_ALPHA: f64 = 0.01;

/// The formulation of a scene's wing (the model's part of the sandbox's FE wing), with the
/// scene's `[time]` Newton tolerance and HHT-α.
pub fn formulation_of(
    wing: &WingParams,
    case: WingCase,
    damping_ratio: f64,
    deflection: Deflection,
    h_fe: f64,
    track_energy: bool,
    time: &super::scene::TimeSpec,
) -> Result<Box<dyn Formulation>> {
    let spec = FormulationSpec {
        damping: crate::fe::DampingSpec::ModalRatio {
            zeta: damping_ratio,
            recompute_on_buckle: false,
        },
        track_energy,
        newton_tolerance: Some(time.newton_tolerance),
        hht_alpha: time.hht_alpha,
        ..FormulationSpec::new(wing, case, h_fe)
    };
    formulation::build(deflection, wing, &spec)
}

/// The sandbox's FE wing read through its formulation: the outputs the run needs.
#[derive(Clone, Copy)]
pub struct WingView<'a> {
    pub form: &'a dyn Formulation,
    pub data: &'a WingData,
}

impl WingView<'_> {
    /// M_base and the peak bending stress (|σ| [Pa], x [m]) together.
    pub fn base_moment_and_peak_stress(&self) -> (f64, (f64, f64)) {
        self.form.base_moment_and_peak_stress(self.data)
    }
    /// Base reaction moment M_base = E₁I₁ κ(0⁺) [N m].
    pub fn base_moment(&self) -> f64 {
        self.form.base_moment(self.data)
    }
    /// Clamp moment: the moment the root exerts on the wing about the stroke axis [N m].
    pub fn clamp_moment(&self) -> f64 {
        self.form.clamp_moment(self.data)
    }
    /// Hinge angle θ = θ⁻ − θ⁺ [rad].
    pub fn hinge_angle(&self) -> f64 {
        self.form.hinge_angle(self.data)
    }
    /// Hinge state code (0 intact, 1 buckled).
    pub fn hinge_code(&self) -> u8 {
        self.form.hinge_state(self.data).code()
    }
    pub fn is_buckled(&self) -> bool {
        self.hinge_code() != 0
    }
    /// Tip displacement across the root's span direction, in the root frame [m].
    pub fn tip_deflection(&self, root: &RootPose) -> f64 {
        self.form.tip_displacement(self.data, &root.fe())[1]
    }
    /// Node positions in the root frame (along e_s(ψ), along e_w(ψ)) [m], for the viewer.
    pub fn nodes_in_root_frame(&self, root: &RootPose) -> Vec<[f64; 2]> {
        self.form
            .root_frame_node_positions(self.data, &root.fe())
            .iter()
            .map(|p| [p[0], p[1]])
            .collect()
    }
    /// Newton iterations per FE step so far (1 for a single linear solve).
    pub fn newton_iterations_per_step(&self) -> f64 {
        self.form.newton_iterations_per_step(self.data)
    }
    /// (energy the hinge snaps took, energy they were set to take but could not) [J].
    pub fn snap_energies(&self) -> (f64, f64) {
        let e = self.form.energies(self.data);
        (e.snap_dissipation, e.snap_shortfall)
    }
}

/// What one FE substep is given: the stroke plane, the contact law, the root's pose, the end
/// time, the contacts detected at the predicted configuration (whose node positions are
/// `predicted_nodes`) and an optional prescribed transverse force (x [m], F·e_w [N]).
pub struct SubstepInput<'a> {
    pub plane: &'a StrokePlane,
    pub law: &'a ContactLaw,
    pub root: &'a dyn Fn(f64) -> RootPose,
    pub t1: f64,
    pub contacts: &'a [WingContact],
    pub predicted_nodes: &'a [[f64; 3]],
    pub prescribed: Option<(f64, f64)>,
}

/// One FE substep under the contacts; fills `results` with the forces of the contacts that push
/// at its end and returns their work on the wing over it [J] (0 without energy tracking).
pub fn substep(
    form: &dyn Formulation,
    data: &mut WingData,
    load: &mut ContactLoad,
    results: &mut Vec<ContactResult>,
    input: &SubstepInput,
) -> Result<f64> {
    load.prepare(form, input);
    let root_fe = |t: f64| (input.root)(t).fe();
    form.step(data, &root_fe, load).map_err(|mut e| {
        if let Error::NewtonFailed { remedy, .. } = &mut e {
            remedy.push_str(&format!(
                " (in contact with {} obstacles)",
                input.contacts.len()
            ));
        }
        e
    })?;
    // the forces of the last evaluation: at the accepted state
    std::mem::swap(results, &mut load.results);
    Ok(form.last_step_load_work(data))
}

/// A contact for one substep: the vein point parry found, its gap linearised about the
/// prediction, δ(q) = δ_pred + n·(c(q) − c_pred) (an implicit wing), or δ_pred (explicit).
#[derive(Debug, Clone, Copy)]
struct LinearContact {
    contact: usize,
    point: VeinPoint,
    /// From the wing into the obstacle (world, and in the wing frame).
    normal: Vector,
    normal_wing: [f64; 3],
    centre_pred: [f64; 3],
    depth_pred_m: f64,
    v_obstacle: Vector,
    point_obstacle_m: Vector,
    x_m: f64,
}

/// The contacts (and a prescribed force) of one substep as a load of the wing (scratch of the
/// sandbox's workspace).
#[derive(Debug, Clone)]
pub struct ContactLoad {
    law: ContactLaw,
    plane: StrokePlane,
    /// The body's velocity [m/s]: the wing frame moves with it.
    frame_velocity: Vector,
    /// The frame's rotation [rad/s] and its centre [m] when the wing's ledger turns with the
    /// root (a rotating-frame formulation).
    omega: Vector,
    root_m: Vector,
    linearised: bool,
    contacts: Vec<LinearContact>,
    prescribed: Option<(VeinPoint, [f64; 3])>,
    results: Vec<ContactResult>,
}

impl Default for ContactLoad {
    fn default() -> Self {
        ContactLoad {
            law: ContactLaw {
                stiffness_n_per_m: 0.0,
                damping_ns_per_m: 0.0,
                friction: 0.0,
                slip_velocity_m_s: 1e-3,
            },
            plane: StrokePlane {
                root_m: Vector::ZERO,
                e1: Vector::X,
                e2: Vector::Y,
                axis: Vector::Z,
            },
            frame_velocity: Vector::ZERO,
            omega: Vector::ZERO,
            root_m: Vector::ZERO,
            linearised: true,
            contacts: vec![],
            prescribed: None,
            results: vec![],
        }
    }
}

impl ContactLoad {
    /// The substep's contacts, linearised about the prediction where the formulation is
    /// implicit.
    fn prepare(&mut self, form: &dyn Formulation, input: &SubstepInput) {
        let plane = input.plane;
        let r1 = (input.root)(input.t1);
        let mesh = form.mesh();
        let explicit = form.info().explicit_loads;
        let rotating = form.info().transverse_only;
        self.law = *input.law;
        self.plane = *plane;
        self.frame_velocity = r1.velocity_m_s;
        self.omega = if rotating {
            plane.axis * r1.rate
        } else {
            Vector::ZERO
        };
        self.root_m = plane.root_m + r1.offset_m;
        self.linearised = !explicit;
        self.contacts.clear();
        for (i, c) in input.contacts.iter().enumerate() {
            let g = &c.geom;
            let (a, b) = (g.segment, g.segment + 1);
            let xi = g.xi;
            let (pa, pb) = (input.predicted_nodes[a], input.predicted_nodes[b]);
            let point = VeinPoint { segment: a, xi };
            self.contacts.push(LinearContact {
                contact: i,
                point,
                normal: g.normal,
                normal_wing: plane.components(g.normal),
                centre_pred: [
                    (1.0 - xi) * pa[0] + xi * pb[0],
                    (1.0 - xi) * pa[1] + xi * pb[1],
                    (1.0 - xi) * pa[2] + xi * pb[2],
                ],
                depth_pred_m: c.depth_at(input.t1),
                v_obstacle: c.v_obstacle,
                point_obstacle_m: g.point_obstacle / MM_PER_M,
                x_m: mesh.x_of(point),
            });
        }
        self.prescribed = input.prescribed.map(|(x, fe)| {
            let dir = plane.components(plane.transverse_dir(r1.angle));
            (mesh.point_at(x), [fe * dir[0], fe * dir[1], fe * dir[2]])
        });
    }
}

impl Load for ContactLoad {
    fn add(&mut self, ctx: &mut dyn LoadContext) {
        self.results.clear();
        if let Some((p, f)) = self.prescribed {
            ctx.add_force(p, f);
        }
        let law = self.law;
        let plane = self.plane;
        for c in &self.contacts {
            let pk = ctx.point(c.point);
            let np = c.normal_wing;
            let depth = if self.linearised {
                let x = pk.position;
                c.depth_pred_m
                    + np[0] * (x[0] - c.centre_pred[0])
                    + np[1] * (x[1] - c.centre_pred[1])
                    + np[2] * (x[2] - c.centre_pred[2])
            } else {
                c.depth_pred_m
            };
            if depth <= 0.0 {
                continue;
            }
            let v_wing = plane.vector(pk.velocity) + self.frame_velocity;
            let fc = law.force(depth, c.normal, v_wing, c.v_obstacle);
            if fc.normal_force <= 0.0 {
                continue;
            }
            ctx.add_force(c.point, plane.components(fc.on_wing));
            self.results.push(ContactResult {
                contact: c.contact,
                force: fc,
                x_m: c.x_m,
                frame_velocity: self.omega.cross(c.point_obstacle_m - self.root_m)
                    + self.frame_velocity,
            });
            if ctx.wants_tangent() {
                let (dfdx, dfdv) = contact_tangent(&law, &plane, c, v_wing, &fc);
                ctx.add_tangent(c.point, &dfdx, &dfdv);
            }
        }
    }
}

/// The tangent of the penalty force in the wing frame: with F = −n F_n − μF_n v_t/s,
/// s = √(|v_t|² + v_s²), F_n = kδ + c δ̇: ∂F/∂x = g k nᵀ, ∂F/∂v = g c nᵀ − μF_n (P/s − v_t v_tᵀ/s³),
/// g = −n − μ v_t/s.
fn contact_tangent(
    law: &ContactLaw,
    plane: &StrokePlane,
    c: &LinearContact,
    v_wing: Vector,
    fc: &ContactForce,
) -> ([[f64; 3]; 3], [[f64; 3]; 3]) {
    let n = c.normal;
    let np = c.normal_wing;
    let v_rel = v_wing - c.v_obstacle;
    let vt = v_rel - n * v_rel.dot(n);
    let s = (vt.length_squared() + law.slip_velocity_m_s.powi(2)).sqrt();
    let g = -n - vt * (law.friction / s);
    let g3 = plane.components(g);
    let fric = |a: Vector, b: Vector| {
        let pab = a.dot(b) - a.dot(n) * b.dot(n);
        -law.friction * fc.normal_force * (pab / s - a.dot(vt) * b.dot(vt) / (s * s * s))
    };
    let ev = [plane.e1, plane.e2, plane.axis];
    let mut dfdx = [[0.0; 3]; 3];
    let mut dfdv = [[0.0; 3]; 3];
    for al in 0..3 {
        for be in 0..3 {
            dfdx[al][be] = law.stiffness_n_per_m * g3[al] * np[be];
            dfdv[al][be] = law.damping_ns_per_m * g3[al] * np[be] + fric(ev[al], ev[be]);
        }
    }
    (dfdx, dfdv)
}
