//! The pieces of the MD–continuum handshake (the paper's §2.1 and Fig. 1): the zones of the
//! transition region, the transfer of atom velocities to the common background grid and back,
//! and the spatial averaging of atom velocities over nearest neighbours at finite temperature
//! (the paper's §3.3).
//!
//! Going into the atoms' rectangle from its sides and bottom (the top is the free surface): the
//! outer zone (atoms driven by the continuum: the MD boundary), the incommunicado zone (atoms and
//! material points each integrated by their own method), the inner zone (material points driven
//! by the atoms), then the atomistic core without material points. Beyond the rectangle lies the
//! continuum.
//!
//! Atoms → grid: each node takes the value at the node of a linear field fitted by weighted least
//! squares to the velocities of the atoms in its support (weights N_i(x_a) m_a), so that a rigid
//! motion or a uniform strain rate of the atoms reaches the grid exactly whatever the lattice's
//! orientation against the grid (a mass-weighted mean would not: the atoms around a node are not
//! centred on it). Grid → atoms: v_a = Σ_i N_i(x_a) v_i with the composite grid functions.

use nanoindent_core::Vec2;
use nanoindent_core::floor::floor2;
use nanoindent_gimp::Grid;
use rayon::prelude::*;

/// Where a position lies in a coupled model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
pub enum Zone {
    /// Outside the atoms: continuum only.
    Continuum,
    /// Atoms driven by the continuum (the MD boundary).
    Outer,
    /// Atoms and material points, each integrated by its own method.
    Incommunicado,
    /// Material points driven by the atoms.
    Inner,
    /// Atoms only.
    Atomistic,
}

/// The atoms' rectangle and the widths of the transition zones (Å).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Zones {
    /// Lower-left corner of the atoms' rectangle, Å.
    pub lo: Vec2,
    /// Upper-right corner (at or above the free surface), Å.
    pub hi: Vec2,
    /// Width of the outer zone, Å.
    pub outer_a: f64,
    /// Width of the incommunicado zone, Å.
    pub incommunicado_a: f64,
    /// Width of the inner zone, Å.
    pub inner_a: f64,
}

impl Zones {
    /// Distance of `x` inside the atoms' rectangle from its nearest side or bottom edge
    /// (negative outside), Å.
    pub fn depth(&self, x: Vec2) -> f64 {
        let inside = (x.x - self.lo.x).min(self.hi.x - x.x).min(x.y - self.lo.y);
        if x.y > self.hi.y { inside.min(self.hi.y - x.y) } else { inside }
    }

    /// The zone of `x`.
    pub fn zone(&self, x: Vec2) -> Zone {
        let d = self.depth(x);
        if d < 0.0 {
            Zone::Continuum
        } else if d < self.outer_a {
            Zone::Outer
        } else if d < self.outer_a + self.incommunicado_a {
            Zone::Incommunicado
        } else if d < self.outer_a + self.incommunicado_a + self.inner_a {
            Zone::Inner
        } else {
            Zone::Atomistic
        }
    }
}

/// Weighted moments of one node's least-squares fit (scratch of `atoms_to_nodes`).
#[derive(Clone, Copy, Debug, Default, serde::Serialize, serde::Deserialize)]
struct Moments {
    w: f64,
    d: Vec2,
    dd: [f64; 3],
    v: Vec2,
    dv: [Vec2; 2],
}

pub use nanoindent_gimp::grid::HatWeights;

/// Nodal velocities from the atoms `select` (positions `x`, velocities `v`, masses `m`): for
/// every free node that an atom's grid functions reach, the value at the node of the linear
/// field fitted to those atoms' velocities by least squares with weights N_i(x_a) m_a; where the
/// atoms do not fix a linear field (fewer than three, or in a line) their weighted mean. Returns
/// (node, velocity) in node order; `scratch` is working space (one entry per grid node).
pub fn atoms_to_nodes(
    grid: &Grid,
    x: &[Vec2],
    v: &[Vec2],
    m: &[f64],
    select: &[usize],
    scratch: &mut Vec<usize>,
) -> Vec<(usize, Vec2)> {
    // (the weights in parallel, the sums in the order of `select`)
    let stencils: Vec<HatWeights> = select.par_iter().with_min_len(256).map(|&a| grid.hat_weights(x[a])).collect();
    let atoms = select.iter().zip(&stencils).map(|(&a, w)| (x[a], v[a], m[a], w));
    fit_nodes(grid, atoms, |_| true, scratch)
}

