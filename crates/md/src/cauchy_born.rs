//! Properties of the relaxed 2D triangular lattice by Cauchy–Born: every atom sees the same
//! homogeneously deformed neighbourhood, E_atom(F) = F(Σ_R f(|FR|)) + ½ Σ_R φ(|FR|).
//!
//! r0 makes the in-plane stress vanish; the 2D stiffnesses (eV/Å² per layer) are the strain
//! derivatives of the Cauchy stress σ = (1/A) Σ_R [F'(ρ) f'(r) + ½ φ'(r)] r⊗r / r at r0, which equal
//! ∂²W/∂E∂E there because the reference is stress-free. The lattice is isotropic in-plane:
//! C11 = C22, C66 = (C11 − C12)/2.

use crate::eam::Eam;
use nanoindent_core::{Mat2, Sym2, TriangularLattice, Vec2};

/// The relaxed triangular lattice of a potential.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LatticeProperties {
    /// Nearest-neighbour distance, Å.
    pub r0_a: f64,
    /// Energy per atom, eV.
    pub energy_ev: f64,
    /// Host electron density at an atom.
    pub rho: f64,
    /// C11, eV/Å² per layer.
    pub c11: f64,
    /// C12, eV/Å² per layer.
    pub c12: f64,
    /// C66, eV/Å² per layer.
    pub c66: f64,
}

impl LatticeProperties {
    /// Plane-strain Poisson ratio of the layer, ν = C12/(C11 + C12).
    pub fn nu(&self) -> f64 {
        self.c12 / (self.c11 + self.c12)
    }

    /// The lattice geometry.
    pub fn lattice(&self) -> TriangularLattice {
        TriangularLattice::new(self.r0_a)
    }
}

/// Unit-spacing lattice vectors long enough for any scale down to `a_min` Å.
fn unit_vectors(eam: &Eam, a_min: f64) -> Vec<Vec2> {
    TriangularLattice::new(1.0).neighbour_vectors(1.3 * eam.cutoff_a / a_min)
}

/// Energy per atom (eV), host density and Cauchy stress (eV/Å²) of the lattice of spacing `a`
/// deformed by `f`.
pub fn energy_and_stress(eam: &Eam, a: f64, f: Mat2) -> (f64, f64, Sym2) {
    let rc2 = eam.cutoff_sq();
    let vecs: Vec<Vec2> =
        unit_vectors(eam, a).into_iter().map(|u| f * (u * a)).filter(|r| r.length_squared() < rc2).collect();
    let rho: f64 = vecs.iter().map(|r| eam.density(r.length())).sum();
    let (emb, fp) = eam.embed(rho);
    let mut e = emb;
    let mut s = Sym2::ZERO;
    for r in &vecs {
        let d = r.length();
        let (rhop, phi, phip) = eam.pair_terms(d);
        e += 0.5 * phi;
        let w = (fp * rhop + 0.5 * phip) / d;
        s += Sym2::new(r.x * r.x, r.y * r.y, r.x * r.y) * w;
    }
    let area = f.determinant() * TriangularLattice::new(a).area_per_atom();
    (e, rho, s * (1.0 / area))
}

/// Pressure-like residual −tr σ/2 as a function of spacing (zero at r0, negative when stretched).
fn residual(eam: &Eam, a: f64) -> f64 {
    let (_, _, s) = energy_and_stress(eam, a, Mat2::IDENTITY);
    -0.5 * s.trace()
}

