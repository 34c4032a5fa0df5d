//! The background grid: one uniform level, or a structured hierarchy of levels whose cell size
//! halves towards a refinement region (structured refinement after Ma, Lu & Komanduri, CMES
//! 12:213, 2006), with the node arrays of all levels in one structure of arrays.
//!
//! Level 0 covers the whole domain. Level k ≥ 1 covers a rectangle of whole level-(k−1) cells
//! (its *region*) with cells of half the size; the regions are nested with at least one coarser
//! cell between a region's edge and its parent's. The composite grid is made of the cells of each
//! level that no finer level covers. Its nodes are of four kinds (`NodeKind`): free nodes carry
//! the degrees of freedom; the nodes of a finer level's edge that sit on a coarser node are the
//! same degree of freedom as that node (aliases); those that sit mid-edge of a coarser cell are
//! transitional (hanging) nodes whose value is the mean of the two coarser nodes of that edge; the
//! nodes a finer level covers take no part. The grid functions are the bilinear hats of the
//! composite cells with the hanging nodes so constrained: a continuous field that reproduces
//! constants and linear functions exactly on both sides of every level interface.

use nanoindent_core::floor::floor;
use nanoindent_core::{Sym2, Vec2};

/// Fewest nodes of one thread's share of a per-node loop.
pub(crate) const NODE_CHUNK: usize = 4096;

/// The geometry of a uniform grid of `nx` × `ny` nodes at spacing `h` (Å) from `origin`;
/// periodic directions wrap node nx to node 0 (then nx·h is the period).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GridShape {
    /// Position of node (0, 0), Å.
    pub origin: Vec2,
    /// Node spacing, Å.
    pub h: f64,
    /// Nodes along x.
    pub nx: usize,
    /// Nodes along y.
    pub ny: usize,
    /// Periodicity in x and y.
    pub periodic: [bool; 2],
}

impl GridShape {
    /// Flat index of node (i, j), wrapping periodic directions; `None` outside a free direction.
    #[inline(always)]
    pub fn index(&self, i: i64, j: i64) -> Option<usize> {
        let wrap = |k: i64, n: usize, periodic: bool| -> Option<usize> {
            if periodic {
                Some(k.rem_euclid(n as i64) as usize)
            } else if k >= 0 && (k as usize) < n {
                Some(k as usize)
            } else {
                None
            }
        };
        Some(wrap(i, self.nx, self.periodic[0])? + self.nx * wrap(j, self.ny, self.periodic[1])?)
    }

    /// Position of node (i, j), Å.
    pub fn node_position(&self, i: usize, j: usize) -> Vec2 {
        self.origin + Vec2::new(i as f64, j as f64) * self.h
    }
}

/// How a node of one level takes part in the composite grid.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum NodeKind {
    /// An independent node: a degree of freedom.
    Free,
    /// Inside a finer level's region: no support.
    Covered,
    /// On a finer level's edge at a coarser node: the same degree of freedom as that node
    /// (its global index).
    Alias(u32),
    /// On a finer level's edge mid-way between two coarser nodes (a transitional node): its value
    /// is the mean of those two (global indices).
    Hanging(u32, u32),
}

/// One level of the grid.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Level {
    /// Geometry of the level's nodes (for k ≥ 1 node (0, 0) is the region's lower-left corner).
    pub shape: GridShape,
    /// Global index of the level's node (0, 0).
    pub offset: usize,
    /// For k ≥ 1, the region's lower-left node in the parent level's node indices.
    pub in_parent: [usize; 2],
    /// The region of the next finer level as an inclusive node-index range of this level
    /// (`[i0, j0, i1, j1]`), if there is one.
    pub child: Option<[usize; 4]>,
}

impl Level {
    /// Lower-left and upper-right corners of the level's rectangle, Å.
    pub fn bounds(&self) -> (Vec2, Vec2) {
        let s = &self.shape;
        (s.origin, s.node_position(s.nx - 1, s.ny - 1))
    }
}

