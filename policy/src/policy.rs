//! The [`Policy`] interface every method implements (CGP, DP-VT, DP-VM), and the
//! [`Plan`] it returns per replanning: the targets to execute for the next T_a steps and,
//! for CGP, what it expects to happen over the horizon.
//!
//! # Indexing
//! A plan made from O_t = (o_{t−T_o+1}, …, o_t) at policy step t:
//! - `targets[j]` is a_{t+j}, the controller target to apply at step t + j; `targets[0]` is
//!   a_t, applied now, and the T_a targets are executed in order before the next replan;
//! - `predicted_states[k]`, `predicted_latents[k]`, `predicted_tactile[k]` and
//!   `predicted_digit360[k]` are what CGP expects to observe **after k executed targets**,
//!   i.e. x̂_{t+k}, ĥ_{t+k}, û_{t+k}: row 0 re-predicts the current x_t, row k ≥ 1 is the
//!   observation o_{t+k} that follows `targets[k − 1]`. Rows k = 1..=T_a are the ones a
//!   rollout observes before it replans. (At an episode's first step the training windows
//!   are padded by repeating their first row, as diffusion_policy's, so there row 0
//!   repeats row 1.)
//!
//! CGP's mapping makes target a_{t+j} from the prediction one step later:
//! a_{t+j} = M_φ(x̂_{t+j+1}, û_{t+j+1}) (the training pairs map (x_{t+1}, u_{t+1}) to a_t).

use cgp_env::observation::ObservationHistory;
use serde::Serialize;

/// Wall-clock time of one replanning, s.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct PlanTiming {
    /// Observation encoding (images, tactile, state → global condition).
    pub encode_secs: f64,
    /// The DDIM denoising loop.
    pub denoise_secs: f64,
    /// The contact-consistency mapping and any tactile decoding (CGP only; 0 for the
    /// baselines).
    pub mapping_secs: f64,
    /// Everything, end to end.
    pub total_secs: f64,
}

/// One replanning's output; see the module doc for the indexing.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct Plan {
    /// Controller targets a_t, …, a_{t+T_a−1} to execute in order, each `action_dim` long
    /// (position, rot6D, hand joints); `targets[0]` is applied now.
    pub targets: Vec<Vec<f64>>,
    /// CGP: x̂_{t+k} for k = 0..=T − T_o + 1 (`state_dim` each; row 0 re-predicts x_t);
    /// empty for the baselines.
    pub predicted_states: Vec<Vec<f32>>,
    /// CGP: ĥ_{t+k}, rows as `predicted_states`, in the VAE's latent space (M each).
    pub predicted_latents: Vec<Vec<f32>>,
    /// CGP with a taxel array: the decoded û_{t+k} (taxels × 3, N), rows as
    /// `predicted_states`; a row not decoded (see [`Decode`]) is empty.
    pub predicted_tactile: Vec<Vec<f32>>,
    /// CGP with Digit360s: the decoded images G(ĥ_{t+k}) (sensors × s × s × 3 u8, as the
    /// observation), rows as `predicted_states`; a row not decoded is empty.
    pub predicted_digit360: Vec<Vec<u8>>,
    /// CGP: executed rows whose predicted quaternion was degenerate (norm below 1e-6) and
    /// was replaced by the nearest row's of the same plan (0 for the baselines).
    pub repaired_quaternions: usize,
    /// Where the time went.
    pub timing: PlanTiming,
}

/// The seed of one row of a batched replanning: its DDIM noise depends on these two
/// numbers only, never on the batch it shares or the thread that asks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
pub struct PlanSeed {
    /// The episode's seed.
    pub episode_seed: u64,
    /// Which replanning of the episode (0 at its first step).
    pub replan: u64,
}

/// Which predicted tactile rows CGP decodes to raw tactile (the rest stay empty).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub enum Decode {
    /// Only what the mapping needs: rows 1..=T_a for a taxel array (it re-encodes them),
    /// none for Digit360s (the mapping reads latents).
    #[default]
    Mapped,
    /// As `Mapped`, and for Digit360s row T_a too (the farthest prediction a rollout
    /// observes before it replans: one image decode instead of T_a).
    Last,
    /// Rows 1..=T_a for both modalities: what a rollout observes before it replans
    /// (recordings).
    Executed,
    /// Every row of the plan.
    Horizon,
}

/// Per-call settings of a replanning.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct PlanOptions {
    /// Which predicted tactile rows to decode.
    pub decode: Decode,
}

/// What can go wrong producing a plan.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PolicyError {
    /// The observation history does not fit the policy.
    #[error("observation does not fit the policy: {0}")]
    Observation(String),
    /// The network produced a non-finite target.
    #[error("policy produced a non-finite target in row {row} at step {step}, entry {index}")]
    NonFinite {
        /// The row of the batch.
        row: usize,
        /// Plan step.
        step: usize,
        /// Entry of the target.
        index: usize,
    },
    /// Any other failure, described.
    #[error("{0}")]
    Other(String),
}

/// A visuotactile policy in receding-horizon execution.
pub trait Policy {
    /// The method's name, e.g. `cgp`, `dp-vt`, `dp-vm`.
    fn name(&self) -> &str;

    /// Starts a new episode (restarts the replanning count of [`Policy::act`]).
    fn reset(&mut self);

    /// Plans from the last T_o observations, seeded by the policy's own seed and the
    /// number of calls since [`Policy::reset`], decoding the whole horizon.
    ///
    /// # Errors
    /// [`PolicyError`] if the observations do not fit or the network output is unusable.
    fn act(&mut self, history: &ObservationHistory) -> Result<Plan, PolicyError>;

    /// Plans for several environments at once: row i from `histories[i]` with the noise of
    /// `seeds[i]`. Each row's plan depends on its own history and seed only, so it is the
    /// same for any batch it is part of; a row that fails (bad observation, non-finite
    /// output) fails alone, its error naming the row.
    fn act_batch(
        &mut self,
        histories: &[&ObservationHistory],
        seeds: &[PlanSeed],
        options: PlanOptions,
    ) -> Vec<Result<Plan, PolicyError>>;
}

/// Checks every target of row `row`'s plan is finite.
///
/// # Errors
/// [`PolicyError::NonFinite`] naming the row, the first bad step and entry.
pub fn check_finite(row: usize, targets: &[Vec<f64>]) -> Result<(), PolicyError> {
    for (step, t) in targets.iter().enumerate() {
        if let Some(index) = t.iter().position(|v| !v.is_finite()) {
            return Err(PolicyError::NonFinite { row, step, index });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_nan_target_is_named() {
        let targets = vec![vec![0.0; 3], vec![0.0, f64::NAN, 0.0]];
        let err = check_finite(4, &targets).expect_err("nan");
        assert_eq!(
            err.to_string(),
            "policy produced a non-finite target in row 4 at step 1, entry 1"
        );
        assert!(check_finite(0, &targets[..1]).is_ok());
    }
}
