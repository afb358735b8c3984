//! Regression test: a row's plan from `act_batch` is bitwise the same whatever batch it is
//! in, wherever it sits and however many threads plan the batch (its noise comes from its
//! own `PlanSeed`, and every row runs as its own pass), and a row whose observation is poisoned fails alone, naming its row.
//! Before, all rows drew their noise from one device RNG, so an episode's plans depended
//! on which other episodes were replanning with it.
//!
//! The networks are freshly initialised at the cpu profile's sizes for the DG-5F robot
//! (state 27, target 29, 748 × 3 taxels) and the Allegro (23, 25, four Digit360s); the
//! contract does not depend on the weights.

use cgp_env::observation::{CameraConfig, Observation, ObservationHistory, Tactile};
use cgp_policy::backend::default_device;
use cgp_policy::methods::Method;
use cgp_policy::methods::build::{DataSpec, RunConfig, TactileSpec};
use cgp_policy::policy::{Decode, PlanOptions, PlanSeed, Policy, PolicyError};
use cgp_policy::profile::Profile;
use cgp_policy::rng::SplitMix64;
use cgp_policy::trained::TrainedPolicy;

const IMAGE: [usize; 2] = [24, 32];

fn spec(digit: bool) -> DataSpec {
    let n_hand = if digit { 16 } else { 20 };
    DataSpec {
        state_dim: 7 + n_hand,
        action_dim: 9 + n_hand,
        n_hand,
        tactile: Some(if digit {
            TactileSpec::Digit {
                sensors: 4,
                size: 72,
            }
        } else {
            TactileSpec::Array { taxels: 748 }
        }),
        cameras: vec![
            cgp_data::AGENTVIEW_IMAGE.into(),
            cgp_data::WRISTVIEW_IMAGE.into(),
        ],
        image_size: IMAGE,
        object_state: None,
    }
}

fn policy(method: Method, digit: bool) -> TrainedPolicy {
    let mut profile = Profile::builtin("cpu").expect("cpu profile");
    profile.vision.image_size = IMAGE;
    profile.vision.downsample = 1;
    profile.vision.crop_size = [22, 29];
    let mut spec = spec(digit);
    if !method.uses_tactile() {
        spec.tactile = None;
    }
    let run = RunConfig::new(method, &profile, &spec).expect("run config");
    TrainedPolicy::untrained(run, &default_device()).expect("networks")
}

/// A history of two random (but valid) observations.
fn history(seed: u64, digit: bool) -> ObservationHistory {
    let mut rng = SplitMix64::new(seed);
    let n_hand = if digit { 16 } else { 20 };
    let mut h = ObservationHistory::new(2);
    for step in 0..2 {
        let mut state = vec![0.4, -0.1, 0.3, 1.0, 0.0, 0.0, 0.0];
        state.extend((0..n_hand).map(|_| rng.next_f64() - 0.5));
        let images = (0..2 * IMAGE[0] * IMAGE[1] * 3)
            .map(|_| rng.below(256) as u8)
            .collect();
        let tactile = if digit {
            Tactile::Images((0..4 * 72 * 72 * 3).map(|_| rng.below(256) as u8).collect())
        } else {
            Tactile::Array((0..748 * 3).map(|_| rng.next_f64() as f32).collect())
        };
        h.push(Observation {
            time_secs: 0.2 * f64::from(step),
            images,
            camera: CameraConfig {
                height: IMAGE[0],
                width: IMAGE[1],
            },
            tactile,
            object_state: Vec::new(),
            state,
        });
    }
    h
}

fn seed(i: u64) -> PlanSeed {
    PlanSeed {
        episode_seed: 1000 + i,
        replan: i % 3,
    }
}

