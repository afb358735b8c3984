//! The sequence sampler against diffusion_policy's `create_indices` / `sample_sequence`
//! on a tiny synthetic dataset written with cgp-data: window bounds, edge padding, the
//! `first_k` observation frames, u8 images kept as bytes, the seeded episode split and
//! epochs, resuming the loader, and a missing key named.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;

use cgp_data::{ArrayData, ArraySpec, DType, Dataset, DatasetSchema, DatasetWriter, Episode};
use cgp_policy::train::{
    BatchLoader, Column, ReplayData, SampleIndex, SamplerConfig, SequenceSampler, create_indices,
    val_mask,
};

const STATE: usize = 27;

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("cgp-sampler-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Episodes of the given lengths; row r of `state` holds r·100 + column, the image r mod 256.
fn write_dataset(path: &PathBuf, lengths: &[usize]) -> Dataset {
    let schema = DatasetSchema {
        data: vec![
            ArraySpec::new("state", DType::F32, &[STATE]),
            ArraySpec::new("agentview_image", DType::U8, &[2, 3, 3]),
        ],
        meta: vec![],
    };
    let mut writer = DatasetWriter::create(path, schema, serde_json::json!({"task": "synthetic"}))
        .expect("creates");
    let mut row = 0usize;
    for &len in lengths {
        let rows: Vec<usize> = (row..row + len).collect();
        let state = rows
            .iter()
            .flat_map(|&r| (0..STATE).map(move |c| (r * 100 + c) as f32))
            .collect();
        let image = rows
            .iter()
            .flat_map(|&r| std::iter::repeat_n((r % 256) as u8, 18))
            .collect();
        let episode = Episode::new(len)
            .with_data("state", ArrayData::F32(state))
            .with_data("agentview_image", ArrayData::U8(image));
        writer.append_episode(&episode).expect("appends");
        row += len;
    }
    Dataset::open(path).expect("opens")
}

/// The rows diffusion_policy's `sample_sequence` shows for each window (computed with its
/// `create_indices` / `sample_sequence` code, episode_ends [5, 12], T = 4, pad 1 / 2).
#[test]
fn windows_and_padding_match_diffusion_policy() {
    let got = create_indices(&[5, 12], 4, 1, 2, &[true, true]);
    let want = [
        (0, 3, 1, 4),
        (0, 4, 0, 4),
        (1, 5, 0, 4),
        (2, 5, 0, 3),
        (3, 5, 0, 2),
        (5, 8, 1, 4),
        (5, 9, 0, 4),
        (6, 10, 0, 4),
        (7, 11, 0, 4),
        (8, 12, 0, 4),
        (9, 12, 0, 3),
        (10, 12, 0, 2),
    ];
    let want: Vec<SampleIndex> = want
        .iter()
        .map(
            |&(buffer_start, buffer_end, sample_start, sample_end)| SampleIndex {
                buffer_start,
                buffer_end,
                sample_start,
                sample_end,
            },
        )
        .collect();
    assert_eq!(got, want);
    let rows: Vec<Vec<usize>> = got
        .iter()
        .map(|ix| (0..4).map(|j| ix.row(j)).collect())
        .collect();
    assert_eq!(rows[0], [0, 0, 1, 2]);
    assert_eq!(rows[3], [2, 3, 4, 4]);
    assert_eq!(rows[4], [3, 4, 4, 4]);
    assert_eq!(rows[5], [5, 5, 6, 7]);
    assert_eq!(rows[11], [10, 11, 11, 11]);
    // the mask drops episode 0
    assert_eq!(
        create_indices(&[5, 12], 4, 1, 2, &[false, true]),
        want[5..].to_vec()
    );
}

#[test]
fn a_dataset_gives_padded_horizon_16_batches_with_u8_images() {
    let path = temp("batches");
    let ds = write_dataset(&path, &[20, 10]);
    let data = ReplayData::load(&ds, &["state", "agentview_image"]).expect("loads");
    // paper horizons: T = 16, T_o = 2, T_a = 8 → pad 1 before, 7 after
    let config = SamplerConfig::diffusion_policy(16, 2, 8).with_first_k("agentview_image", 2);
    let sampler = SequenceSampler::new(&data, &config, &[true, true]);
    // diffusion_policy: len − T + pad_after + pad_before + 1 windows per episode
    assert_eq!(sampler.len(), (20 - 7) + (10 - 7));
    assert_eq!(
        sampler.indices()[0],
        SampleIndex {
            buffer_start: 0,
            buffer_end: 15,
            sample_start: 1,
            sample_end: 16
        }
    );
    let last = sampler.len() - 1;
    assert_eq!(
        sampler.indices()[last],
        SampleIndex {
            buffer_start: 21,
            buffer_end: 30,
            sample_start: 0,
            sample_end: 9
        }
    );
    let batch = sampler.batch(&data, &[0, last]).expect("gathers");
    let state = batch.get("state").expect("loaded");
    assert_eq!(state.shape, vec![2, 16, STATE]);
    let Column::F32(values) = &state.data else {
        panic!("state is f32")
    };
    let row_of = |b: usize, j: usize| values[(b * 16 + j) * STATE] as usize / 100;
    let first: Vec<usize> = (0..16).map(|j| row_of(0, j)).collect();
    assert_eq!(first, [0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14]);
    let second: Vec<usize> = (0..16).map(|j| row_of(1, j)).collect();
    assert_eq!(
        second,
        [
            21, 22, 23, 24, 25, 26, 27, 28, 29, 29, 29, 29, 29, 29, 29, 29
        ]
    );
    assert_eq!(values[(16 + 3) * STATE + 5], 2405.0, "column 5 of row 24");
    let image = batch.get("agentview_image").expect("loaded");
    assert_eq!(
        image.shape,
        vec![2, 2, 2, 3, 3],
        "only T_o frames of observations"
    );
    let Column::U8(bytes) = &image.data else {
        panic!("images stay u8")
    };
    assert_eq!((bytes[0], bytes[18], bytes[36], bytes[54]), (0, 0, 21, 22));
    let tensor = image
        .to_tensor::<5>(&burn::tensor::Device::flex())
        .expect("rank 5");
    assert_eq!(tensor.dims(), [2, 2, 2, 3, 3]);
    assert!(image.to_tensor::<3>(&burn::tensor::Device::flex()).is_err());
    std::fs::remove_dir_all(&path).ok();
}

#[test]
fn split_epochs_and_resume_are_seeded() {
    let mask = val_mask(50, 0.02, 42);
    assert_eq!(
        mask.iter().filter(|v| **v).count(),
        1,
        "round(50 · 0.02) = 1"
    );
    assert_eq!(val_mask(50, 0.02, 42), mask);
    assert_eq!(val_mask(10, 0.5, 1).iter().filter(|v| **v).count(), 5);
    assert_eq!(
        val_mask(1, 0.5, 1),
        vec![false],
        "at least one training episode"
    );
    assert!(val_mask(10, 0.0, 1).iter().all(|v| !v));

    let path = temp("epochs");
    let ds = write_dataset(&path, &[20, 12, 9, 16]);
    let data = Arc::new(ReplayData::load(&ds, &["state"]).expect("loads"));
    let mut config = SamplerConfig::diffusion_policy(16, 2, 8);
    config.val_ratio = 0.25;
    let (train, val) = SequenceSampler::split(&data, &config);
    assert_eq!(train.len() + val.len(), 13 + 5 + 2 + 9);
    assert!(!val.is_empty());
    let n = train.len();
    let mut loader = BatchLoader::new(Arc::clone(&data), train.clone(), 8, 42).expect("windows");
    assert_eq!(loader.batches_per_epoch(), n.div_ceil(8));
    let mut seen = Vec::new();
    for _ in 0..loader.batches_per_epoch() {
        seen.extend(loader.next_batch().expect("batch").windows);
    }
    let mut sorted = seen.clone();
    sorted.sort_unstable();
    assert_eq!(
        sorted,
        (0..n).collect::<Vec<_>>(),
        "an epoch visits every window once"
    );
    assert_ne!(seen, sorted, "shuffled");
    let saved = loader.state();
    let next: Vec<_> = (0..3)
        .map(|_| loader.next_batch().expect("batch"))
        .collect();
    assert_eq!(loader.state().epoch, 1);
    let mut resumed = BatchLoader::new(data, train, 8, 42).expect("windows");
    resumed.restore(saved);
    for b in next {
        assert_eq!(
            resumed.next_batch().expect("batch"),
            b,
            "resume gives the same batches"
        );
    }
    std::fs::remove_dir_all(&path).ok();
}

#[test]
fn a_missing_key_is_named() {
    let path = temp("missing");
    let ds = write_dataset(&path, &[20]);
    let err = ReplayData::load(&ds, &["state", "tactile"]).expect_err("no tactile");
    assert!(err.to_string().contains("tactile"), "{err}");
    let bad = ReplayData::from_arrays(vec![3], BTreeMap::new()).map(|_| ());
    assert!(bad.is_ok());
    std::fs::remove_dir_all(&path).ok();
}
