//! The cLf regressor of Fig. 2: image features f̃_φ(I) and the joint-angle decoder g̃(θ), both
//! L2-normalised and concatenated, then FC 2048 – ReLU – FC 1024 – ReLU – FC 7 (eq. 6).
//! Output 0 is V̂, outputs 1..6 are ∂V̂. With [`ModelConfig::slots`] K > 1, FC3 has 7K outputs,
//! K hypotheses of (V̂, ∂V̂), and the network's output is the one of least V̂ ([`select_slot`]).

use serde::{Deserialize, Serialize};
use tch::nn::{self, FuncT};
use tch::{Kind, Tensor};

use super::resnet::{resnet18_trunk, stage_channels, KEYPOINTS};
use crate::robot::{joint_descriptor, Chain, JointAngles, JOINT_DESCRIPTOR_LEN};

/// Architecture options.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// Width multiplier of the ResNet18 trunk (1 = the paper's; 0.25 = 16 channels in the
    /// first stage).
    pub width: f64,
    /// Hidden sizes of the regressor (paper: 2048, 1024).
    #[serde(with = "crate::io::exact")]
    pub hidden: [i64; 2],
    /// FC3 regresses standardised labels: the outputs are s ⊙ z + μ, with μ and s the mean
    /// and standard deviation of each of the 7 labels on the training split, held as fixed
    /// (not trained) weights `head.out_shift` and `head.out_scale`. The network's outputs stay
    /// V̂ and ∂V̂ in their own units; the losses weigh each error in units of its label's
    /// spread ([`ClfNet::error_scale`]). Off in the paper (and in checkpoints without it).
    #[serde(default)]
    pub standardised_outputs: bool,
    /// An auxiliary head on the image features alone (FC 256 – ReLU – FC 4) regresses the
    /// goal cube's offset from the tool and its own 4-fold yaw ([`crate::train::AUX_TARGETS`]),
    /// during training only, so that the trunk learns to look at the cube; the controller
    /// never reads it. Off in the paper.
    #[serde(default)]
    pub aux_head: bool,
    /// The trunk's last map is average-pooled onto pool_grid × pool_grid cells and flattened
    /// ([`super::resnet18_trunk`]): 1 (the paper's global average pooling) or more.
    #[serde(default = "one")]
    pub pool_grid: i64,
    /// Pixel coordinates as two extra input channels of `conv1` ([`super::resnet18_trunk`]).
    /// Off in the paper (and torchvision's `conv1` then no longer loads).
    #[serde(default)]
    pub coord_channels: bool,
    /// Batch-normalise the trunk's features (`head.feature_bn`) before the L2 normalisation
    /// of eq. (6): the features' spread across images, not their common direction, then
    /// sets where f̃ points. Off in the paper.
    #[serde(default)]
    pub feature_bn: bool,
    /// Append cos 4ψ and sin 4ψ of the tool's yaw ψ to g(θ) before its normalisation
    /// ([`ClfNet::joint_features`]). The grasp frames of a cube repeat every 90° of yaw, so
    /// near a cube V_η depends on cos 4(ψ_cube − ψ_tool): a product of the cube's 4-fold yaw,
    /// which the image shows, and the tool's, which g(θ) holds only as the first harmonic
    /// (the entries of R_6). Given the harmonic, the product is bilinear in the two inputs.
    /// With [`ModelConfig::aux_head`] it takes the networks off the θ-only plateau in the
    /// first epoch; either alone does not (docs/ablations.md, "What makes the networks see"). In the
    /// spirit of section III-A ("save the regressor from approximating the forward
    /// kinematics"). Off in the paper.
    #[serde(default)]
    pub tool_yaw_harmonics: bool,
    /// K hypotheses of (V̂, ∂V̂) from one FC3 of 7K outputs; the network's V̂ is their least
    /// and its ∂V̂ that hypothesis's own, as eq. (2)'s V is the least of the goals' values
    /// and its gradient the nearest goal's. Trained as multiple choice (each sample's error
    /// is that of the hypothesis nearest its label, plus that of the one selected:
    /// [`crate::net::clf_loss`]), so where the image leaves open which of two cubes is the
    /// nearer, one hypothesis may follow each instead of one regressing their mean, whose
    /// gradients cancel between the cubes. 1 (the paper, and checkpoints without the field):
    /// one hypothesis.
    #[serde(default = "one")]
    pub slots: i64,
    /// Pool the trunk's last map with learned weights instead of their mean: softmax over the
    /// map's locations of one logit each, a 1 × 1 convolution of the map (`attn_pool`;
    /// [`super::resnet18_trunk`]). Global average pooling hands the head the sum of what every
    /// location saw, two cubes' features together; the weights can take one cube's. With
    /// `pool_grid = 1` only. Zero weights are the average pool, which is how `--init` from a
    /// checkpoint without it begins. Off in the paper.
    #[serde(default)]
    pub attention_pool: bool,
    /// The features also hold [`super::resnet::KEYPOINTS`] keypoints: where each of as many
    /// learned maps of the third stage fires (a spatial soft-argmax, its expected column and
    /// row in the view), appended to the L2-normalised pooled features. Pooling hands the head
    /// what the map saw, not where; at the local view's 160 px the third stage is 10 × 10.
    /// Off in the paper; not exported to ONNX.
    #[serde(default)]
    pub keypoints: bool,
}

