//! The thermal stress of the lattice: the mean stress of a periodic crystal held at its 0 K
//! spacing at a temperature T, measured by a short MD run.
//!
//! A hot crystal held at its 0 K spacing is in compression (its thermal pressure): free, it
//! expands by the thermal strain. A linear continuum made with the 0 K constants knows nothing of
//! it, so a continuum coupled to hot atoms holds them compressed and pulls them back to their 0 K
//! size; adding this stress to the continuum's makes it take the atoms' thermal expansion.

use crate::atoms::Atoms;
use crate::cauchy_born::LatticeProperties;
use crate::eam::Eam;
use crate::forces::ForceOptions;
use crate::neighbor::NeighborError;
use crate::simbox::SimBox;
use crate::system::{AtomScope, MdSystem, StepHooks};
use crate::thermostat::Thermostat;
use crate::velocity::create_velocities;
use nanoindent_core::units::MVV_TO_EV;
use nanoindent_core::{Sym2, TriangularLattice, Vec2};

/// How the thermal stress is measured: a periodic block of `nx` atoms per row and `ny` rows
/// (even), Langevin dynamics at the temperature with damping `damping_ps`, `settle_ps` before
/// the `sample_ps` over which the stress is averaged, time step `dt_ps`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThermalStressRun {
    /// Atoms per row.
    pub nx: usize,
    /// Rows (even, for a periodic triangular lattice).
    pub ny: usize,
    /// Langevin damping time, ps.
    pub damping_ps: f64,
    /// Time before sampling, ps.
    pub settle_ps: f64,
    /// Sampling time, ps.
    pub sample_ps: f64,
    /// MD time step, ps.
    pub dt_ps: f64,
}

impl Default for ThermalStressRun {
    /// 24 × 28 atoms, τ = 0.1 ps, 1 ps to settle, 6 ps of sampling, 2 fs: about 0.3 s on one
    /// core, and a standard error of the mean stress near 1e-4 eV/Å² at 300 K.
    fn default() -> Self {
        ThermalStressRun { nx: 24, ny: 28, damping_ps: 0.1, settle_ps: 1.0, sample_ps: 6.0, dt_ps: 0.002 }
    }
}

struct Hold(Thermostat);

impl StepHooks for Hold {
    fn post_force(&mut self, atoms: &mut Atoms, _scope: &AtomScope, dt_ps: f64, step: u64) -> f64 {
        self.0.post_force(atoms, dt_ps, step);
        0.0
    }
}

/// The mean stress (virial and kinetic parts, positive in tension), eV/Å² per layer, of a
/// periodic crystal of spacing `r0_a` (Å) at `temperature_k` (K), with noise seed `seed`.
/// Zero at 0 K if `r0_a` is the potential's relaxed spacing; negative (compressive) and
/// isotropic when hot.
pub fn lattice_thermal_stress(
    eam: &Eam,
    r0_a: f64,
    temperature_k: f64,
    seed: u64,
    run: ThermalStressRun,
) -> Result<Sym2, NeighborError> {
    let lat = TriangularLattice::new(r0_a);
    let size = Vec2::new(run.nx as f64 * r0_a, run.ny as f64 * lat.row_spacing());
    let bx = SimBox::new(Vec2::ZERO, size, [true, true]);
    let mut atoms = Atoms::new(lat.block(run.nx, run.ny), eam.mass_amu);
    create_velocities(&mut atoms, temperature_k, seed);
    let mut sys = MdSystem::new(atoms, bx, eam.clone(), 1.0, run.dt_ps)?;
    sys.options = ForceOptions { per_atom_energy: false, per_atom_virial: true };
    sys.compute_forces();
    let mut hold = Hold(Thermostat::Langevin { target_k: temperature_k, damping_ps: run.damping_ps, seed });
    let settle = (run.settle_ps / run.dt_ps).round() as usize;
    let sample = ((run.sample_ps / run.dt_ps).round() as usize).max(1);
    for _ in 0..settle {
        sys.step_with(&mut hold)?;
    }
    let area = size.x * size.y;
    let m = sys.atoms.mass_amu * MVV_TO_EV;
    let mut sum = Sym2::ZERO;
    for _ in 0..sample {
        sys.step_with(&mut hold)?;
        let a = &sys.atoms;
        let mut s = Sym2::ZERO;
        for (w, v) in a.virial.iter().zip(&a.v) {
            s = s + *w - Sym2::new(m * v.x * v.x, m * v.y * v.y, m * v.x * v.y);
        }
        sum += s * (1.0 / area);
    }
    Ok(sum * (1.0 / sample as f64))
}

/// The strain by which a crystal of `lattice`'s constants, free in the plane, relieves the
/// isotropic part of `stress` (eV/Å² per layer): −(σxx + σyy) / (2 (C11 + C12)); for the thermal
/// stress, the free thermal strain.
pub fn free_thermal_strain(stress: Sym2, lattice: &LatticeProperties) -> f64 {
    -0.5 * (stress.xx + stress.yy) / (lattice.c11 + lattice.c12)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cauchy_born::lattice_properties;
    use crate::eam::BUILTIN_ZJW04;

    #[test]
    fn a_cold_crystal_at_its_spacing_is_unstressed_and_a_hot_one_is_compressed_in_proportion_to_t() {
        let eam = Eam::load(BUILTIN_ZJW04).unwrap();
        let lat = lattice_properties(&eam);
        let run = ThermalStressRun::default();
        let cold = lattice_thermal_stress(&eam, lat.r0_a, 0.0, 1, run).unwrap();
        let s150 = lattice_thermal_stress(&eam, lat.r0_a, 150.0, 1, run).unwrap();
        let s300 = lattice_thermal_stress(&eam, lat.r0_a, 300.0, 2, run).unwrap();
        let thermal_strain = |s: Sym2| free_thermal_strain(s, &lat);
        println!(
            "0 K {cold:?}; 150 K {s150:?} (strain {:.2e}); 300 K {s300:?} (strain {:.2e})",
            thermal_strain(s150),
            thermal_strain(s300)
        );
        let scale = lat.c11 * 1e-3;
        assert!(cold.xx.abs().max(cold.yy.abs()).max(cold.xy.abs()) < 1e-6 * scale, "{cold:?}");
        // compressed, the same in every direction of the plane (the lattice is isotropic), no shear
        for s in [s150, s300] {
            assert!(s.xx < 0.0 && s.yy < 0.0, "{s:?}");
            assert!((s.xx - s.yy).abs() < 0.1 * s.xx.abs(), "{s:?}");
            assert!(s.xy.abs() < 0.05 * s.xx.abs(), "{s:?}");
        }
        // the classical crystal's thermal pressure grows in proportion to T (the quasi-harmonic
        // Grüneisen law; anharmonic corrections are small at these temperatures)
        let ratio = (s300.xx + s300.yy) / (s150.xx + s150.yy);
        assert!((ratio - 2.0).abs() < 0.2, "300 K over 150 K: {ratio}");
        // the thermal strain at 300 K is that of a pure-MD workpiece's free expansion: widening
        // the periodic box of a 40 nm × 25 nm workpiece at 300 K by 0.34 % left it unstressed
        // (measured here 3.34e-3)
        let e = thermal_strain(s300);
        assert!((e - 0.0034).abs() < 0.0004, "thermal strain {e}");
    }
}
