//! One process's share of a GIMP model's work when several processes run it (`docs/parallel.md`).
//!
//! The solver buckets the points of tensor-product stencils by stripes of four node rows of
//! their level (`solver.rs`); a stripe's points write to its own rows and to the first two rows
//! of the next stripe. A process owns a contiguous range of the stripes of each level and
//! computes the points of its own stripes and of the stripe before them: its own nodes then
//! receive exactly the contributions, in exactly the order, that one process gives them, so the
//! results are the same bits with any number of processes. The points at level interfaces (with
//! composite weights) and the levels too short to cut run on every process.
//!
//! After each nodal phase the owners hand the nodes the others read to them: the rows the other
//! processes' points reach into, the nodes of the points at level interfaces, and the nodes that
//! readers outside the solver name (`read_nodes`). A point's state is current only on the
//! processes that compute it; when it moves to where a process computes it that did not, the
//! owner of its old stripe hands it over.

use nanoindent_core::comm::Comm;
use nanoindent_core::partition::balanced_cut;
use std::sync::Arc;

/// The place of a point whose work runs on every process (else a place is a bucket index).
pub(crate) const EVERYWHERE: u32 = u32::MAX;

/// Node rows per stripe.
const ROWS: usize = crate::solver::STRIPE_ROWS as usize;

/// One process's share of a GIMP model (see the module text). Made by
/// [`crate::Solver::share_among`].
#[derive(Clone, Debug)]
pub struct ContinuumShare {
    pub(crate) comm: Arc<dyn Comm>,
    pub(crate) rank: usize,
    pub(crate) size: usize,
    /// Per level: rank r owns stripes `bounds[k][r]..bounds[k][r + 1]`; empty for a level every
    /// process runs whole.
    pub(crate) bounds: Vec<Vec<usize>>,
    /// Per bucket: its level and its stripe in the level.
    pub(crate) bucket_stripe: Vec<(u32, u32)>,
    /// Per bucket: whether this process computes its points.
    pub(crate) computes_bucket: Vec<bool>,
    /// Per bucket: the rank that owns it, and the rank that computes it as the stripe before its
    /// own (`u32::MAX`: none); unused on levels every process runs whole.
    bucket_ranks: Vec<(u32, u32)>,
    /// Per node: the rank that owns it, or `u32::MAX` where every process computes it.
    node_owner: Vec<u32>,
    /// Per node: whether a process other than its owner reaches it from its stripes.
    halo: Vec<bool>,
    /// Per point: whether this process holds its current state.
    pub(crate) current: Vec<bool>,
    /// Per point: whether this process computes it in this step.
    pub(crate) active: Vec<bool>,
    /// Per point computed in this step: its place (bucket or [`EVERYWHERE`]) in this step and
    /// in the next.
    pub(crate) place: Vec<u32>,
    pub(crate) next_place: Vec<u32>,
    /// The nodes whose values a reader outside the solver needs on every process after each
    /// step (the nodes a coupled model's driven atoms read): one flag per node, or empty.
    pub read_nodes: Vec<bool>,
    /// Scratch: per node, whether a process other than its owner reads it in this step.
    needed: Vec<bool>,
    /// Per rank, the nodes it hands over after each nodal phase of this step, in increasing order.
    lists: Vec<Vec<u32>>,
    /// The points this process hands over after this step.
    pub(crate) handing: Vec<u32>,
    send: Vec<f64>,
    recv: Vec<f64>,
    counts: Vec<usize>,
}

/// A cut of stripes of point counts `work` among `size` ranks: rank r owns
/// `bounds[r]..bounds[r + 1]` and computes those and the stripe before them
/// ([`balanced_cut`]).
fn cut(work: &[usize], size: usize) -> Vec<usize> {
    let work: Vec<u64> = work.iter().map(|&w| w as u64).collect();
    balanced_cut(&work, size, |s| s.checked_sub(1))
}

