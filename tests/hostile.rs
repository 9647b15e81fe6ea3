//! Hostile inputs, table-driven: each bad scene, wing file or flag is refused (or stopped at run
//! time) with a message naming its field, never a panic; the inputs that must still run do.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::process::Command;
use wingstrike::fe::WingParams;
use wingstrike::sandbox::run::Sandbox;
use wingstrike::sandbox::scene::Scene;

const STEM: &str = include_str!("../scenes/single-stem.toml");
const LEAF_BLOCK: &str = r#"
[[leaf]]
length_m = 2.0e-3
width_m = 1.5e-3
thickness_m = 0.05e-3
density_kg_m3 = 500.0
yaw_deg = 100.0
tilt_deg = 90.0
position_m = [4.5301e-03, -1.0e-3, -7.9878e-04]
petiole_stiffness_nm_per_rad = 3.6e-9
petiole_damping_nms_per_rad = 2.0e-13
"#;
const SHAPE_BLOCK: &str = r#"
[[shape]]
kind = "cylinder"
position_m = [2.697e-3, 0.0, -4.233e-3]
half_height_m = 2.0e-3
radius_m = 0.2e-3
rotation_deg = [0.0, 0.0, 0.0]
"#;

/// single-stem with `from` replaced by `to` (which must occur), and `extra` appended.
/// Single-stem with a valid meadow around it, `from` replaced by `to` in the meadow.
fn meadow(from: &str, to: &str) -> String {
    let m = "[meadow]\nseed = 3\nx_range_m = [-0.05, 0.05]\nz_range_m = [-0.05, 0.05]\nbase_y_m = -5.0e-3\ndensity_per_m2 = 5000.0\nlayout = \"uniform\"\nclear_radius_m = 8.0e-3\nheight_m = 10.0e-3\nradius_m = 0.1e-3\nyoungs_modulus_pa = 0.1e9\ndensity_kg_m3 = 800.0\n";
    assert!(m.contains(from), "`{from}` is not in the meadow");
    format!("{STEM}\n{}", m.replacen(from, to, 1))
}

fn mutate(from: &str, to: &str, extra: &str) -> String {
    assert!(STEM.contains(from), "`{from}` is not in single-stem.toml");
    format!("{}{extra}", STEM.replacen(from, to, 1))
}

/// The scene is refused, by parsing or by building its world, naming `needle`; no panic.
fn refused(text: &str, needle: &str) -> Result<(), String> {
    let r = catch_unwind(AssertUnwindSafe(|| {
        Scene::from_str_named(text, "hostile.toml").and_then(|s| Sandbox::new(s).map(|_| ()))
    }));
    match r {
        Err(_) => Err(format!("panicked (expected `{needle}`)")),
        Ok(Ok(())) => Err(format!("accepted (expected `{needle}`)")),
        Ok(Err(e)) => {
            let m = e.to_string();
            if m.contains("hostile.toml") && m.to_lowercase().contains(&needle.to_lowercase()) {
                Ok(())
            } else {
                Err(format!(
                    "message `{m}` does not name the file and `{needle}`"
                ))
            }
        }
    }
}

