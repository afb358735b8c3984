//! End-to-end tests of `cgp train` on a tiny real dataset (two scripted box-flip demos,
//! 24 × 32 cameras): every method learns on it (each stage's training loss falls at least
//! 10×), the trained policies load and plan, `--resume` continues bit-exactly, a NaN loss
//! stops with the step and keeps the last good checkpoint, and bad input is refused by
//! name.
//!
//! The overfit runs warm the rate up over 200 steps and then hold it (the diffusion loss
//! of this U-Net sits near 1.0 for its first 200–300 steps, in the PyTorch original too;
//! see the README, "What to expect from the loss"), and give CGP's VAE 8 latents instead
//! of 32: the U-Net learns the 59-wide Y = [x, h] of M = 32 far more slowly than either
//! half alone (measured with the PyTorch copy on these demos: 2.5× in 800 steps and 3.9×
//! in 2,200, against 22× in 800 for the 27 state dims alone), and the test is of the
//! pipeline, not of the paper's sizes. The three methods are three tests, so they train
//! side by side.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use cgp_data::{ArrayData, Dataset};
use cgp_env::observation::{CameraConfig, Observation, ObservationHistory, Tactile};
use cgp_policy::methods::Method;
use cgp_policy::policy::Policy;
use cgp_policy::train::log;
use cgp_policy::trained::TrainedPolicy;

mod common;

use common::cgp;

fn scratch(name: &str) -> PathBuf {
    common::scratch("train", name)
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// Two box-flip demos with 24 × 32 cameras, collected once per test binary.
fn dataset() -> &'static Path {
    static DATA: OnceLock<PathBuf> = OnceLock::new();
    DATA.get_or_init(|| {
        let dir = scratch("data").join("box-flip");
        let (ok, text) = cgp(&[
            "collect",
            "--task",
            "box-flip",
            "--episodes",
            "2",
            "--out",
            s(&dir),
            "--seed",
            "0",
            "--workers",
            "2",
            "--camera-height",
            "24",
            "--camera-width",
            "32",
            "--quiet",
        ]);
        assert!(ok, "{text}");
        dir
    })
}

fn tiny_profile(dir: &Path, edit: impl Fn(String) -> String) -> PathBuf {
    common::tiny_profile(dir, edit)
}

fn train(method: &str, out: &Path, profile: &Path, extra: &[&str]) -> (bool, String) {
    let mut args = vec![
        "train",
        "--method",
        method,
        "--data",
        s(dataset()),
        "--out",
        s(out),
        "--profile",
        s(profile),
        "--quiet",
    ];
    args.extend_from_slice(extra);
    cgp(&args)
}

/// Mean loss of the first and last `k` steps of a stage's log.
fn drop_ratio(run: &Path, stage: &str, k: usize) -> f64 {
    let records = log::read(run.join(format!("loss_{stage}.jsonl"))).expect("loss log");
    assert!(records.len() >= 2 * k, "{stage}: {} steps", records.len());
    let mean = |r: &[log::LossRecord]| r.iter().map(|x| x.loss).sum::<f64>() / r.len() as f64;
    let (first, last) = (mean(&records[..k]), mean(&records[records.len() - k..]));
    eprintln!(
        "{}: {stage} loss {first:.5} -> {last:.5} ({:.1}x)",
        run.display(),
        first / last
    );
    first / last
}

/// The first two frames of episode 0 as an observation history.
fn history() -> ObservationHistory {
    let data = Dataset::open(dataset()).expect("opens");
    let row = |key: &str, r: usize| -> ArrayData { data.read_rows(key, r..r + 1).expect("row") };
    let mut h = ObservationHistory::new(2);
    for r in 0..2 {
        let mut images = Vec::new();
        for cam in ["agentview_image", "wristview_image"] {
            images.extend_from_slice(row(cam, r).as_u8().expect("u8"));
        }
        let state = row("state", r);
        let state: Vec<f64> = match state.as_f32() {
            Some(v) => v.iter().map(|&x| f64::from(x)).collect(),
            None => state.as_f64().expect("f64").to_vec(),
        };
        h.push(Observation {
            time_secs: r as f64 * 0.2,
            images,
            camera: CameraConfig {
                height: 24,
                width: 32,
            },
            tactile: Tactile::Array(row("tactile", r).as_f32().expect("f32").to_vec()),
            state,
        });
    }
    h
}

/// The least fall of every stage's training loss (mean of its first 20 steps over the
/// mean of its last 20, 10 for the frame-wise stages): the 10×.
const LEAST_DROP: f64 = 10.0;

/// Diffusion steps of the overfit run: CGP's Y is twice as wide as an action window and
/// takes longer.
fn overfit_steps(method: &str) -> usize {
    match method {
        "cgp" => 1200,
        _ => 800,
    }
}

#[test]
fn cgp_learns_on_a_tiny_real_dataset_and_its_policy_plans() {
    learns_and_plans("cgp");
}

#[test]
fn dp_vt_learns_on_a_tiny_real_dataset_and_its_policy_plans() {
    learns_and_plans("dp-vt");
}

