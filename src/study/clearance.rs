//! The clearance study (paper §5, left open there): the base turns at a constant rate and drives
//! the wing into a rigid post at radius r < L in the stroke plane. The wing sticks or slides on
//! it (penalty contact, regularised Coulomb friction, optional adhesive pull-off), bends, and
//! either slides off (cleared) or not within the allowed base rotation. The paper's hypothesis:
//! a buckling costal break clears the post with a smaller base angle and a lower peak stress than
//! the homogeneous wing.
//!
//! Contact is node-to-post: every FE node is a disc of the vein radius; its penetration into the
//! post g = R − |X_j − C| (R = post + vein radius) gives the normal force k·g along the outward
//! normal, and the tangential slip velocity v_t the friction −μ·F_n·v_t/√(v_t² + v_s²). Both enter
//! the Newton residual of each implicit step with their tangents (k·n nᵀ + k·g/|D|·(I − n nᵀ) for
//! the normal force, μF_n·v_s²/(v_t² + v_s²)^{3/2}·t tᵀ for the friction), so sustained contact
//! is smooth and the step does not depend on the contact stiffness for stability. The chord sag
//! between nodes, l²/8R, is below 3 % of the vein radius for the defaults.

use crate::error::{Error, Result};
use crate::fe::corot::{Band5Full, CorotModel, ROOT_ROTATION_LARGE};
use crate::fe::large::{HhtAlpha, LargeIntegrator, LargeLoad};
use crate::fe::newmark::SwitchMode;
use crate::fe::{Deflection, WingCase, WingParams};
use serde::Serialize;

/// The post, the contact law and the base motion.
#[derive(Debug, Clone, PartialEq)]
pub struct ClearanceSpec {
    /// Post centre at radius r = radius_frac·L from the root, on the line ψ = post_angle.
    pub radius_frac: f64,
    pub post_radius_m: f64,
    /// Initial angular gap between the wing's line and the post's centre [rad].
    pub post_angle_rad: f64,
    pub friction: f64,
    pub stiffness_n_per_m: f64,
    /// Normal damping [N s/m] (0: none).
    pub damping_ns_per_m: f64,
    /// Adhesive pull-off force [N] per node (0: none): the contact holds until pulled this hard.
    pub pull_off_n: f64,
    /// Slip velocity of the regularised friction [m/s].
    pub slip_velocity_m_s: f64,
    /// Base rotation rate [rad/s] (the wing starts turning rigidly at this rate).
    pub rate_rad_per_s: f64,
    /// Largest base rotation after first contact before the run is called not cleared [rad].
    pub max_base_angle_rad: f64,
    pub time_step_s: f64,
    pub deflection: Deflection,
    pub hht_alpha: f64,
}

impl Default for ClearanceSpec {
    fn default() -> Self {
        ClearanceSpec {
            radius_frac: 0.9,
            post_radius_m: 100e-6,
            post_angle_rad: 0.05,
            friction: 0.3,
            stiffness_n_per_m: 200.0,
            damping_ns_per_m: 0.0,
            pull_off_n: 0.0,
            slip_velocity_m_s: 1e-2,
            rate_rad_per_s: 2.0 * std::f64::consts::PI * 150.0,
            max_base_angle_rad: 1.2,
            time_step_s: 2e-7,
            deflection: Deflection::Large,
            hht_alpha: 0.0,
        }
    }
}

impl ClearanceSpec {
    pub fn validate(&self, wing: &WingParams) -> Result<()> {
        let pos = |name: &str, v: f64| -> Result<()> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::invalid(
                    "clearance",
                    name,
                    format!("must be positive and finite, got {v}"),
                ))
            }
        };
        let nonneg = |name: &str, v: f64| -> Result<()> {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(Error::invalid(
                    "clearance",
                    name,
                    format!("must be finite and >= 0, got {v}"),
                ))
            }
        };
        if !(self.radius_frac.is_finite() && self.radius_frac > 0.0 && self.radius_frac < 1.0) {
            return Err(Error::invalid(
                "clearance",
                "radius_frac",
                format!(
                    "the post must stand inside the span (0 < r/L < 1), got {}",
                    self.radius_frac
                ),
            ));
        }
        pos("post_radius_m", self.post_radius_m)?;
        pos("post_angle_deg", self.post_angle_rad)?;
        pos("stiffness_n_per_m", self.stiffness_n_per_m)?;
        pos("slip_velocity_m_s", self.slip_velocity_m_s)?;
        pos("rate_rad_per_s", self.rate_rad_per_s)?;
        pos("max_base_angle_deg", self.max_base_angle_rad)?;
        pos("time_step_s", self.time_step_s)?;
        nonneg("friction", self.friction)?;
        nonneg("damping_ns_per_m", self.damping_ns_per_m)?;
        nonneg("pull_off_n", self.pull_off_n)?;
        if self.friction > 10.0 {
            return Err(Error::invalid(
                "clearance",
                "friction",
                format!(
                    "{} is beyond any measured insect-plant friction (at most 10)",
                    self.friction
                ),
            ));
        }
        let r_vein = 0.5 * wing.min_diameter_m();
        let gap = self.radius_frac * wing.total_length_m() * self.post_angle_rad.sin();
        if gap <= self.post_radius_m + r_vein {
            return Err(Error::invalid(
                "clearance",
                "post_angle_deg",
                format!("the post overlaps the wing at the start: its centre is {gap:.3e} m from the wing's line, less than post + vein radius {:.3e} m", self.post_radius_m + r_vein),
            ));
        }
        let steps = (self.post_angle_rad + self.max_base_angle_rad)
            / self.rate_rad_per_s
            / self.time_step_s;
        if steps > 5e6 {
            return Err(Error::invalid(
                "clearance",
                "time_step_s",
                format!(
                    "the run would take {steps:.2e} steps (limit 5e6): raise the step or the rate"
                ),
            ));
        }
        Ok(())
    }
}

