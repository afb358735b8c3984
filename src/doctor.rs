//! `cgp doctor`: checks every piece a run needs and says what to run for each one that
//! is missing.

use std::process::ExitCode;

use clap::Args;

/// Arguments of `cgp doctor`.
#[derive(Debug, Args)]
pub struct DoctorArgs {}

/// One line of the report: a check, what it found, and what to do if it failed.
struct Check {
    name: &'static str,
    outcome: Result<String, String>,
}

/// Runs every check, prints the report, and exits non-zero if any check failed.
///
/// # Errors
/// Never: failures are part of the report and of the exit status.
pub fn run(_args: &DoctorArgs) -> anyhow::Result<ExitCode> {
    let checks = [
        check_mujoco(),
        check_rendering(),
        check_burn(),
        check_threads(),
    ];
    let mut failed = 0;
    for check in &checks {
        match &check.outcome {
            Ok(found) => println!("{:<22} {found}", check.name),
            Err(fix) => {
                failed += 1;
                println!("{:<22} FAILED: {fix}", check.name);
            }
        }
    }
    if failed == 0 {
        println!("all checks passed");
        Ok(ExitCode::SUCCESS)
    } else {
        println!("{failed} check(s) failed");
        Ok(ExitCode::FAILURE)
    }
}

fn check_mujoco() -> Check {
    let loaded = cgp_env::mujoco_version();
    let outcome = if loaded == cgp_env::MUJOCO_VERSION {
        Ok(format!(
            "MuJoCo {loaded} (from {})",
            cgp_env::MUJOCO_LIB_DIR
        ))
    } else {
        Err(format!(
            "loaded MuJoCo {loaded}, but cgp is built for {}; run scripts/setup.sh and rebuild",
            cgp_env::MUJOCO_VERSION
        ))
    };
    Check {
        name: "mujoco",
        outcome,
    }
}

fn check_rendering() -> Check {
    let outcome = cgp_env::render::probe()
        .map(|p| {
            format!(
                "offscreen rendering ok (EGL, {}x{} frame in {:.0} ms, {:.0}% of pixels drawn)",
                p.width,
                p.height,
                p.first_frame_secs * 1e3,
                p.drawn_fraction * 100.0
            )
        })
        .map_err(|e| e.to_string());
    Check {
        name: "rendering",
        outcome,
    }
}

fn check_burn() -> Check {
    let outcome = cgp_policy::backend::self_test()
        .map(|()| {
            format!(
                "burn {} backend, device {}",
                cgp_policy::backend::backend_name(),
                cgp_policy::backend::device_name()
            )
        })
        .map_err(|e| format!("{e}; rebuild with `cargo build --release`"));
    Check {
        name: "burn",
        outcome,
    }
}

fn check_threads() -> Check {
    let cores = std::thread::available_parallelism().map_or(0, usize::from);
    let outcome = crate::threads::resolve(None).map(|threads| {
        format!(
            "{threads} threads by default for train, eval and bench policy ({cores} cores available; --threads N to change)"
        )
    });
    Check {
        name: "threads",
        outcome: outcome.map_err(|e| e.to_string()),
    }
}
