//! The spline family (quintic B-splines on M uniform segments under the sine map): rest to
//! rest, inside the joint limits whatever the coefficients, C⁴ across the knots, nested under
//! knot insertion, exact rate peaks and exact sensitivities of local support.
use fbswarm::robot::Robot;
use fbswarm::rollout::{final_state, Integrator};
use fbswarm::trajectory::spline::{self, MAX_SEGMENTS, MIN_SEGMENTS};
use fbswarm::trajectory::{Shape, Trajectory};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// θ0 and θf inside the limits, t_f in 10..40 s and M − 1 coefficients per joint within
/// ±`shape`.
fn random(
    robot: &Robot,
    rng: &mut Xoshiro256PlusPlus,
    segments: usize,
    shape: f64,
) -> (Vec<f64>, Vec<f64>, Vec<f64>, f64) {
    let n = robot.dof();
    let (lo, hi) = (robot.lower_limits(), robot.upper_limits());
    let mut inside = |i: usize| lo[i] + (hi[i] - lo[i]) * rng.random_range(0.05..0.95);
    let th0: Vec<f64> = (0..n).map(&mut inside).collect();
    let thf: Vec<f64> = (0..n).map(&mut inside).collect();
    let c = (0..n * (segments - 1))
        .map(|_| rng.random_range(-shape..shape))
        .collect();
    (th0, thf, c, rng.random_range(10.0..40.0))
}

fn build(robot: &Robot, case: &(Vec<f64>, Vec<f64>, Vec<f64>, f64), m: usize) -> Trajectory {
    Trajectory::spline(robot, &case.0, &case.1, &case.2, m, case.3).unwrap()
}

#[test]
fn every_member_starts_and_ends_at_rest_where_it_should() {
    let robot = Robot::default_robot();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
    let n = robot.dof();
    for m in [2, 3, 5, 8, 16] {
        let case = random(&robot, &mut rng, m, 2.0);
        let traj = build(&robot, &case, m);
        assert_eq!(traj.shape, Shape::Spline { segments: m });
        let (mut q, mut dq, mut ddq) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let (mut d1, mut d2, mut d3) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for (tau, angles) in [(0.0, &case.0), (1.0, &case.1)] {
            traj.evaluate(tau * case.3, &mut q, &mut dq, &mut ddq);
            traj.path_derivatives(tau, &mut d1, &mut d2, &mut d3);
            for i in 0..n {
                assert!((q[i] - angles[i]).abs() <= 1e-12, "M {m}, τ {tau}: θ");
                // u' and u'' vanish exactly at the ends (blend and every B-spline kept).
                assert_eq!((dq[i], ddq[i]), (0.0, 0.0), "M {m}, τ {tau}: rates");
                assert_eq!((d1[i], d2[i]), (0.0, 0.0), "M {m}, τ {tau}: θ', θ''");
            }
        }
    }
}

#[test]
fn joint_limits_hold_for_any_coefficients() {
    let robot = Robot::default_robot();
    let (lo, hi) = (robot.lower_limits(), robot.upper_limits());
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
    let n = robot.dof();
    let (mut q, mut dq, mut ddq) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for m in [4, 12] {
        // Coefficients that sweep u through many turns.
        let case = random(&robot, &mut rng, m, 40.0);
        let traj = build(&robot, &case, m);
        let mut reached = vec![(f64::INFINITY, f64::NEG_INFINITY); n];
        for s in 0..=20_000 {
            traj.evaluate(case.3 * s as f64 / 20_000.0, &mut q, &mut dq, &mut ddq);
            for i in 0..n {
                assert!(q[i] >= lo[i] && q[i] <= hi[i], "M {m}, joint {i}: {}", q[i]);
                reached[i] = (reached[i].0.min(q[i]), reached[i].1.max(q[i]));
            }
        }
        // The test can fail: these paths do touch both limits.
        for i in 0..n {
            let half = (hi[i] - lo[i]) / 2.0;
            assert!(reached[i].0 < lo[i] + 1e-3 * half && reached[i].1 > hi[i] - 1e-3 * half);
        }
    }
}

