//! DESIGN §3's default robot.
use std::f64::consts::FRAC_PI_2;

use super::geometry::Shape;
use super::spec::{Base, Convention, Joint, Link, Mat3, Placement, RobotSpec, IDENTITY};

pub(crate) fn diag(a: f64, b: f64, c: f64) -> Mat3 {
    [[a, 0.0, 0.0], [0.0, b, 0.0], [0.0, 0.0, c]]
}

/// DESIGN §3's default robot description.
pub fn default_spec() -> RobotSpec {
    let alpha = [
        -FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, 0.0,
    ];
    let d = [0.6, 0.0, 1.5, 0.0, 1.5, 0.0, 0.5];
    let big = 170f64.to_radians();
    let small = 120f64.to_radians();
    let links = [
        (15.0, [0.0, 0.3, 0.0], diag(0.45, 0.075, 0.45)),
        (10.0, [0.0; 3], diag(0.09, 0.09, 0.09)),
        (30.0, [0.0, 0.75, 0.0], diag(5.625, 0.15, 5.625)),
        (10.0, [0.0; 3], diag(0.09, 0.09, 0.09)),
        (30.0, [0.0, 0.75, 0.0], diag(5.625, 0.15, 5.625)),
        (10.0, [0.0; 3], diag(0.09, 0.09, 0.09)),
        (15.0, [0.0, 0.0, -0.25], diag(0.3125, 0.3125, 0.075)),
    ];
    let joints = (0..7)
        .map(|k| {
            let lim = if k % 2 == 0 { big } else { small };
            let (mass, com, inertia) = links[k];
            Joint {
                name: format!("joint{}", k + 1),
                max_velocity: 0.2,
                max_acceleration: 0.1,
                ..Joint::dh(
                    alpha[k],
                    0.0,
                    d[k],
                    [-lim, lim],
                    Link {
                        name: format!("link{}", k + 1),
                        shapes: link_shape(k, alpha[k], d[k]).into_iter().collect(),
                        ..Link::new(mass, com, inertia)
                    },
                )
            }
        })
        .collect();
    RobotSpec {
        name: "fbswarm default 7-R arm".into(),
        convention: Convention::Standard,
        base: Base {
            mass: 400.0,
            inertia: diag(150.0, 150.0, 150.0),
        },
        mount: Placement {
            position: [0.0, 0.0, 0.75],
            rotation: IDENTITY,
        },
        joints,
        tool: Placement {
            position: [0.0, 0.0, 0.2],
            rotation: IDENTITY,
        },
        base_shape: vec![Shape::Box {
            size: [1.5; 3],
            origin: Placement::default(),
        }],
        // Bodies that meet at a joint are allowed without being listed.
        allowed_pairs: Vec::new(),
    }
}

/// DESIGN §3's link geometry: a capsule of radius 0.08 m along each non-zero d_k segment
/// (links 1, 3, 5), which runs along z_{k−1}, i.e. from −d_k (0, sin α_k, cos α_k) to the
/// origin of frame {k}; link 7 and the tool (0.2 m beyond it) are one capsule of radius
/// 0.06 m; links 2, 4 and 6 have no length and no shape.
fn link_shape(k: usize, alpha: f64, d: f64) -> Option<Shape> {
    const TOOL: f64 = 0.2;
    let (s, c) = alpha.sin_cos();
    // RotX(−α) takes z to (0, sin α, cos α).
    let along = [[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]];
    let (radius, from, to) = match k {
        6 => (0.06, -d, TOOL),
        _ if d > 0.0 => (0.08, -d, 0.0),
        _ => return None,
    };
    let mid = 0.5 * (from + to);
    Some(Shape::Capsule {
        radius,
        length: to - from,
        origin: Placement {
            position: [0.0, mid * s, mid * c],
            rotation: along,
        },
    })
}
