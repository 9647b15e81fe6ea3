//! The free rigid body (docs §5.14): a Rapier body carrying the spatial wing's root, the stroke
//! plane fixed to it. In vacuum, body and wing together keep their linear and angular momentum
//! (to first order in the step: the coupling is explicit); in a strike, the change of the
//! system's momentum is the contact impulse; the body's Δω is reported in its own axes.

use wingstrike::sandbox::run::Sandbox;
use wingstrike::sandbox::scene::Scene;

const VACUUM: &str = r#"
name = "rigid-vacuum"
[wing]
preset = "yellowjacket-dried"
case = "homog"
deflection = "spatial"
damping_ratio = 0.0
[body]
kind = "rigid"
root_position_m = [0.0, 0.0, 0.0]
centre_of_mass_m = [-2.0e-3, 0.0, 1.0e-3]
mass_kg = 1.0e-4
principal_inertia_kg_m2 = [1.0e-10, 2.0e-10, 2.5e-10]
orientation_deg = [10.0, -20.0, 30.0]
[kinematics]
kind = "stroke-3d"
stroke_axis = [0.0, 1.0, 0.0]
frequency_hz = 150.0
stroke = { amplitudes_deg = [60.0], phases_deg = [0.0] }
pitch = { amplitudes_deg = [30.0], phases_deg = [90.0] }
deviation = { amplitudes_deg = [10.0], phases_deg = [45.0] }
[time]
dt_s = DT
fe_substeps = 2
duration_wingbeats = 1.0
[record]
every = 1000
"#;

/// The shipped rigid post struck by the spatial wing on a rigid body (a wasp-sized one).
fn rigid_post() -> String {
    let text = std::fs::read_to_string("scenes/rigid-post.toml").unwrap();
    let text = text
        .replace("[wing]\n", "[wing]\ndeflection = \"spatial\"\n")
        .replace(
            "kind = \"fixed\"\n",
            "kind = \"rigid\"\nmass_kg = 1.0e-4\nprincipal_inertia_kg_m2 = [1.0e-10, 2.0e-10, 2.5e-10]\ncentre_of_mass_m = [-2.0e-3, 1.0e-3, 0.0]\n",
        );
    assert!(text.contains("rigid") && text.contains("spatial"));
    text
}

fn sandbox(text: &str, dt: f64) -> Sandbox {
    let text = text.replace("DT", &format!("{dt:e}"));
    match Scene::from_str_named(&text, "rigid.toml").and_then(Sandbox::new) {
        Ok(s) => s,
        Err(e) => panic!("{e}"),
    }
}

/// The largest drift of the system's linear and angular momentum over a wingbeat, relative to
/// the largest the wing carries.
fn drift(dt: f64) -> (f64, f64) {
    let mut sb = sandbox(VACUUM, dt);
    let m0 = sb.momenta().unwrap();
    let (mut worst_p, mut worst_l, mut scale_p, mut scale_l) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for _ in 0..sb.total_steps() {
        sb.step().unwrap();
        let m = sb.momenta().unwrap();
        worst_p = worst_p.max(((m[0] + m[2]) - (m0[0] + m0[2])).length());
        worst_l = worst_l.max(((m[1] + m[3]) - (m0[1] + m0[3])).length());
        scale_p = scale_p.max(m[2].length());
        scale_l = scale_l.max(m[3].length());
    }
    eprintln!("dt {dt:e}: dp {worst_p:e} of {scale_p:e}, dL {worst_l:e} of {scale_l:e}");
    (worst_p / scale_p, worst_l / scale_l)
}

#[test]
fn in_vacuum_body_and_wing_keep_their_momentum() {
    let (p1, l1) = drift(2e-6);
    let (p2, l2) = drift(1e-6);
    assert!(p1 < 1e-4 && l1 < 1e-4, "{p1:e} {l1:e}");
    // the linear momentum's drift falls with the step; the angular one stays within what the
    // root section's share of the body's step-to-step change of spin carries (4e-5 seen)
    assert!(p2 < 0.7 * p1 && l2 <= l1, "{p1:e} {p2:e} {l1:e} {l2:e}");
}

