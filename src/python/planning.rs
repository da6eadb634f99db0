//! Bindings of the planning problems.
use std::sync::Arc;

use nalgebra::Quaternion;
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArrayLike1};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::physics::{
    position_of, rotation_of, vec1, PyJointTrajectory, PyPaperTrajectory, PyRobot, PyTrajectory,
};
use super::swarm::PyObjective;
use super::to_py_err;
use crate::error::Error;
use crate::kinematics::end_effector;
use crate::problem::{Kind, Problem, Task, Terms, Weights};
use crate::quat;
use crate::robot::Frame;
use crate::trajectory::Family;

/// A planning problem the optimizers evaluate in Rust: ``paper`` (eq 25 over β),
/// ``joint`` (fixed θ0, θf; shape coefficients c) or ``cartesian`` (β with an end-effector
/// target). Usually built by ``fbswarm.PlanningProblem`` from a config.
#[pyclass(frozen, name = "Problem", module = "fbswarm._core")]
pub struct PyProblem {
    inner: Arc<Problem>,
}

fn weights_from(kind: Kind, d: Option<&Bound<'_, PyDict>>) -> PyResult<Weights> {
    let mut w = Weights::defaults(kind);
    if let Some(d) = d {
        for (k, v) in d.iter() {
            let key: String = k.extract()?;
            let value: f64 = v.extract().map_err(|_| {
                to_py_err(Error::invalid(
                    format!("weights.{key}"),
                    "expected a number",
                ))
            })?;
            let mut fields = w.fields_mut();
            let Some((_, slot)) = fields.iter_mut().find(|(name, _)| *name == key) else {
                return Err(to_py_err(Error::invalid(
                    format!("weights.{key}"),
                    "unknown weight; expected attitude, position, velocity, acceleration, ee_position or ee_attitude",
                )));
            };
            **slot = value;
        }
    }
    Ok(w)
}

fn terms_dict<'py>(py: Python<'py>, t: &Terms) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("fitness", t.fitness)?;
    d.set_item("attitude_error", t.attitude_error)?;
    d.set_item("attitude_change_rad", t.attitude_change)?;
    d.set_item("position_change_m", t.position_change)?;
    d.set_item("velocity_penalty", t.velocity_penalty)?;
    d.set_item("acceleration_penalty", t.acceleration_penalty)?;
    d.set_item("ee_position_error_m", t.ee_position_error)?;
    d.set_item("ee_attitude_error_rad", t.ee_attitude_error)?;
    d.set_item("ee_quat_error", t.ee_quat_error)?;
    Ok(d)
}

