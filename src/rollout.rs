//! Integration of the base attitude (eq 12) and position (eq 13) along a joint trajectory.
//!
//! In the base frame the momentum map depends on θ alone, so once θ(t) is fixed the base
//! angular velocity ω0(t) (base frame) is a known function of time and the attitude obeys the
//! linear ODE dQ/dt = ½ Q ⊗ (0, ω0) — eq 3 / eq 12 written with the body-frame rate. Two
//! integrators:
//! - `Magnus6` (default): sixth-order Magnus method on three Gauss nodes, exactly unit-norm;
//!   the base position follows in closed form from the fixed system CoM,
//!   r0 = r_G − R(Q) Σ m_k ρ_k(θ) / M.
//! - `Rk4`: classical Runge–Kutta on (Q, r0), integrating eq 12 and eq 13 as the paper does.
use nalgebra::{Quaternion, Vector3};

use crate::disturbance::PathMeasures;
use crate::error::{Error, Result};
use crate::kinematics::{com_offset, Kinematics};
use crate::momentum::{base_velocity, BaseTwist};
use crate::motion::Motion;
use crate::quat;
use crate::robot::{Frame, Robot};

/// Steps of the default integrator: the smallest count that keeps the final base attitude of
/// the default scenarios within 1e-10 rad of a converged reference (see docs/physics.md).
pub const DEFAULT_STEPS: usize = 32;

/// The integrator of a rollout (`swarm::Method` is the optimizer).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Integrator {
    Magnus6,
    Rk4,
}

impl Integrator {
    pub fn parse(name: &str) -> Result<Integrator> {
        match name {
            "magnus6" => Ok(Integrator::Magnus6),
            "rk4" => Ok(Integrator::Rk4),
            other => Err(Error::invalid(
                "method",
                format!("unknown integrator {other:?}; use \"magnus6\" or \"rk4\""),
            )),
        }
    }
}

/// The base state at the end of a rollout.
#[derive(Clone, Copy, Debug)]
pub struct FinalState {
    pub quat: Quaternion<f64>,
    pub pos: Vector3<f64>,
}

impl FinalState {
    /// ‖δq_b‖ (eq 4) between the start attitude (identity) and this one.
    pub fn attitude_error(&self) -> f64 {
        quat::attitude_error_norm(&Quaternion::identity(), &self.quat)
    }

    /// ‖δp_b‖: distance the base CoM moved from its start at the origin.
    pub fn position_change(&self) -> f64 {
        self.pos.norm()
    }
}

/// The running maximum of |x(t)| over samples taken in time order, refined at every interior
/// local maximum by the vertex of the parabola through it and its two neighbours (so a peak
/// between samples is found to third order in the spacing, not missed).
#[derive(Clone, Copy, Debug, Default)]
struct Peak {
    t: [f64; 2],
    v: [f64; 2],
    count: usize,
    peak: f64,
}

impl Peak {
    #[inline(always)]
    fn push(&mut self, t: f64, a: f64) {
        self.peak = self.peak.max(a);
        if self.count >= 2 {
            let ([t0, t1], [p0, p1]) = (self.t, self.v);
            if p1 >= p0 && p1 >= a && t > t1 && t1 > t0 {
                // Newton form q(t) = p0 + f01 (t − t0) + c (t − t0)(t − t1).
                let f01 = (p1 - p0) / (t1 - t0);
                let f12 = (a - p1) / (t - t1);
                let c = (f12 - f01) / (t - t0);
                if c < 0.0 {
                    let ts = 0.5 * (t0 + t1) - f01 / (2.0 * c);
                    if ts > t0 && ts < t {
                        self.peak = self
                            .peak
                            .max(p0 + f01 * (ts - t0) + c * (ts - t0) * (ts - t1));
                    }
                }
            }
        }
        self.t = [self.t[1], t];
        self.v = [self.v[1], a];
        self.count += 1;
    }
}

