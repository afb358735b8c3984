//! No profile value reaches a panic: every size field of a small profile is set to each of
//! a table of awkward values (0, 1, odd, even, too large, empty lists, NaN), and each
//! result is either refused by [`Profile::validate`] or [`RunConfig::new`] with an error
//! that names the field, or builds every method's networks for both robots' data shapes
//! and plans one row. Before, `unet.kernel_size = 4` panicked inside burn-tensor and
//! `vision.num_keypoints = 0` in burn's initialiser.

use std::panic::{AssertUnwindSafe, catch_unwind};

use cgp_env::observation::{CameraConfig, Observation, ObservationHistory, Tactile};
use cgp_policy::backend::default_device;
use cgp_policy::methods::Method;
use cgp_policy::methods::build::{DataSpec, RunConfig, TactileSpec};
use cgp_policy::policy::{Decode, PlanOptions, PlanSeed, Policy};
use cgp_policy::profile::Profile;
use cgp_policy::trained::TrainedPolicy;

const IMAGE: [usize; 2] = [24, 32];
const DIGIT_SIZE: usize = 24;

/// The cpu profile shrunk so that a build and a plan take milliseconds.
fn base() -> Profile {
    let mut p = Profile::builtin("cpu").expect("cpu profile");
    p.unet.down_dims = vec![16, 32];
    p.unet.step_embed_dim = 16;
    p.vision.widths = vec![16, 16];
    p.vision.blocks_per_stage = vec![1, 1];
    p.vision.num_keypoints = 4;
    p.vision.image_size = IMAGE;
    p.vision.downsample = 1;
    p.vision.crop_size = [22, 29];
    p.tactile_array_vae.widths = vec![16, 16];
    p.digit_vae.widths = vec![16, 16];
    p.tactile_encoder.widths = vec![16, 16];
    p.tactile_encoder.feature_dim = 8;
    p.mapping.encoder_widths = vec![16, 16];
    p.mapping.mlp_widths = vec![32];
    p.validate("base").expect("the base profile is valid");
    p
}

fn spec(digit: bool, tactile: bool) -> DataSpec {
    let n_hand = if digit { 16 } else { 20 };
    DataSpec {
        state_dim: 7 + n_hand,
        action_dim: 9 + n_hand,
        n_hand,
        tactile: tactile.then_some(if digit {
            TactileSpec::Digit {
                sensors: 4,
                size: DIGIT_SIZE,
            }
        } else {
            TactileSpec::Array { taxels: 748 }
        }),
        cameras: vec![
            cgp_data::AGENTVIEW_IMAGE.into(),
            cgp_data::WRISTVIEW_IMAGE.into(),
        ],
        image_size: IMAGE,
        object_state: None,
    }
}

fn history(digit: bool, n_obs: usize) -> ObservationHistory {
    let n_hand = if digit { 16 } else { 20 };
    let mut h = ObservationHistory::new(n_obs.max(1));
    for step in 0..n_obs.max(1) {
        let mut state = vec![0.4, -0.1, 0.3, 1.0, 0.0, 0.0, 0.0];
        state.extend((0..n_hand).map(|j| 0.01 * j as f64));
        h.push(Observation {
            time_secs: 0.1 * step as f64,
            images: (0..2 * IMAGE[0] * IMAGE[1] * 3)
                .map(|i| (i % 251) as u8)
                .collect(),
            camera: CameraConfig {
                height: IMAGE[0],
                width: IMAGE[1],
            },
            tactile: if digit {
                Tactile::Images(
                    (0..4 * DIGIT_SIZE * DIGIT_SIZE * 3)
                        .map(|i| (i % 253) as u8)
                        .collect(),
                )
            } else {
                Tactile::Array((0..748 * 3).map(|i| (i % 7) as f32 * 0.1).collect())
            },
            object_state: Vec::new(),
            state,
        });
    }
    h
}

type Edit = Box<dyn Fn(&mut Profile)>;

