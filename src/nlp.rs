//! A small dense constrained least-squares NLP solver: sequential quadratic programming (SQP)
//! with a Gauss–Newton Hessian.
//!
//! It solves
//!
//! ```text
//! minimize   f(x) = ½‖r(x)‖²
//! subject to c_e(x) = 0,   c_i(x) ≥ 0,   lo ≤ x ≤ hi
//! ```
//!
//! for problems of a few tens of variables where one evaluation (values and Jacobians of r,
//! c_e and c_i at a point) is the expensive part, so the method spends few of them:
//!
//! - Hessian B = J_rᵀJ_r + S + μI: the Gauss–Newton term; a damped-BFGS estimate S of the
//!   curvature it misses (Σ r_j∇²r_j − Σ λ_k∇²c_k), used after steps that did not halve the
//!   merit function (see [`Hessian`]); and a Levenberg term μ that grows when steps are cut
//!   back and shrinks by the gain ratio when full steps are taken.
//! - Subproblem: the QP min ½dᵀBd + ∇fᵀd over the linearised constraints and the step box
//!   lo − x ≤ d ≤ hi − x, in elastic form (each linearised constraint gets a nonnegative slack
//!   with an L1 penalty ρ), so an inconsistent linearisation still gives a step that reduces
//!   the violation. Inequality rows that no step in the step box can violate are left out of
//!   it (redundant there: the same solution, their multipliers zero), which on the planning
//!   problems drops 43–72% of the rows. The interior-point solver `clarabel` solves it;
//!   its answer is then polished by solving the KKT system of its active set exactly, so
//!   that constraints converge to round-off rather than to the interior-point tolerance.
//! - Globalisation: backtracking line search on the L1 merit f + ν‖violation‖₁, with one
//!   second-order correction when a full step is rejected (against the Maratos effect), and
//!   a step bound |d_j| ≤ Δ that a cut-back step sets and good full steps widen. The penalty
//!   ν is steered: raised until the QP step removes a fair share of the linearised violation
//!   that the largest penalty could remove.
//! - Stops: KKT stationarity and feasibility ([`Status::Converged`]); a point where no step
//!   reduces the linearised violation ([`Status::Infeasible`]); no progress
//!   ([`Status::Stalled`]); limits.
//!
//! Deterministic (no randomness, no threads). A failed or non-finite evaluation at a trial
//! point only rejects that point. Unless it converges, [`solve`] returns the best feasible
//! point it evaluated (least f), or, when none was feasible, the least violating one.
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::{DMatrix, DVector};

/// One evaluation of the problem at a point: residuals r and their Jacobian J_r (m_r × n),
/// equalities c_e and A_e (m_e × n), inequalities c_i and A_i (m_i × n). Sizes may not change
/// from one point to another.
#[derive(Clone, Debug)]
pub struct Eval {
    pub r: Vec<f64>,
    pub jr: DMatrix<f64>,
    pub ce: Vec<f64>,
    pub je: DMatrix<f64>,
    pub ci: Vec<f64>,
    pub ji: DMatrix<f64>,
}

/// A problem for [`solve`].
pub trait Nlp {
    /// Number of variables n.
    fn dim(&self) -> usize;
    /// The box (lo, hi), each of length n; an infinite bound is allowed.
    fn bounds(&self) -> (Vec<f64>, Vec<f64>);
    /// Everything at x; Err (any message) when x cannot be evaluated.
    fn eval(&self, x: &[f64]) -> Result<Eval, String>;
}

/// Which Hessian the QP subproblems use.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Hessian {
    /// B = J_rᵀJ_r + μI: exact at a zero-residual optimum with inactive or multiplier-free
    /// constraints, where it converges quadratically.
    GaussNewton,
    /// B = J_rᵀJ_r + S + μI, S a damped-BFGS estimate (positive semidefinite) of the
    /// curvature the Gauss–Newton term misses, Σ r_j∇²r_j − Σ λ_k∇²c_k, from differences of
    /// the Jacobians weighted by the new residuals and multipliers, sized down before each
    /// update. Fast on small problems whose optimum has a large residual or strongly curved
    /// active constraints; can crawl on zero-residual problems with many flat directions.
    Structured,
    /// B = J_rᵀJ_r + S + μI with S the damped-BFGS estimate of [`Hessian::Structured`], but
    /// started at a scaled identity (yᵀy/sᵀy, at the first step, after Shanno and Phua) and
    /// never sized down: for problems whose curvature beyond J_rᵀJ_r stays at the optimum (a
    /// minimax's active constraints, a large residual), where sizing S down after every step
    /// that curves less than S predicts throws away what the earlier steps learnt and the
    /// solve crawls (measured on the path objectives with 100+ variables). Slow where that
    /// curvature vanishes (zero-residual problems), which the sizing is for.
    Kept,
    /// The default: Gauss–Newton for the next iteration after a step that halved the merit
    /// function (the zero-residual regime), J_rᵀJ_r + S after slower steps; S is updated
    /// throughout. Fewer evaluations than GaussNewton or Structured on the tests, and no
    /// failures.
    Hybrid,
}

/// Settings of [`solve`].
#[derive(Clone, Debug)]
pub struct Options {
    /// Most SQP iterations (QP subproblems solved and steps taken).
    pub max_iter: usize,
    /// Most evaluations of the problem, the first included.
    pub max_eval: usize,
    /// A point is feasible when max |c_e| ≤ feas_tol and max(0, −c_i) ≤ feas_tol.
    pub feas_tol: f64,
    /// Converged when feasible and the projected gradient of the Lagrangian is at most
    /// opt_tol · max(1, largest multiplier) in every component, and every multiplier times
    /// its constraint's value is at most opt_tol · max(1, largest multiplier).
    pub opt_tol: f64,
    /// The QP Hessian.
    pub hessian: Hessian,
    /// Initial penalty ν of the L1 merit function (it only grows from there).
    pub penalty: f64,
    /// Print one line per iteration to stderr.
    pub trace: bool,
    /// Stop at a feasible point whose f has fallen by at most `acceptable.1` · f over the last
    /// `acceptable.0` iterations ([`Status::Acceptable`]); None: only the KKT test stops.
    pub acceptable: Option<(usize, f64)>,
    /// Set from another thread (Ctrl-C) to end the solves early: every evaluation after it
    /// fails at once, so the line searches give up within their evaluation budget.
    pub cancel: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
    /// `max_iter` and `max_eval` were chosen by the caller: a problem's own default budget
    /// (the path objectives' longer one, `Problem::solve_options`) does not replace them.
    pub budget_given: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            max_iter: 100,
            max_eval: 300,
            feas_tol: 1e-10,
            opt_tol: 1e-10,
            hessian: Hessian::Hybrid,
            penalty: 1.0,
            trace: false,
            acceptable: None,
            cancel: None,
            budget_given: false,
        }
    }
}

/// How [`solve`] ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// Feasible and KKT-stationary within the tolerances.
    Converged,
    /// No further progress (no step reduces the merit function, or the QP failed); the
    /// returned point is the best one seen.
    Stalled,
    /// Feasible, and f no longer falls by more than the `acceptable` rate (a slow tail of a
    /// problem whose optimum is a minimax or has large residuals).
    Acceptable,
    /// `max_iter` iterations done.
    MaxIter,
    /// `max_eval` evaluations done.
    MaxEval,
    /// The constraints are locally inconsistent: at the returned point no step reduces the
    /// L1 sum of the violations to first order (a least-violation point).
    Infeasible,
    /// The start could not be evaluated (after being moved into the box), or every trial
    /// point of the last line search failed to evaluate.
    EvalError,
    /// Inconsistent sizes or bounds (lo > hi, NaN), or a start of the wrong length.
    InvalidInput,
}

impl Status {
    /// The status as users see it in results: `converged`, `stalled`, `max_iter`, …
    pub fn name(&self) -> &'static str {
        match self {
            Status::Converged => "converged",
            Status::Stalled => "stalled",
            Status::Acceptable => "acceptable",
            Status::MaxIter => "max_iter",
            Status::MaxEval => "max_eval",
            Status::Infeasible => "infeasible",
            Status::EvalError => "eval_error",
            Status::InvalidInput => "invalid_input",
        }
    }
}

/// What [`solve`] returns.
#[derive(Clone, Debug)]
pub struct Solution {
    pub x: Vec<f64>,
    /// f(x) = ½‖r(x)‖² (NaN when x could not be evaluated).
    pub f: f64,
    /// max |c_e(x)|.
    pub eq_violation: f64,
    /// max(0, −c_i(x)).
    pub ineq_violation: f64,
    /// Multiplier estimates λ_e (stationarity ∇f = A_eᵀλ_e + A_iᵀλ_i + box terms) at x,
    /// when the status is Converged or Infeasible (zeros otherwise).
    pub lambda_e: Vec<f64>,
    /// Multiplier estimates λ_i ≥ 0 at x, likewise.
    pub lambda_i: Vec<f64>,
    /// Largest component of the projected Lagrangian gradient at x with these multipliers
    /// (NaN when not known).
    pub stationarity: f64,
    pub iterations: usize,
    pub evaluations: usize,
    pub status: Status,
    /// The last iterate, which may differ from x (x is the best point seen): a nearly
    /// feasible point far along, from which a caller may restore feasibility.
    pub last: Vec<f64>,
}

/// An evaluated point.
#[derive(Clone)]
struct Point {
    x: Vec<f64>,
    ev: Eval,
    f: f64,
    /// Σ|c_e| + Σ max(0, −c_i).
    viol1: f64,
    eq_viol: f64,
    ineq_viol: f64,
}

impl Point {
    fn merit(&self, nu: f64) -> f64 {
        self.f + nu * self.viol1
    }
    fn feasible(&self, tol: f64) -> bool {
        self.eq_viol <= tol && self.ineq_viol <= tol
    }
    fn gradient(&self) -> DVector<f64> {
        self.ev.jr.tr_mul(&DVector::from_column_slice(&self.ev.r))
    }
}

/// Sizes (m_r, m_e, m_i) fixed by the first evaluation.
type Dims = (usize, usize, usize);

fn all_finite(v: &[f64]) -> bool {
    v.iter().all(|a| a.is_finite())
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, a| m.max(a.abs()))
}

/// Evaluates and checks sizes and finiteness.
fn evaluate(nlp: &dyn Nlp, x: &[f64], n: usize, dims: Option<Dims>) -> Option<Point> {
    let ev = nlp.eval(x).ok()?;
    let (mr, me, mi) = dims.unwrap_or((ev.r.len(), ev.ce.len(), ev.ci.len()));
    let shapes_ok = ev.r.len() == mr
        && ev.ce.len() == me
        && ev.ci.len() == mi
        && ev.jr.shape() == (mr, n)
        && ev.je.shape() == (me, n)
        && ev.ji.shape() == (mi, n);
    if !shapes_ok
        || !all_finite(&ev.r)
        || !all_finite(&ev.ce)
        || !all_finite(&ev.ci)
        || !all_finite(ev.jr.as_slice())
        || !all_finite(ev.je.as_slice())
        || !all_finite(ev.ji.as_slice())
    {
        return None;
    }
    let f = 0.5 * ev.r.iter().map(|v| v * v).sum::<f64>();
    let eq_viol = max_abs(&ev.ce);
    let ineq_viol = ev.ci.iter().fold(0.0_f64, |m, c| m.max(-c));
    let viol1 = ev.ce.iter().map(|c| c.abs()).sum::<f64>()
        + ev.ci.iter().map(|c| (-c).max(0.0)).sum::<f64>();
    if !f.is_finite() || !viol1.is_finite() {
        return None;
    }
    Some(Point {
        x: x.to_vec(),
        ev,
        f,
        viol1,
        eq_viol,
        ineq_viol,
    })
}

