//! The co-rotational (large-deflection) wing against exact and independent results.

use wingstrike::fe::corot::{Band5, CorotModel, FIXED_LARGE};
use wingstrike::fe::exact::elastica_tip_load;
use wingstrike::fe::large::{root_at_rest, static_equilibrium, HhtAlpha, LargeIntegrator};
use wingstrike::fe::newmark::SwitchMode;
use wingstrike::fe::*;

fn wing() -> WingParams {
    WingParams::yellowjacket_dried()
}

/// A uniform cantilever of the wing's section and length (one beam, no hinge).
fn uniform(elements: usize) -> WingParams {
    let mut w = wing();
    w.elements = elements;
    w
}

fn tip_load_static(w: &WingParams, case: WingCase, k: f64, p: f64) -> (f64, f64, f64, f64, f64) {
    let m = CorotModel::new(w, case).unwrap();
    let [tu, tw, tt] = m.tip_dofs();
    let (q, fr) = static_equilibrium(&m, 0.0, k, 20, &mut |lam, _, f| f[tw] -= lam * p).unwrap();
    (-q[tw], -q[tu], q[tt], m.hinge_angle(&q), m.base_moment(&q, &fr))
}

#[test]
fn elastica_shooting_gives_mattiasson_values() {
    // PL²/EI = 1 on a uniform cantilever: v/L = 0.30172, u/L = 0.05643, φ = 0.46135 (Mattiasson 1981)
    let w = uniform(100);
    let l = w.total_length_m();
    let p = w.beam1.ei() / (l * l);
    let e = elastica_tip_load(&w, None, p, false, 4000);
    assert!((e.tip_deflection_m / l - 0.30172).abs() < 6e-6, "{e:?}");
    assert!((e.tip_shortening_m / l - 0.05643).abs() < 6e-6, "{e:?}");
    assert!((-e.tip_rotation_rad - 0.46135).abs() < 6e-6, "{e:?}");
    // the base moment is the load times the tip's lever arm, P·(L − u)
    assert!((e.base_moment_nm + p * (l - e.tip_shortening_m)).abs() < 1e-9 * p * l);
    // and refining the integration changes nothing at 1e-10
    let e2 = elastica_tip_load(&w, None, p, false, 8000);
    assert!((e2.tip_deflection_m - e.tip_deflection_m).abs() < 1e-10 * l);
}

#[test]
fn corotational_cantilever_matches_the_elastica() {
    let w = uniform(100);
    let l = w.total_length_m();
    let ei = w.beam1.ei();
    for load in [1.0, 2.0, 5.0, 10.0] {
        let p = load * ei / (l * l);
        let e = elastica_tip_load(&w, None, p, true, 4000);
        let (v, u, phi, _, mb) = tip_load_static(&w, WingCase::Homog, 0.0, p);
        let err = [
            (v - e.tip_deflection_m).abs() / l,
            (u - e.tip_shortening_m).abs() / l,
            (phi - e.tip_rotation_rad).abs(),
            (mb - e.base_moment_nm).abs() / (p * l),
        ];
        println!("PL²/EI = {load}: errors {err:?}");
        for x in err {
            assert!(x < 1e-4, "PL²/EI = {load}: {err:?}");
        }
    }
}
