//! uGIMP weights on the composite grid of several levels, for the points whose domain meets a
//! level interface: S_ip = (1/V_p) ∫_{Ω_p} N_i dx and ∇S_ip = (1/V_p) ∫_{Ω_p} ∇N_i dx with N_i the
//! bilinear hats of the composite cells and the transitional (hanging) nodes shared half and half
//! by their two coarser neighbours (see `grid.rs`). The integrals are exact: the point's square
//! is cut by every composite cell it meets, and on each cut a bilinear hat is a product of two
//! linear functions. For a point inside one level this gives the tensor-product weights of
//! `weights::ugimp`.

use crate::grid::{Grid, NodeKind};
use nanoindent_core::Vec2;
use nanoindent_core::floor::floor;

/// One weight: global node index, S_ip and ∇S_ip (1/Å).
pub type Weight = (u32, f64, Vec2);

/// Integrals over `[u0, u1]` (within the cell `[c0, c0 + h]`) of the cell's left and right hats
/// and of their derivatives.
#[inline]
fn hat_integrals(c0: f64, h: f64, u0: f64, u1: f64) -> ([f64; 2], [f64; 2]) {
    let c1 = c0 + h;
    let left = ((c1 - u0) * (c1 - u0) - (c1 - u1) * (c1 - u1)) / (2.0 * h);
    let right = ((u1 - c0) * (u1 - c0) - (u0 - c0) * (u0 - c0)) / (2.0 * h);
    let d = (u1 - u0) / h;
    ([left, right], [-d, d])
}

/// Adds `(node, w, grad)` to `out`, merging with an entry of the same node from `start` on.
fn add(out: &mut Vec<Weight>, start: usize, node: u32, w: f64, grad: Vec2) {
    if let Some(e) = out[start..].iter_mut().find(|e| e.0 == node) {
        e.1 += w;
        e.2 += grad;
    } else {
        out.push((node, w, grad));
    }
}

/// Adds the weight `(w, g)` of node `n` to `out` (merged from `start` on) as the free node(s) it
/// stands for: itself, its owner (an alias) or half to each of its two coarser neighbours (a
/// transitional node); `false` for a covered node, which stands for none.
fn hand_to_free_nodes(grid: &Grid, n: usize, w: f64, g: Vec2, out: &mut Vec<Weight>, start: usize) -> bool {
    match grid.kind[n] {
        NodeKind::Free => add(out, start, n as u32, w, g),
        NodeKind::Alias(owner) => add(out, start, owner, w, g),
        NodeKind::Hanging(a, b) => {
            add(out, start, a, 0.5 * w, 0.5 * g);
            add(out, start, b, 0.5 * w, 0.5 * g);
        }
        NodeKind::Covered => return false,
    }
    true
}

/// Appends to `out` the composite weights of a point at `x` with half-width `lp` (Å), one entry
/// per free node (in a fixed order). Cells outside a non-periodic level-0 grid contribute nothing.
/// `scratch` is working space (cleared here).
pub fn composite_weights(grid: &Grid, x: Vec2, lp: f64, scratch: &mut Vec<(usize, f64, Vec2)>, out: &mut Vec<Weight>) {
    let start = out.len();
    let inv_v = 1.0 / (4.0 * lp * lp);
    let (qlo, qhi) = (x - Vec2::splat(lp), x + Vec2::splat(lp));
    let local = scratch;
    local.clear();
    for lev in &grid.levels {
        let s = lev.shape;
        let (h, o) = (s.h, s.origin);
        let first = [floor((qlo.x - o.x) / h) as i64, floor((qlo.y - o.y) / h) as i64];
        let last = [floor((qhi.x - o.x) / h) as i64, floor((qhi.y - o.y) / h) as i64];
        for cj in first[1]..=last[1] {
            for ci in first[0]..=last[0] {
                // cells of this level: inside the level, not covered by the next
                let inside = |c: i64, n: usize, periodic: bool| periodic || (c >= 0 && c + 1 < n as i64);
                if !(inside(ci, s.nx, s.periodic[0]) && inside(cj, s.ny, s.periodic[1])) {
                    continue;
                }
                if let Some([i0, j0, i1, j1]) = lev.child {
                    let (ci_w, cj_w) = wrapped(ci, cj, &s);
                    if ci_w >= i0 as i64 && ci_w < i1 as i64 && cj_w >= j0 as i64 && cj_w < j1 as i64 {
                        continue;
                    }
                }
                let c0 = o + Vec2::new(ci as f64, cj as f64) * h;
                let (u0, u1) = (qlo.x.max(c0.x), qhi.x.min(c0.x + h));
                let (v0, v1) = (qlo.y.max(c0.y), qhi.y.min(c0.y + h));
                if u1 <= u0 || v1 <= v0 {
                    continue;
                }
                let (ax, dx) = hat_integrals(c0.x, h, u0, u1);
                let (ay, dy) = hat_integrals(c0.y, h, v0, v1);
                for b in 0..2 {
                    for a in 0..2 {
                        let Some(local_n) = s.index(ci + a as i64, cj + b as i64) else { continue };
                        let w = ax[a] * ay[b] * inv_v;
                        let g = Vec2::new(dx[a] * ay[b], ax[a] * dy[b]) * inv_v;
                        local.push((lev.offset + local_n, w, g));
                    }
                }
            }
        }
    }
    for &(n, w, g) in local.iter() {
        let handed = hand_to_free_nodes(grid, n, w, g, out, start);
        debug_assert!(handed, "a composite cell has a covered corner");
    }
    debug_assert!(out[start..].iter().all(|e| grid.kind[e.0 as usize] == NodeKind::Free));
}