#[test]
fn the_path_is_c4_across_the_knots() {
    let robot = Robot::default_robot();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    let n = robot.dof();
    let m = 6;
    let case = random(&robot, &mut rng, m, 1.5);
    let traj = build(&robot, &case, m);
    let (mut q, mut d1, mut d2) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let (mut e1, mut e2, mut e3) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let at = |tau: f64, q: &mut [f64], d1: &mut [f64], d2: &mut [f64], d3: &mut [f64]| {
        traj.path_point(tau, q, d1, d2);
        traj.path_derivatives(tau, d1, d2, d3);
    };
    let mut d3 = vec![0.0; n];
    for j in 1..m {
        let knot = j as f64 / m as f64;
        let h = 1e-9;
        at(knot - h, &mut q, &mut d1, &mut d2, &mut d3);
        let (q_l, d1_l, d2_l, d3_l) = (q.clone(), d1.clone(), d2.clone(), d3.clone());
        at(knot + h, &mut q, &mut e1, &mut e2, &mut e3);
        for i in 0..n {
            // θ to θ⃛ change by O(h) across the knot: no jump.
            for (l, r, what) in [
                (q_l[i], q[i], "θ"),
                (d1_l[i], e1[i], "θ'"),
                (d2_l[i], e2[i], "θ''"),
                (d3_l[i], e3[i], "θ'''"),
            ] {
                assert!(
                    (l - r).abs() <= 1e-5 * (1.0 + l.abs()),
                    "knot {j}, joint {i}, {what}: {l} vs {r}"
                );
            }
        }
    }
}

#[test]
fn knot_insertion_refines_a_plan_exactly_to_rounding() {
    let robot = Robot::default_robot();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(4);
    let n = robot.dof();
    for (coarse, fine) in [(2, 4), (3, 6), (4, 8), (4, 16), (5, 15), (8, 16)] {
        let case = random(&robot, &mut rng, coarse, 2.0);
        let a = build(&robot, &case, coarse);
        let b = a.refined(fine).unwrap();
        assert_eq!(b.k, fine - 1);
        assert_eq!(b.shape, Shape::Spline { segments: fine });
        // The per-joint refinement is what `refined` uses.
        let row = spline::refine(&case.2[..coarse - 1], coarse, fine).unwrap();
        assert_eq!(row, b.coeffs[..fine - 1]);
        let (mut q, mut dq, mut ddq) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let (mut r, mut dr, mut ddr) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        // θ, θ' and θ'' (τ-derivatives) agree to rounding: relative 1e-12 above 1.
        let mut worst = 0.0f64;
        let rel = |x: f64, y: f64| (x - y).abs() / (1.0 + x.abs());
        for s in 0..=3000 {
            let t = case.3 * s as f64 / 3000.0;
            a.evaluate(t, &mut q, &mut dq, &mut ddq);
            b.evaluate(t, &mut r, &mut dr, &mut ddr);
            for i in 0..n {
                worst = worst
                    .max(rel(q[i], r[i]))
                    .max(rel(dq[i] * case.3, dr[i] * case.3))
                    .max(rel(ddq[i] * case.3 * case.3, ddr[i] * case.3 * case.3));
            }
        }
        assert!(worst <= 1e-12, "{coarse} -> {fine}: differs by {worst:e}");
        // The same base motion: the final attitudes of the two rollouts agree to rounding.
        let (fa, fb) = (
            final_state(&robot, &a, 64, Integrator::Magnus6).unwrap(),
            final_state(&robot, &b, 64, Integrator::Magnus6).unwrap(),
        );
        let dq = (fa.quat.coords - fb.quat.coords).norm();
        assert!(
            dq <= 1e-13,
            "{coarse} -> {fine}: final attitudes differ by {dq:e}"
        );
        // A fine member that is not a coarse one is told apart (the test can fail).
        let mut other = b.coeffs.clone();
        other[1] += 1e-6;
        let c = Trajectory::spline(&robot, &case.0, &case.1, &other, fine, case.3).unwrap();
        let fc = final_state(&robot, &c, 64, Integrator::Magnus6).unwrap();
        assert!((fa.quat.coords - fc.quat.coords).norm() > 1e-11);
    }
    assert!(spline::refine(&[0.1, 0.2], 3, 8).is_err());
}

