//! Persistent worker threads for [`crate::solve_batch_into`]: spawning and joining a thread
//! costs about 30 µs, as much as solving 150 PUMA states, so a [`crate::BatchWorkspace`] keeps
//! its helper threads between calls. A worker spins briefly after each job (a batch that
//! follows soon starts at once), then sleeps on a condition variable.
//!
//! [`Pool::run`] gives worker `t` a closure that borrows from the caller's stack, like
//! `std::thread::scope`: it returns only after every worker has finished its closure (also
//! when the caller's own share panics), so the borrows outlive their use. It takes the pool
//! by `&mut`, so one caller at a time posts jobs (no concurrent or reentrant runs).

use std::any::Any;
use std::cell::UnsafeCell;
use std::panic::{catch_unwind, resume_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long an idle worker spins before it sleeps.
const SPIN: Duration = Duration::from_micros(200);

/// A job: a closure on the caller's stack, its lifetime erased (see [`Pool::run`]).
type Job = *mut (dyn FnMut() + Send);

/// What a worker and the caller share.
struct Slot {
    /// Bumped by the caller when it posts a job.
    posted: AtomicU64,
    /// Set to the job's `posted` value by the worker when the job is finished.
    done: AtomicU64,
    quit: AtomicBool,
    /// Written by the caller before `posted` is bumped; read by the worker after it sees the
    /// bump (release/acquire on `posted`), cleared by nobody: stale once `done` catches up.
    job: UnsafeCell<Option<Job>>,
    /// The panic of the last job, if it panicked.
    panic: Mutex<Option<Box<dyn Any + Send>>>,
    sleep: Mutex<()>,
    wake: Condvar,
}

// SAFETY: `job` is only written by the caller while the worker is idle (done == posted) and
// only read by the worker between seeing a new `posted` and setting `done`; the atomics order
// those accesses. The job pointer's closure is `Send`.
unsafe impl Sync for Slot {}
// SAFETY: as above.
unsafe impl Send for Slot {}

struct Worker {
    slot: Arc<Slot>,
    handle: Option<JoinHandle<()>>,
}

/// `n` persistent worker threads.
pub(crate) struct Pool {
    workers: Vec<Worker>,
}

// The pool's state is consistent after a panic: `run` resumes it only after every job has
// finished and its payload was taken (done == posted), so a workspace holding a pool may be
// used again after `catch_unwind`, like its other buffers.
impl std::panic::UnwindSafe for Pool {}
impl std::panic::RefUnwindSafe for Pool {}

impl std::fmt::Debug for Pool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Pool")
            .field("workers", &self.workers.len())
            .finish()
    }
}

fn worker_loop(slot: &Slot) {
    let mut seen = 0;
    loop {
        // Wait for a job: spin, then sleep.
        let start = Instant::now();
        let mut spins = 0u32;
        loop {
            if slot.quit.load(Ordering::Acquire) {
                return;
            }
            if slot.posted.load(Ordering::Acquire) != seen {
                break;
            }
            spins = spins.wrapping_add(1);
            if !spins.is_multiple_of(64) || start.elapsed() < SPIN {
                std::hint::spin_loop();
                continue;
            }
            let guard = slot.sleep.lock().unwrap_or_else(|e| e.into_inner());
            // Checked under the lock: the caller bumps `posted` and then takes the lock to
            // notify, so a bump is never missed.
            let _guard = slot
                .wake
                .wait_while(guard, |_| {
                    slot.posted.load(Ordering::Acquire) == seen
                        && !slot.quit.load(Ordering::Acquire)
                })
                .unwrap_or_else(|e| e.into_inner());
        }
        seen = slot.posted.load(Ordering::Acquire);
        // SAFETY: the caller wrote the job before bumping `posted` and keeps the closure
        // alive and untouched until `done == seen`.
        let job = unsafe { (*slot.job.get()).expect("a posted job") };
        let result = catch_unwind(AssertUnwindSafe(|| unsafe { (*job)() }));
        if let Err(p) = result {
            *slot.panic.lock().unwrap_or_else(|e| e.into_inner()) = Some(p);
        }
        slot.done.store(seen, Ordering::Release);
    }
}