/// Scratch space for one rollout: θ, θ̇, θ̈ buffers, allocated once, and the peaks of |θ̇_i|,
/// |θ̈_i| over the times the momentum map was evaluated.
struct Scratch {
    q: Vec<f64>,
    dq: Vec<f64>,
    ddq: Vec<f64>,
    peak_velocity: Vec<Peak>,
    peak_acceleration: Vec<Peak>,
    /// Whether to track the rate peaks (only the fitness penalties need them).
    track: bool,
}

impl Scratch {
    fn new(n: usize, track: bool) -> Self {
        Scratch {
            track,
            q: vec![0.0; n],
            dq: vec![0.0; n],
            ddq: vec![0.0; n],
            peak_velocity: vec![Peak::default(); n],
            peak_acceleration: vec![Peak::default(); n],
        }
    }

    /// The base twist (base frame) at time t; times must come in increasing order.
    #[inline]
    fn twist<M: Motion + ?Sized>(&mut self, robot: &Robot, traj: &M, t: f64) -> BaseTwist {
        traj.evaluate(t, &mut self.q, &mut self.dq, &mut self.ddq);
        if self.track {
            for i in 0..self.q.len() {
                self.peak_velocity[i].push(t, self.dq[i].abs());
                self.peak_acceleration[i].push(t, self.ddq[i].abs());
            }
        }
        base_velocity(robot, &self.q, &self.dq)
    }
}

/// What an integration returns: the final base state, and the peaks of |θ̇_i| and |θ̈_i| from
/// the times the momentum map was evaluated (the Gauss nodes for Magnus, t and t + h/2 for
/// RK4), each refined by a parabola through the largest sample and its neighbours — the limit
/// penalties of the fitness use them.
#[derive(Clone, Debug)]
pub struct Summary {
    pub state: FinalState,
    pub peak_velocity: Vec<f64>,
    pub peak_acceleration: Vec<f64>,
    /// The base rotation's peak and integral over the step ends ([`crate::disturbance`]).
    pub path: PathMeasures,
}

/// Gauss–Legendre nodes on [0, 1] for three points.
pub(crate) const SQRT15: f64 = 3.872_983_346_207_417;
pub(crate) const GAUSS3: [f64; 3] = [0.5 - SQRT15 / 10.0, 0.5, 0.5 + SQRT15 / 10.0];

/// The pure-quaternion commutator [(0,a), (0,b)] = (0, 2 a × b), on vector parts.
#[inline(always)]
fn comm(a: &Vector3<f64>, b: &Vector3<f64>) -> Vector3<f64> {
    2.0 * a.cross(b)
}

/// The sixth-order Magnus exponent (Blanes, Casas & Ros) of one step of length h for
/// dQ/dt = Q ⊗ (0, ½ω(t)) given the body rates at the three Gauss nodes: Q(t + h) =
/// Q(t) ⊗ exp(−Ω), where Ω is the Magnus exponent of the conjugate equation
/// dP/dt = (0, −½ω) ⊗ P, P = Q⁻¹. With `dw`, returns instead the directional derivative of Ω
/// along the node rates' change `dw` (the product rule through the same formula).
#[inline(always)]
pub(crate) fn magnus6_exponent(
    h: f64,
    w: &[Vector3<f64>; 3],
    dw: Option<&[Vector3<f64>; 3]>,
) -> Vector3<f64> {
    let alphas = |w: &[Vector3<f64>; 3]| {
        let (a1, a2, a3) = (w[0] * -0.5, w[1] * -0.5, w[2] * -0.5);
        (
            a2 * h,
            (a3 - a1) * (SQRT15 * h / 3.0),
            (a3 - a2 * 2.0 + a1) * (10.0 * h / 3.0),
        )
    };
    let (al1, al2, al3) = alphas(w);
    let c1 = comm(&al1, &al2);
    let c2 = comm(&al1, &(al3 * 2.0 + c1)) * (-1.0 / 60.0);
    let x = al1 * -20.0 - al3 + c1;
    let y = al2 + c2;
    match dw {
        None => al1 + al3 / 12.0 + comm(&x, &y) / 240.0,
        Some(dw) => {
            let (d1, d2, d3) = alphas(dw);
            let dc1 = comm(&d1, &al2) + comm(&al1, &d2);
            let dc2 =
                (comm(&d1, &(al3 * 2.0 + c1)) + comm(&al1, &(d3 * 2.0 + dc1))) * (-1.0 / 60.0);
            let dx = d1 * -20.0 - d3 + dc1;
            let dy = d2 + dc2;
            d1 + d3 / 12.0 + (comm(&dx, &y) + comm(&x, &dy)) / 240.0
        }
    }
}

