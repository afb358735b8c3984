//! The parquet tables of a LeRobot v3 dataset, built as Arrow record batches the way
//! LeRobot (through Hugging Face `datasets` and pandas) writes them:
//!
//! - a feature of shape `[n]` is `fixed_size_list<float>[n]` (`datasets.Sequence`), of
//!   shape `[1]` a plain column, of 2 to 5 dimensions nested lists tagged with the
//!   `datasets.features.features.Array{k}DExtensionType` extension name; an image feature
//!   (`datasets.Image`) is `struct<bytes: binary, path: string>` holding a PNG file;
//! - the data table's schema carries the `huggingface` metadata (the `datasets.Features`
//!   that restore those types);
//! - `meta/tasks.parquet` carries the `pandas` metadata that makes the task string the
//!   frame's index, as `pandas.read_parquet` gives it to LeRobot.
//!
//! Compression: snappy, as LeRobot writes.

use std::collections::HashMap;
use std::fs::File;
use std::path::Path;
use std::sync::Arc;

use arrow_array::{
    Array, ArrayRef, BinaryArray, FixedSizeListArray, Float32Array, Float64Array, Int64Array,
    ListArray, RecordBatch, StringArray, StructArray, UInt64Array,
};
use arrow_buffer::OffsetBuffer;
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use serde_json::{Value, json};

use super::ExportError;

/// A column's values, flat and row-major.
pub enum Values {
    /// `float32`.
    F32(Vec<f32>),
    /// `float64`.
    F64(Vec<f64>),
    /// `int64`.
    I64(Vec<i64>),
    /// One PNG file a row (a `datasets.Image`: `struct<bytes: binary, path: string>`).
    Png(Vec<Vec<u8>>),
}

impl Values {
    fn array(self) -> ArrayRef {
        match self {
            Self::F32(v) => Arc::new(Float32Array::from(v)),
            Self::F64(v) => Arc::new(Float64Array::from(v)),
            Self::I64(v) => Arc::new(Int64Array::from(v)),
            Self::Png(rows) => {
                let bytes: ArrayRef = Arc::new(BinaryArray::from_iter_values(rows.iter()));
                let paths: ArrayRef = Arc::new(StringArray::new_null(rows.len()));
                Arc::new(StructArray::from(vec![
                    (Arc::new(Field::new("bytes", DataType::Binary, true)), bytes),
                    (Arc::new(Field::new("path", DataType::Utf8, true)), paths),
                ]))
            }
        }
    }

    /// The `datasets` dtype name.
    const fn dtype_name(&self) -> &'static str {
        match self {
            Self::F32(_) => "float32",
            Self::F64(_) => "float64",
            Self::I64(_) => "int64",
            Self::Png(_) => "image",
        }
    }
}

/// One column: its name, each row's shape and the values of every row.
pub struct Column {
    /// The column (feature) name.
    pub name: String,
    /// Each row's shape (`[1]` a scalar).
    pub shape: Vec<usize>,
    /// The values.
    pub values: Values,
}

/// `values` wrapped as nested lists, each row `shape` (outermost first); `fixed` makes a
/// one-dimensional row a fixed-size list, as `datasets.Sequence(length=n)` is stored.
fn nested(values: ArrayRef, shape: &[usize], fixed: bool) -> Result<(ArrayRef, DataType), String> {
    let mut array = values;
    let mut dtype = array.data_type().clone();
    for &n in shape.iter().rev() {
        let field = Arc::new(Field::new("element", dtype.clone(), true));
        let rows = array.len() / n.max(1);
        if fixed && shape.len() == 1 {
            let size = i32::try_from(n).map_err(|e| e.to_string())?;
            dtype = DataType::FixedSizeList(field.clone(), size);
            array = Arc::new(
                FixedSizeListArray::try_new(field, size, array, None).map_err(|e| e.to_string())?,
            );
        } else {
            dtype = DataType::List(field.clone());
            let offsets = OffsetBuffer::from_lengths(std::iter::repeat_n(n, rows));
            array = Arc::new(
                ListArray::try_new(field, offsets, array, None).map_err(|e| e.to_string())?,
            );
        }
    }
    Ok((array, dtype))
}

