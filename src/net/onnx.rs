//! [`ClfNet`](super::ClfNet) in evaluation mode as an ONNX graph (opset 17), for inference
//! engines (ONNX Runtime is clf's own CPU backend, `crate::infer`) and for deploying a
//! trained cLf elsewhere (`clf export --onnx`).
//!
//! The graph computes exactly `ClfNet::forward(x, g, train = false)` up to float rounding,
//! with each batch norm folded into the convolution before it (W' = W·γ/√(σ² + ε),
//! b' = β − μ·γ/√(σ² + ε), ε = 1e-5 as in tch's `batch_norm2d`):
//!
//! - input `image` [1, 3, N, N]: the normalised image, as `ClfNet::prepare_images` makes it;
//! - input `joints` [1, J]: the normalised joint descriptor g̃(θ), as `ClfNet::joint_features`
//!   makes it (J = 72, or 74 with the tool-yaw harmonics; [`joint_features`] computes it);
//! - output `out` [1, 7]: V̂ then ∂V̂ on the checkpoint's value target, as `forward` returns.
//!
//! The trunk's features are L2-normalised in the graph (ReduceL2, Max with 1e-12, Div), and
//! the output standardisation is a Mul and an Add. With K > 1 hypotheses
//! ([`ModelConfig::slots`]) FC3's [1, 7K] is reshaped to [K, 7], standardised, and the row of
//! least V̂ gathered (MatMul with e₀, ArgMin, Gather): `out` is still [1, 7]. CoordConv's two
//! channels ([`ModelConfig::coord_channels`]) are a constant joined to the image before `conv1`.
//! Models with a feature batch norm or a pooling grid other than 1 are refused.

use std::collections::HashMap;

use prost::Message;
use tch::{Kind, Tensor};

use super::onnx_proto::{
    attr_f, attr_i, attr_ints, value_info, GraphProto, ModelProto, NodeProto, OperatorSetIdProto,
    TensorProto, FLOAT, INT64,
};
use super::{stage_channels, ModelConfig};
use crate::{Error, Result};

/// tch's `batch_norm2d` default ε.
const BN_EPS: f32 = 1e-5;

