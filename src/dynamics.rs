//! Inverse dynamics of the free-floating system: the joint torques τ that drive the arm along
//! (θ, θ̇, θ̈) with the base free, no external force or torque and zero momentum.
//!
//! With no gravity the torques are those of the reduced form τ = H*(θ) θ̈ + c*(θ, θ̇) θ̇, where
//! H* = H_m − H_bmᵀ H_b⁻¹ H_bm is the generalized inertia the motors see (the base recoils).
//! It is computed here by Newton–Euler over the chain with the base as a free body, in one
//! forward and one backward pass (O(n)), rather than by forming H*: measured on the default
//! robot, one state costs a few hundred ns, where forming H* alone needs n passes.
//!
//! Everything is written in the base frame at the instant considered, which is an inertial
//! frame for that instant: with no gravity the torques do not depend on the base pose.
//! 1. The base angular velocity ω0 is eq 9's at zero momentum: with the base at rest the joints
//!    give the links the momentum (P_r, L_r); the base twist then solves A ω0 = −(L_r − r_g ×
//!    P_r), A the system inertia about its CoM (see [`crate::momentum`]).
//! 2. Forward pass with the base acceleration set to zero: ω_k = ω_{k−1} + z_k θ̇_k,
//!    α_k = α_{k−1} + z_k θ̈_k + ω_{k−1} × z_k θ̇_k; a point on the joint axis moves with both
//!    bodies, a_k(p_k) = a_{k−1}(p_k), and a link's CoM has a_k(c_k) = a_k(p_k) + α_k × (c_k −
//!    p_k) + ω_k × (ω_k × (c_k − p_k)). Each body's inertial force f_k = m_k a_k(c_k) and
//!    moment n_k = I_k α_k + ω_k × I_k ω_k (about its CoM).
//! 3. The base acceleration (a0, α0) adds a0 + α0 × x to every point's acceleration and α0 to
//!    every body's. Zero external wrench, Σ f = 0 and Σ (c × f + n) = 0, gives
//!    A α0 = −(N − r_g × F) and a0 = −(F + α0 × Σ m c) / M, with F, N the sums of step 2:
//!    the time derivative of eq 9's condition, solved the same way.
//! 4. Backward pass: τ_j = z_j · Σ_{k ≥ j} ((c_k − p_j) × f_k + n_k), the moment about joint
//!    j's axis of the bodies it carries.
//!
//! The passes are generic over the scalar, so that dual numbers ([`num_dual::Dual64`]) give
//! exact derivatives ([`torque_jacobians`]): one pass per direction in θ and θ̇; θ̈ enters
//! linearly, through H* ([`reduced_inertia`]).
use nalgebra::{DMatrix, Matrix3, RealField, Vector3};
use num_dual::Dual64;

use crate::motion::Motion;
use crate::robot::{Frame, Robot};

/// One state's solution: the joint torques and the base's motion (base frame, at the base
/// CoM).
#[derive(Clone, Debug, PartialEq)]
pub struct FreeDynamics<T: RealField + Copy> {
    /// Joint torques τ (N·m for revolute joints).
    pub torques: Vec<T>,
    /// Base CoM velocity v0 and angular velocity ω0 (eq 9).
    pub base_velocity: Vector3<T>,
    pub base_angular_velocity: Vector3<T>,
    /// Base CoM acceleration a0 and angular acceleration α0.
    pub base_acceleration: Vector3<T>,
    pub base_angular_acceleration: Vector3<T>,
}

/// One link's values of the chain pass.
#[derive(Clone, Copy)]
struct Link<T: RealField + Copy> {
    /// Joint axis z and a point p on it.
    z: Vector3<T>,
    p: Vector3<T>,
    /// CoM c and inertia about it, base frame.
    c: Vector3<T>,
    inertia: Matrix3<T>,
    mass: f64,
}

fn lift<T: RealField + Copy>(v: &Vector3<f64>) -> Vector3<T> {
    v.map(|x| T::from_f64(x).expect("f64 converts"))
}

fn lift3<T: RealField + Copy>(m: &Matrix3<f64>) -> Matrix3<T> {
    m.map(|x| T::from_f64(x).expect("f64 converts"))
}

fn scalar<T: RealField + Copy>(x: f64) -> T {
    T::from_f64(x).expect("f64 converts")
}

