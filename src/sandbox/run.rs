//! The coupled run. A sandbox is an immutable [`SandboxModel`], the evolving [`SandboxData`]
//! (cloneable, serialisable: a checkpoint) and a workspace of scratch. A coupled step of size dt
//! reads as named stages, each taking the model, the data and the workspace:
//! 1. **candidates**: obstacle colliders from Rapier's broad phase for the wing's box over the
//!    step, and the step's **divisions** (N parts of dt/N while a light obstacle is within
//!    reach, `SandboxModel::division_plan`; stages 2–3 run once per division);
//! 2. per FE substep h = dt/n (or of the division): **root pose** (once) → **proxies** (the wing's capsules and plates
//!    posed from the predicted FE configuration) → **contacts** (parry) → **FE substep** (the
//!    contact loads and, for an implicit wing, their tangent inside Newton) → **obstacle
//!    reactions** (equal and opposite, at the contact points) → **observers** (strikes, peaks,
//!    energy);
//! 3. **activity** (dormant groups wake, calm ones sleep), the **Rapier step** of the obstacles
//!    under the reactions, the free body under the base reaction torque; then **recording** and
//!    the **guard**.

use super::contact::{candidates, near_pairs, ContactPair, WingPose};
pub use super::model::{floor_4, stable_step, stroke, BodyRotation, RigidBodyState, SandboxModel};
use super::observe::{BodyRate, Observers, SubstepContact, WingOutputs};
pub use super::observe::{Collision, CouplingEnergy, Sample};
use super::units::*;
use super::wing::{substep, ContactResult, RootPose, SubstepInput, WingContact, WingView};
use super::world::ObstacleWorld;
use crate::error::{Error, Result};
use crate::fe::rotation::{exp_so3, mat_mul, mat_vec, transpose, M3};
use crate::fe::WingParams;
use crate::report::RowSink;
use rapier3d_f64::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// t ↦ (x [m], F·e_w [N]).
pub type PrescribedForce = Box<dyn Fn(f64) -> (f64, f64) + Send + Sync>;

/// Everything of a sandbox that evolves (as MuJoCo's mjData): cloneable and serialisable, so
/// that a run can be checkpointed and resumed bit for bit.
#[derive(Clone, Serialize, Deserialize)]
pub struct SandboxData {
    pub t: f64,
    pub steps_done: usize,
    /// Coupled steps divided near a light obstacle, and their parts.
    pub divided_steps: usize,
    pub division_parts: usize,
    pub body: BodyRotation,
    /// The FE wing's state (its formulation is the model's).
    pub wing: crate::fe::WingData,
    /// The Rapier side.
    pub world: ObstacleWorld,
    pub obs: Observers,
    pub coupling: Coupling,
    /// The last substep's contacts and the forces of those that pushed.
    pub contacts: Vec<WingContact>,
    pub results: Vec<ContactResult>,
    /// Mean contact force on the wing over the last coupled step [N], and the mean force
    /// Rapier's obstacle bodies received over it [N] (action = reaction: they sum to zero).
    pub last_wing_force: Vector,
    pub last_obstacle_force: Vector,
    /// Most activity groups awake at once so far.
    pub most_awake: usize,
    /// Path length of the root so far [m].
    pub distance_flown_m: f64,
    /// The hinge angle and the tip's section rotation at the end of the last coupled step
    /// [rad] (for the guard's jump test).
    pub guard_angles: [f64; 2],
}

/// What the coupling carries from one substep (or coupled step) to the next.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Coupling {
    /// The last substep's reactions (force [mN]), whose second half falls in the next substep.
    carried_loads: Vec<ObstacleLoad>,
    /// The last substep's damping and friction powers [W] and total contact force on the
    /// wing [N].
    last_powers: (f64, f64),
    last_substep_force: Vector,
}

/// A reaction on an obstacle body: force·h/(2dt) [mN], point in the body's frame [mm], and the
/// velocity of the wing's energy frame at it [m/s].
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
struct ObstacleLoad {
    body: RigidBodyHandle,
    force_mn: Vector,
    local_point_mm: Vector,
    frame_velocity: Vector,
}

/// True scratch: nothing here outlives a coupled step.
struct Workspace {
    pipeline: PhysicsPipeline,
    row: Vec<f64>,
    /// The wing's box over the coupled step [mm] (stage 1), and the groups near it.
    swept: Aabb,
    groups: Vec<usize>,
    nodes_plane: Vec<[f64; 3]>,
    nodes_mm: Vec<Vector>,
    /// The membrane proxy's chord direction at the pose of `nodes_mm` (world).
    chord_dir: Vector,
    cands: Vec<ColliderHandle>,
    pairs: Vec<ContactPair>,
    observed: Vec<SubstepContact>,
    /// Reactions of this coupled step, each contact's force at the ends of its substep halved
    /// (the trapezoidal rule the wing's Newmark step applies).
    obstacle_loads: Vec<ObstacleLoad>,
    clamp_moment_sum: f64,
    /// A rigid body's share: the clamp's impulse on the wing over this division, Σ ½h(R₀ + R₁)
    /// (force [N s], moment about the root [N m s]; wing frame).
    root_reaction_impulse: [f64; 6],
    /// The means over this division of the coupled step of the contact force on the wing
    /// and of the force on the obstacle bodies [N].
    wing_force: Vector,
    obstacle_force: Vector,
}

impl Workspace {
    fn new() -> Self {
        Workspace {
            pipeline: PhysicsPipeline::new(),
            row: vec![],
            swept: Aabb::new_invalid(),
            groups: vec![],
            nodes_plane: vec![],
            nodes_mm: vec![],
            chord_dir: Vector::ZERO,
            cands: vec![],
            pairs: vec![],
            observed: vec![],
            obstacle_loads: vec![],
            clamp_moment_sum: 0.0,
            root_reaction_impulse: [0.0; 6],
            wing_force: Vector::ZERO,
            obstacle_force: Vector::ZERO,
        }
    }
}

