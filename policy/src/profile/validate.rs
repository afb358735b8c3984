//! [`Profile::validate`]: every field checked before any tensor is built, so that no value
//! a user can write reaches a panic inside burn. Each rule names its dotted field.
//!
//! What the networks need of the sizes:
//! - the U-Net halves T at each level below the top (T divisible by 2^(levels − 1)), pads
//!   its convolutions by k / 2 so that an odd `kernel_size` keeps the length, splits each
//!   width into `n_groups` GroupNorm groups, and embeds the step as sin/cos pairs (an even
//!   `step_embed_dim`);
//! - the ResNet stages use width / 16 GroupNorm groups, at least one block each, and end
//!   in a spatial softmax over `num_keypoints ≥ 1` keypoints;
//! - every width, latent and feature size is at least 1, the attention's `feature_dim`
//!   splits evenly over its heads;
//! - AdamW's rate is positive and finite, its betas in [0, 1), its ε positive; the EMA's
//!   decay stays within [min_value, max_value] ⊆ [0, 1].
//!
//! The tactile networks' GroupNorm (8 groups) and the data-dependent checks (the dataset's
//! image size against the crop) are made where the model is built
//! ([`crate::methods::build::RunConfig::new`]), naming the same fields.

use super::{Profile, ProfileError, VaeProfile};

/// The first broken rule, as `(field, reason)`.
type Check = Result<(), (String, String)>;

fn fail(field: &str, reason: String) -> Check {
    Err((field.to_owned(), reason))
}

fn at_least_one(field: &str, value: usize) -> Check {
    if value == 0 {
        return fail(field, "must be at least 1".into());
    }
    Ok(())
}

fn widths(field: &str, values: &[usize]) -> Check {
    if values.is_empty() {
        return fail(field, "needs at least one width".into());
    }
    if values.contains(&0) {
        return fail(field, format!("{values:?} holds a width of 0"));
    }
    Ok(())
}

fn finite_in(field: &str, value: f64, low: f64, high: f64, high_open: bool) -> Check {
    let above = if high_open {
        value >= high
    } else {
        value > high
    };
    if !value.is_finite() || value < low || above {
        let close = if high_open { ")" } else { "]" };
        return fail(field, format!("{value} is not in [{low}, {high}{close}"));
    }
    Ok(())
}

fn positive(field: &str, value: f64) -> Check {
    if !(value.is_finite() && value > 0.0) {
        return fail(field, format!("{value} must be positive and finite"));
    }
    Ok(())
}

impl Profile {
    /// Checks every field and that the sizes fit together.
    ///
    /// # Errors
    /// [`ProfileError::Invalid`] naming the first bad field.
    pub fn validate(&self, source_name: &str) -> Result<(), ProfileError> {
        self.check_horizon()
            .and_then(|()| self.check_unet())
            .and_then(|()| self.check_observation())
            .and_then(|()| self.check_vision())
            .and_then(|()| self.check_tactile())
            .and_then(|()| self.check_train())
            .map_err(|(field, reason)| ProfileError::Invalid {
                source_name: source_name.to_owned(),
                field,
                reason,
            })
    }

    fn check_horizon(&self) -> Check {
        let h = &self.horizon;
        at_least_one("horizon.horizon", h.horizon)?;
        if h.n_obs_steps == 0 || h.n_obs_steps > h.horizon {
            return fail(
                "horizon.n_obs_steps",
                format!("{} is not in 1..={}", h.n_obs_steps, h.horizon),
            );
        }
        if let Err(reason) = h.check_action_steps(h.n_action_steps) {
            return fail("horizon.n_action_steps", reason);
        }
        let d = &self.diffusion;
        at_least_one("diffusion.train_timesteps", d.train_timesteps)?;
        if d.inference_steps == 0 || d.inference_steps > d.train_timesteps {
            return fail(
                "diffusion.inference_steps",
                format!("{} is not in 1..={}", d.inference_steps, d.train_timesteps),
            );
        }
        positive("diffusion.latent_loss_weight", d.latent_loss_weight)?;
        Ok(())
    }

    fn check_unet(&self) -> Check {
        let u = &self.unet;
        widths("unet.down_dims", &u.down_dims)?;
        let levels = u.down_dims.len();
        let horizon = self.horizon.horizon;
        if levels > usize::BITS as usize || horizon % (1 << (levels - 1)) != 0 {
            return fail(
                "unet.down_dims",
                format!(
                    "{levels} levels need T = {horizon} divisible by 2^{}",
                    levels - 1
                ),
            );
        }
        if u.kernel_size % 2 == 0 {
            return fail(
                "unet.kernel_size",
                format!(
                    "{} must be odd (a padding of kernel_size / 2 keeps the length)",
                    u.kernel_size
                ),
            );
        }
        at_least_one("unet.n_groups", u.n_groups)?;
        if let Some(d) = u.down_dims.iter().find(|d| **d % u.n_groups != 0) {
            return fail(
                "unet.n_groups",
                format!("{} does not divide width {d}", u.n_groups),
            );
        }
        if u.step_embed_dim < 2 || u.step_embed_dim % 2 != 0 {
            return fail(
                "unet.step_embed_dim",
                format!(
                    "{} must be even and at least 2 (sin/cos pairs)",
                    u.step_embed_dim
                ),
            );
        }
        Ok(())
    }

