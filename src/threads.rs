//! The thread that steps a model, made one of rayon's workers.
//!
//! A step makes a few dozen parallel passes over particles and elements,
//! each a few hundred microseconds at 64². Called from a thread outside
//! rayon's pool, each pass is injected into the pool while the caller
//! sleeps until it is done: two futex round trips per pass (waking a worker,
//! then the caller), and the caller's core idle meanwhile. A caller that is
//! itself a worker of the pool runs its share of each pass and wakes only
//! the other workers. On this project's 2-core machine that took the §4
//! visco-elastic compression step at 64² from 7.7–8.8 to 6.3–6.7 ms and
//! the subduction step at 128 × 64 from 57–61 to 50 ms (medians over the
//! run; the README's speed section).
//!
//! The pools keep rayon's default size (`RAYON_NUM_THREADS`, else one
//! thread per core), the calling thread counted among them. Nothing here
//! changes a result: the passes split their work the same way.

use rayon::{ThreadPool, ThreadPoolBuildError, ThreadPoolBuilder};

/// Makes the calling thread a worker of rayon's global pool, for a process
/// that steps its models on its main thread (the command line); returns
/// whether it did. Must be called before anything else uses rayon; a pool
/// that already exists is an error, and the process then keeps that pool.
///
/// A pool of one thread is left as rayon makes it: with the caller as its
/// only worker, work that another thread (a recorder's) handed to the pool
/// would wait until the caller next made a parallel pass.
pub fn join_global_pool() -> Result<bool, ThreadPoolBuildError> {
    let threads = std::env::var("RAYON_NUM_THREADS")
        .ok()
        .and_then(|v| v.parse::<usize>().ok())
        .filter(|&n| n > 0)
        .or_else(|| std::thread::available_parallelism().ok().map(usize::from))
        .unwrap_or(1);
    if threads < 2 {
        return Ok(false);
    }
    ThreadPoolBuilder::new()
        .num_threads(threads)
        .use_current_thread()
        .build_global()?;
    Ok(true)
}

/// A pool of which the calling thread is a worker, for a thread that
/// steps a model on its own (the window's stepper): every parallel pass
/// the thread makes while the pool lives runs in it. rayon cannot take the
/// thread back out, so the pool's other threads stay (asleep) after the
/// thread ends: one such pool per stepping thread.
pub fn stepping_pool() -> Result<ThreadPool, ThreadPoolBuildError> {
    ThreadPoolBuilder::new()
        .thread_name(|i| format!("vepic-pass-{i}"))
        .use_current_thread()
        .build()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rayon::prelude::*;

    /// Parallel passes from a thread holding a stepping pool run in that
    /// pool, with the thread as its worker 0.
    #[test]
    fn stepping_pool_makes_the_caller_a_worker() {
        std::thread::spawn(|| {
            assert_eq!(rayon::current_thread_index(), None);
            let pool = stepping_pool().expect("pool");
            assert_eq!(rayon::current_thread_index(), Some(0));
            let sum: u64 = (0..10_000u64).into_par_iter().map(|i| i * i).sum();
            assert_eq!(sum, (0..10_000u64).map(|i| i * i).sum::<u64>());
            assert_eq!(rayon::current_num_threads(), pool.current_num_threads());
        })
        .join()
        .expect("stepping thread");
    }
}
