//! Clearance between the robot's bodies: every checked pair ([`crate::collision`]) stays at
//! least a margin apart over the whole motion.
//!
//! The distances depend on θ alone (the links move with the base), so the condition is one on
//! the geometric path θ(τ), the same at any duration or time law.
//! - NLP: min_p d_p(θ(τ_j)) − margin ≥ 0, the least distance over the checked pairs p, at the
//!   nodes τ_j = j/N (j = 1..N, N = [`NODES_PER_STEP`] × steps) and at any extra nodes, each
//!   row capped at [`ROW_CAP`] (a row is constant there: it cannot bind), with the exact
//!   gradient ∂d/∂θ · ∂θ(τ_j)/∂x of the closest pair, from its witness points and the
//!   trajectory's sensitivities. One row per node rather than one per pair and node: the QP
//!   subproblems stay small (measured: 5× fewer rows, ~4× faster iterations on the default
//!   task), and the minimum is smooth wherever one pair is the closest.
//! - Swarm: `weights.clearance` times the deepest shortfall below the margin, max_k (margin −
//!   d(τ_k))⁺ over the rollout's step ends τ_k = k/steps (k = 0..steps).
//!
//! Far pairs are not queried exactly: a pair whose bounding boxes are farther apart than the
//! distance that could matter (the margin plus the row cap, or plus the report's band) gets
//! their distance, a lower bound of its own.
//! - Report: the least distance over the path by a dense check ([`least`]: a grid of
//!   [`DENSE_PER_NODE`] points per node interval, each local minimum refined by golden-section
//!   search), its pair and time, and its shortfall below the margin.
use nalgebra::DMatrix;

use super::{Block, CheckPoint, NlpPoint, Rows, SwarmPoint};
use crate::collision::{self, PairDistance, Posture};
use crate::error::{Error, Result};
use crate::local::Feasibility;
use crate::problem::Problem;
use crate::robot::Robot;
use crate::trajectory::Trajectory;

pub struct Clearance;

/// The clearance a problem holds: the margin (m), the number of uniform NLP nodes and any
/// extra nodes (τ ∈ (0, 1]) where an earlier solve dipped below the margin between nodes.
#[derive(Clone, Debug, PartialEq)]
pub struct ClearanceLimit {
    pub margin: f64,
    pub nodes: usize,
    pub extra: Vec<f64>,
}

/// The margin (m) the joint and cartesian problems hold when none is given, on robots with
/// collision geometry.
pub const DEFAULT_CLEARANCE: f64 = 0.05;
/// NLP clearance nodes per rollout step.
pub const NODES_PER_STEP: usize = 4;
/// A clearance row's value is at most this (m): beyond it the pair cannot bind.
pub const ROW_CAP: f64 = 0.5;
/// Points of the dense check per NLP node interval.
pub const DENSE_PER_NODE: usize = 4;
/// The feasibility report's distances are exact up to this beyond the margin (m), lower
/// bounds above.
pub const REPORT_BAND: f64 = 0.1;
/// A plan keeps its clearance when no pair is closer than the margin by more than this (m).
pub const CLEARANCE_TOLERANCE: f64 = 1e-6;
/// Largest margin accepted (m).
pub const MAX_MARGIN: f64 = 100.0;

impl ClearanceLimit {
    /// The limit of `margin` (m) for a problem with `steps` rollout steps; None when the margin
    /// is 0 or the robot has no pair to check.
    pub fn new(robot: &Robot, margin: f64, steps: usize) -> Result<Option<ClearanceLimit>> {
        if !(margin.is_finite() && (0.0..=MAX_MARGIN).contains(&margin)) {
            return Err(Error::invalid(
                "clearance",
                format!("must be a distance from 0 to {MAX_MARGIN} m (0: not held), got {margin}"),
            ));
        }
        Ok(
            (margin > 0.0 && !robot.geometry.pairs.is_empty()).then(|| ClearanceLimit {
                margin,
                nodes: NODES_PER_STEP * steps,
                extra: Vec::new(),
            }),
        )
    }

