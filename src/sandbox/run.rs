//! The coupled run. A coupled step of size dt reads as named stages:
//! 1. **candidates**: obstacle colliders from Rapier's broad phase for the wing's box over the
//!    step;
//! 2. per FE substep h = dt/n: **root pose** (once) → **proxies** (the wing's capsules and plates
//!    posed from the predicted FE configuration) → **contacts** (parry) → **FE substep** (the
//!    contact loads and, for the large wing, their tangent inside Newton) → **obstacle
//!    reactions** (equal and opposite, at the contact points) → **observers** (strikes, peaks,
//!    energy);
//! 3. **Rapier step** of the obstacles under the reactions, the free body under the base
//!    reaction torque; then **recording**.

use super::contact::{candidates, detect, ContactGeom, ContactLaw, WingPose};
pub use super::observe::{Collision, CouplingEnergy, Sample};
use super::observe::{Observers, SubstepContact, WingOutputs};
use super::scene::{BodyKind, FlightKind, KinematicsKind, Scene};
use super::units::*;
use super::wing::{CoupledWing, RootPose, StrokePlane, WingContact};
use super::world::ObstacleWorld;
use crate::error::{Error, Result};
use crate::fe::{Deflection, WingParams};
use crate::report::RowSink;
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

/// t ↦ (x [m], F·e_w [N]).
pub type PrescribedForce = Box<dyn Fn(f64) -> (f64, f64) + Send + Sync>;

/// The immutable set-up of a sandbox.
pub struct SandboxModel {
    pub scene: Scene,
    pub wing: WingParams,
    pub deflection: Deflection,
    pub law: ContactLaw,
    pub plane: StrokePlane,
    /// Vein radius and membrane chord of the proxies [mm].
    pub radius_mm: f64,
    pub chord_mm: f64,
    /// Contacts within this distance [mm] enter the FE substep (0: touching only).
    pub margin_mm: f64,
    pub h_fe: f64,
    pub n_sub: usize,
}

/// The free body's rotation about the stroke axis: the angle at the start of the coupled step,
/// the angular velocity held over it and the angular acceleration of the last step; and, in
/// free flight, its displacement [m] at the start of the step and velocity [m/s] held over it.
#[derive(Debug, Clone, Copy, Default)]
pub struct BodyRotation {
    pub angle: f64,
    pub omega: f64,
    pub alpha: f64,
    pub x_m: Vector,
    pub v_m_s: Vector,
}

/// The root's pose at t in a coupled step that began at t_step: the stroke plus the body's
/// rotation, which turns at the body's angular velocity over the step.
fn root_pose(scene: &Scene, body: &BodyRotation, t_step: f64, t: f64) -> RootPose {
    let (a, r, acc) = stroke(scene, t);
    let (offset_m, velocity_m_s) = match &scene.flight {
        None => (Vector::ZERO, Vector::ZERO),
        Some(f) if f.kind == FlightKind::Free => (body.x_m + body.v_m_s * (t - t_step), body.v_m_s),
        Some(f) => {
            let (x, v) = f.prescribed(t);
            (Vector::new(x[0], x[1], x[2]), Vector::new(v[0], v[1], v[2]))
        }
    };
    RootPose {
        angle: a + body.angle + body.omega * (t - t_step),
        rate: r + body.omega,
        acc: acc + body.alpha,
        offset_m,
        velocity_m_s,
    }
}

/// The wing's box over a coupled step [mm] (empty before the first).
struct SweptBox(Aabb);

impl Default for SweptBox {
    fn default() -> Self {
        SweptBox(Aabb::new_invalid())
    }
}

#[derive(Default)]
struct Scratch {
    row: Vec<f64>,
    /// The wing's box over the coupled step [mm] (stage 1), and the groups near it.
    swept: SweptBox,
    groups: Vec<usize>,
    nodes_plane: Vec<[f64; 3]>,
    nodes_mm: Vec<Vector>,
    cands: Vec<ColliderHandle>,
    geoms: Vec<ContactGeom>,
    contacts: Vec<WingContact>,
    observed: Vec<SubstepContact>,
    /// Reactions of this coupled step, each contact's force at the ends of its substep halved
    /// (the trapezoidal rule the wing's Newmark step applies): (body, force·h/(2dt) [mN], point
    /// in the body's frame [mm], displacement of the wing's energy frame over dt at it [m]).
    obstacle_loads: Vec<ObstacleLoad>,
    /// The last substep's reactions, whose second half falls in the next coupled step.
    carried_loads: Vec<ObstacleLoad>,
    /// The last substep's damping and friction powers [W] and total contact force on the
    /// wing [N].
    last_powers: (f64, f64),
    last_substep_force: Vector,
    clamp_moment_sum: f64,
}

#[derive(Debug, Clone, Copy)]
struct ObstacleLoad {
    body: RigidBodyHandle,
    force_mn: Vector,
    local_point_mm: Vector,
    frame_velocity: Vector,
}

