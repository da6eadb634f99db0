//! The point-to-point (`joint`) family, u_i = u_i0 + (u_if − u_i0) s(τ) + Σ_k c_ik b_k(τ) with
//! u_if = asin((θf_i − α_i2)/α_i1), so θ(t_f) = θf exactly for any c, and the shape terms
//! b_k(τ) = 64 τ³(1−τ)³(2τ−1)^{k−1} (DESIGN §2), which vanish with their first two
//! derivatives at both ends (the paper family may add them too).
use super::{
    blend, check_coeffs, check_len, sine_argument, Family, Shape, Trajectory, MAX_SHAPE_TERMS,
};
use crate::error::Result;
use crate::robot::Robot;

/// The bump g(τ) = 64 τ³(1−τ)³ = 64 w³, w = τ(1−τ), that every shape function carries, and
/// its derivatives of order 1 to 4 (with w' = 1 − 2τ, w'' = −2).
#[inline(always)]
pub(super) fn bump(tau: f64) -> [f64; 5] {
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
pub(super) fn shapes(tau: f64, out: &mut [(f64, f64, f64)]) {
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

/// max |b_k(τ)| and max |b_k'(τ)| over τ ∈ [0, 1] of every shape function k = 1..64 (index
/// k − 1): dense samples refined by the parabola through the largest and its neighbours.
/// b_1 peaks at 1 (τ = ½) with the rate 3.4346; the higher terms are smaller and slower, so
/// a box sized from b_1 is too narrow for them.
pub fn shape_extrema() -> &'static [[f64; 2]; MAX_SHAPE_TERMS] {
    static EXTREMA: std::sync::OnceLock<[[f64; 2]; MAX_SHAPE_TERMS]> = std::sync::OnceLock::new();
    EXTREMA.get_or_init(|| {
        const SAMPLES: usize = 20_000;
        let mut values = vec![[(0.0, 0.0, 0.0); MAX_SHAPE_TERMS]; SAMPLES + 1];
        for (i, v) in values.iter_mut().enumerate() {
            shapes(i as f64 / SAMPLES as f64, v);
        }
        let mut out = [[0.0; 2]; MAX_SHAPE_TERMS];
        for (k, o) in out.iter_mut().enumerate() {
            for (d, slot) in o.iter_mut().enumerate() {
                let f = |i: usize| {
                    let t = values[i][k];
                    if d == 0 {
                        t.0.abs()
                    } else {
                        t.1.abs()
                    }
                };
                let m = (0..=SAMPLES)
                    .max_by(|&a, &b| f(a).total_cmp(&f(b)))
                    .unwrap_or(0);
                *slot = if m == 0 || m == SAMPLES {
                    f(m)
                } else {
                    // Vertex of the parabola through (−1, a), (0, b), (1, c).
                    let (a, b, c) = (f(m - 1), f(m), f(m + 1));
                    let den = a - 2.0 * b + c;
                    if den < 0.0 {
                        b - (a - c) * (a - c) / (8.0 * den)
                    } else {
                        b
                    }
                };
            }
        }
        out
    })
}

impl Trajectory {
    /// The point-to-point family: fixed θ0 and θf, `coeffs` n × K row-major (K >= 0).
    pub fn joint(
        robot: &Robot,
        theta0: &[f64],
        thetaf: &[f64],
        coeffs: &[f64],
        k: usize,
        tf: f64,
    ) -> Result<Trajectory> {
        Self::point_to_point(robot, theta0, thetaf, coeffs, k, Shape::Monomial, tf)
    }

    /// The point-to-point family with `k` shape coefficients per joint of either shape (the
    /// monomials here, the B-splines of [`Trajectory::spline`]).
    pub(super) fn point_to_point(
        robot: &Robot,
        theta0: &[f64],
        thetaf: &[f64],
        coeffs: &[f64],
        k: usize,
        shape: Shape,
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
            shape,
            alpha1,
            alpha2,
            u0,
            du,
        })
    }

    /// u_i and its τ-derivatives of order 1 to 4 at τ (for the spline shape, its B-splines'
    /// derivatives, [`super::spline`]). The monomial shape part is g(τ) P(2τ − 1) with
    /// the bump g and P(x) = Σ_k c_ik x^{k−1}: Horner's scheme run for five orders at once
    /// gives P's Taylor coefficients at x (stable for |x| ≤ 1 at any K), and the Leibniz rule
    /// the derivatives of the product.
    #[inline]
    pub(super) fn sine_argument_derivatives(&self, i: usize, tau: f64) -> [f64; 5] {
        let s = blend(tau);
        let du = self.du[i];
        let mut u = [
            self.u0[i] + du * s[0],
            du * s[1],
            du * s[2],
            du * s[3],
            du * s[4],
        ];
        let c = &self.coeffs[i * self.k..(i + 1) * self.k];
        if let Shape::Spline { segments } = self.shape {
            // Σ_j c_ij N_j^(o)(τ) over the six B-splines nonzero at τ.
            let (first, b) = super::spline::basis(segments, tau, 4);
            for (r, j) in super::spline::kept(segments, first) {
                for (uo, bo) in u.iter_mut().zip(&b) {
                    *uo += c[j] * bo[r];
                }
            }
            return u;
        }
        if !c.is_empty() {
            let x = 2.0 * tau - 1.0;
            let mut p = [0.0; 5];
            for &ck in c.iter().rev() {
                p[4] = p[4] * x + p[3];
                p[3] = p[3] * x + p[2];
                p[2] = p[2] * x + p[1];
                p[1] = p[1] * x + p[0];
                p[0] = p[0] * x + ck;
            }
            // d^j/dτ^j P(2τ − 1) = 2^j j! p_j
            let h = [p[0], 2.0 * p[1], 8.0 * p[2], 48.0 * p[3], 384.0 * p[4]];
            let g = bump(tau);
            u[0] += g[0] * h[0];
            u[1] += g[0] * h[1] + g[1] * h[0];
            u[2] += g[0] * h[2] + 2.0 * g[1] * h[1] + g[2] * h[0];
            u[3] += g[0] * h[3] + 3.0 * (g[1] * h[2] + g[2] * h[1]) + g[3] * h[0];
            u[4] +=
                g[0] * h[4] + 4.0 * (g[1] * h[3] + g[3] * h[1]) + 6.0 * g[2] * h[2] + g[4] * h[0];
        }
        u
    }
}
