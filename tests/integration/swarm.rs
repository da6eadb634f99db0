//! Integration tests of the swarm optimizers: each states the property it checks, over many
//! seeds rather than one.
use fbswarm::functions::TestFunction;
use fbswarm::swarm::{
    constriction, lambda, Boundary, Bounds, Flow, Init, IqpsoOptions, Method, Objective, Options,
    Outcome, PsoOptions, SapsoOptions, Schedule, Swarm, Temperature, TerminationReason,
};

/// The options are checked with the box when they are built; the run takes only the result.
fn minimize<O: Objective + ?Sized>(
    f: &O,
    bounds: &Bounds,
    o: &Options,
) -> fbswarm::Result<Outcome> {
    fbswarm::swarm::minimize(f, &o.clone().build(bounds)?)
}

const METHODS: [&str; 4] = ["pso", "qpso", "iqpso", "sapso"];

fn paper_box(f: TestFunction, d: usize) -> Bounds {
    let (lo, hi) = f.range();
    Bounds::uniform(d, lo, hi).unwrap()
}

fn run(f: TestFunction, method: &str, seed: u64) -> Outcome {
    let options = Options::new(Method::from_name(method).unwrap(), seed);
    minimize(&f.with_dim(10), &paper_box(f, 10), &options).unwrap()
}

/// Everything but the wall time.
fn same_run(a: &Outcome, b: &Outcome) -> bool {
    a.x == b.x
        && a.fun.to_bits() == b.fun.to_bits()
        && a.nit == b.nit
        && a.nfev == b.nfev
        && a.best == b.best
        && a.mean == b.mean
        && a.positions == b.positions
}

#[test]
fn test_functions_are_zero_at_the_origin_and_match_hand_values() {
    for f in TestFunction::ALL {
        assert_eq!(f.eval(&[0.0; 10]), 0.0, "{}", f.name());
        assert!(f.eval(&[0.5; 10]) > 0.0, "{}", f.name());
    }
    let x = [1.0, -2.0];
    assert_eq!(TestFunction::Sphere.eval(&x), 5.0);
    // cos(2π·integer) = 1, so Rastrigin at integers is Σ x_i²
    assert!((TestFunction::Rastrigin.eval(&x) - 5.0).abs() < 1e-12);
    let g = 5.0 / 4000.0 - (1.0f64).cos() * (-2.0 / 2f64.sqrt()).cos() + 1.0;
    assert!((TestFunction::Griewank.eval(&x) - g).abs() < 1e-15);
    assert_eq!(TestFunction::Schwefel222.eval(&x), 3.0 + 2.0);
}

#[test]
fn every_method_improves_on_its_initial_best_on_every_function() {
    for f in TestFunction::ALL {
        for m in METHODS {
            for seed in 0..20 {
                let r = run(f, m, seed);
                assert_eq!(r.best.len(), 101);
                assert!(
                    r.fun < r.best[0],
                    "{m} on {} seed {seed}: {} !< initial {}",
                    f.name(),
                    r.fun,
                    r.best[0]
                );
                // best-so-far never gets worse, and the swarm's mean is never below it
                assert!(r.best.windows(2).all(|w| w[1] <= w[0]));
                assert_eq!(r.mean.len(), 101);
                assert!(r.mean.iter().zip(&r.best).all(|(m, b)| m >= b));
            }
        }
    }
}

