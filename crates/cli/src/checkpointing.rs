//! What makes a long run safe to stop: Ctrl-C asks the time loop to stop at the next step (with
//! several processes, the next one they agree on: [`stop_agreed`]) with a checkpoint, and
//! `run --resume DIR` continues from the last checkpoint with the same numbers.

use anyhow::{Context, Result, bail};
use nanoindent_io::checkpoint::{self, Header};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

/// The checkpoint file of a run folder.
pub const FILE: &str = "checkpoint.bin";

static STOP: AtomicBool = AtomicBool::new(false);

/// Installs the Ctrl-C handler (once per process): the first Ctrl-C asks the running time loop to
/// write a checkpoint and stop; a second one ends the program at once.
pub fn catch_ctrl_c() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = ctrlc::set_handler(|| {
            if STOP.swap(true, Ordering::SeqCst) {
                eprintln!("second Ctrl-C: stopping without a checkpoint");
                std::process::exit(130);
            }
            eprintln!("Ctrl-C: writing a checkpoint at the end of this step, then stopping");
        });
    });
}

/// Whether Ctrl-C asked the run to stop.
pub fn stop_requested() -> bool {
    STOP.load(Ordering::SeqCst)
}

/// Steps between the checks of [`stop_agreed`] with several processes.
pub const STOP_CHECK_STEPS: u64 = 50;

/// Whether the processes of `comm` stop at step `step` of their time loop: with one process
/// whenever Ctrl-C asked it to; with several at the first multiple of [`STOP_CHECK_STEPS`]
/// after any of them was asked (every process asks at the same steps). Asking the others at
/// every step would make the processes wait for each other once more per step.
pub fn stop_agreed(comm: &dyn nanoindent_core::comm::Comm, step: u64) -> bool {
    stop_agreed_on(comm, step, stop_requested())
}

/// [`stop_agreed`] with this process's request `requested`.
fn stop_agreed_on(comm: &dyn nanoindent_core::comm::Comm, step: u64, requested: bool) -> bool {
    if comm.size() == 1 { requested } else { step.is_multiple_of(STOP_CHECK_STEPS) && comm.any(requested) }
}

/// The error a run ends with when Ctrl-C stopped it after a checkpoint (exit code 130).
#[derive(Debug, thiserror::Error)]
#[error(
    "interrupted at step {step}; the checkpoint is in {dir}: continue with `nanoindent run --resume {dir}`",
    dir = .dir.display()
)]
pub struct Interrupted {
    /// Steps taken.
    pub step: u64,
    /// The run folder.
    pub dir: PathBuf,
}

/// The hash that ties a checkpoint to its configuration (of the canonical TOML text).
pub fn config_hash(cfg: &crate::config::Config) -> u64 {
    checkpoint::config_hash(&cfg.to_toml())
}

/// Writes the checkpoint `state` of a run at `step` into its folder `dir`.
pub fn save<T: serde::Serialize>(dir: &Path, cfg_hash: u64, step: u64, state: &T) -> Result<()> {
    Ok(checkpoint::write(&dir.join(FILE), &header(cfg_hash, step), state)?)
}

/// The line log.txt gets when a run resumes from the checkpoint of `header`, `time_ps` into it.
pub fn resumed_line(header: &Header, time_ps: f64) -> String {
    format!(
        "resumed from the checkpoint at step {} ({time_ps:.3} ps) by nanoindent {}",
        header.step,
        env!("CARGO_PKG_VERSION")
    )
}

/// The header of a checkpoint written now.
fn header(cfg_hash: u64, step: u64) -> Header {
    Header {
        format_version: checkpoint::FORMAT_VERSION,
        program_version: env!("CARGO_PKG_VERSION").to_string(),
        config_hash: cfg_hash,
        step,
    }
}

/// The lengths of the output files `names` of `dir`, bytes (what a resumed run cuts them back to).
pub fn file_lengths(dir: &Path, names: &[&str]) -> Result<Vec<(String, u64)>> {
    names
        .iter()
        .map(|n| {
            let p = dir.join(n);
            let len = std::fs::metadata(&p).with_context(|| format!("cannot read {}", p.display()))?.len();
            Ok((n.to_string(), len))
        })
        .collect()
}

/// The saved length of output file `name`.
pub fn length_of(files: &[(String, u64)], name: &str) -> Result<u64> {
    match files.iter().find(|(n, _)| n == name) {
        Some(&(_, len)) => Ok(len),
        None => bail!("the checkpoint does not know the output file {name}"),
    }
}

/// Checks that the checkpoint in `dir` belongs to `cfg`, and returns its header.
pub fn check_belongs(dir: &Path, cfg: &crate::config::Config) -> Result<Header> {
    let path = dir.join(FILE);
    if !path.exists() {
        bail!(
            "--resume {}: there is no {FILE} in it (checkpoints are written every output.checkpoint_every_ps and on Ctrl-C)",
            dir.display()
        );
    }
    let header = checkpoint::read_header(&path)?;
    let hash = config_hash(cfg);
    if header.config_hash != hash {
        bail!(
            "--resume {}: its checkpoint was written for another configuration (hash {:016x}, this one {hash:016x}); \
             resume with the run's own config.toml and no --set, or start a new run",
            dir.display(),
            header.config_hash
        );
    }
    Ok(header)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nanoindent_core::comm::{Serial, ThreadGroup};

    #[test]
    fn processes_stop_together_at_the_next_check_after_any_of_them_is_asked() {
        // one process: at once
        assert!(stop_agreed_on(&Serial, 7, true) && !stop_agreed_on(&Serial, 50, false));
        // three, the last one asked from step 3 on: all stop at the checks after it, none before
        let stops: Vec<Vec<u64>> = std::thread::scope(|sc| {
            let handles: Vec<_> = ThreadGroup::new(3)
                .into_iter()
                .enumerate()
                .map(|(r, c)| {
                    sc.spawn(move || (1..=120).filter(|&s| stop_agreed_on(&c, s, r == 2 && s >= 3)).collect::<Vec<_>>())
                })
                .collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        });
        assert_eq!(stops, vec![vec![STOP_CHECK_STEPS, 2 * STOP_CHECK_STEPS]; 3]);
    }
}
