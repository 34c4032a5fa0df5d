//! The simulation box: periodic or free in each direction.

use nanoindent_core::Vec2;

/// An axis-aligned box, Å. A periodic direction wraps at `lo`/`hi`; a free direction has no walls
/// (its bounds are informative only).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SimBox {
    /// Lower corner, Å.
    pub lo: Vec2,
    /// Upper corner, Å.
    pub hi: Vec2,
    /// Periodicity in x and y.
    pub periodic: [bool; 2],
}

impl SimBox {
    /// A box from corners and periodicity.
    pub fn new(lo: Vec2, hi: Vec2, periodic: [bool; 2]) -> Self {
        SimBox { lo, hi, periodic }
    }

    /// Edge lengths, Å.
    pub fn lengths(&self) -> Vec2 {
        self.hi - self.lo
    }

    /// The periodic image shift of `(sx, sy)` box lengths, Å (zero along free directions).
    pub fn image_shift(&self, sx: i32, sy: i32) -> Vec2 {
        let l = self.lengths();
        Vec2::new(sx as f64 * l.x, sy as f64 * l.y)
    }

    /// Puts a position back into the box along periodic directions.
    #[inline]
    pub fn wrap(&self, p: &mut Vec2) {
        let l = self.lengths();
        if self.periodic[0] {
            while p.x < self.lo.x {
                p.x += l.x;
            }
            while p.x >= self.hi.x {
                p.x -= l.x;
            }
        }
        if self.periodic[1] {
            while p.y < self.lo.y {
                p.y += l.y;
            }
            while p.y >= self.hi.y {
                p.y -= l.y;
            }
        }
    }

    /// The shortest periodic image of a separation vector.
    pub fn minimum_image(&self, mut d: Vec2) -> Vec2 {
        let l = self.lengths();
        if self.periodic[0] {
            d.x -= l.x * (d.x / l.x).round();
        }
        if self.periodic[1] {
            d.y -= l.y * (d.y / l.y).round();
        }
        d
    }
}
