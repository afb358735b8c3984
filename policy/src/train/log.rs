//! The JSONL loss log of a run (one `{"step", "loss", "lr", "secs"}` object per line) and
//! the NaN-loss check that stops training with the step number.

use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// One line of the loss log.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LossRecord {
    /// Optimizer step (1-based: the number of steps done).
    pub step: u64,
    /// The training loss at that step.
    pub loss: f64,
    /// The learning rate used.
    pub lr: f64,
    /// Seconds since the start of training (cumulative over resumes).
    pub secs: f64,
}

/// Errors of the loss log and the loss check.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LogError {
    /// The loss is NaN or infinite.
    #[error("training diverged: loss {loss} at step {step} is not finite")]
    NonFiniteLoss {
        /// The step.
        step: u64,
        /// The loss value.
        loss: f64,
    },
    /// Reading or writing the log failed.
    #[error("loss log {path}: {source}")]
    Io {
        /// The log file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A line of the log does not parse.
    #[error("loss log {path}, line {line}: {reason}")]
    BadLine {
        /// The log file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        reason: String,
    },
}

/// Errors unless `loss` is finite.
///
/// # Errors
/// [`LogError::NonFiniteLoss`] naming the step.
pub fn check_finite(step: u64, loss: f64) -> Result<(), LogError> {
    if loss.is_finite() {
        Ok(())
    } else {
        Err(LogError::NonFiniteLoss { step, loss })
    }
}

/// An append-only JSONL loss log, flushed after every line.
#[derive(Debug)]
pub struct LossLog {
    path: PathBuf,
    out: BufWriter<File>,
}

impl LossLog {
    /// Creates (truncates) the log at `path`.
    ///
    /// # Errors
    /// [`LogError::Io`] naming the file.
    pub fn create(path: impl AsRef<Path>) -> Result<Self, LogError> {
        let path = path.as_ref().to_owned();
        let file = File::create(&path).map_err(|source| io(&path, source))?;
        Ok(Self {
            path,
            out: BufWriter::new(file),
        })
    }

    /// Re-opens the log of a resumed run: keeps the lines with `step <= step` (those of the
    /// checkpoint resumed from) and appends after them, so the log never repeats a step.
    /// A missing file starts a new log.
    ///
    /// # Errors
    /// [`LogError::Io`] or [`LogError::BadLine`] naming the file and line.
    pub fn resume(path: impl AsRef<Path>, step: u64) -> Result<Self, LogError> {
        let path = path.as_ref().to_owned();
        let kept: Vec<LossRecord> = match File::open(&path) {
            Ok(_) => read(&path)?
                .into_iter()
                .filter(|r| r.step <= step)
                .collect(),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
            Err(e) => return Err(io(&path, e)),
        };
        let mut log = Self::create(&path)?;
        for record in &kept {
            log.write(record)?;
        }
        let file = OpenOptions::new()
            .append(true)
            .open(&path)
            .map_err(|source| io(&path, source))?;
        log.out = BufWriter::new(file);
        Ok(log)
    }

    /// The log file.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Appends one line and flushes it.
    ///
    /// # Errors
    /// [`LogError::Io`] naming the file.
    pub fn write(&mut self, record: &LossRecord) -> Result<(), LogError> {
        let line = serde_json::to_string(record).map_err(|e| LogError::BadLine {
            path: self.path.clone(),
            line: 0,
            reason: e.to_string(),
        })?;
        writeln!(self.out, "{line}")
            .and_then(|()| self.out.flush())
            .map_err(|source| io(&self.path, source))
    }

    /// Appends `{step, loss, lr, secs}`.
    ///
    /// # Errors
    /// As [`Self::write`].
    pub fn log(&mut self, step: u64, loss: f64, lr: f64, secs: f64) -> Result<(), LogError> {
        self.write(&LossRecord {
            step,
            loss,
            lr,
            secs,
        })
    }
}

/// Reads a whole loss log.
///
/// # Errors
/// [`LogError::Io`] or [`LogError::BadLine`] naming the file and line.
pub fn read(path: impl AsRef<Path>) -> Result<Vec<LossRecord>, LogError> {
    let path = path.as_ref();
    let file = File::open(path).map_err(|source| io(path, source))?;
    let mut out = Vec::new();
    for (i, line) in BufReader::new(file).lines().enumerate() {
        let line = line.map_err(|source| io(path, source))?;
        if line.trim().is_empty() {
            continue;
        }
        out.push(serde_json::from_str(&line).map_err(|e| LogError::BadLine {
            path: path.to_owned(),
            line: i + 1,
            reason: e.to_string(),
        })?);
    }
    Ok(out)
}

fn io(path: &Path, source: std::io::Error) -> LogError {
    LogError::Io {
        path: path.to_owned(),
        source,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_jsonl_and_resume_drops_steps_after_the_checkpoint() {
        let dir = std::env::temp_dir().join(format!("cgp-losslog-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join("loss.jsonl");
        let mut log = LossLog::create(&path).expect("creates");
        for step in 1..=4 {
            log.log(step, 1.0 / step as f64, 1e-4, step as f64)
                .expect("writes");
        }
        drop(log);
        let text = std::fs::read_to_string(&path).expect("reads");
        assert_eq!(
            text.lines().next(),
            Some(r#"{"step":1,"loss":1.0,"lr":0.0001,"secs":1.0}"#)
        );
        let mut log = LossLog::resume(&path, 2).expect("resumes");
        log.log(3, 0.25, 1e-4, 3.5).expect("writes");
        let steps: Vec<u64> = read(&path)
            .expect("parses")
            .iter()
            .map(|r| r.step)
            .collect();
        assert_eq!(steps, vec![1, 2, 3]);
        std::fs::write(&path, "{\"step\":1}\n").expect("writes");
        let err = read(&path).expect_err("bad line");
        assert!(err.to_string().contains("line 1"), "{err}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_nan_loss_names_the_step() {
        assert!(check_finite(5, 0.3).is_ok());
        let err = check_finite(1234, f64::NAN).expect_err("NaN");
        assert!(err.to_string().contains("step 1234"), "{err}");
        assert!(check_finite(7, f64::INFINITY).is_err());
    }
}
