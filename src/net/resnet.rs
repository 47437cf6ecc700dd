//! ResNet18 without its last FC layer (section III-A, "feature extractor"), with a width
//! multiplier. Parameter paths follow torchvision (`conv1`, `bn1`, `layer1.0.conv1`,
//! `layer2.0.downsample.0`, ...), so ImageNet weights converted from torchvision load at
//! width 1.

use tch::nn::{self, FuncT, Module, ModuleT};
use tch::Tensor;

/// A bias-free 2-D convolution that computes in its input's precision: the weight is held in
/// fp32 (what Adam updates and checkpoints store) and cast to the input's kind in the forward
/// pass, as PyTorch's autocast does, so a bf16 input ([`super::TrunkPrecision::Bf16`]) runs
/// the bf16 kernels and the gradient reaches the fp32 weight through the cast. An fp32 input
/// runs exactly as `nn::Conv2D`.
#[derive(Debug)]
struct Conv {
    inner: nn::Conv2D,
    stride: i64,
    padding: i64,
}

impl Module for Conv {
    fn forward(&self, xs: &Tensor) -> Tensor {
        let w = &self.inner.ws;
        let w = if w.kind() == xs.kind() {
            w.shallow_clone()
        } else {
            w.to_kind(xs.kind())
        };
        let (s, p) = (self.stride, self.padding);
        xs.conv2d(&w, None::<&Tensor>, [s, s], [p, p], [1, 1], 1)
    }
}

fn conv2d(p: nn::Path, c_in: i64, c_out: i64, ksize: i64, padding: i64, stride: i64) -> Conv {
    let cfg = nn::ConvConfig {
        stride,
        padding,
        bias: false,
        ..Default::default()
    };
    Conv {
        inner: nn::conv2d(p, c_in, c_out, ksize, cfg),
        stride,
        padding,
    }
}

fn downsample(p: nn::Path, c_in: i64, c_out: i64, stride: i64) -> nn::SequentialT {
    if stride != 1 || c_in != c_out {
        nn::seq_t()
            .add(conv2d(&p / "0", c_in, c_out, 1, 0, stride))
            .add(nn::batch_norm2d(&p / "1", c_out, Default::default()))
    } else {
        nn::seq_t()
    }
}

fn basic_block(p: nn::Path, c_in: i64, c_out: i64, stride: i64) -> impl ModuleT {
    let conv1 = conv2d(&p / "conv1", c_in, c_out, 3, 1, stride);
    let bn1 = nn::batch_norm2d(&p / "bn1", c_out, Default::default());
    let conv2 = conv2d(&p / "conv2", c_out, c_out, 3, 1, 1);
    let bn2 = nn::batch_norm2d(&p / "bn2", c_out, Default::default());
    let down = downsample(&p / "downsample", c_in, c_out, stride);
    nn::func_t(move |xs, train| {
        let ys = xs
            .apply(&conv1)
            .apply_t(&bn1, train)
            .relu()
            .apply(&conv2)
            .apply_t(&bn2, train);
        (xs.apply_t(&down, train) + ys).relu()
    })
}

fn basic_layer(p: nn::Path, c_in: i64, c_out: i64, stride: i64) -> nn::SequentialT {
    nn::seq_t()
        .add(basic_block(&p / "0", c_in, c_out, stride))
        .add(basic_block(&p / "1", c_out, c_out, 1))
}

/// Channels of the four stages at a width multiplier (64, 128, 256, 512 at width 1).
pub fn stage_channels(width: f64) -> [i64; 4] {
    [64, 128, 256, 512].map(|c| ((c as f64 * width).round() as i64).max(1))
}

