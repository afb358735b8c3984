//! A damaged dataset is an error naming the array, never a silent partial (zero-filled) read.

#![allow(clippy::unwrap_used)]

mod common;

use std::path::Path;

use cgp_data::Dataset;
use common::write_dataset;

/// Episodes of 3, 5, 7 steps: 15 rows; tactile has 3 rows per chunk, so chunks 0..5.
fn dataset(name: &str) -> std::path::PathBuf {
    write_dataset(name, &[1, 2, 3])
}

fn tactile_chunk(path: &Path, c: u64) -> std::path::PathBuf {
    path.join(format!("data/tactile/c/{c}/0/0/0/0"))
}

fn assert_names(err: &cgp_data::Error, what: &[&str]) {
    let msg = err.to_string();
    for w in what {
        assert!(msg.contains(w), "'{msg}' should name '{w}'");
    }
}

#[test]
fn missing_chunk_fails_open_naming_array_and_chunk() {
    let path = dataset("missing-chunk");
    std::fs::remove_file(tactile_chunk(&path, 3)).unwrap();
    let err = Dataset::open(&path).unwrap_err();
    assert_names(&err, &["data/tactile", "chunk 3"]);
}

#[test]
fn garbage_chunk_fails_read_naming_array_and_chunk() {
    let path = dataset("garbage-chunk");
    std::fs::write(
        tactile_chunk(&path, 3),
        b"this is not compressed data at all",
    )
    .unwrap();
    let ds = Dataset::open(&path).unwrap();
    // Episode 0 (rows 0..3, chunk 0) is intact; episode 2 (rows 8..15) touches chunk 3.
    ds.read_episode(0).unwrap();
    assert_names(
        &ds.read_episode(2).unwrap_err(),
        &["data/tactile", "chunk 3"],
    );
    assert_names(&ds.verify().unwrap_err(), &["data/tactile", "chunk 3"]);
}

#[test]
fn truncated_chunk_fails_read_naming_array_and_chunk() {
    let path = dataset("truncated-chunk");
    let chunk = tactile_chunk(&path, 1);
    let bytes = std::fs::read(&chunk).unwrap();
    std::fs::write(&chunk, &bytes[..bytes.len() / 2]).unwrap();
    let ds = Dataset::open(&path).unwrap();
    assert_names(
        &ds.read_rows("tactile", 0..15).unwrap_err(),
        &["data/tactile", "chunk 1"],
    );
}

#[test]
fn truncated_array_metadata_fails_open_naming_array() {
    let path = dataset("truncated-meta");
    let meta = path.join("data/state/zarr.json");
    let text = std::fs::read_to_string(&meta).unwrap();
    std::fs::write(&meta, &text[..text.len() / 2]).unwrap();
    assert_names(&Dataset::open(&path).unwrap_err(), &["data/state"]);
}

#[test]
fn truncated_episode_ends_fails_open_naming_it() {
    let path = dataset("truncated-ends");
    std::fs::write(path.join("meta/episode_ends/c/0"), b"").unwrap();
    assert_names(
        &Dataset::open(&path).unwrap_err(),
        &["meta/episode_ends", "chunk 0"],
    );
}

#[test]
fn truncated_root_metadata_fails_open() {
    let path = dataset("truncated-root");
    std::fs::write(path.join("zarr.json"), b"{\"zarr_format\": 3, \"node").unwrap();
    let err = Dataset::open(&path).unwrap_err();
    assert!(matches!(err, cgp_data::Error::NotADataset { .. }), "{err}");
}

#[test]
fn inconsistent_lengths_fail_open_naming_array() {
    let path = dataset("inconsistent");
    let meta = path.join("data/time/zarr.json");
    let mut json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&meta).unwrap()).unwrap();
    json["shape"] = serde_json::json!([12]);
    std::fs::write(&meta, serde_json::to_vec(&json).unwrap()).unwrap();
    assert_names(
        &Dataset::open(&path).unwrap_err(),
        &["data/time", "12 rows", "15"],
    );
}

#[test]
fn missing_array_fails_open_naming_it() {
    let path = dataset("missing-array");
    std::fs::remove_dir_all(path.join("data/target")).unwrap();
    assert_names(&Dataset::open(&path).unwrap_err(), &["data/target"]);
}

#[test]
fn decreasing_episode_ends_fail_open() {
    let path = dataset("decreasing");
    // Replace the ends chunk with that of a one-episode dataset: it holds [3, 0, 0, ...]
    // (the rest is fill), so for the 3 committed episodes the ends read [3, 0, 0].
    let other = write_dataset("decreasing-src", &[1]);
    let ends = other.join("meta/episode_ends/c/0");
    std::fs::copy(&ends, path.join("meta/episode_ends/c/0")).unwrap();
    assert_names(
        &Dataset::open(&path).unwrap_err(),
        &["meta/episode_ends", "episode 1"],
    );
}
