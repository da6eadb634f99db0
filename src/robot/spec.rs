//! The robot description as users write it (JSON, TOML, Python dicts) and its validation.
//!
//! A chain is given in one of three forms: standard or modified Denavit–Hartenberg rows
//! (`alpha`, `a`, `d`), or the general form of URDF (`origin`, `axis`). A description is
//! validated once, when a [`Robot`](super::Robot) is built; every error names the offending
//! field (`joints[3].link.inertia`).
use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};

use super::geometry::Shape;
use crate::error::{Error, Result};

/// How the joints of a description are given.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Convention {
    /// {k} = {k-1} · RotZ(θ_k + offset_k) · TransZ(d_k) · TransX(a_k) · RotX(α_k);
    /// joint k turns about z_{k-1}.
    Standard,
    /// Craig: {k} = {k-1} · RotX(α_{k-1}) · TransX(a_{k-1}) · RotZ(θ_k + offset_k) · TransZ(d_k);
    /// joint k turns about z_k.
    Modified,
    /// URDF-like: {k} = {k-1} · origin_k · Rot(axis_k, θ_k + offset_k), with {0} the mount;
    /// the link's mass properties are given in {k}.
    General,
}

impl Convention {
    pub fn name(&self) -> &'static str {
        match self {
            Convention::Standard => "standard",
            Convention::Modified => "modified",
            Convention::General => "general",
        }
    }
}

pub(crate) type Mat3 = [[f64; 3]; 3];

pub(crate) const IDENTITY: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

fn identity() -> Mat3 {
    IDENTITY
}

fn infinite() -> f64 {
    f64::INFINITY
}

fn is_infinite(x: &f64) -> bool {
    *x == f64::INFINITY
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

fn is_empty(s: &str) -> bool {
    s.is_empty()
}

/// The base body: mass and inertia about its CoM (base frame, whose origin is the CoM).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Base {
    pub mass: f64,
    pub inertia: Mat3,
}

/// A fixed rigid transform (mount, tool, or a general joint's origin): x ↦ R x + p.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Placement {
    #[serde(default)]
    pub position: [f64; 3],
    #[serde(default = "identity")]
    pub rotation: Mat3,
}

impl Default for Placement {
    fn default() -> Self {
        Placement {
            position: [0.0; 3],
            rotation: IDENTITY,
        }
    }
}

/// Mass properties of a link, in the link's own frame {k}.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Link {
    /// The link's name (URDF's); unnamed links are `link1` … `linkn` in allowed pairs and
    /// reports.
    #[serde(default, skip_serializing_if = "is_empty")]
    pub name: String,
    pub mass: f64,
    pub com: [f64; 3],
    /// Inertia about the link CoM, in frame {k}.
    pub inertia: Mat3,
    /// Collision shapes, in frame {k}.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub shapes: Vec<Shape>,
}

impl Link {
    /// A link with these mass properties, no name and no shapes.
    pub fn new(mass: f64, com: [f64; 3], inertia: Mat3) -> Link {
        Link {
            name: String::new(),
            mass,
            com,
            inertia,
            shapes: Vec::new(),
        }
    }
}

/// One revolute joint and the link it moves.
///
/// Denavit–Hartenberg descriptions give `alpha`, `a` and `d`: for `standard` they are α_k,
/// a_k, d_k; for `modified` the α_{k−1}, a_{k−1}, d_k of the joint's row. General
/// descriptions give `origin` (the joint frame in its parent's at θ = 0; identity when left
/// out) and `axis` (in the joint frame; normalised at load).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Joint {
    #[serde(default, skip_serializing_if = "is_empty")]
    pub name: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub a: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub d: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub origin: Option<Placement>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axis: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub offset: f64,
    pub limits: [f64; 2],
    #[serde(default = "infinite", skip_serializing_if = "is_infinite")]
    pub max_velocity: f64,
    #[serde(default = "infinite", skip_serializing_if = "is_infinite")]
    pub max_acceleration: f64,
    /// The largest torque the joint's motor delivers (N·m), inf for none.
    #[serde(default = "infinite", skip_serializing_if = "is_infinite")]
    pub max_torque: f64,
    pub link: Link,
}

