//! Checkpoint files: the whole state of a run as postcard bytes behind a small header (format
//! version, a hash of the run's configuration, the step), written atomically, so that a run
//! interrupted at any moment resumes from the last complete checkpoint.
//!
//! Layout: the 8 bytes `NANOCKPT`, then the postcard encoding of [`Header`], then that of the
//! state. Floating-point numbers are stored as their bits: a resumed run continues with exactly
//! the numbers it stopped with.

use serde::Serialize;
use serde::de::DeserializeOwned;
use std::path::Path;

/// The first bytes of every checkpoint file.
pub const MAGIC: &[u8; 8] = b"NANOCKPT";

/// The version of the checkpoint layout; a file of another version is refused (the state of a run
/// changes shape with the program).
pub const FORMAT_VERSION: u32 = 10;

/// What precedes the state in a checkpoint file.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Header {
    /// [`FORMAT_VERSION`] of the program that wrote the file.
    pub format_version: u32,
    /// The version of the program that wrote the file (for messages).
    pub program_version: String,
    /// A hash of the run's configuration (see [`config_hash`]).
    pub config_hash: u64,
    /// Time steps taken when the state was saved.
    pub step: u64,
}

/// Why a checkpoint could not be read.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// The file could not be read or written.
    #[error("checkpoint {file}: {source}")]
    Io {
        /// The file.
        file: String,
        /// The cause.
        source: std::io::Error,
    },
    /// Not a checkpoint, or a damaged one.
    #[error("{file} is not a nanoindent checkpoint, or it is damaged ({why})")]
    Damaged {
        /// The file.
        file: String,
        /// What is wrong.
        why: String,
    },
    /// Written by a program with another checkpoint layout.
    #[error(
        "{file} was written by nanoindent {program} (checkpoint format {found}); this program reads format {expected}: \
         finish the run with that version, or start it again"
    )]
    Version {
        /// The file.
        file: String,
        /// The writer's program version.
        program: String,
        /// The file's format version.
        found: u32,
        /// This program's format version.
        expected: u32,
    },
}

/// A stable 64-bit hash (FNV-1a) of a configuration's canonical text: the same on every machine
/// and with every build, unlike the standard library's hasher.
pub fn config_hash(canonical_text: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in canonical_text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// Writes `state` behind `header` to `path` atomically (a temporary file, then a rename).
pub fn write<T: Serialize>(path: &Path, header: &Header, state: &T) -> Result<(), CheckpointError> {
    let io = |source| CheckpointError::Io { file: path.display().to_string(), source };
    let mut bytes = MAGIC.to_vec();
    let damaged =
        |e: postcard::Error| CheckpointError::Damaged { file: path.display().to_string(), why: e.to_string() };
    bytes.extend(postcard::to_stdvec(header).map_err(damaged)?);
    bytes.extend(postcard::to_stdvec(state).map_err(damaged)?);
    crate::write_atomic(path, &bytes).map_err(io)
}

/// Reads the header of the checkpoint at `path` (the state is not decoded).
pub fn read_header(path: &Path) -> Result<Header, CheckpointError> {
    let bytes =
        std::fs::read(path).map_err(|source| CheckpointError::Io { file: path.display().to_string(), source })?;
    Ok(split(path, &bytes)?.0)
}

/// Reads the checkpoint at `path`: its header and its state.
pub fn read<T: DeserializeOwned>(path: &Path) -> Result<(Header, T), CheckpointError> {
    let bytes =
        std::fs::read(path).map_err(|source| CheckpointError::Io { file: path.display().to_string(), source })?;
    let (header, rest) = split(path, &bytes)?;
    let state = postcard::from_bytes(rest)
        .map_err(|e| CheckpointError::Damaged { file: path.display().to_string(), why: e.to_string() })?;
    Ok((header, state))
}

/// The header of `bytes` and the bytes after it, with the magic and the version checked.
fn split<'a>(path: &Path, bytes: &'a [u8]) -> Result<(Header, &'a [u8]), CheckpointError> {
    let file = path.display().to_string();
    if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        return Err(CheckpointError::Damaged { file, why: "no checkpoint signature".into() });
    }
    let (header, rest): (Header, _) = postcard::take_from_bytes(&bytes[MAGIC.len()..])
        .map_err(|e| CheckpointError::Damaged { file: file.clone(), why: e.to_string() })?;
    if header.format_version != FORMAT_VERSION {
        return Err(CheckpointError::Version {
            file,
            program: header.program_version,
            found: header.format_version,
            expected: FORMAT_VERSION,
        });
    }
    Ok((header, rest))
}

