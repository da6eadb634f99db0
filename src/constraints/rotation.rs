//! The base rotation over the motion: what the objective minimises about it, the final
//! rotation held and the largest rotation allowed ([`crate::disturbance`]).
//!
//! - NLP objective ([`objective`]): `final`, ½‖δq_b‖², the base attitude error of eq 4;
//!   `peak`, ½z² over an epigraph variable z appended to x; `integral`, ½ Σ_k w_k ‖Log Q(t_k)‖²
//!   (trapezoid weights: ½∫₀¹ φ² dτ).
//! - NLP rows: for `peak` and `integral`, the final rotation φ(t_f) ≤ ρ, as the equality
//!   vec Q(t_f) = 0 when ρ < [`FINAL_EQUALITY_BELOW`], else as 1 − ‖vec Q(t_f)‖²/sin²(ρ/2) ≥ 0;
//!   for `peak`, z − φ(t_k) ≥ 0 at every rollout node; with a max rotation m, 1 − φ(t_k)/m ≥ 0
//!   at every node (for `peak`, the bound z ≤ m).
//! - Swarm: `weights.path` times the objective's whole-motion measure (the node peak, or
//!   √∫₀¹φ²dτ), and `weights.attitude` times the node peak's excess over the max rotation.
//! - Report: the final rotation's excess over the one held, and the node peak's over the max.
use nalgebra::{DMatrix, Quaternion};

use super::{Block, CheckPoint, NlpPoint, Rows, SwarmPoint};
use crate::disturbance::{self, Objective, FINAL_EQUALITY_BELOW};
use crate::error::Result;
use crate::local::Feasibility;
use crate::problem::Problem;

pub struct Rotation;

/// The node rotations φ_k and their gradients (1 × nv).
fn node_phi<'a>(at: &'a NlpPoint) -> impl Iterator<Item = (f64, DMatrix<f64>)> + 'a {
    let dim = at.dim();
    at.out.nodes.iter().map(move |(q, j)| {
        let g = j.tr_mul(&disturbance::rotation_gradient(q));
        (
            disturbance::rotation(q),
            at.wide(&DMatrix::from_row_slice(1, dim, g.as_slice())),
        )
    })
}

/// The NLP objective's residuals r (f = ½‖r‖²) and their Jacobian over v.
pub fn objective(at: &NlpPoint) -> (Vec<f64>, DMatrix<f64>) {
    let (dim, nv) = (at.dim(), at.v.len());
    let (qf, jqf) = &at.out.attitude_error;
    match at.problem.disturbance.objective {
        Objective::Final => (qf.as_slice().to_vec(), at.wide(jqf)),
        Objective::Peak => {
            let mut jr = DMatrix::zeros(1, nv);
            jr[(0, dim)] = 1.0;
            (vec![at.v[dim]], jr)
        }
        Objective::Integral => integral_residuals(&at.out.nodes, dim, nv),
    }
}

/// Residuals r_k = √w_k Log Q_k of the node attitudes (trapezoid weights w_k), so
/// ½‖r‖² = ½ Σ_k w_k φ_k² ≈ ½ ∫₀¹ φ² dτ, and their Jacobian (rows × nv).
fn integral_residuals(
    nodes: &[(Quaternion<f64>, DMatrix<f64>)],
    dim: usize,
    nv: usize,
) -> (Vec<f64>, DMatrix<f64>) {
    let steps = nodes.len();
    let mut r = Vec::with_capacity(3 * steps);
    let mut jr = DMatrix::zeros(3 * steps, nv);
    for (k, (q, j)) in nodes.iter().enumerate() {
        let sw = disturbance::trapezoid_weight(k + 1, steps).sqrt();
        let (lv, jinv) = disturbance::rotation_vector(q);
        r.extend((lv * sw).iter());
        jr.view_mut((3 * k, 0), (3, dim))
            .copy_from(&(jinv * j * sw));
    }
    (r, jr)
}

impl Block for Rotation {
    fn applies(&self, _: &Problem) -> bool {
        true
    }

    fn rows(&self, at: &NlpPoint, eq: &mut Rows, ineq: &mut Rows) -> Result<()> {
        let d = at.problem.disturbance;
        let dim = at.dim();
        let (qf, jqf) = &at.out.attitude_error;
        if d.holds_final() {
            if d.final_rotation < FINAL_EQUALITY_BELOW {
                eq.push(qf.iter().copied(), at.wide(jqf));
            } else {
                let s2 = (d.final_rotation / 2.0).sin().powi(2);
                let g = jqf.tr_mul(qf) * (-2.0 / s2);
                ineq.push(
                    [1.0 - qf.norm_squared() / s2],
                    at.wide(&DMatrix::from_row_slice(1, dim, g.as_slice())),
                );
            }
        }
        if d.objective == Objective::Peak {
            let z = at.v[dim];
            for (phi, mut g) in node_phi(at) {
                g *= -1.0;
                g[(0, dim)] = 1.0;
                ineq.push([z - phi], g);
            }
        } else if let Some(m) = d.max_rotation {
            for (phi, g) in node_phi(at) {
                ineq.push([1.0 - phi / m], g / -m);
            }
        }
        Ok(())
    }

    fn penalty(&self, at: &SwarmPoint, fitness: &mut f64) {
        let (p, path) = (at.problem, &at.summary.path);
        *fitness += p.weights.path
            * match p.disturbance.objective {
                Objective::Final => 0.0,
                Objective::Peak => path.peak,
                Objective::Integral => path.integral.sqrt(),
            };
        // A held limit the swarm should respect: its excess, weighed like the attitude.
        if let Some(m) = p.disturbance.max_rotation {
            *fitness += p.weights.attitude * (path.peak - m).max(0.0);
        }
    }

    fn report(&self, at: &CheckPoint, f: &mut Feasibility) -> Result<()> {
        let d = &at.problem.disturbance;
        let run = at.summary;
        f.final_rotation = if d.holds_final() {
            (disturbance::rotation(&run.state.quat) - d.final_rotation).max(0.0)
        } else {
            0.0
        };
        f.max_rotation = d.max_rotation.map_or(0.0, |m| (run.path.peak - m).max(0.0));
        Ok(())
    }
}
