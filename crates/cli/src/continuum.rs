//! The continuum-only model (`method = "gimp"`): the workpiece as GIMP material points on a
//! background grid of one or more levels (refined towards the region under the indenter), the
//! bottom nodes fixed, the top free, the same indenter and stages as the MD model, with rigid
//! contact on the grid nodes; optionally the Cauchy–Born material of the potential, and discrete
//! dislocations joined to the continuum by superposition.

use crate::config::{Config, ContinuumMaterial, SchemeKind, Sides};
use crate::model::{duration_ps, load_material, stages};
use anyhow::{Result, anyhow, bail};
use nanoindent_core::rng::Stream;
use nanoindent_core::units::NM_TO_A;
use nanoindent_core::units::{EV_PER_A3_TO_GPA, M_PER_S_TO_A_PER_PS};
use nanoindent_core::{Motion, Shape, Sym2, Vec2};
use nanoindent_coupling::superposition::Superposition;
use nanoindent_dd::dynamics::{Body, Events, Mobility};
use nanoindent_dd::{Dislocations, Isotropic, Obstacle, Source};
use nanoindent_gimp::points::{SURFACE_LEFT, SURFACE_RIGHT, SURFACE_TOP};
use nanoindent_gimp::{Grid, GridShape, LinearElastic, NodeKind, Points, RigidIndenter, Scheme, Solver};
use nanoindent_md::cauchy_born::CauchyBorn;

/// A continuum-only indentation model.
#[derive(serde::Serialize, serde::Deserialize)]
pub struct ContinuumModel {
    /// The GIMP solver.
    pub solver: Solver,
    /// Indenter shape (none: no indenter).
    pub shape: Option<Shape>,
    /// Indenter motion.
    pub motion: Motion,
    /// Tip x, Å.
    pub tip_x: f64,
    /// Height of the free surface, Å.
    pub surface_y: f64,
    /// Width of the workpiece (whole coarsest cells), Å.
    pub width_a: f64,
    /// GIMP time step, ps.
    pub dt_ps: f64,
    /// Layer thickness, Å.
    pub thickness_a: f64,
    /// The discrete dislocations, when `[dislocations]` is on.
    pub dd: Option<DdModel>,
    /// Time at the end of the last step, ps.
    pub time_ps: f64,
}

/// Discrete dislocations in the continuum and their superposition boundary data.
#[derive(serde::Serialize, serde::Deserialize)]
pub struct DdModel {
    /// The dislocations, sources and obstacles.
    pub set: Dislocations,
    /// Boundary data of the correction problem.
    pub superposition: Superposition,
    /// Drag and speed cap.
    pub mobility: Mobility,
    /// The workpiece rectangle and its free edges.
    pub body: Body,
    /// Running totals of exits, annihilations and nucleations.
    pub totals: Events,
    /// Scratch: the points where σ̂ is needed and σ̂ there.
    pub query: Vec<Vec2>,
    /// σ̂ at the cores and sources.
    pub hat: Vec<Sym2>,
}

impl DdModel {
    /// The run log's line on the continuum's sources, if there are any: their strengths and the
    /// spacing μb/(2π(1−ν)τ_nuc) of the dipoles they emit, with a warning where the widest
    /// exceeds the body's smaller side (members born beyond the surface leave at once).
    pub fn sources_line(&self) -> Option<String> {
        let sources = &self.set.sources;
        if sources.is_empty() {
            return None;
        }
        let (lo, hi) = sources.iter().fold((f64::INFINITY, 0.0f64), |(a, b), s| (a.min(s.strength), b.max(s.strength)));
        let mpa = |tau: f64| tau / self.mobility.thickness_a * EV_PER_A3_TO_GPA * 1e3;
        let spacing_nm = |tau: f64| self.set.medium.d(self.set.burgers_a) / tau / NM_TO_A;
        let size = self.body.hi - self.body.lo;
        let side_nm = size.x.min(size.y) / NM_TO_A;
        let mut line = format!(
            "{} sources in the continuum, τ_nuc {:.0}–{:.0} MPa: their dipoles are born {:.1}–{:.1} nm apart",
            sources.len(),
            mpa(lo),
            mpa(hi),
            spacing_nm(hi),
            spacing_nm(lo)
        );
        if spacing_nm(lo) > side_nm {
            line += &format!(
                ", more than the body's {side_nm:.1} nm: a member born beyond its surface leaves through it at once, \
                 slipping its plane through"
            );
        }
        Some(line)
    }
}

