//! A small worker pool for independent jobs (frames, rate points).
//!
//! Jobs are numbered `0..jobs`; workers take the next number from a shared counter, so long and
//! short jobs balance themselves. Results come back to the calling thread in completion order
//! through a bounded channel, which keeps finished results from piling up when the caller (a
//! muxer, a progress bar) is slower than the workers. [`run_jobs_in_order`] hands them over in
//! job order instead, holding early finishers back in a bounded window.

use std::collections::BTreeMap;
use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Condvar, Mutex};

/// One worker per core, and never more workers than jobs.
pub fn default_workers(jobs: usize) -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get()).clamp(1, jobs.max(1))
}

/// Runs `job(i)` for every `i` in `0..jobs` on `workers` threads and hands each result to
/// `done(i, result)` on the calling thread, in completion order. `done` returning
/// [`ControlFlow::Break`] stops the run: jobs already started finish, no new ones start. A job
/// that panics stops it the same way, and the panic then reaches the caller.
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
        let handles: Vec<_> = (0..workers)
            .map(|_| {
                let (tx, next, stop, job) = (tx.clone(), &next, &stop, &job);
                scope.spawn(move || {
                    // A job that panics stops the run as a `Break` does: no new jobs start.
                    let _stop_on_panic = StopOnPanic(stop);
                    while !stop.load(Ordering::Relaxed) {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        if i >= jobs {
                            return;
                        }
                        if tx.send((i, job(i))).is_err() {
                            return;
                        }
                    }
                })
            })
            .collect();
        drop(tx);
        for (i, r) in rx {
            if done(i, r).is_break() {
                stop.store(true, Ordering::Relaxed);
                break;
            }
        }
        // The receiver is gone (the loop took it), so no worker waits to send. Joined by hand,
        // not by the scope: its implicit join returns before the threads' thread-local
        // destructors have run (rust-lang/rust#116179), which LeakSanitizer reports, and it
        // replaces a worker's panic with "a scoped thread panicked"; this passes the panic on.
        for h in handles {
            if let Err(panic) = h.join() {
                std::panic::resume_unwind(panic);
            }
        }
    });
}

/// How many jobs past the oldest unfinished one [`run_jobs_in_order`] lets its workers start.
pub fn reorder_window(workers: usize) -> usize {
    2 * workers.max(1)
}

/// [`run_jobs`], with results handed to `done` in job order (0, 1, 2, …).
///
/// A result that finishes early waits for the ones before it, and no worker starts a job more
/// than [`reorder_window`] jobs past the oldest one not yet handed over: so one slow job (a
/// large frame among small ones) holds at most that many finished results in memory, instead
/// of every job after it. (An encoded capture frame with its geometry is about 10 MB.)
pub fn run_jobs_in_order<T: Send>(
    jobs: usize,
    workers: usize,
    job: impl Fn(usize) -> T + Sync,
    mut done: impl FnMut(usize, T) -> ControlFlow<()>,
) {
    let workers = workers.clamp(1, jobs.max(1));
    let window = reorder_window(workers);
    // The number of results handed over so far, and whether the run stopped; workers wait on
    // `moved` for the first to pass their job's index minus the window.
    let handed = Mutex::new((0usize, false));
    let moved = Condvar::new();
    let mut pending = BTreeMap::new();
    let mut want = 0;
    run_jobs(
        jobs,
        workers,
        |i| {
            let mut h = handed.lock().unwrap_or_else(|e| e.into_inner());
            while i >= h.0 + window && !h.1 {
                h = moved.wait(h).unwrap_or_else(|e| e.into_inner());
            }
            let stopped = h.1;
            drop(h);
            // A job that panics stops the run: its result will never be handed over, so the
            // workers waiting for it to be would wait for ever.
            let _stop_on_panic = StopInOrderOnPanic(&handed, &moved);
            // A stopped run's job is not run; its (absent) result is never handed over.
            (!stopped).then(|| job(i))
        },
        |i, r| {
            let Some(r) = r else { return ControlFlow::Break(()) };
            pending.insert(i, r);
            let mut flow = ControlFlow::Continue(());
            while let Some(r) = pending.remove(&want) {
                want += 1;
                if done(want - 1, r).is_break() {
                    flow = ControlFlow::Break(());
                    break;
                }
            }
            let mut h = handed.lock().unwrap_or_else(|e| e.into_inner());
            (h.0, h.1) = (want, flow.is_break());
            moved.notify_all();
            flow
        },
    );
}

