//! Time-optimal retiming: closed-form profiles, the limits between grid points, the base
//! motion's independence of the time law, and bad input.
use fbswarm::disturbance::recorded_peak;
use fbswarm::motion::Motion;
use fbswarm::quat;
use fbswarm::retime::{retime, retime_with, Law, Limits};
use fbswarm::robot::{Convention, Robot};
use fbswarm::rollout::{record, Integrator};
use fbswarm::trajectory::Trajectory;
use nalgebra::Quaternion;
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::common;
use common::random_robot;

const THETA0: [f64; 7] = [0.0, 0.5, 0.0, 1.0, 0.0, 0.5, 0.0];
const THETAF: [f64; 7] = [0.8, 0.9, -0.5, 1.4, 0.6, 0.9, 0.4];

/// A one-joint robot (limits ±3 rad) with velocity limit `v` and acceleration limit `a`.
fn one_joint(v: f64, a: f64) -> Robot {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    let mut spec = random_robot(&mut rng, 1, Convention::Standard)
        .spec()
        .clone();
    spec.joints[0].max_velocity = v;
    spec.joints[0].max_acceleration = a;
    Robot::new(spec).unwrap()
}

/// The minimum time of a rest-to-rest motion over distance d: the trapezoid d/V + V/A when
/// the velocity limit is reached (d ≥ V²/A), else the triangle 2 √(d/A).
fn bang_bang(d: f64, v: f64, a: f64) -> f64 {
    if d >= v * v / a {
        d / v + v / a
    } else {
        2.0 * (d / a).sqrt()
    }
}

/// Largest ratios |θ̇_j|/V_j and |θ̈_j|/A_j of `m` sampled at `rate` Hz.
fn sampled_ratios(m: &impl Motion, limits: &Limits, rate: f64) -> (f64, f64) {
    let n = m.dof();
    let (mut q, mut dq, mut ddq) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let samples = (m.duration() * rate).ceil() as usize;
    let (mut rv, mut ra) = (0.0f64, 0.0f64);
    for k in 0..=samples {
        let t = m.duration() * k as f64 / samples as f64;
        m.evaluate(t, &mut q, &mut dq, &mut ddq);
        for j in 0..n {
            rv = rv.max(dq[j].abs() / limits.velocity[j]);
            ra = ra.max(ddq[j].abs() / limits.acceleration[j]);
        }
    }
    (rv, ra)
}

#[test]
fn one_joint_gives_the_trapezoid_and_the_triangle() {
    // A single joint's time-optimal rest-to-rest motion is bang-bang whatever the path's
    // parametrisation; on a finer grid the retimed duration converges to it from above.
    for (v, a, d) in [(0.2, 0.1, 1.0), (0.5, 0.1, 0.8), (0.3, 2.0, 0.6)] {
        let robot = one_joint(v, a);
        let path = Trajectory::joint(&robot, &[0.1], &[0.1 + d], &[], 0, 10.0).unwrap();
        let exact = bang_bang(d, v, a);
        let mut errors = Vec::new();
        for points in [250, 500, 1000, 2000] {
            let r = retime(&robot, &path, Some(points), false).unwrap();
            let err = (r.duration() - exact) / exact;
            assert!(
                err > -1e-9,
                "faster than the bound: {err:e} (V {v}, A {a}, d {d})"
            );
            eprintln!(
                "V {v} A {a} d {d} points {points}: err {err:e} repairs {} stretch {}",
                r.report.repairs, r.report.stretch
            );
            errors.push(err);
        }
        assert!(
            errors[2] < 2e-3,
            "1000 points: {:e} relative (V {v}, A {a}, d {d}, exact {exact})",
            errors[2]
        );
        assert!(
            errors[3] < errors[0] / 4.0,
            "no convergence: {errors:?} (V {v}, A {a}, d {d})"
        );
    }
}

