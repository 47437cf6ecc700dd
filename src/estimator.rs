//! The inference API for the servo: a trained checkpoint mapping (image, θ) → (V̂, ∂V̂).
//! Images get the centre crop that matches the checkpoint's training crops, as in evaluation.
//! The network runs on libtorch or, on the CPU by default, on ONNX Runtime (`crate::infer`);
//! both compute the same function of the same weights.

use std::path::Path;

use tch::{nn, Device, Kind, Tensor};

use crate::checkpoint::{load_weights, CheckpointMeta, ValueTarget};
use crate::infer::OrtNet;
use crate::net::{joint_descriptor_f32, joint_descriptors, ClfNet, ModelConfig};
use crate::render::RgbImage;
use crate::render::ViewKind;
use crate::robot::{Chain, JointAngles, RobotModel};
use crate::{Error, Result};

/// A network's estimate at one (image, θ).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// V̂.
    pub value: f64,
    /// ∂V̂ (rad⁻¹).
    pub gradient: [f64; 6],
}

/// A loaded cLf regressor in evaluation mode.
pub struct ClfEstimator {
    net: ClfNet,
    _vs: nn::VarStore,
    /// The same network on ONNX Runtime, when that backend runs it ([`crate::infer`]).
    ort: Option<OrtNet>,
    tool_yaw_harmonics: bool,
    chain: Chain,
    device: Device,
    pub input_size: usize,
    pub view: Option<ViewKind>,
    /// The centre crop fraction matching the checkpoint's training crops (none: the image
    /// is used as it is): [`Self::center_crop`], [`Self::set_center_crop`].
    center_crop: Option<f64>,
    /// Its table of taps for `input_size`, built with it.
    crop_taps: Option<crate::net::CenterCrop>,
    /// The input normalisation as a table, and the planar input buffer it fills (reused: a
    /// fresh half-megabyte allocation per call costs page faults), for ONNX Runtime.
    normaliser: crate::net::Normaliser,
    planar: std::sync::Mutex<Vec<f32>>,
    /// What the network's outputs are; [`ClfEstimator::infer`] maps them to V̂ and ∂V̂ on V_η's
    /// scale ([`ValueTarget::to_value_scale`]).
    pub value_target: ValueTarget,
    /// A global network's view when not the paper's whole frame (its checkpoint's
    /// `global_view`).
    pub global_view: Option<crate::render::GlobalViewSpec>,
}

impl ClfEstimator {
    /// Loads `best.safetensors` (or any checkpoint) with its JSON, on the process's backend
    /// ([`crate::infer::use_onnxruntime`]).
    pub fn load(weights: &Path) -> Result<Self> {
        Self::load_on(
            weights,
            crate::infer::use_onnxruntime(crate::device::device()),
        )
    }

    /// [`Self::load`] on ONNX Runtime (`true`) or libtorch (`false`), whatever the process's
    /// backend.
    pub fn load_on(weights: &Path, onnxruntime: bool) -> Result<Self> {
        let meta = CheckpointMeta::for_weights(weights)?;
        let device = crate::device::device();
        let mut vs = nn::VarStore::new(device);
        let net = ClfNet::new(&vs.root(), &meta.model);
        load_weights(&mut vs, weights)?;
        let ort = onnxruntime
            .then(|| OrtNet::of_network(&vs, &meta.model, meta.input_size))
            .transpose()?;
        let center_crop = meta
            .train_config
            .augment
            .enabled
            .then_some(meta.train_config.augment.crop_fraction)
            .filter(|&f| f < 1.0);
        let mut estimator = ClfEstimator {
            net,
            _vs: vs,
            ort,
            tool_yaw_harmonics: meta.model.tool_yaw_harmonics,
            chain: RobotModel::ur5().chain,
            device,
            input_size: meta.input_size,
            view: Some(meta.view),
            center_crop: None,
            crop_taps: None,
            normaliser: crate::net::Normaliser::default(),
            planar: Default::default(),
            value_target: meta.train_config.loss.value_target,
            global_view: meta.global_view,
        };
        estimator.set_center_crop(center_crop);
        Ok(estimator)
    }

    /// The centre crop fraction applied to every input image (none: the image as it is).
    pub fn center_crop(&self) -> Option<f64> {
        self.center_crop
    }

    /// The pixels of its N × N view that [`Self::infer`] reads, `[x0, y0, x1, y1)`: the
    /// centre crop's source rectangle, or the whole view without one.
    pub fn view_region(&self) -> [usize; 4] {
        self.crop_taps.as_ref().map_or(
            [0, 0, self.input_size, self.input_size],
            crate::net::CenterCrop::source_rect,
        )
    }

