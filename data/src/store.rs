//! A filesystem store whose every write replaces the file atomically.
//!
//! zarrs' `FilesystemStore::set` opens the target with `O_TRUNC` and writes in place, so a
//! crash mid-write leaves a truncated `zarr.json` or chunk. That matters here even with the
//! commit-point design: appending an episode rewrites the last, partly filled chunk of every
//! array, and that chunk holds *committed* rows. [`AtomicFsStore`] therefore writes each value
//! to a temporary file in the same directory, `fsync`s it, `rename`s it over the target (atomic
//! on POSIX) and `fsync`s the directory. Reads, listing and erasure go to the inner store.

use std::io::Write;
use std::path::{Path, PathBuf};

use zarrs::filesystem::FilesystemStore;
use zarrs::storage::byte_range::ByteRangeIterator;
use zarrs::storage::{
    Bytes, ListableStorageTraits, MaybeBytes, MaybeBytesIterator, OffsetBytesIterator,
    ReadableStorageTraits, StorageError, StoreKey, StoreKeys, StoreKeysPrefixes, StorePrefix,
    WritableStorageTraits,
};

/// What marks a temporary file of [`AtomicFsStore`]: `.<name>.tmp-<pid>`.
const TMP_MARKER: &str = ".tmp-";

/// Removes the temporary files a killed writer left anywhere under `root` (a file whose
/// name starts with `.` and holds [`TMP_MARKER`]) and returns how many there were. Only a
/// writer that owns the dataset may call this: another process's write in flight would
/// lose its temporary.
///
/// # Errors
/// The first I/O error, from reading a directory or removing a file.
pub fn remove_stale_temporaries(root: &Path) -> std::io::Result<usize> {
    let mut removed = 0;
    let mut stack = vec![root.to_owned()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir)? {
            let entry = entry?;
            let path = entry.path();
            if entry.file_type()?.is_dir() {
                stack.push(path);
            } else if entry
                .file_name()
                .to_str()
                .is_some_and(|n| n.starts_with('.') && n.contains(TMP_MARKER))
            {
                std::fs::remove_file(&path)?;
                removed += 1;
            }
        }
    }
    Ok(removed)
}

/// Filesystem store with write-to-temp-then-rename `set` (see the module docs).
#[derive(Debug)]
pub struct AtomicFsStore {
    inner: FilesystemStore,
}

impl AtomicFsStore {
    /// A store rooted at `base` (which must exist).
    ///
    /// # Errors
    /// zarrs' store creation error as a message.
    pub fn new(base: &Path) -> Result<Self, String> {
        let inner = FilesystemStore::new(base).map_err(|e| e.to_string())?;
        Ok(Self { inner })
    }

    /// The file holding `key`.
    #[must_use]
    pub fn key_path(&self, key: &StoreKey) -> PathBuf {
        self.inner.key_to_fspath(key)
    }

    fn write_atomic(&self, key: &StoreKey, value: &[u8]) -> std::io::Result<()> {
        let path = self.key_path(key);
        let dir = path
            .parent()
            .ok_or_else(|| std::io::Error::other("store key has no parent directory"))?;
        std::fs::create_dir_all(dir)?;
        let name = path
            .file_name()
            .ok_or_else(|| std::io::Error::other("store key has no file name"))?;
        let tmp = dir.join(format!(
            ".{}{TMP_MARKER}{}",
            name.to_string_lossy(),
            std::process::id()
        ));
        let result = (|| {
            let mut file = std::fs::File::create(&tmp)?;
            file.write_all(value)?;
            file.sync_all()?;
            std::fs::rename(&tmp, &path)?;
            std::fs::File::open(dir)?.sync_all()
        })();
        if result.is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
        result
    }
}

impl ReadableStorageTraits for AtomicFsStore {
    fn get_partial_many<'a>(
        &'a self,
        key: &StoreKey,
        byte_ranges: ByteRangeIterator<'a>,
    ) -> Result<MaybeBytesIterator<'a>, StorageError> {
        self.inner.get_partial_many(key, byte_ranges)
    }

    fn get(&self, key: &StoreKey) -> Result<MaybeBytes, StorageError> {
        self.inner.get(key)
    }

    fn size_key(&self, key: &StoreKey) -> Result<Option<u64>, StorageError> {
        self.inner.size_key(key)
    }

    fn supports_get_partial(&self) -> bool {
        self.inner.supports_get_partial()
    }
}

impl WritableStorageTraits for AtomicFsStore {
    fn set(&self, key: &StoreKey, value: Bytes) -> Result<(), StorageError> {
        Ok(self.write_atomic(key, &value)?)
    }

    /// Read-modify-write of the whole value, then an atomic [`Self::set`]. Not used by this
    /// crate's codec chain (no sharding), which encodes whole chunks.
    fn set_partial_many(
        &self,
        key: &StoreKey,
        offset_values: OffsetBytesIterator,
    ) -> Result<(), StorageError> {
        let mut buf = self.inner.get(key)?.map(|b| b.to_vec()).unwrap_or_default();
        for (offset, value) in offset_values {
            let start = usize::try_from(offset)
                .map_err(|_| StorageError::Other("offset overflows usize".into()))?;
            let end = start + value.len();
            if buf.len() < end {
                buf.resize(end, 0);
            }
            buf[start..end].copy_from_slice(&value);
        }
        Ok(self.write_atomic(key, &buf)?)
    }

    fn erase(&self, key: &StoreKey) -> Result<(), StorageError> {
        self.inner.erase(key)
    }

    fn erase_prefix(&self, prefix: &StorePrefix) -> Result<(), StorageError> {
        self.inner.erase_prefix(prefix)
    }

    fn supports_set_partial(&self) -> bool {
        false
    }
}

impl ListableStorageTraits for AtomicFsStore {
    fn list(&self) -> Result<StoreKeys, StorageError> {
        self.inner.list()
    }

    fn list_prefix(&self, prefix: &StorePrefix) -> Result<StoreKeys, StorageError> {
        self.inner.list_prefix(prefix)
    }

    fn list_dir(&self, prefix: &StorePrefix) -> Result<StoreKeysPrefixes, StorageError> {
        self.inner.list_dir(prefix)
    }

    fn size_prefix(&self, prefix: &StorePrefix) -> Result<u64, StorageError> {
        self.inner.size_prefix(prefix)
    }
}

#[cfg(test)]
mod temporaries {
    use super::*;

    #[test]
    fn only_a_killed_writers_temporaries_are_removed() {
        let root = std::env::temp_dir().join(format!("cgp-data-tmp-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let nested = root.join("data").join("c").join("0");
        std::fs::create_dir_all(&nested).expect("dirs");
        for name in [
            ".0.tmp-123",
            ".zarr.json.tmp-9",
            "0",
            "zarr.json",
            "x.tmp-1",
        ] {
            std::fs::write(nested.join(name), b"x").expect("file");
        }
        assert_eq!(remove_stale_temporaries(&root).expect("walks"), 2);
        let mut left: Vec<String> = std::fs::read_dir(&nested)
            .expect("dir")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .collect();
        left.sort();
        assert_eq!(left, ["0", "x.tmp-1", "zarr.json"]);
        let _ = std::fs::remove_dir_all(&root);
    }
}
