//! A small worker pool for independent jobs (frames, rate points).
//!
//! Jobs are numbered `0..jobs`; workers take the next number from a shared counter, so long and
//! short jobs balance themselves. Results come back to the calling thread in completion order
//! through a bounded channel, which keeps finished results from piling up when the caller (a
//! muxer, a progress bar) is slower than the workers.

use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// One worker per core, and never more workers than jobs.
pub fn default_workers(jobs: usize) -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get()).clamp(1, jobs.max(1))
}

/// Runs `job(i)` for every `i` in `0..jobs` on `workers` threads and hands each result to
/// `done(i, result)` on the calling thread, in completion order. `done` returning
/// [`ControlFlow::Break`] stops the run: jobs already started finish, no new ones start.
pub fn run_jobs<T: Send>(
    jobs: usize,
    workers: usize,
    job: impl Fn(usize) -> T + Sync,
    mut done: impl FnMut(usize, T) -> ControlFlow<()>,
) {
    let next = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    let workers = workers.clamp(1, jobs.max(1));
    std::thread::scope(|scope| {
        let (tx, rx) = std::sync::mpsc::sync_channel::<(usize, T)>(workers);
        for _ in 0..workers {
            let (tx, next, stop, job) = (tx.clone(), &next, &stop, &job);
            scope.spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= jobs {
                        return;
                    }
                    if tx.send((i, job(i))).is_err() {
                        return;
                    }
                }
            });
        }
        drop(tx);
        for (i, r) in rx {
            if done(i, r).is_break() {
                stop.store(true, Ordering::Relaxed);
                break;
            }
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_job_runs_once() {
        let mut seen = vec![0; 100];
        run_jobs(
            100,
            3,
            |i| i * 2,
            |i, r| {
                assert_eq!(r, i * 2);
                seen[i] += 1;
                ControlFlow::Continue(())
            },
        );
        assert!(seen.iter().all(|&n| n == 1));
    }

    #[test]
    fn break_stops_new_jobs() {
        let started = AtomicUsize::new(0);
        let mut got = 0;
        run_jobs(
            1000,
            2,
            |i| {
                started.fetch_add(1, Ordering::Relaxed);
                i
            },
            |_, _| {
                got += 1;
                if got == 5 { ControlFlow::Break(()) } else { ControlFlow::Continue(()) }
            },
        );
        assert_eq!(got, 5);
        // Two workers, a channel of two: only a handful can have started after the break.
        assert!(started.load(Ordering::Relaxed) < 20, "{}", started.load(Ordering::Relaxed));
    }
}
