//! The running error sums of an evaluation pass, behind [`crate::checkpoint::EvalMetrics`].

use tch::{Kind, Tensor};

use crate::checkpoint::{AuxMetrics, SubsetMetrics};

/// Running sums for [`AuxMetrics`].
#[derive(Debug, Default)]
pub(super) struct AuxSums {
    n: f64,
    se: [f64; 4],
    sum: [f64; 4],
    sq: [f64; 4],
}

impl AuxSums {
    /// Adds a batch: the head's outputs and the targets, each [B, 4].
    pub(super) fn add(&mut self, out: &Tensor, target: &Tensor) {
        let col = |t: Tensor| -> Vec<f64> {
            Vec::<f64>::try_from(t.sum_dim_intlist(&[0i64][..], false, Kind::Double))
                .expect("[4] sums")
        };
        let (se, sum, sq) = (
            col((out - target).square()),
            col(target.shallow_clone()),
            col(target.square()),
        );
        for k in 0..4 {
            self.se[k] += se[k];
            self.sum[k] += sum[k];
            self.sq[k] += sq[k];
        }
        self.n += target.size()[0] as f64;
    }

    pub(super) fn finish(&self) -> Option<AuxMetrics> {
        (self.n > 0.0).then(|| {
            let n = self.n;
            let rmse = self.se.map(|e| (e / n).sqrt());
            let sd: [f64; 4] = std::array::from_fn(|k| {
                (self.sq[k] / n - (self.sum[k] / n).powi(2)).max(0.0).sqrt()
            });
            let ratio = std::array::from_fn(|k| rmse[k] / sd[k].max(1e-9));
            AuxMetrics { rmse, sd, ratio }
        })
    }
}

/// Sums of squared and relative errors over (a subset of) a pass.
#[derive(Default)]
pub(super) struct ErrorSums {
    pub(super) n: f64,
    se_v: f64,
    se_dv: f64,
    re_v: f64,
    re_dv: f64,
}

impl ErrorSums {
    /// Adds a batch: predictions and labels, and a 0/1 float mask [B] of the samples to count.
    pub(super) fn add(&mut self, out: &Tensor, v: &Tensor, dv: &Tensor, mask: &Tensor) {
        let sum = |t: Tensor| t.sum(Kind::Double).double_value(&[]);
        let ev = out.select(1, 0) - v;
        let edv = out.narrow(1, 1, 6) - dv;
        self.n += sum(mask.shallow_clone());
        self.se_v += sum(ev.square() * mask);
        self.se_dv += sum(edv
            .square()
            .sum_dim_intlist(&[1i64][..], false, Kind::Float)
            * mask);
        self.re_v += sum(ev.abs() / v.abs().clamp_min(1e-6) * mask);
        let dn = edv.norm_scalaropt_dim(2, [1], false)
            / dv.norm_scalaropt_dim(2, [1], false).clamp_min(1e-6);
        self.re_dv += sum(dn * mask);
    }

    /// The errors of a subset bounded by `below` ([`SubsetMetrics::below`]).
    pub(super) fn subset(&self, below: f64) -> SubsetMetrics {
        let (rmse_v, rmse_dv, mre_v, mre_dv) = self.finish();
        SubsetMetrics {
            below,
            samples: self.n as usize,
            rmse_v,
            rmse_dv,
            mre_v,
            mre_dv,
        }
    }

    /// (RMSE V̂, RMSE ∂V̂ per component, MRE V̂, MRE ∂V̂).
    pub(super) fn finish(&self) -> (f64, f64, f64, f64) {
        let n = self.n.max(1.0);
        (
            (self.se_v / n).sqrt(),
            (self.se_dv / (6.0 * n)).sqrt(),
            self.re_v / n,
            self.re_dv / n,
        )
    }
}
