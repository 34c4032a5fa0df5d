//! LAMMPS funcfl files (`pair_style eam`, DYNAMO single-element format) and LAMMPS's re-gridding
//! of them (`PairEAM::file2array`).
//!
//! Layout: line 1 comment; line 2 "atomic-number mass lattice-constant lattice-type" (only the mass
//! is used); line 3 "Nrho drho Nr dr cutoff"; then F(ρ) [Nrho], Z(r) [Nr], ρ(r) [Nr]. Z is an
//! effective charge in √(Hartree·Bohr): r·φ(r) = 27.2·0.529·Z(r)².

use super::reader::{GridHeader, LineReader, positive};
use super::{EamTables, PotentialError};
use nanoindent_core::units::HARTREE_BOHR_EV_A;

/// The content of a funcfl file, on its own grids.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub(crate) struct Funcfl {
    mass: f64,
    drho: f64,
    dr: f64,
    cut: f64,
    frho: Vec<f64>,
    zr: Vec<f64>,
    rhor: Vec<f64>,
}

/// Parses funcfl text; `file` names the file in errors.
pub(crate) fn parse(file: &str, text: &str) -> Result<Funcfl, PotentialError> {
    let mut r = LineReader::new(file, text);
    r.skip_line("a comment line")?;
    let w = r.next_words("'atomic-number mass lattice-constant lattice-type'")?;
    if w.len() < 2 {
        return Err(r.error("'atomic-number mass lattice-constant lattice-type'", format!("'{}'", w.join(" "))));
    }
    r.parse_usize(w[0], "the atomic number")?;
    let mass = r.parse_f64(w[1], "the mass")?;
    let GridHeader { nrho, drho, nr, dr, cutoff: cut } = r.grid_header(6)?;
    if !positive(mass) {
        return Err(PotentialError::Format {
            file: file.into(),
            line: 2,
            expected: "a positive mass".into(),
            found: mass.to_string(),
        });
    }
    let frho = r.read_list(nrho, "F(rho)")?;
    let zr = r.read_list(nr, "Z(r)")?;
    let rhor = r.read_list(nr, "rho(r)")?;
    Ok(Funcfl { mass, drho, dr, cut, frho, zr, rhor })
}

/// LAMMPS's 4-point Lagrange re-gridding of a 1-based table `f` (`f[k]`, k = 1..n stored at k−1)
/// at position `x` on a grid of spacing `d`, operation by operation as in `file2array`.
fn lagrange(f: &[f64], d: f64, x: f64) -> f64 {
    let sixth = 1.0 / 6.0;
    let n = f.len() as i64;
    let mut p = x / d + 1.0;
    let mut k = p as i64;
    k = k.min(n - 2);
    k = k.max(2);
    p -= k as f64;
    p = p.min(2.0);
    let cof1 = -sixth * p * (p - 1.0) * (p - 2.0);
    let cof2 = 0.5 * (p * p - 1.0) * (p - 2.0);
    let cof3 = -0.5 * p * (p + 1.0) * (p - 2.0);
    let cof4 = sixth * p * (p * p - 1.0);
    let at = |m: i64| f[(m - 1) as usize];
    cof1 * at(k - 1) + cof2 * at(k) + cof3 * at(k + 1) + cof4 * at(k + 2)
}

impl Funcfl {
    /// The tables LAMMPS builds from this single file: grids of (N−1) points with the file's
    /// spacings (nr = int(rmax/dr + 0.5) with rmax = (Nr−1)·dr), values re-gridded by 4-point
    /// Lagrange interpolation, z2r = 27.2·0.529·Z², ρ_max = (Nrho−1)·drho.
    pub(crate) fn regrid(&self) -> EamTables {
        let rmax = (self.zr.len() - 1) as f64 * self.dr;
        let rhomax = (self.frho.len() - 1) as f64 * self.drho;
        let nr = (rmax / self.dr + 0.5) as usize;
        let nrho = (rhomax / self.drho + 0.5) as usize;
        let frho = (1..=nrho).map(|m| lagrange(&self.frho, self.drho, (m - 1) as f64 * self.drho)).collect();
        let rhor = (1..=nr).map(|m| lagrange(&self.rhor, self.dr, (m - 1) as f64 * self.dr)).collect();
        let z2r = (1..=nr)
            .map(|m| {
                let r = (m - 1) as f64 * self.dr;
                let z = lagrange(&self.zr, self.dr, r);
                HARTREE_BOHR_EV_A * z * z
            })
            .collect();
        EamTables {
            element: "Cu".to_string(),
            mass_amu: self.mass,
            drho: self.drho,
            dr: self.dr,
            cutoff_a: self.cut,
            rhomax,
            frho,
            rhor,
            z2r,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny(values: &str) -> String {
        format!("comment\n 29 63.55 3.615 FCC\n 6 0.1 6 0.5 2.4\n{values}")
    }

    #[test]
    fn parses_and_regrids_to_one_point_less() {
        let text = tiny("0 -1 -2 -3 -4 -5\n1 1 1 1 1 1\n6 5 4 3 2 1\n");
        let f = parse("tiny.eam", &text).unwrap();
        let t = f.regrid();
        assert_eq!(t.frho.len(), 5);
        assert_eq!(t.rhor.len(), 5);
        // linear data is reproduced by the Lagrange re-gridding
        assert!((t.frho[3] + 3.0).abs() < 1e-12);
        assert!((t.rhor[2] - 4.0).abs() < 1e-12);
        assert!((t.z2r[0] - 27.2 * 0.529).abs() < 1e-12);
        assert_eq!(t.mass_amu, 63.55);
        assert!((t.rhomax - 0.5).abs() < 1e-15);
    }

    #[test]
    fn a_short_file_names_the_missing_array() {
        let text = tiny("0 -1 -2 -3 -4 -5\n1 1 1\n");
        let e = parse("short.eam", &text).unwrap_err().to_string();
        assert!(e.contains("short.eam") && e.contains("Z(r)") && e.contains("end of file"), "{e}");
    }

    #[test]
    fn a_bad_header_names_the_line() {
        let e = parse("bad.eam", "c\n29 63.55\n6 0.1 six 0.5 2.4\n").unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("Nr") && e.contains("'six'"), "{e}");
        let e = parse("bad.eam", "c\n29\n").unwrap_err().to_string();
        assert!(e.contains("line 2"), "{e}");
    }
}