/// The grid of all levels with its node arrays (one entry per node of every level; only free
/// nodes ever carry mass).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Grid {
    /// The levels, coarsest first.
    pub levels: Vec<Level>,
    /// Kind of every node.
    pub kind: Vec<NodeKind>,
    /// Nodal mass, amu.
    pub mass: Vec<f64>,
    /// Nodal momentum, amu·Å/ps.
    pub momentum: Vec<Vec2>,
    /// Nodal force, eV/Å.
    pub force: Vec<Vec2>,
    /// Nodal velocity, Å/ps.
    pub velocity: Vec<Vec2>,
    /// Nodes whose velocity is prescribed (fixed boundary).
    pub fixed: Vec<bool>,
    /// The prescribed velocity of the fixed nodes (zero unless set), Å/ps.
    pub fixed_velocity: Vec<Vec2>,
    /// Σ_p S_ip m_p σ_p when the solver tracks nodal stresses (amu·eV/Å²), else empty.
    pub stress_mass: Vec<Sym2>,
}

/// Tolerance, in cells, for a region's corner to count as lying on a grid line.
const ALIGN_TOLERANCE: f64 = 1e-6;

/// The grid functions at a position: up to eight (free node, N_i(x)) pairs and their number
/// ([`Grid::hat_weights`]); only the pairs up to the number are meaningful.
pub type HatWeights = ([(usize, f64); 8], usize);

impl Grid {
    /// A single-level grid with all arrays zeroed and no fixed nodes.
    pub fn new(origin: Vec2, h: f64, nx: usize, ny: usize, periodic: [bool; 2]) -> Self {
        Self::refined(GridShape { origin, h, nx, ny, periodic }, &[]).expect("a single level is always valid")
    }

    /// A grid of `regions.len() + 1` levels: `base` as level 0 and, for each region (lower-left,
    /// upper-right corner in Å) a level of half the parent's cell size covering it. Each region
    /// must lie on its parent's grid lines, span at least two parent cells each way, and keep at
    /// least one parent cell from the parent's edge (also across a periodic boundary).
    pub fn refined(base: GridShape, regions: &[(Vec2, Vec2)]) -> Result<Self, String> {
        if base.nx < 2 || base.ny < 2 || !base.h.is_finite() || base.h <= 0.0 {
            return Err(format!("a grid needs at least 2 × 2 nodes and a positive spacing (got {base:?})"));
        }
        let mut levels = vec![Level { shape: base, offset: 0, in_parent: [0, 0], child: None }];
        for (k, &(lo, hi)) in regions.iter().enumerate() {
            let parent = levels[k];
            let p = parent.shape;
            let to_index = |x: f64, o: f64, what: &str| -> Result<usize, String> {
                let s = (x - o) / p.h;
                let r = s.round();
                if r < 0.0 {
                    return Err(format!("refinement level {}: its {what} {x:.4} Å lies outside level {k}", k + 1));
                }
                if (s - r).abs() > ALIGN_TOLERANCE {
                    return Err(format!(
                        "refinement level {}: its {what} {x:.4} Å is not on a grid line of level {k} (cells of {:.4} Å from {o:.4} Å)",
                        k + 1,
                        p.h
                    ));
                }
                Ok(r as usize)
            };
            let (i0, i1) = (to_index(lo.x, p.origin.x, "left edge")?, to_index(hi.x, p.origin.x, "right edge")?);
            let (j0, j1) = (to_index(lo.y, p.origin.y, "bottom edge")?, to_index(hi.y, p.origin.y, "top edge")?);
            if i1 < i0 + 2 || j1 < j0 + 2 {
                return Err(format!(
                    "refinement level {}: the region must span at least two cells of level {k} each way (it spans {} × {})",
                    k + 1,
                    i1.saturating_sub(i0),
                    j1.saturating_sub(j0)
                ));
            }
            if i0 < 1 || j0 < 1 || i1 + 2 > p.nx || j1 + 2 > p.ny {
                return Err(format!(
                    "refinement level {}: the region must keep at least one cell of level {k} from that level's edge",
                    k + 1
                ));
            }
            levels[k].child = Some([i0, j0, i1, j1]);
            let prev_nodes = p.nx * p.ny;
            let shape = GridShape {
                origin: p.node_position(i0, j0),
                h: 0.5 * p.h,
                nx: 2 * (i1 - i0) + 1,
                ny: 2 * (j1 - j0) + 1,
                periodic: [false, false],
            };
            levels.push(Level { shape, offset: parent.offset + prev_nodes, in_parent: [i0, j0], child: None });
        }
        let n: usize = levels.iter().map(|l| l.shape.nx * l.shape.ny).sum();
        let mut kind = vec![NodeKind::Free; n];
        for (k, lev) in levels.iter().enumerate() {
            let s = lev.shape;
            for j in 0..s.ny {
                for i in 0..s.nx {
                    kind[lev.offset + i + s.nx * j] = Self::classify(&levels, k, i, j);
                }
            }
        }
        Ok(Grid {
            levels,
            kind,
            mass: vec![0.0; n],
            momentum: vec![Vec2::ZERO; n],
            force: vec![Vec2::ZERO; n],
            velocity: vec![Vec2::ZERO; n],
            fixed: vec![false; n],
            fixed_velocity: vec![Vec2::ZERO; n],
            stress_mass: Vec::new(),
        })
    }

