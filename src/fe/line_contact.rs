//! Line contact of the vein with an obstacle (docs §2.10): a force per unit length along the
//! vein, integrated over the part of each element that penetrates.
//!
//! Each element's chord c(ξ) = (1 − ξ)·a + ξ·b (ξ ∈ [0, 1], the points `LoadContext::point`
//! gives) meets the obstacle where its section's penetration δ(ξ) > 0. The interval
//! [ξ₀, ξ₁] of that is found at every evaluation (bisection from the deepest point of the chord),
//! and the traction f(ξ) = −n·(k_l δ + c_l δ̇)₊ − μ F_n v_t/√(|v_t|² + v_s²) is integrated by
//! Gauss–Legendre over it. δ vanishes at both ends, so the integral is smooth in the
//! configuration and its derivative is the integral of the traction's (Leibniz): the Newton
//! tangent at each Gauss point, the contact onset resolved to a fraction of an element by the
//! interval, not by the mesh. Refining the mesh changes only the chord's error.
//!
//! The rigid limit is reached by design: with k_l = κ·EI/r⁴ (= κπE/4 for a solid section) a
//! straight vein pressed by a force P sinks by δ = P·β/(2k_l), β = (k_l/4EI)^¼ (beam on an
//! elastic foundation), δ/r = 0.354·κ^(−¾)·P r²/EI; on a curved obstacle the patch is shorter
//! and δ larger. κ = [`RIGID_KAPPA`] keeps δ under 1 % of r in the clearance study's impact
//! on its post (4.7 m/s, 0.2 N), where the peak moments no longer change with k_l (docs §2.10).

use super::formulation::{LoadContext, VeinPoint};
use super::params::WingParams;

/// κ of the rigid design k_l = κ·EI/r⁴ (see the module's text).
pub const RIGID_KAPPA: f64 = 30.0;

/// Gauss–Legendre points (on [0, 1]) and weights of one penetration interval.
const GAUSS: [(f64, f64); 4] = [
    (0.069_431_844_202_973_7, 0.173_927_422_568_726_9),
    (0.330_009_478_207_571_9, 0.326_072_577_431_273_1),
    (0.669_990_521_792_428_1, 0.326_072_577_431_273_1),
    (0.930_568_155_797_026_3, 0.173_927_422_568_726_9),
];

/// Bisection steps of each end of the interval (its ends to 2⁻¹⁴ of the element, 3 nm on the
/// paper's mesh; the traction vanishes there).
const BISECTIONS: usize = 14;

/// The law per unit length of vein (SI).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineLaw {
    /// k_l [N/m²]: force per unit length per metre of penetration.
    pub stiffness_n_per_m2: f64,
    /// c_l [N s/m²]: on the approach rate, only while penetrating.
    pub damping_ns_per_m2: f64,
    pub friction: f64,
    /// Slip velocity of the regularised Coulomb friction [m/s].
    pub slip_velocity_m_s: f64,
    /// Adhesive tension per unit length [N/m] the contact can carry before it lets go (0: none).
    pub pull_off_n_per_m: f64,
}

impl LineLaw {
    /// The rigid design k_l = κ·EI/r⁴ for a vein of bending stiffness EI [N m²] and radius
    /// r [m].
    pub fn rigid_stiffness(ei_nm2: f64, radius_m: f64) -> f64 {
        RIGID_KAPPA * ei_nm2 / radius_m.powi(4)
    }
    /// The rigid design of `wing`: κ·EI/r⁴ of its thinnest section, with the least modulus of
    /// its beams (= κπE/4 for a solid vein).
    pub fn rigid_stiffness_of(wing: &WingParams) -> f64 {
        let r = 0.5 * wing.min_diameter_m();
        let e = wing
            .beam1
            .youngs_modulus_pa
            .min(wing.beam2.youngs_modulus_pa);
        Self::rigid_stiffness(e * std::f64::consts::PI * r.powi(4) / 4.0, r)
    }
    /// The penetration below which the adhesive law still pulls (a negative δ) [m].
    fn adhesive_reach(&self) -> f64 {
        if self.pull_off_n_per_m > 0.0 {
            self.pull_off_n_per_m / self.stiffness_n_per_m2
        } else {
            0.0
        }
    }
}

