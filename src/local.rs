//! A planning problem as a constrained nonlinear program, with exact derivatives, and its
//! local solve (the refining stage of hybrid planning).
//!
//! - Objective ([`crate::disturbance::Objective`]): `final`, ½‖δq_b‖², the base attitude
//!   error of eq 4 (the base rotation the motion leaves); `peak`, ½z² over an epigraph
//!   variable z appended to x, with z ≥ φ(t_k) at every rollout node; `integral`,
//!   ½ Σ_k w_k ‖Log Q(t_k)‖² (trapezoid weights: ½∫₀¹ φ² dτ), a least-squares sum of node
//!   rotation vectors. The base translation is not an objective: with zero momentum it
//!   follows from the end configurations through the fixed system CoM.
//! - Rotation limits: for `peak` and `integral`, the final rotation φ(t_f) ≤ ρ, as the
//!   equality vec Q(t_f) = 0 when ρ < [`FINAL_EQUALITY_BELOW`], else as
//!   1 − ‖vec Q(t_f)‖²/sin²(ρ/2) ≥ 0; with a max rotation m, 1 − φ(t_k)/m ≥ 0 at every node
//!   (for `peak`, the bound z ≤ m).
//! - Equalities (`cartesian`): the end-effector position error p_e(t_f) − p_d (m) and the
//!   vector part δq_e of its attitude error (eq 4 form).
//! - Inequalities: 1 − max_t |θ̇_i| / θ̇max_i ≥ 0 and 1 − max_t |θ̈_i| / θ̈max_i ≥ 0 for every
//!   finite limit, at the true peaks of the closed-form trajectory
//!   ([`Trajectory::rate_peaks`]), whose derivatives follow by the envelope theorem.
//! - Bounds: the problem's search box. Joint limits hold by construction.
//!
//! Penalty weights play no part here: they are the swarm stage's fitness only.
use nalgebra::{DMatrix, Matrix3, Quaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use rayon::prelude::*;

use crate::constraints::clearance::{self, CLEARANCE_TOLERANCE};
use crate::constraints::torque::TORQUE_TOLERANCE;
use crate::constraints::{self, CheckPoint, NlpPoint, Rows};
use crate::disturbance::{Objective as BaseObjective, ROTATION_TOLERANCE};
use crate::error::Result;
use crate::nlp::{self, Eval, Nlp};
use crate::problem::{CartesianFamily, Problem, Task};
use crate::quat;
use crate::sensitivity::{rollout_sensitivity_with, Sensitivity};
use crate::trajectory::{spline, Shape, Trajectory};

/// A plan is feasible when no rate peak exceeds its limit by more than this (relative).
pub const RATE_TOLERANCE: f64 = 1e-9;
/// … and, for `cartesian`, the end-effector reaches its target to these (m, rad).
pub const POSITION_TOLERANCE: f64 = 1e-6;
pub const ATTITUDE_TOLERANCE: f64 = 1e-6;

/// The shape terms of the continuation start of a path objective with more terms.
pub const CONTINUE_FROM: usize = 2;
/// Iterations at most of [`Problem::restore`]'s solve.
pub const RESTORE_ITER: usize = 50;
/// Iterations and evaluations at most of the projection that ends a path objective's
/// unconverged solve.
const NEAREST_BUDGET: (usize, usize) = (30, 60);

/// Most iterations of a path objective's local solve (its convergence is linear).
pub const PATH_MAX_ITER: usize = 200;

/// Most re-solves of a plan that dips below its clearance between the NLP's nodes.
pub const CLEARANCE_ROUNDS: usize = 4;
/// Most iterations of each such re-solve.
pub const CLEARANCE_REFINE_ITER: usize = 40;

/// How far a plan is from the constraints, per kind, and the duration its path needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Feasibility {
    /// Largest relative excess of a joint-rate peak over its limit, max_i (peak/limit − 1)⁺.
    pub velocity: f64,
    pub acceleration: f64,
    /// End-effector position (m) and attitude (rad) error at t_f (`cartesian`; else 0).
    pub ee_position: f64,
    pub ee_attitude: f64,
    /// The shortest duration at which the same path keeps every rate limit.
    pub tf_min: f64,
    /// Excess (rad) of the base rotation at t_f over the final rotation held (`peak`,
    /// `integral`; else 0), and of its largest node value over the max rotation (if any).
    pub final_rotation: f64,
    pub max_rotation: f64,
    /// With a clearance held: how far (m) the closest checked pair comes inside the margin
    /// (0 when it keeps it), and that pair's distance (m; +inf when none is held), time (s)
    /// and bodies.
    pub clearance: f64,
    pub clearance_distance: f64,
    pub clearance_time: f64,
    pub clearance_pair: Option<(usize, usize)>,
    /// With torque limits: the largest relative excess of a joint's peak torque over its
    /// limit (0 when all are kept), the worst ratio max_t |τ_i| / τmax_i, its joint and time
    /// (s); ratio 0 and no joint without limits.
    pub torque: f64,
    pub torque_ratio: f64,
    pub torque_joint: Option<usize>,
    pub torque_time: f64,
}

impl Default for Feasibility {
    fn default() -> Self {
        Feasibility {
            velocity: 0.0,
            acceleration: 0.0,
            ee_position: 0.0,
            ee_attitude: 0.0,
            tf_min: 0.0,
            final_rotation: 0.0,
            max_rotation: 0.0,
            clearance: 0.0,
            clearance_distance: f64::INFINITY,
            clearance_time: 0.0,
            clearance_pair: None,
            torque: 0.0,
            torque_ratio: 0.0,
            torque_joint: None,
            torque_time: 0.0,
        }
    }
}

