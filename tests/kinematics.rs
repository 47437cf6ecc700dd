//! Forward kinematics, Jacobians, inverse kinematics and g(θ) against independent computations.

mod common;

use approx::assert_relative_eq;
use clf::robot::{joint_descriptor, JointAngles, UrGeometry};
use clf::se3::wrap_angle;
use common::*;
use nalgebra::{Matrix4, Matrix6};
use rand::Rng;

#[test]
fn fk_at_zero_matches_published_ur5_values() {
    // ROS ur_description / UR's DH model: tool0 at θ = 0 is at (0.81725, 0.19145, −0.005491) m
    // in base_link, with x_tool0 = −x, y_tool0 = z, z_tool0 = y.
    let f = ur5().chain.forward_kinematics(&JointAngles::zeros());
    let expected = Matrix4::new(
        -1.0, 0.0, 0.0, 0.81725, //
        0.0, 0.0, 1.0, 0.19145, //
        0.0, 1.0, 0.0, -0.005491, //
        0.0, 0.0, 0.0, 1.0,
    );
    assert_relative_eq!(f.flange_in_base.to_homogeneous(), expected, epsilon = 1e-12);
}

#[test]
fn fk_matches_independent_dh_product() {
    let model = ur5();
    let mut rng = rng(1);
    for _ in 0..2000 {
        let theta = random_theta(&mut rng);
        let got = model
            .chain
            .forward_kinematics(&theta)
            .flange_in_base
            .to_homogeneous();
        assert_relative_eq!(got, dh_flange_in_base_link(&theta), epsilon = 1e-12);
    }
}

#[test]
fn home_points_the_gripper_straight_down_over_the_workspace() {
    let model = ur5();
    let x_h = model
        .chain
        .tool_in_base(&JointAngles::from(clf::HOME_THETA));
    let z = x_h.rotation.matrix().column(2).into_owned();
    assert_relative_eq!(z, nalgebra::Vector3::new(0.0, 0.0, -1.0), epsilon = 1e-12);
    assert!(
        x_h.translation.x > 0.25,
        "tool over the workspace side (+x): {}",
        x_h.translation
    );
    // {H} lies 0.225 m beyond the flange along the approach axis.
    let flange = model
        .chain
        .forward_kinematics(&JointAngles::from(clf::HOME_THETA))
        .flange_in_base;
    assert_relative_eq!(
        flange.translation.z - x_h.translation.z,
        0.225,
        epsilon = 1e-12
    );
}

#[test]
fn joint_frames_sit_on_their_axes() {
    // Joint 2's frame is on the shoulder axis at height d1; joint 1's z is vertical.
    let f = ur5()
        .chain
        .forward_kinematics(&JointAngles::new(0.3, -0.7, 1.1, 0.2, -0.4, 2.0));
    assert_relative_eq!(f.joints_in_base[0].translation.z, 0.089159, epsilon = 1e-12);
    assert_relative_eq!(
        f.joints_in_base[1].translation.vector,
        f.joints_in_base[0].translation.vector,
        epsilon = 1e-12
    );
    assert_relative_eq!(
        f.joints_in_base[0].rotation.matrix()[(2, 2)],
        1.0,
        epsilon = 1e-12
    );
}

/// Central differences of FK give the body twist X_H⁻¹ dX_H/dθ_i and the base-frame
/// (ω, ṗ) of each joint.
fn numeric_jacobians(
    model: &clf::robot::RobotModel,
    theta: &JointAngles,
) -> (Matrix6<f64>, Matrix6<f64>) {
    let h = 1e-6;
    let x = model.chain.tool_in_base(theta).to_homogeneous();
    let x_inv = x.try_inverse().unwrap();
    let mut body = Matrix6::zeros();
    let mut base = Matrix6::zeros();
    for i in 0..6 {
        let mut tp = *theta;
        let mut tm = *theta;
        tp[i] += h;
        tm[i] -= h;
        let dx = (model.chain.tool_in_base(&tp).to_homogeneous()
            - model.chain.tool_in_base(&tm).to_homogeneous())
            / (2.0 * h);
        body.set_column(i, &vee(&(x_inv * dx)));
        let r = x.fixed_view::<3, 3>(0, 0);
        let dr = dx.fixed_view::<3, 3>(0, 0);
        let w_hat = dr * r.transpose();
        base.set_column(
            i,
            &nalgebra::Vector6::new(
                w_hat[(2, 1)],
                w_hat[(0, 2)],
                w_hat[(1, 0)],
                dx[(0, 3)],
                dx[(1, 3)],
                dx[(2, 3)],
            ),
        );
    }
    (body, base)
}

