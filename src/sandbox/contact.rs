//! Wing–obstacle contacts: the wing's collision proxies (capsules of the vein radius along the
//! vein, optional membrane plates behind it) posed from the root pose and the FE deflection,
//! queried with parry against the obstacle colliders that Rapier's broad phase returns for the
//! wing's bounding box; and the contact law (penalty normal force with damping, Coulomb friction).

use super::world::ObstacleWorld;
use rapier3d_f64::parry::query::{self, ClosestPoints};
use rapier3d_f64::parry::shape::{Capsule, Cuboid, Segment};
use rapier3d_f64::prelude::*;

/// One contact (Rapier units: mm).
#[derive(Debug, Clone, Copy)]
pub struct ContactGeom {
    pub obstacle: usize,
    pub collider: ColliderHandle,
    /// Point on the wing and on the obstacle [mm].
    pub point_wing: Vector,
    pub point_obstacle: Vector,
    /// Unit normal from the wing into the obstacle.
    pub normal: Vector,
    /// Penetration depth [mm] (> 0).
    pub depth: f64,
}

impl ContactGeom {
    /// From a parry contact between a wing proxy (shape 1) and collider `ch` (shape 2).
    fn from_parry(world: &ObstacleWorld, ch: ColliderHandle, c: &query::Contact) -> Self {
        ContactGeom {
            obstacle: world.obstacle_of(ch),
            collider: ch,
            point_wing: c.point1,
            point_obstacle: c.point2,
            normal: c.normal1,
            depth: -c.dist,
        }
    }
}

/// The wing's proxies at one instant [mm]: node positions, vein radius, membrane chord and the
/// direction the membrane hangs in (−stroke axis), and the transverse direction e_w.
pub struct WingPose<'a> {
    pub nodes: &'a [Vector],
    pub radius: f64,
    pub chord: f64,
    pub chord_dir: Vector,
    pub e_w: Vector,
}

impl WingPose<'_> {
    /// Bounding box of all proxies, loosened by `margin` [mm].
    pub fn aabb(&self, margin: f64) -> Aabb {
        let mut lo = Vector::splat(f64::INFINITY);
        let mut hi = Vector::splat(f64::NEG_INFINITY);
        for p in self.nodes {
            for q in [*p, *p + self.chord_dir * self.chord] {
                lo = lo.min(q);
                hi = hi.max(q);
            }
        }
        let m = Vector::splat(self.radius + margin);
        Aabb::new(lo - m, hi + m)
    }
}

/// Obstacle colliders whose broad-phase boxes meet `aabb` (Rapier's BVH).
pub fn candidates(world: &ObstacleWorld, aabb: Aabb, out: &mut Vec<ColliderHandle>) {
    out.clear();
    let qp = world.broad_phase.as_query_pipeline(
        world.narrow_phase.query_dispatcher(),
        &world.bodies,
        &world.colliders,
        QueryFilter::default(),
    );
    out.extend(qp.intersect_aabb_conservative(aabb).map(|(h, _)| h));
}

