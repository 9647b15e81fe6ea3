//! Static tests (paper §3, Fig. 6) and the parameter fit (Table 1).

use wingstrike::fe::{exact, WingCase, WingParams};
use wingstrike::study::fit::{fit, parse_measurements, Measurement};
use wingstrike::study::static_test::{
    buckling_base_angle_deg, run_static, Phase, StaticResult, StaticSpec, StaticTest,
};

fn spec(test: StaticTest, x: f64, max: f64, step: f64) -> StaticSpec {
    StaticSpec {
        test,
        load_cell_x_m: x,
        max_angle_deg: max,
        step_deg: step,
        deflection: wingstrike::fe::Deflection::STUDY_DEFAULT,
    }
}

fn measurements(r: &StaticResult, noise: f64, seed: u64) -> Vec<Measurement> {
    let mut s = seed;
    r.steps
        .iter()
        .enumerate()
        .map(|(i, st)| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let u = ((s >> 11) as f64) / ((1u64 << 53) as f64) - 0.5;
            Measurement {
                base_angle_deg: st.base_angle_deg,
                force_n: st.force_n * (1.0 + noise * 2.0 * u),
                phase: st.phase,
                line: i + 2,
            }
        })
        .collect()
}

#[test]
fn static_forces_equal_the_closed_form() {
    let w = WingParams::yellowjacket_dried();
    let ei = w.beam1.ei();
    // trimmed: F = 3EIψ/X²
    let x = 0.8 * w.beam1.length_m;
    let r = run_static(&w, &spec(StaticTest::Trimmed, x, 5.0, 1.0)).unwrap();
    for s in &r.steps {
        let want = 3.0 * ei * s.base_angle_deg.to_radians() / (x * x);
        assert!(
            (s.force_n - want).abs() <= 1e-9 * want.max(1e-12),
            "ψ = {}: {} vs {want}",
            s.base_angle_deg,
            s.force_n
        );
    }
    // intact: compliance X³/(3EI) + (X − L1)²/k, α·k once buckled
    let x = w.beam1.length_m + 0.8 * w.beam2.length_m;
    let r = run_static(&w, &spec(StaticTest::Intact, x, 89.0, 1.0)).unwrap();
    let l1 = w.beam1.length_m;
    let c = |k: f64| x.powi(3) / (3.0 * ei) + (x - l1).powi(2) / k;
    assert!((r.compliance_intact / c(w.hinge.k_t_nm_per_rad) - 1.0).abs() < 1e-9);
    // the buckled hinge (α·k_T) leaves K ill-conditioned: the solve's round-off is ~1e-9 here
    // (5e-10 or 1.5e-9 depending only on the order of the factorisation's sums)
    assert!((r.compliance_buckled / c(w.hinge.alpha * w.hinge.k_t_nm_per_rad) - 1.0).abs() < 5e-9);
    assert!(
        (r.compliance_intact / exact::static_flexibility(&w, WingCase::Cb, false, x, x) - 1.0)
            .abs()
            < 1e-9
    );
}

#[test]
fn unloading_follows_the_buckled_branch_to_zero() {
    let w = WingParams::yellowjacket_dried();
    let x = 5.0e-3;
    let r = run_static(&w, &spec(StaticTest::Intact, x, 89.0, 1.0)).unwrap();
    let psi_b = r.buckled_at_base_angle_deg.expect("buckles");
    // the predicted buckling angle lies within the step that buckled
    let pred = buckling_base_angle_deg(&w, x);
    assert!(
        pred <= psi_b && pred > psi_b - 1.0,
        "predicted {pred}, buckled at {psi_b}"
    );
    let unload: Vec<_> = r
        .steps
        .iter()
        .filter(|s| s.phase == Phase::Unloading)
        .collect();
    assert_eq!(unload.first().unwrap().base_angle_deg, psi_b - 1.0);
    assert_eq!(unload.last().unwrap().base_angle_deg, 0.0);
    for s in &unload {
        let want = s.base_angle_deg.to_radians() * x / r.compliance_buckled;
        assert!((s.force_n - want).abs() <= 1e-12 * want.max(1e-12));
        if s.base_angle_deg > 0.0 {
            assert!(
                s.hinge_buckled,
                "stays buckled until θ returns to zero (ψ = {})",
                s.base_angle_deg
            );
        }
    }
    let last = unload.last().unwrap();
    assert_eq!(last.force_n, 0.0);
    assert!(!last.hinge_buckled, "back to intact at zero");
    assert!(r.steps.iter().all(|s| !s.lift_off));
    assert!(
        r.beyond_small_angle,
        "Table 1's wing buckles only far outside the small-angle range"
    );
}

