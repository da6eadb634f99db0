//! The whole-motion objectives (`peak`, `integral`) and the rotation limits: exact
//! derivatives against central differences, invariance under t_f, and the limits' rows.
use std::sync::Arc;

use fbswarm::disturbance::{Disturbance, Objective};
use fbswarm::kinematics::end_effector;
use fbswarm::problem::{CartesianFamily, Kind, Problem, Weights};
use fbswarm::robot::{Convention, Robot};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::common;
use common::random_robot;

#[allow(clippy::too_many_arguments)]
fn problem(
    robot: Robot,
    kind: Kind,
    th0: Vec<f64>,
    thf: Vec<f64>,
    k: usize,
    tf: f64,
    steps: usize,
    d: Disturbance,
) -> Problem {
    let robot = Arc::new(robot);
    let target = end_effector(&robot, &thf);
    Problem::new(
        robot,
        kind,
        th0,
        Some(thf),
        Some(target),
        k,
        CartesianFamily::Joint,
        tf,
        Weights::defaults(kind, d.objective),
        Some(steps),
        None,
        d,
    )
    .unwrap()
}

/// A random point inside the box (joint angles inside the limits' middle).
fn random_x(p: &Problem, rng: &mut impl Rng) -> Vec<f64> {
    (0..p.dim())
        .map(|j| {
            let (lo, hi) = (p.lower[j], p.upper[j]);
            let mid = 0.5 * (lo + hi);
            mid + 0.3 * (hi - lo) * rng.random_range(-0.5..0.5)
        })
        .collect()
}

/// Every row of r, c_e and the rotation rows of c_i against central differences (the rate
/// rows, whose peaks can switch, are checked elsewhere).
fn check(p: &Problem, v: &[f64]) {
    let e = p.nlp_eval(v).unwrap();
    let rate_rows = p
        .robot
        .max_velocity()
        .iter()
        .chain(&p.robot.max_acceleration())
        .filter(|l| l.is_finite())
        .count();
    let h = 1e-6;
    for j in 0..v.len() {
        let (mut vp, mut vm) = (v.to_vec(), v.to_vec());
        vp[j] += h;
        vm[j] -= h;
        let (ep, em) = (p.nlp_eval(&vp).unwrap(), p.nlp_eval(&vm).unwrap());
        let rows = [
            ("r", &e.r, &e.jr, &ep.r, &em.r, 0),
            ("ce", &e.ce, &e.je, &ep.ce, &em.ce, 0),
            ("ci", &e.ci, &e.ji, &ep.ci, &em.ci, rate_rows),
        ];
        for (name, val, jac, plus, minus, skip) in rows {
            let fd: Vec<f64> = (skip..val.len())
                .map(|i| (plus[i] - minus[i]) / (2.0 * h))
                .collect();
            let ex: Vec<f64> = (skip..val.len()).map(|i| jac[(i, j)]).collect();
            let scale = fd.iter().chain(&ex).fold(1e-3f64, |m, a| m.max(a.abs()));
            for (i, (a, b)) in ex.iter().zip(&fd).enumerate() {
                assert!(
                    (a - b).abs() <= 1e-6 * scale,
                    "{:?}: {name}[{}] / v[{j}]: exact {a:e}, central {b:e}",
                    p.disturbance.objective,
                    i + skip
                );
            }
        }
    }
}

#[test]
fn path_objectives_and_limits_match_central_differences_on_random_robots() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(21);
    for (trial, convention) in [
        Convention::Standard,
        Convention::Modified,
        Convention::General,
    ]
    .into_iter()
    .enumerate()
    {
        let n = 3 + trial;
        let robot = random_robot(&mut rng, n, convention);
        let th0: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
        let thf: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
        for (objective, final_rotation, max_rotation) in [
            (Objective::Peak, 1e-6, None),
            (Objective::Peak, 0.01, Some(2.0)),
            (Objective::Integral, 1e-6, Some(2.5)),
            (Objective::Integral, 0.02, None),
            (Objective::Final, 0.0, Some(2.0)),
        ] {
            let d = Disturbance {
                objective,
                final_rotation,
                max_rotation,
            };
            let kind = if trial == 1 {
                Kind::Joint
            } else {
                Kind::Cartesian
            };
            let p = problem(
                robot.clone(),
                kind,
                th0.clone(),
                thf.clone(),
                2,
                10.0,
                12,
                d,
            );
            let x = random_x(&p, &mut rng);
            let mut v = p.nlp_start(&x).unwrap();
            if objective == Objective::Peak {
                v[p.dim()] *= 1.1;
            }
            check(&p, &v);
        }
    }
}

