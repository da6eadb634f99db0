//! URDF import: a robot written out as URDF (with a link split across a fixed joint, a
//! massless mount frame and a tool frame) imports as the same physical system.
use fbswarm::kinematics::{end_effector, Kinematics};
use fbswarm::momentum::base_velocity;
use fbswarm::robot::{Convention, Frame, Robot, RobotSpec};
use fbswarm::urdf::{import_urdf_str, robot_from_urdf_str, UrdfOptions};
use nalgebra::{Matrix3, Rotation3, Vector3};

use crate::common;
use common::{random_robot, random_rotation};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

fn m3(a: &[[f64; 3]; 3]) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| a[i][j])
}

fn origin(p: &Vector3<f64>, r: &Matrix3<f64>) -> String {
    let (roll, pitch, yaw) = Rotation3::from_matrix_unchecked(*r).euler_angles();
    format!(
        "<origin xyz=\"{:e} {:e} {:e}\" rpy=\"{roll:e} {pitch:e} {yaw:e}\"/>",
        p.x, p.y, p.z
    )
}

/// `<inertial>` of mass m whose CoM sits at `com` and whose inertia about it is `i`, both in
/// the link frame, written with a rotated inertial frame `q`.
fn inertial(m: f64, com: &Vector3<f64>, i: &Matrix3<f64>, q: &Matrix3<f64>) -> String {
    let t = q.transpose() * i * q;
    format!(
        "<inertial>{}<mass value=\"{m:e}\"/><inertia ixx=\"{:e}\" ixy=\"{:e}\" ixz=\"{:e}\" \
         iyy=\"{:e}\" iyz=\"{:e}\" izz=\"{:e}\"/></inertial>",
        origin(com, q),
        t[(0, 0)],
        t[(0, 1)],
        t[(0, 2)],
        t[(1, 1)],
        t[(1, 2)],
        t[(2, 2)]
    )
}

/// The spec as URDF. Link `split` is written as two halves joined by a fixed joint.
fn to_urdf(spec: &RobotSpec, split: usize, rng: &mut impl Rng) -> String {
    let mut out = String::from("<robot name=\"written\">\n");
    let b = &spec.base;
    out += &format!(
        "<link name=\"base\">{}</link>\n",
        inertial(
            b.mass,
            &Vector3::zeros(),
            &m3(&b.inertia),
            &random_rotation(rng)
        )
    );
    out += "<link name=\"mount\"/>\n";
    let mount = Frame::from_placement(&spec.mount);
    out += &format!(
        "<joint name=\"mount_joint\" type=\"fixed\"><parent link=\"base\"/><child link=\"mount\"/>{}</joint>\n",
        origin(&mount.p, &mount.r)
    );
    let mut parent = "mount".to_string();
    for (k, j) in spec.joints.iter().enumerate() {
        let o = Frame::from_placement(j.origin.as_ref().unwrap());
        let axis = j.axis.unwrap();
        let link = format!("link{k}");
        let (m, c, i) = (j.link.mass, Vector3::from(j.link.com), m3(&j.link.inertia));
        if k == split {
            // Two halves at c ± δ whose sum is the link.
            let d = Vector3::new(0.01, -0.02, 0.015);
            let shift = m * (d.dot(&d) * Matrix3::identity() - d * d.transpose());
            let half = (i - shift) * 0.5;
            let f = Frame {
                r: random_rotation(rng),
                p: Vector3::new(0.1, 0.2, -0.1),
            };
            let c_b = f.r.transpose() * (c - d - f.p);
            out += &format!(
                "<link name=\"{link}\">{}</link>\n<link name=\"{link}b\">{}</link>\n\
                 <joint name=\"split\" type=\"fixed\"><parent link=\"{link}\"/><child link=\"{link}b\"/>{}</joint>\n",
                inertial(m / 2.0, &(c + d), &half, &random_rotation(rng)),
                inertial(m / 2.0, &c_b, &(f.r.transpose() * half * f.r), &random_rotation(rng)),
                origin(&f.p, &f.r)
            );
        } else {
            out += &format!(
                "<link name=\"{link}\">{}</link>\n",
                inertial(m, &c, &i, &random_rotation(rng))
            );
        }
        out += &format!(
            "<joint name=\"{}\" type=\"revolute\"><parent link=\"{parent}\"/><child link=\"{link}\"/>{}\
             <axis xyz=\"{:e} {:e} {:e}\"/><limit lower=\"{}\" upper=\"{}\" velocity=\"0.5\" effort=\"1\"/></joint>\n",
            format!("j{k}"),
            origin(&o.p, &o.r),
            axis[0],
            axis[1],
            axis[2],
            j.limits[0],
            j.limits[1]
        );
        parent = link;
    }
    let tool = Frame::from_placement(&spec.tool);
    out += &format!(
        "<link name=\"tool0\"/>\n<joint name=\"tool_joint\" type=\"fixed\"><parent link=\"{parent}\"/><child link=\"tool0\"/>{}</joint>\n",
        origin(&tool.p, &tool.r)
    );
    out + "</robot>\n"
}

