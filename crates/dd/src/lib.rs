//! `nanoindent-dd`: the mesoscale — discrete edge dislocations in a 2D isotropic elastic medium
//! (van der Giessen & Needleman, MSMSE 3:689, 1995): their infinite-medium stress and
//! displacement fields on the three slip systems of the triangular lattice, the Peach–Koehler
//! glide force, linear drag, annihilation, exits through free surfaces, obstacles and Frank–Read
//! point sources.
//!
//! Units as everywhere: Å, ps, and the 2D stresses of one atomic layer in eV/Å² (3D stress times
//! the layer thickness). The correction (hat) field that makes the boundary conditions hold is
//! solved by the continuum; this crate knows nothing of it and takes the hat stress at the cores
//! as an input.

pub mod dynamics;
pub mod field;

pub use dynamics::{Dislocation, Dislocations, Mobility, Obstacle, Source, State};
pub use field::{FieldSum, Isotropic};
