//! Speed of the conditional 1D U-Net on the flex CPU backend: one DDPM training step at
//! batch 64 and the 8-step DDIM loop at batch 1 and 8, median ms over warm runs.
//!
//! ```text
//! cargo run --release -p cgp-policy --example bench_unet -- [--only NAME] [--iters N]
//!     [--torch results.json]
//! ```
//! With `--torch` (the JSON written by `scripts/bench_torch_unet.py`) it prints the
//! burn/torch ratio of every figure. The sizes are those of `scripts/bench_torch_unet.py`;
//! see `policy/BENCH.md`.

use std::time::Instant;

use burn::module::Module;
use burn::optim::{AdamWConfig, GradientsParams};
use burn::tensor::{Device, Distribution, Tensor};
use cgp_policy::diffusion::{NoiseScheduler, NoiseSchedulerConfig};
use cgp_policy::unet::{ConditionalUnet1d, ConditionalUnet1dConfig};

/// T = 16 (the paper's prediction horizon).
const HORIZON: usize = 16;
/// diffusion_policy's batch size.
const TRAIN_BATCH: usize = 64;

/// One benchmarked network size.
struct Size {
    name: &'static str,
    input_dim: usize,
    global_cond_dim: usize,
    step_embed_dim: usize,
    down_dims: Vec<usize>,
}

fn sizes() -> Vec<Size> {
    vec![
        // The cpu profile: Y = 27 state + 32 tactile latent dims; the condition is
        // T_o = 2 steps of (2 cameras x 64 keypoint features + 64 tactile + 27 state).
        Size {
            name: "cpu",
            input_dim: 59,
            global_cond_dim: 2 * (2 * 64 + 64 + 27),
            step_embed_dim: 128,
            down_dims: vec![128, 256, 512],
        },
        // The ~6.2M-parameter probe.
        Size {
            name: "probe6m",
            input_dim: 59,
            global_cond_dim: 2 * (2 * 64 + 64 + 27),
            step_embed_dim: 128,
            down_dims: vec![64, 128, 256],
        },
    ]
}

impl Size {
    fn config(&self) -> ConditionalUnet1dConfig {
        ConditionalUnet1dConfig::new(self.input_dim, self.global_cond_dim)
            .with_step_embed_dim(self.step_embed_dim)
            .with_down_dims(self.down_dims.clone())
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Times `f` `iters` times after `warmup` calls; median in ms.
fn time_ms(warmup: usize, iters: usize, mut f: impl FnMut()) -> f64 {
    for _ in 0..warmup {
        f();
    }
    let runs = (0..iters)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    median(runs)
}

fn sync(t: Tensor<3>) {
    let _ = t.into_data();
}

/// One DDPM step: noise, forward, MSE, backward, AdamW.
fn train_ms(size: &Size, iters: usize) -> (usize, f64) {
    let device = Device::flex().autodiff();
    device.seed(0);
    let scheduler = NoiseScheduler::new(NoiseSchedulerConfig::new()).expect("schedule");
    let mut net: Option<ConditionalUnet1d> = Some(size.config().init(&device));
    let params = net.as_ref().map_or(0, |n| n.num_params());
    let mut optim = AdamWConfig::new()
        .with_beta_1(0.95)
        .with_weight_decay(1e-6)
        .init();
    let n = TRAIN_BATCH;
    let x0 = Tensor::<3>::random(
        [n, HORIZON, size.input_dim],
        Distribution::Uniform(-1.0, 1.0),
        &device,
    );
    let cond = Tensor::<2>::random(
        [n, size.global_cond_dim],
        Distribution::Normal(0.0, 1.0),
        &device,
    );
    let t: Vec<usize> = (0..n).map(|i| (i * 37) % 100).collect();
    let tf: Vec<f32> = t.iter().map(|&v| v as f32).collect();
    let ms = time_ms(2, iters, || {
        let model = net.take().expect("model");
        let eps = Tensor::<3>::random(
            [n, HORIZON, size.input_dim],
            Distribution::Normal(0.0, 1.0),
            &device,
        );
        let xt = scheduler
            .add_noise(x0.clone(), eps.clone(), &t)
            .expect("in range");
        let pred = model.forward(
            xt,
            Tensor::<1>::from_floats(tf.as_slice(), &device),
            cond.clone(),
        );
        let diff = pred - eps;
        let loss = (diff.clone() * diff).mean();
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        let model = optim.step(1e-4, model, grads);
        net = Some(model);
    });
    (params, ms)
}

/// The 8-step DDIM loop at `batch`, on the inference (non-autodiff) device.
fn ddim_ms(size: &Size, batch: usize, iters: usize) -> f64 {
    let device = Device::flex();
    device.seed(0);
    let scheduler = NoiseScheduler::new(NoiseSchedulerConfig::new()).expect("schedule");
    let net = size.config().init(&device);
    let cond = Tensor::<2>::random(
        [batch, size.global_cond_dim],
        Distribution::Normal(0.0, 1.0),
        &device,
    );
    time_ms(2, iters, || {
        let mut x = Tensor::<3>::random(
            [batch, HORIZON, size.input_dim],
            Distribution::Normal(0.0, 1.0),
            &device,
        );
        for &t in scheduler.timesteps() {
            let tt = Tensor::<1>::from_floats(vec![t as f32; batch].as_slice(), &device);
            let eps = net.forward(x.clone(), tt, cond.clone());
            x = scheduler.ddim_step(eps, t, x).expect("in range");
        }
        sync(x);
    })
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1).cloned())
    };
    let only = arg("--only");
    let iters: usize = arg("--iters").and_then(|s| s.parse().ok()).unwrap_or(10);
    let torch: Option<serde_json::Value> = arg("--torch").and_then(|p| {
        let text = std::fs::read_to_string(&p).ok()?;
        serde_json::from_str(&text).ok()
    });
    println!(
        "burn flex, RAYON_NUM_THREADS={}, horizon {HORIZON}, median of {iters} warm runs",
        std::env::var("RAYON_NUM_THREADS").unwrap_or_else(|_| "unset".into())
    );
    println!(
        "{:<9} {:>9} {:<14} {:>10} {:>10} {:>7}",
        "size", "params", "measure", "burn ms", "torch ms", "ratio"
    );
    for size in sizes()
        .iter()
        .filter(|s| only.as_deref().is_none_or(|o| o == s.name))
    {
        let (params, train) = train_ms(size, iters);
        let rows = [
            ("train_b64", train),
            ("ddim8_b1", ddim_ms(size, 1, iters)),
            ("ddim8_b8", ddim_ms(size, 8, iters)),
        ];
        for (measure, ms) in rows {
            let theirs = torch.as_ref().and_then(|j| j[size.name][measure].as_f64());
            let (t, r) = theirs.map_or(("-".into(), "-".into()), |t| {
                (format!("{t:.2}"), format!("{:.2}", ms / t))
            });
            println!(
                "{:<9} {:>9} {:<14} {:>10.2} {:>10} {:>7}",
                size.name, params, measure, ms, t, r
            );
        }
    }
}
