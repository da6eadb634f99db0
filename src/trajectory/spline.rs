//! The spline family: the point-to-point family of [`super::sine`] whose shape terms are
//! quintic B-splines in τ on M uniform segments instead of the monomials b_k,
//!
//!   u_i(τ) = u_i0 + (u_if − u_i0) s(τ) + Σ_{j=1..M−1} c_ij N_j(τ),
//!
//! still under the sine map θ_i = α_i1 sin u_i + α_i2, so the joint limits hold by
//! construction and θ(t_f) = θf for any c. The straight path (c = 0) is today's joint family
//! with no shaping, an exact additive part.
//!
//! The basis: the M + 5 B-splines of degree 5 on the clamped knots
//! 0,0,0,0,0,0, 1/M, …, (M−1)/M, 1,1,1,1,1,1 (Cox–de Boor recurrence), less the three at each
//! end that are nonzero in value, slope or curvature there. The M − 1 kept ones vanish with
//! their first two derivatives at both ends, so every member is rest to rest, and they span
//! exactly the quintic splines with these knots that do (C⁴ across the inner knots).
//!
//! Why degree 5: the exact acceleration peak is a root of θ⃛ found by Newton's method with
//! θ⁗ (`peaks`), so u must be C⁴ for θ⃛ to be C¹ across the knots; degree 5 with simple knots
//! is the lowest that is, and it also keeps the jerk continuous. Each N_j is nonzero on at most
//! six segments, so a coefficient moves θ only there.
//!
//! Nesting: the knots j/M are among the knots j/(qM), so the family of M segments lies in
//! that of qM exactly; [`refine`] gives the finer coefficients by knot insertion (Boehm), the
//! same curve up to rounding (the insertion weights are not all dyadic, so not bit for bit).
use super::{Shape, Trajectory};
use crate::error::{Error, Result};
use crate::robot::Robot;
use std::sync::OnceLock;

/// The degree of the B-splines.
pub const DEGREE: usize = 5;
/// Fewest and most segments of the spline family (M − 1 coefficients per joint).
pub const MIN_SEGMENTS: usize = 2;
pub const MAX_SEGMENTS: usize = 64;
/// Segments of the spline family when none are given.
pub const DEFAULT_SEGMENTS: usize = 8;
/// Basis functions dropped at each end (those with u, u' or u'' nonzero there).
const CLAMPED: usize = 3;

/// Knot i of the clamped uniform knot vector of M segments: (i − 5)/M clamped to [0, 1].
#[inline(always)]
fn knot(m: usize, i: usize) -> f64 {
    i.saturating_sub(DEGREE).min(m) as f64 / m as f64
}

/// The knot span of τ ∈ [0, 1]: the s with t_s <= τ < t_{s+1}, DEGREE <= s < DEGREE + M
/// (τ = 1 takes the last).
#[inline(always)]
fn span(m: usize, tau: f64) -> usize {
    let mut s = DEGREE + ((tau * m as f64) as usize).min(m - 1);
    // tau·M may round across a knot; the knots decide.
    if s > DEGREE && tau < knot(m, s) {
        s -= 1;
    } else if s + 1 < DEGREE + m && tau >= knot(m, s + 1) {
        s += 1;
    }
    s
}

/// Checks a segment count (the error names `segments`).
pub fn check_segments(m: usize) -> Result<()> {
    if !(MIN_SEGMENTS..=MAX_SEGMENTS).contains(&m) {
        return Err(Error::invalid(
            "segments",
            format!("must be from {MIN_SEGMENTS} to {MAX_SEGMENTS}, got {m}"),
        ));
    }
    Ok(())
}

/// The shape coefficients per joint of M segments: M − 1.
pub fn terms(m: usize) -> usize {
    m - 1
}