    /// The NLP nodes τ_j, in order.
    pub fn taus(&self) -> Vec<f64> {
        let n = self.nodes as f64;
        let mut t: Vec<f64> = (1..=self.nodes).map(|j| j as f64 / n).collect();
        t.extend(&self.extra);
        t.sort_by(f64::total_cmp);
        t
    }
}

/// The least distance over the checked pairs at path point τ, exact below `cutoff` (m; a
/// lower bound above it, see [`collision::distances_within`]).
fn at_tau(
    robot: &Robot,
    traj: &Trajectory,
    tau: f64,
    q: &mut [f64],
    cutoff: f64,
) -> Option<PairDistance> {
    let n = q.len();
    let (mut d1, mut d2) = (vec![0.0; n], vec![0.0; n]);
    traj.path_point(tau, q, &mut d1, &mut d2);
    let posture = Posture::new(robot, q);
    collision::distances_within(&robot.geometry, &posture, cutoff)
        .into_iter()
        .min_by(|a, b| a.distance.total_cmp(&b.distance))
}

/// The local minima of the least distance between checked bodies over the path: a grid of
/// `samples` intervals whose local minima below `cutoff` (m) and within 0.05 m of the grid's
/// least are refined by golden-section search, each with its pair and τ, and the grid's least
/// point. Exact below `cutoff` (a lower bound above). Empty without checked pairs.
pub fn minima(
    robot: &Robot,
    traj: &Trajectory,
    samples: usize,
    cutoff: f64,
) -> Vec<(PairDistance, f64)> {
    const BAND: f64 = 0.05;
    let mut q = vec![0.0; robot.dof()];
    let samples = samples.max(2);
    let Some(grid): Option<Vec<(f64, PairDistance)>> = (0..=samples)
        .map(|k| {
            let tau = k as f64 / samples as f64;
            Some((tau, at_tau(robot, traj, tau, &mut q, cutoff)?))
        })
        .collect()
    else {
        return Vec::new();
    };
    let d = |k: usize| grid[k].1.distance;
    let floor = grid
        .iter()
        .min_by(|a, b| a.1.distance.total_cmp(&b.1.distance))
        .map(|(t, p)| (*p, *t))
        .expect("the grid has points");
    let mut found = vec![floor];
    let golden = (5f64.sqrt() - 1.0) / 2.0;
    for k in 1..samples {
        let local = d(k) <= d(k - 1) && d(k) <= d(k + 1);
        if !local || d(k) > (floor.0.distance + BAND).min(cutoff) {
            continue;
        }
        let (mut a, mut b) = (grid[k - 1].0, grid[k + 1].0);
        let mut eval = |t: f64| at_tau(robot, traj, t, &mut q, cutoff).map(|p| (p, t));
        let (mut c, mut e) = (b - golden * (b - a), a + golden * (b - a));
        let (Some(mut fc), Some(mut fe)) = (eval(c), eval(e)) else {
            continue;
        };
        for _ in 0..30 {
            if fc.0.distance < fe.0.distance {
                b = e;
                e = c;
                fe = fc;
                c = b - golden * (b - a);
                match eval(c) {
                    Some(v) => fc = v,
                    None => break,
                }
            } else {
                a = c;
                c = e;
                fc = fe;
                e = a + golden * (b - a);
                match eval(e) {
                    Some(v) => fe = v,
                    None => break,
                }
            }
        }
        let best = if fc.0.distance < fe.0.distance {
            fc
        } else {
            fe
        };
        found.push(if best.0.distance < d(k) {
            best
        } else {
            (grid[k].1, grid[k].0)
        });
    }
    found
}

/// The least distance between checked bodies over the path ([`minima`]'s least): the
/// distance, its pair and its τ. None without checked pairs.
pub fn least(
    robot: &Robot,
    traj: &Trajectory,
    samples: usize,
    cutoff: f64,
) -> Option<(PairDistance, f64)> {
    minima(robot, traj, samples, cutoff)
        .into_iter()
        .min_by(|a, b| a.0.distance.total_cmp(&b.0.distance))
}

