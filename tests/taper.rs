//! Tapered veins: the shooting reference against the closed form where both apply, the FE wing
//! (a stepped beam: element properties at each element's middle) converging to it at second
//! order, the static tip load against the unit-load integral over EI(x), pulses that balance, and
//! wing files with bad tapers refused by field.

use wingstrike::fe::exact::{natural_frequencies_hz, static_tip_load};
use wingstrike::fe::params::Taper;
use wingstrike::fe::*;
use wingstrike::study::modal::run_modal;
use wingstrike::study::pulse::{run_pulse, PulseSpec};

fn tapered() -> WingParams {
    WingParams::from_toml_file(std::path::Path::new("wings/tapered-vein.toml")).unwrap()
}

const CONFIGS: [(WingCase, bool); 3] = [
    (WingCase::Homog, false),
    (WingCase::Cb, false),
    (WingCase::Buckle, true),
];

#[test]
fn shooting_matches_the_closed_form_on_a_uniform_wing() {
    let uniform = WingParams::yellowjacket_dried();
    // the same wing declared as a "taper" of equal ends takes the shooting path
    let mut shot = uniform.clone();
    for b in [&mut shot.beam1, &mut shot.beam2] {
        b.taper = Taper::Linear {
            end_diameter_m: b.diameter_m,
        };
    }
    assert!(!shot.is_uniform());
    for (case, buckled) in CONFIGS {
        let a = natural_frequencies_hz(&uniform, case, buckled, 4);
        let b = natural_frequencies_hz(&shot, case, buckled, 4);
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() < 1e-9 * x, "{case:?} {buckled}: {x} vs {y}");
        }
    }
}

#[test]
fn the_tapered_fe_wing_converges_to_the_shooting_modes_at_second_order() {
    let w = tapered();
    let fe = |n: usize| {
        let mut wn = w.clone();
        wn.elements = n;
        run_modal(&wn, 4, Deflection::Small).unwrap()
    };
    let (m50, m100) = (fe(50), fe(100));
    for (i, (case, buckled)) in CONFIGS.into_iter().enumerate() {
        let exact = natural_frequencies_hz(&w, case, buckled, 4);
        let err = |m: &wingstrike::study::modal::ModalStudy| -> Vec<f64> {
            m.configurations[i]
                .fe_hz
                .iter()
                .zip(&exact)
                .map(|(f, e)| ((f - e) / e).abs())
                .collect()
        };
        let (e50, e100) = (err(&m50), err(&m100));
        for k in 0..4 {
            let order = (e50[k] / e100[k]).log2();
            assert!(
                (1.8..2.3).contains(&order) && e100[k] < 3e-4,
                "{case:?} mode {}: errors {:e} -> {:e}, order {order}",
                k + 1,
                e50[k],
                e100[k]
            );
        }
    }
}

