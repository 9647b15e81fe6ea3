//! The obstacle world in Rapier (mm, ms, mg): stems as chains of capsule links joined by
//! spring–damper spherical joints whose stiffness gives the stem's cantilever frequency,
//! leaves as rigid plates on a compliant petiole joint, fixed shapes, and the free insect body.
//! The wing is not a Rapier body: its contacts come from parry queries (see `contact.rs`), so
//! Rapier's solver never resolves wing–obstacle contacts.

use super::scene::{BodyKind, Scene, ShapeKind};
use super::units::*;
use crate::error::{Error, Result};
use ::nalgebra::{DMatrix, SymmetricEigen};
use rapier3d_f64::prelude::*;
use std::f64::consts::PI;

/// What kind of obstacle a body belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ObstacleKind {
    Stem,
    Leaf,
    Shape,
}

/// One obstacle as the scene describes it; collider `user_data` holds its index.
#[derive(Debug, Clone)]
pub struct Obstacle {
    pub name: String,
    pub kind: ObstacleKind,
    /// Smallest body mass [kg] (for the stability limit of the explicit coupling).
    pub min_mass_kg: f64,
    /// Stems: the first natural frequency [Hz] the chain was calibrated to, the chain's
    /// highest [rad/s], and the base point and link length [mm] (the stem is built straight).
    pub frequency_hz: Option<f64>,
    pub highest_omega_rad_s: Option<f64>,
    pub stem_geometry: Option<(Vector, f64)>,
    /// Its activity group (a stem with the leaves on it, or a leaf on the ground); `None` for a
    /// fixed shape, always in Rapier.
    pub group: Option<usize>,
    spec: ObstacleSpec,
}

/// What an obstacle is built from (again, each time its group wakes).
#[derive(Debug, Clone)]
enum ObstacleSpec {
    Stem(super::scene::StemSpec),
    /// A leaf and the obstacle index of the stem it hangs on.
    Leaf(Box<super::scene::LeafSpec>, Option<usize>),
    Shape(Box<super::scene::ShapeSpec>, usize),
}

/// An obstacle's bodies (links) and colliders in Rapier now (none while dormant).
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct ObstacleBodies {
    pub bodies: Vec<RigidBodyHandle>,
    pub colliders: Vec<ColliderHandle>,
}

/// Obstacles woken and put to sleep together: a stem with its leaves, or a leaf on the ground.
#[derive(Debug, Clone)]
pub struct GroupDesc {
    pub members: Vec<usize>,
    /// The window a group must stay calm before it sleeps [s].
    pub window_s: f64,
    /// A bare stem: it stands at rest and may start dormant.
    pub bare_stem: bool,
}

/// A group's activity now. A dormant group is outside Rapier: its obstacles have no bodies,
/// and it keeps the poses its bodies had when it went to sleep (none if it never moved: then it
/// is built as specified).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct ActivityGroup {
    pub awake: bool,
    saved: Vec<Pose>,
    /// The dormant configuration's box [mm] (radius included).
    pub aabb: Aabb,
    /// Largest kinetic energy since it woke, and how long it has been below the sleep
    /// threshold [J, s].
    pub peak_kinetic_j: f64,
    pub calm_s: f64,
    /// Times it woke and went to sleep.
    pub wakes: usize,
    pub sleeps: usize,
}

/// The dormant groups by the cells of a grid over the ground (x, z) that their boxes cover.
#[derive(Debug, Default, Clone, serde::Serialize, serde::Deserialize)]
struct DormantGrid {
    cell_mm: f64,
    cells: std::collections::HashMap<(i32, i32), Vec<u32>>,
}

impl DormantGrid {
    fn cells_of(&self, b: &Aabb) -> impl Iterator<Item = (i32, i32)> {
        let c = |v: f64| (v / self.cell_mm).floor().clamp(-1e9, 1e9) as i32;
        let (x0, x1, z0, z1) = (c(b.mins.x), c(b.maxs.x), c(b.mins.z), c(b.maxs.z));
        (x0..=x1).flat_map(move |x| (z0..=z1).map(move |z| (x, z)))
    }
    fn insert(&mut self, g: usize, b: &Aabb) {
        let cells: Vec<_> = self.cells_of(b).collect();
        for k in cells {
            self.cells.entry(k).or_default().push(g as u32);
        }
    }
    fn remove(&mut self, g: usize, b: &Aabb) {
        let cells: Vec<_> = self.cells_of(b).collect();
        for k in cells {
            if let Some(v) = self.cells.get_mut(&k) {
                v.retain(|&x| x as usize != g);
                if v.is_empty() {
                    self.cells.remove(&k);
                }
            }
        }
    }
    /// The groups whose cells meet the box (each once, sorted).
    fn near(&self, b: &Aabb, out: &mut Vec<usize>) {
        out.clear();
        // a box far larger than the patch: every group
        let cells: Vec<_> = self.cells_of(b).take(1 << 16).collect();
        if cells.len() == 1 << 16 {
            out.extend(self.cells.values().flatten().map(|&g| g as usize));
        } else {
            for k in cells {
                if let Some(v) = self.cells.get(&k) {
                    out.extend(v.iter().map(|&g| g as usize));
                }
            }
        }
        out.sort_unstable();
        out.dedup();
    }
}

/// Kinetic energy below which an awake group may always sleep [J] (10⁻¹⁵ J: a 0.25 mg stem at
/// 0.1 mm/s).
pub const SLEEP_ENERGY_FLOOR_J: f64 = 1e-15;

/// What the scene says the Rapier side is (immutable): the integration parameters, every
/// obstacle and its group, the insect body.
#[derive(Debug, Clone)]
pub struct WorldModel {
    pub params: IntegrationParameters,
    pub gravity: Vector,
    pub obstacles: Vec<Obstacle>,
    /// Obstacles with time-series columns: the first `tracked` (all but the meadow's stems).
    pub tracked: usize,
    pub groups: Vec<GroupDesc>,
    /// Obstacles of different activity groups collide through Rapier's contacts
    /// (`contact.obstacles_collide`); a stem and the leaves on it never do.
    pub obstacles_collide: bool,
    /// Stems start dormant (outside Rapier) until the wing nears them (`activity.enabled`).
    pub dormant_stems: bool,
    /// The scene file, for messages.
    pub source: String,
    /// The insect body, when it moves: (turns, translates, mass [kg], inertia [kg m²],
    /// initial velocity [m/s], root position [m]).
    insect: Option<InsectBody>,
}