/// What a vein section sees of the obstacle at one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Probe {
    /// Penetration of the vein's section into the obstacle [m] (> 0: in contact).
    pub depth_m: f64,
    /// Unit normal from the vein into the obstacle.
    pub normal: [f64; 3],
    /// Velocity of the obstacle's point in the frame of the vein's velocities [m/s].
    pub v_obstacle: [f64; 3],
    /// The point on the obstacle's surface [m].
    pub point_obstacle: [f64; 3],
    /// 1/ρ with ∂n/∂x = −(I − n nᵀ)/ρ: ρ from the vein's centre to the surface's centre of
    /// curvature (> 0 convex; 0 for a flat face or where unknown).
    pub normal_turn_per_m: f64,
    /// Which part of the obstacle (a collider), for its reaction.
    pub part: usize,
}

/// An obstacle as the vein sees it over one evaluation of the load (wing frame, SI).
pub trait Surface {
    /// The place ξ on the chord a–b nearest the obstacle, or None when the chord is farther
    /// from it than any penetration (the element is skipped).
    fn deepest_on(&self, a: [f64; 3], b: [f64; 3]) -> Option<f64>;
    /// The section at point p; None when far.
    fn probe(&self, p: [f64; 3]) -> Option<Probe>;
}

/// One element's contact with one obstacle, integrated: the force on the vein [N], its
/// normal part [N], the force-weighted place along the element and on the obstacle, the
/// deepest penetration [m], the friction's dissipation rate [W] and the part carrying most.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ElementContact {
    pub force: [f64; 3],
    pub normal_force_n: f64,
    pub xi: f64,
    pub point_obstacle: [f64; 3],
    pub depth_m: f64,
    pub friction_power_w: f64,
    /// The normal damper's dissipation rate [W] and the penalty's elastic energy ∫½k_lδ²ds [J].
    pub damping_power_w: f64,
    pub penalty_energy_j: f64,
    pub part: usize,
    /// The largest slip speed over the interval [m/s].
    pub slip_m_s: f64,
}

#[inline]
fn lerp(a: [f64; 3], b: [f64; 3], t: f64) -> [f64; 3] {
    [
        a[0] + t * (b[0] - a[0]),
        a[1] + t * (b[1] - a[1]),
        a[2] + t * (b[2] - a[2]),
    ]
}

#[inline]
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The traction at one point: force per length on the vein [N/m], normal part, approach
/// rate δ̇, tangential slip v_t, its speed |v_t| and regularised s = √(|v_t|² + v_s²), and the
/// friction's dissipation per length [W/m].
struct Traction {
    f: [f64; 3],
    normal: f64,
    rate: f64,
    vt: [f64; 3],
    slip: f64,
    s: f64,
    power: f64,
}

fn traction(law: &LineLaw, pr: &Probe, v_vein: [f64; 3], reach: f64) -> Option<Traction> {
    let n = pr.normal;
    let v_rel = [
        v_vein[0] - pr.v_obstacle[0],
        v_vein[1] - pr.v_obstacle[1],
        v_vein[2] - pr.v_obstacle[2],
    ];
    let rate = dot(v_rel, n);
    let depth = pr.depth_m;
    if depth <= -reach {
        return None;
    }
    let elastic = law.stiffness_n_per_m2 * depth;
    let fn_ = if depth > 0.0 {
        (elastic + law.damping_ns_per_m2 * rate).max(0.0)
    } else {
        elastic.max(-law.pull_off_n_per_m)
    };
    let vt = [
        v_rel[0] - n[0] * rate,
        v_rel[1] - n[1] * rate,
        v_rel[2] - n[2] * rate,
    ];
    let slip = dot(vt, vt).sqrt();
    let s = (slip * slip + law.slip_velocity_m_s.powi(2)).sqrt();
    let mu = law.friction * fn_.max(0.0) / s;
    let f = [
        -n[0] * fn_ - mu * vt[0],
        -n[1] * fn_ - mu * vt[1],
        -n[2] * fn_ - mu * vt[2],
    ];
    Some(Traction {
        f,
        normal: fn_,
        rate,
        vt,
        slip,
        s,
        power: mu * slip * slip,
    })
}

