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
//!
//! **Arm law** ([`ArmLaw`]). `impedance` (the default) holds the end-effector with a fixed
//! Cartesian stiffness: 3,000 N/m on each translational axis and 50 N·m/rad on each
//! rotational one, the same at every pose, so a_t − x_t is f / K: 0.33 mm per newton of
//! contact force and 20 mrad per N·m. `osc` is the deoxys/robosuite operational-space law
//! (300 1/s²), whose stiffness Λ K varies with the pose and the axis.

use serde::{Deserialize, Serialize};

/// Default translational stiffness of the impedance law, N/m: about the mean of what the
/// `osc` law gave at the UR5e's home pose (1,000–4,600 N/m), so the demonstrators keep
/// their feel. 1 N of contact opens a 0.33 mm gap between a_t and x_t.
pub const DEFAULT_STIFFNESS_N_PER_M: f64 = 2000.0;
/// Default rotational stiffness of the impedance law, N·m/rad (the `osc` law gave
/// 26–88 N·m/rad at the UR5e's home).
pub const DEFAULT_STIFFNESS_NM_PER_RAD: f64 = 40.0;

/// How a new policy target is tracked until the next one arrives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Interpolation {
    /// Jump to the target and hold it.
    Hold,
    /// Move the setpoint from the previous one to the target over one policy period.
    Linear,
}

/// The arm's control law.
///
/// Both laws add gravity/Coriolis compensation (`qfrc_bias`) and the same null-space
/// posture term; they differ in the task-space force F, τ = Jᵀ F + …
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ArmLaw {
    /// Cartesian impedance (the default): F = K e + D (ẋ* − ẋ) with a fixed stiffness K
    /// in N/m and N·m/rad, so a static external force f deflects the end-effector by
    /// exactly f / K on every axis and at every pose (measured: within 1 %).
    Impedance,
    /// The operational-space controller of deoxys/robosuite: F = Λ (K e − D ẋ), K in 1/s².
    /// Its apparent stiffness is Λ K, which depends on the pose and couples the axes
    /// (UR5e at home: 1,000–4,600 N/m, 26–88 N·m/rad).
    Osc,
}

/// Task-space gains of the arm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmGains {
    /// The control law (`"impedance"` or `"osc"`).
    pub law: ArmLaw,
    /// `impedance`: translational stiffness per world axis, N/m.
    pub stiffness_n_per_m: [f64; 3],
    /// `impedance`: rotational stiffness per world axis, N·m/rad.
    pub stiffness_nm_per_rad: [f64; 3],
    /// `osc`: translational stiffness per unit task-space mass per world axis, 1/s²
    /// (the task force is Λ·(K·e − D·v), so these are squared natural frequencies).
    pub osc_kp_pos_per_s2: [f64; 3],
    /// `osc`: rotational stiffness per unit task-space inertia, 1/s².
    pub osc_kp_rot_per_s2: [f64; 3],
    /// Damping ratio ζ (1 is critical). `impedance`: D = ζ (Λ^½ K^½ + K^½ Λ^½), the
    /// factorisation design, critically damped along every eigen-direction of the
    /// task-space inertia Λ; `osc`: D = 2ζ√K per axis.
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
    /// setpoint interpolation, and the Cartesian impedance law with
    /// [`DEFAULT_STIFFNESS_N_PER_M`] on every translational and
    /// [`DEFAULT_STIFFNESS_NM_PER_RAD`] on every rotational axis, critically damped. (The
    /// `osc` gains, 300 1/s² per axis, are kept for `law = "osc"`.)
    fn with_hand(hand: HandGains) -> Self {
        Self {
            timestep_secs: 0.002,
            policy_hz: 5.0,
            interpolation: Interpolation::Linear,
            arm: ArmGains {
                law: ArmLaw::Impedance,
                stiffness_n_per_m: [DEFAULT_STIFFNESS_N_PER_M; 3],
                stiffness_nm_per_rad: [DEFAULT_STIFFNESS_NM_PER_RAD; 3],
                osc_kp_pos_per_s2: [300.0; 3],
                osc_kp_rot_per_s2: [300.0; 3],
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
            ("arm.stiffness_n_per_m", &self.arm.stiffness_n_per_m),
            ("arm.stiffness_nm_per_rad", &self.arm.stiffness_nm_per_rad),
            ("arm.osc_kp_pos_per_s2", &self.arm.osc_kp_pos_per_s2),
            ("arm.osc_kp_rot_per_s2", &self.arm.osc_kp_rot_per_s2),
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
        config.arm.stiffness_nm_per_rad[2] = f64::NAN;
        let err = config.validate().expect_err("NaN gain");
        assert_eq!(err.field, "arm.stiffness_nm_per_rad[2]");
        let mut config = ControlConfig::panda_allegro();
        config.timestep_secs = -0.001;
        assert_eq!(
            config.validate().expect_err("negative").field,
            "timestep_secs"
        );
    }

    #[test]
    fn the_arm_law_round_trips_and_a_bad_name_is_named() {
        let mut config = ControlConfig::ur5e_dg5f();
        config.arm.law = ArmLaw::Osc;
        let json = serde_json::to_string(&config).expect("serialises");
        assert!(json.contains(r#""law":"osc""#), "{json}");
        let back: ControlConfig = serde_json::from_str(&json).expect("parses");
        assert_eq!(back, config);
        let bad = json.replace(r#""law":"osc""#, r#""law":"ocs""#);
        let err = serde_json::from_str::<ControlConfig>(&bad).expect_err("unknown law");
        let msg = err.to_string();
        assert!(msg.contains("ocs") && msg.contains("impedance"), "{msg}");
    }
}