/// The live sandbox: its model, its data, a workspace, and the optional parts a caller plugs
/// in (a prescribed force, a streamed time series).
pub struct Sandbox {
    pub model: Arc<SandboxModel>,
    pub data: SandboxData,
    ws: Workspace,
    /// A prescribed transverse force on the wing, (x [m], F·e_w [N]) at time t, applied through
    /// the same load path as the contact forces (for tests and for driving the wing by hand).
    pub prescribed_force: Option<PrescribedForce>,
    /// Where the time series goes row by row at `record.every` (see `stream_timeseries`).
    timeseries: Option<Box<dyn RowSink>>,
    streamed: bool,
}

impl Sandbox {
    pub fn new(scene: Scene) -> Result<Self> {
        let model = Arc::new(SandboxModel::compile(scene)?);
        let data = Self::initial_data(&model)?;
        let mut sb = Sandbox::from_parts(model, data);
        // the dormant stems within reach of the first step wake now
        let dt = sb.model.scene.time.dt_s;
        sb.stage(|m, d, ws| find_candidates(m, d, ws, dt));
        sb.stage(wake_near_wing);
        sb.data.world.ready();
        sb.data.most_awake = sb.data.world.awake.len();
        sb.check_start()?;
        Ok(sb)
    }

    /// A sandbox of `model` in state `data` (a new run's, or a restored checkpoint's).
    pub fn from_parts(model: Arc<SandboxModel>, mut data: SandboxData) -> Self {
        data.world.attach(model.world.clone());
        Sandbox {
            model,
            data,
            ws: Workspace::new(),
            prescribed_force: None,
            timeseries: None,
            streamed: false,
        }
    }

    /// The data of a run at its start: the wing at rest in the root frame (an inertial-frame
    /// wing turning rigidly with a root that already turns), the obstacles built.
    fn initial_data(m: &SandboxModel) -> Result<SandboxData> {
        let mut body = BodyRotation::default();
        if let Some(f) = &m.scene.flight {
            let v = f.velocity_m_s;
            body.v_m_s = Vector::new(v[0], v[1], v[2]);
        }
        if m.body_is_rigid() {
            let b = &m.scene.body;
            let omega = Vector::from(mat_vec(&b.initial_axes(), b.angular_velocity_rad_s));
            let arm = Vector::from(m.scene.body.root_arm_m());
            body.v_m_s = Vector::from(b.velocity_m_s) + omega.cross(arm);
            body.rigid = Some(RigidBodyState {
                turn: crate::fe::rotation::IDENTITY,
                omega,
                omega_dot: Vector::ZERO,
                root_acceleration: omega.cross(omega.cross(arm)),
            });
        }
        let root0 = m.root_pose(&body, 0.0, 0.0);
        let wing = m
            .form
            .rest_state(root0.fe(), &mut crate::fe::formulation::NoLoad)
            .map_err(|e| e.within(&m.scene.source, None))?;
        let world = ObstacleWorld::new(m.world.clone())?;
        let contact = m.scene.contact_spec();
        let mut obs = Observers::new(m.world.tracked, contact.strike_gap_s);
        obs.max_samples = m.scene.record.max_samples;
        obs.max_strike_histories = m.scene.record.max_strike_histories;
        Ok(SandboxData {
            t: 0.0,
            steps_done: 0,
            divided_steps: 0,
            division_parts: 0,
            body,
            wing,
            world,
            obs,
            coupling: Coupling::default(),
            contacts: vec![],
            results: vec![],
            last_wing_force: Vector::ZERO,
            last_obstacle_force: Vector::ZERO,
            most_awake: 0,
            distance_flown_m: 0.0,
            guard_angles: [0.0; 2],
        })
    }

    /// No obstacle may overlap the wing at t = 0.
    fn check_start(&mut self) -> Result<()> {
        let root = self.root_pose(0.0);
        self.stage(|m, d, ws| pose_proxies(m, d, ws, &root, false, None));
        let aabb = wing_pose(&self.model, &self.ws).aabb(0.0);
        let mut cands = vec![];
        candidates(&self.data.world, aabb, &mut cands);
        let mut found = vec![];
        near_pairs(
            &self.data.world,
            &wing_pose(&self.model, &self.ws),
            &cands,
            0.0,
            &mut found,
        );
        match found.iter().find(|p| p.depth > 0.0) {
            Some(c) => {
                let name = &self.model.world.obstacles[c.obstacle].name;
                Err(Error::invalid(&self.model.scene.source, name, format!("overlaps the wing at t = 0 (depth {:.3e} m): move it or start the stroke elsewhere", mm_to_m(c.depth))))
            }
            None => Ok(()),
        }
    }

    /// Runs one stage on the model, the data and the workspace.
    fn stage<T>(
        &mut self,
        f: impl FnOnce(&SandboxModel, &mut SandboxData, &mut Workspace) -> T,
    ) -> T {
        f(&self.model, &mut self.data, &mut self.ws)
    }

