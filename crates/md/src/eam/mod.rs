//! Embedded-atom potentials, evaluated exactly as LAMMPS `pair_style eam` and `eam/alloy` do.
//!
//! E_i = F(ρ_i) + ½ Σ_{j≠i} φ(r_ij),  ρ_i = Σ_{j≠i} f(r_ij).
//!
//! Sources: a LAMMPS funcfl file (`.eam`, re-gridded on load as LAMMPS does), a setfl file
//! (`.eam.alloy`), or the built-in `builtin:Cu-zjw04` (the analytic Zhou–Johnson–Wadley 2004 Cu,
//! tabulated at start like LAMMPS's `create_eam.py`). Whatever the source, the tables are splined
//! with LAMMPS's 7-coefficient scheme ([`spline`]) and looked up with its index arithmetic.

mod funcfl;
mod reader;
mod setfl;
pub mod spline;
pub mod zjw04;

use nanoindent_core::Vec2;
pub use setfl::SetflData;
use spline::Coeffs;
use std::path::Path;

/// The name of the built-in potential.
pub const BUILTIN_ZJW04: &str = "builtin:Cu-zjw04";

/// Why a potential could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum PotentialError {
    /// The file could not be read.
    #[error("cannot read potential file {file}")]
    Io {
        /// The file.
        file: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The file's content is not what the format requires.
    #[error("{file}, line {line}: expected {expected}, found {found}")]
    Format {
        /// The file.
        file: String,
        /// 1-based line number.
        line: usize,
        /// What the format requires there.
        expected: String,
        /// What the file holds there.
        found: String,
    },
    /// The name is neither a built-in potential nor a file of a known format.
    #[error("unknown potential '{0}': use {BUILTIN_ZJW04} or a LAMMPS funcfl file (*.eam) or setfl file (*.eam.alloy)")]
    Unknown(String),
}

/// One r-grid interval of the density spline f(r) and the r·φ(r) spline (z2 in LAMMPS), packed in
/// pairs — lane x holds f, lane y holds r·φ — so that one Horner evaluation on 2-wide registers
/// gives both, with the same operations per lane as LAMMPS's scalar code.
#[derive(Clone, Copy, Debug, Default, serde::Serialize, serde::Deserialize)]
#[repr(C, align(64))]
struct RInterval {
    /// Value coefficients c3, c4, c5, c6 of (f, r·φ).
    val: [Vec2; 4],
    /// Derivative coefficients c0, c1, c2 of (f, r·φ).
    der: [Vec2; 3],
    _pad: Vec2,
}

/// Tabulated single-element EAM on uniform grids, in LAMMPS's layout and units (eV, Å).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Eam {
    /// What it was loaded from: `builtin:Cu-zjw04` or the file path.
    pub source: String,
    /// Element symbol.
    pub element: String,
    /// Atomic mass, amu.
    pub mass_amu: f64,
    /// Cutoff radius, Å (forces act for r < cutoff, strictly).
    pub cutoff_a: f64,
    nr: usize,
    rdr: f64,
    nrho: usize,
    rdrho: f64,
    /// Largest tabulated density; beyond it the embedding energy is extended linearly.
    rhomax: f64,
    frho: Vec<Coeffs>,
    r_table: Vec<RInterval>,
}

/// Raw tables on uniform grids starting at 0, as LAMMPS holds them after `file2array`.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct EamTables {
    /// Element symbol.
    pub element: String,
    /// Atomic mass, amu.
    pub mass_amu: f64,
    /// Density grid spacing.
    pub drho: f64,
    /// r grid spacing, Å.
    pub dr: f64,
    /// Cutoff, Å.
    pub cutoff_a: f64,
    /// Density above which the embedding energy is extended linearly.
    pub rhomax: f64,
    /// F(ρ) at ρ = (m−1)·drho, eV.
    pub frho: Vec<f64>,
    /// f(r) at r = (m−1)·dr.
    pub rhor: Vec<f64>,
    /// r·φ(r) at r = (m−1)·dr, eV·Å.
    pub z2r: Vec<f64>,
}

