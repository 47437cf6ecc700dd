//! Criterion benches of the foundation's hot paths: FK (all frames), Jacobians, IK, g(θ), and
//! the cLf value + gradient with 3 cubes × 4 symmetric frames.
//!
//! `cargo bench --bench kinematics`

use std::hint::black_box;

use clf::clf::{evaluate, grasp_goals, ClfParams};
use clf::robot::{joint_descriptor, JointAngles, RobotModel, UrGeometry};
use criterion::{criterion_group, criterion_main, Criterion};
use rand::{Rng, SeedableRng};

fn thetas() -> Vec<JointAngles> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(42);
    (0..256)
        .map(|_| JointAngles::from_fn(|_, _| rng.random_range(-3.0..3.0)))
        .collect()
}

fn benches(c: &mut Criterion) {
    let model = RobotModel::ur5();
    let chain = &model.chain;
    let ts = thetas();
    let n = ts.len();
    let mut i = 0usize;
    let mut next = move || {
        i = (i + 1) % n;
        i
    };
    c.bench_function("fk_all_frames", |b| {
        b.iter(|| black_box(chain.forward_kinematics(black_box(&ts[next()]))))
    });
    c.bench_function("jacobian_body", |b| {
        b.iter(|| black_box(chain.jacobian_body(black_box(&ts[next()]))))
    });
    c.bench_function("jacobian_base", |b| {
        b.iter(|| black_box(chain.jacobian_base(black_box(&ts[next()]))))
    });
    c.bench_function("fk_plus_jacobian_body", |b| {
        b.iter(|| {
            let f = chain.forward_kinematics(black_box(&ts[next()]));
            black_box(chain.jacobian_body_at(&f))
        })
    });
    let ur = UrGeometry::from_chain(chain).unwrap();
    let poses: Vec<_> = ts.iter().map(|t| chain.tool_in_base(t)).collect();
    c.bench_function("ik_all_solutions", |b| {
        b.iter(|| black_box(ur.solve_tool(black_box(&poses[next()]))))
    });
    c.bench_function("g_theta", |b| {
        b.iter(|| {
            black_box(joint_descriptor(
                &chain.forward_kinematics(black_box(&ts[next()])),
            ))
        })
    });
    let cubes = clf::bench::benchmark_cubes();
    let goals = grasp_goals(&cubes, true);
    let params = ClfParams::default();
    c.bench_function("clf_value_gradient_3cubes_x4", |b| {
        b.iter(|| black_box(evaluate(chain, black_box(&ts[next()]), &goals, &params)))
    });
}

criterion_group!(kinematics, benches);
criterion_main!(kinematics);
