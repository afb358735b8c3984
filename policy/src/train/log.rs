//! The JSONL loss log of a run (one `{"step", "loss", "lr", "secs"}` object per line, with
//! `"val_loss"` on the steps the validation loss was measured) and the NaN-loss check that
//! stops training with the step number.

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// One line of the loss log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LossRecord {
    /// Optimizer step (1-based: the number of steps done).
    pub step: u64,
    /// The training loss at that step.
    pub loss: f64,
    /// The learning rate used.
    pub lr: f64,
    /// Seconds since the start of training (cumulative over resumes).
    pub secs: f64,
    /// The loss on the held-out episodes after this step, where it was measured.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub val_loss: Option<f64>,
    /// How closely the stage's deployed model fits fixed training windows, on checkpoint
    /// steps of a stage that measures it (the diffusion stage).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fit: Option<FitRecord>,
}

/// The fit of a generator to fixed training windows (normalised units): its loss at each
/// of several diffusion steps, and how far and how smooth its DDIM samples are.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitRecord {
    /// `[t, loss]` pairs: the training objective at diffusion step t (every window at the
    /// same t, fixed noise), unweighted: for CGP the plain MSE over Y even where its
    /// training weights the latents (`diffusion.latent_loss_weight`), so that runs with
    /// different weights compare.
    pub loss_by_t: Vec<(usize, f64)>,
    /// Mean |sample − data| of one DDIM sample per window from fixed noise.
    pub sample_error: f64,
    /// CGP: the same over the state channels x of Y alone (the mapping turns them into
    /// targets); absent for the baselines and in logs written before it existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sample_error_state: Option<f64>,
    /// The sample's mean |row r+1 − row r|.
    pub sample_change: f64,
    /// The data's mean |row r+1 − row r|.
    pub data_change: f64,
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
    /// A missing file starts a new log. A last line cut short by a kill (no newline, or
    /// not JSON) is dropped and returned, so that the caller can warn; a bad line before
    /// the last is an error. The kept lines are written to a temporary file that replaces
    /// the log in one rename, so a kill during the rewrite loses nothing.
    ///
    /// # Errors
    /// [`LogError::Io`] or [`LogError::BadLine`] naming the file and line.
    pub fn resume(path: impl AsRef<Path>, step: u64) -> Result<(Self, Option<TornLine>), LogError> {
        let path = path.as_ref().to_owned();
        let (kept, torn) = match std::fs::read_to_string(&path) {
            Ok(text) => {
                let (records, torn) = parse(&path, &text, true)?;
                let kept: Vec<LossRecord> =
                    records.into_iter().filter(|r| r.step <= step).collect();
                (kept, torn)
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => (Vec::new(), None),
            Err(e) => return Err(io(&path, e)),
        };
        remove_stale_rewrites(&path)?;
        let temporary = path.with_extension(format!("jsonl{TMP_MARKER}{}", std::process::id()));
        let mut rewrite = Self::create(&temporary)?;
        for record in &kept {
            rewrite.write(record)?;
        }
        rewrite
            .out
            .get_ref()
            .sync_all()
            .map_err(|source| io(&temporary, source))?;
        drop(rewrite);
        std::fs::rename(&temporary, &path).map_err(|source| io(&path, source))?;
        let file = OpenOptions::new()
            .append(true)
            .open(&path)
            .map_err(|source| io(&path, source))?;
        Ok((
            Self {
                path,
                out: BufWriter::new(file),
            },
            torn,
        ))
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

    /// Appends `{step, loss, lr, secs}`, and `val_loss` if measured (a non-finite one is
    /// left out).
    ///
    /// # Errors
    /// As [`Self::write`].
    pub fn log(
        &mut self,
        step: u64,
        loss: f64,
        lr: f64,
        secs: f64,
        val_loss: Option<f64>,
    ) -> Result<(), LogError> {
        self.write(&LossRecord {
            step,
            loss,
            lr,
            secs,
            val_loss: val_loss.filter(|v| v.is_finite()),
            fit: None,
        })
    }
}

/// Marks the temporary copy of a log being rewritten by [`LossLog::resume`]:
/// `loss_<stage>.jsonl.tmp-<pid>`.
const TMP_MARKER: &str = ".tmp-";

/// Removes the temporary copies of `log` that a kill during [`LossLog::resume`] left.
fn remove_stale_rewrites(log: &Path) -> Result<(), LogError> {
    let (Some(dir), Some(name)) = (log.parent(), log.file_name()) else {
        return Ok(());
    };
    let prefix = format!("{}{TMP_MARKER}", name.to_string_lossy());
    let dir = if dir.as_os_str().is_empty() {
        Path::new(".")
    } else {
        dir
    };
    let entries = match std::fs::read_dir(dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(io(dir, e)),
    };
    for entry in entries {
        let entry = entry.map_err(|e| io(dir, e))?;
        if entry.file_name().to_string_lossy().starts_with(&prefix) {
            std::fs::remove_file(entry.path()).map_err(|e| io(&entry.path(), e))?;
        }
    }
    Ok(())
}

/// A last log line that a kill cut short, dropped on resume.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TornLine {
    /// The log file.
    pub path: PathBuf,
    /// 1-based line number.
    pub line: usize,
    /// The text of the line.
    pub text: String,
}