#[test]
fn hostile_scenes_are_refused_naming_the_field() {
    let rate = |r: &str| {
        mutate(
            "kind = \"sinusoidal\"",
            &format!("kind = \"constant-rate\"\nrate_rad_per_s = {r}"),
            "",
        )
        .replace("amplitude_deg = 60.0\n", "")
        .replace("frequency_hz = 150.0\n", "")
    };
    let kin = |line: &str| {
        mutate(
            "frequency_hz = 150.0",
            &format!("frequency_hz = 150.0\n{line}"),
            "",
        )
    };
    let leaf = |from: &str, to: &str| format!("{STEM}{}", LEAF_BLOCK.replacen(from, to, 1));
    let shape = |from: &str, to: &str| format!("{STEM}{}", SHAPE_BLOCK.replacen(from, to, 1));
    let cases: Vec<(String, &str)> = vec![
        // kinematics
        (kin("phase_deg = nan"), "phase_deg"),
        (kin("phase_deg = 1e308"), "phase_deg"),
        (kin("offset_deg = inf"), "offset_deg"),
        (kin("start_angle_deg = -inf"), "start_angle_deg"),
        (mutate("amplitude_deg = 60.0", "amplitude_deg = 1e308", ""), "amplitude_deg"),
        (mutate("amplitude_deg = 60.0", "amplitude_deg = 0.0", ""), "amplitude_deg"),
        (mutate("amplitude_deg = 60.0", "amplitude_deg = nan", ""), "amplitude_deg"),
        (mutate("frequency_hz = 150.0", "frequency_hz = -1.0", ""), "frequency_hz"),
        (mutate("frequency_hz = 150.0", "frequency_hz = 1e9", ""), "frequency_hz"),
        (mutate("stroke_axis = [0.0, 1.0, 0.0]", "stroke_axis = [0.0, 0.0, 0.0]", ""), "stroke_axis"),
        (mutate("stroke_axis = [0.0, 1.0, 0.0]", "stroke_axis = [nan, 1.0, 0.0]", ""), "stroke_axis"),
        (mutate("stroke_axis = [0.0, 1.0, 0.0]", "stroke_axis = [1.0, 0.0, 0.0]", ""), "perpendicular"),
        (rate("1e100"), "rate_rad_per_s"),
        (rate("0.0"), "rate_rad_per_s"),
        (rate("nan"), "rate_rad_per_s"),
        (kin("file = \"x.csv\""), "kinematics.file"),
        (kin("ramp_s = 1.0"), "ramp_s"),
        (mutate("kind = \"sinusoidal\"", "kind = \"table\"", ""), "kinematics.file"),
        // stems
        (mutate("height_m = 10.0e-3", "height_m = 1e308", ""), "height_m"),
        (mutate("height_m = 10.0e-3", "height_m = -1.0", ""), "height_m"),
        (mutate("radius_m = 0.1e-3", "radius_m = 1e-308", ""), "radius_m"),
        (mutate("radius_m = 0.1e-3", "radius_m = 1.0e-3", ""), "thick"),
        (mutate("youngs_modulus_pa = 0.1e9", "youngs_modulus_pa = 0.0", ""), "youngs_modulus_pa"),
        (mutate("density_kg_m3 = 800.0", "density_kg_m3 = inf", ""), "density_kg_m3"),
        (mutate("links = 10", "links = 0", ""), "links"),
        (mutate("links = 10", "links = 100000", ""), "allow_large"),
        (mutate("damping_ratio = 0.05", "damping_ratio = -1.0", ""), "damping_ratio"),
        (mutate("base_m = [3.182e-3", "base_m = [1e300", ""), "base_m"),
        // contact
        (mutate("normal_stiffness_n_per_m2 = 1.0e7", "normal_stiffness_n_per_m2 = 0.0", ""), "normal_stiffness"),
        (mutate("normal_stiffness_n_per_m2 = 1.0e7", "normal_stiffness_n_per_m2 = 1e308", ""), "normal_stiffness"),
        (mutate("normal_stiffness_n_per_m2 = 1.0e7", "normal_stiffness_n_per_m2 = 1e10", ""), "time.dt_s"),
        (mutate("normal_stiffness_n_per_m2 = 1.0e7", "normal_stiffness_n_per_m = 200.0", ""), "normal_stiffness_n_per_m2"),
        (mutate("restitution = 0.9", "normal_damping_ns_per_m2 = 1e308", ""), "normal_damping"),
        (mutate("restitution = 0.9", "restitution = 2.0", ""), "restitution"),
        (mutate("restitution = 0.9", "restitution = 0.9\nnormal_damping_ns_per_m2 = 1.0", ""), "contact"),
        (mutate("restitution = 0.9", "normal_damping_ns_per_m = 2.0e-5", ""), "line law"),
        (mutate("friction = 0.3", "friction = 1e308", ""), "friction"),
        (mutate("friction = 0.3", "friction = 1000.0", ""), "friction"),
        (mutate("friction = 0.3", "friction = -0.1", ""), "friction"),
        (mutate("friction = 0.3", "frictoin = 0.3", ""), "frictoin"),
        (mutate("friction = 0.3", "friction = 0.3\nstrike_gap_s = -1.0", ""), "strike_gap_s"),
        // time
        (mutate("dt_s = 1.0e-6", "dt_s = 0.0", ""), "dt_s"),
        (mutate("dt_s = 1.0e-6", "dt_s = 1e-2", ""), "dt_s"),
        (mutate("dt_s = 1.0e-6", "dt_s = \"fast\"", ""), "dt_s"),
        (mutate("fe_substeps = 2", "fe_substeps = 0", ""), "fe_substeps"),
        (mutate("fe_substeps = 2", "fe_substeps = 1000000", ""), "fe_substeps"),
        (mutate("duration_wingbeats = 1.0", "duration_wingbeats = 1e-9", ""), "duration_wingbeats"),
        (mutate("duration_wingbeats = 1.0", "duration_wingbeats = 1e9", ""), "duration_wingbeats"),
        (mutate("duration_wingbeats = 1.0", "duration_s = 1e-9", ""), "shorter than one coupled step"),
        (mutate("duration_wingbeats = 1.0", "duration_wingbeats = 1.0\nduration_s = 1.0", ""), "time"),
        (mutate("fe_substeps = 2", "fe_substeps = 2\nsolver_iterations = 0", ""), "solver_iterations"),
        (mutate("every = 5", "every = 0", ""), "record.every"),
        (mutate("every = 5", "every = 5\nmax_samples = 1", ""), "record.max_samples"),
        (mutate("every = 5", "every = 5\nmax_strike_histories = 100000000", ""), "record.max_strike_histories"),
        // wing and body
        (mutate("theta_c_deg = 10.0", "theta_c_deg = 0.0", ""), "theta_c_deg"),
        (mutate("theta_c_deg = 10.0", "theta_c_deg = 1e308", ""), "theta_c_deg"),
        (mutate("theta_c_deg = 10.0", "theta_c_deg = 10.0\nelements = 1", ""), "elements"),
        (mutate("theta_c_deg = 10.0", "theta_c_deg = 10.0\nelements = 1000000000", ""), "elements"),
        (mutate("theta_c_deg = 10.0", "theta_c_deg = 10.0\ndamping_ratio = 1.5", ""), "damping_ratio"),
        (mutate("theta_c_deg = 10.0", "theta_c_deg = 10.0\nmembrane_chord_m = -1.0", ""), "membrane_chord_m"),
        (mutate("theta_c_deg = 10.0", "theta_c_deg = 10.0\nspan_direction_at_zero = [0.0, 1.0, 0.0]", ""), "perpendicular"),
        (mutate("preset = \"yellowjacket-dried\"", "preset = \"dragonfly\"", ""), "preset"),
        (mutate("preset = \"yellowjacket-dried\"", "file = \"/nonexistent/wing.toml\"", ""), "wing"),
        (mutate("kind = \"fixed\"", "kind = \"free\"", ""), "body.mass_kg"),
        (mutate("kind = \"fixed\"", "kind = \"free\"\nmass_kg = 1e308\ninertia_kg_m2 = 2e-10", ""), "body.mass_kg"),
        (mutate("kind = \"fixed\"", "kind = \"free\"\nmass_kg = 1e-4\ninertia_kg_m2 = nan", ""), "inertia_kg_m2"),
        // leaves and shapes
        (leaf("yaw_deg = 100.0", "yaw_deg = nan"), "yaw_deg"),
        (leaf("tilt_deg = 90.0", "tilt_deg = inf"), "tilt_deg"),
        (leaf("density_kg_m3 = 500.0", "density_kg_m3 = 1e-308"), "density_kg_m3"),
        (leaf("thickness_m = 0.05e-3", "thickness_m = 0.0"), "thickness_m"),
        (leaf("petiole_damping_nms_per_rad = 2.0e-13", "petiole_damping_nms_per_rad = inf"), "petiole_damping"),
        (leaf("position_m = [4.5301e-03, -1.0e-3, -7.9878e-04]", ""), "stem"),
        (shape("radius_m = 0.2e-3", "radius_m = 1e308"), "radius_m"),
        (shape("position_m = [2.697e-3, 0.0, -4.233e-3]", "position_m = [0.0, 0.0, 0.0]").replace("radius_m = 0.2e-3", "radius_m = 5.0"), "overlaps the wing"),
        (shape("rotation_deg = [0.0, 0.0, 0.0]", "rotation_deg = [nan, 0.0, 0.0]"), "rotation_deg"),
        (shape("kind = \"cylinder\"", "kind = \"torus\""), "kind"),
        (format!("{STEM}\n[random_stems]\ncount = 1000000000000\nseed = 1\nradial_min_m = 0.008\nradial_max_m = 0.06\nangle_min_deg = -60.0\nangle_max_deg = 60.0\nbase_y_m = -5e-3\nheight_m = 10e-3\nradius_m = 0.1e-3\nyoungs_modulus_pa = 0.1e9\ndensity_kg_m3 = 800.0\n"), "random_stems.count"),
        // meadows, flight and activity
        (meadow("density_per_m2 = 5000.0", "density_per_m2 = -1.0"), "meadow.density_per_m2"),
        (meadow("density_per_m2 = 5000.0", "density_per_m2 = 1e9"), "meadow.density_per_m2"),
        (meadow("layout = \"uniform\"", "layout = \"clustered\""), "clusters_per_m2"),
        (meadow("height_m = 10.0e-3", "height_m = { kind = \"uniform\", min = 12.0e-3, max = 8.0e-3 }"), "meadow.height_m"),
        (meadow("height_m = 10.0e-3", "height_m = { kind = \"normal\", mean = 20.0e-3, sd = 1e-3, min = 8.0e-3, max = 12.0e-3 }"), "meadow.height_m.mean"),
        (meadow("radius_m = 0.1e-3", "radius_m = { kind = \"lognormal\", median = 0.1e-3, sigma = 0.2 }"), "meadow"),
        (meadow("radius_m = 0.1e-3", "radius_m = nan"), "meadow.radius_m"),
        (meadow("x_range_m = [-0.05, 0.05]", "x_range_m = [0.05, -0.05]"), "meadow.x_range_m"),
        (format!("{STEM}\n[flight]\nkind = \"constant-velocity\"\nvelocity_m_s = [1e308, 0.0, 0.0]\n"), "flight.velocity_m_s[0]"),
        (format!("{STEM}\n[flight]\nkind = \"table\"\ntable_t_s = [0.0, 0.0]\ntable_position_m = [[0.0, 0.0, 0.0], [0.01, 0.0, 0.0]]\n"), "flight.table_t_s[1]"),
        (format!("{STEM}\n[flight]\nkind = \"table\"\ntable_t_s = [0.0, 0.01]\ntable_position_m = [[0.0, 0.0, 0.0]]\n"), "flight.table_position_m"),
        (format!("{STEM}\n[flight]\nkind = \"free\"\n"), "flight.mass_kg"),
        (format!("{STEM}\n[flight]\nkind = \"free\"\nmass_kg = 1e-4\ncruise_speed_m_s = 1.0\n"), "flight.velocity_m_s"),
        (format!("{STEM}\n[flight]\nkind = \"warp\"\n"), "kind"),
        (format!("{STEM}\n[activity]\nwake_margin_m = 0.0\n"), "activity.wake_margin_m"),
        (format!("{STEM}\n[activity]\nsleep_energy_fraction = 2.0\n"), "activity.sleep_energy_fraction"),
        (format!("{STEM}\n[activity]\nsleep = true\n"), "sleep"),
        // names that become file names, and broken files
        (mutate("name = \"single-stem\"", "name = \"../../escape\"", ""), "name"),
        (mutate("name = \"single-stem\"", &format!("name = \"{}\"", "a".repeat(300)), ""), "name"),
        (mutate("name = \"single-stem\"", "name = \"\"", ""), "name"),
        (format!("{STEM}\n[contact]\nfriction = 0.1\n"), "contact"),
        ("".to_string(), "name"),
        ("\u{0}\u{1}\u{2}garbage = = =".to_string(), "hostile.toml"),
    ];
    let n = cases.len();
    let failures: Vec<String> = cases
        .iter()
        .enumerate()
        .filter_map(|(i, (text, needle))| {
            refused(text, needle)
                .err()
                .map(|e| format!("case {i}: {e}"))
        })
        .collect();
    assert!(
        failures.is_empty(),
        "{} of {n} cases:\n{}",
        failures.len(),
        failures.join("\n")
    );
    assert!(n >= 60, "{n} cases");
}

