//! One explicit GIMP step (physics.md §1.4) in three variants:
//! * USF: stresses from the grid velocities before the momentum update;
//! * USL: stresses from the updated grid velocities;
//! * MUSL (default): the updated point momenta are mapped back to the grid, and the stresses come
//!   from those velocities (Sulsky et al. 1995).
//!
//! Common steps: weights at the current positions; particle-to-grid mass, momentum and internal
//! force f_i = −Σ_p A_p σ_p·∇S_ip; nodal velocities (nodes below a small mass are left at rest);
//! momentum update with fixed nodes held at zero; grid-to-particle FLIP velocity and position
//! update.

use crate::grid::{Grid, GridShape};
use crate::material::LinearElastic;
use crate::points::Points;
use crate::weights::stencil;
use nanoindent_core::parallel::SharedMut;
use nanoindent_core::units::{FORCE_OVER_MASS_TO_A_PER_PS2, MVV_TO_EV};
use nanoindent_core::{Mat2, Shape, Sym2, Vec2};
use rayon::prelude::*;

/// Update scheme.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scheme {
    /// Update stress first.
    Usf,
    /// Update stress last.
    Usl,
    /// Modified update stress last.
    Musl,
}

/// The 3 × 3 nodes of one point: first node indices and the 1D weights with their derivatives.
#[derive(Clone, Copy, Debug, Default)]
struct Stencil {
    first: [i64; 2],
    wx: [(f64, f64); 3],
    wy: [(f64, f64); 3],
}

/// Node rows per stripe. A point touches the three node rows from its stencil's first row, so a
/// stripe's points write at most two rows into the next stripe: stripes two apart never share a
/// node, and the even stripes can be mapped in parallel, then the odd ones, with the same sums
/// (same order) for any number of threads.
const STRIPE_ROWS: i64 = 4;

/// Points bucketed by stripe (CSR), each stripe in increasing point index.
#[derive(Clone, Debug, Default)]
struct Stripes {
    offsets: Vec<usize>,
    points: Vec<u32>,
    phases: [Vec<usize>; 2],
    /// Fill positions while bucketing (scratch).
    fill: Vec<usize>,
}

/// A GIMP model: grid, points, material and scheme.
#[derive(Clone, Debug)]
pub struct Solver {
    /// The background grid.
    pub grid: Grid,
    /// The material points.
    pub points: Points,
    /// The material.
    pub material: LinearElastic,
    /// The update scheme.
    pub scheme: Scheme,
    /// Nodes with less than this fraction of the largest nodal mass are treated as empty.
    pub small_mass_fraction: f64,
    stencils: Vec<Stencil>,
    /// Points bucketed by stripes of node rows, for the deterministic parallel maps.
    stripes: Stripes,
    /// A rigid indenter acting on the grid, if any.
    pub indenter: Option<RigidIndenter>,
    /// Force on the indenter in the last step, eV/Å.
    pub indenter_force: Vec2,
    /// Nodal mass below which a node counts as empty in the current step, amu.
    mass_cutoff: f64,
    /// Updated nodal velocities of the step (scratch).
    v_new: Vec<Vec2>,
}

/// A rigid indenter for the continuum: shape, tip position at the end of the coming step, and
/// velocity.
#[derive(Clone, Copy, Debug)]
pub struct RigidIndenter {
    /// Shape.
    pub shape: Shape,
    /// Tip position at the end of the step, Å.
    pub tip: Vec2,
    /// Velocity of the indenter, Å/ps.
    pub velocity: Vec2,
}

impl Solver {
    /// A solver (MUSL by default).
    pub fn new(grid: Grid, points: Points, material: LinearElastic) -> Self {
        Solver {
            grid,
            points,
            material,
            scheme: Scheme::Musl,
            small_mass_fraction: 1e-10,
            stencils: Vec::new(),
            stripes: Stripes::default(),
            indenter: None,
            indenter_force: Vec2::ZERO,
            mass_cutoff: 0.0,
            v_new: Vec::new(),
        }
    }