#[test]
fn the_tapered_tip_load_matches_the_unit_load_integral() {
    let w = tapered();
    let force = 1e-4;
    let l = w.total_length_m();
    // an independent reference: the closed-form integral of a linearly tapered solid circle,
    // ∫₀ᴸ (L − x)²/(E π d(x)⁴/64) dx by the substitution u = d(x), on each beam
    let beam_part = |b: &params::BeamSection, x0: f64| {
        let Taper::Linear { end_diameter_m: d1 } = b.taper else {
            panic!()
        };
        let (d0, lb) = (b.diameter_m, b.length_m);
        let c = (d1 - d0) / lb; // d = d0 + c s
                                // ∫₀^lb (a − s)²/(d0 + c s)⁴ ds with a = L − x0, by 20000-point Simpson
        let a = l - x0;
        let n = 20_000;
        let h = lb / n as f64;
        let f = |s: f64| (a - s).powi(2) / (d0 + c * s).powi(4);
        let mut sum = f(0.0) + f(lb);
        for i in 1..n {
            sum += f(i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
        }
        sum * h / 3.0 * 64.0 / (std::f64::consts::PI * b.youngs_modulus_pa)
    };
    let reference = force * (beam_part(&w.beam1, 0.0) + beam_part(&w.beam2, w.beam1.length_m))
        + force * w.beam2.length_m.powi(2) / w.hinge.k_t_nm_per_rad;
    let exact = static_tip_load(&w, WingCase::Cb, false, force).tip_deflection_m;
    assert!(
        (exact - reference).abs() < 1e-10 * reference,
        "{exact} vs {reference}"
    );
    // the FE stepped beam converges to it at second order
    let fe = |n: usize| {
        let mut wn = w.clone();
        wn.elements = n;
        let m = model::WingModel::new(&wn, WingCase::Cb).unwrap();
        let mut f = vec![0.0; m.n_dofs()];
        m.add_point_force(&mut f, l, force).unwrap();
        m.tip_deflection(&m.static_solve(HingeState::Intact, &f).unwrap())
    };
    let (e50, e100) = ((fe(50) / exact - 1.0).abs(), (fe(100) / exact - 1.0).abs());
    let order = (e50 / e100).log2();
    assert!(
        (1.8..2.3).contains(&order) && e100 < 2e-4,
        "{e50:e} -> {e100:e}, order {order}"
    );
}

#[test]
fn pulses_on_a_tapered_wing_balance_energy_in_both_theories() {
    let w = tapered();
    for deflection in [Deflection::Small, Deflection::Large] {
        let mut s = PulseSpec::paper(WingCase::Buckle, 0.02);
        s.deflection = deflection;
        s.theta_c_rad = Some(2f64.to_radians());
        let r = run_pulse(&w, &s).unwrap();
        let tol = if deflection == Deflection::Small {
            1e-8
        } else {
            1e-5
        };
        assert!(
            r.energy_error.abs() < tol,
            "{deflection:?}: {}",
            r.energy_error
        );
        // the root is the thickest section: σ_peak is lower there than on the uniform wing of
        // the tip's diameter, and the peak sits where the section and moment allow
        assert!(r.peak_stress > 0.0 && r.buckled_at_frac.is_some());
    }
}

#[test]
fn bad_tapers_are_refused_naming_the_field() {
    let base = std::fs::read_to_string("wings/tapered-vein.toml").unwrap();
    let cases = [
        (
            "end_diameter_m = 70.0e-6",
            "end_diameter_m = -1e-6",
            "beam2.end_diameter_m",
        ),
        (
            "diameter_m = 134.54e-6\nend_diameter_m = 70.0e-6",
            "diameter_table = [[0.0, 1e-4], [2.0e-3, 8e-5]]",
            "beam2.diameter_table[1][0]",
        ),
        (
            "diameter_m = 134.54e-6\nend_diameter_m = 70.0e-6",
            "diameter_table = [[0.0, 1e-4], [2.0e-3, 8e-5], [1.0e-3, 7e-5]]",
            "beam2.diameter_table[2][0]",
        ),
        (
            "diameter_m = 134.54e-6\nend_diameter_m = 70.0e-6",
            "diameter_table = [[0.0, 1e-4], [2.81e-3, 0.0]]",
            "beam2.diameter_table[1][1]",
        ),
        (
            "end_diameter_m = 70.0e-6",
            "end_diameter_m = 70.0e-6\narea_m2 = 1e-9\nsecond_moment_m4 = 1e-19",
            "beam2.area_m2",
        ),
        (
            "end_diameter_m = 70.0e-6",
            "end_diameter_m = 70.0e-6\ndiameter_table = [[0.0, 1e-4], [2.81e-3, 8e-5]]",
            "beam2.diameter_table",
        ),
    ];
    for (from, to, field) in cases {
        assert!(base.contains(from));
        let text = base.replacen(from, to, 1);
        // the last occurrence is beam2's
        let text = if from.starts_with("end") {
            let i = base.rfind(from).unwrap();
            format!("{}{}{}", &base[..i], to, &base[i + from.len()..])
        } else {
            text
        };
        let e = WingParams::from_toml_str(&text, "w.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains(field) && e.contains("w.toml"), "{to}: {e}");
    }
    // a table taper that is valid reads, and the closed-form-only studies refuse the wing
    let text = base.replacen(
        "diameter_m = 134.54e-6\nend_diameter_m = 70.0e-6",
        "diameter_table = [[0.0, 134.54e-6], [1.4e-3, 110e-6], [2.81e-3, 70e-6]]",
        1,
    );
    let w = WingParams::from_toml_str(&text, "w.toml").unwrap();
    assert!((w.beam2.diameter_at(0.7e-3) - 122.27e-6).abs() < 1e-12);
    assert!((w.min_diameter_m() - 70e-6).abs() < 1e-15);
    let e = wingstrike::study::paper::run_paper(&w)
        .unwrap_err()
        .to_string();
    assert!(e.contains("uniform beams"), "{e}");
}