#[test]
fn jacobians_match_finite_differences() {
    let model = ur5();
    let mut rng = rng(2);
    for _ in 0..500 {
        let theta = random_theta(&mut rng);
        let (body, base) = numeric_jacobians(&model, &theta);
        assert_relative_eq!(model.chain.jacobian_body(&theta), body, epsilon = 1e-7);
        assert_relative_eq!(model.chain.jacobian_base(&theta), base, epsilon = 1e-7);
    }
}

#[test]
fn body_and_base_jacobians_are_related_by_the_tool_rotation() {
    let model = ur5();
    let theta = JointAngles::new(0.2, -1.0, 1.3, -0.8, 0.5, 0.1);
    let r = model
        .chain
        .tool_in_base(&theta)
        .rotation
        .matrix()
        .transpose();
    let mut blk = Matrix6::zeros();
    blk.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
    blk.fixed_view_mut::<3, 3>(3, 3).copy_from(&r);
    assert_relative_eq!(
        model.chain.jacobian_body(&theta),
        blk * model.chain.jacobian_base(&theta),
        epsilon = 1e-14
    );
}

#[test]
fn ur_geometry_measured_from_the_urdf_equals_published_dh() {
    let g = UrGeometry::from_chain(&ur5().chain).unwrap();
    for (got, want) in [
        (g.d1, D[0]),
        (g.a2, A[1]),
        (g.a3, A[2]),
        (g.d4, D[3]),
        (g.d5, D[4]),
        (g.d6, D[5]),
    ] {
        assert_relative_eq!(got, want, epsilon = 1e-12);
    }
}

fn same_angles_mod_2pi(a: &JointAngles, b: &JointAngles) -> bool {
    a.iter()
        .zip(b.iter())
        .all(|(x, y)| wrap_angle(x - y).abs() < 1e-6)
}

#[test]
fn ik_round_trip_every_solution_checked() {
    let model = ur5();
    let chain = &model.chain;
    let ur = UrGeometry::from_chain(chain).unwrap();
    let mut rng = rng(3);
    let mut total = 0;
    for _ in 0..3000 {
        let theta = random_theta(&mut rng);
        let target = chain.tool_in_base(&theta);
        let sols = ur.solve_tool(&target);
        assert!(!sols.is_empty() && sols.len() <= 8);
        for q in sols.iter() {
            assert!(chain.within_limits(q), "solution outside limits: {q}");
            let err = (chain.tool_in_base(q).to_homogeneous() - target.to_homogeneous())
                .abs()
                .max();
            assert!(
                err < 1e-8,
                "FK(IK) differs by {err:e} for θ = {theta}, solution {q}"
            );
        }
        assert!(
            sols.iter().any(|q| same_angles_mod_2pi(q, &theta)),
            "the original θ = {theta} is not among the {} solutions",
            sols.len()
        );
        total += sols.len();
    }
    // Up to 8 solutions; some shoulder/wrist branches leave the workspace for far poses.
    assert!(
        total as f64 / 3000.0 > 6.5,
        "mean solutions per pose {}",
        total as f64 / 3000.0
    );
}

#[test]
fn ik_of_an_unreachable_pose_is_empty() {
    let model = ur5();
    let ur = UrGeometry::from_chain(&model.chain).unwrap();
    let mut far = model
        .chain
        .tool_in_base(&JointAngles::from(clf::HOME_THETA));
    far.translation.x += 2.0;
    assert!(ur.solve_tool(&far).is_empty());
}

