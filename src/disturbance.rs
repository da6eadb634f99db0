//! The base's disturbance over the whole motion (beyond the paper, whose eq 4 measures the
//! end of the motion only).
//!
//! The base rotation angle φ(t) = 2·atan2(‖vec Q(t)‖, |η(t)|) against the start attitude,
//! its peak φ_max = max_t φ(t) and its integral ∫₀¹ φ(τ)² dτ over normalised time τ = t/t_f.
//! With zero momentum the base rate is linear in θ̇, so all three depend on the geometric
//! path only: invariant under t_f and under any retiming (DESIGN §5).
//!
//! On a rollout they are taken at its nodes, the ends of its steps τ_k = k/S (k = 0..S; φ(0)
//! = 0): the peak as the largest node value, the integral by the trapezoid rule. Their
//! derivatives follow from the right tangent δφ of the node attitudes (Q' = Q ⊗ Exp(δφ),
//! [`crate::sensitivity`]): dφ = âᵀ δφ with â the rotation axis, and
//! d Log(Q) = J_r⁻¹(Log Q) δφ for the rotation vector.
use nalgebra::{Matrix3, Quaternion, Vector3};

use crate::error::{Error, Result};
use crate::quat;

/// What the planner minimises about the base.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Objective {
    /// ½‖δq_b(t_f)‖², the base attitude the motion leaves (the paper's eq 4).
    Final,
    /// φ_max = max_t φ(t), with φ(t_f) held within the final rotation.
    Peak,
    /// ∫₀¹ φ(τ)² dτ, with φ(t_f) held within the final rotation.
    Integral,
}

impl Objective {
    pub fn parse(name: &str) -> Result<Objective> {
        match name {
            "final" => Ok(Objective::Final),
            "peak" => Ok(Objective::Peak),
            "integral" => Ok(Objective::Integral),
            other => Err(Error::invalid(
                "objective",
                format!("unknown objective {other:?}; use \"final\", \"peak\" or \"integral\""),
            )),
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            Objective::Final => "final",
            Objective::Peak => "peak",
            Objective::Integral => "integral",
        }
    }
}

/// Final rotation (rad) the `peak` and `integral` objectives hold by default: 1e-4°.
pub const DEFAULT_FINAL_ROTATION: f64 = 1e-4 * std::f64::consts::PI / 180.0;

/// Below this final rotation (rad) the planner holds the final attitude as the equality
/// vec Q(t_f) = 0, which its solver meets at a quadratic rate, instead of the ball
/// ‖vec Q(t_f)‖ ≤ sin(ρ/2): the difference in the feasible set is below 1e-3 rad.
pub const FINAL_EQUALITY_BELOW: f64 = 1e-3;

/// Rotation constraints hold when exceeded by at most this (rad).
pub const ROTATION_TOLERANCE: f64 = 1e-9;

/// The base-disturbance part of a planning problem: what is minimised and what is held.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Disturbance {
    pub objective: Objective,
    /// Largest base rotation (rad) left at t_f (`peak`, `integral`).
    pub final_rotation: f64,
    /// Largest base rotation (rad) at any node of the motion, for every objective.
    pub max_rotation: Option<f64>,
}

impl Default for Disturbance {
    fn default() -> Self {
        Disturbance {
            objective: Objective::Final,
            final_rotation: DEFAULT_FINAL_ROTATION,
            max_rotation: None,
        }
    }
}

impl Disturbance {
    /// Checks the limits: finite, within [0, π], and max_rotation above final_rotation.
    pub fn validate(&self) -> Result<()> {
        let pi = std::f64::consts::PI;
        let deg = |v: f64| crate::error::round_apart(v.to_degrees(), &[0.0, 180.0]);
        let f = self.final_rotation;
        if !(f.is_finite() && (0.0..=pi).contains(&f)) {
            return Err(Error::invalid(
                "final_rotation",
                format!("must be from 0 to 180 degrees, got {}", deg(f)),
            ));
        }
        if let Some(m) = self.max_rotation {
            if !(m.is_finite() && m > 0.0 && m <= pi) {
                return Err(Error::invalid(
                    "max_rotation",
                    format!("must be above 0 and at most 180 degrees, got {}", deg(m)),
                ));
            }
            if self.objective != Objective::Final && m < f {
                let (fd, md) = crate::error::round_both(f.to_degrees(), m.to_degrees());
                return Err(Error::invalid(
                    "max_rotation",
                    format!("must be at least final_rotation ({fd} degrees), got {md}"),
                ));
            }
        }
        Ok(())
    }

    /// Whether φ(t_f) is held (within `final_rotation`).
    pub fn holds_final(&self) -> bool {
        self.objective != Objective::Final
    }
}

