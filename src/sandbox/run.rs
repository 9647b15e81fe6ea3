//! The coupled run. Per coupled step of size dt:
//! 1. candidate obstacle colliders from Rapier's broad phase for the wing's box over the step;
//! 2. per FE substep h = dt/n: the root pose from the kinematics (and the free body), the wing's
//!    proxies posed from it and the predicted FE deflection at t + h, contacts from parry, forces
//!    from the contact law; their bending component (along e_w) as consistent nodal loads, with the
//!    root's inertial load −ρA·x·φ̈; one Newmark step;
//! 3. the opposite forces, at the contact points, on the obstacle bodies (their impulse over the
//!    step), the base reaction torque on the free body, and one Rapier step.

use super::contact::{candidates, detect, ContactForce, ContactGeom, ContactLaw, WingPose};
use super::scene::{BodyKind, KinematicsKind, Scene};
use super::units::*;
use super::world::ObstacleWorld;
use crate::error::{Error, Result};
use crate::fe::newmark::{NewmarkScheme, SwitchMode};
use crate::fe::{DampingSpec, Integrator, PointStencil, WingModel, WingParams, WingState};
use rapier3d_f64::prelude::*;
use serde::Serialize;

/// Root angle about the stroke axis [rad], rate and acceleration at t.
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
        KinematicsKind::Table => scene.stroke_table.as_ref().expect("read on load").at(t),
        KinematicsKind::Ramp => super::kinematics::ramp(
            k.start_angle_deg.to_radians(),
            k.rate_rad_per_s,
            k.ramp_s,
            t,
        ),
    }
}

/// A finished collision: a maximal interval of non-zero contact force with one obstacle (SI).
#[derive(Debug, Clone, Serialize)]
pub struct Collision {
    pub obstacle: String,
    pub start: f64,
    pub end: f64,
    pub duration: f64,
    /// ∫ F·e_w dt: the impulse of the bending component on the wing [N s].
    pub impulse: f64,
    /// ∫ F_n dt [N s].
    pub normal_impulse: f64,
    /// max |F·e_w| [N].
    pub peak_force: f64,
    /// ∫ M_base dt over the collision [N m s].
    pub angular_impulse: f64,
    pub peak_moment: f64,
    pub peak_stress: f64,
    pub peak_stress_x: f64,
    pub max_hinge_angle: f64,
    pub buckled: bool,
    /// Change of the body's angular velocity about the stroke axis [rad/s] (0 for a fixed body).
    pub body_delta_omega: f64,
    /// Impulse-weighted contact position along the span [m].
    pub mean_x: f64,
    /// (t, F·e_w) and (t, M_base) at every FE substep of the collision.
    #[serde(skip)]
    pub force_history: Vec<(f64, f64)>,
    #[serde(skip)]
    pub moment_history: Vec<(f64, f64)>,
}

#[derive(Debug, Clone)]
struct OpenCollision {
    c: Collision,
    body_omega_start: f64,
    x_impulse: f64,
    last_t: f64,
    last_m: f64,
}

impl OpenCollision {
    /// The finished collision; `released_at`: the substep at which the force fell to zero.
    fn close(mut self, body_omega: f64, released_at: Option<f64>) -> Collision {
        self.c.duration = self.c.end - self.c.start;
        self.c.body_delta_omega = body_omega - self.body_omega_start;
        self.c.mean_x = if self.c.impulse != 0.0 {
            self.x_impulse / self.c.impulse.abs()
        } else {
            f64::NAN
        };
        if let Some(t) = released_at {
            self.c.force_history.push((t, 0.0));
        }
        self.c
    }
}

/// One recorded row (SI).
#[derive(Debug, Clone, Serialize)]
pub struct Sample {
    pub t: f64,
    pub stroke_angle: f64,
    pub base_moment: f64,
    pub clamp_moment: f64,
    pub hinge_angle: f64,
    pub hinge_buckled: u8,
    pub tip_deflection: f64,
    pub peak_stress_so_far: f64,
    pub body_omega: f64,
    /// Per obstacle: bending-component force on the wing [N], contact x [m] (NaN without contact).
    pub obstacle_force: Vec<f64>,
    pub obstacle_x: Vec<f64>,
    /// Per obstacle: position of its last body (stems: the top link) [m].
    pub obstacle_pos: Vec<[f64; 3]>,
    /// For the viewer: transverse deflection w at every FE node [m]; per obstacle the outline
    /// (stems: link centres; leaves: the blade's four corners; shapes: their position) [m];
    /// contacts (obstacle, point [m], force on the obstacle [N]).
    #[serde(skip)]
    pub wing_w: Vec<f64>,
    #[serde(skip)]
    pub outlines: Vec<Vec<[f64; 3]>>,
    #[serde(skip)]
    pub contacts: Vec<(usize, [f64; 3], [f64; 3])>,
}

