//! Planning problems: fitness functions the swarm optimizers minimise (eq 25 and the two
//! well-posed tasks of the design notes), evaluated in Rust without Python.
//!
//! - `Paper`: eq 25 over the paper family (x = β, one per joint),
//!   F = w_q ‖δq_b‖ + w_p ‖δp_b‖ + w_v L_θ̇ + w_a L_θ̈, with w = 1/J. Minimised by β = 0 (no
//!   motion): reproduced as the paper states it.
//! - `Joint`: θ0 and θf fixed (eq 15 holds exactly); x = the n × K shape coefficients c.
//! - `Cartesian`: an end-effector pose to reach at t_f, with a pose term
//!   w_e ‖p_e(t_f) − p_d‖ + w_o ‖δq_e‖; x = (θf, c), the joint family with free final angles
//!   (default), or x = (β, c), the paper family.
//!
//! L_θ̇ = Σ_i max(0, max_t |θ̇_i| − θ̇max_i), likewise L_θ̈, with the maxima taken at the times
//! the rollout evaluates the momentum map.
use std::sync::Arc;

use nalgebra::Quaternion;

use crate::constraints::clearance::{self, ClearanceLimit};
use crate::constraints::torque::TorqueLimit;
use crate::constraints::{rates, SwarmPoint};
use crate::disturbance::{Disturbance, Objective as BaseObjective};
use crate::error::{Error, Result};
use crate::ik::{self, IkOptions};
use crate::kinematics::{end_effector, Kinematics};
use crate::quat;
use crate::robot::{Frame, Robot};
use crate::rollout::{self, Integrator, DEFAULT_STEPS};
use crate::swarm::Objective;
use crate::trajectory::{spline, Shape, Trajectory};

/// Multiplicative weights of the fitness terms (the paper's J are their inverses).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Weights {
    /// Per unit of ‖δq_b‖ (eq 4), 1/J_q.
    pub attitude: f64,
    /// Per metre of base CoM travel ‖δp_b‖, 1/J_p.
    pub position: f64,
    /// Per rad/s of velocity-limit excess L_θ̇, 1/J_θ̇.
    pub velocity: f64,
    /// Per rad/s² of acceleration-limit excess L_θ̈, 1/J_θ̈.
    pub acceleration: f64,
    /// Per metre of end-effector position error at t_f (cartesian only).
    pub ee_position: f64,
    /// Per unit of ‖δq_e‖ at t_f (cartesian only).
    pub ee_attitude: f64,
    /// Per radian of the whole-motion measure of the objective: the peak rotation (`peak`),
    /// the root mean square rotation √∫₀¹φ²dτ (`integral`); unused by `final`.
    pub path: f64,
    /// Per metre that the closest checked pair comes inside the clearance margin.
    pub clearance: f64,
    /// Per unit of relative torque excess Σ_i (max |τ_i| / τmax_i − 1)⁺.
    pub torque: f64,
}

impl Weights {
    /// The defaults of each problem kind and objective (docs/guide/planning.md says why).
    pub fn defaults(kind: Kind, objective: BaseObjective) -> Weights {
        let path = if objective == BaseObjective::Final {
            0.0
        } else {
            1.0
        };
        let w = match kind {
            Kind::Paper => Weights {
                attitude: 1.0,
                position: 1.0,
                velocity: 1.0,
                acceleration: 1.0,
                ee_position: 0.0,
                ee_attitude: 0.0,
                path: 0.0,
                clearance: 0.0,
                torque: 0.0,
            },
            Kind::Joint => Weights {
                attitude: 1.0,
                position: 0.1,
                velocity: 10.0,
                acceleration: 10.0,
                ee_position: 0.0,
                ee_attitude: 0.0,
                path: 0.0,
                clearance: 10.0,
                torque: 10.0,
            },
            Kind::Cartesian => Weights {
                attitude: 1.0,
                position: 0.1,
                velocity: 10.0,
                acceleration: 10.0,
                ee_position: 100.0,
                ee_attitude: 100.0,
                path: 0.0,
                clearance: 10.0,
                torque: 10.0,
            },
        };
        Weights { path, ..w }
    }