impl Feasibility {
    pub fn feasible(&self) -> bool {
        self.velocity <= RATE_TOLERANCE
            && self.acceleration <= RATE_TOLERANCE
            && self.ee_position <= POSITION_TOLERANCE
            && self.ee_attitude <= ATTITUDE_TOLERANCE
            && self.final_rotation <= ROTATION_TOLERANCE
            && self.max_rotation <= ROTATION_TOLERANCE
            && self.clearance <= CLEARANCE_TOLERANCE
            && self.torque <= TORQUE_TOLERANCE
    }

    /// Whether everything but the rotation limits holds: the task is done within the rates.
    pub fn task_feasible(&self) -> bool {
        Feasibility {
            final_rotation: 0.0,
            max_rotation: 0.0,
            ..*self
        }
        .feasible()
    }

    /// One number to rank infeasible plans by: the largest violation in tolerance units.
    pub fn violation(&self) -> f64 {
        (self.velocity / RATE_TOLERANCE)
            .max(self.acceleration / RATE_TOLERANCE)
            .max(self.ee_position / POSITION_TOLERANCE)
            .max(self.ee_attitude / ATTITUDE_TOLERANCE)
            .max(self.final_rotation / ROTATION_TOLERANCE)
            .max(self.max_rotation / ROTATION_TOLERANCE)
            .max(self.clearance / CLEARANCE_TOLERANCE)
            .max(self.torque / TORQUE_TOLERANCE)
            .max(0.0)
    }
}

/// A plan's outputs, each with its Jacobian with respect to the decision vector (rows ×
/// dim): the base attitude error vector δq_b (eq 4), the base CoM position and the
/// end-effector position at t_f (inertial), the end-effector attitude error vector δq_e
/// against the target (`cartesian` only), and the peaks of |θ̇_i| and |θ̈_i| (n each).
#[derive(Clone, Debug)]
pub struct Outputs {
    pub attitude_error: (Vector3<f64>, DMatrix<f64>),
    pub base_position: (Vector3<f64>, DMatrix<f64>),
    pub ee_position: (Vector3<f64>, DMatrix<f64>),
    pub ee_attitude_error: Option<(Vector3<f64>, DMatrix<f64>)>,
    pub velocity_peaks: (Vec<f64>, DMatrix<f64>),
    pub acceleration_peaks: (Vec<f64>, DMatrix<f64>),
    /// The largest local maxima of |θ̇_i| and of |θ̈_i| per joint (n · R rows, joint by joint,
    /// largest first, R = [`Shape::rate_maxima`]; [`Trajectory::rate_maxima`]), whose first
    /// are the peaks: the rate limits' rows.
    pub velocity_maxima: (Vec<f64>, DMatrix<f64>),
    pub acceleration_maxima: (Vec<f64>, DMatrix<f64>),
    /// With nodes: the base attitude at every step's end k = 1..=steps and its right
    /// tangent (3 × dim); else empty.
    pub nodes: Vec<(Quaternion<f64>, DMatrix<f64>)>,
}

/// The outcome of one local solve.
#[derive(Clone, Debug)]
pub struct LocalResult {
    pub start: Vec<f64>,
    pub x: Vec<f64>,
    /// ‖δq_b‖ at x.
    pub attitude_error: f64,
    /// The objective's measure at x ([`Problem::measure`]).
    pub value: f64,
    /// The largest node rotation (rad) and ∫₀¹ φ² dτ (rad²) at x.
    pub peak_rotation: f64,
    pub rotation_integral: f64,
    pub feasibility: Feasibility,
    pub status: nlp::Status,
    pub iterations: usize,
    pub evaluations: usize,
}

impl Problem {
    /// Where the natural per-joint parameter m of joint i ([p_i, c_i1..c_iK], see
    /// [`Sensitivity`]) sits in x, if it is a decision variable.
    pub(crate) fn x_index(&self, i: usize, m: usize) -> Option<usize> {
        let n = self.robot.dof();
        match &self.task {
            Task::Paper => (m == 0).then_some(i),
            Task::Joint { k, .. } => (m > 0).then(|| i * k + m - 1),
            Task::Cartesian { k, .. } => Some(if m == 0 { i } else { n + i * k + m - 1 }),
        }
    }

    /// The columns of a 3 × P natural-layout Jacobian, times `left`, in x's layout.
    fn to_x(&self, left: &Matrix3<f64>, jac: &nalgebra::Matrix3xX<f64>, pj: usize) -> DMatrix<f64> {
        let mut out = DMatrix::zeros(3, self.dim());
        for i in 0..self.robot.dof() {
            for m in 0..pj {
                if let Some(j) = self.x_index(i, m) {
                    let col = left * jac.column(i * pj + m);
                    out.column_mut(j).copy_from(&col);
                }
            }
        }
        out
    }

    /// The end-effector attitude error δQ_e = Q_d⁻¹ ⊗ Q_e, with Q_e on Q_d's side.
    fn ee_quat_error(&self, sens: &Sensitivity) -> Option<Quaternion<f64>> {
        let Task::Cartesian { target, .. } = &self.task else {
            return None;
        };
        let q_target = quat::from_rotation(&target.r, &Quaternion::identity());
        let q_ee = quat::from_rotation(&sens.ee_rot, &q_target);
        Some(q_target.conjugate() * q_ee)
    }

    /// The peaks of |θ̇_i| and |θ̈_i| (per joint) and their gradients in x's layout (n × dim).
    fn peaks(&self, traj: &Trajectory) -> [[(Vec<f64>, DMatrix<f64>); 2]; 2] {
        let (vmax, amax) = traj.rate_maxima();
        let mut grad = vec![0.0; 1 + traj.k];
        [(false, vmax), (true, amax)].map(|(acc, maxima)| {
            let per = traj.shape.rate_maxima();
            let mut jac = DMatrix::zeros(maxima.len() * per, self.dim());
            for (i, m) in maxima.iter().enumerate() {
                for (h, p) in m.iter().enumerate() {
                    traj.peak_gradient(i, p, acc, &mut grad);
                    for (c, d) in grad.iter().enumerate() {
                        if let Some(j) = self.x_index(i, c) {
                            jac[(i * per + h, j)] = *d;
                        }
                    }
                }
            }
            let values: Vec<f64> = maxima.iter().flatten().map(|p| p.value).collect();
            // The peak of each joint: its first maximum.
            let first: Vec<usize> = (0..maxima.len()).map(|i| i * per).collect();
            let peaks = (
                first.iter().map(|&r| values[r]).collect(),
                jac.select_rows(first.iter()),
            );
            [peaks, (values, jac)]
        })
    }

