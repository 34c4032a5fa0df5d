//! The continuum-only model (`method = "gimp"`): the workpiece as GIMP material points on one
//! background grid, the bottom nodes fixed, the top free, the same indenter and stages as the MD
//! model, with rigid contact on the grid nodes.

use crate::config::{Config, SchemeKind, ShapeKind, Sides};
use crate::model::{duration_ps, load_material, stages};
use anyhow::{Result, bail};
use nanoindent_core::units::NM_TO_A;
use nanoindent_core::{Motion, Shape, Vec2};
use nanoindent_gimp::{Grid, LinearElastic, Points, RigidIndenter, Scheme, Solver};

/// A continuum-only indentation model.
pub struct ContinuumModel {
    /// The GIMP solver.
    pub solver: Solver,
    /// Indenter shape.
    pub shape: Shape,
    /// Indenter motion.
    pub motion: Motion,
    /// Tip x, Å.
    pub tip_x: f64,
    /// Height of the free surface, Å.
    pub surface_y: f64,
    /// GIMP time step, ps.
    pub dt_ps: f64,
    /// Layer thickness, Å.
    pub thickness_a: f64,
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
    let width = nx_atoms as f64 * geo.r0_a;
    let h0 = g.cell_size_a.unwrap_or(2.0 * geo.r0_a);
    let ncx = ((width / h0).round() as usize).max(2);
    let h = width / ncx as f64; // cells fit the width exactly (periodic sides)
    // the material fills whole cells, its surface on a grid line, as close to the slab's height
    // (rows × row spacing) as the cells allow
    let ncy = ((rows as f64 * geo.row_spacing() / h).round() as usize).max(2);
    let height = ncy as f64 * h;
    let material =
        LinearElastic { c11: lat.c11, c12: lat.c12, c66: lat.c66, density: eam.mass_amu / geo.area_per_atom() };
    let dt_ps = g.md_steps_per_step as f64 * cfg.md.timestep_fs * 1e-3;
    let stable = 0.5 * h / material.c_longitudinal();
    if dt_ps > stable {
        bail!(
            "gimp.md_steps_per_step × md.timestep_fs = {:.1} fs exceeds the stable continuum step {:.1} fs for a cell of {h:.3} Å (CFL factor 0.5)",
            dt_ps * 1e3,
            stable * 1e3
        );
    }
    let periodic = w.sides == Sides::Periodic;
    let below = 2; // node rows below the material
    let above = ((0.5 * height / h).ceil() as usize).max(3); // room for the indented surface
    let origin = Vec2::new(if periodic { 0.0 } else { -2.0 * h }, -(below as f64) * h);
    let nnx = if periodic { ncx } else { ncx + 5 };
    let nny = below + ncy + above + 1;
    let mut grid = Grid::new(origin, h, nnx, nny, [periodic, false]);
    let fixed_a = w.fixed_bottom_nm.map_or(2.0 * eam.cutoff_a, |f| f * NM_TO_A);
    for j in 0..nny {
        for i in 0..nnx {
            if grid.shape.node_position(i, j).y <= fixed_a {
                grid.fixed[i + nnx * j] = true;
            }
        }
    }
    let points =
        Points::fill_rectangle(Vec2::ZERO, Vec2::new(width, height), h, g.points_per_direction, material.density);
    let mut solver = Solver::new(grid, points, material);
    solver.scheme = match g.scheme {
        SchemeKind::Musl => Scheme::Musl,
        SchemeKind::Usl => Scheme::Usl,
        SchemeKind::Usf => Scheme::Usf,
    };
    let ind = &cfg.indenter;
    let shape = match ind.shape {
        ShapeKind::Cylinder => Shape::Cylinder { radius_a: ind.radius_nm.unwrap_or(0.0) * NM_TO_A },
        ShapeKind::Wedge => {
            Shape::Wedge { included_angle_deg: ind.included_angle_deg, tip_radius_a: ind.tip_radius_nm * NM_TO_A }
        }
    };
    let motion = Motion::new(stages(cfg));
    let duration = duration_ps(cfg, &motion);
    let steps = (duration / dt_ps).ceil() as u64;
    let described = serde_json::json!({
        "method": "gimp",
        "points": solver.points.len(),
        "nodes": nnx * nny,
        "cell_size_A": h,
        "timestep_fs": dt_ps * 1e3,
        "max_timestep_fs": stable * 1e3,
        "duration_ps": duration,
        "steps": steps,
    });
    let model = ContinuumModel {
        solver,
        shape,
        motion,
        tip_x: ind.x_nm.map_or(0.5 * width, |x| x * NM_TO_A),
        surface_y: height,
        dt_ps,
        thickness_a: cfg.material.layer_thickness_a,
    };
    Ok((model, described))
}

impl ContinuumModel {
    /// One GIMP step with the indenter moved first; returns (depth in Å, force on the indenter in
    /// eV/Å).
    pub fn step(&mut self) -> (f64, Vec2) {
        let before = self.motion.depth_a;
        let depth = self.motion.advance(self.dt_ps);
        let tip = Vec2::new(self.tip_x, self.surface_y - depth);
        let velocity = Vec2::new(0.0, -(depth - before) / self.dt_ps);
        self.solver.indenter = Some(RigidIndenter { shape: self.shape, tip, velocity });
        self.solver.step(self.dt_ps);
        (depth, self.solver.indenter_force)
    }

    /// Writes the material points as a `.vtu` file: velocity (Å/ps), stress of the layer
    /// (eV/Å², xx yy xy) and grid level.
    pub fn write_points(&self, path: &std::path::Path) -> std::io::Result<()> {
        use nanoindent_io::vtk::{Field, write_vtu};
        let p = &self.solver.points;
        let xy: Vec<[f64; 2]> = p.x.iter().map(|x| [x.x, x.y]).collect();
        let vel: Vec<f64> = p.v.iter().flat_map(|v| [v.x, v.y]).collect();
        let stress: Vec<f64> = p.stress.iter().flat_map(|s| [s.xx, s.yy, s.xy]).collect();
        let level = vec![0.0; p.len()];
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
}
