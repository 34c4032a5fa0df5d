//! The concurrent MD–GIMP model (`method = "coupled"`): the atoms of the MD region
//! (`md.region_width_nm` × `md.region_height_nm` at the top, centred under the indenter) embedded
//! in the GIMP continuum of the whole workpiece, whose finest level (cells of the lattice spacing)
//! covers the MD region. The material points of the atomistic core are removed; where atoms and
//! points overlap (the transition region) the handshake of `nanoindent_coupling::handshake` joins
//! them on the common grid.
//!
//! One continuum step Δt_c = n Δt_md (`gimp.md_steps_per_step`): the grid nodes of the inner
//! zone take the velocities of the atoms there (averaged over each atom and its six nearest
//! neighbours when `coupling.velocity_averaging`, fitted to the grid) as a prescribed velocity,
//! which the inner-zone material points then follow; the GIMP step; then n MD
//! steps in which the outer-zone atoms move with the grid velocity at their position,
//! interpolated in time between the start and the end of the continuum step. The incommunicado
//! zone between them is integrated by both methods, neither overwriting the other, except that
//! its atoms' velocities relax towards the continuum's at `coupling.band_damping_per_ps`: a
//! damping of the difference between the two descriptions only (the smooth motion they share
//! does not feel it), without which the exchange feeds grid-scale modes that grow (a coupled
//! block at rest heats up within 10 ps). The indenter acts on the atoms.

use crate::config::{Config, Method, Sides};
use crate::model::{Derived, MdModel};
use anyhow::Result;
use nanoindent_core::Vec2;
use nanoindent_core::rng::Stream;
use nanoindent_core::units::{BOLTZMANN_EV_PER_K, MVV_TO_EV};
use nanoindent_coupling::handshake::{Zone, Zones, atoms_to_nodes, averaged_velocities};
use nanoindent_gimp::Solver;
use nanoindent_md::Atoms;
use std::time::Instant;

/// The continuum side of a coupled model and its handshake state.
pub struct Coupling {
    /// The GIMP continuum (without the points of the atomistic core).
    pub solver: Solver,
    /// The transition zones, in the workpiece frame.
    pub zones: Zones,
    /// Position of the MD frame's origin in the workpiece frame, Å.
    pub offset: Vec2,
    /// MD steps per continuum step.
    pub substeps: usize,
    /// Continuum time step, ps.
    pub dt_ps: f64,
    /// Wall time spent in the continuum and the handshake, s.
    pub seconds: std::cell::Cell<f64>,
    /// Atoms driven by the continuum (the outer zone).
    pub outer: Vec<usize>,
    /// Atoms whose velocities feed the inner zone (the inner zone and one cell either side).
    fit_atoms: Vec<usize>,
    /// Grid nodes of the inner zone: their velocity is prescribed from the atoms.
    inner_nodes: Vec<usize>,
    /// Atoms of the incommunicado zone.
    band: Vec<usize>,
    /// The grid functions at the outer atoms, then at the band atoms, at the start of the
    /// continuum step (they move by a small fraction of a cell within it).
    drive_weights: Vec<([(usize, f64); 8], usize)>,
    /// Rate at which the incommunicado atoms' velocities relax towards the continuum's, 1/ps:
    /// a damping of the difference only, which the smooth motion both descriptions share does
    /// not feel.
    pub band_damping_per_ps: f64,
    /// Temperature of the noise that goes with that damping (the band is a Langevin bath for
    /// the difference), K.
    pub band_temperature_k: f64,
    /// Seed of that noise.
    pub seed: u64,
    averaging: bool,
    neighbour_radius_a: f64,
    /// Grid velocities at the start and the end of the current continuum step.
    v_old: Vec<Vec2>,
    v_new: Vec<Vec2>,
    node_v: Vec<Vec2>,
    scratch: Vec<usize>,
    fit_x: Vec<Vec2>,
    /// Masses of the fit atoms and their indices 0…n in the fit arrays.
    fit_m: Vec<f64>,
    fit_order: Vec<usize>,
    /// Atom positions at the last continuum step, and the mean velocities since.
    prev_x: Vec<Vec2>,
    step_v: Vec<Vec2>,
}