impl Joint {
    /// A Denavit–Hartenberg row (either convention) with no offset and no rate limits.
    pub fn dh(alpha: f64, a: f64, d: f64, limits: [f64; 2], link: Link) -> Joint {
        Joint {
            name: String::new(),
            alpha: Some(alpha),
            a: Some(a),
            d: Some(d),
            origin: None,
            axis: None,
            offset: 0.0,
            limits,
            max_velocity: f64::INFINITY,
            max_acceleration: f64::INFINITY,
            max_torque: f64::INFINITY,
            link,
        }
    }

    /// A general joint: `origin` in the parent frame, turning about `axis`.
    pub fn general(origin: Placement, axis: [f64; 3], limits: [f64; 2], link: Link) -> Joint {
        Joint {
            name: String::new(),
            alpha: None,
            a: None,
            d: None,
            origin: Some(origin),
            axis: Some(axis),
            offset: 0.0,
            limits,
            max_velocity: f64::INFINITY,
            max_acceleration: f64::INFINITY,
            max_torque: f64::INFINITY,
            link,
        }
    }
}

/// A free-floating robot description, as users write it. Build one with
/// [`Robot::new`](super::Robot::new) or a parser, which validate it; a `Robot` that exists is
/// valid.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    #[serde(default)]
    pub name: String,
    pub convention: Convention,
    pub base: Base,
    #[serde(default)]
    pub mount: Placement,
    pub joints: Vec<Joint>,
    #[serde(default)]
    pub tool: Placement,
    /// Collision shapes of the base, in the base frame.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub base_shape: Vec<Shape>,
    /// Pairs of bodies (`base` or link names) never checked against each other, besides
    /// those that meet at a joint (see [`crate::collision`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub allowed_pairs: Vec<[String; 2]>,
}

/// The name of the base body in allowed pairs and reports.
pub const BASE_NAME: &str = "base";

pub(crate) fn mat3(m: &Mat3) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| m[i][j])
}

/// An inertia tensor for a description: symmetrised, as sums and rotations of symmetric
/// tensors are symmetric only up to rounding.
pub(crate) fn inertia_of(m: &Matrix3<f64>) -> Mat3 {
    let s = (m + m.transpose()) * 0.5;
    [0, 1, 2].map(|i| [0, 1, 2].map(|j| s[(i, j)]))
}

fn check_finite(field: &str, values: &[f64]) -> Result<()> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(Error::invalid(field, "must be finite (no NaN or inf)"))
    }
}

/// The ranges within which the physics stays finite and well conditioned in f64: far beyond
/// any spacecraft (kg, kg·m², m, rad), far inside what overflows.
pub const MASS_RANGE: [f64; 2] = [1e-9, 1e12];
pub const MAX_INERTIA: f64 = 1e18;
pub const MIN_PRINCIPAL_MOMENT: f64 = 1e-15;
pub const MAX_LENGTH: f64 = 1e6;
pub const MAX_ANGLE: f64 = 1e6;
/// Joint rates (rad/s) given to the momentum map at most.
pub const MAX_RATE: f64 = 1e6;
pub const MIN_LIMIT_RANGE: f64 = 1e-9;
pub const MIN_RATE_LIMIT: f64 = 1e-9;

fn check_mass(field: &str, m: f64) -> Result<()> {
    check_finite(field, &[m])?;
    if m <= 0.0 {
        return Err(Error::invalid(field, format!("must be positive, got {m}")));
    }
    let [lo, hi] = MASS_RANGE;
    if !(lo..=hi).contains(&m) {
        return Err(Error::invalid(
            field,
            format!("must be within [{lo:e}, {hi:e}] kg, got {m:e}"),
        ));
    }
    Ok(())
}

/// Finite values of at most `max` in magnitude (`what` names the unit).
pub fn check_bounded(field: &str, values: &[f64], max: f64, what: &str) -> Result<()> {
    check_finite(field, values)?;
    if let Some(v) = values.iter().find(|v| v.abs() > max) {
        return Err(Error::invalid(
            field,
            format!("must be at most {max:e} {what} in magnitude, got {v:e}"),
        ));
    }
    Ok(())
}

