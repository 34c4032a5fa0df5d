//! The detection band (paper §2.2, Eqs. 1–5; Shilkrot, Miller & Curtin 2004): nearest-neighbour
//! triangles of atoms along the border of the MD region whose Lagrangian strain
//! E = ½(FᵀF − I) (Eq. 1) is compared with the slip strains
//! Eᵖ = sym(Δ ⊗ m)/d + |Δ|² m ⊗ m/(2d²) (Eq. 4) of every slip plane and sense: a triangle whose
//! atoms across one of its edges have slipped by a Burgers vector Δ = ±r0 s_k over the plane
//! spacing d = (√3/2) r0 has E close to that Eᵖ (‖Eᵖ‖ ≈ 1.05, far above elastic strains). A
//! dislocation is detected in a triangle when a non-zero Δ minimises the norm of Eq. 5,
//! ‖E − Eᵖ‖, and that norm is below `tolerance` × ‖Eᵖ‖.
//!
//! One addition to the paper's recipe: a triangle slipped by r0 along one of its edges has the
//! same shape as one slipped along another edge by another Burgers vector, turned by 60° (E
//! cannot tell them apart: Eq. 3 carries a lattice rotation R). Among the slips that match E,
//! the one whose Fᵖ = I + Δ ⊗ m/d is nearest the triangle's F is taken (the elastic lattice
//! rotation is small).
//!
//! Conventions: slip system k has the direction s_k = (cos 60°k, sin 60°k) and normal
//! m_k = s_k rotated by +90°; a slip of Δ = σ r0 s_k is the displacement of the material on the
//! +m_k side of the plane relative to the −m_k side (σ = ±1).

use nanoindent_core::{Mat2, Sym2, Vec2};
use rayon::prelude::*;

/// The slip direction of system `k` (0°, 60°, 120°).
pub fn slip_direction(k: usize) -> Vec2 {
    let a = (60.0 * k as f64).to_radians();
    Vec2::new(a.cos(), a.sin())
}

/// The slip strain (Eq. 4) of a slip Δ (Å) across a plane of unit normal `m` and spacing `d`
/// (Å).
pub fn slip_strain(delta: Vec2, m: Vec2, d: f64) -> Sym2 {
    let bm = Mat2::from_cols(delta * m.x, delta * m.y);
    Sym2::sym(bm) * (1.0 / d) + Sym2::new(m.x * m.x, m.y * m.y, m.x * m.y) * (delta.length_squared() / (2.0 * d * d))
}

/// The Lagrangian strain ½(FᵀF − I) (Eq. 1).
fn lagrangian(f: Mat2) -> Sym2 {
    let c = f.transpose() * f;
    Sym2::new(0.5 * (c.x_axis.x - 1.0), 0.5 * (c.y_axis.y - 1.0), 0.5 * c.y_axis.x)
}

/// Frobenius norm of a symmetric tensor.
fn norm(e: Sym2) -> f64 {
    (e.xx * e.xx + e.yy * e.yy + 2.0 * e.xy * e.xy).sqrt()
}

/// One nearest-neighbour triangle of the band.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Triangle {
    /// Its three atoms (indices into the atom arrays).
    pub atoms: [usize; 3],
    /// Inverse of the reference edge matrix [X₂ − X₁, X₃ − X₁].
    inv_ref: Mat2,
    /// The plastic deformation the triangle already carries (slips passed on), reference frame.
    plastic: Mat2,
    /// Per slip system, the unit normal of that plane pointing from the triangle's edge along it
    /// to the opposite vertex (reference frame).
    normals: [Vec2; 3],
    /// Reference centroid, Å.
    pub centroid: Vec2,
}

impl Triangle {
    /// +1 when the triangle's vertex off its edge along plane `k` lies on the +m_k side, else −1:
    /// the factor between the slip of that vertex relative to the edge and the slip of the +m_k
    /// side relative to the −m_k side.
    fn side(&self, k: usize) -> f64 {
        if self.normals[k].dot(slip_direction(k).perp()) > 0.0 { 1.0 } else { -1.0 }
    }
}

