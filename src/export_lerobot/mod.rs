//! A copy of a dataset in LeRobot's dataset v3.0 layout (`LeRobotDataset(repo_id,
//! root=OUT)` opens it; `scripts/check_export.py --lerobot` reads it with pyarrow).
//!
//! # Layout
//! ```text
//! OUT/meta/info.json                          codebase_version "v3.0", fps (the policy
//!                                             rate), features, totals, paths; "cgp": the
//!                                             source dataset's attributes
//! OUT/meta/stats.json                         per feature: min max mean std count q01 … q99
//! OUT/meta/tasks.parquet                      the task name, index 0
//! OUT/meta/episodes/chunk-000/file-000.parquet  one row an episode: length, row range,
//!                                             each video's time range, per-episode stats,
//!                                             and our meta/ arrays as cgp/<key>
//! OUT/data/chunk-000/file-000.parquet         one row a step
//! OUT/videos/<feature>/chunk-000/file-000.mp4 each camera stream, H.264, all episodes
//!                                             one after the other
//! ```
//! The Digit360 images are LeRobot `image` features (lossless PNG in the data table), not
//! videos: their contact signal is about one grey level of mean change over a sensor
//! image, below H.264's error of about three (measured on a jar-open export), so a video
//! would bury it. The cameras are videos, as LeRobot stores them.
//! # Features
//! | ours | LeRobot feature |
//! | --- | --- |
//! | `data/state` | `observation.state` |
//! | `data/object_state` | `observation.environment_state` (LeRobot's object features) |
//! | `data/target` | `action` |
//! | `data/tactile`, float32 `[748, 3]` | `observation.tactile` (`Array2D`) |
//! | `data/tactile`, uint8 `[4, H, W, 3]` | images `observation.images.tactile_<i>`, one a sensor, PNG in the data table |
//! | `data/<camera>_image` | video `observation.images.<camera>` |
//! | `data/time` | `timestamp` = frame index / fps (checked against `time`) |
//! | other numeric `data/<key>` | `observation.<key>` |
//!
//! plus LeRobot's `frame_index`, `episode_index`, `index` and `task_index`. The state and
//! action dimensions (and the object features') are named from the dataset's `state_layout` / `target_layout` (`object_state_layout`)
//! (`ee_pos.0`, …). Everything is one chunk and one file per table or stream.
//!
//! Written into a temporary folder beside `OUT` and renamed when complete
//! ([`cgp_data::stage_export`]).

mod stats;
mod tables;

use std::path::{Path, PathBuf};

use cgp_data::{ArrayData, DType, Dataset};
use serde_json::{Map, Value, json};

pub use stats::{FeatureStats, QUANTILES};
use tables::{Column, EpisodeColumn, Values};

use crate::mp4::{Mp4Error, Mp4Writer, whole_fps};

/// LeRobot's dataset format version written.
pub const CODEBASE_VERSION: &str = "v3.0";
/// The one data file.
pub const DATA_FILE: &str = "data/chunk-000/file-000.parquet";
/// The one episodes file.
pub const EPISODES_FILE: &str = "meta/episodes/chunk-000/file-000.parquet";
/// The tasks table.
pub const TASKS_FILE: &str = "meta/tasks.parquet";
/// The dataset's description.
pub const INFO_FILE: &str = "meta/info.json";
/// The feature statistics.
pub const STATS_FILE: &str = "meta/stats.json";
/// LeRobot's name for the state.
pub const STATE_FEATURE: &str = "observation.state";
/// LeRobot's name for the task's object features (`data/object_state`).
pub const ENV_STATE_FEATURE: &str = "observation.environment_state";
/// LeRobot's name for the action.
pub const ACTION_FEATURE: &str = "action";
/// Our taxel array's feature name.
pub const TACTILE_FEATURE: &str = "observation.tactile";
/// The prefix of every camera stream's feature name.
pub const IMAGE_PREFIX: &str = "observation.images.";
/// How far `data/time` may be from `frame index / fps`, s (LeRobot's default tolerance).
pub const TIME_TOLERANCE_S: f64 = 1e-4;
/// LeRobot's limits, recorded in `info.json` (each table or stream here is one file).
const CHUNKS_SIZE: u64 = 1000;
const DATA_FILE_SIZE_MB: u64 = 100;
const VIDEO_FILE_SIZE_MB: u64 = 200;