/// Peaks against `samples` + 1 evenly spaced evaluations: each is attained where it says (the
/// rate there is the value, with its sign), no sample is above, and the largest sample is
/// within 1e-7 (a sample δ from a peak falls short of it by ½|x''|δ², and the sharp peaks
/// of 32 segments have |x''/x| ~ 1e4).
fn assert_peaks_match_dense(traj: &Trajectory, samples: usize, what: &str) {
    let (pv, pa) = traj.rate_peaks();
    let (dv, da) = traj.peak_rates(samples);
    let n = traj.dof();
    let (mut q, mut dq, mut ddq) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for i in 0..n {
        for (r, peak) in [pv[i], pa[i]].into_iter().enumerate() {
            traj.evaluate(peak.t, &mut q, &mut dq, &mut ddq);
            let x = [dq[i], ddq[i]][r];
            assert!((x.abs() - peak.value).abs() <= 1e-12 * peak.value, "{what}");
            assert!(x == 0.0 || x.signum() == peak.sign, "{what}: sign");
        }
        for (kind, peak, dense) in [("velocity", pv[i], dv[i]), ("acceleration", pa[i], da[i])] {
            assert!(
                dense <= peak.value * (1.0 + 1e-12),
                "{what}: joint {i} {kind}: a sample {dense} exceeds the peak {}",
                peak.value
            );
            assert!(
                peak.value - dense <= 1e-7 * peak.value,
                "{what}: joint {i} {kind}: peak {} vs dense {dense}",
                peak.value
            );
        }
    }
}

#[test]
fn rate_peaks_match_dense_sampling() {
    let robot = Robot::default_robot();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
    for m in [2, 3, 4, 7, 8, 16, 32] {
        for shape in [0.3, 2.0, 6.0] {
            let case = random(&robot, &mut rng, m, shape);
            let what = format!("M {m}, shape {shape}");
            assert_peaks_match_dense(&build(&robot, &case, m), 400_000, &what);
        }
    }
}

/// The fourth-order central difference from values at −2h, −h, h and 2h.
fn central(v: [f64; 4], h: f64) -> f64 {
    (8.0 * (v[2] - v[1]) - (v[3] - v[0])) / (12.0 * h)
}

const STEPS: [f64; 4] = [-2.0, -1.0, 1.0, 2.0];

/// Relative 1e-6 above the difference's own rounding floor (100 ε |f| / h) and 1e-12 of the
/// derivative's natural size.
fn assert_close(an: f64, fd: f64, f: f64, h: f64, size: f64, what: &str) {
    let floor = 100.0 * f64::EPSILON * f.abs() / h + 1e-12 * size;
    assert!(
        (an - fd).abs() <= 1e-6 * an.abs() + floor,
        "{what}: analytic {an:e}, central difference {fd:e}"
    );
}

