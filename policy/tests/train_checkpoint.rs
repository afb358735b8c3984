//! Checkpoints end to end: save → load gives identical parameters, resume is bit-exact
//! (optimizer moments, ParamIds, loader-free per-step seeding), keep-last-K, corrupt or
//! truncated files and method/profile/config mismatches are named, and the safetensors
//! open with Python's `safetensors` package (scripts/check_checkpoint.py).

use std::path::{Path, PathBuf};

use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Distribution, Tensor};
use cgp_policy::normalizer::MinMaxNormalizer;
use cgp_policy::train::{
    Checkpoint, CheckpointManager, CheckpointMeta, CheckpointWriter, Ema, EmaConfig, LoaderState,
    OptimizerSettings, TrainState, derive_seed,
};
use cgp_policy::unet::{ConditionalUnet1d, ConditionalUnet1dConfig};

const SEED: u64 = 5;

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("cgp-ckpt-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn config() -> ConditionalUnet1dConfig {
    ConditionalUnet1dConfig::new(2, 4)
        .with_step_embed_dim(8)
        .with_down_dims(vec![16, 32])
}

fn meta(method: &str) -> CheckpointMeta {
    CheckpointMeta {
        method: method.into(),
        profile: "test".into(),
        config: serde_json::json!({"unet": {"down_dims": [16, 32]}, "horizon": 8}),
    }
}

fn state(step: u64) -> TrainState {
    TrainState {
        step,
        stage: "diffusion".into(),
        loader: LoaderState {
            epoch: 0,
            position: step as usize,
        },
        seed: SEED,
        ema_step: Some(step),
        elapsed_secs: 1.5,
        extra: serde_json::Value::Null,
    }
}

/// One ε-prediction step; the noise of step `s` comes from `device.seed(derive_seed(SEED, s))`.
fn train_step(
    net: ConditionalUnet1d,
    optim: &mut ModuleOptimizer,
    step: u64,
    device: &Device,
) -> ConditionalUnet1d {
    device.seed(derive_seed(SEED, step));
    let x = Tensor::<3>::random([8, 8, 2], Distribution::Normal(0.0, 1.0), device);
    let t = Tensor::<1>::from_floats([3.0, 50.0, 7.0, 99.0, 0.0, 20.0, 64.0, 11.0], device);
    let pred = net.forward(x.clone(), t, Tensor::<2>::zeros([8, 4], device));
    let loss = (pred - x).powf_scalar(2.0).mean();
    let grads = GradientsParams::from_grads(loss.backward(), &net);
    optim.step(1e-3, net, grads)
}

/// Every float parameter's bits, in visiting order (safetensors bytes are not canonical:
/// burn-store writes the header from a hash map).
#[derive(Default)]
struct Bits(Vec<Vec<u32>>);

impl ModuleVisitor for Bits {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let values = param.val().into_data().try_to_vec::<f32>().expect("f32");
        self.0.push(values.iter().map(|v| v.to_bits()).collect());
    }
}

fn weights(net: &impl Module) -> Vec<Vec<u32>> {
    let mut bits = Bits::default();
    net.visit(&mut bits);
    assert!(!bits.0.is_empty());
    bits.0
}

fn save(
    dir: &Path,
    keep: usize,
    step: u64,
    net: &ConditionalUnet1d,
    optim: &ModuleOptimizer,
) -> PathBuf {
    let ema = Ema::new(net, EmaConfig::default());
    let norm = MinMaxNormalizer::fit("action", &[0.0, 1.0, 2.0, 3.0], 2).expect("fits");
    let writer = CheckpointWriter::new(meta("cgp"), state(step))
        .module("model", net)
        .expect("model")
        .module("ema", &ema.model)
        .expect("ema")
        .optimizer("optimizer", optim)
        .expect("optimizer")
        .json("normalizer", &vec![norm])
        .expect("normalizer");
    CheckpointManager::new(dir, keep)
        .expect("dir")
        .save(step, writer)
        .expect("saves")
}