/// Builds the model and a JSON description of it for `check`.
pub fn build(cfg: &Config) -> Result<(ContinuumModel, serde_json::Value)> {
    let (eam, lat) = load_material(cfg)?;
    let geo = lat.lattice();
    let w = &cfg.workpiece;
    let g = &cfg.gimp;
    // the same slab as the MD model: width nx·r0, ny rows of height (√3/2) r0 each
    let nx_atoms = ((w.width_nm * NM_TO_A / geo.r0_a).round() as usize).max(1);
    let rows = (w.height_nm * NM_TO_A / geo.row_spacing()).floor() as usize + 1;
    let levels = g.levels.max(1);
    let h_fine = g.cell_size_a.unwrap_or(geo.r0_a);
    let h0 = h_fine * (1usize << (levels - 1)) as f64;
    // whole coarsest cells across the width and down from the surface (the workpiece is rounded
    // to them: `check` prints the sizes used)
    let ncx = ((nx_atoms as f64 * geo.r0_a / h0).round() as usize).max(2);
    let width = ncx as f64 * h0;
    let ncy = ((rows as f64 * geo.row_spacing() / h0).round() as usize).max(2);
    let height = ncy as f64 * h0;
    let material =
        LinearElastic { c11: lat.c11, c12: lat.c12, c66: lat.c66, density: eam.mass_amu / geo.area_per_atom() };
    let dt_ps = g.md_steps_per_step as f64 * cfg.md.timestep_fs * 1e-3;
    let stable = 0.5 * h_fine / material.c_longitudinal();
    if dt_ps > stable {
        bail!(
            "gimp.md_steps_per_step × md.timestep_fs = {:.1} fs exceeds the stable continuum step {:.1} fs for a cell of {h_fine:.3} Å (CFL factor 0.5)",
            dt_ps * 1e3,
            stable * 1e3
        );
    }
    let periodic = w.sides == Sides::Periodic;
    let below = 2; // node rows below the material
    let above = ((0.5 * height / h0).ceil() as usize).max(3); // room for the indented surface
    let origin = Vec2::new(if periodic { 0.0 } else { -2.0 * h0 }, -(below as f64) * h0);
    let nnx = if periodic { ncx } else { ncx + 5 };
    let nny = below + ncy + above + 1;
    let base = GridShape { origin, h: h0, nx: nnx, ny: nny, periodic: [periodic, false] };
    let tip_x = cfg.indenter.as_ref().and_then(|i| i.x_nm).map_or(0.5 * width, |x| x * NM_TO_A);
    let regions = refinement_regions(cfg, levels, base, tip_x, width, height);
    let mut grid = Grid::refined(base, &regions)
        .map_err(|e| anyhow!("gimp: the refinement levels do not fit in the workpiece ({e}); use fewer gimp.levels, a smaller gimp.refined_width_nm / refined_depth_nm or gimp.margin_cells, or a larger workpiece"))?;
    let fixed_a = w.fixed_bottom_nm.map_or(2.0 * eam.cutoff_a, |f| f * NM_TO_A);
    grid.fix_where(|x| x.y <= fixed_a);
    let points =
        Points::fill_rectangle(Vec2::ZERO, Vec2::new(width, height), h0, cfg.points_per_direction(), material.density);
    let mut solver = Solver::new(grid, points, material);
    solver.refine_points();
    if g.material == ContinuumMaterial::CauchyBorn {
        solver.hyperelastic = Some(std::sync::Arc::new(LatticeContinuum(CauchyBorn::new(&eam, geo.r0_a))));
    }
    solver.scheme = match g.scheme {
        SchemeKind::Musl => Scheme::Musl,
        SchemeKind::Usl => Scheme::Usl,
        SchemeKind::Usf => Scheme::Usf,
    };
    let shape = cfg.indenter.as_ref().map(crate::model::indenter_shape);
    let motion = Motion::new(stages(cfg));
    let duration = duration_ps(cfg, &motion);
    let steps = (duration / dt_ps).ceil() as u64;
    let level_list: Vec<serde_json::Value> = solver
        .grid
        .levels
        .iter()
        .enumerate()
        .map(|(k, l)| {
            let (lo, hi) = l.bounds();
            serde_json::json!({
                "cell_size_A": l.shape.h,
                "region_A": [[lo.x, lo.y], [hi.x, hi.y]],
                "points": solver.points.level.iter().filter(|&&p| p as usize == k).count(),
            })
        })
        .collect();
    let mut described = serde_json::json!({
        "method": "gimp",
        "material": if g.material == ContinuumMaterial::CauchyBorn { "cauchy-born" } else { "linear" },
        "width_A": width,
        "height_A": height,
        "points": solver.points.len(),
        "nodes": solver.grid.kind.iter().filter(|&&k| k == NodeKind::Free).count(),
        "levels": level_list,
        "finest_cell_size_A": h_fine,
        "timestep_fs": dt_ps * 1e3,
        "max_timestep_fs": stable * 1e3,
        "duration_ps": duration,
        "steps": steps,
    });
    let dd = build_dislocations(cfg, &mut solver, geo.r0_a, width, height, fixed_a)?;
    if let Some(dd) = &dd {
        described["dislocations"] = serde_json::json!({
            "initial": dd.set.list.len(),
            "sources": dd.set.sources.len(),
            "obstacles": dd.set.obstacles.len(),
            "speed_cap_m_per_s": dd.mobility.speed_cap_a_per_ps / M_PER_S_TO_A_PER_PS,
        });
    }
    let model = ContinuumModel {
        dd,
        time_ps: 0.0,
        solver,
        shape,
        motion,
        tip_x,
        surface_y: height,
        width_a: width,
        dt_ps,
        thickness_a: cfg.material.layer_thickness_a,
    };
    Ok((model, described))
}

