//! The sandbox's immutable model, compiled once from a scene: the wing's formulation, the
//! contact law, the stroke plane and the root's kinematics, the step sizes, and what the
//! obstacles are (as MuJoCo's mjModel: nothing here changes while a run goes on).

use super::scene::{FlightKind, KinematicsKind, Scene};
use super::units::*;
use super::wing::{formulation_of, RootPose, StrokePlane};
use super::wing::{ContactResult, WingContact};
use super::world::{ObstacleWorld, WorldModel};
use crate::error::{Error, Result};
use crate::fe::formulation::Carrier;
use crate::fe::line_contact::LineLaw;
use crate::fe::rotation::{exp_so3, mat_mul, transpose, M3};
use crate::fe::{Deflection, Formulation, WingParams};
use rapier3d_f64::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// The immutable set-up of a sandbox.
#[derive(Debug)]
pub struct SandboxModel {
    pub scene: Scene,
    pub wing: WingParams,
    pub deflection: Deflection,
    /// The FE wing's formulation (its state is the data's).
    pub form: Box<dyn Formulation>,
    pub law: LineLaw,
    /// Equal pieces an FE substep is taken in while the wing is within reach of an obstacle:
    /// ω_c·h/pieces ≤ [`CONTACT_STEP_RESOLUTION`], ω_c = √(k_l/ρA) the vein's frequency on the
    /// contact (an implicit wing; at most [`MAX_CONTACT_PIECES`]).
    pub contact_pieces: u32,
    pub plane: StrokePlane,
    /// Vein radius and membrane chord of the proxies [mm].
    pub radius_mm: f64,
    pub chord_mm: f64,
    /// Contacts within this distance [mm] enter the FE substep (0: touching only).
    pub margin_mm: f64,
    pub h_fe: f64,
    pub n_sub: usize,
    /// Divisions of a coupled step while obstacle o is a contact candidate:
    /// ω·dt/N ≤ [`OBSTACLE_STEP_RESOLUTION`], ω = √(k/m) of the contact's point stiffness on
    /// its lightest body (the obstacles' side of the coupling is explicit); see
    /// `division_plan`.
    pub obstacle_divisions: Vec<u32>,
    /// What the Rapier side is made of.
    pub world: Arc<WorldModel>,
}

/// How many times the wing's mass and its inertia bound a rigid body must carry: the
/// coupling hands the body the wing's reaction of the step before (explicit), which is stable
/// only while the body outweighs the wing (a wing of 4.4e-8 kg on a body of 6e-12 kg m², 5×
/// the bound, diverged within three wingbeats; at 8.4× it ran).
pub const RIGID_BODY_INERTIA_RATIO: f64 = 10.0;

/// A rigid body at least [`RIGID_BODY_INERTIA_RATIO`] times the wing's mass, and each of its
/// principal moments as many times the wing's bound Σ m_e (|arm| + s_e)² about the centre of
/// mass (s_e: an element's middle along the span, arm: root − centre of mass).
fn check_rigid_body_heavy(scene: &Scene, mesh: &crate::fe::formulation::Mesh) -> Result<()> {
    let b = &scene.body;
    let arm = Vector::from(b.root_arm_m());
    let wing_mass: f64 = mesh.element_mass_kg.iter().sum();
    let bound: f64 = (0..mesh.elements())
        .map(|e| {
            let s = mesh.element_x0[e] + 0.5 * mesh.element_length[e];
            mesh.element_mass_kg[e] * (arm.length() + s).powi(2)
        })
        .sum();
    let k = RIGID_BODY_INERTIA_RATIO;
    let mass = b.mass_kg.unwrap_or(0.0);
    if mass < k * wing_mass {
        return Err(Error::invalid(&scene.source, "body.mass_kg", format!("{mass:e} kg is too light for the explicit coupling of body and wing: it must be at least {k} times the wing's mass ({:.3e} kg)", k * wing_mass)));
    }
    let inertia = b.principal_inertia_kg_m2.unwrap_or_default();
    if let Some(i) = inertia.iter().find(|i| **i < k * bound) {
        return Err(Error::invalid(&scene.source, "body.principal_inertia_kg_m2", format!("{i:e} kg m^2 is too small for the explicit coupling of body and wing: each principal moment must be at least {k} times the wing's inertia bound about the centre of mass, {:.3e} kg m^2", k * bound)));
    }
    Ok(())
}

