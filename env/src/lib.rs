//! cgp-env: the environment layer of cgp over MuJoCo 3.17 (through `mujoco-rs`).
//!
//! This crate owns everything that touches physics: loading MJCF ([`Sim`]), typed ids
//! resolved once at construction ([`ids`]), divergence detection, and headless
//! offscreen rendering ([`render`]), the robots ([`robot`]) with their compliance
//! controller ([`control`]) driven through [`RobotSim`], the state/target layouts
//! ([`spaces`]) and their rotation conventions ([`rotation`]), kinematics helpers
//! ([`kinematics`]), tactile sensing — the DG-5F taxel array and simulated Digit360s
//! ([`tactile`]) — and observations with their history ([`observation`]). It never
//! depends on burn.

pub mod control;
pub mod error;
pub mod ids;
pub mod kinematics;
mod mjcf;
pub mod observation;
pub mod render;
pub mod robot;
pub mod robot_sim;
pub mod rotation;
pub mod sim;
pub mod skeleton;
pub mod spaces;
pub mod tactile;

pub use error::SimError;
pub use ids::{ActuatorId, BodyId, CameraId, EqualityId, GeomId, JointId, KeyframeId, SiteId};
pub use robot_sim::{RobotSim, RobotSimError};
pub use sim::Sim;

/// The raw `mujoco-rs` bindings, for what the Sim layer does not wrap.
pub use mujoco_rs as mujoco;

/// The MuJoCo version this workspace is built against and provisions.
pub const MUJOCO_VERSION: &str = env!("CGP_MUJOCO_VERSION");

/// The version string reported by the loaded MuJoCo library (`mj_versionString`).
pub fn mujoco_version() -> &'static str {
    mujoco_rs::mujoco_version()
}

/// The folder the MuJoCo library was linked from (and is looked up in at run time).
pub const MUJOCO_LIB_DIR: &str = env!("CGP_MUJOCO_LIB_DIR");
