//! The free-floating inverse dynamics against independent computations: the time derivative of
//! the momentum map (momentum stays zero), the Lagrangian of the kinetic energy by finite
//! differences, and central differences of the torques.
use fbswarm::dynamics::{joint_torques, reduced_inertia, solve, torque_jacobians};
use fbswarm::kinematics::Kinematics;
use fbswarm::momentum::base_velocity;
use fbswarm::robot::{Convention, Frame, Robot};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::common::random_robot;

fn robots() -> Vec<Robot> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
    vec![
        Robot::default_robot(),
        random_robot(&mut rng, 3, Convention::Standard),
        random_robot(&mut rng, 5, Convention::Modified),
        random_robot(&mut rng, 4, Convention::General),
    ]
}

fn state(rng: &mut Xoshiro256PlusPlus, n: usize, s: f64) -> Vec<f64> {
    (0..n).map(|_| rng.random_range(-s..s)).collect()
}

/// A smooth path θ(t) = θ0 + t a + t² b + t³ c through a random state at t = 0.
struct Path {
    c: [Vec<f64>; 4],
}

impl Path {
    fn at(&self, t: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let n = self.c[0].len();
        let [c0, c1, c2, c3] = &self.c;
        let q = (0..n)
            .map(|i| c0[i] + t * (c1[i] + t * (c2[i] + t * c3[i])))
            .collect();
        let dq = (0..n)
            .map(|i| c1[i] + t * (2.0 * c2[i] + 3.0 * t * c3[i]))
            .collect();
        let ddq = (0..n).map(|i| 2.0 * c2[i] + 6.0 * t * c3[i]).collect();
        (q, dq, ddq)
    }
}

fn path(rng: &mut Xoshiro256PlusPlus, n: usize) -> Path {
    Path {
        c: [
            state(rng, n, 2.0),
            state(rng, n, 0.5),
            state(rng, n, 0.5),
            state(rng, n, 0.3),
        ],
    }
}

/// The base twist is eq 9's, and its time derivative along a path is the base acceleration:
/// the momentum stays zero with the computed base accelerations. Base-frame components of
/// an inertial rate: α0 = d/dt ω0, a0 = d/dt v0 + ω0 × v0.
#[test]
fn base_accelerations_keep_the_momentum_zero() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    for robot in robots() {
        let n = robot.dof();
        for _ in 0..5 {
            let p = path(&mut rng, n);
            let (q, dq, ddq) = p.at(0.0);
            let d = solve(&robot, &q, &dq, &ddq);
            let tw = base_velocity(&robot, &q, &dq);
            let scale = tw.w.norm() + tw.v.norm() + 1e-12;
            assert!((d.base_angular_velocity - tw.w).norm() <= 1e-12 * scale.max(1.0));
            assert!((d.base_velocity - tw.v).norm() <= 1e-12 * scale.max(1.0));
            let h = 1e-4;
            let twist = |t: f64| {
                let (q, dq, _) = p.at(t);
                base_velocity(&robot, &q, &dq)
            };
            let (a, b) = (twist(h), twist(-h));
            let dw = (a.w - b.w) / (2.0 * h);
            let dv = (a.v - b.v) / (2.0 * h) + tw.w.cross(&tw.v);
            let acc = d.base_angular_acceleration.norm() + d.base_acceleration.norm();
            assert!(
                (d.base_angular_acceleration - dw).norm() <= 1e-6 * acc,
                "α0 {} against {}",
                d.base_angular_acceleration,
                dw
            );
            assert!((d.base_acceleration - dv).norm() <= 1e-6 * acc);
        }
    }
}

/// Kinetic energy of the system at zero momentum, from the link frames alone: each body's
/// velocity is the base's rigid motion plus the joints', Σ_j z_j θ̇_j × (c_k − p_j).
fn kinetic_energy(robot: &Robot, q: &[f64], dq: &[f64]) -> f64 {
    let spec = robot.spec();
    let tw = base_velocity(robot, q, dq);
    let kin = Kinematics::compute(robot, q, &Frame::identity());
    let bi = Matrix3::from(spec.base.inertia).transpose();
    let mut energy = 0.5 * robot.base_mass * tw.v.norm_squared() + 0.5 * tw.w.dot(&(bi * tw.w));
    let mut w_rel = Vector3::zeros();
    for (k, link) in spec.joints.iter().map(|j| &j.link).enumerate() {
        w_rel += kin.axes[k] * dq[k];
        let c = kin.coms[k + 1];
        let v_rel: Vector3<f64> = (0..=k)
            .map(|j| (kin.axes[j] * dq[j]).cross(&(c - kin.axis_points[j])))
            .sum();
        let v = tw.v + tw.w.cross(&c) + v_rel;
        let w = tw.w + w_rel;
        let r = kin.frames[k + 1].r;
        let inertia = r * Matrix3::from(link.inertia).transpose() * r.transpose();
        energy += 0.5 * link.mass * v.norm_squared() + 0.5 * w.dot(&(inertia * w));
    }
    energy
}

