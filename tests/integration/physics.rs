//! Physical facts the core must obey, checked on random robots of both conventions.
use fbswarm::kinematics::Kinematics;
use fbswarm::momentum::base_velocity;
use fbswarm::quat;
use fbswarm::robot::{Base, Convention, Frame, Joint, Link, Placement, Robot, RobotSpec};
use fbswarm::rollout::{final_state, record, Integrator, DEFAULT_STEPS};
use fbswarm::trajectory::Trajectory;
use nalgebra::{Matrix3, Vector3};

use crate::common;
use common::{random_robot, to_arr};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

#[test]
fn momentum_stays_zero_body_by_body() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
    for trial in 0..40 {
        let n = 1 + trial % 8;
        let conv = [
            Convention::Standard,
            Convention::Modified,
            Convention::General,
        ][trial % 3];
        let robot = random_robot(&mut rng, n, conv);
        let q: Vec<f64> = (0..n).map(|_| rng.random_range(-3.0..3.0)).collect();
        let dq: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
        let tw = base_velocity(&robot, &q, &dq);
        let kin = Kinematics::compute(&robot, &q, &Frame::identity());
        // Sum momentum body by body: base, then each link with the velocity of its CoM.
        let mut p = robot.base_mass * tw.v;
        let mut l = robot.base_inertia * tw.w;
        let mut scale = 0.0f64;
        let mut w_link = tw.w;
        for k in 0..n {
            w_link += kin.axes[k] * dq[k];
            let c = kin.coms[k + 1];
            let mut v = tw.v + tw.w.cross(&c);
            for j in 0..=k {
                v += kin.axes[j].cross(&(c - kin.axis_points[j])) * dq[j];
            }
            // The description's own link frame and inertia, not the chain's.
            let r = kin.frames[k + 1].r;
            let link = &robot.spec().joints[k].link;
            let m = link.mass;
            let i_link = Matrix3::from_fn(|a, b| link.inertia[a][b]);
            let i_world = r * i_link * r.transpose();
            p += m * v;
            l += i_world * w_link + m * c.cross(&v);
            scale = scale.max((m * v).norm()).max((i_world * w_link).norm());
        }
        assert!(p.norm() < 1e-12 * scale, "trial {trial}: P = {p}");
        assert!(l.norm() < 1e-12 * scale, "trial {trial}: L = {l}");
    }
}

fn default_joint_traj(robot: &Robot, coeffs: &[f64]) -> Trajectory {
    let th0 = [0.0, 0.5, 0.0, 1.0, 0.0, 0.5, 0.0];
    let thf = [0.8, 0.9, -0.5, 1.4, 0.6, 0.9, 0.4];
    Trajectory::joint(robot, &th0, &thf, coeffs, coeffs.len() / 7, 10.0).unwrap()
}

#[test]
fn system_com_stays_put_and_rk4_position_matches_closed_form() {
    let robot = Robot::default_robot();
    let traj = default_joint_traj(&robot, &[0.3, -0.2, 0.5, 0.1, -0.4, 0.2, 0.6]);
    for method in [Integrator::Rk4, Integrator::Magnus6] {
        let rec = record(&robot, &traj, 400, method).unwrap();
        let com0 = Vector3::from_column_slice(&rec.com[0..3]);
        for row in rec.com.chunks(3) {
            let d = (Vector3::from_column_slice(row) - com0).norm();
            // Magnus uses the closed form (rounding only); RK4 integrates eq 13 (its error).
            let tol = if method == Integrator::Rk4 {
                1e-10
            } else {
                1e-13
            };
            assert!(d < tol, "{method:?}: CoM moved by {d} m");
        }
    }
    // RK4 integrates eq 13; Magnus uses the closed form. They must agree.
    let a = record(&robot, &traj, 400, Integrator::Rk4).unwrap();
    let b = record(&robot, &traj, 400, Integrator::Magnus6).unwrap();
    let gap = a
        .base_pos
        .iter()
        .zip(&b.base_pos)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    let travel = b.base_pos.iter().map(|x| x.abs()).fold(0.0, f64::max);
    assert!(travel > 1e-3, "the base should move ({travel} m)");
    assert!(
        gap < 1e-9,
        "integrated and closed-form positions differ by {gap} m"
    );
}

