//! `cgp merge`: the shard folders of one eval combined into one, equal to an unsharded
//! run of it.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};

use super::ensure_same;
use super::record::{
    self, EPISODES_JSONL, EVAL_JSON, EvalFile, EvalRecord, JsonLines, SUMMARY_JSON, Shard, Summary,
    read_json, summarize, write_json_atomic,
};
use crate::provenance::{PROVENANCE_JSON, Provenance};

/// Merges shard folders into `out`: the records of every shard of one eval, in job order,
/// and the summary recomputed from them, equal to a single run's.
///
/// # Errors
/// Folders of different evals, missing or duplicate shards, incomplete shards, or I/O.
pub fn merge(dirs: &[PathBuf], out: &Path) -> anyhow::Result<Summary> {
    let mut files: Vec<(EvalFile, Vec<EvalRecord>, PathBuf)> = Vec::new();
    for dir in dirs {
        let file: EvalFile = read_json(&dir.join(EVAL_JSON))?;
        let (records, _) = record::read_lines(&dir.join(EPISODES_JSONL))?;
        files.push((file, records, dir.clone()));
    }
    let Some((first, _, first_dir)) = files.first() else {
        bail!("cgp merge: give at least one eval folder");
    };
    let identity = first.identity.clone();
    let count = first.shard.count;
    let mut seen = vec![None; count];
    for (file, _, dir) in &files {
        ensure_same(&identity, &file.identity, || {
            format!(
                "{} and {} are different evals",
                first_dir.display(),
                dir.display()
            )
        })?;
        if file.shard.count != count {
            bail!(
                "{}: shard {}/{}, but {} is one of {count}",
                dir.display(),
                file.shard.index,
                file.shard.count,
                first_dir.display()
            );
        }
        if let Some(other) = seen[file.shard.index].replace(dir.clone()) {
            bail!(
                "shard {}/{count} given twice: {} and {}",
                file.shard.index,
                other.display(),
                dir.display()
            );
        }
    }
    if let Some(i) = seen.iter().position(Option::is_none) {
        bail!("shard {i}/{count} is missing");
    }
    let total = identity.checkpoints.len() * identity.episodes;
    let mut all: Vec<EvalRecord> = files.into_iter().flat_map(|(_, r, _)| r).collect();
    all.sort_by_key(|r| r.index);
    if all.len() != total || all.iter().enumerate().any(|(g, r)| r.index != g as u64) {
        bail!(
            "the shards hold {} of the eval's {total} episodes; finish them (cgp eval --resume) first",
            all.len()
        );
    }
    let file = EvalFile {
        identity,
        shard: Shard::ALL,
    };
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    if out.join(EVAL_JSON).exists() {
        bail!("{} already holds an eval", out.display());
    }
    write_json_atomic(&out.join(EVAL_JSON), &file)?;
    let (mut lines, _): (JsonLines, Vec<EvalRecord>) = JsonLines::open(&out.join(EPISODES_JSONL))?;
    for r in &all {
        lines.append(r)?;
    }
    let summary = summarize(&file, &all, total);
    write_json_atomic(&out.join(SUMMARY_JSON), &summary)?;
    // where and when the shards ran, for `cgp compare`
    let parts: Vec<Provenance> = dirs
        .iter()
        .map(|d| d.join(PROVENANCE_JSON))
        .filter(|p| p.is_file())
        .map(|p| read_json(&p))
        .collect::<anyhow::Result<_>>()?;
    if let Some(p) = Provenance::combine(&parts) {
        write_json_atomic(&out.join(PROVENANCE_JSON), &p)?;
    }
    Ok(summary)
}
