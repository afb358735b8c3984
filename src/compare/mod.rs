//! `cgp compare`: the success table of finished evals, laid out as the paper's Table I
//! (tasks as columns; the methods and the scripted-demonstrator reference as rows), with
//! each cell's 95 % interval, protocol and provenance; the contact-grounding metrics per
//! method and task; and, measured here, the inference time per method (the paper's
//! Fig. 8). Written as Markdown, CSV, JSON and PNG charts into one folder:
//!
//! ```text
//! OUT/comparison.md      the table, the paper's beside it, grounding, inference time
//! OUT/comparison.csv     one row per (task, method or demonstrator)
//! OUT/comparison.json    everything above, as data
//! OUT/success.png        bars with their 95 % intervals
//! OUT/inference.png      encode / denoise / mapping per method (with --inference-repeats > 0)
//! ```
//!
//! **A cell.** An eval of K checkpoints × N episodes gives the paper's figure, the mean of
//! the K per-checkpoint rates, and the 95 % Wilson interval of all K · N episodes pooled
//! (with N equal per checkpoint the pooled rate equals the mean). It is labelled "K × N",
//! and **reduced** when it has fewer than the paper's 5 × 50. The demonstrator's cell is its
//! collection's success over attempts (`cgp collect`'s report in the dataset), which ran on
//! the collection seeds, not the evaluation's.
//!
//! **Training starts.** An eval rolled out from the run's own training demos (`cgp eval
//! --from-demos`) gets a row of its own, `METHOD (training starts)`, under the method's
//! held-out row: it measures fitting, never generalisation, and is never pooled with it.
//!
//! Everything but the inference figure is a pure function of the eval folders: the same
//! folders give the same bytes.

pub mod chart;
pub mod inference;
mod paper;
pub mod render;
#[cfg(test)]
mod tests;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use cgp_policy::methods::{METHODS, Method};
use cgp_policy::profile::PAPER_N_ACTION_STEPS;
use cgp_policy::run_info::DatasetOrigin;
use serde::{Deserialize, Serialize};

use crate::dataset_io::{COLLECTION_ATTR, CollectReport};
use crate::eval::metrics::GroundingSummary;
use crate::eval::record::{SUMMARY_JSON, Summary, read_json};
use crate::provenance::{PROVENANCE_JSON, Provenance};
use crate::stats::{Z_95, wilson_interval};

pub use paper::{PAPER_TABLE, PaperColumn};

/// The paper's protocol: the last 5 checkpoints, 50 rollouts each.
pub const PAPER_CHECKPOINTS: usize = 5;
/// Rollouts per checkpoint in the paper's protocol.
pub const PAPER_EPISODES: usize = 50;

/// File names in a comparison folder.
pub const COMPARISON_MD: &str = "comparison.md";
/// The CSV table.
pub const COMPARISON_CSV: &str = "comparison.csv";
/// Everything, as JSON.
pub const COMPARISON_JSON: &str = "comparison.json";
/// The success chart.
pub const SUCCESS_PNG: &str = "success.png";
/// The inference-time chart.
pub const INFERENCE_PNG: &str = "inference.png";

/// The row label of the scripted demonstrator.
pub const DEMONSTRATOR: &str = "demonstrator";

/// Between a row's name and its demo count, in a comparison that holds one method (or the
/// demonstrator) at several demo counts on one task: `DP-S · 300 demos`.
pub const DEMOS_SEP: &str = " · ";

/// A row key without its demo count ([`DEMOS_SEP`]) and without [`TRAINING_STARTS`].
pub fn row_base(row: &str) -> &str {
    let row = row.strip_suffix(TRAINING_STARTS).unwrap_or(row);
    row.split(DEMOS_SEP).next().unwrap_or(row)
}

/// The suffix of a method's row of rollouts from its training demos.
pub const TRAINING_STARTS: &str = " (training starts)";