    /// Every final output of the plan at x and the joint-rate peaks, with exact Jacobians in
    /// x's layout; without `peaks`, the peak fields are empty.
    pub fn outputs(&self, x: &[f64], peaks: bool) -> Result<Outputs> {
        self.outputs_with(x, peaks, false)
    }

    /// [`Self::outputs`], with `nodes` also the attitude at every rollout node.
    pub fn outputs_with(&self, x: &[f64], peaks: bool, nodes: bool) -> Result<Outputs> {
        let traj = self.trajectory(x)?;
        let sens = rollout_sensitivity_with(&self.robot, &traj, self.steps, nodes)?;
        let pj = sens.per_joint;
        let q = sens.quat;
        // d vec(Q ⊗ Exp(δφ)) = ½ (η E + [q]×) δφ.
        let half =
            |q: &Quaternion<f64>| (Matrix3::identity() * q.w + q.imag().cross_matrix()) * 0.5;
        let identity = Matrix3::identity();
        let ee_attitude_error = self
            .ee_quat_error(&sens)
            .map(|dq| (dq.imag(), self.to_x(&half(&dq), &sens.d_ee_rot, pj)));
        let none = || (Vec::new(), DMatrix::zeros(0, self.dim()));
        let [[velocity_peaks, velocity_maxima], [acceleration_peaks, acceleration_maxima]] =
            if peaks {
                self.peaks(&traj)
            } else {
                [[none(), none()], [none(), none()]]
            };
        Ok(Outputs {
            attitude_error: (q.imag(), self.to_x(&half(&q), &sens.d_phi, pj)),
            base_position: (sens.pos, self.to_x(&identity, &sens.d_pos, pj)),
            ee_position: (sens.ee_pos, self.to_x(&identity, &sens.d_ee_pos, pj)),
            ee_attitude_error,
            velocity_peaks,
            acceleration_peaks,
            velocity_maxima,
            acceleration_maxima,
            nodes: sens
                .nodes
                .iter()
                .map(|(q, d)| (*q, self.to_x(&identity, d, pj)))
                .collect(),
        })
    }

    /// Variables of the local problem beyond x: the epigraph variable z of `peak`.
    pub fn extra_variables(&self) -> usize {
        usize::from(self.disturbance.objective == BaseObjective::Peak)
    }