/// Solves A x = b for the symmetric positive definite system inertia A.
fn solve3<T: RealField + Copy>(a: Matrix3<T>, b: Vector3<T>) -> Vector3<T> {
    match a.cholesky() {
        Some(c) => c.solve(&b),
        None => a.lu().solve(&b).unwrap_or_else(Vector3::zeros),
    }
}

/// The chain's axes, points, CoMs and inertias at θ, base frame (eq 1's frames, as
/// [`crate::kinematics::for_each_link`] walks them).
fn chain<T: RealField + Copy>(robot: &Robot, q: &[T], links: &mut Vec<Link<T>>) {
    links.clear();
    let mut r: Matrix3<T> = lift3(&robot.mount.r);
    let mut p: Vector3<T> = lift(&robot.mount.p);
    for (j, qk) in robot.joints.iter().zip(q) {
        let Frame { r: or, p: op } = j.origin;
        p += r * lift::<T>(&op);
        r *= lift3::<T>(&or);
        let z = r.column(2).into_owned();
        let axis_point = p;
        let (s, c) = (*qk + scalar(j.offset)).sin_cos();
        let (x, y) = (r.column(0).into_owned(), r.column(1).into_owned());
        r.set_column(0, &(x * c + y * s));
        r.set_column(1, &(y * c - x * s));
        links.push(Link {
            z,
            p: axis_point,
            c: p + r * lift::<T>(&j.com),
            inertia: r * lift3::<T>(&j.inertia) * r.transpose(),
            mass: j.mass,
        });
    }
}

/// The inverse dynamics of one state (module doc), generic over the scalar.
pub fn solve<T: RealField + Copy>(robot: &Robot, q: &[T], dq: &[T], ddq: &[T]) -> FreeDynamics<T> {
    let n = robot.dof();
    assert!(
        q.len() == n && dq.len() == n && ddq.len() == n,
        "states of {n} joints"
    );
    let mut links = Vec::with_capacity(n);
    chain(robot, q, &mut links);
    let total = scalar::<T>(robot.total_mass);
    // System inertia about the base CoM and Σ m c.
    let mut j_o = lift3::<T>(&robot.base_inertia);
    let mut m_c = Vector3::zeros();
    for l in &links {
        let m = scalar::<T>(l.mass);
        let cc = l.c.cross_matrix();
        j_o += l.inertia - cc * cc * m;
        m_c += l.c * m;
    }
    let rg = m_c / total;
    let rgx = rg.cross_matrix();
    let a = j_o + rgx * rgx * total;

    // 1. ω0 and v0 from zero momentum (eq 9).
    let (mut p_rel, mut l_rel) = (Vector3::zeros(), Vector3::zeros());
    let (mut w_rel, mut s) = (Vector3::<T>::zeros(), Vector3::<T>::zeros());
    for (l, d) in links.iter().zip(dq) {
        let wz = l.z * *d;
        w_rel += wz;
        s += wz.cross(&l.p);
        let v = w_rel.cross(&l.c) - s;
        let m = scalar::<T>(l.mass);
        p_rel += v * m;
        l_rel += l.inertia * w_rel + l.c.cross(&v) * m;
    }
    let w0 = -solve3(a, l_rel - rg.cross(&p_rel));
    let v0 = -(w0.cross(&m_c) + p_rel) / total;

    // 2. Forward pass with zero base acceleration.
    let i0 = lift3::<T>(&robot.base_inertia);
    let mut force = Vec::with_capacity(n);
    let mut moment = Vec::with_capacity(n);
    let (mut w, mut al) = (w0, Vector3::<T>::zeros());
    // The acceleration of the previous body's reference point o and o itself (the base CoM).
    let (mut acc_o, mut o) = (Vector3::<T>::zeros(), Vector3::<T>::zeros());
    let mut f_sum = Vector3::zeros();
    let mut n_sum = w0.cross(&(i0 * w0));
    for ((l, d), dd) in links.iter().zip(dq).zip(ddq) {
        let r = l.p - o;
        let acc_p = acc_o + al.cross(&r) + w.cross(&w.cross(&r));
        let wz = l.z * *d;
        al += l.z * *dd + w.cross(&wz);
        w += wz;
        let rc = l.c - l.p;
        let acc_c = acc_p + al.cross(&rc) + w.cross(&w.cross(&rc));
        let f = acc_c * scalar::<T>(l.mass);
        let nm = l.inertia * al + w.cross(&(l.inertia * w));
        f_sum += f;
        n_sum += l.c.cross(&f) + nm;
        force.push(f);
        moment.push(nm);
        (acc_o, o) = (acc_p, l.p);
    }

    // 3. The base acceleration that leaves the external wrench zero.
    let alpha0 = -solve3(a, n_sum - rg.cross(&f_sum));
    let a0 = -(f_sum + alpha0.cross(&m_c)) / total;

    // 4. Backward pass, each body's force and moment with the base acceleration added.
    let mut torques = vec![T::zero(); n];
    let (mut f_tail, mut n_tail) = (Vector3::zeros(), Vector3::zeros());
    for k in (0..n).rev() {
        let l = &links[k];
        let f = force[k] + (a0 + alpha0.cross(&l.c)) * scalar::<T>(l.mass);
        let nm = moment[k] + l.inertia * alpha0;
        f_tail += f;
        n_tail += l.c.cross(&f) + nm;
        torques[k] = l.z.dot(&(n_tail - l.p.cross(&f_tail)));
    }
    FreeDynamics {
        torques,
        base_velocity: v0,
        base_angular_velocity: w0,
        base_acceleration: a0,
        base_angular_acceleration: alpha0,
    }
}