    /// The immutable model the run was compiled into.
    pub fn model(&self) -> &SandboxModel {
        &self.model
    }
    /// The scene and the wing of the sandbox.
    pub fn scene(&self) -> &Scene {
        &self.model.scene
    }
    pub fn wing(&self) -> &WingParams {
        &self.model.wing
    }
    /// The FE wing's outputs.
    pub fn fe(&self) -> WingView<'_> {
        WingView {
            form: self.model.form.as_ref(),
            data: &self.data.wing,
        }
    }

    /// The root's pose at t (within the current coupled step).
    pub fn root_pose(&self, t: f64) -> RootPose {
        self.model.root_pose(&self.data.body, self.data.t, t)
    }

    /// Largest stable coupled step for this contact law (see `SandboxModel::compile`).
    pub fn stable_dt_s(&self) -> f64 {
        self.model.stable_dt_s()
    }

    /// One coupled step (see the module's stages). Fails when the wing's Newton iterations fail
    /// even at h/64, or when the guard finds a state no vein reaches.
    pub fn step(&mut self) -> Result<()> {
        let dt = self.model.scene.time.dt_s;
        let t_start = self.data.t;
        let x_before = self.root_pose(t_start).offset_m;
        self.stage(|m, d, ws| find_candidates(m, d, ws, dt));
        self.data.last_wing_force = Vector::ZERO;
        self.data.last_obstacle_force = Vector::ZERO;
        let (divisions, fe_steps, h) = self.model.division_plan(
            &self.data.world,
            &self.ws.cands,
            &self.data.contacts,
            &self.data.results,
        );
        for j in 1..=divisions {
            self.division(dt / divisions as f64, fe_steps, h, j == divisions)?;
            self.data.t = if j == divisions {
                t_start + dt
            } else {
                t_start + j as f64 * (dt / divisions as f64)
            };
        }
        self.data.steps_done += 1;
        if divisions > 1 {
            self.data.divided_steps += 1;
            self.data.division_parts += divisions as usize;
        }
        self.data.distance_flown_m += (self.root_pose(self.data.t).offset_m - x_before).length();
        let every = self.model.scene.record.every;
        if self.data.steps_done.is_multiple_of(every) {
            self.record()?;
        }
        guard(&self.model, &mut self.data, self.prescribed_force.is_some())
    }

    /// Stages 2–3 over one division of the coupled step (the whole step, or a part of it while
    /// a light obstacle is within reach): `fe_steps` FE substeps of h, then a Rapier step of
    /// `span` (the activity stage before the last division's).
    fn division(&mut self, span: f64, fe_steps: usize, h: f64, last: bool) -> Result<()> {
        self.ws.obstacle_loads.clear();
        self.ws.clamp_moment_sum = 0.0;
        self.ws.root_reaction_impulse = [0.0; 6];
        self.ws.wing_force = Vector::ZERO;
        for k in 0..fe_steps {
            let t1 = self.data.t + k as f64 * h + h;
            let root = self.root_pose(t1);
            if self.ws.cands.is_empty() {
                self.data.contacts.clear();
            } else {
                self.stage(|m, d, ws| {
                    pose_proxies(m, d, ws, &root, true, None);
                    detect_contacts(m, d, ws);
                });
            }
            let prescribed = self.prescribed_force.as_ref().map(|pf| pf(t1));
            self.stage(|m, d, ws| fe_substep(m, d, ws, t1, h, prescribed))?;
            self.stage(|m, d, ws| obstacle_reactions(m, d, ws, root, h, span));
            self.stage(|m, d, ws| observe_substep(m, d, ws, root, t1, h));
        }
        if last {
            let dt = self.model.scene.time.dt_s;
            self.stage(|m, d, ws| activity(m, d, ws, dt));
        }
        self.stage(|m, d, ws| rapier_step(m, d, ws, span, fe_steps));
        let share = span / self.model.scene.time.dt_s;
        self.data.last_wing_force += self.ws.wing_force * share;
        self.data.last_obstacle_force += self.ws.obstacle_force * share;
        Ok(())
    }

    /// Streams the time series: every `record.every` steps a row of
    /// [`timeseries_header`](super::observe::timeseries_header) goes to `sink` (at full
    /// resolution however long the run; the kept samples are decimated to their budget), and
    /// `finish` finishes it.
    pub fn stream_timeseries(&mut self, sink: Box<dyn RowSink>) {
        self.timeseries = Some(sink);
        self.streamed = true;
    }

    /// The sink of the streamed time series (a checkpoint notes how far it got).
    pub fn timeseries_sink(&mut self) -> Option<&mut (dyn RowSink + 'static)> {
        self.timeseries.as_deref_mut()
    }

    /// The columns of this run's time series (see [`timeseries_header`](super::observe::timeseries_header)).
    pub fn timeseries_header(&self) -> Vec<String> {
        super::observe::timeseries_header(
            self.model.world.tracked_names(),
            self.model.root_moves(),
            self.model.deflection == crate::fe::Deflection::Spatial,
        )
    }

    /// Whether the time series went to a sink rather than only to the kept samples.
    pub fn timeseries_streamed(&self) -> bool {
        self.streamed
    }

    /// Stage 8: a row of the time series every `record.every` steps, streamed when a sink is
    /// set, and kept as a sample every `record.every × sample_stride` steps.
    fn record(&mut self) -> Result<()> {
        let keep = self
            .data
            .steps_done
            .is_multiple_of(self.model.scene.record.every * self.data.obs.sample_stride);
        if !keep && self.timeseries.is_none() {
            return Ok(());
        }
        let sample = self.current_sample();
        if let Some(sink) = &mut self.timeseries {
            sample.row_into(&mut self.ws.row);
            if let Err(e) = sink.push(&self.ws.row) {
                self.timeseries = None;
                return Err(e);
            }
        }
        if keep {
            self.data.obs.keep_sample(sample);
        }
        Ok(())
    }

    /// The wing, the root, the obstacles and the contacts now (a row of the time series, and
    /// what the viewer draws).
    pub fn current_sample(&self) -> Sample {
        let root = self.root_pose(self.data.t);
        let (w, wm) = (&self.data.world, &self.model.world);
        let obstacle_pos = (0..wm.tracked)
            .map(|o| point_mm_to_m(w.top_position_mm(o)))
            .collect();
        let outlines = (0..wm.tracked).map(|o| outline(w, o)).collect();
        let d = &self.data;
        let contacts = d
            .results
            .iter()
            .map(|r| {
                (
                    d.contacts[r.contact].pair.obstacle,
                    point_mm_to_m(r.point_obstacle_mm),
                    arr(-r.force.on_wing),
                )
            })
            .collect();
        let fe = self.fe();
        Sample {
            root_offset: self.model.root_moves().then(|| arr(root.offset_m)),
            spatial: self.model.form.spatial_outputs(&d.wing, &root.fe()),
            wing_nodes: fe.nodes_in_root_frame(&root),
            outlines,
            contacts,
            t: d.t,
            stroke_angle: root.rotation.angle,
            base_moment: fe.base_moment(),
            clamp_moment: fe.clamp_moment(),
            hinge_angle: fe.hinge_angle(),
            hinge_buckled: fe.hinge_code(),
            tip_deflection: fe.tip_deflection(&root),
            peak_stress_so_far: d.obs.peak_stress.0,
            body_omega: body_rate(&self.model, &d.body).about_axis,
            obstacle_force: d.obs.last_force.iter().map(|f| f.0).collect(),
            obstacle_x: d.obs.last_force.iter().map(|f| f.1).collect(),
            obstacle_pos,
        }
    }

    /// Number of coupled steps of the scene's duration.
    pub fn total_steps(&self) -> usize {
        self.model.total_steps()
    }

    /// Closes strikes still open at the end of the run, and the streamed time series.
    pub fn finish(&mut self) -> Result<()> {
        self.data
            .obs
            .finish(body_rate(&self.model, &self.data.body));
        match self.timeseries.take() {
            Some(mut sink) => sink.finish(),
            None => Ok(()),
        }
    }

    /// A rigid body's and its wing's momenta now (world, SI): (body's linear momentum, body's
    /// angular momentum about the world's origin, the wing's linear, the wing's angular about
    /// the origin) [kg m/s, kg m²/s] (None without a rigid body).
    pub fn momenta(&self) -> Option<[Vector; 4]> {
        let (m, d) = (&self.model, &self.data);
        let rb = &d.world.bodies[d.world.insect_body.filter(|_| m.body_is_rigid())?];
        let mass = mg_to_kg(rb.mass());
        let v_cm = Vector::from(velocity_mm_ms_to_m_s(rb.linvel()));
        let x_cm = Vector::from(point_mm_to_m(rb.translation()));
        let omega = Vector::from(angvel_per_ms_to_per_s(rb.angvel()));
        let axes = mat_mul(&d.body.rigid?.turn, &m.scene.body.initial_axes());
        let inertia = m.scene.body.principal_inertia_kg_m2?;
        let w_body = crate::fe::rotation::mat_t_vec(&axes, arr(omega));
        let l_body = mat_vec(&axes, std::array::from_fn(|k| inertia[k] * w_body[k]));
        let body_l = Vector::from(l_body) + x_cm.cross(v_cm * mass);
        let p = &m.plane;
        let [pw, lw] = m.form.wing_momenta(&d.wing, p.components(d.body.v_m_s))?;
        let (pw, lw) = (p.vector(pw), p.vector(lw));
        let root = p.root_m + d.body.x_m;
        Some([v_cm * mass, body_l, pw, lw + root.cross(pw)])
    }

    /// Body type of the scene, for reports.
    pub fn body_is_free(&self) -> bool {
        self.model.body_is_free()
    }
}

