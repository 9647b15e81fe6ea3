//! The 3D stroke (docs §5.7): stroke φ, deviation θ and pitch α of the root on the spatial wing.
//! A deviation moves the wing as a stroke turned a quarter turn about the span (with its fold
//! axis turned alike); a pure pitch spins the straight vein about its span against its polar
//! inertia alone; under all three angles the ledger closes at second order in the step; in
//! scenes, a one-harmonic stroke is the sinusoid, the measured table is its Fourier series, and
//! planar wings and bad inputs are refused.

use wingstrike::fe::formulation::{build, Formulation, FormulationSpec, PointForce, RootPose};
use wingstrike::fe::hinge::WingCase;
use wingstrike::fe::loads::HalfSinePulse;
use wingstrike::fe::{Deflection, LoadDirection, WingData, WingParams};
use wingstrike::sandbox::kinematics::{HarmonicSeries, StrokeTable3d};
use wingstrike::sandbox::run::run_scene;
use wingstrike::sandbox::scene::Scene;

const TWO_PI: f64 = 2.0 * std::f64::consts::PI;

fn sine(amplitude: f64, f_hz: f64, t: f64) -> [f64; 3] {
    let w = TWO_PI * f_hz;
    let s = (w * t).sin();
    [
        amplitude * s,
        amplitude * w * (w * t).cos(),
        -amplitude * w * w * s,
    ]
}

fn spatial(w: &WingParams, case: WingCase, h: f64) -> Box<dyn Formulation> {
    build(Deflection::Spatial, w, &FormulationSpec::new(w, case, h)).unwrap()
}

fn state(d: &WingData) -> &wingstrike::fe::spatial_dynamics::SpatialState {
    match d {
        WingData::Spatial(s) => s,
        _ => panic!("not a spatial state"),
    }
}

/// A stroke ψ(t) with a tip pulse along y, against a deviation θ = ψ(t) with the pulse along z
/// and the fold axis turned from z to −y: the second is the first turned by R_x(90°), so its tip
/// in the root frame is (x, 0, y) of the first's (x, y, 0), and the hinge buckles alike.
#[test]
fn a_deviation_moves_the_wing_as_a_stroke_turned_about_the_span() {
    let mut w = WingParams::yellowjacket_dried();
    w.elements = 40;
    let pulse = HalfSinePulse::paper(&w, 0.01, 150.0);
    let h = pulse.duration_s / 100.0;
    let mut turned = w.clone();
    turned.hinge.fold_axis = [0.0, -1.0, 0.0];
    let (a, b) = (
        spatial(&w, WingCase::Buckle, h),
        spatial(&turned, WingCase::Buckle, h),
    );
    let tip = a.mesh().point_at(w.total_length_m());
    // four times the paper's pulse: the hinge passes θc
    let force = |t: f64| -4.0 * pulse.force(t);
    let stroke = |t: f64| {
        let [p, r, c] = sine(0.6, 150.0, t);
        RootPose::planar(p, r, c)
    };
    let deviation = |t: f64| RootPose {
        deviation: sine(0.6, 150.0, t),
        ..RootPose::REST
    };
    struct Along<'a>(PointForce<'a>, usize);
    impl wingstrike::fe::formulation::Load for Along<'_> {
        fn add(&mut self, ctx: &mut dyn wingstrike::fe::formulation::LoadContext) {
            let f = (self.0.force)(ctx.t());
            let mut v = [0.0; 3];
            v[self.1] = f;
            ctx.add_force(self.0.point, v);
        }
    }
    let load = |k| {
        Along(
            PointForce {
                point: tip,
                direction: LoadDirection::Dead,
                force: &force,
            },
            k,
        )
    };
    let (mut la, mut lb) = (load(1), load(2));
    let mut da = a.rest_state(stroke(0.0), &mut la).unwrap();
    let mut db = b.rest_state(deviation(0.0), &mut lb).unwrap();
    let (mut worst, mut largest, mut events) = (0.0f64, 0.0f64, 0);
    for _ in 0..400 {
        let ea = a.step(&mut da, &stroke, &mut la).unwrap();
        let eb = b.step(&mut db, &deviation, &mut lb).unwrap();
        assert_eq!(ea.events.len(), eb.events.len(), "t = {}", a.t(&da));
        events += ea.events.len();
        let (ta, tb) = (
            a.tip_displacement(&da, &stroke(a.t(&da))),
            b.tip_displacement(&db, &deviation(b.t(&db))),
        );
        for (x, y) in [(ta[0], tb[0]), (ta[1], tb[2]), (0.0, tb[1])] {
            worst = worst.max((x - y).abs());
        }
        largest = largest.max(ta[1].abs());
        let (ha, hb) = (a.hinge_angle(&da), b.hinge_angle(&db));
        assert!((ha - hb).abs() <= 1e-6 * ha.abs().max(1e-3), "{ha} {hb}");
    }
    assert!(events >= 1, "the hinge never switched");
    assert!(worst <= 1e-6 * largest, "worst {worst:e} of {largest:e}");
}

