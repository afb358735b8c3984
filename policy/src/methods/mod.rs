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

    /// The dataset keys the method needs.
    pub fn required_keys(self) -> &'static [&'static str] {
        match self {
            Self::Cgp | Self::DpVt => &[
                cgp_data::STATE,
                cgp_data::TARGET,
                cgp_data::TACTILE,
                cgp_data::AGENTVIEW_IMAGE,
                cgp_data::WRISTVIEW_IMAGE,
            ],
            Self::DpVm => &[
                cgp_data::STATE,
                cgp_data::TARGET,
                cgp_data::AGENTVIEW_IMAGE,
                cgp_data::WRISTVIEW_IMAGE,
            ],
        }
    }
}

#[cfg(test)]
mod tests;
