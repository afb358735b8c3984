//! Shared test fixtures: a mixed-dtype schema, deterministic episodes and temp paths.

#![allow(dead_code, clippy::unwrap_used)]

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

use cgp_data::{ArrayData, ArraySpec, DType, DatasetSchema, Episode};

/// A fresh path under the temp dir (not created), unique per process and call.
pub fn tmp(name: &str) -> PathBuf {
    static N: AtomicUsize = AtomicUsize::new(0);
    let n = N.fetch_add(1, Ordering::Relaxed);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    let path = std::env::temp_dir().join(format!(
        "cgp-data-{name}-{}-{n}-{nanos}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&path);
    path
}

/// state f32 [27], target f32 [29], tactile u8 [4,6,6,3], time f64 []; meta seed u64, attempt i64.
/// Small chunk sizes so that episodes straddle chunk boundaries.
pub fn schema() -> DatasetSchema {
    DatasetSchema {
        data: vec![
            ArraySpec::new(cgp_data::STATE, DType::F32, &[27]).with_chunk_steps(4),
            ArraySpec::new(cgp_data::TARGET, DType::F32, &[29]).with_chunk_steps(4),
            ArraySpec::new(cgp_data::TACTILE, DType::U8, &[4, 6, 6, 3]).with_chunk_steps(3),
            ArraySpec::new(cgp_data::TIME, DType::F64, &[]).with_chunk_steps(5),
        ],
        meta: vec![
            ArraySpec::new(cgp_data::EPISODE_SEED, DType::U64, &[]),
            ArraySpec::new(cgp_data::ATTEMPT_INDEX, DType::I64, &[]),
        ],
    }
}

/// A deterministic episode of `steps` steps whose values depend on `seed`.
pub fn episode(seed: u64, steps: usize) -> Episode {
    let f = |n: usize, k: f32| {
        (0..n)
            .map(|i| seed as f32 * 1000.0 + i as f32 * k)
            .collect()
    };
    let tactile = (0..steps * 4 * 6 * 6 * 3)
        .map(|i| ((i as u64 * 7 + seed * 13) % 251) as u8)
        .collect();
    Episode::new(steps)
        .with_data(cgp_data::STATE, ArrayData::F32(f(steps * 27, 0.5)))
        .with_data(cgp_data::TARGET, ArrayData::F32(f(steps * 29, -0.25)))
        .with_data(cgp_data::TACTILE, ArrayData::U8(tactile))
        .with_data(
            cgp_data::TIME,
            ArrayData::F64((0..steps).map(|i| seed as f64 + i as f64 * 0.02).collect()),
        )
        .with_meta(
            cgp_data::EPISODE_SEED,
            ArrayData::U64(vec![seed * 1_000_003]),
        )
        .with_meta(
            cgp_data::ATTEMPT_INDEX,
            ArrayData::I64(vec![seed as i64 - 1]),
        )
}

/// Root attributes as a collection run would write them.
pub fn attrs() -> serde_json::Value {
    serde_json::json!({
        "task": "pick_cube",
        "robot": "allegro",
        "seeds": [1, 2, 3],
        "controller": {"kp": 40.0, "kd": 2.0},
        "rate_hz": 20,
    })
}

/// Writes a dataset of episodes with `seeds` (steps = 3 + 2 × index) and returns its path.
pub fn write_dataset(name: &str, seeds: &[u64]) -> PathBuf {
    let path = tmp(name);
    let mut w = cgp_data::DatasetWriter::create(&path, schema(), attrs()).unwrap();
    for (i, &s) in seeds.iter().enumerate() {
        w.append_episode(&episode(s, 3 + 2 * i)).unwrap();
    }
    path
}
