//! Bindings of the planning problems.
use std::sync::Arc;

use nalgebra::Quaternion;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::physics::{
    position_of, rotation_of, PyJointTrajectory, PyPaperTrajectory, PyRobot, PyTrajectory,
};
use super::swarm::PyObjective;
use super::to_py_err;
use crate::disturbance::{Disturbance, Objective, DEFAULT_FINAL_ROTATION};
use crate::error::Error;
use crate::kinematics::end_effector;
use crate::local::Feasibility;
use crate::problem::{
    family_shape, Kind, Problem, Task, Terms, Weights, DEFAULT_SHAPE_TERMS, MAX_STEPS,
};
use crate::quat;
use crate::robot::Frame;
use crate::trajectory::spline::{self, MAX_SEGMENTS, MIN_SEGMENTS};
use crate::trajectory::{Family, Shape, MAX_SHAPE_TERMS};

/// A planning problem the optimizers evaluate in Rust: ``paper`` (eq 25 over β),
/// ``joint`` (fixed θ0, θf; shape coefficients c) or ``cartesian`` (β with an end-effector
/// target). Usually built by ``fbswarm.PlanningProblem`` from a config.
#[pyclass(frozen, name = "Problem", module = "fbswarm._core")]
pub struct PyProblem {
    inner: Arc<Problem>,
}