/// Sphere, D = 10, 30 × 100, uniform init in [−100, 100]^10, 200 seeds (1000..1200).
/// Measured over seeds 0..1000 (`minimize` from Python, same code): QPSO median 6e-5, 95th
/// percentile 1.1e-3, 99th 4.8e-3, worst 0.03; IQPSO (w = 0.1, eq 33 as printed) median
/// 2.3e-3, 95th percentile 0.08, worst 1.4. The initial best of 30 uniform points is ~1e4 and
/// a random search with the same 3030 evaluations ends at 2.5e3…6e3. The bounds sit about ten
/// times above the measured quantiles (the sampling spread of a 200-seed quantile is far
/// smaller), so they hold for any seed range of this size, yet fail for an update that is
/// wrong enough to cost one or two decades (a wrong λ, sign or mbest).
#[test]
fn qpso_and_iqpso_reach_the_measured_bound_on_sphere() {
    let f = TestFunction::Sphere;
    for (m, median_bound, q95_bound) in [("qpso", 1e-3, 1e-2), ("iqpso", 2e-2, 0.5)] {
        let mut v: Vec<f64> = (1000..1200).map(|s| run(f, m, s).fun).collect();
        v.sort_by(f64::total_cmp);
        let median = v[v.len() / 2];
        let q95 = v[v.len() * 95 / 100];
        assert!(
            median <= median_bound,
            "{m}: median {median} > {median_bound}"
        );
        assert!(q95 <= q95_bound, "{m}: 95th percentile {q95} > {q95_bound}");
    }
}

#[test]
fn lambda_follows_eq33_worked_by_hand() {
    let (n, a, b) = (100.0, 1.0, 0.5);
    let close = |x: f64, y: f64| (x - y).abs() < 1e-12;
    // paper, w = 0.5: 1 − 0.5·t³/(0.5·N³) before wN, 0.5 + 0.5·(N−t)³/(0.5·N³) after
    assert!(close(lambda(Schedule::Paper, 0.0, n, 0.5, a, b), 1.0));
    assert!(close(lambda(Schedule::Paper, 20.0, n, 0.5, a, b), 0.992));
    assert!(close(lambda(Schedule::Paper, 50.0, n, 0.5, a, b), 0.875));
    assert!(close(lambda(Schedule::Paper, 60.0, n, 0.5, a, b), 0.564));
    assert!(close(lambda(Schedule::Paper, 100.0, n, 0.5, a, b), 0.5));
    // the jump at t = wN: just after 50 it is near 0.5 + 0.5·0.125/0.5 = 0.625
    assert!((lambda(Schedule::Paper, 50.0 + 1e-9, n, 0.5, a, b) - 0.625).abs() < 1e-9);
    // paper, w = 0.1 (the test-function setting): t = 10 → 1 − 0.5·1e3/1e5 = 0.995,
    // t = 11 → 0.5 + 0.5·89³/(0.9·1e6) = 0.5 + 704969/1.8e6
    assert!(close(lambda(Schedule::Paper, 10.0, n, 0.1, a, b), 0.995));
    assert!(close(
        lambda(Schedule::Paper, 11.0, n, 0.1, a, b),
        0.5 + 704969.0 / 1.8e6
    ));
    // continuous, w = 0.5: denominators 0.25·N³; both sides give 0.75 at t = 50
    assert!(close(
        lambda(Schedule::Continuous, 50.0, n, 0.5, a, b),
        0.75
    ));
    assert!((lambda(Schedule::Continuous, 50.0 + 1e-9, n, 0.5, a, b) - 0.75).abs() < 1e-9);
    assert!(close(
        lambda(Schedule::Continuous, 60.0, n, 0.5, a, b),
        0.628
    ));
    assert!(close(
        lambda(Schedule::Continuous, 100.0, n, 0.5, a, b),
        0.5
    ));
    // QPSO's linear λ
    assert!(close(lambda(Schedule::Linear, 40.0, n, 0.5, a, b), 0.8));
    // for any w, eq 33 as printed jumps at t = wN and the continuous schedule does not
    for w in [0.1, 0.3, 0.5, 0.7, 0.9] {
        for (schedule, jumps) in [(Schedule::Paper, true), (Schedule::Continuous, false)] {
            let gap = (lambda(schedule, w * n + 1e-9, n, w, a, b)
                - lambda(schedule, w * n, n, w, a, b))
            .abs();
            assert_eq!(gap > 1e-3, jumps, "w {w}, {schedule:?}: gap {gap}");
        }
    }
}

