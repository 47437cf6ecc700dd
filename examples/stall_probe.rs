//! Where the global network stalls: for every kept timeout of a Table II run under the global
//! network, at the failure's final θ, the global network's V̂ and ∂V̂ beside the exact cLf's
//! V_η and ∂V_η (eq. 2 with the metric of eq. 4), and beside the finite difference of the
//! network's own V̂ over θ with the frame fixed (central, Δθ = `DELTA` rad per joint: what the
//! Siamese loss ℓ_C, eq. 9, ties ∂V̂ to, and what a loop could compute from the one frame it
//! has). For each gradient: its cosine with ∂V_η, and the tool velocity the descent
//! θ̇ = −∂ (eq. 3, μ = 1) gives, toward the target cube across the table and upward (cm/s).
//!
//! `cargo run --release --example stall_probe -- GLOBAL LOCAL TABLE2_DIR`

use clf::clf::{evaluate, grasp_goals, ClfParams};
use clf::robot::JointAngles;
use clf::servo::{Network, Observation, Seen, ServoPolicy};
use nalgebra::{Vector3, Vector6};

mod common;

/// The finite difference's step (rad), ℓ_C's Δθ.
const DELTA: f64 = 0.05;

fn main() -> anyhow::Result<()> {
    let mut probe = common::failure_probe("stall_probe")?;
    let model = &probe.model;
    let params = ClfParams::default();
    println!("trial            V̂ (V_η) | cos with ∂V_η: ∂V̂, FD of V̂ | toward cube, up (cm/s): −∂V̂ | −FD | −∂V_η");
    for path in &probe.failures {
        let common::Failure {
            name,
            cubes,
            theta,
            summary,
            look,
            ..
        } = probe.failure(path)?;
        if summary["outcome"] != "timeout" {
            continue;
        }
        let target = cubes[summary["cube"].as_u64().unwrap_or(0) as usize];
        // The frame of θ, fed with θ or with θ ± Δ eᵢ.
        let seen = Seen {
            theta,
            blur_from: None,
            cubes: cubes.clone(),
            distractors: Vec::new(),
        };
        let mut at = |q: &JointAngles| {
            let obs = Observation {
                t: 0.0,
                theta: q,
                cubes: &cubes,
                appearance: &look,
                gripper_opening: 0.07,
                frame: None,
                seen: Some(&seen),
            };
            probe.policy.estimate(Network::Global, &obs)
        };
        let est = at(&theta)?;
        let mut fd = Vector6::zeros();
        for i in 0..6 {
            let (mut up, mut down) = (theta, theta);
            up[i] += DELTA;
            down[i] -= DELTA;
            fd[i] = (at(&up)?.value - at(&down)?.value) / (2.0 * DELTA);
        }
        let exact = evaluate(&model.chain, &theta, &grasp_goals(&cubes, true), &params)
            .ok_or_else(|| anyhow::anyhow!("{name}: no exact cLf at its last θ"))?;
        let jac = model.chain.jacobian_base(&theta);
        let tool = model.chain.tool_in_base(&theta).translation.vector;
        let across = Vector3::new(
            target.position_xy[0] - tool.x,
            target.position_xy[1] - tool.y,
            0.0,
        )
        .normalize();
        let motion = |g: &Vector6<f64>| {
            let v = (jac * -g).fixed_rows::<3>(3).into_owned();
            format!("{:+6.1} {:+6.1}", 100.0 * v.dot(&across), 100.0 * v.z)
        };
        let cos = |g: &Vector6<f64>| g.dot(&exact.gradient) / (g.norm() * exact.gradient.norm());
        let dv = Vector6::from(est.gradient);
        println!(
            "{name:16} {:5.3} ({:5.3}) | {:+5.2} {:+5.2} | {} | {} | {}",
            est.value,
            exact.value_weighted,
            cos(&dv),
            cos(&fd),
            motion(&dv),
            motion(&fd),
            motion(&exact.gradient)
        );
    }
    Ok(())
}
