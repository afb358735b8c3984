//! The robot registry: one table of every robot cgp models, with the MJCF files, the
//! joint/site names the code resolves, and the sensing each one carries.

use serde::Serialize;

use crate::control::ControlConfig;
use crate::spaces::Layout;

/// The kind of tactile sensing a robot carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TactileKind {
    /// A whole-hand array of force taxels (normal, shear-x, shear-y per taxel, N).
    TaxelArray,
    /// Four Digit360 fingertip RGB tactile images.
    Digit360,
}

/// A robot: an arm with a hand, as described by its MJCF files.
#[derive(Debug)]
pub struct RobotSpec {
    /// Registry name, e.g. `ur5e_dg5f`.
    pub name: &'static str,
    /// The arm's product name.
    pub arm: &'static str,
    /// The hand's product name.
    pub hand: &'static str,
    /// The robot-only MJCF, relative to the assets folder.
    pub robot_file: &'static str,
    /// The base scene (table, lights, cameras, robot), relative to the assets folder.
    pub scene_file: &'static str,
    /// Arm joints, base to flange (also the order of the arm actuators).
    pub arm_joints: &'static [&'static str],
    /// Hand joints, in the order of the hand block of x_t and a_t.
    pub hand_joints: &'static [&'static str],
    /// The site whose pose the arm controller tracks (the hand's palm frame).
    pub ee_site: &'static str,
    /// Fingertip sites, used by the fingertip IK and the drift checks.
    pub fingertip_sites: &'static [&'static str],
    /// The `<custom><numeric>` holding the home joint configuration (arm then hand).
    pub home_numeric: &'static str,
    /// The camera mounted on the hand.
    pub wrist_camera: &'static str,
    /// Tactile sensing kind.
    pub tactile_kind: TactileKind,
    /// Shape of one tactile observation u_t.
    pub tactile_shape: &'static [usize],
    /// The default controller configuration.
    pub default_control: fn() -> ControlConfig,
}

impl RobotSpec {
    /// Number of hand joints n_h.
    pub fn n_hand(&self) -> usize {
        self.hand_joints.len()
    }

    /// The layout of x_t.
    pub fn state_layout(&self) -> Layout {
        Layout::state(self.n_hand())
    }

    /// The layout of a_t.
    pub fn target_layout(&self) -> Layout {
        Layout::target(self.n_hand())
    }

    /// A serialisable summary for `cgp robots --json`.
    pub fn summary(&self) -> RobotSummary {
        RobotSummary {
            name: self.name,
            arm: self.arm,
            hand: self.hand,
            arm_joints: self.arm_joints.len(),
            hand_joints: self.n_hand(),
            state_dim: self.state_layout().dim(),
            action_dim: self.target_layout().dim(),
            tactile_kind: self.tactile_kind,
            tactile_shape: self.tactile_shape.to_vec(),
            scene_file: self.scene_file,
        }
    }
}

/// What `cgp robots` reports about a robot.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct RobotSummary {
    /// Registry name.
    pub name: &'static str,
    /// The arm.
    pub arm: &'static str,
    /// The hand.
    pub hand: &'static str,
    /// Number of arm joints.
    pub arm_joints: usize,
    /// Number of hand joints.
    pub hand_joints: usize,
    /// Dimension of x_t.
    pub state_dim: usize,
    /// Dimension of a_t.
    pub action_dim: usize,
    /// Tactile sensing kind.
    pub tactile_kind: TactileKind,
    /// Shape of u_t.
    pub tactile_shape: Vec<usize>,
    /// The base scene MJCF, relative to the assets folder.
    pub scene_file: &'static str,
}

const DG5F_JOINTS: [&str; 20] = [
    "rj_dg_1_1",
    "rj_dg_1_2",
    "rj_dg_1_3",
    "rj_dg_1_4",
    "rj_dg_2_1",
    "rj_dg_2_2",
    "rj_dg_2_3",
    "rj_dg_2_4",
    "rj_dg_3_1",
    "rj_dg_3_2",
    "rj_dg_3_3",
    "rj_dg_3_4",
    "rj_dg_4_1",
    "rj_dg_4_2",
    "rj_dg_4_3",
    "rj_dg_4_4",
    "rj_dg_5_1",
    "rj_dg_5_2",
    "rj_dg_5_3",
    "rj_dg_5_4",
];