#[test]
fn dp_vm_learns_on_a_tiny_real_dataset_and_its_policy_plans() {
    learns_and_plans("dp-vm");
}

/// Overfits `method` on the two demos (U-Net 128/256, lr 1e-3 held after 200 warm-up
/// steps, M = 8), checks every stage's loss fell at least 10×, then loads and plans.
fn learns_and_plans(method: &str) {
    let dir = scratch(&format!("overfit-{method}"));
    let steps = format!("diffusion_steps = {}", overfit_steps(method));
    // a wider U-Net leaves the initial plateau sooner (PyTorch's too), a longer warm-up
    // shortens the plateau, and a constant rate keeps falling where the cosine one stalls
    let profile = tiny_profile(&dir, |t| {
        t.replace("down_dims = [32, 64]", "down_dims = [128, 256]")
            .replace("diffusion_steps = 400", &steps)
            .replace("lr_schedule = \"cosine\"", "lr_schedule = \"constant\"")
            .replace("warmup_steps = 10", "warmup_steps = 200")
            .replace("vae_steps = 150", "vae_steps = 300")
            .replace("mapping_steps = 150", "mapping_steps = 1000")
            .replace("latent_dim = 32", "latent_dim = 8")
    });
    let text = std::fs::read_to_string(&profile).expect("profile");
    for edit in [
        steps.as_str(),
        "\"constant\"",
        "warmup_steps = 200",
        "latent_dim = 8",
    ] {
        assert!(text.contains(edit), "the overfit profile lacks {edit:?}");
    }
    let device = cgp_policy::backend::default_device();
    let run = dir.join(method);
    let (ok, text) = train(method, &run, &profile, &[]);
    assert!(ok, "{method}: {text}");
    assert!(text.contains("checkpoint:"), "{text}");
    let ratio = drop_ratio(&run, "diffusion", 20);
    assert!(
        ratio >= LEAST_DROP,
        "{method}: diffusion loss fell only {ratio:.2}x, expected {LEAST_DROP}x"
    );
    if method == "cgp" {
        for stage in ["vae", "mapping"] {
            let r = drop_ratio(&run, stage, 10);
            assert!(
                r >= LEAST_DROP,
                "cgp {stage} loss fell only {r:.1}x, expected {LEAST_DROP}x"
            );
        }
    }
    let m = Method::from_name(method).expect("method");
    let mut policy = TrainedPolicy::load(&run, Some((m, "tiny")), &device).expect("loads");
    let plan = policy.act(&history()).expect("plans");
    assert_eq!(plan.targets.len(), 8, "T_a targets");
    assert!(
        plan.targets
            .iter()
            .all(|a| a.len() == 29 && a.iter().all(|v| v.is_finite()))
    );
    assert!(plan.timing.total_secs > 0.0);
    if method == "cgp" {
        assert_eq!(plan.predicted_states.len(), 16);
        assert_eq!(plan.predicted_latents[0].len(), 8);
        assert_eq!(plan.predicted_tactile[0].len(), 748 * 3);
    } else {
        assert!(plan.predicted_states.is_empty());
    }
    // loaded again from disk and reset: the same plan, bit for bit
    let mut again = TrainedPolicy::load(&run, None, &device).expect("loads");
    assert_eq!(again.act(&history()).expect("plans").targets, plan.targets);
    policy.reset();
    assert_eq!(policy.act(&history()).expect("plans").targets, plan.targets);
    let err = TrainedPolicy::load(&run, Some((Method::DpVm, "tiny")), &device)
        .err()
        .filter(|_| method != "dp-vm")
        .map(|e| e.to_string());
    if let Some(err) = err {
        assert!(err.contains("meta.json") && err.contains("dp-vm"), "{err}");
    }
    let err = TrainedPolicy::load(&run, Some((m, "paper")), &device)
        .err()
        .expect("other profile")
        .to_string();
    assert!(
        err.contains("meta.json") && err.contains("profile"),
        "{err}"
    );
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("dir");
    for entry in std::fs::read_dir(from).expect("dir") {
        let path = entry.expect("entry").path();
        let dst = to.join(path.file_name().expect("name"));
        if path.is_dir() {
            copy_dir(&path, &dst);
        } else {
            std::fs::copy(&path, &dst).expect("copies");
        }
    }
}

