//! Kinematics and the cLf: FK, Jacobians, IK, g(θ), labels.

use std::hint::black_box;
use std::time::Duration;

use rand::{Rng, SeedableRng};

use super::{benchmark_cubes, time_ns, BenchResult};
use crate::clf::{evaluate, grasp_goals, ClfParams, Labeller};
use crate::robot::{joint_descriptor, JointAngles, RobotModel, UrGeometry};

/// Runs the kinematics and cLf benchmarks of the foundation.
pub fn run_kinematics(model: &RobotModel, round: Duration) -> Vec<BenchResult> {
    let chain = &model.chain;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let thetas: Vec<JointAngles> = (0..256)
        .map(|_| JointAngles::from_fn(|_, _| rng.random_range(-3.0..3.0)))
        .collect();
    let n = thetas.len();
    let mut out = Vec::new();
    let mut push = |name: &str, ns: f64| {
        out.push(BenchResult {
            name: name.to_string(),
            ns_per_call: ns,
            gflop: None,
        })
    };
    push(
        "fk",
        time_ns(round, |i| {
            black_box(chain.forward_kinematics(black_box(&thetas[i % n])));
        }),
    );
    push(
        "jacobian_body",
        time_ns(round, |i| {
            black_box(chain.jacobian_body(black_box(&thetas[i % n])));
        }),
    );
    push(
        "jacobian_base",
        time_ns(round, |i| {
            black_box(chain.jacobian_base(black_box(&thetas[i % n])));
        }),
    );
    push(
        "fk_plus_jacobian_body",
        time_ns(round, |i| {
            let f = chain.forward_kinematics(black_box(&thetas[i % n]));
            black_box(chain.jacobian_body_at(&f));
        }),
    );
    if let Ok(ur) = UrGeometry::from_chain(chain) {
        let poses: Vec<_> = thetas
            .iter()
            .map(|t| chain.forward_kinematics(t).flange_in_base)
            .collect();
        push(
            "ik_all",
            time_ns(round, |i| {
                black_box(ur.solve_flange(black_box(&poses[i % n])));
            }),
        );
    }
    push(
        "g_theta",
        time_ns(round, |i| {
            black_box(joint_descriptor(
                &chain.forward_kinematics(black_box(&thetas[i % n])),
            ));
        }),
    );
    let cubes = benchmark_cubes();
    let labeller = Labeller::new(chain.clone(), Default::default(), true);
    let goals = grasp_goals(&cubes, true);
    push(
        "label",
        time_ns(round, |i| {
            black_box(labeller.label_goals(&goals, black_box(&thetas[i % n])).ok());
        }),
    );
    let params = ClfParams::default();
    push(
        "clf_value_gradient_3cubes_x4",
        time_ns(round, |i| {
            black_box(evaluate(chain, black_box(&thetas[i % n]), &goals, &params));
        }),
    );
    out
}
