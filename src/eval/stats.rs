//! The statistics of Table II: binomial standard deviations, means and sample standard
//! deviations, and Welch's two-sample t-test.

use serde::Serialize;
use statrs::distribution::{ContinuousCDF, StudentsT};

/// The binomial standard deviation of a success rate, √(p(1 − p)/n) (the paper's "80 ±
/// 7.3 %" for 24/30).
pub fn binomial_sd(successes: usize, n: usize) -> f64 {
    if n == 0 {
        return f64::NAN;
    }
    let p = successes as f64 / n as f64;
    (p * (1.0 - p) / n as f64).sqrt()
}

/// Mean and sample standard deviation (n − 1); (NaN, NaN) for no values, sd NaN for one.
pub fn mean_sd(values: &[f64]) -> (f64, f64) {
    let n = values.len();
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let mean = values.iter().sum::<f64>() / n as f64;
    if n == 1 {
        return (mean, f64::NAN);
    }
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    (mean, var.sqrt())
}

/// A two-sample t-test result.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TTest {
    /// t = (mean_a − mean_b) / √(s_a²/n_a + s_b²/n_b).
    pub t: f64,
    /// Welch–Satterthwaite degrees of freedom.
    pub df: f64,
    /// Two-sided p-value.
    pub p_value: f64,
}

/// Welch's two-sample t-test (unequal variances) of `a` against `b`; for success rates the
/// samples are the trials' 0/1 outcomes. With both variances zero the means either agree
/// (t = 0, p = 1) or differ with certainty (t = ±∞, p = 0).
pub fn welch_t_test(a: &[f64], b: &[f64]) -> TTest {
    let (ma, sa) = mean_sd(a);
    let (mb, sb) = mean_sd(b);
    let (na, nb) = (a.len() as f64, b.len() as f64);
    let (va, vb) = (sa * sa / na, sb * sb / nb);
    let se2 = va + vb;
    if se2.is_nan() || se2 <= 0.0 {
        let same = ma == mb;
        return TTest {
            t: if same {
                0.0
            } else {
                f64::INFINITY.copysign(ma - mb)
            },
            df: na + nb - 2.0,
            p_value: if same { 1.0 } else { 0.0 },
        };
    }
    let t = (ma - mb) / se2.sqrt();
    let df = se2 * se2 / (va * va / (na - 1.0) + vb * vb / (nb - 1.0));
    let dist = StudentsT::new(0.0, 1.0, df).expect("df > 0");
    TTest {
        t,
        df,
        p_value: 2.0 * (1.0 - dist.cdf(t.abs())),
    }
}

/// The Wilson score interval of a binomial proportion at 95 % (z = 1.96): (lower, upper);
/// (0, 1) for no trials. Unlike p ± 1.96 sd it stays inside [0, 1] and is not empty at
/// 0 or n successes, which small sweeps reach.
pub fn wilson_interval(successes: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (z, nf) = (1.96f64, n as f64);
    let p = successes as f64 / nf;
    let denom = 1.0 + z * z / nf;
    let centre = (p + z * z / (2.0 * nf)) / denom;
    let half = z * (p * (1.0 - p) / nf + z * z / (4.0 * nf * nf)).sqrt() / denom;
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// The exact two-sided sign test of `b` outcomes one way against `c` the other (McNemar's
/// test on the discordant pairs of a paired comparison): P(|X − m/2| ≥ |b − m/2|) for
/// X ~ Binomial(m = b + c, ½). 1 when there is no discordant pair.
pub fn sign_test(b: usize, c: usize) -> f64 {
    let m = b + c;
    if m == 0 {
        return 1.0;
    }
    let k = b.min(c);
    // 2 P(X ≤ k), summed in logs to stay finite for large m.
    let ln_half_m = m as f64 * 0.5f64.ln();
    let mut ln_choose = 0.0f64;
    let mut tail = 0.0f64;
    for i in 0..=k {
        if i > 0 {
            ln_choose += ((m - i + 1) as f64).ln() - (i as f64).ln();
        }
        tail += (ln_choose + ln_half_m).exp();
    }
    (2.0 * tail).min(1.0)
}