/// The free body's rotation about the stroke axis: the angle at the start of the coupled step,
/// the angular velocity held over it and the angular acceleration of the last step; and, in
/// free flight, its displacement [m] at the start of the step and velocity [m/s] held over it.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct BodyRotation {
    pub angle: f64,
    pub omega: f64,
    pub alpha: f64,
    pub x_m: Vector,
    pub v_m_s: Vector,
    /// A rigid body (body.kind = "rigid"): `x_m`, `v_m_s` are then its wing root's.
    #[serde(default)]
    pub rigid: Option<RigidBodyState>,
}

/// A rigid body at the start of the coupled step (world): its rotation since t = 0, the
/// angular velocity held over the step and the acceleration of the last step [rad/s,
/// rad/s²], and the wing root's acceleration of the last step [m/s²].
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct RigidBodyState {
    pub turn: M3,
    pub omega: Vector,
    pub omega_dot: Vector,
    pub root_acceleration: Vector,
}

impl RigidBodyState {
    /// The body's rotation since t = 0 after τ of the step, exp(τω)·Q.
    pub fn turn_after(&self, tau: f64) -> M3 {
        mat_mul(&exp_so3((self.omega * tau).to_array()), &self.turn)
    }
}

impl SandboxModel {
    /// The model of `scene`: the wing, its formulation (time step `dt_s/fe_substeps`), the
    /// contact law (damping from restitution on one element's mass), the obstacles; refuses a
    /// step the explicit side of the coupling cannot take.
    pub fn compile(scene: Scene) -> Result<Self> {
        let wing = scene.wing_params()?;
        let src = scene.source.clone();
        let deflection = scene.deflection(&wing);
        let n_sub = scene.time.fe_substeps;
        let h_fe = scene.time.dt_s / n_sub as f64;
        let plane = StrokePlane::new(
            scene.body.root_position_m,
            scene.kinematics.stroke_axis,
            scene.wing.span_direction_at_zero,
        )
        .turned(
            scene.kinematics.heading_deg.to_radians(),
            scene.kinematics.stroke_plane_deg.to_radians(),
        );
        if deflection != Deflection::Spatial && scene.body.kind == super::scene::BodyKind::Rigid {
            return Err(Error::invalid(
                &src,
                "body.kind",
                format!("a rigid body turns the stroke plane in 3D, which the planar {} wing cannot follow; use wing.deflection = \"spatial\"", deflection.name()),
            ));
        }
        if deflection != Deflection::Spatial && scene.root_leaves_stroke_plane() {
            return Err(Error::invalid(
                &src,
                "kinematics.deviation",
                format!("the 3D stroke deviates or pitches the root, which the planar {} wing cannot follow (it bends in the stroke plane only); use wing.deflection = \"spatial\"", deflection.name()),
            ));
        }
        let form = formulation_of(
            &wing,
            scene.wing.case,
            scene.wing.damping_ratio,
            deflection,
            h_fe,
            scene.record.energy,
            &scene.time,
        )
        .map_err(|e| e.within(&src, None))?;
        if scene.body.kind == super::scene::BodyKind::Rigid {
            check_rigid_body_heavy(&scene, form.mesh())?;
        }
        let contact = scene.contact_spec();
        let law = contact.law(&wing);
        let radius_m = wing.min_diameter_m() / 2.0;
        // the contact acts on the vein over a patch of about CONTACT_PATCH_RADII radii: its
        // stiffness is k_l times that, its mass the patch's
        let patch_m = CONTACT_PATCH_RADII * radius_m;
        let (k, c) = point_stiffness(&law, radius_m);
        let m_el = form.mesh().min_element_mass_kg();
        if form.info().explicit_loads {
            let h_max = stable_step(m_el, k, c);
            if h_fe > h_max {
                return Err(Error::invalid(
                    &src,
                    "time.dt_s",
                    format!(
                        "the FE step dt_s/fe_substeps = {h_fe:.3e} s is too large for contact.normal_stiffness_n_per_m2 = {:e} with the {} wing (explicit contact): the largest stable FE step is {:.3e} s (dt_s <= {:.3e} s with {n_sub} substeps)",
                        law.stiffness_n_per_m2,
                        deflection.name(),
                        floor_4(h_max),
                        floor_4(h_max * n_sub as f64)
                    ),
                ));
            }
        }
        let world = Arc::new(WorldModel::from_scene(&scene, scene.activity.enabled)?);
        let m_obst = lightest_obstacle_kg(&world);
        let dt_max = stable_step(m_obst, k, c);
        if scene.time.dt_s > dt_max {
            // the stiffest line law this step allows on that body: ω·dt = 1
            let k_max = m_obst / (scene.time.dt_s * scene.time.dt_s) / patch_m;
            return Err(Error::invalid(
                &src,
                "time.dt_s",
                format!("{} s is too large for contact.normal_stiffness_n_per_m2 = {:e} on the lightest obstacle body ({m_obst:.3e} kg; the obstacles' side of the contact is explicit): the largest stable step is {:.3e} s, or keep the step and give normal_stiffness_n_per_m2 <= {:.3e}", scene.time.dt_s, law.stiffness_n_per_m2, floor_4(dt_max), floor_4(k_max)),
            ));
        }
        // ω·dt / resolution on each obstacle's lightest body (1 on a fixed one)
        let obstacle_divisions = world
            .obstacles
            .iter()
            .map(|o| {
                divisions_of(
                    (k / o.min_mass_kg).sqrt() * scene.time.dt_s / OBSTACLE_STEP_RESOLUTION,
                    scene.time.max_divisions,
                )
            })
            .collect();
        let radius_mm = m_to_mm(radius_m);
        let omega_c = (law.stiffness_n_per_m2 / wing.min_rho_a()).sqrt();
        let contact_pieces = if form.info().explicit_loads {
            1
        } else {
            ((omega_c * h_fe / CONTACT_STEP_RESOLUTION).ceil() as u32).clamp(1, MAX_CONTACT_PIECES)
        };
        Ok(SandboxModel {
            law,
            contact_pieces,
            plane,
            radius_mm,
            chord_mm: m_to_mm(scene.wing.membrane_chord_m),
            margin_mm: form.info().contact_margin_frac * radius_mm,
            h_fe,
            n_sub,
            obstacle_divisions,
            deflection,
            form,
            wing,
            world,
            scene,
        })
    }

