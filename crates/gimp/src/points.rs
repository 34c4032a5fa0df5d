//! Material points as structure of arrays.

use nanoindent_core::{Mat2, Sym2, Vec2};

/// Material points (Å, Å/ps, amu, Å², eV/Å²).
#[derive(Clone, Debug, Default)]
pub struct Points {
    /// Positions, Å.
    pub x: Vec<Vec2>,
    /// Velocities, Å/ps.
    pub v: Vec<Vec2>,
    /// Masses, amu.
    pub mass: Vec<f64>,
    /// Initial areas, Å².
    pub area0: Vec<f64>,
    /// Current areas, Å² (det F × initial).
    pub area: Vec<f64>,
    /// Stress, eV/Å² (2D, per layer).
    pub stress: Vec<Sym2>,
    /// Accumulated small strain (for the strain energy).
    pub strain: Vec<Sym2>,
    /// Deformation gradient.
    pub def_grad: Vec<Mat2>,
    /// Half-width of each point's domain (uGIMP keeps it fixed), Å.
    pub half_width: Vec<f64>,
    /// Prescribed external force on each point, eV/Å (e.g. a surface traction times the point's
    /// share of the surface; the superposition method's boundary data enter here).
    pub external_force: Vec<Vec2>,
}

impl Points {
    /// Points filling a rectangle `lo`–`hi` with `per_cell` × `per_cell` points per grid cell of
    /// size `h`, areal density `density` (amu/Å²).
    pub fn fill_rectangle(lo: Vec2, hi: Vec2, h: f64, per_cell: usize, density: f64) -> Points {
        let d = h / per_cell as f64;
        let nx = ((hi.x - lo.x) / d).round() as usize;
        let ny = ((hi.y - lo.y) / d).round() as usize;
        let mut p = Points::default();
        for j in 0..ny {
            for i in 0..nx {
                p.push(lo + Vec2::new((i as f64 + 0.5) * d, (j as f64 + 0.5) * d), d * d * density, d * d, 0.5 * d);
            }
        }
        p
    }

    /// Adds one point at rest, unstressed.
    pub fn push(&mut self, x: Vec2, mass: f64, area: f64, half_width: f64) {
        self.x.push(x);
        self.v.push(Vec2::ZERO);
        self.mass.push(mass);
        self.area0.push(area);
        self.area.push(area);
        self.stress.push(Sym2::ZERO);
        self.strain.push(Sym2::ZERO);
        self.def_grad.push(Mat2::IDENTITY);
        self.half_width.push(half_width);
        self.external_force.push(Vec2::ZERO);
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// True when there are no points.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Total momentum, amu·Å/ps.
    pub fn momentum(&self) -> Vec2 {
        self.v.iter().zip(&self.mass).fold(Vec2::ZERO, |a, (v, m)| a + *v * *m)
    }

    /// Kinetic energy, eV.
    pub fn kinetic_energy(&self) -> f64 {
        0.5 * self.v.iter().zip(&self.mass).map(|(v, m)| m * v.length_squared()).sum::<f64>()
            * nanoindent_core::units::MVV_TO_EV
    }
}
