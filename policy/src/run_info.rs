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
    /// The reference orientation whose hemisphere the dataset's state quaternions take
    /// (its `state_quat_reference_wxyz`); `None` for a dataset collected before that rule,
    /// whose quaternions take w ≥ 0 (see [`QuatRule`]).
    #[serde(default)]
    pub state_quat_reference_wxyz: Option<Vec<f64>>,
}

/// The sign rule of the state quaternions a policy was trained on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QuatRule {
    /// On the hemisphere of the robot's home orientation, as the environment observes them
    /// now.
    HomeHemisphere,
    /// w ≥ 0: datasets collected before the hemisphere rule (no
    /// `state_quat_reference_wxyz`). A policy trained on them gets its live states in the
    /// same form (migrated on the way in), so its old checkpoints keep working.
    WNonNegative,
}

impl QuatRule {
    /// The rule of a run trained on `origin` (a run without `dataset.json` predates it and
    /// the hemisphere rule both).
    #[must_use]
    pub fn of(origin: Option<&DatasetOrigin>) -> Self {
        match origin {
            Some(o) if o.state_quat_reference_wxyz.is_some() => Self::HomeHemisphere,
            _ => Self::WNonNegative,
        }
    }

    /// Puts the quaternion `x[quat]` (wxyz) of a state in this rule's form, in place.
    pub fn apply(self, x: &mut [f64], quat: std::ops::Range<usize>) {
        if self == Self::WNonNegative
            && let Some(q) = x.get_mut(quat)
            && q.first().is_some_and(|&w| w < 0.0)
        {
            q.iter_mut().for_each(|v| *v = -*v);
        }
    }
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
            state_quat_reference_wxyz: attrs
                .get("state_quat_reference_wxyz")
                .and_then(|v| serde_json::from_value(v.clone()).ok()),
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A run trained before the hemisphere rule (its dataset.json lacks the reference)
    /// is migrated, not misread: its live quaternions are put back to w ≥ 0.
    #[test]
    fn an_old_runs_quaternions_are_migrated_to_its_w_non_negative_rule() {
        let old = r#"{"path":"d","task":"box-flip","robot":"ur5e_dg5f","seed":0,"episodes":2,"episode_seeds":[1,2]}"#;
        let origin: DatasetOrigin = serde_json::from_str(old).expect("an old dataset.json parses");
        assert_eq!(origin.state_quat_reference_wxyz, None);
        assert_eq!(QuatRule::of(Some(&origin)), QuatRule::WNonNegative);
        assert_eq!(QuatRule::of(None), QuatRule::WNonNegative);
        let new = DatasetOrigin {
            state_quat_reference_wxyz: Some(vec![0.0, 0.7071, 0.7071, 0.0]),
            ..origin
        };
        assert_eq!(QuatRule::of(Some(&new)), QuatRule::HomeHemisphere);
        // x = [p (3), q (4), hand]: q with w < 0 flips for the old rule only
        let x = vec![0.1, 0.2, 0.3, -0.2, 0.6, 0.7, 0.3, 0.5];
        let mut a = x.clone();
        QuatRule::WNonNegative.apply(&mut a, 3..7);
        assert_eq!(a, vec![0.1, 0.2, 0.3, 0.2, -0.6, -0.7, -0.3, 0.5]);
        let mut b = x.clone();
        QuatRule::HomeHemisphere.apply(&mut b, 3..7);
        assert_eq!(b, x);
        let mut c = a.clone();
        QuatRule::WNonNegative.apply(&mut c, 3..7);
        assert_eq!(c, a, "idempotent");
    }
}
