//! `nanoindent-md`: a 2D molecular-dynamics engine for EAM metals.
//!
//! Atoms are held as structure-of-arrays ([`Atoms`]); neighbours come from cell lists plus half
//! Verlet lists with a skin ([`NeighborList`]); EAM forces are computed as LAMMPS computes them
//! ([`eam`], [`forces`]); time integration is velocity Verlet ([`integrate`]). Force and
//! neighbour loops run on rayon threads and give bitwise the same numbers for any thread count; with several processes (MPI ranks) each
//! computes the pairs of its own stripes of atoms and hands the results to the others
//! ([`decompose`]), and may integrate only its own and ghost atoms ([`MdSystem::partial`]), with
//! the same numbers again.

pub mod atoms;
pub mod cauchy_born;
pub mod centro;
pub mod contact;
pub mod decompose;
pub mod eam;
pub mod forces;
pub mod integrate;
pub mod minimize;
pub mod neighbor;
mod parallel;
pub mod simbox;
pub mod system;
pub mod thermal_stress;
pub mod thermostat;
pub mod velocity;

pub use atoms::Atoms;
pub use eam::Eam;
pub use forces::{EamForces, ForceOptions};
pub use neighbor::NeighborList;
pub use simbox::SimBox;
pub use system::{MdSystem, NoHooks, StepHooks};