    fn classify(levels: &[Level], k: usize, i: usize, j: usize) -> NodeKind {
        let lev = levels[k];
        let s = lev.shape;
        if k > 0 && (i == 0 || j == 0 || i + 1 == s.nx || j + 1 == s.ny) {
            let parent = levels[k - 1];
            let [pi, pj] = lev.in_parent;
            let global = |a: usize, b: usize| (parent.offset + a + parent.shape.nx * b) as u32;
            return match (i % 2, j % 2) {
                (0, 0) => NodeKind::Alias(global(pi + i / 2, pj + j / 2)),
                (1, _) => NodeKind::Hanging(global(pi + i / 2, pj + j / 2), global(pi + i / 2 + 1, pj + j / 2)),
                _ => NodeKind::Hanging(global(pi + i / 2, pj + j / 2), global(pi + i / 2, pj + j / 2 + 1)),
            };
        }
        if let Some([i0, j0, i1, j1]) = lev.child
            && i > i0
            && i < i1
            && j > j0
            && j < j1
        {
            return NodeKind::Covered;
        }
        NodeKind::Free
    }

    /// Number of nodes of all levels (of every kind).
    pub fn node_count(&self) -> usize {
        self.kind.len()
    }

    /// The level of global node `n` and its (i, j) within that level.
    pub fn locate(&self, n: usize) -> (usize, usize, usize) {
        let k = self.levels.iter().rposition(|l| l.offset <= n).expect("node 0 is on level 0");
        let l = &self.levels[k];
        let local = n - l.offset;
        (k, local % l.shape.nx, local / l.shape.nx)
    }

    /// Position of global node `n`, Å.
    pub fn node_position(&self, n: usize) -> Vec2 {
        let (k, i, j) = self.locate(n);
        self.levels[k].shape.node_position(i, j)
    }

    /// The finest level whose region holds `x` (level 0 holds every point).
    #[inline]
    pub fn level_at(&self, x: Vec2) -> usize {
        for k in (1..self.levels.len()).rev() {
            let (lo, hi) = self.levels[k].bounds();
            if x.x >= lo.x && x.x < hi.x && x.y >= lo.y && x.y < hi.y {
                return k;
            }
        }
        0
    }

    /// The composite grid functions at `x` (the bilinear hats of the cell of the finest level
    /// there, a transitional node's share given half and half to its two coarser neighbours):
    /// up to eight (free node, N_i(x)) pairs and their number. They sum to one and reproduce
    /// linear fields; corners outside a non-periodic grid are left out.
    pub fn hat_weights(&self, x: Vec2) -> HatWeights {
        let mut out = HatWeights::default();
        self.hat_weights_into(x, &mut out);
        out
    }

