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
    let m = Momentum::accumulate(robot, q, dq, |_, _| {});
    let w = -solve_spd3(&m.a, &m.b);
    let v = -w.cross(&m.rg) - m.p_rel / robot.total_mass;
    BaseTwist { v, w }
}

/// The sums of eq 9 over the chain: A (the system inertia about its CoM), b = L_r − r_g × P_r,
/// r_g, P_r and Σ m_k ρ_k, so that A ω0 = −b.
struct Momentum {
    a: Matrix3<f64>,
    b: Vector3<f64>,
    rg: Vector3<f64>,
    p_rel: Vector3<f64>,
    m_rho: Vector3<f64>,
}

impl Momentum {
    /// One pass over the chain; `link(k, state)` sees each link's values as they are formed.
    #[inline(always)]
    fn accumulate(
        robot: &Robot,
        q: &[f64],
        dq: &[f64],
        mut link: impl FnMut(usize, LinkState),
    ) -> Momentum {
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
            link(
                k,
                LinkState {
                    z: l.axis,
                    a: l.axis_point,
                    rho,
                    ib,
                    w_rel,
                    s,
                    v,
                    mass: j.mass,
                },
            );
        });
        let mass = robot.total_mass;
        let rg = m_rho / mass;
        // A = I0 + Σ (I_k + m_k (|ρ_k|² E − ρ_k ρ_kᵀ)) − M (|r_g|² E − r_g r_gᵀ)
        let a = inertia - second
            + m_rho * rg.transpose()
            + Matrix3::from_diagonal_element(m_rho_sq - mass * rg.norm_squared());
        Momentum {
            a,
            b: l_rel - rg.cross(&p_rel),
            rg,
            p_rel,
            m_rho,
        }
    }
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

/// Per-link values of one chain pass that the derivatives of eq 9 reuse.
#[derive(Clone, Debug, Default)]
struct LinkState {
    z: Vector3<f64>,
    a: Vector3<f64>,
    rho: Vector3<f64>,
    ib: Matrix3<f64>,
    w_rel: Vector3<f64>,
    s: Vector3<f64>,
    v: Vector3<f64>,
    mass: f64,
}

/// Reusable buffers of [`base_rate_derivatives`], so the rollout's derivative pass does not
/// allocate per node.
#[derive(Clone, Debug, Default)]
pub struct RateScratch {
    links: Vec<LinkState>,
}

