//! The crate's error type: every variant names the path, array or key it is about.

use std::path::PathBuf;

/// A `Result` whose error is [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

/// Everything that can go wrong creating, appending to or reading a dataset.
///
/// Array names are written as their path in the group (`data/tactile`, `meta/episode_ends`),
/// so a message always says which array is at fault.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// `DatasetWriter::create` was given a path that already exists.
    #[error("{0}: already exists (use resume to append to an existing dataset)")]
    AlreadyExists(PathBuf),
    /// The path could not be created, written or opened.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory concerned.
        path: PathBuf,
        /// The underlying I/O error.
        source: std::io::Error,
    },
    /// The path is not a dataset of this format (no root group, or another format).
    #[error("{path}: not a cgp dataset: {reason}")]
    NotADataset {
        /// The dataset root.
        path: PathBuf,
        /// What is wrong with the root group.
        reason: String,
    },
    /// The schema itself is malformed (duplicate key, zero chunk size, reserved key, ...).
    #[error("schema: {key}: {reason}")]
    InvalidSchema {
        /// The offending key (`data/<key>` or `meta/<key>`).
        key: String,
        /// What is wrong.
        reason: String,
    },
    /// The caller's root attributes are not a JSON object, or use a reserved entry.
    #[error("attributes: {0}")]
    InvalidAttrs(String),
    /// On resume or open, an array on disk does not match the schema.
    #[error("{key}: schema mismatch: {reason}")]
    SchemaMismatch {
        /// The array (`data/<key>` or `meta/<key>`).
        key: String,
        /// Expected versus found.
        reason: String,
    },
    /// An episode handed to `append_episode` is missing a key, has the wrong dtype or length.
    #[error("episode: {key}: {reason}")]
    InvalidEpisode {
        /// The offending key (`data/<key>` or `meta/<key>`).
        key: String,
        /// What is wrong.
        reason: String,
    },
    /// A key the caller requires (or asked for) is not in the dataset.
    #[error("{path}: no array data/{key} in the dataset")]
    MissingKey {
        /// The dataset root.
        path: PathBuf,
        /// The key asked for.
        key: String,
    },
    /// The dataset on disk is inconsistent (lengths disagree, episode ends decrease, ...).
    #[error("{array}: corrupt dataset: {reason}")]
    Corrupt {
        /// The array at fault.
        array: String,
        /// What is inconsistent.
        reason: String,
    },
    /// A chunk inside the committed extent is missing or does not decode.
    #[error("{array}: chunk {chunk} is missing or corrupt: {reason}")]
    Chunk {
        /// The array at fault.
        array: String,
        /// The chunk index along time.
        chunk: u64,
        /// The decoder's or the store's message.
        reason: String,
    },
    /// An array's metadata (zarr.json) is missing or unreadable, or zarr failed on it.
    #[error("{array}: {reason}")]
    Zarr {
        /// The array or group at fault.
        array: String,
        /// zarrs' message.
        reason: String,
    },
    /// An episode index or row range is out of bounds.
    #[error("{0}")]
    OutOfRange(String),
}

impl Error {
    /// A [`Error::Zarr`] for `array` from any displayable zarrs error.
    pub(crate) fn zarr(array: &str, err: impl std::fmt::Display) -> Self {
        Self::Zarr {
            array: array.to_owned(),
            reason: err.to_string(),
        }
    }

    /// A [`Error::Io`] for `path`.
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }
}