    /// The box of the local problem: the local box (see [`Problem::local_lower`]), and
    /// z ∈ [0, max rotation or π].
    pub fn nlp_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let (mut lo, mut hi) = (self.local_lower.clone(), self.local_upper.clone());
        if self.extra_variables() == 1 {
            lo.push(0.0);
            hi.push(
                self.disturbance
                    .max_rotation
                    .unwrap_or(std::f64::consts::PI),
            );
        }
        (lo, hi)
    }

    /// The local problem's variables at decision vector x: x, and for `peak` z = the largest
    /// node rotation at x.
    pub fn nlp_start(&self, x: &[f64]) -> Result<Vec<f64>> {
        let mut v = x.to_vec();
        if self.extra_variables() == 1 {
            v.push(self.terms(x)?.peak_rotation);
        }
        Ok(v)
    }

    /// Objective residual, constraints and all their Jacobians at the local problem's
    /// variables v (x, then z for `peak`).
    pub fn nlp_eval(&self, v: &[f64]) -> Result<Eval> {
        self.nlp_eval_with(v, true)
    }

    /// [`Self::nlp_eval`], with the rate-limit inequalities left out unless `rates`: the
    /// objective of [`constraints::rotation::objective`] and the rows of every block the
    /// problem holds ([`Problem::blocks`]).
    fn nlp_eval_with(&self, v: &[f64], rates: bool) -> Result<Eval> {
        let dim = self.dim();
        let nv = dim + self.extra_variables();
        if v.len() != nv {
            return Err(crate::error::Error::invalid(
                "x",
                format!("needs {nv} values, got {}", v.len()),
            ));
        }
        let d = self.disturbance;
        let x = &v[..dim];
        let nodes = d.objective != BaseObjective::Final || d.max_rotation.is_some();
        let out = self.outputs_with(x, rates, nodes)?;
        let traj = self.trajectory(x)?;
        let at = NlpPoint {
            problem: self,
            v,
            traj: &traj,
            out: &out,
            rates,
        };
        let (mut eq, mut ineq) = (Rows::default(), Rows::default());
        for block in self.blocks() {
            block.rows(&at, &mut eq, &mut ineq)?;
        }
        let (r, jr) = constraints::rotation::objective(&at);
        let (ce, je) = eq.stacked(nv);
        let (ci, ji) = ineq.stacked(nv);
        Ok(Eval {
            r,
            jr,
            ce,
            je,
            ci,
            ji,
        })
    }

    /// The measure the objective minimises at terms `t` (rad or rad²): ‖δq_b‖ (`final`),
    /// the node peak φ_max (`peak`) or ∫₀¹ φ² dτ (`integral`).
    pub fn measure(&self, t: &crate::problem::Terms) -> f64 {
        match self.disturbance.objective {
            BaseObjective::Final => t.attitude_error,
            BaseObjective::Peak => t.peak_rotation,
            BaseObjective::Integral => t.rotation_integral,
        }
    }

    /// How far x is from the constraints, each block's part ([`constraints::Block::report`]), and the
    /// duration its path needs.
    pub fn feasibility(&self, x: &[f64]) -> Result<Feasibility> {
        let traj = self.trajectory(x)?;
        let run = crate::rollout::integrate(
            &self.robot,
            &traj,
            self.steps,
            self.integrator,
            false,
            false,
            |_, _, _, _| {},
        )?;
        let at = CheckPoint {
            problem: self,
            traj: &traj,
            summary: &run,
        };
        let mut f = Feasibility::default();
        for block in self.blocks() {
            block.report(&at, &mut f)?;
        }
        Ok(f)
    }

    /// One constrained local solve from `x0` (clipped into the local box); without `rates`,
    /// the rate limits are left out (a path that reaches the task at any speed: its `tf_min`
    /// says how long it needs).
    ///
    /// With a clearance held, a plan that keeps it at the NLP's nodes but dips below it
    /// between them (the dense check) is solved again from where it ended with the dips as
    /// extra nodes, up to [`CLEARANCE_ROUNDS`] times; when that re-solve dips too, the nearest
    /// point to the plan that keeps the clearance at the dips ([`Self::restore`]) is tried as
    /// well; the best is kept each time. A full solve (more than [`CLEARANCE_REFINE_ITER`]
    /// iterations, with the rate limits) whose plan is feasible but that reached a better
    /// point which keeps everything else and dips (a point the dense check alone rejects)
    /// goes on from that point the same way, and from the next such point its re-solve
    /// reaches: on the default task the spline plan of 16 segments then peaks at 12.13°
    /// against 13.94° (docs/guide/planning.md measures the target sets).
    pub fn refine(&self, x0: &[f64], options: &nlp::Options, rates: bool) -> Result<LocalResult> {
        let (mut result, dipping) = self.refine_once(x0, options, rates)?;
        let Some(limit) = &self.clearance else {
            return Ok(result);
        };
        // A short solve (a scout) is judged as it ends, and so is a solve without the rate
        // limits (a path for a longer duration); a full one goes on from a better point that
        // only dips.
        let mut dipping = dipping.filter(|_| rates && options.max_iter > CLEARANCE_REFINE_ITER);
        let mut p = self.clone();
        // A re-solve starts next to the plan: a short budget.
        let mut short = options.clone();
        short.max_iter = options.max_iter.min(CLEARANCE_REFINE_ITER);
        short.max_eval = options.max_eval.min(3 * CLEARANCE_REFINE_ITER);
        for _ in 0..CLEARANCE_ROUNDS {
            if options
                .cancel
                .as_ref()
                .is_some_and(|c| c.load(std::sync::atomic::Ordering::Relaxed))
            {
                break;
            }
            // The plan if it dips, else the better point the solve reached that keeps every
            // constraint but the clearance between the nodes.
            let probe = if result.feasibility.clearance > CLEARANCE_TOLERANCE {
                result.x.clone()
            } else if !result.feasibility.feasible() {
                // An infeasible plan is not worth the rounds: its point is elsewhere.
                break;
            } else {
                match dipping.take() {
                    Some((x, value)) if value < result.value => x,
                    _ => break,
                }
            };
            let traj = self.trajectory(&probe)?;
            let dips = clearance::dips(&self.robot, &traj, limit.nodes, limit.margin);
            if dips.is_empty() {
                break;
            }
            if let Some(c) = p.clearance.as_mut() {
                c.extra.extend(dips);
            }
            let (mut again, next) = p.refine_once(&probe, &short, rates)?;
            dipping = next;
            let mut spent = (
                result.iterations + again.iterations,
                result.evaluations + again.evaluations,
            );
            if again.feasibility.clearance > CLEARANCE_TOLERANCE {
                // The re-solve moved on and dips elsewhere: the nearest point to the probe
                // that keeps the clearance at the dips moves the path the least.
                let (x, used) = p.restore_with(&probe, &short, rates)?;
                spent.1 += used;
                let near = p.local_result(result.start.clone(), x, again.status)?;
                if compare(&near, &again).is_lt() {
                    again = near;
                }
            }
            if compare(&again, &result).is_lt() {
                result = LocalResult {
                    start: result.start,
                    ..again
                };
            } else if dipping.is_none() && self.dips_only(&again.feasibility) {
                // Still dipping, elsewhere: the next round adds those dips too.
                dipping = Some((again.x.clone(), again.value));
            }
            (result.iterations, result.evaluations) = spent;
        }
        Ok(result)
    }

    /// The nearest point to `x0` (clipped into the local box) that meets the constraints,
    /// rates included, by a short solve of min ½‖v − v₀‖² (v₀: x0 with, for `peak`, its own
    /// peak as z); where that solve reaches no feasible point, the least violating it found.
    /// A start near a good plan of another family (a fit, [`Problem::lift_monomials`]) is
    /// made feasible this way before it is refined, so that the refined plan, never worse
    /// than a feasible start, keeps what the fit carried over.
    /// Returns the point and the evaluations spent.
    pub fn restore(&self, x0: &[f64], options: &nlp::Options) -> Result<(Vec<f64>, usize)> {
        self.restore_with(x0, options, true)
    }

    /// [`Self::restore`], with or without the rate limits.
    fn restore_with(
        &self,
        x0: &[f64],
        options: &nlp::Options,
        rates: bool,
    ) -> Result<(Vec<f64>, usize)> {
        let start = self.clipped(x0);
        let v0 = self.nlp_start(&start)?;
        let nlp = ProblemNlp(self, rates, options.cancel.as_deref());
        let sol = nearest(&nlp, &v0, options, (RESTORE_ITER, 3 * RESTORE_ITER));
        let mut x = sol.x;
        x.truncate(self.dim());
        Ok((x, sol.evaluations))
    }

    /// `x0` clipped into the local box.
    fn clipped(&self, x0: &[f64]) -> Vec<f64> {
        x0.iter()
            .zip(self.local_lower.iter().zip(&self.local_upper))
            .map(|(v, (l, h))| v.clamp(*l, *h))
            .collect()
    }

    /// Whether a point judged `f` keeps every constraint but the clearance, which it misses
    /// (between the NLP's nodes: the nodes' rows hold at a point the solver returns).
    fn dips_only(&self, f: &Feasibility) -> bool {
        self.clearance.is_some()
            && f.clearance > CLEARANCE_TOLERANCE
            && Feasibility {
                clearance: 0.0,
                ..*f
            }
            .feasible()
    }

    /// One local solve of [`Self::refine`], at the problem's own nodes. With a clearance
    /// held, also the best point it reached that keeps every constraint but the clearance
    /// between the nodes (the dense check's dips), with its objective measure, when that is
    /// below the result's: a better plan, once its dips become nodes.
    #[allow(clippy::type_complexity)]
    fn refine_once(
        &self,
        x0: &[f64],
        options: &nlp::Options,
        rates: bool,
    ) -> Result<(LocalResult, Option<(Vec<f64>, f64)>)> {
        let start = self.clipped(x0);
        let nlp = ProblemNlp(self, rates, options.cancel.as_deref());
        let sol = nlp::solve(&nlp, &self.nlp_start(&start)?, &self.solve_options(options));
        let moved_on = sol.last != sol.x;
        let mut x = sol.x;
        x.truncate(self.dim());
        let mut result = self.local_result(start, x, sol.status)?;
        result.iterations = sol.iterations;
        result.evaluations = sol.evaluations;
        let mut dipping = self
            .dips_only(&result.feasibility)
            .then(|| (result.x.clone(), result.value));
        // A path objective's solve that stopped short of feasibility (its iterates creep
        // along curved constraints) ends on a nearly feasible point: restore feasibility by
        // the nearest point on the constraints, and keep it if it is better.
        if self.disturbance.objective != BaseObjective::Final
            && sol.status != nlp::Status::Converged
            && moved_on
        {
            let proj = nearest(&nlp, &sol.last, options, NEAREST_BUDGET);
            let mut x = proj.x;
            x.truncate(self.dim());
            let r = self.local_result(result.start.clone(), x, sol.status)?;
            result.evaluations += proj.evaluations;
            if self.dips_only(&r.feasibility) && dipping.as_ref().is_none_or(|(_, v)| r.value < *v)
            {
                dipping = Some((r.x.clone(), r.value));
            }
            if compare(&r, &result).is_lt() {
                result = LocalResult {
                    iterations: result.iterations,
                    evaluations: result.evaluations,
                    ..r
                };
            }
        }
        // Never worse than a feasible start.
        if rates {
            let s = result.start.clone();
            let at_start = self.local_result(s.clone(), s, sol.status)?;
            if at_start.feasibility.feasible()
                && (!result.feasibility.feasible() || at_start.value < result.value)
            {
                result = LocalResult {
                    iterations: result.iterations,
                    evaluations: result.evaluations,
                    ..at_start
                };
            }
        }
        let dipping = dipping.filter(|(_, v)| !result.feasibility.feasible() || *v < result.value);
        Ok((result, dipping))
    }

    /// The solver settings for this problem's objective: the path objectives (a minimax, a
    /// large-residual sum) use the kept quasi-Newton estimate ([`nlp::Hessian::Kept`]: their
    /// curvature is in the active rows and stays; the sized estimate, sized down after
    /// nearly every step, stalled: on the default task's spline plan lifted from M = 8 to 16,
    /// 11.18° after 42 iterations where the kept one goes on to 10.59° in 200 and 10.18° in
    /// 1500), and stop once z or the sum stops falling (relative 1e-7 over 10 iterations):
    /// their slow tail changes the plan by less than 1e-5 degrees.
    pub fn solve_options(&self, options: &nlp::Options) -> nlp::Options {
        let mut o = options.clone();
        if self.disturbance.objective != BaseObjective::Final {
            o.hessian = nlp::Hessian::Kept;
            o.acceptable = Some((10, 1e-7));
            let d = nlp::Options::default();
            if !o.budget_given && (o.max_iter, o.max_eval) == (d.max_iter, d.max_eval) {
                o.max_iter = PATH_MAX_ITER;
                o.max_eval = 3 * PATH_MAX_ITER;
            }
        }
        o
    }

    /// A local result at x, judged by this problem (its feasibility and objective measure).
    pub(crate) fn local_result(
        &self,
        start: Vec<f64>,
        x: Vec<f64>,
        status: nlp::Status,
    ) -> Result<LocalResult> {
        let terms = self.terms(&x)?;
        Ok(LocalResult {
            feasibility: self.feasibility(&x)?,
            attitude_error: terms.attitude_error,
            value: self.measure(&terms),
            peak_rotation: terms.peak_rotation,
            rotation_integral: terms.rotation_integral,
            x,
            start,
            status,
            iterations: 0,
            evaluations: 0,
        })
    }

    /// The same problem with another objective (the limits kept).
    pub fn with_objective(&self, objective: BaseObjective) -> Problem {
        let mut p = self.clone();
        p.disturbance.objective = objective;
        p
    }

    /// Refining in two rounds: short solves (at most `scout_iter` iterations) from every
    /// start, then full solves (`options`) from the `finalists` most promising points they
    /// reached. Returns one result per start, in the starts' order: the
    /// full solve's for the finalists (counting both rounds' work), the short one's for the
    /// rest. Cheap scouting spreads the budget over many basins of a multimodal problem.
    ///
    /// For the path objectives (`peak`, `integral`), the race is run on the `final`
    /// objective first: its solves converge fast and end on paths that do the task and
    /// leave no rotation, which are feasible starts for the path objective; the
    /// `finalists` best of them, the straight path and (with more than [`CONTINUE_FROM`]
    /// shape terms, or a spline of an even number of segments) the path objective's plan of
    /// the coarser member (`coarser`: half the segments, or [`CONTINUE_FROM`] terms) from the
    /// straight path, lifted, are then solved for the path objective, and every result is
    /// judged by it (the last two take the places of the worst results when they are better).
    pub fn refine_race(
        &self,
        starts: &[Vec<f64>],
        scout_iter: usize,
        finalists: usize,
        options: &nlp::Options,
        rates: bool,
    ) -> Result<Vec<LocalResult>> {
        if self.clearance.is_some() {
            return self.clear_race(starts, scout_iter, finalists, options, rates);
        }
        if self.disturbance.objective == BaseObjective::Final {
            return self.race(starts, scout_iter, finalists, options, rates);
        }
        // Continuation, beside the final race: the path objective solved from the straight
        // path with fewer terms; the family is nested, so its plan lifted is a start here.
        let small = self.coarser();
        let (first, coarse) = rayon::join(
            || {
                self.with_objective(BaseObjective::Final)
                    .race(starts, scout_iter, finalists, options, rates)
            },
            || {
                small
                    .as_ref()
                    .map(|p| p.refine(&p.straight(), options, rates))
                    .transpose()
            },
        );
        let (first, coarse) = (first?, coarse?);
        let order = best_of(&first, finalists);
        let mut again: Vec<Vec<f64>> = order.iter().map(|&i| first[i].x.clone()).collect();
        // The straight path as it is, too: the path objective's basin need not be one the
        // final objective ends in (measured: from the straight path the peak solve ends lower
        // than from the final race's best points on the default task).
        again.push(self.straight());
        if let Some(c) = &coarse {
            let k = small.as_ref().map_or(0, |p| p.shape_terms());
            again.push(self.lift(&c.x, k)?);
        }
        let mut results = self.rejudged(&first)?;
        let mut second = self.refine_all(&again, options, rates)?;
        let mut extra = second.split_off(order.len());
        if let (Some(r), Some(c)) = (extra.last_mut(), &coarse) {
            r.iterations += c.iterations;
            r.evaluations += c.evaluations;
        }
        resolved(&mut results, order, second);
        // The straight path's and the continuation's solves stand in for the worst results,
        // so that the plan can be one of them.
        for r in extra {
            let worst = (0..results.len())
                .max_by(|&a, &b| compare(&results[a], &results[b]).then(a.cmp(&b)));
            if let Some(w) = worst {
                if compare(&r, &results[w]).is_lt() {
                    let spent = (results[w].iterations, results[w].evaluations);
                    results[w] = LocalResult {
                        iterations: r.iterations + spent.0,
                        evaluations: r.evaluations + spent.1,
                        ..r
                    };
                }
            }
        }
        Ok(results)
    }

    /// This problem's [`Self::refine_race`] from `starts` beside `other`'s from
    /// `other_starts`, at once: each race's solves fill the cores the other's leave idle.
    /// With `lift` (this a spline problem, `other` of the joint family with `lift` shape
    /// terms), the `finalists` best distinct plans of `other`'s race ([`best_distinct`]) are
    /// then fitted by the splines ([`Problem::lift_monomials`]), restored and refined here
    /// ([`Self::refine_all_restored`]) while this problem's own race may still run. The same
    /// results as the calls one after the other: (own, other's, lifted).
    #[allow(clippy::too_many_arguments, clippy::type_complexity)]
    pub fn race_beside(
        &self,
        starts: &[Vec<f64>],
        other: &Problem,
        other_starts: &[Vec<f64>],
        scout_iter: usize,
        finalists: usize,
        options: &nlp::Options,
        lift: Option<usize>,
    ) -> Result<(Vec<LocalResult>, Vec<LocalResult>, Vec<LocalResult>)> {
        let (own, theirs) = rayon::join(
            || self.refine_race(starts, scout_iter, finalists, options, true),
            || -> Result<(Vec<LocalResult>, Vec<LocalResult>)> {
                let theirs =
                    other.refine_race(other_starts, scout_iter, finalists, options, true)?;
                let Some(k) = lift else {
                    return Ok((theirs, Vec::new()));
                };
                let fits = best_distinct(&theirs, finalists)
                    .into_iter()
                    .map(|i| self.lift_monomials(&theirs[i].x, k))
                    .collect::<Result<Vec<_>>>()?;
                let lifted = self.refine_all_restored(&fits, options, true)?;
                Ok((theirs, lifted))
            },
        );
        let (theirs, lifted) = theirs?;
        Ok((own?, theirs, lifted))
    }

    /// [`Self::refine_race`] of a problem that holds a clearance: the race of the same problem
    /// without it first, then the `finalists` best of its plans solved again with the
    /// clearance, each judged by this problem. Measured on the default task, solves that
    /// start from the plans that ignore the robot's body end lower (21.5–24° peaks) than
    /// those that start from the straight path or the swarm with the clearance held (33° and
    /// above): the clearance rows bind where the motion already turns the base least.
    fn clear_race(
        &self,
        starts: &[Vec<f64>],
        scout_iter: usize,
        finalists: usize,
        options: &nlp::Options,
        rates: bool,
    ) -> Result<Vec<LocalResult>> {
        let free = Problem {
            clearance: None,
            ..self.clone()
        };
        let first = free.refine_race(starts, scout_iter, finalists, options, rates)?;
        let order = best_of(&first, finalists);
        let again: Vec<Vec<f64>> = order.iter().map(|&i| first[i].x.clone()).collect();
        let mut results = self.rejudged(&first)?;
        resolved(
            &mut results,
            order,
            self.refine_all(&again, options, rates)?,
        );
        Ok(results)
    }

    /// The coarser member of this problem's family whose plan, lifted, the path objectives'
    /// continuation starts from: [`CONTINUE_FROM`] monomial terms (when it has more), or half
    /// the segments of a spline (when even, and at least [`spline::MIN_SEGMENTS`]), whose knots
    /// are among this problem's so the lift is exact.
    fn coarser(&self) -> Option<Problem> {
        match self.shape {
            Shape::Monomial => {
                (self.shape_terms() > CONTINUE_FROM).then(|| self.with_shape_terms(CONTINUE_FROM))
            }
            Shape::Spline { segments } => (segments % 2 == 0
                && segments / 2 >= spline::MIN_SEGMENTS)
                .then(|| self.with_segments(segments / 2).ok())
                .flatten(),
        }
    }

    /// Results of another problem's solves judged by this one, with their work.
    fn rejudged(&self, first: &[LocalResult]) -> Result<Vec<LocalResult>> {
        first
            .iter()
            .map(|r| {
                let mut j = self.local_result(r.start.clone(), r.x.clone(), r.status)?;
                j.iterations = r.iterations;
                j.evaluations = r.evaluations;
                Ok(j)
            })
            .collect()
    }

    /// The race of [`Self::refine_race`] for one objective.
    fn race(
        &self,
        starts: &[Vec<f64>],
        scout_iter: usize,
        finalists: usize,
        options: &nlp::Options,
        rates: bool,
    ) -> Result<Vec<LocalResult>> {
        let mut scout = options.clone();
        scout.max_iter = scout_iter.min(options.max_iter);
        let mut results = self.refine_all(starts, &scout, rates)?;
        // Scouts are ranked by base attitude error plus their violations (m, rad, relative):
        // a short solve that is nearly feasible at a small rotation is often in a basin
        // that leads to zero rotation, where a feasible one at a large rotation is not.
        let score = |r: &LocalResult| {
            let f = &r.feasibility;
            r.value
                + f.ee_position
                + f.ee_attitude
                + f.velocity
                + f.acceleration
                + f.final_rotation
                + f.max_rotation
                + f.clearance
        };
        let mut order: Vec<usize> = (0..results.len()).collect();
        order.sort_by(|&a, &b| {
            score(&results[a])
                .total_cmp(&score(&results[b]))
                .then(a.cmp(&b))
        });
        order.truncate(finalists);
        let again: Vec<Vec<f64>> = order.iter().map(|&i| results[i].x.clone()).collect();
        resolved(
            &mut results,
            order,
            self.refine_all(&again, options, rates)?,
        );
        Ok(results)
    }

    /// Local solves from every start, in parallel; the results keep the starts' order, so
    /// they do not depend on the number of threads.
    pub fn refine_all(
        &self,
        starts: &[Vec<f64>],
        options: &nlp::Options,
        rates: bool,
    ) -> Result<Vec<LocalResult>> {
        starts
            .par_iter()
            .map(|x0| self.refine(x0, options, rates))
            .collect()
    }

    /// [`Self::refine_all`] from each start [`Self::restore`]d first (its evaluations
    /// counted in the result's).
    pub fn refine_all_restored(
        &self,
        starts: &[Vec<f64>],
        options: &nlp::Options,
        rates: bool,
    ) -> Result<Vec<LocalResult>> {
        starts
            .par_iter()
            .map(|x0| {
                let (x, spent) = self.restore(x0, options)?;
                let mut r = self.refine(&x, options, rates)?;
                r.evaluations += spent;
                Ok(r)
            })
            .collect()
    }

    /// The family's "straight" decision vector: no shaping, and for free final angles the
    /// angles given with the target (the straight path to the base-fixed solution), else those
    /// of the start, clipped into the box.
    pub fn straight(&self) -> Vec<f64> {
        let n = self.robot.dof();
        let mut x = vec![0.0; self.dim()];
        if let Task::Cartesian {
            family: CartesianFamily::Joint,
            thetaf,
            ..
        } = &self.task
        {
            let angles = thetaf.as_ref().unwrap_or(&self.theta0);
            for (i, xi) in x[..n].iter_mut().enumerate() {
                *xi = angles[i].clamp(self.lower[i], self.upper[i]);
            }
        }
        x
    }
}