/// The row of `method`'s eval, held out or from its training demos.
pub fn row_key(method: &str, from_training_demos: bool) -> String {
    if from_training_demos {
        format!("{method}{TRAINING_STARTS}")
    } else {
        method.to_owned()
    }
}

/// One method's result on one task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// The task.
    pub task: String,
    /// The row: the method's report name for what it saw ([`row_key`] of
    /// `EvalIdentity::row_name`: DP-VM, DP-S, …, with [`TRAINING_STARTS`] for rollouts
    /// from its training demos), or [`DEMONSTRATOR`].
    pub method: String,
    /// The method's registry name (`cgp`, `dp-vt`, `dp-vm`; empty for the demonstrator):
    /// rows are ordered by it.
    #[serde(default)]
    pub method_id: String,
    /// The paper's figure: the mean of the per-checkpoint success rates.
    pub rate: f64,
    /// 95 % Wilson interval of all episodes pooled.
    pub ci95: [f64; 2],
    /// Successful episodes.
    pub successes: u64,
    /// Episodes.
    pub episodes: u64,
    /// Checkpoints evaluated (0 for the demonstrator).
    pub checkpoints: usize,
    /// Episodes per checkpoint.
    pub episodes_per_checkpoint: usize,
    /// "K × N" (or "N attempts" for the demonstrator), "reduced" when below 5 × 50.
    pub protocol: String,
    /// Fewer than the paper's 5 checkpoints × 50 rollouts.
    pub reduced: bool,
    /// The training profile (empty for the demonstrator).
    pub profile: String,
    /// Training steps of the last evaluated checkpoint.
    pub last_step: u64,
    /// Demos in the dataset it trained on (the demonstrator's: its successes); `None` when
    /// the eval folder keeps no record of its training run.
    #[serde(default)]
    pub demos: Option<usize>,
    /// Failures by kind.
    pub failures: BTreeMap<String, u64>,
    /// Where and when it was measured (absent for an eval written before provenance).
    pub provenance: Option<Provenance>,
    /// The eval folder or dataset it came from.
    pub source: String,
}

/// One eval's contact-grounding metrics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroundingRow {
    /// The task.
    pub task: String,
    /// The method.
    pub method: String,
    /// The metrics over all its episodes.
    pub grounding: GroundingSummary,
}

/// A comparison.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    /// The columns: tasks in registry order.
    pub tasks: Vec<String>,
    /// The rows: methods in table order, then the demonstrator where a dataset was given.
    pub rows: Vec<String>,
    /// Every cell.
    pub cells: Vec<Cell>,
    /// Grounding metrics per (task, method).
    pub grounding: Vec<GroundingRow>,
    /// The inference-time figure, when measured.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub inference: Option<Vec<inference::InferenceRow>>,
}

impl Comparison {
    /// The cell of (`task`, `row`).
    pub fn cell(&self, task: &str, row: &str) -> Option<&Cell> {
        self.cells
            .iter()
            .find(|c| c.task == task && c.method == row)
    }
}

/// The protocol's text, and whether it has fewer rollouts than the paper's. A T_a other
/// than the paper's is named: `5 × 50, T_a = 4`.
fn protocol(checkpoints: usize, episodes: usize, n_action_steps: usize) -> (String, bool) {
    let reduced = checkpoints < PAPER_CHECKPOINTS || episodes < PAPER_EPISODES;
    let mut text = format!("{checkpoints} × {episodes}");
    if reduced {
        text.push_str(", reduced");
    }
    if n_action_steps != PAPER_N_ACTION_STEPS {
        text.push_str(&format!(", T_a = {n_action_steps}"));
    }
    (text, reduced)
}

