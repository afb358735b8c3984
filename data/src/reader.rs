//! [`Dataset`]: open a dataset read-only, validate it, and read episodes or row ranges.

use std::collections::BTreeMap;
use std::ops::Range;
use std::path::{Path, PathBuf};

use serde_json::{Map, Value};

use crate::EPISODE_ENDS;
use crate::episode::{ArrayData, Episode};
use crate::error::{Error, Result};
use crate::layout;
use crate::schema::{ArraySpec, DType, DatasetSchema};
use crate::zarr_io::{self, ZArray};

/// Shape and type of one array as stored.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ArrayInfo {
    /// Element type.
    pub dtype: DType,
    /// Full shape: `[rows, ..step_shape]`.
    pub shape: Vec<usize>,
    /// Rows per chunk.
    pub chunk_steps: usize,
}

/// A validated, read-only dataset.
pub struct Dataset {
    path: PathBuf,
    attrs: Map<String, Value>,
    schema: DatasetSchema,
    data: BTreeMap<String, (ArraySpec, ZArray)>,
    meta: BTreeMap<String, (ArraySpec, ZArray)>,
    ends: Vec<i64>,
}

impl std::fmt::Debug for Dataset {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Dataset")
            .field("path", &self.path)
            .field("keys", &self.keys())
            .field("episodes", &self.ends.len())
            .finish_non_exhaustive()
    }
}

impl Dataset {
    /// Opens and validates the dataset at `path`: the root group and recorded schema, every
    /// array present with the recorded dtype/shape/chunking, `episode_ends` non-negative and
    /// non-decreasing, every `data/` array `episode_ends.last()` rows long, every `meta/`
    /// array one row per episode, and a chunk file for every chunk in each array's extent.
    ///
    /// # Errors
    /// An error naming the path or the array at fault.
    pub fn open(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref().to_owned();
        let store = layout::open_store(&path)?;
        let (attrs, schema) = layout::read_root(&path, &store)?;
        let ends_array = layout::open_checked(&store, "meta", &layout::episode_ends_spec())?;
        let ends = layout::read_episode_ends(&ends_array)?;
        let steps = ends.last().map_or(0, |&e| e.unsigned_abs());
        let open = |group: &str, specs: &[ArraySpec], rows: u64| -> Result<BTreeMap<_, _>> {
            let mut out = BTreeMap::new();
            for spec in specs {
                let array = layout::open_checked(&store, group, spec)?;
                check_len(&array, &format!("{group}/{}", spec.key), rows)?;
                out.insert(spec.key.clone(), (spec.clone(), array));
            }
            Ok(out)
        };
        let data = open("data", &schema.data, steps)?;
        let meta = open("meta", &schema.meta, ends.len() as u64)?;
        Ok(Self {
            path,
            attrs,
            schema,
            data,
            meta,
            ends,
        })
    }

    /// The dataset's root directory.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Root attributes: the writer's object plus `format`, `format_version` and `schema`.
    #[must_use]
    pub const fn attrs(&self) -> &Map<String, Value> {
        &self.attrs
    }

    /// The schema recorded at creation.
    #[must_use]
    pub const fn schema(&self) -> &DatasetSchema {
        &self.schema
    }

    /// The `data/` keys, sorted.
    #[must_use]
    pub fn keys(&self) -> Vec<String> {
        self.data.keys().cloned().collect()
    }

    /// The `meta/` keys besides `episode_ends`, sorted.
    #[must_use]
    pub fn meta_keys(&self) -> Vec<String> {
        self.meta.keys().cloned().collect()
    }

    /// Errors unless every key in `keys` is a `data/` array.
    ///
    /// # Errors
    /// [`Error::MissingKey`] naming the first missing key.
    pub fn require(&self, keys: &[&str]) -> Result<()> {
        match keys.iter().find(|k| !self.data.contains_key(**k)) {
            Some(k) => Err(self.missing(k)),
            None => Ok(()),
        }
    }

    /// Dtype, full shape and chunking of `data/<key>`.
    ///
    /// # Errors
    /// [`Error::MissingKey`].
    pub fn array_info(&self, key: &str) -> Result<ArrayInfo> {
        let (spec, array) = self.data.get(key).ok_or_else(|| self.missing(key))?;
        let rows = usize::try_from(zarr_io::rows(array))
            .map_err(|_| Error::OutOfRange(format!("data/{key}: too long")))?;
        let shape = std::iter::once(rows)
            .chain(spec.step_shape.iter().copied())
            .collect();
        Ok(ArrayInfo {
            dtype: spec.dtype,
            shape,
            chunk_steps: spec.chunk_steps,
        })
    }

