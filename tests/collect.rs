//! End-to-end tests of `cgp collect`, `cgp replay` and `cgp tasks`: datasets are
//! byte-identical for any worker count, an interrupted collection resumes without losing
//! or duplicating episodes, and bad input is refused by name.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use cgp_data::Dataset;

mod common;

use common::{arg, cgp, differing, files, killed_after, lcg};

fn scratch(name: &str) -> PathBuf {
    common::scratch("collect", name)
}

fn collect(task: &str, episodes: &str, out: &Path, workers: &str, extra: &[&str]) -> String {
    let out_s = out.to_str().expect("utf-8 path");
    let mut args = vec![
        "collect",
        "--task",
        task,
        "--episodes",
        episodes,
        "--out",
        out_s,
        "--workers",
        workers,
        "--quiet",
    ];
    args.extend_from_slice(extra);
    let (ok, text) = cgp(&args);
    assert!(ok, "collect failed:\n{text}");
    text
}

#[test]
fn one_and_two_workers_write_byte_identical_datasets() {
    let dir = scratch("workers");
    let (one, two) = (dir.join("w1"), dir.join("w2"));
    collect("box-flip", "3", &one, "1", &["--seed", "11"]);
    collect("box-flip", "3", &two, "2", &["--seed", "11"]);
    let (a, b) = (files(&one), files(&two));
    assert!(
        a.len() > 10,
        "a dataset has its arrays and chunks: {:?}",
        a.keys()
    );
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    for (path, bytes) in &a {
        assert!(
            bytes == &b[path],
            "{} differs between 1 and 2 workers",
            path.display()
        );
    }
    let ds = Dataset::open(&one).expect("opens");
    assert_eq!(ds.num_episodes(), 3);
    ds.require(&[
        "state",
        "target",
        "tactile",
        "agentview_image",
        "wristview_image",
        "time",
        "contact_force_n",
    ])
    .expect("keys");
    // the contact account: hand–object sensed / unsensed / bare, the surroundings', N, and
    // its summary in `cgp info`
    assert_eq!(
        ds.array_info("contact_force_n").expect("account").shape[1..],
        [4]
    );
    let info = common::cgp_json(&["info", "--data", arg(&one), "--json"]);
    let c = &info["contact"];
    assert_eq!(
        c["columns"],
        serde_json::json!(["sensed_n", "unsensed_n", "bare_n", "surroundings_n"])
    );
    let share = c["surroundings_fraction"]
        .as_f64()
        .expect("surroundings share");
    assert!((0.0..=1.0).contains(&share), "{c}");
    for key in ["steps_in_contact", "steps_sensed"] {
        let v = c[key].as_f64().expect("a share");
        assert!((0.0..=1.0).contains(&v), "{key}: {v}");
    }
    assert!(
        c["steps_sensed"].as_f64() <= c["steps_in_contact"].as_f64(),
        "{c}"
    );
    assert_eq!(
        ds.array_info("tactile").expect("tactile").shape[1..],
        [748, 3]
    );
    let attrs = ds.attrs();
    for key in [
        "task",
        "robot",
        "seed",
        "control",
        "rates",
        "task_config",
        "cgp_version",
        "collection",
        "contact_force_layout",
    ] {
        assert!(
            attrs.contains_key(key),
            "attribute {key} missing: {attrs:?}"
        );
    }
    // A replay of a stored episode.
    let rrd = dir.join("ep1.rrd");
    let (ok, text) = cgp(&[
        "replay",
        "--data",
        one.to_str().expect("utf-8"),
        "--episode",
        "1",
        "--rrd",
        rrd.to_str().expect("utf-8"),
    ]);
    assert!(ok, "{text}");
    assert!(
        std::fs::metadata(&rrd).expect("written").len() > 10_000,
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_resumed_collection_equals_an_uninterrupted_one() {
    let dir = scratch("resume");
    let (whole, parts) = (dir.join("whole"), dir.join("parts"));
    collect("egg", "3", &whole, "2", &[]);
    collect("egg", "2", &parts, "2", &[]);
    let (ok, text) = cgp(&[
        "collect",
        "--task",
        "egg",
        "--episodes",
        "3",
        "--out",
        parts.to_str().expect("utf-8"),
        "--quiet",
    ]);
    assert!(
        !ok && text.contains("already exists") && text.contains("--resume"),
        "{text}"
    );
    collect("egg", "3", &parts, "1", &["--resume"]);
    let (a, b) = (
        Dataset::open(&whole).expect("opens"),
        Dataset::open(&parts).expect("opens"),
    );
    assert_eq!(a.episode_ends(), b.episode_ends());
    for k in 0..3 {
        assert_eq!(
            a.read_episode(k).expect("reads"),
            b.read_episode(k).expect("reads"),
            "episode {k}"
        );
    }
    let (ok, text) = cgp(&[
        "collect",
        "--task",
        "box-flip",
        "--episodes",
        "4",
        "--out",
        parts.to_str().expect("utf-8"),
        "--resume",
        "--quiet",
    ]);
    assert!(!ok && text.contains("task = \"egg\""), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `kill -9` of the real binary at seeded random instants, each followed by `--resume`
/// (the first run of a trial passes `--resume` too, on a missing folder, as a requeued job
/// would): after every trial the finished dataset is byte-identical to an uninterrupted
/// one. A kill that lands after rows were appended but before `episode_ends` committed
/// them used to make `--resume` refuse the dataset as corrupt.
#[test]
fn a_killed_collection_resumes_to_the_uninterrupted_dataset_byte_for_byte() {
    let dir = scratch("kill");
    let whole = dir.join("whole");
    let started = Instant::now();
    collect("box-flip", "4", &whole, "2", &["--seed", "5"]);
    // kill instants scaled by the time a whole run takes here (under whatever load)
    let whole_ms = started.elapsed().as_millis() as u64;
    let want = files(&whole);
    let mut state = 11u64;
    let (mut kills, mut trial) = (0, 0);
    while kills < 21 {
        let out = dir.join(format!("trial{trial}"));
        for _ in 0..3 {
            let mut command = Command::new(env!("CARGO_BIN_EXE_cgp"));
            command
                .args([
                    "collect",
                    "--task",
                    "box-flip",
                    "--episodes",
                    "4",
                    "--seed",
                    "5",
                ])
                .args(["--workers", "2", "--quiet", "--resume", "--out"])
                .arg(&out);
            let wait = Duration::from_millis(lcg(&mut state) % whole_ms.max(1));
            if !killed_after(&mut command, wait) {
                break;
            }
            kills += 1;
        }
        let text = collect("box-flip", "4", &out, "2", &["--seed", "5", "--resume"]);
        let got = files(&out);
        let differ = differing(&want, &got);
        assert!(
            differ.is_empty(),
            "trial {trial} after {kills} kills: {differ:?} differ\n{text}"
        );
        let _ = std::fs::remove_dir_all(&out);
        trial += 1;
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_input_is_refused_by_name() {
    let dir = scratch("bad");
    let out = dir.join("x");
    let out_s = out.to_str().expect("utf-8");
    let (ok, text) = cgp(&[
        "collect",
        "--task",
        "box-flop",
        "--episodes",
        "1",
        "--out",
        out_s,
    ]);
    assert!(
        !ok && text.contains("box-flop") && text.contains("egg") && text.contains("box-flip"),
        "{text}"
    );
    let (ok, text) = cgp(&[
        "collect",
        "--task",
        "egg",
        "--episodes",
        "0",
        "--out",
        out_s,
    ]);
    assert!(!ok && text.contains("--episodes"), "{text}");
    for tail in ["-1", "NaN", "61"] {
        let (ok, text) = cgp(&[
            "collect",
            "--task",
            "egg",
            "--episodes",
            "1",
            "--out",
            out_s,
            "--tail-secs",
            tail,
        ]);
        assert!(
            !ok && text.contains("--tail-secs") && !text.contains("panicked"),
            "{text}"
        );
    }
    let (ok, text) = cgp(&[
        "collect",
        "--task",
        "egg",
        "--episodes",
        "1",
        "--out",
        "/proc/cgp-not-writable/x",
    ]);
    assert!(!ok && text.contains("/proc/cgp-not-writable/x"), "{text}");
    let (ok, text) = cgp(&[
        "replay",
        "--data",
        out_s,
        "--episode",
        "0",
        "--rrd",
        dir.join("r.rrd").to_str().expect("utf-8"),
    ]);
    assert!(!ok && text.contains(out_s), "{text}");
    assert!(!out.exists(), "nothing is created on refused input");
    let (ok, text) = cgp(&["tasks", "--json"]);
    assert!(ok, "{text}");
    let tasks: serde_json::Value = serde_json::from_str(&text).expect("json");
    let names: Vec<&str> = tasks
        .as_array()
        .expect("list")
        .iter()
        .filter_map(|t| t["name"].as_str())
        .collect();
    assert!(
        names.contains(&"box-flip") && names.contains(&"egg"),
        "{names:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A collection that gave up at `--max-attempts` and is resumed with a higher limit ends
/// as the run given that limit from the start: its failed attempts after the last demo are
/// not run, nor counted, twice. (Seed 0: attempt 13 of box-flip times out.)
#[test]
fn a_collection_that_gave_up_resumes_without_counting_its_failures_twice() {
    let dir = scratch("gave-up");
    let small = [
        "--camera-height",
        "24",
        "--camera-width",
        "32",
        "--seed",
        "0",
    ];
    let straight = dir.join("straight");
    let mut extra = small.to_vec();
    extra.extend(["--max-attempts", "15"]);
    collect("box-flip", "14", &straight, "2", &extra);
    let resumed = dir.join("resumed");
    let mut first = small.to_vec();
    first.extend(["--max-attempts", "14", "--out", arg(&resumed)]);
    let mut args = vec![
        "collect",
        "--task",
        "box-flip",
        "--episodes",
        "14",
        "--quiet",
    ];
    args.extend(first);
    let (ok, text) = cgp(&args);
    assert!(!ok && text.contains("raise --max-attempts"), "{text}");
    let mut again = small.to_vec();
    again.extend(["--max-attempts", "15", "--resume"]);
    let text = collect("box-flip", "14", &resumed, "2", &again);
    let ds = Dataset::open(&resumed).expect("opens");
    let report = &ds.attrs()["collection"];
    assert_eq!(report["attempts"], 15, "{report}\n{text}");
    assert_eq!(report["failure_kinds"]["timeout"], 1, "{report}");
    let (want, got) = (files(&straight), files(&resumed));
    let differ = differing(&want, &got);
    assert!(differ.is_empty(), "{differ:?} differ from the straight run");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The state's quaternion keeps one sign along every demo: consecutive quaternions agree
/// (q_t · q_t+1 > 0) and all lie on the hemisphere of the reference the dataset records.
#[test]
fn the_state_quaternion_stays_on_one_hemisphere_along_box_flip_demos() {
    let dir = std::env::temp_dir().join(format!("cgp-quat-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let data = dir.join("box-flip");
    common::collect_tiny("box-flip", 4, &data);
    let ds = Dataset::open(&data).expect("opens");
    let reference: Vec<f32> = ds.attrs()["state_quat_reference_wxyz"]
        .as_array()
        .expect("the reference is recorded")
        .iter()
        .map(|v| v.as_f64().expect("number") as f32)
        .collect();
    assert_eq!(reference.len(), 4);
    let sd = ds.array_info(cgp_data::STATE).expect("state").shape[1];
    let layout = cgp_env::spaces::Layout::state(sd - cgp_env::spaces::Layout::state(0).dim());
    let quat = layout.slice_of(cgp_env::spaces::names::EE_QUAT);
    let dot = |a: &[f32], b: &[f32]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f32>();
    for k in 0..ds.num_episodes() {
        let ep = ds.read_episode(k).expect("episode");
        let cgp_data::ArrayData::F32(x) = &ep.data[cgp_data::STATE] else {
            panic!("state is float32");
        };
        let q: Vec<&[f32]> = x.chunks(sd).map(|row| &row[quat.clone()]).collect();
        for (t, pair) in q.windows(2).enumerate() {
            assert!(
                dot(pair[0], pair[1]) > 0.5,
                "episode {k}, step {t}: {pair:?}"
            );
        }
        for (t, qt) in q.iter().enumerate() {
            assert!(dot(qt, &reference) > 0.0, "episode {k}, step {t}: {qt:?}");
            let n = dot(qt, qt).sqrt();
            assert!((n - 1.0).abs() < 1e-5, "episode {k}, step {t}: norm {n}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