/// The file of video stream `feature`.
#[must_use]
pub fn video_file(feature: &str) -> String {
    format!("videos/{feature}/chunk-000/file-000.mp4")
}

/// A failure to export, naming the file or the array at fault.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// Reading the source dataset.
    #[error(transparent)]
    Data(#[from] cgp_data::Error),
    /// Encoding a video stream.
    #[error(transparent)]
    Video(#[from] Mp4Error),
    /// Creating or writing a file.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Building or writing a parquet table.
    #[error("{path}: parquet: {reason}")]
    Parquet {
        /// The file.
        path: PathBuf,
        /// The cause.
        reason: String,
    },
    /// The source dataset cannot be expressed in the layout.
    #[error("{path}: {reason}")]
    Source {
        /// The source dataset.
        path: PathBuf,
        /// What does not fit.
        reason: String,
    },
}

/// What an export wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct LerobotSummary {
    /// The exported folder.
    pub path: PathBuf,
    /// `(LeRobot feature, our data/ key)` of every feature written, in order.
    pub features: Vec<(String, String)>,
    /// Our data/ keys left out (no LeRobot counterpart).
    pub skipped: Vec<String>,
    /// Frames a second.
    pub fps: u32,
    /// Episodes.
    pub episodes: usize,
    /// Frames.
    pub steps: usize,
    /// Bytes written.
    pub bytes: u64,
}

/// Where a LeRobot feature comes from.
enum Source {
    /// A numeric data/ array.
    LowDim { key: String, shape: Vec<usize> },
    /// Camera images `[H, W, 3]` of data/ `key`, as an H.264 stream.
    Video {
        key: String,
        height: usize,
        width: usize,
    },
    /// Sensor `sensor`'s images of data/ `key` (`[S, H, W, 3]`), as PNG files.
    Image {
        key: String,
        sensor: usize,
        height: usize,
        width: usize,
    },
}

/// The features in order, each `(feature, source)`, and the data/ keys left out.
type Plan = (Vec<(String, Source)>, Vec<String>);

/// The feature plan of `dataset`.
fn plan(dataset: &Dataset) -> Result<Plan, ExportError> {
    let (mut low, mut videos, mut skipped) = (Vec::new(), Vec::new(), Vec::new());
    for key in dataset.keys() {
        let info = dataset.array_info(&key)?;
        let step = info.shape[1..].to_vec();
        let name = match key.as_str() {
            k if k == cgp_data::TIME => continue,
            k if k == cgp_data::STATE => STATE_FEATURE.to_owned(),
            k if k == cgp_data::OBJECT_STATE => ENV_STATE_FEATURE.to_owned(),
            k if k == cgp_data::TARGET => ACTION_FEATURE.to_owned(),
            k if k == cgp_data::TACTILE && info.dtype != DType::U8 => TACTILE_FEATURE.to_owned(),
            k => format!("observation.{k}"),
        };
        match (info.dtype, step.as_slice()) {
            (DType::U8, [h, w, 3]) => {
                let camera = cgp_data::camera_of_key(&key).unwrap_or(&key);
                videos.push((
                    format!("{IMAGE_PREFIX}{camera}"),
                    Source::Video {
                        key: key.clone(),
                        height: *h,
                        width: *w,
                    },
                ));
            }
            (DType::U8, [s, h, w, 3]) => {
                for i in 0..*s {
                    low.push((
                        format!("{IMAGE_PREFIX}{key}_{i}"),
                        Source::Image {
                            key: key.clone(),
                            sensor: i,
                            height: *h,
                            width: *w,
                        },
                    ));
                }
            }
            (DType::F32 | DType::F64 | DType::I64, shape) if shape.len() <= 5 => {
                let shape = if shape.is_empty() {
                    vec![1]
                } else {
                    shape.to_vec()
                };
                low.push((
                    name,
                    Source::LowDim {
                        key: key.clone(),
                        shape,
                    },
                ));
            }
            _ => skipped.push(key.clone()),
        }
    }
    low.extend(videos);
    Ok((low, skipped))
}

