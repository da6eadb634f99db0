//! Robot model: a serial chain of revolute joints on a free-floating base.
//!
//! A description ([`RobotSpec`], module `spec`) gives the chain as standard or modified
//! Denavit–Hartenberg rows or in the general (URDF-like) form; module `chain` converts every
//! form to one joint model at load. One schema serves JSON, TOML and Python dicts (see
//! docs/guide/robots.md). A description is validated once, when it is built; every error names the
//! offending field (`joints[3].link.inertia`).
use nalgebra::{Matrix3, Vector3};

use crate::error::{Error, Result};

mod chain;
mod default;
mod geometry;
mod spec;

pub use chain::{to_general, ChainJoint, OriginRotation};
pub use default::default_spec;
pub use geometry::{Shape, MIN_SIZE};
use spec::mat3;
pub use spec::{
    check_bounded, schema_error, Base, Convention, Joint, Link, Placement, RobotSpec, BASE_NAME,
    MAX_ANGLE, MAX_LENGTH, MAX_RATE,
};
pub(crate) use spec::{check_inertia, inertia_of};

/// A rigid transform with a rotation matrix: x ↦ r x + p.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    pub r: Matrix3<f64>,
    pub p: Vector3<f64>,
}

impl Frame {
    pub fn identity() -> Self {
        Frame {
            r: Matrix3::identity(),
            p: Vector3::zeros(),
        }
    }

    /// `self · other`.
    #[inline(always)]
    pub fn compose(&self, other: &Frame) -> Frame {
        Frame {
            r: self.r * other.r,
            p: self.p + self.r * other.p,
        }
    }

    /// `self · RotX(α)`, with `(c, s) = (cos α, sin α)`.
    #[inline(always)]
    pub fn rot_x(&self, c: f64, s: f64) -> Frame {
        let y = self.r.column(1).into_owned();
        let z = self.r.column(2).into_owned();
        let mut r = self.r;
        r.set_column(1, &(y * c + z * s));
        r.set_column(2, &(z * c - y * s));
        Frame { r, p: self.p }
    }

    /// `self · RotZ(q)`, with `(c, s) = (cos q, sin q)`.
    #[inline(always)]
    pub fn rot_z(&self, c: f64, s: f64) -> Frame {
        let x = self.r.column(0).into_owned();
        let y = self.r.column(1).into_owned();
        let mut r = self.r;
        r.set_column(0, &(x * c + y * s));
        r.set_column(1, &(y * c - x * s));
        Frame { r, p: self.p }
    }

    pub fn from_placement(pl: &Placement) -> Frame {
        Frame {
            r: mat3(&pl.rotation),
            p: Vector3::from(pl.position),
        }
    }

    pub fn to_placement(&self) -> Placement {
        Placement {
            position: [self.p.x, self.p.y, self.p.z],
            rotation: [0, 1, 2].map(|i| [0, 1, 2].map(|j| self.r[(i, j)])),
        }
    }
}

/// Per-joint constants of the chain (see module `chain`): frame J_k = J_{k−1} · origin ·
/// RotZ(θ_k + offset_k), and the link's mass properties in J_k.
#[derive(Clone, Debug)]
pub struct JointModel {
    pub origin: Frame,
    pub rotation: OriginRotation,
    pub offset: f64,
    /// The description's link frame {k} in J_k, for reporting frames; `None` when they are
    /// the same frame (modified DH, and general joints about z).
    pub link_frame: Option<Frame>,
    pub mass: f64,
    /// CoM and inertia about it, in J_k.
    pub com: Vector3<f64>,
    pub inertia: Matrix3<f64>,
    /// The principal moments when the inertia is diagonal in J_k (the common case), which
    /// lets R I Rᵀ be formed with a third fewer products.
    pub inertia_diagonal: Option<Vector3<f64>>,
}

/// A validated robot: its description plus the constants the physics uses.
#[derive(Clone, Debug)]
pub struct Robot {
    spec: RobotSpec,
    pub base_mass: f64,
    pub base_inertia: Matrix3<f64>,
    pub mount: Frame,
    pub tool: Frame,
    pub joints: Vec<JointModel>,
    /// Total mass M of base and links.
    pub total_mass: f64,
    /// Collision shapes and the body pairs checked (see [`crate::collision`]).
    pub geometry: crate::collision::Geometry,
}

