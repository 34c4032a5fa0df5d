//! 2D linear elasticity of one atomic layer, with the Cauchy–Born constants of the potential so
//! that the continuum is the same material as the atoms.

use nanoindent_core::{Mat2, Sym2};

/// A hyperelastic material: strain energy per reference area (eV/Å²) and Cauchy stress (eV/Å²,
/// per layer) as functions of the deformation gradient.
pub trait Hyperelastic: Send + Sync + std::fmt::Debug {
    /// (energy per reference area, Cauchy stress) at deformation gradient `f`.
    fn energy_and_stress(&self, f: Mat2) -> (f64, Sym2);
}

/// Isotropic-in-plane 2D elasticity: σxx = C11 εxx + C12 εyy, σyy = C12 εxx + C11 εyy,
/// σxy = 2 C66 εxy (eV/Å² per layer).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LinearElastic {
    /// C11, eV/Å².
    pub c11: f64,
    /// C12, eV/Å².
    pub c12: f64,
    /// C66, eV/Å².
    pub c66: f64,
    /// Areal mass density, amu/Å² (mass per atom / area per atom).
    pub density: f64,
}

impl LinearElastic {
    /// Stress increment for a strain increment.
    #[inline(always)]
    pub fn stress_increment(&self, de: Sym2) -> Sym2 {
        Sym2::new(self.c11 * de.xx + self.c12 * de.yy, self.c12 * de.xx + self.c11 * de.yy, 2.0 * self.c66 * de.xy)
    }

    /// The strain whose stress is `sigma` (the inverse of [`LinearElastic::stress_increment`]).
    pub fn strain_of(&self, sigma: Sym2) -> Sym2 {
        let det = self.c11 * self.c11 - self.c12 * self.c12;
        Sym2::new(
            (self.c11 * sigma.xx - self.c12 * sigma.yy) / det,
            (self.c11 * sigma.yy - self.c12 * sigma.xx) / det,
            sigma.xy / (2.0 * self.c66),
        )
    }

    /// Longitudinal wave speed √(C11/ρ), Å/ps.
    pub fn c_longitudinal(&self) -> f64 {
        (self.c11 / self.density * nanoindent_core::units::FORCE_OVER_MASS_TO_A_PER_PS2).sqrt()
    }

    /// Shear wave speed √(C66/ρ), Å/ps.
    pub fn c_shear(&self) -> f64 {
        (self.c66 / self.density * nanoindent_core::units::FORCE_OVER_MASS_TO_A_PER_PS2).sqrt()
    }

    /// Strain energy density ½ σ:ε for a small strain, eV/Å².
    pub fn energy_density(&self, e: Sym2) -> f64 {
        0.5 * self.stress_increment(e).ddot(&e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strain_of_inverts_the_stiffness() {
        let m = LinearElastic { c11: 5.2, c12: 2.8, c66: 1.2, density: 12.0 };
        let e = Sym2::new(0.01, -0.004, 0.003);
        let back = m.strain_of(m.stress_increment(e));
        assert!((back.xx - e.xx).abs() + (back.yy - e.yy).abs() + (back.xy - e.xy).abs() < 1e-15, "{back:?}");
    }
}
