//! Sine-of-polynomial joint trajectories (eq 18–24 and the well-posed `joint` family).
//!
//! Every family writes θ_i(t) = α_i1 sin(u_i(t)) + α_i2 with α_i1 = (θmax − θmin)/2 and
//! α_i2 = (θmax + θmin)/2 (eq 19), so the joint limits (eq 17) hold by construction, and
//! u_i(τ), τ = t/t_f, is a polynomial (a quintic spline for the spline family) with u̇ = ü = 0
//! at both ends (eq 16).
//!
//! This module holds what the families share: the time law (the quintic blend s(τ) of the
//! sweep u_i0 → u_i0 + Δ_i), the sine map and its chain rule, the sensitivities, and the
//! [`Motion`] a rollout integrates. Each family's own parts live in their files: [`paper`]
//! (eq 20–24, one β_i5 per joint), [`sine`] (the point-to-point family and the monomial shape
//! terms b_k both may add) and [`spline`] (the point-to-point family with quintic B-spline
//! shape terms of local support); the search for the rate peaks in `peaks`.
//!
//! Besides θ, θ̇, θ̈ a trajectory gives the exact peaks of |θ̇_i| and |θ̈_i|
//! ([`Trajectory::rate_peaks`]), the shortest duration of its path within rate limits
//! ([`Trajectory::tf_min`]), and the derivatives of θ_i, θ̇_i, θ̈_i and of the peaks with respect
//! to joint i's parameters ([`Trajectory::joint_sensitivity`], [`Trajectory::peak_gradient`]).
use crate::error::{Error, Result};
use crate::motion::Motion;
use crate::robot::Robot;

pub mod paper;
mod peaks;
pub mod sine;
pub mod spline;
#[cfg(test)]
mod tests;

use paper::sweep_per_beta;
use peaks::Point;
pub use peaks::{Peak, MAX_RATE_MAXIMA};
pub use sine::shape_extrema;
use sine::shapes;

/// Most shape terms per joint.
pub const MAX_SHAPE_TERMS: usize = 64;

/// Free final angles stay this fraction of the half-range inside the joint limits, where
/// u_f = asin((θf − α2)/α1) and its derivative are finite (what the inverse kinematics of a
/// target and the search box of free final angles both keep).
pub const FINAL_ANGLE_MARGIN: f64 = 1e-3;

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

/// Which sweep u_i(τ) the trajectory follows; both may add shape terms Σ_k c_ik b_k(τ) of
/// its [`Shape`] (the monomials b_k(τ) = 64 τ³(1−τ)³(2τ−1)^{k−1}, or for the joint family the
/// B-splines of [`spline`]), which vanish with their first two derivatives at both ends.
#[derive(Clone, Debug, PartialEq)]
pub enum Family {
    /// Eq 20–24: u_i = β_i0 + Δ_i s(τ), Δ_i = β_i5 t_f⁵ / 6; the final angles follow from β.
    Paper { beta: Vec<f64> },
    /// Point to point: u_i = u_i0 + (u_if − u_i0) s(τ) + shape terms; θ(t_f) = θ_f exactly
    /// for any c.
    Joint { thetaf: Vec<f64> },
}

/// The shape terms a trajectory adds to u_i: both vanish with their first two derivatives at
/// both ends, so every member is rest to rest and ends where its family says.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Shape {
    /// b_k(τ) = 64 τ³(1−τ)³(2τ−1)^{k−1}, k = 1..K ([`sine`]).
    #[default]
    Monomial,
    /// The M − 1 quintic B-splines on M uniform segments that vanish to second order at the
    /// ends ([`spline`]); K = M − 1.
    Spline { segments: usize },
}

impl Shape {
    /// The segments of a spline shape, None for the monomials.
    pub fn segments(&self) -> Option<usize> {
        match self {
            Shape::Monomial => None,
            Shape::Spline { segments } => Some(*segments),
        }
    }

