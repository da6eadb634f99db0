//! Exact derivatives of a rollout's final outputs with respect to the trajectory parameters:
//! the base attitude and position at t_f and the end-effector pose there.
//!
//! Forward sensitivities through the discrete Magnus rollout (so they are the derivatives of
//! what [`crate::rollout`] computes, not of the continuous flow):
//! - each joint's angle depends only on its own 1 + K parameters
//!   ([`Trajectory::joint_sensitivity`]), so a node's rate change is
//!   δω = Σ_i (∂ω/∂θ_i δθ_i + ∂ω/∂θ̇_i δθ̇_i) ([`base_rate_derivatives`]);
//! - a step Q ← Q ⊗ E, E = Exp(−2Ω) (rotation-vector form of exp(−Ω)), takes the right
//!   tangent δφ of Q (Q' = Q ⊗ Exp(δφ)) to R(E)ᵀ δφ + J_r(−2Ω) (−2 δΩ), with δΩ from the
//!   derivative of the Magnus exponent ([`magnus6_exponent`]);
//! - base position r0 = r_G − R(Q) g(θ_f) and the end-effector pose follow from (Q, θ_f) in
//!   closed form ([`EndJacobians`]).
//!
//! Cost: the node derivatives are O(n²) per node, the tangent update O(P) per step for P
//! parameters.
use nalgebra::{Matrix3, Matrix3xX, Quaternion, Vector3};

use crate::error::{Error, Result};
use crate::kinematics::{com_offset, EndJacobians};
use crate::momentum::{base_rate_derivatives, RateScratch};
use crate::quat;
use crate::rollout::{magnus6_exponent, GAUSS3};
use crate::trajectory::Trajectory;

/// A rollout's final outputs and their derivatives. Parameters are laid out per joint,
/// [p_i, c_i1, …, c_iK] for joint i at columns i(1 + K) .. (i + 1)(1 + K) (p_i = β_i for the
/// paper family, θf_i for the joint family).
#[derive(Clone, Debug)]
pub struct Sensitivity {
    /// 1 + K.
    pub per_joint: usize,
    /// Final base attitude and the right tangent of its change, Q(x + δ) ≈ Q ⊗ Exp(d_phi δ)
    /// (base frame), 3 × P.
    pub quat: Quaternion<f64>,
    pub d_phi: Matrix3xX<f64>,
    /// Final joint angles; ∂θ_f,i / ∂(p_i, c_i·), n × (1 + K) row-major.
    pub theta_f: Vec<f64>,
    pub d_theta_f: Vec<f64>,
    /// Final base CoM position (inertial) and its Jacobian, 3 × P.
    pub pos: Vector3<f64>,
    pub d_pos: Matrix3xX<f64>,
    /// Final end-effector position (inertial) and its Jacobian, 3 × P.
    pub ee_pos: Vector3<f64>,
    pub d_ee_pos: Matrix3xX<f64>,
    /// Final end-effector rotation (to the inertial frame) and the right tangent of its
    /// change in the end-effector frame, 3 × P.
    pub ee_rot: Matrix3<f64>,
    pub d_ee_rot: Matrix3xX<f64>,
    /// With nodes: the base attitude at the end of every step k = 1..=steps and its right
    /// tangent (3 × P); empty without.
    pub nodes: Vec<(Quaternion<f64>, Matrix3xX<f64>)>,
}

/// The final base state and end-effector pose of the Magnus rollout of `traj` with `steps`
/// steps, with their exact derivatives with respect to the trajectory parameters.
pub fn rollout_sensitivity(
    robot: &crate::robot::Robot,
    traj: &Trajectory,
    steps: usize,
) -> Result<Sensitivity> {
    rollout_sensitivity_with(robot, traj, steps, false)
}

