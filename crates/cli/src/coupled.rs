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
//!
//! With discrete dislocations, the detection band passes the dislocations it finds into the
//! continuum (`Coupling::check_and_pass`) and those held at the border while driven in come back
//! (`Coupling::return_held`), either ramped over [`PASS_RAMP_PS`] or at once
//! (`coupling.passing`).

use crate::config::{Config, Method, Sides};
use crate::model::{Derived, MdModel};
use anyhow::Result;
use nanoindent_core::Vec2;
use nanoindent_core::parallel::SharedMut;
use nanoindent_core::rng::Stream;
use nanoindent_core::units::{BOLTZMANN_EV_PER_K, MVV_TO_EV};
use nanoindent_coupling::detection::{Detection, DetectionBand};
use nanoindent_coupling::handshake::{HatWeights, VelocityAverager, Zone, Zones, fit_nodes};
use nanoindent_gimp::{Grid, Solver};
use nanoindent_md::Atoms;
use nanoindent_md::system::AtomScope;
use rayon::prelude::*;
use std::time::Instant;

/// Time over which a dislocation passed from the atoms enters the continuum's boundary data
/// (the continuum takes up the atoms' jump and the new dislocation's ũ over it instead of in one
/// step, which would send a shock through it), ps.
pub const PASS_RAMP_PS: f64 = 0.5;

/// How close to the MD region, in cells of the finest level, a discrete dislocation may come:
/// one gliding deeper is held where it was, and sources emit none nearer.
const HOLD_CELLS: f64 = 2.0;

/// ũ of the discrete dislocations of `set` at `x` (workpiece frame), Å: those in `ramping` (id,
/// time passed) weighted by the fraction of `PASS_RAMP_PS` elapsed at `t_ps`, and those in
/// `leaving` (the dislocation as it was in the continuum, time returned to the atoms) by the
/// fraction still to go.
fn ramped_tilde(
    set: &nanoindent_dd::Dislocations,
    ramping: &[(u64, f64)],
    leaving: &[(nanoindent_dd::Dislocation, f64)],
    t_ps: f64,
    x: Vec2,
) -> Vec2 {
    let full = set.tilde_displacement(x);
    let u = ramping.iter().fold(full, |u, &(id, t0)| {
        let w = ((t_ps - t0) / PASS_RAMP_PS).clamp(0.0, 1.0);
        match set.list.iter().find(|d| d.id == id && d.state != nanoindent_dd::State::Md) {
            Some(d) => u - set.displacement_of(d, x) * (1.0 - w),
            None => u,
        }
    });
    leaving.iter().fold(u, |u, (d, t0)| {
        let w = ((t_ps - t0) / PASS_RAMP_PS).clamp(0.0, 1.0);
        u + set.displacement_of(d, x) * (1.0 - w)
    })
}

/// A discrete dislocation handed back to the atoms.
#[derive(Clone, Copy, Debug)]
pub struct Returned {
    /// Its id in the continuum's set.
    pub id: u64,
    /// Its core in the continuum, at the MD region's border (workpiece frame), Å.
    pub from: Vec2,
    /// Its core in the atoms, past the detection band (workpiece frame), Å.
    pub to: Vec2,
    /// What the detection band found of it after the hand-over (None: nothing, a defect).
    pub found: Option<Detection>,
}

/// The continuum side of a coupled model and its handshake state.
#[derive(serde::Serialize, serde::Deserialize)]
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
    /// Of which in the GIMP steps themselves, s.
    pub gimp_seconds: f64,
    /// Atoms driven by the continuum (the outer zone).
    pub outer: Vec<usize>,
    /// Atoms whose velocities feed the inner zone (the inner zone and one cell either side).
    fit_atoms: Vec<usize>,
    /// Grid nodes of the inner zone: their velocity is prescribed from the atoms.
    inner_nodes: Vec<usize>,
    /// Atoms of the incommunicado zone.
    band: Vec<usize>,
    /// The detection band (a strip of atom triangles just inside the inner zone), if on.
    pub detection: Option<DetectionBand>,
    /// MD steps between checks of the detection band.
    pub detection_every: u64,
    /// Dislocations found by the band so far (a dislocation that crosses several triangles of
    /// the strip counts once).
    pub detected: usize,
    /// Dislocations found by the band and kept in the atoms (no discrete dislocations, or a
    /// plane that does not leave the MD region).
    pub kept: usize,
    /// Exits and annihilations of discrete dislocations not yet logged, with their time (ps).
    #[serde(skip)]
    pub dd_events: Vec<(f64, nanoindent_dd::dynamics::Happening)>,
    /// The last triangle position of each dislocation found: slip system, sense and centroid.
    tracks: Vec<(usize, f64, Vec2)>,
    /// The discrete dislocations of the continuum (`[dislocations]`), into which the band
    /// passes the dislocations it finds.
    pub dd: Option<crate::continuum::DdModel>,
    /// Time at the end of the last continuum step, ps.
    pub time_ps: f64,
    /// Dislocations passed from the atoms into the continuum so far.
    pub passed: usize,
    /// Continuum steps in which a discrete dislocation was held at the MD region's border.
    pub held: usize,
    /// ũ of the discrete dislocations at the inner-zone nodes at the last continuum step, Å.
    tilde_inner: Vec<Vec2>,
    /// Per inner-zone node, the displacement the passings have given the atoms there that the
    /// continuum has yet to take up (it does so at the rate 1/`PASS_RAMP_PS`), Å.
    pending: Vec<Vec2>,
    /// Passed dislocations whose ũ still ramps up in the boundary data: id and time of passing.
    ramping: Vec<(u64, f64)>,
    /// Dislocations handed back to the atoms whose ũ still ramps down: the dislocation as it was
    /// in the continuum, and the time it was handed back.
    leaving: Vec<(nanoindent_dd::Dislocation, f64)>,
    /// Discrete dislocations held at the MD region's border while driven into it: id and the
    /// time the hold began; held for `return_after_ps` without a break, they are handed to the
    /// atoms at the next [`Coupling::return_held`].
    returning: Vec<(u64, f64)>,
    /// How long a dislocation must be held at the border before it returns to the atoms, ps
    /// (0: never).
    pub return_after_ps: f64,
    /// Dislocations handed back from the continuum to the atoms so far.
    pub returned: usize,
    /// Pass and return dislocations in one step (`coupling.passing = "at_once"`: every atom,
    /// the driven ones too, takes the jump, the material points give up or take over the core's
    /// field, the discrete dislocation's ũ appears or leaves at once) instead of ramping the
    /// continuum's take-up over [`PASS_RAMP_PS`].
    pub instant_passing: bool,
    /// ũ at the driven and incommunicado atoms at the last continuum step, Å, and its rate
    /// over the current one, Å/ps.
    tilde_drive: Vec<Vec2>,
    tilde_rate: Vec<Vec2>,
    /// Scratch: displacements, and the dislocations' positions (by id) before a step.
    scratch_u: Vec<Vec2>,
    scratch_at: Vec<(u64, Vec2)>,
    /// The grid functions at the outer atoms, then at the band atoms, at the start of the
    /// continuum step (they move by a small fraction of a cell within it): of the atoms this
    /// process kept then; none (count 0) for the others, which `drive` weighs at the positions
    /// of that start if it keeps them later in the step.
    drive_weights: Vec<HatWeights>,
    /// Per driven atom of `drive_weights` (of a count above 0): the grid velocity at its grid
    /// functions at the start and at the end of the continuum step, Å/ps, which `drive`
    /// interpolates at each MD step (made at the end of each continuum step; empty after a
    /// restart, when `drive` sums them from the weights).
    #[serde(skip)]
    drive_ends: Vec<[Vec2; 2]>,
    /// With a shared continuum: the nodes this process's driven atoms read at this continuum
    /// step that the share's `read_nodes` does not flag, and every rank's count of them (handed
    /// round with the fit).
    #[serde(skip)]
    drive_unflagged: Vec<u32>,
    #[serde(skip)]
    drive_unflagged_counts: Vec<usize>,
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
    /// Masses of the fit atoms.
    fit_m: Vec<f64>,
    /// The fit of the inner zone's nodes: its working space and its cut among the processes.
    #[serde(skip)]
    fit: InnerFit,
    /// The numbers the fit hands round.
    #[serde(skip)]
    fit_send: Vec<f64>,
    #[serde(skip)]
    fit_all: Vec<f64>,
    #[serde(skip)]
    comm: Option<std::sync::Arc<dyn nanoindent_core::comm::Comm>>,
    /// Atom positions at the last `window` continuum steps (oldest first), and the atoms' mean
    /// velocities over that window.
    history: std::collections::VecDeque<Vec<Vec2>>,
    window: usize,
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
    gimp_cfg.gimp.points_per_direction = Some(cfg.points_per_direction());
    gimp_cfg.method = Method::Gimp;
    let (continuum, _) = crate::continuum::build(&gimp_cfg)?;
    let mut dd = continuum.dd;
    let mut solver = continuum.solver;
    solver.indenter = None;
    solver.viscosity_a2_per_ps = cfg.coupling.continuum_viscosity_a2_per_ps;
    solver.path_smoothing_ps = cfg.point_path_smoothing_ps();
    let dt_c = cfg.gimp.md_steps_per_step as f64 * cfg.md.timestep_fs * 1e-3;
    if dt_c > solver.stable_dt() {
        anyhow::bail!(
            "the continuum step ({:.1} fs = gimp.md_steps_per_step × md.timestep_fs) exceeds its stability limit \
             {:.1} fs (finest cells and coupling.continuum_viscosity_A2_per_ps)",
            dt_c * 1e3,
            solver.stable_dt() * 1e3
        );
    }

    let (width, height) = (continuum.width_a, continuum.surface_y);
    let tip_x = continuum.tip_x;
    // the atoms of the MD region: a free-sided slab of that size, without a fixed bottom
    let w = &cfg.workpiece;
    let region_w = cfg.md.region_width_nm.unwrap_or(w.width_nm / 3.0);
    let region_h = cfg.md.region_height_nm.unwrap_or(0.375 * w.height_nm);
    let mut md_cfg = cfg.clone();
    md_cfg.method = Method::Md;
    md_cfg.dislocations = None;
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
    // the continuum keeps no points in the atomistic core, nor sources or obstacles in the MD
    // region; a source emits no dislocation into the MD region or its border, where a gliding
    // one is held (`HOLD_CELLS`)
    if let Some(dd) = dd.as_mut() {
        let margin_a = HOLD_CELLS * solver.grid.finest_h();
        dd.body.no_birth = Some([lo - Vec2::splat(margin_a), hi + Vec2::splat(margin_a)]);
        dd.set.sources.retain(|s| zones.depth(s.x) < -margin_a);
        dd.set.obstacles.retain(|o| zones.zone(o.x) == Zone::Continuum);
        if dd.set.list.iter().any(|d| zones.depth(d.x) > -geo.r0_a) {
            anyhow::bail!("[[dislocations.initial]]: a discrete dislocation starts in the MD region or at its border");
        }
    }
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
    // the detection band: the atoms one to three and a half spacings inside the inner zone, a
    // U along the sides and the bottom of the MD region that stops three rows below the free
    // surface (the indenter and the surface steps of dislocations that leave there are not
    // dislocations passing into the continuum)
    let detection = (c.detection_every_steps > 0).then(|| {
        let from = zones.outer_a + zones.incommunicado_a + zones.inner_a + geo.r0_a;
        let to = from + 2.5 * geo.r0_a;
        let below = top - 3.0 * geo.row_spacing();
        let members: Vec<usize> = (0..atoms.len())
            .filter(|&k| {
                let d = zones.depth(atoms.x[k] + offset);
                d >= from && d < to && atoms.x[k].y < below
            })
            .collect();
        DetectionBand::new(&atoms.x, &members, geo.r0_a, c.detection_tolerance)
    });
    // the inner zone's nodes move with the atoms: a velocity boundary of the continuum; so do
    // the nodes of the atomistic core that the inner zone's points reach (left free, these
    // light nodes at the edge of the material would take accelerations without bound)
    let g = &mut solver.grid;
    let inner_nodes: Vec<usize> = (0..g.node_count())
        .filter(|&n| {
            g.kind[n] == nanoindent_gimp::NodeKind::Free
                && matches!(zones.zone(g.node_position(n)), Zone::Inner | Zone::Atomistic)
                && zones.depth(g.node_position(n)) < inner_to
        })
        .collect();
    // (their points move with them: PIC, see `Solver::pic_nodes`)
    let mut pic = vec![false; g.node_count()];
    for &n in &inner_nodes {
        g.fixed[n] = true;
        pic[n] = true;
    }
    solver.pic_nodes = pic;

    let n_nodes = solver.grid.node_count();
    let n_fit = fit_atoms.len();
    md.coupling = Some(Box::new(Coupling {
        dt_ps: cfg.gimp.md_steps_per_step as f64 * md.sys.dt_ps,
        substeps: cfg.gimp.md_steps_per_step,
        solver,
        zones,
        offset,
        seconds: std::cell::Cell::new(0.0),
        gimp_seconds: 0.0,
        outer,
        fit_atoms,
        band,
        detection,
        dd,
        time_ps: 0.0,
        passed: 0,
        held: 0,
        tilde_inner: Vec::new(),
        pending: Vec::new(),
        ramping: Vec::new(),
        leaving: Vec::new(),
        returning: Vec::new(),
        return_after_ps: c.return_after_held_ps,
        returned: 0,
        instant_passing: c.passing == crate::config::Passing::AtOnce,
        tilde_drive: Vec::new(),
        tilde_rate: Vec::new(),
        scratch_u: Vec::new(),
        scratch_at: Vec::new(),
        detection_every: c.detection_every_steps,
        detected: 0,
        kept: 0,
        dd_events: Vec::new(),
        tracks: Vec::new(),
        drive_weights: Vec::new(),
        drive_ends: Vec::new(),
        drive_unflagged: Vec::new(),
        drive_unflagged_counts: Vec::new(),
        band_damping_per_ps: c.band_damping_per_ps,
        band_temperature_k: cfg.temperature.target_k.unwrap_or(cfg.temperature.initial_k),
        seed: cfg.temperature.seed,
        inner_nodes,
        averaging: c.velocity_averaging,
        neighbour_radius_a: c.averaging_radius_a.unwrap_or(1.2 * geo.r0_a),
        v_old: vec![Vec2::ZERO; n_nodes],
        v_new: vec![Vec2::ZERO; n_nodes],
        fit: InnerFit::default(),
        fit_send: Vec::new(),
        fit_all: Vec::new(),
        comm: None,
        fit_m: vec![md.sys.atoms.mass_amu; n_fit],
        history: std::collections::VecDeque::new(),
        window: ((c.time_average_ps / (cfg.gimp.md_steps_per_step as f64 * md.sys.dt_ps)).round() as usize).max(1),
        step_v: Vec::new(),
    }));
    Ok((md, derived))
}