/// Per-dimension names of a feature from a `*_layout` attribute (`ee_pos.0`, …).
fn names_from_layout(layout: Option<&Value>, len: usize) -> Value {
    let Some(segments) = layout.and_then(Value::as_array) else {
        return Value::Null;
    };
    let mut names = Vec::new();
    for seg in segments {
        let (Some(name), Some(start), Some(end)) = (
            seg["name"].as_str(),
            seg["start"].as_u64(),
            seg["end"].as_u64(),
        ) else {
            return Value::Null;
        };
        names.extend((0..end.saturating_sub(start)).map(|i| format!("{name}.{i}")));
    }
    if names.len() == len {
        json!(names)
    } else {
        Value::Null
    }
}

fn f64s(data: &ArrayData) -> (Vec<f64>, bool) {
    match data {
        ArrayData::F32(v) => (v.iter().map(|x| f64::from(*x)).collect(), false),
        ArrayData::F64(v) => (v.clone(), false),
        ArrayData::I64(v) => (v.iter().map(|x| *x as f64).collect(), true),
        ArrayData::U64(v) => (v.iter().map(|x| *x as f64).collect(), true),
        ArrayData::U8(v) => (v.iter().map(|x| f64::from(*x)).collect(), true),
    }
}

/// Writes `dataset` to `out` in LeRobot's v3.0 layout (see the module doc).
///
/// # Errors
/// [`ExportError`] naming the file or array: `out` exists, the policy rate is not a whole
/// number of frames a second, `data/time` is not spaced `1 / fps`, an odd image size.
pub fn export_lerobot(dataset: &Dataset, out: &Path) -> Result<LerobotSummary, ExportError> {
    let tmp = cgp_data::stage_export(out)?;
    let result = write_all(dataset, &tmp);
    match result {
        Ok(mut summary) => {
            std::fs::rename(&tmp, out).map_err(|source| ExportError::Io {
                path: out.to_owned(),
                source,
            })?;
            summary.path = out.to_owned();
            Ok(summary)
        }
        Err(e) => {
            let _ = std::fs::remove_dir_all(&tmp);
            Err(e)
        }
    }
}

fn source_err(dataset: &Dataset, reason: String) -> ExportError {
    ExportError::Source {
        path: dataset.path().to_owned(),
        reason,
    }
}

