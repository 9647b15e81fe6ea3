//! Contact against the idealised pulse (the question paper §5 leaves open): for each collision,
//! the half-sine of the same impulse and duration, at the collision's mean contact position, on
//! the same wing (same case, hinge law and θc) from rest.

use super::run::Collision;
use crate::error::Result;
use crate::fe::{Deflection, HalfSinePulse, WingCase, WingParams};
use crate::study::pulse::{run_half_sine, PulseSpec};
use serde::Serialize;

/// The contact run minus the same flapping without obstacles: what the collision itself adds.
#[derive(Debug, Clone, Serialize)]
pub struct ContactMinusFreeFlight {
    pub angular_impulse: f64,
    pub peak_moment: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// Both sides carry the keys of a collision (`run --json`).
    pub contact: Collision,
    pub half_sine: Collision,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub contact_minus_free_flight: Option<ContactMinusFreeFlight>,
    /// Where the two differ by more than 10 % (or in buckling).
    pub differences: Vec<String>,
}

/// M_base(t) of free flight at the collision's substeps (the histories share the substep grid).
fn free_flight_difference(c: &Collision, free: &[(f64, f64)]) -> Option<ContactMinusFreeFlight> {
    if free.len() < 2 || c.moment_history.is_empty() {
        return None;
    }
    let h = free[1].0 - free[0].0;
    let at = |t: f64| -> Option<f64> {
        let i = ((t - free[0].0) / h).round() as usize;
        free.get(i)
            .filter(|p| (p.0 - t).abs() < 1e-3 * h)
            .map(|p| p.1)
    };
    let mut prev: Option<(f64, f64)> = None;
    let (mut dl, mut peak) = (0.0, 0.0f64);
    for &(t, m) in &c.moment_history {
        let d = m - at(t)?;
        peak = peak.max(d.abs());
        if let Some((t0, d0)) = prev {
            dl += 0.5 * (d0 + d) * (t - t0);
        }
        prev = Some((t, d));
    }
    Some(ContactMinusFreeFlight {
        angular_impulse: dl,
        peak_moment: peak,
    })
}

/// `deflection`: the beam theory of the half-sine runs (the scene's).
/// `body_inertia`: the free body's inertia about the stroke axis (None: fixed body, Δω = 0).
/// `free_flight`: (t, M_base) of the same scene without obstacles, at every FE substep.
pub fn compare(
    wing: &WingParams,
    case: WingCase,
    deflection: Deflection,
    collisions: &[Collision],
    body_inertia: Option<f64>,
    free_flight: &[(f64, f64)],
) -> Result<Vec<Comparison>> {
    collisions
        .iter()
        .filter(|c| c.duration > 0.0 && c.impulse != 0.0)
        .map(|c| {
            let x = if c.mean_x.is_finite() {
                c.mean_x.clamp(0.0, wing.total_length_m())
            } else {
                wing.total_length_m()
            };
            // force(t) = −f_max sin(πt/T): f_max = −π·impulse/(2T) keeps the impulse and its sign
            let pulse = HalfSinePulse {
                f_max_n: -std::f64::consts::PI * c.impulse / (2.0 * c.duration),
                duration_s: c.duration,
                x_m: x,
            };
            let mut spec = PulseSpec::paper(case, c.duration * crate::fe::loads::PAPER_WINGBEAT_HZ);
            spec.steps = 500;
            spec.deflection = deflection;
            let r = run_half_sine(wing, &spec, pulse)?;
            let hs = Collision {
                contact_intervals: 1,
                obstacle: c.obstacle.clone(),
                start: 0.0,
                end: c.duration,
                duration: c.duration,
                impulse: -2.0 * c.duration * pulse.f_max_n / std::f64::consts::PI,
                peak_force: pulse.f_max_n.abs(),
                angular_impulse: r.angular_impulse,
                peak_moment: r.peak_moment,
                peak_stress: r.peak_stress,
                peak_stress_x: r.peak_stress_x,
                peak_von_mises: 0.0,
                max_hinge_angle: r.max_hinge_angle,
                buckled: r.buckled_at_frac.is_some(),
                // the body turns by the clamp's angular impulse: Δω = −∫M_clamp dt / I
                body_delta_omega: body_inertia.map_or(0.0, |i| -r.clamp_angular_impulse / i),
                body_delta_omega_rpy_rad_s: [0.0; 3],
                normal_impulse: c.impulse.abs(),
                mean_x: x,
                energy_balance: f64::NAN,
                force_history: vec![],
                moment_history: vec![],
            };
            let contact = c.clone();
            let mut differences = vec![];
            let mut rel = |name: &str, a: f64, b: f64| {
                let d = (a - b) / b.abs().max(1e-300);
                if d.abs() > 0.10 {
                    differences.push(format!(
                        "{name}: contact {a:.4e} vs half-sine {b:.4e} ({:+.0} %)",
                        d * 100.0
                    ));
                }
            };
            rel("peak_force", contact.peak_force, hs.peak_force);
            rel(
                "angular_impulse",
                contact.angular_impulse,
                hs.angular_impulse,
            );
            rel("peak_moment", contact.peak_moment, hs.peak_moment);
            rel("peak_stress", contact.peak_stress, hs.peak_stress);
            rel(
                "max_hinge_angle",
                contact.max_hinge_angle,
                hs.max_hinge_angle,
            );
            if contact.buckled != hs.buckled {
                differences.push(format!(
                    "buckled: contact {} vs half-sine {}",
                    contact.buckled, hs.buckled
                ));
            }
            Ok(Comparison {
                contact_minus_free_flight: free_flight_difference(c, free_flight),
                contact,
                half_sine: hs,
                differences,
            })
        })
        .collect()
}
