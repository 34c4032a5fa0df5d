//! Material points as structure of arrays.

use nanoindent_core::{Mat2, Sym2, Vec2};

/// Material points (Å, Å/ps, amu, Å², eV/Å²).
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct Points {
    /// Positions, Å.
    pub x: Vec<Vec2>,
    /// Velocities, Å/ps.
    pub v: Vec<Vec2>,
    /// Velocities the positions move with, Å/ps: the grid velocity at each point in the last
    /// step, or its moving average when the solver smooths the points' paths
    /// ([`crate::Solver::path_smoothing_ps`]).
    pub path_velocity: Vec<Vec2>,
    /// Masses, amu.
    pub mass: Vec<f64>,
    /// Initial areas, Å².
    pub area0: Vec<f64>,
    /// Current areas, Å² (det F × initial).
    pub area: Vec<f64>,
    /// Stress, eV/Å² (2D, per layer).
    pub stress: Vec<Sym2>,
    /// The viscous part of `stress` (included in it), eV/Å²: non-zero only when the solver has
    /// a viscosity.
    pub viscous_stress: Vec<Sym2>,
    /// Accumulated small strain (for the strain energy).
    pub strain: Vec<Sym2>,
    /// Deformation gradient.
    pub def_grad: Vec<Mat2>,
    /// Half-width of each point's domain (uGIMP keeps it fixed), Å.
    pub half_width: Vec<f64>,
    /// Prescribed external force on each point, eV/Å (e.g. a surface traction times the point's
    /// share of the surface; the superposition method's boundary data enter here).
    pub external_force: Vec<Vec2>,
    /// Grid level the point was made for (0 = coarsest; a point splits when it enters a finer
    /// level).
    pub level: Vec<u8>,
    /// Which edges of the filled rectangle the point's domain lies on (bits `SURFACE_LEFT`,
    /// `SURFACE_RIGHT`, `SURFACE_BOTTOM`, `SURFACE_TOP`); children keep the edges they share.
    pub surface: Vec<u8>,
}

