//! The cLf value and gradient (eq. 2, 4, 5), μ and the velocity law (eq. 3), goals, and the
//! oracle closed loop, against finite differences and direct matrix computations.

mod common;

use approx::assert_relative_eq;
use clf::clf::{
    clf_gradient, clf_value, clf_value_weighted, descend, evaluate, grasp_goals, limit_stopping,
    mu, stopping_speed, velocity_command, ClfParams, Cube, DescentOptions, Labeller,
};
use clf::robot::{JointAngles, UrGeometry};
use clf::se3::{hat, Pose};
use common::*;
use nalgebra::{Matrix4, Matrix6, Vector6};
use rand::Rng;

fn random_cube(rng: &mut impl Rng) -> Cube {
    Cube {
        position_xy: [rng.random_range(0.25..0.65), rng.random_range(-0.5..0.5)],
        yaw: rng.random_range(-3.0..3.0),
        edge: 0.05,
    }
}

/// Central-difference gradient of f(θ).
fn fd_gradient(f: impl Fn(&JointAngles) -> f64, theta: &JointAngles) -> Vector6<f64> {
    let h = 1e-6;
    Vector6::from_fn(|i, _| {
        let mut tp = *theta;
        let mut tm = *theta;
        tp[i] += h;
        tm[i] -= h;
        (f(&tp) - f(&tm)) / (2.0 * h)
    })
}

#[test]
fn value_is_the_frobenius_norm_of_the_relative_pose_error() {
    let mut rng = rng(10);
    let model = ur5();
    for _ in 0..200 {
        let x_h = model.chain.tool_in_base(&random_theta(&mut rng));
        let g = grasp_goals(&[random_cube(&mut rng)], false)[0].goal_in_base;
        let a = x_h.to_homogeneous().try_inverse().unwrap() * g.to_homogeneous();
        let direct = (a - Matrix4::identity()).norm_squared();
        assert_relative_eq!(clf_value(&x_h, &g), direct, epsilon = 1e-12);
        assert_relative_eq!(clf_value_weighted(&x_h, &g, 1.0), direct, epsilon = 1e-12);
    }
}

#[test]
fn gradient_at_eta_one_equals_finite_differences_of_v() {
    let model = ur5();
    let chain = &model.chain;
    let mut rng = rng(11);
    for _ in 0..300 {
        let theta = random_theta(&mut rng);
        let goals = grasp_goals(&[random_cube(&mut rng)], false);
        let g = goals[0].goal_in_base;
        let eval = evaluate(chain, &theta, &goals, &ClfParams { eta: 1.0 }).unwrap();
        let fd = fd_gradient(|t| clf_value(&chain.tool_in_base(t), &g), &theta);
        assert_relative_eq!(eval.gradient, fd, epsilon = 1e-6, max_relative = 1e-6);
    }
}

#[test]
fn gradient_with_eta_is_the_exact_gradient_of_v_eta_and_not_of_v() {
    let model = ur5();
    let chain = &model.chain;
    let mut rng = rng(12);
    let eta = 20.0;
    let mut max_gap: f64 = 0.0;
    for _ in 0..300 {
        let theta = random_theta(&mut rng);
        let goals = grasp_goals(&[random_cube(&mut rng)], false);
        let g = goals[0].goal_in_base;
        let eval = evaluate(chain, &theta, &goals, &ClfParams { eta }).unwrap();
        let fd_weighted = fd_gradient(
            |t| clf_value_weighted(&chain.tool_in_base(t), &g, eta),
            &theta,
        );
        assert_relative_eq!(
            eval.gradient,
            fd_weighted,
            epsilon = 1e-5,
            max_relative = 1e-6
        );
        // The documented difference: ∂^M V − ∇V = (η − 1) ∇‖p_A‖².
        let fd_v = fd_gradient(|t| clf_value(&chain.tool_in_base(t), &g), &theta);
        let fd_p = fd_gradient(
            |t| {
                chain
                    .tool_in_base(t)
                    .inv_mul(&g)
                    .translation
                    .vector
                    .norm_squared()
            },
            &theta,
        );
        assert_relative_eq!(
            eval.gradient - fd_v,
            (eta - 1.0) * fd_p,
            epsilon = 1e-5,
            max_relative = 1e-5
        );
        max_gap = max_gap.max((eval.gradient - fd_v).norm());
    }
    assert!(
        max_gap > 1.0,
        "with η = 20 the gradient must differ from ∇V (gap {max_gap})"
    );
}