/// Energy accounting of the coupling (rotating frame of the root), all in J.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct CouplingEnergy {
    /// Work of the contact loads on the FE wing (the ledger's load work minus the inertial part).
    pub contact_work_on_wing: f64,
    /// Work of the contact forces on the obstacles, with their velocities relative to the root frame.
    pub contact_work_on_obstacles: f64,
    pub penalty_energy: f64,
    pub damping_dissipation: f64,
    pub friction_dissipation: f64,
}

impl CouplingEnergy {
    /// W_wing + W_obstacles + E_penalty + D_damping + D_friction = 0, relative.
    pub fn error(&self) -> f64 {
        let r = self.contact_work_on_wing
            + self.contact_work_on_obstacles
            + self.penalty_energy
            + self.damping_dissipation
            + self.friction_dissipation;
        let scale = self
            .contact_work_on_wing
            .abs()
            .max(self.contact_work_on_obstacles.abs())
            .max(self.damping_dissipation.abs())
            .max(1e-300);
        r / scale
    }
}

/// t ↦ (x [m], F·e_w [N]).
pub type PrescribedForce = Box<dyn Fn(f64) -> (f64, f64)>;

/// The live sandbox: immutable set-up and evolving state.
pub struct Sandbox {
    pub scene: Scene,
    pub wing: WingParams,
    pub world: ObstacleWorld,
    pub integ: Integrator,
    pub state: WingState,
    pub law: ContactLaw,
    pub t: f64,
    pub steps_done: usize,
    axis: Vector,
    span0: Vector,
    root_m: Vector,
    inertial_load: Vec<f64>,
    radius_mm: f64,
    chord_mm: f64,
    h_fe: f64,
    body_omega: f64,
    body_omega_prev: f64,
    body_angle: f64,
    // scratch
    q_pred: Vec<f64>,
    v_pred: Vec<f64>,
    nodes_mm: Vec<Vector>,
    cands: Vec<ColliderHandle>,
    contacts: Vec<ContactGeom>,
    forces: Vec<(ContactGeom, ContactForce, f64)>,
    contact_load: Vec<(PointStencil, f64)>,
    /// Obstacle forces of this coupled step: (body, force·h/dt [mN], point [mm]).
    obstacle_loads: Vec<(RigidBodyHandle, Vector, Vector)>,
    clamp_moment_sum: f64,
    open: Vec<Option<OpenCollision>>,
    pub collisions: Vec<Collision>,
    pub energy: CouplingEnergy,
    pub peak_stress: (f64, f64),
    /// (t, M_base) at every FE substep, when `keep_moment_history` is set.
    pub moment_history: Vec<(f64, f64)>,
    pub keep_moment_history: bool,
    /// Largest |w_tip| and |θ| of the run.
    pub max_tip_deflection: f64,
    pub max_hinge_angle: f64,
    pub samples: Vec<Sample>,
    /// Per obstacle: touched in this substep (scratch).
    touched: Vec<bool>,
    /// Per obstacle: last substep's bending force and x.
    last_force: Vec<(f64, f64)>,
    /// Mean contact force on the wing over the last coupled step [N], and the force Rapier's
    /// obstacle bodies received for that step [N] (action = reaction: they sum to zero).
    pub last_wing_force: Vector,
    pub last_obstacle_force: Vector,
    /// A prescribed transverse force on the wing, (x [m], F·e_w [N]) at time t, applied through
    /// the same load path as the contact forces (for tests and for driving the wing by hand).
    pub prescribed_force: Option<PrescribedForce>,
}

