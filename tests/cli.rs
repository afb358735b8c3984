//! End-to-end tests of the `cgp` binary: `doctor`, `demo`, and the actionable failure
//! when the MuJoCo library is missing.

use std::path::PathBuf;
use std::process::{Command, Output};

fn cgp(args: &[&str]) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_cgp"));
    command.args(args);
    command
}

fn run(command: &mut Command) -> (Output, String, String) {
    let output = command.output().expect("cgp runs");
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    (output, stdout, stderr)
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("cgp-cli-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

#[test]
fn doctor_reports_mujoco_rendering_burn_and_threads() {
    let (output, stdout, stderr) = run(&mut cgp(&["doctor"]));
    assert!(
        output.status.success(),
        "doctor failed:\n{stdout}\n{stderr}"
    );
    assert!(stdout.contains("MuJoCo 3.17.0"), "{stdout}");
    assert!(stdout.contains("offscreen rendering ok"), "{stdout}");
    assert!(stdout.contains("burn flex backend"), "{stdout}");
    assert!(stdout.contains("threads"), "{stdout}");
    assert!(stdout.contains("all checks passed"), "{stdout}");
}

/// `cgp … | head -1`: the reader is gone before the output is written. The process ends
/// quietly (SIGPIPE's default action, status 141 in a shell), never with a panic.
#[test]
fn a_closed_pipe_ends_the_output_quietly() {
    use std::os::unix::process::ExitStatusExt;
    for args in [&["tasks", "--json"][..], &["robots"][..]] {
        let mut child = cgp(args)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("cgp runs");
        drop(child.stdout.take()); // the reader goes away at once
        let output = child.wait_with_output().expect("waits");
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        assert!(
            output.status.success() || output.status.signal() == Some(13),
            "{args:?}: {:?} {stderr}",
            output.status
        );
    }
}

#[test]
fn the_default_thread_count_follows_cgp_threads_and_a_bad_value_is_named() {
    let (output, stdout, _) = run(cgp(&["doctor"]).env("CGP_THREADS", "3"));
    assert!(output.status.success());
    assert!(stdout.contains("3 threads by default"), "{stdout}");
    let (output, stdout, stderr) = run(cgp(&["doctor"]).env("CGP_THREADS", "many"));
    assert!(!output.status.success(), "{stdout}");
    assert!(
        stdout.contains("CGP_THREADS=\"many\""),
        "{stdout}\n{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
    // --threads overrides it, and --threads 0 is refused by value
    let (output, _, stderr) = run(&mut cgp(&[
        "train",
        "--method",
        "dp-vm",
        "--data",
        "/nonexistent",
        "--out",
        "/tmp/x",
        "--threads",
        "0",
    ]));
    assert!(!output.status.success());
    assert!(stderr.contains("--threads 0"), "{stderr}");
}

#[test]
fn a_missing_mujoco_library_says_to_run_setup() {
    let empty = scratch("no-mujoco");
    let (output, stdout, stderr) = run(cgp(&["doctor"]).env("CGP_MUJOCO_DIR", &empty));
    assert_eq!(output.status.code(), Some(3), "{stdout}\n{stderr}");
    assert!(
        stderr.contains("MuJoCo 3.17.0 is not installed"),
        "{stderr}"
    );
    assert!(stderr.contains("scripts/setup.sh"), "{stderr}");
    assert!(
        stderr.contains(&empty.join("lib").display().to_string()),
        "names the path: {stderr}"
    );
    std::fs::remove_dir_all(&empty).ok();
}

#[test]
fn demo_runs_headless_and_writes_a_png() {
    let dir = scratch("demo");
    let png = dir.join("frames").join("demo.png");
    let png_arg = png.display().to_string();
    let (output, stdout, stderr) = run(&mut cgp(&[
        "demo", "--png", &png_arg, "--width", "160", "--height", "120",
    ]));
    assert!(output.status.success(), "{stdout}\n{stderr}");
    assert!(
        stdout.contains("5/5 objects at rest on the table"),
        "{stdout}"
    );
    let bytes = std::fs::read(&png).expect("PNG written");
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn demo_rejects_bad_arguments_by_name() {
    let (output, _, stderr) = run(&mut cgp(&["demo", "--duration-secs=-1"]));
    assert!(!output.status.success());
    assert!(stderr.contains("--duration-secs"), "{stderr}");
    let (output, _, stderr) = run(&mut cgp(&[
        "demo",
        "--width",
        "4000",
        "--png",
        "/tmp/x.png",
    ]));
    assert!(!output.status.success());
    assert!(
        stderr.contains("4000x240") && stderr.contains("offscreen buffer"),
        "{stderr}"
    );
}

#[test]
fn robots_json_reports_the_paper_dimensions() {
    let (output, stdout, stderr) = run(&mut cgp(&["robots", "--json"]));
    assert!(output.status.success(), "{stderr}");
    let robots: serde_json::Value = serde_json::from_str(&stdout).expect("JSON");
    let find = |name: &str| {
        robots
            .as_array()
            .and_then(|a| a.iter().find(|r| r["name"] == name))
            .cloned()
    };
    let ur = find("ur5e_dg5f").expect("ur5e_dg5f listed");
    assert_eq!(
        (
            ur["hand_joints"].as_u64(),
            ur["state_dim"].as_u64(),
            ur["action_dim"].as_u64()
        ),
        (Some(20), Some(27), Some(29))
    );
    assert_eq!(ur["tactile_shape"], serde_json::json!([748, 3]));
    let panda = find("panda_allegro").expect("panda_allegro listed");
    assert_eq!(
        (
            panda["hand_joints"].as_u64(),
            panda["state_dim"].as_u64(),
            panda["action_dim"].as_u64()
        ),
        (Some(16), Some(23), Some(25))
    );
    assert_eq!(panda["tactile_shape"], serde_json::json!([4, 72, 72, 3]));
}

#[test]
fn bench_control_measures_a_ratio_and_rejects_unknown_robots() {
    let (output, stdout, stderr) = run(&mut cgp(&[
        "bench",
        "control",
        "--robot",
        "ur5e_dg5f",
        "--steps",
        "50",
        "--repeats",
        "1",
        "--json",
    ]));
    assert!(output.status.success(), "{stderr}");
    let rows: serde_json::Value = serde_json::from_str(&stdout).expect("JSON");
    let ratio = rows[0]["ratio"].as_f64().expect("ratio");
    assert!(ratio.is_finite() && ratio > 0.0, "{stdout}");
    let (output, _, stderr) = run(&mut cgp(&["bench", "control", "--robot", "ur10"]));
    assert!(!output.status.success());
    assert!(
        stderr.contains("ur10") && stderr.contains("[possible values: ur5e_dg5f, panda_allegro]"),
        "{stderr}"
    );
}

#[test]
fn sensors_json_reports_748_taxels_and_four_digit360s() {
    let (output, stdout, stderr) = run(&mut cgp(&["sensors", "--robot", "ur5e_dg5f", "--json"]));
    assert!(output.status.success(), "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).expect("JSON");
    assert_eq!(v["taxels"].as_u64(), Some(748));
    assert_eq!(v["layout"].as_array().map(Vec::len), Some(748));
    let per_region: u64 = v["regions"]
        .as_array()
        .expect("regions")
        .iter()
        .filter_map(|r| r["taxels"].as_u64())
        .sum();
    assert_eq!(per_region, 748);
    let (output, stdout, stderr) =
        run(&mut cgp(&["sensors", "--robot", "panda_allegro", "--json"]));
    assert!(output.status.success(), "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).expect("JSON");
    let sensors = v["sensors"].as_array().expect("sensors");
    assert_eq!(sensors.len(), 4);
    assert!(
        sensors
            .iter()
            .all(|s| s["height"] == 72 && s["width"] == 72 && s["channels"] == 3)
    );
}

/// The acceptance figures of the sensing audit, read from the binary's JSON.
#[test]
fn sensors_audit_json_meets_the_sensing_contract_on_both_robots() {
    let (output, stdout, stderr) = run(&mut cgp(&[
        "sensors",
        "--robot",
        "ur5e_dg5f",
        "--audit",
        "--json",
    ]));
    assert!(output.status.success(), "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).expect("JSON");
    assert_eq!(v["taxels"].as_u64(), Some(748));
    assert_eq!(
        v["never_lit"].as_array().map(Vec::len),
        Some(0),
        "{}",
        v["never_lit"]
    );
    assert!(v["min_normal_n"].as_f64().expect("min normal") >= 0.0);
    assert!(v["worst_conservation_rel"].as_f64().expect("conservation") <= 1e-9);
    assert!(v["off_skin_presses"].as_u64().expect("presses") > 100);
    // A flat face on every fingertip, from the pad to the pole: 5 fingertips × 6 angles.
    let faces = v["flat_faces"].as_array().expect("flat_faces");
    assert_eq!(faces.len(), 30, "{}", v["flat_faces"]);
    for f in faces {
        let share = f["sensed_fraction"].as_f64().expect("sensed_fraction");
        assert!(share >= 0.8, "{f}");
    }
    let (output, stdout, stderr) = run(&mut cgp(&[
        "sensors",
        "--robot",
        "panda_allegro",
        "--audit",
        "--json",
    ]));
    assert!(output.status.success(), "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).expect("JSON");
    assert!(
        v["worst_mass_depth_rel"].as_f64().expect("mass") <= 0.1,
        "{}",
        v["worst_mass_depth_rel"]
    );
    assert_eq!(v["mesh_imaged"], true);
    assert_eq!(v["flex_imaged"], true);
    // An audit of a sensor the robot lacks is refused by name, not a panic.
    let (output, _, stderr) = run(&mut cgp(&["sensors", "--robot", "nobot", "--audit"]));
    assert!(
        !output.status.success() && stderr.contains("nobot"),
        "{stderr}"
    );
}

#[test]
fn record_press_writes_an_rrd_for_each_robot() {
    let dir = scratch("rrd");
    for robot in ["ur5e_dg5f", "panda_allegro"] {
        let path = dir.join(format!("{robot}.rrd"));
        let path_arg = path.display().to_string();
        let (output, stdout, stderr) = run(&mut cgp(&[
            "record", "press", "--robot", robot, "--out", &path_arg,
        ]));
        assert!(output.status.success(), "{stdout}\n{stderr}");
        let bytes = std::fs::read(&path).expect("rrd written");
        assert!(bytes.len() > 10_000, "{robot}: {} bytes", bytes.len());
        assert_eq!(&bytes[..4], b"RRF2", "{robot}: rerun file magic");
    }
    std::fs::remove_dir_all(&dir).ok();
}
