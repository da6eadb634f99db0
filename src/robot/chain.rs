//! One joint model for every description: Denavit–Hartenberg rows are converted at load to the
//! general form (a fixed origin, then a turn about a unit axis), and that form to the chain the
//! physics walks, whose joint frames turn about their own z axis.
//!
//! Three sets of frames appear:
//! - the description's link frames {k}, in which link mass properties and the tool are given
//!   (DH frames for DH descriptions) and in which kinematics reports frames;
//! - the general form's frames G_k = G_{k−1} · origin_k · Rot(axis_k, θ_k + offset_k), G_0 the
//!   mount;
//! - the chain's frames J_k = G_k · A_k, with A_k a fixed rotation taking z to axis_k, so that
//!   J_k = J_{k−1} · (A_{k−1}ᵀ origin_k A_k) · RotZ(θ_k + offset_k).
use nalgebra::{Matrix3, Rotation3, Vector3};

use super::spec::{inertia_of, mat3, Convention, Joint, Link, RobotSpec};
use super::Frame;

/// A joint of the general form: where it sits in its parent's general frame, the axis it turns
/// about, and the description's link frame {k} within G_k.
struct GeneralJoint {
    origin: Frame,
    axis: Vector3<f64>,
    display: Frame,
}

/// RotX(α) · (the translation `p`), as a frame.
fn rot_x_frame(alpha: f64, p: Vector3<f64>) -> Frame {
    let (s, c) = alpha.sin_cos();
    Frame {
        r: Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c),
        p,
    }
}

/// Standard DH: G_k = {k−1} · RotZ(θ_k), so {k} = G_k · T_k with T_k = TransZ(d_k) TransX(a_k)
/// RotX(α_k), and joint k + 1 sits at T_k in G_k. Modified DH: {k} = {k−1} · TransX(a) RotX(α)
/// TransZ(d) · RotZ(θ_k) (TransZ(d) commutes with RotZ), so G_k = {k}.
fn general_view(spec: &RobotSpec) -> Vec<GeneralJoint> {
    let dh = |j: &Joint| {
        (
            j.alpha.unwrap_or(0.0),
            j.a.unwrap_or(0.0),
            j.d.unwrap_or(0.0),
        )
    };
    let z = Vector3::z();
    match spec.convention {
        Convention::Standard => {
            let t: Vec<Frame> = spec
                .joints
                .iter()
                .map(|j| {
                    let (alpha, a, d) = dh(j);
                    rot_x_frame(alpha, Vector3::new(a, 0.0, d))
                })
                .collect();
            (0..t.len())
                .map(|k| GeneralJoint {
                    origin: if k == 0 { Frame::identity() } else { t[k - 1] },
                    axis: z,
                    display: t[k],
                })
                .collect()
        }
        Convention::Modified => spec
            .joints
            .iter()
            .map(|j| {
                let (alpha, a, d) = dh(j);
                let (s, c) = alpha.sin_cos();
                GeneralJoint {
                    origin: rot_x_frame(alpha, Vector3::new(a, -d * s, d * c)),
                    axis: z,
                    display: Frame::identity(),
                }
            })
            .collect(),
        Convention::General => spec
            .joints
            .iter()
            .map(|j| {
                let axis = Vector3::from(j.axis.unwrap_or([0.0, 0.0, 1.0]));
                GeneralJoint {
                    origin: j
                        .origin
                        .as_ref()
                        .map(Frame::from_placement)
                        .unwrap_or_else(Frame::identity),
                    axis: axis / axis.norm(),
                    display: Frame::identity(),
                }
            })
            .collect(),
    }
}

/// A fixed rotation taking z to the unit vector `axis`: the identity for +z, exactly.
fn align_z(axis: &Vector3<f64>) -> Matrix3<f64> {
    if axis.x == 0.0 && axis.y == 0.0 {
        return if axis.z > 0.0 {
            Matrix3::identity()
        } else {
            Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0))
        };
    }
    Rotation3::rotation_between(&Vector3::z(), axis)
        .unwrap_or_else(|| Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI))
        .into_inner()
}

