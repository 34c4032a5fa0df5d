//! The 2D triangular lattice of the Cu (111) plane and its slip systems.
//!
//! Close-packed rows run along x; rows are stacked in y at spacing (√3/2)·r0 and every other row is
//! shifted by r0/2. This is LAMMPS `lattice hex r0`. The three slip planes are the close-packed
//! directions at 0°, 60° and 120°; |b| = r0 and the slip-plane spacing is d = (√3/2)·r0.

use crate::Vec2;

/// A triangular lattice with nearest-neighbour distance `r0_a` (Å).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TriangularLattice {
    /// Nearest-neighbour distance, Å (the relaxed 2D value of the potential, never the 3D one).
    pub r0_a: f64,
}

impl TriangularLattice {
    /// A lattice with nearest-neighbour distance `r0_a` (Å).
    pub fn new(r0_a: f64) -> Self {
        TriangularLattice { r0_a }
    }

    /// Spacing between close-packed rows (and between slip planes), (√3/2)·r0, Å.
    pub fn row_spacing(&self) -> f64 {
        0.5 * 3f64.sqrt() * self.r0_a
    }

    /// Area per atom (√3/2)·r0², Å².
    pub fn area_per_atom(&self) -> f64 {
        0.5 * 3f64.sqrt() * self.r0_a * self.r0_a
    }

    /// Position of site (i, j): column i in row j, rows alternately shifted by r0/2.
    pub fn site(&self, i: i64, j: i64) -> Vec2 {
        let shift = if j.rem_euclid(2) == 1 { 0.5 } else { 0.0 };
        Vec2::new((i as f64 + shift) * self.r0_a, j as f64 * self.row_spacing())
    }

    /// Sites of a rectangular block of `nx` atoms per row and `ny` rows, row by row from the bottom
    /// (the lowest row at y = 0, the first atom of the lowest row at x = 0).
    pub fn block(&self, nx: usize, ny: usize) -> Vec<Vec2> {
        let mut out = Vec::with_capacity(nx * ny);
        for j in 0..ny as i64 {
            for i in 0..nx as i64 {
                out.push(self.site(i, j));
            }
        }
        out
    }

    /// The lattice vectors of all sites within `cutoff_a` of the origin (origin excluded), in a
    /// fixed order: rings of increasing index range, then by (j, i).
    pub fn neighbour_vectors(&self, cutoff_a: f64) -> Vec<Vec2> {
        let n = (cutoff_a / self.row_spacing()).ceil() as i64 + 2;
        let a1 = Vec2::new(self.r0_a, 0.0);
        let a2 = Vec2::new(0.5 * self.r0_a, self.row_spacing());
        let mut out = Vec::new();
        for j in -n..=n {
            for i in -n..=n {
                if i == 0 && j == 0 {
                    continue;
                }
                let r = a1 * i as f64 + a2 * j as f64;
                if r.length() < cutoff_a {
                    out.push(r);
                }
            }
        }
        out
    }

    /// The three slip systems at 0°, 60° and 120°.
    pub fn slip_systems(&self) -> [SlipSystem; 3] {
        [SlipSystem::new(0.0), SlipSystem::new(60.0), SlipSystem::new(120.0)]
    }
}

/// A slip system of the triangular lattice: slip direction s at `angle_deg` from x and plane normal m.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SlipSystem {
    /// Angle of the slip direction from the x axis, degrees (0, 60 or 120).
    pub angle_deg: f64,
    /// Unit slip direction s = (cos θ, sin θ).
    pub s: Vec2,
    /// Unit plane normal m = (−sin θ, cos θ).
    pub m: Vec2,
}

impl SlipSystem {
    /// The slip system whose slip direction is at `angle_deg` degrees from x.
    pub fn new(angle_deg: f64) -> Self {
        let t = angle_deg.to_radians();
        SlipSystem { angle_deg, s: Vec2::new(t.cos(), t.sin()), m: Vec2::new(-t.sin(), t.cos()) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shells_of_the_triangular_lattice() {
        let lat = TriangularLattice::new(2.5);
        // 6 at r0, 6 at √3 r0, 6 at 2 r0
        assert_eq!(lat.neighbour_vectors(2.6).len(), 6);
        assert_eq!(lat.neighbour_vectors(4.4).len(), 12);
        assert_eq!(lat.neighbour_vectors(5.1).len(), 18);
        for r in lat.neighbour_vectors(2.6) {
            assert!((r.length() - 2.5).abs() < 1e-12);
        }
    }

    #[test]
    fn slip_directions_are_nearest_neighbour_directions() {
        let lat = TriangularLattice::new(2.5);
        let nn = lat.neighbour_vectors(2.6);
        for sys in lat.slip_systems() {
            let b = sys.s * lat.r0_a;
            assert!(nn.iter().any(|r| (*r - b).length() < 1e-12));
            assert!(nn.iter().any(|r| (*r + b).length() < 1e-12));
            assert!(sys.s.dot(sys.m).abs() < 1e-15);
            // the slip-plane spacing is the row spacing for every system
            let d = nn.iter().map(|r| r.dot(sys.m).abs()).filter(|x| *x > 1e-9).fold(f64::MAX, f64::min);
            assert!((d - lat.row_spacing()).abs() < 1e-12);
        }
    }

    #[test]
    fn block_has_rows_along_x() {
        let lat = TriangularLattice::new(2.0);
        let b = lat.block(3, 2);
        assert_eq!(b.len(), 6);
        assert_eq!(b[1], Vec2::new(2.0, 0.0));
        assert!((b[3] - Vec2::new(1.0, 3f64.sqrt())).length() < 1e-15);
    }
}
