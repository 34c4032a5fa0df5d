//! A helper for deterministic parallel scatter loops.

/// A mutable slice that several threads may write through, each to indices no other thread
/// touches at the same time. The callers' colourings (stripes of atoms or of grid rows processed
/// in two phases) guarantee that; every use states why its indices are disjoint.
#[derive(Clone, Copy)]
pub struct SharedMut<T> {
    ptr: *mut T,
    len: usize,
}

// SAFETY: access is only through `get`, whose callers guarantee disjoint indices across threads.
unsafe impl<T: Send> Send for SharedMut<T> {}
unsafe impl<T: Send> Sync for SharedMut<T> {}

impl<T> SharedMut<T> {
    /// Wraps a slice for disjoint parallel writes.
    pub fn new(s: &mut [T]) -> Self {
        SharedMut { ptr: s.as_mut_ptr(), len: s.len() }
    }

    /// The element at `i`.
    ///
    /// # Safety
    /// `i` must be in bounds (checked in debug builds only: this sits in the hottest loops), and
    /// no other thread may access index `i` while the returned reference lives.
    #[inline(always)]
    #[allow(clippy::mut_from_ref)]
    pub unsafe fn get(&self, i: usize) -> &mut T {
        debug_assert!(i < self.len, "index {i} out of {}", self.len);
        // SAFETY: in bounds and exclusive by the caller's guarantee.
        unsafe { &mut *self.ptr.add(i) }
    }
}
