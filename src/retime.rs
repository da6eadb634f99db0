//! Time-optimal retiming of a fixed path under joint velocity, acceleration and torque bounds.
//!
//! The base's motion depends on the geometric path θ(s) only (DESIGN §5), so a plan's path can
//! run under any time law s(t) at no cost to the base. This module finds the fastest one within
//! the robot's rate limits, by the reachability analysis of TOPP-RA (Pham & Pham, "A new
//! approach to time-optimal path parameterization based on reachability analysis", IEEE T-RO
//! 2018), written here for this one problem.
//!
//! **Path and time law.** The path is a [`Trajectory`]'s curve θ(s), s = τ ∈ [0, 1]
//! ([`Trajectory::path_point`] gives θ, θ' = dθ/ds, θ'' = d²θ/ds²). Under a time law s(t),
//! θ̇ = θ'(s) ṡ and θ̈ = θ''(s) ṡ² + θ'(s) s̈. With x = ṡ² and u = s̈ (so dx/ds = 2u) the limits
//! |θ̇_j| ≤ V_j and |θ̈_j| ≤ A_j are, at each s,
//!   θ'_j(s)² x ≤ V_j²   and   |θ''_j(s) x + θ'_j(s) u| ≤ A_j,
//! linear in (x, u) for fixed s.
//!
//! **Torques.** The free-floating torques ([`crate::dynamics`]) are τ = H*(θ) θ̈ + c*(θ, θ̇) θ̇;
//! on the path, τ = a(s) u + b(s) x with a = H* θ′ (the torques of (θ, 0, θ′)) and
//! b = H* θ″ + c*(θ, θ′) θ′ (those of (θ, θ′, θ″)), so |τ_j| ≤ T_j is one more pair of
//! half-planes |b_j x + a_j u| ≤ T_j, of the acceleration's form. Their s-slopes a′, b′, which
//! the check between grid points needs, come from the same inverse dynamics in dual numbers
//! (one pass each, seeded with θ′, θ″ and θ‴).
//!
//! **Discretisation.** A grid 0 = s_0 < … < s_N = 1 (uniform), x_k = ṡ²(s_k), and one constant
//! u_i on each interval [s_i, s_{i+1}], so that x_{i+1} = x_i + 2 Δ_i u_i and between grid
//! points ṡ² is linear in s and s(t) is quadratic in t. The stage constraints of interval i
//! hold at *both* ends of it with its one u_i (TOPP-RA's "interpolation" scheme): at s_i with
//! x_i, and at s_{i+1} with x_{i+1} = x_i + 2 Δ_i u_i. Each stage is a set of half-planes
//! p x + q u ≤ r in (x_i, u_i); x = u = 0 satisfies all of them.
//!
//! **Passes.** Backward: the controllable sets K_N = {0} (rest at the end) and
//! K_i = [0, max{x : (x, u) admissible at stage i, x + 2 Δ_i u ∈ K_{i+1}}], a linear program in
//! two variables solved by [`max_x`] (its lower end is 0: x = u = 0 is admissible and 0 ∈
//! K_{i+1}). Forward: x_0 = 0 and the greedy u_i, the largest admissible at x_i that keeps
//! x_{i+1} in K_{i+1} (closed form: the least of the upper bounds on u at x_i). Each interval
//! takes Δt_i = 2 Δ_i / (√x_i + √x_{i+1}).
//!
//! The law starts and ends with ṡ = 0. Where the path is itself at rest (θ'(0) = 0, as at both
//! ends of the sine-polynomial families) the arm would be at rest for any ṡ, and the true
//! optimum leaves with ṡ → ∞ (x ∝ 1/s near s = 0 for θ ∝ s³); a law linear in x on each
//! interval cannot follow that, and a free x_0 breaks the limits inside the first interval.
//! Starting at rest costs O(Δ^{3/2}) of the duration.
//!
//! **Accuracy.** The limits hold at both ends of an interval with one u, so u is bounded by the
//! smaller of the two ends' bounds where the optimum would use the bound between them: the
//! duration is first order in Δ, converging from above to the continuous optimum (0.15% of it
//! at 1000 grid points on a single joint's trapezoid, `tests/retime.rs`).
//!
//! **Between grid points.** The ends of every interval keep the limits by construction; inside
//! it θ'(s) and θ''(s) vary, so the limits can be exceeded by O(Δ²). [`retime`] therefore
//! checks every interval on a finer resampling (at least `CHECK_PARTS` equal parts of s in all;
//! on each part the peaks of θ̇² and θ̈ from cubic Hermite interpolation of their values and
//! slopes at its ends, [`check`]), and
//! where the largest ratio |θ̇_j|/V_j or |θ̈_j|/A_j exceeds 1 it tightens that interval's bounds
//! by the ratio and runs the passes again (at most `MAX_REPAIRS` times). What is left after
//! that, if anything, is taken out by stretching the whole law in time by the factor c that
//! brings the worst ratio to 1 (x → x/c², velocities scale by 1/c, accelerations by 1/c²).
//! The largest ratio − 1 on the check is [`Report::max_excess`].
//!
//! **Never slower than the uniform law.** The plan's own timing at its shortest uniform
//! duration t_f,min (x = 1/t_f,min² throughout) keeps the limits too, so it is a candidate: on
//! a coarse grid the discretised law above can be slower (the bound at both ends of an
//! interval costs more there), and where the path rests on a whole interval no limit bounds ṡ
//! and the passes cannot run. [`retime_with`] takes the uniform law, checked the same way, when
//! it is faster or the passes fail ([`Report::kind`]); a path that does not move at all has
//! neither, and is an error.
use num_dual::Dual64;

use crate::dynamics;
use crate::error::{Error, Result};
use crate::motion::Motion;
use crate::robot::Robot;
use crate::trajectory::Trajectory;

