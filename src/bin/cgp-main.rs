//! `cgp-main`: the cgp command line proper. Run it through `cgp`, which checks the
//! MuJoCo installation first.

fn main() -> std::process::ExitCode {
    keep_freed_memory();
    die_quietly_on_a_closed_pipe();
    cgp::cli::main()
}

/// Rust ignores SIGPIPE, so `cgp sensors --json | head -1` would make `println!` panic on
/// the broken pipe. With the default action the process ends quietly when its reader is
/// gone, as Unix tools do (the shell reports status 141).
fn die_quietly_on_a_closed_pipe() {
    #[cfg(unix)]
    // SAFETY: restoring a signal's default action, before any other thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// glibc's malloc serves blocks above its mmap threshold (128 KiB to 32 MiB) with fresh
/// mappings and unmaps them on free, so every large tensor burn allocates arrives as
/// pages the kernel must fault in and zero: a third of a paper-profile training step
/// (`policy/BENCH.md`). Serving everything from the heap and never trimming it lets a
/// freed tensor's memory be reused by the next; the process keeps its high-water mark.
fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes glibc's allocation policy; it is called before any
    // other thread exists.
    unsafe {
        libc::mallopt(libc::M_MMAP_MAX, 0);
        libc::mallopt(libc::M_TRIM_THRESHOLD, libc::c_int::MAX);
    }
}