/// The wing strikes a fixed post while its body flies free: over the run, the change of the
/// system's linear momentum (body and wing) is the contact impulse on the wing, and the body's
/// Δω in its own axes is reported per strike.
#[test]
fn a_strike_changes_the_systems_momentum_by_the_contact_impulse() {
    let mut sb =
        match Scene::from_str_named(&rigid_post(), "rigid-post.toml").and_then(Sandbox::new) {
            Ok(s) => s,
            Err(e) => panic!("{e}"),
        };
    let dt = sb.scene().time.dt_s;
    let m0 = sb.momenta().unwrap();
    let mut impulse = rapier3d_f64::math::Vector::ZERO;
    let mut scale = 0.0f64;
    for _ in 0..sb.total_steps() {
        sb.step().unwrap();
        impulse += sb.data.last_wing_force * dt;
        scale = scale.max(sb.momenta().unwrap()[2].length());
    }
    sb.finish().unwrap();
    let m1 = sb.momenta().unwrap();
    let change = (m1[0] + m1[2]) - (m0[0] + m0[2]);
    let miss = (change - impulse).length();
    eprintln!("impulse {impulse:?} change {change:?} miss {miss:e} scale {scale:e}");
    assert!(impulse.length() > 0.05 * scale, "a real strike");
    assert!(miss < 1e-3 * impulse.length(), "{miss:e}");
    let c = &sb.data.obs.collisions;
    assert!(!c.is_empty());
    let w: f64 = c
        .iter()
        .map(|c| {
            c.body_delta_omega_rpy_rad_s
                .iter()
                .map(|x| x.abs())
                .sum::<f64>()
        })
        .sum();
    assert!(w > 0.0, "the body's spin changes in a strike");
}

/// A rigid-body run saved half-way and restored ends as the run that never stopped.
#[test]
fn a_rigid_body_run_resumes_bit_for_bit() {
    use wingstrike::sandbox::checkpoint::{self, CheckpointMeta};
    let tmp = tempfile::tempdir().unwrap();
    let mut scene = Scene::from_str_named(&rigid_post(), "rigid-post.toml").unwrap();
    scene.time.duration_wingbeats = Some(0.3);
    let mut a = Sandbox::new(scene).unwrap();
    let steps = a.total_steps();
    for _ in 0..steps / 2 {
        a.step().unwrap();
    }
    let ck = tmp.path().join("rigid.bin");
    let meta = CheckpointMeta::of(&a, Default::default(), None).unwrap();
    checkpoint::save(&ck, &meta, &a).unwrap();
    let (meta, data) = checkpoint::load(&ck).unwrap();
    let mut b = checkpoint::restore(&ck, &meta, data).unwrap();
    for _ in steps / 2..steps {
        a.step().unwrap();
        b.step().unwrap();
    }
    a.finish().unwrap();
    b.finish().unwrap();
    assert!(!a.data.obs.collisions.is_empty());
    assert_eq!(
        serde_json::to_string(&a.summary()).unwrap(),
        serde_json::to_string(&b.summary()).unwrap()
    );
    assert_eq!(a.momenta().unwrap(), b.momenta().unwrap());
}

/// The rigid body's refusals name their field: a planar wing, a body lighter than the coupling
/// allows, a body that is no rigid body's, a rigid body's field on another body, a flight.
#[test]
fn rigid_body_inputs_are_checked_naming_their_field() {
    let base = rigid_post();
    let cases = [
        (base.replace("deflection = \"spatial\"\n", ""), "body.kind"),
        (
            base.replace("mass_kg = 1.0e-4", "mass_kg = 1.0e-7"),
            "body.mass_kg",
        ),
        (
            base.replace("[1.0e-10, 2.0e-10, 2.5e-10]", "[1.0e-13, 2.0e-10, 2.5e-10]"),
            "body.principal_inertia_kg_m2",
        ),
        (
            base.replace("[1.0e-10, 2.0e-10, 2.5e-10]", "[1.0e-10, 1.0e-10, 2.5e-10]"),
            "body.principal_inertia_kg_m2",
        ),
        (base.replace("mass_kg = 1.0e-4\n", ""), "body.mass_kg"),
        (
            base.replace("kind = \"rigid\"\nmass_kg = 1.0e-4\n", "kind = \"fixed\"\n"),
            "body.principal_inertia_kg_m2",
        ),
        (
            base.replace(
                "centre_of_mass_m",
                "orientation_deg = [0.0, 400.0, 0.0]\ncentre_of_mass_m",
            ),
            "body.orientation_deg",
        ),
        (
            format!(
                "{base}\n[flight]\nkind = \"constant-velocity\"\nvelocity_m_s = [1.0, 0.0, 0.0]\n"
            ),
            "flight",
        ),
    ];
    for (text, field) in cases {
        let e = match Scene::from_str_named(&text, "bad.toml").and_then(Sandbox::new) {
            Ok(_) => panic!("{field}: accepted"),
            Err(e) => e.to_string(),
        };
        assert!(e.contains(field) && e.contains("bad.toml"), "{field}: {e}");
    }
}

