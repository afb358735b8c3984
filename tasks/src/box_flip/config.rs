//! The settings of the box flip ([`BoxFlipConfig`]), shared by every robot: the success
//! and failure thresholds are the same for all, the randomisation ranges are each robot's
//! own (its defaults come from its [`super::FlipRobot`] entry).

use serde::{Deserialize, Serialize};

use super::BOX_HALF_WIDTH_M;
use crate::task::TaskError;

/// Longest `hold_secs` accepted, s (the episode limits are 10 to 12 s).
const MAX_HOLD_SECS: f64 = 5.0;

/// The settings of [`super::BoxFlip`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoxFlipConfig {
    /// Largest tilt of the long axis from vertical that counts as upright, deg (15: the
    /// issue's rule; a free-standing box rests at ~0 deg).
    pub upright_tilt_deg: f64,
    /// Tilt past which a box that has been upright counts as toppled, deg (45: beyond its
    /// 24.4 deg tipping angle, so it cannot come back by itself, and well short of lying).
    pub topple_tilt_deg: f64,
    /// How long it must stand on its own, s (2: the issue).
    pub hold_secs: f64,
    /// Largest gap between the standing box's centre height and half its length above the
    /// table that still counts as resting on the table, m (0.01: a few mm of contact
    /// penetration and rocking, but not lifted).
    pub rest_tolerance_m: f64,
    /// Box centre this far below the table top counts as dropped, m (0.03: the box's centre
    /// is at least 2.5 cm above the top while on it).
    pub drop_below_table_m: f64,
    /// Box centre x range, m (world; the table spans 0.25..0.85). The hand hooks the near
    /// end from behind, so the box sits ahead of the home palm.
    pub box_x_m: [f64; 2],
    /// Box centre y range, m (world; the table spans -0.45..0.45).
    pub box_y_m: [f64; 2],
    /// Largest yaw of the long axis from world x, rad (either end forward as well).
    pub box_yaw_rad: f64,
    /// The robot's initial-state ranges around home.
    pub robot_init: RobotInitConfig,
}

/// Serializable ranges of the initial robot state (see [`crate::robot_init::RobotInit`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RobotInitConfig {
    /// Largest end-effector offset per axis, m.
    pub pos_m: [f64; 3],
    /// Largest yaw offset, rad.
    pub yaw_rad: f64,
    /// Largest hand-joint offset, rad.
    pub hand_rad: f64,
}

impl Default for BoxFlipConfig {
    /// The UR5e + DG-5F settings (`box-flip`): the box 9..17 cm ahead of the home palm
    /// (x = 0.45), +-8 cm either side of it, yawed up to +-0.6 rad.
    fn default() -> Self {
        Self {
            upright_tilt_deg: 15.0,
            topple_tilt_deg: 45.0,
            hold_secs: 2.0,
            rest_tolerance_m: 0.01,
            drop_below_table_m: 0.03,
            box_x_m: [0.54, 0.62],
            box_y_m: [-0.08, 0.08],
            box_yaw_rad: 0.6,
            robot_init: RobotInitConfig {
                pos_m: [0.03, 0.03, 0.02],
                yaw_rad: 0.15,
                hand_rad: 0.05,
            },
        }
    }
}

impl BoxFlipConfig {
    /// The Panda + Allegro settings (`box-flip-allegro`): the same rules; the box ahead of
    /// the Panda's home palm at (0.50, 0.20) — centre x 0.62..0.68 m (the palm then works at
    /// x >= 0.43, clear of the cramped region near the Panda's base), y 0.12..0.28 m
    /// around the home palm's y, yawed up to +-0.5 rad; the robot start +-3 cm, +-2 cm in z,
    /// +-0.15 rad yaw, hand joints +-0.05 rad.
    pub fn panda_allegro() -> Self {
        Self {
            box_x_m: [0.62, 0.68],
            box_y_m: [0.12, 0.28],
            box_yaw_rad: 0.5,
            ..Self::default()
        }
    }
}

