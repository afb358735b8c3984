//! The methods compared in the paper, built from one shared [`denoiser::Denoiser`]
//! (the same encoders and U-Net) so that the comparison means something:
//!
//! | method | condition | diffused trajectory | targets |
//! | --- | --- | --- | --- |
//! | `cgp` | vision + tactile + state | Y = [x, h] (state, tactile latent) | â = M_φ(x̂, û) |
//! | `dp-vt` | vision + tactile + state | a | the trajectory |
//! | `dp-vm` | vision + state | a | the trajectory |
//!
//! The diffused window of a plan made at step t is diffusion_policy's: T rows starting at
//! the oldest observation, so the baselines' row r is a_{t−T_o+1+r}, and CGP's row r is
//! [x, h]_{t−T_o+2+r} (its training rows hold the next step's state and latent; the paper
//! writes the future part as Y_t = [x_{t+1:t+T}, h_{t+1:t+T}]). What a plan returns, and
//! how its rows are indexed, is in [`crate::policy`].

pub mod build;
pub mod cgp;
pub mod denoiser;

use serde::{Deserialize, Serialize};

use crate::profile::ObservationProfile;

/// A method's registry name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Method {
    /// Contact-Grounded Policy.
    #[serde(rename = "cgp")]
    Cgp,
    /// Visuotactile diffusion policy.
    #[serde(rename = "dp-vt")]
    DpVt,
    /// Visuomotor diffusion policy.
    #[serde(rename = "dp-vm")]
    DpVm,
}

/// Every method, in table order.
pub const METHODS: [Method; 3] = [Method::Cgp, Method::DpVt, Method::DpVm];

/// An unknown method name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown method {name:?}; available methods: cgp, dp-vt, dp-vm")]
pub struct UnknownMethod {
    /// The name asked for.
    pub name: String,
}

impl Method {
    /// The registry name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Cgp => "cgp",
            Self::DpVt => "dp-vt",
            Self::DpVm => "dp-vm",
        }
    }

    /// Looks a method up by name.
    ///
    /// # Errors
    /// [`UnknownMethod`] listing the available names.
    pub fn from_name(name: &str) -> Result<Self, UnknownMethod> {
        METHODS
            .into_iter()
            .find(|m| m.name() == name)
            .ok_or_else(|| UnknownMethod {
                name: name.to_owned(),
            })
    }

    /// Whether the method conditions on tactile observations.
    pub fn uses_tactile(self) -> bool {
        !matches!(self, Self::DpVm)
    }

    /// Width of the diffused trajectory for a robot with `n_hand` hand joints and a
    /// tactile latent of `latent_dim`.
    pub fn trajectory_width(self, n_hand: usize, latent_dim: usize) -> usize {
        match self {
            Self::Cgp => 7 + n_hand + latent_dim,
            Self::DpVt | Self::DpVm => 9 + n_hand,
        }
    }

    /// The dataset keys the method needs when it observes what `observation` says.
    pub fn required_keys(self, observation: &ObservationProfile) -> Vec<String> {
        let mut keys = vec![cgp_data::STATE.to_owned(), cgp_data::TARGET.to_owned()];
        if self.uses_tactile() {
            keys.push(cgp_data::TACTILE.to_owned());
        }
        if observation.object_state {
            keys.push(cgp_data::OBJECT_STATE.to_owned());
        }
        keys.extend(observation.cameras.iter().map(|c| cgp_data::camera_key(c)));
        keys
    }

    /// The method's name in reports, for what it observes: the paper's names with the
    /// cameras (CGP, DP-VT, DP-VM); without cameras, `S` for the object state and `T`
    /// for touch (CGP-S, DP-ST, DP-S); with both, `+S` (CGP+S, DP-VT+S, DP-VM+S). A
    /// policy that sees neither is named for its proprioception alone (CGP-P, DP-PT, DP-P).
    pub fn label(self, observation: &ObservationProfile) -> String {
        let (cameras, object) = (observation.uses_cameras(), observation.object_state);
        let touch = if self.uses_tactile() { "T" } else { "" };
        match (self, cameras, object) {
            (Self::Cgp, true, false) => "CGP".to_owned(),
            (Self::Cgp, true, true) => "CGP+S".to_owned(),
            (Self::Cgp, false, true) => "CGP-S".to_owned(),
            (Self::Cgp, false, false) => "CGP-P".to_owned(),
            (_, true, false) => format!("DP-V{}", if touch.is_empty() { "M" } else { touch }),
            (_, true, true) => {
                format!("DP-V{}+S", if touch.is_empty() { "M" } else { touch })
            }
            (_, false, true) => format!("DP-S{touch}"),
            (_, false, false) => format!("DP-P{touch}"),
        }
    }
}

#[cfg(test)]
mod tests;