impl std::fmt::Display for TornLine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}, line {}: dropped a last line cut short by an interruption ({:?})",
            self.path.display(),
            self.line,
            self.text
        )
    }
}

/// Reads a whole loss log.
///
/// # Errors
/// [`LogError::Io`] or [`LogError::BadLine`] naming the file and line.
pub fn read(path: impl AsRef<Path>) -> Result<Vec<LossRecord>, LogError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|source| io(path, source))?;
    Ok(parse(path, &text, false)?.0)
}

/// The records of a log's text. With `allow_torn`, a last line without its newline, or
/// one that does not parse, is returned apart instead of failing.
fn parse(
    path: &Path,
    text: &str,
    allow_torn: bool,
) -> Result<(Vec<LossRecord>, Option<TornLine>), LogError> {
    let lines: Vec<&str> = text.split_inclusive('\n').collect();
    let mut out = Vec::with_capacity(lines.len());
    for (i, raw) in lines.iter().enumerate() {
        let line = raw.trim();
        if line.is_empty() {
            continue;
        }
        let parsed = serde_json::from_str::<LossRecord>(line);
        let torn = allow_torn && i + 1 == lines.len() && (parsed.is_err() || !raw.ends_with('\n'));
        if torn {
            let torn = TornLine {
                path: path.to_owned(),
                line: i + 1,
                text: line.to_owned(),
            };
            return Ok((out, Some(torn)));
        }
        out.push(parsed.map_err(|e| LogError::BadLine {
            path: path.to_owned(),
            line: i + 1,
            reason: e.to_string(),
        })?);
    }
    Ok((out, None))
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
            log.log(step, 1.0 / step as f64, 1e-4, step as f64, None)
                .expect("writes");
        }
        drop(log);
        let text = std::fs::read_to_string(&path).expect("reads");
        assert_eq!(
            text.lines().next(),
            Some(r#"{"step":1,"loss":1.0,"lr":0.0001,"secs":1.0}"#)
        );
        let (mut log, torn) = LossLog::resume(&path, 2).expect("resumes");
        assert_eq!(torn, None);
        log.log(3, 0.25, 1e-4, 3.5, Some(0.5)).expect("writes");
        let steps: Vec<u64> = read(&path)
            .expect("parses")
            .iter()
            .map(|r| r.step)
            .collect();
        assert_eq!(steps, vec![1, 2, 3]);
        // the validation loss goes on its step's line only
        let text = std::fs::read_to_string(&path).expect("reads");
        assert!(
            text.lines()
                .nth(2)
                .is_some_and(|l| l.ends_with(r#""val_loss":0.5}"#)),
            "{text}"
        );
        assert_eq!(read(&path).expect("parses")[2].val_loss, Some(0.5));
        std::fs::write(&path, "{\"step\":1}\n").expect("writes");
        let err = read(&path).expect_err("bad line");
        assert!(err.to_string().contains("line 1"), "{err}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_torn_last_line_is_dropped_on_resume_and_nothing_else() {
        let dir = std::env::temp_dir().join(format!("cgp-losslog-torn-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join("loss.jsonl");
        let whole = concat!(
            r#"{"step":1,"loss":1.0,"lr":0.1,"secs":1.0}"#,
            "\n",
            r#"{"step":2,"loss":0.5,"lr":0.1,"secs":2.0}"#,
            "\n"
        );
        // Cut inside the third line (a kill mid-write), and cut exactly before its
        // newline (the JSON is whole, the line is not).
        // A rewrite that a kill interrupted.
        std::fs::write(dir.join("loss.jsonl.tmp-99999"), "partial").expect("writes");
        for tail in [
            r#"{"step":3,"lo"#,
            r#"{"step":3,"loss":0.2,"lr":0.1,"secs":3.0}"#,
        ] {
            std::fs::write(&path, format!("{whole}{tail}")).expect("writes");
            let (mut log, torn) = LossLog::resume(&path, 5).expect("resumes");
            let torn = torn.expect("the torn line is reported");
            assert_eq!((torn.line, torn.text.as_str()), (3, tail));
            assert!(torn.to_string().contains("line 3"), "{torn}");
            log.log(3, 0.25, 0.1, 3.5, None).expect("writes");
            let steps: Vec<u64> = read(&path)
                .expect("parses")
                .iter()
                .map(|r| r.step)
                .collect();
            assert_eq!(steps, vec![1, 2, 3]);
        }
        // A bad line that is not the last is corruption, not a torn write.
        std::fs::write(&path, format!("{{\"step\":1}}\n{whole}")).expect("writes");
        let err = LossLog::resume(&path, 5).expect_err("bad middle line");
        assert!(err.to_string().contains("line 1"), "{err}");
        let leftovers: Vec<String> = std::fs::read_dir(&dir)
            .expect("lists")
            .filter_map(Result::ok)
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|name| name.contains(".tmp-"))
            .collect();
        assert!(leftovers.is_empty(), "temporaries left: {leftovers:?}");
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
