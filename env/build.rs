//! Build script: checks and links the MuJoCo library unpacked by scripts/setup.sh.
include!("mujoco_link.rs");

fn main() {
    link_mujoco();
}