/// α(t) = A sin ωt alone spins the straight vein about its span: it stays on the span, and the
/// clamp's moment about the span is the vein's polar inertia ρJL times α̈ (torsion rings 200×
/// above the stroke: a quasi-static twist).
#[test]
fn a_pure_pitch_spins_the_vein_against_its_polar_inertia() {
    let mut w = WingParams::yellowjacket_dried();
    w.elements = 40;
    let f = spatial(&w, WingCase::Homog, 2e-5);
    let polar = |b: &wingstrike::fe::params::BeamSection| {
        b.density_kg_m3 * std::f64::consts::PI * b.diameter_m.powi(4) / 32.0 * b.length_m
    };
    let inertia = polar(&w.beam1) + polar(&w.beam2);
    let pitch = |t: f64| RootPose {
        pitch: sine(1.0, 150.0, t),
        ..RootPose::REST
    };
    let mut none = wingstrike::fe::formulation::NoLoad;
    let mut d = f.rest_state(pitch(0.0), &mut none).unwrap();
    let (mut worst, mut largest, mut off_span) = (0.0f64, 0.0f64, 0.0f64);
    for _ in 0..350 {
        f.step(&mut d, &pitch, &mut none).unwrap();
        let st = state(&d);
        let expected = inertia * pitch(st.t).pitch[2];
        if st.t > 0.5e-3 {
            // past the start's ringing of the stiff torsion (damped by b·K)
            worst = worst.max((st.clamp_reaction[3] - expected).abs());
        }
        largest = largest.max(expected.abs());
        let tip = f.tip_displacement(&d, &pitch(st.t));
        off_span = off_span.max(tip[1].abs().max(tip[2].abs()));
    }
    assert!(
        worst <= 1e-3 * largest,
        "moment off by {worst:e} of {largest:e}"
    );
    assert!(off_span <= 1e-9 * w.total_length_m(), "{off_span:e}");
}

/// Stroke, deviation and pitch together (the measured fly's series) on the buckling wing: the
/// clamp's work through the root's turn equals T + U + D at second order in the step.
#[test]
fn under_all_three_angles_the_ledger_closes_at_second_order() {
    let mut w = WingParams::yellowjacket_dried();
    w.elements = 30;
    let series = |offset: f64, a: &[f64], p: &[f64]| HarmonicSeries {
        offset_deg: offset,
        amplitudes_deg: a.to_vec(),
        phases_deg: p.to_vec(),
    };
    let (s, dv, pt) = (
        series(12.7, &[71.3, 4.16], &[85.6, 148.6]),
        series(-8.9, &[4.58, 9.0], &[-119.9, -113.0]),
        series(0.0, &[67.6, 0.91, 14.8], &[2.8, 43.8, -47.9]),
    );
    let pose = |t: f64| {
        let [p, r, c] = s.at(150.0, t);
        RootPose {
            deviation: dv.at(150.0, t),
            pitch: pt.at(150.0, t),
            ..RootPose::planar(p, r, c)
        }
    };
    let residual = |h: f64| {
        let f = spatial(&w, WingCase::Buckle, h);
        let mut none = wingstrike::fe::formulation::NoLoad;
        let mut d = f.rest_state(pose(0.0), &mut none).unwrap();
        let steps = (0.5 / 150.0 / h).round() as usize;
        let mut scale = 0.0f64;
        for _ in 0..steps {
            f.step(&mut d, &pose, &mut none).unwrap();
            scale = scale.max(f.energies(&d).kinetic);
        }
        f.energies(&d).residual().abs() / scale
    };
    let (coarse, fine) = (residual(2e-5), residual(1e-5));
    assert!(
        coarse < 1e-3,
        "residual {coarse:e} of the largest kinetic energy"
    );
    assert!(coarse / fine > 3.0, "{coarse:e} -> {fine:e}");
}

