//! Rollout speed and work–precision on the default robot's `joint` scenario.
//!
//! Prints, before the criterion measurements, the final base attitude error against a
//! converged reference and the time per rollout for several step counts of both integrators.
use std::hint::black_box;
use std::time::Instant;

use criterion::{criterion_group, Criterion};
use fbswarm::quat;
use fbswarm::robot::Robot;
use fbswarm::rollout::{final_state, record, Method, DEFAULT_STEPS};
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

fn time_per_rollout(robot: &Robot, traj: &Trajectory, steps: usize, method: Method) -> f64 {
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
        let reference = final_state(&robot, &traj, 8192, Method::Magnus6)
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
                Method::Magnus6,
                "magnus6",
                &[8usize, 16, 24, 32, 48, 64][..],
            ),
            (Method::Rk4, "rk4", &[64usize, 128, 192, 256, 384, 512][..]),
        ] {
            for &steps in grid {
                let f = final_state(&robot, &traj, steps, method).unwrap();
                let err = quat::rotation_angle(&reference, &f.quat);
                let us = time_per_rollout(&robot, &traj, steps, method) * 1e6;
                let mark = if method == Method::Magnus6 && steps == DEFAULT_STEPS {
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

fn bench(c: &mut Criterion) {
    let robot = Robot::default_robot();
    let traj = Trajectory::joint(&robot, &THETA0, &THETAF, &[0.0; 7], 1, 10.0).unwrap();
    let mut g = c.benchmark_group("rollout");
    g.bench_function("magnus6 default steps, final state", |b| {
        b.iter(|| final_state(&robot, black_box(&traj), DEFAULT_STEPS, Method::Magnus6).unwrap())
    });
    g.bench_function("rk4 256 steps, final state", |b| {
        b.iter(|| final_state(&robot, black_box(&traj), 256, Method::Rk4).unwrap())
    });
    g.bench_function("magnus6 default steps, recorded", |b| {
        b.iter(|| record(&robot, black_box(&traj), DEFAULT_STEPS, Method::Magnus6).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);

fn main() {
    work_precision();
    benches();
    Criterion::default().configure_from_args().final_summary();
}
