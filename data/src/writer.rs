//! [`DatasetWriter`]: create a dataset, or resume one, and append episodes atomically.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::EPISODE_ENDS;
use crate::episode::{ArrayData, Episode};
use crate::error::{Error, Result};
use crate::layout::{self, array_path};
use crate::schema::{ArraySpec, DatasetSchema};
use crate::store::AtomicFsStore;
use crate::zarr_io::{self, ChunkCodec, ZArray};

/// Appends episodes to a dataset (see the crate docs for the commit protocol).
pub struct DatasetWriter {
    path: PathBuf,
    schema: DatasetSchema,
    /// `data/<key>` arrays, in schema order.
    data: Vec<ZArray>,
    /// `meta/<key>` arrays (not `episode_ends`), in schema order.
    meta: Vec<ZArray>,
    ends_array: ZArray,
    ends: Vec<i64>,
}

impl std::fmt::Debug for DatasetWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DatasetWriter")
            .field("path", &self.path)
            .field("episodes", &self.ends.len())
            .field("steps", &self.num_steps())
            .finish_non_exhaustive()
    }
}

impl DatasetWriter {
    /// Creates a new, empty dataset at `path` with `schema` and root attributes `attrs`
    /// (a JSON object; `format`, `format_version` and `schema` are reserved).
    ///
    /// # Errors
    /// [`Error::AlreadyExists`] if `path` exists (use [`Self::resume`]), [`Error::Io`] naming
    /// the path if it cannot be created, [`Error::InvalidSchema`] / [`Error::InvalidAttrs`].
    pub fn create(
        path: impl AsRef<Path>,
        schema: DatasetSchema,
        attrs: serde_json::Value,
    ) -> Result<Self> {
        Self::create_with_codec(path, schema, attrs, ChunkCodec::DEFAULT)
    }

    /// As [`Self::create`], with the chunks compressed by `codec` (readers need not know:
    /// the codec is in each array's metadata).
    ///
    /// # Errors
    /// As [`Self::create`].
    pub fn create_with_codec(
        path: impl AsRef<Path>,
        schema: DatasetSchema,
        attrs: serde_json::Value,
        codec: ChunkCodec,
    ) -> Result<Self> {
        let path = path.as_ref().to_owned();
        schema.validate()?;
        let root_attrs = layout::root_attrs(attrs, &schema)?;
        if std::fs::symlink_metadata(&path).is_ok() {
            return Err(Error::AlreadyExists(path));
        }
        std::fs::create_dir_all(&path).map_err(|e| Error::io(&path, e))?;
        let store = layout::open_store(&path)?;
        layout::create_groups(&store)?;
        let create = |group: &str, spec: &ArraySpec| {
            zarr_io::create_array(&store, &array_path(group, &spec.key), spec, codec)
        };
        let data = schema
            .data
            .iter()
            .map(|s| create("data", s))
            .collect::<Result<_>>()?;
        let meta = schema
            .meta
            .iter()
            .map(|s| create("meta", s))
            .collect::<Result<_>>()?;
        let ends_array = create("meta", &layout::episode_ends_spec())?;
        // The root group last: until it exists the directory is not a dataset.
        layout::store_root(&store, root_attrs)?;
        Ok(Self {
            path,
            schema,
            data,
            meta,
            ends_array,
            ends: Vec::new(),
        })
    }

    /// Opens the dataset at `path` to append to it. The schema on disk must equal `schema`
    /// (the error names the first key that differs). Rows left by an interrupted append
    /// (beyond the committed `episode_ends`) are truncated away.
    ///
    /// # Errors
    /// [`Error::SchemaMismatch`] naming the key, [`Error::NotADataset`], [`Error::Corrupt`] if
    /// an array is shorter than the committed length, or any open error.
    pub fn resume(path: impl AsRef<Path>, schema: &DatasetSchema) -> Result<Self> {
        let path = path.as_ref().to_owned();
        schema.validate()?;
        // a killed writer's half-written temporaries (never part of the dataset)
        crate::store::remove_stale_temporaries(&path).map_err(|source| Error::Io {
            path: path.clone(),
            source,
        })?;
        let store = layout::open_store(&path)?;
        let (_, stored) = layout::read_root(&path, &store)?;
        schema.check_matches(&stored)?;
        let data = open_group(&store, "data", schema)?;
        let meta = open_group(&store, "meta", schema)?;
        let ends_array = layout::open_checked(&store, "meta", &layout::episode_ends_spec())?;
        let ends = layout::read_episode_ends(&ends_array)?;
        let mut writer = Self {
            path,
            schema: schema.clone(),
            data,
            meta,
            ends_array,
            ends,
        };
        writer.roll_back_uncommitted()?;
        Ok(writer)
    }