    /// The largest stable time step by the CFL condition with factor 0.5, ps:
    /// Δt = 0.5 h / max_p(c_L + |v_p|).
    pub fn stable_dt(&self) -> f64 {
        let vmax = self.points.v.iter().map(|v| v.length()).fold(0.0, f64::max);
        0.5 * self.grid.shape.h / (self.material.c_longitudinal() + vmax)
    }

    fn compute_stencils(&mut self) {
        let g = self.grid.shape;
        let (h, o) = (g.h, g.origin);
        let p = &self.points;
        self.stencils.resize(p.len(), Stencil::default());
        self.stencils.par_iter_mut().with_min_len(4096).zip(p.x.par_iter()).zip(p.half_width.par_iter()).for_each(
            |((s, x), &lp)| {
                let (fx, wx) = stencil(x.x, o.x, h, lp);
                let (fy, wy) = stencil(x.y, o.y, h, lp);
                *s = Stencil { first: [fx, fy], wx, wy };
            },
        );
        self.bucket_stripes();
    }

    /// Buckets the points by stripe of their stencil's first node row.
    fn bucket_stripes(&mut self) {
        let shape = self.grid.shape;
        let ny = shape.ny as i64;
        let mut n = ((ny + STRIPE_ROWS - 1) / STRIPE_ROWS).max(1) as usize;
        if shape.periodic[1] && n % 2 == 1 {
            // an even number of stripes, so that the last and the first (neighbours across the
            // period) are of different colours; the last stripe is then wider
            n = if n > 1 { n - 1 } else { 1 };
        }
        let stripe_of = |first_row: i64| -> usize {
            let row = if shape.periodic[1] { first_row.rem_euclid(ny) } else { first_row.clamp(0, ny - 1) };
            ((row / STRIPE_ROWS) as usize).min(n - 1)
        };
        let st = &mut self.stripes;
        // the colouring depends on the grid alone: set it up once
        let new_colouring = st.offsets.len() != n + 1;
        st.offsets.clear();
        st.offsets.resize(n + 1, 0);
        for s in &self.stencils {
            st.offsets[stripe_of(s.first[1]) + 1] += 1;
        }
        for k in 0..n {
            st.offsets[k + 1] += st.offsets[k];
        }
        st.fill.clone_from(&st.offsets);
        st.points.resize(self.stencils.len(), 0);
        for (p, s) in self.stencils.iter().enumerate() {
            let k = stripe_of(s.first[1]);
            st.points[st.fill[k]] = p as u32;
            st.fill[k] += 1;
        }
        if !new_colouring {
            return;
        }
        // with one or two stripes in a periodic direction everything runs in one phase, serially
        if shape.periodic[1] && n < 4 {
            st.phases = [vec![], vec![]];
            st.phases[0].push(usize::MAX);
        } else {
            st.phases = [(0..n).filter(|k| k % 2 == 0).collect(), (0..n).filter(|k| k % 2 == 1).collect()];
        }
    }

    /// Calls `work(p)` for every point: the stripes of one colour in parallel, then the other.
    /// Within `work`, a point may write to the nodes of its stencil.
    fn for_points_striped(stripes: &Stripes, work: impl Fn(usize) + Sync) {
        use rayon::prelude::*;
        if stripes.phases[0].first() == Some(&usize::MAX) {
            for &p in &stripes.points {
                work(p as usize);
            }
            return;
        }
        for phase in &stripes.phases {
            phase.par_iter().for_each(|&k| {
                for &p in &stripes.points[stripes.offsets[k]..stripes.offsets[k + 1]] {
                    work(p as usize);
                }
            });
        }
    }

    /// Calls `f(node, S, ∇S)` for the nodes of point `p`.
    #[inline(always)]
    fn for_nodes(grid: &GridShape, s: &Stencil, mut f: impl FnMut(usize, f64, Vec2)) {
        for (b, &(sy, dy)) in s.wy.iter().enumerate() {
            for (a, &(sx, dx)) in s.wx.iter().enumerate() {
                let w = sx * sy;
                if w == 0.0 && dx * sy == 0.0 && sx * dy == 0.0 {
                    continue;
                }
                if let Some(n) = grid.index(s.first[0] + a as i64, s.first[1] + b as i64) {
                    f(n, w, Vec2::new(dx * sy, sx * dy));
                }
            }
        }
    }

