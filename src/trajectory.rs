//! Sine-of-polynomial joint trajectories (eq 18–24 and the well-posed `joint` family).
//!
//! Every family writes θ_i(t) = α_i1 sin(u_i(t)) + α_i2 with α_i1 = (θmax − θmin)/2 and
//! α_i2 = (θmax + θmin)/2 (eq 19), so the joint limits (eq 17) hold by construction, and
//! u_i(τ), τ = t/t_f, is a polynomial with u̇ = ü = 0 at both ends (eq 16).
//!
//! Besides θ, θ̇, θ̈ a trajectory gives the exact peaks of |θ̇_i| and |θ̈_i|
//! ([`Trajectory::rate_peaks`]), the shortest duration of its path within rate limits
//! ([`Trajectory::tf_min`]), and the derivatives of θ_i, θ̇_i, θ̈_i and of the peaks with respect
//! to joint i's parameters ([`Trajectory::joint_sensitivity`], [`Trajectory::peak_gradient`]).
use crate::error::{Error, Result};
use crate::problem::MAX_SHAPE_TERMS;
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
            format!("coeffs[{}][{}]", i / k.max(1), i % k.max(1)),
            "must be finite",
        ));
    }
    if let Some(i) = coeffs.iter().position(|x| x.abs() > MAX_SWEEP) {
        return Err(Error::invalid(
            format!("coeffs[{}][{}]", i / k.max(1), i % k.max(1)),
            format!(
                "must be within ±{MAX_SWEEP:e} rad (beyond it the rates overflow), got {}",
                coeffs[i]
            ),
        ));
    }
    Ok(())
}

/// ∂Δ_i/∂β_i = t_f⁵/6 of the paper family (eq 24: Δ_i = β_i5 t_f⁵ / 6).
fn sweep_per_beta(tf: f64) -> f64 {
    tf.powi(5) / 6.0
}

/// u = asin((θ − α2)/α1), the start (or end) of the sine argument; θ must be within limits.
fn sine_argument(robot: &Robot, field: &str, theta: &[f64]) -> Result<Vec<f64>> {
    let (lo, hi) = (robot.lower_limits(), robot.upper_limits());
    theta
        .iter()
        .enumerate()
        .map(|(i, &th)| {
            if th < lo[i] || th > hi[i] {
                // Rounded, with the digits it takes to show th on its side of the limit.
                use crate::error::{digits_apart, round};
                let (l, h) = (lo[i], hi[i]);
                let k = digits_apart(th, &[l, h]);
                let (dl, dh, dt) = (l.to_degrees(), h.to_degrees(), th.to_degrees());
                let kd = digits_apart(dt, &[dl, dh]);
                return Err(Error::invalid(
                    format!("{field}[{i}]"),
                    format!(
                        "{} rad ({}°) is outside joint {}'s limits [{}, {}] rad ([{}°, {}°])",
                        round(th, k),
                        round(dt, kd),
                        i + 1,
                        round(l, k),
                        round(h, k),
                        round(dl, kd),
                        round(dh, kd),
                    ),
                ));
            }
            let a1 = (hi[i] - lo[i]) / 2.0;
            let a2 = (hi[i] + lo[i]) / 2.0;
            Ok(((th - a2) / a1).clamp(-1.0, 1.0).asin())
        })
        .collect()
}

/// The largest sweep of a sine argument (rad) and shape coefficient a trajectory may have:
/// far beyond any useful path (the default boxes stay within 6π), and small enough that
/// the rates and their squares stay finite for every allowed duration.
pub const MAX_SWEEP: f64 = 1e6;

