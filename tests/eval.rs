//! End-to-end tests of `cgp eval` and `cgp merge` on the real binary, with briefly trained
//! CGP and DP-VT runs on two scripted box-flip demos (24 × 32 cameras): the records are
//! byte-identical for any worker count, batch and shard split, a killed eval resumes
//! without losing or duplicating an episode, forced faults end one episode each, the
//! paper's last-K protocol averages per checkpoint, bad input is refused by name, and the
//! pairing of predictions with observations follows `Plan`'s indexing (checked with an
//! oracle that replays a scripted demonstration).
//!
//! The policies are trained for seconds, so they do not solve the task: these are tests
//! of the machinery, not of the policies.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::time::Duration;

use cgp::eval::record::{EvalRecord, Shard};
use cgp::eval::{self, CheckpointChoice, EvalConfig, Faults, Observer, Planner};
use cgp_env::control::Target;
use cgp_env::observation::{CameraConfig, ObservationHistory, Tactile};
use cgp_policy::policy::{Plan, PlanOptions, PlanSeed, PolicyError};
use cgp_tasks::{Status, TaskEnv, TaskEnvOptions, eval_episode_seed};

mod common;

use common::{arg, cgp};

struct Runs {
    cgp: PathBuf,
    dp_vt: PathBuf,
}

/// Two box-flip demos and two briefly trained runs, made once per test binary.
fn runs() -> &'static Runs {
    static RUNS: OnceLock<Runs> = OnceLock::new();
    RUNS.get_or_init(|| {
        let dir = common::scratch("eval", "runs");
        let data = dir.join("box-flip");
        common::collect_tiny("box-flip", 2, &data);
        let profile = common::tiny_profile(&dir, |t| {
            t.replace("vae_steps = 150", "vae_steps = 30")
                .replace("mapping_steps = 150", "mapping_steps = 30")
                .replace("diffusion_steps = 400", "diffusion_steps = 40")
                .replace("checkpoint_every = 100", "checkpoint_every = 10")
                .replace("checkpoint_keep = 5", "checkpoint_keep = 4")
        });
        let train = |method: &str| {
            let out = dir.join(method);
            let (ok, text) = cgp(&[
                "train",
                "--method",
                method,
                "--data",
                arg(&data),
                "--out",
                arg(&out),
                "--profile",
                arg(&profile),
                "--quiet",
            ]);
            assert!(ok, "{method}: {text}");
            out
        };
        let (cgp, dp_vt) = (train("cgp"), train("dp-vt"));
        Runs { cgp, dp_vt }
    })
}

fn eval(run: &Path, out: &Path, extra: &[&str]) -> (bool, String) {
    let mut args = vec![
        "eval",
        "--run",
        arg(run),
        "--task",
        "box-flip",
        "--out",
        arg(out),
        "--quiet",
    ];
    args.extend_from_slice(extra);
    cgp(&args)
}

