//! Shape tests of the shared denoiser in each method's configuration.

use burn::tensor::{Device, Distribution, Tensor};

use super::denoiser::{DenoiserConfig, ObsBatch, TactileBatch};
use super::{METHODS, Method};
use crate::diffusion::{NoiseScheduler, NoiseSchedulerConfig};
use crate::digit_attention::{SensorAttentionConfig, SmallSensorCnnConfig};
use crate::obs_encoder::ObsEncoderConfig;
use crate::tactile_encoder::TactileEncoderConfig;
use crate::unet::ConditionalUnet1dConfig;
use crate::vision::{CameraEncoderConfig, ResNet18Config};

const B: usize = 2;
const T_O: usize = 2;
const H: usize = 24;
const W: usize = 32;

fn tiny_camera() -> CameraEncoderConfig {
    CameraEncoderConfig::new()
        .with_trunk(ResNet18Config::new().with_widths(vec![16, 16, 32, 32]))
        .with_keypoints(4)
        .with_feature_dim(8)
}

fn config(method: Method, state_dim: usize, digit: bool) -> DenoiserConfig {
    let n_hand = state_dim - 7;
    let width = method.trajectory_width(n_hand, if digit { 80 } else { 32 });
    let mut c = DenoiserConfig::new(
        ObsEncoderConfig::new(state_dim).with_camera(tiny_camera()),
        ConditionalUnet1dConfig::new(width, 0)
            .with_step_embed_dim(16)
            .with_down_dims(vec![16, 32]),
    );
    if method.uses_tactile() {
        if digit {
            c = c
                .with_digit_cnn(Some(SmallSensorCnnConfig::new(16).with_widths(vec![8, 16])))
                .with_digit_attention(Some(SensorAttentionConfig::new(16, 24)));
        } else {
            c = c.with_array_tactile(Some(
                TactileEncoderConfig::new(12)
                    .with_resnet_stem_channels(8)
                    .with_resnet_channels(vec![8, 16])
                    .with_groups(4),
            ));
        }
    }
    c.consistent()
}

fn obs(device: &Device, state_dim: usize, tactile: Option<TactileBatch>) -> ObsBatch {
    let image = || Tensor::<5>::random([B, T_O, 3, H, W], Distribution::Uniform(-1.0, 1.0), device);
    ObsBatch {
        images: vec![image(), image()],
        tactile,
        object_state: None,
        state: Tensor::<3>::random(
            [B, T_O, state_dim],
            Distribution::Uniform(-1.0, 1.0),
            device,
        ),
    }
}

#[test]
fn every_method_samples_and_scores_trajectories_of_its_width() {
    let device = Device::flex();
    let scheduler = NoiseScheduler::new(NoiseSchedulerConfig::new()).expect("schedule");
    for method in METHODS {
        for digit in [false, true] {
            let state_dim = if digit { 23 } else { 27 };
            let cfg = config(method, state_dim, digit);
            let net = cfg.init(&device).expect("init");
            let tactile = method.uses_tactile().then(|| {
                if digit {
                    TactileBatch::Digit(Tensor::zeros([B, T_O, 4, 3, 72, 72], &device))
                } else {
                    TactileBatch::Array(Tensor::zeros([B, T_O, 748, 3], &device))
                }
            });
            let y = net
                .sample(obs(&device, state_dim, tactile.clone()), &scheduler)
                .expect("sample");
            assert_eq!(y.dims(), [B, 16, net.width()], "{method:?} digit={digit}");
            let loss = net
                .loss(
                    obs(&device, state_dim, tactile),
                    y,
                    &[3, 90],
                    &scheduler,
                    &mut crate::rng::SplitMix64::new(3),
                )
                .expect("loss");
            let v: f32 = loss.into_scalar();
            assert!(v.is_finite() && v > 0.0, "{method:?}: loss {v}");
        }
    }
}

#[test]
fn tactile_mismatches_are_named() {
    let device = Device::flex();
    let scheduler = NoiseScheduler::new(NoiseSchedulerConfig::new()).expect("schedule");
    let vm = config(Method::DpVm, 27, false).init(&device).expect("init");
    let err = vm
        .sample(
            obs(
                &device,
                27,
                Some(TactileBatch::Array(Tensor::zeros(
                    [B, T_O, 748, 3],
                    &device,
                ))),
            ),
            &scheduler,
        )
        .expect_err("visuomotor");
    assert!(err.to_string().contains("visuomotor"), "{err}");
    let vt = config(Method::DpVt, 27, false).init(&device).expect("init");
    let err = vt
        .sample(obs(&device, 27, None), &scheduler)
        .expect_err("needs tactile");
    assert!(err.to_string().contains("needs tactile"), "{err}");
    assert_eq!(Method::from_name("dp-vt"), Ok(Method::DpVt));
    assert!(
        Method::from_name("dp")
            .expect_err("unknown")
            .to_string()
            .contains("cgp, dp-vt, dp-vm")
    );
}