impl Problem {
    /// Up to `count` starts for local solves from a swarm's personal bests (`points`, M × D
    /// row-major, with their fitness): the best first, then each next-best point that lies
    /// farther than `min_distance` (a fraction of the box, max-norm) from those taken.
    pub fn distinct_starts(
        &self,
        points: &[f64],
        fitness: &[f64],
        count: usize,
        min_distance: f64,
    ) -> Vec<Vec<f64>> {
        let d = self.dim();
        let mut order: Vec<usize> = (0..fitness.len())
            .filter(|&i| fitness[i].is_finite())
            .collect();
        order.sort_by(|&a, &b| fitness[a].total_cmp(&fitness[b]).then(a.cmp(&b)));
        let mut taken: Vec<Vec<f64>> = Vec::new();
        for i in order {
            if taken.len() >= count {
                break;
            }
            let p = &points[i * d..(i + 1) * d];
            let far = taken.iter().all(|q| {
                (0..d).any(|j| (p[j] - q[j]).abs() > min_distance * (self.upper[j] - self.lower[j]))
            });
            if far {
                taken.push(p.to_vec());
            }
        }
        taken
    }

    /// Straight paths (no shaping) to up to `count` of a cartesian target's other final
    /// configurations ([`Task::Cartesian`]'s `finals`), each more than
    /// [`crate::ik::DISTINCT`] from those taken and from the straight path's: those whose
    /// straight path has the least objective measure first (its final rotation for `final`,
    /// its peak rotation or ∫φ² for the path objectives), one rollout each.
    pub fn final_starts(&self, count: usize) -> Vec<Vec<f64>> {
        let n = self.robot.dof();
        let Task::Cartesian { finals, .. } = &self.task else {
            return Vec::new();
        };
        if count == 0 {
            return Vec::new();
        }
        // Sequential (~2 ms for 64): callers need no thread pool.
        let candidates: Vec<(f64, Vec<f64>)> = finals
            .iter()
            .map(|f| {
                let mut x = vec![0.0; self.dim()];
                for i in 0..n {
                    x[i] = f[i].clamp(self.lower[i], self.upper[i]);
                }
                let m = self.terms(&x).map_or(f64::INFINITY, |t| self.measure(&t));
                (m, x)
            })
            .collect();
        let mut order: Vec<usize> = (0..candidates.len()).collect();
        order.sort_by(|&a, &b| candidates[a].0.total_cmp(&candidates[b].0).then(a.cmp(&b)));
        let mut taken = vec![self.straight()];
        for i in order {
            if taken.len() > count {
                break;
            }
            let x = &candidates[i].1;
            if taken
                .iter()
                .all(|t| (0..n).any(|j| (t[j] - x[j]).abs() > crate::ik::DISTINCT))
            {
                taken.push(x.clone());
            }
        }
        taken.remove(0);
        taken
    }