/// Grid points of a retiming when none are given.
pub const DEFAULT_POINTS: usize = 1000;
/// The fewest and most grid points.
pub const MIN_POINTS: usize = 3;
pub const MAX_POINTS: usize = 1_000_000;
/// The fewest equal parts in s the check of the limits between grid points cuts the path
/// into (a whole number per grid interval).
pub const CHECK_PARTS: usize = 1000;
/// Passes of local tightening after the first.
pub const MAX_REPAIRS: usize = 8;
/// The ratio to a limit the check accepts (relative roundoff of the products it compares).
const RATIO_SLACK: f64 = 1e-13;
/// Intervals are tightened only where the check finds a ratio above 1 by more than this; the
/// stretch takes out what is left (at most half of it in duration).
const REPAIR_SLACK: f64 = 1e-9;

/// The joint velocity and acceleration bounds of a retiming, finite and positive, and the
/// torque bounds (N·m, positive, inf where none).
#[derive(Clone, Debug, PartialEq)]
pub struct Limits {
    pub velocity: Vec<f64>,
    pub acceleration: Vec<f64>,
    pub torque: Vec<f64>,
}

impl Limits {
    /// The robot's rate limits; every one must be finite (with no bound the shortest time is
    /// 0, which is not a meaningful answer). Errors name the joint's field. No torque limit.
    pub fn of(robot: &Robot) -> Result<Limits> {
        let limits = Limits {
            velocity: robot.max_velocity(),
            acceleration: robot.max_acceleration(),
            torque: vec![f64::INFINITY; robot.dof()],
        };
        limits.check()?;
        Ok(limits)
    }

    /// The robot's rate limits and its torque limits.
    pub fn with_torque(robot: &Robot) -> Result<Limits> {
        Ok(Limits {
            torque: robot.max_torque(),
            ..Limits::of(robot)?
        })
    }

    /// Whether a torque limit is held.
    pub fn has_torque(&self) -> bool {
        self.torque.iter().any(|t| t.is_finite())
    }

    fn check(&self) -> Result<()> {
        for (name, v) in [
            ("max_velocity", &self.velocity),
            ("max_acceleration", &self.acceleration),
        ] {
            if let Some(j) = v.iter().position(|x| !(x.is_finite() && *x > 0.0)) {
                return Err(Error::invalid(
                    format!("robot.joints[{j}].{name}"),
                    format!(
                        "retiming needs a finite positive limit on every joint, got {}; without \
                         one the shortest duration is 0, which is not meaningful",
                        v[j]
                    ),
                ));
            }
        }
        if let Some(j) = self.torque.iter().position(|x| x.is_nan() || *x <= 0.0) {
            return Err(Error::invalid(
                format!("robot.joints[{j}].max_torque"),
                format!(
                    "must be a positive torque (inf for none), got {}",
                    self.torque[j]
                ),
            ));
        }
        Ok(())
    }
}

/// The time law s(t): grid points s_k, x_k = ṡ(s_k)² and the times t_k at which the path
/// reaches them; between grid points s̈ is the constant u_i = (x_{i+1} − x_i) / (2 Δ_i).
#[derive(Clone, Debug)]
pub struct TimeLaw {
    s: Vec<f64>,
    x: Vec<f64>,
    t: Vec<f64>,
}

impl TimeLaw {
    fn new(s: Vec<f64>, x: Vec<f64>) -> Result<TimeLaw> {
        let mut t = Vec::with_capacity(s.len());
        t.push(0.0);
        for i in 0..s.len() - 1 {
            let v = x[i].sqrt() + x[i + 1].sqrt();
            if v <= 0.0 {
                // Only a path whose limits force ṡ = 0 at two neighbouring grid points.
                return Err(Error::invalid(
                    "trajectory",
                    format!(
                        "the fastest time law stops between s = {} and s = {} (ṡ = 0 at both)",
                        s[i],
                        s[i + 1]
                    ),
                ));
            }
            // Δt = Δs / mean ṡ, exact for ṡ² linear in s: ṡ_{i+1} − ṡ_i = u Δt.
            t.push(t[i] + 2.0 * (s[i + 1] - s[i]) / v);
        }
        Ok(TimeLaw { s, x, t })
    }

    /// The duration (s).
    pub fn duration(&self) -> f64 {
        *self.t.last().unwrap()
    }

    /// The grid points s_k.
    pub fn grid(&self) -> &[f64] {
        &self.s
    }

    /// ṡ² at the grid points.
    pub fn sdot_squared(&self) -> &[f64] {
        &self.x
    }

    /// The times t_k of the grid points.
    pub fn times(&self) -> &[f64] {
        &self.t
    }

    /// Number of grid intervals.
    pub fn intervals(&self) -> usize {
        self.s.len() - 1
    }

    /// s̈ on interval i.
    #[inline]
    fn u(&self, i: usize) -> f64 {
        (self.x[i + 1] - self.x[i]) / (2.0 * (self.s[i + 1] - self.s[i]))
    }

    /// (s, ṡ, s̈) at time t ∈ [0, duration]: on the interval i with t_i ≤ t < t_{i+1},
    /// ṡ = ṡ_i + u_i (t − t_i), s = s_i + ṡ_i (t − t_i) + u_i (t − t_i)² / 2.
    #[inline]
    pub fn at(&self, t: f64) -> (f64, f64, f64) {
        let n = self.intervals();
        // The last i with t_i <= t, at most n − 1.
        let i = self.t.partition_point(|&ti| ti <= t).clamp(1, n) - 1;
        let dt = (t - self.t[i]).max(0.0);
        let u = self.u(i);
        let v0 = self.x[i].sqrt();
        let s = (self.s[i] + dt * (v0 + 0.5 * u * dt)).clamp(self.s[i], self.s[i + 1]);
        (s, (v0 + u * dt).max(0.0), u)
    }
}