/// An inertia tensor must be symmetric positive definite with principal moments that satisfy
/// the triangle inequality (I_a + I_b >= I_c) — otherwise no rigid body has it.
pub(crate) fn check_inertia(field: &str, m: &Mat3) -> Result<()> {
    check_bounded(field, &m.concat(), MAX_INERTIA, "kg·m²")?;
    let i = mat3(m);
    let scale = i.abs().max().max(f64::MIN_POSITIVE);
    if (i - i.transpose()).abs().max() > 1e-9 * scale {
        return Err(Error::invalid(field, "must be symmetric"));
    }
    let eig = i.symmetric_eigen().eigenvalues;
    let (mut e0, mut e1, mut e2) = (eig[0], eig[1], eig[2]);
    if e0 > e1 {
        std::mem::swap(&mut e0, &mut e1);
    }
    if e1 > e2 {
        std::mem::swap(&mut e1, &mut e2);
    }
    if e0 > e1 {
        std::mem::swap(&mut e0, &mut e1);
    }
    if e0 <= 0.0 {
        return Err(Error::invalid(
            field,
            format!("must be positive definite (principal moments {e0:.6}, {e1:.6}, {e2:.6})"),
        ));
    }
    if e0 < MIN_PRINCIPAL_MOMENT {
        return Err(Error::invalid(
            field,
            format!("its smallest principal moment {e0:e} is below {MIN_PRINCIPAL_MOMENT:e} kg·m²"),
        ));
    }
    if e0 + e1 < e2 * (1.0 - 1e-9) {
        return Err(Error::invalid(
            field,
            format!("principal moments {e0:.6}, {e1:.6}, {e2:.6} violate the triangle inequality"),
        ));
    }
    Ok(())
}

fn check_rotation(field: &str, m: &Mat3) -> Result<()> {
    check_finite(field, &m.concat())?;
    let r = mat3(m);
    if (r.transpose() * r - Matrix3::identity()).abs().max() > 1e-9 {
        return Err(Error::invalid(field, "must be orthonormal (RᵀR = I)"));
    }
    if r.determinant() < 0.0 {
        return Err(Error::invalid(
            field,
            "must be a proper rotation (determinant +1)",
        ));
    }
    Ok(())
}

pub(crate) fn check_placement(field: &str, pl: &Placement) -> Result<()> {
    check_bounded(&format!("{field}.position"), &pl.position, MAX_LENGTH, "m")?;
    check_rotation(&format!("{field}.rotation"), &pl.rotation)
}

impl RobotSpec {
    /// Validates every field; the error names the first bad one.
    pub fn validate(&self) -> Result<()> {
        check_mass("base.mass", self.base.mass)?;
        check_inertia("base.inertia", &self.base.inertia)?;
        check_placement("mount", &self.mount)?;
        check_placement("tool", &self.tool)?;
        if self.joints.is_empty() {
            return Err(Error::invalid("joints", "needs at least one joint"));
        }
        for (k, j) in self.joints.iter().enumerate() {
            let f = |name: &str| format!("joints[{k}].{name}");
            self.check_geometry(k, j)?;
            check_bounded(&f("offset"), &[j.offset], MAX_ANGLE, "rad")?;
            check_bounded(&f("limits"), &j.limits, MAX_ANGLE, "rad")?;
            if !(j.limits[1] - j.limits[0]).is_finite() {
                return Err(Error::invalid(
                    f("limits"),
                    "the range max − min must be finite",
                ));
            }
            if j.limits[0] >= j.limits[1] {
                let (lo, hi) = crate::error::round_both(j.limits[0], j.limits[1]);
                return Err(Error::invalid(
                    f("limits"),
                    format!("min must be below max, got [{lo}, {hi}] rad"),
                ));
            }
            if j.limits[1] - j.limits[0] < MIN_LIMIT_RANGE {
                return Err(Error::invalid(
                    f("limits"),
                    format!(
                        "the range max − min must be at least {MIN_LIMIT_RANGE:e} rad, got {:e}",
                        j.limits[1] - j.limits[0]
                    ),
                ));
            }
            for (name, v) in [
                ("max_velocity", j.max_velocity),
                ("max_acceleration", j.max_acceleration),
                ("max_torque", j.max_torque),
            ] {
                if v.is_nan() || v <= 0.0 {
                    return Err(Error::invalid(
                        f(name),
                        format!("must be positive (inf for none), got {v}"),
                    ));
                }
                if v < MIN_RATE_LIMIT {
                    return Err(Error::invalid(
                        f(name),
                        format!("must be at least {MIN_RATE_LIMIT:e} (inf for none), got {v:e}"),
                    ));
                }
            }
            check_mass(&f("link.mass"), j.link.mass)?;
            check_bounded(&f("link.com"), &j.link.com, MAX_LENGTH, "m")?;
            check_inertia(&f("link.inertia"), &j.link.inertia)?;
            for (i, shape) in j.link.shapes.iter().enumerate() {
                shape.validate(&f(&format!("link.shapes[{i}]")))?;
            }
        }
        for (i, shape) in self.base_shape.iter().enumerate() {
            shape.validate(&format!("base_shape[{i}]"))?;
        }
        let names = self.body_names();
        for (i, pair) in self.allowed_pairs.iter().enumerate() {
            for (j, name) in pair.iter().enumerate() {
                if names.iter().filter(|n| *n == name).count() > 1 {
                    return Err(Error::invalid(
                        format!("allowed_pairs[{i}][{j}]"),
                        format!("{name:?} names several bodies; give the links distinct names"),
                    ));
                }
                if !names.contains(name) {
                    return Err(Error::invalid(
                        format!("allowed_pairs[{i}][{j}]"),
                        format!(
                            "the robot has no body {name:?}; its bodies are {}",
                            names.join(", ")
                        ),
                    ));
                }
            }
            if pair[0] == pair[1] {
                return Err(Error::invalid(
                    format!("allowed_pairs[{i}]"),
                    format!("names {:?} twice; a pair is two bodies", pair[0]),
                ));
            }
        }
        Ok(())
    }