#[test]
fn sensitivities_match_central_differences_and_follow_the_local_support() {
    let robot = Robot::default_robot();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(6);
    let n = robot.dof();
    let (lo, hi) = (robot.lower_limits(), robot.upper_limits());
    let mut peaks_checked = 0;
    for m in [2, 5, 12] {
        let case = random(&robot, &mut rng, m, 1.0);
        let traj = build(&robot, &case, m);
        let (k, tf) = (m - 1, case.3);
        let mut out = vec![(0.0, 0.0, 0.0); 1 + k];
        let (mut q, mut dq, mut ddq) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let (pv, pa) = traj.rate_peaks();
        let mut grad = vec![0.0; 1 + k];
        for i in 0..n {
            let a1 = (hi[i] - lo[i]) / 2.0;
            for j in 0..=k {
                let h = if j == 0 { 1e-4 } else { 1e-3 };
                let moved = STEPS.map(|s| {
                    let mut c = case.clone();
                    if j == 0 {
                        c.1[i] += s * h;
                    } else {
                        c.2[i * k + j - 1] += s * h;
                    }
                    build(&robot, &c, m)
                });
                for tau in [0.0, 0.013, 0.2, 0.37, 0.5, 0.81, 0.999, 1.0] {
                    let t = tau * tf;
                    let what = format!("M {m}, joint {i}, param {j}, τ {tau}");
                    traj.joint_sensitivity(i, t, &mut out);
                    // Outside the support the entries are zero, exactly.
                    let support = traj.shape_support(tau);
                    assert!(support.len() <= 6, "{what}: support {support:?}");
                    for (c, o) in out[1..].iter().enumerate() {
                        if !support.contains(&c) {
                            assert_eq!(*o, (0.0, 0.0, 0.0), "{what}: coefficient {c}");
                        }
                    }
                    traj.evaluate(t, &mut q, &mut dq, &mut ddq);
                    let f = [q[i], dq[i], ddq[i]];
                    let values = moved.each_ref().map(|mv| {
                        mv.evaluate(t, &mut q, &mut dq, &mut ddq);
                        [q[i], dq[i], ddq[i]]
                    });
                    let an = [out[j].0, out[j].1, out[j].2];
                    let scale = [a1, a1 / tf, a1 / (tf * tf)];
                    for r in 0..3 {
                        let fd = central(values.map(|v| v[r]), h);
                        assert_close(an[r], fd, f[r], h, scale[r], &format!("{what} [{r}]"));
                    }
                }
                // The peaks' gradients (envelope theorem) against differences of the peaks.
                let peaks = moved.each_ref().map(|mv| mv.rate_peaks());
                for (acc, peak) in [(false, pv[i]), (true, pa[i])] {
                    traj.peak_gradient(i, &peak, acc, &mut grad);
                    let vals = peaks.each_ref().map(|(v, a)| if acc { a[i] } else { v[i] });
                    if vals.iter().any(|p| (p.t - peak.t).abs() > 1e-2 * tf) {
                        continue; // the peak switched to another local maximum
                    }
                    let fd = central(vals.map(|p| p.value), h);
                    let what = format!("M {m}, joint {i}, param {j}, peak (acc {acc})");
                    assert_close(grad[j], fd, peak.value, h, peak.value, &what);
                    peaks_checked += 1;
                }
            }
        }
    }
    // Nearly all peaks stay the same local maximum under these steps.
    assert!(
        peaks_checked >= 7 * 2 * 19 * 9 / 10,
        "{peaks_checked} peaks checked"
    );
}

#[test]
fn bad_segments_and_coefficients_are_refused_by_name() {
    let robot = Robot::default_robot();
    let th = vec![0.1; 7];
    for m in [0, 1, MAX_SEGMENTS + 1] {
        let k = m.max(1) - 1;
        let err = Trajectory::spline(&robot, &th, &th, &vec![0.0; 7 * k], m, 10.0).unwrap_err();
        assert!(err.to_string().contains("segments"), "{err}");
    }
    for m in [MIN_SEGMENTS, MAX_SEGMENTS] {
        assert!(Trajectory::spline(&robot, &th, &th, &vec![0.0; 7 * (m - 1)], m, 10.0).is_ok());
    }
    let err = Trajectory::spline(&robot, &th, &th, &[0.0; 7 * 2], 4, 10.0).unwrap_err();
    assert!(err.to_string().contains("coeffs"), "{err}");
    let joint = Trajectory::joint(&robot, &th, &th, &[], 0, 10.0).unwrap();
    assert!(joint.refined(4).is_err());
}

