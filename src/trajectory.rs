//! Sine-of-polynomial joint trajectories (eq 18–24 and the well-posed `joint` family).
//!
//! Every family writes θ_i(t) = α_i1 sin(u_i(t)) + α_i2 with α_i1 = (θmax − θmin)/2 and
//! α_i2 = (θmax + θmin)/2 (eq 19), so the joint limits (eq 17) hold by construction, and
//! u_i(τ), τ = t/t_f, is a polynomial with u̇ = ü = 0 at both ends (eq 16).
use crate::error::{Error, Result};
use crate::robot::Robot;

/// The quintic blend s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ and its derivatives of order 1 to 4.
#[inline(always)]
fn blend(tau: f64) -> [f64; 5] {
    let t2 = tau * tau;
    let t3 = t2 * tau;
    [
        t3 * (10.0 + tau * (-15.0 + 6.0 * tau)),
        30.0 * t2 * (1.0 - tau) * (1.0 - tau),
        60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau),
        60.0 * (1.0 - 6.0 * tau * (1.0 - tau)),
        360.0 * (2.0 * tau - 1.0),
    ]
}

/// The bump g(τ) = 64 τ³(1−τ)³ = 64 w³, w = τ(1−τ), that every shape function carries, and
/// its derivatives of order 1 to 4 (with w' = 1 − 2τ, w'' = −2).
#[inline(always)]
fn bump(tau: f64) -> [f64; 5] {
    let w = tau * (1.0 - tau);
    let dw = 1.0 - 2.0 * tau;
    [
        64.0 * w * w * w,
        64.0 * 3.0 * w * w * dw,
        64.0 * (6.0 * w * dw * dw - 6.0 * w * w),
        384.0 * dw * (dw * dw - 6.0 * w),
        4608.0 * (w - dw * dw),
    ]
}

/// Shape functions b_k(τ) = 64 τ³(1−τ)³(2τ−1)^{k−1} of the `joint` family, k = 1..K, with
/// their first two derivatives, written into `out` as (b, b', b'') per k.
#[inline(always)]
fn shapes(tau: f64, out: &mut [(f64, f64, f64)]) {
    let [g, dg, ddg, ..] = bump(tau);
    let x = 2.0 * tau - 1.0;
    // h = x^m, h' = 2 m x^{m−1}, h'' = 4 m (m−1) x^{m−2}
    let (mut h, mut hm1, mut hm2) = (1.0, 0.0, 0.0); // x^m, x^{m-1}, x^{m-2}
    for (m, o) in out.iter_mut().enumerate() {
        let mf = m as f64;
        let dh = 2.0 * mf * hm1;
        let ddh = 4.0 * mf * (mf - 1.0) * hm2;
        *o = (g * h, dg * h + g * dh, ddg * h + 2.0 * dg * dh + g * ddh);
        hm2 = hm1;
        hm1 = h;
        h *= x;
    }
}

/// Which polynomial u_i(τ) the trajectory follows; both may add shape terms
/// Σ_k c_ik b_k(τ), b_k(τ) = 64 τ³(1−τ)³(2τ−1)^{k−1}, which vanish with their first two
/// derivatives at both ends.
#[derive(Clone, Debug, PartialEq)]
pub enum Family {
    /// Eq 20–24: u_i = β_i0 + Δ_i s(τ), Δ_i = β_i5 t_f⁵ / 6; the final angles follow from β.
    Paper { beta: Vec<f64> },
    /// Point to point: u_i = u_i0 + (u_if − u_i0) s(τ) + shape terms; θ(t_f) = θ_f exactly
    /// for any c.
    Joint { thetaf: Vec<f64> },
}

/// A joint trajectory over [0, t_f]. Before 0 it holds θ0, after t_f its final angles, at rest.
#[derive(Clone, Debug)]
pub struct Trajectory {
    pub theta0: Vec<f64>,
    pub tf: f64,
    pub family: Family,
    /// Shape coefficients c, n × K row-major (K may be 0).
    pub coeffs: Vec<f64>,
    pub k: usize,
    alpha1: Vec<f64>,
    alpha2: Vec<f64>,
    u0: Vec<f64>,
    /// Total change of u_i along the blend: Δ_i (paper) or u_if − u_i0 (joint).
    du: Vec<f64>,
}

fn check_len(field: &str, v: &[f64], n: usize) -> Result<()> {
    if v.len() != n {
        return Err(Error::invalid(
            field,
            format!("needs {n} values (one per joint), got {}", v.len()),
        ));
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(Error::invalid(format!("{field}[{i}]"), "must be finite"));
    }
    Ok(())
}

fn check_coeffs(coeffs: &[f64], n: usize, k: usize) -> Result<()> {
    if coeffs.len() != n * k {
        return Err(Error::invalid(
            "coeffs",
            format!(
                "needs shape ({n}, K), got {} values for K = {k}",
                coeffs.len()
            ),
        ));
    }
    if let Some(i) = coeffs.iter().position(|x| !x.is_finite()) {
        return Err(Error::invalid(
            format!("coeffs[{}, {}]", i / k.max(1), i % k.max(1)),
            "must be finite",
        ));
    }
    Ok(())
}

