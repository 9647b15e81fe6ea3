//! The Python package, as a user installs it: a fresh venv (under target/tmp), `pip install
//! ".[test]"` from this repository (maturin builds the extension), then its pytest suite
//! (python/tests), which compares its results with this build's CLI bit for bit. Skipped with a
//! notice where no Python 3.9+ with venv is found, unless WINGSTRIKE_REQUIRE_PYTHON=1 (CI),
//! where that is a failure. WINGSTRIKE_PYTHON names the interpreter (default python3).

use std::path::{Path, PathBuf};
use std::process::Command;

fn python() -> Result<String, String> {
    let py = std::env::var("WINGSTRIKE_PYTHON").unwrap_or_else(|_| "python3".into());
    let ok = Command::new(&py)
        .args([
            "-c",
            "import sys, venv, ensurepip; sys.exit(sys.version_info < (3, 9))",
        ])
        .status()
        .map_err(|e| format!("{py}: {e}"))?;
    if ok.success() {
        Ok(py)
    } else {
        Err(format!("{py} is older than 3.9 or has no venv/ensurepip"))
    }
}

fn run(what: &str, c: &mut Command) {
    let o = c
        .output()
        .unwrap_or_else(|e| panic!("{what}: cannot start: {e}"));
    assert!(
        o.status.success(),
        "{what} failed ({}):\n{}\n{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    print!("{}", String::from_utf8_lossy(&o.stdout));
}

#[test]
fn the_python_package_installs_and_passes_its_tests() {
    let py = match python() {
        Ok(p) => p,
        Err(why) if std::env::var("WINGSTRIKE_REQUIRE_PYTHON").as_deref() != Ok("1") => {
            eprintln!("skipped: {why} (WINGSTRIKE_REQUIRE_PYTHON=1 makes this a failure)");
            return;
        }
        Err(why) => panic!("the Python tests are required here: {why}"),
    };
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let venv = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("python-venv");
    if !venv.join("bin").join("python").exists() {
        run(
            "python -m venv",
            Command::new(&py).args(["-m", "venv"]).arg(&venv),
        );
    }
    let vpy = venv.join("bin").join("python");
    // the build a user's `pip install .` makes (maturin, in this workspace's target: cargo
    // test has released its lock by the time tests run)
    run(
        "pip install .[test]",
        Command::new(&vpy)
            .args([
                "-m",
                "pip",
                "install",
                "--quiet",
                "--disable-pip-version-check",
                ".[test]",
            ])
            .current_dir(root),
    );
    run(
        "pytest python/tests",
        Command::new(&vpy)
            .args([
                "-m",
                "pytest",
                "-q",
                "-p",
                "no:cacheprovider",
                "python/tests",
            ])
            .env("WINGSTRIKE_CLI", env!("CARGO_BIN_EXE_wingstrike"))
            .current_dir(root),
    );
}
