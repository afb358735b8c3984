//! The [`Policy`] interface every method implements (CGP, DP-VT, DP-VM), and the
//! [`Plan`] it returns per replanning: the targets to execute for the next T_a steps and,
//! for CGP, what it expects to happen over the whole horizon.

use cgp_env::observation::ObservationHistory;
use serde::Serialize;

/// Wall-clock time of one replanning, s.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct PlanTiming {
    /// Observation encoding (images, tactile, state → global condition).
    pub encode_secs: f64,
    /// The DDIM denoising loop.
    pub denoise_secs: f64,
    /// The contact-consistency mapping (CGP only; 0 for the baselines).
    pub mapping_secs: f64,
    /// Everything, end to end.
    pub total_secs: f64,
}

/// One replanning's output.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct Plan {
    /// Controller targets a_{t+1..t+T_a} to execute in order, each `action_dim` long
    /// (position, rot6D, hand joints).
    pub targets: Vec<Vec<f64>>,
    /// CGP: the predicted actual states x̂_{t+1..t+T} (`state_dim` each); empty otherwise.
    pub predicted_states: Vec<Vec<f32>>,
    /// CGP: the predicted tactile latents ĥ_{t+1..t+T} (M each); empty otherwise.
    pub predicted_latents: Vec<Vec<f32>>,
    /// CGP with a tactile array: the decoded tactile û_{t+1..t+T} (748 × 3 each, N);
    /// empty otherwise (the Digit360 mapping works on latents, images are not decoded).
    pub predicted_tactile: Vec<Vec<f32>>,
    /// Where the time went.
    pub timing: PlanTiming,
}

/// What can go wrong producing a plan.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PolicyError {
    /// The observation history does not fit the policy.
    #[error("observation does not fit the policy: {0}")]
    Observation(String),
    /// The network produced a non-finite target.
    #[error("policy produced a non-finite target at step {step}, entry {index}")]
    NonFinite {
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

    /// Starts a new episode (clears internal state, e.g. a cached plan).
    fn reset(&mut self);

    /// Plans from the last T_o observations.
    ///
    /// # Errors
    /// [`PolicyError`] if the observations do not fit or the network output is unusable.
    fn act(&mut self, history: &ObservationHistory) -> Result<Plan, PolicyError>;
}

/// Checks every target of a plan is finite.
///
/// # Errors
/// [`PolicyError::NonFinite`] naming the first bad step and entry.
pub fn check_finite(targets: &[Vec<f64>]) -> Result<(), PolicyError> {
    for (step, t) in targets.iter().enumerate() {
        if let Some(index) = t.iter().position(|v| !v.is_finite()) {
            return Err(PolicyError::NonFinite { step, index });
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
        let err = check_finite(&targets).expect_err("nan");
        assert_eq!(
            err.to_string(),
            "policy produced a non-finite target at step 1, entry 1"
        );
        assert!(check_finite(&targets[..1]).is_ok());
    }
}