fn weights_from(
    kind: Kind,
    objective: Objective,
    d: Option<&Bound<'_, PyAny>>,
) -> PyResult<Weights> {
    let mut w = Weights::defaults(kind, objective);
    if let Some(d) = d {
        let d = d
            .cast::<PyDict>()
            .map_err(|_| super::invalid("weights", "expected a dict of weight names to numbers"))?;
        for (k, v) in d.iter() {
            let Ok(key) = k.extract::<String>() else {
                return Err(super::invalid(
                    "weights",
                    format!("the names of weights are strings, got {}", k.repr()?),
                ));
            };
            if v.is_instance_of::<pyo3::types::PyBool>() {
                return Err(super::invalid(
                    format!("weights.{key}"),
                    "expected a number, got a bool",
                ));
            }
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
                    "unknown weight; expected attitude, position, velocity, acceleration, ee_position, ee_attitude or path",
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
    d.set_item("peak_rotation_rad", t.peak_rotation)?;
    d.set_item("peak_time_s", t.peak_time)?;
    d.set_item("rotation_integral_rad2", t.rotation_integral)?;
    Ok(d)
}

#[pymethods]
impl PyProblem {
    #[new]
    #[pyo3(signature = (robot, problem, theta0, tf, thetaf=None, target_pos=None, target_quat=None,
        shape_terms=None, weights=None, steps=None, bounds=None,
        family=super::Arg::of("joint".to_string()), objective=super::Arg::of("final".to_string()),
        final_rotation=None, max_rotation=None, clearance=None, segments=None),
        text_signature = "(robot, problem, theta0, tf, thetaf=None, target_pos=None, target_quat=None, shape_terms=None, weights=None, steps=None, bounds=None, family='joint', objective='final', final_rotation=None, max_rotation=None, clearance=None, segments=None)")]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        robot: super::Arg<PyRef<'_, PyRobot>>,
        problem: super::Arg<String>,
        theta0: super::Vector,
        tf: super::Real,
        thetaf: Option<super::Vector>,
        target_pos: Option<super::Vector>,
        target_quat: Option<super::Vector>,
        shape_terms: Option<&Bound<'_, PyAny>>,
        weights: Option<&Bound<'_, PyAny>>,
        steps: Option<&Bound<'_, PyAny>>,
        bounds: Option<super::Arg<(Vec<f64>, Vec<f64>)>>,
        family: super::Arg<String>,
        objective: super::Arg<String>,
        final_rotation: Option<super::Real>,
        max_rotation: Option<super::Real>,
        clearance: Option<super::Real>,
        segments: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let robot = robot.get("robot")?;
        let kind = Kind::parse(&problem.get("problem")?).map_err(to_py_err)?;
        // None: the default margin for the joint and cartesian problems, none for the paper's.
        let clearance = match clearance {
            Some(c) => c.get("clearance")?,
            None if kind == Kind::Paper => 0.0,
            None => crate::constraints::clearance::DEFAULT_CLEARANCE,
        };
        let segments = segments
            .map(|m| super::usize_arg("segments", m, MIN_SEGMENTS, MAX_SEGMENTS))
            .transpose()?;
        let (family, shape) = family_shape(&family.get("family")?, segments).map_err(to_py_err)?;
        let objective = Objective::parse(&objective.get("objective")?).map_err(to_py_err)?;
        let theta0 = theta0.get("theta0")?;
        let tf = tf.get("tf")?;
        let target_pos = target_pos.map(|p| p.get("target.position")).transpose()?;
        let target_quat = target_quat.map(|q| q.get("target.rotation")).transpose()?;
        let bounds = bounds.map(|b| b.get("bounds")).transpose()?;
        let w = weights_from(kind, objective, weights)?;
        // Degrees in, radians in the core.
        let degrees = |name: &str, v: Option<super::Real>| -> PyResult<Option<f64>> {
            let Some(v) = v else { return Ok(None) };
            let deg = v.get(name)?;
            let rad = deg.to_radians();
            if deg > 0.0 && rad == 0.0 {
                // Not "got 0": the value given, and why it is refused.
                return Err(super::invalid(
                    name,
                    format!("{deg:e} degrees is too small: it is 0 in radians"),
                ));
            }
            Ok(Some(rad))
        };
        let disturbance = Disturbance {
            objective,
            final_rotation: degrees("final_rotation", final_rotation)?
                .unwrap_or(DEFAULT_FINAL_ROTATION),
            max_rotation: degrees("max_rotation", max_rotation)?,
        };
        let thetaf = thetaf.map(|t| t.get("thetaf")).transpose()?;
        let steps = match steps {
            None => None,
            Some(s) => Some(super::usize_arg("steps", s, 1, MAX_STEPS)?),
        };
        // None: the problem's default (the paper problem has none).
        let shape_terms = match (shape_terms, shape) {
            (Some(_), Shape::Spline { .. }) => {
                return Err(super::invalid(
                    "shape_terms",
                    "the spline family's terms follow from its segments (M − 1 per joint); \
                     leave shape_terms out and give segments",
                ))
            }
            (None, Shape::Spline { segments }) => spline::terms(segments),
            (shape_terms, _) => match shape_terms {
                None if kind == Kind::Paper => 0,
                None => crate::problem::default_shape_terms(objective),
                Some(k) => super::usize_arg("shape_terms", k, 0, MAX_SHAPE_TERMS)?,
            },
        };
        let target = if kind == Kind::Cartesian {
            Some(match (target_pos, target_quat) {
                (Some(p), Some(q)) => Frame {
                    r: target_rotation("target.rotation", &q)?,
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
                    if let Some(i) = thf.iter().position(|v| !v.is_finite()) {
                        return Err(to_py_err(Error::invalid(
                            format!("thetaf[{i}]"),
                            "must be finite",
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
        let thetaf = if kind == Kind::Paper { None } else { thetaf };
        let inner = robot.inner.clone();
        // A cartesian target's final configurations are solved for on the pool.
        let pool = super::pool()?;
        let p = super::detached(py, || {
            pool.install(|| {
                Problem::new_shaped(
                    inner,
                    kind,
                    theta0,
                    thetaf,
                    target,
                    shape_terms,
                    family,
                    shape,
                    tf,
                    w,
                    steps,
                    bounds,
                    disturbance,
                )
                .and_then(|p| p.with_clearance(clearance))
            })
        })?
        .map_err(to_py_err)?;
        Ok(PyProblem { inner: Arc::new(p) })
    }

    /// The same problem with another objective or other rotation limits (degrees; None
    /// keeps the current value, ``max_rotation=-1`` removes the limit).
    #[pyo3(signature = (objective=None, final_rotation=None, max_rotation=None))]
    fn with_objective(
        &self,
        objective: Option<super::Arg<String>>,
        final_rotation: Option<super::Real>,
        max_rotation: Option<super::Real>,
    ) -> PyResult<Self> {
        let mut p = (*self.inner).clone();
        if let Some(o) = objective {
            p.disturbance.objective = Objective::parse(&o.get("objective")?).map_err(to_py_err)?;
        }
        if let Some(v) = final_rotation {
            p.disturbance.final_rotation = v.get("final_rotation")?.to_radians();
        }
        if let Some(v) = max_rotation {
            let m = v.get("max_rotation")?;
            p.disturbance.max_rotation = (m >= 0.0).then(|| m.to_radians());
        }
        p.disturbance.validate().map_err(to_py_err)?;
        Ok(PyProblem { inner: Arc::new(p) })
    }

    /// The same problem holding ``margin`` (m) between the robot's checked bodies (0: none).
    fn with_clearance(&self, margin: super::Real) -> PyResult<Self> {
        let p = (*self.inner)
            .clone()
            .with_clearance(margin.get("clearance")?)
            .map_err(to_py_err)?;
        Ok(PyProblem { inner: Arc::new(p) })
    }

    /// The clearance held between the robot's checked bodies (m), or None (not held: a margin
    /// of 0, or a robot without collision geometry).
    #[getter]
    fn clearance(&self) -> Option<f64> {
        self.inner.clearance.as_ref().map(|c| c.margin)
    }

    /// The path points τ ∈ (0, 1] of the NLP's clearance rows (one row each, after the other
    /// inequalities), in order; empty without a clearance held.
    #[getter]
    fn clearance_taus<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner
            .clearance
            .as_ref()
            .map_or_else(Vec::new, |c| c.taus())
            .into_pyarray(py)
    }

    /// The objective: ``"final"``, ``"peak"`` or ``"integral"``.
    #[getter]
    fn base_objective(&self) -> &'static str {
        self.inner.disturbance.objective.name()
    }

    /// The final rotation held by ``peak`` and ``integral`` (degrees).
    #[getter]
    fn final_rotation(&self) -> f64 {
        self.inner.disturbance.final_rotation.to_degrees()
    }

    /// The max rotation held at every node (degrees), or None.
    #[getter]
    fn max_rotation(&self) -> Option<f64> {
        self.inner.disturbance.max_rotation.map(f64::to_degrees)
    }

    /// The local problem's box: the search box, and for ``peak`` its epigraph variable z.
    #[getter]
    fn nlp_bounds<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
        let (lo, hi) = self.inner.nlp_bounds();
        (lo.into_pyarray(py), hi.into_pyarray(py))
    }

    /// The local problem's variables at ``x``: x, and for ``peak`` z = its node peak.
    fn nlp_start<'py>(
        &self,
        py: Python<'py>,
        x: super::Vector,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let v = self.inner.nlp_start(&x.get("x")?).map_err(to_py_err)?;
        Ok(v.into_pyarray(py))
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

    /// The distinct final configurations that reach a ``cartesian`` target with the base held
    /// at its start (inverse kinematics and self-motion, nearest to θ0 first; m × n), the
    /// first of which is the straight path's end when the target came without θf. Empty when
    /// none reaches it or for the other problems.
    #[getter]
    fn finals<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.inner.robot.dof();
        let rows: Vec<Vec<f64>> = match &self.inner.task {
            Task::Cartesian { finals, .. } => finals.clone(),
            _ => Vec::new(),
        };
        let flat: Vec<f64> = rows.iter().flatten().copied().collect();
        Ok(
            numpy::ndarray::Array2::from_shape_vec((rows.len(), n), flat)
                .map_err(|e| super::invalid("finals", e.to_string()))?
                .into_pyarray(py),
        )
    }

    /// For a ``cartesian`` target no final configuration reaches with the base held at its
    /// start: the best attempt's (position error m, attitude error rad); else None.
    #[getter]
    fn reach(&self) -> Option<(f64, f64)> {
        match &self.inner.task {
            Task::Cartesian { reach, .. } => *reach,
            _ => None,
        }
    }

    /// The final angles of the straight path: θf of the ``joint`` problem; for ``cartesian``,
    /// those given with the target or else the nearest that reaches it; None otherwise.
    #[getter]
    fn straight_thetaf<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        match &self.inner.task {
            Task::Joint { thetaf, .. } => Some(thetaf.clone().into_pyarray(py)),
            Task::Cartesian {
                thetaf: Some(t), ..
            } => Some(t.clone().into_pyarray(py)),
            _ => None,
        }
    }

    /// The family a ``cartesian`` problem searches (``"joint"``: x = (θf, c); ``"paper"``:
    /// x = (β, c)), or ``"spline"`` for the spline family (of either problem: its c are
    /// B-spline coefficients); None otherwise.
    #[getter]
    fn family(&self) -> Option<&'static str> {
        if self.inner.shape != Shape::Monomial {
            return Some("spline");
        }
        match &self.inner.task {
            Task::Cartesian { family, .. } => Some(family.name()),
            _ => None,
        }
    }

    /// The segments M of the spline family (K = M − 1), None for the other families.
    #[getter]
    fn segments(&self) -> Option<usize> {
        self.inner.shape.segments()
    }

    #[getter]
    fn shape_terms(&self) -> usize {
        self.inner.shape_terms()
    }

    /// ``x`` of the same family with ``k`` shape terms per joint, in this problem's layout:
    /// the same trajectory (monomials: zero coefficients added; splines: ``k + 1`` segments,
    /// which must divide this problem's, refined by knot insertion).
    fn lift<'py>(
        &self,
        py: Python<'py>,
        x: super::Vector,
        k: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let k = super::usize_arg("k", k, 0, MAX_SHAPE_TERMS)?;
        let v = self.inner.lift(&x.get("x")?, k).map_err(to_py_err)?;
        Ok(v.into_pyarray(py))
    }

    /// ``x`` of this spline problem from a ``joint``-family plan with ``k`` monomial shape
    /// terms per joint: the shaping fitted by the splines (the same path up to the fit error).
    fn lift_monomials<'py>(
        &self,
        py: Python<'py>,
        x: super::Vector,
        k: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let k = super::usize_arg("k", k, 0, MAX_SHAPE_TERMS)?;
        let v = self
            .inner
            .lift_monomials(&x.get("x")?, k)
            .map_err(to_py_err)?;
        Ok(v.into_pyarray(py))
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
    fn __call__(&self, py: Python<'_>, x: super::Vector) -> PyResult<f64> {
        let x = x.get("x")?;
        let t = super::detached(py, || self.inner.terms(&x))?.map_err(to_py_err)?;
        Ok(t.fitness)
    }

    /// Every term of the fitness at ``x``, as a dict.
    fn terms<'py>(&self, py: Python<'py>, x: super::Vector) -> PyResult<Bound<'py, PyDict>> {
        let x = x.get("x")?;
        let t = super::detached(py, || self.inner.terms(&x))?.map_err(to_py_err)?;
        terms_dict(py, &t)
    }

    /// The local problem at ``v`` (``x``, then z for ``peak``; see ``nlp_start``) with exact
    /// derivatives: objective residual ``r`` (the objective is ½‖r‖²: δq_b for ``final``, z
    /// for ``peak``, the weighted node rotation vectors for ``integral``) and its Jacobian
    /// ``jr``; equalities ``ce`` = 0 with ``je`` (the end-effector position error and δq_e,
    /// ``cartesian``; vec q_b(t_f) when the final rotation is held below 1e-3 rad);
    /// inequalities ``ci`` >= 0 with ``ji`` (1 − rate peak / limit per joint and finite
    /// limit; the final-rotation ball; z − φ_k at the nodes for ``peak``; 1 − φ_k / max).
    fn nlp_eval<'py>(&self, py: Python<'py>, x: super::Vector) -> PyResult<Bound<'py, PyDict>> {
        let x = x.get("x")?;
        let e = super::detached(py, || self.inner.nlp_eval(&x))?.map_err(to_py_err)?;
        let d = PyDict::new(py);
        d.set_item("r", e.r.into_pyarray(py))?;
        d.set_item("ce", e.ce.into_pyarray(py))?;
        d.set_item("ci", e.ci.into_pyarray(py))?;
        for (name, m) in [("jr", &e.jr), ("je", &e.je), ("ji", &e.ji)] {
            d.set_item(name, matrix(py, m)?)?;
        }
        Ok(d)
    }

    /// Every final output at ``x`` with its exact Jacobian with respect to ``x``, as
    /// ``name: (value, jacobian)``: ``attitude_error`` (δq_b, eq 4), ``base_position`` and
    /// ``ee_position`` at t_f (inertial, m), ``ee_attitude_error`` (δq_e against the target,
    /// ``cartesian`` only), ``velocity_peaks`` and ``acceleration_peaks`` (max |θ̇_i|, |θ̈_i|).
    fn outputs<'py>(&self, py: Python<'py>, x: super::Vector) -> PyResult<Bound<'py, PyDict>> {
        let x = x.get("x")?;
        let o = super::detached(py, || self.inner.outputs(&x, true))?.map_err(to_py_err)?;
        let d = PyDict::new(py);
        let pair = |v: &[f64], m: &nalgebra::DMatrix<f64>| -> PyResult<_> {
            Ok((v.to_vec().into_pyarray(py), matrix(py, m)?))
        };
        d.set_item(
            "attitude_error",
            pair(o.attitude_error.0.as_slice(), &o.attitude_error.1)?,
        )?;
        d.set_item(
            "base_position",
            pair(o.base_position.0.as_slice(), &o.base_position.1)?,
        )?;
        d.set_item(
            "ee_position",
            pair(o.ee_position.0.as_slice(), &o.ee_position.1)?,
        )?;
        if let Some((v, m)) = &o.ee_attitude_error {
            d.set_item("ee_attitude_error", pair(v.as_slice(), m)?)?;
        }
        d.set_item(
            "velocity_peaks",
            pair(&o.velocity_peaks.0, &o.velocity_peaks.1)?,
        )?;
        d.set_item(
            "acceleration_peaks",
            pair(&o.acceleration_peaks.0, &o.acceleration_peaks.1)?,
        )?;
        Ok(d)
    }

    /// How far ``x`` is from the constraints, per kind, and the duration its path needs:
    /// ``feasible``, ``velocity`` and ``acceleration`` (largest relative excess of a rate
    /// peak over its limit), ``ee_position_m``, ``ee_attitude_rad``, ``tf_min``,
    /// ``final_rotation_rad`` and ``max_rotation_rad`` (excess over the limits held), and with
    /// a clearance held ``clearance_m`` (how far the closest pair comes inside the margin),
    /// ``clearance_distance_m``, ``clearance_time`` (s) and ``clearance_pair`` (body names),
    /// and with torque limits ``torque`` (the largest relative excess of a peak torque over
    /// its limit), ``torque_ratio`` (the worst peak / limit), ``torque_joint`` (its index) and
    /// ``torque_time`` (s).
    fn feasibility<'py>(&self, py: Python<'py>, x: super::Vector) -> PyResult<Bound<'py, PyDict>> {
        let x = x.get("x")?;
        let f = super::detached(py, || self.inner.feasibility(&x))?.map_err(to_py_err)?;
        feasibility_dict(py, &f, &self.inner.robot)
    }

    /// Constrained local solves (SQP with exact derivatives) from each start, in parallel
    /// with the GIL released. With ``finalists``, in two rounds: every start for at most
    /// ``scout_iter`` iterations, then full solves from the ``finalists`` best points reached.
    /// Returns one dict per start, in order, and the index of the best result (feasible
    /// first, then the least base attitude error, else the least violation). ``rates=False``
    /// leaves the rate limits out: paths that reach the task at any speed, whose ``tf_min``
    /// says how long they need. ``restore=True`` first moves each start to the nearest point
    /// that meets the constraints (for starts near a good plan, such as a fit of another
    /// family's), and solves every start to the end. ``max_iter`` caps each solve's SQP
    /// iterations (and its evaluations at three times that; by default 200 for the path
    /// objectives, 100 for ``final``).
    #[pyo3(signature = (starts, finalists=None, scout_iter=None, max_iter=None, rates=super::Arg::of(true), restore=super::Arg::of(false)),
        text_signature = "(self, starts, finalists=None, scout_iter=15, max_iter=None, rates=True, restore=False)")]
    fn refine<'py>(
        &self,
        py: Python<'py>,
        starts: super::Arg<Vec<Vec<f64>>>,
        finalists: Option<&Bound<'py, PyAny>>,
        scout_iter: Option<&Bound<'py, PyAny>>,
        max_iter: Option<&Bound<'py, PyAny>>,
        rates: super::Arg<bool>,
        restore: super::Arg<bool>,
    ) -> PyResult<(Vec<Bound<'py, PyDict>>, usize)> {
        let (starts, rates) = (starts.get("starts")?, rates.get("rates")?);
        let restore = restore.get("restore")?;
        let finalists = finalists
            .map(|k| super::usize_arg("finalists", k, 0, usize::MAX))
            .transpose()?;
        let scout_iter = scout_iter_of(scout_iter)?;
        let dim = self.inner.dim();
        if restore && finalists.is_some() {
            return Err(to_py_err(Error::invalid(
                "restore",
                "solves every start to the end: give no finalists with it",
            )));
        }
        points_of("starts", &starts, dim, true)?;
        let mut options = solve_budget(max_iter)?;
        let cancel = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        options.cancel = Some(cancel.clone());
        let pool = super::pool()?;
        let results = super::detached_interruptible(py, &cancel, || {
            pool.install(|| match (finalists, restore) {
                (_, true) => self.inner.refine_all_restored(&starts, &options, rates),
                (Some(k), false) => self
                    .inner
                    .refine_race(&starts, scout_iter, k, &options, rates),
                (None, false) => self.inner.refine_all(&starts, &options, rates),
            })
        })?
        .map_err(to_py_err)?;
        let best = crate::local::best_index(&results).unwrap_or(0);
        let dicts = results
            .into_iter()
            .map(|r| local_dict(py, r, &self.inner.robot))
            .collect::<PyResult<Vec<_>>>()?;
        Ok((dicts, best))
    }

    /// ``refine``'s two-round race (``finalists`` of the starts, ``scout_iter`` iterations for
    /// the others) of this problem from ``starts`` and of ``other`` from ``other_starts`` at
    /// once, in parallel with the GIL released: each race's solves fill the cores the other's
    /// leave idle. With ``lift`` (this a spline problem, ``other`` of the joint family with
    /// ``lift`` shape terms), the ``finalists`` best distinct plans of ``other``'s race are then
    /// fitted by the splines (``lift_monomials``) and solved here as ``refine(...,
    /// restore=True)`` solves them, beside this problem's own race. The same results as those
    /// calls one after the other: ``(dicts, best)`` of each race and the lifted plans' dicts
    /// (empty without ``lift``). ``max_iter`` as in ``refine``, for both.
    #[pyo3(signature = (starts, other, other_starts, finalists, scout_iter=None, lift=None, max_iter=None),
        text_signature = "(self, starts, other, other_starts, finalists, scout_iter=15, lift=None, max_iter=None)")]
    #[allow(clippy::type_complexity, clippy::too_many_arguments)]
    fn refine_beside<'py>(
        &self,
        py: Python<'py>,
        starts: super::Arg<Vec<Vec<f64>>>,
        other: &Bound<'py, PyAny>,
        other_starts: super::Arg<Vec<Vec<f64>>>,
        finalists: &Bound<'py, PyAny>,
        scout_iter: Option<&Bound<'py, PyAny>>,
        lift: Option<&Bound<'py, PyAny>>,
        max_iter: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<(
        (Vec<Bound<'py, PyDict>>, usize),
        (Vec<Bound<'py, PyDict>>, usize),
        Vec<Bound<'py, PyDict>>,
    )> {
        let other: PyRef<'py, PyProblem> = other
            .extract()
            .map_err(|_| to_py_err(Error::invalid("other", "expected an fbswarm._core.Problem")))?;
        let finalists = super::usize_arg("finalists", finalists, 0, usize::MAX)?;
        let scout_iter = scout_iter_of(scout_iter)?;
        let lift = lift
            .map(|k| super::usize_arg("lift", k, 0, MAX_SHAPE_TERMS))
            .transpose()?;
        if let Some(k) = lift {
            if !matches!(self.inner.shape, Shape::Spline { .. }) {
                return Err(to_py_err(Error::invalid(
                    "lift",
                    "only a spline problem takes the joint family's plans",
                )));
            }
            if other.inner.shape != Shape::Monomial || other.inner.shape_terms() != k {
                return Err(to_py_err(Error::invalid(
                    "lift",
                    format!("`other` must be of the joint family with {k} shape terms"),
                )));
            }
        }
        let jobs = [
            ("starts", &self.inner, starts.get("starts")?),
            (
                "other_starts",
                &other.inner,
                other_starts.get("other_starts")?,
            ),
        ];
        for (name, problem, list) in &jobs {
            points_of(name, list, problem.dim(), true)?;
        }
        let mut options = solve_budget(max_iter)?;
        let cancel = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        options.cancel = Some(cancel.clone());
        let pool = super::pool()?;
        let [(_, a, sa), (_, b, sb)] = &jobs;
        let (own, theirs, lifted) = super::detached_interruptible(py, &cancel, || {
            pool.install(|| a.race_beside(sa, b, sb, scout_iter, finalists, &options, lift))
        })?
        .map_err(to_py_err)?;
        let dicts = |results: Vec<crate::local::LocalResult>, robot| {
            results
                .into_iter()
                .map(|r| local_dict(py, r, robot))
                .collect::<PyResult<Vec<_>>>()
        };
        let (best_own, best_theirs) = (
            crate::local::best_index(&own).unwrap_or(0),
            crate::local::best_index(&theirs).unwrap_or(0),
        );
        Ok((
            (dicts(own, &self.inner.robot)?, best_own),
            (dicts(theirs, &other.inner.robot)?, best_theirs),
            dicts(lifted, &self.inner.robot)?,
        ))
    }

    /// The least final rotation found for this problem's task, limits and box: a race of
    /// ``final`` solves from ``given`` (plans that do the task, a search's starts and ends),
    /// the straight paths to every final configuration of a cartesian target, the straight
    /// path and uniform draws from ``seed``. Returns one dict per start, as ``refine`` does, and
    /// the index of the best.
    fn least_final<'py>(
        &self,
        py: Python<'py>,
        given: super::Arg<Vec<Vec<f64>>>,
        seed: &Bound<'py, PyAny>,
    ) -> PyResult<(Vec<Bound<'py, PyDict>>, usize)> {
        let given = given.get("given")?;
        let seed = super::int_arg("seed", seed, 0, u64::MAX as i128)? as u64;
        points_of("given", &given, self.inner.dim(), false)?;
        let mut options = crate::nlp::Options::default();
        let cancel = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        options.cancel = Some(cancel.clone());
        let pool = super::pool()?;
        let (results, best) = super::detached_interruptible(py, &cancel, || {
            pool.install(|| self.inner.least_final(&given, seed, &options))
        })?
        .map_err(to_py_err)?;
        let dicts = results
            .into_iter()
            .map(|r| local_dict(py, r, &self.inner.robot))
            .collect::<PyResult<Vec<_>>>()?;
        Ok((dicts, best))
    }

    /// ``x``, a plan of this problem's family at duration ``from_tf`` (s), as the decision
    /// vector that runs the same path over this problem's t_f: the same base motion, the
    /// rates scaled by from_tf / t_f.
    fn carry<'py>(
        &self,
        py: Python<'py>,
        x: super::Vector,
        from_tf: super::Real,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let v = self
            .inner
            .carry(&x.get("x")?, from_tf.get("from_tf")?)
            .map_err(to_py_err)?;
        Ok(v.into_pyarray(py))
    }

    /// Up to ``count`` distinct starts from a swarm's personal bests ``points`` (M × D) and
    /// their ``fitness``: the best, then each next best farther than ``min_distance`` (a
    /// fraction of the box, max-norm) from those taken.
    #[pyo3(signature = (points, fitness, count, min_distance=super::Real::of(0.05)),
        text_signature = "(self, points, fitness, count, min_distance=0.05)")]
    fn distinct_starts(
        &self,
        points: super::Arg<numpy::PyReadonlyArray2<'_, f64>>,
        fitness: super::Vector,
        count: &Bound<'_, PyAny>,
        min_distance: super::Real,
    ) -> PyResult<Vec<Vec<f64>>> {
        let (points, fitness) = (points.get("points")?, fitness.get("fitness")?);
        let min_distance = min_distance.get("min_distance")?;
        let count = super::usize_arg("count", count, 0, crate::config::MAX_STARTS)?;
        let a = points.as_array();
        if a.ncols() != self.inner.dim() || a.nrows() != fitness.len() {
            return Err(to_py_err(Error::invalid(
                "points",
                format!(
                    "needs shape (len(fitness), {}), got {:?}",
                    self.inner.dim(),
                    a.shape()
                ),
            )));
        }
        let flat: Vec<f64> = a.iter().copied().collect();
        Ok(self
            .inner
            .distinct_starts(&flat, &fitness, count, min_distance))
    }

    /// Straight paths to up to ``count`` of a cartesian target's other final configurations
    /// (see ``finals``), distinct from each other and from the straight path.
    fn final_starts(&self, count: &Bound<'_, PyAny>) -> PyResult<Vec<Vec<f64>>> {
        let count = super::usize_arg("count", count, 0, 1000)?;
        Ok(self.inner.final_starts(count))
    }

    /// ``count`` starts (at most 1000) for a multi-start local solve: the straight decision
    /// vector, then points drawn uniformly in the box from ``seed``.
    fn multistart_starts(
        &self,
        count: &Bound<'_, PyAny>,
        seed: &Bound<'_, PyAny>,
    ) -> PyResult<Vec<Vec<f64>>> {
        let count = super::usize_arg("count", count, 0, crate::config::MAX_STARTS)?;
        let seed = super::int_arg("seed", seed, 0, u64::MAX as i128)? as u64;
        Ok(self.inner.multistart_starts(count, seed))
    }

    /// The decision vector of no shaping: c = 0, β = 0 (paper) and, for free final angles,
    /// θf = θ0.
    fn straight<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.straight().into_pyarray(py)
    }

    /// The trajectory of ``x`` (a ``JointTrajectory`` or ``PaperTrajectory``).
    fn trajectory<'py>(&self, py: Python<'py>, x: super::Vector) -> PyResult<Bound<'py, PyAny>> {
        let traj = self.inner.trajectory(&x.get("x")?).map_err(to_py_err)?;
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

