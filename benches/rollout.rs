//! Rollout speed and work–precision on the default robot's `joint` scenario.
//!
//! Prints, before the criterion measurements, the final base attitude error against a
//! converged reference and the time per rollout for several step counts of both integrators.
use std::hint::black_box;
use std::time::Instant;

use criterion::{criterion_group, Criterion};
use fbswarm::dynamics::{joint_torques, torque_jacobians};
use fbswarm::kinematics::Kinematics;
use fbswarm::momentum::base_velocity;
use fbswarm::quat;
use fbswarm::robot::{Frame, Robot};
use fbswarm::rollout::{final_state, record, Integrator, DEFAULT_STEPS};
use fbswarm::sensitivity::rollout_sensitivity;
use fbswarm::trajectory::Trajectory;

const THETA0: [f64; 7] = [0.0, 0.5, 0.0, 1.0, 0.0, 0.5, 0.0];
const THETAF: [f64; 7] = [0.8, 0.9, -0.5, 1.4, 0.6, 0.9, 0.4];

fn scenarios(robot: &Robot) -> Vec<(&'static str, Trajectory)> {
    vec![
        (
            "joint c=0",
            Trajectory::joint(robot, &THETA0, &THETAF, &[0.0; 7], 1, 10.0).unwrap(),
        ),
        (
            "joint c=±1",
            Trajectory::joint(
                robot,
                &THETA0,
                &THETAF,
                &[1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0],
                1,
                10.0,
            )
            .unwrap(),
        ),
        (
            "paper β=2e-5",
            Trajectory::paper(
                robot,
                &THETA0,
                &[2e-5, -2e-5, 2e-5, -2e-5, 2e-5, -2e-5, 2e-5],
                10.0,
            )
            .unwrap(),
        ),
    ]
}

fn time_per_rollout(robot: &Robot, traj: &Trajectory, steps: usize, method: Integrator) -> f64 {
    let reps = (20_000 / steps).max(20);
    let start = Instant::now();
    for _ in 0..reps {
        black_box(final_state(robot, black_box(traj), steps, method).unwrap());
    }
    start.elapsed().as_secs_f64() / reps as f64
}

fn work_precision() {
    let robot = Robot::default_robot();
    println!(
        "work-precision: final base attitude error (rad) vs converged reference, time per rollout"
    );
    for (name, traj) in scenarios(&robot) {
        let reference = final_state(&robot, &traj, 8192, Integrator::Magnus6)
            .unwrap()
            .quat;
        println!(
            "\n  scenario {name}: reference rotation {:.6e} rad",
            quat::rotation_angle(&nalgebra::Quaternion::identity(), &reference)
        );
        println!(
            "  {:>8} {:>6} {:>12} {:>12}",
            "method", "steps", "error rad", "µs/rollout"
        );
        for (method, label, grid) in [
            (
                Integrator::Magnus6,
                "magnus6",
                &[8usize, 16, 24, 32, 48, 64][..],
            ),
            (
                Integrator::Rk4,
                "rk4",
                &[64usize, 128, 192, 256, 384, 512][..],
            ),
        ] {
            for &steps in grid {
                let f = final_state(&robot, &traj, steps, method).unwrap();
                let err = quat::rotation_angle(&reference, &f.quat);
                let us = time_per_rollout(&robot, &traj, steps, method) * 1e6;
                let mark = if method == Integrator::Magnus6 && steps == DEFAULT_STEPS {
                    "  <- default"
                } else {
                    ""
                };
                println!("  {label:>8} {steps:>6} {err:>12.3e} {us:>12.2}{mark}");
            }
        }
    }
    println!();
}

