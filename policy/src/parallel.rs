//! Indexed work over a fixed number of scoped threads, with results in index order: the
//! one pattern behind the data-parallel training step ([`crate::train::shard`]) and batched
//! replanning ([`crate::trained::TrainedPolicy`]'s `act_batch`).
//!
//! Item `i` runs on thread `i mod threads`, alone and start to finish, so a result depends
//! on its item only, never on the thread count; with one thread (or one item) everything
//! runs on the calling thread.

/// Stack of a worker thread: deep autodiff graphs must not hit the 2 MiB default.
const WORKER_STACK_BYTES: usize = 64 << 20;

/// What can stop a parallel map.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ParallelError {
    /// The operating system refused a thread.
    #[error("cannot start worker thread {worker}: {source}")]
    Spawn {
        /// The worker.
        worker: usize,
        /// The cause.
        source: std::io::Error,
    },
    /// A worker panicked (a bug: the work itself returns its errors).
    #[error("worker thread {worker} panicked")]
    Panicked {
        /// The worker.
        worker: usize,
    },
}

/// `f(i, items[i])` for every item, on up to `threads` threads, in index order.
///
/// # Errors
/// [`ParallelError`] if a thread cannot start or panics.
pub fn map_indexed<T, R, F>(items: Vec<T>, threads: usize, f: F) -> Result<Vec<R>, ParallelError>
where
    T: Send,
    R: Send,
    F: Fn(usize, T) -> R + Sync,
{
    let n = items.len();
    let threads = threads.clamp(1, n.max(1));
    if threads == 1 {
        return Ok(items
            .into_iter()
            .enumerate()
            .map(|(i, t)| f(i, t))
            .collect());
    }
    let mut queues: Vec<Vec<(usize, T)>> = (0..threads).map(|_| Vec::new()).collect();
    for (i, item) in items.into_iter().enumerate() {
        queues[i % threads].push((i, item));
    }
    let f = &f;
    let done: Vec<Result<Vec<(usize, R)>, ParallelError>> = std::thread::scope(|scope| {
        let workers: Vec<_> = queues
            .into_iter()
            .enumerate()
            .map(|(worker, queue)| {
                let work = move || {
                    queue
                        .into_iter()
                        .map(|(i, item)| (i, f(i, item)))
                        .collect::<Vec<_>>()
                };
                let handle = std::thread::Builder::new()
                    .name(format!("cgp-worker-{worker}"))
                    .stack_size(WORKER_STACK_BYTES)
                    .spawn_scoped(scope, work);
                (worker, handle)
            })
            .collect();
        workers
            .into_iter()
            .map(|(worker, handle)| {
                handle
                    .map_err(|source| ParallelError::Spawn { worker, source })?
                    .join()
                    .map_err(|_| ParallelError::Panicked { worker })
            })
            .collect()
    });
    let mut out: Vec<(usize, R)> = Vec::with_capacity(n);
    for list in done {
        out.extend(list?);
    }
    out.sort_by_key(|(i, _)| *i);
    Ok(out.into_iter().map(|(_, r)| r).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_back_in_order_for_any_thread_count() {
        let items: Vec<u64> = (0..11).collect();
        let one = map_indexed(items.clone(), 1, |i, v| (i, v * v)).expect("1 thread");
        for threads in [2, 3, 8, 20] {
            let many = map_indexed(items.clone(), threads, |i, v| (i, v * v)).expect("threads");
            assert_eq!(many, one, "{threads} threads");
        }
        assert!(
            map_indexed(Vec::<u8>::new(), 4, |_, v| v)
                .expect("empty")
                .is_empty()
        );
    }

    #[test]
    fn work_runs_on_several_threads() {
        let names = map_indexed(vec![(); 4], 2, |_, ()| {
            std::thread::current().name().map(str::to_owned)
        })
        .expect("threads");
        assert_eq!(names[0], names[2]);
        assert_ne!(names[0], names[1]);
    }

    #[test]
    fn a_panicking_worker_is_an_error_not_a_panic() {
        let r = map_indexed(vec![0, 1, 2, 3], 2, |i, _| {
            assert_ne!(i, 3, "boom");
            i
        });
        assert!(
            matches!(r, Err(ParallelError::Panicked { worker: 1 })),
            "{r:?}"
        );
    }
}