#[test]
fn ik_respects_tighter_joint_limits() {
    let mut model = ur5();
    for j in model.chain.joints.iter_mut() {
        j.lower = -0.5 * std::f64::consts::PI;
        j.upper = 0.5 * std::f64::consts::PI;
    }
    let ur = UrGeometry::from_chain(&model.chain).unwrap();
    let theta = JointAngles::new(0.1, -0.9, 1.2, -0.4, 0.3, 0.2);
    let sols = ur.solve_tool(&model.chain.tool_in_base(&theta));
    assert!(sols.len() < 8);
    assert!(sols.iter().all(|q| model.chain.within_limits(q)));
    assert!(sols.iter().any(|q| (q - theta).norm() < 1e-8));
}

#[test]
fn joint_descriptor_layout() {
    let model = ur5();
    let theta = JointAngles::new(0.4, -1.2, 0.9, -0.3, 1.1, -2.0);
    let f = model.chain.forward_kinematics(&theta);
    let g = joint_descriptor(&f);
    assert_eq!(g.len(), 72);
    for i in 0..6 {
        let r = f.joints_in_base[i].rotation.matrix();
        let p = f.joints_in_base[i].translation.vector;
        for c in 0..3 {
            for row in 0..3 {
                assert_eq!(
                    g[12 * i + 3 * c + row],
                    r[(row, c)],
                    "vec(R_{}) is column-major",
                    i + 1
                );
            }
            assert_eq!(g[12 * i + 9 + c], p[c]);
        }
        // The joint axis (z of the joint frame) is entries 6..9 of the block.
        let axis = f.joints_in_base[i].rotation * model.chain.joints[i].axis().into_inner();
        assert_relative_eq!(
            nalgebra::Vector3::new(g[12 * i + 6], g[12 * i + 7], g[12 * i + 8]),
            axis,
            epsilon = 1e-15
        );
    }
}

/// The distance between two floats in units in the last place of the larger.
fn ulps(a: f64, b: f64) -> f64 {
    let scale = a.abs().max(b.abs()).max(f64::MIN_POSITIVE);
    (a - b).abs() / (scale * f64::EPSILON)
}

#[test]
fn sin_cos6_agrees_with_libm_within_two_ulp() {
    use clf::robot::sin_cos6;
    let mut rng = rng(9);
    let mut angles: Vec<f64> = (0..60_000).map(|_| rng.random_range(-20.0..20.0)).collect();
    // Multiples of π/2 (where the reduction cancels), tiny angles, and the ends of the range.
    for k in -400..=400 {
        let x = k as f64 * std::f64::consts::FRAC_PI_2;
        angles.extend([x, x.next_up(), x.next_down(), x + 1e-9, x - 1e-9]);
    }
    angles.extend([0.0, -0.0, 1e-300, -1e-20, 3e-8, 9.9e4, -9.9e4, 1.0e5]);
    for chunk in angles.chunks_exact(6) {
        let q: [f64; 6] = chunk.try_into().unwrap();
        let (s, c) = sin_cos6(&q);
        for i in 0..6 {
            let (ws, wc) = q[i].sin_cos();
            // Near a zero the value is tiny and 2 ulp of it meaningless: also accept 2 ulp of 1.
            let ok = |a: f64, b: f64| ulps(a, b) <= 2.0 || (a - b).abs() <= 2.0 * f64::EPSILON;
            assert!(ok(s[i], ws), "sin {:e}: {:e} vs {:e}", q[i], s[i], ws);
            assert!(ok(c[i], wc), "cos {:e}: {:e} vs {:e}", q[i], c[i], wc);
        }
    }
    // Beyond the reduction's range, and non-finite angles, it is libm's answer exactly.
    let q = [2.0e5, -1.0e9, f64::INFINITY, f64::NAN, 0.5, 1.0];
    let (s, c) = sin_cos6(&q);
    for i in 0..6 {
        let (ws, wc) = q[i].sin_cos();
        assert!(s[i].to_bits() == ws.to_bits() || (s[i].is_nan() && ws.is_nan()));
        assert!(c[i].to_bits() == wc.to_bits() || (c[i].is_nan() && wc.is_nan()));
    }
}
