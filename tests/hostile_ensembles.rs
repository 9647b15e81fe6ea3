//! The second hostile round (ensembles, shard records, tables, meadows): each input refused
//! naming its file and field, exit status 1, never a panic, an abort or a huge allocation.

use std::path::Path;
use std::process::{Command, Output};

fn wingstrike(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_wingstrike"))
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap()
}

/// Refused with exit status 1, a message containing every one of `words`, and no panic.
fn refused(o: &Output, words: &[&str]) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    for w in words {
        assert!(err.contains(w), "`{w}` not in: {err}");
    }
}

const PULSE: &str = r#"name = "h"
[base]
wing_preset = "yellowjacket-dried"
[base.pulse]
case = "buckle"
td_frac = 0.02
steps = 10
"#;

#[test]
fn ranges_and_grids_that_would_wrap_their_counts_are_refused() {
    let d = tempfile::tempdir().unwrap();
    for (i, range) in [
        "{ start = 0.01, stop = 0.02, step = 1e-300 }",
        "{ start = 0.01, stop = 0.02, step = 5e-324 }",
        "{ start = -1.7e308, stop = 1.7e308, step = 1e300 }",
    ]
    .iter()
    .enumerate()
    {
        let f = format!("r{i}.toml");
        let text = format!("{PULSE}[[axis]]\npath = \"pulse.td_frac\"\nrange = {range}\n");
        std::fs::write(d.path().join(&f), text).unwrap();
        refused(
            &wingstrike(d.path(), &["ensemble", &f, "--out", "o"]),
            &[&f, "range"],
        );
    }
    // four axes of 65536 values: 2^64 grid points, not "0 runs"
    let step = 2f64.powi(-24);
    let mut text = PULSE.to_string();
    for p in [
        "pulse.td_frac",
        "wing.hinge.theta_c_deg",
        "wing.beam1.diameter_m",
        "wing.beam2.diameter_m",
    ] {
        let start = 0.00390625;
        text += &format!(
            "[[axis]]\npath = \"{p}\"\nrange = {{ start = {start:e}, stop = {:e}, step = {step:e} }}\n",
            start + 65535.0 * step
        );
    }
    std::fs::write(d.path().join("big.toml"), text).unwrap();
    refused(
        &wingstrike(d.path(), &["ensemble", "big.toml", "--out", "o"]),
        &["big.toml", "draws", "over the limit"],
    );
    for (i, name) in ["\"x\\n$(touch pwned)\"", "\"\"", "\"a\\u0000b\""]
        .iter()
        .enumerate()
    {
        let f = format!("n{i}.toml");
        std::fs::write(d.path().join(&f), PULSE.replacen("\"h\"", name, 1)).unwrap();
        refused(
            &wingstrike(d.path(), &["ensemble", &f, "--out", "o"]),
            &[&f, "name"],
        );
    }
    assert!(!d.path().join("pwned").exists());
    std::fs::write(d.path().join("ok.toml"), PULSE).unwrap();
    refused(
        &wingstrike(
            d.path(),
            &[
                "ensemble",
                "ok.toml",
                "--out",
                "o",
                "--shard",
                "1/100000000000000",
            ],
        ),
        &["--shard", "over the limit"],
    );
}