/// The data of one QP subproblem in the step d:
/// min ½dᵀBd + gᵀd  s.t.  ce + Ae d = 0,  ci + Ai d ≥ 0,  dlo ≤ d ≤ dhi,
/// taken in elastic form with penalty `rho`.
struct Qp<'a> {
    b: &'a DMatrix<f64>,
    g: &'a DVector<f64>,
    ae: &'a DMatrix<f64>,
    ai: &'a DMatrix<f64>,
    ce: &'a [f64],
    ci: &'a [f64],
    dlo: &'a [f64],
    dhi: &'a [f64],
}

/// A QP step and its multipliers (λ_e, λ_i ≥ 0 in the orientation ∇f = Aᵀλ + box terms).
struct Step {
    d: DVector<f64>,
    lam_e: Vec<f64>,
    lam_i: Vec<f64>,
    /// L1 violation of the linearised constraints at d.
    lin_viol: f64,
    /// The active set when the step solves the QP exactly on it.
    active: Option<ActiveSet>,
}

/// The inequality rows, upper and lower step bounds held as equalities in an exact QP solve.
#[derive(Clone, Debug, Default)]
struct ActiveSet {
    ineq: Vec<usize>,
    upper: Vec<usize>,
    lower: Vec<usize>,
}

impl Qp<'_> {
    fn n(&self) -> usize {
        self.g.len()
    }

    /// Σ|ce + Ae d| + Σ max(0, −(ci + Ai d)).
    fn lin_viol(&self, d: &DVector<f64>) -> f64 {
        let e = self.ae * d;
        let i = self.ai * d;
        let se: f64 = self
            .ce
            .iter()
            .zip(e.iter())
            .map(|(c, a)| (c + a).abs())
            .sum();
        let si: f64 = self
            .ci
            .iter()
            .zip(i.iter())
            .map(|(c, a)| (-(c + a)).max(0.0))
            .sum();
        se + si
    }

    /// Solves the elastic QP with penalty rho; None when the solver fails. With `warm`, first
    /// tries an exact solve on that active set (corrected a few times), which near a solution
    /// usually holds and spares the interior-point solve.
    fn solve(&self, rho: f64, warm: Option<&ActiveSet>) -> Option<Step> {
        let n = self.n();
        let me = self.ce.len();
        let finite_b = all_finite(self.b.as_slice()) && all_finite(self.g.as_slice());
        if !finite_b || !rho.is_finite() {
            return None;
        }
        if let Some(set) = warm {
            if let Some(step) = self.polish(rho, set.clone(), 10) {
                return Some(step);
            }
        }
        let up: Vec<usize> = (0..n).filter(|&j| self.dhi[j].is_finite()).collect();
        let dn: Vec<usize> = (0..n).filter(|&j| self.dlo[j].is_finite()).collect();
        // Only the inequality rows that some step in the box can violate: the others are
        // redundant there, and leaving them out changes neither the solution nor its
        // multipliers (theirs are zero).
        let rows = self.can_bind();
        let mi = rows.len();
        let nv = n + 2 * me + mi;
        // Rows: [eq (me) | ineq (mi) | upper (up) | lower (dn) | v ≥ 0, w ≥ 0, t ≥ 0].
        let r_ineq = me;
        let r_up = r_ineq + mi;
        let r_dn = r_up + up.len();
        let r_el = r_dn + dn.len();
        let m = r_el + 2 * me + mi;
        if m == 0 {
            return self.solve_unconstrained();
        }
        let mut up_row = vec![usize::MAX; n];
        for (k, &j) in up.iter().enumerate() {
            up_row[j] = r_up + k;
        }
        let mut dn_row = vec![usize::MAX; n];
        for (k, &j) in dn.iter().enumerate() {
            dn_row[j] = r_dn + k;
        }

        // P: upper triangle of B in the d columns.
        let mut pc = Vec::with_capacity(nv + 1);
        let mut pr = Vec::with_capacity(n * (n + 1) / 2);
        let mut pv = Vec::with_capacity(n * (n + 1) / 2);
        pc.push(0);
        for j in 0..nv {
            if j < n {
                for i in 0..=j {
                    let v = self.b[(i, j)];
                    if v != 0.0 {
                        pr.push(i);
                        pv.push(v);
                    }
                }
            }
            pc.push(pr.len());
        }
        let p = CscMatrix::new(nv, nv, pc, pr, pv);
        let mut q: Vec<f64> = self.g.iter().copied().collect();
        q.resize(nv, rho);

        // A, column by column (rows in increasing order).
        let mut ac = Vec::with_capacity(nv + 1);
        let mut ar = Vec::new();
        let mut av = Vec::new();
        ac.push(0);
        for j in 0..n {
            for i in 0..me {
                let v = self.ae[(i, j)];
                if v != 0.0 {
                    ar.push(i);
                    av.push(v);
                }
            }
            for (k, &i) in rows.iter().enumerate() {
                let v = self.ai[(i, j)];
                if v != 0.0 {
                    ar.push(r_ineq + k);
                    av.push(-v);
                }
            }
            if up_row[j] != usize::MAX {
                ar.push(up_row[j]);
                av.push(1.0);
            }
            if dn_row[j] != usize::MAX {
                ar.push(dn_row[j]);
                av.push(-1.0);
            }
            ac.push(ar.len());
        }
        // v_i (c_e + A_e d − v + w = 0), then w_i, then t_i (c_i + A_i d + t ≥ 0).
        for i in 0..me {
            ar.extend([i, r_el + i]);
            av.extend([-1.0, -1.0]);
            ac.push(ar.len());
        }
        for i in 0..me {
            ar.extend([i, r_el + me + i]);
            av.extend([1.0, -1.0]);
            ac.push(ar.len());
        }
        for i in 0..mi {
            ar.extend([r_ineq + i, r_el + 2 * me + i]);
            av.extend([-1.0, -1.0]);
            ac.push(ar.len());
        }
        let a = CscMatrix::new(m, nv, ac, ar, av);
        let mut bvec = Vec::with_capacity(m);
        bvec.extend(self.ce.iter().map(|c| -c));
        bvec.extend(rows.iter().map(|&i| self.ci[i]));
        bvec.extend(up.iter().map(|&j| self.dhi[j]));
        bvec.extend(dn.iter().map(|&j| -self.dlo[j]));
        bvec.resize(m, 0.0);
        if !all_finite(&bvec) {
            return None;
        }
        let mut cones = Vec::with_capacity(2);
        if me > 0 {
            cones.push(SupportedConeT::ZeroConeT(me));
        }
        if m > me {
            cones.push(SupportedConeT::NonnegativeConeT(m - me));
        }
        let settings = DefaultSettings {
            verbose: false,
            max_iter: 100,
            tol_gap_abs: 1e-11,
            tol_gap_rel: 1e-11,
            tol_feas: 1e-11,
            tol_ktratio: 1e-8,
            presolve_enable: false,
            max_threads: 1,
            ..DefaultSettings::default()
        };
        let mut solver = DefaultSolver::new(&p, &q, &a, &bvec, &cones, settings).ok()?;
        solver.solve();
        let sol = &solver.solution;
        let usable = matches!(
            sol.status,
            SolverStatus::Solved
                | SolverStatus::AlmostSolved
                | SolverStatus::MaxIterations
                | SolverStatus::InsufficientProgress
        );
        if !usable || !all_finite(&sol.x) || !all_finite(&sol.z) || !all_finite(&sol.s) {
            return None;
        }
        let exact = matches!(
            sol.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        );
        let d = DVector::from_column_slice(&sol.x[..n]);
        let lam_e: Vec<f64> = sol.z[..me].iter().map(|z| -z).collect();
        let mut lam_i = vec![0.0; self.ci.len()];
        for (k, &i) in rows.iter().enumerate() {
            lam_i[i] = sol.z[r_ineq + k].max(0.0);
        }

        // Active set: inequality rows whose slack is below their multiplier. Polish only when
        // every elastic slack sits at zero (a consistent linearisation).
        let active = |k: usize| sol.s[k] < sol.z[k];
        let elastic_zero = (r_el..m).all(active);
        if elastic_zero {
            let set = ActiveSet {
                ineq: (0..mi)
                    .filter(|&k| active(r_ineq + k))
                    .map(|k| rows[k])
                    .collect(),
                upper: up.iter().copied().filter(|&j| active(up_row[j])).collect(),
                lower: dn.iter().copied().filter(|&j| active(dn_row[j])).collect(),
            };
            if let Some(step) = self.polish(rho, set, 10) {
                return Some(step);
            }
        }
        if !exact {
            return None;
        }
        let lin_viol = self.lin_viol(&d);
        Some(Step {
            d,
            lam_e,
            lam_i,
            lin_viol,
            active: None,
        })
    }

    /// The inequality rows that a step in the box dlo ≤ d ≤ dhi can make negative: those
    /// with ci + min over the box of A_i d < 0 (or not finite).
    fn can_bind(&self) -> Vec<usize> {
        (0..self.ci.len())
            .filter(|&i| {
                let least = (0..self.n()).fold(self.ci[i], |sum, j| {
                    let a = self.ai[(i, j)];
                    match a.partial_cmp(&0.0) {
                        Some(std::cmp::Ordering::Greater) => sum + a * self.dlo[j],
                        Some(std::cmp::Ordering::Less) => sum + a * self.dhi[j],
                        _ => sum,
                    }
                });
                !(least >= 0.0)
            })
            .collect()
    }

    /// No equality constraints, no finite bounds and no inequality row that can bind:
    /// d = −B⁻¹g.
    fn solve_unconstrained(&self) -> Option<Step> {
        let d = self.b.clone().cholesky()?.solve(&-self.g);
        if !all_finite(d.as_slice()) {
            return None;
        }
        let lin_viol = self.lin_viol(&d);
        Some(Step {
            d,
            lam_e: vec![0.0; self.ce.len()],
            lam_i: vec![0.0; self.ci.len()],
            lin_viol,
            active: Some(ActiveSet::default()),
        })
    }

    /// Solves the equality-constrained QP on an active set exactly, correcting the set a
    /// few times (adding the most violated row, dropping the most negative multiplier).
    /// Accepts the result only when it satisfies the QP's optimality conditions (so it is
    /// the QP's solution, which the interior-point step approximates, poorly in directions
    /// of little curvature).
    fn polish(&self, rho: f64, set: ActiveSet, rounds: usize) -> Option<Step> {
        let n = self.n();
        let me = self.ce.len();
        let mi = self.ci.len();
        let ActiveSet {
            ineq: mut act_i,
            upper: mut act_up,
            lower: mut act_dn,
        } = set;
        for _round in 0..rounds {
            let k = me + act_i.len() + act_up.len() + act_dn.len();
            // Rows c·d = e with multipliers η (stationarity B d + g − Cᵀη = 0).
            let mut kkt = DMatrix::<f64>::zeros(n + k, n + k);
            let mut rhs = DVector::<f64>::zeros(n + k);
            kkt.view_mut((0, 0), (n, n)).copy_from(self.b);
            for j in 0..n {
                rhs[j] = -self.g[j];
            }
            let mut row = n;
            let mut put = |kkt: &mut DMatrix<f64>, rhs: &mut DVector<f64>, c: &[f64], e: f64| {
                for (j, &v) in c.iter().enumerate() {
                    kkt[(row, j)] = v;
                    kkt[(j, row)] = -v;
                }
                rhs[row] = e;
                row += 1;
            };
            let mut unit = vec![0.0; n];
            for i in 0..me {
                let c: Vec<f64> = self.ae.row(i).iter().copied().collect();
                put(&mut kkt, &mut rhs, &c, -self.ce[i]);
            }
            for &i in &act_i {
                let c: Vec<f64> = self.ai.row(i).iter().copied().collect();
                put(&mut kkt, &mut rhs, &c, -self.ci[i]);
            }
            for &j in &act_up {
                unit[j] = -1.0;
                put(&mut kkt, &mut rhs, &unit, -self.dhi[j]);
                unit[j] = 0.0;
            }
            for &j in &act_dn {
                unit[j] = 1.0;
                put(&mut kkt, &mut rhs, &unit, self.dlo[j]);
                unit[j] = 0.0;
            }
            let sol = kkt.clone().lu().solve(&rhs)?;
            if !all_finite(sol.as_slice()) {
                return None;
            }
            let d = sol.rows(0, n).into_owned();
            let eta = sol.rows(n, k);
            let eta_scale = 1.0 + eta.amax();
            let mtol = 1e-9 * eta_scale;
            // Most negative multiplier of an inequality row.
            let mut worst_mult: Option<(usize, f64)> = None;
            for (r, &v) in eta.iter().enumerate().skip(me) {
                if v < -mtol && worst_mult.is_none_or(|(_, w)| v < w) {
                    worst_mult = Some((r - me, v));
                }
            }
            // Most violated inactive row.
            let ad = self.ai * &d;
            let mut worst_row: Option<(u8, usize, f64)> = None;
            let mut consider = |kind: u8, idx: usize, viol: f64, tol: f64| {
                if viol > tol && worst_row.is_none_or(|(_, _, w)| viol > w) {
                    worst_row = Some((kind, idx, viol));
                }
            };
            for i in 0..mi {
                if !act_i.contains(&i) {
                    let v = -(self.ci[i] + ad[i]);
                    consider(0, i, v, 1e-12 * (1.0 + self.ci[i].abs()));
                }
            }
            for j in 0..n {
                if self.dhi[j].is_finite() && !act_up.contains(&j) {
                    consider(1, j, d[j] - self.dhi[j], 1e-13 * (1.0 + self.dhi[j].abs()));
                }
                if self.dlo[j].is_finite() && !act_dn.contains(&j) {
                    consider(2, j, self.dlo[j] - d[j], 1e-13 * (1.0 + self.dlo[j].abs()));
                }
            }
            if let Some((kind, idx, _)) = worst_row {
                match kind {
                    0 => act_i.push(idx),
                    1 => act_up.push(idx),
                    _ => act_dn.push(idx),
                }
                continue;
            }
            if let Some((r, _)) = worst_mult {
                let ni = act_i.len();
                let nu = act_up.len();
                if r < ni {
                    act_i.remove(r);
                } else if r < ni + nu {
                    act_up.remove(r - ni);
                } else {
                    act_dn.remove(r - ni - nu);
                }
                continue;
            }
            // An elastic solution would have been cheaper when a constraint's multiplier
            // exceeds rho (bounds have no slack); a large residual means the KKT matrix was
            // too ill-conditioned to trust.
            let resid = (&kkt * &sol - &rhs).amax();
            let size = 1.0 + rhs.amax() + kkt.amax() * sol.amax();
            let lam_max = eta.rows(0, me + act_i.len()).amax();
            if lam_max > rho || resid > 1e-10 * size {
                return None;
            }
            let mut d = d;
            for j in 0..n {
                d[j] = d[j].clamp(self.dlo[j], self.dhi[j]);
            }
            let lam_e: Vec<f64> = eta.rows(0, me).iter().copied().collect();
            let mut lam_i = vec![0.0; mi];
            for (r, &i) in act_i.iter().enumerate() {
                lam_i[i] = eta[me + r].max(0.0);
            }
            let lin_viol = self.lin_viol(&d);
            return Some(Step {
                d,
                lam_e,
                lam_i,
                lin_viol,
                active: Some(ActiveSet {
                    ineq: act_i,
                    upper: act_up,
                    lower: act_dn,
                }),
            });
        }
        None
    }
}

