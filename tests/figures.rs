//! Figures are valid SVG and PNG; the run viewer loads in headless Chromium without JavaScript
//! errors and draws frames that differ between two times.

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_wingstrike")
}

fn assert_svg(p: &Path) {
    let text = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let doc = roxmltree::Document::parse(&text)
        .unwrap_or_else(|e| panic!("{}: not XML: {e}", p.display()));
    assert_eq!(
        doc.root_element().tag_name().name(),
        "svg",
        "{}",
        p.display()
    );
    assert!(
        doc.descendants().filter(|n| n.is_element()).count() > 20,
        "{}: drawn",
        p.display()
    );
}

fn assert_png(p: &Path) {
    let b = std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    assert_eq!(
        &b[..8],
        b"\x89PNG\r\n\x1a\n",
        "{}: PNG signature",
        p.display()
    );
    assert_eq!(&b[12..16], b"IHDR");
    let w = u32::from_be_bytes(b[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(b[20..24].try_into().unwrap());
    assert!(w >= 300 && h >= 200, "{}: {w}x{h}", p.display());
    assert!(b.len() > 5000, "{}: has content", p.display());
}

#[test]
fn paper_report_has_every_figure() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("r");
    let o = Command::new(bin())
        .args(["paper", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "fig3_frequencies",
        "fig3_errors",
        "fig6_static",
        "fig7_mode_shapes",
        "fig8_sweep",
        "fig9_base_moment",
        "fig10_stress_maps",
    ] {
        assert_svg(&out.join(format!("{f}.svg")));
        assert_png(&out.join(format!("{f}.png")));
    }
}

fn chromium() -> Option<PathBuf> {
    ["/usr/bin/chromium", "/usr/bin/chromium-browser"]
        .iter()
        .map(PathBuf::from)
        .find(|p| p.exists())
}

fn chrome(args: &[&str], profile: &Path) -> std::process::Output {
    let exe = chromium().unwrap();
    Command::new(exe)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--virtual-time-budget=4000",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(args)
        .output()
        .expect("chromium runs")
}

#[test]
fn run_figures_and_viewer() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("run");
    let o = Command::new(bin())
        .args([
            "run",
            "scenes/single-stem.toml",
            "--view",
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_svg(&out.join("contact.svg"));
    assert_png(&out.join("contact.png"));
    // `view RUN_DIR` rebuilds the same page from view_data.json
    let page = std::fs::read(out.join("view.html")).unwrap();
    std::fs::remove_file(out.join("view.html")).unwrap();
    let o = Command::new(bin())
        .args(["view", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        page == std::fs::read(out.join("view.html")).unwrap(),
        "view RUN_DIR gives the page run --view gave"
    );
    let html = String::from_utf8(page).unwrap();
    assert!(
        !html.contains("http://") && !html.contains("https://") && !html.contains("src="),
        "self-contained: no network, no external files"
    );
    let cmp = d.path().join("cmp");
    let o = Command::new(bin())
        .args([
            "compare",
            "scenes/rigid-post.toml",
            "--out",
            cmp.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_svg(&cmp.join("compare.svg"));
    assert_png(&cmp.join("compare.png"));

    if chromium().is_none() {
        assert!(
            std::env::var("WINGSTRIKE_REQUIRE_CHROMIUM").is_err(),
            "WINGSTRIKE_REQUIRE_CHROMIUM is set but no chromium is installed"
        );
        eprintln!("skipping the browser part: no chromium (CI installs Debian's chromium and requires it)");
        return;
    }
    let url = |q: &str| format!("file://{}?{q}", out.join("view.html").display());
    let dom = chrome(&["--dump-dom", &url("t=0.2")], &d.path().join("p0"));
    let dom = String::from_utf8_lossy(&dom.stdout);
    let title = dom
        .split("<title>")
        .nth(1)
        .and_then(|s| s.split("</title>").next())
        .unwrap_or("")
        .to_string();
    assert!(
        title.starts_with("wingstrike viewer: ready"),
        "viewer title `{title}` (a JavaScript error sets `error …`)"
    );
    let mut shots = vec![];
    for (k, t) in ["0.118", "0.6"].iter().enumerate() {
        let shot = d.path().join(format!("shot{k}.png"));
        let o = chrome(
            &[
                "--window-size=1280,700",
                &format!("--screenshot={}", shot.display()),
                &url(&format!("t={t}&mag=3")),
            ],
            &d.path().join(format!("p{}", k + 1)),
        );
        assert!(
            shot.exists(),
            "screenshot at t = {t}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert_png(&shot);
        shots.push(std::fs::read(&shot).unwrap());
    }
    assert!(shots[0] != shots[1], "two times draw different frames");
}