/// `Points::surface` bit: on the left edge.
pub const SURFACE_LEFT: u8 = 1;
/// `Points::surface` bit: on the right edge.
pub const SURFACE_RIGHT: u8 = 2;
/// `Points::surface` bit: on the bottom edge.
pub const SURFACE_BOTTOM: u8 = 4;
/// `Points::surface` bit: on the top edge.
pub const SURFACE_TOP: u8 = 8;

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
                let k = p.len() - 1;
                p.surface[k] = if i == 0 { SURFACE_LEFT } else { 0 }
                    | if i + 1 == nx { SURFACE_RIGHT } else { 0 }
                    | if j == 0 { SURFACE_BOTTOM } else { 0 }
                    | if j + 1 == ny { SURFACE_TOP } else { 0 };
            }
        }
        p
    }

    /// Adds one point at rest, unstressed.
    pub fn push(&mut self, x: Vec2, mass: f64, area: f64, half_width: f64) {
        self.x.push(x);
        self.v.push(Vec2::ZERO);
        self.path_velocity.push(Vec2::ZERO);
        self.mass.push(mass);
        self.area0.push(area);
        self.area.push(area);
        self.stress.push(Sym2::ZERO);
        self.viscous_stress.push(Sym2::ZERO);
        self.strain.push(Sym2::ZERO);
        self.def_grad.push(Mat2::IDENTITY);
        self.half_width.push(half_width);
        self.external_force.push(Vec2::ZERO);
        self.level.push(0);
        self.surface.push(0);
    }

    /// Splits point `p` into four children of half its half-width at the centres of its domain's
    /// quarters, one level finer: each has a quarter of the mass, area and external force, and
    /// the parent's velocities, stress, strain and deformation gradient, so that mass, momentum,
    /// area and the area-weighted stress are conserved. The first child takes index `p`, the
    /// others are appended.
    pub fn split(&mut self, p: usize) {
        let l = 0.5 * self.half_width[p];
        let centre = self.x[p];
        self.mass[p] *= 0.25;
        self.area0[p] *= 0.25;
        self.area[p] *= 0.25;
        self.external_force[p] *= 0.25;
        self.half_width[p] = l;
        self.level[p] += 1;
        let offsets = [Vec2::new(-l, -l), Vec2::new(l, -l), Vec2::new(-l, l), Vec2::new(l, l)];
        // the edges each quarter shares with the parent
        let keep = [
            SURFACE_LEFT | SURFACE_BOTTOM,
            SURFACE_RIGHT | SURFACE_BOTTOM,
            SURFACE_LEFT | SURFACE_TOP,
            SURFACE_RIGHT | SURFACE_TOP,
        ];
        let surface = self.surface[p];
        self.x[p] = centre + offsets[0];
        self.surface[p] = surface & keep[0];
        for (d, &edges) in offsets[1..].iter().zip(&keep[1..]) {
            self.surface.push(surface & edges);
            self.x.push(centre + *d);
            self.v.push(self.v[p]);
            self.path_velocity.push(self.path_velocity[p]);
            self.mass.push(self.mass[p]);
            self.area0.push(self.area0[p]);
            self.area.push(self.area[p]);
            self.stress.push(self.stress[p]);
            self.viscous_stress.push(self.viscous_stress[p]);
            self.strain.push(self.strain[p]);
            self.def_grad.push(self.def_grad[p]);
            self.half_width.push(l);
            self.external_force.push(self.external_force[p]);
            self.level.push(self.level[p]);
        }
    }

    /// Keeps the points for which `keep(index)` holds (in order).
    pub fn retain(&mut self, keep: impl Fn(usize) -> bool) {
        let mask: Vec<bool> = (0..self.len()).map(keep).collect();
        fn filter<T>(v: &mut Vec<T>, mask: &[bool]) {
            let mut k = 0;
            v.retain(|_| {
                k += 1;
                mask[k - 1]
            });
        }
        filter(&mut self.x, &mask);
        filter(&mut self.v, &mask);
        filter(&mut self.path_velocity, &mask);
        filter(&mut self.mass, &mask);
        filter(&mut self.area0, &mask);
        filter(&mut self.area, &mask);
        filter(&mut self.stress, &mask);
        filter(&mut self.viscous_stress, &mask);
        filter(&mut self.strain, &mask);
        filter(&mut self.def_grad, &mask);
        filter(&mut self.half_width, &mask);
        filter(&mut self.external_force, &mask);
        filter(&mut self.level, &mask);
        filter(&mut self.surface, &mask);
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
        Self::kinetic_energy_of(&self.v, &self.mass)
    }

    /// Kinetic energy of velocities `v` and masses `mass`, eV, summed as
    /// [`Points::kinetic_energy`] sums.
    pub fn kinetic_energy_of(v: &[Vec2], mass: &[f64]) -> f64 {
        0.5 * v.iter().zip(mass).map(|(v, m)| m * v.length_squared()).sum::<f64>() * nanoindent_core::units::MVV_TO_EV
    }

    /// Appends every field of point `p` to `out` ([`PACKED_LEN`] numbers, exact: the small
    /// integers too), to hand the point to another process.
    pub fn pack(&self, p: usize, out: &mut Vec<f64>) {
        let (s, vs, e, f) = (self.stress[p], self.viscous_stress[p], self.strain[p], self.def_grad[p]);
        out.extend([self.x[p].x, self.x[p].y, self.v[p].x, self.v[p].y]);
        out.extend([self.path_velocity[p].x, self.path_velocity[p].y, self.mass[p], self.area0[p], self.area[p]]);
        out.extend([s.xx, s.yy, s.xy, vs.xx, vs.yy, vs.xy, e.xx, e.yy, e.xy]);
        out.extend(f.to_cols_array());
        out.extend([self.half_width[p], self.external_force[p].x, self.external_force[p].y]);
        out.extend([self.level[p] as f64, self.surface[p] as f64]);
    }

    /// Sets every field of point `p` from the [`PACKED_LEN`] numbers of [`Points::pack`].
    pub fn unpack(&mut self, p: usize, d: &[f64]) {
        assert_eq!(d.len(), PACKED_LEN, "a packed point has {PACKED_LEN} numbers");
        let sym = |k: usize| Sym2 { xx: d[k], yy: d[k + 1], xy: d[k + 2] };
        self.x[p] = Vec2::new(d[0], d[1]);
        self.v[p] = Vec2::new(d[2], d[3]);
        self.path_velocity[p] = Vec2::new(d[4], d[5]);
        (self.mass[p], self.area0[p], self.area[p]) = (d[6], d[7], d[8]);
        (self.stress[p], self.viscous_stress[p], self.strain[p]) = (sym(9), sym(12), sym(15));
        self.def_grad[p] = Mat2::from_cols_array(&[d[18], d[19], d[20], d[21]]);
        self.half_width[p] = d[22];
        self.external_force[p] = Vec2::new(d[23], d[24]);
        (self.level[p], self.surface[p]) = (d[25] as u8, d[26] as u8);
    }
}