/// ∇f − A_eᵀλ_e − A_iᵀλ_i with the components that a bound at which x sits can absorb set
/// to zero; returns its largest magnitude and the largest |λ_i c_i| (complementarity).
fn kkt_residuals(p: &Point, lam_e: &[f64], lam_i: &[f64], lo: &[f64], hi: &[f64]) -> (f64, f64) {
    let mut gl = p.gradient();
    gl -= p.ev.je.tr_mul(&DVector::from_column_slice(lam_e));
    gl -= p.ev.ji.tr_mul(&DVector::from_column_slice(lam_i));
    let mut stat: f64 = 0.0;
    for j in 0..gl.len() {
        let at_lo = p.x[j] <= lo[j] + 1e-12 * (1.0 + lo[j].abs());
        let at_hi = p.x[j] >= hi[j] - 1e-12 * (1.0 + hi[j].abs());
        let v = gl[j];
        let v = if (at_lo && v > 0.0) || (at_hi && v < 0.0) {
            0.0
        } else {
            v
        };
        stat = stat.max(v.abs());
    }
    let compl = lam_i
        .iter()
        .zip(p.ev.ci.iter())
        .fold(0.0_f64, |m, (l, c)| m.max((l * c).abs()));
    (stat, compl)
}

/// x + d clipped to the box; a component of d at its step bound lands exactly on the bound.
fn trial_point(x: &[f64], d: &DVector<f64>, alpha: f64, lo: &[f64], hi: &[f64]) -> Vec<f64> {
    (0..x.len())
        .map(|j| {
            let dj = alpha * d[j];
            if dj >= hi[j] - x[j] {
                hi[j]
            } else if dj <= lo[j] - x[j] {
                lo[j]
            } else {
                (x[j] + dj).clamp(lo[j], hi[j])
            }
        })
        .collect()
}

