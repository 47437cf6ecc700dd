//! Batches from a dataset on a background thread: shards streamed one at a time, samples
//! split 90 / 10 by scene, shuffled per epoch, augmented, with the Siamese joint descriptors
//! computed ahead, so loading overlaps the training step.

use std::sync::mpsc::{sync_channel, Receiver};
use std::thread::JoinHandle;

use rand::seq::SliceRandom;
use tch::Tensor;

use super::augment::augment;
use crate::checkpoint::AugmentConfig;
use crate::checkpoint::ValueTarget;
use crate::dataset::{stream_rng, Dataset, ShardData};
use crate::net::center_view;
use crate::net::siamese_descriptors;
use crate::render::ViewKind;
use crate::robot::Chain;
use crate::Result;

/// A sample waiting for its batch: image, θ, value target, ∂V target, the goal cube's
/// (x, y, yaw) in the base frame, and its [`Batch::neighbour`] distance.
type Pending = (Vec<u8>, [f32; 6], f32, [f32; 6], [f32; 3], f32);

/// What the auxiliary head of [`crate::net::ModelConfig::aux_head`] regresses, from the
/// sample's θ and the cube of its nearest goal: the cube's offset from the tool in the base
/// frame's x and y (in units of [`aux_position_unit`]), and cos 4ψ, sin 4ψ of the cube's own
/// yaw ψ in the base frame (4-fold: a cube turned by 90° looks the same).
///
/// Why these: V_η near a cube is dominated by the yaw between cube and tool, a product of
/// what the image shows (the cube's yaw) and what θ gives (the tool's): neither alone says
/// anything about it, so the gradient of eq. (8) gives the trunk no signal until the head
/// has learnt the product — the plateau of the first epochs. Each of these targets is a
/// function of the image alone (the camera is fixed in the base frame; the local view is
/// centred on the tool), so it teaches the trunk to see the cube from the first step. None
/// of it reaches the controller.
pub const AUX_TARGETS: [&str; 4] = ["dx", "dy", "cos4yaw", "sin4yaw"];

/// The unit of the auxiliary position targets (m): about the spread of the offsets the
/// view's dataset samples (`configs/cpu.toml`: σ = 3 cm, r ≤ 8 cm local; σ = 20 cm, r ≤ 50 cm
/// global), so that they weigh like the yaw targets.
pub fn aux_position_unit(view: ViewKind) -> f64 {
    match view {
        ViewKind::Local => 0.1,
        ViewKind::Global => 0.5,
    }
}

/// The auxiliary targets of one sample (see [`AUX_TARGETS`]); `unit` from
/// [`aux_position_unit`].
pub fn aux_targets(chain: &Chain, theta: &[f32; 6], cube: [f32; 3], unit: f64) -> [f32; 4] {
    let tool = chain.tool_in_base(&crate::robot::JointAngles::from(theta.map(f64::from)));
    let p = tool.translation.vector;
    let yaw4 = 4.0 * f64::from(cube[2]);
    [
        ((f64::from(cube[0]) - p.x) / unit) as f32,
        ((f64::from(cube[1]) - p.y) / unit) as f32,
        yaw4.cos() as f32,
        yaw4.sin() as f32,
    ]
}

/// One batch, ready for the network.
pub struct Batch {
    /// u8 [B, N, N, 3].
    pub images: Tensor,
    pub thetas: Vec<[f32; 6]>,
    /// [B] and [B, 6] targets.
    pub value: Tensor,
    pub gradient: Tensor,
    /// [7B, 72] joint descriptors (θ, then θ + Δθ e_i).
    pub g7: Tensor,
    /// [B, 4] auxiliary targets ([`AUX_TARGETS`]).
    pub aux: Tensor,
    /// [B] horizontal distance (m, table frame) from the goal's cube to the nearest other
    /// cube of the scene ([`neighbour_distance`]); [`NO_NEIGHBOUR`] when it is alone.
    pub neighbour: Tensor,
}

/// [`Batch::neighbour`] of a sample whose cube is the scene's only one.
pub const NO_NEIGHBOUR: f32 = 1e9;

