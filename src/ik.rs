//! Inverse kinematics of the arm with its base held at its start (the base frame): the
//! final configurations θf that put the end-effector at a target pose, and the self-motion
//! manifold of a redundant arm through them.
//!
//! - The pose residual is e(θ) = (p_d − p_e(θ), Log(R_d R_e(θ)ᵀ)) (m, rad), with the
//!   geometric Jacobian ∂p_e/∂θ_i = z_i × (p_e − a_i), ω_i = z_i ([`EndJacobians`]); Log is
//!   the rotation vector, so ‖e_ω‖ is the rotation angle of the attitude error.
//! - A solve is Levenberg–Marquardt on ½‖e‖² (damped least squares, the damping adapted by
//!   the step's success) over the joints inside their limits: a joint at a limit whose step
//!   would leave it is held there (an active set), and the last steps are Gauss–Newton, so the
//!   residual falls to rounding (≈ 1e-15).
//! - Self-motion: for n > 6 joints the Jacobian has a null space; a walk along its first
//!   direction, each step projected back onto the pose by the same solve, follows the
//!   one-parameter family of configurations of a 7-joint arm until a joint limit or the
//!   family closes on itself.
use nalgebra::{DMatrix, DVector, Matrix3, Quaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::disturbance;
use crate::error::{Error, Result};
use crate::kinematics::{end_effector, EndJacobians};
use crate::quat;
use crate::robot::{Frame, Robot};
use crate::trajectory::FINAL_ANGLE_MARGIN;

/// A solution is a solution when its residual is at most this (m and rad).
pub const IK_TOLERANCE: f64 = 1e-10;
/// Two solutions are distinct when some joint differs by more than this (rad).
pub const DISTINCT: f64 = 0.1;
/// Most solutions returned.
pub const MAX_SOLUTIONS: usize = 1000;

/// How solutions are searched for.
#[derive(Clone, Debug, PartialEq)]
pub struct IkOptions {
    /// Random seeds of the solve besides the given start configuration.
    pub seeds: usize,
    /// Seed of the random start configurations.
    pub seed: u64,
    /// Iterations of one solve.
    pub max_iter: usize,
    /// Follow the self-motion manifold of each solution (n > 6 joints).
    pub self_motion: bool,
    /// Step (rad, Euclidean in θ) of the self-motion walk, and its most steps each way.
    pub step: f64,
    pub max_steps: usize,
    /// Most solutions returned.
    pub max_solutions: usize,
}

impl Default for IkOptions {
    fn default() -> Self {
        IkOptions {
            seeds: 8,
            seed: 0,
            max_iter: 200,
            self_motion: true,
            step: 0.05,
            max_steps: 400,
            max_solutions: 64,
        }
    }
}

impl IkOptions {
    pub fn validate(&self) -> Result<()> {
        if self.seeds > 10_000 {
            return Err(Error::invalid(
                "seeds",
                format!("must be at most 10000, got {}", self.seeds),
            ));
        }
        if !(1..=100_000).contains(&self.max_iter) {
            return Err(Error::invalid(
                "max_iter",
                format!("must be from 1 to 100000, got {}", self.max_iter),
            ));
        }
        if !(self.step.is_finite() && self.step > 1e-6 && self.step <= 1.0) {
            return Err(Error::invalid(
                "step",
                format!("must be from 1e-6 to 1 rad, got {}", self.step),
            ));
        }
        if self.max_steps > 100_000 {
            return Err(Error::invalid(
                "max_steps",
                format!("must be at most 100000, got {}", self.max_steps),
            ));
        }
        if !(1..=MAX_SOLUTIONS).contains(&self.max_solutions) {
            return Err(Error::invalid(
                "max_solutions",
                format!(
                    "must be from 1 to {MAX_SOLUTIONS}, got {}",
                    self.max_solutions
                ),
            ));
        }
        Ok(())
    }
}

/// One configuration and how well it reaches the pose.
#[derive(Clone, Debug, PartialEq)]
pub struct IkSolution {
    pub angles: Vec<f64>,
    /// ‖p_d − p_e‖ (m) and the attitude error angle (rad).
    pub position_error: f64,
    pub attitude_error: f64,
}

impl IkSolution {
    pub fn reached(&self) -> bool {
        self.position_error <= IK_TOLERANCE && self.attitude_error <= IK_TOLERANCE
    }

    fn residual(&self) -> f64 {
        self.position_error.hypot(self.attitude_error)
    }
}

/// The joint box the solutions keep to: the limits, less the margin the free final angles
/// of a cartesian problem keep ([`FINAL_ANGLE_MARGIN`] of the half-range).
pub fn joint_box(robot: &Robot) -> (Vec<f64>, Vec<f64>) {
    let (lo, hi) = (robot.lower_limits(), robot.upper_limits());
    let m: Vec<f64> = lo
        .iter()
        .zip(&hi)
        .map(|(l, h)| (h - l) / 2.0 * FINAL_ANGLE_MARGIN)
        .collect();
    (
        lo.iter().zip(&m).map(|(l, m)| l + m).collect(),
        hi.iter().zip(&m).map(|(h, m)| h - m).collect(),
    )
}

/// The pose residual e(θ) (6) and its Jacobian ∂e/∂θ (6 × n).
fn residual(robot: &Robot, target: &Frame, q: &[f64]) -> (DVector<f64>, DMatrix<f64>) {
    let ej = EndJacobians::compute(robot, q);
    let n = q.len();
    let ee = ej.end_effector;
    let dq = quat::from_rotation(&(target.r * ee.r.transpose()), &Quaternion::identity());
    let w = disturbance::rotation_gradient(&dq) * disturbance::rotation(&dq);
    let ep: Vector3<f64> = target.p - ee.p;
    let e = DVector::from_iterator(6, ep.iter().chain(w.iter()).copied());
    // Turning joint i by δθ turns the end-effector by Exp(z_i δθ) in the inertial frame, so
    // R_d R_eᵀ gains the right factor Exp(−z_i δθ): ∂e_ω/∂θ_i = −J_r⁻¹(e_ω) z_i.
    let jinv: Matrix3<f64> = quat::right_jacobian_inverse(&w);
    let mut jac = DMatrix::zeros(6, n);
    for i in 0..n {
        let dp = -ej.d_position[i];
        let dw = -(jinv * ej.d_rotation[i]);
        for r in 0..3 {
            jac[(r, i)] = dp[r];
            jac[(3 + r, i)] = dw[r];
        }
    }
    (e, jac)
}

fn errors(robot: &Robot, target: &Frame, q: &[f64]) -> (f64, f64) {
    let ee = end_effector(robot, q);
    let dq = quat::from_rotation(&(target.r * ee.r.transpose()), &Quaternion::identity());
    (
        (target.p - ee.p).norm(),
        quat::rotation_angle(&Quaternion::identity(), &dq),
    )
}

fn solution(robot: &Robot, target: &Frame, q: Vec<f64>) -> IkSolution {
    let (position_error, attitude_error) = errors(robot, target, &q);
    IkSolution {
        angles: q,
        position_error,
        attitude_error,
    }
}

/// One damped least-squares solve from `start` (clipped into the joint box).
pub fn solve(robot: &Robot, target: &Frame, start: &[f64], max_iter: usize) -> IkSolution {
    let (lo, hi) = joint_box(robot);
    let n = robot.dof();
    let mut q: Vec<f64> = (0..n).map(|i| start[i].clamp(lo[i], hi[i])).collect();
    let (mut e, mut jac) = residual(robot, target, &q);
    let mut cost = e.norm_squared();
    let mut lambda = 1e-3;
    for _ in 0..max_iter {
        if cost.sqrt() < 1e-14 {
            break;
        }
        // Joints at a limit whose steepest-descent direction leaves the box are held.
        let g = jac.transpose() * &e;
        let free: Vec<usize> = (0..n)
            .filter(|&i| !((q[i] <= lo[i] && g[i] > 0.0) || (q[i] >= hi[i] && g[i] < 0.0)))
            .collect();
        if free.is_empty() {
            break;
        }
        let jf = jac.select_columns(free.iter());
        let jtj = jf.transpose() * &jf;
        let jte = jf.transpose() * &e;
        let mut improved = false;
        for _ in 0..30 {
            let mut a = jtj.clone();
            // Damping scaled by the diagonal (Marquardt), with a floor for rank loss.
            for k in 0..free.len() {
                a[(k, k)] += lambda * (jtj[(k, k)] + 1e-9);
            }
            let Some(ch) = a.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let step = ch.solve(&(-&jte));
            let mut trial = q.clone();
            for (k, &i) in free.iter().enumerate() {
                trial[i] = (q[i] + step[k]).clamp(lo[i], hi[i]);
            }
            let (e2, j2) = residual(robot, target, &trial);
            let c2 = e2.norm_squared();
            if c2.is_finite() && c2 < cost {
                q = trial;
                e = e2;
                jac = j2;
                cost = c2;
                lambda = (lambda / 10.0).max(1e-15);
                improved = true;
                break;
            }
            lambda *= 10.0;
            if lambda > 1e12 {
                break;
            }
        }
        if !improved {
            break;
        }
    }
    solution(robot, target, q)
}

/// The null-space direction of the residual Jacobian at q (unit, n > 6): the eigenvector
/// of JᵀJ with the least eigenvalue, signed to continue `previous`.
fn null_direction(jac: &DMatrix<f64>, previous: Option<&DVector<f64>>) -> DVector<f64> {
    let jtj = jac.transpose() * jac;
    let eig = jtj.symmetric_eigen();
    let k = eig.eigenvalues.imin();
    let mut v = eig.eigenvectors.column(k).into_owned();
    if let Some(p) = previous {
        if v.dot(p) < 0.0 {
            v = -v;
        }
    }
    v
}

/// Configurations along the self-motion manifold through the solution `q`, every
/// `spacing` rad (Euclidean) of the walk, both ways, each on the pose to the solve's
/// accuracy and inside the joint box. Empty for n ≤ 6.
pub fn self_motion(
    robot: &Robot,
    target: &Frame,
    q: &[f64],
    options: &IkOptions,
    spacing: f64,
) -> Vec<IkSolution> {
    let n = robot.dof();
    if n <= 6 {
        return Vec::new();
    }
    let (lo, hi) = joint_box(robot);
    let mut out = Vec::new();
    for sign in [1.0, -1.0] {
        let mut cur = q.to_vec();
        let mut dir: Option<DVector<f64>> = None;
        let mut walked = 0.0;
        let mut since = 0.0;
        for _ in 0..options.max_steps {
            let (_, jac) = residual(robot, target, &cur);
            let mut d = null_direction(&jac, dir.as_ref());
            if dir.is_none() {
                d *= sign;
            }
            // Stop at a joint limit: the family goes on only by leaving the box.
            let next: Vec<f64> = (0..n).map(|i| cur[i] + options.step * d[i]).collect();
            if (0..n).any(|i| next[i] < lo[i] || next[i] > hi[i]) {
                break;
            }
            let s = solve(robot, target, &next, 50);
            if !s.reached() {
                break;
            }
            let moved: f64 = (0..n)
                .map(|i| (s.angles[i] - cur[i]).powi(2))
                .sum::<f64>()
                .sqrt();
            walked += moved;
            since += moved;
            cur = s.angles.clone();
            dir = Some(d);
            if since >= spacing {
                since = 0.0;
                out.push(s);
            }
            // Closed on itself: back near the start after a long way round.
            let back = (0..n).all(|i| (cur[i] - q[i]).abs() < options.step);
            if walked > 4.0 * options.step && back {
                break;
            }
        }
    }
    out
}

fn distinct(a: &[f64], b: &[f64]) -> bool {
    a.iter().zip(b).any(|(x, y)| (x - y).abs() > DISTINCT)
}

fn check_target(target: &Frame) -> Result<()> {
    if target
        .p
        .iter()
        .chain(target.r.iter())
        .any(|v| !v.is_finite())
    {
        return Err(Error::invalid("target", "must be finite"));
    }
    let err = (target.r.transpose() * target.r - Matrix3::identity()).amax();
    if err > 1e-6 || target.r.determinant() < 0.0 {
        return Err(Error::invalid(
            "target.rotation",
            format!("must be a rotation matrix (orthonormal, det +1); off by {err:.1e}"),
        ));
    }
    Ok(())
}

/// All distinct configurations found that reach `target` (base frame), nearest to `near`
/// first (max-norm in θ), each within [`IK_TOLERANCE`]. Solves start from `near` and from
/// `options.seeds` uniform draws in the joint box; with `options.self_motion`, each solution's
/// self-motion manifold is sampled too. When no start reaches the pose, the best attempt is
/// returned alone, with its residual (the pose is then out of reach of the base-fixed arm,
/// or of the solve).
pub fn solutions(
    robot: &Robot,
    target: &Frame,
    near: &[f64],
    options: &IkOptions,
) -> Result<Vec<IkSolution>> {
    solutions_with(robot, target, near, &[], options)
}

/// [`solutions`] with more start configurations, solved after `near` and before the draws.
pub fn solutions_with(
    robot: &Robot,
    target: &Frame,
    near: &[f64],
    extra: &[Vec<f64>],
    options: &IkOptions,
) -> Result<Vec<IkSolution>> {
    options.validate()?;
    check_target(target)?;
    let n = robot.dof();
    if near.len() != n {
        return Err(Error::invalid(
            "near",
            format!("needs {n} values (one per joint), got {}", near.len()),
        ));
    }
    if let Some(i) = near.iter().position(|v| !v.is_finite()) {
        return Err(Error::invalid(format!("near[{i}]"), "must be finite"));
    }
    let (lo, hi) = joint_box(robot);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(options.seed);
    let mut starts = vec![near.to_vec()];
    for (j, e) in extra.iter().enumerate() {
        if e.len() != n || e.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid(
                format!("starts[{j}]"),
                format!("needs {n} finite values"),
            ));
        }
        starts.push(e.clone());
    }
    for _ in 0..options.seeds {
        starts.push(
            (0..n)
                .map(|i| lo[i] + (hi[i] - lo[i]) * rng.random::<f64>())
                .collect(),
        );
    }
    let tries: Vec<IkSolution> = {
        use rayon::prelude::*;
        starts
            .par_iter()
            .map(|s| solve(robot, target, s, options.max_iter))
            .collect()
    };
    let mut found: Vec<IkSolution> = Vec::new();
    let add = |s: IkSolution, found: &mut Vec<IkSolution>| {
        if s.reached() && found.iter().all(|f| distinct(&f.angles, &s.angles)) {
            found.push(s);
        }
    };
    for s in tries.iter().cloned() {
        add(s, &mut found);
    }
    if found.is_empty() {
        let best = tries
            .into_iter()
            .min_by(|a, b| a.residual().total_cmp(&b.residual()))
            .expect("at least one start");
        return Ok(vec![best]);
    }
    if options.self_motion {
        let roots = found.clone();
        let walks: Vec<Vec<IkSolution>> = {
            use rayon::prelude::*;
            roots
                .par_iter()
                .map(|r| self_motion(robot, target, &r.angles, options, 2.0 * DISTINCT))
                .collect()
        };
        for s in walks.into_iter().flatten() {
            add(s, &mut found);
        }
    }
    let dist = |a: &[f64]| {
        a.iter()
            .zip(near)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    };
    found.sort_by(|a, b| dist(&a.angles).total_cmp(&dist(&b.angles)));
    found.truncate(options.max_solutions);
    Ok(found)
}