fn write_all(dataset: &Dataset, root: &Path) -> Result<LerobotSummary, ExportError> {
    let attrs = dataset.attrs();
    let hz = attrs
        .get("rates")
        .and_then(|r| r.get("policy_hz"))
        .and_then(Value::as_f64)
        .ok_or_else(|| {
            source_err(
                dataset,
                "no rates.policy_hz attribute: the frame rate is unknown".into(),
            )
        })?;
    let fps = whole_fps(hz).ok_or_else(|| {
        source_err(
            dataset,
            format!("rates.policy_hz = {hz}: LeRobot needs a whole number of frames a second"),
        )
    })?;
    let (features, skipped) = plan(dataset)?;
    let steps = dataset.num_steps();
    let ends = dataset.episode_ends().to_vec();
    let episodes = ends.len();
    let ranges: Vec<std::ops::Range<usize>> = (0..episodes)
        .map(|k| dataset.episode_range(k))
        .collect::<Result<_, _>>()?;
    check_time(dataset, &ranges, fps)?;
    let task = attrs
        .get("task")
        .and_then(Value::as_str)
        .unwrap_or("task")
        .to_owned();

    // the bookkeeping columns
    let mut frame_index = Vec::with_capacity(steps);
    let mut episode_index = Vec::with_capacity(steps);
    for (k, r) in ranges.iter().enumerate() {
        frame_index.extend(0..r.len() as i64);
        episode_index.extend(std::iter::repeat_n(k as i64, r.len()));
    }
    let timestamp: Vec<f32> = frame_index
        .iter()
        .map(|i| (*i as f64 / f64::from(fps)) as f32)
        .collect();
    let index: Vec<i64> = (0..steps as i64).collect();
    let task_index = vec![0i64; steps];

    // (feature, global stats, per-episode stats)
    let mut all_stats: Vec<(String, FeatureStats, Vec<FeatureStats>)> = Vec::new();
    let mut columns = Vec::new();
    let mut info_features = Map::new();
    let mut video_features = Vec::new();
    let mut summary_features = Vec::new();
    for (feature, source) in &features {
        match source {
            Source::LowDim { key, shape } => {
                let data = dataset.read_rows(key, 0..steps)?;
                let (flat, integer) = f64s(&data);
                let row: usize = shape.iter().product();
                let per_ep = ranges
                    .iter()
                    .map(|r| {
                        FeatureStats::low_dim(
                            &flat[r.start * row..r.end * row],
                            r.len(),
                            shape,
                            integer,
                        )
                    })
                    .collect();
                all_stats.push((
                    feature.clone(),
                    FeatureStats::low_dim(&flat, steps, shape, integer),
                    per_ep,
                ));
                let (values, dtype) = match data {
                    ArrayData::F64(v) => (Values::F64(v), "float64"),
                    ArrayData::I64(v) => (Values::I64(v), "int64"),
                    ArrayData::F32(v) => (Values::F32(v), "float32"),
                    _ => (
                        Values::F32(flat.iter().map(|x| *x as f32).collect()),
                        "float32",
                    ),
                };
                let layout = match key.as_str() {
                    k if k == cgp_data::STATE => attrs.get("state_layout"),
                    k if k == cgp_data::TARGET => attrs.get("target_layout"),
                    k if k == cgp_data::OBJECT_STATE => {
                        attrs.get(cgp_data::OBJECT_STATE_LAYOUT_ATTR)
                    }
                    k if k == cgp_data::CONTACT_FORCE => {
                        attrs.get(cgp_data::CONTACT_FORCE_LAYOUT_ATTR)
                    }
                    _ => None,
                };
                let names = if shape.len() == 1 {
                    names_from_layout(layout, row)
                } else {
                    Value::Null
                };
                info_features.insert(
                    feature.clone(),
                    json!({ "dtype": dtype, "shape": shape, "names": names }),
                );
                columns.push(Column {
                    name: feature.clone(),
                    shape: shape.clone(),
                    values,
                });
            }
            Source::Image {
                key,
                sensor,
                height,
                width,
            } => {
                let (pngs, global, per_ep) =
                    encode_images(dataset, key, *sensor, (*height, *width), &ranges)?;
                all_stats.push((feature.clone(), global, per_ep));
                info_features.insert(
                    feature.clone(),
                    json!({ "dtype": "image", "shape": [height, width, 3], "names": ["height", "width", "channels"] }),
                );
                columns.push(Column {
                    name: feature.clone(),
                    shape: vec![*height, *width, 3],
                    values: Values::Png(pngs),
                });
            }
            Source::Video { height, width, .. } => {
                info_features.insert(
                    feature.clone(),
                    json!({
                        "dtype": "video",
                        "shape": [height, width, 3],
                        "names": ["height", "width", "channels"],
                        "info": {
                            "video.height": height, "video.width": width, "video.codec": "h264",
                            "video.pix_fmt": "yuv420p", "video.is_depth_map": false,
                            "video.fps": fps, "video.channels": 3, "has_audio": false,
                        },
                    }),
                );
                video_features.push(feature.clone());
            }
        }
        let key = match source {
            Source::LowDim { key, .. } | Source::Video { key, .. } | Source::Image { key, .. } => {
                key.clone()
            }
        };
        summary_features.push((feature.clone(), key));
    }
    // the videos, one pass over each source array
    let video_stats = write_videos(dataset, root, &features, &ranges, fps)?;
    for (feature, global, per_ep) in video_stats {
        all_stats.push((feature, global, per_ep));
    }
    for (name, values) in [
        ("timestamp", Values::F32(timestamp.clone())),
        ("frame_index", Values::I64(frame_index.clone())),
        ("episode_index", Values::I64(episode_index.clone())),
        ("index", Values::I64(index.clone())),
        ("task_index", Values::I64(task_index.clone())),
    ] {
        let (flat, integer, dtype) = match &values {
            Values::F32(v) => (
                v.iter().map(|x| f64::from(*x)).collect::<Vec<_>>(),
                false,
                "float32",
            ),
            Values::I64(v) => (v.iter().map(|x| *x as f64).collect(), true, "int64"),
            Values::F64(v) => (v.clone(), false, "float64"),
            Values::Png(_) => unreachable!("the bookkeeping columns are numbers"),
        };
        let per_ep = ranges
            .iter()
            .map(|r| FeatureStats::low_dim(&flat[r.clone()], r.len(), &[1], integer))
            .collect();
        all_stats.push((
            name.to_owned(),
            FeatureStats::low_dim(&flat, steps, &[1], integer),
            per_ep,
        ));
        info_features.insert(
            name.to_owned(),
            json!({ "dtype": dtype, "shape": [1], "names": null }),
        );
        columns.push(Column {
            name: name.to_owned(),
            shape: vec![1],
            values,
        });
    }
    tables::write_data(&root.join(DATA_FILE), columns)?;
    tables::write_tasks(&root.join(TASKS_FILE), std::slice::from_ref(&task))?;
    write_episodes_table(
        dataset,
        root,
        &ranges,
        &task,
        &video_features,
        &all_stats,
        fps,
    )?;

    let stats: Map<String, Value> = all_stats
        .iter()
        .map(|(f, s, _)| (f.clone(), s.to_json()))
        .collect();
    write_json(root, STATS_FILE, &Value::Object(stats))?;
    let mut source = attrs.clone();
    source.remove("schema");
    source.insert(
        "exported_from".into(),
        json!(dataset.path().display().to_string()),
    );
    let info = json!({
        "codebase_version": CODEBASE_VERSION,
        "robot_type": attrs.get("robot").cloned().unwrap_or(Value::Null),
        "total_episodes": episodes,
        "total_frames": steps,
        "total_tasks": 1,
        "chunks_size": CHUNKS_SIZE,
        "data_files_size_in_mb": DATA_FILE_SIZE_MB,
        "video_files_size_in_mb": VIDEO_FILE_SIZE_MB,
        "fps": fps,
        "splits": { "train": format!("0:{episodes}") },
        "data_path": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
        "video_path": if video_features.is_empty() { Value::Null } else {
            json!("videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4") },
        "features": info_features,
        "cgp": source,
    });
    write_json(root, INFO_FILE, &info)?;
    Ok(LerobotSummary {
        path: root.to_owned(),
        features: summary_features,
        skipped,
        fps,
        episodes,
        steps,
        bytes: crate::info::size_on_disk(root).map_err(|source| ExportError::Io {
            path: root.to_owned(),
            source,
        })?,
    })
}