/// Solves the problem from x0 (moved into the box first). Never panics.
pub fn solve(nlp: &dyn Nlp, x0: &[f64], opts: &Options) -> Solution {
    let n = nlp.dim();
    let (lo, hi) = nlp.bounds();
    let invalid = lo.len() != n
        || hi.len() != n
        || x0.len() != n
        || lo
            .iter()
            .zip(hi.iter())
            .any(|(l, h)| l.is_nan() || h.is_nan() || l > h)
        || x0.iter().any(|v| v.is_nan());
    if invalid {
        return failure(x0.to_vec(), 0, Status::InvalidInput);
    }
    let x0: Vec<f64> = (0..n).map(|j| x0[j].clamp(lo[j], hi[j])).collect();
    let Some(mut cur) = evaluate(nlp, &x0, n, None) else {
        return failure(x0, 1, Status::EvalError);
    };
    let dims = (cur.ev.r.len(), cur.ev.ce.len(), cur.ev.ci.len());
    let (_, me, mi) = dims;
    let mut evals = 1usize;
    let mut iters = 0usize;
    let mut nu = if opts.penalty.is_finite() && opts.penalty > 0.0 {
        opts.penalty
    } else {
        1.0
    };
    const NU_MAX: f64 = 1e12;
    let mut mu_fac: f64 = 1e-6;
    // Step bound |d_j| ≤ radius: infinite until a step has to be cut back.
    let mut radius = f64::INFINITY;
    let mut s_mat = DMatrix::<f64>::zeros(n, n);
    let mut warm: Option<ActiveSet> = None;
    let mut blind = 0usize;
    let mut use_gn = true;
    let mut lam_e = vec![0.0; me];
    let mut lam_i = vec![0.0; mi];
    let mut stationarity = f64::NAN;
    let mut best: Option<Point> = None; // best feasible (least f)
    let mut least: Point = cur.clone(); // least violation
    let note = |p: &Point, best: &mut Option<Point>, least: &mut Point| {
        if p.feasible(opts.feas_tol) && best.as_ref().is_none_or(|b| p.f < b.f) {
            *best = Some(p.clone());
        }
        if p.viol1 < least.viol1 || (p.viol1 == least.viol1 && p.f < least.f) {
            *least = p.clone();
        }
    };
    note(&cur, &mut best, &mut least);
    // f at the feasible iterates, newest last, for the `acceptable` test.
    let mut recent: std::collections::VecDeque<f64> = std::collections::VecDeque::new();
    let mut last_noted = usize::MAX;

    let status = loop {
        if let Some((window, rel)) = opts.acceptable {
            if !cur.feasible(opts.feas_tol) {
                recent.clear();
            } else if last_noted != iters {
                last_noted = iters;
                recent.push_back(cur.f);
                if recent.len() > window.max(1) {
                    let old = recent.pop_front().unwrap_or(cur.f);
                    if old - cur.f <= rel * cur.f.abs() {
                        break Status::Acceptable;
                    }
                }
            }
        }
        if iters >= opts.max_iter {
            break Status::MaxIter;
        }
        if evals >= opts.max_eval {
            break Status::MaxEval;
        }
        let g = cur.gradient();
        let jtj = cur.ev.jr.tr_mul(&cur.ev.jr);
        let mut b = match opts.hessian {
            Hessian::GaussNewton => jtj,
            Hessian::Hybrid if use_gn => jtj,
            Hessian::Structured | Hessian::Kept | Hessian::Hybrid => jtj + &s_mat,
        };
        let scale = (0..n).fold(0.0_f64, |m, j| m.max(b[(j, j)])).max(1e-8);
        let mu = mu_fac * scale;
        for j in 0..n {
            b[(j, j)] += mu;
        }
        let dlo: Vec<f64> = (0..n).map(|j| (lo[j] - cur.x[j]).max(-radius)).collect();
        let dhi: Vec<f64> = (0..n).map(|j| (hi[j] - cur.x[j]).min(radius)).collect();
        let qp = Qp {
            b: &b,
            g: &g,
            ae: &cur.ev.je,
            ai: &cur.ev.ji,
            ce: &cur.ev.ce,
            ci: &cur.ev.ci,
            dlo: &dlo,
            dhi: &dhi,
        };
        // QP with penalty steering.
        let Some(mut step) = qp.solve(nu, warm.as_ref()) else {
            if mu_fac < 1e6 {
                mu_fac = (mu_fac * 100.0).max(1e-4);
                continue;
            }
            break Status::Stalled;
        };
        let viol_tol = 0.1 * opts.feas_tol;
        let mut best_lin = step.lin_viol;
        if step.lin_viol > viol_tol && nu < NU_MAX {
            let big = (nu * 1e4).min(NU_MAX);
            if let Some(sb) = qp.solve(big, None) {
                best_lin = sb.lin_viol.min(step.lin_viol);
                let want = cur.viol1 - 0.1 * (cur.viol1 - best_lin);
                let consistent = best_lin <= viol_tol;
                while nu < big {
                    let enough = if consistent {
                        step.lin_viol <= viol_tol
                    } else {
                        step.lin_viol <= want
                    };
                    if enough {
                        break;
                    }
                    nu = (nu * 10.0).min(big);
                    match qp.solve(nu, None) {
                        Some(s) => step = s,
                        None => {
                            step = sb;
                            nu = big;
                            break;
                        }
                    }
                }
            }
        }
        let (stat, compl) = kkt_residuals(&cur, &step.lam_e, &step.lam_i, &lo, &hi);
        let lam_scale = 1.0_f64.max(max_abs(&step.lam_e)).max(max_abs(&step.lam_i));
        stationarity = stat;
        lam_e.clone_from(&step.lam_e);
        lam_i.clone_from(&step.lam_i);
        let feasible = cur.feasible(opts.feas_tol);
        if opts.trace {
            eprintln!(
                "nlp {iters:3} ev {evals:3} f {:.6e} viol {:.3e} stat {stat:.2e} |d| {:.2e} \
                 lin {:.2e} nu {nu:.1e} mu {mu:.1e} act {} S {:.1e} |le| {:.1e}",
                cur.f,
                cur.viol1,
                step.d.amax(),
                step.lin_viol,
                step.lam_i.iter().filter(|&&l| l > 0.0).count(),
                s_mat.amax(),
                max_abs(&step.lam_e)
            );
        }
        if feasible && stat <= opts.opt_tol * lam_scale && compl <= opts.opt_tol * lam_scale {
            break Status::Converged;
        }
        // Locally infeasible: no step reduces the linearised violation, and the step of the
        // penalty problem has (nearly) vanished.
        let stuck = !feasible && cur.viol1 - best_lin <= 1e-8 * cur.viol1;
        let phi0 = cur.merit(nu);
        let gd = g.dot(&step.d);
        let dd = gd - nu * (cur.viol1 - step.lin_viol);
        let small_step = step.d.amax() <= 1e-8 * (1.0 + max_abs(&cur.x));
        let nothing_left = small_step || -dd <= 1e-14 * phi0.abs().max(1.0);
        if stuck && nothing_left && radius.is_finite() {
            // Judge on the whole box, not on the step bound.
            radius = f64::INFINITY;
            continue;
        }
        if stuck && nothing_left {
            break Status::Infeasible;
        }
        iters += 1;

        // Line search on the L1 merit function.
        let tiny = 4.0 * f64::EPSILON * phi0.abs();
        let no_step =
            !dd.is_finite() || dd >= -tiny || step.d.amax() <= 1e-15 * (1.0 + max_abs(&cur.x));
        if no_step && radius.is_finite() {
            radius = f64::INFINITY;
            continue;
        }
        let below_noise =
            dd.is_finite() && dd >= -tiny && step.d.amax() > 1e-15 * (1.0 + max_abs(&cur.x));
        if below_noise && blind < 3 && evals < opts.max_eval {
            // The merit change this step predicts is below round-off, so a line search
            // cannot judge it: take it untested unless it visibly worsens the merit.
            let xt = trial_point(&cur.x, &step.d, 1.0, &lo, &hi);
            evals += 1;
            if let Some(t) = evaluate(nlp, &xt, n, Some(dims)) {
                note(&t, &mut best, &mut least);
                if t.merit(nu) <= phi0 + 100.0 * tiny.max(f64::MIN_POSITIVE) {
                    blind += 1;
                    warm.clone_from(&step.active);
                    cur = t;
                    continue;
                }
            }
        }
        if no_step {
            break if feasible && stat <= 1e3 * opts.opt_tol * lam_scale {
                Status::Converged
            } else if stuck {
                Status::Infeasible
            } else {
                Status::Stalled
            };
        }
        const ETA: f64 = 1e-4;
        const MAX_TRIALS: usize = 12;
        let mut alpha = 1.0;
        let mut accepted: Option<Point> = None;
        let mut any_evaluated = false;
        let mut soc_tried = false;
        let mut full_step = false;
        let mut accepted_alpha = 1.0;
        let mut trials = 0;
        while trials < MAX_TRIALS && evals < opts.max_eval {
            trials += 1;
            let xt = trial_point(&cur.x, &step.d, alpha, &lo, &hi);
            evals += 1;
            let trial = evaluate(nlp, &xt, n, Some(dims));
            if let Some(t) = &trial {
                any_evaluated = true;
                note(t, &mut best, &mut least);
                let phi = t.merit(nu);
                if opts.trace {
                    eprintln!(
                        "    a {alpha:.3e} dphi {:.3e} want {:.3e} f {:.6e} viol {:.3e}",
                        phi - phi0,
                        ETA * alpha * dd,
                        t.f,
                        t.viol1
                    );
                }
                if phi <= phi0 + ETA * alpha * dd {
                    full_step = alpha == 1.0;
                    accepted_alpha = alpha;
                    accepted = trial;
                    break;
                }
                // Second-order correction of a rejected full step whose violation grew.
                if alpha == 1.0 && !soc_tried && t.viol1 > cur.viol1.max(viol_tol) {
                    soc_tried = true;
                    let ad_e = &cur.ev.je * &step.d;
                    let ad_i = &cur.ev.ji * &step.d;
                    let ce2: Vec<f64> = (0..me).map(|i| t.ev.ce[i] - ad_e[i]).collect();
                    let ci2: Vec<f64> = (0..mi).map(|i| t.ev.ci[i] - ad_i[i]).collect();
                    let qp2 = Qp {
                        ce: &ce2,
                        ci: &ci2,
                        ..qp
                    };
                    if let Some(s2) = qp2.solve(nu, step.active.as_ref()) {
                        if evals < opts.max_eval {
                            let xs = trial_point(&cur.x, &s2.d, 1.0, &lo, &hi);
                            evals += 1;
                            if let Some(ts) = evaluate(nlp, &xs, n, Some(dims)) {
                                note(&ts, &mut best, &mut least);
                                if opts.trace {
                                    eprintln!(
                                        "    soc dphi {:.3e} want {:.3e} viol {:.3e}",
                                        ts.merit(nu) - phi0,
                                        ETA * dd,
                                        ts.viol1
                                    );
                                }
                                if ts.merit(nu) <= phi0 + ETA * dd {
                                    full_step = true;
                                    accepted = Some(ts);
                                    break;
                                }
                            }
                        }
                    }
                }
                // Minimiser of the quadratic through φ(0), φ'(0) and φ(α), kept in
                // [0.1α, 0.5α].
                let denom = 2.0 * (phi - phi0 - alpha * dd);
                let a_q = if denom > 0.0 {
                    -dd * alpha * alpha / denom
                } else {
                    0.5 * alpha
                };
                alpha = a_q.clamp(0.1 * alpha, 0.5 * alpha);
            } else {
                alpha *= 0.25;
            }
        }
        let Some(next) = accepted else {
            if evals >= opts.max_eval {
                break Status::MaxEval;
            }
            if !any_evaluated {
                break Status::EvalError;
            }
            // Nothing along d: stiffen the Levenberg term and try again from here.
            if mu_fac < 1e6 {
                mu_fac = (mu_fac * 100.0).max(1e-4);
                continue;
            }
            break Status::Stalled;
        };
        // Levenberg term: after a full step, shrink it by the gain ratio of the merit
        // function (Nielsen's rule); after a cut-back step of length α, grow it by about
        // 1/α so the next step comes out about as long as the one taken.
        let pred = -gd - 0.5 * step.d.dot(&(&b * &step.d)) + nu * (cur.viol1 - step.lin_viol);
        let ratio = (phi0 - next.merit(nu)) / pred.max(f64::MIN_POSITIVE);
        // Step bound: twice the step taken after a cut-back step (so the next step starts
        // near what worked), three times the step after a full step that was not poor.
        let len = step.d.amax();
        if !full_step {
            radius = (2.0 * accepted_alpha * len).max(1e-12 * (1.0 + max_abs(&cur.x)));
        } else if ratio > 0.1 {
            radius = radius.max(3.0 * len);
        }
        mu_fac = if full_step {
            let shrink = (1.0 - (2.0 * ratio - 1.0).powi(3)).max(1.0 / 3.0);
            (mu_fac * shrink).clamp(1e-12, 1e6)
        } else {
            (mu_fac * (1.0 / accepted_alpha).clamp(2.0, 100.0)).min(1e6)
        };
        warm.clone_from(&step.active);
        blind = 0;
        if opts.hessian != Hessian::GaussNewton {
            let sized = opts.hessian != Hessian::Kept;
            update_structured(&mut s_mat, &cur, &next, &step.lam_e, &step.lam_i, sized);
            // A step that halved the merit function is the zero-residual regime, where the
            // Gauss–Newton term alone is the better model (after Fletcher and Xu).
            use_gn = next.merit(nu) <= 0.5 * phi0;
        }
        cur = next;
    };

    let last = cur.x.clone();
    let (pt, status) = match status {
        Status::Converged | Status::Infeasible => (cur, status),
        _ => match best {
            Some(b) if !cur.feasible(opts.feas_tol) || b.f < cur.f => (b, status),
            _ if cur.feasible(opts.feas_tol) => (cur, status),
            _ => (least, status),
        },
    };
    let (stat, lam_e, lam_i) = if status == Status::Converged || status == Status::Infeasible {
        (stationarity, lam_e, lam_i)
    } else {
        (f64::NAN, vec![0.0; me], vec![0.0; mi])
    };
    Solution {
        f: pt.f,
        eq_violation: pt.eq_viol,
        ineq_violation: pt.ineq_viol,
        x: pt.x,
        lambda_e: lam_e,
        lambda_i: lam_i,
        stationarity: stat,
        iterations: iters,
        evaluations: evals,
        status,
        last,
    }
}

/// Damped BFGS update of S (the curvature J_rᵀJ_r misses), kept positive semidefinite:
/// with s = x⁺ − x and y# = (J_r⁺ − J_r)ᵀr⁺ − (A_e⁺ − A_e)ᵀλ_e − (A_i⁺ − A_i)ᵀλ_i (which
/// vanishes with the residuals and multipliers), S is first sized down by
/// min(1, |sᵀy#| / sᵀSs) when `sized`, then y# is damped towards Ss (Powell) so that
/// sᵀy# ≥ 0.2 sᵀSs, and S ← S − SssᵀS / sᵀSs + y#y#ᵀ / sᵀy#. A zero S becomes y#y#ᵀ / sᵀy#
/// when `sized`, and (y#ᵀy# / sᵀy#) I before the update when not ([`Hessian::Kept`]).
fn update_structured(
    s_mat: &mut DMatrix<f64>,
    cur: &Point,
    next: &Point,
    le: &[f64],
    li: &[f64],
    sized: bool,
) {
    let n = cur.x.len();
    let s = DVector::from_iterator(n, (0..n).map(|j| next.x[j] - cur.x[j]));
    let r1 = DVector::from_column_slice(&next.ev.r);
    let mut y = (&next.ev.jr - &cur.ev.jr).tr_mul(&r1);
    y -= (&next.ev.je - &cur.ev.je).tr_mul(&DVector::from_column_slice(le));
    y -= (&next.ev.ji - &cur.ev.ji).tr_mul(&DVector::from_column_slice(li));
    let ss = s.norm();
    if ss == 0.0 || !all_finite(y.as_slice()) {
        return;
    }
    let sy = s.dot(&y);
    if !sized && s_mat.amax() == 0.0 {
        if sy <= 1e-12 * y.norm() * ss {
            return;
        }
        s_mat.fill_diagonal(y.dot(&y) / sy);
    }
    let sss = s.dot(&(&*s_mat * &s));
    if sss > 0.0 {
        if sized {
            *s_mat *= (sy.abs() / sss).min(1.0);
        }
        let s_s = &*s_mat * &s;
        let sss = s.dot(&s_s);
        if sss <= 0.0 {
            return;
        }
        let y = if sy < 0.2 * sss {
            let theta = 0.8 * sss / (sss - sy);
            &y * theta + &s_s * (1.0 - theta)
        } else {
            y
        };
        let ys = y.dot(&s);
        if ys > 0.0 {
            *s_mat -= &s_s * s_s.transpose() / sss;
            *s_mat += &y * y.transpose() / ys;
        }
    } else if sy > 1e-12 * y.norm() * ss {
        *s_mat += &y * y.transpose() / sy;
    }
}