    /// Each weight by its name in configs and dicts.
    pub fn fields_mut(&mut self) -> [(&'static str, &mut f64); 9] {
        [
            ("attitude", &mut self.attitude),
            ("position", &mut self.position),
            ("velocity", &mut self.velocity),
            ("acceleration", &mut self.acceleration),
            ("ee_position", &mut self.ee_position),
            ("ee_attitude", &mut self.ee_attitude),
            ("path", &mut self.path),
            ("clearance", &mut self.clearance),
            ("torque", &mut self.torque),
        ]
    }

    fn validate(&self) -> Result<()> {
        let mut w = *self;
        for (name, v) in w.fields_mut() {
            if !(v.is_finite() && *v >= 0.0) {
                return Err(Error::invalid(
                    format!("weights.{name}"),
                    format!("must be a finite number >= 0, got {v}"),
                ));
            }
        }
        Ok(())
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Paper,
    Joint,
    Cartesian,
}

impl Kind {
    pub fn parse(name: &str) -> Result<Kind> {
        match name {
            "paper" => Ok(Kind::Paper),
            "joint" => Ok(Kind::Joint),
            "cartesian" => Ok(Kind::Cartesian),
            other => Err(Error::invalid(
                "problem",
                format!("unknown problem {other:?}; use \"paper\", \"joint\" or \"cartesian\""),
            )),
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            Kind::Paper => "paper",
            Kind::Joint => "joint",
            Kind::Cartesian => "cartesian",
        }
    }
}

/// Which trajectory family a cartesian problem searches.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CartesianFamily {
    /// x = (θf, c): the joint family with free final angles, smooth and inside the joint
    /// limits by construction (eq 15 is gone because θf is free).
    Joint,
    /// x = (β, c): the paper's family, whose β fix the final angles.
    Paper,
}

impl CartesianFamily {
    pub fn parse(name: &str) -> Result<CartesianFamily> {
        match name {
            "joint" => Ok(CartesianFamily::Joint),
            "paper" => Ok(CartesianFamily::Paper),
            other => Err(Error::invalid(
                "family",
                format!("unknown family {other:?}; use \"joint\" or \"paper\""),
            )),
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            CartesianFamily::Joint => "joint",
            CartesianFamily::Paper => "paper",
        }
    }
}

/// The family and shape terms a problem's config or call names: `joint` (the monomial shape
/// terms), `paper`, or `spline` (the joint family with the B-splines of `segments` segments,
/// [`spline::DEFAULT_SEGMENTS`] if not given). `segments` with another family is refused, by
/// name, rather than ignored.
pub fn family_shape(name: &str, segments: Option<usize>) -> Result<(CartesianFamily, Shape)> {
    if name == "spline" {
        let segments = segments.unwrap_or(spline::DEFAULT_SEGMENTS);
        spline::check_segments(segments)?;
        return Ok((CartesianFamily::Joint, Shape::Spline { segments }));
    }
    let family = CartesianFamily::parse(name).map_err(|_| {
        Error::invalid(
            "family",
            format!("unknown family {name:?}; use \"joint\", \"spline\" or \"paper\""),
        )
    })?;
    if let Some(m) = segments {
        return Err(Error::invalid(
            "segments",
            format!(
                "only the spline family has segments; the {name} family has shape terms \
                 (shape_terms), leave segments out (got {m}) or give family = \"spline\""
            ),
        ));
    }
    Ok((family, Shape::Monomial))
}

// The trajectory module owns these (the bound of its shape terms, and the margin of its sine
// map that the inverse kinematics keeps too); named here as well for the code that reads them
// from the problem.
pub use crate::trajectory::{FINAL_ANGLE_MARGIN, MAX_SHAPE_TERMS};

/// The task-specific data of a problem.
#[derive(Clone, Debug)]
pub enum Task {
    Paper,
    /// Fixed final angles and K shape coefficients per joint.
    Joint {
        thetaf: Vec<f64>,
        k: usize,
    },
    /// Target end-effector pose at t_f, inertial frame; the family searched and its K shape
    /// terms per joint; and the final angles given with it, if any (those the target was
    /// computed from with the base held fixed): the straight path to them is where a user who
    /// ignores base motion would start, and one start of the local stage.
    ///
    /// For the joint family, `finals` holds the distinct final configurations that reach the
    /// target with the base held at its start (inverse kinematics and the self-motion
    /// manifold, nearest to θ0 first), and a pose-only target takes the nearest of them as
    /// its `thetaf`; when none reaches it, `reach` is the best attempt's residual (m, rad).
    Cartesian {
        target: Frame,
        k: usize,
        family: CartesianFamily,
        thetaf: Option<Vec<f64>>,
        finals: Vec<Vec<f64>>,
        reach: Option<(f64, f64)>,
    },
}

/// A cartesian target resolved for the joint family, the step before its problem is built:
/// the distinct final configurations that reach `target` with the base held at its start
/// (inverse kinematics and the self-motion manifold, nearest to θ0 first, `thetaf` among the
/// seeds when given), the final angles a pose-only target takes (the nearest), and, when none
/// reaches it, the best attempt's residual (m, rad).
#[allow(clippy::type_complexity)]
pub fn resolve_target(
    robot: &Robot,
    theta0: &[f64],
    target: &Frame,
    thetaf: Option<Vec<f64>>,
) -> Result<(Option<Vec<f64>>, Vec<Vec<f64>>, Option<(f64, f64)>)> {
    let extra: Vec<Vec<f64>> = thetaf.iter().cloned().collect();
    let sols = ik::solutions_with(robot, target, theta0, &extra, &IkOptions::default())?;
    if !sols[0].reached() {
        return Ok((
            thetaf,
            Vec::new(),
            Some((sols[0].position_error, sols[0].attitude_error)),
        ));
    }
    let thetaf = thetaf.or_else(|| Some(sols[0].angles.clone()));
    Ok((thetaf, sols.into_iter().map(|s| s.angles).collect(), None))
}

/// Final configurations of a cartesian target that become straight-path starts of the local
/// stage (besides the straight path to its `thetaf`).
pub const FINAL_STARTS: usize = 4;

/// The terms of one evaluation, so a result can be explained.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Terms {
    pub fitness: f64,
    /// ‖δq_b‖ of eq 4.
    pub attitude_error: f64,
    /// Base rotation angle (rad) between start and end.
    pub attitude_change: f64,
    /// Base CoM travel (m) between start and end.
    pub position_change: f64,
    /// L_θ̇ (rad/s) and L_θ̈ (rad/s²).
    pub velocity_penalty: f64,
    pub acceleration_penalty: f64,
    /// End-effector position (m) and attitude (rad) error at t_f against the target: the given
    /// pose (cartesian), or the pose the final angles reach with the base held at its start
    /// (paper, joint) — the end-effector error the base motion causes.
    pub ee_position_error: f64,
    pub ee_attitude_error: f64,
    /// ‖δq_e‖ (the quantity the cartesian fitness weighs).
    pub ee_quat_error: f64,
    /// Largest base rotation angle (rad) over the rollout's step ends, and its time (s).
    pub peak_rotation: f64,
    pub peak_time: f64,
    /// ∫₀¹ φ² dτ (rad²) by the trapezoid rule over the step ends.
    pub rotation_integral: f64,
    /// With a clearance held, the least distance (m) between checked bodies over the step
    /// ends, exact up to [`clearance::REPORT_BAND`] beyond the margin (a lower bound above);
    /// +inf without.
    pub node_clearance: f64,
}

