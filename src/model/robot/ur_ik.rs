//! Closed-form inverse kinematics of UR-type arms (UR3e, UR5e, UR10e, …): six revolute joints whose
//! standard DH parameters have α = (π/2, 0, 0, π/2, −π/2), a1 = a4 = a5 = 0 and d2 = d3 = 0 — the
//! geometry solved by Hawkins, "Analytic Inverse Kinematics for the Universal Robots UR-5/UR-10 Arms"
//! (2013): up to 8 solutions (shoulder left/right × wrist up/down × elbow up/down).
//!
//! Our own code because no crate on nalgebra 0.35 offers it (`k` is numeric only, on nalgebra 0.30).
//! The DH numbers are read back from the URDF's joint origins (the URDF is written from UR's DH table),
//! so the robot's geometry exists once. The numeric [`DlsIk`] stays as the fallback.

use nalgebra::{Rotation3, Translation3, UnitQuaternion, Vector3};

use super::ik::{DlsIk, InverseKinematics};
use super::{JointKind, RobotModel, SerialChain};
use crate::base::error::{Error, Result};
use crate::base::math::Iso;

use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// A UR-type arm's DH parameters and the fixed frames around them.
#[derive(Debug, Clone)]
pub struct UrAnalyticIk {
    /// DH parameters of joints 1–5 (joint 6's frame is taken at its own axis, so d6 is not needed).
    d1: f64,
    a2: f64,
    a3: f64,
    d4: f64,
    d5: f64,
    /// The chain's base frame to DH frame 0 (joint 1's frame at rest).
    base_from_dh0: Iso,
    /// Joint 6's child link frame to the chain's tool frame (fixed links and the TCP offset).
    link6_from_tool: Iso,
    /// Position of each of the six joints in the chain's joint vector.
    chain_index: [usize; 6],
    pub fallback: DlsIk,
}

/// DH transform of one joint at angle θ: Rz(θ) · Trans(a, 0, d) · Rx(α).
fn dh(theta: f64, d: f64, a: f64, alpha: f64) -> Iso {
    Iso::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_euler_angles(0.0, 0.0, theta),
    ) * Iso::from_parts(
        Translation3::new(a, 0.0, d),
        UnitQuaternion::from_euler_angles(alpha, 0.0, 0.0),
    )
}

fn wrap(a: f64) -> f64 {
    let w = a.rem_euclid(TAU);
    if w > PI {
        w - TAU
    } else {
        w
    }
}

fn not_ur(message: String) -> Error {
    Error::Kinematics {
        message: format!("closed-form UR IK: {message}"),
    }
}