#[derive(Debug, Clone, Copy)]
struct InsectBody {
    turns: bool,
    flies: bool,
    mass_kg: f64,
    inertia_kg_m2: f64,
    velocity_m_s: [f64; 3],
    position_m: [f64; 3],
    /// A rigid body (body.kind = "rigid"): principal moments [kg m²], axes at t = 0 (as a
    /// rotation vector), angular velocity (world) [rad/s]; `position_m` is its centre of mass.
    rigid: Option<([f64; 3], [f64; 3], [f64; 3])>,
}

/// The Rapier side of the scene as it evolves (cloneable, serialisable; the model is attached
/// again after a restore, see [`ObstacleWorld::attach`]).
#[derive(Clone, serde::Serialize, serde::Deserialize)]
pub struct ObstacleWorld {
    #[serde(skip, default = "empty_model")]
    pub model: std::sync::Arc<WorldModel>,
    pub islands: IslandManager,
    pub broad_phase: BroadPhaseBvh,
    pub narrow_phase: NarrowPhase,
    pub bodies: RigidBodySet,
    pub colliders: ColliderSet,
    pub impulse_joints: ImpulseJointSet,
    pub multibody_joints: MultibodyJointSet,
    pub soft_bodies: SoftBodySet,
    pub ccd: CCDSolver,
    /// Per obstacle, its bodies in Rapier now.
    pub handles: Vec<ObstacleBodies>,
    pub groups: Vec<ActivityGroup>,
    /// The groups awake now, sorted.
    pub awake: Vec<usize>,
    grid: DormantGrid,
    pub insect_body: Option<RigidBodyHandle>,
    ground: RigidBodyHandle,
    /// The length of the last Rapier step [ms]: its impulses warm-start the next step scaled
    /// to that step's length.
    last_dt_ms: f64,
}

fn empty_model() -> std::sync::Arc<WorldModel> {
    std::sync::Arc::new(WorldModel {
        params: IntegrationParameters::default(),
        gravity: Vector::ZERO,
        obstacles: vec![],
        tracked: 0,
        groups: vec![],
        obstacles_collide: false,
        dormant_stems: false,
        source: String::new(),
        insect: None,
    })
}

impl std::fmt::Debug for ObstacleWorld {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ObstacleWorld")
            .field("bodies", &self.bodies.len())
            .field("colliders", &self.colliders.len())
            .field("awake", &self.awake)
            .finish()
    }
}

/// Obstacle colliders: each other's, when obstacles collide (the pair filter then drops the
/// pairs of one group); none else. The wing is not in Rapier: its contacts are parry's.
fn obstacle_groups(collide: bool) -> InteractionGroups {
    let filter = if collide { Group::GROUP_1 } else { Group::NONE };
    InteractionGroups::new(Group::GROUP_1, filter, InteractionTestMode::And)
}

/// A collider's `user_data`: its obstacle's index in the low 64 bits and its activity group
/// + 1 (0: none, a fixed shape) in the high ones.
fn collider_user_data(obstacle: usize, group: Option<usize>) -> u128 {
    obstacle as u128 | ((group.map_or(0, |g| g + 1) as u128) << 64)
}

/// Rapier's pair filter for obstacle–obstacle contacts: pairs of one activity group (a leaf and
/// the stem link it hangs from overlap by construction) and pairs of two non-dynamic bodies
/// (Rapier's own default, which a filter replaces) are dropped.
struct ObstaclePairs;

impl PhysicsHooks for ObstaclePairs {
    fn filter_contact_pair(&self, c: &PairFilterContext) -> Option<SolverFlags> {
        let group = |h: ColliderHandle| c.colliders[h].user_data >> 64;
        let (g1, g2) = (group(c.collider1), group(c.collider2));
        if g1 != 0 && g1 == g2 {
            return None;
        }
        let dynamic = |b: Option<RigidBodyHandle>| b.is_some_and(|b| c.bodies[b].is_dynamic());
        if !dynamic(c.rigid_body1) && !dynamic(c.rigid_body2) {
            return None;
        }
        Some(SolverFlags::COMPUTE_RIGID_IMPULSES)
    }
}

/// First natural frequency [rad/s] of a cantilever chain of rigid links with base-joint
/// stiffnesses `k` (small angles): K φ = ω² M φ, φ the absolute link angles.
/// (None: M not definite)
pub fn chain_first_omega(
    link_mass: f64,
    link_len: f64,
    link_inertia: f64,
    k: &[f64],
) -> Option<f64> {
    chain_omegas(link_mass, link_len, link_inertia, k).map(|w| w.0)
}

/// The first and the highest natural frequency [rad/s] of the chain of [`chain_first_omega`].
pub fn chain_omegas(
    link_mass: f64,
    link_len: f64,
    link_inertia: f64,
    k: &[f64],
) -> Option<(f64, f64)> {
    let n = k.len();
    let mut m = DMatrix::<f64>::zeros(n, n);
    let mut kk = DMatrix::<f64>::zeros(n, n);
    for i in 0..n {
        // COM of link i: u_i = Σ_{j<i} ℓ α_j + ℓ/2 α_i
        let d = |j: usize| {
            if j < i {
                link_len
            } else if j == i {
                link_len / 2.0
            } else {
                0.0
            }
        };
        for a in 0..=i {
            for b in 0..=i {
                m[(a, b)] += link_mass * d(a) * d(b);
            }
        }
        m[(i, i)] += link_inertia;
        // joint i between link i−1 (or ground) and link i
        kk[(i, i)] += k[i];
        if i > 0 {
            kk[(i - 1, i - 1)] += k[i];
            kk[(i, i - 1)] -= k[i];
            kk[(i - 1, i)] -= k[i];
        }
    }
    let li = m.cholesky()?.l().try_inverse()?;
    let a = &li * kk * li.transpose();
    let ev = SymmetricEigen::new(a).eigenvalues;
    let lowest = ev.iter().cloned().fold(f64::INFINITY, f64::min);
    let highest = ev.iter().cloned().fold(0.0, f64::max);
    Some((lowest.sqrt(), highest.sqrt()))
}

