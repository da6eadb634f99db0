//! Shared helpers of the Rust integration tests: random robots of either convention.
#![allow(dead_code)]
use fbswarm::robot::{Base, Convention, Joint, Link, Placement, Robot, RobotSpec};
use nalgebra::{Matrix3, Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

pub fn random_rotation(rng: &mut impl Rng) -> Matrix3<f64> {
    let axis = Vector3::new(
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
    );
    Rotation3::from_scaled_axis(axis * 2.0).into_inner()
}

pub fn to_arr(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    [0, 1, 2].map(|i| [0, 1, 2].map(|j| m[(i, j)]))
}

/// An inertia tensor R diag(p) Rᵀ whose principal moments satisfy the triangle inequality.
pub fn random_inertia(rng: &mut impl Rng, scale: f64) -> [[f64; 3]; 3] {
    let a: f64 = rng.random_range(0.5..1.0) * scale;
    let b: f64 = rng.random_range(0.5..1.0) * scale;
    let c: f64 = rng.random_range((a - b).abs() + 0.01 * scale..a + b);
    let r = random_rotation(rng);
    to_arr(&(r * Matrix3::from_diagonal(&Vector3::new(a, b, c)) * r.transpose()))
}

pub fn random_robot(rng: &mut impl Rng, n: usize, convention: Convention) -> Robot {
    let v3 = |rng: &mut Xoshiro256PlusPlus, s: f64| [0; 3].map(|_| rng.random_range(-s..s));
    let mut r2 = Xoshiro256PlusPlus::seed_from_u64(rng.random());
    let joints = (0..n)
        .map(|_| {
            let alpha = r2.random_range(-3.0..3.0);
            let a = r2.random_range(-0.5..0.5);
            let d = r2.random_range(-0.8..0.8);
            let offset = r2.random_range(-1.0..1.0);
            let link = Link::new(
                r2.random_range(1.0..50.0),
                v3(&mut r2, 0.5),
                random_inertia(&mut r2, 2.0),
            );
            let mut j = Joint::dh(alpha, a, d, [-3.0, 3.0], link);
            j.offset = offset;
            if convention == Convention::General {
                // A general joint: a random origin and a random axis.
                j.alpha = None;
                j.a = None;
                j.d = None;
                j.origin = Some(Placement {
                    position: [a, d, alpha / 4.0],
                    rotation: to_arr(&random_rotation(&mut r2)),
                });
                j.axis = Some(v3(&mut r2, 1.0));
            }
            j
        })
        .collect();
    let spec = RobotSpec {
        name: String::new(),
        convention,
        base: Base {
            mass: r2.random_range(50.0..500.0),
            inertia: random_inertia(&mut r2, 100.0),
        },
        mount: Placement {
            position: v3(&mut r2, 0.8),
            rotation: to_arr(&random_rotation(&mut r2)),
        },
        joints,
        tool: Placement {
            position: v3(&mut r2, 0.3),
            rotation: to_arr(&random_rotation(&mut r2)),
        },
        base_shape: Vec::new(),
        allowed_pairs: Vec::new(),
    };
    Robot::new(spec).unwrap()
}