impl Coupling {
    /// True if the next continuum step reads the atoms' velocities (at its first step: later
    /// ones take the atoms' mean velocities from their positions).
    pub fn reads_velocities(&self) -> bool {
        self.history.is_empty()
    }

    /// The start of a continuum step: the inner zone's grid nodes take the velocity field of the
    /// atoms there, then the GIMP step; the grid velocities of its start and end are kept for
    /// the outer atoms.
    ///
    /// In partial steps `scope` names the atoms this process keeps: it weighs only those of the
    /// driven atoms (with a shared continuum, all of them at its first step).
    pub fn continuum_step(&mut self, atoms: &Atoms, scope: &AtomScope) {
        let t0 = Instant::now();
        // the atoms' mean velocities over the last continuum step, or over the averaging window
        // (their displacement over it, so that the continuum's inner boundary moves exactly as
        // far as the atoms did; their velocities at the first step), averaged over neighbours →
        // grid → inner-zone nodes
        if let Some(oldest) = self.history.front() {
            let inv = 1.0 / (self.history.len() as f64 * self.dt_ps);
            self.step_v.resize(atoms.len(), Vec2::ZERO);
            self.step_v
                .par_iter_mut()
                .with_min_len(4096)
                .zip(atoms.x.par_iter().zip(oldest.par_iter()))
                .for_each(|(v, (x, p))| *v = (*x - *p) * inv);
        } else {
            self.step_v.clone_from(&atoms.v);
        }
        let mut snapshot =
            if self.history.len() == self.window { self.history.pop_front() } else { None }.unwrap_or_default();
        snapshot.clone_from(&atoms.x);
        self.history.push_back(snapshot);
        self.weigh_and_fit(atoms, scope);
        if let Some(dd) = self.dd.as_mut() {
            // the continuum carries û = u − ũ: the inner nodes follow the atoms less the change
            // of the dislocations' ũ there; the surface and the fixed bottom get their
            // superposition data
            let inv = 1.0 / self.dt_ps;
            self.ramping.retain(|&(_, t0)| self.time_ps - t0 < PASS_RAMP_PS + 1e-9);
            self.leaving.retain(|&(_, t0)| self.time_ps - t0 < PASS_RAMP_PS + 1e-9);
            let set = &dd.set;
            let mut now = std::mem::take(&mut self.scratch_u);
            let (ramping, leaving, t, g) = (&self.ramping, &self.leaving, self.time_ps, &self.solver.grid);
            self.inner_nodes
                .par_iter()
                .with_min_len(64)
                .map(|&n| ramped_tilde(set, ramping, leaving, t, g.node_position(n)))
                .collect_into_vec(&mut now);
            let g = &mut self.solver.grid;
            if self.tilde_inner.len() == now.len() {
                for ((&n, u), u0) in self.inner_nodes.iter().zip(&now).zip(&self.tilde_inner) {
                    g.fixed_velocity[n] -= (*u - *u0) * inv;
                }
            }
            std::mem::swap(&mut self.tilde_inner, &mut now);
            self.scratch_u = now;
            // the atoms' jumps at passings, taken up gradually
            let take = (self.dt_ps / PASS_RAMP_PS).min(1.0);
            if self.pending.len() == self.inner_nodes.len() {
                for (&n, p) in self.inner_nodes.iter().zip(self.pending.iter_mut()) {
                    g.fixed_velocity[n] += *p * (take * inv);
                    *p *= 1.0 - take;
                }
            }
            dd.superposition.apply(&mut self.solver, &dd.set, self.dt_ps, None);
        }
        if let Some(share) = self.solver.share.as_mut() {
            // with a shared continuum every process needs the grid velocities at the driven
            // atoms' nodes after the step (so they are handed to all), and at its start (`v_new`:
            // a node the last step did not hand to all is fetched from its owner). The flags are
            // those nodes and their neighbours, which atoms moving within a cell reach next; they
            // grow, on every process alike, when a process's atoms read a node they do not flag
            let g = &self.solver.grid;
            let first = share.read_nodes().len() != g.node_count();
            let unflagged: Vec<u32> = if first {
                // (a new share: every process weighed all the driven atoms)
                *share.read_nodes_mut() = vec![false; g.node_count()];
                self.drive_unflagged.clone()
            } else if self.drive_unflagged_counts.iter().any(|&c| c > 0) {
                let comm = self.comm.as_ref().expect("a share has its processes");
                let counts = &self.drive_unflagged_counts;
                let mut all = vec![0.0; counts.iter().sum()];
                let mine: Vec<f64> = self.drive_unflagged.iter().map(|&n| f64::from(n)).collect();
                comm.all_gather(&mine, counts, &mut all);
                let mut all: Vec<u32> = all.iter().map(|&n| n as u32).collect();
                all.sort_unstable();
                all.dedup();
                all
            } else {
                Vec::new()
            };
            if !unflagged.is_empty() {
                for &n in &unflagged {
                    flag_with_neighbours(g, n as usize, share.read_nodes_mut());
                }
                share.share_node_values(&unflagged, &mut self.v_new);
            }
        }
        let t_gimp = Instant::now();
        self.solver.step(self.dt_ps);
        self.gimp_seconds += t_gimp.elapsed().as_secs_f64();
        if let Some(dd) = self.dd.as_mut() {
            // glide; a dislocation that would enter the MD region is held at its border, and
            // with a detection band handed to the atoms at the next check (`return_held`)
            dd.superposition.hat_stress(&mut self.solver, &dd.set, &mut dd.query, &mut dd.hat);
            // (positions by id: the step may remove annihilated pairs and add new dipoles)
            self.scratch_at.clear();
            self.scratch_at.extend(dd.set.list.iter().map(|d| (d.id, d.x)));
            let e = dd.set.step(self.time_ps, self.dt_ps, &dd.hat, &dd.mobility, &dd.body);
            dd.totals.exits += e.exits;
            dd.totals.annihilations += e.annihilations;
            dd.totals.nucleations += e.nucleations;
            let t_end = self.time_ps + self.dt_ps;
            self.dd_events.extend(dd.set.happened.drain(..).map(|h| (t_end, h)));
            let limit = -HOLD_CELLS * self.solver.grid.finest_h();
            let mut held_now = Vec::new();
            for d in dd.set.list.iter_mut().filter(|d| d.state == nanoindent_dd::State::Dd) {
                let Some(&(_, x0)) = self.scratch_at.iter().find(|a| a.0 == d.id) else { continue };
                if self.zones.depth(d.x) > limit && self.zones.depth(d.x) > self.zones.depth(x0) {
                    d.x = x0;
                    self.held += 1;
                    held_now.push(d.id);
                }
            }
            // a hold that breaks starts again
            if self.return_after_ps > 0.0 && self.detection.is_some() {
                let t = self.time_ps;
                self.returning.retain(|r| held_now.contains(&r.0));
                for id in held_now {
                    if !self.returning.iter().any(|r| r.0 == id) {
                        self.returning.push((id, t));
                    }
                }
            }
            // ũ at the driven and incommunicado atoms: its rate over this step moves them
            let set = &dd.set;
            let mut end = std::mem::take(&mut self.scratch_u);
            let (ramping, leaving, t, offset) = (&self.ramping, &self.leaving, self.time_ps + self.dt_ps, self.offset);
            self.outer
                .par_iter()
                .chain(self.band.par_iter())
                .with_min_len(64)
                .map(|&k| ramped_tilde(set, ramping, leaving, t, atoms.x[k] + offset))
                .collect_into_vec(&mut end);
            let inv = 1.0 / self.dt_ps;
            self.tilde_rate.clear();
            if self.tilde_drive.len() == end.len() {
                self.tilde_rate.extend(end.iter().zip(&self.tilde_drive).map(|(a, b)| (*a - *b) * inv));
            }
            std::mem::swap(&mut self.tilde_drive, &mut end);
            self.scratch_u = end;
        }
        self.time_ps += self.dt_ps;
        std::mem::swap(&mut self.v_old, &mut self.v_new);
        self.v_new.copy_from_slice(&self.solver.grid.velocity);
        let (v_old, v_new) = (&self.v_old, &self.v_new);
        self.drive_weights
            .par_iter()
            .with_min_len(256)
            .map(|w| grid_velocity_ends(v_old, v_new, w))
            .collect_into_vec(&mut self.drive_ends);
        self.seconds.set(self.seconds.get() + t0.elapsed().as_secs_f64());
    }

    /// The grid functions at the driven atoms that `scope` keeps (at all of them at the first
    /// step of a shared continuum, whose read nodes are flagged from all), written into
    /// `weights` for the MD steps up to the next continuum step; with a shared continuum, the
    /// nodes they read that are not flagged, into `unflagged` (in increasing order).
    ///
    /// A function of the driven atoms (`outer`, then `band`) and of the grid alone, so that it
    /// may run beside the fit.
    #[allow(clippy::too_many_arguments)]
    fn weigh_driven_atoms(
        solver: &Solver,
        offset: Vec2,
        outer: &[usize],
        band: &[usize],
        atoms: &Atoms,
        scope: &AtomScope,
        weights: &mut Vec<HatWeights>,
        unflagged: &mut Vec<u32>,
    ) {
        let g = &solver.grid;
        let share = solver.share.as_ref();
        let all = scope.is_all() || share.is_some_and(|s| s.read_nodes().len() != g.node_count());
        // (written in place, and for an atom left out its count alone: the weights of a count
        // are all that is read)
        weights.resize(outer.len() + band.len(), HatWeights::default());
        weights.par_iter_mut().zip(outer.par_iter().chain(band.par_iter())).with_min_len(256).for_each(|(w, &k)| {
            if all || scope.keeps(k) { g.hat_weights_into(atoms.x[k] + offset, w) } else { w.1 = 0 }
        });
        unflagged.clear();
        if let Some(share) = share {
            let flags = share.read_nodes();
            let flagged = |n: usize| flags.get(n).copied().unwrap_or(false);
            for (w, count) in weights.iter() {
                unflagged.extend(w[..*count].iter().filter(|&&(n, _)| !flagged(n)).map(|&(n, _)| n as u32));
            }
            unflagged.sort_unstable();
            unflagged.dedup();
        }
    }

    /// The grid functions at the driven atoms ([`Coupling::weigh_driven_atoms`]); the inner
    /// zone's nodes take the velocity field of the fit atoms ([`InnerFit::velocities`]). The
    /// weights and the fit do not depend on each other: with one process they run side by side,
    /// so that each one's serial stretches and short loops overlap the other's work (with the
    /// same bits: each computes what it would alone).
    fn weigh_and_fit(&mut self, atoms: &Atoms, scope: &AtomScope) {
        let comm = self.comm.as_deref();
        let fit = FitInputs {
            grid: &self.solver.grid,
            offset: self.offset,
            atoms: &self.fit_atoms,
            masses: &self.fit_m,
            velocities: &self.step_v,
            inner_nodes: &self.inner_nodes,
            averaging: self.averaging.then_some(self.neighbour_radius_a),
            rank_and_size: comm.map_or((0, 1), |c| (c.rank(), c.size())),
        };
        let (weights, unflagged) = (&mut self.drive_weights, &mut self.drive_unflagged);
        let (solver, offset, outer, band) = (&self.solver, self.offset, &self.outer, &self.band);
        let mut weigh = || Self::weigh_driven_atoms(solver, offset, outer, band, atoms, scope, weights, unflagged);
        if comm.is_none() {
            rayon::join(weigh, || self.fit.velocities(&fit, atoms));
        } else {
            weigh();
            self.fit.velocities(&fit, atoms);
        }
        self.set_inner_nodes();
    }

    /// The inner zone's nodes take the fitted velocities of [`InnerFit::velocities`]: with
    /// several processes, each one's nodes handed round (with each one's count of
    /// `drive_unflagged`).
    fn set_inner_nodes(&mut self) {
        let f = &mut self.fit;
        let g = &mut self.solver.grid;
        if let Some(comm) = &self.comm {
            // (each rank's nodes in order, so the whole in the order of `inner_nodes`)
            // and, after each rank's, its count of `drive_unflagged`
            let mine = f.bounds[comm.rank()]..f.bounds[comm.rank() + 1];
            let node_v = &f.node_v;
            self.fit_send.clear();
            self.fit_send.extend(self.inner_nodes[mine].iter().flat_map(|&n| node_v[n].to_array()));
            self.fit_send.push(self.drive_unflagged.len() as f64);
            let counts: Vec<usize> = f.bounds.windows(2).map(|b| 2 * (b[1] - b[0]) + 1).collect();
            self.fit_all.resize(counts.iter().sum(), 0.0);
            comm.all_gather(&self.fit_send, &counts, &mut self.fit_all);
            self.drive_unflagged_counts.clear();
            let mut at = 0;
            for (b, &c) in f.bounds.windows(2).zip(&counts) {
                let (values, count) = self.fit_all[at..at + c].split_at(c - 1);
                for (&n, u) in self.inner_nodes[b[0]..b[1]].iter().zip(values.chunks_exact(2)) {
                    g.fixed_velocity[n] = Vec2::new(u[0], u[1]);
                }
                self.drive_unflagged_counts.push(count[0] as usize);
                at += c;
            }
        } else {
            for &n in &self.inner_nodes {
                g.fixed_velocity[n] = f.node_v[n];
            }
        }
    }