const ALLEGRO_JOINTS: [&str; 16] = [
    "allegro_index_j0",
    "allegro_index_j1",
    "allegro_index_j2",
    "allegro_index_j3",
    "allegro_middle_j0",
    "allegro_middle_j1",
    "allegro_middle_j2",
    "allegro_middle_j3",
    "allegro_ring_j0",
    "allegro_ring_j1",
    "allegro_ring_j2",
    "allegro_ring_j3",
    "allegro_thumb_j0",
    "allegro_thumb_j1",
    "allegro_thumb_j2",
    "allegro_thumb_j3",
];

/// Every robot, in registry order.
pub static ROBOTS: [RobotSpec; 2] = [
    RobotSpec {
        name: "ur5e_dg5f",
        arm: "Universal Robots UR5e",
        hand: "Tesollo DG-5F (right)",
        robot_file: "robots/ur5e_dg5f.xml",
        scene_file: "scenes/ur5e_dg5f.xml",
        arm_joints: &[
            "shoulder_pan",
            "shoulder_lift",
            "elbow",
            "wrist_1",
            "wrist_2",
            "wrist_3",
        ],
        hand_joints: &DG5F_JOINTS,
        ee_site: "ee",
        fingertip_sites: &[
            "tip_thumb",
            "tip_index",
            "tip_middle",
            "tip_ring",
            "tip_little",
        ],
        home_numeric: "ur5e_dg5f_home",
        wrist_camera: "wristview",
        tactile_kind: TactileKind::TaxelArray,
        tactile_shape: &[748, 3],
        default_control: ControlConfig::ur5e_dg5f,
    },
    RobotSpec {
        name: "panda_allegro",
        arm: "Franka Emika Panda",
        hand: "Wonik Allegro V4 (right) + 4 Digit360",
        robot_file: "robots/panda_allegro.xml",
        scene_file: "scenes/panda_allegro.xml",
        arm_joints: &[
            "panda_joint1",
            "panda_joint2",
            "panda_joint3",
            "panda_joint4",
            "panda_joint5",
            "panda_joint6",
            "panda_joint7",
        ],
        hand_joints: &ALLEGRO_JOINTS,
        ee_site: "ee",
        fingertip_sites: &["tip_index", "tip_middle", "tip_ring", "tip_thumb"],
        home_numeric: "panda_allegro_home",
        wrist_camera: "wristview",
        tactile_kind: TactileKind::Digit360,
        tactile_shape: &[4, 72, 72, 3],
        default_control: ControlConfig::panda_allegro,
    },
];

/// An unknown robot name; the message lists the available ones.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown robot {name:?}; available robots: {}", available.join(", "))]
pub struct UnknownRobot {
    /// The name asked for.
    pub name: String,
    /// Every registered name.
    pub available: Vec<&'static str>,
}

/// Looks a robot up by name.
///
/// # Errors
/// [`UnknownRobot`] listing the available names.
pub fn robot_spec(name: &str) -> Result<&'static RobotSpec, UnknownRobot> {
    ROBOTS
        .iter()
        .find(|r| r.name == name)
        .ok_or_else(|| UnknownRobot {
            name: name.to_owned(),
            available: ROBOTS.iter().map(|r| r.name).collect(),
        })
}

/// The assets folder: `CGP_ASSETS_DIR` if set, else the repository's `assets/`.
pub fn assets_dir() -> std::path::PathBuf {
    std::env::var_os("CGP_ASSETS_DIR")
        .filter(|d| !d.is_empty())
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| {
            std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("..")
                .join("assets")
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summaries_have_the_paper_dimensions() {
        let ur = robot_spec("ur5e_dg5f").expect("registered").summary();
        assert_eq!((ur.hand_joints, ur.state_dim, ur.action_dim), (20, 27, 29));
        let panda = robot_spec("panda_allegro").expect("registered").summary();
        assert_eq!(
            (panda.hand_joints, panda.state_dim, panda.action_dim),
            (16, 23, 25)
        );
    }

    #[test]
    fn unknown_robot_lists_the_available_ones() {
        let err = robot_spec("ur10").expect_err("not registered");
        assert_eq!(
            err.to_string(),
            "unknown robot \"ur10\"; available robots: ur5e_dg5f, panda_allegro"
        );
    }
}