mod cgp {
    use super::*;
    use crate::mapping::MappingConfig;
    use crate::methods::cgp::CgpConfig;
    use crate::vae::array::ArrayVaeConfig;
    use crate::vae::image::ImageVaeConfig;

    fn small_array_vae() -> ArrayVaeConfig {
        ArrayVaeConfig::new()
            .with_stem_channels(8)
            .with_encoder_channels(vec![8, 16])
            .with_decoder_channels(vec![16, 8])
            .with_groups(4)
    }

    #[test]
    fn cgp_generates_states_and_latents_and_maps_them_to_targets() {
        let device = Device::flex();
        let scheduler = NoiseScheduler::new(NoiseSchedulerConfig::new()).expect("schedule");
        let mapping = MappingConfig::new(20)
            .with_array_encoder(Some(
                TactileEncoderConfig::new(12)
                    .with_resnet_stem_channels(8)
                    .with_resnet_channels(vec![8, 16])
                    .with_groups(4),
            ))
            .with_hidden(vec![16]);
        let cfg = CgpConfig::new(20, config(Method::Cgp, 27, false), mapping)
            .with_array_vae(Some(small_array_vae()));
        cfg.validate().expect("consistent");
        let net = cfg.init(&device).expect("init");
        let tactile = TactileBatch::Array(Tensor::zeros([B, T_O, 748, 3], &device));
        let y = net
            .denoiser
            .sample(obs(&device, 27, Some(tactile)), &scheduler)
            .expect("sample");
        assert_eq!(y.dims(), [B, 16, 27 + 32]);
        let (states, latents) = net.split(y);
        assert_eq!((states.dims(), latents.dims()), ([B, 16, 27], [B, 16, 32]));
        let (all, decoded) = net.map_horizon(states.clone(), latents.clone(), 0..16, 0..16);
        assert_eq!(all.dims(), [B, 16, 26], "Δ = [Δp, ω, Δθ]");
        let decoded_all = decoded.expect("array");
        assert_eq!(decoded_all.dims(), [B, 16, 748, 3]);
        // the executed rows alone, decoding only them: the same targets and tactile as
        // those rows of the whole horizon
        let (executed, decoded) = net.map_horizon(states, latents, 1..9, 1..9);
        assert_eq!(executed.dims(), [B, 8, 26]);
        let decoded = decoded.expect("array");
        assert_eq!(decoded.dims(), [B, 8, 748, 3]);
        let want = all.slice([0..B, 1..9, 0..26]).into_data();
        executed
            .into_data()
            .assert_approx_eq::<f32>(&want, burn::tensor::Tolerance::absolute(1e-5));
        decoded.into_data().assert_approx_eq::<f32>(
            &decoded_all.slice([0..B, 1..9, 0..748, 0..3]).into_data(),
            burn::tensor::Tolerance::absolute(1e-5),
        );
    }

    #[test]
    fn digit360_cgp_maps_latents_directly_and_bad_sizes_are_named() {
        let device = Device::flex();
        let mapping = MappingConfig::new(16).with_hidden(vec![16]);
        let image = ImageVaeConfig::new()
            .with_stem_channels(8)
            .with_encoder_channels(vec![8, 16])
            .with_decoder_channels(vec![16, 8])
            .with_groups(4);
        let cfg = CgpConfig::new(16, config(Method::Cgp, 23, true), mapping.clone())
            .with_image_vae(Some(image.clone()));
        let net = cfg.init(&device).expect("init");
        let (targets, decoded) = net.map_horizon(
            Tensor::zeros([1, 16, 23], &device),
            Tensor::zeros([1, 16, 80], &device),
            1..9,
            0..16,
        );
        assert_eq!(targets.dims(), [1, 8, 22]);
        assert!(decoded.is_none());
        let bad =
            CgpConfig::new(16, config(Method::DpVt, 23, true), mapping).with_image_vae(Some(image));
        let err = bad.validate().expect_err("width");
        assert!(err.to_string().contains("input_dim is 25"), "{err}");
    }
}