/// What a retiming measured: the check of the limits between grid points and the rate peaks
/// found there.
#[derive(Clone, Debug)]
pub struct Report {
    /// max over joints, rates and check samples of |θ̇_j|/V_j, |θ̈_j|/A_j, less 1, or 0 when the
    /// limits hold everywhere on the check.
    pub max_excess: f64,
    /// The largest ratio to a limit on the check (1 where a limit binds).
    pub max_ratio: f64,
    /// Peaks of |θ̇_j| and |θ̈_j| on the check, and of |τ_j| (N·m) with torque limits (0
    /// without).
    pub peak_velocity: Vec<f64>,
    pub peak_acceleration: Vec<f64>,
    pub peak_torque: Vec<f64>,
    /// The shortest uniform duration of the path within the same limits (t_f,min).
    pub uniform_duration: f64,
    /// Passes of local tightening needed, and the final stretch factor in time (1 if none).
    pub repairs: usize,
    pub stretch: f64,
    /// Points of the check (its parts + 1).
    pub check_samples: usize,
    /// The law taken: TOPP-RA's, or the uniform law at t_f,min when that one is faster.
    pub kind: Law,
}

/// Which time law a retiming took.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Law {
    /// TOPP-RA's law on the grid (module docs).
    ToppRa,
    /// The uniform law s = t / t_f,min: the plan's own timing at its shortest duration,
    /// taken when the grid's TOPP-RA law is not faster (a coarse grid).
    Uniform,
}

impl Law {
    /// The name Python shows: "topp-ra" or "uniform".
    pub fn name(self) -> &'static str {
        match self {
            Law::ToppRa => "topp-ra",
            Law::Uniform => "uniform",
        }
    }
}

/// A path under its minimum-time law: the [`Motion`] a rollout of the retimed plan runs.
#[derive(Clone, Debug)]
pub struct Retimed {
    pub path: Trajectory,
    pub law: TimeLaw,
    pub limits: Limits,
    pub report: Report,
}

impl Retimed {
    /// The duration (s) of the retimed motion.
    pub fn duration(&self) -> f64 {
        self.law.duration()
    }
}

impl Motion for Retimed {
    fn dof(&self) -> usize {
        self.path.dof()
    }

    fn duration(&self) -> f64 {
        self.law.duration()
    }

    fn start(&self) -> &[f64] {
        &self.path.theta0
    }

    /// θ = θ(s), θ̇ = θ'(s) ṡ, θ̈ = θ''(s) ṡ² + θ'(s) s̈; at rest outside [0, duration].
    #[inline]
    fn evaluate(&self, t: f64, q: &mut [f64], dq: &mut [f64], ddq: &mut [f64]) {
        let tf = self.law.duration();
        if !(0.0..=tf).contains(&t) {
            self.path
                .path_point(if t > tf { 1.0 } else { 0.0 }, q, dq, ddq);
            dq.fill(0.0);
            ddq.fill(0.0);
            return;
        }
        let (s, sd, sdd) = self.law.at(t);
        self.path.path_point(s, q, dq, ddq);
        for j in 0..q.len() {
            let (d1, d2) = (dq[j], ddq[j]);
            dq[j] = d1 * sd;
            ddq[j] = d2 * sd * sd + d1 * sdd;
        }
    }

    /// A whole number of steps per grid interval (at least one), so that no step crosses a
    /// grid point, where s̈ and so θ̈ jump.
    fn steps(&self, requested: usize) -> usize {
        let n = self.law.intervals();
        n * requested.div_ceil(n).max(1)
    }

    /// Equal steps in time inside each grid interval.
    #[inline]
    fn step(&self, i: usize, steps: usize) -> (f64, f64) {
        let m = (steps / self.law.intervals()).max(1);
        let (k, j) = (i / m, i % m);
        let t = &self.law.t;
        let h = (t[k + 1] - t[k]) / m as f64;
        (t[k] + j as f64 * h, h)
    }
}

/// One half-plane p x + q u ≤ r of a stage.
#[derive(Clone, Copy, Debug)]
struct Line {
    p: f64,
    q: f64,
    r: f64,
}

/// One stage in slope form: u ≤ α + β x for each (α, β) of `up`, u ≥ α + β x for each of `lo`,
/// and x ≤ `cap`; from the half-planes p x + q u ≤ r by α = r/q, β = −p/q (once per stage, so
/// that the passes need no division).
#[derive(Clone, Debug, Default)]
struct Stage {
    up: Vec<(f64, f64)>,
    lo: Vec<(f64, f64)>,
    cap: f64,
}

impl Stage {
    fn new(lines: &[Line]) -> Stage {
        let mut st = Stage {
            cap: f64::INFINITY,
            up: Vec::with_capacity(lines.len()),
            lo: Vec::with_capacity(lines.len()),
        };
        for l in lines {
            if l.q == 0.0 {
                // p x ≤ r with r ≥ 0: a cap when p > 0, always true for x ≥ 0 otherwise
                if l.p > 0.0 {
                    st.cap = st.cap.min(l.r / l.p);
                }
            } else if l.q > 0.0 {
                st.up.push((l.r / l.q, -l.p / l.q));
            } else {
                st.lo.push((l.r / l.q, -l.p / l.q));
            }
        }
        st
    }

    /// The least upper bound on u at x, with the extra upper bound `extra`.
    #[inline]
    fn u_max(&self, x: f64, extra: Option<(f64, f64)>) -> f64 {
        let mut u = extra.map_or(f64::INFINITY, |(a, b)| a + b * x);
        for &(a, b) in &self.up {
            u = u.min(a + b * x);
        }
        u
    }
}