#[test]
fn a_path_that_stops_inside_takes_two_rest_to_rest_motions() {
    // θ0 = θf with a shape term: the joint goes out and back, and its path velocity θ'(s)
    // vanishes at s = ½. The joint must stop there, so the fastest motion is two
    // bang-bang profiles over the excursion d.
    let (v, a) = (0.2, 0.1);
    let robot = one_joint(v, a);
    let path = Trajectory::joint(&robot, &[0.0], &[0.0], &[0.3], 1, 10.0).unwrap();
    let mut q = [0.0];
    let (mut d1, mut d2) = ([0.0], [0.0]);
    path.path_point(0.5, &mut q, &mut d1, &mut d2);
    assert!(d1[0].abs() < 1e-12, "θ'(½) = {}", d1[0]);
    let exact = 2.0 * bang_bang(q[0].abs(), v, a);
    let r = retime(&robot, &path, Some(2000), false).unwrap();
    let err = (r.duration() - exact) / exact;
    assert!((-1e-9..1.5e-3).contains(&err), "{err:e}");
}

#[test]
fn limits_hold_between_grid_points() {
    // The default robot's joint paths: the 10 kHz resampling keeps every rate limit to 1e-9
    // relative, and some limit binds (the law is not merely slow).
    let robot = Robot::default_robot();
    let limits = Limits::of(&robot).unwrap();
    for (k, c) in [
        (0, vec![]),
        (1, vec![0.2, -0.1, 0.15, 0.05, -0.2, 0.1, 0.0]),
        (
            2,
            vec![
                1.0, -1.0, 0.5, 0.3, -0.8, 0.4, 0.2, 0.1, -0.3, 0.6, 0.0, 0.5, -0.2, 0.1,
            ],
        ),
    ] {
        let path = Trajectory::joint(&robot, &THETA0, &THETAF, &c, k, 30.0).unwrap();
        for points in [100, 1000] {
            let r = retime_with(&path, &limits, None, points).unwrap();
            let (rv, ra) = sampled_ratios(&r, &limits, 10_000.0);
            assert!(
                rv <= 1.0 + 1e-9 && ra <= 1.0 + 1e-9,
                "K = {k}, {points} points: ratios {rv} {ra}"
            );
            assert!(rv.max(ra) > 0.999, "K = {k}: no limit binds ({rv}, {ra})");
            assert!(r.report.max_excess <= 1e-9, "{:e}", r.report.max_excess);
            let tf_min = path.tf_min(&limits.velocity, &limits.acceleration);
            assert!(
                r.duration() <= tf_min * (1.0 + 1e-9),
                "K = {k}: retimed {} > uniform {tf_min}",
                r.duration()
            );
        }
    }
}

fn final_and_peak(robot: &Robot, m: &impl Motion, steps: usize) -> (Quaternion<f64>, f64) {
    let rec = record(robot, m, steps, Integrator::Magnus6).unwrap();
    let quats: Vec<Quaternion<f64>> = rec
        .base_quat
        .chunks_exact(4)
        .map(|q| Quaternion::new(q[0], q[1], q[2], q[3]))
        .collect();
    (rec.final_state.quat, recorded_peak(&rec.t, &quats).0)
}

#[test]
fn the_base_motion_does_not_depend_on_the_time_law() {
    // ω0 is linear in θ̇, so the base attitude along the path is the same under any time
    // law: the retimed rollout (integrated in time, steps inside each grid interval) ends and
    // peaks where the uniform one does.
    let robot = Robot::default_robot();
    let c = [0.2, -0.1, 0.15, 0.05, -0.2, 0.1, 0.0];
    let path = Trajectory::joint(&robot, &THETA0, &THETAF, &c, 1, 30.0).unwrap();
    let r = retime(&robot, &path, Some(500), false).unwrap();
    let (qu, pu) = final_and_peak(&robot, &path, 4096);
    let (qr, pr) = final_and_peak(&robot, &r, 4000);
    let final_u = quat::rotation_angle(&Quaternion::identity(), &qu);
    assert!(final_u > 1e-3, "the path turns the base: {final_u}");
    let diff = quat::rotation_angle(&qu, &qr);
    assert!(diff <= 1e-9, "final attitudes differ by {diff:e} rad");
    assert!((pu - pr).abs() <= 1e-9, "peaks {pu} vs {pr}");
    assert!(r.duration() < path.tf * 0.99);
}

