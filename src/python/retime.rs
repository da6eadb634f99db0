//! Bindings of the time-optimal retiming (`crate::retime`): `retime` and `RetimedTrajectory`.
use std::sync::Arc;

use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArrayLikeDyn};
use pyo3::prelude::*;
use pyo3::types::PyTuple;

use super::physics::{evaluate_motion, PyTrajectory};
use super::to_py_err;
use crate::motion::Motion;
use crate::retime::{self as core_retime, Retimed, DEFAULT_POINTS, MAX_POINTS, MIN_POINTS};
use crate::robot::Robot;

/// A plan's path under its minimum-time law within the robot's joint rate limits (made by
/// ``retime``): ``evaluate(t)`` as a trajectory, ``duration``, the grid of the time law and
/// what the check of the limits between grid points found.
#[pyclass(frozen, name = "RetimedTrajectory", module = "fbswarm._core")]
pub struct PyRetimedTrajectory {
    pub robot: Arc<Robot>,
    pub retimed: Retimed,
    path: Py<PyTrajectory>,
}

fn arr<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    v.to_vec().into_pyarray(py)
}

#[pymethods]
impl PyRetimedTrajectory {
    /// θ, θ̇, θ̈ at the times ``t`` (θ̇ = θ'(s) ṡ, θ̈ = θ''(s) ṡ² + θ'(s) s̈): for a 1-D ``t``
    /// each of shape (len(t), n), for a scalar each of shape (n,). At rest outside
    /// [0, duration]. At most 10^7 values per array.
    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        t: super::Arg<PyArrayLikeDyn<'py, f64, AllowTypeChange>>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        evaluate_motion(py, &self.retimed, t.get("t")?)
    }

    /// The duration (s) of the retimed motion.
    #[getter]
    fn duration(&self) -> f64 {
        self.retimed.duration()
    }

    /// The duration (s), as ``Trajectory.tf``.
    #[getter]
    fn tf(&self) -> f64 {
        self.retimed.duration()
    }

    /// The shortest uniform duration of the same path within the limits (``t_f,min``), the
    /// upper bound the retiming improves on.
    #[getter]
    fn tf_min(&self) -> f64 {
        self.retimed.report.uniform_duration
    }

    #[getter]
    fn n(&self) -> usize {
        self.retimed.dof()
    }

    #[getter]
    fn robot(&self) -> super::physics::PyRobot {
        super::physics::PyRobot {
            inner: self.robot.clone(),
        }
    }

    /// The path: the trajectory that was retimed.
    #[getter]
    fn path(&self, py: Python<'_>) -> Py<PyTrajectory> {
        self.path.clone_ref(py)
    }

    #[getter]
    fn theta0<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr(py, &self.retimed.path.theta0)
    }

    /// θ at the end.
    #[getter]
    fn thetaf<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.retimed.path.final_angles().into_pyarray(py)
    }

    /// The grid points s_k of the path parameter (0 to 1).
    #[getter]
    fn grid<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr(py, self.retimed.law.grid())
    }

    /// The times t_k (s) at which the motion passes the grid points.
    #[getter]
    fn times<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr(py, self.retimed.law.times())
    }

    /// The path speed ṡ (1/s) at the grid points.
    #[getter]
    fn sdot<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let v: Vec<f64> = self
            .retimed
            .law
            .sdot_squared()
            .iter()
            .map(|x| x.sqrt())
            .collect();
        v.into_pyarray(py)
    }

    /// The joint velocity limits (rad/s) the law keeps.
    #[getter]
    fn max_velocity<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr(py, &self.retimed.limits.velocity)
    }

    /// The joint acceleration limits (rad/s²) the law keeps.
    #[getter]
    fn max_acceleration<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr(py, &self.retimed.limits.acceleration)
    }

    /// The joint torque limits (N·m) the law keeps, inf where none (all inf for a law within
    /// the rate limits alone).
    #[getter]
    fn max_torque<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr(py, &self.retimed.limits.torque)
    }

    /// Whether the law keeps torque limits.
    #[getter]
    fn torque_limited(&self) -> bool {
        self.retimed.limits.has_torque()
    }

    /// Peaks of |τ_j| (N·m) on the check of the limits (0 for a law within the rate limits
    /// alone; ``Rollout.torques`` gives them along any motion).
    #[getter]
    fn peak_torque<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr(py, &self.retimed.report.peak_torque)
    }

    /// Peaks of |θ̇_j| (rad/s) on the check of the limits (at least ``RETIME_CHECK_PARTS``
    /// parts of the path, each interpolated by cubic Hermite polynomials).
    #[getter]
    fn peak_velocity<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr(py, &self.retimed.report.peak_velocity)
    }

    /// Peaks of |θ̈_j| (rad/s²) on the check of the limits.
    #[getter]
    fn peak_acceleration<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr(py, &self.retimed.report.peak_acceleration)
    }

    /// The largest relative excess over a rate limit on the check (0 when none).
    #[getter]
    fn max_excess(&self) -> f64 {
        self.retimed.report.max_excess
    }

    /// The largest ratio |θ̇_j|/θ̇max_j or |θ̈_j|/θ̈max_j on the check (1 where a limit binds).
    #[getter]
    fn max_ratio(&self) -> f64 {
        self.retimed.report.max_ratio
    }

    /// The law taken: ``"topp-ra"`` (the reachability analysis on the grid), or ``"uniform"``
    /// (the plan's own timing at ``tf_min``) when the grid's TOPP-RA law is not faster.
    #[getter]
    fn law(&self) -> &'static str {
        self.retimed.report.kind.name()
    }

    /// Passes of local tightening that kept the limits between grid points.
    #[getter]
    fn repairs(&self) -> usize {
        self.retimed.report.repairs
    }

    /// The factor the law was stretched by in time after the tightening (1: none).
    #[getter]
    fn stretch(&self) -> f64 {
        self.retimed.report.stretch
    }

    /// Points of the check of the limits.
    #[getter]
    fn check_samples(&self) -> usize {
        self.retimed.report.check_samples
    }

    /// Largest |θ̇_i| and |θ̈_i| over [0, duration], sampled at ``samples`` + 1 evenly spaced
    /// times (default 1000).
    #[pyo3(signature = (samples=None))]
    fn peak_rates<'py>(
        &self,
        py: Python<'py>,
        samples: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>)> {
        let samples = match samples {
            None => 1000,
            Some(s) => super::usize_arg("samples", s, 1, 10_000_000)?,
        };
        let r = &self.retimed;
        let (v, a) = super::detached(py, || {
            let n = r.dof();
            let (mut q, mut dq, mut ddq) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            let (mut v, mut a) = (vec![0.0f64; n], vec![0.0f64; n]);
            let tf = r.duration();
            for k in 0..=samples {
                let t = if k == samples {
                    tf
                } else {
                    tf * k as f64 / samples as f64
                };
                r.evaluate(t, &mut q, &mut dq, &mut ddq);
                for i in 0..n {
                    v[i] = v[i].max(dq[i].abs());
                    a[i] = a[i].max(ddq[i].abs());
                }
            }
            (v, a)
        })?;
        Ok((v.into_pyarray(py), a.into_pyarray(py)))
    }

    /// Pickles as ``retime(path, grid=len(grid))``, which rebuilds it exactly.
    fn __reduce__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let f = py.import("fbswarm._core")?.getattr("retime")?;
        let args = (self.path.clone_ref(py), self.retimed.law.grid().len()).into_pyobject(py)?;
        Ok((f, args))
    }

    fn __repr__(&self) -> String {
        format!(
            "RetimedTrajectory(n={}, duration={:.6} s, tf_min={:.6} s, grid={}, law={}, max_excess={:.1e})",
            self.retimed.dof(),
            self.retimed.duration(),
            self.tf_min(),
            self.retimed.law.grid().len(),
            self.retimed.report.kind.name(),
            self.retimed.report.max_excess
        )
    }
}