/// The largest x ≥ 0 for which some u satisfies a stage (with the extra upper bound `extra`;
/// x = u = 0 must satisfy it), or None when x is unbounded.
///
/// The gap φ(x) = min U − max L between the upper and lower bounds on u is concave and
/// piecewise linear with φ(0) ≥ 0: the answer is its largest root, or the cap. Newton's method
/// from the right on a concave function: start at a point at or right of the root (the cap,
/// or the root of the pair with the smallest U-slope and the largest L-slope, a line above φ),
/// then jump to the root of the active pair's line, the tangent from the left, which lies above
/// φ, so every iterate stays at or right of the root and no active pair comes twice: finitely
/// many steps, in practice one to three.
fn max_x(st: &Stage, extra: Option<(f64, f64)>) -> Option<f64> {
    let ups = || st.up.iter().copied().chain(extra);
    let lower = st.lo.iter().copied();
    let steepest_up = ups().min_by(|a, b| a.1.total_cmp(&b.1));
    let flattest_lo = lower.clone().max_by(|a, b| a.1.total_cmp(&b.1));
    let mut x = st.cap;
    if let (Some(u), Some(l)) = (steepest_up, flattest_lo) {
        let m = u.1 - l.1;
        if m < 0.0 {
            x = x.min(((u.0 - l.0) / -m).max(0.0));
        }
    }
    if !x.is_finite() {
        return None;
    }
    for _ in 0..st.up.len() + st.lo.len() + 2 {
        // φ(x) with the active pair, ties broken for the left derivative.
        let (mut umin, mut ua) = (f64::INFINITY, None::<(f64, f64)>);
        for (a, b) in ups() {
            let v = a + b * x;
            if v < umin || (v == umin && ua.is_some_and(|w| b > w.1)) {
                umin = v;
                ua = Some((a, b));
            }
        }
        let (mut lmax, mut la) = (f64::NEG_INFINITY, None::<(f64, f64)>);
        for (a, b) in lower.clone() {
            let v = a + b * x;
            if v > lmax || (v == lmax && la.is_some_and(|w| b < w.1)) {
                lmax = v;
                la = Some((a, b));
            }
        }
        let gap = umin - lmax;
        let scale = umin.abs().max(lmax.abs()).max(f64::MIN_POSITIVE);
        if gap >= -1e-14 * scale || x == 0.0 {
            return Some(x);
        }
        let (Some(u), Some(l)) = (ua, la) else {
            return Some(x);
        };
        let m = u.1 - l.1;
        if m >= 0.0 {
            // Cannot happen for a concave gap with φ(0) ≥ 0; keep x rather than loop.
            return Some(x);
        }
        let next = ((u.0 - l.0) / -m).max(0.0);
        if next >= x {
            return Some(x);
        }
        x = next;
    }
    Some(x)
}

/// θ′, θ″ and θ‴ of the path on the check grid: every grid interval cut into `m` equal parts
/// in s (n values per point, row-major). Grid point k is check point k·m. With torque limits,
/// also the torque coefficients a, b of τ = a u + b x and their s-slopes a′, b′.
struct PathSamples {
    n: usize,
    m: usize,
    d1: Vec<f64>,
    d2: Vec<f64>,
    d3: Vec<f64>,
    torque: Option<TorqueSamples>,
}

/// a, a′, b, b′ of one check point (n values each).
type TorqueRow<'a> = (&'a [f64], &'a [f64], &'a [f64], &'a [f64]);

struct TorqueSamples {
    a: Vec<f64>,
    da: Vec<f64>,
    b: Vec<f64>,
    db: Vec<f64>,
}

/// a = H* θ′ and b = H* θ″ + c*(θ, θ′) θ′ at θ(s) with their s-derivatives, by the inverse
/// dynamics in dual numbers seeded with the path's derivatives.
fn torque_coefficients(
    robot: &Robot,
    q: &[f64],
    d1: &[f64],
    d2: &[f64],
    d3: &[f64],
    out: (&mut [f64], &mut [f64], &mut [f64], &mut [f64]),
) {
    let dual = |re: &[f64], eps: &[f64]| -> Vec<Dual64> {
        re.iter()
            .zip(eps)
            .map(|(&r, &e)| Dual64::new(r, e))
            .collect()
    };
    let zero = vec![0.0; q.len()];
    let qd = dual(q, d1);
    let a = dynamics::solve(robot, &qd, &dual(&zero, &zero), &dual(d1, d2)).torques;
    let b = dynamics::solve(robot, &qd, &dual(d1, d2), &dual(d2, d3)).torques;
    let (oa, oda, ob, odb) = out;
    for j in 0..q.len() {
        (oa[j], oda[j], ob[j], odb[j]) = (a[j].re, a[j].eps, b[j].re, b[j].eps);
    }
}

impl PathSamples {
    fn new(path: &Trajectory, s: &[f64], m: usize, dynamics: Option<&Robot>) -> PathSamples {
        let n = path.dof();
        let points = (s.len() - 1) * m + 1;
        let mut out = PathSamples {
            n,
            m,
            d1: vec![0.0; points * n],
            d2: vec![0.0; points * n],
            d3: vec![0.0; points * n],
            torque: dynamics.map(|_| TorqueSamples {
                a: vec![0.0; points * n],
                da: vec![0.0; points * n],
                b: vec![0.0; points * n],
                db: vec![0.0; points * n],
            }),
        };
        let (mut q, mut e1, mut e2) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for k in 0..points {
            let (i, j) = (k / m, k % m);
            let sk = if j == 0 {
                s[i]
            } else {
                s[i] + (s[i + 1] - s[i]) * j as f64 / m as f64
            };
            let r = k * n..(k + 1) * n;
            path.path_derivatives(
                sk,
                &mut out.d1[r.clone()],
                &mut out.d2[r.clone()],
                &mut out.d3[r.clone()],
            );
            if let (Some(robot), Some(t)) = (dynamics, out.torque.as_mut()) {
                path.path_point(sk, &mut q, &mut e1, &mut e2);
                torque_coefficients(
                    robot,
                    &q,
                    &out.d1[r.clone()],
                    &out.d2[r.clone()],
                    &out.d3[r.clone()],
                    (
                        &mut t.a[r.clone()],
                        &mut t.da[r.clone()],
                        &mut t.b[r.clone()],
                        &mut t.db[r],
                    ),
                );
            }
        }
        out
    }

