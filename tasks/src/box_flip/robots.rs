//! The per-robot side of the box flip: one [`FlipRobot`] entry per robot the task runs on,
//! holding everything that differs between hands — the registered task, the robot's root
//! body, the default randomisation ranges, which fingertips press the box (and where), the
//! joints parked out of the way, the fingertip pad offset and the ranges of the
//! demonstrator's hand shapes. The task logic ([`super::BoxFlip`]), the flip geometry
//! ([`super::plan`]) and the demonstrator ([`super::demo`]) read only this table.

use super::config::BoxFlipConfig;
use super::{BOX_FLIP, BOX_FLIP_ALLEGRO};
use crate::task::TaskSpec;

/// A range `[lo, hi)` the demonstrator draws from uniformly.
pub type Range = [f64; 2];

/// How one hand performs the finger-driven pivot (see [`super::demo`]).
#[derive(Debug)]
pub struct FlipHand {
    /// Fingertips that get targets on the box's top face: (index in the robot's fingertip
    /// sites, lateral offset from the box's centre line, m, heading frame). An offset
    /// beyond the box's half-width keeps that finger curling beside the box, clear of it.
    pub press: &'static [(usize, f64)],
    /// Lateral offset of the palm's centre plane from the box's centre line, m (heading
    /// frame; the shapes below are given in that plane).
    pub palm_y_m: f64,
    /// Distance from a fingertip site to the pad surface that touches the face, m: the
    /// fingertip targets sit this far out along the face normal.
    pub pad_offset_m: f64,
    /// Hand joints held at a fixed angle throughout (fingers kept out of the way):
    /// (hand joint index, rad).
    pub parked: &'static [(usize, f64)],
    /// Nominal fingertip in the palm frame at flip angle 0: (below the palm, ahead of it),
    /// m — a range each.
    pub tip_start_m: [Range; 2],
    /// The same at the end of the curl, m.
    pub tip_end_m: [Range; 2],
    /// Flip angle by which the curl is complete, deg.
    pub curl_end_deg: Range,
    /// Palm pitch (fingers down) at the end of the curl, rad.
    pub pitch_end_rad: Range,
    /// Where the palm retreats to after the release: (back, sideways, up) from the pivot,
    /// m, heading frame.
    pub retreat_m: [f64; 3],
    /// How far the commanded flip angle may lead the measured one, deg. The lead is how
    /// far the finger targets are dragged past where the pads stick on the face: it sets
    /// the tangential pull, and past the friction cone it only makes the pads slip off the
    /// near end.
    pub lead_deg: Range,
    /// Flip angle at which the fingers let go, deg (past the 65.6 deg balance angle, from
    /// where the box falls onto its end by itself).
    pub release_deg: Range,
    /// Gain of the grip admittance: palm lift per newton of excess pad force per policy
    /// step, m/N. With K_eff the palm-to-pad stiffness (arm impedance in series with the
    /// finger joints' PD), the force error shrinks by (1 - gain × K_eff) per step, so the
    /// gain must stay below 1 / K_eff or the grip overshoots and lets go.
    pub grip_gain_m_per_n: f64,
}

/// One robot the box flip runs on.
#[derive(Debug)]
pub struct FlipRobot {
    /// The task registered for this robot.
    pub spec: &'static TaskSpec,
    /// The robot's root body (its subtree is "the robot" for the contact rules).
    pub base_body: &'static str,
    /// The default settings of this robot's task.
    pub defaults: fn() -> BoxFlipConfig,
    /// How its hand flips the box.
    pub hand: FlipHand,
}

impl FlipHand {
    /// Puts the parked joints of `hand_qpos` at their angles (joints past its end are
    /// skipped).
    pub fn park(&self, hand_qpos: &mut [f64]) {
        for &(j, q) in self.parked {
            if let Some(v) = hand_qpos.get_mut(j) {
                *v = q;
            }
        }
    }
}

