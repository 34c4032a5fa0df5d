//! `nanoindent-core`: the vocabulary shared by every scale of `nanoindent`.
//!
//! Units (LAMMPS "metal": Å, eV, ps, amu, K), small 2D vector and tensor types, the 2D triangular
//! lattice of the Cu (111) plane with its three slip systems, and counter-based random streams that
//! make runs reproducible for any thread or process count, and the `Comm` trait through which the
//! processes of one run exchange data.

pub mod analysis;
pub mod comm;
pub mod floor;
pub mod geometry;
pub mod indenter;
pub mod lattice;
pub mod parallel;
pub mod partition;
pub mod rng;
pub mod stages;
pub mod units;

pub use geometry::{Mat2, Sym2, Vec2};
pub use indenter::Shape;
pub use lattice::{SlipSystem, TriangularLattice};
pub use stages::{Motion, Stage, StageEnd};
