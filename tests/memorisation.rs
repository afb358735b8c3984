//! The memorisation rung: each method, trained on one demo, rolls out from that demo's
//! seed with [`DRAWS`] noise seeds (`cgp eval --from-demos 1 --noise-draws 10`) and
//! succeeds at least [`REQUIRED`] times, on box-flip, egg and box-flip-allegro.
//!
//! A method that cannot replay one demo it was trained on cannot be judged on held-out
//! starts: the rung tells a fitting failure (or a broken loop) from a generalisation one.
//! The network is the object-state track's (`cpu-state`: no camera, the task's object
//! features, x0 prediction), reduced so that each method trains in a minute or two on one
//! core: U-Net 32/64/128, batch 16, 1,000 diffusion steps at a constant lr 1e-3, the
//! tactile encoders 8/16/32, CGP's mapping 800 steps. The environment, the loop and the
//! checkpoints are the real ones: `cgp collect`, `cgp train`, `cgp eval`.
//!
//! What the rung found, measured on these demos (10 draws each):
//! - DP-S, box-flip: 10/10 with U-Net 32/64/128 and 1,000 steps at lr 1e-3; 0/10 with
//!   16/32/64; none of 4 checkpoints with cpu-state's own 3e-4 cosine after 800 steps.
//! - CGP-S, box-flip: 0/10 with a 200-step mapping (the hand lands on the box but does
//!   not push it over), 10/10 with 800: its mapping, not its diffusion, was short.
//! - DP-S, box-flip-allegro: 0/10 from a demo that stops at its success step (the policy
//!   stands the box up a step or two later than the demo, then, with no demo rows after
//!   success to imitate, comes back and knocks it), 10/10 from the same demo recorded
//!   with a 2 s tail (`cgp collect --tail-secs 2`). The rung's demos carry that tail.
//! - CGP-S, box-flip, once the fingertip skin reached the pole: 2 / 10 after 1,000
//!   diffusion steps and 5 / 10 after 2,000 (timeouts) with the plain MSE over its
//!   Y = [x, h]; 10 / 10 after 2,000 once the latents weigh 0.1 in that loss
//!   (`diffusion.latent_loss_weight`, now `cpu-state`'s).
//!
//! - Box-flip-allegro: DP-ST 0 / 10 after 1,000 diffusion steps, 8 / 10 after 2,000,
//!   10 / 10 after 3,000; CGP-S, once its Digit360 VAE pooled the images 4×
//!   (`digit_vae.downsample`: before, its VAE and mapping alone took 26 min beside other
//!   jobs; now 90 s), 8 / 10 after 2,000, and after 3,000 10 / 10 in a run resumed from
//!   2,000 but 8 / 10 (timeouts) trained straight through with the sensor CNN's
//!   channels-last arithmetic: at the edge; 10 / 10 after 4,000 (one run, 9.5 min beside
//!   another job). Since the sensor CNN sees the Digit360 images pooled 4×
//!   (`tactile_encoder.downsample`, cpu-state's): DP-ST 10 / 10 after 3,000 (209 s) and
//!   CGP-S 10 / 10 after 4,000 (297 s), beside another job.
//!
//! All three tasks pass for all three methods and run in the suite, each method with the
//! diffusion steps of [`diffusion_steps`].

use std::path::{Path, PathBuf};

mod common;

use common::{arg, cgp};

/// Rollouts from the demo's seed, each with its own noise seed.
const DRAWS: &str = "10";
/// Successes the rung needs of them.
const REQUIRED: u64 = 9;
/// The demo's tail after its success, s.
const TAIL_SECS: &str = "2";

/// `cpu-state`, reduced to train in about a minute per method.
fn rung_profile(dir: &Path) -> PathBuf {
    let mut t =
        cgp_policy::profile::CPU_STATE_TOML.replace("name = \"cpu-state\"", "name = \"rung\"");
    for (from, to) in [
        ("down_dims = [64, 128, 256]", "down_dims = [32, 64, 128]"),
        ("batch_size = 64", "batch_size = 16"),
        ("lr_schedule = \"cosine\"", "lr_schedule = \"constant\""),
        ("lr = 3e-4", "lr = 1e-3"),
        ("vae_steps = 600", "vae_steps = 200"),
        ("mapping_steps = 600", "mapping_steps = 800"),
        ("diffusion_steps = 3000", "diffusion_steps = 1000"),
        (
            "widths = [16, 32, 64]\nlatent_dim",
            "widths = [8, 16, 32]\nlatent_dim",
        ),
        // the tactile encoder's, and the mapping's (`encoder_widths = …`)
        (
            "widths = [16, 32, 64]\nfeature_dim",
            "widths = [8, 16, 32]\nfeature_dim",
        ),
        ("checkpoint_every = 300", "checkpoint_every = 1000"),
        ("checkpoint_keep = 5", "checkpoint_keep = 1"),
    ] {
        assert!(
            t.contains(from),
            "the cpu-state profile no longer has {from:?}"
        );
        t = t.replace(from, to);
    }
    let path = dir.join("rung.toml");
    std::fs::write(&path, t).expect("profile written");
    path
}

