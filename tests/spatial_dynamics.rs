//! The spatial vein in time: in the stroke plane it moves as the planar large wing (an
//! independent implementation of the same equations, DOF by DOF in another layout), out of it
//! as the planar wing turned about the span; its torsion rings at the closed-form frequency of
//! a uniform rod; undamped, its ledger closes at the integrator's order.

use wingstrike::fe::formulation::{build, Deflection, FormulationSpec, PointForce, RootPose};
use wingstrike::fe::hinge::WingCase;
use wingstrike::fe::loads::HalfSinePulse;
use wingstrike::fe::model::{DampingSpec, Rayleigh};
use wingstrike::fe::rotation::V3;
use wingstrike::fe::spatial_dynamics::{planar_root, SpatialDynamics, SpatialState};
use wingstrike::fe::WingParams;

const NU: f64 = 0.3;

/// A smooth spin-up of the root: ψ = ψ̇_max·(t − τ/π·sin(πt/τ))/2 for t < τ, then ψ̇_max.
fn spin_up(t: f64, rate: f64, tau: f64) -> [f64; 3] {
    use std::f64::consts::PI;
    if t < tau {
        let w = PI / tau;
        [
            0.5 * rate * (t - (w * t).sin() / w),
            0.5 * rate * (1.0 - (w * t).cos()),
            0.5 * rate * w * (w * t).sin(),
        ]
    } else {
        [0.5 * rate * tau + rate * (t - tau), rate, 0.0]
    }
}

/// Runs the paper's half-sine tip pulse (along +y, or turned by `turn` [rad] about the span, the
/// spatial wing's fold axis turned with it) with the root turning by `root` on the planar large
/// wing and on the spatial one, the same steps;
/// returns the largest differences of (tip across the span, base moment, hinge angle), each
/// relative to the planar run's largest value, and the spatial run's largest out-of-plane
/// excursion relative to the span.
fn planar_against_spatial(
    w: &WingParams,
    case: WingCase,
    turn: f64,
    root: &dyn Fn(f64) -> [f64; 3],
    steps: usize,
) -> ([f64; 3], f64, usize) {
    let (c, s) = (turn.cos(), turn.sin());
    // the plane of the motion: across the span along `across`, bending about `normal`
    let (across, normal) = ([0.0, c, s], [0.0, -s, c]);
    let mut turned = w.clone();
    turned.hinge.fold_axis = normal;
    let pulse = HalfSinePulse::paper(w, 0.01, 150.0);
    let h = pulse.duration_s / 100.0;
    let mut spec = FormulationSpec::new(w, case, h);
    spec.newton_tolerance = Some(1e-11);
    let planar = build(Deflection::Large, w, &spec).unwrap();
    let spatial = SpatialDynamics::new(&turned, &spec, NU).unwrap();
    let force = |t: f64| -pulse.force(t);
    let mut planar_load = PointForce {
        point: planar.mesh().point_at(pulse.x_m),
        direction: wingstrike::fe::LoadDirection::Dead,
        force: &force,
    };
    let tip = spatial.vein.nodes() - 1;
    let mut spatial_load = |t: f64, f: &mut [[V3; 2]]| {
        for k in 0..3 {
            f[tip][0][k] += -pulse.force(t) * across[k];
        }
    };
    let dot = |a: V3, b: V3| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let pose = |t: f64| {
        let [angle, rate, acc] = root(t);
        RootPose::planar(angle, rate, acc)
    };
    let mut d = planar.rest_state(pose(0.0), &mut planar_load).unwrap();
    let attitude = |t: f64| planar_root(root(t));
    let mut s = spatial
        .rest_state(attitude(0.0), &mut spatial_load)
        .unwrap();
    let (mut worst, mut largest) = ([0.0f64; 3], [0.0f64; 3]);
    let (mut off_plane, mut moment_out) = (0.0f64, 0.0f64);
    let mut switches = 0;
    for _ in 0..steps {
        let ev = planar.step(&mut d, &pose, &mut planar_load).unwrap();
        let evs = spatial.step(&mut s, &attitude, &mut spatial_load).unwrap();
        assert_eq!(ev.events.len(), evs.events.len(), "{case:?} at t = {}", s.t);
        switches += evs.events.len();
        let p = pose(planar.t(&d));
        let tip_p = planar.tip_displacement(&d, &p)[1];
        let tip_s = spatial.tip_position(&s);
        let m_s = spatial.base_moment(&s);
        let (tip_s_across, m_s_bend, m_s_out) =
            (dot(tip_s, across), dot(m_s, normal), dot(m_s, across));
        let off = dot(tip_s, normal);
        off_plane = off_plane.max(off.abs() / planar.mesh().length_m);
        moment_out = moment_out.max(m_s_out.abs());
        let pairs = [
            (tip_p, tip_s_across),
            (planar.base_moment(&d), m_s_bend),
            (planar.hinge_angle(&d), spatial.hinge_angle(&s)),
        ];
        if std::env::var_os("WS_DEBUG").is_some() {
            eprintln!("{} {:?} ev {}", s.t, pairs, evs.events.len());
        }
        for (k, (a, b)) in pairs.iter().enumerate() {
            worst[k] = worst[k].max((a - b).abs());
            largest[k] = largest[k].max(a.abs());
        }
    }
    let rel = std::array::from_fn(|k| worst[k] / largest[k].max(1e-300));
    // the moment out of the plane against the base moment's peak
    let off_plane = off_plane.max(moment_out / largest[1].max(1e-300));
    (rel, off_plane, switches)
}

