//! The array VAE learns: trained briefly (AdamW, the VAE objective with the paper's
//! box/egg KL weight 1e-5) on 8 fixed synthetic contact patterns, a small ArrayVae cuts
//! its reconstruction error at least 10×. The patterns are sparse contact patches —
//! Gaussian bumps of force along the taxel axis, zero elsewhere — like the whole-hand
//! array sees them.

use burn::optim::{AdamWConfig, GradientsParams};
use burn::tensor::{Device, Tensor, TensorData};
use cgp_policy::train::SplitMix64;
use cgp_policy::vae::{ArrayVae, ArrayVaeConfig};

const TAXELS: usize = 748;
const PATTERNS: usize = 8;

/// Pattern k: a contact patch centred on taxel 40 + 90k, width 4 + k taxels, normal
/// force 1 + k/4 with a tangential part turning with k; exactly zero outside the patch.
fn patterns(device: &Device) -> Tensor<3> {
    let mut data = vec![0f32; PATTERNS * TAXELS * 3];
    for k in 0..PATTERNS {
        let (centre, width) = (40.0 + 90.0 * k as f32, 4.0 + k as f32);
        let magnitude = 1.0 + k as f32 / 4.0;
        let dir = [0.3 * (k as f32).sin(), 0.3 * (k as f32).cos(), 1.0];
        for i in 0..TAXELS {
            let d = (i as f32 - centre) / width;
            let bump = (-0.5 * d * d).exp();
            if bump < 1e-2 {
                continue;
            }
            for (c, dc) in dir.iter().enumerate() {
                data[(k * TAXELS + i) * 3 + c] = magnitude * bump * dc;
            }
        }
    }
    Tensor::from_data(TensorData::new(data, [PATTERNS, TAXELS, 3]), device)
}

/// Reconstruction MSE through the posterior mean (no sampling noise).
fn recon_mse(vae: &ArrayVae, x: &Tensor<3>) -> f32 {
    let recon = vae.decode(vae.encode_mean(x.clone()));
    let mse = (recon - x.clone()).powf_scalar(2.0).mean();
    mse.into_data().try_to_vec::<f32>().expect("f32")[0]
}

#[test]
fn array_vae_overfits_eight_contact_patterns() {
    let device = Device::flex().autodiff();
    device.seed(0);
    let config = ArrayVaeConfig::new()
        .with_stem_channels(8)
        .with_encoder_channels(vec![8, 16, 32, 32])
        .with_decoder_channels(vec![32, 32, 16, 8]);
    config.validate().expect("valid config");
    let mut vae = config.init(&device);
    let x = patterns(&device);
    let before = recon_mse(&vae, &x);
    let mut optim = AdamWConfig::new().with_weight_decay(1e-6).init();
    // 300 steps at 1e-3: 107x on an AVX-512 machine. (120 steps at 3e-3 gave 62x on an
    // AVX2 one but bounced on a plateau at 8.9x on AVX-512, where gemm rounds otherwise.)
    let steps = 300;
    for step in 0..steps {
        let loss = vae.loss(x.clone(), &mut SplitMix64::new(step));
        if step % 20 == 0 {
            let v: Vec<f32> = loss.recon.clone().into_data().try_to_vec().expect("f32");
            eprintln!("step {step}: recon {:.5}", v[0]);
        }
        let grads = GradientsParams::from_grads(loss.total.backward(), &vae);
        vae = optim.step(1e-3, vae, grads);
    }
    let after = recon_mse(&vae, &x);
    eprintln!(
        "recon MSE before {before:.5}, after {after:.5}, ratio {:.1}",
        before / after
    );
    assert!(after.is_finite());
    assert!(
        after * 10.0 <= before,
        "recon MSE must drop at least 10x: {before} -> {after}"
    );
}