#[test]
fn table_1_round_trips_through_the_fit() {
    let w = WingParams::yellowjacket_dried();
    // load cells on FE nodes, where the Hermite solution is exact
    let (xt, xi) = (
        0.8 * w.beam1.length_m,
        w.beam1.length_m + 0.8 * w.beam2.length_m,
    );
    let t = run_static(&w, &spec(StaticTest::Trimmed, xt, 10.0, 1.0)).unwrap();
    let i = run_static(&w, &spec(StaticTest::Intact, xi, 89.0, 1.0)).unwrap();
    let f = fit(
        &w,
        &measurements(&t, 0.0, 1),
        xt,
        "trimmed",
        &measurements(&i, 0.0, 2),
        xi,
        "intact",
    )
    .unwrap();
    assert!((f.youngs_modulus / w.beam1.youngs_modulus_pa - 1.0).abs() < 1e-9);
    assert!((f.k_t / w.hinge.k_t_nm_per_rad - 1.0).abs() < 1e-8);
    assert!((f.alpha / w.hinge.alpha - 1.0).abs() < 1e-8);
    let tc = w.hinge.theta_c_rad.to_degrees();
    assert!(
        f.theta_c_bracket_deg[0] < tc && tc <= f.theta_c_bracket_deg[1],
        "{:?}",
        f.theta_c_bracket_deg
    );
}

#[test]
fn noisy_model_data_recovers_known_parameters() {
    let mut w = WingParams::yellowjacket_dried();
    w.beam1.youngs_modulus_pa = 1.2e9;
    w.beam2.youngs_modulus_pa = 1.2e9;
    w.hinge.k_t_nm_per_rad = 4.0e-6;
    w.hinge.alpha = 0.2;
    w.hinge.theta_c_rad = 2f64.to_radians();
    let (xt, xi) = (2.5e-3, 5.0e-3);
    let t = run_static(&w, &spec(StaticTest::Trimmed, xt, 10.0, 0.5)).unwrap();
    let i = run_static(&w, &spec(StaticTest::Intact, xi, 20.0, 0.5)).unwrap();
    assert!(i.buckled_at_base_angle_deg.is_some());
    let noise = 0.01;
    let f = fit(
        &w,
        &measurements(&t, noise, 7),
        xt,
        "trimmed",
        &measurements(&i, noise, 9),
        xi,
        "intact",
    )
    .unwrap();
    // within 4 standard errors and a few per cent
    let ok = |est: f64, se: f64, truth: f64, rel: f64| {
        (est - truth).abs() <= 4.0 * se && (est / truth - 1.0).abs() < rel
    };
    assert!(
        ok(f.youngs_modulus, f.youngs_modulus_stderr, 1.2e9, 0.01),
        "E {} ± {}",
        f.youngs_modulus,
        f.youngs_modulus_stderr
    );
    assert!(
        ok(f.k_t, f.k_t_stderr, 4.0e-6, 0.05),
        "k_T {} ± {}",
        f.k_t,
        f.k_t_stderr
    );
    assert!(
        ok(f.alpha, f.alpha_stderr, 0.2, 0.05),
        "α {} ± {}",
        f.alpha,
        f.alpha_stderr
    );
    assert!(
        f.theta_c_bracket_deg[0] < 2.0 * 1.05 && 2.0 * 0.95 <= f.theta_c_bracket_deg[1],
        "θc bracket {:?}",
        f.theta_c_bracket_deg
    );
    assert!(f.trimmed_residual_rms > 0.0 && f.intact_residual_rms > 0.0);
}

