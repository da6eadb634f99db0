//! The joint-torque limits: |τ_i(t)| ≤ τmax_i over the motion, for every finite limit, with τ
//! the free-floating inverse dynamics of [`crate::dynamics`].
//!
//! - NLP: 1 − max_t |τ_i(t)| / τmax_i ≥ 0, one row per limited joint. The peak is found on a
//!   grid of [`NODES_PER_STEP`] points per rollout step and refined by successive parabolic
//!   interpolation ([`peaks`]); its derivative follows by the envelope theorem, sign ·
//!   ∂τ_i(t*)/∂x, from the torques' exact Jacobians and the trajectory's sensitivities. A row
//!   whose peak is below [`ROW_FLOOR`] of its limit is constant (it cannot bind). Left out of
//!   NLPs that plan the path at any speed, like the rate limits.
//! - Swarm: `weights.torque` times Σ_i (max_k |τ_i(t_k)| / τmax_i − 1)⁺ over the rollout's step
//!   ends t_k.
//! - Report: the worst ratio max_t |τ_i| / τmax_i by a denser check ([`DENSE_PER_NODE`] points
//!   per NLP node), its joint and time, its excess over 1, and the shortest duration at which
//!   the same path keeps every limit: under a uniform time scaling τ ∝ 1/t_f² (θ̇ ∝ 1/t_f,
//!   θ̈ ∝ 1/t_f²), so t_f,min = t_f √(max ratio).
use nalgebra::DMatrix;

use super::{Block, CheckPoint, NlpPoint, Rows, SwarmPoint};
use crate::dynamics::{joint_torques, torque_jacobians};
use crate::error::Result;
use crate::local::Feasibility;
use crate::problem::{Kind, Problem};
use crate::robot::Robot;
use crate::trajectory::Trajectory;

pub struct Torque;

/// The torque limits a problem holds: one per joint (N·m, inf for none) and the number of
/// points of the NLP's grid.
#[derive(Clone, Debug, PartialEq)]
pub struct TorqueLimit {
    pub limits: Vec<f64>,
    pub nodes: usize,
}

/// Grid points of the NLP's peak search per rollout step.
pub const NODES_PER_STEP: usize = 4;
/// Points of the report's check per NLP grid interval.
pub const DENSE_PER_NODE: usize = 4;
/// A row whose peak is below this fraction of its limit is constant.
pub const ROW_FLOOR: f64 = 0.5;
/// A plan keeps its torque limits when no peak exceeds its limit by more than this (relative).
pub const TORQUE_TOLERANCE: f64 = 1e-9;
/// Parabolic refinements of a peak.
const REFINE_STEPS: usize = 8;

impl TorqueLimit {
    /// The limits of `robot` for a problem of `kind` with `steps` rollout steps; None when no
    /// joint has one, and for the paper's problem (which states none).
    pub fn new(robot: &Robot, kind: Kind, steps: usize) -> Option<TorqueLimit> {
        (kind != Kind::Paper && robot.has_torque_limits()).then(|| TorqueLimit {
            limits: robot.max_torque(),
            nodes: NODES_PER_STEP * steps,
        })
    }
}

/// A joint's largest |τ_i| over the motion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TorquePeak {
    /// max_t |τ_i(t)| (N·m).
    pub value: f64,
    /// Where it is attained (s).
    pub t: f64,
    /// The sign of τ_i there, ±1.
    pub sign: f64,
}

/// The torques at time t of a trajectory (N·m).
pub fn at_time(robot: &Robot, traj: &Trajectory, t: f64) -> Vec<f64> {
    let n = robot.dof();
    let (mut q, mut dq, mut ddq) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    traj.evaluate(t, &mut q, &mut dq, &mut ddq);
    joint_torques(robot, &q, &dq, &ddq)
}

/// The torques on a uniform grid of `samples` intervals over [0, t_f]: (times, torques).
pub fn grid(robot: &Robot, traj: &Trajectory, samples: usize) -> (Vec<f64>, Vec<Vec<f64>>) {
    let samples = samples.max(2);
    let times: Vec<f64> = (0..=samples)
        .map(|k| traj.tf * k as f64 / samples as f64)
        .collect();
    let torques = times.iter().map(|&t| at_time(robot, traj, t)).collect();
    (times, torques)
}

/// Each joint's peak |τ_i| over the motion: the largest of a grid of `samples` intervals,
/// refined by successive parabolic interpolation within its neighbours (kept in the bracket,
/// and kept only when it is higher). Joints in `skip` (true) get their grid peak unrefined.
pub fn peaks(robot: &Robot, traj: &Trajectory, samples: usize, skip: &[bool]) -> Vec<TorquePeak> {
    peaks_on(robot, traj, &grid(robot, traj, samples), skip)
}

