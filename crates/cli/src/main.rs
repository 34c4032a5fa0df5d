//! `nanoindent`: concurrent multiscale simulation of nanoindentation (MD + DD + GIMP).

mod checkpointing;
mod commands;
mod config;
mod continuum;
mod coupled;
mod indent;
mod model;
mod processes;
mod studies;
mod workers;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Command line of `nanoindent`.
#[derive(Parser, Debug)]
#[command(name = "nanoindent", version, about = "Concurrent multiscale (MD + DD + GIMP) simulation of nanoindentation")]
struct Cli {
    /// Worker threads per process (default: all cores, shared among the MPI processes on this
    /// machine). Results do not depend on it.
    #[arg(long, global = true)]
    threads: Option<usize>,
    /// How idle worker threads wait for the next parallel loop of `run` and `bench`: `spin` (each
    /// keeps its core busy; fastest when every thread has a core, and used only then) or `sleep`
    /// (for a shared machine).
    #[arg(long, global = true, value_enum, default_value = "spin")]
    wait: workers::WaitPolicy,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Print the relaxed 2D triangular lattice of a potential (r0, energy, C11, C12, C66) as JSON.
    Lattice(commands::lattice::Args),
    /// Compute EAM forces and energies of an extended XYZ configuration.
    Forces(commands::forces::Args),
    /// Write a potential's tables as a LAMMPS setfl file (e.g. the built-in Cu for a LAMMPS run).
    Potential(commands::potential::Args),
    /// Run a scenario (the embedded default without CONFIG).
    Run(commands::run::RunArgs),
    /// Validate a scenario and print the derived model without running it.
    Check(commands::run::CheckArgs),
    /// Run the studies of the paper and write a report with plots and the paper's claims beside ours.
    Reproduce(commands::reproduce::Args),
    /// Benchmarks.
    #[command(subcommand)]
    Bench(commands::bench::Bench),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let threads = match cli.threads {
        Some(0) => {
            eprintln!("error: --threads must be at least 1");
            return ExitCode::from(2);
        }
        Some(t) => t,
        None => processes::default_threads(),
    };
    // under mpirun: join the other processes (MPI ends when the guard drops, after the command)
    let _mpi = match processes::start() {
        Ok(g) => g,
        Err(e) => {
            eprintln!("error: {e:#}");
            return ExitCode::FAILURE;
        }
    };
    // The whole command runs inside the pool, so that parallel loops start on a worker thread
    // (no hand-over from the main thread at every loop).
    let pool = match rayon::ThreadPoolBuilder::new().num_threads(threads).build() {
        Ok(p) => p,
        Err(e) => {
            eprintln!("error: cannot start {threads} threads: {e}");
            return ExitCode::FAILURE;
        }
    };
    // spinning workers need a core each: with more threads than this process's share of the
    // cores they would take turns with the thread that has the work
    let spin_fits = threads <= processes::default_threads();
    let spin = |f: Box<dyn FnOnce() -> anyhow::Result<()> + Send>| match cli.wait {
        workers::WaitPolicy::Spin if spin_fits => workers::with_workers_spinning(f),
        _ => f(),
    };
    let result = pool.install(|| match cli.command {
        Command::Lattice(a) => commands::lattice::run(a),
        Command::Forces(a) => commands::forces::run(a),
        Command::Potential(a) => commands::potential::run(a),
        Command::Bench(b) => spin(Box::new(|| commands::bench::run(b))),
        Command::Run(a) => spin(Box::new(|| commands::run::run(a))),
        Command::Check(a) => commands::run::check(a),
        // runs its scenarios as child processes: its own workers must not keep cores busy
        Command::Reproduce(a) => commands::reproduce::run(a),
    });
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.is::<checkpointing::Interrupted>() => {
            eprintln!("{e}");
            ExitCode::from(130)
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            processes::abort_others(1);
            ExitCode::FAILURE
        }
    }
}