/// The deepest contact of the wing with each obstacle (over its candidate colliders).
pub fn detect(
    world: &ObstacleWorld,
    wing: &WingPose,
    cands: &[ColliderHandle],
    out: &mut Vec<ContactGeom>,
) {
    out.clear();
    let r = wing.radius;
    for &ch in cands {
        let co = &world.colliders[ch];
        let pos = co.position();
        let co_aabb = co.compute_aabb().loosened(r + wing.chord);
        let mut best: Option<ContactGeom> = None;
        let mut keep = |c: ContactGeom| {
            if best.is_none_or(|b| c.depth > b.depth) {
                best = Some(c);
            }
        };
        for j in 0..wing.nodes.len() - 1 {
            let (a, b) = (wing.nodes[j], wing.nodes[j + 1]);
            let seg_box = Aabb::new(a.min(b), a.max(b)).loosened(r);
            if !seg_box.intersects(&co_aabb) {
                continue;
            }
            // the vein: a capsule = its segment rounded by r; query the core segment
            let seg = Segment::new(a, b);
            match query::closest_points(&Pose::IDENTITY, &seg, pos, co.shape(), r) {
                Ok(ClosestPoints::WithinMargin(p1, p2)) => {
                    let d = p2 - p1;
                    let dist = d.length();
                    if dist < r && dist > 0.0 {
                        let n = d / dist;
                        keep(ContactGeom {
                            obstacle: world.obstacle_of(ch),
                            collider: ch,
                            point_wing: p1 + n * r,
                            point_obstacle: p2,
                            normal: n,
                            depth: r - dist,
                        });
                    }
                }
                Ok(ClosestPoints::Intersecting) => {
                    // the core itself is inside: deep contact, depth from the rounded shape
                    let cap = Capsule::new(a, b, r);
                    if let Ok(Some(c)) = query::contact(&Pose::IDENTITY, &cap, pos, co.shape(), 0.0)
                    {
                        keep(ContactGeom::from_parry(world, ch, &c));
                    }
                }
                _ => {}
            }
            if wing.chord > 0.0 {
                // membrane plate behind this segment: thickness 2r, hanging along chord_dir
                let mid = (a + b) * 0.5 + wing.chord_dir * (wing.chord / 2.0);
                let ex = (b - a).normalize();
                let ey = -wing.chord_dir;
                let ez = ex.cross(ey);
                let rot = Rotation::from_mat3(&rapier3d_f64::glamx::DMat3::from_cols(ex, ey, ez));
                let plate = Cuboid::new(Vector::new((b - a).length() / 2.0, wing.chord / 2.0, r));
                if let Ok(Some(c)) =
                    query::contact(&Pose::from_parts(mid, rot), &plate, pos, co.shape(), 0.0)
                {
                    if c.dist < 0.0 {
                        keep(ContactGeom::from_parry(world, ch, &c));
                    }
                }
            }
        }
        // one contact per obstacle: a stem's link capsules overlap at its joints, and a wing
        // crossing there must not be pushed twice
        if let Some(b) = best {
            match out.iter_mut().find(|c| c.obstacle == b.obstacle) {
                Some(c) if c.depth < b.depth => *c = b,
                Some(_) => {}
                None => out.push(b),
            }
        }
    }
}

/// Penalty contact law (SI): F_n = max(0, k δ + c δ̇), Coulomb friction regularised below
/// `slip_velocity`.
#[derive(Debug, Clone, Copy)]
pub struct ContactLaw {
    pub stiffness_n_per_m: f64,
    pub damping_ns_per_m: f64,
    pub friction: f64,
    pub slip_velocity_m_s: f64,
}

/// The force of one contact (SI).
#[derive(Debug, Clone, Copy, Default)]
pub struct ContactForce {
    /// Force on the wing [N] (the obstacle gets the opposite).
    pub on_wing: Vector,
    pub normal_force: f64,
    pub depth_m: f64,
    pub depth_rate_m_s: f64,
    /// Friction dissipation rate [W].
    pub friction_power: f64,
}

impl ContactLaw {
    /// `normal` from wing to obstacle; velocities of the wing point and the obstacle point [m/s].
    pub fn force(
        &self,
        depth_m: f64,
        normal: Vector,
        v_wing: Vector,
        v_obstacle: Vector,
    ) -> ContactForce {
        let v_rel = v_wing - v_obstacle;
        let rate = v_rel.dot(normal);
        let fn_ = (self.stiffness_n_per_m * depth_m + self.damping_ns_per_m * rate).max(0.0);
        let vt = v_rel - normal * rate;
        let vt2 = vt.length_squared();
        let ft = vt * (self.friction * fn_ / (vt2 + self.slip_velocity_m_s.powi(2)).sqrt());
        ContactForce {
            on_wing: -normal * fn_ - ft,
            normal_force: fn_,
            depth_m,
            depth_rate_m_s: rate,
            friction_power: ft.dot(vt),
        }
    }
}