    /// a, a′, b, b′ at check point k (with torque limits).
    #[inline]
    fn torque_at(&self, k: usize) -> Option<TorqueRow<'_>> {
        let r = k * self.n..(k + 1) * self.n;
        self.torque
            .as_ref()
            .map(|t| (&t.a[r.clone()], &t.da[r.clone()], &t.b[r.clone()], &t.db[r]))
    }

    /// θ′, θ″, θ‴ at check point k.
    #[inline]
    fn at(&self, k: usize) -> (&[f64], &[f64], &[f64]) {
        let r = k * self.n..(k + 1) * self.n;
        (&self.d1[r.clone()], &self.d2[r.clone()], &self.d3[r])
    }

    /// θ′, θ″ at grid point k.
    #[inline]
    fn grid(&self, k: usize) -> (&[f64], &[f64]) {
        let (a, b, _) = self.at(k * self.m);
        (a, b)
    }
}

/// Interval i's half-planes in (x_i, u_i) with the limits scaled by `sigma` (≤ 1: tightened).
#[allow(clippy::too_many_arguments)]
fn stage(
    lines: &mut Vec<Line>,
    limits: &Limits,
    grid: &PathSamples,
    i: usize,
    ds: f64,
    sigma: f64,
) {
    lines.clear();
    let (a0, b0) = grid.grid(i);
    let (a1, b1) = grid.grid(i + 1);
    let two = 2.0 * ds;
    // x_{i+1} = x + 2Δu ≥ 0 (and ≤ K_{i+1}, the passes' extra bound)
    lines.push(Line {
        p: -1.0,
        q: -two,
        r: 0.0,
    });
    for j in 0..grid.n {
        let amax = sigma * limits.acceleration[j];
        let vmax2 = (sigma * limits.velocity[j]).powi(2);
        // θ'_j(s_i)² x ≤ V², θ'_j(s_{i+1})² (x + 2Δu) ≤ V²
        if a0[j] != 0.0 {
            lines.push(Line {
                p: a0[j] * a0[j],
                q: 0.0,
                r: vmax2,
            });
        }
        if a1[j] != 0.0 {
            let w = a1[j] * a1[j];
            lines.push(Line {
                p: w,
                q: w * two,
                r: vmax2,
            });
        }
        // |θ''_j(s_i) x + θ'_j(s_i) u| ≤ A at the start,
        // |θ''_j(s_{i+1}) (x + 2Δu) + θ'_j(s_{i+1}) u| ≤ A at the end.
        for (p, q) in [(b0[j], a0[j]), (b1[j], a1[j] + two * b1[j])] {
            if p != 0.0 || q != 0.0 {
                lines.push(Line { p, q, r: amax });
                lines.push(Line {
                    p: -p,
                    q: -q,
                    r: amax,
                });
            }
        }
    }
    // |b_j x + a_j u| ≤ T_j at the start, |b_j (x + 2Δu) + a_j u| ≤ T_j at the end.
    let ends = grid
        .torque_at(i * grid.m)
        .zip(grid.torque_at((i + 1) * grid.m));
    if let Some(((ta0, _, tb0, _), (ta1, _, tb1, _))) = ends {
        for j in 0..grid.n {
            let tmax = sigma * limits.torque[j];
            if !tmax.is_finite() {
                continue;
            }
            for (p, q) in [(tb0[j], ta0[j]), (tb1[j], ta1[j] + two * tb1[j])] {
                if p != 0.0 || q != 0.0 {
                    lines.push(Line { p, q, r: tmax });
                    lines.push(Line {
                        p: -p,
                        q: -q,
                        r: tmax,
                    });
                }
            }
        }
    }
}

/// The stages of every interval with the per-interval scales `sigma`; with `only`, just
/// the intervals it marks are rebuilt.
fn build_stages(
    stages: &mut [Stage],
    limits: &Limits,
    grid: &PathSamples,
    s: &[f64],
    sigma: &[f64],
    only: Option<&[bool]>,
) {
    let mut lines = Vec::with_capacity(2 + 10 * grid.n);
    for (i, st) in stages.iter_mut().enumerate() {
        if only.is_some_and(|o| !o[i]) {
            continue;
        }
        stage(&mut lines, limits, grid, i, s[i + 1] - s[i], sigma[i]);
        *st = Stage::new(&lines);
    }
}

/// The backward and forward passes over the stages: x_k at the grid points.
fn passes(stages: &[Stage], s: &[f64]) -> Result<Vec<f64>> {
    let n = s.len() - 1;
    // K_N = {0}: the law ends at rest, ṡ = 0, and starts there (x_0 = 0).
    let mut hi = vec![0.0; n + 1];
    // x_{i+1} = x + 2Δu ≤ K_{i+1}: u ≤ K_{i+1}/(2Δ) − x/(2Δ)
    let next = |i: usize, hi: f64| {
        let w = 1.0 / (2.0 * (s[i + 1] - s[i]));
        Some((hi * w, -w))
    };
    for i in (0..n).rev() {
        hi[i] = max_x(&stages[i], next(i, hi[i + 1])).ok_or_else(|| {
            Error::invalid(
                "trajectory",
                format!(
                    "the path does not move between s = {} and s = {} (θ' = θ'' = 0 for every \
                     joint), so no limit bounds its speed there; zero duration is not meaningful",
                    s[i],
                    s[i + 1]
                ),
            )
        })?;
    }
    let mut x = vec![0.0; n + 1];
    for i in 0..n {
        let ds = s[i + 1] - s[i];
        let u = stages[i].u_max(x[i], next(i, hi[i + 1]));
        x[i + 1] = (x[i] + 2.0 * ds * u).clamp(0.0, hi[i + 1]);
    }
    x[n] = 0.0;
    Ok(x)
}