/// The ResNet18 trunk: [B, 3, N, N] float → [B, 512·width·grid²] features: the last stage's
/// map average-pooled onto a grid × grid grid and flattened. grid = 1 is the paper's (and
/// torchvision's) global average pooling; a larger grid keeps where in the image a feature
/// fired, which global pooling leaves the network to encode in its channels. With `coords`,
/// two channels holding each pixel's x and y in [−1, 1] join the image before `conv1`
/// (CoordConv, Liu et al. 2018): every filter can then respond to where it is, so even
/// globally pooled features say where the cube is. With `attention` (and grid 1) the map is
/// pooled with weights softmax(w · x + b) over its locations (`attn_pool`, a 1 × 1
/// convolution to one logit a location, built at zero: the average pool). With `keypoints`
/// ([`KEYPOINTS`] of them) the features also hold where each of K learned maps of the third
/// stage peaks (`keypoint_features`).
pub fn resnet18_trunk(
    p: &nn::Path,
    width: f64,
    grid: i64,
    coords: bool,
    attention: bool,
    keypoints: bool,
) -> FuncT<'static> {
    let [c1, c2, c3, c4] = stage_channels(width);
    let conv1 = conv2d(p / "conv1", if coords { 5 } else { 3 }, c1, 7, 3, 2);
    let bn1 = nn::batch_norm2d(p / "bn1", c1, Default::default());
    let layer1 = basic_layer(p / "layer1", c1, c1, 1);
    let layer2 = basic_layer(p / "layer2", c1, c2, 2);
    let layer3 = basic_layer(p / "layer3", c2, c3, 2);
    let layer4 = basic_layer(p / "layer4", c3, c4, 2);
    let zero = nn::ConvConfig {
        ws_init: nn::Init::Const(0.0),
        bs_init: nn::Init::Const(0.0),
        ..Default::default()
    };
    let attn = attention.then(|| nn::conv2d(p / "attn_pool", c4, 1, 1, zero));
    let kp = keypoints.then(|| nn::conv2d(p / "keypoints", c3, KEYPOINTS, 1, Default::default()));
    nn::func_t(move |xs, train| {
        let xs = if coords {
            with_coordinates(xs)
        } else {
            xs.shallow_clone()
        };
        let xs = xs
            .apply(&conv1)
            .apply_t(&bn1, train)
            .relu()
            .max_pool2d([3, 3], [2, 2], [1, 1], [1, 1], false)
            .apply_t(&layer1, train)
            .apply_t(&layer2, train)
            .apply_t(&layer3, train);
        let points = kp.as_ref().map(|kp| keypoint_features(&xs, kp));
        let xs = xs.apply_t(&layer4, train);
        let pooled = match &attn {
            Some(attn) => attention_pool(&xs, attn),
            None => xs.adaptive_avg_pool2d([grid, grid]).flatten(1, -1),
        };
        match points {
            Some(points) => tch::Tensor::cat(&[pooled, points], 1),
            None => pooled,
        }
    })
}

/// Keypoints of [`resnet18_trunk`]: K maps of the third stage.
pub const KEYPOINTS: i64 = 32;

/// The spatial soft-argmax of Levine et al. (2016, "End-to-end training of deep visuomotor
/// policies"): for each of the K maps `kp(x)` (a 1 × 1 convolution of the third stage's map
/// x [B, C, h, w]) a softmax over its locations and the expected column and row in [−1, 1]
/// under it: [B, 2K], each pair where that map fires, in the view's own frame. Scaled by
/// 1 / √(2K) so the block's norm is at most 1, that of the L2-normalised pooled features.
fn keypoint_features(xs: &tch::Tensor, kp: &nn::Conv2D) -> tch::Tensor {
    let logits = xs.apply(kp);
    let (b, k, h, w) = logits.size4().expect("a 4-D map");
    let p = logits.view([b, k, h * w]).softmax(-1, logits.kind());
    let [col, row] = coordinate_grid(h, w, (logits.kind(), logits.device()));
    let at = p.matmul(&tch::Tensor::stack(
        &[col.reshape([h * w]), row.reshape([h * w])],
        1,
    )); // [B, K, 2]
    at.view([b, 2 * k]) / ((2 * k) as f64).sqrt()
}

