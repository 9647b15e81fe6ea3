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

/// One obstacle: its bodies (links) and colliders; collider `user_data` holds its index.
#[derive(Debug, Clone)]
pub struct Obstacle {
    pub name: String,
    pub kind: ObstacleKind,
    pub bodies: Vec<RigidBodyHandle>,
    pub colliders: Vec<ColliderHandle>,
    /// Smallest body mass [kg] (for the stability limit of the explicit coupling).
    pub min_mass_kg: f64,
    /// Stems: the first natural frequency [Hz] the chain was calibrated to, and the base
    /// point and link length [mm] (the stem is built straight).
    pub frequency_hz: Option<f64>,
    pub stem_geometry: Option<(Vector, f64)>,
}

/// The Rapier side of the scene.
pub struct ObstacleWorld {
    pub params: IntegrationParameters,
    pub gravity: Vector,
    pub pipeline: PhysicsPipeline,
    pub islands: IslandManager,
    pub broad_phase: BroadPhaseBvh,
    pub narrow_phase: NarrowPhase,
    pub bodies: RigidBodySet,
    pub colliders: ColliderSet,
    pub impulse_joints: ImpulseJointSet,
    pub multibody_joints: MultibodyJointSet,
    pub soft_bodies: SoftBodySet,
    pub ccd: CCDSolver,
    pub obstacles: Vec<Obstacle>,
    pub insect_body: Option<RigidBodyHandle>,
    ground: RigidBodyHandle,
}

/// Obstacles do not collide with each other: the wing's contacts are the object of study, and
/// a leaf overlaps the stem link it hangs from.
fn obstacle_groups() -> InteractionGroups {
    InteractionGroups::new(Group::GROUP_1, Group::NONE, InteractionTestMode::And)
}

/// First natural frequency [rad/s] of a cantilever chain of rigid links with base-joint
/// stiffnesses `k` (small angles): K φ = ω² M φ, φ the absolute link angles.
pub fn chain_first_omega(link_mass: f64, link_len: f64, link_inertia: f64, k: &[f64]) -> f64 {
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
    let l = m.cholesky().expect("chain mass is definite").l();
    let li = l.clone().try_inverse().unwrap();
    let a = &li * kk * li.transpose();
    let ev = SymmetricEigen::new(a).eigenvalues;
    ev.iter().cloned().fold(f64::INFINITY, f64::min).sqrt()
}

/// Cantilever first frequency [rad/s]: (1.8751)² √(EI/(ρA H⁴)).
pub fn cantilever_first_omega(e: f64, radius: f64, density: f64, height: f64) -> f64 {
    let i = PI * radius.powi(4) / 4.0;
    let a = PI * radius * radius;
    1.875_104_068_711_961f64.powi(2) * (e * i / (density * a * height.powi(4))).sqrt()
}

impl ObstacleWorld {
    pub fn build(scene: &Scene) -> Result<Self> {
        let mut params = IntegrationParameters::default();
        params.dt = s_to_ms(scene.time.dt_s);
        params.length_unit = 1.0;
        params.contact_recycling = false;
        params.min_ccd_dt = params.dt / 100.0;
        params.contact_softness.natural_frequency = 0.5 / params.dt;
        params.static_contact_softness.natural_frequency = 1.0 / params.dt;
        params.num_solver_iterations = scene.time.solver_iterations;
        params.warmstart_joints = true;
        let mut w = ObstacleWorld {
            params,
            gravity: Vector::new(0.0, -9.81e-3, 0.0), // mm/ms²
            pipeline: PhysicsPipeline::new(),
            islands: IslandManager::new(),
            broad_phase: BroadPhaseBvh::new(),
            narrow_phase: NarrowPhase::new(),
            bodies: RigidBodySet::new(),
            colliders: ColliderSet::new(),
            impulse_joints: ImpulseJointSet::new(),
            multibody_joints: MultibodyJointSet::new(),
            soft_bodies: SoftBodySet::new(),
            ccd: CCDSolver::new(),
            obstacles: vec![],
            insect_body: None,
            ground: RigidBodyHandle::invalid(),
        };
        w.ground = w.bodies.insert(RigidBodyBuilder::fixed());
        for (i, st) in scene.stems.iter().enumerate() {
            w.add_stem(i, st);
        }
        for (i, leaf) in scene.leaves.iter().enumerate() {
            w.add_leaf(i, leaf)?;
        }
        for (i, sh) in scene.shapes.iter().enumerate() {
            w.add_shape(i, sh, &scene.source)?;
        }
        if scene.body.kind == BodyKind::Free {
            let inertia = scene.body.inertia_kg_m2.unwrap() * MGMM2_PER_KGM2;
            let mass = kg_to_mg(scene.body.mass_kg.unwrap());
            let b = RigidBodyBuilder::dynamic()
                .translation(point_m_to_mm(scene.body.root_position_m))
                .additional_mass_properties(MassProperties::new(
                    Vector::ZERO,
                    mass,
                    Vector::new(inertia, inertia, inertia),
                ))
                .gravity_scale(0.0)
                .locked_axes(LockedAxes::TRANSLATION_LOCKED)
                .can_sleep(false);
            w.insect_body = Some(w.bodies.insert(b));
        }
        // one step of zero length is not needed: the broad phase is filled by the first step;
        // fill it now so that the first contact query sees every collider
        w.update_broad_phase();
        Ok(w)
    }