fn one() -> i64 {
    1
}

impl Default for ModelConfig {
    fn default() -> Self {
        ModelConfig {
            width: 1.0,
            hidden: [2048, 1024],
            standardised_outputs: false,
            aux_head: false,
            pool_grid: 1,
            coord_channels: false,
            feature_bn: false,
            tool_yaw_harmonics: false,
            slots: 1,
            attention_pool: false,
            keypoints: false,
        }
    }
}

impl ModelConfig {
    /// Entries of the normalised joint descriptor g̃(θ) the head takes: g(θ)'s 72, and
    /// cos 4ψ, sin 4ψ with [`ModelConfig::tool_yaw_harmonics`].
    pub fn joint_features_len(&self) -> usize {
        JOINT_DESCRIPTOR_LEN + if self.tool_yaw_harmonics { 2 } else { 0 }
    }

    /// The one change a fine-tune may make to its `--init`'s architecture, if this is `init`
    /// with exactly that change: its one hypothesis made K > 1 (every hypothesis begins as
    /// the init's head), coordinate channels (`conv1`'s two new input channels begin at zero
    /// weight) or attention pooling (zero logits: the average pool). Each begins as the init's
    /// network. `None`: the same architecture, or another one.
    pub fn init_change(&self, init: &ModelConfig) -> Option<InitChange> {
        let only = |changed: ModelConfig| *self == changed;
        if init.slots == 1
            && self.slots > 1
            && only(ModelConfig {
                slots: self.slots,
                ..init.clone()
            })
        {
            Some(InitChange::SplitHypothesis)
        } else if !init.coord_channels
            && only(ModelConfig {
                coord_channels: true,
                ..init.clone()
            })
        {
            Some(InitChange::AddCoordinates)
        } else if !init.attention_pool
            && only(ModelConfig {
                attention_pool: true,
                ..init.clone()
            })
        {
            Some(InitChange::AddAttentionPool)
        } else {
            None
        }
    }
}

/// What [`ModelConfig::init_change`] allows a fine-tune to add to its `--init`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InitChange {
    SplitHypothesis,
    AddCoordinates,
    AddAttentionPool,
}

/// The precision of the trunk's training-mode passes (`train.precision`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrunkPrecision {
    /// Everything in fp32 (the paper, and checkpoints without the field).
    #[default]
    Fp32,
    /// Mixed precision for the trunk: its convolutions and batch norms run in bfloat16 on
    /// fp32 weights (cast per pass, as PyTorch's CPU autocast does; AVX-512 BF16 / AMX
    /// kernels where the CPU has them), its pooled features return to fp32 before the L2
    /// normalisation. The head, ℓ_D, ℓ_C's finite differences (eq. 9) and Adam stay fp32,
    /// and evaluation and inference (`train = false`) always run fp32.
    Bf16,
}

impl TrunkPrecision {
    pub fn is_fp32(&self) -> bool {
        *self == TrunkPrecision::Fp32
    }
}

/// ImageNet normalisation used by torchvision's ResNet weights.
pub const IMAGE_MEAN: [f64; 3] = [0.485, 0.456, 0.406];
pub const IMAGE_STD: [f64; 3] = [0.229, 0.224, 0.225];