fn read(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// `--action-steps` replans after that many targets, is recorded in the protocol, and a
/// value that does not fit the horizon is refused by name.
#[test]
fn action_steps_replan_sooner_and_are_recorded() {
    let r = runs();
    let dir = common::scratch("eval", "action-steps");
    let mut replans = Vec::new();
    for t_a in [8, 2] {
        let out = dir.join(format!("t{t_a}"));
        let t = t_a.to_string();
        let (ok, text) = eval(&r.dp_vt, &out, &["--episodes", "1", "--action-steps", &t]);
        assert!(ok, "{text}");
        let rec = &records(&out)[0];
        assert_eq!(rec.replans, rec.steps.div_ceil(t_a), "{t_a}: {rec:?}");
        replans.push(rec.replans);
        let s: serde_json::Value =
            serde_json::from_slice(&read(&out.join("summary.json"))).expect("json");
        assert_eq!(s["eval"]["protocol"]["n_action_steps"], t_a, "{s}");
    }
    assert!(replans[1] > replans[0], "{replans:?}");
    for bad in ["0", "16"] {
        let (ok, text) = eval(
            &r.dp_vt,
            &dir.join(format!("bad{bad}")),
            &["--action-steps", bad],
        );
        assert!(
            !ok && text.contains(&format!("--action-steps {bad}")),
            "{text}"
        );
        assert!(!text.contains("panicked"), "{text}");
    }
}

fn records(dir: &Path) -> Vec<EvalRecord> {
    String::from_utf8(read(&dir.join("episodes.jsonl")))
        .expect("utf-8")
        .lines()
        .map(|l| serde_json::from_str(l).expect("a record"))
        .collect()
}

#[test]
fn evals_are_byte_identical_for_any_worker_count_batch_thread_count_and_shard_split() {
    let r = runs();
    let dir = common::scratch("eval", "determinism");
    for (name, run) in [("cgp", &r.cgp), ("dp-vt", &r.dp_vt)] {
        let single = dir.join(format!("{name}-w1"));
        let (ok, text) = eval(
            run,
            &single,
            &[
                "--episodes",
                "4",
                "--workers",
                "1",
                "--envs-per-worker",
                "1",
                "--threads",
                "1",
            ],
        );
        assert!(ok, "{text}");
        let want = read(&single.join("episodes.jsonl"));
        assert_eq!(records(&single).len(), 4);
        for (label, extra) in [
            (
                "w2e2t2",
                vec!["--workers", "2", "--envs-per-worker", "2", "--threads", "2"],
            ),
            (
                "w1e3t3",
                vec!["--workers", "1", "--envs-per-worker", "3", "--threads", "3"],
            ),
        ] {
            let out = dir.join(format!("{name}-{label}"));
            let mut args = vec!["--episodes", "4"];
            args.extend(extra);
            let (ok, text) = eval(run, &out, &args);
            assert!(ok, "{text}");
            assert_eq!(read(&out.join("episodes.jsonl")), want, "{name} {label}");
            assert_eq!(
                read(&out.join("summary.json")),
                read(&single.join("summary.json"))
            );
        }
        let shards: Vec<PathBuf> = (0..3).map(|i| dir.join(format!("{name}-s{i}"))).collect();
        for (i, out) in shards.iter().enumerate() {
            let shard = format!("{i}/3");
            let (ok, text) = eval(run, out, &["--episodes", "4", "--shard", &shard]);
            assert!(ok, "{text}");
        }
        let merged = dir.join(format!("{name}-merged"));
        let mut args = vec!["merge"];
        args.extend(shards.iter().map(|p| arg(p)));
        args.extend(["--out", arg(&merged)]);
        let (ok, text) = cgp(&args);
        assert!(ok, "{text}");
        assert_eq!(
            read(&merged.join("episodes.jsonl")),
            want,
            "{name}: merged shards"
        );
        assert_eq!(
            read(&merged.join("summary.json")),
            read(&single.join("summary.json"))
        );
        // a shard left out, or given twice, is named
        let (ok, text) = cgp(&[
            "merge",
            arg(&shards[0]),
            arg(&shards[0]),
            "--out",
            arg(&dir.join("x")),
        ]);
        assert!(!ok && text.contains("given twice"), "{text}");
        let (ok, text) = cgp(&[
            "merge",
            arg(&shards[0]),
            arg(&shards[2]),
            "--out",
            arg(&dir.join("y")),
        ]);
        assert!(!ok && text.contains("shard 1/3 is missing"), "{text}");
    }
}

#[test]
fn a_killed_eval_resumes_without_losing_or_duplicating_an_episode() {
    let r = runs();
    let dir = common::scratch("eval", "kill");
    let straight = dir.join("straight");
    let started = std::time::Instant::now();
    let (ok, text) = eval(
        &r.cgp,
        &straight,
        &[
            "--episodes",
            "8",
            "--workers",
            "2",
            "--envs-per-worker",
            "1",
        ],
    );
    assert!(ok, "{text}");
    // kill instants scaled by the time a whole run takes here (under whatever load)
    let whole_ms = started.elapsed().as_millis() as u64;
    let mut state = 7u64;
    let (mut kills, mut partial, mut trial) = (0, 0, 0);
    // Trials until at least 20 kills have landed, each finished by a last `--resume` and
    // compared with the straight run.
    while kills < 20 {
        let killed = dir.join(format!("killed{trial}"));
        let lines = || {
            std::fs::read_to_string(killed.join("episodes.jsonl")).map_or(0, |t| t.lines().count())
        };
        for attempt in 0..30 {
            let before = lines();
            let mut child = Command::new(env!("CARGO_BIN_EXE_cgp"))
                .args([
                    "eval",
                    "--run",
                    arg(&r.cgp),
                    "--task",
                    "box-flip",
                    "--out",
                    arg(&killed),
                    "--episodes",
                    "8",
                    "--workers",
                    "2",
                    "--envs-per-worker",
                    "1",
                    "--quiet",
                    "--resume",
                ])
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .expect("cgp runs");
            // the first kill lands during start-up; the others at a random instant after
            // the run has committed something new (so every kill can find work in flight)
            if attempt > 0 {
                while lines() == before && child.try_wait().expect("status").is_none() {
                    std::thread::sleep(Duration::from_millis(10));
                }
            }
            std::thread::sleep(Duration::from_millis(
                common::lcg(&mut state) % (whole_ms / 8).max(1),
            ));
            if child.try_wait().expect("status").is_some() {
                break;
            }
            child.kill().expect("killed"); // SIGKILL
            child.wait().expect("reaped");
            kills += 1;
            let n = lines();
            partial += usize::from(n > 0 && n < 8);
        }
        let (ok, text) = eval(
            &r.cgp,
            &killed,
            &[
                "--episodes",
                "8",
                "--workers",
                "2",
                "--envs-per-worker",
                "1",
                "--resume",
            ],
        );
        assert!(ok, "trial {trial}: {text}");
        assert_eq!(
            read(&killed.join("episodes.jsonl")),
            read(&straight.join("episodes.jsonl")),
            "trial {trial} after {kills} kills"
        );
        assert_eq!(
            read(&killed.join("summary.json")),
            read(&straight.join("summary.json")),
            "trial {trial} after {kills} kills"
        );
        trial += 1;
    }
    eprintln!("{kills} kills of the binary, {partial} of them with a partial episodes.jsonl");
    assert!(partial >= 1, "{kills} kills, {partial} with a partial file");
    // a torn last line (a kill inside a write) is dropped on resume, not misread
    let torn = dir.join("torn");
    std::fs::create_dir_all(&torn).expect("dir");
    for f in ["eval.json", "episodes.jsonl"] {
        std::fs::copy(straight.join(f), torn.join(f)).expect("copied");
    }
    let text = std::fs::read_to_string(torn.join("episodes.jsonl")).expect("text");
    let cut = text.len() - text.lines().last().expect("a line").len() / 2 - 1;
    std::fs::write(torn.join("episodes.jsonl"), &text[..cut]).expect("torn");
    let (ok, out) = eval(&r.cgp, &torn, &["--episodes", "8", "--resume"]);
    assert!(ok, "{out}");
    assert_eq!(
        read(&torn.join("episodes.jsonl")),
        read(&straight.join("episodes.jsonl"))
    );
}

#[test]
fn forced_faults_end_one_episode_each_and_the_run_goes_on() {
    let r = runs();
    let dir = common::scratch("eval", "faults");
    let clean = dir.join("clean");
    let (ok, text) = eval(&r.cgp, &clean, &["--episodes", "4"]);
    assert!(ok, "{text}");
    let faulty = dir.join("faulty");
    // a divergence before step 3 of job 1, a NaN state in the observation job 2 replans from at step 8
    let (ok, text) = eval(
        &r.cgp,
        &faulty,
        &[
            "--episodes",
            "4",
            "--fault-diverge",
            "1:3",
            "--fault-nan",
            "2:8",
        ],
    );
    assert!(ok, "the run goes on: {text}");
    let (a, b) = (records(&clean), records(&faulty));
    assert_eq!(b.len(), 4);
    let kind = |r: &EvalRecord| r.failure.as_ref().map(|f| f.kind.clone());
    assert_eq!(
        kind(&b[1]).as_deref(),
        Some("sim-diverged"),
        "{:?}",
        b[1].failure
    );
    assert_eq!(b[1].steps, 3);
    assert_eq!(
        kind(&b[2]).as_deref(),
        Some("policy-nan"),
        "{:?}",
        b[2].failure
    );
    assert_eq!(b[2].steps, 8);
    assert!(!b[1].success && !b[2].success);
    assert_eq!(
        (&a[0], &a[3]),
        (&b[0], &b[3]),
        "the other episodes are untouched"
    );
    let summary: serde_json::Value =
        serde_json::from_slice(&read(&faulty.join("summary.json"))).expect("json");
    assert_eq!(summary["failures"]["sim-diverged"], 1);
    assert_eq!(summary["failures"]["policy-nan"], 1);
    assert!(
        summary["grounding"]["state_pos_err_m"]["mean"]
            .as_f64()
            .expect("finite")
            .is_finite()
    );
}

#[test]
fn the_last_k_checkpoints_are_averaged_per_checkpoint_on_the_same_seeds() {
    let r = runs();
    let out = common::scratch("eval", "last").join("e");
    let (ok, text) = eval(&r.dp_vt, &out, &["--last", "3", "--episodes", "2"]);
    assert!(ok, "{text}");
    let recs = records(&out);
    assert_eq!(recs.len(), 6);
    let names: Vec<&str> = recs.iter().map(|r| r.checkpoint.as_str()).collect();
    assert_eq!(
        names,
        [
            "step_000000020",
            "step_000000020",
            "step_000000030",
            "step_000000030",
            "step_000000040",
            "step_000000040"
        ]
    );
    for c in 0..3 {
        assert_eq!(
            (recs[2 * c].seed, recs[2 * c + 1].seed),
            (recs[0].seed, recs[1].seed)
        );
    }
    let s: serde_json::Value =
        serde_json::from_slice(&read(&out.join("summary.json"))).expect("json");
    let per = s["per_checkpoint"].as_array().expect("per checkpoint");
    assert_eq!(per.len(), 3);
    let mean = per
        .iter()
        .map(|c| c["rate"].as_f64().expect("rate"))
        .sum::<f64>()
        / 3.0;
    assert!((s["mean_over_checkpoints"].as_f64().expect("mean") - mean).abs() < 1e-12);
    // the evaluation seeds are not the demos'
    let origin: serde_json::Value =
        serde_json::from_slice(&read(&r.dp_vt.join("dataset.json"))).expect("json");
    let demos: Vec<u64> = origin["episode_seeds"]
        .as_array()
        .expect("seeds")
        .iter()
        .map(|v| v.as_u64().expect("u64"))
        .collect();
    assert_eq!(demos.len(), 2);
    assert!(recs.iter().all(|r| !demos.contains(&r.seed)));
}

#[test]
fn bad_input_is_refused_by_name() {
    let r = runs();
    let dir = common::scratch("eval", "bad");
    let refused = |run: &Path, extra: &[&str], needle: &str| {
        let out = dir.join(format!("o{}", needle.len()));
        let (ok, text) = eval(run, &out, extra);
        assert!(!ok && text.contains(needle), "expected {needle:?}:\n{text}");
        assert!(!text.contains("panicked"), "{text}");
        assert_eq!(text.trim().lines().count(), 1, "one line: {text}");
    };
    // a run folder without a checkpoint
    let empty = dir.join("empty-run");
    std::fs::create_dir_all(empty.join("checkpoints")).expect("dir");
    std::fs::copy(r.cgp.join("config.json"), empty.join("config.json")).expect("config");
    refused(&empty, &[], "no checkpoint");
    // a task of another robot / modality
    let (ok, text) = cgp(&[
        "eval",
        "--run",
        arg(&r.cgp),
        "--task",
        "jar-open",
        "--quiet",
    ]);
    assert!(
        !ok && text.contains("jar-open") && text.contains("panda_allegro"),
        "{text}"
    );
    refused(&r.cgp, &["--shard", "2/2"], "--shard 2/2");
    refused(&r.cgp, &["--episodes", "0"], "--episodes");
    refused(&r.cgp, &["--threads", "0"], "--threads 0");
    refused(&r.cgp, &["--last", "9"], "--last 9");
    // a checkpoint of another method
    let other = r.dp_vt.join("checkpoints").join("step_000000040");
    refused(&r.cgp, &["--checkpoint", arg(&other)], "method");
    // an --out that holds another eval
    let out = dir.join("taken");
    let (ok, text) = eval(&r.cgp, &out, &["--episodes", "1"]);
    assert!(ok, "{text}");
    let (ok, text) = eval(&r.cgp, &out, &["--episodes", "1"]);
    assert!(!ok && text.contains("--resume"), "{text}");
    let (ok, text) = eval(&r.cgp, &out, &["--episodes", "2", "--resume"]);
    assert!(!ok && text.contains("episodes: 1 vs 2"), "{text}");
}

#[test]
fn a_recording_is_written_for_the_first_episodes() {
    let r = runs();
    let dir = common::scratch("eval", "rrd");
    let rrd = dir.join("eval.rrd");
    let (ok, text) = eval(
        &r.cgp,
        &dir.join("e"),
        &[
            "--episodes",
            "2",
            "--rrd",
            arg(&rrd),
            "--record",
            "1",
            "--video",
            "2",
        ],
    );
    assert!(ok, "{text}");
    assert!(text.contains("recording:"), "{text}");
    let size = std::fs::metadata(&rrd).expect("rrd written").len();
    assert!(size > 100_000, "{size} bytes");
    // --video 2: both episodes as GIFs, though the recording holds one
    for k in 0..2 {
        let gif = read(&dir.join("e").join("video").join(format!("episode_{k}.gif")));
        assert_eq!(&gif[..6], b"GIF89a", "episode {k}");
        assert!(gif.len() > 5_000, "episode {k}: {} bytes", gif.len());
    }
}

/// One scripted demonstration, replayed: per step its state, tactile and applied target.
struct Demo {
    states: Vec<Vec<f32>>,
    tactile: Vec<Vec<f32>>,
    actions: Vec<Vec<f64>>,
}

fn demonstrate(seed: u64) -> Demo {
    let mut env = TaskEnv::new(
        "box-flip",
        &TaskEnvOptions {
            camera: Some(CameraConfig {
                height: 24,
                width: 32,
            }),
            control: None,
        },
    )
    .expect("env");
    env.reset(seed).expect("reset");
    let mut demo = env.demonstrator(seed);
    let layout = env.env().target_layout().clone();
    let (mut states, mut tactile, mut actions) = (vec![], vec![], vec![]);
    loop {
        let obs = env.observe().expect("observe");
        states.push(obs.state.iter().map(|&v| v as f32).collect());
        let Tactile::Array(u) = obs.tactile else {
            panic!("DG-5F")
        };
        tactile.push(u);
        if *env.status() != Status::Running {
            break;
        }
        // the rollout applies Target::from_action(a), so the demo does too
        let a = demo.act(env.env(), env.policy_steps()).to_action();
        env.step(Target::from_action(&layout, &a).expect("valid"))
            .expect("steps");
        actions.push(a);
    }
    Demo {
        states,
        tactile,
        actions,
    }
}

/// Plays demonstrations back as plans: the targets from step t = 8 · replan on, and as
/// predictions row k the demo's observation at step t + k + `shift`.
struct Oracle {
    demos: Vec<(u64, Demo)>,
    shift: usize,
}

impl Planner for Oracle {
    fn act_batch(
        &mut self,
        _histories: &[&ObservationHistory],
        seeds: &[PlanSeed],
        _options: PlanOptions,
    ) -> Vec<Result<Plan, PolicyError>> {
        seeds
            .iter()
            .map(|s| {
                let demo = &self
                    .demos
                    .iter()
                    .find(|(seed, _)| *seed == s.episode_seed)
                    .expect("a demo")
                    .1;
                let t = 8 * s.replan as usize;
                let at =
                    |v: &Vec<Vec<f32>>, k: usize| v[(t + k + self.shift).min(v.len() - 1)].clone();
                Ok(Plan {
                    targets: (0..8)
                        .map(|j| demo.actions[(t + j).min(demo.actions.len() - 1)].clone())
                        .collect(),
                    predicted_states: (0..=8).map(|k| at(&demo.states, k)).collect(),
                    predicted_tactile: (0..=8).map(|k| at(&demo.tactile, k)).collect(),
                    ..Plan::default()
                })
            })
            .collect()
    }

    fn encode_tactile(&self, _frames: &[Tactile]) -> Result<Option<Vec<Vec<f32>>>, PolicyError> {
        Ok(None)
    }
}

struct Quiet;
impl Observer for Quiet {}

/// Pins the pairing of predictions with observations: with an oracle whose row k is the
/// observation after k targets, every prediction error is exactly zero (and the rollout
/// succeeds like the demonstration it replays); with rows one step late, they are not.
#[test]
fn predictions_are_paired_with_the_observation_after_k_targets() {
    let r = runs();
    let dir = common::scratch("eval", "pairing");
    let config = EvalConfig {
        run_dir: r.cgp.clone(),
        starts: cgp::eval::Starts::HeldOut,
        checkpoints: CheckpointChoice::Latest,
        task: "box-flip".into(),
        episodes: 2,
        seed: Some(3),
        shard: Shard::ALL,
        workers: 2,
        envs_per_worker: 1,
        policy_threads: 1,
        record: 0,
        action_steps: None,
        device: cgp_policy::backend::default_device(),
        faults: Faults::default(),
    };
    let prepared = eval::prepare(config).expect("prepared");
    let seeds: Vec<u64> = (0..2).map(|i| eval_episode_seed(3, i)).collect();
    for shift in [0, 1] {
        let mut load = |_c: usize| -> anyhow::Result<Box<dyn Planner>> {
            Ok(Box::new(Oracle {
                demos: seeds.iter().map(|&s| (s, demonstrate(s))).collect(),
                shift,
            }))
        };
        let out = dir.join(format!("shift{shift}"));
        let done = eval::run_with(&prepared, &out, false, &mut Quiet, &mut load).expect("runs");
        let g = &done.summary.grounding;
        let (pos, tac) = (
            g.state_pos_err_m.expect("states"),
            g.tactile_mae_n.expect("tactile"),
        );
        assert!(pos.n > 40 && tac.n == pos.n, "{pos:?} {tac:?}");
        if shift == 0 {
            assert_eq!(
                done.summary.success.successes, 2,
                "the replayed demos succeed"
            );
            // exact but for the f32 rounding of the stored states (positions ≈ 0.5 m)
            assert!(pos.mean < 1e-6, "row k is o_(t+k): {pos:?}");
            assert_eq!(tac.mean, 0.0, "row k is o_(t+k)");
            assert!(g.state_hand_mae_rad.expect("hand").mean < 1e-6);
        } else {
            // Box-flip touches the box with a few fingertip taxels only (most of the
            // 748 read zero), so a step's change is small in the mean over all of them.
            assert!(
                pos.mean > 1e-4 && tac.mean > 1e-6,
                "one step late: {pos:?} {tac:?}"
            );
        }
    }
}

/// The Allegro's Digit360 path end to end: CGP trains on a Digit360 dataset (its VAE takes
/// the images channels-last), and its eval reports the latent and decoded-image errors.
#[test]
fn a_digit360_cgp_run_trains_and_evaluates() {
    let dir = common::scratch("eval", "digit360");
    let data = dir.join("box-flip-allegro");
    common::collect_tiny("box-flip-allegro", 1, &data);
    let profile = common::tiny_profile(&dir, |t| {
        t.replace(
            "[digit_vae]\nwidths = [16, 32, 64, 128]",
            "[digit_vae]\nwidths = [8, 8, 8, 8]",
        )
        .replace("batch_size = 32", "batch_size = 4")
        .replace("vae_steps = 150", "vae_steps = 10")
        .replace("mapping_steps = 150", "mapping_steps = 10")
        .replace("diffusion_steps = 400", "diffusion_steps = 10")
        .replace("checkpoint_every = 100", "checkpoint_every = 10")
    });
    let run = dir.join("cgp");
    let (ok, text) = cgp(&[
        "train",
        "--method",
        "cgp",
        "--data",
        arg(&data),
        "--out",
        arg(&run),
        "--profile",
        arg(&profile),
        "--quiet",
    ]);
    assert!(ok, "{text}");
    let out = dir.join("eval");
    let rrd = dir.join("e.rrd");
    let (ok, text) = cgp(&[
        "eval",
        "--run",
        arg(&run),
        "--task",
        "box-flip-allegro",
        "--episodes",
        "2",
        "--out",
        arg(&out),
        "--quiet",
        "--rrd",
        arg(&rrd),
        "--record",
        "1",
        "--video",
        "1",
        "--video-format",
        "mp4",
    ]);
    assert!(ok, "{text}");
    let mp4 = read(&out.join("video").join("episode_0.mp4"));
    assert_eq!(&mp4[4..8], b"ftyp", "a Digit360 episode's video, as an MP4");
    assert!(
        !out.join("video").join("episode_1.mp4").exists(),
        "--video 1"
    );
    let s: serde_json::Value =
        serde_json::from_slice(&read(&out.join("summary.json"))).expect("json");
    let g = &s["grounding"];
    for key in ["latent_mae", "image_mae", "state_pos_err_m"] {
        let m = &g[key];
        assert!(m["n"].as_u64().unwrap_or(0) > 10, "{key}: {m}");
        assert!(m["mean"].as_f64().is_some_and(f64::is_finite), "{key}: {m}");
    }
    assert!(g["tactile_mae_n"].is_null(), "no taxels on the Allegro");
    assert!(std::fs::metadata(&rrd).expect("rrd").len() > 10_000);
}

#[test]
fn from_demos_starts_from_the_training_episodes_and_is_reported_apart() {
    let r = runs();
    let dir = common::scratch("eval", "from-demos");
    let origin: serde_json::Value =
        serde_json::from_slice(&read(&r.dp_vt.join("dataset.json"))).expect("json");
    let demos: Vec<u64> = origin["episode_seeds"]
        .as_array()
        .expect("seeds")
        .iter()
        .map(|v| v.as_u64().expect("u64"))
        .collect();
    let config: serde_json::Value =
        serde_json::from_slice(&read(&r.dp_vt.join("config.json"))).expect("json");
    let train = &config["profile"]["train"];
    let val = cgp_policy::train::val_mask(
        demos.len(),
        train["val_ratio"].as_f64().expect("val_ratio"),
        train["seed"].as_u64().expect("seed"),
    );
    let training: Vec<u64> = demos
        .iter()
        .zip(&val)
        .filter(|(_, v)| !**v)
        .map(|(s, _)| *s)
        .collect();
    assert!(!training.is_empty(), "the run trained on no demo");
    // every training demo, on each of two checkpoints, from the demo's own seed
    let starts = dir.join("train-starts");
    let (ok, text) = eval(&r.dp_vt, &starts, &["--from-demos", "--last", "2"]);
    assert!(ok, "{text}");
    let recs = records(&starts);
    let twice: Vec<u64> = training.iter().chain(&training).copied().collect();
    assert_eq!(recs.iter().map(|r| r.seed).collect::<Vec<_>>(), twice);
    // the first N with an explicit count: the same episodes as the first N of all
    let one = dir.join("one");
    let (ok, text) = eval(&r.dp_vt, &one, &["--from-demos", "1", "--last", "2"]);
    assert!(ok, "{text}");
    let ones = records(&one);
    assert_eq!(
        ones.iter().map(|r| r.seed).collect::<Vec<_>>(),
        [training[0], training[0]]
    );
    assert_eq!(ones[0].success, recs[0].success, "the same episode");
    // K noise draws of one start: draw 0 is the single rollout, the others plan other noise
    let draws = dir.join("draws");
    let (ok, text) = eval(
        &r.dp_vt,
        &draws,
        &["--from-demos", "1", "--noise-draws", "3", "--last", "1"],
    );
    assert!(ok, "{text}");
    let d = records(&draws);
    assert_eq!(
        d.iter().map(|r| r.seed).collect::<Vec<_>>(),
        [training[0]; 3]
    );
    assert_eq!(
        d.iter().map(|r| r.noise_draw).collect::<Vec<_>>(),
        [0, 1, 2]
    );
    let same = |a: &EvalRecord, b: &EvalRecord| {
        (a.success, a.steps, &a.task_metrics) == (b.success, b.steps, &b.task_metrics)
    };
    assert!(same(&d[0], &ones[1]), "draw 0 is the rollout without draws");
    for k in [1, 2] {
        assert!(!same(&d[k], &d[0]), "draw {k} planned draw 0's noise");
    }
    // more than the run trained on, zero, and --episodes beside it are refused by name
    let too_many = (training.len() + 1).to_string();
    let too_many_flag = format!("--from-demos {too_many}");
    for (extra, needle) in [
        (
            &["--from-demos", too_many.as_str()][..],
            too_many_flag.as_str(),
        ),
        (&["--from-demos", "0"][..], "--from-demos"),
        (&["--from-demos", "--episodes", "3"][..], "--episodes"),
        (&["--from-demos", "--noise-draws", "0"][..], "--noise-draws"),
        (&["--noise-draws", "2"][..], "--from-demos"),
    ] {
        let (ok, text) = eval(&r.dp_vt, &dir.join("refused"), extra);
        assert!(!ok && text.contains(needle), "{extra:?}: {text}");
        assert!(!text.contains("panicked"), "{text}");
    }
    // a held-out eval (of as many episodes) does not resume into it
    let n = training.len().to_string();
    let (ok, text) = eval(
        &r.dp_vt,
        &starts,
        &["--last", "2", "--episodes", n.as_str(), "--resume"],
    );
    assert!(!ok && text.contains("demo_seeds"), "{text}");
    // compare gives it a row of its own beside the held-out one
    let held = dir.join("held-out");
    let (ok, text) = eval(&r.dp_vt, &held, &["--last", "2", "--episodes", "1"]);
    assert!(ok, "{text}");
    let table = dir.join("compare");
    let (ok, text) = cgp(&[
        "compare",
        "--evals",
        arg(&held),
        arg(&starts),
        "--out",
        arg(&table),
        "--inference-repeats",
        "0",
    ]);
    assert!(ok, "{text}");
    let c: serde_json::Value =
        serde_json::from_slice(&read(&table.join("comparison.json"))).expect("json");
    assert_eq!(
        c["rows"],
        serde_json::json!(["DP-VT", "DP-VT (training starts)"])
    );
    let md = String::from_utf8(read(&table.join("comparison.md"))).expect("utf-8");
    assert!(md.contains("from its training demos"), "{md}");
}