impl Pool {
    /// `n` workers, spawned now.
    pub(crate) fn new(n: usize) -> Pool {
        let workers = (0..n)
            .map(|t| {
                let slot = Arc::new(Slot {
                    posted: AtomicU64::new(0),
                    done: AtomicU64::new(0),
                    quit: AtomicBool::new(false),
                    job: UnsafeCell::new(None),
                    panic: Mutex::new(None),
                    sleep: Mutex::new(()),
                    wake: Condvar::new(),
                });
                let s = Arc::clone(&slot);
                let handle = std::thread::Builder::new()
                    .name(format!("fgdyn-batch-{}", t + 1))
                    .spawn(move || worker_loop(&s))
                    .expect("spawning a batch worker thread");
                Worker {
                    slot,
                    handle: Some(handle),
                }
            })
            .collect();
        Pool { workers }
    }

    /// Runs `jobs[t]` on worker `t` and `own` on the calling thread, and returns `own`'s
    /// result once every job has finished. A panic in a job or in `own` is resumed here,
    /// after all of them have finished. At most one job per worker.
    pub(crate) fn run<R>(
        &mut self,
        jobs: &mut [&mut (dyn FnMut() + Send)],
        own: impl FnOnce() -> R,
    ) -> R {
        assert!(jobs.len() <= self.workers.len(), "more jobs than workers");
        // Allocated before any job is posted (nothing below may unwind while one runs).
        let mut posted = Vec::with_capacity(jobs.len());
        for (job, w) in jobs.iter_mut().zip(&self.workers) {
            let slot = &*w.slot;
            let p: *mut (dyn FnMut() + Send + '_) = &mut **job;
            // SAFETY: only the lifetime is erased; this function does not return before the
            // worker has finished the job (the waits below, also on unwinding from `own`,
            // which is caught).
            let p: Job = unsafe { std::mem::transmute(p) };
            let next = slot.posted.load(Ordering::Relaxed) + 1;
            // SAFETY: the worker is idle (every earlier job was waited for): it reads `job`
            // only after seeing the new `posted`.
            unsafe { *slot.job.get() = Some(p) };
            slot.posted.store(next, Ordering::Release);
            drop(slot.sleep.lock().unwrap_or_else(|e| e.into_inner()));
            slot.wake.notify_one();
            posted.push((slot, next));
        }
        let own = catch_unwind(AssertUnwindSafe(own));
        // Payloads are dropped only after every job has finished (a payload's drop may
        // panic).
        let mut panics = Vec::new();
        for (slot, next) in posted {
            let mut spins = 0u32;
            while slot.done.load(Ordering::Acquire) != next {
                spins = spins.wrapping_add(1);
                if spins < 1 << 12 {
                    std::hint::spin_loop();
                } else {
                    std::thread::yield_now();
                }
            }
            if let Some(p) = slot.panic.lock().unwrap_or_else(|e| e.into_inner()).take() {
                panics.push(p);
            }
        }
        let mut panics = panics.into_iter();
        match (own, panics.next()) {
            (Err(p), _) | (Ok(_), Some(p)) => {
                drop(panics);
                resume_unwind(p)
            }
            (Ok(r), None) => r,
        }
    }
}

impl Drop for Pool {
    /// Stops every worker, then joins them (each [`Worker`]'s drop).
    fn drop(&mut self) {
        for w in &self.workers {
            w.stop();
        }
    }
}

impl Worker {
    fn stop(&self) {
        self.slot.quit.store(true, Ordering::Release);
        drop(self.slot.sleep.lock().unwrap_or_else(|e| e.into_inner()));
        self.slot.wake.notify_one();
    }
}

impl Drop for Worker {
    /// Stops and joins the thread (also when [`Pool::new`] fails part-way). Only an idle
    /// worker is dropped: `run` borrows the pool mutably until every job has finished.
    fn drop(&mut self) {
        self.stop();
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jobs_run_on_the_workers_and_borrow_the_callers_data() {
        let mut pool = Pool::new(3);
        let mut out = vec![0u64; 4];
        for round in 1..=50u64 {
            let (first, rest) = out.split_first_mut().unwrap();
            let mut jobs: Vec<_> = rest
                .iter_mut()
                .enumerate()
                .map(|(t, o)| move || *o = round * (t as u64 + 2))
                .collect();
            let mut refs: Vec<&mut (dyn FnMut() + Send)> = jobs
                .iter_mut()
                .map(|j| j as &mut (dyn FnMut() + Send))
                .collect();
            let r = pool.run(&mut refs, || {
                *first = round;
                7
            });
            drop(refs);
            drop(jobs);
            assert_eq!(r, 7);
            assert_eq!(out, [round, 2 * round, 3 * round, 4 * round]);
            if round % 10 == 0 {
                // Let the workers fall asleep once in a while.
                std::thread::sleep(Duration::from_millis(1));
            }
        }
    }

    #[test]
    fn a_panicking_job_is_resumed_after_all_finished() {
        let mut pool = Pool::new(2);
        let mut done = [false; 2];
        let r = catch_unwind(AssertUnwindSafe(|| {
            let [a, b] = &mut done;
            let mut ja = || panic!("job 0");
            let mut jb = || {
                std::thread::sleep(Duration::from_millis(5));
                *b = true;
            };
            let mut refs: [&mut (dyn FnMut() + Send); 2] = [&mut ja, &mut jb];
            pool.run(&mut refs, || *a = true)
        }));
        assert!(r.is_err());
        assert_eq!(done, [true, true]);
        // A payload whose drop panics is dropped only after every job finished.
        struct Bomb;
        impl Drop for Bomb {
            fn drop(&mut self) {
                panic!("payload drop");
            }
        }
        let mut pool3 = Pool::new(3);
        let mut slow_done = false;
        let r = catch_unwind(AssertUnwindSafe(|| {
            let mut j0 = || panic!("job 0");
            let mut j1 = || std::panic::panic_any(Bomb);
            let mut j2 = || {
                std::thread::sleep(Duration::from_millis(20));
                slow_done = true;
            };
            let mut refs: [&mut (dyn FnMut() + Send); 3] = [&mut j0, &mut j1, &mut j2];
            pool3.run(&mut refs, || ())
        }));
        assert!(r.is_err());
        assert!(slow_done);
        // The pool still works.
        let mut x = 0;
        let mut j = || x = 5;
        let mut refs: [&mut (dyn FnMut() + Send); 1] = [&mut j];
        pool.run(&mut refs, || ());
        assert_eq!(x, 5);
    }

    /// The edge of the lifetime erasure in `run` (the `transmute` and the job pointer): the
    /// caller's own share panics while a worker still runs a job that borrows the caller's
    /// stack. `run` must not unwind before that job has finished writing (else the borrow
    /// would dangle); it resumes the caller's panic afterwards.
    #[test]
    fn the_callers_panic_waits_for_the_running_jobs() {
        let mut pool = Pool::new(2);
        let mut written = [0u64; 2];
        let r = catch_unwind(AssertUnwindSafe(|| {
            let [a, b] = &mut written;
            let mut ja = || {
                std::thread::sleep(Duration::from_millis(30));
                *a = 1;
            };
            let mut jb = || {
                // Past the spin phase: the worker sleeps and is woken by the next post.
                std::thread::sleep(Duration::from_millis(60));
                *b = 2;
            };
            let mut refs: [&mut (dyn FnMut() + Send); 2] = [&mut ja, &mut jb];
            pool.run::<()>(&mut refs, || panic!("own share"))
        }));
        let payload = r.expect_err("the caller's panic is resumed");
        assert_eq!(payload.downcast_ref::<&str>(), Some(&"own share"));
        assert_eq!(written, [1, 2], "both jobs finished before run returned");
        // No job at all, and fewer jobs than workers, after workers went to sleep.
        std::thread::sleep(Duration::from_millis(2));
        assert_eq!(pool.run(&mut [], || 3), 3);
        let mut x = 0;
        let mut j = || x = 9;
        let mut refs: [&mut (dyn FnMut() + Send); 1] = [&mut j];
        assert_eq!(pool.run(&mut refs, || 4), 4);
        assert_eq!(x, 9);
    }
}
