//! The momentum map of the free-floating system (eq 8–10, SpaceDyn form), written in the base
//! frame, where it depends on θ alone and not on the base attitude.
//!
//! With no external force and the system at rest at t = 0, linear and angular momentum stay
//! zero: H_b [v0; ω0] + H_bm θ̇ = 0. Rather than forming H_b and H_bm, [`base_velocity`]
//! accumulates in one O(n) pass the momentum the arm's relative motion carries and the
//! system's inertia about its CoM, then solves one 3 × 3 system.
use nalgebra::{DMatrix, Matrix3, Vector3};

use crate::kinematics::{for_each_link, Kinematics};
use crate::robot::{Frame, Robot};

/// Base twist (v0, ω0) in the base frame: v0 is the velocity of the base CoM, ω0 the base
/// angular velocity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BaseTwist {
    pub v: Vector3<f64>,
    pub w: Vector3<f64>,
}

/// Eq 9: the base twist [v0; ω0] = −H_b⁻¹ H_bm θ̇ that keeps total momentum zero, in the base
/// frame. One pass over the chain, no heap allocation.
///
/// With ρ_k the link CoMs and v_k, ω_k the link velocities the joints alone cause (base at
/// rest), P_r = Σ m_k v_k, L_r = Σ (I_k ω_k + m_k ρ_k × v_k) and r_g = Σ m_k ρ_k / M, zero
/// momentum gives A ω0 = −(L_r − r_g × P_r), with A the system inertia about its CoM, and
/// v0 = −ω0 × r_g − P_r / M.
#[inline]
pub fn base_velocity(robot: &Robot, q: &[f64], dq: &[f64]) -> BaseTwist {
    let mut w_rel = Vector3::zeros(); // Σ_{j≤k} z_j θ̇_j
    let mut s = Vector3::zeros(); // Σ_{j≤k} (z_j θ̇_j) × a_j, so v(x) = w_rel × x − s
    let mut m_rho = Vector3::zeros();
    let mut p_rel = Vector3::zeros();
    let mut l_rel = Vector3::zeros();
    let mut inertia = robot.base_inertia;
    let mut second = Matrix3::zeros();
    let mut m_rho_sq = 0.0;
    for_each_link(robot, q, |k, l| {
        let j = &robot.joints[k];
        let wz = l.axis * dq[k];
        w_rel += wz;
        s += wz.cross(&l.axis_point);
        let rho = l.com;
        let v = w_rel.cross(&rho) - s;
        let r = &l.frame.r;
        // The link inertia in the base frame, R I Rᵀ.
        let ib = match &j.inertia_diagonal {
            Some(d) => {
                let mut rd = *r;
                for c in 0..3 {
                    rd.column_mut(c).scale_mut(d[c]);
                }
                rd * r.transpose()
            }
            None => r * j.inertia * r.transpose(),
        };
        let m_r = j.mass * rho;
        m_rho += m_r;
        p_rel += j.mass * v;
        l_rel += ib * w_rel + m_r.cross(&v);
        inertia += ib;
        // Σ m ρ ρᵀ and Σ m |ρ|², for the parallel-axis terms m (|ρ|² E − ρ ρᵀ).
        second += m_r * rho.transpose();
        m_rho_sq += m_r.dot(&rho);
    });
    let mass = robot.total_mass;
    let rg = m_rho / mass;
    // A = I0 + Σ (I_k + m_k (|ρ_k|² E − ρ_k ρ_kᵀ)) − M (|r_g|² E − r_g r_gᵀ)
    let a = inertia - second
        + m_rho * rg.transpose()
        + Matrix3::from_diagonal_element(m_rho_sq - mass * rg.norm_squared());
    let b = l_rel - rg.cross(&p_rel);
    let w = -solve_spd3(&a, &b);
    let v = -w.cross(&rg) - p_rel / mass;
    BaseTwist { v, w }
}

/// Solves A x = b for a symmetric positive definite 3 × 3 A (Cholesky, no allocation).
#[inline(always)]
fn solve_spd3(a: &Matrix3<f64>, b: &Vector3<f64>) -> Vector3<f64> {
    match a.cholesky() {
        Some(c) => c.solve(b),
        // A is an inertia about the system CoM and so positive definite for a valid robot;
        // fall back to LU should rounding ever say otherwise.
        None => a.lu().solve(b).unwrap_or_else(Vector3::zeros),
    }
}

/// Eq 10: the generalized Jacobian J* = J_s − J_b H_b⁻¹ H_bm (6 × n) mapping θ̇ to the
/// end-effector twist [v_e; ω_e], expressed in the frame of `base` (its rotation; pass
/// `Frame::identity()` for the base frame).
pub fn generalized_jacobian(robot: &Robot, q: &[f64], base: &Frame) -> DMatrix<f64> {
    let n = robot.dof();
    let kin = Kinematics::compute(robot, q, &Frame::identity());
    let pe = kin.end_effector.p;
    let mut jac = DMatrix::zeros(6, n);
    let mut e = vec![0.0; n];
    for col in 0..n {
        e.fill(0.0);
        e[col] = 1.0;
        let tw = base_velocity(robot, q, &e);
        // J_b [v0; ω0]: the end-effector moves with the base as a rigid body.
        let mut v = tw.v + tw.w.cross(&pe);
        let mut w = tw.w;
        // J_s column: joint `col` turning with the base at rest.
        let z = kin.axes[col];
        v += z.cross(&(pe - kin.axis_points[col]));
        w += z;
        let (v, w) = (base.r * v, base.r * w);
        for r in 0..3 {
            jac[(r, col)] = v[r];
            jac[(r + 3, col)] = w[r];
        }
    }
    jac
}