/// Refuses a dataset whose `data/time` is not `frame index / fps` from each episode's start.
fn check_time(
    dataset: &Dataset,
    ranges: &[std::ops::Range<usize>],
    fps: u32,
) -> Result<(), ExportError> {
    if !dataset.keys().iter().any(|k| k == cgp_data::TIME) {
        return Ok(());
    }
    let ArrayData::F64(time) = dataset.read_rows(cgp_data::TIME, 0..dataset.num_steps())? else {
        return Err(source_err(dataset, "data/time is not float64".into()));
    };
    for (k, r) in ranges.iter().enumerate() {
        for (i, t) in time[r.clone()].iter().enumerate() {
            let want = i as f64 / f64::from(fps);
            let got = t - time[r.start];
            if (got - want).abs() > TIME_TOLERANCE_S {
                return Err(source_err(
                    dataset,
                    format!(
                        "data/time of episode {k}, step {i}: {got:.6} s from the start, not {want:.6} s (1/fps = 1/{fps})"
                    ),
                ));
            }
        }
    }
    Ok(())
}

fn write_json(root: &Path, rel: &str, value: &Value) -> Result<(), ExportError> {
    let path = root.join(rel);
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|source| ExportError::Io {
            path: dir.to_owned(),
            source,
        })?;
    }
    let text = serde_json::to_vec_pretty(value).map_err(|e| ExportError::Io {
        path: path.clone(),
        source: std::io::Error::other(e),
    })?;
    std::fs::write(&path, text).map_err(|source| ExportError::Io { path, source })
}

