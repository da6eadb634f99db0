//! Collision geometry of a robot and signed distances between its bodies, with their
//! derivatives with respect to the joint angles.
//!
//! Bodies are the base (index 0) and links 1..n. On a free-floating robot the links move with
//! the base, so every distance between two of its bodies is a function of θ alone, computed
//! here in the base frame. Distances come from `parry3d-f64` (GJK/EPA and closed forms):
//! positive when apart, minus the penetration depth when overlapping, with a witness point on
//! each body and the unit normal n from the first to the second. For witness points p_a and
//! p_b fixed to their bodies, d = n · (p_b − p_a), and turning joint i moves a point p of a
//! body beyond it by z_i × (p − a_i) per radian, so
//!
//! ∂d/∂θ_i = n · (z_i × (p_b − a_i) [i moves b] − z_i × (p_a − a_i) [i moves a]).
//!
//! Pairs checked: every two bodies with shapes, except those that meet at a joint (each body
//! with a shape and the nearest body before it in the chain with a shape, across links that
//! have none) and the description's `allowed_pairs`.
use nalgebra::{Matrix3, Vector3};
use parry3d_f64::math::{Matrix, Pose, Rotation, Vector};
use parry3d_f64::query;
use parry3d_f64::shape::{Ball, Capsule, ConvexPolyhedron, Cuboid, Cylinder, Segment, Shape as _};

use crate::kinematics::for_each_link;
use crate::robot::{Frame, Robot, RobotSpec, Shape};

/// A shape as the distance queries take it.
#[derive(Clone, Debug)]
pub enum Solid {
    Ball(Ball),
    Capsule(Capsule),
    Cuboid(Cuboid),
    Cylinder(Cylinder),
    Convex(ConvexPolyhedron),
}

impl Solid {
    fn shape(&self) -> &dyn parry3d_f64::shape::Shape {
        match self {
            Solid::Ball(s) => s,
            Solid::Capsule(s) => s,
            Solid::Cuboid(s) => s,
            Solid::Cylinder(s) => s,
            Solid::Convex(s) => s,
        }
    }
}

/// The convex hull of `points`, or None when they span no solid.
pub fn hull(points: &[[f64; 3]]) -> Option<ConvexPolyhedron> {
    if points.len() < 4 {
        return None;
    }
    let pts: Vec<Vector> = points
        .iter()
        .map(|p| Vector::new(p[0], p[1], p[2]))
        .collect();
    let h = ConvexPolyhedron::from_convex_hull(&pts)?;
    (h.mass_properties(1.0).mass() > 0.0).then_some(h)
}

/// One shape fixed to a body: its pose in the body's frame (the base frame for the base, the
/// chain frame J_k for link k) and the solid the queries use.
#[derive(Clone, Debug)]
pub struct Part {
    pub body: usize,
    pub pose: Frame,
    pub solid: Solid,
    /// The description's shape, for reporting and drawing.
    pub shape: Shape,
    /// For a capsule, a convex polyhedron around it (see [`rounded_hull`]) that stands for it
    /// when its axis meets the other shape.
    pub deep: Option<ConvexPolyhedron>,
}

/// Points per ring of [`rounded_hull`].
const RING: usize = 24;