/// [`peaks`] from the torques on a grid already computed ([`grid`]).
fn peaks_on(
    robot: &Robot,
    traj: &Trajectory,
    (times, torques): &(Vec<f64>, Vec<Vec<f64>>),
    skip: &[bool],
) -> Vec<TorquePeak> {
    let n = robot.dof();
    (0..n)
        .map(|i| {
            let abs = |k: usize| torques[k][i].abs();
            let k = (0..times.len())
                .max_by(|&a, &b| abs(a).total_cmp(&abs(b)))
                .expect("the grid has points");
            let mut best = TorquePeak {
                value: abs(k),
                t: times[k],
                sign: if torques[k][i] < 0.0 { -1.0 } else { 1.0 },
            };
            if skip.get(i).copied().unwrap_or(false) || k == 0 || k + 1 == times.len() {
                return best;
            }
            // Three points (t, |τ_i|) around the peak, the middle one highest.
            let mut pts = [
                (times[k - 1], abs(k - 1)),
                (times[k], abs(k)),
                (times[k + 1], abs(k + 1)),
            ];
            let (lo, hi) = (times[k - 1], times[k + 1]);
            for _ in 0..REFINE_STEPS {
                let [(a, fa), (b, fb), (c, fc)] = pts;
                let den = (b - a) * (fb - fc) - (b - c) * (fb - fa);
                if den == 0.0 {
                    break;
                }
                let num = (b - a).powi(2) * (fb - fc) - (b - c).powi(2) * (fb - fa);
                let t = (b - 0.5 * num / den).clamp(lo, hi);
                if (t - b).abs() <= 1e-12 * traj.tf {
                    break;
                }
                let tau = at_time(robot, traj, t)[i];
                let f = tau.abs();
                if f > best.value {
                    best = TorquePeak {
                        value: f,
                        t,
                        sign: if tau < 0.0 { -1.0 } else { 1.0 },
                    };
                }
                // Keep the highest point in the middle and its nearest neighbours on each side.
                let mut all = [(a, fa), (b, fb), (c, fc), (t, f)];
                all.sort_by(|x, y| x.0.total_cmp(&y.0));
                let top = (0..4)
                    .max_by(|&x, &y| all[x].1.total_cmp(&all[y].1))
                    .expect("four points");
                let mid = top.clamp(1, 2);
                pts = [all[mid - 1], all[mid], all[mid + 1]];
            }
            best
        })
        .collect()
}

/// ∂τ_i(t)/∂x (a row of dim columns) of a problem's trajectory at time t.
fn torque_row(p: &Problem, traj: &Trajectory, i: usize, t: f64) -> Vec<f64> {
    let n = p.robot.dof();
    let (mut q, mut dq, mut ddq) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    traj.evaluate(t, &mut q, &mut dq, &mut ddq);
    let [jq, jdq, jddq] = torque_jacobians(&p.robot, &q, &dq, &ddq);
    let mut row = vec![0.0; p.dim()];
    let mut sens = vec![(0.0, 0.0, 0.0); 1 + traj.k];
    for j in 0..n {
        traj.joint_sensitivity(j, t, &mut sens);
        let (a, b, c) = (jq[(i, j)], jdq[(i, j)], jddq[(i, j)]);
        for (m, s) in sens.iter().enumerate() {
            if let Some(col) = p.x_index(j, m) {
                row[col] += a * s.0 + b * s.1 + c * s.2;
            }
        }
    }
    row
}

impl Block for Torque {
    fn applies(&self, problem: &Problem) -> bool {
        problem.torque.is_some()
    }

    fn rows(&self, at: &NlpPoint, _: &mut Rows, ineq: &mut Rows) -> Result<()> {
        let Some(limit) = &at.problem.torque else {
            return Ok(());
        };
        if !at.rates {
            return Ok(());
        }
        let (p, traj) = (at.problem, at.traj);
        let limited: Vec<usize> = (0..limit.limits.len())
            .filter(|&i| limit.limits[i].is_finite())
            .collect();
        // Grid peaks first: joints far from their limit are not refined.
        let on_grid = grid(&p.robot, traj, limit.nodes);
        let torques = &on_grid.1;
        let far: Vec<bool> = (0..limit.limits.len())
            .map(|i| {
                let top = torques.iter().map(|t| t[i].abs()).fold(0.0, f64::max);
                top.is_nan() || top < ROW_FLOOR * limit.limits[i] * (1.0 - 1e-3)
            })
            .collect();
        let peaks = peaks_on(&p.robot, traj, &on_grid, &far);
        let mut values = Vec::with_capacity(limited.len());
        let mut jac = DMatrix::zeros(limited.len(), at.v.len());
        for (row, &i) in limited.iter().enumerate() {
            let (peak, l) = (peaks[i], limit.limits[i]);
            let ratio = peak.value / l;
            if ratio < ROW_FLOOR {
                values.push(1.0 - ROW_FLOOR);
                continue;
            }
            values.push(1.0 - ratio);
            let grad = torque_row(p, traj, i, peak.t);
            for (col, g) in grad.iter().enumerate() {
                jac[(row, col)] = -peak.sign * g / l;
            }
        }
        ineq.push(values, jac);
        Ok(())
    }

    fn penalty(&self, at: &SwarmPoint, fitness: &mut f64) {
        let Some(limit) = &at.problem.torque else {
            return;
        };
        let (_, torques) = grid(&at.problem.robot, at.traj, at.problem.steps);
        let excess: f64 = limit
            .limits
            .iter()
            .enumerate()
            .filter(|(_, l)| l.is_finite())
            .map(|(i, l)| {
                let top = torques.iter().map(|t| t[i].abs()).fold(0.0, f64::max);
                (top / l - 1.0).max(0.0)
            })
            .sum();
        *fitness += at.problem.weights.torque * excess;
    }

    fn report(&self, at: &CheckPoint, f: &mut Feasibility) -> Result<()> {
        let Some(limit) = &at.problem.torque else {
            return Ok(());
        };
        let peaks = peaks(
            &at.problem.robot,
            at.traj,
            DENSE_PER_NODE * limit.nodes,
            &[],
        );
        let worst = peaks
            .iter()
            .zip(&limit.limits)
            .enumerate()
            .filter(|(_, (_, l))| l.is_finite())
            .map(|(i, (p, l))| (i, p.value / l, p.t))
            .max_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((i, ratio, t)) = worst {
            f.torque = (ratio - 1.0).max(0.0);
            f.torque_ratio = ratio;
            f.torque_joint = Some(i);
            f.torque_time = t;
            f.tf_min = f.tf_min.max(at.traj.tf * ratio.sqrt());
        }
        Ok(())
    }
}