/// One case's outcome (SI).
#[derive(Debug, Clone, Serialize)]
pub struct ClearanceCase {
    pub case: WingCase,
    pub deflection: Deflection,
    pub theta_c_deg: f64,
    pub cleared: bool,
    /// Base rotation from first contact to release (to the limit when not cleared) [deg].
    pub clear_base_angle_deg: f64,
    pub contact_duration: f64,
    pub peak_stress: f64,
    pub peak_stress_x: f64,
    /// max |M_base| over the contact.
    pub peak_moment: f64,
    /// ∫ M_base dt over the contact.
    pub angular_impulse: f64,
    /// ∫ M_clamp dt over the contact: the body's angular-momentum change (Δω = this / I_body).
    pub clamp_angular_impulse: f64,
    pub max_hinge_angle: f64,
    pub buckled: bool,
    /// Work the base does on the wing while in contact [J].
    pub base_work: f64,
    /// Largest normal force on the post [N] and the contact's position along the span then [m].
    pub peak_contact_force: f64,
    /// Fraction of the contact time the contact nodes slid (|v_t| > 10 v_s) rather than stuck.
    pub sliding_fraction: f64,
    pub newton_iterations_per_step: f64,
    pub energy_error: f64,
}

/// The node-to-post contact as a load of the implicit step; it records what it did.
struct PostContact {
    centre: (f64, f64),
    reach: f64,
    k: f64,
    c: f64,
    mu: f64,
    v_s: f64,
    pull_off: f64,
    /// Per node: in contact (adhesion keeps a contact until pulled off).
    touching: Vec<bool>,
    // of the last evaluation
    normal_force: f64,
    any: bool,
    sliding: bool,
}

impl LargeLoad for PostContact {
    fn add(
        &mut self,
        _t: f64,
        m: &CorotModel,
        q: &[f64],
        v: &[f64],
        f: &mut [f64],
        mut jac: Option<(&mut Band5Full, f64, f64)>,
    ) {
        self.normal_force = 0.0;
        self.any = false;
        self.sliding = false;
        for (j, uw) in m.node_uw.iter().enumerate().skip(1) {
            let (x, y) = m.node_position(j, q);
            let (dx, dy) = (x - self.centre.0, y - self.centre.1);
            let dist = (dx * dx + dy * dy).sqrt();
            let g = self.reach - dist;
            // in contact when penetrating; with adhesion, until the pull-off force is exceeded
            let adhesive = self.pull_off > 0.0 && self.touching[j] && g > -self.pull_off / self.k;
            if !(g > 0.0 || adhesive) || dist == 0.0 {
                self.touching[j] = false;
                continue;
            }
            let n = (dx / dist, dy / dist);
            let t = (-n.1, n.0);
            let (vx, vy) = (v[uw[0]], v[uw[1]]);
            let gdot = -(vx * n.0 + vy * n.1);
            let fn_ =
                (self.k * g + self.c * gdot.max(0.0) * (g > 0.0) as u8 as f64).max(-self.pull_off);
            let vt = vx * t.0 + vy * t.1;
            let root = (vt * vt + self.v_s * self.v_s).sqrt();
            let fric = -self.mu * fn_.max(0.0) * vt / root;
            f[uw[0]] += fn_ * n.0 + fric * t.0;
            f[uw[1]] += fn_ * n.1 + fric * t.1;
            self.normal_force += fn_.max(0.0);
            self.any = true;
            self.sliding |= vt.abs() > 10.0 * self.v_s;
            if let Some((jm, cq, cv)) = jac.as_mut() {
                // −∂F/∂X = k n nᵀ − (k g/|D|)(I − n nᵀ); −∂F/∂v = c n nᵀ + μF_n v_s²/root³ t tᵀ
                let a = self.k * g / dist;
                let kn = self.k;
                let cn = if g > 0.0 && gdot > 0.0 { self.c } else { 0.0 };
                let kt = self.mu * fn_.max(0.0) * self.v_s * self.v_s / (root * root * root);
                let nn = [n.0 * n.0, n.0 * n.1, n.1 * n.1];
                let tt = [t.0 * t.0, t.0 * t.1, t.1 * t.1];
                let blk = |p: usize| {
                    let id = if p == 1 { 0.0 } else { 1.0 };
                    *cq * (kn * nn[p] - a * (id - nn[p])) + *cv * (cn * nn[p] + kt * tt[p])
                };
                jm.add_sym(uw[0], uw[0], blk(0));
                jm.add_sym(uw[1], uw[0], blk(1));
                jm.add_sym(uw[1], uw[1], blk(2));
            }
            self.touching[j] = true;
        }
    }
}

