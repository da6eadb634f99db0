//! The exact peaks of |θ̇_i| and |θ̈_i| of a trajectory: the ends and the roots of θ̈_i (of
//! θ⃛_i), bracketed on a grid in τ and refined by Newton's method.
use super::Trajectory;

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
    pub(super) fn at(t: f64, x: f64) -> Peak {
        Peak {
            value: x.abs(),
            t,
            sign: if x < 0.0 { -1.0 } else { 1.0 },
        }
    }
}

/// One joint's motion at τ: u', u'' and the τ-derivatives θ', θ'', θ''', θ'''' as `d`.
#[derive(Clone, Copy, Debug)]
pub(super) struct Point {
    pub(super) tau: f64,
    pub(super) du: f64,
    pub(super) ddu: f64,
    pub(super) d: [f64; 4],
}

/// For the search of the peak of |θ⁽ʳ⁺¹⁾| (r = 0: velocity, r = 1: acceleration): x =
/// θ⁽ʳ⁺¹⁾, the function f = θ⁽ʳ⁺²⁾ whose roots are searched, and its derivative θ⁽ʳ⁺³⁾.
impl Point {
    pub(super) fn x(&self, r: usize) -> f64 {
        self.d[r]
    }

    pub(super) fn f(&self, r: usize) -> f64 {
        self.d[r + 1]
    }

    pub(super) fn df(&self, r: usize) -> f64 {
        self.d[r + 2]
    }
}

/// Base cells of the peak search per degree of u_i (5 + K), on Chebyshev points in τ, which
/// crowd towards the ends as the roots of polynomials do.
const CELLS_PER_DEGREE: usize = 2;
/// Base cells added to those per degree.
const CELLS_EXTRA: usize = 8;
/// Uniform base cells per segment of a spline (u_i is a quintic on each), and the fewest in
/// all (the blend s(τ) spans every segment).
const CELLS_PER_SEGMENT: usize = 4;
const SPLINE_CELLS: usize = 24;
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

/// Most local maxima of |θ̇_i| (and of |θ̈_i|) per joint that a search keeps
/// ([`super::Shape::rate_maxima`] says how many [`Trajectory::rate_maxima`] gives).
pub const MAX_RATE_MAXIMA: usize = 32;

/// One peak search in progress: the largest `keep` of the ends and the roots refined so far
/// (largest first; unfilled places hold |x| = 0 at τ = 0), the largest |x| at the grid points
/// (a lower bound on the peak), and the brackets still to refine.
struct Search {
    peaks: [Peak; MAX_RATE_MAXIMA],
    keep: usize,
    floor: f64,
    brackets: [Bracket; MAX_BRACKETS],
    len: usize,
}

impl Search {
    fn new(tau: f64, x: f64, keep: usize) -> Search {
        let mut peaks = [Peak::at(0.0, 0.0); MAX_RATE_MAXIMA];
        peaks[0] = Peak::at(tau, x);
        Search {
            peaks,
            keep: keep.clamp(1, MAX_RATE_MAXIMA),
            floor: x.abs(),
            brackets: [Bracket::default(); MAX_BRACKETS],
            len: 0,
        }
    }

    /// The least |x| a new candidate must beat: the peak's (one kept), else the last kept.
    fn least(&self) -> f64 {
        self.peaks[self.keep - 1].value
    }

    /// Below this bound a cell's root cannot be kept: the grid's largest |x| when only the
    /// peak is kept, else the last kept value.
    fn cutoff(&self) -> f64 {
        if self.keep == 1 {
            self.floor
        } else {
            self.least()
        }
    }

    /// Offers the point p (an end, or a root of f = θ⁽ʳ⁺²⁾) as a peak of |x| = |θ⁽ʳ⁺¹⁾|.
    /// When more than one is kept, a root is taken only where |x| has a local maximum
    /// (x f' < 0), so the kept ones are distinct local maxima.
    fn offer(&mut self, p: &Point, r: usize) {
        let x = p.x(r);
        if self.keep > 1 && p.f(r) == 0.0 && p.tau > 0.0 && p.tau < 1.0 && x * p.df(r) >= 0.0 {
            return;
        }
        self.offer_root(p, r);
    }