/// Cell indices wrapped into a periodic level's range.
#[inline]
fn wrapped(ci: i64, cj: i64, s: &crate::grid::GridShape) -> (i64, i64) {
    let w = |c: i64, n: usize, p: bool| if p { c.rem_euclid(n as i64) } else { c };
    (w(ci, s.nx, s.periodic[0]), w(cj, s.ny, s.periodic[1]))
}

/// True when the domain of a point at `x` with half-width `lp` (Å) lies in composite cells of
/// level `k` alone (inside the level, clear of the next finer one): its composite weights are
/// then its tensor-product uGIMP weights on level `k`, transitional and alias nodes handed to
/// their owners (`remapped_tensor_weights`).
pub fn within_one_level(grid: &Grid, k: usize, x: Vec2, lp: f64) -> bool {
    let lev = &grid.levels[k];
    let s = lev.shape;
    let (qlo, qhi) = (x - Vec2::splat(lp), x + Vec2::splat(lp));
    let first = [floor((qlo.x - s.origin.x) / s.h) as i64, floor((qlo.y - s.origin.y) / s.h) as i64];
    let last = [floor((qhi.x - s.origin.x) / s.h) as i64, floor((qhi.y - s.origin.y) / s.h) as i64];
    let inside = |c0: i64, c1: i64, n: usize, periodic: bool| periodic || (c0 >= 0 && c1 + 1 < n as i64);
    if !(inside(first[0], last[0], s.nx, s.periodic[0]) && inside(first[1], last[1], s.ny, s.periodic[1])) {
        return false;
    }
    match lev.child {
        // (a periodic level with a child: take the general path)
        Some(_) if s.periodic[0] || s.periodic[1] => false,
        Some([i0, j0, i1, j1]) => {
            let apart = |c0: i64, c1: i64, a: usize, b: usize| c1 < a as i64 || c0 >= b as i64;
            apart(first[0], last[0], i0, i1) || apart(first[1], last[1], j0, j1)
        }
        None => true,
    }
}

/// Appends to `out` the tensor-product weights of a point on level `k` (stencil from node
/// `first`, per-axis weights and derivatives `wx`, `wy` of `weights::stencil`) with each node
/// handed to the free node(s) it stands for; `false` (and `out` as it was) if a covered node
/// would take a share, i.e. the point is not `within_one_level`.
pub fn remapped_tensor_weights(
    grid: &Grid,
    k: usize,
    first: [i64; 2],
    wx: &[(f64, f64); 3],
    wy: &[(f64, f64); 3],
    out: &mut Vec<Weight>,
) -> bool {
    let start = out.len();
    let lev = &grid.levels[k];
    let s = lev.shape;
    for (b, &(sy, dy)) in wy.iter().enumerate() {
        for (a, &(sx, dx)) in wx.iter().enumerate() {
            let (w, g) = (sx * sy, Vec2::new(dx * sy, sx * dy));
            if w == 0.0 && g == Vec2::ZERO {
                continue;
            }
            let Some(local) = s.index(first[0] + a as i64, first[1] + b as i64) else { continue };
            if !hand_to_free_nodes(grid, lev.offset + local, w, g, out, start) {
                out.truncate(start);
                return false;
            }
        }
    }
    true
}
