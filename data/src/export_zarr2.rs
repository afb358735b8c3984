//! A copy of a dataset in the Zarr v2 layout that diffusion_policy's `ReplayBuffer` opens
//! (it pins `zarr` 2, which cannot read Zarr v3).
//!
//! # Layout
//! ```text
//! OUT/.zgroup .zattrs          root group; attributes = the dataset's, plus
//!                              "exported_from" and "key_map" (exported key -> our key)
//! OUT/data/<key>/.zarray       every data/ array, as stored
//! OUT/data/action              diffusion_policy's name for `target` (a copy)
//! OUT/data/timestamp           its name for `time` (a copy)
//! OUT/data/robot0_eye_in_hand_image
//!                              robomimic's name for the wrist camera (`wristview_image`,
//!                              which it replaces); `agentview_image` is already its name
//! OUT/meta/episode_ends        int64 [E], and the other meta/ arrays
//! ```
//! Chunks: images one frame per chunk (`(1, H, W, 3)`, as diffusion_policy's real-robot
//! datasets store them), every other array whole rows of up to [`LOW_DIM_CHUNK_ELEMENTS`]
//! elements per chunk; axis 0 only, `"."` separators, C order. Compressor: numcodecs
//! `gzip` (level 3), which zarr 2 reads out of the box.
//!
//! The copy is written into `.OUT.tmp-<pid>` beside `OUT` and renamed into place when
//! complete, so an interrupted export leaves no half-written `OUT`; the next export to
//! `OUT` removes what a killed one left.

use std::io::Write;
use std::path::{Path, PathBuf};

use serde_json::{Map, Value, json};

use crate::episode::ArrayData;
use crate::error::{Error, Result};
use crate::reader::Dataset;
use crate::schema::DType;
use crate::{EPISODE_ENDS, TARGET, TIME, WRISTVIEW_IMAGE};

/// diffusion_policy's name for the action (our `target`).
pub const ZARR2_ACTION: &str = "action";
/// diffusion_policy's name for the time stamps (our `time`).
pub const ZARR2_TIMESTAMP: &str = "timestamp";
/// robomimic's name for the wrist camera (our `wristview_image`).
pub const ZARR2_EYE_IN_HAND_IMAGE: &str = "robot0_eye_in_hand_image";
/// Elements per chunk of a non-image array (about 4 MB of float32).
pub const LOW_DIM_CHUNK_ELEMENTS: usize = 1 << 20;
/// gzip level of the chunks.
const GZIP_LEVEL: u32 = 3;

/// What an export wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Zarr2Summary {
    /// The exported folder.
    pub path: PathBuf,
    /// `(exported key, our key)` of every data/ array written, in order.
    pub data_keys: Vec<(String, String)>,
    /// Episodes.
    pub episodes: usize,
    /// Rows of each data/ array.
    pub steps: usize,
    /// Bytes written.
    pub bytes: u64,
}

/// The exported data/ keys and the key each one is read from.
fn key_map(dataset: &Dataset) -> Vec<(String, String)> {
    let mut out = Vec::new();
    for key in dataset.keys() {
        let name = if key == WRISTVIEW_IMAGE {
            ZARR2_EYE_IN_HAND_IMAGE.to_owned()
        } else {
            key.clone()
        };
        out.push((name, key));
    }
    for (alias, ours) in [(ZARR2_ACTION, TARGET), (ZARR2_TIMESTAMP, TIME)] {
        if dataset.keys().iter().any(|k| k == ours) && !out.iter().any(|(n, _)| n == alias) {
            out.push((alias.to_owned(), ours.to_owned()));
        }
    }
    out
}

const fn zarr2_dtype(dtype: DType) -> &'static str {
    match dtype {
        DType::U8 => "|u1",
        DType::F32 => "<f4",
        DType::F64 => "<f8",
        DType::I64 => "<i8",
        DType::U64 => "<u8",
    }
}

fn le_bytes(data: &ArrayData) -> Vec<u8> {
    match data {
        ArrayData::U8(v) => v.clone(),
        ArrayData::F32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        ArrayData::F64(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        ArrayData::I64(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        ArrayData::U64(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
    }
}

struct Writer {
    root: PathBuf,
    bytes: u64,
}

impl Writer {
    fn file(&mut self, rel: &str, contents: &[u8]) -> Result<()> {
        let path = self.root.join(rel);
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|source| Error::Io {
                path: dir.to_owned(),
                source,
            })?;
        }
        std::fs::write(&path, contents).map_err(|source| Error::Io { path, source })?;
        self.bytes += contents.len() as u64;
        Ok(())
    }

    fn json(&mut self, rel: &str, value: &Value) -> Result<()> {
        let text = serde_json::to_vec_pretty(value).map_err(|e| Error::Io {
            path: self.root.join(rel),
            source: std::io::Error::other(e),
        })?;
        self.file(rel, &text)
    }

    fn group(&mut self, rel: &str) -> Result<()> {
        let at = if rel.is_empty() {
            ".zgroup".to_owned()
        } else {
            format!("{rel}/.zgroup")
        };
        self.json(&at, &json!({ "zarr_format": 2 }))
    }

    /// Writes one array `rel` of `shape` from its row-major little-endian `bytes`, chunked
    /// along axis 0 by `chunk_rows`.
    fn array(
        &mut self,
        rel: &str,
        dtype: DType,
        shape: &[usize],
        chunk_rows: usize,
        bytes: &[u8],
    ) -> Result<()> {
        let mut chunks = shape.to_vec();
        chunks[0] = chunk_rows.max(1);
        self.json(
            &format!("{rel}/.zarray"),
            &json!({
                "zarr_format": 2,
                "shape": shape,
                "chunks": chunks,
                "dtype": zarr2_dtype(dtype),
                "compressor": { "id": "gzip", "level": GZIP_LEVEL },
                "fill_value": 0,
                "order": "C",
                "filters": null,
                "dimension_separator": ".",
            }),
        )?;
        let row_bytes = bytes.len() / shape[0].max(1);
        let rest = ".0".repeat(shape.len() - 1);
        for (i, rows) in bytes.chunks(chunks[0] * row_bytes.max(1)).enumerate() {
            // the last chunk is padded to the full chunk size, as zarr 2 stores it
            let mut full = rows.to_vec();
            full.resize(chunks[0] * row_bytes, 0);
            let mut gz =
                flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::new(GZIP_LEVEL));
            gz.write_all(&full)
                .and_then(|()| gz.try_finish())
                .map_err(|source| Error::Io {
                    path: self.root.join(rel),
                    source,
                })?;
            let encoded = gz.finish().map_err(|source| Error::Io {
                path: self.root.join(rel),
                source,
            })?;
            self.file(&format!("{rel}/{i}{rest}"), &encoded)?;
        }
        Ok(())
    }
}