/// The Cauchy–Born continuum of the potential's lattice as a GIMP material.
#[derive(Debug)]
struct LatticeContinuum(CauchyBorn);

impl nanoindent_gimp::Hyperelastic for LatticeContinuum {
    fn energy_and_stress(&self, f: nanoindent_core::Mat2) -> (f64, Sym2) {
        self.0.energy_and_stress(f)
    }
}

/// The dislocation model of `[dislocations]`, if on: the initial dislocations, the random
/// sources (on the ±60° systems) and obstacles, the superposition boundary data.
fn build_dislocations(
    cfg: &Config,
    solver: &mut Solver,
    r0: f64,
    width: f64,
    height: f64,
    fixed_a: f64,
) -> Result<Option<DdModel>> {
    let Some(c) = cfg.dislocations.as_ref().filter(|c| c.enabled) else { return Ok(None) };
    let m = solver.material;
    let t = cfg.material.layer_thickness_a;
    // MPa of the 3D stress to the 2D stress of one layer (eV/Å²)
    let mpa = |x: f64| x * 1e-3 / EV_PER_A3_TO_GPA * t;
    let mut set = Dislocations::new(Isotropic::from_stiffness(m.c11, m.c12, m.c66, r0), r0);
    set.annihilation_a = c.annihilation_b * r0;
    for d in &c.initial {
        let slip = (d.slip_deg / 60.0).round() as usize;
        let s = set.systems[slip].s;
        // the cut (the slipped part of the plane) towards the surface the dislocation would have
        // come from: up for the inclined systems, the nearer side for the horizontal one
        let x = Vec2::new(d.x_nm, d.y_nm) * NM_TO_A;
        let towards = if s.y.abs() > 1e-9 {
            s.y
        } else if x.x > 0.5 * width {
            s.x
        } else {
            -s.x
        };
        set.add(x, slip, d.sign, if towards > 0.0 { -1.0 } else { 1.0 }, d.release_ps);
    }
    let area_um2 = width * height * 1e-8;
    let edge = c.sources.edge_nm * NM_TO_A;
    let (lo, hi) = (Vec2::new(edge, fixed_a + edge), Vec2::new(width - edge, height - edge));
    let mut rng = Stream::new(c.seed, 0x5d);
    let place = |rng: &mut Stream| lo + (hi - lo) * Vec2::new(rng.uniform(), rng.uniform());
    if hi.x > lo.x && hi.y > lo.y {
        for _ in 0..(c.sources.density_per_um2 * area_um2).round() as usize {
            let x = place(&mut rng);
            let slip = if rng.uniform() < 0.5 { 1 } else { 2 };
            let strength = (c.sources.strength_mpa + c.sources.strength_sd_mpa * rng.normal_pair().0)
                .max(0.1 * c.sources.strength_mpa);
            set.sources.push(Source {
                x,
                slip,
                strength: mpa(strength),
                nucleation_ps: c.sources.nucleation_ps,
                timer_ps: 0.0,
            });
        }
        for _ in 0..(c.obstacles.density_per_um2 * area_um2).round() as usize {
            set.obstacles.push(Obstacle { x: place(&mut rng), strength: mpa(c.obstacles.strength_mpa) });
        }
    }
    solver.track_nodal_stress = true;
    let superposition = Superposition::new(solver, SURFACE_LEFT | SURFACE_RIGHT | SURFACE_TOP);
    let cap = c.speed_cap_m_per_s.map_or(0.5 * m.c_shear(), |v| v * M_PER_S_TO_A_PER_PS);
    Ok(Some(DdModel {
        set,
        superposition,
        mobility: Mobility { drag_pa_s: c.drag_pa_s, thickness_a: t, speed_cap_a_per_ps: cap },
        body: Body {
            lo: Vec2::new(0.0, fixed_a),
            hi: Vec2::new(width, height),
            free: [true, true, false, true],
            no_birth: None,
        },
        totals: Events::default(),
        query: Vec::new(),
        hat: Vec::new(),
    }))
}