/// A race's scout iterations (`scout_iter`, default 15).
fn scout_iter_of(scout_iter: Option<&Bound<'_, PyAny>>) -> PyResult<usize> {
    match scout_iter {
        None => Ok(15),
        Some(s) => super::usize_arg("scout_iter", s, 0, crate::config::MAX_LOCAL_ITER),
    }
}

/// The local solves' settings with `max_iter` SQP iterations at most (and three times as many
/// evaluations) when given; the solver's defaults otherwise.
fn solve_budget(max_iter: Option<&Bound<'_, PyAny>>) -> PyResult<crate::nlp::Options> {
    let mut options = crate::nlp::Options::default();
    if let Some(m) = max_iter {
        let m = super::usize_arg("max_iter", m, 0, crate::config::MAX_LOCAL_ITER)?;
        options.max_iter = m;
        options.max_eval = options.max_eval.max(3 * m);
        options.budget_given = true;
    }
    Ok(options)
}

/// A (column-major) nalgebra matrix as a numpy array of the same shape.
/// Refuses, at the argument `name`, points that are not `dim` long, and with `nonempty` an
/// empty list.
fn points_of(name: &str, points: &[Vec<f64>], dim: usize, nonempty: bool) -> PyResult<()> {
    if nonempty && points.is_empty() {
        return Err(to_py_err(Error::invalid(name, "needs at least one start")));
    }
    match points.iter().position(|s| s.len() != dim) {
        Some(i) => Err(to_py_err(Error::invalid(
            format!("{name}[{i}]"),
            format!("needs {dim} values, got {}", points[i].len()),
        ))),
        None => Ok(()),
    }
}