impl Eam {
    /// Loads `spec`: `builtin:Cu-zjw04`, or a path to a funcfl (`*.eam`) or setfl (`*.eam.alloy`) file.
    pub fn load(spec: &str) -> Result<Eam, PotentialError> {
        if spec == BUILTIN_ZJW04 {
            let mut eam = Eam::from_tables(zjw04::setfl().element_tables(0));
            eam.source = spec.to_string();
            return Ok(eam);
        }
        if spec.starts_with("builtin:") {
            return Err(PotentialError::Unknown(spec.to_string()));
        }
        let path = Path::new(spec);
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("").to_ascii_lowercase();
        let text =
            std::fs::read_to_string(path).map_err(|source| PotentialError::Io { file: spec.to_string(), source })?;
        let tables = if name.ends_with(".eam.alloy") || name.ends_with(".setfl") {
            setfl::parse(spec, &text)?.element_tables(0)
        } else if name.ends_with(".eam") || name.ends_with(".funcfl") {
            funcfl::parse(spec, &text)?.regrid()
        } else {
            return Err(PotentialError::Unknown(spec.to_string()));
        };
        let mut eam = Eam::from_tables(tables);
        eam.source = spec.to_string();
        Ok(eam)
    }

    /// Splines raw tables (LAMMPS `array2spline`).
    pub fn from_tables(t: EamTables) -> Eam {
        assert_eq!(t.rhor.len(), t.z2r.len(), "f(r) and r·φ(r) must share one grid");
        let frho = spline::interpolate(&t.frho, t.drho);
        let rs = spline::interpolate(&t.rhor, t.dr);
        let zs = spline::interpolate(&t.z2r, t.dr);
        let r_table = rs
            .iter()
            .zip(&zs)
            .map(|(a, b)| RInterval {
                val: [3, 4, 5, 6].map(|k| Vec2::new(a[k], b[k])),
                der: [0, 1, 2].map(|k| Vec2::new(a[k], b[k])),
                ..Default::default()
            })
            .collect();
        Eam {
            source: String::new(),
            element: t.element,
            mass_amu: t.mass_amu,
            cutoff_a: t.cutoff_a,
            nr: t.rhor.len(),
            rdr: 1.0 / t.dr,
            nrho: t.frho.len(),
            rdrho: 1.0 / t.drho,
            rhomax: t.rhomax,
            frho,
            r_table,
        }
    }

    /// Square of the cutoff, Å².
    #[inline(always)]
    pub fn cutoff_sq(&self) -> f64 {
        self.cutoff_a * self.cutoff_a
    }

    /// Density contribution f(r) of a neighbour at distance `r` (Å).
    #[inline(always)]
    pub fn density(&self, r: f64) -> f64 {
        let (m, p) = spline::locate_r(r, self.rdr, self.nr);
        // SAFETY: locate_r returns m ≤ nr − 2 < r_table.len().
        let c = unsafe { &self.r_table.get_unchecked(m).val };
        ((c[0].x * p + c[1].x) * p + c[2].x) * p + c[3].x
    }

    /// Embedding energy F(ρ) (eV) and its derivative F'(ρ), with LAMMPS's linear extension above
    /// the table's ρ_max.
    #[inline(always)]
    pub fn embed(&self, rho: f64) -> (f64, f64) {
        let (m, p) = spline::locate_rho(rho, self.rdrho, self.nrho);
        let c = &self.frho[m];
        let fp = spline::derivative(c, p);
        let mut e = spline::value(c, p);
        if rho > self.rhomax {
            e += fp * (rho - self.rhomax);
        }
        (e, fp)
    }

    /// Pair terms at distance `r` (Å): (f'(r), φ(r) in eV, φ'(r) in eV/Å), from the r·φ table as
    /// LAMMPS computes them (φ = z2/r, φ' = z2'/r − φ/r).
    #[inline(always)]
    pub fn pair_terms(&self, r: f64) -> (f64, f64, f64) {
        let (_, rhop, phi, phip) = self.pair_all(r, 1.0 / r);
        (rhop, phi, phip)
    }

    /// All pair terms at distance `r` with `recip` = 1/r: (f(r), f'(r), φ(r), φ'(r)), from one
    /// table look-up.
    #[inline(always)]
    pub fn pair_all(&self, r: f64, recip: f64) -> (f64, f64, f64, f64) {
        let (m, p) = spline::locate_r(r, self.rdr, self.nr);
        // SAFETY: locate_r returns m ≤ nr − 2 < r_table.len().
        let t = unsafe { self.r_table.get_unchecked(m) };
        let (f, z2, rhop, z2p) = horner_pairs(t, p);
        let phi = z2 * recip;
        let phip = z2p * recip - phi * recip;
        (f, rhop, phi, phip)
    }

    /// Density derivative f'(r) at distance `r` (Å).
    pub fn density_derivative(&self, r: f64) -> f64 {
        self.pair_terms(r).0
    }