type StreamStats = (String, FeatureStats, Vec<FeatureStats>);

/// Adds each pixel of `rgb` to the per-channel histograms.
fn count_pixels(hist: &mut [[u64; 256]; 3], rgb: &[u8]) {
    for px in rgb.chunks_exact(3) {
        for c in 0..3 {
            hist[c][usize::from(px[c])] += 1;
        }
    }
}

/// The sum of per-episode histograms.
fn total(hists: &[([[u64; 256]; 3], usize)]) -> [[u64; 256]; 3] {
    let mut t = [[0u64; 256]; 3];
    for (h, _) in hists {
        for c in 0..3 {
            for v in 0..256 {
                t[c][v] += h[c][v];
            }
        }
    }
    t
}

/// Sensor `sensor`'s image of every step of data/ `key` as a PNG file, with the statistics.
fn encode_images(
    dataset: &Dataset,
    key: &str,
    sensor: usize,
    (height, width): (usize, usize),
    ranges: &[std::ops::Range<usize>],
) -> Result<(Vec<Vec<u8>>, FeatureStats, Vec<FeatureStats>), ExportError> {
    let image = height * width * 3;
    let mut pngs = Vec::with_capacity(dataset.num_steps());
    let mut hists = Vec::new();
    for r in ranges {
        let ArrayData::U8(rows) = dataset.read_rows(key, r.clone())? else {
            return Err(source_err(dataset, format!("data/{key} is not uint8")));
        };
        let row = rows.len() / r.len().max(1);
        let mut hist = [[0u64; 256]; 3];
        for t in 0..r.len() {
            let at = t * row + sensor * image;
            let frame = &rows[at..at + image];
            count_pixels(&mut hist, frame);
            pngs.push(
                crate::plot::encode_png(width as u32, height as u32, frame).map_err(|e| {
                    source_err(
                        dataset,
                        format!(
                            "data/{key}: PNG of sensor {sensor}, step {}: {e}",
                            r.start + t
                        ),
                    )
                })?,
            );
        }
        hists.push((hist, r.len()));
    }
    let per_ep = hists
        .iter()
        .map(|(h, n)| FeatureStats::from_histograms(h, *n))
        .collect();
    Ok((
        pngs,
        FeatureStats::from_histograms(&total(&hists), dataset.num_steps()),
        per_ep,
    ))
}

/// Encodes every video stream, each episode starting on a key frame; their statistics.
fn write_videos(
    dataset: &Dataset,
    root: &Path,
    features: &[(String, Source)],
    ranges: &[std::ops::Range<usize>],
    fps: u32,
) -> Result<Vec<StreamStats>, ExportError> {
    let mut out = Vec::new();
    for (feature, source) in features {
        let Source::Video { key, height, width } = source else {
            continue;
        };
        let (h, w) = (*height, *width);
        let mut writer = Mp4Writer::create(&root.join(video_file(feature)), w, h, f64::from(fps))?;
        let mut hists = Vec::with_capacity(ranges.len());
        for r in ranges {
            let ArrayData::U8(rows) = dataset.read_rows(key, r.clone())? else {
                return Err(source_err(dataset, format!("data/{key} is not uint8")));
            };
            writer.key_frame();
            let mut hist = [[0u64; 256]; 3];
            for frame in rows.chunks_exact(h * w * 3) {
                count_pixels(&mut hist, frame);
                writer.frame_rgb(w, h, frame)?;
            }
            hists.push((hist, r.len()));
        }
        writer.finish()?;
        let per_ep = hists
            .iter()
            .map(|(e, n)| FeatureStats::from_histograms(e, *n))
            .collect();
        out.push((
            feature.clone(),
            FeatureStats::from_histograms(&total(&hists), dataset.num_steps()),
            per_ep,
        ));
    }
    Ok(out)
}

