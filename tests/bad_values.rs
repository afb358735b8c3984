//! Every subcommand fed a table of bad values: each is refused with an error that names
//! the value or the flag, exit status 1 (our error) or 2 (clap's usage error), and never
//! a panic. Edited training profiles are part of the table, and a fresh run that fails
//! leaves nothing behind that blocks the same command once the cause is fixed.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

mod common;

use common::{arg, collect_tiny, copy_dir, scratch, tiny_profile};

/// A tiny box-flip dataset and a 2-step dp-vm run on it, made once per test binary.
fn fixture() -> &'static (PathBuf, PathBuf) {
    static FIXTURE: OnceLock<(PathBuf, PathBuf)> = OnceLock::new();
    FIXTURE.get_or_init(|| {
        let dir = scratch("bad-values", "fixture");
        let data = dir.join("data");
        collect_tiny("box-flip", 2, &data);
        let profile = tiny_profile(&dir, |t| {
            t.replace("diffusion_steps = 400", "diffusion_steps = 2")
                .replace("checkpoint_every = 100", "checkpoint_every = 1")
        });
        let run = dir.join("run");
        // with --json: stdout is one JSON summary (the progress lines go to stderr)
        let summary = common::cgp_json(&[
            "train",
            "--method",
            "dp-vm",
            "--data",
            arg(&data),
            "--out",
            arg(&run),
            "--profile",
            arg(&profile),
            "--quiet",
            "--json",
        ]);
        assert_eq!(summary["method"], "dp-vm");
        assert_eq!(summary["stages"][0]["name"], "diffusion");
        assert_eq!(summary["stages"][0]["steps"], 2);
        (data, run)
    })
}