    /// Mass and momentum to the grid; nodal velocities (empty and fixed nodes at rest).
    fn map_momentum(&mut self) {
        self.grid.reset();
        let (grid, pts) = (&mut self.grid, &self.points);
        let g = grid.shape;
        let (mass, mom, stencils) =
            (SharedMut::new(&mut grid.mass), SharedMut::new(&mut grid.momentum), &self.stencils);
        Self::for_points_striped(&self.stripes, |p| {
            let (m, v) = (pts.mass[p], pts.v[p]);
            Self::for_nodes(&g, &stencils[p], |n, w, _| {
                // SAFETY: stripes of one colour touch disjoint node rows (see STRIPE_ROWS).
                unsafe {
                    *mass.get(n) += w * m;
                    *mom.get(n) += v * (w * m);
                }
            });
        });
        self.mass_cutoff = grid.mass.iter().cloned().fold(0.0, f64::max) * self.small_mass_fraction;
        self.nodal_velocities();
    }

    /// Nodal velocities from nodal momenta; empty and fixed nodes at rest.
    fn nodal_velocities(&mut self) {
        let (grid, cutoff) = (&mut self.grid, self.mass_cutoff);
        for ((v, (&m, p)), &fixed) in
            grid.velocity.iter_mut().zip(grid.mass.iter().zip(&grid.momentum)).zip(&grid.fixed)
        {
            *v = if m > cutoff && !fixed { *p / m } else { Vec2::ZERO };
        }
    }

    /// Nodal forces: internal f_i = −Σ_p A_p σ_p·∇S_ip plus the prescribed external point forces
    /// Σ_p S_ip F_p.
    fn map_forces(&mut self) {
        let (grid, pts) = (&mut self.grid, &self.points);
        let g = grid.shape;
        let (force, stencils) = (SharedMut::new(&mut grid.force), &self.stencils);
        Self::for_points_striped(&self.stripes, |p| {
            let (a, sig, ext) = (pts.area[p], pts.stress[p], pts.external_force[p]);
            Self::for_nodes(&g, &stencils[p], |n, w, grad| {
                // SAFETY: stripes of one colour touch disjoint node rows (see STRIPE_ROWS).
                unsafe { *force.get(n) += ext * w - sig.dot(grad) * a };
            });
        });
    }

    /// Stress, deformation gradient and area from the nodal velocities `grid.velocity`.
    fn update_stress(&mut self, dt: f64) {
        let grid = &self.grid;
        let g = grid.shape;
        let vel = &grid.velocity;
        let mat = self.material;
        let pts = &mut self.points;
        pts.stress
            .par_iter_mut()
            .with_min_len(2048)
            .zip(pts.strain.par_iter_mut())
            .zip(pts.def_grad.par_iter_mut())
            .zip(pts.area.par_iter_mut())
            .zip(pts.area0.par_iter())
            .zip(self.stencils.par_iter())
            .for_each(|(((((sig, eps), f), area), &a0), s)| {
                let mut l = Mat2::ZERO;
                Self::for_nodes(&g, s, |n, _, grad| {
                    let v = vel[n];
                    l += Mat2::from_cols(v * grad.x, v * grad.y);
                });
                let de = Sym2::sym(l) * dt;
                *sig += mat.stress_increment(de);
                *eps += de;
                *f = (Mat2::IDENTITY + l * dt) * *f;
                *area = f.determinant() * a0;
            });
    }