/// A joint problem of the default task on the spline family of `segments`, or the error.
fn joint_problem(
    kind: fbswarm::problem::Kind,
    family: fbswarm::problem::CartesianFamily,
    k: usize,
    segments: usize,
) -> fbswarm::Result<fbswarm::problem::Problem> {
    use fbswarm::disturbance::{Disturbance, Objective};
    use fbswarm::problem::{Problem, Weights};
    let d = Disturbance {
        objective: Objective::Peak,
        ..Disturbance::default()
    };
    Problem::new_shaped(
        std::sync::Arc::new(Robot::default_robot()),
        kind,
        vec![0.0, 0.5, 0.0, 1.0, 0.0, 0.5, 0.0],
        Some(vec![0.8, 0.9, -0.5, 1.4, 0.6, 0.9, 0.4]),
        None,
        k,
        family,
        Shape::Spline { segments },
        30.0,
        Weights::defaults(kind, d.objective),
        Some(32),
        None,
        d,
    )
}

#[test]
fn a_spline_problem_refuses_bad_keys_by_name_and_lifts_plans_exactly() {
    use fbswarm::problem::{family_shape, CartesianFamily, Kind};
    let field = |e: fbswarm::Error| e.to_string();
    // Bad keys, each named.
    let e = joint_problem(Kind::Paper, CartesianFamily::Joint, 0, 4).unwrap_err();
    assert!(field(e).contains("family"));
    let e = joint_problem(Kind::Joint, CartesianFamily::Joint, 2, 4).unwrap_err();
    assert!(field(e).contains("shape_terms"));
    let e = joint_problem(Kind::Joint, CartesianFamily::Joint, 0, 1).unwrap_err();
    assert!(field(e).contains("segments"));
    assert!(field(family_shape("joint", Some(4)).unwrap_err()).contains("segments"));
    assert!(field(family_shape("splines", None).unwrap_err()).contains("family"));
    assert_eq!(
        family_shape("spline", None).unwrap().1,
        Shape::Spline {
            segments: spline::DEFAULT_SEGMENTS
        }
    );
    // A plan of 3 segments lifted to 6 and 12 has the same fitness, to rounding.
    let coarse = joint_problem(Kind::Joint, CartesianFamily::Joint, 2, 3).unwrap();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
    let x: Vec<f64> = (0..coarse.dim())
        .map(|j| {
            let (lo, hi) = (coarse.lower[j], coarse.upper[j]);
            lo + (hi - lo) * rng.random_range(0.3..0.7)
        })
        .collect();
    let f = coarse.terms(&x).unwrap().fitness;
    for m in [6, 12] {
        let fine = coarse.with_segments(m).unwrap();
        assert_eq!(fine.dim(), 7 * (m - 1));
        let lifted = fine.lift(&x, 2).unwrap();
        let g = fine.terms(&lifted).unwrap().fitness;
        assert!((f - g).abs() <= 1e-10 * f.abs(), "{m}: {f} vs {g}");
    }
    // 4 segments do not hold the knots of 3.
    let four = coarse.with_segments(4).unwrap();
    assert!(field(four.lift(&x, 2).unwrap_err()).contains('k'));
}

/// The rollout's final base attitude, base position and end-effector position as one vector
/// (the attitude as 2 v of the quaternion relative to `q_ref`, exact to third order).
fn final_outputs(robot: &Robot, traj: &Trajectory, q_ref: &nalgebra::Quaternion<f64>) -> Vec<f64> {
    use fbswarm::kinematics::Kinematics;
    use fbswarm::robot::Frame;
    let st = final_state(robot, traj, 24, Integrator::Magnus6).unwrap();
    let rel = q_ref.conjugate() * st.quat;
    let base = Frame {
        r: fbswarm::quat::rotation(&st.quat),
        p: st.pos,
    };
    let ee = Kinematics::compute(robot, &traj.final_angles(), &base).end_effector;
    let mut v: Vec<f64> = (rel.imag() * 2.0).as_slice().to_vec();
    v.extend_from_slice(st.pos.as_slice());
    v.extend_from_slice(ee.p.as_slice());
    v
}

