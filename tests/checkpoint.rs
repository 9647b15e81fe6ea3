//! Checkpoints and resumption: a scene run killed (SIGKILL) at random moments and resumed, or
//! stopped by SIGTERM and resumed, ends with the bytes of the run that was never stopped; the
//! data of every shipped scene survives a save and a restore bit for bit; checkpoints of edited
//! inputs, of another version, or damaged, are refused; a second run into a locked directory is
//! refused.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;
use wingstrike::sandbox::checkpoint::{self, CheckpointMeta, RunOptions};
use wingstrike::sandbox::run::Sandbox;
use wingstrike::sandbox::scene::Scene;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_wingstrike"))
}

/// single-stem for `wingbeats` wingbeats, written beside the tests' files.
fn long_scene(dir: &Path, wingbeats: f64) -> PathBuf {
    let text = std::fs::read_to_string("scenes/single-stem.toml")
        .unwrap()
        .replace(
            "duration_wingbeats = 1.0",
            &format!("duration_wingbeats = {wingbeats}"),
        );
    let p = dir.join("long.toml");
    std::fs::write(&p, text).unwrap();
    p
}

const OUTPUTS: [&str; 5] = [
    "summary.json",
    "timeseries.csv",
    "collisions.csv",
    "view_data.json",
    "manifest.json",
];

