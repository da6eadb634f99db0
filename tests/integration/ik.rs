//! Inverse kinematics: solutions reach the pose (checked by forward kinematics), keep the
//! joint limits, are distinct, and the self-motion samples stay on the pose.
use fbswarm::ik::{self, IkOptions, DISTINCT, IK_TOLERANCE};
use fbswarm::kinematics::end_effector;
use fbswarm::quat;
use fbswarm::robot::{Frame, Robot};
use nalgebra::{Matrix3, Quaternion};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// Position (m) and attitude (rad) error of configuration q against `target`, from forward
/// kinematics alone.
fn pose_error(robot: &Robot, target: &Frame, q: &[f64]) -> (f64, f64) {
    let ee = end_effector(robot, q);
    let d = quat::from_rotation(&(target.r * ee.r.transpose()), &Quaternion::identity());
    (
        (ee.p - target.p).norm(),
        quat::rotation_angle(&Quaternion::identity(), &d),
    )
}

fn random_angles(robot: &Robot, rng: &mut Xoshiro256PlusPlus) -> Vec<f64> {
    let (lo, hi) = ik::joint_box(robot);
    (0..robot.dof())
        .map(|i| lo[i] + (hi[i] - lo[i]) * rng.random::<f64>())
        .collect()
}

#[test]
fn solutions_reach_random_poses_within_the_limits_and_are_distinct() {
    let robot = Robot::default_robot();
    let (lo, hi) = ik::joint_box(&robot);
    let near = vec![0.0, 0.5, 0.0, 1.0, 0.0, 0.5, 0.0];
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
    let mut counts = Vec::new();
    // The figure: 100 random reachable poses, at least 3 distinct solutions each.
    for _ in 0..100 {
        let target = end_effector(&robot, &random_angles(&robot, &mut rng));
        let sols = ik::solutions(&robot, &target, &near, &IkOptions::default()).unwrap();
        assert!(sols[0].reached(), "{:?}", sols[0]);
        for s in &sols {
            let (ep, ea) = pose_error(&robot, &target, &s.angles);
            assert!(ep <= IK_TOLERANCE && ea <= IK_TOLERANCE, "{ep:e} {ea:e}");
            // The reported residuals are the forward-kinematics ones.
            assert!((ep - s.position_error).abs() < 1e-14);
            for i in 0..robot.dof() {
                assert!(lo[i] <= s.angles[i] && s.angles[i] <= hi[i]);
            }
        }
        for (a, sa) in sols.iter().enumerate() {
            for sb in &sols[a + 1..] {
                let gap = sa
                    .angles
                    .iter()
                    .zip(&sb.angles)
                    .map(|(x, y)| (x - y).abs())
                    .fold(0.0, f64::max);
                assert!(gap > DISTINCT, "{gap}");
            }
        }
        counts.push(sols.len());
    }
    counts.sort();
    println!(
        "solutions per pose: min {} median {} max {}",
        counts[0], counts[50], counts[99]
    );
    assert!(counts[0] >= 3, "{counts:?}");
}

#[test]
fn self_motion_samples_stay_on_the_pose_and_move_the_arm() {
    let robot = Robot::default_robot();
    let q = vec![0.8, 0.9, -0.5, 1.4, 0.6, 0.9, 0.4];
    let target = end_effector(&robot, &q);
    let walk = ik::self_motion(&robot, &target, &q, &IkOptions::default(), 0.2);
    assert!(walk.len() >= 5, "{}", walk.len());
    let (lo, hi) = ik::joint_box(&robot);
    let mut farthest: f64 = 0.0;
    for s in &walk {
        let (ep, ea) = pose_error(&robot, &target, &s.angles);
        assert!(ep <= IK_TOLERANCE && ea <= IK_TOLERANCE, "{ep:e} {ea:e}");
        for i in 0..7 {
            assert!(lo[i] <= s.angles[i] && s.angles[i] <= hi[i]);
        }
        let d = s
            .angles
            .iter()
            .zip(&q)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        farthest = farthest.max(d);
    }
    assert!(farthest > 0.5, "{farthest}");
}

#[test]
fn an_unreachable_pose_gives_the_best_attempt_with_its_residual() {
    let robot = Robot::default_robot();
    let target = Frame {
        r: Matrix3::identity(),
        p: nalgebra::Vector3::new(50.0, 0.0, 0.0),
    };
    let sols = ik::solutions(&robot, &target, &[0.0; 7], &IkOptions::default()).unwrap();
    assert_eq!(sols.len(), 1);
    assert!(!sols[0].reached() && sols[0].position_error > 40.0);
}

#[test]
fn malformed_targets_and_options_name_the_field() {
    let robot = Robot::default_robot();
    let mut target = end_effector(&robot, &[0.0; 7]);
    target.r[(0, 0)] = 2.0;
    let e = ik::solutions(&robot, &target, &[0.0; 7], &IkOptions::default()).unwrap_err();
    assert!(e.to_string().contains("target.rotation"), "{e}");
    let target = end_effector(&robot, &[0.0; 7]);
    let e = ik::solutions(&robot, &target, &[0.0; 6], &IkOptions::default()).unwrap_err();
    assert!(e.to_string().contains("near"), "{e}");
    let bad = IkOptions {
        step: 0.0,
        ..IkOptions::default()
    };
    let e = ik::solutions(&robot, &target, &[0.0; 7], &bad).unwrap_err();
    assert!(e.to_string().contains("step"), "{e}");
}

#[test]
fn solutions_are_deterministic_on_any_thread_count() {
    let robot = Robot::default_robot();
    let target = end_effector(&robot, &[0.3, 0.2, -0.4, 1.0, 0.5, -0.3, 0.2]);
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| ik::solutions(&robot, &target, &[0.0; 7], &IkOptions::default()).unwrap());
    let two = ik::solutions(&robot, &target, &[0.0; 7], &IkOptions::default()).unwrap();
    assert_eq!(one, two);
}