/// The network. Build it under a `VarStore` root; trunk parameters sit at the root with
/// torchvision names, the regressor under `head.fc1`, `head.fc2`, `head.fc3`.
#[derive(Debug)]
pub struct ClfNet {
    trunk: FuncT<'static>,
    fc1: nn::Linear,
    fc2: nn::Linear,
    fc3: nn::Linear,
    tool_yaw_harmonics: bool,
    /// (s, μ) of [`ModelConfig::standardised_outputs`], each [7].
    out_affine: Option<(Tensor, Tensor)>,
    /// [`ModelConfig::aux_head`].
    aux: Option<(nn::Linear, nn::Linear)>,
    /// [`ModelConfig::feature_bn`].
    feature_bn: Option<nn::BatchNorm>,
    /// [`TrunkPrecision`] of training-mode passes ([`ClfNet::set_trunk_precision`]).
    trunk_precision: TrunkPrecision,
    pub feature_dim: i64,
    /// Of which the pooled features (the rest: keypoints, [`ModelConfig::keypoints`]).
    pooled_dim: i64,
}

impl ClfNet {
    /// Builds the network; its initial weights come from libtorch's global generator, drawn
    /// under [`super::torch_rng_lock`] so no concurrent draw interleaves.
    pub fn new(root: &nn::Path, cfg: &ModelConfig) -> Self {
        let _guard = super::torch_rng_lock();
        Self::build(root, cfg)
    }

    /// Builds the network with initial weights from seed `seed` (reproducible).
    pub fn new_seeded(root: &nn::Path, cfg: &ModelConfig, seed: u64) -> Self {
        let _guard = super::torch_rng_lock();
        tch::manual_seed(seed as i64);
        Self::build(root, cfg)
    }

    fn build(root: &nn::Path, cfg: &ModelConfig) -> Self {
        let pooled_dim = stage_channels(cfg.width)[3] * cfg.pool_grid * cfg.pool_grid;
        let feature_dim = pooled_dim + if cfg.keypoints { 2 * KEYPOINTS } else { 0 };
        let head = root / "head";
        let joints = cfg.joint_features_len() as i64;
        let input = feature_dim + joints;
        ClfNet {
            trunk: resnet18_trunk(
                root,
                cfg.width,
                cfg.pool_grid,
                cfg.coord_channels,
                cfg.attention_pool,
                cfg.keypoints,
            ),
            fc1: nn::linear(&head / "fc1", input, cfg.hidden[0], Default::default()),
            fc2: nn::linear(
                &head / "fc2",
                cfg.hidden[0],
                cfg.hidden[1],
                Default::default(),
            ),
            fc3: nn::linear(
                &head / "fc3",
                cfg.hidden[1],
                7 * cfg.slots.max(1),
                Default::default(),
            ),
            tool_yaw_harmonics: cfg.tool_yaw_harmonics,
            out_affine: cfg.standardised_outputs.then(|| {
                (
                    head.ones_no_train("out_scale", &[7]),
                    head.zeros_no_train("out_shift", &[7]),
                )
            }),
            feature_bn: cfg
                .feature_bn
                .then(|| nn::batch_norm1d(&head / "feature_bn", pooled_dim, Default::default())),
            aux: cfg.aux_head.then(|| {
                (
                    nn::linear(&head / "aux1", feature_dim, 256, Default::default()),
                    nn::linear(&head / "aux2", 256, 4, Default::default()),
                )
            }),
            trunk_precision: TrunkPrecision::Fp32,
            feature_dim,
            pooled_dim,
        }
    }

    /// Sets the precision of the trunk's training-mode passes (fp32 when built).
    pub fn set_trunk_precision(&mut self, precision: TrunkPrecision) {
        self.trunk_precision = precision;
    }

    /// The auxiliary head's outputs [B, 4] from normalised image features [B, F], when the
    /// model has one ([`ModelConfig::aux_head`]).
    pub fn aux(&self, features: &Tensor) -> Option<Tensor> {
        self.aux
            .as_ref()
            .map(|(a, b)| features.apply(a).relu().apply(b))
    }

    /// Sets the output standardisation (label means and standard deviations, 7 each: V then
    /// the 6 components of ∂V). Panics when the model was built without
    /// [`ModelConfig::standardised_outputs`] or a standard deviation is not positive.
    pub fn set_label_stats(&self, mean: &[f32; 7], sd: &[f32; 7]) {
        let (scale, shift) = self
            .out_affine
            .as_ref()
            .expect("set_label_stats on a model without standardised outputs");
        assert!(sd.iter().all(|&s| s > 0.0 && s.is_finite()), "sd {sd:?}");
        let dev = scale.device();
        tch::no_grad(|| {
            scale
                .shallow_clone()
                .copy_(&Tensor::from_slice(sd).to_device(dev));
            shift
                .shallow_clone()
                .copy_(&Tensor::from_slice(mean).to_device(dev));
        });
    }

