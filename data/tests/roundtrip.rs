//! Writing, reading back, resuming and validating episodes.

#![allow(clippy::unwrap_used)]

mod common;

use cgp_data::{ArrayData, DType, Dataset, DatasetWriter, Error};
use common::{attrs, episode, schema, tmp, write_dataset};

#[test]
fn round_trip_three_episodes_mixed_dtypes() {
    let path = write_dataset("roundtrip", &[1, 2, 3]);
    let ds = Dataset::open(&path).unwrap();
    assert_eq!(ds.keys(), ["state", "tactile", "target", "time"]);
    assert_eq!(ds.meta_keys(), ["attempt_index", "episode_seed"]);
    assert_eq!(ds.episode_ends(), [3, 8, 15]);
    assert_eq!(ds.num_episodes(), 3);
    assert_eq!(ds.num_steps(), 15);
    assert_eq!(ds.attrs()["task"], "pick_cube");
    assert_eq!(ds.attrs()["format"], cgp_data::FORMAT);
    let info = ds.array_info("tactile").unwrap();
    assert_eq!(
        (info.dtype, info.shape, info.chunk_steps),
        (DType::U8, vec![15, 4, 6, 6, 3], 3)
    );
    assert_eq!(ds.array_info("time").unwrap().shape, [15]);
    for (k, seed) in [1, 2, 3].into_iter().enumerate() {
        assert_eq!(
            ds.read_episode(k).unwrap(),
            episode(seed, 3 + 2 * k),
            "episode {k}"
        );
    }
    // A range across episodes and chunk boundaries.
    let rows = ds.read_rows("state", 2..9).unwrap();
    let mut want = episode(1, 3).data["state"].as_f32().unwrap()[2 * 27..].to_vec();
    want.extend_from_slice(episode(2, 5).data["state"].as_f32().unwrap());
    want.extend_from_slice(&episode(3, 7).data["state"].as_f32().unwrap()[..27]);
    assert_eq!(rows, ArrayData::F32(want));
    assert_eq!(
        ds.read_meta("episode_seed").unwrap(),
        ArrayData::U64(vec![1_000_003, 2_000_006, 3_000_009])
    );
    ds.verify().unwrap();
    assert!(matches!(ds.read_episode(3), Err(Error::OutOfRange(_))));
    assert!(matches!(
        ds.read_rows("state", 10..16),
        Err(Error::OutOfRange(_))
    ));
}

#[test]
fn empty_dataset_opens() {
    let path = write_dataset("empty", &[]);
    let ds = Dataset::open(&path).unwrap();
    assert_eq!((ds.num_episodes(), ds.num_steps()), (0, 0));
    assert_eq!(ds.array_info("state").unwrap().shape, [0, 27]);
}

#[test]
fn all_zero_chunks_are_stored_and_read_back() {
    let path = tmp("zeros");
    let mut w = DatasetWriter::create(&path, schema(), attrs()).unwrap();
    let mut ep = episode(0, 6);
    ep.data
        .insert("tactile".into(), ArrayData::U8(vec![0; 6 * 4 * 6 * 6 * 3]));
    w.append_episode(&ep).unwrap();
    let ds = Dataset::open(&path).unwrap();
    assert_eq!(ds.read_episode(0).unwrap(), ep);
}

#[test]
fn existing_path_is_refused_and_named() {
    let path = write_dataset("exists", &[1]);
    let err = DatasetWriter::create(&path, schema(), attrs()).unwrap_err();
    assert!(matches!(err, Error::AlreadyExists(_)), "{err}");
    assert!(err.to_string().contains(&*path.to_string_lossy()), "{err}");
}

#[test]
fn unwritable_path_is_named() {
    let file = tmp("file");
    std::fs::write(&file, b"not a directory").unwrap();
    let path = file.join("dataset");
    let err = DatasetWriter::create(&path, schema(), attrs()).unwrap_err();
    assert!(matches!(err, Error::Io { .. }), "{err}");
    assert!(err.to_string().contains(&*path.to_string_lossy()), "{err}");
}

#[test]
fn bad_attrs_are_refused() {
    let err = DatasetWriter::create(tmp("attrs"), schema(), serde_json::json!({"format": 2}))
        .unwrap_err();
    assert!(err.to_string().contains("'format' is reserved"), "{err}");
    let err = DatasetWriter::create(tmp("attrs2"), schema(), serde_json::json!([1])).unwrap_err();
    assert!(matches!(err, Error::InvalidAttrs(_)), "{err}");
}

#[test]
fn resume_appends_after_existing_episodes() {
    let path = write_dataset("resume", &[1, 2]);
    let mut w = DatasetWriter::resume(&path, &schema()).unwrap();
    assert_eq!((w.num_episodes(), w.num_steps()), (2, 8));
    w.append_episode(&episode(9, 4)).unwrap();
    assert_eq!((w.num_episodes(), w.num_steps()), (3, 12));
    drop(w);
    let ds = Dataset::open(&path).unwrap();
    assert_eq!(ds.episode_ends(), [3, 8, 12]);
    assert_eq!(ds.read_episode(1).unwrap(), episode(2, 5));
    assert_eq!(ds.read_episode(2).unwrap(), episode(9, 4));
}

#[test]
fn schema_mismatch_on_resume_names_the_key() {
    let path = write_dataset("mismatch", &[1]);
    let mut other = schema();
    other.data[2].dtype = DType::F32;
    let err = DatasetWriter::resume(&path, &other).unwrap_err();
    assert!(err.to_string().contains("data/tactile"), "{err}");
    assert!(err.to_string().contains("dtype"), "{err}");

    let mut other = schema();
    other.data[0].step_shape = vec![28];
    let err = DatasetWriter::resume(&path, &other).unwrap_err();
    assert!(err.to_string().contains("data/state"), "{err}");

    let mut other = schema();
    other.meta.pop();
    let err = DatasetWriter::resume(&path, &other).unwrap_err();
    assert!(err.to_string().contains("meta/attempt_index"), "{err}");
}

#[test]
fn bad_episode_buffers_name_the_key() {
    let mut w = DatasetWriter::create(tmp("badep"), schema(), attrs()).unwrap();
    let mut ep = episode(1, 3);
    ep.data
        .insert("target".into(), ArrayData::F32(vec![0.0; 3 * 29 - 1]));
    let err = w.append_episode(&ep).unwrap_err();
    assert!(
        err.to_string().contains("data/target") && err.to_string().contains("length"),
        "{err}"
    );

    let mut ep = episode(1, 3);
    ep.data.insert("time".into(), ArrayData::F32(vec![0.0; 3]));
    let err = w.append_episode(&ep).unwrap_err();
    assert!(
        err.to_string().contains("data/time") && err.to_string().contains("dtype"),
        "{err}"
    );

    let mut ep = episode(1, 3);
    ep.meta.remove("episode_seed");
    let err = w.append_episode(&ep).unwrap_err();
    assert!(err.to_string().contains("meta/episode_seed"), "{err}");
    assert_eq!(w.num_episodes(), 0);
}

#[test]
fn require_names_the_missing_key() {
    let ds = Dataset::open(write_dataset("require", &[1])).unwrap();
    ds.require(&["state", "target"]).unwrap();
    let err = ds.require(&["state", "wristview_image"]).unwrap_err();
    assert!(err.to_string().contains("wristview_image"), "{err}");
    assert!(ds.read_rows("agentview_image", 0..1).is_err());
}
