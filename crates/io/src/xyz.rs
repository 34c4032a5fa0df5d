//! Extended XYZ (the ASE/OVITO convention): line 1 the atom count, line 2 `key=value` pairs
//! (`Lattice="ax ay az bx by bz cx cy cz"`, `Properties=species:S:1:pos:R:3…`, `pbc="T T F"`),
//! then one line per atom with the columns the `Properties` key declares.

use crate::FormatError;

/// One column group declared by `Properties`: name, type letter (S, R, I, L) and count.
#[derive(Clone, Debug, PartialEq)]
pub struct Property {
    /// Name, e.g. "pos".
    pub name: String,
    /// Type letter: S string, R real, I integer, L logical.
    pub kind: char,
    /// Number of columns.
    pub count: usize,
}

/// One frame of an extended XYZ file.
#[derive(Clone, Debug, Default)]
pub struct XyzFrame {
    /// Cell vectors a, b, c (Å), if given.
    pub lattice: Option<[[f64; 3]; 3]>,
    /// Cell origin (Å); zero unless an `Origin` key is given.
    pub origin: [f64; 3],
    /// Periodicity along a, b, c.
    pub pbc: [bool; 3],
    /// Species per atom.
    pub species: Vec<String>,
    /// Positions per atom, Å.
    pub pos: Vec<[f64; 3]>,
    /// Other `key=value` pairs of the comment line, in order.
    pub info: Vec<(String, String)>,
}

/// Splits the comment line into `key=value` pairs, values optionally in double quotes.
fn parse_info(line: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let b: Vec<char> = line.chars().collect();
    let mut i = 0;
    while i < b.len() {
        while i < b.len() && b[i].is_whitespace() {
            i += 1;
        }
        let ks = i;
        while i < b.len() && b[i] != '=' && !b[i].is_whitespace() {
            i += 1;
        }
        let key: String = b[ks..i].iter().collect();
        if key.is_empty() {
            i += 1;
            continue;
        }
        let mut value = String::new();
        if i < b.len() && b[i] == '=' {
            i += 1;
            if i < b.len() && b[i] == '"' {
                i += 1;
                while i < b.len() && b[i] != '"' {
                    value.push(b[i]);
                    i += 1;
                }
                i += 1;
            } else {
                while i < b.len() && !b[i].is_whitespace() {
                    value.push(b[i]);
                    i += 1;
                }
            }
        }
        out.push((key, value));
    }
    out
}

/// Parses a `Properties` value, e.g. `species:S:1:pos:R:3`.
pub fn parse_properties(s: &str) -> Option<Vec<Property>> {
    let parts: Vec<&str> = s.split(':').collect();
    if !parts.len().is_multiple_of(3) {
        return None;
    }
    parts
        .chunks(3)
        .map(|c| {
            let kind = c[1].chars().next()?.to_ascii_uppercase();
            let count = c[2].parse().ok()?;
            Some(Property { name: c[0].to_string(), kind, count })
        })
        .collect()
}

/// Reads the first frame of extended XYZ text; `file` names it in errors.
pub fn parse(file: &str, text: &str) -> Result<XyzFrame, FormatError> {
    let err = |line: usize, expected: &str, found: &str| FormatError::Format {
        file: file.to_string(),
        line,
        expected: expected.to_string(),
        found: found.to_string(),
    };
    let mut lines = text.lines();
    let first = lines.next().unwrap_or("");
    let n: usize = first.trim().parse().map_err(|_| err(1, "the number of atoms", &format!("'{}'", first.trim())))?;
    let comment =
        lines.next().ok_or_else(|| err(2, "the comment line with Lattice= and Properties=", "end of file"))?;
    let mut frame = XyzFrame::default();
    let mut props = vec![
        Property { name: "species".into(), kind: 'S', count: 1 },
        Property { name: "pos".into(), kind: 'R', count: 3 },
    ];
    for (k, v) in parse_info(comment) {
        match k.to_ascii_lowercase().as_str() {
            "lattice" => {
                let nums: Vec<f64> = v.split_whitespace().filter_map(|w| w.parse().ok()).collect();
                if nums.len() != 9 {
                    return Err(err(
                        2,
                        "Lattice=\"ax ay az bx by bz cx cy cz\" (9 numbers)",
                        &format!("Lattice=\"{v}\""),
                    ));
                }
                frame.lattice =
                    Some([[nums[0], nums[1], nums[2]], [nums[3], nums[4], nums[5]], [nums[6], nums[7], nums[8]]]);
            }
            "origin" => {
                let nums: Vec<f64> = v.split_whitespace().filter_map(|w| w.parse().ok()).collect();
                if nums.len() != 3 {
                    return Err(err(2, "Origin=\"x y z\"", &format!("Origin=\"{v}\"")));
                }
                frame.origin = [nums[0], nums[1], nums[2]];
            }
            "pbc" => {
                let flags: Vec<bool> =
                    v.split_whitespace().map(|w| matches!(w, "T" | "t" | "True" | "true" | "1")).collect();
                if flags.len() != 3 {
                    return Err(err(2, "pbc=\"T T F\" (3 flags)", &format!("pbc=\"{v}\"")));
                }
                frame.pbc = [flags[0], flags[1], flags[2]];
            }
            "properties" => {
                props = parse_properties(&v)
                    .ok_or_else(|| err(2, "Properties=name:type:count:…", &format!("Properties={v}")))?;
            }
            _ => frame.info.push((k, v)),
        }
    }
    let col_of = |name: &str| -> Option<usize> {
        let mut c = 0;
        for p in &props {
            if p.name == name {
                return Some(c);
            }
            c += p.count;
        }
        None
    };
    let ncols: usize = props.iter().map(|p| p.count).sum();
    let species_col = col_of("species").ok_or_else(|| err(2, "Properties with species:S:1", "no species"))?;
    let pos_col = col_of("pos").ok_or_else(|| err(2, "Properties with pos:R:3", "no pos"))?;
    for k in 0..n {
        let line_no = k + 3;
        let line =
            lines.next().ok_or_else(|| err(line_no, &format!("{n} atom lines"), &format!("end of file after {k}")))?;
        let w: Vec<&str> = line.split_whitespace().collect();
        if w.len() < ncols {
            return Err(err(line_no, &format!("{ncols} columns"), &format!("{} columns", w.len())));
        }
        frame.species.push(w[species_col].to_string());
        let mut p = [0.0; 3];
        for (d, slot) in p.iter_mut().enumerate() {
            *slot =
                w[pos_col + d].parse().map_err(|_| err(line_no, "a coordinate", &format!("'{}'", w[pos_col + d])))?;
        }
        frame.pos.push(p);
    }
    Ok(frame)
}