/// Builds a coupled model: the MD model of the MD region (in its own frame, the outer-zone
/// atoms marked as driven) with the continuum of the whole workpiece attached.
pub fn build(cfg: &Config) -> Result<(MdModel, Derived)> {
    // the checks of the coupled configuration itself (the parts below are checked as the
    // continuum and the MD models they are)
    crate::model::load_material(cfg)?;
    // the continuum of the whole workpiece, refined to the MD region by default
    let mut gimp_cfg = cfg.clone();
    gimp_cfg.method = Method::Gimp;
    let (continuum, _) = crate::continuum::build(&gimp_cfg)?;
    let mut solver = continuum.solver;
    solver.indenter = None;

    let (width, height) = (continuum.width_a, continuum.surface_y);
    let tip_x = continuum.tip_x;
    // the atoms of the MD region: a free-sided slab of that size, without a fixed bottom
    let w = &cfg.workpiece;
    let region_w = cfg.md.region_width_nm.unwrap_or(w.width_nm / 3.0);
    let region_h = cfg.md.region_height_nm.unwrap_or(0.375 * w.height_nm);
    let mut md_cfg = cfg.clone();
    md_cfg.method = Method::Md;
    md_cfg.workpiece.width_nm = region_w;
    md_cfg.workpiece.height_nm = region_h;
    md_cfg.workpiece.sides = Sides::Free;
    md_cfg.workpiece.fixed_bottom_nm = Some(0.0);
    if let Some(ind) = md_cfg.indenter.as_mut() {
        ind.x_nm = None;
    }
    let (mut md, mut derived) = crate::model::build(&md_cfg)?;
    let geo = md.lattice.lattice();
    let xs = md.sys.atoms.x.iter().map(|p| p.x);
    let (x_min, x_max) = xs.clone().fold((f64::MAX, f64::MIN), |(a, b), x| (a.min(x), b.max(x)));
    let top = md.sys.atoms.x.iter().map(|p| p.y).fold(f64::MIN, f64::max);
    // MD frame → workpiece frame: the slab centred under the tip, its top row half a row below
    // the continuum's surface
    let offset = Vec2::new(tip_x - 0.5 * (x_min + x_max), height - 0.5 * geo.row_spacing() - top);
    md.tip_x = 0.5 * (x_min + x_max);
    let half_r0 = 0.5 * geo.r0_a;
    let lo = Vec2::new(x_min - half_r0, -0.5 * geo.row_spacing()) + offset;
    let hi = Vec2::new(x_max + half_r0, top + 0.5 * geo.row_spacing()) + offset + Vec2::new(0.0, 10.0 * geo.r0_a);
    let rc = md.sys.forces.eam.cutoff_a;
    let c = &cfg.coupling;
    let zones = Zones {
        lo,
        hi,
        outer_a: c.outer_width_a.unwrap_or(2.0 * rc),
        incommunicado_a: c.incommunicado_width_a.unwrap_or(4.0 * rc),
        inner_a: c.inner_width_a.unwrap_or(rc),
    };
    if lo.x < 0.0 || hi.x > width || lo.y < 0.0 {
        anyhow::bail!("the MD region does not fit in the continuum workpiece ({width:.1} × {height:.1} Å)");
    }
    // the continuum keeps no points in the atomistic core
    let pts = &mut solver.points;
    let keep: Vec<bool> = pts.x.iter().map(|x| zones.zone(*x) != Zone::Atomistic).collect();
    pts.retain(|k| keep[k]);
    // outer-zone atoms are driven; the fit takes the inner zone and a cell either side
    let h = solver.grid.finest_h();
    let inner_from = zones.outer_a + zones.incommunicado_a - h;
    let inner_to = zones.outer_a + zones.incommunicado_a + zones.inner_a + h;
    let atoms = &mut md.sys.atoms;
    let mut outer = Vec::new();
    let mut fit_atoms = Vec::new();
    let mut band = Vec::new();
    for k in 0..atoms.len() {
        let x = atoms.x[k] + offset;
        match zones.zone(x) {
            Zone::Outer => {
                atoms.fixed[k] = true;
                outer.push(k);
            }
            Zone::Incommunicado => band.push(k),
            _ => {}
        }
        let d = zones.depth(x);
        if d >= inner_from && d < inner_to {
            fit_atoms.push(k);
        }
    }
    derived.fixed_atoms = outer.len();
    // the inner zone's nodes move with the atoms: a velocity boundary of the continuum
    let g = &mut solver.grid;
    let inner_nodes: Vec<usize> = (0..g.node_count())
        .filter(|&n| g.kind[n] == nanoindent_gimp::NodeKind::Free && zones.zone(g.node_position(n)) == Zone::Inner)
        .collect();
    for &n in &inner_nodes {
        g.fixed[n] = true;
    }

    let n_nodes = solver.grid.node_count();
    let n_fit = fit_atoms.len();
    md.coupling = Some(Box::new(Coupling {
        dt_ps: cfg.gimp.md_steps_per_step as f64 * md.sys.dt_ps,
        substeps: cfg.gimp.md_steps_per_step,
        solver,
        zones,
        offset,
        seconds: std::cell::Cell::new(0.0),
        outer,
        fit_atoms,
        band,
        drive_weights: Vec::new(),
        band_damping_per_ps: c.band_damping_per_ps,
        band_temperature_k: cfg.temperature.target_k.unwrap_or(cfg.temperature.initial_k),
        seed: cfg.temperature.seed,
        inner_nodes,
        averaging: c.velocity_averaging,
        neighbour_radius_a: 1.2 * geo.r0_a,
        v_old: vec![Vec2::ZERO; n_nodes],
        v_new: vec![Vec2::ZERO; n_nodes],
        node_v: vec![Vec2::ZERO; n_nodes],
        scratch: Vec::new(),
        fit_x: Vec::new(),
        fit_m: vec![md.sys.atoms.mass_amu; n_fit],
        fit_order: (0..n_fit).collect(),
        prev_x: Vec::new(),
        step_v: Vec::new(),
    }));
    Ok((md, derived))
}