#[test]
fn planar_wings_refuse_a_root_that_leaves_the_stroke_plane() {
    let w = WingParams::yellowjacket_dried();
    let pose = |t: f64| RootPose {
        pitch: sine(0.3, 150.0, t),
        ..RootPose::REST
    };
    for deflection in [Deflection::Small, Deflection::Large] {
        let f = build(
            deflection,
            &w,
            &FormulationSpec::new(&w, WingCase::Cb, 1e-5),
        )
        .unwrap();
        let mut none = wingstrike::fe::formulation::NoLoad;
        let mut d = f.rest_state(RootPose::REST, &mut none).unwrap();
        let e = f.step(&mut d, &pose, &mut none).unwrap_err().to_string();
        assert!(e.contains("spatial") && e.contains("kinematics"), "{e}");
    }
}

const SINE: &str = "kind = \"sinusoidal\"         # phi(t) = amplitude sin(2 pi f t + phase) + offset, about +y\nstroke_axis = [0.0, 1.0, 0.0]\namplitude_deg = 60.0\nfrequency_hz = 150.0";

/// A 3D stroke of one harmonic, no deviation, no pitch, in an untilted plane is the sinusoid:
/// the same strikes to the last bit, on the planar large wing.
#[test]
fn a_one_harmonic_stroke_without_deviation_or_pitch_is_the_sinusoid() {
    let text = std::fs::read_to_string("scenes/rigid-post.toml").unwrap();
    assert!(text.contains(SINE));
    let three_d = text.replace(
        SINE,
        "kind = \"stroke-3d\"\nfrequency_hz = 150.0\nstroke = { amplitudes_deg = [60.0], phases_deg = [0.0] }\ndeviation = { offset_deg = 0.0 }",
    );
    let (_, a) = run_scene(
        Scene::from_str_named(&text, "sine.toml").unwrap(),
        &mut |_, _| {},
    )
    .unwrap();
    let (_, b) = run_scene(
        Scene::from_str_named(&three_d, "3d.toml").unwrap(),
        &mut |_, _| {},
    )
    .unwrap();
    assert!(!a.collisions.is_empty());
    assert_eq!(a.collisions.len(), b.collisions.len());
    for (x, y) in a.collisions.iter().zip(&b.collisions) {
        assert_eq!(
            (x.impulse, x.peak_moment, x.start),
            (y.impulse, y.peak_moment, y.start)
        );
    }
    assert_eq!(a.energy_error, b.energy_error);
}

/// The shipped fly table is its source's Fourier series sampled: the periodic spline through it
/// gives the series (and its rates) between the samples, across the wingbeat's wrap too.
#[test]
fn the_shipped_fly_table_interpolates_its_fourier_series() {
    let table =
        StrokeTable3d::from_csv("scenes/kinematics/drosophila-hover-fry2005.csv".as_ref()).unwrap();
    assert!((table.period_s() - 5e-3).abs() < 1e-15);
    // the source's series, Q = a0/2 + Σ a_k cos 2πkτ + b_k sin 2πkτ [deg], τ in wingbeats
    let a0 = 25.4649398;
    let ai = [
        71.1061858, 2.1685448, -0.1986978, 0.6095268, -0.0311298, -0.1255648, -0.0867778, 0.0543518,
    ];
    let bi = [
        5.4547058, -3.5461688, 0.6260698, 0.1573728, -0.0360498, -0.0205348, -0.0083818, -0.0076848,
    ];
    let series = |tau: f64| {
        let (mut q, mut dq) = (0.5 * a0, 0.0);
        for (k, (a, b)) in ai.iter().zip(&bi).enumerate() {
            let x = TWO_PI * (k + 1) as f64 * tau;
            q += a * x.cos() + b * x.sin();
            dq += TWO_PI * (k + 1) as f64 * (-a * x.sin() + b * x.cos());
        }
        (q.to_radians(), dq.to_radians())
    };
    let beat = 1.0 / 150.0;
    for tau in [0.0013, 0.25, 0.5071, 0.9987, 1.0013, 3.77] {
        let [stroke, _, _] = table.at(beat, tau * beat);
        let (q, dq) = series(tau);
        assert!(
            (stroke[0] - q).abs() < 1e-6,
            "τ = {tau}: {} vs {q}",
            stroke[0]
        );
        assert!(
            (stroke[1] - dq / beat).abs() < 1e-3 * (dq / beat).abs().max(100.0),
            "τ = {tau}"
        );
    }
    // C² across the wrap
    let (x, y) = (table.at(beat, beat - 1e-12), table.at(beat, beat + 1e-12));
    for k in 0..3 {
        assert!((x[k][0] - y[k][0]).abs() < 1e-8, "{x:?} {y:?}");
        assert!(
            (x[k][2] - y[k][2]).abs() < 1e-6 * x[k][2].abs().max(1.0),
            "{x:?} {y:?}"
        );
    }
}

