//! The general joint model: Denavit–Hartenberg descriptions converted at load, and their
//! general form, move exactly as the DH chain did.
use fbswarm::kinematics::Kinematics;
use fbswarm::robot::{Convention, Frame, Robot};
use fbswarm::rollout::{final_state, Integrator};
use fbswarm::trajectory::Trajectory;

use crate::common;
use common::random_robot;
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// Final base attitude (w, x, y, z), base position, and end-effector position at θ_f of a
/// 200-step rollout, followed by every link frame's origin at θ_f.
fn motion(robot: &Robot, seed: u64) -> Vec<f64> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let n = robot.dof();
    let th0: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
    let thf: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
    let c: Vec<f64> = (0..n).map(|_| rng.random_range(-0.5..0.5)).collect();
    let traj = Trajectory::joint(robot, &th0, &thf, &c, 1, 10.0).unwrap();
    let s = final_state(robot, &traj, 200, Integrator::Magnus6).unwrap();
    let kin = Kinematics::compute(robot, &thf, &Frame::identity());
    let mut out = vec![s.quat.w, s.quat.i, s.quat.j, s.quat.k];
    out.extend(s.pos.iter());
    out.extend(kin.end_effector.p.iter());
    for f in &kin.frames {
        out.extend(f.p.iter());
    }
    out
}

/// `motion` of the three robots of `robots()`, recorded with the DH chain before the general
/// joint model replaced it.
#[rustfmt::skip]
mod reference {
    pub const MOTION_0: &[f64] = &[0.9471710898523031, 0.2440298749949916, 0.17274237167935944, -0.11608798251550413, 0.006612819520044, 0.016263365541294317, -0.01806213222676889, -0.43145057391813246, 2.0029588352488377, 4.149205630440822, 0.0, 0.0, 0.75, 0.0, 0.0, 1.35, 0.0, 0.0, 1.35, -0.23048556803135695, 0.27197602542234256, 2.8070193699895443, -0.23048556803135695, 0.27197602542234256, 2.8070193699895443, -0.3620884196682006, 1.4645089885261915, 3.707322553007246, -0.3620884196682006, 1.4645089885261915, 3.707322553007246, -0.41163281556100906, 1.8491160218995102, 4.022953322602657];
    pub const MOTION_1: &[f64] = &[0.8525374790355036, -0.19036021774882314, 0.4861643746404834, -0.024228808654913055, 0.058022602003833385, 0.016301058667499868, -0.21809038102017597, 1.2514463052784288, -0.6082198120943887, -0.35714647098571817, -0.10311051109858371, 0.23343433617941356, 0.20876862792745254, 0.1222631620303459, -0.09204971669624179, -0.09726562897071334, 0.17137434873233087, -0.6053290065023538, -0.5268222331218493, 0.35817387253202954, -0.4706229371695907, -0.3804754044318565, 0.6735357976195138, -0.3111215765830174, -0.6149244627841205, 1.130302335467468, -0.4772644019514286, -0.5140319252278576, 1.3082287807129092, -0.22331163578481295, -0.36241445027180885, 1.351041690320641, -0.3436153141063036, -0.5143667181616511];
    pub const MOTION_2: &[f64] = &[0.9960209139687382, 0.0001666174440451521, 0.03619398903418729, 0.08143897306142862, 0.03165879787391947, -0.027880849062661243, -0.035951995398190856, 0.9275303926173126, -0.21182913714458082, 0.02438077714537018, 0.29331380614603253, -0.36764376471418214, -0.3991187240971673, -0.20198050928550942, -0.27107238729075633, -1.0348573602343891, -0.5152334661693853, -0.25574396101601826, -0.619023921565988, 0.18459702887590612, -0.1412410179221345, -0.13777536023741552, 0.5067188785564849, -0.16023088463363544, -0.42978395008338705, 0.05349018934057814, -0.20342502059271375, 0.12817754324037656, 0.670609505664563, -0.34635734489911124, 0.07259783541047622];
}

