//! `nanoindent run [CONFIG] [--out DIR] [--set key=value]…` and `nanoindent check CONFIG`.

use crate::config::{Config, Method};
use crate::indent::step;
use crate::model::{MdModel, build};
use anyhow::{Context, Result, bail};
use nanoindent_core::analysis::first_load_drop;
use nanoindent_core::units::{EV_PER_A_TO_NN, EV_PER_A2_TO_N_PER_M};
use nanoindent_io::csv::CsvWriter;
use nanoindent_io::lammps_dump::DumpWriter;
use nanoindent_md::centro::centro_symmetry;
use nanoindent_md::contact::ForceContact;
use nanoindent_md::integrate::{kinetic_energy, temperature};
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The embedded default scenario (`scenarios/default.toml`).
pub const DEFAULT_SCENARIO: &str = include_str!("../../../../scenarios/default.toml");

/// Arguments of `run`.
#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// Scenario file (TOML); without it the embedded default scenario runs.
    pub config: Option<PathBuf>,
    /// Output folder (must not exist or be empty); default `output.dir` of the config.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Override a config key, e.g. --set indenter.radius_nm=7.2 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Continue the interrupted run in DIR from its checkpoint (with DIR/config.toml unless a
    /// CONFIG is given, which must be the same configuration).
    #[arg(long, value_name = "DIR")]
    pub resume: Option<PathBuf>,
}

/// Arguments of `check`.
#[derive(clap::Args, Debug)]
pub struct CheckArgs {
    /// Scenario file (TOML).
    pub config: PathBuf,
    /// Override a config key (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
}

/// Reads a scenario (or the default one) with overrides.
pub fn read_config(path: Option<&Path>, sets: &[String]) -> Result<Config> {
    match path {
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("cannot read {}", p.display()))?;
            let mut cfg = Config::parse(&p.display().to_string(), &text, sets)?;
            // a relative potential path is relative to the scenario file (if it is there)
            let pot = Path::new(&cfg.material.potential);
            if !cfg.material.potential.starts_with("builtin:")
                && pot.is_relative()
                && let Some(beside) = p.parent().map(|d| d.join(pot)).filter(|b| b.exists())
            {
                cfg.material.potential = beside.display().to_string();
            }
            Ok(cfg)
        }
        None => Config::parse("the default scenario (scenarios/default.toml)", DEFAULT_SCENARIO, sets),
    }
}

/// `check`: validates and prints the derived model as JSON.
pub fn check(a: CheckArgs) -> Result<()> {
    let cfg = read_config(Some(&a.config), &a.sets)?;
    if cfg.method == Method::Gimp {
        let (_, described) = crate::continuum::build(&cfg)?;
        super::print_out(&serde_json::to_string_pretty(&described)?)?;
        return Ok(());
    }
    if cfg.method == Method::Coupled {
        let (model, derived) = crate::coupled::build(&cfg)?;
        let c = model.coupling.as_ref().expect("a coupled model");
        let mut out = serde_json::to_value(&derived)?;
        out["method"] = "coupled".into();
        out["points"] = c.solver.points.len().into();
        out["driven_atoms"] = c.outer.len().into();
        out["continuum_timestep_fs"] = (c.dt_ps * 1e3).into();
        out["zones_A"] = serde_json::json!({
            "outer": c.zones.outer_a, "incommunicado": c.zones.incommunicado_a, "inner": c.zones.inner_a,
            "md_region": [[c.zones.lo.x, c.zones.lo.y], [c.zones.hi.x, c.zones.hi.y]],
        });
        super::print_out(&serde_json::to_string_pretty(&out)?)?;
        return Ok(());
    }
    let (_, derived) = build(&cfg)?;
    super::print_out(&serde_json::to_string_pretty(&derived)?)?;
    Ok(())
}

/// The output folder: an explicit one must be new or empty; the config's default gets a numbered
/// suffix if taken, so that no earlier run is overwritten.
fn output_dir(explicit: Option<&Path>, from_config: &str) -> Result<PathBuf> {
    let empty_or_missing = |p: &Path| !p.exists() || p.read_dir().map(|mut d| d.next().is_none()).unwrap_or(false);
    if let Some(p) = explicit {
        if !empty_or_missing(p) {
            bail!(
                "--out {}: the folder exists and is not empty; a run never overwrites an earlier one (choose another --out)",
                p.display()
            );
        }
        return Ok(p.to_path_buf());
    }
    let base = PathBuf::from(from_config);
    if empty_or_missing(&base) {
        return Ok(base);
    }
    for k in 2..10_000 {
        let p = PathBuf::from(format!("{from_config}-{k}"));
        if empty_or_missing(&p) {
            return Ok(p);
        }
    }
    bail!("no free output folder next to {from_config}")
}

/// A new run folder (see [`output_dir`]) with the resolved configuration in it, and its log
/// (echoed on stderr when `echo`).
fn new_run_folder(explicit: Option<&Path>, cfg: &Config, echo: bool) -> Result<(PathBuf, Log)> {
    let dir = output_dir(explicit, &cfg.output.dir)?;
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    nanoindent_io::write_atomic(&dir.join("config.toml"), cfg.to_toml().as_bytes())?;
    let log = Log { file: std::fs::File::create(dir.join("log.txt"))?, echo };
    Ok((dir, log))
}

/// The private output folder of a process other than rank 0 (which alone writes the run's
/// folder): the same files are made there, and removed at the end.
struct ScratchFolder(PathBuf);

impl ScratchFolder {
    /// A new scratch folder for this process, in the system's temporary folder.
    fn new(rank: usize) -> Self {
        ScratchFolder(std::env::temp_dir().join(format!("nanoindent-rank{rank}-{}", std::process::id())))
    }
}