/// A local result as Python sees it (the dicts of ``Problem.refine``).
fn local_dict<'py>(
    py: Python<'py>,
    r: crate::local::LocalResult,
    robot: &crate::robot::Robot,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("start", r.start.into_pyarray(py))?;
    d.set_item("x", r.x.into_pyarray(py))?;
    d.set_item("attitude_error", r.attitude_error)?;
    d.set_item("value", r.value)?;
    d.set_item("peak_rotation", r.peak_rotation)?;
    d.set_item("rotation_integral", r.rotation_integral)?;
    d.set_item("feasibility", feasibility_dict(py, &r.feasibility, robot)?)?;
    d.set_item("status", r.status.name())?;
    d.set_item("iterations", r.iterations)?;
    d.set_item("evaluations", r.evaluations)?;
    Ok(d)
}

/// A point's new plan after a warm-start pass: the neighbour it came from, whether it was
/// solved again, and the result.
type WarmPoint<'py> = (usize, bool, Bound<'py, PyDict>);

/// One pass of warm starts over a front (``fbswarm.front``): ``problems``, one scenario at
/// non-decreasing durations, ``xs`` their plans, ``changed`` which plans are new since the
/// last pass. Each point is solved from its better neighbours' paths (with ``solve``), then
/// better plans are carried to longer durations as they are. Returns, per point, None (its plan stands) or
/// ``(from, refined, result)``: the index of the neighbour whose path it came from, whether it
/// was solved again (else carried as it is), and the result as ``Problem.refine`` gives it.
#[pyfunction]
#[pyo3(signature = (problems, xs, changed, solve=super::Arg::of(true)),
    text_signature = "(problems, xs, changed, solve=True)")]