    /// The root's pose at t in a coupled step that began at t_step: the stroke plus the body's
    /// rotation, which turns at the body's angular velocity over the step.
    pub fn root_pose(&self, body: &BodyRotation, t_step: f64, t: f64) -> RootPose {
        let [[a, r, acc], dev, pitch] = root_angles(&self.scene, t);
        let (offset_m, velocity_m_s) = match &self.scene.flight {
            None => (Vector::ZERO, Vector::ZERO),
            Some(f) if f.kind == FlightKind::Free => {
                (body.x_m + body.v_m_s * (t - t_step), body.v_m_s)
            }
            Some(f) => {
                let (x, v) = f.prescribed(t);
                (Vector::new(x[0], x[1], x[2]), Vector::new(v[0], v[1], v[2]))
            }
        };
        if let Some(rb) = &body.rigid {
            // the stroke rides the body: B = Pᵀ exp(τω) Q P in the wing's frame
            let tau = t - t_step;
            let p = &self.plane;
            let pm = p.matrix();
            let b = mat_mul(&transpose(&pm), &mat_mul(&rb.turn_after(tau), &pm));
            let carrier = Carrier {
                rotation: b,
                omega: p.components(rb.omega),
                omega_dot: p.components(rb.omega_dot),
                root_acceleration: p.components(rb.root_acceleration),
            };
            return RootPose {
                rotation: crate::fe::formulation::RootPose {
                    deviation: dev,
                    pitch,
                    carrier: Some(carrier),
                    ..crate::fe::formulation::RootPose::planar(a, r, acc)
                },
                offset_m: body.x_m + body.v_m_s * tau,
                velocity_m_s: body.v_m_s,
            };
        }
        RootPose {
            rotation: crate::fe::formulation::RootPose {
                deviation: dev,
                pitch,
                ..crate::fe::formulation::RootPose::planar(
                    a + body.angle + body.omega * (t - t_step),
                    r + body.omega,
                    acc + body.alpha,
                )
            },
            offset_m,
            velocity_m_s,
        }
    }