/// Derivatives of the base angular velocity of eq 9 (base frame): returns ω0 and writes
/// ∂ω0/∂θ_i into `d_theta[i]` and ∂ω0/∂θ̇_i into `d_rate[i]` (ω0 is linear in θ̇, so the
/// latter are the angular rows of −H_b⁻¹ H_bm).
///
/// Exact forward sensitivities, O(n²): turning joint i rotates every body beyond it rigidly
/// about the joint's axis line (z_i, a_i), so a distal point x moves by z_i × (x − a_i), a
/// distal direction u by z_i × u and a distal inertia I by [z_i]× I − I [z_i]×; the sums that
/// make A and b of [`base_velocity`] follow by the product rule, and
/// ∂ω0 = −A⁻¹ (∂b + ∂A ω0).
pub fn base_rate_derivatives(
    robot: &Robot,
    q: &[f64],
    dq: &[f64],
    scratch: &mut RateScratch,
    d_theta: &mut [Vector3<f64>],
    d_rate: &mut [Vector3<f64>],
) -> Vector3<f64> {
    let n = robot.dof();
    let links = &mut scratch.links;
    links.resize(n, LinkState::default());
    let mom = Momentum::accumulate(robot, q, dq, |k, state| links[k] = state);
    let (a, rg, p_rel, m_rho) = (mom.a, mom.rg, mom.p_rel, mom.m_rho);
    let mass = robot.total_mass;
    let chol = a.cholesky();
    let solve = |x: &Vector3<f64>| match &chol {
        Some(c) => c.solve(x),
        None => a.lu().solve(x).unwrap_or_else(Vector3::zeros),
    };
    let w = -solve(&mom.b);
    for i in 0..n {
        let li = &links[i];
        let (zi, ai) = (li.z, li.a);
        // Derivatives with respect to θ_i (prefix d) and to θ̇_i (prefix r).
        let mut d_m_rho = Vector3::zeros();
        let mut d_p = Vector3::zeros();
        let mut d_l = Vector3::zeros();
        let mut d_inertia = Matrix3::zeros();
        let mut d_second = Matrix3::zeros();
        let mut d_m_rho_sq = 0.0;
        let mut r_p = Vector3::zeros();
        let mut r_l = Vector3::zeros();
        for lk in &links[i..] {
            let m = lk.mass;
            let arm = lk.rho - ai;
            let d_rho = zi.cross(&arm);
            // [z]× I − I [z]× = C + Cᵀ with C = [z]× I (I symmetric).
            let c = zi.cross_matrix() * lk.ib;
            let d_ib = c + c.transpose();
            let d_w_rel = zi.cross(&(lk.w_rel - li.w_rel));
            let inner = li.w_rel.cross(&lk.rho) - li.s;
            let d_v = zi.cross(&(lk.v - inner)) + li.w_rel.cross(&d_rho);
            d_m_rho += m * d_rho;
            d_p += m * d_v;
            d_l +=
                d_ib * lk.w_rel + lk.ib * d_w_rel + m * (d_rho.cross(&lk.v) + lk.rho.cross(&d_v));
            d_inertia += d_ib;
            let m_d_rho = m * d_rho;
            d_second += m_d_rho * lk.rho.transpose() + lk.rho * m_d_rho.transpose();
            d_m_rho_sq += 2.0 * m_d_rho.dot(&lk.rho);
            // θ̇_i moves link k's CoM with z_i × (ρ_k − a_i) and turns it with z_i.
            let u = zi.cross(&arm);
            r_p += m * u;
            r_l += lk.ib * zi + m * lk.rho.cross(&u);
        }
        let d_rg = d_m_rho / mass;
        let d_a = d_inertia - d_second
            + d_m_rho * rg.transpose()
            + m_rho * d_rg.transpose()
            + Matrix3::from_diagonal_element(d_m_rho_sq - 2.0 * mass * rg.dot(&d_rg));
        let d_b = d_l - d_rg.cross(&p_rel) - rg.cross(&d_p);
        d_theta[i] = -solve(&(d_b + d_a * w));
        d_rate[i] = -solve(&(r_l - rg.cross(&r_p)));
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    fn central<F: Fn(&[f64]) -> Vector3<f64>>(f: F, x: &[f64], i: usize, h: f64) -> Vector3<f64> {
        let (mut xp, mut xm) = (x.to_vec(), x.to_vec());
        xp[i] += h;
        xm[i] -= h;
        (f(&xp) - f(&xm)) / (2.0 * h)
    }

    #[test]
    fn base_rate_derivatives_match_central_differences() {
        let robot = Robot::default_robot();
        let q = [0.3, 0.7, -0.4, 1.1, 0.2, -0.6, 0.5];
        let dq = [0.05, -0.1, 0.07, 0.12, -0.03, 0.09, -0.11];
        let mut sc = RateScratch::default();
        let (mut dt, mut dr) = (vec![Vector3::zeros(); 7], vec![Vector3::zeros(); 7]);
        let w = base_rate_derivatives(&robot, &q, &dq, &mut sc, &mut dt, &mut dr);
        assert!((w - base_velocity(&robot, &q, &dq).w).norm() < 1e-15);
        for i in 0..7 {
            let fd = central(|x| base_velocity(&robot, x, &dq).w, &q, i, 1e-6);
            assert!(
                (dt[i] - fd).norm() < 1e-8 * (1.0 + fd.norm()),
                "θ_{i}: {dt:?} vs {fd}"
            );
            let fr = central(|x| base_velocity(&robot, &q, x).w, &dq, i, 1e-6);
            assert!((dr[i] - fr).norm() < 1e-8 * (1.0 + fr.norm()), "θ̇_{i}");
        }
    }
}
