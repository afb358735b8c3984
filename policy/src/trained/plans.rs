//! From observations to plans: the DDIM sample from host-drawn noise, then the
//! post-sampling path (unnormalisation, the executed rows, CGP's decoding and mapping).

use std::ops::Range;
use std::time::Instant;

use burn::tensor::{Device, Tensor, TensorData};
use cgp_env::observation::ObservationHistory;
use cgp_env::spaces::{Layout, names};

use super::{Networks, TrainedPolicy, host, tensor3};
use crate::methods::cgp::{Cgp, TactileVae};
use crate::methods::denoiser::Denoiser;
use crate::normalizer::MinMaxNormalizer;
use crate::policy::{Decode, Plan, PlanOptions, PlanSeed, PlanTiming, PolicyError, check_finite};
use crate::preprocess::{self, RawObs};
use crate::rng::{SplitMix64, derive_seed};

/// Stream of the DDIM starting noise, mixed into the episode seed.
const NOISE_STREAM: u64 = 0xD1FF_0000_0000_0005;

impl TrainedPolicy {
    /// The denoiser's conditioning of each window of `raw` (its encoders' features and
    /// states, flattened), exactly as [`TrainedPolicy::plan_raw`] computes it: the seam
    /// where a live window and a training batch's window are compared.
    ///
    /// # Shapes
    /// `[raw.batch][cond_dim]`
    ///
    /// # Errors
    /// [`PolicyError::Observation`] for observations that do not fit.
    pub fn conditioning(&self, raw: &RawObs<'_>) -> Result<Vec<Vec<f32>>, PolicyError> {
        let cond = self.condition_raw(raw)?;
        let [_, width] = cond.dims();
        Ok(host(cond)?
            .chunks(width.max(1))
            .map(<[f32]>::to_vec)
            .collect())
    }

    fn denoiser(&self) -> &Denoiser {
        match &self.nets {
            Networks::Cgp(c) => &c.denoiser,
            Networks::Diffusion(d) => d,
        }
    }

    /// # Shapes
    /// returns `[raw.batch, cond_dim]`
    fn condition_raw(&self, raw: &RawObs<'_>) -> Result<Tensor<2>, PolicyError> {
        let obs = self
            .pipeline
            .obs_batch(raw, &self.run.data, None, &self.device)
            .map_err(|e| PolicyError::Observation(e.to_string()))?;
        self.denoiser()
            .condition(obs)
            .map_err(|e| PolicyError::Observation(e.to_string()))
    }

    /// Plans for every window of a batch at once (one forward pass of batch `raw.batch`;
    /// row i's noise from `seeds[i]`). Rows of a true batch are not bitwise those of the
    /// same windows alone (see the module doc): rollouts use [`Policy::act_batch`].
    ///
    /// # Errors
    /// [`PolicyError`] for observations that do not fit or a non-finite target (naming the
    /// row).
    pub fn plan_raw(
        &self,
        raw: &RawObs<'_>,
        seeds: &[PlanSeed],
        options: PlanOptions,
    ) -> Result<Vec<Plan>, PolicyError> {
        let other = |e: String| PolicyError::Other(e);
        let start = Instant::now();
        if seeds.len() != raw.batch {
            return Err(other(format!(
                "{} seeds for a batch of {}",
                seeds.len(),
                raw.batch
            )));
        }
        let cond = self.condition_raw(raw)?;
        let denoiser = self.denoiser();
        // GPU backends run asynchronously: wait, so the timings are of the work.
        self.device.sync().map_err(|e| other(format!("{e:?}")))?;
        let encode_secs = start.elapsed().as_secs_f64();
        let y = denoiser
            .sample_from_noise(cond, self.noise(seeds, denoiser), &self.scheduler)
            .map_err(|e| other(e.to_string()))?;
        let [b, t, w] = y.dims();
        let y_host = host(y.clone())?; // reading back waits for the device
        let denoise_secs = start.elapsed().as_secs_f64() - encode_secs;
        let mut plans = match &self.nets {
            Networks::Diffusion(_) => self.baseline_plans(&y_host, [b, t, w])?,
            Networks::Cgp(c) => self.cgp_plans(c, y, &y_host, options.decode)?,
        };
        let total = start.elapsed().as_secs_f64();
        for (row, plan) in plans.iter_mut().enumerate() {
            check_finite(row, &plan.targets)?;
            plan.timing = PlanTiming {
                encode_secs,
                denoise_secs,
                mapping_secs: total - encode_secs - denoise_secs,
                total_secs: total,
            };
        }
        Ok(plans)
    }

