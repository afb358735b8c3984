//! The ordered worker pool shared by `cgp collect` and `cgp eval`: W threads take jobs
//! (episode or attempt indices) from one queue, each with its own state built inside the
//! thread (simulations, offscreen GL contexts are per thread), and the calling thread
//! commits their results strictly in queue order. What a result is never depends on
//! which worker ran it, so the committed sequence is the same for any W.
//!
//! Besides results, workers may send messages to the calling thread (the evaluator's plan
//! requests); it handles every message that is waiting in one call, so requests that
//! arrive together are served together.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc::{self, Receiver, Sender};

/// What the calling thread does after a commit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    /// Keep going.
    Continue,
    /// Stop handing out jobs (workers finish what they hold; their results are dropped).
    Stop,
}

enum Up<R, M> {
    Done(usize, R),
    Message(M),
}

/// The shared job queue.
struct Queue {
    jobs: Vec<u64>,
    next: AtomicUsize,
    stop: AtomicBool,
}

/// A worker's end of the pool.
pub struct Link<'a, R, M> {
    queue: &'a Queue,
    tx: Sender<Up<R, M>>,
    worker: usize,
}

/// A job taken from the queue: its position in commit order and its index.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Job {
    /// Position in the queue (commit order).
    pub position: usize,
    /// The job's index (e.g. the episode index).
    pub index: u64,
}

impl<R, M> Link<'_, R, M> {
    /// The next job, or `None` when the queue is empty or the pool is stopping.
    pub fn next_job(&self) -> Option<Job> {
        if self.queue.stop.load(Ordering::SeqCst) {
            return None;
        }
        let position = self.queue.next.fetch_add(1, Ordering::SeqCst);
        self.queue
            .jobs
            .get(position)
            .map(|&index| Job { position, index })
    }

    /// Hands a job's result up; `false` if the pool has gone away.
    pub fn done(&self, job: Job, result: R) -> bool {
        self.tx.send(Up::Done(job.position, result)).is_ok()
    }

    /// Sends a message to the calling thread; `false` if the pool has gone away.
    pub fn send(&self, message: M) -> bool {
        self.tx.send(Up::Message(message)).is_ok()
    }

    /// Which worker this is (0-based).
    pub fn worker(&self) -> usize {
        self.worker
    }
}

/// Runs `jobs` on `workers` threads. Each thread runs `worker` with its [`Link`], which it
/// uses to take jobs and hand results up; the calling thread gives every waiting message
/// to `on_messages` and commits results in the order of `jobs` with `commit`. Stops early
/// when `commit` says [`Flow::Stop`] or returns an error (which is returned).
///
/// # Errors
/// The first error of `commit` or `on_messages`.
pub fn run<R, M>(
    workers: usize,
    jobs: Vec<u64>,
    worker: impl Fn(&Link<'_, R, M>) + Sync,
    mut on_messages: impl FnMut(Vec<M>) -> anyhow::Result<()>,
    mut commit: impl FnMut(u64, R) -> anyhow::Result<Flow>,
) -> anyhow::Result<()>
where
    R: Send,
    M: Send,
{
    let queue = Queue {
        jobs,
        next: AtomicUsize::new(0),
        stop: AtomicBool::new(false),
    };
    std::thread::scope(|scope| {
        let (tx, rx) = mpsc::channel::<Up<R, M>>();
        for w in 0..workers.max(1) {
            let link = Link {
                queue: &queue,
                tx: tx.clone(),
                worker: w,
            };
            let worker = &worker;
            scope.spawn(move || worker(&link));
        }
        drop(tx);
        let result = serve(&queue, &rx, &mut on_messages, &mut commit);
        queue.stop.store(true, Ordering::SeqCst);
        // Dropping the receiver drops queued messages (and any reply channels they carry),
        // so workers blocked on a reply wake up and leave before the scope joins them.
        drop(rx);
        result
    })
}

fn serve<R, M>(
    queue: &Queue,
    rx: &Receiver<Up<R, M>>,
    on_messages: &mut impl FnMut(Vec<M>) -> anyhow::Result<()>,
    commit: &mut impl FnMut(u64, R) -> anyhow::Result<Flow>,
) -> anyhow::Result<()> {
    let mut pending: BTreeMap<usize, R> = BTreeMap::new();
    let mut expected = 0;
    while let Ok(first) = rx.recv() {
        let mut messages = Vec::new();
        for up in std::iter::once(first).chain(rx.try_iter()) {
            match up {
                Up::Done(position, r) => {
                    pending.insert(position, r);
                }
                Up::Message(m) => messages.push(m),
            }
        }
        while let Some(r) = pending.remove(&expected) {
            let index = queue.jobs[expected];
            expected += 1;
            if commit(index, r)? == Flow::Stop {
                return Ok(());
            }
        }
        if expected == queue.jobs.len() {
            return Ok(());
        }
        if !messages.is_empty() {
            on_messages(messages)?;
        }
    }
    anyhow::ensure!(
        expected == queue.jobs.len(),
        "the workers stopped with job {} of {} unfinished",
        queue.jobs.get(expected).copied().unwrap_or_default(),
        queue.jobs.len()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_commit_in_queue_order_for_any_worker_count() {
        let jobs: Vec<u64> = (0..40).map(|i| i * 3).collect();
        for workers in [1, 2, 5] {
            let mut seen = Vec::new();
            run::<u64, ()>(
                workers,
                jobs.clone(),
                |link| {
                    while let Some(job) = link.next_job() {
                        // uneven work, so results arrive out of order
                        std::thread::sleep(std::time::Duration::from_micros(
                            (job.index * 7919 % 13) * 50,
                        ));
                        link.done(job, job.index * 10);
                    }
                },
                |_| Ok(()),
                |index, r| {
                    assert_eq!(r, index * 10);
                    seen.push(index);
                    Ok(Flow::Continue)
                },
            )
            .expect("runs");
            assert_eq!(seen, jobs, "{workers} workers");
        }
    }

    #[test]
    fn a_job_left_unfinished_is_an_error() {
        let err = run::<u64, ()>(
            2,
            (0..4).collect(),
            |link| {
                while let Some(job) = link.next_job() {
                    if job.index != 2 {
                        link.done(job, job.index);
                    }
                }
            },
            |_| Ok(()),
            |_, _| Ok(Flow::Continue),
        )
        .expect_err("job 2 never finishes");
        assert!(err.to_string().contains("job 2 of 4"), "{err}");
    }

    #[test]
    fn messages_are_served_and_stop_ends_early() {
        let mut committed = 0;
        run::<u64, (u64, Sender<u64>)>(
            2,
            (0..100).collect(),
            |link| {
                while let Some(job) = link.next_job() {
                    let (tx, rx) = mpsc::channel();
                    if !link.send((job.index, tx)) {
                        return;
                    }
                    let Ok(doubled) = rx.recv() else { return };
                    link.done(job, doubled);
                }
            },
            |messages| {
                for (v, reply) in messages {
                    let _ = reply.send(2 * v);
                }
                Ok(())
            },
            |index, r| {
                assert_eq!(r, 2 * index);
                committed += 1;
                Ok(if committed == 10 {
                    Flow::Stop
                } else {
                    Flow::Continue
                })
            },
        )
        .expect("runs");
        assert_eq!(committed, 10);
        let err = run::<u64, ()>(
            1,
            vec![0, 1],
            |link| {
                while let Some(job) = link.next_job() {
                    link.done(job, job.index);
                }
            },
            |_| Ok(()),
            |_, _| anyhow::bail!("disk full"),
        )
        .expect_err("commit error");
        assert!(err.to_string().contains("disk full"));
    }
}
