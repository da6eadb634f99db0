//! The first stage of a path objective's fallback: when no plan found holds the final rotation,
//! the least final rotation the task allows, searched over several basins.
//!
//! The fallback is lexicographic (`fbswarm.planning`): first the least final rotation ρ* over
//! the paths that do the task within the rates, then the least path measure with the final
//! rotation held within ρ*. A solve of the `final` objective from the plans the search already
//! found ends in the basins that search saw, which need not hold the least: the final rotation
//! is multimodal in the final configuration (a pose-only target has a one-parameter family of
//! them, the arm's self-motion) and in the shaping. So the stage is a search of its own, a race
//! of `final` solves ([`Problem::refine_race`]) from:
//! - the given starts (the plans that do the task, and the swarm's points and the ends of
//!   the local solves of the search that ran before);
//! - the straight paths to every distinct final configuration of a cartesian target (inverse
//!   kinematics and its self-motion, [`Problem::final_starts`]);
//! - the straight path and [`LEAST_DRAWS`] uniform draws in the box from the plan's seed.
use crate::disturbance::Objective;
use crate::error::Result;
use crate::local::{best_index, LocalResult};
use crate::nlp;
use crate::problem::{Problem, Task};

/// Uniform draws in the box among the starts of the least-final-rotation search.
pub const LEAST_DRAWS: usize = 16;
/// Short solves of the race, and the points they reach that are solved to the end. Measured on
/// a pose-only target at K = 2 (80 starts; docs/guide/objectives.md): 15-iteration scouts
/// rank the basins too early (14.10° with 6 or 12 finalists), 30 find the least of full
/// solves from every start (14.077°) in 40% of their time.
pub const LEAST_SCOUT_ITER: usize = 30;
pub const LEAST_FINALISTS: usize = 6;

impl Problem {
    /// The starts of [`Self::least_final`]: `given`, the straight paths to every final
    /// configuration of a cartesian target, the straight path and [`LEAST_DRAWS`] uniform
    /// draws from `seed`, each once.
    pub fn least_final_starts(&self, given: &[Vec<f64>], seed: u64) -> Vec<Vec<f64>> {
        let mut starts: Vec<Vec<f64>> = Vec::new();
        let mut add = |x: Vec<f64>| {
            if !starts.contains(&x) {
                starts.push(x);
            }
        };
        given.iter().cloned().for_each(&mut add);
        let finals = match &self.task {
            Task::Cartesian { finals, .. } => finals.len(),
            _ => 0,
        };
        self.final_starts(finals).into_iter().for_each(&mut add);
        // The straight path and the uniform draws (the finals among them are in already).
        let count = 1 + crate::problem::FINAL_STARTS + LEAST_DRAWS;
        self.multistart_starts(count, seed)
            .into_iter()
            .for_each(&mut add);
        starts
    }

    /// The least final rotation found (the result of the `final` objective with this
    /// problem's limits and box) by a race from [`Self::least_final_starts`]; every result
    /// of the race, and the index of the best (feasible first, then the least ‖δq_b‖).
    pub fn least_final(
        &self,
        given: &[Vec<f64>],
        seed: u64,
        options: &nlp::Options,
    ) -> Result<(Vec<LocalResult>, usize)> {
        let fin = self.with_objective(Objective::Final);
        let starts = fin.least_final_starts(given, seed);
        let results = fin.refine_race(&starts, LEAST_SCOUT_ITER, LEAST_FINALISTS, options, true)?;
        let best = best_index(&results).unwrap_or(0);
        Ok((results, best))
    }
}
