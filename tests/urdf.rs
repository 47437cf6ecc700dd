//! Loading URDFs: the shipped model, other layouts, and clear errors for bad input.

mod common;

use approx::assert_relative_eq;
use clf::robot::{Geometry, JointAngles, RobotModel, UrGeometry};
use clf::Error;
use common::*;
use rand::{Rng, SeedableRng};

const FIXTURE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/fixtures/ur5_classic.urdf"
);

#[test]
fn shipped_model_structure() {
    let m = ur5();
    assert_eq!(
        m.chain.joint_names(),
        [
            "shoulder_pan_joint",
            "shoulder_lift_joint",
            "elbow_joint",
            "wrist_1_joint",
            "wrist_2_joint",
            "wrist_3_joint"
        ]
    );
    assert_eq!(
        (
            m.chain.base_link.as_str(),
            m.chain.flange_link.as_str(),
            m.chain.tool_link.as_str()
        ),
        ("base_link", "tool0", "tool_h")
    );
    assert_relative_eq!(m.chain.tool_in_flange().translation.z, 0.225);
    // Every link can be placed, the fingers on prismatic joints with a 140 mm stroke.
    assert_eq!(m.attachments.len(), 12);
    let fingers: Vec<_> = m
        .attachments
        .iter()
        .filter_map(|a| a.finger.as_ref())
        .collect();
    assert_eq!(fingers.len(), 2);
    assert!(fingers
        .iter()
        .all(|f| f.upper - f.lower == 0.07 && f.origin.translation.z == 0.18));
    assert!(m
        .attachments
        .iter()
        .all(|a| a.chain_frame == 6 || !a.link.contains("finger")));
    assert_eq!(m.visuals.len(), 17);
    assert!(m
        .visuals
        .iter()
        .all(|v| !matches!(v.geometry, Geometry::Mesh { .. })));
    let blue = m
        .visuals
        .iter()
        .find(|v| v.link == "shoulder_link")
        .unwrap();
    assert_eq!(blue.rgba, [0.36, 0.62, 0.82, 1.0]);
}

#[test]
fn the_shipped_file_loaded_from_disk_is_ur5_by_its_published_dh_parameters() {
    // The path a user takes (`--urdf models/ur5.urdf`: read, parse, build the chain),
    // checked against UR's DH table (tests/common: an independent product of DH matrices),
    // not against the embedded copy of the same file.
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/models/ur5.urdf");
    let from_file = RobotModel::from_urdf_file(path).unwrap();
    let mut rng = rng(11);
    for _ in 0..500 {
        let theta = random_theta(&mut rng);
        let got = from_file.chain.forward_kinematics(&theta).flange_in_base;
        assert_relative_eq!(
            got.to_homogeneous(),
            dh_flange_in_base_link(&theta),
            epsilon = 1e-12
        );
    }
}

#[test]
fn classic_layout_loads_and_its_ik_is_exact() {
    let m = RobotModel::from_urdf_file(FIXTURE).unwrap();
    assert_eq!(m.chain.base_link, "world");
    assert_eq!(m.chain.tool_link, "ee_link");
    let ur = UrGeometry::from_chain(&m.chain).unwrap();
    // Same arm, so the same measured DH lengths (this layout's flange link sits at the wrist
    // centre, so d6 is measured to ee_link's origin).
    assert_relative_eq!(ur.d4, 0.10915, epsilon = 1e-12);
    assert_relative_eq!(ur.d6, 0.0823, epsilon = 1e-12);
    assert_relative_eq!(ur.a2, -0.425, epsilon = 1e-12);
    assert_relative_eq!(ur.d5, 0.09465, epsilon = 1e-12);
    let mut rng = rng(20);
    for _ in 0..500 {
        let theta = random_theta(&mut rng);
        let target = m.chain.tool_in_base(&theta);
        let sols = ur.solve_tool(&target);
        assert!(!sols.is_empty());
        for q in sols.iter() {
            let err = (m.chain.tool_in_base(q).to_homogeneous() - target.to_homogeneous())
                .abs()
                .max();
            assert!(err < 1e-8, "{err:e}");
        }
    }
}