/// Runs one case (`theta_c` overrides the wing's for `buckle`).
pub fn run_case(
    wing: &WingParams,
    case: WingCase,
    theta_c_rad: Option<f64>,
    spec: &ClearanceSpec,
) -> Result<ClearanceCase> {
    spec.validate(wing)?;
    if spec.deflection == Deflection::Small {
        return Err(Error::invalid(
            "clearance",
            "deflection",
            "the small-deflection wing cannot slide off a post (its points move only across the span): the clearance study needs --deflection large",
        ));
    }
    if wing.hinge.snap_fraction > 0.0 {
        return Err(Error::invalid(
            "clearance",
            "hinge.snap_fraction",
            "the snap scales the wing's motion relative to its root's rigid rotation, and the post holds the wing behind that rotation (its motion relative to the root has negative energy to give): run the clearance study with the dashpot only",
        ));
    }
    let mut w = wing.clone();
    if let Some(tc) = theta_c_rad {
        w.hinge.theta_c_rad = tc;
    }
    let model = CorotModel::new(&w, case)?;
    let l = w.total_length_m();
    let r_vein = 0.5 * w.min_diameter_m();
    let integ = LargeIntegrator::new(
        model,
        spec.time_step_s,
        HhtAlpha {
            alpha: spec.hht_alpha,
        },
        SwitchMode::EndOfStep,
    )?
    .with_energy_tracking(true);
    let m = integ.model();
    let r = spec.radius_frac * l;
    let phi = spec.post_angle_rad;
    let mut contact = PostContact {
        centre: (r * phi.cos(), r * phi.sin()),
        reach: spec.post_radius_m + r_vein,
        k: spec.stiffness_n_per_m,
        c: spec.damping_ns_per_m,
        mu: spec.friction,
        v_s: spec.slip_velocity_m_s,
        pull_off: spec.pull_off_n,
        touching: vec![false; m.nodes_x.len()],
        normal_force: 0.0,
        any: false,
        sliding: false,
    };
    let omega = spec.rate_rad_per_s;
    let root = move |t: f64| [omega * t, omega, 0.0];
    let mut st = integ.rest_state(&root, &mut contact)?;
    let mut first: Option<(f64, f64)> = None; // (t, ψ)
    let mut released: Option<(f64, f64)> = None;
    let (mut peak_stress, mut peak_moment, mut impulse, mut clamp_impulse) =
        ((0.0, 0.0), 0.0f64, 0.0, 0.0);
    let (mut max_theta, mut buckled, mut peak_force, mut base_work0) = (0.0f64, false, 0.0f64, 0.0);
    let (mut slide_steps, mut contact_steps) = (0usize, 0usize);
    let mut prev = (
        st.t,
        m.base_moment(&st.q, &st.frames),
        integ.clamp_moment(&st),
    );
    let max_steps =
        ((phi + spec.max_base_angle_rad) / omega / spec.time_step_s).ceil() as usize + 10;
    for _ in 0..max_steps {
        integ.step(&mut st, &root, &mut contact)?;
        let psi = st.q[ROOT_ROTATION_LARGE];
        let mb = m.base_moment(&st.q, &st.frames);
        let mc = integ.clamp_moment(&st);
        if contact.any && first.is_none() {
            first = Some((st.t - spec.time_step_s, psi - omega * spec.time_step_s));
            base_work0 = st.energy.work_of_root;
        }
        if let (Some((_, psi_first)), None) = (first, released) {
            impulse += 0.5 * (prev.1 + mb) * (st.t - prev.0);
            clamp_impulse += 0.5 * (prev.2 + mc) * (st.t - prev.0);
            peak_moment = peak_moment.max(mb.abs());
            let ps = m.peak_stress(&st.q, &st.frames);
            if ps.0 > peak_stress.0 {
                peak_stress = ps;
            }
            max_theta = max_theta.max(m.hinge_angle(&st.q).abs());
            buckled |= st.hinge.is_buckled();
            peak_force = peak_force.max(contact.normal_force);
            if contact.any {
                contact_steps += 1;
                slide_steps += contact.sliding as usize;
            } else {
                // free of the post: cleared once the tip has passed it
                let [tu, tw, _] = m.tip_dofs();
                let (xt, yt) = (l + st.q[tu], st.q[tw]);
                let tip_angle = yt.atan2(xt);
                if tip_angle > phi {
                    released = Some((st.t, psi));
                    break;
                }
            }
            if psi - psi_first > spec.max_base_angle_rad {
                break;
            }
        }
        prev = (st.t, mb, mc);
    }
    let (t0, psi0) = first.ok_or_else(|| {
        Error::Other("the wing never reached the post (check post_angle and max_base_angle)".into())
    })?;
    let (t1, psi1) = released.unwrap_or((st.t, st.q[ROOT_ROTATION_LARGE]));
    Ok(ClearanceCase {
        case,
        deflection: spec.deflection,
        theta_c_deg: w.hinge.theta_c_rad.to_degrees(),
        cleared: released.is_some(),
        clear_base_angle_deg: (psi1 - psi0).to_degrees(),
        contact_duration: t1 - t0,
        peak_stress: peak_stress.0,
        peak_stress_x: peak_stress.1,
        peak_moment,
        angular_impulse: impulse,
        clamp_angular_impulse: clamp_impulse,
        max_hinge_angle: max_theta,
        buckled,
        base_work: st.energy.work_of_root - base_work0,
        peak_contact_force: peak_force,
        sliding_fraction: slide_steps as f64 / contact_steps.max(1) as f64,
        newton_iterations_per_step: st.newton_iterations as f64 / st.steps.max(1) as f64,
        energy_error: integ.energy_residual(&st) / st.energy.work_of_root.abs().max(1e-300),
    })
}