    /// The scale in which the losses measure each output's error: s of
    /// [`ModelConfig::standardised_outputs`], or ones. [7].
    pub fn error_scale(&self) -> Tensor {
        match &self.out_affine {
            Some((scale, _)) => scale.shallow_clone(),
            None => Tensor::ones([7], (Kind::Float, self.fc3.ws.device())),
        }
    }

    /// K of [`ModelConfig::slots`].
    pub fn slots(&self) -> i64 {
        self.fc3.ws.size()[0] / 7
    }

    /// FC3 and the output standardisation (the same (s, μ) for every hypothesis): [R, 7K].
    fn output(&self, hidden: Tensor) -> Tensor {
        let z = hidden.apply(&self.fc3);
        let rows = z.size()[0];
        match &self.out_affine {
            Some((scale, shift)) => (z.view([rows, -1, 7]) * scale + shift).view([rows, -1]),
            None => z,
        }
    }

    /// u8 images [B, N, N, 3] (HWC, as stored) → normalised float [B, 3, N, N] on `device`,
    /// laid out channels-last (the permute is a view, and the conversions keep its strides):
    /// the layout in which libtorch's convolutions run 1.15–1.4× faster on the CPU than
    /// NCHW-contiguous (docs/speed.md "Speed"), so no `.contiguous()` belongs here.
    pub fn prepare_images(images_u8: &Tensor, device: tch::Device) -> Tensor {
        let x = images_u8
            .to_device(device)
            .permute([0, 3, 1, 2])
            .to_kind(Kind::Float)
            / 255.0;
        let mean = Tensor::from_slice(&IMAGE_MEAN)
            .to_kind(Kind::Float)
            .to_device(device)
            .view([1, 3, 1, 1]);
        let std = Tensor::from_slice(&IMAGE_STD)
            .to_kind(Kind::Float)
            .to_device(device)
            .view([1, 3, 1, 1]);
        (x - mean) / std
    }

    /// f̃_φ(I): L2-normalised image features [B, F] (fp32; a training-mode pass runs the
    /// trunk in [`TrunkPrecision`]).
    pub fn features(&self, images: &Tensor, train: bool) -> Tensor {
        let f = match self.trunk_precision {
            TrunkPrecision::Bf16 if train => images
                .to_kind(Kind::BFloat16)
                .apply_t(&self.trunk, train)
                .to_kind(Kind::Float),
            _ => images.apply_t(&self.trunk, train),
        };
        // The pooled features L2-normalised (eq. 6); keypoints, when there are any, after them.
        let pooled = f.narrow(1, 0, self.pooled_dim);
        let pooled = match &self.feature_bn {
            Some(bn) => l2_normalise(&pooled.apply_t(bn, train)),
            None => l2_normalise(&pooled),
        };
        if self.pooled_dim == self.feature_dim {
            return pooled;
        }
        let points = f.narrow(1, self.pooled_dim, self.feature_dim - self.pooled_dim);
        Tensor::cat(&[pooled, points], 1)
    }

    /// g̃(θ): the normalised joint descriptor [R, 72] (or [R, 74] with
    /// [`ModelConfig::tool_yaw_harmonics`]: cos 4ψ, sin 4ψ appended, ψ the yaw of the last
    /// joint frame's x axis, g entries 60 and 61; the shipped URDF's tool frame {H} has that
    /// frame's axes).
    pub fn joint_features(&self, g: &Tensor) -> Tensor {
        if !self.tool_yaw_harmonics {
            return l2_normalise(g);
        }
        let (c, s) = (g.narrow(1, 60, 1), g.narrow(1, 61, 1));
        let r2 = (c.square() + s.square()).clamp_min(1e-12);
        // (c + i s)⁴ / r⁴ = e^{4iψ}: from e^{2iψ} = (c² − s² + 2i cs) / r².
        let (c2, s2) = ((c.square() - s.square()) / &r2, &c * &s * 2.0 / &r2);
        let c4 = c2.square() - s2.square();
        let s4 = &c2 * &s2 * 2.0;
        l2_normalise(&Tensor::cat(&[g.shallow_clone(), c4, s4], 1))
    }

