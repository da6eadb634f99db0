//! Warm starts of the disturbance–duration front: the plan at one duration is a start at its
//! neighbours'.
//!
//! With zero momentum the base motion is a property of the path θ(τ) alone (DESIGN.md §5):
//! a plan's path carried to a longer t_f ([`Problem::carry`]) turns the base exactly as
//! before, and its rates fall by the ratio of the durations, so it keeps every limit it kept.
//! The best plan at a longer t_f is therefore never worse than the best at a shorter one. A
//! fresh search at each t_f does not see that: it may end in a worse basin. So each point is
//! also solved from its neighbours' paths, in both directions (a longer t_f's path is a start
//! at a shorter one even where it breaks a rate limit there: the local solve restores them),
//! and keeps the better plan; then every plan that is better than its longer neighbour's is
//! carried to it as it is, which makes the front non-increasing in t_f by construction.
use rayon::prelude::*;

use crate::disturbance::ROTATION_TOLERANCE;
use crate::error::{Error, Result};
use crate::local::LocalResult;
use crate::nlp;
use crate::problem::Problem;

/// The least relative fall of the objective measure for which a solve from a neighbour's path
/// replaces a feasible plan: below it the two are the same plan, and the passes stop.
pub const WARM_GAIN: f64 = 1e-6;

/// A point's new plan after a pass: the neighbour whose path it came from (an index into the
/// front's problems) and the result, judged by the point's own problem. `refined` is false
/// when the neighbour's path was carried as it is.
#[derive(Clone, Debug)]
pub struct Warm {
    pub from: usize,
    pub refined: bool,
    pub result: LocalResult,
}

/// Whether `new` replaces `old`: a feasible plan replaces an infeasible one, and a feasible
/// one whose measure is lower by more than `gain` (relative) and by more than the rotation
/// limits' tolerance [`ROTATION_TOLERANCE`] (absolute: the final rotations of `final` plans
/// differ by less, which is rounding, not a better plan).
fn better(new: &LocalResult, old: &LocalResult, gain: f64) -> bool {
    new.feasibility.feasible()
        && (!old.feasibility.feasible()
            || new.value < old.value - (gain * old.value.abs()).max(ROTATION_TOLERANCE))
}