#[test]
fn resume_continues_bit_exactly_in_every_stage() {
    let dir = scratch("resume");
    let profile = tiny_profile(&dir, |t| {
        t.replace("vae_steps = 150", "vae_steps = 30")
            .replace("mapping_steps = 150", "mapping_steps = 30")
            .replace("diffusion_steps = 400", "diffusion_steps = 30")
            .replace("checkpoint_every = 100", "checkpoint_every = 20")
            .replace("checkpoint_keep = 3", "checkpoint_keep = 10")
    });
    let straight = dir.join("straight");
    let (ok, text) = train("cgp", &straight, &profile, &[]);
    assert!(ok, "{text}");
    // Interrupted after step 20 (VAE), 40 (mapping) and 80 (diffusion): drop what came
    // after, resume, and the logs and final weights must match the straight run.
    for cut in [20u64, 40, 80] {
        let resumed = dir.join(format!("cut{cut}"));
        copy_dir(&straight, &resumed);
        let ckpts = resumed.join("checkpoints");
        for entry in std::fs::read_dir(&ckpts).expect("dir") {
            let path = entry.expect("entry").path();
            let step: u64 = path
                .file_name()
                .and_then(|n| n.to_str())
                .and_then(|n| n.strip_prefix("step_"))
                .and_then(|n| n.parse().ok())
                .expect("step dir");
            if step > cut {
                std::fs::remove_dir_all(&path).expect("removed");
            }
        }
        let (ok, text) = train("cgp", &resumed, &profile, &["--resume"]);
        assert!(ok, "{text}");
        for stage in ["vae", "mapping", "diffusion"] {
            let a = log::read(straight.join(format!("loss_{stage}.jsonl"))).expect("log");
            let b = log::read(resumed.join(format!("loss_{stage}.jsonl"))).expect("log");
            let la: Vec<(u64, u64)> = a.iter().map(|r| (r.step, r.loss.to_bits())).collect();
            let lb: Vec<(u64, u64)> = b.iter().map(|r| (r.step, r.loss.to_bits())).collect();
            assert_eq!(la, lb, "cut at {cut}: {stage} losses differ");
        }
        let device = cgp_policy::backend::default_device();
        let p1 = TrainedPolicy::load(&straight, None, &device)
            .expect("loads")
            .act(&history())
            .expect("plans");
        let p2 = TrainedPolicy::load(&resumed, None, &device)
            .expect("loads")
            .act(&history())
            .expect("plans");
        assert_eq!(p1.targets, p2.targets, "cut at {cut}");
        assert_eq!(p1.predicted_latents, p2.predicted_latents, "cut at {cut}");
    }
    // resuming as another method is refused by name
    let (ok, text) = train("dp-vt", &straight, &profile, &["--resume"]);
    assert!(
        !ok && text.contains("meta.json") && text.contains("method"),
        "{text}"
    );
}

#[test]
fn a_nan_loss_stops_with_the_step_and_keeps_the_last_good_checkpoint() {
    let dir = scratch("nan");
    let profile = tiny_profile(&dir, |t| {
        t.replace("lr = 1e-3", "lr = 1e35")
            .replace("warmup_steps = 10", "warmup_steps = 0")
            .replace("checkpoint_every = 100", "checkpoint_every = 1")
    });
    let run = dir.join("run");
    let (ok, text) = train("dp-vm", &run, &profile, &[]);
    assert!(!ok, "{text}");
    assert!(
        text.contains("not finite") && text.contains("at step"),
        "{text}"
    );
    let last = run.join("checkpoints");
    let names: Vec<String> = std::fs::read_dir(&last)
        .expect("checkpoints")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    assert!(!names.is_empty(), "a good checkpoint was kept");
    let newest = names.iter().max().expect("one");
    assert!(
        text.contains(newest.as_str()),
        "the error names {newest}: {text}"
    );
    let ckpt = cgp_policy::train::Checkpoint::open_unchecked(last.join(newest))
        .expect("the kept checkpoint is intact");
    assert!(ckpt.state().step >= 1);
}

#[test]
fn bad_input_is_refused_by_name() {
    let dir = scratch("bad");
    let profile = tiny_profile(&dir, |t| t);
    let (ok, text) = train("dp-xx", &dir.join("r1"), &profile, &[]);
    assert!(
        !ok && text.contains("dp-xx") && text.contains("cgp, dp-vt, dp-vm"),
        "{text}"
    );
    let (ok, text) = cgp(&[
        "train",
        "--method",
        "cgp",
        "--data",
        s(dataset()),
        "--out",
        s(&dir.join("r2")),
        "--profile",
        "gpu",
    ]);
    assert!(!ok && text.contains("gpu"), "{text}");
    let (ok, text) = train("dp-vm", &dir.join("r3"), &profile, &["--device", "tpu"]);
    assert!(
        !ok && text.contains("tpu") && text.contains("flex"),
        "{text}"
    );
    // a dataset without tactile: fine for dp-vm's keys check, named for cgp
    let no_tactile = dir.join("no-tactile");
    copy_dir(dataset(), &no_tactile);
    std::fs::remove_dir_all(no_tactile.join("data").join("tactile")).expect("removed");
    let (ok, text) = cgp(&[
        "train",
        "--method",
        "cgp",
        "--data",
        s(&no_tactile),
        "--out",
        s(&dir.join("r4")),
        "--profile",
        s(&profile),
        "--quiet",
    ]);
    assert!(!ok && text.contains("tactile"), "{text}");
    // an existing run is not overwritten without --resume
    let run = dir.join("r5");
    let short = tiny_profile(&dir, |t| {
        t.replace("diffusion_steps = 400", "diffusion_steps = 2")
    });
    let (ok, text) = train("dp-vm", &run, &short, &[]);
    assert!(ok, "{text}");
    let (ok, text) = train("dp-vm", &run, &short, &[]);
    assert!(
        !ok && text.contains("already holds a training run"),
        "{text}"
    );
}