impl ContinuumShare {
    /// A share for levels of `levels[k]` = (nodes per row, rows) nodes, numbered level by level
    /// and row by row (`cuttable[k]` false for a level every process runs whole), with
    /// `work[k][s]` points in stripe s of level k, for `points` points.
    pub(crate) fn new(
        comm: Arc<dyn Comm>,
        levels: &[(usize, usize)],
        cuttable: &[bool],
        work: &[Vec<usize>],
        points: usize,
    ) -> Self {
        let (rank, size) = (comm.rank(), comm.size());
        let mut bounds = Vec::new();
        let (mut bucket_stripe, mut computes_bucket, mut bucket_ranks) = (Vec::new(), Vec::new(), Vec::new());
        let (mut node_owner, mut halo) = (Vec::new(), Vec::new());
        for (k, (&(nx, ny), w)) in levels.iter().zip(work).enumerate() {
            let n = w.len();
            let b = if cuttable[k] && n >= 2 { cut(w, size) } else { Vec::new() };
            let owner = |s: usize| (0..size).find(|&r| b[r] <= s && s < b[r + 1]).unwrap();
            for s in 0..n {
                bucket_stripe.push((k as u32, s as u32));
                if b.is_empty() {
                    computes_bucket.push(true);
                    bucket_ranks.push((u32::MAX, u32::MAX));
                    continue;
                }
                let after = if s + 1 < n && owner(s + 1) != owner(s) { owner(s + 1) as u32 } else { u32::MAX };
                computes_bucket.push(owner(s) == rank || after == rank as u32);
                bucket_ranks.push((owner(s) as u32, after));
            }
            for j in 0..ny {
                if b.is_empty() {
                    node_owner.extend(std::iter::repeat_n(u32::MAX, nx));
                    halo.extend(std::iter::repeat_n(false, nx));
                    continue;
                }
                let q = owner((j / ROWS).min(n - 1));
                // rank r reads the rows of the stripe before its own and two rows of the one after
                let read =
                    (0..size).any(|r| r != q && b[r] < b[r + 1] && j + ROWS >= ROWS * b[r] && j < ROWS * b[r + 1] + 2);
                node_owner.extend(std::iter::repeat_n(q as u32, nx));
                halo.extend(std::iter::repeat_n(read, nx));
            }
            bounds.push(b);
        }
        ContinuumShare {
            comm,
            rank,
            size,
            bounds,
            bucket_stripe,
            computes_bucket,
            bucket_ranks,
            needed: vec![false; node_owner.len()],
            node_owner,
            halo,
            current: vec![true; points],
            active: vec![true; points],
            place: vec![EVERYWHERE; points],
            next_place: vec![EVERYWHERE; points],
            read_nodes: Vec::new(),
            lists: vec![Vec::new(); size],
            handing: Vec::new(),
            send: Vec::new(),
            recv: Vec::new(),
            counts: vec![0; size],
        }
    }

    /// The rank that owns bucket `b` (of a level the processes share).
    fn owner(&self, b: u32) -> usize {
        self.bucket_ranks[b as usize].0 as usize
    }

    /// The place of the points of bucket `b`: the bucket, or everywhere on a level every process
    /// runs whole.
    pub(crate) fn place_of_bucket(&self, b: usize) -> u32 {
        if self.bounds[self.bucket_stripe[b].0 as usize].is_empty() { EVERYWHERE } else { b as u32 }
    }

    /// True if rank `r` computes the points of `place`.
    pub(crate) fn computes(&self, place: u32, r: usize) -> bool {
        if place == EVERYWHERE || self.bounds[self.bucket_stripe[place as usize].0 as usize].is_empty() {
            return true;
        }
        let (owner, after) = self.bucket_ranks[place as usize];
        owner == r as u32 || after == r as u32
    }

    /// True if this process must hand a point it computed at `place` to others for `next`: it
    /// owns `place`, and a rank that does not compute `place` computes `next`.
    pub(crate) fn hands_over(&self, place: u32, next: u32) -> bool {
        if self.state_owner(place) != Some(self.rank) {
            return false;
        }
        if self.state_owner(next).is_none() {
            // (every process computes it next)
            return (0..self.size).any(|r| !self.computes(place, r));
        }
        let (owner, after) = self.bucket_ranks[next as usize];
        !self.computes(place, owner as usize) || (after != u32::MAX && !self.computes(place, after as usize))
    }