#[test]
fn save_load_is_identical_and_resume_is_bit_exact() {
    let device = Device::flex().autodiff();
    device.seed(1);
    let mut net = config().init(&device);
    let mut optim = OptimizerSettings::default().init();
    for step in 0..3 {
        net = train_step(net, &mut optim, step, &device);
    }
    let dir = temp("resume");
    let path = save(&dir, 3, 3, &net, &optim);
    let mut straight = net.clone();
    for step in 3..5 {
        straight = train_step(straight, &mut optim, step, &device);
    }

    let ckpt = Checkpoint::open(&path, &meta("cgp")).expect("opens");
    assert_eq!(ckpt.state(), &state(3));
    device.seed(99);
    let loaded = ckpt
        .load_module("model", config().init(&device))
        .expect("fits");
    assert_eq!(
        weights(&loaded),
        weights(&net),
        "save → load gives identical parameters"
    );
    let ema = ckpt
        .load_module("ema", config().init(&Device::flex()))
        .expect("fits");
    assert_eq!(weights(&ema), weights(&net));
    let norms: Vec<MinMaxNormalizer> = ckpt.json("normalizer").expect("parses");
    assert_eq!(norms[0].key, "action");

    let mut optim = ckpt
        .load_optimizer("optimizer", OptimizerSettings::default().init())
        .expect("optimizer state");
    let mut resumed = loaded.clone();
    for step in 3..5 {
        resumed = train_step(resumed, &mut optim, step, &device);
    }
    assert_eq!(weights(&resumed), weights(&straight), "resume is bit-exact");
    // without the saved moments the same steps go elsewhere: the optimizer state matters
    let mut fresh = OptimizerSettings::default().init();
    let mut cold = loaded;
    for step in 3..5 {
        cold = train_step(cold, &mut fresh, step, &device);
    }
    assert_ne!(weights(&cold), weights(&straight));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn keeps_the_last_k_and_replaces_a_step() {
    let device = Device::flex();
    let net = config().init(&device);
    let optim = OptimizerSettings::default().init();
    let dir = temp("keep");
    for step in [100, 200, 300, 400, 500] {
        save(&dir, 2, step, &net, &optim);
    }
    save(&dir, 2, 500, &net, &optim);
    let manager = CheckpointManager::new(&dir, 2).expect("dir");
    let steps: Vec<u64> = manager
        .list()
        .expect("lists")
        .iter()
        .map(|(s, _)| *s)
        .collect();
    assert_eq!(steps, vec![400, 500]);
    assert!(
        manager
            .latest()
            .expect("lists")
            .expect("one")
            .ends_with("step_000000500")
    );
    let leftovers = std::fs::read_dir(&dir).expect("dir").count();
    assert_eq!(leftovers, 2, "no temporary directories left behind");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn corrupt_truncated_and_mismatched_checkpoints_are_named() {
    let device = Device::flex();
    let net = config().init(&device);
    let dir = temp("bad");
    let path = save(&dir, 1, 7, &net, &OptimizerSettings::default().init());

    let err = Checkpoint::open(&path, &meta("dp-vt"))
        .expect_err("other method")
        .to_string();
    assert!(
        err.contains("meta.json") && err.contains("method") && err.contains("dp-vt"),
        "{err}"
    );
    let mut other = meta("cgp");
    other.profile = "paper".into();
    let err = Checkpoint::open(&path, &other)
        .expect_err("other profile")
        .to_string();
    assert!(err.contains("profile"), "{err}");
    other = meta("cgp");
    other.config["unet"]["down_dims"] = serde_json::json!([16, 64]);
    let err = Checkpoint::open(&path, &other)
        .expect_err("other config")
        .to_string();
    assert!(
        err.contains("config.unet.down_dims[1]") && err.contains("32"),
        "{err}"
    );

    let ckpt = Checkpoint::open(&path, &meta("cgp")).expect("opens");
    let wrong = ConditionalUnet1dConfig::new(2, 4)
        .with_step_embed_dim(8)
        .with_down_dims(vec![16, 48]);
    let err = ckpt
        .load_module("model", wrong.init(&device))
        .expect_err("shapes differ")
        .to_string();
    assert!(err.contains("model.safetensors"), "{err}");
    let err = ckpt
        .load_module("vae", config().init(&device))
        .expect_err("no part")
        .to_string();
    assert!(err.contains("vae.safetensors"), "{err}");

    let file = path.join("model.safetensors");
    let bytes = std::fs::read(&file).expect("reads");
    std::fs::write(&file, &bytes[..bytes.len() / 2]).expect("truncates");
    let err = Checkpoint::open(&path, &meta("cgp"))
        .expect_err("truncated")
        .to_string();
    assert!(
        err.contains("model.safetensors") && err.contains("truncated"),
        "{err}"
    );
    let mut flipped = bytes.clone();
    let mid = flipped.len() - 10;
    flipped[mid] ^= 0x40;
    std::fs::write(&file, &flipped).expect("writes");
    let err = Checkpoint::open(&path, &meta("cgp"))
        .expect_err("corrupt")
        .to_string();
    assert!(err.contains("model.safetensors"), "{err}");
    std::fs::write(path.join("manifest.json"), "{\"model.safe").expect("writes");
    let err = Checkpoint::open(&path, &meta("cgp"))
        .expect_err("bad manifest")
        .to_string();
    assert!(err.contains("manifest.json"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_safetensors_open_with_python() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let script = root.join("scripts/check_checkpoint.py");
    let probe = std::process::Command::new("python3")
        .arg("-c")
        .arg("import sys; sys.path.insert(0, sys.argv[1]); import safetensors, numpy")
        .arg(root.join(".pydeps"))
        .status();
    if !probe.map(|s| s.success()).unwrap_or(false) {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI is set but Python safetensors is missing: run scripts/setup.sh"
        );
        eprintln!(
            "skipped: Python `safetensors` not installed (scripts/setup.sh installs it into .pydeps)"
        );
        return;
    }
    let device = Device::flex();
    let net = config().init(&device);
    let dir = temp("python");
    let path = save(&dir, 1, 1, &net, &OptimizerSettings::default().init());
    let out = std::process::Command::new("python3")
        .arg(&script)
        .arg(path.join("model.safetensors"))
        .output()
        .expect("runs python3");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("final_conv.weight") && stdout.contains("float32"),
        "{stdout}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_corrupt_newest_checkpoint_falls_back_to_the_one_before() {
    let device = Device::flex();
    let net = config().init(&device);
    let dir = temp("fallback");
    let optim = OptimizerSettings::default().init();
    let older = save(&dir, 3, 10, &net, &optim);
    let newest = save(&dir, 3, 20, &net, &optim);
    let manager = CheckpointManager::new(&dir, 3).expect("manager");
    let (ckpt, skipped) = manager
        .open_newest_valid(&meta("cgp"))
        .expect("opens")
        .expect("some");
    assert_eq!((ckpt.path(), skipped.len()), (newest.as_path(), 0));

    // A torn model file in the newest: the one before is used, and the skip is named.
    let file = newest.join("model.safetensors");
    let bytes = std::fs::read(&file).expect("reads");
    std::fs::write(&file, &bytes[..bytes.len() / 3]).expect("truncates");
    let (ckpt, skipped) = manager
        .open_newest_valid(&meta("cgp"))
        .expect("falls back")
        .expect("some");
    assert_eq!(ckpt.path(), older.as_path());
    assert_eq!(skipped.len(), 1);
    assert!(
        skipped[0].to_string().contains("model.safetensors"),
        "{}",
        skipped[0]
    );

    // Another run's checkpoint is refused, not skipped.
    let err = manager
        .open_newest_valid(&meta("dp-vt"))
        .expect_err("other method");
    assert!(err.to_string().contains("method"), "{err}");

    // None verifies: the newest one's error.
    let file = older.join("manifest.json");
    std::fs::write(&file, "{").expect("writes");
    let err = manager
        .open_newest_valid(&meta("cgp"))
        .expect_err("none verifies")
        .to_string();
    assert!(err.contains("step_") && err.contains("20"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}
