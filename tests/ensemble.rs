//! Ensembles: the sampler against the distributions' exact moments, grids and pairing, sharded
//! runs merged byte for byte to the single-machine run, refused merges, a killed shard resumed,
//! and failed runs recorded without stopping the rest.

use std::path::Path;
use std::process::{Command, Output};
use wingstrike::ensemble::sample::{Distribution, Drawn, Stream};
use wingstrike::ensemble::Ensemble;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_wingstrike"))
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("binary runs")
}

fn ok(o: Output) -> String {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn refused(o: Output, needles: &[&str]) {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!o.status.success(), "should fail: {err}");
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "`{err}` should name `{n}`");
    }
}

/// A pulse ensemble over the wing's variability, the three cases paired.
fn pulse_ensemble(draws: usize, steps: usize, extra: &str) -> String {
    format!(
        r#"name = "pulse-test"
draws = {draws}
seed = 11

[base]
wing_preset = "yellowjacket-dried"

[base.pulse]
case = "buckle"
td_frac = 0.02
theta_c_deg = 3.0
steps = {steps}

[[axis]]
path = "pulse.case"
values = ["homog", "cb", "buckle"]
paired = true

[[vary]]
path = "wing.hinge.k_t_nm_per_rad"
distribution = "lognormal"
median = 7.0e-6
sigma = 0.3
min = 1.0e-6
max = 5.0e-5

[[vary]]
path = "wing.beam1.diameter_m"
distribution = "normal"
mean = 100.0e-6
sd = 10.0e-6
min = 60.0e-6
max = 140.0e-6
{extra}"#
    )
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn each_distribution_has_its_exact_moments() {
    let n = 40_000;
    let moments = |d: &Distribution| {
        let mut s = Stream::of(5, 0, 0);
        let v: Vec<f64> = (0..n)
            .map(|_| match d.draw(&mut s).unwrap() {
                Drawn::Real(x) => x,
                Drawn::Int(k) => k as f64,
            })
            .collect();
        let m = v.iter().sum::<f64>() / n as f64;
        let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1) as f64;
        (m, var, v)
    };
    // (distribution, exact mean, exact variance)
    let phi = |z: f64| (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt();
    let inf = f64::INFINITY;
    // a normal truncated to [μ − σ, ∞): mean μ + σλ, λ = φ(−1)/(1 − Φ(−1)); var σ²(1 − λ(λ − (−1)))
    let lam = phi(-1.0) / 0.841_344_746_068_542_9;
    let cases = [
        (
            Distribution::Uniform {
                low: 2.0,
                high: 5.0,
            },
            3.5,
            0.75,
        ),
        (
            Distribution::Normal {
                mean: 1.0,
                sd: 0.2,
                min: -inf,
                max: inf,
            },
            1.0,
            0.04,
        ),
        (
            Distribution::Normal {
                mean: 1.0,
                sd: 0.2,
                min: 0.8,
                max: inf,
            },
            1.0 + 0.2 * lam,
            0.04 * (1.0 - lam * (lam + 1.0)),
        ),
        (
            Distribution::Lognormal {
                median: 2.0,
                sigma: 0.4,
                min: 0.0,
                max: inf,
            },
            2.0 * (0.08f64).exp(),
            4.0 * (0.16f64).exp() * ((0.16f64).exp() - 1.0),
        ),
        (Distribution::Integer { low: 1, high: 6 }, 3.5, 35.0 / 12.0),
    ];
    for (d, mean, var) in cases {
        let (m, v, xs) = moments(&d);
        let se = (var / n as f64).sqrt();
        assert!(
            (m - mean).abs() < 4.0 * se,
            "{d:?}: mean {m}, exact {mean} (se {se})"
        );
        assert!(
            (v / var - 1.0).abs() < 0.05,
            "{d:?}: variance {v}, exact {var}"
        );
        if let Distribution::Normal { min, .. } = d {
            assert!(
                xs.iter().all(|x| *x >= min),
                "{d:?}: a draw below the truncation"
            );
        }
    }
}

#[test]
fn grids_enumerate_exactly_and_paired_axes_pair() {
    let extra =
        "[[axis]]\npath = \"pulse.td_frac\"\nrange = { start = 0.01, stop = 0.03, step = 0.01 }\n";
    let e = Ensemble::from_str_in(&pulse_ensemble(4, 50, extra), "t.toml", Path::new(".")).unwrap();
    assert_eq!(e.grid_len(), 9);
    assert_eq!(e.total_runs(), 36);
    let mut seen = std::collections::HashSet::new();
    for id in 0..e.total_runs() {
        let p = e.point(id);
        assert!(
            seen.insert((p.draw, p.grid.clone())),
            "run {id} repeats a point"
        );
        // every grid point of a draw has the draw's values: paired
        assert_eq!(p.drawn, e.point(p.draw * 9).drawn);
        let doc = e.resolve(&p).unwrap();
        let pulse = doc["pulse"].as_table().unwrap();
        assert_eq!(
            pulse["case"].as_str().unwrap(),
            ["homog", "cb", "buckle"][p.grid[0]]
        );
        let td = pulse["td_frac"].as_float().unwrap();
        assert!((td - [0.01, 0.02, 0.03][p.grid[1]]).abs() < 1e-15);
    }
    assert_eq!(seen.len(), 4 * 3 * 3);
    // draws differ from one another
    assert_ne!(e.point(0).drawn, e.point(9).drawn);
    // --show-run prints the resolved document, which is the run's
    let shown = e.show_run(10).unwrap();
    let doc: toml::Table = toml::from_str(&shown).unwrap();
    assert_eq!(doc, e.resolve(&e.point(10)).unwrap());
}

#[test]
fn sharded_runs_merge_to_the_same_bytes_for_any_shard_count() {
    let d = tempfile::tempdir().unwrap();
    let f = write(d.path(), "e.toml", &pulse_ensemble(5, 100, ""));
    let whole = d.path().join("whole");
    ok(run(&["ensemble", &f, "--out", whole.to_str().unwrap()]));
    let reference = read(&whole.join("results.csv"));
    assert_eq!(String::from_utf8_lossy(&reference).lines().count(), 1 + 15);
    for n in [1, 2, 3, 7] {
        let dir = d.path().join(format!("n{n}"));
        for k in 1..=n {
            ok(run(&[
                "ensemble",
                &f,
                "--out",
                dir.to_str().unwrap(),
                "--shard",
                &format!("{k}/{n}"),
            ]));
        }
        ok(run(&["merge", dir.to_str().unwrap()]));
        assert!(
            read(&dir.join("results.csv")) == reference,
            "{n} shards differ"
        );
        assert!(read(&dir.join("summary.json")) == read(&whole.join("summary.json")));
    }
    // the same with one thread as with two
    let one = d.path().join("one-thread");
    ok(bin()
        .args(["ensemble", &f, "--out", one.to_str().unwrap()])
        .env("RAYON_NUM_THREADS", "1")
        .output()
        .unwrap());
    assert!(read(&one.join("results.csv")) == reference);
}

#[test]
fn merge_refuses_missing_duplicated_and_foreign_shards_by_name() {
    let d = tempfile::tempdir().unwrap();
    let f = write(d.path(), "e.toml", &pulse_ensemble(3, 50, ""));
    let g = write(d.path(), "g.toml", &pulse_ensemble(3, 60, ""));
    let dir = d.path().join("m");
    let ds = dir.to_str().unwrap();
    for k in [1, 3] {
        ok(run(&[
            "ensemble",
            &f,
            "--out",
            ds,
            "--shard",
            &format!("{k}/3"),
        ]));
    }
    refused(
        run(&["merge", ds]),
        &["missing 1 of 3 shards", "shard-2-of-3"],
    );
    assert!(!dir.join("results.csv").exists());
    ok(run(&["ensemble", &f, "--out", ds, "--shard", "2/3"]));
    // a copy of a shard under another name is a duplicate
    let copy = dir.join("shard-2-copy");
    std::fs::create_dir_all(copy.join("runs")).unwrap();
    for ent in std::fs::read_dir(dir.join("shard-2-of-3/runs")).unwrap() {
        let p = ent.unwrap().path();
        std::fs::copy(&p, copy.join("runs").join(p.file_name().unwrap())).unwrap();
    }
    std::fs::copy(dir.join("shard-2-of-3/shard.json"), copy.join("shard.json")).unwrap();
    refused(run(&["merge", ds]), &["duplicates shard 2/3", "shard-2"]);
    std::fs::remove_dir_all(&copy).unwrap();
    ok(run(&["merge", ds]));
    // a shard of another ensemble file
    let other = d.path().join("o");
    ok(run(&[
        "ensemble",
        &g,
        "--out",
        other.to_str().unwrap(),
        "--shard",
        "2/3",
    ]));
    std::fs::remove_dir_all(dir.join("shard-2-of-3")).unwrap();
    std::fs::rename(other.join("shard-2-of-3"), dir.join("shard-2-of-3")).unwrap();
    refused(run(&["merge", ds]), &["another ensemble", "shard-"]);
    // and a shard directory will not take runs of another ensemble
    refused(
        run(&["ensemble", &f, "--out", ds, "--shard", "2/3"]),
        &["shard-2-of-3", "another ensemble"],
    );
}

#[test]
fn a_killed_shard_rerun_completes_with_the_same_bytes() {
    let d = tempfile::tempdir().unwrap();
    // slow enough to kill mid-way: 30 runs of 20 000 steps
    let f = write(d.path(), "e.toml", &pulse_ensemble(10, 20_000, ""));
    let dir = d.path().join("k");
    let ds = dir.to_str().unwrap();
    let mut child = bin()
        .args(["ensemble", &f, "--out", ds, "--shard", "1/2"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let runs = dir.join("shard-1-of-2/runs");
    let t0 = std::time::Instant::now();
    let count = |p: &Path| {
        std::fs::read_dir(p).map_or(0, |r| {
            r.filter(|e| {
                e.as_ref()
                    .is_ok_and(|e| e.path().extension().is_some_and(|x| x == "json"))
            })
            .count()
        })
    };
    while count(&runs) < 2 && t0.elapsed().as_secs() < 120 {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let done_before = count(&runs);
    assert!(
        (2..15).contains(&done_before),
        "{done_before} records at the kill"
    );
    ok(run(&["ensemble", &f, "--out", ds, "--shard", "2/2"]));
    refused(run(&["merge", ds]), &["shard-1-of-2", "unfinished"]);
    // the rerun redoes only what is missing
    let kept: Vec<_> = std::fs::read_dir(&runs)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    let stamps: Vec<_> = kept
        .iter()
        .map(|p| std::fs::metadata(p).unwrap().modified().unwrap())
        .collect();
    ok(run(&["ensemble", &f, "--out", ds, "--shard", "1/2"]));
    for (p, t) in kept.iter().zip(&stamps) {
        assert_eq!(
            std::fs::metadata(p).unwrap().modified().unwrap(),
            *t,
            "{} was redone",
            p.display()
        );
    }
    ok(run(&["merge", ds]));
    let whole = d.path().join("whole");
    ok(run(&["ensemble", &f, "--out", whole.to_str().unwrap()]));
    assert!(read(&dir.join("results.csv")) == read(&whole.join("results.csv")));
}

#[test]
fn failed_and_refused_runs_are_recorded_and_the_rest_complete() {
    let d = tempfile::tempdir().unwrap();
    // T_d drawn beyond the wingbeat for some draws: those runs are refused by the pulse's check
    let extra =
        "[[vary]]\npath = \"pulse.td_frac\"\ndistribution = \"uniform\"\nlow = 0.01\nhigh = 2.0\n";
    let f = write(d.path(), "e.toml", &pulse_ensemble(6, 50, extra));
    let dir = d.path().join("f");
    ok(run(&["ensemble", &f, "--out", dir.to_str().unwrap()]));
    let text = String::from_utf8(read(&dir.join("results.csv"))).unwrap();
    let mut rd = csv::Reader::from_reader(text.as_bytes());
    let head = rd.headers().unwrap().clone();
    let col = |n: &str| head.iter().position(|h| h == n).unwrap();
    let rows: Vec<csv::StringRecord> = rd.records().map(Result::unwrap).collect();
    assert_eq!(rows.len(), 18);
    let (mut refused_n, mut ok_n) = (0, 0);
    for r in &rows {
        let td: f64 = r[col("pulse.td_frac")].parse().unwrap();
        match &r[col("status")] {
            "refused" => {
                refused_n += 1;
                assert!(td > 1.0, "refused at td_frac {td}");
                assert!(
                    r[col("message")].contains("td_frac"),
                    "{:?}",
                    &r[col("message")]
                );
                assert!(r[col("first_peak_stress_pa")].is_empty());
            }
            "ok" => {
                ok_n += 1;
                assert!(td <= 1.0);
                assert!(r[col("first_peak_stress_pa")].parse::<f64>().unwrap() > 0.0);
            }
            s => panic!("status {s}"),
        }
    }
    assert!(refused_n > 0 && ok_n > 0, "{refused_n} refused, {ok_n} ok");
    // results.jsonl: the same rows
    let jsonl = String::from_utf8(read(&dir.join("results.jsonl"))).unwrap();
    let lines: Vec<serde_json::Value> = jsonl
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 18);
    assert_eq!(
        lines[0]["status"],
        rows[0][col("status")].to_string().as_str()
    );
}

#[test]
fn bad_ensemble_files_are_refused_naming_file_line_and_field() {
    let d = tempfile::tempdir().unwrap();
    let cases: [(&str, String, &[&str]); 6] = [
        ("unknown", pulse_ensemble(2, 50, "bogus = 1\n"), &["unknown field", "bogus"]),
        (
            "shadowed",
            // the preset gives each beam its own diameter: a wing-level one changes nothing
            pulse_ensemble(2, 50, "[[vary]]\npath = \"wing.diameter_m\"\ndistribution = \"uniform\"\nlow = 80e-6\nhigh = 120e-6\n"),
            &["wing.diameter_m", "shadowed"],
        ),
        (
            "path",
            pulse_ensemble(2, 50, "[[vary]]\npath = \"wing..x\"\ndistribution = \"uniform\"\nlow = 1\nhigh = 2\n"),
            &["wing..x", "not a field path"],
        ),
        (
            "index",
            pulse_ensemble(2, 50, "[[vary]]\npath = \"wing.beam1[3]\"\ndistribution = \"uniform\"\nlow = 1\nhigh = 2\n"),
            &["wing.beam1[3]"],
        ),
        (
            "params",
            pulse_ensemble(2, 50, "[[vary]]\npath = \"pulse.td_frac\"\ndistribution = \"normal\"\nmean = 0.02\n"),
            &["sd", "normal"],
        ),
        (
            "truncation",
            pulse_ensemble(2, 50, "[[vary]]\npath = \"pulse.td_frac\"\ndistribution = \"normal\"\nmean = 0.02\nsd = 1e-4\nmin = 0.5\nmax = 0.6\n"),
            &["keep almost none"],
        ),
    ];
    for (name, text, needles) in cases {
        let f = write(d.path(), &format!("{name}.toml"), &text);
        let out = d.path().join(name);
        let mut n = needles.to_vec();
        n.push(&f);
        // a path's error names its line
        let line = text
            .lines()
            .position(|l| l.contains("wing.diameter_m"))
            .map(|i| format!("{f}:{}", i + 1));
        if name == "shadowed" {
            n.push(line.as_deref().unwrap());
        }
        refused(run(&["ensemble", &f, "--out", out.to_str().unwrap()]), &n);
        assert!(!out.exists(), "{name}: left output behind");
    }
    refused(
        run(&["ensemble", "no-such.toml", "--out", "x"]),
        &["no-such.toml"],
    );
    let f = write(d.path(), "fine.toml", &pulse_ensemble(2, 50, ""));
    refused(
        run(&["ensemble", &f, "--out", "x", "--shard", "3/2"]),
        &["--shard"],
    );
    refused(
        run(&["ensemble", &f, "--show-run", "6"]),
        &["run 6 does not exist"],
    );
}

#[test]
fn the_quick_ensemble_runs_and_its_paired_cases_share_each_stem() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path().join("q");
    let table = ok(run(&[
        "ensemble",
        "ensembles/quick.toml",
        "--out",
        dir.to_str().unwrap(),
    ]));
    assert!(table.contains("24 runs (24 ok"), "{table}");
    for f in [
        "results.csv",
        "results.jsonl",
        "summary.json",
        "summary.csv",
        "paired.csv",
        "cdf.png",
        "scatter.png",
    ] {
        assert!(dir.join(f).exists(), "{f} missing");
    }
    let s: serde_json::Value = serde_json::from_slice(&read(&dir.join("summary.json"))).unwrap();
    assert_eq!(s["paired"].as_array().unwrap().len(), 3);
    // the shown run is a scene that `run` takes as it is
    let shown = ok(run(&[
        "ensemble",
        "ensembles/quick.toml",
        "--show-run",
        "5",
    ]));
    assert!(
        shown.contains("[[stem]]") && shown.contains("case = \"buckle\""),
        "{shown}"
    );
}
