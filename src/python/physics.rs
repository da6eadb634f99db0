//! Bindings of the robot model, kinematics, momentum map, trajectories and rollouts.
use std::sync::Arc;

use nalgebra::{Quaternion, Vector3};
use numpy::{
    AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLikeDyn, PyArrayMethods,
    PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::PyTuple;

use super::to_py_err;
use crate::error::Error;
use crate::kinematics::Kinematics;
use crate::momentum;
use crate::motion::Motion;
use crate::problem::MAX_STEPS;
use crate::quat;
use crate::robot::{Frame, Robot, RobotSpec};
use crate::rollout::{self as core_rollout, Integrator, Record, DEFAULT_STEPS};
use crate::trajectory::Trajectory;

/// A flat row-major buffer as a (rows, cols) numpy array.
pub(crate) fn array2<'py>(
    py: Python<'py>,
    data: Vec<f64>,
    cols: usize,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let rows = if cols == 0 { 0 } else { data.len() / cols };
    data.into_pyarray(py).reshape([rows, cols])
}

/// Values per array of `Trajectory.evaluate` at most (80 MB).
const MAX_EVALUATE_VALUES: usize = 10_000_000;

/// A free-floating robot: a serial chain of revolute joints on an uncontrolled base.
///
/// Build it with ``Robot.default()``, ``Robot.from_dict(d)`` or ``Robot.load(path)``; every
/// field is validated and a ``ValueError`` names the first bad one.
#[pyclass(frozen, name = "Robot", module = "fbswarm._core")]
pub struct PyRobot {
    pub inner: Arc<Robot>,
}

impl super::Expected for PyRef<'_, PyRobot> {
    const WHAT: &'static str = "a Robot";
}
impl super::Expected for PyRef<'_, PyTrajectory> {
    const WHAT: &'static str = "a Trajectory (a JointTrajectory or PaperTrajectory)";
}

/// The rotation of a unit quaternion (scalar first) given by the user as `field`.
pub(crate) fn rotation_of(field: &str, q: &[f64]) -> PyResult<nalgebra::Matrix3<f64>> {
    if q.len() != 4 || q.iter().any(|x| !x.is_finite()) {
        return Err(to_py_err(Error::invalid(
            field,
            "needs 4 finite values (scalar first)",
        )));
    }
    let qq = Quaternion::new(q[0], q[1], q[2], q[3]);
    let nrm = quat::norm(&qq);
    if (nrm - 1.0).abs() > 1e-6 {
        return Err(to_py_err(Error::invalid(
            field,
            format!("must have unit norm, has {nrm}"),
        )));
    }
    Ok(quat::rotation(&(qq / nrm)))
}

/// A position given by the user as `field`.
pub(crate) fn position_of(field: &str, p: &[f64]) -> PyResult<Vector3<f64>> {
    if p.len() != 3 || p.iter().any(|x| !x.is_finite()) {
        return Err(to_py_err(Error::invalid(field, "needs 3 finite values")));
    }
    // As the robot's own lengths: the physics stays finite within them.
    crate::robot::check_bounded(field, p, crate::robot::MAX_LENGTH, "m").map_err(to_py_err)?;
    Ok(Vector3::new(p[0], p[1], p[2]))
}

fn base_frame(quat_in: Option<super::Vector>, pos: Option<super::Vector>) -> PyResult<Frame> {
    let mut f = Frame::identity();
    if let Some(q) = quat_in {
        f.r = rotation_of("base_quat", &q.get("base_quat")?)?;
    }
    if let Some(p) = pos {
        f.p = position_of("base_pos", &p.get("base_pos")?)?;
    }
    Ok(f)
}

/// Joint angles (`theta…`, rad) or rates (`dtheta`, rad/s) given to the physics: one per
/// joint, finite and within the ranges the physics stays finite in (as the robot's own).
pub(crate) fn check_theta(robot: &Robot, name: &str, v: &[f64]) -> PyResult<()> {
    let (max, unit) = if name.starts_with("dtheta") {
        (crate::robot::MAX_RATE, "rad/s")
    } else {
        (crate::robot::MAX_ANGLE, "rad")
    };
    check_theta_count(robot, name, v)?;
    if let Some(i) = v.iter().position(|x| x.abs() > max) {
        return Err(to_py_err(Error::invalid(
            format!("{name}[{i}]"),
            format!(
                "must be at most {max:e} {unit} in magnitude, got {:e}",
                v[i]
            ),
        )));
    }
    Ok(())
}

fn check_theta_count(robot: &Robot, name: &str, v: &[f64]) -> PyResult<()> {
    if v.len() != robot.dof() {
        return Err(to_py_err(Error::invalid(
            name,
            format!(
                "needs {} values (one per joint), got {}",
                robot.dof(),
                v.len()
            ),
        )));
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(to_py_err(Error::invalid(
            format!("{name}[{i}]"),
            "must be finite",
        )));
    }
    Ok(())
}

/// A Python value of a serde type; errors name `field` and the path inside it.
fn from_py<T: serde::de::DeserializeOwned>(field: &str, v: &Bound<'_, PyAny>) -> PyResult<T> {
    let v = super::plain_data(v, &mut crate::error::Loc::parse(field).0, false)?;
    let mut de = pythonize::Depythonizer::from_object(&v);
    serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let path = e.path().to_string();
        let at = if path == "." {
            field.to_string()
        } else {
            format!("{field}.{path}")
        };
        to_py_err(Error::invalid(at, e.into_inner().to_string()))
    })
}

/// One rate limit for all joints or one per joint.
fn rates(field: &str, v: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    if let Ok(x) = v.extract::<f64>() {
        return Ok(vec![x]);
    }
    from_py(field, v)
}