/// One pass of warm starts over a front: `problems` are one scenario at durations in
/// non-decreasing order, `xs` their plans, `changed` which plans are new since the last pass
/// (all on the first). With `solve`, every point is solved ([`Problem::refine`], with the
/// rate limits) from the path of each neighbour whose plan changed and is better at its own
/// duration ([`better`]), carried to the point's duration; then, from the shortest duration
/// up, a plan better than the next point's is carried there as it is, so the measure of the
/// feasible plans never rises with t_f by more than [`ROTATION_TOLERANCE`].
/// Returns, per point, its new plan if it has one (see [`better`]). The solves run in
/// parallel and the result does not depend on the number of threads.
pub fn warm_pass(
    problems: &[Problem],
    xs: &[Vec<f64>],
    changed: &[bool],
    solve: bool,
    options: &nlp::Options,
) -> Result<Vec<Option<Warm>>> {
    let n = problems.len();
    if xs.len() != n || changed.len() != n {
        return Err(Error::invalid(
            "xs",
            format!(
                "needs one plan and one flag per problem ({n}), got {} and {}",
                xs.len(),
                changed.len()
            ),
        ));
    }
    if let Some(j) = (1..n).find(|&j| problems[j].tf < problems[j - 1].tf) {
        return Err(Error::invalid(
            format!("problems[{j}]"),
            "the durations must not decrease",
        ));
    }
    let judged: Vec<LocalResult> = (0..n)
        .into_par_iter()
        .map(|j| problems[j].local_result(xs[j].clone(), xs[j].clone(), nlp::Status::Converged))
        .collect::<Result<_>>()?;
    // (point, neighbour) pairs worth a solve.
    let pairs: Vec<(usize, usize)> = (0..n)
        .flat_map(|j| [j.checked_sub(1), (j + 1 < n).then_some(j + 1)].map(move |i| (j, i)))
        .filter_map(|(j, i)| i.map(|i| (j, i)))
        .filter(|&(j, i)| solve && changed[i] && better(&judged[i], &judged[j], 0.0))
        .collect();
    let solved: Vec<LocalResult> = pairs
        .par_iter()
        .map(|&(j, i)| {
            let start = problems[j].carry(&xs[i], problems[i].tf)?;
            problems[j].refine(&start, options, true)
        })
        .collect::<Result<_>>()?;
    let mut best: Vec<Option<Warm>> = vec![None; n];
    for (&(j, i), r) in pairs.iter().zip(solved) {
        let now = best[j].as_ref().map_or(&judged[j], |w| &w.result);
        if better(&r, now, WARM_GAIN) {
            best[j] = Some(Warm {
                from: i,
                refined: true,
                result: r,
            });
        }
    }
    // The carry: exact, so from the shortest duration up the front cannot rise.
    for j in 1..n {
        let (before, now) = (
            best[j - 1].as_ref().map_or(&judged[j - 1], |w| &w.result),
            best[j].as_ref().map_or(&judged[j], |w| &w.result),
        );
        if !better(before, now, 0.0) {
            continue;
        }
        let x = problems[j].carry(&before.x, problems[j - 1].tf)?;
        let r = problems[j].local_result(x.clone(), x, nlp::Status::Converged)?;
        if better(&r, now, 0.0) {
            // The path's origin: the plan it was carried from, or where that came from.
            let from = best[j - 1].as_ref().map_or(j - 1, |w| w.from.min(j - 1));
            best[j] = Some(Warm {
                from,
                refined: false,
                result: r,
            });
        }
    }
    Ok(best)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::disturbance::{Disturbance, Objective};
    use crate::problem::{CartesianFamily, Kind, Weights};
    use crate::robot::Robot;
    use std::sync::Arc;

    const THETA0: [f64; 7] = [0.0, 0.5, 0.0, 1.0, 0.0, 0.5, 0.0];
    const THETAF: [f64; 7] = [0.8, 0.9, -0.5, 1.4, 0.6, 0.9, 0.4];

    fn joint(tf: f64, objective: Objective) -> Problem {
        let robot = Arc::new(Robot::default_robot());
        let d = Disturbance {
            objective,
            ..Disturbance::default()
        };
        Problem::new(
            robot,
            Kind::Joint,
            THETA0.to_vec(),
            Some(THETAF.to_vec()),
            None,
            2,
            CartesianFamily::Joint,
            tf,
            Weights::defaults(Kind::Joint, objective),
            None,
            None,
            d,
        )
        .unwrap()
    }

    #[test]
    fn a_path_carried_to_a_longer_duration_turns_the_base_alike_and_keeps_its_rates() {
        let (short, long) = (joint(20.0, Objective::Peak), joint(40.0, Objective::Peak));
        let x: Vec<f64> = (0..short.dim()).map(|j| 0.3 * (j as f64).sin()).collect();
        let y = long.carry(&x, short.tf).unwrap();
        let (a, b) = (short.terms(&x).unwrap(), long.terms(&y).unwrap());
        assert!((a.peak_rotation - b.peak_rotation).abs() < 1e-12);
        assert!((a.attitude_error - b.attitude_error).abs() < 1e-12);
        let (fa, fb) = (
            short.feasibility(&x).unwrap(),
            long.feasibility(&y).unwrap(),
        );
        assert!((fb.tf_min - fa.tf_min).abs() < 1e-9 * fa.tf_min);
    }

    #[test]
    fn the_carried_paper_sweep_is_the_same_path() {
        let robot = Arc::new(Robot::default_robot());
        let make = |tf: f64| {
            Problem::new(
                robot.clone(),
                Kind::Paper,
                THETA0.to_vec(),
                None,
                None,
                0,
                CartesianFamily::Joint,
                tf,
                Weights::defaults(Kind::Paper, Objective::Final),
                None,
                None,
                Disturbance::default(),
            )
            .unwrap()
        };
        let (short, long) = (make(20.0), make(35.0));
        let x: Vec<f64> = short
            .lower
            .iter()
            .zip(&short.upper)
            .map(|(l, h)| 0.3 * l + 0.7 * h)
            .collect();
        let y = long.carry(&x, short.tf).unwrap();
        let (a, b) = (short.terms(&x).unwrap(), long.terms(&y).unwrap());
        assert!((a.attitude_error - b.attitude_error).abs() < 1e-12);
        assert!((a.peak_rotation - b.peak_rotation).abs() < 1e-12);
    }

    #[test]
    fn no_point_of_a_warm_started_front_is_worse_than_a_shorter_one() {
        let problems: Vec<Problem> = [20.0, 30.0, 40.0]
            .map(|tf| joint(tf, Objective::Final))
            .to_vec();
        // The final objective's plan at the shortest duration; poor starts at the longer ones.
        let opts = nlp::Options::default();
        let first = problems[0]
            .refine(&problems[0].straight(), &opts, true)
            .unwrap();
        assert!(first.feasibility.feasible());
        let mut xs = vec![first.x.clone()];
        for p in &problems[1..] {
            xs.push(p.upper.iter().map(|h| 0.9 * h).collect());
        }
        let out = warm_pass(&problems, &xs, &[true; 3], true, &opts).unwrap();
        let mut last = first.value;
        for (j, w) in out.iter().enumerate().skip(1) {
            let r = w.as_ref().map(|w| w.result.clone()).unwrap_or_else(|| {
                problems[j]
                    .local_result(xs[j].clone(), xs[j].clone(), nlp::Status::Converged)
                    .unwrap()
            });
            assert!(r.feasibility.feasible(), "point {j}");
            assert!(
                r.value <= last + ROTATION_TOLERANCE,
                "point {j}: {} > {last}",
                r.value
            );
            last = r.value;
        }
    }
}
