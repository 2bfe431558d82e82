//! The second stepping thread: a one-thread rayon pool whose thread is handed the second half
//! of each parallel job ([`StepPool::join`]) and kept spinning between jobs given in quick
//! succession ([`StepPool::keep_warm`]).
//!
//! A two-thread run alternates *chunks* of steps (both threads) with neighbour-list builds
//! (five parts on both threads, a few serial steps between them). Left to rayon, the pool's
//! thread falls asleep within microseconds of finishing a job, and the calling thread sleeps
//! on rayon's latch while it waits for the pool's half: on this project's virtual machines
//! each wake-up took 60–80 µs, twice per build, against a build of about 1 ms at N = 6400
//! (BENCHMARKS.md).
//! So the calling thread spins for the pool's half, and between the jobs of one build the
//! pool's thread spins on a job of its own until the next job is given (or for at most
//! [`WARM_LIMIT`], so that a slow build at large N, or a run that ends, leaves the core free).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// Spins before a waiting thread starts yielding its core: about 100 µs on this project's
/// machine (a `pause` takes about 50 ns on recent Intel cores), far above a normal wait at a
/// step's barrier (under a microsecond, rare stalls of tens), and short enough that when the
/// two threads must share one core (the other busy) a wait does not burn a whole time slice.
/// With `yes > /dev/null` on the other core, two threads ran 4.6e7 particle-steps/s with
/// 20 000 spins, 5.6–5.9e7 with 2 000, 3.2–3.8e7 with 200 (yielding that early hands the core
/// to the other process for a whole slice), one thread 8.6–8.8e7 (N = 6400).
pub(crate) const SPINS_BEFORE_YIELD: u32 = 2_000;

/// The longest the pool's thread spins waiting for the next job ([`StepPool::keep_warm`]).
pub(crate) const WARM_LIMIT: Duration = Duration::from_millis(2);

/// A one-thread rayon pool for the second stepping thread (module docs). Clones share the
/// thread.
#[derive(Clone, Debug)]
pub(crate) struct StepPool {
    pool: Arc<rayon::ThreadPool>,
    /// Incremented to end the spinning job of [`Self::keep_warm`].
    warm_generation: Arc<AtomicU64>,
}

/// Sets the flag when dropped, also when unwinding: the waiting thread then stops spinning
/// (and the panic reaches it through the rayon scope).
struct SetOnDrop<'a>(&'a AtomicBool);

impl Drop for SetOnDrop<'_> {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Release);
    }
}

impl StepPool {
    /// A pool of one thread named `dem-step`.
    pub(crate) fn new() -> Result<Self, rayon::ThreadPoolBuildError> {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).thread_name(|_| "dem-step".into()).build()?;
        Ok(Self { pool: Arc::new(pool), warm_generation: Arc::new(AtomicU64::new(0)) })
    }

    /// Runs `on_pool` on the pool's thread and `here` on the calling thread at once; returns
    /// both results when both are done. Ends a spinning [`Self::keep_warm`] job first; the
    /// calling thread spins (then yields) for the pool's half instead of sleeping.
    pub(crate) fn join<A, B, RA, RB>(&self, on_pool: A, here: B) -> (RA, RB)
    where
        A: FnOnce() -> RA + Send,
        B: FnOnce() -> RB,
        RA: Send,
    {
        let done = AtomicBool::new(false);
        let mut from_pool = None;
        let from_here = self.pool.in_place_scope(|scope| {
            let (done, from_pool) = (&done, &mut from_pool);
            scope.spawn(move |_| {
                let _done = SetOnDrop(done);
                *from_pool = Some(on_pool());
            });
            // The job is queued: the warm thread may leave its spin loop and take it.
            self.release_warm();
            let result = here();
            spin_until(done);
            result
        });
        (from_pool.expect("the pool's half ran (a panic there reaches this thread)"), from_here)
    }

    /// Keeps the pool's thread spinning until the next [`Self::join`] or
    /// [`Self::release_warm`], for at most [`WARM_LIMIT`]: for a job that follows within a
    /// millisecond or so (module docs).
    pub(crate) fn keep_warm(&self) {
        let generation = Arc::clone(&self.warm_generation);
        let mine = generation.load(Ordering::Acquire);
        self.pool.spawn(move || {
            let start = Instant::now();
            let mut spins = 0u32;
            while generation.load(Ordering::Acquire) == mine {
                std::hint::spin_loop();
                spins = spins.wrapping_add(1);
                if spins % 1024 == 0 && start.elapsed() > WARM_LIMIT {
                    break;
                }
            }
        });
    }

    /// Ends a spinning [`Self::keep_warm`] job (if any).
    pub(crate) fn release_warm(&self) {
        self.warm_generation.fetch_add(1, Ordering::AcqRel);
    }
}