    /// As [`Grid::hat_weights`], written into `weights` (pairs and their number) in place; the
    /// pairs after the number are left as they were.
    pub fn hat_weights_into(&self, x: Vec2, weights: &mut HatWeights) {
        let lev = &self.levels[self.level_at(x)];
        let s = lev.shape;
        let (fx, fy) = ((x.x - s.origin.x) / s.h, (x.y - s.origin.y) / s.h);
        let (ci, cj) = (floor(fx), floor(fy));
        let (tx, ty) = (fx - ci, fy - cj);
        let (out, count) = (&mut weights.0, &mut weights.1);
        *count = 0;
        let mut add = |n: usize, w: f64| {
            if let Some(e) = out[..*count].iter_mut().find(|e| e.0 == n) {
                e.1 += w;
            } else {
                out[*count] = (n, w);
                *count += 1;
            }
        };
        for (a, b, w) in
            [(0, 0, (1.0 - tx) * (1.0 - ty)), (1, 0, tx * (1.0 - ty)), (0, 1, (1.0 - tx) * ty), (1, 1, tx * ty)]
        {
            let Some(local) = s.index(ci as i64 + a, cj as i64 + b) else { continue };
            match self.kind[lev.offset + local] {
                NodeKind::Free => add(lev.offset + local, w),
                NodeKind::Alias(o) => add(o as usize, w),
                NodeKind::Hanging(p, q) => {
                    add(p as usize, 0.5 * w);
                    add(q as usize, 0.5 * w);
                }
                NodeKind::Covered => {}
            }
        }
    }

    /// The smallest cell size, Å.
    pub fn finest_h(&self) -> f64 {
        self.levels.last().expect("at least one level").shape.h
    }

    /// Fixes every free node where `select(position)` holds.
    pub fn fix_where(&mut self, select: impl Fn(Vec2) -> bool) {
        for n in 0..self.node_count() {
            if self.kind[n] == NodeKind::Free && select(self.node_position(n)) {
                self.fixed[n] = true;
            }
        }
    }

    /// The free nodes inside the rectangle `lo`–`hi` (Å), in index order.
    pub fn free_nodes_in(&self, lo: Vec2, hi: Vec2, out: &mut Vec<usize>) {
        out.clear();
        for lev in &self.levels {
            let s = lev.shape;
            let range = |a: f64, b: f64, o: f64, n: usize| {
                let first = ((a - o) / s.h).ceil().max(0.0) as usize;
                let last = (((b - o) / s.h).floor().max(-1.0) + 1.0) as usize;
                first..last.min(n)
            };
            for j in range(lo.y, hi.y, s.origin.y, s.ny) {
                for i in range(lo.x, hi.x, s.origin.x, s.nx) {
                    let n = lev.offset + i + s.nx * j;
                    if self.kind[n] == NodeKind::Free {
                        out.push(n);
                    }
                }
            }
        }
    }