/// The ONNX model (serialised `ModelProto`) of a network with `cfg`, its weights in
/// `variables` (a `VarStore`'s, torchvision names), for N × N input images.
pub fn export(variables: &HashMap<String, Tensor>, cfg: &ModelConfig, n: usize) -> Result<Vec<u8>> {
    let refuse = |field: &str, message: &str| Error::InvalidSetting {
        what: "ONNX export".into(),
        field: field.into(),
        message: message.into(),
    };
    if cfg.feature_bn {
        return Err(refuse(
            "model.feature_bn",
            "a feature batch norm is not exported (only false)",
        ));
    }
    if cfg.keypoints {
        return Err(refuse(
            "model.keypoints",
            "the keypoint features are not exported (only false)",
        ));
    }
    if cfg.pool_grid != 1 {
        return Err(refuse(
            "model.pool_grid",
            &format!("{} is not exported (only 1)", cfg.pool_grid),
        ));
    }
    let mut g = Graph {
        vars: variables,
        nodes: Vec::new(),
        inits: Vec::new(),
    };
    let joints = cfg.joint_features_len() as i64;
    let [c1, c2, c3, c4] = stage_channels(cfg.width);
    let image = if cfg.coord_channels {
        // CoordConv's two channels (`resnet18_trunk`), a constant after the image's three.
        let coords = g.constant("coords", vec![1, 2, n as i64, n as i64], coordinates(n));
        g.node("Concat", &["image", &coords], vec![attr_i("axis", 1)])
    } else {
        "image".into()
    };
    let x = g.conv_bn("conv1", "bn1", &image, 2, 3)?;
    let x = g.node("Relu", &[&x], vec![]);
    let mut x = g.node(
        "MaxPool",
        &[&x],
        vec![
            attr_ints("kernel_shape", &[3, 3]),
            attr_ints("strides", &[2, 2]),
            attr_ints("pads", &[1, 1, 1, 1]),
        ],
    );
    for (layer, (c_in, c_out, stride)) in [(c1, c1, 1), (c1, c2, 2), (c2, c3, 2), (c3, c4, 2)]
        .into_iter()
        .enumerate()
    {
        let p = format!("layer{}", layer + 1);
        x = g.block(&format!("{p}.0"), &x, stride, stride != 1 || c_in != c_out)?;
        x = g.block(&format!("{p}.1"), &x, 1, false)?;
    }
    let f = if cfg.attention_pool {
        g.attention_pool(&x, c4)?
    } else {
        let x = g.node("GlobalAveragePool", &[&x], vec![]);
        g.node("Flatten", &[&x], vec![attr_i("axis", 1)])
    };
    let norm = g.node(
        "ReduceL2",
        &[&f],
        vec![attr_ints("axes", &[1]), attr_i("keepdims", 1)],
    );
    let eps = g.constant("l2_eps", vec![1], vec![1e-12]);
    let norm = g.node("Max", &[&norm, &eps], vec![]);
    let f = g.node("Div", &[&f, &norm], vec![]);
    let h = g.node("Concat", &[&f, "joints"], vec![attr_i("axis", 1)]);
    let h = g.gemm("head.fc1", &h)?;
    let h = g.node("Relu", &[&h], vec![]);
    let h = g.gemm("head.fc2", &h)?;
    let h = g.node("Relu", &[&h], vec![]);
    g.output_head(cfg, &h)?;
    // The last node's output is the graph's.
    g.nodes.last_mut().expect("nodes").output = vec!["out".into()];
    let n = n as i64;
    let model = ModelProto {
        ir_version: 8,
        producer_name: "clf".into(),
        producer_version: env!("CARGO_PKG_VERSION").into(),
        doc_string: "clf ClfNet (eval): image [1,3,N,N] normalised, joints [1,J] normalised g(theta) -> out [1,7] (V, dV)".into(),
        graph: Some(GraphProto {
            node: g.nodes,
            name: "clf".into(),
            initializer: g.inits,
            input: vec![value_info("image", &[1, 3, n, n]), value_info("joints", &[1, joints])],
            output: vec![value_info("out", &[1, 7])],
        }),
        opset_import: vec![OperatorSetIdProto {
            domain: String::new(),
            version: 17,
        }],
    };
    Ok(model.encode_to_vec())
}

/// The coordinate channels of an N × N image, planar: each pixel's column, then its row, as
/// torch's `linspace(−1, 1, N)` gives them (its two halves counted from either end).
fn coordinates(n: usize) -> Vec<f32> {
    let step = 2.0 / (n.max(2) - 1) as f32;
    let at = |i: usize| {
        if i < n / 2 {
            -1.0 + step * i as f32
        } else {
            1.0 - step * (n - 1 - i) as f32
        }
    };
    let x = (0..n * n).map(|k| at(k % n));
    let y = (0..n * n).map(|k| at(k / n));
    x.chain(y).collect()
}

/// The graph under construction.
struct Graph<'a> {
    vars: &'a HashMap<String, Tensor>,
    nodes: Vec<NodeProto>,
    inits: Vec<TensorProto>,
}