    fn check_observation(&self) -> Check {
        let cameras = &self.observation.cameras;
        for (i, name) in cameras.iter().enumerate() {
            if !cgp_env::observation::CAMERAS.contains(&name.as_str()) {
                return fail(
                    "observation.cameras",
                    format!(
                        "{name:?} is not a camera of the scenes ({})",
                        cgp_env::observation::CAMERAS.join(", ")
                    ),
                );
            }
            if cameras[..i].contains(name) {
                return fail("observation.cameras", format!("{name:?} is listed twice"));
            }
        }
        Ok(())
    }

    fn check_vision(&self) -> Check {
        let v = &self.vision;
        widths("vision.widths", &v.widths)?;
        if let Some(w) = v.widths.iter().find(|w| **w % 16 != 0) {
            return fail(
                "vision.widths",
                format!("{w} is not a multiple of 16 (GroupNorm groups = width / 16)"),
            );
        }
        if v.widths.len() != v.blocks_per_stage.len() {
            return fail(
                "vision.blocks_per_stage",
                format!(
                    "{} stages for {} widths",
                    v.blocks_per_stage.len(),
                    v.widths.len()
                ),
            );
        }
        if v.blocks_per_stage.contains(&0) {
            return fail(
                "vision.blocks_per_stage",
                format!("{:?}: every stage needs a block", v.blocks_per_stage),
            );
        }
        at_least_one("vision.num_keypoints", v.num_keypoints)?;
        at_least_one("vision.downsample", v.downsample)?;
        let d = v.downsample;
        for (image_field, crop_field, image, crop) in [
            (
                "vision.image_size",
                "vision.crop_size",
                v.image_size,
                v.crop_size,
            ),
            (
                "vision.real_image_size",
                "vision.real_crop_size",
                v.real_image_size,
                v.real_crop_size,
            ),
        ] {
            if image.contains(&0) {
                return fail(image_field, format!("{image:?} holds a side of 0"));
            }
            let fits = crop
                .iter()
                .zip(image)
                .all(|(c, i)| *c > 0 && c.checked_mul(d).is_some_and(|cd| cd <= i));
            if !fits {
                return fail(
                    crop_field,
                    format!("{crop:?} does not fit in {image:?} downsampled by {d}"),
                );
            }
        }
        Ok(())
    }

    fn check_tactile(&self) -> Check {
        for (section, vae) in [
            ("tactile_array_vae", &self.tactile_array_vae),
            ("digit_vae", &self.digit_vae),
        ] {
            check_vae(section, vae)?;
        }
        if self.tactile_array_vae.downsample != 1 {
            return fail(
                "tactile_array_vae.downsample",
                format!(
                    "{}: only the Digit360 images are pooled; the taxel array takes 1",
                    self.tactile_array_vae.downsample
                ),
            );
        }
        let t = &self.tactile_encoder;
        widths("tactile_encoder.widths", &t.widths)?;
        at_least_one("tactile_encoder.feature_dim", t.feature_dim)?;
        at_least_one("tactile_encoder.downsample", t.downsample)?;
        if t.attention_heads == 0 || t.feature_dim % t.attention_heads != 0 {
            return fail(
                "tactile_encoder.attention_heads",
                format!(
                    "{} does not divide feature_dim {}",
                    t.attention_heads, t.feature_dim
                ),
            );
        }
        let m = &self.mapping;
        widths("mapping.encoder_widths", &m.encoder_widths)?;
        at_least_one("mapping.feature_dim", m.feature_dim)?;
        if m.mlp_widths.contains(&0) {
            return fail(
                "mapping.mlp_widths",
                format!("{:?} holds a width of 0", m.mlp_widths),
            );
        }
        Ok(())
    }

    fn check_train(&self) -> Check {
        let t = &self.train;
        at_least_one("train.batch_size", t.batch_size)?;
        if t.shards == 0 || t.shards > t.batch_size {
            return fail(
                "train.shards",
                format!(
                    "{} is not in 1..={} (the batch size)",
                    t.shards, t.batch_size
                ),
            );
        }
        let o = &t.optimizer;
        positive("train.optimizer.lr", o.lr)?;
        finite_in("train.optimizer.beta1", o.beta1.into(), 0.0, 1.0, true)?;
        finite_in("train.optimizer.beta2", o.beta2.into(), 0.0, 1.0, true)?;
        positive("train.optimizer.eps", o.eps.into())?;
        finite_in(
            "train.optimizer.weight_decay",
            o.weight_decay.into(),
            0.0,
            f64::MAX,
            false,
        )?;
        let e = &t.ema;
        positive("train.ema.power", e.power)?;
        positive("train.ema.inv_gamma", e.inv_gamma)?;
        finite_in("train.ema.min_value", e.min_value, 0.0, 1.0, false)?;
        finite_in("train.ema.max_value", e.max_value, e.min_value, 1.0, false)?;
        at_least_one(
            "train.checkpoint_every",
            usize::from(t.checkpoint_every != 0),
        )?;
        at_least_one("train.checkpoint_keep", t.checkpoint_keep)?;
        finite_in("train.val_ratio", t.val_ratio, 0.0, 1.0, true)
    }
}

fn check_vae(section: &str, vae: &VaeProfile) -> Check {
    widths(&format!("{section}.widths"), &vae.widths)?;
    at_least_one(&format!("{section}.latent_dim"), vae.latent_dim)?;
    finite_in(
        &format!("{section}.kl_weight"),
        vae.kl_weight,
        0.0,
        f64::MAX,
        false,
    )?;
    at_least_one(&format!("{section}.downsample"), vae.downsample)?;
    for (task, w) in &vae.kl_weight_by_task {
        finite_in(
            &format!("{section}.kl_weight_by_task.{task}"),
            *w,
            0.0,
            f64::MAX,
            false,
        )?;
    }
    Ok(())
}
