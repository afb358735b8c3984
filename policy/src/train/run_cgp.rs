//! CGP's three stages (paper Sec. III.E), each with its own objective and the earlier
//! stages frozen:
//!
//! 1. `vae`: the tactile VAE, reconstruction MSE + kl_weight · KL on single frames;
//! 2. `mapping`: M_φ on the pairs (x_{t+1}, G(E(u_{t+1}))) → a_t (Δ normalised), MSE;
//! 3. `diffusion`: the denoiser on Y = [x_{t+1}, h_{t+1}] (normalised, h the frozen
//!    encoder's mean), conditioned on the same observations as the baselines.

use burn::module::Module;
use burn::tensor::{Device, Tensor};

use super::derived::{self, PairSource};
use super::loader::Batch;
use super::prepare::{self, Normalizers, STATE, TACTILE, TARGET};
use super::run::{
    Common, NOISE_STREAM, Position, frame_sampler, loader, position, resume_state, seeded_init,
    train_denoiser,
};
use super::sampler::{Column, ReplayArray, ReplayData};
use super::shard::Draw;
use super::stage::{StageContext, StagePlan, StageResume, TrainError, run_stage};
use crate::checkpoint::{Checkpoint, CheckpointWriter};
use crate::mapping::Mapping;
use crate::methods::build::{DataSpec, RunConfig, TactileSpec};
use crate::methods::cgp::{CgpConfig, TactileVae};
use crate::rng::SplitMix64;

fn f32_copy(data: &ReplayData, key: &str) -> Result<Vec<f32>, TrainError> {
    match &data.array(key)?.data {
        Column::F32(v) => Ok(v.clone()),
        Column::U8(_) => Err(TrainError::Model {
            stage: "cgp",
            reason: format!("data/{key} is not float"),
        }),
    }
}

fn only(data: &ReplayData, key: &str) -> Result<ReplayData, TrainError> {
    let mut arrays = std::collections::BTreeMap::new();
    arrays.insert(key.to_owned(), data.array(key)?.clone());
    Ok(ReplayData::from_arrays(
        data.episode_ends().to_vec(),
        arrays,
    )?)
}

/// Runs CGP's stages; returns their plans.
pub(crate) fn train_cgp(
    ctx: &mut StageContext<'_>,
    run: &RunConfig,
    spec: &DataSpec,
    config: &CgpConfig,
    raw: ReplayData,
    mut norms: Normalizers,
    ckpt: Option<&Checkpoint>,
) -> Result<Vec<StagePlan>, TrainError> {
    let t = &run.profile.train;
    let vae_plan = StagePlan {
        name: "vae",
        offset: 0,
        steps: t.vae_steps,
    };
    let map_plan = StagePlan {
        name: "mapping",
        offset: vae_plan.end(),
        steps: t.mapping_steps,
    };
    let diff_plan = StagePlan {
        name: "diffusion",
        offset: map_plan.end(),
        steps: t.diffusion_steps,
    };
    let (state_raw, target_raw) = (f32_copy(&raw, STATE)?, f32_copy(&raw, TARGET)?);
    let ends = raw.episode_ends().to_vec();
    let mut data = norms.normalized(raw)?;

    let vae = train_vae(ctx, run, config, &data, &norms, vae_plan, ckpt)?;
    let plain = ctx.device.clone().inner();
    let enc = derived::encode_all(&vae.valid(), &data, &plain)?;
    let m = enc.latent_dim;
    let latent_norm = prepare::fit("latent", &enc.latents, m)?;
    let (tactile_in, shape) = match (&enc.recon, spec.tactile) {
        (Some(r), Some(TactileSpec::Array { taxels })) => (r.clone(), vec![taxels, 3]),
        _ => (enc.latents.clone(), vec![m]),
    };
    let state_norm = f32_copy(&data, STATE)?;
    let (pairs, map_norm) = derived::mapping_pairs(
        PairSource {
            ends: &ends,
            state: &state_raw,
            target: &target_raw,
            state_normalized: &state_norm,
            tactile: &tactile_in,
            tactile_shape: &shape,
            n_hand: spec.n_hand,
        },
        config.mapping.output,
    )?;
    drop(tactile_in);
    norms.latent = Some(latent_norm.clone());
    norms.mapping = Some(map_norm);
    let mapping = train_mapping(ctx, run, config, pairs, &norms, &vae, map_plan, ckpt)?;

    let mut latents = enc.latents;
    prepare::apply(&latent_norm, &mut latents)?;
    let y = derived::concat_rows(
        &derived::next_rows(&ends, &state_norm, spec.state_dim),
        spec.state_dim,
        &derived::next_rows(&ends, &latents, m),
        m,
    );
    let (ends, mut arrays) = data.into_parts();
    arrays.insert(
        "y".to_owned(),
        ReplayArray {
            row_shape: vec![spec.state_dim + m],
            data: Column::F32(y),
        },
    );
    data = ReplayData::from_arrays(ends, arrays)?;
    let frozen = |w: CheckpointWriter| w.module("vae", &vae)?.module("mapping", &mapping);
    let common = Common {
        run,
        spec,
        norms: &norms,
    };
    train_denoiser(
        ctx,
        common,
        &config.denoiser,
        data,
        "y",
        diff_plan,
        ckpt,
        &frozen,
    )?;
    Ok(vec![vae_plan, map_plan, diff_plan])
}

/// How a frame-wise stage (no EMA) starts from the checkpoint resumed from.
enum Start<M: Module> {
    /// Finished before the checkpoint: its weights.
    Done(M),
    /// To run: the model (loaded if the stage had started) and its resume state.
    Run(M, Option<StageResume<M>>),
}

