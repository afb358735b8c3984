//! `cgp-main`: the cgp command line proper. Run it through `cgp`, which checks the
//! MuJoCo installation first.

fn main() -> std::process::ExitCode {
    cgp::cli::main()
}
