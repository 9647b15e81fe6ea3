//! Failures keep their structure: a Newton failure, a divergence, an energy balance out of
//! bounds and a malformed file each arrive as their own variant with their numbers, under a
//! context that names the scene, and say source, field and reason apart.

use wingstrike::error::Station;
use wingstrike::fe::formulation::{self, Deflection, FormulationSpec, LoadDirection, PointForce};
use wingstrike::fe::{WingCase, WingParams};
use wingstrike::sandbox::scene::Scene;
use wingstrike::sandbox::summary::run_scene;
use wingstrike::Error;

/// The large-deflection wing under a tip force it cannot follow in one step (1 N on a vein
/// that carries mN, in one 1 ms step): the step halves six times, then gives up with the time
/// it stood at, its iterations and its residual.
#[test]
fn a_newton_failure_says_when_how_often_and_how_far() {
    let wing = WingParams::yellowjacket_dried();
    let h = 1e-3;
    let spec = FormulationSpec::new(&wing, WingCase::Buckle, h);
    let form = formulation::build(Deflection::Large, &wing, &spec).unwrap();
    let force = |t: f64| if t > 0.0 { -1.0 } else { 0.0 };
    let mut load = PointForce {
        point: form.mesh().point_at(form.mesh().length_m),
        direction: LoadDirection::Follower,
        force: &force,
    };
    let mut d = form
        .rest_state(formulation::RootPose::REST, &mut load)
        .unwrap();
    let mut failure = None;
    for _ in 0..20 {
        if let Err(e) = form.step(&mut d, &formulation::root_at_rest, &mut load) {
            failure = Some(e);
            break;
        }
    }
    let e = failure.expect("a 1 N follower load in 1 ms steps fails");
    match e.root() {
        Error::NewtonFailed {
            at: Station::Time(t),
            iterations,
            residual,
            scale,
            ..
        } => {
            assert!(*t > 0.0 && *t <= 20.0 * h, "t = {t}");
            assert!(*iterations > 0);
            assert!(
                residual.is_finite() && *residual > 1e-7 * scale,
                "{residual} of {scale}"
            );
        }
        Error::Diverged { t_s, what, .. } => {
            assert!(*t_s > 0.0 && !what.is_empty());
        }
        other => panic!("not a Newton failure nor a divergence: {other:?}"),
    }
    assert!(matches!(e.kind(), "newton_failed" | "diverged"));
}

/// The energy-balance failure is its own variant inside the scene's context: the source is
/// the scene, the field the step to reduce, the error its fraction.
#[test]
fn an_energy_balance_failure_carries_its_fraction_and_the_field_to_change() {
    let text = std::fs::read_to_string("scenes/single-stem.toml")
        .unwrap()
        .replace("friction = 0.3", "friction = 10.0");
    let sc = Scene::from_str_named(&text, "sticky.toml").unwrap();
    let e = run_scene(sc, &mut |_, _| {}).err().expect("fails");
    match e.root() {
        Error::EnergyBalance { error, limit, .. } => assert!(error.abs() > *limit, "{error}"),
        other => panic!("{other:?}"),
    }
    assert_eq!(e.source_name().as_deref(), Some("sticky.toml"));
    assert_eq!(e.field().as_deref(), Some("time.dt_s"));
    assert_eq!(e.kind(), "energy_balance");
    assert!(e
        .to_string()
        .starts_with("sticky.toml: the run ended with its coupling energy"));
}

/// A TOML file that does not fit its schema names the table and key the parser stopped at.
#[test]
fn a_schema_error_names_the_table_and_key() {
    let stem = std::fs::read_to_string("scenes/single-stem.toml").unwrap();
    for (from, to, field) in [
        ("friction = 0.3", "frictoin = 0.3", "contact.frictoin"),
        ("friction = 0.3", "friction = \"high\"", "contact.friction"),
    ] {
        assert!(stem.contains(from));
        let text = stem.replacen(from, to, 1);
        let e = Scene::from_str_named(&text, "typo.toml").expect_err("refused");
        assert_eq!(e.source_name().as_deref(), Some("typo.toml"), "{e}");
        assert_eq!(e.field().as_deref(), Some(field), "{e}");
        assert!(e.to_string().contains("typo.toml"), "{e}");
    }
    let wing = "name = \"w\"\nelements = 100\n[beam1]\nlength_m = 1e-3\ndiametre_m = 1e-4\n";
    let e = WingParams::from_toml_str(wing, "w.toml").expect_err("refused");
    assert_eq!(e.field().as_deref(), Some("beam1.diametre_m"), "{e}");
    // text that is not TOML at all: the source and the parser's reason, no field
    let e = Scene::from_str_named("[[[", "junk.toml").expect_err("refused");
    assert_eq!(e.source_name().as_deref(), Some("junk.toml"));
    assert!(!e.reason().is_empty());
}

/// A context adds its source only where the inner error has none, and its field only where the
/// inner error names none; the message reads outermost first.
#[test]
fn a_context_keeps_the_inner_structure() {
    let inner = Error::invalid("wing.toml", "beam1.length_m", "must be positive");
    let e = inner.clone().within("scene.toml", Some("time.dt_s"));
    assert_eq!(e.source_name().as_deref(), Some("wing.toml"));
    assert_eq!(e.field().as_deref(), Some("beam1.length_m"));
    assert_eq!(e.reason(), "must be positive");
    assert_eq!(
        e.to_string(),
        "scene.toml: wing.toml: field `beam1.length_m`: must be positive"
    );
    let d = Error::Singular {
        what: "the stiffness".into(),
        row: Some(3),
    }
    .within("scene.toml", Some("wing.elements"));
    assert_eq!(d.source_name().as_deref(), Some("scene.toml"));
    assert_eq!(d.field().as_deref(), Some("wing.elements"));
    assert_eq!(d.kind(), "singular");
    assert_eq!(
        d.to_string(),
        "scene.toml: the stiffness is singular at row 3"
    );
}