/// Relaxes the triangular lattice of `eam` and computes its 2D elastic constants.
pub fn lattice_properties(eam: &Eam) -> LatticeProperties {
    // bracket r0: compressed lattices push (residual > 0), stretched ones pull
    let (mut lo, mut hi) = (0.0, 0.0);
    let mut a = 1.8;
    let mut prev = residual(eam, a);
    while a < 0.95 * eam.cutoff_a {
        let next = a + 0.01;
        let r = residual(eam, next);
        if prev > 0.0 && r <= 0.0 {
            lo = a;
            hi = next;
            break;
        }
        prev = r;
        a = next;
    }
    assert!(hi > 0.0, "no stress-free triangular lattice found for {}", eam.source);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if residual(eam, mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo < 1e-13 {
            break;
        }
    }
    let r0 = 0.5 * (lo + hi);
    let (energy, rho, _) = energy_and_stress(eam, r0, Mat2::IDENTITY);
    let h = 1e-5;
    let strained = |exx: f64, eyy: f64, gxy: f64| -> Sym2 {
        let f = Mat2::from_cols(Vec2::new(1.0 + exx, 0.5 * gxy), Vec2::new(0.5 * gxy, 1.0 + eyy));
        energy_and_stress(eam, r0, f).2
    };
    let dxx = (strained(h, 0.0, 0.0) - strained(-h, 0.0, 0.0)) * (0.5 / h);
    let dyy = (strained(0.0, h, 0.0) - strained(0.0, -h, 0.0)) * (0.5 / h);
    let dxy = (strained(0.0, 0.0, h) - strained(0.0, 0.0, -h)) * (0.5 / h);
    LatticeProperties {
        r0_a: r0,
        energy_ev: energy,
        rho,
        c11: 0.5 * (dxx.xx + dyy.yy),
        c12: 0.5 * (dxx.yy + dyy.xx),
        c66: dxy.xy,
    }
}

/// The Cauchy–Born continuum of the relaxed lattice: the energy and stress of the lattice
/// deformed homogeneously by any deformation gradient F, for material points (no allocation per
/// evaluation). Neighbours are taken from the relaxed lattice out to 1.3 cutoffs, one of each ±R
/// pair, so that stretched bonds that come within the cutoff are counted.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct CauchyBorn {
    eam: Eam,
    half: Vec<Vec2>,
    area0: f64,
    e0: f64,
}

impl CauchyBorn {
    /// The continuum of `eam`'s lattice with spacing `r0_a` (Å, the relaxed one).
    pub fn new(eam: &Eam, r0_a: f64) -> Self {
        let half: Vec<Vec2> = unit_vectors(eam, r0_a)
            .into_iter()
            .map(|u| u * r0_a)
            .filter(|r| r.y > 0.0 || (r.y == 0.0 && r.x > 0.0))
            .collect();
        let area0 = TriangularLattice::new(r0_a).area_per_atom();
        let mut cb = CauchyBorn { eam: eam.clone(), half, area0, e0: 0.0 };
        cb.e0 = cb.energy_per_atom(Mat2::IDENTITY).0;
        cb
    }

    /// Energy per atom (eV) and Σ over bonds of (F' f' + ½ φ') r⊗r / r (eV).
    fn energy_per_atom(&self, f: Mat2) -> (f64, Sym2) {
        let rc2 = self.eam.cutoff_sq();
        let mut rho = 0.0;
        let mut pair = 0.0;
        // first pass: host density and pair energy; the bond terms need F'(ρ)
        for &r0 in &self.half {
            let r = f * r0;
            let d2 = r.length_squared();
            if d2 < rc2 {
                let d = d2.sqrt();
                let (fr, _, phi, _) = self.eam.pair_all(d, 1.0 / d);
                rho += 2.0 * fr;
                pair += phi;
            }
        }
        let (emb, fp) = self.eam.embed(rho);
        let mut s = Sym2::ZERO;
        for &r0 in &self.half {
            let r = f * r0;
            let d2 = r.length_squared();
            if d2 < rc2 {
                let d = d2.sqrt();
                let (_, rhop, _, phip) = self.eam.pair_all(d, 1.0 / d);
                // both bonds ±r: 2 × (F' f' + ½ φ') r⊗r / r
                let w = (2.0 * fp * rhop + phip) / d;
                s += Sym2::new(r.x * r.x, r.y * r.y, r.x * r.y) * w;
            }
        }
        (emb + pair, s)
    }

    /// Strain energy per reference area (eV/Å², zero for the relaxed lattice) and Cauchy stress
    /// (eV/Å², per layer) at deformation gradient `f`.
    pub fn energy_and_stress(&self, f: Mat2) -> (f64, Sym2) {
        let (e, s) = self.energy_per_atom(f);
        ((e - self.e0) / self.area0, s * (1.0 / (f.determinant() * self.area0)))
    }
}