/// Inputs at the edges that must still run the same physics: a stroke axis of any scale is a
/// direction (1e200 once gave no collisions at all).
#[test]
fn a_stroke_axis_of_any_scale_is_the_same_direction() {
    let a = Scene::from_str_named(
        &mutate(
            "stroke_axis = [0.0, 1.0, 0.0]",
            "stroke_axis = [0.0, 1e200, 0.0]",
            "",
        ),
        "a.toml",
    )
    .unwrap();
    let b = Scene::from_str_named(STEM, "b.toml").unwrap();
    assert_eq!(a.kinematics.stroke_axis, b.kinematics.stroke_axis);
}

/// A valid wing file (shared with the CLI tests).
const WING: &str = include_str!("data/wing.toml");

#[test]
fn hostile_wing_files_are_refused_naming_the_field() {
    let cases = [
        // the rate-dependent hinge options
        (
            "theta_c_deg = 19.1",
            "theta_c_deg = 19.1\ndamping_nms_per_rad = -1e-9",
            "hinge.damping_nms_per_rad",
        ),
        (
            "theta_c_deg = 19.1",
            "theta_c_deg = 19.1\ndamping_nms_per_rad = 1e-9\ndamping_ratio = 0.1",
            "hinge.damping_ratio",
        ),
        (
            "theta_c_deg = 19.1",
            "theta_c_deg = 19.1\ndamping_ratio = nan",
            "hinge.damping_ratio",
        ),
        (
            "theta_c_deg = 19.1",
            "theta_c_deg = 19.1\nsnap_fraction = 1.5",
            "hinge.snap_fraction",
        ),
        (
            "density_kg_m3 = 1000.0",
            "density_kg_m3 = 1e308",
            "density_kg_m3",
        ),
        (
            "youngs_modulus_pa = 1.403e9",
            "youngs_modulus_pa = 0.0",
            "youngs_modulus_pa",
        ),
        (
            "youngs_modulus_pa = 1.403e9",
            "youngs_modulus_pa = 1e300",
            "youngs_modulus_pa",
        ),
        ("length_m = 2.85e-3", "length_m = -1.0", "length_m"),
        ("diameter_m = 100e-6", "diameter_m = nan", "diameter_m"),
        (
            "k_t_nm_per_rad = 7.0e-6",
            "k_t_nm_per_rad = 0.0",
            "k_t_nm_per_rad",
        ),
        (
            "k_t_nm_per_rad = 7.0e-6",
            "k_t_nm_per_rad = 1e-40",
            "k_t_nm_per_rad",
        ),
        ("alpha = 0.11", "alpha = 2.0", "alpha"),
        ("theta_c_deg = 19.1", "theta_c_deg = 0.0", "theta_c_deg"),
        ("theta_c_deg = 19.1", "theta_c_deg = 1e15", "theta_c_deg"),
        ("elements = 40", "elements = 0", "elements"),
        ("elements = 40", "elements = 1000000000", "elements"),
        ("elements = 40", "elemnts = 40", "elemnts"),
        ("alpha = 0.11", "alpha = 1.5", "hinge.alpha"),
        ("alpha = 0.11", "alpha = 0.0", "hinge.alpha"),
        ("theta_c_deg = 19.1", "theta_c_deg = -3", "theta_c_deg"),
        (
            "density_kg_m3 = 1000.0",
            "density_kg_m3 = 1000.0\ncolour = \"red\"",
            "colour",
        ),
        ("[hinge]", "[hinge\n", "hostile-wing.toml"),
    ];
    for (from, to, needle) in cases {
        let text = WING.replacen(from, to, 1);
        let r = catch_unwind(|| WingParams::from_toml_str(&text, "hostile-wing.toml"));
        let e = r
            .unwrap_or_else(|_| panic!("{to}: panicked"))
            .expect_err(to)
            .to_string();
        assert!(
            e.contains("hostile-wing.toml") && e.contains(needle),
            "{to}: {e}"
        );
    }
}

