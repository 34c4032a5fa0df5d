//! One module per subcommand.

pub mod bench;
pub mod forces;
pub mod lattice;
pub mod potential;
pub mod reproduce;
pub mod run;

/// Writes `text` and a newline to standard output. A reader that has gone (`nanoindent check … |
/// head`) is not an error: the rest of the output is simply not wanted.
pub fn print_out(text: &str) -> anyhow::Result<()> {
    use std::io::Write;
    // (once per run: by rank 0 of several MPI processes)
    if !crate::processes::writes_output() {
        return Ok(());
    }
    let mut out = std::io::stdout().lock();
    match writeln!(out, "{text}").and_then(|_| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => Ok(other?),
    }
}