fn robots() -> [Robot; 3] {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    [
        Robot::default_robot(),
        random_robot(&mut rng, 7, Convention::Standard),
        random_robot(&mut rng, 6, Convention::Modified),
    ]
}

fn assert_close(a: &[f64], b: &[f64], tol: f64, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!((x - y).abs() <= tol, "{what}, entry {i}: {x} vs {y}");
    }
}

#[test]
fn dh_robots_move_as_the_dh_chain_did() {
    let reference = [
        reference::MOTION_0,
        reference::MOTION_1,
        reference::MOTION_2,
    ];
    for (i, (robot, want)) in robots().iter().zip(reference).enumerate() {
        assert_close(
            &motion(robot, 10 + i as u64),
            want,
            1e-12,
            &format!("robot {i}"),
        );
    }
}

#[test]
fn the_general_form_moves_as_its_dh_description() {
    for (i, robot) in robots().iter().enumerate() {
        let general = robot.to_general();
        assert_eq!(general.spec().convention, Convention::General);
        // Frames differ for standard DH (the general form's frames are {k−1}·RotZ(θ_k)), so
        // compare the base motion and the end effector only.
        let (a, b) = (
            motion(robot, 10 + i as u64),
            motion(&general, 10 + i as u64),
        );
        assert_close(&a[..10], &b[..10], 1e-12, &format!("robot {i}"));
        // Round trip of the general form, and its conversion is the identity.
        let again = Robot::from_json(&general.to_json()).unwrap();
        assert_eq!(again.spec(), general.spec());
        assert_eq!(general.to_general().spec(), general.spec());
    }
}

#[test]
fn general_axes_turn_their_links_about_the_axis() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(9);
    let robot = random_robot(&mut rng, 5, Convention::General);
    let n = robot.dof();
    let q: Vec<f64> = (0..n).map(|_| rng.random_range(-2.0..2.0)).collect();
    let k0 = Kinematics::compute(&robot, &q, &Frame::identity());
    for j in 0..n {
        // The axis in the base frame is the parent frame times origin times the given axis.
        let spec = &robot.spec().joints[j];
        let o = Frame::from_placement(spec.origin.as_ref().unwrap());
        let axis = nalgebra::Vector3::from(spec.axis.unwrap()).normalize();
        let parent = &k0.frames[j];
        let want = parent.r * o.r * axis;
        assert!((k0.axes[j] - want).norm() < 1e-12, "joint {j} axis");
        // Turning joint j by h turns every later frame about that line by h.
        let h = 0.3;
        let mut q2 = q.clone();
        q2[j] += h;
        let k1 = Kinematics::compute(&robot, &q2, &Frame::identity());
        let rot = nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(want), h);
        let point = parent.p + parent.r * o.p;
        for f in j + 1..=n {
            let moved = rot * (k0.frames[f].p - point) + point;
            assert!(
                (k1.frames[f].p - moved).norm() < 1e-12,
                "joint {j}, frame {f}"
            );
            assert!((k1.frames[f].r - rot * k0.frames[f].r).norm() < 1e-12);
        }
    }
}

#[test]
fn geometry_fields_must_match_the_convention() {
    let mut spec = Robot::default_robot().spec().clone();
    spec.joints[2].axis = Some([0.0, 0.0, 1.0]);
    let e = Robot::new(spec).unwrap_err().to_string();
    assert!(e.starts_with("joints[2].axis:"), "{e}");
    let mut spec = Robot::default_robot().to_general().spec().clone();
    spec.joints[4].axis = None;
    let e = Robot::new(spec.clone()).unwrap_err().to_string();
    assert!(e.starts_with("joints[4].axis:"), "{e}");
    spec.joints[4].axis = Some([0.0; 3]);
    let e = Robot::new(spec.clone()).unwrap_err().to_string();
    assert!(e.starts_with("joints[4].axis:"), "{e}");
    spec.joints[4].axis = Some([0.0, 0.0, 2.0]);
    spec.joints[1].d = Some(0.1);
    let e = Robot::new(spec).unwrap_err().to_string();
    assert!(e.starts_with("joints[1].d:"), "{e}");
}