#[test]
fn gradient_matches_the_trace_form_of_eq5() {
    // ∂V/∂θ_i = −2 tr((A − 1)ᵀ (M J e_i)^∧ A), computed with 4×4 matrices.
    let model = ur5();
    let chain = &model.chain;
    let mut rng = rng(13);
    for eta in [1.0, 0.3, 20.0] {
        let m = Vector6::new(1.0, 1.0, 1.0, eta, eta, eta);
        for _ in 0..100 {
            let theta = random_theta(&mut rng);
            let g = grasp_goals(&[random_cube(&mut rng)], false)[0].goal_in_base;
            let x_h = chain.tool_in_base(&theta);
            let a: Pose = x_h.inv_mul(&g);
            let a4 = a.to_homogeneous();
            let j = chain.jacobian_body(&theta);
            let trace_form = Vector6::from_fn(|i, _| {
                let xi = j.column(i).component_mul(&m);
                -2.0 * ((a4 - Matrix4::identity()).transpose() * hat(&xi) * a4).trace()
            });
            assert_relative_eq!(
                clf_gradient(&a, &j, eta),
                trace_form,
                epsilon = 1e-12,
                max_relative = 1e-10
            );
        }
    }
}

#[test]
fn eq5_as_printed_is_not_the_gradient() {
    // The printed form +2 tr((A − 1)ᵀ ξ̂_i) drops the factor A and the sign; it disagrees with
    // finite differences, which is why clf implements the corrected form.
    let model = ur5();
    let chain = &model.chain;
    let theta = JointAngles::new(0.3, -1.2, 1.4, -1.6, -1.4, 0.4);
    let g = grasp_goals(
        &[Cube {
            position_xy: [0.5, 0.1],
            yaw: 0.4,
            edge: 0.05,
        }],
        false,
    )[0]
    .goal_in_base;
    let a4 = chain.tool_in_base(&theta).inv_mul(&g).to_homogeneous();
    let j = chain.jacobian_body(&theta);
    let printed = Vector6::from_fn(|i, _| {
        2.0 * ((a4 - Matrix4::identity()).transpose() * hat(&j.column(i).into_owned())).trace()
    });
    let fd = fd_gradient(|t| clf_value(&chain.tool_in_base(t), &g), &theta);
    assert!(
        (printed - fd).norm() > 0.1 * fd.norm(),
        "printed {printed} vs fd {fd}"
    );
}

#[test]
fn mu_and_velocity_law() {
    assert_eq!(mu(0.25), 1.0);
    assert_eq!(mu(1.0), 1.0);
    assert_relative_eq!(mu(4.0), 0.25);
    let g = Vector6::new(1.0, -2.0, 0.5, 0.0, 3.0, -1.0);
    assert_relative_eq!(velocity_command(0.5, &g), -g);
    assert_relative_eq!(velocity_command(8.0, &g), -g / 8.0);
}

#[test]
fn a_small_step_of_the_velocity_law_decreases_v_eta() {
    let model = ur5();
    let chain = &model.chain;
    let mut rng = rng(14);
    let params = ClfParams::default();
    for _ in 0..300 {
        let theta = random_theta(&mut rng);
        let goals = grasp_goals(&[random_cube(&mut rng)], true);
        let e = evaluate(chain, &theta, &goals, &params).unwrap();
        let step = velocity_command(e.value, &e.gradient) * 1e-5;
        let g = goals[e.goal].goal_in_base;
        let after = clf_value_weighted(&chain.tool_in_base(&(theta + step)), &g, params.eta);
        assert!(after < e.value_weighted || e.gradient.norm() < 1e-9);
    }
}