/// The B-splines of degree 5 nonzero at τ and their τ-derivatives of order 0..=`orders`
/// (at most 4): returns the index of the first (in the full basis of M + 5) and
/// `d[o][r]`, the o-th derivative of basis function first + r, r = 0..=5, from the span's
/// polynomials ([`tables`], built once per M by [`recurrence`]; the recurrence itself at
/// τ = 0 and 1).
#[inline]
pub(super) fn basis(m: usize, tau: f64, orders: usize) -> (usize, [[f64; DEGREE + 1]; 5]) {
    let s = span(m, tau);
    if tau == 0.0 || tau == 1.0 {
        // At the ends the recurrence gives the kept functions' zeros exactly (rest to rest).
        return (s - DEGREE, recurrence(m, s, tau, orders));
    }
    let poly = &tables(m)[s - DEGREE];
    let x = (tau - knot(m, s)) * m as f64;
    let mut out = [[0.0; DEGREE + 1]; 5];
    let orders = orders.min(4);
    // d^o/dτ^o of Σ_p a_p x^p is M^o Σ_{p≥o} a_p p!/(p−o)! x^(p−o), each by Horner's scheme.
    let mut scale = 1.0;
    for (o, slot) in out.iter_mut().enumerate().take(orders + 1) {
        for (r, a) in poly.iter().enumerate() {
            let mut v = 0.0;
            for p in (o..=DEGREE).rev() {
                v = v * x + a[p] * FALLING[o][p];
            }
            slot[r] = v * scale;
        }
        scale *= m as f64;
    }
    (s - DEGREE, out)
}

/// FALLING[o][p] = p!/(p−o)! (0 for p < o): the factor of x^(p−o) in the o-th derivative of x^p.
const FALLING: [[f64; DEGREE + 1]; 5] = {
    let mut f = [[0.0; DEGREE + 1]; 5];
    let mut o = 0;
    while o < 5 {
        let mut p = o;
        while p <= DEGREE {
            let mut v = 1.0;
            let mut q = 0;
            while q < o {
                v *= (p - q) as f64;
                q += 1;
            }
            f[o][p] = v;
            p += 1;
        }
        o += 1;
    }
    f
};

/// The six B-splines nonzero on one knot span as quintics in x = (τ − t_s)·M ∈ [0, 1]:
/// `poly[r][p]` is the coefficient of x^p of basis function (span − 5 + r).
type SpanPolynomials = [[f64; DEGREE + 1]; DEGREE + 1];

/// The span polynomials of M segments, built once per M from [`recurrence`]: what
/// [`basis`] evaluates (a Horner scheme per function instead of the recurrence's divisions by
/// knot gaps at every τ).
fn tables(m: usize) -> &'static [SpanPolynomials] {
    static TABLES: [OnceLock<Vec<SpanPolynomials>>; MAX_SEGMENTS + 1] =
        [const { OnceLock::new() }; MAX_SEGMENTS + 1];
    TABLES[m].get_or_init(|| {
        (DEGREE..DEGREE + m)
            .map(|s| span_polynomials(m, s))
            .collect()
    })
}

/// The Taylor coefficients of span s's basis functions at its left knot, in x: orders 0 to 4
/// from the recurrence there, the fifth from the fourth derivative's change across the span
/// (it is linear there).
fn span_polynomials(m: usize, s: usize) -> SpanPolynomials {
    let (a, b) = (knot(m, s), knot(m, s + 1));
    let h = b - a;
    let left = recurrence(m, s, a, 4);
    let right = recurrence(m, s, b, 4);
    let mut poly = [[0.0; DEGREE + 1]; DEGREE + 1];
    for (r, row) in poly.iter_mut().enumerate() {
        let mut hp = 1.0; // h^p / p!
        for (p, c) in row.iter_mut().enumerate().take(5) {
            *c = left[p][r] * hp;
            hp *= h / (p + 1) as f64;
        }
        row[5] = (right[4][r] - left[4][r]) / h * hp;
    }
    poly
}