/// The principal moments of an inertia that is diagonal up to rounding (a DH frame turned by
/// a right angle leaves off-diagonal terms of 1e-17 relative).
fn diagonal(m: &Matrix3<f64>) -> Option<Vector3<f64>> {
    let scale = m.diagonal().abs().max();
    let off = [
        m[(0, 1)],
        m[(0, 2)],
        m[(1, 0)],
        m[(1, 2)],
        m[(2, 0)],
        m[(2, 1)],
    ];
    off.iter()
        .all(|v| v.abs() <= 4.0 * f64::EPSILON * scale)
        .then(|| m.diagonal())
}

impl Robot {
    /// Validates a description and derives the physics constants.
    pub fn new(spec: RobotSpec) -> Result<Robot> {
        spec.validate()?;
        let (chain, tool) = chain::chain(&spec);
        let link_frames: Vec<Frame> = chain.iter().map(|c| c.link_frame).collect();
        let geometry = crate::collision::Geometry::new(&spec, &link_frames);
        let joints = spec
            .joints
            .iter()
            .zip(chain)
            .map(|(j, c)| {
                let (com, inertia) = chain::moved_link(&j.link, &c.link_frame);
                JointModel {
                    origin: c.origin,
                    rotation: c.rotation,
                    offset: j.offset,
                    link_frame: (c.link_frame != Frame::identity()).then_some(c.link_frame),
                    mass: j.link.mass,
                    com,
                    inertia_diagonal: diagonal(&inertia),
                    inertia,
                }
            })
            .collect::<Vec<_>>();
        let total_mass = spec.base.mass + joints.iter().map(|j| j.mass).sum::<f64>();
        Ok(Robot {
            base_mass: spec.base.mass,
            base_inertia: mat3(&spec.base.inertia),
            mount: Frame::from_placement(&spec.mount),
            tool,
            joints,
            total_mass,
            geometry,
            spec,
        })
    }

    /// The same robot described in the general form (see [`to_general`]).
    pub fn to_general(&self) -> Robot {
        Robot::new(to_general(&self.spec)).expect("the general form of a valid robot is valid")
    }

    /// The description this robot was built from.
    pub fn spec(&self) -> &RobotSpec {
        &self.spec
    }