/// An obstacle's outline [m] (stems: link centres; leaves: the blade's four corners; shapes:
/// their position).
fn outline(w: &ObstacleWorld, o: usize) -> Vec<[f64; 3]> {
    let poses = w.poses(o);
    match (w.model.obstacles[o].kind, poses.first()) {
        (super::world::ObstacleKind::Leaf, Some(p0)) => {
            let he = w.model.leaf_half_extents_mm(o);
            [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
                .iter()
                .map(|(a, c)| point_mm_to_m(*p0 * Vector::new(a * he.x, 0.0, c * he.z)))
                .collect()
        }
        _ => poses.iter().map(|p| point_mm_to_m(p.translation)).collect(),
    }
}

/// The proxies as posed last.
fn wing_pose<'a>(m: &SandboxModel, ws: &'a Workspace) -> WingPose<'a> {
    WingPose {
        nodes: &ws.nodes_mm,
        radius: m.radius_mm,
        chord: m.chord_mm,
        chord_dir: ws.chord_dir,
    }
}

/// Stage 2: the proxies' nodes [mm] from the current or the predicted FE configuration, turned
/// rigidly by `turn` about the root (wing-frame rotation, for the swept box).
fn pose_proxies(
    m: &SandboxModel,
    d: &mut SandboxData,
    ws: &mut Workspace,
    root: &RootPose,
    predicted: bool,
    turn: Option<&M3>,
) {
    m.form
        .node_positions(&mut d.wing, &root.fe(), predicted, &mut ws.nodes_plane);
    let plane = &m.plane.translated(root.offset_m);
    ws.chord_dir = root.chord_dir(plane);
    ws.nodes_mm.clear();
    match turn {
        None => ws
            .nodes_mm
            .extend(ws.nodes_plane.iter().map(|p| plane.world_mm(*p))),
        Some(r) => {
            ws.nodes_mm.extend(
                ws.nodes_plane
                    .iter()
                    .map(|p| plane.world_mm(mat_vec(r, *p))),
            );
            ws.chord_dir = plane.vector(mat_vec(r, plane.components(ws.chord_dir)));
        }
    }
}

/// The root's rigid turn from pose `r0` to `r1`, R₁R₀ᵀ (wing frame).
fn root_turn(r0: &RootPose, r1: &RootPose) -> M3 {
    let (a0, a1) = (r0.rotation, r1.rotation);
    if a0.is_planar() && a1.is_planar() {
        exp_so3([0.0, 0.0, a1.angle - a0.angle])
    } else {
        mat_mul(&a1.attitude().rotation, &transpose(&a0.attitude().rotation))
    }
}

