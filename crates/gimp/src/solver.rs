//! One explicit GIMP step (physics.md §1.4) in three variants:
//! * USF: stresses from the grid velocities before the momentum update;
//! * USL: stresses from the updated grid velocities;
//! * MUSL (default): the updated point momenta are mapped back to the grid, and the stresses come
//!   from those velocities (Sulsky et al. 1995).
//!
//! Common steps: weights at the current positions; particle-to-grid mass, momentum and internal
//! force f_i = −Σ_p A_p σ_p·∇S_ip; nodal velocities (nodes below a small mass are left at rest);
//! momentum update with fixed nodes at their prescribed velocity; grid-to-particle FLIP velocity
//! (PIC for the points on the nodes marked in `pic_nodes`) and position update; the strain
//! increment from the velocity gradient at the middle of each point's path.
//!
//! On a grid of several levels, points first split when they have entered a finer level; a point
//! whose 3 × 3 nodes are all free nodes of one level uses the tensor-product weights of that
//! level, the others (those whose domain meets a level interface) the composite weights of
//! `composite.rs`.

/// Fewest points a thread takes in one go in the per-point loops (a coupled model's continuum
/// has a few thousand points: larger pieces would leave one thread idle).
const POINT_CHUNK: usize = 512;

use crate::composite::{Weight, composite_weights, remapped_tensor_weights, within_one_level};
use crate::grid::{Grid, HatWeights, Level, NODE_CHUNK, NodeKind};
use crate::material::{Hyperelastic, LinearElastic};
use crate::points::{PACKED_LEN, Points};
use crate::share::{ContinuumShare, EVERYWHERE};
use crate::weights::{first_node, stencil};
use nanoindent_core::comm::Comm;
use nanoindent_core::parallel::SharedMut;
use nanoindent_core::units::{FORCE_OVER_MASS_TO_A_PER_PS2, MVV_TO_EV};
use nanoindent_core::{Mat2, Shape, Sym2, Vec2};
use rayon::prelude::*;

/// Update scheme.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Scheme {
    /// Update stress first.
    Usf,
    /// Update stress last.
    Usl,
    /// Modified update stress last.
    Musl,
}

/// The 3 × 3 nodes of one point on one level: first node indices and the 1D weights with their
/// derivatives; or, for a point at a level interface, the index of its composite weights.
#[derive(Clone, Copy, Debug, Default, serde::Serialize, serde::Deserialize)]
struct Stencil {
    first: [i64; 2],
    wx: [(f64, f64); 3],
    wy: [(f64, f64); 3],
    level: u32,
    /// `REGULAR`, or the point's row in `Irregular`.
    irregular: u32,
}

/// Marks a stencil that uses the tensor-product weights of its level.
const REGULAR: u32 = u32::MAX;

/// `Stencil::irregular` of a point at a level interface that another process computes in this
/// step (with a share): it has no composite weights here.
const ELSEWHERE: u32 = u32::MAX - 1;

/// How far, in cells of its level, the nodes of a point's composite weights can lie from it
/// along each axis: its half-width (at most half a cell), a cell of the coarser level next to
/// it (two cells), and the way from a transitional node of that level to the nodes of the
/// level beyond it that it hangs from (two cells), rounded up.
const INTERFACE_REACH_CELLS: f64 = 5.0;

/// The levels whose nodes the composite weights of a point on level `k` whose reach lies in the
/// box `lo..hi` (Å) can be on: its own; the finer one next to it, if the box meets its region;
/// the coarser one next to it and the one beyond (a transitional node of the first hangs from
/// nodes of the second), each where the box is not inside the region of the level above it
/// (only outside that region are there cells of the level, and transitional nodes on its edge).
fn reachable_levels(grid: &Grid, k: usize, lo: Vec2, hi: Vec2) -> impl Iterator<Item = usize> + '_ {
    let last = grid.levels.len() - 1;
    (k.saturating_sub(2)..=(k + 1).min(last)).filter(move |&l| {
        let region = grid.levels[if l < k { l + 1 } else { l }].bounds();
        l == k || if l < k { !box_inside(lo, hi, region) } else { box_meets(lo, hi, region) }
    })
}

/// True if the box `lo..hi` lies strictly inside the rectangle `region` (corners, Å).
fn box_inside(lo: Vec2, hi: Vec2, (r0, r1): (Vec2, Vec2)) -> bool {
    lo.x > r0.x && hi.x < r1.x && lo.y > r0.y && hi.y < r1.y
}

/// True if the box `lo..hi` meets the closed rectangle `region` (corners, Å).
fn box_meets(lo: Vec2, hi: Vec2, (r0, r1): (Vec2, Vec2)) -> bool {
    hi.x >= r0.x && lo.x <= r1.x && hi.y >= r0.y && lo.y <= r1.y
}

/// Composite weights of the points at level interfaces (CSR rows in point order).
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
struct Irregular {
    /// The points with composite weights, in increasing index (row r is `points[r]`).
    points: Vec<u32>,
    offsets: Vec<usize>,
    entries: Vec<Weight>,
}

/// Node rows per stripe. A point touches the three node rows from its stencil's first row, so a
/// stripe's points write at most two rows into the next stripe: stripes two apart never share a
/// node, and the even stripes can be mapped in parallel, then the odd ones, with the same sums
/// (same order) for any number of threads.
pub(crate) const STRIPE_ROWS: i64 = 4;

/// Points with tensor-product stencils bucketed by level and stripe (CSR), each bucket in
/// increasing point index (the points at level interfaces are in `Irregular`).
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
struct Stripes {
    offsets: Vec<usize>,
    points: Vec<u32>,
    /// Per level: first bucket, number of stripes, and whether its stripes run serially.
    levels: Vec<(usize, usize, bool)>,
    /// The buckets of the levels that run in parallel, by colour (stripes of even and of odd
    /// index): the levels' nodes are disjoint, so all of one colour run at once.
    colours: [Vec<u32>; 2],
    /// Fill positions while bucketing (scratch).
    fill: Vec<usize>,
    /// Each point's bucket while bucketing, `u32::MAX` for none (scratch).
    #[serde(skip)]
    bucket_of_point: Vec<u32>,
}

impl Stripes {
    /// The bucket of a regular point of level `k` whose stencil's first node row is `row`.
    /// (`table`: the `levels` of the stripes.)
    #[inline]
    fn bucket(table: &[(usize, usize, bool)], levels: &[Level], k: usize, row: i64) -> usize {
        let (first, n, _) = table[k];
        let shape = levels[k].shape;
        let ny = shape.ny as i64;
        let row = if shape.periodic[1] { row.rem_euclid(ny) } else { row.clamp(0, ny - 1) };
        first + ((row / STRIPE_ROWS) as usize).min(n - 1)
    }
}