    fn attach_collider(
        &mut self,
        co: ColliderBuilder,
        body: RigidBodyHandle,
        obstacle: usize,
    ) -> ColliderHandle {
        let mut co = co.collision_groups(obstacle_groups()).build();
        co.user_data = obstacle as u128;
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

    fn add_stem(&mut self, index: usize, st: &super::scene::StemSpec) {
        let idx = self.obstacles.len();
        let n = st.links;
        let (h, r) = (m_to_mm(st.height_m), m_to_mm(st.radius_m));
        let l = h / n as f64;
        let rho = st.density_kg_m3 * MG_MM3_PER_KG_M3;
        let link_mass = rho * PI * r * r * l; // the cylinder's mass, caps not counted
        let base = point_m_to_mm(st.base_m);
        let mut bodies = vec![];
        let mut colliders = vec![];
        for i in 0..n {
            let b = self.bodies.insert(
                RigidBodyBuilder::dynamic()
                    .translation(base + Vector::new(0.0, (i as f64 + 0.5) * l, 0.0))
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
        // stiffness: EI/ℓ per joint (2EI/ℓ at the base), scaled so the chain's first frequency is the cantilever's
        let inertia = self.bodies[bodies[0]]
            .mass_properties()
            .local_mprops
            .principal_inertia()
            .x; // about a transverse axis
        let ei = st.youngs_modulus_pa * PI * st.radius_m.powi(4) / 4.0 * MNMM_PER_NM * MM_PER_M; // N·m² → mN·mm²
        let mut k: Vec<f64> = (0..n)
            .map(|i| if i == 0 { 2.0 * ei / l } else { ei / l })
            .collect();
        let w_chain = chain_first_omega(link_mass, l, inertia, &k); // rad/ms
        let w_target = cantilever_first_omega(
            st.youngs_modulus_pa,
            st.radius_m,
            st.density_kg_m3,
            st.height_m,
        ) / MS_PER_S;
        let scale = (w_target / w_chain).powi(2);
        k.iter_mut().for_each(|v| *v *= scale);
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
        self.obstacles.push(Obstacle {
            name: format!("stem{index}"),
            kind: ObstacleKind::Stem,
            bodies,
            colliders,
            min_mass_kg: mg_to_kg(link_mass),
            frequency_hz: Some(w_target * MS_PER_S / (2.0 * PI)),
            stem_geometry: Some((base, l)),
        });
    }

    fn add_leaf(&mut self, index: usize, leaf: &super::scene::LeafSpec) -> Result<()> {
        let idx = self.obstacles.len();
        let (len, wid, th) = (
            m_to_mm(leaf.length_m),
            m_to_mm(leaf.width_m),
            m_to_mm(leaf.thickness_m),
        );
        // attachment point and parent body
        let (parent, anchor_world) = match (leaf.stem, leaf.height_m, leaf.position_m) {
            (Some(s), Some(hgt), _) => {
                let stem = self
                    .obstacles
                    .iter()
                    .filter(|o| o.kind == ObstacleKind::Stem)
                    .nth(s)
                    .ok_or_else(|| Error::Other(format!("leaf {index}: no stem {s}")))?;
                let (base, link_len) = stem.stem_geometry.expect("stems record their geometry");
                let y = m_to_mm(hgt);
                let i = ((y / link_len).floor() as usize).min(stem.bodies.len() - 1);
                (stem.bodies[i], base + Vector::new(0.0, y, 0.0))
            }
            (_, _, Some(pos)) => (self.ground, point_m_to_mm(pos)),
            _ => unreachable!("validated"),
        };
        let rot = Rotation::from_scaled_axis(Vector::new(0.0, leaf.yaw_deg.to_radians(), 0.0))
            * Rotation::from_scaled_axis(Vector::new(0.0, 0.0, leaf.tilt_deg.to_radians()));
        let center = anchor_world + rot * Vector::new(len / 2.0, 0.0, 0.0);
        let b = self.bodies.insert(
            RigidBodyBuilder::dynamic()
                .pose(Pose::from_parts(center, rot))
                .can_sleep(false),
        );
        let rho = leaf.density_kg_m3 * MG_MM3_PER_KG_M3;
        let c = self.attach_collider(
            ColliderBuilder::cuboid(len / 2.0, th / 2.0, wid / 2.0).density(rho),
            b,
            idx,
        );
        let parent_pose = *self.bodies[parent].position();
        let a1 = parent_pose
            .inv_mul(&Pose::from_parts(anchor_world, Rotation::IDENTITY))
            .translation;
        let k = leaf.petiole_stiffness_nm_per_rad * MNMM_PER_NM;
        let cd = leaf.petiole_damping_nms_per_rad * MNMMMS_PER_NMS;
        self.impulse_joints.insert(
            parent,
            b,
            Self::spring_joint(a1, Vector::new(-len / 2.0, 0.0, 0.0), k, cd),
            true,
        );
        let mass = self.bodies[b].mass();
        self.obstacles.push(Obstacle {
            name: format!("leaf{index}"),
            kind: ObstacleKind::Leaf,
            bodies: vec![b],
            colliders: vec![c],
            min_mass_kg: mg_to_kg(mass),
            frequency_hz: None,
            stem_geometry: None,
        });
        Ok(())
    }

    fn add_shape(
        &mut self,
        index: usize,
        sh: &super::scene::ShapeSpec,
        source: &str,
    ) -> Result<()> {
        let idx = self.obstacles.len();
        let mm = |v: Option<f64>| m_to_mm(v.unwrap());
        let co = match sh.kind {
            ShapeKind::Cylinder => ColliderBuilder::cylinder(mm(sh.half_height_m), mm(sh.radius_m)),
            ShapeKind::Capsule => ColliderBuilder::capsule_y(mm(sh.half_height_m), mm(sh.radius_m)),
            ShapeKind::Cuboid => {
                let h = sh.half_extents_m.unwrap();
                ColliderBuilder::cuboid(m_to_mm(h[0]), m_to_mm(h[1]), m_to_mm(h[2]))
            }
            ShapeKind::Convex => {
                let pts: Vec<Vector> = sh
                    .points_m
                    .as_ref()
                    .unwrap()
                    .iter()
                    .map(|p| point_m_to_mm(*p))
                    .collect();
                ColliderBuilder::convex_hull(&pts).ok_or_else(|| {
                    Error::invalid(
                        source,
                        format!("shape[{index}].points_m"),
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
        self.obstacles.push(Obstacle {
            name: format!("shape{index}"),
            kind: ObstacleKind::Shape,
            bodies: vec![b],
            colliders: vec![c],
            min_mass_kg: f64::INFINITY,
            frequency_hz: None,
            stem_geometry: None,
        });
        Ok(())
    }

    /// Puts every collider into the broad phase's tree (done by each `step` afterwards).
    fn update_broad_phase(&mut self) {
        let mut events = vec![];
        let handles: Vec<ColliderHandle> = self.colliders.iter().map(|(h, _)| h).collect();
        self.broad_phase.update(
            &self.params,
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

    /// One Rapier step of the obstacles.
    pub fn step(&mut self) {
        self.pipeline.step(
            self.gravity,
            &self.params,
            &mut self.islands,
            &mut self.broad_phase,
            &mut self.narrow_phase,
            &mut self.bodies,
            &mut self.colliders,
            &mut self.impulse_joints,
            &mut self.multibody_joints,
            &mut self.soft_bodies,
            &mut self.ccd,
            &(),
            &(),
        );
    }

    pub fn obstacle_of(&self, c: ColliderHandle) -> usize {
        self.colliders[c].user_data as usize
    }
}