/// Stage 1: candidate colliders for the wing's box now and turned rigidly to t + dt.
fn find_candidates(m: &SandboxModel, d: &mut SandboxData, ws: &mut Workspace, dt: f64) {
    let r0 = m.root_pose(&d.body, d.t, d.t);
    let r1 = m.root_pose(&d.body, d.t, d.t + dt);
    let margin = 0.05 + m.margin_mm;
    pose_proxies(m, d, ws, &r0, false, None);
    let mut aabb = wing_pose(m, ws).aabb(margin);
    let r0_moved = RootPose {
        offset_m: r1.offset_m,
        ..r0
    };
    pose_proxies(m, d, ws, &r0_moved, false, Some(&root_turn(&r0, &r1)));
    aabb.merge(&wing_pose(m, ws).aabb(margin));
    ws.swept = aabb;
    candidates(&d.world, aabb, &mut ws.cands);
}

/// Wakes the dormant groups within `activity.wake_margin_m` of the wing's swept box.
fn wake_near_wing(m: &SandboxModel, d: &mut SandboxData, ws: &mut Workspace) {
    let margin = m_to_mm(m.scene.activity.wake_margin_m);
    let region = ws.swept.loosened(margin);
    d.world.wake_near(&region, &mut ws.groups);
}

/// Stage 7a, activity: the dormant groups the wing nears wake (built in Rapier, their
/// colliders in the broad phase from this step on, in contact queries from the next); the
/// calm ones beyond twice the margin and out of every strike go dormant.
fn activity(m: &SandboxModel, d: &mut SandboxData, ws: &mut Workspace, dt: f64) {
    let a = &m.scene.activity;
    if !a.enabled {
        return;
    }
    let keep = ws.swept.loosened(2.0 * m_to_mm(a.wake_margin_m));
    let margin = m_to_mm(a.wake_margin_m);
    wake_near_wing(m, d, ws);
    d.world.wake_near_awake(margin, &mut ws.groups);
    let obs = &d.obs;
    d.world
        .sleep_calm(dt, a.sleep_energy_fraction, &keep, &|o| obs.in_strike(o));
    d.most_awake = d.most_awake.max(d.world.awake.len());
}

/// Stage 3: the (element, obstacle) pairs within reach of the posed proxies, with their
/// colliders' velocities.
fn detect_contacts(m: &SandboxModel, d: &mut SandboxData, ws: &mut Workspace) {
    let mut pairs = std::mem::take(&mut ws.pairs);
    near_pairs(
        &d.world,
        &wing_pose(m, ws),
        &ws.cands,
        m.margin_mm,
        &mut pairs,
    );
    let w = &d.world;
    for p in &mut pairs {
        let point = p.point_obstacle;
        for (c, v) in p.colliders.iter().zip(p.velocities_m_s.iter_mut()) {
            if let Some(body) = c.and_then(|c| w.colliders[c].parent()) {
                *v = w.bodies[body].velocity_at_point(point);
            }
        }
    }
    let t_obstacles = d.t;
    d.contacts.clear();
    d.contacts.extend(pairs.iter().map(|p| WingContact {
        pair: *p,
        obstacle_time_s: t_obstacles,
    }));
    ws.pairs = pairs;
}

/// Stages 4–5: the contact (and prescribed) loads and one FE substep.
fn fe_substep(
    m: &SandboxModel,
    d: &mut SandboxData,
    ws: &mut Workspace,
    t1: f64,
    h: f64,
    prescribed: Option<(f64, f64)>,
) -> Result<()> {
    let (body, t_step) = (d.body, d.t);
    let root = |t: f64| m.root_pose(&body, t_step, t);
    let input = SubstepInput {
        world: &d.world,
        plane: &m.plane,
        law: &m.law,
        proxy: (m.radius_mm, m.chord_mm, ws.chord_dir),
        root: &root,
        t1,
        contacts: &d.contacts,
        prescribed,
        h,
        contact_pieces: pieces_of(m, h),
    };
    let reaction0 = m.form.root_reaction(&d.wing).filter(|_| m.body_is_rigid());
    let work = substep(m.form.as_ref(), &mut d.wing, &mut d.results, &input)
        .map_err(|e| e.within(&m.scene.source, Some("time.dt_s")))?;
    d.obs.energy.contact_work_on_wing += work;
    ws.clamp_moment_sum += m.form.clamp_moment(&d.wing);
    if let (Some(r0), Some(r1)) = (reaction0, m.form.root_reaction(&d.wing)) {
        for k in 0..6 {
            ws.root_reaction_impulse[k] += 0.5 * h * (r0[k] + r1[k]);
        }
    }
    Ok(())
}

/// The contact pieces of an FE substep of h: as many per unit time as of a substep of h_fe.
fn pieces_of(m: &SandboxModel, h: f64) -> u32 {
    if h == m.h_fe {
        m.contact_pieces
    } else {
        ((m.contact_pieces as f64 * h / m.h_fe).ceil() as u32).max(1)
    }
}