/// The regions of levels 1 … `levels − 1` (lower-left, upper-right corner, Å): the finest one
/// `gimp.refined_width_nm` wide around the indenter axis and `refined_depth_nm` deep below the
/// surface, each coarser one `gimp.margin_cells` of its own cells larger on the sides and below;
/// every region snapped outwards to its parent's grid lines and reaching 2 parent cells above
/// the surface.
fn refinement_regions(
    cfg: &Config,
    levels: usize,
    base: GridShape,
    tip_x: f64,
    width: f64,
    height: f64,
) -> Vec<(Vec2, Vec2)> {
    let g = &cfg.gimp;
    let half_w = 0.5 * g.refined_width_nm.or(cfg.md.region_width_nm).map_or(width / 3.0, |x| x * NM_TO_A);
    let depth = g.refined_depth_nm.or(cfg.md.region_height_nm).map_or(0.375 * height, |x| x * NM_TO_A);
    let o = base.origin;
    let mut regions = Vec::with_capacity(levels.saturating_sub(1));
    let (mut lo, mut hi) = (Vec2::new(tip_x - half_w, height - depth), Vec2::new(tip_x + half_w, height));
    for k in (1..levels).rev() {
        let hp = base.h / (1usize << (k - 1)) as f64; // the parent's cell size
        let down = |x: f64, o: f64| o + ((x - o) / hp + 1e-9).floor() * hp;
        let up = |x: f64, o: f64| o + ((x - o) / hp - 1e-9).ceil() * hp;
        let r_lo = Vec2::new(down(lo.x, o.x), down(lo.y, o.y));
        let r_hi = Vec2::new(up(hi.x, o.x), up(height + 2.0 * hp, o.y));
        regions.push((r_lo, r_hi));
        // the next coarser region: this one with a margin of its own cells
        let m = g.margin_cells as f64 * hp;
        lo = r_lo - Vec2::new(m, m);
        hi = r_hi + Vec2::new(m, 0.0);
    }
    regions.reverse();
    regions
}

