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

use common::{cgp, copy_dir};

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
        common::collect_tiny("box-flip", 2, &dir);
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
            object_state: Vec::new(),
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
    reproduces_its_demos(&mut policy, method);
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

/// Frame `r` of the dataset as a live observation.
fn observation(data: &Dataset, r: usize) -> Observation {
    let row = |key: &str| -> ArrayData { data.read_rows(key, r..r + 1).expect("row") };
    let mut images = Vec::new();
    for cam in [cgp_data::AGENTVIEW_IMAGE, cgp_data::WRISTVIEW_IMAGE] {
        images.extend_from_slice(row(cam).as_u8().expect("u8"));
    }
    Observation {
        time_secs: 0.0,
        images,
        camera: CameraConfig {
            height: 24,
            width: 32,
        },
        tactile: Tactile::Array(row(cgp_data::TACTILE).as_f32().expect("f32").to_vec()),
        object_state: Vec::new(),
        state: row(cgp_data::STATE)
            .as_f32()
            .expect("f32")
            .iter()
            .map(|&x| f64::from(x))
            .collect(),
    }
}

/// Mean absolute difference between a plan row and a stored f32 row.
fn mean_abs_diff(a: &[f64], b: &[f32]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - f64::from(*y)).abs())
        .sum::<f64>()
        / b.len() as f64
}

