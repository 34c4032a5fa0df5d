//! A uniform background grid: its geometry and its node arrays (structure of arrays).

use nanoindent_core::Vec2;

/// The geometry of a uniform grid of `nx` × `ny` nodes at spacing `h` (Å) from `origin`;
/// periodic directions wrap node nx to node 0 (then nx·h is the period).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridShape {
    /// Position of node (0, 0), Å.
    pub origin: Vec2,
    /// Node spacing, Å.
    pub h: f64,
    /// Nodes along x.
    pub nx: usize,
    /// Nodes along y.
    pub ny: usize,
    /// Periodicity in x and y.
    pub periodic: [bool; 2],
}

impl GridShape {
    /// Flat index of node (i, j), wrapping periodic directions; `None` outside a free direction.
    #[inline(always)]
    pub fn index(&self, i: i64, j: i64) -> Option<usize> {
        let wrap = |k: i64, n: usize, periodic: bool| -> Option<usize> {
            if periodic {
                Some(k.rem_euclid(n as i64) as usize)
            } else if k >= 0 && (k as usize) < n {
                Some(k as usize)
            } else {
                None
            }
        };
        Some(wrap(i, self.nx, self.periodic[0])? + self.nx * wrap(j, self.ny, self.periodic[1])?)
    }

    /// Position of node (i, j), Å.
    pub fn node_position(&self, i: usize, j: usize) -> Vec2 {
        self.origin + Vec2::new(i as f64, j as f64) * self.h
    }
}

/// A uniform background grid with its node arrays.
#[derive(Clone, Debug)]
pub struct Grid {
    /// Geometry.
    pub shape: GridShape,
    /// Nodal mass, amu.
    pub mass: Vec<f64>,
    /// Nodal momentum, amu·Å/ps.
    pub momentum: Vec<Vec2>,
    /// Nodal force, eV/Å.
    pub force: Vec<Vec2>,
    /// Nodal velocity, Å/ps.
    pub velocity: Vec<Vec2>,
    /// Nodes whose velocity is held at zero (fixed boundary).
    pub fixed: Vec<bool>,
}

impl Grid {
    /// A grid with all arrays zeroed and no fixed nodes.
    pub fn new(origin: Vec2, h: f64, nx: usize, ny: usize, periodic: [bool; 2]) -> Self {
        let n = nx * ny;
        Grid {
            shape: GridShape { origin, h, nx, ny, periodic },
            mass: vec![0.0; n],
            momentum: vec![Vec2::ZERO; n],
            force: vec![Vec2::ZERO; n],
            velocity: vec![Vec2::ZERO; n],
            fixed: vec![false; n],
        }
    }

    /// Zeroes mass, momentum and force.
    pub fn reset(&mut self) {
        self.mass.iter_mut().for_each(|m| *m = 0.0);
        self.momentum.iter_mut().for_each(|p| *p = Vec2::ZERO);
        self.force.iter_mut().for_each(|f| *f = Vec2::ZERO);
    }
}