impl UrAnalyticIk {
    /// Reads the DH parameters off `chain`; an error says how the chain differs from a UR arm.
    pub fn new(model: &RobotModel, chain: &SerialChain) -> Result<Self> {
        // Walk the path: fixed transforms accumulate between movable joints.
        let mut base_from_dh0 = Iso::identity();
        let mut between: Vec<Iso> = Vec::new(); // joint k's child frame → joint k+1's frame
        let mut after = Iso::identity();
        let mut chain_index = Vec::new();
        let mut movable = 0usize;
        for &k in &chain.path {
            let j = &model.joints[k];
            match j.kind {
                JointKind::Fixed => after *= j.parent_from_child(0.0),
                JointKind::Revolute => {
                    if j.mimic.is_some() || j.dof.is_none() {
                        return Err(not_ur(format!("joint {} is coupled", j.name)));
                    }
                    if (j.axis.into_inner() - Vector3::z()).norm() > 1e-9 {
                        return Err(not_ur(format!(
                            "joint {} does not turn about its z",
                            j.name
                        )));
                    }
                    if movable == 0 {
                        base_from_dh0 = after * j.parent_from_joint;
                    } else {
                        between.push(after * j.parent_from_joint);
                    }
                    after = Iso::identity();
                    chain_index.push(movable);
                    movable += 1;
                }
                _ => return Err(not_ur(format!("joint {} is not revolute", j.name))),
            }
        }
        if movable != 6 {
            return Err(not_ur(format!("{movable} movable joints, not 6")));
        }
        // Each link transform must be Trans(a, 0, d) · Rx(α).
        let mut params = Vec::new();
        for (i, t) in between.iter().enumerate() {
            let p = t.translation.vector;
            let r = t.rotation.to_rotation_matrix();
            let x = r * Vector3::x();
            if p.y.abs() > 1e-9 || (x - Vector3::x()).norm() > 1e-9 {
                return Err(not_ur(format!(
                    "link {} is not a standard DH link (Trans(a, 0, d) Rx(alpha))",
                    i + 1
                )));
            }
            let alpha = r[(2, 1)].atan2(r[(1, 1)]);
            params.push((p.x, p.z, alpha));
        }
        let expected_alpha = [FRAC_PI_2, 0.0, 0.0, FRAC_PI_2, -FRAC_PI_2];
        for (i, ((a, d, alpha), want)) in params.iter().zip(expected_alpha).enumerate() {
            let zero_a = matches!(i, 0 | 3 | 4);
            let zero_d = matches!(i, 1 | 2);
            if (alpha - want).abs() > 1e-9
                || (zero_a && a.abs() > 1e-9)
                || (zero_d && d.abs() > 1e-9)
            {
                return Err(not_ur(format!(
                    "link {} has a = {a}, d = {d}, alpha = {alpha}: not the UR geometry",
                    i + 1
                )));
            }
        }
        let chain_index: [usize; 6] = chain_index
            .try_into()
            .map_err(|_| not_ur("joint count".into()))?;
        Ok(UrAnalyticIk {
            d1: params[0].1,
            a2: params[1].0,
            a3: params[2].0,
            d4: params[3].1,
            d5: params[4].1,
            base_from_dh0,
            link6_from_tool: after * chain.tip_from_tool,
            chain_index,
            fallback: DlsIk::default(),
        })
    }

    /// Every solution (up to 8, each angle in (−π, π]) reaching `base_from_tool`; `q6_if_singular` is
    /// used for joint 6 when the wrist is singular (θ5 = 0, where only θ4 + θ6 is determined).
    pub fn solve_all(&self, base_from_tool: &Iso, q6_if_singular: f64) -> Vec<[f64; 6]> {
        let t = self.base_from_dh0.inverse() * base_from_tool * self.link6_from_tool.inverse();
        let r = t.rotation.to_rotation_matrix();
        let (x6, y6, z6) = (r * Vector3::x(), r * Vector3::y(), r * Vector3::z());
        // Joint 6's frame sits at the wrist-2/wrist-3 axes' intersection (DH frame 5's origin).
        let p05 = t.translation.vector;
        let radius = p05.x.hypot(p05.y);
        let mut out = Vec::new();
        if radius < self.d4.abs() {
            return out;
        }
        let psi = p05.y.atan2(p05.x);
        let phi = (self.d4 / radius).clamp(-1.0, 1.0).acos();
        for s1 in [1.0, -1.0] {
            let q1 = psi + s1 * phi + FRAC_PI_2;
            // z1 (the axis of joints 2–4) in the base frame.
            let z1 = Vector3::new(q1.sin(), -q1.cos(), 0.0);
            let c5 = z6.dot(&z1).clamp(-1.0, 1.0);
            for s5 in [1.0, -1.0] {
                let q5 = s5 * c5.acos();
                let sin5 = q5.sin();
                // z1 in frame 6 is (s5 c6, −s5 s6, c5).
                let q6 = if sin5.abs() < 1e-10 {
                    q6_if_singular
                } else {
                    (-y6.dot(&z1) / sin5).atan2(x6.dot(&z1) / sin5)
                };
                // Frame 4 in frame 1, then the planar elbow.
                let t01 = dh(q1, self.d1, 0.0, FRAC_PI_2);
                let t45 = dh(q5, self.d5, 0.0, -FRAC_PI_2);
                let t56 = dh(q6, 0.0, 0.0, 0.0);
                let t14 = t01.inverse() * t * t56.inverse() * t45.inverse();
                let p13 = t14.translation.vector - Vector3::new(0.0, 0.0, self.d4);
                let c3 = (p13.x * p13.x + p13.y * p13.y - self.a2 * self.a2 - self.a3 * self.a3)
                    / (2.0 * self.a2 * self.a3);
                // Beyond the elbow's reach for this shoulder and wrist: no branch here.
                if c3.abs() > 1.0 + 1e-12 {
                    continue;
                }
                let c3 = c3.clamp(-1.0, 1.0);
                for s3 in [1.0, -1.0] {
                    let q3 = s3 * c3.acos();
                    let q2 = p13.y.atan2(p13.x)
                        - (self.a3 * q3.sin()).atan2(self.a2 + self.a3 * q3.cos());
                    // R14 = Rz(θ2 + θ3 + θ4) · Rx(π/2).
                    let rz = t14.rotation.to_rotation_matrix()
                        * Rotation3::from_euler_angles(-FRAC_PI_2, 0.0, 0.0);
                    let q234 = rz[(1, 0)].atan2(rz[(0, 0)]);
                    let q4 = q234 - q2 - q3;
                    out.push([q1, q2, q3, q4, q5, q6].map(wrap));
                }
            }
        }
        out
    }
}

