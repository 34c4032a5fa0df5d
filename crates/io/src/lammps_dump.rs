//! LAMMPS text dumps (`dump custom`): read for reference comparisons, written for OVITO.

use crate::FormatError;

/// One snapshot of a LAMMPS dump.
#[derive(Clone, Debug, Default)]
pub struct DumpFrame {
    /// Time step.
    pub timestep: u64,
    /// Box bounds (lo, hi) per direction x, y, z.
    pub bounds: [(f64, f64); 3],
    /// Boundary flags per direction, e.g. "pp", "ss".
    pub boundary: [String; 3],
    /// Column names of the ATOMS section.
    pub columns: Vec<String>,
    /// Rows of the ATOMS section.
    pub rows: Vec<Vec<f64>>,
}

impl DumpFrame {
    /// The values of column `name`, or `None` if the dump has no such column.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let k = self.columns.iter().position(|c| c == name)?;
        Some(self.rows.iter().map(|r| r[k]).collect())
    }

    /// Rows sorted by the `id` column (LAMMPS writes them in processor order).
    pub fn sort_by_id(&mut self) {
        if let Some(k) = self.columns.iter().position(|c| c == "id") {
            self.rows.sort_by(|a, b| a[k].total_cmp(&b[k]));
        }
    }
}

/// Parses all frames of a dump; `file` names it in errors.
pub fn parse(file: &str, text: &str) -> Result<Vec<DumpFrame>, FormatError> {
    let err = |line: usize, expected: &str, found: &str| FormatError::Format {
        file: file.to_string(),
        line,
        expected: expected.to_string(),
        found: found.to_string(),
    };
    let lines: Vec<&str> = text.lines().collect();
    let mut frames = Vec::new();
    let mut k = 0;
    let num = |k: usize, s: &str| -> Result<f64, FormatError> {
        s.parse().map_err(|_| err(k + 1, "a number", &format!("'{s}'")))
    };
    while k < lines.len() {
        if lines[k].trim().is_empty() {
            k += 1;
            continue;
        }
        let mut f = DumpFrame::default();
        if !lines[k].starts_with("ITEM: TIMESTEP") {
            return Err(err(k + 1, "ITEM: TIMESTEP", lines[k]));
        }
        f.timestep = num(k + 1, lines.get(k + 1).unwrap_or(&"").trim())? as u64;
        if !lines.get(k + 2).unwrap_or(&"").starts_with("ITEM: NUMBER OF ATOMS") {
            return Err(err(k + 3, "ITEM: NUMBER OF ATOMS", lines.get(k + 2).unwrap_or(&"end of file")));
        }
        let n = num(k + 3, lines.get(k + 3).unwrap_or(&"").trim())? as usize;
        let bb = lines.get(k + 4).unwrap_or(&"");
        if !bb.starts_with("ITEM: BOX BOUNDS") {
            return Err(err(k + 5, "ITEM: BOX BOUNDS", bb));
        }
        let flags: Vec<&str> = bb["ITEM: BOX BOUNDS".len()..].split_whitespace().collect();
        for d in 0..3 {
            f.boundary[d] = flags.get(d).unwrap_or(&"pp").to_string();
            let w: Vec<&str> = lines.get(k + 5 + d).unwrap_or(&"").split_whitespace().collect();
            if w.len() < 2 {
                return Err(err(k + 6 + d, "box bounds 'lo hi'", lines.get(k + 5 + d).unwrap_or(&"end of file")));
            }
            f.bounds[d] = (num(k + 5 + d, w[0])?, num(k + 5 + d, w[1])?);
        }
        let head = lines.get(k + 8).unwrap_or(&"");
        if !head.starts_with("ITEM: ATOMS") {
            return Err(err(k + 9, "ITEM: ATOMS", head));
        }
        f.columns = head["ITEM: ATOMS".len()..].split_whitespace().map(String::from).collect();
        for a in 0..n {
            let li = k + 9 + a;
            let line = lines.get(li).ok_or_else(|| err(li + 1, &format!("{n} atom lines"), "end of file"))?;
            let row: Result<Vec<f64>, _> = line.split_whitespace().map(|w| num(li, w)).collect();
            let row = row?;
            if row.len() != f.columns.len() {
                return Err(err(li + 1, &format!("{} columns", f.columns.len()), &format!("{} columns", row.len())));
            }
            f.rows.push(row);
        }
        k += 9 + n;
        frames.push(f);
    }
    Ok(frames)
}