    /// Mass of the lightest obstacle body [kg] (∞ without movable obstacles).
    pub fn lightest_obstacle_kg(&self) -> f64 {
        lightest_obstacle_kg(&self.world)
    }

    /// The line law's stiffness and damping over a patch of [`CONTACT_PATCH_RADII`] vein radii
    /// [N/m, N s/m]: the scale of a contact's point stiffness.
    pub fn contact_point_stiffness(&self) -> (f64, f64) {
        point_stiffness(&self.law, mm_to_m(self.radius_mm))
    }

    /// Largest stable coupled step for this contact law.
    pub fn stable_dt_s(&self) -> f64 {
        let (k, c) = self.contact_point_stiffness();
        let obstacle_side = stable_step(self.lightest_obstacle_kg(), k, c);
        if self.form.info().explicit_loads {
            let m_el = self.form.mesh().min_element_mass_kg();
            (stable_step(m_el, k, c) * self.n_sub as f64).min(obstacle_side)
        } else {
            obstacle_side
        }
    }

    /// How a coupled step is divided while `cands` are contact candidates, `contacts` and
    /// `results` the last substep's pairs and forces: (divisions, FE steps per division, their
    /// length [s]); undivided (1, n_sub, h_fe). Each candidate asks for
    /// `obstacle_divisions`; each body with pairs within reach for ω·dt/N ≤
    /// [`OBSTACLE_STEP_RESOLUTION`] and (c/m_e)·dt/N ≤ [`FRICTION_STEP_RESOLUTION`] with the
    /// pairs' wetted stiffness k = k_l·Σl, damping c = c_l·Σl + μ·ΣF_n/v_s (F_n of those that
    /// pushed: friction near stick) and the body's least effective mass m_e along a pair's
    /// normal (its rotation included).
    pub fn division_plan(
        &self,
        world: &ObstacleWorld,
        cands: &[ColliderHandle],
        contacts: &[WingContact],
        results: &[ContactResult],
    ) -> (u32, usize, f64) {
        let mut n = cands
            .iter()
            .map(|&c| self.obstacle_divisions[world.obstacle_of(c)])
            .max()
            .unwrap_or(1);
        let body_of_pair =
            |c: &WingContact| c.pair.colliders[0].and_then(|h| world.colliders[h].parent());
        let (k_patch, _) = self.contact_point_stiffness();
        let dt = self.scene.time.dt_s;
        for (i, c) in contacts.iter().enumerate() {
            let Some(b) = body_of_pair(c) else { continue };
            if contacts[..i].iter().any(|q| body_of_pair(q) == Some(b)) {
                continue;
            }
            // the body's pairs within reach: their wetted length and lightest direction
            let (mut length, mut inv_m) = (0.0, 0.0f64);
            for q in contacts[i..].iter().filter(|q| body_of_pair(q) == Some(b)) {
                let seg = q.pair.segment;
                length += self.form.mesh().element_length[seg];
                inv_m = inv_m.max(world.inverse_effective_mass_per_kg(
                    b,
                    q.pair.point_obstacle,
                    q.pair.normal,
                ));
            }
            // and the normal force of those that pushed
            let f_n: f64 = results
                .iter()
                .filter(|r| world.colliders[r.collider].parent() == Some(b))
                .map(|r| r.force.normal_force.max(0.0))
                .sum();
            let k = (self.law.stiffness_n_per_m2 * length).max(k_patch);
            let c = self.law.damping_ns_per_m2 * length
                + self.law.friction * f_n / self.law.slip_velocity_m_s;
            let stiff = (k * inv_m).sqrt() * dt / OBSTACLE_STEP_RESOLUTION;
            let damped = c * inv_m * dt / FRICTION_STEP_RESOLUTION;
            if stiff.is_finite() && damped.is_finite() {
                n = n.max(divisions_of(
                    stiff.max(damped),
                    self.scene.time.max_divisions,
                ));
            }
        }
        if !self.form.info().any_step_length {
            // the least divisor of n_sub at least n within the most, else the largest below
            let (ns, most) = (self.n_sub as u32, self.scene.time.max_divisions as u32);
            let divides = |d: &u32| ns.is_multiple_of(*d);
            n = (n..=ns.min(most))
                .find(divides)
                .or_else(|| (1..=n.min(ns)).rev().find(divides))
                .unwrap_or(1);
        }
        if self.n_sub.is_multiple_of(n as usize) {
            // whole FE steps of h in each division
            return (n, self.n_sub / n as usize, self.h_fe);
        }
        // steps no longer than h
        let steps = self.n_sub.div_ceil(n as usize);
        (n, steps, self.scene.time.dt_s / (n as usize * steps) as f64)
    }