impl Coupling {
    /// The start of a continuum step: the inner zone's grid nodes take the velocity field of the
    /// atoms there, then the GIMP step; the grid velocities of its start and end are kept for
    /// the outer atoms.
    pub fn continuum_step(&mut self, atoms: &Atoms) {
        let t0 = Instant::now();
        // the atoms' mean velocities over the last continuum step (their displacement over it,
        // so that the continuum's inner boundary moves exactly as far as the atoms did; their
        // velocities at the first step), averaged over neighbours → grid → inner-zone nodes
        if self.prev_x.len() == atoms.len() {
            let inv = 1.0 / self.dt_ps;
            self.step_v.clear();
            self.step_v.extend(atoms.x.iter().zip(&self.prev_x).map(|(x, p)| (*x - *p) * inv));
        } else {
            self.step_v.clone_from(&atoms.v);
        }
        self.prev_x.clone_from(&atoms.x);
        self.fit_x.clear();
        self.fit_x.extend(self.fit_atoms.iter().map(|&k| atoms.x[k] + self.offset));
        let v: Vec<Vec2> = if self.averaging {
            averaged_velocities(&atoms.x, &self.step_v, &self.fit_atoms, self.neighbour_radius_a)
        } else {
            self.fit_atoms.iter().map(|&k| self.step_v[k]).collect()
        };
        let nodes = atoms_to_nodes(&self.solver.grid, &self.fit_x, &v, &self.fit_m, &self.fit_order, &mut self.scratch);
        self.node_v.iter_mut().for_each(|u| *u = Vec2::ZERO);
        for &(n, u) in &nodes {
            self.node_v[n] = u;
        }
        let g = &mut self.solver.grid;
        for &n in &self.inner_nodes {
            g.fixed_velocity[n] = self.node_v[n];
        }
        self.solver.step(self.dt_ps);
        let g = &self.solver.grid;
        self.drive_weights.clear();
        self.drive_weights
            .extend(self.outer.iter().chain(&self.band).map(|&k| g.hat_weights(atoms.x[k] + self.offset)));
        std::mem::swap(&mut self.v_old, &mut self.v_new);
        self.v_new.copy_from_slice(&self.solver.grid.velocity);
        self.seconds.set(self.seconds.get() + t0.elapsed().as_secs_f64());
    }