    /// `count` starts for a multi-start local solve without the swarm: the straight
    /// decision vector, the straight paths to up to [`crate::problem::FINAL_STARTS`] other
    /// final configurations of a cartesian target, then points drawn uniformly in the box
    /// from `seed`.
    pub fn multistart_starts(&self, count: usize, seed: u64) -> Vec<Vec<f64>> {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let mut starts = vec![self.straight()];
        starts.extend(self.final_starts(crate::problem::FINAL_STARTS.min(count.saturating_sub(2))));
        while starts.len() < count {
            starts.push(
                (0..self.dim())
                    .map(|j| self.lower[j] + (self.upper[j] - self.lower[j]) * rng.random::<f64>())
                    .collect(),
            );
        }
        starts.truncate(count);
        starts
    }
}

/// The indices of the `count` best results ([`compare`]; the first of equals first).
fn best_of(results: &[LocalResult], count: usize) -> Vec<usize> {
    let mut order: Vec<usize> = (0..results.len()).collect();
    order.sort_by(|&a, &b| compare(&results[a], &results[b]).then(a.cmp(&b)));
    order.truncate(count);
    order
}

/// The indices of up to `count` results, best first ([`compare`], the first of equals first),
/// each farther than 1e-6 in some coordinate from those taken before it.
pub fn best_distinct(results: &[LocalResult], count: usize) -> Vec<usize> {
    let mut taken: Vec<usize> = Vec::new();
    for i in best_of(results, results.len()) {
        if taken.len() == count {
            break;
        }
        let x = &results[i].x;
        let apart = |j: &usize| {
            x.iter()
                .zip(&results[*j].x)
                .any(|(a, b)| (a - b).abs() > 1e-6)
        };
        if taken.iter().all(apart) {
            taken.push(i);
        }
    }
    taken
}

