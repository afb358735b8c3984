//! The on-disk layout shared by writer and reader: group paths, the root attributes and how
//! the schema is recorded in them.

use std::path::Path;
use std::sync::Arc;

use serde_json::{Map, Value};
use zarrs::group::{Group, GroupBuilder};

use crate::error::{Error, Result};
use crate::schema::{ArraySpec, DatasetSchema};
use crate::store::AtomicFsStore;
use crate::zarr_io::{self, ZArray};
use crate::{EPISODE_ENDS, FORMAT, FORMAT_VERSION};

/// Root attribute entries the crate writes; callers may not set them.
pub const RESERVED_ATTRS: [&str; 3] = ["format", "format_version", "schema"];

/// The store path of `data/<key>` or `meta/<key>`.
pub(crate) fn array_path(group: &str, key: &str) -> String {
    format!("/{group}/{key}")
}

/// The spec of `meta/episode_ends`: one `int64` per episode.
pub(crate) fn episode_ends_spec() -> ArraySpec {
    ArraySpec::new(EPISODE_ENDS, crate::DType::I64, &[]).with_chunk_steps(1024)
}

/// Opens the store at an existing directory `path`.
pub(crate) fn open_store(path: &Path) -> Result<Arc<AtomicFsStore>> {
    match std::fs::metadata(path) {
        Ok(m) if m.is_dir() => {}
        Ok(_) => return Err(not_dataset(path, "not a directory")),
        Err(e) => return Err(Error::io(path, e)),
    }
    let store = AtomicFsStore::new(path).map_err(|e| not_dataset(path, &e))?;
    Ok(Arc::new(store))
}

/// Writes the (empty) `data` and `meta` groups.
pub(crate) fn create_groups(store: &Arc<AtomicFsStore>) -> Result<()> {
    for group in ["/data", "/meta"] {
        let g = GroupBuilder::new()
            .build(store.clone(), group)
            .map_err(|e| Error::zarr(group.trim_start_matches('/'), e))?;
        g.store_metadata()
            .map_err(|e| Error::zarr(group.trim_start_matches('/'), e))?;
    }
    Ok(())
}

/// The root attributes: the caller's object plus `format`, `format_version` and `schema`.
pub(crate) fn root_attrs(attrs: Value, schema: &DatasetSchema) -> Result<Map<String, Value>> {
    let Value::Object(mut map) = attrs else {
        return Err(Error::InvalidAttrs("must be a JSON object".into()));
    };
    if let Some(k) = RESERVED_ATTRS.iter().find(|k| map.contains_key(**k)) {
        return Err(Error::InvalidAttrs(format!(
            "'{k}' is reserved for the crate"
        )));
    }
    let schema =
        serde_json::to_value(schema).map_err(|e| Error::InvalidAttrs(format!("schema: {e}")))?;
    map.insert("format".into(), FORMAT.into());
    map.insert("format_version".into(), FORMAT_VERSION.into());
    map.insert("schema".into(), schema);
    Ok(map)
}

/// Writes the root group; done last on create, so a half-created dataset has no root.
pub(crate) fn store_root(store: &Arc<AtomicFsStore>, attrs: Map<String, Value>) -> Result<()> {
    let root = GroupBuilder::new()
        .attributes(attrs)
        .build(store.clone(), "/")
        .map_err(|e| Error::zarr("root group", e))?;
    root.store_metadata()
        .map_err(|e| Error::zarr("root group", e))
}

/// Reads the root group: its attributes and the schema recorded in them.
pub(crate) fn read_root(
    path: &Path,
    store: &Arc<AtomicFsStore>,
) -> Result<(Map<String, Value>, DatasetSchema)> {
    let root = Group::open(store.clone(), "/")
        .map_err(|e| not_dataset(path, &format!("root group: {e}")))?;
    let attrs = root.attributes().clone();
    match attrs.get("format").and_then(Value::as_str) {
        Some(FORMAT) => {}
        other => {
            return Err(not_dataset(
                path,
                &format!("format is {other:?}, expected {FORMAT:?}"),
            ));
        }
    }
    let version = attrs.get("format_version").and_then(Value::as_u64);
    if version != Some(FORMAT_VERSION) {
        let reason = format!("format_version is {version:?}, this crate reads {FORMAT_VERSION}");
        return Err(not_dataset(path, &reason));
    }
    let schema: DatasetSchema = attrs
        .get("schema")
        .cloned()
        .map(serde_json::from_value)
        .transpose()
        .map_err(|e| not_dataset(path, &format!("schema attribute: {e}")))?
        .ok_or_else(|| not_dataset(path, "no schema attribute"))?;
    schema.validate()?;
    Ok((attrs, schema))
}

/// Opens `group/spec.key` and checks it is what `spec` says (dtype, row shape, chunking).
pub(crate) fn open_checked(
    store: &Arc<AtomicFsStore>,
    group: &str,
    spec: &ArraySpec,
) -> Result<ZArray> {
    let name = format!("{group}/{}", spec.key);
    let array = zarr_io::open_array(store, &array_path(group, &spec.key))?;
    let found = zarr_io::spec_of(&array, &name, &spec.key)?;
    if let Some(reason) = crate::schema::spec_difference(spec, &found) {
        return Err(Error::SchemaMismatch { key: name, reason });
    }
    Ok(array)
}

/// Reads and validates `meta/episode_ends`: non-negative and non-decreasing.
pub(crate) fn read_episode_ends(array: &ZArray) -> Result<Vec<i64>> {
    let name = format!("meta/{EPISODE_ENDS}");
    let n = zarr_io::rows(array);
    let data = zarr_io::read_rows(array, &name, crate::DType::I64, 0..n)?;
    let ends = data.as_i64().map(<[i64]>::to_vec).unwrap_or_default();
    let mut prev = 0;
    for (k, &end) in ends.iter().enumerate() {
        if end < prev {
            let reason = format!("episode {k} ends at {end}, before the previous end {prev}");
            return Err(Error::Corrupt {
                array: name,
                reason,
            });
        }
        prev = end;
    }
    Ok(ends)
}

fn not_dataset(path: &Path, reason: &str) -> Error {
    Error::NotADataset {
        path: path.to_owned(),
        reason: reason.to_owned(),
    }
}
