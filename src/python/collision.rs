//! Bindings of the collision geometry: signed distances between the robot's bodies, the
//! least of them (the clearance) with its gradient, and the posed shapes for drawing.
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use super::physics::{array2, check_theta, PyRobot};
use crate::collision::{self, PairDistance, Posture};
use crate::robot::{Robot, Shape};

/// The robot and joint angles of a call, checked (an `FbswarmError` at the bad one).
fn robot_and_theta<'py>(
    robot: super::Arg<PyRef<'py, PyRobot>>,
    theta: super::Vector,
) -> PyResult<(PyRef<'py, PyRobot>, Vec<f64>)> {
    let robot = robot.get("robot")?;
    let q = theta.get("theta")?;
    check_theta(&robot.inner, "theta", &q)?;
    Ok((robot, q))
}

fn pair_dict<'py>(
    py: Python<'py>,
    robot: &Robot,
    d: &PairDistance,
    gradient: Option<Vec<f64>>,
) -> PyResult<Bound<'py, PyDict>> {
    let g = &robot.geometry;
    let out = PyDict::new(py);
    out.set_item("distance", d.distance)?;
    out.set_item("pair", (&g.names[d.pair.0], &g.names[d.pair.1]))?;
    out.set_item("bodies", d.pair)?;
    let points: Vec<f64> = d.points.iter().flat_map(|p| p.iter().copied()).collect();
    out.set_item("points", array2(py, points, 3)?)?;
    out.set_item("normal", d.normal.as_slice().to_vec().into_pyarray(py))?;
    if let Some(g) = gradient {
        out.set_item("gradient", g.into_pyarray(py))?;
    }
    Ok(out)
}

/// The least signed distance (m) between two bodies of the robot at joint angles ``theta``
/// that are not allowed to touch, as a dict: ``distance`` (negative: the penetration depth),
/// ``pair`` (the two body names), ``bodies`` (their indices, 0 the base), ``points`` (the
/// witness point on each, base frame, 2 × 3), ``normal`` (unit, from the first body to the
/// second) and ``gradient`` (∂distance/∂θ, rad⁻¹·m). None when the robot has no pair to check.
#[pyfunction]
#[pyo3(signature = (robot, theta))]
fn clearance<'py>(
    py: Python<'py>,
    robot: super::Arg<PyRef<'py, PyRobot>>,
    theta: super::Vector,
) -> PyResult<Option<Bound<'py, PyDict>>> {
    let (robot, q) = robot_and_theta(robot, theta)?;
    collision::clearance(&robot.inner, &q)
        .map(|(d, g)| pair_dict(py, &robot.inner, &d, Some(g)))
        .transpose()
}

/// The signed distance of every checked pair of bodies at ``theta``, one dict per pair as
/// :func:`clearance` gives it (with its ``gradient``), in the order of ``Robot.checked_pairs``.
#[pyfunction]
#[pyo3(signature = (robot, theta))]
fn distances<'py>(
    py: Python<'py>,
    robot: super::Arg<PyRef<'py, PyRobot>>,
    theta: super::Vector,
) -> PyResult<Bound<'py, PyList>> {
    let (robot, q) = robot_and_theta(robot, theta)?;
    let posture = Posture::new(&robot.inner, &q);
    let out = PyList::empty(py);
    for d in collision::distances(&robot.inner.geometry, &posture) {
        let mut g = vec![0.0; q.len()];
        posture.gradient(&d, &mut g);
        out.append(pair_dict(py, &robot.inner, &d, Some(g))?)?;
    }
    Ok(out)
}

/// The robot's collision shapes placed at joint angles ``theta`` (base frame), for drawing:
/// one dict per shape with ``body`` (its name), ``type`` (``sphere``, ``capsule``,
/// ``cylinder``, ``box`` or ``convex``), its sizes (``radius``, ``length``, ``size`` or
/// ``points``) and ``pose`` (4 × 4, the shape's frame in the base frame; capsules and
/// cylinders lie along its z axis).
#[pyfunction]
#[pyo3(signature = (robot, theta))]
fn collision_shapes<'py>(
    py: Python<'py>,
    robot: super::Arg<PyRef<'py, PyRobot>>,
    theta: super::Vector,
) -> PyResult<Bound<'py, PyList>> {
    let (robot, q) = robot_and_theta(robot, theta)?;
    let posture = Posture::new(&robot.inner, &q);
    let g = &robot.inner.geometry;
    let out = PyList::empty(py);
    for part in &g.parts {
        let d = PyDict::new(py);
        d.set_item("body", &g.names[part.body])?;
        d.set_item("type", part.shape.kind())?;
        match &part.shape {
            Shape::Sphere { radius, .. } => d.set_item("radius", radius)?,
            Shape::Capsule { radius, length, .. } | Shape::Cylinder { radius, length, .. } => {
                d.set_item("radius", radius)?;
                d.set_item("length", length)?;
            }
            Shape::Box { size, .. } => d.set_item("size", size.to_vec().into_pyarray(py))?,
            Shape::Convex { points, .. } => {
                let flat: Vec<f64> = points.iter().flatten().copied().collect();
                d.set_item("points", array2(py, flat, 3)?)?;
            }
        }
        // The description's frame of the shape: the part's pose without parry's y-to-z turn.
        let body = posture.frames[part.body];
        let at = body.compose(&collision::description_pose(part));
        let mut m = vec![0.0; 16];
        for i in 0..3 {
            for j in 0..3 {
                m[4 * i + j] = at.r[(i, j)];
            }
            m[4 * i + 3] = at.p[i];
        }
        m[15] = 1.0;
        d.set_item("pose", array2(py, m, 4)?)?;
        out.append(d)?;
    }
    Ok(out)
}

/// The least distance between checked bodies over a trajectory's whole path, by a dense check
/// (``samples`` intervals, default 1024, each local minimum refined by golden-section search),
/// as :func:`clearance` gives it plus ``time`` (s, under the trajectory's uniform time law);
/// None when the robot has no pair to check.
#[pyfunction]
#[pyo3(signature = (traj, samples=None))]
fn path_clearance<'py>(
    py: Python<'py>,
    traj: super::Arg<PyRef<'py, super::physics::PyTrajectory>>,
    samples: Option<&Bound<'py, PyAny>>,
) -> PyResult<Option<Bound<'py, PyDict>>> {
    use crate::constraints::clearance as block;
    let traj = traj.get("traj")?;
    let samples = match samples {
        None => block::DENSE_PER_NODE * block::NODES_PER_STEP * crate::rollout::DEFAULT_STEPS,
        Some(s) => super::usize_arg("samples", s, 2, 10_000_000)?,
    };
    let (robot, path) = (traj.robot.clone(), traj.traj.clone());
    let found = super::detached(py, || block::least(&robot, &path, samples, f64::INFINITY))?;
    found
        .map(|(d, tau)| {
            let out = pair_dict(py, &robot, &d, None)?;
            out.set_item("time", tau * path.tf)?;
            Ok(out)
        })
        .transpose()
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(path_clearance, m)?)?;
    m.add_function(wrap_pyfunction!(clearance, m)?)?;
    m.add_function(wrap_pyfunction!(distances, m)?)?;
    m.add_function(wrap_pyfunction!(collision_shapes, m)?)?;
    Ok(())
}