#[test]
fn hostile_flags_are_refused_naming_the_flag() {
    let cases: [(&[&str], &str); 8] = [
        (
            &["pulse", "--case", "buckle", "--td-frac", "1e-300"],
            "--td-frac",
        ),
        (
            &["pulse", "--case", "buckle", "--td-frac", "nan"],
            "--td-frac",
        ),
        (
            &[
                "pulse",
                "--case",
                "buckle",
                "--td-frac",
                "0.02",
                "--steps",
                "1000000000",
            ],
            "--steps",
        ),
        (
            &[
                "pulse",
                "--case",
                "buckle",
                "--td-frac",
                "0.02",
                "--theta-c-deg",
                "-5",
            ],
            "theta_c_deg",
        ),
        (&["modal", "--modes", "1000000000"], "--modes"),
        (&["modal", "--modes", "0"], "--modes"),
        (
            &[
                "static",
                "--test",
                "trimmed",
                "--load-cell-x",
                "2e-3",
                "--step-deg",
                "1e-9",
            ],
            "--step-deg",
        ),
        (
            &["pulse", "--case", "bucket", "--td-frac", "0.02"],
            "bucket",
        ),
    ];
    for (args, needle) in cases {
        let o = Command::new(env!("CARGO_BIN_EXE_wingstrike"))
            .args(args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?} should fail");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert!(
            err.contains(needle),
            "{args:?}: `{err}` should name {needle}"
        );
    }
}

