//! `cgp-main`: the cgp command line proper. Run it through `cgp`, which checks the
//! MuJoCo installation first.

fn main() -> std::process::ExitCode {
    keep_freed_memory();
    cgp::cli::main()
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