#[test]
fn goal_frames_point_down_and_are_yaw_symmetric() {
    let cube = Cube {
        position_xy: [0.4, 0.2],
        yaw: 0.3,
        edge: 0.06,
    };
    let goals = grasp_goals(&[cube], true);
    assert_eq!(goals.len(), 4);
    for (k, g) in goals.iter().enumerate() {
        let r = g.goal_in_base.rotation.matrix();
        assert_relative_eq!(
            r.column(2).into_owned(),
            nalgebra::Vector3::new(0.0, 0.0, -1.0),
            epsilon = 1e-12
        );
        let yaw = cube.yaw + k as f64 * std::f64::consts::FRAC_PI_2;
        assert_relative_eq!(r[(0, 0)], yaw.cos(), epsilon = 1e-12);
        assert_relative_eq!(r[(1, 0)], yaw.sin(), epsilon = 1e-12);
        assert_relative_eq!(
            g.goal_in_base.translation.vector,
            nalgebra::Vector3::new(0.4, 0.2, 0.03),
            epsilon = 1e-12
        );
        assert_eq!((g.cube, g.symmetry), (0, k as u8));
    }
    assert_eq!(grasp_goals(&[cube, cube], false).len(), 2);
}

#[test]
fn v_is_zero_exactly_at_each_symmetric_goal() {
    let model = ur5();
    let ur = UrGeometry::from_chain(&model.chain).unwrap();
    let cube = Cube {
        position_xy: [0.45, -0.1],
        yaw: 0.7,
        edge: 0.05,
    };
    let goals = grasp_goals(&[cube], true);
    let labeller = Labeller::new(model.chain.clone(), ClfParams::default(), true);
    for (k, g) in goals.iter().enumerate() {
        let theta = ur
            .solve_tool(&g.goal_in_base)
            .nearest(&JointAngles::from(clf::HOME_THETA))
            .unwrap();
        let l = labeller.label(&[cube], &theta).unwrap();
        assert!(l.value < 1e-16, "V at goal {k} is {}", l.value);
        assert_eq!(l.goal, k);
        assert!(l.gradient.iter().all(|x| x.abs() < 1e-7));
    }
}

#[test]
fn labeller_rejects_empty_scenes_and_nan() {
    let labeller = Labeller::new(ur5().chain, ClfParams::default(), true);
    let theta = JointAngles::from(clf::HOME_THETA);
    assert!(matches!(
        labeller.label(&[], &theta),
        Err(clf::Error::NoGoals)
    ));
    let mut bad = theta;
    bad[3] = f64::NAN;
    let cube = Cube {
        position_xy: [0.4, 0.0],
        yaw: 0.0,
        edge: 0.05,
    };
    let err = labeller.label(&[cube], &bad).unwrap_err().to_string();
    assert!(err.contains("theta[3]"), "{err}");
}

/// Random start: the tool 10–45 cm above and around the cube, pointing down within ±30°.
fn random_start(rng: &mut impl Rng, ur: &UrGeometry, near: [f64; 2]) -> Option<JointAngles> {
    use nalgebra::{Rotation3, Translation3, Vector3};
    let pose = Pose::from_parts(
        Translation3::new(
            near[0] + rng.random_range(-0.2..0.2),
            near[1] + rng.random_range(-0.2..0.2),
            rng.random_range(0.1..0.45),
        ),
        Rotation3::from_axis_angle(&Vector3::z_axis(), rng.random_range(-3.1..3.1))
            * Rotation3::from_axis_angle(
                &Vector3::x_axis(),
                std::f64::consts::PI + rng.random_range(-0.5..0.5),
            ),
    );
    ur.solve_tool(&pose)
        .nearest(&JointAngles::from(clf::HOME_THETA))
}

/// 50 Hz, up to 20 s, stop below V = 1e-7, joint velocity limits on.
const ORACLE_OPTS: DescentOptions = DescentOptions {
    dt: 0.02,
    max_steps: 1000,
    value_tolerance: 1e-7,
    clamp_velocity: true,
};

#[test]
fn oracle_descent_converges_to_the_goal_with_v_decreasing() {
    let model = ur5();
    let chain = &model.chain;
    let ur = UrGeometry::from_chain(chain).unwrap();
    let mut rng = rng(15);
    let params = ClfParams::default();
    let opts = ORACLE_OPTS;
    let mut runs = 0;
    while runs < 40 {
        let cube = random_cube(&mut rng);
        let Some(theta0) = random_start(&mut rng, &ur, cube.position_xy) else {
            continue;
        };
        runs += 1;
        let goals = grasp_goals(&[cube], true);
        let steps = descend(chain, &goals, &params, &theta0, &opts);
        let last = steps.last().unwrap();
        assert!(
            last.value < 1e-6,
            "run {runs}: V = {} after {} s",
            last.value,
            last.t
        );
        let switches = steps.windows(2).filter(|w| w[0].goal != w[1].goal).count();
        for w in steps.windows(2).filter(|w| w[0].goal == w[1].goal) {
            assert!(
                w[1].value_weighted <= w[0].value_weighted * (1.0 + 1e-9),
                "V_eta rose at t = {}",
                w[0].t
            );
        }
        assert!(switches <= 2, "{switches} goal switches");
    }
}

