//! Helpers for deterministic parallel loops.

pub(crate) use nanoindent_core::parallel::SharedMut;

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