    /// The plan the post-sampling path makes from a given (normalised) trajectory
    /// `[T, width]` instead of a sampled one: a_{t−T_o+1..} for the baselines, Y = [x, h]
    /// rows (CGP). With a training window's trajectory this is exactly what the policy
    /// must output when its denoiser is perfect, so it tests the row alignment,
    /// unnormalisation, decoding and residual mapping without a sampler.
    ///
    /// # Errors
    /// A trajectory of the wrong length, or a non-finite target.
    pub fn plan_from_trajectory(
        &self,
        y_normalized: &[f32],
        options: PlanOptions,
    ) -> Result<Plan, PolicyError> {
        let denoiser = self.denoiser();
        let (t, w) = (denoiser.horizon(), denoiser.width());
        if y_normalized.len() != t * w {
            return Err(PolicyError::Observation(format!(
                "a trajectory of {} values, expected {t} × {w}",
                y_normalized.len()
            )));
        }
        let mut plans = match &self.nets {
            Networks::Diffusion(_) => self.baseline_plans(y_normalized, [1, t, w])?,
            Networks::Cgp(c) => {
                let y = tensor3(y_normalized.to_vec(), [1, t, w], &self.device);
                self.cgp_plans(c, y, y_normalized, options.decode)?
            }
        };
        let plan = plans
            .pop()
            .ok_or_else(|| PolicyError::Other("empty plan batch".into()))?;
        check_finite(0, &plan.targets)?;
        Ok(plan)
    }

    /// The starting noise `[batch, T, width]`, row i drawn from `seeds[i]` alone.
    pub(super) fn noise(&self, seeds: &[PlanSeed], denoiser: &Denoiser) -> Tensor<3> {
        let (t, w) = (denoiser.horizon(), denoiser.width());
        let mut values = Vec::with_capacity(seeds.len() * t * w);
        for s in seeds {
            let mut rng = SplitMix64::new(derive_seed(s.episode_seed ^ NOISE_STREAM, s.replan));
            values.extend(rng.standard_normal(t * w));
        }
        tensor3(values, [seeds.len(), t, w], &self.device)
    }

    /// The executed rows of the window: T_a rows from T_o − 1.
    pub(super) fn executed(&self) -> Range<usize> {
        let h = &self.run.profile.horizon;
        h.n_obs_steps - 1..h.n_obs_steps - 1 + h.n_action_steps
    }

    /// The window row of CGP's plan row 0 (x̂_t): T_o − 2 (CGP needs T_o ≥ 2).
    pub(super) fn first_plan_row(&self) -> usize {
        self.run.profile.horizon.n_obs_steps.saturating_sub(2)
    }

    pub(super) fn baseline_plans(
        &self,
        y: &[f32],
        [b, t, w]: [usize; 3],
    ) -> Result<Vec<Plan>, PolicyError> {
        let mut plans = Vec::with_capacity(b);
        for i in 0..b {
            let mut a: Vec<f64> = y[i * t * w..(i + 1) * t * w]
                .iter()
                .map(|&v| f64::from(v))
                .collect();
            self.norms
                .action
                .unnormalize(&mut a)
                .map_err(|e| PolicyError::Other(e.to_string()))?;
            let rows: Vec<Vec<f64>> = a.chunks(w).map(<[f64]>::to_vec).collect();
            plans.push(Plan {
                targets: rows[self.executed()].to_vec(),
                ..Plan::default()
            });
        }
        Ok(plans)
    }