/// One sixth-order Magnus step: exp(−Ω) of [`magnus6_exponent`].
#[inline(always)]
fn magnus6_increment(h: f64, w: &[Vector3<f64>; 3]) -> Quaternion<f64> {
    quat::exp_pure(&-magnus6_exponent(h, w, None))
}

/// Integrates along `traj` with `steps` steps (equal ones for a uniform trajectory; see
/// [`Motion::step`]; `steps` is rounded up by [`Motion::steps`]) and returns the final base
/// state. With
/// `path`, calls `observe(i, t, Q, r0)` at every grid point i = 0..=steps; without, only at
/// the first and the last. With `peaks`, tracks the rate peaks (else the summary's peaks are
/// zero). The base starts at rest at the identity attitude with its CoM at the origin.
pub fn integrate<M: Motion + ?Sized>(
    robot: &Robot,
    traj: &M,
    steps: usize,
    method: Integrator,
    path: bool,
    peaks: bool,
    mut observe: impl FnMut(usize, f64, &Quaternion<f64>, &Vector3<f64>),
) -> Result<Summary> {
    if steps == 0 {
        return Err(Error::invalid("steps", "must be at least 1"));
    }
    if traj.dof() != robot.dof() {
        return Err(Error::invalid(
            "trajectory",
            format!("has {} joints, the robot {}", traj.dof(), robot.dof()),
        ));
    }
    let steps = traj.steps(steps);
    let tf = traj.duration();
    let mut s = Scratch::new(robot.dof(), peaks);
    let mut qb = Quaternion::identity();
    let mut pos = Vector3::zeros();
    let mut measures = PathMeasures::default();
    match method {
        Integrator::Magnus6 => {
            // The system CoM stays where it starts: r_G = r0(0) + R(Q0) r_g(θ0) = r_g(θ0).
            let r_g = com_offset(robot, traj.start());
            let closed_form = |s: &mut Scratch, t: f64, qb: &Quaternion<f64>| {
                traj.evaluate(t, &mut s.q, &mut s.dq, &mut s.ddq);
                r_g - quat::rotation(qb) * com_offset(robot, &s.q)
            };
            observe(0, 0.0, &qb, &pos);
            for i in 0..steps {
                let (t, h) = traj.step(i, steps);
                let w = GAUSS3.map(|c| s.twist(robot, traj, t + c * h).w);
                qb *= magnus6_increment(h, &w);
                measures.add(i + 1, steps, &qb);
                if i + 1 == steps {
                    pos = closed_form(&mut s, tf, &qb);
                    observe(steps, tf, &qb, &pos);
                } else if path {
                    let tn = traj.step(i + 1, steps).0;
                    let p = closed_form(&mut s, tn, &qb);
                    observe(i + 1, tn, &qb, &p);
                }
            }
        }
        Integrator::Rk4 => {
            // State (Q, r0); f(t, Q) = (½ Q ⊗ (0, ω0), R(Q) v0). Stages 2 and 3 share t + h/2
            // and so one evaluation of the θ-only momentum map.
            let deriv = |qb: &Quaternion<f64>, tw: &BaseTwist| {
                (
                    qb * Quaternion::from_parts(0.0, tw.w * 0.5),
                    quat::rotation(qb) * tw.v,
                )
            };
            observe(0, 0.0, &qb, &pos);
            let mut tw0 = s.twist(robot, traj, 0.0);
            for i in 0..steps {
                let (t, h) = traj.step(i, steps);
                let tw_mid = s.twist(robot, traj, t + 0.5 * h);
                let tw1 = s.twist(robot, traj, t + h);
                let (k1q, k1p) = deriv(&qb, &tw0);
                let (k2q, k2p) = deriv(&(qb + k1q * (0.5 * h)), &tw_mid);
                let (k3q, k3p) = deriv(&(qb + k2q * (0.5 * h)), &tw_mid);
                let (k4q, k4p) = deriv(&(qb + k3q * h), &tw1);
                qb += (k1q + k2q * 2.0 + k3q * 2.0 + k4q) * (h / 6.0);
                pos += (k1p + k2p * 2.0 + k3p * 2.0 + k4p) * (h / 6.0);
                tw0 = tw1;
                measures.add(i + 1, steps, &qb);
                if path || i + 1 == steps {
                    let tn = if i + 1 == steps { tf } else { t + h };
                    observe(i + 1, tn, &qb, &pos);
                }
            }
        }
    }
    Ok(Summary {
        state: FinalState { quat: qb, pos },
        peak_velocity: s.peak_velocity.iter().map(|p| p.peak).collect(),
        peak_acceleration: s.peak_acceleration.iter().map(|p| p.peak).collect(),
        path: measures,
    })
}

