//! Cuts of a row of stripes into contiguous ranges, one per process, that even out the work.

/// The stripe bounds of `size` ranks (rank r takes stripes `bounds[r]..bounds[r + 1]`) for
/// stripes of work `work`, where a rank whose first stripe is s also does the work `extra(s)`
/// (of the stripe before s, whose pairs or points reach into s): the largest share, own stripes
/// and that, is as small as a greedy cut from the first stripe can make it.
pub fn balanced_cut(work: &[u64], size: usize, extra: impl Fn(usize) -> u64) -> Vec<usize> {
    let n = work.len();
    // the greedy cut for a largest share `cap`: each rank takes stripes while its share fits
    let cut = |cap: u64| -> Option<Vec<usize>> {
        let mut bounds = vec![0];
        let mut s = 0;
        for _ in 0..size {
            let start = s;
            let mut share = 0;
            while s < n {
                let first = if s == start { extra(s) } else { 0 };
                if share + first + work[s] > cap && s > start {
                    break;
                }
                share += first + work[s];
                s += 1;
            }
            bounds.push(s);
        }
        (s == n).then_some(bounds)
    };
    let total: u64 = work.iter().sum();
    let (mut lo, mut hi) = (0, 2 * total + 1);
    // the smallest cap whose cut leaves no stripe over (it exists: a cap of 2·total fits all in
    // the first rank)
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        if cut(mid).is_some() { hi = mid } else { lo = mid + 1 }
    }
    cut(lo).expect("a cap of twice the total fits")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cut_evens_out_the_pairs_of_uneven_stripes() {
        // a heavy stripe at one end: a cut into equal numbers of stripes ([0, 4, 7]) would give
        // the first rank 70 units and the second 10 + 30
        let work = [40, 10, 10, 10, 10, 10, 10];
        let before = |s: usize| s.checked_sub(1).map_or(0, |b| work[b]);
        let bounds = balanced_cut(&work, 2, before);
        assert_eq!(bounds, [0, 3, 7], "{bounds:?}: 60 and 10 + 40");
        // the second rank computes the stripe before its own too
        let bounds = balanced_cut(&[10; 8], 2, |s| if s > 0 { 10 } else { 0 });
        assert_eq!(bounds, [0, 5, 8], "{bounds:?}");
        // or a part of it
        let bounds = balanced_cut(&[10; 8], 2, |s| if s > 0 { 4 } else { 0 });
        assert_eq!(bounds, [0, 4, 8], "{bounds:?}: 40 and 4 + 40");
        // more ranks than stripes: one each, the rest empty
        assert_eq!(balanced_cut(&[5, 5], 4, |s| if s > 0 { 5 } else { 0 }), [0, 1, 2, 2, 2]);
    }
}
