//! Thin typed layer over zarrs: create/open arrays from an [`ArraySpec`], append, truncate and
//! read rows chunk by chunk so that every failure names the array and the chunk.

use std::ops::Range;
use std::sync::Arc;

use zarrs::array::codec::{GzipCodec, ZstdCodec};
use zarrs::array::data_type;
use zarrs::array::{Array, ArrayBuilder, ArrayMetadata, ArraySubset, CodecOptions, FillValue};
use zarrs::storage::ReadableStorageTraits;

use crate::episode::ArrayData;
use crate::error::{Error, Result};
use crate::schema::{ArraySpec, DType};
use crate::store::AtomicFsStore;

/// A zarrs array on the atomic filesystem store.
pub(crate) type ZArray = Array<AtomicFsStore>;

/// How chunks are compressed. Python zarr 3 reads both (numcodecs bundles zstd).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChunkCodec {
    /// gzip at this level (1–9).
    Gzip(u32),
    /// zstd at this level (1–22).
    Zstd(i32),
}

impl ChunkCodec {
    /// What datasets are written with: zstd level 3. Measured by `cgp bench dataset` on a
    /// 60-demo box-flip dataset against gzip 3 (the earlier default): 44 % smaller, a
    /// third less write time, twice as fast to read in Rust, and read by Python zarr 3
    /// (README, "Tasks, demonstrators and demo datasets").
    pub const DEFAULT: Self = Self::Zstd(3);
}

impl std::fmt::Display for ChunkCodec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Gzip(l) => write!(f, "gzip level {l}"),
            Self::Zstd(l) => write!(f, "zstd level {l}"),
        }
    }
}

/// Codec options: all chunks are stored, even all-zero ones, so that a missing chunk file is
/// always an error (zarrs would otherwise skip fill-value chunks and read them back as zeros).
fn codec_options() -> CodecOptions {
    CodecOptions::default().with_store_empty_chunks(true)
}

/// Creates `path` (e.g. `/data/state`) with zero rows and writes its metadata.
pub(crate) fn create_array(
    store: &Arc<AtomicFsStore>,
    path: &str,
    spec: &ArraySpec,
    codec: ChunkCodec,
) -> Result<ZArray> {
    let name = path.trim_start_matches('/');
    let (dt, fill) = match spec.dtype {
        DType::U8 => (data_type::uint8(), FillValue::from(0u8)),
        DType::F32 => (data_type::float32(), FillValue::from(0f32)),
        DType::F64 => (data_type::float64(), FillValue::from(0f64)),
        DType::I64 => (data_type::int64(), FillValue::from(0i64)),
        DType::U64 => (data_type::uint64(), FillValue::from(0u64)),
    };
    let shape: Vec<u64> = std::iter::once(0)
        .chain(spec.step_shape.iter().map(|&d| d as u64))
        .collect();
    let mut chunk = shape.clone();
    chunk[0] = spec.chunk_steps as u64;
    let codec: Arc<dyn zarrs::array::BytesToBytesCodecTraits> = match codec {
        ChunkCodec::Gzip(level) => {
            Arc::new(GzipCodec::new(level).map_err(|e| Error::zarr(name, e))?)
        }
        ChunkCodec::Zstd(level) => Arc::new(ZstdCodec::new(level, false)),
    };
    let array = ArrayBuilder::new(shape, chunk, dt, fill)
        .bytes_to_bytes_codecs(vec![codec])
        .build(store.clone(), path)
        .map_err(|e| Error::zarr(name, e))?;
    array.store_metadata().map_err(|e| Error::zarr(name, e))?;
    Ok(array)
}

/// Opens an existing array; a missing or unparsable `zarr.json` is an error naming it.
pub(crate) fn open_array(store: &Arc<AtomicFsStore>, path: &str) -> Result<ZArray> {
    let name = path.trim_start_matches('/');
    Array::open(store.clone(), path)
        .map_err(|e| Error::zarr(name, format!("cannot open array metadata: {e}")))
}

