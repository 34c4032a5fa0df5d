//! The fields of a straight edge dislocation in an infinite isotropic medium, plane strain
//! (Hirth & Lothe, *Theory of Dislocations*, ch. 3), in the frame of its slip system.
//!
//! In the local frame (x along the slip direction s, y along the plane normal m = ẑ × s, Burgers
//! vector b s, D = μ b / (2π(1−ν))):
//! σxx = −D y (3x² + y²)/r⁴, σyy = D y (x² − y²)/r⁴, σxy = D x (x² − y²)/r⁴;
//! ux = (b/2π) [atan2(y, x) + x y / (2(1−ν) r²)],
//! uy = −(b/2π) [(1−2ν)/(4(1−ν)) ln(r²/r_ref²) + (x² − y²)/(4(1−ν) r²)].
//! The displacement jumps by b across its branch cut, the half line behind the core (local
//! x < 0); with σxx < 0 above the plane the extra half plane is on the +m side.
//! Inside the core radius r_c the stress uses max(r², r_c²) in its denominator (bounded, and zero
//! at the core itself, so that a dislocation exerts no force on itself) and the displacement is
//! that on the core radius in the same direction.

use nanoindent_core::{Sym2, Vec2};
use std::f64::consts::PI;

/// An isotropic 2D medium for dislocation fields: shear modulus (eV/Å², per layer) and
/// plane-strain Poisson ratio.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Isotropic {
    /// Shear modulus μ, eV/Å² (per layer).
    pub mu: f64,
    /// Poisson ratio ν (plane strain).
    pub nu: f64,
    /// Core radius r_c of the regularisation, Å.
    pub core_radius_a: f64,
    /// Radius at which the logarithmic part of u_y vanishes, Å.
    pub reference_radius_a: f64,
}

impl Isotropic {
    /// The medium of a 2D triangular lattice with stiffnesses C11, C12, C66 (eV/Å²): μ = C66,
    /// ν = C12 / (C11 + C12) (for the isotropic lattice λ = C12, μ = C66 = (C11 − C12)/2).
    pub fn from_stiffness(c11: f64, c12: f64, c66: f64, core_radius_a: f64) -> Self {
        Isotropic { mu: c66, nu: c12 / (c11 + c12), core_radius_a, reference_radius_a: core_radius_a }
    }

    /// D = μ b / (2π(1−ν)) for a Burgers vector of length `b` (Å), eV/Å.
    pub fn d(&self, b: f64) -> f64 {
        self.mu * b / (2.0 * PI * (1.0 - self.nu))
    }

    fn clamp(&self, x: f64, y: f64) -> (f64, f64, f64) {
        let r2 = x * x + y * y;
        let rc2 = self.core_radius_a * self.core_radius_a;
        if r2 >= rc2 {
            (x, y, r2)
        } else if r2 > 0.0 {
            let k = (rc2 / r2).sqrt();
            (x * k, y * k, rc2)
        } else {
            (self.core_radius_a, 0.0, rc2)
        }
    }

    /// Stress (xx, yy, xy) at local (x, y) of a dislocation with Burgers vector `b` e_x (b may be
    /// negative) at the origin, eV/Å².
    pub fn local_stress(&self, b: f64, x: f64, y: f64) -> Sym2 {
        let r2 = (x * x + y * y).max(self.core_radius_a * self.core_radius_a);
        let d = self.d(b) / (r2 * r2);
        Sym2::new(-d * y * (3.0 * x * x + y * y), d * y * (x * x - y * y), d * x * (x * x - y * y))
    }

    /// Displacement at local (x, y), Å (branch cut along the negative x axis).
    pub fn local_displacement(&self, b: f64, x: f64, y: f64) -> Vec2 {
        let (x, y, r2) = self.clamp(x, y);
        let nu = self.nu;
        let k = b / (2.0 * PI);
        let rr = self.reference_radius_a * self.reference_radius_a;
        Vec2::new(
            k * (y.atan2(x) + x * y / (2.0 * (1.0 - nu) * r2)),
            -k * ((1.0 - 2.0 * nu) / (4.0 * (1.0 - nu)) * (r2 / rr).ln() + (x * x - y * y) / (4.0 * (1.0 - nu) * r2)),
        )
    }

    /// Stress at `x` of a dislocation at `core` with slip direction `s` (unit) and Burgers
    /// vector `b` s, eV/Å².
    pub fn stress(&self, core: Vec2, s: Vec2, b: f64, x: Vec2) -> Sym2 {
        let m = s.perp();
        let r = x - core;
        let l = self.local_stress(b, r.dot(s), r.dot(m));
        rotate(l, s)
    }

