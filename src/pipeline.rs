//! `cgp pipeline`'s plan: a preset (quick, cpu, paper) and the command line's overrides
//! make one [`PipelineSpec`], written to `OUT/pipeline.json`, and the stages it runs:
//!
//! ```text
//! OUT/pipeline.json          the spec; a resumed pipeline must have the same one
//! OUT/data/                  1. cgp collect (the scripted demonstrator's demos)
//! OUT/runs/<method>/         2. cgp train, one run per method (cgp, dp-vt, dp-vm)
//! OUT/evals/<method>/        3. cgp eval of each run's last K checkpoints, N rollouts each
//! OUT/rollouts-cgp.rrd       4. a rerun recording of CGP's first rollouts (predicted vs
//!                               observed tactile), from OUT/record/
//! OUT/compare/               5. cgp compare: the table, charts, grounding, inference time
//! ```
//!
//! **Resuming.** Every stage is entered with its command's own `--resume` (a missing
//! output starts fresh; a finished one returns at once): the collection continues after
//! its last committed demo, training from its newest checkpoint, the eval after its last
//! committed episode. So a pipeline killed anywhere and run again with `--resume` picks up
//! at the stage and step where it stopped, and ends with the same records, checkpoints and
//! tables as one never interrupted (everything but wall-clock timings).

use serde::{Deserialize, Serialize};

/// A named set of defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Preset {
    /// Its name.
    pub name: &'static str,
    /// The training profile.
    pub profile: &'static str,
    /// Demos to collect (`None`: the paper's count for the task).
    pub demos: Option<usize>,
    /// Checkpoints evaluated per run (the last K).
    pub last: usize,
    /// Rollouts per checkpoint.
    pub episodes: usize,
    /// Timed replannings per policy for the inference figure.
    pub inference_repeats: usize,
    /// Rollouts in the rerun recording.
    pub record: usize,
    /// What it is for, printed at the start.
    pub says: &'static str,
}

/// The presets.
pub const PRESETS: [Preset; 3] = [
    Preset {
        name: "quick",
        profile: "quick",
        demos: Some(6),
        last: 1,
        episodes: 10,
        inference_repeats: 2,
        record: 2,
        says: "a SMOKE RUN: 6 demos, a few hundred training steps of tiny networks, 10 \
               rollouts per method. It shows every stage working and what each writes; its \
               policies have not learnt the task, and its success rates mean nothing. Use \
               --preset cpu for numbers.",
    },
    Preset {
        name: "cpu",
        profile: "cpu",
        demos: None,
        last: 5,
        episodes: 50,
        inference_repeats: 5,
        record: 3,
        says: "the cpu recipe: the paper's demo count, the cpu profile, the paper's protocol \
               (last 5 checkpoints x 50 rollouts). Hours on 2 cores; resumable with --resume.",
    },
    Preset {
        name: "paper",
        profile: "paper",
        demos: None,
        last: 5,
        episodes: 50,
        inference_repeats: 5,
        record: 3,
        says: "the paper's sizes and step counts, for a GPU machine (days on a CPU).",
    },
];

/// A preset by name.
///
/// # Errors
/// An unknown name, listing the presets.
pub fn preset(name: &str) -> anyhow::Result<Preset> {
    PRESETS
        .iter()
        .copied()
        .find(|p| p.name == name)
        .ok_or_else(|| {
            let names: Vec<&str> = PRESETS.iter().map(|p| p.name).collect();
            anyhow::anyhow!("unknown preset {name:?}; presets: {}", names.join(", "))
        })
}

/// Everything a pipeline run is: `OUT/pipeline.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PipelineSpec {
    /// The task.
    pub task: String,
    /// The preset it started from.
    pub preset: String,
    /// The training profile (built-in name or TOML file).
    pub profile: String,
    /// Demos collected.
    pub demos: usize,
    /// Collection (and evaluation) base seed.
    pub seed: u64,
    /// Camera `[height, width]` of the collection (the profile's image size).
    pub camera: [usize; 2],
    /// The methods, in table order.
    pub methods: Vec<String>,
    /// Checkpoints evaluated per run.
    pub last: usize,
    /// Rollouts per checkpoint.
    pub episodes: usize,
    /// Rollouts in the recording (0: none).
    pub record: usize,
    /// Timed replannings per policy (0: no inference figure).
    pub inference_repeats: usize,
}

/// Folder and file names in a pipeline folder.
pub mod layout {
    /// The spec.
    pub const SPEC_JSON: &str = "pipeline.json";
    /// The dataset.
    pub const DATA: &str = "data";
    /// The run folders, one per method.
    pub const RUNS: &str = "runs";
    /// The eval folders, one per method.
    pub const EVALS: &str = "evals";
    /// The recording eval's folder.
    pub const RECORD: &str = "record";
    /// The recording.
    pub const RRD: &str = "rollouts-cgp.rrd";
    /// The comparison.
    pub const COMPARE: &str = "compare";
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_names_a_built_in_profile_and_a_sane_protocol() {
        for p in PRESETS {
            assert!(
                cgp_policy::profile::Profile::builtin(p.profile).is_ok(),
                "{}: {}",
                p.name,
                p.profile
            );
            assert!(p.last >= 1 && p.episodes >= 1, "{}", p.name);
            let profile = cgp_policy::profile::Profile::builtin(p.profile).expect("valid");
            assert!(
                profile.train.checkpoint_keep >= p.last,
                "{}: the profile keeps {} checkpoints, the protocol evaluates {}",
                p.name,
                profile.train.checkpoint_keep,
                p.last
            );
        }
        assert_eq!(preset("cpu").expect("cpu").last, 5);
        let err = preset("fast").expect_err("unknown");
        assert!(err.to_string().contains("quick, cpu, paper"), "{err}");
    }
}
