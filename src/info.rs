//! `cgp info`: what a dataset holds — episodes, steps, every array's dtype, shape and
//! chunking, the task and its settings, the collection statistics, how much of the
//! robot's contact force its tactile stream sensed ([`crate::contact_stats`]), and the size
//! on disk.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use cgp_data::Dataset;
use clap::Args;
use serde_json::{Value, json};

use crate::contact_stats::ContactStats;
use crate::dataset_io::COLLECTION_ATTR;

/// Arguments of `cgp info`.
#[derive(Debug, Args)]
pub struct InfoArgs {
    /// The dataset folder written by `cgp collect`.
    #[arg(long)]
    pub data: PathBuf,
    /// Print as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Bytes of every file under `root`.
///
/// # Errors
/// A folder that cannot be read.
pub fn size_on_disk(root: &Path) -> std::io::Result<u64> {
    let mut total = 0;
    let mut stack = vec![root.to_owned()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir)? {
            let entry = entry?;
            let meta = entry.metadata()?;
            if meta.is_dir() {
                stack.push(entry.path());
            } else {
                total += meta.len();
            }
        }
    }
    Ok(total)
}

/// The dataset's description as JSON.
///
/// # Errors
/// A missing or corrupt dataset, naming the array.
pub fn describe(path: &Path) -> anyhow::Result<Value> {
    let ds = Dataset::open(path).with_context(|| format!("opening {}", path.display()))?;
    let arrays = |keys: Vec<String>, group: &str| -> anyhow::Result<Value> {
        let mut out = serde_json::Map::new();
        for key in keys {
            let info = if group == "data" {
                ds.array_info(&key)?
            } else {
                let spec = ds.schema().meta_spec(&key).context("meta spec")?;
                let mut shape = vec![ds.num_episodes()];
                shape.extend(&spec.step_shape);
                cgp_data::ArrayInfo {
                    dtype: spec.dtype,
                    shape,
                    chunk_steps: spec.chunk_steps,
                }
            };
            out.insert(
                format!("{group}/{key}"),
                json!({
                    "dtype": info.dtype.zarr_name(),
                    "shape": info.shape,
                    "chunk_steps": info.chunk_steps,
                }),
            );
        }
        Ok(Value::Object(out))
    };
    let attrs = ds.attrs();
    let lengths: Vec<usize> = (0..ds.num_episodes())
        .map(|k| ds.episode_range(k).map(|r| r.len()))
        .collect::<Result<_, _>>()?;
    Ok(json!({
        "path": path,
        "task": attrs.get("task"),
        "robot": attrs.get("robot"),
        "seed": attrs.get("seed"),
        "episodes": ds.num_episodes(),
        "steps": ds.num_steps(),
        "episode_steps": {
            "min": lengths.iter().min(),
            "max": lengths.iter().max(),
            "mean": lengths.iter().sum::<usize>() as f64 / lengths.len().max(1) as f64,
        },
        "data": arrays(ds.keys(), "data")?,
        "meta": arrays(ds.meta_keys(), "meta")?,
        "camera": attrs.get("camera"),
        "rates": attrs.get("rates"),
        "task_config": attrs.get("task_config"),
        "object_state_layout": attrs.get(cgp_data::OBJECT_STATE_LAYOUT_ATTR),
        "collection": attrs.get(COLLECTION_ATTR),
        "contact": crate::contact_stats::contact_stats(&ds)?,
        "bytes_on_disk": size_on_disk(path).with_context(|| format!("sizing {}", path.display()))?,
        "format_version": attrs.get("format_version"),
        "cgp_version": attrs.get("cgp_version"),
        "mujoco_version": attrs.get("mujoco_version"),
    }))
}

/// Prints the description.
///
/// # Errors
/// As [`describe`].
pub fn run(args: &InfoArgs) -> anyhow::Result<ExitCode> {
    let d = describe(&args.data)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&d)?);
        return Ok(ExitCode::SUCCESS);
    }
    let show = |v: &Value| match v {
        Value::String(s) => s.clone(),
        Value::Null => "-".into(),
        other => other.to_string(),
    };
    println!("{}", args.data.display());
    println!(
        "  task {}, robot {}, seed {}",
        show(&d["task"]),
        show(&d["robot"]),
        show(&d["seed"])
    );
    println!(
        "  {} episodes, {} steps (per episode {}..{}, mean {:.1})",
        d["episodes"],
        d["steps"],
        show(&d["episode_steps"]["min"]),
        show(&d["episode_steps"]["max"]),
        d["episode_steps"]["mean"].as_f64().unwrap_or(0.0)
    );
    for group in ["data", "meta"] {
        if let Some(arrays) = d[group].as_object() {
            for (key, a) in arrays {
                println!(
                    "  {key:<24} {:<8} {} (chunks of {} rows)",
                    show(&a["dtype"]),
                    a["shape"],
                    a["chunk_steps"]
                );
            }
        }
    }
    println!("  camera {}", show(&d["camera"]));
    println!("  rates {}", show(&d["rates"]));
    println!("  task config {}", show(&d["task_config"]));
    if let Some(fields) = d["object_state_layout"].as_array() {
        let names: Vec<String> = fields
            .iter()
            .map(|f| {
                let width = f["end"]
                    .as_u64()
                    .unwrap_or(0)
                    .saturating_sub(f["start"].as_u64().unwrap_or(0));
                format!("{} ({width})", f["name"].as_str().unwrap_or("?"))
            })
            .collect();
        println!("  object features {}", names.join(", "));
    }
    println!("  collection {}", show(&d["collection"]));
    match serde_json::from_value::<Option<ContactStats>>(d["contact"].clone())? {
        Some(c) => println!("  contact: {}", c.line()),
        None => println!("  contact: not recorded (collected before data/contact_force_n)"),
    }
    println!(
        "  {:.1} MB on disk",
        d["bytes_on_disk"].as_f64().unwrap_or(0.0) / 1e6
    );
    Ok(ExitCode::SUCCESS)
}
