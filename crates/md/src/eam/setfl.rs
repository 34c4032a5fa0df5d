//! LAMMPS setfl files (`pair_style eam/alloy`) and a writer for them.
//!
//! Layout: lines 1–3 comments; line 4 "Nelements Elem1 Elem2 …"; line 5 "Nrho drho Nr dr cutoff";
//! per element a line "atomic-number mass lattice-constant lattice-type", then F(ρ) [Nrho] and
//! ρ(r) [Nr]; then r·φ(r) [Nr] (eV·Å) for the pairs i ≥ j in the order (1,1), (2,1), (2,2), …
//! LAMMPS uses these arrays as they are (no re-gridding), with ρ_max = (Nrho−1)·drho.

use super::reader::{GridHeader, LineReader};
use super::{EamTables, PotentialError};
use std::fmt::Write;

/// One element of a setfl file.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct SetflElement {
    /// Symbol, e.g. "Cu".
    pub name: String,
    /// Atomic number.
    pub atomic_number: usize,
    /// Mass, amu.
    pub mass_amu: f64,
    /// Lattice constant, Å (informative).
    pub lattice_constant_a: f64,
    /// Lattice type (informative), e.g. "fcc".
    pub lattice_type: String,
    /// F(ρ), eV.
    pub frho: Vec<f64>,
    /// f(r).
    pub rhor: Vec<f64>,
}

/// The content of a setfl file.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct SetflData {
    /// The three comment lines.
    pub comments: [String; 3],
    /// Density grid spacing.
    pub drho: f64,
    /// r grid spacing, Å.
    pub dr: f64,
    /// Cutoff, Å.
    pub cutoff_a: f64,
    /// Elements in file order.
    pub elements: Vec<SetflElement>,
    /// r·φ(r) for pairs i ≥ j in file order, eV·Å.
    pub z2r: Vec<Vec<f64>>,
}

/// Parses setfl text; `file` names the file in errors.
pub(crate) fn parse(file: &str, text: &str) -> Result<SetflData, PotentialError> {
    let mut r = LineReader::new(file, text);
    let mut comments: [String; 3] = Default::default();
    for c in comments.iter_mut() {
        *c = r.skip_line("a comment line")?.to_string();
    }
    let w = r.next_words("'Nelements Element1 …'")?;
    let ne = r.parse_usize(w[0], "the number of elements")?;
    if ne == 0 || w.len() != ne + 1 {
        return Err(
            r.error(format!("the number of elements followed by {ne} element names"), format!("'{}'", w.join(" ")))
        );
    }
    let names: Vec<String> = w[1..].iter().map(|s| s.to_string()).collect();
    let GridHeader { nrho, drho, nr, dr, cutoff: cutoff_a } = r.grid_header(5)?;
    let mut elements = Vec::with_capacity(ne);
    for name in names {
        let w = r.next_words(&format!("'atomic-number mass lattice-constant lattice-type' of {name}"))?;
        if w.len() < 2 {
            return Err(r.error(format!("'atomic-number mass …' of {name}"), format!("'{}'", w.join(" "))));
        }
        let atomic_number = r.parse_usize(w[0], &format!("the atomic number of {name}"))?;
        let mass_amu = r.parse_f64(w[1], &format!("the mass of {name}"))?;
        let lattice_constant_a = match w.get(2) {
            Some(s) => r.parse_f64(s, &format!("the lattice constant of {name}"))?,
            None => 0.0,
        };
        let lattice_type = w.get(3).unwrap_or(&"").to_string();
        let frho = r.read_list(nrho, &format!("F(rho) of {name}"))?;
        let rhor = r.read_list(nr, &format!("rho(r) of {name}"))?;
        elements.push(SetflElement { name, atomic_number, mass_amu, lattice_constant_a, lattice_type, frho, rhor });
    }
    let mut z2r = Vec::new();
    for i in 0..ne {
        for j in 0..=i {
            let what = format!("r*phi(r) of {}-{}", elements[i].name, elements[j].name);
            z2r.push(r.read_list(nr, &what)?);
        }
    }
    Ok(SetflData { comments, drho, dr, cutoff_a, elements, z2r })
}