/// The base rotation angle φ ∈ [0, π] of attitude `q` against the identity.
pub fn rotation(q: &Quaternion<f64>) -> f64 {
    quat::rotation_angle(&Quaternion::identity(), q)
}

/// dφ/dδφ for Q' = Q ⊗ Exp(δφ): the unit rotation axis â (η ≥ 0 side); zero at φ = 0,
/// where φ has no derivative (a subgradient).
pub fn rotation_gradient(q: &Quaternion<f64>) -> Vector3<f64> {
    let v = q.imag();
    let s = v.norm();
    if s == 0.0 {
        return Vector3::zeros();
    }
    v * (q.w.signum() / s)
}

/// The rotation vector Log(Q) (angle φ ∈ [0, π] times the axis) and its derivative
/// J_r⁻¹(Log Q) with respect to the right tangent δφ.
pub fn rotation_vector(q: &Quaternion<f64>) -> (Vector3<f64>, Matrix3<f64>) {
    let phi = rotation(q);
    let v = rotation_gradient(q) * phi;
    (v, quat::right_jacobian_inverse(&v))
}

/// Trapezoid weight of node k of S steps on [0, 1].
pub fn trapezoid_weight(k: usize, steps: usize) -> f64 {
    let h = 1.0 / steps as f64;
    if k == 0 || k == steps {
        h / 2.0
    } else {
        h
    }
}

/// The whole-motion measures of a rollout, accumulated node by node.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PathMeasures {
    /// Largest node rotation (rad) and the node index where it is reached.
    pub peak: f64,
    pub peak_node: usize,
    /// Σ_k w_k φ_k², the trapezoid rule for ∫₀¹ φ² dτ.
    pub integral: f64,
}

impl PathMeasures {
    /// Adds node `k` of `steps` at attitude `q`.
    pub fn add(&mut self, k: usize, steps: usize, q: &Quaternion<f64>) {
        let phi = rotation(q);
        if phi > self.peak {
            self.peak = phi;
            self.peak_node = k;
        }
        self.integral += trapezoid_weight(k, steps) * phi * phi;
    }
}

/// The peak of φ over a recorded rollout (times `t`, attitudes `quat`), refined between
/// samples by the parabola through the largest sample and its neighbours: (angle, time).
pub fn recorded_peak(t: &[f64], quat: &[Quaternion<f64>]) -> (f64, f64) {
    let phi: Vec<f64> = quat.iter().map(rotation).collect();
    let Some(i) = (0..phi.len()).max_by(|&a, &b| phi[a].total_cmp(&phi[b])) else {
        return (0.0, 0.0);
    };
    if i == 0 || i + 1 == phi.len() {
        return (phi[i], t[i]);
    }
    // Uniform samples: vertex of the parabola through (−1, a), (0, b), (1, c).
    let (a, b, c) = (phi[i - 1], phi[i], phi[i + 1]);
    let den = a - 2.0 * b + c;
    if den >= 0.0 {
        return (b, t[i]);
    }
    let s = (0.5 * (a - c) / den).clamp(-1.0, 1.0);
    let h = t[i + 1] - t[i];
    (b - 0.25 * (a - c) * s, t[i] + s * h)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_derivatives_match_differences() {
        let q = quat::exp_pure(&Vector3::new(0.3, -0.5, 0.4));
        let e = 1e-6;
        for c in 0..3 {
            let mut d = Vector3::zeros();
            d[c] = e;
            let plus = q * quat::exp_pure(&(d * 0.5));
            let minus = q * quat::exp_pure(&(d * -0.5));
            let fd = (rotation(&plus) - rotation(&minus)) / (2.0 * e);
            assert!((fd - rotation_gradient(&q)[c]).abs() < 1e-8, "{c}: {fd}");
            let (vp, _) = rotation_vector(&plus);
            let (vm, _) = rotation_vector(&minus);
            let (_, j) = rotation_vector(&q);
            assert!(((vp - vm) / (2.0 * e) - j.column(c)).norm() < 1e-8, "{c}");
        }
    }

    #[test]
    fn a_parabola_is_refined_to_its_vertex() {
        // φ sampled from a rotation about z of angle 1 − (t − 0.33)², peak 1 at t = 0.33.
        let t: Vec<f64> = (0..=10).map(|i| i as f64 * 0.1).collect();
        let q: Vec<_> = t
            .iter()
            .map(|&s| {
                let a = 1.0 - (s - 0.33) * (s - 0.33);
                quat::exp_pure(&Vector3::new(0.0, 0.0, a * 0.5))
            })
            .collect();
        let (peak, at) = recorded_peak(&t, &q);
        assert!(
            (peak - 1.0).abs() < 1e-12 && (at - 0.33).abs() < 1e-12,
            "{peak} {at}"
        );
    }
}