    /// Shares the work of the continuum side among the processes of `comm` from here on: the
    /// fit of the inner zone's nodes always, and the continuum itself ([`Solver::share_among`])
    /// if it can (false: each process runs all of the continuum). With discrete dislocations
    /// the σ̂ at their cores comes from the nodes' owners (`Solver::stresses_at`), every process
    /// knows the masses of the superposition's fixed nodes (`Solver::hand_over_nodes`), and a
    /// passing's field goes to every point on every process (`add_field`).
    pub fn share_continuum(&mut self, comm: std::sync::Arc<dyn nanoindent_core::comm::Comm>) -> bool {
        self.fit.bounds.clear();
        self.comm = (comm.size() > 1).then(|| comm.clone());
        // (a cut that counts the stripe before each process's own evens the continuum's work
        // but not the step's: rank 0 has more of the handshake's atom work, and the paper-size
        // model ran 1.04× slower with it, docs/performance.md)
        let shared = self.solver.share_among(comm, false);
        if shared && let Some(dd) = &self.dd {
            let fixed = dd.superposition.fixed_node_flags(&self.solver);
            self.solver.hand_over_nodes(&fixed);
        }
        shared
    }

    /// Moves the outer-zone atoms over MD step `step` of `dt_ps` with the grid velocity at their
    /// position at the step's middle, `fraction` (0–1) of the way through the continuum step;
    /// relaxes the incommunicado atoms' velocities towards the continuum's by the exact
    /// Ornstein–Uhlenbeck update of their difference (damping and the noise of the band's
    /// temperature).
    /// In a partial step only the atoms `scope` keeps are moved.
    pub fn drive(&self, atoms: &mut Atoms, scope: &AtomScope, fraction: f64, dt_ps: f64, step: u64) {
        let t0 = Instant::now();
        let (outer, band) = self.drive_weights.split_at(self.outer.len());
        let (tilde_rate, v_old, v_new) = (&self.tilde_rate, &self.v_old, &self.v_new);
        let rate = |i: usize| tilde_rate.get(i).copied().unwrap_or(Vec2::ZERO);
        // (an atom kept since a list rebuild within the continuum step: its grid functions at the
        // step's start, as the continuum step would have computed them)
        let (g, offset, start) = (&self.solver.grid, self.offset, self.history.back());
        let ends = (self.drive_ends.len() == self.drive_weights.len()).then_some(&self.drive_ends[..]);
        let grid_velocity = |w: &HatWeights, i: usize, k: usize| {
            let [a, b] = match (w.1, start, ends) {
                (0, Some(x), _) => grid_velocity_ends(v_old, v_new, &g.hat_weights(x[k] + offset)),
                (_, _, Some(e)) => e[i],
                _ => grid_velocity_ends(v_old, v_new, w),
            };
            a * (1.0 - fraction) + b * fraction
        };
        let (xs, vs) = (SharedMut::new(&mut atoms.x), SharedMut::new(&mut atoms.v));
        self.outer.par_iter().zip(outer).enumerate().with_min_len(256).for_each(|(i, (&k, w))| {
            if !scope.keeps(k) {
                return;
            }
            let v = grid_velocity(w, i, k) + rate(i);
            // SAFETY: the outer atoms are distinct, each written by one thread.
            unsafe {
                *vs.get(k) = v;
                *xs.get(k) += v * dt_ps;
            }
        });
        let n_outer = self.outer.len();
        if self.band_damping_per_ps > 0.0 {
            let keep = (-self.band_damping_per_ps * dt_ps).exp();
            let kt_over_m = BOLTZMANN_EV_PER_K * self.band_temperature_k / (atoms.mass_amu * MVV_TO_EV);
            let sigma = ((1.0 - keep * keep) * kt_over_m).sqrt();
            let step_seed = self.seed ^ step.wrapping_mul(0xD1B5_4A32_D192_ED03);
            let ids = &atoms.id;
            self.band.par_iter().zip(band).enumerate().with_min_len(256).for_each(|(i, (&k, w))| {
                if !scope.keeps(k) {
                    return;
                }
                let v = grid_velocity(w, n_outer + i, k) + rate(n_outer + i);
                let noise = if sigma > 0.0 {
                    Vec2::from(Stream::new(step_seed, ids[k]).normal_pair()) * sigma
                } else {
                    Vec2::ZERO
                };
                // SAFETY: the band's atoms are distinct (and not outer atoms), each written by
                // one thread.
                unsafe {
                    let vk = vs.get(k);
                    *vk = v + (*vk - v) * keep + noise;
                }
            });
        }
        self.seconds.set(self.seconds.get() + t0.elapsed().as_secs_f64());
    }

    /// Checks the band (`find_in_band`) and passes each dislocation found into the continuum,
    /// when the model has discrete dislocations: the atoms other than the driven ones get the
    /// displacement that moves it from the triangle to its place in the continuum (beyond the
    /// transition region on its slip plane, cut on the slipped segment between), and a discrete
    /// dislocation is made there; the driven atoms follow its ũ through the continuum step.
    /// Returns the dislocations found, each with where it went (`None`: kept in the atoms, when
    /// the model has no discrete dislocations or the plane leaves the MD region at less than 15°
    /// or not inside the workpiece).
    pub fn check_and_pass(&mut self, atoms: &mut Atoms) -> Vec<(Detection, Option<Vec2>)> {
        let found = self.find_in_band(&atoms.x);
        let mut out = Vec::with_capacity(found.len());
        for f in found {
            let to = self.pass(&f, atoms);
            self.kept += usize::from(to.is_none());
            out.push((f, to));
        }
        out
    }

    /// Dislocations known to be in the atoms: those the band found and kept there, and those
    /// returned from the continuum. (The band sees only its strip: a dislocation that nucleates
    /// and stays inside the MD region, or leaves it through the top surface, is not counted.)
    pub fn dislocations_in_md(&self) -> usize {
        let returned =
            self.dd.as_ref().map_or(0, |dd| dd.set.list.iter().filter(|d| d.state == nanoindent_dd::State::Md).count());
        self.kept + returned
    }

    /// Passes one dislocation found at `f` (workpiece frame) into the continuum; its new core.
    fn pass(&mut self, f: &Detection, atoms: &mut Atoms) -> Option<Vec2> {
        let dd = self.dd.as_mut()?;
        let s = nanoindent_coupling::detection::slip_direction(f.slip);
        // outwards along the plane: the sense in which the zone depth falls
        let step = self.solver.grid.finest_h();
        let e = if self.zones.depth(f.centroid + s * step) < self.zones.depth(f.centroid) { s } else { -s };
        let margin = 3.0 * step;
        let mut to = f.centroid;
        // a plane that runs along the band (a horizontal one in its bottom strip) would carry the
        // dislocation through the MD region: it must leave at 15° or more, else it stays put
        let d0 = self.zones.depth(f.centroid);
        let rate = (d0 - self.zones.depth(f.centroid + e * step)) / step;
        if rate < 0.25 {
            return None;
        }
        let longest = 2.0 * (d0 + margin) / rate;
        while self.zones.depth(to) > -margin {
            to += e * (0.25 * step);
            if (to - f.centroid).length() > longest {
                return None;
            }
        }
        let (lo, hi) = (dd.body.lo, dd.body.hi);
        if to.x <= lo.x || to.x >= hi.x || to.y <= lo.y || to.y >= hi.y {
            return None;
        }
        let (slip, sign, cut) = f.continued(e);
        // Δu = u(x − x_new) − u(x − x_old), both with the cut along −e
        let b_e = sign * dd.set.burgers_a * s.dot(e);
        let medium = dd.set.medium;
        let from = f.centroid;
        if self.instant_passing {
            self.pass_at_once(atoms, &medium, (from, to), e, b_e);
            let dd = self.dd.as_mut()?;
            let id = dd.set.add(to, slip, sign, cut, self.time_ps);
            let d = *dd.set.list.iter().find(|d| d.id == id).expect("just added");
            self.shift_tilde_records(atoms, &d, 1.0);
            self.passed += 1;
            return Some(to);
        }
        self.take_up_jump(atoms, |p| medium.displacement(to, e, b_e, p) - medium.displacement(from, e, b_e, p));
        let id = self.dd.as_mut()?.set.add(to, slip, sign, cut, self.time_ps);
        self.ramping.push((id, self.time_ps));
        self.passed += 1;
        Some(to)
    }

    /// The atoms' and the continuum's side of passing in one step (`coupling.passing =
    /// "at_once"`): every atom, the driven ones too, gets the displacement jump of moving the
    /// core from `from` to `to` (Burgers vector `b_e` `e`, cuts along −e); the material points
    /// give up the old core's infinite-medium field (moved, strained and stressed back by it),
    /// which the continuum carried as an elastic field, and the superposition's fixed boundary
    /// takes note that û there moved with them. The caller then adds the discrete dislocation
    /// and records its ũ as present (`shift_tilde_records`).
    fn pass_at_once(
        &mut self,
        atoms: &mut Atoms,
        medium: &nanoindent_dd::Isotropic,
        (from, to): (Vec2, Vec2),
        e: Vec2,
        b_e: f64,
    ) {
        let old = |p: Vec2| medium.displacement(from, e, b_e, p);
        self.jump_atoms(atoms, |p| medium.displacement(to, e, b_e, p) - old(p), true);
        add_field(&mut self.solver, |x| -old(x), |x| medium.stress(from, e, -b_e, x));
        if let Some(dd) = self.dd.as_mut() {
            dd.superposition.shift_fixed(&self.solver, |x| -old(x));
        }
    }

    /// Returning in one step (`coupling.passing = "at_once"`), the reverse of `pass_at_once`:
    /// every atom gets the jump of moving the core of `d` from `from` (in the continuum) to `to`
    /// (in the atoms) along e; the material points, the fixed boundary's record and the
    /// handshake's ũ bookkeeping take over its field: the points are moved by ũ of `d` plus that
    /// jump (continuous across the ring, as the slipped part of its plane lies ahead of it) and
    /// take the stress and strain of a dislocation at `to`, and its ũ leaves the inner-zone
    /// nodes' and the driven atoms' records. The caller marks it as in the atoms.
    fn return_at_once(
        &mut self,
        atoms: &mut Atoms,
        d: &nanoindent_dd::Dislocation,
        medium: &nanoindent_dd::Isotropic,
        (from, to): (Vec2, Vec2),
        e: Vec2,
        b_e: f64,
    ) {
        let jump = |p: Vec2| medium.displacement(to, e, b_e, p) - medium.displacement(from, e, b_e, p);
        self.jump_atoms(atoms, jump, true);
        self.shift_tilde_records(atoms, d, -1.0);
        let Some(dd) = self.dd.as_ref() else { return };
        let set = &dd.set;
        let taken = |p: Vec2| set.displacement_of(d, p) + jump(p);
        add_field(&mut self.solver, taken, |x| medium.stress(to, e, b_e, x));
        if let Some(crate::continuum::DdModel { set, superposition, .. }) = self.dd.as_mut() {
            superposition.shift_fixed(&self.solver, |x| set.displacement_of(d, x) + jump(x));
        }
    }

    /// Adds `sign` × the ũ of discrete dislocation `d` to the handshake's record of ũ at the last
    /// continuum step (at the inner-zone nodes and the driven and incommunicado atoms): +1 for
    /// one that has just appeared, −1 for one that has just left, so that the handshake does not
    /// take its appearance or disappearance for motion.
    fn shift_tilde_records(&mut self, atoms: &Atoms, d: &nanoindent_dd::Dislocation, sign: f64) {
        let Some(dd) = self.dd.as_ref() else { return };
        let g = &self.solver.grid;
        if self.tilde_inner.len() == self.inner_nodes.len() {
            for (u, &n) in self.tilde_inner.iter_mut().zip(&self.inner_nodes) {
                *u += dd.set.displacement_of(d, g.node_position(n)) * sign;
            }
        }
        if self.tilde_drive.len() == self.outer.len() + self.band.len() {
            for (u, &k) in self.tilde_drive.iter_mut().zip(self.outer.iter().chain(&self.band)) {
                *u += dd.set.displacement_of(d, atoms.x[k] + self.offset) * sign;
            }
        }
    }

    /// True if the line from `x` along `dir` reaches the free surface without meeting the ring
    /// of inner-zone nodes (the continuum's inner boundary).
    fn reaches_the_surface_inside(&self, x: Vec2, dir: Vec2) -> bool {
        let (h, z) = (self.solver.grid.finest_h(), &self.zones);
        let ring = z.outer_a + z.incommunicado_a + z.inner_a;
        let mut ahead = x;
        loop {
            ahead += dir * (0.5 * h);
            if ahead.y >= z.hi.y {
                return true;
            }
            if z.depth(ahead) < ring {
                return false;
            }
        }
    }

    /// Gives every mobile atom the displacement `jump` (a function of the workpiece-frame
    /// position, Å) that moving a dislocation core makes, and queues it at the inner-zone nodes
    /// for the continuum to take up gradually (`pending`). The driven atoms are the fixed ones:
    /// they follow ũ through the continuum step.
    fn take_up_jump(&mut self, atoms: &mut Atoms, jump: impl Fn(Vec2) -> Vec2) {
        // (the continuum takes it up through `pending`)
        self.jump_atoms(atoms, &jump, false);
        if self.pending.len() != self.inner_nodes.len() {
            self.pending = vec![Vec2::ZERO; self.inner_nodes.len()];
        }
        for (&n, p) in self.inner_nodes.iter().zip(self.pending.iter_mut()) {
            *p += jump(self.solver.grid.node_position(n));
        }
    }

    /// Gives the mobile atoms (and the driven ones too if `driven`) the displacement `jump` (a
    /// function of the workpiece-frame position, Å), which is not motion: the positions the
    /// continuum's inner boundary is fed from move with them.
    fn jump_atoms(&mut self, atoms: &mut Atoms, jump: impl Fn(Vec2) -> Vec2, driven: bool) {
        for k in 0..atoms.len() {
            if driven || !atoms.fixed[k] {
                let u = jump(atoms.x[k] + self.offset);
                atoms.x[k] += u;
                for snapshot in self.history.iter_mut() {
                    if let Some(h) = snapshot.get_mut(k) {
                        *h += u;
                    }
                }
            }
        }
    }