/// The fly's measured stroke on the spatial wing in a tilted stroke plane, striking the post:
/// the run ends ok and balances; on the large wing it is refused naming the field.
#[test]
fn the_measured_fly_stroke_runs_on_the_spatial_wing_and_is_refused_on_a_planar_one() {
    let text = std::fs::read_to_string("scenes/rigid-post.toml").unwrap();
    let dir = std::path::Path::new("scenes").to_path_buf();
    let fly = text.replace(
        SINE,
        "kind = \"stroke-3d\"\nfile = \"kinematics/drosophila-hover-fry2005.csv\"\nfrequency_hz = 150.0\nstroke_plane_deg = 10.0",
    );
    let planar = Scene::from_str_in(&fly, "fly.toml", dir.clone()).unwrap();
    let e = wingstrike::sandbox::run::Sandbox::new(planar)
        .err()
        .expect("a planar wing is refused")
        .to_string();
    assert!(
        e.contains("kinematics.deviation") && e.contains("spatial"),
        "{e}"
    );
    let spatial = fly.replace("[wing]\n", "[wing]\ndeflection = \"spatial\"\n");
    assert_ne!(spatial, fly);
    let sc = match Scene::from_str_in(&spatial, "fly.toml", dir) {
        Ok(s) => s,
        Err(e) => panic!("{e}"),
    };
    let (_, s) = run_scene(sc, &mut |_, _| {}).unwrap();
    assert_eq!(
        s.status,
        wingstrike::sandbox::summary::RunStatus::Ok,
        "{:?}",
        s.error
    );
    assert!(s.energy_error.abs() < 5e-3, "{}", s.energy_error);
}

#[test]
fn bad_3d_strokes_are_refused_naming_the_field() {
    let text = std::fs::read_to_string("scenes/rigid-post.toml").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let with = |k: &str| text.replace(SINE, &format!("kind = \"stroke-3d\"\n{k}"));
    let refused = |k: &str, field: &str| {
        let e = Scene::from_str_in(&with(k), "bad.toml", dir.path().to_path_buf())
            .err()
            .unwrap_or_else(|| panic!("accepted: {k}"))
            .to_string();
        assert!(e.contains(field), "{k}: {e}");
    };
    refused(
        "stroke = { amplitudes_deg = [60.0], phases_deg = [0.0] }",
        "kinematics.frequency_hz",
    );
    refused(
        "frequency_hz = 150.0\nstroke = { amplitudes_deg = [60.0] }",
        "kinematics.stroke.phases_deg",
    );
    refused(
        "frequency_hz = 150.0\npitch = { amplitudes_deg = [1e9], phases_deg = [0.0] }",
        "kinematics.pitch.amplitudes_deg",
    );
    refused(
        "frequency_hz = 150.0\namplitude_deg = 60.0",
        "kinematics.amplitude_deg",
    );
    refused(
        "frequency_hz = 150.0\nstroke_plane_deg = 120.0",
        "kinematics.stroke_plane_deg",
    );
    refused(
        "frequency_hz = 150.0\nstroke = { offset_deg = 1.0, wobble = 2 }",
        "wobble",
    );
    // a table whose last row does not close the beat, or with the planar header
    std::fs::write(
        dir.path().join("open.csv"),
        "t_s,stroke_rad,deviation_rad,pitch_rad\n0,0,0,0\n1e-3,0.5,0,0\n2e-3,0.2,0,0\n3e-3,0.1,0,0\n",
    )
    .unwrap();
    refused("file = \"open.csv\"", "stroke_rad");
    std::fs::write(dir.path().join("two.csv"), "t_s,angle_rad\n0,0\n1,1\n").unwrap();
    refused("file = \"two.csv\"", "header");
    // 3D fields on a planar kind
    let e = Scene::from_str_named(
        &text.replace(
            "frequency_hz = 150.0",
            "frequency_hz = 150.0\nstroke_plane_deg = 5.0",
        ),
        "bad.toml",
    )
    .err()
    .unwrap()
    .to_string();
    assert!(
        e.contains("kinematics.stroke_plane_deg") && e.contains("stroke-3d"),
        "{e}"
    );
}