/// A convex polyhedron through points of a capsule's surface (rings of [`RING`] points at
/// latitudes 0°, 30° and 60° of both caps, and the poles), inside it by at most
/// r (1 − cos 15°) ≈ 3.4% of the radius. parry's contact of capsules whose axes meet reports no overlap
/// (measured: 1e-17 m for two capsules of radius 0.08 m crossing at their ends); the
/// polyhedron's EPA gives the depth there.
fn rounded_hull(c: &Capsule) -> Option<ConvexPolyhedron> {
    let (a, b, r) = (c.segment.a, c.segment.b, c.radius);
    let axis = (b - a).normalize_or(Vector::Z);
    let u = axis.any_orthonormal_vector();
    let v = axis.cross(u);
    let mut pts = vec![a - axis * r, b + axis * r];
    for (centre, side) in [(a, -1.0), (b, 1.0)] {
        for lat in [
            0.0,
            std::f64::consts::FRAC_PI_6,
            std::f64::consts::FRAC_PI_3,
        ] {
            for k in 0..RING {
                let phi = 2.0 * std::f64::consts::PI * k as f64 / RING as f64;
                let ring = (u * phi.cos() + v * phi.sin()) * (r * f64::cos(lat));
                pts.push(centre + ring + axis * (side * r * f64::sin(lat)));
            }
        }
    }
    ConvexPolyhedron::from_convex_hull(&pts)
}

/// A robot's collision geometry: its parts and the body pairs that are checked.
#[derive(Clone, Debug, Default)]
pub struct Geometry {
    /// Body names: `base`, then the links'.
    pub names: Vec<String>,
    pub parts: Vec<Part>,
    /// Checked pairs (a < b), in order.
    pub pairs: Vec<(usize, usize)>,
}

/// RotX(π/2): takes y, the axis of parry's cylinders and capsules, to z, theirs in a
/// description.
fn y_to_z() -> Frame {
    Frame {
        r: Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0),
        p: Vector3::zeros(),
    }
}

impl Geometry {
    /// The geometry of a validated description; `link_frames[k]` places link k's description
    /// frame {k} in its chain frame J_k.
    pub fn new(spec: &RobotSpec, link_frames: &[Frame]) -> Geometry {
        let mut parts = Vec::new();
        let mut add = |body: usize, frame: &Frame, s: &Shape| {
            let at = frame.compose(&Frame::from_placement(s.origin()));
            let (pose, solid) = match s {
                Shape::Sphere { radius, .. } => (at, Solid::Ball(Ball::new(*radius))),
                Shape::Capsule { radius, length, .. } => {
                    (at, Solid::Capsule(Capsule::new_z(0.5 * length, *radius)))
                }
                Shape::Cylinder { radius, length, .. } => (
                    at.compose(&y_to_z()),
                    Solid::Cylinder(Cylinder::new(0.5 * length, *radius)),
                ),
                Shape::Box { size, .. } => (
                    at,
                    Solid::Cuboid(Cuboid::new(Vector::new(
                        0.5 * size[0],
                        0.5 * size[1],
                        0.5 * size[2],
                    ))),
                ),
                Shape::Convex { points, .. } => (
                    at,
                    Solid::Convex(hull(points).expect("validated shapes span a solid")),
                ),
            };
            let deep = match &solid {
                Solid::Capsule(c) => rounded_hull(c),
                _ => None,
            };
            parts.push(Part {
                body,
                pose,
                solid,
                shape: s.clone(),
                deep,
            });
        };
        for s in &spec.base_shape {
            add(0, &Frame::identity(), s);
        }
        for (k, j) in spec.joints.iter().enumerate() {
            for s in &j.link.shapes {
                add(k + 1, &link_frames[k], s);
            }
        }
        let names = spec.body_names();
        let shaped: Vec<usize> = (0..names.len())
            .filter(|b| parts.iter().any(|p| p.body == *b))
            .collect();
        let index = |name: &str| names.iter().position(|n| n == name);
        let allowed: Vec<(usize, usize)> = spec
            .allowed_pairs
            .iter()
            .filter_map(|[a, b]| Some(ordered(index(a)?, index(b)?)))
            .chain(shaped.windows(2).map(|w| (w[0], w[1])))
            .collect();
        let mut pairs = Vec::new();
        for (i, &a) in shaped.iter().enumerate() {
            for &b in &shaped[i + 1..] {
                if !allowed.contains(&(a, b)) {
                    pairs.push((a, b));
                }
            }
        }
        Geometry {
            names,
            parts,
            pairs,
        }
    }

