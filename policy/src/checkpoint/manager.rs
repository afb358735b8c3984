//! The checkpoint directory of a run: atomic saves (`.tmp-…` directory, every file and the
//! directory fsynced, then `rename`), the last K kept, the latest found for `--resume`.

use std::fs::{self, File};
use std::io::Write;
use std::path::{Path, PathBuf};

use super::{Checkpoint, CheckpointError, CheckpointMeta, CheckpointWriter};

const PREFIX: &str = "step_";
const TMP: &str = ".tmp-";

/// The `checkpoints/` directory of a run.
#[derive(Debug, Clone)]
pub struct CheckpointManager {
    dir: PathBuf,
    keep: usize,
}

impl CheckpointManager {
    /// Uses (creating it) `dir`, keeping the last `keep` (at least 1) checkpoints; removes
    /// temporary directories left by an interrupted save.
    ///
    /// # Errors
    /// [`CheckpointError::Io`] naming the directory.
    pub fn new(dir: impl AsRef<Path>, keep: usize) -> Result<Self, CheckpointError> {
        let dir = dir.as_ref().to_owned();
        fs::create_dir_all(&dir).map_err(|e| io(&dir, e))?;
        for entry in fs::read_dir(&dir).map_err(|e| io(&dir, e))? {
            let entry = entry.map_err(|e| io(&dir, e))?;
            if entry.file_name().to_string_lossy().starts_with(TMP) {
                fs::remove_dir_all(entry.path()).map_err(|e| io(entry.path(), e))?;
            }
        }
        Ok(Self {
            dir,
            keep: keep.max(1),
        })
    }

    /// The directory.
    #[must_use]
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Writes `writer` as `step_<step>` atomically (replacing one of the same step), then
    /// deletes all but the newest `keep`. Returns the checkpoint's directory.
    ///
    /// # Errors
    /// [`CheckpointError::Io`] naming the file; the previous checkpoints are untouched.
    pub fn save(&self, step: u64, writer: CheckpointWriter) -> Result<PathBuf, CheckpointError> {
        let files = writer.finish()?;
        let name = format!("{PREFIX}{step:09}");
        let tmp = self.dir.join(format!("{TMP}{name}-{}", std::process::id()));
        if tmp.exists() {
            fs::remove_dir_all(&tmp).map_err(|e| io(&tmp, e))?;
        }
        fs::create_dir(&tmp).map_err(|e| io(&tmp, e))?;
        for (file, bytes) in &files {
            let path = tmp.join(file);
            let mut f = File::create(&path).map_err(|e| io(&path, e))?;
            f.write_all(bytes)
                .and_then(|()| f.sync_all())
                .map_err(|e| io(&path, e))?;
        }
        sync_dir(&tmp)?;
        let target = self.dir.join(&name);
        if target.exists() {
            let old = self
                .dir
                .join(format!("{TMP}old-{name}-{}", std::process::id()));
            fs::rename(&target, &old).map_err(|e| io(&target, e))?;
            fs::rename(&tmp, &target).map_err(|e| io(&target, e))?;
            fs::remove_dir_all(&old).map_err(|e| io(&old, e))?;
        } else {
            fs::rename(&tmp, &target).map_err(|e| io(&target, e))?;
        }
        sync_dir(&self.dir)?;
        self.prune()?;
        Ok(target)
    }

    /// The checkpoints, oldest first, as `(step, directory)`.
    ///
    /// # Errors
    /// [`CheckpointError::Io`] naming the directory.
    pub fn list(&self) -> Result<Vec<(u64, PathBuf)>, CheckpointError> {
        let mut out = Vec::new();
        for entry in fs::read_dir(&self.dir).map_err(|e| io(&self.dir, e))? {
            let entry = entry.map_err(|e| io(&self.dir, e))?;
            let name = entry.file_name().to_string_lossy().into_owned();
            if let Some(step) = name.strip_prefix(PREFIX).and_then(|s| s.parse().ok()) {
                out.push((step, entry.path()));
            }
        }
        out.sort();
        Ok(out)
    }

    /// The newest checkpoint's directory, if any.
    ///
    /// # Errors
    /// As [`Self::list`].
    pub fn latest(&self) -> Result<Option<PathBuf>, CheckpointError> {
        Ok(self.list()?.pop().map(|(_, p)| p))
    }

    /// Opens the newest checkpoint, checked against `expected`.
    ///
    /// # Errors
    /// As [`Checkpoint::open`].
    pub fn open_latest(
        &self,
        expected: &CheckpointMeta,
    ) -> Result<Option<Checkpoint>, CheckpointError> {
        self.latest()?
            .map(|p| Checkpoint::open(p, expected))
            .transpose()
    }

    /// Opens the newest checkpoint that verifies, checked against `expected`. A newer
    /// one that does not verify (a file torn or changed after it was written: corrupt,
    /// missing or unreadable) is passed over and returned with its error, so that the
    /// caller can say which it skipped. One of another run (a meta mismatch) is refused
    /// at once: falling back past it would train something else. `None` when there is no
    /// checkpoint.
    ///
    /// # Errors
    /// [`CheckpointError::Mismatch`], or the newest checkpoint's error when none verifies.
    pub fn open_newest_valid(
        &self,
        expected: &CheckpointMeta,
    ) -> Result<Option<(Checkpoint, Vec<CheckpointError>)>, CheckpointError> {
        let mut skipped = Vec::new();
        for (_, path) in self.list()?.into_iter().rev() {
            match Checkpoint::open(&path, expected) {
                Ok(checkpoint) => return Ok(Some((checkpoint, skipped))),
                Err(e @ CheckpointError::Mismatch { .. }) => return Err(e),
                Err(e) => skipped.push(e),
            }
        }
        match skipped.into_iter().next() {
            Some(newest) => Err(newest),
            None => Ok(None),
        }
    }

    fn prune(&self) -> Result<(), CheckpointError> {
        let all = self.list()?;
        let excess = all.len().saturating_sub(self.keep);
        for (_, path) in all.into_iter().take(excess) {
            fs::remove_dir_all(&path).map_err(|e| io(&path, e))?;
        }
        Ok(())
    }
}

fn sync_dir(dir: &Path) -> Result<(), CheckpointError> {
    File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(|e| io(dir, e))
}

fn io(path: impl AsRef<Path>, source: std::io::Error) -> CheckpointError {
    CheckpointError::Io {
        path: path.as_ref().to_owned(),
        source,
    }
}
