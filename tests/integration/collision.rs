//! Signed distances and their gradients against closed forms, on one-joint robots whose link
//! swings a shape about a vertical axis 1 m from the base's centre: the link's shape sits at
//! l along x of the link frame, so its centre is c(θ) = (1 + l cos θ, l sin θ, 0).
use fbswarm::collision::{self, Posture};
use fbswarm::robot::{Base, Convention, Joint, Link, Placement, Robot, RobotSpec, Shape};

const L: f64 = 0.4;

fn at(x: f64, y: f64, z: f64) -> Placement {
    Placement {
        position: [x, y, z],
        ..Placement::default()
    }
}

fn robot(base: Shape, link: Shape, allowed: Vec<[String; 2]>) -> Robot {
    let inertia = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let link = Link {
        shapes: vec![link],
        ..Link::new(5.0, [L, 0.0, 0.0], inertia)
    };
    let joints = vec![Joint::dh(0.0, 0.0, 0.0, [-3.0, 3.0], link)];
    Robot::new(RobotSpec {
        name: String::new(),
        convention: Convention::Standard,
        base: Base {
            mass: 100.0,
            inertia: [[10.0, 0.0, 0.0], [0.0, 10.0, 0.0], [0.0, 0.0, 10.0]],
        },
        mount: at(1.0, 0.0, 0.0),
        joints,
        tool: Placement::default(),
        base_shape: vec![base],
        allowed_pairs: allowed,
    })
    .unwrap()
}

fn centre(theta: f64) -> [f64; 3] {
    [1.0 + L * theta.cos(), L * theta.sin(), 0.0]
}