/// [`basis`] on the knot span s by the Cox–de Boor recurrence, at any τ (the span's
/// polynomials continued outside it): the reference the span polynomials are built from.
///
/// Values by N_{i,p} = ω_{i,p} N_{i,p−1} + (1 − ω_{i+1,p}) N_{i+1,p−1},
/// ω_{i,p} = (τ − t_i)/(t_{i+p} − t_i), for p = 1..5 over the span's functions; derivatives
/// from N'_{i,p} = p (N_{i,p−1}/(t_{i+p} − t_i) − N_{i+1,p−1}/(t_{i+p+1} − t_{i+1})), applied
/// o times down the degrees (a term with a zero knot gap is zero).
pub(super) fn recurrence(m: usize, s: usize, tau: f64, orders: usize) -> [[f64; DEGREE + 1]; 5] {
    // v[p][r]: degree p, function s − p + r (r = 0..=p).
    let mut v = [[0.0; DEGREE + 1]; DEGREE + 1];
    v[0][0] = 1.0;
    for p in 1..=DEGREE {
        for r in 0..=p {
            let i = s + r - p;
            let mut x = 0.0;
            if r >= 1 {
                let (a, b) = (knot(m, i), knot(m, i + p));
                if b > a {
                    x += (tau - a) / (b - a) * v[p - 1][r - 1];
                }
            }
            if r < p {
                let (a, b) = (knot(m, i + 1), knot(m, i + p + 1));
                if b > a {
                    x += (b - tau) / (b - a) * v[p - 1][r];
                }
            }
            v[p][r] = x;
        }
    }
    let mut out = [[0.0; DEGREE + 1]; 5];
    out[0] = v[DEGREE];
    // w[p][r]: the (o−1)-th derivative of degree-p function s − p + r, lifted one order per pass.
    let mut w = v;
    for (o, slot) in out.iter_mut().enumerate().skip(1).take(orders.min(4)) {
        let mut next = [[0.0; DEGREE + 1]; DEGREE + 1];
        for p in o..=DEGREE {
            for r in 0..=p {
                let i = s + r - p;
                let mut x = 0.0;
                if r >= 1 {
                    let gap = knot(m, i + p) - knot(m, i);
                    if gap > 0.0 {
                        x += w[p - 1][r - 1] / gap;
                    }
                }
                if r < p {
                    let gap = knot(m, i + p + 1) - knot(m, i + 1);
                    if gap > 0.0 {
                        x -= w[p - 1][r] / gap;
                    }
                }
                next[p][r] = p as f64 * x;
            }
        }
        w = next;
        *slot = w[DEGREE];
    }
    out
}

/// The shape coefficient (0..M−1) of full basis function `g`, if it is one of the kept.
#[inline(always)]
pub(super) fn coefficient(m: usize, g: usize) -> Option<usize> {
    (CLAMPED..CLAMPED + terms(m))
        .contains(&g)
        .then(|| g - CLAMPED)
}

/// The pairs (r, j) of the B-splines of [`basis`] from `first` that are kept: row r of its
/// table is shape coefficient j.
#[inline(always)]
pub(super) fn kept(m: usize, first: usize) -> impl Iterator<Item = (usize, usize)> {
    (0..=DEGREE).filter_map(move |r| coefficient(m, first + r).map(|j| (r, j)))
}

/// The coefficients, on `fine` segments, of the spline with `coeffs` (M − 1 values) on
/// `coarse` segments: the same curve, by inserting the knots j/fine that are not knots of
/// `coarse` one at a time (Boehm: a new knot x in span s replaces the control points
/// P_{s−4..s} by (1 − a_i) P_{i−1} + a_i P_i, a_i = (x − t_i)/(t_{i+5} − t_i)). `fine` must
/// be a multiple of `coarse`. The three zero control points at each end stay exactly zero.
pub fn refine(coeffs: &[f64], coarse: usize, fine: usize) -> Result<Vec<f64>> {
    check_segments(coarse)?;
    check_segments(fine)?;
    if !fine.is_multiple_of(coarse) {
        return Err(Error::invalid(
            "segments",
            format!("{fine} segments do not hold the knots of {coarse} (not a multiple)"),
        ));
    }
    if coeffs.len() != terms(coarse) {
        return Err(Error::invalid(
            "coeffs",
            format!(
                "needs {} values for {coarse} segments, got {}",
                terms(coarse),
                coeffs.len()
            ),
        ));
    }
    let mut knots: Vec<f64> = (0..=coarse + 2 * DEGREE).map(|i| knot(coarse, i)).collect();
    let mut points: Vec<f64> = std::iter::repeat_n(0.0, CLAMPED)
        .chain(coeffs.iter().copied())
        .chain(std::iter::repeat_n(0.0, CLAMPED))
        .collect();
    let q = fine / coarse;
    for j in (1..fine).filter(|j| j % q != 0) {
        let x = j as f64 / fine as f64;
        let s = (DEGREE..knots.len() - DEGREE - 1)
            .rfind(|&s| knots[s] <= x)
            .unwrap_or(DEGREE);
        let mut next = Vec::with_capacity(points.len() + 1);
        next.extend_from_slice(&points[..=s - DEGREE]);
        for i in s + 1 - DEGREE..=s {
            let a = (x - knots[i]) / (knots[i + DEGREE] - knots[i]);
            next.push((1.0 - a) * points[i - 1] + a * points[i]);
        }
        next.extend_from_slice(&points[s..]);
        points = next;
        knots.insert(s + 1, x);
    }
    debug_assert_eq!(points.len(), fine + DEGREE);
    Ok(points[CLAMPED..CLAMPED + terms(fine)].to_vec())
}

