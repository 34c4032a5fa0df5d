//! `nanoindent-gimp`: the continuum scale — the generalized interpolation material point method
//! (uGIMP, Bardenhagen & Kober 2004) in 2D, on a uniform background grid, with linear elasticity
//! in the 2D units of one atomic layer (stress and stiffness in eV/Å², density in amu/Å²), on a
//! background grid of one level or of several levels refined towards a region (the MD region of
//! a coupled model) down to atomic cell size.

pub mod composite;
pub mod grid;
pub mod material;
pub mod points;
pub mod share;
pub mod solver;
pub mod weights;

pub use grid::{Grid, GridShape, Level, NodeKind};
pub use material::{Hyperelastic, LinearElastic};
pub use points::Points;
pub use share::ContinuumShare;
pub use solver::{RigidIndenter, Scheme, Solver};
