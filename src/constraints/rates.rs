//! The joint-rate limits: |θ̇_i| ≤ θ̇max_i and |θ̈_i| ≤ θ̈max_i over the motion, for every finite
//! limit.
//!
//! - NLP: 1 − |θ̇_i(t_h)| / θ̇max_i ≥ 0 and likewise for θ̈, at each of the largest local
//!   maxima t_h (as many per joint as [`Shape::rate_maxima`]) of the closed-form trajectory's
//!   rate ([`Trajectory::rate_maxima`], exact; the first is the peak), whose derivatives follow by
//!   the envelope theorem; left out of NLPs that plan the path at any speed. One row per hump
//!   keeps the rows smooth where a plan meets a limit at several humps of one joint (the
//!   default task's plans do), where the peak alone has a kink.
//! - Swarm: L_θ̇ = Σ_i max(0, max_t |θ̇_i| − θ̇max_i) and likewise L_θ̈ (eq 25's L terms),
//!   the maxima taken at the times the rollout evaluates the momentum map, weighed by
//!   `weights.velocity` and `weights.acceleration`.
//! - Report: the largest relative excess of each kind, and the shortest duration at which the
//!   same path keeps every limit.
use super::{Block, CheckPoint, NlpPoint, Rows, SwarmPoint};
use crate::error::Result;
use crate::local::Feasibility;
use crate::problem::Problem;
use crate::robot::Robot;
use crate::rollout::Summary;
use crate::trajectory::Peak;
#[cfg(doc)]
use crate::trajectory::{Shape, Trajectory};

pub struct Rates;

/// L_θ̇ and L_θ̈ of eq 25 at a rollout's sampled peaks.
pub fn penalties(robot: &Robot, summary: &Summary) -> (f64, f64) {
    let penalty = |peaks: &[f64], limits: Vec<f64>| -> f64 {
        peaks
            .iter()
            .zip(limits)
            .map(|(p, l)| (p - l).max(0.0))
            .sum()
    };
    (
        penalty(&summary.peak_velocity, robot.max_velocity()),
        penalty(&summary.peak_acceleration, robot.max_acceleration()),
    )
}

impl Block for Rates {
    fn applies(&self, _: &Problem) -> bool {
        true
    }

    fn rows(&self, at: &NlpPoint, _: &mut Rows, ineq: &mut Rows) -> Result<()> {
        if !at.rates {
            return Ok(());
        }
        let robot = &at.problem.robot;
        let (vmax, amax) = (robot.max_velocity(), robot.max_acceleration());
        // One row per local maximum of each joint's rate: a limit met at several humps is
        // a kink of the peak alone, which the solver's linearisation cannot follow.
        for ((values, jac), limits) in [
            (&at.out.velocity_maxima, &vmax),
            (&at.out.acceleration_maxima, &amax),
        ] {
            let per = values.len() / limits.len().max(1);
            for (row, val) in values.iter().enumerate() {
                let l = limits[row / per];
                if l.is_finite() {
                    ineq.push([1.0 - val / l], at.wide(&(jac.rows(row, 1) / -l)));
                }
            }
        }
        Ok(())
    }

    fn penalty(&self, at: &SwarmPoint, fitness: &mut f64) {
        let w = &at.problem.weights;
        *fitness += w.velocity * at.terms.velocity_penalty;
        *fitness += w.acceleration * at.terms.acceleration_penalty;
    }

    fn report(&self, at: &CheckPoint, f: &mut Feasibility) -> Result<()> {
        let (vpeaks, apeaks) = at.traj.rate_peaks();
        let robot = &at.problem.robot;
        let (vmax, amax) = (robot.max_velocity(), robot.max_acceleration());
        let excess = |peaks: &[Peak], limits: &[f64]| {
            peaks
                .iter()
                .zip(limits)
                .map(|(p, l)| (p.value / l - 1.0).max(0.0))
                .fold(0.0, f64::max)
        };
        f.velocity = excess(&vpeaks, &vmax);
        f.acceleration = excess(&apeaks, &amax);
        f.tf_min = at.traj.tf_min(&vmax, &amax);
        Ok(())
    }
}
