//! Wing–obstacle contacts: the wing's collision proxies (capsules of the vein radius along the
//! vein, optional membrane plates behind it) posed from the root pose and the FE deflection,
//! queried with parry against the obstacle colliders that Rapier's broad phase returns for the
//! wing's bounding box; and the contact law (penalty normal force with damping, Coulomb friction).

use super::world::ObstacleWorld;
use rapier3d_f64::parry::query::{self, ClosestPoints};
use rapier3d_f64::parry::shape::{Capsule, Cuboid, Segment};
use rapier3d_f64::prelude::*;

/// One contact (Rapier units: mm).
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize)]
pub struct ContactGeom {
    pub obstacle: usize,
    pub collider: ColliderHandle,
    /// Point on the wing and on the obstacle [mm].
    pub point_wing: Vector,
    pub point_obstacle: Vector,
    /// Unit normal from the wing into the obstacle.
    pub normal: Vector,
    /// Penetration depth [mm] (> 0; down to −margin for contacts detected within a margin).
    pub depth: f64,
    /// The wing segment (between nodes `segment` and `segment + 1`) and the point's place on it.
    pub segment: usize,
    pub xi: f64,
}

impl ContactGeom {
    /// From a parry contact between a wing proxy (shape 1) and collider `ch` (shape 2).
    fn from_parry(
        world: &ObstacleWorld,
        ch: ColliderHandle,
        c: &query::Contact,
        segment: usize,
        xi: f64,
    ) -> Self {
        ContactGeom {
            obstacle: world.obstacle_of(ch),
            collider: ch,
            point_wing: c.point1,
            point_obstacle: c.point2,
            normal: c.normal1,
            depth: -c.dist,
            segment,
            xi,
        }
    }
}

/// The wing's proxies at one instant [mm]: node positions, vein radius, membrane chord and the
/// direction the membrane hangs in (−stroke axis).
pub struct WingPose<'a> {
    pub nodes: &'a [Vector],
    pub radius: f64,
    pub chord: f64,
    pub chord_dir: Vector,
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

/// Place ξ ∈ [0, 1] of the projection of p on segment a–b.
fn place_on(a: Vector, b: Vector, p: Vector) -> f64 {
    let d = b - a;
    ((p - a).dot(d) / d.length_squared().max(f64::MIN_POSITIVE)).clamp(0.0, 1.0)
}

/// The wing's contacts with the obstacles: per obstacle, the deepest contact of each run of
/// consecutive wing segments touching it (over its candidate colliders), counting proxies that
/// come within `margin` [mm] of an obstacle (then with depth ≥ −margin). A stem's link capsules
/// overlap at its joints, and a wing crossing there must not be pushed twice; a vein bent over
/// a blade that touches it at two places is pushed at both, each contact moving continuously.
pub fn detect(
    world: &ObstacleWorld,
    wing: &WingPose,
    cands: &[ColliderHandle],
    margin: f64,
    out: &mut Vec<ContactGeom>,
) {
    out.clear();
    let r = wing.radius;
    for &ch in cands {
        let co = &world.colliders[ch];
        let pos = co.position();
        let co_aabb = co.compute_aabb().loosened(r + wing.chord + margin);
        for j in 0..wing.nodes.len() - 1 {
            let mut best: Option<ContactGeom> = None;
            let mut keep = |c: ContactGeom| {
                if best.is_none_or(|b| c.depth > b.depth) {
                    best = Some(c);
                }
            };
            let (a, b) = (wing.nodes[j], wing.nodes[j + 1]);
            let seg_box = Aabb::new(a.min(b), a.max(b)).loosened(r + margin);
            if !seg_box.intersects(&co_aabb) {
                continue;
            }
            // the vein: a capsule = its segment rounded by r; query the core segment
            let seg = Segment::new(a, b);
            match query::closest_points(&Pose::IDENTITY, &seg, pos, co.shape(), r + margin) {
                Ok(ClosestPoints::WithinMargin(p1, p2)) => {
                    let d = p2 - p1;
                    let dist = d.length();
                    if dist < r + margin && dist > 0.0 {
                        let n = d / dist;
                        keep(ContactGeom {
                            obstacle: world.obstacle_of(ch),
                            collider: ch,
                            point_wing: p1 + n * r,
                            point_obstacle: p2,
                            normal: n,
                            depth: r - dist,
                            segment: j,
                            xi: place_on(a, b, p1),
                        });
                    }
                }
                Ok(ClosestPoints::Intersecting) => {
                    // the core itself is inside: deep contact, depth from the rounded shape
                    let cap = Capsule::new(a, b, r);
                    if let Ok(Some(c)) = query::contact(&Pose::IDENTITY, &cap, pos, co.shape(), 0.0)
                    {
                        let xi = place_on(a, b, c.point1);
                        keep(ContactGeom::from_parry(world, ch, &c, j, xi));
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
                    query::contact(&Pose::from_parts(mid, rot), &plate, pos, co.shape(), margin)
                {
                    if c.dist < margin.max(0.0) && (margin > 0.0 || c.dist < 0.0) {
                        let xi = place_on(a, b, c.point1);
                        keep(ContactGeom::from_parry(world, ch, &c, j, xi));
                    }
                }
            }
            if let Some(b) = best {
                out.push(b);
            }
        }
    }
    // per (obstacle, segment) the deepest, then per run of consecutive segments the deepest
    out.sort_by(|a, b| {
        (a.obstacle, a.segment)
            .cmp(&(b.obstacle, b.segment))
            .then(b.depth.total_cmp(&a.depth))
    });
    let mut k = 0;
    let mut run_end = 0;
    for i in 0..out.len() {
        let c = out[i];
        if k > 0 && out[k - 1].obstacle == c.obstacle && c.segment <= run_end + 1 {
            if c.depth > out[k - 1].depth {
                out[k - 1] = c;
            }
            run_end = run_end.max(c.segment);
            continue;
        }
        out[k] = c;
        run_end = c.segment;
        k += 1;
    }
    out.truncate(k);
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
#[derive(Debug, Clone, Copy, Default, serde::Serialize, serde::Deserialize)]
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
