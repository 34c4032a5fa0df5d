//! Analysis of load–depth curves.

/// Half-width of the depth window over which loads are averaged before looking for a drop, Å.
pub const DROP_SMOOTHING_A: f64 = 0.2;

/// How many noise standard deviations a fall of the smoothed load must exceed to count as a drop.
pub const DROP_NOISE_FACTOR: f64 = 3.0;

/// The first load drop of a load–depth curve sampled at increasing depths: after averaging the
/// load over ±[`DROP_SMOOTHING_A`] in depth (so that thermal or contact noise is not taken for a
/// drop), the first point where the load has fallen below its running maximum by more than 5 % of
/// it, 0.1 nN, and [`DROP_NOISE_FACTOR`] times the noise of the samples so far. The noise is
/// estimated from the median of the samples' absolute second differences (for white noise of
/// standard deviation σ on a smooth curve, 0.6745 √6 σ; the median leaves out the few kinks of
/// real events; counted from the first sample with a load, as the zero loads before it would
/// make the noise look like none): at 0 K it is far below the other two bounds, at 300 K it
/// keeps the thermal scatter of small loads from counting. The running maximum starts at
/// contact, the first sample from which the load stays nonzero over twice [`DROP_SMOOTHING_A`]:
/// a hot surface's atoms touch the tip now and then before it, and such a touch is no drop.
/// Returns the index of that maximum (the peak before the drop).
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
    // the first load, and contact: the load nonzero from there over the width of the window
    let first_load = loads_nn[..n].iter().position(|&l| l != 0.0).unwrap_or(n);
    let contact = (first_load..n)
        .find(|&k| {
            let window = depths_a[k..n].iter().take_while(|&&d| d <= depths_a[k] + 2.0 * DROP_SMOOTHING_A);
            window.zip(&loads_nn[k..n]).all(|(_, &l)| l != 0.0)
        })
        .unwrap_or(n);
    // the absolute second differences so far, from the first load, sorted
    let mut second: Vec<f64> = Vec::with_capacity(n);
    let mut best = contact;
    for k in first_load..n {
        if k >= first_load + 2 {
            let d2 = (loads_nn[k - 2] - 2.0 * loads_nn[k - 1] + loads_nn[k]).abs();
            let at = second.partition_point(|&v| v < d2);
            second.insert(at, d2);
        }
        if k < contact {
            continue;
        }
        let noise = if second.is_empty() { 0.0 } else { second[second.len() / 2] / (0.6745 * 6f64.sqrt()) };
        if smooth[k] > smooth[best] {
            best = k;
        }
        let peak = smooth[best];
        if peak > 0.0 && peak - smooth[k] > (0.05 * peak).max(0.1).max(DROP_NOISE_FACTOR * noise) {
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
        // a steady rise with a dip of 1.7 % (not a drop) and a fall of 7.5 % after the peak
        let mut l: Vec<f64> = (0..13).map(|k| 0.25 * k as f64).collect();
        l.extend([2.95, 3.25, 3.5, 3.75, 4.0, 3.7, 3.9]);
        let d: Vec<f64> = (0..l.len()).map(|k| k as f64).collect();
        assert_eq!(first_load_drop(&d, &l), Some(17));
        assert_eq!(first_load_drop(&d[..3], &l[..3]), None);
    }

    #[test]
    fn thermal_scatter_of_small_loads_is_not_a_drop_but_the_real_one_is() {
        // a load rising 2 nN/Å sampled every 0.36 Å (a 300 K run's output every 0.5 ps) with
        // white noise of 1 nN, dropping by 6 nN at 8 Å: the scatter beats 5 % of the small
        // loads near the start, not three times its own size
        let mut rng = crate::rng::Stream::new(7, 0);
        let d: Vec<f64> = (0..30).map(|k| 0.36 * k as f64).collect();
        let l: Vec<f64> = d.iter().map(|&x| 2.0 * x - if x > 8.0 { 6.0 } else { 0.0 } + rng.normal_pair().0).collect();
        let k = first_load_drop(&d, &l).expect("the drop at 8 Å");
        assert!((d[k] - 7.9).abs() < 0.4, "peak at {} Å", d[k]);
        // without the noise term the scatter is taken for a drop near the start
        let scatter_first = (3..n_before(&d, 8.0)).any(|j| {
            let best = (0..j).max_by(|&a, &b| l[a].total_cmp(&l[b])).unwrap();
            l[best] - l[j] > (0.05 * l[best]).max(0.1)
        });
        assert!(scatter_first, "the test's noise would fool the old criterion");
    }

    #[test]
    fn the_zero_loads_before_contact_do_not_hide_the_noise() {
        // a noisy rise sampled every 0.072 Å (every 0.1 ps at 72 m/s) after 2 Å of approach
        // with no load (the tip starts clear of a thermalised surface, and the surface moves):
        // the zeros must not count as noise-free samples
        let mut rng = crate::rng::Stream::new(7, 0);
        let d: Vec<f64> = (0..90).map(|k| 0.072 * k as f64 - 2.0).collect();
        let l: Vec<f64> =
            d.iter().map(|&x| if x <= 0.0 { 0.0 } else { (2.0 * x + rng.normal_pair().0).max(0.0) }).collect();
        assert_eq!(first_load_drop(&d, &l), None, "{l:?}");
    }

    #[test]
    fn touches_of_a_hot_surface_before_contact_are_not_a_drop() {
        // samples every 0.072 Å; before contact at 0 Å single atoms touch the tip for one
        // sample now and then (0.3–0.6 nN); then a steady rise to a drop of 20 % at 6 Å
        let d: Vec<f64> = (0..140).map(|k| 0.072 * k as f64 - 2.0).collect();
        let l: Vec<f64> = d
            .iter()
            .enumerate()
            .map(|(k, &x)| match x {
                _ if x <= 0.0 => [0.0, 0.0, 0.0, 0.0, 0.0, 0.8, 0.8, 0.0, 0.0, 0.6, 0.0][k % 11],
                _ if x < 6.0 => 0.2 + 2.0 * x,
                _ => 0.8 * (0.2 + 2.0 * x),
            })
            .collect();
        let k = first_load_drop(&d, &l).expect("the drop at 6 Å");
        assert!((d[k] - 6.0).abs() < 0.3, "peak at {} Å", d[k]);
        // the touches alone: no contact, no drop; though their smoothed load falls by more
        // than 0.1 nN and 5 % of its peak (with no noise: most second differences are zero)
        let touches_only: Vec<f64> = l.iter().zip(&d).map(|(&v, &x)| if x <= 0.0 { v } else { 0.0 }).collect();
        assert_eq!(first_load_drop(&d, &touches_only), None);
        let smooth: Vec<f64> = d
            .iter()
            .map(|&x| {
                let near: Vec<f64> =
                    (0..d.len()).filter(|&j| (d[j] - x).abs() <= DROP_SMOOTHING_A).map(|j| l[j]).collect();
                near.iter().sum::<f64>() / near.len() as f64
            })
            .collect();
        let before = n_before(&d, 0.0);
        let peak = (0..before).max_by(|&a, &b| smooth[a].total_cmp(&smooth[b])).unwrap();
        assert!((peak..before).any(|j| smooth[peak] - smooth[j] > (0.05 * smooth[peak]).max(0.1)), "{smooth:?}");
    }

    /// The number of samples of `d` below `x`.
    fn n_before(d: &[f64], x: f64) -> usize {
        d.iter().take_while(|&&v| v < x).count()
    }

    #[test]
    fn noise_narrower_than_the_window_is_not_a_drop() {
        let d: Vec<f64> = (0..400).map(|k| k as f64 * 0.02).collect();
        let l: Vec<f64> = d.iter().enumerate().map(|(k, x)| 2.0 * x + if k % 2 == 0 { 0.4 } else { -0.4 }).collect();
        assert_eq!(first_load_drop(&d, &l), None);
    }
}