/// Opens `path` for appending after cutting it to its first `len` bytes: a resumed run continues
/// an output file from where the checkpoint left it, dropping what was written after it.
pub fn reopen_at(path: &Path, len: u64) -> std::io::Result<std::fs::File> {
    let f = std::fs::OpenOptions::new().read(true).write(true).open(path)?;
    let have = f.metadata()?.len();
    if have < len {
        return Err(std::io::Error::new(
            std::io::ErrorKind::UnexpectedEof,
            format!("{} is shorter ({have} bytes) than at the checkpoint ({len} bytes)", path.display()),
        ));
    }
    f.set_len(len)?;
    drop(f);
    std::fs::OpenOptions::new().append(true).open(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, PartialEq, serde::Serialize, serde::Deserialize)]
    struct State {
        x: Vec<f64>,
        step: u64,
    }

    fn header() -> Header {
        Header { format_version: FORMAT_VERSION, program_version: "test".into(), config_hash: 42, step: 7 }
    }

    #[test]
    fn a_state_comes_back_bit_for_bit() {
        let dir = std::env::temp_dir().join(format!("ckpt-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.ckpt");
        let s = State { x: vec![0.1 + 0.2, -0.0, f64::MIN_POSITIVE, 1e308, std::f64::consts::PI], step: 7 };
        write(&p, &header(), &s).unwrap();
        let (h, back): (Header, State) = read(&p).unwrap();
        assert_eq!(h, header());
        assert_eq!(back.step, s.step);
        for (a, b) in back.x.iter().zip(&s.x) {
            assert_eq!(a.to_bits(), b.to_bits());
        }
        assert_eq!(read_header(&p).unwrap(), header());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn other_files_and_versions_are_refused() {
        let dir = std::env::temp_dir().join(format!("ckpt-bad-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("b.ckpt");
        std::fs::write(&p, b"step,time\n1,2\n").unwrap();
        assert!(matches!(read_header(&p), Err(CheckpointError::Damaged { .. })));
        let mut h = header();
        h.format_version = FORMAT_VERSION + 1;
        write(&p, &h, &1u8).unwrap();
        let e = read_header(&p).unwrap_err();
        assert!(matches!(e, CheckpointError::Version { .. }), "{e}");
        assert!(e.to_string().contains("format"), "{e}");
        // a truncated state
        write(&p, &header(), &State { x: vec![1.0; 100], step: 1 }).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        std::fs::write(&p, &bytes[..bytes.len() - 10]).unwrap();
        assert!(matches!(read::<State>(&p), Err(CheckpointError::Damaged { .. })));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_config_hash_is_fixed_and_sees_every_byte() {
        // FNV-1a test vector
        assert_eq!(config_hash(""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(config_hash("a"), 0xaf63_dc4c_8601_ec8c);
        assert_ne!(config_hash("radius_nm = 3.6"), config_hash("radius_nm = 3.7"));
    }

    #[test]
    fn reopening_cuts_what_came_after_the_checkpoint() {
        let dir = std::env::temp_dir().join(format!("ckpt-reopen-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("c.csv");
        std::fs::write(&p, "h\n1\n2\n3\n").unwrap();
        let mut f = reopen_at(&p, 4).unwrap();
        std::io::Write::write_all(&mut f, b"9\n").unwrap();
        drop(f);
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "h\n1\n9\n");
        assert!(reopen_at(&p, 100).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