/// The cell of one finished eval folder.
///
/// # Errors
/// A folder without `summary.json`, an incomplete or sharded eval, or an unknown method,
/// each named.
pub fn eval_cell(dir: &Path) -> anyhow::Result<(Cell, GroundingRow)> {
    let summary: Summary = read_json(&dir.join(SUMMARY_JSON))
        .with_context(|| format!("{} is not a finished `cgp eval` folder", dir.display()))?;
    if let Some(shard) = summary.shard {
        bail!(
            "{} holds shard {}/{} of an eval; merge the shards first (cgp merge)",
            dir.display(),
            shard.index,
            shard.count
        );
    }
    let id = &summary.eval;
    let expected = (id.checkpoints.len() * id.episodes) as u64;
    if !summary.complete || summary.success.episodes != expected {
        bail!(
            "{} is incomplete: {} of {expected} episodes; finish it with `cgp eval --resume`",
            dir.display(),
            summary.success.episodes
        );
    }
    Method::from_name(&id.method).with_context(|| format!("{}", dir.display()))?;
    let provenance_path = dir.join(PROVENANCE_JSON);
    let provenance = if provenance_path.is_file() {
        Some(read_json(&provenance_path)?)
    } else {
        None
    };
    let (text, reduced) = protocol(
        id.checkpoints.len(),
        id.episodes,
        id.protocol.n_action_steps,
    );
    let row = row_key(id.row_name(), id.from_training_demos());
    let cell = Cell {
        task: id.task.clone(),
        method: row.clone(),
        method_id: id.method.clone(),
        rate: summary.mean_over_checkpoints,
        ci95: summary.success.ci95,
        successes: summary.success.successes,
        episodes: summary.success.episodes,
        checkpoints: id.checkpoints.len(),
        episodes_per_checkpoint: id.episodes,
        protocol: text,
        reduced,
        profile: id.profile.clone(),
        last_step: id.checkpoints.last().map_or(0, |c| c.step),
        demos: training_demos(dir, Path::new(&id.run))?,
        failures: summary.failures.clone(),
        provenance,
        source: dir.display().to_string(),
    };
    let row = GroundingRow {
        task: id.task.clone(),
        method: row,
        grounding: summary.grounding.clone(),
    };
    Ok((cell, row))
}

/// The demo count of the dataset an eval's run trained on: from the training record kept
/// beside the eval (`train/dataset.json`, `scripts/keep_result.sh`; for a training-starts
/// eval kept inside its held-out eval's folder, the one beside that), else from the run
/// folder the eval names, if it is still there.
fn training_demos(dir: &Path, run: &Path) -> anyhow::Result<Option<usize>> {
    let beside_parent = dir.parent().map(|p| p.join("train"));
    for folder in [Some(dir.join("train")), beside_parent, Some(run.to_owned())]
        .into_iter()
        .flatten()
    {
        if let Some(origin) = DatasetOrigin::read(&folder).map_err(anyhow::Error::msg)? {
            return Ok(Some(origin.episodes));
        }
    }
    Ok(None)
}

/// The demonstrator's cell from a collected dataset's report (the dataset, or its `cgp info
/// --json` record).
///
/// # Errors
/// A dataset that does not open, or one without a collection report.
pub fn demonstrator_cell(path: &Path) -> anyhow::Result<Cell> {
    // a dataset, or the record of one (`cgp info --data D --json`, which results/ keeps
    // in place of the dataset itself)
    let attrs = if path.is_file() {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("--demos {}: unreadable", path.display()))?;
        serde_json::from_str::<serde_json::Map<String, serde_json::Value>>(&text).with_context(
            || {
                format!(
                    "--demos {}: neither a dataset nor `cgp info --json` output",
                    path.display()
                )
            },
        )?
    } else {
        cgp_data::Dataset::open(path)
            .with_context(|| format!("--demos {}: not a dataset", path.display()))?
            .attrs()
            .clone()
    };
    let task = attrs
        .get("task")
        .and_then(|t| t.as_str())
        .with_context(|| format!("--demos {}: the dataset names no task", path.display()))?
        .to_owned();
    let report: CollectReport = attrs
        .get(COLLECTION_ATTR)
        .and_then(|v| serde_json::from_value(v.clone()).ok())
        .with_context(|| {
            format!(
                "--demos {}: no collection report (collected before cgp recorded one?)",
                path.display()
            )
        })?;
    if report.attempts == 0 {
        bail!("--demos {}: the collection made no attempt", path.display());
    }
    let (lo, hi) = wilson_interval(report.successes, report.attempts, Z_95);
    Ok(Cell {
        task,
        method: DEMONSTRATOR.to_owned(),
        method_id: String::new(),
        rate: report.success_rate(),
        ci95: [lo, hi],
        successes: report.successes,
        episodes: report.attempts,
        checkpoints: 0,
        episodes_per_checkpoint: 0,
        protocol: format!("{} collection attempts", report.attempts),
        reduced: false,
        profile: String::new(),
        last_step: 0,
        demos: Some(report.successes as usize),
        failures: report.failure_kinds.clone(),
        provenance: None,
        source: path.display().to_string(),
    })
}

