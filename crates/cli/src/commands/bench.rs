//! `nanoindent bench md`: NVE speed on a periodic crystal, one JSON line.

use anyhow::{Result, bail};
use nanoindent_core::Vec2;
use nanoindent_core::units::FS_TO_PS;
use nanoindent_md::cauchy_born::lattice_properties;
use nanoindent_md::velocity::create_velocities;
use nanoindent_md::{Atoms, Eam, MdSystem, SimBox};
use std::time::Instant;

/// Benchmarks.
#[derive(clap::Subcommand, Debug)]
pub enum Bench {
    /// NVE at 300 K on a periodic triangular crystal of NX atoms per row and NY rows.
    Md(MdArgs),
}

/// Arguments of `bench md`.
#[derive(clap::Args, Debug)]
pub struct MdArgs {
    /// `builtin:Cu-zjw04` or a LAMMPS funcfl (*.eam) / setfl (*.eam.alloy) file.
    #[arg(long, default_value = nanoindent_md::eam::BUILTIN_ZJW04)]
    pub potential: String,
    /// Atoms per close-packed row.
    #[arg(long, default_value_t = 200)]
    pub nx: usize,
    /// Rows (even, so that the crystal is periodic in y).
    #[arg(long, default_value_t = 200)]
    pub ny: usize,
    /// MD steps to time.
    #[arg(long, default_value_t = 1000)]
    pub steps: u64,
    /// Time step, fs.
    #[arg(long, default_value_t = 2.0)]
    pub timestep_fs: f64,
    /// Neighbour-list skin, Å.
    #[arg(long, default_value_t = 1.0)]
    pub skin_a: f64,
    /// Seed of the initial velocities.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// Runs the benchmark and prints atoms, steps, seconds, atom_steps_per_s.
pub fn run(b: Bench) -> Result<()> {
    let Bench::Md(a) = b;
    if a.ny % 2 != 0 || a.nx == 0 || a.ny == 0 {
        bail!(
            "--ny must be even and --nx, --ny positive (a periodic triangular crystal), got nx = {}, ny = {}",
            a.nx,
            a.ny
        );
    }
    let eam = Eam::load(&a.potential)?;
    let lat = lattice_properties(&eam).lattice();
    let bx = SimBox::new(Vec2::ZERO, Vec2::new(a.nx as f64 * lat.r0_a, a.ny as f64 * lat.row_spacing()), [true, true]);
    let mut atoms = Atoms::new(lat.block(a.nx, a.ny), eam.mass_amu);
    create_velocities(&mut atoms, 300.0, a.seed);
    let mut sys = MdSystem::new(atoms, bx, eam, a.skin_a, a.timestep_fs * FS_TO_PS)?;
    let e0 = sys.potential_energy + nanoindent_md::integrate::kinetic_energy(&sys.atoms);
    let t0 = Instant::now();
    for _ in 0..a.steps {
        sys.step()?;
    }
    let seconds = t0.elapsed().as_secs_f64();
    let e1 = sys.potential_energy + nanoindent_md::integrate::kinetic_energy(&sys.atoms);
    let n = sys.atoms.len();
    let out = serde_json::json!({
        "atoms": n,
        "steps": a.steps,
        "seconds": seconds,
        "atom_steps_per_s": (n as f64 * a.steps as f64) / seconds,
        "threads": rayon::current_num_threads(),
        "neighbor_builds": sys.nlist.builds,
        "energy_drift_eV_per_atom": (e1 - e0) / n as f64,
        "potential": a.potential,
    });
    println!("{}", serde_json::to_string(&out)?);
    Ok(())
}
