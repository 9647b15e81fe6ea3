//! The clearance study (paper §5, left open there): the base turns at a constant rate and drives
//! the wing into a rigid post at radius r < L in the stroke plane. The wing sticks or slides on
//! it (penalty contact, regularised Coulomb friction, optional adhesive pull-off), bends, and
//! either slides off (cleared) or not within the allowed base rotation. The paper's hypothesis:
//! a buckling costal break clears the post with a smaller base angle and a lower peak stress than
//! the homogeneous wing.
//!
//! Contact is the line law of `crate::fe::line_contact` on every element against the post's
//! circle of reach R = post + vein radius (docs §2.10): a force per unit length over each
//! element's penetration interval, the rigid design by default, regularised Coulomb friction
//! and an optional adhesive tension per length, all in the Newton residual of each implicit
//! step with their tangents.

use crate::error::{Error, Result};
use crate::fe::formulation::{self, Formulation, Load, LoadContext};
use crate::fe::line_contact::{add_element_contact, element_depth, LineLaw, Post};
use crate::fe::{
    Deflection, FormulationSpec, RootPose, StepReport, WingCase, WingData, WingParams,
};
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
    /// Line contact stiffness k_l [N/m²] (None: the rigid design from the vein's EI and
    /// radius, `LineLaw::rigid_stiffness_of`).
    pub stiffness_n_per_m2: Option<f64>,
    /// Normal damping per unit length [N s/m²] (0: none).
    pub damping_ns_per_m2: f64,
    /// Adhesive tension per unit length [N/m] the contact carries before it lets go (0: none).
    pub pull_off_n_per_m: f64,
    /// Slip velocity of the regularised friction [m/s].
    pub slip_velocity_m_s: f64,
    /// Base rotation rate [rad/s] (the wing starts turning rigidly at this rate).
    pub rate_rad_per_s: f64,
    /// Largest base rotation after first contact before the run is called not cleared [rad].
    pub max_base_angle_rad: f64,
    pub time_step_s: f64,
    pub deflection: Deflection,
    pub hht_alpha: f64,
    /// The root's pitch α about the span, held [rad] (docs §5.13): the fold axis turns with it,
    /// out of the plane the strike bends the vein in. Needs the spatial wing when non-zero.
    pub pitch_rad: f64,
    /// The post's tilt [rad]: its axis leans from the stroke axis towards the oncoming wing,
    /// a = cos T·e_z − sin T·e_t (e_t the stroke direction at the post), so its normal leaves
    /// the stroke plane. Needs the spatial wing when non-zero.
    pub post_tilt_rad: f64,
}

