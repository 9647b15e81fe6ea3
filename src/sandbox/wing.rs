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

/// Newton tolerance of an implicit wing in scenes, on the residual relative to the largest
/// force term (the studies use 1e-8): on single-stem it changes strike impulses, peak moments
/// and stresses by less than 1e-8 relative against 1e-8, for 1.8 instead of 2.8 iterations per
/// step.
pub const SANDBOX_NEWTON_TOLERANCE: f64 = 1e-6;

/// The FE wing of a sandbox: its formulation and state.
#[derive(Debug)]
pub struct CoupledWing {
    pub form: Box<dyn Formulation>,
    pub data: WingData,
    load: ContactLoad,
    /// The loads of the last substep (the contact and prescribed forces).
    pub results: Vec<ContactResult>,
}

impl CoupledWing {
    /// The wing at rest in the root frame at t = 0 (the root may already be turning: then an
    /// inertial-frame wing turns rigidly with it).
    pub fn new(
        wing: &WingParams,
        case: WingCase,
        damping_ratio: f64,
        deflection: Deflection,
        h_fe: f64,
        track_energy: bool,
        root0: RootPose,
    ) -> Result<Self> {
        let spec = FormulationSpec {
            damping: crate::fe::DampingSpec::ModalRatio {
                zeta: damping_ratio,
                recompute_on_buckle: false,
            },
            track_energy,
            newton_tolerance: Some(SANDBOX_NEWTON_TOLERANCE),
            ..FormulationSpec::new(wing, case, h_fe)
        };
        let form = formulation::build(deflection, wing, &spec)?;
        let mut load = ContactLoad::default();
        let data = form.rest_state(root0.fe(), &mut load)?;
        Ok(CoupledWing {
            form,
            data,
            load,
            results: vec![],
        })
    }

    pub fn deflection(&self) -> Deflection {
        self.form.info().deflection
    }

    /// The same wing and state with another Newton tolerance (an implicit formulation; see
    /// [`SANDBOX_NEWTON_TOLERANCE`]).
    pub fn set_newton_tolerance(
        &mut self,
        wing: &WingParams,
        case: WingCase,
        damping_ratio: f64,
        tolerance: f64,
    ) -> Result<()> {
        let spec = FormulationSpec {
            damping: crate::fe::DampingSpec::ModalRatio {
                zeta: damping_ratio,
                recompute_on_buckle: false,
            },
            newton_tolerance: Some(tolerance),
            ..FormulationSpec::new(wing, case, self.form.time_step())
        };
        self.form = formulation::build(self.deflection(), wing, &spec)?;
        Ok(())
    }

    /// Material coordinates of the nodes [m].
    pub fn nodes_x(&self) -> &[f64] {
        &self.form.mesh().nodes_x
    }

    pub fn hinge_node(&self) -> Option<usize> {
        self.form.mesh().hinge_node
    }

    /// The smallest element mass ρA·ℓ_e [kg] (the contact acts on the vein locally).
    pub fn min_element_mass_kg(&self) -> f64 {
        self.form.mesh().min_element_mass_kg()
    }

    /// Whether the contact force is explicit on the wing side (then the FE step is bounded by
    /// the contact stiffness).
    pub fn contact_is_explicit(&self) -> bool {
        self.form.info().explicit_loads
    }

    /// Node positions in the wing frame [m]: of the current state (root at `root`), or of the
    /// predictor at the end of the coming substep (root at `root`, then).
    pub fn node_positions(&mut self, root: &RootPose, predicted: bool, out: &mut Vec<[f64; 3]>) {
        self.form
            .node_positions(&mut self.data, &root.fe(), predicted, out);
    }

    /// Node positions in the root frame (along e_s(ψ), along e_w(ψ)) [m], for the viewer.
    pub fn nodes_in_root_frame(&self, root: &RootPose) -> Vec<[f64; 2]> {
        self.form
            .root_frame_node_positions(&self.data, &root.fe())
            .iter()
            .map(|p| [p[0], p[1]])
            .collect()
    }

