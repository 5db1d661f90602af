//! Franka Panda kinematics against the published numbers (facts.md) and IK round trips.

use std::path::Path;

use nalgebra::Vector3;
use partgrasp::base::math::pose_error;
use partgrasp::model::robot::{DlsIk, InverseKinematics, Robot};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn panda() -> Robot {
    Robot::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("robots/franka_panda"))
        .expect("panda loads")
}

fn flange(robot: &Robot, arm_q: &[f64]) -> Vector3<f64> {
    let q = robot.full_q(arm_q, 0.0);
    let link8 = robot.model.link_index("panda_link8").unwrap();
    robot.model.link_poses(&q)[link8].translation.vector
}

#[test]
fn flange_at_zero_configuration_matches_published_kinematics() {
    let robot = panda();
    let p = flange(&robot, &[0.0; 7]);
    assert!(
        (p - Vector3::new(0.088, 0.0, 0.926)).norm() < 5e-4,
        "flange at q=0: {p:?}"
    );
}

#[test]
fn flange_and_tcp_at_ready_pose_match_published_kinematics() {
    let robot = panda();
    let ready = robot.arm_q(&robot.home);
    let p = flange(&robot, &ready);
    assert!(
        (p - Vector3::new(0.3069, 0.0, 0.5903)).norm() < 5e-4,
        "flange at ready: {p:?}"
    );
    let tcp = robot.arm.forward(&robot.model, &ready).translation.vector;
    assert!(
        (tcp - Vector3::new(0.3069, 0.0, 0.4869)).norm() < 5e-4,
        "tcp at ready: {tcp:?}"
    );
}

#[test]
fn ik_round_trips_random_reachable_poses() {
    let robot = panda();
    let ik = DlsIk::default();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let seed = robot.arm_q(&robot.home);
    let n = 1000;
    let mut ok = 0;
    let mut worst_failures = Vec::new();
    for k in 0..n {
        let q: Vec<f64> = (0..7)
            .map(|i| rng.random_range(robot.arm.lower[i]..=robot.arm.upper[i]))
            .collect();
        let target = robot.arm.forward(&robot.model, &q);
        match ik.solve(&robot.model, &robot.arm, &target, &seed, k) {
            Ok(sol) => {
                assert!(
                    sol.iter()
                        .enumerate()
                        .all(|(i, v)| *v >= robot.arm.lower[i] && *v <= robot.arm.upper[i]),
                    "solution outside joint limits"
                );
                let (dp, dr) = pose_error(&robot.arm.forward(&robot.model, &sol), &target);
                if dp < 5e-4 && dr < 5e-3 {
                    ok += 1;
                } else {
                    worst_failures.push((dp, dr));
                }
            }
            Err(_) => worst_failures.push((f64::NAN, f64::NAN)),
        }
    }
    let rate = ok as f64 / n as f64;
    println!("IK round trip: {ok}/{n} converged ({:.1} %)", 100.0 * rate);
    assert!(
        rate >= 0.99,
        "only {ok}/{n} converged; failures {worst_failures:?}"
    );
}

#[test]
fn ik_prefers_the_solution_nearest_the_seed() {
    let robot = panda();
    let ik = DlsIk::default();
    let ready = robot.arm_q(&robot.home);
    // A target a few centimetres from the ready pose: the answer must stay on the ready pose's branch.
    let mut target = robot.arm.forward(&robot.model, &ready);
    target.translation.vector += Vector3::new(0.03, -0.02, 0.02);
    let sol = ik
        .solve(&robot.model, &robot.arm, &target, &ready, 1)
        .unwrap();
    let dist = sol
        .iter()
        .zip(&ready)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(dist < 0.3, "jumped {dist} rad away from the seed");
}
