//! URDF import: a serial revolute chain of a URDF file becomes a robot description in the
//! general form (`convention = "general"`), with the root link (or `base_link`) as the
//! free-floating base.
//!
//! - The chain runs from the base to `tip_link`, or to the only leaf of the tree.
//! - Links joined by fixed joints are merged into the body before them (parallel-axis rule);
//!   so are branches off the chain, frozen at their zero position (a gripper's fingers).
//! - Fixed frames after the last moving joint make the tool transform; a `tip_link` naming one
//!   makes it the end effector.
//! - Each `<inertial>` is turned from its own origin into its link's frame.
//! - The base frame of fbswarm has its origin at the base CoM, so the mount is the root link's
//!   frame seen from there.
//!
//! Velocity limits come from `<limit velocity>`, acceleration limits from `<limit
//! acceleration>` (URDF 1.2; older files have none); [`UrdfOptions`] gives any the file lacks
//! or overrides them.
//!
//! What the file leaves to a default that changes the physics is reported, not hidden: a
//! base body lighter than the arm (the root link taken for the whole satellite) and joints
//! without a velocity or an acceleration limit are [`Warning`]s of the import (the robot is
//! built); a moving joint without finite angle limits is an error that says how to give them.
use std::collections::{BTreeMap, HashMap};

use nalgebra::{Matrix3, Rotation3, Vector3};

use crate::error::{Error, Key, Loc, Result};
use crate::robot::{inertia_of, Base, Convention, Frame, Joint, Link, Robot, RobotSpec};

/// What a URDF file does not say, or what the user wants otherwise.
#[derive(Clone, Debug, Default)]
pub struct UrdfOptions {
    /// The link that becomes the satellite base; the tree's root when `None`.
    pub base_link: Option<String>,
    /// The link whose frame is the end effector; the only leaf when `None`.
    pub tip_link: Option<String>,
    /// Replaces the base body's mass and inertia (many arm URDFs have a light base link).
    pub base: Option<Base>,
    /// Joint rate limits: one value for all joints or one per moving joint. They default to
    /// the file's `<limit velocity>` and `<limit acceleration>` (URDF 1.2), else to none
    /// (a [`Warning`]).
    pub max_velocity: Option<Vec<f64>>,
    pub max_acceleration: Option<Vec<f64>>,
    /// Joint torque limits (N·m): one value for all joints or one per moving joint. They
    /// default to the file's `<limit effort>`, else to none (a [`Warning`]).
    pub max_torque: Option<Vec<f64>>,
    /// Angle limits by joint name (rad), required for `continuous` joints and for joints
    /// whose `<limit>` is missing or not finite, optional for others.
    pub limits: BTreeMap<String, [f64; 2]>,
    /// Where relative mesh paths of `<collision>` elements start (the URDF file's folder);
    /// the working directory when `None`.
    pub mesh_dir: Option<std::path::PathBuf>,
    /// What a mesh file that cannot be found does: an error naming it (the default), or the
    /// mesh is left out with a [`Warning`] naming the links left without a shape.
    pub missing_meshes: MissingMeshes,
}

/// See [`UrdfOptions::missing_meshes`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum MissingMeshes {
    #[default]
    Error,
    Skip,
}

impl MissingMeshes {
    pub fn parse(name: &str) -> Result<MissingMeshes> {
        match name {
            "error" => Ok(MissingMeshes::Error),
            "skip" => Ok(MissingMeshes::Skip),
            other => Err(Error::invalid(
                "missing_meshes",
                format!("unknown choice {other:?}; use \"error\" or \"skip\""),
            )),
        }
    }
}

/// A default of the import that changes the physics, which the user should know of: `loc`
/// names the option that would state it (`base`, `max_velocity`, `max_acceleration`).
#[derive(Clone, Debug, PartialEq)]
pub struct Warning {
    pub loc: Loc,
    pub message: String,
}

impl std::fmt::Display for Warning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.loc, self.message)
    }
}

/// An imported robot and the import's warnings.
#[derive(Clone, Debug)]
pub struct Imported {
    pub robot: Robot,
    pub warnings: Vec<Warning>,
}

/// A description with the import's warnings.
#[derive(Clone, Debug)]
pub struct ImportedSpec {
    pub spec: RobotSpec,
    pub warnings: Vec<Warning>,
}

/// A mass for messages: `5 kg`, `24.3 kg`.
fn kg(m: f64) -> String {
    format!("{} kg", crate::error::round(m, 3))
}