/// The largest and least value on [0, 1] of the cubic Hermite interpolant of values f0, f1 and
/// slopes m0, m1 (per unit of the interval): the ends and the roots of its derivative
/// A σ² + B σ + C, A = 6 f0 + 3 m0 − 6 f1 + 3 m1, B = −6 f0 − 4 m0 + 6 f1 − 2 m1, C = m0.
#[inline]
fn hermite_range(f0: f64, f1: f64, m0: f64, m1: f64) -> (f64, f64) {
    let (mut hi, mut lo) = (f0.max(f1), f0.min(f1));
    let a = 6.0 * (f0 - f1) + 3.0 * (m0 + m1);
    let b = 6.0 * (f1 - f0) - 4.0 * m0 - 2.0 * m1;
    let c = m0;
    let mut root = |x: f64| {
        if x > 0.0 && x < 1.0 {
            let (x2, x3) = (x * x, x * x * x);
            let v = (2.0 * x3 - 3.0 * x2 + 1.0) * f0
                + (x3 - 2.0 * x2 + x) * m0
                + (3.0 * x2 - 2.0 * x3) * f1
                + (x3 - x2) * m1;
            hi = hi.max(v);
            lo = lo.min(v);
        }
    };
    let scale = a.abs().max(b.abs()).max(c.abs());
    if scale == 0.0 {
        return (hi, lo);
    }
    if a.abs() <= 1e-12 * scale {
        if b != 0.0 {
            root(-c / b);
        }
    } else {
        let disc = b * b - 4.0 * a * c;
        if disc >= 0.0 {
            // the stable pair of roots
            let q = -0.5 * (b + b.signum() * disc.sqrt());
            root(q / a);
            if q != 0.0 {
                root(c / q);
            }
        }
    }
    (hi, lo)
}

/// Per interval, the largest ratio to a velocity limit and to an acceleration limit on the
/// check, and per joint the peaks of |θ̇_j| and |θ̈_j|.
struct Check {
    ratio_v: Vec<f64>,
    ratio_a: Vec<f64>,
    ratio_t: Vec<f64>,
    peak_v: Vec<f64>,
    peak_a: Vec<f64>,
    peak_t: Vec<f64>,
}

/// The limits between grid points. On each check part of interval i, with x = x_i + 2 u_i
/// (s − s_i), the squared velocity h = θ′² x (h′ = 2 θ′θ″ x + 2 θ′² u) and the acceleration
/// g = θ″ x + θ′ u (g′ = θ‴ x + 3 θ″ u) are known with their s-slopes at both ends; the
/// extremes of their cubic Hermite interpolants (error Δ⁴/384 · max |f⁗| per part) give the
/// peaks.
fn check(limits: &Limits, samples: &PathSamples, s: &[f64], x: &[f64]) -> Check {
    let (n, m) = (samples.n, samples.m);
    let intervals = s.len() - 1;
    let mut out = Check {
        ratio_v: vec![0.0; intervals],
        ratio_a: vec![0.0; intervals],
        ratio_t: vec![0.0; intervals],
        peak_v: vec![0.0; n],
        peak_a: vec![0.0; n],
        peak_t: vec![0.0; n],
    };
    for i in 0..intervals {
        let ds = s[i + 1] - s[i];
        let u = (x[i + 1] - x[i]) / (2.0 * ds);
        let h = ds / m as f64;
        let x_at = |j: usize| {
            if j == m {
                x[i + 1]
            } else {
                (x[i] + 2.0 * u * h * j as f64).max(0.0)
            }
        };
        let (mut rv, mut ra, mut rt) = (0.0f64, 0.0f64, 0.0f64);
        // The interpolant is the chord plus σ(1−σ)[(m0 − d)(1−σ) − (m1 − d)σ], d = f1 − f0, so
        // it stays within ¼ max(|m0 − d|, |m1 − d|) of [min f, max f]: the cubic's extremes
        // are only needed where that could reach the limit or the peak so far.
        let slack = |f0: f64, f1: f64, m0: f64, m1: f64| {
            let d = f1 - f0;
            0.25 * (m0 - d).abs().max((m1 - d).abs())
        };
        for j in 0..m {
            let (xa, xb) = (x_at(j), x_at(j + 1));
            let (a0, b0, c0) = samples.at(i * m + j);
            let (a1, b1, c1) = samples.at(i * m + j + 1);
            for k in 0..n {
                let (vl, al) = (limits.velocity[k], limits.acceleration[k]);
                let (hv0, hv1) = (a0[k] * a0[k] * xa, a1[k] * a1[k] * xb);
                let dv0 = h * 2.0 * a0[k] * (b0[k] * xa + a0[k] * u);
                let dv1 = h * 2.0 * a1[k] * (b1[k] * xb + a1[k] * u);
                let top = hv0.max(hv1);
                let pv2 = out.peak_v[k] * out.peak_v[k];
                let vmax = if top + slack(hv0, hv1, dv0, dv1) <= (vl * vl).min(pv2) {
                    top
                } else {
                    hermite_range(hv0, hv1, dv0, dv1).0
                };
                let (g0, g1) = (b0[k] * xa + a0[k] * u, b1[k] * xb + a1[k] * u);
                let dg0 = h * (c0[k] * xa + 3.0 * b0[k] * u);
                let dg1 = h * (c1[k] * xb + 3.0 * b1[k] * u);
                let e = slack(g0, g1, dg0, dg1);
                let bound = al.min(out.peak_a[k]);
                let (ghi, glo) = if g0.max(g1) + e <= bound && g0.min(g1) - e >= -bound {
                    (g0.max(g1), g0.min(g1))
                } else {
                    hermite_range(g0, g1, dg0, dg1)
                };
                let pv = vmax.max(0.0).sqrt();
                let pa = ghi.max(-glo);
                out.peak_v[k] = out.peak_v[k].max(pv);
                out.peak_a[k] = out.peak_a[k].max(pa);
                rv = rv.max(pv / vl);
                ra = ra.max(pa / al);
            }
            // The torque g = b x + a u, g′ = b′ x + 2 b u + a′ u, likewise.
            let ends = samples
                .torque_at(i * m + j)
                .zip(samples.torque_at(i * m + j + 1));
            if let Some(((ta0, tda0, tb0, tdb0), (ta1, tda1, tb1, tdb1))) = ends {
                for k in 0..n {
                    let tl = limits.torque[k];
                    let (g0, g1) = (tb0[k] * xa + ta0[k] * u, tb1[k] * xb + ta1[k] * u);
                    let dg0 = h * (tdb0[k] * xa + (2.0 * tb0[k] + tda0[k]) * u);
                    let dg1 = h * (tdb1[k] * xb + (2.0 * tb1[k] + tda1[k]) * u);
                    let e = slack(g0, g1, dg0, dg1);
                    let bound = tl.min(out.peak_t[k]);
                    let (ghi, glo) = if g0.max(g1) + e <= bound && g0.min(g1) - e >= -bound {
                        (g0.max(g1), g0.min(g1))
                    } else {
                        hermite_range(g0, g1, dg0, dg1)
                    };
                    let pt = ghi.max(-glo);
                    out.peak_t[k] = out.peak_t[k].max(pt);
                    if tl.is_finite() {
                        rt = rt.max(pt / tl);
                    }
                }
            }
        }
        out.ratio_v[i] = rv;
        out.ratio_a[i] = ra;
        out.ratio_t[i] = rt;
    }
    out
}

