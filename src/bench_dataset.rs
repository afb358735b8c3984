//! `cgp bench dataset`: what the chunk codec costs. The episodes of a dataset are read
//! into memory once, then written anew with each codec through [`DatasetWriter`] (the
//! collector's path, atomic appends included), measured for write time and size on disk,
//! and read back in full (Rust, and with `--python` Python zarr 3 through
//! `scripts/check_dataset.py`, which reads every array).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use cgp_data::{ChunkCodec, Dataset, DatasetWriter};
use clap::Args;
use serde::Serialize;

/// Arguments of `cgp bench dataset`.
#[derive(Debug, Args)]
pub struct DatasetBenchArgs {
    /// The dataset folder to re-encode (unchanged).
    #[arg(long)]
    pub data: PathBuf,
    /// Also time Python zarr 3 reading each copy in full (scripts/check_dataset.py).
    #[arg(long)]
    pub python: bool,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// The codecs compared.
const CODECS: [ChunkCodec; 5] = [
    ChunkCodec::Gzip(1),
    ChunkCodec::Gzip(3),
    ChunkCodec::Gzip(6),
    ChunkCodec::Zstd(1),
    ChunkCodec::Zstd(3),
];

#[derive(Debug, Serialize)]
struct CodecRow {
    codec: String,
    write_secs: f64,
    bytes: u64,
    rust_read_secs: f64,
    python_read_secs: Option<f64>,
}

fn python_read_secs(copy: &Path) -> anyhow::Result<f64> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/check_dataset.py");
    let start = Instant::now();
    let out = std::process::Command::new("python3")
        .arg(&script)
        .arg(copy)
        .output()
        .context("running python3 scripts/check_dataset.py")?;
    let secs = start.elapsed().as_secs_f64();
    anyhow::ensure!(
        out.status.success(),
        "check_dataset.py could not read the {} copy: {}",
        copy.display(),
        String::from_utf8_lossy(&out.stdout)
    );
    Ok(secs)
}

/// Runs `cgp bench dataset`.
///
/// # Errors
/// A missing or corrupt dataset, or a copy that cannot be written or read back.
pub fn run(args: &DatasetBenchArgs) -> anyhow::Result<ExitCode> {
    let ds =
        Dataset::open(&args.data).with_context(|| format!("opening {}", args.data.display()))?;
    let episodes = (0..ds.num_episodes())
        .map(|k| ds.read_episode(k))
        .collect::<Result<Vec<_>, _>>()?;
    let mut attrs = ds.attrs().clone();
    for reserved in cgp_data::RESERVED_ATTRS {
        attrs.remove(reserved);
    }
    let scratch = std::env::temp_dir().join(format!("cgp-bench-dataset-{}", std::process::id()));
    let mut rows = Vec::new();
    for codec in CODECS {
        let copy = scratch.join(codec.to_string().replace(' ', "-"));
        let _ = std::fs::remove_dir_all(&copy);
        let start = Instant::now();
        let mut w = DatasetWriter::create_with_codec(
            &copy,
            ds.schema().clone(),
            serde_json::Value::Object(attrs.clone()),
            codec,
        )?;
        for e in &episodes {
            w.append_episode(e)?;
        }
        drop(w);
        let write_secs = start.elapsed().as_secs_f64();
        let bytes = crate::info::size_on_disk(&copy)?;
        let start = Instant::now();
        let back = Dataset::open(&copy)?;
        for k in 0..back.num_episodes() {
            anyhow::ensure!(
                back.read_episode(k)? == episodes[k],
                "{codec}: episode {k} does not read back equal"
            );
        }
        let rust_read_secs = start.elapsed().as_secs_f64();
        let python_read_secs = if args.python {
            Some(python_read_secs(&copy)?)
        } else {
            None
        };
        let _ = std::fs::remove_dir_all(&copy);
        if !args.json {
            eprintln!("measured {codec}");
        }
        rows.push(CodecRow {
            codec: codec.to_string(),
            write_secs,
            bytes,
            rust_read_secs,
            python_read_secs,
        });
    }
    let _ = std::fs::remove_dir_all(&scratch);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "{}: {} episodes, {} steps",
        args.data.display(),
        ds.num_episodes(),
        ds.num_steps()
    );
    println!("| codec | write s | size MB | read s (Rust) | read s (Python zarr 3) |");
    println!("| --- | ---: | ---: | ---: | ---: |");
    for r in &rows {
        println!(
            "| {} | {:.2} | {:.1} | {:.2} | {} |",
            r.codec,
            r.write_secs,
            r.bytes as f64 / 1e6,
            r.rust_read_secs,
            r.python_read_secs
                .map_or_else(|| "—".to_owned(), |s| format!("{s:.2}"))
        );
    }
    Ok(ExitCode::SUCCESS)
}