/// A problem with the file's content: located at `urdf`, the message naming the link or
/// joint (`link 'panda_link3' …`), whose names may hold any character.
fn in_file(what: String, message: impl std::fmt::Display) -> Error {
    Error::invalid("urdf", format!("{what} {message}"))
}

/// URDF's rpy: R = Rz(yaw) Ry(pitch) Rx(roll).
fn pose(p: &urdf_rs::Pose) -> Frame {
    let [r, pi, y] = p.rpy.0;
    Frame {
        r: Rotation3::from_euler_angles(r, pi, y).into_inner(),
        p: Vector3::from(p.xyz.0),
    }
}

/// Mass properties of a body: mass, CoM and inertia about the CoM, all in the body frame.
#[derive(Clone, Debug)]
struct Mass {
    m: f64,
    com: Vector3<f64>,
    inertia: Matrix3<f64>,
}

impl Mass {
    fn zero() -> Mass {
        Mass {
            m: 0.0,
            com: Vector3::zeros(),
            inertia: Matrix3::zeros(),
        }
    }

    /// Adds a part given in a frame that sits at `at` in the body frame (parallel-axis rule).
    fn add(&mut self, part: &Mass, at: &Frame) {
        if part.m == 0.0 {
            return;
        }
        let c = at.p + at.r * part.com;
        let i = at.r * part.inertia * at.r.transpose();
        let m = self.m + part.m;
        let com = (self.com * self.m + c * part.m) / m;
        let shift = |mass: f64, d: Vector3<f64>| {
            mass * (d.dot(&d) * Matrix3::identity() - d * d.transpose())
        };
        self.inertia = self.inertia + shift(self.m, self.com - com) + i + shift(part.m, c - com);
        self.m = m;
        self.com = com;
    }
}

/// The link's own `<inertial>` in its link frame; zero mass when it has none.
fn link_mass(link: &urdf_rs::Link) -> Result<Mass> {
    let inertial = &link.inertial;
    let m = inertial.mass.value;
    let t = &inertial.inertia;
    let i = Matrix3::new(
        t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz,
    );
    if m == 0.0 && i.iter().all(|v| *v == 0.0) {
        return Ok(Mass::zero());
    }
    let what = format!("link '{}' <inertial>", link.name);
    if !m.is_finite() || m <= 0.0 {
        return Err(in_file(what, format!("mass must be positive, got {m}")));
    }
    crate::robot::check_inertia("inertia", &inertia_of(&i)).map_err(|e| in_file(what, e))?;
    let at = pose(&inertial.origin);
    let mut out = Mass::zero();
    out.add(
        &Mass {
            m,
            com: Vector3::zeros(),
            inertia: i,
        },
        &at,
    );
    Ok(out)
}

struct Tree<'a> {
    links: HashMap<&'a str, &'a urdf_rs::Link>,
    /// The joint whose child a link is.
    parent_joint: HashMap<&'a str, &'a urdf_rs::Joint>,
    children: HashMap<&'a str, Vec<&'a urdf_rs::Joint>>,
}

impl<'a> Tree<'a> {
    fn new(urdf: &'a urdf_rs::Robot) -> Result<Tree<'a>> {
        let mut links = HashMap::new();
        for l in &urdf.links {
            if links.insert(l.name.as_str(), l).is_some() {
                return Err(in_file(format!("link \'{}'", l.name), "is defined twice"));
            }
        }
        let mut parent_joint = HashMap::new();
        let mut children: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
        for j in &urdf.joints {
            for end in [&j.parent.link, &j.child.link] {
                if !links.contains_key(end.as_str()) {
                    return Err(in_file(
                        format!("joint \'{}'", j.name),
                        format!("names link '{end}', which the file does not define"),
                    ));
                }
            }
            if parent_joint.insert(j.child.link.as_str(), j).is_some() {
                return Err(in_file(
                    format!("link \'{}'", j.child.link),
                    "is the child of two joints (URDF describes a tree)",
                ));
            }
            children.entry(j.parent.link.as_str()).or_default().push(j);
        }
        // Every link must reach a root going up: no cycles. Each link is walked over once:
        // a walk ends at a root or at a link known to reach one (linear in the links).
        const WALKING: u8 = 1;
        const ROOTED: u8 = 2;
        let mut state: HashMap<&str, u8> = HashMap::with_capacity(urdf.links.len());
        let mut walk = Vec::new();
        for l in &urdf.links {
            let mut at = l.name.as_str();
            loop {
                match state.get(at) {
                    Some(&ROOTED) => break,
                    Some(&WALKING) => {
                        return Err(in_file(
                            format!("link \'{}'", l.name),
                            "lies on a cycle of joints (URDF describes a tree)",
                        ))
                    }
                    _ => {}
                }
                state.insert(at, WALKING);
                walk.push(at);
                match parent_joint.get(at) {
                    Some(j) => at = j.parent.link.as_str(),
                    None => break,
                }
            }
            for w in walk.drain(..) {
                state.insert(w, ROOTED);
            }
        }
        Ok(Tree {
            links,
            parent_joint,
            children,
        })
    }

    fn root(&self, urdf: &urdf_rs::Robot) -> Result<&'a str> {
        let roots: Vec<&str> = urdf
            .links
            .iter()
            .map(|l| l.name.as_str())
            .filter(|n| !self.parent_joint.contains_key(n))
            .collect();
        match roots.as_slice() {
            [one] => Ok(self.links[one].name.as_str()),
            [] => Err(Error::invalid(
                "urdf",
                "the links form a cycle: no root link",
            )),
            many => Err(Error::invalid(
                "urdf",
                format!("the file holds several trees, rooted at {}", quoted(many)),
            )),
        }
    }

