//! The `--threads` setting of `cgp train`, `cgp eval` and `cgp bench policy`: how many
//! threads one job's policy work may use. A machine setting, never part of a result: a
//! training step cuts its batch into the profile's fixed `train.shards`, and replanning
//! computes each environment's plan on its own, so any value gives bit-identical output.

use anyhow::bail;

/// The environment variable that sets the default of `--threads` (for a cluster job that
/// is given fewer cores than the machine has).
pub const THREADS_ENV: &str = "CGP_THREADS";

/// The threads of a job: `requested`, else `CGP_THREADS`, else every core the process may
/// use (`std::thread::available_parallelism`, which honours the CPU affinity mask and
/// cgroup quotas).
///
/// # Errors
/// `--threads 0`, or a `CGP_THREADS` that is not a positive integer, named with its value.
pub fn resolve(requested: Option<usize>) -> anyhow::Result<usize> {
    match requested {
        Some(0) => bail!("--threads 0: a job needs at least one thread"),
        Some(n) => Ok(n),
        None => match std::env::var(THREADS_ENV) {
            Ok(text) => match text.trim().parse::<usize>() {
                Ok(n) if n > 0 => Ok(n),
                _ => bail!("{THREADS_ENV}={text:?}: not a positive number of threads"),
            },
            Err(_) => Ok(std::thread::available_parallelism().map_or(1, std::num::NonZero::get)),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_is_refused_by_value() {
        let err = resolve(Some(0)).expect_err("0 threads");
        assert!(err.to_string().contains("--threads 0"), "{err}");
        assert_eq!(resolve(Some(3)).expect("3"), 3);
    }
}