#[pymethods]
impl PyRobot {
    /// The default robot: the paper's Table 1 read as standard DH (α = −π/2, π/2, …, 0; the
    /// paper's own values), with fbswarm's choice of lengths d = (0.6, 0, 1.5, 0, 1.5, 0, 0.5) m,
    /// masses, inertias, base (1.5 m cube, 400 kg), mount, tool and limits (the paper gives none).
    #[staticmethod]
    fn default() -> Self {
        PyRobot {
            inner: Arc::new(Robot::default_robot()),
        }
    }

    /// Builds a robot from a dict of the documented schema.
    #[staticmethod]
    fn from_dict(d: &Bound<'_, PyAny>) -> PyResult<Self> {
        let d = super::plain_data(d, &mut Vec::new(), false)?;
        let mut de = pythonize::Depythonizer::from_object(&d);
        let spec: RobotSpec = serde_path_to_error::deserialize(&mut de)
            .map_err(|e| to_py_err(crate::robot::schema_error(e)))?;
        Ok(PyRobot {
            inner: Arc::new(Robot::new(spec).map_err(to_py_err)?),
        })
    }

    /// Reads a robot from a ``.json`` or ``.toml`` file.
    #[staticmethod]
    fn load(path: super::FsPath) -> PyResult<Self> {
        let path = path.get("path")?;
        let robot = Robot::load(&path).map_err(to_py_err)?;
        Ok(PyRobot {
            inner: Arc::new(robot),
        })
    }

    /// Imports a URDF file's chain from ``base_link`` (the root when None) to ``tip_link``
    /// (the only leaf when None). ``base`` ({mass, inertia}) replaces the base body's mass
    /// properties; ``max_velocity``, ``max_acceleration`` and ``max_torque`` (N·m) are one
    /// value or one per moving joint (default: the file's ``<limit velocity>``,
    /// ``<limit acceleration>`` (URDF 1.2) and ``<limit effort>``, else none); ``limits`` maps joint names to [min, max] (rad) and is required for
    /// continuous joints and joints without a ``<limit>``. ``<collision>`` elements become
    /// the links' shapes (a ``<mesh>`` by its convex hull); ``missing_meshes="skip"`` imports
    /// without the mesh files that are not found (a warning names the links left without a
    /// shape), where the default ``"error"`` refuses the file.
    ///
    /// Defaults that change the physics are ``fbswarm.FbswarmWarning`` warnings: a base body
    /// lighter than the arm (``base`` not given), joints without a velocity, an
    /// acceleration or a torque limit.
    #[staticmethod]
    #[pyo3(signature = (path, base_link=None, tip_link=None, base=None, max_velocity=None, max_acceleration=None, max_torque=None, limits=None, missing_meshes=super::Arg::of("error".to_string())),
        text_signature = "(path, base_link=None, tip_link=None, base=None, max_velocity=None, max_acceleration=None, max_torque=None, limits=None, missing_meshes='error')")]
    #[allow(clippy::too_many_arguments)]
    fn from_urdf(
        py: Python<'_>,
        path: super::FsPath,
        base_link: Option<super::Arg<String>>,
        tip_link: Option<super::Arg<String>>,
        base: Option<&Bound<'_, PyAny>>,
        max_velocity: Option<&Bound<'_, PyAny>>,
        max_acceleration: Option<&Bound<'_, PyAny>>,
        max_torque: Option<&Bound<'_, PyAny>>,
        limits: Option<&Bound<'_, PyAny>>,
        missing_meshes: super::Arg<String>,
    ) -> PyResult<Self> {
        let path = path.get("path")?;
        let missing_meshes =
            crate::urdf::MissingMeshes::parse(&missing_meshes.get("missing_meshes")?)
                .map_err(to_py_err)?;
        let options = crate::urdf::UrdfOptions {
            base_link: base_link.map(|b| b.get("base_link")).transpose()?,
            tip_link: tip_link.map(|t| t.get("tip_link")).transpose()?,
            base: base.map(|b| from_py("base", b)).transpose()?,
            max_velocity: max_velocity.map(|v| rates("max_velocity", v)).transpose()?,
            max_acceleration: max_acceleration
                .map(|v| rates("max_acceleration", v))
                .transpose()?,
            max_torque: max_torque.map(|v| rates("max_torque", v)).transpose()?,
            limits: limits
                .map(|l| from_py("limits", l))
                .transpose()?
                .unwrap_or_default(),
            mesh_dir: None,
            missing_meshes,
        };
        check_urdf_text(&path).map_err(to_py_err)?;
        let imported = crate::urdf::import_urdf(&path, &options).map_err(to_py_err)?;
        let file = path.display().to_string();
        for w in &imported.warnings {
            super::warn(py, &w.loc, &w.message, Some(&file))?;
        }
        Ok(PyRobot {
            inner: Arc::new(imported.robot),
        })
    }

    /// Writes the robot to a ``.json`` or ``.toml`` file (atomically).
    fn save(&self, path: super::FsPath) -> PyResult<()> {
        self.inner.save(&path.get("path")?).map_err(to_py_err)
    }

    /// The description as a JSON-serialisable dict; ``Robot.from_dict(r.to_dict())`` gives
    /// the same robot. Keys at their default values are left out.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        // Through serde_json so that fixed-size arrays come out as lists, as JSON has them.
        let value = serde_json::to_value(self.inner.spec())
            .map_err(|e| super::invalid("robot", e.to_string()))?;
        Ok(pythonize::pythonize(py, &value)?)
    }

    /// The same robot in the general form (``convention = "general"``): every joint as an
    /// ``origin`` and an ``axis``, link mass properties and the tool in those joint frames.
    /// Denavit–Hartenberg descriptions are converted; a general one is returned as it is.
    fn to_general(&self) -> Self {
        PyRobot {
            inner: Arc::new(self.inner.to_general()),
        }
    }

    /// Pickling: ``Robot.from_dict(self.to_dict())``, so a robot can be sent to other processes.
    fn __reduce__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyAny>,))> {
        let from_dict = py.get_type::<PyRobot>().getattr("from_dict")?;
        Ok((from_dict, (self.to_dict(py)?,)))
    }

    #[getter]
    fn name(&self) -> String {
        self.inner.spec().name.clone()
    }

    /// Number of joints.
    #[getter]
    fn n(&self) -> usize {
        self.inner.dof()
    }

    /// The bodies' names: ``base``, then each link's.
    #[getter]
    fn body_names(&self) -> Vec<String> {
        self.inner.geometry.names.clone()
    }

    /// Whether any body has a collision shape.
    #[getter]
    fn has_geometry(&self) -> bool {
        !self.inner.geometry.is_empty()
    }

    /// The pairs of bodies whose distance is checked (by name): every two with shapes,
    /// except those that meet at a joint and the description's ``allowed_pairs``.
    #[getter]
    fn checked_pairs(&self) -> Vec<(String, String)> {
        let g = &self.inner.geometry;
        g.pairs
            .iter()
            .map(|&(a, b)| (g.names[a].clone(), g.names[b].clone()))
            .collect()
    }

    #[getter]
    fn convention(&self) -> &'static str {
        self.inner.spec().convention.name()
    }

    #[getter]
    fn total_mass(&self) -> f64 {
        self.inner.total_mass
    }

    #[getter]
    fn lower_limits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.lower_limits().into_pyarray(py)
    }

    #[getter]
    fn upper_limits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.upper_limits().into_pyarray(py)
    }

    #[getter]
    fn max_velocity<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.max_velocity().into_pyarray(py)
    }

    #[getter]
    fn max_acceleration<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.max_acceleration().into_pyarray(py)
    }

    /// The joints' torque limits (N·m), inf where none.
    #[getter]
    fn max_torque<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.max_torque().into_pyarray(py)
    }

    /// The same robot with torque limits ``max_torque`` (N·m): one value or one per joint,
    /// inf for none.
    fn with_max_torque(&self, max_torque: &Bound<'_, PyAny>) -> PyResult<Self> {
        let limits = rates("max_torque", max_torque)?;
        Ok(PyRobot {
            inner: Arc::new(self.inner.with_max_torque(&limits).map_err(to_py_err)?),
        })
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        match other.cast::<PyRobot>() {
            Ok(o) => o.get().inner.spec() == self.inner.spec(),
            Err(_) => false,
        }
    }

    fn __repr__(&self) -> String {
        let s = self.inner.spec();
        format!(
            "Robot(name={:?}, n={}, convention={:?}, total_mass={:.3} kg)",
            s.name,
            self.inner.dof(),
            self.convention(),
            self.inner.total_mass
        )
    }
}