    fn children(&self, link: &str) -> &[&'a urdf_rs::Joint] {
        self.children.get(link).map(|v| v.as_slice()).unwrap_or(&[])
    }

    /// Leaves of the subtree at `link`, in depth-first order (without recursion: a chain may
    /// be as long as the file).
    fn leaves(&self, link: &'a str, out: &mut Vec<&'a str>) {
        let mut stack = vec![link];
        while let Some(at) = stack.pop() {
            let kids = self.children(at);
            if kids.is_empty() {
                out.push(at);
            }
            for j in kids.iter().rev() {
                stack.push(self.links[j.child.link.as_str()].name.as_str());
            }
        }
    }

    /// The mass of the subtree at `link` (frozen at zero joint positions), in `link`'s frame,
    /// leaving out the branch that starts with joint `skip`. Each link is visited once, its
    /// mass placed at its frame in `link`'s (the parallel-axis rule makes the sum the same as
    /// merging branch by branch), without recursion.
    fn rigid_mass(&self, link: &'a str, skip: Option<&str>) -> Result<Mass> {
        let mut total = Mass::zero();
        let mut stack: Vec<(&'a str, Frame)> = vec![(link, Frame::identity())];
        while let Some((at, frame)) = stack.pop() {
            total.add(&link_mass(self.links[at])?, &frame);
            for j in self.children(at) {
                if at == link && Some(j.name.as_str()) == skip {
                    continue;
                }
                stack.push((j.child.link.as_str(), frame.compose(&pose(&j.origin))));
            }
        }
        Ok(total)
    }
}

/// A `<collision>` element placed in a body's frame, and the link it came from.
struct Placed<'a> {
    at: Frame,
    collision: &'a urdf_rs::Collision,
    link: &'a str,
}

