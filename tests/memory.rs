//! Bytes per dormant stem: the resident memory a sandbox gains with a 100 000-stem meadow, all
//! dormant (none within the wing's reach), over the same scene without it. Its own test binary,
//! so that no other test shares the process whose memory it reads.

use wingstrike::sandbox::run::Sandbox;
use wingstrike::sandbox::scene::Scene;

mod common;
use common::rss_bytes;

fn with_meadow(n: usize) -> String {
    let base = std::fs::read_to_string("scenes/single-stem.toml").unwrap();
    base.replace(
        "[contact]",
        &format!(
            "[meadow]\nseed = 3\nx_range_m = [-0.5, 0.5]\nz_range_m = [-0.5, 0.5]\nbase_y_m = -5.0e-3\ndensity_per_m2 = {n}\nclear_radius_m = 8.0e-3\nheight_m = {{ kind = \"uniform\", min = 8.0e-3, max = 14.0e-3 }}\nradius_m = 0.1e-3\nyoungs_modulus_pa = 0.1e9\ndensity_kg_m3 = 800.0\n\n[contact]"
        ),
    )
}

/// At most 2 kB per dormant stem (measured: printed), and none of them built in Rapier.
#[test]
fn a_dormant_stem_costs_less_than_2_kb() {
    let n = 100_000;
    let small = Scene::from_str_named(&with_meadow(1), "one.toml").unwrap();
    let big = Scene::from_str_named(&with_meadow(n), "many.toml").unwrap();
    let mut sb = Sandbox::new(small).unwrap();
    sb.step().unwrap();
    let before = rss_bytes();
    let mut sb_big = Sandbox::new(big).unwrap();
    for _ in 0..100 {
        sb_big.step().unwrap();
    }
    let after = rss_bytes();
    let stems = sb_big.model.world.obstacles.len() - 1;
    assert!(stems > 99_000, "{stems}");
    // the single stem near the wing awake, the meadow dormant
    assert!(
        sb_big.data.world.awake.len() <= 1,
        "{}",
        sb_big.data.world.awake.len()
    );
    let per_stem = (after - before) as f64 / stems as f64;
    eprintln!("{stems} dormant stems: {per_stem:.0} bytes each");
    assert!(per_stem < 2048.0, "{per_stem} bytes per dormant stem");
    drop(sb_big);
    // the same stems built in Rapier (activity off): what sleeping inside Rapier would keep
    let n_awake = 10_000;
    let text = with_meadow(n_awake).replace("[time]", "[activity]\nenabled = false\n\n[time]");
    let awake = Scene::from_str_named(&text, "awake.toml").unwrap();
    let before = rss_bytes();
    let sb_awake = Sandbox::new(awake).unwrap();
    let per_awake =
        (rss_bytes() - before) as f64 / (sb_awake.model.world.obstacles.len() - 1) as f64;
    eprintln!(
        "{} stems in Rapier: {per_awake:.0} bytes each",
        sb_awake.model.world.obstacles.len() - 1
    );
    assert!(per_awake > 5.0 * per_stem);
    drop(sb);
}