/// Stage 6: the reactions on the obstacles (applied in the Rapier step) and the energy of the
/// contacts over the substep (trapezoidal, as the wing's step).
fn obstacle_reactions(
    m: &SandboxModel,
    d: &mut SandboxData,
    ws: &mut Workspace,
    root: RootPose,
    h: f64,
    dt: f64,
) {
    let cp = &mut d.coupling;
    let e = &mut d.obs.energy;
    let ew = root.transverse_dir(&m.plane);
    ws.observed.clear();
    // the trapezoid ½h(F₀ + F₁) of the wing's step, over a Rapier step of dt: the last
    // substep's forces F₀ (carried as forces: this substep's h may differ from theirs), then
    // this one's F₁
    let scale = 0.5 * h / dt;
    for l in &mut cp.carried_loads {
        l.force_mn *= scale;
    }
    ws.obstacle_loads.append(&mut cp.carried_loads);
    let (mut penalty, mut p_damp, mut p_fric) = (0.0, 0.0, 0.0);
    let mut on_wing = Vector::ZERO;
    for r in &d.results {
        let c = &d.contacts[r.contact];
        let f = &r.force;
        on_wing += f.on_wing;
        p_damp += f.damping_power;
        p_fric += f.friction_power;
        penalty += f.penalty_energy;
        let Some(body) = d.world.colliders[r.collider].parent() else {
            continue;
        };
        let force_mn = force_n_to_mn(arr(-f.on_wing));
        let load = ObstacleLoad {
            body,
            force_mn: force_mn * scale,
            local_point_mm: d.world.bodies[body]
                .position()
                .inverse_transform_point(r.point_obstacle_mm),
            frame_velocity: r.frame_velocity,
        };
        ws.obstacle_loads.push(load);
        cp.carried_loads.push(ObstacleLoad { force_mn, ..load });
        ws.observed.push(SubstepContact {
            obstacle: c.pair.obstacle,
            transverse_force: f.on_wing.dot(ew),
            normal_force: f.normal_force,
            x_m: r.x_m,
        });
    }
    // the impulse the wing's step took: ½h(F₀ + F₁)
    ws.wing_force += (cp.last_substep_force + on_wing) * (0.5 * h / dt);
    cp.last_substep_force = on_wing;
    e.damping_dissipation += 0.5 * h * (cp.last_powers.0 + p_damp);
    e.friction_dissipation += 0.5 * h * (cp.last_powers.1 + p_fric);
    cp.last_powers = (p_damp, p_fric);
    e.penalty_energy = penalty;
    e.track_scale();
}

/// Observers after each substep: strikes, peaks.
fn observe_substep(
    m: &SandboxModel,
    d: &mut SandboxData,
    ws: &mut Workspace,
    root: RootPose,
    t1: f64,
    h: f64,
) {
    let fe = WingView {
        form: m.form.as_ref(),
        data: &d.wing,
    };
    let (base_moment, peak_stress) = fe.base_moment_and_peak_stress();
    let out = WingOutputs {
        base_moment,
        peak_stress,
        hinge_angle: fe.hinge_angle(),
        tip_deflection: fe.tip_deflection(&root),
        buckled: fe.is_buckled(),
        peak_von_mises: m.form.peak_von_mises(&d.wing).map_or(0.0, |s| s.0),
    };
    let names = |o: usize| m.world.obstacles[o].name.clone();
    let rate = body_rate(m, &d.body);
    d.obs.after_substep(t1, h, &out, &ws.observed, rate, &names);
}

/// Stage 7: the reactions and the base torque into Rapier, one Rapier step, the body's rotation
/// and translation.
fn rapier_step(
    m: &SandboxModel,
    d: &mut SandboxData,
    ws: &mut Workspace,
    dt: f64,
    fe_steps: usize,
) {
    let w = &mut d.world;
    for l in &ws.obstacle_loads {
        let b = &mut w.bodies[l.body];
        let p = *b.position() * l.local_point_mm;
        b.add_force_at_point(l.force_mn, p, true);
    }
    let before: Vec<Vector> = ws
        .obstacle_loads
        .iter()
        .map(|l| *w.bodies[l.body].position() * l.local_point_mm)
        .collect();
    ws.obstacle_force = w
        .awake_bodies()
        .map(|b| w.bodies[b].user_force())
        .fold(Vector::ZERO, |a, b| a + b)
        / MN_PER_N;
    let axis = m.plane.axis;
    let rigid = w.insect_body.filter(|_| m.body_is_rigid());
    let rigid_start = rigid.map(|b| load_rigid_body(m, d, &ws.root_reaction_impulse, dt, b));
    let w = &mut d.world;
    if let (Some(b), None) = (w.insect_body, rigid) {
        // the moment the wing exerts on the body is −M_clamp, about the stroke axis
        let tau = -ws.clamp_moment_sum / fe_steps as f64;
        w.bodies[b].add_torque(torque_nm_to_mnmm(arr(axis * tau)), true);
        // in free flight, the wing passes its contact load on to the body (the wing's own
        // inertia neglected), plus the cruise control's thrust − drag
        if let Some(f) = free_flight_force(m, &d.body, ws.wing_force) {
            w.bodies[b].add_force(force_n_to_mn(arr(f)), true);
        }
    }
    w.step_by(&mut ws.pipeline, dt);
    w.reset_forces();
    // the reactions' work on the obstacles: force × the displacement Rapier gave their points,
    // relative to the wing's energy frame
    for (l, p0) in ws.obstacle_loads.iter().zip(before) {
        let p1 = *w.bodies[l.body].position() * l.local_point_mm;
        let d_m = (p1 - p0) / MM_PER_M - l.frame_velocity * dt;
        d.obs.energy.contact_work_on_obstacles += (l.force_mn / MN_PER_N).dot(d_m);
    }
    if let (Some(b), Some(start)) = (rigid, rigid_start) {
        move_rigid_body(m, d, dt, b, start);
    }
    let w = &mut d.world;
    if let (Some(b), true) = (w.insect_body, m.flies_free()) {
        // the displacement over the step, then the new velocity
        let v = w.bodies[b].linvel() * (MS_PER_S / MM_PER_M);
        d.body.x_m = Vector::from(point_mm_to_m(w.bodies[b].translation()))
            - Vector::from(m.scene.body.root_position_m);
        d.body.v_m_s = v;
    }
    if let (Some(b), true) = (w.insect_body, m.body_is_free()) {
        // the angle the wing was turned through over the step, then the new rate
        d.body.angle += d.body.omega * dt;
        let wv = angvel_per_ms_to_per_s(w.bodies[b].angvel());
        let omega = Vector::new(wv[0], wv[1], wv[2]).dot(axis);
        d.body.alpha = (omega - d.body.omega) / dt;
        d.body.omega = omega;
    }
}