/// The traction's tangent per length: with f = −n F_n − μF_n v_t/s, F_n = k δ + c δ̇,
/// ∂f/∂x = k g nᵀ + (F_n/ρ)(I − n nᵀ), ∂f/∂v = c g nᵀ − μF_n (P/s − v_t v_tᵀ/s³),
/// g = −n − μ v_t/s, P = I − n nᵀ (the normal's turn on a curved surface in the first).
fn traction_tangent(law: &LineLaw, pr: &Probe, t: &Traction) -> ([[f64; 3]; 3], [[f64; 3]; 3]) {
    let n = pr.normal;
    let (vt, s) = (t.vt, t.s);
    let fpos = t.normal.max(0.0);
    let g = [
        -n[0] - law.friction * vt[0] / s,
        -n[1] - law.friction * vt[1] / s,
        -n[2] - law.friction * vt[2] / s,
    ];
    // the normal force's slope in δ and δ̇ (0 where clipped)
    let penetrating = pr.depth_m > 0.0;
    let (kn, cn) = if t.normal <= 0.0 && penetrating {
        (0.0, 0.0)
    } else if penetrating {
        (law.stiffness_n_per_m2, law.damping_ns_per_m2)
    } else if t.normal > -law.pull_off_n_per_m {
        (law.stiffness_n_per_m2, 0.0)
    } else {
        (0.0, 0.0)
    };
    let turn = t.normal * pr.normal_turn_per_m;
    let mut dfdx = [[0.0; 3]; 3];
    let mut dfdv = [[0.0; 3]; 3];
    for a in 0..3 {
        for b in 0..3 {
            let id = if a == b { 1.0 } else { 0.0 };
            let p = id - n[a] * n[b];
            // δ grows as the vein moves along n: ∂δ/∂x = n
            dfdx[a][b] = kn * g[a] * n[b] + turn * p;
            dfdv[a][b] =
                cn * g[a] * n[b] - law.friction * fpos * (p / s - vt[a] * vt[b] / (s * s * s));
        }
    }
    (dfdx, dfdv)
}

