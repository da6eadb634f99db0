//! The paper's family (eq 20–24): u_i = β_i0 + Δ_i s(τ) with Δ_i = β_i5 t_f⁵ / 6, one β_i5 per
//! joint, and β_i0 = asin((θ_i0 − α_i2)/α_i1); β fixes the final angles, so eq 15 cannot also
//! be imposed. Shape terms may be added ([`super::sine`]).
use super::{check_coeffs, check_len, Family, Shape, Trajectory, MAX_SWEEP};
use crate::error::{Error, Result};
use crate::robot::Robot;

/// ∂Δ_i/∂β_i = t_f⁵/6 of the paper family (eq 24: Δ_i = β_i5 t_f⁵ / 6).
pub(super) fn sweep_per_beta(tf: f64) -> f64 {
    tf.powi(5) / 6.0
}

impl Trajectory {
    /// Eq 20–24: the paper's family, one β_i5 per joint (rad/s⁵).
    pub fn paper(robot: &Robot, theta0: &[f64], beta: &[f64], tf: f64) -> Result<Trajectory> {
        Self::paper_shaped(robot, theta0, beta, &[], 0, tf)
    }

    /// The paper's family with K shape terms per joint added (`coeffs` n × K row-major).
    pub fn paper_shaped(
        robot: &Robot,
        theta0: &[f64],
        beta: &[f64],
        coeffs: &[f64],
        k: usize,
        tf: f64,
    ) -> Result<Trajectory> {
        let (alpha1, alpha2, u0) = Self::base(robot, theta0, tf)?;
        check_len("beta", beta, robot.dof())?;
        check_coeffs(coeffs, robot.dof(), k)?;
        let du: Vec<f64> = beta.iter().map(|b| b * sweep_per_beta(tf)).collect();
        if let Some(i) = du.iter().position(|d| d.is_nan() || d.abs() > MAX_SWEEP) {
            return Err(Error::invalid(
                format!("beta[{i}]"),
                format!(
                    "the sweep β·t_f⁵/6 = {} · {:e} must be within ±{MAX_SWEEP:e} rad",
                    beta[i],
                    sweep_per_beta(tf)
                ),
            ));
        }
        Ok(Trajectory {
            theta0: theta0.to_vec(),
            tf,
            family: Family::Paper {
                beta: beta.to_vec(),
            },
            coeffs: coeffs.to_vec(),
            k,
            shape: Shape::Monomial,
            alpha1,
            alpha2,
            u0,
            du,
        })
    }
}