#[test]
fn sapso_temperature_starts_at_minus_fg_over_ln_02_and_halves() {
    let t = Temperature::new(8.0, 0.5);
    assert!((t.t0 - 8.0 / 5f64.ln()).abs() < 1e-12);
    assert!((t.at(3) - t.t0 / 8.0).abs() < 1e-12);
    assert!((constriction(2.05, 2.05) - 0.729_843_788).abs() < 1e-9);

    let f = TestFunction::Sphere.with_dim(5);
    let bounds = paper_box(TestFunction::Sphere, 5);
    let mut swarm = Swarm::new(
        Options::new(Method::Sapso(SapsoOptions::default()), 3)
            .build(&bounds)
            .unwrap(),
    );
    let mut fx = vec![0.0; 30];
    f.evaluate_batch(swarm.positions(), &mut fx);
    swarm.tell(&fx);
    let fg0 = swarm.state().fgbest();
    let t0 = fg0 / 5f64.ln();
    assert!((swarm.temperature().unwrap() - t0).abs() <= 1e-12 * t0);
    for k in 1..=5 {
        swarm.propose();
        f.evaluate_batch(swarm.positions(), &mut fx);
        swarm.tell(&fx);
        let want = t0 * 0.5f64.powi(k);
        assert!((swarm.temperature().unwrap() - want).abs() <= 1e-12 * t0);
    }
}

/// An objective that keeps rayon's default parallel batch evaluation.
struct Parallel(TestFunction, usize);
impl Objective for Parallel {
    fn dim(&self) -> usize {
        self.1
    }
    fn evaluate(&self, x: &[f64]) -> f64 {
        self.0.eval(x)
    }
}

#[test]
fn a_seed_fixes_the_run_on_any_number_of_threads() {
    let pool = |n| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
    };
    let (one, two) = (pool(1), pool(2));
    for f in TestFunction::ALL {
        let obj = Parallel(f, 10);
        let bounds = paper_box(f, 10);
        for m in METHODS {
            for seed in 0..5 {
                let mut o = Options::new(Method::from_name(m).unwrap(), seed);
                o.keep_positions = true;
                let a = one.install(|| minimize(&obj, &bounds, &o).unwrap());
                let b = two.install(|| minimize(&obj, &bounds, &o).unwrap());
                let c = two.install(|| minimize(&obj, &bounds, &o).unwrap());
                assert!(
                    same_run(&a, &b),
                    "{m} {} seed {seed}: 1 vs 2 threads",
                    f.name()
                );
                assert!(same_run(&b, &c), "{m} {} seed {seed}: rerun", f.name());
                let other = Options {
                    seed: seed + 100,
                    ..o.clone()
                };
                let d = one.install(|| minimize(&obj, &bounds, &other).unwrap());
                assert!(!same_run(&a, &d), "a different seed gives a different run");
            }
        }
    }
}

/// NaN wherever x[0] > 0: the swarm must ignore those points.
struct NanRight;
impl Objective for NanRight {
    fn dim(&self) -> usize {
        4
    }
    fn evaluate(&self, x: &[f64]) -> f64 {
        if x[0] > 0.0 {
            f64::NAN
        } else {
            x.iter().map(|v| (v + 1.0).powi(2)).sum()
        }
    }
}

#[test]
fn nan_fitness_never_becomes_pbest_or_gbest() {
    let bounds = Bounds::uniform(4, -5.0, 5.0).unwrap();
    for m in METHODS {
        for seed in 0..20 {
            let r = minimize(
                &NanRight,
                &bounds,
                &Options::new(Method::from_name(m).unwrap(), seed),
            )
            .unwrap();
            assert!(
                r.fun.is_finite() && r.x[0] <= 0.0,
                "{m} seed {seed}: {:?}",
                r.x
            );
            assert!(r.best.iter().all(|v| v.is_finite()));
            assert!(
                r.fun < 0.5,
                "{m} seed {seed}: still converges, got {}",
                r.fun
            );
            assert!(r.success());
        }
    }
    struct AllNan;
    impl Objective for AllNan {
        fn dim(&self) -> usize {
            2
        }
        fn evaluate(&self, _: &[f64]) -> f64 {
            f64::NAN
        }
    }
    let r = minimize(
        &AllNan,
        &Bounds::uniform(2, -1.0, 1.0).unwrap(),
        &Options::new(Method::from_name("iqpso").unwrap(), 0),
    )
    .unwrap();
    assert_eq!(r.fun, f64::INFINITY);
    assert!(!r.success());
}