fn bad(field: &'static str, value: impl std::fmt::Debug, reason: &str) -> TaskError {
    TaskError::BadSetting {
        field,
        value: format!("{value:?}"),
        reason: reason.to_owned(),
    }
}

fn check_range(field: &'static str, r: [f64; 2], lo: f64, hi: f64) -> Result<(), TaskError> {
    if !(r[0].is_finite() && r[1].is_finite() && r[0] <= r[1] && r[0] >= lo && r[1] <= hi) {
        return Err(bad(
            field,
            r,
            &format!("must be an ordered range within [{lo}, {hi}]"),
        ));
    }
    Ok(())
}

fn check_max(field: &'static str, value: f64, hi: f64) -> Result<(), TaskError> {
    if !(0.0..=hi).contains(&value) {
        return Err(bad(field, value, &format!("must be in [0, {hi}]")));
    }
    Ok(())
}

impl BoxFlipConfig {
    /// Checks every setting (the hold time against the episode limit is checked when the
    /// task is bound).
    ///
    /// # Errors
    /// [`TaskError::BadSetting`] naming the first bad field.
    pub fn validate(&self) -> Result<(), TaskError> {
        let up = self.upright_tilt_deg;
        if !(up > 0.0 && up < 45.0) {
            return Err(bad("box_flip.upright_tilt_deg", up, "must be in (0, 45)"));
        }
        let top = self.topple_tilt_deg;
        if !(top > up && top < 90.0) {
            return Err(bad(
                "box_flip.topple_tilt_deg",
                top,
                "must be in (upright_tilt_deg, 90)",
            ));
        }
        if !(self.hold_secs > 0.0 && self.hold_secs <= MAX_HOLD_SECS) {
            return Err(bad(
                "box_flip.hold_secs",
                self.hold_secs,
                &format!("must be in (0, {MAX_HOLD_SECS}]"),
            ));
        }
        if !(self.rest_tolerance_m > 0.0 && self.rest_tolerance_m < BOX_HALF_WIDTH_M) {
            return Err(bad(
                "box_flip.rest_tolerance_m",
                self.rest_tolerance_m,
                &format!("must be in (0, {BOX_HALF_WIDTH_M})"),
            ));
        }
        if !(self.drop_below_table_m >= 0.0 && self.drop_below_table_m < 0.5) {
            return Err(bad(
                "box_flip.drop_below_table_m",
                self.drop_below_table_m,
                "must be in [0, 0.5)",
            ));
        }
        // within the table top, the box's half-length plus a margin from its edges
        check_range("box_flip.box_x_m", self.box_x_m, 0.33, 0.77)?;
        check_range("box_flip.box_y_m", self.box_y_m, -0.37, 0.37)?;
        check_max(
            "box_flip.box_yaw_rad",
            self.box_yaw_rad,
            std::f64::consts::FRAC_PI_2,
        )?;
        let r = &self.robot_init;
        if !r.pos_m.iter().all(|v| (0.0..=0.05).contains(v)) {
            return Err(bad(
                "box_flip.robot_init.pos_m",
                r.pos_m,
                "each must be in [0, 0.05]",
            ));
        }
        check_max("box_flip.robot_init.yaw_rad", r.yaw_rad, 0.3)?;
        check_max("box_flip.robot_init.hand_rad", r.hand_rad, 0.1)
    }

    /// Checks the hold time against the episode limit `episode_secs`.
    ///
    /// # Errors
    /// [`TaskError::BadSetting`] naming `box_flip.hold_secs`.
    pub fn validate_for_episode(&self, episode_secs: f64) -> Result<(), TaskError> {
        self.validate()?;
        if self.hold_secs >= episode_secs {
            return Err(bad(
                "box_flip.hold_secs",
                self.hold_secs,
                &format!("must be shorter than the episode limit ({episode_secs} s)"),
            ));
        }
        Ok(())
    }
}