/// Forward kinematics at one configuration (inertial frame).
#[pyclass(frozen, name = "Kinematics", module = "fbswarm._core")]
pub struct PyKinematics {
    kin: Kinematics,
}

fn frame4(f: &Frame) -> [[f64; 4]; 4] {
    let mut m = [[0.0; 4]; 4];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = f.r[(i, j)];
        }
        m[i][3] = f.p[i];
    }
    m[3][3] = 1.0;
    m
}

#[pymethods]
impl PyKinematics {
    /// Homogeneous transforms of frames {0} (the mount) to {n}, shape (n + 1, 4, 4).
    #[getter]
    fn frames<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let rows: Vec<f64> = self
            .kin
            .frames
            .iter()
            .flat_map(|f| frame4(f).concat())
            .collect();
        Ok(rows
            .into_pyarray(py)
            .reshape([self.kin.frames.len(), 4, 4])?
            .into_any())
    }

    /// CoMs of the base (row 0) and the links, shape (n + 1, 3).
    #[getter]
    fn com<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        array2(
            py,
            self.kin.coms.iter().flat_map(|c| [c.x, c.y, c.z]).collect(),
            3,
        )
    }

    /// Joint axes (unit vectors), shape (n, 3).
    #[getter]
    fn axes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        array2(
            py,
            self.kin.axes.iter().flat_map(|c| [c.x, c.y, c.z]).collect(),
            3,
        )
    }

    /// A point on each joint axis, shape (n, 3).
    #[getter]
    fn axis_points<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        array2(
            py,
            self.kin
                .axis_points
                .iter()
                .flat_map(|c| [c.x, c.y, c.z])
                .collect(),
            3,
        )
    }

    /// End-effector transform, (4, 4).
    #[getter]
    fn ee_frame<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(frame4(&self.kin.end_effector)
            .concat()
            .into_pyarray(py)
            .reshape([4, 4])?
            .into_any())
    }

    #[getter]
    fn ee_pos<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.kin.end_effector.p.as_slice().to_vec().into_pyarray(py)
    }

    /// End-effector attitude quaternion, scalar first.
    #[getter]
    fn ee_quat<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let q = quat::from_rotation(&self.kin.end_effector.r, &Quaternion::identity());
        quat::to_array(&q).to_vec().into_pyarray(py)
    }

    #[getter]
    fn system_com<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.kin.system_com.as_slice().to_vec().into_pyarray(py)
    }
}

/// Frames, CoMs and end-effector pose at configuration ``theta``, with the base CoM at
/// ``base_pos`` and base attitude ``base_quat`` (scalar first); identity and origin by default.
#[pyfunction]
#[pyo3(signature = (robot, theta, base_quat=None, base_pos=None))]
fn kinematics(
    robot: super::Arg<PyRef<'_, PyRobot>>,
    theta: super::Vector,
    base_quat: Option<super::Vector>,
    base_pos: Option<super::Vector>,
) -> PyResult<PyKinematics> {
    let robot = robot.get("robot")?;
    let q = theta.get("theta")?;
    check_theta(&robot.inner, "theta", &q)?;
    let base = base_frame(base_quat, base_pos)?;
    Ok(PyKinematics {
        kin: Kinematics::compute(&robot.inner, &q, &base),
    })
}

