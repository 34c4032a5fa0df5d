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
    /// The cost of the dislocation part of a step (superposition boundary data, hat stress at
    /// the cores, glide) against the GIMP step, on a free block with dislocations scattered in it.
    Dd(DdArgs),
}

/// Arguments of `bench dd`.
#[derive(clap::Args, Debug)]
pub struct DdArgs {
    /// Cells of 2 r0 along x and y (4 points per cell).
    #[arg(long, default_value_t = 160)]
    pub cells: usize,
    /// Dislocations.
    #[arg(long, default_value_t = 200)]
    pub dislocations: usize,
    /// Steps to time.
    #[arg(long, default_value_t = 100)]
    pub steps: u64,
}

/// DD benchmark: prints points, dislocations, seconds of GIMP and of DD, and their ratio.
fn run_dd(a: DdArgs) -> Result<()> {
    use nanoindent_coupling::superposition::Superposition;
    use nanoindent_dd::dynamics::{Body, Mobility};
    use nanoindent_dd::{Dislocations, Isotropic};
    use nanoindent_gimp::points::{SURFACE_LEFT, SURFACE_RIGHT, SURFACE_TOP};
    use nanoindent_gimp::{Grid, Points, Solver};
    let (m, r0) = builtin_continuum()?;
    let (h, n) = (2.0 * r0, a.cells);
    let size = n as f64 * h;
    let mut grid = Grid::new(Vec2::splat(-2.0 * h), h, n + 5, n + 5, [false, false]);
    grid.fix_where(|x| x.y <= 0.0);
    let mut s = Solver::new(grid, Points::fill_rectangle(Vec2::ZERO, Vec2::splat(size), h, 2, m.density), m);
    s.track_nodal_stress = true;
    let mut dd = Dislocations::new(Isotropic::from_stiffness(m.c11, m.c12, m.c66, r0), r0);
    let mut rng = nanoindent_core::rng::Stream::new(1, 7);
    for k in 0..a.dislocations {
        let x = Vec2::new(0.1 + 0.8 * rng.uniform(), 0.1 + 0.8 * rng.uniform()) * size;
        dd.add(x, 1 + k % 2, if rng.uniform() < 0.5 { 1.0 } else { -1.0 }, 1.0, 0.0);
    }
    let mut sup = Superposition::new(&s, SURFACE_LEFT | SURFACE_RIGHT | SURFACE_TOP);
    let mobility = Mobility { drag_pa_s: 1.5e-4, thickness_a: 2.0871, speed_cap_a_per_ps: 0.5 * m.c_shear() };
    let body = Body { lo: Vec2::ZERO, hi: Vec2::splat(size), free: [true, true, false, true], no_birth: None };
    let dt = 0.2 * s.stable_dt();
    let (mut query, mut hat) = (Vec::new(), Vec::new());
    let (mut t_gimp, mut t_dd) = (0.0, 0.0);
    let zone = Some((Vec2::new(0.45 * size, 0.95 * size), Vec2::new(0.55 * size, size + h)));
    for k in 0..a.steps {
        let t0 = Instant::now();
        sup.apply(&mut s, &dd, dt, zone);
        let t1 = Instant::now();
        s.step(dt);
        let t2 = Instant::now();
        sup.hat_stress(&mut s, &dd, &mut query, &mut hat);
        dd.step(k as f64 * dt, dt, &hat, &mobility, &body);
        let t3 = Instant::now();
        t_gimp += (t2 - t1).as_secs_f64();
        t_dd += (t1 - t0).as_secs_f64() + (t3 - t2).as_secs_f64();
    }
    let out = serde_json::json!({
        "points": s.points.len(),
        "dislocations": a.dislocations,
        "surface_points": s.points.surface.iter().filter(|&&f| f & (SURFACE_LEFT | SURFACE_RIGHT | SURFACE_TOP) != 0).count(),
        "steps": a.steps,
        "gimp_s": t_gimp,
        "dd_s": t_dd,
        "dd_over_gimp": t_dd / t_gimp,
        "threads": rayon::current_num_threads(),
    });
    super::print_out(&serde_json::to_string(&out)?)?;
    Ok(())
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

/// The continuum of the built-in Cu lattice (its Cauchy–Born constants and density) and its
/// lattice spacing r0 (Å).
fn builtin_continuum() -> Result<(nanoindent_gimp::LinearElastic, f64)> {
    let eam = Eam::load(nanoindent_md::eam::BUILTIN_ZJW04)?;
    let lat = lattice_properties(&eam);
    let m = nanoindent_gimp::LinearElastic {
        c11: lat.c11,
        c12: lat.c12,
        c66: lat.c66,
        density: eam.mass_amu / lat.lattice().area_per_atom(),
    };
    Ok((m, lat.r0_a))
}

/// MUSL benchmark: prints points, steps, seconds, point_updates_per_s.
fn run_gimp(a: GimpArgs) -> Result<()> {
    use nanoindent_gimp::{Grid, GridShape, Points, Solver};
    let (material, r0) = builtin_continuum()?;
    let h = 2.0 * r0;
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
    super::print_out(&serde_json::to_string(&out)?)?;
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
        Bench::Dd(d) => return run_dd(d),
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
    let comm = crate::processes::comm();
    if comm.size() > 1 {
        sys.forces.comm = Some(comm.clone());
        // each process integrates its own and ghost atoms (the first step, before the shares
        // are made, is a full one)
        sys.partial = true;
    }
    sys.forces.pass_seconds = [0.0; 3];
    let e0 = sys.potential_energy + nanoindent_md::integrate::kinetic_energy(&sys.atoms);
    let t0 = Instant::now();
    for _ in 0..a.steps {
        sys.step()?;
    }
    sys.synchronize_all(&mut []);
    let seconds = t0.elapsed().as_secs_f64();
    let e1 = sys.potential_energy + nanoindent_md::integrate::kinetic_energy(&sys.atoms);
    let n = sys.atoms.len();
    let out = serde_json::json!({
        "atoms": n,
        "steps": a.steps,
        "seconds": seconds,
        "atom_steps_per_s": (n as f64 * a.steps as f64) / seconds,
        "threads": rayon::current_num_threads(),
        "processes": comm.size(),
        "density_pass_s": sys.forces.pass_seconds[0],
        "embedding_pass_s": sys.forces.pass_seconds[1],
        "force_pass_s": sys.forces.pass_seconds[2],
        "neighbor_builds": sys.nlist.builds,
        "energy_drift_eV_per_atom": (e1 - e0) / n as f64,
        "potential": a.potential,
    });
    super::print_out(&serde_json::to_string(&out)?)?;
    Ok(())
}