    /// The rank that owns the current state of a point at `place` (to hand it to all), or none
    /// where every process holds it.
    fn state_owner(&self, place: u32) -> Option<usize> {
        if place == EVERYWHERE || self.bounds[self.bucket_stripe[place as usize].0 as usize].is_empty() {
            None
        } else {
            Some(self.owner(place))
        }
    }

    /// Sets the nodes handed over after the nodal phases of this step: those the other
    /// processes reach from their stripes, `shared` (the nodes of the points every process
    /// computes) and `read_nodes`.
    pub(crate) fn prepare_lists(&mut self, shared: impl Iterator<Item = u32>) {
        self.needed.clone_from(&self.halo);
        for n in shared {
            self.needed[n as usize] = true;
        }
        for (need, &read) in self.needed.iter_mut().zip(&self.read_nodes) {
            *need |= read;
        }
        for l in &mut self.lists {
            l.clear();
        }
        for (n, (&need, &q)) in self.needed.iter().zip(&self.node_owner).enumerate() {
            if need && q != u32::MAX {
                self.lists[q as usize].push(n as u32);
            }
        }
    }

    /// Hands the values of the listed nodes from their owners to all, first half: `pack(n, out)`
    /// appends node n's `width` numbers; `extra` (the same length on every process) follows
    /// each process's part. [`ContinuumShare::scatter_nodes`] takes them.
    pub(crate) fn gather_nodes(&mut self, width: usize, extra: &[f64], pack: impl Fn(usize, &mut Vec<f64>)) {
        self.send.clear();
        for &n in &self.lists[self.rank] {
            pack(n as usize, &mut self.send);
        }
        self.send.extend_from_slice(extra);
        for (c, l) in self.counts.iter_mut().zip(&self.lists) {
            *c = l.len() * width + extra.len();
        }
        self.recv.resize(self.counts.iter().sum(), 0.0);
        self.comm.all_gather(&self.send, &self.counts, &mut self.recv);
    }

    /// The second half of [`ContinuumShare::gather_nodes`]: `unpack(n, values)` takes the
    /// numbers of each node another process sent; returns every rank's `extra` (`extra_len`
    /// each), in rank order.
    pub(crate) fn scatter_nodes(
        &self,
        width: usize,
        extra_len: usize,
        mut unpack: impl FnMut(usize, &[f64]),
    ) -> Vec<f64> {
        let mut extras = Vec::with_capacity(self.size * extra_len);
        let mut at = 0;
        for (r, l) in self.lists.iter().enumerate() {
            for &n in l {
                if r != self.rank {
                    unpack(n as usize, &self.recv[at..at + width]);
                }
                at += width;
            }
            extras.extend_from_slice(&self.recv[at..at + extra_len]);
            at += extra_len;
        }
        extras
    }

    /// The largest of `values` (one per node) over the nodes this process computes exactly:
    /// the largest over all nodes once every process's is gathered.
    pub(crate) fn exact_max(&self, values: &[f64]) -> f64 {
        let rank = self.rank as u32;
        values
            .iter()
            .zip(&self.node_owner)
            .filter(|(_, q)| **q == rank || **q == u32::MAX)
            .fold(0.0, |m, (v, _)| m.max(*v))
    }

    /// Hands the values of `nodes` (the same list on every process) from their owners to all,
    /// in `values` (one per node of the grid).
    pub fn share_node_values(&mut self, nodes: &[u32], values: &mut [nanoindent_core::Vec2]) {
        let owners: Vec<u32> = nodes.iter().map(|&n| self.node_owner[n as usize]).collect();
        let rank = self.rank as u32;
        self.send.clear();
        for (&n, &q) in nodes.iter().zip(&owners) {
            if q == rank {
                self.send.extend([values[n as usize].x, values[n as usize].y]);
            }
        }
        for (r, c) in self.counts.iter_mut().enumerate() {
            *c = 2 * owners.iter().filter(|&&q| q == r as u32).count();
        }
        self.recv.resize(self.counts.iter().sum(), 0.0);
        self.comm.all_gather(&self.send, &self.counts, &mut self.recv);
        let mut at = 0;
        for r in 0..self.size as u32 {
            for (&n, &q) in nodes.iter().zip(&owners) {
                if q == r {
                    if r != rank {
                        values[n as usize] = nanoindent_core::Vec2::new(self.recv[at], self.recv[at + 1]);
                    }
                    at += 2;
                }
            }
        }
    }

