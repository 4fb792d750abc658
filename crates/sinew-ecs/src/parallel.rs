//! Sinew's own fork-join pool for the per-character systems: persistent worker threads that
//! run one borrowed job at a time, chunk by chunk, with no heap allocation per job.
//!
//! Bevy's `par_iter_mut` spawns one async task per batch on its `ComputeTaskPool`, and each
//! task is a heap allocation, so a frame allocated once per batch and system whenever more
//! than one thread ran. Here a job is a closure borrowed from the caller's stack; the caller
//! publishes a pointer to it, wakes the workers (a `Mutex` + `Condvar`, futexes on Linux),
//! works on chunks itself, and waits until every worker has left the job. Chunks are dealt
//! round-robin by thread index (thread `t` of `T` takes chunks `t`, `t + T`, …), so each
//! thread sees the same items every frame: what it keeps per thread (scratch buffers, cache
//! lines) reaches its size once, and a steady frame allocates nothing. Results never depend on
//! which thread ran which chunk, because every chunk is computed on its own.
//!
//! A panic in a chunk ends its thread's share of the job; it is caught there, the other
//! threads finish theirs, and the caller resumes the first panic after the job (as
//! `std::thread::scope` does). The pool stays usable.

use std::any::Any;
use std::ops::Range;
use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;

use bevy_ecs::resource::Resource;

/// The pool Sinew's systems run their per-character and per-mesh loops on, a resource.
/// [`crate::Runtime`] makes one of its configured thread count; [`crate::install`] makes one
/// as large as bevy's `ComputeTaskPool` when the world has none. Insert your own before
/// `install` to choose (one pool can serve several worlds: it is reference counted).
#[derive(Resource, Clone, Debug)]
pub struct SinewPool(pub Arc<ForkJoinPool>);

impl SinewPool {
    /// A pool of `threads` threads in all (the calling thread included).
    pub fn new(threads: usize) -> Self {
        Self(Arc::new(ForkJoinPool::new(threads)))
    }
}

impl std::ops::Deref for SinewPool {
    type Target = ForkJoinPool;
    fn deref(&self) -> &ForkJoinPool {
        &self.0
    }
}

/// A borrowed job, lifetime erased: valid while its generation's `run` call is on the stack.
#[derive(Clone, Copy)]
struct JobPtr(*const (dyn Fn(usize) + Sync));

// SAFETY: the pointee is `Sync`, and `ForkJoinPool::run` keeps it alive (does not return)
// until every worker that read the pointer has finished with it.
unsafe impl Send for JobPtr {}

struct State {
    /// Bumped once per job; a worker runs each generation at most once.
    generation: u64,
    job: Option<JobPtr>,
    /// Workers that have not yet finished the current generation.
    active: usize,
    shutdown: bool,
    panic: Option<Box<dyn Any + Send>>,
}

struct Shared {
    state: Mutex<State>,
    /// Workers wait here for a new generation (or shutdown).
    work: Condvar,
    /// The caller waits here for `active` to reach 0.
    done: Condvar,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, State> {
        // Jobs run outside the lock and their panics are caught, so poisoning cannot leave
        // the state half-written; recover rather than propagate.
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

/// A fixed set of threads (the caller's included) that run one job at a time. See the module
/// docs; [`ForkJoinPool::for_each_chunk`] is the usual entry point.
pub struct ForkJoinPool {
    shared: Arc<Shared>,
    workers: Vec<JoinHandle<()>>,
    /// Serialises callers: one job at a time (a second caller waits).
    caller: Mutex<()>,
}

impl std::fmt::Debug for ForkJoinPool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ForkJoinPool")
            .field("threads", &self.threads())
            .finish()
    }
}

impl ForkJoinPool {
    /// A pool of `threads` threads in all: the calling thread and `threads - 1` workers named
    /// `sinew-worker-N`. `threads` of 0 is taken as 1 (everything runs on the caller).
    ///
    /// # Panics
    /// When the operating system refuses to start a thread (as `std::thread::spawn`).
    pub fn new(threads: usize) -> Self {
        let shared = Arc::new(Shared {
            state: Mutex::new(State {
                generation: 0,
                job: None,
                active: 0,
                shutdown: false,
                panic: None,
            }),
            work: Condvar::new(),
            done: Condvar::new(),
        });
        let workers = (1..threads.max(1))
            .map(|i| {
                let shared = Arc::clone(&shared);
                std::thread::Builder::new()
                    .name(format!("sinew-worker-{i}"))
                    .spawn(move || worker(&shared, i))
                    .expect("sinew: could not start a worker thread")
            })
            .collect();
        Self {
            shared,
            workers,
            caller: Mutex::new(()),
        }
    }

    /// Threads that run a job, the caller's included.
    pub fn threads(&self) -> usize {
        self.workers.len() + 1
    }

