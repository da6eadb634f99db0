//! Retiming speed: TOPP-RA on the default robot's 7-joint paths for several grid sizes
//! (target: 1000 grid points in at most 5 ms), against the baseline of one evaluation of
//! the path at every grid point, measured in the same run, and the exact uniform t_f,min.
//!
//! Prints, before the criterion measurements, per grid size: the time of one retiming, the
//! ratio to the path evaluation, the retimed duration against t_f,min, the repairs needed
//! and the largest excess over a limit on the check.
use std::hint::black_box;
use std::time::Instant;

use criterion::{criterion_group, Criterion};
use fbswarm::dynamics::peak_torques;
use fbswarm::retime::{retime_with, Limits};
use fbswarm::robot::Robot;
use fbswarm::trajectory::Trajectory;

const THETA0: [f64; 7] = [0.0, 0.5, 0.0, 1.0, 0.0, 0.5, 0.0];
const THETAF: [f64; 7] = [0.8, 0.9, -0.5, 1.4, 0.6, 0.9, 0.4];
const COEFFS: [f64; 14] = [
    1.0, -1.0, 0.5, 0.3, -0.8, 0.4, 0.2, 0.1, -0.3, 0.6, 0.0, 0.5, -0.2, 0.1,
];

fn per_call<T>(reps: usize, mut f: impl FnMut() -> T) -> f64 {
    let start = Instant::now();
    for _ in 0..reps {
        black_box(f());
    }
    start.elapsed().as_secs_f64() / reps as f64
}

fn table(robot: &Robot, path: &Trajectory) {
    let limits = Limits::of(robot).unwrap();
    let tf_min = path.tf_min(&limits.velocity, &limits.acceleration);
    println!("retime, default robot, joint path K = 2 (t_f,min {tf_min:.4} s)");
    println!(
        "{:>7} {:>10} {:>12} {:>7} {:>12} {:>8} {:>10}",
        "points", "time (ms)", "eval (ms)", "ratio", "duration (s)", "repairs", "excess"
    );
    let n = path.dof();
    for points in [100, 250, 500, 1000, 2000, 4000] {
        let reps = (200_000 / points).max(5);
        let t = per_call(reps, || retime_with(path, &limits, None, points).unwrap());
        let (mut q, mut d1, mut d2) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let e = per_call(reps, || {
            for k in 0..points {
                path.path_point(k as f64 / (points - 1) as f64, &mut q, &mut d1, &mut d2);
            }
            d2[0]
        });
        let r = retime_with(path, &limits, None, points).unwrap();
        println!(
            "{points:>7} {:>10.3} {:>12.4} {:>7.1} {:>12.4} {:>8} {:>10.1e}",
            t * 1e3,
            e * 1e3,
            t / e,
            r.duration(),
            r.report.repairs,
            r.report.max_excess
        );
    }
}

fn bench(c: &mut Criterion) {
    let robot = Robot::default_robot();
    let limits = Limits::of(&robot).unwrap();
    let straight = Trajectory::joint(&robot, &THETA0, &THETAF, &[], 0, 30.0).unwrap();
    let shaped = Trajectory::joint(&robot, &THETA0, &THETAF, &COEFFS, 2, 30.0).unwrap();
    let mut g = c.benchmark_group("retime");
    g.bench_function("straight path, 1000 points", |b| {
        b.iter(|| retime_with(black_box(&straight), &limits, None, 1000).unwrap())
    });
    g.bench_function("K = 2 path, 1000 points", |b| {
        b.iter(|| retime_with(black_box(&shaped), &limits, None, 1000).unwrap())
    });
    // Torque limits at half of what the rate-limited law of the K = 2 path asks.
    let fast = retime_with(&shaped, &limits, None, 1000).unwrap();
    let peaks: Vec<f64> = peak_torques(&robot, &fast, 2000)
        .iter()
        .map(|p| 0.5 * p)
        .collect();
    let limited = robot.with_max_torque(&peaks).unwrap();
    let with_torque = Limits::with_torque(&limited).unwrap();
    g.bench_function("K = 2 path, torque limits, 1000 points", |b| {
        b.iter(|| retime_with(black_box(&shaped), &with_torque, Some(&limited), 1000).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);

fn main() {
    let robot = Robot::default_robot();
    let shaped = Trajectory::joint(&robot, &THETA0, &THETAF, &COEFFS, 2, 30.0).unwrap();
    table(&robot, &shaped);
    benches();
    Criterion::default().configure_from_args().final_summary();
}