/// A planning problem: robot, scenario, weights and search box.
#[derive(Clone, Debug)]
pub struct Problem {
    pub robot: Arc<Robot>,
    pub kind: Kind,
    pub theta0: Vec<f64>,
    pub tf: f64,
    pub task: Task,
    pub weights: Weights,
    pub steps: usize,
    pub integrator: Integrator,
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
    /// The local stage's box: the search box when bounds were given (a hard bound), else the
    /// search box with its shape coefficients' half-widths [`LOCAL_BOX_SCALE`] times wider.
    pub local_lower: Vec<f64>,
    pub local_upper: Vec<f64>,
    /// What is minimised about the base, and the rotation limits held.
    pub disturbance: Disturbance,
    /// The clearance held between the robot's bodies, if any.
    pub clearance: Option<ClearanceLimit>,
    /// The joint-torque limits held, if the robot states any (never for `paper`).
    pub torque: Option<TorqueLimit>,
    /// What the shape coefficients multiply: the monomials b_k, or the B-splines of the spline
    /// family (then K = M − 1).
    pub shape: Shape,
}

/// Most integration steps a problem accepts (a rollout holds O(steps) memory only when
/// recorded, but an evaluation's time grows with it).
pub const MAX_STEPS: usize = 1_000_000;

/// Shape terms per joint of the `joint` and `cartesian` problems when none are given, for
/// the `final` objective and for the path objectives (`peak`, `integral`: chosen by
/// measurement on the default task, see docs/guide/objectives.md).
pub const DEFAULT_SHAPE_TERMS: usize = 2;
pub const PATH_SHAPE_TERMS: usize = 4;

/// The shape terms per joint when none are given, by objective.
pub fn default_shape_terms(objective: BaseObjective) -> usize {
    match objective {
        BaseObjective::Final => DEFAULT_SHAPE_TERMS,
        _ => PATH_SHAPE_TERMS,
    }
}

fn check_shape_terms(k: usize) -> Result<()> {
    if k > MAX_SHAPE_TERMS {
        return Err(Error::invalid(
            "shape_terms",
            format!("must be at most {MAX_SHAPE_TERMS}, got {k}"),
        ));
    }
    Ok(())
}

/// Largest |b_1'(τ)| = max |192 τ²(1−τ)²(1−2τ)| ≈ 3.4346, attained at τ = ½ ± √5/10
/// (with x = 1 − 2τ, b_1' = 12 (1 − x²)² x, extremal at x² = 1/5).
#[cfg(test)]
fn max_bump_rate() -> f64 {
    let tau = 0.5 - 5f64.sqrt() / 10.0;
    192.0 * tau * tau * (1.0 - tau) * (1.0 - tau) * (1.0 - 2.0 * tau)
}

/// For the `final` objective, the local stage's box for the shape coefficients of a default
/// search box is this many times the swarm's: the swarm's box is where good paths are dense,
/// the local solver's constraints are the rate limits and the task (joint limits hold by
/// construction). For the path objectives the local box gives every term the half-width of
/// the first (b_1's), as the swarm's box did before it had per-term widths: measured on the
/// default task, the path solves from the straight path end at a peak of 15.17° in it and at
/// 18.47° in the wider box (on 8 other targets the two were about even; see docs/guide/planning.md).
/// The spline family's path objectives scale the swarm's box too (each coefficient up to where
/// its own sweep of u reaches π/2): a box sized by one B-spline's rate shrinks like 1/M, and
/// the joint family's K = 4 plan of the default task (15.20°), fitted by 16 segments
/// ([`Problem::lift_monomials`]), lies up to 1.37 times outside the swarm's box.
pub const LOCAL_BOX_SCALE: f64 = 4.0;

