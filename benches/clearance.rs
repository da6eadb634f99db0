//! Clearance of the default robot (its six checked pairs: capsules and the base cube): one
//! evaluation of every pair's signed distance, and the least one with its gradient ∂d/∂θ, at
//! configurations drawn over the joint limits (the same set for both). The baseline is the
//! chain's forward kinematics alone (`Posture::new`), measured in the same run: the ratios
//! say what the distance queries add to it.
use std::hint::black_box;
use std::time::Instant;

use criterion::{criterion_group, Criterion};
use fbswarm::collision::{self, Posture};
use fbswarm::robot::Robot;
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

fn configurations(robot: &Robot, count: usize) -> Vec<Vec<f64>> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
    let (lo, hi) = (robot.lower_limits(), robot.upper_limits());
    (0..count)
        .map(|_| {
            (0..robot.dof())
                .map(|i| rng.random_range(lo[i]..hi[i]))
                .collect()
        })
        .collect()
}

/// Mean time (µs) of `f` over the configurations, `rounds` times over.
fn mean_us(qs: &[Vec<f64>], rounds: usize, mut f: impl FnMut(&[f64])) -> f64 {
    let start = Instant::now();
    for _ in 0..rounds {
        for q in qs {
            f(q);
        }
    }
    start.elapsed().as_secs_f64() * 1e6 / (rounds * qs.len()) as f64
}

fn bench(c: &mut Criterion) {
    let robot = Robot::default_robot();
    let qs = configurations(&robot, 256);
    let kin = mean_us(&qs, 200, |q| {
        black_box(Posture::new(&robot, q));
    });
    let all = mean_us(&qs, 200, |q| {
        let post = Posture::new(&robot, q);
        black_box(collision::distances(&robot.geometry, &post));
    });
    let grad = mean_us(&qs, 200, |q| {
        black_box(collision::clearance(&robot, q));
    });
    println!(
        "default robot, {} pairs: kinematics {kin:.2} µs; every pair's distance {all:.2} µs ({:.1}× kinematics); \
         the least with its gradient {grad:.2} µs ({:.1}×)",
        robot.geometry.pairs.len(),
        all / kin,
        grad / kin
    );
    let mut i = 0;
    c.bench_function("clearance/distances (6 pairs)", |b| {
        b.iter(|| {
            i = (i + 1) % qs.len();
            let post = Posture::new(&robot, &qs[i]);
            black_box(collision::distances(&robot.geometry, &post))
        })
    });
    c.bench_function("clearance/least with gradient", |b| {
        b.iter(|| {
            i = (i + 1) % qs.len();
            black_box(collision::clearance(&robot, &qs[i]))
        })
    });
}

criterion_group!(benches, bench);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
}