impl ContinuumModel {
    /// Shares the continuum's points and nodes among the processes of `comm`
    /// ([`Solver::share_among`]); false if it does not (each process then runs all of it):
    /// with discrete dislocations, whose work every process repeats (the surface tractions of
    /// all of them, their fields at the fixed and contact nodes), a shared continuum-only run was
    /// slower than one process (`docs/parallel.md`). The cut counts the stripe before each
    /// process's own (1.07× faster on 2 processes).
    pub fn share_among(&mut self, comm: std::sync::Arc<dyn nanoindent_core::comm::Comm>) -> bool {
        self.dd.is_none() && self.solver.share_among(comm, true)
    }

    /// One GIMP step with the indenter moved first; returns (depth in Å, force on the indenter in
    /// eV/Å).
    pub fn step(&mut self) -> (f64, Vec2) {
        let before = self.motion.depth_a;
        let depth = self.motion.advance(self.dt_ps);
        let tip = Vec2::new(self.tip_x, self.surface_y - depth);
        let velocity = Vec2::new(0.0, -(depth - before) / self.dt_ps);
        self.solver.indenter = self.shape.map(|shape| RigidIndenter { shape, tip, velocity });
        if let Some(dd) = &mut self.dd {
            // nodes that may touch the indenter: under its profile down to a little below the tip
            let reach = depth + 4.0 * self.solver.grid.finest_h();
            let zone = self.shape.map(|shape| {
                let half = match shape {
                    Shape::Cylinder { radius_a } => (2.0 * radius_a * reach).sqrt().min(radius_a),
                    Shape::Wedge { included_angle_deg, tip_radius_a } => {
                        reach * (0.5 * included_angle_deg).to_radians().tan() + tip_radius_a
                    }
                };
                (Vec2::new(self.tip_x - half, tip.y - reach), Vec2::new(self.tip_x + half, self.surface_y + reach))
            });
            dd.superposition.apply(&mut self.solver, &dd.set, self.dt_ps, zone);
        }
        self.solver.step(self.dt_ps);
        if let Some(dd) = &mut self.dd {
            dd.superposition.hat_stress(&mut self.solver, &dd.set, &mut dd.query, &mut dd.hat);
            let e = dd.set.step(self.time_ps, self.dt_ps, &dd.hat, &dd.mobility, &dd.body);
            dd.totals.exits += e.exits;
            dd.totals.annihilations += e.annihilations;
            dd.totals.nucleations += e.nucleations;
        }
        self.time_ps += self.dt_ps;
        (depth, self.solver.indenter_force)
    }

    /// Writes the dislocations as a `.vtu` file of points: sign, slip angle (degrees), state
    /// (0 in the continuum, 1 exited, 2 in MD) and glide force (N/m).
    pub fn write_dislocations(&self, path: &std::path::Path) -> std::io::Result<()> {
        use nanoindent_io::vtk::{Field, write_vtu};
        let Some(dd) = &self.dd else { return Ok(()) };
        let l = &dd.set.list;
        let xy: Vec<[f64; 2]> = l.iter().map(|d| [d.x.x, d.x.y]).collect();
        let sign: Vec<f64> = l.iter().map(|d| d.sign).collect();
        let slip: Vec<f64> = l.iter().map(|d| dd.set.systems[d.slip].angle_deg).collect();
        let state: Vec<f64> = l
            .iter()
            .map(|d| match d.state {
                nanoindent_dd::State::Dd => 0.0,
                nanoindent_dd::State::Exited => 1.0,
                nanoindent_dd::State::Md => 2.0,
            })
            .collect();
        let force: Vec<f64> = l.iter().map(|d| d.glide_force * nanoindent_core::units::EV_PER_A2_TO_N_PER_M).collect();
        write_vtu(
            path,
            &xy,
            &[
                Field { name: "sign", components: 1, values: &sign },
                Field { name: "slip_deg", components: 1, values: &slip },
                Field { name: "state", components: 1, values: &state },
                Field { name: "glide_force_N_per_m", components: 1, values: &force },
            ],
        )
    }