    /// Sets the centre crop fraction and builds its taps for `input_size`.
    pub fn set_center_crop(&mut self, fraction: Option<f64>) {
        self.center_crop = fraction;
        self.crop_taps = fraction.map(|f| crate::net::CenterCrop::new(self.input_size, f));
    }

    /// A randomly initialised network (benchmarks).
    pub fn untrained(model: &ModelConfig, input_size: usize, device: Device) -> Self {
        let vs = nn::VarStore::new(device);
        let net = ClfNet::new(&vs.root(), model);
        let ort = crate::infer::use_onnxruntime(device)
            .then(|| OrtNet::of_network(&vs, model, input_size).ok())
            .flatten();
        ClfEstimator {
            net,
            _vs: vs,
            ort,
            tool_yaw_harmonics: model.tool_yaw_harmonics,
            chain: RobotModel::ur5().chain,
            device,
            input_size,
            view: None,
            center_crop: None,
            crop_taps: None,
            normaliser: crate::net::Normaliser::default(),
            planar: Default::default(),
            value_target: ValueTarget::VEta,
            global_view: None,
        }
    }

    /// One batch-1 forward pass: V̂ and ∂V̂ for an N × N RGB8 image taken at θ.
    pub fn infer(&self, image: &RgbImage, theta: &JointAngles) -> Result<Estimate> {
        if image.width != self.input_size || image.height != self.input_size {
            return Err(Error::SizeMismatch {
                what: "policy input image side".into(),
                input: image.width,
                required: self.input_size,
            });
        }
        let t: [f32; 6] = theta.map(|v| v as f32).into();
        let v = match &self.ort {
            Some(ort) => self.infer_onnx(ort, &image.data, &t)?,
            None => {
                let cropped;
                let data = match &self.crop_taps {
                    Some(crop) => {
                        let mut out = vec![0u8; image.data.len()];
                        crop.apply(&image.data, &mut out);
                        cropped = out;
                        &cropped
                    }
                    None => &image.data,
                };
                self.infer_torch(data, &t)?
            }
        };
        if v.iter().any(|x| !x.is_finite()) {
            return Err(Error::NonFinite {
                context: "network output".into(),
                field: "V̂ or ∂V̂".into(),
                value: f64::NAN,
            });
        }
        Ok(Estimate {
            value: v[0],
            gradient: [v[1], v[2], v[3], v[4], v[5], v[6]],
        })
    }

    /// Which engine runs the network: "onnxruntime" or "torch".
    pub fn backend(&self) -> &'static str {
        if self.ort.is_some() {
            "onnxruntime"
        } else {
            "torch"
        }
    }

    /// The 7 outputs on V_η's scale, by libtorch.
    fn infer_torch(&self, data: &[u8], t: &[f32; 6]) -> Result<Vec<f64>> {
        let n = self.input_size as i64;
        let out = tch::no_grad(|| {
            let img = Tensor::from_slice(data).view([1, n, n, 3]);
            let x = ClfNet::prepare_images(&img, self.device);
            let g = joint_descriptors(&self.chain, &[*t]).to_device(self.device);
            let raw = self.net.forward(&x, &g, false).to_kind(Kind::Double);
            self.value_target
                .to_value_scale(&raw)
                .to_device(Device::Cpu)
        });
        Vec::<f64>::try_from(out.view([7])).map_err(|e| Error::Torch(e.to_string()))
    }

    /// The same by ONNX Runtime on the uncropped image: cropped and normalised in one pass
    /// into the planar input (the values `ClfNet::prepare_images` makes of the cropped
    /// bytes), the joint features as `ClfNet::joint_features` makes them.
    fn infer_onnx(&self, ort: &OrtNet, image: &[u8], t: &[f32; 6]) -> Result<Vec<f64>> {
        let norm = &self.normaliser;
        let mut x = self.planar.lock().unwrap_or_else(|e| e.into_inner());
        x.resize(image.len(), 0.0);
        match &self.crop_taps {
            Some(crop) => crop.apply_planar(image, norm, &mut x),
            None => norm.planar(image, &mut x),
        }
        let g = crate::net::onnx::joint_features(
            &joint_descriptor_f32(&self.chain, t),
            self.tool_yaw_harmonics,
        );
        let raw = ort.run(&x, &g)?.map(f64::from);
        Ok(self.value_target.to_value_scale_row(&raw).to_vec())
    }
}