    /// [`Self::offer`] for a refined root (f is zero only to rounding there).
    fn offer_root(&mut self, p: &Point, r: usize) {
        let x = p.x(r);
        if self.keep > 1 && p.tau > 0.0 && p.tau < 1.0 && x * p.df(r) >= 0.0 {
            return;
        }
        if x.abs() <= self.least() {
            return;
        }
        let mut at = self.keep - 1;
        while at > 0 && self.peaks[at - 1].value < x.abs() {
            self.peaks[at] = self.peaks[at - 1];
            at -= 1;
        }
        self.peaks[at] = Peak::at(p.tau, x);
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
    /// Joint i's peaks of |θ'_i| and |θ''_i| over τ ∈ [0, 1] (τ-derivatives, `t` in τ).
    ///
    /// The peak of |x| = |θ⁽ʳ⁺¹⁾| is the largest value at the ends and at the roots of
    /// f = θ⁽ʳ⁺²⁾. A base grid of N = CELLS_PER_DEGREE · (5 + K) + CELLS_EXTRA cells on the
    /// Chebyshev points τ_j = sin²(π j / 2N) resolves the polynomial u_i; each base cell is cut
    /// into equal parts so that u_i changes by at most CELL_SWEEP across each, judged from u_i'
    /// and u_i'' at its ends. One grid serves both searches. [`Self::scan`] brackets the roots
    /// in every part, each with a bound on |x| there; after the pass the brackets are refined
    /// from the highest bound down while it exceeds the peak found so far.
    pub(super) fn joint_peaks(&self, i: usize) -> [Peak; 2] {
        self.joint_maxima(i, 1).map(|m| m[0])
    }

    /// [`Self::joint_peaks`] keeping the `keep` (at most [`MAX_RATE_MAXIMA`]) largest local maxima
    /// of |θ'_i| and of |θ''_i| (the ends included), largest first; places left over hold 0
    /// at τ = 0. With more than one kept, no root is pruned by the grid's largest value, only
    /// by the last kept.
    pub(super) fn joint_maxima(&self, i: usize, keep: usize) -> [[Peak; MAX_RATE_MAXIMA]; 2] {
        let c = &self.coeffs[i * self.k..(i + 1) * self.k];
        if self.du[i] == 0.0 && c.iter().all(|&c| c == 0.0) {
            // At rest: θ' and θ'' vanish everywhere (and so would the f searched).
            return [[Peak::at(0.0, 0.0); MAX_RATE_MAXIMA]; 2];
        }
        // Splines: uniform cells, the knots among their ends (u_i is one quintic per segment).
        let segments = self.shape.segments();
        let cells = match segments {
            None => CELLS_PER_DEGREE * (5 + self.k) + CELLS_EXTRA,
            Some(m) => m * CELLS_PER_SEGMENT.max(SPLINE_CELLS.div_ceil(m)),
        };
        let (sd, cd) = (std::f64::consts::FRAC_PI_2 / cells as f64).sin_cos();
        let (mut sj, mut cj) = (0.0f64, 1.0f64);
        let mut a = self.point(i, 0.0);
        let mut searches = [
            Search::new(0.0, a.x(0), keep),
            Search::new(0.0, a.x(1), keep),
        ];
        for j in 1..=cells {
            (sj, cj) = (sj * cd + cj * sd, cj * cd - sj * sd);
            let tb = if j == cells {
                1.0
            } else if segments.is_some() {
                j as f64 / cells as f64
            } else {
                sj * sj
            };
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
                        search.offer(&cur, r);
                    }
                }
                prev = cur;
            }
            a = b;
        }
        for (r, search) in searches.iter_mut().enumerate() {
            let len = search.len;
            search.brackets[..len].sort_unstable_by(|p, q| q.bound.total_cmp(&p.bound));
            let brackets = search.brackets;
            for bracket in &brackets[..len] {
                if bracket.bound <= search.least() {
                    break;
                }
                let root = self.refine(i, r, bracket);
                search.offer_root(&root, r);
            }
        }
        searches.map(|s| s.peaks)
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
                search.offer(&m, r);
            }
            self.scan(i, r, a, &m, depth + 1, search);
            self.scan(i, r, &m, b, depth + 1, search);
        } else if crossing {
            let bound = if split {
                f64::INFINITY
            } else {
                (a.x(r).abs() + 2.0 * fa.abs() * h).min(b.x(r).abs() + 2.0 * fb.abs() * h)
            };
            if bound < search.cutoff() {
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
                search.offer_root(&root, r);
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

    /// The largest local maxima of |θ̇_i| and of |θ̈_i| per joint over [0, t_f] (the ends
    /// included), as many as its shape holds as rows ([`super::Shape::rate_maxima`]), largest
    /// first, each exact like [`Self::rate_peaks`] (whose peak is the first); places left over
    /// hold 0 at t = 0. A limit held at several humps of one joint's rate is smooth only as
    /// one constraint per hump.
    pub fn rate_maxima(&self) -> (Vec<Vec<Peak>>, Vec<Vec<Peak>>) {
        let n = self.dof();
        let inv = 1.0 / self.tf;
        let keep = self.shape.rate_maxima();
        let scaled = |m: &[Peak], s: f64| -> Vec<Peak> {
            m[..keep]
                .iter()
                .map(|p| Peak {
                    value: p.value * s,
                    t: p.t * self.tf,
                    sign: p.sign,
                })
                .collect()
        };
        (0..n)
            .map(|i| {
                let [v, a] = self.joint_maxima(i, keep);
                (scaled(&v, inv), scaled(&a, inv * inv))
            })
            .unzip()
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
}
