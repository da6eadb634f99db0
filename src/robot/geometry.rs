//! Collision geometry as descriptions give it: shapes fixed to the base and to links, and the
//! pairs of bodies that are allowed to touch (SRDF's `disable_collisions`).
//!
//! A shape sits at its `origin` in its body's frame: the base frame (origin at the base CoM)
//! for `base_shape`, the link's description frame {k} (where its mass properties are given)
//! for a link's `shapes`. Capsules and cylinders lie along the z axis of their origin and are
//! centred on it, as in URDF; a box's `size` is its full edge lengths; `convex` is the convex
//! hull of its points (a mesh's vertices).
use serde::{Deserialize, Serialize};

use super::spec::{check_bounded, Placement, MAX_LENGTH};
use crate::error::{Error, Result};

fn is_identity(p: &Placement) -> bool {
    *p == Placement::default()
}

/// One collision shape of a body.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase", deny_unknown_fields)]
pub enum Shape {
    Sphere {
        radius: f64,
        #[serde(default, skip_serializing_if = "is_identity")]
        origin: Placement,
    },
    /// A segment of `length` along z, swept by a ball of `radius`.
    Capsule {
        radius: f64,
        length: f64,
        #[serde(default, skip_serializing_if = "is_identity")]
        origin: Placement,
    },
    Cylinder {
        radius: f64,
        length: f64,
        #[serde(default, skip_serializing_if = "is_identity")]
        origin: Placement,
    },
    Box {
        size: [f64; 3],
        #[serde(default, skip_serializing_if = "is_identity")]
        origin: Placement,
    },
    /// The convex hull of `points` (m).
    Convex {
        points: Vec<[f64; 3]>,
        #[serde(default, skip_serializing_if = "is_identity")]
        origin: Placement,
    },
}

/// Smallest radius, length or edge a shape may have (m).
pub const MIN_SIZE: f64 = 1e-9;

impl Shape {
    pub fn origin(&self) -> &Placement {
        match self {
            Shape::Sphere { origin, .. }
            | Shape::Capsule { origin, .. }
            | Shape::Cylinder { origin, .. }
            | Shape::Box { origin, .. }
            | Shape::Convex { origin, .. } => origin,
        }
    }

    pub fn origin_mut(&mut self) -> &mut Placement {
        match self {
            Shape::Sphere { origin, .. }
            | Shape::Capsule { origin, .. }
            | Shape::Cylinder { origin, .. }
            | Shape::Box { origin, .. }
            | Shape::Convex { origin, .. } => origin,
        }
    }

    /// The shape's kind as descriptions name it.
    pub fn kind(&self) -> &'static str {
        match self {
            Shape::Sphere { .. } => "sphere",
            Shape::Capsule { .. } => "capsule",
            Shape::Cylinder { .. } => "cylinder",
            Shape::Box { .. } => "box",
            Shape::Convex { .. } => "convex",
        }
    }

    /// Checks the sizes; `field` locates the shape (`base_shape[0]`).
    pub fn validate(&self, field: &str) -> Result<()> {
        let f = |name: &str| format!("{field}.{name}");
        let positive = |name: &str, v: f64| -> Result<()> {
            check_bounded(&f(name), &[v], MAX_LENGTH, "m")?;
            if v < MIN_SIZE {
                return Err(Error::invalid(
                    f(name),
                    format!("must be at least {MIN_SIZE:e} m, got {v}"),
                ));
            }
            Ok(())
        };
        super::spec::check_placement(&f("origin"), self.origin())?;
        match self {
            Shape::Sphere { radius, .. } => positive("radius", *radius),
            Shape::Capsule { radius, length, .. } => {
                positive("radius", *radius)?;
                check_bounded(&f("length"), &[*length], MAX_LENGTH, "m")?;
                if *length < 0.0 {
                    return Err(Error::invalid(
                        f("length"),
                        format!("must be at least 0 m, got {length}"),
                    ));
                }
                Ok(())
            }
            Shape::Cylinder { radius, length, .. } => {
                positive("radius", *radius)?;
                positive("length", *length)
            }
            Shape::Box { size, .. } => {
                for (i, s) in size.iter().enumerate() {
                    positive(&format!("size[{i}]"), *s)?;
                }
                Ok(())
            }
            Shape::Convex { points, .. } => {
                for (i, p) in points.iter().enumerate() {
                    check_bounded(&format!("{field}.points[{i}]"), p, MAX_LENGTH, "m")?;
                }
                if crate::collision::hull(points).is_none() {
                    return Err(Error::invalid(
                        f("points"),
                        format!(
                            "must span a solid (4 or more points, not all in one plane), got {} points",
                            points.len()
                        ),
                    ));
                }
                Ok(())
            }
        }
    }
}