/// The diffusion steps of `method` on `task` where the rung profile's 1,000 fall short.
/// CGP-S's joint trajectory (state and tactile latents) fits more slowly than an action
/// window. Measured on egg: 8 / 10 after 1,000 steps (sample error 0.064), 10 / 10 after
/// 2,000 (0.047); box-flip: 10 / 10 after 1,000 with the fingertip skin that stopped
/// short of the pole, 2 / 10 after 1,000 and 5 / 10 after 2,000 once the skin reached it
/// (the taxels then feel the pivot's presses), and 10 / 10 after 2,000 with `cpu-state`'s
/// latent loss weight of 0.1 (egg 10 / 10 with it too). On box-flip-allegro DP-ST needs
/// 3,000 and CGP-S 4,000 (above).
fn diffusion_steps(task: &str, method: &str) -> Option<&'static str> {
    match (task, method) {
        ("box-flip-allegro", "dp-vt") => Some("3000"),
        ("box-flip-allegro", "cgp") => Some("4000"),
        (_, "cgp") => Some("2000"),
        _ => None,
    }
}

/// Collects one demo of `task`, trains each of `methods` on it and rolls each out from the
/// demo's seed; panics naming every method below [`REQUIRED`].
fn rung(task: &str, methods: &[&str]) {
    let dir = common::scratch("memorisation", &format!("{task}-{}", methods.join("-")));
    let data = dir.join("data");
    let (ok, text) = cgp(&[
        "collect",
        "--task",
        task,
        "--episodes",
        "1",
        "--seed",
        "0",
        "--tail-secs",
        TAIL_SECS,
        "--out",
        arg(&data),
        "--workers",
        "1",
        "--camera-height",
        "24",
        "--camera-width",
        "32",
        "--quiet",
    ]);
    assert!(ok, "{task}: {text}");
    let profile = rung_profile(&dir);
    let mut short = Vec::new();
    for &method in methods {
        let run = dir.join(method);
        let mut args = vec![
            "train",
            "--method",
            method,
            "--data",
            arg(&data),
            "--out",
            arg(&run),
            "--profile",
            arg(&profile),
            "--threads",
            "1",
            "--quiet",
        ];
        if let Some(steps) = diffusion_steps(task, method) {
            args.extend(["--steps", steps]);
        }
        let (ok, text) = cgp(&args);
        assert!(ok, "{task} {method}: {text}");
        let eval = run.join("rung");
        let (ok, text) = cgp(&[
            "eval",
            "--run",
            arg(&run),
            "--task",
            task,
            "--from-demos",
            "1",
            "--noise-draws",
            DRAWS,
            "--workers",
            "1",
            "--threads",
            "1",
            "--out",
            arg(&eval),
            "--quiet",
        ]);
        assert!(ok, "{task} {method}: {text}");
        let summary: serde_json::Value = serde_json::from_slice(
            &std::fs::read(eval.join("summary.json")).expect("summary written"),
        )
        .expect("json");
        let successes = summary["success"]["successes"].as_u64().expect("count");
        eprintln!("memorisation rung: {task} {method}: {successes} / {DRAWS}");
        if successes < REQUIRED {
            short.push(format!(
                "{method}: {successes} / {DRAWS} (failures {})",
                summary["failures"]
            ));
        }
    }
    assert!(
        short.is_empty(),
        "{task}: below {REQUIRED} / {DRAWS} from the demo's own seed: {}",
        short.join("; ")
    );
}

#[test]
fn every_method_replays_its_one_box_flip_demo() {
    rung("box-flip", &["dp-vm", "dp-vt", "cgp"]);
}

#[test]
fn every_method_replays_its_one_egg_demo() {
    rung("egg", &["dp-vm", "dp-vt", "cgp"]);
}

#[test]
fn every_method_replays_its_one_box_flip_allegro_demo() {
    rung("box-flip-allegro", &["dp-vm", "dp-vt", "cgp"]);
}