/// The spec that describes `array` as found on disk (`key` is its name in its group).
pub(crate) fn spec_of(array: &ZArray, name: &str, key: &str) -> Result<ArraySpec> {
    let ArrayMetadata::V3(meta) = array.metadata() else {
        return Err(corrupt(name, "not a Zarr v3 array"));
    };
    let dtype = DType::from_zarr_name(meta.data_type.name()).ok_or_else(|| {
        corrupt(
            name,
            &format!("unsupported dtype {}", meta.data_type.name()),
        )
    })?;
    let grid = serde_json::to_value(&meta.chunk_grid).map_err(|e| Error::zarr(name, e))?;
    let chunk_steps = grid
        .pointer("/configuration/chunk_shape/0")
        .and_then(serde_json::Value::as_u64)
        .ok_or_else(|| corrupt(name, "not a regular chunk grid"))?;
    let step_shape = array
        .shape()
        .iter()
        .skip(1)
        .map(|&d| to_usize(name, d))
        .collect::<Result<_>>()?;
    Ok(ArraySpec {
        key: key.to_owned(),
        dtype,
        step_shape,
        chunk_steps: to_usize(name, chunk_steps)?,
    })
}

/// Number of rows (axis 0) of `array`.
pub(crate) fn rows(array: &ZArray) -> u64 {
    array.shape().first().copied().unwrap_or(0)
}

/// Appends `data` (whole rows) after the current rows: chunks first, then the metadata with
/// the new shape, so the array only grows on disk once its rows are there.
pub(crate) fn append_rows(array: &mut ZArray, name: &str, data: &ArrayData) -> Result<()> {
    let old = rows(array);
    let row_len: u64 = array.shape().iter().skip(1).product();
    let added = data.len() as u64 / row_len.max(1);
    let mut shape = array.shape().to_vec();
    shape[0] = old + added;
    let ranges: Vec<Range<u64>> = shape
        .iter()
        .enumerate()
        .map(|(i, &d)| if i == 0 { old..old + added } else { 0..d })
        .collect();
    array.set_shape(shape).map_err(|e| Error::zarr(name, e))?;
    let subset = ArraySubset::new_with_ranges(&ranges);
    let opts = codec_options();
    let stored = match data {
        ArrayData::U8(v) => array.store_array_subset_opt(&subset, v.as_slice(), &opts),
        ArrayData::F32(v) => array.store_array_subset_opt(&subset, v.as_slice(), &opts),
        ArrayData::F64(v) => array.store_array_subset_opt(&subset, v.as_slice(), &opts),
        ArrayData::I64(v) => array.store_array_subset_opt(&subset, v.as_slice(), &opts),
        ArrayData::U64(v) => array.store_array_subset_opt(&subset, v.as_slice(), &opts),
    };
    stored.map_err(|e| Error::zarr(name, format!("writing rows {old}..{}: {e}", old + added)))?;
    array.store_metadata().map_err(|e| Error::zarr(name, e))
}

/// Shrinks `array` to `keep` rows (metadata first) and erases the chunks wholly beyond it.
pub(crate) fn truncate_rows(array: &mut ZArray, name: &str, keep: u64) -> Result<()> {
    let old = rows(array);
    let chunk_steps = chunk_steps(array, name)?;
    let mut shape = array.shape().to_vec();
    shape[0] = keep;
    array.set_shape(shape).map_err(|e| Error::zarr(name, e))?;
    array.store_metadata().map_err(|e| Error::zarr(name, e))?;
    for c in keep.div_ceil(chunk_steps)..old.div_ceil(chunk_steps) {
        array
            .erase_chunk(&chunk_index(array, c))
            .map_err(|e| Error::zarr(name, e))?;
    }
    Ok(())
}

/// Errors unless every chunk holding rows `0..rows` has a file in the store.
pub(crate) fn check_chunks_exist(array: &ZArray, name: &str) -> Result<()> {
    let chunk_steps = chunk_steps(array, name)?;
    for c in 0..rows(array).div_ceil(chunk_steps) {
        check_chunk(array, name, c)?;
    }
    Ok(())
}

fn check_chunk(array: &ZArray, name: &str, c: u64) -> Result<()> {
    let key = array.chunk_key(&chunk_index(array, c));
    match array.storage().size_key(&key) {
        Ok(Some(_)) => Ok(()),
        Ok(None) => Err(chunk_err(
            name,
            c,
            "no chunk file (would read as fill value)",
        )),
        Err(e) => Err(chunk_err(name, c, &e.to_string())),
    }
}