impl Drop for ScratchFolder {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A line in log.txt (and on stderr when not drawing a progress bar).
struct Log {
    file: std::fs::File,
    echo: bool,
}

impl Log {
    fn line(&mut self, s: &str) -> Result<()> {
        writeln!(self.file, "{s}")?;
        self.file.flush()?;
        if self.echo {
            eprintln!("{s}");
        }
        Ok(())
    }
}

/// Mean of the load over an output interval (the force-based contact acts in impulses).
#[derive(Default, serde::Serialize, serde::Deserialize)]
struct MeanLoad {
    sum: f64,
    count: u64,
}

impl MeanLoad {
    fn add(&mut self, load: f64) {
        self.sum += load;
        self.count += 1;
    }

    /// The mean since the last call, and a fresh start.
    fn take(&mut self) -> f64 {
        let m = if self.count > 0 { self.sum / self.count as f64 } else { 0.0 };
        *self = MeanLoad::default();
        m
    }
}

/// Progress on a terminal (a bar) or in plain lines every tenth of the run; none on the processes
/// of a run other than rank 0.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    total: u64,
    last: u64,
    shown: bool,
}

impl Progress {
    fn new(total: u64, tty: bool) -> Self {
        let shown = crate::processes::writes_output();
        let bar = (tty && shown).then(|| {
            let b = indicatif::ProgressBar::new(total);
            b.set_style(
                indicatif::ProgressStyle::with_template("{bar:30} {percent:>3}% {msg} ETA {eta}")
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            b
        });
        Progress { bar, total, last: 0, shown }
    }

    fn update(&mut self, step: u64, msg: String) {
        let t = self.total.max(1);
        if let Some(b) = &self.bar {
            b.set_position(step);
            b.set_message(msg);
        } else if self.shown && (step * 10 / t > self.last * 10 / t || step == self.total) {
            eprintln!("{:>3}% {msg}", step * 100 / t);
            self.last = step;
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

/// Maximum load, its depth, and the first load drop (index) of the loading part of a curve.
fn curve_summary(curve: &[(f64, f64)]) -> (f64, f64, Option<usize>) {
    if curve.is_empty() {
        return (0.0, 0.0, None);
    }
    let (mut max_load, mut depth_at_max) = (f64::MIN, 0.0);
    for &(d, l) in curve {
        if l > max_load {
            max_load = l;
            depth_at_max = d;
        }
    }
    let depths: Vec<f64> = curve.iter().map(|p| p.0).collect();
    let loads: Vec<f64> = curve.iter().map(|p| p.1).collect();
    // the first drop belongs to the first loading stage: look only up to the deepest point
    let deepest = depths.iter().enumerate().fold(0, |b, (k, d)| if *d > depths[b] { k } else { b });
    (max_load, depth_at_max, first_load_drop(&depths[..=deepest], &loads[..=deepest]))
}

/// Writes one dump frame of the model, and its snapshot pictures when `pictures` is set.
fn dump(model: &MdModel, w: &mut DumpWriter, pictures: Option<&Path>) -> Result<()> {
    let a = &model.sys.atoms;
    let csp = centro_symmetry(a, &model.sys.nlist, model.lattice.r0_a);
    if let Some(dir) = pictures {
        snapshots(model, &csp, dir)?;
    }
    // a coupled model's atoms in the workpiece frame, where its continuum is
    let shift = model.coupling.as_ref().map_or(nanoindent_core::Vec2::ZERO, |c| c.offset);
    let rows: Vec<Vec<f64>> = (0..a.len())
        .map(|k| {
            let ty = if a.fixed[k] { 2.0 } else { 1.0 };
            let x = a.x[k] + shift;
            vec![a.id[k] as f64, ty, x.x, x.y, 0.0, a.v[k].x, a.v[k].y, a.energy[k], csp[k]]
        })
        .collect();
    let bx = &model.sys.bx;
    let (ylo, yhi) = a.x.iter().fold((f64::MAX, f64::MIN), |(l, h), p| (l.min(p.y + shift.y), h.max(p.y + shift.y)));
    let xb = if bx.periodic[0] { "pp" } else { "ss" };
    let (xlo, xhi) = if bx.periodic[0] {
        (bx.lo.x, bx.hi.x)
    } else {
        a.x.iter().fold((f64::MAX, f64::MIN), |(l, h), p| (l.min(p.x + shift.x), h.max(p.x + shift.x)))
    };
    w.frame(
        model.sys.step,
        [(xlo, xhi), (ylo - 0.5, yhi + 0.5), (-0.5, 0.5)],
        [xb, "ss", "pp"],
        &["id", "type", "x", "y", "z", "vx", "vy", "c_pe", "c_csp"],
        &rows,
    )?;
    Ok(())
}

/// What a checkpoint of an MD or coupled run holds: the model and the time loop's own state.
#[derive(serde::Serialize, serde::Deserialize)]
struct MdRunState {
    model: MdModel,
    force_contact: ForceContact,
    total_steps: u64,
    curve: Vec<(f64, f64)>,
    mean: MeanLoad,
    stage: usize,
    point_frames: Vec<(f64, String)>,
    /// The output files and their lengths at the checkpoint, bytes.
    files: Vec<(String, u64)>,
}

/// The configuration of a run: the scenario (or the default), or the resumed folder's own.
fn run_config(a: &RunArgs) -> Result<Config> {
    match (&a.resume, &a.config) {
        (Some(dir), None) => read_config(Some(&dir.join("config.toml")), &a.sets),
        _ => read_config(a.config.as_deref(), &a.sets),
    }
}

/// Writes `snapshot_NNNNNN.png` (the whole model: atoms by slip indicator `csp`, continuum cells
/// by σ_y, discrete dislocations) and `closeup_NNNNNN.png` (the atoms under the indenter).
fn snapshots(model: &MdModel, csp: &[f64], dir: &Path) -> Result<()> {
    use nanoindent_core::units::EV_PER_A3_TO_GPA;
    use nanoindent_io::snapshot::{Snapshot, write_png};
    let step = model.sys.step;
    let time = step as f64 * model.sys.dt_ps;
    let shift = model.coupling.as_ref().map_or(nanoindent_core::Vec2::ZERO, |c| c.offset);
    let at = &model.sys.atoms;
    let atoms: Vec<[f64; 3]> = (0..at.len()).map(|k| [at.x[k].x + shift.x, at.x[k].y + shift.y, csp[k]]).collect();
    let (mut cells, mut dislocations) = (Vec::new(), Vec::new());
    if let Some(c) = &model.coupling {
        let p = &c.solver.points;
        cells = (0..p.len())
            .map(|k| [p.x[k].x, p.x[k].y, p.half_width[k], p.stress[k].yy / model.thickness_a * EV_PER_A3_TO_GPA])
            .collect();
        if let Some(dd) = &c.dd {
            dislocations = dd
                .set
                .list
                .iter()
                .filter(|d| d.state == nanoindent_dd::State::Dd)
                .map(|d| [d.x.x, d.x.y, d.sign])
                .collect();
        }
    }
    let tip = model.tip(model.motion.depth_a) + shift;
    let outline: Vec<(f64, f64)> = match model.shape {
        Some(shape) => {
            let reach = match shape {
                nanoindent_core::Shape::Cylinder { radius_a } => radius_a,
                nanoindent_core::Shape::Wedge { .. } => 60.0,
            };
            (0..=80)
                .filter_map(|k| {
                    let dx = reach * (k as f64 / 40.0 - 1.0);
                    shape.profile(dx).map(|h| (tip.x + dx, tip.y + h))
                })
                .collect()
        }
        None => Vec::new(),
    };
    // the whole model
    let (mut lo, mut hi) = (nanoindent_core::Vec2::splat(f64::MAX), nanoindent_core::Vec2::splat(f64::MIN));
    for q in atoms.iter().map(|a| [a[0], a[1]]).chain(cells.iter().map(|c| [c[0], c[1]])) {
        lo = lo.min(nanoindent_core::Vec2::new(q[0], q[1]));
        hi = hi.max(nanoindent_core::Vec2::new(q[0], q[1]));
    }
    let pad = 0.02 * (hi.x - lo.x);
    let title = format!("t = {time:.1} ps, depth {:.2} Å", model.motion.depth_a);
    let whole = Snapshot {
        title: &title,
        window: [lo.x - pad, hi.x + pad, lo.y - pad, hi.y + pad + 0.04 * (hi.x - lo.x)],
        cells: &cells,
        cell_label: "σ_y (GPa)",
        atoms: &atoms,
        r0_a: model.lattice.r0_a,
        dislocations: &dislocations,
        indenter: &outline,
    };
    write_png(&dir.join(format!("snapshot_{step:06}.png")), &whole)?;
    // the atoms under the indenter: a coupled model's MD region, a third of a pure-MD workpiece
    let (alo, ahi) = atoms.iter().fold((f64::MAX, f64::MIN), |(l, h), a| (l.min(a[0]), h.max(a[0])));
    let share = if model.coupling.is_some() { 1.05 } else { 1.0 / 3.0 };
    let w = ((ahi - alo) * share).max(60.0);
    let top = model.surface_y + shift.y;
    let close = Snapshot {
        window: [tip.x - 0.5 * w, tip.x + 0.5 * w, top - 0.6 * w, top + 0.08 * w],
        cells: &[],
        dislocations: &[],
        ..whole
    };
    write_png(&dir.join(format!("closeup_{step:06}.png")), &close)?;
    Ok(())
}

/// `run`.
pub fn run(a: RunArgs) -> Result<()> {
    let cfg = run_config(&a)?;
    let comm = crate::processes::comm();
    let lead = comm.rank() == 0;
    if comm.size() > 1 && a.resume.is_some() {
        bail!(
            "--resume with {} MPI processes: resume serially (with threads); a checkpoint does not depend on how many processes wrote it",
            comm.size()
        );
    }
    let scratch = (!lead).then(|| ScratchFolder::new(comm.rank()));
    let out = scratch.as_ref().map(|s| s.0.as_path()).or(a.out.as_deref());
    if let Some(d) = &a.resume {
        crate::checkpointing::check_belongs(d, &cfg)?;
        if a.out.is_some() {
            bail!("--resume continues the run in its own folder: drop --out");
        }
    }
    crate::checkpointing::catch_ctrl_c();
    if cfg.method == Method::Gimp {
        return run_continuum(cfg, out, a.resume.as_deref());
    }
    let (mut fresh, derived) = if cfg.method == Method::Coupled { crate::coupled::build(&cfg)? } else { build(&cfg)? };
    if comm.size() > 1 {
        fresh.sys.forces.comm = Some(comm.clone());
    }
    let cfg_hash = crate::checkpointing::config_hash(&cfg);
    let tty = std::io::stderr().is_terminal();
    let echo = !tty && lead;
    let wall = Instant::now();
    let mut names = vec!["log.txt", "load_depth.csv", "thermo.csv", "atoms.lammpstrj"];
    let mut thermo_columns = vec!["step", "time_ps", "temperature_K", "potential_eV", "kinetic_eV", "total_eV"];
    if fresh.coupling.is_some() {
        thermo_columns.extend([
            "core_temperature_K",
            "incommunicado_temperature_K",
            "continuum_kinetic_eV",
            "dislocations_detected",
            "dislocations_in_md",
        ]);
    }
    let with_dd = fresh.coupling.as_ref().is_some_and(|c| c.dd.is_some());
    if with_dd {
        names.push("dislocations.csv");
        thermo_columns.extend([
            "dislocations_in_continuum",
            "dislocations_passed",
            "dislocations_returned",
            "dislocations_exited",
        ]);
    }
    let load_columns = ["step", "time_ps", "depth_A", "load_nN", "load_N_per_m", "load_x_nN", "load_mean_nN"];
    let (dir, mut model, mut log, mut load_csv, mut thermo, mut coupled_dd_csv, mut dumps, start);
    let (mut force_contact, total_steps, mut curve, mut mean, mut stage, mut point_frames);
    if let Some(d) = &a.resume {
        // the saved state over a freshly built model (for what a checkpoint does not hold)
        let (header, st): (_, MdRunState) = nanoindent_io::checkpoint::read(&d.join(crate::checkpointing::FILE))?;
        dir = d.clone();
        let files = &st.files;
        let reopen = |n: &str| -> Result<std::fs::File> {
            let len = crate::checkpointing::length_of(files, n)?;
            Ok(nanoindent_io::checkpoint::reopen_at(&dir.join(n), len)?)
        };
        log = Log { file: reopen("log.txt")?, echo };
        let len = |n: &str| crate::checkpointing::length_of(files, n);
        load_csv = CsvWriter::resume(&dir.join("load_depth.csv"), load_columns.len(), len("load_depth.csv")?)?;
        thermo = CsvWriter::resume(&dir.join("thermo.csv"), thermo_columns.len(), len("thermo.csv")?)?;
        coupled_dd_csv = match with_dd {
            true => Some(CsvWriter::resume(
                &dir.join("dislocations.csv"),
                DISLOCATION_COLUMNS.len(),
                len("dislocations.csv")?,
            )?),
            false => None,
        };
        dumps = DumpWriter::resume(&dir.join("atoms.lammpstrj"), len("atoms.lammpstrj")?)?;
        MdRunState { model, force_contact, total_steps, curve, mean, stage, point_frames, .. } = st;
        if let (Some(c), Some(f)) = (model.coupling.as_mut(), fresh.coupling.as_ref()) {
            c.solver.hyperelastic = f.solver.hyperelastic.clone();
        }
        start = model.sys.step;
        log.line(&crate::checkpointing::resumed_line(&header, start as f64 * model.sys.dt_ps))?;
    } else {
        model = fresh;
        (dir, log) = new_run_folder(out, &cfg, echo)?;
        log.line(&format!(
            "nanoindent {}: {} atoms ({} fixed), {} steps of {} fs, output in {}",
            env!("CARGO_PKG_VERSION"),
            derived.atoms,
            derived.fixed_atoms,
            derived.steps,
            derived.timestep_fs,
            dir.display()
        ))?;
        let relaxed_surface_y = model.prepare(&cfg)?;
        let rep = model.relax.expect("relaxed");
        log.line(&format!(
            "relaxed at 0 K: {} iterations, max force {:.2e} eV/Å{}, surface at y = {:.4} Å",
            rep.iterations,
            rep.max_force,
            if rep.converged { "" } else { " (NOT converged: raise relax.max_iterations)" },
            relaxed_surface_y
        ))?;
        if let Some(line) = model.coupling.as_ref().and_then(|c| c.dd.as_ref()).and_then(|dd| dd.sources_line()) {
            log.line(&line)?;
        }
        // (a thermalised model starts its tip a little above depth zero: count from there)
        total_steps = (crate::model::duration_ps(&cfg, &model.motion) / model.sys.dt_ps).ceil() as u64;
        if model.motion.depth_a != 0.0 {
            log.line(&format!(
                "thermalised at {} K: depth zero at the top row's mean height y = {:.4} Å, the tip starts {:.3} Å above it; {} steps",
                cfg.temperature.initial_k, model.surface_y, -model.motion.depth_a, total_steps
            ))?;
            if let Some(c) = model.coupling.as_ref() {
                let s = c.solver.thermal_stress();
                if s != nanoindent_core::Sym2::ZERO {
                    log.line(&format!(
                        "the continuum takes the atoms' thermal expansion: the lattice's thermal stress at {} K, \
                         σxx = {:.4e}, σyy = {:.4e} eV/Å² per layer (a free thermal strain of {:.3} %), is added to every \
                         material point's",
                        cfg.temperature.initial_k,
                        s.xx,
                        s.yy,
                        100.0 * nanoindent_md::thermal_stress::free_thermal_strain(s, &model.lattice)
                    ))?;
                }
            }
            let t = &cfg.temperature;
            let critical = model.breathing_damping_ps(&cfg);
            let tau = t.equilibrate_damping_ps.unwrap_or(critical);
            let left = crate::model::breathing_swing_left(t.equilibrate_ps, tau, critical);
            log.line(&format!(
                "equilibrated {} ps with Langevin damping {tau:.2} ps ({}): about {:.0} % of the thermal expansion's \
                 swing left{}",
                t.equilibrate_ps,
                if t.equilibrate_damping_ps.is_none() {
                    "critical for the workpiece's slowest breathing mode".to_string()
                } else {
                    format!("critical would be {critical:.2} ps")
                },
                100.0 * left,
                if left > 0.1 {
                    format!(
                        "; WARNING: the top still swings by that much, an error in the depth: raise \
                         temperature.equilibrate_ps to {:.0} ps or more",
                        (8.0 * tau).ceil()
                    )
                } else {
                    String::new()
                }
            ))?;
        }
        load_csv = CsvWriter::create(&dir.join("load_depth.csv"), &load_columns)?;
        thermo = CsvWriter::create(&dir.join("thermo.csv"), &thermo_columns)?;
        coupled_dd_csv = match with_dd {
            true => Some(dislocations_csv(&dir)?),
            false => None,
        };
        dumps = DumpWriter::create(&dir.join("atoms.lammpstrj"))?;
        model.sys.options.per_atom_energy = true;
        model.sys.compute_forces();
        dump(&model, &mut dumps, (cfg.output.snapshots && lead).then_some(dir.as_path()))?;
        // a coupled model's continuum: ParaView frames with the atom frames
        point_frames = Vec::new();
        if let Some(c) = &model.coupling {
            crate::continuum::write_points(&c.solver, &dir.join("points_000000.vtu"))?;
            point_frames.push((0.0, "points_000000.vtu".to_string()));
        }
        force_contact = ForceContact::new(model.sys.atoms.len());
        curve = Vec::new();
        stage = model.motion.stage_index();
        mean = MeanLoad::default();
        start = 0;
    }
    let rep = model.relax.expect("relaxed");
    let pictures = (cfg.output.snapshots && lead).then_some(dir.as_path());
    let dt = model.sys.dt_ps;
    let every = ((cfg.output.every_ps / dt).round() as u64).max(1);
    let dump_every = (cfg.output.dump_every_ps / dt).round() as u64;
    let checkpoint_every = (cfg.output.checkpoint_every_ps / dt).round() as u64;
    let mut thermo_row = Vec::with_capacity(thermo_columns.len());
    let mut progress = Progress::new(total_steps, tty);
    let t_loop = Instant::now();
    // (the wall-time figures of summary.json count the time loop alone, not the equilibration)
    let forces_s0: f64 = model.sys.forces.pass_seconds.iter().sum();
    let continuum_s0 = model.coupling.as_ref().map_or(0.0, |c| c.seconds.get());
    let gimp_s0 = model.coupling.as_ref().map_or(0.0, |c| c.gimp_seconds);
    // with several processes each integrates its own and ghost atoms (docs/parallel.md): all
    // atoms are brought up to date before anything reads them, and the loads of the steps
    // between outputs are put together at the outputs
    let partial = comm.size() > 1 && crate::indent::may_step_partially(&model);
    model.sys.partial = partial;
    force_contact.log_loads = partial;
    // and the processes share the handshake's fit and the continuum's points and nodes, each
    // point's state held where it is computed until an output gathers them
    let shared_continuum = comm.size() > 1 && model.coupling.as_mut().is_some_and(|c| c.share_continuum(comm.clone()));
    let gather_points = |model: &mut MdModel| {
        if shared_continuum && let Some(c) = model.coupling.as_mut() {
            c.solver.synchronize_points();
        }
    };
    while model.sys.step < total_steps {
        // (all processes stop at the same step)
        let stop = crate::checkpointing::stop_agreed(comm.as_ref(), model.sys.step);
        let s = model.sys.step;
        if stop || (checkpoint_every > 0 && s > start && s % checkpoint_every == 0) {
            if partial {
                for l in force_contact.resolve_loads(comm.as_ref()) {
                    mean.add(l.y);
                }
                model.sys.synchronize_all(&mut [force_contact.forces_mut()]);
            }
            gather_points(&mut model);
            if stop {
                log.line(&format!("t = {:.3} ps: interrupted; checkpoint written at step {s}", s as f64 * dt))?;
            }
            load_csv.flush()?;
            thermo.flush()?;
            if let Some(c) = coupled_dd_csv.as_mut() {
                c.flush()?;
            }
            let files = crate::checkpointing::file_lengths(&dir, &names)?;
            let st = MdRunState { model, force_contact, total_steps, curve, mean, stage, point_frames, files };
            let saved = crate::checkpointing::save(&dir, cfg_hash, s, &st);
            MdRunState { model, force_contact, curve, mean, stage, point_frames, .. } = st;
            saved?;
            if stop {
                return Err(crate::checkpointing::Interrupted { step: s, dir }.into());
            }
        }
        let s = s + 1;
        let dump_now = (dump_every > 0 && s % dump_every == 0) || s == total_steps;
        model.sys.options.per_atom_energy = dump_now;
        let (depth, mut load) = step(&mut model, &mut force_contact)?;
        let time = s as f64 * dt;
        let output_now = s % every == 0 || s == total_steps;
        let detect_now = model.coupling.as_ref().is_some_and(|c| c.detection_every > 0 && s % c.detection_every == 0);
        if !partial {
            mean.add(load.y);
        } else {
            if output_now {
                for l in force_contact.resolve_loads(comm.as_ref()) {
                    mean.add(l.y);
                    load = l;
                }
            }
            if output_now || detect_now || dump_now {
                model.sys.synchronize();
            }
        }
        if dump_now {
            gather_points(&mut model);
        }
        if let Some(c) = model.coupling.as_mut()
            && detect_now
        {
            for r in c.return_held(&mut model.sys.atoms) {
                let found = match r.found {
                    Some(f) => format!(
                        "the band finds it at ({:.1}, {:.1}) Å, slip system {}°",
                        f.centroid.x,
                        f.centroid.y,
                        60 * f.slip
                    ),
                    None => "the band does not find it".to_string(),
                };
                log.line(&format!(
                    "t = {time:.3} ps: discrete dislocation {} returned into the atoms, from ({:.1}, {:.1}) to ({:.1}, {:.1}) Å; {found}",
                    r.id, r.from.x, r.from.y, r.to.x, r.to.y
                ))?;
            }
            for (f, to) in c.check_and_pass(&mut model.sys.atoms) {
                let whereto = match to {
                    Some(x) => format!("passed into the continuum at ({:.1}, {:.1}) Å", x.x, x.y),
                    None => {
                        "kept in the atoms (no [dislocations], or its plane does not leave the MD region)".to_string()
                    }
                };
                log.line(&format!(
                    "t = {time:.3} ps: dislocation detected at ({:.1}, {:.1}) Å, slip system {}° (slip {:+} b), match {:.2}; {whereto}",
                    f.centroid.x,
                    f.centroid.y,
                    60 * f.slip,
                    f.sense,
                    f.residual
                ))?;
            }
        }
        if let Some(c) = model.coupling.as_mut() {
            for (t, h) in c.dd_events.drain(..) {
                log.line(&happening_line(t, h))?;
            }
        }
        if model.motion.stage_index() != stage {
            stage = model.motion.stage_index();
            log.line(&format!("t = {time:.3} ps: stage {stage} begins at depth {depth:.4} Å"))?;
        }
        if output_now {
            let points_ke = model.coupling.as_mut().map(|c| c.solver.points_kinetic_energy());
            let load_nn = load.y * EV_PER_A_TO_NN;
            let per_length = load.y * EV_PER_A2_TO_N_PER_M / model.thickness_a;
            let mean_nn = mean.take() * EV_PER_A_TO_NN;
            load_csv.row(&[s as f64, time, depth, load_nn, per_length, load.x * EV_PER_A_TO_NN, mean_nn])?;
            let ke = kinetic_energy(&model.sys.atoms);
            let pe = model.sys.potential_energy;
            thermo_row.clear();
            thermo_row.extend([s as f64, time, temperature(&model.sys.atoms), pe, ke, pe + ke]);
            if let Some(c) = &model.coupling {
                let (core, band) = c.zone_temperatures(&model.sys.atoms);
                thermo_row.extend([
                    core,
                    band,
                    points_ke.unwrap_or_default(),
                    c.detected as f64,
                    c.dislocations_in_md() as f64,
                ]);
                if let Some(dd) = &c.dd {
                    let count = |st| dd.set.list.iter().filter(|d| d.state == st).count() as f64;
                    thermo_row.extend([
                        count(nanoindent_dd::State::Dd),
                        c.passed as f64,
                        c.returned as f64,
                        count(nanoindent_dd::State::Exited),
                    ]);
                }
            }
            thermo.row(&thermo_row)?;
            if let (Some(csv), Some(dd)) =
                (coupled_dd_csv.as_mut(), model.coupling.as_ref().and_then(|c| c.dd.as_ref()))
            {
                dislocation_rows(csv, &dd.set, time)?;
            }
            load_csv.flush()?;
            thermo.flush()?;
            curve.push((depth, mean_nn));
            progress.update(s, format!("t {time:.2} ps  depth {depth:.2} Å  load {mean_nn:.2} nN"));
        }
        if dump_now {
            dump(&model, &mut dumps, pictures)?;
            if let Some(c) = &model.coupling {
                let name = format!("points_{s:06}.vtu");
                crate::continuum::write_points(&c.solver, &dir.join(&name))?;
                point_frames.push((time, name));
                nanoindent_io::write_atomic(
                    &dir.join("points.pvd"),
                    nanoindent_io::vtk::pvd_text(&point_frames).as_bytes(),
                )?;
            }
        }
    }
    progress.finish();
    model.sys.synchronize_all(&mut [force_contact.forces_mut()]);
    model.sys.partial = false;
    force_contact.log_loads = false;
    gather_points(&mut model);
    if let Some(c) = model.coupling.as_mut() {
        c.solver.share = None;
    }
    let loop_s = t_loop.elapsed().as_secs_f64();
    let (max_load, depth_at_max, drop_index) = curve_summary(&curve);
    let drop = drop_index.map(|k| serde_json::json!({"depth_A": curve[k].0, "load_nN": curve[k].1}));
    let atom_steps = model.sys.atoms.len() as f64 * (total_steps - start) as f64 / loop_s;
    let summary = serde_json::json!({
        "method": if model.coupling.is_some() { "coupled" } else { "md" },
        "atoms": model.sys.atoms.len(),
        "points": model.coupling.as_ref().map(|c| c.solver.points.len()),
        "continuum_and_handshake_wall_s": model.coupling.as_ref().map(|c| c.seconds.get() - continuum_s0),
        "gimp_step_wall_s": model.coupling.as_ref().map(|c| c.gimp_seconds - gimp_s0),
        "eam_forces_wall_s": model.sys.forces.pass_seconds.iter().sum::<f64>() - forces_s0,
        "time_loop_wall_s": loop_s,
        "steps": total_steps,
        "resumed_at_step": (start > 0).then_some(start),
        "timestep_fs": cfg.md.timestep_fs,
        "max_load_nN": max_load,
        "depth_at_max_load_A": depth_at_max,
        "first_load_drop": drop,
        "final_depth_A": model.motion.depth_a,
        "atom_steps_per_s": atom_steps,
        "wall_time_s": wall.elapsed().as_secs_f64(),
        "threads": rayon::current_num_threads(),
        "processes": comm.size(),
        "continuum_shared": shared_continuum,
        "relax_iterations": rep.iterations,
    });
    nanoindent_io::write_atomic(&dir.join("summary.json"), serde_json::to_string_pretty(&summary)?.as_bytes())?;
    let title = format!("{} indentation", if a.config.is_some() { "MD" } else { "MD (default scenario)" });
    nanoindent_io::plot::line_plot(
        &dir.join("load_depth"),
        &title,
        "depth (Å)",
        "load (nN per layer)",
        &[nanoindent_io::plot::Series { label: "load", points: &curve }],
    )?;
    let drop_text = match drop_index {
        Some(k) => format!("first load drop at {:.2} Å, {:.2} nN", curve[k].0, curve[k].1),
        None => "no load drop".to_string(),
    };
    log.line(&format!(
        "done: max load {max_load:.2} nN at {depth_at_max:.2} Å; {drop_text}; {:.2e} atom-steps/s; wall {:.1} s",
        atom_steps,
        wall.elapsed().as_secs_f64()
    ))?;
    if tty && lead {
        eprintln!("done: max load {max_load:.2} nN at {depth_at_max:.2} Å; {drop_text}; results in {}", dir.display());
    }
    super::print_out(&dir.display().to_string())?;
    Ok(())
}

/// The log line of a discrete dislocation's exit or annihilation at time `t` (ps).
fn happening_line(t: f64, h: nanoindent_dd::dynamics::Happening) -> String {
    use nanoindent_dd::dynamics::Happening;
    match h {
        Happening::Exited { id, at } => {
            format!(
                "t = {t:.3} ps: discrete dislocation {id} exited through the surface at ({:.1}, {:.1}) Å",
                at.x, at.y
            )
        }
        Happening::Annihilated { ids: (a, b), at } => {
            format!("t = {t:.3} ps: discrete dislocations {a} and {b} annihilated at ({:.1}, {:.1}) Å", at.x, at.y)
        }
    }
}

/// `dislocations.csv` in `dir`, with its header.
fn dislocations_csv(dir: &Path) -> Result<CsvWriter> {
    Ok(CsvWriter::create(&dir.join("dislocations.csv"), &DISLOCATION_COLUMNS)?)
}

/// The columns of `dislocations.csv`.
const DISLOCATION_COLUMNS: [&str; 8] =
    ["time_ps", "id", "x_A", "y_A", "slip_deg", "sign", "state", "glide_force_N_per_m"];

/// One row per dislocation of `set` at `time` ps.
fn dislocation_rows(csv: &mut CsvWriter, set: &nanoindent_dd::Dislocations, time: f64) -> Result<()> {
    for d in &set.list {
        let f = d.glide_force * nanoindent_core::units::EV_PER_A2_TO_N_PER_M;
        csv.row_mixed(&[
            format!("{time}"),
            d.id.to_string(),
            format!("{}", d.x.x),
            format!("{}", d.x.y),
            format!("{}", set.systems[d.slip].angle_deg),
            format!("{}", d.sign),
            d.state.name().to_string(),
            format!("{f}"),
        ])?;
    }
    csv.flush()?;
    Ok(())
}

/// What a checkpoint of a continuum-only run holds.
#[derive(serde::Serialize, serde::Deserialize)]
struct ContinuumRunState {
    model: crate::continuum::ContinuumModel,
    /// Steps taken.
    step: u64,
    residual_depth: Option<f64>,
    mean: MeanLoad,
    curve: Vec<(f64, f64)>,
    frames: Vec<(f64, String)>,
    dd_frames: Vec<(f64, String)>,
    /// The output files and their lengths at the checkpoint, bytes.
    files: Vec<(String, u64)>,
}

/// `run` of a continuum-only model (`method = "gimp"`).
fn run_continuum(cfg: Config, out: Option<&Path>, resume: Option<&Path>) -> Result<()> {
    let (fresh, described) = crate::continuum::build(&cfg)?;
    let cfg_hash = crate::checkpointing::config_hash(&cfg);
    let tty = std::io::stderr().is_terminal();
    let wall = Instant::now();
    let steps = described["steps"].as_u64().unwrap_or(0);
    let comm = crate::processes::comm();
    let echo = !tty && comm.rank() == 0;
    let load_columns = ["step", "time_ps", "depth_A", "load_nN", "load_N_per_m", "load_x_nN", "load_mean_nN"];
    let thermo_columns = ["step", "time_ps", "kinetic_eV", "strain_eV", "total_eV"];
    let mut names = vec!["log.txt", "load_depth.csv", "thermo.csv"];
    if fresh.dd.is_some() {
        names.push("dislocations.csv");
    }
    let (dir, mut model, mut log, mut load_csv, mut thermo, mut dd_csv, start);
    let (mut residual_depth, mut mean, mut curve, mut frames, mut dd_frames);
    if let Some(d) = resume {
        let (header, st): (_, ContinuumRunState) =
            nanoindent_io::checkpoint::read(&d.join(crate::checkpointing::FILE))?;
        dir = d.to_path_buf();
        let len = |n: &str| crate::checkpointing::length_of(&st.files, n);
        log = Log { file: nanoindent_io::checkpoint::reopen_at(&dir.join("log.txt"), len("log.txt")?)?, echo };
        load_csv = CsvWriter::resume(&dir.join("load_depth.csv"), load_columns.len(), len("load_depth.csv")?)?;
        thermo = CsvWriter::resume(&dir.join("thermo.csv"), thermo_columns.len(), len("thermo.csv")?)?;
        dd_csv = match fresh.dd {
            Some(_) => Some(CsvWriter::resume(
                &dir.join("dislocations.csv"),
                DISLOCATION_COLUMNS.len(),
                len("dislocations.csv")?,
            )?),
            None => None,
        };
        ContinuumRunState { model, step: start, residual_depth, mean, curve, frames, dd_frames, .. } = st;
        model.solver.hyperelastic = fresh.solver.hyperelastic.clone();
        log.line(&crate::checkpointing::resumed_line(&header, start as f64 * model.dt_ps))?;
    } else {
        model = fresh;
        (dir, log) = new_run_folder(out, &cfg, echo)?;
        log.line(&format!(
            "nanoindent {} (continuum): {} material points, {} nodes, cell {:.3} Å, {steps} steps of {:.1} fs, output in {}",
            env!("CARGO_PKG_VERSION"),
            described["points"],
            described["nodes"],
            described["finest_cell_size_A"].as_f64().unwrap_or(0.0),
            model.dt_ps * 1e3,
            dir.display()
        ))?;
        if let Some(line) = model.dd.as_ref().and_then(|dd| dd.sources_line()) {
            log.line(&line)?;
        }
        load_csv = CsvWriter::create(&dir.join("load_depth.csv"), &load_columns)?;
        thermo = CsvWriter::create(&dir.join("thermo.csv"), &thermo_columns)?;
        dd_csv = match model.dd {
            Some(_) => Some(dislocations_csv(&dir)?),
            None => None,
        };
        (residual_depth, mean, curve, frames, dd_frames) =
            (None, MeanLoad::default(), Vec::new(), Vec::new(), Vec::new());
        start = 0;
    }
    let dt = model.dt_ps;
    // with several processes they share the points and nodes (docs/parallel.md)
    let shared = comm.size() > 1 && model.share_among(comm.clone());
    let every = ((cfg.output.every_ps / dt).round() as u64).max(1);
    let dump_every = (cfg.output.dump_every_ps / dt).round() as u64;
    let checkpoint_every = (cfg.output.checkpoint_every_ps / dt).round() as u64;
    let write_frame =
        |model: &mut crate::continuum::ContinuumModel, step: u64, frames: &mut Vec<(f64, String)>| -> Result<()> {
            model.solver.synchronize_points();
            let name = format!("points_{step:06}.vtu");
            model.write_points(&dir.join(&name))?;
            frames.push((step as f64 * dt, name));
            nanoindent_io::write_atomic(&dir.join("points.pvd"), nanoindent_io::vtk::pvd_text(frames).as_bytes())?;
            Ok(())
        };
    // dislocations: CSV rows at every output step, a ParaView frame with every points frame
    let write_dd = |model: &crate::continuum::ContinuumModel,
                    csv: &mut Option<CsvWriter>,
                    step: u64,
                    frame: bool,
                    frames: &mut Vec<(f64, String)>|
     -> Result<()> {
        if let (Some(dd), Some(csv)) = (&model.dd, csv.as_mut()) {
            let time = step as f64 * dt;
            dislocation_rows(csv, &dd.set, time)?;
            if !frame {
                return Ok(());
            }
            let name = format!("dislocations_{step:06}.vtu");
            model.write_dislocations(&dir.join(&name))?;
            frames.push((time, name));
            nanoindent_io::write_atomic(
                &dir.join("dislocations.pvd"),
                nanoindent_io::vtk::pvd_text(frames).as_bytes(),
            )?;
        }
        Ok(())
    };
    if start == 0 {
        write_frame(&mut model, 0, &mut frames)?;
        write_dd(&model, &mut dd_csv, 0, true, &mut dd_frames)?;
    }
    let mut progress = Progress::new(steps, tty);
    let t_loop = Instant::now();
    for s in start + 1..=steps {
        let stop = crate::checkpointing::stop_agreed(comm.as_ref(), s - 1);
        if stop || (checkpoint_every > 0 && s - 1 > start && (s - 1) % checkpoint_every == 0) {
            if stop {
                log.line(&format!(
                    "t = {:.3} ps: interrupted; checkpoint written at step {}",
                    (s - 1) as f64 * dt,
                    s - 1
                ))?;
            }
            load_csv.flush()?;
            thermo.flush()?;
            if let Some(c) = dd_csv.as_mut() {
                c.flush()?;
            }
            let files = crate::checkpointing::file_lengths(&dir, &names)?;
            model.solver.synchronize_points();
            let st = ContinuumRunState { model, step: s - 1, residual_depth, mean, curve, frames, dd_frames, files };
            let saved = crate::checkpointing::save(&dir, cfg_hash, s - 1, &st);
            ContinuumRunState { model, residual_depth, mean, curve, frames, dd_frames, .. } = st;
            saved?;
            if stop {
                return Err(crate::checkpointing::Interrupted { step: s - 1, dir }.into());
            }
        }
        let (depth, load) = model.step();
        mean.add(load.y);
        let time = s as f64 * dt;
        if let Some(dd) = model.dd.as_mut() {
            for h in dd.set.happened.drain(..) {
                log.line(&happening_line(time, h))?;
            }
        }
        if s % every == 0 || s == steps {
            let load_nn = load.y * EV_PER_A_TO_NN;
            let mean_nn = mean.take() * EV_PER_A_TO_NN;
            let per_length = load.y * EV_PER_A2_TO_N_PER_M / model.thickness_a;
            load_csv.row(&[s as f64, time, depth, load_nn, per_length, load.x * EV_PER_A_TO_NN, mean_nn])?;
            let (ke, se) = (model.solver.points_kinetic_energy(), model.solver.points_strain_energy());
            thermo.row(&[s as f64, time, ke, se, ke + se])?;
            load_csv.flush()?;
            thermo.flush()?;
            curve.push((depth, mean_nn));
            // unloading: the last depth at which the indenter still pushed (above 1 % of the
            // peak load); once it has lost contact for good, that is the residual depth
            let peak = curve.iter().map(|c| c.1).fold(0.0, f64::max);
            if model.motion.velocity() < 0.0 && (mean_nn > 0.01 * peak || residual_depth.is_none()) {
                residual_depth = Some(depth);
            }
            let extra = model.dd.as_ref().map_or(String::new(), |dd| {
                format!("  dislocations {}", dd.set.list.iter().filter(|d| d.state == nanoindent_dd::State::Dd).count())
            });
            progress.update(s, format!("t {time:.2} ps  depth {depth:.2} Å  load {mean_nn:.2} nN{extra}"));
        }
        let frame = (dump_every > 0 && s % dump_every == 0) || s == steps;
        if s % every == 0 || s == steps {
            write_dd(&model, &mut dd_csv, s, frame, &mut dd_frames)?;
        }
        if frame {
            write_frame(&mut model, s, &mut frames)?;
        }
    }
    progress.finish();
    let (max_load, depth_at_max, drop) = curve_summary(&curve);
    let loop_s = t_loop.elapsed().as_secs_f64();
    let summary = serde_json::json!({
        "method": "gimp",
        "resumed_at_step": (start > 0).then_some(start),
        "points": model.solver.points.len(),
        "steps": steps,
        "timestep_fs": dt * 1e3,
        "max_load_nN": max_load,
        "depth_at_max_load_A": depth_at_max,
        "first_load_drop": drop.map(|k| serde_json::json!({"depth_A": curve[k].0, "load_nN": curve[k].1})),
        "final_depth_A": model.motion.depth_a,
        "residual_depth_A": residual_depth,
        "dislocations": model.dd.as_ref().map(|dd| serde_json::json!({
            "in_continuum": dd.set.list.iter().filter(|d| d.state == nanoindent_dd::State::Dd).count(),
            "exited": dd.set.list.iter().filter(|d| d.state == nanoindent_dd::State::Exited).count(),
            "nucleations": dd.totals.nucleations,
            "annihilations": dd.totals.annihilations,
            "exits": dd.totals.exits,
            "sources": dd.set.sources.len(),
            "obstacles": dd.set.obstacles.len(),
        })),
        "point_updates_per_s": model.solver.points.len() as f64 * (steps - start) as f64 / loop_s,
        "wall_time_s": wall.elapsed().as_secs_f64(),
        "threads": rayon::current_num_threads(),
        "processes": comm.size(),
        "continuum_shared": shared,
    });
    nanoindent_io::write_atomic(&dir.join("summary.json"), serde_json::to_string_pretty(&summary)?.as_bytes())?;
    nanoindent_io::plot::line_plot(
        &dir.join("load_depth"),
        "GIMP continuum indentation",
        "depth (Å)",
        "load (nN per layer)",
        &[nanoindent_io::plot::Series { label: "load (mean over each output interval)", points: &curve }],
    )?;
    log.line(&format!(
        "done: max load {max_load:.2} nN at {depth_at_max:.2} Å; wall {:.1} s",
        wall.elapsed().as_secs_f64()
    ))?;
    super::print_out(&dir.display().to_string())?;
    Ok(())
}