fn _front_pass<'py>(
    py: Python<'py>,
    problems: Vec<PyRef<'py, PyProblem>>,
    xs: super::Arg<Vec<Vec<f64>>>,
    changed: super::Arg<Vec<bool>>,
    solve: super::Arg<bool>,
) -> PyResult<Vec<Option<WarmPoint<'py>>>> {
    let (xs, changed, solve) = (xs.get("xs")?, changed.get("changed")?, solve.get("solve")?);
    let problems: Vec<Problem> = problems.iter().map(|p| (*p.inner).clone()).collect();
    if let Some(j) = (0..problems.len().min(xs.len())).find(|&j| xs[j].len() != problems[j].dim()) {
        return Err(to_py_err(Error::invalid(
            format!("xs[{j}]"),
            format!("needs {} values, got {}", problems[j].dim(), xs[j].len()),
        )));
    }
    let mut options = crate::nlp::Options::default();
    let cancel = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    options.cancel = Some(cancel.clone());
    let pool = super::pool()?;
    let out = super::detached_interruptible(py, &cancel, || {
        pool.install(|| crate::front::warm_pass(&problems, &xs, &changed, solve, &options))
    })?
    .map_err(to_py_err)?;
    out.into_iter()
        .enumerate()
        .map(|(j, w)| {
            w.map(|w| {
                Ok((
                    w.from,
                    w.refined,
                    local_dict(py, w.result, &problems[j].robot)?,
                ))
            })
            .transpose()
        })
        .collect()
}