/// The body's angular velocity about the stroke axis and, a rigid body's, in its own axes.
fn body_rate(m: &SandboxModel, body: &BodyRotation) -> BodyRate {
    match &body.rigid {
        None => BodyRate {
            about_axis: body.omega,
            body_axes: [0.0; 3],
        },
        Some(rb) => {
            let axes = mat_mul(&rb.turn, &m.scene.body.initial_axes());
            let w = arr(rb.omega);
            BodyRate {
                about_axis: Vector::from(mat_vec(&rb.turn, arr(m.plane.axis))).dot(rb.omega),
                body_axes: crate::fe::rotation::mat_t_vec(&axes, w),
            }
        }
    }
}

/// Stage 7 for a rigid body, before the Rapier step: the wing's reaction on it, −R̄ at the
/// root (the clamp's mean force and moment over the step, turned into the world), and gravity;
/// returns its centre of mass [mm] and velocity [mm/ms] at the step's start.
fn load_rigid_body(
    m: &SandboxModel,
    d: &mut SandboxData,
    j: &[f64; 6],
    dt: f64,
    b: RigidBodyHandle,
) -> (Vector, Vector) {
    let p = &m.plane;
    let force = -p.vector([j[0], j[1], j[2]]) / dt;
    let moment = -p.vector([j[3], j[4], j[5]]) / dt;
    let root_mm = (p.root_m + d.body.x_m) * MM_PER_M;
    let g = Vector::from(m.scene.body.gravity_m_s2) * m.scene.body.mass_kg.unwrap_or(0.0);
    let rb = &mut d.world.bodies[b];
    rb.add_force_at_point(force_n_to_mn(arr(force)), root_mm, true);
    rb.add_torque(torque_nm_to_mnmm(arr(moment)), true);
    rb.add_force(force_n_to_mn(arr(g)), true);
    (rb.translation(), rb.linvel())
}

/// Stage 7 for a rigid body, after the Rapier step: its new velocities from Rapier, its pose
/// where the wing saw it go (x₀ + dt·v₀, exp(dt·ω₀)Q₀: the stroke and the body agree at every
/// step), and the root's displacement, velocity and acceleration.
fn move_rigid_body(
    m: &SandboxModel,
    d: &mut SandboxData,
    dt: f64,
    b: RigidBodyHandle,
    (com0_mm, v0): (Vector, Vector),
) {
    let Some(st) = d.body.rigid else { return };
    let turn = st.turn_after(dt);
    let axes = mat_mul(&turn, &m.scene.body.initial_axes());
    let rb = &mut d.world.bodies[b];
    let com_mm = com0_mm + v0 * (dt * MS_PER_S);
    let rot = Rotation::from_scaled_axis(Vector::from(crate::fe::rotation::log_so3(&axes)));
    rb.set_position(Pose::from_parts(com_mm, rot), true);
    let v_cm = Vector::from(velocity_mm_ms_to_m_s(rb.linvel()));
    let omega = Vector::from(angvel_per_ms_to_per_s(rb.angvel()));
    let arm = Vector::from(mat_vec(&turn, m.scene.body.root_arm_m()));
    let root_m = com_mm / MM_PER_M + arm;
    let v_root = v_cm + omega.cross(arm);
    d.body.x_m = root_m - Vector::from(m.scene.body.root_position_m);
    d.body.rigid = Some(RigidBodyState {
        turn,
        omega,
        omega_dot: (omega - st.omega) / dt,
        root_acceleration: (v_root - d.body.v_m_s) / dt,
    });
    d.body.v_m_s = v_root;
}

/// The force on the free-flying body over the coupled step [N]: the contact force the wing
/// took (passed on at its root) and, with a cruise speed, m (v_set − v·d)/τ along d.
fn free_flight_force(m: &SandboxModel, body: &BodyRotation, wing_force: Vector) -> Option<Vector> {
    let f = m
        .scene
        .flight
        .as_ref()
        .filter(|f| f.kind == super::scene::FlightKind::Free)?;
    let mut force = wing_force;
    if let (Some(v_set), Some(mass)) = (f.cruise_speed_m_s, f.mass_kg.or(m.scene.body.mass_kg)) {
        let dir = Vector::from(f.velocity_m_s).normalize();
        force += dir * (mass * (v_set - body.v_m_s.dot(dir)) / f.speed_time_constant_s);
    }
    Some(force)
}

/// Stage 9: the run has not blown up: the wing's state is finite and within reach of its span,
/// the body's rate finite, and the coupling's energy balance within 5× its largest term (a
/// smaller miss is a warning at the end). Else an error naming the time, the step, what
/// diverged and the likely cause. A resolved state past [`GUARD_STRAIN`] ends the run as
/// [`Error::Overstrained`]: a physical end, not a numerical one.
fn guard(m: &SandboxModel, d: &mut SandboxData, prescribed: bool) -> Result<()> {
    let (what, angles) = unreachable_state(m, d, prescribed);
    d.guard_angles = angles;
    // a state the step resolved but no vein survives: a physical end of the run, not a blow-up
    let (sigma, x_sigma) = d.obs.peak_stress;
    let strain = sigma / m.wing.beam_at(x_sigma).youngs_modulus_pa;
    if what.is_none() && strain > GUARD_STRAIN {
        return Err(Error::Overstrained {
            t_s: d.t,
            step: d.steps_done,
            strain,
            x_m: x_sigma,
            limit: GUARD_STRAIN,
        }
        .within(&m.scene.source, None));
    }
    match what {
        None => Ok(()),
        Some(w) => {
            let sc = &m.scene;
            Err(Error::Diverged {
                t_s: d.t,
                step: d.steps_done,
                what: w,
                cause: format!(
                    "the contact (contact.normal_stiffness_n_per_m2 = {:e}, contact.friction = {}) too stiff for time.dt_s = {:e} s with {} FE substeps, or an implicit wing without numerical damping (time.hht_alpha = {}): reduce dt_s, raise fe_substeps, soften the contact or raise hht_alpha",
                    m.law.stiffness_n_per_m2,
                    m.law.friction,
                    sc.time.dt_s,
                    sc.time.fe_substeps,
                    sc.time.hht_alpha
                ),
                field: Some("time.dt_s".into()),
            }
            .within(&sc.source, None))
        }
    }
}