    /// Hands the discrete dislocations held at the MD region's border while driven into it back
    /// to the atoms (the reverse of passing): the core moves along its slip plane from the
    /// border to just past the detection band, every mobile atom gets the displacement
    /// difference u(x − x_new) − u(x − x_old) (the cut on the segment between them), the
    /// continuum takes the jump up through `pending` while the dislocation's ũ ramps down over
    /// [`PASS_RAMP_PS`], and the band's triangles that the slip crossed are marked as slipped and
    /// tracked, so that the band does not pass it straight out again.
    pub fn return_held(&mut self, atoms: &mut Atoms) -> Vec<Returned> {
        let due = self.time_ps - self.return_after_ps + 1e-9;
        let ids: Vec<u64> = self.returning.iter().filter(|r| r.1 <= due).map(|r| r.0).collect();
        self.returning.retain(|r| r.1 > due);
        let mut out = Vec::new();
        let Some(band) = self.detection.as_ref() else { return out };
        let r0 = band.r0_a;
        let h = self.solver.grid.finest_h();
        // past the band (1 to 3.5 r0 inside the inner zone) by a spacing and a half
        let target = self.zones.outer_a + self.zones.incommunicado_a + self.zones.inner_a + 5.0 * r0;
        for id in ids {
            let Some(dd) = self.dd.as_mut() else { break };
            let Some(k) = dd.set.list.iter().position(|d| d.id == id && d.state == nanoindent_dd::State::Dd) else {
                continue;
            };
            let d = dd.set.list[k];
            let s = nanoindent_coupling::detection::slip_direction(d.slip);
            let e = if self.zones.depth(d.x + s * h) > self.zones.depth(d.x) { s } else { -s };
            let mut to = d.x;
            let mut ok = true;
            while self.zones.depth(to) < target {
                to += e * (0.25 * h);
                if (to - d.x).length() > 4.0 * (target + 2.0 * h) || to.y > self.zones.hi.y - 3.0 * r0 {
                    ok = false;
                    break;
                }
            }
            // beyond its new core the plane must reach the free surface inside the MD region: a
            // dislocation with a net Burgers vector inside the ring of inner-zone nodes whose cut
            // crossed that ring again (a 0° plane, or one that leaves through the far side)
            // would make the continuum jump by b there — it stays held
            if !ok || !self.reaches_the_surface_inside(to, e) {
                continue;
            }
            // Δu = u(x − x_new) − u(x − x_old): the plane between the two cores slips (the
            // difference does not depend on the cut convention, both cores being on one line)
            let from = d.x;
            let dd = self.dd.as_ref().expect("discrete dislocations");
            let (medium, b_e) = (dd.set.medium, d.sign * dd.set.burgers_a * s.dot(e));
            if self.instant_passing {
                // its slipped part must lie ahead of it, in the MD region (where it came from),
                // for the continuum to carry its field without a jump
                if d.cut * s.dot(e) >= 0.0 {
                    continue;
                }
                self.return_at_once(atoms, &d, &medium, (from, to), e, b_e);
            } else {
                self.take_up_jump(atoms, |p| medium.displacement(to, e, b_e, p) - medium.displacement(from, e, b_e, p));
                self.leaving.push((d, self.time_ps));
            }
            let dd = self.dd.as_mut().expect("discrete dislocations");
            let m = &mut dd.set.list[k];
            m.state = nanoindent_dd::State::Md;
            m.x = to;
            self.returned += 1;
            // the band's triangles on its plane have slipped: they keep that slip, and the
            // dislocation is tracked as one the band knows
            let band = self.detection.as_mut().expect("a band");
            let spacing = band.plane_spacing();
            let mut found: Option<Detection> = None;
            for mut f in band.detect(&atoms.x) {
                let c = f.centroid + self.offset;
                // (the planes next to it too: the core's sudden arrival strains them as well)
                if f.slip != d.slip || (c - to).dot(s.perp()).abs() > 1.5 * spacing {
                    continue;
                }
                band.accept(&f);
                f.centroid = c;
                // the one on its own plane and nearest to its core
                let score = |x: Vec2| 100.0 * (x - to).dot(s.perp()).abs() + (x - to).length();
                if found.is_none_or(|g| score(g.centroid) > score(c)) {
                    found = Some(f);
                }
            }
            if let Some(f) = found {
                self.tracks.push((f.slip, f.sense, f.centroid));
            }
            out.push(Returned { id, from, to, found });
        }
        out
    }

    /// Checks the detection band at atom positions `x` (MD frame): the dislocations found since
    /// the last check, with their cores in the workpiece frame. Each slipped triangle then keeps
    /// its slip, and a triangle slipped next to the last one of a known dislocation (the same
    /// slip, within three spacings of it along its plane) is that dislocation gliding on through
    /// the strip, not a new one.
    fn find_in_band(&mut self, x: &[Vec2]) -> Vec<Detection> {
        let (zones, offset, h) = (self.zones, self.offset, self.solver.grid.finest_h());
        let Some(band) = self.detection.as_mut() else { return Vec::new() };
        let (r0, d) = (band.r0_a, band.plane_spacing());
        let found = band.detect(x);
        // each one's core, before the slips are accepted (the triangle that reports a
        // dislocation lies a few Å behind its core)
        let cores: Vec<Vec2> = found
            .iter()
            .map(|f| {
                let (s, c) = (nanoindent_coupling::detection::slip_direction(f.slip), f.centroid + offset);
                let outward = if zones.depth(c + s * h) < zones.depth(c) { s } else { -s };
                band.core_position(x, f, outward)
            })
            .collect();
        let mut new = Vec::new();
        for (mut f, core) in found.into_iter().zip(cores) {
            band.accept(&f);
            f.centroid = core + offset;
            let m = nanoindent_coupling::detection::slip_direction(f.slip).perp();
            let known = self.tracks.iter_mut().find(|(slip, sense, at)| {
                let r = f.centroid - *at;
                *slip == f.slip && *sense == f.sense && r.dot(m).abs() < 0.5 * d && r.length() < 3.0 * r0
            });
            match known {
                Some(track) => track.2 = f.centroid,
                None => {
                    self.tracks.push((f.slip, f.sense, f.centroid));
                    new.push(f);
                }
            }
        }
        self.detected += new.len();
        new
    }

    /// Temperatures of the free atoms of the atomistic core and inner zone (all mobile atoms
    /// but the incommunicado ones) and of the incommunicado atoms, K (2 degrees of freedom per
    /// atom, as `temperature`).
    pub fn zone_temperatures(&self, atoms: &Atoms) -> (f64, f64) {
        let t_of = |sum: f64, n: usize| {
            if n == 0 { 0.0 } else { atoms.mass_amu * MVV_TO_EV * sum / (2.0 * n as f64 * BOLTZMANN_EV_PER_K) }
        };
        let band_sum: f64 = self.band.iter().map(|&k| atoms.v[k].length_squared()).sum();
        let mobile_sum: f64 = (0..atoms.len()).filter(|&k| !atoms.fixed[k]).map(|k| atoms.v[k].length_squared()).sum();
        let core_n = atoms.mobile_count() - self.band.len();
        (t_of(mobile_sum - band_sum, core_n), t_of(band_sum, self.band.len()))
    }
}

/// Flags node `n` and the nodes next to it on its level in `flags` (one per node).
fn flag_with_neighbours(grid: &nanoindent_gimp::Grid, n: usize, flags: &mut [bool]) {
    let (k, i, j) = grid.locate(n);
    let lev = &grid.levels[k];
    for dj in -1..=1 {
        for di in -1..=1 {
            if let Some(local) = lev.shape.index(i as i64 + di, j as i64 + dj) {
                flags[lev.offset + local] = true;
            }
        }
    }
}

/// Adds an elastic field to the material points of `solver`: each point is moved by
/// `displacement` (Å) at its position and takes `stress` there (eV/Å²) and the strain of it (the
/// deformation gradient takes the strain, a small rotation is left out). With a shared
/// continuum every process adds it to every point ([`Solver::edit_points`]).
pub fn add_field(
    solver: &mut Solver,
    displacement: impl Fn(Vec2) -> Vec2,
    stress: impl Fn(Vec2) -> nanoindent_core::Sym2,
) {
    let mat = solver.material;
    solver.edit_points(|p| {
        for k in 0..p.len() {
            let x = p.x[k];
            let sigma = stress(x);
            let eps = mat.strain_of(sigma);
            p.x[k] += displacement(x);
            p.stress[k] += sigma;
            p.strain[k] += eps;
            p.def_grad[k] += eps.to_mat2();
            p.area[k] = p.def_grad[k].determinant() * p.area0[k];
        }
    });
}

/// What the fit of the inner zone's nodes reads.
struct FitInputs<'a> {
    /// The continuum's grid.
    grid: &'a Grid,
    /// Position of the MD frame's origin in the workpiece frame, Å.
    offset: Vec2,
    /// The fit atoms, and their masses (amu) and mean velocities over the last continuum step
    /// (Å/ps; per atom of the MD model).
    atoms: &'a [usize],
    masses: &'a [f64],
    velocities: &'a [Vec2],
    /// The inner zone's nodes.
    inner_nodes: &'a [usize],
    /// The radius of the neighbour average (Å), if the velocities are averaged.
    averaging: Option<f64>,
    /// This process's rank and the number of processes.
    rank_and_size: (usize, usize),
}

/// The fit of the inner zone's nodes to the fit atoms' velocities: its working space, and its
/// cut among the processes.
#[derive(Default)]
struct InnerFit {
    /// The neighbour search of the velocity average, kept between continuum steps.
    averager: VelocityAverager,
    /// Per fit atom: position in the workpiece frame (Å), grid functions, velocity (Å/ps).
    x: Vec<Vec2>,
    weights: Vec<HatWeights>,
    v: Vec<Vec2>,
    /// The fit atoms this process fits from.
    some: Vec<usize>,
    /// Per node: whether this process fits it (made with `bounds`), and the fitted
    /// velocities (Å/ps).
    wanted: Vec<bool>,
    node_v: Vec<Vec2>,
    /// Working space of `fit_nodes`.
    scratch: Vec<usize>,
    /// With several processes: rank r fits the inner nodes `bounds[r]..bounds[r + 1]`
    /// (indices into `inner_nodes`, cut where the atoms that reach them are evened out; made at
    /// the first fit).
    bounds: Vec<usize>,
    /// The heights of this process's lowest and highest fitted node, Å (all heights with one
    /// process, or where the grid wraps in y; made with `bounds`).
    heights: (f64, f64),
}

impl InnerFit {
    /// The fitted velocities of this process's inner nodes into `node_v` (Å/ps; the others of
    /// its nodes at rest): [`fit_nodes`] of the fit atoms' mean velocities, averaged over
    /// neighbours if on (`atoms`: the MD model's). With several processes each fits a range of
    /// the nodes from the atoms that reach them alone (so it averages those alone), and
    /// [`Coupling::set_inner_nodes`] hands the values round: the same bits as one process.
    fn velocities(&mut self, inp: &FitInputs, atoms: &Atoms) {
        let (g, offset) = (inp.grid, inp.offset);
        self.x.clear();
        self.x.extend(inp.atoms.iter().map(|&k| atoms.x[k] + offset));
        let (rank, size) = inp.rank_and_size;
        let new_cut = self.bounds.len() != size + 1;
        // the grid functions of the atoms that may reach this process's nodes: those within
        // two cells of their level from the nodes' heights (a cell's hats, a transitional
        // node's share given to its coarser neighbours, reach no farther)
        let (low, high) = if new_cut { (f64::MIN, f64::MAX) } else { self.heights };
        let may_reach = |x: Vec2| {
            let h = g.levels[g.level_at(x)].shape.h;
            x.y > low - 2.0 * h && x.y < high + 2.0 * h
        };
        self.weights.resize(self.x.len(), HatWeights::default());
        self.weights
            .par_iter_mut()
            .zip(self.x.par_iter())
            .with_min_len(256)
            .for_each(|(w, &x)| if may_reach(x) { g.hat_weights_into(x, w) } else { w.1 = 0 });
        if new_cut {
            // (the cut from the atoms that reach each node, the same on every process)
            let mut reached = vec![0u64; g.node_count()];
            for (w, count) in &self.weights {
                for &(n, w) in &w[..*count] {
                    reached[n] += u64::from(w > 0.0);
                }
            }
            let work: Vec<u64> = inp.inner_nodes.iter().map(|&n| reached[n]).collect();
            self.bounds = nanoindent_core::partition::balanced_cut(&work, size, |_| 0);
            let mine = &inp.inner_nodes[self.bounds[rank]..self.bounds[rank + 1]];
            let heights = mine.iter().map(|&n| g.node_position(n).y);
            self.heights = if mine.is_empty() {
                (f64::MAX, f64::MIN)
            } else if size == 1 || g.levels[0].shape.periodic[1] {
                (f64::MIN, f64::MAX)
            } else {
                (heights.clone().fold(f64::MAX, f64::min), heights.fold(f64::MIN, f64::max))
            };
            self.wanted.clear();
            self.wanted.resize(g.node_count(), false);
            for &n in mine {
                self.wanted[n] = true;
            }
        }
        let mine = self.bounds[rank]..self.bounds[rank + 1];
        let wanted = &self.wanted;
        let reaches = |(w, count): &HatWeights| w[..*count].iter().any(|&(n, w)| w > 0.0 && wanted[n]);
        self.some.clear();
        self.some.extend((0..inp.atoms.len()).filter(|&a| reaches(&self.weights[a])));
        self.v.resize(inp.atoms.len(), Vec2::ZERO);
        if let Some(radius) = inp.averaging {
            let avg = self.averager.average_some(&atoms.x, inp.velocities, inp.atoms, radius, &self.some);
            for (&a, &u) in self.some.iter().zip(avg) {
                self.v[a] = u;
            }
        } else {
            for &a in &self.some {
                self.v[a] = inp.velocities[inp.atoms[a]];
            }
        }
        let (x, v, m, w) = (&self.x, &self.v, inp.masses, &self.weights);
        let fitted = self.some.iter().map(|&a| (x[a], v[a], m[a], &w[a]));
        let nodes = fit_nodes(g, fitted, |n| wanted[n], &mut self.scratch);
        self.node_v.resize(g.node_count(), Vec2::ZERO);
        for &n in &inp.inner_nodes[mine] {
            self.node_v[n] = Vec2::ZERO;
        }
        for &(n, u) in &nodes {
            self.node_v[n] = u;
        }
    }
}