fn check(method: Method, digit: bool) {
    let mut p = policy(method, digit);
    let options = PlanOptions {
        decode: Decode::Executed,
    };
    let hs: Vec<ObservationHistory> = (0..3).map(|i| history(i, digit)).collect();
    let refs: Vec<&ObservationHistory> = hs.iter().collect();
    let seeds: Vec<PlanSeed> = (0..3).map(seed).collect();
    let batch: Vec<_> = p
        .act_batch(&refs, &seeds, options)
        .into_iter()
        .map(|r| r.expect("plans"))
        .collect();
    // each row alone, and the rows in reverse order: the same plans, bit for bit
    for i in 0..3 {
        let alone = p
            .act_batch(&[refs[i]], &[seeds[i]], options)
            .pop()
            .expect("one row")
            .expect("plans");
        assert_eq!(alone.targets, batch[i].targets, "{method:?} row {i}");
        assert_eq!(alone.predicted_latents, batch[i].predicted_latents);
        assert_eq!(alone.predicted_tactile, batch[i].predicted_tactile);
        assert_eq!(alone.predicted_digit360, batch[i].predicted_digit360);
    }
    // on 2 and 3 threads (rows spread over them, poisoned row included): the same plans
    for threads in [2, 3] {
        p.set_threads(threads);
        let parallel = p.act_batch(&refs, &seeds, options);
        for (i, plan) in parallel.into_iter().enumerate() {
            let plan = plan.expect("plans");
            assert_eq!(
                plan.targets, batch[i].targets,
                "{method:?} {threads} threads row {i}"
            );
            assert_eq!(plan.predicted_tactile, batch[i].predicted_tactile);
            assert_eq!(plan.predicted_digit360, batch[i].predicted_digit360);
        }
    }
    let rev: Vec<&ObservationHistory> = refs.iter().rev().copied().collect();
    let rev_seeds: Vec<PlanSeed> = seeds.iter().rev().copied().collect();
    let reversed = p.act_batch(&rev, &rev_seeds, options);
    for (i, plan) in reversed.into_iter().rev().enumerate() {
        assert_eq!(plan.expect("plans").targets, batch[i].targets);
    }
    // another seed gives another plan
    let other = p
        .act_batch(
            &[refs[0]],
            &[PlanSeed {
                episode_seed: 7,
                replan: 0,
            }],
            options,
        )
        .pop()
        .expect("row")
        .expect("plans");
    assert_ne!(other.targets, batch[0].targets);
    // a NaN state in the middle row fails that row alone, and names it
    let mut poisoned = hs[1].clone();
    let mut last = poisoned.window().last().expect("frame").clone();
    last.state[2] = f64::NAN;
    poisoned.push(last);
    let mixed = p.act_batch(&[refs[0], &poisoned, refs[2]], &seeds, options);
    assert_eq!(mixed[0].as_ref().expect("row 0").targets, batch[0].targets);
    assert_eq!(mixed[2].as_ref().expect("row 2").targets, batch[2].targets);
    match &mixed[1] {
        Err(e @ PolicyError::NonFinite { row: 1, .. }) => {
            assert!(e.to_string().contains("row 1"), "{e}");
        }
        other => panic!("row 1 should fail as non-finite, got {other:?}"),
    }
    // seeds and histories that do not pair up are refused, not guessed
    let err = p.act_batch(&refs, &seeds[..2], options);
    assert!(err.iter().all(Result::is_err));
}

#[test]
fn array_rows_are_independent_of_their_batch() {
    for method in [Method::Cgp, Method::DpVt, Method::DpVm] {
        check(method, false);
    }
}

#[test]
fn digit360_rows_are_independent_of_their_batch() {
    for method in [Method::Cgp, Method::DpVt] {
        check(method, true);
    }
}

/// The plan rows and decoding follow `Plan`'s documented indexing: T_a targets, CGP's
/// prediction rows k = 0..=T − T_o + 1, decoded rows 1..=T_a under `Decode::Executed`.
#[test]
fn cgp_plan_rows_follow_the_documented_indexing() {
    for digit in [false, true] {
        let mut p = policy(Method::Cgp, digit);
        let h = history(5, digit);
        for (decode, decoded) in [
            (
                Decode::Mapped,
                if digit { vec![] } else { (1..=8).collect() },
            ),
            (Decode::Executed, (1..=8).collect::<Vec<usize>>()),
            (Decode::Horizon, (0..16).collect()),
        ] {
            let plan = p
                .act_batch(&[&h], &[seed(0)], PlanOptions { decode })
                .pop()
                .expect("row")
                .expect("plans");
            assert_eq!(plan.targets.len(), 8);
            assert_eq!(plan.predicted_states.len(), 16, "rows k = 0..=15");
            assert_eq!(plan.predicted_latents.len(), 16);
            let rows: Vec<&Vec<f32>> = plan.predicted_tactile.iter().collect();
            let lit: Vec<usize> = if digit {
                plan.predicted_digit360
                    .iter()
                    .enumerate()
                    .filter(|(_, r)| !r.is_empty())
                    .map(|(k, r)| {
                        assert_eq!(r.len(), 4 * 72 * 72 * 3);
                        k
                    })
                    .collect()
            } else {
                rows.iter()
                    .enumerate()
                    .filter(|(_, r)| !r.is_empty())
                    .map(|(k, r)| {
                        assert_eq!(r.len(), 748 * 3);
                        k
                    })
                    .collect()
            };
            assert_eq!(lit, decoded, "{decode:?}, digit {digit}");
        }
    }
}

/// `raw_obs` refuses a tactile frame of the other modality by name.
#[test]
fn the_other_modality_is_refused() {
    let p = policy(Method::DpVt, false);
    let h = history(1, true);
    let err = p
        .raw_obs(&h)
        .err()
        .expect("digit frames into an array policy");
    assert!(err.to_string().contains("state has 23 values"), "{err}");
}
