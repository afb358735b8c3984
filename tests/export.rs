//! `cgp export --format zarr2` writes a copy that zarr 2 reads the way diffusion_policy's
//! `ReplayBuffer` does, equal to the source array for array, and `--format lerobot` one that
//! pyarrow and PyAV read as LeRobot's v3.0 layout (both checked from Python by
//! `scripts/check_export.py`); `cgp info` describes a dataset and `cgp replay --gif` /
//! `--mp4` writes an episode as a video.

mod common;

use common::{arg, cgp, collect_tiny, scratch};

#[test]
fn a_zarr2_export_reads_back_with_zarr_2_equal_to_its_source() {
    let dir = scratch("export", "zarr2");
    let data = dir.join("data");
    collect_tiny("box-flip", 2, &data);
    let out = dir.join("dp");
    // what a killed export left is removed
    let stale = dir.join(".dp.tmp-1");
    std::fs::create_dir_all(stale.join("data")).expect("stale");
    let (ok, text) = cgp(&[
        "export",
        "--data",
        arg(&data),
        "--format",
        "zarr2",
        "--out",
        arg(&out),
        "--json",
    ]);
    assert!(ok, "{text}");
    let summary: serde_json::Value = serde_json::from_str(&text).expect("JSON summary");
    assert_eq!(summary["episodes"], 2, "{text}");
    assert_eq!(summary["keys"]["data/action"], "data/target", "{text}");
    assert_eq!(
        summary["keys"]["data/robot0_eye_in_hand_image"], "data/wristview_image",
        "{text}"
    );
    // what zarr 2 needs to see a group and an array
    assert!(out.join(".zgroup").is_file() && out.join("data/action/.zarray").is_file());
    assert_no_temporary(&dir);
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/check_export.py");
    let check = std::process::Command::new("python3")
        .args([script, "--dataset", arg(&data), "--zarr2", arg(&out)])
        .output()
        .expect("python3 runs");
    let report = format!(
        "{}{}",
        String::from_utf8_lossy(&check.stdout),
        String::from_utf8_lossy(&check.stderr)
    );
    assert!(check.status.success(), "check_export.py failed:\n{report}");
    assert!(
        report.contains("zarr 2.") && report.ends_with("ok\n"),
        "{report}"
    );
    // a second export to the same folder is refused by name, the first left as it was
    let (ok, text) = cgp(&[
        "export",
        "--data",
        arg(&data),
        "--format",
        "zarr2",
        "--out",
        arg(&out),
    ]);
    assert!(
        !ok && text.contains(arg(&out)) && text.contains("already exists"),
        "{text}"
    );
    // a changed chunk is caught: the check can fail
    let tampered = dir.join("tampered");
    common::copy_dir(&out, &tampered);
    let first = tampered.join("data").join("state").join("0.0");
    std::fs::copy(tampered.join("data").join("target").join("0.0"), &first).expect("chunk");
    let check = std::process::Command::new("python3")
        .args([script, "--dataset", arg(&data), "--zarr2", arg(&tampered)])
        .output()
        .expect("python3 runs");
    assert!(
        !check.status.success(),
        "a tampered export must fail the check:\n{}",
        String::from_utf8_lossy(&check.stdout)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Asserts that no export temporary (`.<name>.tmp-<pid>`) is left in `dir`.
fn assert_no_temporary(dir: &std::path::Path) {
    assert!(
        !dir.read_dir().expect("dir").any(|e| e
            .expect("entry")
            .file_name()
            .to_string_lossy()
            .contains(".tmp-")),
        "no temporary left in {}",
        dir.display()
    );
}

/// Runs `scripts/check_export.py` with `args`; whether it passed, and its report.
fn check_export(args: &[&str]) -> (bool, String) {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/check_export.py");
    let check = std::process::Command::new("python3")
        .arg(script)
        .args(args)
        .output()
        .expect("python3 runs");
    let report = format!(
        "{}{}",
        String::from_utf8_lossy(&check.stdout),
        String::from_utf8_lossy(&check.stderr)
    );
    (check.status.success(), report)
}

#[test]
fn a_lerobot_export_reads_back_with_pyarrow_and_pyav_equal_to_its_source() {
    let dir = scratch("export", "lerobot");
    for (task, tactile) in [
        ("box-flip", "observation.tactile"),
        ("jar-open", "observation.images.tactile_3"),
    ] {
        let data = dir.join(task);
        collect_tiny(task, 2, &data);
        let out = dir.join(format!("{task}-lerobot"));
        let summary = common::cgp_json(&[
            "export",
            "--data",
            arg(&data),
            "--format",
            "lerobot",
            "--out",
            arg(&out),
            "--json",
        ]);
        assert_eq!(summary["codebase_version"], "v3.0", "{summary}");
        assert_eq!(summary["episodes"], 2, "{summary}");
        assert_eq!(summary["features"]["action"], "data/target", "{summary}");
        assert!(
            summary["features"][tactile].is_string(),
            "{task}: {summary}"
        );
        for file in [
            "meta/info.json",
            "meta/stats.json",
            "meta/tasks.parquet",
            "meta/episodes/chunk-000/file-000.parquet",
            "data/chunk-000/file-000.parquet",
            "videos/observation.images.agentview/chunk-000/file-000.mp4",
        ] {
            assert!(out.join(file).is_file(), "{task}: {file}");
        }
        let (ok, report) = check_export(&["--dataset", arg(&data), "--lerobot", arg(&out)]);
        assert!(ok && report.ends_with("ok\n"), "{task}:\n{report}");
        assert!(report.contains("h264"), "{report}");
        if task == "jar-open" {
            // the Digit360 frames are PNG images, equal to their source pixel for pixel
            assert!(report.contains("lossless"), "{report}");
            assert!(!out.join("videos/observation.images.tactile_0").exists());
        }
    }
    // the check can fail: one camera's video swapped for the other's
    let out = dir.join("box-flip-lerobot");
    let tampered = dir.join("tampered");
    common::copy_dir(&out, &tampered);
    std::fs::copy(
        out.join("videos/observation.images.wristview/chunk-000/file-000.mp4"),
        tampered.join("videos/observation.images.agentview/chunk-000/file-000.mp4"),
    )
    .expect("swap");
    let (ok, report) = check_export(&[
        "--dataset",
        arg(&dir.join("box-flip")),
        "--lerobot",
        arg(&tampered),
    ]);
    assert!(
        !ok && report.contains("agentview"),
        "a swapped video must fail:\n{report}"
    );
    // an existing --out is refused, a killed export's temporary removed
    std::fs::create_dir_all(dir.join(".again.tmp-1")).expect("stale");
    let (ok, text) = cgp(&[
        "export",
        "--data",
        arg(&dir.join("box-flip")),
        "--format",
        "lerobot",
        "--out",
        arg(&out),
    ]);
    assert!(!ok && text.contains("already exists"), "{text}");
    let again = dir.join("again");
    let (ok, text) = cgp(&[
        "export",
        "--data",
        arg(&dir.join("box-flip")),
        "--format",
        "lerobot",
        "--out",
        arg(&again),
    ]);
    assert!(ok, "{text}");
    assert!(
        !dir.join(".again.tmp-1").exists(),
        "the stale temporary is removed"
    );
    // the same export twice is the same bytes
    assert!(
        common::files(&again) == common::files(&out),
        "a repeated export is byte-identical"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_odd_camera_size_is_refused_by_the_lerobot_export_naming_it() {
    let dir = scratch("export", "lerobot-odd");
    let data = dir.join("data");
    let (ok, text) = cgp(&[
        "collect",
        "--task",
        "egg",
        "--episodes",
        "1",
        "--out",
        arg(&data),
        "--camera-height",
        "25",
        "--camera-width",
        "32",
        "--quiet",
    ]);
    assert!(ok, "{text}");
    let out = dir.join("lr");
    let (ok, text) = cgp(&[
        "export",
        "--data",
        arg(&data),
        "--format",
        "lerobot",
        "--out",
        arg(&out),
    ]);
    assert!(
        !ok && text.contains("32x25") && text.contains("even"),
        "{text}"
    );
    assert!(!text.contains("panicked"), "{text}");
    assert!(!out.exists(), "nothing half-written");
    assert_no_temporary(&dir);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn collect_json_prints_its_summary_on_stdout() {
    let dir = scratch("export", "collect-json");
    let data = dir.join("data");
    let summary = common::cgp_json(&[
        "collect",
        "--task",
        "egg",
        "--episodes",
        "1",
        "--out",
        arg(&data),
        "--camera-height",
        "24",
        "--camera-width",
        "32",
        "--quiet",
        "--json",
    ]);
    assert_eq!(summary["task"], "egg");
    assert_eq!(summary["episodes"], 1);
    assert!(
        summary["attempts"].as_u64().is_some_and(|a| a >= 1),
        "{summary}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn info_describes_a_dataset() {
    let dir = scratch("export", "info");
    let data = dir.join("data");
    collect_tiny("box-flip", 2, &data);
    let (ok, text) = cgp(&["info", "--data", arg(&data), "--json"]);
    assert!(ok, "{text}");
    let info: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    assert_eq!(info["task"], "box-flip");
    assert_eq!(info["robot"], "ur5e_dg5f");
    assert_eq!(info["episodes"], 2);
    assert_eq!(info["data"]["data/tactile"]["shape"][1], 748, "{text}");
    assert_eq!(
        info["data"]["data/agentview_image"]["shape"][1], 24,
        "{text}"
    );
    assert!(
        info["bytes_on_disk"].as_u64().expect("bytes") > 10_000,
        "{text}"
    );
    assert!(info["collection"].is_object(), "{text}");
    let steps = info["steps"].as_u64().expect("steps");
    assert_eq!(info["data"]["data/state"]["shape"][0].as_u64(), Some(steps));
    let (ok, text) = cgp(&["info", "--data", arg(&data)]);
    assert!(
        ok && text.contains("box-flip") && text.contains("data/tactile"),
        "{text}"
    );
    // the first episode as a GIF: one frame a stored step
    let gif = dir.join("ep0.gif");
    let (ok, text) = cgp(&[
        "replay",
        "--data",
        arg(&data),
        "--episode",
        "0",
        "--gif",
        arg(&gif),
    ]);
    assert!(ok && text.contains("frames at 5 Hz"), "{text}");
    assert_eq!(&std::fs::read(&gif).expect("gif")[..6], b"GIF89a");
    let shown: u64 = text
        .split(" (")
        .nth(1)
        .and_then(|t| t.split(' ').next())
        .and_then(|n| n.parse().ok())
        .expect("frame count");
    let fewest = info["episode_steps"]["min"].as_u64().expect("steps");
    assert!(
        shown >= fewest,
        "{shown} frames for at least {fewest} steps"
    );
    // and as an MP4: one H.264 sample a stored step
    let mp4 = dir.join("ep0.mp4");
    let (ok, text) = cgp(&[
        "replay",
        "--data",
        arg(&data),
        "--episode",
        "0",
        "--mp4",
        arg(&mp4),
    ]);
    assert!(ok && text.contains("H.264"), "{text}");
    assert_eq!(&std::fs::read(&mp4).expect("mp4")[4..8], b"ftyp");
    let (ok, text) = cgp(&["replay", "--data", arg(&data), "--episode", "0"]);
    assert!(
        !ok && text.contains("--rrd") && text.contains("--gif") && text.contains("--mp4"),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
