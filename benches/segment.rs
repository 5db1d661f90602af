//! The native segmenter's inference on a wrist-camera cloud of 4096 points (the smoke scenario's mug,
//! analytic D415 at 848×480, as the episode back-projects it, resampled to 4096 points): the whole query
//! (text embedding from the cache, normalization, FPS, kNN, network, sigmoid), and the point-set
//! preparation alone.
//!
//! Run: `cargo bench --bench segment` (target: ≤ 50 ms per query on 2 cores).

use std::path::Path;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use partgrasp::run::scenario::Scenario;
use partgrasp::stage::segment::unipart::{default_model_dir, prepare, NativeSegmenter};
use partgrasp::stage::sensor::{AnalyticD415, CameraSpec};

fn benches(c: &mut Criterion) {
    let s = Scenario::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/smoke.toml"))
        .expect("smoke scenario");
    let sensor = AnalyticD415::new(CameraSpec::d415("", 848, 480).rig(), Default::default());
    let (cloud, _, _) = s
        .observe_still("franka_panda", "mug", 1, &sensor)
        .expect("observation");
    assert!(!cloud.is_empty(), "the mug is in view");
    let points: Vec<[f32; 3]> = (0..4096)
        .map(|i| {
            let p = cloud.points[i * cloud.len() / 4096];
            // Repeats (a cloud under 4096 points) get a sub-millimetre offset so FPS sees distinct points.
            let e = (i / cloud.len().max(1)) as f32 * 1e-4;
            [p.x as f32 + e, p.y as f32, p.z as f32 + e]
        })
        .collect();
    let seg = NativeSegmenter::load(&default_model_dir()).expect("the shipped model");
    seg.scores(&points, "handle of a mug")
        .expect("warm-up query");

    let mut g = c.benchmark_group("segment");
    g.sample_size(30).measurement_time(Duration::from_secs(8));
    g.bench_function("native_4096", |b| {
        b.iter(|| seg.scores(&points, "handle of a mug").expect("query"))
    });
    g.bench_function("prepare_4096", |b| {
        b.iter(|| prepare(seg.config(), &points, None))
    });
    g.finish();
}

criterion_group!(all, benches);
criterion_main!(all);
