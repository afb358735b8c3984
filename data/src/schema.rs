//! The caller-supplied description of a dataset: which arrays, their dtypes, per-step shapes
//! and chunking. The schema is stored in the root group's attributes, so a reader knows which
//! arrays must exist.

use serde::{Deserialize, Serialize};

use crate::EPISODE_ENDS;
use crate::error::{Error, Result};

/// Element type of an array. The names match Zarr v3 / numpy (`uint8`, `float32`, ...).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DType {
    /// `uint8` (images, tactile frames).
    U8,
    /// `float32` (state, action, tactile vectors).
    F32,
    /// `float64` (time).
    F64,
    /// `int64` (episode ends, indices).
    I64,
    /// `uint64` (seeds).
    U64,
}

impl DType {
    /// The Zarr v3 data type name.
    #[must_use]
    pub const fn zarr_name(self) -> &'static str {
        match self {
            Self::U8 => "uint8",
            Self::F32 => "float32",
            Self::F64 => "float64",
            Self::I64 => "int64",
            Self::U64 => "uint64",
        }
    }

    /// The dtype with Zarr v3 name `name`, if it is one this crate handles.
    #[must_use]
    pub fn from_zarr_name(name: &str) -> Option<Self> {
        [Self::U8, Self::F32, Self::F64, Self::I64, Self::U64]
            .into_iter()
            .find(|d| d.zarr_name() == name)
    }
}

impl std::fmt::Display for DType {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.zarr_name())
    }
}

/// One array of the dataset: `data/<key>` has shape `[steps, ..step_shape]`,
/// `meta/<key>` has shape `[episodes, ..step_shape]`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ArraySpec {
    /// Array name inside `data/` or `meta/` (e.g. `state`).
    pub key: String,
    /// Element type.
    pub dtype: DType,
    /// Shape of one row (one step, or one episode for meta arrays); `[]` for a scalar.
    pub step_shape: Vec<usize>,
    /// Rows per chunk along axis 0; the other axes are one chunk each.
    pub chunk_steps: usize,
}

impl ArraySpec {
    /// Default rows per chunk for small per-step arrays (state, action, time).
    pub const DEFAULT_CHUNK_STEPS: usize = 64;
    /// Default rows per chunk for image-sized rows (cameras, tactile images).
    pub const DEFAULT_IMAGE_CHUNK_STEPS: usize = 16;

    /// A spec with [`Self::DEFAULT_CHUNK_STEPS`] rows per chunk.
    #[must_use]
    pub fn new(key: &str, dtype: DType, step_shape: &[usize]) -> Self {
        Self {
            key: key.to_owned(),
            dtype,
            step_shape: step_shape.to_vec(),
            chunk_steps: Self::DEFAULT_CHUNK_STEPS,
        }
    }

    /// The same spec with `chunk_steps` rows per chunk.
    #[must_use]
    pub fn with_chunk_steps(mut self, chunk_steps: usize) -> Self {
        self.chunk_steps = chunk_steps;
        self
    }

    /// Number of elements in one row: the product of `step_shape` (1 for a scalar).
    #[must_use]
    pub fn row_len(&self) -> usize {
        self.step_shape.iter().product()
    }
}

/// The arrays of a dataset. `meta/episode_ends` is always present and must not be listed.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct DatasetSchema {
    /// Per-step arrays under `data/`.
    pub data: Vec<ArraySpec>,
    /// Per-episode arrays under `meta/` (besides `episode_ends`).
    pub meta: Vec<ArraySpec>,
}

impl DatasetSchema {
    /// Checks keys are unique, non-empty path-safe names, `episode_ends` is not redeclared,
    /// chunk sizes and row sizes are non-zero.
    ///
    /// # Errors
    /// [`Error::InvalidSchema`] naming the offending key.
    pub fn validate(&self) -> Result<()> {
        for (group, specs) in [("data", &self.data), ("meta", &self.meta)] {
            let mut seen = std::collections::BTreeSet::new();
            for spec in specs {
                let name = format!("{group}/{}", spec.key);
                let bad = |reason: &str| Error::InvalidSchema {
                    key: name.clone(),
                    reason: reason.to_owned(),
                };
                if !valid_key(&spec.key) {
                    return Err(bad(
                        "key must be non-empty ASCII letters, digits, '_' or '-'",
                    ));
                }
                if !seen.insert(spec.key.as_str()) {
                    return Err(bad("declared twice"));
                }
                if group == "meta" && spec.key == EPISODE_ENDS {
                    return Err(bad("reserved: episode_ends is written by the crate"));
                }
                if spec.chunk_steps == 0 {
                    return Err(bad("chunk_steps must be at least 1"));
                }
                if spec.row_len() == 0 {
                    return Err(bad("step_shape has a zero-sized axis"));
                }
            }
        }
        Ok(())
    }

    /// The spec of `data/<key>`.
    #[must_use]
    pub fn data_spec(&self, key: &str) -> Option<&ArraySpec> {
        self.data.iter().find(|s| s.key == key)
    }

    /// The spec of `meta/<key>` (not `episode_ends`).
    #[must_use]
    pub fn meta_spec(&self, key: &str) -> Option<&ArraySpec> {
        self.meta.iter().find(|s| s.key == key)
    }

    /// Compares with the schema found on disk; the error names the first key that differs.
    ///
    /// # Errors
    /// [`Error::SchemaMismatch`] naming the key and what differs.
    pub fn check_matches(&self, found: &Self) -> Result<()> {
        for (group, want, have) in [
            ("data", &self.data, &found.data),
            ("meta", &self.meta, &found.meta),
        ] {
            for spec in want {
                let key = format!("{group}/{}", spec.key);
                let Some(other) = have.iter().find(|s| s.key == spec.key) else {
                    return Err(mismatch(key, "not in the dataset on disk".to_owned()));
                };
                if let Some(reason) = spec_difference(spec, other) {
                    return Err(mismatch(key, reason));
                }
            }
            if let Some(extra) = have.iter().find(|s| !want.iter().any(|w| w.key == s.key)) {
                let key = format!("{group}/{}", extra.key);
                return Err(mismatch(
                    key,
                    "in the dataset on disk but not in the schema".into(),
                ));
            }
        }
        Ok(())
    }
}

fn mismatch(key: String, reason: String) -> Error {
    Error::SchemaMismatch { key, reason }
}

/// What differs between the expected spec `want` and the found spec `have`, if anything.
pub(crate) fn spec_difference(want: &ArraySpec, have: &ArraySpec) -> Option<String> {
    if want.dtype != have.dtype {
        return Some(format!(
            "dtype: expected {}, found {}",
            want.dtype, have.dtype
        ));
    }
    if want.step_shape != have.step_shape {
        return Some(format!(
            "step shape: expected {:?}, found {:?}",
            want.step_shape, have.step_shape
        ));
    }
    if want.chunk_steps != have.chunk_steps {
        return Some(format!(
            "chunk_steps: expected {}, found {}",
            want.chunk_steps, have.chunk_steps
        ));
    }
    None
}

fn valid_key(key: &str) -> bool {
    !key.is_empty()
        && key
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
}
