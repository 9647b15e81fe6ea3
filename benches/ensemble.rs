//! Ensemble throughput: a pulse ensemble on 1 and 2 threads (the scaling), a single-stem
//! scene ensemble, and the overhead of the shard bookkeeping and the merge.

use criterion::{criterion_group, criterion_main, Criterion};
use std::path::Path;
use std::time::Duration;
use wingstrike::ensemble::{shard, summary, Ensemble};

/// 20 wings × {homog, cb, buckle}: 60 pulse runs of 500 steps.
const PULSE: &str = r#"name = "bench-pulse"
draws = 20
seed = 1
[base]
wing_preset = "yellowjacket-dried"
[base.pulse]
case = "buckle"
td_frac = 0.02
steps = 500
[[axis]]
path = "pulse.case"
values = ["homog", "cb", "buckle"]
paired = true
[[vary]]
path = "wing.hinge.theta_c_deg"
distribution = "uniform"
low = 1.0
high = 5.0
"#;

fn run_all(e: &Ensemble, dir: &Path) -> usize {
    let _ = std::fs::remove_dir_all(dir);
    shard::run_shard(e, dir, shard::Shard::WHOLE, &Default::default(), &|_, _| {})
        .unwrap()
        .len()
}

fn bench(c: &mut Criterion) {
    let tmp = tempfile::tempdir().unwrap();
    let pulse = Ensemble::from_str_in(PULSE, "bench-pulse.toml", Path::new(".")).unwrap();
    let mut g = c.benchmark_group("ensemble");
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let dir = tmp.path().join(format!("p{threads}"));
        g.bench_function(format!("pulse_60_runs/{threads}_threads"), |b| {
            b.iter(|| pool.install(|| run_all(&pulse, &dir)))
        });
    }
    // the bookkeeping of a finished shard (every record read and checked) and the merge
    let done = tmp.path().join("done");
    run_all(&pulse, &done);
    g.bench_function("pulse_60_runs/resume_finished_shard", |b| {
        b.iter(|| {
            shard::run_shard(
                &pulse,
                &done,
                shard::Shard::WHOLE,
                &Default::default(),
                &|_, _| {},
            )
            .unwrap()
            .len()
        })
    });
    g.bench_function("pulse_60_runs/merge", |b| {
        b.iter(|| {
            let (layout, records) = shard::collect(&done).unwrap();
            let out = wingstrike::report::OutDir::create(&done).unwrap();
            summary::write_all(&out, &layout, &records).unwrap().runs
        })
    });
    let quick = Ensemble::from_file(Path::new("ensembles/quick.toml")).unwrap();
    let dir = tmp.path().join("q");
    g.sample_size(10).measurement_time(Duration::from_secs(60));
    g.bench_function("single_stem_24_runs/2_threads", |b| {
        b.iter(|| run_all(&quick, &dir))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