#[test]
fn reports_name_what_a_method_saw_and_the_keys_follow() {
    use crate::profile::ObservationProfile;
    let cameras = ObservationProfile::default();
    let state = ObservationProfile {
        cameras: Vec::new(),
        object_state: true,
    };
    let both = ObservationProfile {
        object_state: true,
        ..ObservationProfile::default()
    };
    let neither = ObservationProfile {
        cameras: Vec::new(),
        object_state: false,
    };
    let names = |o: &ObservationProfile| -> Vec<String> {
        [Method::Cgp, Method::DpVt, Method::DpVm]
            .iter()
            .map(|m| m.label(o))
            .collect()
    };
    assert_eq!(names(&cameras), ["CGP", "DP-VT", "DP-VM"]);
    assert_eq!(names(&state), ["CGP-S", "DP-ST", "DP-S"]);
    assert_eq!(names(&both), ["CGP+S", "DP-VT+S", "DP-VM+S"]);
    assert_eq!(names(&neither), ["CGP-P", "DP-PT", "DP-P"]);
    let keys = Method::DpVm.required_keys(&state);
    assert!(keys.contains(&cgp_data::OBJECT_STATE.to_owned()));
    assert!(!keys.iter().any(|k| k.ends_with("_image")), "{keys:?}");
    assert!(!keys.contains(&cgp_data::TACTILE.to_owned()));
    let keys = Method::Cgp.required_keys(&cameras);
    assert!(keys.contains(&cgp_data::TACTILE.to_owned()));
    assert!(!keys.contains(&cgp_data::OBJECT_STATE.to_owned()));
    assert_eq!(keys.iter().filter(|k| k.ends_with("_image")).count(), 2);
}

/// CGP's latent loss weight: unit weights give the plain loss, the loss is linear in the
/// weights channel by channel, a wrong number of weights is named (not a panic), and
/// `latent_loss_weights` has a mean of 1 and the asked ratio.
#[test]
fn weighted_loss_weights_each_channel() {
    use crate::train::run::latent_loss_weights;
    let device = Device::flex();
    let scheduler = NoiseScheduler::new(NoiseSchedulerConfig::new()).expect("schedule");
    let net = config(Method::Cgp, 27, false).init(&device).expect("init");
    let width = net.width();
    let y = Tensor::<3>::random([B, 16, width], Distribution::Uniform(-1.0, 1.0), &device);
    let fixed = obs(
        &device,
        27,
        Some(TactileBatch::Array(Tensor::zeros(
            [B, T_O, 748, 3],
            &device,
        ))),
    );
    let o = || fixed.clone();
    let loss = |w: Option<&[f32]>| -> f32 {
        net.weighted_loss(
            o(),
            y.clone(),
            &[3, 90],
            &scheduler,
            &mut crate::rng::SplitMix64::new(3),
            w,
        )
        .expect("loss")
        .into_scalar()
    };
    let plain = loss(None);
    let ones = vec![1.0; width];
    assert!(
        (loss(Some(&ones)) - plain).abs() <= 1e-6 * plain,
        "unit weights"
    );
    // scaled weights scale the loss; one channel's weight gives that channel's error, and
    // the channels' errors add up to the whole (the loss is linear in the weights)
    let threes = vec![3.0; width];
    assert!(
        (loss(Some(&threes)) - 3.0 * plain).abs() <= 1e-5 * plain,
        "scaled weights"
    );
    let one_hot = |c: usize| -> Vec<f32> {
        (0..width)
            .map(|i| if i == c { width as f32 } else { 0.0 })
            .collect()
    };
    let per_channel: Vec<f32> = (0..width).map(|c| loss(Some(&one_hot(c)))).collect();
    let sum: f32 = per_channel.iter().sum::<f32>() / width as f32;
    assert!((sum - plain).abs() <= 1e-4 * plain, "{sum} against {plain}");
    assert!(
        (per_channel[0] - per_channel[1]).abs() > 1e-3 * plain,
        "two channels' errors coincide: {:?}",
        &per_channel[..2]
    );
    let err = net
        .weighted_loss(
            o(),
            y.clone(),
            &[3, 90],
            &scheduler,
            &mut crate::rng::SplitMix64::new(3),
            Some(&[1.0; 3]),
        )
        .expect_err("three weights");
    assert!(
        err.to_string()
            .contains(&format!("3 loss weights for a trajectory {width}")),
        "{err}"
    );

    assert_eq!(latent_loss_weights(27, 32, 1.0), None);
    let w = latent_loss_weights(27, 32, 0.1).expect("weights");
    assert_eq!(w.len(), 59);
    let mean = w.iter().map(|&v| f64::from(v)).sum::<f64>() / 59.0;
    assert!((mean - 1.0).abs() < 1e-6, "mean {mean}");
    assert!(
        (f64::from(w[58] / w[0]) - 0.1).abs() < 1e-6,
        "ratio {}",
        w[58] / w[0]
    );
}
