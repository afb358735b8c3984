//! Build script: checks and links the MuJoCo library unpacked by scripts/setup.sh.
include!("../env/mujoco_link.rs");

fn main() {
    link_mujoco();
}
