//! `compare` on hand-made eval folders: the expected table, intervals, order, files, and
//! the refusals.

use std::path::{Path, PathBuf};

use super::*;
use crate::eval::metrics::{EpisodeMetrics, Mean};
use crate::eval::record::{
    CheckpointId, EvalFile, EvalIdentity, EvalRecord, FailureRecord, Protocol, Shard, summarize,
    write_json_atomic,
};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("cgp-compare-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch");
    dir
}

/// An eval of `method` on `task` with `successes[c]` of `episodes` per checkpoint c.
fn eval_dir(
    root: &Path,
    task: &str,
    method: &str,
    episodes: usize,
    successes: &[usize],
    done: Option<usize>,
) -> PathBuf {
    let dir = root.join(format!("{task}-{method}"));
    std::fs::create_dir_all(&dir).expect("dir");
    let checkpoints: Vec<CheckpointId> = (0..successes.len())
        .map(|c| CheckpointId {
            name: format!("step_{:09}", 100 * (c + 1)),
            step: 100 * (c as u64 + 1),
        })
        .collect();
    let file = EvalFile {
        identity: EvalIdentity {
            run: root.join("no-run").display().to_string(),
            method: method.into(),
            label: String::new(),
            profile: "cpu".into(),
            task: task.into(),
            checkpoints: checkpoints.clone(),
            episodes,
            seed: 0,
            demo_seeds: Vec::new(),
            noise_draws: 1,
            protocol: Protocol {
                policy_hz: 5.0,
                horizon: 16,
                n_obs_steps: 2,
                n_action_steps: 8,
                ddim_steps: 8,
                image_size: [90, 160],
                episode_secs: 12.0,
            },
        },
        shard: Shard::ALL,
    };
    let mut records = Vec::new();
    for (c, (ckpt, &k)) in checkpoints.iter().zip(successes).enumerate() {
        for i in 0..episodes {
            let success = i < k;
            records.push(EvalRecord {
                index: (c * episodes + i) as u64,
                checkpoint: ckpt.name.clone(),
                episode: i as u64,
                seed: i as u64,
                noise_draw: 0,
                success,
                failure: (!success).then(|| FailureRecord {
                    kind: if i % 2 == 0 { "toppled" } else { "timeout" }.into(),
                    detail: "made by hand".into(),
                }),
                steps: 60,
                sim_secs: 12.0,
                replans: 8,
                repaired_quaternions: 0,
                task_metrics: serde_json::json!({}),
                grounding: EpisodeMetrics {
                    tactile_mae_n: (method == "cgp").then_some(Mean { mean: 0.02, n: 10 }),
                    ..EpisodeMetrics::default()
                },
            });
        }
    }
    let expected = records.len();
    let records = &records[..done.unwrap_or(expected)];
    let summary = summarize(&file, records, expected);
    write_json_atomic(&dir.join(SUMMARY_JSON), &summary).expect("summary");
    dir
}

