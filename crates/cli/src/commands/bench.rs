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
    /// MUSL steps of a periodic elastic block of material points (4 per cell), on one grid level
    /// or on nested levels refined towards the centre.
    Gimp(GimpArgs),
}

/// Arguments of `bench gimp`.
#[derive(clap::Args, Debug)]
pub struct GimpArgs {
    /// Cells along x and y (4 points per cell).
    #[arg(long, default_value_t = 160)]
    pub cells: usize,
    /// Steps to time.
    #[arg(long, default_value_t = 200)]
    pub steps: u64,
    /// Grid levels: each finer level covers the middle half (each way) of the one before.
    #[arg(long, default_value_t = 1)]
    pub levels: usize,
}

/// MUSL benchmark: prints points, steps, seconds, point_updates_per_s.
fn run_gimp(a: GimpArgs) -> Result<()> {
    use nanoindent_gimp::{Grid, GridShape, LinearElastic, Points, Solver};
    let eam = Eam::load(nanoindent_md::eam::BUILTIN_ZJW04)?;
    let lat = lattice_properties(&eam);
    let material = LinearElastic {
        c11: lat.c11,
        c12: lat.c12,
        c66: lat.c66,
        density: eam.mass_amu / lat.lattice().area_per_atom(),
    };
    let h = 2.0 * lat.r0_a;
    let n = a.cells;
    if a.levels == 0 || n < 4 << a.levels {
        bail!("bench gimp: need at least one level and at least 4 × 2^levels cells");
    }
    let base = GridShape { origin: Vec2::ZERO, h, nx: n, ny: n, periodic: [true, true] };
    let (mut lo, mut size) = (Vec2::ZERO, n as f64 * h);
    let regions: Vec<(Vec2, Vec2)> = (1..a.levels)
        .map(|_| {
            lo += Vec2::splat(0.25 * size);
            size *= 0.5;
            (lo, lo + Vec2::splat(size))
        })
        .collect();
    let grid = Grid::refined(base, &regions).map_err(|e| anyhow::anyhow!(e))?;
    let points = Points::fill_rectangle(Vec2::ZERO, Vec2::splat(n as f64 * h), h, 2, material.density);
    let mut s = Solver::new(grid, points, material);
    s.refine_points();
    let k = std::f64::consts::TAU / (n as f64 * h);
    for (v, x) in s.points.v.iter_mut().zip(&s.points.x) {
        *v = Vec2::new((k * x.y).sin(), (k * x.x).cos()) * 0.05;
    }
    let dt = 0.2 * s.stable_dt();
    let t0 = Instant::now();
    for _ in 0..a.steps {
        s.step(dt);
    }
    let seconds = t0.elapsed().as_secs_f64();
    let np = s.points.len();
    let out = serde_json::json!({
        "points": np,
        "steps": a.steps,
        "seconds": seconds,
        "point_updates_per_s": np as f64 * a.steps as f64 / seconds,
        "threads": rayon::current_num_threads(),
        "scheme": "MUSL",
        "levels": a.levels,
    });
    println!("{}", serde_json::to_string(&out)?);
    Ok(())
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
    let a = match b {
        Bench::Md(a) => a,
        Bench::Gimp(g) => return run_gimp(g),
    };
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