/// The minimum-time law of `path` under `limits` on `points` uniform grid points of s, with
/// the limits checked and kept between grid points (module docs). Torque limits need the
/// robot whose dynamics give the torques (`dynamics`).
pub fn retime_with(
    path: &Trajectory,
    limits: &Limits,
    dynamics: Option<&Robot>,
    points: usize,
) -> Result<Retimed> {
    let n = path.dof();
    if limits.velocity.len() != n || limits.acceleration.len() != n || limits.torque.len() != n {
        return Err(Error::invalid(
            "limits",
            format!("needs {n} velocity, acceleration and torque limits (one per joint)"),
        ));
    }
    limits.check()?;
    let dynamics = if limits.has_torque() {
        match dynamics {
            Some(r) if r.dof() == n => Some(r),
            _ => {
                return Err(Error::invalid(
                    "limits",
                    "torque limits need the robot of the path (its dynamics give the torques)",
                ))
            }
        }
    } else {
        None
    };
    if !(MIN_POINTS..=MAX_POINTS).contains(&points) {
        return Err(Error::invalid(
            "grid",
            format!("must be from {MIN_POINTS} to {MAX_POINTS} grid points, got {points}"),
        ));
    }
    let intervals = points - 1;
    let s: Vec<f64> = (0..points)
        .map(|k| {
            if k == intervals {
                1.0
            } else {
                k as f64 / intervals as f64
            }
        })
        .collect();
    // At least CHECK_PARTS parts of the check in all.
    let m = CHECK_PARTS.div_ceil(intervals).max(1);
    let grid = PathSamples::new(path, &s, m, dynamics);
    // The uniform law at the path's t_f,min is itself a law within the limits: the fastest law
    // is never slower. On a coarse grid (or where the path rests inside, so that no limit
    // bounds ṡ there) the discretised TOPP-RA law can be; then the uniform law is taken.
    // Under x = 1/T², u = 0 the torques are b/T²: T ≥ √(|b_j| / T_j) on the check (which then
    // verifies the law between its points, and stretches it if need be).
    let torque_tf = match &grid.torque {
        Some(t) => {
            t.b.chunks_exact(n)
                .flat_map(|b| {
                    b.iter()
                        .zip(&limits.torque)
                        .map(|(b, l)| (b.abs() / l).sqrt())
                })
                .fold(0.0, f64::max)
        }
        None => 0.0,
    };
    let uniform_tf = path
        .tf_min(&limits.velocity, &limits.acceleration)
        .max(torque_tf);
    if !(uniform_tf.is_finite() && uniform_tf > 0.0) {
        return Err(Error::invalid(
            "trajectory",
            "the path does not move (θ' = 0 for every joint throughout): it has no motion to \
             retime, and zero duration is not meaningful",
        ));
    }
    let uniform = {
        let x = vec![1.0 / (uniform_tf * uniform_tf); points];
        let chk = check(limits, &grid, &s, &x);
        stretched(&s, x, chk, 0, Law::Uniform)
    };
    let pick = match topp_ra(limits, &grid, &s, intervals) {
        Ok(fast)
            if fast.law.duration()
                <= uniform.as_ref().map_or(f64::INFINITY, |u| u.law.duration()) =>
        {
            Ok(fast)
        }
        Ok(fast) => uniform.or(Ok(fast)),
        Err(e) => uniform.map_err(|_| e),
    }?;
    let max_ratio = (0..n)
        .map(|k| {
            (pick.chk.peak_v[k] / limits.velocity[k])
                .max(pick.chk.peak_a[k] / limits.acceleration[k])
                .max(pick.chk.peak_t[k] / limits.torque[k])
        })
        .fold(0.0, f64::max);
    Ok(Retimed {
        path: path.clone(),
        law: pick.law,
        limits: limits.clone(),
        report: Report {
            max_excess: (max_ratio - 1.0).max(0.0),
            max_ratio,
            peak_velocity: pick.chk.peak_v,
            peak_acceleration: pick.chk.peak_a,
            peak_torque: pick.chk.peak_t,
            uniform_duration: uniform_tf,
            repairs: pick.repairs,
            stretch: pick.stretch,
            check_samples: intervals * m + 1,
            kind: pick.kind,
        },
    })
}

/// A time law on the grid with its check, before it is chosen.
struct Candidate {
    law: TimeLaw,
    chk: Check,
    repairs: usize,
    stretch: f64,
    kind: Law,
}