    /// The dataset's root directory.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The schema being written.
    #[must_use]
    pub const fn schema(&self) -> &DatasetSchema {
        &self.schema
    }

    /// Number of committed episodes.
    #[must_use]
    pub fn num_episodes(&self) -> usize {
        self.ends.len()
    }

    /// Sets the root attribute `key` to `value` (e.g. collection statistics at the end of
    /// a run). The root metadata file is replaced atomically; the data are untouched.
    ///
    /// # Errors
    /// [`Error::InvalidAttrs`] for a reserved key, or a store error.
    pub fn update_attrs(&mut self, key: &str, value: serde_json::Value) -> Result<()> {
        if layout::RESERVED_ATTRS.contains(&key) {
            return Err(Error::InvalidAttrs(format!(
                "'{key}' is reserved for the crate"
            )));
        }
        let store = layout::open_store(&self.path)?;
        let (mut attrs, _) = layout::read_root(&self.path, &store)?;
        attrs.insert(key.to_owned(), value);
        layout::store_root(&store, attrs)
    }

    /// Number of committed steps (`episode_ends.last()`, 0 when empty).
    #[must_use]
    pub fn num_steps(&self) -> usize {
        self.ends
            .last()
            .map_or(0, |&e| usize::try_from(e).unwrap_or(usize::MAX))
    }

    /// Validates `episode` against the schema and appends it: all `data/` rows, then the
    /// `meta/` values, then the new `meta/episode_ends` entry (the commit point). On an I/O
    /// error the partial append is rolled back, as a resume would.
    ///
    /// # Errors
    /// [`Error::InvalidEpisode`] naming the key (nothing is written), or a write error.
    pub fn append_episode(&mut self, episode: &Episode) -> Result<()> {
        episode.validate(&self.schema)?;
        let result = self
            .write_uncommitted(episode)
            .and_then(|()| self.commit(episode.steps));
        if let Err(err) = result {
            // Best effort: a failed rollback is repaired by the next resume all the same.
            let _ = self.roll_back_uncommitted();
            return Err(err);
        }
        Ok(())
    }

    /// Writes the episode's `data/` and `meta/` rows without committing them.
    fn write_uncommitted(&mut self, episode: &Episode) -> Result<()> {
        for (spec, array) in self.schema.data.iter().zip(&mut self.data) {
            let buf = episode
                .data
                .get(&spec.key)
                .ok_or_else(|| missing("data", &spec.key))?;
            zarr_io::append_rows(array, &format!("data/{}", spec.key), buf)?;
        }
        for (spec, array) in self.schema.meta.iter().zip(&mut self.meta) {
            let buf = episode
                .meta
                .get(&spec.key)
                .ok_or_else(|| missing("meta", &spec.key))?;
            zarr_io::append_rows(array, &format!("meta/{}", spec.key), buf)?;
        }
        Ok(())
    }

    /// Appends the new end to `meta/episode_ends`: once its metadata is renamed into place
    /// the episode is committed.
    fn commit(&mut self, steps: usize) -> Result<()> {
        let steps =
            i64::try_from(steps).map_err(|_| Error::OutOfRange("episode too long".into()))?;
        let end = self.ends.last().copied().unwrap_or(0) + steps;
        let name = format!("meta/{EPISODE_ENDS}");
        zarr_io::append_rows(&mut self.ends_array, &name, &ArrayData::I64(vec![end]))?;
        self.ends.push(end);
        Ok(())
    }