#[test]
fn bad_options_name_the_field() {
    let bounds = Bounds::uniform(3, -1.0, 1.0).unwrap();
    let f = TestFunction::Sphere.with_dim(3);
    let base = Options::new(Method::from_name("iqpso").unwrap(), 0);
    let field = |o: Options| match minimize(&f, &bounds, &o) {
        Err(fbswarm::Error::Invalid { loc, .. }) => loc.to_string(),
        other => panic!("expected an error, got {other:?}"),
    };
    assert_eq!(
        field(Options {
            popsize: 1,
            ..base.clone()
        }),
        "popsize"
    );
    assert_eq!(
        field(Options {
            maxiter: 0,
            ..base.clone()
        }),
        "maxiter"
    );
    for w in [0.0, 1.0, -0.5, f64::NAN] {
        let m = Method::Iqpso(IqpsoOptions {
            w,
            ..Default::default()
        });
        assert_eq!(
            field(Options {
                method: m,
                ..base.clone()
            }),
            "options.w"
        );
    }
    let m = Method::Pso(PsoOptions {
        c1: -1.0,
        ..Default::default()
    });
    assert_eq!(
        field(Options {
            method: m,
            ..base.clone()
        }),
        "options.c1"
    );
    let m = Method::Pso(PsoOptions {
        vmax: Some(0.0),
        ..Default::default()
    });
    assert_eq!(
        field(Options {
            method: m,
            ..base.clone()
        }),
        "options.vmax"
    );
    let m = Method::Sapso(SapsoOptions {
        l: 1.5,
        ..Default::default()
    });
    assert_eq!(
        field(Options {
            method: m,
            ..base.clone()
        }),
        "options.l"
    );
    assert!(matches!(
        Method::from_name("cmaes"),
        Err(fbswarm::Error::Invalid { .. })
    ));
    let e = Bounds::new(vec![0.0, 1.0], vec![1.0, 1.0]).unwrap_err();
    assert_eq!(
        e.to_string(),
        "bounds[1]: lower bound 1 must be below upper bound 1"
    );
    assert!(Bounds::new(vec![0.0], vec![f64::INFINITY]).is_err());
    assert!(Bounds::new(vec![], vec![]).is_err());
    // the objective's dimension must match the box
    let g = TestFunction::Sphere.with_dim(4);
    assert!(minimize(&g, &bounds, &base).is_err());
}

#[test]
fn positions_stay_in_the_box_under_both_boundary_rules() {
    let f = TestFunction::Rastrigin;
    let bounds = Bounds::new(vec![-1.0, 0.0, 2.0], vec![1.0, 0.5, 3.0]).unwrap();
    for boundary in [Boundary::Clip, Boundary::Reflect] {
        for init in [Init::Uniform, Init::Paper] {
            for m in METHODS {
                let mut o = Options::new(Method::from_name(m).unwrap(), 7);
                o.boundary = boundary;
                o.init = init;
                o.keep_positions = true;
                let r = minimize(&f.with_dim(3), &bounds, &o).unwrap();
                let p = r.positions.unwrap();
                assert_eq!(p.len(), 101 * 30 * 3);
                for row in p.chunks(3) {
                    for ((v, lo), hi) in row.iter().zip(bounds.lo()).zip(bounds.hi()) {
                        assert!(v >= lo && v <= hi);
                    }
                }
            }
        }
    }
    assert_eq!(Boundary::Reflect.apply(1.25, 0.0, 1.0), 0.75);
    assert_eq!(Boundary::Reflect.apply(-0.25, 0.0, 1.0), 0.25);
    assert_eq!(Boundary::Reflect.apply(2.25, 0.0, 1.0), 0.25);
    assert_eq!(Boundary::Clip.apply(2.25, 0.0, 1.0), 1.0);
}