    pub(super) fn cgp_plans(
        &self,
        cgp: &Cgp,
        y: Tensor<3>,
        y_host: &[f32],
        decode: Decode,
    ) -> Result<Vec<Plan>, PolicyError> {
        let other = |e: String| PolicyError::Other(e);
        let [b, t, w] = y.dims();
        let spec = &self.run.data;
        let (sd, m) = (spec.state_dim, w - spec.state_dim);
        let (latent_norm, map_norm) = match (&self.norms.latent, &self.norms.mapping) {
            (Some(l), Some(m)) => (l, m),
            _ => return Err(other("CGP without latent or mapping normaliser".into())),
        };
        let (states_n, latents_n) = split_rows(y_host, w, sd);
        let mut latents = latents_n;
        unapply(latent_norm, &mut latents)?;
        let mut states = states_n.clone();
        unapply(&self.norms.state, &mut states)?;
        let executed = self.executed();
        let first = self.first_plan_row();
        let array = matches!(cgp.vae, TactileVae::Array(_));
        let decode_rows = match decode {
            Decode::Horizon => first..t,
            Decode::Mapped | Decode::Last | Decode::Executed => executed.clone(),
        };
        // Digit360 images: which of those rows to decode (the mapping reads latents)
        let image_rows = match decode {
            Decode::Mapped => 0..0,
            Decode::Last => executed.end - 1..executed.end,
            Decode::Executed | Decode::Horizon => decode_rows.clone(),
        };
        let (out, decoded) = cgp.map_horizon(
            tensor3(states_n, [b, t, sd], &self.device),
            tensor3(latents.clone(), [b, t, m], &self.device),
            executed.clone(),
            decode_rows.clone(),
        );
        let [_, r, d] = out.dims();
        let mut out = host(out)?;
        unapply(map_norm, &mut out)?;
        let tactile = match decoded {
            Some(u) => {
                let mut u = host(u)?;
                if let Some(n) = &self.norms.tactile {
                    unapply(n, &mut u)?;
                }
                u
            }
            None => Vec::new(),
        };
        let digit = match &cgp.vae {
            TactileVae::Image(vae) if !image_rows.is_empty() => {
                let rows: Vec<f32> = (0..b)
                    .flat_map(|i| {
                        image_rows
                            .clone()
                            .flat_map(move |k| (i * t + k) * m..(i * t + k + 1) * m)
                    })
                    .map(|j| latents[j])
                    .collect();
                let n = b * image_rows.len();
                digit_bytes(host(vae.decode(tensor2(rows, [n, m], &self.device)))?)
            }
            _ => Vec::new(),
        };
        let quat = Layout::state(spec.n_hand).slice_of(names::EE_QUAT);
        let mode = cgp.mapping.output();
        let pt = tactile.len() / (b * decode_rows.len()).max(1);
        let pd = digit.len() / (b * image_rows.len()).max(1);
        let mut plans = Vec::with_capacity(b);
        for i in 0..b {
            let row = |buf: &[f32], k: usize, width: usize| {
                buf[(i * t + k) * width..(i * t + k + 1) * width].to_vec()
            };
            let mut targets = Vec::new();
            let mut repaired = 0;
            for (j, k) in executed.clone().take(r).enumerate() {
                let x = match normalized_quat(row(&states, k, sd), quat.clone()) {
                    Some(x) => x,
                    None => {
                        repaired += 1;
                        repair_quat(row(&states, k, sd), quat.clone(), k, t, |k| {
                            row(&states, k, sd)
                        })
                        .ok_or_else(|| {
                            other(format!(
                                "every predicted quaternion of plan {i} is degenerate (norm below {MIN_QUAT_NORM})"
                            ))
                        })?
                    }
                };
                let mapped = &out[(i * r + j) * d..(i * r + j + 1) * d];
                let a = mode
                    .target(&x, mapped, spec.n_hand)
                    .map_err(|e| other(e.to_string()))?;
                targets.push(a.iter().map(|&v| f64::from(v)).collect());
            }
            let decoded_row = |rows: &Range<usize>, k: usize, per: usize| -> Option<Range<usize>> {
                let j = k.checked_sub(rows.start)?;
                (per > 0 && rows.contains(&k))
                    .then(|| (i * rows.len() + j) * per..(i * rows.len() + j + 1) * per)
            };
            let window = first..t;
            plans.push(Plan {
                targets,
                predicted_states: window.clone().map(|k| row(&states, k, sd)).collect(),
                predicted_latents: window.clone().map(|k| row(&latents, k, m)).collect(),
                predicted_tactile: if array {
                    window
                        .clone()
                        .map(|k| {
                            decoded_row(&decode_rows, k, pt)
                                .map_or_else(Vec::new, |s| tactile[s].to_vec())
                        })
                        .collect()
                } else {
                    Vec::new()
                },
                predicted_digit360: if array {
                    Vec::new()
                } else {
                    window
                        .map(|k| {
                            decoded_row(&image_rows, k, pd)
                                .map_or_else(Vec::new, |s| digit[s].to_vec())
                        })
                        .collect()
                },
                repaired_quaternions: repaired,
                timing: PlanTiming::default(),
            });
        }
        Ok(plans)
    }