#[test]
fn oracle_descent_with_three_cubes_reaches_one_of_them() {
    let model = ur5();
    let chain = &model.chain;
    let ur = UrGeometry::from_chain(chain).unwrap();
    let mut rng = rng(16);
    let params = ClfParams::default();
    let opts = ORACLE_OPTS;
    let mut reached = [0usize; 3];
    let mut runs = 0;
    while runs < 30 {
        let cubes = [
            Cube {
                position_xy: [0.35, -0.35],
                yaw: rng.random_range(-3.0..3.0),
                edge: 0.05,
            },
            Cube {
                position_xy: [0.55, 0.0],
                yaw: rng.random_range(-3.0..3.0),
                edge: 0.05,
            },
            Cube {
                position_xy: [0.35, 0.35],
                yaw: rng.random_range(-3.0..3.0),
                edge: 0.05,
            },
        ];
        let y = rng.random_range(-0.4..0.4);
        let Some(theta0) = random_start(&mut rng, &ur, [0.45, y]) else {
            continue;
        };
        runs += 1;
        let goals = grasp_goals(&cubes, true);
        let steps = descend(chain, &goals, &params, &theta0, &opts);
        let last = steps.last().unwrap();
        assert!(last.value < 1e-6, "V = {}", last.value);
        let x_h = chain.tool_in_base(&last.theta);
        let cube = goals[last.goal].cube;
        let c = cubes[cube].centre();
        let d = (x_h.translation.vector - nalgebra::Vector3::from(c)).norm();
        assert!(d < 1e-3, "tool {d} m from cube {cube}");
        reached[cube] += 1;
    }
    assert!(
        reached.iter().filter(|&&n| n > 0).count() >= 2,
        "starts spread over the workspace reach different cubes: {reached:?}"
    );
}

#[test]
fn the_goal_minimises_v_eta_which_is_eq2_at_eta_one() {
    let model = ur5();
    let chain = &model.chain;
    let mut rng = rng(31);
    let mut differ = 0;
    for _ in 0..300 {
        let theta = random_theta(&mut rng);
        let cubes: Vec<Cube> = (0..3).map(|_| random_cube(&mut rng)).collect();
        let goals = grasp_goals(&cubes, true);
        let x_h = chain.tool_in_base(&theta);
        let v_eta: Vec<f64> = goals
            .iter()
            .map(|g| clf_value_weighted(&x_h, &g.goal_in_base, 20.0))
            .collect();
        let v: Vec<f64> = goals
            .iter()
            .map(|g| clf_value(&x_h, &g.goal_in_base))
            .collect();
        let e = evaluate(chain, &theta, &goals, &ClfParams { eta: 20.0 }).unwrap();
        let min_eta = v_eta.iter().copied().fold(f64::INFINITY, f64::min);
        assert_eq!(e.value_weighted, min_eta);
        assert_eq!(e.value, v[e.goal]);
        let argmin_v = (0..v.len()).min_by(|&a, &b| v[a].total_cmp(&v[b])).unwrap();
        if argmin_v != e.goal {
            differ += 1;
        }
        // At η = 1 both are eq. (2)'s V = min_j V_j.
        let e1 = evaluate(chain, &theta, &goals, &ClfParams { eta: 1.0 }).unwrap();
        let min_v = v.iter().copied().fold(f64::INFINITY, f64::min);
        assert_relative_eq!(e1.value, min_v, epsilon = 1e-12);
        assert_relative_eq!(e1.value_weighted, min_v, epsilon = 1e-12);
    }
    // Orientation would pick another goal than V_η in a good share of random poses.
    assert!(differ > 30, "{differ}");
}

/// Integrates one joint that holds `speed` for `reaction` s and then slows at `a` (rad/s²) to
/// rest; returns the distance it covered (rad). 1 µs steps, the mean speed per step.
fn braking_distance(speed: f64, a: f64, reaction: f64) -> f64 {
    let dt = 1e-6;
    let (mut t, mut v, mut x) = (0.0, speed, 0.0);
    while v > 0.0 {
        let next = if t < reaction {
            v
        } else {
            (v - a * dt).max(0.0)
        };
        x += 0.5 * (v + next) * dt;
        v = next;
        t += dt;
    }
    x
}

