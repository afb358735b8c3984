//! The `--threads` setting of `cgp train`, `cgp eval` and `cgp bench policy`: how many
//! threads one job's policy work may use. A machine setting, never part of a result: a
//! training step cuts its batch into the profile's fixed `train.shards`, and replanning
//! computes each environment's plan on its own, so any value gives bit-identical output.

use anyhow::bail;

/// The threads of a job: `requested`, or every core the process may use
/// (`std::thread::available_parallelism`, which honours the CPU affinity mask and cgroup
/// quotas) when it is not given.
///
/// # Errors
/// `--threads 0`.
pub fn resolve(requested: Option<usize>) -> anyhow::Result<usize> {
    match requested {
        Some(0) => bail!("--threads 0: a job needs at least one thread"),
        Some(n) => Ok(n),
        None => Ok(std::thread::available_parallelism().map_or(1, std::num::NonZero::get)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_is_refused_by_value_and_none_is_every_core() {
        let err = resolve(Some(0)).expect_err("0 threads");
        assert!(err.to_string().contains("--threads 0"), "{err}");
        assert_eq!(resolve(Some(3)).expect("3"), 3);
        assert!(resolve(None).expect("default") >= 1);
    }
}
