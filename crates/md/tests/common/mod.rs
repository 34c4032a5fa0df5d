//! Shared helpers of the md integration tests.
#![allow(dead_code)]

use std::path::PathBuf;

/// The workspace's `tests/data` folder.
pub fn data_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/data")
}

/// A potential spec for a test: the built-in one or a file in `tests/data/potentials`.
pub fn potential(name: &str) -> String {
    if name.starts_with("builtin:") {
        name.to_string()
    } else {
        data_dir().join("potentials").join(name).to_string_lossy().into_owned()
    }
}