/// τ = d/dt ∂T/∂θ̇ − ∂T/∂θ for the kinetic energy T at zero momentum (the reduced Lagrangian of
/// the free-floating system), all by central differences; ∂T/∂θ̇ = H* θ̇ also checks H*.
#[test]
fn torques_are_the_lagrangian_of_the_kinetic_energy() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
    for robot in robots() {
        let n = robot.dof();
        for _ in 0..3 {
            let p = path(&mut rng, n);
            let (q, dq, ddq) = p.at(0.0);
            let tau = DVector::from(joint_torques(&robot, &q, &dq, &ddq));
            let hs = reduced_inertia(&robot, &q);
            assert!(
                (&hs - hs.transpose()).norm() <= 1e-12 * hs.norm(),
                "H* symmetric"
            );
            assert!(hs.clone().cholesky().is_some(), "H* positive definite");
            let momentum = |q: &[f64], dq: &[f64]| -> DVector<f64> {
                let h = 1e-3;
                DVector::from_fn(n, |i, _| {
                    let mut a = dq.to_vec();
                    let mut b = dq.to_vec();
                    a[i] += h;
                    b[i] -= h;
                    (kinetic_energy(&robot, q, &a) - kinetic_energy(&robot, q, &b)) / (2.0 * h)
                })
            };
            let pm = momentum(&q, &dq);
            let hdq = &hs * DVector::from(dq.clone());
            assert!((&pm - &hdq).norm() <= 1e-6 * hdq.norm(), "∂T/∂θ̇ = H* θ̇");
            let h = 1e-4;
            let at = |t: f64| {
                let (q, dq, _) = p.at(t);
                momentum(&q, &dq)
            };
            let dp = (at(h) - at(-h)) / (2.0 * h);
            let dt = DVector::from_fn(n, |i, _| {
                let mut a = q.clone();
                let mut b = q.clone();
                a[i] += h;
                b[i] -= h;
                (kinetic_energy(&robot, &a, &dq) - kinetic_energy(&robot, &b, &dq)) / (2.0 * h)
            });
            let lagrange = dp - dt;
            assert!(
                (&lagrange - &tau).norm() <= 1e-7 * tau.norm(),
                "τ {tau} against the Lagrangian {lagrange}"
            );
        }
    }
}

/// The exact Jacobians against central differences; H* θ̈ + τ(θ, θ̇, 0) = τ(θ, θ̇, θ̈).
#[test]
fn torque_jacobians_match_central_differences() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
    for robot in robots() {
        let n = robot.dof();
        let (q, dq, ddq) = (
            state(&mut rng, n, 2.0),
            state(&mut rng, n, 0.7),
            state(&mut rng, n, 0.7),
        );
        let [jq, jdq, jddq] = torque_jacobians(&robot, &q, &dq, &ddq);
        let h = 1e-6;
        for (which, jac) in [(0, &jq), (1, &jdq), (2, &jddq)] {
            let fd = DMatrix::from_fn(n, n, |i, j| {
                let mut s = [q.clone(), dq.clone(), ddq.clone()];
                let mut t = s.clone();
                s[which][j] += h;
                t[which][j] -= h;
                (joint_torques(&robot, &s[0], &s[1], &s[2])[i]
                    - joint_torques(&robot, &t[0], &t[1], &t[2])[i])
                    / (2.0 * h)
            });
            assert!(
                (&fd - jac).norm() <= 1e-6 * jac.norm(),
                "Jacobian {which}: {jac} against {fd}"
            );
        }
        let zero = vec![0.0; n];
        let bias = DVector::from(joint_torques(&robot, &q, &dq, &zero));
        let full = DVector::from(joint_torques(&robot, &q, &dq, &ddq));
        let split = &jddq * DVector::from(ddq.clone()) + bias;
        assert!((full - split).norm() <= 1e-12 * jddq.norm());
    }
}
