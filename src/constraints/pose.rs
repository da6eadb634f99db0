//! The end-effector pose reached at t_f (`cartesian` problems).
//!
//! - NLP: the equalities p_e(t_f) − p_d = 0 (m) and δq_e = 0, the vector part of the attitude
//!   error Q_d⁻¹ ⊗ Q_e (eq 4 form), with the base where the rollout leaves it.
//! - Swarm: w_e ‖p_e(t_f) − p_d‖ + w_o ‖δq_e‖ (`weights.ee_position`, `weights.ee_attitude`).
//! - Report: the position (m) and attitude (rad) errors.
use nalgebra::Quaternion;

use super::{Block, CheckPoint, NlpPoint, Rows, SwarmPoint};
use crate::error::Result;
use crate::kinematics::Kinematics;
use crate::local::Feasibility;
use crate::problem::{Kind, Problem, Task};
use crate::quat;
use crate::robot::Frame;

pub struct Pose;

impl Block for Pose {
    fn applies(&self, problem: &Problem) -> bool {
        problem.kind == Kind::Cartesian
    }

    fn rows(&self, at: &NlpPoint, eq: &mut Rows, _: &mut Rows) -> Result<()> {
        if let (Task::Cartesian { target, .. }, Some((dq, ja))) =
            (&at.problem.task, &at.out.ee_attitude_error)
        {
            let (p, jp) = &at.out.ee_position;
            eq.push((p - target.p).iter().copied(), at.wide(jp));
            eq.push(dq.iter().copied(), at.wide(ja));
        }
        Ok(())
    }

    fn penalty(&self, at: &SwarmPoint, fitness: &mut f64) {
        let (w, t) = (&at.problem.weights, at.terms);
        *fitness += w.ee_position * t.ee_position_error + w.ee_attitude * t.ee_quat_error;
    }

    fn report(&self, at: &CheckPoint, f: &mut Feasibility) -> Result<()> {
        let Task::Cartesian { target, .. } = &at.problem.task else {
            return Ok(());
        };
        let st = &at.summary.state;
        let base = Frame {
            r: quat::rotation(&st.quat),
            p: st.pos,
        };
        let ee =
            Kinematics::compute(&at.problem.robot, &at.traj.final_angles(), &base).end_effector;
        f.ee_position = (ee.p - target.p).norm();
        let q_target = quat::from_rotation(&target.r, &Quaternion::identity());
        f.ee_attitude = quat::rotation_angle(&q_target, &quat::from_rotation(&ee.r, &q_target));
        Ok(())
    }
}