/// The base CoM of the original sits at the base link's origin, so both robots share the base
/// frame; compare what the physics sees.
fn assert_same_system(a: &Robot, b: &Robot, rng: &mut impl Rng) {
    assert!((a.total_mass - b.total_mass).abs() < 1e-12);
    assert!((a.base_inertia - b.base_inertia).norm() < 1e-12);
    for _ in 0..5 {
        let n = a.dof();
        let q: Vec<f64> = (0..n).map(|_| rng.random_range(-2.0..2.0)).collect();
        let dq: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
        let (ea, eb) = (end_effector(a, &q), end_effector(b, &q));
        assert!((ea.p - eb.p).norm() < 1e-12, "{} vs {}", ea.p, eb.p);
        assert!((ea.r - eb.r).norm() < 1e-12);
        let (ka, kb) = (
            Kinematics::compute(a, &q, &Frame::identity()),
            Kinematics::compute(b, &q, &Frame::identity()),
        );
        assert!((ka.system_com - kb.system_com).norm() < 1e-12);
        let (ta, tb) = (base_velocity(a, &q, &dq), base_velocity(b, &q, &dq));
        assert!((ta.w - tb.w).norm() < 1e-12, "{} vs {}", ta.w, tb.w);
        assert!((ta.v - tb.v).norm() < 1e-12);
    }
}

#[test]
fn a_robot_written_as_urdf_imports_as_the_same_system() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(17);
    for trial in 0..4 {
        // URDF has no joint offsets.
        let mut spec = random_robot(&mut rng, 3 + trial, Convention::General)
            .spec()
            .clone();
        spec.joints.iter_mut().for_each(|j| j.offset = 0.0);
        let robot = Robot::new(spec).unwrap();
        let text = to_urdf(robot.spec(), trial % (3 + trial), &mut rng);
        let tip = UrdfOptions {
            tip_link: Some("tool0".into()),
            ..Default::default()
        };
        let imported = robot_from_urdf_str(&text, &tip).unwrap();
        assert_eq!(imported.dof(), robot.dof());
        assert_eq!(imported.spec().joints[0].name, "j0");
        assert_eq!(imported.max_velocity(), vec![0.5; robot.dof()]);
        assert_same_system(&robot, &imported, &mut rng);
    }
    // DH robots too, through their general form.
    let robot = Robot::default_robot();
    let text = to_urdf(robot.to_general().spec(), 2, &mut rng);
    let tip = UrdfOptions {
        tip_link: Some("tool0".into()),
        ..Default::default()
    };
    let imported = robot_from_urdf_str(&text, &tip).unwrap();
    assert_same_system(&robot, &imported, &mut rng);
}

