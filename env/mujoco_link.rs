// Shared by the build scripts of every workspace package that links MuJoCo
// (`include!`d, so the logic lives in one place).
//
// It checks that scripts/setup.sh has unpacked MuJoCo, adds the library folder to the
// link search path, and bakes it in as an rpath so binaries run without LD_LIBRARY_PATH.

/// The MuJoCo release this workspace is pinned to (mujoco-rs 7.0.0+mj-3.17.0).
const MUJOCO_VERSION: &str = "3.17.0";

fn link_mujoco() {
    println!("cargo::rerun-if-env-changed=CGP_MUJOCO_DIR");
    let manifest_dir = std::path::PathBuf::from(
        std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_default(),
    );
    // .cargo/config.toml sets CGP_MUJOCO_DIR; fall back to the workspace default.
    let mujoco_dir = std::env::var_os("CGP_MUJOCO_DIR")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| workspace_root(&manifest_dir).join(".mujoco"));
    let lib_dir = mujoco_dir.join("lib");
    let lib = lib_dir.join(format!("libmujoco.so.{MUJOCO_VERSION}"));
    println!("cargo::rerun-if-changed={}", lib.display());
    if !lib.is_file() {
        eprintln!(
            "\nerror: MuJoCo {MUJOCO_VERSION} is not installed: {} does not exist.\n\
             Run `scripts/setup.sh` from the repository root, then build again.\n",
            lib.display()
        );
        std::process::exit(1);
    }
    println!("cargo::rustc-link-search=native={}", lib_dir.display());
    println!("cargo::rustc-link-arg=-Wl,-rpath,{}", lib_dir.display());
    println!("cargo::rustc-env=CGP_MUJOCO_LIB_DIR={}", lib_dir.display());
    println!("cargo::rustc-env=CGP_MUJOCO_VERSION={MUJOCO_VERSION}");
}

/// The folder holding the workspace's Cargo.toml (the first ancestor with `.cargo/`).
fn workspace_root(manifest_dir: &std::path::Path) -> std::path::PathBuf {
    manifest_dir
        .ancestors()
        .find(|dir| dir.join(".cargo").is_dir())
        .unwrap_or(manifest_dir)
        .to_path_buf()
}
