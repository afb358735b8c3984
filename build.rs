//! Build script: checks and links the MuJoCo library unpacked by scripts/setup.sh, and
//! records the git commit being built (`CGP_GIT_COMMIT`, for `provenance.json`).
include!("env/mujoco_link.rs");

fn main() {
    link_mujoco();
    git_commit();
}

/// Sets `CGP_GIT_COMMIT` to the checkout's short HEAD commit, with `-dirty` when tracked
/// files differ from it, `unknown` without git. Reruns when HEAD moves (the HEAD file, the
/// branch it names, the packed refs) and when the sources change (a change that rebuilds
/// the binary anyway), so the flag stays true.
fn git_commit() {
    let root = std::path::PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap_or_default());
    let git = root.join(".git");
    let commit = std::process::Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .current_dir(&root)
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_owned())
        .filter(|c| !c.is_empty())
        .unwrap_or_else(|| "unknown".to_owned());
    let dirty = commit != "unknown"
        && std::process::Command::new("git")
            .args(["status", "--porcelain", "--untracked-files=no"])
            .current_dir(&root)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .is_some_and(|o| !o.stdout.is_empty());
    let commit = if dirty {
        format!("{commit}-dirty")
    } else {
        commit
    };
    println!("cargo::rustc-env=CGP_GIT_COMMIT={commit}");
    println!("cargo::rerun-if-changed=build.rs");
    for dir in [
        "src",
        "env/src",
        "tasks/src",
        "policy/src",
        "data/src",
        "policy/profiles",
        "assets",
        "Cargo.toml",
        "Cargo.lock",
    ] {
        if root.join(dir).exists() {
            println!("cargo::rerun-if-changed={}", root.join(dir).display());
        }
    }
    let head = git.join("HEAD");
    if head.is_file() {
        println!("cargo::rerun-if-changed={}", head.display());
        if let Ok(text) = std::fs::read_to_string(&head)
            && let Some(branch) = text.trim().strip_prefix("ref: ")
        {
            let r = git.join(branch);
            if r.is_file() {
                println!("cargo::rerun-if-changed={}", r.display());
            }
        }
        let packed = git.join("packed-refs");
        if packed.is_file() {
            println!("cargo::rerun-if-changed={}", packed.display());
        }
    }
}