fn matrix<'py>(py: Python<'py>, m: &nalgebra::DMatrix<f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (rows, cols) = m.shape();
    let flat: Vec<f64> = (0..rows)
        .flat_map(|i| (0..cols).map(move |j| m[(i, j)]))
        .collect();
    super::physics::array2(py, flat, cols)
}

fn feasibility_dict<'py>(
    py: Python<'py>,
    f: &Feasibility,
    robot: &crate::robot::Robot,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("feasible", f.feasible())?;
    d.set_item("velocity", f.velocity)?;
    d.set_item("acceleration", f.acceleration)?;
    d.set_item("ee_position_m", f.ee_position)?;
    d.set_item("ee_attitude_rad", f.ee_attitude)?;
    d.set_item("tf_min", f.tf_min)?;
    d.set_item("final_rotation_rad", f.final_rotation)?;
    d.set_item("max_rotation_rad", f.max_rotation)?;
    d.set_item("clearance_m", f.clearance)?;
    d.set_item("clearance_distance_m", f.clearance_distance)?;
    d.set_item("clearance_time", f.clearance_time)?;
    let names = &robot.geometry.names;
    d.set_item(
        "clearance_pair",
        f.clearance_pair
            .map(|(a, b)| (names[a].clone(), names[b].clone())),
    )?;
    d.set_item("torque", f.torque)?;
    d.set_item("torque_ratio", f.torque_ratio)?;
    d.set_item("torque_joint", f.torque_joint)?;
    d.set_item("torque_time", f.torque_time)?;
    d.set_item("task_feasible", f.task_feasible())?;
    d.set_item("violation", f.violation())?;
    Ok(d)
}

