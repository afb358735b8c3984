//! [`JarOpenConfig`]: the jar-open task's settings (thread length, success and failure
//! rules, randomisation ranges), with the reasoning behind every default.

use serde::{Deserialize, Serialize};

use crate::robot_init::RobotInit;
use crate::task::TaskError;

/// Settings of the `jar-open` task. The registry's task uses [`JarOpenConfig::default`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct JarOpenConfig {
    /// Length of the thread, turns: the lid comes free once it has been unscrewed this far.
    ///
    /// Default 1.0 turn (3 mm of rise at the object's 3 mm pitch), the short end of a real
    /// jar's 1–1.5 turns: the Panda can yaw the palm-down hand by about 2 rad over the jar,
    /// so one turn takes three or four grasp–twist–release–rotate-back strokes (the lid
    /// comes free after 12–19 s, the episode ends after 13–21 s with the 25 s limit);
    /// 1.5 turns would need five or six strokes and a limit over 30 s.
    pub thread_turns: f64,
    /// An unscrewed lid whose origin is this far below the jar's rim, and which no hand
    /// body touches, has fallen off the jar (success), m.
    ///
    /// Default 3 cm: the lid's band reaches 2.4 cm below its origin, so a lid resting on
    /// the rim, tilted on it, or held just over it is well above this; a lid lying on the
    /// table beside the jar is 8 cm below the rim.
    pub fallen_below_rim_m: f64,
    /// Once unscrewed, a lid that has been this far above its height at disengagement and
    /// clear of the jar counts as lifted away (for the `dropped_back` rule), m. Default 2 cm.
    pub lifted_m: f64,
    /// A lifted lid that comes to rest on the jar again (touching it, no hand body touching
    /// the lid, slower than [`JarOpenConfig::rest_speed_mps`]) for this long has been
    /// dropped back (failure `dropped_back`), s. Default 0.4 s (two policy steps).
    pub rest_secs: f64,
    /// Largest lid speed that counts as at rest, m/s. Default 3 cm/s.
    pub rest_speed_mps: f64,
    /// Range of the jar's bottom centre x, m (world). Default 0.50–0.60: in front of the
    /// Panda's home, where the palm-down hand can be yawed through its twist stroke.
    pub jar_x_m: [f64; 2],
    /// Range of the jar's y, m (world). Default 0.02–0.18 (the Panda's home is at y 0.2;
    /// nearer the centre line the arm loses yaw range, see assets/robots/README.md).
    pub jar_y_m: [f64; 2],
    /// Ranges of the initial robot state around home. Default [`RobotInit::default`]:
    /// ±2 cm, ±2 cm, ±1.5 cm, ±0.1 rad yaw, ±0.05 rad per hand joint.
    pub robot: RobotInit,
}

impl Default for JarOpenConfig {
    fn default() -> Self {
        Self {
            thread_turns: 1.0,
            fallen_below_rim_m: 0.03,
            lifted_m: 0.02,
            rest_secs: 0.4,
            rest_speed_mps: 0.03,
            jar_x_m: [0.50, 0.60],
            jar_y_m: [0.02, 0.18],
            robot: RobotInit::default(),
        }
    }
}

/// The table top's extent in world x and y, m (assets/scenes/base.xml), less a 5 cm margin
/// for the jar.
const TABLE_X_M: [f64; 2] = [0.30, 0.80];
const TABLE_Y_M: [f64; 2] = [-0.40, 0.40];
/// The follower's hinge range ends at 20 rad (the object file): the thread must end before.
const MAX_THREAD_TURNS: f64 = 3.0;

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
            &format!("must be [lo, hi] with lo <= hi inside {within:?} m"),
        ))
    }
}

impl JarOpenConfig {
    /// Checks every setting.
    ///
    /// # Errors
    /// [`TaskError::BadSetting`] naming the first bad field and its value.
    pub fn validate(&self) -> Result<(), TaskError> {
        positive("jar_open.thread_turns", self.thread_turns)?;
        if self.thread_turns > MAX_THREAD_TURNS {
            return Err(bad(
                "jar_open.thread_turns",
                self.thread_turns,
                "must be at most 3 turns (the thread follower's hinge range is 20 rad)",
            ));
        }
        positive("jar_open.fallen_below_rim_m", self.fallen_below_rim_m)?;
        positive("jar_open.lifted_m", self.lifted_m)?;
        positive("jar_open.rest_secs", self.rest_secs)?;
        positive("jar_open.rest_speed_mps", self.rest_speed_mps)?;
        range_within("jar_open.jar_x_m", self.jar_x_m, TABLE_X_M)?;
        range_within("jar_open.jar_y_m", self.jar_y_m, TABLE_Y_M)?;
        self.robot.validate("jar_open.robot")
    }

    /// The initial robot state's ranges.
    pub fn robot_init(&self) -> RobotInit {
        self.robot
    }

    /// The thread length, rad.
    pub fn thread_rad(&self) -> f64 {
        self.thread_turns * std::f64::consts::TAU
    }
}