impl Sandbox {
    pub fn new(scene: Scene) -> Result<Self> {
        let wing = scene.wing_params()?;
        let src = scene.source.clone();
        let model = WingModel::with_damping(
            &wing,
            scene.wing.case,
            DampingSpec::ModalRatio {
                zeta: scene.wing.damping_ratio,
                recompute_on_buckle: false,
            },
        )?;
        let n_sub = scene.time.fe_substeps;
        let h_fe = scene.time.dt_s / n_sub as f64;
        // the contact acts on the vein locally: its mass is one element's, ρA·ℓ_e
        let k = scene.contact.normal_stiffness_n_per_m;
        let m_el = model
            .elements
            .iter()
            .map(|e| e.rho_a * e.length)
            .fold(f64::INFINITY, f64::min);
        // damping from restitution: ζ = −ln e / √(π² + ln² e) on that mass
        let c = match (
            scene.contact.normal_damping_ns_per_m,
            scene.contact.restitution,
        ) {
            (Some(c), _) => c,
            (None, Some(e)) => {
                let l = e.ln();
                2.0 * (-l / (std::f64::consts::PI.powi(2) + l * l).sqrt()) * (k * m_el).sqrt()
            }
            _ => unreachable!("validated"),
        };
        let h_max = stable_step(m_el, k, c);
        if h_fe > h_max {
            return Err(Error::invalid(
                &src,
                "time.dt_s",
                format!(
                    "the FE step dt_s/fe_substeps = {h_fe:.3e} s is too large for contact.normal_stiffness_n_per_m = {k}: the largest stable FE step is {h_max:.3e} s (dt_s <= {:.3e} s with {n_sub} substeps)",
                    h_max * n_sub as f64
                ),
            ));
        }
        let world = ObstacleWorld::build(&scene)?;
        let m_obst = world
            .obstacles
            .iter()
            .map(|o| o.min_mass_kg)
            .fold(f64::INFINITY, f64::min);
        let dt_max = stable_step(m_obst, k, c);
        if scene.time.dt_s > dt_max {
            return Err(Error::invalid(
                &src,
                "time.dt_s",
                format!("{} s is too large for contact.normal_stiffness_n_per_m = {k} on the lightest obstacle body ({m_obst:.3e} kg): the largest stable step is {dt_max:.3e} s", scene.time.dt_s),
            ));
        }
        let integ = Integrator::new(model, h_fe, NewmarkScheme::default(), SwitchMode::EndOfStep)?
            .with_energy_tracking(scene.record.energy);
        let m = integ.model();
        let mut inertial_load = vec![0.0; m.n_dofs()];
        // −ρA·x per unit root angular acceleration, along e_w
        let rho_a_at = |x: f64| {
            if x <= wing.beam1.length_m {
                wing.beam1.rho_a()
            } else {
                wing.beam2.rho_a()
            }
        };
        m.add_distributed_force(&mut inertial_load, |x| -rho_a_at(x) * x);
        let state = integ.rest_state(&mut |_, _| {});
        let nn = m.nodes_x.len();
        let a = scene.kinematics.stroke_axis;
        let axis = Vector::new(a[0], a[1], a[2]).normalize();
        let s0 = scene.wing.span_direction_at_zero;
        let n_obst = world.obstacles.len();
        let mut sb = Sandbox {
            law: ContactLaw {
                stiffness_n_per_m: k,
                damping_ns_per_m: c,
                friction: scene.contact.friction,
                slip_velocity_m_s: 1e-3,
            },
            t: 0.0,
            steps_done: 0,
            axis,
            span0: Vector::new(s0[0], s0[1], s0[2]).normalize(),
            root_m: Vector::new(
                scene.body.root_position_m[0],
                scene.body.root_position_m[1],
                scene.body.root_position_m[2],
            ),
            inertial_load,
            radius_mm: m_to_mm(wing.beam1.diameter_m.min(wing.beam2.diameter_m) / 2.0),
            chord_mm: m_to_mm(scene.wing.membrane_chord_m),
            h_fe,
            body_omega: 0.0,
            body_omega_prev: 0.0,
            body_angle: 0.0,
            q_pred: vec![0.0; m.n_dofs()],
            v_pred: vec![0.0; m.n_dofs()],
            nodes_mm: vec![Vector::ZERO; nn],
            cands: vec![],
            contacts: vec![],
            forces: vec![],
            contact_load: vec![],
            obstacle_loads: vec![],
            clamp_moment_sum: 0.0,
            open: vec![None; n_obst],
            collisions: vec![],
            energy: CouplingEnergy::default(),
            peak_stress: (0.0, 0.0),
            max_tip_deflection: 0.0,
            max_hinge_angle: 0.0,
            moment_history: vec![],
            keep_moment_history: false,
            samples: vec![],
            last_force: vec![(0.0, f64::NAN); n_obst],
            touched: vec![false; n_obst],
            last_wing_force: Vector::ZERO,
            last_obstacle_force: Vector::ZERO,
            prescribed_force: None,
            wing,
            world,
            integ,
            state,
            scene,
        };
        // no obstacle may overlap the wing at t = 0
        sb.pose_wing(0.0, false);
        let aabb = sb.wing_pose().aabb(0.0);
        candidates(&sb.world, aabb, &mut sb.cands);
        let mut found = vec![];
        detect(&sb.world, &sb.wing_pose(), &sb.cands, &mut found);
        if let Some(c) = found.first() {
            let name = &sb.world.obstacles[c.obstacle].name;
            return Err(Error::invalid(&src, name, format!("overlaps the wing at t = 0 (depth {:.3e} m): move it or start the stroke elsewhere", mm_to_m(c.depth))));
        }
        Ok(sb)
    }