#[test]
fn malformed_data_is_refused_with_file_and_line() {
    let w = WingParams::yellowjacket_dried();
    let err = |text: &str| {
        parse_measurements(text, "data.csv")
            .unwrap_err()
            .to_string()
    };
    assert!(err("angle,force_n,phase\n1,2,loading\n")
        .contains("data.csv:1: missing column `base_angle_deg`"));
    assert!(
        err("base_angle_deg,force_n,phase\n1,2e-3,loading\n2,abc,loading\n")
            .contains("data.csv:3: `force_n` is not a number")
    );
    assert!(err("base_angle_deg,force_n,phase\n1,2,sideways\n")
        .contains("data.csv:2: unknown phase `sideways`"));
    let good =
        parse_measurements("base_angle_deg,force_n,phase\n1,1e-4,loading\n", "t.csv").unwrap();
    let e = fit(&w, &good, 2.5e-3, "t.csv", &good, 5e-3, "i.csv")
        .unwrap_err()
        .to_string();
    assert!(e.contains("t.csv") && e.contains("at least 2"), "{e}");
    // an intact test that never buckles
    let t = run_static(&w, &spec(StaticTest::Trimmed, 2.5e-3, 5.0, 1.0)).unwrap();
    let i = run_static(&w, &spec(StaticTest::Intact, 5e-3, 5.0, 1.0)).unwrap();
    let e = fit(
        &w,
        &measurements(&t, 0.0, 1),
        2.5e-3,
        "t.csv",
        &measurements(&i, 0.0, 1),
        5e-3,
        "i.csv",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("i.csv") && e.contains("no buckling"), "{e}");
    // values out of range name their line; a test without force names the trimmed file
    assert!(err("base_angle_deg,force_n,phase\n1,1e308,loading\n")
        .contains("data.csv:2: `force_n` = 1e308 is outside"));
    assert!(err("base_angle_deg,force_n,phase\n95,1e-3,loading\n")
        .contains("data.csv:2: `base_angle_deg`"));
    let xi = w.beam1.length_m + 0.8 * w.beam2.length_m;
    let i = run_static(&w, &spec(StaticTest::Intact, xi, 89.0, 1.0)).unwrap();
    let mut zero = measurements(&t, 0.0, 1);
    zero.iter_mut().for_each(|m| m.force_n = 0.0);
    let e = fit(
        &w,
        &zero,
        2.5e-3,
        "t.csv",
        &measurements(&i, 0.0, 2),
        xi,
        "i.csv",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("t.csv") && e.contains("E = "), "{e}");
    // a load cell 1e-16 m past the hinge cannot show k_T
    let e = fit(
        &w,
        &measurements(&t, 0.0, 1),
        2.5e-3,
        "t.csv",
        &measurements(&i, 0.0, 2),
        w.beam1.length_m + 1e-16,
        "i.csv",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("intact_load_cell_x") && e.contains("1 %"), "{e}");
}

#[test]
fn bad_static_options_are_refused() {
    let w = WingParams::yellowjacket_dried();
    assert!(run_static(&w, &spec(StaticTest::Intact, 2.0e-3, 10.0, 1.0))
        .unwrap_err()
        .to_string()
        .contains("distal of the costal break"));
    assert!(run_static(&w, &spec(StaticTest::Trimmed, 3.0e-3, 10.0, 1.0)).is_err());
    assert!(
        run_static(&w, &spec(StaticTest::Trimmed, 2.0e-3, 10.0, 0.0))
            .unwrap_err()
            .to_string()
            .contains("step_deg")
    );
    assert!(
        run_static(&w, &spec(StaticTest::Trimmed, 2.0e-3, -1.0, 1.0))
            .unwrap_err()
            .to_string()
            .contains("max_angle_deg")
    );
}