    /// Every rank's number of points to hand over (`mine` from this one).
    pub(crate) fn point_counts(&self, mine: usize) -> Vec<usize> {
        let mut counts = vec![0.0; self.size];
        self.comm.all_gather(&[mine as f64], &vec![1; self.size], &mut counts);
        counts.iter().map(|&c| c as usize).collect()
    }

    /// Hands points to all, first half: this process sends the points `send` names (`pack(p,
    /// out)` appends a point's `width` numbers), rank r `counts[r]` points.
    /// [`ContinuumShare::scattered_points`] takes them.
    pub(crate) fn gather_points(
        &mut self,
        send: &[u32],
        counts: &[usize],
        width: usize,
        pack: impl Fn(usize, &mut Vec<f64>),
    ) {
        debug_assert_eq!(counts[self.rank], send.len());
        self.send.clear();
        for &p in send {
            self.send.push(p as f64);
            pack(p as usize, &mut self.send);
        }
        for (c, &n) in self.counts.iter_mut().zip(counts) {
            *c = n * (width + 1);
        }
        self.recv.resize(self.counts.iter().sum(), 0.0);
        self.comm.all_gather(&self.send, &self.counts, &mut self.recv);
    }

    /// The points the other processes sent in [`ContinuumShare::gather_points`]: (index, its
    /// `width` numbers), in rank order.
    pub(crate) fn scattered_points(&self, width: usize) -> impl Iterator<Item = (usize, &[f64])> {
        let starts = self.counts.iter().scan(0, |at, &c| {
            let s = *at;
            *at += c;
            Some(s..s + c)
        });
        starts
            .enumerate()
            .filter(|&(r, _)| r != self.rank)
            .flat_map(move |(_, range)| self.recv[range].chunks_exact(width + 1).map(|c| (c[0] as usize, &c[1..])))
    }

    /// Number of points this process computed in the last step.
    pub fn computed_points(&self) -> usize {
        self.active.iter().filter(|&&a| a).count()
    }

    /// The points this process owns the state of (among those whose next place it knows), to
    /// hand to all when every process needs every point.
    pub(crate) fn owned_points(&self) -> Vec<u32> {
        (0..self.current.len() as u32)
            .filter(|&p| self.current[p as usize] && self.state_owner(self.next_place[p as usize]) == Some(self.rank))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cut_balances_the_shares_with_the_stripe_before() {
        let work = [5, 0, 9, 12, 3, 3, 8, 10, 0, 4];
        let share = |b: &[usize], r: usize| -> usize {
            let before = if b[r] > 0 && b[r] < b[r + 1] { work[b[r] - 1] } else { 0 };
            before + work[b[r]..b[r + 1]].iter().sum::<usize>()
        };
        for size in [2, 3, 4] {
            let b = cut(&work, size);
            assert_eq!((b[0], b[size]), (0, work.len()));
            assert!(b.windows(2).all(|w| w[0] <= w[1]), "{b:?}");
            let largest = (0..size).map(|r| share(&b, r)).max().unwrap();
            // no cut into contiguous ranges does better (all of them, by brute force)
            let mut best = usize::MAX;
            let mut cuts = vec![vec![0]];
            for _ in 1..size {
                cuts = cuts
                    .into_iter()
                    .flat_map(|c| (*c.last().unwrap()..=work.len()).map(move |s| [c.clone(), vec![s]].concat()))
                    .collect();
            }
            for mut c in cuts {
                c.push(work.len());
                best = best.min((0..size).map(|r| share(&c, r)).max().unwrap());
            }
            assert_eq!(largest, best, "{size} ranks: {b:?}");
        }
        // with fewer stripes than ranks some own none
        let b = cut(&[1, 1], 3);
        assert!(b.windows(2).all(|w| w[0] <= w[1]) && b[0] == 0 && b[3] == 2, "{b:?}");
    }
}