/// The paper's pulse at the tip, in the stroke plane, with the root at rest and with the root
/// spinning up to 60 rad/s: homog, cb and buckle (θc = 2°, so that it buckles)
/// move as the planar large wing to 1e-9 of each quantity's peak (1e-12 measured), hinge switches on the same
/// steps, and nothing leaves the plane.
#[test]
fn in_the_stroke_plane_a_pulse_moves_the_spatial_wing_as_the_planar_large_wing() {
    let mut w = WingParams::yellowjacket_dried();
    w.hinge.theta_c_rad = 2f64.to_radians();
    let rest = |_: f64| [0.0; 3];
    let turning = |t: f64| spin_up(t, 60.0, 2e-4);
    for case in [WingCase::Homog, WingCase::Cb, WingCase::Buckle] {
        for (name, root) in [
            ("at rest", &rest as &dyn Fn(f64) -> [f64; 3]),
            ("turning", &turning),
        ] {
            let (rel, off, switches) = planar_against_spatial(&w, case, 0.0, root, 600);
            eprintln!("{case:?} {name}: {rel:?} of the peaks, off the plane {off:.1e}");
            assert!(
                rel.iter().all(|r| *r < 1e-9),
                "{case:?} {name}: tip, base moment, hinge angle differ by {rel:?} of their peaks"
            );
            assert!(off < 1e-12, "{case:?} {name}: out of the plane by {off:e}");
            if case == WingCase::Buckle {
                assert!(switches >= 1, "{name}: {switches} hinge switches");
            }
        }
    }
}

/// The same pulse along the stroke axis z bends the homogeneous (circular) vein as the planar
/// wing is bent along y, turned by 90° about the span: tip z = planar tip y, base moment about
/// −y = planar base moment about z.
#[test]
fn out_of_the_plane_a_pulse_bends_the_vein_as_the_planar_wing_turned_about_the_span() {
    let w = WingParams::yellowjacket_dried();
    let rest = |_: f64| [0.0; 3];
    let (rel, off, _) =
        planar_against_spatial(&w, WingCase::Homog, std::f64::consts::FRAC_PI_2, &rest, 300);
    eprintln!("out of the plane: {rel:?} of the peaks, off its plane {off:.1e}");
    assert!(rel[..2].iter().all(|r| *r < 1e-9), "{rel:?}");
    assert!(off < 1e-12, "{off:e}");
}

/// The costal break folding about an axis turned about the span (wing file `[hinge] fold_axis`),
/// struck along the turned plane: the planar wing turned (1e-11 of each peak), hinge switches on
/// the same steps (homog, cb, and buckle at θc = 2°; 35° and 90°). At 35° a base moment out of the
/// turned plane of a few 1e-6 of the peak remains: the co-rotated frame (from the mean of the
/// sections' y axes, which are not turned) is not quite roll-invariant at finite rotation; it
/// falls as h² (4.7e-5, 1.4e-5, 3.7e-6, 9.5e-7 on 25–200 elements; 0 at 90°).
#[test]
fn a_fold_axis_turned_about_the_span_folds_as_the_planar_wing_turned() {
    let mut w = WingParams::yellowjacket_dried();
    w.hinge.theta_c_rad = 2f64.to_radians();
    let rest = |_: f64| [0.0; 3];
    for case in [WingCase::Homog, WingCase::Cb, WingCase::Buckle] {
        for deg in [35.0f64, 90.0] {
            let (rel, off, switches) =
                planar_against_spatial(&w, case, deg.to_radians(), &rest, 300);
            eprintln!("{case:?} fold axis turned {deg} deg: {rel:?} of the peaks, off {off:.1e}");
            assert!(rel.iter().all(|r| *r < 1e-9), "{case:?} {deg}: {rel:?}");
            assert!(off < 1e-5, "{case:?} {deg}: {off:e}");
            if case == WingCase::Buckle {
                assert!(switches >= 1);
            }
        }
    }
    let mut coarse = w.clone();
    coarse.elements = 50;
    let (_, off_50, _) = planar_against_spatial(&coarse, WingCase::Homog, 0.6, &rest, 300);
    let (_, off_100, _) = planar_against_spatial(&w, WingCase::Homog, 0.6, &rest, 300);
    eprintln!("out of the turned plane: {off_50:.2e} on 50 elements, {off_100:.2e} on 100");
    assert!(off_50 / off_100 > 3.0, "{off_50:e} -> {off_100:e}");
}