/// The distance from point `c` to the box of half sides `half` centred at the origin.
fn box_gap(c: [f64; 3], half: [f64; 3]) -> f64 {
    (0..3)
        .map(|i| (c[i].abs() - half[i]).max(0.0).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// A pair's distance and ∂d/∂θ at θ, and the central difference of the distance.
fn check(r: &Robot, theta: f64, expected: impl Fn(f64) -> f64) {
    let post = Posture::new(r, &[theta]);
    let d = collision::distances(&r.geometry, &post);
    assert_eq!(d.len(), 1);
    let exact = expected(theta);
    assert!(
        (d[0].distance - exact).abs() < 1e-9,
        "θ = {theta}: {} vs {exact}",
        d[0].distance
    );
    let mut g = [0.0];
    post.gradient(&d[0], &mut g);
    let h = 1e-6;
    let fd = (expected(theta + h) - expected(theta - h)) / (2.0 * h);
    assert!(
        (g[0] - fd).abs() < 1e-7,
        "θ = {theta}: ∂d/∂θ {} vs {fd}",
        g[0]
    );
}

fn checked(base: Shape, link: Shape) -> Robot {
    let mut r = robot(base, link, Vec::new());
    // One joint: the base and the link meet at it and are allowed by default; check them.
    r.geometry.pairs = vec![(0, 1)];
    r
}

#[test]
fn sphere_to_sphere_is_the_centre_distance_less_the_radii() {
    let r = checked(
        Shape::Sphere {
            radius: 0.3,
            origin: Placement::default(),
        },
        Shape::Sphere {
            radius: 0.2,
            origin: at(L, 0.0, 0.0),
        },
    );
    for theta in [-2.5, -1.0, 0.0, 0.7, 2.0, 2.9] {
        check(&r, theta, |t| {
            let c = centre(t);
            (c[0] * c[0] + c[1] * c[1]).sqrt() - 0.5
        });
    }
}

#[test]
fn parallel_capsules_are_their_axes_distance_less_the_radii() {
    // Both along z and overlapping in height: the distance between their axes.
    let r = checked(
        Shape::Capsule {
            radius: 0.25,
            length: 1.0,
            origin: Placement::default(),
        },
        Shape::Capsule {
            radius: 0.1,
            length: 0.4,
            origin: at(L, 0.0, 0.2),
        },
    );
    for theta in [-2.0, -0.5, 0.3, 1.5, 2.8] {
        check(&r, theta, |t| {
            let c = centre(t);
            (c[0] * c[0] + c[1] * c[1]).sqrt() - 0.35
        });
    }
}

#[test]
fn box_to_sphere_is_the_distance_to_the_box_less_the_radius() {
    let half = [0.3, 0.2, 0.5];
    let r = checked(
        Shape::Box {
            size: [0.6, 0.4, 1.0],
            origin: Placement::default(),
        },
        Shape::Sphere {
            radius: 0.1,
            origin: at(L, 0.0, 0.0),
        },
    );
    for theta in [-2.2, -1.2, 0.0, 1.0, 2.4] {
        check(&r, theta, |t| box_gap(centre(t), half) - 0.1);
    }
}

#[test]
fn overlapping_spheres_have_minus_their_penetration_depth() {
    let r = checked(
        Shape::Sphere {
            radius: 1.0,
            origin: Placement::default(),
        },
        Shape::Sphere {
            radius: 0.3,
            origin: at(L, 0.0, 0.0),
        },
    );
    // θ = π: the centre is 0.6 m from the base's, 0.7 m inside the sum of the radii.
    check(&r, 3.0, |t| {
        let c = centre(t);
        (c[0] * c[0] + c[1] * c[1]).sqrt() - 1.3
    });
}

#[test]
fn a_convex_hull_is_the_shape_its_vertices_span() {
    // A box's corners and points inside it: the hull is the box.
    let mut points = Vec::new();
    for i in 0..8 {
        let s = |b: usize| if i & (1 << b) == 0 { -1.0 } else { 1.0 };
        points.push([0.3 * s(0), 0.2 * s(1), 0.5 * s(2)]);
    }
    points.extend([[0.0, 0.0, 0.0], [0.1, -0.1, 0.2], [-0.2, 0.15, -0.4]]);
    let hull = collision::hull(&points).unwrap();
    assert_eq!(hull.points().len(), 8);
    let r = checked(
        Shape::Convex {
            points,
            origin: Placement::default(),
        },
        Shape::Sphere {
            radius: 0.1,
            origin: at(L, 0.0, 0.0),
        },
    );
    let half = [0.3, 0.2, 0.5];
    check(&r, 0.9, |t| box_gap(centre(t), half) - 0.1);
    // Points in one plane span no solid.
    assert!(
        collision::hull(&[[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]]).is_none()
    );
}

#[test]
fn bodies_that_meet_at_a_joint_and_allowed_pairs_are_not_checked() {
    let ball = |x: f64| Shape::Sphere {
        radius: 0.1,
        origin: at(x, 0.0, 0.0),
    };
    // The base and its only link meet at the joint: nothing to check.
    let r = robot(ball(0.0), ball(L), Vec::new());
    assert!(r.geometry.pairs.is_empty());
    assert!(collision::clearance(&r, &[0.0]).is_none());
    // The default robot: listing a pair removes it.
    let mut spec = fbswarm::robot::default_spec();
    let before = Robot::new(spec.clone()).unwrap().geometry.pairs.len();
    spec.allowed_pairs = vec![["link7".into(), "base".into()]];
    let r = Robot::new(spec).unwrap();
    assert_eq!(r.geometry.pairs.len(), before - 1);
    assert!(!r.geometry.pairs.contains(&(0, 7)));
    for (a, b) in &r.geometry.pairs {
        assert!(b - a > 1, "adjacent bodies {a} and {b} are checked");
    }
}

#[test]
fn an_unknown_body_in_the_allowed_pairs_is_an_error_naming_it() {
    let mut spec = fbswarm::robot::default_spec();
    spec.allowed_pairs = vec![["base".into(), "gripper".into()]];
    let e = Robot::new(spec).unwrap_err().to_string();
    assert!(e.starts_with("allowed_pairs[0][1]:"), "{e}");
    assert!(e.contains("gripper"), "{e}");
}