    /// Number of coupled steps of the scene's duration.
    pub fn total_steps(&self) -> usize {
        (self.scene.duration_s() / self.scene.time.dt_s).round() as usize
    }

    /// Whether the body turns under the wing's reaction (body.kind = "free").
    pub fn body_is_free(&self) -> bool {
        self.scene.body.kind == super::scene::BodyKind::Free
    }

    /// Whether the wing root moves through the world (a flight, or a rigid body).
    pub fn root_moves(&self) -> bool {
        self.scene.flight.is_some() || self.body_is_rigid()
    }

    /// Whether the body is a free rigid body in 3D (body.kind = "rigid").
    pub fn body_is_rigid(&self) -> bool {
        self.scene.body.kind == super::scene::BodyKind::Rigid
    }

    /// Whether the body's translation is integrated (flight.kind = "free").
    pub fn flies_free(&self) -> bool {
        self.scene
            .flight
            .as_ref()
            .is_some_and(|f| f.kind == FlightKind::Free)
    }
}

/// The root's stroke angle about the stroke axis [rad], its rate and acceleration at t; and
/// its deviation and pitch (angle, rate, acceleration), zero but for a 3D stroke.
pub fn root_angles(scene: &Scene, t: f64) -> [[f64; 3]; 3] {
    let k = &scene.kinematics;
    if k.kind == KinematicsKind::Stroke3d {
        return match &scene.stroke_table_3d {
            Some(table) => table.at(1.0 / scene.wingbeat_hz(), t),
            None => [&k.stroke, &k.deviation, &k.pitch]
                .map(|s| s.as_ref().map_or([0.0; 3], |s| s.at(k.frequency_hz, t))),
        };
    }
    let (a, r, acc) = stroke(scene, t);
    [[a, r, acc], [0.0; 3], [0.0; 3]]
}

/// Root angle about the stroke axis [rad], rate and acceleration at t (the planar kinds).
pub fn stroke(scene: &Scene, t: f64) -> (f64, f64, f64) {
    let k = &scene.kinematics;
    match k.kind {
        KinematicsKind::Sinusoidal => {
            let w = 2.0 * std::f64::consts::PI * k.frequency_hz;
            let a = k.amplitude_deg.to_radians();
            let arg = w * t + k.phase_deg.to_radians();
            (
                a * arg.sin() + k.offset_deg.to_radians(),
                a * w * arg.cos(),
                -a * w * w * arg.sin(),
            )
        }
        KinematicsKind::ConstantRate => (
            k.start_angle_deg.to_radians() + k.rate_rad_per_s * t,
            k.rate_rad_per_s,
            0.0,
        ),
        KinematicsKind::Fixed => (k.start_angle_deg.to_radians(), 0.0, 0.0),
        KinematicsKind::Table => match scene.stroke_table.as_ref() {
            Some(table) => table.at(t),
            None => (0.0, 0.0, 0.0),
        },
        KinematicsKind::Ramp => crate::util::ramp(
            k.start_angle_deg.to_radians(),
            k.rate_rad_per_s,
            k.ramp_s,
            t,
        ),
        KinematicsKind::Stroke3d => {
            let [a, _, _] = root_angles(scene, t);
            (a[0], a[1], a[2])
        }
    }
}