    /// Number of joints n.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    pub fn lower_limits(&self) -> Vec<f64> {
        self.spec.joints.iter().map(|j| j.limits[0]).collect()
    }

    pub fn upper_limits(&self) -> Vec<f64> {
        self.spec.joints.iter().map(|j| j.limits[1]).collect()
    }

    pub fn max_velocity(&self) -> Vec<f64> {
        self.spec.joints.iter().map(|j| j.max_velocity).collect()
    }

    pub fn max_acceleration(&self) -> Vec<f64> {
        self.spec
            .joints
            .iter()
            .map(|j| j.max_acceleration)
            .collect()
    }

    /// The joints' torque limits (N·m), inf where none.
    pub fn max_torque(&self) -> Vec<f64> {
        self.spec.joints.iter().map(|j| j.max_torque).collect()
    }

    /// Whether any joint has a torque limit.
    pub fn has_torque_limits(&self) -> bool {
        self.spec.joints.iter().any(|j| j.max_torque.is_finite())
    }

    /// The same robot with torque limits (N·m): one value for every joint or one per joint,
    /// inf for none.
    pub fn with_max_torque(&self, limits: &[f64]) -> Result<Robot> {
        let n = self.dof();
        let one = limits.len() == 1;
        let limits = match limits.len() {
            1 => vec![limits[0]; n],
            m if m == n => limits.to_vec(),
            m => {
                return Err(Error::invalid(
                    "max_torque",
                    format!("needs one value or one per joint ({n}), got {m}"),
                ))
            }
        };
        for (i, v) in limits.iter().enumerate() {
            if v.is_nan() || *v <= 0.0 {
                return Err(Error::invalid(
                    if one {
                        "max_torque".to_string()
                    } else {
                        format!("max_torque[{i}]")
                    },
                    format!("must be a torque > 0 N·m (inf for none), got {v}"),
                ));
            }
        }
        let mut spec = self.spec.clone();
        for (j, v) in spec.joints.iter_mut().zip(limits) {
            j.max_torque = v;
        }
        Robot::new(spec)
    }

    /// Parses and validates a JSON description; errors name the field. A leading UTF-8 byte
    /// order mark is skipped (as Python's json with utf-8-sig).
    pub fn from_json(text: &str) -> Result<Robot> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let de = &mut serde_json::Deserializer::from_str(text);
        let spec: RobotSpec = serde_path_to_error::deserialize(de).map_err(schema_error)?;
        Robot::new(spec)
    }

    /// Parses and validates a TOML description; errors name the field. A leading UTF-8 byte
    /// order mark is skipped.
    pub fn from_toml(text: &str) -> Result<Robot> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let de = toml::Deserializer::parse(text)
            .map_err(|e| Error::invalid("robot", e.to_string().trim().to_string()))?;
        let spec: RobotSpec = serde_path_to_error::deserialize(de).map_err(schema_error)?;
        Robot::new(spec)
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(&self.spec).expect("a valid robot always serialises")
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(&self.spec).expect("a valid robot always serialises")
    }

    /// Reads a `.json` or `.toml` file.
    pub fn load(path: impl AsRef<std::path::Path>) -> Result<Robot> {
        let (file, format) = (path.as_ref(), extension(path.as_ref())?);
        let path = &file.display().to_string();
        let text = std::fs::read_to_string(file).map_err(|e| Error::io(path, e))?;
        let in_file = |e: Error| e.in_file(path);
        match format {
            Format::Json => Robot::from_json(&text).map_err(in_file),
            Format::Toml => Robot::from_toml(&text).map_err(in_file),
        }
    }

    /// Writes a `.json` or `.toml` file atomically (a temporary file renamed into place).
    pub fn save(&self, path: impl AsRef<std::path::Path>) -> Result<()> {
        let path = path.as_ref();
        let text = match extension(path)? {
            Format::Json => self.to_json(),
            Format::Toml => self.to_toml(),
        };
        crate::error::write_atomic(path, text.as_bytes())
    }

    /// The default robot of DESIGN §3: Table 1 of the paper read as standard DH, with the
    /// lengths, masses, inertias, limits and mount chosen by fbswarm (the paper gives none).
    pub fn default_robot() -> Robot {
        Robot::new(default_spec()).expect("the default robot is valid")
    }
}

enum Format {
    Json,
    Toml,
}

fn extension(path: &std::path::Path) -> Result<Format> {
    let lower = path.to_string_lossy().to_ascii_lowercase();
    if lower.ends_with(".json") {
        Ok(Format::Json)
    } else if lower.ends_with(".toml") {
        Ok(Format::Toml)
    } else {
        Err(Error::io(
            path.display(),
            "unknown file type: use .json or .toml",
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::default::diag;
    use super::*;

    #[test]
    fn default_robot_round_trips_through_json_and_toml() {
        let r = Robot::default_robot();
        assert_eq!(Robot::from_json(&r.to_json()).unwrap().spec(), r.spec());
        assert_eq!(Robot::from_toml(&r.to_toml()).unwrap().spec(), r.spec());
    }

    #[test]
    fn bad_inertia_names_its_field() {
        let mut s = default_spec();
        s.joints[3].link.inertia = diag(1.0, 1.0, 3.0);
        let e = Robot::new(s).unwrap_err();
        assert!(e.to_string().starts_with("joints[3].link.inertia:"), "{e}");
    }

    #[test]
    fn schema_errors_name_the_field() {
        let r = Robot::default_robot();
        let text = r
            .to_json()
            .replacen("\"mass\": 400.0", "\"mass\": \"heavy\"", 1);
        let e = Robot::from_json(&text).unwrap_err();
        assert!(e.to_string().starts_with("base.mass:"), "{e}");
        let text = r
            .to_json()
            .replacen("\"d\": 0.6", "\"d\": 0.6, \"colour\": 1", 1);
        let e = Robot::from_json(&text).unwrap_err();
        assert!(e.to_string().starts_with("joints[0]"), "{e}");
    }
}