/// Eq 9: the base twist [v0; ω0] (6 values, v0 of the base CoM) that keeps the system's
/// momentum zero, in the inertial frame for base attitude ``base_quat`` (identity by default).
#[pyfunction]
#[pyo3(signature = (robot, theta, dtheta, base_quat=None))]
fn base_twist<'py>(
    py: Python<'py>,
    robot: super::Arg<PyRef<'py, PyRobot>>,
    theta: super::Vector,
    dtheta: super::Vector,
    base_quat: Option<super::Vector>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let robot = robot.get("robot")?;
    let (q, dq) = (theta.get("theta")?, dtheta.get("dtheta")?);
    check_theta(&robot.inner, "theta", &q)?;
    check_theta(&robot.inner, "dtheta", &dq)?;
    let base = base_frame(base_quat, None)?;
    let tw = momentum::base_velocity(&robot.inner, &q, &dq);
    let (v, w) = (base.r * tw.v, base.r * tw.w);
    Ok(vec![v.x, v.y, v.z, w.x, w.y, w.z].into_pyarray(py))
}

/// The joint torques (N·m) of the free-floating system for the joint states (θ, θ̇, θ̈):
/// the base free, no external force and zero momentum (``fbswarm::dynamics``). One state
/// (three arrays of n values) gives n torques; arrays of states (m, n) give (m, n).
#[pyfunction]
#[pyo3(signature = (robot, theta, dtheta, ddtheta))]
fn joint_torques<'py>(
    py: Python<'py>,
    robot: super::Arg<PyRef<'py, PyRobot>>,
    theta: super::Arg<PyArrayLikeDyn<'py, f64, AllowTypeChange>>,
    dtheta: super::Arg<PyArrayLikeDyn<'py, f64, AllowTypeChange>>,
    ddtheta: super::Arg<PyArrayLikeDyn<'py, f64, AllowTypeChange>>,
) -> PyResult<Bound<'py, PyAny>> {
    let robot = robot.get("robot")?;
    let n = robot.inner.dof();
    let mut states = Vec::with_capacity(3);
    for (name, a) in [("theta", theta), ("dtheta", dtheta), ("ddtheta", ddtheta)] {
        let a = a.get(name)?;
        let shape = a.shape().to_vec();
        if !(shape.len() == 1 || shape.len() == 2) || shape.last() != Some(&n) {
            return Err(super::invalid(
                name,
                format!("needs n = {n} values or an (m, {n}) array of states, got shape {shape:?}"),
            ));
        }
        states.push((
            name,
            shape,
            a.as_array().iter().copied().collect::<Vec<f64>>(),
        ));
    }
    if states[1].1 != states[0].1 || states[2].1 != states[0].1 {
        return Err(super::invalid(
            "dtheta",
            format!(
                "theta, dtheta and ddtheta need the same shape, got {:?}, {:?} and {:?}",
                states[0].1, states[1].1, states[2].1
            ),
        ));
    }
    let one = states[0].1.len() == 1;
    for (name, _, v) in &states {
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(super::invalid(
                if one {
                    format!("{name}[{i}]")
                } else {
                    format!("{name}[{}][{}]", i / n, i % n)
                },
                "must be finite",
            ));
        }
    }
    let (q, dq, ddq) = (&states[0].2, &states[1].2, &states[2].2);
    let inner = robot.inner.clone();
    let tau = super::detached(py, || {
        let mut out = Vec::with_capacity(q.len());
        for ((a, b), c) in q
            .chunks_exact(n)
            .zip(dq.chunks_exact(n))
            .zip(ddq.chunks_exact(n))
        {
            out.extend(crate::dynamics::joint_torques(&inner, a, b, c));
        }
        out
    })?;
    if one {
        Ok(tau.into_pyarray(py).into_any())
    } else {
        Ok(array2(py, tau, n)?.into_any())
    }
}

/// The base acceleration (6 values, base frame: the base CoM's linear acceleration a0, then
/// the angular acceleration α0) that keeps the momentum zero while the joints move with
/// (θ, θ̇, θ̈): the time derivative of ``base_twist``'s condition.
#[pyfunction]
#[pyo3(signature = (robot, theta, dtheta, ddtheta))]
fn base_acceleration<'py>(
    py: Python<'py>,
    robot: super::Arg<PyRef<'py, PyRobot>>,
    theta: super::Vector,
    dtheta: super::Vector,
    ddtheta: super::Vector,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let robot = robot.get("robot")?;
    let (q, dq, ddq) = (
        theta.get("theta")?,
        dtheta.get("dtheta")?,
        ddtheta.get("ddtheta")?,
    );
    check_theta(&robot.inner, "theta", &q)?;
    check_theta(&robot.inner, "dtheta", &dq)?;
    check_theta_count(&robot.inner, "ddtheta", &ddq)?;
    let d = crate::dynamics::solve(&robot.inner, &q, &dq, &ddq);
    let (a, w) = (d.base_acceleration, d.base_angular_acceleration);
    Ok(vec![a.x, a.y, a.z, w.x, w.y, w.z].into_pyarray(py))
}

/// Eq 10: the generalized Jacobian J* (6 × n) with [v_e; ω_e] = J* θ̇, in the inertial frame
/// for base attitude ``base_quat`` (identity by default).
#[pyfunction]
#[pyo3(signature = (robot, theta, base_quat=None))]
fn generalized_jacobian<'py>(
    py: Python<'py>,
    robot: super::Arg<PyRef<'py, PyRobot>>,
    theta: super::Vector,
    base_quat: Option<super::Vector>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let robot = robot.get("robot")?;
    let q = theta.get("theta")?;
    check_theta(&robot.inner, "theta", &q)?;
    let base = base_frame(base_quat, None)?;
    let j = momentum::generalized_jacobian(&robot.inner, &q, &base);
    let n = robot.inner.dof();
    let rows: Vec<f64> = (0..6)
        .flat_map(|r| (0..n).map(move |c| (r, c)))
        .map(|(r, c)| j[(r, c)])
        .collect();
    array2(py, rows, n)
}

