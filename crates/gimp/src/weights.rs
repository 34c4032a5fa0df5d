//! uGIMP weighting functions: S_ip = (1/V_p) ∫ χ_p N_i dx for a particle of half-width l_p ≤ h/2
//! and linear grid hats of spacing h (physics.md §1.1), and their 2D tensor products.

/// The 1D weight S(ξ) and its derivative dS/dx_p at ξ = x_p − x_i, for cell size `h` and particle
/// half-width `lp` (lp ≤ h/2).
#[inline(always)]
pub fn ugimp(xi: f64, h: f64, lp: f64) -> (f64, f64) {
    let a = xi.abs();
    let sign = if xi < 0.0 { -1.0 } else { 1.0 };
    if a < lp {
        (1.0 - (xi * xi + lp * lp) / (2.0 * h * lp), -xi / (h * lp))
    } else if a <= h - lp {
        (1.0 - a / h, -sign / h)
    } else if a < h + lp {
        let t = h + lp - a;
        (t * t / (4.0 * h * lp), -sign * t / (2.0 * h * lp))
    } else {
        (0.0, 0.0)
    }
}

/// The first of the three nodes of [`stencil`] for a particle at `x` on a grid with origin `x0`
/// and spacing `h`.
#[inline(always)]
pub fn first_node(x: f64, x0: f64, h: f64) -> i64 {
    let s = (x - x0) / h;
    let cell = nanoindent_core::floor::floor(s);
    // particles in the left half of a cell reach one node to the left, in the right half one to
    // the right (l_p ≤ h/2)
    if s - cell < 0.5 { cell as i64 - 1 } else { cell as i64 }
}

/// The (up to) three nodes a particle at `x` touches along one axis on a grid with origin `x0`
/// and spacing `h`: the first node index and the three (weight, derivative) pairs.
#[inline(always)]
pub fn stencil(x: f64, x0: f64, h: f64, lp: f64) -> (i64, [(f64, f64); 3]) {
    let first = first_node(x, x0, h);
    let mut w = [(0.0, 0.0); 3];
    for (k, slot) in w.iter_mut().enumerate() {
        let xi = x - (x0 + (first + k as i64) as f64 * h);
        *slot = ugimp(xi, h, lp);
    }
    (first, w)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_reference_table() {
        // physics.md §1.1, h = 1, l_p = 0.25
        let table = [
            (0.000, 0.875000, 0.0),
            (0.100, 0.855000, -0.400000),
            (0.250, 0.750000, -1.000000),
            (0.500, 0.500000, -1.000000),
            (0.750, 0.250000, -1.000000),
            (0.900, 0.122500, -0.700000),
            (1.000, 0.062500, -0.500000),
            (1.200, 0.002500, -0.100000),
            (1.250, 0.0, 0.0),
            (-0.600, 0.400000, 1.000000),
        ];
        for (xi, s, ds) in table {
            let (a, b) = ugimp(xi, 1.0, 0.25);
            assert!((a - s).abs() < 1e-12 && (b - ds).abs() < 1e-12, "ξ = {xi}: {a} {b}");
        }
    }

    #[test]
    fn partition_of_unity_and_linear_reproduction() {
        for &(h, lp) in &[(1.0, 0.25), (2.5, 1.25), (0.7, 0.1)] {
            for k in 0..500 {
                let x = -3.0 + k as f64 * 0.01371 * h;
                let (first, w) = stencil(x, 0.0, h, lp);
                let (mut s, mut ds, mut sx, mut dsx) = (0.0, 0.0, 0.0, 0.0);
                for (j, (a, b)) in w.iter().enumerate() {
                    let xi = (first + j as i64) as f64 * h;
                    s += a;
                    ds += b;
                    sx += a * xi;
                    dsx += b * xi;
                }
                assert!((s - 1.0).abs() < 1e-12 && ds.abs() < 1e-12, "x = {x}");
                assert!((sx - x).abs() < 1e-12 && (dsx - 1.0).abs() < 1e-12, "x = {x}");
            }
        }
    }

    #[test]
    fn weights_are_continuous_at_the_breakpoints() {
        let (h, lp) = (1.0, 0.25);
        for &b in &[lp, h - lp, h + lp] {
            let (s0, d0) = ugimp(b - 1e-10, h, lp);
            let (s1, d1) = ugimp(b + 1e-10, h, lp);
            assert!((s0 - s1).abs() < 1e-9 && (d0 - d1).abs() < 1e-8, "at {b}");
        }
    }
}