fn assert_same_outputs(a: &Path, b: &Path) {
    for f in OUTPUTS {
        let (x, y) = (std::fs::read(a.join(f)), std::fs::read(b.join(f)));
        assert!(
            x.is_ok() && x.as_ref().ok() == y.as_ref().ok(),
            "{f} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
}

fn spawn(args: &[&str]) -> Child {
    bin()
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// A small deterministic generator for the kill times.
fn next(s: &mut u64) -> f64 {
    *s = s
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*s >> 11) as f64 / (1u64 << 53) as f64
}

#[test]
fn killed_at_random_moments_and_resumed_it_ends_as_the_run_never_stopped() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = long_scene(tmp.path(), 1.5);
    let (s, r, k) = (
        scene.to_str().unwrap(),
        tmp.path().join("ref"),
        tmp.path().join("killed"),
    );
    let o = bin()
        .args(["run", s, "--out", r.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success());
    let ks = k.to_str().unwrap();
    let mut child = spawn(&["run", s, "--out", ks, "--checkpoint-every-s", "0.02"]);
    let mut seed = 7u64;
    let mut kills = 0;
    loop {
        std::thread::sleep(Duration::from_secs_f64(0.05 + 0.25 * next(&mut seed)));
        match child.try_wait().unwrap() {
            Some(status) if status.success() => break,
            Some(status) => {
                // killed before its first checkpoint: no checkpoint, start again
                let err = std::io::read_to_string(child.stderr.take().unwrap()).unwrap();
                assert!(err.contains("no checkpoint"), "{status}: {err}");
                child = spawn(&["run", s, "--out", ks, "--checkpoint-every-s", "0.02"]);
                continue;
            }
            None => {}
        }
        child.kill().unwrap();
        child.wait().unwrap();
        kills += 1;
        assert!(kills < 400, "the run never finished");
        child = spawn(&["run", "--resume", ks, "--checkpoint-every-s", "0.02"]);
    }
    eprintln!("killed {kills} times");
    assert!(kills >= 2, "the test killed the run only {kills} times");
    assert_same_outputs(&r, &k);
    assert!(!wingstrike::report::partial_path(&k).exists());
}

#[test]
fn sigterm_writes_a_checkpoint_and_exits_75_and_the_resumed_run_is_the_same() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = long_scene(tmp.path(), 2.0);
    let (s, r, k) = (
        scene.to_str().unwrap(),
        tmp.path().join("ref"),
        tmp.path().join("term"),
    );
    assert!(bin()
        .args(["run", s, "--out", r.to_str().unwrap()])
        .status()
        .unwrap()
        .success());
    let ks = k.to_str().unwrap();
    let term = |child: &mut Child| {
        std::thread::sleep(Duration::from_millis(400));
        let pid = child.id().to_string();
        Command::new("kill").args(["-TERM", &pid]).status().unwrap();
        child.wait_with_output_status()
    };
    let mut child = spawn(&["run", s, "--out", ks]);
    let (status, err) = term(&mut child);
    assert_eq!(status, Some(75), "{err}");
    assert!(err.contains("--resume"), "{err}");
    assert!(wingstrike::report::partial_path(&k)
        .join("checkpoint.bin")
        .exists());
    // the published directory does not exist yet: nothing half-written in its place
    assert!(!k.exists());
    let mut child = spawn(&["run", "--resume", ks]);
    let (status, err) = term(&mut child);
    assert!(status == Some(75) || status == Some(0), "{err}");
    if status == Some(75) {
        assert!(bin()
            .args(["run", "--resume", ks])
            .status()
            .unwrap()
            .success());
    }
    assert_same_outputs(&r, &k);
}

trait WaitOutput {
    fn wait_with_output_status(&mut self) -> (Option<i32>, String);
}

impl WaitOutput for Child {
    fn wait_with_output_status(&mut self) -> (Option<i32>, String) {
        let status = self.wait().unwrap();
        let err = std::io::read_to_string(self.stderr.take().unwrap()).unwrap();
        (status.code(), err)
    }
}

/// Every shipped scene's data, saved and restored part way, then run on: bit for bit the run
/// that went straight through (the Rapier world, dormant and awake groups, free bodies,
/// strikes open at the checkpoint).
#[test]
fn every_shipped_scene_survives_a_save_and_a_restore_bit_for_bit() {
    let tmp = tempfile::tempdir().unwrap();
    for name in [
        "single-stem",
        "rigid-post",
        "leaf",
        "flight-row",
        "meadow",
        "meadow-flight",
    ] {
        let path = PathBuf::from(format!("scenes/{name}.toml"));
        let scene = Scene::from_file(&path).unwrap();
        let steps = scene_steps(&scene).min(4000);
        let cut = steps / 2;
        let mut a = Sandbox::new(scene.clone()).unwrap();
        for _ in 0..cut {
            a.step().unwrap();
        }
        let ck = tmp.path().join(format!("{name}.bin"));
        let meta = CheckpointMeta::of(&a, RunOptions::default(), None).unwrap();
        checkpoint::save(&ck, &meta, &a).unwrap();
        let (meta, data) = checkpoint::load(&ck).unwrap();
        let mut b = checkpoint::restore(&ck, &meta, data).unwrap();
        let mut c = Sandbox::from_parts(a.model.clone(), a.data.clone());
        for _ in cut..steps {
            a.step().unwrap();
            b.step().unwrap();
            c.step().unwrap();
        }
        for sb in [&mut a, &mut b, &mut c] {
            sb.finish().unwrap();
        }
        let (sa, sb_, sc) = (
            serde_json::to_string(&a.summary()).unwrap(),
            serde_json::to_string(&b.summary()).unwrap(),
            serde_json::to_string(&c.summary()).unwrap(),
        );
        assert_eq!(sa, sb_, "{name}: restored from the file");
        assert_eq!(sa, sc, "{name}: cloned");
        let rows = |s: &Sandbox| {
            s.data
                .obs
                .samples
                .iter()
                .map(|x| {
                    let mut r = vec![];
                    x.row_into(&mut r);
                    r.iter().map(|v| v.to_bits()).collect::<Vec<u64>>()
                })
                .collect::<Vec<_>>()
        };
        assert_eq!(rows(&a), rows(&b), "{name}: samples");
        eprintln!("{name}: {cut} + {} steps, the same", steps - cut);
    }
}

fn scene_steps(s: &Scene) -> usize {
    (s.duration_s() / s.time.dt_s).round() as usize
}

#[test]
fn checkpoints_of_edited_inputs_another_version_or_damaged_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = long_scene(tmp.path(), 2.0);
    let k = tmp.path().join("k");
    let (s, ks) = (scene.to_str().unwrap(), k.to_str().unwrap());
    let mut child = spawn(&["run", s, "--out", ks]);
    std::thread::sleep(Duration::from_millis(300));
    Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert_eq!(child.wait().unwrap().code(), Some(75));
    let ck = wingstrike::report::partial_path(&k).join("checkpoint.bin");
    let resume_err = || {
        let o = bin().args(["run", "--resume", ks]).output().unwrap();
        assert!(!o.status.success());
        let e = String::from_utf8_lossy(&o.stderr).into_owned();
        assert!(!e.contains("panicked"), "{e}");
        e
    };
    // an edited scene file, named
    let text = std::fs::read_to_string(&scene).unwrap();
    std::fs::write(&scene, text.replace("friction = 0.3", "friction = 0.4")).unwrap();
    let e = resume_err();
    assert!(e.contains("long.toml") && e.contains("changed"), "{e}");
    std::fs::write(&scene, &text).unwrap();
    // another version
    let (mut meta, data) = checkpoint::load(&ck).unwrap();
    let good = std::fs::read(&ck).unwrap();
    meta.wingstrike = "0.0.1".into();
    let sb = checkpoint::restore(
        &ck,
        &{
            let mut m = meta.clone();
            m.wingstrike = env!("CARGO_PKG_VERSION").into();
            m
        },
        data,
    )
    .unwrap();
    checkpoint::save(&ck, &meta, &sb).unwrap();
    let e = resume_err();
    assert!(e.contains("0.0.1"), "{e}");
    // a damaged file
    let mut bad = good.clone();
    let n = bad.len();
    bad[n / 2] ^= 0x55;
    std::fs::write(&ck, &bad).unwrap();
    let e = resume_err();
    assert!(
        e.contains("checksum") || e.contains("not a wingstrike checkpoint"),
        "{e}"
    );
    std::fs::write(&ck, &bad[..n / 3]).unwrap();
    let e = resume_err();
    assert!(e.contains("checkpoint"), "{e}");
    // the good one still resumes
    std::fs::write(&ck, &good).unwrap();
    assert!(bin()
        .args(["run", "--resume", ks])
        .status()
        .unwrap()
        .success());
}

#[test]
fn a_second_run_into_a_locked_directory_is_refused_naming_the_lock() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = long_scene(tmp.path(), 2.0);
    let k = tmp.path().join("k");
    let (s, ks) = (scene.to_str().unwrap(), k.to_str().unwrap());
    let mut first = spawn(&["run", s, "--out", ks]);
    std::thread::sleep(Duration::from_millis(300));
    let o = bin().args(["run", s, "--out", ks]).output().unwrap();
    let e = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!o.status.success(), "the second run must be refused");
    assert!(
        e.contains(".lock") && e.contains("another wingstrike"),
        "{e}"
    );
    assert!(first.wait().unwrap().success());
    // the first run's outputs are whole
    for f in OUTPUTS {
        assert!(k.join(f).exists(), "{f}");
    }
}
