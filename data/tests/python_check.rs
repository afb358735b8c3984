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

/// Both codecs round-trip, each is named in the arrays' metadata, and Python zarr 3 reads
/// both: a dataset written with gzip (the default before zstd) still opens.
#[test]
fn gzip_and_zstd_datasets_read_back_equal_in_rust_and_python() {
    for (name, codec, id) in [
        ("codec-gzip", cgp_data::ChunkCodec::Gzip(3), "\"gzip\""),
        ("codec-zstd", cgp_data::ChunkCodec::Zstd(3), "\"zstd\""),
    ] {
        let path = common::tmp(name);
        let mut w = cgp_data::DatasetWriter::create_with_codec(
            &path,
            common::schema(),
            common::attrs(),
            codec,
        )
        .unwrap();
        let episodes = [common::episode(1, 4), common::episode(2, 6)];
        for e in &episodes {
            w.append_episode(e).unwrap();
        }
        drop(w);
        let meta = std::fs::read_to_string(path.join("data/tactile/zarr.json")).unwrap();
        assert!(meta.contains(id), "{name}: {meta}");
        let ds = cgp_data::Dataset::open(&path).unwrap();
        for (k, e) in episodes.iter().enumerate() {
            assert_eq!(&ds.read_episode(k).unwrap(), e, "{name} episode {k}");
        }
        if python_has_zarr() {
            let out = run_check(&path);
            assert!(
                out.status.success(),
                "{name}: {}",
                String::from_utf8_lossy(&out.stdout)
            );
        }
    }
}