/// How a chain origin's rotation is applied: most are a pure RotX (every DH joint), which
/// costs half a general product.
#[derive(Clone, Copy, Debug)]
pub enum OriginRotation {
    RotX { cos: f64, sin: f64 },
    General,
}

/// One joint of the chain the physics walks.
#[derive(Clone, Debug)]
pub struct ChainJoint {
    /// J_k's pose in J_{k−1} at θ_k + offset_k = 0; the joint turns about z of J_k.
    pub origin: Frame,
    pub rotation: OriginRotation,
    /// The description's link frame {k} in J_k.
    pub link_frame: Frame,
}

/// The chain of a description, and its tool in J_n.
pub(crate) fn chain(spec: &RobotSpec) -> (Vec<ChainJoint>, Frame) {
    let general = general_view(spec);
    let mut prev_align_t = Matrix3::identity();
    let mut joints = Vec::with_capacity(general.len());
    for g in &general {
        let align = align_z(&g.axis);
        let origin = Frame {
            r: prev_align_t * g.origin.r * align,
            p: prev_align_t * g.origin.p,
        };
        let r = &origin.r;
        let rotation = if r[(0, 0)] == 1.0
            && r[(1, 0)] == 0.0
            && r[(2, 0)] == 0.0
            && r[(0, 1)] == 0.0
            && r[(0, 2)] == 0.0
        {
            OriginRotation::RotX {
                cos: r[(1, 1)],
                sin: r[(2, 1)],
            }
        } else {
            OriginRotation::General
        };
        prev_align_t = align.transpose();
        joints.push(ChainJoint {
            origin,
            rotation,
            link_frame: Frame {
                r: prev_align_t * g.display.r,
                p: prev_align_t * g.display.p,
            },
        });
    }
    let tool = joints
        .last()
        .map(|j| j.link_frame)
        .unwrap_or_else(Frame::identity)
        .compose(&Frame::from_placement(&spec.tool));
    (joints, tool)
}

/// Mass properties given in frame F's coordinates, re-expressed in the frame where F sits at
/// `f`: the CoM moves, the inertia about it turns.
pub(crate) fn moved_link(link: &Link, f: &Frame) -> (Vector3<f64>, Matrix3<f64>) {
    let com = f.p + f.r * Vector3::from(link.com);
    let inertia = f.r * mat3(&link.inertia) * f.r.transpose();
    (com, inertia)
}

/// The same robot in the general form (`convention = "general"`): each joint's origin and
/// axis, link mass properties and tool in the general frames G_k. A general description is
/// returned as it is.
pub fn to_general(spec: &RobotSpec) -> RobotSpec {
    if spec.convention == Convention::General {
        return spec.clone();
    }
    let general = general_view(spec);
    let joints = spec
        .joints
        .iter()
        .zip(&general)
        .map(|(j, g)| {
            let (com, inertia) = moved_link(&j.link, &g.display);
            Joint {
                alpha: None,
                a: None,
                d: None,
                origin: Some(g.origin.to_placement()),
                axis: Some([g.axis.x, g.axis.y, g.axis.z]),
                link: Link {
                    com: [com.x, com.y, com.z],
                    inertia: inertia_of(&inertia),
                    shapes: j
                        .link
                        .shapes
                        .iter()
                        .map(|s| {
                            let mut s = s.clone();
                            let o = g.display.compose(&Frame::from_placement(s.origin()));
                            *s.origin_mut() = o.to_placement();
                            s
                        })
                        .collect(),
                    ..j.link.clone()
                },
                ..j.clone()
            }
        })
        .collect();
    let last = general
        .last()
        .map(|g| g.display)
        .unwrap_or_else(Frame::identity);
    RobotSpec {
        name: spec.name.clone(),
        convention: Convention::General,
        base: spec.base.clone(),
        mount: spec.mount.clone(),
        joints,
        tool: last
            .compose(&Frame::from_placement(&spec.tool))
            .to_placement(),
        base_shape: spec.base_shape.clone(),
        allowed_pairs: spec.allowed_pairs.clone(),
    }
}
