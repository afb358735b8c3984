//! Checkpoints of training runs (read by inference, written by training): one directory per step, written atomically, the last K kept.
//!
//! ```text
//! RUN/checkpoints/step_000001000/
//!   meta.json              method, profile, the full model/training config (checked on load)
//!   state.json             step, sampler position, seed, EMA step, elapsed time, ParamIds
//!   <name>.safetensors     burn module weights (burn-store's safetensors support); e.g.
//!                          model.safetensors, ema.safetensors, vae.safetensors
//!   <name>.optim.bpk       burn's optimizer state (AdamW moments + step counts) as burn's
//!                          own burnpack record (`ModuleOptimizer::into_bytes`): burn only
//!                          records optimizer state through its own format
//!   <name>.json            any JSON part, e.g. normalizer.json
//!   manifest.json          length + FNV-1a-64 of every file above, written last
//! ```
//! The directory is assembled under a `.tmp-…` name and renamed into place, so a crash
//! never leaves a half-written `step_…`. On open, the manifest is checked (a truncated or
//! corrupt file is an error naming it) and the meta is compared with the expected one (the
//! error names the file and the first field that differs).
//!
//! burn's optimizer state is keyed by `ParamId`, which a freshly built model does not
//! share with the saved one, so `state.json` records each module's `path → ParamId` and
//! [`Checkpoint::load_module`] restores those ids: the reloaded optimizer then finds its
//! moments and resume is bit-exact (with the sampler position and per-step seeding).

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param, ParamId};
use burn::optim::ModuleOptimizer;
use burn::tensor::{Bytes, Tensor};
use burn_store::{ModuleSnapshot, SafetensorsStore};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::methods::build::RunConfig;

pub mod manager;

pub use manager::CheckpointManager;

/// Version of the checkpoint layout.
pub const CHECKPOINT_FORMAT: u32 = 1;
const META: &str = "meta.json";
const STATE: &str = "state.json";
const MANIFEST: &str = "manifest.json";

/// Errors of saving and loading checkpoints; every one names the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CheckpointError {
    /// Reading or writing failed.
    #[error("checkpoint {path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A file is truncated, corrupt or does not parse.
    #[error("checkpoint file {path} is corrupt or truncated: {reason}")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The checkpoint is of another method, profile or config, or the weights do not fit.
    #[error("checkpoint {path} does not match: {what}")]
    Mismatch {
        /// The file.
        path: PathBuf,
        /// What differs.
        what: String,
    },
    /// A part that is not in the checkpoint, or a bad part name.
    #[error("checkpoint {path}: {what}")]
    Missing {
        /// The checkpoint directory.
        path: PathBuf,
        /// The part.
        what: String,
    },
}

/// What a checkpoint was trained for; all three must match on load.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointMeta {
    /// `cgp`, `dp-vt` or `dp-vm`.
    pub method: String,
    /// Profile name (`paper`, `cpu`, ...).
    pub profile: String,
    /// The full config (profile sizes, data dims, ...), compared field by field.
    pub config: Value,
}

impl CheckpointMeta {
    /// The meta of a run: its method, profile name and the whole [`RunConfig`].
    ///
    /// # Errors
    /// [`CheckpointError::Corrupt`] if the config does not serialise (a bug).
    pub fn of_run(run: &RunConfig) -> Result<Self, CheckpointError> {
        Ok(Self {
            method: run.method.name().to_owned(),
            profile: run.profile.name.clone(),
            config: serde_json::to_value(run).map_err(|e| CheckpointError::Corrupt {
                path: PathBuf::from(META),
                reason: format!("the run config does not serialise: {e}"),
            })?,
        })
    }
}

/// Where a training batch loader stands: saved in checkpoints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct LoaderState {
    /// The epoch being walked.
    pub epoch: u64,
    /// The next window position in that epoch's order.
    pub position: usize,
}

