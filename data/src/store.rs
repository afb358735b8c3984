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
            ".{}.tmp-{}",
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