/// Rapier's substeps (its TGS solver iterations, each a step of its own): at least
/// `solver_iterations`, and enough that the stiffest stem chain's highest mode turns at most
/// [`JOINT_STEP_RESOLUTION`] per substep of dt_s (its links' spring joints ring at strikes; on
/// thick stiff stalks ω_max·dt reaches 1.3 at 1 µs and the coupling balance misses by 2 %).
/// At most [`MAX_RAPIER_SUBSTEPS`].
pub fn rapier_substeps(solver_iterations: usize, obstacles: &[Obstacle], dt_s: f64) -> usize {
    let w = obstacles
        .iter()
        .filter_map(|o| o.highest_omega_rad_s)
        .fold(0.0, f64::max);
    let needed = (w * dt_s / JOINT_STEP_RESOLUTION).ceil();
    if needed.is_finite() && needed > solver_iterations as f64 {
        (needed as usize).min(MAX_RAPIER_SUBSTEPS)
    } else {
        solver_iterations
    }
}

/// ω_max·dt of one Rapier substep on the stiffest stem chain (see [`rapier_substeps`]).
pub const JOINT_STEP_RESOLUTION: f64 = 0.25;
/// The most substeps [`rapier_substeps`] asks for (the scene's `solver_iterations` range).
pub const MAX_RAPIER_SUBSTEPS: usize = 100;

/// A stem's chain in Rapier's units: each link's mass [mg] and length [mm], the joint
/// stiffnesses [mN mm/rad] (EI/ℓ, 2EI/ℓ at the base, scaled so that the chain's first frequency,
/// with the transverse inertia of the link's capsule collider, is the cantilever's) and the
/// chain's highest frequency [rad/ms].
struct StemChain {
    link_mass: f64,
    link_len: f64,
    stiffness: Vec<f64>,
    highest_omega: f64,
}

impl StemChain {
    fn of(st: &super::scene::StemSpec) -> StemChain {
        let n = st.links;
        let (h, r) = (m_to_mm(st.height_m), m_to_mm(st.radius_m));
        let l = h / n as f64;
        let rho = st.density_kg_m3 * MG_MM3_PER_KG_M3;
        let link_mass = rho * PI * r * r * l; // the cylinder's mass, caps not counted
        let inertia = ColliderBuilder::capsule_y(l / 2.0, r)
            .mass(link_mass)
            .build()
            .mass_properties()
            .principal_inertia()
            .x; // about a transverse axis
        let ei = st.youngs_modulus_pa * PI * st.radius_m.powi(4) / 4.0 * MNMM_PER_NM * MM_PER_M; // N·m² → mN·mm²
        let mut k: Vec<f64> = (0..n)
            .map(|i| if i == 0 { 2.0 * ei / l } else { ei / l })
            .collect();
        let (w_chain, w_high) = chain_omegas(link_mass, l, inertia, &k).unwrap(); // rad/ms
        let w_target = cantilever_first_omega(
            st.youngs_modulus_pa,
            st.radius_m,
            st.density_kg_m3,
            st.height_m,
        ) / MS_PER_S;
        let scale = (w_target / w_chain).powi(2);
        k.iter_mut().for_each(|v| *v *= scale);
        StemChain {
            link_mass,
            link_len: l,
            stiffness: k,
            highest_omega: w_high * scale.sqrt(),
        }
    }
}

/// Centre [mm] of link i of a stem standing straight up from `base` [mm], links `link_len` long.
fn straight_link_centre(base: Vector, link_len: f64, i: usize) -> Vector {
    base + Vector::new(0.0, (i as f64 + 0.5) * link_len, 0.0)
}

/// Cantilever first frequency [rad/s]: (1.8751)² √(EI/(ρA H⁴)).
pub fn cantilever_first_omega(e: f64, radius: f64, density: f64, height: f64) -> f64 {
    let i = PI * radius.powi(4) / 4.0;
    let a = PI * radius * radius;
    1.875_104_068_711_961f64.powi(2) * (e * i / (density * a * height.powi(4))).sqrt()
}