/// Shape coefficients as (row-major n × K, K); None gives `default_k` zero columns.
fn coeff_matrix(
    n: usize,
    coeffs: Option<super::Arg<PyArrayLikeDyn<'_, f64, AllowTypeChange>>>,
    default_k: usize,
) -> PyResult<(Vec<f64>, usize)> {
    match coeffs.map(|c| c.get("coeffs")).transpose()? {
        None => Ok((vec![0.0; n * default_k], default_k)),
        Some(c) => {
            let shape = c.shape().to_vec();
            let flat: Vec<f64> = c.as_array().iter().copied().collect();
            match shape.as_slice() {
                [rows] if *rows == n => Ok((flat, 1)),
                [rows, k] if *rows == n => Ok((flat, *k)),
                _ => Err(to_py_err(Error::invalid(
                    "coeffs",
                    format!("needs shape ({n}, K) or ({n},), got {shape:?}"),
                ))),
            }
        }
    }
}

/// θ, θ̇, θ̈ of any motion at the times ``t`` (a number or a 1-D array), as ``evaluate``.
pub(crate) fn evaluate_motion<'py, M: Motion + ?Sized>(
    py: Python<'py>,
    motion: &M,
    t: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>)> {
    let scalar = match t.ndim() {
        0 => true,
        1 => false,
        d => {
            return Err(super::invalid(
                "t",
                format!("expected a number or a 1-D array of times, got {d} dimensions"),
            ))
        }
    };
    let n = motion.dof();
    if t.len().saturating_mul(n) > MAX_EVALUATE_VALUES {
        return Err(super::invalid(
            "t",
            format!(
                "{} times of {n} joints give more than {MAX_EVALUATE_VALUES} values per array",
                t.len()
            ),
        ));
    }
    let ts: Vec<f64> = t.as_array().iter().copied().collect();
    if let Some(i) = ts.iter().position(|x| !x.is_finite()) {
        let loc = if scalar {
            "t".to_string()
        } else {
            format!("t[{i}]")
        };
        return Err(to_py_err(Error::invalid(loc, "must be finite")));
    }
    let (q, dq, ddq) = super::detached(py, || {
        let mut out = (
            vec![0.0; ts.len() * n],
            vec![0.0; ts.len() * n],
            vec![0.0; ts.len() * n],
        );
        for (i, &ti) in ts.iter().enumerate() {
            let r = i * n..(i + 1) * n;
            motion.evaluate(
                ti,
                &mut out.0[r.clone()],
                &mut out.1[r.clone()],
                &mut out.2[r],
            );
        }
        out
    })?;
    if scalar {
        let one = |v: Vec<f64>| v.into_pyarray(py).into_any();
        return Ok((one(q), one(dq), one(ddq)));
    }
    let two = |v: Vec<f64>| array2(py, v, n).map(|a| a.into_any());
    Ok((two(q)?, two(dq)?, two(ddq)?))
}

/// A joint trajectory of one of the sine-polynomial families.
#[pyclass(frozen, subclass, name = "Trajectory", module = "fbswarm._core")]
pub struct PyTrajectory {
    pub robot: Arc<Robot>,
    pub traj: Trajectory,
}

#[pymethods]
impl PyTrajectory {
    /// θ, θ̇, θ̈ at the times ``t``: for a 1-D ``t`` each of shape (len(t), n), for a scalar
    /// each of shape (n,). Before 0 the trajectory holds θ0 and after t_f its final angles, at
    /// rest. At most 10^7 values per array.
    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        t: super::Arg<PyArrayLikeDyn<'py, f64, AllowTypeChange>>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        evaluate_motion(py, &self.traj, t.get("t")?)
    }

    #[getter]
    fn tf(&self) -> f64 {
        self.traj.tf
    }

    #[getter]
    fn n(&self) -> usize {
        self.traj.dof()
    }

    #[getter]
    fn theta0<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.traj.theta0.clone().into_pyarray(py)
    }

    /// θ(t_f).
    #[getter]
    fn thetaf<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.traj.final_angles().into_pyarray(py)
    }

    /// Pickles as its constructor call: ``JointTrajectory(robot, theta0, thetaf, coeffs, tf,
    /// segments)``
    /// or ``PaperTrajectory(robot, theta0, beta, tf, coeffs)``, which rebuild it exactly.
    fn __reduce__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let robot = PyRobot {
            inner: self.robot.clone(),
        };
        let theta0 = self.traj.theta0.clone().into_pyarray(py);
        let coeffs = self.coeffs(py)?;
        Ok(match &self.traj.family {
            crate::trajectory::Family::Joint { thetaf } => (
                py.get_type::<PyJointTrajectory>().into_any(),
                (
                    robot,
                    theta0,
                    thetaf.clone().into_pyarray(py),
                    coeffs,
                    self.traj.tf,
                    self.traj.shape.segments(),
                )
                    .into_pyobject(py)?,
            ),
            crate::trajectory::Family::Paper { beta } => {
                let coeffs = if self.traj.k == 0 {
                    py.None().into_bound(py)
                } else {
                    coeffs.into_any()
                };
                (
                    py.get_type::<PyPaperTrajectory>().into_any(),
                    (
                        robot,
                        theta0,
                        beta.clone().into_pyarray(py),
                        self.traj.tf,
                        coeffs,
                    )
                        .into_pyobject(py)?,
                )
            }
        })
    }

    /// Shape coefficients c, (n, K).
    #[getter]
    fn coeffs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.traj.dof();
        let k = self.traj.k;
        self.traj.coeffs.clone().into_pyarray(py).reshape([n, k])
    }

    /// Largest |θ̇_i| and |θ̈_i| over [0, t_f], sampled at ``samples`` + 1 times (default
    /// 1000).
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
        let (v, a) = super::detached(py, || self.traj.peak_rates(samples))?;
        Ok((v.into_pyarray(py), a.into_pyarray(py)))
    }
}