/// Samples per segment of [`from_monomials`]'s least-squares fit.
const FIT_SAMPLES: usize = 64;

/// The (M − 1) × K matrix P that takes a joint's monomial shape coefficients c (the `joint`
/// family's b_1..b_K, [`super::sine`]) to the spline coefficients P c on M segments whose
/// curve is nearest in least squares over τ ∈ [0, 1] (values, slopes and curvatures, each
/// scaled by its largest basis value, on [`FIT_SAMPLES`] points per segment). Not exact: b_k
/// has degree 5 + k, so it is a quintic spline only up to the fit error, which falls like
/// M⁻⁶; the shaping is linear in the sine argument, so the same P serves every joint.
pub fn from_monomials(k: usize, m: usize) -> Result<nalgebra::DMatrix<f64>> {
    check_segments(m)?;
    if k > super::MAX_SHAPE_TERMS {
        return Err(Error::invalid(
            "k",
            format!("must be at most {}, got {k}", super::MAX_SHAPE_TERMS),
        ));
    }
    let samples = FIT_SAMPLES * m + 1;
    let terms = terms(m);
    let weights = [1.0, 1.0 / m as f64, 1.0 / (m * m) as f64];
    let mut a = nalgebra::DMatrix::zeros(3 * samples, terms);
    let mut b = nalgebra::DMatrix::zeros(3 * samples, k);
    let mut mono = vec![(0.0, 0.0, 0.0); k];
    for s in 0..samples {
        let tau = s as f64 / (samples - 1) as f64;
        let (first, d) = basis(m, tau, 2);
        for (r, j) in kept(m, first) {
            for o in 0..3 {
                a[(3 * s + o, j)] = d[o][r] * weights[o];
            }
        }
        super::sine::shapes(tau, &mut mono);
        for (c, v) in mono.iter().enumerate() {
            b[(3 * s, c)] = v.0 * weights[0];
            b[(3 * s + 1, c)] = v.1 * weights[1];
            b[(3 * s + 2, c)] = v.2 * weights[2];
        }
    }
    a.svd(true, true)
        .solve(&b, 1e-12)
        .map_err(|e| Error::invalid("segments", format!("least-squares fit failed: {e}")))
}

/// max |N_j(τ)| and max |N_j'(τ)| over τ ∈ [0, 1] of each kept basis function of M segments
/// (index j), sampled on 4096 points of its support: what the default search box is sized
/// from, as [`super::shape_extrema`] is for the monomials.
pub fn extrema(m: usize) -> Vec<[f64; 2]> {
    const SAMPLES: usize = 4096;
    (0..terms(m))
        .map(|j| {
            let g = j + CLAMPED;
            let (a, b) = (knot(m, g), knot(m, g + DEGREE + 1));
            let mut e = [0.0f64; 2];
            for s in 0..=SAMPLES {
                let tau = a + (b - a) * s as f64 / SAMPLES as f64;
                let (first, d) = basis(m, tau, 1);
                if (first..=first + DEGREE).contains(&g) {
                    e[0] = e[0].max(d[0][g - first].abs());
                    e[1] = e[1].max(d[1][g - first].abs());
                }
            }
            e
        })
        .collect()
}

impl Trajectory {
    /// The spline family: fixed θ0 and θf, `coeffs` n × (M − 1) row-major, M = `segments`.
    pub fn spline(
        robot: &Robot,
        theta0: &[f64],
        thetaf: &[f64],
        coeffs: &[f64],
        segments: usize,
        tf: f64,
    ) -> Result<Trajectory> {
        check_segments(segments)?;
        let k = terms(segments);
        Self::point_to_point(
            robot,
            theta0,
            thetaf,
            coeffs,
            k,
            Shape::Spline { segments },
            tf,
        )
    }

    /// The same trajectory on `segments` segments (a multiple of its own), by knot insertion
    /// ([`refine`]).
    pub fn refined(&self, segments: usize) -> Result<Trajectory> {
        let Shape::Spline { segments: m } = self.shape else {
            return Err(Error::invalid(
                "segments",
                "only a spline trajectory has segments",
            ));
        };
        let mut coeffs = Vec::with_capacity(self.dof() * terms(segments));
        for i in 0..self.dof() {
            coeffs.extend(refine(
                &self.coeffs[i * self.k..(i + 1) * self.k],
                m,
                segments,
            )?);
        }
        Ok(Trajectory {
            coeffs,
            k: terms(segments),
            shape: Shape::Spline { segments },
            ..self.clone()
        })
    }
}