impl WorldModel {
    /// The obstacles of `scene` and their groups; with `dormant_stems`, stems (which stand at
    /// rest when built) start dormant, outside Rapier, until the wing nears them.
    pub fn from_scene(scene: &Scene, dormant_stems: bool) -> Result<Self> {
        let mut params = IntegrationParameters::default();
        params.dt = s_to_ms(scene.time.dt_s);
        params.length_unit = 1.0;
        params.contact_recycling = false;
        params.min_ccd_dt = params.dt / 100.0;
        params.contact_softness.natural_frequency = 0.5 / params.dt;
        params.static_contact_softness.natural_frequency = 1.0 / params.dt;
        params.num_solver_iterations = scene.time.solver_iterations;
        params.warmstart_joints = true;
        let mut m = WorldModel {
            params,
            gravity: Vector::new(0.0, -9.81e-3, 0.0), // mm/ms²
            obstacles: vec![],
            tracked: 0,
            groups: vec![],
            obstacles_collide: scene.contact_spec().obstacles_collide,
            dormant_stems,
            source: scene.source.clone(),
            insect: None,
        };
        // obstacle order: stems, leaves, shapes (the tracked ones), then the meadow's stems
        let n_stems = scene.stems.len();
        for (i, st) in scene.stems.iter().enumerate() {
            m.add_stem_spec(format!("stem{i}"), st);
        }
        for (i, leaf) in scene.leaves.iter().enumerate() {
            m.add_leaf_spec(i, leaf, n_stems)?;
        }
        for (i, sh) in scene.shapes.iter().enumerate() {
            m.obstacles.push(Obstacle {
                name: format!("shape{i}"),
                kind: ObstacleKind::Shape,
                min_mass_kg: f64::INFINITY,
                frequency_hz: None,
                highest_omega_rad_s: None,
                stem_geometry: None,
                group: None,
                spec: ObstacleSpec::Shape(Box::new(sh.clone()), i),
            });
        }
        m.tracked = m.obstacles.len();
        for (i, st) in scene.meadow_stems.iter().enumerate() {
            m.add_stem_spec(format!("meadow{i}"), st);
        }
        m.params.num_solver_iterations =
            rapier_substeps(scene.time.solver_iterations, &m.obstacles, scene.time.dt_s);
        let sc_min_window = scene.activity.min_sleep_window_s;
        for g in 0..m.groups.len() {
            let slowest_hz = m.groups[g]
                .members
                .iter()
                .filter_map(|&o| m.obstacles[o].frequency_hz)
                .fold(f64::INFINITY, f64::min);
            m.groups[g].window_s = if slowest_hz.is_finite() {
                (1.0 / slowest_hz).max(sc_min_window)
            } else {
                sc_min_window
            };
            m.groups[g].bare_stem = m.groups[g]
                .members
                .iter()
                .all(|&o| m.obstacles[o].kind == ObstacleKind::Stem);
        }
        // the insect body: turning about the stroke axis (body.kind = "free"), translating
        // (flight.kind = "free"), or both
        if scene.body.kind == BodyKind::Rigid {
            let b = &scene.body;
            let axes = b.initial_axes();
            m.insect = Some(InsectBody {
                turns: true,
                flies: true,
                mass_kg: b.mass_kg.unwrap_or(f64::NAN),
                inertia_kg_m2: f64::NAN,
                velocity_m_s: b.velocity_m_s,
                position_m: b.initial_centre_of_mass_m(),
                rigid: Some((
                    b.principal_inertia_kg_m2.unwrap_or([f64::NAN; 3]),
                    crate::fe::rotation::log_so3(&axes),
                    crate::fe::rotation::mat_vec(&axes, b.angular_velocity_rad_s),
                )),
            });
            return Ok(m);
        }
        let turns = scene.body.kind == BodyKind::Free;
        let flies = scene
            .flight
            .as_ref()
            .is_some_and(|f| f.kind == super::scene::FlightKind::Free);
        if turns || flies {
            let mass_kg = scene
                .flight
                .as_ref()
                .and_then(|f| f.mass_kg)
                .or(scene.body.mass_kg)
                .ok_or_else(|| {
                    Error::invalid(
                        &scene.source,
                        "body.mass_kg",
                        "a free body needs its mass (body.mass_kg or flight.mass_kg)",
                    )
                })?;
            m.insect = Some(InsectBody {
                turns,
                flies,
                mass_kg,
                inertia_kg_m2: scene.body.inertia_kg_m2.unwrap_or(1.0),
                velocity_m_s: scene.flight.as_ref().map_or([0.0; 3], |f| f.velocity_m_s),
                position_m: scene.body.root_position_m,
                rigid: None,
            });
        }
        Ok(m)
    }

    fn new_group(&mut self) -> usize {
        self.groups.push(GroupDesc {
            members: vec![],
            window_s: 0.0,
            bare_stem: true,
        });
        self.groups.len() - 1
    }

    /// A stem's obstacle and group.
    fn add_stem_spec(&mut self, name: String, st: &super::scene::StemSpec) {
        let g = self.new_group();
        let o = self.obstacles.len();
        self.groups[g].members.push(o);
        let (h, r) = (m_to_mm(st.height_m), m_to_mm(st.radius_m));
        let l = h / st.links as f64;
        let link_mass = st.density_kg_m3 * MG_MM3_PER_KG_M3 * PI * r * r * l;
        let w_target = cantilever_first_omega(
            st.youngs_modulus_pa,
            st.radius_m,
            st.density_kg_m3,
            st.height_m,
        );
        self.obstacles.push(Obstacle {
            name,
            kind: ObstacleKind::Stem,
            min_mass_kg: mg_to_kg(link_mass),
            frequency_hz: Some(w_target / (2.0 * PI)),
            highest_omega_rad_s: Some(StemChain::of(st).highest_omega * MS_PER_S),
            stem_geometry: Some((point_m_to_mm(st.base_m), l)),
            group: Some(g),
            spec: ObstacleSpec::Stem(st.clone()),
        });
    }

    /// A leaf's obstacle, in its stem's group or its own.
    fn add_leaf_spec(
        &mut self,
        i: usize,
        leaf: &super::scene::LeafSpec,
        n_stems: usize,
    ) -> Result<()> {
        let parent = leaf.stem.filter(|&s| s < n_stems);
        if leaf.stem.is_some() && parent.is_none() {
            return Err(Error::invalid(
                "scene",
                format!("leaf[{i}].stem"),
                format!("no stem number {:?}", leaf.stem),
            ));
        }
        let g = match parent.and_then(|s| self.obstacles[s].group) {
            Some(g) => g,
            None => self.new_group(),
        };
        self.groups[g].members.push(self.obstacles.len());
        self.obstacles.push(Obstacle {
            name: format!("leaf{i}"),
            kind: ObstacleKind::Leaf,
            min_mass_kg: mg_to_kg(
                leaf.density_kg_m3
                    * MG_MM3_PER_KG_M3
                    * m_to_mm(leaf.length_m)
                    * m_to_mm(leaf.width_m)
                    * m_to_mm(leaf.thickness_m),
            ),
            frequency_hz: None,
            highest_omega_rad_s: None,
            stem_geometry: None,
            group: Some(g),
            spec: ObstacleSpec::Leaf(Box::new(leaf.clone()), parent),
        });
        Ok(())
    }

    /// Number of bodies an obstacle has when awake.
    pub fn poses_len(&self, o: usize) -> usize {
        match &self.obstacles[o].spec {
            ObstacleSpec::Stem(st) => st.links,
            _ => 1,
        }
    }

    /// Names of the tracked obstacles (the time series' columns).
    pub fn tracked_names(&self) -> impl Iterator<Item = &str> {
        self.obstacles[..self.tracked]
            .iter()
            .map(|o| o.name.as_str())
    }

    /// Half extents [mm] of a leaf's blade (length, thickness, width).
    pub fn leaf_half_extents_mm(&self, o: usize) -> Vector {
        match &self.obstacles[o].spec {
            ObstacleSpec::Leaf(l, _) => {
                Vector::new(
                    m_to_mm(l.length_m),
                    m_to_mm(l.thickness_m),
                    m_to_mm(l.width_m),
                ) / 2.0
            }
            _ => Vector::ZERO,
        }
    }
}

impl ObstacleWorld {
    /// The scene's world with every obstacle in Rapier.
    pub fn build(scene: &Scene) -> Result<Self> {
        Self::build_with(scene, false)
    }

