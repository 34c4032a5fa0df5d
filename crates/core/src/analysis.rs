//! Analysis of load–depth curves.

/// Half-width of the depth window over which loads are averaged before looking for a drop, Å.
pub const DROP_SMOOTHING_A: f64 = 0.2;

/// The first load drop of a load–depth curve sampled at increasing depths: after averaging the
/// load over ±[`DROP_SMOOTHING_A`] in depth (so that thermal or contact noise is not taken for a
/// drop), the first point where the load has fallen more than 5 % (and at least 0.1 nN) below its
/// running maximum. Returns the index of that maximum (the peak before the drop).
pub fn first_load_drop(depths_a: &[f64], loads_nn: &[f64]) -> Option<usize> {
    let n = depths_a.len().min(loads_nn.len());
    let mut smooth = Vec::with_capacity(n);
    let (mut lo, mut hi) = (0usize, 0usize);
    let mut sum = 0.0;
    for k in 0..n {
        while hi < n && depths_a[hi] <= depths_a[k] + DROP_SMOOTHING_A {
            sum += loads_nn[hi];
            hi += 1;
        }
        while depths_a[lo] < depths_a[k] - DROP_SMOOTHING_A {
            sum -= loads_nn[lo];
            lo += 1;
        }
        smooth.push(sum / (hi - lo) as f64);
    }
    let mut best = 0usize;
    for k in 0..n {
        if smooth[k] > smooth[best] {
            best = k;
        }
        let peak = smooth[best];
        if peak > 0.0 && peak - smooth[k] > (0.05 * peak).max(0.1) {
            return Some(best);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_drop_is_the_peak_before_a_five_percent_fall() {
        let d: Vec<f64> = (0..9).map(|k| k as f64).collect();
        let l = [0.0, 1.0, 2.0, 3.0, 2.95, 3.5, 4.0, 3.7, 3.9];
        assert_eq!(first_load_drop(&d, &l), Some(6));
        assert_eq!(first_load_drop(&d[..3], &l[..3]), None);
    }

    #[test]
    fn noise_narrower_than_the_window_is_not_a_drop() {
        let d: Vec<f64> = (0..400).map(|k| k as f64 * 0.02).collect();
        let l: Vec<f64> = d.iter().enumerate().map(|(k, x)| 2.0 * x + if k % 2 == 0 { 0.4 } else { -0.4 }).collect();
        assert_eq!(first_load_drop(&d, &l), None);
    }
}