impl Graph<'_> {
    /// FC3 on the hidden layer `h`, the output standardisation and, with K > 1 hypotheses,
    /// the selection of the one of least V̂; the last node is the output.
    fn output_head(&mut self, cfg: &ModelConfig, h: &str) -> Result<()> {
        let mut z = self.gemm("head.fc3", h)?;
        if cfg.slots > 1 {
            // The K hypotheses as rows [K, 7] (the batch is 1), standardised like one.
            let shape = self.constant_i64("slots_shape", vec![2], &[cfg.slots, 7]);
            z = self.node("Reshape", &[&z, &shape], vec![]);
        }
        if cfg.standardised_outputs {
            let s = self.weight("head.out_scale")?;
            let m = self.weight("head.out_shift")?;
            let scaled = self.node("Mul", &[&z, &s], vec![]);
            z = self.node("Add", &[&scaled, &m], vec![]);
        }
        if cfg.slots > 1 {
            // `select_slot`: the row of least V̂ (ArgMin takes the first on a tie, as torch).
            let mut first = vec![0f32; 7];
            first[0] = 1.0;
            let e0 = self.constant("slots_value", vec![7, 1], first);
            let v = self.node("MatMul", &[&z, &e0], vec![]);
            let k = self.node(
                "ArgMin",
                &[&v],
                vec![attr_i("axis", 0), attr_i("keepdims", 0)],
            );
            self.node("Gather", &[&z, &k], vec![attr_i("axis", 0)]);
        }
        Ok(())
    }

    /// A weight of the network as f32 values and its shape.
    fn values(&self, name: &str) -> Result<(Vec<f32>, Vec<i64>)> {
        let t = self.vars.get(name).ok_or_else(|| Error::InvalidSetting {
            what: "ONNX export".into(),
            field: name.into(),
            message: "missing from the network's weights".into(),
        })?;
        let t = t
            .to_kind(Kind::Float)
            .to_device(tch::Device::Cpu)
            .contiguous();
        let shape = t.size();
        let v = Vec::<f32>::try_from(t.flatten(0, -1)).map_err(|e| Error::Torch(e.to_string()))?;
        Ok((v, shape))
    }

    fn constant_i64(&mut self, name: &str, dims: Vec<i64>, values: &[i64]) -> String {
        self.inits.push(TensorProto {
            dims,
            data_type: INT64,
            name: name.into(),
            raw_data: values.iter().flat_map(|v| v.to_le_bytes()).collect(),
        });
        name.into()
    }

    fn constant(&mut self, name: &str, dims: Vec<i64>, values: Vec<f32>) -> String {
        self.inits.push(TensorProto {
            dims,
            data_type: FLOAT,
            name: name.into(),
            raw_data: values.iter().flat_map(|v| v.to_le_bytes()).collect(),
        });
        name.into()
    }

    /// A weight as an initializer of the same name.
    fn weight(&mut self, name: &str) -> Result<String> {
        let (v, shape) = self.values(name)?;
        Ok(self.constant(name, shape, v))
    }

    /// Appends a node of `op` on `inputs`; returns its output's name.
    fn node(
        &mut self,
        op: &str,
        inputs: &[&str],
        attribute: Vec<super::onnx_proto::AttributeProto>,
    ) -> String {
        let out = format!("{}_{}", op.to_lowercase(), self.nodes.len());
        self.nodes.push(NodeProto {
            input: inputs.iter().map(|s| s.to_string()).collect(),
            output: vec![out.clone()],
            name: out.clone(),
            op_type: op.into(),
            attribute,
        });
        out
    }

    /// Convolution `conv` (bias-free, square kernel) followed by batch norm `bn`, folded.
    fn conv_bn(&mut self, conv: &str, bn: &str, x: &str, stride: i64, pad: i64) -> Result<String> {
        let (mut w, shape) = self.values(&format!("{conv}.weight"))?;
        let (gamma, _) = self.values(&format!("{bn}.weight"))?;
        let (beta, _) = self.values(&format!("{bn}.bias"))?;
        let (mean, _) = self.values(&format!("{bn}.running_mean"))?;
        let (var, _) = self.values(&format!("{bn}.running_var"))?;
        let per_out = w.len() / shape[0] as usize;
        let mut bias = vec![0f32; shape[0] as usize];
        for o in 0..shape[0] as usize {
            let s = gamma[o] / (var[o] + BN_EPS).sqrt();
            w[o * per_out..(o + 1) * per_out]
                .iter_mut()
                .for_each(|v| *v *= s);
            bias[o] = beta[o] - mean[o] * s;
        }
        let k = shape[2];
        let wn = self.constant(&format!("{conv}.folded_weight"), shape.clone(), w);
        let bn_ = self.constant(&format!("{conv}.folded_bias"), vec![shape[0]], bias);
        Ok(self.node(
            "Conv",
            &[x, &wn, &bn_],
            vec![
                attr_ints("kernel_shape", &[k, k]),
                attr_ints("strides", &[stride, stride]),
                attr_ints("pads", &[pad, pad, pad, pad]),
            ],
        ))
    }

    /// torchvision's BasicBlock: relu(bn2(conv2(relu(bn1(conv1 x)))) + shortcut).
    fn block(&mut self, p: &str, x: &str, stride: i64, downsample: bool) -> Result<String> {
        let y = self.conv_bn(&format!("{p}.conv1"), &format!("{p}.bn1"), x, stride, 1)?;
        let y = self.node("Relu", &[&y], vec![]);
        let y = self.conv_bn(&format!("{p}.conv2"), &format!("{p}.bn2"), &y, 1, 1)?;
        let short = if downsample {
            self.conv_bn(
                &format!("{p}.downsample.0"),
                &format!("{p}.downsample.1"),
                x,
                stride,
                0,
            )?
        } else {
            x.to_string()
        };
        let sum = self.node("Add", &[&y, &short], vec![]);
        Ok(self.node("Relu", &[&sum], vec![]))
    }

    /// `resnet18_trunk`'s attention pooling of the last map x [1, C, h, w] → [1, C]: the
    /// locations' softmax weights of the 1 × 1 convolution `attn_pool`, then Σ weight · x.
    fn attention_pool(&mut self, x: &str, channels: i64) -> Result<String> {
        let (w, b) = (
            self.weight("attn_pool.weight")?,
            self.weight("attn_pool.bias")?,
        );
        let logits = self.node("Conv", &[x, &w, &b], vec![]);
        let flat = self.constant_i64("attn_flat", vec![3], &[1, 1, -1]);
        let logits = self.node("Reshape", &[&logits, &flat], vec![]);
        let weights = self.node("Softmax", &[&logits], vec![attr_i("axis", 2)]);
        let weights = self.node(
            "Transpose",
            &[&weights],
            vec![attr_ints("perm", &[0, 2, 1])],
        );
        let map = self.constant_i64("attn_map", vec![3], &[1, channels, -1]);
        let map = self.node("Reshape", &[x, &map], vec![]);
        let pooled = self.node("MatMul", &[&map, &weights], vec![]);
        Ok(self.node("Flatten", &[&pooled], vec![attr_i("axis", 1)]))
    }

    /// A linear layer y = x Wᵀ + b.
    fn gemm(&mut self, p: &str, x: &str) -> Result<String> {
        let w = self.weight(&format!("{p}.weight"))?;
        let b = self.weight(&format!("{p}.bias"))?;
        Ok(self.node(
            "Gemm",
            &[x, &w, &b],
            vec![
                attr_f("alpha", 1.0),
                attr_f("beta", 1.0),
                attr_i("transB", 1),
            ],
        ))
    }
}

/// g̃(θ) of `ClfNet::joint_features` for one joint descriptor g (72 entries): with the
/// tool-yaw harmonics, cos 4ψ and sin 4ψ appended from g's entries 60 and 61 (e^{4iψ} from
/// e^{2iψ}); then L2-normalised.
pub fn joint_features(g: &[f32], tool_yaw_harmonics: bool) -> Vec<f32> {
    let mut v = g.to_vec();
    if tool_yaw_harmonics {
        let (c, s) = (g[60], g[61]);
        let r2 = (c * c + s * s).max(1e-12);
        let (c2, s2) = ((c * c - s * s) / r2, 2.0 * c * s / r2);
        v.push(c2 * c2 - s2 * s2);
        v.push(2.0 * c2 * s2);
    }
    let norm = v.iter().map(|x| x * x).sum::<f32>().sqrt().max(1e-12);
    v.iter_mut().for_each(|x| *x /= norm);
    v
}