fn final_error(
    robot: &Robot,
    traj: &Trajectory,
    steps: usize,
    method: Integrator,
    reference: &nalgebra::Quaternion<f64>,
) -> f64 {
    let f = final_state(robot, traj, steps, method).unwrap();
    quat::rotation_angle(reference, &f.quat)
}

#[test]
fn integrators_converge_at_their_order() {
    let robot = Robot::default_robot();
    let traj = default_joint_traj(&robot, &[1.0, -0.8, 1.2, 0.5, -1.0, 0.7, 1.5]);
    let reference = final_state(&robot, &traj, 4096, Integrator::Magnus6)
        .unwrap()
        .quat;
    for (method, order, steps) in [(Integrator::Magnus6, 6.0, 8), (Integrator::Rk4, 4.0, 16)] {
        let e1 = final_error(&robot, &traj, steps, method, &reference);
        let e2 = final_error(&robot, &traj, 2 * steps, method, &reference);
        let observed = (e1 / e2).log2();
        assert!(
            (observed - order).abs() < 0.6,
            "{method:?}: observed order {observed:.2} (errors {e1:.3e}, {e2:.3e})"
        );
    }
}

#[test]
fn quaternion_norm_stays_one() {
    let robot = Robot::default_robot();
    let traj = default_joint_traj(&robot, &[1.0, -0.8, 1.2, 0.5, -1.0, 0.7, 1.5]);
    let rec = record(&robot, &traj, DEFAULT_STEPS, Integrator::Magnus6).unwrap();
    for row in rec.base_quat.chunks(4) {
        let n = (row.iter().map(|x| x * x).sum::<f64>()).sqrt();
        assert!((n - 1.0).abs() < 1e-14, "|Q| = {n}");
    }
    let rec = record(&robot, &traj, 200, Integrator::Rk4).unwrap();
    let last = &rec.base_quat[rec.base_quat.len() - 4..];
    let n = (last.iter().map(|x| x * x).sum::<f64>()).sqrt();
    assert!((n - 1.0).abs() < 1e-9, "RK4 |Q| drifted to {n}");
}

#[test]
fn out_and_back_returns_the_attitude_but_a_loop_does_not() {
    let robot = Robot::default_robot();
    let th0 = [0.0, 0.5, 0.0, 1.0, 0.0, 0.5, 0.0];
    let thf = [0.8, 0.9, -0.5, 1.4, 0.6, 0.9, 0.4];
    let c = [0.3, -0.2, 0.5, 0.1, -0.4, 0.2, 0.6];
    let out = Trajectory::joint(&robot, &th0, &thf, &c, 1, 10.0).unwrap();
    let q_out = final_state(&robot, &out, 256, Integrator::Magnus6)
        .unwrap()
        .quat;
    assert!(quat::rotation_angle(&nalgebra::Quaternion::identity(), &q_out) > 1e-3);
    // Back along the same curve: u_back(τ) = u_out(1 − τ), which is the joint family from
    // θf to θ0 with s(1−τ) = 1 − s(τ) and b_1(1−τ) = b_1(τ): the same shape coefficients.
    let back = Trajectory::joint(&robot, &thf, &th0, &c, 1, 10.0).unwrap();
    let q_back = final_state(&robot, &back, 256, Integrator::Magnus6)
        .unwrap()
        .quat;
    let net = quat::rotation_angle(&nalgebra::Quaternion::identity(), &(q_out * q_back));
    assert!(net < 1e-12, "out and back left {net} rad");
    // A closed loop: out along one path, back along another.
    let other = Trajectory::joint(&robot, &thf, &th0, &c.map(|x| -x), 1, 10.0).unwrap();
    let q_other = final_state(&robot, &other, 256, Integrator::Magnus6)
        .unwrap()
        .quat;
    let net = quat::rotation_angle(&nalgebra::Quaternion::identity(), &(q_out * q_other));
    assert!(
        net > 1e-4,
        "a loop in joint space should leave a net rotation ({net} rad)"
    );
}

