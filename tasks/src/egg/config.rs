//! [`EggConfig`]: the egg task's settings (break threshold, success and failure rules,
//! randomisation ranges), with the reasoning behind every default.

use serde::{Deserialize, Serialize};

use crate::robot_init::RobotInit;
use crate::task::TaskError;

/// Settings of the `egg` task. The registry's task uses [`EggConfig::default`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EggConfig {
    /// Quasi-static breaking force of a real hen's eggshell, N: the plate force at which
    /// an egg compressed between two flat plates cracks. Default 35 N, inside the roughly
    /// 27–45 N (6–10 lbf) that summaries of hen-egg compression tests give for a healthy
    /// egg; compression-to-failure measurements include Hunt & Voisey, "Physical
    /// properties of egg shells", Poultry Science (1966), and Nedomová et al., "Influence
    /// of hen egg shape on eggshell compressive strength", Int. Agrophysics 23(3):249–256
    /// (2009); the range was not re-derived from them here. The egg cracks when its
    /// squeeze (see [`crate::egg::shell::EggShell::squeeze_n`]) exceeds this times
    /// [`EggConfig::strength_scale`].
    pub shell_break_force_n: f64,
    /// Fragility factor on [`EggConfig::shell_break_force_n`], 0 < s ≤ 1. Default 0.25, so
    /// the egg cracks at a squeeze of 8.75 N. The DG-5F can hardly squeeze a real egg's
    /// 35 N (one finger at its 1.5 N·m torque limit pushes about 15 N), which would make
    /// the egg unbreakable here. What makes the task delicate is the ratio between a
    /// careful grasp and what the hand can do: lifting the 60 g egg with the thumb against
    /// the fingers (friction 0.7 on both sides) needs a squeeze of only
    /// 0.59 N / (2 · 0.7) ≈ 0.4 N, and a careful grasp with a 3–5× margin squeezes
    /// 1.5–2.5 N, while a hand closed fully onto the egg squeezes far more. 8.75 N sits at
    /// about 4× a careful squeeze: a hand commanded well past contact, a finger slammed
    /// onto the shell resting on the table, or a palm pressed 4.4 mm into it (arm
    /// stiffness 2,000 N/m) cracks it, while a regulated grasp does not. Set 1 for a
    /// real egg's strength.
    pub strength_scale: f64,
    /// The egg centre must be at least this far above its resting height to count as
    /// held, m. Default 5 cm: clearly off the table (the demonstrator lifts ~10 cm).
    pub lift_height_m: f64,
    /// How long the egg must be held continuously, s. Default 4 s (the paper's rule).
    pub hold_secs: f64,
    /// Largest egg speed that counts as held stably, m/s. Default 5 cm/s: still while
    /// the arm holds its pose, but not during the lift itself.
    pub hold_speed_mps: f64,
    /// Once the egg has been this far above its resting height in the hand and off the
    /// table, it counts as lifted (for the `dropped` rule), m. Default 2 cm.
    pub lifted_m: f64,
    /// A lifted egg whose centre comes back within this of its resting height has been
    /// dropped, m. Default 1 cm (lifted 2 cm, then fell at least 1 cm back to the table).
    pub drop_height_m: f64,
    /// Range of the egg centre's x, m (world). Default 0.45–0.60: on the table in front
    /// of the robot, where a top-down grasp from any yaw is reachable.
    pub egg_x_m: [f64; 2],
    /// Range of the egg centre's y, m (world). Default ±0.12.
    pub egg_y_m: [f64; 2],
    /// Ranges of the initial robot state around home. Default [`RobotInit::default`]:
    /// ±2 cm, ±2 cm, ±1.5 cm, ±0.1 rad yaw, ±0.05 rad per hand joint.
    pub robot: RobotInit,
}

impl Default for EggConfig {
    fn default() -> Self {
        Self {
            shell_break_force_n: 35.0,
            strength_scale: 0.25,
            lift_height_m: 0.05,
            hold_secs: 4.0,
            hold_speed_mps: 0.05,
            lifted_m: 0.02,
            drop_height_m: 0.01,
            egg_x_m: [0.45, 0.60],
            egg_y_m: [-0.12, 0.12],
            robot: RobotInit::default(),
        }
    }
}

/// The table top's extent in world x and y, m (assets/scenes/base.xml), less a 3 cm
/// margin for the egg.
const TABLE_X_M: [f64; 2] = [0.28, 0.82];
const TABLE_Y_M: [f64; 2] = [-0.42, 0.42];

fn bad(field: &'static str, value: impl std::fmt::Debug, reason: &str) -> TaskError {
    TaskError::BadSetting {
        field,
        value: format!("{value:?}"),
        reason: reason.to_owned(),
    }
}

fn positive(field: &'static str, v: f64) -> Result<(), TaskError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(bad(field, v, "must be finite and > 0"))
    }
}

fn range_within(field: &'static str, r: [f64; 2], within: [f64; 2]) -> Result<(), TaskError> {
    if r.iter().all(|v| v.is_finite()) && r[0] <= r[1] && r[0] >= within[0] && r[1] <= within[1] {
        Ok(())
    } else {
        Err(bad(
            field,
            r,
            &format!("must be [lo, hi] with lo <= hi inside the table top {within:?} m"),
        ))
    }
}

impl EggConfig {
    /// Checks every setting.
    ///
    /// # Errors
    /// [`TaskError::BadSetting`] naming the first bad field and its value.
    pub fn validate(&self) -> Result<(), TaskError> {
        positive("egg.shell_break_force_n", self.shell_break_force_n)?;
        if !(self.strength_scale > 0.0 && self.strength_scale <= 1.0) {
            return Err(bad(
                "egg.strength_scale",
                self.strength_scale,
                "must be in (0, 1]",
            ));
        }
        positive("egg.lift_height_m", self.lift_height_m)?;
        positive("egg.hold_secs", self.hold_secs)?;
        positive("egg.hold_speed_mps", self.hold_speed_mps)?;
        positive("egg.lifted_m", self.lifted_m)?;
        positive("egg.drop_height_m", self.drop_height_m)?;
        if self.drop_height_m >= self.lifted_m {
            return Err(bad(
                "egg.drop_height_m",
                self.drop_height_m,
                "must be below egg.lifted_m",
            ));
        }
        if self.lifted_m > self.lift_height_m {
            return Err(bad(
                "egg.lifted_m",
                self.lifted_m,
                "must not exceed egg.lift_height_m",
            ));
        }
        range_within("egg.egg_x_m", self.egg_x_m, TABLE_X_M)?;
        range_within("egg.egg_y_m", self.egg_y_m, TABLE_Y_M)?;
        self.robot.validate("egg.robot")
    }

    /// The squeeze at which the egg cracks, N: `shell_break_force_n · strength_scale`.
    pub fn break_force_n(&self) -> f64 {
        self.shell_break_force_n * self.strength_scale
    }

    /// The initial robot state's ranges.
    pub fn robot_init(&self) -> RobotInit {
        self.robot
    }
}