/// The episodes table: LeRobot's columns, each video's time range, the per-episode stats
/// and our meta/ arrays as `cgp/<key>`.
fn write_episodes_table(
    dataset: &Dataset,
    root: &Path,
    ranges: &[std::ops::Range<usize>],
    task: &str,
    videos: &[String],
    all_stats: &[StreamStats],
    fps: u32,
) -> Result<(), ExportError> {
    let e = ranges.len();
    let ints = |f: &dyn Fn(usize) -> i64| EpisodeColumn::Int((0..e).map(f).collect());
    let zeros = || EpisodeColumn::Int(vec![0; e]);
    let mut cols: Vec<(String, EpisodeColumn)> = vec![
        ("episode_index".into(), ints(&|k| k as i64)),
        (
            "tasks".into(),
            EpisodeColumn::Strings(vec![vec![task.to_owned()]; e]),
        ),
        ("length".into(), ints(&|k| ranges[k].len() as i64)),
        ("data/chunk_index".into(), zeros()),
        ("data/file_index".into(), zeros()),
        (
            "dataset_from_index".into(),
            ints(&|k| ranges[k].start as i64),
        ),
        ("dataset_to_index".into(), ints(&|k| ranges[k].end as i64)),
    ];
    let secs = |frames: usize| frames as f64 / f64::from(fps);
    for v in videos {
        cols.push((format!("videos/{v}/chunk_index"), zeros()));
        cols.push((format!("videos/{v}/file_index"), zeros()));
        cols.push((
            format!("videos/{v}/from_timestamp"),
            EpisodeColumn::Float(ranges.iter().map(|r| secs(r.start)).collect()),
        ));
        cols.push((
            format!("videos/{v}/to_timestamp"),
            EpisodeColumn::Float(ranges.iter().map(|r| secs(r.end)).collect()),
        ));
    }
    for (feature, global, per_ep) in all_stats {
        for (i, (name, _)) in global.named().iter().enumerate() {
            let integer = global.integer && (*name == "min" || *name == "max");
            cols.push((
                format!("stats/{feature}/{name}"),
                EpisodeColumn::Stat {
                    values: per_ep.iter().map(|s| s.named()[i].1.to_vec()).collect(),
                    shape: global.shape.clone(),
                    integer,
                },
            ));
        }
        cols.push((
            format!("stats/{feature}/count"),
            EpisodeColumn::Stat {
                values: per_ep.iter().map(|s| vec![s.count as f64]).collect(),
                shape: vec![1],
                integer: true,
            },
        ));
    }
    for key in dataset.meta_keys() {
        let col = match dataset.read_meta(&key)? {
            ArrayData::I64(v) if v.len() == e => EpisodeColumn::Int(v),
            ArrayData::U64(v) if v.len() == e => EpisodeColumn::UInt(v),
            ArrayData::F64(v) if v.len() == e => EpisodeColumn::Float(v),
            ArrayData::F32(v) if v.len() == e => {
                EpisodeColumn::Float(v.iter().map(|x| f64::from(*x)).collect())
            }
            _ => continue,
        };
        cols.push((format!("cgp/{key}"), col));
    }
    cols.push(("meta/episodes/chunk_index".into(), zeros()));
    cols.push(("meta/episodes/file_index".into(), zeros()));
    tables::write_episodes(&root.join(EPISODES_FILE), cols)
}
