//! `nanoindent potential --write FILE`: the built-in potential as a LAMMPS setfl file.

use anyhow::{Context, Result, bail};
use std::path::PathBuf;

/// Arguments of `potential`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The potential to write; only the built-in one has tables not already in a file.
    #[arg(long, default_value = nanoindent_md::eam::BUILTIN_ZJW04)]
    pub potential: String,
    /// Output setfl file (*.eam.alloy), readable by LAMMPS `pair_style eam/alloy`.
    #[arg(long)]
    pub write: PathBuf,
}

/// Writes the setfl file.
pub fn run(a: Args) -> Result<()> {
    if a.potential != nanoindent_md::eam::BUILTIN_ZJW04 {
        bail!("only {} can be written; '{}' is already a file", nanoindent_md::eam::BUILTIN_ZJW04, a.potential);
    }
    let text = nanoindent_md::eam::zjw04::setfl().to_text();
    nanoindent_io::write_atomic(&a.write, text.as_bytes()).with_context(|| format!("writing {}", a.write.display()))?;
    super::print_out(&format!("wrote {}", a.write.display()))?;
    Ok(())
}