    /// How many local maxima of each joint's |θ̇| and |θ̈| the rate limits hold as NLP rows
    /// ([`Trajectory::rate_maxima`]): a limit met at several humps is a kink of the peak
    /// alone. The monomials keep 2 (measured: 3 helped the default task but not 30 targets).
    /// A spline's rate can hump once a segment, and its plans meet the limits at more humps
    /// than 2 rows follow (on the default task, 2 rows left M = 8 at 13.5° where 8 reach
    /// 11.7°), so it keeps one per segment, at most [`MAX_RATE_MAXIMA`].
    pub fn rate_maxima(&self) -> usize {
        match self {
            Shape::Monomial => 2,
            Shape::Spline { segments } => (*segments).clamp(2, MAX_RATE_MAXIMA),
        }
    }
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
    /// What the K shape terms are.
    pub shape: Shape,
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
        if let Shape::Spline { segments } = self.shape {
            // Local support: the six B-splines nonzero at τ.
            let (first, b) = spline::basis(segments, tau, 2);
            for i in 0..self.dof() {
                let mut u = self.u0[i] + self.du[i] * s;
                let mut du = self.du[i] * ds;
                let mut ddu = self.du[i] * dds;
                let c = &self.coeffs[i * self.k..(i + 1) * self.k];
                for (r, j) in spline::kept(segments, first) {
                    u += c[j] * b[0][r];
                    du += c[j] * b[1][r];
                    ddu += c[j] * b[2][r];
                }
                self.sine_point(i, (u, du, ddu), inside.then_some(inv), (q, dq, ddq));
            }
            return;
        }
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
            self.sine_point(i, (u, du, ddu), inside.then_some(inv), (q, dq, ddq));
        }
    }

    /// Joint i's θ, θ̇, θ̈ from its sine argument u and u's τ-derivatives: θ = α₁ sin u + α₂,
    /// with the rates scaled by `inv` = 1/t_f (inside the motion) or zero (at rest outside).
    #[inline(always)]
    fn sine_point(
        &self,
        i: usize,
        (u, du, ddu): (f64, f64, f64),
        inv: Option<f64>,
        (q, dq, ddq): (&mut [f64], &mut [f64], &mut [f64]),
    ) {
        let (du, ddu) = match inv {
            Some(inv) => (du * inv, ddu * inv * inv),
            None => (0.0, 0.0),
        };
        let (su, cu) = u.sin_cos();
        let a1 = self.alpha1[i];
        q[i] = a1 * su + self.alpha2[i];
        dq[i] = a1 * cu * du;
        ddq[i] = a1 * (cu * ddu - su * du * du);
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

    /// (b_k, b_k', b_k'') at τ of every shape term k into `out` (length K): for the splines
    /// zero but for the at most six nonzero at τ ([`Self::shape_support`]).
    fn shape_values(&self, tau: f64, out: &mut [(f64, f64, f64)]) {
        match self.shape {
            Shape::Monomial => shapes(tau, out),
            Shape::Spline { segments } => {
                out.fill((0.0, 0.0, 0.0));
                let (first, b) = spline::basis(segments, tau, 2);
                for (r, j) in spline::kept(segments, first) {
                    out[j] = (b[0][r], b[1][r], b[2][r]);
                }
            }
        }
    }

    /// The shape coefficients (indices 0..K of a joint's) that move θ at τ: all K for the
    /// monomials; for the splines the at most six whose B-spline is nonzero on τ's segment.
    /// Outside it, [`Self::joint_sensitivity`]'s entries of the other coefficients are zero.
    pub fn shape_support(&self, tau: f64) -> std::ops::Range<usize> {
        match self.shape {
            Shape::Monomial => 0..self.k,
            Shape::Spline { segments } => {
                let (first, _) = spline::basis(segments, tau.clamp(0.0, 1.0), 0);
                let mut kept = spline::kept(segments, first).map(|(_, j)| j);
                match kept.next() {
                    Some(lo) => lo..kept.last().unwrap_or(lo) + 1,
                    None => 0..0,
                }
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
            self.shape_values(tau, shape);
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

impl Motion for Trajectory {
    fn dof(&self) -> usize {
        Trajectory::dof(self)
    }

    fn duration(&self) -> f64 {
        self.tf
    }

    fn start(&self) -> &[f64] {
        &self.theta0
    }

    #[inline]
    fn evaluate(&self, t: f64, q: &mut [f64], dq: &mut [f64], ddq: &mut [f64]) {
        Trajectory::evaluate(self, t, q, dq, ddq)
    }
}
