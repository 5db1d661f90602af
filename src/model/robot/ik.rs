//! Inverse kinematics behind a trait, so a closed-form solver (e.g. the UR5e's) can sit beside the
//! numeric one.
//!
//! [`DlsIk`] is damped least squares (Levenberg–Marquardt style adaptive damping) with joint limits
//! enforced by clamping, and seeded random restarts. We do not use the `k` crate: it pins nalgebra 0.30 and
//! has no restarts (it missed ~25 % of full-range targets when measured here).

use nalgebra::{DVector, Matrix6, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{RobotModel, SerialChain};
use crate::base::error::{Error, Result};
use crate::base::math::Iso;

pub trait InverseKinematics {
    /// Chain joint values reaching `base_from_tool`, nearest to `seed` among those found.
    /// `rng_seed` makes restarts reproducible.
    fn solve(
        &self,
        model: &RobotModel,
        chain: &SerialChain,
        base_from_tool: &Iso,
        seed: &[f64],
        rng_seed: u64,
    ) -> Result<Vec<f64>>;

    /// Every distinct solution the solver knows for `base_from_tool`, nearest to `seed` first (a
    /// closed form's branches); by default the one [`Self::solve`] finds. A planner walks these when the
    /// nearest one collides.
    fn solve_branches(
        &self,
        model: &RobotModel,
        chain: &SerialChain,
        base_from_tool: &Iso,
        seed: &[f64],
        rng_seed: u64,
    ) -> Result<Vec<Vec<f64>>> {
        Ok(vec![self.solve(
            model,
            chain,
            base_from_tool,
            seed,
            rng_seed,
        )?])
    }
}

#[derive(Debug, Clone, Copy)]
pub struct DlsIk {
    pub max_iterations: usize,
    pub restarts: usize,
    /// Converged when position error < `position_tolerance` (m) and rotation error < `rotation_tolerance` (rad).
    pub position_tolerance: f64,
    pub rotation_tolerance: f64,
    /// How many converged solutions to collect from restarts before picking the nearest one.
    pub solutions_wanted: usize,
}

impl Default for DlsIk {
    fn default() -> Self {
        DlsIk {
            max_iterations: 150,
            restarts: 40,
            position_tolerance: 1e-5,
            rotation_tolerance: 1e-4,
            solutions_wanted: 3,
        }
    }
}

/// Twist-like error (position; axis·angle), base frame.
fn error6(current: &Iso, target: &Iso) -> Vector6<f64> {
    let dp = target.translation.vector - current.translation.vector;
    let dr = (target.rotation * current.rotation.inverse()).scaled_axis();
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

impl DlsIk {
    /// One damped-least-squares descent from `q0`. Returns the final configuration and its errors.
    fn descend(
        &self,
        model: &RobotModel,
        chain: &SerialChain,
        target: &Iso,
        q0: &[f64],
    ) -> (Vec<f64>, f64, f64) {
        let n = chain.ndof();
        let mut q = DVector::from_column_slice(q0);
        let mut lambda = 1e-2;
        let (pose, mut jac) = chain.forward_with_jacobian(model, q.as_slice());
        let mut e = error6(&pose, target);
        let mut cost = e.norm_squared();
        for _ in 0..self.max_iterations {
            if e.fixed_rows::<3>(0).norm() < self.position_tolerance
                && e.fixed_rows::<3>(3).norm() < self.rotation_tolerance
            {
                break;
            }
            let jjt: Matrix6<f64> = &jac * jac.transpose();
            let damped = jjt + Matrix6::identity() * (lambda * lambda);
            let Some(chol) = damped.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let y = chol.solve(&e);
            let dq = jac.transpose() * y;
            let mut trial = &q + &dq;
            for i in 0..n {
                trial[i] = trial[i].clamp(chain.lower[i], chain.upper[i]);
            }
            let (tp, tj) = chain.forward_with_jacobian(model, trial.as_slice());
            let te = error6(&tp, target);
            let tc = te.norm_squared();
            if tc < cost {
                q = trial;
                jac = tj;
                e = te;
                cost = tc;
                lambda = (lambda * 0.3).max(1e-6);
            } else {
                lambda = (lambda * 4.0).min(1e3);
            }
        }
        (
            q.as_slice().to_vec(),
            e.fixed_rows::<3>(0).norm(),
            e.fixed_rows::<3>(3).norm(),
        )
    }
}

impl InverseKinematics for DlsIk {
    fn solve(
        &self,
        model: &RobotModel,
        chain: &SerialChain,
        target: &Iso,
        seed: &[f64],
        rng_seed: u64,
    ) -> Result<Vec<f64>> {
        let converged = |p: f64, r: f64| {
            p < self.position_tolerance * 10.0 && r < self.rotation_tolerance * 10.0
        };
        let (q, p, r) = self.descend(model, chain, target, seed);
        if converged(p, r) {
            return Ok(q);
        }
        let mut best_err = (p, r);
        let mut rng = ChaCha8Rng::seed_from_u64(rng_seed);
        let mut found: Vec<Vec<f64>> = Vec::new();
        let mut tries = 1;
        for _ in 0..self.restarts {
            tries += 1;
            let start: Vec<f64> = (0..chain.ndof())
                .map(|i| {
                    let (lo, hi) = (
                        chain.lower[i].max(-std::f64::consts::PI),
                        chain.upper[i].min(std::f64::consts::PI),
                    );
                    rng.random_range(lo..=hi)
                })
                .collect();
            let (q, p, r) = self.descend(model, chain, target, &start);
            if converged(p, r) {
                found.push(q);
                if found.len() >= self.solutions_wanted {
                    break;
                }
            } else if p + 0.1 * r < best_err.0 + 0.1 * best_err.1 {
                best_err = (p, r);
            }
        }
        let dist = |q: &Vec<f64>| {
            q.iter()
                .zip(seed)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
        };
        found
            .into_iter()
            .min_by(|a, b| dist(a).total_cmp(&dist(b)))
            .ok_or(Error::NotConverged {
                tries,
                position_error: best_err.0,
                rotation_error: best_err.1,
            })
    }
}