#[test]
fn bad_input_is_an_error_naming_the_field() {
    let robot = one_joint(f64::INFINITY, 0.1);
    let path = Trajectory::joint(&robot, &[0.0], &[1.0], &[], 0, 10.0).unwrap();
    let e = retime(&robot, &path, None, false).unwrap_err().to_string();
    assert!(e.starts_with("robot.joints[0].max_velocity:"), "{e}");
    let robot = one_joint(0.2, f64::INFINITY);
    let e = retime(&robot, &path, None, false).unwrap_err().to_string();
    assert!(e.starts_with("robot.joints[0].max_acceleration:"), "{e}");
    // A path that does not move: no limit bounds its speed.
    let robot = one_joint(0.2, 0.1);
    let still = Trajectory::joint(&robot, &[0.5], &[0.5], &[], 0, 10.0).unwrap();
    let e = retime(&robot, &still, None, false).unwrap_err().to_string();
    assert!(
        e.starts_with("trajectory:") && e.contains("does not move"),
        "{e}"
    );
    for points in [0, 2] {
        let e = retime(&robot, &path, Some(points), false)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("grid:"), "{e}");
    }
}

#[test]
fn retimed_steps_never_cross_a_grid_point() {
    let robot = Robot::default_robot();
    let path = Trajectory::joint(&robot, &THETA0, &THETAF, &[], 0, 30.0).unwrap();
    let r = retime(&robot, &path, Some(11), false).unwrap();
    assert_eq!(r.steps(32), 40);
    assert_eq!(r.steps(1), 10);
    let times = r.law.times();
    let steps = r.steps(32);
    for i in 0..steps {
        let (t, h) = r.step(i, steps);
        let k = i / 4;
        assert!(t >= times[k] * (1.0 - 1e-15) && t + h <= times[k + 1] * (1.0 + 1e-15));
    }
}

#[test]
fn a_coarse_grid_is_never_slower_than_the_uniform_law() {
    // The uniform law at t_f,min keeps the limits, so the retimed motion is never longer: on
    // 3 to 8 grid points the TOPP-RA law of a shaped path is slower (it was up to 3x), and the
    // uniform law is taken; on a fine grid TOPP-RA's is.
    let robot = Robot::default_robot();
    let limits = Limits::of(&robot).unwrap();
    let c = [0.2, -0.1, 0.15, 0.05, -0.2, 0.1, 0.0];
    let path = Trajectory::joint(&robot, &THETA0, &THETAF, &c, 1, 30.0).unwrap();
    let tf_min = path.tf_min(&limits.velocity, &limits.acceleration);
    for points in [3, 4, 5, 6, 8, 20, 1000] {
        let r = retime_with(&path, &limits, None, points).unwrap();
        assert!(
            r.duration() <= tf_min * (1.0 + 1e-12),
            "{points} points: {} > {tf_min}",
            r.duration()
        );
        let (rv, ra) = sampled_ratios(&r, &limits, 2000.0);
        assert!(rv <= 1.0 + 1e-9 && ra <= 1.0 + 1e-9, "{points}: {rv} {ra}");
        if points <= 8 {
            assert_eq!(r.report.kind, Law::Uniform, "{points} points");
        }
    }
    let fine = retime_with(&path, &limits, None, 1000).unwrap();
    assert_eq!(fine.report.kind, Law::ToppRa);
    assert!(fine.duration() < 0.95 * tf_min);
}

/// The largest ratio |τ_j|/T_j of `m`'s free-floating torques sampled at `rate` Hz.
fn sampled_torque_ratio(robot: &Robot, m: &impl Motion, limits: &[f64], rate: f64) -> f64 {
    let n = m.dof();
    let (mut q, mut dq, mut ddq) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let samples = (m.duration() * rate).ceil() as usize;
    let mut r = 0.0f64;
    for k in 0..=samples {
        let t = m.duration() * k as f64 / samples as f64;
        m.evaluate(t, &mut q, &mut dq, &mut ddq);
        let tau = fbswarm::dynamics::joint_torques(robot, &q, &dq, &ddq);
        for j in 0..n {
            r = r.max(tau[j].abs() / limits[j]);
        }
    }
    r
}

