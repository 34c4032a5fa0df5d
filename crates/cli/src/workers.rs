//! Keeping the thread pool's other workers awake while a command runs.
//!
//! A time step runs some ten parallel loops of tens to hundreds of microseconds each, with short
//! serial stretches between them. Rayon's idle workers go to sleep after a few microseconds
//! without work, and waking a sleeping thread costs 30–100 µs on the virtual machines measured
//! (`docs/parallel.md`): at every loop the second thread would start late. While
//! [`with_workers_spinning`] runs a command, the other workers instead look for work without
//! pause (the "active" wait policy of OpenMP runtimes), so each loop is shared from its first
//! microsecond. The price is that the waiting workers keep their cores busy, which is right when
//! each worker has a core of its own (`--threads` defaults to that) and wrong on a shared machine
//! (`--wait sleep`).

use std::sync::atomic::{AtomicBool, Ordering};

/// How idle workers wait for the next parallel loop.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum WaitPolicy {
    /// Look for work without pause (for a core per worker).
    Spin,
    /// Rayon's own policy: sleep when idle, woken by the next loop.
    Sleep,
}

/// Whether some call of [`with_workers_spinning`] is running (the workers serve one at a time).
static SPINNING: AtomicBool = AtomicBool::new(false);

/// Sets a flag when dropped, also when unwinding from a panic.
struct SetOnDrop<'a>(&'a AtomicBool, bool);

impl Drop for SetOnDrop<'_> {
    fn drop(&mut self) {
        self.0.store(self.1, Ordering::Release);
    }
}

/// Runs `f` on this worker of the current pool while every other worker of the pool spins,
/// running any parallel work as soon as it appears, until `f` returns (or panics).
///
/// Runs `f` alone when there is nothing to keep awake: outside a pool, in a pool of one thread,
/// or inside another call (so calls from concurrent workers cannot wait on each other).
pub fn with_workers_spinning<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    let Some(me) = rayon::current_thread_index() else { return f() };
    if rayon::current_num_threads() < 2 || SPINNING.swap(true, Ordering::AcqRel) {
        return f();
    }
    let _free = SetOnDrop(&SPINNING, false);
    let stop = AtomicBool::new(false);
    rayon::in_place_scope(|scope| {
        // One job per worker, queued for that worker alone: no worker can pick up another's,
        // and this worker's own returns at once whenever it runs.
        scope.spawn_broadcast(|_, ctx| {
            if ctx.index() == me {
                return;
            }
            while !stop.load(Ordering::Acquire) {
                if rayon::yield_now() != Some(rayon::Yield::Executed) {
                    std::hint::spin_loop();
                }
            }
        });
        let _stop = SetOnDrop(&stop, true);
        f()
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rayon::prelude::*;

    fn pool(n: usize) -> rayon::ThreadPool {
        rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap()
    }

    #[test]
    fn parallel_loops_inside_give_the_same_results_and_use_the_other_workers() {
        let alone = pool(3).install(|| (0..100_000u64).into_par_iter().map(|i| i * i % 7).sum::<u64>());
        let (sum, workers) = pool(3).install(|| {
            with_workers_spinning(|| {
                let seen: std::collections::BTreeSet<usize> = (0..64)
                    .into_par_iter()
                    .map(|_| {
                        std::thread::sleep(std::time::Duration::from_millis(2));
                        rayon::current_thread_index().unwrap()
                    })
                    .collect();
                ((0..100_000u64).into_par_iter().map(|i| i * i % 7).sum::<u64>(), seen.len())
            })
        });
        assert_eq!(sum, alone);
        assert!(workers >= 2, "only {workers} worker(s) took part");
    }

    #[test]
    fn a_nested_call_and_a_single_thread_just_run() {
        assert_eq!(pool(1).install(|| with_workers_spinning(|| 7)), 7);
        assert_eq!(with_workers_spinning(|| 8), 8);
        assert_eq!(pool(2).install(|| with_workers_spinning(|| with_workers_spinning(|| 9))), 9);
    }

    #[test]
    fn a_panic_inside_releases_the_workers() {
        let p = pool(2);
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            p.install(|| with_workers_spinning(|| panic!("inside")))
        }));
        assert!(r.is_err());
        // the pool serves a new call: the spinning workers of the first have stopped
        assert_eq!(p.install(|| with_workers_spinning(|| (0..10).into_par_iter().sum::<i32>())), 45);
    }
}