#[test]
fn counts_evaluations_and_stops_on_target_and_observer() {
    let f = TestFunction::Sphere;
    let bounds = paper_box(f, 10);
    let r = run(f, "qpso", 1);
    assert_eq!(
        (r.nit, r.nfev, r.reason),
        (100, 3030, TerminationReason::MaxIterations)
    );
    let mut o = Options::new(Method::from_name("qpso").unwrap(), 1);
    o.target = Some(1.0);
    let r = minimize(&f.with_dim(10), &bounds, &o).unwrap();
    assert_eq!(r.reason, TerminationReason::TargetReached);
    assert!(r.fun <= 1.0 && r.nit < 100 && r.nfev == 30 * (r.nit + 1));
    // the observer stops after iteration 7
    let swarm = Swarm::new(
        Options::new(Method::from_name("pso").unwrap(), 1)
            .build(&bounds)
            .unwrap(),
    );
    let obj = f.with_dim(10);
    let mut seen = Vec::new();
    let r = swarm
        .run(
            |x, v| {
                obj.evaluate_batch(x, v);
                Ok::<_, ()>(Flow::Continue)
            },
            |p| {
                seen.push(p.nit);
                Ok(if p.nit == 7 {
                    Flow::Stop(TerminationReason::Callback)
                } else {
                    Flow::Continue
                })
            },
        )
        .unwrap();
    assert_eq!(seen, (0..=7).collect::<Vec<_>>());
    assert_eq!(
        (r.nit, r.nfev, r.reason),
        (7, 240, TerminationReason::Callback)
    );
    assert_eq!(r.best.len(), 8);
}

#[test]
fn stepping_by_hand_gives_the_same_run_as_run() {
    use std::time::Duration;
    let f = TestFunction::Griewank;
    let bounds = paper_box(f, 6);
    let obj = f.with_dim(6);
    for m in METHODS {
        let options = Options::new(Method::from_name(m).unwrap(), 42);
        let auto = minimize(&obj, &bounds, &options).unwrap();
        let mut swarm = Swarm::new(options.build(&bounds).unwrap());
        let mut fx = vec![0.0; 30];
        let reason = loop {
            obj.evaluate_batch(swarm.positions(), &mut fx);
            swarm.tell(&fx);
            if let Some(r) = swarm.terminate(Duration::ZERO) {
                break r;
            }
            swarm.propose();
        };
        let by_hand = swarm.into_outcome(reason, Duration::ZERO);
        assert!(same_run(&auto, &by_hand), "{m}");
    }
}

#[test]
fn sizes_and_boxes_the_swarm_cannot_hold_are_errors_before_allocating() {
    let f = TestFunction::Sphere.with_dim(4);
    let bounds = Bounds::uniform(4, -1.0, 1.0).unwrap();
    let base = Options::new(Method::from_name("pso").unwrap(), 0);
    for (o, want) in [
        (
            Options {
                popsize: 1 << 62,
                ..base.clone()
            },
            "popsize",
        ),
        (
            Options {
                maxiter: usize::MAX,
                ..base.clone()
            },
            "maxiter",
        ),
        (
            Options {
                popsize: 1000,
                maxiter: 1_000_000,
                keep_positions: true,
                ..base.clone()
            },
            "keep_positions",
        ),
    ] {
        match minimize(&f, &bounds, &o) {
            Err(fbswarm::Error::Invalid { loc, .. }) => assert_eq!(loc.to_string(), want),
            other => panic!("expected an error at {want}, got {other:?}"),
        }
    }
    // A box whose width overflows would put every particle on a bound.
    match Bounds::new(vec![-1e308], vec![1e308]) {
        Err(fbswarm::Error::Invalid { loc, .. }) => assert_eq!(loc.to_string(), "bounds[0]"),
        other => panic!("expected an error, got {other:?}"),
    }
}