const SMALL: &str = r#"<robot name="small">
  <link name="base"><inertial><mass value="100"/><inertia ixx="10" ixy="0" ixz="0" iyy="10" iyz="0" izz="10"/></inertial></link>
  <link name="l1"><inertial><origin xyz="0 0 0.2"/><mass value="5"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.05"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.3 0 0"/><mass value="3"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.08" iyz="0" izz="0.08"/></inertial></link>
  <link name="finger"><inertial><origin xyz="0.05 0 0"/><mass value="0.5"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
  <link name="tcp"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.5"/><axis xyz="0 0 1"/><limit lower="-2" upper="2" velocity="1" effort="1"/></joint>
  <joint name="j2" type="JOINT2"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.4" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/><limit lower="-2" upper="2" velocity="1" effort="1"/></joint>
  <joint name="grip" type="GRIP"><parent link="l2"/><child link="finger"/><origin xyz="0.6 0 0"/><axis xyz="1 0 0"/><limit lower="0" upper="0.04" velocity="1" effort="1"/></joint>
  <joint name="tcp_joint" type="fixed"><parent link="l2"/><child link="tcp"/><origin xyz="0.7 0 0"/></joint>
</robot>"#;

fn small(j2: &str, grip: &str) -> String {
    SMALL.replace("JOINT2", j2).replace("GRIP", grip)
}

fn err(text: &str, options: &UrdfOptions) -> String {
    robot_from_urdf_str(text, options).unwrap_err().to_string()
}

#[test]
fn side_branches_are_frozen_and_merged_and_the_tip_is_chosen() {
    let tcp = UrdfOptions {
        tip_link: Some("tcp".into()),
        ..Default::default()
    };
    let e = err(&small("revolute", "prismatic"), &UrdfOptions::default());
    assert!(
        e.contains("several leaves") && e.contains("'finger'") && e.contains("'tcp'"),
        "{e}"
    );
    let moving = robot_from_urdf_str(&small("revolute", "prismatic"), &tcp).unwrap();
    let fixed = robot_from_urdf_str(&small("revolute", "fixed"), &tcp).unwrap();
    assert_eq!(moving.spec(), fixed.spec());
    assert_eq!(moving.dof(), 2);
    let link2 = &moving.spec().joints[1].link;
    assert!((link2.mass - 3.5).abs() < 1e-15);
    // CoM of the merged link: (3·0.3 + 0.5·0.65) / 3.5 along x.
    assert!((link2.com[0] - (3.0 * 0.3 + 0.5 * 0.65) / 3.5).abs() < 1e-15);
    // The tool is the tcp frame: 0.7 m along x of link 2.
    let ee = end_effector(&moving, &[0.0, 0.0]);
    let want = Vector3::new(0.7, 0.0, 0.9);
    assert!((ee.p - want).norm() < 1e-12, "{}", ee.p);
    // A tip inside the chain ends it there.
    let short = UrdfOptions {
        tip_link: Some("l1".into()),
        ..Default::default()
    };
    assert_eq!(
        robot_from_urdf_str(&small("revolute", "fixed"), &short)
            .unwrap()
            .dof(),
        1
    );
}