    /// Runs `job` once on every thread of the pool at the same time, with the thread's index
    /// (0 for the caller, `1..threads()` for the workers), and returns when all have returned.
    /// `job` picks its own work by the index (see [`ForkJoinPool::for_each_chunk`]).
    /// Re-raises the first panic of any thread.
    pub fn run(&self, job: &(dyn Fn(usize) + Sync)) {
        if self.workers.is_empty() {
            job(0);
            return;
        }
        let _one = self.caller.lock().unwrap_or_else(PoisonError::into_inner);
        let erased: *const (dyn Fn(usize) + Sync + '_) = job;
        // SAFETY: only the lifetime is erased. This function does not return before `active`
        // is 0, i.e. before every worker is done with the pointer, and clears it first.
        let ptr = JobPtr(unsafe {
            std::mem::transmute::<
                *const (dyn Fn(usize) + Sync + '_),
                *const (dyn Fn(usize) + Sync + 'static),
            >(erased)
        });
        {
            let mut s = self.shared.lock();
            s.generation = s.generation.wrapping_add(1);
            s.job = Some(ptr);
            s.active = self.workers.len();
            self.shared.work.notify_all();
        }
        let mine = catch_unwind(AssertUnwindSafe(|| job(0)));
        let panic = {
            let mut s = self.shared.lock();
            while s.active > 0 {
                s = self
                    .shared
                    .done
                    .wait(s)
                    .unwrap_or_else(PoisonError::into_inner);
            }
            s.job = None;
            s.panic.take()
        };
        if let Err(p) = mine {
            resume_unwind(p);
        }
        if let Some(p) = panic {
            resume_unwind(p);
        }
    }

    /// Calls `f` on consecutive ranges of `0..len`, each `chunk` long (the last shorter), each
    /// exactly once, dealt round-robin over the pool's threads (the same chunks to the same
    /// thread for the same `len` and `chunk`). `chunk` of 0 is taken as 1. Runs on the caller
    /// alone (chunk after chunk) when there is one chunk or one thread.
    pub fn for_each_chunk(&self, len: usize, chunk: usize, f: impl Fn(Range<usize>) + Sync) {
        let chunk = chunk.max(1);
        if len == 0 {
            return;
        }
        if self.workers.is_empty() || len <= chunk {
            for start in (0..len).step_by(chunk) {
                f(start..(start + chunk).min(len));
            }
            return;
        }
        let stride = chunk * self.threads();
        self.run(&|t| {
            let mut start = t * chunk;
            while start < len {
                f(start..(start + chunk).min(len));
                start += stride;
            }
        });
    }

    /// Calls `f(i, &mut column[i])` for every row of `column`, in chunks of
    /// [`ForkJoinPool::chunk_size`]`(len, min)` spread over the pool: the loop of a system that
    /// writes one component column and reads others by row index.
    pub(crate) fn for_each_row_mut<T: Send>(
        &self,
        column: &mut [T],
        min: usize,
        f: impl Fn(usize, &mut T) + Sync,
    ) {
        let len = column.len();
        let split = SplitMut::new(column);
        self.for_each_chunk(len, self.chunk_size(len, min), |r| {
            // SAFETY: the ranges of one `for_each_chunk` are disjoint.
            let part = unsafe { split.part(r.clone()) };
            for (i, x) in r.zip(part) {
                f(i, x);
            }
        });
    }

    /// A chunk size that gives each thread about four chunks of `len` items (for balance),
    /// and at least `min` items per chunk (so the per-chunk cost stays small).
    pub fn chunk_size(&self, len: usize, min: usize) -> usize {
        len.div_ceil(self.threads() * 4).max(min).max(1)
    }
}

impl Drop for ForkJoinPool {
    fn drop(&mut self) {
        {
            let mut s = self.shared.lock();
            s.shutdown = true;
            self.shared.work.notify_all();
        }
        for w in self.workers.drain(..) {
            let _ = w.join();
        }
    }
}

fn worker(shared: &Shared, index: usize) {
    let mut seen = 0u64;
    loop {
        let job = {
            let mut s = shared.lock();
            loop {
                if s.shutdown {
                    return;
                }
                if s.generation != seen
                    && let Some(job) = s.job
                {
                    seen = s.generation;
                    break job;
                }
                s = shared.work.wait(s).unwrap_or_else(PoisonError::into_inner);
            }
        };
        // SAFETY: the caller of `run` keeps the job alive until `active` reaches 0 below.
        let result = catch_unwind(AssertUnwindSafe(|| unsafe { (*job.0)(index) }));
        let mut s = shared.lock();
        if let Err(p) = result
            && s.panic.is_none()
        {
            s.panic = Some(p);
        }
        s.active -= 1;
        if s.active == 0 {
            shared.done.notify_all();
        }
    }
}

/// A mutable slice handed to the chunks of one [`ForkJoinPool::for_each_chunk`] call, each
/// taking its own sub-range.
pub(crate) struct SplitMut<'a, T> {
    ptr: *mut T,
    len: usize,
    _slice: std::marker::PhantomData<&'a mut [T]>,
}

// SAFETY: it hands out disjoint `&mut` sub-slices only (see `part`), so sharing it between
// threads is sharing `&mut [T]` pieces, which needs `T: Send`.
unsafe impl<T: Send> Sync for SplitMut<'_, T> {}
// SAFETY: as above.
unsafe impl<T: Send> Send for SplitMut<'_, T> {}

impl<'a, T> SplitMut<'a, T> {
    /// Wraps `slice` for splitting.
    pub(crate) fn new(slice: &'a mut [T]) -> Self {
        Self {
            ptr: slice.as_mut_ptr(),
            len: slice.len(),
            _slice: std::marker::PhantomData,
        }
    }

    /// Length of the whole slice.
    pub(crate) fn len(&self) -> usize {
        self.len
    }

    /// The sub-slice `range`.
    ///
    /// # Safety
    /// No two live results may overlap: call it with the distinct ranges of one
    /// `for_each_chunk` (each range once).
    ///
    /// # Panics
    /// When `range` is not inside the slice.
    #[allow(clippy::mut_from_ref)]
    pub(crate) unsafe fn part(&self, range: Range<usize>) -> &'a mut [T] {
        assert!(range.start <= range.end && range.end <= self.len);
        // SAFETY: in bounds (checked); disjoint from every other live part (the caller's
        // contract); the lifetime is the wrapped borrow's.
        unsafe { std::slice::from_raw_parts_mut(self.ptr.add(range.start), range.len()) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

    #[test]
    fn every_index_once_for_any_thread_count_and_chunk() {
        for threads in [1, 2, 3, 5] {
            let pool = ForkJoinPool::new(threads);
            assert_eq!(pool.threads(), threads);
            for (len, chunk) in [(0, 4), (1, 1), (7, 3), (100, 1), (1000, 17), (64, 0)] {
                let hits: Vec<AtomicUsize> = (0..len).map(|_| AtomicUsize::new(0)).collect();
                pool.for_each_chunk(len, chunk, |r| {
                    assert!(r.len() <= chunk.max(1) && !r.is_empty());
                    for i in r {
                        hits[i].fetch_add(1, Ordering::Relaxed);
                    }
                });
                assert!(
                    hits.iter().all(|h| h.load(Ordering::Relaxed) == 1),
                    "threads {threads}, len {len}, chunk {chunk}"
                );
            }
        }
    }

    #[test]
    fn split_parts_write_disjoint_ranges() {
        let pool = ForkJoinPool::new(2);
        let mut v = vec![0u64; 1003];
        let split = SplitMut::new(&mut v);
        pool.for_each_chunk(1003, 10, |r| {
            // SAFETY: the ranges of one for_each_chunk are disjoint.
            let part = unsafe { split.part(r.clone()) };
            for (x, i) in part.iter_mut().zip(r) {
                *x = i as u64 * 3;
            }
        });
        assert!(v.iter().enumerate().all(|(i, &x)| x == i as u64 * 3));
    }

    #[test]
    fn a_panicking_chunk_is_resumed_on_the_caller_and_the_pool_survives() {
        let pool = ForkJoinPool::new(2);
        let done = AtomicUsize::new(0);
        let r = catch_unwind(AssertUnwindSafe(|| {
            pool.for_each_chunk(100, 1, |r| {
                if r.start == 57 {
                    panic!("chunk 57");
                }
                done.fetch_add(1, Ordering::Relaxed);
            })
        }));
        assert!(r.is_err());
        // Chunks of the other thread all ran (57 is odd: the worker's).
        assert!(done.load(Ordering::Relaxed) >= 50);
        let sum = AtomicUsize::new(0);
        pool.for_each_chunk(10, 1, |r| {
            sum.fetch_add(r.start, Ordering::Relaxed);
        });
        assert_eq!(sum.load(Ordering::Relaxed), 45);
    }

    #[test]
    fn chunks_go_to_the_same_thread_every_time() {
        let pool = ForkJoinPool::new(2);
        let owners = || {
            let seen: Vec<Mutex<Option<std::thread::ThreadId>>> =
                (0..10).map(|_| Mutex::new(None)).collect();
            pool.for_each_chunk(100, 10, |r| {
                *seen[r.start / 10].lock().unwrap() = Some(std::thread::current().id());
            });
            seen.into_iter()
                .map(|m| m.into_inner().unwrap().unwrap())
                .collect::<Vec<_>>()
        };
        let first = owners();
        assert_eq!(
            first[0],
            std::thread::current().id(),
            "chunk 0 is the caller's"
        );
        assert_ne!(first[1], first[0], "chunk 1 is the worker's");
        for _ in 0..20 {
            assert_eq!(owners(), first);
        }
    }

    #[test]
    fn many_jobs_in_a_row() {
        let pool = ForkJoinPool::new(3);
        let total = AtomicUsize::new(0);
        for _ in 0..2000 {
            pool.for_each_chunk(8, 1, |r| {
                total.fetch_add(r.len(), Ordering::Relaxed);
            });
        }
        assert_eq!(total.load(Ordering::Relaxed), 16000);
    }
}
