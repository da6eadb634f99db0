//! The conditions of a planning problem, one block each: the end-effector pose reached
//! ([`pose`]), the joint-rate limits ([`rates`]), the base rotation held and minimised over the
//! motion ([`rotation`]), the clearance between bodies ([`clearance`]) and the joint-torque
//! limits ([`torque`]).
//!
//! One definition per condition gives everything the planner needs of it:
//! - its rows of the local NLP, with their exact Jacobian ([`Block::rows`]);
//! - its penalty in the swarm's fitness ([`Block::penalty`]);
//! - its part of a plan's feasibility report ([`Block::report`]).
//!
//! A problem's NLP, fitness and report are the blocks it holds, in the order of
//! [`Problem::blocks`]: adding a condition is adding a block. The order fixes the rows'
//! order (equalities and inequalities each in block order) and the order in which penalties
//! are summed.
use nalgebra::DMatrix;

use crate::error::Result;
use crate::local::{Feasibility, Outputs};
use crate::problem::{Problem, Terms};
use crate::rollout::Summary;
use crate::trajectory::Trajectory;

pub mod clearance;
pub mod pose;
pub mod rates;
pub mod rotation;
pub mod torque;

/// Rows of the NLP over its variables v (nv columns): values and their Jacobian blocks.
#[derive(Default)]
pub struct Rows {
    pub values: Vec<f64>,
    pub jacobians: Vec<DMatrix<f64>>,
}

impl Rows {
    /// One row block: values and their Jacobian (values.len() × nv).
    pub fn push(&mut self, values: impl IntoIterator<Item = f64>, jacobian: DMatrix<f64>) {
        self.values.extend(values);
        self.jacobians.push(jacobian);
    }

    /// The Jacobian blocks stacked into one matrix with `nv` columns.
    pub fn stacked(self, nv: usize) -> (Vec<f64>, DMatrix<f64>) {
        let mut out = DMatrix::zeros(self.values.len(), nv);
        let mut at = 0;
        for m in self.jacobians {
            out.rows_mut(at, m.nrows()).copy_from(&m);
            at += m.nrows();
        }
        (self.values, out)
    }
}

/// What the NLP rows at one point see: the problem, its variables v (x, then z for `peak`),
/// the trajectory of x and the rollout's outputs with their Jacobians over x.
pub struct NlpPoint<'a> {
    pub problem: &'a Problem,
    pub v: &'a [f64],
    pub traj: &'a Trajectory,
    pub out: &'a Outputs,
    /// Whether the rate limits are part of this NLP.
    pub rates: bool,
}

impl NlpPoint<'_> {
    /// The number of decision variables x (v also holds the extra ones).
    pub fn dim(&self) -> usize {
        self.problem.dim()
    }

    /// Rows over x as rows over v.
    pub fn wide(&self, m: &DMatrix<f64>) -> DMatrix<f64> {
        m.clone().resize_horizontally(self.v.len(), 0.0)
    }
}

/// What the swarm's fitness at one point sees: the trajectory, the rollout summary and the
/// fitness terms computed from them.
pub struct SwarmPoint<'a> {
    pub problem: &'a Problem,
    pub traj: &'a Trajectory,
    pub summary: &'a Summary,
    pub terms: &'a Terms,
}

/// What a feasibility check at one point sees: the trajectory and the rollout's summary.
pub struct CheckPoint<'a> {
    pub problem: &'a Problem,
    pub traj: &'a Trajectory,
    pub summary: &'a Summary,
}

/// One condition of a planning problem.
pub trait Block: Sync {
    /// Whether the problem holds this condition.
    fn applies(&self, problem: &Problem) -> bool;
    /// Its NLP rows at a point: equalities (= 0) and inequalities (≥ 0).
    fn rows(&self, at: &NlpPoint, eq: &mut Rows, ineq: &mut Rows) -> Result<()>;
    /// Adds its penalty to the swarm's fitness.
    fn penalty(&self, at: &SwarmPoint, fitness: &mut f64);
    /// Fills its fields of the feasibility report.
    fn report(&self, at: &CheckPoint, feasibility: &mut Feasibility) -> Result<()>;
}

/// Every block, in the order problems hold them.
const BLOCKS: [&dyn Block; 5] = [
    &rates::Rates,
    &pose::Pose,
    &rotation::Rotation,
    &clearance::Clearance,
    &torque::Torque,
];

impl Problem {
    /// The blocks this problem holds, in order.
    pub fn blocks(&self) -> impl Iterator<Item = &'static dyn Block> + '_ {
        BLOCKS.into_iter().filter(|b| b.applies(self))
    }
}