/// A dislocation found in a band triangle.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Detection {
    /// Index of the triangle in the band.
    pub triangle: usize,
    /// Its centroid now, Å (the core's position).
    pub centroid: Vec2,
    /// Slip system (0°, 60°, 120°).
    pub slip: usize,
    /// σ: the slip is σ r0 s_k (of the +m_k side relative to the −m_k side).
    pub sense: f64,
    /// ‖E − Eᵖ‖ / ‖Eᵖ‖ of the match.
    pub residual: f64,
}

impl Detection {
    /// The discrete dislocation that continues this one when it leaves the band moving along
    /// `outward` (a vector pointing out of the MD region): its slip system, the sign of its
    /// Burgers vector (b = sign |b| s) and its cut (+1: the slipped part of the plane, which lies
    /// behind it, along −s), in the conventions of `nanoindent_dd`.
    pub fn continued(&self, outward: Vec2) -> (usize, f64, f64) {
        let cut = if slip_direction(self.slip).dot(outward) >= 0.0 { 1.0 } else { -1.0 };
        (self.slip, self.sense * cut, cut)
    }
}

/// The band: its triangles and the tolerance of a match.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct DetectionBand {
    /// The triangles.
    pub triangles: Vec<Triangle>,
    /// Nearest-neighbour distance r0 = |b|, Å.
    pub r0_a: f64,
    /// A match needs ‖E − Eᵖ‖ < tolerance ‖Eᵖ‖.
    pub tolerance: f64,
}

impl DetectionBand {
    /// The band of all nearest-neighbour triangles (sides within 15 % of `r0_a`) whose three
    /// atoms are among `members`, with the reference positions `reference` (Å) of all atoms.
    pub fn new(reference: &[Vec2], members: &[usize], r0_a: f64, tolerance: f64) -> Self {
        let (lo_r, hi_r) = (0.85 * r0_a, 1.15 * r0_a);
        let is_nn = |a: usize, b: usize| {
            let r = (reference[a] - reference[b]).length();
            r > lo_r && r < hi_r
        };
        // bins of r0 over the members
        let mut sorted: Vec<usize> = members.to_vec();
        sorted.sort_unstable();
        sorted.dedup();
        let lo = sorted.iter().fold(Vec2::splat(f64::MAX), |a, &k| a.min(reference[k]));
        let key = |p: Vec2| {
            let c = ((p - lo) / hi_r).floor();
            (c.x as i64, c.y as i64)
        };
        let mut bins: std::collections::BTreeMap<(i64, i64), Vec<usize>> = std::collections::BTreeMap::new();
        for &k in &sorted {
            bins.entry(key(reference[k])).or_default().push(k);
        }
        let near = |k: usize| {
            let (cx, cy) = key(reference[k]);
            let mut out = Vec::new();
            for dy in -1..=1 {
                for dx in -1..=1 {
                    if let Some(list) = bins.get(&(cx + dx, cy + dy)) {
                        out.extend(list.iter().copied().filter(|&o| o > k && is_nn(k, o)));
                    }
                }
            }
            out.sort_unstable();
            out
        };
        let mut triangles = Vec::new();
        for &a in &sorted {
            let na = near(a);
            for (i, &b) in na.iter().enumerate() {
                for &c in &na[i + 1..] {
                    if is_nn(b, c) {
                        triangles.push(Self::triangle(reference, [a, b, c], r0_a));
                    }
                }
            }
        }
        DetectionBand { triangles, r0_a, tolerance }
    }