/// An undamped uniform vein (the yellowjacket's two beams are one section) started with the
/// spin field of its first torsion mode, ω_x = Ω·sin(πx/2L), twists at the tip with the
/// period of f = √(G/ρ)/(4L) (Saint-Venant torsion of a circular rod, G = E/(2(1 + ν))): three
/// periods from the upward zero crossings, to 2e-4 (mesh 1e-5, the step's period error 3e-5).
#[test]
fn the_first_torsion_mode_rings_at_the_uniform_rods_closed_form_frequency() {
    let w = WingParams::yellowjacket_dried();
    let l = w.total_length_m();
    let h = 1e-7;
    let mut spec = FormulationSpec::new(&w, WingCase::Homog, h);
    spec.damping = DampingSpec::Coefficients(Rayleigh::NONE);
    spec.newton_tolerance = Some(1e-11);
    let sd = SpatialDynamics::new(&w, &spec, NU).unwrap();
    let mut none = |_: f64, _: &mut [[V3; 2]]| {};
    let mut s: SpatialState = sd.rest_state(RootPose::REST.attitude(), &mut none).unwrap();
    let spin = 20.0; // rad/s, a twist of about 1e-4 rad
    for (j, x) in s.x.clone().iter().enumerate() {
        let o = sd.rotation_dof(j);
        s.vel[o] = spin * (std::f64::consts::FRAC_PI_2 * x[0] / l).sin();
    }
    let g = w.beam1.youngs_modulus_pa / (2.0 * (1.0 + NU));
    let f = (g / w.beam1.density_kg_m3).sqrt() / (4.0 * l);
    let steps = (3.6 / f / h) as usize;
    let mut crossings = vec![];
    let mut prev = 0.0;
    for _ in 0..steps {
        sd.step(&mut s, &|_| RootPose::REST.attitude(), &mut none)
            .unwrap();
        let twist = sd.tip_rotation(&s)[0];
        if prev < 0.0 && twist >= 0.0 {
            crossings.push(s.t - h * twist / (twist - prev));
        }
        prev = twist;
    }
    assert!(crossings.len() >= 3, "{crossings:?}");
    let period = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
    let err = (1.0 / period - f).abs() / f;
    eprintln!("torsion: {} Hz against {f} Hz ({err:.1e})", 1.0 / period);
    assert!(
        err < 2e-4,
        "f = {} Hz against {f} Hz ({err:e})",
        1.0 / period
    );
}

/// Undamped and unloaded, the vein swung out of its plane, bent both ways and twisted (a tip
/// moving at a third of a span per millisecond) keeps T + U: the ledger's residual is small and
/// falls with the step at the scheme's second order.
#[test]
fn undamped_spatial_motion_keeps_its_energy_at_second_order_in_the_step() {
    let w = WingParams::yellowjacket_dried();
    let l = w.total_length_m();
    let residual = |h: f64| {
        let mut spec = FormulationSpec::new(&w, WingCase::Cb, h);
        spec.damping = DampingSpec::Coefficients(Rayleigh::NONE);
        spec.newton_tolerance = Some(1e-12);
        let sd = SpatialDynamics::new(&w, &spec, NU).unwrap();
        let mut none = |_: f64, _: &mut [[V3; 2]]| {};
        let mut s = sd.rest_state(RootPose::REST.attitude(), &mut none).unwrap();
        for (j, x) in s.x.clone().iter().enumerate() {
            let shape = (std::f64::consts::FRAC_PI_2 * x[0] / l).sin();
            let (o, r) = (sd.position_dof(j), sd.rotation_dof(j));
            s.vel[o + 1] = 2.0 * shape;
            s.vel[o + 2] = -1.5 * shape;
            s.vel[r] = 300.0 * shape;
        }
        s.initial_energy = sd.kinetic_energy(&s);
        let e0 = s.initial_energy;
        let t_end = 4e-4;
        let mut worst = 0.0f64;
        while s.t < t_end - 0.5 * h {
            sd.step(&mut s, &|_| RootPose::REST.attitude(), &mut none)
                .unwrap();
            worst = worst.max(sd.energy_residual(&s).abs() / e0);
        }
        let tip = sd.tip_position(&s);
        assert!(tip[1].abs() + tip[2].abs() > 1e-3 * l, "{tip:?}");
        worst
    };
    let (coarse, fine) = (residual(2e-6), residual(0.5e-6));
    eprintln!("energy residual {coarse:.2e} at 2 µs, {fine:.2e} at 0.5 µs");
    assert!(coarse < 1e-4, "{coarse:e}");
    // 16 at second order; above 8 even where the modes near 1/h are not yet asymptotic
    assert!(
        coarse / fine > 8.0,
        "{coarse:e} at 2 µs, {fine:e} at 0.5 µs"
    );
}
