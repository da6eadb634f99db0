use super::*;
use crate::robot::default_spec;
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// The default robot, one with asymmetric limits of varied width, and a 3-joint arm with
/// narrow limits.
fn robots() -> Vec<Robot> {
    let mut asym = default_spec();
    for (k, j) in asym.joints.iter_mut().enumerate() {
        j.limits = [-2.5 + 0.2 * k as f64, 1.0 + 0.3 * k as f64];
    }
    let mut short = default_spec();
    short.joints.truncate(3);
    for j in &mut short.joints {
        j.limits = [-0.4, 0.9];
    }
    vec![
        Robot::default_robot(),
        Robot::new(asym).unwrap(),
        Robot::new(short).unwrap(),
    ]
}

/// One trajectory's parameters: p (β or θf) per joint and c (n × K).
#[derive(Clone, Debug)]
struct Case {
    paper: bool,
    theta0: Vec<f64>,
    p: Vec<f64>,
    c: Vec<f64>,
    k: usize,
    tf: f64,
}

impl Case {
    fn random(robot: &Robot, rng: &mut Xoshiro256PlusPlus, paper: bool, k: usize) -> Case {
        Case::random_scaled(robot, rng, paper, k, 2.0, 0.8)
    }

    /// θ0 (and θf) inside the limits, t_f in 5..40 s; for the paper family Δ_i within
    /// ±`sweep`; c within ±`shape`.
    fn random_scaled(
        robot: &Robot,
        rng: &mut Xoshiro256PlusPlus,
        paper: bool,
        k: usize,
        sweep: f64,
        shape: f64,
    ) -> Case {
        let n = robot.dof();
        let (lo, hi) = (robot.lower_limits(), robot.upper_limits());
        let tf = rng.random_range(5.0..40.0);
        let inside = |rng: &mut Xoshiro256PlusPlus, i: usize| {
            lo[i] + (hi[i] - lo[i]) * rng.random_range(0.05..0.95)
        };
        let theta0 = (0..n).map(|i| inside(rng, i)).collect();
        let p = if paper {
            (0..n)
                .map(|_| rng.random_range(-sweep..sweep) / sweep_per_beta(tf))
                .collect()
        } else {
            (0..n).map(|i| inside(rng, i)).collect()
        };
        let c = (0..n * k)
            .map(|_| rng.random_range(-shape..shape))
            .collect();
        Case {
            paper,
            theta0,
            p,
            c,
            k,
            tf,
        }
    }

    fn build(&self, robot: &Robot) -> Trajectory {
        if self.paper {
            Trajectory::paper_shaped(robot, &self.theta0, &self.p, &self.c, self.k, self.tf)
        } else {
            Trajectory::joint(robot, &self.theta0, &self.p, &self.c, self.k, self.tf)
        }
        .unwrap()
    }

    /// The same path u(τ) over `tf`.
    fn retimed(&self, tf: f64) -> Case {
        let mut c = self.clone();
        if self.paper {
            let scale = (self.tf / tf).powi(5);
            c.p.iter_mut().for_each(|b| *b *= scale);
        }
        c.tf = tf;
        c
    }

    /// Parameter j of joint i ([p_i, c_i1..c_iK]) moved by `h`.
    fn moved(&self, i: usize, j: usize, h: f64) -> Case {
        let mut c = self.clone();
        if j == 0 {
            c.p[i] += h;
        } else {
            c.c[i * self.k + j - 1] += h;
        }
        c
    }
}

/// The fourth-order central difference from values at −2h, −h, h and 2h.
fn central(v: [f64; 4], h: f64) -> f64 {
    (8.0 * (v[2] - v[1]) - (v[3] - v[0])) / (12.0 * h)
}

/// Steps of the differences: ±h and ±2h.
const STEPS: [f64; 4] = [-2.0, -1.0, 1.0, 2.0];

/// Largest change of u_i over [0, t_f] among the joints, sampled.
fn largest_sweep(traj: &Trajectory) -> f64 {
    (0..traj.dof())
        .map(|i| {
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for s in 0..=2000 {
                let u = traj.sine_argument_derivatives(i, s as f64 / 2000.0)[0];
                (lo, hi) = (lo.min(u), hi.max(u));
            }
            hi - lo
        })
        .fold(0.0, f64::max)
}

