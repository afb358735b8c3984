//! `cgp`: the front door of the cgp command line.
//!
//! This binary does not link MuJoCo. It checks that the MuJoCo library that
//! scripts/setup.sh unpacks is where the build put it, and if so hands over to `cgp-main`
//! (next to it) with the same arguments. A missing library thus gets an actionable
//! message instead of the dynamic loader's "cannot open shared object file".
//!
//! `CGP_MUJOCO_DIR` overrides the MuJoCo folder at run time (its `lib/` is then put on
//! `LD_LIBRARY_PATH` for `cgp-main`).

use std::ffi::OsString;
use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::process::{Command, ExitCode};

/// Exit status when MuJoCo or `cgp-main` is missing.
const EXIT_NOT_INSTALLED: u8 = 3;

fn main() -> ExitCode {
    let (lib_dir, overridden) = match std::env::var_os("CGP_MUJOCO_DIR") {
        Some(dir) if !dir.is_empty() => (PathBuf::from(dir).join("lib"), true),
        _ => (PathBuf::from(env!("CGP_MUJOCO_LIB_DIR")), false),
    };
    let lib = lib_dir.join(format!("libmujoco.so.{}", env!("CGP_MUJOCO_VERSION")));
    if !lib.is_file() {
        eprintln!(
            "cgp: error: MuJoCo {} is not installed: {} does not exist.\n\
             cgp: run `scripts/setup.sh` from the repository root, then `cargo build --release`.",
            env!("CGP_MUJOCO_VERSION"),
            lib.display()
        );
        return ExitCode::from(EXIT_NOT_INSTALLED);
    }
    let main_exe = match std::env::current_exe() {
        Ok(exe) => exe.with_file_name("cgp-main"),
        Err(err) => {
            eprintln!("cgp: error: cannot locate the cgp executable: {err}");
            return ExitCode::FAILURE;
        }
    };
    if !main_exe.is_file() {
        eprintln!(
            "cgp: error: {} is missing; build the whole package with `cargo build --release`.",
            main_exe.display()
        );
        return ExitCode::from(EXIT_NOT_INSTALLED);
    }
    let mut command = Command::new(&main_exe);
    command.args(std::env::args_os().skip(1));
    if overridden {
        let mut path = OsString::from(&lib_dir);
        if let Some(old) = std::env::var_os("LD_LIBRARY_PATH").filter(|p| !p.is_empty()) {
            path.push(":");
            path.push(old);
        }
        command.env("LD_LIBRARY_PATH", path);
    }
    let err = command.exec();
    eprintln!("cgp: error: cannot run {}: {err}", main_exe.display());
    ExitCode::FAILURE
}