fn start<M: Module>(
    ctx: &StageContext<'_>,
    ckpt: Option<&Checkpoint>,
    plan: StagePlan,
    part: &str,
    model: M,
) -> Result<Start<M>, TrainError> {
    Ok(match (ckpt, position(ckpt, plan)) {
        (Some(c), Position::Done) => Start::Done(c.load_module(part, model)?),
        (Some(c), Position::Resume) => {
            let model = c.load_module(part, model)?;
            let resume = resume_state(ctx, c, plan, None)?;
            Start::Run(model, Some(resume))
        }
        _ => Start::Run(model, None),
    })
}

fn init_vae(config: &CgpConfig, device: &Device) -> Result<TactileVae, TrainError> {
    match (&config.array_vae, &config.image_vae) {
        (Some(a), _) => Ok(TactileVae::Array(a.init(device))),
        (None, Some(i)) => Ok(TactileVae::Image(i.init(device))),
        (None, None) => Err(TrainError::Model {
            stage: "vae",
            reason: "the CGP config has no VAE".into(),
        }),
    }
}

fn vae_loss(
    m: &TactileVae,
    batch: &Batch,
    device: &Device,
    noise: &mut SplitMix64,
) -> Result<Tensor<1>, TrainError> {
    let a = batch.get(TACTILE)?;
    let b = a.shape[0];
    match (m, &a.data, a.shape.as_slice()) {
        (TactileVae::Array(v), Column::F32(_), &[_, _, n, c]) => {
            let x: Tensor<4> = a.to_tensor(device)?;
            Ok(v.loss(x.reshape([b, n, c]), noise).total)
        }
        (TactileVae::Image(v), Column::U8(bytes), &[_, _, sensors, s, _, 3]) => {
            let x = prepare::digit_frames(bytes, b, sensors, s, device)?;
            Ok(v.loss(x, noise).total)
        }
        _ => Err(TrainError::Model {
            stage: "vae",
            reason: format!("tactile batch of shape {:?} does not fit the VAE", a.shape),
        }),
    }
}

fn train_vae(
    ctx: &mut StageContext<'_>,
    run: &RunConfig,
    config: &CgpConfig,
    data: &ReplayData,
    norms: &Normalizers,
    plan: StagePlan,
    ckpt: Option<&Checkpoint>,
) -> Result<TactileVae, TrainError> {
    let model = seeded_init(ctx, plan, |d| init_vae(config, d))?;
    let (model, resume) = match start(ctx, ckpt, plan, "vae", model)? {
        Start::Done(vae) => return Ok(vae),
        Start::Run(model, resume) => (model, resume),
    };
    let mut loader = loader(ctx, run, only(data, TACTILE)?, &frame_sampler(run), plan)?;
    let device = ctx.device.clone();
    let seed = ctx.seed;
    let loss_fn = |m: &TactileVae, batch: &Batch, draw: Draw| {
        vae_loss(m, batch, &device, &mut draw.rng(seed ^ NOISE_STREAM))
    };
    let save = |w: CheckpointWriter, m: &TactileVae, _: Option<&super::ema::Ema<TactileVae>>| {
        w.module("vae", m)?.json("normalizers", norms)
    };
    let (vae, _) = run_stage(
        ctx,
        plan,
        model,
        resume,
        |_| None,
        &mut loader,
        &loss_fn,
        &save,
        None,
    )?;
    Ok(vae)
}

fn mapping_loss(m: &Mapping, batch: &Batch, device: &Device) -> Result<Tensor<1>, TrainError> {
    let state = batch.get("m_state")?;
    let b = state.shape[0];
    let x: Tensor<3> = state.to_tensor(device)?;
    let x = x.reshape([b, state.shape[2]]);
    let label = batch.get("m_label")?;
    let y: Tensor<3> = label.to_tensor(device)?;
    let y = y.reshape([b, label.shape[2]]);
    let tactile = batch.get("m_tactile")?;
    let pred = match tactile.shape.as_slice() {
        &[_, _, n, c] => {
            let u: Tensor<4> = tactile.to_tensor(device)?;
            m.forward(x, u.reshape([b, n, c]))
        }
        &[_, _, w] => {
            let h: Tensor<3> = tactile.to_tensor(device)?;
            m.forward_latent(x, h.reshape([b, w]))
        }
        other => {
            return Err(TrainError::Model {
                stage: "mapping",
                reason: format!("m_tactile batch of shape {other:?}"),
            });
        }
    };
    Ok((pred - y).powf_scalar(2.0).mean())
}

#[allow(clippy::too_many_arguments)]
fn train_mapping(
    ctx: &mut StageContext<'_>,
    run: &RunConfig,
    config: &CgpConfig,
    pairs: ReplayData,
    norms: &Normalizers,
    vae: &TactileVae,
    plan: StagePlan,
    ckpt: Option<&Checkpoint>,
) -> Result<Mapping, TrainError> {
    let model = seeded_init(ctx, plan, |d| config.mapping.init(d));
    let (model, resume) = match start(ctx, ckpt, plan, "mapping", model)? {
        Start::Done(mapping) => return Ok(mapping),
        Start::Run(model, resume) => (model, resume),
    };
    let mut loader = loader(ctx, run, pairs, &frame_sampler(run), plan)?;
    let device = ctx.device.clone();
    let loss_fn = |m: &Mapping, batch: &Batch, _: Draw| mapping_loss(m, batch, &device);
    let save = |w: CheckpointWriter, m: &Mapping, _: Option<&super::ema::Ema<Mapping>>| {
        w.module("vae", vae)?
            .module("mapping", m)?
            .json("normalizers", norms)
    };
    let (mapping, _) = run_stage(
        ctx,
        plan,
        model,
        resume,
        |_| None,
        &mut loader,
        &loss_fn,
        &save,
        None,
    )?;
    Ok(mapping)
}