/// Runs `cgp args` (at most 120 s); its exit code and stdout + stderr.
fn cgp_status(args: &[String]) -> (Option<i32>, String) {
    let dir = std::env::temp_dir().join(format!("cgp-bad-values-out-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    static NEXT: AtomicUsize = AtomicUsize::new(0);
    let stem = dir.join(NEXT.fetch_add(1, Ordering::Relaxed).to_string());
    let (out, err) = (stem.with_extension("out"), stem.with_extension("err"));
    let mut child = Command::new(env!("CARGO_BIN_EXE_cgp"))
        .args(args)
        .stdout(std::fs::File::create(&out).expect("out"))
        .stderr(std::fs::File::create(&err).expect("err"))
        .spawn()
        .expect("cgp runs");
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().expect("status") {
            break status;
        }
        if start.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            let _ = child.wait();
            panic!("cgp {} still ran after 120 s", args.join(" "));
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let text = format!(
        "{}{}",
        std::fs::read_to_string(&out).unwrap_or_default(),
        std::fs::read_to_string(&err).unwrap_or_default()
    );
    (status.code(), text)
}

/// One row: the arguments, and what the error must say.
struct Row {
    args: Vec<String>,
    says: Vec<String>,
}

fn row(args: &[&str], says: &[&str]) -> Row {
    Row {
        args: args.iter().map(|s| (*s).to_owned()).collect(),
        says: says.iter().map(|s| (*s).to_owned()).collect(),
    }
}

fn check(rows: &[Row]) {
    let mut failures = Vec::new();
    for r in rows {
        let (code, text) = cgp_status(&r.args);
        let named = r.says.iter().all(|s| text.contains(s.as_str()));
        let panicked = text.contains("panicked") || text.contains("RUST_BACKTRACE");
        if !matches!(code, Some(1 | 2)) || !named || panicked {
            failures.push(format!(
                "cgp {}: exit {code:?}, wanted an error naming {:?}:\n{text}",
                r.args.join(" "),
                r.says
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} rows:\n{}",
        failures.len(),
        rows.len(),
        failures.join("\n---\n")
    );
}

#[test]
fn bad_arguments_of_every_subcommand_are_named_without_a_panic() {
    let (data, run) = fixture();
    let (d, r) = (arg(data), arg(run));
    let dir = scratch("bad-values", "args");
    let o = dir.join("o");
    let o = arg(&o);
    let missing = "/nonexistent/cgp-bad-values";
    // a dataset whose episode index is cut: refused by name, not indexed past its end
    let corrupt = dir.join("corrupt");
    copy_dir(data, &corrupt);
    let ends = std::fs::read_dir(corrupt.join("meta").join("episode_ends"))
        .expect("episode_ends")
        .map(|e| e.expect("entry").path())
        .find(|p| p.is_file() && p.file_name().is_some_and(|n| n != "zarr.json"))
        .or_else(|| {
            let c = corrupt.join("meta").join("episode_ends").join("c");
            std::fs::read_dir(&c)
                .ok()?
                .map(|e| e.expect("entry").path())
                .find(|p| p.is_file())
        })
        .expect("an episode_ends chunk");
    std::fs::write(&ends, b"\x01\x02").expect("cut");
    let corrupt = arg(&corrupt);
    check(&[
        // top level and the listing commands
        row(&["frobnicate"], &["frobnicate"]),
        row(&["robots", "--bogus"], &["--bogus"]),
        row(&["tasks", "--bogus"], &["--bogus"]),
        row(&["doctor", "--bogus"], &["--bogus"]),
        row(&["sensors", "--robot", "nope"], &["nope", "ur5e_dg5f"]),
        // demo
        row(&["demo", "--duration-secs=-1"], &["--duration-secs"]),
        row(&["demo", "--duration-secs", "nan"], &["--duration-secs"]),
        row(&["demo", "--width", "0", "--png", o], &["0x240"]),
        row(&["demo", "--width", "100000", "--png", o], &["100000x240"]),
        row(&["demo", "--height", "x"], &["--height", "x"]),
        // record
        row(&["record", "press", "--robot", "nope"], &["nope"]),
        row(
            &["record", "press", "--depth-m", "nan", "--out", o],
            &["--depth-m"],
        ),
        row(
            &["record", "press", "--depth-m=-1", "--out", o],
            &["--depth-m"],
        ),
        // collect
        row(
            &["collect", "--task", "nope", "--out", o],
            &["nope", "box-flip"],
        ),
        row(
            &[
                "collect",
                "--task",
                "box-flip",
                "--episodes",
                "0",
                "--out",
                o,
            ],
            &["--episodes"],
        ),
        row(
            &[
                "collect",
                "--task",
                "box-flip",
                "--workers",
                "0",
                "--out",
                o,
            ],
            &["--workers"],
        ),
        row(
            &[
                "collect",
                "--task",
                "box-flip",
                "--max-attempts",
                "0",
                "--out",
                o,
            ],
            &["--max-attempts"],
        ),
        row(
            &[
                "collect",
                "--task",
                "box-flip",
                "--camera-height",
                "0",
                "--out",
                o,
            ],
            &["0"],
        ),
        row(
            &[
                "collect",
                "--task",
                "box-flip",
                "--camera-width",
                "100000",
                "--out",
                o,
            ],
            &["100000"],
        ),
        row(
            &[
                "collect",
                "--task",
                "box-flip",
                "--episodes",
                "1",
                "--out",
                "/dev/null/x",
            ],
            &["/dev/null/x"],
        ),
        // replay
        row(
            &["replay", "--data", missing, "--episode", "0", "--rrd", o],
            &[missing],
        ),
        row(
            &["replay", "--data", d, "--episode", "99", "--rrd", o],
            &["99"],
        ),
        row(
            &["replay", "--data", corrupt, "--episode", "0", "--rrd", o],
            &["episode_ends"],
        ),
        // train (the profile table is its own test)
        row(
            &["train", "--method", "nope", "--data", d, "--out", o],
            &["nope", "cgp, dp-vt, dp-vm"],
        ),
        row(
            &[
                "train",
                "--method",
                "dp-vm",
                "--data",
                d,
                "--out",
                o,
                "--profile",
                "bogus",
            ],
            &["bogus", "paper, cpu, cpu-state, quick"],
        ),
        row(
            &[
                "train", "--method", "dp-vm", "--data", d, "--out", o, "--device", "tpu",
            ],
            &["tpu", "flex"],
        ),
        row(
            &[
                "train",
                "--method",
                "dp-vm",
                "--data",
                d,
                "--out",
                o,
                "--threads",
                "0",
            ],
            &["--threads"],
        ),
        row(
            &["train", "--method", "dp-vm", "--data", missing, "--out", o],
            &[missing],
        ),
        row(
            &["train", "--method", "dp-vm", "--data", corrupt, "--out", o],
            &["episode_ends"],
        ),
        // eval and merge
        row(
            &["eval", "--run", missing, "--task", "box-flip", "--out", o],
            &[missing],
        ),
        row(
            &[
                "eval",
                "--run",
                r,
                "--task",
                "box-flip",
                "--out",
                o,
                "--video",
                "1",
                "--video-format",
                "mkv",
            ],
            &["mkv", "gif", "mp4"],
        ),
        row(
            &[
                "eval",
                "--run",
                r,
                "--task",
                "box-flip",
                "--out",
                o,
                "--video-format",
                "mp4",
            ],
            &["--video"],
        ),
        row(
            &["eval", "--run", r, "--task", "nope", "--out", o],
            &["nope", "box-flip"],
        ),
        row(
            &[
                "eval",
                "--run",
                r,
                "--task",
                "box-flip",
                "--episodes",
                "0",
                "--out",
                o,
            ],
            &["--episodes"],
        ),
        row(
            &[
                "eval",
                "--run",
                r,
                "--task",
                "box-flip",
                "--workers",
                "0",
                "--out",
                o,
            ],
            &["--workers"],
        ),
        row(
            &[
                "eval",
                "--run",
                r,
                "--task",
                "box-flip",
                "--envs-per-worker",
                "0",
                "--out",
                o,
            ],
            &["--envs-per-worker"],
        ),
        row(
            &[
                "eval",
                "--run",
                r,
                "--task",
                "box-flip",
                "--threads",
                "0",
                "--out",
                o,
            ],
            &["--threads"],
        ),
        row(
            &[
                "eval", "--run", r, "--task", "box-flip", "--shard", "3/2", "--out", o,
            ],
            &["3/2"],
        ),
        row(
            &[
                "eval", "--run", r, "--task", "box-flip", "--shard", "x", "--out", o,
            ],
            &["--shard", "x"],
        ),
        row(
            &[
                "eval", "--run", r, "--task", "box-flip", "--last", "0", "--out", o,
            ],
            &["--last"],
        ),
        row(
            &[
                "eval", "--run", r, "--task", "box-flip", "--device", "tpu", "--out", o,
            ],
            &["tpu"],
        ),
        row(
            &["eval", "--run", r, "--task", "jar-open", "--out", o],
            &["jar-open"],
        ),
        row(
            &[
                "eval",
                "--run",
                r,
                "--checkpoint",
                missing,
                "--task",
                "box-flip",
                "--out",
                o,
            ],
            &[missing],
        ),
        row(&["merge", missing, "--out", o], &[missing]),
        // compare and pipeline
        row(&["compare", "--evals", missing, "--out", o], &[missing]),
        row(
            &["compare", "--evals", d, "--out", o],
            &[d, "not a finished `cgp eval` folder"],
        ),
        row(&["compare", "--out", o], &["--evals"]),
        row(
            &[
                "pipeline", "--task", "box-flip", "--preset", "turbo", "--out", o,
            ],
            &["turbo", "quick"],
        ),
        row(
            &["pipeline", "--task", "box-flip", "--demos", "0", "--out", o],
            &["--demos 0"],
        ),
        row(
            &["pipeline", "--task", "box-flip", "--last", "9", "--out", o],
            &["--last 9", "checkpoint_keep"],
        ),
        row(
            &[
                "pipeline",
                "--task",
                "box-flip",
                "--profile",
                "bogus",
                "--out",
                o,
            ],
            &["bogus"],
        ),
        row(
            &["pipeline", "--task", "box-flip", "--out", d],
            &["not empty and holds no pipeline"],
        ),
        // plot, info, export, completions
        row(&["plot", "--run", missing], &[missing]),
        row(&["plot", "--run", d], &["no loss_<stage>.jsonl"]),
        row(&["info", "--data", missing], &[missing]),
        row(&["info", "--data", corrupt], &["episode_ends"]),
        row(
            &["export", "--data", d, "--format", "parquet", "--out", o],
            &["parquet", "zarr2", "lerobot"],
        ),
        row(
            &["export", "--data", d, "--format", "lerobot", "--out", d],
            &["already exists"],
        ),
        row(
            &[
                "export", "--data", corrupt, "--format", "lerobot", "--out", o,
            ],
            &["episode_ends"],
        ),
        row(
            &["replay", "--data", d, "--episode", "99", "--mp4", o],
            &["99"],
        ),
        row(
            &["export", "--data", d, "--format", "zarr2", "--out", d],
            &["already exists"],
        ),
        row(
            &["export", "--data", corrupt, "--format", "zarr2", "--out", o],
            &["episode_ends"],
        ),
        row(&["completions", "tcsh"], &["tcsh", "bash"]),
        row(&["bench", "dataset", "--data", missing], &[missing]),
        // bench
        row(&["bench", "control", "--robot", "nope"], &["nope"]),
        row(&["bench", "control", "--steps", "0"], &["--steps"]),
        row(&["bench", "control", "--repeats", "0"], &["--repeats"]),
        row(&["bench", "sensors", "--steps", "0"], &["--steps"]),
        row(&["bench", "sensors", "--repeats", "0"], &["--repeats"]),
        row(&["bench", "policy", "--profiles", "bogus"], &["bogus"]),
        row(&["bench", "policy", "--methods", "nope"], &["nope"]),
        row(&["bench", "policy", "--batches", "0"], &["--batches"]),
        row(&["bench", "policy", "--repeats", "0"], &["--repeats"]),
        row(&["bench", "policy", "--threads", "0"], &["--threads"]),
        row(&["bench", "policy", "--device", "tpu"], &["tpu"]),
        row(
            &["bench", "eval", "--runs", missing, "--task", "box-flip"],
            &[missing],
        ),
        row(&["bench", "eval", "--runs", r, "--task", "nope"], &["nope"]),
        row(
            &[
                "bench",
                "eval",
                "--runs",
                r,
                "--task",
                "box-flip",
                "--workers",
                "0",
            ],
            &["--workers"],
        ),
    ]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Profiles a user may write: every bad one is refused naming the field, before anything
/// is built or written; a fresh run that fails after its files were written takes them
/// back, so the same command runs once the profile is fixed.
#[test]
fn bad_profile_values_are_named_and_leave_no_run_behind() {
    let (data, _) = fixture();
    let dir = scratch("bad-values", "profiles");
    let mut rows = Vec::new();
    let mut outs = Vec::new();
    for (i, (from, to, field)) in [
        ("kernel_size = 5", "kernel_size = 4", "unet.kernel_size"),
        (
            "num_keypoints = 8",
            "num_keypoints = 0",
            "vision.num_keypoints",
        ),
        ("n_groups = 8", "n_groups = 3", "unet.n_groups"),
        (
            "step_embed_dim = 32",
            "step_embed_dim = 31",
            "unet.step_embed_dim",
        ),
        ("down_dims = [32, 64]", "down_dims = []", "unet.down_dims"),
        (
            "down_dims = [32, 64]",
            "down_dims = [8, 8, 8, 8, 8, 8]",
            "unet.down_dims",
        ),
        (
            "crop_size = [22, 29]",
            "crop_size = [0, 29]",
            "vision.crop_size",
        ),
        (
            "crop_size = [22, 29]",
            "crop_size = [25, 29]",
            "vision.crop_size",
        ),
        ("downsample = 1", "downsample = 0", "vision.downsample"),
        (
            "blocks_per_stage = [1, 1, 1, 1]",
            "blocks_per_stage = [1, 0, 1, 1]",
            "vision.blocks_per_stage",
        ),
        (
            "attention_heads = 2",
            "attention_heads = 3",
            "tactile_encoder.attention_heads",
        ),
        (
            "latent_dim = 32",
            "latent_dim = 0",
            "tactile_array_vae.latent_dim",
        ),
        (
            "kl_weight = 1e-5",
            "kl_weight = nan",
            "tactile_array_vae.kl_weight",
        ),
        ("lr = 1e-3", "lr = -1e-3", "train.optimizer.lr"),
        ("beta1 = 0.95", "beta1 = 1.5", "train.optimizer.beta1"),
        ("eps = 1e-8", "eps = 0.0", "train.optimizer.eps"),
        (
            "max_value = 0.9999",
            "max_value = 2.0",
            "train.ema.max_value",
        ),
        ("batch_size = 32", "batch_size = 0", "train.batch_size"),
        ("n_obs_steps = 2", "n_obs_steps = 0", "horizon.n_obs_steps"),
        (
            "inference_steps = 8",
            "inference_steps = 101",
            "diffusion.inference_steps",
        ),
        ("val_ratio = 0.0", "val_ratio = 1.0", "train.val_ratio"),
        ("n_groups = 8", "n_grups = 8", "n_grups"),
    ]
    .into_iter()
    .enumerate()
    {
        let sub = dir.join(format!("p{i}"));
        std::fs::create_dir_all(&sub).expect("dir");
        let profile = tiny_profile(&sub, |t| {
            assert!(t.contains(from), "the tiny profile has no {from:?}");
            t.replacen(from, to, 1)
        });
        let out = sub.join("run");
        rows.push(row(
            &[
                "train",
                "--method",
                "cgp",
                "--data",
                arg(data),
                "--out",
                arg(&out),
                "--profile",
                arg(&profile),
                "--quiet",
            ],
            &[field, arg(&profile)],
        ));
        outs.push(out);
    }
    check(&rows);
    for out in &outs {
        assert!(
            !out.join("config.json").exists(),
            "{} left a run",
            out.display()
        );
    }
    // a run that fails after writing its files (a NaN loss at step 1, before any
    // checkpoint) leaves no run behind: the same command runs once the profile is fixed
    let profile = |lr: &str| {
        tiny_profile(&dir, |t| {
            t.replace("lr = 1e-3", lr)
                .replace("warmup_steps = 10", "warmup_steps = 0")
                .replace("diffusion_steps = 400", "diffusion_steps = 2")
        })
    };
    let out = dir.join("nan-run");
    let train = |p: &Path| {
        common::cgp(&[
            "train",
            "--method",
            "dp-vm",
            "--data",
            arg(data),
            "--out",
            arg(&out),
            "--profile",
            arg(p),
            "--quiet",
        ])
    };
    let (ok, text) = train(&profile("lr = 1e35"));
    assert!(!ok && text.contains("not finite"), "{text}");
    assert!(!out.join("config.json").exists(), "{text}");
    assert!(
        out.join("loss_diffusion.jsonl").exists(),
        "the loss log stays, to show where it failed"
    );
    let (ok, text) = train(&profile("lr = 1e-3"));
    assert!(
        ok,
        "the fixed profile runs in the same folder without --resume: {text}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