    /// Writes the material points as a `.vtu` file (see `write_points`).
    pub fn write_points(&self, path: &std::path::Path) -> std::io::Result<()> {
        write_points(&self.solver, path)
    }
}

/// Writes the material points of `solver` as a `.vtu` file: velocity (Å/ps), stress of the layer
/// (eV/Å², xx yy xy) and grid level.
pub fn write_points(solver: &Solver, path: &std::path::Path) -> std::io::Result<()> {
    use nanoindent_io::vtk::{Field, write_vtu};
    let p = &solver.points;
    let xy: Vec<[f64; 2]> = p.x.iter().map(|x| [x.x, x.y]).collect();
    let vel: Vec<f64> = p.v.iter().flat_map(|v| [v.x, v.y]).collect();
    let stress: Vec<f64> = p.stress.iter().flat_map(|s| [s.xx, s.yy, s.xy]).collect();
    let level: Vec<f64> = p.level.iter().map(|&l| l as f64).collect();
    write_vtu(
        path,
        &xy,
        &[
            Field { name: "velocity_A_per_ps", components: 2, values: &vel },
            Field { name: "stress_eV_per_A2", components: 3, values: &stress },
            Field { name: "level", components: 1, values: &level },
        ],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sources line of a 40 nm × 20 nm continuum with sources of one strength, MPa.
    fn line_at(strength_mpa: f64) -> (String, ContinuumModel) {
        let text = format!(
            "method = \"gimp\"\n[workpiece]\nwidth_nm = 40.0\nheight_nm = 20.0\nsides = \"free\"\n[gimp]\nlevels = 1\n\
             cell_size_A = 10.0\n[dislocations]\n[dislocations.sources]\ndensity_per_um2 = 20000.0\n\
             strength_MPa = {strength_mpa}\n[run]\nduration_ps = 1.0\n"
        );
        let cfg = Config::parse("test", &text, &[]).unwrap();
        let (model, _) = build(&cfg).unwrap();
        (model.dd.as_ref().unwrap().sources_line().unwrap(), model)
    }

    #[test]
    fn the_sources_line_gives_the_dipole_spacing_and_warns_when_it_exceeds_the_body() {
        let (line, model) = line_at(600.0);
        // μ b / (2π (1 − ν) τ) from the continuum's own stiffnesses, τ in eV/Å² per layer
        let m = model.solver.material;
        let (nu, b) = (m.c12 / (m.c11 + m.c12), model.dd.as_ref().unwrap().set.burgers_a);
        let tau = 0.6 / EV_PER_A3_TO_GPA * model.thickness_a;
        let spacing_nm = m.c66 * b / (2.0 * std::f64::consts::PI * (1.0 - nu) * tau) / 10.0;
        assert!((8.0..11.0).contains(&spacing_nm), "{spacing_nm} nm");
        let n = model.dd.as_ref().unwrap().set.sources.len();
        let expect = format!(
            "{n} sources in the continuum, τ_nuc 600–600 MPa: their dipoles are born {spacing_nm:.1}–{spacing_nm:.1} nm apart"
        );
        assert_eq!(line, expect);
        // at 50 MPa the spacing (110 nm) exceeds the height above the fixed bottom
        let (weak, _) = line_at(50.0);
        assert!(weak.contains("110.1–110.1 nm apart, more than the body's 18.9 nm"), "{weak}");
    }
}
