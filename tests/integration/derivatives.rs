//! Exact derivatives against central differences, on random robots of both conventions and
//! on the default robot, for both trajectory families.
use fbswarm::kinematics::Kinematics;
use fbswarm::quat;
use fbswarm::robot::{Convention, Frame, Robot};
use fbswarm::rollout::{final_state, Integrator};
use fbswarm::sensitivity::rollout_sensitivity;
use fbswarm::trajectory::Trajectory;
use nalgebra::Matrix3;
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::common;
use common::random_robot;

const STEPS: usize = 24;

/// Final outputs as one vector: base rotation vector relative to `q_ref` (12 values in all:
/// base rotation, base position, end-effector position, end-effector rotation relative to
/// `e_ref`), so central differences of it compare with the right tangents.
fn outputs(
    robot: &Robot,
    traj: &Trajectory,
    q_ref: &Matrix3<f64>,
    e_ref: &Matrix3<f64>,
) -> Vec<f64> {
    let st = final_state(robot, traj, STEPS, Integrator::Magnus6).unwrap();
    let r = quat::rotation(&st.quat);
    let base = Frame { r, p: st.pos };
    let ee = Kinematics::compute(robot, &traj.final_angles(), &base).end_effector;
    // Small rotations from the quaternion's vector part (2 v, exact to third order); a matrix
    // logarithm through acos loses the digits central differences need.
    let log = |m: Matrix3<f64>| {
        let q = quat::from_rotation(&m, &nalgebra::Quaternion::identity());
        q.imag() * 2.0
    };
    let mut v = log(q_ref.transpose() * r).as_slice().to_vec();
    v.extend_from_slice(st.pos.as_slice());
    v.extend_from_slice(ee.p.as_slice());
    v.extend_from_slice(log(e_ref.transpose() * ee.r).as_slice());
    v
}

/// (family, parameters per joint) → trajectory built from a flat per-joint parameter vector.
fn build(robot: &Robot, paper: bool, th0: &[f64], x: &[f64], k: usize, tf: f64) -> Trajectory {
    let n = robot.dof();
    let pj = 1 + k;
    let p: Vec<f64> = (0..n).map(|i| x[i * pj]).collect();
    let c: Vec<f64> = (0..n)
        .flat_map(|i| x[i * pj + 1..(i + 1) * pj].to_vec())
        .collect();
    if paper {
        Trajectory::paper_shaped(robot, th0, &p, &c, k, tf).unwrap()
    } else {
        Trajectory::joint(robot, th0, &p, &c, k, tf).unwrap()
    }
}

fn check(robot: &Robot, paper: bool, k: usize, rng: &mut impl Rng) {
    let n = robot.dof();
    let (lo, hi) = (robot.lower_limits(), robot.upper_limits());
    let tf: f64 = rng.random_range(5.0..20.0);
    let th0: Vec<f64> = (0..n)
        .map(|i| lo[i] + (hi[i] - lo[i]) * rng.random_range(0.2..0.8))
        .collect();
    let pj = 1 + k;
    let x: Vec<f64> = (0..n * pj)
        .map(|j| {
            let i = j / pj;
            match (j % pj, paper) {
                (0, true) => rng.random_range(-1.0..1.0) * 6.0 / tf.powi(5),
                (0, false) => lo[i] + (hi[i] - lo[i]) * rng.random_range(0.2..0.8),
                _ => rng.random_range(-0.3..0.3),
            }
        })
        .collect();
    let traj = build(robot, paper, &th0, &x, k, tf);
    let s = rollout_sensitivity(robot, &traj, STEPS).unwrap();
    // Values agree with the rollout itself.
    let st = final_state(robot, &traj, STEPS, Integrator::Magnus6).unwrap();
    assert!((st.quat.coords - s.quat.coords).norm() < 1e-14);
    assert!((st.pos - s.pos).norm() < 1e-12);
    let q_ref = quat::rotation(&s.quat);
    let e_ref = s.ee_rot;
    for j in 0..n * pj {
        // β moves u by t_f⁵/6 per unit: step in units of u.
        let unit = if paper && j % pj == 0 {
            6.0 / tf.powi(5)
        } else {
            1.0
        };
        let hstep = 1e-6 * unit;
        let (mut xp, mut xm) = (x.clone(), x.clone());
        xp[j] += hstep;
        xm[j] -= hstep;
        let fp = outputs(
            robot,
            &build(robot, paper, &th0, &xp, k, tf),
            &q_ref,
            &e_ref,
        );
        let fm = outputs(
            robot,
            &build(robot, paper, &th0, &xm, k, tf),
            &q_ref,
            &e_ref,
        );
        let fd: Vec<f64> = fp
            .iter()
            .zip(&fm)
            .map(|(a, b)| (a - b) / (2.0 * hstep))
            .collect();
        let exact: Vec<f64> = [&s.d_phi, &s.d_pos, &s.d_ee_pos, &s.d_ee_rot]
            .iter()
            .flat_map(|m| m.column(j).iter().copied().collect::<Vec<_>>())
            .collect();
        let scale = fd.iter().chain(&exact).fold(0.0f64, |m, v| m.max(v.abs()));
        for (r, (a, b)) in exact.iter().zip(&fd).enumerate() {
            assert!(
                (a - b).abs() <= 1e-6 * scale.max(1e-3),
                "{} family, K = {k}, parameter {j}, output {r}: exact {a:e}, central {b:e}",
                if paper { "paper" } else { "joint" }
            );
        }
    }
}

#[test]
fn rollout_jacobians_match_central_differences_on_random_robots() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
    for (trial, convention) in [
        Convention::Standard,
        Convention::Modified,
        Convention::General,
        Convention::Standard,
        Convention::Modified,
    ]
    .into_iter()
    .enumerate()
    {
        let n = 2 + trial * 2;
        let robot = random_robot(&mut rng, n, convention);
        check(&robot, trial % 2 == 0, trial % 3, &mut rng);
        check(&robot, trial % 2 == 1, 1 + trial % 2, &mut rng);
    }
}

#[test]
fn rollout_jacobians_match_central_differences_on_the_default_robot() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
    let robot = Robot::default_robot();
    check(&robot, false, 2, &mut rng);
    check(&robot, true, 0, &mut rng);
}
