//! `nanoindent-core`: the vocabulary shared by every scale of `nanoindent`.
//!
//! Units (LAMMPS "metal": Å, eV, ps, amu, K), small 2D vector and tensor types, the 2D triangular
//! lattice of the Cu (111) plane with its three slip systems, and counter-based random streams that
//! make runs reproducible for any thread or process count.

pub mod geometry;
pub mod lattice;
pub mod rng;
pub mod units;

pub use geometry::{Mat2, Sym2, Vec2};
pub use lattice::{SlipSystem, TriangularLattice};