/// The final base state and peak rates only: what an optimizer's fitness needs.
pub fn summary<M: Motion + ?Sized>(
    robot: &Robot,
    traj: &M,
    steps: usize,
    method: Integrator,
) -> Result<Summary> {
    integrate(robot, traj, steps, method, false, true, |_, _, _, _| {})
}

/// The final base state only.
pub fn final_state<M: Motion + ?Sized>(
    robot: &Robot,
    traj: &M,
    steps: usize,
    method: Integrator,
) -> Result<FinalState> {
    Ok(integrate(robot, traj, steps, method, false, false, |_, _, _, _| {})?.state)
}

/// An estimate of the final base attitude error (rad) of the `steps`-step rollout whose final
/// attitude is `quat`: the angle to the 2·steps rollout's, times 2^p/(2^p − 1) for a method of
/// order p (6 for Magnus, 4 for RK4), the Richardson estimate of the coarse run's error.
pub fn attitude_error_estimate<M: Motion + ?Sized>(
    robot: &Robot,
    traj: &M,
    steps: usize,
    method: Integrator,
    quat: &Quaternion<f64>,
) -> Result<f64> {
    let fine = final_state(robot, traj, 2 * traj.steps(steps), method)?;
    let order = match method {
        Integrator::Magnus6 => 6,
        Integrator::Rk4 => 4,
    };
    let gain = f64::from(1u32 << order);
    Ok(quat::rotation_angle(quat, &fine.quat) * gain / (gain - 1.0))
}

/// The step count from `steps` up, doubling, at which the estimated final attitude error is
/// within `tol` (rad), and that estimate; at most `max_steps`.
pub fn steps_for<M: Motion + ?Sized>(
    robot: &Robot,
    traj: &M,
    steps: usize,
    method: Integrator,
    tol: f64,
    max_steps: usize,
) -> Result<(usize, f64)> {
    let mut n = traj.steps(steps.max(1));
    loop {
        let q = final_state(robot, traj, n, method)?.quat;
        let err = attitude_error_estimate(robot, traj, n, method, &q)?;
        if err <= tol || 2 * n > max_steps {
            return Ok((n, err));
        }
        n *= 2;
    }
}