/// UR5e + DG-5F (`box-flip`): index, middle and ring (fingertips 1, 2, 3 of thumb, index,
/// middle, ring, little) press 16 mm apart; the thumb is straight out sideways in the palm
/// plane and the little finger unfolded and nearly straight, so neither reaches below the
/// pressing fingertips. The DG-5F tip sites sit on the pads (offset 0).
pub static UR5E_DG5F: FlipRobot = FlipRobot {
    spec: &BOX_FLIP,
    base_body: "ur5e_base",
    defaults: BoxFlipConfig::default,
    hand: FlipHand {
        press: &[(1, 0.016), (2, 0.0), (3, -0.016)],
        palm_y_m: 0.0,
        pad_offset_m: 0.0,
        parked: &[
            (0, 0.0),
            (1, -0.05),
            (2, 0.0),
            (3, 0.0),
            (16, 0.05),
            (17, 0.0),
            (18, 0.1),
            (19, 0.1),
        ],
        tip_start_m: [[0.07, 0.08], [0.16, 0.17]],
        tip_end_m: [[0.11, 0.12], [0.10, 0.11]],
        curl_end_deg: [65.0, 75.0],
        pitch_end_rad: [0.05, 0.15],
        retreat_m: [-0.16, 0.0, 0.30],
        // Under the 2,000 N/m impedance arm the pads (index, middle, ring) give
        // K_eff ~ 1.4 N/mm (a 4.7 mm lift took 6.5 N off the grip): the former 1 mm/N made
        // the loop gain ~1.4, so the first correction after the 8-17 N landing lifted the
        // pads off the face, and with a 40-50 deg lead (finger targets ~23 mm past the near
        // end) an unloaded curl slid them off it (seeds 5, 16, 35, 38 of 0..40). 0.5 mm/N
        // (loop gain ~0.7) and a 20-25 deg lead keep the pads on the face.
        lead_deg: [20.0, 25.0],
        // Seed 41 reached 69.5 deg (past balance) but not its drawn 68-72 deg release, and
        // the curl, still leading, pushed it back: let go just past balance instead.
        release_deg: [66.5, 68.5],
        grip_gain_m_per_n: 0.0005,
    },
};

/// Panda + Allegro (`box-flip-allegro`): the Allegro's fingers are 28 mm wide (Digit360
/// housings) on a 43.5 mm pitch, so only two fit on the 5 cm face: index and middle
/// (fingertips 0, 1 of index, middle, ring, thumb) press 15 mm either side of the centre
/// line with the palm shifted 22 mm towards the ring side, and the ring finger curls
/// beside the box (target 6.2 cm off the centre line). The thumb is parked at its least
/// opposition and straight: its tip then sits 19 cm out to the index side, 9 cm behind the
/// knuckles and only 3 cm below the palm, far from the box. The Digit360 tip sites sit on
/// the gel capsule's axis, 12 mm inside its surface.
pub static PANDA_ALLEGRO: FlipRobot = FlipRobot {
    spec: &BOX_FLIP_ALLEGRO,
    base_body: "panda_link0",
    defaults: BoxFlipConfig::panda_allegro,
    hand: FlipHand {
        press: &[(0, 0.015), (1, -0.015), (2, -0.062)],
        palm_y_m: -0.022,
        pad_offset_m: 0.012,
        parked: &[(12, 0.263), (13, 0.0), (14, 0.0), (15, 0.0)],
        tip_start_m: [[0.07, 0.08], [0.13, 0.14]],
        tip_end_m: [[0.10, 0.11], [0.09, 0.10]],
        curl_end_deg: [65.0, 75.0],
        pitch_end_rad: [0.05, 0.15],
        retreat_m: [-0.16, 0.0, 0.30],
        // The Allegro keeps the settings tuned with its own (softer) finger PD: the UR5e's
        // 0.5 mm/N and 20-25 deg lead lose 3 more of seeds 0..80 here (76/80 against 79/80).
        lead_deg: [40.0, 50.0],
        release_deg: [68.0, 72.0],
        grip_gain_m_per_n: 0.001,
    },
};