#[test]
fn peak_and_integral_do_not_depend_on_the_duration() {
    let robot = Robot::default_robot();
    let th0 = vec![0.0, 0.5, 0.0, 1.0, 0.0, 0.5, 0.0];
    let thf = vec![0.8, 0.9, -0.5, 1.4, 0.6, 0.9, 0.4];
    let d = Disturbance {
        objective: Objective::Integral,
        ..Disturbance::default()
    };
    let x: Vec<f64> = (0..14).map(|j| 0.3 * ((j as f64) * 0.7).sin()).collect();
    let terms: Vec<_> = [7.0, 30.0, 400.0]
        .iter()
        .map(|&tf| {
            let p = problem(
                robot.clone(),
                Kind::Joint,
                th0.clone(),
                thf.clone(),
                2,
                tf,
                32,
                d,
            );
            p.terms(&x).unwrap()
        })
        .collect();
    let i0 = terms[0].rotation_integral;
    assert!(i0 > 1e-3, "a path that turns the base: {i0}");
    for t in &terms[1..] {
        assert!((t.rotation_integral - i0).abs() <= 1e-12 * i0, "{t:?}");
        assert!((t.peak_rotation - terms[0].peak_rotation).abs() <= 1e-12);
        assert!((t.attitude_error - terms[0].attitude_error).abs() <= 1e-13);
    }
}

#[test]
fn rotation_limits_enter_feasibility() {
    let robot = Robot::default_robot();
    let th0 = vec![0.0, 0.5, 0.0, 1.0, 0.0, 0.5, 0.0];
    let thf = vec![0.8, 0.9, -0.5, 1.4, 0.6, 0.9, 0.4];
    // The straight path of this move turns the base 19.47°: a peak problem holding the
    // final rotation within 1° is infeasible there, and so is a 10° max rotation.
    let held = Disturbance {
        objective: Objective::Peak,
        final_rotation: 1f64.to_radians(),
        max_rotation: None,
    };
    let limited = Disturbance {
        objective: Objective::Final,
        final_rotation: 0.0,
        max_rotation: Some(10f64.to_radians()),
    };
    let loose = Disturbance {
        objective: Objective::Final,
        final_rotation: 0.0,
        max_rotation: Some(30f64.to_radians()),
    };
    let f = |d| {
        let p = problem(
            robot.clone(),
            Kind::Joint,
            th0.clone(),
            thf.clone(),
            1,
            60.0,
            32,
            d,
        );
        p.feasibility(&[0.0; 7]).unwrap()
    };
    let (a, b, c) = (f(held), f(limited), f(loose));
    assert!(
        (a.final_rotation - (19.47f64 - 1.0).to_radians()).abs() < 0.01,
        "{a:?}"
    );
    assert!(!a.feasible() && a.task_feasible());
    assert!(
        b.max_rotation > 0.1 && !b.feasible() && b.task_feasible(),
        "{b:?}"
    );
    assert!(c.feasible(), "{c:?}");
}

#[test]
fn bad_limits_name_their_key() {
    for (d, key) in [
        (
            Disturbance {
                final_rotation: -1e-3,
                ..Disturbance::default()
            },
            "final_rotation",
        ),
        (
            Disturbance {
                max_rotation: Some(-1.0),
                ..Disturbance::default()
            },
            "max_rotation",
        ),
        (
            Disturbance {
                objective: Objective::Peak,
                final_rotation: 0.5,
                max_rotation: Some(0.1),
            },
            "max_rotation",
        ),
        (
            Disturbance {
                final_rotation: f64::NAN,
                ..Disturbance::default()
            },
            "final_rotation",
        ),
    ] {
        let err = d.validate().unwrap_err().to_string();
        assert!(err.starts_with(key), "{key}: {err}");
    }
}