    /// Zeroes mass, momentum and force.
    pub fn reset(&mut self) {
        use rayon::prelude::*;
        self.mass.par_iter_mut().with_min_len(NODE_CHUNK).for_each(|m| *m = 0.0);
        self.momentum.par_iter_mut().with_min_len(NODE_CHUNK).for_each(|p| *p = Vec2::ZERO);
        self.force.par_iter_mut().with_min_len(NODE_CHUNK).for_each(|f| *f = Vec2::ZERO);
        self.stress_mass.par_iter_mut().with_min_len(NODE_CHUNK).for_each(|s| *s = Sym2::ZERO);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn three_levels() -> Grid {
        let base = GridShape { origin: Vec2::ZERO, h: 4.0, nx: 11, ny: 9, periodic: [true, false] };
        Grid::refined(
            base,
            &[(Vec2::new(8.0, 8.0), Vec2::new(32.0, 28.0)), (Vec2::new(12.0, 12.0), Vec2::new(24.0, 24.0))],
        )
        .unwrap()
    }

    #[test]
    fn node_kinds_follow_the_level_layout() {
        let g = three_levels();
        assert_eq!(g.levels.len(), 3);
        assert_eq!(g.levels[1].shape.h, 2.0);
        assert_eq!((g.levels[1].shape.nx, g.levels[1].shape.ny), (13, 11));
        assert_eq!((g.levels[2].shape.nx, g.levels[2].shape.ny), (13, 13));
        // every alias and hanging node refers to free nodes at the right positions
        for n in 0..g.node_count() {
            let x = g.node_position(n);
            match g.kind[n] {
                NodeKind::Alias(o) => {
                    assert_eq!(g.kind[o as usize], NodeKind::Free);
                    assert!((g.node_position(o as usize) - x).length() < 1e-12);
                }
                NodeKind::Hanging(a, b) => {
                    assert_eq!((g.kind[a as usize], g.kind[b as usize]), (NodeKind::Free, NodeKind::Free));
                    let mid = 0.5 * (g.node_position(a as usize) + g.node_position(b as usize));
                    assert!((mid - x).length() < 1e-12);
                }
                _ => {}
            }
        }
        // the level-0 node at (16, 16) is covered, the one at (8, 8) is free (an alias owner)
        assert_eq!(g.kind[4 + 11 * 4], NodeKind::Covered);
        assert_eq!(g.kind[2 + 11 * 2], NodeKind::Free);
        assert_eq!(g.level_at(Vec2::new(13.0, 13.0)), 2);
        assert_eq!(g.level_at(Vec2::new(9.0, 13.0)), 1);
        assert_eq!(g.level_at(Vec2::new(1.0, 1.0)), 0);
    }

    #[test]
    fn hat_weights_sum_to_one_reproduce_a_linear_field_and_are_the_same_written_in_place() {
        let g = three_levels();
        let field = |p: Vec2| 0.3 * p.x - 1.7 * p.y + 2.0;
        // a record left over from another point: eight stale pairs
        let mut stale = ([(7, 0.25); 8], 8);
        let mut levels_seen = [false; 3];
        for (i, j) in (0..44).flat_map(|i| (0..36).map(move |j| (i, j))) {
            let x = Vec2::new(0.45 + 0.9 * i as f64, 0.35 + 0.9 * j as f64);
            let (w, count) = g.hat_weights(x);
            assert!(count > 0 && count <= 8, "{count} pairs at {x}");
            levels_seen[g.level_at(x)] = true;
            let sum: f64 = w[..count].iter().map(|e| e.1).sum();
            assert!((sum - 1.0).abs() < 1e-12, "weights sum to {sum} at {x}");
            let u: f64 = w[..count].iter().map(|&(n, w)| w * field(g.node_position(n))).sum();
            assert!((u - field(x)).abs() < 1e-9, "{u} for {} at {x}", field(x));
            g.hat_weights_into(x, &mut stale);
            assert_eq!(stale.1, count);
            assert_eq!(&stale.0[..count], &w[..count], "at {x}");
        }
        assert_eq!(levels_seen, [true; 3]);
    }

    #[test]
    fn misplaced_regions_are_refused() {
        let base = GridShape { origin: Vec2::ZERO, h: 4.0, nx: 11, ny: 9, periodic: [false, false] };
        let e = Grid::refined(base, &[(Vec2::new(9.0, 8.0), Vec2::new(32.0, 28.0))]).unwrap_err();
        assert!(e.contains("not on a grid line"), "{e}");
        let e = Grid::refined(base, &[(Vec2::new(0.0, 8.0), Vec2::new(32.0, 28.0))]).unwrap_err();
        assert!(e.contains("at least one cell"), "{e}");
        let e = Grid::refined(base, &[(Vec2::new(8.0, 8.0), Vec2::new(12.0, 28.0))]).unwrap_err();
        assert!(e.contains("two cells"), "{e}");
    }
}