    /// h_ψ(f̃, g̃) of eq. (6): normalised features [R, F] and raw g(θ) [R, 72] → [R, 7K],
    /// every hypothesis ([`select_slot`] takes the network's output from it).
    pub fn head(&self, features: &Tensor, g: &Tensor) -> Tensor {
        let hidden = Tensor::cat(&[features.shallow_clone(), self.joint_features(g)], 1)
            .apply(&self.fc1)
            .relu()
            .apply(&self.fc2)
            .relu();
        self.output(hidden)
    }

    /// The head for `copies` joint vectors per image, sharing the image features: features
    /// [B, F], g [copies·B, 72] (block i holds the i-th joint vector of every image) →
    /// [copies·B, 7K]. Identical to `head(features.repeat([copies, 1]), g)`, but the image part
    /// of FC1 is computed once per image: FC1(f ⊕ g) = W_f f + W_g g + b.
    pub fn head_shared(&self, features: &Tensor, g: &Tensor, copies: i64) -> Tensor {
        let f_dim = self.feature_dim;
        let w = &self.fc1.ws;
        let from_image = features.matmul(&w.narrow(1, 0, f_dim).tr());
        let mut from_joints = self
            .joint_features(g)
            .matmul(&w.narrow(1, f_dim, w.size()[1] - f_dim).tr());
        if let Some(b) = &self.fc1.bs {
            from_joints += b;
        }
        let hidden = (from_image.repeat([copies, 1]) + from_joints)
            .relu()
            .apply(&self.fc2)
            .relu();
        self.output(hidden)
    }

    /// Full forward pass: images [B, 3, N, N] and g(θ) [B, 72] → [B, 7], the selected
    /// hypothesis ([`select_slot`]).
    pub fn forward(&self, images: &Tensor, g: &Tensor, train: bool) -> Tensor {
        select_slot(&self.head(&self.features(images, train), g))
    }
}

/// The network's output from its hypotheses [R, 7K] ([`ModelConfig::slots`]): per row, the
/// 7 outputs of the hypothesis of least V̂ (the first on a tie, as ONNX's `ArgMin`), [R, 7].
/// With K = 1 the input itself.
pub fn select_slot(out: &Tensor) -> Tensor {
    let rows = out.size()[0];
    let k = out.size()[1] / 7;
    if k == 1 {
        return out.shallow_clone();
    }
    let r = out.view([rows, k, 7]);
    let index = r
        .select(2, 0)
        .argmin(1, true)
        .view([rows, 1, 1])
        .expand([rows, 1, 7], false);
    r.gather(1, &index, false).view([rows, 7])
}

fn l2_normalise(x: &Tensor) -> Tensor {
    x / x.norm_scalaropt_dim(2, [1], true).clamp_min(1e-12)
}

/// g(θ) for a batch of joint vectors: [B, 72] float.
pub fn joint_descriptors(chain: &Chain, thetas: &[[f32; 6]]) -> Tensor {
    let mut flat = Vec::with_capacity(thetas.len() * JOINT_DESCRIPTOR_LEN);
    for t in thetas {
        flat.extend(joint_descriptor_f32(chain, t));
    }
    Tensor::from_slice(&flat).view([thetas.len() as i64, JOINT_DESCRIPTOR_LEN as i64])
}

/// g(θ) of one joint vector in f32, as the networks get it.
pub fn joint_descriptor_f32(chain: &Chain, theta: &[f32; 6]) -> Vec<f32> {
    let theta = JointAngles::from(theta.map(f64::from));
    joint_descriptor(&chain.forward_kinematics(&theta))
        .iter()
        .map(|&x| x as f32)
        .collect()
}

/// The 7 stacked joint descriptors of the Siamese regressor (section III-C): rows
/// [i·B .. (i+1)·B) hold g(θ_k + Δθ e_i) for i = 1..6, rows [0, B) hold g(θ_k). Shape [7B, 72].
pub fn siamese_descriptors(chain: &Chain, thetas: &[[f32; 6]], delta_theta: f64) -> Tensor {
    let mut all: Vec<[f32; 6]> = Vec::with_capacity(7 * thetas.len());
    all.extend_from_slice(thetas);
    for i in 0..6 {
        all.extend(thetas.iter().map(|t| {
            let mut p = *t;
            p[i] = (f64::from(p[i]) + delta_theta) as f32;
            p
        }));
    }
    joint_descriptors(chain, &all)
}
