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
    while sb.t < t_s {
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
    g.finish();
}

fn bench_stem_count(c: &mut Criterion) {
    let base = std::fs::read_to_string("scenes/single-stem.toml").unwrap();
    let stem_block =
        base[base.find("[[stem]]").unwrap()..base.find("[contact]").unwrap()].to_string();
    let mut g = c.benchmark_group("sandbox_step_stems");
    g.sample_size(20);
    for n in [1usize, 10, 100] {
        // one stem in the stroke path, the others spread around the root outside the wing's reach
        let mut extra = String::new();
        for i in 1..n {
            let a = i as f64 * 2.0 * std::f64::consts::PI / n as f64;
            let r = 8.0e-3 + 1.0e-3 * (i % 5) as f64;
            extra.push_str(&format!(
                "[[stem]]\nbase_m = [{:e}, -5.0e-3, {:e}]\nheight_m = 10.0e-3\nradius_m = 0.1e-3\nyoungs_modulus_pa = 0.1e9\ndensity_kg_m3 = 800.0\nlinks = 10\n\n",
                r * a.cos(),
                -r * a.sin()
            ));
        }
        let text = base.replace(&stem_block, &format!("{stem_block}{extra}"));
        let mut sb = warm(&text, 0.78e-3);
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
