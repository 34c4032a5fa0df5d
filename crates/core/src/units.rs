//! Metal units (LAMMPS `units metal`): length Å, energy eV, time ps, mass amu (g/mol), temperature K.
//!
//! Everything inside the program is in these units; the constants below convert at the edges
//! (config input, output files). 2D quantities are per single atomic layer: a 2D stiffness or
//! 2D stress is a force per length of the layer, eV/Å².

/// Boltzmann constant, eV/K (CODATA 2018, as LAMMPS metal units).
pub const BOLTZMANN_EV_PER_K: f64 = 8.617343e-5;

/// Converts a force/mass ratio in eV/(Å·amu) to an acceleration in Å/ps² (LAMMPS `ftm2v` inverse).
pub const FORCE_OVER_MASS_TO_A_PER_PS2: f64 = 1.0 / 1.0364269e-4;

/// Converts m·v² with m in amu and v in Å/ps to eV (LAMMPS `mvv2e`).
pub const MVV_TO_EV: f64 = 1.0364269e-4;

/// One eV/Å of force in nN.
pub const EV_PER_A_TO_NN: f64 = 1.602176634;

/// One eV/Å² (2D stiffness or 2D stress of one layer) in N/m.
pub const EV_PER_A2_TO_N_PER_M: f64 = 16.02176634;

/// One eV/Å³ (3D stress) in GPa.
pub const EV_PER_A3_TO_GPA: f64 = 160.2176634;

/// One eV/Å³ in bar (LAMMPS metal pressure unit).
pub const EV_PER_A3_TO_BAR: f64 = 1.602176634e6;

/// One m/s in Å/ps.
pub const M_PER_S_TO_A_PER_PS: f64 = 0.01;

/// One fs in ps.
pub const FS_TO_PS: f64 = 1.0e-3;

/// One nm in Å.
pub const NM_TO_A: f64 = 10.0;

/// Hartree·Bohr product used by LAMMPS to turn funcfl effective charges Z(r) into r·φ(r), eV·Å.
/// LAMMPS uses exactly these rounded constants (27.2 eV, 0.529 Å); so do we.
pub const HARTREE_BOHR_EV_A: f64 = 27.2 * 0.529;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn force_mass_conversion_is_inverse_of_mvv2e() {
        assert!((FORCE_OVER_MASS_TO_A_PER_PS2 * MVV_TO_EV - 1.0).abs() < 1e-15);
        // 1 eV/(Å·amu) = 9648.53 Å/ps² (physics.md units table)
        assert!((FORCE_OVER_MASS_TO_A_PER_PS2 - 9648.53).abs() < 0.01);
    }

    #[test]
    fn stiffness_conversion_matches_force_conversion() {
        // 1 eV/Å² = 1 eV/Å per Å = 1.602 nN / 1e-10 m = 16.02 N/m
        assert!((EV_PER_A2_TO_N_PER_M - EV_PER_A_TO_NN * 10.0).abs() < 1e-12);
    }
}