/// As [`atoms_to_nodes`], for the nodes `wanted` accepts alone, from atoms given as (position,
/// velocity, mass, grid functions there) in the order of their sums. A node's value depends
/// only on the atoms whose grid functions reach it, in their order: the atoms that reach none
/// of the wanted nodes may be left out without changing a bit.
pub fn fit_nodes<'a>(
    grid: &Grid,
    atoms: impl Iterator<Item = (Vec2, Vec2, f64, &'a HatWeights)>,
    wanted: impl Fn(usize) -> bool,
    scratch: &mut Vec<usize>,
) -> Vec<(usize, Vec2)> {
    // the nodes touched, in node order, each with its moments
    let mut touched: Vec<usize> = Vec::new();
    scratch.clear();
    scratch.resize(grid.node_count(), usize::MAX);
    let mut moments: Vec<Moments> = Vec::new();
    // the touched nodes' positions, beside their moments (looked up once per node)
    let mut node_x: Vec<Vec2> = Vec::new();
    for (xa, va, ma, (weights, count)) in atoms {
        for &(n, w) in &weights[..*count] {
            if w <= 0.0 || !wanted(n) {
                continue;
            }
            if scratch[n] == usize::MAX {
                scratch[n] = moments.len();
                moments.push(Moments::default());
                node_x.push(grid.node_position(n));
                touched.push(n);
            }
            let slot = scratch[n];
            let mo = &mut moments[slot];
            let wm = w * ma;
            let d = xa - node_x[slot];
            mo.w += wm;
            mo.d += d * wm;
            mo.dd[0] += wm * d.x * d.x;
            mo.dd[1] += wm * d.x * d.y;
            mo.dd[2] += wm * d.y * d.y;
            mo.v += va * wm;
            mo.dv[0] += va * (wm * d.x);
            mo.dv[1] += va * (wm * d.y);
        }
    }
    touched.sort_unstable();
    touched
        .iter()
        .map(|&n| {
            let mo = &moments[scratch[n]];
            (n, fit_at_node(mo))
        })
        .collect()
}

/// The constant term c of the weighted fit v ≈ c + G d (d = x − x_node): the normal equations
/// [[W, Dᵀ], [D, DD]] [c; G] = [V; DV] solved by the Schur complement of DD. Where the fit is
/// poorly conditioned — the atoms nearly on a line, or all to one side of the node, so that c
/// would be an extrapolation that magnifies their thermal noise many times — the weighted mean
/// instead.
fn fit_at_node(mo: &Moments) -> Vec2 {
    let mean = mo.v / mo.w;
    let [a, b, c] = mo.dd;
    let det = a * c - b * b;
    // a second moment that can hardly be inverted: the atoms (nearly) on a line, or too few
    if det <= 1e-2 * (a + c) * (a + c) {
        return mean;
    }
    let inv = |p: Vec2| Vec2::new(c * p.x - b * p.y, a * p.y - b * p.x) / det;
    // eliminate G: (W − Dᵀ DD⁻¹ D) c = V − Dᵀ DD⁻¹ DV, per velocity component
    let dinv = inv(mo.d);
    let s = mo.w - mo.d.dot(dinv);
    // s/W is 1 for atoms spread evenly round the node and falls towards 0 as they move to one
    // side of it (c then an extrapolation)
    if s <= 0.25 * mo.w {
        return mean;
    }
    let rhs =
        mo.v - Vec2::new(dinv.dot(Vec2::new(mo.dv[0].x, mo.dv[1].x)), dinv.dot(Vec2::new(mo.dv[0].y, mo.dv[1].y)));
    rhs / s
}