impl InverseKinematics for UrAnalyticIk {
    /// The closed-form branch nearest `seed` (each angle shifted by whole turns towards the seed, inside
    /// the joint limits) whose forward kinematics reaches the target; the numeric solver if none does
    /// (a target beyond reach gets the numeric solver's error).
    fn solve(
        &self,
        model: &RobotModel,
        chain: &SerialChain,
        base_from_tool: &Iso,
        seed: &[f64],
        rng_seed: u64,
    ) -> Result<Vec<f64>> {
        let mut all = self.solve_branches(model, chain, base_from_tool, seed, rng_seed)?;
        Ok(all.swap_remove(0))
    }

    /// All branches that reach the target inside the limits, nearest to `seed` first; the numeric
    /// solver's one solution when none does.
    fn solve_branches(
        &self,
        model: &RobotModel,
        chain: &SerialChain,
        base_from_tool: &Iso,
        seed: &[f64],
        rng_seed: u64,
    ) -> Result<Vec<Vec<f64>>> {
        let q6_seed = seed.get(self.chain_index[5]).copied().unwrap_or(0.0);
        let mut found: Vec<(f64, Vec<f64>)> = Vec::new();
        for branch in self.solve_all(base_from_tool, q6_seed) {
            let mut q = seed.to_vec();
            let mut inside = true;
            for (k, &angle) in branch.iter().enumerate() {
                let i = self.chain_index[k];
                let s = seed[i];
                // The whole-turn shift of `angle` nearest the seed, then into the limits.
                let mut v = angle + TAU * ((s - angle) / TAU).round();
                while v > chain.upper[i] {
                    v -= TAU;
                }
                while v < chain.lower[i] {
                    v += TAU;
                }
                inside &= v <= chain.upper[i];
                q[i] = v;
            }
            if !inside {
                continue;
            }
            let reached = chain.forward(model, &q);
            let (dp, dr) = crate::base::math::pose_error(&reached, base_from_tool);
            if dp > 1e-7 || dr > 1e-7 {
                continue;
            }
            let dist: f64 = q.iter().zip(seed).map(|(a, b)| (a - b).powi(2)).sum();
            found.push((dist, q));
        }
        if found.is_empty() {
            return Ok(vec![self.fallback.solve(
                model,
                chain,
                base_from_tool,
                seed,
                rng_seed,
            )?]);
        }
        // Stable on ties: branches keep the closed form's order.
        found.sort_by(|a, b| a.0.total_cmp(&b.0));
        Ok(found.into_iter().map(|(_, q)| q).collect())
    }
}
