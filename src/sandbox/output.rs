//! Tables and CSV of a sandbox run.

use super::compare::Comparison;
use super::run::{Collision, RunSummary, Sandbox};
use crate::error::Result;
use crate::report::{OutDir, Table};

/// `timeseries.csv` (one row per recorded step, per-obstacle force/x/position columns; from
/// the kept samples unless the run streamed it), `collisions.csv`, `summary.json`.
pub fn write_run(sb: &Sandbox, summary: &RunSummary, out: &OutDir) -> Result<()> {
    // a streamed run wrote its time series as it went
    if !sb.timeseries_streamed() {
        let header = sb.timeseries_header();
        let rows = sb.data.obs.samples.iter().map(|s| {
            let mut r = vec![];
            s.row_into(&mut r);
            r
        });
        let h: Vec<&str> = header.iter().map(|s| s.as_str()).collect();
        out.write_csv("timeseries.csv", &h, rows)?;
    }
    let rows = summary.collisions.iter().map(|c| {
        vec![
            c.obstacle.clone(),
            c.start.to_string(),
            c.end.to_string(),
            c.duration.to_string(),
            c.impulse.to_string(),
            c.peak_force.to_string(),
            c.angular_impulse.to_string(),
            c.peak_moment.to_string(),
            c.peak_stress.to_string(),
            c.peak_von_mises.to_string(),
            c.max_hinge_angle.to_string(),
            c.buckled.to_string(),
            c.body_delta_omega.to_string(),
            c.body_delta_omega_rpy_rad_s[0].to_string(),
            c.body_delta_omega_rpy_rad_s[1].to_string(),
            c.body_delta_omega_rpy_rad_s[2].to_string(),
            c.energy_balance.to_string(),
        ]
    });
    out.write_csv_strings(
        "collisions.csv",
        &[
            "obstacle",
            "start_s",
            "end_s",
            "duration_s",
            "impulse_ns",
            "peak_force_n",
            "angular_impulse_nms",
            "peak_moment_nm",
            "peak_stress_pa",
            "peak_von_mises_pa",
            "max_hinge_angle_rad",
            "buckled",
            "body_delta_omega_rad_s",
            "body_delta_omega_roll_rad_s",
            "body_delta_omega_pitch_rad_s",
            "body_delta_omega_yaw_rad_s",
            "energy_balance",
        ],
        rows,
    )?;
    out.write_json("summary.json", summary)
}

pub fn run_table(summary: &RunSummary) -> String {
    let mut t = Table::new(&[
        "obstacle",
        "start [ms]",
        "duration [us]",
        "impulse [mN us]",
        "peak F [mN]",
        "dL [mm mN us]",
        "M_peak [mN mm]",
        "sigma_peak [MPa]",
        "theta_max [deg]",
        "buckled",
        "d omega [rad/s]",
        "balance [%]",
    ]);
    for c in &summary.collisions {
        t.row(vec![
            c.obstacle.clone(),
            format!("{:.4}", c.start * 1e3),
            format!("{:.2}", c.duration * 1e6),
            format!("{:.4}", c.impulse * 1e9),
            format!("{:.4}", c.peak_force * 1e3),
            format!("{:.4}", c.angular_impulse * 1e12),
            format!("{:.5}", c.peak_moment * 1e6),
            format!("{:.3}", c.peak_stress * 1e-6),
            format!("{:.3}", c.max_hinge_angle.to_degrees()),
            if c.buckled { "yes".into() } else { "no".into() },
            format!("{:.4}", c.body_delta_omega),
            format!("{:+.3}", c.energy_balance * 100.0),
        ]);
    }
    format!(
        "Scene {}: {:.4} ms, {} coupled steps, {} collisions; coupling energy balance error {:.2e}; largest stable dt {}\n{}",
        summary.scene,
        summary.duration * 1e3,
        summary.steps,
        summary.collisions.len(),
        summary.energy_error,
        summary
            .stable_dt
            .map_or("unlimited".to_string(), |d| format!("{d:.3e} s")),
        t.render()
    ) + &summary.warnings.iter().map(|w| format!("WARNING: {w}\n")).collect::<String>()
}

pub fn compare_table(cmp: &[Comparison]) -> String {
    // (row, decimals, value in the table's unit) for both sides; the last one follows the
    // free-flight difference and the buckling row
    type Field = (&'static str, usize, fn(&Collision) -> f64);
    const FIELDS: [Field; 9] = [
        ("duration [us]", 2, |c| c.duration * 1e6),
        ("impulse [mN us]", 4, |c| c.impulse * 1e9),
        ("peak force [mN]", 4, |c| c.peak_force * 1e3),
        ("dL [mm mN us]", 4, |c| c.angular_impulse * 1e12),
        ("M_peak [mN mm]", 5, |c| c.peak_moment * 1e6),
        ("sigma_peak [MPa]", 3, |c| c.peak_stress * 1e-6),
        ("  at x [mm]", 3, |c| c.peak_stress_x * 1e3),
        ("theta_max [deg]", 3, |c| c.max_hinge_angle.to_degrees()),
        ("body d omega [rad/s]", 4, |c| c.body_delta_omega),
    ];
    let mut out = String::new();
    for (i, c) in cmp.iter().enumerate() {
        let mut t = Table::new(&["", "contact", "half-sine"]);
        let (a, b) = (&c.contact, &c.half_sine);
        let numeric = |t: &mut Table, (name, p, get): Field| {
            t.row(vec![
                name.into(),
                format!("{:.p$}", get(a)),
                format!("{:.p$}", get(b)),
            ])
        };
        for f in &FIELDS[..8] {
            numeric(&mut t, *f);
        }
        if let Some(d) = &c.contact_minus_free_flight {
            t.row(vec![
                "dL minus free flight".into(),
                format!("{:.4}", d.angular_impulse * 1e12),
                String::new(),
            ]);
            t.row(vec![
                "M_peak minus free flight".into(),
                format!("{:.5}", d.peak_moment * 1e6),
                String::new(),
            ]);
        }
        t.row(vec![
            "buckled".into(),
            a.buckled.to_string(),
            b.buckled.to_string(),
        ]);
        numeric(&mut t, FIELDS[8]);
        out.push_str(&format!(
            "Collision {} with {} at {:.4} ms\n{}",
            i + 1,
            a.obstacle,
            a.start * 1e3,
            t.render()
        ));
        if c.differences.is_empty() {
            out.push_str("differences: none above 10 %\n\n");
        } else {
            out.push_str(&format!("differences: {}\n\n", c.differences.join("; ")));
        }
    }
    if cmp.is_empty() {
        out.push_str("no collisions\n");
    }
    out
}