fn shipped_with(from: &str, to: &str) -> String {
    let text = clf::robot::UR5_URDF;
    assert!(text.contains(from), "fixture edit: '{from}' not found");
    text.replacen(from, to, 1)
}

#[test]
fn malformed_xml_is_a_parse_error_naming_the_source() {
    let e =
        RobotModel::from_urdf_str("<robot name='x'><link name='a'>", "broken.urdf").unwrap_err();
    assert!(matches!(e, Error::UrdfParse { .. }), "{e:?}");
    assert!(
        e.to_string().starts_with("broken.urdf: malformed URDF"),
        "{e}"
    );
}

#[test]
fn a_prismatic_joint_in_the_chain_is_rejected_by_name() {
    let text = shipped_with(
        "<joint name=\"elbow_joint\" type=\"revolute\">",
        "<joint name=\"elbow_joint\" type=\"prismatic\">",
    );
    let e = RobotModel::from_urdf_str(&text, "prismatic.urdf").unwrap_err();
    assert!(
        matches!(e, Error::UnsupportedJoint { ref joint, .. } if joint == "elbow_joint"),
        "{e:?}"
    );
    assert!(e.to_string().contains("'elbow_joint' is prismatic"), "{e}");
}

#[test]
fn five_revolute_joints_are_rejected() {
    let text = shipped_with(
        "<joint name=\"wrist_3_joint\" type=\"revolute\">",
        "<joint name=\"wrist_3_joint\" type=\"fixed\">",
    );
    let e = RobotModel::from_urdf_str(&text, "five.urdf").unwrap_err();
    assert!(matches!(e, Error::ChainLength { found: 5, .. }), "{e:?}");
    assert!(e.to_string().contains("found 5 revolute joints"), "{e}");
}

#[test]
fn nan_in_an_origin_is_rejected_with_the_joint_named() {
    let text = shipped_with("<origin xyz=\"-0.425 0 0\"", "<origin xyz=\"nan 0 0\"");
    let e = RobotModel::from_urdf_str(&text, "nan.urdf").unwrap_err();
    assert!(matches!(e, Error::NonFinite { .. }), "{e:?}");
    assert!(
        e.to_string().contains("joint 'elbow_joint' origin xyz"),
        "{e}"
    );
}

#[test]
fn undefined_links_and_missing_files_are_clear_errors() {
    let text = shipped_with(
        "<parent link=\"forearm_link\"/>",
        "<parent link=\"no_such_link\"/>",
    );
    let e = RobotModel::from_urdf_str(&text, "dangling.urdf").unwrap_err();
    assert!(
        e.to_string()
            .contains("parent link 'no_such_link' is not defined"),
        "{e}"
    );
    let e = RobotModel::from_urdf_file("/nonexistent/arm.urdf").unwrap_err();
    assert!(
        matches!(e, Error::Io { .. }) && e.to_string().contains("/nonexistent/arm.urdf"),
        "{e}"
    );
}

#[test]
fn a_requested_tool_link_must_exist() {
    let e =
        RobotModel::from_urdf_str_with_tool(clf::robot::UR5_URDF, "ur5", Some("nope")).unwrap_err();
    assert!(
        e.to_string().contains("tool link 'nope' is not defined"),
        "{e}"
    );
    let m =
        RobotModel::from_urdf_str_with_tool(clf::robot::UR5_URDF, "ur5", Some("tool0")).unwrap();
    assert_eq!(*m.chain.tool_in_flange(), clf::se3::Pose::identity());
}

#[test]
fn ik_refuses_an_arm_that_is_not_ur_shaped() {
    // Tilt the elbow axis: FK still works, the UR solver must refuse rather than be wrong.
    let text = shipped_with(
        "<origin xyz=\"-0.425 0 0\" rpy=\"0 0 0\"/>",
        "<origin xyz=\"-0.425 0 0\" rpy=\"0.2 0 0\"/>",
    );
    let m = RobotModel::from_urdf_str(&text, "bent.urdf").unwrap();
    let e = UrGeometry::from_chain(&m.chain).unwrap_err();
    assert!(matches!(e, Error::NotUrGeometry { .. }), "{e:?}");
}