/// Pure torsion: a dead tip moment T about the span twists the straight homogeneous vein with
/// no bending, so its von Mises stress is √3·τ with τ = T(d/2)/J, J = πd⁴/32, everywhere.
#[test]
fn a_twisted_vein_has_the_von_mises_stress_of_pure_torsion() {
    use wingstrike::fe::formulation::FormulationSpec;
    use wingstrike::fe::hinge::{HingeState, WingCase};
    use wingstrike::fe::spatial::SpatialVein;
    use wingstrike::fe::spatial_dynamics::SpatialDynamics;
    use wingstrike::fe::WingParams;
    let mut w = WingParams::yellowjacket_dried();
    w.elements = 20;
    let spec = FormulationSpec::new(&w, WingCase::Homog, 1e-6);
    let dy = SpatialDynamics::new(&w, &spec, 0.3).unwrap();
    let vein = SpatialVein::of_wing(&w, WingCase::Homog, HingeState::Intact, 0.3);
    let t = 1e-7;
    let shape = vein.static_tip_load([0.0; 3], [t, 0.0, 0.0], 4).unwrap();
    let (vm, _) = dy.peak_stresses(&shape.x, &shape.r)[1];
    let d = w.min_diameter_m();
    let exact = 3f64.sqrt() * t * (d / 2.0) / (std::f64::consts::PI * d.powi(4) / 32.0);
    assert!((vm - exact).abs() < 1e-9 * exact, "{vm:e} vs {exact:e}");
}

/// In the stroke plane the spatial wing's scene outputs are the planar ones: the tip stays in
/// the plane untwisted, M_base's z is the base moment, and without torsion the strike's peak
/// von Mises stress is its σ_peak; each time-series row fills the header.
#[test]
fn the_spatial_scene_outputs_reduce_to_the_planar_ones_in_the_plane() {
    let text = std::fs::read_to_string("scenes/rigid-post.toml")
        .unwrap()
        .replace("[wing]\n", "[wing]\ndeflection = \"spatial\"\n");
    let mut scene = Scene::from_str_named(&text, "post.toml").unwrap();
    scene.time.duration_wingbeats = Some(0.3);
    let mut sb = Sandbox::new(scene).unwrap();
    let header = sb.timeseries_header();
    let col = |n: &str| header.iter().position(|h| h == n).unwrap();
    let mut row = vec![];
    let mut worst = [0.0f64; 3];
    for _ in 0..sb.total_steps() {
        sb.step().unwrap();
        let s = sb.current_sample();
        s.row_into(&mut row);
        assert_eq!(row.len(), header.len());
        let tip_scale = row[col("tip_x_m")].abs();
        worst[0] = worst[0].max(row[col("tip_z_m")].abs() / tip_scale);
        worst[1] = worst[1].max(row[col("tip_twist_rad")].abs());
        let mb = row[col("base_moment_nm")];
        worst[2] = worst[2].max((row[col("base_moment_z_nm")] - mb).abs() / mb.abs().max(1e-12));
    }
    sb.finish().unwrap();
    assert!(
        worst[0] < 1e-9 && worst[1] < 1e-9 && worst[2] < 1e-9,
        "{worst:?}"
    );
    let c = &sb.data.obs.collisions;
    assert!(!c.is_empty());
    for c in c {
        assert!(
            (c.peak_von_mises - c.peak_stress).abs() < 1e-6 * c.peak_stress,
            "{} vs {}",
            c.peak_von_mises,
            c.peak_stress
        );
    }
}
