//! The sandbox's FE wing: a formulation of the seam (`crate::fe::formulation`) and its state,
//! posed in the scene's stroke plane, loaded by the detected contacts.
//!
//! Each (element, obstacle) pair within reach enters the substep as a line contact
//! (`crate::fe::line_contact`): its penetration interval and traction found with parry at each
//! evaluation of the load, so an implicit formulation (Newton) takes the exact law and its
//! tangent at every iterate, an explicit one the law at the predictor; the obstacle side is
//! explicit (its colliders move on at their velocities over the coupled step).

use super::contact::{ContactPair, PairSurface};
use super::units::*;
use super::world::ObstacleWorld;
use crate::error::{Error, Result};
use crate::fe::formulation::{self, Formulation, Load, LoadContext, VeinPoint};
use crate::fe::line_contact::{add_element_contact, LineLaw};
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
    /// The plane turned about its axis by `heading` (e₁ towards e₂), then tipped about the new
    /// e₁ by the inclination β so that e₂ descends: axis' = cos β·axis + sin β·e₂ [rad].
    pub fn turned(&self, heading: f64, beta: f64) -> StrokePlane {
        let (ch, sh) = (heading.cos(), heading.sin());
        let e1 = self.e1 * ch + self.e2 * sh;
        let e2 = self.axis.cross(e1);
        let (cb, sb) = (beta.cos(), beta.sin());
        StrokePlane {
            root_m: self.root_m,
            e1,
            e2: e2 * cb - self.axis * sb,
            axis: self.axis * cb + e2 * sb,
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
    /// P = [e₁ e₂ axis] (columns): wing-frame components to world.
    pub fn matrix(&self) -> [[f64; 3]; 3] {
        let cols = [self.e1, self.e2, self.axis].map(|v| v.to_array());
        std::array::from_fn(|i| std::array::from_fn(|j| cols[j][i]))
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

/// The root at one instant: its rotation as the FE wing sees it (total angle ψ about the stroke
/// axis, stroke + body, with its rate and acceleration; a 3D stroke's deviation and pitch), and
/// the body's displacement from its start [m] and velocity [m/s] (a body in flight).
#[derive(Debug, Clone, Copy, Default)]
pub struct RootPose {
    pub rotation: formulation::RootPose,
    pub offset_m: Vector,
    pub velocity_m_s: Vector,
}

impl RootPose {
    /// The rotation the FE wing sees.
    pub fn fe(&self) -> formulation::RootPose {
        self.rotation
    }
    /// The root frame's axis `local` (root-frame components) in the world.
    pub fn axis_in(&self, plane: &StrokePlane, local: [f64; 3]) -> Vector {
        let fe = self.rotation;
        if fe.is_planar() {
            let (c, s) = (fe.angle.cos(), fe.angle.sin());
            plane.vector([
                c * local[0] - s * local[1],
                s * local[0] + c * local[1],
                local[2],
            ])
        } else {
            let r = fe.attitude().rotation;
            plane.vector(crate::fe::rotation::mat_vec(&r, local))
        }
    }
    /// Across the span in the stroke plane, e_w = R·e_y (planar: axis × e_s(ψ)).
    pub fn transverse_dir(&self, plane: &StrokePlane) -> Vector {
        self.axis_in(plane, [0.0, 1.0, 0.0])
    }
    /// The membrane's chord direction of the root, R·(−e_z) (−axis without pitch).
    pub fn chord_dir(&self, plane: &StrokePlane) -> Vector {
        self.axis_in(plane, [0.0, 0.0, -1.0])
    }
}

/// A pair within reach handed to the wing: its colliders at their poses of `obstacle_time_s`
/// (each moving on at its body's velocity until the next Rapier step).
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize)]
pub struct WingContact {
    pub pair: ContactPair,
    pub obstacle_time_s: f64,
}

/// The force of one pair's line contact at the end of the substep (SI).
#[derive(Debug, Clone, Copy, Default, serde::Serialize, serde::Deserialize)]
pub struct ContactForce {
    /// Force on the wing [N] (the obstacle gets the opposite).
    pub on_wing: Vector,
    pub normal_force: f64,
    /// The deepest penetration [m].
    pub depth_m: f64,
    /// Friction's and the normal damper's dissipation rates [W], and the penalty's energy [J].
    pub friction_power: f64,
    pub damping_power: f64,
    pub penalty_energy: f64,
}

/// A pair's contact at the end of the substep: its force, where it acts along the span [m]
/// and on the obstacle (world, mm, force-weighted), the collider carrying most of it, and the
/// velocity of the frame the wing's energy ledger is kept in, at that point [m/s].
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize)]
pub struct ContactResult {
    pub contact: usize,
    pub force: ContactForce,
    pub x_m: f64,
    pub point_obstacle_mm: Vector,
    pub collider: ColliderHandle,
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

/// What one FE substep is given: the obstacles, the stroke plane, the contact law, the wing's
/// proxies (vein radius, membrane chord and its direction, mm), the root's pose, the end time,
/// the pairs within reach and an optional prescribed transverse force (x [m], F·e_w [N]).
pub struct SubstepInput<'a> {
    pub world: &'a ObstacleWorld,
    pub plane: &'a StrokePlane,
    pub law: &'a LineLaw,
    pub proxy: (f64, f64, Vector),
    pub root: &'a dyn Fn(f64) -> RootPose,
    /// The substep ends at t1 and is h long [s] (the formulation's step, or a division's).
    pub t1: f64,
    pub h: f64,
    pub contacts: &'a [WingContact],
    pub prescribed: Option<(f64, f64)>,
    /// Equal pieces the substep is taken in while pairs are within reach (a stiff contact
    /// resolved in time, `SandboxModel::contact_pieces`).
    pub contact_pieces: u32,
}