/// Reads all frames of a dump file.
pub fn read(path: &std::path::Path) -> Result<Vec<DumpFrame>, FormatError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| FormatError::Io { file: file.clone(), source })?;
    parse(&file, &text)
}

/// Appends LAMMPS `dump custom` frames to a file (OVITO reads them as a trajectory).
pub struct DumpWriter {
    out: std::io::BufWriter<std::fs::File>,
}

impl DumpWriter {
    /// Creates the file.
    pub fn create(path: &std::path::Path) -> std::io::Result<Self> {
        Ok(DumpWriter { out: std::io::BufWriter::new(std::fs::File::create(path)?) })
    }

    /// Continues the file from its first `len` bytes (a resumed run).
    pub fn resume(path: &std::path::Path, len: u64) -> std::io::Result<Self> {
        Ok(DumpWriter { out: std::io::BufWriter::new(crate::checkpoint::reopen_at(path, len)?) })
    }

    /// Writes one frame: box bounds with boundary flags (e.g. "pp", "ss"), column names and rows
    /// whose first two columns (id, type) are written as integers. Flushed at the end.
    pub fn frame(
        &mut self,
        timestep: u64,
        bounds: [(f64, f64); 3],
        boundary: [&str; 3],
        columns: &[&str],
        rows: &[Vec<f64>],
    ) -> std::io::Result<()> {
        use std::io::Write;
        let o = &mut self.out;
        writeln!(o, "ITEM: TIMESTEP\n{timestep}\nITEM: NUMBER OF ATOMS\n{}", rows.len())?;
        writeln!(o, "ITEM: BOX BOUNDS {} {} {}", boundary[0], boundary[1], boundary[2])?;
        for (lo, hi) in bounds {
            writeln!(o, "{lo} {hi}")?;
        }
        writeln!(o, "ITEM: ATOMS {}", columns.join(" "))?;
        for r in rows {
            write!(o, "{} {}", r[0] as i64, r[1] as i64)?;
            for v in &r[2..] {
                write!(o, " {v:.6}")?;
            }
            writeln!(o)?;
        }
        o.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_a_custom_dump() {
        let t = "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp ss pp\n0 10\n-1 5\n-0.5 0.5\nITEM: ATOMS id type x y fx\n2 1 3.0 4.0 -0.5\n1 1 1.0 2.0 0.5\n";
        let mut f = parse("d", t).unwrap().remove(0);
        f.sort_by_id();
        assert_eq!(f.boundary[1], "ss");
        assert_eq!(f.column("fx").unwrap(), vec![0.5, -0.5]);
        assert_eq!(f.bounds[0], (0.0, 10.0));
    }

    #[test]
    fn written_frames_read_back() {
        let p = std::env::temp_dir().join(format!("dump-{}.lammpstrj", std::process::id()));
        let mut w = DumpWriter::create(&p).unwrap();
        let rows = vec![vec![1.0, 1.0, 0.5, 1.5, 0.0], vec![2.0, 1.0, 2.5, 3.5, 0.0]];
        for step in [0, 10] {
            w.frame(
                step,
                [(0.0, 4.0), (0.0, 5.0), (-0.5, 0.5)],
                ["pp", "ss", "pp"],
                &["id", "type", "x", "y", "z"],
                &rows,
            )
            .unwrap();
        }
        let frames = read(&p).unwrap();
        assert_eq!(frames.len(), 2);
        assert_eq!(frames[1].timestep, 10);
        assert_eq!(frames[1].column("y").unwrap(), vec![1.5, 3.5]);
        std::fs::remove_file(&p).ok();
    }
}
