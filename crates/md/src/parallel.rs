//! Helpers for deterministic parallel loops.

/// A mutable slice that several threads may write through, each to indices no other thread
/// touches at the same time. The neighbour list's stripe colouring guarantees that for the pair
/// loops ([`crate::neighbor`]); every use states why its indices are disjoint.
#[derive(Clone, Copy)]
pub(crate) struct SharedMut<T> {
    ptr: *mut T,
    len: usize,
}

// SAFETY: access is only through `get`, whose callers guarantee disjoint indices across threads.
unsafe impl<T: Send> Send for SharedMut<T> {}
unsafe impl<T: Send> Sync for SharedMut<T> {}

impl<T> SharedMut<T> {
    /// Wraps a slice for disjoint parallel writes.
    pub(crate) fn new(s: &mut [T]) -> Self {
        SharedMut { ptr: s.as_mut_ptr(), len: s.len() }
    }

    /// The element at `i`.
    ///
    /// # Safety
    /// No other thread may access index `i` while the returned reference lives.
    #[inline(always)]
    #[allow(clippy::mut_from_ref)]
    pub(crate) unsafe fn get(&self, i: usize) -> &mut T {
        debug_assert!(i < self.len);
        // SAFETY: in bounds (checked in debug builds) and exclusive by the caller's guarantee.
        unsafe { &mut *self.ptr.add(i) }
    }
}

/// Size of the fixed chunks over which sums are reduced, so that a sum does not depend on how many
/// threads computed it.
pub(crate) const SUM_CHUNK: usize = 4096;

/// Σ f(i) for i in 0..n, reduced over fixed chunks in a fixed order (thread-count independent).
pub(crate) fn deterministic_sum(n: usize, f: impl Fn(usize) -> f64 + Sync) -> f64 {
    use rayon::prelude::*;
    let nchunks = n.div_ceil(SUM_CHUNK);
    let partial: Vec<f64> = (0..nchunks)
        .into_par_iter()
        .map(|c| {
            let mut s = 0.0;
            for i in c * SUM_CHUNK..((c + 1) * SUM_CHUNK).min(n) {
                s += f(i);
            }
            s
        })
        .collect();
    partial.iter().sum()
}