#[test]
fn compare_tabulates_hand_made_evals_with_their_wilson_intervals() {
    let root = scratch("table");
    // box-flip: cgp 5 checkpoints x 50 with 30,32,28,35,25 successes (150/250);
    // dp-vm 1 x 20 with 4 (reduced); egg: dp-vt 2 x 10 with 10 and 0
    let evals = vec![
        eval_dir(&root, "box-flip", "dp-vm", 20, &[4], None),
        eval_dir(&root, "egg", "dp-vt", 10, &[10, 0], None),
        eval_dir(&root, "box-flip", "cgp", 50, &[30, 32, 28, 35, 25], None),
    ];
    let c = compare(&evals, &[]).expect("compares");
    assert_eq!(c.tasks, ["box-flip", "egg"], "registry order");
    assert_eq!(
        c.rows,
        ["cgp", "dp-vt", "dp-vm"],
        "table order, only those present"
    );
    let cgp = c.cell("box-flip", "cgp").expect("cell");
    assert_eq!((cgp.successes, cgp.episodes), (150, 250));
    assert!((cgp.rate - 0.6).abs() < 1e-12);
    // Wilson 150/250 at z = 1.96: 0.5383 .. 0.6587
    assert!((cgp.ci95[0] - 0.5383).abs() < 5e-4, "{:?}", cgp.ci95);
    assert!((cgp.ci95[1] - 0.6587).abs() < 5e-4, "{:?}", cgp.ci95);
    assert_eq!(cgp.protocol, "5 × 50");
    assert!(!cgp.reduced);
    assert_eq!(cgp.last_step, 500);
    let vm = c.cell("box-flip", "dp-vm").expect("cell");
    assert!((vm.rate - 0.2).abs() < 1e-12);
    // Wilson 4/20: 0.0807 .. 0.4160
    assert!((vm.ci95[0] - 0.0807).abs() < 5e-4 && (vm.ci95[1] - 0.4160).abs() < 5e-4);
    assert_eq!(vm.protocol, "1 × 20, reduced");
    assert_eq!(vm.failures.values().sum::<u64>(), 16);
    let vt = c.cell("egg", "dp-vt").expect("cell");
    assert!((vt.rate - 0.5).abs() < 1e-12, "mean of 100 % and 0 %");
    assert!(c.cell("egg", "cgp").is_none());

    let md = render::markdown(&c);
    assert!(md.contains("| method | box-flip | egg |"), "{md}");
    assert!(
        md.contains("**60.0 %** [53.8, 65.9]<br>150/250, 5 × 50"),
        "{md}"
    );
    assert!(
        md.contains("**20.0 %** [8.1, 41.6]<br>4/20, 1 × 20, reduced"),
        "{md}"
    );
    assert!(md.contains("(no provenance)"), "{md}");
    assert!(md.contains("<br>cpu profile, step 500<br>"), "{md}");
    assert!(
        md.contains("66.0 %") && md.contains("FEM-simulator"),
        "the paper's table"
    );
    assert!(
        md.contains("| box-flip | cgp | 0.0200 |"),
        "grounding row: {md}"
    );
    let csv = render::csv(&c);
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 4, "{csv}");
    assert!(lines[1].starts_with("box-flip,cgp,0.600000,0.538"), "{csv}");
    assert!(lines[2].starts_with("box-flip,dp-vm,0.200000,"), "{csv}");
    assert!(
        lines[2].contains(",\"1 × 20, reduced\",true,"),
        "quoted: {csv}"
    );

    let out = root.join("out");
    let written = write(&c, &out).expect("written");
    assert_eq!(
        written.len(),
        4,
        "no inference figure without timing: {written:?}"
    );
    let png = std::fs::read(out.join(SUCCESS_PNG)).expect("png");
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let back: Comparison =
        serde_json::from_slice(&std::fs::read(out.join(COMPARISON_JSON)).expect("json"))
            .expect("parses");
    assert_eq!(back, c);
    // the same folders give the same bytes
    let again = root.join("again");
    write(&compare(&evals, &[]).expect("again"), &again).expect("written");
    for name in [COMPARISON_MD, COMPARISON_CSV, COMPARISON_JSON, SUCCESS_PNG] {
        assert_eq!(
            std::fs::read(out.join(name)).expect("a"),
            std::fs::read(again.join(name)).expect("b"),
            "{name}"
        );
    }
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn compare_refuses_unfinished_duplicate_and_foreign_folders_by_name() {
    let root = scratch("refuse");
    let half = eval_dir(&root, "egg", "cgp", 10, &[5, 5], Some(12));
    let err = compare(std::slice::from_ref(&half), &[]).expect_err("incomplete");
    assert!(
        err.to_string().contains("incomplete: 12 of 20") && err.to_string().contains("egg-cgp"),
        "{err}"
    );
    let a = eval_dir(&root, "box-flip", "cgp", 10, &[5], None);
    let b = root.join("copy");
    std::fs::create_dir_all(&b).expect("dir");
    std::fs::copy(a.join(SUMMARY_JSON), b.join(SUMMARY_JSON)).expect("copy");
    let err = compare(&[a.clone(), b], &[]).expect_err("duplicate");
    assert!(
        err.to_string().contains("are both cgp on box-flip"),
        "{err}"
    );
    let err = compare(&[root.join("nothing")], &[]).expect_err("not an eval");
    assert!(err.to_string().contains("nothing"), "{err}");
    assert!(compare(&[], &[]).is_err());
    let err = demonstrator_cell(&root.join("no-dataset")).expect_err("no dataset");
    assert!(err.to_string().contains("no-dataset"), "{err}");
    let _ = std::fs::remove_dir_all(&root);
}

/// Sets the report name of a hand-made eval (what its policy saw).
fn relabel(dir: &Path, label: &str) {
    let path = dir.join(SUMMARY_JSON);
    let mut summary: Summary =
        serde_json::from_str(&std::fs::read_to_string(&path).expect("summary")).expect("json");
    summary.eval.label = label.into();
    write_json_atomic(&path, &summary).expect("summary");
}

