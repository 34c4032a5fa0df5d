//! Comma-separated tables written row by row and flushed, so that a crash loses at most the rows
//! of the last interval.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

/// A CSV file with a fixed header.
pub struct CsvWriter {
    out: BufWriter<File>,
    columns: usize,
}

impl CsvWriter {
    /// Creates `path` with the header `columns`.
    pub fn create(path: &Path, columns: &[&str]) -> std::io::Result<Self> {
        let mut out = BufWriter::new(File::create(path)?);
        writeln!(out, "{}", columns.join(","))?;
        Ok(CsvWriter { out, columns: columns.len() })
    }

    /// Continues `path`, a table of `columns` columns, from its first `len` bytes (a resumed run;
    /// see [`crate::checkpoint::reopen_at`]).
    pub fn resume(path: &Path, columns: usize, len: u64) -> std::io::Result<Self> {
        Ok(CsvWriter { out: BufWriter::new(crate::checkpoint::reopen_at(path, len)?), columns })
    }

    /// Appends one row of already formatted fields (numbers and names, no commas inside); the
    /// row must have one value per column.
    pub fn row_mixed(&mut self, values: &[String]) -> std::io::Result<()> {
        assert_eq!(values.len(), self.columns, "a CSV row must have one value per column");
        self.out.write_all(values.join(",").as_bytes())?;
        self.out.write_all(b"\n")
    }

    /// Appends one row of numbers (full precision, shortest round-trip form); the row must have
    /// one value per column.
    pub fn row(&mut self, values: &[f64]) -> std::io::Result<()> {
        assert_eq!(values.len(), self.columns, "a CSV row must have one value per column");
        let mut first = true;
        for v in values {
            if !first {
                self.out.write_all(b",")?;
            }
            first = false;
            write!(self.out, "{v}")?;
        }
        self.out.write_all(b"\n")
    }

    /// Pushes buffered rows to the file.
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }
}
