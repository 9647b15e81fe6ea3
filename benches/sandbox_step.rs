//! Cost of one coupled step (FE substeps + contacts + Rapier step) of the shipped scenes, and
//! against the number of stems.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use std::hint::black_box;
use wingstrike::sandbox::run::Sandbox;
use wingstrike::sandbox::scene::Scene;

/// A sandbox advanced to `t_s` (so that the wing is among the obstacles), energy ledger off.
fn warm(text: &str, t_s: f64) -> Sandbox {
    let mut sc = Scene::from_str_named(text, "bench").unwrap();
    sc.record.energy = false;
    sc.record.every = usize::MAX;
    let mut sb = Sandbox::new(sc).unwrap();
    while sb.data.t < t_s {
        sb.step().unwrap();
    }
    sb
}

fn bench_scenes(c: &mut Criterion) {
    let mut g = c.benchmark_group("sandbox_step");
    for (name, t) in [
        ("rigid-post", 1.04e-3),
        ("single-stem", 0.78e-3),
        ("meadow", 0.5e-3),
    ] {
        let text = std::fs::read_to_string(format!("scenes/{name}.toml")).unwrap();
        let mut sb = warm(&text, t);
        g.bench_function(name, |b| b.iter(|| sb.step().unwrap()));
    }
    // the same strike on the spatial wing (issue: at most 2x the planar step)
    let text = std::fs::read_to_string("scenes/single-stem.toml")
        .unwrap()
        .replace(
            "theta_c_deg = 10.0",
            "theta_c_deg = 10.0\ndeflection = \"spatial\"",
        );
    let mut sb = warm(&text, 0.78e-3);
    g.bench_function("single-stem-spatial", |b| b.iter(|| sb.step().unwrap()));
    g.finish();
}

/// Single-stem plus a meadow of N − 1 stems around the root, out of the wing's reach (they stay
/// dormant): the step should cost what single-stem's does, whatever N.
fn meadow_text(base: &str, n: usize) -> String {
    if n <= 1 {
        return base.to_string();
    }
    // 0.1 m × 0.1 m around the root, no stem within 8 mm of it
    let density = (n - 1) as f64 / 0.01;
    base.replace(
        "[contact]",
        &format!(
            "[meadow]\nseed = 3\nx_range_m = [-0.05, 0.05]\nz_range_m = [-0.05, 0.05]\nbase_y_m = -5.0e-3\ndensity_per_m2 = {density}\nclear_radius_m = 8.0e-3\nheight_m = 10.0e-3\nradius_m = 0.1e-3\nyoungs_modulus_pa = 0.1e9\ndensity_kg_m3 = 800.0\n\n[contact]"
        ),
    )
}

fn bench_stem_count(c: &mut Criterion) {
    let base = std::fs::read_to_string("scenes/single-stem.toml").unwrap();
    let mut g = c.benchmark_group("sandbox_step_meadow");
    g.sample_size(20);
    for n in [1usize, 10, 100, 1000, 10_000] {
        let mut sb = warm(&meadow_text(&base, n), 0.78e-3);
        assert!(sb.model.world.obstacles.len() >= n.min(2) && sb.data.world.awake.len() <= 2);
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| sb.step().unwrap())
        });
    }
    g.finish();
}

fn bench_wingbeat(c: &mut Criterion) {
    let text = std::fs::read_to_string("scenes/single-stem.toml").unwrap();
    let mut g = c.benchmark_group("jobs");
    g.sample_size(10);
    g.bench_function("meadow_flight_20_wingbeats", |b| {
        let text = std::fs::read_to_string("scenes/meadow-flight.toml").unwrap();
        b.iter(|| {
            let sc = Scene::from_str_named(&text, "meadow-flight").unwrap();
            let s = wingstrike::sandbox::run::run_scene(sc, &mut |_, _| {})
                .unwrap()
                .1;
            black_box(s.collisions.len())
        })
    });
    g.bench_function("single_stem_one_wingbeat", |b| {
        b.iter(|| {
            let sc = Scene::from_str_named(&text, "single-stem").unwrap();
            black_box(
                wingstrike::sandbox::run::run_scene(sc, &mut |_, _| {})
                    .unwrap()
                    .1,
            )
        })
    });
    g.finish();
}

criterion_group!(benches, bench_scenes, bench_stem_count, bench_wingbeat);
criterion_main!(benches);