/// u = asin((θ − α2)/α1), the start (or end) of the sine argument; θ must be within limits.
fn sine_argument(robot: &Robot, field: &str, theta: &[f64]) -> Result<Vec<f64>> {
    let (lo, hi) = (robot.lower_limits(), robot.upper_limits());
    theta
        .iter()
        .enumerate()
        .map(|(i, &th)| {
            if th < lo[i] || th > hi[i] {
                return Err(Error::invalid(
                    format!("{field}[{i}]"),
                    format!(
                        "{th} rad is outside joint {}'s limits [{}, {}]",
                        i + 1,
                        lo[i],
                        hi[i]
                    ),
                ));
            }
            let a1 = (hi[i] - lo[i]) / 2.0;
            let a2 = (hi[i] + lo[i]) / 2.0;
            Ok(((th - a2) / a1).clamp(-1.0, 1.0).asin())
        })
        .collect()
}

impl Trajectory {
    fn base(robot: &Robot, theta0: &[f64], tf: f64) -> Result<(Vec<f64>, Vec<f64>, Vec<f64>)> {
        let n = robot.dof();
        check_len("theta0", theta0, n)?;
        if !(tf.is_finite() && tf > 0.0) {
            return Err(Error::invalid(
                "tf",
                format!("must be positive and finite, got {tf}"),
            ));
        }
        let (lo, hi) = (robot.lower_limits(), robot.upper_limits());
        let alpha1 = (0..n).map(|i| (hi[i] - lo[i]) / 2.0).collect();
        let alpha2 = (0..n).map(|i| (hi[i] + lo[i]) / 2.0).collect();
        let u0 = sine_argument(robot, "theta0", theta0)?;
        Ok((alpha1, alpha2, u0))
    }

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
        let du = beta.iter().map(|b| b * tf.powi(5) / 6.0).collect();
        Ok(Trajectory {
            theta0: theta0.to_vec(),
            tf,
            family: Family::Paper {
                beta: beta.to_vec(),
            },
            coeffs: coeffs.to_vec(),
            k,
            alpha1,
            alpha2,
            u0,
            du,
        })
    }

    /// The point-to-point family: fixed θ0 and θf, `coeffs` n × K row-major (K >= 0).
    pub fn joint(
        robot: &Robot,
        theta0: &[f64],
        thetaf: &[f64],
        coeffs: &[f64],
        k: usize,
        tf: f64,
    ) -> Result<Trajectory> {
        let n = robot.dof();
        let (alpha1, alpha2, u0) = Self::base(robot, theta0, tf)?;
        check_len("thetaf", thetaf, n)?;
        let uf = sine_argument(robot, "thetaf", thetaf)?;
        check_coeffs(coeffs, n, k)?;
        let du = (0..n).map(|i| uf[i] - u0[i]).collect();
        Ok(Trajectory {
            theta0: theta0.to_vec(),
            tf,
            family: Family::Joint {
                thetaf: thetaf.to_vec(),
            },
            coeffs: coeffs.to_vec(),
            k,
            alpha1,
            alpha2,
            u0,
            du,
        })
    }

    pub fn dof(&self) -> usize {
        self.theta0.len()
    }

    /// θ(t_f): for the paper family fixed by β (so eq 15 cannot also be imposed).
    pub fn final_angles(&self) -> Vec<f64> {
        let n = self.dof();
        let (mut q, mut dq, mut ddq) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        self.evaluate(self.tf, &mut q, &mut dq, &mut ddq);
        q
    }

    /// θ, θ̇, θ̈ at time t, in closed form, into the given slices (length n).
    #[inline]
    pub fn evaluate(&self, t: f64, q: &mut [f64], dq: &mut [f64], ddq: &mut [f64]) {
        let inside = (0.0..=self.tf).contains(&t);
        let tau = (t / self.tf).clamp(0.0, 1.0);
        let [s, ds, dds, ..] = blend(tau);
        let inv = 1.0 / self.tf;
        let mut b = [(0.0, 0.0, 0.0); 8];
        let (coeffs, k) = (&self.coeffs[..], self.k);
        let mut heap = Vec::new();
        let shape: &mut [(f64, f64, f64)] = if k <= b.len() {
            &mut b[..k]
        } else {
            heap.resize(k, (0.0, 0.0, 0.0));
            &mut heap[..]
        };
        if k > 0 {
            shapes(tau, shape);
        }
        for i in 0..self.dof() {
            let mut u = self.u0[i] + self.du[i] * s;
            let mut du = self.du[i] * ds;
            let mut ddu = self.du[i] * dds;
            for (c, (bv, db, ddb)) in coeffs[i * k..(i + 1) * k].iter().zip(shape.iter()) {
                u += c * bv;
                du += c * db;
                ddu += c * ddb;
            }
            let (du, ddu) = if inside {
                (du * inv, ddu * inv * inv)
            } else {
                (0.0, 0.0)
            };
            let (su, cu) = u.sin_cos();
            let a1 = self.alpha1[i];
            q[i] = a1 * su + self.alpha2[i];
            dq[i] = a1 * cu * du;
            ddq[i] = a1 * (cu * ddu - su * du * du);
        }
    }

    /// Largest |θ̇_i| and |θ̈_i| over [0, t_f], sampled on `samples` + 1 evenly spaced times.
    pub fn peak_rates(&self, samples: usize) -> (Vec<f64>, Vec<f64>) {
        let n = self.dof();
        let (mut q, mut dq, mut ddq) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let (mut vmax, mut amax) = (vec![0.0f64; n], vec![0.0f64; n]);
        let samples = samples.max(1);
        for s in 0..=samples {
            let t = self.tf * s as f64 / samples as f64;
            self.evaluate(t, &mut q, &mut dq, &mut ddq);
            for i in 0..n {
                vmax[i] = vmax[i].max(dq[i].abs());
                amax[i] = amax[i].max(ddq[i].abs());
            }
        }
        (vmax, amax)
    }
}