#[pymethods]
impl PyProblem {
    #[new]
    #[pyo3(signature = (robot, problem, theta0, tf, thetaf=None, target_pos=None, target_quat=None,
        shape_terms=1, weights=None, steps=None, bounds=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        robot: &PyRobot,
        problem: &str,
        theta0: PyArrayLike1<'_, f64, AllowTypeChange>,
        tf: f64,
        thetaf: Option<PyArrayLike1<'_, f64, AllowTypeChange>>,
        target_pos: Option<Vec<f64>>,
        target_quat: Option<Vec<f64>>,
        shape_terms: i64,
        weights: Option<&Bound<'_, PyDict>>,
        steps: Option<i64>,
        bounds: Option<(Vec<f64>, Vec<f64>)>,
    ) -> PyResult<Self> {
        let kind = Kind::parse(problem).map_err(to_py_err)?;
        let w = weights_from(kind, weights)?;
        let thetaf = thetaf.map(|t| vec1(&t));
        let steps = match steps {
            None => None,
            Some(s) if s >= 1 && s <= crate::problem::MAX_STEPS as i64 => Some(s as usize),
            Some(s) => {
                return Err(to_py_err(Error::invalid(
                    "steps",
                    format!(
                        "must be between 1 and {}, got {s}",
                        crate::problem::MAX_STEPS
                    ),
                )))
            }
        };
        if shape_terms < 0 {
            return Err(to_py_err(Error::invalid(
                "shape_terms",
                format!("must be at least 0, got {shape_terms}"),
            )));
        }
        let target = if kind == Kind::Cartesian {
            Some(match (target_pos, target_quat) {
                (Some(p), Some(q)) => Frame {
                    r: rotation_of("target.quat", &q)?,
                    p: position_of("target.position", &p)?,
                },
                (None, None) => {
                    // The pose θf reaches with the base held at its start.
                    let thf = thetaf.as_ref().ok_or_else(|| {
                        to_py_err(Error::invalid(
                            "target",
                            "the cartesian problem needs a target pose or thetaf",
                        ))
                    })?;
                    if thf.len() != robot.inner.dof() {
                        return Err(to_py_err(Error::invalid(
                            "thetaf",
                            format!("needs {} values", robot.inner.dof()),
                        )));
                    }
                    end_effector(&robot.inner, thf)
                }
                (Some(_), None) => {
                    return Err(to_py_err(Error::invalid(
                        "target.quat",
                        "is needed with target.position",
                    )))
                }
                (None, Some(_)) => {
                    return Err(to_py_err(Error::invalid(
                        "target.position",
                        "is needed with target.quat",
                    )))
                }
            })
        } else {
            None
        };
        let p = Problem::new(
            robot.inner.clone(),
            kind,
            vec1(&theta0),
            if kind == Kind::Joint { thetaf } else { None },
            target,
            shape_terms as usize,
            tf,
            w,
            steps,
            bounds,
        )
        .map_err(to_py_err)?;
        Ok(PyProblem { inner: Arc::new(p) })
    }

    #[getter]
    fn kind(&self) -> &'static str {
        self.inner.kind.name()
    }

    #[getter]
    fn dim(&self) -> usize {
        self.inner.dim()
    }

    #[getter]
    fn tf(&self) -> f64 {
        self.inner.tf
    }

    #[getter]
    fn steps(&self) -> usize {
        self.inner.steps
    }

    #[getter]
    fn robot(&self) -> PyRobot {
        PyRobot {
            inner: self.inner.robot.clone(),
        }
    }

    #[getter]
    fn theta0<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.theta0.clone().into_pyarray(py)
    }

    /// θf of the joint problem, else None.
    #[getter]
    fn thetaf<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        match &self.inner.task {
            Task::Joint { thetaf, .. } => Some(thetaf.clone().into_pyarray(py)),
            _ => None,
        }
    }

    #[getter]
    fn shape_terms(&self) -> usize {
        match &self.inner.task {
            Task::Joint { k, .. } | Task::Cartesian { k, .. } => *k,
            Task::Paper => 0,
        }
    }

    /// Target end-effector (position, quaternion) of the cartesian problem, else None.
    #[getter]
    fn target<'py>(
        &self,
        py: Python<'py>,
    ) -> Option<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>)> {
        match &self.inner.task {
            Task::Cartesian { target, .. } => {
                let q = quat::from_rotation(&target.r, &Quaternion::identity());
                Some((
                    target.p.as_slice().to_vec().into_pyarray(py),
                    quat::to_array(&q).to_vec().into_pyarray(py),
                ))
            }
            _ => None,
        }
    }

    /// The weights in force, as a dict.
    #[getter]
    fn weights<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let mut w = self.inner.weights;
        let d = PyDict::new(py);
        for (name, v) in w.fields_mut() {
            d.set_item(name, *v)?;
        }
        Ok(d)
    }

    /// The search box (lo, hi).
    #[getter]
    fn bounds<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
        (
            self.inner.lower.clone().into_pyarray(py),
            self.inner.upper.clone().into_pyarray(py),
        )
    }

    /// The Rust objective for ``fbswarm.minimize``.
    #[getter]
    fn objective(&self) -> PyObjective {
        PyObjective::new(
            self.inner.clone(),
            format!("{} problem", self.inner.kind.name()),
        )
    }

    /// The fitness at ``x``.
    fn __call__(&self, py: Python<'_>, x: PyArrayLike1<'_, f64, AllowTypeChange>) -> PyResult<f64> {
        let x = vec1(&x);
        let t = py.detach(|| self.inner.terms(&x)).map_err(to_py_err)?;
        Ok(t.fitness)
    }

    /// Every term of the fitness at ``x``, as a dict.
    fn terms<'py>(
        &self,
        py: Python<'py>,
        x: PyArrayLike1<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let x = vec1(&x);
        let t = py.detach(|| self.inner.terms(&x)).map_err(to_py_err)?;
        terms_dict(py, &t)
    }

    /// Refines a ``cartesian`` solution ``x`` by Levenberg–Marquardt on its pose residuals
    /// (end-effector position and attitude errors, rate-limit excesses); returns ``x`` itself
    /// when that does not lower the fitness.
    #[pyo3(signature = (x, max_iter=50))]
    fn polish<'py>(
        &self,
        py: Python<'py>,
        x: PyArrayLike1<'py, f64, AllowTypeChange>,
        max_iter: usize,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let x = vec1(&x);
        let out = py
            .detach(|| self.inner.polish(&x, max_iter))
            .map_err(to_py_err)?;
        Ok(out.into_pyarray(py))
    }

    /// The trajectory of ``x`` (a ``JointTrajectory`` or ``PaperTrajectory``).
    fn trajectory<'py>(
        &self,
        py: Python<'py>,
        x: PyArrayLike1<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let traj = self.inner.trajectory(&vec1(&x)).map_err(to_py_err)?;
        let joint = matches!(traj.family, Family::Joint { .. });
        let base = PyTrajectory {
            robot: self.inner.robot.clone(),
            traj,
        };
        Ok(if joint {
            Bound::new(
                py,
                PyClassInitializer::from(base).add_subclass(PyJointTrajectory),
            )?
            .into_any()
        } else {
            Bound::new(
                py,
                PyClassInitializer::from(base).add_subclass(PyPaperTrajectory),
            )?
            .into_any()
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "Problem(kind={:?}, dim={}, tf={}, steps={})",
            self.kind(),
            self.dim(),
            self.inner.tf,
            self.inner.steps
        )
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyProblem>()
}