    /// Whether the robot has any shape.
    pub fn is_empty(&self) -> bool {
        self.parts.is_empty()
    }

    /// The name of a pair, "link3–base" style ("a and b").
    pub fn pair_name(&self, pair: (usize, usize)) -> String {
        format!("{} and {}", self.names[pair.0], self.names[pair.1])
    }
}

/// A part's pose as its description gives it (without the turn that puts a cylinder's
/// axis on parry's y), in its body's frame.
pub fn description_pose(part: &Part) -> Frame {
    match part.shape {
        Shape::Cylinder { .. } => {
            let t = y_to_z();
            part.pose.compose(&Frame {
                r: t.r.transpose(),
                p: Vector3::zeros(),
            })
        }
        _ => part.pose,
    }
}

fn ordered(a: usize, b: usize) -> (usize, usize) {
    (a.min(b), a.max(b))
}

/// The body frames of a configuration (base frame): the base's (identity) and each link's
/// chain frame J_k, with the joint axes and a point on each.
#[derive(Clone, Debug)]
pub struct Posture {
    pub frames: Vec<Frame>,
    pub axes: Vec<Vector3<f64>>,
    pub points: Vec<Vector3<f64>>,
}

impl Posture {
    pub fn new(robot: &Robot, q: &[f64]) -> Posture {
        let n = robot.dof();
        let mut frames = Vec::with_capacity(n + 1);
        let mut axes = Vec::with_capacity(n);
        let mut points = Vec::with_capacity(n);
        frames.push(Frame::identity());
        for_each_link(robot, q, |_, l| {
            frames.push(*l.frame);
            axes.push(l.axis);
            points.push(l.axis_point);
        });
        Posture {
            frames,
            axes,
            points,
        }
    }

    /// ∂d/∂θ of a pair's signed distance into `out` (length n), from its witness points
    /// (zero for a distance that is only a bound).
    pub fn gradient(&self, d: &PairDistance, out: &mut [f64]) {
        let (a, b) = d.pair;
        if !d.exact {
            out.fill(0.0);
            return;
        }
        for (i, o) in out.iter_mut().enumerate() {
            // Joint i moves bodies i + 1 and beyond.
            let moves = |body: usize| i < body;
            let vel = |p: &Vector3<f64>| self.axes[i].cross(&(p - self.points[i]));
            let mut g = 0.0;
            if moves(b) {
                g += d.normal.dot(&vel(&d.points[1]));
            }
            if moves(a) {
                g -= d.normal.dot(&vel(&d.points[0]));
            }
            *o = g;
        }
    }
}

/// The signed distance between two bodies, their witness points (base frame) and the unit
/// normal from the first to the second.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairDistance {
    pub pair: (usize, usize),
    pub distance: f64,
    pub points: [Vector3<f64>; 2],
    pub normal: Vector3<f64>,
    /// False when `distance` is only a lower bound (see [`distances_within`]).
    pub exact: bool,
}

fn to_pose(f: &Frame) -> Pose {
    let m = Matrix::from_cols_slice(f.r.as_slice());
    Pose::from_parts(Vector::new(f.p.x, f.p.y, f.p.z), Rotation::from_mat3(&m))
}