/// Reads rows `range` of `array` as `dtype`, one chunk at a time; a missing or undecodable
/// chunk is an [`Error::Chunk`] naming the array and the chunk index.
pub(crate) fn read_rows(
    array: &ZArray,
    name: &str,
    dtype: DType,
    range: Range<u64>,
) -> Result<ArrayData> {
    let n = rows(array);
    if range.start > range.end || range.end > n {
        return Err(Error::OutOfRange(format!(
            "{name}: rows {range:?} outside 0..{n}"
        )));
    }
    let cs = chunk_steps(array, name)?;
    let mut out = empty(dtype);
    let mut c = range.start / cs;
    while c * cs < range.end {
        check_chunk(array, name, c)?;
        let lo = range.start.max(c * cs) - c * cs;
        let hi = range.end.min((c + 1) * cs) - c * cs;
        let ranges: Vec<Range<u64>> = array
            .shape()
            .iter()
            .enumerate()
            .map(|(i, &d)| if i == 0 { lo..hi } else { 0..d })
            .collect();
        read_chunk_into(
            array,
            name,
            c,
            &ArraySubset::new_with_ranges(&ranges),
            &mut out,
        )?;
        c += 1;
    }
    Ok(out)
}

fn read_chunk_into(
    array: &ZArray,
    name: &str,
    c: u64,
    sub: &ArraySubset,
    out: &mut ArrayData,
) -> Result<()> {
    let idx = chunk_index(array, c);
    let opts = codec_options();
    let err = |e: zarrs::array::ArrayError| chunk_err(name, c, &e.to_string());
    match out {
        ArrayData::U8(v) => v.extend(
            array
                .retrieve_chunk_subset_opt::<Vec<u8>>(&idx, sub, &opts)
                .map_err(err)?,
        ),
        ArrayData::F32(v) => v.extend(
            array
                .retrieve_chunk_subset_opt::<Vec<f32>>(&idx, sub, &opts)
                .map_err(err)?,
        ),
        ArrayData::F64(v) => v.extend(
            array
                .retrieve_chunk_subset_opt::<Vec<f64>>(&idx, sub, &opts)
                .map_err(err)?,
        ),
        ArrayData::I64(v) => v.extend(
            array
                .retrieve_chunk_subset_opt::<Vec<i64>>(&idx, sub, &opts)
                .map_err(err)?,
        ),
        ArrayData::U64(v) => v.extend(
            array
                .retrieve_chunk_subset_opt::<Vec<u64>>(&idx, sub, &opts)
                .map_err(err)?,
        ),
    }
    Ok(())
}

/// Decodes every chunk in the extent of `array` (a full integrity check).
pub(crate) fn verify_all(array: &ZArray, name: &str, dtype: DType) -> Result<()> {
    let cs = chunk_steps(array, name)?;
    for c in 0..rows(array).div_ceil(cs) {
        let end = rows(array).min((c + 1) * cs);
        read_rows(array, name, dtype, c * cs..end)?;
    }
    Ok(())
}

const fn empty(dtype: DType) -> ArrayData {
    match dtype {
        DType::U8 => ArrayData::U8(Vec::new()),
        DType::F32 => ArrayData::F32(Vec::new()),
        DType::F64 => ArrayData::F64(Vec::new()),
        DType::I64 => ArrayData::I64(Vec::new()),
        DType::U64 => ArrayData::U64(Vec::new()),
    }
}

fn chunk_index(array: &ZArray, c: u64) -> Vec<u64> {
    let mut idx = vec![0; array.shape().len()];
    if let Some(first) = idx.first_mut() {
        *first = c;
    }
    idx
}

fn chunk_steps(array: &ZArray, name: &str) -> Result<u64> {
    let spec = spec_of(array, name, "")?;
    Ok(spec.chunk_steps.max(1) as u64)
}

fn to_usize(name: &str, v: u64) -> Result<usize> {
    usize::try_from(v).map_err(|_| corrupt(name, "dimension overflows usize"))
}

fn corrupt(name: &str, reason: &str) -> Error {
    Error::Corrupt {
        array: name.to_owned(),
        reason: reason.to_owned(),
    }
}

fn chunk_err(name: &str, chunk: u64, reason: &str) -> Error {
    Error::Chunk {
        array: name.to_owned(),
        chunk,
        reason: reason.to_owned(),
    }
}