    /// One history's plan, as a batch of 1.
    pub(super) fn plan_one(
        &self,
        history: &ObservationHistory,
        seed: PlanSeed,
        options: PlanOptions,
    ) -> Result<Plan, PolicyError> {
        let raw = self.raw_obs(history)?;
        self.plan_raw(&raw, &[seed], options)?
            .pop()
            .ok_or_else(|| PolicyError::Other("empty plan batch".into()))
    }
}

fn unapply(norm: &MinMaxNormalizer, values: &mut [f32]) -> Result<(), PolicyError> {
    preprocess::unapply(norm, values).map_err(|e| PolicyError::Other(e.to_string()))
}

fn split_rows(y: &[f32], w: usize, sd: usize) -> (Vec<f32>, Vec<f32>) {
    let mut s = Vec::with_capacity(y.len() / w * sd);
    let mut l = Vec::with_capacity(y.len() / w * (w - sd));
    for row in y.chunks(w) {
        s.extend_from_slice(&row[..sd]);
        l.extend_from_slice(&row[sd..]);
    }
    (s, l)
}

/// Below this norm a predicted quaternion has no direction (q and −q averaged away).
const MIN_QUAT_NORM: f32 = 1e-6;

/// The predicted quaternion (entries `quat` of the state) rescaled to unit length; `None`
/// when its norm is below [`MIN_QUAT_NORM`]. A non-finite one is left as it is: it makes
/// the target non-finite, which the plan's finiteness check reports
/// ([`PolicyError::NonFinite`], a `policy-nan` failure in an eval).
fn normalized_quat(mut x: Vec<f32>, quat: Range<usize>) -> Option<Vec<f32>> {
    let q = &mut x[quat];
    let n = q.iter().map(|v| v * v).sum::<f32>().sqrt();
    if !n.is_finite() {
        return Some(x);
    }
    if n < MIN_QUAT_NORM {
        return None;
    }
    for v in q.iter_mut() {
        *v /= n;
    }
    Some(x)
}

/// Row `x` (row `k` of a plan's `t` rows) with its degenerate quaternion replaced by the
/// unit quaternion of the nearest row (earlier first at equal distance) whose own is not
/// degenerate; `None` if none is.
fn repair_quat(
    mut x: Vec<f32>,
    quat: Range<usize>,
    k: usize,
    t: usize,
    row: impl Fn(usize) -> Vec<f32>,
) -> Option<Vec<f32>> {
    for d in 1..t {
        for other in [k.checked_sub(d), (k + d < t).then_some(k + d)]
            .into_iter()
            .flatten()
        {
            if let Some(good) = normalized_quat(row(other), quat.clone()) {
                x[quat.clone()].copy_from_slice(&good[quat]);
                return Some(x);
            }
        }
    }
    None
}

#[cfg(test)]
mod quat_tests {
    use super::*;

    #[test]
    fn a_degenerate_quaternion_is_repaired_from_the_nearest_row_or_refused() {
        let quat = 3..7;
        let rows = [
            vec![0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0],
            vec![0.0, 0.0, 0.0, 1e-9, 0.0, 0.0, 0.0],
            vec![0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 3.0],
        ];
        assert_eq!(
            normalized_quat(rows[0].clone(), quat.clone()).map(|x| x[5]),
            Some(1.0)
        );
        assert!(normalized_quat(rows[1].clone(), quat.clone()).is_none());
        // a NaN stays NaN, for the plan's finiteness check to report
        let nan = normalized_quat(vec![0.0, 0.0, 0.0, f32::NAN, 0.0, 0.0, 0.0], quat.clone());
        assert!(nan.is_some_and(|x| x[3].is_nan()));
        // row 1: rows 0 and 2 are both one away; the earlier wins
        let fixed = repair_quat(rows[1].clone(), quat.clone(), 1, 3, |k| rows[k].clone());
        assert_eq!(
            fixed.map(|x| x[3..7].to_vec()),
            Some(vec![0.0, 0.0, 1.0, 0.0])
        );
        let all_bad = |_k: usize| rows[1].clone();
        assert!(repair_quat(rows[1].clone(), quat, 1, 3, all_bad).is_none());
    }
}

/// Decoded Digit360 images in [−1, 1] as bytes (the observation's encoding).
fn digit_bytes(values: Vec<f32>) -> Vec<u8> {
    values
        .into_iter()
        .map(|v| ((v + 1.0) * 127.5).round().clamp(0.0, 255.0) as u8)
        .collect()
}

fn tensor2(values: Vec<f32>, shape: [usize; 2], device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(values, shape), device)
}