/// The live sandbox: its model, the FE wing, the Rapier world, the body and the observers.
pub struct Sandbox {
    pub model: SandboxModel,
    pub fe: CoupledWing,
    pub world: ObstacleWorld,
    pub body: BodyRotation,
    pub t: f64,
    pub steps_done: usize,
    pub obs: Observers,
    /// Mean contact force on the wing over the last coupled step [N], and the force Rapier's
    /// obstacle bodies received for that step [N] (action = reaction: they sum to zero).
    pub last_wing_force: Vector,
    pub last_obstacle_force: Vector,
    /// A prescribed transverse force on the wing, (x [m], F·e_w [N]) at time t, applied through
    /// the same load path as the contact forces (for tests and for driving the wing by hand).
    pub prescribed_force: Option<PrescribedForce>,
    /// Where the time series goes row by row at `record.every` (see `stream_timeseries`).
    timeseries: Option<Box<dyn RowSink>>,
    streamed: bool,
    /// Most activity groups awake at once so far.
    pub most_awake: usize,
    /// Path length of the root so far [m].
    pub distance_flown_m: f64,
    scratch: Scratch,
}

impl Sandbox {
    pub fn new(scene: Scene) -> Result<Self> {
        let wing = scene.wing_params()?;
        let src = scene.source.clone();
        let deflection = scene.deflection(&wing);
        let n_sub = scene.time.fe_substeps;
        let h_fe = scene.time.dt_s / n_sub as f64;
        let plane = StrokePlane::new(
            scene.body.root_position_m,
            scene.kinematics.stroke_axis,
            scene.wing.span_direction_at_zero,
        );
        let mut body = BodyRotation::default();
        if let Some(f) = &scene.flight {
            let v = f.velocity_m_s;
            body.v_m_s = Vector::new(v[0], v[1], v[2]);
        }
        let fe = CoupledWing::new(
            &wing,
            scene.wing.case,
            scene.wing.damping_ratio,
            deflection,
            h_fe,
            scene.record.energy,
            root_pose(&scene, &body, 0.0, 0.0),
        )
        .map_err(|e| Error::Other(format!("{src}: {e}")))?;
        // the contact acts on the vein locally: its mass is one element's, ρA·ℓ_e
        let k = scene.contact.normal_stiffness_n_per_m;
        let m_el = fe.min_element_mass_kg();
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
        if fe.contact_is_explicit() {
            let h_max = stable_step(m_el, k, c);
            if h_fe > h_max {
                return Err(Error::invalid(
                    &src,
                    "time.dt_s",
                    format!(
                        "the FE step dt_s/fe_substeps = {h_fe:.3e} s is too large for contact.normal_stiffness_n_per_m = {k} with the small-deflection wing (explicit contact): the largest stable FE step is {:.3e} s (dt_s <= {:.3e} s with {n_sub} substeps)",
                        floor_4(h_max),
                        floor_4(h_max * n_sub as f64)
                    ),
                ));
            }
        }
        let world = ObstacleWorld::build_with(&scene, scene.activity.enabled)?;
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
                format!("{} s is too large for contact.normal_stiffness_n_per_m = {k} on the lightest obstacle body ({m_obst:.3e} kg): the largest stable step is {:.3e} s", scene.time.dt_s, floor_4(dt_max)),
            ));
        }
        let radius_mm = m_to_mm(wing.min_diameter_m() / 2.0);
        let n_tracked = world.tracked;
        let model = SandboxModel {
            law: ContactLaw {
                stiffness_n_per_m: k,
                damping_ns_per_m: c,
                friction: scene.contact.friction,
                slip_velocity_m_s: 1e-3,
            },
            plane,
            radius_mm,
            chord_mm: m_to_mm(scene.wing.membrane_chord_m),
            margin_mm: fe.form.info().contact_margin_frac * radius_mm,
            h_fe,
            n_sub,
            deflection,
            wing,
            scene,
        };
        let mut obs = Observers::new(n_tracked, model.scene.contact.strike_gap_s);
        obs.max_samples = model.scene.record.max_samples;
        obs.max_strike_histories = model.scene.record.max_strike_histories;
        let mut sb = Sandbox {
            obs,
            model,
            fe,
            world,
            body,
            t: 0.0,
            steps_done: 0,
            last_wing_force: Vector::ZERO,
            last_obstacle_force: Vector::ZERO,
            prescribed_force: None,
            timeseries: None,
            streamed: false,
            most_awake: 0,
            distance_flown_m: 0.0,
            scratch: Scratch::default(),
        };
        // the dormant stems within reach of the first step wake now
        sb.find_candidates(sb.model.scene.time.dt_s);
        sb.wake_near_wing();
        sb.world.ready();
        sb.most_awake = sb.world.awake.len();
        // no obstacle may overlap the wing at t = 0
        let root = sb.root_pose(0.0);
        sb.pose_proxies(&root, false, 0.0);
        let aabb = sb.wing_pose().aabb(0.0);
        let mut cands = vec![];
        candidates(&sb.world, aabb, &mut cands);
        let mut found = vec![];
        detect(&sb.world, &sb.wing_pose(), &cands, 0.0, &mut found);
        if let Some(c) = found.first() {
            let name = &sb.world.obstacles[c.obstacle].name;
            return Err(Error::invalid(&src, name, format!("overlaps the wing at t = 0 (depth {:.3e} m): move it or start the stroke elsewhere", mm_to_m(c.depth))));
        }
        Ok(sb)
    }

    /// The scene and the wing of the sandbox.
    pub fn scene(&self) -> &Scene {
        &self.model.scene
    }
    pub fn wing(&self) -> &WingParams {
        &self.model.wing
    }

    /// The proxies as posed last.
    fn wing_pose(&self) -> WingPose<'_> {
        WingPose {
            nodes: &self.scratch.nodes_mm,
            radius: self.model.radius_mm,
            chord: self.model.chord_mm,
            chord_dir: -self.model.plane.axis,
        }
    }

    /// The root's pose at t (within the current coupled step).
    pub fn root_pose(&self, t: f64) -> RootPose {
        root_pose(&self.model.scene, &self.body, self.t, t)
    }

    /// Stage 2: the proxies' nodes [mm] from the current or the predicted FE configuration,
    /// turned rigidly by `extra_angle` about the root (for the swept box).
    fn pose_proxies(&mut self, root: &RootPose, predicted: bool, extra_angle: f64) {
        let s = &mut self.scratch;
        self.fe.node_positions(root, predicted, &mut s.nodes_plane);
        let (c, sn) = (extra_angle.cos(), extra_angle.sin());
        let plane = &self.model.plane.translated(root.offset_m);
        s.nodes_mm.clear();
        s.nodes_mm.extend(
            s.nodes_plane
                .iter()
                .map(|p| plane.world_mm([p[0] * c - p[1] * sn, p[0] * sn + p[1] * c, p[2]])),
        );
    }

    /// Mass of the lightest obstacle body [kg] (∞ without movable obstacles).
    fn lightest_obstacle_kg(&self) -> f64 {
        self.world
            .obstacles
            .iter()
            .map(|o| o.min_mass_kg)
            .fold(f64::INFINITY, f64::min)
    }

    /// Largest stable coupled step for this contact law (see `new`).
    pub fn stable_dt_s(&self) -> f64 {
        let (k, c) = (
            self.model.law.stiffness_n_per_m,
            self.model.law.damping_ns_per_m,
        );
        let obstacle_side = stable_step(self.lightest_obstacle_kg(), k, c);
        if self.fe.contact_is_explicit() {
            let m_el = self.fe.min_element_mass_kg();
            (stable_step(m_el, k, c) * self.model.n_sub as f64).min(obstacle_side)
        } else {
            obstacle_side
        }
    }

    /// One coupled step (see the module's stages). Fails only when the large wing's Newton
    /// iterations fail even at h/64.
    pub fn step(&mut self) -> Result<()> {
        let dt = self.model.scene.time.dt_s;
        let x_before = self.root_pose(self.t).offset_m;
        self.find_candidates(dt);
        self.scratch.obstacle_loads.clear();
        self.scratch.clamp_moment_sum = 0.0;
        self.last_wing_force = Vector::ZERO;
        let h = self.model.h_fe;
        for k in 0..self.model.n_sub {
            let t0 = self.t + k as f64 * h;
            let t1 = t0 + h;
            let root = self.root_pose(t1);
            if self.scratch.cands.is_empty() {
                self.scratch.contacts.clear();
            } else {
                self.pose_proxies(&root, true, 0.0);
                self.detect_contacts();
            }
            self.fe_substep(t1)?;
            self.obstacle_reactions(root, h, dt);
            self.observe_substep(root, t1);
        }
        self.activity(dt);
        self.rapier_step(dt);
        self.t += dt;
        self.steps_done += 1;
        self.distance_flown_m += (self.root_pose(self.t).offset_m - x_before).length();
        let every = self.model.scene.record.every;
        if self.steps_done.is_multiple_of(every) {
            self.record()?;
        }
        self.guard()
    }

    /// Streams the time series: every `record.every` steps a row of
    /// [`timeseries_header`](super::observe::timeseries_header) goes to `sink` (at full
    /// resolution however long the run; the kept samples are decimated to their budget), and
    /// `finish` finishes it.
    pub fn stream_timeseries(&mut self, sink: Box<dyn RowSink>) {
        self.timeseries = Some(sink);
        self.streamed = true;
    }

    /// The run's cost before it starts: steps × a per-step cost from this machine's benchmarks
    /// (an FE step of 0.013 µs per element small, 0.28 µs large; a Rapier step of 5 µs plus
    /// 1.2 µs per dynamic body), and the memory the kept samples and the world will take.
    pub fn estimate(&self) -> RunEstimate {
        let sc = &self.model.scene;
        let coupled_steps = self.total_steps();
        let fe_steps = coupled_steps * self.model.n_sub;
        let n_el = self.fe.nodes_x().len() - 1;
        let fe_step_s = n_el as f64 * self.fe.form.info().step_cost_per_element_s;
        let dynamic_bodies = self
            .world
            .bodies
            .iter()
            .filter(|b| b.1.is_dynamic())
            .count();
        let rapier_step_s = 5e-6 + 1.2e-6 * dynamic_bodies as f64;
        let seconds = fe_steps as f64 * fe_step_s + coupled_steps as f64 * rapier_step_s;
        // a sample holds the tracked obstacles (their outlines: a stem's links)
        let per_obstacle: usize = self.world.obstacles[..self.world.tracked]
            .iter()
            .map(|o| 64 + 24 * self.world.poses_len(o).max(4))
            .sum();
        let sample_bytes = 200 + 16 * (n_el + 1) + per_obstacle;
        let samples = (coupled_steps / sc.record.every).min(sc.record.max_samples);
        RunEstimate {
            coupled_steps,
            fe_steps,
            dynamic_bodies,
            seconds,
            kept_bytes: samples * sample_bytes,
        }
    }

    /// The columns of this run's time series (see [`timeseries_header`](super::observe::timeseries_header)).
    pub fn timeseries_header(&self) -> Vec<String> {
        super::observe::timeseries_header(
            self.world.tracked_names(),
            self.model.scene.flight.is_some(),
        )
    }

    /// Whether the time series went to a sink rather than only to the kept samples.
    pub fn timeseries_streamed(&self) -> bool {
        self.streamed
    }

    fn diverged_tip_spans(&self) -> f64 {
        self.fe.form.info().diverged_tip_spans
    }

    /// Stage 9: the run has not blown up: the wing's state is finite and within reach of its
    /// span, the body's rate finite, and the coupling's energy balance within 5× its largest
    /// term (a smaller miss is a warning at the end). Else an error naming the time, the step, what diverged and the likely cause.
    fn guard(&self) -> Result<()> {
        let l = self.model.wing.total_length_m();
        let root = self.root_pose(self.t);
        let tip = self.fe.tip_deflection(&root);
        let m_base = self.fe.base_moment();
        // the balance once the contacts have done measurable work (its first substeps are
        // ratios of round-off)
        let e = &self.obs.energy;
        let balance = if self.prescribed_force.is_none()
            && (e.largest_term > GUARD_ENERGY_FLOOR_J || !e.largest_term.is_finite())
        {
            e.error()
        } else {
            0.0
        };
        let what = if !(tip.is_finite() && m_base.is_finite() && self.fe.hinge_angle().is_finite())
        {
            Some("the wing's state is not finite".to_string())
        } else if tip.abs() > self.diverged_tip_spans() * l {
            Some(format!(
                "the tip is {:.3e} m across the root's span direction, {:.1} spans",
                tip,
                tip.abs() / l
            ))
        } else if !self.body.omega.is_finite() {
            Some("the body's rate is not finite".to_string())
        } else if !balance.is_finite() || balance.abs() > DIVERGED_ENERGY_BALANCE {
            Some(format!(
                "the coupling energy balance is off by {:.3e} of its largest term",
                balance
            ))
        } else {
            None
        };
        match what {
            None => Ok(()),
            Some(w) => {
                let sc = &self.model.scene;
                Err(Error::Other(format!(
                    "{}: the run diverged at t = {:.6e} s (coupled step {}): {w}; likely cause: the contact (contact.normal_stiffness_n_per_m = {}, contact.friction = {}) too stiff for time.dt_s = {:e} s with {} FE substeps: reduce dt_s, raise fe_substeps, or soften the contact",
                    sc.source,
                    self.t,
                    self.steps_done,
                    sc.contact.normal_stiffness_n_per_m,
                    sc.contact.friction,
                    sc.time.dt_s,
                    sc.time.fe_substeps
                )))
            }
        }
    }

    /// Stage 1: candidate colliders for the wing's box now and turned rigidly to t + dt.
    fn find_candidates(&mut self, dt: f64) {
        let r0 = self.root_pose(self.t);
        let r1 = self.root_pose(self.t + dt);
        let margin = 0.05 + self.model.margin_mm;
        self.pose_proxies(&r0, false, 0.0);
        let mut aabb = self.wing_pose().aabb(margin);
        let r0_moved = RootPose {
            offset_m: r1.offset_m,
            ..r0
        };
        self.pose_proxies(&r0_moved, false, r1.angle - r0.angle);
        aabb.merge(&self.wing_pose().aabb(margin));
        self.scratch.swept = SweptBox(aabb);
        candidates(&self.world, aabb, &mut self.scratch.cands);
    }

    /// Wakes the dormant groups within `activity.wake_margin_m` of the wing's swept box.
    fn wake_near_wing(&mut self) {
        let margin = m_to_mm(self.model.scene.activity.wake_margin_m);
        let region = self.scratch.swept.0.loosened(margin);
        self.world.wake_near(&region, &mut self.scratch.groups);
    }

    /// Stage 7a, activity: the dormant groups the wing nears wake (built in Rapier, their
    /// colliders in the broad phase from this step on, in contact queries from the next); the
    /// calm ones beyond twice the margin and out of every strike go dormant.
    fn activity(&mut self, dt: f64) {
        let a = &self.model.scene.activity;
        if !a.enabled {
            return;
        }
        let keep = self
            .scratch
            .swept
            .0
            .loosened(2.0 * m_to_mm(a.wake_margin_m));
        let fraction = a.sleep_energy_fraction;
        let margin = m_to_mm(a.wake_margin_m);
        self.wake_near_wing();
        self.world.wake_near_awake(margin, &mut self.scratch.groups);
        let obs = &self.obs;
        self.world
            .sleep_calm(dt, fraction, &keep, &|o| obs.in_strike(o));
        self.most_awake = self.most_awake.max(self.world.awake.len());
    }

    /// Stage 3: parry's contacts of the posed proxies, with the obstacle points' velocities.
    fn detect_contacts(&mut self) {
        let mut geoms = std::mem::take(&mut self.scratch.geoms);
        let t_obstacles = self.t;
        detect(
            &self.world,
            &self.wing_pose(),
            &self.scratch.cands,
            self.model.margin_mm,
            &mut geoms,
        );
        let s = &mut self.scratch;
        s.contacts.clear();
        s.contacts.extend(geoms.iter().map(|g| {
            let body = self.world.colliders[g.collider].parent().unwrap();
            WingContact {
                geom: *g,
                v_obstacle: self.world.bodies[body].velocity_at_point(g.point_obstacle),
                obstacle_time_s: t_obstacles,
            }
        }));
        s.geoms = geoms;
    }

    /// Stages 4–5: the contact (and prescribed) loads and one FE substep.
    fn fe_substep(&mut self, t1: f64) -> Result<()> {
        let prescribed = self.prescribed_force.as_ref().map(|pf| pf(t1));
        let (scene, body, t_step) = (&self.model.scene, self.body, self.t);
        let root = |t: f64| root_pose(scene, &body, t_step, t);
        let s = &mut self.scratch;
        let work = self
            .fe
            .substep(
                &self.model.plane,
                &self.model.law,
                &root,
                t1,
                &s.contacts,
                &s.nodes_plane,
                prescribed,
            )
            .map_err(|e| Error::Other(format!("{}: {e}", self.model.scene.source)))?;
        self.obs.energy.contact_work_on_wing += work;
        s.clamp_moment_sum += self.fe.clamp_moment();
        Ok(())
    }

    /// Stage 6: the reactions on the obstacles (applied in the Rapier step) and the energy of
    /// the contacts over the substep (trapezoidal, as the wing's step).
    fn obstacle_reactions(&mut self, root: RootPose, h: f64, dt: f64) {
        let s = &mut self.scratch;
        let law = &self.model.law;
        let e = &mut self.obs.energy;
        let ew = self.model.plane.transverse_dir(root.angle);
        s.observed.clear();
        // the second halves of the last substep's forces, then the first of this one's
        s.obstacle_loads.append(&mut s.carried_loads);
        let (mut penalty, mut p_damp, mut p_fric) = (0.0, 0.0, 0.0);
        let mut on_wing = Vector::ZERO;
        for r in &self.fe.results {
            let c = &s.contacts[r.contact];
            let f = &r.force;
            on_wing += f.on_wing;
            p_damp += law.damping_ns_per_m * f.depth_rate_m_s.powi(2);
            p_fric += f.friction_power;
            penalty += 0.5 * law.stiffness_n_per_m * f.depth_m * f.depth_m;
            let body = self.world.colliders[c.geom.collider].parent().unwrap();
            let load = ObstacleLoad {
                body,
                force_mn: force_n_to_mn(arr(-f.on_wing)) * (0.5 * h / dt),
                local_point_mm: self.world.bodies[body]
                    .position()
                    .inverse_transform_point(c.geom.point_obstacle),
                frame_velocity: r.frame_velocity,
            };
            s.obstacle_loads.push(load);
            s.carried_loads.push(load);
            s.observed.push(SubstepContact {
                obstacle: c.geom.obstacle,
                transverse_force: f.on_wing.dot(ew),
                normal_force: f.normal_force,
                x_m: r.x_m,
            });
        }
        // the impulse the wing's step took: ½h(F₀ + F₁)
        self.last_wing_force += (s.last_substep_force + on_wing) * (0.5 * h / dt);
        s.last_substep_force = on_wing;
        e.damping_dissipation += 0.5 * h * (s.last_powers.0 + p_damp);
        e.friction_dissipation += 0.5 * h * (s.last_powers.1 + p_fric);
        s.last_powers = (p_damp, p_fric);
        e.penalty_energy = penalty;
        e.track_scale();
    }

    /// Observers after each substep: strikes, peaks.
    fn observe_substep(&mut self, root: RootPose, t1: f64) {
        let (base_moment, peak_stress) = self.fe.base_moment_and_peak_stress();
        let out = WingOutputs {
            base_moment,
            peak_stress,
            hinge_angle: self.fe.hinge_angle(),
            tip_deflection: self.fe.tip_deflection(&root),
            buckled: self.fe.is_buckled(),
        };
        let names = |o: usize| self.world.obstacles[o].name.clone();
        self.obs.after_substep(
            t1,
            self.model.h_fe,
            &out,
            &self.scratch.observed,
            self.body.omega,
            &names,
        );
    }

    /// Stage 7: the reactions and the base torque into Rapier, one Rapier step, the body's
    /// rotation.
    fn rapier_step(&mut self, dt: f64) {
        let s = &mut self.scratch;
        for l in &s.obstacle_loads {
            let b = &mut self.world.bodies[l.body];
            let p = *b.position() * l.local_point_mm;
            b.add_force_at_point(l.force_mn, p, true);
        }
        let before: Vec<Vector> = s
            .obstacle_loads
            .iter()
            .map(|l| *self.world.bodies[l.body].position() * l.local_point_mm)
            .collect();
        self.last_obstacle_force = self
            .world
            .awake_bodies()
            .map(|b| self.world.bodies[b].user_force())
            .fold(Vector::ZERO, |a, b| a + b)
            / MN_PER_N;
        let axis = self.model.plane.axis;
        if let Some(b) = self.world.insect_body {
            // the moment the wing exerts on the body is −M_clamp, about the stroke axis
            let tau = -self.scratch.clamp_moment_sum / self.model.n_sub as f64;
            self.world.bodies[b].add_torque(torque_nm_to_mnmm(arr(axis * tau)), true);
            // in free flight, the wing passes its contact load on to the body (the wing's own
            // inertia neglected), plus the cruise control's thrust − drag
            if let Some(f) = self.free_flight_force() {
                self.world.bodies[b].add_force(force_n_to_mn(arr(f)), true);
            }
        }
        self.world.step();
        self.world.reset_forces();
        // the reactions' work on the obstacles: force × the displacement Rapier gave their
        // points, relative to the wing's energy frame
        let s = &self.scratch;
        for (l, p0) in s.obstacle_loads.iter().zip(before) {
            let p1 = *self.world.bodies[l.body].position() * l.local_point_mm;
            let d_m = (p1 - p0) / MM_PER_M - l.frame_velocity * dt;
            self.obs.energy.contact_work_on_obstacles += (l.force_mn / MN_PER_N).dot(d_m);
        }
        if let (Some(b), true) = (self.world.insect_body, self.flies_free()) {
            // the displacement over the step, then the new velocity
            let v = self.world.bodies[b].linvel() * (MS_PER_S / MM_PER_M);
            self.body.x_m = Vector::from(point_mm_to_m(self.world.bodies[b].translation()))
                - Vector::from(self.model.scene.body.root_position_m);
            self.body.v_m_s = v;
        }
        if let (Some(b), true) = (self.world.insect_body, self.body_is_free()) {
            // the angle the wing was turned through over the step, then the new rate
            self.body.angle += self.body.omega * dt;
            let w = angvel_per_ms_to_per_s(self.world.bodies[b].angvel());
            let omega = Vector::new(w[0], w[1], w[2]).dot(axis);
            self.body.alpha = (omega - self.body.omega) / dt;
            self.body.omega = omega;
        }
    }

    /// Stage 8: a row of the time series every `record.every` steps, streamed when a sink is
    /// set, and kept as a sample every `record.every × sample_stride` steps.
    fn record(&mut self) -> Result<()> {
        let keep = self
            .steps_done
            .is_multiple_of(self.model.scene.record.every * self.obs.sample_stride);
        if !keep && self.timeseries.is_none() {
            return Ok(());
        }
        let sample = self.current_sample();
        if let Some(sink) = &mut self.timeseries {
            sample.row_into(&mut self.scratch.row);
            if let Err(e) = sink.push(&self.scratch.row) {
                self.timeseries = None;
                return Err(e);
            }
        }
        if keep {
            self.obs.keep_sample(sample);
        }
        Ok(())
    }

    /// The wing, the root, the obstacles and the contacts now (a row of the time series, and
    /// what the viewer draws).
    pub fn current_sample(&self) -> Sample {
        let root = self.root_pose(self.t);
        let w = &self.world;
        let obstacle_pos = (0..w.tracked)
            .map(|o| point_mm_to_m(w.top_position_mm(o)))
            .collect();
        let outlines = (0..w.tracked)
            .map(|o| {
                let poses = w.poses(o);
                match w.obstacles[o].kind {
                    super::world::ObstacleKind::Leaf => {
                        let he = w.leaf_half_extents_mm(o);
                        [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
                            .iter()
                            .map(|(a, c)| {
                                point_mm_to_m(poses[0] * Vector::new(a * he.x, 0.0, c * he.z))
                            })
                            .collect()
                    }
                    _ => poses.iter().map(|p| point_mm_to_m(p.translation)).collect(),
                }
            })
            .collect();
        let s = &self.scratch;
        let contacts = self
            .fe
            .results
            .iter()
            .map(|r| {
                let c = &s.contacts[r.contact];
                (
                    c.geom.obstacle,
                    point_mm_to_m(c.geom.point_obstacle),
                    arr(-r.force.on_wing),
                )
            })
            .collect();
        Sample {
            root_offset: self.model.scene.flight.as_ref().map(|_| arr(root.offset_m)),
            wing_nodes: self.fe.nodes_in_root_frame(&root),
            outlines,
            contacts,
            t: self.t,
            stroke_angle: root.angle,
            base_moment: self.fe.base_moment(),
            clamp_moment: self.fe.clamp_moment(),
            hinge_angle: self.fe.hinge_angle(),
            hinge_buckled: self.fe.hinge_code(),
            tip_deflection: self.fe.tip_deflection(&root),
            peak_stress_so_far: self.obs.peak_stress.0,
            body_omega: self.body.omega,
            obstacle_force: self.obs.last_force.iter().map(|f| f.0).collect(),
            obstacle_x: self.obs.last_force.iter().map(|f| f.1).collect(),
            obstacle_pos,
        }
    }

    /// Number of coupled steps of the scene's duration.
    pub fn total_steps(&self) -> usize {
        (self.model.scene.duration_s() / self.model.scene.time.dt_s).round() as usize
    }

    /// Closes strikes still open at the end of the run, and the streamed time series.
    pub fn finish(&mut self) -> Result<()> {
        self.obs.finish(self.body.omega);
        match self.timeseries.take() {
            Some(mut sink) => sink.finish(),
            None => Ok(()),
        }
    }

    /// Body type of the scene, for reports.
    pub fn body_is_free(&self) -> bool {
        self.model.scene.body.kind == BodyKind::Free
    }

    /// Whether the body's translation is integrated (flight.kind = "free").
    pub fn flies_free(&self) -> bool {
        self.model
            .scene
            .flight
            .as_ref()
            .is_some_and(|f| f.kind == FlightKind::Free)
    }

    /// The force on the free-flying body over the coupled step [N]: the contact force the wing
    /// took (passed on at its root) and, with a cruise speed, m (v_set − v·d)/τ along d.
    fn free_flight_force(&self) -> Option<Vector> {
        let f = self
            .model
            .scene
            .flight
            .as_ref()
            .filter(|f| f.kind == FlightKind::Free)?;
        let mut force = self.last_wing_force;
        if let Some(v_set) = f.cruise_speed_m_s {
            let d = Vector::from(f.velocity_m_s).normalize();
            let m = f.mass_kg.or(self.model.scene.body.mass_kg).unwrap();
            force += d * (m * (v_set - self.body.v_m_s.dot(d)) / f.speed_time_constant_s);
        }
        Some(force)
    }
}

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