/// A GIMP model: grid, points, material and scheme.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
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
    irregular: Irregular,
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
    /// A hyperelastic material that replaces the linear one for the stresses (σ from each
    /// point's deformation gradient); `material` still gives the density and the wave speed of
    /// the time-step limit.
    #[serde(skip)]
    pub hyperelastic: Option<std::sync::Arc<dyn Hyperelastic>>,
    /// Viscous damping of the nodal velocities (force −α m v), 1/ps; zero for elastodynamics, a
    /// positive value settles a quasi-static problem.
    pub damping_per_ps: f64,
    /// Kinematic viscosity ν of a Kelvin–Voigt term, Å²/ps: each point's stress gains
    /// 2 ρ ν sym(∇v). It damps a wave of wavenumber k at the rate ν k², so it drains grid-scale
    /// noise (such as the thermal motion atoms hand to a coupled continuum) and leaves smooth
    /// motion alone; zero for elastodynamics.
    pub viscosity_a2_per_ps: f64,
    /// Per-node damping α (1/ps) that replaces `damping_per_ps` when not empty (one entry per
    /// node), for a damping band.
    pub node_damping: Vec<f64>,
    /// Map the point stresses to the nodes every step, for `stress_at`.
    pub track_nodal_stress: bool,
    /// A stress every point carries on top of its elastic one, eV/Å² per layer: the thermal
    /// stress of hot atoms held at the 0 K lattice (compressive), so that a continuum coupled
    /// to them expands with them. Set it with [`Solver::set_thermal_stress`].
    thermal_stress: Sym2,
    /// Extra velocities of some nodes for the contact test (global node, Å/ps, sorted by node):
    /// the contact then holds the node's velocity plus this one out of the indenter (the
    /// superposition method puts the dislocations' own surface velocity here).
    pub contact_velocity_offset: Vec<(u32, Vec2)>,
    /// Nodes of prescribed velocity whose points take the grid velocity (PIC) instead of the FLIP
    /// increment (one entry per node, or empty for none): a prescribed node has its new velocity
    /// already at the start of the step (v_new = v_old there), so FLIP never hands it to the
    /// points on it. A coupled model marks the inner-zone nodes, which move with the atoms, so
    /// that their points do too.
    pub pic_nodes: Vec<bool>,
    /// Time constant τ of the points' paths, ps: each point moves with the exponential moving
    /// average of the grid velocity it is given (weight Δt/τ per step), so that its path follows
    /// motion slower than τ but not faster noise. A coupled continuum needs it at finite
    /// temperature: the inner zone hands it the atoms' thermal motion, and points moved by that
    /// noise press the continuum under the atoms together (`docs/validation.md`). Velocities,
    /// strains and stresses keep the grid's velocity of the step. 0: the points move with the
    /// grid velocity of each step (standard MPM).
    pub path_smoothing_ps: f64,
    /// The point positions at the start of the step (scratch), Å.
    #[serde(skip)]
    x_start: Vec<Vec2>,
    /// Per level, whether the 3 × 3 nodes from each first node are all free (`all_free`), for
    /// the first nodes −1 … n − 1 along each axis; built on the first step (it depends on the
    /// grid alone).
    #[serde(skip)]
    regular_from: Vec<Vec<bool>>,
    /// This process's share of the work when several processes run the model
    /// ([`Solver::share_among`]); none: all of it.
    #[serde(skip)]
    pub share: Option<ContinuumShare>,
    /// Scratch of the contact: the free nodes inside the indenter, and per node a flag (1: it
    /// pushes) and its force on the indenter, eV/Å.
    #[serde(skip)]
    contact_nodes: Vec<u32>,
    #[serde(skip)]
    contact_terms: Vec<f64>,
}