    /// Moves the outer-zone atoms over MD step `step` of `dt_ps` with the grid velocity at their
    /// position at the step's middle, `fraction` (0–1) of the way through the continuum step;
    /// relaxes the incommunicado atoms' velocities towards the continuum's by the exact
    /// Ornstein–Uhlenbeck update of their difference (damping and the noise of the band's
    /// temperature).
    pub fn drive(&self, atoms: &mut Atoms, fraction: f64, dt_ps: f64, step: u64) {
        let t0 = Instant::now();
        let (outer, band) = self.drive_weights.split_at(self.outer.len());
        for (&k, w) in self.outer.iter().zip(outer) {
            let v = self.grid_velocity(w, fraction);
            atoms.v[k] = v;
            atoms.x[k] += v * dt_ps;
        }
        if self.band_damping_per_ps > 0.0 {
            let keep = (-self.band_damping_per_ps * dt_ps).exp();
            let kt_over_m = BOLTZMANN_EV_PER_K * self.band_temperature_k / (atoms.mass_amu * MVV_TO_EV);
            let sigma = ((1.0 - keep * keep) * kt_over_m).sqrt();
            let step_seed = self.seed ^ step.wrapping_mul(0xD1B5_4A32_D192_ED03);
            for (&k, w) in self.band.iter().zip(band) {
                let v = self.grid_velocity(w, fraction);
                let noise = if sigma > 0.0 {
                    Vec2::from(Stream::new(step_seed, atoms.id[k]).normal_pair()) * sigma
                } else {
                    Vec2::ZERO
                };
                atoms.v[k] = v + (atoms.v[k] - v) * keep + noise;
            }
        }
        self.seconds.set(self.seconds.get() + t0.elapsed().as_secs_f64());
    }

