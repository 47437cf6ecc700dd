//! Where a trial ended relative to the cubes: the diagnostic behind Table II's failure
//! breakdown.
//!
//! The multi-goal cLf V = min_j V_j (eq. 2) has a ridge between two cubes, where the nearest
//! goal changes and ∂V jumps. A smooth regressor cannot jump: between two close cubes its
//! ∂V̂ averages the two pulls and can vanish, so the arm comes to rest between the cubes
//! (beside both, grasping neither). Counting the failures that end there separates this
//! failure of the learned field from imprecision beside a single cube.

use serde::Serialize;

/// The tool's final position in the table plane (base frame x, y; m) against the cube
/// centres: the nearest cube `a`, the second nearest `b`, and where the tool lies along the
/// segment from `a` to `b`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct Placement {
    /// Distance to the nearest cube's centre (cm).
    pub nearest_cm: f64,
    /// Distance to the second nearest cube's centre (cm); `None` with one cube.
    pub second_cm: Option<f64>,
    /// Centre-to-centre distance of those two cubes (cm).
    pub separation_cm: Option<f64>,
    /// The tool's projection on the segment a → b as a fraction of its length (0 at the
    /// nearest cube, 0.5 halfway; ≤ 0.5 by construction up to the off-axis offset).
    pub along: Option<f64>,
    /// The tool's distance from the line through a and b, as a fraction of the separation.
    pub off_axis: Option<f64>,
}

/// Where a failure ended, for Table II's breakdown.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Stop {
    /// Between two cubes: along ∈ [`BETWEEN_ALONG`, 1 − it], off the line by at most
    /// [`BETWEEN_OFF_AXIS`] of the separation.
    BetweenCubes,
    /// Within [`NEAR_CM`] of a cube and not between two.
    BesideCube,
    /// Farther than [`NEAR_CM`] from every cube (a stall or timeout on the way).
    Away,
}

/// The least fraction of the way to the second cube that counts as "between".
pub const BETWEEN_ALONG: f64 = 0.2;
/// The most distance from the line through the two cubes, as a fraction of their
/// separation, that counts as "between".
pub const BETWEEN_OFF_AXIS: f64 = 0.3;
/// Within this distance of a cube's centre a stop is "beside" it (cm): the half-width of
/// the local crop at the table is ≈ 9 cm.
pub const NEAR_CM: f64 = 10.0;

/// The indices of `cubes` (centres, m) ordered by their distance from `tool` (m, base frame;
/// z ignored) in the table plane, nearest first.
pub fn by_distance(tool: [f64; 3], cubes: &[[f64; 2]]) -> Vec<usize> {
    let d = |c: &[f64; 2]| (tool[0] - c[0]).hypot(tool[1] - c[1]);
    let mut order: Vec<usize> = (0..cubes.len()).collect();
    order.sort_by(|&i, &j| d(&cubes[i]).total_cmp(&d(&cubes[j])));
    order
}

impl Placement {
    /// The placement of `tool` (m, base frame; z ignored) among `cubes` (centres, m).
    /// `None` without cubes.
    pub fn of(tool: [f64; 3], cubes: &[[f64; 2]]) -> Option<Placement> {
        let p = nalgebra::Vector2::new(tool[0], tool[1]);
        let centre = |i: usize| nalgebra::Vector2::new(cubes[i][0], cubes[i][1]);
        let order = by_distance(tool, cubes);
        let a = centre(*order.first()?);
        let d_a = (p - a).norm();
        let mut out = Placement {
            nearest_cm: 100.0 * d_a,
            second_cm: None,
            separation_cm: None,
            along: None,
            off_axis: None,
        };
        if let Some(&j) = order.get(1) {
            let b = centre(j);
            let d_b = (p - b).norm();
            let ab = b - a;
            let sep = ab.norm();
            let rel = p - a;
            out.second_cm = Some(100.0 * d_b);
            out.separation_cm = Some(100.0 * sep);
            out.along = Some(rel.dot(&ab) / (sep * sep));
            out.off_axis = Some((rel.x * ab.y - rel.y * ab.x).abs() / (sep * sep));
        }
        Some(out)
    }

