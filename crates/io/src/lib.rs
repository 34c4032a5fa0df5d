//! `nanoindent-io`: the file formats `nanoindent` reads and writes. It knows plain arrays, not the
//! physics: extended XYZ ([`xyz`]), LAMMPS text dumps ([`lammps_dump`]), CSV tables ([`csv`])
//! line plots ([`plot`]), snapshot pictures ([`snapshot`]) and checkpoints ([`checkpoint`]).

pub mod checkpoint;
pub mod csv;
pub mod lammps_dump;
pub mod plot;
pub mod snapshot;
pub mod vtk;
pub mod xyz;

/// Why a file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum FormatError {
    /// The file could not be opened or read.
    #[error("cannot read {file}")]
    Io {
        /// The file.
        file: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The content is not what the format requires.
    #[error("{file}, line {line}: expected {expected}, found {found}")]
    Format {
        /// The file.
        file: String,
        /// 1-based line.
        line: usize,
        /// What the format requires there.
        expected: String,
        /// What is there.
        found: String,
    },
}

/// Writes `contents` to `path` atomically: to a temporary file beside it, then renamed, so that a
/// crash never leaves a torn file.
pub fn write_atomic(path: &std::path::Path, contents: &[u8]) -> std::io::Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = std::path::PathBuf::from(tmp);
    std::fs::write(&tmp, contents)?;
    std::fs::rename(&tmp, path)
}
