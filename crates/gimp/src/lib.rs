//! `nanoindent-gimp`: the continuum scale — the generalized interpolation material point method
//! (uGIMP, Bardenhagen & Kober 2004) in 2D, on a uniform background grid, with linear elasticity
//! in the 2D units of one atomic layer (stress and stiffness in eV/Å², density in amu/Å²).
//!
//! This version has one grid level; the structured multilevel refinement towards the MD region is
//! not written yet.

pub mod grid;
pub mod material;
pub mod points;
pub mod solver;
pub mod weights;

pub use grid::{Grid, GridShape};
pub use material::LinearElastic;
pub use points::Points;
pub use solver::{RigidIndenter, Scheme, Solver};
