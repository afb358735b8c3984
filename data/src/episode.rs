//! Typed buffers and the [`Episode`] they make up: what is appended and what is read back.

use std::collections::BTreeMap;

use crate::error::{Error, Result};
use crate::schema::{ArraySpec, DType, DatasetSchema};

/// A flat, row-major buffer of one dtype: `rows × prod(step_shape)` elements.
#[derive(Debug, Clone, PartialEq)]
pub enum ArrayData {
    /// `uint8` elements.
    U8(Vec<u8>),
    /// `float32` elements.
    F32(Vec<f32>),
    /// `float64` elements.
    F64(Vec<f64>),
    /// `int64` elements.
    I64(Vec<i64>),
    /// `uint64` elements.
    U64(Vec<u64>),
}

impl ArrayData {
    /// The buffer's dtype.
    #[must_use]
    pub const fn dtype(&self) -> DType {
        match self {
            Self::U8(_) => DType::U8,
            Self::F32(_) => DType::F32,
            Self::F64(_) => DType::F64,
            Self::I64(_) => DType::I64,
            Self::U64(_) => DType::U64,
        }
    }

    /// Number of elements.
    #[must_use]
    pub fn len(&self) -> usize {
        match self {
            Self::U8(v) => v.len(),
            Self::F32(v) => v.len(),
            Self::F64(v) => v.len(),
            Self::I64(v) => v.len(),
            Self::U64(v) => v.len(),
        }
    }

    /// Whether the buffer has no elements.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The elements as `u8`, if that is the dtype.
    #[must_use]
    pub fn as_u8(&self) -> Option<&[u8]> {
        if let Self::U8(v) = self {
            Some(v)
        } else {
            None
        }
    }

    /// The elements as `f32`, if that is the dtype.
    #[must_use]
    pub fn as_f32(&self) -> Option<&[f32]> {
        if let Self::F32(v) = self {
            Some(v)
        } else {
            None
        }
    }

    /// The elements as `f64`, if that is the dtype.
    #[must_use]
    pub fn as_f64(&self) -> Option<&[f64]> {
        if let Self::F64(v) = self {
            Some(v)
        } else {
            None
        }
    }

    /// The elements as `i64`, if that is the dtype.
    #[must_use]
    pub fn as_i64(&self) -> Option<&[i64]> {
        if let Self::I64(v) = self {
            Some(v)
        } else {
            None
        }
    }

    /// The elements as `u64`, if that is the dtype.
    #[must_use]
    pub fn as_u64(&self) -> Option<&[u64]> {
        if let Self::U64(v) = self {
            Some(v)
        } else {
            None
        }
    }
}

/// One episode: `steps` rows of every `data/` array and one row of every `meta/` array.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Episode {
    /// Number of time steps.
    pub steps: usize,
    /// Per-step buffers by key (`state`, `target`, ...), each `steps × row_len` long.
    pub data: BTreeMap<String, ArrayData>,
    /// Per-episode values by key (`episode_seed`, ...), each `row_len` long (1 for scalars).
    pub meta: BTreeMap<String, ArrayData>,
}

impl Episode {
    /// An empty episode of `steps` steps; add buffers with [`Self::with_data`] / [`Self::with_meta`].
    #[must_use]
    pub fn new(steps: usize) -> Self {
        Self {
            steps,
            ..Self::default()
        }
    }

    /// Adds (or replaces) the per-step buffer of `key`.
    #[must_use]
    pub fn with_data(mut self, key: &str, data: ArrayData) -> Self {
        self.data.insert(key.to_owned(), data);
        self
    }

    /// Adds (or replaces) the per-episode value of `key`.
    #[must_use]
    pub fn with_meta(mut self, key: &str, value: ArrayData) -> Self {
        self.meta.insert(key.to_owned(), value);
        self
    }

    /// Checks the episode against `schema`: every key present, no unknown key, dtypes match,
    /// lengths are `steps × row_len` (data) or `row_len` (meta), and `steps > 0`.
    ///
    /// # Errors
    /// [`Error::InvalidEpisode`] naming the key.
    pub fn validate(&self, schema: &DatasetSchema) -> Result<()> {
        if self.steps == 0 {
            return Err(invalid(
                "steps",
                "an episode must have at least one step".into(),
            ));
        }
        check_group("data", &self.data, &schema.data, self.steps)?;
        check_group("meta", &self.meta, &schema.meta, 1)
    }
}

fn invalid(key: &str, reason: String) -> Error {
    Error::InvalidEpisode {
        key: key.to_owned(),
        reason,
    }
}

fn check_group(
    group: &str,
    buffers: &BTreeMap<String, ArrayData>,
    specs: &[ArraySpec],
    rows: usize,
) -> Result<()> {
    for spec in specs {
        let name = format!("{group}/{}", spec.key);
        let Some(buf) = buffers.get(&spec.key) else {
            return Err(invalid(&name, "missing from the episode".into()));
        };
        if buf.dtype() != spec.dtype {
            let reason = format!("dtype: expected {}, got {}", spec.dtype, buf.dtype());
            return Err(invalid(&name, reason));
        }
        let want = rows.checked_mul(spec.row_len());
        if want != Some(buf.len()) {
            let reason = format!(
                "length: expected {rows} rows × {:?} = {} elements, got {}",
                spec.step_shape,
                want.map_or_else(|| "overflow".to_owned(), |w| w.to_string()),
                buf.len()
            );
            return Err(invalid(&name, reason));
        }
    }
    if let Some(extra) = buffers.keys().find(|k| !specs.iter().any(|s| &s.key == *k)) {
        return Err(invalid(
            &format!("{group}/{extra}"),
            "not in the schema".into(),
        ));
    }
    Ok(())
}