/// What about the state after a coupled step no vein reaches, if anything (docs §8.1): a state
/// that is not finite, a tip beyond the formulation's reach, a hinge angle or tip section
/// rotation that changed by more than [`GUARD_ANGLE_JUMP_RAD`] in one step, a contact force
/// beyond [`GUARD_FORCE_FACTOR`]·k·r_vein, or a coupling balance off by more than
/// [`DIVERGED_ENERGY_BALANCE`]. Also returns the hinge angle and tip rotation of this state, the
/// next step's reference for the jump test.
fn unreachable_state(
    m: &SandboxModel,
    d: &SandboxData,
    prescribed: bool,
) -> (Option<String>, [f64; 2]) {
    let w = &m.wing;
    let l = w.total_length_m();
    let root = m.root_pose(&d.body, d.t, d.t);
    let fe = WingView {
        form: m.form.as_ref(),
        data: &d.wing,
    };
    let tip = fe.tip_deflection(&root);
    let m_base = fe.base_moment();
    let theta = fe.hinge_angle();
    let tip_rotation = m.form.tip_rotation(&d.wing, &root.fe());
    // the balance once the contacts have done measurable work (its first substeps are ratios of
    // round-off)
    let e = &d.obs.energy;
    let balance = if !prescribed && (e.scale() > GUARD_ENERGY_FLOOR_J || !e.scale().is_finite()) {
        e.error()
    } else {
        0.0
    };
    let force_limit = GUARD_FORCE_FACTOR * m.contact_point_stiffness().0 * mm_to_m(m.radius_mm);
    let jumps = [theta - d.guard_angles[0], tip_rotation - d.guard_angles[1]];
    let what = if !(tip.is_finite()
        && m_base.is_finite()
        && theta.is_finite()
        && tip_rotation.is_finite())
    {
        Some("the wing's state is not finite".to_string())
    } else if tip.abs() > m.form.info().diverged_tip_spans * l {
        Some(format!(
            "the tip is {:.3e} m across the root's span direction, {:.1} spans",
            tip,
            tip.abs() / l
        ))
    } else if d.steps_done > 1 && jumps[0].abs() > GUARD_ANGLE_JUMP_RAD {
        Some(format!(
            "the hinge angle changed by {:.3} rad in one step (from {:.4} to {:.4} rad; limit {GUARD_ANGLE_JUMP_RAD} rad)",
            jumps[0], d.guard_angles[0], theta
        ))
    } else if d.steps_done > 1 && jumps[1].abs() > GUARD_ANGLE_JUMP_RAD {
        Some(format!(
            "the tip's section rotation changed by {:.3} rad in one step (limit {GUARD_ANGLE_JUMP_RAD} rad)",
            jumps[1]
        ))
    } else if d.last_wing_force.length() > force_limit {
        Some(format!(
            "the contact force on the wing is {:.3e} N, more than {GUARD_FORCE_FACTOR}·k·r_vein = {:.3e} N (k = k_l over a patch of 8 vein radii; a penetration of {GUARD_FORCE_FACTOR} vein radii)",
            d.last_wing_force.length(),
            force_limit
        ))
    } else if !d.body.omega.is_finite() {
        Some("the body's rate is not finite".to_string())
    } else if !balance.is_finite() || balance.abs() > DIVERGED_ENERGY_BALANCE {
        Some(format!(
            "the coupling energy balance is off by {:.3e} of its largest term",
            balance
        ))
    } else {
        None
    };
    (what, [theta, tip_rotation])
}

/// The guard's limits (docs §8.1): no resolved motion of a vein turns a section or the hinge by
/// more than this in one coupled step [rad].
pub const GUARD_ANGLE_JUMP_RAD: f64 = 0.5;
/// Bending strain no vein survives (ten times the linear elastic range that only warns): a run
/// that reaches it ends `overstrained`, its results up to then kept.
pub const GUARD_STRAIN: f64 = 0.2;
/// A contact force beyond this many k·r_vein (k the line law over its patch,
/// `SandboxModel::contact_point_stiffness`: a penetration of that many vein radii) is a contact
/// the step could not resolve.
pub const GUARD_FORCE_FACTOR: f64 = 20.0;

fn arr(v: Vector) -> [f64; 3] {
    [v.x, v.y, v.z]
}

use super::scene::Scene;

/// A coupling energy balance off by more than this multiple of its largest term has diverged
/// (checked once the largest term exceeds `GUARD_ENERGY_FLOOR_J`, and not under a prescribed
/// force, whose work the balance leaves out). Legitimate runs stay below 1 even in the first
/// substeps of a contact, where the terms are small; a blow-up grows without bound.
pub const DIVERGED_ENERGY_BALANCE: f64 = 5.0;
pub const GUARD_ENERGY_FLOOR_J: f64 = 1e-12;

pub use super::summary::{
    run_sandbox_keeping, run_sandbox_with, run_scene, run_scene_keeping, ActivitySummary,
    RunEstimate, RunStatus, RunSummary, ENERGY_BALANCE_LIMIT, FAILED_ENERGY_BALANCE, STRAIN_LIMIT,
};