/// Forward kinematics as a plain product of homogeneous matrices: each joint's origin, then
/// its rotation about its axis, then the flange and the tool.
fn naive_tool_in_base(chain: &clf::robot::Chain, theta: &JointAngles) -> nalgebra::Matrix4<f64> {
    let mut x = nalgebra::Matrix4::<f64>::identity();
    for (i, j) in chain.joints.iter().enumerate() {
        let turn = nalgebra::Rotation3::from_axis_angle(j.axis(), theta[i]).to_homogeneous();
        x = x * j.origin().to_homogeneous() * turn;
    }
    x * chain.flange_in_joint6().to_homogeneous() * chain.tool_in_flange().to_homogeneous()
}

#[test]
fn fk_and_jacobians_equal_the_plain_matrix_product_on_every_path() {
    // The shipped UR5: every origin one of the UR's four axis permutations, every axis z (the
    // walk compiled for a UR). The edited one: an elbow origin turned by an arbitrary rpy, and
    // a wrist turning about y (the general product).
    let edited = shipped_with(
        "<origin xyz=\"-0.425 0 0\" rpy=\"0 0 0\"/>",
        "<origin xyz=\"-0.425 0.01 0.02\" rpy=\"0.3 -0.2 0.1\"/>",
    );
    let edited = edited.replacen(
        "<origin xyz=\"0 0.0823 0\" rpy=\"-1.5707963267948966 0 0\"/>\n    <axis xyz=\"0 0 1\"/>",
        "<origin xyz=\"0 0.0823 0\" rpy=\"-1.5707963267948966 0 0\"/>\n    <axis xyz=\"0 1 0\"/>",
        1,
    );
    assert!(edited.contains("<axis xyz=\"0 1 0\"/>"), "fixture edit");
    // A third: the elbow origin turned by Ry(π/2), a signed permutation of axes that is none
    // of the UR's four, so the walk chooses its columns at run time.
    let permuted = shipped_with(
        "<origin xyz=\"-0.425 0 0\" rpy=\"0 0 0\"/>",
        "<origin xyz=\"-0.425 0 0\" rpy=\"0 1.5707963267948966 0\"/>",
    );
    // A fourth: that general elbow origin with every axis still z, so the body Jacobian walks
    // back from the tool through a general origin.
    let general_z = shipped_with(
        "<origin xyz=\"-0.425 0 0\" rpy=\"0 0 0\"/>",
        "<origin xyz=\"-0.425 0.01 0.02\" rpy=\"0.3 -0.2 0.1\"/>",
    );
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    for model in [
        RobotModel::ur5(),
        RobotModel::from_urdf_str(&edited, "edited.urdf").unwrap(),
        RobotModel::from_urdf_str(&permuted, "permuted.urdf").unwrap(),
        RobotModel::from_urdf_str(&general_z, "general_z.urdf").unwrap(),
    ] {
        for _ in 0..500 {
            let theta = JointAngles::from_fn(|_, _| rng.random_range(-7.0..7.0));
            let got = model.chain.tool_in_base(&theta).to_homogeneous();
            let want = naive_tool_in_base(&model.chain, &theta);
            assert!((got - want).abs().max() < 1e-12, "{got} vs {want}");
            // The Jacobians from θ skip the poses of forward kinematics; from the frames
            // they take them: the two paths must agree on every kind of joint.
            let frames = model.chain.forward_kinematics(&theta);
            let body = model.chain.jacobian_body(&theta);
            let base = model.chain.jacobian_base(&theta);
            let body_at = model.chain.jacobian_body_at(&frames);
            let base_at = model.chain.jacobian_base_at(&frames);
            assert!((body - body_at).abs().max() < 1e-12, "{body} vs {body_at}");
            assert!((base - base_at).abs().max() < 1e-12, "{base} vs {base_at}");
        }
    }
}