/// Checks the peaks against `samples` + 1 evenly spaced evaluations. A sample δ from a peak
/// falls short of it by ½ |x''| δ² (in τ), relative 1.7e-9 at 200k samples for a sharp
/// acceleration peak with |x''/x| ≈ 550, so these checks take 500k.
fn assert_peaks_match_dense(traj: &Trajectory, samples: usize, what: &str) {
    let (pv, pa) = traj.rate_peaks();
    let (dv, da) = traj.peak_rates(samples);
    for i in 0..traj.dof() {
        for (kind, peak, dense) in [("velocity", pv[i], dv[i]), ("acceleration", pa[i], da[i])] {
            assert!(
                dense <= peak.value * (1.0 + 1e-9),
                "{what}: joint {i} {kind}: a sample {dense} exceeds the peak {}",
                peak.value
            );
            assert!(
                peak.value - dense <= 1e-9 * peak.value,
                "{what}: joint {i} {kind}: peak {} vs dense max {dense} (rel {:e})",
                peak.value,
                (peak.value - dense) / peak.value
            );
        }
    }
}

#[test]
fn peaks_match_dense_sampling() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
    for (r, robot) in robots().iter().enumerate() {
        for paper in [false, true] {
            for k in 0..=4 {
                let case = Case::random(robot, &mut rng, paper, k);
                let what = format!("robot {r}, paper {paper}, K {k}, tf {:.2}", case.tf);
                assert_peaks_match_dense(&case.build(robot), 500_000, &what);
            }
        }
    }
}

#[test]
fn peaks_match_dense_sampling_when_u_sweeps_past_pi() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(12);
    for (r, robot) in robots().iter().take(2).enumerate() {
        for paper in [false, true] {
            for k in [1, 3] {
                let case = Case::random_scaled(robot, &mut rng, paper, k, 6.0, 4.0);
                let traj = case.build(robot);
                let sweep = largest_sweep(&traj);
                assert!(sweep > std::f64::consts::PI, "sweep {sweep}");
                let what = format!("robot {r}, paper {paper}, K {k}, sweep {sweep:.2}");
                assert_peaks_match_dense(&traj, 500_000, &what);
            }
        }
    }
}

#[test]
fn peaks_match_dense_sampling_with_64_shape_terms() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(13);
    let robot = Robot::default_robot();
    for paper in [false, true] {
        let case = Case::random_scaled(&robot, &mut rng, paper, 64, 2.0, 0.3);
        let what = format!("paper {paper}, K 64");
        assert_peaks_match_dense(&case.build(&robot), 500_000, &what);
    }
}

#[test]
fn a_joint_at_rest_has_zero_peaks() {
    let robot = Robot::default_robot();
    let th0 = [0.1, -0.2, 0.3, 0.4, -0.5, 0.6, 0.0];
    let mut thf = th0;
    thf[2] = 1.0;
    let traj = Trajectory::joint(&robot, &th0, &thf, &[0.0; 14], 2, 10.0).unwrap();
    let (v, a) = traj.rate_peaks();
    for i in (0..7).filter(|&i| i != 2) {
        assert_eq!(v[i], Peak::at(0.0, 0.0));
        assert_eq!(a[i], Peak::at(0.0, 0.0));
    }
    assert!(v[2].value > 0.0 && a[2].value > 0.0);
    let none = [f64::INFINITY; 7];
    assert_eq!(traj.tf_min(&none, &none), 0.0);
}

