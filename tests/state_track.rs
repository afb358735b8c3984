//! The object-state track end to end: a profile without cameras that observes the task's
//! object features trains every method from a dataset's `data/object_state`, and the
//! trained policy sees a live observation's features exactly as training saw the stored
//! ones (the same normalised window), plans from them, and refuses an observation
//! without them by name.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use cgp_data::{ArrayData, Dataset};
use cgp_env::observation::{CameraConfig, Observation, ObservationHistory, Tactile};
use cgp_policy::policy::Policy;
use cgp_policy::trained::TrainedPolicy;

mod common;

use common::{arg, cgp};

/// Two box-flip demos, collected once per test binary.
fn dataset() -> &'static Path {
    static DATA: OnceLock<PathBuf> = OnceLock::new();
    DATA.get_or_init(|| {
        let dir = common::scratch("state_track", "data").join("box-flip");
        common::collect_tiny("box-flip", 2, &dir);
        dir
    })
}

/// Rows `r0..r0 + 2` of the dataset as a live history; with `object: false` the
/// observations carry no object features.
fn history(data: &Dataset, r0: usize, object: bool) -> ObservationHistory {
    let f32s = |key: &str, r: usize| -> Vec<f32> {
        let row: ArrayData = data.read_rows(key, r..r + 1).expect("row");
        row.as_f32().expect("f32").to_vec()
    };
    let mut h = ObservationHistory::new(2);
    for r in r0..r0 + 2 {
        let as_f64 = |v: Vec<f32>| v.into_iter().map(f64::from).collect::<Vec<f64>>();
        h.push(Observation {
            time_secs: r as f64 * 0.2,
            images: Vec::new(),
            camera: CameraConfig {
                height: 24,
                width: 32,
            },
            tactile: Tactile::Array(f32s(cgp_data::TACTILE, r)),
            object_state: if object {
                as_f64(f32s(cgp_data::OBJECT_STATE, r))
            } else {
                Vec::new()
            },
            state: as_f64(f32s(cgp_data::STATE, r)),
        });
    }
    h
}

fn state_profile(dir: &Path) -> PathBuf {
    common::tiny_profile(dir, |t| {
        t.replace(
            "[horizon]",
            "[observation]\ncameras = []\nobject_state = true\n\n[horizon]",
        )
    })
}

#[test]
fn every_method_trains_on_object_features_and_sees_them_live_as_in_training() {
    use cgp_policy::train::{Column, prepare};
    let dir = common::scratch("state_track", "runs");
    let profile = state_profile(&dir);
    let data = Dataset::open(dataset()).expect("opens");
    let width = data
        .array_info(cgp_data::OBJECT_STATE)
        .expect("stored")
        .shape[1];
    let device = cgp_policy::backend::default_device();
    for method in ["dp-vm", "dp-vt", "cgp"] {
        let run = dir.join(method);
        let (ok, text) = cgp(&[
            "train",
            "--method",
            method,
            "--data",
            arg(dataset()),
            "--out",
            arg(&run),
            "--profile",
            arg(&profile),
            "--steps",
            "20",
            "--vae-steps",
            "20",
            "--mapping-steps",
            "20",
            "--quiet",
        ]);
        assert!(ok, "{method}: {text}");
        let mut policy = TrainedPolicy::load(&run, None, &device).expect("loads");
        let spec = policy.config().data.clone();
        assert!(spec.cameras.is_empty(), "{method}: {:?}", spec.cameras);
        assert_eq!(spec.object_state, Some(width), "{method}");

        // the live window of rows 3, 4 is the stored rows, normalised as at training
        let norms = policy.normalizers().clone();
        let replay = norms
            .normalized(prepare::load(&data, &spec).expect("loads"))
            .expect("normalised");
        let Column::F32(stored) = &replay.array(cgp_data::OBJECT_STATE).expect("key").data else {
            panic!("object_state is not float");
        };
        let live_history = history(&data, 3, true);
        let raw = policy.raw_obs(&live_history).expect("fits");
        assert!(raw.images.is_empty(), "{method}: a camera was read");
        let live = raw.object_state.as_deref().expect("object features");
        let want = &stored[3 * width..5 * width];
        for (i, (a, b)) in live.iter().zip(want).enumerate() {
            assert!(
                (a - b).abs() <= 1e-6,
                "{method}: feature {i}: live {a}, training {b}"
            );
        }
        assert_eq!(live.len(), want.len());

        let plan = policy.act(&live_history).expect("plans");
        assert_eq!(plan.targets.len(), 8, "{method}: T_a targets");
        assert!(plan.targets.iter().flatten().all(|v| v.is_finite()));
        let err = policy
            .act(&history(&data, 3, false))
            .expect_err("no object features")
            .to_string();
        assert!(err.contains("object_state"), "{method}: {err}");
    }
}