/// One FE substep under the contacts; fills `results` with the forces of the pairs that push
/// at its end and returns their work on the wing over it [J] (0 without energy tracking).
pub fn substep(
    form: &dyn Formulation,
    data: &mut WingData,
    results: &mut Vec<ContactResult>,
    input: &SubstepInput,
) -> Result<f64> {
    let mut load = ContactLoad::new(form, input, std::mem::take(results));
    let root_fe = |t: f64| (input.root)(t).fe();
    let pieces = if input.contacts.is_empty() {
        1
    } else {
        input.contact_pieces
    };
    form.step_span(data, &root_fe, &mut load, input.h, pieces)
        .map_err(|mut e| {
            if let Error::NewtonFailed { remedy, .. } = &mut e {
                remedy.push_str(&format!(
                    " (in contact with {} obstacles)",
                    input.contacts.len()
                ));
            }
            e
        })?;
    // the forces of the last evaluation: at the accepted state
    *results = load.results;
    Ok(form.last_step_load_work(data))
}

/// The pairs (and a prescribed force) of one substep as a load of the wing: the line law over
/// each pair, its surface queried with parry at every evaluation (at the predictor for an
/// explicit formulation, at each Newton iterate for an implicit one, with its tangent).
struct ContactLoad<'a> {
    input: &'a SubstepInput<'a>,
    mesh: &'a formulation::Mesh,
    /// The stroke plane moved with the body to the time of the evaluation (the end of the
    /// substep, or of one of its pieces).
    plane: StrokePlane,
    /// The body's velocity [m/s]: the wing frame moves with it.
    frame_velocity: Vector,
    /// The frame's rotation [rad/s] when the wing's ledger turns with the root (a
    /// rotating-frame formulation: `rotating`).
    omega: Vector,
    rotating: bool,
    prescribed: Option<(VeinPoint, [f64; 3])>,
    results: Vec<ContactResult>,
}

impl<'a> ContactLoad<'a> {
    fn new(
        form: &'a dyn Formulation,
        input: &'a SubstepInput<'a>,
        results: Vec<ContactResult>,
    ) -> Self {
        let r1 = (input.root)(input.t1);
        let mesh = form.mesh();
        let plane = input.plane.translated(r1.offset_m);
        let rotating = form.info().transverse_only;
        let omega = if rotating {
            plane.axis * r1.rotation.rate
        } else {
            Vector::ZERO
        };
        let prescribed = input.prescribed.map(|(x, fe)| {
            let dir = plane.components(r1.transverse_dir(&plane));
            (mesh.point_at(x), [fe * dir[0], fe * dir[1], fe * dir[2]])
        });
        ContactLoad {
            input,
            mesh,
            plane,
            frame_velocity: r1.velocity_m_s,
            omega,
            rotating,
            prescribed,
            results,
        }
    }
}

impl Load for ContactLoad<'_> {
    fn add(&mut self, ctx: &mut dyn LoadContext) {
        self.results.clear();
        if let Some((p, f)) = self.prescribed {
            ctx.add_force(p, f);
        }
        let input = self.input;
        let (radius_mm, chord_mm, chord_dir) = input.proxy;
        let t = ctx.t();
        // a piece of the substep ends before t1: the stroke plane where the body is then
        if t != input.t1 {
            let r = (input.root)(t);
            self.plane = input.plane.translated(r.offset_m);
            self.frame_velocity = r.velocity_m_s;
            if self.rotating {
                self.omega = self.plane.axis * r.rotation.rate;
            }
        }
        let plane = &self.plane;
        for (i, c) in input.contacts.iter().enumerate() {
            let seg = c.pair.segment;
            let surface = PairSurface {
                world: input.world,
                pair: &c.pair,
                plane,
                frame_velocity: self.frame_velocity,
                radius_mm,
                chord_mm,
                chord_dir,
                elapsed_s: t - c.obstacle_time_s,
            };
            let len = self.mesh.element_length[seg];
            let Some(ec) = add_element_contact(ctx, input.law, &surface, seg, len) else {
                continue;
            };
            let Some(collider) = c.pair.colliders[ec.part] else {
                continue;
            };
            let point_mm = plane.world_mm(ec.point_obstacle);
            let point_m = point_mm / MM_PER_M;
            self.results.push(ContactResult {
                contact: i,
                force: ContactForce {
                    on_wing: plane.vector(ec.force),
                    normal_force: ec.normal_force_n,
                    depth_m: ec.depth_m,
                    friction_power: ec.friction_power_w,
                    damping_power: ec.damping_power_w,
                    penalty_energy: ec.penalty_energy_j,
                },
                x_m: self.mesh.x_of(VeinPoint {
                    segment: seg,
                    xi: ec.xi,
                }),
                point_obstacle_mm: point_mm,
                collider,
                frame_velocity: self.omega.cross(point_m - plane.root_m) + self.frame_velocity,
            });
        }
    }
}
