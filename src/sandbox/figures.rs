//! Figures of a sandbox run: contact force and M_base against time with the collisions shaded,
//! and each collision's force history beside its half-sine.

use super::compare::Comparison;
use super::run::{RunSummary, Sandbox};
use crate::error::Result;
use crate::report::figures::{panels, Panel, Series, PALETTE};
use crate::report::OutDir;

pub fn run_figure(sb: &Sandbox, summary: &RunSummary, out: &OutDir) -> Result<()> {
    let shaded: Vec<(f64, f64)> = summary
        .collisions
        .iter()
        .map(|c| (c.start * 1e3, c.end * 1e3))
        .collect();
    let mut pf = Panel::new(
        format!(
            "{}: contact force on the wing (bending component)",
            summary.scene
        ),
        "t [ms]",
        "F [mN]",
    );
    pf.shaded = shaded.clone();
    for (k, o) in sb.model.world.obstacles[..sb.model.world.tracked]
        .iter()
        .enumerate()
    {
        let pts = sb
            .data
            .obs
            .samples
            .iter()
            .map(|s| (s.t * 1e3, s.obstacle_force[k] * 1e3))
            .collect();
        pf.series.push(Series::line(
            o.name.clone(),
            pts,
            PALETTE[k % PALETTE.len()],
        ));
    }
    let mut pm = Panel::new("Base reaction moment", "t [ms]", "M_base [mN mm]");
    pm.shaded = shaded.clone();
    pm.series.push(Series::line(
        "M_base",
        sb.data
            .obs
            .samples
            .iter()
            .map(|s| (s.t * 1e3, s.base_moment * 1e6))
            .collect(),
        PALETTE[0],
    ));
    pm.series.push(Series::line(
        "-M_clamp",
        sb.data
            .obs
            .samples
            .iter()
            .map(|s| (s.t * 1e3, -s.clamp_moment * 1e6))
            .collect(),
        PALETTE[1],
    ));
    let mut ph = Panel::new("Hinge angle", "t [ms]", "theta [deg]");
    ph.shaded = shaded;
    ph.series.push(Series::line(
        "theta",
        sb.data
            .obs
            .samples
            .iter()
            .map(|s| (s.t * 1e3, s.hinge_angle.to_degrees()))
            .collect(),
        PALETTE[2],
    ));
    panels(&out.join("contact"), &[pf, pm, ph], 1, (900, 300))
}

/// Up to nine collisions: F(t) of the contact against its half-sine, from the collision's start.
pub fn compare_figure(
    cmp: &[Comparison],
    histories: &[Vec<(f64, f64)>],
    out: &OutDir,
) -> Result<()> {
    let ps: Vec<Panel> = cmp
        .iter()
        .zip(histories)
        .take(9)
        .enumerate()
        .map(|(i, (c, h))| {
            let t0 = c.contact.start;
            let d = c.contact.duration;
            let mut p = Panel::new(
                format!("{} #{} at {:.3} ms", c.contact.obstacle, i + 1, t0 * 1e3),
                "t - start [us]",
                "F on the wing [mN]",
            );
            p.series.push(Series::line(
                "contact",
                h.iter().map(|(t, f)| ((t - t0) * 1e6, f * 1e3)).collect(),
                PALETTE[0],
            ));
            // F(t) = π·impulse/(2d)·sin(πt/d): the same impulse over the same duration
            let amp = std::f64::consts::PI * c.half_sine.impulse / (2.0 * d);
            let hs = (0..=100).map(|k| {
                let t = d * k as f64 / 100.0;
                (t * 1e6, amp * (std::f64::consts::PI * t / d).sin() * 1e3)
            });
            p.series.push(
                Series::line(
                    "half-sine, same impulse and duration",
                    hs.collect(),
                    PALETTE[1],
                )
                .dashed(),
            );
            p
        })
        .collect();
    if ps.is_empty() {
        return Ok(());
    }
    panels(&out.join("compare"), &ps, ps.len().min(3), (480, 320))
}