/// Rows per chunk of an array whose rows are `row_len` elements and shaped `step_shape`.
fn chunk_rows(step_shape: &[usize], row_len: usize) -> usize {
    if step_shape.len() == 3 && step_shape[2] == 3 {
        1
    } else {
        (LOW_DIM_CHUNK_ELEMENTS / row_len.max(1)).max(1)
    }
}

/// The temporary folder an export to `out` is written into (`.OUT.tmp-<pid>` beside it,
/// renamed to `out` when complete), after removing what killed exports to `out` left.
///
/// # Errors
/// [`Error::AlreadyExists`] if `out` exists.
pub fn stage_export(out: &Path) -> Result<PathBuf> {
    if out.exists() {
        return Err(Error::AlreadyExists(out.to_owned()));
    }
    let name = out
        .file_name()
        .map_or_else(|| "export".into(), |n| n.to_string_lossy().into_owned());
    // a killed export's temporaries (any process's) go first
    let stale = format!(".{name}.tmp-");
    let parent = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    for entry in std::fs::read_dir(parent).into_iter().flatten().flatten() {
        if entry.file_name().to_string_lossy().starts_with(&stale) {
            let _ = std::fs::remove_dir_all(entry.path());
        }
    }
    Ok(out.with_file_name(format!("{stale}{}", std::process::id())))
}

/// Writes `dataset` to `out` in diffusion_policy's Zarr v2 layout (see the module doc).
///
/// # Errors
/// [`Error::AlreadyExists`] if `out` exists, or an error naming the array or file at fault.
pub fn export_zarr2(dataset: &Dataset, out: &Path) -> Result<Zarr2Summary> {
    let tmp = stage_export(out)?;
    let mut w = Writer {
        root: tmp.clone(),
        bytes: 0,
    };
    let keys = key_map(dataset);
    let mut attrs: Map<String, Value> = dataset.attrs().clone();
    attrs.insert(
        "exported_from".into(),
        Value::String(dataset.path().display().to_string()),
    );
    attrs.insert(
        "key_map".into(),
        Value::Object(
            keys.iter()
                .map(|(n, k)| (format!("data/{n}"), Value::String(format!("data/{k}"))))
                .collect(),
        ),
    );
    w.group("")?;
    w.json(".zattrs", &Value::Object(attrs))?;
    w.group("data")?;
    w.group("meta")?;
    let steps = dataset.num_steps();
    for (exported, ours) in &keys {
        let info = dataset.array_info(ours)?;
        let data = dataset.read_rows(ours, 0..steps)?;
        let row_len: usize = info.shape[1..].iter().product();
        w.array(
            &format!("data/{exported}"),
            info.dtype,
            &info.shape,
            chunk_rows(&info.shape[1..], row_len).min(steps.max(1)),
            &le_bytes(&data),
        )?;
    }
    let ends = ArrayData::I64(dataset.episode_ends().to_vec());
    let e = dataset.num_episodes();
    w.array(
        &format!("meta/{EPISODE_ENDS}"),
        DType::I64,
        &[e],
        e.max(1),
        &le_bytes(&ends),
    )?;
    for key in dataset.meta_keys() {
        let data = dataset.read_meta(&key)?;
        let spec = dataset
            .schema()
            .meta_spec(&key)
            .ok_or_else(|| Error::MissingKey {
                path: dataset.path().to_owned(),
                key: format!("meta/{key}"),
            })?;
        let mut shape = vec![e];
        shape.extend(&spec.step_shape);
        w.array(
            &format!("meta/{key}"),
            spec.dtype,
            &shape,
            e.max(1),
            &le_bytes(&data),
        )?;
    }
    std::fs::rename(&tmp, out).map_err(|source| Error::Io {
        path: out.to_owned(),
        source,
    })?;
    Ok(Zarr2Summary {
        path: out.to_owned(),
        data_keys: keys,
        episodes: e,
        steps,
        bytes: w.bytes,
    })
}