/// The numbers of a scene's text: (start, end) byte ranges of every numeric literal after `=`
/// or inside an array.
fn numbers(text: &str) -> Vec<(usize, usize)> {
    let mut out = vec![];
    for (start, line) in text.split_inclusive('\n').scan(0, |off, l| {
        let s = *off;
        *off += l.len();
        Some((s, l))
    }) {
        let code = line.split('#').next().unwrap();
        let Some(eq) = code.find('=') else { continue };
        if code[eq + 1..].trim_start().starts_with('"') {
            continue;
        }
        let b = code.as_bytes();
        let mut i = eq + 1;
        while i < code.len() {
            let c = b[i] as char;
            let starts = c.is_ascii_digit()
                || ((c == '-' || c == '.') && b.get(i + 1).is_some_and(|d| d.is_ascii_digit()));
            if starts {
                let j = (i..code.len())
                    .find(|&k| {
                        !matches!(b[k] as char, '0'..='9' | '.' | 'e' | 'E' | '-' | '+' | '_')
                    })
                    .unwrap_or(code.len());
                out.push((start + i, start + j));
                i = j;
            } else {
                i += 1;
            }
        }
    }
    out
}

fn toml_number(v: f64) -> String {
    if v.is_nan() {
        "nan".into()
    } else if v.is_infinite() {
        if v > 0.0 {
            "inf".into()
        } else {
            "-inf".into()
        }
    } else {
        format!("{v:e}")
    }
}