#[test]
fn static_then_fit_from_the_command_line() {
    let d = tempfile::tempdir().unwrap();
    let bin = env!("CARGO_BIN_EXE_wingstrike");
    let run = |args: &[&str]| std::process::Command::new(bin).args(args).output().unwrap();
    let (t, i) = (d.path().join("t"), d.path().join("i"));
    assert!(run(&[
        "static",
        "--test",
        "trimmed",
        "--load-cell-x",
        "2.5e-3",
        "--max-angle-deg",
        "10",
        "--out",
        t.to_str().unwrap()
    ])
    .status
    .success());
    assert!(run(&[
        "static",
        "--test",
        "intact",
        "--load-cell-x",
        "5e-3",
        "--max-angle-deg",
        "89",
        "--out",
        i.to_str().unwrap()
    ])
    .status
    .success());
    let o = run(&[
        "fit",
        "--trimmed",
        t.join("static.csv").to_str().unwrap(),
        "--trimmed-load-cell-x",
        "2.5e-3",
        "--intact",
        i.join("static.csv").to_str().unwrap(),
        "--intact-load-cell-x",
        "5e-3",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for k in [
        "youngs_modulus",
        "k_t",
        "alpha",
        "theta_c_deg",
        "youngs_modulus_stderr",
        "k_t_stderr",
        "alpha_stderr",
        "theta_c_deg_stderr",
        "trimmed_residual_rms",
        "intact_residual_rms",
        "theta_c_bracket_deg",
    ] {
        assert!(v.get(k).is_some(), "missing {k}");
    }
    assert!((v["alpha"].as_f64().unwrap() - 0.11).abs() < 1e-6);
    // a bad data file: named, with its line
    let bad = d.path().join("bad.csv");
    std::fs::write(&bad, "base_angle_deg,force_n,phase\n1,oops,loading\n").unwrap();
    let o = run(&[
        "fit",
        "--trimmed",
        bad.to_str().unwrap(),
        "--trimmed-load-cell-x",
        "2.5e-3",
        "--intact",
        bad.to_str().unwrap(),
        "--intact-load-cell-x",
        "5e-3",
    ]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && e.contains("bad.csv:2") && !e.contains("panicked"),
        "{e}"
    );
}

/// The dynamic intact test (`static --rate-deg-per-s`) tends to the quasi-static protocol as
/// the rate falls: the buckling base angle within 1e-3 of it at 100 deg/s (errors falling with
/// the rate), the loop's area ∮F dψ within 2 % (it is 2.3 times the static one at 1e4 deg/s);
/// a hinge dashpot widens the loop at a finite rate.
#[test]
fn the_dynamic_static_test_tends_to_the_quasi_static_one() {
    use wingstrike::study::static_dynamic::{run_dynamic_static, DynamicStaticSpec};
    let mut w = wingstrike::fe::WingParams::yellowjacket_dried();
    w.hinge.theta_c_rad = 2f64.to_radians();
    let run = |w: &wingstrike::fe::WingParams, rate: f64| {
        let spec = DynamicStaticSpec {
            load_cell_x_m: 5e-3,
            deflection: wingstrike::fe::Deflection::Small,
            rate_deg_per_s: rate,
            max_angle_deg: 30.0,
            steps_per_period: 200,
        };
        run_dynamic_static(w, &spec).unwrap()
    };
    let errs: Vec<(f64, f64)> = [1e4, 1e3, 1e2]
        .iter()
        .map(|&r| {
            let d = run(&w, r);
            let qs = d.quasi_static_buckling_deg;
            (
                (d.buckled_at_base_angle_deg.unwrap() - qs).abs() / qs,
                (d.loop_area_n_rad - d.quasi_static_loop_area_n_rad).abs()
                    / d.quasi_static_loop_area_n_rad,
            )
        })
        .collect();
    assert!(errs[2].0 < 1e-3 && errs[2].1 < 0.02, "{errs:?}");
    assert!(
        errs[0].0 > errs[2].0 && errs[0].1 > errs[1].1 && errs[1].1 > errs[2].1,
        "{errs:?}"
    );
    // the quasi-static buckling angle itself is the paper's: θ = θc on the intact branch
    let d = run(&w, 1e2);
    assert!(
        (d.quasi_static_buckling_deg
            - wingstrike::study::static_test::buckling_base_angle_deg(&w, 5e-3))
        .abs()
            < 1e-12
    );
    // a dashpot (ζ_h = 0.5) dissipates and widens the loop at 1e4 deg/s
    let plain = run(&w, 1e4);
    let mut damped = w.clone();
    damped.hinge.damping_nms_per_rad = 0.5 * damped.hinge_critical_damping();
    let d = run(&damped, 1e4);
    assert!(d.hinge_damping_dissipation_j > 0.0 && d.loop_area_n_rad > 1.5 * plain.loop_area_n_rad);
    // the snap is refused here, naming the field
    let mut snap = w.clone();
    snap.hinge.snap_fraction = 0.5;
    let spec = DynamicStaticSpec {
        load_cell_x_m: 5e-3,
        deflection: wingstrike::fe::Deflection::Small,
        rate_deg_per_s: 1e3,
        max_angle_deg: 30.0,
        steps_per_period: 200,
    };
    let e = run_dynamic_static(&snap, &spec).unwrap_err().to_string();
    assert!(e.contains("hinge.snap_fraction"), "{e}");
}