    /// Pair energy φ(r), eV.
    pub fn pair_energy(&self, r: f64) -> f64 {
        self.pair_terms(r).1
    }
}

/// Evaluates the (f, r·φ) value and derivative cubics of one interval at `p`: returns
/// (f, r·φ, f', (r·φ)'). Each lane performs exactly the scalar operations of LAMMPS's Horner
/// form, so the results are the same bits; on x86-64 the two lanes share SSE2 registers.
#[inline(always)]
fn horner_pairs(t: &RInterval, p: f64) -> (f64, f64, f64, f64) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::*;
        // SAFETY: SSE2 is in the x86-64 baseline; `RInterval` is 64-byte aligned and its Vec2
        // fields are two adjacent f64, so the aligned 16-byte loads are in bounds and aligned.
        unsafe {
            let ld = |v: &Vec2| _mm_load_pd(v as *const Vec2 as *const f64);
            let pv = _mm_set1_pd(p);
            let mut v = _mm_add_pd(_mm_mul_pd(ld(&t.val[0]), pv), ld(&t.val[1]));
            v = _mm_add_pd(_mm_mul_pd(v, pv), ld(&t.val[2]));
            v = _mm_add_pd(_mm_mul_pd(v, pv), ld(&t.val[3]));
            let mut d = _mm_add_pd(_mm_mul_pd(ld(&t.der[0]), pv), ld(&t.der[1]));
            d = _mm_add_pd(_mm_mul_pd(d, pv), ld(&t.der[2]));
            let mut out = [0.0f64; 4];
            _mm_storeu_pd(out.as_mut_ptr(), v);
            _mm_storeu_pd(out.as_mut_ptr().add(2), d);
            (out[0], out[1], out[2], out[3])
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let pv = Vec2::splat(p);
        let v = ((t.val[0] * pv + t.val[1]) * pv + t.val[2]) * pv + t.val[3];
        let d = (t.der[0] * pv + t.der[1]) * pv + t.der[2];
        (v.x, v.y, d.x, d.y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn toy_tables(rhomax: f64) -> EamTables {
        let n = 50;
        EamTables {
            element: "X".into(),
            mass_amu: 1.0,
            drho: 0.1,
            dr: 0.1,
            cutoff_a: 4.0,
            rhomax,
            frho: (0..n).map(|k| -((k as f64 * 0.1) + 0.01).sqrt()).collect(),
            rhor: (0..n).map(|k| (-(k as f64) * 0.1).exp()).collect(),
            z2r: (0..n).map(|k| (k as f64 * 0.1) * (-(k as f64) * 0.2).exp()).collect(),
        }
    }

    #[test]
    fn embedding_is_extended_linearly_beyond_rhomax() {
        let rhomax = 4.9; // (n−1)·drho
        let eam = Eam::from_tables(toy_tables(rhomax));
        let (e0, fp0) = eam.embed(rhomax);
        for &rho in &[5.5, 7.0, 20.0] {
            let (e, fp) = eam.embed(rho);
            assert_eq!(fp, fp0, "slope frozen at the table end");
            assert!((e - (e0 + fp0 * (rho - rhomax))).abs() < 1e-12);
        }
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let eam = Eam::from_tables(toy_tables(4.9));
        let h = 1e-6;
        for &r in &[0.73, 1.51, 2.99] {
            let (rhop, _phi, phip) = eam.pair_terms(r);
            let fd_rho = (eam.density(r + h) - eam.density(r - h)) / (2.0 * h);
            let fd_phi = (eam.pair_energy(r + h) - eam.pair_energy(r - h)) / (2.0 * h);
            assert!((rhop - fd_rho).abs() < 1e-7, "{rhop} {fd_rho}");
            assert!((phip - fd_phi).abs() < 1e-7, "{phip} {fd_phi}");
        }
        let (_, fp) = eam.embed(2.345);
        let fd = (eam.embed(2.345 + h).0 - eam.embed(2.345 - h).0) / (2.0 * h);
        assert!((fp - fd).abs() < 1e-7);
    }

    #[test]
    fn unknown_names_are_refused_clearly() {
        let e = Eam::load("builtin:Al").unwrap_err().to_string();
        assert!(e.contains("builtin:Al") && e.contains(BUILTIN_ZJW04));
        let e = Eam::load("/nonexistent/Cu.eam").unwrap_err().to_string();
        assert!(e.contains("/nonexistent/Cu.eam"));
    }
}