    /// Displacement at `x` of that dislocation, Å; its branch cut is the half line from the core
    /// along −s.
    pub fn displacement(&self, core: Vec2, s: Vec2, b: f64, x: Vec2) -> Vec2 {
        let m = s.perp();
        let r = x - core;
        let u = self.local_displacement(b, r.dot(s), r.dot(m));
        s * u.x + m * u.y
    }
}

/// Many dislocations' stress fields summed at many points: per slip system the cores in that
/// system's frame (structure of arrays) and their D = μb/(2π(1−ν)); the sum is formed in each
/// system's frame and rotated once. (A dislocation described with s → −s and b → −b has the same
/// stress, so the branch cut does not enter.)
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct FieldSum {
    systems: Vec<SystemSum>,
    rc2: f64,
}

#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
struct SystemSum {
    s: Vec2,
    cx: Vec<f64>,
    cy: Vec<f64>,
    d: Vec<f64>,
}

impl FieldSum {
    /// Empties the sum for the slip directions `systems` of the medium `iso`.
    pub fn reset(&mut self, iso: &Isotropic, systems: &[Vec2]) {
        self.rc2 = iso.core_radius_a * iso.core_radius_a;
        self.systems.resize(systems.len(), SystemSum::default());
        for (sys, &s) in self.systems.iter_mut().zip(systems) {
            sys.s = s;
            sys.cx.clear();
            sys.cy.clear();
            sys.d.clear();
        }
    }

    /// Adds a dislocation at `core` on system `k` with D = `d` (signed), eV/Å.
    pub fn push(&mut self, k: usize, core: Vec2, d: f64) {
        let sys = &mut self.systems[k];
        sys.cx.push(core.dot(sys.s));
        sys.cy.push(core.dot(sys.s.perp()));
        sys.d.push(d);
    }

    /// The summed stress at `x`, eV/Å².
    pub fn stress(&self, x: Vec2) -> Sym2 {
        let mut total = Sym2::ZERO;
        for sys in &self.systems {
            if sys.d.is_empty() {
                continue;
            }
            let (px, py) = (x.dot(sys.s), x.dot(sys.s.perp()));
            let (mut xx, mut yy, mut xy) = (0.0, 0.0, 0.0);
            for ((&cx, &cy), &d) in sys.cx.iter().zip(&sys.cy).zip(&sys.d) {
                let (u, v) = (px - cx, py - cy);
                let (u2, v2) = (u * u, v * v);
                let r2 = (u2 + v2).max(self.rc2);
                let k = d / (r2 * r2);
                xx -= k * v * (3.0 * u2 + v2);
                yy += k * v * (u2 - v2);
                xy += k * u * (u2 - v2);
            }
            total += rotate(Sym2::new(xx, yy, xy), sys.s);
        }
        total
    }
}

