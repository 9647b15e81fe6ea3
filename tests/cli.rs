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

const GOOD: &str = r#"
name = "test-wing"
elements = 40
diameter_m = 100e-6
youngs_modulus_pa = 1.403e9
density_kg_m3 = 1000.0
[beam1]
length_m = 2.85e-3
[beam2]
length_m = 2.81e-3
diameter_m = 80e-6
[hinge]
k_t_nm_per_rad = 7.0e-6
alpha = 0.11
theta_c_deg = 19.1
"#;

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
    let cases: [(&str, &str, &str); 8] = [
        (
            "length_m = 2.85e-3\n[beam2]",
            "length_m = -2.85e-3\n[beam2]",
            "beam1.length_m",
        ),
        ("alpha = 0.11", "alpha = 1.5", "hinge.alpha"),
        ("alpha = 0.11", "alpha = 0.0", "hinge.alpha"),
        ("theta_c_deg = 19.1", "theta_c_deg = -3", "theta_c_deg"),
        ("elements = 40", "elements = 0", "elements"),
        (
            "density_kg_m3 = 1000.0",
            "density_kg_m3 = 1000.0\ncolour = \"red\"",
            "colour",
        ),
        (
            "youngs_modulus_pa = 1.403e9",
            "youngs_modulus_pa = 0.0",
            "youngs_modulus_pa",
        ),
        ("[hinge]", "[hinge\n", "wing.toml"),
    ];
    for (from, to, needle) in cases {
        let p = write_wing(d.path(), &GOOD.replace(from, to));
        assert_refused(
            &["pulse", "--case", "cb", "--td-frac", "0.02", "--wing", &p],
            needle,
        );
        // and the file is named
        let o = run(&["modal", "--wing", &p]);
        assert!(stderr(&o).contains("wing.toml"), "{}", stderr(&o));
    }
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
