//! Table II as Markdown, laid out like the paper's.

use super::*;

/// Table II laid out like the paper's (one row per method and condition), with the paper's
/// simulation rows and the t-tests.
pub fn table2_markdown(t: &Table2) -> String {
    let pm = |v: [f64; 2]| {
        if v[0].is_nan() {
            "–".to_string()
        } else if v[1].is_nan() {
            format!("{:.1}", v[0])
        } else {
            format!("{:.1} ± {:.1}", v[0], v[1])
        }
    };
    let mut s = format!(
        "Simulation, {} trials per condition (a third each with 1, 2, 3 cubes), seed {}, {}, control period {:.4} s, hot swap on, safety filter {}. Pose errors ᴳX_H over converged trials only.\n\n",
        t.trials,
        t.seed,
        match t.starts {
            StartDistribution::Paper => "the paper's starts (tool 20–45 cm above the table)",
            StartDistribution::Low => "low starts (tool 5–15 cm above the table)",
        },
        t.period_s,
        if t.barrier { "on" } else { "off" }
    );
    if t.shift != "none" {
        s += &format!(
            "Shift between the world and the policy (docs/reality-gap.md): `{}`.\n\n",
            t.shift
        );
    }
    s += "| Condition | Method | x (cm) | y (cm) | z (cm) | roll (°) | pitch (°) | yaw (°) | # Failed grasps | # Diverge | # Timeout | Grasp success |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n";
    for r in &t.methods {
        let e = &r.pose_error;
        s += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {}/{} | {}/{} | {}/{} | {:.1} ± {:.1} % |\n",
            r.lighting,
            r.method,
            pm(e.x_cm),
            pm(e.y_cm),
            pm(e.z_cm),
            pm(e.roll_deg),
            pm(e.pitch_deg),
            pm(e.yaw_deg),
            r.failed_grasps,
            r.converged,
            r.diverged,
            r.trials,
            r.timeouts,
            r.trials,
            100.0 * r.success_rate,
            100.0 * r.success_sd
        );
    }
    s += &format!(
        "\nWhere the trials that did not grasp stopped (the tool in the table plane): between two cubes ({:.0}–{:.0} % of the way from the nearest cube's centre to the second's, at most {:.0} % of their separation off the line), beside one cube (within {NEAR_CM:.0} cm of its centre), or away from them:\n\n| Condition | Method | not grasped | between two cubes | beside one cube | away |\n| --- | --- | --- | --- | --- | --- |\n",
        100.0 * BETWEEN_ALONG,
        100.0 * (1.0 - BETWEEN_ALONG),
        100.0 * BETWEEN_OFF_AXIS
    );
    for r in &t.methods {
        let c = &r.stops;
        s += &format!(
            "| {} | {} | {} | {} | {} | {} |\n",
            r.lighting,
            r.method,
            r.trials - r.grasped,
            c.between_cubes,
            c.beside_cube,
            c.away
        );
    }
    s += "\nPaper, Table II (simulation, 60 trials): Siam. x −0.2 ± 1.5, y −1.3 ± 1.6, z 0.7 ± 1.3 cm, roll 7.8 ± 5.3, pitch −0.8 ± 4.2, yaw −1.7 ± 7.9°, 3/60 failed grasps, 0/60 diverged, 95 ± 2.28 % success; Vanilla x −0.3 ± 1.2, y −1.3 ± 1.4, z 0.01 ± 1.06 cm, roll 6.2 ± 4.6, pitch −0.5 ± 4.0, yaw −0.8 ± 6.6°, 7/60 diverged, 75 ± 5.6 % success.\n";
    if !t.t_tests.is_empty() {
        s += "\nWelch's two-sample t-test of the success rates (Siamese vs vanilla, per-trial 0/1 outcomes):\n\n| Condition | Siam. | Vanilla | t | df | p (two-sided) |\n| --- | --- | --- | --- | --- | --- |\n";
        for c in &t.t_tests {
            s += &format!(
                "| {} | {:.1} % | {:.1} % | {:.2} | {:.1} | {:.3e} |\n",
                c.lighting,
                100.0 * c.siamese_rate,
                100.0 * c.vanilla_rate,
                c.t_test.t,
                c.t_test.df,
                c.t_test.p_value
            );
        }
    }
    s
}