impl Default for ClearanceSpec {
    fn default() -> Self {
        ClearanceSpec {
            radius_frac: 0.9,
            post_radius_m: 100e-6,
            post_angle_rad: 0.05,
            friction: 0.3,
            stiffness_n_per_m2: None,
            damping_ns_per_m2: 0.0,
            pull_off_n_per_m: 0.0,
            slip_velocity_m_s: 1e-2,
            rate_rad_per_s: 2.0 * std::f64::consts::PI * 150.0,
            max_base_angle_rad: 1.2,
            time_step_s: 2e-7,
            deflection: Deflection::LARGE_ROTATION,
            hht_alpha: 0.0,
            pitch_rad: 0.0,
            post_tilt_rad: 0.0,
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
        if let Some(k) = self.stiffness_n_per_m2 {
            pos("stiffness_n_per_m2", k)?;
        }
        pos("slip_velocity_m_s", self.slip_velocity_m_s)?;
        pos("rate_rad_per_s", self.rate_rad_per_s)?;
        pos("max_base_angle_deg", self.max_base_angle_rad)?;
        pos("time_step_s", self.time_step_s)?;
        check_pitch_deg(self.pitch_rad.to_degrees(), self.deflection)?;
        nonneg("friction", self.friction)?;
        nonneg("damping_ns_per_m2", self.damping_ns_per_m2)?;
        nonneg("pull_off_n_per_m", self.pull_off_n_per_m)?;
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
        check_post_tilt_deg(self.post_tilt_rad.to_degrees(), self.deflection)?;
        let r_vein = 0.5 * wing.min_diameter_m();
        let gap = self.radius_frac * wing.total_length_m() * self.post_angle_rad.sin();
        // a tilted post cuts the stroke plane in an ellipse, R/cos T along the stroke
        let reach = (self.post_radius_m + r_vein) / self.post_tilt_rad.cos();
        if gap <= reach {
            return Err(Error::invalid(
                "clearance",
                "post_angle_deg",
                format!("the post overlaps the wing at the start: its centre is {gap:.3e} m from the wing's line, less than (post + vein radius)/cos(post tilt) = {reach:.3e} m"),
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

    /// The contact law on wing `w` (k_l from its thinnest section where not given).
    pub fn law(&self, w: &WingParams) -> LineLaw {
        LineLaw {
            stiffness_n_per_m2: self
                .stiffness_n_per_m2
                .unwrap_or_else(|| LineLaw::rigid_stiffness_of(w)),
            damping_ns_per_m2: self.damping_ns_per_m2,
            friction: self.friction,
            slip_velocity_m_s: self.slip_velocity_m_s,
            pull_off_n_per_m: self.pull_off_n_per_m,
        }
    }
}

/// One case's outcome (SI).
#[derive(Debug, Clone, Serialize)]
pub struct ClearanceCase {
    pub case: WingCase,
    pub deflection: Deflection,
    pub theta_c_deg: f64,
    /// The root's pitch about the span [deg].
    pub pitch_deg: f64,
    /// The post's tilt towards the oncoming wing [deg].
    pub post_tilt_deg: f64,
    pub cleared: bool,
    /// Base rotation from first contact to release (to the limit when not cleared) [deg].
    pub clear_base_angle_deg: f64,
    /// Time of the first contact [s] (its onset located, docs §2.12).
    pub first_contact_s: f64,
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
    /// Largest normal force on the post [N].
    pub peak_contact_force: f64,
    /// Deepest penetration of the vein into the post [m] (the rigid design keeps it under 1 %
    /// of the vein radius).
    pub max_penetration_m: f64,
    /// Fraction of the contact time the contact slid (|v_t| > 10 v_s) rather than stuck.
    pub sliding_fraction: f64,
    pub newton_iterations_per_step: f64,
    pub energy_error: f64,
}

/// The post as a load: the line contact law on every element (the elements far from the
/// post cost one distance test each).
struct PostContact {
    post: Post,
    law: LineLaw,
    element_length_m: Vec<f64>,
    // of the last evaluation
    normal_force: f64,
    depth_m: f64,
    any: bool,
    sliding: bool,
}

impl Load for PostContact {
    fn add(&mut self, ctx: &mut dyn LoadContext) {
        self.normal_force = 0.0;
        self.depth_m = 0.0;
        self.any = false;
        self.sliding = false;
        for (e, &len) in self.element_length_m.iter().enumerate() {
            if let Some(c) = add_element_contact(ctx, &self.law, &self.post, e, len) {
                self.normal_force += c.normal_force_n.max(0.0);
                self.depth_m = self.depth_m.max(c.depth_m);
                self.any = true;
                self.sliding |= c.slip_m_s > 10.0 * self.law.slip_velocity_m_s;
            }
        }
    }
    fn contact_depths(&mut self, ctx: &mut dyn LoadContext, out: &mut Vec<f64>) {
        let deepest = (0..self.element_length_m.len())
            .filter_map(|e| element_depth(ctx, &self.post, e))
            .fold(f64::NEG_INFINITY, f64::max);
        out.push(deepest);
    }
}

/// What a clearance run has seen so far.
#[derive(Default)]
struct Watch {
    /// (t, ψ) of the first contact and of the release.
    first: Option<(f64, f64)>,
    released: Option<(f64, f64)>,
    peak_stress: (f64, f64),
    peak_moment: f64,
    impulse: f64,
    clamp_impulse: f64,
    max_theta: f64,
    buckled: bool,
    peak_force: f64,
    max_depth: f64,
    base_work0: f64,
    slide_steps: usize,
    contact_steps: usize,
    /// (t, M_base, M_clamp) of the last step.
    prev: (f64, f64, f64),
}

impl Watch {
    /// After a step ending at ψ; returns whether the run is over.
    /// After a step ending at ψ; returns whether the run is over. The first contact is the
    /// step's located onset, or (where none was located) the start of the step that first
    /// touched.
    fn after_step(
        &mut self,
        f: &dyn Formulation,
        d: &WingData,
        (contact, step): (&PostContact, &StepReport),
        spec: &ClearanceSpec,
        psi: f64,
    ) -> bool {
        let t = f.t(d);
        let (mb, mc) = (f.base_moment(d), f.clamp_moment(d));
        let omega = spec.rate_rad_per_s;
        if contact.any && self.first.is_none() {
            let t0 = step
                .contact_onsets
                .first()
                .map_or(t - spec.time_step_s, |o| o.t);
            self.first = Some((t0, omega * t0));
            self.base_work0 = f.energies(d).work_of_root;
        }
        let mut done = false;
        if let (Some((_, psi_first)), None) = (self.first, self.released) {
            self.impulse += 0.5 * (self.prev.1 + mb) * (t - self.prev.0);
            self.clamp_impulse += 0.5 * (self.prev.2 + mc) * (t - self.prev.0);
            self.peak_moment = self.peak_moment.max(mb.abs());
            let ps = f.peak_stress(d);
            if ps.0 > self.peak_stress.0 {
                self.peak_stress = ps;
            }
            self.max_theta = self.max_theta.max(f.hinge_angle(d).abs());
            self.buckled |= f.hinge_state(d).is_buckled();
            self.peak_force = self.peak_force.max(contact.normal_force);
            self.max_depth = self.max_depth.max(contact.depth_m);
            if contact.any {
                self.contact_steps += 1;
                self.slide_steps += contact.sliding as usize;
            } else {
                // free of the post: cleared once the tip has passed it
                let tip = f.tip_displacement(d, &RootPose::REST);
                let (xt, yt) = (f.mesh().length_m + tip[0], tip[1]);
                if yt.atan2(xt) > spec.post_angle_rad {
                    self.released = Some((t, psi));
                    return true;
                }
            }
            done = psi - psi_first > spec.max_base_angle_rad;
        }
        self.prev = (t, mb, mc);
        done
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
    let f = formulation::build(
        spec.deflection,
        &w,
        &FormulationSpec {
            hht_alpha: spec.hht_alpha,
            ..FormulationSpec::new(&w, case, spec.time_step_s)
        },
    )?;
    if f.info().transverse_only {
        return Err(Error::invalid(
            "clearance",
            "deflection",
            format!("the {} wing cannot slide off a post (its points move only across the span): the clearance study needs a large-deflection wing", spec.deflection.name()),
        ));
    }
    let l = w.total_length_m();
    let r = spec.radius_frac * l;
    let phi = spec.post_angle_rad;
    let mut contact = PostContact {
        post: Post {
            axis: [
                spec.post_tilt_rad.sin() * phi.sin(),
                -spec.post_tilt_rad.sin() * phi.cos(),
                spec.post_tilt_rad.cos(),
            ],
            ..Post::upright(
                [r * phi.cos(), r * phi.sin()],
                spec.post_radius_m + 0.5 * w.min_diameter_m(),
            )
        },
        law: spec.law(&w),
        element_length_m: f.mesh().element_length.clone(),
        normal_force: 0.0,
        depth_m: 0.0,
        any: false,
        sliding: false,
    };
    let (omega, pitch) = (spec.rate_rad_per_s, spec.pitch_rad);
    let root = move |t: f64| RootPose {
        pitch: [pitch, 0.0, 0.0],
        ..RootPose::planar(omega * t, omega, 0.0)
    };
    let mut d = f.rest_state(root(0.0), &mut contact)?;
    let mut watch = Watch {
        prev: (f.t(&d), f.base_moment(&d), f.clamp_moment(&d)),
        ..Default::default()
    };
    let max_steps =
        ((phi + spec.max_base_angle_rad) / omega / spec.time_step_s).ceil() as usize + 10;
    for _ in 0..max_steps {
        let step = f.step(&mut d, &root, &mut contact)?;
        if watch.after_step(f.as_ref(), &d, (&contact, &step), spec, omega * f.t(&d)) {
            break;
        }
    }
    let (t0, psi0) = watch.first.ok_or_else(|| {
        Error::invalid(
            "clearance",
            "post_angle_deg",
            "the wing never reached the post: lower post_angle_deg or raise max_base_angle_deg",
        )
    })?;
    let (t1, psi1) = watch.released.unwrap_or((f.t(&d), omega * f.t(&d)));
    let e = f.energies(&d);
    Ok(ClearanceCase {
        case,
        deflection: spec.deflection,
        theta_c_deg: w.hinge.theta_c_rad.to_degrees(),
        pitch_deg: spec.pitch_rad.to_degrees(),
        post_tilt_deg: spec.post_tilt_rad.to_degrees(),
        cleared: watch.released.is_some(),
        clear_base_angle_deg: (psi1 - psi0).to_degrees(),
        first_contact_s: t0,
        contact_duration: t1 - t0,
        peak_stress: watch.peak_stress.0,
        peak_stress_x: watch.peak_stress.1,
        peak_moment: watch.peak_moment,
        angular_impulse: watch.impulse,
        clamp_angular_impulse: watch.clamp_impulse,
        max_hinge_angle: watch.max_theta,
        buckled: watch.buckled,
        base_work: e.work_of_root - watch.base_work0,
        peak_contact_force: watch.peak_force,
        max_penetration_m: watch.max_depth,
        sliding_fraction: watch.slide_steps as f64 / watch.contact_steps.max(1) as f64,
        newton_iterations_per_step: f.newton_iterations_per_step(&d),
        energy_error: e.residual() / e.work_of_root.abs().max(1e-300),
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

/// Largest |pitch| of the clearance study [deg]: at 90° the fold axis lies along the stroke's
/// motion and the in-plane strike cannot fold the hinge at all.
pub const MAX_PITCH_DEG: f64 = 80.0;
/// Most pitches of one study.
pub const MAX_PITCHES: usize = 64;

/// A pitch of the study: within ±[`MAX_PITCH_DEG`], non-zero only on the spatial wing.
/// The largest post tilt [deg].
pub const MAX_POST_TILT_DEG: f64 = 60.0;

/// A post tilt within ±[`MAX_POST_TILT_DEG`], non-zero only on the spatial wing.
pub fn check_post_tilt_deg(tilt_deg: f64, deflection: Deflection) -> Result<()> {
    check_spatial_angle(
        ("post_tilt_deg", "must lie"),
        tilt_deg,
        MAX_POST_TILT_DEG,
        deflection,
        "a tilted post pushes the vein out of the stroke plane",
    )
}

pub fn check_pitch_deg(pitch_deg: f64, deflection: Deflection) -> Result<()> {
    check_spatial_angle(
        ("pitch_deg", "each pitch must lie"),
        pitch_deg,
        MAX_PITCH_DEG,
        deflection,
        "a pitched root turns the fold axis out of the stroke plane",
    )
}

/// An angle `(field, what)` within ±`max_deg`, non-zero only on the spatial wing (`why` the
/// planar wing cannot follow it).
fn check_spatial_angle(
    (field, what): (&str, &str),
    deg: f64,
    max_deg: f64,
    deflection: Deflection,
    why: &str,
) -> Result<()> {
    if !(deg.is_finite() && deg.abs() <= max_deg) {
        return Err(Error::invalid(
            "clearance",
            field,
            format!("{what} within ±{max_deg} deg, got {deg}"),
        ));
    }
    if deg != 0.0 && deflection != Deflection::Spatial {
        return Err(Error::invalid(
            "clearance",
            field,
            format!(
                "{why}, which the planar {} wing cannot follow: give deflection spatial",
                deflection.name()
            ),
        ));
    }
    Ok(())
}

/// The study's critical angles: each in (0, 180) deg.
pub fn check_theta_c(theta_c_deg: &[f64]) -> Result<()> {
    for tc in theta_c_deg {
        if !(tc.is_finite() && *tc > 0.0 && *tc < 180.0) {
            return Err(Error::invalid(
                "clearance",
                "theta_c_deg",
                format!("each angle must lie in (0, 180) deg, got {tc}"),
            ));
        }
    }
    Ok(())
}

/// The study: homog and cb once, buckle over the θc list.
pub fn run_clearance(
    wing: &WingParams,
    spec: &ClearanceSpec,
    theta_c_deg: &[f64],
) -> Result<ClearanceStudy> {
    check_theta_c(theta_c_deg)?;
    let mut jobs: Vec<(WingCase, Option<f64>)> =
        vec![(WingCase::Homog, None), (WingCase::Cb, None)];
    jobs.extend(
        theta_c_deg
            .iter()
            .map(|tc| (WingCase::Buckle, Some(tc.to_radians()))),
    );
    run_jobs(wing, spec, &jobs)
}

/// One case only: `case` (buckle: over the θc list).
pub fn run_cases(
    wing: &WingParams,
    spec: &ClearanceSpec,
    case: WingCase,
    theta_c_deg: &[f64],
) -> Result<ClearanceStudy> {
    check_theta_c(theta_c_deg)?;
    let jobs: Vec<(WingCase, Option<f64>)> = match case {
        WingCase::Buckle => theta_c_deg
            .iter()
            .map(|tc| (case, Some(tc.to_radians())))
            .collect(),
        _ => vec![(case, None)],
    };
    run_jobs(wing, spec, &jobs)
}

fn run_jobs(
    wing: &WingParams,
    spec: &ClearanceSpec,
    jobs: &[(WingCase, Option<f64>)],
) -> Result<ClearanceStudy> {
    use rayon::prelude::*;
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
    /// The cases as a text table (pitch and post-tilt columns when any case has them).
    pub fn table(&self) -> String {
        let pitched = self.cases.iter().any(|c| c.pitch_deg != 0.0);
        let tilted = self.cases.iter().any(|c| c.post_tilt_deg != 0.0);
        let col = |on: bool, v: String| {
            if on {
                format!("{v:>9}")
            } else {
                String::new()
            }
        };
        let pitch_col = |v: String| col(pitched, v);
        let tilt_col = |v: String| col(tilted, v);
        let mut s = format!(
            "Clearance: post at r = {:.2} L, friction {}, base rate {:.1} rad/s\n{:<8}{:>9}{}{}{:>9}{:>12}{:>11}{:>13}{:>11}{:>15}{:>16}{:>10}{:>9}\n",
            self.radius_frac, self.friction, self.rate_rad_per_s,
            "case", "θc [°]", pitch_col("α [°]".into()), tilt_col("tilt [°]".into()), "cleared", "angle [°]", "t [µs]", "σ_pk [MPa]", "x_σ [mm]", "M_pk [mN·mm]", "ΔL [mm mN µs]", "θmax [°]", "slid"
        );
        for c in &self.cases {
            s += &format!(
                "{:<8}{:>9}{}{}{:>9}{:>12.2}{:>11.1}{:>13.3}{:>11.3}{:>15.4}{:>16.3}{:>10.2}{:>9.2}\n",
                c.case.name(),
                if c.case == WingCase::Buckle {
                    format!("{:.2}", c.theta_c_deg)
                } else {
                    "-".into()
                },
                pitch_col(format!("{:.1}", c.pitch_deg)),
                tilt_col(format!("{:.1}", c.post_tilt_deg)),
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

    /// The cases of several studies of one set-up (one per pitch) in one.
    pub fn joined(parts: Vec<ClearanceStudy>) -> Option<ClearanceStudy> {
        let mut it = parts.into_iter();
        let mut first = it.next()?;
        for p in it {
            first.cases.extend(p.cases);
        }
        Some(first)
    }
}