/// The whole chain the local solver differentiates (trajectory sensitivities through the
/// Magnus rollout to the final base and end-effector state), on a spline path.
#[test]
fn rollout_jacobians_of_a_spline_path_match_central_differences() {
    use fbswarm::sensitivity::rollout_sensitivity;
    let robot = Robot::default_robot();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(8);
    let m = 5;
    let case = random(&robot, &mut rng, m, 0.5);
    let traj = build(&robot, &case, m);
    let s = rollout_sensitivity(&robot, &traj, 24).unwrap();
    assert_eq!(s.per_joint, m);
    let pj = s.per_joint;
    // Each output's natural size: the largest entry of its block of the Jacobian.
    let size = [&s.d_phi, &s.d_pos, &s.d_ee_pos].map(|j| j.amax());
    for i in 0..7 {
        for p in 0..pj {
            let h = 1e-6;
            let moved = |sign: f64| {
                let mut c = case.clone();
                if p == 0 {
                    c.1[i] += sign * h;
                } else {
                    c.2[i * (m - 1) + p - 1] += sign * h;
                }
                final_outputs(&robot, &build(&robot, &c, m), &s.quat)
            };
            let (fp, fm) = (moved(1.0), moved(-1.0));
            let col = i * pj + p;
            let exact: Vec<f64> = [&s.d_phi, &s.d_pos, &s.d_ee_pos]
                .iter()
                .flat_map(|j| j.column(col).iter().copied().collect::<Vec<_>>())
                .collect();
            let fd: Vec<f64> = fp
                .iter()
                .zip(&fm)
                .map(|(a, b)| (a - b) / (2.0 * h))
                .collect();
            for (r, (a, b)) in exact.iter().zip(&fd).enumerate() {
                assert!(
                    (a - b).abs() <= 1e-6 * size[r / 3],
                    "joint {i}, parameter {p}, output {r}: exact {a:e}, central {b:e}"
                );
            }
        }
    }
}

/// Largest |θ_a(t) − θ_b(t)| over `samples` uniform times of two trajectories of one joint set.
fn largest_gap(a: &Trajectory, b: &Trajectory, tf: f64, samples: usize) -> f64 {
    let n = a.dof();
    let (mut qa, mut qb, mut d) = (vec![0.0; n], vec![0.0; n], (vec![0.0; n], vec![0.0; n]));
    let mut gap = 0.0f64;
    for s in 0..=samples {
        let t = tf * s as f64 / samples as f64;
        a.evaluate(t, &mut qa, &mut d.0, &mut d.1);
        b.evaluate(t, &mut qb, &mut d.0, &mut d.1);
        for i in 0..n {
            gap = gap.max((qa[i] - qb[i]).abs());
        }
    }
    gap
}