    /// The continuum's velocity from grid-function weights, `fraction` of the way through the
    /// current continuum step, Å/ps.
    fn grid_velocity(&self, (weights, count): &([(usize, f64); 8], usize), fraction: f64) -> Vec2 {
        weights[..*count]
            .iter()
            .fold(Vec2::ZERO, |s, &(n, w)| s + (self.v_old[n] * (1.0 - fraction) + self.v_new[n] * fraction) * w)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::indent::step;
    use nanoindent_md::contact::ForceContact;

    /// A small coupled model: 20 nm × 12 nm, MD region 8 nm × 6 nm, two grid levels, the atoms
    /// relaxed tightly (so that what moves afterwards is the coupling's doing).
    fn small(extra: &str) -> MdModel {
        let text = format!(
            "method = \"coupled\"\n[workpiece]\nwidth_nm = 20.0\nheight_nm = 12.0\n[md]\nregion_width_nm = 8.0\nregion_height_nm = 6.0\n[gimp]\nlevels = 2\n[relax]\nforce_tolerance_eV_per_A = 1e-9\nmax_iterations = 100000\n{extra}"
        );
        let cfg = Config::parse("test", &text, &[]).unwrap();
        let (mut model, _) = build(&cfg).unwrap();
        model.prepare(&cfg).unwrap();
        model
    }

    #[test]
    fn a_coupled_model_at_rest_stays_at_rest() {
        let mut model = small("[run]\nduration_ps = 20.0\n");
        let mut contact = ForceContact::new(model.sys.atoms.len());
        let x0 = model.sys.atoms.x.clone();
        let e0 = model.sys.total_energy();
        for _ in 0..10_000 {
            step(&mut model, &mut contact).unwrap();
        }
        // relaxed at 0 K: the coupled system keeps its energy and nothing moves
        let de = (model.sys.total_energy() - e0).abs() / model.sys.atoms.len() as f64;
        let moved = model.sys.atoms.x.iter().zip(&x0).map(|(a, b)| (*a - *b).length()).fold(0.0, f64::max);
        let c = model.coupling.as_ref().unwrap();
        let vmax = c.solver.points.v.iter().map(|v| v.length()).fold(0.0, f64::max);
        assert!(de < 1e-6, "energy drift {de:e} eV/atom");
        // what still moves is the last of the 0 K relaxation (forces below 1e-4 eV/Å)
        assert!(moved < 1e-2, "an atom moved {moved} Å");
        assert!(vmax < 1e-3, "a material point moves at {vmax} Å/ps");
    }

    #[test]
    fn a_uniform_translation_passes_the_handshake_without_spurious_forces() {
        // Galilean invariance: the same model translating at v0 differs from it at rest by v0
        // alone (the residual forces of the relaxation act alike in both)
        let run = |v0: Vec2| {
            let mut model = small("[run]\nduration_ps = 1.0\n");
            model.sys.atoms.v.iter_mut().for_each(|v| *v = v0);
            let c = model.coupling.as_mut().unwrap();
            c.solver.points.v.iter_mut().for_each(|v| *v = v0);
            // the continuum's fixed bottom would hold it: let the whole body translate
            let g = &mut c.solver.grid;
            for n in 0..g.node_count() {
                if g.fixed[n] && !c.inner_nodes.contains(&n) {
                    g.fixed[n] = false;
                }
            }
            c.v_new.iter_mut().for_each(|v| *v = v0);
            let mut contact = ForceContact::new(model.sys.atoms.len());
            for _ in 0..500 {
                step(&mut model, &mut contact).unwrap();
            }
            let c = model.coupling.unwrap();
            (model.sys.atoms.v, c.solver.points.v)
        };
        let v0 = Vec2::new(0.3, -0.2);
        let (rest, moving) = (run(Vec2::ZERO), run(v0));
        let worst = |a: &[Vec2], b: &[Vec2]| a.iter().zip(b).map(|(p, q)| (*q - *p - v0).length()).fold(0.0, f64::max);
        let (atoms, points) = (worst(&rest.0, &moving.0), worst(&rest.1, &moving.1));
        // (what is left is the relaxation's last 1e-9 eV/Å meeting the points' cell crossings)
        assert!(atoms < 1e-8 && points < 1e-8, "atoms off by {atoms:e}, points by {points:e} Å/ps");
    }

    /// A longitudinal pulse (velocity the derivative of a Gaussian of 1/e half-width `width_a`
    /// in y, so that it carries no momentum) launched in the atomistic core at 0 K: the fraction
    /// of its energy still in the MD region 1.6 to 2.1 ps later (both halves have left by then,
    /// and what the continuum's fixed bottom reflects is not yet back), taken as twice the mean
    /// kinetic energy of the mobile atoms over that time (kinetic and potential energy are
    /// equal in a travelling wave) over the initial kinetic energy.
    fn pulse_left_behind(width_a: f64) -> f64 {
        let mut model = small("[run]\nduration_ps = 10.0\n");
        let c = model.coupling.as_ref().unwrap();
        let (lo, hi) = (c.zones.lo - c.offset, c.zones.hi - c.offset);
        let yc = 0.5 * (lo.y + (hi.y - 10.0 * model.lattice.r0_a));
        let a = &mut model.sys.atoms;
        for k in 0..a.len() {
            if !a.fixed[k] {
                let u = (a.x[k].y - yc) / width_a;
                a.v[k] = Vec2::new(0.0, -0.1 * u * (-u * u).exp());
            }
        }
        let ke0 = nanoindent_md::integrate::kinetic_energy(&model.sys.atoms);
        let mut contact = ForceContact::new(model.sys.atoms.len());
        let (mut sum, mut n) = (0.0, 0.0);
        for k in 0..1050 {
            step(&mut model, &mut contact).unwrap();
            if k >= 800 {
                sum += nanoindent_md::integrate::kinetic_energy(&model.sys.atoms);
                n += 1.0;
            }
        }
        2.0 * sum / n / ke0
    }

    #[test]
    fn an_elastic_pulse_leaves_the_md_region_into_the_continuum() {
        // half-widths 8 and 16 Å: dominant wavelengths 4.4 × that, 15 and 29 cells of r0
        for width in [8.0, 16.0] {
            let left = pulse_left_behind(width);
            println!("pulse of half-width {width} Å: {left:.4} of its energy left in the MD region after 1.6-2.1 ps");
            assert!(left < 0.05, "half-width {width} Å: {left} left");
        }
    }
}