    /// `meta/episode_ends`: cumulative step counts.
    #[must_use]
    pub fn episode_ends(&self) -> &[i64] {
        &self.ends
    }

    /// Number of episodes.
    #[must_use]
    pub fn num_episodes(&self) -> usize {
        self.ends.len()
    }

    /// Number of steps over all episodes.
    #[must_use]
    pub fn num_steps(&self) -> usize {
        self.ends
            .last()
            .map_or(0, |&e| usize::try_from(e).unwrap_or(usize::MAX))
    }

    /// The rows of episode `k`: `ends[k-1]..ends[k]`.
    ///
    /// # Errors
    /// [`Error::OutOfRange`] if `k >= num_episodes()`.
    pub fn episode_range(&self, k: usize) -> Result<Range<usize>> {
        let end = *self.ends.get(k).ok_or_else(|| {
            Error::OutOfRange(format!(
                "{}: episode {k} of {}",
                self.path.display(),
                self.ends.len()
            ))
        })?;
        let start = if k == 0 { 0 } else { self.ends[k - 1] };
        Ok(usize::try_from(start).unwrap_or(0)..usize::try_from(end).unwrap_or(0))
    }

    /// Rows `range` of `data/<key>`, flat row-major.
    ///
    /// # Errors
    /// [`Error::MissingKey`], [`Error::OutOfRange`], or [`Error::Chunk`] naming the array and
    /// chunk if a chunk is missing or does not decode.
    pub fn read_rows(&self, key: &str, range: Range<usize>) -> Result<ArrayData> {
        let (spec, array) = self.data.get(key).ok_or_else(|| self.missing(key))?;
        let range = range.start as u64..range.end as u64;
        zarr_io::read_rows(array, &format!("data/{key}"), spec.dtype, range)
    }

    /// All rows of `meta/<key>` (one per episode), flat.
    ///
    /// # Errors
    /// [`Error::MissingKey`] or a chunk error naming the array.
    pub fn read_meta(&self, key: &str) -> Result<ArrayData> {
        let (spec, array) = self.meta.get(key).ok_or_else(|| Error::MissingKey {
            path: self.path.clone(),
            key: format!("(meta) {key}"),
        })?;
        zarr_io::read_rows(
            array,
            &format!("meta/{key}"),
            spec.dtype,
            0..zarr_io::rows(array),
        )
    }

    /// Episode `k`: all `data/` keys over its rows, and its `meta/` values.
    ///
    /// # Errors
    /// [`Error::OutOfRange`] or a chunk error naming the array.
    pub fn read_episode(&self, k: usize) -> Result<Episode> {
        let range = self.episode_range(k)?;
        let mut episode = Episode::new(range.len());
        for key in self.data.keys() {
            episode
                .data
                .insert(key.clone(), self.read_rows(key, range.clone())?);
        }
        for (key, (spec, array)) in &self.meta {
            let rows = k as u64..k as u64 + 1;
            let value = zarr_io::read_rows(array, &format!("meta/{key}"), spec.dtype, rows)?;
            episode.meta.insert(key.clone(), value);
        }
        Ok(episode)
    }

    /// Decodes every chunk of every array: a full integrity check (open only checks that
    /// the chunk files exist).
    ///
    /// # Errors
    /// The first [`Error::Chunk`] found, naming the array and chunk.
    pub fn verify(&self) -> Result<()> {
        for (group, arrays) in [("data", &self.data), ("meta", &self.meta)] {
            for (key, (spec, array)) in arrays {
                zarr_io::verify_all(array, &format!("{group}/{key}"), spec.dtype)?;
            }
        }
        Ok(())
    }

    fn missing(&self, key: &str) -> Error {
        Error::MissingKey {
            path: self.path.clone(),
            key: key.to_owned(),
        }
    }
}

/// Errors unless `array` has exactly `rows` rows and all their chunk files.
fn check_len(array: &ZArray, name: &str, rows: u64) -> Result<()> {
    let found = zarr_io::rows(array);
    if found != rows {
        let reason = format!("{found} rows, but meta/{EPISODE_ENDS} says {rows}");
        return Err(Error::Corrupt {
            array: name.to_owned(),
            reason,
        });
    }
    zarr_io::check_chunks_exist(array, name)
}
