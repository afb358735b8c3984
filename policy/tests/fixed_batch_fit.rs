//! The fitting rung: each method's denoiser, built by the real builder from the built-in
//! `quick` profile (its reduced widths, its `diffusion.prediction`), trained on one fixed
//! batch of observation windows and smooth trajectories, fits that batch. The loss is
//! below 0.01 at every diffusion step tested (0 to J − 1, the pure-noise end included),
//! and an 8-step DDIM sample from fresh noise lands within 2 % of the trajectories'
//! normalised range, as smooth as they are.
//!
//! This is what an undertrained or broken generator fails: a plan that is "the starting
//! noise, half removed" is neither close nor smooth. It is the rung below rolling a policy
//! out, and it runs in about a minute.

use burn::optim::{AdamWConfig, GradientsParams};
use burn::tensor::{Device, Distribution, Tensor};
use cgp_policy::methods::build::{DataSpec, RunConfig, TactileSpec};
use cgp_policy::methods::denoiser::{Denoiser, ObsBatch, TactileBatch};
use cgp_policy::methods::{METHODS, Method};
use cgp_policy::profile::Profile;
use cgp_policy::train::SplitMix64;

/// Windows in the batch.
const B: usize = 4;
/// Optimizer steps.
const STEPS: usize = 1200;
/// Diffusion steps at which the loss is checked.
const CHECKED_T: [usize; 6] = [0, 6, 12, 50, 84, 99];

fn data_spec() -> DataSpec {
    DataSpec {
        state_dim: 27,
        action_dim: 29,
        n_hand: 20,
        tactile: Some(TactileSpec::Array { taxels: 748 }),
        cameras: vec!["agent".into(), "wrist".into()],
        image_size: [36, 64],
        object_state: None,
    }
}

/// A fixed batch: random observations (one per window), and per window a smooth
/// trajectory of its own phase and frequency in every column, within ±0.8.
fn batch(run: &RunConfig, width: usize, device: &Device) -> (ObsBatch, Tensor<3>) {
    device.seed(11);
    let h = &run.profile.horizon;
    let [ch, cw] = run.crop_size();
    let uniform = Distribution::Uniform(-1.0, 1.0);
    let image = || Tensor::<5>::random([B, h.n_obs_steps, 3, ch, cw], uniform, device);
    let obs = ObsBatch {
        images: vec![image(), image()],
        tactile: run.method.uses_tactile().then(|| {
            TactileBatch::Array(Tensor::random([B, h.n_obs_steps, 748, 3], uniform, device))
        }),
        object_state: None,
        state: Tensor::random([B, h.n_obs_steps, run.data.state_dim], uniform, device),
    };
    let mut y = Vec::with_capacity(B * h.horizon * width);
    for b in 0..B {
        for r in 0..h.horizon {
            for d in 0..width {
                let phase = (b * 7 + d * 3) as f32 * 0.37;
                let freq = 0.08 + 0.04 * (b % 3) as f32;
                y.push(0.8 * (phase + freq * r as f32).sin());
            }
        }
    }
    let y0 = Tensor::<1>::from_floats(y.as_slice(), device).reshape([B, h.horizon, width]);
    (obs, y0)
}

fn values(t: Tensor<3>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().expect("f32")
}

/// Mean |row r+1 − row r| over a `[B, T, width]` trajectory.
fn roughness(v: &[f32], horizon: usize, width: usize) -> f32 {
    let mut sum = 0.0;
    let mut n = 0;
    for b in 0..v.len() / (horizon * width) {
        for r in 0..horizon - 1 {
            for d in 0..width {
                let at = |r: usize| v[(b * horizon + r) * width + d];
                sum += (at(r + 1) - at(r)).abs();
                n += 1;
            }
        }
    }
    sum / n as f32
}

fn fit(method: Method) {
    let device = Device::flex().autodiff();
    let profile = Profile::builtin("quick").expect("quick profile");
    let run = RunConfig::new(method, &profile, &data_spec()).expect("builds");
    let scheduler = profile.noise_scheduler().expect("schedule");
    let mut net: Denoiser = run.model.denoiser().init(&device).expect("init");
    let width = net.width();
    let horizon = net.horizon();
    let (obs, y0) = batch(&run, width, &device);
    let mut optim = AdamWConfig::new().with_weight_decay(1e-6).init();
    let mut noise = SplitMix64::new(5);
    let mut draws = SplitMix64::new(6);
    let train_steps = scheduler.config().train_steps;
    for step in 0..STEPS {
        let t: Vec<usize> = (0..B)
            .map(|_| (draws.next_u64() % train_steps as u64) as usize)
            .collect();
        let loss = net
            .loss(obs.clone(), y0.clone(), &t, &scheduler, &mut noise)
            .expect("loss");
        if step % 300 == 0 {
            eprintln!(
                "{} step {step}: loss {:.5}",
                method.name(),
                loss.clone().into_scalar::<f32>()
            );
        }
        let grads = GradientsParams::from_grads(loss.backward(), &net);
        let lr = if step < 50 {
            1e-3 * (step + 1) as f64 / 50.0
        } else {
            1e-3
        };
        net = optim.step(lr, net, grads);
    }
    // the loss at every checked step, over 8 fresh noise draws of the whole batch
    let mut eval_noise = SplitMix64::new(99);
    for t in CHECKED_T {
        let mean = (0..8)
            .map(|_| {
                net.loss(
                    obs.clone(),
                    y0.clone(),
                    &[t; B],
                    &scheduler,
                    &mut eval_noise,
                )
                .expect("loss")
                .into_scalar::<f32>()
            })
            .sum::<f32>()
            / 8.0;
        eprintln!("{} t = {t}: loss {mean:.5}", method.name());
        assert!(mean < 0.01, "{}: loss {mean} at t = {t}", method.name());
    }
    // samples from fresh noise
    let data = values(y0.clone());
    let lo = data.iter().copied().fold(f32::INFINITY, f32::min);
    let hi = data.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let data_rough = roughness(&data, horizon, width);
    let cond = net.condition(obs.clone()).expect("condition");
    for seed in [1, 2, 3] {
        device.seed(seed);
        let start =
            Tensor::<3>::random([B, horizon, width], Distribution::Normal(0.0, 1.0), &device);
        let sample = values(
            net.sample_from_noise(cond.clone(), start, &scheduler)
                .expect("sample"),
        );
        let rms = (sample
            .iter()
            .zip(&data)
            .map(|(s, d)| (s - d).powi(2))
            .sum::<f32>()
            / data.len() as f32)
            .sqrt();
        let rough = roughness(&sample, horizon, width);
        eprintln!(
            "{} noise seed {seed}: sample RMS error {rms:.4} ({:.2} % of the range), \
             step-to-step change {rough:.4} (data {data_rough:.4})",
            method.name(),
            100.0 * rms / (hi - lo)
        );
        assert!(
            rms < 0.02 * (hi - lo),
            "{}: sample RMS error {rms}",
            method.name()
        );
        assert!(
            rough < data_rough * 1.25,
            "{}: sample step-to-step change {rough} vs the data's {data_rough}",
            method.name()
        );
    }
}

#[test]
fn every_methods_reduced_denoiser_fits_one_fixed_batch() {
    assert_eq!(
        Profile::builtin("quick")
            .expect("quick")
            .diffusion
            .prediction,
        cgp_policy::diffusion::Prediction::Sample,
        "the quick and cpu recipes predict the clean sample"
    );
    for method in METHODS {
        fit(method);
    }
}