/// A value alone on its cache lines (128 bytes: a line and the adjacent line the prefetcher
/// pairs with it), for data written by one thread while another writes its neighbour. The
/// two halves of a build's pair search pushed into adjacent `Vec` headers (their lengths
/// shared a line): each half then took about 40 % longer than alone.
#[derive(Clone, Debug, Default)]
#[repr(align(128))]
pub(crate) struct CacheLine<T>(pub(crate) T);

impl<T> std::ops::Deref for CacheLine<T> {
    type Target = T;
    fn deref(&self) -> &T {
        &self.0
    }
}

impl<T> std::ops::DerefMut for CacheLine<T> {
    fn deref_mut(&mut self) -> &mut T {
        &mut self.0
    }
}

/// Waits for `flag`, spinning, then yielding the core.
fn spin_until(flag: &AtomicBool) {
    let mut spins = 0u32;
    while !flag.load(Ordering::Acquire) {
        if spins < SPINS_BEFORE_YIELD {
            spins += 1;
            std::hint::spin_loop();
        } else {
            std::thread::yield_now();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn join_runs_both_halves_at_once_on_two_threads() {
        let pool = StepPool::new().unwrap();
        let name = || std::thread::current().name().map(String::from);
        for _ in 0..100 {
            pool.keep_warm();
            // Each half waits for the other to start: run one after the other on one thread,
            // they would never finish (the test would hang).
            let (started_pool, started_here) = (AtomicBool::new(false), AtomicBool::new(false));
            let (a, b) = pool.join(
                || {
                    started_pool.store(true, Ordering::Release);
                    spin_until(&started_here);
                    ((0..1000u64).sum::<u64>(), name())
                },
                || {
                    started_here.store(true, Ordering::Release);
                    spin_until(&started_pool);
                    ((0..100u64).sum::<u64>(), name())
                },
            );
            assert_eq!((a.0, b.0), (499_500, 4950));
            assert_eq!(a.1.as_deref(), Some("dem-step"));
            assert_ne!(b.1.as_deref(), Some("dem-step"));
        }
        pool.release_warm();
    }

    #[test]
    fn a_panic_on_the_calling_side_reaches_the_caller() {
        let pool = StepPool::new().unwrap();
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| pool.join(|| 1, || panic!("boom"))));
        assert!(outcome.is_err());
        assert_eq!(pool.join(|| 2, || 3), (2, 3));
    }

    #[test]
    fn a_panic_on_the_pool_reaches_the_caller() {
        let pool = StepPool::new().unwrap();
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| pool.join(|| panic!("boom"), || 1)));
        assert!(outcome.is_err());
        // The pool still works afterwards.
        assert_eq!(pool.join(|| 2, || 3), (2, 3));
    }

    #[test]
    fn a_warm_job_ends_by_itself() {
        let pool = StepPool::new().unwrap();
        pool.keep_warm();
        // Without a release the job queued behind the spinning one still runs (after at most
        // WARM_LIMIT): this would hang if the spinner did not end by itself.
        assert_eq!(pool.pool.install(|| 5), 5);
    }
}