#[test]
fn a_torque_limit_on_a_constant_inertia_is_an_acceleration_limit() {
    // One joint whose axis passes through the base CoM and the link CoM, with principal axes
    // along it: the motion is a relative rotation about that axis with the reduced inertia
    // H* = I_b I_l / (I_b + I_l) (constant, no Coriolis term), so |τ| ≤ T is |θ̈| ≤ T / H*.
    let (ib, il, v, t) = (30.0, 2.0, 0.4, 0.5);
    let hs = ib * il / (ib + il);
    let link = fbswarm::robot::Link::new(
        5.0,
        [0.0, 0.0, 0.3],
        [[1.0, 0.0, 0.0], [0.0, 1.5, 0.0], [0.0, 0.0, il]],
    );
    let mut joint = fbswarm::robot::Joint::dh(0.0, 0.0, 0.2, [-3.0, 3.0], link);
    joint.max_velocity = v;
    joint.max_acceleration = 1e6;
    joint.max_torque = t;
    let spec = fbswarm::robot::RobotSpec {
        name: String::new(),
        convention: Convention::Standard,
        base: fbswarm::robot::Base {
            mass: 100.0,
            inertia: [[20.0, 0.0, 0.0], [0.0, 25.0, 0.0], [0.0, 0.0, ib]],
        },
        mount: Default::default(),
        joints: vec![joint],
        tool: Default::default(),
        base_shape: Vec::new(),
        allowed_pairs: Vec::new(),
    };
    let robot = Robot::new(spec).unwrap();
    let tau = fbswarm::dynamics::joint_torques(&robot, &[0.7], &[0.3], &[0.2]);
    assert!(
        (tau[0] - hs * 0.2).abs() <= 1e-12,
        "τ = {} against H* θ̈ = {}",
        tau[0],
        hs * 0.2
    );
    for d in [0.3, 2.0] {
        let path = Trajectory::joint(&robot, &[-1.0], &[-1.0 + d], &[], 0, 10.0).unwrap();
        let exact = bang_bang(d, v, t / hs);
        let fast = retime(&robot, &path, Some(2000), true).unwrap();
        let err = (fast.duration() - exact) / exact;
        assert!((-1e-9..2e-3).contains(&err), "d = {d}: {err:e}");
        let rates_only = retime(&robot, &path, Some(2000), false).unwrap();
        assert!(rates_only.duration() < 0.9 * fast.duration());
        let rt = sampled_torque_ratio(&robot, &fast, &[t], 10_000.0);
        assert!(rt <= 1.0 + 1e-9 && rt > 0.999, "torque ratio {rt}");
    }
}

#[test]
fn torque_limits_hold_between_grid_points() {
    // The default robot with torque limits at 60% of what its rate-limited fastest motion asks:
    // the torque-limited law keeps every torque and rate limit on a 10 kHz resampling, a torque
    // limit binds, and it is slower than the rate-limited law.
    let robot = Robot::default_robot();
    let c = [0.2, -0.1, 0.15, 0.05, -0.2, 0.1, 0.0];
    let path = Trajectory::joint(&robot, &THETA0, &THETAF, &c, 1, 30.0).unwrap();
    let fast = retime(&robot, &path, Some(1000), false).unwrap();
    let peaks = fbswarm::dynamics::peak_torques(&robot, &fast, 2000);
    let tmax: Vec<f64> = peaks.iter().map(|p| 0.6 * p).collect();
    let limited = robot.with_max_torque(&tmax).unwrap();
    let limits = Limits::with_torque(&limited).unwrap();
    for points in [100, 1000] {
        let r = retime(&limited, &path, Some(points), true).unwrap();
        let (rv, ra) = sampled_ratios(&r, &limits, 10_000.0);
        let rt = sampled_torque_ratio(&limited, &r, &tmax, 10_000.0);
        assert!(rv <= 1.0 + 1e-9 && ra <= 1.0 + 1e-9, "{points}: {rv} {ra}");
        assert!(rt <= 1.0 + 1e-9, "{points} points: torque ratio {rt}");
        assert!(rt > 0.99, "{points} points: no torque limit binds ({rt})");
        assert!(r.duration() > fast.duration() * 1.05);
        assert!(r.report.max_excess <= 1e-9, "{:e}", r.report.max_excess);
        let worst = (0..robot.dof())
            .map(|j| r.report.peak_torque[j] / tmax[j])
            .fold(0.0, f64::max);
        assert!(
            (worst - rt).abs() <= 1e-3,
            "reported {worst} against sampled {rt}"
        );
    }
    // Without the robot the torques cannot be computed.
    assert!(retime_with(&path, &limits, None, 100).is_err());
}