/// The neighbour average of the atoms' velocities (the paper's §3.3) with its search kept
/// between calls, for a run that averages the same atoms at every continuum step. Each sum runs
/// over bins of the radius (from the box of all the atoms), bin by bin and within a bin in
/// increasing atom index, so it does not depend on the thread count. Only the atoms that can be
/// neighbours of the selected ones are binned: those closer than the radius plus a skin of one
/// radius when they were looked for, looked for again once some atom has moved half the skin.
/// The sums are therefore those of a search among all atoms, bit for bit.
#[derive(Clone, Debug, Default)]
pub struct VelocityAverager {
    /// The atoms that can be neighbours of the selected ones, in increasing index.
    candidates: Vec<usize>,
    /// Every atom's position when the candidates were looked for, Å.
    reference: Vec<Vec2>,
    /// The selection and the radius (Å) they were looked for with.
    select: Vec<usize>,
    radius_a: f64,
    /// How often the candidates were looked for.
    searches: usize,
    /// Scratch: each candidate's bin, the bins' first entries (CSR), fill positions, the
    /// candidates by bin, and the averages.
    bin_of: Vec<usize>,
    start: Vec<usize>,
    fill: Vec<usize>,
    by_bin: Vec<usize>,
    out: Vec<Vec2>,
}

impl VelocityAverager {
    /// How often the candidate neighbours were looked for so far.
    pub fn searches(&self) -> usize {
        self.searches
    }

    /// The velocities `v` of the atoms `select` (positions `x`) averaged over all atoms closer
    /// than `radius_a` (Å), in the order of `select`.
    pub fn average(&mut self, x: &[Vec2], v: &[Vec2], select: &[usize], radius_a: f64) -> &[Vec2] {
        self.average_of(x, v, select, radius_a, None)
    }

    /// As [`VelocityAverager::average`], for the entries `some` of `select` alone (indices into
    /// it, in the order wanted): the same bits as the full average gives them, with the search
    /// kept for the whole of `select`.
    pub fn average_some(&mut self, x: &[Vec2], v: &[Vec2], select: &[usize], radius_a: f64, some: &[usize]) -> &[Vec2] {
        self.average_of(x, v, select, radius_a, Some(some))
    }

    fn average_of(
        &mut self,
        x: &[Vec2],
        v: &[Vec2],
        select: &[usize],
        radius_a: f64,
        some: Option<&[usize]>,
    ) -> &[Vec2] {
        self.out.clear();
        if x.is_empty() {
            return &self.out;
        }
        let skin = radius_a;
        let moved_too_far = || {
            x.par_iter()
                .with_min_len(4096)
                .zip(self.reference.par_iter())
                .any(|(p, q)| (*p - *q).length_squared() >= 0.25 * skin * skin)
        };
        if self.select != select || self.radius_a != radius_a || self.reference.len() != x.len() || moved_too_far() {
            self.candidates = neighbours_of(x, select, radius_a + skin);
            self.reference.clear();
            self.reference.extend_from_slice(x);
            self.select.clear();
            self.select.extend_from_slice(select);
            self.radius_a = radius_a;
            self.searches += 1;
        }
        // bins of the radius from the box of all the atoms, the candidates alone in them
        // (minima and maxima are exact in any order)
        let (lo, hi) = x
            .par_iter()
            .with_min_len(4096)
            .map(|&p| (p, p))
            .reduce(|| (Vec2::splat(f64::MAX), Vec2::splat(f64::MIN)), |a, b| (a.0.min(b.0), a.1.max(b.1)));
        let nb = floor2((hi - lo) / radius_a);
        let (nx, ny) = (nb.x as usize + 1, nb.y as usize + 1);
        let bin = |p: Vec2| {
            let b = floor2((p - lo) / radius_a);
            (b.x as usize).min(nx - 1) + nx * (b.y as usize).min(ny - 1)
        };
        self.candidates.par_iter().with_min_len(1024).map(|&a| bin(x[a])).collect_into_vec(&mut self.bin_of);
        self.start.clear();
        self.start.resize(nx * ny + 1, 0);
        for &b in &self.bin_of {
            self.start[b + 1] += 1;
        }
        for k in 0..nx * ny {
            self.start[k + 1] += self.start[k];
        }
        self.fill.clone_from(&self.start);
        self.by_bin.resize(self.candidates.len(), 0);
        for (&a, &b) in self.candidates.iter().zip(&self.bin_of) {
            self.by_bin[self.fill[b]] = a;
            self.fill[b] += 1;
        }
        let (start, by_bin) = (&self.start, &self.by_bin);
        let r2 = radius_a * radius_a;
        let average = |a: usize| {
            let b = bin(x[a]);
            let (bx, by) = ((b % nx) as i64, (b / nx) as i64);
            let (mut sum, mut count) = (Vec2::ZERO, 0.0);
            for j in (by - 1).max(0)..=(by + 1).min(ny as i64 - 1) {
                for i in (bx - 1).max(0)..=(bx + 1).min(nx as i64 - 1) {
                    let k = i as usize + nx * j as usize;
                    for &o in &by_bin[start[k]..start[k + 1]] {
                        if (x[o] - x[a]).length_squared() < r2 {
                            sum += v[o];
                            count += 1.0;
                        }
                    }
                }
            }
            sum / count
        };
        match some {
            None => select.par_iter().with_min_len(256).map(|&a| average(a)).collect_into_vec(&mut self.out),
            Some(some) => {
                some.par_iter().with_min_len(256).map(|&k| average(select[k])).collect_into_vec(&mut self.out)
            }
        }
        &self.out
    }
}