/// The clearance study on the spatial wing: unpitched, it is the planar large wing's (to the
/// location of the contact's onset, which the spatial wing does not do); pitched
/// by α with the wing file's fold axis turned by −α about the span (so that it folds about the
/// stroke axis again), the same again; a pitch on a planar wing is refused.
#[test]
fn the_clearance_study_pitches_the_spatial_wing_and_its_fold_axis() {
    use wingstrike::study::clearance::{run_case, ClearanceSpec};
    let mut w = WingParams::yellowjacket_dried();
    w.elements = 40;
    let tc = Some(5f64.to_radians());
    let spec = |deflection, pitch_deg: f64| ClearanceSpec {
        friction: 0.0,
        time_step_s: 4e-7,
        deflection,
        pitch_rad: pitch_deg.to_radians(),
        ..Default::default()
    };
    let large = run_case(&w, WingCase::Buckle, tc, &spec(Deflection::Large, 0.0)).unwrap();
    let flat = run_case(&w, WingCase::Buckle, tc, &spec(Deflection::Spatial, 0.0)).unwrap();
    let a = 40f64.to_radians();
    let mut counter_turned = w.clone();
    counter_turned.hinge.fold_axis = [0.0, a.sin(), a.cos()];
    let pitched = run_case(
        &counter_turned,
        WingCase::Buckle,
        tc,
        &spec(Deflection::Spatial, 40.0),
    )
    .unwrap();
    assert!(large.cleared && large.buckled, "{large:?}");
    assert_eq!(pitched.pitch_deg, 40.0);
    // the large wing locates the contact's onset within its step, the spatial one takes it at
    // the step's end: 5e-4 apart at this step
    for (c, tol) in [(&flat, 2e-3), (&pitched, 1e-6)] {
        assert_eq!(c.cleared, large.cleared);
        assert_eq!(c.buckled, large.buckled);
        let base = if tol < 1e-5 { &flat } else { &large };
        for (x, y) in [
            (c.peak_moment, base.peak_moment),
            (c.peak_stress, base.peak_stress),
            (c.clear_base_angle_deg, base.clear_base_angle_deg),
            (c.max_hinge_angle, base.max_hinge_angle),
        ] {
            assert!(
                (x - y).abs() <= tol * y.abs(),
                "{x:e} vs {y:e} (pitch {})",
                c.pitch_deg
            );
        }
    }
    let e = run_case(&w, WingCase::Buckle, tc, &spec(Deflection::Large, 20.0))
        .unwrap_err()
        .to_string();
    assert!(e.contains("pitch_deg") && e.contains("spatial"), "{e}");
}

/// A post tilted by T towards the oncoming wing and one tilted by −T are mirror images in the
/// stroke plane (the circular vein and its fold about the stroke axis are symmetric under
/// z → −z): the same clearance to round-off, the tip pushed out of the plane both ways; it
/// differs from the upright post's; a tilt on a planar wing is refused.
#[test]
fn a_tilted_post_and_its_mirror_image_give_the_same_clearance() {
    use wingstrike::study::clearance::{run_case, ClearanceSpec};
    let mut w = WingParams::yellowjacket_dried();
    w.elements = 40;
    let tc = Some(5f64.to_radians());
    let spec = |deflection, tilt_deg: f64| ClearanceSpec {
        friction: 0.0,
        time_step_s: 4e-7,
        deflection,
        post_tilt_rad: tilt_deg.to_radians(),
        ..Default::default()
    };
    let upright = run_case(&w, WingCase::Buckle, tc, &spec(Deflection::Spatial, 0.0)).unwrap();
    let plus = run_case(&w, WingCase::Buckle, tc, &spec(Deflection::Spatial, 30.0)).unwrap();
    let minus = run_case(&w, WingCase::Buckle, tc, &spec(Deflection::Spatial, -30.0)).unwrap();
    assert!((plus.post_tilt_deg - 30.0).abs() < 1e-12);
    assert!(plus.cleared && minus.cleared);
    for (x, y) in [
        (plus.peak_moment, minus.peak_moment),
        (plus.peak_stress, minus.peak_stress),
        (plus.clear_base_angle_deg, minus.clear_base_angle_deg),
        (plus.max_hinge_angle, minus.max_hinge_angle),
    ] {
        assert!((x - y).abs() <= 1e-6 * y.abs(), "{x:e} vs {y:e}");
    }
    let moved = (plus.peak_stress - upright.peak_stress).abs();
    eprintln!(
        "upright {:.2} deg {:.2} MPa; tilted 30: {:.2} deg {:.2} MPa",
        upright.clear_base_angle_deg,
        upright.peak_stress * 1e-6,
        plus.clear_base_angle_deg,
        plus.peak_stress * 1e-6
    );
    assert!(moved > 0.02 * upright.peak_stress, "{moved}");
    let e = run_case(&w, WingCase::Buckle, tc, &spec(Deflection::Large, 20.0))
        .unwrap_err()
        .to_string();
    assert!(e.contains("post_tilt_deg") && e.contains("spatial"), "{e}");
}
