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
    /// Friction coefficient of the thread's flanks, μ: the thread resists turning with
    /// `thread_preload_nm + μ · thread_radius_m · |F_axial|` (Coulomb friction on the
    /// flanks under the axial load F_axial the thread carries, updated every physics
    /// step from the last step's solved load).
    ///
    /// Default 0.3, plastic on glass (0.2–0.4). With 8 N of axial load (the most the
    /// demonstrator's grip puts on the thread) it adds 0.05 N·m.
    pub thread_friction_coefficient: f64,
    /// Effective radius of the thread's flanks, m. Default 0.0225: between the neck
    /// (0.022 m) and the lid's wall (0.023 m) of `assets/objects/jar.xml`.
    pub thread_radius_m: f64,
    /// Load-independent part of the thread friction (the seal's preload), N·m: with the
    /// lid's own weight it sets the breakaway torque.
    ///
    /// Default 0.2 N·m, so the lid breaks away at 0.20–0.25 N·m (0–8 N of axial load).
    /// A real jar lid needs 1–3 N·m, but the Allegro cannot give that: with the thread
    /// locked (friction 50 N·m), the demonstrator's grasp-and-twist put at most
    /// 0.83–0.91 N·m on the lid about its axis (seeds 0–2 of run seed 0, the torque of
    /// the hand's contact forces) before the fingers slipped. 0.2 N·m is about a quarter
    /// of that, the margin a grip needs to turn the lid rather than slide round it: at
    /// 0.35 N·m each stroke turns the lid less and 5 of 20 demonstrations ran out of time
    /// (15/20), at 0.2 N·m 20/20 succeed.
    pub thread_preload_nm: f64,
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
            thread_friction_coefficient: 0.3,
            thread_radius_m: 0.0225,
            thread_preload_nm: 0.2,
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

fn non_negative(field: &'static str, v: f64) -> Result<(), TaskError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(bad(field, v, "must be finite and >= 0"))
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
        non_negative(
            "jar_open.thread_friction_coefficient",
            self.thread_friction_coefficient,
        )?;
        positive("jar_open.thread_radius_m", self.thread_radius_m)?;
        non_negative("jar_open.thread_preload_nm", self.thread_preload_nm)?;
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

    /// The thread's resisting torque under an axial load, N·m.
    pub fn thread_friction_nm(&self, axial_load_n: f64) -> f64 {
        self.thread_preload_nm
            + self.thread_friction_coefficient * self.thread_radius_m * axial_load_n.abs()
    }

    /// The thread length, rad.
    pub fn thread_rad(&self) -> f64 {
        self.thread_turns * std::f64::consts::TAU
    }
}