/// One joint whose axis passes through the base CoM, link CoM at distance l from the axis:
/// angular momentum about the axis gives φ_base = −(I1 + μ l²)/(I0 + I1 + μ l²) Δθ,
/// μ = m0 m1 / (m0 + m1).
#[test]
fn one_joint_robot_matches_closed_form() {
    let (m0, m1, i0, i1, l) = (200.0, 20.0, 30.0, 1.5, 0.7);
    let spec = RobotSpec {
        name: String::new(),
        convention: Convention::Standard,
        base: Base {
            mass: m0,
            inertia: [[40.0, 0.0, 0.0], [0.0, 40.0, 0.0], [0.0, 0.0, i0]],
        },
        mount: Placement {
            position: [0.0, 0.0, 0.0],
            rotation: to_arr(&Matrix3::identity()),
        },
        joints: vec![Joint::dh(
            0.0,
            0.0,
            0.0,
            [-3.0, 3.0],
            Link::new(
                m1,
                [l, 0.0, 0.0],
                [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, i1]],
            ),
        )],
        tool: Placement::default(),
        base_shape: Vec::new(),
        allowed_pairs: Vec::new(),
    };
    let robot = Robot::new(spec).unwrap();
    let mu = m0 * m1 / (m0 + m1);
    for (th0, thf) in [(-1.0, 1.2), (0.3, -2.5), (0.0, 0.1)] {
        let traj = Trajectory::joint(&robot, &[th0], &[thf], &[0.7], 1, 4.0).unwrap();
        let f = final_state(&robot, &traj, 256, Integrator::Magnus6).unwrap();
        let (eta, v) = quat::attitude_error(&nalgebra::Quaternion::identity(), &f.quat);
        let phi = 2.0 * v.z.atan2(eta);
        let expected = -(i1 + mu * l * l) / (i0 + i1 + mu * l * l) * (thf - th0);
        assert!(
            (phi - expected).abs() < 1e-12,
            "φ = {phi}, expected {expected}"
        );
        assert!(v.x.abs() < 1e-14 && v.y.abs() < 1e-14);
    }
}

#[test]
fn joint_family_ends_exactly_with_zero_rates() {
    let robot = Robot::default_robot();
    let traj = default_joint_traj(&robot, &[0.3, -0.2, 0.5, 0.1, -0.4, 0.2, 0.6]);
    let (mut q, mut dq, mut ddq) = ([0.0; 7], [0.0; 7], [0.0; 7]);
    let thf = [0.8, 0.9, -0.5, 1.4, 0.6, 0.9, 0.4];
    traj.evaluate(10.0, &mut q, &mut dq, &mut ddq);
    for i in 0..7 {
        assert!((q[i] - thf[i]).abs() < 1e-12 && dq[i].abs() < 1e-12 && ddq[i].abs() < 1e-12);
    }
    traj.evaluate(0.0, &mut q, &mut dq, &mut ddq);
    for i in 0..7 {
        assert!(dq[i].abs() < 1e-15 && ddq[i].abs() < 1e-15);
    }
}

#[test]
fn trajectory_derivatives_match_finite_differences() {
    let robot = Robot::default_robot();
    let c: Vec<f64> = (0..21).map(|i| ((i * 7) % 5) as f64 * 0.1 - 0.2).collect();
    let th0 = [0.0, 0.5, 0.0, 1.0, 0.0, 0.5, 0.0];
    let thf = [0.8, 0.9, -0.5, 1.4, 0.6, 0.9, 0.4];
    let trajs = [
        Trajectory::joint(&robot, &th0, &thf, &c, 3, 10.0).unwrap(),
        Trajectory::paper(
            &robot,
            &th0,
            &[1e-5, -2e-5, 3e-5, 1e-5, -1e-5, 2e-5, 4e-5],
            10.0,
        )
        .unwrap(),
    ];
    for traj in &trajs {
        let (mut q, mut dq, mut ddq) = ([0.0; 7], [0.0; 7], [0.0; 7]);
        let (mut qp, mut dqp, mut ddqp) = ([0.0; 7], [0.0; 7], [0.0; 7]);
        let (mut qm, mut dqm, mut ddqm) = ([0.0; 7], [0.0; 7], [0.0; 7]);
        let eps = 1e-5;
        for t in [1.3, 4.9, 7.7] {
            traj.evaluate(t, &mut q, &mut dq, &mut ddq);
            traj.evaluate(t + eps, &mut qp, &mut dqp, &mut ddqp);
            traj.evaluate(t - eps, &mut qm, &mut dqm, &mut ddqm);
            for i in 0..7 {
                assert!(((qp[i] - qm[i]) / (2.0 * eps) - dq[i]).abs() < 1e-8);
                assert!(((dqp[i] - dqm[i]) / (2.0 * eps) - ddq[i]).abs() < 1e-8);
            }
        }
    }
}
