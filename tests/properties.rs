//! Property tests (proptest) of the kinematics and cLf over arbitrary joint angles.

mod common;

use approx::relative_eq;
use clf::clf::{clf_value_weighted, evaluate, grasp_goals, ClfParams, Cube};
use clf::robot::{check_joint_angles, JointAngles, UrGeometry};
use clf::se3::{pose_from_row_major, to_rows};
use proptest::prelude::*;

fn theta_strategy() -> impl Strategy<Value = JointAngles> {
    prop::array::uniform6(-3.1f64..3.1).prop_map(JointAngles::from)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn pose_json_round_trip(theta in theta_strategy()) {
        let pose = common::ur5().chain.tool_in_base(&theta);
        let flat: Vec<f64> = to_rows(&pose).iter().flatten().copied().collect();
        let back = pose_from_row_major(&flat).unwrap();
        prop_assert!(relative_eq!(back.to_homogeneous(), pose.to_homogeneous(), epsilon = 1e-12));
    }

    #[test]
    fn ik_contains_the_generating_configuration(theta in theta_strategy()) {
        let m = common::ur5();
        let ur = UrGeometry::from_chain(&m.chain).unwrap();
        let sols = ur.solve_tool(&m.chain.tool_in_base(&theta));
        prop_assert!(sols.iter().any(|q| (q - theta).norm() < 1e-6));
    }

    #[test]
    fn gradient_predicts_the_first_order_change(theta in theta_strategy(), dir in prop::array::uniform6(-1.0f64..1.0), x in 0.25f64..0.65, y in -0.5f64..0.5, yaw in -3.0f64..3.0) {
        let m = common::ur5();
        let cube = Cube { position_xy: [x, y], yaw, edge: 0.05 };
        let goals = grasp_goals(&[cube], false);
        let params = ClfParams::default();
        let e = evaluate(&m.chain, &theta, &goals, &params).unwrap();
        let d = JointAngles::from(dir) * 1e-6;
        let g = goals[0].goal_in_base;
        let dv = clf_value_weighted(&m.chain.tool_in_base(&(theta + d)), &g, params.eta)
            - clf_value_weighted(&m.chain.tool_in_base(&(theta - d)), &g, params.eta);
        prop_assert!((dv / 2.0 - e.gradient.dot(&d)).abs() < 1e-9 * (1.0 + e.gradient.norm()));
    }

    #[test]
    fn checked_joint_angles_accept_exactly_six_finite_values(v in prop::collection::vec(-10.0f64..10.0, 0..10)) {
        let r = check_joint_angles(&v, "theta");
        prop_assert_eq!(r.is_ok(), v.len() == 6);
    }
}