/// A contact's patch on the vein, in vein radii, for its point stiffness k_l·patch (the
/// stability bounds of the explicit sides): a vein pressed a quarter radius into a stem of ten
/// radii touches it over about this length.
pub const CONTACT_PATCH_RADII: f64 = 8.0;

/// The line law over a patch of [`CONTACT_PATCH_RADII`] radii of a vein of radius `radius_m`:
/// (k_l·patch [N/m], c_l·patch [N s/m]).
fn point_stiffness(law: &LineLaw, radius_m: f64) -> (f64, f64) {
    let patch_m = CONTACT_PATCH_RADII * radius_m;
    (
        law.stiffness_n_per_m2 * patch_m,
        law.damping_ns_per_m2 * patch_m,
    )
}

/// ω_c·h of an FE step in contact: the trapezoidal rule's work of a penalty impact resolved
/// so closes the energy balance within a few 0.1 % (docs §2.6).
pub const CONTACT_STEP_RESOLUTION: f64 = 0.25;
/// Most pieces of an FE substep in contact.
pub const MAX_CONTACT_PIECES: u32 = 64;

/// x rounded down to 4 significant digits (a bound quoted in a message is then accepted).
pub fn floor_4(x: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return x;
    }
    let e = 10f64.powi(x.log10().floor() as i32 - 3);
    let y = (x / e).floor() * e;
    if y > x {
        // round-off of the product
        y - e
    } else {
        y
    }
}

/// Mass of the lightest obstacle body of `world` [kg] (∞ without movable obstacles).
fn lightest_obstacle_kg(world: &WorldModel) -> f64 {
    world
        .obstacles
        .iter()
        .map(|o| o.min_mass_kg)
        .fold(f64::INFINITY, f64::min)
}

/// ω·dt of a division of the coupled step on a candidate obstacle, ω = √(k/m_e): the explicit
/// obstacle side then closes the coupling's energy balance within 0.1 % on single-stem, meadow
/// and the ensemble's base scene (docs §6).
pub const OBSTACLE_STEP_RESOLUTION: f64 = 0.2;
/// (c/m)·dt of a division on a pushed obstacle, c the normal damper's plus μ·F_n/v_s, the
/// regularised friction's damping near stick. Four times the explicit stability bound of a
/// damper (2): the friction force is bounded by μ·F_n, so a step past the bound chatters
/// within that bound; at 8 the stick–slip strikes of the thinnest stalks (the ensemble's base
/// scene) close their balance within 0.05 %, at 2 within 0.01 % for twice the divisions.
pub const FRICTION_STEP_RESOLUTION: f64 = 8.0;
/// Most divisions of a coupled step by default (`time.max_divisions`).
pub const MAX_DIVISIONS: u32 = 64;

/// ⌈x⌉ divisions, 1 to `most`.
fn divisions_of(x: f64, most: usize) -> u32 {
    x.ceil().clamp(1.0, most as f64) as u32
}

/// Largest step for an explicitly integrated spring–damper (k, c) on mass m:
/// h·ω ≤ 2(√(1+ζ²) − ζ), ω = √(k/m), ζ = c/(2√(km)), with a safety factor ½.
pub fn stable_step(m: f64, k: f64, c: f64) -> f64 {
    if !m.is_finite() {
        return f64::INFINITY;
    }
    let w = (k / m).sqrt();
    let z = c / (2.0 * (k * m).sqrt());
    0.5 * 2.0 * ((1.0 + z * z).sqrt() - z) / w
}