    /// The scene's world; with `dormant_stems`, stems start dormant (see
    /// [`WorldModel::from_scene`]). Call `ready` before the first query.
    pub fn build_with(scene: &Scene, dormant_stems: bool) -> Result<Self> {
        Self::new(std::sync::Arc::new(WorldModel::from_scene(
            scene,
            dormant_stems,
        )?))
    }

    /// The world of `model` at its start: the fixed shapes and the awake groups built, the
    /// dormant ones in the grid, the insect body.
    pub fn new(model: std::sync::Arc<WorldModel>) -> Result<Self> {
        let n = model.obstacles.len();
        let mut w = ObstacleWorld {
            islands: IslandManager::new(),
            broad_phase: BroadPhaseBvh::new(),
            narrow_phase: NarrowPhase::new(),
            bodies: RigidBodySet::new(),
            colliders: ColliderSet::new(),
            impulse_joints: ImpulseJointSet::new(),
            multibody_joints: MultibodyJointSet::new(),
            soft_bodies: SoftBodySet::new(),
            ccd: CCDSolver::new(),
            handles: vec![ObstacleBodies::default(); n],
            groups: vec![
                ActivityGroup {
                    awake: false,
                    saved: vec![],
                    aabb: Aabb::new_invalid(),
                    peak_kinetic_j: 0.0,
                    calm_s: 0.0,
                    wakes: 0,
                    sleeps: 0,
                };
                model.groups.len()
            ],
            awake: vec![],
            grid: DormantGrid {
                cell_mm: 4.0,
                ..Default::default()
            },
            insect_body: None,
            ground: RigidBodyHandle::invalid(),
            last_dt_ms: model.params.dt,
            model,
        };
        w.ground = w.bodies.insert(RigidBodyBuilder::fixed());
        for o in 0..n {
            if let ObstacleSpec::Shape(sh, i) = &w.model.obstacles[o].spec {
                let (sh, i) = (sh.clone(), *i);
                w.add_shape(o, i, &sh)?;
            }
        }
        // a group with a leaf starts awake (its blade settles under gravity); a bare stem stands
        // at rest and may start dormant
        for g in 0..w.groups.len() {
            if w.model.dormant_stems && w.model.groups[g].bare_stem {
                let b = w.dormant_aabb(g);
                w.groups[g].aabb = b;
                w.grid.insert(g, &b);
            } else {
                w.materialize(g);
            }
        }
        if let Some(ib) = w.model.insect {
            w.insect_body = Some(w.bodies.insert(insect_builder(&ib)));
        }
        if !w.model.dormant_stems {
            w.ready();
        }
        Ok(w)
    }

    /// Attaches the model again after a restore (the state does not carry it).
    pub fn attach(&mut self, model: std::sync::Arc<WorldModel>) {
        self.model = model;
    }

    /// Fills the broad phase (done by each `step` afterwards) so that the first contact query
    /// sees every collider built so far.
    pub fn ready(&mut self) {
        self.update_broad_phase();
    }

    /// The box [mm] of a dormant group: its saved poses, or its stems as specified.
    fn dormant_aabb(&self, g: usize) -> Aabb {
        let grp = &self.groups[g];
        let mut b = Aabb::new_invalid();
        let mut saved = grp.saved.iter();
        for &o in &self.model.groups[g].members {
            let ob = &self.model.obstacles[o];
            let (st, (base, l)) = match (&ob.spec, ob.stem_geometry) {
                (ObstacleSpec::Stem(st), Some(geometry)) => (st, geometry),
                (ObstacleSpec::Leaf(leaf, _), _) => {
                    // leaves never start dormant; asleep, their box is their saved pose's
                    if let Some(p) = saved.next() {
                        let half = 0.5 * m_to_mm(leaf.length_m.max(leaf.width_m));
                        b.take_point(p.translation - Vector::splat(half));
                        b.take_point(p.translation + Vector::splat(half));
                    }
                    continue;
                }
                _ => continue,
            };
            let r = m_to_mm(st.radius_m);
            for i in 0..st.links {
                let c = match saved.next() {
                    Some(p) => p.translation,
                    None => straight_link_centre(base, l, i),
                };
                let e = Vector::splat(0.5 * l + r);
                b.take_point(c - e);
                b.take_point(c + e);
            }
        }
        b
    }

    /// Builds a dormant group's bodies in Rapier at their saved poses (at rest), or as specified.
    fn materialize(&mut self, g: usize) {
        let saved = std::mem::take(&mut self.groups[g].saved);
        let mut poses = saved.into_iter();
        let members = self.model.groups[g].members.clone();
        for o in members {
            match self.model.obstacles[o].spec.clone() {
                ObstacleSpec::Stem(st) => self.build_stem(o, &st, &mut poses),
                ObstacleSpec::Leaf(leaf, parent) => self.build_leaf(o, &leaf, parent, poses.next()),
                // shapes have no group
                ObstacleSpec::Shape(..) => {}
            }
        }
        let grp = &mut self.groups[g];
        grp.awake = true;
        grp.peak_kinetic_j = 0.0;
        grp.calm_s = 0.0;
        if let Err(i) = self.awake.binary_search(&g) {
            self.awake.insert(i, g);
        }
    }

    /// Takes an awake group out of Rapier, keeping its bodies' poses (velocities go, as in
    /// Rapier's own sleeping).
    fn dematerialize(&mut self, g: usize) {
        let members = self.model.groups[g].members.clone();
        let mut saved = vec![];
        for &o in &members {
            for h in std::mem::take(&mut self.handles[o].bodies) {
                saved.push(*self.bodies[h].position());
                self.bodies.remove(
                    h,
                    &mut self.islands,
                    &mut self.colliders,
                    &mut self.impulse_joints,
                    &mut self.multibody_joints,
                    &mut self.soft_bodies,
                    true,
                );
            }
            self.handles[o].colliders.clear();
        }
        self.groups[g].saved = saved;
        self.groups[g].awake = false;
        self.groups[g].sleeps += 1;
        let b = self.dormant_aabb(g);
        self.groups[g].aabb = b;
        self.grid.insert(g, &b);
        if let Ok(i) = self.awake.binary_search(&g) {
            self.awake.remove(i);
        }
    }