#[test]
fn the_stopping_speed_brings_a_delayed_braking_arm_to_rest_at_the_goal() {
    // V = ½λ‖e‖² about θ* (an isotropic quadratic): the fastest joint has ‖e‖_∞ to go, and
    // from the stopping speed, after the reaction time, it stops exactly there.
    let mut rng = rng(41);
    for _ in 0..20 {
        let lambda = rng.random_range(1.0..30.0);
        let e = Vector6::from_fn(|_, _| rng.random_range(-0.3..0.3));
        let (value, gradient) = (0.5 * lambda * e.norm_squared(), lambda * e);
        let a = rng.random_range(1.0..10.0);
        let reaction = rng.random_range(0.0..0.2);
        let s = stopping_speed(value, &gradient, a, reaction);
        let travelled = braking_distance(s, a, reaction);
        assert!(
            (travelled - e.amax()).abs() < 1e-5,
            "{travelled} vs {} (s {s}, a {a}, D {reaction})",
            e.amax()
        );
        // 2 % faster overshoots.
        assert!(braking_distance(1.02 * s, a, reaction) > e.amax() + 1e-5);
    }
    // The limits of the formula: no reaction time √(2ad); no acceleration bound d/D.
    let g = Vector6::new(0.2, 0.0, 0.0, 0.0, 0.0, 0.0);
    assert_relative_eq!(
        stopping_speed(0.01, &g, 4.0, 0.0),
        (2.0 * 4.0f64 * 0.1).sqrt()
    );
    assert_relative_eq!(stopping_speed(0.01, &g, f64::INFINITY, 0.1), 0.1 / 0.1);
    assert_eq!(stopping_speed(-0.01, &g, 4.0, 0.1), 0.0);
    assert_eq!(
        stopping_speed(0.3, &Vector6::zeros(), 4.0, 0.1),
        f64::INFINITY
    );
}

#[test]
fn the_distance_read_from_v_and_its_gradient_never_exceeds_the_true_one() {
    // For V = ½eᵀHe, 2V/‖∂V‖ ≤ ‖e‖ (equal along an eigenvector of H): random SPD H.
    let mut rng = rng(43);
    for _ in 0..200 {
        let b = Matrix6::from_fn(|_, _| rng.random_range(-1.0..1.0));
        let h = b * b.transpose() + Matrix6::identity() * 0.01;
        let e = Vector6::from_fn(|_, _| rng.random_range(-0.3..0.3));
        let g = h * e;
        let d = 2.0 * (0.5 * e.dot(&g)) / g.norm();
        assert!(d <= e.norm() * (1.0 + 1e-12), "{d} vs {}", e.norm());
        let eig = h.symmetric_eigen();
        let u = eig.eigenvectors.column(0) * 0.2;
        let gu = h * u;
        assert_relative_eq!(2.0 * (0.5 * u.dot(&gu)) / gu.norm(), 0.2, epsilon = 1e-9);
    }
}

#[test]
fn the_stopping_limit_scales_the_command_keeping_its_direction_and_descent() {
    let mut rng = rng(47);
    for _ in 0..100 {
        let theta = random_theta(&mut rng);
        let cubes = vec![random_cube(&mut rng)];
        let goals = grasp_goals(&cubes, true);
        let e = evaluate(&ur5().chain, &theta, &goals, &ClfParams::default()).unwrap();
        let wanted = velocity_command(e.value_weighted, &e.gradient);
        let got = limit_stopping(&wanted, e.value_weighted, &e.gradient, 4.0, 0.12);
        let s = stopping_speed(e.value_weighted, &e.gradient, 4.0, 0.12);
        assert!(got.amax() <= s * (1.0 + 1e-12) && got.amax() <= wanted.amax());
        if wanted.amax() <= s {
            assert_eq!(got, wanted);
        } else {
            assert_relative_eq!(got.amax(), s, max_relative = 1e-12);
        }
        // Parallel to eq. (3)'s command, so ∂V·θ̇ < 0 still.
        assert_relative_eq!(got.normalize(), wanted.normalize(), epsilon = 1e-9);
        assert!(e.gradient.dot(&got) < 0.0);
    }
}