/// TOPP-RA's law on the grid: the passes, the local tightening where the check finds the
/// limits exceeded between grid points, and the stretch of what is left.
fn topp_ra(limits: &Limits, grid: &PathSamples, s: &[f64], intervals: usize) -> Result<Candidate> {
    let mut sigma = vec![1.0; intervals];
    let mut stages = vec![Stage::default(); intervals];
    build_stages(&mut stages, limits, grid, s, &sigma, None);
    let mut x = passes(&stages, s)?;
    let mut chk = check(limits, grid, s, &x);
    let mut repairs = 0;
    while repairs < MAX_REPAIRS {
        let mut changed = vec![false; intervals];
        for i in 0..intervals {
            let r = chk.ratio_v[i].max(chk.ratio_a[i]).max(chk.ratio_t[i]);
            if r > 1.0 + REPAIR_SLACK {
                // A little beyond the ratio, so that one pass usually does.
                sigma[i] /= r * (1.0 + 1e-12);
                changed[i] = true;
            }
        }
        if !changed.contains(&true) {
            break;
        }
        repairs += 1;
        build_stages(&mut stages, limits, grid, s, &sigma, Some(&changed));
        x = passes(&stages, s)?;
        chk = check(limits, grid, s, &x);
    }
    stretched(s, x, chk, repairs, Law::ToppRa)
}

/// What is left over the limits on the check taken out by stretching the law in time by c
/// (x/c²: velocities /c, accelerations /c²).
fn stretched(
    s: &[f64],
    mut x: Vec<f64>,
    mut chk: Check,
    repairs: usize,
    kind: Law,
) -> Result<Candidate> {
    let rv = chk.ratio_v.iter().copied().fold(0.0, f64::max);
    let ra = chk.ratio_a.iter().copied().fold(0.0, f64::max);
    let rt = chk.ratio_t.iter().copied().fold(0.0, f64::max);
    let c = rv.max(ra.sqrt()).max(rt.sqrt()).max(1.0);
    if c > 1.0 + RATIO_SLACK {
        for v in x.iter_mut() {
            *v /= c * c;
        }
        for v in chk.peak_v.iter_mut() {
            *v /= c;
        }
        for v in chk.peak_a.iter_mut().chain(chk.peak_t.iter_mut()) {
            *v /= c * c;
        }
    }
    Ok(Candidate {
        law: TimeLaw::new(s.to_vec(), x)?,
        chk,
        repairs,
        stretch: if c > 1.0 + RATIO_SLACK { c } else { 1.0 },
        kind,
    })
}

/// The minimum-time law of `path` under `robot`'s joint rate limits (which must all be
/// finite) and, with `torque`, its torque limits, on `points` grid points
/// ([`DEFAULT_POINTS`] when None).
pub fn retime(
    robot: &Robot,
    path: &Trajectory,
    points: Option<usize>,
    torque: bool,
) -> Result<Retimed> {
    if path.dof() != robot.dof() {
        return Err(Error::invalid(
            "trajectory",
            format!("has {} joints, the robot {}", path.dof(), robot.dof()),
        ));
    }
    let limits = if torque {
        Limits::with_torque(robot)?
    } else {
        Limits::of(robot)?
    };
    retime_with(path, &limits, Some(robot), points.unwrap_or(DEFAULT_POINTS))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(p: f64, q: f64, r: f64) -> Line {
        Line { p, q, r }
    }

    fn max_x(l: &[Line]) -> Option<f64> {
        super::max_x(&Stage::new(l), None)
    }

    #[test]
    fn max_x_solves_small_programs() {
        // u ≤ 1 − x, u ≥ x − 3 → 1 − x ≥ x − 3 → x ≤ 2
        let l = [line(1.0, 1.0, 1.0), line(1.0, -1.0, 3.0)];
        assert!((max_x(&l).unwrap() - 2.0).abs() < 1e-15);
        // with a cap at 1.5
        let l = [
            line(1.0, 1.0, 1.0),
            line(1.0, -1.0, 3.0),
            line(2.0, 0.0, 3.0),
        ];
        assert!((max_x(&l).unwrap() - 1.5).abs() < 1e-15);
        // several pieces: u ≤ 4 − x, u ≤ 6 − 2x, u ≥ −1, u ≥ 0.5 x − 2.5: the root of the
        // piecewise gap is where 6 − 2x = 0.5x − 2.5, x = 3.4
        let l = [
            line(1.0, 1.0, 4.0),
            line(2.0, 1.0, 6.0),
            line(0.0, -1.0, 1.0),
            line(0.5, -1.0, 2.5),
        ];
        assert!((max_x(&l).unwrap() - 3.4).abs() < 1e-14, "{:?}", max_x(&l));
        // unbounded: u ≤ 1, u ≥ −1
        let l = [line(0.0, 1.0, 1.0), line(0.0, -1.0, 1.0)];
        assert!(max_x(&l).is_none());
    }

    #[test]
    fn max_x_matches_brute_force_on_random_programs() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(7);
        for _ in 0..2000 {
            let k = rng.random_range(2..12);
            let mut l: Vec<Line> = (0..k)
                .map(|_| {
                    line(
                        rng.random_range(-2.0..2.0),
                        rng.random_range(-2.0..2.0),
                        rng.random_range(0.0..3.0),
                    )
                })
                .collect();
            l.push(line(1.0, 0.0, 50.0));
            let got = max_x(&l).unwrap();
            // brute force: the largest x on a fine scan with a feasible u
            let feasible = |x: f64| {
                let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
                for c in &l {
                    if c.q > 0.0 {
                        hi = hi.min((c.r - c.p * x) / c.q);
                    } else if c.q < 0.0 {
                        lo = lo.max((c.r - c.p * x) / c.q);
                    } else if c.p * x > c.r + 1e-12 {
                        return false;
                    }
                }
                lo <= hi + 1e-9
            };
            assert!(feasible(got * (1.0 - 1e-12)), "{got} infeasible for {l:?}");
            assert!(
                !feasible(got * (1.0 + 1e-6) + 1e-6),
                "{got} not the largest: {l:?}"
            );
        }
    }
}