/// Eq 20–24: the paper's family θ_i = α_i1 sin(β_i0 + β_i5 t_f⁵/6 · s(t/t_f)) + α_i2, one
/// β_i5 (rad/s⁵) per joint. The final angles follow from β. Optional ``coeffs`` (n, K) add
/// the shape terms of the joint family (they leave the end points alone).
#[pyclass(frozen, extends = PyTrajectory, name = "PaperTrajectory", module = "fbswarm._core")]
pub struct PyPaperTrajectory;

#[pymethods]
impl PyPaperTrajectory {
    #[new]
    #[pyo3(signature = (robot, theta0, beta, tf, coeffs=None))]
    fn new(
        robot: super::Arg<PyRef<'_, PyRobot>>,
        theta0: super::Vector,
        beta: super::Vector,
        tf: super::Real,
        coeffs: Option<super::Arg<PyArrayLikeDyn<'_, f64, AllowTypeChange>>>,
    ) -> PyResult<PyClassInitializer<Self>> {
        let robot = robot.get("robot")?;
        let (theta0, beta) = (theta0.get("theta0")?, beta.get("beta")?);
        let tf = tf.get("tf")?;
        let (flat, k) = coeff_matrix(robot.inner.dof(), coeffs, 0)?;
        let traj = Trajectory::paper_shaped(&robot.inner, &theta0, &beta, &flat, k, tf)
            .map_err(to_py_err)?;
        Ok(PyClassInitializer::from(PyTrajectory {
            robot: robot.inner.clone(),
            traj,
        })
        .add_subclass(PyPaperTrajectory))
    }

    #[getter]
    fn beta<'py>(slf: PyRef<'py, Self>, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        match &slf.as_super().traj.family {
            crate::trajectory::Family::Paper { beta } => beta.clone().into_pyarray(py),
            _ => unreachable!("a PaperTrajectory holds the paper family"),
        }
    }
}

/// Point to point: fixed θ0 and θf, u_i = u_i0 + (u_if − u_i0) s(τ) + Σ_k c_ik b_k(τ) with
/// b_k(τ) = 64 τ³(1−τ)³(2τ−1)^{k−1}; ``coeffs`` has shape (n, K) (or (n,) for K = 1). With
/// ``segments`` = M, the spline family: the c_ij multiply the M − 1 quintic B-splines on M
/// uniform segments that vanish to second order at the ends, ``coeffs`` (n, M − 1).
#[pyclass(frozen, extends = PyTrajectory, name = "JointTrajectory", module = "fbswarm._core")]
pub struct PyJointTrajectory;

#[pymethods]
impl PyJointTrajectory {
    #[new]
    #[pyo3(signature = (robot, theta0, thetaf, coeffs=None, tf=super::Real::of(10.0), segments=None),
        text_signature = "(robot, theta0, thetaf, coeffs=None, tf=10.0, segments=None)")]
    fn new(
        robot: super::Arg<PyRef<'_, PyRobot>>,
        theta0: super::Vector,
        thetaf: super::Vector,
        coeffs: Option<super::Arg<PyArrayLikeDyn<'_, f64, AllowTypeChange>>>,
        tf: super::Real,
        segments: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PyClassInitializer<Self>> {
        let robot = robot.get("robot")?;
        let (theta0, thetaf) = (theta0.get("theta0")?, thetaf.get("thetaf")?);
        let tf = tf.get("tf")?;
        let segments = segments
            .map(|m| {
                use crate::trajectory::spline::{MAX_SEGMENTS, MIN_SEGMENTS};
                super::usize_arg("segments", m, MIN_SEGMENTS, MAX_SEGMENTS)
            })
            .transpose()?;
        let traj = match segments {
            // The spline family: coeffs (n, M − 1), zero (the straight path) if not given.
            Some(m) => {
                let (flat, k) = coeff_matrix(robot.inner.dof(), coeffs, m - 1)?;
                if k != m - 1 {
                    return Err(super::invalid(
                        "coeffs",
                        format!("needs shape (n, {}) for {m} segments, got K = {k}", m - 1),
                    ));
                }
                Trajectory::spline(&robot.inner, &theta0, &thetaf, &flat, m, tf)
            }
            None => {
                let (flat, k) = coeff_matrix(robot.inner.dof(), coeffs, 1)?;
                Trajectory::joint(&robot.inner, &theta0, &thetaf, &flat, k, tf)
            }
        }
        .map_err(to_py_err)?;
        Ok(PyClassInitializer::from(PyTrajectory {
            robot: robot.inner.clone(),
            traj,
        })
        .add_subclass(PyJointTrajectory))
    }
}

/// A recorded rollout: time grid and states at every grid point. The arrays are made once,
/// when the rollout is (numpy takes over the recording's buffers), and are read-only: an
/// attribute access costs no copy.
#[pyclass(frozen, name = "Rollout", module = "fbswarm._core")]
pub struct PyRollout {
    arrays: RolloutArrays,
    final_state: crate::rollout::FinalState,
    /// The largest base rotation angle over the recording (rad) and its time (s).
    peak: (f64, f64),
    #[pyo3(get)]
    steps: usize,
    /// Estimated error (rad) of the final base attitude: the angle to a rollout of twice the
    /// steps, scaled by Richardson's factor for the method's order.
    #[pyo3(get)]
    error_estimate: f64,
    #[pyo3(get)]
    method: &'static str,
}

struct RolloutArrays {
    t: Py<PyArray1<f64>>,
    theta: Py<PyArray2<f64>>,
    dtheta: Py<PyArray2<f64>>,
    ddtheta: Py<PyArray2<f64>>,
    base_quat: Py<PyArray2<f64>>,
    base_pos: Py<PyArray2<f64>>,
    com: Py<PyArray2<f64>>,
    ee_pos: Py<PyArray2<f64>>,
    ee_quat: Py<PyArray2<f64>>,
    torques: Py<PyArray2<f64>>,
}

/// `a` made read-only (its buffer is shared by every access).
fn frozen<T>(a: Bound<'_, T>) -> PyResult<Py<T>> {
    a.as_any().getattr("flags")?.setattr("writeable", false)?;
    Ok(a.unbind())
}