    fn wing_pose(&self) -> WingPose<'_> {
        WingPose {
            nodes: &self.nodes_mm,
            radius: self.radius_mm,
            chord: self.chord_mm,
            chord_dir: -self.axis,
            e_w: self.e_w(self.total_angle(self.t)),
        }
    }

    /// Root angle in the world: the stroke angle plus the free body's rotation.
    fn total_angle(&self, t: f64) -> f64 {
        stroke(&self.scene, t).0 + self.body_angle
    }

    fn e_span(&self, angle: f64) -> Vector {
        Rotation::from_axis_angle(self.axis, angle) * self.span0
    }

    fn e_w(&self, angle: f64) -> Vector {
        self.axis.cross(self.e_span(angle))
    }

    /// Node positions [mm] at time t from the current (or predicted) deflection.
    fn pose_wing(&mut self, t: f64, predicted: bool) {
        let ang = self.total_angle(t);
        let (es, ew) = (self.e_span(ang), self.e_w(ang));
        let model = self.integ.model();
        let q = if predicted {
            &self.q_pred
        } else {
            &self.state.q
        };
        let root = self.root_m;
        for (j, x) in model.nodes_x.iter().enumerate() {
            let w = if j == 0 {
                0.0
            } else {
                q[model.elements[j - 1].dofs[2]]
            };
            self.nodes_mm[j] = (root + es * *x + ew * w) * MM_PER_M;
        }
    }

    /// Largest stable coupled step for this contact law (see `new`).
    pub fn stable_dt_s(&self) -> f64 {
        let (k, c) = (self.law.stiffness_n_per_m, self.law.damping_ns_per_m);
        let m_el = self
            .integ
            .model()
            .elements
            .iter()
            .map(|e| e.rho_a * e.length)
            .fold(f64::INFINITY, f64::min);
        let m_obst = self
            .world
            .obstacles
            .iter()
            .map(|o| o.min_mass_kg)
            .fold(f64::INFINITY, f64::min);
        (stable_step(m_el, k, c) * self.scene.time.fe_substeps as f64)
            .min(stable_step(m_obst, k, c))
    }

    /// One coupled step.
    pub fn step(&mut self) {
        let dt = self.scene.time.dt_s;
        let n_sub = self.scene.time.fe_substeps;
        let h = self.h_fe;
        // candidates over the step: the wing's box now and at t + dt (rigid motion), loosened
        self.pose_wing(self.t, false);
        let mut aabb = self.wing_pose().aabb(0.05);
        self.pose_wing(self.t + dt, false);
        aabb.merge(&self.wing_pose().aabb(0.05));
        candidates(&self.world, aabb, &mut self.cands);
        self.obstacle_loads.clear();
        self.clamp_moment_sum = 0.0;
        self.last_wing_force = Vector::ZERO;
        let body_alpha = (self.body_omega - self.body_omega_prev) / dt;
        for k in 0..n_sub {
            let t0 = self.t + k as f64 * h;
            let t1 = t0 + h;
            self.forces.clear();
            self.contact_load.clear();
            if !self.cands.is_empty() {
                self.integ
                    .predict(&self.state, &mut self.q_pred, &mut self.v_pred);
                self.pose_wing(t1, true);
                let mut contacts = std::mem::take(&mut self.contacts);
                detect(&self.world, &self.wing_pose(), &self.cands, &mut contacts);
                let ang = self.total_angle(t1);
                let (_, rate, _) = stroke(&self.scene, t1);
                let omega = self.axis * (rate + self.body_omega);
                let (es, ew) = (self.e_span(ang), self.e_w(ang));
                for c in &contacts {
                    let p_m = c.point_wing / MM_PER_M;
                    let x = (p_m - self.root_m)
                        .dot(es)
                        .clamp(0.0, self.wing.total_length_m());
                    let stencil =
                        PointStencil::at(self.integ.model(), x).expect("x clamped to the wing");
                    let wdot = stencil.interpolate(&self.v_pred);
                    let v_wing = omega.cross(p_m - self.root_m) + ew * wdot;
                    let body = self.world.colliders[c.collider].parent().unwrap();
                    let v_obst = self.world.bodies[body].velocity_at_point(c.point_obstacle);
                    let f = self.law.force(mm_to_m(c.depth), c.normal, v_wing, v_obst);
                    if f.normal_force > 0.0 {
                        self.last_wing_force += f.on_wing * (h / dt);
                        self.contact_load.push((stencil, f.on_wing.dot(ew)));
                        self.forces.push((*c, f, x));
                        // energy of the coupling, in the root's rotating frame
                        let v_obst_rel =
                            v_obst - omega.cross(c.point_obstacle / MM_PER_M - self.root_m);
                        self.energy.contact_work_on_obstacles += h * (-f.on_wing).dot(v_obst_rel);
                        self.energy.damping_dissipation +=
                            h * self.law.damping_ns_per_m * f.depth_rate_m_s * f.depth_rate_m_s;
                        self.energy.friction_dissipation += h * f.friction_power;
                        self.obstacle_loads.push((
                            body,
                            force_n_to_mn(arr(-f.on_wing)) * (h / dt),
                            c.point_obstacle,
                        ));
                    }
                }
                self.contacts = contacts;
            }
            if let Some(pf) = &self.prescribed_force {
                let (x, fe) = pf(t1);
                let stencil =
                    PointStencil::at(self.integ.model(), x.clamp(0.0, self.wing.total_length_m()))
                        .expect("x clamped to the wing");
                self.contact_load.push((stencil, fe));
            }
            // FE step with contact and inertial loads
            let (_, _, acc0) = stroke(&self.scene, t0);
            let (_, _, acc1) = stroke(&self.scene, t1);
            let (acc0, acc1) = (acc0 + body_alpha, acc1 + body_alpha);
            // the inertial load's work, to separate the contact's share of the ledger
            let track = self.scene.record.energy;
            let g_q0 = if track {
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
            if track {
                let w_inertial =
                    0.5 * (acc0 + acc1) * (dot(&self.inertial_load, &self.state.q) - g_q0);
                self.energy.contact_work_on_wing +=
                    self.state.energy.work_of_loads - w_before - w_inertial;
            }
            self.clamp_moment_sum += self.integ.clamp_moment(&self.state);
            self.after_substep(t1);
        }
        // obstacles: the opposite forces over the step
        for (b, f, p) in &self.obstacle_loads {
            self.world.bodies[*b].add_force_at_point(*f, *p, true);
        }
        self.last_obstacle_force = self
            .world
            .obstacles
            .iter()
            .flat_map(|o| o.bodies.iter())
            .map(|b| self.world.bodies[*b].user_force())
            .fold(Vector::ZERO, |a, b| a + b)
            / MN_PER_N;
        if let Some(b) = self.world.insect_body {
            // the moment the wing exerts on the body is −M_clamp, about the stroke axis
            let tau = -self.clamp_moment_sum / n_sub as f64;
            self.world.bodies[b].add_torque(torque_nm_to_mnmm(arr(self.axis * tau)), true);
        }
        self.world.step();
        self.world.reset_forces();
        if let Some(b) = self.world.insect_body {
            self.body_omega_prev = self.body_omega;
            let w = angvel_per_ms_to_per_s(self.world.bodies[b].angvel());
            self.body_omega = Vector::new(w[0], w[1], w[2]).dot(self.axis);
            self.body_angle += 0.5 * (self.body_omega + self.body_omega_prev) * dt;
        }
        self.t += dt;
        self.steps_done += 1;
        if self.steps_done.is_multiple_of(self.scene.record.every) {
            self.record();
        }
    }

    /// Collisions, peaks and the penalty energy after each FE substep.
    fn after_substep(&mut self, t: f64) {
        let m = self.integ.model();
        let mb = m.base_moment(&self.state.q);
        if self.keep_moment_history {
            self.moment_history.push((t, mb));
        }
        let ps = m.peak_stress(&self.state.q);
        if ps.0 > self.peak_stress.0 {
            self.peak_stress = ps;
        }
        let theta = m.hinge_angle(&self.state.q).abs();
        self.max_hinge_angle = self.max_hinge_angle.max(theta);
        self.max_tip_deflection = self
            .max_tip_deflection
            .max(m.tip_deflection(&self.state.q).abs());
        let buckled = self.state.hinge.is_buckled();
        self.energy.penalty_energy = self
            .forces
            .iter()
            .map(|(_, f, _)| 0.5 * self.law.stiffness_n_per_m * f.depth_m * f.depth_m)
            .sum();
        for v in self.last_force.iter_mut() {
            *v = (0.0, f64::NAN);
        }
        let h = self.h_fe;
        let mut touched = std::mem::take(&mut self.touched);
        touched.clear();
        touched.resize(self.open.len(), false);
        for (c, f, x) in &self.forces {
            let fe = f.on_wing.dot(self.e_w(self.total_angle(t)));
            let o = c.obstacle;
            touched[o] = true;
            self.last_force[o] = (fe, *x);
            let oc = self.open[o].get_or_insert_with(|| OpenCollision {
                c: Collision {
                    obstacle: self.world.obstacles[o].name.clone(),
                    start: t - h,
                    end: t,
                    duration: 0.0,
                    impulse: 0.0,
                    normal_impulse: 0.0,
                    peak_force: 0.0,
                    angular_impulse: 0.0,
                    peak_moment: 0.0,
                    peak_stress: 0.0,
                    peak_stress_x: 0.0,
                    max_hinge_angle: 0.0,
                    buckled: false,
                    body_delta_omega: 0.0,
                    mean_x: 0.0,
                    force_history: vec![(t - h, 0.0)],
                    moment_history: vec![],
                },
                body_omega_start: self.body_omega,
                x_impulse: 0.0,
                last_t: t - h,
                last_m: mb,
            });
            let c = &mut oc.c;
            c.end = t;
            c.impulse += fe * h;
            c.normal_impulse += f.normal_force * h;
            oc.x_impulse += fe.abs() * h * x;
            c.peak_force = c.peak_force.max(fe.abs());
            c.angular_impulse += 0.5 * (oc.last_m + mb) * (t - oc.last_t);
            oc.last_t = t;
            oc.last_m = mb;
            c.peak_moment = c.peak_moment.max(mb.abs());
            if ps.0 > c.peak_stress {
                c.peak_stress = ps.0;
                c.peak_stress_x = ps.1;
            }
            c.max_hinge_angle = c.max_hinge_angle.max(theta);
            c.buckled |= buckled;
            c.force_history.push((t, fe));
            c.moment_history.push((t, mb));
        }
        for (slot, touched) in self.open.iter_mut().zip(&touched) {
            if !touched {
                if let Some(oc) = slot.take() {
                    self.collisions.push(oc.close(self.body_omega, Some(t)));
                }
            }
        }
        self.touched = touched;
    }

    fn record(&mut self) {
        let m = self.integ.model();
        let obstacle_pos = self
            .world
            .obstacles
            .iter()
            .map(|o| point_mm_to_m(self.world.bodies[*o.bodies.last().unwrap()].translation()))
            .collect();
        let wing_w = (0..m.nodes_x.len())
            .map(|j| {
                if j == 0 {
                    0.0
                } else {
                    self.state.q[m.elements[j - 1].dofs[2]]
                }
            })
            .collect();
        let outlines = self
            .world
            .obstacles
            .iter()
            .map(|o| match o.kind {
                super::world::ObstacleKind::Leaf => {
                    let b = &self.world.bodies[o.bodies[0]];
                    let co = &self.world.colliders[o.colliders[0]];
                    let he = co
                        .shape()
                        .as_cuboid()
                        .map_or(Vector::ZERO, |c| c.half_extents);
                    [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
                        .iter()
                        .map(|(a, c)| {
                            point_mm_to_m(*b.position() * Vector::new(a * he.x, 0.0, c * he.z))
                        })
                        .collect()
                }
                _ => o
                    .bodies
                    .iter()
                    .map(|h| point_mm_to_m(self.world.bodies[*h].translation()))
                    .collect(),
            })
            .collect();
        let contacts = self
            .forces
            .iter()
            .map(|(c, f, _)| (c.obstacle, point_mm_to_m(c.point_obstacle), arr(-f.on_wing)))
            .collect();
        self.samples.push(Sample {
            wing_w,
            outlines,
            contacts,
            t: self.t,
            stroke_angle: self.total_angle(self.t),
            base_moment: m.base_moment(&self.state.q),
            clamp_moment: self.integ.clamp_moment(&self.state),
            hinge_angle: m.hinge_angle(&self.state.q),
            hinge_buckled: self.state.hinge.code(),
            tip_deflection: m.tip_deflection(&self.state.q),
            peak_stress_so_far: self.peak_stress.0,
            body_omega: self.body_omega,
            obstacle_force: self.last_force.iter().map(|f| f.0).collect(),
            obstacle_x: self.last_force.iter().map(|f| f.1).collect(),
            obstacle_pos,
        });
    }

    /// Number of coupled steps of the scene's duration.
    pub fn total_steps(&self) -> usize {
        (self.scene.duration_s() / self.scene.time.dt_s).round() as usize
    }

    /// Closes collisions still open at the end of the run.
    pub fn finish(&mut self) {
        for slot in self.open.iter_mut() {
            if let Some(oc) = slot.take() {
                self.collisions.push(oc.close(self.body_omega, None));
            }
        }
        self.collisions
            .sort_by(|a, b| a.start.partial_cmp(&b.start).unwrap());
    }

    /// Body type of the scene, for reports.
    pub fn body_is_free(&self) -> bool {
        self.scene.body.kind == BodyKind::Free
    }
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

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn arr(v: Vector) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// The summary of a run (`wingstrike run --json`).
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    pub scene: String,
    pub duration: f64,
    pub steps: usize,
    pub collisions: Vec<Collision>,
    pub energy_error: f64,
    pub energy: CouplingEnergy,
    pub stable_dt: f64,
    pub max_tip_deflection: f64,
    pub max_hinge_angle: f64,
    /// Where the run left the range in which the linear FE wing is honest.
    pub warnings: Vec<String>,
}

/// Tip deflection (fraction of the span) and hinge angle above which the small-deflection
/// FE wing is no longer a faithful model.
pub const SMALL_DEFLECTION_LIMIT: f64 = 0.10;
pub const SMALL_HINGE_ANGLE_LIMIT_DEG: f64 = 20.0;

/// Runs a scene to its end; `progress(done, total)` after each coupled step.
pub fn run_scene(
    scene: Scene,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<(Sandbox, RunSummary)> {
    let mut sb = Sandbox::new(scene)?;
    let n = sb.total_steps();
    for i in 0..n {
        sb.step();
        progress(i + 1, n);
    }
    sb.finish();
    let summary = RunSummary {
        scene: sb.scene.name.clone(),
        duration: sb.t,
        steps: sb.steps_done,
        collisions: sb.collisions.clone(),
        energy_error: sb.energy.error(),
        energy: sb.energy,
        stable_dt: sb.stable_dt_s(),
        max_tip_deflection: sb.max_tip_deflection,
        max_hinge_angle: sb.max_hinge_angle,
        warnings: vec![],
    };
    let mut summary = summary;
    let l = sb.wing.total_length_m();
    if sb.max_tip_deflection > SMALL_DEFLECTION_LIMIT * l {
        summary.warnings.push(format!(
            "tip deflection reached {:.1} % of the span: beyond the small-deflection FE wing ({:.0} %)",
            100.0 * sb.max_tip_deflection / l,
            100.0 * SMALL_DEFLECTION_LIMIT
        ));
    }
    if sb.max_hinge_angle.to_degrees() > SMALL_HINGE_ANGLE_LIMIT_DEG {
        summary.warnings.push(format!(
            "hinge angle reached {:.1} deg: beyond the small-angle FE wing ({SMALL_HINGE_ANGLE_LIMIT_DEG} deg); read the results after that as qualitative",
            sb.max_hinge_angle.to_degrees()
        ));
    }
    Ok((sb, summary))
}