/// Reads the first frame of an extended XYZ file.
pub fn read(path: &std::path::Path) -> Result<XyzFrame, FormatError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| FormatError::Io { file: file.clone(), source })?;
    parse(&file, &text)
}

/// Writes a frame with per-atom forces (eV/Å, 3 components) and energies (eV); `energy_ev` is the
/// total energy, written as `energy=` on the comment line.
pub fn to_text_with_forces(frame: &XyzFrame, forces: &[[f64; 3]], energies: &[f64], energy_ev: f64) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(s, "{}", frame.species.len());
    let mut comment = String::new();
    if let Some(l) = frame.lattice {
        let v: Vec<String> = l.iter().flatten().map(|x| format!("{x}")).collect();
        let _ = write!(comment, "Lattice=\"{}\" ", v.join(" "));
    }
    if frame.origin != [0.0; 3] {
        let _ = write!(comment, "Origin=\"{} {} {}\" ", frame.origin[0], frame.origin[1], frame.origin[2]);
    }
    let tf = |b: bool| if b { "T" } else { "F" };
    let _ = write!(
        comment,
        "Properties=species:S:1:pos:R:3:forces:R:3:energies:R:1 energy={energy_ev:.12} pbc=\"{} {} {}\"",
        tf(frame.pbc[0]),
        tf(frame.pbc[1]),
        tf(frame.pbc[2])
    );
    let _ = writeln!(s, "{comment}");
    for k in 0..frame.species.len() {
        let p = frame.pos[k];
        let f = forces[k];
        let _ = writeln!(
            s,
            "{} {:.10} {:.10} {:.10} {:.12e} {:.12e} {:.12e} {:.12e}",
            frame.species[k], p[0], p[1], p[2], f[0], f[1], f[2], energies[k]
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    const SAMPLE: &str = "2\nLattice=\"10 0 0 0 12 0 0 0 3\" Properties=species:S:1:pos:R:3:mass:R:1 pbc=\"T F T\" note=hi\nCu 1 2 0 63.5\nCu 3.5 4 0.1 63.5\n";

    #[test]
    fn reads_lattice_pbc_and_positions() {
        let f = parse("s.xyz", SAMPLE).unwrap();
        assert_eq!(f.lattice.unwrap()[1], [0.0, 12.0, 0.0]);
        assert_eq!(f.pbc, [true, false, true]);
        assert_eq!(f.pos[1], [3.5, 4.0, 0.1]);
        assert_eq!(f.info, vec![("note".to_string(), "hi".to_string())]);
    }

    #[test]
    fn written_frames_read_back() {
        let f = parse("s.xyz", SAMPLE).unwrap();
        let t = to_text_with_forces(&f, &[[1.0, 2.0, 0.0], [-1.0, -2.0, 0.0]], &[-2.5, -2.5], -5.0);
        let g = parse("t.xyz", &t).unwrap();
        assert_eq!(g.pos, f.pos);
        assert_eq!(g.pbc, f.pbc);
        assert!(t.contains("energy=-5.0"));
    }

    #[test]
    fn errors_name_the_line() {
        let bad = SAMPLE.replace("Cu 3.5 4 0.1 63.5", "Cu 3.5 x 0.1 63.5");
        let e = parse("bad.xyz", &bad).unwrap_err().to_string();
        assert!(e.contains("bad.xyz, line 4") && e.contains("'x'"), "{e}");
        let e = parse("bad.xyz", "two\n").unwrap_err().to_string();
        assert!(e.contains("line 1"), "{e}");
    }
}
