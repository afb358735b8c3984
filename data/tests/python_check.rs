//! Python zarr 3 reads what this crate writes: runs `scripts/check_dataset.py` on a fresh
//! dataset (skipped, with a note, when `python3 -c "import zarr"` fails).

#![allow(clippy::unwrap_used)]

mod common;

use std::process::Command;

/// The repo-local packages that scripts/setup.sh installs for the check scripts.
const PYDEPS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../.pydeps");

fn python_has_zarr() -> bool {
    Command::new("python3")
        .env("PYTHONPATH", PYDEPS)
        .args([
            "-c",
            "import zarr, sys; sys.exit(0 if int(zarr.__version__.split('.')[0]) >= 3 else 1)",
        ])
        .output()
        .is_ok_and(|o| o.status.success())
}

fn run_check(path: &std::path::Path) -> std::process::Output {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../scripts/check_dataset.py");
    Command::new("python3")
        .arg(script)
        .arg(path)
        .output()
        .unwrap()
}

#[test]
fn python_zarr_reads_the_dataset() {
    if !python_has_zarr() {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must run this check: scripts/setup.sh installs zarr into .pydeps"
        );
        eprintln!("skipped: python3 with zarr>=3 not found (pip install 'zarr>=3,<4')");
        return;
    }
    let path = common::write_dataset("python", &[1, 2, 3]);
    let out = run_check(&path);
    let stdout = String::from_utf8_lossy(&out.stdout);
    println!("{stdout}{}", String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "check_dataset.py failed");
    assert!(stdout.contains("task: pick_cube  robot: allegro"));
    assert!(
        stdout.contains("data/tactile: shape=(15, 4, 6, 6, 3) dtype=uint8 chunks=(3, 4, 6, 6, 3)")
    );
    assert!(stdout.contains("episodes: 3  steps: 15  length min/mean/max: 3/5.0/7"));

    // And it flags a missing chunk, which zarr alone would read as zeros.
    std::fs::remove_file(path.join("data/tactile/c/2/0/0/0/0")).unwrap();
    let out = run_check(&path);
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stdout).contains("data/tactile: missing chunk file(s) [2]")
    );
}