/// `(field, edit)` for every awkward value of every size field.
fn edits() -> Vec<(&'static str, Edit)> {
    let mut out: Vec<(&'static str, Edit)> = Vec::new();
    fn values<T: Clone + 'static>(
        out: &mut Vec<(&'static str, Edit)>,
        field: &'static str,
        place: fn(&mut Profile) -> &mut T,
        values: Vec<T>,
    ) {
        for v in values {
            out.push((
                field,
                Box::new(move |p: &mut Profile| *place(p) = v.clone()),
            ));
        }
    }
    values(
        &mut out,
        "horizon.horizon",
        |p| &mut p.horizon.horizon,
        vec![0, 1, 2, 3, 4, 12, 17],
    );
    values(
        &mut out,
        "horizon.n_obs_steps",
        |p| &mut p.horizon.n_obs_steps,
        vec![0, 1, 3, 16, 17],
    );
    values(
        &mut out,
        "horizon.n_action_steps",
        |p| &mut p.horizon.n_action_steps,
        vec![0, 1, 15, 16],
    );
    values(
        &mut out,
        "diffusion.train_timesteps",
        |p| &mut p.diffusion.train_timesteps,
        vec![0, 1, 7],
    );
    values(
        &mut out,
        "diffusion.inference_steps",
        |p| &mut p.diffusion.inference_steps,
        vec![0, 1, 3, 101],
    );
    values(
        &mut out,
        "diffusion.latent_loss_weight",
        |p| &mut p.diffusion.latent_loss_weight,
        vec![0.0, -1.0, f64::NAN, f64::INFINITY, 0.1],
    );
    values(
        &mut out,
        "unet.down_dims",
        |p| &mut p.unet.down_dims,
        vec![vec![], vec![0], vec![8], vec![8, 0], vec![8, 8, 8, 8, 8]],
    );
    values(
        &mut out,
        "unet.kernel_size",
        |p| &mut p.unet.kernel_size,
        vec![0, 1, 2, 3, 4, 7, 33],
    );
    values(
        &mut out,
        "unet.n_groups",
        |p| &mut p.unet.n_groups,
        vec![0, 1, 3, 16, 64],
    );
    values(
        &mut out,
        "unet.step_embed_dim",
        |p| &mut p.unet.step_embed_dim,
        vec![0, 1, 2, 3, 7],
    );
    values(
        &mut out,
        "vision.widths",
        |p| &mut p.vision.widths,
        vec![
            vec![],
            vec![0, 16],
            vec![16],
            vec![16, 16, 16],
            vec![15, 16],
        ],
    );
    values(
        &mut out,
        "vision.blocks_per_stage",
        |p| &mut p.vision.blocks_per_stage,
        vec![vec![], vec![0, 1], vec![1], vec![2, 3]],
    );
    values(
        &mut out,
        "vision.num_keypoints",
        |p| &mut p.vision.num_keypoints,
        vec![0, 1, 3],
    );
    values(
        &mut out,
        "vision.image_size",
        |p| &mut p.vision.image_size,
        vec![[0, 0], [1, 1], [23, 32], [240, 320]],
    );
    values(
        &mut out,
        "vision.downsample",
        |p| &mut p.vision.downsample,
        vec![0, 2, 3, 30],
    );
    values(
        &mut out,
        "vision.crop_size",
        |p| &mut p.vision.crop_size,
        vec![[0, 29], [1, 1], [2, 3], [24, 32], [25, 32]],
    );
    values(
        &mut out,
        "vision.real_image_size",
        |p| &mut p.vision.real_image_size,
        vec![[0, 0], [1, 1]],
    );
    values(
        &mut out,
        "vision.real_crop_size",
        |p| &mut p.vision.real_crop_size,
        vec![[0, 0], [1, 1], [241, 1]],
    );
    values(
        &mut out,
        "tactile_array_vae.widths",
        |p| &mut p.tactile_array_vae.widths,
        vec![vec![], vec![0], vec![8], vec![12], vec![16; 7]],
    );
    values(
        &mut out,
        "tactile_array_vae.latent_dim",
        |p| &mut p.tactile_array_vae.latent_dim,
        vec![0, 1, 3],
    );
    values(
        &mut out,
        "tactile_array_vae.kl_weight",
        |p| &mut p.tactile_array_vae.kl_weight,
        vec![-1.0, f64::NAN, f64::INFINITY, 0.0],
    );
    values(
        &mut out,
        "digit_vae.widths",
        |p| &mut p.digit_vae.widths,
        vec![vec![], vec![0], vec![8], vec![12], vec![16; 6]],
    );
    values(
        &mut out,
        "digit_vae.latent_dim",
        |p| &mut p.digit_vae.latent_dim,
        vec![0, 1, 3],
    );
    values(
        &mut out,
        "digit_vae.kl_weight",
        |p| &mut p.digit_vae.kl_weight,
        vec![-1.0, f64::NAN, 0.0],
    );
    values(
        &mut out,
        "digit_vae.downsample",
        |p| &mut p.digit_vae.downsample,
        vec![0, 1, 2, 5, DIGIT_SIZE, 2 * DIGIT_SIZE],
    );
    values(
        &mut out,
        "tactile_encoder.downsample",
        |p| &mut p.tactile_encoder.downsample,
        vec![0, 1, 2, 5, DIGIT_SIZE, 2 * DIGIT_SIZE],
    );
    values(
        &mut out,
        "tactile_array_vae.downsample",
        |p| &mut p.tactile_array_vae.downsample,
        vec![0, 2],
    );
    values(
        &mut out,
        "tactile_encoder.widths",
        |p| &mut p.tactile_encoder.widths,
        vec![vec![], vec![0], vec![8], vec![12], vec![16; 7]],
    );
    values(
        &mut out,
        "tactile_encoder.feature_dim",
        |p| &mut p.tactile_encoder.feature_dim,
        vec![0, 1, 3, 7],
    );
    values(
        &mut out,
        "tactile_encoder.attention_heads",
        |p| &mut p.tactile_encoder.attention_heads,
        vec![0, 1, 3, 8, 9],
    );
    values(
        &mut out,
        "mapping.encoder_widths",
        |p| &mut p.mapping.encoder_widths,
        vec![vec![], vec![0], vec![8], vec![12]],
    );
    values(
        &mut out,
        "mapping.feature_dim",
        |p| &mut p.mapping.feature_dim,
        vec![0, 1, 3],
    );
    values(
        &mut out,
        "mapping.mlp_widths",
        |p| &mut p.mapping.mlp_widths,
        vec![vec![], vec![0], vec![1, 1]],
    );
    values(
        &mut out,
        "train.batch_size",
        |p| &mut p.train.batch_size,
        vec![0, 1],
    );
    values(
        &mut out,
        "train.shards",
        |p| &mut p.train.shards,
        vec![0, 1, 65],
    );
    values(
        &mut out,
        "train.optimizer.lr",
        |p| &mut p.train.optimizer.lr,
        vec![0.0, -1.0, f64::NAN, f64::INFINITY],
    );
    values(
        &mut out,
        "train.optimizer.beta1",
        |p| &mut p.train.optimizer.beta1,
        vec![-0.1, 1.0, f32::NAN],
    );
    values(
        &mut out,
        "train.optimizer.beta2",
        |p| &mut p.train.optimizer.beta2,
        vec![-0.1, 1.0, f32::NAN],
    );
    values(
        &mut out,
        "train.optimizer.eps",
        |p| &mut p.train.optimizer.eps,
        vec![0.0, -1.0, f32::NAN],
    );
    values(
        &mut out,
        "train.optimizer.weight_decay",
        |p| &mut p.train.optimizer.weight_decay,
        vec![-1.0, f32::NAN],
    );
    values(
        &mut out,
        "train.ema.power",
        |p| &mut p.train.ema.power,
        vec![-1.0, f64::NAN, 0.0],
    );
    values(
        &mut out,
        "train.ema.inv_gamma",
        |p| &mut p.train.ema.inv_gamma,
        vec![0.0, -1.0, f64::NAN],
    );
    values(
        &mut out,
        "train.ema.min_value",
        |p| &mut p.train.ema.min_value,
        vec![-0.1, 1.5, f64::NAN],
    );
    values(
        &mut out,
        "train.ema.max_value",
        |p| &mut p.train.ema.max_value,
        vec![-0.1, 1.5, f64::NAN],
    );
    values(
        &mut out,
        "train.checkpoint_every",
        |p| &mut p.train.checkpoint_every,
        vec![0],
    );
    values(
        &mut out,
        "train.checkpoint_keep",
        |p| &mut p.train.checkpoint_keep,
        vec![0],
    );
    values(
        &mut out,
        "train.val_ratio",
        |p| &mut p.train.val_ratio,
        vec![-0.1, 1.0, f64::NAN],
    );
    out
}

/// The fields a rule may name instead of the edited one: the other side of a size
/// relation (T_o − 1 + T_a ≤ T, inference ≤ training steps, one block count per width,
/// crop × downsample ≤ image, heads divide features, shards ≤ batch).
const RELATED: &[(&str, &[&str])] = &[
    (
        "horizon.horizon",
        &[
            "horizon.n_obs_steps",
            "horizon.n_action_steps",
            "unet.down_dims",
        ],
    ),
    ("horizon.n_obs_steps", &["horizon.n_action_steps"]),
    ("diffusion.train_timesteps", &["diffusion.inference_steps"]),
    ("vision.widths", &["vision.blocks_per_stage"]),
    ("vision.image_size", &["vision.crop_size"]),
    (
        "vision.downsample",
        &["vision.crop_size", "vision.real_crop_size"],
    ),
    ("vision.real_image_size", &["vision.real_crop_size"]),
    (
        "tactile_encoder.feature_dim",
        &["tactile_encoder.attention_heads"],
    ),
    ("train.batch_size", &["train.shards"]),
];

/// Whether `msg` names `field` or a field related to it.
fn names(msg: &str, field: &str) -> bool {
    msg.contains(field)
        || RELATED
            .iter()
            .filter(|(f, _)| *f == field)
            .flat_map(|(_, related)| related.iter())
            .any(|r| msg.contains(&format!("field {r}:")))
}

/// The outcome of one edited profile, or the first panic / unnamed error.
fn try_profile(profile: &Profile, field: &str) -> Result<&'static str, String> {
    if let Err(e) = profile.validate("edited") {
        let msg = e.to_string();
        return if names(&msg, field) {
            Ok("refused by validate")
        } else {
            Err(format!("validate's error does not name {field}: {msg}"))
        };
    }
    let device = default_device();
    for digit in [false, true] {
        for method in [Method::Cgp, Method::DpVt, Method::DpVm] {
            let data = spec(digit, method.uses_tactile());
            let run = match RunConfig::new(method, profile, &data) {
                Ok(run) => run,
                Err(e) => {
                    let msg = e.to_string();
                    let section = field.split('.').next().unwrap_or(field);
                    // a value that only a method or a data shape cannot take is named at build
                    if msg.contains(field) || msg.contains(section) {
                        continue;
                    }
                    return Err(format!(
                        "{method:?} build error does not name {field}: {msg}"
                    ));
                }
            };
            let built = catch_unwind(AssertUnwindSafe(|| {
                let mut policy = TrainedPolicy::untrained(run, &device)
                    .map_err(|e| format!("{method:?} digit={digit}: {e}"))?;
                let h = history(digit, profile.horizon.n_obs_steps);
                let plan = policy
                    .act_batch(
                        &[&h],
                        &[PlanSeed {
                            episode_seed: 1,
                            replan: 0,
                        }],
                        PlanOptions {
                            decode: Decode::Executed,
                        },
                    )
                    .pop()
                    .ok_or("no row")?;
                plan.map(|_| ())
                    .map_err(|e| format!("{method:?} digit={digit}: {e}"))
            }));
            match built {
                Ok(Ok(())) => {}
                Ok(Err(e)) => {
                    return Err(format!("passed validation but did not build or plan: {e}"));
                }
                Err(panic) => {
                    let what = panic
                        .downcast_ref::<String>()
                        .cloned()
                        .or_else(|| panic.downcast_ref::<&str>().map(|s| (*s).to_owned()))
                        .unwrap_or_default();
                    return Err(format!("{method:?} digit={digit} panicked: {what}"));
                }
            }
        }
    }
    Ok("built and planned")
}

#[test]
fn every_awkward_profile_value_is_refused_by_name_or_works() {
    let base = base();
    let mut failures = Vec::new();
    let (mut refused, mut worked) = (0, 0);
    for (field, edit) in edits() {
        let mut p = base.clone();
        edit(&mut p);
        match try_profile(&p, field) {
            Ok("built and planned") => worked += 1,
            Ok(_) => refused += 1,
            Err(e) => failures.push(format!("{field} = {}: {e}", show(&p, field))),
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} edits failed:\n{}",
        failures.len(),
        refused + worked + failures.len(),
        failures.join("\n")
    );
    // the table exercises both outcomes
    assert!(
        refused > 50 && worked > 20,
        "refused {refused}, worked {worked}"
    );
}

/// The edited value, as TOML shows it.
fn show(p: &Profile, field: &str) -> String {
    let text = p.to_toml_string().unwrap_or_default();
    let key = field.rsplit('.').next().unwrap_or(field);
    text.lines()
        .find(|l| l.starts_with(&format!("{key} =")))
        .unwrap_or("?")
        .to_owned()
}