/// Puts the solves `again` from the results at `order` in their places, keeping each place's
/// start and adding its work.
fn resolved(results: &mut [LocalResult], order: Vec<usize>, again: Vec<LocalResult>) {
    for (i, mut r) in order.into_iter().zip(again) {
        let before = &results[i];
        r.start = before.start.clone();
        r.iterations += before.iterations;
        r.evaluations += before.evaluations;
        results[i] = r;
    }
}

/// The index of the best of several local results: the feasible one with the least
/// objective measure, else the one with the least violation (the first of equals).
pub fn best_index(results: &[LocalResult]) -> Option<usize> {
    (0..results.len()).min_by(|&a, &b| compare(&results[a], &results[b]).then(a.cmp(&b)))
}

/// Feasible before infeasible; then the least objective measure, or the least violation.
pub(crate) fn compare(a: &LocalResult, b: &LocalResult) -> std::cmp::Ordering {
    let key = |r: &LocalResult| {
        if r.feasibility.feasible() {
            (0, r.value)
        } else {
            (1, r.feasibility.violation())
        }
    };
    let (ka, kb) = (key(a), key(b));
    ka.0.cmp(&kb.0).then(ka.1.total_cmp(&kb.1))
}

/// The nearest point to `.1` that meets the constraints of `.0`: min ½‖v − v₀‖².
struct Nearest<'a>(&'a ProblemNlp<'a>, Vec<f64>);