/// Checks a planning config (a dict as TOML parses it) against the schema of
/// `fbswarm::config`: unknown keys, types and ranges, each error located. Returns the tables
/// with the fields given, normalised (numbers as floats where the schema has floats); the
/// `robot` table is left to `Robot.from_dict`.
#[pyfunction]
fn _check_config<'py>(py: Python<'py>, data: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let data = super::plain_data(data, &mut Vec::new(), true)?;
    let mut de = pythonize::Depythonizer::from_object(&data);
    let cfg = crate::config::PlanConfig::from_deserializer(&mut de).map_err(to_py_err)?;
    let value = serde_json::to_value(&cfg).map_err(|e| super::invalid("config", e.to_string()))?;
    Ok(pythonize::pythonize(py, &value)?)
}

/// The rotation of a target given as a unit quaternion (4 values, scalar first) or a
/// rotation matrix (9 values, row-major), at `field`.
fn target_rotation(field: &str, v: &[f64]) -> PyResult<nalgebra::Matrix3<f64>> {
    match v.len() {
        4 => rotation_of(field, v),
        9 => {
            if v.iter().any(|x| !x.is_finite()) {
                return Err(super::invalid(field, "needs finite values"));
            }
            let r = nalgebra::Matrix3::from_row_slice(v);
            let off = (r.transpose() * r - nalgebra::Matrix3::identity()).amax();
            if off > 1e-6 || r.determinant() <= 0.0 {
                return Err(super::invalid(
                    field,
                    format!(
                        "must be a rotation matrix (orthonormal with determinant +1); \
                         RᵀR is {off:.1e} from the identity, det R = {:.6}",
                        r.determinant()
                    ),
                ));
            }
            // The nearest rotation, so rounding in the given matrix does not carry on.
            Ok(quat::rotation(&quat::from_rotation(
                &r,
                &Quaternion::identity(),
            )))
        }
        n => Err(super::invalid(
            field,
            format!("needs a unit quaternion (4 values) or a 3×3 rotation matrix, got {n} values"),
        )),
    }
}