/// Sets a [`run_jobs`] run's stop flag if dropped while its worker panics.
struct StopOnPanic<'a>(&'a AtomicBool);

impl Drop for StopOnPanic<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.0.store(true, Ordering::Relaxed);
        }
    }
}

/// Marks a [`run_jobs_in_order`] run stopped, and wakes its waiting workers, if dropped while
/// its thread panics.
struct StopInOrderOnPanic<'a>(&'a Mutex<(usize, bool)>, &'a Condvar);

impl Drop for StopInOrderOnPanic<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.0.lock().unwrap_or_else(|e| e.into_inner()).1 = true;
            self.1.notify_all();
        }
    }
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

    /// In order too, a job's panic reaches the caller, and the run stops instead of waiting
    /// for ever for the result that will not come (the workers past the window wait for it).
    #[test]
    fn in_order_a_job_panic_stops_the_run() {
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let caught = std::panic::catch_unwind(|| {
                run_jobs_in_order(
                    100,
                    2,
                    |i| {
                        if i == 5 {
                            panic!("job five failed");
                        }
                        i
                    },
                    |_, _| ControlFlow::Continue(()),
                )
            });
            let _ = tx.send(caught.err().and_then(|p| p.downcast_ref::<&str>().map(|s| s.to_string())));
        });
        let got = rx.recv_timeout(std::time::Duration::from_secs(60)).expect("the run must end, not hang");
        assert_eq!(got.as_deref(), Some("job five failed"));
    }

    /// A job's panic reaches the caller as itself, not as the scope's "a scoped thread
    /// panicked", and stops the run: the other worker finishes its job and starts no more.
    #[test]
    fn a_job_panic_reaches_the_caller_with_its_message() {
        let finished = AtomicUsize::new(0);
        let caught = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            run_jobs(
                64,
                2,
                |i| {
                    if i == 5 {
                        panic!("job five failed");
                    }
                    // The run stops once the panicking worker unwinds, after the panic hook has
                    // printed (with RUST_BACKTRACE set, a symbolized backtrace: 0.1 s or more).
                    // At 50 ms a job the other worker would need 2.9 s to run them all.
                    std::thread::sleep(std::time::Duration::from_millis(50));
                    finished.fetch_add(1, Ordering::Relaxed);
                },
                |_, _| ControlFlow::Continue(()),
            )
        }));
        let payload = caught.expect_err("the panic must reach the caller");
        assert_eq!(payload.downcast_ref::<&str>(), Some(&"job five failed"));
        let finished = finished.load(Ordering::Relaxed);
        assert!((5..63).contains(&finished), "{finished} of the 63 other jobs ran");
    }

    /// Results come in job order, and a slow first job keeps the others from running more than
    /// the window ahead of it: started − handed over never exceeds the window.
    #[test]
    fn in_order_with_a_bounded_window() {
        let started = AtomicUsize::new(0);
        let mut order = Vec::new();
        let mut ahead = 0;
        let workers = 3;
        run_jobs_in_order(
            60,
            workers,
            |i| {
                started.fetch_add(1, Ordering::SeqCst);
                if i % 20 == 0 {
                    std::thread::sleep(std::time::Duration::from_millis(100));
                }
                i * 3
            },
            |i, r| {
                assert_eq!(r, i * 3);
                order.push(i);
                ahead = ahead.max(started.load(Ordering::SeqCst) - (order.len() - 1));
                ControlFlow::Continue(())
            },
        );
        assert_eq!(order, (0..60).collect::<Vec<_>>());
        assert!(ahead <= reorder_window(workers), "{ahead} jobs started ahead of the oldest unfinished");
        // The window is used: while job 0 sleeps, the others run up to it.
        assert!(ahead > workers, "{ahead}");
    }

    #[test]
    fn in_order_break_stops_new_jobs() {
        let started = AtomicUsize::new(0);
        let mut got = Vec::new();
        run_jobs_in_order(
            1000,
            2,
            |i| {
                started.fetch_add(1, Ordering::SeqCst);
                i
            },
            |i, _| {
                got.push(i);
                if got.len() == 5 { ControlFlow::Break(()) } else { ControlFlow::Continue(()) }
            },
        );
        assert_eq!(got, vec![0, 1, 2, 3, 4]);
        assert!(started.load(Ordering::SeqCst) <= 5 + reorder_window(2) + 2, "{}", started.load(Ordering::SeqCst));
    }
}
