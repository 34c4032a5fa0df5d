//! A line-oriented reader for LAMMPS potential files that reads them the way LAMMPS's
//! `PotentialFileReader` does: text after `#` is a comment, blank lines are skipped, a list of N
//! values may span any number of lines and ends at the end of the line where the N-th value was
//! read (extra values on that line are dropped, exactly as LAMMPS drops them), and the next list
//! starts on a new line. Every error names the file, the line and what was expected.

use super::PotentialError;

/// Reads a potential file's text line by line, tracking line numbers for error messages.
pub(crate) struct LineReader<'a> {
    file: String,
    lines: std::iter::Enumerate<std::str::Lines<'a>>,
    /// 1-based number of the line read last (0 before the first).
    line_no: usize,
}

impl<'a> LineReader<'a> {
    /// A reader over `text`, naming `file` in its errors.
    pub(crate) fn new(file: &str, text: &'a str) -> Self {
        LineReader { file: file.to_string(), lines: text.lines().enumerate(), line_no: 0 }
    }

    /// An error at the current line.
    pub(crate) fn error(&self, expected: impl Into<String>, found: impl Into<String>) -> PotentialError {
        PotentialError::Format {
            file: self.file.clone(),
            line: self.line_no,
            expected: expected.into(),
            found: found.into(),
        }
    }

    /// Takes one raw line (a header comment line), whatever it holds.
    pub(crate) fn skip_line(&mut self, what: &str) -> Result<&'a str, PotentialError> {
        match self.lines.next() {
            Some((n, line)) => {
                self.line_no = n + 1;
                Ok(line)
            }
            None => Err(self.error(what.to_string(), "end of file")),
        }
    }

    /// The words of the next line that has any (comments stripped, blank lines skipped).
    pub(crate) fn next_words(&mut self, what: &str) -> Result<Vec<&'a str>, PotentialError> {
        for (n, line) in self.lines.by_ref() {
            self.line_no = n + 1;
            let content = match line.find('#') {
                Some(k) => &line[..k],
                None => line,
            };
            let words: Vec<&str> = content.split_whitespace().collect();
            if !words.is_empty() {
                return Ok(words);
            }
        }
        Err(self.error(what.to_string(), "end of file"))
    }

    /// Parses one word as a float, naming `what` if it is not one.
    pub(crate) fn parse_f64(&self, word: &str, what: &str) -> Result<f64, PotentialError> {
        parse_lammps_float(word)
            .ok_or_else(|| self.error(format!("{what} (a floating-point number)"), format!("'{word}'")))
    }

    /// Parses one word as a non-negative integer, naming `what` if it is not one.
    pub(crate) fn parse_usize(&self, word: &str, what: &str) -> Result<usize, PotentialError> {
        word.parse::<usize>().map_err(|_| self.error(format!("{what} (a non-negative integer)"), format!("'{word}'")))
    }

    /// Reads `n` floats that may span several lines; the list ends with the line of its last value.
    pub(crate) fn read_list(&mut self, n: usize, what: &str) -> Result<Vec<f64>, PotentialError> {
        let mut out = Vec::with_capacity(n);
        while out.len() < n {
            let words = self.next_words(&format!("{n} values of {what}")).map_err(|_| {
                self.error(format!("{n} values of {what}"), format!("end of file after {} values", out.len()))
            })?;
            for w in words {
                if out.len() == n {
                    break;
                }
                out.push(self.parse_f64(w, &format!("value {} of {what}", out.len() + 1))?);
            }
        }
        Ok(out)
    }
}

/// The grid line "Nrho drho Nr dr cutoff" shared by funcfl and setfl files.
#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize)]
pub(crate) struct GridHeader {
    pub(crate) nrho: usize,
    pub(crate) drho: f64,
    pub(crate) nr: usize,
    pub(crate) dr: f64,
    pub(crate) cutoff: f64,
}

impl LineReader<'_> {
    /// Reads the grid line; both grids need at least `min_points` points and positive spacings.
    pub(crate) fn grid_header(&mut self, min_points: usize) -> Result<GridHeader, PotentialError> {
        let w = self.next_words("'Nrho drho Nr dr cutoff'")?;
        if w.len() < 5 {
            return Err(self.error("'Nrho drho Nr dr cutoff' (5 numbers)", format!("'{}'", w.join(" "))));
        }
        let h = GridHeader {
            nrho: self.parse_usize(w[0], "Nrho")?,
            drho: self.parse_f64(w[1], "drho")?,
            nr: self.parse_usize(w[2], "Nr")?,
            dr: self.parse_f64(w[3], "dr")?,
            cutoff: self.parse_f64(w[4], "the cutoff")?,
        };
        if h.nrho < min_points || h.nr < min_points || !positive(h.drho) || !positive(h.dr) || !positive(h.cutoff) {
            return Err(self.error(
                format!("Nrho ≥ {min_points}, Nr ≥ {min_points} and positive drho, dr, cutoff"),
                format!("'{}'", w.join(" ")),
            ));
        }
        Ok(h)
    }
}

/// True for a finite number above zero (false for NaN).
pub(crate) fn positive(x: f64) -> bool {
    x.is_finite() && x > 0.0
}

/// Parses a number as LAMMPS's `utils::numeric` accepts it: a C floating-point literal in decimal
/// notation (no Fortran `D` exponents, no hexadecimal, no `inf`/`nan`).
fn parse_lammps_float(word: &str) -> Option<f64> {
    let ok = word.bytes().all(|c| c.is_ascii_digit() || matches!(c, b'+' | b'-' | b'.' | b'e' | b'E'));
    if !ok {
        return None;
    }
    word.parse::<f64>().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_span_lines_and_drop_the_rest_of_their_last_line() {
        let text = "head\n1 2\n3 4 # comment\n\n5 6 7\n8\n";
        let mut r = LineReader::new("t", text);
        r.skip_line("header").unwrap();
        assert_eq!(r.read_list(5, "a").unwrap(), vec![1.0, 2.0, 3.0, 4.0, 5.0]);
        // 6 and 7 were on the line that completed the list: dropped, as LAMMPS does
        assert_eq!(r.read_list(1, "b").unwrap(), vec![8.0]);
        let e = r.read_list(1, "c").unwrap_err().to_string();
        assert!(e.contains("t") && e.contains("1 values of c"), "{e}");
    }

    #[test]
    fn fortran_exponents_are_rejected_with_the_line() {
        let mut r = LineReader::new("pot.eam", "x\n1.0D+00\n");
        r.skip_line("header").unwrap();
        let e = r.read_list(1, "F(rho)").unwrap_err().to_string();
        assert!(e.contains("pot.eam") && e.contains("line 2") && e.contains("1.0D+00"), "{e}");
    }
}