/// The penetration interval of element `segment` against `surface` at the context's
/// configuration: (ξ₀, ξ₁), or None where the chord does not reach the obstacle.
fn interval(surface: &dyn Surface, a: [f64; 3], b: [f64; 3], reach: f64) -> Option<(f64, f64)> {
    let xi = surface.deepest_on(a, b)?;
    let inside = |x: f64| {
        surface
            .probe(lerp(a, b, x))
            .is_some_and(|p| p.depth_m > -reach)
    };
    if !inside(xi) {
        return None;
    }
    let edge = |mut lo: f64, mut hi: f64| {
        // lo inside, hi outside (or the chord's end inside)
        if inside(hi) {
            return hi;
        }
        for _ in 0..BISECTIONS {
            let mid = 0.5 * (lo + hi);
            if inside(mid) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    };
    Some((edge(xi, 0.0), edge(xi, 1.0)))
}

/// The deepest signed penetration [m] of element `segment`'s chord into `surface` at the
/// context's configuration (< 0: the gap), None where the obstacle is out of reach.
pub fn element_depth(ctx: &dyn LoadContext, surface: &dyn Surface, segment: usize) -> Option<f64> {
    let a = ctx.point(VeinPoint { segment, xi: 0.0 }).position;
    let b = ctx.point(VeinPoint { segment, xi: 1.0 }).position;
    let xi = surface.deepest_on(a, b)?;
    surface.probe(lerp(a, b, xi)).map(|p| p.depth_m)
}

/// Adds the line contact of element `segment` with `surface` to the load (its tangent where
/// Newton asks); returns the element's contact where the obstacle pushes (or adheres).
pub fn add_element_contact(
    ctx: &mut dyn LoadContext,
    law: &LineLaw,
    surface: &dyn Surface,
    segment: usize,
    element_length_m: f64,
) -> Option<ElementContact> {
    let pa = ctx.point(VeinPoint { segment, xi: 0.0 });
    let pb = ctx.point(VeinPoint { segment, xi: 1.0 });
    let reach = law.adhesive_reach();
    let (x0, x1) = interval(surface, pa.position, pb.position, reach)?;
    let span = (x1 - x0) * element_length_m;
    if span <= 0.0 {
        return None;
    }
    let mut out = ElementContact::default();
    let mut weight_sum = 0.0;
    let mut best_share = f64::NEG_INFINITY;
    let mut deepest = f64::NEG_INFINITY;
    let tangent = ctx.wants_tangent();
    for (g, w) in GAUSS {
        let xi = x0 + g * (x1 - x0);
        let p = lerp(pa.position, pb.position, xi);
        let Some(pr) = surface.probe(p) else { continue };
        let v = lerp(pa.velocity, pb.velocity, xi);
        let Some(t) = traction(law, &pr, v, reach) else {
            continue;
        };
        let wl = w * span;
        let point = VeinPoint { segment, xi };
        ctx.add_force(point, [t.f[0] * wl, t.f[1] * wl, t.f[2] * wl]);
        if tangent {
            let (mut dx, mut dv) = traction_tangent(law, &pr, &t);
            for r in 0..3 {
                for c in 0..3 {
                    dx[r][c] *= wl;
                    dv[r][c] *= wl;
                }
            }
            ctx.add_tangent(point, &dx, &dv);
        }
        for k in 0..3 {
            out.force[k] += t.f[k] * wl;
        }
        let share = t.normal.abs() * wl;
        out.normal_force_n += t.normal * wl;
        out.friction_power_w += t.power * wl;
        if pr.depth_m > 0.0 {
            out.penalty_energy_j += 0.5 * law.stiffness_n_per_m2 * pr.depth_m * pr.depth_m * wl;
            // what the normal traction's work F_n·δ̇ leaves beyond the stored ½kδ²:
            // (F_n − kδ)·δ̇, c·δ̇² unclipped, −kδ·δ̇ where (kδ + cδ̇)₊ clips F_n to zero on a
            // fast release (the stored energy then goes without work)
            let elastic = law.stiffness_n_per_m2 * pr.depth_m;
            out.damping_power_w += (t.normal - elastic) * t.rate * wl;
        }
        out.slip_m_s = out.slip_m_s.max(t.slip);
        weight_sum += share;
        out.xi += share * xi;
        for k in 0..3 {
            out.point_obstacle[k] += share * pr.point_obstacle[k];
        }
        deepest = deepest.max(pr.depth_m);
        if share > best_share {
            best_share = share;
            out.part = pr.part;
        }
    }
    if weight_sum <= 0.0 {
        return None;
    }
    out.xi /= weight_sum;
    out.depth_m = deepest;
    for k in 0..3 {
        out.point_obstacle[k] /= weight_sum;
    }
    Some(out)
}

/// A rigid circular post (a cylinder along the stroke axis, seen in the stroke plane): centre
/// and reach R = post radius + vein radius, at rest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Post {
    /// Where its axis crosses the plane z = 0 [m].
    pub centre: [f64; 2],
    pub reach_m: f64,
    /// Its axis (unit; e_z: upright, infinite both ways).
    pub axis: [f64; 3],
}