/// The path points τ where the least distance dips below `margin` (by more than the
/// tolerance), by the dense check of a problem with `nodes` NLP nodes.
pub fn dips(robot: &Robot, traj: &Trajectory, nodes: usize, margin: f64) -> Vec<f64> {
    let mut t: Vec<f64> = minima(robot, traj, DENSE_PER_NODE * nodes, margin + REPORT_BAND)
        .into_iter()
        .filter(|(p, _)| p.distance < margin - CLEARANCE_TOLERANCE)
        .map(|(_, tau)| tau)
        .collect();
    t.sort_by(f64::total_cmp);
    t.dedup();
    t
}

/// The least distance over the checked pairs at the rollout's step ends τ_k = k/steps, exact
/// below `cutoff` (m; a lower bound above it).
pub fn node_least(robot: &Robot, traj: &Trajectory, steps: usize, cutoff: f64) -> f64 {
    let mut q = vec![0.0; robot.dof()];
    (0..=steps)
        .filter_map(|k| at_tau(robot, traj, k as f64 / steps as f64, &mut q, cutoff))
        .map(|p| p.distance)
        .fold(f64::INFINITY, f64::min)
}

impl Block for Clearance {
    fn applies(&self, problem: &Problem) -> bool {
        problem.clearance.is_some()
    }

    fn rows(&self, at: &NlpPoint, _: &mut Rows, ineq: &mut Rows) -> Result<()> {
        let Some(limit) = &at.problem.clearance else {
            return Ok(());
        };
        let (p, traj) = (at.problem, at.traj);
        let robot = &p.robot;
        let n = robot.dof();
        let taus = limit.taus();
        let mut values = Vec::with_capacity(taus.len());
        let mut jac = DMatrix::zeros(taus.len(), at.v.len());
        let (mut q, mut d1, mut d2) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let mut grad = vec![0.0; n];
        let mut sens = vec![(0.0, 0.0, 0.0); 1 + traj.k];
        let cutoff = limit.margin + ROW_CAP;
        for (row, &tau) in taus.iter().enumerate() {
            traj.path_point(tau, &mut q, &mut d1, &mut d2);
            let posture = Posture::new(robot, &q);
            let Some(pd) = collision::distances_within(&robot.geometry, &posture, cutoff)
                .into_iter()
                .min_by(|a, b| a.distance.total_cmp(&b.distance))
            else {
                values.push(ROW_CAP);
                continue;
            };
            let value = pd.distance - limit.margin;
            values.push(value.min(ROW_CAP));
            if value >= ROW_CAP {
                continue;
            }
            posture.gradient(&pd, &mut grad);
            let t = tau * traj.tf;
            for i in 0..n {
                traj.joint_sensitivity(i, t, &mut sens);
                for (m, s) in sens.iter().enumerate() {
                    if let Some(col) = p.x_index(i, m) {
                        jac[(row, col)] += grad[i] * s.0;
                    }
                }
            }
        }
        ineq.push(values, jac);
        Ok(())
    }

    fn penalty(&self, at: &SwarmPoint, fitness: &mut f64) {
        if let Some(limit) = &at.problem.clearance {
            *fitness +=
                at.problem.weights.clearance * (limit.margin - at.terms.node_clearance).max(0.0);
        }
    }

    fn report(&self, at: &CheckPoint, f: &mut Feasibility) -> Result<()> {
        let Some(limit) = &at.problem.clearance else {
            return Ok(());
        };
        let samples = DENSE_PER_NODE * limit.nodes;
        let cutoff = limit.margin + REPORT_BAND;
        if let Some((pd, tau)) = least(&at.problem.robot, at.traj, samples, cutoff) {
            f.clearance = (limit.margin - pd.distance).max(0.0);
            f.clearance_distance = pd.distance;
            f.clearance_time = tau * at.traj.tf;
            f.clearance_pair = Some(pd.pair);
        }
        Ok(())
    }
}
