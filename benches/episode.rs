//! Benchmarks of the hot paths: one full episode (with its per-stage breakdown printed) and the grasp
//! generator. The depth models are in `benches/sensor.rs`.
//!
//! Run: `cargo bench --bench episode`

use std::path::Path;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use partgrasp::episode::HandGeometry;
use partgrasp::run::scenario::Scenario;
use partgrasp::stage::grasp::{
    AntipodalGenerator, DexterousGenerator, GraspGenerator, GraspRequest,
};
use partgrasp::stage::segment::{OracleSegmenter, PartSegmenter, Prompt};
use partgrasp::stage::sensor::IdealDepthCamera;

fn scenario() -> Scenario {
    Scenario::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/smoke.toml"))
        .expect("smoke scenario")
}

fn stage_breakdown(s: &Scenario) {
    let fields = [
        "settle_ms",
        "capture_ms",
        "segment_ms",
        "grasp_ms",
        "plan_ms",
        "execute_ms",
        "total_ms",
    ];
    let mut sums = [0.0; 7];
    let specs: Vec<_> = s.specs.iter().filter(|e| e.placement == 0).collect();
    let mut sim = 0.0;
    for spec in &specs {
        let r = s.run_one(spec).expect("episode");
        let v = serde_json::to_value(&r).expect("record");
        for (k, f) in fields.iter().enumerate() {
            sums[k] += v[f].as_f64().unwrap_or(0.0);
        }
        sim += r.sim_time_s;
    }
    let n = specs.len() as f64;
    println!(
        "\nper-stage wall time, mean over {} smoke episodes (one thread each):",
        specs.len()
    );
    for (k, f) in fields.iter().enumerate() {
        println!("  {f:<11} {:>9.1} ms", sums[k] / n);
    }
    println!(
        "  simulated  {:>9.2} s per episode ({:.1} ms wall per simulated second in execute+settle)",
        sim / n,
        (sums[0] + sums[5]) / sim
    );
}

fn benches(c: &mut Criterion) {
    let s = scenario();
    stage_breakdown(&s);

    let spec = s
        .specs
        .iter()
        .find(|e| e.object == "hammer" && e.placement == 0)
        .expect("hammer episode")
        .clone();
    let mut g = c.benchmark_group("episode");
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    g.bench_function("smoke_hammer_full", |b| b.iter(|| s.run_one(&spec)));
    g.finish();

    // The observation the episode captures: the object placed, the robot at its observation pose.
    // Depth models have their own benches (benches/sensor.rs); this one only needs a cloud.
    let observe = |s: &Scenario, robot: &str| {
        let (cloud, truth, camera) = s
            .observe_still(robot, "mug", 1, &IdealDepthCamera::d415(848, 480))
            .expect("observation");
        let mask = OracleSegmenter::new(&s.objects["mug"], &truth)
            .segment(&cloud, &Prompt::parse("handle").expect("prompt"))
            .expect("mask");
        (cloud, mask, camera)
    };
    let mut g = c.benchmark_group("grasp");
    g.sample_size(20);
    let (cloud, mask, camera) = observe(&s, "franka_panda");
    let request = GraspRequest::seen_from(&cloud, &mask, &camera, s.layout.table.top_height, 3);
    let HandGeometry::ParallelJaw(gripper) = &s.rigs["franka_panda"].hand else {
        panic!("the Franka has a parallel jaw");
    };
    let generator = AntipodalGenerator::new(gripper.clone(), s.settings.grasp.clone());
    g.bench_function("antipodal_mug_handle", |b| {
        b.iter(|| generator.generate(&request).unwrap())
    });
    // The dexterous generator on the UR5e + Shadow Hand's view of the same mug.
    let shadow =
        Scenario::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/shadow-quick.toml"))
            .expect("shadow-quick");
    let (cloud, mask, camera) = observe(&shadow, "ur5e_shadow");
    let request =
        GraspRequest::seen_from(&cloud, &mask, &camera, shadow.layout.table.top_height, 3);
    let HandGeometry::Dexterous(hand) = &shadow.rigs["ur5e_shadow"].hand else {
        panic!("the UR5e carries a dexterous hand");
    };
    let generator =
        DexterousGenerator::new(hand.as_ref().clone(), shadow.settings.dexterous.clone());
    g.sample_size(10);
    g.bench_function("dexterous_mug_handle", |b| {
        b.iter(|| generator.generate(&request).unwrap())
    });
    g.finish();
}

criterion_group!(all, benches);
criterion_main!(all);