    /// One FE substep to t₁ under the contacts detected at the predicted configuration (call
    /// [`node_positions`](Self::node_positions) with `predicted` first, into `predicted_nodes`)
    /// and an optional prescribed transverse force (x [m], F·e_w [N]). `root(t)` is the root's
    /// pose. Fills `results` with the forces of the contacts that push at the end of the
    /// substep and returns the contacts' work on the wing over the substep [J] (0 without
    /// energy tracking).
    #[allow(clippy::too_many_arguments)]
    pub fn substep(
        &mut self,
        plane: &StrokePlane,
        law: &ContactLaw,
        root: &dyn Fn(f64) -> RootPose,
        t1: f64,
        contacts: &[WingContact],
        predicted_nodes: &[[f64; 3]],
        prescribed: Option<(f64, f64)>,
    ) -> Result<f64> {
        let r1 = root(t1);
        let mesh = self.form.mesh();
        let explicit = self.form.info().explicit_loads;
        let rotating = self.form.info().transverse_only;
        let load = &mut self.load;
        load.law = *law;
        load.plane = *plane;
        load.frame_velocity = r1.velocity_m_s;
        load.omega = if rotating {
            plane.axis * r1.rate
        } else {
            Vector::ZERO
        };
        load.root_m = plane.root_m + r1.offset_m;
        load.linearised = !explicit;
        load.contacts.clear();
        for (i, c) in contacts.iter().enumerate() {
            let g = &c.geom;
            let (a, b) = (g.segment, g.segment + 1);
            let xi = g.xi;
            let (pa, pb) = (predicted_nodes[a], predicted_nodes[b]);
            let n = plane.components(g.normal);
            load.contacts.push(LinearContact {
                contact: i,
                point: VeinPoint { segment: a, xi },
                normal: g.normal,
                normal_wing: n,
                centre_pred: [
                    (1.0 - xi) * pa[0] + xi * pb[0],
                    (1.0 - xi) * pa[1] + xi * pb[1],
                    (1.0 - xi) * pa[2] + xi * pb[2],
                ],
                depth_pred_m: c.depth_at(t1),
                v_obstacle: c.v_obstacle,
                point_obstacle_m: g.point_obstacle / MM_PER_M,
                x_m: mesh.x_of(VeinPoint { segment: a, xi }),
            });
        }
        load.prescribed = prescribed.map(|(x, fe)| {
            let dir = plane.components(plane.transverse_dir(r1.angle));
            (mesh.point_at(x), [fe * dir[0], fe * dir[1], fe * dir[2]])
        });
        let root_fe = |t: f64| root(t).fe();
        self.form
            .step(&mut self.data, &root_fe, &mut self.load)
            .map_err(|e| {
                Error::Other(format!(
                    "{e} (in contact with {} obstacles)",
                    contacts.len()
                ))
            })?;
        // the forces of the last evaluation: at the accepted state
        std::mem::swap(&mut self.results, &mut self.load.results);
        Ok(self.form.last_step_load_work(&self.data))
    }

    /// M_base and the peak bending stress (|σ| [Pa], x [m]) together.
    pub fn base_moment_and_peak_stress(&self) -> (f64, (f64, f64)) {
        self.form.base_moment_and_peak_stress(&self.data)
    }

    /// Base reaction moment M_base = E₁I₁ κ(0⁺) [N m].
    pub fn base_moment(&self) -> f64 {
        self.form.base_moment(&self.data)
    }

    /// Clamp moment: the moment the root exerts on the wing about the stroke axis [N m].
    pub fn clamp_moment(&self) -> f64 {
        self.form.clamp_moment(&self.data)
    }

    /// Hinge angle θ = θ⁻ − θ⁺ [rad].
    pub fn hinge_angle(&self) -> f64 {
        self.form.hinge_angle(&self.data)
    }

    /// Hinge state code (0 intact, 1 buckled).
    pub fn hinge_code(&self) -> u8 {
        self.form.hinge_state(&self.data).code()
    }

    pub fn is_buckled(&self) -> bool {
        self.hinge_code() != 0
    }

    /// Tip displacement across the root's span direction, in the root frame [m].
    pub fn tip_deflection(&self, root: &RootPose) -> f64 {
        self.form.tip_displacement(&self.data, &root.fe())[1]
    }

    /// Newton iterations per FE step so far (1 for a single linear solve).
    pub fn newton_iterations_per_step(&self) -> f64 {
        self.form.newton_iterations_per_step(&self.data)
    }

    /// (energy the hinge snaps took, energy they were set to take but could not) [J].
    pub fn snap_energies(&self) -> (f64, f64) {
        let e = self.form.energies(&self.data);
        (e.snap_dissipation, e.snap_shortfall)
    }

    /// Where the run has left the range in which the formulation is honest.
    pub fn range_warnings(
        &self,
        max_tip_deflection_m: f64,
        max_hinge_angle_rad: f64,
    ) -> Vec<String> {
        self.form
            .range_warnings(max_tip_deflection_m, max_hinge_angle_rad)
    }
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

/// The contacts (and a prescribed force) of one substep as a load of the wing.
#[derive(Debug, Clone)]
struct ContactLoad {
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