impl Post {
    /// An upright post (axis e_z).
    pub fn upright(centre: [f64; 2], reach_m: f64) -> Post {
        Post {
            centre,
            reach_m,
            axis: [0.0, 0.0, 1.0],
        }
    }
    /// p − c less its part along the axis: from the axis to p, square to it.
    fn off_axis(&self, p: [f64; 3]) -> [f64; 3] {
        let a = self.axis;
        let d = [p[0] - self.centre[0], p[1] - self.centre[1], p[2]];
        let along = d[0] * a[0] + d[1] * a[1] + d[2] * a[2];
        [
            d[0] - along * a[0],
            d[1] - along * a[1],
            d[2] - along * a[2],
        ]
    }
}

impl Surface for Post {
    /// The segment's point nearest the axis: the off-axis part is linear in ξ, so its length²
    /// is a quadratic minimised in closed form.
    fn deepest_on(&self, a: [f64; 3], b: [f64; 3]) -> Option<f64> {
        let (oa, ob) = (self.off_axis(a), self.off_axis(b));
        let d = [ob[0] - oa[0], ob[1] - oa[1], ob[2] - oa[2]];
        let l2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        let xi = (-(oa[0] * d[0] + oa[1] * d[1] + oa[2] * d[2]) / l2.max(f64::MIN_POSITIVE))
            .clamp(0.0, 1.0);
        let c: [f64; 3] = std::array::from_fn(|k| oa[k] + xi * d[k]);
        let dist = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
        (dist < 2.0 * self.reach_m).then_some(xi)
    }
    fn probe(&self, p: [f64; 3]) -> Option<Probe> {
        let o = self.off_axis(p);
        let dist = (o[0] * o[0] + o[1] * o[1] + o[2] * o[2]).sqrt();
        if dist == 0.0 {
            return None;
        }
        let n = [-o[0] / dist, -o[1] / dist, -o[2] / dist];
        Some(Probe {
            depth_m: self.reach_m - dist,
            normal: n,
            v_obstacle: [0.0; 3],
            // the foot on the axis, p − o, out by the reach towards p
            point_obstacle: std::array::from_fn(|k| p[k] - o[k] - n[k] * self.reach_m),
            normal_turn_per_m: 1.0 / dist,
            part: 0,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::formulation::PointKinematics;

    /// A polyline vein of straight elements (positions and velocities of its nodes) that
    /// collects forces and tangents on its nodes with the chord's linear weights.
    struct Chain {
        x: Vec<[f64; 3]>,
        v: Vec<[f64; 3]>,
        f: Vec<[f64; 3]>,
        /// ∂f/∂x per node pair (a, b), summed: only the diagonal blocks are kept.
        k: Vec<[[f64; 3]; 3]>,
    }

    impl LoadContext for Chain {
        fn t(&self) -> f64 {
            0.0
        }
        fn point(&self, p: VeinPoint) -> PointKinematics {
            let (a, b) = (p.segment, p.segment + 1);
            PointKinematics {
                position: lerp(self.x[a], self.x[b], p.xi),
                velocity: lerp(self.v[a], self.v[b], p.xi),
                normal: [0.0, 1.0, 0.0],
            }
        }
        fn add_force(&mut self, p: VeinPoint, f: [f64; 3]) {
            for (n, w) in [(p.segment, 1.0 - p.xi), (p.segment + 1, p.xi)] {
                for (acc, fk) in self.f[n].iter_mut().zip(f) {
                    *acc += w * fk;
                }
            }
        }
        fn wants_tangent(&self) -> bool {
            true
        }
        fn add_tangent(&mut self, p: VeinPoint, dfdx: &[[f64; 3]; 3], _: &[[f64; 3]; 3]) {
            for (n, w) in [(p.segment, 1.0 - p.xi), (p.segment + 1, p.xi)] {
                for (row, drow) in self.k[n].iter_mut().zip(dfdx) {
                    for (x, d) in row.iter_mut().zip(drow) {
                        *x += w * w * d;
                    }
                }
            }
        }
    }

    fn chain(n: usize, half: f64, y: f64) -> Chain {
        let x = (0..=n)
            .map(|i| [-half + 2.0 * half * i as f64 / n as f64, y, 0.0])
            .collect();
        Chain {
            x,
            v: vec![[0.0; 3]; n + 1],
            f: vec![[0.0; 3]; n + 1],
            k: vec![[[0.0; 3]; 3]; n + 1],
        }
    }

    fn law() -> LineLaw {
        LineLaw {
            stiffness_n_per_m2: 1e8,
            damping_ns_per_m2: 0.0,
            friction: 0.0,
            slip_velocity_m_s: 1e-3,
            pull_off_n_per_m: 0.0,
        }
    }

    fn press(c: &mut Chain, post: &Post) -> f64 {
        let n = c.x.len() - 1;
        let len = (c.x[1][0] - c.x[0][0]).abs();
        let mut total = 0.0;
        for e in 0..n {
            if let Some(ec) = add_element_contact(c, &law(), post, e, len) {
                total += ec.force[1];
            }
        }
        total
    }

    /// A straight vein at distance d from a post of reach R: the radial traction k(R − ρ),
    /// ρ = √(d² + s²), has the resultant k ∫(R − ρ)·d/ρ ds = 2kd (R ln((a + R)/d) − a) across
    /// the vein, a = √(R² − d²), on any mesh.
    #[test]
    fn a_straight_vein_across_a_post_takes_the_exact_integral_on_any_mesh() {
        let (r, d) = (150e-6, 140e-6);
        let post = Post::upright([3e-6, 0.0], r);
        let a = (r * r - d * d).sqrt();
        let exact = 2.0 * law().stiffness_n_per_m2 * d * (r * ((a + r) / d).ln() - a);
        for n in [1, 3, 7, 40, 101] {
            let mut c = chain(n, 0.4e-3, d);
            let f = press(&mut c, &post);
            // pushed away from the post (+y), the whole force on the nodes
            let rel = (f - exact) / exact;
            assert!(
                rel.abs() < 1e-4,
                "{n} elements: {f:e} vs {exact:e} ({rel:e})"
            );
            let on_nodes: f64 = c.f.iter().map(|f| f[1]).sum();
            assert!((on_nodes - f).abs() < 1e-12 * f.abs());
        }
    }

    /// The tangent is the derivative of the nodal forces (finite differences of the chain).
    #[test]
    fn the_tangent_is_the_derivative_of_the_forces() {
        let post = Post::upright([1e-5, 0.0], 150e-6);
        let base = chain(6, 0.3e-3, 120e-6);
        let node = 3;
        for dir in 0..2 {
            let mut c = chain(6, 0.3e-3, 120e-6);
            press(&mut c, &post);
            let h = 1e-10;
            let mut fd = [0.0; 3];
            for s in [1.0, -1.0] {
                let mut p = chain(6, 0.3e-3, 120e-6);
                p.x = base.x.clone();
                p.x[node][dir] += s * h;
                press(&mut p, &post);
                for (acc, fk) in fd.iter_mut().zip(p.f[node]) {
                    *acc += s * fk / (2.0 * h);
                }
            }
            // the node's own block: its weight² share of each Gauss point's tangent is what the
            // chain keeps; compare the dominant normal entry
            let an = c.k[node][1][dir];
            let scale = c.k[node][1][1].abs();
            assert!(
                (fd[1] - an).abs() < 0.05 * scale,
                "dir {dir}: fd {:e} vs {an:e}",
                fd[1]
            );
        }
    }

    /// The rigid design: κ·EI/r⁴ = κπE/4 for a solid vein, whatever its radius.
    #[test]
    fn the_rigid_design_is_kappa_pi_e_over_4_for_a_solid_vein() {
        for d in [60e-6, 100e-6, 200e-6f64] {
            let ei = 1.403e9 * std::f64::consts::PI * d.powi(4) / 64.0;
            let k = LineLaw::rigid_stiffness(ei, d / 2.0);
            let expect = RIGID_KAPPA * std::f64::consts::PI * 1.403e9 / 4.0;
            assert!((k / expect - 1.0).abs() < 1e-12, "{k:e}");
        }
    }
}