    /// The bodies' names: [`BASE_NAME`], then each link's name (`link{k}`, 1-based, when it
    /// has none).
    pub fn body_names(&self) -> Vec<String> {
        std::iter::once(BASE_NAME.to_string())
            .chain(self.joints.iter().enumerate().map(|(k, j)| {
                if j.link.name.is_empty() {
                    format!("link{}", k + 1)
                } else {
                    j.link.name.clone()
                }
            }))
            .collect()
    }

    /// The geometry fields a joint needs in the description's convention, and no others.
    fn check_geometry(&self, k: usize, j: &Joint) -> Result<()> {
        let f = |name: &str| format!("joints[{k}].{name}");
        let conv = self.convention.name();
        let dh = [("alpha", j.alpha), ("a", j.a), ("d", j.d)];
        if self.convention == Convention::General {
            if let Some((name, _)) = dh.iter().find(|(_, v)| v.is_some()) {
                return Err(Error::invalid(
                    f(name),
                    "is a Denavit–Hartenberg parameter: convention \"general\" takes origin and axis",
                ));
            }
            if let Some(o) = &j.origin {
                check_placement(&f("origin"), o)?;
            }
            let Some(axis) = j.axis else {
                return Err(Error::invalid(
                    f("axis"),
                    "is required by convention \"general\"",
                ));
            };
            check_finite(&f("axis"), &axis)?;
            let norm = axis.iter().map(|v| v * v).sum::<f64>().sqrt();
            if !(norm > 1e-9) || !norm.is_finite() {
                return Err(Error::invalid(
                    f("axis"),
                    format!("must be a nonzero vector, got {axis:?}"),
                ));
            }
        } else {
            for (name, v) in dh {
                match v {
                    None => {
                        return Err(Error::invalid(
                            f(name),
                            format!("is required by convention \"{conv}\""),
                        ))
                    }
                    Some(v) if name == "alpha" => check_bounded(&f(name), &[v], MAX_ANGLE, "rad")?,
                    Some(v) => check_bounded(&f(name), &[v], MAX_LENGTH, "m")?,
                }
            }
            for (name, given) in [("origin", j.origin.is_some()), ("axis", j.axis.is_some())] {
                if given {
                    return Err(Error::invalid(
                        f(name),
                        format!(
                            "belongs to convention \"general\", not \"{conv}\" (which takes alpha, a, d)"
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// Turns a serde error with its path into an error naming the field.
pub fn schema_error<E: std::fmt::Display>(err: serde_path_to_error::Error<E>) -> Error {
    let path = err.path().to_string();
    let field = if path == "." || path.is_empty() {
        "robot".to_string()
    } else {
        path
    };
    let message = err.into_inner().to_string();
    // serde's messages may carry a position suffix; keep the first line only.
    let message = message.lines().next().unwrap_or("").to_string();
    Error::invalid(field, message)
}