#[test]
fn defaults_that_change_the_physics_are_warnings_and_a_missing_limit_an_error() {
    let tcp = UrdfOptions {
        tip_link: Some("tcp".into()),
        ..Default::default()
    };
    let locs = |text: &str, options: &UrdfOptions| -> Vec<String> {
        let imported = import_urdf_str(text, options).unwrap();
        imported
            .warnings
            .iter()
            .map(|w| w.loc.to_string())
            .collect()
    };
    // A 100 kg base under an 8.5 kg arm with velocity limits: only the accelerations are unstated.
    assert_eq!(
        locs(&small("revolute", "fixed"), &tcp),
        ["max_acceleration"]
    );
    let mut stated = tcp.clone();
    stated.max_acceleration = Some(vec![0.5]);
    assert!(locs(&small("revolute", "fixed"), &stated).is_empty());
    // A 1 kg root link is lighter than the arm; j2 without <limit velocity> is unlimited.
    let light = small("revolute", "fixed")
        .replacen(r#"<mass value="100"/>"#, r#"<mass value="1"/>"#, 1)
        .replacen(
            r#"<limit lower="-2" upper="2" velocity="1" effort="1"/></joint>
  <joint name="grip""#,
            r#"<limit lower="-2" upper="2" velocity="0" effort="1"/></joint>
  <joint name="grip""#,
            1,
        );
    let imported = import_urdf_str(&light, &stated).unwrap();
    let msgs: Vec<String> = imported.warnings.iter().map(|w| w.to_string()).collect();
    assert_eq!(msgs.len(), 2, "{msgs:?}");
    assert!(
        msgs[0].starts_with("base: the root link 'base' becomes the satellite base: 1 kg")
            && msgs[0].contains("the arm's 8.5 kg"),
        "{}",
        msgs[0]
    );
    assert!(
        msgs[1].starts_with("max_velocity: joint 'j2' has no velocity limit"),
        "{}",
        msgs[1]
    );
    // Without <limit>, a revolute joint has no angle limits: an error saying how to give them.
    let no_limit = small("revolute", "fixed").replacen(
        r#"<limit lower="-2" upper="2" velocity="1" effort="1"/>"#,
        "",
        1,
    );
    let e = err(&no_limit, &stated);
    assert!(
        e.starts_with("urdf: joint 'j1' is revolute but has no <limit> element")
            && e.contains(r#"limits = {"j1" = [min, max]}"#),
        "{e}"
    );
    let mut limits = stated.clone();
    limits.limits.insert("j1".into(), [-1.0, 1.0]);
    assert_eq!(
        robot_from_urdf_str(&no_limit, &limits)
            .unwrap()
            .lower_limits()[0],
        -1.0
    );
}

#[test]
fn bad_files_and_options_name_the_link_or_joint() {
    let tcp = UrdfOptions {
        tip_link: Some("tcp".into()),
        ..Default::default()
    };
    let e = err(&small("prismatic", "fixed"), &tcp);
    assert!(
        e.starts_with("urdf: joint 'j2'") && e.contains("prismatic"),
        "{e}"
    );
    let e = err(&small("continuous", "fixed"), &tcp);
    assert!(
        e.starts_with("urdf: joint 'j2'") && e.contains("continuous"),
        "{e}"
    );
    let mut limits = tcp.clone();
    limits.limits.insert("j2".into(), [-3.0, 3.0]);
    let r = robot_from_urdf_str(&small("continuous", "fixed"), &limits).unwrap();
    assert_eq!(r.upper_limits()[1], 3.0);
    let no_inertial = small("revolute", "fixed").replace(
        r#"<link name="l1"><inertial><origin xyz="0 0 0.2"/><mass value="5"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.05"/></inertial></link>"#,
        r#"<link name="l1"/>"#,
    );
    let e = err(&no_inertial, &tcp);
    assert!(
        e.starts_with("urdf: link 'l1'") && e.contains("no <inertial>"),
        "{e}"
    );
    let bad_inertia = small("revolute", "fixed").replace("izz=\"0.05\"", "izz=\"-0.05\"");
    let e = err(&bad_inertia, &tcp);
    assert!(e.starts_with("urdf: link 'l1' <inertial> inertia:"), "{e}");
    let e = err("<robot name=\"x\"><link name=\"a\"></robot>", &tcp);
    assert!(e.starts_with("urdf:"), "{e}");
    let e = err(
        &small("revolute", "fixed"),
        &UrdfOptions {
            base_link: Some("nowhere".into()),
            ..Default::default()
        },
    );
    assert!(e.starts_with("base_link:"), "{e}");
    let mut rates = tcp.clone();
    rates.max_acceleration = Some(vec![0.1, 0.2, 0.3]);
    let e = err(&small("revolute", "fixed"), &rates);
    assert!(e.starts_with("max_acceleration:"), "{e}");
    let mut bad_limits = tcp.clone();
    bad_limits.limits.insert("j2".into(), [1.0, -1.0]);
    let e = err(&small("revolute", "fixed"), &bad_limits);
    assert!(e.starts_with("joints[1].limits: URDF joint 'j2':"), "{e}");
}

#[test]
fn deeply_nested_elements_are_an_error_at_urdf_not_a_stack_overflow() {
    let tcp = UrdfOptions {
        tip_link: Some("tcp".into()),
        ..Default::default()
    };
    for depth in [200, 5_000, 20_000, 200_000] {
        let deep = small("revolute", "fixed").replace(
            "<link name=\"tcp\"/>",
            &format!(
                "<link name=\"tcp\">{}{}</link>",
                "<x>".repeat(depth),
                "</x>".repeat(depth)
            ),
        );
        let e = err(&deep, &tcp);
        assert!(e.starts_with("urdf:") && e.contains("nest"), "{depth}: {e}");
    }
    // Comments, declarations, CDATA and quoted '>' are not elements.
    let decorated = format!(
        "<?xml version=\"1.0\"?>\n<!DOCTYPE robot [<!ENTITY x \"<y>\">]>\n<!-- {} -->{}",
        "<x>".repeat(500),
        small("revolute", "fixed").replace(
            "<robot name=\"small\">",
            "<robot name=\"a > b\"><![CDATA[<x><x><x>]]>"
        )
    );
    let r = robot_from_urdf_str(&decorated, &tcp).unwrap();
    assert_eq!(r.dof(), 2);
}

/// SMALL with `count` massive links joined by fixed joints, as a chain from l2 to the tool
/// (`on_chain`) or as a side branch off l2.
fn with_fixed_links(count: usize, on_chain: bool) -> String {
    let mut links = String::new();
    let mut joints = String::new();
    let mut parent = "l2".to_string();
    for i in 0..count {
        let name = format!("f{i}");
        links += &format!(
            "<link name=\"{name}\"><inertial><mass value=\"0.001\"/><inertia ixx=\"1e-6\" ixy=\"0\" ixz=\"0\" iyy=\"1e-6\" iyz=\"0\" izz=\"1e-6\"/></inertial></link>\n"
        );
        joints += &format!(
            "<joint name=\"jf{i}\" type=\"fixed\"><parent link=\"{parent}\"/><child link=\"{name}\"/><origin xyz=\"0 0 1e-5\"/></joint>\n"
        );
        parent = name;
    }
    let mut text = small("revolute", "fixed");
    if on_chain {
        // The tool hangs at the end of the fixed chain.
        text = text.replace(
            "<parent link=\"l2\"/><child link=\"tcp\"/>",
            &format!("<parent link=\"{parent}\"/><child link=\"tcp\"/>"),
        );
    }
    text.replace("</robot>", &format!("{links}{joints}</robot>"))
}

#[test]
fn thousands_of_fixed_links_merge_without_recursion() {
    let tcp = UrdfOptions {
        tip_link: Some("tcp".into()),
        ..Default::default()
    };
    let plain = robot_from_urdf_str(&small("revolute", "fixed"), &tcp).unwrap();
    let n = 30_000;
    for on_chain in [false, true] {
        let r = robot_from_urdf_str(&with_fixed_links(n, on_chain), &tcp).unwrap();
        assert_eq!(r.dof(), 2);
        let (m0, m) = (
            plain.spec().joints[1].link.mass,
            r.spec().joints[1].link.mass,
        );
        assert!(
            (m - (m0 + n as f64 * 0.001)).abs() < 1e-9,
            "{on_chain}: {m}"
        );
        if on_chain {
            // The tool sits at the end of the chain: n · 1e-5 m further along z of l2.
            let ee = end_effector(&r, &[0.0, 0.0]);
            let ee0 = end_effector(&plain, &[0.0, 0.0]);
            assert!(((ee.p - ee0.p).norm() - n as f64 * 1e-5).abs() < 1e-9);
        }
    }
}
