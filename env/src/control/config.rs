//! Controller settings: the physics timestep, the policy rate, how a policy target is
//! tracked between policy steps, and the arm and hand gains. One serde struct with
//! defaults per robot.
//!
//! **Timing.** The controller runs at every physics step (`timestep_secs`, default 2 ms,
//! 500 Hz). Policies and demonstrators send a new target a_t at `policy_hz` (default 5 Hz,
//! the paper's rate), i.e. every `round(1 / (policy_hz · timestep_secs))` physics steps.
//!
//! **Tracking between policy steps** ([`Interpolation`]). With `linear` (the default) the
//! setpoint the controllers track moves from the previous setpoint to the new target over
//! one policy period: position and hand joints linearly, orientation by slerp, reaching
//! the target at the end of the period and holding it after. With `hold` the setpoint
//! jumps to the new target at once and is held for the whole period.

use serde::{Deserialize, Serialize};

/// How a new policy target is tracked until the next one arrives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Interpolation {
    /// Jump to the target and hold it.
    Hold,
    /// Move the setpoint from the previous one to the target over one policy period.
    Linear,
}

/// Operational-space impedance gains of the arm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmGains {
    /// Translational stiffness per world axis, N/m per unit task-space mass
    /// (the task force is Λ·(K·e − D·v), so these are squared natural frequencies, 1/s²).
    pub kp_pos: [f64; 3],
    /// Rotational stiffness per world axis, 1/s² (as `kp_pos`).
    pub kp_rot: [f64; 3],
    /// Damping ratio ζ: D = 2ζ√K per axis (1 is critical).
    pub damping_ratio: f64,
    /// Null-space posture stiffness towards the home joint configuration, 1/s².
    pub kp_null: f64,
    /// Null-space damping ratio.
    pub null_damping_ratio: f64,
}

/// Joint-space PD gains of the hand (no gravity compensation: gravity and contact are
/// balanced by the PD spring, which is what makes the target–state gap measurable).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HandGains {
    /// Proportional gain, N·m/rad.
    pub kp: f64,
    /// Derivative gain, N·m·s/rad.
    pub kd: f64,
    /// Torque limit, N·m (the tighter of this and the actuator's `ctrlrange` applies).
    pub torque_limit_nm: f64,
}

/// Everything that sets how the robot is driven.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlConfig {
    /// Physics timestep, seconds; the controller runs at every step.
    pub timestep_secs: f64,
    /// Rate at which new targets a_t arrive, Hz.
    pub policy_hz: f64,
    /// How a target is tracked between policy steps.
    pub interpolation: Interpolation,
    /// Arm impedance gains.
    pub arm: ArmGains,
    /// Hand PD gains.
    pub hand: HandGains,
}

/// A configuration value out of range; names the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("control config: {field} = {value} is invalid: {rule}")]
pub struct ConfigError {
    /// The field, e.g. `arm.kp_pos[1]`.
    pub field: String,
    /// Its value.
    pub value: f64,
    /// What it must satisfy.
    pub rule: &'static str,
}

impl ControlConfig {
    /// The shared defaults with the given hand gains: 2 ms physics, 5 Hz policy, linear
    /// setpoint interpolation, and an arm stiffness of 300 1/s² on every translational and
    /// rotational axis, critically damped, which settles a 5 cm / 20° step in ~0.5 s.
    fn with_hand(hand: HandGains) -> Self {
        Self {
            timestep_secs: 0.002,
            policy_hz: 5.0,
            interpolation: Interpolation::Linear,
            arm: ArmGains {
                kp_pos: [300.0; 3],
                kp_rot: [300.0; 3],
                damping_ratio: 1.0,
                kp_null: 10.0,
                null_damping_ratio: 1.0,
            },
            hand,
        }
    }

    /// Defaults for the UR5e + DG-5F.
    ///
    /// The hand's Kp = 5 N·m/rad keeps gravity sag of a horizontal DG-5F finger under
    /// ~0.015 rad and saturates at 0.3 rad error against the 1.5 N·m torque cap;
    /// Kd = 0.15 N·m·s/rad is about critical with the 1.5e-3 kg·m² armature of the model.
    pub fn ur5e_dg5f() -> Self {
        Self::with_hand(HandGains {
            kp: 5.0,
            kd: 0.15,
            torque_limit_nm: 1.5,
        })
    }

    /// Defaults for the Panda + Allegro.
    ///
    /// The Allegro PD (Kp = 4 N·m/rad, Kd = 0.12) is stiffer than the vendor's 1 N·m/rad
    /// home-motion loop so that gravity sag stays below ~0.015 rad with the heavier
    /// Digit360 fingertips; the 0.9 N·m cap is the V5 stall torque.
    pub fn panda_allegro() -> Self {
        Self::with_hand(HandGains {
            kp: 4.0,
            kd: 0.12,
            torque_limit_nm: 0.9,
        })
    }

    /// Physics steps per policy step.
    pub fn steps_per_policy(&self) -> usize {
        (1.0 / (self.policy_hz * self.timestep_secs))
            .round()
            .max(1.0) as usize
    }

    /// Checks every value; the error names the first bad field.
    ///
    /// # Errors
    /// [`ConfigError`] naming the field, its value and the rule.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |field: String, value: f64, rule| Err(ConfigError { field, value, rule });
        let positive = [
            ("timestep_secs", self.timestep_secs),
            ("policy_hz", self.policy_hz),
            ("arm.damping_ratio", self.arm.damping_ratio),
            ("hand.kp", self.hand.kp),
            ("hand.torque_limit_nm", self.hand.torque_limit_nm),
        ];
        for (field, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return bad(field.to_owned(), value, "must be a positive finite number");
            }
        }
        let non_negative = [
            ("arm.kp_null", self.arm.kp_null),
            ("arm.null_damping_ratio", self.arm.null_damping_ratio),
            ("hand.kd", self.hand.kd),
        ];
        for (field, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return bad(field.to_owned(), value, "must be a finite number >= 0");
            }
        }
        for (name, gains) in [
            ("arm.kp_pos", &self.arm.kp_pos),
            ("arm.kp_rot", &self.arm.kp_rot),
        ] {
            for (i, &value) in gains.iter().enumerate() {
                if !(value.is_finite() && value > 0.0) {
                    return bad(
                        format!("{name}[{i}]"),
                        value,
                        "must be a positive finite number",
                    );
                }
            }
        }
        if self.policy_hz * self.timestep_secs > 1.0 {
            return bad(
                "policy_hz".to_owned(),
                self.policy_hz,
                "the policy period must be at least one timestep",
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_give_100_steps_per_policy_step() {
        for config in [ControlConfig::ur5e_dg5f(), ControlConfig::panda_allegro()] {
            assert_eq!(config.validate(), Ok(()));
            assert_eq!(config.steps_per_policy(), 100);
        }
    }

    #[test]
    fn a_bad_value_names_its_field() {
        let mut config = ControlConfig::ur5e_dg5f();
        config.arm.kp_rot[2] = f64::NAN;
        let err = config.validate().expect_err("NaN gain");
        assert_eq!(err.field, "arm.kp_rot[2]");
        let mut config = ControlConfig::panda_allegro();
        config.timestep_secs = -0.001;
        assert_eq!(
            config.validate().expect_err("negative").field,
            "timestep_secs"
        );
    }
}