    /// Wakes the dormant groups whose boxes meet `region` [mm]; returns how many woke. Their
    /// colliders enter the broad phase with the next Rapier step.
    pub fn wake_near(&mut self, region: &Aabb, scratch: &mut Vec<usize>) -> usize {
        self.grid.near(region, scratch);
        let mut n = 0;
        for &g in scratch.iter() {
            let grp = &self.groups[g];
            if grp.awake || !grp.aabb.intersects(region) {
                continue;
            }
            let b = grp.aabb;
            self.grid.remove(g, &b);
            self.groups[g].wakes += 1;
            self.materialize(g);
            n += 1;
        }
        n
    }

    /// Wakes the dormant groups whose box meets an awake group's present box loosened by
    /// `margin_mm`, when obstacles collide (a struck stem swinging into a dormant one). Returns
    /// how many woke.
    pub fn wake_near_awake(&mut self, margin_mm: f64, scratch: &mut Vec<usize>) -> usize {
        if !self.model.obstacles_collide {
            return 0;
        }
        let regions: Vec<Aabb> = self
            .awake
            .iter()
            .map(|&g| {
                let mut b = Aabb::new_invalid();
                for &o in &self.model.groups[g].members {
                    for &c in &self.handles[o].colliders {
                        b.merge(&self.colliders[c].compute_aabb());
                    }
                }
                b.loosened(margin_mm)
            })
            .collect();
        regions.iter().map(|r| self.wake_near(r, scratch)).sum()
    }

    /// The sleep test of the awake groups after a Rapier step of `dt_s`: a group that is calm
    /// (kinetic energy below `fraction` of its peak since it woke, and below the floor... see
    /// `ActivitySpec`) for its window, out of every strike (`busy`) and whose box does not meet
    /// `keep_awake` [mm], goes dormant. Returns how many went.
    pub fn sleep_calm(
        &mut self,
        dt_s: f64,
        fraction: f64,
        keep_awake: &Aabb,
        busy: &dyn Fn(usize) -> bool,
    ) -> usize {
        let mut to_sleep = vec![];
        for &g in &self.awake {
            let desc = &self.model.groups[g];
            let ke: f64 = desc
                .members
                .iter()
                .flat_map(|&o| self.handles[o].bodies.iter())
                .map(|&h| self.bodies[h].kinetic_energy())
                .sum::<f64>()
                * J_PER_MG_MM2_PER_MS2;
            let grp = &mut self.groups[g];
            grp.peak_kinetic_j = grp.peak_kinetic_j.max(ke);
            let threshold = (fraction * grp.peak_kinetic_j).max(SLEEP_ENERGY_FLOOR_J);
            if ke < threshold {
                grp.calm_s += dt_s;
            } else {
                grp.calm_s = 0.0;
            }
            if grp.calm_s >= desc.window_s && !desc.members.iter().any(|&o| busy(o)) {
                to_sleep.push(g);
            }
        }
        let mut n = 0;
        for g in to_sleep {
            let near = self.model.groups[g]
                .members
                .iter()
                .flat_map(|&o| self.handles[o].colliders.iter())
                .any(|&c| self.colliders[c].compute_aabb().intersects(keep_awake));
            if !near {
                self.dematerialize(g);
                n += 1;
            }
        }
        n
    }

    /// Radius [mm] of a stem or of a cylinder or capsule shape (0 for leaves, 0.1 for other
    /// shapes: what the viewer draws).
    pub fn radius_mm(&self, o: usize) -> f64 {
        match &self.model.obstacles[o].spec {
            ObstacleSpec::Stem(st) => m_to_mm(st.radius_m),
            ObstacleSpec::Leaf(..) => 0.0,
            ObstacleSpec::Shape(..) => self.handles[o]
                .colliders
                .first()
                .and_then(|c| {
                    let sh = self.colliders[*c].shape();
                    sh.as_capsule()
                        .map(|c| c.radius)
                        .or_else(|| sh.as_cylinder().map(|c| c.radius))
                })
                .unwrap_or(0.1),
        }
    }