#[test]
fn rows_are_named_for_what_the_policy_saw_and_ordered_by_method() {
    let root = scratch("labels");
    let dp_s = eval_dir(&root, "box-flip", "dp-vm", 10, &[4, 6], None);
    relabel(&dp_s, "DP-S");
    let cgp_s = eval_dir(&root, "box-flip", "cgp", 10, &[5], None);
    relabel(&cgp_s, "CGP-S");
    let dp_vm = eval_dir(&root.join("images"), "box-flip", "dp-vm", 10, &[1], None);
    let c = compare(&[dp_s.clone(), dp_vm, cgp_s], &[]).expect("compares");
    assert_eq!(
        c.rows,
        ["CGP-S", "DP-S", "dp-vm"],
        "method order, then name"
    );
    assert_eq!(c.cell("box-flip", "DP-S").expect("cell").method_id, "dp-vm");

    // the learning curve of the DP-S eval: one point per checkpoint, by step
    let curves = crate::plot_success::read_learning_curves(&[dp_s]).expect("reads");
    assert_eq!(curves.len(), 1);
    assert_eq!(curves[0].label, "DP-S");
    let points: Vec<(u64, u64)> = curves[0]
        .points
        .iter()
        .map(|(s, r)| (*s, r.successes))
        .collect();
    assert_eq!(points, [(100, 4), (200, 6)]);
    let png = root.join("curves.png");
    let (w, h) = crate::plot_success::plot_learning_curves(&curves, &png).expect("draws");
    assert!(w > 0 && h > 0 && png.is_file());
    let err = crate::plot_success::read_learning_curves(&[root.join("none")])
        .expect_err("no eval")
        .to_string();
    assert!(err.contains("none"), "{err}");
}

#[test]
fn a_cell_names_a_t_a_other_than_the_papers() {
    assert_eq!(protocol(5, 50, 8), ("5 × 50".to_owned(), false));
    assert_eq!(protocol(5, 50, 4), ("5 × 50, T_a = 4".to_owned(), false));
    assert_eq!(
        protocol(5, 20, 2),
        ("5 × 20, reduced, T_a = 2".to_owned(), true)
    );
}

#[test]
fn a_cell_says_how_many_demos_its_run_trained_on() {
    let root = scratch("demos");
    let held_out = eval_dir(&root, "egg", "dp-vm", 20, &[4], None);
    let before = compare(std::slice::from_ref(&held_out), &[]).expect("compares");
    assert_eq!(before.cell("egg", "dp-vm").expect("cell").demos, None);
    // the training record kept beside the eval (scripts/keep_result.sh)
    std::fs::create_dir_all(held_out.join("train")).expect("dir");
    std::fs::write(
        held_out.join("train").join("dataset.json"),
        r#"{"path":"/tmp/egg300","task":"egg","robot":"ur5e_dg5f","seed":0,"episodes":300,"episode_seeds":[]}"#,
    )
    .expect("dataset.json");
    let c = compare(&[held_out], &[]).expect("compares");
    assert_eq!(c.cell("egg", "dp-vm").expect("cell").demos, Some(300));
    let md = render::markdown(&c);
    assert!(md.contains("cpu profile, 300 demos, step 100"), "{md}");
}

/// An eval made by [`eval_dir`] under `root`, trained (by its kept record) on `demos`.
fn eval_with_demos(root: &Path, successes: usize, demos: usize) -> PathBuf {
    let dir = eval_dir(root, "egg", "dp-vm", 20, &[successes], None);
    std::fs::create_dir_all(dir.join("train")).expect("dir");
    let origin = format!(
        r#"{{"path":"/tmp/egg{demos}","task":"egg","robot":"ur5e_dg5f","seed":0,"episodes":{demos},"episode_seeds":[]}}"#
    );
    std::fs::write(dir.join("train").join("dataset.json"), origin).expect("dataset.json");
    dir
}

#[test]
fn one_method_at_several_demo_counts_gets_a_row_per_count() {
    let root = scratch("demo-sweep");
    let evals = vec![
        eval_with_demos(&root.join("300"), 12, 300),
        eval_with_demos(&root.join("60"), 4, 60),
        eval_with_demos(&root.join("100"), 8, 100),
    ];
    let c = compare(&evals, &[]).expect("compares");
    assert_eq!(
        c.rows,
        ["dp-vm · 60 demos", "dp-vm · 100 demos", "dp-vm · 300 demos"],
        "by count, as a number"
    );
    assert_eq!(
        c.cell("egg", "dp-vm · 100 demos").expect("cell").successes,
        8
    );
    let md = render::markdown(&c);
    assert!(md.contains("| Visuomotor DP (dp-vm), 300 demos |"), "{md}");
    // one count twice is refused, naming both folders and the count
    let again = eval_with_demos(&root.join("100b"), 9, 100);
    let err = compare(&[evals[2].clone(), again], &[])
        .expect_err("two of one count")
        .to_string();
    assert!(
        err.contains("with 100 demos") && err.contains("100b"),
        "{err}"
    );
}