/// A finished two-shard ensemble, then its shard.json and records edited by hand: merge refuses
/// each, naming the file.
#[test]
fn damaged_shard_files_are_refused_by_merge() {
    let d = tempfile::tempdir().unwrap();
    let text = format!("{PULSE}[[axis]]\npath = \"pulse.td_frac\"\nvalues = [0.01, 0.02, 0.05]\n");
    std::fs::write(d.path().join("e.toml"), text).unwrap();
    for k in ["1/2", "2/2"] {
        let o = wingstrike(
            d.path(),
            &["ensemble", "e.toml", "--out", "o", "--shard", k],
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let shard = d.path().join("o/shard-1-of-2/shard.json");
    let good = std::fs::read_to_string(&shard).unwrap();
    let record = d.path().join("o/shard-1-of-2/runs/00000000.json");
    let good_record = std::fs::read_to_string(&record).unwrap();
    let cases: Vec<(String, String, &str)> = vec![
        (
            good.replacen("\"shards\": 2", "\"shards\": 100000000000000", 1),
            good_record.clone(),
            "shards",
        ),
        (
            good.replacen("\"total_runs\": 3", "\"total_runs\": 1000000000000000", 1),
            good_record.clone(),
            "runs",
        ),
        (
            good.replacen("\"draws\": 1,", "\"draws\": 1000000000000000,", 1),
            good_record.clone(),
            "grid points",
        ),
        (
            good.clone(),
            good_record.replacen("\"status\": \"ok\"", "\"status\": \"bogus\"", 1),
            "status",
        ),
        (
            good.clone(),
            good_record.replacen("\"draw\": 0", "\"draw\": 2", 1),
            "draw",
        ),
    ];
    for (s, r, word) in cases {
        assert!(
            s != good || r != good_record,
            "edit of `{word}` did not apply"
        );
        std::fs::write(&shard, &s).unwrap();
        std::fs::write(&record, &r).unwrap();
        refused(&wingstrike(d.path(), &["merge", "o"]), &[word]);
        assert!(!d.path().join("o/results.csv").exists());
    }
    std::fs::write(&shard, &good).unwrap();
    std::fs::write(&record, &good_record).unwrap();
    let o = wingstrike(d.path(), &["merge", "o"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// Shards run against an edited wing file of the base scene do not merge.
#[test]
fn the_ensemble_identity_covers_the_files_its_base_names() {
    let d = tempfile::tempdir().unwrap();
    let wing = wingstrike::fe::WingParams::yellowjacket_dried()
        .to_toml()
        .unwrap();
    std::fs::write(d.path().join("w.toml"), &wing).unwrap();
    let scene = include_str!("../scenes/rigid-post.toml")
        .replace("preset = \"yellowjacket-dried\"", "file = \"w.toml\"")
        .replace("duration_wingbeats = 0.5", "duration_wingbeats = 0.02");
    assert!(scene.contains("file = \"w.toml\""));
    std::fs::write(d.path().join("s.toml"), scene).unwrap();
    std::fs::write(
        d.path().join("e.toml"),
        "name = \"id\"\n[base]\nscene = \"s.toml\"\n[[axis]]\npath = \"contact.friction\"\nvalues = [0.1, 0.2]\n",
    )
    .unwrap();
    let o = wingstrike(
        d.path(),
        &["ensemble", "e.toml", "--out", "o", "--shard", "1/2"],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::write(
        d.path().join("w.toml"),
        wing.replacen("[hinge]\n", "[hinge]\n# edited\n", 1),
    )
    .unwrap();
    let o = wingstrike(
        d.path(),
        &["ensemble", "e.toml", "--out", "o", "--shard", "2/2"],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    refused(
        &wingstrike(d.path(), &["merge", "o"]),
        &["another ensemble"],
    );
}

/// A table at /dev/zero is refused at its size limit, not read into memory; a table's angle out
/// of range is refused naming its row; a meadow with no stem or a billion clusters is refused.
#[test]
fn endless_tables_and_empty_or_huge_meadows_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let stem = include_str!("../scenes/single-stem.toml");
    let table = |file: &str| {
        stem.replace(
            "kind = \"sinusoidal\"\nstroke_axis = [0.0, 1.0, 0.0]\namplitude_deg = 60.0\nfrequency_hz = 150.0",
            &format!("kind = \"table\"\nstroke_axis = [0.0, 1.0, 0.0]\nfile = \"{file}\"\nfrequency_hz = 150.0"),
        )
    };
    assert!(table("x").contains("kind = \"table\""));
    std::fs::write(d.path().join("zero.toml"), table("/dev/zero")).unwrap();
    refused(
        &wingstrike(d.path(), &["run", "zero.toml"]),
        &["/dev/zero", "MiB"],
    );
    std::fs::write(
        d.path().join("big.csv"),
        "t_s,angle_rad\n0,0\n0.001,1e308\n1,0\n",
    )
    .unwrap();
    std::fs::write(d.path().join("angle.toml"), table("big.csv")).unwrap();
    refused(
        &wingstrike(d.path(), &["run", "angle.toml"]),
        &["big.csv", "row 3 angle_rad"],
    );
    let meadow = |extra: &str| {
        format!(
            "{stem}\n[meadow]\nseed = 3\nx_range_m = [0.01, 0.01]\nz_range_m = [0.01, 0.01]\nbase_y_m = -5.0e-3\ndensity_per_m2 = 5000.0\nclear_radius_m = 8.0e-3\nheight_m = 10.0e-3\nradius_m = 0.1e-3\nyoungs_modulus_pa = 0.1e9\ndensity_kg_m3 = 800.0\n{extra}"
        )
    };
    std::fs::write(
        d.path().join("empty.toml"),
        meadow("layout = \"uniform\"\n"),
    )
    .unwrap();
    refused(
        &wingstrike(d.path(), &["run", "empty.toml"]),
        &["empty.toml", "density_per_m2", "no stem"],
    );
    let huge =
        meadow("layout = \"clustered\"\nclusters_per_m2 = 1.0e8\ncluster_radius_m = 1.0e-3\n")
            .replace("x_range_m = [0.01, 0.01]", "x_range_m = [-100.0, 100.0]")
            .replace("z_range_m = [0.01, 0.01]", "z_range_m = [-100.0, 100.0]")
            .replace("density_per_m2 = 5000.0", "density_per_m2 = 100.0")
            .replace("[time]", "[time]\nallow_large = true");
    std::fs::write(d.path().join("huge.toml"), huge).unwrap();
    refused(
        &wingstrike(d.path(), &["run", "huge.toml"]),
        &["huge.toml", "clusters_per_m2", "more than"],
    );
}

/// The third round: an axis value that cannot be read as its field, an unreadable file an
/// axis names and integer bounds past ±9e15 are refused at load, naming the line; an ensemble
/// every run of which is refused leaves no directory behind; `--slurm-script` refuses a
/// control character in `--out` before making anything; a cluster spread past the patch is
/// blamed on `cluster_radius_m`.
#[test]
fn ill_typed_axes_unreadable_axis_files_and_all_refused_ensembles_leave_nothing() {
    let d = tempfile::tempdir().unwrap();
    let write = |name: &str, text: String| std::fs::write(d.path().join(name), text).unwrap();
    for (i, values, words) in [
        (0, r#"["homog", "nope"]"#, vec!["unknown variant `nope`"]),
        (1, r#"["homog", 3]"#, vec!["value 3", "cannot be read"]),
    ] {
        let f = format!("a{i}.toml");
        write(
            &f,
            format!("{PULSE}[[axis]]\npath = \"pulse.case\"\nvalues = {values}\n"),
        );
        let mut w = vec![format!("{f}:9"), "pulse.case".to_string()];
        w.extend(words.iter().map(|s| s.to_string()));
        let w: Vec<&str> = w.iter().map(String::as_str).collect();
        refused(&wingstrike(d.path(), &["ensemble", &f, "--out", "o"]), &w);
        assert!(!d.path().join("o").exists());
    }
    write(
        "file.toml",
        format!("{PULSE}[[axis]]\npath = \"wing.file\"\nvalues = [\"missing.toml\", \"x.toml\"]\n"),
    );
    refused(
        &wingstrike(d.path(), &["ensemble", "file.toml", "--out", "o"]),
        &["file.toml:9", "wing.file", "missing.toml"],
    );
    write(
        "int.toml",
        format!("{PULSE}[[vary]]\npath = \"pulse.steps\"\ndistribution = \"integer\"\nlow = 1\nhigh = 1e17\n"),
    );
    refused(
        &wingstrike(d.path(), &["ensemble", "int.toml", "--out", "o"]),
        &["int.toml", "high", "9e15"],
    );
    // every run refused (one unstable step for all): an error, and no `o/`
    write(
        "all.toml",
        format!("{PULSE}[[axis]]\npath = \"pulse.steps\"\nvalues = [0]\n"),
    );
    let o = wingstrike(d.path(), &["ensemble", "all.toml", "--out", "o"]);
    refused(&o, &["all.toml", "refused"]);
    assert!(!d.path().join("o").exists());
    let ctl = "a\u{1}b";
    refused(
        &wingstrike(
            d.path(),
            &["ensemble", "all.toml", "--slurm-script", "--out", ctl],
        ),
        &["--out", "control character"],
    );
    assert!(!d.path().join(ctl).exists());
    let stem = include_str!("../scenes/single-stem.toml");
    write(
        "spread.toml",
        format!("{stem}\n[meadow]\nseed = 3\nx_range_m = [0.01, 0.02]\nz_range_m = [0.01, 0.02]\nbase_y_m = -5.0e-3\ndensity_per_m2 = 20000.0\nclear_radius_m = 1.0e-3\nheight_m = 10.0e-3\nradius_m = 0.1e-3\nyoungs_modulus_pa = 0.1e9\ndensity_kg_m3 = 800.0\nlayout = \"clustered\"\nclusters_per_m2 = 10000.0\ncluster_radius_m = 50.0\n"),
    );
    refused(
        &wingstrike(d.path(), &["run", "spread.toml"]),
        &["spread.toml", "meadow.cluster_radius_m"],
    );
}