/// The cost of every final output's Jacobian (exact, 21 parameters: free final angles and
/// two shape terms per joint) against one rollout, measured in the same run; finite
/// differences would cost 22 (forward) to 43 (central) rollouts.
fn jacobian_cost() {
    let robot = Robot::default_robot();
    let coeffs = [
        0.3, -0.2, 0.1, 0.25, -0.15, 0.2, 0.05, -0.1, 0.2, 0.1, -0.3, 0.15, 0.1, -0.05,
    ];
    let traj = Trajectory::joint(&robot, &THETA0, &THETAF, &coeffs, 2, 30.0).unwrap();
    let time = |f: &dyn Fn()| {
        let reps = 3000;
        for _ in 0..100 {
            f();
        }
        let start = Instant::now();
        for _ in 0..reps {
            f();
        }
        start.elapsed().as_secs_f64() / reps as f64
    };
    let one = time(&|| {
        black_box(
            final_state(&robot, black_box(&traj), DEFAULT_STEPS, Integrator::Magnus6).unwrap(),
        );
    });
    let jac = time(&|| {
        black_box(rollout_sensitivity(&robot, black_box(&traj), DEFAULT_STEPS).unwrap());
    });
    println!(
        "jacobian of all final outputs, 21 parameters, {DEFAULT_STEPS} steps: {:.1} µs; one rollout \
         {:.1} µs; ratio {:.2} (target <= 10; forward differences 22, central 43)\n",
        jac * 1e6,
        one * 1e6,
        jac / one
    );
}

fn bench(c: &mut Criterion) {
    let robot = Robot::default_robot();
    let traj = Trajectory::joint(&robot, &THETA0, &THETAF, &[0.0; 7], 1, 10.0).unwrap();
    let mut g = c.benchmark_group("rollout");
    g.bench_function("kinematics", |b| {
        b.iter(|| Kinematics::compute(&robot, black_box(&THETAF), &Frame::identity()))
    });
    g.bench_function("base velocity (eq 9)", |b| {
        b.iter(|| base_velocity(&robot, black_box(&THETAF), black_box(&THETA0)))
    });
    let ddq = [0.3, -0.2, 0.1, 0.4, -0.3, 0.2, 0.1];
    g.bench_function("joint torques (inverse dynamics)", |b| {
        b.iter(|| {
            joint_torques(
                &robot,
                black_box(&THETAF),
                black_box(&THETA0),
                black_box(&ddq),
            )
        })
    });
    g.bench_function("torque jacobians", |b| {
        b.iter(|| {
            torque_jacobians(
                &robot,
                black_box(&THETAF),
                black_box(&THETA0),
                black_box(&ddq),
            )
        })
    });
    g.bench_function("magnus6 default steps, final state", |b| {
        b.iter(|| {
            final_state(&robot, black_box(&traj), DEFAULT_STEPS, Integrator::Magnus6).unwrap()
        })
    });
    g.bench_function("rk4 256 steps, final state", |b| {
        b.iter(|| final_state(&robot, black_box(&traj), 256, Integrator::Rk4).unwrap())
    });
    g.bench_function("magnus6 default steps, recorded", |b| {
        b.iter(|| record(&robot, black_box(&traj), DEFAULT_STEPS, Integrator::Magnus6).unwrap())
    });
    let coeffs = [0.1; 14];
    let shaped = Trajectory::joint(&robot, &THETA0, &THETAF, &coeffs, 2, 30.0).unwrap();
    g.bench_function("magnus6 default steps, jacobian of 21 parameters", |b| {
        b.iter(|| rollout_sensitivity(&robot, black_box(&shaped), DEFAULT_STEPS).unwrap())
    });
    // The spline family, 8 segments (56 parameters): its exact rate maxima (the peak search)
    // and its rollout's Jacobian.
    let c8: Vec<f64> = (0..7 * 7).map(|j| 0.3 * (0.7 * j as f64).sin()).collect();
    let spline = Trajectory::spline(&robot, &THETA0, &THETAF, &c8, 8, 30.0).unwrap();
    g.bench_function("spline M=8, rate maxima", |b| {
        b.iter(|| black_box(&spline).rate_maxima())
    });
    g.bench_function(
        "spline M=8, magnus6 default steps, jacobian of 56 parameters",
        |b| b.iter(|| rollout_sensitivity(&robot, black_box(&spline), DEFAULT_STEPS).unwrap()),
    );
    g.finish();
}

criterion_group!(benches, bench);

fn main() {
    jacobian_cost();
    work_precision();
    benches();
    Criterion::default().configure_from_args().final_summary();
}
