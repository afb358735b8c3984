//! `RUN/dataset.json`: where a run's training data came from (the dataset folder, its task,
//! robot, collection seed, camera size and episode seeds), written by training and read by
//! evaluation to default its seed to the collection's, check that a task fits the run, and
//! prove that no evaluation episode replays a training demo.

use std::path::Path;

use serde::{Deserialize, Serialize};

/// File name in a run folder.
pub const DATASET_JSON: &str = "dataset.json";
/// The run's `RunConfig` (method, profile, data shapes, networks), in a run folder.
pub const CONFIG_JSON: &str = "config.json";
/// The run's profile as TOML, in a run folder (for reading; `config.json` is what loads).
pub const PROFILE_TOML: &str = "profile.toml";

/// See the module doc.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DatasetOrigin {
    /// The dataset folder, as given to `cgp train`.
    pub path: String,
    /// The task it was collected on.
    pub task: Option<String>,
    /// The robot.
    pub robot: Option<String>,
    /// The collection's base seed.
    pub seed: Option<u64>,
    /// Episodes in it.
    pub episodes: usize,
    /// Each episode's seed (`meta/episode_seed`).
    pub episode_seeds: Vec<u64>,
}

impl DatasetOrigin {
    /// The origin of the dataset at `path`.
    ///
    /// # Errors
    /// A dataset whose `meta/episode_seed` cannot be read.
    pub fn of(dataset: &cgp_data::Dataset, path: &Path) -> Result<Self, cgp_data::Error> {
        let attrs = dataset.attrs();
        let text = |k: &str| attrs.get(k).and_then(|v| v.as_str()).map(str::to_owned);
        let episode_seeds = if dataset
            .meta_keys()
            .iter()
            .any(|k| k == cgp_data::EPISODE_SEED)
        {
            dataset
                .read_meta(cgp_data::EPISODE_SEED)?
                .as_u64()
                .map(<[u64]>::to_vec)
                .unwrap_or_default()
        } else {
            Vec::new()
        };
        Ok(Self {
            path: path.display().to_string(),
            task: text("task"),
            robot: text("robot"),
            seed: attrs.get("seed").and_then(serde_json::Value::as_u64),
            episodes: dataset.num_episodes(),
            episode_seeds,
        })
    }

    /// Reads `RUN/dataset.json`; `None` for a run trained before it was written.
    ///
    /// # Errors
    /// A file that exists but does not parse, naming it.
    pub fn read(run_dir: &Path) -> Result<Option<Self>, String> {
        let path = run_dir.join(DATASET_JSON);
        match std::fs::read_to_string(&path) {
            Ok(text) => serde_json::from_str(&text)
                .map(Some)
                .map_err(|e| format!("{}: {e}", path.display())),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(format!("{}: {e}", path.display())),
        }
    }
}