    /// Truncates every array back to the committed length; errors if one is shorter.
    fn roll_back_uncommitted(&mut self) -> Result<()> {
        let steps = self.num_steps() as u64;
        let episodes = self.ends.len() as u64;
        let groups = [
            ("data", &self.schema.data, &mut self.data, steps),
            ("meta", &self.schema.meta, &mut self.meta, episodes),
        ];
        for (group, specs, arrays, keep) in groups {
            for (spec, array) in specs.iter().zip(arrays.iter_mut()) {
                let name = format!("{group}/{}", spec.key);
                let rows = zarr_io::rows(array);
                if rows < keep {
                    let reason =
                        format!("{rows} rows, but {keep} are committed in meta/{EPISODE_ENDS}");
                    return Err(Error::Corrupt {
                        array: name,
                        reason,
                    });
                }
                if rows > keep {
                    zarr_io::truncate_rows(array, &name, keep)?;
                }
                zarr_io::check_chunks_exist(array, &name)?;
            }
        }
        let name = format!("meta/{EPISODE_ENDS}");
        if zarr_io::rows(&self.ends_array) > episodes {
            zarr_io::truncate_rows(&mut self.ends_array, &name, episodes)?;
        }
        zarr_io::check_chunks_exist(&self.ends_array, &name)
    }

    /// Test hook: the first half of an append, as if the process died before the commit.
    #[cfg(test)]
    pub(crate) fn append_without_commit(&mut self, episode: &Episode) -> Result<()> {
        episode.validate(&self.schema)?;
        self.write_uncommitted(episode)
    }
}

fn missing(group: &str, key: &str) -> Error {
    Error::InvalidEpisode {
        key: format!("{group}/{key}"),
        reason: "missing from the episode".into(),
    }
}

fn open_group(
    store: &Arc<AtomicFsStore>,
    group: &str,
    schema: &DatasetSchema,
) -> Result<Vec<ZArray>> {
    let specs = if group == "data" {
        &schema.data
    } else {
        &schema.meta
    };
    specs
        .iter()
        .map(|s| layout::open_checked(store, group, s))
        .collect()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use crate::{DType, Dataset};

    fn schema() -> DatasetSchema {
        DatasetSchema {
            data: vec![
                ArraySpec::new("state", DType::F32, &[3]).with_chunk_steps(4),
                ArraySpec::new("image", DType::U8, &[2, 2, 3]).with_chunk_steps(2),
            ],
            meta: vec![ArraySpec::new("episode_seed", DType::U64, &[])],
        }
    }

    fn episode(seed: u64, steps: usize) -> Episode {
        let state = (0..steps * 3)
            .map(|i| (seed * 100 + i as u64) as f32)
            .collect();
        let image = (0..steps * 12)
            .map(|i| (seed as usize * 31 + i) as u8)
            .collect();
        Episode::new(steps)
            .with_data("state", ArrayData::F32(state))
            .with_data("image", ArrayData::U8(image))
            .with_meta("episode_seed", ArrayData::U64(vec![seed]))
    }

    #[test]
    fn interrupted_append_is_rolled_back_on_resume() {
        let path = std::env::temp_dir().join(format!("cgp-data-interrupt-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&path);
        let mut w = DatasetWriter::create(&path, schema(), serde_json::json!({})).unwrap();
        w.append_episode(&episode(1, 3)).unwrap();
        w.append_episode(&episode(2, 2)).unwrap();
        // "Crash": 7 rows of data and a seed are written, episode_ends is not.
        w.append_without_commit(&episode(99, 7)).unwrap();
        drop(w);
        // A reader sees the inconsistency and names the array rather than guessing.
        let err = Dataset::open(&path).unwrap_err();
        assert!(err.to_string().contains("data/state"), "{err}");

        let mut w = DatasetWriter::resume(&path, &schema()).unwrap();
        assert_eq!((w.num_episodes(), w.num_steps()), (2, 5));
        w.append_episode(&episode(3, 4)).unwrap();
        drop(w);

        let ds = Dataset::open(&path).unwrap();
        assert_eq!(ds.episode_ends(), [3, 5, 9]);
        assert_eq!(ds.array_info("image").unwrap().shape, [9, 2, 2, 3]);
        for (k, (seed, steps)) in [(1, 3), (2, 2), (3, 4)].into_iter().enumerate() {
            assert_eq!(
                ds.read_episode(k).unwrap(),
                episode(seed, steps),
                "episode {k}"
            );
        }
        assert_eq!(
            ds.read_meta("episode_seed").unwrap(),
            ArrayData::U64(vec![1, 2, 3])
        );
        // Chunks left wholly beyond the extent by the interrupted append were erased.
        assert!(!path.join("data/image/c/5/0/0/0").exists());
        ds.verify().unwrap();
        std::fs::remove_dir_all(&path).unwrap();
    }
}