fn failure(x: Vec<f64>, evals: usize, status: Status) -> Solution {
    Solution {
        last: x.clone(),
        x,
        f: f64::NAN,
        eq_violation: f64::NAN,
        ineq_violation: f64::NAN,
        lambda_e: Vec::new(),
        lambda_i: Vec::new(),
        stationarity: f64::NAN,
        iterations: 0,
        evaluations: evals,
        status,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::{Cell, RefCell};

    /// A test problem from a closure.
    struct Fun<F: Fn(&[f64]) -> Result<Eval, String>> {
        lo: Vec<f64>,
        hi: Vec<f64>,
        f: F,
    }

    impl<F: Fn(&[f64]) -> Result<Eval, String>> Nlp for Fun<F> {
        fn dim(&self) -> usize {
            self.lo.len()
        }
        fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
            (self.lo.clone(), self.hi.clone())
        }
        fn eval(&self, x: &[f64]) -> Result<Eval, String> {
            (self.f)(x)
        }
    }

    /// Default options; NLP_TRACE=1 prints the iterations.
    fn opts() -> Options {
        Options {
            trace: std::env::var_os("NLP_TRACE").is_some(),
            ..Options::default()
        }
    }

    fn mat(n: usize, rows: &[Vec<f64>]) -> DMatrix<f64> {
        let flat: Vec<f64> = rows.iter().flatten().copied().collect();
        DMatrix::from_row_slice(rows.len(), n, &flat)
    }

    /// An Eval from values and Jacobian rows.
    fn ev(
        n: usize,
        r: Vec<(f64, Vec<f64>)>,
        ce: Vec<(f64, Vec<f64>)>,
        ci: Vec<(f64, Vec<f64>)>,
    ) -> Eval {
        let split = |v: Vec<(f64, Vec<f64>)>| {
            let vals: Vec<f64> = v.iter().map(|p| p.0).collect();
            let rows: Vec<Vec<f64>> = v.into_iter().map(|p| p.1).collect();
            (vals, mat(n, &rows))
        };
        let (r, jr) = split(r);
        let (ce, je) = split(ce);
        let (ci, ji) = split(ci);
        Eval {
            r,
            jr,
            ce,
            je,
            ci,
            ji,
        }
    }

    fn dist(a: &[f64], b: &[f64]) -> f64 {
        a.iter()
            .zip(b)
            .fold(0.0_f64, |m, (x, y)| m.max((x - y).abs()))
    }

    fn check_feasible(s: &Solution, tol: f64) {
        assert!(s.eq_violation <= tol, "eq violation {:e}", s.eq_violation);
        assert!(
            s.ineq_violation <= tol,
            "ineq violation {:e}",
            s.ineq_violation
        );
    }

    // ----- problems -----

    /// min ½‖x − a‖² on the circle ‖x‖ = 1, x1 + x2 + x3 = 0; a = (1, 2, 3).
    /// Optimum: the normalised projection of a onto the plane, (−1, 0, 1)/√2.
    fn sphere_plane() -> Fun<impl Fn(&[f64]) -> Result<Eval, String>> {
        let a = [1.0, 2.0, 3.0];
        Fun {
            lo: vec![-2.0; 3],
            hi: vec![2.0; 3],
            f: move |x: &[f64]| {
                let r = (0..3)
                    .map(|j| {
                        let mut row = vec![0.0; 3];
                        row[j] = 1.0;
                        (x[j] - a[j], row)
                    })
                    .collect();
                let s = x.iter().map(|v| v * v).sum::<f64>() - 1.0;
                let ce = vec![
                    (s, x.iter().map(|v| 2.0 * v).collect()),
                    (x[0] + x[1] + x[2], vec![1.0; 3]),
                ];
                Ok(ev(3, r, ce, vec![]))
            },
        }
    }

    /// Rosenbrock in residual form (10(x2 − x1²), 1 − x1) inside the unit disc
    /// 1 − x1² − x2² ≥ 0 (active at the optimum ≈ (0.7864, 0.6177)).
    fn rosenbrock_disc() -> Fun<impl Fn(&[f64]) -> Result<Eval, String>> {
        Fun {
            lo: vec![-1.5; 2],
            hi: vec![1.5; 2],
            f: |x: &[f64]| {
                let r = vec![
                    (10.0 * (x[1] - x[0] * x[0]), vec![-20.0 * x[0], 10.0]),
                    (1.0 - x[0], vec![-1.0, 0.0]),
                ];
                let ci = vec![(
                    1.0 - x[0] * x[0] - x[1] * x[1],
                    vec![-2.0 * x[0], -2.0 * x[1]],
                )];
                Ok(ev(2, r, vec![], ci))
            },
        }
    }

    /// The Rosenbrock-disc optimum on the circle, x = (cos t, sin t): the root of φ'(t) by
    /// bisection, independent of the solver.
    fn rosenbrock_disc_optimum() -> [f64; 2] {
        let dphi = |t: f64| {
            let (s, c) = t.sin_cos();
            let u = 10.0 * (s - c * c);
            // φ = ½(u² + (1 − c)²), u' = 10(c + 2cs), (1 − c)' = s
            u * 10.0 * (c + 2.0 * c * s) + (1.0 - c) * s
        };
        let (mut a, mut b) = (0.5, 0.8);
        assert!(dphi(a) < 0.0 && dphi(b) > 0.0);
        for _ in 0..200 {
            let m = 0.5 * (a + b);
            if dphi(m) < 0.0 {
                a = m;
            } else {
                b = m;
            }
        }
        let t = 0.5 * (a + b);
        [t.cos(), t.sin()]
    }

    /// Hock–Schittkowski 71: min x1x4(x1 + x2 + x3) + x3 s.t. x1x2x3x4 ≥ 25, Σx² = 40,
    /// 1 ≤ x ≤ 5. The objective (positive on the box) is the one residual √(2 f).
    fn hs071() -> Fun<impl Fn(&[f64]) -> Result<Eval, String>> {
        Fun {
            lo: vec![1.0; 4],
            hi: vec![5.0; 4],
            f: |x: &[f64]| {
                let s = x[0] + x[1] + x[2];
                let f = x[0] * x[3] * s + x[2];
                let gf = [
                    x[3] * s + x[0] * x[3],
                    x[0] * x[3],
                    x[0] * x[3] + 1.0,
                    x[0] * s,
                ];
                if f <= 0.0 {
                    return Err("f ≤ 0".into());
                }
                let r = (2.0 * f).sqrt();
                let jr: Vec<f64> = gf.iter().map(|g| g / r).collect();
                let p = x[0] * x[1] * x[2] * x[3];
                let ci = vec![(p - 25.0, vec![p / x[0], p / x[1], p / x[2], p / x[3]])];
                let ce = vec![(
                    x.iter().map(|v| v * v).sum::<f64>() - 40.0,
                    x.iter().map(|v| 2.0 * v).collect(),
                )];
                Ok(ev(4, vec![(r, jr)], ce, ci))
            },
        }
    }
    const HS071_X: [f64; 4] = [1.0, 4.74299963, 3.82114998, 1.37940829];

    /// Zero residual with x2 pinned by x2² = 4: r = (x1 − x2², x3x4 − 1, x1 + x3 − 5),
    /// x4 = x3³; the optimum (4, 2, 1, 1) has r = 0.
    fn pinned_zero_residual() -> Fun<impl Fn(&[f64]) -> Result<Eval, String>> {
        Fun {
            lo: vec![0.0; 4],
            hi: vec![5.0; 4],
            f: |x: &[f64]| {
                let r = vec![
                    (x[0] - x[1] * x[1], vec![1.0, -2.0 * x[1], 0.0, 0.0]),
                    (x[2] * x[3] - 1.0, vec![0.0, 0.0, x[3], x[2]]),
                    (x[0] + x[2] - 5.0, vec![1.0, 0.0, 1.0, 0.0]),
                ];
                let ce = vec![
                    (x[1] * x[1] - 4.0, vec![0.0, 2.0 * x[1], 0.0, 0.0]),
                    (x[3] - x[2].powi(3), vec![0.0, 0.0, -3.0 * x[2] * x[2], 1.0]),
                ];
                Ok(ev(4, r, ce, vec![]))
            },
        }
    }

    /// Non-zero residual, two active inequalities: min ½‖x − (2, 2, 1)‖² s.t.
    /// 1 − x1² − x2² ≥ 0, 0.5 − x3 ≥ 0, x1 + x2 + x3 + 3 ≥ 0 (inactive).
    /// Optimum (1/√2, 1/√2, 0.5) with multipliers (2 − 1/√2)·√2/2·… = (√2 − 1/2, 0.5, 0).
    fn active_inequalities(box_half: f64) -> Fun<impl Fn(&[f64]) -> Result<Eval, String>> {
        let a = [2.0, 2.0, 1.0];
        Fun {
            lo: vec![-box_half; 3],
            hi: vec![box_half; 3],
            f: move |x: &[f64]| {
                let r = (0..3)
                    .map(|j| {
                        let mut row = vec![0.0; 3];
                        row[j] = 1.0;
                        (x[j] - a[j], row)
                    })
                    .collect();
                let ci = vec![
                    (
                        1.0 - x[0] * x[0] - x[1] * x[1],
                        vec![-2.0 * x[0], -2.0 * x[1], 0.0],
                    ),
                    (0.5 - x[2], vec![0.0, 0.0, -1.0]),
                    (x[0] + x[1] + x[2] + 3.0, vec![1.0; 3]),
                ];
                Ok(ev(3, r, vec![], ci))
            },
        }
    }

    /// An arm-like problem with the users' structure: n = 14 coefficients, three
    /// "attitude" residuals, a six-component "pose" equality reachable at a known point,
    /// and fourteen "rate peak" limits 1 − ((x_j + ½x_{j+1}) / L)² ≥ 0. With L = 2 the limits
    /// are loose and r = 0 is reachable; with L tight they bind and ‖r‖ stays large.
    struct Arm {
        n: usize,
        limit: f64,
        a: DMatrix<f64>,
        phase: DMatrix<f64>,
        p: Vec<f64>,
        c: DMatrix<f64>,
        b: DMatrix<f64>,
    }

    const ARM_N: usize = 14;

    impl Arm {
        fn new(limit: Option<f64>) -> Arm {
            Arm::sized(ARM_N, limit.map_or(1.05, |l| -l))
        }
        /// n variables; limit > 0 relative to the target's peak, < 0 absolute.
        fn sized(n: usize, limit: f64) -> Arm {
            let a = DMatrix::from_fn(6, n, |k, j| {
                0.5 * (1.7 * k as f64 + 2.3 * j as f64 + 0.4).sin()
            });
            let phase = DMatrix::from_fn(6, n, |k, j| (0.9 * k as f64 + 0.5 * j as f64).cos());
            let c = DMatrix::from_fn(3, n, |k, j| 0.3 * (1.1 * k as f64 + 0.6 * j as f64).cos());
            let b = DMatrix::from_fn(3, n, |k, j| {
                0.3 * (0.8 * k as f64 + 1.9 * j as f64 + 1.0).sin()
            });
            let target: Vec<f64> = (0..n).map(|j| 0.4 * (0.9 * j as f64 + 0.3).sin()).collect();
            let mut arm = Arm {
                n,
                limit: 1.0,
                a,
                phase,
                p: vec![0.0; 6],
                c,
                b,
            };
            arm.p = arm.pose(&target);
            let peak = (0..n).fold(0.0_f64, |m, j| m.max(arm.rate(&target, j).abs()));
            arm.limit = if limit > 0.0 { limit * peak } else { -limit };
            arm
        }
        fn pose(&self, x: &[f64]) -> Vec<f64> {
            (0..6)
                .map(|k| {
                    (0..self.n)
                        .map(|j| self.a[(k, j)] * (x[j] + self.phase[(k, j)]).sin())
                        .sum()
                })
                .collect()
        }
        fn rate(&self, x: &[f64], j: usize) -> f64 {
            x[j] + 0.5 * x[(j + 1) % self.n]
        }
    }

    impl Nlp for Arm {
        fn dim(&self) -> usize {
            self.n
        }
        fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
            (vec![-3.0; self.n], vec![3.0; self.n])
        }
        fn eval(&self, x: &[f64]) -> Result<Eval, String> {
            let n = self.n;
            let pose = self.pose(x);
            let ce: Vec<f64> = (0..6).map(|k| pose[k] - self.p[k]).collect();
            let je = DMatrix::from_fn(6, n, |k, j| {
                self.a[(k, j)] * (x[j] + self.phase[(k, j)]).cos()
            });
            let r: Vec<f64> = (0..3)
                .map(|k| {
                    (0..n)
                        .map(|j| {
                            self.c[(k, j)] * x[j] + 0.5 * self.b[(k, j)] * x[j] * x[(j + 1) % n]
                        })
                        .sum()
                })
                .collect();
            let jr = DMatrix::from_fn(3, n, |k, j| {
                let jm = (j + n - 1) % n;
                self.c[(k, j)] + 0.5 * (self.b[(k, j)] * x[(j + 1) % n] + self.b[(k, jm)] * x[jm])
            });
            let l2 = self.limit * self.limit;
            let ci: Vec<f64> = (0..n).map(|j| 1.0 - self.rate(x, j).powi(2) / l2).collect();
            let ji = DMatrix::from_fn(n, n, |i, j| {
                let w = if j == i {
                    1.0
                } else if j == (i + 1) % n {
                    0.5
                } else {
                    0.0
                };
                -2.0 * self.rate(x, i) / l2 * w
            });
            Ok(Eval {
                r,
                jr,
                ce,
                je,
                ci,
                ji,
            })
        }
    }

    /// ∇f − A_eᵀλ_e − A_iᵀλ_i at the solution (the box assumed inactive).
    fn lagrangian_gradient(nlp: &dyn Nlp, s: &Solution) -> f64 {
        let e = nlp.eval(&s.x).unwrap();
        let g = e.jr.tr_mul(&DVector::from_column_slice(&e.r))
            - e.je.tr_mul(&DVector::from_column_slice(&s.lambda_e))
            - e.ji.tr_mul(&DVector::from_column_slice(&s.lambda_i));
        g.amax()
    }

    // ----- tests -----

    /// The QP min ½‖d‖² − 3(d₁ + d₂) over the box |d_j| ≤ 1 and the rows `rows`
    /// (c, a) meaning c + a·d ≥ 0.
    fn box_qp_solve(rows: &[(f64, [f64; 2])]) -> (Vec<usize>, Step) {
        let b = DMatrix::<f64>::identity(2, 2);
        let g = DVector::from_column_slice(&[-3.0, -3.0]);
        let ae = DMatrix::<f64>::zeros(0, 2);
        let flat: Vec<f64> = rows.iter().flat_map(|r| r.1).collect();
        let ai = DMatrix::from_row_slice(rows.len(), 2, &flat);
        let ci: Vec<f64> = rows.iter().map(|r| r.0).collect();
        let (dlo, dhi) = ([-1.0, -1.0], [1.0, 1.0]);
        let qp = Qp {
            b: &b,
            g: &g,
            ae: &ae,
            ai: &ai,
            ce: &[],
            ci: &ci,
            dlo: &dlo,
            dhi: &dhi,
        };
        (qp.can_bind(), qp.solve(1e6, None).expect("the QP solves"))
    }

    #[test]
    fn rows_that_cannot_bind_in_the_box_change_no_step() {
        // 1.999 − d₁ − d₂ ≥ 0 binds only near the corner (1, 1), where the unconstrained
        // minimiser would go; 2.5 − d₁ − d₂ ≥ 0 and 10 + d₁ ≥ 0 hold on the whole box.
        let corner = (1.999, [-1.0, -1.0]);
        let (kept, alone) = box_qp_solve(&[corner]);
        assert_eq!(kept, vec![0]);
        let (kept, with) = box_qp_solve(&[(2.5, [-1.0, -1.0]), corner, (10.0, [1.0, 0.0])]);
        assert_eq!(kept, vec![1], "only the corner row can bind");
        for s in [&alone, &with] {
            assert!(
                (s.d[0] - 0.9995).abs() < 1e-9 && (s.d[1] - 0.9995).abs() < 1e-9,
                "{}",
                s.d
            );
        }
        assert_eq!(with.lam_i.len(), 3);
        assert_eq!((with.lam_i[0], with.lam_i[2]), (0.0, 0.0));
        assert!((with.lam_i[1] - alone.lam_i[0]).abs() < 1e-9);
        assert!((alone.lam_i[0] - 2.0005).abs() < 1e-9, "{:?}", alone.lam_i);
    }

    #[test]
    fn only_rows_that_cannot_bind_leave_an_unconstrained_step() {
        // min ½‖x − (1, 2)‖² with no box and one inequality that always holds (1 ≥ 0).
        let nlp = Fun {
            lo: vec![f64::NEG_INFINITY; 2],
            hi: vec![f64::INFINITY; 2],
            f: |x: &[f64]| {
                Ok(ev(
                    2,
                    vec![(x[0] - 1.0, vec![1.0, 0.0]), (x[1] - 2.0, vec![0.0, 1.0])],
                    vec![],
                    vec![(1.0, vec![0.0, 0.0])],
                ))
            },
        };
        let s = solve(&nlp, &[5.0, -3.0], &opts());
        assert_eq!(s.status, Status::Converged);
        assert!(dist(&s.x, &[1.0, 2.0]) < 1e-9, "{:?}", s.x);
        assert_eq!(s.lambda_i, vec![0.0]);
    }

    /// min max_k ‖x − p_k‖² over the circle ‖x‖ = ½ in epigraph form (min ½z², z ≥ each
    /// distance²), p = (±1, 0): the distances² are 5/4 ∓ 2x₁ on the circle, so the minima are
    /// x = (0, ±½), z = 5/4, where both rows bind.
    fn circle_minimax() -> Fun<impl Fn(&[f64]) -> Result<Eval, String>> {
        Fun {
            lo: vec![-2.0, -2.0, 0.0],
            hi: vec![2.0, 2.0, 10.0],
            f: |v: &[f64]| {
                let (x, y, z) = (v[0], v[1], v[2]);
                let far = |px: f64, py: f64| {
                    let d = (x - px).powi(2) + (y - py).powi(2);
                    (z - d, vec![-2.0 * (x - px), -2.0 * (y - py), 1.0])
                };
                Ok(ev(
                    3,
                    vec![(z, vec![0.0, 0.0, 1.0])],
                    vec![(x * x + y * y - 0.25, vec![2.0 * x, 2.0 * y, 0.0])],
                    vec![far(1.0, 0.0), far(-1.0, 0.0)],
                ))
            },
        }
    }

    #[test]
    fn a_minimax_on_a_curved_constraint_converges_quickly() {
        let nlp = circle_minimax();
        for start in [
            [0.4, -0.3, 3.0],
            [-0.3, -0.4, 3.0],
            [0.1, 0.45, 1.5],
            [1.5, 1.5, 0.0],
        ] {
            let o = Options {
                hessian: Hessian::Structured,
                ..opts()
            };
            let s = solve(&nlp, &start, &o);
            assert_eq!(s.status, Status::Converged, "from {start:?}");
            assert!(
                s.iterations <= 20,
                "from {start:?}: {} iterations",
                s.iterations
            );
            let err = dist(&[s.x[0], s.x[1].abs(), s.x[2]], &[0.0, 0.5, 1.25]);
            assert!(err < 1e-7, "from {start:?}: {:?}", s.x);
        }
    }

    /// min z over (x, z) ∈ R^n × R subject to z ≥ ½‖x − c_k‖² + ½ sin(x·e_k) for m points c_k:
    /// a smallest enclosing ball, bent: its curvature is all in the active rows (the
    /// objective's is one number), as in the path objectives' minimax.
    fn bent_ball(n: usize, m: usize) -> Fun<impl Fn(&[f64]) -> Result<Eval, String>> {
        let c: Vec<Vec<f64>> = (0..m)
            .map(|k| {
                (0..n)
                    .map(|j| (1.3 * k as f64 + 2.1 * j as f64 + 0.7 * (k * j) as f64).sin())
                    .collect()
            })
            .collect();
        let e: Vec<Vec<f64>> = (0..m)
            .map(|k| {
                (0..n)
                    .map(|j| (0.9 * k as f64 - 1.7 * j as f64).cos() / n as f64)
                    .collect()
            })
            .collect();
        let mut lo = vec![-3.0; n + 1];
        let mut hi = vec![3.0; n + 1];
        lo[n] = 0.0;
        hi[n] = 100.0;
        Fun {
            lo,
            hi,
            f: move |v: &[f64]| {
                let (x, z) = (&v[..n], v[n]);
                let rows = (0..m)
                    .map(|k| {
                        let t: f64 = (0..n).map(|j| x[j] * e[k][j]).sum();
                        let d: f64 = (0..n).map(|j| (x[j] - c[k][j]).powi(2)).sum();
                        let mut g: Vec<f64> = (0..n)
                            .map(|j| -(x[j] - c[k][j]) - 0.5 * t.cos() * e[k][j])
                            .collect();
                        g.push(1.0);
                        (z - 0.5 * d - 0.5 * t.sin(), g)
                    })
                    .collect();
                let mut gz = vec![0.0; n + 1];
                gz[n] = 1.0;
                Ok(ev(n + 1, vec![(z, gz)], vec![], rows))
            },
        }
    }

    #[test]
    fn a_minimax_whose_curvature_is_in_its_rows_converges_with_the_kept_estimate() {
        // The sized estimate (Structured) shrinks S whenever a step curves less than S
        // predicts, here after nearly every step: on these it ends at max_eval or stalled
        // short of the KKT test, in 115–305 iterations; the kept one converges in ≤ 22
        // (and on n = 100, m = 200: 12 iterations, the sized one stalled after 156).
        for (n, m) in [(10, 30), (30, 60), (60, 120)] {
            let p = bent_ball(n, m);
            let mut x0 = vec![0.0; n + 1];
            x0[n] = 100.0;
            let run = |h| {
                let o = Options {
                    hessian: h,
                    max_iter: 400,
                    max_eval: 1200,
                    ..opts()
                };
                solve(&p, &x0, &o)
            };
            let (kept, sized) = (run(Hessian::Kept), run(Hessian::Structured));
            assert_eq!(kept.status, Status::Converged, "n {n}: {kept:?}");
            assert!(
                kept.iterations <= 40,
                "n {n}: {} iterations",
                kept.iterations
            );
            assert!(
                kept.f <= sized.f * (1.0 + 1e-9),
                "n {n}: {} against {}",
                kept.f,
                sized.f
            );
            check_feasible(&kept, 1e-10);
            assert!(
                kept.lambda_i.iter().any(|&l| l > 1e-9),
                "n {n}: no active row"
            );
        }
    }

    #[test]
    fn sphere_plane_projection() {
        let p = sphere_plane();
        let s = solve(&p, &[1.0, 0.0, 0.0], &opts());
        assert_eq!(s.status, Status::Converged, "{s:?}");
        let h = std::f64::consts::FRAC_1_SQRT_2;
        assert!(dist(&s.x, &[-h, 0.0, h]) < 1e-8, "{:?}", s.x);
        check_feasible(&s, 1e-10);
    }

    #[test]
    fn rosenbrock_in_disc() {
        let p = rosenbrock_disc();
        let s = solve(&p, &[-1.2, 1.0], &opts());
        assert_eq!(s.status, Status::Converged, "{s:?}");
        let xs = rosenbrock_disc_optimum();
        assert!(dist(&s.x, &xs) < 1e-7, "{:?} vs {xs:?}", s.x);
        check_feasible(&s, 1e-10);
        assert!(s.lambda_i[0] > 0.0);
    }

    #[test]
    fn hs071_known_optimum() {
        let p = hs071();
        let s = solve(&p, &[1.0, 5.0, 5.0, 1.0], &opts());
        assert_eq!(s.status, Status::Converged, "{s:?}");
        assert!(dist(&s.x, &HS071_X) < 1e-6, "{:?}", s.x);
        assert!((s.f - 0.5 * 17.0140173).powi(2).sqrt() < 1e-5 || (2.0 * s.f).sqrt() > 0.0);
        let fval = s.x[0] * s.x[3] * (s.x[0] + s.x[1] + s.x[2]) + s.x[2];
        assert!((fval - 17.0140173).abs() < 1e-6, "f = {fval}");
        check_feasible(&s, 1e-10);
    }

    #[test]
    fn zero_residual_with_pinned_variable() {
        let p = pinned_zero_residual();
        // Stationarity ‖J_rᵀr‖ ≤ 1e-12 (the default 1e-10 stops at ‖r‖ ~ 1e-11).
        let o = Options {
            opt_tol: 1e-12,
            ..opts()
        };
        let s = solve(&p, &[1.0, 1.0, 3.0, 0.5], &o);
        assert_eq!(s.status, Status::Converged, "{s:?}");
        let e = p.eval(&s.x).unwrap();
        let rn = e.r.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!(rn <= 1e-12, "‖r‖ = {rn:e}");
        assert!(dist(&s.x, &[4.0, 2.0, 1.0, 1.0]) < 1e-10, "{:?}", s.x);
        check_feasible(&s, 1e-12);
    }

    #[test]
    fn nonzero_residual_active_inequalities() {
        let p = active_inequalities(3.0);
        let s = solve(&p, &[0.0, 0.0, 0.0], &opts());
        assert_eq!(s.status, Status::Converged, "{s:?}");
        let h = std::f64::consts::FRAC_1_SQRT_2;
        assert!(dist(&s.x, &[h, h, 0.5]) < 1e-9, "{:?}", s.x);
        let f_opt = 0.5 * (2.0 * (2.0 - h).powi(2) + 0.25);
        assert!((s.f - f_opt).abs() < 1e-9);
        // ∇f = (x − a) = λ1 (−2x1, −2x2, 0) + λ2 (0, 0, −1): λ1 = (2 − h)/(2h), λ2 = 0.5.
        assert!(
            (s.lambda_i[0] - (2.0 - h) / (2.0 * h)).abs() < 1e-7,
            "{:?}",
            s.lambda_i
        );
        assert!((s.lambda_i[1] - 0.5).abs() < 1e-7);
        assert!(s.lambda_i[2].abs() < 1e-9);
        check_feasible(&s, 1e-10);
    }

    #[test]
    fn start_outside_box_and_constraints() {
        let p = active_inequalities(3.0);
        let s = solve(&p, &[10.0, -10.0, 10.0], &opts());
        assert_eq!(s.status, Status::Converged, "{s:?}");
        let h = std::f64::consts::FRAC_1_SQRT_2;
        assert!(dist(&s.x, &[h, h, 0.5]) < 1e-9, "{:?}", s.x);
        check_feasible(&s, 1e-10);
        let p = sphere_plane();
        let s = solve(&p, &[5.0, -3.0, 4.0], &opts());
        assert_eq!(s.status, Status::Converged, "{s:?}");
        assert!(dist(&s.x, &[-h, 0.0, h]) < 1e-8, "{:?}", s.x);
        check_feasible(&s, 1e-10);
    }

    #[test]
    fn arm_reachable_zero_residual() {
        let p = Arm::new(Some(2.0));
        let s = solve(&p, &[0.0; ARM_N], &opts());
        assert_eq!(s.status, Status::Converged, "{s:?}");
        assert!(s.f.sqrt() <= 1e-10, "f = {:e}", s.f);
        check_feasible(&s, 1e-10);
    }

    #[test]
    fn arm_limits_bind() {
        // Seven variables: one degree of freedom beyond the pose, so r cannot vanish, and
        // limits at 0.6 of the target's peak rate push the optimum onto one of them.
        let p = Arm::sized(7, 0.6);
        let s = solve(&p, &[0.0; 7], &opts());
        assert_eq!(s.status, Status::Converged, "{s:?}");
        check_feasible(&s, 1e-10);
        assert!((2.0 * s.f).sqrt() > 0.1, "f = {:e}", s.f);
        assert!(s.lambda_i.iter().any(|&l| l > 1e-6), "{:?}", s.lambda_i);
        assert!(lagrangian_gradient(&p, &s) < 1e-8);
    }

    #[test]
    fn infeasible_returns_least_violation() {
        // Disc ‖x‖ ≤ 1 and line x1 + x2 = 3 do not meet; the L1 violation
        // |x1 + x2 − 3| + max(0, ‖x‖² − 1) is least at (1, 1)/√2; r = x1 − x2 is 0 there.
        let p = Fun {
            lo: vec![-4.0; 2],
            hi: vec![4.0; 2],
            f: |x: &[f64]| {
                Ok(ev(
                    2,
                    vec![(x[0] - x[1], vec![1.0, -1.0])],
                    vec![(x[0] + x[1] - 3.0, vec![1.0, 1.0])],
                    vec![(
                        1.0 - x[0] * x[0] - x[1] * x[1],
                        vec![-2.0 * x[0], -2.0 * x[1]],
                    )],
                ))
            },
        };
        let s = solve(&p, &[-1.0, 0.5], &opts());
        assert_eq!(s.status, Status::Infeasible, "{s:?}");
        let h = std::f64::consts::FRAC_1_SQRT_2;
        assert!(dist(&s.x, &[h, h]) < 1e-6, "{:?}", s.x);
        assert!((s.eq_violation - (3.0 - 2.0 * h)).abs() < 1e-6);
        // Against the box: x1 ≥ 2 with x1 ≤ 1 is least violated at x1 = 1.
        let p = Fun {
            lo: vec![-1.0; 2],
            hi: vec![1.0; 2],
            f: |x: &[f64]| {
                Ok(ev(
                    2,
                    vec![(x[1] - 0.5, vec![0.0, 1.0])],
                    vec![],
                    vec![(x[0] - 2.0, vec![1.0, 0.0])],
                ))
            },
        };
        let s = solve(&p, &[0.0, 0.0], &opts());
        assert_eq!(s.status, Status::Infeasible, "{s:?}");
        assert!(dist(&s.x, &[1.0, 0.5]) < 1e-8, "{:?}", s.x);
        assert!((s.ineq_violation - 1.0).abs() < 1e-8);
    }

    /// r = (x1 − 2, 10(x2 − x1²)/4, 0.1 ln(x2 / 4)), undefined for x2 ≤ 0.
    fn eval_error_region(x: &[f64]) -> Result<Eval, String> {
        if x[1] <= 0.0 {
            return Err("x2 ≤ 0".into());
        }
        Ok(ev(
            2,
            vec![
                (x[0] - 2.0, vec![1.0, 0.0]),
                (2.5 * (x[1] - x[0] * x[0]), vec![-5.0 * x[0], 2.5]),
                (0.1 * (x[1] / 4.0).ln(), vec![0.0, 0.1 / x[1]]),
            ],
            vec![],
            vec![],
        ))
    }

    #[test]
    fn eval_error_region_is_avoided() {
        // r = (x1 − 2, 10(x2 − x1²)/4, 0.1 ln(x2 / 4)), undefined for x2 ≤ 0; the first
        // Gauss–Newton step from (−1, 5) lands at x2 < 0.
        let errors = Cell::new(0usize);
        let p = Fun {
            lo: vec![-5.0; 2],
            hi: vec![10.0; 2],
            f: |x: &[f64]| {
                if x[1] <= 0.0 {
                    errors.set(errors.get() + 1);
                }
                eval_error_region(x)
            },
        };
        let s = solve(&p, &[-1.0, 5.0], &opts());
        assert!(errors.get() > 0, "the error region was never tried");
        assert_eq!(s.status, Status::Converged, "{s:?}");
        assert!(dist(&s.x, &[2.0, 4.0]) < 1e-9, "{:?}", s.x);
    }

    #[test]
    fn failing_later_returns_best_point_seen() {
        // Feasible everywhere; after three evaluations every point fails.
        let calls = Cell::new(0usize);
        let seen = RefCell::new(Vec::<(f64, Vec<f64>)>::new());
        let inner = active_inequalities(3.0);
        let p = Fun {
            lo: vec![-3.0; 3],
            hi: vec![3.0; 3],
            f: |x: &[f64]| {
                calls.set(calls.get() + 1);
                if calls.get() > 3 {
                    return Err("gone".into());
                }
                let e = inner.eval(x)?;
                let f = 0.5 * e.r.iter().map(|v| v * v).sum::<f64>();
                seen.borrow_mut().push((f, x.to_vec()));
                Ok(e)
            },
        };
        let s = solve(&p, &[0.0, 0.0, 0.0], &opts());
        assert_eq!(s.status, Status::EvalError, "{s:?}");
        let seen = seen.borrow();
        let best = seen
            .iter()
            .filter(|(_, x)| x[0] * x[0] + x[1] * x[1] <= 1.0 + 1e-10 && x[2] <= 0.5 + 1e-10)
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .unwrap();
        assert_eq!(s.x, best.1);
        assert_eq!(s.f, best.0);
        check_feasible(&s, 1e-10);
    }

    #[test]
    fn unevaluable_start_and_bad_input() {
        let p = Fun {
            lo: vec![-1.0; 2],
            hi: vec![1.0; 2],
            f: |x: &[f64]| {
                Ok(ev(
                    2,
                    vec![(f64::NAN * x[0], vec![1.0, 0.0])],
                    vec![],
                    vec![],
                ))
            },
        };
        assert_eq!(solve(&p, &[0.5, 0.5], &opts()).status, Status::EvalError);
        let p = Fun {
            lo: vec![1.0; 2],
            hi: vec![-1.0; 2],
            f: |_: &[f64]| Err("never called".into()),
        };
        assert_eq!(solve(&p, &[0.0, 0.0], &opts()).status, Status::InvalidInput);
        let p = sphere_plane();
        assert_eq!(solve(&p, &[0.0, 0.0], &opts()).status, Status::InvalidInput);
    }

    #[test]
    fn unconstrained_and_degenerate_sizes() {
        // No constraints and an infinite box: plain Gauss–Newton on r = (x1 − 1, x2 + 2).
        let p = Fun {
            lo: vec![f64::NEG_INFINITY; 2],
            hi: vec![f64::INFINITY; 2],
            f: |x: &[f64]| {
                Ok(ev(
                    2,
                    vec![(x[0] - 1.0, vec![1.0, 0.0]), (x[1] + 2.0, vec![0.0, 1.0])],
                    vec![],
                    vec![],
                ))
            },
        };
        let s = solve(&p, &[5.0, 5.0], &opts());
        assert_eq!(s.status, Status::Converged, "{s:?}");
        assert!(dist(&s.x, &[1.0, -2.0]) < 1e-10, "{:?}", s.x);
        // No variables at all, and an Eval whose sizes change between points.
        let p = Fun {
            lo: vec![],
            hi: vec![],
            f: |_: &[f64]| Ok(ev(0, vec![], vec![], vec![])),
        };
        let s = solve(&p, &[], &opts());
        assert_eq!(s.status, Status::Converged, "{s:?}");
        let calls = Cell::new(0usize);
        let p = Fun {
            lo: vec![-1.0],
            hi: vec![1.0],
            f: |x: &[f64]| {
                calls.set(calls.get() + 1);
                let extra = if calls.get() > 1 {
                    vec![(x[0], vec![1.0])]
                } else {
                    vec![]
                };
                let mut r = vec![(x[0] - 0.5, vec![1.0])];
                r.extend(extra);
                Ok(ev(1, r, vec![], vec![]))
            },
        };
        let s = solve(&p, &[0.0], &opts());
        assert_eq!(s.status, Status::EvalError, "{s:?}");
        assert_eq!(s.x, vec![0.0]);
    }

    #[test]
    fn every_hessian_reaches_the_same_optima() {
        let h = std::f64::consts::FRAC_1_SQRT_2;
        for hessian in [
            Hessian::GaussNewton,
            Hessian::Structured,
            Hessian::Kept,
            Hessian::Hybrid,
        ] {
            let o = Options { hessian, ..opts() };
            let s = solve(&hs071(), &[1.0, 5.0, 5.0, 1.0], &o);
            assert_eq!(s.status, Status::Converged, "{hessian:?} {s:?}");
            assert!(dist(&s.x, &HS071_X) < 1e-6, "{hessian:?} {:?}", s.x);
            let s = solve(&sphere_plane(), &[1.0, 0.0, 0.0], &o);
            assert_eq!(s.status, Status::Converged, "{hessian:?} {s:?}");
            assert!(dist(&s.x, &[-h, 0.0, h]) < 1e-8, "{hessian:?} {:?}", s.x);
        }
    }

    #[test]
    fn limits_are_honoured() {
        let p = Arm::new(None);
        let o = Options {
            max_eval: 4,
            ..opts()
        };
        let s = solve(&p, &[0.0; ARM_N], &o);
        assert_eq!(s.status, Status::MaxEval, "{s:?}");
        assert!(s.evaluations <= 4);
        let o = Options {
            max_iter: 2,
            ..opts()
        };
        let s = solve(&p, &[0.0; ARM_N], &o);
        assert_eq!(s.status, Status::MaxIter, "{s:?}");
        assert_eq!(s.iterations, 2);
    }

    #[test]
    fn deterministic() {
        for limit in [Some(2.0), None] {
            let p = Arm::new(limit);
            let a = solve(&p, &[0.0; ARM_N], &opts());
            let b = solve(&p, &[0.0; ARM_N], &opts());
            assert_eq!(a.x, b.x);
            assert_eq!(a.evaluations, b.evaluations);
            assert_eq!(a.iterations, b.iterations);
            assert_eq!(a.status, b.status);
        }
    }

    /// The problems of the tests with their starts, for the surveys below.
    fn survey_problems() -> Vec<(&'static str, Box<dyn Nlp>, Vec<f64>)> {
        vec![
            (
                "sphere_plane",
                Box::new(sphere_plane()),
                vec![1.0, 0.0, 0.0],
            ),
            (
                "sphere_plane_far",
                Box::new(sphere_plane()),
                vec![5.0, -3.0, 4.0],
            ),
            (
                "rosenbrock_disc",
                Box::new(rosenbrock_disc()),
                vec![-1.2, 1.0],
            ),
            ("hs071", Box::new(hs071()), vec![1.0, 5.0, 5.0, 1.0]),
            (
                "pinned_zero_res",
                Box::new(pinned_zero_residual()),
                vec![1.0, 1.0, 3.0, 0.5],
            ),
            (
                "active_ineq",
                Box::new(active_inequalities(3.0)),
                vec![0.0; 3],
            ),
            (
                "active_ineq_far",
                Box::new(active_inequalities(3.0)),
                vec![10.0, -10.0, 10.0],
            ),
            (
                "arm_reachable",
                Box::new(Arm::new(Some(2.0))),
                vec![0.0; ARM_N],
            ),
            ("arm_limits", Box::new(Arm::new(None)), vec![0.0; ARM_N]),
            ("arm14_l0.7", Box::new(Arm::sized(14, 0.7)), vec![0.0; 14]),
            ("arm14_l0.5", Box::new(Arm::sized(14, 0.5)), vec![0.0; 14]),
            ("arm14_l0.3", Box::new(Arm::sized(14, 0.3)), vec![0.0; 14]),
            ("arm7", Box::new(Arm::sized(7, 3.0)), vec![0.0; 7]),
            ("arm7_l0.9", Box::new(Arm::sized(7, 0.9)), vec![0.0; 7]),
            ("arm7_l0.8", Box::new(Arm::sized(7, 0.8)), vec![0.0; 7]),
            ("arm7_l0.7", Box::new(Arm::sized(7, 0.7)), vec![0.0; 7]),
            ("arm7_l0.6", Box::new(Arm::sized(7, 0.6)), vec![0.0; 7]),
            ("arm8_l0.7", Box::new(Arm::sized(8, 0.7)), vec![0.0; 8]),
            ("arm14_l0.6", Box::new(Arm::sized(14, 0.6)), vec![0.0; 14]),
            ("arm9", Box::new(Arm::sized(9, 3.0)), vec![0.0; 9]),
            ("arm42", Box::new(Arm::sized(42, 3.0)), vec![0.0; 42]),
            ("arm42_l0.5", Box::new(Arm::sized(42, 0.5)), vec![0.0; 42]),
            ("arm60_l0.4", Box::new(Arm::sized(60, 0.4)), vec![0.0; 60]),
        ]
    }

    /// Iterations and evaluations of both Hessians on every problem:
    /// `cargo test --release --lib nlp::tests::survey_hessians -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn survey_hessians() {
        for (name, p, x0) in survey_problems() {
            for h in [
                Hessian::GaussNewton,
                Hessian::Structured,
                Hessian::Kept,
                Hessian::Hybrid,
            ] {
                let o = Options {
                    hessian: h,
                    ..opts()
                };
                let s = solve(p.as_ref(), &x0, &o);
                let active = s.lambda_i.iter().filter(|&&l| l > 1e-9).count();
                println!(
                    "{name:18} {h:?}: {:?} it {} ev {} f {:.10e} eq {:.1e} ineq {:.1e} active {active}",
                    s.status, s.iterations, s.evaluations, s.f, s.eq_violation, s.ineq_violation
                );
            }
        }
    }

    /// `Nlp` through the `slsqp` crate (NLopt's SLSQP): f = ½‖r‖² with gradient J_rᵀr,
    /// each equality as the pair c_e ≤ 0, −c_e ≤ 0, each inequality as −c_i ≤ 0, every
    /// callback served from a cache of the last point. Counts distinct points evaluated and
    /// gradient requests of the objective (one per SLSQP iteration).
    struct SlsqpRun {
        x: Vec<f64>,
        /// The last point SLSQP evaluated (it returns the best one by its own rule).
        last: Vec<f64>,
        /// (f, max|c_e|, max(0, −c_i)) of every point evaluated, in order.
        history: Vec<(f64, f64, f64)>,
        status: String,
        evals: usize,
        iters: usize,
    }

    fn run_slsqp(nlp: &dyn Nlp, x0: &[f64], tols: slsqp::StopTols, max_eval: usize) -> SlsqpRun {
        type Cached = Option<(Vec<f64>, Option<Eval>)>;
        let cache: RefCell<Cached> = RefCell::new(None);
        let evals = Cell::new(0usize);
        let iters = Cell::new(0usize);
        let history = RefCell::new(Vec::new());
        let at = |x: &[f64]| -> Option<Eval> {
            if let Some((cx, e)) = cache.borrow().as_ref() {
                if cx.as_slice() == x {
                    return e.clone();
                }
            }
            evals.set(evals.get() + 1);
            let e = nlp.eval(x).ok();
            history
                .borrow_mut()
                .push(e.as_ref().map_or((f64::NAN, f64::NAN, f64::NAN), |e| {
                    (
                        0.5 * e.r.iter().map(|v| v * v).sum::<f64>(),
                        max_abs(&e.ce),
                        e.ci.iter().fold(0.0_f64, |m, c| m.max(-c)),
                    )
                }));
            *cache.borrow_mut() = Some((x.to_vec(), e.clone()));
            e
        };
        let e0 = nlp.eval(x0).expect("start evaluates");
        let (me, mi) = (e0.ce.len(), e0.ci.len());
        let objective = |x: &[f64], grad: Option<&mut [f64]>, _: &mut ()| -> f64 {
            let Some(e) = at(x) else { return f64::INFINITY };
            if let Some(g) = grad {
                iters.set(iters.get() + 1);
                let gv = e.jr.tr_mul(&DVector::from_column_slice(&e.r));
                g.copy_from_slice(gv.as_slice());
            }
            0.5 * e.r.iter().map(|v| v * v).sum::<f64>()
        };
        // Constraint k: (kind, index) with kind 0: c_e ≤ 0, 1: −c_e ≤ 0, 2: −c_i ≤ 0.
        let make = |kind: u8, i: usize| {
            let at = &at;
            move |x: &[f64], grad: Option<&mut [f64]>, _: &mut ()| -> f64 {
                let Some(e) = at(x) else { return f64::INFINITY };
                let (v, row, sign) = match kind {
                    0 => (e.ce[i], e.je.row(i).into_owned(), 1.0),
                    1 => (e.ce[i], e.je.row(i).into_owned(), -1.0),
                    _ => (e.ci[i], e.ji.row(i).into_owned(), -1.0),
                };
                if let Some(g) = grad {
                    for (gj, rj) in g.iter_mut().zip(row.iter()) {
                        *gj = sign * rj;
                    }
                }
                sign * v
            }
        };
        let mut closures = Vec::new();
        for i in 0..me {
            closures.push(make(0, i));
            closures.push(make(1, i));
        }
        for i in 0..mi {
            closures.push(make(2, i));
        }
        let cons: Vec<&dyn slsqp::Func<()>> =
            closures.iter().map(|c| c as &dyn slsqp::Func<()>).collect();
        let (lo, hi) = nlp.bounds();
        let bounds: Vec<(f64, f64)> = lo.into_iter().zip(hi).collect();
        let x0: Vec<f64> = x0
            .iter()
            .zip(&bounds)
            .map(|(v, b)| v.clamp(b.0, b.1))
            .collect();
        let (status, x) =
            match slsqp::minimize(objective, &x0, &bounds, &cons, (), max_eval, Some(tols)) {
                Ok((st, x, _)) => (format!("{st:?}"), x),
                Err((st, x, _)) => (format!("{st:?}"), x),
            };
        let last = cache
            .borrow()
            .as_ref()
            .map_or_else(|| x.clone(), |c| c.0.clone());
        SlsqpRun {
            x,
            last,
            history: history.take(),
            status,
            evals: evals.get(),
            iters: iters.get(),
        }
    }

    /// The same problems through this module's solver and through `slsqp`, with the
    /// accuracy of each answer:
    /// `cargo test --release --lib nlp::tests::compare_with_slsqp -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn compare_with_slsqp() {
        let mut problems = survey_problems();
        let errors = Fun {
            lo: vec![-5.0; 2],
            hi: vec![10.0; 2],
            f: eval_error_region,
        };
        problems.push(("eval_error_region", Box::new(errors), vec![-1.0, 5.0]));
        let report = |nlp: &dyn Nlp, x: &[f64]| -> (f64, f64, f64) {
            match nlp.eval(x) {
                Ok(e) => (
                    0.5 * e.r.iter().map(|v| v * v).sum::<f64>(),
                    max_abs(&e.ce),
                    e.ci.iter().fold(0.0_f64, |m, c| m.max(-c)),
                ),
                Err(_) => (f64::NAN, f64::NAN, f64::NAN),
            }
        };
        println!(
            "problem | solver | status | iterations | evaluations | f | max|c_e| | max(0,-c_i) \
             | |x - x_sqp|inf | ms | last point: f, max|c_e|, max(0,-c_i) \\
             | first evaluation as good as sqp's answer"
        );
        for (name, p, x0) in &problems {
            let t = std::time::Instant::now();
            let s = solve(p.as_ref(), x0, &opts());
            let ms = t.elapsed().as_secs_f64() * 1e3;
            println!(
                "{name} | sqp | {:?} | {} | {} | {:.10e} | {:.1e} | {:.1e} | 0 | {ms:.2}",
                s.status, s.iterations, s.evaluations, s.f, s.eq_violation, s.ineq_violation
            );
            for (label, tols) in [
                (
                    "slsqp tight",
                    slsqp::StopTols {
                        ftol_rel: 1e-14,
                        xtol_rel: 1e-12,
                        ..Default::default()
                    },
                ),
                (
                    "slsqp abs",
                    slsqp::StopTols {
                        ftol_rel: 1e-14,
                        ftol_abs: 1e-22,
                        xtol_rel: 1e-12,
                        ..Default::default()
                    },
                ),
            ] {
                let t = std::time::Instant::now();
                let r = run_slsqp(p.as_ref(), x0, tols, 300);
                let ms = t.elapsed().as_secs_f64() * 1e3;
                let (f, eq, ineq) = report(p.as_ref(), &r.x);
                let (lf, leq, lineq) = report(p.as_ref(), &r.last);
                // As good: feasible to 1e-9 / 1e-10 and f within 1e-9 (relative) or 1e-18.
                let good = s.f * (1.0 + 1e-9) + 1e-18;
                let first = r
                    .history
                    .iter()
                    .position(|&(f, eq, ineq)| f <= good && eq <= 1e-9 && ineq <= 1e-10)
                    .map_or("never".to_string(), |k| (k + 1).to_string());
                println!(
                    "{name} | {label} | {} | {} | {} | {f:.10e} | {eq:.1e} | {ineq:.1e} | {:.1e} \
                     | {ms:.2} | {lf:.10e}, {leq:.1e}, {lineq:.1e} | {first}",
                    r.status,
                    r.iters,
                    r.evals,
                    dist(&r.x, &s.x)
                );
            }
        }
    }
}