/// A recorded rollout on its time grid (steps + 1 points), row-major arrays.
#[derive(Clone, Debug)]
pub struct Record {
    pub n: usize,
    pub t: Vec<f64>,
    pub theta: Vec<f64>,
    pub dtheta: Vec<f64>,
    pub ddtheta: Vec<f64>,
    /// Base quaternion (scalar first), 4 per row.
    pub base_quat: Vec<f64>,
    /// Base CoM position, inertial, 3 per row.
    pub base_pos: Vec<f64>,
    /// System CoM, inertial, 3 per row (constant up to integration error).
    pub com: Vec<f64>,
    pub ee_pos: Vec<f64>,
    pub ee_quat: Vec<f64>,
    /// Joint torques of the free-floating system ([`crate::dynamics`]), n per row (N·m).
    pub torques: Vec<f64>,
    pub final_state: FinalState,
}

impl Record {
    /// ‖δq_b‖ of eq 4 between the start and final base attitudes.
    pub fn attitude_error(&self) -> f64 {
        self.final_state.attitude_error()
    }
}

/// The most values a recorded rollout may hold ((steps + 1) × (4n + 22), 400 MB), checked
/// before it is allocated.
pub const MAX_RECORD_VALUES: usize = 50_000_000;

/// Integrates and records every grid point.
pub fn record<M: Motion + ?Sized>(
    robot: &Robot,
    traj: &M,
    steps: usize,
    method: Integrator,
) -> Result<Record> {
    let n = robot.dof();
    let steps = traj.steps(steps);
    let rows = steps.saturating_add(1);
    let values = rows.saturating_mul(4 * n + 22);
    if values > MAX_RECORD_VALUES {
        return Err(Error::invalid(
            "steps",
            format!(
                "a recording of {steps} steps of {n} joints holds {values} values; at most \
                 {MAX_RECORD_VALUES} (fewer steps)"
            ),
        ));
    }
    let mut rec = Record {
        n,
        t: Vec::with_capacity(rows),
        theta: Vec::with_capacity(rows * n),
        dtheta: Vec::with_capacity(rows * n),
        ddtheta: Vec::with_capacity(rows * n),
        base_quat: Vec::with_capacity(rows * 4),
        base_pos: Vec::with_capacity(rows * 3),
        com: Vec::with_capacity(rows * 3),
        ee_pos: Vec::with_capacity(rows * 3),
        ee_quat: Vec::with_capacity(rows * 4),
        torques: Vec::with_capacity(rows * n),
        final_state: FinalState {
            quat: Quaternion::identity(),
            pos: Vector3::zeros(),
        },
    };
    let mut s = Scratch::new(n, false);
    let mut ee_prev = Quaternion::identity();
    let fin = integrate(robot, traj, steps, method, true, false, |_, t, qb, pos| {
        traj.evaluate(t, &mut s.q, &mut s.dq, &mut s.ddq);
        rec.t.push(t);
        rec.theta.extend_from_slice(&s.q);
        rec.dtheta.extend_from_slice(&s.dq);
        rec.ddtheta.extend_from_slice(&s.ddq);
        rec.torques
            .extend(crate::dynamics::joint_torques(robot, &s.q, &s.dq, &s.ddq));
        rec.base_quat.extend_from_slice(&quat::to_array(qb));
        rec.base_pos.extend_from_slice(pos.as_slice());
        let base = Frame {
            r: quat::rotation(qb),
            p: *pos,
        };
        let kin = Kinematics::compute(robot, &s.q, &base);
        rec.com.extend_from_slice(kin.system_com.as_slice());
        rec.ee_pos.extend_from_slice(kin.end_effector.p.as_slice());
        ee_prev = quat::from_rotation(&kin.end_effector.r, &ee_prev);
        rec.ee_quat.extend_from_slice(&quat::to_array(&ee_prev));
    })?;
    rec.final_state = fin.state;
    Ok(rec)
}