fn arr(v: Vector) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// Activity groups (a stem with its leaves, or a leaf on the ground) over a run.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ActivitySummary {
    pub groups: usize,
    /// Awake at the end, and at most at once.
    pub awake_at_end: usize,
    pub most_awake: usize,
    /// Times a group woke, and went dormant.
    pub wakes: usize,
    pub sleeps: usize,
}

/// What a run will cost (see [`Sandbox::estimate`]): a model, good to about a factor 2 here.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct RunEstimate {
    pub coupled_steps: usize,
    pub fe_steps: usize,
    pub dynamic_bodies: usize,
    /// Wall time on one core of the benchmark machine [s].
    pub seconds: f64,
    /// The kept samples at their budget [bytes].
    pub kept_bytes: usize,
}

impl std::fmt::Display for RunEstimate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} coupled steps ({} FE steps, {} dynamic bodies awake at the start): about {:.3} s and {:.1} MB of kept samples",
            self.coupled_steps,
            self.fe_steps,
            self.dynamic_bodies,
            self.seconds,
            self.kept_bytes as f64 / 1e6
        )
    }
}

/// The summary of a run (`wingstrike run --json`).
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    pub scene: String,
    /// The wing's beam theory: "small" or "large".
    pub deflection: Deflection,
    pub duration: f64,
    pub steps: usize,
    /// The strikes (contact episodes with one obstacle).
    pub collisions: Vec<Collision>,
    pub energy_error: f64,
    pub energy: CouplingEnergy,
    /// Largest stable coupled step [s]; absent when nothing limits it (fixed obstacles only,
    /// large wing).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stable_dt: Option<f64>,
    pub max_tip_deflection: f64,
    pub max_hinge_angle: f64,
    /// Largest outer-fibre bending strain σ_peak/E of the run.
    pub max_bending_strain: f64,
    /// Newton iterations per FE step (1 for the small wing).
    pub newton_iterations_per_step: f64,
    /// Where the run left the range in which the FE wing is honest.
    pub warnings: Vec<String>,
    /// Coupled steps between the rows of the time series: `record.every`, doubled as often as
    /// the kept samples reached their budget (`observe::MAX_SAMPLES`).
    pub recorded_every_steps: usize,
    /// Dormant stems and sleeping bodies over the run.
    pub activity: ActivitySummary,
    /// In flight: the root's path length [m] and the strikes per metre of it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub distance_flown_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub strikes_per_metre: Option<f64>,
    /// `ok`, or `failed` with the `error` that stopped the run.
    pub status: RunStatus,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// Bending strain above which the linear elastic vein is doubtful (any beam theory).