impl RolloutArrays {
    fn new(py: Python<'_>, rec: Record) -> PyResult<Self> {
        let n = rec.n;
        Ok(RolloutArrays {
            t: frozen(rec.t.into_pyarray(py))?,
            theta: frozen(array2(py, rec.theta, n)?)?,
            dtheta: frozen(array2(py, rec.dtheta, n)?)?,
            ddtheta: frozen(array2(py, rec.ddtheta, n)?)?,
            base_quat: frozen(array2(py, rec.base_quat, 4)?)?,
            base_pos: frozen(array2(py, rec.base_pos, 3)?)?,
            com: frozen(array2(py, rec.com, 3)?)?,
            ee_pos: frozen(array2(py, rec.ee_pos, 3)?)?,
            ee_quat: frozen(array2(py, rec.ee_quat, 4)?)?,
            torques: frozen(array2(py, rec.torques, n)?)?,
        })
    }
}

#[pymethods]
impl PyRollout {
    #[getter]
    fn t<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.arrays.t.bind(py).clone()
    }
    #[getter]
    fn theta<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.arrays.theta.bind(py).clone()
    }
    #[getter]
    fn dtheta<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.arrays.dtheta.bind(py).clone()
    }
    #[getter]
    fn ddtheta<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.arrays.ddtheta.bind(py).clone()
    }
    /// Base attitude quaternion (scalar first), (steps + 1, 4).
    #[getter]
    fn base_quat<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.arrays.base_quat.bind(py).clone()
    }
    /// Base CoM position, inertial, (steps + 1, 3).
    #[getter]
    fn base_pos<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.arrays.base_pos.bind(py).clone()
    }
    /// System CoM, inertial, (steps + 1, 3): constant up to integration error.
    #[getter]
    fn com<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.arrays.com.bind(py).clone()
    }
    #[getter]
    fn ee_pos<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.arrays.ee_pos.bind(py).clone()
    }
    /// End-effector attitude quaternion (scalar first, sign kept continuous), (steps + 1, 4).
    #[getter]
    fn ee_quat<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.arrays.ee_quat.bind(py).clone()
    }
    /// Joint torques of the free-floating system (N·m), (steps + 1, n): what the motors
    /// deliver, with the base free and the momentum zero (see ``joint_torques``).
    #[getter]
    fn torques<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.arrays.torques.bind(py).clone()
    }
    /// The largest |τ_i| of each joint over the recording (N·m).
    #[getter]
    fn peak_torques<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let tau = self.arrays.torques.bind(py).readonly();
        let a = tau.as_array();
        let peaks: Vec<f64> = a
            .columns()
            .into_iter()
            .map(|c| c.iter().fold(0.0, |m: f64, v| m.max(v.abs())))
            .collect();
        Ok(peaks.into_pyarray(py))
    }
    /// ‖δq_b‖ (eq 4) between the start and final base attitudes.
    #[getter]
    fn attitude_error(&self) -> f64 {
        self.final_state.attitude_error()
    }
    /// The largest base rotation angle (rad) against the start over the recording, refined
    /// between samples by a parabola.
    #[getter]
    fn peak_rotation(&self) -> f64 {
        self.peak.0
    }
    /// The time (s) of ``peak_rotation``.
    #[getter]
    fn peak_time(&self) -> f64 {
        self.peak.1
    }
    /// Rotation angle (rad) between the start and final base attitudes.
    #[getter]
    fn attitude_change(&self) -> f64 {
        quat::rotation_angle(&Quaternion::identity(), &self.final_state.quat)
    }
    /// Distance (m) the base CoM moved from its start.
    #[getter]
    fn position_change(&self) -> f64 {
        self.final_state.position_change()
    }
    fn __repr__(&self) -> String {
        format!(
            "Rollout(steps={}, method={:?}, attitude_error={:.6e}, position_change={:.6e} m)",
            self.steps,
            self.method,
            self.attitude_error(),
            self.position_change()
        )
    }
}

/// With ``tol``, steps grow at most this factor (six doublings), which bounds the memory of
/// a recorded rollout.
const TOL_DOUBLINGS_MAX: usize = 64;

/// The final attitude accuracy (rad) a rollout without a step count is refined to.
const DEFAULT_TOLERANCE: f64 = 1e-10;

/// Integrates the base attitude (eq 12) and position (eq 13) along ``traj`` (a ``Trajectory``
/// or a ``RetimedTrajectory``, whose steps are rounded up to a whole number per grid
/// interval). With ``tol``
/// (rad), the steps double from ``steps`` (default 32; at most six doublings) until the
/// estimated error of the final base attitude is within it; without ``steps``, ``tol``
/// defaults to 1e-10 rad; with ``steps`` alone, exactly that many. ``method`` is
/// ``"magnus6"`` (default) or ``"rk4"``. ``Rollout.error_estimate`` gives the estimate.
/// A file that is not a URDF at all is said to be one at `urdf`, before it is parsed: one
/// that is not UTF-8 text, or whose root element is not `<robot>` (an HTML page saved under
/// the name). Files too large or unreadable are left to the import, which says so.
fn check_urdf_text(path: &std::path::Path) -> Result<(), Error> {
    let name = path.display().to_string();
    match std::fs::metadata(path) {
        Ok(m) if m.len() <= crate::urdf::MAX_URDF_BYTES as u64 => {}
        _ => return Ok(()),
    }
    let Ok(bytes) = std::fs::read(path) else {
        return Ok(());
    };
    let text = match std::str::from_utf8(&bytes) {
        Ok(t) => t,
        Err(e) => {
            return Err(Error::invalid(
                "urdf",
                format!(
                    "not a URDF file: not UTF-8 text (byte {} is not)",
                    e.valid_up_to()
                ),
            )
            .in_file(&name))
        }
    };
    match root_element(text) {
        Some(root) if root == "robot" => Ok(()),
        Some(root) => Err(Error::invalid(
            "urdf",
            format!("not a URDF file: its root element is <{root}>, not <robot>"),
        )
        .in_file(&name)),
        None => Err(Error::invalid("urdf", "not a URDF file: no XML element in it").in_file(&name)),
    }
}

