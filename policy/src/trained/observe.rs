//! The policy's view of observations: a live history as the raw window training builds
//! from the same frames, and CGP's VAE encoding of observed tactile frames.

use std::borrow::Cow;

use cgp_env::observation::{CAMERAS, ObservationHistory, Tactile};

use super::{Networks, TrainedPolicy, host, tensor3};
use crate::methods::build::TactileSpec;
use crate::methods::cgp::TactileVae;
use crate::policy::PolicyError;
use crate::preprocess::{self, RawObs, RawTactile};

impl TrainedPolicy {
    /// The raw (batch-1) observation windows of a history, normalised as at training.
    ///
    /// # Errors
    /// [`PolicyError::Observation`] naming what does not fit.
    pub fn raw_obs<'a>(&self, history: &'a ObservationHistory) -> Result<RawObs<'a>, PolicyError> {
        let bad = |s: String| PolicyError::Observation(s);
        let spec = &self.run.data;
        let frames = history.len();
        if frames != self.run.profile.horizon.n_obs_steps {
            return Err(bad(format!(
                "{frames} observations, the policy needs T_o = {}",
                self.run.profile.horizon.n_obs_steps
            )));
        }
        let [h, w] = spec.image_size;
        let per_camera = h * w * 3;
        let mut state = Vec::new();
        let mut images: Vec<Vec<u8>> = vec![Vec::new(); spec.cameras.len()];
        let mut tactile_f = Vec::new();
        let mut tactile_b = Vec::new();
        let mut object_state = Vec::new();
        let quat =
            cgp_env::spaces::Layout::state(spec.n_hand).slice_of(cgp_env::spaces::names::EE_QUAT);
        for o in history.window() {
            if o.state.len() != spec.state_dim {
                return Err(bad(format!(
                    "state has {} values, expected {}",
                    o.state.len(),
                    spec.state_dim
                )));
            }
            let mut x = o.state.clone();
            self.quat_rule.apply(&mut x, quat.clone());
            self.norms
                .state
                .normalize(&mut x)
                .map_err(|e| bad(e.to_string()))?;
            state.extend(x.iter().map(|&v| v as f32));
            if let Some(dim) = spec.object_state {
                let norm = self.norms.object_state.as_ref().ok_or_else(|| {
                    bad("the policy observes object features and has no normaliser for them".into())
                })?;
                if o.object_state.len() != dim {
                    return Err(bad(format!(
                        "object_state has {} values, the policy was trained on {dim}",
                        o.object_state.len()
                    )));
                }
                let mut v = o.object_state.clone();
                norm.normalize(&mut v).map_err(|e| bad(e.to_string()))?;
                object_state.extend(v.iter().map(|&v| v as f32));
            }
            if !spec.cameras.is_empty() && [o.camera.height, o.camera.width] != [h, w] {
                return Err(bad(format!(
                    "camera images are {} × {}, the policy was trained on {h} × {w}",
                    o.camera.height, o.camera.width
                )));
            }
            for (key, dst) in spec.cameras.iter().zip(&mut images) {
                let name = cgp_data::camera_of_key(key).unwrap_or(key);
                let c = CAMERAS
                    .iter()
                    .position(|n| *n == name)
                    .ok_or_else(|| bad(format!("no camera {name} in the observation")))?;
                let src = o
                    .images
                    .get(c * per_camera..(c + 1) * per_camera)
                    .ok_or_else(|| bad(format!("camera {name}: image buffer too short")))?;
                dst.extend_from_slice(src);
            }
            match (&o.tactile, &spec.tactile) {
                (_, None) => {}
                (Tactile::Array(v), Some(TactileSpec::Array { .. })) => {
                    tactile_f.extend(self.normalized_taxels(v)?);
                }
                (Tactile::Images(b), Some(TactileSpec::Digit { .. })) => {
                    tactile_b.extend_from_slice(b);
                }
                _ => {
                    return Err(bad(
                        "tactile observation of the other modality (array vs Digit360)".into(),
                    ));
                }
            }
        }
        let tactile = match spec.tactile {
            None => None,
            Some(TactileSpec::Digit { .. }) => Some(RawTactile::Digit(Cow::Owned(tactile_b))),
            Some(TactileSpec::Array { .. }) => Some(RawTactile::Array(Cow::Owned(tactile_f))),
        };
        Ok(RawObs {
            batch: 1,
            frames,
            state,
            images: images.into_iter().map(Cow::Owned).collect(),
            image_size: spec.image_size,
            tactile,
            object_state: spec.object_state.map(|_| Cow::Owned(object_state)),
        })
    }

    pub(super) fn normalized_taxels(&self, forces: &[f32]) -> Result<Vec<f32>, PolicyError> {
        let mut v = forces.to_vec();
        if let Some(n) = &self.norms.tactile {
            preprocess::apply(n, &mut v).map_err(|e| PolicyError::Observation(e.to_string()))?;
        }
        Ok(v)
    }

    /// CGP's VAE encoding E(u) (the posterior mean) of an observed tactile frame, in the
    /// space of [`Plan::predicted_latents`]; `None` for the baselines.
    ///
    /// # Errors
    /// [`PolicyError::Observation`] for a frame of the wrong modality or size.
    pub fn encode_tactile(&self, tactile: &Tactile) -> Result<Option<Vec<f32>>, PolicyError> {
        Ok(self
            .encode_tactile_frames(std::slice::from_ref(tactile))?
            .and_then(|mut v| v.pop()))
    }

    /// [`Self::encode_tactile`] of several frames in one pass (the same frames give the
    /// same encodings whatever else is being planned).
    ///
    /// # Errors
    /// As [`Self::encode_tactile`].
    pub fn encode_tactile_frames(
        &self,
        frames: &[Tactile],
    ) -> Result<Option<Vec<Vec<f32>>>, PolicyError> {
        let Networks::Cgp(cgp) = &self.nets else {
            return Ok(None);
        };
        if frames.is_empty() {
            return Ok(Some(Vec::new()));
        }
        let bad = |s: String| PolicyError::Observation(s);
        let n = frames.len();
        let h = match (&cgp.vae, self.run.data.tactile) {
            (TactileVae::Array(vae), Some(TactileSpec::Array { taxels })) => {
                let mut values = Vec::with_capacity(n * taxels * 3);
                for f in frames {
                    match f {
                        Tactile::Array(v) if v.len() == taxels * 3 => {
                            values.extend(self.normalized_taxels(v)?);
                        }
                        Tactile::Array(v) => {
                            return Err(bad(format!(
                                "{} taxel values, expected {taxels} × 3",
                                v.len()
                            )));
                        }
                        Tactile::Images(_) => {
                            return Err(bad("Digit360 images for a taxel VAE".into()));
                        }
                    }
                }
                vae.encode_mean(tensor3(values, [n, taxels, 3], &self.device))
            }
            (TactileVae::Image(vae), Some(TactileSpec::Digit { sensors, size })) => {
                let mut bytes = Vec::with_capacity(n * sensors * size * size * 3);
                for f in frames {
                    match f {
                        Tactile::Images(b) => bytes.extend_from_slice(b),
                        Tactile::Array(_) => {
                            return Err(bad("taxel forces for a Digit360 VAE".into()));
                        }
                    }
                }
                let x = preprocess::digit_frames(&bytes, n, sensors, size, &self.device)
                    .map_err(|e| bad(e.to_string()))?;
                vae.encode_mean(x)
            }
            _ => return Err(bad("the run's tactile modality has no VAE".into())),
        };
        let flat = host(h)?;
        let m = flat.len() / n;
        Ok(Some(flat.chunks(m.max(1)).map(<[f32]>::to_vec).collect()))
    }
}