/// The name of a demonstrator record kept under `results/` (`cgp info --json` of the
/// dataset the runs trained on).
pub const DEMONSTRATOR_RECORD: &str = "demonstrator.json";

/// The kept records under `dir`: every folder holding a `summary.json` (an eval) and
/// every [`DEMONSTRATOR_RECORD`], each list in path order.
///
/// # Errors
/// An unreadable folder, or a folder with neither, named.
pub fn kept_records(dir: &Path) -> anyhow::Result<(Vec<PathBuf>, Vec<PathBuf>)> {
    fn walk(dir: &Path, evals: &mut Vec<PathBuf>, demos: &mut Vec<PathBuf>) -> anyhow::Result<()> {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
            .with_context(|| format!("--results {}: unreadable", dir.display()))?
            .map(|e| e.map(|e| e.path()))
            .collect::<Result<_, _>>()
            .with_context(|| format!("--results {}: unreadable", dir.display()))?;
        entries.sort();
        if entries
            .iter()
            .any(|p| p.file_name() == Some(SUMMARY_JSON.as_ref()))
        {
            evals.push(dir.to_owned());
        }
        for p in entries {
            if p.is_dir() {
                walk(&p, evals, demos)?;
            } else if p.file_name() == Some(DEMONSTRATOR_RECORD.as_ref()) {
                demos.push(p);
            }
        }
        Ok(())
    }
    let (mut evals, mut demos) = (Vec::new(), Vec::new());
    walk(dir, &mut evals, &mut demos)?;
    if evals.is_empty() {
        bail!(
            "--results {}: no eval folder (summary.json) under it",
            dir.display()
        );
    }
    Ok((evals, demos))
}