/// The atoms closer than `reach` (Å) to one of `select` (these included), in increasing index.
fn neighbours_of(x: &[Vec2], select: &[usize], reach: f64) -> Vec<usize> {
    let lo = x.iter().copied().fold(Vec2::splat(f64::MAX), Vec2::min);
    let hi = x.iter().copied().fold(Vec2::splat(f64::MIN), Vec2::max);
    let nb = floor2((hi - lo) / reach);
    let (nx, ny) = (nb.x as usize + 1, nb.y as usize + 1);
    let cell = |p: Vec2| {
        let b = floor2((p - lo) / reach);
        ((b.x as usize).min(nx - 1), (b.y as usize).min(ny - 1))
    };
    let mut bins: Vec<Vec<usize>> = vec![Vec::new(); nx * ny];
    for (a, p) in x.iter().enumerate() {
        let (i, j) = cell(*p);
        bins[i + nx * j].push(a);
    }
    let mut near = vec![false; x.len()];
    for &a in select {
        let (bx, by) = cell(x[a]);
        for j in by.saturating_sub(1)..=(by + 1).min(ny - 1) {
            for i in bx.saturating_sub(1)..=(bx + 1).min(nx - 1) {
                for &o in &bins[i + nx * j] {
                    if (x[o] - x[a]).length_squared() < reach * reach {
                        near[o] = true;
                    }
                }
            }
        }
    }
    (0..x.len()).filter(|&a| near[a]).collect()
}

/// The velocity at `x` interpolated from nodal velocities `node_v` (indexed by node), Å/ps.
pub fn grid_to_point(grid: &Grid, node_v: &[Vec2], x: Vec2) -> Vec2 {
    let (weights, count) = grid.hat_weights(x);
    weights[..count].iter().fold(Vec2::ZERO, |s, &(n, w)| s + node_v[n] * w)
}

/// Velocities of the atoms `select` averaged over each atom and its neighbours closer than
/// `radius_a` (Å; 1.2 r0 takes the six nearest neighbours of the triangular lattice), in the
/// order of `select`: a [`VelocityAverager`] used once (a run that averages at every step keeps
/// one).
pub fn averaged_velocities(x: &[Vec2], v: &[Vec2], select: &[usize], radius_a: f64) -> Vec<Vec2> {
    VelocityAverager::default().average(x, v, select, radius_a).to_vec()
}