    fn triangle(reference: &[Vec2], atoms: [usize; 3], r0_a: f64) -> Triangle {
        let x = atoms.map(|k| reference[k]);
        let edges = Mat2::from_cols(x[1] - x[0], x[2] - x[0]);
        let centroid = (x[0] + x[1] + x[2]) / 3.0;
        let mut normals = [Vec2::ZERO; 3];
        for (k, n) in normals.iter_mut().enumerate() {
            let s = slip_direction(k);
            // the edge parallel to s_k and the vertex off it
            for v in 0..3 {
                let (p, q) = (x[(v + 1) % 3], x[(v + 2) % 3]);
                let e = (q - p) / r0_a;
                if e.perp_dot(s).abs() < 0.2 {
                    let m = s.perp();
                    *n = if (x[v] - p).dot(m) > 0.0 { m } else { -m };
                }
            }
        }
        Triangle { atoms, inv_ref: edges.inverse(), plastic: Mat2::IDENTITY, normals, centroid }
    }

    /// Plane spacing d = (√3/2) r0, Å.
    pub fn plane_spacing(&self) -> f64 {
        0.75f64.sqrt() * self.r0_a
    }

    /// The elastic Lagrangian strain of triangle `t` at positions `x` (its deformation gradient
    /// with the slips already passed on taken out).
    pub fn strain(&self, t: &Triangle, x: &[Vec2]) -> Sym2 {
        lagrangian(self.deformation(t, x))
    }

    /// The deformation gradient of triangle `t` at positions `x` with the slips already passed
    /// on taken out.
    fn deformation(&self, t: &Triangle, x: &[Vec2]) -> Mat2 {
        let f = Mat2::from_cols(x[t.atoms[1]] - x[t.atoms[0]], x[t.atoms[2]] - x[t.atoms[0]]) * t.inv_ref;
        f * t.plastic.inverse()
    }

    /// The best match of one triangle: (slip system, sense, ‖E − Eᵖ‖/‖Eᵖ‖) of the non-zero slip
    /// that minimises Eq. 5, if it beats the zero slip and the tolerance.
    fn classify(&self, t: &Triangle, x: &[Vec2]) -> Option<(usize, f64, f64)> {
        let f = self.deformation(t, x);
        let e = lagrangian(f);
        let d = self.plane_spacing();
        let zero = norm(e);
        // (distance of F from Fᵖ, the match)
        let mut best: Option<(f64, (usize, f64, f64))> = None;
        for (k, &m) in t.normals.iter().enumerate() {
            for sense in [1.0, -1.0] {
                let delta = slip_direction(k) * (sense * self.r0_a);
                let ep = slip_strain(delta, m, d);
                let r = norm(e - ep);
                if r < zero && r < self.tolerance * norm(ep) {
                    let fp = Mat2::IDENTITY + Mat2::from_cols(delta * (m.x / d), delta * (m.y / d));
                    let gap = f - fp;
                    let rf = gap.x_axis.length_squared() + gap.y_axis.length_squared();
                    if best.is_none_or(|(b, _)| rf < b) {
                        best = Some((rf, (k, sense * t.side(k), r / norm(ep))));
                    }
                }
            }
        }
        best.map(|b| b.1)
    }

    /// The dislocations in the band at positions `x` (Å), in triangle order (triangles checked
    /// in parallel).
    pub fn detect(&self, x: &[Vec2]) -> Vec<Detection> {
        self.triangles
            .par_iter()
            .enumerate()
            .filter_map(|(i, t)| {
                self.classify(t, x).map(|(slip, sense, residual)| Detection {
                    triangle: i,
                    centroid: (x[t.atoms[0]] + x[t.atoms[1]] + x[t.atoms[2]]) / 3.0,
                    slip,
                    sense,
                    residual,
                })
            })
            .collect()
    }

    /// The fraction of the slip of system `k` with `sense` (relative to the triangle's edge, as
    /// its normals are) that triangle `t` carries at positions `x`: the projection of its
    /// deformation gradient less the identity onto the slip's (0: crystal, 1: a slip of r0).
    fn slip_fraction(&self, t: &Triangle, x: &[Vec2], k: usize, sense: f64) -> f64 {
        let d = self.plane_spacing();
        let m = t.normals[k];
        let delta = slip_direction(k) * (sense * self.r0_a);
        let g = Mat2::from_cols(delta * (m.x / d), delta * (m.y / d));
        let f = self.deformation(t, x) - Mat2::IDENTITY;
        let dot = |a: Mat2, b: Mat2| a.x_axis.dot(b.x_axis) + a.y_axis.dot(b.y_axis);
        dot(f, g) / dot(g, g)
    }

