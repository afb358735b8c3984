//! The diffusion stack end to end on a 2-mode toy distribution: a small
//! ConditionalUnet1D trained briefly with the DDPM ε-objective samples both modes with
//! 8 DDIM steps, and sampling with a fixed seed is deterministic. This tests the
//! schedule and the sampler, not just shapes.

use burn::optim::{AdamWConfig, GradientsParams};
use burn::tensor::{Device, Distribution, Tensor};
use cgp_policy::diffusion::{NoiseScheduler, NoiseSchedulerConfig};
use cgp_policy::unet::{ConditionalUnet1d, ConditionalUnet1dConfig};

const HORIZON: usize = 8;
const DIM: usize = 2;
const COND: usize = 4;
const MODE: f32 = 0.7;

/// Constant trajectories at +MODE or −MODE, half each.
fn batch(n: usize, device: &Device) -> Tensor<3> {
    let signs = Tensor::<1>::random([n], Distribution::Bernoulli(0.5), device)
        .mul_scalar(2.0)
        .sub_scalar(1.0);
    signs
        .reshape([n, 1, 1])
        .mul_scalar(MODE)
        .repeat_dim(1, HORIZON)
        .repeat_dim(2, DIM)
}

fn train(device: &Device, steps: usize) -> ConditionalUnet1d {
    device.seed(0);
    let scheduler = NoiseScheduler::new(NoiseSchedulerConfig::new()).expect("schedule");
    let mut net = ConditionalUnet1dConfig::new(DIM, COND)
        .with_step_embed_dim(16)
        .with_down_dims(vec![32, 64])
        .init(device);
    let mut optim = AdamWConfig::new().with_weight_decay(1e-6).init();
    let n = 64;
    let mut rng_t = 12345u64;
    for step in 0..steps {
        let x0 = batch(n, device);
        let eps = Tensor::<3>::random([n, HORIZON, DIM], Distribution::Normal(0.0, 1.0), device);
        let t: Vec<usize> = (0..n)
            .map(|_| {
                rng_t = rng_t
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((rng_t >> 33) % 100) as usize
            })
            .collect();
        let xt = scheduler.add_noise(x0, eps.clone(), &t).expect("in range");
        let tf: Vec<f32> = t.iter().map(|&v| v as f32).collect();
        let pred = net.forward(
            xt,
            Tensor::<1>::from_floats(tf.as_slice(), device),
            Tensor::<2>::zeros([n, COND], device),
        );
        let loss = (pred - eps).powf_scalar(2.0).mean();
        if step % 100 == 0 || step + 1 == steps {
            let v: Vec<f32> = loss.clone().into_data().try_to_vec().expect("f32");
            eprintln!("toy step {step}: loss {:.4}", v[0]);
        }
        let grads = GradientsParams::from_grads(loss.backward(), &net);
        net = optim.step(1e-3, net, grads);
    }
    net
}

fn sample(net: &ConditionalUnet1d, device: &Device, n: usize, seed: u64) -> Vec<f32> {
    let scheduler = NoiseScheduler::new(NoiseSchedulerConfig::new()).expect("schedule");
    device.seed(seed);
    let mut x = Tensor::<3>::random([n, HORIZON, DIM], Distribution::Normal(0.0, 1.0), device);
    for &t in scheduler.timesteps() {
        let tt = Tensor::<1>::from_floats(vec![t as f32; n].as_slice(), device);
        let eps = net.forward(x.clone(), tt, Tensor::<2>::zeros([n, COND], device));
        x = scheduler.ddim_step(eps, t, x).expect("in range");
    }
    x.into_data().try_to_vec::<f32>().expect("f32")
}

#[test]
fn a_briefly_trained_unet_samples_both_modes_and_ddim_is_deterministic() {
    let device = Device::flex().autodiff();
    let net = train(&device, 600);
    let n = 64;
    let samples = sample(&net, &device, n, 7);
    let means: Vec<f32> = samples
        .chunks_exact(HORIZON * DIM)
        .map(|s| s.iter().sum::<f32>() / s.len() as f32)
        .collect();
    let plus = means.iter().filter(|m| (**m - MODE).abs() < 0.25).count();
    let minus = means.iter().filter(|m| (**m + MODE).abs() < 0.25).count();
    eprintln!("samples near +{MODE}: {plus}, near -{MODE}: {minus}, of {n}");
    assert!(
        plus >= n / 5 && minus >= n / 5,
        "both modes must be sampled ({plus} / {minus})"
    );
    assert!(
        plus + minus >= n * 3 / 4,
        "most samples land on a mode ({plus} + {minus} of {n})"
    );
    assert_eq!(
        samples,
        sample(&net, &device, n, 7),
        "same seed, same samples"
    );
    assert_ne!(
        samples,
        sample(&net, &device, n, 8),
        "another seed, other samples"
    );
}
