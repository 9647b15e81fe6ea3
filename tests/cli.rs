//! The command line: outputs, and every bad input refused with a message, non-zero, no panic,
//! and no output left behind.

use std::process::{Command, Output};

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_wingstrike"))
        .args(args)
        .output()
        .expect("binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn assert_refused(args: &[&str], needle: &str) {
    let o = run(args);
    let err = stderr(&o);
    assert!(!o.status.success(), "{args:?} should fail");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    assert!(
        err.to_lowercase().contains(&needle.to_lowercase()),
        "{args:?}: message `{err}` should name `{needle}`"
    );
}

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

#[test]
fn pulse_json_has_the_documented_keys() {
    let o = run(&[
        "pulse",
        "--case",
        "buckle",
        "--td-frac",
        "0.02",
        "--theta-c-deg",
        "5",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for k in [
        "case",
        "td_frac",
        "theta_c_deg",
        "steps",
        "elements",
        "f_max",
        "angular_impulse",
        "peak_moment",
        "clamp_angular_impulse",
        "peak_clamp_moment",
        "peak_stress",
        "peak_stress_x",
        "peak_stress_t",
        "max_hinge_angle",
        "buckled_at_frac",
    ] {
        assert!(v.get(k).is_some(), "missing key {k}");
    }
    assert_eq!(v["case"], "buckle");
    assert!(v["buckled_at_frac"].as_f64().unwrap() > 0.0);
    let o = run(&["pulse", "--case", "cb", "--td-frac", "0.02", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["buckled_at_frac"].is_null());
}

#[test]
fn modal_json_lists_three_configurations() {
    let o = run(&["modal", "--elements", "40", "--modes", "3", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["elements"], 40);
    let names: Vec<&str> = v["configurations"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["homog", "intact", "buckled"]);
    for c in v["configurations"].as_array().unwrap() {
        assert_eq!(c["fe_hz"].as_array().unwrap().len(), 3);
        assert_eq!(c["exact_hz"].as_array().unwrap().len(), 3);
    }
}

#[test]
fn pulse_out_writes_series_and_stress_map() {
    let d = tmp();
    let out = d.path().join("run");
    let o = run(&[
        "pulse",
        "--case",
        "homog",
        "--td-frac",
        "0.02",
        "--steps",
        "100",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let ts = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    assert!(ts.starts_with("t_s,t_over_td,force_n,base_moment_nm"));
    assert_eq!(ts.lines().count(), 102);
    let map = std::fs::read_to_string(out.join("stress_map.csv")).unwrap();
    assert_eq!(map.lines().count(), 102);
    assert!(out.join("summary.json").exists());
}

#[test]
fn paper_writes_the_report_and_reproduction_table() {
    let d = tmp();
    let out = d.path().join("report");
    let o = run(&["paper", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("f1 costal break, intact") && text.contains("798 Hz"));
    for f in [
        "reproduction.csv",
        "frequencies.csv",
        "mode_shapes.csv",
        "frequency_convergence.csv",
        "dynamic_convergence.csv",
        "sweep.csv",
        "fig9_buckle_timeseries.csv",
        "fig9_cb_stress_map.csv",
        "report.md",
        "linear_pulse_vs_exact.csv",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    // no temporary files left behind
    assert!(std::fs::read_dir(&out).unwrap().all(|e| !e
        .unwrap()
        .file_name()
        .to_string_lossy()
        .ends_with(".tmp")));
}

#[test]
fn bad_cli_values_are_refused() {
    assert_refused(
        &["pulse", "--case", "homog", "--td-frac", "-0.02"],
        "td_frac",
    );
    assert_refused(&["pulse", "--case", "homog", "--td-frac", "0"], "td_frac");
    assert_refused(
        &[
            "pulse",
            "--case",
            "homog",
            "--td-frac",
            "0.02",
            "--steps",
            "0",
        ],
        "steps",
    );
    assert_refused(
        &[
            "pulse",
            "--case",
            "homog",
            "--td-frac",
            "0.02",
            "--elements",
            "0",
        ],
        "elements",
    );
    assert_refused(
        &[
            "pulse",
            "--case",
            "cb",
            "--td-frac",
            "0.02",
            "--elements",
            "1",
        ],
        "elements",
    );
    assert_refused(
        &["pulse", "--case", "wobbly", "--td-frac", "0.02"],
        "wobbly",
    );
    assert_refused(
        &[
            "pulse",
            "--case",
            "buckle",
            "--td-frac",
            "0.02",
            "--theta-c-deg",
            "-5",
        ],
        "theta_c",
    );
    assert_refused(&["modal", "--elements", "0"], "elements");
    // a load cell at the clamp: its force grows as 1/X² without bound
    assert_refused(
        &["static", "--test", "trimmed", "--load-cell-x", "1e-9"],
        "closer to the root than 1 %",
    );
    assert_refused(&["sweep", "--steps", "0"], "steps");
    assert_refused(&["paper", "--preset", "dragonfly"], "preset");
    assert_refused(
        &["view", "/nonexistent/run"],
        "/nonexistent/run/view_data.json",
    );
    assert_refused(
        &["run", "/nonexistent/scene.toml"],
        "/nonexistent/scene.toml",
    );
}

#[test]
fn bad_input_leaves_no_output_directory() {
    let d = tmp();
    let out = d.path().join("never");
    let o = run(&[
        "pulse",
        "--case",
        "homog",
        "--td-frac",
        "-1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(!out.exists(), "a refused run must not create its output");
}

fn write_wing(dir: &std::path::Path, text: &str) -> String {
    let p = dir.join("wing.toml");
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

/// A valid wing file.
const GOOD: &str = include_str!("data/wing.toml");

#[test]
fn wing_file_is_used_and_bad_wing_files_are_refused() {
    let d = tmp();
    let p = write_wing(d.path(), GOOD);
    let o = run(&[
        "modal",
        "--elements",
        "40",
        "--modes",
        "2",
        "--wing",
        &p,
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // every field's refusals are in tests/hostile.rs (through the library); here one bad file
    // through two subcommands, refused naming field and file
    let p = write_wing(
        d.path(),
        &GOOD.replace(
            "length_m = 2.85e-3\n[beam2]",
            "length_m = -2.85e-3\n[beam2]",
        ),
    );
    assert_refused(
        &["pulse", "--case", "cb", "--td-frac", "0.02", "--wing", &p],
        "beam1.length_m",
    );
    let o = run(&["modal", "--wing", &p]);
    assert!(stderr(&o).contains("wing.toml"), "{}", stderr(&o));
    assert_refused(
        &["modal", "--wing", "/nonexistent/wing.toml"],
        "/nonexistent/wing.toml",
    );
    let p = write_wing(d.path(), "\u{0}\u{1}binary");
    assert_refused(&["modal", "--wing", &p], "wing.toml");
}

#[test]
fn every_subcommand_has_help() {
    for sub in [
        "modal",
        "convergence",
        "pulse",
        "sweep",
        "static",
        "fit",
        "run",
        "compare",
        "view",
        "paper",
    ] {
        let o = run(&[sub, "--help"]);
        assert!(o.status.success(), "{sub} --help");
        assert!(String::from_utf8_lossy(&o.stdout).contains("Usage"));
    }
}

fn json_of(args: &[&str]) -> serde_json::Value {
    let o = run(args);
    assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    serde_json::from_slice(&o.stdout).expect("one JSON object")
}

#[test]
fn large_deflection_pulse_and_tip_load_report_the_large_quantities() {
    let v = json_of(&[
        "pulse",
        "--case",
        "cb",
        "--td-frac",
        "0.02",
        "--deflection",
        "large",
        "--json",
    ]);
    assert_eq!(v["deflection"], "large");
    assert!(v["tip_shortening_end"].as_f64().unwrap() > 0.0);
    assert!(v["newton_iterations_per_step"].as_f64().unwrap() >= 1.0);
    let t = json_of(&[
        "static",
        "--test",
        "tip-load",
        "--tip-force-n",
        "2e-4",
        "--case",
        "buckled",
        "--deflection",
        "large",
        "--json",
    ]);
    for key in [
        "tip_deflection_m",
        "tip_shortening_m",
        "tip_rotation_rad",
        "hinge_angle_rad",
        "base_moment_nm",
    ] {
        let fe = t[key].as_f64().unwrap();
        let ex = t["exact"][key].as_f64().unwrap();
        assert!(
            (fe - ex).abs() <= 1e-4 * ex.abs().max(1e-12),
            "{key}: FE {fe}, exact {ex}"
        );
    }
}

#[test]
fn large_deflection_inputs_are_refused_with_the_field() {
    assert_refused(&["clearance", "--radius-frac", "1.5"], "radius_frac");
    assert_refused(&["spinup", "--omega", "0"], "omega");
    assert_refused(&["spinup", "--time-step-s", "1e-12"], "time_step_s");
    assert_refused(
        &["spinup", "--t-end-s", "1e5", "--time-step-s", "1e-3"],
        "1e6 steps",
    );
    assert_refused(&["spinup", "--elements", "1"], "elements");
    assert_refused(&["clearance", "--friction", "-1"], "friction");
    assert_refused(&["clearance", "--theta-c-deg", "nan"], "theta_c_deg");
    assert_refused(&["clearance", "--time-step-s", "0"], "time_step_s");
    assert_refused(&["clearance", "--rate-rad-per-s", "1e-9"], "steps");
    assert_refused(
        &["static", "--test", "tip-load", "--case", "cb"],
        "tip_force_n",
    );
    assert_refused(
        &["static", "--test", "tip-load", "--tip-force-n", "1e-4"],
        "case",
    );
    assert_refused(
        &[
            "static",
            "--test",
            "intact",
            "--load-cell-x",
            "9e-3",
            "--deflection",
            "large",
        ],
        "load_cell_x",
    );
    assert_refused(&["static", "--test", "intact"], "load_cell_x");
    assert_refused(
        &["pulse", "--case", "cb", "--td-frac", "0.02", "--follower"],
        "follower",
    );
    assert_refused(
        &[
            "pulse",
            "--case",
            "cb",
            "--td-frac",
            "0.02",
            "--deflection",
            "large",
            "--hht-alpha",
            "0.5",
        ],
        "hht_alpha",
    );
    assert_refused(
        &[
            "pulse",
            "--case",
            "cb",
            "--td-frac",
            "0.02",
            "--deflection",
            "huge",
        ],
        "deflection",
    );
}

#[test]
fn wing_file_section_damping_and_deflection_fields() {
    let d = tmp();
    let base = "elements = 40\ndiameter_m = 100e-6\nyoungs_modulus_pa = 1.403e9\ndensity_kg_m3 = 1000.0\n[beam1]\nlength_m = 2.85e-3\n[beam2]\nlength_m = 2.81e-3\n[hinge]\nk_t_nm_per_rad = 7.0e-6\nalpha = 0.11\ntheta_c_deg = 19.1\n";
    let write = |name: &str, extra_top: &str, extra_beam2: &str| {
        let text = base
            .replacen("[beam1]", &format!("{extra_top}[beam1]"), 1)
            .replacen("[hinge]", &format!("{extra_beam2}[hinge]"), 1);
        let p = d.path().join(name);
        std::fs::write(&p, text).unwrap();
        p.display().to_string()
    };
    // deflection from the wing file; a hollow distal beam is softer than the solid one
    let large = write("large.toml", "deflection = \"large\"\n", "");
    let v = json_of(&[
        "pulse",
        "--case",
        "cb",
        "--td-frac",
        "0.02",
        "--wing",
        &large,
        "--json",
    ]);
    assert_eq!(v["deflection"], "large");
    let hollow = write(
        "hollow.toml",
        "",
        "area_m2 = 5.0e-9\nsecond_moment_m4 = 4.0e-18\n",
    );
    let solid = write("solid.toml", "", "");
    let tip = |w: &str| {
        json_of(&[
            "static",
            "--test",
            "tip-load",
            "--tip-force-n",
            "1e-5",
            "--case",
            "homog",
            "--wing",
            w,
            "--json",
        ])["tip_deflection_m"]
            .as_f64()
            .unwrap()
    };
    assert!(tip(&hollow) > tip(&solid));
    // bad values name the field
    let p = write("a.toml", "", "area_m2 = 5.0e-9\n");
    assert_refused(&["modal", "--wing", &p], "beam2.area_m2");
    let p = write("b.toml", "", "area_m2 = 5.0e-9\nsecond_moment_m4 = 1e-16\n");
    assert_refused(&["modal", "--wing", &p], "second_moment_m4");
    let p = write("c.toml", "damping_ratio = 1.5\n", "");
    assert_refused(&["modal", "--wing", &p], "damping_ratio");
    let p = write("d.toml", "deflection = \"medium\"\n", "");
    assert_refused(&["modal", "--wing", &p], "deflection");
}

#[test]
fn clearance_json_has_every_case() {
    let v = json_of(&[
        "clearance",
        "--theta-c-deg",
        "5",
        "--friction",
        "0",
        "--json",
    ]);
    let cases = v["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 3);
    for c in cases {
        for key in [
            "cleared",
            "clear_base_angle_deg",
            "contact_duration",
            "peak_stress",
            "peak_stress_x",
            "peak_moment",
            "angular_impulse",
            "max_hinge_angle",
            "buckled",
            "base_work",
        ] {
            assert!(!c[key].is_null(), "{key} missing in {c}");
        }
    }
}

/// stdout faults: a full device is an error naming stdout (non-zero, no panic); a reader that
/// goes away (`… | head -c 1`) is a quiet exit with 141, as a tool stopped by SIGPIPE.
#[test]
fn stdout_faults_exit_cleanly() {
    use std::io::Read;
    use std::process::Stdio;
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_wingstrike"))
        .args(["pulse", "--case", "buckle", "--td-frac", "0.02", "--json"])
        .stdout(full)
        .output()
        .unwrap();
    let err = stderr(&o);
    assert!(!o.status.success() && !err.contains("panicked"), "{err}");
    assert!(err.contains("cannot write to stdout"), "{err}");
    // far more than a pipe buffer (the paper report, 3 MB), read one byte and close
    let dir = tmp();
    let mut child = Command::new(env!("CARGO_BIN_EXE_wingstrike"))
        .args(["paper", "--json", "--out"])
        .arg(dir.path().join("s"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = [0u8; 1];
    child.stdout.take().unwrap().read_exact(&mut first).unwrap();
    let o = child.wait_with_output().unwrap();
    let err = stderr(&o);
    assert!(!err.contains("panicked"), "{err}");
    assert!(err.is_empty(), "quiet: {err}");
    assert_eq!(o.status.code(), Some(141), "{err}");
}

/// Output directories carry a manifest: `complete` after a run, `failed` (with the partial
/// results, summary status `failed`) after a run that stopped; `view` refuses an incomplete one.
#[test]
fn outputs_are_marked_complete_failed_or_incomplete() {
    let d = tmp();
    let read = |p: std::path::PathBuf| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
    };
    let ok = d.path().join("ok");
    let o = run(&[
        "run",
        "scenes/rigid-post.toml",
        "--out",
        ok.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let m = read(ok.join("manifest.json"));
    assert_eq!(m["status"], "complete");
    assert!(m["files"]
        .as_array()
        .unwrap()
        .iter()
        .any(|f| f == "summary.json"));
    // friction 10 on single-stem: the obstacles' explicit side cannot carry the friction's
    // stiffness, and the run ends far out of energy balance
    let text = std::fs::read_to_string("scenes/single-stem.toml")
        .unwrap()
        .replace("friction = 0.3", "friction = 10.0");
    let scene = d.path().join("sticky.toml");
    std::fs::write(&scene, text).unwrap();
    let bad = d.path().join("bad");
    let o = run(&[
        "run",
        scene.to_str().unwrap(),
        "--out",
        bad.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("sticky.toml"), "{}", stderr(&o));
    assert_eq!(read(bad.join("manifest.json"))["status"], "failed");
    let s = read(bad.join("summary.json"));
    assert_eq!(s["status"], "failed");
    assert!(
        s["error"].as_str().unwrap().contains("energy balance"),
        "{s}"
    );
    // a run killed while writing leaves the first manifest
    std::fs::write(
        ok.join("manifest.json"),
        r#"{"status": "incomplete", "wingstrike": "0", "files": []}"#,
    )
    .unwrap();
    let o = run(&["view", ok.to_str().unwrap()]);
    assert!(
        !o.status.success() && stderr(&o).contains("did not finish"),
        "{}",
        stderr(&o)
    );
}

/// The hinge-dissipation study: every (case, ζ_h, snap) row of each pulse, its CSV and figures,
/// the clearance rows without the snap; bad lists refused naming the flag, no output left.
#[test]
fn hinge_dissipation_writes_every_row_and_refuses_bad_lists() {
    let dir = tmp();
    let out = dir.path().join("hd");
    let o = run(&[
        "hinge-dissipation",
        "--damping-ratio",
        "0,0.5",
        "--snap-fraction",
        "0,1",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    // per T_d: homog, cb × 2 ζ, buckle × 2 ζ × 2 snaps
    assert_eq!(v["pulses"].as_array().unwrap().len(), 3 * 7);
    assert_eq!(v["clearance"].as_array().unwrap().len(), 5);
    for p in v["pulses"].as_array().unwrap() {
        assert!(p["energy_error"].as_f64().unwrap().abs() < 1e-6, "{p}");
    }
    for f in [
        "hinge_dissipation.json",
        "hinge_dissipation_pulses.csv",
        "hinge_dissipation_clearance.csv",
        "hinge_dissipation_pulses.png",
        "hinge_dissipation_clearance.svg",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let csv = std::fs::read_to_string(out.join("hinge_dissipation_pulses.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 3 * 7);
    let bad = dir.path().join("bad");
    for (args, needle) in [
        (vec!["--damping-ratio", "-1"], "--damping-ratio"),
        (vec!["--snap-fraction", "1.5"], "--snap-fraction"),
        (vec!["--theta-c-deg", "0"], "--theta-c-deg"),
    ] {
        let mut a = vec![
            "hinge-dissipation",
            "--no-clearance",
            "--out",
            bad.to_str().unwrap(),
        ];
        a.extend(args);
        assert_refused(&a, needle);
        assert!(!bad.exists(), "{a:?} left output behind");
    }
}