impl Problem {
    /// Builds and validates a problem. `bounds` None gives the default search box:
    /// for β (paper, cartesian), ±6Δ_i/t_f⁵ with Δ_i the sweep of u_i whose peak joint rate
    /// is twice the velocity limit (|θ̇| <= α_i1 · 1.875 Δ_i / t_f) or twice the acceleration
    /// limit (|θ̈| ≈ α_i1 · 5.774 Δ_i / t_f²), capped at π; for the coefficient c_ik of shape
    /// term k (joint), the one whose own term's peak rate is twice the velocity limit,
    /// |c| max|b_k'| α_i1 / t_f = 2 θ̇max_i, capped where the term's own sweep of u_i reaches
    /// π/2 (|c| max|b_k| = π/2). The swarm so covers every feasible motion and some
    /// infeasible ones the penalties push back; the local stage searches the wider box of
    /// [`LOCAL_BOX_SCALE`].
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        robot: Arc<Robot>,
        kind: Kind,
        theta0: Vec<f64>,
        thetaf: Option<Vec<f64>>,
        target: Option<Frame>,
        k: usize,
        family: CartesianFamily,
        tf: f64,
        weights: Weights,
        steps: Option<usize>,
        bounds: Option<(Vec<f64>, Vec<f64>)>,
        disturbance: Disturbance,
    ) -> Result<Problem> {
        Problem::new_shaped(
            robot,
            kind,
            theta0,
            thetaf,
            target,
            k,
            family,
            Shape::Monomial,
            tf,
            weights,
            steps,
            bounds,
            disturbance,
        )
    }

    /// [`Problem::new`] with the shape terms named: [`Shape::Spline`] for the spline family
    /// (the joint and cartesian problems with the joint family; `k` must be M − 1).
    #[allow(clippy::too_many_arguments)]
    pub fn new_shaped(
        robot: Arc<Robot>,
        kind: Kind,
        theta0: Vec<f64>,
        thetaf: Option<Vec<f64>>,
        target: Option<Frame>,
        k: usize,
        family: CartesianFamily,
        shape: Shape,
        tf: f64,
        weights: Weights,
        steps: Option<usize>,
        bounds: Option<(Vec<f64>, Vec<f64>)>,
        disturbance: Disturbance,
    ) -> Result<Problem> {
        let n = robot.dof();
        if let Shape::Spline { segments } = shape {
            spline::check_segments(segments)?;
            if kind == Kind::Paper || family == CartesianFamily::Paper {
                return Err(Error::invalid(
                    "family",
                    "the spline family shapes the joint family (θf given or free); the paper \
                     problem and the paper family have none, leave it out",
                ));
            }
            if k != spline::terms(segments) {
                return Err(Error::invalid(
                    "shape_terms",
                    format!(
                        "the spline family has M − 1 = {} terms per joint for M = {segments} \
                         segments; leave shape_terms out, got {k}",
                        spline::terms(segments)
                    ),
                ));
            }
        }
        weights.validate()?;
        disturbance.validate()?;
        if kind == Kind::Paper && disturbance.objective != BaseObjective::Final {
            return Err(Error::invalid(
                "objective",
                "the paper problem is eq 25 as printed; its objective is \"final\"",
            ));
        }
        // Validates θ0 and t_f (names the field on error).
        Trajectory::paper(&robot, &theta0, &vec![0.0; n], tf)?;
        if kind != Kind::Cartesian && family != CartesianFamily::Joint {
            return Err(Error::invalid(
                "family",
                format!(
                    "only the cartesian problem has a choice of family; the {} problem's is fixed, leave it out",
                    kind.name()
                ),
            ));
        }
        let task = match kind {
            Kind::Paper => {
                if k != 0 {
                    return Err(Error::invalid(
                        "shape_terms",
                        format!("the paper problem has none (its β fix the path); leave it out, got {k}"),
                    ));
                }
                Task::Paper
            }
            Kind::Joint => {
                let thetaf = thetaf
                    .ok_or_else(|| Error::invalid("thetaf", "the joint problem needs thetaf"))?;
                if k == 0 {
                    return Err(Error::invalid("shape_terms", "must be at least 1"));
                }
                check_shape_terms(k)?;
                Trajectory::joint(&robot, &theta0, &thetaf, &vec![0.0; n * k], k, tf)?;
                Task::Joint { thetaf, k }
            }
            Kind::Cartesian => {
                let target = target.ok_or_else(|| {
                    Error::invalid("target", "the cartesian problem needs a target pose")
                })?;
                check_shape_terms(k)?;
                if let Some(thf) = &thetaf {
                    // Validates the final angles (length, finite, within the limits).
                    Trajectory::joint(&robot, &theta0, thf, &[], 0, tf)?;
                }
                let (thetaf, finals, reach) = match family {
                    CartesianFamily::Joint => resolve_target(&robot, &theta0, &target, thetaf)?,
                    CartesianFamily::Paper => (thetaf, Vec::new(), None),
                };
                Task::Cartesian {
                    target,
                    k,
                    family,
                    thetaf,
                    finals,
                    reach,
                }
            }
        };
        Problem::from_task_shaped(
            robot,
            kind,
            theta0,
            task,
            tf,
            weights,
            steps,
            bounds,
            disturbance,
            shape,
        )
    }

    /// Builds a problem from its task, resolved before ([`Problem::new`] resolves a cartesian
    /// target with [`resolve_target`]): the steps, the search box and the local box.
    #[allow(clippy::too_many_arguments)]
    pub fn from_task(
        robot: Arc<Robot>,
        kind: Kind,
        theta0: Vec<f64>,
        task: Task,
        tf: f64,
        weights: Weights,
        steps: Option<usize>,
        bounds: Option<(Vec<f64>, Vec<f64>)>,
        disturbance: Disturbance,
    ) -> Result<Problem> {
        Problem::from_task_shaped(
            robot,
            kind,
            theta0,
            task,
            tf,
            weights,
            steps,
            bounds,
            disturbance,
            Shape::Monomial,
        )
    }

    /// [`Problem::from_task`] with the shape terms named (the search box of a spline's
    /// coefficient is sized from its own B-spline's extrema, as a monomial's from b_k's).
    #[allow(clippy::too_many_arguments)]
    pub fn from_task_shaped(
        robot: Arc<Robot>,
        kind: Kind,
        theta0: Vec<f64>,
        task: Task,
        tf: f64,
        weights: Weights,
        steps: Option<usize>,
        bounds: Option<(Vec<f64>, Vec<f64>)>,
        disturbance: Disturbance,
        shape: Shape,
    ) -> Result<Problem> {
        let n = robot.dof();
        let steps = steps.unwrap_or(DEFAULT_STEPS);
        if !(1..=MAX_STEPS).contains(&steps) {
            return Err(Error::invalid(
                "steps",
                format!("must be between 1 and {MAX_STEPS}, got {steps}"),
            ));
        }
        let alpha1: Vec<f64> = robot
            .lower_limits()
            .iter()
            .zip(robot.upper_limits())
            .map(|(lo, hi)| (hi - lo) / 2.0)
            .collect();
        let (vmax, amax) = (robot.max_velocity(), robot.max_acceleration());
        let dim = match &task {
            Task::Joint { k, .. } => n * k,
            Task::Cartesian { k, .. } => n + n * k,
            Task::Paper => n,
        };
        // Half-width of the box for shape coefficient j (joint j / K, term j % K).
        let extrema = crate::trajectory::shape_extrema();
        let spline_extrema = shape.segments().map(spline::extrema);
        let bump = |j: usize, k: usize| {
            let [amplitude, rate] = match &spline_extrema {
                Some(e) => e[j % k],
                None => extrema[j % k],
            };
            let i = j / k;
            (2.0 * vmax[i] * tf / (alpha1[i] * rate)).min(std::f64::consts::FRAC_PI_2 / amplitude)
        };
        // Half-width of the box for β_i.
        let sweep = |i: usize| {
            let by_v = 2.0 * vmax[i] * tf / (alpha1[i] * 1.875);
            let by_a = 2.0 * amax[i] * tf * tf / (alpha1[i] * 5.774);
            6.0 * by_v.min(by_a).min(std::f64::consts::PI) / tf.powi(5)
        };
        let given = bounds.is_some();
        let (lower, upper) = match bounds {
            Some((lo, hi)) => {
                if lo.len() != dim || hi.len() != dim {
                    return Err(Error::invalid(
                        "bounds",
                        format!(
                            "needs {dim} (lo, hi) pairs, got {} and {}",
                            lo.len(),
                            hi.len()
                        ),
                    ));
                }
                for i in 0..dim {
                    if !(lo[i].is_finite() && hi[i].is_finite() && lo[i] < hi[i]) {
                        return Err(Error::invalid(
                            format!("bounds[{i}]"),
                            format!("needs finite lo < hi, got ({}, {})", lo[i], hi[i]),
                        ));
                    }
                }
                (lo, hi)
            }
            None => {
                let half: Vec<f64> = match &task {
                    Task::Joint { k, .. } => (0..n * k).map(|j| bump(j, *k)).collect(),
                    Task::Cartesian {
                        k,
                        family: CartesianFamily::Paper,
                        ..
                    } => (0..n)
                        .map(sweep)
                        .chain((0..n * k).map(|j| bump(j, *k)))
                        .collect(),
                    // θf: half-widths around the middle of the limits, see below.
                    Task::Cartesian { k, .. } => (0..n)
                        .map(|i| alpha1[i] * (1.0 - FINAL_ANGLE_MARGIN))
                        .chain((0..n * k).map(|j| bump(j, *k)))
                        .collect(),
                    Task::Paper => (0..n).map(sweep).collect(),
                };
                if let Some(i) = half.iter().position(|h| !(h.is_finite() && *h > 0.0)) {
                    return Err(Error::invalid(
                        "bounds",
                        format!(
                            "the default search box is degenerate for coordinate {i} \
                             (half-width {}; t_f = {tf}); give bounds explicitly",
                            half[i]
                        ),
                    ));
                }
                // Boxes are centred on 0, except free final angles: on the limits' middle.
                let centre: Vec<f64> = match &task {
                    Task::Cartesian {
                        family: CartesianFamily::Joint,
                        ..
                    } => {
                        let (lo, hi) = (robot.lower_limits(), robot.upper_limits());
                        (0..dim)
                            .map(|j| if j < n { (lo[j] + hi[j]) / 2.0 } else { 0.0 })
                            .collect()
                    }
                    _ => vec![0.0; dim],
                };
                (
                    half.iter().zip(&centre).map(|(h, c)| c - h).collect(),
                    half.iter().zip(&centre).map(|(h, c)| c + h).collect(),
                )
            }
        };
        // The local box: the shape coefficients' (the last n·K) half-widths scaled.
        let (local_lower, local_upper) = if given {
            (lower.clone(), upper.clone())
        } else {
            let shaped = dim
                - match &task {
                    Task::Joint { k, .. } | Task::Cartesian { k, .. } => n * k,
                    Task::Paper => 0,
                };
            let k = dim.saturating_sub(shaped) / n.max(1);
            // Path objectives: every term's half-width from b_1, as a single box for all terms
            // (see LOCAL_BOX_SCALE); `final`: the term's own, scaled.
            let path = disturbance.objective != BaseObjective::Final;
            let widen = |v: &[f64], j: usize| {
                if j < shaped {
                    v[j]
                } else if let (true, Some(e)) = (path, &spline_extrema) {
                    // B-splines overlap: neighbours of one sign shift u with little slope, so
                    // a box sized by one spline's own rate (∝ 1/M) is too narrow for shapes
                    // the monomials reach (see LOCAL_BOX_SCALE).
                    let amplitude = e[(j - shaped) % k.max(1)][0];
                    v[j].signum()
                        * (v[j].abs() * LOCAL_BOX_SCALE)
                            .min(std::f64::consts::FRAC_PI_2 / amplitude)
                } else if path {
                    // The half-width of this joint's first term.
                    let first = (j - shaped) / k.max(1) * k;
                    v[j].signum() * bump(first, k.max(1))
                } else {
                    v[j] * LOCAL_BOX_SCALE
                }
            };
            (
                (0..dim).map(|j| widen(&lower, j)).collect(),
                (0..dim).map(|j| widen(&upper, j)).collect(),
            )
        };
        let torque = TorqueLimit::new(&robot, kind, steps);
        Ok(Problem {
            robot,
            kind,
            theta0,
            tf,
            task,
            weights,
            steps,
            integrator: Integrator::Magnus6,
            lower,
            upper,
            local_lower,
            local_upper,
            disturbance,
            clearance: None,
            torque,
            shape,
        })
    }

    /// The same problem holding `margin` (m) between every checked pair of the robot's
    /// bodies over the motion; 0 holds none, as does a robot without geometry.
    pub fn with_clearance(mut self, margin: f64) -> Result<Problem> {
        self.clearance = ClearanceLimit::new(&self.robot, margin, self.steps)?;
        Ok(self)
    }

    /// The number of decision variables.
    pub fn dim(&self) -> usize {
        self.lower.len()
    }

    /// Shape terms per joint (0 for the paper problem).
    pub fn shape_terms(&self) -> usize {
        match &self.task {
            Task::Joint { k, .. } | Task::Cartesian { k, .. } => *k,
            Task::Paper => 0,
        }
    }

    /// The decision vector of this problem's family that runs the path of `x`, a plan of the
    /// same family at duration `from_tf`, over this problem's t_f: the same geometric path
    /// θ(τ), so the same base motion, with rates scaled by from_tf/t_f (accelerations by its
    /// square). The joint family's parameters live in τ and carry over as they are; the
    /// paper's β_i sweeps u by β_i·t_f⁵/6 and is scaled by (from_tf/t_f)⁵.
    pub fn carry(&self, x: &[f64], from_tf: f64) -> Result<Vec<f64>> {
        if x.len() != self.dim() {
            return Err(Error::invalid(
                "x",
                format!("needs {} values, got {}", self.dim(), x.len()),
            ));
        }
        if !(from_tf.is_finite() && from_tf > 0.0) {
            return Err(Error::invalid(
                "from_tf",
                format!("must be a positive duration in s, got {from_tf}"),
            ));
        }
        let sweeps = match &self.task {
            Task::Paper
            | Task::Cartesian {
                family: CartesianFamily::Paper,
                ..
            } => self.robot.dof(),
            _ => 0,
        };
        let scale = (from_tf / self.tf).powi(5);
        Ok(x.iter()
            .enumerate()
            .map(|(j, v)| if j < sweeps { v * scale } else { *v })
            .collect())
    }

    /// A decision vector of this problem's family with `k` shape terms per joint, in this
    /// problem's layout: the family is nested (b_k gains the factor (2τ − 1)), so the K − k
    /// coefficients added per joint are zero and the trajectory is the same.
    pub fn lift(&self, x: &[f64], k: usize) -> Result<Vec<f64>> {
        let n = self.robot.dof();
        let big = self.shape_terms();
        if k > big || (self.kind == Kind::Paper && k > 0) {
            return Err(Error::invalid(
                "k",
                format!("must be at most the problem's shape terms ({big}), got {k}"),
            ));
        }
        let head = self.dim() - n * big;
        Self::check_shaped_len(x, head, n, k)?;
        let mut out = x[..head].to_vec();
        if let Shape::Spline { segments } = self.shape {
            // k terms are k + 1 segments, whose knots must be among this problem's.
            let coarse = k + 1;
            if !segments.is_multiple_of(coarse) || coarse < spline::MIN_SEGMENTS {
                return Err(Error::invalid(
                    "k",
                    format!(
                        "{k} spline terms are {coarse} segments, whose knots are not among \
                         those of this problem's {segments}"
                    ),
                ));
            }
            for i in 0..n {
                let row = &x[head + i * k..head + (i + 1) * k];
                out.extend(spline::refine(row, coarse, segments)?);
            }
            return Ok(out);
        }
        for i in 0..n {
            out.extend_from_slice(&x[head + i * k..head + (i + 1) * k]);
            out.extend(std::iter::repeat_n(0.0, big - k));
        }
        Ok(out)
    }

    /// Checks that `x` holds `head` values and `k` shape terms for each of `n` joints.
    fn check_shaped_len(x: &[f64], head: usize, n: usize, k: usize) -> Result<()> {
        if x.len() != head + n * k {
            return Err(Error::invalid(
                "x",
                format!(
                    "needs {} values for {k} shape terms, got {}",
                    head + n * k,
                    x.len()
                ),
            ));
        }
        Ok(())
    }

    /// A decision vector of this spline problem from one of the `joint` family's with `k`
    /// monomial shape terms per joint (same task, same head: final angles where free): each
    /// joint's shaping fitted by this problem's splines ([`spline::from_monomials`]), so the
    /// trajectory is the same up to the fit error. Refused for the monomials.
    pub fn lift_monomials(&self, x: &[f64], k: usize) -> Result<Vec<f64>> {
        let Shape::Spline { segments } = self.shape else {
            return Err(Error::invalid(
                "family",
                "only a spline problem takes a monomial plan",
            ));
        };
        let n = self.robot.dof();
        let head = self.dim() - n * self.shape_terms();
        Self::check_shaped_len(x, head, n, k)?;
        let fit = spline::from_monomials(k, segments)?;
        let mut out = x[..head].to_vec();
        for i in 0..n {
            let c = nalgebra::DVector::from_column_slice(&x[head + i * k..head + (i + 1) * k]);
            out.extend((&fit * c).iter());
        }
        Ok(out)
    }

    /// The same spline problem on `segments` segments, its boxes those of the default
    /// (sized per B-spline), its clearance and integrator kept. Refused for the monomials.
    pub fn with_segments(&self, segments: usize) -> Result<Problem> {
        if self.shape == Shape::Monomial {
            return Err(Error::invalid(
                "segments",
                "only the spline family has segments",
            ));
        }
        spline::check_segments(segments)?;
        let mut task = self.task.clone();
        match &mut task {
            Task::Joint { k, .. } | Task::Cartesian { k, .. } => *k = spline::terms(segments),
            Task::Paper => {}
        }
        let mut p = Problem::from_task_shaped(
            self.robot.clone(),
            self.kind,
            self.theta0.clone(),
            task,
            self.tf,
            self.weights,
            Some(self.steps),
            None,
            self.disturbance,
            Shape::Spline { segments },
        )?;
        p.integrator = self.integrator;
        p.clearance = self.clearance.clone();
        Ok(p)
    }

    /// The same problem with `k` shape terms per joint (at most its own): each joint's box
    /// keeps its first k coefficients' bounds (the default box's widths depend on the term,
    /// not on K).
    ///
    /// A spline problem becomes the one of k + 1 segments ([`Self::with_segments`]; itself
    /// when that is out of range).
    pub fn with_shape_terms(&self, k: usize) -> Problem {
        if self.shape != Shape::Monomial {
            return self.with_segments(k + 1).unwrap_or_else(|_| self.clone());
        }
        let n = self.robot.dof();
        let big = self.shape_terms();
        let k = k.min(big);
        let head = self.dim() - n * big;
        let keep = |v: &[f64]| -> Vec<f64> {
            let mut out = v[..head].to_vec();
            for i in 0..n {
                out.extend_from_slice(&v[head + i * big..head + i * big + k]);
            }
            out
        };
        let mut p = self.clone();
        p.lower = keep(&self.lower);
        p.upper = keep(&self.upper);
        p.local_lower = keep(&self.local_lower);
        p.local_upper = keep(&self.local_upper);
        match &mut p.task {
            Task::Joint { k: kk, .. } | Task::Cartesian { k: kk, .. } => *kk = k,
            Task::Paper => {}
        }
        p
    }

    /// The trajectory of decision vector `x`.
    pub fn trajectory(&self, x: &[f64]) -> Result<Trajectory> {
        if x.len() != self.dim() {
            return Err(Error::invalid(
                "x",
                format!("needs {} values, got {}", self.dim(), x.len()),
            ));
        }
        let n = self.robot.dof();
        match &self.task {
            Task::Paper => Trajectory::paper(&self.robot, &self.theta0, x, self.tf),
            Task::Cartesian {
                k,
                family: CartesianFamily::Paper,
                ..
            } => Trajectory::paper_shaped(&self.robot, &self.theta0, &x[..n], &x[n..], *k, self.tf),
            Task::Cartesian { k, .. } => match self.shape {
                Shape::Spline { segments } => Trajectory::spline(
                    &self.robot,
                    &self.theta0,
                    &x[..n],
                    &x[n..],
                    segments,
                    self.tf,
                ),
                Shape::Monomial => {
                    Trajectory::joint(&self.robot, &self.theta0, &x[..n], &x[n..], *k, self.tf)
                }
            },
            Task::Joint { thetaf, k } => match self.shape {
                Shape::Spline { segments } => {
                    Trajectory::spline(&self.robot, &self.theta0, thetaf, x, segments, self.tf)
                }
                Shape::Monomial => {
                    Trajectory::joint(&self.robot, &self.theta0, thetaf, x, *k, self.tf)
                }
            },
        }
    }

    /// The end-effector pose a trajectory is judged against at t_f (see [`Terms`]).
    fn reference_pose(&self, final_angles: &[f64]) -> Frame {
        match &self.task {
            Task::Cartesian { target, .. } => *target,
            _ => end_effector(&self.robot, final_angles),
        }
    }

    /// Every term of the fitness at `x`; a non-finite x gives an infinite fitness. The
    /// fitness is w_q ‖δq_b‖ + w_p ‖δp_b‖ and every block's penalty ([`crate::constraints::Block::penalty`]).
    pub fn terms(&self, x: &[f64]) -> Result<Terms> {
        let traj = self.trajectory(x)?;
        let out = rollout::summary(&self.robot, &traj, self.steps, self.integrator)?;
        let w = &self.weights;
        let (velocity_penalty, acceleration_penalty) = rates::penalties(&self.robot, &out);
        let identity = Quaternion::identity();
        let attitude_error = out.state.attitude_error();
        let position_change = out.state.position_change();
        // End-effector at t_f with the base where the rollout left it.
        let qf = traj.final_angles();
        let base = Frame {
            r: quat::rotation(&out.state.quat),
            p: out.state.pos,
        };
        let ee = Kinematics::compute(&self.robot, &qf, &base).end_effector;
        let target = self.reference_pose(&qf);
        let q_target = quat::from_rotation(&target.r, &identity);
        let q_ee = quat::from_rotation(&ee.r, &q_target);
        let path = &out.path;
        let node_clearance = match &self.clearance {
            Some(c) => clearance::node_least(
                &self.robot,
                &traj,
                self.steps,
                c.margin + clearance::REPORT_BAND,
            ),
            None => f64::INFINITY,
        };
        let mut terms = Terms {
            fitness: 0.0,
            attitude_error,
            attitude_change: quat::rotation_angle(&identity, &out.state.quat),
            position_change,
            velocity_penalty,
            acceleration_penalty,
            ee_position_error: (ee.p - target.p).norm(),
            ee_attitude_error: quat::rotation_angle(&q_target, &q_ee),
            ee_quat_error: quat::attitude_error_norm(&q_target, &q_ee),
            peak_rotation: path.peak,
            peak_time: self.tf * path.peak_node as f64 / self.steps as f64,
            rotation_integral: path.integral,
            node_clearance,
        };
        let mut fitness = w.attitude * attitude_error + w.position * position_change;
        let at = SwarmPoint {
            problem: self,
            traj: &traj,
            summary: &out,
            terms: &terms,
        };
        for block in self.blocks() {
            block.penalty(&at, &mut fitness);
        }
        terms.fitness = fitness;
        Ok(terms)
    }
}