impl<'a> Tree<'a> {
    /// The collision elements of the subtree at `link` (frozen at zero joint positions), each
    /// placed in `link`'s frame, leaving out the branch that starts with joint `skip`.
    fn rigid_shapes(&self, link: &'a str, skip: Option<&str>) -> Vec<Placed<'a>> {
        let mut out = Vec::new();
        let mut stack: Vec<(&'a str, Frame)> = vec![(link, Frame::identity())];
        while let Some((at, frame)) = stack.pop() {
            for c in &self.links[at].collision {
                out.push(Placed {
                    at: frame.compose(&pose(&c.origin)),
                    collision: c,
                    link: at,
                });
            }
            for j in self.children(at) {
                if at == link && Some(j.name.as_str()) == skip {
                    continue;
                }
                stack.push((j.child.link.as_str(), frame.compose(&pose(&j.origin))));
            }
        }
        out
    }
}

/// Where a mesh file named in a URDF is: `package://pkg/rest` in an ancestor folder of
/// `dir` named `pkg` or under a folder of `ROS_PACKAGE_PATH`; `file://` and plain paths
/// relative to `dir`.
fn mesh_path(filename: &str, dir: &std::path::Path) -> Option<std::path::PathBuf> {
    if let Some(rest) = filename.strip_prefix("package://") {
        let (pkg, tail) = rest.split_once('/')?;
        let mut roots: Vec<std::path::PathBuf> = dir.ancestors().map(|a| a.to_path_buf()).collect();
        if let Ok(paths) = std::env::var("ROS_PACKAGE_PATH") {
            roots.extend(std::env::split_paths(&paths));
        }
        return roots.into_iter().find_map(|root| {
            let named = if root.file_name().is_some_and(|n| n == pkg) {
                root.join(tail)
            } else {
                root.join(pkg).join(tail)
            };
            named.is_file().then_some(named)
        });
    }
    let plain = filename.strip_prefix("file://").unwrap_or(filename);
    let path = dir.join(plain);
    path.is_file().then_some(path)
}

/// A `<collision>` geometry as a description's shape at `at` (a mesh by the convex hull of
/// its vertices); None for a mesh that is not found when `missing_meshes` skips it.
fn shape_of(
    placed: &Placed,
    at: &Frame,
    options: &UrdfOptions,
) -> Result<Option<crate::robot::Shape>> {
    use crate::robot::Shape;
    let origin = at.to_placement();
    Ok(Some(match &placed.collision.geometry {
        urdf_rs::Geometry::Box { size } => Shape::Box {
            size: size.0,
            origin,
        },
        urdf_rs::Geometry::Cylinder { radius, length } => Shape::Cylinder {
            radius: *radius,
            length: *length,
            origin,
        },
        urdf_rs::Geometry::Capsule { radius, length } => Shape::Capsule {
            radius: *radius,
            length: *length,
            origin,
        },
        urdf_rs::Geometry::Sphere { radius } => Shape::Sphere {
            radius: *radius,
            origin,
        },
        urdf_rs::Geometry::Mesh { filename, scale } => {
            let dir = options
                .mesh_dir
                .clone()
                .unwrap_or_else(|| std::path::PathBuf::from("."));
            let Some(path) = mesh_path(filename, &dir) else {
                if options.missing_meshes == MissingMeshes::Skip {
                    return Ok(None);
                }
                return Err(in_file(
                    format!("link '{}'", placed.link),
                    format!(
                        "has a collision mesh '{filename}' that is not found (looked in {}{}); \
                         give the mesh files, or missing_meshes = \"skip\" to import without them",
                        dir.display(),
                        if filename.starts_with("package://") {
                            " and its ancestors, and ROS_PACKAGE_PATH"
                        } else {
                            ""
                        }
                    ),
                ));
            };
            let points = crate::mesh::vertices(&path, scale.map_or([1.0; 3], |s| s.0))?;
            let Some(hull) = crate::collision::hull(&points) else {
                return Err(in_file(
                    format!("link '{}'", placed.link),
                    format!("has a collision mesh '{filename}' whose vertices span no solid"),
                ));
            };
            Shape::Convex {
                points: hull.points().iter().map(|p| [p.x, p.y, p.z]).collect(),
                origin,
            }
        }
    }))
}

/// The shapes of a body's collision elements placed at `frame` · their placement; the links
/// of meshes left out are added to `skipped`.
fn shapes_of(
    placed: &[Placed],
    frame: &Frame,
    options: &UrdfOptions,
    skipped: &mut Vec<String>,
) -> Result<Vec<crate::robot::Shape>> {
    let mut out = Vec::new();
    for p in placed {
        match shape_of(p, &frame.compose(&p.at), options)? {
            Some(s) => out.push(s),
            None => skipped.push(p.link.to_string()),
        }
    }
    Ok(out)
}

fn quoted(names: &[&str]) -> String {
    names
        .iter()
        .map(|n| format!("'{n}'"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// One moving joint of the chain as found in the file.
struct Moving<'a> {
    joint: &'a urdf_rs::Joint,
    /// Its origin in the frame of the body before it (through any fixed joints).
    origin: Frame,
    mass: Mass,
    /// The collision elements of the body it moves, in that body's frame.
    shapes: Vec<Placed<'a>>,
}

fn rate_limits(name: &str, given: &Option<Vec<f64>>, n: usize) -> Result<Option<Vec<f64>>> {
    match given {
        None => Ok(None),
        Some(v) if v.len() == 1 => Ok(Some(vec![v[0]; n])),
        Some(v) if v.len() == n => Ok(Some(v.clone())),
        Some(v) => Err(Error::invalid(
            name,
            format!(
                "needs one value or one per moving joint ({n}), got {}",
                v.len()
            ),
        )),
    }
}

/// Converts a parsed URDF into a general-form description, with the import's warnings.
pub fn spec_from_urdf(urdf: &urdf_rs::Robot, options: &UrdfOptions) -> Result<ImportedSpec> {
    let mut warnings = Vec::new();
    let tree = Tree::new(urdf)?;
    let base_link: &str = match &options.base_link {
        Some(b) => tree
            .links
            .get(b.as_str())
            .map(|l| l.name.as_str())
            .ok_or_else(|| Error::invalid("base_link", format!("no link '{b}' in the file")))?,
        None => tree.root(urdf)?,
    };
    // Links above the base are not part of the free-floating system: they must carry no mass.
    let mut up = base_link;
    while let Some(j) = tree.parent_joint.get(up) {
        up = j.parent.link.as_str();
        if link_mass(tree.links[up])?.m > 0.0 {
            return Err(Error::invalid(
                "base_link",
                format!(
                    "link '{up}' lies above base link '{base_link}' and has mass; make it the base"
                ),
            ));
        }
    }
    let tip: &str = match &options.tip_link {
        Some(t) => tree
            .links
            .get(t.as_str())
            .map(|l| l.name.as_str())
            .ok_or_else(|| Error::invalid("tip_link", format!("no link '{t}' in the file")))?,
        None => {
            let mut leaves = Vec::new();
            tree.leaves(base_link, &mut leaves);
            match leaves.as_slice() {
                [one] => one,
                many => {
                    return Err(Error::invalid(
                        "tip_link",
                        format!(
                            "the tree below '{base_link}' has several leaves ({}): name one as tip_link",
                            quoted(many)
                        ),
                    ))
                }
            }
        }
    };
    // The path base → tip, as joints.
    let mut path = Vec::new();
    let mut at = tip;
    while at != base_link {
        let Some(j) = tree.parent_joint.get(at) else {
            return Err(Error::invalid(
                "tip_link",
                format!("link '{tip}' is not below base link '{base_link}'"),
            ));
        };
        path.push(*j);
        at = j.parent.link.as_str();
    }
    path.reverse();

    // Walk the path: bodies are separated by moving joints; each body takes the mass of its
    // links and of their side branches, expressed in the frame of its first link.
    let mut base_mass = Mass::zero();
    let mut moving: Vec<Moving> = Vec::new();
    // The current link's frame in the current body's frame.
    let mut link_in_body = Frame::identity();
    let mut link = base_link;
    let mut body_mass = Mass::zero();
    let mut base_shapes: Vec<Placed> = Vec::new();
    let mut body_shapes: Vec<Placed> = Vec::new();
    fn placed_in<'b>(shapes: Vec<Placed<'b>>, f: &Frame) -> Vec<Placed<'b>> {
        shapes
            .into_iter()
            .map(|p| Placed {
                at: f.compose(&p.at),
                ..p
            })
            .collect()
    }
    for j in &path {
        // The mass of `link` and its branches other than the chain's joint j.
        let m = tree.rigid_mass(link, Some(&j.name))?;
        body_mass.add(&m, &link_in_body);
        body_shapes.extend(placed_in(
            tree.rigid_shapes(link, Some(&j.name)),
            &link_in_body,
        ));
        let origin = link_in_body.compose(&pose(&j.origin));
        match j.joint_type {
            urdf_rs::JointType::Fixed => {
                link_in_body = origin;
            }
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                let done = std::mem::replace(&mut body_mass, Mass::zero());
                let shapes = std::mem::take(&mut body_shapes);
                match moving.last_mut() {
                    Some(prev) => (prev.mass, prev.shapes) = (done, shapes),
                    None => (base_mass, base_shapes) = (done, shapes),
                }
                moving.push(Moving {
                    joint: j,
                    origin,
                    mass: Mass::zero(),
                    shapes: Vec::new(),
                });
                link_in_body = Frame::identity();
            }
            ref other => {
                return Err(in_file(
                    format!("joint \'{}'", j.name),
                    format!(
                        "is {} and lies on the chain from '{base_link}' to '{tip}': only revolute, continuous and fixed joints can",
                        format!("{other:?}").to_lowercase()
                    ),
                ))
            }
        }
        link = j.child.link.as_str();
    }
    // The tip link and everything below it ride on the last body.
    let m = tree.rigid_mass(link, None)?;
    body_mass.add(&m, &link_in_body);
    body_shapes.extend(placed_in(tree.rigid_shapes(link, None), &link_in_body));
    let tool = link_in_body;
    match moving.last_mut() {
        Some(last) => (last.mass, last.shapes) = (body_mass, body_shapes),
        None => {
            return Err(Error::invalid(
                "urdf",
                format!("no revolute or continuous joint between '{base_link}' and '{tip}'"),
            ))
        }
    }

    // The base: fbswarm's base frame has its origin at the base CoM, axes of the base link.
    let n = moving.len();
    let base = match &options.base {
        Some(b) => b.clone(),
        None => {
            if base_mass.m <= 0.0 {
                return Err(in_file(
                    format!("link \'{base_link}'"),
                    "the base has no mass in the file: give base = {mass, inertia}",
                ));
            }
            // The root link of an arm's URDF is usually its mounting flange, not a satellite:
            // taken for the base, it makes the base turn far more than a spacecraft would.
            let arm: f64 = moving.iter().map(|m| m.mass.m).sum();
            if base_mass.m < arm {
                let what = if options.base_link.is_some() {
                    "base link"
                } else {
                    "root link"
                };
                warnings.push(Warning {
                    loc: Loc::parse("base"),
                    message: format!(
                        "the {what} '{base_link}' becomes the satellite base: {} with any links \
                         fixed to it, lighter than the arm's {}, so the plan turns this link as \
                         if it were the whole spacecraft. State the satellite's mass and inertia \
                         about its CoM: base = {{mass = ..., inertia = [[...], [...], [...]]}} \
                         (kg, kg·m²) in [robot], or base={{\"mass\": ..., \"inertia\": ...}} \
                         to Robot.from_urdf",
                        kg(base_mass.m),
                        kg(arm)
                    ),
                });
            }
            Base {
                mass: base_mass.m,
                inertia: inertia_of(&base_mass.inertia),
            }
        }
    };
    let base_com = if base_mass.m > 0.0 {
        base_mass.com
    } else {
        Vector3::zeros()
    };
    let mount = Frame {
        r: Matrix3::identity(),
        p: -base_com,
    };
    let max_velocity = rate_limits("max_velocity", &options.max_velocity, n)?;
    let max_acceleration = rate_limits("max_acceleration", &options.max_acceleration, n)?;
    let max_torque = rate_limits("max_torque", &options.max_torque, n)?;
    for name in options.limits.keys() {
        if !moving.iter().any(|m| &m.joint.name == name) {
            return Err(Error::invalid(
                Loc(vec![Key::Field("limits".into()), Key::Field(name.clone())]),
                format!(
                    "no moving joint '{name}' on the chain (its joints: {})",
                    quoted(
                        &moving
                            .iter()
                            .map(|m| m.joint.name.as_str())
                            .collect::<Vec<_>>()
                    )
                ),
            ));
        }
    }
    let mut joints = Vec::with_capacity(n);
    // Links whose meshes were skipped, for the warning.
    let mut skipped: Vec<String> = Vec::new();
    for (k, mv) in moving.iter().enumerate() {
        let j = mv.joint;
        let limits = match options.limits.get(&j.name) {
            Some(l) => *l,
            None if j.joint_type == urdf_rs::JointType::Continuous => {
                return Err(in_file(
                    format!("joint \'{}'", j.name),
                    "is continuous: give its angle limits (limits = {name = [min, max]}); the sine family needs finite ones",
                ))
            }
            None => file_limits(j)?,
        };
        let child = &j.child.link;
        if mv.mass.m <= 0.0 {
            return Err(in_file(
                format!("link \'{child}'"),
                format!(
                    "is moved by joint '{}' but has no <inertial> (nor has anything rigidly attached to it)",
                    j.name
                ),
            ));
        }
        // A zero or missing `<limit velocity>` (URDF before 1.2 requires one) is no limit.
        let from_file = |v: f64| if v > 0.0 { v } else { f64::INFINITY };
        joints.push(Joint {
            name: j.name.clone(),
            max_velocity: max_velocity
                .as_ref()
                .map_or(from_file(j.limit.velocity), |v| v[k]),
            max_acceleration: max_acceleration
                .as_ref()
                .map_or(from_file(j.limit.acceleration), |v| v[k]),
            max_torque: max_torque
                .as_ref()
                .map_or(from_file(j.limit.effort), |v| v[k]),
            ..Joint::general(
                mv.origin.to_placement(),
                j.axis.xyz.0,
                limits,
                Link {
                    name: j.child.link.clone(),
                    shapes: shapes_of(&mv.shapes, &Frame::identity(), options, &mut skipped)?,
                    ..Link::new(
                        mv.mass.m,
                        [mv.mass.com.x, mv.mass.com.y, mv.mass.com.z],
                        inertia_of(&mv.mass.inertia),
                    )
                },
            )
        });
    }
    let base_shape = shapes_of(&base_shapes, &mount, options, &mut skipped)?;
    if !skipped.is_empty() {
        skipped.dedup();
        warnings.push(Warning {
            loc: Loc::parse("missing_meshes"),
            message: format!(
                "collision meshes not found were left out (missing_meshes = \"skip\"): {} \
                 {} no collision shape, so the plan keeps no clearance from {}",
                quoted(&skipped.iter().map(String::as_str).collect::<Vec<_>>()),
                if skipped.len() == 1 { "has" } else { "have" },
                if skipped.len() == 1 { "it" } else { "them" },
            ),
        });
    }
    // Unlimited rates: the plan may move the arm at any speed (and retiming has no limit).
    for (option, what, plural, unit, given, rate) in [
        (
            "max_velocity",
            "velocity",
            "velocities",
            "rad/s",
            max_velocity.is_some(),
            joints.iter().map(|j| j.max_velocity).collect::<Vec<_>>(),
        ),
        (
            "max_acceleration",
            "acceleration",
            "accelerations",
            "rad/s²",
            max_acceleration.is_some(),
            joints.iter().map(|j| j.max_acceleration).collect(),
        ),
        (
            "max_torque",
            "torque",
            "torques",
            "N·m",
            max_torque.is_some(),
            joints.iter().map(|j| j.max_torque).collect(),
        ),
    ] {
        let free: Vec<&str> = joints
            .iter()
            .zip(&rate)
            .filter(|(_, r)| r.is_infinite())
            .map(|(j, _)| j.name.as_str())
            .collect();
        if given || free.is_empty() {
            continue;
        }
        let who = match free.as_slice() {
            all if all.len() == n => format!(
                "no joint has {} {what} limit",
                if what == "acceleration" { "an" } else { "a" }
            ),
            [one] => format!("joint '{one}' has no {what} limit"),
            some => format!("joints {} have no {what} limit", quoted(some)),
        };
        let file = match what {
            "velocity" => "the file has no <limit velocity>",
            "torque" => "the file has no <limit effort>, or effort = 0",
            _ => "the file has no <limit acceleration>, which URDF before 1.2 cannot state",
        };
        warnings.push(Warning {
            loc: Loc::parse(option),
            message: format!(
                "{who} ({file}, and no {option} is given): the plan's joint {plural} are \
                 unlimited. Give {option} = ... ({unit}, one value or one per joint) in \
                 [robot], or {option}=... to Robot.from_urdf"
            ),
        });
    }
    Ok(ImportedSpec {
        spec: RobotSpec {
            name: urdf.name.clone(),
            convention: Convention::General,
            base,
            mount: mount.to_placement(),
            joints,
            tool: tool.to_placement(),
            base_shape,
            allowed_pairs: Vec::new(),
        },
        warnings,
    })
}

/// A revolute joint's angle limits from its `<limit>`: finite and lower < upper, else an
/// error that says what the file lacks and how to give them.
fn file_limits(j: &urdf_rs::Joint) -> Result<[f64; 2]> {
    let l = &j.limit;
    let how = format!(
        "give its angle limits (rad) with limits = {{\"{0}\" = [min, max]}} in the [robot] table, \
         or limits={{\"{0}\": (min, max)}} in Robot.from_urdf",
        j.name
    );
    let what = format!("joint '{}'", j.name);
    // urdf_rs reads a missing element as lower = upper = 0 with no velocity or effort.
    if *l == urdf_rs::JointLimit::default() {
        return Err(in_file(
            what,
            format!("is revolute but has no <limit> element, so no angle limits: {how}"),
        ));
    }
    if !(l.lower.is_finite() && l.upper.is_finite()) {
        return Err(in_file(
            what,
            format!(
                "has no finite angle limits in its <limit> (lower {}, upper {}): {how}",
                crate::error::round(l.lower, 4),
                crate::error::round(l.upper, 4)
            ),
        ));
    }
    if l.lower >= l.upper {
        return Err(in_file(
            what,
            format!(
                "has <limit lower=\"{}\" upper=\"{}\">, which leaves it no motion (lower must \
                 be below upper): {how}",
                crate::error::round(l.lower, 6),
                crate::error::round(l.upper, 6)
            ),
        ));
    }
    Ok([l.lower, l.upper])
}

/// Bytes of a URDF file at most (a robot of thousands of links is a few MB).
pub const MAX_URDF_BYTES: usize = 64 << 20;

/// How deep the elements of a URDF file may nest (a URDF needs 5: robot, link, visual,
/// geometry, mesh); the reader recurses per level.
pub const MAX_URDF_DEPTH: usize = 100;

/// The deepest nesting of elements in `text`, read as XML tags without recursion, stopping
/// once past `limit`. Malformed XML is left for the parser to report.
fn element_depth(text: &str, limit: usize) -> usize {
    let b = text.as_bytes();
    let find = |from: usize, pat: &[u8]| {
        b[from.min(b.len())..]
            .windows(pat.len())
            .position(|w| w == pat)
            .map_or(b.len(), |i| from + i + pat.len())
    };
    let (mut i, mut depth, mut deepest) = (0, 0usize, 0usize);
    while i < b.len() && deepest <= limit {
        if b[i] != b'<' {
            i += 1;
            continue;
        }
        let rest = &b[i..];
        if rest.starts_with(b"<!--") {
            i = find(i + 4, b"-->");
        } else if rest.starts_with(b"<![CDATA[") {
            i = find(i + 9, b"]]>");
        } else if rest.starts_with(b"<?") {
            i = find(i + 2, b"?>");
        } else if rest.starts_with(b"<!") {
            // A declaration (DOCTYPE), with an internal subset in brackets.
            let mut brackets = 0usize;
            i += 2;
            while i < b.len() && !(b[i] == b'>' && brackets == 0) {
                match b[i] {
                    b'[' => brackets += 1,
                    b']' => brackets = brackets.saturating_sub(1),
                    _ => {}
                }
                i += 1;
            }
            i += 1;
        } else if rest.starts_with(b"</") {
            depth = depth.saturating_sub(1);
            i = find(i + 2, b">");
        } else {
            // A start tag: attributes may hold '>' in quotes.
            i += 1;
            let mut quote = None;
            while i < b.len() {
                match (quote, b[i]) {
                    (None, b'"' | b'\'') => quote = Some(b[i]),
                    (Some(q), c) if c == q => quote = None,
                    (None, b'>') => break,
                    _ => {}
                }
                i += 1;
            }
            if !(i > 0 && b[i - 1] == b'/') {
                depth += 1;
                deepest = deepest.max(depth);
            }
            i += 1;
        }
    }
    deepest
}

/// Parses URDF text and builds the robot, without the import's warnings (see
/// [`import_urdf_str`]); errors name the link, joint or option.
pub fn robot_from_urdf_str(text: &str, options: &UrdfOptions) -> Result<Robot> {
    import_urdf_str(text, options).map(|i| i.robot)
}

/// Parses URDF text and builds the robot, with the import's warnings; errors name the link,
/// joint or option.
pub fn import_urdf_str(text: &str, options: &UrdfOptions) -> Result<Imported> {
    if text.len() > MAX_URDF_BYTES {
        return Err(Error::invalid(
            "urdf",
            format!(
                "the file has {} bytes, more than the {MAX_URDF_BYTES} a URDF file may have",
                text.len()
            ),
        ));
    }
    let depth = element_depth(text, MAX_URDF_DEPTH);
    if depth > MAX_URDF_DEPTH {
        return Err(Error::invalid(
            "urdf",
            format!("elements nest more than {MAX_URDF_DEPTH} deep (a URDF file needs 5)"),
        ));
    }
    let urdf = urdf_rs::read_from_string(text)
        .map_err(|e| Error::invalid("urdf", format!("not a valid URDF file: {e}")))?;
    let ImportedSpec { spec, warnings } = spec_from_urdf(&urdf, options)?;
    let names: Vec<String> = spec.joints.iter().map(|j| j.name.clone()).collect();
    let robot = Robot::new(spec).map_err(|e| match e {
        Error::Invalid { loc, message, file } => {
            // Name the joint as the file does, beside the description's field.
            let name = match loc.keys() {
                [Key::Field(f), Key::Index(k), ..] if f == "joints" => names.get(*k),
                _ => None,
            };
            let message = match name {
                Some(n) => format!("URDF joint '{n}': {message}"),
                None => message,
            };
            Error::Invalid { loc, message, file }
        }
        other => other,
    })?;
    Ok(Imported { robot, warnings })
}

/// Reads a URDF file, without the import's warnings (see [`import_urdf`]).
pub fn robot_from_urdf(path: impl AsRef<std::path::Path>, options: &UrdfOptions) -> Result<Robot> {
    import_urdf(path, options).map(|i| i.robot)
}

/// Reads a URDF file, with the import's warnings.
pub fn import_urdf(path: impl AsRef<std::path::Path>, options: &UrdfOptions) -> Result<Imported> {
    let file = path.as_ref();
    let name = file.display().to_string();
    let size = std::fs::metadata(file)
        .map_err(|e| Error::io(&name, e))?
        .len();
    if size > MAX_URDF_BYTES as u64 {
        return Err(Error::invalid(
            "urdf",
            format!(
                "the file has {size} bytes, more than the {MAX_URDF_BYTES} a URDF file may have"
            ),
        )
        .in_file(&name));
    }
    let text = std::fs::read_to_string(file).map_err(|e| Error::io(&name, e))?;
    let options = UrdfOptions {
        mesh_dir: options
            .mesh_dir
            .clone()
            .or_else(|| file.parent().map(|d| d.to_path_buf())),
        ..options.clone()
    };
    import_urdf_str(&text, &options).map_err(|e| e.in_file(&name))
}