/// The `datasets.Features` entry of a column, as the `huggingface` metadata stores it.
fn hf_feature(col: &Column) -> Value {
    let dtype = col.values.dtype_name();
    if matches!(col.values, Values::Png(_)) {
        return json!({ "_type": "Image" });
    }
    match col.shape.as_slice() {
        [1] => json!({ "dtype": dtype, "_type": "Value" }),
        [n] => {
            json!({ "feature": { "dtype": dtype, "_type": "Value" }, "length": n, "_type": "List" })
        }
        shape => {
            json!({ "shape": shape, "dtype": dtype, "_type": format!("Array{}D", shape.len()) })
        }
    }
}

/// The Arrow field and array of a data-table column (see the module doc).
fn data_column(col: Column) -> Result<(Field, ArrayRef), String> {
    let name = col.name.clone();
    let dims = col.shape.len();
    let dtype_name = col.values.dtype_name();
    let png = matches!(col.values, Values::Png(_));
    let values = col.values.array();
    if col.shape == [1] || png {
        let field = Field::new(name, values.data_type().clone(), false);
        return Ok((field, values));
    }
    let (array, dtype) = nested(values, &col.shape, true)?;
    let mut field = Field::new(name, dtype, false);
    if dims > 1 {
        field = field.with_metadata(HashMap::from([
            (
                "ARROW:extension:name".to_owned(),
                format!("datasets.features.features.Array{dims}DExtensionType"),
            ),
            (
                "ARROW:extension:metadata".to_owned(),
                json!([col.shape, dtype_name]).to_string(),
            ),
        ]));
    }
    Ok((field, array))
}

/// Writes `batch` to `path` (snappy), with `metadata` in the schema and the file's
/// key-value metadata.
fn write(path: &Path, batch: &RecordBatch, metadata: &[(&str, String)]) -> Result<(), ExportError> {
    let fail = |reason: String| ExportError::Parquet {
        path: path.to_owned(),
        reason,
    };
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|source| ExportError::Io {
            path: dir.to_owned(),
            source,
        })?;
    }
    let file = File::create(path).map_err(|source| ExportError::Io {
        path: path.to_owned(),
        source,
    })?;
    let kv: Vec<KeyValue> = metadata
        .iter()
        .map(|(k, v)| KeyValue::new((*k).to_owned(), v.clone()))
        .collect();
    let props = WriterProperties::builder()
        .set_compression(Compression::SNAPPY)
        .set_key_value_metadata((!kv.is_empty()).then_some(kv))
        .build();
    let mut writer =
        ArrowWriter::try_new(file, batch.schema(), Some(props)).map_err(|e| fail(e.to_string()))?;
    writer.write(batch).map_err(|e| fail(e.to_string()))?;
    writer.close().map_err(|e| fail(e.to_string()))?;
    Ok(())
}

fn batch(
    fields: Vec<Field>,
    arrays: Vec<ArrayRef>,
    meta: &[(&str, String)],
) -> Result<RecordBatch, String> {
    let metadata: HashMap<String, String> = meta
        .iter()
        .map(|(k, v)| ((*k).to_owned(), v.clone()))
        .collect();
    RecordBatch::try_new(
        Arc::new(Schema::new_with_metadata(fields, metadata)),
        arrays,
    )
    .map_err(|e| e.to_string())
}

/// Writes the data table `data/chunk-000/file-000.parquet`: `columns` in order.
///
/// # Errors
/// [`ExportError`] naming the file.
pub fn write_data(path: &Path, columns: Vec<Column>) -> Result<(), ExportError> {
    let fail = |reason: String| ExportError::Parquet {
        path: path.to_owned(),
        reason,
    };
    let features: serde_json::Map<String, Value> = columns
        .iter()
        .map(|c| (c.name.clone(), hf_feature(c)))
        .collect();
    let hf = json!({ "info": { "features": features } }).to_string();
    let (mut fields, mut arrays) = (Vec::new(), Vec::new());
    for col in columns {
        let (f, a) = data_column(col).map_err(fail)?;
        fields.push(f);
        arrays.push(a);
    }
    let meta = [("huggingface", hf)];
    let batch = batch(fields, arrays, &meta).map_err(fail)?;
    write(path, &batch, &meta)
}