    /// One step of `dt` ps.
    pub fn step(&mut self, dt: f64) {
        self.compute_stencils();
        self.map_momentum();
        if self.scheme == Scheme::Usf {
            self.update_stress(dt);
        }
        self.map_forces();
        // momentum update; nodal accelerations (v_new − v_old)/Δt
        let accel = FORCE_OVER_MASS_TO_A_PER_PS2;
        let cutoff = self.mass_cutoff;
        let n_nodes = self.grid.mass.len();
        let mut v_new = std::mem::take(&mut self.v_new);
        v_new.clear();
        v_new.resize(n_nodes, Vec2::ZERO);
        let gr = &self.grid;
        for (n, vn) in v_new.iter_mut().enumerate() {
            let m = gr.mass[n];
            if m > cutoff && !gr.fixed[n] {
                *vn = gr.velocity[n] + gr.force[n] * (accel * dt / m);
            }
        }
        self.contact(&mut v_new, dt);
        // grid to points: FLIP velocity, positions with the new nodal velocities
        {
            let g = self.grid.shape;
            let v_old = &self.grid.velocity;
            let vn = &v_new;
            let pts = &mut self.points;
            pts.v.par_iter_mut().with_min_len(2048).zip(pts.x.par_iter_mut()).zip(self.stencils.par_iter()).for_each(
                |((v, x), s)| {
                    let (mut dv, mut vg) = (Vec2::ZERO, Vec2::ZERO);
                    Self::for_nodes(&g, s, |n, w, _| {
                        dv += (vn[n] - v_old[n]) * w;
                        vg += vn[n] * w;
                    });
                    *v += dv;
                    *x += vg * dt;
                },
            );
        }
        match self.scheme {
            Scheme::Usf => {}
            Scheme::Usl => {
                std::mem::swap(&mut self.grid.velocity, &mut v_new);
                self.update_stress(dt);
            }
            Scheme::Musl => {
                // map the updated point momenta back (weights of the start of the step)
                let (grid, pts) = (&mut self.grid, &self.points);
                grid.momentum.iter_mut().for_each(|p| *p = Vec2::ZERO);
                let g = grid.shape;
                let (mom, stencils) = (SharedMut::new(&mut grid.momentum), &self.stencils);
                Self::for_points_striped(&self.stripes, |p| {
                    let (m, v) = (pts.mass[p], pts.v[p]);
                    // SAFETY: stripes of one colour touch disjoint node rows (see STRIPE_ROWS).
                    Self::for_nodes(&g, &stencils[p], |n, w, _| unsafe { *mom.get(n) += v * (w * m) });
                });
                self.nodal_velocities();
                self.update_stress(dt);
            }
        }
        self.v_new = v_new;
    }

    /// Rigid contact on the grid: a node with mass that lies inside the indenter (at its
    /// end-of-step position) and whose velocity still moves into it, (v − v_ind)·n < 0 along the
    /// outward normal n, loses that normal part (perfectly inelastic contact: the grid then
    /// carries the contact into both the point motion and the strain). The force on the indenter
    /// is −Σ m Δv/Δt.
    fn contact(&mut self, v_new: &mut [Vec2], dt: f64) {
        self.indenter_force = Vec2::ZERO;
        let Some(ind) = self.indenter else { return };
        let (g, cutoff) = (&self.grid, self.mass_cutoff);
        let mut total = Vec2::ZERO;
        for j in 0..g.shape.ny {
            for i in 0..g.shape.nx {
                let n = i + g.shape.nx * j;
                let m = g.mass[n];
                if m <= cutoff || g.fixed[n] {
                    continue;
                }
                let x = g.shape.node_position(i, j);
                if x.y < ind.tip.y {
                    continue;
                }
                if let Some((_, normal)) = ind.shape.penetration(ind.tip, x) {
                    let approach = (v_new[n] - ind.velocity).dot(normal);
                    if approach < 0.0 {
                        let dv = -normal * approach;
                        v_new[n] += dv;
                        total -= dv * (m / dt * MVV_TO_EV);
                    }
                }
            }
        }
        self.indenter_force = total;
    }

    /// Strain energy Σ_p A0_p ½ σ_p:ε_p, eV.
    pub fn strain_energy(&self) -> f64 {
        let p = &self.points;
        (0..p.len()).map(|k| p.area0[k] * self.material.energy_density(p.strain[k])).sum()
    }

    /// Grid mass and momentum sums (after a step's particle-to-grid map), for conservation checks.
    pub fn grid_totals(&mut self) -> (f64, Vec2) {
        self.compute_stencils();
        self.map_momentum();
        (self.grid.mass.iter().sum(), self.grid.momentum.iter().fold(Vec2::ZERO, |a, b| a + *b))
    }
}
