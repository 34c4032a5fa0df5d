//! Atoms as structure of arrays.

use nanoindent_core::{Sym2, Vec2};

/// The atoms of one species, one array per quantity (Å, Å/ps, eV/Å, eV).
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct Atoms {
    /// Identifiers (1-based, as written to files); stable under any reordering.
    pub id: Vec<u64>,
    /// Positions, Å.
    pub x: Vec<Vec2>,
    /// Velocities, Å/ps.
    pub v: Vec<Vec2>,
    /// Forces, eV/Å.
    pub f: Vec<Vec2>,
    /// Atoms held fixed by the integrator (e.g. the bottom rows of a slab).
    pub fixed: Vec<bool>,
    /// Per-atom potential energy, eV (F(ρ_i) + ½ Σ_j φ(r_ij)).
    pub energy: Vec<f64>,
    /// Per-atom virial stress times area, eV: s_i = −½ Σ_j r_ij ⊗ f_ij (sign of LAMMPS
    /// `compute stress/atom`, virial part: positive in tension). Filled only when requested.
    pub virial: Vec<Sym2>,
    /// Mass of every atom, amu.
    pub mass_amu: f64,
}

impl Atoms {
    /// Atoms at `positions`, at rest, none fixed, ids 1…N.
    pub fn new(positions: Vec<Vec2>, mass_amu: f64) -> Self {
        let n = positions.len();
        Atoms {
            id: (1..=n as u64).collect(),
            x: positions,
            v: vec![Vec2::ZERO; n],
            f: vec![Vec2::ZERO; n],
            fixed: vec![false; n],
            energy: vec![0.0; n],
            virial: Vec::new(),
            mass_amu,
        }
    }

    /// Number of atoms.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// True when there are no atoms.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Number of atoms the integrator moves.
    pub fn mobile_count(&self) -> usize {
        self.fixed.iter().filter(|f| !**f).count()
    }
}