    /// The awake groups' bodies.
    pub fn awake_bodies(&self) -> impl Iterator<Item = RigidBodyHandle> + '_ {
        self.awake.iter().flat_map(move |&g| {
            self.model.groups[g]
                .members
                .iter()
                .flat_map(move |&o| self.handles[o].bodies.iter().copied())
        })
    }

    /// The poses [mm] of an obstacle's bodies, awake or dormant.
    pub fn poses(&self, o: usize) -> Vec<Pose> {
        let ob = &self.handles[o];
        if ob.bodies.is_empty() {
            self.dormant_poses(o)
        } else {
            ob.bodies
                .iter()
                .map(|h| *self.bodies[*h].position())
                .collect()
        }
    }

    /// Position [mm] of an obstacle's last body (a stem's top link), awake or dormant.
    pub fn top_position_mm(&self, o: usize) -> Vector {
        if let Some(h) = self.handles[o].bodies.last() {
            return self.bodies[*h].translation();
        }
        self.dormant_poses(o)
            .last()
            .map_or(Vector::ZERO, |p| p.translation)
    }

    /// The poses [mm] of a dormant obstacle's bodies (saved, or as specified).
    pub fn dormant_poses(&self, o: usize) -> Vec<Pose> {
        let ob = &self.model.obstacles[o];
        let Some(g) = ob.group else {
            return vec![];
        };
        let grp = &self.groups[g];
        // the saved poses of the members before this one
        let skip: usize = self.model.groups[g]
            .members
            .iter()
            .take_while(|&&m| m != o)
            .map(|&m| self.model.poses_len(m))
            .sum();
        match (&ob.spec, ob.stem_geometry) {
            (ObstacleSpec::Stem(st), Some((base, l))) if grp.saved.is_empty() => (0..st.links)
                .map(|i| Pose::from_translation(straight_link_centre(base, l, i)))
                .collect(),
            (ObstacleSpec::Stem(st), _) => grp
                .saved
                .get(skip..skip + st.links)
                .map(<[Pose]>::to_vec)
                .unwrap_or_default(),
            _ => grp.saved.get(skip).copied().into_iter().collect(),
        }
    }

    fn attach_collider(
        &mut self,
        co: ColliderBuilder,
        body: RigidBodyHandle,
        obstacle: usize,
    ) -> ColliderHandle {
        let mut co = co
            .collision_groups(obstacle_groups(self.model.obstacles_collide))
            .active_hooks(if self.model.obstacles_collide {
                ActiveHooks::FILTER_CONTACT_PAIRS
            } else {
                ActiveHooks::empty()
            })
            .build();
        co.user_data = collider_user_data(
            obstacle,
            self.model.obstacles.get(obstacle).and_then(|o| o.group),
        );
        self.colliders
            .insert_with_parent(co, body, &mut self.bodies)
    }

    fn spring_joint(anchor1: Vector, anchor2: Vector, k: f64, c: f64) -> SphericalJointBuilder {
        let mut j = SphericalJointBuilder::new()
            .local_anchor1(anchor1)
            .local_anchor2(anchor2)
            .contacts_enabled(false);
        for ax in [JointAxis::AngX, JointAxis::AngY, JointAxis::AngZ] {
            j = j
                .motor_model(ax, MotorModel::ForceBased)
                .motor_position(ax, 0.0, k, c);
        }
        j
    }

    /// A stem's links (capsules) and spring joints in Rapier, at `poses` (at rest) or straight.
    fn build_stem(
        &mut self,
        idx: usize,
        st: &super::scene::StemSpec,
        poses: &mut impl Iterator<Item = Pose>,
    ) {
        let n = st.links;
        let r = m_to_mm(st.radius_m);
        let chain = StemChain::of(st);
        let (l, link_mass) = (chain.link_len, chain.link_mass);
        let base = point_m_to_mm(st.base_m);
        let mut bodies = vec![];
        let mut colliders = vec![];
        for i in 0..n {
            let straight = Pose::from_translation(straight_link_centre(base, l, i));
            let b = self.bodies.insert(
                RigidBodyBuilder::dynamic()
                    .pose(poses.next().unwrap_or(straight))
                    .can_sleep(false),
            );
            let c = self.attach_collider(
                ColliderBuilder::capsule_y(l / 2.0, r).mass(link_mass),
                b,
                idx,
            );
            bodies.push(b);
            colliders.push(c);
        }
        let k = chain.stiffness;
        let w_target = cantilever_first_omega(
            st.youngs_modulus_pa,
            st.radius_m,
            st.density_kg_m3,
            st.height_m,
        ) / MS_PER_S;
        // stiffness-proportional damping for ζ on mode 1
        let c_over_k = 2.0 * st.damping_ratio / w_target;
        for i in 0..n {
            let (parent, a1) = if i == 0 {
                (self.ground, base)
            } else {
                (bodies[i - 1], Vector::new(0.0, l / 2.0, 0.0))
            };
            let j = Self::spring_joint(a1, Vector::new(0.0, -l / 2.0, 0.0), k[i], c_over_k * k[i]);
            self.impulse_joints.insert(parent, bodies[i], j, true);
        }
        self.handles[idx] = ObstacleBodies { bodies, colliders };
    }

    /// A leaf's blade (cuboid) on its petiole joint in Rapier, at `pose` (at rest) or as specified.
    fn build_leaf(
        &mut self,
        idx: usize,
        leaf: &super::scene::LeafSpec,
        parent_stem: Option<usize>,
        pose: Option<Pose>,
    ) {
        let (len, wid, th) = (
            m_to_mm(leaf.length_m),
            m_to_mm(leaf.width_m),
            m_to_mm(leaf.thickness_m),
        );
        // attachment point, parent body, and the anchor in the parent's frame as built straight
        let on_stem = parent_stem.and_then(|s| {
            Some((
                self.model.obstacles[s].stem_geometry?,
                &self.handles[s].bodies,
                leaf.height_m?,
            ))
        });
        let (parent, anchor_world, a1) = match (on_stem, leaf.position_m) {
            (Some(((base, link_len), links, hgt)), _) if !links.is_empty() => {
                let y = m_to_mm(hgt);
                let i = ((y / link_len).floor() as usize).min(links.len() - 1);
                let anchor = base + Vector::new(0.0, y, 0.0);
                let centre = straight_link_centre(base, link_len, i);
                (links[i], anchor, anchor - centre)
            }
            (_, Some(pos)) => (self.ground, point_m_to_mm(pos), point_m_to_mm(pos)),
            // a leaf hangs on a stem or on the ground (checked on load): on the ground at the
            // origin otherwise
            _ => (self.ground, Vector::ZERO, Vector::ZERO),
        };
        let rot = Rotation::from_scaled_axis(Vector::new(0.0, leaf.yaw_deg.to_radians(), 0.0))
            * Rotation::from_scaled_axis(Vector::new(0.0, 0.0, leaf.tilt_deg.to_radians()));
        let center = anchor_world + rot * Vector::new(len / 2.0, 0.0, 0.0);
        let b = self.bodies.insert(
            RigidBodyBuilder::dynamic()
                .pose(pose.unwrap_or(Pose::from_parts(center, rot)))
                .can_sleep(false),
        );
        let rho = leaf.density_kg_m3 * MG_MM3_PER_KG_M3;
        let c = self.attach_collider(
            ColliderBuilder::cuboid(len / 2.0, th / 2.0, wid / 2.0).density(rho),
            b,
            idx,
        );
        let k = leaf.petiole_stiffness_nm_per_rad * MNMM_PER_NM;
        let cd = leaf.petiole_damping_nms_per_rad * MNMMMS_PER_NMS;
        self.impulse_joints.insert(
            parent,
            b,
            Self::spring_joint(a1, Vector::new(-len / 2.0, 0.0, 0.0), k, cd),
            true,
        );
        self.handles[idx] = ObstacleBodies {
            bodies: vec![b],
            colliders: vec![c],
        };
    }

    /// A fixed shape (obstacle `idx`, the scene's `shape[index]`) in Rapier.
    fn add_shape(&mut self, idx: usize, index: usize, sh: &super::scene::ShapeSpec) -> Result<()> {
        let field = |n: &str| format!("shape[{index}].{n}");
        let need = |v: Option<f64>, n: &str| {
            v.map(m_to_mm)
                .ok_or_else(|| Error::invalid(&self.model.source, field(n), "missing"))
        };
        let co = match sh.kind {
            ShapeKind::Cylinder => ColliderBuilder::cylinder(
                need(sh.half_height_m, "half_height_m")?,
                need(sh.radius_m, "radius_m")?,
            ),
            ShapeKind::Capsule => ColliderBuilder::capsule_y(
                need(sh.half_height_m, "half_height_m")?,
                need(sh.radius_m, "radius_m")?,
            ),
            ShapeKind::Cuboid => {
                let h = sh.half_extents_m.ok_or_else(|| {
                    Error::invalid(&self.model.source, field("half_extents_m"), "missing")
                })?;
                ColliderBuilder::cuboid(m_to_mm(h[0]), m_to_mm(h[1]), m_to_mm(h[2]))
            }
            ShapeKind::Convex => {
                let pts: Vec<Vector> = sh
                    .points_m
                    .iter()
                    .flatten()
                    .map(|p| point_m_to_mm(*p))
                    .collect();
                ColliderBuilder::convex_hull(&pts).ok_or_else(|| {
                    Error::invalid(
                        &self.model.source,
                        field("points_m"),
                        "points do not span a volume (no convex hull)",
                    )
                })?
            }
        };
        let a = sh.rotation_deg;
        let rot = Rotation::from_scaled_axis(Vector::new(
            a[0].to_radians(),
            a[1].to_radians(),
            a[2].to_radians(),
        ));
        let b = self.bodies.insert(
            RigidBodyBuilder::fixed().pose(Pose::from_parts(point_m_to_mm(sh.position_m), rot)),
        );
        let c = self.attach_collider(co, b, idx);
        self.handles[idx] = ObstacleBodies {
            bodies: vec![b],
            colliders: vec![c],
        };
        Ok(())
    }

    /// Puts every collider into the broad phase's tree (done by each `step` afterwards).
    fn update_broad_phase(&mut self) {
        let mut events = vec![];
        let handles: Vec<ColliderHandle> = self.colliders.iter().map(|(h, _)| h).collect();
        self.broad_phase.update(
            &self.model.params,
            &self.colliders,
            &self.bodies,
            &handles,
            &[],
            &mut events,
        );
    }

    /// Clears the forces of the last step.
    pub fn reset_forces(&mut self) {
        for (_, b) in self.bodies.iter_mut() {
            b.reset_forces(false);
            b.reset_torques(false);
        }
    }

    /// One Rapier step of the scene's dt_s (`pipeline`: Rapier's workspace).
    pub fn step(&mut self, pipeline: &mut PhysicsPipeline) {
        self.step_ms(pipeline, self.model.params.dt);
    }

    /// One Rapier step of `dt_s`: the scene's dt_s, or a division of it (the contact softness
    /// stays the scene's).
    pub fn step_by(&mut self, pipeline: &mut PhysicsPipeline, dt_s: f64) {
        self.step_ms(pipeline, s_to_ms(dt_s));
    }

    fn step_ms(&mut self, pipeline: &mut PhysicsPipeline, dt_ms: f64) {
        let mut params = self.model.params;
        if dt_ms != params.dt {
            params.dt = dt_ms;
            params.min_ccd_dt = dt_ms / 100.0;
        }
        if dt_ms != self.last_dt_ms {
            // the last step's impulses, as those of the same forces over this step
            params.warmstart_coefficient *= dt_ms / self.last_dt_ms;
            self.last_dt_ms = dt_ms;
        }
        pipeline.step(
            self.model.gravity,
            &params,
            &mut self.islands,
            &mut self.broad_phase,
            &mut self.narrow_phase,
            &mut self.bodies,
            &mut self.colliders,
            &mut self.impulse_joints,
            &mut self.multibody_joints,
            &mut self.soft_bodies,
            &mut self.ccd,
            &ObstaclePairs,
            &(),
        );
    }

    /// 1/m_e [1/kg] of body b to a force along `dir` at world point p [mm]:
    /// 1/m + (r×f̂)ᵀ I⁻¹ (r×f̂), r from the centre of mass (0 for a fixed body).
    pub fn inverse_effective_mass_per_kg(
        &self,
        b: RigidBodyHandle,
        p_mm: Vector,
        dir: Vector,
    ) -> f64 {
        let body = &self.bodies[b];
        if !body.is_dynamic() || dir.length_squared() == 0.0 {
            return 0.0;
        }
        let mp = body.mass_properties();
        let f = dir.normalize();
        let rf = (p_mm - mp.world_com).cross(f);
        let inv_mg = mp.effective_inv_mass.dot(f * f) + rf.dot(mp.effective_world_inv_inertia * rf);
        kg_to_mg(inv_mg)
    }

    pub fn obstacle_of(&self, c: ColliderHandle) -> usize {
        (self.colliders[c].user_data & u64::MAX as u128) as usize
    }
}