/// A rigid indenter for the continuum: shape, tip position at the end of the coming step, and
/// velocity.
#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize)]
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
            irregular: Irregular::default(),
            stripes: Stripes::default(),
            indenter: None,
            indenter_force: Vec2::ZERO,
            mass_cutoff: 0.0,
            v_new: Vec::new(),
            hyperelastic: None,
            damping_per_ps: 0.0,
            viscosity_a2_per_ps: 0.0,
            node_damping: Vec::new(),
            track_nodal_stress: false,
            thermal_stress: Sym2::ZERO,
            contact_velocity_offset: Vec::new(),
            pic_nodes: Vec::new(),
            path_smoothing_ps: 0.0,
            x_start: Vec::new(),
            regular_from: Vec::new(),
            share: None,
            contact_nodes: Vec::new(),
            contact_terms: Vec::new(),
        }
    }

    /// The largest stable time step by the CFL condition with factor 0.5, ps:
    /// Δt = 0.5 h_min / max_p(c_L + |v_p|) with h_min the finest level's cell size.
    pub fn stable_dt(&self) -> f64 {
        let vmax = self.points.v.iter().map(|v| v.length()).fold(0.0, f64::max);
        let h = self.grid.finest_h();
        let c = self.material.c_longitudinal() + vmax;
        // a damped oscillator of the highest grid frequency ω = 2c/h, damping ratio ζ (the
        // viscous term damps it at 2ν k², k = 2/h) is stable for dt ≤ (2/ω)(√(1+ζ²) − ζ); half
        // of that
        let zeta = 2.0 * self.viscosity_a2_per_ps / (c * h);
        0.5 * h / c * ((1.0 + zeta * zeta).sqrt() - zeta)
    }

    /// Splits every point that has entered a finer level than its own (repeatedly, until each
    /// point is of the level it lies in); returns the number of splits. Nothing to do on a
    /// single-level grid.
    pub fn refine_points(&mut self) -> usize {
        if self.grid.levels.len() == 1 {
            return 0;
        }
        // (looked for in parallel first: most steps split none)
        let (grid, pts) = (&self.grid, &self.points);
        let any_enters = pts
            .level
            .par_iter()
            .zip(pts.x.par_iter())
            .with_min_len(POINT_CHUNK)
            .any(|(&level, &x)| (level as usize) < grid.level_at(x));
        let (mut p, mut splits) = (0, 0);
        while any_enters && p < self.points.len() {
            if (self.points.level[p] as usize) < self.grid.level_at(self.points.x[p]) {
                self.points.split(p);
                splits += 1;
            } else {
                p += 1;
            }
        }
        if let Some(share) = self.share.as_mut() {
            // (a point splits on every process: it and its children are current everywhere)
            let n = self.points.len();
            share.current.resize(n, true);
            share.active.resize(n, true);
            share.place.resize(n, EVERYWHERE);
            share.next_place.resize(n, EVERYWHERE);
        }
        splits
    }

    /// True when the 3 × 3 nodes from `first` on level `k` are all free (on level 0, nodes
    /// outside a non-periodic grid are allowed: they are skipped).
    fn all_free(grid: &Grid, k: usize, first: [i64; 2]) -> bool {
        let lev = &grid.levels[k];
        for b in 0..3 {
            for a in 0..3 {
                match lev.shape.index(first[0] + a, first[1] + b) {
                    Some(n) if grid.kind[lev.offset + n] != NodeKind::Free => return false,
                    None if k > 0 => return false,
                    _ => {}
                }
            }
        }
        true
    }

    /// Builds `regular_from` for the current grid if it is not built yet.
    fn tabulate_regular(&mut self) {
        let grid = &self.grid;
        if self.regular_from.len() == grid.levels.len() {
            return;
        }
        self.regular_from = (0..grid.levels.len())
            .map(|k| {
                let s = grid.levels[k].shape;
                let (nx, ny) = (s.nx as i64, s.ny as i64);
                (-1..ny).flat_map(|fy| (-1..nx).map(move |fx| Self::all_free(grid, k, [fx, fy]))).collect()
            })
            .collect();
    }

    /// `all_free(grid, k, first)` from the table of `tabulate_regular` (computed for a first
    /// node outside it).
    #[inline(always)]
    fn regular_stencil(grid: &Grid, table: &[Vec<bool>], k: usize, first: [i64; 2]) -> bool {
        let s = &grid.levels[k].shape;
        let (nx, ny) = (s.nx as i64, s.ny as i64);
        let (i, j) = (first[0] + 1, first[1] + 1);
        if (0..=nx).contains(&i) && (0..=ny).contains(&j) {
            table[k][(i + (nx + 1) * j) as usize]
        } else {
            Self::all_free(grid, k, first)
        }
    }

    fn compute_stencils(&mut self) {
        if self.grid.levels.len() > 1 {
            self.tabulate_regular();
        }
        let grid = &self.grid;
        let multilevel = grid.levels.len() > 1;
        let table = &self.regular_from;
        let p = &self.points;
        // (with a share, only the points whose state this process holds)
        let current = self.share.as_ref().map(|s| &s.current[..]);
        let is_current = |k: usize| current.is_none_or(|c| c[k]);
        self.stencils.resize(p.len(), Stencil::default());
        self.stencils
            .par_iter_mut()
            .with_min_len(POINT_CHUNK)
            .zip(p.x.par_iter())
            .zip(p.half_width.par_iter())
            .enumerate()
            .for_each(|(i, ((s, x), &lp))| {
                if !is_current(i) {
                    return;
                }
                let k = if multilevel { grid.level_at(*x) } else { 0 };
                let g = &grid.levels[k].shape;
                let (fx, wx) = stencil(x.x, g.origin.x, g.h, lp);
                let (fy, wy) = stencil(x.y, g.origin.y, g.h, lp);
                let regular = !multilevel || Self::regular_stencil(grid, table, k, [fx, fy]);
                *s = Stencil { first: [fx, fy], wx, wy, level: k as u32, irregular: if regular { REGULAR } else { 0 } };
            });
        // composite weights for the points at level interfaces: computed in parallel in chunks
        // of points, laid out in point order
        let irr = &mut self.irregular;
        irr.offsets.clear();
        irr.entries.clear();
        irr.offsets.push(0);
        if multilevel {
            irr.points.clear();
            irr.points.extend(
                (0..p.len() as u32)
                    .filter(|&k| is_current(k as usize) && self.stencils[k as usize].irregular != REGULAR),
            );
            if let Some(share) = self.share.as_mut() {
                // (with a share, only those this process computes: their places are those
                // `place_at` gave them at the end of the last step, or everywhere)
                for &k in &irr.points {
                    let k = k as usize;
                    let place = share.next_place[k];
                    debug_assert!(
                        place == EVERYWHERE
                            || place == Self::interface_place(grid, share, p.x[k], self.stencils[k].level as usize),
                        "point {k}: its place from the last step is not that of a point at a level interface"
                    );
                    share.place[k] = place;
                    share.active[k] = share.computes(place, share.rank);
                    if !share.active[k] {
                        self.stencils[k].irregular = ELSEWHERE;
                    }
                }
                irr.points.retain(|&k| share.active[k as usize]);
            }
            let stencils = &self.stencils;
            let chunks: Vec<(Vec<usize>, Vec<Weight>)> = irr
                .points
                .par_chunks(256)
                .map(|chunk| {
                    let (mut ends, mut entries, mut scratch) =
                        (Vec::with_capacity(chunk.len()), Vec::new(), Vec::new());
                    for &k in chunk {
                        let (x, lp, st) = (p.x[k as usize], p.half_width[k as usize], &stencils[k as usize]);
                        let level = st.level as usize;
                        // a domain within one level's composite cells: the tensor weights,
                        // re-mapped; else the point's square cut by every composite cell
                        let fast = within_one_level(grid, level, x, lp)
                            && remapped_tensor_weights(grid, level, st.first, &st.wx, &st.wy, &mut entries);
                        if !fast {
                            composite_weights(grid, x, lp, &mut scratch, &mut entries);
                        }
                        ends.push(entries.len());
                    }
                    (ends, entries)
                })
                .collect();
            for (ends, entries) in chunks {
                let base = irr.entries.len();
                irr.offsets.extend(ends.iter().map(|e| base + e));
                irr.entries.extend(entries);
            }
            for (r, &k) in irr.points.iter().enumerate() {
                self.stencils[k as usize].irregular = r as u32;
            }
        } else {
            irr.points.clear();
        }
        self.bucket_stripes();
    }

    /// Buckets the regular points by level and by stripe of their stencil's first node row.
    fn bucket_stripes(&mut self) {
        let st = &mut self.stripes;
        let levels = &self.grid.levels;
        // the colouring depends on the grid alone: set it up once
        if st.levels.len() != levels.len() {
            st.levels.clear();
            let mut first = 0;
            for lev in levels {
                let shape = lev.shape;
                let mut n = ((shape.ny as i64 + STRIPE_ROWS - 1) / STRIPE_ROWS).max(1) as usize;
                if shape.periodic[1] && n % 2 == 1 {
                    // an even number of stripes, so that the last and the first (neighbours
                    // across the period) are of different colours; the last stripe is then wider
                    n = if n > 1 { n - 1 } else { 1 };
                }
                // with fewer than four stripes in a periodic direction the level runs serially
                let serial = shape.periodic[1] && n < 4;
                st.levels.push((first, n, serial));
                if !serial {
                    for (s, b) in (first..first + n).enumerate() {
                        st.colours[s % 2].push(b as u32);
                    }
                }
                first += n;
            }
        }
        let buckets = st.levels.last().map_or(0, |&(f, n, _)| f + n);
        // (with a share, only the points whose state this process holds)
        let current = self.share.as_ref().map(|s| &s.current[..]);
        // each point's bucket (`u32::MAX`: none), looked up once
        let mut bucket = std::mem::take(&mut st.bucket_of_point);
        let stripe_levels = &st.levels;
        self.stencils
            .par_iter()
            .with_min_len(POINT_CHUNK)
            .enumerate()
            .map(|(p, s)| {
                if s.irregular == REGULAR && current.is_none_or(|c| c[p]) {
                    Stripes::bucket(stripe_levels, levels, s.level as usize, s.first[1]) as u32
                } else {
                    u32::MAX
                }
            })
            .collect_into_vec(&mut bucket);
        let mut offsets = std::mem::take(&mut st.offsets);
        offsets.clear();
        offsets.resize(buckets + 1, 0);
        for &b in bucket.iter().filter(|&&b| b != u32::MAX) {
            offsets[b as usize + 1] += 1;
        }
        for k in 0..buckets {
            offsets[k + 1] += offsets[k];
        }
        st.fill.clone_from(&offsets);
        st.points.resize(offsets[buckets], 0);
        for (p, &b) in bucket.iter().enumerate().filter(|&(_, &b)| b != u32::MAX) {
            st.points[st.fill[b as usize]] = p as u32;
            st.fill[b as usize] += 1;
        }
        st.offsets = offsets;
        if let Some(share) = self.share.as_mut() {
            // each point's place in this step, and whether this process computes it
            // (the points at level interfaces have theirs from `compute_stencils`)
            for (p, &b) in bucket.iter().enumerate() {
                if !share.current[p] {
                    share.active[p] = false;
                } else if b != u32::MAX {
                    (share.place[p], share.active[p]) =
                        (share.bucket_place[b as usize], share.computes_bucket[b as usize]);
                }
            }
            share.prepare_lists();
        }
        self.stripes.bucket_of_point = bucket;
    }

    /// Calls `work(p)` for every point: the stripes of one colour of every level in parallel,
    /// then the other colour (levels too short to colour, one by one); then the points at level
    /// interfaces one by one. Within `work`, a point may write to the nodes of its stencil (a
    /// regular point's nodes are those of its own level, so levels never share a node, and each
    /// node receives its contributions in the same order whatever the thread count).
    /// With a share, only the buckets this process computes (`computes`; empty: all).
    fn for_points_striped(stripes: &Stripes, irr: &Irregular, computes: &[bool], work: impl Fn(usize) + Sync) {
        use rayon::prelude::*;
        let bucket = |b: usize| {
            let all = computes.is_empty() || computes[b];
            &stripes.points[stripes.offsets[b]..if all { stripes.offsets[b + 1] } else { stripes.offsets[b] }]
        };
        for &(first, n, serial) in &stripes.levels {
            if serial {
                (first..first + n).flat_map(bucket).for_each(|&p| work(p as usize));
            }
        }
        for colour in &stripes.colours {
            colour.par_iter().for_each(|&b| {
                for &p in bucket(b as usize) {
                    work(p as usize);
                }
            });
        }
        for &p in &irr.points {
            work(p as usize);
        }
    }

    /// Calls `f(node, S, ∇S)` for the nodes of a point with stencil `s`.
    #[inline(always)]
    fn for_nodes(levels: &[Level], irr: &Irregular, s: &Stencil, mut f: impl FnMut(usize, f64, Vec2)) {
        if s.irregular != REGULAR {
            if s.irregular == ELSEWHERE {
                return;
            }
            let r = s.irregular as usize;
            for &(n, w, g) in &irr.entries[irr.offsets[r]..irr.offsets[r + 1]] {
                f(n as usize, w, g);
            }
            return;
        }
        let lev = &levels[s.level as usize];
        let sh = &lev.shape;
        let cols = Self::axis_nodes(s.first[0], sh.nx, sh.periodic[0]);
        let rows = Self::axis_nodes(s.first[1], sh.ny, sh.periodic[1]);
        for (&(sy, dy), &row) in s.wy.iter().zip(&rows) {
            if row == usize::MAX {
                continue;
            }
            let base = lev.offset + row * sh.nx;
            for (&(sx, dx), &col) in s.wx.iter().zip(&cols) {
                let w = sx * sy;
                if col == usize::MAX || (w == 0.0 && dx * sy == 0.0 && sx * dy == 0.0) {
                    continue;
                }
                f(base + col, w, Vec2::new(dx * sy, sx * dy));
            }
        }
    }

    /// Grid to one point with stencil `s`: the FLIP increment Σ S (v_new − v_old), the grid
    /// velocity Σ S v_new, and whether one of `pic` (`Solver::pic_nodes`; empty: none) carries
    /// weight, in which case the point takes the grid velocity.
    #[inline(always)]
    fn grid_to_point(
        levels: &[Level],
        irr: &Irregular,
        s: &Stencil,
        v_new: &[Vec2],
        v_old: &[Vec2],
        pic: &[bool],
    ) -> (Vec2, Vec2, bool) {
        let (mut dv, mut vg, mut prescribed) = (Vec2::ZERO, Vec2::ZERO, false);
        Self::for_nodes(levels, irr, s, |n, w, _| {
            dv += (v_new[n] - v_old[n]) * w;
            vg += v_new[n] * w;
            prescribed |= w > 0.0 && pic.get(n).copied().unwrap_or(false);
        });
        (dv, vg, prescribed)
    }

    /// The velocity gradients Σ v_i ⊗ ∇S_i of a regular point with the weights of its stencil
    /// `s` and with those of `mid` (the same nodes, the weights at the middle of its path), each
    /// summed over the nodes and in the order of `for_nodes`, and whether every node `mid`
    /// weights has more mass than `cutoff`: one pass over the nodes for the three.
    #[inline(always)]
    fn gradients_at_start_and_middle(
        levels: &[Level],
        s: &Stencil,
        mid: &Stencil,
        vel: &[Vec2],
        mass: &[f64],
        cutoff: f64,
    ) -> (Mat2, Mat2, bool) {
        debug_assert!(s.irregular == REGULAR && s.first == mid.first && s.level == mid.level);
        let lev = &levels[s.level as usize];
        let sh = &lev.shape;
        let cols = Self::axis_nodes(s.first[0], sh.nx, sh.periodic[0]);
        let rows = Self::axis_nodes(s.first[1], sh.ny, sh.periodic[1]);
        let (mut l, mut l_mid, mut massive) = (Mat2::ZERO, Mat2::ZERO, true);
        // (a node `for_nodes` skips for a stencil adds nothing to its sum)
        let weighs = |w: f64, g: Vec2| !(w == 0.0 && g.x == 0.0 && g.y == 0.0);
        for (b, &row) in rows.iter().enumerate() {
            if row == usize::MAX {
                continue;
            }
            let base = lev.offset + row * sh.nx;
            for (a, &col) in cols.iter().enumerate() {
                if col == usize::MAX {
                    continue;
                }
                let n = base + col;
                let v = vel[n];
                let ((sx, dx), (sy, dy)) = (s.wx[a], s.wy[b]);
                let grad = Vec2::new(dx * sy, sx * dy);
                if weighs(sx * sy, grad) {
                    l += Mat2::from_cols(v * grad.x, v * grad.y);
                }
                let ((sx, dx), (sy, dy)) = (mid.wx[a], mid.wy[b]);
                let grad = Vec2::new(dx * sy, sx * dy);
                if weighs(sx * sy, grad) {
                    massive &= mass[n] > cutoff;
                    l_mid += Mat2::from_cols(v * grad.x, v * grad.y);
                }
            }
        }
        (l, l_mid, massive)
    }

    /// The three node indices along one axis from `first` on a level of `n` nodes, wrapped when
    /// `periodic`; `usize::MAX` for a node outside a non-periodic level.
    #[inline(always)]
    fn axis_nodes(first: i64, n: usize, periodic: bool) -> [usize; 3] {
        let n = n as i64;
        if first >= 0 && first + 2 < n {
            let f = first as usize;
            return [f, f + 1, f + 2];
        }
        let one = |k: i64| {
            if periodic {
                k.rem_euclid(n) as usize
            } else if (0..n).contains(&k) {
                k as usize
            } else {
                usize::MAX
            }
        };
        [one(first), one(first + 1), one(first + 2)]
    }

    /// The stress at `x` interpolated from the nodes (mass-weighted nodal averages of the point
    /// stresses of the last step, bilinear in the cell of the finest level at `x`, over the
    /// corners that carry mass), eV/Å²; zero where no node has mass. Needs
    /// `track_nodal_stress`. With a share, right only where this process holds the nodes
    /// around `x` exactly: [`Solver::stresses_at`] gives the numbers of one process everywhere.
    pub fn stress_at(&self, x: Vec2) -> Sym2 {
        let g = &self.grid;
        assert!(self.track_nodal_stress && !g.stress_mass.is_empty(), "stress_at needs track_nodal_stress");
        self.stress_from(&g.hat_weights(x), |n| (g.mass[n], g.stress_mass[n]))
    }

    /// [`Solver::stress_at`] every place of `xs`, into `out` (eV/Å²). With a share, the nodes'
    /// masses and stresses come from their owners, so that every process gets the numbers of
    /// one process (every process of the share must call it with the same places at the same
    /// step).
    pub fn stresses_at(&mut self, xs: &[Vec2], out: &mut Vec<Sym2>) {
        out.clear();
        let Some(mut share) = self.share.take() else {
            out.extend(xs.iter().map(|&x| self.stress_at(x)));
            return;
        };
        let g = &self.grid;
        assert!(self.track_nodal_stress && !g.stress_mass.is_empty(), "stresses_at needs track_nodal_stress");
        let weights: Vec<HatWeights> = xs.iter().map(|&x| g.hat_weights(x)).collect();
        let mut nodes: Vec<u32> =
            weights.iter().flat_map(|(w, count)| w[..*count].iter().map(|&(n, _)| n as u32)).collect();
        nodes.sort_unstable();
        nodes.dedup();
        let mut numbers: Vec<f64> = nodes
            .iter()
            .flat_map(|&n| {
                let (m, s) = (g.mass[n as usize], g.stress_mass[n as usize]);
                [m, s.xx, s.yy, s.xy]
            })
            .collect();
        share.share_node_numbers(&nodes, 4, &mut numbers);
        self.share = Some(share);
        let node = |n: usize| {
            let k = nodes.binary_search(&(n as u32)).expect("a node of the places");
            let e = &numbers[4 * k..4 * k + 4];
            (e[0], Sym2 { xx: e[1], yy: e[2], xy: e[3] })
        };
        out.extend(weights.iter().map(|w| self.stress_from(w, node)));
    }

    /// The stress at a place of grid functions `(weights, count)` from the nodes' masses and
    /// mass-weighted stresses `node(n)` (see [`Solver::stress_at`]).
    fn stress_from(&self, (weights, count): &HatWeights, node: impl Fn(usize) -> (f64, Sym2)) -> Sym2 {
        let (mut sum, mut wsum) = (Sym2::ZERO, 0.0);
        for &(n, w) in &weights[..*count] {
            let (m, ms) = node(n);
            if m > self.mass_cutoff {
                sum += ms * (w / m);
                wsum += w;
            }
        }
        if wsum > 0.0 { sum * (1.0 / wsum) } else { Sym2::ZERO }
    }

    /// Changes the points with `edit` (their state: a displacement, a stress added; not their
    /// number). With a share every process must call it at the same step with the same
    /// `edit`: every point's state is gathered first ([`Solver::synchronize_points`]), so that
    /// each process edits all of them alike, and their places in the coming step are made
    /// again from where the edit put them.
    pub fn edit_points(&mut self, edit: impl FnOnce(&mut Points)) {
        self.synchronize_points();
        let n = self.points.len();
        edit(&mut self.points);
        assert_eq!(self.points.len(), n, "an edit keeps the points");
        if let Some(mut share) = self.share.take() {
            for p in 0..n {
                share.next_place[p] = self.place_at(&share, self.points.x[p], self.points.level[p]);
            }
            self.share = Some(share);
        }
    }

    /// The weights (global node, S_ip, ∇S_ip) of every point at the current positions, after
    /// splitting the points that entered a finer level (for checks and diagnostics).
    pub fn point_weights(&mut self) -> Vec<Vec<(usize, f64, Vec2)>> {
        self.refine_points();
        self.compute_stencils();
        self.stencils
            .iter()
            .map(|s| {
                let mut w = Vec::new();
                Self::for_nodes(&self.grid.levels, &self.irregular, s, |n, s, g| w.push((n, s, g)));
                w
            })
            .collect()
    }

    /// Mass and momentum to the grid; nodal velocities (empty and fixed nodes at rest).
    /// With `with_forces`, the nodal forces of `map_forces` are mapped in the same pass.
    fn map_momentum(&mut self, with_forces: bool) {
        let n_nodes = self.grid.node_count();
        if self.track_nodal_stress && self.grid.stress_mass.len() != n_nodes {
            self.grid.stress_mass = vec![Sym2::ZERO; n_nodes];
        }
        self.grid.reset();
        let track = self.track_nodal_stress;
        let (grid, pts, irr) = (&mut self.grid, &self.points, &self.irregular);
        let levels = &grid.levels;
        let (mass, mom, force, stress, stencils) = (
            SharedMut::new(&mut grid.mass),
            SharedMut::new(&mut grid.momentum),
            SharedMut::new(&mut grid.force),
            SharedMut::new(&mut grid.stress_mass),
            &self.stencils,
        );
        let computes = self.share.as_ref().map_or(&[][..], |s| &s.computes_bucket[..]);
        Self::for_points_striped(&self.stripes, irr, computes, |p| {
            let (m, v) = (pts.mass[p], pts.v[p]);
            if track {
                let ms = pts.stress[p] * m;
                // SAFETY: stripes of one colour touch disjoint node rows (see STRIPE_ROWS).
                Self::for_nodes(levels, irr, &stencils[p], |n, w, _| unsafe { *stress.get(n) += ms * w });
            }
            if with_forces {
                let (a, sig, ext) = (pts.area[p], pts.stress[p], pts.external_force[p]);
                Self::for_nodes(levels, irr, &stencils[p], |n, w, grad| {
                    // SAFETY: stripes of one colour touch disjoint node rows (see STRIPE_ROWS).
                    unsafe {
                        *mass.get(n) += w * m;
                        *mom.get(n) += v * (w * m);
                        *force.get(n) += ext * w - sig.dot(grad) * a;
                    }
                });
            } else {
                Self::for_nodes(levels, irr, &stencils[p], |n, w, _| {
                    // SAFETY: as above.
                    unsafe {
                        *mass.get(n) += w * m;
                        *mom.get(n) += v * (w * m);
                    }
                });
            }
        });
        // (a maximum is exact in any order)
        let heaviest = match self.share.as_mut() {
            None => grid.mass.par_iter().with_min_len(NODE_CHUNK).copied().reduce(|| 0.0, f64::max),
            Some(share) => {
                // the nodes others read, from their owners, with each process's heaviest exact node
                let g = &*grid;
                share.gather_nodes(5, &[share.exact_max(&g.mass)], |n, out| {
                    out.extend([g.mass[n], g.momentum[n].x, g.momentum[n].y, g.force[n].x, g.force[n].y]);
                });
                let maxima = share.scatter_nodes(5, 1, |n, d| {
                    grid.mass[n] = d[0];
                    grid.momentum[n] = Vec2::new(d[1], d[2]);
                    grid.force[n] = Vec2::new(d[3], d[4]);
                });
                maxima.into_iter().fold(0.0, f64::max)
            }
        };
        self.mass_cutoff = heaviest * self.small_mass_fraction;
        self.nodal_velocities();
    }

    /// Nodal velocities from nodal momenta; fixed nodes at their prescribed velocity, empty ones
    /// at rest.
    fn nodal_velocities(&mut self) {
        let (grid, cutoff) = (&mut self.grid, self.mass_cutoff);
        grid.velocity
            .par_iter_mut()
            .with_min_len(NODE_CHUNK)
            .zip(grid.mass.par_iter().zip(grid.momentum.par_iter()))
            .zip(grid.fixed.par_iter().zip(grid.fixed_velocity.par_iter()))
            .for_each(|((v, (&m, p)), (&fixed, &vf))| *v = Self::node_velocity(fixed, vf, m, *p, cutoff));
    }

    /// A node's velocity (Å/ps): `prescribed` if `fixed`, else momentum `p` over mass `m`, at
    /// rest at a mass not over `cutoff`.
    #[inline]
    fn node_velocity(fixed: bool, prescribed: Vec2, m: f64, p: Vec2, cutoff: f64) -> Vec2 {
        if fixed {
            prescribed
        } else if m > cutoff {
            p / m
        } else {
            Vec2::ZERO
        }
    }

    /// Nodal forces: internal f_i = −Σ_p A_p σ_p·∇S_ip plus the prescribed external point forces
    /// Σ_p S_ip F_p.
    fn map_forces(&mut self) {
        let (grid, pts, irr) = (&mut self.grid, &self.points, &self.irregular);
        let levels = &grid.levels;
        let (force, stencils) = (SharedMut::new(&mut grid.force), &self.stencils);
        assert!(self.share.is_none(), "a shared continuum runs the MUSL scheme alone");
        Self::for_points_striped(&self.stripes, irr, &[], |p| {
            let (a, sig, ext) = (pts.area[p], pts.stress[p], pts.external_force[p]);
            Self::for_nodes(levels, irr, &stencils[p], |n, w, grad| {
                // SAFETY: stripes of one colour touch disjoint node rows (see STRIPE_ROWS).
                unsafe { *force.get(n) += ext * w - sig.dot(grad) * a };
            });
        });
    }

    /// Stress, deformation gradient and area from the nodal velocities `grid.velocity`.
    /// Sets the stress every point carries on top of its elastic one (eV/Å² per layer; see
    /// the field `thermal_stress`): the points' stresses change by the difference at once.
    pub fn set_thermal_stress(&mut self, stress: Sym2) {
        let change = stress - self.thermal_stress;
        self.thermal_stress = stress;
        self.points.stress.par_iter_mut().with_min_len(POINT_CHUNK).for_each(|s| *s += change);
    }

    /// The stress every point carries on top of its elastic one, eV/Å² per layer.
    pub fn thermal_stress(&self) -> Sym2 {
        self.thermal_stress
    }

    /// The stresses from the nodal velocities of the step. With `centred` (the points have moved
    /// over the step, from `x_start`), the strain increment of a point whose stencil lies on one
    /// level comes from the velocity gradient at the middle of its path, not at its start: summed
    /// start-of-step increments exceed the strain of the motion by half its quadratic variation,
    /// so that noisy nodal velocities (the thermal motion atoms hand to a coupled continuum) pump
    /// a spurious expansion into the strains, which the midpoint cancels.
    fn update_stress(&mut self, dt: f64, centred: bool) {
        let (grid, irr) = (&self.grid, &self.irregular);
        let levels = &grid.levels;
        let (vel, mass, cutoff) = (&grid.velocity, &grid.mass, self.mass_cutoff);
        let mat = self.material;
        let hyper = self.hyperelastic.as_deref();
        // viscous stress per unit strain rate, eV/Å² · ps
        let eta2 = 2.0 * mat.density * self.viscosity_a2_per_ps * nanoindent_core::units::MVV_TO_EV;
        let thermal = self.thermal_stress;
        // (with a share, only the points this process computes)
        let active = self.share.as_ref().map(|s| &s.active[..]);
        let pts = &mut self.points;
        let (x_now, x_start, half_width) = (&pts.x, &self.x_start, &pts.half_width);
        let centred = centred && x_start.len() == x_now.len();
        pts.stress
            .par_iter_mut()
            .with_min_len(POINT_CHUNK)
            .zip(pts.viscous_stress.par_iter_mut())
            .zip(pts.strain.par_iter_mut())
            .zip(pts.def_grad.par_iter_mut())
            .zip(pts.area.par_iter_mut())
            .zip(pts.area0.par_iter())
            .zip(self.stencils.par_iter().enumerate())
            .for_each(|((((((sig, visc), eps), f), area), &a0), (p, s))| {
                if active.is_some_and(|a| !a[p]) {
                    return;
                }
                let gradient = |st: &Stencil| {
                    let mut l = Mat2::ZERO;
                    Self::for_nodes(levels, irr, st, |n, _, grad| {
                        let v = vel[n];
                        l += Mat2::from_cols(v * grad.x, v * grad.y);
                    });
                    l
                };
                // the deformation gradient with the gradient at the start of the path (the exact
                // Jacobian of the position update, which uses the start's weights); the strain
                // increment with the one at its middle (Hughes & Winget's midpoint rule), on the
                // same nodes and only if all of them carry mass (an empty node's velocity is no
                // velocity of the material)
                let mut mid = None;
                if centred && s.irregular == REGULAR {
                    let g = &levels[s.level as usize].shape;
                    let x = (x_start[p] + x_now[p]) * 0.5;
                    let (fx, wx) = stencil(x.x, g.origin.x, g.h, half_width[p]);
                    let (fy, wy) = stencil(x.y, g.origin.y, g.h, half_width[p]);
                    if [fx, fy] == s.first {
                        mid = Some(Stencil { wx, wy, ..*s });
                    }
                }
                let (l, l_mid) = match mid {
                    Some(mid) => {
                        let (l, l_mid, massive) =
                            Self::gradients_at_start_and_middle(levels, s, &mid, vel, mass, cutoff);
                        (l, if massive { l_mid } else { l })
                    }
                    None => {
                        let l = gradient(s);
                        (l, l)
                    }
                };
                let de = Sym2::sym(l_mid) * dt;
                *eps += de;
                *f = (Mat2::IDENTITY + l * dt) * *f;
                *area = f.determinant() * a0;
                let viscous = if eta2 > 0.0 { Sym2::sym(l_mid) * eta2 } else { Sym2::ZERO };
                match hyper {
                    Some(h) => *sig = h.energy_and_stress(*f).1 + viscous + thermal,
                    None => *sig += mat.stress_increment(de) + (viscous - *visc),
                }
                *visc = viscous;
            });
    }

    /// One step of `dt` ps.
    pub fn step(&mut self, dt: f64) {
        assert!(self.share.is_none() || self.scheme == Scheme::Musl, "a shared continuum runs the MUSL scheme");
        self.refine_points();
        self.compute_stencils();
        if self.scheme == Scheme::Usf {
            self.map_momentum(false);
            self.update_stress(dt, false);
            self.map_forces();
        } else {
            // (USL and MUSL take the strain increment at the middle of the points' paths)
            self.x_start.clone_from(&self.points.x);
            // the stresses of the start of the step: forces in the same pass
            self.map_momentum(true);
        }
        // momentum update; nodal accelerations (v_new − v_old)/Δt
        let accel = FORCE_OVER_MASS_TO_A_PER_PS2;
        let (cutoff, damping) = (self.mass_cutoff, self.damping_per_ps);
        let n_nodes = self.grid.mass.len();
        let mut v_new = std::mem::take(&mut self.v_new);
        v_new.clear();
        v_new.resize(n_nodes, Vec2::ZERO);
        let (gr, node_damping) = (&self.grid, &self.node_damping);
        v_new.par_iter_mut().enumerate().with_min_len(NODE_CHUNK).for_each(|(n, vn)| {
            let m = gr.mass[n];
            if gr.fixed[n] {
                *vn = gr.fixed_velocity[n];
            } else if m > cutoff {
                let alpha = if node_damping.is_empty() { damping } else { node_damping[n] };
                *vn = gr.velocity[n] * (1.0 - alpha * dt) + gr.force[n] * (accel * dt / m);
            }
        });
        self.contact(&mut v_new, dt);
        // grid to points: FLIP velocity, positions with the new nodal velocities
        let keep = Self::path_keep(self.path_smoothing_ps, dt);
        if self.scheme == Scheme::Musl {
            // and, in the same pass, the updated point momenta back to the grid (weights of the
            // start of the step)
            let (grid, irr) = (&mut self.grid, &self.irregular);
            grid.momentum.par_iter_mut().with_min_len(NODE_CHUNK).for_each(|p| *p = Vec2::ZERO);
            let (levels, v_old) = (&grid.levels, &grid.velocity);
            let vn = &v_new;
            let pic = &self.pic_nodes;
            let pts = &mut self.points;
            let mass = &pts.mass;
            let (mom, pv, px, ppath, stencils) = (
                SharedMut::new(&mut grid.momentum),
                SharedMut::new(&mut pts.v),
                SharedMut::new(&mut pts.x),
                SharedMut::new(&mut pts.path_velocity),
                &self.stencils,
            );
            let computes = self.share.as_ref().map_or(&[][..], |s| &s.computes_bucket[..]);
            Self::for_points_striped(&self.stripes, irr, computes, |p| {
                let s = &stencils[p];
                let (dv, vg, prescribed) = Self::grid_to_point(levels, irr, s, vn, v_old, pic);
                // SAFETY: each point is visited once; stripes of one colour touch disjoint node
                // rows (see STRIPE_ROWS).
                unsafe {
                    let v = pv.get(p);
                    *v = if prescribed { vg } else { *v + dv };
                    *px.get(p) += Self::path_step(ppath.get(p), vg, keep) * dt;
                    let mv = *v * mass[p];
                    Self::for_nodes(levels, irr, s, |n, w, _| *mom.get(n) += mv * w);
                }
            });
        } else {
            let (levels, irr) = (&self.grid.levels, &self.irregular);
            let (v_old, pic) = (&self.grid.velocity, &self.pic_nodes);
            let vn = &v_new;
            let pts = &mut self.points;
            pts.v
                .par_iter_mut()
                .with_min_len(POINT_CHUNK)
                .zip(pts.x.par_iter_mut())
                .zip(pts.path_velocity.par_iter_mut())
                .zip(self.stencils.par_iter())
                .for_each(|(((v, x), path), s)| {
                    let (dv, vg, prescribed) = Self::grid_to_point(levels, irr, s, vn, v_old, pic);
                    *v = if prescribed { vg } else { *v + dv };
                    *x += Self::path_step(path, vg, keep) * dt;
                });
        }
        match self.scheme {
            Scheme::Usf => {}
            Scheme::Usl => {
                std::mem::swap(&mut self.grid.velocity, &mut v_new);
                self.update_stress(dt, true);
            }
            Scheme::Musl => {
                let counts = self.share.is_some().then(|| self.exchange_momenta());
                self.nodal_velocities();
                if let Some(share) = &self.share {
                    // (the read nodes no point of this process reads: their owners' velocities)
                    for &(n, v) in share.read_velocities() {
                        self.grid.velocity[n as usize] = v;
                    }
                }
                self.update_stress(dt, true);
                if let Some(counts) = counts {
                    self.hand_over_points(&counts);
                }
            }
        }
        self.v_new = v_new;
    }

    /// With a share, after the points have moved: their places in the next step, the points to
    /// hand over, and from their owners the re-mapped momenta of the nodes others' points read
    /// and the velocities of the other read nodes; returns every rank's number of points to hand
    /// over.
    fn exchange_momenta(&mut self) -> Vec<usize> {
        let mut share = self.share.take().expect("a share");
        let pts = &self.points;
        share.handing.clear();
        for p in 0..pts.len() {
            if share.active[p] {
                let next = self.next_place(&share, p);
                share.next_place[p] = next;
                if share.hands_over(share.place[p], next) {
                    share.handing.push(p as u32);
                }
            }
        }
        let (g, cutoff) = (&mut self.grid, self.mass_cutoff);
        let velocity =
            |n: usize| Self::node_velocity(g.fixed[n], g.fixed_velocity[n], g.mass[n], g.momentum[n], cutoff);
        let momentum = |n: usize, out: &mut Vec<f64>| out.extend(g.momentum[n].to_array());
        share.gather_nodes_and_read(2, &[share.handing.len() as f64], momentum, Some(&velocity));
        let counts = share.scatter_nodes(2, 1, |n, d| g.momentum[n] = Vec2::new(d[0], d[1]));
        self.share = Some(share);
        counts.into_iter().map(|c| c as usize).collect()
    }

    /// With a share, after the step: hands the points that move to where another process
    /// computes them to it (`counts[r]` from rank r); a process keeps the state of the points it
    /// computes in the next step.
    fn hand_over_points(&mut self, counts: &[usize]) {
        let mut share = self.share.take().expect("a share");
        let rank = share.rank;
        for p in 0..self.points.len() {
            share.current[p] = share.active[p] && share.computes(share.next_place[p], rank);
        }
        if counts.iter().any(|&c| c > 0) {
            let handing = std::mem::take(&mut share.handing);
            let pts = &self.points;
            share.gather_points(&handing, counts, PACKED_LEN, |p, out| pts.pack(p, out));
            share.handing = handing;
            self.take_points(&mut share);
        }
        self.share = Some(share);
    }

    /// Takes the points another process handed over in `share` that this process computes in
    /// the next step.
    fn take_points(&mut self, share: &mut ContinuumShare) {
        let mut taken = Vec::new();
        for (p, d) in share.scattered_points(PACKED_LEN) {
            // (x and the level are numbers 0, 1 and 25 of a packed point)
            let next = self.place_at(share, Vec2::new(d[0], d[1]), d[25] as u8);
            if share.computes(next, share.rank) {
                self.points.unpack(p, d);
                taken.push((p, next));
            }
        }
        for (p, next) in taken {
            share.current[p] = true;
            share.next_place[p] = next;
        }
    }

    /// [`Solver::place_at`] the position of point `p` after its move in this step: for a point
    /// with a tensor-product stencil that keeps its level and its first nodes (most do: a point
    /// moves a small part of a cell in a step), its place in this step, without looking it up.
    fn next_place(&self, share: &ContinuumShare, p: usize) -> u32 {
        let (x, level, st) = (self.points.x[p], self.points.level[p], &self.stencils[p]);
        if st.irregular == REGULAR {
            let grid = &self.grid;
            let k = if grid.levels.len() > 1 { grid.level_at(x) } else { 0 };
            let g = &grid.levels[k].shape;
            let first = [first_node(x.x, g.origin.x, g.h), first_node(x.y, g.origin.y, g.h)];
            if k == st.level as usize && level as usize >= k && first == st.first {
                debug_assert_eq!(share.place[p], self.place_at(share, x, level), "point {p}");
                return share.place[p];
            }
        }
        self.place_at(share, x, level)
    }

    /// Where the work of a point at `x` made for level `level` runs in a step
    /// from here: its bucket, the ranks of its reach at a level interface
    /// ([`Solver::interface_place`]), or everywhere (on a level every process runs whole, or
    /// when it is about to split). Decided as `refine_points` and `compute_stencils` decide.
    fn place_at(&self, share: &ContinuumShare, x: Vec2, level: u8) -> u32 {
        let grid = &self.grid;
        let multilevel = grid.levels.len() > 1;
        let k = if multilevel { grid.level_at(x) } else { 0 };
        if (level as usize) < k {
            return EVERYWHERE;
        }
        let g = &grid.levels[k].shape;
        let (fx, fy) = (first_node(x.x, g.origin.x, g.h), first_node(x.y, g.origin.y, g.h));
        if multilevel && !Self::regular_stencil(grid, &self.regular_from, k, [fx, fy]) {
            return Self::interface_place(grid, share, x, k);
        }
        share.place_of_bucket(Stripes::bucket(&self.stripes.levels, &grid.levels, k, fy))
    }

    /// The place of a point at a level interface at `x` on level `k`: the ranks that own a node
    /// row within its reach (`INTERFACE_REACH_CELLS`) on the levels its composite weights can
    /// reach ([`reachable_levels`]).
    fn interface_place(grid: &Grid, share: &ContinuumShare, x: Vec2, k: usize) -> u32 {
        Self::interface_place_over(grid, share, x, x, k)
    }

    /// As [`Solver::interface_place`] for all points on level `k` in the box `lo..hi` (Å).
    fn interface_place_over(grid: &Grid, share: &ContinuumShare, lo: Vec2, hi: Vec2, k: usize) -> u32 {
        let reach = Vec2::splat(INTERFACE_REACH_CELLS * grid.levels[k].shape.h);
        let (lo, hi) = (lo - reach, hi + reach);
        share.interface_place(reachable_levels(grid, k, lo, hi).map(|l| {
            let s = &grid.levels[l].shape;
            let row = |y: f64| ((y - s.origin.y) / s.h).floor().clamp(0.0, (s.ny - 1) as f64) as usize;
            (l, row(lo.y), row(hi.y) + 1)
        }))
    }

    /// Per node: whether it lies within reach of a place where a point at a level interface
    /// can be (a point whose stencil on its level is not regular there) that more than one
    /// rank of `share` computes, on the levels its composite weights can reach: the nodes
    /// such points may read that another process owns (a point one rank computes reads only
    /// nodes it owns). With no share, every such place.
    fn interface_nodes(&mut self, share: Option<&ContinuumShare>) -> Vec<bool> {
        let mut near = vec![false; self.grid.node_count()];
        if self.grid.levels.len() < 2 {
            return near;
        }
        self.tabulate_regular();
        let grid = &self.grid;
        let last = grid.levels.len() - 1;
        for k in 0..=last {
            let s = grid.levels[k].shape;
            let (region, child) = (grid.levels[k].bounds(), (k < last).then(|| grid.levels[k + 1].bounds()));
            let reach = INTERFACE_REACH_CELLS * s.h;
            for fy in -1..s.ny as i64 {
                for fx in -1..s.nx as i64 {
                    if Self::regular_stencil(grid, &self.regular_from, k, [fx, fy]) {
                        continue;
                    }
                    // where a point with this first node is (`first_node`): within half a cell
                    // either side of the node after it
                    let lo = s.origin + Vec2::new(fx as f64 + 0.5, fy as f64 + 0.5) * s.h;
                    let hi = lo + Vec2::splat(s.h);
                    let in_region = k == 0 || box_meets(lo, hi, region);
                    if !in_region || child.is_some_and(|c| box_inside(lo, hi, c)) {
                        continue;
                    }
                    if share.is_some_and(|sh| sh.one_rank(Self::interface_place_over(grid, sh, lo, hi, k))) {
                        continue;
                    }
                    let (lo, hi) = (lo - Vec2::splat(reach), hi + Vec2::splat(reach));
                    for l in reachable_levels(grid, k, lo, hi) {
                        let t = &grid.levels[l];
                        let sh = t.shape;
                        let index = |v: f64, o: f64| ((v - o) / sh.h).floor() as i64;
                        let (i0, i1) = (index(lo.x, sh.origin.x), index(hi.x, sh.origin.x) + 1);
                        let (j0, j1) = (index(lo.y, sh.origin.y), index(hi.y, sh.origin.y) + 1);
                        for j in j0..=j1 {
                            for i in i0..=i1 {
                                if let Some(n) = sh.index(i, j) {
                                    near[t.offset + n] = true;
                                }
                            }
                        }
                    }
                }
            }
        }
        near
    }

    /// Shares the work of the coming steps among the processes of `comm` ([`ContinuumShare`],
    /// `docs/parallel.md`), with the same results as one process; returns false (and runs all
    /// the work) when it cannot: with one process, or another scheme than MUSL. With the nodal
    /// stresses tracked, each process maps those of the points it computes, and
    /// [`Solver::stresses_at`] reads them from the nodes' owners; a rigid indenter's force comes
    /// from the contact nodes' owners. With `count_stripe_before` the levels are cut where the
    /// largest work of a process is smallest with the stripe before its own on each level
    /// counted (which it computes too); otherwise where its own stripes' work is balanced.
    pub fn share_among(&mut self, comm: std::sync::Arc<dyn Comm>, count_stripe_before: bool) -> bool {
        self.share = None;
        if comm.size() < 2 || self.scheme != Scheme::Musl {
            return false;
        }
        self.refine_points();
        self.compute_stencils();
        let st = &self.stripes;
        let mut work = vec![Vec::new(); self.grid.levels.len()];
        let mut cuttable = Vec::new();
        for (k, &(first, n, serial)) in st.levels.iter().enumerate() {
            work[k] = (first..first + n).map(|b| st.offsets[b + 1] - st.offsets[b]).collect();
            cuttable.push(!serial && !self.grid.levels[k].shape.periodic[1]);
        }
        let levels: Vec<_> = self.grid.levels.iter().map(|l| l.shape).collect();
        let interface_y: Vec<f64> = self.irregular.points.iter().map(|&p| self.points.x[p as usize].y).collect();
        let mut share =
            ContinuumShare::new(comm, &levels, &cuttable, &work, &interface_y, self.points.len(), count_stripe_before);
        share.hand_over_too(&self.interface_nodes(Some(&share)));
        // (the points at level interfaces run where their places say from the first step)
        for &p in &self.irregular.points {
            let p = p as usize;
            share.next_place[p] =
                Self::interface_place(&self.grid, &share, self.points.x[p], self.stencils[p].level as usize);
        }
        self.share = Some(share);
        true
    }

    /// With a share: the nodes `nodes` flags (one flag per node) get their masses, momenta and
    /// forces from their owners on every process after each nodal phase from the next step on,
    /// for readers outside the solver that need them there (the superposition's fixed nodes,
    /// which it drives where they carry mass). Without a share, nothing to do.
    pub fn hand_over_nodes(&mut self, nodes: &[bool]) {
        if let Some(share) = self.share.as_mut() {
            share.hand_over_too(nodes);
        }
    }

    /// The points' kinetic energy, eV ([`Points::kinetic_energy`]); with a share, of the
    /// velocities from the processes that hold them (every process of the share must call it at
    /// the same step).
    pub fn points_kinetic_energy(&mut self) -> f64 {
        let Some(mut share) = self.share.take() else { return self.points.kinetic_energy() };
        let send = share.owned_points();
        let counts = share.point_counts(send.len());
        let mut v = self.points.v.clone();
        let pts = &self.points;
        share.gather_points(&send, &counts, 2, |p, out| out.extend([pts.v[p].x, pts.v[p].y]));
        for (p, d) in share.scattered_points(2) {
            v[p] = Vec2::new(d[0], d[1]);
        }
        self.share = Some(share);
        Points::kinetic_energy_of(&v, &self.points.mass)
    }

    /// With a share: hands every point's state from the process that holds it to all, so that
    /// every process holds every point (for output and checkpoints; the steps after it share
    /// the work again). Every process of the share must call it at the same step.
    pub fn synchronize_points(&mut self) {
        let Some(mut share) = self.share.take() else { return };
        let send = share.owned_points();
        let counts = share.point_counts(send.len());
        if counts.iter().any(|&c| c > 0) {
            let pts = &self.points;
            share.gather_points(&send, &counts, PACKED_LEN, |p, out| pts.pack(p, out));
            let mut places = Vec::new();
            for (p, d) in share.scattered_points(PACKED_LEN) {
                self.points.unpack(p, d);
                places.push((p, self.place_at(&share, self.points.x[p], d[25] as u8)));
            }
            for (p, next) in places {
                share.next_place[p] = next;
            }
        }
        share.current.iter_mut().for_each(|c| *c = true);
        self.share = Some(share);
    }

    /// The share of its old path velocity a point keeps in a step of `dt` ps with the smoothing
    /// time `smoothing_ps` (0: none, the path follows the grid velocity of the step).
    fn path_keep(smoothing_ps: f64, dt: f64) -> f64 {
        if smoothing_ps > 0.0 { (1.0 - dt / smoothing_ps).max(0.0) } else { 0.0 }
    }

    /// Updates a point's path velocity with the grid velocity `vg` of this step, keeping the share
    /// `keep` of the old one, and returns it.
    #[inline]
    fn path_step(path: &mut Vec2, vg: Vec2, keep: f64) -> Vec2 {
        *path = if keep > 0.0 { *path * keep + vg * (1.0 - keep) } else { vg };
        *path
    }

    /// Rigid contact on the grid: a node with mass that lies inside the indenter (at its
    /// end-of-step position) and whose velocity still moves into it, (v − v_ind)·n < 0 along the
    /// outward normal n, loses that normal part (perfectly inelastic contact: the grid then
    /// carries the contact into both the point motion and the strain). The force on the indenter
    /// is −Σ m Δv/Δt over the nodes in order. With a share, every process takes each node's
    /// term from its owner (the nodes inside the indenter are the same on all, their masses and
    /// velocities exact only there), so every process sums the serial force.
    fn contact(&mut self, v_new: &mut [Vec2], dt: f64) {
        self.indenter_force = Vec2::ZERO;
        let Some(ind) = self.indenter else { return };
        let (g, cutoff) = (&self.grid, self.mass_cutoff);
        // the free nodes inside the indenter, and each one's term of the force (flag 1 if it has one)
        let (nodes, terms) = (&mut self.contact_nodes, &mut self.contact_terms);
        nodes.clear();
        terms.clear();
        for lev in &g.levels {
            let s = lev.shape;
            for j in 0..s.ny {
                for i in 0..s.nx {
                    let n = lev.offset + i + s.nx * j;
                    if g.fixed[n] {
                        continue;
                    }
                    let x = s.node_position(i, j);
                    if x.y < ind.tip.y {
                        continue;
                    }
                    let Some((_, normal)) = ind.shape.penetration(ind.tip, x) else { continue };
                    nodes.push(n as u32);
                    let m = g.mass[n];
                    let offset = self
                        .contact_velocity_offset
                        .binary_search_by_key(&(n as u32), |e| e.0)
                        .map_or(Vec2::ZERO, |k| self.contact_velocity_offset[k].1);
                    let approach = (v_new[n] + offset - ind.velocity).dot(normal);
                    if m > cutoff && approach < 0.0 {
                        let dv = -normal * approach;
                        v_new[n] += dv;
                        let f = dv * (m / dt * MVV_TO_EV);
                        terms.extend([1.0, f.x, f.y]);
                    } else {
                        terms.extend([0.0, 0.0, 0.0]);
                    }
                }
            }
        }
        if let Some(share) = self.share.as_mut() {
            share.share_node_numbers(nodes, 3, terms);
        }
        let mut total = Vec2::ZERO;
        for t in terms.chunks_exact(3).filter(|t| t[0] != 0.0) {
            total -= Vec2::new(t[1], t[2]);
        }
        self.indenter_force = total;
    }

    /// Strain energy Σ_p A0_p ½ σ_p:ε_p, eV (of every point as this process holds it: with a
    /// share, [`Solver::points_strain_energy`]).
    pub fn strain_energy(&self) -> f64 {
        (0..self.points.len()).map(|k| self.point_strain_energy(k)).sum()
    }

    /// The strain energy of point `k`, eV.
    fn point_strain_energy(&self, k: usize) -> f64 {
        let p = &self.points;
        match &self.hyperelastic {
            Some(h) => p.area0[k] * h.energy_and_stress(p.def_grad[k]).0,
            None => p.area0[k] * self.material.energy_density(p.strain[k]),
        }
    }

    /// The points' strain energy, eV ([`Solver::strain_energy`]); with a share, of each point's
    /// energy from the process that holds it (every process of the share must call it at the
    /// same step).
    pub fn points_strain_energy(&mut self) -> f64 {
        let Some(mut share) = self.share.take() else { return self.strain_energy() };
        let send = share.owned_points();
        let counts = share.point_counts(send.len());
        // (each point's energy from the one process that holds it: its own, the others' received)
        let mut e = vec![0.0; self.points.len()];
        for &p in &send {
            e[p as usize] = self.point_strain_energy(p as usize);
        }
        share.gather_points(&send, &counts, 1, |p, out| out.push(e[p]));
        for (p, d) in share.scattered_points(1) {
            e[p] = d[0];
        }
        self.share = Some(share);
        e.iter().sum()
    }

    /// Grid mass and momentum sums (after a step's particle-to-grid map), for conservation checks.
    pub fn grid_totals(&mut self) -> (f64, Vec2) {
        self.refine_points();
        self.compute_stencils();
        self.map_momentum(false);
        (self.grid.mass.iter().sum(), self.grid.momentum.iter().fold(Vec2::ZERO, |a, b| a + *b))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::GridShape;

    /// The bounds that the processes' ranges for points at level interfaces, and the nodes they
    /// hand over for them, rest on: the composite weights of such a point reach no node farther
    /// than `INTERFACE_REACH_CELLS` cells of its level along either axis, nor on a level outside
    /// `reachable_levels`, and `interface_nodes` flags all their nodes.
    #[test]
    fn the_weights_of_interface_points_stay_within_their_reach() {
        // regions one coarser cell inside their parents, so that the transitional nodes of the
        // middle level hang from nodes of the coarsest
        let base = GridShape { origin: Vec2::new(-8.0, -8.0), h: 4.0, nx: 17, ny: 16, periodic: [false, false] };
        let regions = [(Vec2::new(8.0, 8.0), Vec2::new(36.0, 48.0)), (Vec2::new(10.0, 10.0), Vec2::new(34.0, 46.0))];
        let grid = Grid::refined(base, &regions).unwrap();
        // a lattice of positions out of step with the cells, each at its level's largest
        // half-width
        let mut points = Points::default();
        for j in 0..200 {
            for i in 0..160 {
                let x = Vec2::new(-7.9 + 0.3137 * i as f64, -7.9 + 0.2917 * j as f64);
                let k = grid.level_at(x);
                points.push(x, 1.0, 1.0, 0.5 * grid.levels[k].shape.h);
                *points.level.last_mut().unwrap() = k as u8;
            }
        }
        let material = LinearElastic { c11: 5.0, c12: 3.0, c66: 1.0, density: 1.0 };
        let mut s = Solver::new(grid, points, material);
        let near = s.interface_nodes(None);
        let weights = s.point_weights();
        assert_eq!(weights.len(), 200 * 160, "no point splits");
        let (mut at_interfaces, mut farthest) = (0, 0.0f64);
        for (p, w) in weights.iter().enumerate() {
            let x = s.points.x[p];
            let k = s.grid.level_at(x);
            let h = s.grid.levels[k].shape.h;
            let interface = s.stencils[p].irregular != REGULAR;
            at_interfaces += usize::from(interface);
            for &(n, _, _) in w {
                let d = (s.grid.node_position(n) - x).abs() / h;
                farthest = farthest.max(d.max_element());
                assert!(d.max_element() <= INTERFACE_REACH_CELLS, "point {p} at {x} (level {k}) reaches node {n}: {d}");
                let l = s.grid.locate(n).0;
                let reach = Vec2::splat(INTERFACE_REACH_CELLS * h);
                assert!(
                    reachable_levels(&s.grid, k, x - reach, x + reach).any(|m| m == l),
                    "point {p} at {x} (level {k}) reaches level {l}"
                );
                assert!(!interface || near[n], "point {p} at {x} (level {k}): node {n} is not flagged");
            }
        }
        assert!(at_interfaces > 2000, "{at_interfaces} points at level interfaces");
        // (the lattice meets the farthest case: half a cell, a cell of the next level and half
        // a cell of the one beyond, 4.5 cells)
        assert!(farthest > 4.4, "the farthest node is {farthest} cells away");
    }
}