/// The durations (s) a trajectory may have.
pub const TF_MIN: f64 = 1e-6;
pub const TF_MAX: f64 = 1e9;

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
        // Outside this range the rates (∝ 1/t_f, 1/t_f²) or the paper family's sweep
        // (∝ t_f⁵) are no longer finite numbers.
        if !(TF_MIN..=TF_MAX).contains(&tf) {
            return Err(Error::invalid(
                "tf",
                format!("must be from {TF_MIN:e} to {TF_MAX:e} s, got {tf:e}"),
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
        self.jet(tau, 1.0 / self.tf, inside, q, dq, ddq);
    }

    /// The geometric path θ(τ), τ ∈ [0, 1], with its τ-derivatives θ'(τ) and θ''(τ): the same
    /// curve whatever the duration (θ̇ = θ'/t_f, θ̈ = θ''/t_f² for the uniform time law,
    /// θ̇ = θ' ṡ, θ̈ = θ'' ṡ² + θ' s̈ for any other, [`crate::retime`]). τ is clamped to [0, 1].
    #[inline]
    pub fn path_point(&self, tau: f64, q: &mut [f64], d1: &mut [f64], d2: &mut [f64]) {
        self.jet(tau.clamp(0.0, 1.0), 1.0, true, q, d1, d2);
    }

    /// θ′(τ), θ″(τ) and θ‴(τ) of the path (τ-derivatives, τ clamped to [0, 1]): what the
    /// retiming's check of the limits between grid points interpolates with.
    pub fn path_derivatives(&self, tau: f64, d1: &mut [f64], d2: &mut [f64], d3: &mut [f64]) {
        let tau = tau.clamp(0.0, 1.0);
        for i in 0..self.dof() {
            let p = self.point(i, tau);
            d1[i] = p.d[0];
            d2[i] = p.d[1];
            d3[i] = p.d[2];
        }
    }

    /// θ at τ and its first two derivatives in τ times `inv` and `inv²` (zero unless `inside`).
    #[inline(always)]
    fn jet(
        &self,
        tau: f64,
        inv: f64,
        inside: bool,
        q: &mut [f64],
        dq: &mut [f64],
        ddq: &mut [f64],
    ) {
        let [s, ds, dds, ..] = blend(tau);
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

    /// Largest |θ̇_i| and |θ̈_i| over [0, t_f], sampled on `samples` + 1 evenly spaced times
    /// ([`Self::rate_peaks`] finds them exactly).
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

/// The peak of |x(t)| over [0, t_f] for one joint's velocity or acceleration x.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Peak {
    /// max |x| (rad/s or rad/s²).
    pub value: f64,
    /// Where it is attained (s).
    pub t: f64,
    /// The sign of x there, ±1 (+1 for a joint at rest).
    pub sign: f64,
}

impl Peak {
    fn at(t: f64, x: f64) -> Peak {
        Peak {
            value: x.abs(),
            t,
            sign: if x < 0.0 { -1.0 } else { 1.0 },
        }
    }

    fn keep_larger(&mut self, t: f64, x: f64) {
        if x.abs() > self.value {
            *self = Peak::at(t, x);
        }
    }
}

/// One joint's motion at τ: u', u'' and the τ-derivatives θ', θ'', θ''', θ'''' as `d`.
#[derive(Clone, Copy, Debug)]
struct Point {
    tau: f64,
    du: f64,
    ddu: f64,
    d: [f64; 4],
}

/// For the search of the peak of |θ⁽ʳ⁺¹⁾| (r = 0: velocity, r = 1: acceleration): x =
/// θ⁽ʳ⁺¹⁾, the function f = θ⁽ʳ⁺²⁾ whose roots are searched, and its derivative θ⁽ʳ⁺³⁾.
impl Point {
    fn x(&self, r: usize) -> f64 {
        self.d[r]
    }

    fn f(&self, r: usize) -> f64 {
        self.d[r + 1]
    }

    fn df(&self, r: usize) -> f64 {
        self.d[r + 2]
    }
}

/// Base cells of the peak search per degree of u_i (5 + K), on Chebyshev points in τ, which
/// crowd towards the ends as the roots of polynomials do.
const CELLS_PER_DEGREE: usize = 2;
/// Base cells added to those per degree.
const CELLS_EXTRA: usize = 8;
/// Largest change of u_i across one cell. Once u_i' dominates, θ⁽ʳ⁾ turns sign about every
/// π/2 of u_i, so a cell holds about one root at most of the derivative after the searched one.
const CELL_SWEEP: f64 = std::f64::consts::FRAC_PI_4;
/// Most parts one base cell is cut into for the sweep of u_i.
const MAX_CUTS: usize = 4096;
/// Most halvings of a cell that may hide roots.
const MAX_HALVINGS: u32 = 48;
/// Most brackets one search holds for refining after the grid pass; more are refined at once.
const MAX_BRACKETS: usize = 16;

/// A cell with one root of f: its ends, f there, and a bound on |x| at the root.
#[derive(Clone, Copy, Debug, Default)]
struct Bracket {
    a: f64,
    fa: f64,
    b: f64,
    fb: f64,
    bound: f64,
}

/// One peak search in progress: the best of the ends and the roots refined so far, the largest
/// |x| at the grid points (a lower bound on the peak), and the brackets still to refine.
struct Search {
    peak: Peak,
    floor: f64,
    brackets: [Bracket; MAX_BRACKETS],
    len: usize,
}

impl Search {
    fn new(tau: f64, x: f64) -> Search {
        Search {
            peak: Peak::at(tau, x),
            floor: x.abs(),
            brackets: [Bracket::default(); MAX_BRACKETS],
            len: 0,
        }
    }
}

/// Minimum over t ∈ [0, 1] of the cubic Hermite interpolant with values f0, f1 and slopes
/// m0, m1 (per unit t) at the ends.
fn hermite_min(f0: f64, f1: f64, m0: f64, m1: f64) -> f64 {
    let c2 = 3.0 * (f1 - f0) - 2.0 * m0 - m1;
    let c3 = 2.0 * (f0 - f1) + m0 + m1;
    let at = |t: f64| f0 + t * (m0 + t * (c2 + t * c3));
    let mut lo = f0.min(f1);
    let mut visit = |t: f64| {
        if t > 0.0 && t < 1.0 {
            lo = lo.min(at(t));
        }
    };
    // Roots of H'(t) = qa t² + qb t + qc.
    let (qa, qb, qc) = (3.0 * c3, 2.0 * c2, m0);
    if qa.abs() <= 1e-12 * (qb.abs() + qc.abs()) {
        if qb != 0.0 {
            visit(-qc / qb);
        }
    } else {
        let disc = qb * qb - 4.0 * qa * qc;
        if disc >= 0.0 {
            let q = -0.5 * (qb + disc.sqrt().copysign(qb));
            visit(q / qa);
            if q != 0.0 {
                visit(qc / q);
            }
        }
    }
    lo
}

impl Trajectory {
    /// u_i and its τ-derivatives of order 1 to 4 at τ. The shape part is g(τ) P(2τ − 1) with
    /// the bump g and P(x) = Σ_k c_ik x^{k−1}: Horner's scheme run for five orders at once
    /// gives P's Taylor coefficients at x (stable for |x| ≤ 1 at any K), and the Leibniz rule
    /// the derivatives of the product.
    #[inline]
    fn sine_argument_derivatives(&self, i: usize, tau: f64) -> [f64; 5] {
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

    /// Joint i's τ-derivatives of θ_i = α_i1 sin u_i + α_i2 up to order 4 at τ.
    #[inline]
    fn point(&self, i: usize, tau: f64) -> Point {
        let [u, u1, u2, u3, u4] = self.sine_argument_derivatives(i, tau);
        let (su, cu) = u.sin_cos();
        let a = self.alpha1[i];
        let u1s = u1 * u1;
        Point {
            tau,
            du: u1,
            ddu: u2,
            d: [
                a * cu * u1,
                a * (cu * u2 - su * u1s),
                a * (cu * (u3 - u1s * u1) - 3.0 * su * u1 * u2),
                a * (cu * (u4 - 6.0 * u1s * u2) - su * (4.0 * u1 * u3 + 3.0 * u2 * u2 - u1s * u1s)),
            ],
        }
    }

    /// Joint i's peaks of |θ'_i| and |θ''_i| over τ ∈ [0, 1] (τ-derivatives, `t` in τ).
    ///
    /// The peak of |x| = |θ⁽ʳ⁺¹⁾| is the largest value at the ends and at the roots of
    /// f = θ⁽ʳ⁺²⁾. A base grid of N = CELLS_PER_DEGREE · (5 + K) + CELLS_EXTRA cells on the
    /// Chebyshev points τ_j = sin²(π j / 2N) resolves the polynomial u_i; each base cell is cut
    /// into equal parts so that u_i changes by at most CELL_SWEEP across each, judged from u_i'
    /// and u_i'' at its ends. One grid serves both searches. [`Self::scan`] brackets the roots
    /// in every part, each with a bound on |x| there; after the pass the brackets are refined
    /// from the highest bound down while it exceeds the peak found so far.
    fn joint_peaks(&self, i: usize) -> [Peak; 2] {
        let c = &self.coeffs[i * self.k..(i + 1) * self.k];
        if self.du[i] == 0.0 && c.iter().all(|&c| c == 0.0) {
            // At rest: θ' and θ'' vanish everywhere (and so would the f searched).
            return [Peak::at(0.0, 0.0); 2];
        }
        let cells = CELLS_PER_DEGREE * (5 + self.k) + CELLS_EXTRA;
        let (sd, cd) = (std::f64::consts::FRAC_PI_2 / cells as f64).sin_cos();
        let (mut sj, mut cj) = (0.0f64, 1.0f64);
        let mut a = self.point(i, 0.0);
        let mut searches = [Search::new(0.0, a.x(0)), Search::new(0.0, a.x(1))];
        for j in 1..=cells {
            (sj, cj) = (sj * cd + cj * sd, cj * cd - sj * sd);
            let tb = if j == cells { 1.0 } else { sj * sj };
            let b = self.point(i, tb);
            let h = tb - a.tau;
            let rate = a.du.abs().max(b.du.abs()) + 0.5 * h * a.ddu.abs().max(b.ddu.abs());
            let cuts = ((rate * h / CELL_SWEEP).ceil() as usize).clamp(1, MAX_CUTS);
            let mut prev = a;
            for q in 1..=cuts {
                let cur = if q == cuts {
                    b
                } else {
                    self.point(i, a.tau + h * q as f64 / cuts as f64)
                };
                for (r, search) in searches.iter_mut().enumerate() {
                    search.floor = search.floor.max(cur.x(r).abs());
                    self.scan(i, r, &prev, &cur, 0, search);
                    if cur.f(r) == 0.0 || cur.tau == 1.0 {
                        search.peak.keep_larger(cur.tau, cur.x(r));
                    }
                }
                prev = cur;
            }
            a = b;
        }
        for (r, search) in searches.iter_mut().enumerate() {
            let brackets = &mut search.brackets[..search.len];
            brackets.sort_unstable_by(|p, q| q.bound.total_cmp(&p.bound));
            for bracket in brackets.iter() {
                if bracket.bound <= search.peak.value {
                    break;
                }
                let root = self.refine(i, r, bracket);
                search.peak.keep_larger(root.tau, root.x(r));
            }
        }
        searches.map(|s| s.peak)
    }

    /// Finds the roots of f = θ⁽ʳ⁺²⁾ inside the cell (a, b) for `search`.
    ///
    /// A sign change with |f| falling into the cell from both ends holds one root; f is
    /// monotone there, so |x| at the root is at most |x| + |f| h from either end (bounded with
    /// 2 |f| h for a margin). Unless that is below the largest |x| seen on the grid (then the
    /// root is not the peak), the cell is kept as a bracket for [`Self::refine`]. The cell is halved instead (at most MAX_HALVINGS
    /// times deep) when it may hide more roots: a sign change with |f| rising into the cell
    /// from an end (a hump there), an end where f = 0 (the halving tells its own root from one
    /// beside it) or where f and f' both vanish, or no sign change but a valley of |f| whose
    /// cubic Hermite interpolant dips below half the smaller end value (two close roots, or
    /// none).
    fn scan(&self, i: usize, r: usize, a: &Point, b: &Point, depth: u32, search: &mut Search) {
        let (fa, dfa, fb, dfb) = (a.f(r), a.df(r), b.f(r), b.df(r));
        let h = b.tau - a.tau;
        let crossing = fa != 0.0 && fb != 0.0 && (fa < 0.0) != (fb < 0.0);
        let split = if (fa == 0.0 && dfa == 0.0) || (fb == 0.0 && dfb == 0.0) {
            // f vanishes to second order at an end: the sign beside it is unknown.
            true
        } else {
            // The sign of f just inside the cell at either end.
            let sa = if fa != 0.0 { fa.signum() } else { dfa.signum() };
            let sb = if fb != 0.0 {
                fb.signum()
            } else {
                -dfb.signum()
            };
            if sa != sb {
                !crossing || sa * dfa > 0.0 || sb * dfb < 0.0
            } else {
                sa * dfa < 0.0
                    && sb * dfb > 0.0
                    && hermite_min(sa * fa, sb * fb, sa * dfa * h, sb * dfb * h)
                        < 0.5 * fa.abs().min(fb.abs())
            }
        };
        if split && depth < MAX_HALVINGS {
            let m = self.point(i, a.tau + 0.5 * h);
            search.floor = search.floor.max(m.x(r).abs());
            if m.f(r) == 0.0 {
                search.peak.keep_larger(m.tau, m.x(r));
            }
            self.scan(i, r, a, &m, depth + 1, search);
            self.scan(i, r, &m, b, depth + 1, search);
        } else if crossing {
            let bound = if split {
                f64::INFINITY
            } else {
                (a.x(r).abs() + 2.0 * fa.abs() * h).min(b.x(r).abs() + 2.0 * fb.abs() * h)
            };
            if bound < search.floor {
                return;
            }
            let bracket = Bracket {
                a: a.tau,
                fa,
                b: b.tau,
                fb,
                bound,
            };
            if search.len < MAX_BRACKETS {
                search.brackets[search.len] = bracket;
                search.len += 1;
            } else {
                let root = self.refine(i, r, &bracket);
                search.peak.keep_larger(root.tau, root.x(r));
            }
        }
    }

    /// The root of f = θ⁽ʳ⁺²⁾ in a bracket (f(a) f(b) < 0) to machine precision: Newton steps
    /// with f' = θ⁽ʳ⁺³⁾ from the secant point, and a bisection of the bracket instead whenever
    /// a step would leave it or fails to halve the step before the last.
    fn refine(&self, i: usize, r: usize, bracket: &Bracket) -> Point {
        let Bracket { a, fa, b, fb, .. } = *bracket;
        // f(neg) < 0 < f(pos)
        let (mut neg, mut pos) = if fa < 0.0 { (a, b) } else { (b, a) };
        let mut x = (a + (b - a) * (fa / (fa - fb))).clamp(a, b);
        let (mut step, mut last) = (b - a, b - a);
        loop {
            let p = self.point(i, x);
            let (f, df) = (p.f(r), p.df(r));
            if f == 0.0 {
                return p;
            }
            if f < 0.0 {
                neg = x;
            } else {
                pos = x;
            }
            let newton = f / df;
            if newton.abs() <= 2.0 * f64::EPSILON * x {
                return p;
            }
            let (lo, hi) = (neg.min(pos), neg.max(pos));
            let next = x - newton;
            let next = if (lo..=hi).contains(&next) && 2.0 * newton.abs() <= last.abs() {
                next
            } else {
                0.5 * (lo + hi)
            };
            if hi - lo <= 4.0 * f64::EPSILON * hi {
                return p;
            }
            (last, step) = (step, x - next);
            x = next;
        }
    }

    /// Peaks of |θ̇_i| and |θ̈_i| per joint over [0, t_f], exact: the largest value at the ends
    /// and at the roots of θ̈_i (of θ⃛_i), bracketed on a grid in τ and refined by Newton's
    /// method (see [`Self::joint_peaks`]).
    pub fn rate_peaks(&self) -> (Vec<Peak>, Vec<Peak>) {
        let n = self.dof();
        let inv = 1.0 / self.tf;
        let (mut v, mut a) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for i in 0..n {
            let [pv, pa] = self.joint_peaks(i);
            v.push(Peak {
                value: pv.value * inv,
                t: pv.t * self.tf,
                sign: pv.sign,
            });
            a.push(Peak {
                value: pa.value * inv * inv,
                t: pa.t * self.tf,
                sign: pa.sign,
            });
        }
        (v, a)
    }

    /// The shortest duration at which this path (the same u_i(τ)) keeps the limits:
    /// max_i max(max|θ'_i(τ)| / vmax_i, sqrt(max|θ''_i(τ)| / amax_i)), τ-derivatives, since
    /// retimed to T its peaks are max|θ'_i| / T and max|θ''_i| / T². Infinite limits
    /// contribute 0. In the paper family the same path at T has β_i (t_f / T)⁵.
    pub fn tf_min(&self, vmax: &[f64], amax: &[f64]) -> f64 {
        let n = self.dof();
        assert_eq!(vmax.len(), n, "vmax needs one limit per joint");
        assert_eq!(amax.len(), n, "amax needs one limit per joint");
        let mut tf = 0.0f64;
        for i in 0..n {
            if vmax[i] == f64::INFINITY && amax[i] == f64::INFINITY {
                continue;
            }
            let [pv, pa] = self.joint_peaks(i);
            tf = tf.max(pv.value / vmax[i]).max((pa.value / amax[i]).sqrt());
        }
        tf
    }

    /// ∂Δ_i/∂p_i: t_f⁵/6 for β_i (paper family); for θf_i (joint family) du_if/dθf_i =
    /// 1/(α_i1 cos u_if), cos u_if = sqrt(1 − ((θf_i − α_i2)/α_i1)²), finite strictly inside
    /// the limits.
    fn sweep_per_parameter(&self, i: usize) -> f64 {
        match &self.family {
            Family::Paper { .. } => sweep_per_beta(self.tf),
            Family::Joint { thetaf } => {
                let x = ((thetaf[i] - self.alpha2[i]) / self.alpha1[i]).clamp(-1.0, 1.0);
                1.0 / (self.alpha1[i] * ((1.0 - x) * (1.0 + x)).sqrt())
            }
        }
    }

    /// out has length 1 + K: (∂θ_i, ∂θ̇_i, ∂θ̈_i) / ∂(p_i, c_i1..c_iK) at time t, with p_i = β_i
    /// (paper family) or θf_i (joint family). Nothing else depends on joint i's parameters.
    /// The rate parts are zero outside [0, t_f]; the angle part is that of the angle held
    /// there: zero before 0, and after t_f that of θ_i(t_f) (1 for θf_i, α_i1 cos u_if t_f⁵/6
    /// for β_i, 0 for c).
    ///
    /// With φ = ∂u_i/∂q for a parameter q (s(τ) ∂Δ_i/∂p_i for p_i, b_k(τ) for c_ik) and
    /// τ-derivatives:
    /// ∂θ = α1 cos u φ, ∂θ' = α1 (cos u φ' − sin u u' φ),
    /// ∂θ'' = α1 (cos u (φ'' − u'² φ) − sin u (u'' φ + 2 u' φ')).
    pub fn joint_sensitivity(&self, i: usize, t: f64, out: &mut [(f64, f64, f64)]) {
        let k = self.k;
        assert!(i < self.dof(), "joint {i} of {}", self.dof());
        assert_eq!(out.len(), 1 + k, "out needs 1 + K entries");
        let inside = (0.0..=self.tf).contains(&t);
        let tau = (t / self.tf).clamp(0.0, 1.0);
        let [s, ds, dds, ..] = blend(tau);
        let (head, shape) = out.split_at_mut(1);
        if k > 0 {
            shapes(tau, shape);
        }
        let du = self.du[i];
        let (mut u, mut u1, mut u2) = (self.u0[i] + du * s, du * ds, du * dds);
        for (c, (b, db, ddb)) in self.coeffs[i * k..(i + 1) * k].iter().zip(shape.iter()) {
            u += c * b;
            u1 += c * db;
            u2 += c * ddb;
        }
        let (su, cu) = u.sin_cos();
        let a1 = self.alpha1[i];
        let (r1, r2) = if inside {
            let inv = 1.0 / self.tf;
            (a1 * inv, a1 * inv * inv)
        } else {
            (0.0, 0.0)
        };
        let chain = |(p, p1, p2): (f64, f64, f64)| {
            (
                a1 * cu * p,
                r1 * (cu * p1 - su * u1 * p),
                r2 * (cu * (p2 - u1 * u1 * p) - su * (u2 * p + 2.0 * u1 * p1)),
            )
        };
        let sigma = self.sweep_per_parameter(i);
        head[0] = chain((sigma * s, sigma * ds, sigma * dds));
        for o in shape.iter_mut() {
            *o = chain(*o);
        }
    }

    /// ∂(peak.value)/∂(p_i, c_i1..c_iK) into `out` (length 1 + K) for a peak of joint i from
    /// [`Self::rate_peaks`] (`acceleration`: of |θ̈_i|, else of |θ̇_i|). By the envelope theorem
    /// it is sign · ∂θ̇_i(t*)/∂q (∂θ̈_i for acceleration): at an interior peak the time
    /// derivative vanishes, and at the ends both rates and their sensitivities are zero.
    pub fn peak_gradient(&self, i: usize, peak: &Peak, acceleration: bool, out: &mut [f64]) {
        assert_eq!(out.len(), 1 + self.k, "out needs 1 + K entries");
        let mut stack = [(0.0, 0.0, 0.0); MAX_SHAPE_TERMS + 1];
        let mut heap = Vec::new();
        let sens: &mut [(f64, f64, f64)] = if self.k < stack.len() {
            &mut stack[..=self.k]
        } else {
            heap.resize(self.k + 1, (0.0, 0.0, 0.0));
            &mut heap[..]
        };
        self.joint_sensitivity(i, peak.t, sens);
        for (o, (_, dv, da)) in out.iter_mut().zip(sens.iter()) {
            *o = peak.sign * if acceleration { *da } else { *dv };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::default_spec;
    use rand::{Rng, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;

    /// The default robot, one with asymmetric limits of varied width, and a 3-joint arm with
    /// narrow limits.
    fn robots() -> Vec<Robot> {
        let mut asym = default_spec();
        for (k, j) in asym.joints.iter_mut().enumerate() {
            j.limits = [-2.5 + 0.2 * k as f64, 1.0 + 0.3 * k as f64];
        }
        let mut short = default_spec();
        short.joints.truncate(3);
        for j in &mut short.joints {
            j.limits = [-0.4, 0.9];
        }
        vec![
            Robot::default_robot(),
            Robot::new(asym).unwrap(),
            Robot::new(short).unwrap(),
        ]
    }

    /// One trajectory's parameters: p (β or θf) per joint and c (n × K).
    #[derive(Clone, Debug)]
    struct Case {
        paper: bool,
        theta0: Vec<f64>,
        p: Vec<f64>,
        c: Vec<f64>,
        k: usize,
        tf: f64,
    }

    impl Case {
        fn random(robot: &Robot, rng: &mut Xoshiro256PlusPlus, paper: bool, k: usize) -> Case {
            Case::random_scaled(robot, rng, paper, k, 2.0, 0.8)
        }

        /// θ0 (and θf) inside the limits, t_f in 5..40 s; for the paper family Δ_i within
        /// ±`sweep`; c within ±`shape`.
        fn random_scaled(
            robot: &Robot,
            rng: &mut Xoshiro256PlusPlus,
            paper: bool,
            k: usize,
            sweep: f64,
            shape: f64,
        ) -> Case {
            let n = robot.dof();
            let (lo, hi) = (robot.lower_limits(), robot.upper_limits());
            let tf = rng.random_range(5.0..40.0);
            let inside = |rng: &mut Xoshiro256PlusPlus, i: usize| {
                lo[i] + (hi[i] - lo[i]) * rng.random_range(0.05..0.95)
            };
            let theta0 = (0..n).map(|i| inside(rng, i)).collect();
            let p = if paper {
                (0..n)
                    .map(|_| rng.random_range(-sweep..sweep) / sweep_per_beta(tf))
                    .collect()
            } else {
                (0..n).map(|i| inside(rng, i)).collect()
            };
            let c = (0..n * k)
                .map(|_| rng.random_range(-shape..shape))
                .collect();
            Case {
                paper,
                theta0,
                p,
                c,
                k,
                tf,
            }
        }

        fn build(&self, robot: &Robot) -> Trajectory {
            if self.paper {
                Trajectory::paper_shaped(robot, &self.theta0, &self.p, &self.c, self.k, self.tf)
            } else {
                Trajectory::joint(robot, &self.theta0, &self.p, &self.c, self.k, self.tf)
            }
            .unwrap()
        }

        /// The same path u(τ) over `tf`.
        fn retimed(&self, tf: f64) -> Case {
            let mut c = self.clone();
            if self.paper {
                let scale = (self.tf / tf).powi(5);
                c.p.iter_mut().for_each(|b| *b *= scale);
            }
            c.tf = tf;
            c
        }

        /// Parameter j of joint i ([p_i, c_i1..c_iK]) moved by `h`.
        fn moved(&self, i: usize, j: usize, h: f64) -> Case {
            let mut c = self.clone();
            if j == 0 {
                c.p[i] += h;
            } else {
                c.c[i * self.k + j - 1] += h;
            }
            c
        }
    }

    /// The fourth-order central difference from values at −2h, −h, h and 2h.
    fn central(v: [f64; 4], h: f64) -> f64 {
        (8.0 * (v[2] - v[1]) - (v[3] - v[0])) / (12.0 * h)
    }

    /// Steps of the differences: ±h and ±2h.
    const STEPS: [f64; 4] = [-2.0, -1.0, 1.0, 2.0];

    /// Largest change of u_i over [0, t_f] among the joints, sampled.
    fn largest_sweep(traj: &Trajectory) -> f64 {
        (0..traj.dof())
            .map(|i| {
                let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
                for s in 0..=2000 {
                    let u = traj.sine_argument_derivatives(i, s as f64 / 2000.0)[0];
                    (lo, hi) = (lo.min(u), hi.max(u));
                }
                hi - lo
            })
            .fold(0.0, f64::max)
    }

    /// Checks the peaks against `samples` + 1 evenly spaced evaluations. A sample δ from a peak
    /// falls short of it by ½ |x''| δ² (in τ), relative 1.7e-9 at 200k samples for a sharp
    /// acceleration peak with |x''/x| ≈ 550, so these checks take 500k.
    fn assert_peaks_match_dense(traj: &Trajectory, samples: usize, what: &str) {
        let (pv, pa) = traj.rate_peaks();
        let (dv, da) = traj.peak_rates(samples);
        for i in 0..traj.dof() {
            for (kind, peak, dense) in [("velocity", pv[i], dv[i]), ("acceleration", pa[i], da[i])]
            {
                assert!(
                    dense <= peak.value * (1.0 + 1e-9),
                    "{what}: joint {i} {kind}: a sample {dense} exceeds the peak {}",
                    peak.value
                );
                assert!(
                    peak.value - dense <= 1e-9 * peak.value,
                    "{what}: joint {i} {kind}: peak {} vs dense max {dense} (rel {:e})",
                    peak.value,
                    (peak.value - dense) / peak.value
                );
            }
        }
    }

    #[test]
    fn peaks_match_dense_sampling() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
        for (r, robot) in robots().iter().enumerate() {
            for paper in [false, true] {
                for k in 0..=4 {
                    let case = Case::random(robot, &mut rng, paper, k);
                    let what = format!("robot {r}, paper {paper}, K {k}, tf {:.2}", case.tf);
                    assert_peaks_match_dense(&case.build(robot), 500_000, &what);
                }
            }
        }
    }

    #[test]
    fn peaks_match_dense_sampling_when_u_sweeps_past_pi() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(12);
        for (r, robot) in robots().iter().take(2).enumerate() {
            for paper in [false, true] {
                for k in [1, 3] {
                    let case = Case::random_scaled(robot, &mut rng, paper, k, 6.0, 4.0);
                    let traj = case.build(robot);
                    let sweep = largest_sweep(&traj);
                    assert!(sweep > std::f64::consts::PI, "sweep {sweep}");
                    let what = format!("robot {r}, paper {paper}, K {k}, sweep {sweep:.2}");
                    assert_peaks_match_dense(&traj, 500_000, &what);
                }
            }
        }
    }

    #[test]
    fn peaks_match_dense_sampling_with_64_shape_terms() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(13);
        let robot = Robot::default_robot();
        for paper in [false, true] {
            let case = Case::random_scaled(&robot, &mut rng, paper, 64, 2.0, 0.3);
            let what = format!("paper {paper}, K 64");
            assert_peaks_match_dense(&case.build(&robot), 500_000, &what);
        }
    }

    #[test]
    fn a_joint_at_rest_has_zero_peaks() {
        let robot = Robot::default_robot();
        let th0 = [0.1, -0.2, 0.3, 0.4, -0.5, 0.6, 0.0];
        let mut thf = th0;
        thf[2] = 1.0;
        let traj = Trajectory::joint(&robot, &th0, &thf, &[0.0; 14], 2, 10.0).unwrap();
        let (v, a) = traj.rate_peaks();
        for i in (0..7).filter(|&i| i != 2) {
            assert_eq!(v[i], Peak::at(0.0, 0.0));
            assert_eq!(a[i], Peak::at(0.0, 0.0));
        }
        assert!(v[2].value > 0.0 && a[2].value > 0.0);
        let none = [f64::INFINITY; 7];
        assert_eq!(traj.tf_min(&none, &none), 0.0);
    }

    #[test]
    fn jets_match_evaluate_and_differences() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(14);
        let robot = Robot::default_robot();
        let (mut q, mut dq, mut ddq) = ([0.0; 7], [0.0; 7], [0.0; 7]);
        for k in [0, 3, 64] {
            for paper in [false, true] {
                let shape = if k == 64 { 0.3 } else { 0.8 };
                let traj =
                    Case::random_scaled(&robot, &mut rng, paper, k, 2.0, shape).build(&robot);
                let tf = traj.tf;
                for tau in [1e-3, 0.02, 0.31, 0.5, 0.77, 0.995] {
                    traj.evaluate(tau * tf, &mut q, &mut dq, &mut ddq);
                    let h = 1e-4;
                    for i in 0..7 {
                        let p = traj.point(i, tau);
                        let near = STEPS.map(|m| traj.point(i, tau + m * h));
                        let close = |a: f64, b: f64, scale: f64| {
                            (a - b).abs() <= 1e-6 * (a.abs() + b.abs()) + 1e-9 * scale
                        };
                        let scale = traj.alpha1[i] * (1.0 + traj.du[i].abs());
                        let pairs = [
                            (p.d[0], dq[i] * tf),
                            (p.d[1], ddq[i] * tf * tf),
                            (p.d[2], central(near.map(|p| p.d[1]), h)),
                            (p.d[3], central(near.map(|p| p.d[2]), h)),
                        ];
                        for (order, (jet, other)) in pairs.into_iter().enumerate() {
                            assert!(
                                close(jet, other, scale),
                                "K {k}, paper {paper}, τ {tau}, joint {i}, order {}: {jet} vs {other}",
                                order + 1
                            );
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn peak_times_are_roots_of_the_next_derivative() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(15);
        for robot in &robots() {
            let n = robot.dof();
            let (mut q, mut dq, mut ddq) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            for paper in [false, true] {
                for k in 0..=4 {
                    for (sweep, shape) in [(2.0, 0.8), (6.0, 4.0)] {
                        let case = Case::random_scaled(robot, &mut rng, paper, k, sweep, shape);
                        let traj = case.build(robot);
                        let tf = traj.tf;
                        let (pv, pa) = traj.rate_peaks();
                        for i in 0..n {
                            for (r, peak) in [(0, pv[i]), (1, pa[i])] {
                                let what = format!("paper {paper}, K {k}, joint {i}, r {r}");
                                assert!(peak.t > 0.0 && peak.t < tf, "{what}: t {}", peak.t);
                                let tau = peak.t / tf;
                                // The root to machine precision: a Newton step from it is tiny,
                                // and f changes sign across it.
                                let p = traj.point(i, tau);
                                assert!(
                                    (p.f(r) / p.df(r)).abs() <= 1e-12,
                                    "{what}: f {} f' {}",
                                    p.f(r),
                                    p.df(r)
                                );
                                let (lo, hi) =
                                    (traj.point(i, tau - 1e-7), traj.point(i, tau + 1e-7));
                                assert!(lo.f(r) * hi.f(r) < 0.0, "{what}: no sign change");
                                // The value and sign are those of `evaluate` there.
                                traj.evaluate(peak.t, &mut q, &mut dq, &mut ddq);
                                let x = [dq[i], ddq[i]][r];
                                assert!(
                                    (x.abs() - peak.value).abs() <= 1e-12 * peak.value,
                                    "{what}"
                                );
                                assert_eq!(x.signum(), peak.sign, "{what}");
                                if r == 0 {
                                    assert!(
                                        ddq[i].abs() <= 1e-9 * pa[i].value,
                                        "{what}: θ̈ {}",
                                        ddq[i]
                                    );
                                } else {
                                    for dt in [1e-5 * tf, 1e-3 * tf] {
                                        for t in [peak.t - dt, peak.t + dt] {
                                            traj.evaluate(t, &mut q, &mut dq, &mut ddq);
                                            assert!(
                                                ddq[i].abs() <= peak.value,
                                                "{what}: not a maximum"
                                            );
                                        }
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn tf_min_puts_the_binding_peak_at_its_limit() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(16);
        for robot in &robots() {
            let n = robot.dof();
            for paper in [false, true] {
                for k in 0..=3 {
                    let case = Case::random(robot, &mut rng, paper, k);
                    let traj = case.build(robot);
                    let limits: Vec<(Vec<f64>, Vec<f64>)> = vec![
                        (robot.max_velocity(), robot.max_acceleration()),
                        (
                            (0..n).map(|_| rng.random_range(0.05..1.0)).collect(),
                            (0..n).map(|_| rng.random_range(0.01..0.5)).collect(),
                        ),
                        (vec![f64::INFINITY; n], robot.max_acceleration()),
                        (
                            robot.max_velocity(),
                            (0..n)
                                .map(|i| if i % 2 == 0 { f64::INFINITY } else { 0.05 })
                                .collect(),
                        ),
                    ];
                    for (vmax, amax) in &limits {
                        let what = format!("paper {paper}, K {k}, limits {vmax:?} {amax:?}");
                        let tmin = traj.tf_min(vmax, amax);
                        assert!(tmin > 0.0 && tmin.is_finite(), "{what}: {tmin}");
                        let (pv, pa) = case.retimed(tmin).build(robot).rate_peaks();
                        let ratios: Vec<f64> = (0..n)
                            .flat_map(|i| [pv[i].value / vmax[i], pa[i].value / amax[i]])
                            .collect();
                        let worst = ratios.iter().cloned().fold(0.0, f64::max);
                        assert!((worst - 1.0).abs() <= 1e-9, "{what}: binding ratio {worst}");
                        assert!(
                            ratios.iter().all(|&r| r <= 1.0 + 1e-9),
                            "{what}: {ratios:?}"
                        );
                        // Shorter breaks a limit, longer keeps them all with room.
                        let (sv, sa) = case.retimed(tmin * 0.999).build(robot).rate_peaks();
                        assert!((0..n).any(|i| sv[i].value > vmax[i] || sa[i].value > amax[i]));
                    }
                }
            }
        }
    }

    /// Checks an analytic derivative against a central difference of values of size `f` with
    /// step `h`: relative 1e-6 above a floor of the difference's own rounding, 100 ε |f| / h,
    /// and 1e-12 of the derivative's natural size `size`.
    fn assert_close(an: f64, fd: f64, f: f64, h: f64, size: f64, what: &str) {
        let floor = 100.0 * f64::EPSILON * f.abs() / h + 1e-12 * size;
        assert!(
            (an - fd).abs() <= 1e-6 * an.abs() + floor,
            "{what}: analytic {an:e}, central difference {fd:e}"
        );
    }

    #[test]
    fn joint_sensitivity_matches_central_differences() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(17);
        let robot = Robot::default_robot();
        let n = robot.dof();
        let (mut q, mut dq, mut ddq) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let taus = [
            -0.1, 0.0, 1e-4, 1e-3, 0.013, 0.3, 0.5, 0.71, 0.999, 0.9999, 1.0, 1.2,
        ];
        for paper in [false, true] {
            for k in [0, 1, 3, 6] {
                let case = Case::random(&robot, &mut rng, paper, k);
                let traj = case.build(&robot);
                let tf = traj.tf;
                let mut out = vec![(0.0, 0.0, 0.0); 1 + k];
                for i in 0..n {
                    for j in 0..=k {
                        // Steps that move u_i by about 1e-3.
                        let per_q = if j == 0 {
                            traj.sweep_per_parameter(i)
                        } else {
                            1.0
                        };
                        let h = 1e-3 / per_q;
                        let moved = STEPS.map(|m| case.moved(i, j, m * h).build(&robot));
                        for tau in taus {
                            let t = tau * tf;
                            let what =
                                format!("paper {paper}, K {k}, joint {i}, param {j}, τ {tau}");
                            traj.joint_sensitivity(i, t, &mut out);
                            traj.evaluate(t, &mut q, &mut dq, &mut ddq);
                            let (q0, dq0, ddq0) = (q.clone(), dq.clone(), ddq.clone());
                            let values = moved.each_ref().map(|m| {
                                m.evaluate(t, &mut q, &mut dq, &mut ddq);
                                // Nothing else moves with joint i's parameters.
                                for o in (0..n).filter(|&o| o != i) {
                                    assert_eq!(
                                        (q[o], dq[o], ddq[o]),
                                        (q0[o], dq0[o], ddq0[o]),
                                        "{what}"
                                    );
                                }
                                [q[i], dq[i], ddq[i]]
                            });
                            let size = traj.alpha1[i] * per_q;
                            let parts = [
                                ("θ", out[j].0, q0[i], size),
                                ("θ̇", out[j].1, dq0[i], size / tf),
                                ("θ̈", out[j].2, ddq0[i], size / (tf * tf)),
                            ];
                            for (r, (name, an, f, size)) in parts.into_iter().enumerate() {
                                let fd = central(values.map(|v| v[r]), h);
                                assert_close(an, fd, f, h, size, &format!("{what} {name}"));
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn peak_gradient_matches_central_differences() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(18);
        for robot in robots().iter().take(2) {
            let n = robot.dof();
            for paper in [false, true] {
                for k in [0, 2, 4] {
                    let case = Case::random(robot, &mut rng, paper, k);
                    let traj = case.build(robot);
                    let tf = traj.tf;
                    let (pv, pa) = traj.rate_peaks();
                    let mut grad = vec![0.0; 1 + k];
                    for i in 0..n {
                        for j in 0..=k {
                            let per_q = if j == 0 {
                                traj.sweep_per_parameter(i)
                            } else {
                                1.0
                            };
                            let h = 1e-3 / per_q;
                            let moved =
                                STEPS.map(|m| case.moved(i, j, m * h).build(robot).rate_peaks());
                            for (acceleration, peak) in [(false, pv[i]), (true, pa[i])] {
                                let what = format!(
                                    "paper {paper}, K {k}, joint {i}, acceleration {acceleration}, param {j}"
                                );
                                traj.peak_gradient(i, &peak, acceleration, &mut grad);
                                let peaks =
                                    moved
                                        .each_ref()
                                        .map(|(v, a)| if acceleration { a[i] } else { v[i] });
                                // The same local maximum throughout (no switch between two).
                                assert!(
                                    peaks.iter().all(|p| (p.t - peak.t).abs() < 1e-2 * tf),
                                    "{what}: switched"
                                );
                                let fd = central(peaks.map(|p| p.value), h);
                                assert_close(grad[j], fd, peak.value, h, peak.value * per_q, &what);
                            }
                        }
                    }
                }
            }
        }
    }

    /// Wild trajectories (K up to 64, sweeps of u up to ~12 rad, θ0, θf near the limits): no
    /// sample of 20k exceeds a peak, so no root is missed. Takes a while in a debug build:
    /// `cargo test --release --lib peaks_hold_on_wild_trajectories -- --ignored`.
    #[test]
    #[ignore]
    fn peaks_hold_on_wild_trajectories() {
        let robot = Robot::default_robot();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(20);
        let (lo, hi) = (robot.lower_limits(), robot.upper_limits());
        for case in 0..3000 {
            let k = [0, 1, 2, 3, 4, 5, 6, 8, 12, 16, 32, 64][case % 12];
            let paper = case % 2 == 0;
            let tf = rng.random_range(5.0..40.0);
            let sweep = rng.random_range(0.01..12.0);
            let shape = rng.random_range(0.0..5.0) / (1.0 + k as f64 / 8.0);
            let mut near_limits = || -> Vec<f64> {
                (0..7)
                    .map(|i| lo[i] + (hi[i] - lo[i]) * rng.random_range(0.001..0.999))
                    .collect()
            };
            let (theta0, thetaf) = (near_limits(), near_limits());
            let c: Vec<f64> = (0..7 * k)
                .map(|_| rng.random_range(-shape..shape))
                .collect();
            let traj = if paper {
                let beta: Vec<f64> = (0..7)
                    .map(|_| rng.random_range(-sweep..sweep) / sweep_per_beta(tf))
                    .collect();
                Trajectory::paper_shaped(&robot, &theta0, &beta, &c, k, tf)
            } else {
                Trajectory::joint(&robot, &theta0, &thetaf, &c, k, tf)
            }
            .unwrap();
            let (pv, pa) = traj.rate_peaks();
            let (dv, da) = traj.peak_rates(20_000);
            for i in 0..7 {
                for (peak, dense) in [(pv[i], dv[i]), (pa[i], da[i])] {
                    assert!(
                        dense <= peak.value * (1.0 + 1e-12),
                        "case {case}, K {k}, paper {paper}, joint {i}: sample {dense} above peak {}",
                        peak.value
                    );
                }
            }
        }
    }

    /// Time per call of `rate_peaks`, `tf_min`, `joint_sensitivity` and `evaluate`, 7 joints:
    /// `cargo test --release --lib rate_peaks_timing -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn rate_peaks_timing() {
        use std::hint::black_box;
        use std::time::Instant;
        let robot = Robot::default_robot();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(19);
        let (mut q, mut dq, mut ddq) = ([0.0; 7], [0.0; 7], [0.0; 7]);
        let (vmax, amax) = (robot.max_velocity(), robot.max_acceleration());
        for (paper, k) in [(false, 1), (false, 4), (true, 0), (true, 2), (false, 16)] {
            let traj = Case::random(&robot, &mut rng, paper, k).build(&robot);
            // The best of five rounds, in ns per call.
            let time = |reps: usize, f: &mut dyn FnMut(usize)| {
                (0..5)
                    .map(|_| {
                        let start = Instant::now();
                        for r in 0..reps {
                            f(r);
                        }
                        start.elapsed().as_secs_f64() / reps as f64 * 1e9
                    })
                    .fold(f64::INFINITY, f64::min)
            };
            let eval = time(200_000, &mut |r| {
                traj.evaluate(black_box(r as f64 * 1e-4), &mut q, &mut dq, &mut ddq);
                black_box(&ddq);
            });
            let peaks = time(5_000, &mut |_| {
                black_box(black_box(&traj).rate_peaks());
            });
            let tmin = time(5_000, &mut |_| {
                black_box(black_box(&traj).tf_min(&vmax, &amax));
            });
            let mut out = vec![(0.0, 0.0, 0.0); 1 + k];
            let sens = time(200_000, &mut |r| {
                traj.joint_sensitivity(r % 7, black_box(r as f64 * 1e-4), &mut out);
                black_box(&out);
            });
            println!(
                "paper {paper}, K {k:2}: evaluate {eval:7.1} ns, rate_peaks {peaks:9.1} ns \
                 ({:.0} evaluates), tf_min {tmin:9.1} ns, joint_sensitivity {sens:6.1} ns",
                peaks / eval
            );
        }
    }
}