/// The minimum-time law of ``traj``'s path under its robot's joint velocity and acceleration
/// limits (all finite) and, with ``torque`` (default: whether the robot has torque limits),
/// its joint torque limits (the free-floating torques, ``joint_torques``), by TOPP-RA's
/// reachability analysis on ``grid`` uniform points of the path parameter (default 1000), with
/// the limits kept between grid points. The base motion is the same as the uniform
/// trajectory's: it depends on the path only.
#[pyfunction]
#[pyo3(signature = (traj, grid=None, torque=None))]
fn retime(
    py: Python<'_>,
    traj: &Bound<'_, PyAny>,
    grid: Option<&Bound<'_, PyAny>>,
    torque: Option<super::Arg<bool>>,
) -> PyResult<PyRetimedTrajectory> {
    // An FbswarmError at traj, not pyo3's TypeError (also for a pickle whose path was
    // tampered with: it rebuilds through here).
    let traj = traj.cast::<PyTrajectory>().map_err(|_| {
        let got = traj
            .get_type()
            .name()
            .map(|n| n.to_string())
            .unwrap_or_else(|_| "?".into());
        super::invalid("traj", format!("expected a Trajectory, got {got}"))
    })?;
    let points = match grid {
        None => DEFAULT_POINTS,
        Some(g) => super::usize_arg("grid", g, MIN_POINTS, MAX_POINTS)?,
    };
    let t = traj.get();
    let robot = t.robot.clone();
    let torque = match torque {
        Some(b) => b.get("torque")?,
        None => robot.has_torque_limits(),
    };
    let retimed = super::detached(py, || {
        core_retime::retime(&robot, &t.traj, Some(points), torque)
    })?
    .map_err(to_py_err)?;
    Ok(PyRetimedTrajectory {
        robot,
        retimed,
        path: traj.clone().unbind(),
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyRetimedTrajectory>()?;
    m.add_function(wrap_pyfunction!(retime, m)?)?;
    m.add("RETIME_GRID", DEFAULT_POINTS)?;
    m.add("RETIME_MIN_GRID", MIN_POINTS)?;
    m.add("RETIME_MAX_GRID", MAX_POINTS)?;
    m.add("RETIME_CHECK_PARTS", core_retime::CHECK_PARTS)?;
    Ok(())
}