/// The joint torques τ(θ, θ̇, θ̈) of the free-floating system (module doc).
pub fn joint_torques(robot: &Robot, q: &[f64], dq: &[f64], ddq: &[f64]) -> Vec<f64> {
    solve(robot, q, dq, ddq).torques
}

/// The generalized inertia H*(θ) = H_m − H_bmᵀ H_b⁻¹ H_bm (n × n): column j is the torque that
/// gives θ̈ = e_j from rest.
pub fn reduced_inertia(robot: &Robot, q: &[f64]) -> DMatrix<f64> {
    let n = robot.dof();
    let zero = vec![0.0; n];
    let mut e = vec![0.0; n];
    let mut h = DMatrix::zeros(n, n);
    for j in 0..n {
        e.fill(0.0);
        e[j] = 1.0;
        h.column_mut(j)
            .copy_from_slice(&joint_torques(robot, q, &zero, &e));
    }
    h
}

/// The torques' Jacobians (∂τ/∂θ, ∂τ/∂θ̇, ∂τ/∂θ̈ = H*), each n × n and exact: dual numbers,
/// one pass per direction in θ and in θ̇.
pub fn torque_jacobians(robot: &Robot, q: &[f64], dq: &[f64], ddq: &[f64]) -> [DMatrix<f64>; 3] {
    let n = robot.dof();
    let lift = |x: &[f64]| -> Vec<Dual64> { x.iter().map(|&v| Dual64::from_re(v)).collect() };
    let (qd, dqd, ddqd) = (lift(q), lift(dq), lift(ddq));
    let by = |which: usize| {
        let mut jac = DMatrix::zeros(n, n);
        for j in 0..n {
            let (mut a, mut b) = (qd.clone(), dqd.clone());
            match which {
                0 => a[j].eps = 1.0,
                _ => b[j].eps = 1.0,
            }
            let tau = solve(robot, &a, &b, &ddqd).torques;
            for (i, t) in tau.iter().enumerate() {
                jac[(i, j)] = t.eps;
            }
        }
        jac
    };
    let d_q = by(0);
    let d_dq = by(1);
    [d_q, d_dq, reduced_inertia(robot, q)]
}

/// Each joint's largest |τ_i| along a motion (a trajectory or a retimed one), on `samples`
/// uniform intervals of its duration.
pub fn peak_torques<M: Motion + ?Sized>(robot: &Robot, motion: &M, samples: usize) -> Vec<f64> {
    let n = robot.dof();
    let (mut q, mut dq, mut ddq) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let samples = samples.max(1);
    let mut peaks = vec![0.0f64; n];
    for k in 0..=samples {
        motion.evaluate(
            motion.duration() * k as f64 / samples as f64,
            &mut q,
            &mut dq,
            &mut ddq,
        );
        for (p, t) in peaks.iter_mut().zip(joint_torques(robot, &q, &dq, &ddq)) {
            *p = p.max(t.abs());
        }
    }
    peaks
}