/// A solve of [`Nearest`] to `v0`, from `v0`, within `budget` (iterations, evaluations),
/// with `options`' other settings and no `acceptable` stop.
fn nearest(
    nlp: &ProblemNlp,
    v0: &[f64],
    options: &nlp::Options,
    budget: (usize, usize),
) -> nlp::Solution {
    let mut near = options.clone();
    (near.max_iter, near.max_eval) = budget;
    near.acceptable = None;
    nlp::solve(&Nearest(nlp, v0.to_vec()), v0, &near)
}

impl Nlp for Nearest<'_> {
    fn dim(&self) -> usize {
        self.0.dim()
    }

    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        self.0.bounds()
    }

    fn eval(&self, v: &[f64]) -> std::result::Result<Eval, String> {
        let mut e = self.0.eval(v)?;
        e.r = v.iter().zip(&self.1).map(|(a, b)| a - b).collect();
        e.jr = DMatrix::identity(v.len(), v.len());
        Ok(e)
    }
}

/// The problem as seen by the solver, with or without its rate limits, and the flag that
/// cancels the solve.
struct ProblemNlp<'a>(&'a Problem, bool, Option<&'a std::sync::atomic::AtomicBool>);

impl Nlp for ProblemNlp<'_> {
    fn dim(&self) -> usize {
        self.0.dim() + self.0.extra_variables()
    }

    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        self.0.nlp_bounds()
    }

    fn eval(&self, x: &[f64]) -> std::result::Result<Eval, String> {
        if self
            .2
            .is_some_and(|c| c.load(std::sync::atomic::Ordering::Relaxed))
        {
            return Err("cancelled".into());
        }
        self.0.nlp_eval_with(x, self.1).map_err(|e| e.to_string())
    }
}