fn from_vec(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

/// Farthest apart that a query reports witness points for (m).
const PREDICTION: f64 = 1e7;

/// A capsule's segment and radius: GJK converges exactly on the segment, which is
/// polyhedral, and only to its tolerance on the curved capsule.
fn core(solid: &Solid) -> Option<(Segment, f64)> {
    match solid {
        Solid::Capsule(c) => Some((c.segment, c.radius)),
        _ => None,
    }
}

/// The distance of two parts of which one or both are capsules, from their segments: the
/// segments' distance less the radii, along the same normal; None when neither is a capsule
/// or the segments meet (deep overlap: the shapes themselves answer).
fn cored_distance(
    pa: &Pose,
    a: &Part,
    pb: &Pose,
    b: &Part,
) -> Option<(f64, [Vector3<f64>; 2], Vector3<f64>)> {
    let (ca, cb) = (core(&a.solid), core(&b.solid));
    if ca.is_none() && cb.is_none() {
        return None;
    }
    let ga: &dyn parry3d_f64::shape::Shape = match &ca {
        Some((seg, _)) => seg,
        None => a.solid.shape(),
    };
    let gb: &dyn parry3d_f64::shape::Shape = match &cb {
        Some((seg, _)) => seg,
        None => b.solid.shape(),
    };
    let cores = support_contact(pa, ga, pb, gb);
    if let (Some((sa, ra)), Some((sb, rb)), true) = (&ca, &cb, cores.is_none_or(|c| c.dist <= 0.0))
    {
        // Axes that meet: two segments are apart after any small move along the normal to
        // both, so the capsules overlap by exactly the sum of their radii.
        let (a0, a1) = (pa.transform_point(sa.a), pa.transform_point(sa.b));
        let (b0, b1) = (pb.transform_point(sb.a), pb.transform_point(sb.b));
        let n = (a1 - a0).cross(b1 - b0).normalize_or(Vector::Z);
        let p = cores.map_or((a0 + a1) * 0.5, |c| c.point1);
        return Some((-(ra + rb), [from_vec(p), from_vec(p)], from_vec(n)));
    }
    if cores.is_none_or(|c| c.dist <= 0.0) {
        // Meeting cores: EPA on the polyhedra around the capsules.
        let ga: &dyn parry3d_f64::shape::Shape = match &a.deep {
            Some(h) => h,
            None => a.solid.shape(),
        };
        let gb: &dyn parry3d_f64::shape::Shape = match &b.deep {
            Some(h) => h,
            None => b.solid.shape(),
        };
        let c = support_contact(pa, ga, pb, gb)?;
        return Some((
            c.dist,
            [from_vec(c.point1), from_vec(c.point2)],
            from_vec(c.normal1),
        ));
    }
    let c = cores?;
    let (ra, rb) = (ca.map_or(0.0, |c| c.1), cb.map_or(0.0, |c| c.1));
    let n = from_vec(c.normal1);
    Some((
        c.dist - ra - rb,
        [from_vec(c.point1) + n * ra, from_vec(c.point2) - n * rb],
        n,
    ))
}

/// GJK (EPA when they overlap) between two convex shapes, placed: parry's general path for
/// support-mapped shapes, in the base frame.
fn support_contact(
    pa: &Pose,
    a: &dyn parry3d_f64::shape::Shape,
    pb: &Pose,
    b: &dyn parry3d_f64::shape::Shape,
) -> Option<query::Contact> {
    let (sa, sb) = (a.as_support_map()?, b.as_support_map()?);
    let mut c =
        query::contact::contact_support_map_support_map(&pa.inv_mul(pb), sa, sb, PREDICTION)?;
    c.transform_by_mut(pa, pb);
    Some(c)
}

/// The signed distance between two placed parts.
fn part_distance(
    pa: &Pose,
    a: &Part,
    pb: &Pose,
    b: &Part,
) -> Option<(f64, [Vector3<f64>; 2], Vector3<f64>)> {
    if let Some(found) = cored_distance(pa, a, pb, b) {
        return Some(found);
    }
    let c = query::contact(pa, a.solid.shape(), pb, b.solid.shape(), PREDICTION).ok()??;
    Some((
        c.dist,
        [from_vec(c.point1), from_vec(c.point2)],
        from_vec(c.normal1),
    ))
}

/// The signed distance of every checked pair at a posture (the least over their parts).
pub fn distances(geometry: &Geometry, posture: &Posture) -> Vec<PairDistance> {
    distances_within(geometry, posture, f64::INFINITY)
}

/// The distance between two axis-aligned boxes, a lower bound of their contents' (m).
fn aabb_gap(a: &parry3d_f64::bounding_volume::Aabb, b: &parry3d_f64::bounding_volume::Aabb) -> f64 {
    let gap = (a.mins - b.maxs).max(b.mins - a.maxs).max(Vector::ZERO);
    gap.length()
}

/// [`distances`], exact for the pairs that may be closer than `cutoff` (m); a pair whose
/// bounding boxes are farther apart than that gets their distance, a lower bound, with
/// `exact` false (and no witness points).
pub fn distances_within(geometry: &Geometry, posture: &Posture, cutoff: f64) -> Vec<PairDistance> {
    let poses: Vec<Pose> = geometry
        .parts
        .iter()
        .map(|p| to_pose(&posture.frames[p.body].compose(&p.pose)))
        .collect();
    let boxes: Vec<_> = geometry
        .parts
        .iter()
        .zip(&poses)
        .map(|(p, pose)| p.solid.shape().compute_aabb(pose))
        .collect();
    geometry
        .pairs
        .iter()
        .map(|&(a, b)| {
            let mut best = PairDistance {
                pair: (a, b),
                distance: f64::INFINITY,
                points: [Vector3::zeros(); 2],
                normal: Vector3::zeros(),
                exact: true,
            };
            for (i, pa) in geometry
                .parts
                .iter()
                .enumerate()
                .filter(|(_, p)| p.body == a)
            {
                for (j, pb) in geometry
                    .parts
                    .iter()
                    .enumerate()
                    .filter(|(_, p)| p.body == b)
                {
                    let gap = aabb_gap(&boxes[i], &boxes[j]);
                    if gap > cutoff {
                        if gap < best.distance {
                            best.distance = gap;
                            best.exact = false;
                        }
                        continue;
                    }
                    if let Some((d, points, normal)) = part_distance(&poses[i], pa, &poses[j], pb) {
                        if d < best.distance {
                            best = PairDistance {
                                pair: (a, b),
                                distance: d,
                                points,
                                normal,
                                exact: true,
                            };
                        }
                    }
                }
            }
            best
        })
        .collect()
}

/// The least signed distance over the checked pairs at θ = `q`, with its pair, and its
/// gradient ∂d/∂θ; None when the robot has no checked pair.
pub fn clearance(robot: &Robot, q: &[f64]) -> Option<(PairDistance, Vec<f64>)> {
    let posture = Posture::new(robot, q);
    let least = distances(&robot.geometry, &posture)
        .into_iter()
        .min_by(|a, b| a.distance.total_cmp(&b.distance))?;
    let mut g = vec![0.0; robot.dof()];
    posture.gradient(&least, &mut g);
    Some((least, g))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_robot_checks_the_six_pairs_that_do_not_meet_at_a_joint() {
        let r = Robot::default_robot();
        let g = &r.geometry;
        let names: Vec<String> = g.pairs.iter().map(|p| g.pair_name(*p)).collect();
        assert_eq!(
            names,
            [
                "base and link3",
                "base and link5",
                "base and link7",
                "link1 and link5",
                "link1 and link7",
                "link3 and link7"
            ]
        );
    }

    #[test]
    fn gradient_matches_central_differences() {
        let r = Robot::default_robot();
        let q = [0.3, 1.9, -0.4, 2.0, 0.7, 1.2, 0.2];
        let (d, g) = clearance(&r, &q).unwrap();
        let h = 1e-6;
        for i in 0..7 {
            let dist = |s: f64| {
                let mut p = q;
                p[i] += s;
                let post = Posture::new(&r, &p);
                distances(&r.geometry, &post)
                    .into_iter()
                    .find(|x| x.pair == d.pair)
                    .unwrap()
                    .distance
            };
            let fd = (dist(h) - dist(-h)) / (2.0 * h);
            assert!((fd - g[i]).abs() < 1e-6, "joint {i}: {fd} vs {}", g[i]);
        }
    }
}