/// The name of the first element of an XML text, past a byte order mark, the declaration,
/// comments, processing instructions and a DOCTYPE.
fn root_element(text: &str) -> Option<&str> {
    let mut rest = text.trim_start_matches('\u{feff}');
    loop {
        rest = rest.trim_start();
        if let Some(r) = rest.strip_prefix("<!--") {
            rest = &r[r.find("-->")? + 3..];
        } else if let Some(r) = rest.strip_prefix("<?") {
            rest = &r[r.find("?>")? + 2..];
        } else if rest.starts_with("<!") {
            rest = &rest[rest.find('>')? + 1..];
        } else if let Some(r) = rest.strip_prefix('<') {
            let end = r
                .find(|c: char| c.is_whitespace() || c == '>' || c == '/')
                .unwrap_or(r.len());
            return Some(&r[..end]);
        } else {
            return None;
        }
    }
}

#[pyfunction]
#[pyo3(signature = (robot, traj, steps=None, method=super::Arg::of("magnus6".to_string()), tol=None),
    text_signature = "(robot, traj, steps=None, method='magnus6', tol=None)")]
fn rollout(
    py: Python<'_>,
    robot: super::Arg<PyRef<'_, PyRobot>>,
    traj: &Bound<'_, PyAny>,
    steps: Option<&Bound<'_, PyAny>>,
    method: super::Arg<String>,
    tol: Option<super::Real>,
) -> PyResult<PyRollout> {
    let robot_ref = robot.get("robot")?;
    let robot: &PyRobot = &robot_ref;
    let method = method.get("method")?;
    // One rollout for every time law: the uniform one of a Trajectory or a retimed one.
    let uniform = traj.cast::<PyTrajectory>().ok();
    let retimed = traj.cast::<super::retime::PyRetimedTrajectory>().ok();
    let (traj_robot, motion): (&Arc<Robot>, &dyn Motion) = match (&uniform, &retimed) {
        (Some(u), _) => (&u.get().robot, &u.get().traj),
        (_, Some(r)) => (&r.get().robot, &r.get().retimed),
        _ => {
            return Err(super::invalid(
                "traj",
                format!(
                    "expected a Trajectory or a RetimedTrajectory, got {}",
                    traj.get_type().name()?
                ),
            ))
        }
    };
    let tol = tol.map(|t| t.get("tol")).transpose()?;
    // Without steps, the default count refined to the default tolerance.
    let tol = tol.or(steps.is_none().then_some(DEFAULT_TOLERANCE));
    let steps = match steps {
        None => DEFAULT_STEPS,
        Some(s) => super::usize_arg("steps", s, 1, MAX_STEPS)?,
    };
    // A retimed motion takes a whole number of steps per grid interval.
    let steps = motion.steps(steps);
    if steps > MAX_STEPS {
        return Err(super::invalid(
            "steps",
            format!("the motion needs {steps} steps, more than {MAX_STEPS}"),
        ));
    }
    let m = Integrator::parse(&method).map_err(to_py_err)?;
    if robot.inner.spec() != traj_robot.spec() {
        return Err(to_py_err(Error::invalid(
            "traj",
            "was built for another robot",
        )));
    }
    if let Some(t) = tol {
        if !(t.is_finite() && t > 0.0) {
            return Err(to_py_err(Error::invalid(
                "tol",
                format!("must be a positive number of radians, got {t}"),
            )));
        }
    }
    let (rec, steps, error_estimate) = super::detached(py, || {
        let (steps, estimate) = match tol {
            // From the given (or default) steps up, doubling, to the tolerance.
            Some(t) => core_rollout::steps_for(
                &robot.inner,
                motion,
                steps,
                m,
                t,
                MAX_STEPS.min(steps * TOL_DOUBLINGS_MAX),
            )?,
            None => (steps, f64::NAN),
        };
        let rec = core_rollout::record(&robot.inner, motion, steps, m)?;
        let estimate = if estimate.is_nan() {
            core_rollout::attitude_error_estimate(
                &robot.inner,
                motion,
                steps,
                m,
                &rec.final_state.quat,
            )?
        } else {
            estimate
        };
        Ok::<_, Error>((rec, steps, estimate))
    })?
    .map_err(to_py_err)?;
    let quats: Vec<Quaternion<f64>> = rec
        .base_quat
        .chunks_exact(4)
        .map(|q| Quaternion::new(q[0], q[1], q[2], q[3]))
        .collect();
    let peak = crate::disturbance::recorded_peak(&rec.t, &quats);
    Ok(PyRollout {
        final_state: rec.final_state,
        peak,
        arrays: RolloutArrays::new(py, rec)?,
        steps,
        error_estimate,
        method: if m == Integrator::Magnus6 {
            "magnus6"
        } else {
            "rk4"
        },
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyRobot>()?;
    m.add_class::<PyKinematics>()?;
    m.add_class::<PyTrajectory>()?;
    m.add_class::<PyPaperTrajectory>()?;
    m.add_class::<PyJointTrajectory>()?;
    m.add_class::<PyRollout>()?;
    m.add_function(wrap_pyfunction!(kinematics, m)?)?;
    m.add_function(wrap_pyfunction!(base_twist, m)?)?;
    m.add_function(wrap_pyfunction!(joint_torques, m)?)?;
    m.add_function(wrap_pyfunction!(base_acceleration, m)?)?;
    m.add_function(wrap_pyfunction!(generalized_jacobian, m)?)?;
    m.add_function(wrap_pyfunction!(rollout, m)?)?;
    m.add("DEFAULT_STEPS", DEFAULT_STEPS)?;
    m.add("MAX_RECORD_VALUES", core_rollout::MAX_RECORD_VALUES)?;
    Ok(())
}