/// A column of the episodes table.
pub enum EpisodeColumn {
    /// One integer an episode.
    Int(Vec<i64>),
    /// One unsigned integer an episode (a seed).
    UInt(Vec<u64>),
    /// One float an episode.
    Float(Vec<f64>),
    /// A list of strings an episode (`tasks`).
    Strings(Vec<Vec<String>>),
    /// A statistic: each episode's values, nested in `shape`, as integers if `integer`.
    Stat {
        /// Each episode's values, flat.
        values: Vec<Vec<f64>>,
        /// The statistic's shape.
        shape: Vec<usize>,
        /// Integers (an int64 feature's min / max, every `count`).
        integer: bool,
    },
}

/// Writes `meta/episodes/chunk-000/file-000.parquet`: one row an episode.
///
/// # Errors
/// [`ExportError`] naming the file.
pub fn write_episodes(
    path: &Path,
    columns: Vec<(String, EpisodeColumn)>,
) -> Result<(), ExportError> {
    let fail = |reason: String| ExportError::Parquet {
        path: path.to_owned(),
        reason,
    };
    let (mut fields, mut arrays) = (Vec::new(), Vec::new());
    for (name, col) in columns {
        let (array, dtype): (ArrayRef, DataType) = match col {
            EpisodeColumn::Int(v) => (Arc::new(Int64Array::from(v)), DataType::Int64),
            EpisodeColumn::UInt(v) => (Arc::new(UInt64Array::from(v)), DataType::UInt64),
            EpisodeColumn::Float(v) => (Arc::new(Float64Array::from(v)), DataType::Float64),
            EpisodeColumn::Strings(rows) => {
                let lengths: Vec<usize> = rows.iter().map(Vec::len).collect();
                let flat: Vec<String> = rows.into_iter().flatten().collect();
                let values: ArrayRef = Arc::new(StringArray::from(flat));
                let field = Arc::new(Field::new("element", DataType::Utf8, true));
                let array = ListArray::try_new(
                    field.clone(),
                    OffsetBuffer::from_lengths(lengths),
                    values,
                    None,
                )
                .map_err(|e| fail(e.to_string()))?;
                (Arc::new(array), DataType::List(field))
            }
            EpisodeColumn::Stat {
                values,
                shape,
                integer,
            } => {
                let flat: Vec<f64> = values.into_iter().flatten().collect();
                let values: ArrayRef = if integer {
                    Arc::new(Int64Array::from(
                        flat.iter().map(|v| *v as i64).collect::<Vec<_>>(),
                    ))
                } else {
                    Arc::new(Float64Array::from(flat))
                };
                // stats columns are variable-length lists (pandas writes them so)
                nested(values, &shape, false).map_err(fail)?
            }
        };
        fields.push(Field::new(name, dtype, true));
        arrays.push(array);
    }
    let batch = batch(fields, arrays, &[]).map_err(fail)?;
    write(path, &batch, &[])
}

/// Writes `meta/tasks.parquet`: `task_index` and the task string as the pandas index.
///
/// # Errors
/// [`ExportError`] naming the file.
pub fn write_tasks(path: &Path, tasks: &[String]) -> Result<(), ExportError> {
    let fail = |reason: String| ExportError::Parquet {
        path: path.to_owned(),
        reason,
    };
    const INDEX: &str = "__index_level_0__";
    let pandas = json!({
        "index_columns": [INDEX],
        "column_indexes": [{ "name": null, "field_name": null, "pandas_type": "unicode",
                             "numpy_type": "object", "metadata": { "encoding": "UTF-8" } }],
        "columns": [
            { "name": "task_index", "field_name": "task_index", "pandas_type": "int64",
              "numpy_type": "int64", "metadata": null },
            { "name": null, "field_name": INDEX, "pandas_type": "unicode",
              "numpy_type": "object", "metadata": null },
        ],
        "attributes": {},
        "creator": { "library": "cgp", "version": env!("CARGO_PKG_VERSION") },
        "pandas_version": "2.2.0",
    })
    .to_string();
    let index: Vec<i64> = (0..tasks.len() as i64).collect();
    let meta = [("pandas", pandas)];
    let batch = batch(
        vec![
            Field::new("task_index", DataType::Int64, true),
            Field::new(INDEX, DataType::Utf8, true),
        ],
        vec![
            Arc::new(Int64Array::from(index)),
            Arc::new(StringArray::from(tasks.to_vec())),
        ],
        &meta,
    )
    .map_err(fail)?;
    write(path, &batch, &meta)
}