/// The study: homog and cb once, buckle over the θc list.
#[derive(Debug, Clone, Serialize)]
pub struct ClearanceStudy {
    pub radius_frac: f64,
    pub friction: f64,
    pub rate_rad_per_s: f64,
    pub cases: Vec<ClearanceCase>,
}

pub fn run_clearance(
    wing: &WingParams,
    spec: &ClearanceSpec,
    theta_c_deg: &[f64],
) -> Result<ClearanceStudy> {
    use rayon::prelude::*;
    for tc in theta_c_deg {
        if !(tc.is_finite() && *tc > 0.0 && *tc < 180.0) {
            return Err(Error::invalid(
                "clearance",
                "theta_c_deg",
                format!("each angle must lie in (0, 180) deg, got {tc}"),
            ));
        }
    }
    let mut jobs: Vec<(WingCase, Option<f64>)> =
        vec![(WingCase::Homog, None), (WingCase::Cb, None)];
    jobs.extend(
        theta_c_deg
            .iter()
            .map(|tc| (WingCase::Buckle, Some(tc.to_radians()))),
    );
    let cases = jobs
        .par_iter()
        .map(|(c, tc)| run_case(wing, *c, *tc, spec))
        .collect::<Result<Vec<_>>>()?;
    Ok(ClearanceStudy {
        radius_frac: spec.radius_frac,
        friction: spec.friction,
        rate_rad_per_s: spec.rate_rad_per_s,
        cases,
    })
}

impl ClearanceStudy {
    pub fn table(&self) -> String {
        let mut s = format!(
            "Clearance: post at r = {:.2} L, friction {}, base rate {:.1} rad/s\n{:<8}{:>9}{:>9}{:>12}{:>11}{:>13}{:>11}{:>15}{:>16}{:>10}{:>9}\n",
            self.radius_frac, self.friction, self.rate_rad_per_s,
            "case", "θc [°]", "cleared", "angle [°]", "t [µs]", "σ_pk [MPa]", "x_σ [mm]", "M_pk [mN·mm]", "ΔL [mm mN µs]", "θmax [°]", "slid"
        );
        for c in &self.cases {
            s += &format!(
                "{:<8}{:>9}{:>9}{:>12.2}{:>11.1}{:>13.3}{:>11.3}{:>15.4}{:>16.3}{:>10.2}{:>9.2}\n",
                c.case.name(),
                if c.case == WingCase::Buckle {
                    format!("{:.2}", c.theta_c_deg)
                } else {
                    "-".into()
                },
                if c.cleared { "yes" } else { "no" },
                c.clear_base_angle_deg,
                c.contact_duration * 1e6,
                c.peak_stress * 1e-6,
                c.peak_stress_x * 1e3,
                c.peak_moment * 1e6,
                c.angular_impulse * 1e12,
                c.max_hinge_angle.to_degrees(),
                c.sliding_fraction,
            );
        }
        s
    }
}