#[test]
fn jets_match_evaluate_and_differences() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(14);
    let robot = Robot::default_robot();
    let (mut q, mut dq, mut ddq) = ([0.0; 7], [0.0; 7], [0.0; 7]);
    for k in [0, 3, 64] {
        for paper in [false, true] {
            let shape = if k == 64 { 0.3 } else { 0.8 };
            let traj = Case::random_scaled(&robot, &mut rng, paper, k, 2.0, shape).build(&robot);
            let tf = traj.tf;
            for tau in [1e-3, 0.02, 0.31, 0.5, 0.77, 0.995] {
                traj.evaluate(tau * tf, &mut q, &mut dq, &mut ddq);
                let h = 1e-4;
                for i in 0..7 {
                    let p = traj.point(i, tau);
                    let near = STEPS.map(|m| traj.point(i, tau + m * h));
                    let close = |a: f64, b: f64, scale: f64| {
                        (a - b).abs() <= 1e-6 * (a.abs() + b.abs()) + 1e-9 * scale
                    };
                    let scale = traj.alpha1[i] * (1.0 + traj.du[i].abs());
                    let pairs = [
                        (p.d[0], dq[i] * tf),
                        (p.d[1], ddq[i] * tf * tf),
                        (p.d[2], central(near.map(|p| p.d[1]), h)),
                        (p.d[3], central(near.map(|p| p.d[2]), h)),
                    ];
                    for (order, (jet, other)) in pairs.into_iter().enumerate() {
                        assert!(
                            close(jet, other, scale),
                            "K {k}, paper {paper}, τ {tau}, joint {i}, order {}: {jet} vs {other}",
                            order + 1
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn peak_times_are_roots_of_the_next_derivative() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(15);
    for robot in &robots() {
        let n = robot.dof();
        let (mut q, mut dq, mut ddq) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for paper in [false, true] {
            for k in 0..=4 {
                for (sweep, shape) in [(2.0, 0.8), (6.0, 4.0)] {
                    let case = Case::random_scaled(robot, &mut rng, paper, k, sweep, shape);
                    let traj = case.build(robot);
                    let tf = traj.tf;
                    let (pv, pa) = traj.rate_peaks();
                    for i in 0..n {
                        for (r, peak) in [(0, pv[i]), (1, pa[i])] {
                            let what = format!("paper {paper}, K {k}, joint {i}, r {r}");
                            assert!(peak.t > 0.0 && peak.t < tf, "{what}: t {}", peak.t);
                            let tau = peak.t / tf;
                            // The root to machine precision: a Newton step from it is tiny,
                            // and f changes sign across it.
                            let p = traj.point(i, tau);
                            assert!(
                                (p.f(r) / p.df(r)).abs() <= 1e-12,
                                "{what}: f {} f' {}",
                                p.f(r),
                                p.df(r)
                            );
                            let (lo, hi) = (traj.point(i, tau - 1e-7), traj.point(i, tau + 1e-7));
                            assert!(lo.f(r) * hi.f(r) < 0.0, "{what}: no sign change");
                            // The value and sign are those of `evaluate` there.
                            traj.evaluate(peak.t, &mut q, &mut dq, &mut ddq);
                            let x = [dq[i], ddq[i]][r];
                            assert!((x.abs() - peak.value).abs() <= 1e-12 * peak.value, "{what}");
                            assert_eq!(x.signum(), peak.sign, "{what}");
                            if r == 0 {
                                assert!(ddq[i].abs() <= 1e-9 * pa[i].value, "{what}: θ̈ {}", ddq[i]);
                            } else {
                                for dt in [1e-5 * tf, 1e-3 * tf] {
                                    for t in [peak.t - dt, peak.t + dt] {
                                        traj.evaluate(t, &mut q, &mut dq, &mut ddq);
                                        assert!(
                                            ddq[i].abs() <= peak.value,
                                            "{what}: not a maximum"
                                        );
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
    }
}

#[test]
fn tf_min_puts_the_binding_peak_at_its_limit() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(16);
    for robot in &robots() {
        let n = robot.dof();
        for paper in [false, true] {
            for k in 0..=3 {
                let case = Case::random(robot, &mut rng, paper, k);
                let traj = case.build(robot);
                let limits: Vec<(Vec<f64>, Vec<f64>)> = vec![
                    (robot.max_velocity(), robot.max_acceleration()),
                    (
                        (0..n).map(|_| rng.random_range(0.05..1.0)).collect(),
                        (0..n).map(|_| rng.random_range(0.01..0.5)).collect(),
                    ),
                    (vec![f64::INFINITY; n], robot.max_acceleration()),
                    (
                        robot.max_velocity(),
                        (0..n)
                            .map(|i| if i % 2 == 0 { f64::INFINITY } else { 0.05 })
                            .collect(),
                    ),
                ];
                for (vmax, amax) in &limits {
                    let what = format!("paper {paper}, K {k}, limits {vmax:?} {amax:?}");
                    let tmin = traj.tf_min(vmax, amax);
                    assert!(tmin > 0.0 && tmin.is_finite(), "{what}: {tmin}");
                    let (pv, pa) = case.retimed(tmin).build(robot).rate_peaks();
                    let ratios: Vec<f64> = (0..n)
                        .flat_map(|i| [pv[i].value / vmax[i], pa[i].value / amax[i]])
                        .collect();
                    let worst = ratios.iter().cloned().fold(0.0, f64::max);
                    assert!((worst - 1.0).abs() <= 1e-9, "{what}: binding ratio {worst}");
                    assert!(
                        ratios.iter().all(|&r| r <= 1.0 + 1e-9),
                        "{what}: {ratios:?}"
                    );
                    // Shorter breaks a limit, longer keeps them all with room.
                    let (sv, sa) = case.retimed(tmin * 0.999).build(robot).rate_peaks();
                    assert!((0..n).any(|i| sv[i].value > vmax[i] || sa[i].value > amax[i]));
                }
            }
        }
    }
}

/// Checks an analytic derivative against a central difference of values of size `f` with
/// step `h`: relative 1e-6 above a floor of the difference's own rounding, 100 ε |f| / h,
/// and 1e-12 of the derivative's natural size `size`.
fn assert_close(an: f64, fd: f64, f: f64, h: f64, size: f64, what: &str) {
    let floor = 100.0 * f64::EPSILON * f.abs() / h + 1e-12 * size;
    assert!(
        (an - fd).abs() <= 1e-6 * an.abs() + floor,
        "{what}: analytic {an:e}, central difference {fd:e}"
    );
}

#[test]
fn joint_sensitivity_matches_central_differences() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(17);
    let robot = Robot::default_robot();
    let n = robot.dof();
    let (mut q, mut dq, mut ddq) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let taus = [
        -0.1, 0.0, 1e-4, 1e-3, 0.013, 0.3, 0.5, 0.71, 0.999, 0.9999, 1.0, 1.2,
    ];
    for paper in [false, true] {
        for k in [0, 1, 3, 6] {
            let case = Case::random(&robot, &mut rng, paper, k);
            let traj = case.build(&robot);
            let tf = traj.tf;
            let mut out = vec![(0.0, 0.0, 0.0); 1 + k];
            for i in 0..n {
                for j in 0..=k {
                    // Steps that move u_i by about 1e-3.
                    let per_q = if j == 0 {
                        traj.sweep_per_parameter(i)
                    } else {
                        1.0
                    };
                    let h = 1e-3 / per_q;
                    let moved = STEPS.map(|m| case.moved(i, j, m * h).build(&robot));
                    for tau in taus {
                        let t = tau * tf;
                        let what = format!("paper {paper}, K {k}, joint {i}, param {j}, τ {tau}");
                        traj.joint_sensitivity(i, t, &mut out);
                        traj.evaluate(t, &mut q, &mut dq, &mut ddq);
                        let (q0, dq0, ddq0) = (q.clone(), dq.clone(), ddq.clone());
                        let values = moved.each_ref().map(|m| {
                            m.evaluate(t, &mut q, &mut dq, &mut ddq);
                            // Nothing else moves with joint i's parameters.
                            for o in (0..n).filter(|&o| o != i) {
                                assert_eq!(
                                    (q[o], dq[o], ddq[o]),
                                    (q0[o], dq0[o], ddq0[o]),
                                    "{what}"
                                );
                            }
                            [q[i], dq[i], ddq[i]]
                        });
                        let size = traj.alpha1[i] * per_q;
                        let parts = [
                            ("θ", out[j].0, q0[i], size),
                            ("θ̇", out[j].1, dq0[i], size / tf),
                            ("θ̈", out[j].2, ddq0[i], size / (tf * tf)),
                        ];
                        for (r, (name, an, f, size)) in parts.into_iter().enumerate() {
                            let fd = central(values.map(|v| v[r]), h);
                            assert_close(an, fd, f, h, size, &format!("{what} {name}"));
                        }
                    }
                }
            }
        }
    }
}

#[test]
fn peak_gradient_matches_central_differences() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(18);
    for robot in robots().iter().take(2) {
        let n = robot.dof();
        for paper in [false, true] {
            for k in [0, 2, 4] {
                let case = Case::random(robot, &mut rng, paper, k);
                let traj = case.build(robot);
                let tf = traj.tf;
                let (pv, pa) = traj.rate_peaks();
                let mut grad = vec![0.0; 1 + k];
                for i in 0..n {
                    for j in 0..=k {
                        let per_q = if j == 0 {
                            traj.sweep_per_parameter(i)
                        } else {
                            1.0
                        };
                        let h = 1e-3 / per_q;
                        let moved =
                            STEPS.map(|m| case.moved(i, j, m * h).build(robot).rate_peaks());
                        for (acceleration, peak) in [(false, pv[i]), (true, pa[i])] {
                            let what = format!(
                                "paper {paper}, K {k}, joint {i}, acceleration {acceleration}, param {j}"
                            );
                            traj.peak_gradient(i, &peak, acceleration, &mut grad);
                            let peaks =
                                moved
                                    .each_ref()
                                    .map(|(v, a)| if acceleration { a[i] } else { v[i] });
                            // The same local maximum throughout (no switch between two).
                            assert!(
                                peaks.iter().all(|p| (p.t - peak.t).abs() < 1e-2 * tf),
                                "{what}: switched"
                            );
                            let fd = central(peaks.map(|p| p.value), h);
                            assert_close(grad[j], fd, peak.value, h, peak.value * per_q, &what);
                        }
                    }
                }
            }
        }
    }
}

/// Wild trajectories (K up to 64, sweeps of u up to ~12 rad, θ0, θf near the limits): no
/// sample of 20k exceeds a peak, so no root is missed. Takes a while in a debug build:
/// `cargo test --release --lib peaks_hold_on_wild_trajectories -- --ignored`.
#[test]
#[ignore]
fn peaks_hold_on_wild_trajectories() {
    let robot = Robot::default_robot();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(20);
    let (lo, hi) = (robot.lower_limits(), robot.upper_limits());
    for case in 0..3000 {
        let k = [0, 1, 2, 3, 4, 5, 6, 8, 12, 16, 32, 64][case % 12];
        let paper = case % 2 == 0;
        let tf = rng.random_range(5.0..40.0);
        let sweep = rng.random_range(0.01..12.0);
        let shape = rng.random_range(0.0..5.0) / (1.0 + k as f64 / 8.0);
        let mut near_limits = || -> Vec<f64> {
            (0..7)
                .map(|i| lo[i] + (hi[i] - lo[i]) * rng.random_range(0.001..0.999))
                .collect()
        };
        let (theta0, thetaf) = (near_limits(), near_limits());
        let c: Vec<f64> = (0..7 * k)
            .map(|_| rng.random_range(-shape..shape))
            .collect();
        let traj = if paper {
            let beta: Vec<f64> = (0..7)
                .map(|_| rng.random_range(-sweep..sweep) / sweep_per_beta(tf))
                .collect();
            Trajectory::paper_shaped(&robot, &theta0, &beta, &c, k, tf)
        } else {
            Trajectory::joint(&robot, &theta0, &thetaf, &c, k, tf)
        }
        .unwrap();
        let (pv, pa) = traj.rate_peaks();
        let (dv, da) = traj.peak_rates(20_000);
        for i in 0..7 {
            for (peak, dense) in [(pv[i], dv[i]), (pa[i], da[i])] {
                assert!(
                    dense <= peak.value * (1.0 + 1e-12),
                    "case {case}, K {k}, paper {paper}, joint {i}: sample {dense} above peak {}",
                    peak.value
                );
            }
        }
    }
}

/// Time per call of `rate_peaks`, `tf_min`, `joint_sensitivity` and `evaluate`, 7 joints:
/// `cargo test --release --lib rate_peaks_timing -- --ignored --nocapture`.
#[test]
#[ignore]
fn rate_peaks_timing() {
    use std::hint::black_box;
    use std::time::Instant;
    let robot = Robot::default_robot();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(19);
    let (mut q, mut dq, mut ddq) = ([0.0; 7], [0.0; 7], [0.0; 7]);
    let (vmax, amax) = (robot.max_velocity(), robot.max_acceleration());
    for (paper, k) in [(false, 1), (false, 4), (true, 0), (true, 2), (false, 16)] {
        let traj = Case::random(&robot, &mut rng, paper, k).build(&robot);
        // The best of five rounds, in ns per call.
        let time = |reps: usize, f: &mut dyn FnMut(usize)| {
            (0..5)
                .map(|_| {
                    let start = Instant::now();
                    for r in 0..reps {
                        f(r);
                    }
                    start.elapsed().as_secs_f64() / reps as f64 * 1e9
                })
                .fold(f64::INFINITY, f64::min)
        };
        let eval = time(200_000, &mut |r| {
            traj.evaluate(black_box(r as f64 * 1e-4), &mut q, &mut dq, &mut ddq);
            black_box(&ddq);
        });
        let peaks = time(5_000, &mut |_| {
            black_box(black_box(&traj).rate_peaks());
        });
        let tmin = time(5_000, &mut |_| {
            black_box(black_box(&traj).tf_min(&vmax, &amax));
        });
        let mut out = vec![(0.0, 0.0, 0.0); 1 + k];
        let sens = time(200_000, &mut |r| {
            traj.joint_sensitivity(r % 7, black_box(r as f64 * 1e-4), &mut out);
            black_box(&out);
        });
        println!(
            "paper {paper}, K {k:2}: evaluate {eval:7.1} ns, rate_peaks {peaks:9.1} ns \
             ({:.0} evaluates), tf_min {tmin:9.1} ns, joint_sensitivity {sens:6.1} ns",
            peaks / eval
        );
    }
}

/// Condition number of the Gram matrix ∫₀¹ b_j b_k dτ (trapezoid rule, 20 000 cells) of K
/// shape functions given by `values(τ, out)`.
fn gram_condition(k: usize, values: &dyn Fn(f64, &mut [f64])) -> f64 {
    const CELLS: usize = 20_000;
    let mut g = nalgebra::DMatrix::<f64>::zeros(k, k);
    let mut v = vec![0.0; k];
    for s in 0..=CELLS {
        let w = if s == 0 || s == CELLS { 0.5 } else { 1.0 } / CELLS as f64;
        values(s as f64 / CELLS as f64, &mut v);
        for a in 0..k {
            for b in 0..k {
                g[(a, b)] += w * v[a] * v[b];
            }
        }
    }
    let e = nalgebra::SymmetricEigen::new(g).eigenvalues;
    e.max() / e.min()
}

/// The span polynomials the basis is evaluated from agree with the Cox–de Boor recurrence
/// at random points of every span, every order, for several M (to rounding, relative to the
/// order's scale M^o).
#[test]
fn the_spline_span_polynomials_match_the_recurrence() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(31);
    for m in [2, 3, 5, 8, 16, 64] {
        for _ in 0..2000 {
            let tau: f64 = if rng.random_range(0..50) == 0 {
                rng.random_range(0..=m) as f64 / m as f64 // on a knot, or an end
            } else {
                rng.random_range(0.0..1.0)
            };
            let (first, fast) = spline::basis(m, tau, 4);
            let slow = spline::recurrence(m, first + spline::DEGREE, tau, 4);
            for o in 0..5 {
                let scale = (m as f64).powi(o as i32);
                for r in 0..=spline::DEGREE {
                    let d = (fast[o][r] - slow[o][r]).abs();
                    assert!(
                        d <= 1e-12 * scale,
                        "M {m} tau {tau} order {o} function {r}: {d:e}"
                    );
                }
            }
        }
    }
}

/// The B-splines stay well conditioned as their number grows (their Gram matrix's condition
/// number stays near 100 up to K = 16), where the monomial shape terms become nearly
/// dependent (2.9e12 at K = 16): what lets a rich spline family be searched at all.
#[test]
fn the_spline_basis_stays_well_conditioned_where_the_monomials_do_not() {
    let monomial = |k: usize| {
        gram_condition(k, &|tau, out| {
            let mut b = vec![(0.0, 0.0, 0.0); out.len()];
            shapes(tau, &mut b);
            for (o, b) in out.iter_mut().zip(&b) {
                *o = b.0;
            }
        })
    };
    let splines = |m: usize| {
        gram_condition(m - 1, &|tau, out| {
            out.fill(0.0);
            let (first, b) = spline::basis(m, tau, 0);
            for (r, j) in spline::kept(m, first) {
                out[j] = b[0][r];
            }
        })
    };
    let (m8, m16) = (monomial(8), monomial(16));
    let (s8, s16) = (splines(9), splines(17));
    assert!(m8 > 1e6 && m16 > 1e11, "monomials: {m8:e}, {m16:e}");
    assert!(s8 < 100.0 && s16 < 120.0, "splines: {s8}, {s16}");
}

/// The largest `keep` local maxima of |x| among `samples` + 1 evenly spaced values of one
/// joint's rate (order 1: velocity, 2: acceleration), largest first, as (τ, |x|).
fn dense_maxima(
    traj: &Trajectory,
    i: usize,
    order: usize,
    samples: usize,
    keep: usize,
) -> Vec<(f64, f64)> {
    let n = traj.dof();
    let (mut q, mut dq, mut ddq) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let x: Vec<f64> = (0..=samples)
        .map(|s| {
            traj.evaluate(
                traj.tf * s as f64 / samples as f64,
                &mut q,
                &mut dq,
                &mut ddq,
            );
            if order == 1 {
                dq[i].abs()
            } else {
                ddq[i].abs()
            }
        })
        .collect();
    let mut maxima: Vec<(f64, f64)> = (0..=samples)
        .filter(|&s| (s == 0 || x[s] > x[s - 1]) && (s == samples || x[s] >= x[s + 1]))
        .map(|s| (s as f64 / samples as f64, x[s]))
        .collect();
    maxima.sort_by(|a, b| b.1.total_cmp(&a.1));
    maxima.truncate(keep);
    maxima
}

#[test]
fn rate_maxima_match_dense_sampling_and_begin_with_the_peak() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(14);
    for (r, robot) in robots().iter().enumerate() {
        // The monomials (K = 2, 4) keep 2 maxima; splines of M segments keep M.
        for (k, segments) in [(2, None), (4, None), (7, Some(8)), (15, Some(16))] {
            let case = Case::random_scaled(robot, &mut rng, false, k, 2.0, 0.3);
            let traj = match segments {
                None => case.build(robot),
                Some(m) => {
                    Trajectory::spline(robot, &case.theta0, &case.p, &case.c, m, case.tf).unwrap()
                }
            };
            let keep = segments.unwrap_or(2);
            assert_eq!(traj.shape.rate_maxima(), keep);
            let (pv, pa) = traj.rate_peaks();
            let (mv, ma) = traj.rate_maxima();
            assert!(mv.iter().chain(&ma).all(|m| m.len() == keep));
            for i in 0..traj.dof() {
                // The first is the peak (to rounding: the searches refine other brackets).
                for (m, p) in [(mv[i][0], pv[i]), (ma[i][0], pa[i])] {
                    assert!(
                        (m.value - p.value).abs() <= 1e-12 * p.value,
                        "robot {r} K {k} joint {i}"
                    );
                    assert!((m.t - p.t).abs() <= 1e-9 * traj.tf && m.sign == p.sign);
                }
                for (order, found) in [(1, &mv[i]), (2, &ma[i])] {
                    let dense = dense_maxima(&traj, i, order, 200_000, keep);
                    for (h, p) in found.iter().enumerate() {
                        let what = format!("robot {r} K {k} joint {i} order {order} max {h}");
                        match dense.get(h) {
                            // A local maximum found where the samples have one, and as high.
                            Some(&(tau, v)) if v > 1e-6 * found[0].value => {
                                assert!(
                                    (p.value - v).abs() <= 1e-6 * found[0].value,
                                    "{what}: {} vs {v}",
                                    p.value
                                );
                                assert!(
                                    (p.t / traj.tf - tau).abs() < 1e-3,
                                    "{what}: at {} vs {tau}",
                                    p.t / traj.tf
                                );
                                assert!(
                                    h == 0 || found[h - 1].value >= p.value,
                                    "{what}: not sorted"
                                );
                            }
                            // None left: the place holds 0 at t = 0.
                            _ => assert!(
                                p.value <= 1e-6 * found[0].value,
                                "{what}: {} has no sampled maximum",
                                p.value
                            ),
                        }
                    }
                }
            }
        }
    }
}
