//! `cgp pipeline` end to end through the real binary: a tiny pipeline run straight, and the
//! same pipeline killed (SIGKILL) at seeded instants spread over its stages and resumed
//! with `--resume` until it finishes, must end with the same dataset, evals and table.

mod common;

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use common::{arg, killed_after, lcg, scratch, tiny_profile};

fn pipeline_args<'a>(profile: &'a str, out: &'a str) -> Vec<&'a str> {
    vec![
        "pipeline",
        "--task",
        "box-flip",
        "--preset",
        "quick",
        "--profile",
        profile,
        "--demos",
        "2",
        "--episodes",
        "2",
        "--last",
        "2",
        "--record",
        "1",
        "--inference-repeats",
        "1",
        "--threads",
        "2",
        "--out",
        out,
        "--quiet",
    ]
}

/// What must not depend on kills: the dataset, each eval's records and summary, and the
/// table (its CSV holds no wall-clock figure). The pipelines' folder names, which the
/// evals and the table record, are the one difference allowed.
fn results(out: &Path) -> Vec<(String, Vec<u8>)> {
    let here = out.display().to_string();
    let text = |bytes: Vec<u8>| {
        String::from_utf8(bytes)
            .expect("utf-8")
            .replace(&here, "OUT")
            .into_bytes()
    };
    let mut files = Vec::new();
    for (rel, bytes) in common::files(&out.join("data")) {
        files.push((format!("data/{}", rel.display()), bytes));
    }
    for m in ["cgp", "dp-vt", "dp-vm"] {
        for name in ["episodes.jsonl", "summary.json", "eval.json"] {
            let path = out.join("evals").join(m).join(name);
            files.push((
                format!("evals/{m}/{name}"),
                text(std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))),
            ));
        }
    }
    let csv = std::fs::read(out.join("compare/comparison.csv")).expect("csv");
    files.push(("compare/comparison.csv".into(), text(csv)));
    files
}

#[test]
fn a_killed_pipeline_resumes_to_the_uninterrupted_result() {
    let dir = scratch("pipeline", "kill");
    let profile = tiny_profile(&dir, |t| {
        t.replace("vae_steps = 150", "vae_steps = 30")
            .replace("mapping_steps = 150", "mapping_steps = 30")
            .replace("diffusion_steps = 400", "diffusion_steps = 60")
            .replace("checkpoint_every = 100", "checkpoint_every = 20")
    });
    let straight = dir.join("straight");
    let started = Instant::now();
    let (ok, text) = common::cgp(&pipeline_args(arg(&profile), arg(&straight)));
    assert!(ok, "{text}");
    let whole_ms = started.elapsed().as_millis() as u64;
    for want in [
        "[1/9] collect 2 demos",
        "[2/9] train cgp",
        "[5/9] eval cgp: last 2 checkpoints x 2 rollouts",
        "[8/9] record 1 rollouts of cgp",
        "[9/9] compare",
        "rollouts-cgp.rrd",
    ] {
        assert!(text.contains(want), "{want:?} missing from:\n{text}");
    }
    for f in [
        "compare/comparison.md",
        "compare/success.png",
        "compare/inference.png",
        "rollouts-cgp.rrd",
    ] {
        assert!(straight.join(f).is_file(), "{f}");
    }
    let md = std::fs::read_to_string(straight.join("compare/comparison.md")).expect("md");
    assert!(md.contains("Scripted demonstrator (reference)"), "{md}");
    assert!(md.contains("2 × 2, reduced"), "{md}");
    assert!(md.contains("## Inference time"), "{md}");

    // a different spec on the same folder is refused by field
    let mut other = pipeline_args(arg(&profile), arg(&straight));
    other[8] = "3";
    other.push("--resume");
    let (ok, text) = common::cgp(&other);
    assert!(
        !ok && text.contains("holds another pipeline (demos"),
        "{text}"
    );
    let (ok, text) = common::cgp(&pipeline_args(arg(&profile), arg(&straight)));
    assert!(!ok && text.contains("pass --resume"), "{text}");

    // kills at seeded instants across the whole run, then a last resume
    let killed = dir.join("killed");
    let mut state = 11u64;
    let mut kills = 0;
    let mut args = pipeline_args(arg(&profile), arg(&killed));
    args.push("--resume");
    let deadline = Instant::now() + Duration::from_millis(4 * whole_ms + 60_000);
    while kills < 6 && Instant::now() < deadline {
        let wait = Duration::from_millis(2_000 + lcg(&mut state) % (whole_ms / 4).max(1));
        let mut command = Command::new(env!("CARGO_BIN_EXE_cgp"));
        command.args(&args);
        if !killed_after(&mut command, wait) {
            break; // it finished before the kill
        }
        kills += 1;
    }
    assert!(kills >= 3, "only {kills} kills landed");
    let (ok, text) = common::cgp(&args);
    assert!(ok, "{text}");
    let (want, got) = (results(&straight), results(&killed));
    assert_eq!(want.len(), got.len());
    for ((name, a), (other, b)) in want.iter().zip(&got) {
        assert_eq!(name, other);
        assert!(a == b, "{name} differs after {kills} kills");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
