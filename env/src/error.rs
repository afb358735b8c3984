//! Errors of the Sim layer. Each variant names the bad thing: the path, the MJCF
//! source and MuJoCo's own message, the kind and name of an unknown element, or the
//! field, index and time at which the simulation diverged.

use std::path::PathBuf;

/// What went wrong while loading, querying or stepping a [`crate::Sim`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// The MJCF file does not exist or is not a regular file.
    #[error("MJCF file not found: {}", path.display())]
    MjcfNotFound {
        /// The path that was asked for.
        path: PathBuf,
    },
    /// MuJoCo rejected the MJCF. `message` is MuJoCo's own text (it names the element
    /// and the line).
    #[error("malformed MJCF in {source_name}: {message}")]
    MalformedMjcf {
        /// The file path, or `<string>` for MJCF given as a string.
        source_name: String,
        /// MuJoCo's error message, verbatim.
        message: String,
    },
    /// A name did not resolve to an element of the model.
    #[error("unknown {kind} name {name:?} in the model")]
    UnknownName {
        /// The element kind: `body`, `joint`, `site`, `actuator`, ...
        kind: &'static str,
        /// The name that was looked up.
        name: String,
    },
    /// A keyframe index outside the model's keyframes.
    #[error("keyframe index {index} out of range: the model has {nkey} keyframes")]
    KeyframeOutOfRange {
        /// The index asked for.
        index: usize,
        /// How many keyframes the model has.
        nkey: usize,
    },
    /// A NaN or infinite value appeared in the state.
    #[error("simulation diverged at t={time_secs:.6} s: {field}[{index}] = {value}")]
    NonFinite {
        /// `qpos`, `qvel` or `qacc`.
        field: &'static str,
        /// Index into that array.
        index: usize,
        /// The offending value.
        value: f64,
        /// Simulation time of the step that produced it.
        time_secs: f64,
    },
    /// One of MuJoCo's warning counters went up during a step. For BADQPOS, BADQVEL
    /// and BADQACC MuJoCo has already reset the state silently; the Sim refuses to
    /// carry on until [`crate::Sim::reset`] is called.
    #[error("simulation diverged at t={time_secs:.6} s: MuJoCo warning {warning} (info {info}{})",
        dof_name.as_ref().map(|n| format!(", dof of joint {n:?}")).unwrap_or_default())]
    Warning {
        /// The warning's name without the `mjWARN_` prefix, e.g. `BADQACC`.
        warning: &'static str,
        /// MuJoCo's `lastinfo` for that warning (for BADQ* the offending dof index).
        info: i32,
        /// For BADQ* warnings, the name of the joint that owns the offending dof.
        dof_name: Option<String>,
        /// Simulation time when the warning was raised.
        time_secs: f64,
    },
    /// A step was attempted after a divergence without a reset in between.
    #[error("simulation is in a diverged state ({0}); call reset before stepping again")]
    StillDiverged(Box<SimError>),
    /// A slice written into the model or data had the wrong length.
    #[error("{name} has length {got}, expected {expected}")]
    LengthMismatch {
        /// What was written.
        name: &'static str,
        /// Its expected length.
        expected: usize,
        /// Its actual length.
        got: usize,
    },
    /// A timestep that is not a positive finite number.
    #[error("timestep {timestep_secs} s must be a positive finite number")]
    BadTimestep {
        /// The rejected value.
        timestep_secs: f64,
    },
    /// A body that must be static (welded to the world, not mocap) is not.
    #[error(
        "body {name:?} is not a static body (it has joints, is mocap, or hangs off a moving body)"
    )]
    NotStatic {
        /// The body's name.
        name: String,
    },
    /// A position or other value is not finite.
    #[error("{name} must be finite, got {value:?}")]
    NotFinite {
        /// What the value is.
        name: String,
        /// The value.
        value: Vec<f64>,
    },
    /// A joint friction that is negative, not finite, or set on a ball or free joint.
    #[error("frictionloss of joint {joint:?} = {frictionloss}: {rule}")]
    BadFrictionLoss {
        /// The joint's name.
        joint: String,
        /// The rejected value.
        frictionloss: f64,
        /// What it must satisfy.
        rule: &'static str,
    },
    /// MuJoCo could not allocate the simulation data.
    #[error("MuJoCo failed to allocate mjData")]
    AllocationFailed,
}
