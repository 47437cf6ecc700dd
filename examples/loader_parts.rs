//! Times the loader's parts per batch of 64 at 128 px: augmentation, joint descriptors,
//! shard decoding (amortised), tensor building.
use std::time::Instant;
fn main() {
    let ds = clf::dataset::Dataset::open(std::env::args().nth(1).unwrap()).unwrap();
    let t = Instant::now();
    let d = ds.shard_unverified(0).unwrap();
    println!(
        "shard decode: {:.1} ms per shard of {}",
        t.elapsed().as_secs_f64() * 1e3,
        d.len
    );
    let cfg = clf::checkpoint::AugmentConfig::default();
    let mut rng = clf::dataset::stream_rng(1, 2, 3);
    let n = d.image_size;
    let mut out = vec![0u8; n * n * 3];
    let t = Instant::now();
    for k in 0..64 {
        clf::train::augment(d.image(k), n, &cfg, &mut rng, &mut out);
    }
    println!("augment: {:.1} ms per 64", t.elapsed().as_secs_f64() * 1e3);
    let chain = clf::robot::RobotModel::ur5().chain;
    let thetas: Vec<[f32; 6]> = (0..64).map(|k| d.theta(k)).collect();
    let t = Instant::now();
    let _g = clf::net::siamese_descriptors(&chain, &thetas, 0.05);
    println!("g7: {:.2} ms per 64", t.elapsed().as_secs_f64() * 1e3);
    let t = Instant::now();
    let mut images = Vec::with_capacity(64 * n * n * 3);
    for k in 0..64 {
        images.extend_from_slice(d.image(k));
    }
    let _x = tch::Tensor::from_slice(&images).view([64, n as i64, n as i64, 3]);
    println!("tensor: {:.2} ms per 64", t.elapsed().as_secs_f64() * 1e3);
}
