//! A joint motion: a geometric path run under a time law. What a rollout integrates along.
//!
//! The base's motion depends on the path θ(s) alone (DESIGN §5), so the path and the time law
//! are separate pieces: a [`crate::trajectory::Trajectory`] is its sine-polynomial path under
//! the uniform law s = t/t_f (its impl lives with it); a [`crate::retime::Retimed`] is the same
//! path under the minimum-time law of `retime`. Both give θ, θ̇, θ̈ at t and the duration through this one trait, so the rollout
//! (`rollout::integrate`, `record`, `steps_for`) is written once for both.

/// θ(t), θ̇(t), θ̈(t) over [0, duration], at rest outside, and the step grid a rollout uses.
pub trait Motion: Sync {
    /// Number of joints.
    fn dof(&self) -> usize;

    /// The duration (s): the motion starts at rest at 0 and ends at rest here.
    fn duration(&self) -> f64;

    /// θ(0), exactly as given (not through `evaluate`, whose sine may round it).
    fn start(&self) -> &[f64];

    /// θ, θ̇, θ̈ at time t into the given slices (length `dof`).
    fn evaluate(&self, t: f64, q: &mut [f64], dq: &mut [f64], ddq: &mut [f64]);

    /// The step count closest above `requested` for which [`Motion::step`] puts no step
    /// across a point where θ̈ jumps (so a rollout keeps its order). Doubling it keeps that.
    fn steps(&self, requested: usize) -> usize {
        requested
    }

    /// Step i of `steps` (a count from [`Motion::steps`]): its start time and length. The
    /// default is `steps` equal steps of duration/steps.
    #[inline]
    fn step(&self, i: usize, steps: usize) -> (f64, f64) {
        let h = self.duration() / steps as f64;
        (i as f64 * h, h)
    }
}