/// Numbers per point in [`Points::pack`].
pub const PACKED_LEN: usize = 27;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitting_conserves_mass_momentum_area_and_stress() {
        let mut p = Points::default();
        p.push(Vec2::new(1.0, 2.0), 8.0, 4.0, 1.0);
        p.push(Vec2::new(5.0, 2.0), 8.0, 4.0, 1.0);
        p.v[0] = Vec2::new(0.3, -0.7);
        p.stress[0] = Sym2 { xx: 1.0, yy: -2.0, xy: 0.5 };
        p.area[0] = 4.4;
        p.split(0);
        assert_eq!(p.len(), 5);
        let parent = [0usize, 2, 3, 4];
        let mass: f64 = parent.iter().map(|&k| p.mass[k]).sum();
        let area: f64 = parent.iter().map(|&k| p.area[k]).sum();
        let mom = parent.iter().fold(Vec2::ZERO, |a, &k| a + p.v[k] * p.mass[k]);
        let centroid = parent.iter().fold(Vec2::ZERO, |a, &k| a + p.x[k] * p.mass[k]) / mass;
        let sxx: f64 = parent.iter().map(|&k| p.stress[k].xx * p.area[k]).sum();
        assert!((mass - 8.0).abs() < 1e-14 && (area - 4.4).abs() < 1e-14);
        assert!((mom - Vec2::new(0.3, -0.7) * 8.0).length() < 1e-14);
        assert!((centroid - Vec2::new(1.0, 2.0)).length() < 1e-14);
        assert!((sxx - 4.4).abs() < 1e-14);
        assert!(parent.iter().all(|&k| p.half_width[k] == 0.5 && p.level[k] == 1));
        // the children tile the parent's square
        assert_eq!(p.x[0], Vec2::new(0.5, 1.5));
        assert_eq!(p.x[4], Vec2::new(1.5, 2.5));
        assert_eq!((p.x[1], p.level[1]), (Vec2::new(5.0, 2.0), 0));
    }

    /// Points whose every field of point k differs from those of the points made with another
    /// `seed`.
    fn distinct(seed: f64) -> Points {
        let mut p = Points::default();
        for k in 0..3 {
            let a = seed + k as f64;
            p.push(Vec2::new(a, 2.0 * a), 3.0 * a, 4.0 * a, 0.1 * a);
            p.v[k] = Vec2::new(-a, 0.5 * a);
            p.path_velocity[k] = Vec2::new(0.25 * a, -3.0 * a);
            p.area[k] = 5.0 * a;
            p.stress[k] = Sym2 { xx: a, yy: -a, xy: 0.3 * a };
            p.viscous_stress[k] = Sym2 { xx: 0.7 * a, yy: -0.2 * a, xy: 0.9 * a };
            p.strain[k] = Sym2 { xx: 0.01 * a, yy: -0.02 * a, xy: 0.03 * a };
            p.def_grad[k] = Mat2::from_cols_array(&[1.0 + a, 0.1 * a, -0.2 * a, 1.0 - 0.01 * a]);
            p.external_force[k] = Vec2::new(7.0 * a, -a);
            p.level[k] = seed as u8 + k as u8;
            p.surface[k] = SURFACE_TOP | ((seed as u8 + k as u8) % 4);
        }
        p
    }

    #[test]
    fn a_packed_point_carries_every_field() {
        let (from, mut to) = (distinct(1.0), distinct(2.0));
        let mut buffer = Vec::new();
        for k in 0..from.len() {
            buffer.clear();
            from.pack(k, &mut buffer);
            assert_eq!(buffer.len(), PACKED_LEN);
            to.unpack(k, &buffer);
        }
        assert_eq!(format!("{from:?}"), format!("{to:?}"));
    }
}