/// [`rollout_sensitivity`], with `nodes` also the attitude at every step's end and its
/// derivatives (what the whole-motion objectives of [`crate::disturbance`] need).
pub fn rollout_sensitivity_with(
    robot: &crate::robot::Robot,
    traj: &Trajectory,
    steps: usize,
    nodes: bool,
) -> Result<Sensitivity> {
    if steps == 0 {
        return Err(Error::invalid("steps", "must be at least 1"));
    }
    let n = robot.dof();
    if traj.dof() != n {
        return Err(Error::invalid(
            "trajectory",
            format!("has {} joints, the robot {}", traj.dof(), n),
        ));
    }
    let pj = 1 + traj.k;
    let np = n * pj;
    let h = traj.tf / steps as f64;
    let (mut q, mut dq, mut ddq) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut scratch = RateScratch::default();
    let mut d_theta = [
        vec![Vector3::zeros(); n],
        vec![Vector3::zeros(); n],
        vec![Vector3::zeros(); n],
    ];
    let mut d_rate = d_theta.clone();
    // Per node m and joint i: (∂θ_i, ∂θ̇_i) per parameter, (1 + K) each.
    let mut sens = vec![(0.0, 0.0, 0.0); pj];
    let mut node_sens = vec![vec![(0.0, 0.0); np]; 3];
    let mut qb = Quaternion::identity();
    let mut d_phi = Matrix3xX::<f64>::zeros(np);
    let mut step_jac = Matrix3xX::<f64>::zeros(np);
    let mut w = [Vector3::zeros(); 3];
    let mut node_out = Vec::with_capacity(if nodes { steps } else { 0 });
    for s in 0..steps {
        let t = s as f64 * h;
        for (m, c) in GAUSS3.iter().enumerate() {
            let tm = t + c * h;
            traj.evaluate(tm, &mut q, &mut dq, &mut ddq);
            w[m] = base_rate_derivatives(
                robot,
                &q,
                &dq,
                &mut scratch,
                &mut d_theta[m],
                &mut d_rate[m],
            );
            for i in 0..n {
                traj.joint_sensitivity(i, tm, &mut sens);
                for (slot, (a, b, _)) in node_sens[m][i * pj..(i + 1) * pj].iter_mut().zip(&sens) {
                    *slot = (*a, *b);
                }
            }
        }
        let omega = magnus6_exponent(h, &w, None);
        let e = quat::exp_pure(&-omega);
        // δε = J_r(−2Ω) (−2 δΩ); δΩ is linear in the node rates, so take its 3 × 3 blocks.
        let jr = quat::right_jacobian(&(omega * -2.0)) * -2.0;
        let mut blocks = [Matrix3::zeros(); 3];
        for (m, block) in blocks.iter_mut().enumerate() {
            for c in 0..3 {
                let mut dw = [Vector3::zeros(); 3];
                dw[m][c] = 1.0;
                block.set_column(c, &(jr * magnus6_exponent(h, &w, Some(&dw))));
            }
        }
        step_jac.fill(0.0);
        for m in 0..3 {
            for i in 0..n {
                let a = blocks[m] * d_theta[m][i];
                let b = blocks[m] * d_rate[m][i];
                for (col, (dth, ddth)) in node_sens[m][i * pj..(i + 1) * pj].iter().enumerate() {
                    let v = a * *dth + b * *ddth;
                    let j = i * pj + col;
                    for r in 0..3 {
                        step_jac[(r, j)] += v[r];
                    }
                }
            }
        }
        let rt = quat::rotation(&e).transpose();
        d_phi = rt * &d_phi + &step_jac;
        qb *= e;
        if nodes {
            node_out.push((qb, d_phi.clone()));
        }
    }
    // Final configuration.
    let theta_f = traj.final_angles();
    let mut d_theta_f = vec![0.0; np];
    for i in 0..n {
        traj.joint_sensitivity(i, traj.tf, &mut sens);
        for (slot, (a, _, _)) in d_theta_f[i * pj..(i + 1) * pj].iter_mut().zip(&sens) {
            *slot = *a;
        }
    }
    let end = EndJacobians::compute(robot, &theta_f);
    let r = quat::rotation(&qb);
    // r0 = r_G − R g(θ_f), r_G = g(θ0); δr0 = R [g]× δφ − R ∂g δθ_f.
    let r_g = com_offset(robot, &traj.theta0);
    let g = end.com_offset;
    let pos = r_g - r * g;
    let pe_b = end.end_effector.p;
    let ee_pos = pos + r * pe_b;
    // δp_e = R ([g − p_e]× δφ + (∂p_e − ∂g) δθ_f); δχ = R_ebᵀ (δφ + Σ z_i δθ_f,i).
    let kp = r * g.cross_matrix();
    let ke = r * (g - pe_b).cross_matrix();
    let reb_t = end.end_effector.r.transpose();
    let mut d_pos = kp * &d_phi;
    let mut d_ee_pos = ke * &d_phi;
    let mut d_ee_rot = reb_t * &d_phi;
    for i in 0..n {
        let dg = r * end.d_com_offset[i];
        let dp = r * (end.d_position[i] - end.d_com_offset[i]);
        let dr = reb_t * end.d_rotation[i];
        for col in 0..pj {
            let j = i * pj + col;
            let f = d_theta_f[j];
            for c in 0..3 {
                d_pos[(c, j)] -= dg[c] * f;
                d_ee_pos[(c, j)] += dp[c] * f;
                d_ee_rot[(c, j)] += dr[c] * f;
            }
        }
    }
    Ok(Sensitivity {
        per_joint: pj,
        quat: qb,
        d_phi,
        theta_f,
        d_theta_f,
        pos,
        d_pos,
        ee_pos,
        d_ee_pos,
        ee_rot: r * end.end_effector.r,
        d_ee_rot,
        nodes: node_out,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn magnus_exponent_tangent_and_right_jacobian_match_differences() {
        let h = 0.7;
        let w = [
            Vector3::new(0.3, -0.2, 0.5),
            Vector3::new(0.1, 0.4, -0.3),
            Vector3::new(-0.2, 0.6, 0.2),
        ];
        let dw = [
            Vector3::new(0.2, 0.1, -0.4),
            Vector3::new(-0.3, 0.2, 0.1),
            Vector3::new(0.5, -0.1, 0.3),
        ];
        let e = 1e-6;
        let shift = |s: f64| [0, 1, 2].map(|m| w[m] + dw[m] * s);
        let fd = (magnus6_exponent(h, &shift(e), None) - magnus6_exponent(h, &shift(-e), None))
            / (2.0 * e);
        let ex = magnus6_exponent(h, &w, Some(&dw));
        assert!((fd - ex).norm() < 1e-9, "{fd} {ex}");
        // Right tangent of exp_pure(−Ω): E(Ω + δ) = E(Ω) ⊗ Exp(J_r(−2Ω)(−2δ)).
        let om = magnus6_exponent(h, &w, None);
        let d = Vector3::new(0.3, -0.5, 0.2);
        let ep = quat::exp_pure(&-(om + d * e));
        let em = quat::exp_pure(&-(om - d * e));
        // Small relative rotations from the quaternion's vector part (2 v to third order).
        let rel = |q: Quaternion<f64>| (quat::exp_pure(&-om).conjugate() * q).imag() * 2.0;
        let fd = (rel(ep) - rel(em)) / (2.0 * e);
        let ex = quat::right_jacobian(&(om * -2.0)) * (d * -2.0);
        assert!((fd - ex).norm() < 1e-8, "{fd} {ex}");
    }
}