/// The training position to resume from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainState {
    /// Optimizer steps done.
    pub step: u64,
    /// The training stage (e.g. `vae`, `mapping`, `diffusion`).
    pub stage: String,
    /// The batch loader's position.
    pub loader: LoaderState,
    /// The run's base seed (the noise of step `s` is drawn after `device.seed(derive_seed(seed, s))`).
    pub seed: u64,
    /// The EMA's optimization step, if an EMA is trained.
    pub ema_step: Option<u64>,
    /// Seconds trained so far.
    pub elapsed_secs: f64,
    /// Anything else the trainer needs.
    #[serde(default)]
    pub extra: Value,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct MetaFile {
    format: u32,
    #[serde(flatten)]
    meta: CheckpointMeta,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct StateFile {
    #[serde(flatten)]
    state: TrainState,
    param_ids: BTreeMap<String, BTreeMap<String, u64>>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct FileEntry {
    len: u64,
    fnv1a64: String,
}

/// The parts of one checkpoint, serialised in memory before [`CheckpointManager::save`].
#[derive(Debug)]
pub struct CheckpointWriter {
    meta: CheckpointMeta,
    state: TrainState,
    files: BTreeMap<String, Vec<u8>>,
    param_ids: BTreeMap<String, BTreeMap<String, u64>>,
}

impl CheckpointWriter {
    /// A checkpoint of `meta` at `state`.
    #[must_use]
    pub fn new(meta: CheckpointMeta, state: TrainState) -> Self {
        Self {
            meta,
            state,
            files: BTreeMap::new(),
            param_ids: BTreeMap::new(),
        }
    }

    /// Adds the weights of `module` as `<name>.safetensors`.
    ///
    /// # Errors
    /// [`CheckpointError::Missing`] for a bad name, [`CheckpointError::Corrupt`] if burn
    /// cannot serialise the module.
    pub fn module<M: Module>(mut self, name: &str, module: &M) -> Result<Self, CheckpointError> {
        let file = part_name(name, "safetensors")?;
        let mut store = SafetensorsStore::from_bytes(None);
        module
            .save_into(&mut store)
            .map_err(|e| corrupt(&file, e))?;
        let bytes = store.get_bytes().map_err(|e| corrupt(&file, e))?;
        let bytes = canonical_safetensors(&bytes).map_err(|e| corrupt(&file, e))?;
        let mut ids = IdCollect::default();
        module.visit(&mut ids);
        self.param_ids.insert(name.to_owned(), ids.ids);
        self.files.insert(file, bytes);
        Ok(self)
    }

    /// Adds burn's optimizer state as `<name>.optim.bpk`.
    ///
    /// # Errors
    /// [`CheckpointError::Corrupt`] if burn cannot serialise it.
    pub fn optimizer(
        mut self,
        name: &str,
        optim: &ModuleOptimizer,
    ) -> Result<Self, CheckpointError> {
        let file = part_name(name, "optim.bpk")?;
        let bytes = optim.into_bytes().map_err(|e| corrupt(&file, e))?;
        self.files.insert(file, bytes.to_vec());
        Ok(self)
    }

    /// Adds a JSON part as `<name>.json` (e.g. the normaliser).
    ///
    /// # Errors
    /// [`CheckpointError::Missing`] for a reserved name.
    pub fn json<T: Serialize>(mut self, name: &str, value: &T) -> Result<Self, CheckpointError> {
        let file = part_name(name, "json")?;
        let bytes = serde_json::to_vec_pretty(value).map_err(|e| corrupt(&file, e))?;
        self.files.insert(file, bytes);
        Ok(self)
    }

    pub(super) fn finish(mut self) -> Result<BTreeMap<String, Vec<u8>>, CheckpointError> {
        let meta = MetaFile {
            format: CHECKPOINT_FORMAT,
            meta: self.meta,
        };
        let state = StateFile {
            state: self.state,
            param_ids: self.param_ids,
        };
        let json = |name: &str, v: &dyn erased::Json| v.bytes().map_err(|e| corrupt(name, e));
        self.files.insert(META.into(), json(META, &meta)?);
        self.files.insert(STATE.into(), json(STATE, &state)?);
        let manifest: BTreeMap<&String, FileEntry> =
            self.files.iter().map(|(k, v)| (k, entry(v))).collect();
        let manifest = json(MANIFEST, &manifest)?;
        self.files.insert(MANIFEST.into(), manifest);
        Ok(self.files)
    }
}

mod erased {
    pub trait Json {
        fn bytes(&self) -> Result<Vec<u8>, serde_json::Error>;
    }
    impl<T: serde::Serialize> Json for T {
        fn bytes(&self) -> Result<Vec<u8>, serde_json::Error> {
            serde_json::to_vec_pretty(self)
        }
    }
}

fn part_name(name: &str, ext: &str) -> Result<String, CheckpointError> {
    let ok = !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        && !["meta", "state", "manifest"].contains(&name);
    if ok {
        Ok(format!("{name}.{ext}"))
    } else {
        Err(CheckpointError::Missing {
            path: PathBuf::from(name),
            what: format!(
                "bad part name {name:?} (ASCII letters, digits, _ or -; not meta/state/manifest)"
            ),
        })
    }
}

/// A safetensors file with its header's keys in sorted order. burn-store writes the
/// header from a hash map, so the same weights gave different bytes in two processes
/// (the tensors and their offsets were the same, the JSON key order was not); sorted,
/// the same weights give the same file. The header is padded with spaces to a multiple
/// of 8 bytes, as the format recommends; the data section is kept as it is.
fn canonical_safetensors(bytes: &[u8]) -> Result<Vec<u8>, String> {
    let (len, rest) = bytes
        .split_first_chunk::<8>()
        .ok_or("shorter than its header length")?;
    let len = usize::try_from(u64::from_le_bytes(*len)).map_err(|e| e.to_string())?;
    if len > rest.len() {
        return Err(format!(
            "header of {len} bytes in a {}-byte file",
            bytes.len()
        ));
    }
    let (header, data) = rest.split_at(len);
    let header: BTreeMap<String, serde_json::Value> =
        serde_json::from_slice(header).map_err(|e| format!("header: {e}"))?;
    let sorted = |v: serde_json::Value| match v {
        serde_json::Value::Object(map) => serde_json::to_value(
            map.into_iter()
                .collect::<BTreeMap<String, serde_json::Value>>(),
        ),
        other => Ok(other),
    };
    let header: BTreeMap<String, serde_json::Value> = header
        .into_iter()
        .map(|(k, v)| sorted(v).map(|v| (k, v)))
        .collect::<Result<_, _>>()
        .map_err(|e| e.to_string())?;
    let mut text = serde_json::to_vec(&header).map_err(|e| e.to_string())?;
    text.resize(text.len().div_ceil(8) * 8, b' ');
    let mut out = Vec::with_capacity(8 + text.len() + data.len());
    out.extend_from_slice(&(text.len() as u64).to_le_bytes());
    out.extend_from_slice(&text);
    out.extend_from_slice(data);
    Ok(out)
}

fn corrupt(path: impl AsRef<Path>, reason: impl std::fmt::Display) -> CheckpointError {
    CheckpointError::Corrupt {
        path: path.as_ref().to_owned(),
        reason: reason.to_string(),
    }
}

fn io(path: impl AsRef<Path>, source: std::io::Error) -> CheckpointError {
    CheckpointError::Io {
        path: path.as_ref().to_owned(),
        source,
    }
}

/// FNV-1a, 64 bit: a cheap integrity check against truncation and corruption.
fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

fn entry(bytes: &[u8]) -> FileEntry {
    FileEntry {
        len: bytes.len() as u64,
        fnv1a64: format!("{:016x}", fnv1a64(bytes)),
    }
}

/// An opened, verified checkpoint directory.
#[derive(Debug, Clone)]
pub struct Checkpoint {
    path: PathBuf,
    meta: CheckpointMeta,
    state: StateFile,
    manifest: BTreeMap<String, FileEntry>,
}

impl Checkpoint {
    /// Opens the checkpoint directory `path`, verifies every file against the manifest and
    /// checks its method, profile and config against `expected`.
    ///
    /// # Errors
    /// [`CheckpointError::Io`] / [`CheckpointError::Corrupt`] naming the file,
    /// [`CheckpointError::Mismatch`] naming `meta.json` and the first differing field.
    pub fn open(
        path: impl AsRef<Path>,
        expected: &CheckpointMeta,
    ) -> Result<Self, CheckpointError> {
        let ckpt = Self::open_unchecked(path)?;
        if let Some(what) = meta_difference(&ckpt.meta, expected) {
            return Err(CheckpointError::Mismatch {
                path: ckpt.path.join(META),
                what,
            });
        }
        Ok(ckpt)
    }

    /// Opens and verifies `path` without comparing its meta (for inspection tools).
    ///
    /// # Errors
    /// As [`Self::open`], less the meta comparison.
    pub fn open_unchecked(path: impl AsRef<Path>) -> Result<Self, CheckpointError> {
        let path = path.as_ref().to_owned();
        let manifest: BTreeMap<String, FileEntry> = parse_json(&path.join(MANIFEST))?;
        for (name, want) in &manifest {
            let file = path.join(name);
            let bytes = fs::read(&file).map_err(|e| io(&file, e))?;
            let got = entry(&bytes);
            if got != *want {
                return Err(corrupt(
                    &file,
                    format!(
                        "{} bytes with FNV-1a {}, the manifest says {} bytes with {}",
                        got.len, got.fnv1a64, want.len, want.fnv1a64
                    ),
                ));
            }
        }
        let meta: MetaFile = parse_json(&path.join(META))?;
        if meta.format != CHECKPOINT_FORMAT {
            return Err(CheckpointError::Mismatch {
                path: path.join(META),
                what: format!(
                    "format {} (this build reads {CHECKPOINT_FORMAT})",
                    meta.format
                ),
            });
        }
        let state: StateFile = parse_json(&path.join(STATE))?;
        Ok(Self {
            path,
            meta: meta.meta,
            state,
            manifest,
        })
    }

    /// The directory.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Method, profile and config.
    #[must_use]
    pub const fn meta(&self) -> &CheckpointMeta {
        &self.meta
    }

    /// The training position.
    #[must_use]
    pub const fn state(&self) -> &TrainState {
        &self.state.state
    }

    /// Whether the part file `file` (e.g. `ema.safetensors`) is present.
    #[must_use]
    pub fn has(&self, file: &str) -> bool {
        self.manifest.contains_key(file)
    }

    /// Loads `<name>.safetensors` into `module` (built from the same config) and restores
    /// its saved `ParamId`s, so a reloaded optimizer state applies to it.
    ///
    /// # Errors
    /// [`CheckpointError::Missing`] without that part, [`CheckpointError::Mismatch`] naming
    /// the file when the weights do not fit the module (missing tensor, wrong shape).
    pub fn load_module<M: Module>(&self, name: &str, mut module: M) -> Result<M, CheckpointError> {
        let file = self.part(&part_name(name, "safetensors")?)?;
        let bytes = fs::read(&file).map_err(|e| io(&file, e))?;
        let mut store = SafetensorsStore::from_bytes(Some(bytes));
        module
            .load_from(&mut store)
            .map_err(|e| CheckpointError::Mismatch {
                path: file.clone(),
                what: e.to_string(),
            })?;
        if let Some(ids) = self.state.param_ids.get(name) {
            let mut restore = IdRestore {
                ids,
                path: Vec::new(),
                missing: None,
            };
            module = module.map(&mut restore);
            if let Some(p) = restore.missing {
                return Err(CheckpointError::Mismatch {
                    path: self.path.join(STATE),
                    what: format!("module {name}: no saved ParamId for parameter {p}"),
                });
            }
        }
        Ok(module)
    }

    /// Loads `<name>.optim.bpk` into `optim` (call after [`Self::load_module`]).
    ///
    /// # Errors
    /// [`CheckpointError::Missing`] or [`CheckpointError::Corrupt`] naming the file.
    pub fn load_optimizer(
        &self,
        name: &str,
        optim: ModuleOptimizer,
    ) -> Result<ModuleOptimizer, CheckpointError> {
        let file = self.part(&part_name(name, "optim.bpk")?)?;
        let bytes = fs::read(&file).map_err(|e| io(&file, e))?;
        optim
            .from_bytes(Bytes::from_bytes_vec(bytes))
            .map_err(|e| corrupt(&file, e))
    }

    /// Parses the JSON part `<name>.json`.
    ///
    /// # Errors
    /// [`CheckpointError::Missing`] or [`CheckpointError::Corrupt`] naming the file.
    pub fn json<T: DeserializeOwned>(&self, name: &str) -> Result<T, CheckpointError> {
        parse_json(&self.part(&part_name(name, "json")?)?)
    }

    fn part(&self, file: &str) -> Result<PathBuf, CheckpointError> {
        if self.has(file) {
            Ok(self.path.join(file))
        } else {
            Err(CheckpointError::Missing {
                path: self.path.clone(),
                what: format!("no part {file}"),
            })
        }
    }
}

fn parse_json<T: DeserializeOwned>(file: &Path) -> Result<T, CheckpointError> {
    let bytes = fs::read(file).map_err(|e| io(file, e))?;
    serde_json::from_slice(&bytes).map_err(|e| corrupt(file, e))
}

/// The first difference between the saved and the expected meta, as `field: saved vs expected`.
/// The fields of `profile.train` that set only how long a run's stages are: a resume may
/// change them (to extend a finished run); the trainer checks that only stages not yet
/// passed change ([`crate::train`]). Every other config field must match.
pub const STAGE_LENGTH_FIELDS: [&str; 3] = ["vae_steps", "mapping_steps", "diffusion_steps"];

/// `config` without its stage lengths.
fn without_stage_lengths(config: &Value) -> Value {
    let mut c = config.clone();
    if let Some(train) = c
        .get_mut("profile")
        .and_then(|p| p.get_mut("train"))
        .and_then(Value::as_object_mut)
    {
        for field in STAGE_LENGTH_FIELDS {
            train.remove(field);
        }
    }
    c
}

fn meta_difference(saved: &CheckpointMeta, expected: &CheckpointMeta) -> Option<String> {
    if saved.method != expected.method {
        return Some(format!(
            "method: checkpoint is {:?}, expected {:?}",
            saved.method, expected.method
        ));
    }
    if saved.profile != expected.profile {
        return Some(format!(
            "profile: checkpoint is {:?}, expected {:?}",
            saved.profile, expected.profile
        ));
    }
    json_difference(
        &without_stage_lengths(&saved.config),
        &without_stage_lengths(&expected.config),
        "config",
    )
    .map(|(field, a, b)| format!("{field}: checkpoint has {a}, expected {b}"))
}

fn json_difference(a: &Value, b: &Value, at: &str) -> Option<(String, String, String)> {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
            keys.into_iter().find_map(|k| {
                let (va, vb) = (
                    x.get(k).unwrap_or(&Value::Null),
                    y.get(k).unwrap_or(&Value::Null),
                );
                json_difference(va, vb, &format!("{at}.{k}"))
            })
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => x
            .iter()
            .zip(y)
            .enumerate()
            .find_map(|(i, (va, vb))| json_difference(va, vb, &format!("{at}[{i}]"))),
        _ if a == b => None,
        _ => Some((at.to_owned(), a.to_string(), b.to_string())),
    }
}

/// `module path → ParamId` of every float parameter.
#[derive(Default)]
struct IdCollect {
    path: Vec<String>,
    ids: BTreeMap<String, u64>,
}

impl ModuleVisitor for IdCollect {
    fn enter_module(&mut self, name: &str, _container_type: &str) {
        self.path.push(name.to_owned());
    }
    fn exit_module(&mut self, _name: &str, _container_type: &str) {
        self.path.pop();
    }
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        self.ids.insert(self.path.join("."), param.id.val());
    }
}

/// Sets each float parameter's id to the saved one.
struct IdRestore<'a> {
    ids: &'a BTreeMap<String, u64>,
    path: Vec<String>,
    missing: Option<String>,
}

impl ModuleMapper for IdRestore<'_> {
    fn enter_module(&mut self, name: &str, _container_type: &str) {
        self.path.push(name.to_owned());
    }
    fn exit_module(&mut self, _name: &str, _container_type: &str) {
        self.path.pop();
    }
    fn map_float<const D: usize>(&mut self, mut param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let path = self.path.join(".");
        match self.ids.get(&path) {
            Some(&id) => param.id = ParamId::from(id),
            None => self.missing = Some(path),
        }
        param
    }
}