/// Horizontal distance (m) from cube `goal` of `cubes` ((x, y, yaw) in the table frame) to the
/// nearest other cube; [`NO_NEIGHBOUR`] when there is none. Two cubes this close both lie in
/// a local crop over the point between them, where the multi-goal cLf (eq. 5) has its ridge.
pub fn neighbour_distance(cubes: &[[f32; 3]], goal: usize) -> f32 {
    cubes
        .iter()
        .enumerate()
        .filter(|&(k, _)| k != goal)
        .map(|(_, c)| (c[0] - cubes[goal][0]).hypot(c[1] - cubes[goal][1]))
        .fold(NO_NEIGHBOUR, f32::min)
}

/// Which samples a pass reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Split {
    Train,
    Eval,
}

/// Whether a scene is held out for evaluation (a fixed hash of the scene index).
pub fn is_eval_scene(scene: i64, eval_fraction: f64, seed: u64) -> bool {
    let mut z = (scene as u64) ^ seed.wrapping_mul(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^= z >> 31;
    (z % 10_000) < (eval_fraction * 10_000.0) as u64
}

/// What the loader thread needs.
#[derive(Clone)]
pub struct LoaderSpec {
    pub dataset: Dataset,
    pub chain: Chain,
    pub split: Split,
    pub batch_size: usize,
    pub eval_fraction: f64,
    pub seed: u64,
    pub epoch: u64,
    pub augment: Option<AugmentConfig>,
    /// Without `augment`: the centre crop fraction of the training augmentation, so
    /// evaluation sees images at the scale training did ([`crate::net::center_view`]).
    pub center_crop: Option<f64>,
    pub delta_theta: f64,
    /// Which (value, gradient) labels the batches carry ([`ValueTarget::labels`]).
    pub value_target: ValueTarget,
    /// `loss.value_cap` for training batches ([`crate::checkpoint::cap_labels`]); 0 for
    /// evaluation, which keeps the true labels.
    pub value_cap: f32,
    /// Check each shard's SHA-256 (the trainer does in its first epoch and evaluation only).
    pub verify_checksums: bool,
    /// The vision diagnostic of Table I: when set, every sample is paired with the image of
    /// another sample of its shard, from another scene (a permutation drawn from this seed),
    /// labels and θ unchanged. A network that uses its camera gets much worse.
    pub permute_images: Option<u64>,
}

/// The image partner of each sample of a shard for [`LoaderSpec::permute_images`]: a seeded
/// permutation of `0..scenes.len()` in which no sample keeps an image of its own scene
/// whenever that is possible (no scene holds more than half the shard; the shards of
/// `clf gen-dataset` hold 100 scenes of 20 samples).
pub fn image_permutation(scenes: &[i64], seed: u64, shard: u64) -> Vec<usize> {
    let n = scenes.len();
    let mut perm: Vec<usize> = (0..n).collect();
    let mut rng = stream_rng(seed, 11, shard);
    perm.shuffle(&mut rng);
    // Repair same-scene pairs by swapping partners with a later (cyclically) sample whose
    // partner suits both; each swap removes a clash without creating one.
    for i in 0..n {
        if scenes[perm[i]] != scenes[i] {
            continue;
        }
        if let Some(j) = (1..n)
            .map(|k| (i + k) % n)
            .find(|&j| scenes[perm[j]] != scenes[i] && scenes[perm[i]] != scenes[j])
        {
            perm.swap(i, j);
        }
    }
    perm
}

/// Starts the loader; batches arrive on the receiver, `Err` on a bad shard. Dropping the
/// receiver stops the thread.
pub fn spawn(spec: LoaderSpec, prefetch: usize) -> (Receiver<Result<Batch>>, JoinHandle<()>) {
    let (tx, rx) = sync_channel(prefetch.max(1));
    let handle = std::thread::spawn(move || {
        let _ = produce(&spec, |b| tx.send(b).is_ok());
    });
    (rx, handle)
}

/// Sample `i`'s (value, gradient) labels as the batches carry them: capped by
/// `spec.value_cap`, then in `spec.value_target`'s terms.
fn sample_labels(spec: &LoaderSpec, d: &ShardData, i: usize) -> (f32, [f32; 6]) {
    let (v, v_eta, g) = crate::checkpoint::cap_labels(
        d.value[i],
        d.value_weighted[i],
        d.gradient(i),
        spec.value_cap,
    );
    spec.value_target.labels(v, v_eta, g)
}

fn produce(spec: &LoaderSpec, mut emit: impl FnMut(Result<Batch>) -> bool) -> Option<()> {
    let ds = &spec.dataset;
    let mut rng = stream_rng(spec.seed, 7, spec.epoch);
    let mut order: Vec<usize> = (0..ds.manifest.shards.len()).collect();
    if spec.split == Split::Train {
        order.shuffle(&mut rng);
    }
    let n = ds.manifest.image_size;
    let px = n * n * 3;
    let mut pending: Vec<Pending> = Vec::new();
    let unit = aux_position_unit(ds.manifest.view);
    let flush = |pending: &mut Vec<Pending>, emit: &mut dyn FnMut(Result<Batch>) -> bool| -> bool {
        if pending.is_empty() {
            return true;
        }
        let b = pending.len() as i64;
        let mut images = Vec::with_capacity(pending.len() * px);
        let (mut thetas, mut v, mut dv, mut aux) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut neighbour = Vec::with_capacity(pending.len());
        for (img, t, val, g, cube, near) in pending.drain(..) {
            images.extend_from_slice(&img);
            neighbour.push(near);
            aux.extend(aux_targets(&spec.chain, &t, cube, unit));
            thetas.push(t);
            v.push(val);
            dv.extend_from_slice(&g);
        }
        let batch = Batch {
            images: Tensor::from_slice(&images).view([b, n as i64, n as i64, 3]),
            g7: siamese_descriptors(&spec.chain, &thetas, spec.delta_theta),
            thetas,
            value: Tensor::from_slice(&v),
            gradient: Tensor::from_slice(&dv).view([b, 6]),
            aux: Tensor::from_slice(&aux).view([b, 4]),
            neighbour: Tensor::from_slice(&neighbour),
        };
        emit(Ok(batch))
    };
    for k in order {
        let d = match if spec.verify_checksums {
            ds.shard(k)
        } else {
            ds.shard_unverified(k)
        } {
            Ok(d) => d,
            Err(e) => {
                emit(Err(e));
                return None;
            }
        };
        let partner = spec
            .permute_images
            .map(|seed| image_permutation(&d.scene_index, seed, k as u64));
        let mut idx: Vec<usize> = (0..d.len)
            .filter(|&i| {
                is_eval_scene(d.scene_index[i], spec.eval_fraction, spec.seed)
                    == (spec.split == Split::Eval)
            })
            .collect();
        if spec.split == Split::Train {
            idx.shuffle(&mut rng);
        }
        for i in idx {
            let src = d.image(partner.as_ref().map_or(i, |p| p[i]));
            let image = match &spec.augment {
                Some(cfg) if cfg.enabled => {
                    let mut out = vec![0u8; px];
                    let mut arng =
                        stream_rng(spec.seed ^ 0x5a5a, spec.epoch, d.sample_index[i] as u64);
                    augment(src, n, cfg, &mut arng, &mut out);
                    out
                }
                _ => match spec.center_crop {
                    Some(f) if f < 1.0 => {
                        let mut out = vec![0u8; px];
                        center_view(src, n, f, &mut out);
                        out
                    }
                    _ => src.to_vec(),
                },
            };
            let (value, gradient) = sample_labels(spec, &d, i);
            // The goal's cube (slots of absent cubes are skipped, as in the labels).
            let (cubes, goal) = (d.cubes(i), d.cube[i].max(0) as usize);
            let (cube, near) = match cubes.get(goal) {
                Some(&c) => (c, neighbour_distance(&cubes, goal)),
                None => ([0.0; 3], NO_NEIGHBOUR),
            };
            pending.push((image, d.theta(i), value, gradient, cube, near));
            if pending.len() == spec.batch_size && !flush(&mut pending, &mut emit) {
                return None;
            }
        }
    }
    flush(&mut pending, &mut emit);
    Some(())
}