/// The inference-correctness test, on each demo window (every third):
///
/// 1. **input**: `raw_obs` of the live `ObservationHistory` built from the window's frames
///    equals, value for value, the window training builds from them; its conditioning
///    (the encoders' output) alone equals row 0 of a training batch of 8 windows within
///    [`COND_TOLERANCE`]; and the plan of the training window (`plan_raw`) is the live
///    window's (`act_batch`), target for target;
/// 2. **output**: the post-sampling path fed the window's own training trajectory
///    (`plan_from_trajectory`: what a perfect denoiser returns) gives back the demo's
///    targets a_t.. (baselines, to f32 rounding) and the demo's states x_{t+k} (CGP, to
///    f32 rounding), and CGP's mapped targets are within [`MAPPING_TOLERANCE`] of the
///    demo's and nearer to them than to the targets one step later: an alignment,
///    normaliser or residual-sign bug fails here;
/// 3. **end to end**: the live `act_batch` plans land within the demos' spread: their
///    error is below [`LIVE_BOUND`] × that of predicting the dataset's mean target (a
///    missing or wrong unnormalisation lands far outside). A policy trained for seconds
///    does not memorise its demos, so this is only a bound against gross errors.
///    Measured on these demos: after the 800 steps here DP-VM's DDIM samples are 0.164
///    from the demo targets (mean absolute entry) and CGP's 0.143, against 0.105 for the
///    mean predictor; a sample of the unconditioned demo distribution would be about
///    √2 × 0.105 = 0.148. Trained on for 4,000 steps DP-VM reaches 0.038 (0.034 between
///    two noise seeds): a tight end-to-end tolerance needs a run far longer than a test.
///    Measured for parts 1–2: the perfect trajectory comes back to 2e-8 (DP-VM targets)
///    and 3e-8 (CGP states), and CGP's mapped targets are 0.0029 off the demo's against
///    0.0215 off the targets one step later.
fn reproduces_its_demos(policy: &mut TrainedPolicy, method: &str) {
    use cgp_policy::policy::{Decode, PlanOptions, PlanSeed};
    use cgp_policy::preprocess::RawTactile;
    use cgp_policy::train::{Column, SequenceSampler, prepare, run};
    let data = Dataset::open(dataset()).expect("opens");
    let config = policy.config().clone();
    let spec = config.data.clone();
    let norms = policy.normalizers().clone();
    let replay = norms
        .normalized(prepare::load(&data, &spec).expect("loads"))
        .expect("normalised");
    let sampler = SequenceSampler::new(
        &replay,
        &run::obs_sampler(&config, &spec),
        &vec![true; replay.num_episodes()],
    );
    let f32s = |key: &str| -> Vec<f32> {
        data.read_rows(key, 0..data.num_steps())
            .expect("rows")
            .as_f32()
            .expect("f32")
            .to_vec()
    };
    let normalized = |key: &str| -> Vec<f32> {
        match &replay.array(key).expect("key").data {
            Column::F32(v) => v.clone(),
            Column::U8(_) => panic!("{key} is not float"),
        }
    };
    let (states, targets, taxels) = (
        f32s(cgp_data::STATE),
        f32s(cgp_data::TARGET),
        f32s(cgp_data::TACTILE),
    );
    let (states_n, targets_n) = (normalized(cgp_data::STATE), normalized(cgp_data::TARGET));
    let ends: Vec<usize> = data.episode_ends().iter().map(|&e| e as usize).collect();
    let next = |r: usize| if ends.contains(&(r + 1)) { r } else { r + 1 };
    let (sd, ad, tw) = (spec.state_dim, spec.action_dim, 748 * 3);
    let n_rows = data.num_steps();
    let mean_target: Vec<f64> = (0..ad)
        .map(|i| {
            (0..n_rows)
                .map(|r| f64::from(targets[r * ad + i]))
                .sum::<f64>()
                / n_rows as f64
        })
        .collect();
    let h = &config.profile.horizon;
    let (t_o, horizon) = (h.n_obs_steps, h.horizon);
    let options = PlanOptions {
        decode: Decode::Horizon,
    };
    let (mut exact, mut mapped, mut mapped_late, mut live, mut mean_pred, mut n) =
        (0.0f64, 0.0, 0.0, 0.0, 0.0, 0usize);
    let mut cond_gap = 0.0f32;
    for (w, ix) in sampler.indices().iter().enumerate().step_by(3) {
        let mut history = ObservationHistory::new(t_o);
        for j in 0..t_o {
            history.push(observation(&data, ix.row(j)));
        }
        // 1. the live window is the training window, value for value
        let live_raw = policy.raw_obs(&history).expect("fits");
        let batch = sampler.batch(&replay, &[w]).expect("window");
        let train_raw = run::raw_obs(&batch, &spec).expect("window");
        assert_eq!(live_raw.state, train_raw.state, "window {w}: state");
        assert_eq!(live_raw.images, train_raw.images, "window {w}: images");
        match (&live_raw.tactile, &train_raw.tactile) {
            (Some(RawTactile::Array(a)), Some(RawTactile::Array(b))) => assert_eq!(a, b),
            (None, None) => {}
            other => panic!("window {w}: tactile differs: {other:?}"),
        }
        // ... and so is its conditioning, the window alone or row 0 of a training batch
        let many: Vec<usize> = (w..(w + 8).min(sampler.indices().len())).collect();
        let batch_of_many = sampler.batch(&replay, &many).expect("windows");
        let in_batch = policy
            .conditioning(&run::raw_obs(&batch_of_many, &spec).expect("windows"))
            .expect("conditions");
        let alone = policy.conditioning(&live_raw).expect("conditions");
        assert_eq!(in_batch[0].len(), alone[0].len(), "window {w}: widths");
        for (a, b) in in_batch[0].iter().zip(&alone[0]) {
            cond_gap = cond_gap.max((a - b).abs());
        }
        // 2. the training trajectory of the window through the post-sampling path
        let mut y = Vec::new();
        for r in 0..horizon {
            let row = ix.row(r);
            if method == "cgp" {
                let nr = next(row);
                y.extend_from_slice(&states_n[nr * sd..(nr + 1) * sd]);
                let u = Tactile::Array(taxels[nr * tw..(nr + 1) * tw].to_vec());
                let mut latent = policy.encode_tactile(&u).expect("encodes").expect("a VAE");
                prepare::apply(
                    norms.latent.as_ref().expect("latent normaliser"),
                    &mut latent,
                )
                .expect("fits");
                y.extend(latent);
            } else {
                y.extend_from_slice(&targets_n[row * ad..(row + 1) * ad]);
            }
        }
        let ideal = policy.plan_from_trajectory(&y, options).expect("plans");
        let live_plan = policy
            .act_batch(
                &[&history],
                &[PlanSeed {
                    episode_seed: 11,
                    replan: w as u64,
                }],
                options,
            )
            .pop()
            .expect("row")
            .expect("plans");
        // the training window's plan is the live window's, through either path
        let trained_plan = policy
            .plan_raw(
                &train_raw,
                &[PlanSeed {
                    episode_seed: 11,
                    replan: w as u64,
                }],
                options,
            )
            .expect("plans")
            .pop()
            .expect("row");
        assert_eq!(trained_plan.targets, live_plan.targets, "window {w}: plans");
        for (j, (a, l)) in ideal.targets.iter().zip(&live_plan.targets).enumerate() {
            let r = ix.row(t_o - 1 + j);
            let demo = &targets[r * ad..(r + 1) * ad];
            let late = &targets[next(r) * ad..(next(r) + 1) * ad];
            if method == "cgp" {
                mapped += mean_abs_diff(a, demo);
                mapped_late += mean_abs_diff(a, late);
            } else {
                let worst = a
                    .iter()
                    .zip(demo)
                    .map(|(x, y)| (x - f64::from(*y)).abs())
                    .fold(0.0, f64::max);
                exact = exact.max(worst);
            }
            live += mean_abs_diff(l, demo);
            mean_pred += mean_abs_diff(&mean_target, demo);
            n += 1;
        }
        if method == "cgp" {
            assert_eq!(ideal.predicted_states.len(), horizon - t_o + 2);
            for (k, x) in ideal.predicted_states.iter().enumerate() {
                // plan row k is window row T_o − 2 + k of Y, which holds x at next(row)
                let r = next(ix.row(t_o - 2 + k));
                let worst = x
                    .iter()
                    .zip(&states[r * sd..(r + 1) * sd])
                    .map(|(a, b)| f64::from((a - b).abs()))
                    .fold(0.0, f64::max);
                exact = exact.max(worst);
            }
        }
    }
    let nf = n as f64;
    let (mapped, mapped_late, live, mean_pred) =
        (mapped / nf, mapped_late / nf, live / nf, mean_pred / nf);
    eprintln!(
        "{method}: conditioning in a batch vs alone {cond_gap:.2e}; over {n} targets: \
         perfect-trajectory path worst error {exact:.2e}; CGP \
         mapping {mapped:.5} (one step late {mapped_late:.5}); live plans {live:.5} \
         (mean predictor {mean_pred:.5})"
    );
    assert!(exact < EXACT_TOLERANCE, "{method}: {exact} off the demo");
    assert!(
        cond_gap <= COND_TOLERANCE,
        "{method}: a window's conditioning in a training batch is {cond_gap} off its own"
    );
    if method == "cgp" {
        assert!(
            mapped < MAPPING_TOLERANCE,
            "cgp: mapped targets {mapped} off the demo"
        );
        assert!(
            mapped < 0.5 * mapped_late,
            "cgp: {mapped} vs one step late {mapped_late}"
        );
    }
    assert!(
        live < LIVE_BOUND * mean_pred,
        "{method}: live plans {live} vs {mean_pred}"
    );
}

