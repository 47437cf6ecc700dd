//! The inference API for the servo: a trained checkpoint mapping (image, θ) → (V̂, ∂V̂).
//! Images get the centre crop that matches the checkpoint's training crops, as in evaluation.

use std::path::Path;

use tch::{nn, Device, Kind, Tensor};

use crate::checkpoint::{load_weights, CheckpointMeta, ValueTarget};
use crate::net::{joint_descriptors, ClfNet, ModelConfig};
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
    chain: Chain,
    device: Device,
    pub input_size: usize,
    pub view: Option<ViewKind>,
    /// The centre crop fraction matching the checkpoint's training crops (none: the image
    /// is used as it is).
    pub center_crop: Option<f64>,
    /// What the network's outputs are; [`ClfEstimator::infer`] maps them to V̂ and ∂V̂ on V_η's
    /// scale ([`ValueTarget::to_value_scale`]).
    pub value_target: ValueTarget,
    /// A global network's view when not the paper's whole frame (its checkpoint's
    /// `global_view`).
    pub global_view: Option<crate::render::GlobalViewSpec>,
}

impl ClfEstimator {
    /// Loads `best.safetensors` (or any checkpoint) with its JSON.
    pub fn load(weights: &Path) -> Result<Self> {
        let meta = CheckpointMeta::for_weights(weights)?;
        let device = crate::device::device();
        let mut vs = nn::VarStore::new(device);
        let net = ClfNet::new(&vs.root(), &meta.model);
        load_weights(&mut vs, weights)?;
        Ok(ClfEstimator {
            net,
            _vs: vs,
            chain: RobotModel::ur5().chain,
            device,
            input_size: meta.input_size,
            view: Some(meta.view),
            center_crop: meta
                .train_config
                .augment
                .enabled
                .then_some(meta.train_config.augment.crop_fraction)
                .filter(|&f| f < 1.0),
            value_target: meta.train_config.loss.value_target,
            global_view: meta.global_view,
        })
    }

    /// A randomly initialised network (benchmarks).
    pub fn untrained(model: &ModelConfig, input_size: usize, device: Device) -> Self {
        let vs = nn::VarStore::new(device);
        let net = ClfNet::new(&vs.root(), model);
        ClfEstimator {
            net,
            _vs: vs,
            chain: RobotModel::ur5().chain,
            device,
            input_size,
            view: None,
            center_crop: None,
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
        let n = self.input_size as i64;
        let cropped;
        let data = match self.center_crop {
            Some(f) => {
                let mut out = vec![0u8; image.data.len()];
                crate::net::center_view(&image.data, self.input_size, f, &mut out);
                cropped = out;
                &cropped
            }
            None => &image.data,
        };
        let out = tch::no_grad(|| {
            let img = Tensor::from_slice(data).view([1, n, n, 3]);
            let x = ClfNet::prepare_images(&img, self.device);
            let t: [f32; 6] = theta.map(|v| v as f32).into();
            let g = joint_descriptors(&self.chain, &[t]).to_device(self.device);
            let raw = self.net.forward(&x, &g, false).to_kind(Kind::Double);
            self.value_target
                .to_value_scale(&raw)
                .to_device(Device::Cpu)
        });
        let v: Vec<f64> =
            Vec::<f64>::try_from(out.view([7])).map_err(|e| Error::Torch(e.to_string()))?;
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
}
