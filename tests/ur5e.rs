//! UR5e kinematics (robots/ur5e_shadow/ur5e.urdf) against UR's published DH numbers (facts.md), and the
//! closed-form IK: all 8 branches of 1000 random poses checked against forward kinematics.

use std::path::Path;

use nalgebra::Vector3;
use partgrasp::base::math::{pose_error, Iso};
use partgrasp::model::robot::{InverseKinematics, RobotModel, SerialChain, UrAnalyticIk};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::{PI, TAU};

fn ur5e() -> (RobotModel, SerialChain) {
    let model = RobotModel::from_urdf(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("robots/ur5e_shadow/ur5e.urdf"),
    )
    .expect("ur5e loads");
    let flange = model.link_index("flange").expect("flange link");
    let chain = SerialChain::new(&model, flange, Iso::identity());
    (model, chain)
}

#[test]
fn flange_at_zero_configuration_matches_published_kinematics() {
    let (model, chain) = ur5e();
    assert_eq!(chain.ndof(), 6);
    let p = chain.forward(&model, &[0.0; 6]).translation.vector;
    let published = Vector3::new(-0.8172, -0.2329, 0.0628);
    assert!((p - published).norm() < 5e-4, "flange at q = 0: {p:?}");
}

#[test]
fn closed_form_ik_finds_all_eight_branches_of_random_poses() {
    let (model, chain) = ur5e();
    let ik = UrAnalyticIk::new(&model, &chain).expect("the URDF has UR geometry");
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (mut worst, mut branches, mut poses) = (0.0f64, 0usize, 0usize);
    let mut eight = 0usize;
    for _ in 0..1000 {
        let q: Vec<f64> = (0..6).map(|_| rng.random_range(-PI..PI)).collect();
        let target = chain.forward(&model, &q);
        let solutions = ik.solve_all(&target, q[5]);
        poses += 1;
        eight += (solutions.len() == 8) as usize;
        // The generating configuration is among the branches (modulo whole turns).
        let found = solutions.iter().any(|s| {
            s.iter()
                .zip(&q)
                .all(|(a, b)| ((a - b + PI).rem_euclid(TAU) - PI).abs() < 1e-6)
        });
        assert!(found, "q {q:?} not among {solutions:?}");
        for s in &solutions {
            let (dp, dr) = pose_error(&chain.forward(&model, s), &target);
            worst = worst.max(dp);
            assert!(
                dp < 1e-4 && dr < 1e-4,
                "branch {s:?} of {q:?}: {dp} m, {dr} rad"
            );
            branches += 1;
        }
    }
    println!(
        "{poses} poses, {branches} branches checked by FK ({eight} poses with all 8), worst {:.3e} m",
        worst
    );
    // Some branches of a pose lie beyond the elbow's reach (the other shoulder or wrist choice), so
    // not every pose has 8; a good share must, or the branch enumeration is broken.
    assert!(
        eight * 4 > poses,
        "only {eight} of {poses} poses had 8 branches"
    );
    assert!(
        branches >= 4 * poses,
        "{branches} branches for {poses} poses"
    );
    assert!(worst < 1e-4);
}

#[test]
fn closed_form_ik_returns_the_branch_nearest_the_seed_inside_the_limits() {
    let (model, chain) = ur5e();
    let ik = UrAnalyticIk::new(&model, &chain).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for _ in 0..200 {
        // Full ±2π range: the solver must shift angles by whole turns towards the seed.
        let q: Vec<f64> = (0..6).map(|_| rng.random_range(-TAU..TAU)).collect();
        let target = chain.forward(&model, &q);
        let seed: Vec<f64> = q
            .iter()
            .map(|v| v + rng.random_range(-0.05..0.05))
            .collect();
        let got = ik.solve(&model, &chain, &target, &seed, 0).unwrap();
        for (a, b) in got.iter().zip(&q) {
            assert!((a - b).abs() < 1e-6, "got {got:?}, expected {q:?}");
        }
    }
}

#[test]
fn a_chain_that_is_not_a_ur_arm_is_refused_with_a_reason() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let model = RobotModel::from_urdf(&root.join("robots/franka_panda/panda.urdf")).unwrap();
    let hand = model.link_index("panda_hand").unwrap();
    let chain = SerialChain::new(&model, hand, Iso::identity());
    let err = UrAnalyticIk::new(&model, &chain).unwrap_err().to_string();
    assert!(err.contains("closed-form UR IK"), "{err}");
}

/// The planner walks the closed form's branches nearest-first when the nearest collides: every branch
/// reaches the pose, they come sorted by distance to the seed, and the first is what `solve` returns.
#[test]
fn branches_come_nearest_first_and_the_first_is_the_solution() {
    let (model, chain) = ur5e();
    let ik = UrAnalyticIk::new(&model, &chain).expect("the URDF has UR geometry");
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for _ in 0..100 {
        let q: Vec<f64> = (0..6).map(|_| rng.random_range(-PI..PI)).collect();
        let seed: Vec<f64> = q.iter().map(|v| v + rng.random_range(-0.3..0.3)).collect();
        let target = chain.forward(&model, &q);
        let branches = ik
            .solve_branches(&model, &chain, &target, &seed, 0)
            .unwrap();
        assert!(!branches.is_empty());
        let dist =
            |b: &Vec<f64>| -> f64 { b.iter().zip(&seed).map(|(a, s)| (a - s).powi(2)).sum() };
        for w in branches.windows(2) {
            assert!(dist(&w[0]) <= dist(&w[1]));
        }
        for b in &branches {
            let (dp, _) = pose_error(&chain.forward(&model, b), &target);
            assert!(dp < 1e-6, "{dp}");
        }
        assert_eq!(
            ik.solve(&model, &chain, &target, &seed, 0).unwrap(),
            branches[0]
        );
    }
}