/// f32 rounding through normalise / unnormalise (values are at most a few units).
const EXACT_TOLERANCE: f64 = 1e-5;
/// A window's conditioning in a batch of 8 against alone (rows of a batch are not bitwise
/// those alone: the batched convolutions sum in another order).
const COND_TOLERANCE: f32 = 1e-5;
/// CGP's mapping, overfit for 1,000 steps here: mean absolute target error (m, rot6D,
/// rad entries together).
const MAPPING_TOLERANCE: f64 = 0.01;
/// The live plans' error against the demo's, as a multiple of the mean predictor's.
const LIVE_BOUND: f64 = 2.0;

/// The straight run trains on 1 thread and every resumed one on 2 (the tiny profile keeps
/// the cpu profile's 2 shards), so this also holds the thread-count contract: the logs and
/// weights are bit-identical for any `--threads`.
#[test]
fn resume_continues_bit_exactly_in_every_stage_on_any_thread_count() {
    let dir = scratch("resume");
    let profile = tiny_profile(&dir, |t| {
        t.replace("vae_steps = 150", "vae_steps = 30")
            .replace("mapping_steps = 150", "mapping_steps = 30")
            .replace("diffusion_steps = 400", "diffusion_steps = 30")
            .replace("checkpoint_every = 100", "checkpoint_every = 20")
            .replace("checkpoint_keep = 5", "checkpoint_keep = 10")
            .replace("val_ratio = 0.0", "val_ratio = 0.5")
    });
    assert!(
        std::fs::read_to_string(&profile)
            .expect("profile")
            .contains("shards = 2"),
        "the tiny profile should train in 2 shards"
    );
    let straight = dir.join("straight");
    let (ok, text) = train("cgp", &straight, &profile, &["--threads", "1"]);
    assert!(ok, "{text}");
    // the validation loss (val_ratio 0.5: one held-out demo of two): every
    // checkpoint_every / 5 = 4 steps
    // and at the end of every stage, finite
    for stage in ["vae", "mapping", "diffusion"] {
        let records = log::read(straight.join(format!("loss_{stage}.jsonl"))).expect("log");
        let at: Vec<u64> = records
            .iter()
            .filter(|r| r.val_loss.is_some())
            .map(|r| r.step)
            .collect();
        let want: Vec<u64> = (1..=30).filter(|s| s % 4 == 0 || *s == 30).collect();
        assert_eq!(at, want, "{stage}: steps with a validation loss");
        assert!(
            records
                .iter()
                .filter_map(|r| r.val_loss)
                .all(|v| v.is_finite() && v > 0.0),
            "{stage}"
        );
    }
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
        let (ok, text) = train("cgp", &resumed, &profile, &["--resume", "--threads", "2"]);
        assert!(ok, "{text}");
        for stage in ["vae", "mapping", "diffusion"] {
            let a = log::read(straight.join(format!("loss_{stage}.jsonl"))).expect("log");
            let b = log::read(resumed.join(format!("loss_{stage}.jsonl"))).expect("log");
            let bits =
                |r: &log::LossRecord| (r.step, r.loss.to_bits(), r.val_loss.map(f64::to_bits));
            let la: Vec<_> = a.iter().map(bits).collect();
            let lb: Vec<_> = b.iter().map(bits).collect();
            assert_eq!(
                la, lb,
                "cut at {cut}: {stage} losses or validation losses differ"
            );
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

/// What two runs must share: every file but those that differ between any two processes
/// (a checkpoint's `state.json` holds its elapsed seconds and the process's parameter
/// ids, `optimizer.optim.bpk` is keyed by those ids, `manifest.json` hashes both; the
/// loss logs hold seconds per line), and the loss logs' steps and loss bits. So the
/// weights, the EMA, the normalisers and the configs, byte for byte.
fn run_content(run: &Path) -> std::collections::BTreeMap<PathBuf, Vec<u8>> {
    let mut out = common::files(run);
    out.retain(|path, _| {
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
        !(name == "state.json"
            || name == "manifest.json"
            || name.ends_with(".optim.bpk")
            || name.ends_with(".jsonl"))
    });
    for stage in ["vae", "mapping", "diffusion"] {
        let path = run.join(format!("loss_{stage}.jsonl"));
        let records = log::read(&path).unwrap_or_else(|e| panic!("{e}"));
        let bits: Vec<u8> = records
            .iter()
            .flat_map(|r| [r.step.to_le_bytes(), r.loss.to_bits().to_le_bytes()])
            .flatten()
            .collect();
        out.insert(PathBuf::from(format!("loss_{stage} (step, loss)")), bits);
    }
    out
}

/// `kill -9` of the real `cgp train` at seeded random instants (up to 3 per trial, each
/// followed by `--resume`, the first run of a trial passing `--resume` too, on a missing
/// folder, as a requeued job would), until at least 20 kills have landed: every finished
/// run equals the uninterrupted one ([`run_content`]: weights, EMA, normalisers and
/// configs byte for byte, the loss logs' steps and loss bits). Then two copies of the run
/// are damaged on purpose as a kill can leave them, the last log line cut in half and
/// the newest checkpoint torn: the torn line is dropped and the checkpoint before is
/// used, each with a warning, and the result is the same again.
#[test]
fn a_killed_training_resumes_to_the_uninterrupted_run() {
    let dir = scratch("kill");
    let profile = tiny_profile(&dir, |t| {
        t.replace("vae_steps = 150", "vae_steps = 20")
            .replace("mapping_steps = 150", "mapping_steps = 20")
            .replace("diffusion_steps = 400", "diffusion_steps = 30")
            .replace("checkpoint_every = 100", "checkpoint_every = 10")
    });
    let whole = dir.join("whole");
    let started = std::time::Instant::now();
    let (ok, text) = train("cgp", &whole, &profile, &[]);
    assert!(ok, "{text}");
    let whole_ms = started.elapsed().as_millis() as u64;
    let want = run_content(&whole);
    let mut state = 23u64;
    let (mut kills, mut trial) = (0, 0);
    while kills < 20 {
        let out = dir.join(format!("trial{trial}"));
        for _ in 0..3 {
            let mut command = std::process::Command::new(env!("CARGO_BIN_EXE_cgp"));
            command
                .args(["train", "--method", "cgp", "--data", s(dataset()), "--out"])
                .arg(&out)
                .args(["--profile", s(&profile), "--quiet", "--resume"]);
            let wait = common::lcg(&mut state) % whole_ms.max(1);
            if !common::killed_after(&mut command, std::time::Duration::from_millis(wait)) {
                break;
            }
            kills += 1;
        }
        let (ok, text) = train("cgp", &out, &profile, &["--resume"]);
        assert!(ok, "trial {trial} after {kills} kills: {text}");
        let got = run_content(&out);
        let differ = common::differing(&want, &got);
        assert!(
            differ.is_empty(),
            "trial {trial} after {kills} kills: {differ:?} differ\n{text}"
        );
        let _ = std::fs::remove_dir_all(&out);
        trial += 1;
    }
    // What a kill can leave, made on purpose: stopped after step 50 (inside the diffusion
    // stage) with its last log line cut in half; and the newest checkpoint's weights torn.
    let cases: [(&str, &dyn Fn(&Path)); 2] = [
        ("cut short", &|run: &Path| {
            for step in [60, 70] {
                let path = run.join(format!("checkpoints/step_{step:09}"));
                std::fs::remove_dir_all(path).expect("removed");
            }
            let log = run.join("loss_diffusion.jsonl");
            let mut file = std::fs::OpenOptions::new()
                .append(true)
                .open(log)
                .expect("log");
            std::io::Write::write_all(&mut file, b"{\"step\":11,\"lo").expect("torn");
        }),
        ("does not verify", &|run: &Path| {
            let weights = run.join("checkpoints/step_000000070/denoiser.safetensors");
            std::fs::write(weights, b"torn").expect("tears");
        }),
    ];
    for (warning, damage) in cases {
        let out = dir.join(warning.replace(' ', "-"));
        copy_dir(&whole, &out);
        damage(&out);
        let (ok, text) = train("cgp", &out, &profile, &["--resume"]);
        assert!(
            ok && text.contains("warning") && text.contains(warning),
            "{text}"
        );
        let got = run_content(&out);
        let differ = common::differing(&want, &got);
        assert!(differ.is_empty(), "{warning}: {differ:?} differ\n{text}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The run's checkpoint folder of `step`, if there is one.
fn checkpoint_at(run: &Path, step: u64) -> Option<PathBuf> {
    std::fs::read_dir(run.join("checkpoints"))
        .ok()?
        .map(|e| e.expect("entry").path())
        .find(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .and_then(|n| n.strip_prefix("step_"))
                .and_then(|n| n.parse::<u64>().ok())
                == Some(step)
        })
}

/// Steps in a run's diffusion loss log.
fn logged_steps(run: &Path, stage: &str) -> Vec<u64> {
    cgp_policy::train::log::read(run.join(format!("loss_{stage}.jsonl")))
        .expect("loss log")
        .iter()
        .map(|r| r.step)
        .collect()
}

/// A finished run is extended by `--resume` with a larger `--steps`; a length below what
/// was trained, or a change to a stage already passed, is refused by flag; `--checkpoint`
/// resumes from an older checkpoint and moves the newer ones aside, losing nothing.
#[test]
fn a_finished_run_extends_with_more_steps_and_resumes_from_a_chosen_checkpoint() {
    let dir = scratch("extend");
    let profile = tiny_profile(&dir, |t| {
        t.replace("diffusion_steps = 400", "diffusion_steps = 4")
            .replace("vae_steps = 150", "vae_steps = 2")
            .replace("mapping_steps = 150", "mapping_steps = 2")
            .replace("checkpoint_every = 100", "checkpoint_every = 2")
    });
    let run = dir.join("dp-vm");
    let (ok, text) = train("dp-vm", &run, &profile, &[]);
    assert!(ok, "{text}");
    let (ok, text) = train("dp-vm", &run, &profile, &["--resume", "--steps", "6"]);
    assert!(ok, "{text}");
    assert_eq!(logged_steps(&run, "diffusion"), (1..=6).collect::<Vec<_>>());
    assert!(checkpoint_at(&run, 6).is_some(), "{text}");
    let config = std::fs::read_to_string(run.join("config.json")).expect("config");
    assert!(
        config.contains("\"diffusion_steps\": 6"),
        "config.json has the new length"
    );
    let (ok, text) = train("dp-vm", &run, &profile, &["--resume", "--steps", "3"]);
    assert!(
        !ok && text.contains("--steps 3") && text.contains("trained 6 steps"),
        "{text}"
    );
    // from step 2: step_4 and step_6 and the logs go to superseded/step_6
    let chosen = checkpoint_at(&run, 2).expect("step 2 kept");
    let (ok, text) = train(
        "dp-vm",
        &run,
        &profile,
        &["--checkpoint", s(&chosen), "--steps", "6"],
    );
    assert!(ok && text.contains("superseded"), "{text}");
    let aside = std::fs::read_dir(run.join("superseded"))
        .expect("superseded")
        .map(|e| e.expect("entry").path())
        .next()
        .expect("one folder, named after the newest checkpoint");
    assert!(aside.ends_with("step_000000006"), "{}", aside.display());
    let kept: Vec<String> = std::fs::read_dir(&aside)
        .expect("superseded")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        kept.len(),
        3,
        "step 4, step 6 and the loss log kept aside: {kept:?}"
    );
    assert!(kept.iter().any(|k| k == "loss_diffusion.jsonl"), "{kept:?}");
    assert_eq!(logged_steps(&run, "diffusion"), (1..=6).collect::<Vec<_>>());
    assert!(checkpoint_at(&run, 6).is_some());
    // cgp: the vae stage is passed, so its length is fixed; the diffusion stage extends
    let run = dir.join("cgp");
    let (ok, text) = train("cgp", &run, &profile, &[]);
    assert!(ok, "{text}");
    let (ok, text) = train("cgp", &run, &profile, &["--resume", "--vae-steps", "3"]);
    assert!(
        !ok && text.contains("--vae-steps 3") && text.contains("past its vae stage"),
        "{text}"
    );
    let (ok, text) = train("cgp", &run, &profile, &["--resume", "--steps", "5"]);
    assert!(ok, "{text}");
    assert_eq!(logged_steps(&run, "diffusion"), (1..=5).collect::<Vec<_>>());
    // its loss curves: one panel a stage, in the order they ran
    let (ok, text) = cgp(&["plot", "--run", s(&run)]);
    assert!(
        ok && text.contains("vae (2 steps), mapping (2 steps), diffusion (5 steps)"),
        "{text}"
    );
    let png = std::fs::read(run.join("loss.png")).expect("loss.png");
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    // without held-out episodes (the tiny profile's val_ratio = 0) no validation loss
    let records = log::read(dir.join("dp-vm").join("loss_diffusion.jsonl")).expect("log");
    assert!(records.iter().all(|r| r.val_loss.is_none()), "{records:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