    /// Where the core of the dislocation that `found` reports lies at positions `x` (Å, the frame
    /// of `x`; call it before the slip is accepted), for one moving along `outward`: on the
    /// mid-line between the two rows of atoms of the found triangle, where the slip fraction of
    /// that plane's triangles falls through one half going along `outward` (linear between the
    /// two triangles around it). When no triangle ahead is below one half the core has left the
    /// band, and the last slipped triangle is taken.
    pub fn core_position(&self, x: &[Vec2], found: &Detection, outward: Vec2) -> Vec2 {
        let k = found.slip;
        let s = slip_direction(k);
        let e = if s.dot(outward) >= 0.0 { s } else { -s };
        let m = s.perp();
        let (d, r0) = (self.plane_spacing(), self.r0_a);
        let mid_line = |t: &Triangle| {
            let h = t.atoms.map(|a| x[a].dot(m));
            0.5 * (h.iter().fold(f64::MIN, |a, &b| a.max(b)) + h.iter().fold(f64::MAX, |a, &b| a.min(b)))
        };
        let plane = mid_line(&self.triangles[found.triangle]);
        // (coordinate along e, slip fraction) of that plane's triangles near the found one
        let mut on: Vec<(f64, f64)> = self
            .triangles
            .iter()
            .filter_map(|t| {
                let c = (x[t.atoms[0]] + x[t.atoms[1]] + x[t.atoms[2]]) / 3.0;
                if (c - found.centroid).length() > 6.0 * r0 || (mid_line(t) - plane).abs() > 0.25 * d {
                    return None;
                }
                Some((c.dot(e), self.slip_fraction(t, x, k, found.sense * t.side(k))))
            })
            .collect();
        on.sort_by(|a, b| a.0.total_cmp(&b.0));
        let along = match on.iter().rposition(|q| q.1 >= 0.5) {
            Some(i) => match on.get(i + 1) {
                Some(&(a2, phi2)) if phi2 < 0.5 => {
                    let (a, phi) = on[i];
                    a + (a2 - a) * (phi - 0.5) / (phi - phi2).max(1e-12)
                }
                _ => on[i].0,
            },
            None => found.centroid.dot(e),
        };
        m * plane + e * along
    }

    /// Records that the slip of `found` has been passed on: the triangle keeps it as plastic
    /// deformation, so that it is not detected again.
    pub fn accept(&mut self, found: &Detection) {
        let d = self.plane_spacing();
        let t = &mut self.triangles[found.triangle];
        let m = t.normals[found.slip];
        let delta = slip_direction(found.slip) * (found.sense * t.side(found.slip) * self.r0_a);
        let fp = Mat2::IDENTITY + Mat2::from_cols(delta * (m.x / d), delta * (m.y / d));
        t.plastic = fp * t.plastic;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slip_strain_has_the_textbook_components() {
        // physics.md §3.2: E_sm = |b|/(2d) = 1/√3, E_mm = |b|²/(2d²) = 2/3 in the (s, m) frame
        let r0 = 2.5;
        let d = 0.75f64.sqrt() * r0;
        for k in 0..3 {
            let (s, m) = (slip_direction(k), slip_direction(k).perp());
            let e = slip_strain(s * r0, m, d);
            let along = |a: Vec2, b: Vec2| a.x * (e.xx * b.x + e.xy * b.y) + a.y * (e.xy * b.x + e.yy * b.y);
            assert!((along(s, m) - 1.0 / 3f64.sqrt()).abs() < 1e-12);
            assert!((along(m, m) - 2.0 / 3.0).abs() < 1e-12);
            assert!(along(s, s).abs() < 1e-12);
            // the same F from (−Δ, −m)
            let e2 = slip_strain(-s * r0, -m, d);
            assert!(norm(e - e2) < 1e-12);
        }
    }
}
