//! Does a second cube in the local view pull the local network off the first? For every
//! kept failure of a Table II run that stopped between two cubes, the local network is
//! evaluated at the failure's final θ three times: with the scene as it was, with only the
//! nearest cube, and with only the second one. For each it prints V̂ (against the true V_η of
//! the same cubes, eq. 2 with the metric of eq. 4) and the tool velocity that the descent
//! θ̇ = −∂V̂ (eq. 3, μ = 1) would give, resolved along the line from the tool to the nearest
//! cube (cm/s, positive: toward it), beside the same for the exact cLf's −∂V_η.
//!
//! `cargo run --release --example neighbour_probe -- GLOBAL LOCAL TABLE2_DIR`

use clf::clf::{evaluate, grasp_goals, ClfParams};
use clf::eval::{by_distance, Placement, Stop};
use clf::servo::{Network, Observation, ServoPolicy};

mod common;

fn main() -> anyhow::Result<()> {
    let mut probe = common::failure_probe("neighbour_probe")?;
    let model = &probe.model;
    let params = ClfParams::default();
    println!(
        "trial                  cubes: V̂ (V_η) toward-nearest cm/s | nearest only | second only"
    );
    let mut sums = [[0.0f64; 3]; 3];
    let mut n = 0.0;
    let mut escapes = 0;
    for path in &probe.failures {
        let common::Failure {
            name,
            cubes,
            theta,
            look,
            ..
        } = probe.failure(path)?;
        let tool = model.chain.tool_in_base(&theta).translation.vector;
        let centres: Vec<[f64; 2]> = cubes.iter().map(|c| c.position_xy).collect();
        let Some(place) = Placement::of(tool.into(), &centres) else {
            continue;
        };
        if place.stop() != Stop::BetweenCubes {
            continue;
        }
        let order = by_distance(tool.into(), &centres);
        let (a, b) = (cubes[order[0]], cubes[order[1]]);
        let toward =
            nalgebra::Vector3::new(a.position_xy[0] - tool.x, a.position_xy[1] - tool.y, 0.0)
                .normalize();
        let jac = model.chain.jacobian_base(&theta);
        let mut line = format!("{name:22}");
        for (k, set) in [cubes.clone(), vec![a], vec![b]].iter().enumerate() {
            let obs = Observation {
                t: 0.0,
                theta: &theta,
                cubes: set,
                appearance: &look,
                gripper_opening: 0.07,
                frame: None,
                seen: None,
            };
            let est = probe.policy.estimate(Network::Local, &obs)?;
            let exact = evaluate(&model.chain, &theta, &grasp_goals(set, true), &params);
            let truth = exact.as_ref().map_or(f64::NAN, |e| e.value_weighted);
            let toward_nearest = |grad: nalgebra::Vector6<f64>| {
                100.0 * (jac * -grad).fixed_rows::<3>(3).dot(&toward)
            };
            let along = toward_nearest(nalgebra::Vector6::from(est.gradient));
            let along_true = exact.map_or(f64::NAN, |e| toward_nearest(e.gradient));
            line += &format!(
                " | {:6.3} ({:5.3}) {:+6.1} ({:+6.1})",
                est.value, truth, along, along_true
            );
            if k == 0 && along * along_true > 0.0 && along.abs() > ESCAPE_CM_S {
                escapes += 1;
            }
            sums[k][0] += est.value;
            sums[k][1] += along;
            sums[k][2] += along_true;
        }
        n += 1.0;
        println!("{line}");
    }
    for (k, what) in ["the scene's cubes", "the nearest alone", "the second alone"]
        .iter()
        .enumerate()
    {
        println!(
            "mean over {n} between-cube stops, {what}: V̂ {:.3}; toward the nearest {:+.1} cm/s (exact cLf {:+.1})",
            sums[k][0] / n,
            sums[k][1] / n,
            sums[k][2] / n
        );
    }
    println!(
        "with the scene's cubes, the descent moves the tool faster than {ESCAPE_CM_S} cm/s the way the exact cLf does at {escapes} of the {n} stops"
    );
    Ok(())
}

/// A tool speed along the line to the nearest cube that counts as leaving the stop (cm/s).
const ESCAPE_CM_S: f64 = 3.0;