/// Every number of a serialised summary is a number: no `null` (a NaN) anywhere.
fn assert_no_null(json: &str, what: &str) {
    assert!(!json.contains("null"), "{what}: {json}");
}

mod mutation {
    use super::*;
    use proptest::prelude::*;

    const SCENES: [&str; 4] = [
        include_str!("../scenes/single-stem.toml"),
        include_str!("../scenes/rigid-post.toml"),
        include_str!("../scenes/leaf.toml"),
        include_str!("../scenes/meadow.toml"),
    ];

    fn value() -> impl Strategy<Value = f64> {
        prop_oneof![
            Just(f64::NAN),
            Just(f64::INFINITY),
            Just(f64::NEG_INFINITY),
            Just(0.0),
            Just(-0.0),
            Just(1e308),
            Just(-1e308),
            Just(1e-308),
            Just(f64::MIN_POSITIVE / 4.0),
            -1e3..1e3f64,
            -1.0..1.0f64,
            any::<f64>(),
        ]
    }

    proptest! {
        // a fixed seed: CI runs the same 256 mutations every time (PROPTEST_CASES=N for more)
        #![proptest_config(ProptestConfig {
            cases: 256,
            failure_persistence: None,
            rng_seed: proptest::test_runner::RngSeed::Fixed(0x5749_4e47),
            ..ProptestConfig::default()
        })]
        /// One number of a shipped scene replaced by a random finite, non-finite or extreme
        /// value: never a panic; either a refusal naming the file, or a run (cut to 30 coupled
        /// steps) whose summary is all numbers, or a run-time error naming the file.
        #[test]
        fn a_mutated_scene_is_refused_or_runs_to_finite_numbers(
            scene in 0..SCENES.len(),
            which in any::<prop::sample::Index>(),
            v in value(),
        ) {
            let text = SCENES[scene];
            let spots = numbers(text);
            let (a, b) = spots[which.index(spots.len())];
            let mutated = format!("{}{}{}", &text[..a], toml_number(v), &text[b..]);
            let r = catch_unwind(AssertUnwindSafe(|| -> Result<Option<String>, String> {
                let mut sc = match Scene::from_str_named(&mutated, "mutated.toml") {
                    Ok(s) => s,
                    Err(e) => return Err(e.to_string()),
                };
                sc.time.duration_wingbeats = None;
                sc.time.duration_s = Some(30.0 * sc.time.dt_s);
                let mut sb = Sandbox::new(sc).map_err(|e| e.to_string())?;
                for _ in 0..30 {
                    sb.step().map_err(|e| e.to_string())?;
                }
                sb.finish().map_err(|e| e.to_string())?;
                Ok(Some(serde_json::to_string(&sb.summary()).unwrap()))
            }));
            let what = format!("{} = {v:e}", &text[a..b]);
            match r {
                Err(_) => prop_assert!(false, "{what}: panicked"),
                Ok(Err(e)) => prop_assert!(e.contains("mutated.toml"), "{what}: `{e}` does not name the file"),
                Ok(Ok(Some(json))) => assert_no_null(&json, &what),
                Ok(Ok(None)) => {}
            }
        }

        /// Arbitrary bytes and arbitrary TOML trees are refused cleanly by the scene and wing
        /// parsers (the fuzz harness in stable Rust).
        #[test]
        fn arbitrary_text_is_refused_without_a_panic(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
            let text = String::from_utf8_lossy(&bytes);
            let r = catch_unwind(|| {
                let _ = Scene::from_str_named(&text, "fuzz.toml");
                let _ = WingParams::from_toml_str(&text, "fuzz-wing.toml");
            });
            prop_assert!(r.is_ok());
        }

        #[test]
        fn arbitrary_toml_trees_are_refused_without_a_panic(
            keys in prop::collection::vec("(name|wing|body|kinematics|stem|leaf|shape|contact|time|record|kind|dt_s|links|elements|preset|case)", 1..8),
            vals in prop::collection::vec(prop_oneof![
                Just("1".to_string()), Just("-1".to_string()), Just("nan".to_string()),
                Just("\"x\"".to_string()), Just("[1, 2]".to_string()), Just("{ a = 1 }".to_string()),
                Just("true".to_string()), Just("1e400".to_string()),
            ], 1..8),
        ) {
            let mut text = String::new();
            for (k, v) in keys.iter().zip(vals.iter().cycle()) {
                text.push_str(&format!("{k} = {v}\n"));
            }
            let r = catch_unwind(|| {
                let _ = Scene::from_str_named(&text, "tree.toml");
                let _ = WingParams::from_toml_str(&text, "tree-wing.toml");
            });
            prop_assert!(r.is_ok());
        }
    }
}

#[test]
fn the_number_scanner_finds_every_number_of_a_scene() {
    let n = numbers(STEM);
    let found: Vec<&str> = n.iter().map(|(a, b)| &STEM[*a..*b]).collect();
    assert!(
        found.contains(&"10.0e-3") && found.contains(&"-5.0e-3") && found.contains(&"10"),
        "{found:?}"
    );
    assert!(found.len() >= 20, "{found:?}");
}