/// The continuum's velocity from grid-function weights with the node velocities `v_old` at the
/// start of the current continuum step and with `v_new` at its end, Å/ps (`drive` interpolates
/// between the two).
fn grid_velocity_ends(v_old: &[Vec2], v_new: &[Vec2], (weights, count): &HatWeights) -> [Vec2; 2] {
    weights[..*count].iter().fold([Vec2::ZERO; 2], |[a, b], &(n, w)| [a + v_old[n] * w, b + v_new[n] * w])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::indent::step;
    use nanoindent_md::contact::ForceContact;

    /// A small coupled model: 20 nm × 12 nm, MD region 8 nm × 6 nm, two grid levels, the atoms
    /// relaxed tightly (so that what moves afterwards is the coupling's doing).
    fn small(extra: &str) -> MdModel {
        small_relaxed_to(extra, 1e-9)
    }

    /// `small`, relaxed until no force exceeds `tolerance` (eV/Å).
    fn small_relaxed_to(extra: &str, tolerance: f64) -> MdModel {
        let text = format!(
            "method = \"coupled\"\n[workpiece]\nwidth_nm = 20.0\nheight_nm = 12.0\n[md]\nregion_width_nm = 8.0\nregion_height_nm = 6.0\n[gimp]\nlevels = 2\n[relax]\nforce_tolerance_eV_per_A = {tolerance:e}\nmax_iterations = 1000000\n{extra}"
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

    /// The inner nodes' velocities fitted from thermal atom velocities on a small model, by the
    /// process of `comm` (none: one process), and the number of fit atoms that process averaged.
    fn inner_fit(comm: Option<std::sync::Arc<dyn nanoindent_core::comm::Comm>>) -> (Vec<Vec2>, usize) {
        let mut model = small_relaxed_to("[run]\nduration_ps = 1.0\n", 1.0);
        let mut rng = Stream::new(5, 0);
        for v in model.sys.atoms.v.iter_mut() {
            *v = Vec2::from(rng.normal_pair()) * 0.5;
        }
        let c = model.coupling.as_mut().unwrap();
        c.step_v.clone_from(&model.sys.atoms.v);
        c.comm = comm;
        // (the first fit cuts the nodes among the processes, the second one uses the cut)
        c.weigh_and_fit(&model.sys.atoms, &AtomScope::ALL);
        for &n in &c.inner_nodes {
            c.solver.grid.fixed_velocity[n] = Vec2::splat(f64::NAN);
        }
        c.weigh_and_fit(&model.sys.atoms, &AtomScope::ALL);
        (c.inner_nodes.iter().map(|&n| c.solver.grid.fixed_velocity[n]).collect(), c.fit.some.len())
    }

    /// The atoms' positions and velocities of the small model at thermal velocities after 30
    /// steps, run by the process of `comm` (none: one process) with partial steps and a shared
    /// continuum. With `unflag`, before the third continuum step every fifth flagged node loses
    /// its flag and, off its owner, its velocity at the step's start (as if no driven atom had
    /// read it so far); whether that step found nodes the driven atoms read unflagged is checked
    /// against `unflag`.
    fn shared_run(comm: Option<std::sync::Arc<dyn nanoindent_core::comm::Comm>>, unflag: bool) -> [Vec<Vec2>; 2] {
        let mut model = small_relaxed_to("[run]\nduration_ps = 1.0\n", 1.0);
        let mut rng = Stream::new(9, 0);
        for v in model.sys.atoms.v.iter_mut() {
            *v = Vec2::from(rng.normal_pair()) * 2.0;
        }
        let mut contact = ForceContact::new(model.sys.atoms.len());
        if let Some(comm) = &comm {
            model.sys.forces.comm = Some(comm.clone());
            model.sys.partial = true;
            contact.log_loads = true;
            assert!(model.coupling.as_mut().unwrap().share_continuum(comm.clone()), "a shared continuum");
        }
        let substeps = model.coupling.as_ref().unwrap().substeps as u64;
        for _ in 0..30 {
            if unflag && model.sys.step == 2 * substeps {
                let c = model.coupling.as_mut().unwrap();
                let (rank, share) = (c.comm.as_ref().map_or(0, |c| c.rank()), c.solver.share.as_mut().unwrap());
                let dropped: Vec<usize> =
                    (0..share.read_nodes().len()).filter(|&n| share.read_nodes()[n] && n % 5 == 0).collect();
                for &n in &dropped {
                    share.read_nodes_mut()[n] = false;
                    if share.owner_of(n).is_some_and(|q| q != rank) {
                        c.v_new[n] = Vec2::splat(f64::NAN);
                    }
                }
            }
            step(&mut model, &mut contact).unwrap();
            if model.sys.step == 2 * substeps + 1 {
                let c = model.coupling.as_ref().unwrap();
                assert_eq!(
                    c.drive_unflagged_counts.iter().sum::<usize>() > 0,
                    unflag,
                    "{:?}",
                    c.drive_unflagged_counts
                );
            }
        }
        model.sys.synchronize_all(&mut [contact.forces_mut()]);
        [model.sys.atoms.x, model.sys.atoms.v]
    }

    #[test]
    fn processes_whose_driven_atoms_read_unflagged_nodes_give_the_bits_of_one() {
        // each process weighs its own driven atoms; nodes they read that the flags do not name
        // are flagged on all and their velocities fetched from their owners
        let serial = shared_run(None, false);
        let bits =
            |a: &[Vec<Vec2>; 2]| a.iter().flatten().flat_map(|p| p.to_array().map(f64::to_bits)).collect::<Vec<_>>();
        for size in [2, 3] {
            for unflag in [false, true] {
                let results: Vec<[Vec<Vec2>; 2]> = std::thread::scope(|s| {
                    let members: Vec<_> = nanoindent_core::comm::ThreadGroup::new(size)
                        .into_iter()
                        .map(|g| s.spawn(move || shared_run(Some(std::sync::Arc::new(g)), unflag)))
                        .collect();
                    members.into_iter().map(|m| m.join().unwrap()).collect()
                });
                for (rank, r) in results.iter().enumerate() {
                    assert!(bits(r) == bits(&serial), "{size} processes (unflag {unflag}), rank {rank}: other bits");
                }
            }
        }
    }

    #[test]
    fn atoms_kept_only_after_a_continuum_step_are_driven_as_if_kept_at_it() {
        // a process weighs only the driven atoms it keeps at a continuum step; one that it keeps
        // from a later list rebuild on gets the grid functions of the step's start in `drive`
        let run = |at_step: &dyn Fn(usize) -> bool| {
            let mut model = small_relaxed_to("[run]\nduration_ps = 1.0\n", 1.0);
            let mut rng = Stream::new(9, 0);
            for v in model.sys.atoms.v.iter_mut() {
                *v = Vec2::from(rng.normal_pair()) * 0.5;
            }
            let n = model.sys.atoms.len();
            let kept: Vec<bool> = (0..n).map(at_step).collect();
            let c = model.coupling.as_mut().unwrap();
            c.continuum_step(&model.sys.atoms, &AtomScope::from_masks(kept.clone(), kept));
            let unweighed = c.drive_weights.iter().filter(|w| w.1 == 0).count();
            // (then every atom is kept)
            c.drive(&mut model.sys.atoms, &AtomScope::ALL, 0.3, model.sys.dt_ps, 1);
            // (the grid moves where the driven atoms read it)
            let moving = |&(n, _): &(usize, f64)| c.v_new[n] != Vec2::ZERO;
            assert!(c.drive_weights.iter().any(|(w, count)| w[..*count].iter().any(moving)), "a grid at rest");
            (model.sys.atoms.x, model.sys.atoms.v, unweighed, c.drive_weights.len())
        };
        let (x, v, none, _) = run(&|_| true);
        let (x2, v2, unweighed, driven) = run(&|i| i % 3 != 0);
        assert_eq!(none, 0);
        assert!(unweighed > driven / 4, "{unweighed} of {driven} driven atoms left to the drive");
        let bits = |a: &[Vec2]| a.iter().flat_map(|p| p.to_array().map(f64::to_bits)).collect::<Vec<_>>();
        assert!(bits(&x) == bits(&x2) && bits(&v) == bits(&v2), "other bits");
    }

    #[test]
    fn processes_that_split_the_inner_zone_fit_give_the_bits_of_one() {
        let (serial, all) = inner_fit(None);
        assert!(serial.iter().filter(|v| v.length() > 1e-3).count() > serial.len() / 2, "a fit of noise");
        for size in [2, 3] {
            let results: Vec<(Vec<Vec2>, usize)> = std::thread::scope(|s| {
                let members: Vec<_> = nanoindent_core::comm::ThreadGroup::new(size)
                    .into_iter()
                    .map(|g| s.spawn(move || inner_fit(Some(std::sync::Arc::new(g)))))
                    .collect();
                members.into_iter().map(|m| m.join().unwrap()).collect()
            });
            for (rank, (fit, averaged)) in results.iter().enumerate() {
                let same = fit
                    .iter()
                    .zip(&serial)
                    .all(|(a, b)| a.to_array().map(f64::to_bits) == b.to_array().map(f64::to_bits));
                assert!(same, "{size} processes, rank {rank}: other bits");
                // each averaged the atoms near its own nodes alone
                assert!(*averaged < all * 3 / (size + 1), "{size} processes, rank {rank}: {averaged} of {all} atoms");
            }
        }
    }

    #[test]
    fn a_uniform_translation_passes_the_handshake_without_spurious_forces() {
        // Galilean invariance: the same model translating at v0 differs from it at rest by v0
        // alone (the residual forces of the relaxation act alike in both)
        let run = |v0: Vec2| {
            let mut model = small_relaxed_to("[run]\nduration_ps = 1.0\n", TOLERANCE);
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
        const TOLERANCE: f64 = 1e-12;
        let v0 = Vec2::new(0.3, -0.2);
        let (rest, moving) = (run(Vec2::ZERO), run(v0));
        let worst = |a: &[Vec2], b: &[Vec2]| a.iter().zip(b).map(|(p, q)| (*q - *p - v0).length()).fold(0.0, f64::max);
        let (atoms, points) = (worst(&rest.0, &moving.0), worst(&rest.1, &moving.1));
        // (what is left is the relaxation's residual forces meeting the points' cell crossings:
        // 5.6e-12 Å/ps relaxed to 1e-12 eV/Å, about 1e-9 relaxed to 1e-9 eV/Å)
        assert!(atoms < 1e-10 && points < 1e-10, "atoms off by {atoms:e}, points by {points:e} Å/ps");
    }

    /// A longitudinal pulse (velocity the derivative of a Gaussian of 1/e half-width `width_a`
    /// in y, so that it carries no momentum) launched in the atomistic core at 0 K: the fraction
    /// of its energy still in the MD region 1.6 to 2.1 ps later (both halves have left by then,
    /// and what the continuum's fixed bottom reflects is not yet back), taken as twice the mean
    /// kinetic energy of the mobile atoms over that time (kinetic and potential energy are
    /// equal in a travelling wave) over the initial kinetic energy.
    fn pulse_left_behind(width_a: f64) -> f64 {
        let mut model = small("[run]\nduration_ps = 10.0\n");
        let ke0 = launch_pulse(&mut model, width_a);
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

    /// Gives the mobile atoms of `model` the velocities of a longitudinal pulse of 1/e
    /// half-width `width_a` centred in the atomistic core; returns their kinetic energy, eV.
    fn launch_pulse(model: &mut MdModel, width_a: f64) -> f64 {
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
        nanoindent_md::integrate::kinetic_energy(&model.sys.atoms)
    }

    #[test]
    fn a_short_wave_pulse_does_not_heat_the_md_region() {
        // half-width 1.5 Å: wavelengths of 2-3 r0, which the continuum cannot carry away; what
        // the handshake reflects must die out, not grow: over 20 ps (10,000 MD steps) the
        // kinetic energy of the MD region stays below what the pulse brought in and ends well
        // below it
        let mut model = small("[run]\nduration_ps = 20.0\n");
        let ke0 = launch_pulse(&mut model, 1.5);
        let mut contact = ForceContact::new(model.sys.atoms.len());
        let (mut peak, mut last) = (0.0f64, 0.0);
        for k in 0..10_000 {
            step(&mut model, &mut contact).unwrap();
            let ke = nanoindent_md::integrate::kinetic_energy(&model.sys.atoms) / ke0;
            if k >= 500 {
                peak = peak.max(ke);
            }
            if k >= 9_000 {
                last += ke / 1000.0;
            }
        }
        println!(
            "short pulse: kinetic energy after 1 ps at most {peak:.3}, over the last 2 ps {last:.3} of the initial"
        );
        assert!(peak < 1.0 && last < 0.05, "peak {peak}, last {last}");
    }

    /// Temperature of the MD region over the last 5 ps of a 50 ps run at rest from 300 K, K,
    /// and the largest kinetic energy of the continuum over the run, eV.
    fn at_rest_at_300_k(extra: &str) -> (f64, f64) {
        let mut model = small(&format!(
            "[run]\nduration_ps = 50.0\n[temperature]\ninitial_K = 300.0\nequilibrate_ps = 2.0\n{extra}"
        ));
        let mut contact = ForceContact::new(model.sys.atoms.len());
        let (mut t_end, mut ke_max) = (0.0, 0.0f64);
        for k in 0..25_000 {
            step(&mut model, &mut contact).unwrap();
            if k >= 22_500 {
                t_end += nanoindent_md::integrate::temperature(&model.sys.atoms) / 2500.0;
            }
            if k % 50 == 0 {
                ke_max = ke_max.max(model.coupling.as_ref().unwrap().solver.points.kinetic_energy());
            }
        }
        (t_end, ke_max)
    }

    #[test]
    fn a_coupled_model_at_300_k_stays_at_300_k_for_50_ps() {
        let (t, ke) = at_rest_at_300_k("");
        println!("300 K at rest: {t:.1} K over 45-50 ps, continuum kinetic energy at most {ke:.2} eV");
        // the continuum takes up heat from the atoms (the band's bath keeps them at 300 K) at
        // about 0.3 eV/ps, as long-wave noise; without its viscosity the grid-scale part piles
        // up too: 344 K and 53 eV at 50 ps, and growing until the run breaks down
        assert!((t - 300.0).abs() < 30.0 && ke < 20.0, "{t} K, {ke} eV");
    }

    /// The rise of the top row of a 20 nm × 12 nm coupled model (`small`'s geometry) at 300 K
    /// over its relaxed 0 K height (mean over 20 ps after 10 ps of equilibration), Å, and the
    /// rise a free thermal strain of the workpiece predicts (0 without the continuum's thermal
    /// stress).
    fn thermal_rise(thermal_expansion: bool) -> (f64, f64) {
        let text = format!(
            "method = \"coupled\"\n[workpiece]\nwidth_nm = 20.0\nheight_nm = 12.0\n[md]\nregion_width_nm = 8.0\nregion_height_nm = 6.0\n[gimp]\nlevels = 2\n[coupling]\ncontinuum_thermal_expansion = {thermal_expansion}\n[temperature]\ninitial_K = 300.0\nequilibrate_ps = 10.0\n[run]\nduration_ps = 20.0\n"
        );
        let cfg = Config::parse("test", &text, &[]).unwrap();
        let (mut model, _) = build(&cfg).unwrap();
        let relaxed = model.prepare(&cfg).unwrap();
        let mut contact = ForceContact::new(model.sys.atoms.len());
        let mut sum = 0.0;
        let frames = 10_000;
        for _ in 0..frames {
            step(&mut model, &mut contact).unwrap();
            sum += model.top_row_heights().0;
        }
        (sum / frames as f64 - relaxed, free_thermal_rise(&model, &cfg))
    }

    /// The rise of the top of `model`'s workpiece that a free thermal strain at its continuum's
    /// thermal stress predicts, Å: the periodic sides hold the width, the top is free, so
    /// ε_yy = ε_th (1 + C12/C11) over the workpiece's height.
    fn free_thermal_rise(model: &MdModel, cfg: &Config) -> f64 {
        let s = model.coupling.as_ref().unwrap().solver.thermal_stress();
        let lat = &model.lattice;
        let strain = nanoindent_md::thermal_stress::free_thermal_strain(s, lat);
        let height = cfg.workpiece.height_nm * nanoindent_core::units::NM_TO_A;
        strain * (1.0 + lat.c12 / lat.c11) * height
    }

    #[test]
    fn with_the_thermal_stress_the_continuum_expands_with_the_hot_atoms() {
        let (rise, free) = thermal_rise(true);
        let (rise_cold, _) = thermal_rise(false);
        println!(
            "top row at 300 K over its 0 K height: {rise:.3} Å with the continuum's thermal expansion, \
             {rise_cold:.3} Å without; a free thermal strain gives {free:.3} Å"
        );
        // the workpiece rises as a hot crystal free to expand would; a continuum of the 0 K
        // lattice holds it lower (measured 0.56, 0.25 and 0.62 Å)
        assert!((rise - free).abs() < 0.15 * free, "{rise} Å against {free} Å");
        assert!(rise_cold < 0.7 * free, "without: {rise_cold} Å against {free} Å");
    }

    /// The paper-size coupled model of `scenarios/fig14_wedge_T300K.toml` at 300 K with the tip
    /// kept clear and `sets` on top: the rise of its top row over its relaxed 0 K height at the
    /// end of a 30 ps equilibration and as the mean over 15–20 ps after it, Å, and the rise a free
    /// thermal strain of the periodic-sided workpiece predicts.
    fn paper_size_rise(sets: &[&str]) -> (f64, f64, f64) {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/fig14_wedge_T300K.toml");
        let text = std::fs::read_to_string(path).unwrap();
        let mut all = vec![
            "indenter.stages=[{velocity_m_per_s=1.0,to_depth_nm=0.0}]".to_string(),
            "temperature.equilibrate_ps=30.0".to_string(),
        ];
        all.extend(sets.iter().map(|s| s.to_string()));
        let cfg = Config::parse(path, &text, &all).unwrap();
        let (mut model, _) = build(&cfg).unwrap();
        let relaxed = model.prepare(&cfg).unwrap();
        let start = model.top_row_heights().0 - relaxed;
        let mut contact = ForceContact::new(model.sys.atoms.len());
        let mut sum = 0.0;
        for k in 0..10_000 {
            step(&mut model, &mut contact).unwrap();
            if k >= 7_500 {
                sum += model.top_row_heights().0;
            }
        }
        (start, sum / 2_500.0 - relaxed, free_thermal_rise(&model, &cfg))
    }

    #[test]
    fn at_300_k_the_paper_size_model_keeps_its_thermal_expansion_with_smoothed_point_paths() {
        // with the paper's six-neighbour average and an incommunicado zone of 4 cutoffs, the
        // thermal noise of the inner zone's velocities moves the material points, and points
        // moved by noise press the continuum under the MD region together: the top sinks by most
        // of its thermal expansion within 20 ps of the end of the equilibration (measured: 2.67 Å
        // after it, 0.76 Å 15-20 ps later, of a free rise of 2.99 Å). Points moving with their
        // grid velocity averaged over 0.5 ps (the default at a finite temperature) hold it up
        // (3.15 and 3.13 Å)
        let paper = ["coupling.averaging_radius_A=2.94", "coupling.incommunicado_width_A=22.0"];
        let (start, held, free) = paper_size_rise(&paper);
        let (start_raw, held_raw, _) = paper_size_rise(&[paper[0], paper[1], "coupling.point_path_smoothing_ps=0.0"]);
        println!(
            "top row over its 0 K height (free thermal rise {free:.2} Å), the paper's averaging and zone: with \
             smoothed point paths {start:.2} Å after the equilibration, {held:.2} Å 15-20 ps later; without \
             {start_raw:.2} Å, {held_raw:.2} Å"
        );
        assert!(held > 0.8 * free && held < 1.2 * free, "smoothed point paths: {held} Å of {free} Å");
        assert!(held_raw < 0.5 * free, "unsmoothed point paths: {held_raw} Å of {free} Å");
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

#[cfg(test)]
mod passing_tests {
    use super::*;
    use nanoindent_core::Sym2;
    use nanoindent_coupling::detection::slip_direction;

    /// The configuration of `three_scale_model`.
    const THREE_SCALE: &str = "method = \"coupled\"\n[workpiece]\nwidth_nm = 40.0\nheight_nm = 25.0\nsides = \"free\"\n[md]\nregion_width_nm = 13.3\nregion_height_nm = 10.0\n[gimp]\nlevels = 3\n[dislocations]\n[run]\nduration_ps = 1.0\n";

    /// A relaxed 40 nm × 25 nm model with free sides, an MD region of 13.3 nm × 10 nm (wide enough
    /// for a band inside its zones), and discrete dislocations on (no sources).
    fn three_scale_model() -> MdModel {
        let cfg = Config::parse("test", THREE_SCALE, &[]).unwrap();
        let (mut model, _) = build(&cfg).unwrap();
        model.prepare(&cfg).unwrap();
        model
    }

    #[test]
    fn a_dislocation_at_the_band_is_passed_into_the_continuum_once() {
        let mut model = three_scale_model();
        let c = model.coupling.as_mut().unwrap();
        // an edge dislocation on the 60° system that has glided down-left from the surface to just
        // past the band's left strip: the cut (its slipped plane) runs from the core up to the
        // surface through the band
        let (s, r0) = (slip_direction(1), model.lattice.r0_a);
        let e = -s;
        let band_depth = c.zones.outer_a + c.zones.incommunicado_a + c.zones.inner_a + 1.75 * r0;
        let mid_y = 0.5 * (c.zones.lo.y + (c.zones.hi.y - 10.0 * r0));
        // on the band's middle line at mid-height, then 3 Å further out along the plane,
        // half a plane spacing off a lattice row
        let on_band = Vec2::new(c.zones.lo.x + band_depth, mid_y);
        let core = on_band + e * (3.0 / e.x.abs()) + s.perp() * (0.25 * 3f64.sqrt() * r0);
        let medium = c.dd.as_ref().unwrap().set.medium;
        let b_e = r0 * s.dot(e); // b = +r0 s
        let atoms = &mut model.sys.atoms;
        for k in 0..atoms.len() {
            let p = atoms.x[k] + c.offset;
            atoms.x[k] += medium.displacement(core, e, b_e, p);
        }
        let events = c.check_and_pass(atoms);
        assert_eq!(events.len(), 1, "{events:?}");
        let (found, to) = events[0];
        assert_eq!(found.slip, 1, "{found:?}");
        let to = to.expect("passed into the continuum");
        // on the same slip plane, out of the MD region
        let r = to - found.centroid;
        assert!(r.perp_dot(s).abs() < 1e-9 * r.length() && r.dot(e) > 0.0, "{r}");
        assert!(c.zones.depth(to) < 0.0, "new core at zone depth {}", c.zones.depth(to));
        // a discrete dislocation with the Burgers vector of the one inserted
        let set = &c.dd.as_ref().unwrap().set;
        assert_eq!(set.list.len(), 1);
        let d = &set.list[0];
        assert!((slip_direction(d.slip) * d.sign - s).length() < 1e-12, "{d:?}");
        assert_eq!(d.cut, if s.dot(e) > 0.0 { 1.0 } else { -1.0 });
        // and the atoms no longer hold it: the band finds nothing more
        assert!(c.check_and_pass(&mut model.sys.atoms).is_empty());
        assert_eq!(c.passed, 1);
    }

    /// A core on the 60° system at mid-height of `model`'s MD region, `inside_a` in x inside the
    /// inner edge of the band's left strip (negative: into the strip), on the mid-line between
    /// two rows of atoms (workpiece frame, Å).
    fn core_in_left_strip(model: &MdModel, inside_a: f64) -> Vec2 {
        let (s, m) = (slip_direction(1), slip_direction(1).perp());
        let (c, r0) = (model.coupling.as_ref().unwrap(), model.lattice.r0_a);
        let ring = c.zones.outer_a + c.zones.incommunicado_a + c.zones.inner_a;
        let near = Vec2::new(c.zones.lo.x + ring + 3.5 * r0 + inside_a, 0.5 * (c.zones.lo.y + c.zones.hi.y));
        let a = &model.sys.atoms;
        let row = (0..a.len())
            .map(|k| a.x[k] + c.offset)
            .min_by(|p, q| (*p - near).length().total_cmp(&(*q - near).length()))
            .unwrap()
            .dot(m);
        let mid = row + 0.5 * 0.75f64.sqrt() * r0;
        m * mid + s * ((near.x - m.x * mid) / s.x)
    }

    #[test]
    fn after_passing_the_old_site_is_crystal_again() {
        let mut model = three_scale_model();
        let r0 = model.lattice.r0_a;
        let c = model.coupling.as_mut().unwrap();
        let offset = c.offset;
        // an edge dislocation on the 60° system gliding down-left out of the MD region, caught
        // soon after it enters the band's left strip from inside (the band first reports it with
        // its core about 8 Å along the plane past the strip's inner edge, 4 Å in x): its core on
        // the mid-line between two rows of atoms
        let (s, e) = (slip_direction(1), -slip_direction(1));
        let core = core_in_left_strip(&model, -4.0);
        let c = model.coupling.as_mut().unwrap();
        let medium = c.dd.as_ref().unwrap().set.medium;
        let b_e = r0 * s.dot(e);
        let energies = |sys: &mut nanoindent_md::MdSystem| {
            sys.options = nanoindent_md::ForceOptions { per_atom_energy: true, per_atom_virial: true };
            sys.compute_forces();
            sys.atoms.energy.clone()
        };
        // the mean virial stress of the mobile atoms farther than 4 r0 from both cores, and the
        // largest change of one atom's stress there, eV/Å² per layer
        let area = model.lattice.lattice().area_per_atom();
        let stress_far = |sys: &nanoindent_md::MdSystem, cores: &[Vec2]| -> Vec<(usize, [f64; 3])> {
            let a = &sys.atoms;
            (0..a.len())
                .filter(|&k| !a.fixed[k] && cores.iter().all(|c| ((a.x[k] + offset) - *c).length() > 4.0 * r0))
                .map(|k| (k, [a.virial[k].xx / area, a.virial[k].yy / area, a.virial[k].xy / area]))
                .collect()
        };
        let crystal = energies(&mut model.sys);
        for k in 0..model.sys.atoms.len() {
            let p = model.sys.atoms.x[k] + offset;
            model.sys.atoms.x[k] += medium.displacement(core, e, b_e, p);
        }
        let with_core = energies(&mut model.sys);
        let sigma_before = stress_far(&model.sys, &[core]);
        let c = model.coupling.as_mut().unwrap();
        let events = c.check_and_pass(&mut model.sys.atoms);
        assert_eq!(events.len(), 1, "{events:?}");
        assert!(events[0].1.is_some(), "passed");
        let after = energies(&mut model.sys);
        let new_core = events[0].1.unwrap();
        let sigma_after = stress_far(&model.sys, &[core]);
        let c = model.coupling.as_mut().unwrap();
        // the stress jump: outside 4 r0 of the old core, each free atom's stress changes as the
        // analytic field of the move predicts (the rest is the lattice's nonlinearity and the
        // handshake); the largest misfits sit on the slip plane where it meets the driven atoms,
        // which take the jump up only over the ramp
        let mu = c.dd.as_ref().unwrap().set.medium;
        let mut misfit: Vec<f64> = sigma_before
            .iter()
            .zip(&sigma_after)
            .filter(|((k, _), _)| !c.outer.contains(k) && !c.band.contains(k))
            .map(|((k, a), (_, b))| {
                let p = model.sys.atoms.x[*k] + offset;
                let w = mu.stress(new_core, e, b_e, p) - mu.stress(core, e, b_e, p);
                [b[0] - a[0] - w.xx, b[1] - a[1] - w.yy, b[2] - a[2] - w.xy].iter().fold(0.0f64, |m, v| m.max(v.abs()))
            })
            .collect();
        misfit.sort_by(|a, b| b.total_cmp(a));
        let (median, p99, worst) = (misfit[misfit.len() / 2], misfit[misfit.len() / 100], misfit[0]);
        assert!(misfit.len() > 500, "{} atoms", misfit.len());
        assert!(
            median < 2e-3 && p99 < 0.05 && worst < 0.15,
            "stress misfit median {median}, 99 % {p99}, worst {worst} eV/Å²"
        );
        let near: Vec<usize> = (0..model.sys.atoms.len())
            .filter(|&k| ((model.sys.atoms.x[k] + offset) - core).length() < 3.0 * r0)
            .collect();
        let rise = |en: &[f64]| near.iter().map(|&k| (en[k] - crystal[k]).abs()).fold(0.0, f64::max);
        // the band places the core within 0.5 Å of where it is (the triangle that reports it
        // lies 3.6 Å behind: passing from there left 1.7 eV, a dipole of the core and its
        // removal), and the atoms around it are crystal again (0.03 eV; the core raised them by
        // 0.69 eV)
        let f = events[0].0;
        assert!((core - f.centroid).length() < 0.5, "core placed {} Å off", (core - f.centroid).length());
        assert!(near.len() >= 6 && rise(&with_core) > 0.5, "{}", rise(&with_core));
        assert!(rise(&after) < 0.1, "after passing the old site is {} eV above the crystal", rise(&after));
        // and no dislocation is found there any more
        assert!(c.check_and_pass(&mut model.sys.atoms).is_empty());
        // in the continuum it glides on by the drag law: every continuum step moves it along its
        // plane by v(f) Δt, v = f/B (capped), f its glide force at the step's start
        let id = c.dd.as_ref().unwrap().set.list[0].id;
        let (dt_c, mobility) = (c.dt_ps, c.dd.as_ref().unwrap().mobility);
        let at = |m: &MdModel| {
            *m.coupling.as_ref().unwrap().dd.as_ref().unwrap().set.list.iter().find(|d| d.id == id).unwrap()
        };
        let mut contact = nanoindent_md::contact::ForceContact::new(model.sys.atoms.len());
        let (mut last, mut checked, mut speeds) = (at(&model), 0, Vec::new());
        for _ in 0..300 {
            crate::indent::step(&mut model, &mut contact).unwrap();
            let now = at(&model);
            if now.x != last.x && now.state == nanoindent_dd::State::Dd {
                let moved = (now.x - last.x).dot(s);
                let expected = mobility.velocity(now.glide_force) * dt_c;
                assert!(
                    (moved - expected).abs() < 1e-9 * expected.abs() + 1e-12,
                    "moved {moved} Å, drag law {expected} Å"
                );
                assert!((now.x - last.x).perp_dot(s).abs() < 1e-9, "off its plane");
                speeds.push(moved / dt_c);
                checked += 1;
            }
            last = now;
        }
        assert!(checked >= 30, "{checked} continuum steps of glide");
        // away from the MD region (along e = −s), speeding up as the continuum takes up the
        // passing (0.011 Å/ps after 0.6 ps with no load on the model)
        assert!(speeds.iter().all(|v| *v < 0.0) && speeds[speeds.len() - 1] < speeds[0], "{speeds:?}");
    }

    /// Strains the material points of `solver` uniformly by `eps` about `about` (Å): displaced
    /// by eps·(x − about), with the strain, deformation gradient, area and (linear elastic)
    /// stress of it.
    fn strain_points(solver: &mut Solver, eps: Sym2, about: Vec2) {
        assert!(solver.hyperelastic.is_none(), "the test strains a linear elastic continuum");
        let sigma = solver.material.stress_increment(eps);
        add_field(solver, |x| eps.dot(x - about), |_| sigma);
    }

    /// Holds the workpiece's sides (the grid nodes on its side edges fixed, as its bottom is)
    /// and remakes the discrete dislocations' boundary data for a body free on top only;
    /// `not_boundary` are fixed nodes that are no boundary of the body (a coupled model's
    /// inner-zone nodes, prescribed from the atoms).
    fn hold_sides(solver: &mut Solver, dd: &mut crate::continuum::DdModel, not_boundary: &[usize]) {
        let (lo, hi) = (dd.body.lo, dd.body.hi);
        let g = &mut solver.grid;
        not_boundary.iter().for_each(|&n| g.fixed[n] = false);
        g.fix_where(|x| x.x <= lo.x + 1e-9 || x.x >= hi.x - 1e-9);
        let top = nanoindent_gimp::points::SURFACE_TOP;
        dd.superposition = nanoindent_coupling::superposition::Superposition::new(solver, top);
        dd.body.free = [false, false, false, true];
        not_boundary.iter().for_each(|&n| solver.grid.fixed[n] = true);
    }

    /// Inserts an edge dislocation of Burgers vector `b_e` `e` (Å) with its core at `core`
    /// (workpiece frame, Å) into the atoms of `model` and into its continuum, as it would be
    /// after gliding there: the atoms and the material points take its displacement field, the
    /// points its strain and stress as well (the continuum carries the field of a dislocation
    /// in the atoms as an elastic field).
    fn insert_edge(model: &mut MdModel, core: Vec2, e: Vec2, b_e: f64) {
        let c = model.coupling.as_mut().unwrap();
        let (offset, medium) = (c.offset, c.dd.as_ref().unwrap().set.medium);
        for x in model.sys.atoms.x.iter_mut() {
            *x += medium.displacement(core, e, b_e, *x + offset);
        }
        add_field(&mut c.solver, |x| medium.displacement(core, e, b_e, x), |x| medium.stress(core, e, b_e, x));
    }

    /// What `shear_loaded_passing` measured.
    struct ShearLoaded {
        /// When the band found the dislocation, ps.
        t_found: f64,
        /// The discrete dislocation as it was made.
        passed: nanoindent_dd::Dislocation,
        /// Per continuum step after passing: glide along e since passing (Å) and glide force
        /// over b τ, in the coupled model and in the continuum alone.
        coupled: Vec<(f64, f64)>,
        alone: Vec<(f64, f64)>,
        /// Glide speed of the drag law at the applied load, Å/ps; the continuum step, ps.
        v_drag: f64,
        dt_ps: f64,
        /// Largest temperature of the MD region (K) and kinetic energy of the continuum (eV)
        /// after passing.
        hottest_k: f64,
        most_kinetic_ev: f64,
    }

    /// The 40 nm × 25 nm three-scale model (no indenter, sides held) under a uniaxial stress
    /// whose resolved shear stress on the 60° system is `tau_mpa` (500 MPa in the tests), with
    /// an edge dislocation of b = +r0 s on it inserted (into the atoms and the continuum's field)
    /// at mid-height, `inside_a` in x inside the band's left strip: the load drives it down and
    /// left along e = −s, out of the MD region. Runs until the band has found and passed it (at
    /// most 20 ps: None if it has not), then 5 ps more, beside the continuum alone under the same
    /// load with a discrete dislocation made where the passed one starts.
    fn shear_loaded_passing(inside_a: f64, passing: crate::config::Passing, tau_mpa: f64) -> Option<ShearLoaded> {
        let cfg = Config::parse("test", THREE_SCALE, &[]).unwrap();
        let (mut model, _) = build(&cfg).unwrap();
        model.prepare(&cfg).unwrap();
        model.shape = None;
        let r0 = model.lattice.r0_a;
        let (s, e) = (slip_direction(1), -slip_direction(1));
        // the load, as a uniform strain of every atom and point (held by the fixed bottom and
        // sides, the strained state is at rest)
        let c = model.coupling.as_mut().unwrap();
        c.instant_passing = passing == crate::config::Passing::AtOnce;
        let dd = c.dd.as_mut().unwrap();
        let tau = tau_mpa * 1e-3 / nanoindent_core::units::EV_PER_A3_TO_GPA * dd.mobility.thickness_a;
        let sxx = -tau / dd.set.resolved(Sym2::new(1.0, 0.0, 0.0), 1);
        // (a uniaxial stress: σyy = σxy = 0, so that the top surface is free)
        let eps = c.solver.material.strain_of(Sym2::new(sxx, 0.0, 0.0));
        let about = Vec2::new(0.5 * (dd.body.lo.x + dd.body.hi.x), dd.body.lo.y);
        let v_drag = dd.mobility.velocity(tau * r0);
        hold_sides(&mut c.solver, dd, &c.inner_nodes);
        strain_points(&mut c.solver, eps, about);
        let offset = c.offset;
        for x in model.sys.atoms.x.iter_mut() {
            *x += eps.dot(*x + offset - about);
        }
        let core = core_in_left_strip(&model, inside_a);
        let d = 0.75f64.sqrt() * r0;
        insert_edge(&mut model, core, e, r0 * s.dot(e));
        // the atoms carry it to the band, which finds it and passes it on
        let mut contact = nanoindent_md::contact::ForceContact::new(model.sys.atoms.len());
        let mut step = |model: &mut MdModel| {
            crate::indent::step(model, &mut contact).unwrap();
            let c = model.coupling.as_mut().unwrap();
            if model.sys.step.is_multiple_of(c.detection_every) {
                c.check_and_pass(&mut model.sys.atoms)
            } else {
                Vec::new()
            }
        };
        let mut events = Vec::new();
        while events.is_empty() && model.sys.step < 10_000 {
            events = step(&mut model);
        }
        let t_found = model.sys.step as f64 * model.sys.dt_ps;
        if events.is_empty() {
            return None;
        }
        assert_eq!(events.len(), 1, "{events:?} after {t_found} ps");
        let (found, to) = events[0];
        assert_eq!(found.slip, 1, "{found:?}");
        assert!(to.is_some(), "passed");
        let c = model.coupling.as_ref().unwrap();
        let set = &c.dd.as_ref().unwrap().set;
        assert_eq!(set.list.len(), 1, "{:?}", set.list);
        let passed = set.list[0];
        // the Burgers vector of the inserted one, on its plane
        assert!((slip_direction(passed.slip) * passed.sign - s).length() < 1e-12, "{passed:?}");
        assert!((passed.x - core).perp_dot(s).abs() < 0.5 * d, "{passed:?} not on the plane through {core}");
        // the continuum alone under the same load
        let mut alone_cfg = cfg.clone();
        alone_cfg.gimp.points_per_direction = Some(cfg.points_per_direction());
        alone_cfg.method = Method::Gimp;
        let (mut alone, _) = crate::continuum::build(&alone_cfg).unwrap();
        alone.shape = None;
        alone.solver.viscosity_a2_per_ps = cfg.coupling.continuum_viscosity_a2_per_ps;
        let dd = alone.dd.as_mut().unwrap();
        hold_sides(&mut alone.solver, dd, &[]);
        strain_points(&mut alone.solver, eps, about);
        let alone_id = dd.set.add(passed.x, passed.slip, passed.sign, passed.cut, 0.0);
        let (dt_ps, substeps) = (c.dt_ps, c.substeps);
        let find = |set: &nanoindent_dd::Dislocations, id: u64| *set.list.iter().find(|d| d.id == id).unwrap();
        let mut out = ShearLoaded {
            t_found,
            passed,
            coupled: Vec::new(),
            alone: Vec::new(),
            v_drag,
            dt_ps,
            hottest_k: 0.0,
            most_kinetic_ev: 0.0,
        };
        for _ in 0..500 {
            for _ in 0..substeps {
                assert!(step(&mut model).is_empty(), "nothing more is found");
            }
            alone.step();
            let c = model.coupling.as_ref().unwrap();
            let now = find(&c.dd.as_ref().unwrap().set, passed.id);
            let then = find(&alone.dd.as_ref().unwrap().set, alone_id);
            assert_eq!(now.state, nanoindent_dd::State::Dd, "{now:?}");
            out.coupled.push(((now.x - passed.x).dot(e), now.glide_force / (-tau * r0)));
            out.alone.push(((then.x - passed.x).dot(e), then.glide_force / (-tau * r0)));
            out.hottest_k = out.hottest_k.max(nanoindent_md::integrate::temperature(&model.sys.atoms));
            out.most_kinetic_ev = out.most_kinetic_ev.max(c.solver.points.kinetic_energy());
        }
        Some(out)
    }

    impl ShearLoaded {
        /// A line of what was measured, k continuum steps after passing.
        fn report(&self, k: usize) -> String {
            format!(
                "{:.2} ps after passing: glided {:.2} Å (continuum alone {:.2} Å, drag law at the load {:.2} Å), glide force {:.3} b τ (alone {:.3})",
                (k + 1) as f64 * self.dt_ps,
                self.coupled[k].0,
                self.alone[k].0,
                self.v_drag * (k + 1) as f64 * self.dt_ps,
                self.coupled[k].1,
                self.alone[k].1
            )
        }
    }

    #[test]
    fn a_dislocation_the_load_drives_out_through_the_band_glides_on_at_the_drag_speed() {
        // inserted 4 Å inside the band's strip, the band finds it at its first check; passed
        // at once, it glides on in the continuum at v = τ b / B of the applied load, exactly as
        // a discrete dislocation made there in the continuum alone, until the waves of its
        // appearance return from the workpiece's boundaries (after about 1.2 ps)
        let r = shear_loaded_passing(-4.0, crate::config::Passing::AtOnce, 500.0).expect("found");
        println!("found after {:.2} ps, passed to {:?}", r.t_found, r.passed.x);
        for k in [49, 99, 149, 249, 499] {
            println!("{}", r.report(k));
        }
        println!(
            "after passing: MD region at most {:.2} K, continuum at most {:.3} eV",
            r.hottest_k, r.most_kinetic_ev
        );
        assert!(r.t_found < 0.1, "found after {} ps", r.t_found);
        for k in 0..100 {
            let (glided, f) = r.coupled[k];
            let drag = r.v_drag * (k + 1) as f64 * r.dt_ps;
            assert!((f - 1.0).abs() < 0.01, "{}", r.report(k));
            assert!(
                (glided - drag).abs() < 0.01 * drag && (glided - r.alone[k].0).abs() < 0.01 * drag,
                "{}",
                r.report(k)
            );
        }
        // (measured 1.6 K and 0.65 eV; passed with the ramp, 275 K and 12.2 eV)
        assert!(r.hottest_k < 5.0 && r.most_kinetic_ev < 1.5, "{} K, {} eV", r.hottest_k, r.most_kinetic_ev);
    }

    #[test]
    fn a_dislocation_driven_to_the_band_by_a_shear_load_is_passed_and_glides_on() {
        // inserted 12 Å inside the band's strip, the load drives it through the atoms to the
        // band, which finds it on its system with its Burgers vector and passes it along its
        // plane (checked in `shear_loaded_passing`, with either scheme)
        for passing in [crate::config::Passing::AtOnce, crate::config::Passing::Ramped] {
            let r = shear_loaded_passing(12.0, passing, 500.0).expect("found within 20 ps");
            println!("{passing:?}: found after {:.2} ps, passed to {:?}", r.t_found, r.passed.x);
            for k in [49, 99, 249, 499] {
                println!("{}", r.report(k));
            }
            let mean_f = r.coupled.iter().map(|c| c.1).sum::<f64>() / r.coupled.len() as f64;
            println!(
                "after passing: MD region at most {:.1} K, continuum at most {:.2} eV, mean glide force {mean_f:.2} b τ",
                r.hottest_k, r.most_kinetic_ev
            );
            assert!(r.t_found > 2.0, "found after {} ps: it glided there", r.t_found);
            // in the continuum it glides on, away from the MD region
            assert!(r.coupled[499].0 > 5.0, "{}", r.report(499));
            if passing == crate::config::Passing::AtOnce {
                // pushed on by the load, less the field of the old core's image in the free
                // surface that the continuum still carries (measured 0.37 b τ on average over
                // 5 ps, 0.43 at the start; the old core lies 54 Å under the surface); the model
                // stays calm (3.5 K, 0.7 eV; with the ramp 173 K and 11.8 eV)
                assert!(mean_f > 0.2 && mean_f < 1.0, "mean glide force {mean_f} b τ");
                assert!(r.hottest_k < 6.0 && r.most_kinetic_ev < 1.5, "{} K, {} eV", r.hottest_k, r.most_kinetic_ev);
            }
        }
    }

    /// The stress change of every atom (the driven and incommunicado ones too) farther than 4 r0
    /// from the old and the new core when the band passes a dislocation inserted as in
    /// `after_passing_the_old_site_is_crystal_again` (into the atoms and the continuum's field),
    /// less the change the analytic field of the move predicts: its median, 99th percentile and
    /// largest value over all components, eV/Å² per layer.
    fn stress_misfit_at_passing(passing: crate::config::Passing) -> (f64, f64, f64) {
        let mut model = three_scale_model();
        let r0 = model.lattice.r0_a;
        let c = model.coupling.as_mut().unwrap();
        c.instant_passing = passing == crate::config::Passing::AtOnce;
        let offset = c.offset;
        let (s, e) = (slip_direction(1), -slip_direction(1));
        let core = core_in_left_strip(&model, -4.0);
        let b_e = r0 * s.dot(e);
        insert_edge(&mut model, core, e, b_e);
        let area = model.lattice.lattice().area_per_atom();
        let stresses = |sys: &mut nanoindent_md::MdSystem| -> Vec<Sym2> {
            sys.options = nanoindent_md::ForceOptions { per_atom_energy: false, per_atom_virial: true };
            sys.compute_forces();
            sys.atoms.virial.iter().map(|v| Sym2::new(v.xx / area, v.yy / area, v.xy / area)).collect()
        };
        let before = stresses(&mut model.sys);
        let c = model.coupling.as_mut().unwrap();
        let events = c.check_and_pass(&mut model.sys.atoms);
        assert_eq!(events.len(), 1, "{events:?}");
        let new_core = events[0].1.expect("passed");
        let medium = c.dd.as_ref().unwrap().set.medium;
        let after = stresses(&mut model.sys);
        let a = &model.sys.atoms;
        let mut misfit: Vec<f64> = (0..a.len())
            .filter(|&k| [core, new_core].iter().all(|c| ((a.x[k] + offset) - *c).length() > 4.0 * r0))
            .map(|k| {
                let p = a.x[k] + offset;
                let w = medium.stress(new_core, e, b_e, p) - medium.stress(core, e, b_e, p);
                let d = after[k] - before[k] - w;
                d.xx.abs().max(d.yy.abs()).max(d.xy.abs())
            })
            .collect();
        misfit.sort_by(|a, b| b.total_cmp(a));
        (misfit[misfit.len() / 2], misfit[misfit.len() / 100], misfit[0])
    }

    #[test]
    fn passing_at_once_leaves_no_strained_ring_at_the_driven_atoms() {
        let (median, p99, worst) = stress_misfit_at_passing(crate::config::Passing::AtOnce);
        let ramped = stress_misfit_at_passing(crate::config::Passing::Ramped);
        println!(
            "stress misfit at passing over all atoms, eV/Å²: at once median {median:.1e}, 99 % {p99:.3}, worst {worst:.3}; ramped {:.1e}, {:.3}, {:.3}",
            ramped.0, ramped.1, ramped.2
        );
        // the driven atoms take the jump with the others: no bond across the zone boundary is
        // strained (measured 5.7e-4, 0.014, 0.063; ramped, the driven atoms next to the slip
        // plane are off by up to 7.0 eV/Å², the 99th percentile 0.57)
        assert!(median < 2e-3 && p99 < 0.03 && worst < 0.15, "{median} {p99} {worst}");
        assert!(ramped.2 > 10.0 * worst, "ramped worst {}", ramped.2);
    }

    #[test]
    fn without_the_load_the_dislocation_does_not_reach_the_band() {
        // the control of the test above: unloaded, the band finds nothing of the same
        // dislocation in 20 ps: it is the load that drives it there
        assert!(shear_loaded_passing(12.0, crate::config::Passing::AtOnce, 0.0).is_none());
    }

    #[test]
    fn passing_at_once_a_discrete_dislocation_whose_slip_lies_behind_it_stays_held() {
        // its slipped part (the cut, 1: along −s, down and left) lies in the continuum: handed
        // to the atoms, the continuum would have to slip across the ring
        let mut model = three_scale_model();
        let r0 = model.lattice.r0_a;
        let c = model.coupling.as_mut().unwrap();
        c.instant_passing = true;
        let h = c.solver.grid.finest_h();
        let s = slip_direction(1);
        let x_c = Vec2::new(c.zones.lo.x + 10.0, c.zones.lo.y - 1.5 * h) + s.perp() * (0.25 * 3f64.sqrt() * r0);
        let id = c.dd.as_mut().unwrap().set.add(x_c, 1, -1.0, 1.0, 0.0);
        c.return_after_ps = 1.0;
        c.returning.push((id, c.time_ps - 1.0));
        assert!(c.return_held(&mut model.sys.atoms).is_empty());
        let d = c.dd.as_ref().unwrap().set.list[0];
        assert_eq!((d.state, d.x), (nanoindent_dd::State::Dd, x_c));
    }

    #[test]
    fn a_discrete_dislocation_driven_into_the_md_region_returns_to_the_atoms_and_the_band_finds_it() {
        // with the ramp: a dislocation whose slipped part lies behind it (cut 1, as one from a
        // source below would have); measured after 2 ps 6.6 K and 3.8 eV, bounds 15 K and 8 eV
        // (what a passing the other way leaves in the same model, 12 K and 5.9 eV, rounded up)
        returns_and_is_found(crate::config::Passing::Ramped, 1.0, (15.0, 8.0));
        // at once: one whose slipped part lies ahead of it, in the atoms (cut −1, as one passed
        // out of them earlier has; the other kind stays held); measured 1.1 K and 0.36 eV
        returns_and_is_found(crate::config::Passing::AtOnce, -1.0, (3.0, 1.0));
    }

    /// A discrete dislocation with `cut`, held below the MD region while driven in, returns into
    /// the atoms with `passing`; after 2 ps the MD region's temperature and the continuum's
    /// kinetic energy stay below `bounds` (K, eV).
    fn returns_and_is_found(passing: crate::config::Passing, cut: f64, bounds: (f64, f64)) {
        let mut model = three_scale_model();
        let r0 = model.lattice.r0_a;
        let c = model.coupling.as_mut().unwrap();
        c.instant_passing = passing == crate::config::Passing::AtOnce;
        let h = c.solver.grid.finest_h();
        // a discrete dislocation on the 60° system just below the MD region near its left end,
        // half a plane spacing off a lattice row; its plane runs up-right through the atoms to
        // the surface between the side zones. Held there while driven in, it is due for return.
        // A second one on the 0° system at the left side is not: its plane would cross the whole
        // MD region.
        let s = slip_direction(1);
        let x_c = Vec2::new(c.zones.lo.x + 10.0, c.zones.lo.y - 1.5 * h) + s.perp() * (0.25 * 3f64.sqrt() * r0);
        let y0 = c.zones.hi.y - 0.35 * (c.zones.hi.y - c.zones.lo.y);
        let x_flat = Vec2::new(c.zones.lo.x - 1.5 * h, y0) + Vec2::new(0.0, 0.25 * 3f64.sqrt() * r0);
        let dd = c.dd.as_mut().unwrap();
        let id = dd.set.add(x_c, 1, -1.0, cut, 0.0);
        c.return_after_ps = 1.0;
        c.returning.push((id, c.time_ps - 1.0));
        let before: Vec<Vec2> = model.sys.atoms.x.clone();
        let back = c.return_held(&mut model.sys.atoms);
        assert_eq!(back.len(), 1);
        let r = back[0];
        // into the atoms along its own plane, past the band
        let moved = r.to - r.from;
        assert!(moved.perp_dot(s).abs() < 1e-9 * moved.length(), "{moved}");
        let band_inner = c.zones.outer_a + c.zones.incommunicado_a + c.zones.inner_a + 3.5 * r0;
        assert!(c.zones.depth(r.to) > band_inner, "core at zone depth {}", c.zones.depth(r.to));
        // the band finds it on that plane, with its slip system and Burgers vector
        let f = r.found.expect("the band finds the returned dislocation");
        assert_eq!(f.slip, 1, "{f:?}");
        assert!((f.centroid - r.to).dot(s.perp()).abs() < 0.5 * 0.75f64.sqrt() * r0, "{f:?} vs {r:?}");
        // (the Burgers vector that the slip in the band gives a dislocation that crossed it in
        // its direction of motion, inwards)
        let (slip, sign, _) = f.continued(moved.normalize());
        assert_eq!((slip, sign), (1, -1.0), "{f:?}");
        // the continuum no longer carries it, the atoms have slipped by b across its plane
        let d = c.dd.as_ref().unwrap().set.list.iter().find(|d| d.id == id).copied().unwrap();
        assert_eq!(d.state, nanoindent_dd::State::Md);
        assert_eq!(c.returned, 1);
        let a = &model.sys.atoms;
        let to_segment = |p: Vec2| {
            let t = ((p - r.from).dot(moved) / moved.length_squared()).clamp(0.0, 1.0);
            (p - (r.from + moved * t)).length()
        };
        let far: Vec<usize> =
            (0..a.len()).filter(|&k| !a.fixed[k] && to_segment(a.x[k] + c.offset) > 20.0 * r0).collect();
        assert!(far.len() > 100, "{}", far.len());
        let slip_far = far.iter().map(|&k| (a.x[k] - before[k]).length()).fold(0.0, f64::max);
        assert!(slip_far < 0.3 * r0, "atoms far from the slipped segment hardly move: {slip_far} Å");
        let near_max = (0..a.len()).map(|k| (a.x[k] - before[k]).length()).fold(0.0, f64::max);
        assert!(near_max > 0.4 * r0 && near_max < 0.75 * r0, "by about b/2 beside the segment: {near_max} Å");
        // and it is not passed straight out again
        let again = c.check_and_pass(&mut model.sys.atoms);
        assert!(again.iter().all(|(_, to)| to.is_none()), "{again:?}");
        assert_eq!(c.passed, 0);
        // the model goes on calmly: 2 ps at 0 K with the new core in the atoms
        let mut contact = nanoindent_md::contact::ForceContact::new(model.sys.atoms.len());
        for _ in 0..1000 {
            crate::indent::step(&mut model, &mut contact).unwrap();
        }
        let t = nanoindent_md::integrate::temperature(&model.sys.atoms);
        let ke = model.coupling.as_ref().unwrap().solver.points.kinetic_energy();
        println!("{passing:?}: after 2 ps {t:.1} K, continuum kinetic energy {ke:.2} eV");
        assert!(t < bounds.0 && ke < bounds.1, "{passing:?}: after 2 ps {t} K, continuum kinetic energy {ke} eV");
        // a dislocation on the 0° plane is not handed over: it stays held where it is
        let c = model.coupling.as_mut().unwrap();
        let flat = c.dd.as_mut().unwrap().set.add(x_flat, 0, 1.0, 1.0, c.time_ps);
        c.returning.push((flat, c.time_ps - 1.0));
        assert!(c.return_held(&mut model.sys.atoms).is_empty());
        let kept = c.dd.as_ref().unwrap().set.list.iter().find(|d| d.id == flat).copied().unwrap();
        assert_eq!((kept.state, kept.x), (nanoindent_dd::State::Dd, x_flat), "the 0° one stays held");
    }

    #[test]
    fn continuum_sources_emit_no_dislocation_into_the_md_region_or_past_the_surface() {
        // dense, weak sources (their dipoles' spacing D/τ is 275 nm, beyond the workpiece)
        let text = THREE_SCALE.replace(
            "[dislocations]\n",
            "[dislocations]\n[dislocations.sources]\ndensity_per_um2 = 100000.0\nstrength_MPa = 20.0\nnucleation_ps = 0.001\n",
        );
        let cfg = Config::parse("test", &text, &[]).unwrap();
        let (mut model, _) = build(&cfg).unwrap();
        model.prepare(&cfg).unwrap();
        let c = model.coupling.as_mut().unwrap();
        let (zones, margin) = (c.zones, HOLD_CELLS * c.solver.grid.finest_h());
        let dd = c.dd.as_mut().unwrap();
        let [lo, hi] = dd.body.no_birth.expect("the MD region is closed to births");
        assert_eq!((lo, hi), (zones.lo - Vec2::splat(margin), zones.hi + Vec2::splat(margin)));
        assert!(dd.set.sources.len() > 50, "{} sources", dd.set.sources.len());
        assert!(dd.set.sources.iter().all(|s| zones.depth(s.x) < -margin));
        // every source emits at once under twice its strength
        let mut query = Vec::new();
        dd.set.query_points(&mut query);
        let hat: Vec<Sym2> = dd
            .set
            .sources
            .iter()
            .map(|s| {
                let sys = dd.set.systems[s.slip];
                Sym2::sym_outer(sys.s, sys.m) * (4.0 * s.strength)
            })
            .collect();
        assert_eq!(hat.len(), query.len());
        let e = dd.set.step(0.0, 0.01, &hat, &dd.mobility, &dd.body);
        assert_eq!(e.nucleations, dd.set.sources.len());
        let (inside, stopped) = (dd.set.list.iter().filter(|d| d.state == nanoindent_dd::State::Dd), 1e-9);
        let mut at_border = 0;
        for d in inside {
            assert!(zones.depth(d.x) <= -margin + stopped, "born in the MD region's border: {d:?}");
            at_border += usize::from(zones.depth(d.x) > -margin - stopped);
        }
        assert!(at_border > 0, "no member was sent towards the MD region");
        // the exited ones left where their way crossed a free edge, and lie just beyond it
        let body = dd.body;
        assert!(e.exits > 0);
        for h in &dd.set.happened {
            let nanoindent_dd::dynamics::Happening::Exited { at, .. } = *h else { panic!("{h:?}") };
            let off = (at.x - body.lo.x).abs().min((at.x - body.hi.x).abs()).min((at.y - body.hi.y).abs());
            assert!(off < 1e-6, "exited at {at}, off the free edges");
        }
    }
}