pub const STRAIN_LIMIT: f64 = 0.02;
/// A coupling energy balance off by more than this multiple of its largest term has diverged
/// (checked once the largest term exceeds `GUARD_ENERGY_FLOOR_J`, and not under a prescribed
/// force, whose work the balance leaves out). Legitimate runs stay below 1 even in the first
/// substeps of a contact, where the terms are small; a blow-up grows without bound.
pub const DIVERGED_ENERGY_BALANCE: f64 = 5.0;
pub const GUARD_ENERGY_FLOOR_J: f64 = 1e-12;
/// A run whose final coupling balance is off by more than this fraction fails (exit non-zero,
/// results kept with status `failed`); between 0.5 % and this, a warning.
pub const FAILED_ENERGY_BALANCE: f64 = 0.5;
/// A coupling energy balance off by more than this fraction of its largest term is reported.
pub const ENERGY_BALANCE_LIMIT: f64 = 0.005;
/// √(k/m)·dt above which an obstacle's explicit side is named as the likely cause.
pub const OBSTACLE_RESOLUTION: f64 = 0.01;

/// Runs a scene to its end; `progress(done, total)` after each coupled step.
pub fn run_scene(
    scene: Scene,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<(Sandbox, RunSummary)> {
    let (sb, summary, failure) = run_scene_keeping(scene, progress)?;
    match failure {
        Some(e) => Err(e),
        None => Ok((sb, summary)),
    }
}

/// Runs a scene and keeps what a failed run had: the sandbox and its summary up to the failure
/// (`status = "failed"`, `error` set), and the error. Err only when the scene cannot start.
pub fn run_scene_keeping(
    scene: Scene,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<(Sandbox, RunSummary, Option<Error>)> {
    run_sandbox_keeping(Sandbox::new(scene)?, progress)
}

/// [`run_scene_keeping`] for a sandbox already built (with a streamed time series, say).
pub fn run_sandbox_keeping(
    mut sb: Sandbox,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<(Sandbox, RunSummary, Option<Error>)> {
    let n = sb.total_steps();
    let mut failure = None;
    for i in 0..n {
        if let Err(e) = sb.step() {
            failure = Some(e);
            break;
        }
        progress(i + 1, n);
    }
    if let Err(e) = sb.finish() {
        failure.get_or_insert(e);
    }
    let mut summary = sb.summary();
    // a run that ends with half its coupling energy unaccounted for is not an answer
    if failure.is_none()
        && sb.prescribed_force.is_none()
        && summary.energy_error.abs() > FAILED_ENERGY_BALANCE
    {
        let sc = sb.scene();
        failure = Some(Error::Other(format!(
            "{}: the run ended with its coupling energy balance off by {:.1} % of its largest term (more than {:.0} %): the contact (contact.normal_stiffness_n_per_m = {}, contact.friction = {}) is not resolved by time.dt_s = {:e} s; reduce dt_s or soften the contact",
            sc.source,
            100.0 * summary.energy_error,
            100.0 * FAILED_ENERGY_BALANCE,
            sc.contact.normal_stiffness_n_per_m,
            sc.contact.friction,
            sc.time.dt_s
        )));
    }
    if let Some(e) = &failure {
        summary.status = RunStatus::Failed;
        summary.error = Some(e.to_string());
    }
    Ok((sb, summary, failure))
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum RunStatus {
    Ok,
    /// Stopped early (a blow-up or a step that could not be solved): the results cover the run
    /// up to `duration`.
    Failed,
}

impl Sandbox {
    /// The run's summary so far, with its warnings.
    pub fn summary(&self) -> RunSummary {
        let w = &self.model.wing;
        let (sigma, x) = self.obs.peak_stress;
        let e = if x <= w.beam1.length_m {
            w.beam1.youngs_modulus_pa
        } else {
            w.beam2.youngs_modulus_pa
        };
        let mut summary = RunSummary {
            scene: self.model.scene.name.clone(),
            deflection: self.model.deflection,
            duration: self.t,
            steps: self.steps_done,
            collisions: self.obs.collisions.clone(),
            energy_error: self.obs.energy.error(),
            energy: self.obs.energy,
            stable_dt: Some(self.stable_dt_s()).filter(|x| x.is_finite()),
            max_tip_deflection: self.obs.max_tip_deflection,
            max_hinge_angle: self.obs.max_hinge_angle,
            max_bending_strain: sigma / e,
            newton_iterations_per_step: self.fe.newton_iterations_per_step(),
            warnings: vec![],
            recorded_every_steps: self.model.scene.record.every * self.obs.sample_stride,
            activity: ActivitySummary {
                groups: self.world.groups.len(),
                awake_at_end: self.world.awake.len(),
                most_awake: self.most_awake,
                wakes: self.world.groups.iter().map(|g| g.wakes).sum(),
                sleeps: self.world.groups.iter().map(|g| g.sleeps).sum(),
            },
            distance_flown_m: self
                .model
                .scene
                .flight
                .as_ref()
                .map(|_| self.distance_flown_m),
            strikes_per_metre: self
                .model
                .scene
                .flight
                .as_ref()
                .filter(|_| self.distance_flown_m > 0.0)
                .map(|_| self.obs.collisions.len() as f64 / self.distance_flown_m),
            status: RunStatus::Ok,
            error: None,
        };
        summary.warnings = self
            .fe
            .range_warnings(summary.max_tip_deflection, self.obs.max_hinge_angle);
        if summary.energy_error.abs() > ENERGY_BALANCE_LIMIT {
            // the usual cause: a light obstacle whose side of the coupling (explicit, the force
            // of the step held in Rapier's step) is resolved coarsely
            let k = self.model.law.stiffness_n_per_m;
            let m_obst = self.lightest_obstacle_kg();
            let dt = self.model.scene.time.dt_s;
            let wdt = (k / m_obst).sqrt() * dt;
            let hint = if wdt > OBSTACLE_RESOLUTION {
                format!(
                    "; the lightest obstacle ({m_obst:.3e} kg) has sqrt(k/m)*dt_s = {wdt:.3} and its side of the coupling is explicit: the balance closes as time.dt_s falls"
                )
            } else {
                String::new()
            };
            summary.warnings.push(format!(
                "coupling energy balance is off by {:.2} % of its largest term (limit {:.1} %){hint}",
                100.0 * summary.energy_error,
                100.0 * ENERGY_BALANCE_LIMIT
            ));
        }
        let (taken, short) = self.fe.snap_energies();
        if short > 1e-6 * (taken + short) {
            summary.warnings.push(format!(
                "the hinge snap took {:.3e} J of the {:.3e} J set (hinge.snap_fraction): at buckling the wing moved behind its root's rigid motion (an obstacle holding it), and scaling that motion cannot remove energy",
                taken,
                taken + short
            ));
        }
        if summary.max_bending_strain > STRAIN_LIMIT {
            summary.warnings.push(format!(
                "bending strain reached {:.1} %: beyond the linear elastic vein ({:.0} %)",
                100.0 * summary.max_bending_strain,
                100.0 * STRAIN_LIMIT
            ));
        }
        summary
    }
}