/// The free insect body in Rapier: turning about the stroke axis, translating, or both.
fn insect_builder(ib: &InsectBody) -> RigidBodyBuilder {
    if let Some((principal, axes, omega)) = ib.rigid {
        let v0 = ib.velocity_m_s;
        let inertia = principal.map(|i| i * MGMM2_PER_KGM2);
        return RigidBodyBuilder::dynamic()
            .pose(Pose::from_parts(
                point_m_to_mm(ib.position_m),
                Rotation::from_scaled_axis(Vector::new(axes[0], axes[1], axes[2])),
            ))
            .additional_mass_properties(MassProperties::new(
                Vector::ZERO,
                kg_to_mg(ib.mass_kg),
                Vector::new(inertia[0], inertia[1], inertia[2]),
            ))
            .linvel(Vector::new(v0[0], v0[1], v0[2]) * (MM_PER_M / MS_PER_S))
            .angvel(Vector::new(omega[0], omega[1], omega[2]) / MS_PER_S)
            .gravity_scale(0.0)
            .can_sleep(false);
    }
    let inertia = ib.inertia_kg_m2 * MGMM2_PER_KGM2;
    let locked = match (ib.turns, ib.flies) {
        (true, false) => LockedAxes::TRANSLATION_LOCKED,
        (false, true) => LockedAxes::ROTATION_LOCKED,
        _ => LockedAxes::empty(),
    };
    let v0 = ib.velocity_m_s;
    RigidBodyBuilder::dynamic()
        .translation(point_m_to_mm(ib.position_m))
        .additional_mass_properties(MassProperties::new(
            Vector::ZERO,
            kg_to_mg(ib.mass_kg),
            Vector::new(inertia, inertia, inertia),
        ))
        .linvel(Vector::new(v0[0], v0[1], v0[2]) * (MM_PER_M / MS_PER_S))
        .gravity_scale(0.0)
        .locked_axes(locked)
        .can_sleep(false)
}
