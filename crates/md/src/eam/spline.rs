//! The tabulated cubic splines of LAMMPS `pair_style eam` (`PairEAM::interpolate`), reproduced
//! operation by operation so that our energies and forces equal LAMMPS's to round-off.
//!
//! A table of n values f_1…f_n on a uniform grid x_m = (m−1)Δ becomes, per interval m, seven
//! coefficients: the value ((c3 p + c4) p + c5) p + c6 and the derivative (c0 p + c1) p + c2 at the
//! fractional position p ∈ [0, 1]. The node slopes c5 are a 5-point (4th-order) finite difference
//! (one-sided at the two ends); c4, c3 make the cubic match values and slopes at both nodes.

/// Seven spline coefficients of one grid interval, LAMMPS layout: `[c0, c1, c2, c3, c4, c5, c6]`.
pub type Coeffs = [f64; 7];

/// Splines `f` (n ≥ 5 values on a grid of spacing `delta`) exactly as LAMMPS `interpolate`.
/// Element k of the result belongs to LAMMPS's 1-based index m = k + 1.
pub fn interpolate(f: &[f64], delta: f64) -> Vec<Coeffs> {
    let n = f.len();
    assert!(n >= 5, "a spline table needs at least 5 values");
    let mut s = vec![[0.0; 7]; n];
    for m in 0..n {
        s[m][6] = f[m];
    }
    s[0][5] = s[1][6] - s[0][6];
    s[1][5] = 0.5 * (s[2][6] - s[0][6]);
    s[n - 2][5] = 0.5 * (s[n - 1][6] - s[n - 3][6]);
    s[n - 1][5] = s[n - 1][6] - s[n - 2][6];
    for m in 2..n - 2 {
        s[m][5] = ((s[m - 2][6] - s[m + 2][6]) + 8.0 * (s[m + 1][6] - s[m - 1][6])) / 12.0;
    }
    for m in 0..n - 1 {
        s[m][4] = 3.0 * (s[m + 1][6] - s[m][6]) - 2.0 * s[m][5] - s[m + 1][5];
        s[m][3] = s[m][5] + s[m + 1][5] - 2.0 * (s[m + 1][6] - s[m][6]);
    }
    s[n - 1][4] = 0.0;
    s[n - 1][3] = 0.0;
    for c in s.iter_mut() {
        c[2] = c[5] / delta;
        c[1] = 2.0 * c[4] / delta;
        c[0] = 3.0 * c[3] / delta;
    }
    s
}

/// Value of an interval's cubic at fractional position `p`.
#[inline(always)]
pub fn value(c: &Coeffs, p: f64) -> f64 {
    ((c[3] * p + c[4]) * p + c[5]) * p + c[6]
}

/// Derivative (per unit of the tabulated variable) of an interval's cubic at `p`.
#[inline(always)]
pub fn derivative(c: &Coeffs, p: f64) -> f64 {
    (c[0] * p + c[1]) * p + c[2]
}

/// Interval index (0-based) and fractional position of `x` on a grid with `n` points and inverse
/// spacing `rdelta`, as LAMMPS computes them for r-tables: `p = x·rΔ + 1; m = min(int p, n−1);
/// p = min(p − m, 1)`.
#[inline(always)]
pub fn locate_r(x: f64, rdelta: f64, n: usize) -> (usize, f64) {
    let p = x * rdelta + 1.0;
    // min(int p, n−1) computed as int(min(p, n−1)), the same for x ≥ 0. The comparison forms
    // compile to `minsd`/`maxsd`, and a NaN or negative x still lands on an in-range index.
    let last = (n - 1) as f64;
    let clamped = if p < last { p } else { last };
    let clamped = if clamped > 1.0 { clamped } else { 1.0 };
    // SAFETY: `clamped` is finite and in [1, n−1], so this is exact truncation.
    let m = unsafe { clamped.to_int_unchecked::<i64>() };
    let frac = p - m as f64;
    let frac = if frac < 1.0 { frac } else { 1.0 };
    ((m - 1) as usize, frac)
}

/// As [`locate_r`] for the embedding table, which LAMMPS also clamps from below:
/// `m = max(1, min(int p, n−1))`.
#[inline(always)]
pub fn locate_rho(x: f64, rdelta: f64, n: usize) -> (usize, f64) {
    let p = x * rdelta + 1.0;
    let m = (p as i64).min(n as i64 - 1).max(1);
    let frac = (p - m as f64).min(1.0);
    ((m - 1) as usize, frac)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cubics_are_reproduced_exactly_inside_the_table() {
        // The 5-point slope is exact for polynomials up to degree 4 and the Hermite cubic is exact
        // for cubics, so a cubic table is reproduced (values and slopes) away from the ends.
        let d = 0.1;
        let f: Vec<f64> = (0..40)
            .map(|k| {
                let x = k as f64 * d;
                x * x * x - 2.0 * x + 1.0
            })
            .collect();
        let s = interpolate(&f, d);
        for &x in &[0.55, 1.234, 2.5, 3.1] {
            let (m, p) = locate_r(x, 1.0 / d, f.len());
            let exact = x * x * x - 2.0 * x + 1.0;
            assert!((value(&s[m], p) - exact).abs() < 1e-12, "x = {x}");
            assert!((derivative(&s[m], p) - (3.0 * x * x - 2.0)).abs() < 1e-10);
        }
    }

    #[test]
    fn values_and_slopes_are_continuous_at_nodes() {
        let d = 0.05;
        let f: Vec<f64> = (0..50).map(|k| (k as f64 * d).sin() * (-(k as f64) * d).exp()).collect();
        let s = interpolate(&f, d);
        for m in 0..48 {
            assert!((value(&s[m], 1.0) - value(&s[m + 1], 0.0)).abs() < 1e-14);
            assert!((derivative(&s[m], 1.0) - derivative(&s[m + 1], 0.0)).abs() < 1e-12);
        }
    }

    #[test]
    fn locating_clamps_at_the_table_end() {
        // beyond the table: last interval, p clamped to 1
        assert_eq!(locate_r(10.0, 1.0, 5), (3, 1.0));
        assert_eq!(locate_rho(-0.5, 1.0, 5).0, 0);
    }
}