#[test]
fn a_monomial_plan_fitted_by_splines_converges_at_sixth_order() {
    // The fit of the joint family's shaping (b_k of degree 5 + k) by quintic splines: its
    // error falls like M⁻⁶, so each doubling of the segments divides it by about 64.
    let robot = Robot::default_robot();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
    let n = robot.dof();
    let k = 4;
    let (th0, thf, _, tf) = random(&robot, &mut rng, 2, 1.0);
    let c: Vec<f64> = (0..n * k).map(|_| rng.random_range(-0.3..0.3)).collect();
    let mono = Trajectory::joint(&robot, &th0, &thf, &c, k, tf).unwrap();
    let mut gaps = Vec::new();
    for m in [4, 8, 16, 32] {
        let p = spline::from_monomials(k, m).unwrap();
        assert_eq!(p.shape(), (m - 1, k));
        let mut d = Vec::with_capacity(n * (m - 1));
        for i in 0..n {
            let ci = nalgebra::DVector::from_column_slice(&c[i * k..(i + 1) * k]);
            d.extend((&p * ci).iter());
        }
        let fit = Trajectory::spline(&robot, &th0, &thf, &d, m, tf).unwrap();
        gaps.push(largest_gap(&mono, &fit, tf, 4000));
    }
    for w in gaps.windows(2) {
        assert!(
            w[1] < w[0] / 32.0,
            "the fit error does not fall at sixth order: {gaps:?}"
        );
    }
    assert!(gaps[3] < 2e-7, "{gaps:?}");
    // No shaping fits to no shaping; too many terms are refused by name.
    let zero = spline::from_monomials(0, 8).unwrap();
    assert_eq!(zero.shape(), (7, 0));
    assert!(spline::from_monomials(65, 8)
        .unwrap_err()
        .to_string()
        .contains('k'));
    assert!(spline::from_monomials(4, 1)
        .unwrap_err()
        .to_string()
        .contains("segments"));
}

#[test]
fn a_fitted_plan_is_restored_to_feasibility_next_to_itself() {
    use fbswarm::disturbance::{Disturbance, Objective};
    use fbswarm::problem::{CartesianFamily, Kind, Problem, Weights};
    // The joint family's plan (K = 4) of the joint problem, fitted by 8 segments, misses
    // the final-rotation limit (1e-4°) by its fit error; restore moves it onto the
    // constraints without losing the plan: the peak stays within 0.1° of the coarse plan's.
    let d = Disturbance {
        objective: Objective::Peak,
        ..Disturbance::default()
    };
    let coarse = Problem::new_shaped(
        std::sync::Arc::new(Robot::default_robot()),
        Kind::Joint,
        vec![0.0, 0.5, 0.0, 1.0, 0.0, 0.5, 0.0],
        Some(vec![0.8, 0.9, -0.5, 1.4, 0.6, 0.9, 0.4]),
        None,
        4,
        CartesianFamily::Joint,
        Shape::Monomial,
        30.0,
        Weights::defaults(Kind::Joint, d.objective),
        Some(32),
        None,
        d,
    )
    .unwrap();
    let options = fbswarm::nlp::Options::default();
    let plan = coarse.refine(&coarse.straight(), &options, true).unwrap();
    assert!(plan.feasibility.feasible(), "{:?}", plan.feasibility);
    let fine = joint_problem(Kind::Joint, CartesianFamily::Joint, 7, 8).unwrap();
    let start = fine.lift_monomials(&plan.x, 4).unwrap();
    assert_eq!(start.len(), fine.dim());
    let near = fine.terms(&start).unwrap().peak_rotation;
    assert!((near - plan.peak_rotation).abs() < 0.1f64.to_radians());
    assert!(!fine.feasibility(&start).unwrap().feasible());
    let (restored, spent) = fine.restore(&start, &options).unwrap();
    assert!(spent > 0);
    let f = fine.feasibility(&restored).unwrap();
    assert!(f.feasible(), "{f:?}");
    let peak = fine.terms(&restored).unwrap().peak_rotation;
    assert!(
        (peak - plan.peak_rotation).abs() < 0.1f64.to_radians(),
        "{} vs {}",
        peak.to_degrees(),
        plan.peak_rotation.to_degrees()
    );
    // Refused by name: a wrong length, and a problem of the monomials.
    assert!(fine
        .lift_monomials(&plan.x[..5], 4)
        .unwrap_err()
        .to_string()
        .contains('x'));
    assert!(coarse
        .lift_monomials(&plan.x, 4)
        .unwrap_err()
        .to_string()
        .contains("family"));
}
