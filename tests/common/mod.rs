//! Helpers shared by the end-to-end tests: run the `cgp` binary, make a scratch folder.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Runs `cgp` with `args`; returns whether it succeeded and stdout + stderr.
pub fn cgp(args: &[&str]) -> (bool, String) {
    let output = Command::new(env!("CARGO_BIN_EXE_cgp"))
        .args(args)
        .output()
        .expect("cgp runs");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
    (output.status.success(), text)
}

/// Runs `cgp` with `args`, which must succeed, and parses its stdout as one JSON value
/// (what `--json` promises: the progress lines go to stderr).
#[allow(dead_code)]
pub fn cgp_json(args: &[&str]) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_cgp"))
        .args(args)
        .output()
        .expect("cgp runs");
    assert!(
        out.status.success(),
        "cgp {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "cgp {}: stdout is not one JSON value ({e}):\n{}",
            args.join(" "),
            String::from_utf8_lossy(&out.stdout)
        )
    })
}

/// An empty folder `cgp-<suite>-<name>-<pid>` in the temp dir.
pub fn scratch(suite: &str, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("cgp-{suite}-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

/// The cpu profile shrunk to seconds: tiny widths, 24 × 32 images, lr 1e-3, then `edit`.
#[allow(dead_code)]
pub fn tiny_profile(dir: &Path, edit: impl Fn(String) -> String) -> PathBuf {
    let mut t = cgp_policy::profile::CPU_TOML.replace("name = \"cpu\"", "name = \"tiny\"");
    for (from, to) in [
        ("down_dims = [64, 128, 256]", "down_dims = [32, 64]"),
        ("step_embed_dim = 64", "step_embed_dim = 32"),
        (
            "widths = [16, 32, 64, 128]\nblocks_per_stage",
            "widths = [16, 16, 16, 16]\nblocks_per_stage",
        ),
        ("num_keypoints = 32", "num_keypoints = 8"),
        ("image_size = [90, 160]", "image_size = [24, 32]"),
        ("downsample = 2", "downsample = 1"),
        ("crop_size = [40, 72]", "crop_size = [22, 29]"),
        ("widths = [16, 32, 64]", "widths = [16, 16]"),
        ("mlp_widths = [256, 256]", "mlp_widths = [64]"),
        ("batch_size = 64", "batch_size = 32"),
        ("warmup_steps = 100", "warmup_steps = 10"),
        ("vae_steps = 600", "vae_steps = 150"),
        ("mapping_steps = 600", "mapping_steps = 150"),
        ("diffusion_steps = 1500", "diffusion_steps = 400"),
        ("checkpoint_every = 250", "checkpoint_every = 100"),
        ("val_ratio = 0.02", "val_ratio = 0.0"),
        ("lr = 3e-4", "lr = 1e-3"),
    ] {
        assert!(t.contains(from), "the cpu profile no longer has {from:?}");
        t = t.replace(from, to);
    }
    let path = dir.join("tiny.toml");
    std::fs::write(&path, edit(t)).expect("profile written");
    path
}

/// A path as a command-line argument.
#[allow(dead_code)]
pub fn arg(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// Collects `episodes` demos of `task` with 24 × 32 cameras (seed 0) into `out`.
#[allow(dead_code)]
pub fn collect_tiny(task: &str, episodes: usize, out: &Path) {
    let episodes = episodes.to_string();
    let (ok, text) = cgp(&[
        "collect",
        "--task",
        task,
        "--episodes",
        &episodes,
        "--out",
        arg(out),
        "--seed",
        "0",
        "--workers",
        "2",
        "--camera-height",
        "24",
        "--camera-width",
        "32",
        "--quiet",
    ]);
    assert!(ok, "{text}");
}

/// Every file under `root` by relative path, with its bytes.
#[allow(dead_code)]
pub fn files(root: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![root.to_owned()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).expect("readable") {
            let path = entry.expect("entry").path();
            if path.is_dir() {
                stack.push(path);
            } else {
                let rel = path.strip_prefix(root).expect("under root").to_owned();
                out.insert(rel, std::fs::read(&path).expect("readable"));
            }
        }
    }
    out
}

/// A small seeded generator for the kill instants.
#[allow(dead_code)]
pub fn lcg(state: &mut u64) -> u64 {
    *state = state
        .wrapping_mul(6_364_136_223_846_793_005)
        .wrapping_add(1_442_695_040_888_963_407);
    *state >> 33
}

/// Starts `command` with its output discarded, waits `wait`, and kills it with SIGKILL
/// unless it has ended by then; whether it was killed.
#[allow(dead_code)]
pub fn killed_after(command: &mut Command, wait: std::time::Duration) -> bool {
    let mut child = command
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("cgp runs");
    std::thread::sleep(wait);
    if child.try_wait().expect("status").is_some() {
        return false;
    }
    child.kill().expect("killed"); // SIGKILL
    child.wait().expect("reaped");
    true
}

/// The keys whose contents differ between two file maps (or that only one has).
#[allow(dead_code)]
pub fn differing<'a>(
    want: &'a BTreeMap<PathBuf, Vec<u8>>,
    got: &'a BTreeMap<PathBuf, Vec<u8>>,
) -> Vec<&'a PathBuf> {
    want.keys()
        .chain(got.keys())
        .filter(|k| want.get(*k) != got.get(*k))
        .collect()
}

/// Copies the folder `from` to `to`, recursively.
#[allow(dead_code)]
pub fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("dir");
    for entry in std::fs::read_dir(from).expect("dir") {
        let path = entry.expect("entry").path();
        let dst = to.join(path.file_name().expect("name"));
        if path.is_dir() {
            copy_dir(&path, &dst);
        } else {
            std::fs::copy(&path, &dst).expect("copies");
        }
    }
}