/// A tensor given in the frame (s, m = ẑ × s) expressed in x, y.
pub fn rotate(l: Sym2, s: Vec2) -> Sym2 {
    let (c, sn) = (s.x, s.y);
    Sym2::new(
        c * c * l.xx - 2.0 * c * sn * l.xy + sn * sn * l.yy,
        sn * sn * l.xx + 2.0 * c * sn * l.xy + c * c * l.yy,
        c * sn * (l.xx - l.yy) + (c * c - sn * sn) * l.xy,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn medium() -> Isotropic {
        // the built-in Cu lattice: C11, C12, C66 in eV/Å²
        Isotropic::from_stiffness(5.17680, 2.78109, 1.19786, 0.5)
    }

    #[test]
    fn rotation_matches_the_tensor_transformation() {
        let l = Sym2::new(0.3, -0.7, 0.45);
        for deg in [0.0f64, 60.0, 120.0, 200.0] {
            let s = Vec2::new(deg.to_radians().cos(), deg.to_radians().sin());
            let r = nanoindent_core::Mat2::from_cols(s, s.perp());
            let full = r * l.to_mat2() * r.transpose();
            let got = rotate(l, s).to_mat2();
            assert!(got.abs_diff_eq(full, 1e-14), "{deg}°");
        }
    }

    #[test]
    fn the_stress_is_hookes_law_of_the_displacement_gradient_in_every_slip_system() {
        let iso = medium();
        let (mu, nu) = (iso.mu, iso.nu);
        let lambda = 2.0 * mu * nu / (1.0 - 2.0 * nu);
        let core = Vec2::new(3.0, -1.0);
        for deg in [0.0f64, 60.0, 120.0] {
            let s = Vec2::new(deg.to_radians().cos(), deg.to_radians().sin());
            for b in [2.44793, -2.44793] {
                for &(px, py) in &[(7.0, 4.0), (-5.0, 6.5), (2.0, -9.0), (-8.0, -3.0), (10.0, 0.7)] {
                    let x = Vec2::new(px, py);
                    // stay off the branch cut (local x < 0, y = 0)
                    let h = 1e-5;
                    let du = |e: Vec2| {
                        (iso.displacement(core, s, b, x + e * h) - iso.displacement(core, s, b, x - e * h)) / (2.0 * h)
                    };
                    let (ux, uy) = (du(Vec2::X), du(Vec2::Y));
                    let eps = Sym2::new(ux.x, uy.y, 0.5 * (uy.x + ux.y));
                    let sig = Sym2::new(
                        lambda * eps.trace() + 2.0 * mu * eps.xx,
                        lambda * eps.trace() + 2.0 * mu * eps.yy,
                        2.0 * mu * eps.xy,
                    );
                    let got = iso.stress(core, s, b, x);
                    assert!((got - sig).norm() < 1e-8 * iso.d(2.44793), "{deg}° b {b} at {x}: {got:?} vs {sig:?}");
                }
            }
        }
    }

    #[test]
    fn the_local_fields_are_those_of_hirth_and_lothe() {
        let iso = medium();
        let (b, x, y) = (2.5, 3.0, 4.0);
        let d = iso.mu * b / (2.0 * PI * (1.0 - iso.nu));
        let r4 = 625.0;
        let s = iso.local_stress(b, x, y);
        assert!((s.xx + d * 4.0 * (27.0 + 16.0) / r4).abs() < 1e-15);
        assert!((s.yy - d * 4.0 * (9.0 - 16.0) / r4).abs() < 1e-15);
        assert!((s.xy - d * 3.0 * (9.0 - 16.0) / r4).abs() < 1e-15);
        assert!(s.xx < 0.0, "compression above the slip plane (the extra half plane)");
        let u = iso.local_displacement(b, x, y);
        let nu = iso.nu;
        let ux = b / (2.0 * PI) * ((4.0f64).atan2(3.0) + 12.0 / (2.0 * (1.0 - nu) * 25.0));
        let uy = -b / (2.0 * PI)
            * ((1.0 - 2.0 * nu) / (4.0 * (1.0 - nu)) * (25.0f64 / 0.25).ln()
                + (9.0 - 16.0) / (4.0 * (1.0 - nu) * 25.0));
        assert!((u.x - ux).abs() < 1e-14 && (u.y - uy).abs() < 1e-14);
    }

    #[test]
    fn the_summed_fields_equal_the_single_ones_and_vanish_at_the_own_core() {
        let iso = medium();
        let systems: Vec<Vec2> =
            [0.0f64, 60.0, 120.0].iter().map(|d| Vec2::new(d.to_radians().cos(), d.to_radians().sin())).collect();
        let cores = [
            (Vec2::new(1.0, 2.0), 0, 2.4),
            (Vec2::new(-7.0, 5.0), 1, -2.4),
            (Vec2::new(4.0, -6.0), 2, 2.4),
            (Vec2::new(9.0, 9.0), 1, 2.4),
        ];
        let mut sum = FieldSum::default();
        sum.reset(&iso, &systems);
        for &(c, k, b) in &cores {
            sum.push(k, c, iso.d(b));
        }
        for x in [Vec2::new(3.0, 3.0), Vec2::new(-20.0, 1.0), Vec2::new(0.0, -15.0)] {
            let single = cores.iter().fold(Sym2::ZERO, |a, &(c, k, b)| a + iso.stress(c, systems[k], b, x));
            // and with the opposite description (s → −s, b → −b): the same stress
            let flipped = cores.iter().fold(Sym2::ZERO, |a, &(c, k, b)| a + iso.stress(c, -systems[k], -b, x));
            assert!((sum.stress(x) - single).norm() < 1e-14 && (flipped - single).norm() < 1e-14);
        }
        assert_eq!(iso.stress(Vec2::ZERO, systems[1], 2.4, Vec2::ZERO), Sym2::ZERO);
    }

    #[test]
    fn the_displacement_jumps_by_b_across_the_cut_only() {
        let iso = medium();
        let core = Vec2::new(1.0, 2.0);
        let b = 2.44793;
        for deg in [0.0f64, 60.0, 120.0] {
            let s = Vec2::new(deg.to_radians().cos(), deg.to_radians().sin());
            let m = s.perp();
            let e = 1e-9;
            for t in [-30.0, -5.0, -1.5] {
                // across the cut behind the core: a jump of b along s
                let p = core + s * t;
                let jump = iso.displacement(core, s, b, p + m * e) - iso.displacement(core, s, b, p - m * e);
                assert!((jump - s * b).length() < 1e-7, "{deg}° at {t}: {jump}");
            }
            for t in [1.5, 5.0, 30.0] {
                // ahead of the core: continuous
                let p = core + s * t;
                let jump = iso.displacement(core, s, b, p + m * e) - iso.displacement(core, s, b, p - m * e);
                assert!(jump.length() < 1e-7, "{deg}° ahead at {t}: {jump}");
            }
        }
    }
}