impl Objective for Problem {
    fn dim(&self) -> usize {
        Problem::dim(self)
    }

    fn evaluate(&self, x: &[f64]) -> f64 {
        match self.terms(x) {
            Ok(t) => t.fitness,
            Err(_) => f64::INFINITY,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn problem(kind: Kind, k: usize) -> Problem {
        let th0 = vec![0.0, 0.5, 0.0, 1.0, 0.0, 0.5, 0.0];
        let thf = vec![0.8, 0.9, -0.5, 1.4, 0.6, 0.9, 0.4];
        let robot = Arc::new(Robot::default_robot());
        let target = end_effector(&robot, &thf);
        Problem::new(
            robot,
            kind,
            th0,
            Some(thf),
            Some(target),
            k,
            CartesianFamily::Joint,
            10.0,
            Weights::defaults(kind, BaseObjective::Final),
            None,
            None,
            Disturbance::default(),
        )
        .unwrap()
    }

    #[test]
    fn max_bump_rate_is_the_maximum_of_the_bump_derivative() {
        let sampled = (0..=100_000)
            .map(|i| {
                let t = i as f64 / 100_000.0;
                (192.0 * t * t * (1.0 - t) * (1.0 - t) * (1.0 - 2.0 * t)).abs()
            })
            .fold(0.0, f64::max);
        assert!(
            (max_bump_rate() - sampled).abs() < 1e-8,
            "{}",
            max_bump_rate()
        );
    }

    #[test]
    fn shape_extrema_of_the_first_terms_match_their_closed_forms() {
        let e = crate::trajectory::shape_extrema();
        // b_1: peak 1 at τ = ½, rate max_bump_rate(); b_2 = (1 − x²)³ x with x = 2τ − 1:
        // peak at x² = 1/7, (6/7)³/√7.
        assert!((e[0][0] - 1.0).abs() < 1e-12, "{:?}", e[0]);
        assert!((e[0][1] - max_bump_rate()).abs() < 1e-9, "{:?}", e[0]);
        let b2 = (6.0f64 / 7.0).powi(3) / 7f64.sqrt();
        assert!((e[1][0] - b2).abs() < 1e-10, "{} vs {b2}", e[1][0]);
        for k in 1..MAX_SHAPE_TERMS {
            assert!(e[k][0] < e[k - 1][0] && e[k][1] > 0.0, "term {}", k + 1);
        }
    }

    /// The smallest c > 0 whose single-term path (joint 0, term k, θ0 = θf at the middle of
    /// the limits) reaches joint 0's velocity limit, by bisection on the exact peak.
    fn rate_limited_coefficient(p: &Problem, k: usize) -> f64 {
        let kk = p.shape_terms();
        let peak = |c: f64| {
            let mut x = vec![0.0; p.dim()];
            x[k - 1] = c;
            let (v, _) = p.trajectory(&x).unwrap().rate_peaks();
            v[0].value
        };
        let vmax = p.robot.max_velocity()[0];
        let (mut lo, mut hi) = (0.0, 1e-3);
        while peak(hi) < vmax {
            lo = hi;
            hi *= 1.5;
        }
        assert!(kk >= k);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if peak(mid) < vmax {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lo
    }

    #[test]
    fn per_term_boxes_contain_the_rate_feasible_coefficients() {
        let robot = Arc::new(Robot::default_robot());
        let mid: Vec<f64> = robot
            .lower_limits()
            .iter()
            .zip(robot.upper_limits())
            .map(|(l, h)| (l + h) / 2.0)
            .collect();
        let k = 4;
        let p = Problem::new(
            robot.clone(),
            Kind::Joint,
            mid.clone(),
            Some(mid),
            None,
            k,
            CartesianFamily::Joint,
            30.0,
            Weights::defaults(Kind::Joint, BaseObjective::Final),
            None,
            None,
            Disturbance::default(),
        )
        .unwrap();
        let alpha1 = (robot.upper_limits()[0] - robot.lower_limits()[0]) / 2.0;
        let first_term_box = (2.0 * robot.max_velocity()[0] * 30.0 / (alpha1 * max_bump_rate()))
            .min(std::f64::consts::FRAC_PI_2);
        for term in 1..=k {
            let c = rate_limited_coefficient(&p, term);
            let hi = p.upper[term - 1];
            assert!(
                c < hi && -c > p.lower[term - 1],
                "term {term}: {c} outside ±{hi}"
            );
            // The local box is wider still.
            assert!(p.local_upper[term - 1] >= LOCAL_BOX_SCALE * hi * (1.0 - 1e-12));
            if term == 4 {
                // A box sized from b_1 alone would cut this term's feasible range.
                assert!(c > first_term_box, "{c} vs {first_term_box}");
            }
        }
    }

    #[test]
    fn paper_fitness_vanishes_without_motion_and_grows_with_it() {
        let p = problem(Kind::Paper, 0);
        assert_eq!(p.terms(&[0.0; 7]).unwrap().fitness, 0.0);
        let f = p.terms(&[1e-5; 7]).unwrap();
        assert!(f.fitness > 0.0 && f.attitude_error > 0.0 && f.position_change > 0.0);
    }

    #[test]
    fn joint_dimension_and_box_follow_the_shape_terms() {
        let p = problem(Kind::Joint, 3);
        assert_eq!(p.dim(), 21);
        assert!(p
            .lower
            .iter()
            .zip(&p.upper)
            .all(|(l, h)| *l == -*h && *h > 0.0));
        let c = problem(Kind::Cartesian, 2);
        assert_eq!(c.dim(), 7 + 14);
    }
}
