//! Communication between the processes of one run (MPI ranks), behind a small trait so that the
//! default build needs no MPI.
//!
//! The scheme it serves (see `docs/parallel.md`): every process holds the whole model and takes the
//! same decisions; the costly per-atom work is split by the spatial stripes of the neighbour list,
//! and each process hands the results for its own stripes to all others. So the trait needs
//! only a gather to all and an agreement on a flag.

use std::sync::{Arc, Condvar, Mutex};

/// The processes of one run.
pub trait Comm: Send + Sync + std::fmt::Debug {
    /// This process's number, 0-based.
    fn rank(&self) -> usize;
    /// Number of processes.
    fn size(&self) -> usize;
    /// Every process's `local` concatenated in rank order into `out` (on every process);
    /// `counts[r]` is the length of rank r's part, the same on all processes, summing to `out.len()`.
    fn all_gather(&self, local: &[f64], counts: &[usize], out: &mut [f64]);
    /// True on every process if `flag` is true on any.
    fn any(&self, flag: bool) -> bool;
}

/// One process: nothing to exchange.
#[derive(Clone, Copy, Debug, Default)]
pub struct Serial;

impl Comm for Serial {
    fn rank(&self) -> usize {
        0
    }
    fn size(&self) -> usize {
        1
    }
    fn all_gather(&self, local: &[f64], counts: &[usize], out: &mut [f64]) {
        assert_eq!(counts, [local.len()], "one process gathers only its own part");
        out.copy_from_slice(local);
    }
    fn any(&self, flag: bool) -> bool {
        flag
    }
}

/// Processes played by threads of one program (for tests of the decomposition without MPI).
/// A member that panics breaks the group: the others panic at their next call instead of
/// waiting for it for ever.
#[derive(Debug)]
pub struct ThreadGroup {
    rank: usize,
    shared: Arc<GroupShared>,
}

#[derive(Debug)]
struct GroupShared {
    size: usize,
    barrier: GroupBarrier,
    parts: Mutex<Vec<Vec<f64>>>,
    flags: Mutex<Vec<bool>>,
}

/// A barrier for the members of a group that a panicking member breaks.
#[derive(Debug, Default)]
struct GroupBarrier {
    /// Members arrived in this round, rounds completed, and whether a member panicked.
    state: Mutex<(usize, u64, bool)>,
    turn: Condvar,
}

impl GroupBarrier {
    /// Waits until all `size` members have arrived; panics if a member panicked.
    fn wait(&self, size: usize) {
        const BROKEN: &str = "another member of the thread group panicked";
        let mut st = self.state.lock().unwrap_or_else(|e| e.into_inner());
        assert!(!st.2, "{BROKEN}");
        let round = st.1;
        st.0 += 1;
        if st.0 == size {
            (st.0, st.1) = (0, round + 1);
            self.turn.notify_all();
            return;
        }
        while st.1 == round && !st.2 {
            st = self.turn.wait(st).unwrap_or_else(|e| e.into_inner());
        }
        assert!(!st.2, "{BROKEN}");
    }

    /// Marks the group broken and wakes every member waiting.
    fn break_up(&self) {
        self.state.lock().unwrap_or_else(|e| e.into_inner()).2 = true;
        self.turn.notify_all();
    }
}

impl ThreadGroup {
    /// `size` members, one per thread that will use it (each must take part in every call).
    pub fn new(size: usize) -> Vec<ThreadGroup> {
        let shared = Arc::new(GroupShared {
            size,
            barrier: GroupBarrier::default(),
            parts: Mutex::new(vec![Vec::new(); size]),
            flags: Mutex::new(vec![false; size]),
        });
        (0..size).map(|rank| ThreadGroup { rank, shared: shared.clone() }).collect()
    }
}

impl Drop for ThreadGroup {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.shared.barrier.break_up();
        }
    }
}

impl Comm for ThreadGroup {
    fn rank(&self) -> usize {
        self.rank
    }
    fn size(&self) -> usize {
        self.shared.size
    }
    fn all_gather(&self, local: &[f64], counts: &[usize], out: &mut [f64]) {
        assert_eq!(counts[self.rank], local.len(), "rank {}: part length", self.rank);
        self.shared.parts.lock().expect("group lock")[self.rank] = local.to_vec();
        self.shared.barrier.wait(self.shared.size);
        {
            let parts = self.shared.parts.lock().expect("group lock");
            let mut at = 0;
            for (p, &n) in parts.iter().zip(counts) {
                assert_eq!(p.len(), n, "a rank's part has another length than counted");
                out[at..at + n].copy_from_slice(p);
                at += n;
            }
        }
        // nobody writes the next call's part before all have read this one
        self.shared.barrier.wait(self.shared.size);
    }
    fn any(&self, flag: bool) -> bool {
        self.shared.flags.lock().expect("group lock")[self.rank] = flag;
        self.shared.barrier.wait(self.shared.size);
        let any = self.shared.flags.lock().expect("group lock").iter().any(|&f| f);
        self.shared.barrier.wait(self.shared.size);
        any
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_thread_group_gathers_in_rank_order_and_agrees_on_flags() {
        let group = ThreadGroup::new(3);
        let results: Vec<(Vec<f64>, bool, bool)> = std::thread::scope(|s| {
            let handles: Vec<_> = group
                .iter()
                .map(|c| {
                    s.spawn(move || {
                        let r = c.rank();
                        let local: Vec<f64> = (0..r + 1).map(|k| (10 * r + k) as f64).collect();
                        let mut out = vec![0.0; 6];
                        c.all_gather(&local, &[1, 2, 3], &mut out);
                        (out, c.any(r == 2), c.any(false))
                    })
                })
                .collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        });
        for (out, any, none) in results {
            assert_eq!(out, [0.0, 10.0, 11.0, 20.0, 21.0, 22.0]);
            assert!(any);
            assert!(!none);
        }
    }

    #[test]
    fn a_member_that_panics_makes_the_others_fail_instead_of_wait() {
        let outcomes: Vec<bool> = std::thread::scope(|sc| {
            let handles: Vec<_> = ThreadGroup::new(3)
                .into_iter()
                .map(|c| {
                    sc.spawn(move || {
                        let mut out = [0.0; 3];
                        c.all_gather(&[1.0], &[1, 1, 1], &mut out);
                        assert!(c.rank() != 1, "rank 1 fails after the first gather");
                        c.all_gather(&[2.0], &[1, 1, 1], &mut out);
                    })
                })
                .collect();
            handles.into_iter().map(|h| h.join().is_ok()).collect()
        });
        assert_eq!(outcomes, [false, false, false]);
    }

    #[test]
    fn serial_gathers_its_own_part() {
        let mut out = [0.0; 2];
        Serial.all_gather(&[1.0, 2.0], &[2], &mut out);
        assert_eq!(out, [1.0, 2.0]);
        assert!(Serial.any(true) && !Serial.any(false));
    }
}