    /// Which of the three kinds of stop this is.
    pub fn stop(&self) -> Stop {
        let between = matches!(
            (self.along, self.off_axis),
            (Some(u), Some(o)) if (BETWEEN_ALONG..=1.0 - BETWEEN_ALONG).contains(&u) && o <= BETWEEN_OFF_AXIS
        );
        if self.nearest_cm >= NEAR_CM {
            Stop::Away
        } else if between {
            Stop::BetweenCubes
        } else {
            Stop::BesideCube
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn halfway_between_two_close_cubes() {
        // Cubes 12 cm apart on x; the tool above the midpoint, 1 cm off the line.
        let p = Placement::of([0.41, 0.01, 0.03], &[[0.35, 0.0], [0.47, 0.0]]).unwrap();
        // Both 6.08 cm away: the first listed counts as the nearest.
        assert!((p.nearest_cm - 100.0 * (0.06f64.powi(2) + 0.01f64.powi(2)).sqrt()).abs() < 1e-9);
        assert!(
            (p.second_cm.unwrap() - 100.0 * (0.06f64.powi(2) + 0.01f64.powi(2)).sqrt()).abs()
                < 1e-9
        );
        assert!((p.separation_cm.unwrap() - 12.0).abs() < 1e-9);
        assert!((p.along.unwrap() - 0.5).abs() < 1e-9);
        assert!((p.off_axis.unwrap() - 0.01 / 0.12).abs() < 1e-9);
        assert_eq!(p.stop(), Stop::BetweenCubes);
    }

    #[test]
    fn beside_one_cube_and_away() {
        // 4 cm from a along the line to b, which is 40 cm away: along 0.1, beside a.
        let p = Placement::of([0.39, 0.0, 0.03], &[[0.35, 0.0], [0.75, 0.0]]).unwrap();
        assert!((p.along.unwrap() - 0.1).abs() < 1e-9);
        assert_eq!(p.stop(), Stop::BesideCube);
        // Halfway between two cubes 40 cm apart is 20 cm from both: away, not between.
        let p = Placement::of([0.55, 0.0, 0.03], &[[0.35, 0.0], [0.75, 0.0]]).unwrap();
        assert_eq!(p.stop(), Stop::Away);
        // One cube: no second, beside within 10 cm, away beyond.
        let p = Placement::of([0.30, 0.05, 0.2], &[[0.30, 0.0]]).unwrap();
        assert_eq!((p.second_cm, p.along), (None, None));
        assert_eq!(p.stop(), Stop::BesideCube);
        assert_eq!(
            Placement::of([0.30, 0.15, 0.2], &[[0.30, 0.0]])
                .unwrap()
                .stop(),
            Stop::Away
        );
        // Far off the line between two close cubes: beside, not between.
        let p = Placement::of([0.41, 0.05, 0.03], &[[0.35, 0.0], [0.47, 0.0]]).unwrap();
        assert!((p.off_axis.unwrap() - 0.05 / 0.12).abs() < 1e-9);
        assert_eq!(p.stop(), Stop::BesideCube);
        assert!(Placement::of([0.0; 3], &[]).is_none());
    }

    #[test]
    fn cubes_in_any_order_give_the_same_placement() {
        let tool = [0.40, 0.02, 0.05];
        let cubes = [[0.70, 0.0], [0.35, 0.0], [0.47, 0.05]];
        // Distances 30.0, 5.4, 7.6 cm: b (index 1) nearest, then c, then a.
        assert_eq!(by_distance(tool, &cubes), vec![1, 2, 0]);
        let sorted = [cubes[1], cubes[2], cubes[0]];
        assert_eq!(Placement::of(tool, &cubes), Placement::of(tool, &sorted));
        assert!(by_distance(tool, &[]).is_empty());
    }
}