/// Inverse kinematics with the base held at its start (base frame = inertial frame): every
/// distinct configuration found that puts the end-effector at (``position``, ``rotation``),
/// nearest to ``near`` first, as (angles, position error m, attitude error rad). When none
/// reaches the pose, the best attempt alone.
#[pyfunction]
#[pyo3(signature = (robot, position, rotation, near=None, seeds=None, seed=0, self_motion=true,
    max_solutions=None))]
#[allow(clippy::too_many_arguments)]
fn _inverse_kinematics<'py>(
    py: Python<'py>,
    robot: &PyRobot,
    position: Vec<f64>,
    rotation: Vec<f64>,
    near: Option<Vec<f64>>,
    seeds: Option<&Bound<'py, PyAny>>,
    seed: u64,
    self_motion: bool,
    max_solutions: Option<&Bound<'py, PyAny>>,
) -> PyResult<Vec<(Bound<'py, PyArray1<f64>>, f64, f64)>> {
    let target = Frame {
        r: target_rotation("target.rotation", &rotation)?,
        p: position_of("target.position", &position)?,
    };
    let n = robot.inner.dof();
    let near = match near {
        Some(v) => v,
        None => {
            let (lo, hi) = (robot.inner.lower_limits(), robot.inner.upper_limits());
            (0..n).map(|i| (lo[i] + hi[i]) / 2.0).collect()
        }
    };
    let mut options = crate::ik::IkOptions {
        seed,
        self_motion,
        ..Default::default()
    };
    if let Some(v) = seeds {
        options.seeds = super::usize_arg("seeds", v, 0, 10_000)?;
    }
    if let Some(v) = max_solutions {
        options.max_solutions = super::usize_arg("max_solutions", v, 1, crate::ik::MAX_SOLUTIONS)?;
    }
    let inner = robot.inner.clone();
    let pool = super::pool()?;
    let sols = super::detached(py, || {
        pool.install(|| crate::ik::solutions(&inner, &target, &near, &options))
    })?
    .map_err(to_py_err)?;
    Ok(sols
        .into_iter()
        .map(|s| {
            (
                s.angles.into_pyarray(py),
                s.position_error,
                s.attitude_error,
            )
        })
        .collect())
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(_check_config, m)?)?;
    m.add_function(wrap_pyfunction!(_inverse_kinematics, m)?)?;
    m.add_function(wrap_pyfunction!(_front_pass, m)?)?;
    m.add("IK_TOLERANCE", crate::ik::IK_TOLERANCE)?;
    m.add("FINAL_STARTS", crate::problem::FINAL_STARTS)?;
    m.add("MAX_LOCAL_ITER", crate::config::MAX_LOCAL_ITER)?;
    // Feasibility tolerances: rate peaks (relative), end-effector position (m), attitude (rad).
    m.add("DEFAULT_SHAPE_TERMS", DEFAULT_SHAPE_TERMS)?;
    m.add("PATH_SHAPE_TERMS", crate::problem::PATH_SHAPE_TERMS)?;
    m.add("RATE_TOLERANCE", crate::local::RATE_TOLERANCE)?;
    m.add(
        "CLEARANCE_TOLERANCE",
        crate::constraints::clearance::CLEARANCE_TOLERANCE,
    )?;
    m.add(
        "TORQUE_TOLERANCE",
        crate::constraints::torque::TORQUE_TOLERANCE,
    )?;
    m.add(
        "DEFAULT_CLEARANCE",
        crate::constraints::clearance::DEFAULT_CLEARANCE,
    )?;
    m.add("POSITION_TOLERANCE", crate::local::POSITION_TOLERANCE)?;
    m.add("ATTITUDE_TOLERANCE", crate::local::ATTITUDE_TOLERANCE)?;
    m.add("ROTATION_TOLERANCE", crate::disturbance::ROTATION_TOLERANCE)?;
    m.add_class::<PyProblem>()
}