/// [B, C, H, W] → [B, C]: the sum over locations of x weighted by softmax(attn(x)).
fn attention_pool(xs: &tch::Tensor, attn: &nn::Conv2D) -> tch::Tensor {
    let weights = xs.apply(attn).flatten(2, -1).softmax(-1, xs.kind()); // [B, 1, HW]
    xs.flatten(2, -1)
        .matmul(&weights.transpose(1, 2))
        .flatten(1, -1)
}

/// [B, C, H, W] → [B, C + 2, H, W]: the pixel's x (column) and y (row) in [−1, 1] appended.
fn with_coordinates(xs: &tch::Tensor) -> tch::Tensor {
    let (b, h, w) = (xs.size()[0], xs.size()[2], xs.size()[3]);
    let [x, y] = coordinate_grid(h, w, (xs.kind(), xs.device()))
        .map(|c| c.view([1, 1, h, w]).expand([b, 1, h, w], false));
    tch::Tensor::cat(&[xs.shallow_clone(), x, y], 1)
}

/// Each location's column and row of an h × w map, in [−1, 1]: two [h, w] tensors.
fn coordinate_grid(h: i64, w: i64, opts: (tch::Kind, tch::Device)) -> [tch::Tensor; 2] {
    let col = tch::Tensor::linspace(-1.0, 1.0, w, opts)
        .view([1, w])
        .expand([h, w], false);
    let row = tch::Tensor::linspace(-1.0, 1.0, h, opts)
        .view([h, 1])
        .expand([h, w], false);
    [col, row]
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Device, Kind, Tensor};

    #[test]
    fn coordinate_channels_hold_each_pixels_column_and_row() {
        let xs = Tensor::zeros([2, 1, 3, 5], (Kind::Float, Device::Cpu));
        let out = with_coordinates(&xs);
        assert_eq!(out.size(), [2, 3, 3, 5]);
        for (b, r, c) in [(0, 0, 0), (1, 2, 4), (1, 1, 3), (0, 2, 1)] {
            let at = |ch: i64| out.double_value(&[b, ch, r, c]);
            assert_eq!(at(0), 0.0);
            assert!(
                (at(1) - (-1.0 + 2.0 * c as f64 / 4.0)).abs() < 1e-6,
                "column at {c}"
            );
            assert!(
                (at(2) - (-1.0 + 2.0 * r as f64 / 2.0)).abs() < 1e-6,
                "row at {r}"
            );
        }
    }

    #[test]
    fn a_keypoint_is_where_its_map_peaks() {
        // One map that is 40 × the input's first channel, which is 1 at row 2, column 7 of a
        // 4 × 10 map and 0 elsewhere: its softmax is all but one-hot there.
        let vs = nn::VarStore::new(Device::Cpu);
        let mut kp = nn::conv2d(vs.root() / "kp", 3, 1, 1, Default::default());
        tch::no_grad(|| {
            let w = Tensor::zeros([1, 3, 1, 1], (Kind::Float, Device::Cpu));
            let _ = w.narrow(1, 0, 1).fill_(40.0);
            kp.ws.copy_(&w);
            if let Some(b) = kp.bs.as_mut() {
                let _ = b.zero_();
            }
        });
        let x = Tensor::zeros([1, 3, 4, 10], (Kind::Float, Device::Cpu));
        let _ = x.get(0).get(0).get(2).get(7).fill_(1.0);
        let got = Vec::<f32>::try_from(keypoint_features(&x, &kp).flatten(0, -1)).unwrap();
        let scale = (2.0f32).sqrt();
        let (col, row) = (-1.0 + 2.0 * 7.0 / 9.0, -1.0 + 2.0 * 2.0 / 3.0);
        assert!(
            (got[0] * scale - col).abs() < 1e-3,
            "column {} for {col}",
            got[0] * scale
        );
        assert!(
            (got[1] * scale - row).abs() < 1e-3,
            "row {} for {row}",
            got[1] * scale
        );
    }
}