/// Builds the comparison of eval folders `evals` and demonstrator datasets `demos`.
///
/// # Errors
/// No eval; an eval that is unfinished, sharded or unreadable; two evals (or datasets) of
/// one (task, method), naming both.
pub fn compare(evals: &[PathBuf], demos: &[PathBuf]) -> anyhow::Result<Comparison> {
    if evals.is_empty() {
        bail!("cgp compare: give at least one eval folder (--evals DIR...)");
    }
    let mut cells: Vec<Cell> = Vec::new();
    let mut grounding = Vec::new();
    let add = |cell: Cell, cells: &mut Vec<Cell>| -> anyhow::Result<()> {
        if let Some(other) = cells
            .iter()
            .find(|c| c.task == cell.task && c.method == cell.method && c.demos == cell.demos)
        {
            bail!(
                "{} and {} are both {} on {}{}; give one per task, method and demo count",
                other.source,
                cell.source,
                cell.method,
                cell.task,
                cell.demos
                    .map_or(String::new(), |n| format!(" with {n} demos"))
            );
        }
        cells.push(cell);
        Ok(())
    };
    for dir in evals {
        let (cell, row) = eval_cell(dir)?;
        add(cell, &mut cells)?;
        grounding.push(row);
    }
    for path in demos {
        add(demonstrator_cell(path)?, &mut cells)?;
    }
    name_demo_counts(&mut cells);
    let tasks: Vec<String> = cgp_tasks::task_names()
        .into_iter()
        .filter(|t| cells.iter().any(|c| c.task == *t))
        .map(str::to_owned)
        .collect();
    // methods in registry order; within one, its report names (what it saw) in order,
    // each held out first and then from its training starts
    // (a row named with its demo count: by that count, as a number)
    let mut keys: Vec<(usize, &str, usize, bool, &str)> = cells
        .iter()
        .filter_map(|c| {
            let m = if c.method_id.is_empty() {
                METHODS.len()
            } else {
                METHODS.iter().position(|m| m.name() == c.method_id)?
            };
            let starts = c.method.ends_with(TRAINING_STARTS);
            let count = if c.method.contains(DEMOS_SEP) {
                c.demos.unwrap_or(0)
            } else {
                0
            };
            Some((m, row_base(&c.method), count, starts, c.method.as_str()))
        })
        .collect();
    keys.sort_unstable();
    keys.dedup();
    let rows: Vec<String> = keys.into_iter().map(|k| k.4.to_owned()).collect();
    let order = |task: &str, method: &str| {
        (
            tasks.iter().position(|t| t == task),
            rows.iter().position(|r| r == method),
        )
    };
    cells.sort_by_key(|c| order(&c.task, &c.method));
    grounding.sort_by_key(|g| order(&g.task, &g.method));
    Ok(Comparison {
        tasks,
        rows,
        cells,
        grounding,
        inference: None,
    })
}

/// Where one row holds cells of several demo counts on one task, every cell of that row
/// is named with its count (`DP-S · 300 demos`), so that each count gets a row of its own.
fn name_demo_counts(cells: &mut [Cell]) {
    let mut split: Vec<String> = Vec::new();
    for (i, a) in cells.iter().enumerate() {
        let clash = cells[..i]
            .iter()
            .any(|b| b.task == a.task && b.method == a.method && b.demos != a.demos);
        if clash && !split.contains(&a.method) {
            split.push(a.method.clone());
        }
    }
    for c in cells.iter_mut().filter(|c| split.contains(&c.method)) {
        let n = c
            .demos
            .map_or_else(|| "? demos".to_owned(), |n| format!("{n} demos"));
        c.method = match c.method.strip_suffix(TRAINING_STARTS) {
            Some(base) => format!("{base}{DEMOS_SEP}{n}{TRAINING_STARTS}"),
            None => format!("{}{DEMOS_SEP}{n}", c.method),
        };
    }
}

/// Writes the comparison's files into `out` (created if missing); returns their paths.
///
/// # Errors
/// I/O or drawing errors, naming the file.
pub fn write(comparison: &Comparison, out: &Path) -> anyhow::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut written = Vec::new();
    let mut put = |name: &str, bytes: Vec<u8>| -> anyhow::Result<()> {
        let path = out.join(name);
        let tmp = out.join(format!("{name}.tmp"));
        std::fs::write(&tmp, bytes).with_context(|| format!("writing {}", tmp.display()))?;
        std::fs::rename(&tmp, &path).with_context(|| format!("writing {}", path.display()))?;
        written.push(path);
        Ok(())
    };
    put(COMPARISON_MD, render::markdown(comparison).into_bytes())?;
    put(COMPARISON_CSV, render::csv(comparison).into_bytes())?;
    let mut json = serde_json::to_string_pretty(comparison)?;
    json.push('\n');
    put(COMPARISON_JSON, json.into_bytes())?;
    put(
        SUCCESS_PNG,
        chart::success_png(comparison).with_context(|| format!("drawing {SUCCESS_PNG}"))?,
    )?;
    if let Some(rows) = comparison.inference.as_deref().filter(|r| !r.is_empty()) {
        put(
            INFERENCE_PNG,
            chart::inference_png(rows).with_context(|| format!("drawing {INFERENCE_PNG}"))?,
        )?;
    }
    Ok(written)
}