impl SetflData {
    /// The tables of element `k` alone (its F, f and its own r·φ), as LAMMPS `eam/alloy` uses them.
    pub fn element_tables(&self, k: usize) -> EamTables {
        let e = &self.elements[k];
        let pair = k * (k + 1) / 2 + k;
        EamTables {
            element: e.name.clone(),
            mass_amu: e.mass_amu,
            drho: self.drho,
            dr: self.dr,
            cutoff_a: self.cutoff_a,
            rhomax: (e.frho.len() - 1) as f64 * self.drho,
            frho: e.frho.clone(),
            rhor: e.rhor.clone(),
            z2r: self.z2r[pair].clone(),
        }
    }

    /// The file text, every number with 17 significant digits so that reading it back (by us or by
    /// LAMMPS) gives the same doubles.
    pub fn to_text(&self) -> String {
        let mut s = String::new();
        for c in &self.comments {
            let _ = writeln!(s, "{c}");
        }
        let names: Vec<&str> = self.elements.iter().map(|e| e.name.as_str()).collect();
        let _ = writeln!(s, "{} {}", self.elements.len(), names.join(" "));
        let nrho = self.elements[0].frho.len();
        let nr = self.elements[0].rhor.len();
        let _ = writeln!(s, "{nrho} {:.16e} {nr} {:.16e} {:.16e}", self.drho, self.dr, self.cutoff_a);
        let list = |s: &mut String, v: &[f64]| {
            for chunk in v.chunks(5) {
                let line: Vec<String> = chunk.iter().map(|x| format!("{x:.16e}")).collect();
                let _ = writeln!(s, "{}", line.join(" "));
            }
        };
        for e in &self.elements {
            let _ = writeln!(s, "{} {} {} {}", e.atomic_number, e.mass_amu, e.lattice_constant_a, e.lattice_type);
            list(&mut s, &e.frho);
            list(&mut s, &e.rhor);
        }
        for z in &self.z2r {
            list(&mut s, z);
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TINY: &str = "c1\nc2\nc3\n1 Cu\n5 0.5 5 1.0 3.5\n29 63.55 3.615 FCC\n0 -1 -2 -3 -4\n5 4 3\n2 1\n9 8 7 6 5\n";

    #[test]
    fn parses_and_writes_back_identically() {
        let d = parse("tiny.eam.alloy", TINY).unwrap();
        assert_eq!(d.elements[0].rhor, vec![5.0, 4.0, 3.0, 2.0, 1.0]);
        let t = d.element_tables(0);
        assert_eq!(t.z2r, vec![9.0, 8.0, 7.0, 6.0, 5.0]);
        assert_eq!(t.rhomax, 2.0);
        let again = parse("again", &d.to_text()).unwrap();
        assert_eq!(again.elements[0].frho, d.elements[0].frho);
        assert_eq!(again.z2r, d.z2r);
        assert_eq!(again.dr, d.dr);
    }

    #[test]
    fn element_count_must_match_names() {
        let bad = TINY.replace("1 Cu", "2 Cu");
        let e = parse("bad.eam.alloy", &bad).unwrap_err().to_string();
        assert!(e.contains("bad.eam.alloy") && e.contains("line 4") && e.contains("2 element names"), "{e}");
    }

    #[test]
    fn truncated_pair_table_is_reported() {
        let bad = TINY.replace("9 8 7 6 5\n", "9 8 7\n");
        let e = parse("cut.eam.alloy", &bad).unwrap_err().to_string();
        assert!(e.contains("r*phi(r) of Cu-Cu") && e.contains("end of file"), "{e}");
    }
}
