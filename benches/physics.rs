//! The two physics engines on the same work: one simulated second of the settled hammer scene with the
//! robot holding its home pose (stepping alone), and the same full grasp episode (settle, observe,
//! capture, plan, approach, close, lift, hold). MuJoCo runs in the default build (feature `mujoco`).
//!
//! Run: `cargo bench --bench physics` (rapier only with `--no-default-features`).

use std::path::Path;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use partgrasp::model::scene::Scene;
use partgrasp::run::scenario::Scenario;
use partgrasp::stage::physics::{EngineKind, PhysicsSettings};

fn engines() -> Vec<EngineKind> {
    [EngineKind::Rapier, EngineKind::Mujoco]
        .into_iter()
        .filter(|e| e.available())
        .collect()
}

fn benches(c: &mut Criterion) {
    let mut s = Scenario::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/smoke.toml"))
        .expect("smoke scenario");
    s.specs.retain(|e| e.object == "hammer" && e.placement == 0);
    let rig = s.rigs["franka_panda"].clone();
    let scene = Scene::place(&s.layout, &s.objects["hammer"], s.specs[0].placement_seed);
    let settings = PhysicsSettings::default();
    let mut g = c.benchmark_group("physics");
    g.sample_size(10).measurement_time(Duration::from_secs(15));
    for engine in engines() {
        g.bench_function(format!("{}_step_1s", engine.name()), |b| {
            b.iter(|| {
                let mut e = engine
                    .build(&scene, &rig.robot, &rig.robot.home, &settings)
                    .expect("engine");
                for _ in 0..(1.0 / settings.dt).round() as usize {
                    e.step().expect("step");
                }
                e.object_pose()
            })
        });
        let mut spec = s.specs[0].clone();
        spec.engine = engine;
        let r = s.run_one(&spec).expect("episode");
        println!(
            "\n{}: hammer episode {} ({} s simulated, {:.0} ms wall: execute {:.0} ms, settle+observe {:.0} ms)",
            engine.name(),
            if r.success { "success" } else { "failure" },
            r.sim_time_s,
            r.total_ms,
            r.execute_ms,
            r.settle_ms
        );
        g.bench_function(format!("{}_hammer_episode", engine.name()), |b| {
            b.iter(|| s.run_one(&spec))
        });
    }
    g.finish();
}

criterion_group!(physics, benches);
criterion_main!(physics);
