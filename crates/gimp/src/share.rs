//! One process's share of a GIMP model's work when several processes run it (`docs/parallel.md`).
//!
//! The solver buckets the points of tensor-product stencils by stripes of four node rows of
//! their level (`solver.rs`); a stripe's points write to its own rows and to the first two rows
//! of the next stripe. A process owns a contiguous range of the stripes of each level and
//! computes the points of its own stripes and of the stripe before them: its own nodes then
//! receive exactly the contributions, in exactly the order, that one process gives them, so the
//! results are the same bits with any number of processes. A point at a level interface (with
//! composite weights) runs on every process that owns a node row within its reach on the levels
//! its weights can touch (a range of ranks), so again every node gets all its contributions in
//! order on its owner. The levels too short to cut, and the interface points that reach them,
//! run on every process.
//!
//! After each nodal phase the owners hand the nodes the others' points read to them: the rows
//! the other processes' points reach into, and every node within reach of the places where
//! interface points can be that several processes compute (a set fixed by the grid and the cut).
//! The other nodes that readers outside the solver name (`read_nodes`) get only their velocity
//! at the end of the step, which their owner computes, with the second of those exchanges.
//! A point's state is current only on the processes that compute it; when it moves to where a
//! process computes it that did not, the process that holds its state for its old place (the
//! owner of its stripe, or the first rank of its range) hands it over.

use crate::grid::GridShape;
use nanoindent_core::comm::Comm;
use std::sync::Arc;

/// The place of a point whose work runs on every process (else a place is a bucket index, or a
/// range of ranks: [`ContinuumShare::rank_range`]).
pub(crate) const EVERYWHERE: u32 = u32::MAX;

/// The flag of a place that is a range of ranks; the ranks are 15 bits each below it.
const RANK_RANGE: u32 = 1 << 31;

/// Ranks a range place can name (the largest is left out: `EVERYWHERE` has all bits set).
const RANGE_RANKS: usize = (1 << 15) - 1;

/// Who computes the points of a place.
enum Computers {
    /// Every process.
    All,
    /// Ranks `lo..=hi`.
    Range(usize, usize),
    /// A bucket's owner and the rank that computes it as the stripe before its own (`u32::MAX`:
    /// none).
    Bucket(u32, u32),
}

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
    /// Per bucket: the place of its points ([`ContinuumShare::place_of_bucket`]).
    pub(crate) bucket_place: Vec<u32>,
    /// Per bucket: the rank that owns it, and the rank that computes it as the stripe before its
    /// own (`u32::MAX`: none); unused on levels every process runs whole.
    bucket_ranks: Vec<(u32, u32)>,
    /// Per node: the rank that owns it, or `u32::MAX` where every process computes it.
    node_owner: Vec<u32>,
    /// Per node: whether a process other than its owner may read it (it reaches it from its
    /// stripes, or it is within reach of where interface points can be).
    halo: Vec<bool>,
    /// Per point: whether this process holds its current state.
    pub(crate) current: Vec<bool>,
    /// Per point: whether this process computes it in this step.
    pub(crate) active: Vec<bool>,
    /// Per point computed in this step: its place (bucket or [`EVERYWHERE`]) in this step and
    /// in the next.
    pub(crate) place: Vec<u32>,
    pub(crate) next_place: Vec<u32>,
    /// The nodes whose velocities a reader outside the solver needs on every process after each
    /// step (the nodes a coupled model's driven atoms read): one flag per node, or empty.
    read_nodes: Vec<bool>,
    /// Per rank, in increasing order: the nodes it hands over after each nodal phase (those
    /// others' points read), and the other `read_nodes` it owns, whose velocities alone it
    /// hands over after the step; whether they are made for the present flags.
    lists: Vec<Vec<u32>>,
    read_lists: Vec<Vec<u32>>,
    lists_made: bool,
    /// The velocities of others' `read_lists` nodes at the end of this step, Å/ps, and whether
    /// the last gather sent them.
    read_velocities: Vec<(u32, nanoindent_core::Vec2)>,
    read_sent: bool,
    /// The points this process hands over after this step.
    pub(crate) handing: Vec<u32>,
    send: Vec<f64>,
    recv: Vec<f64>,
    counts: Vec<usize>,
}

/// The work of a point at a level interface against one with a tensor-product stencil (its
/// composite weights, and more nodes in each map), from the phases' times in a coupled run.
pub(crate) const INTERFACE_POINT_WORK: f64 = 3.0;

/// The heights (Å) where the shares of `size` ranks meet, rank r taking what lies between the
/// (r−1)th and the rth cut: `items` (height, work) in any order, and for each level that is cut
/// its stripes' (middle height, work) in order of height. Besides its own items a rank computes,
/// on every level where it owns a stripe, the stripe just before its first one; the cuts,
/// half-way between items of different heights, make the largest such work as small as a fill
/// from the bottom finds it (a bisection over the largest work allowed). A rank beyond the work
/// gets none.
fn common_cuts(mut items: Vec<(f64, f64)>, stripes: &[Vec<(f64, f64)>], size: usize) -> Vec<f64> {
    if size < 2 {
        return Vec::new();
    }
    items.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut groups: Vec<(f64, f64)> = Vec::new();
    for (h, w) in items {
        match groups.last_mut() {
            Some(g) if g.0 == h => g.1 += w,
            _ => groups.push((h, w)),
        }
    }
    let n = groups.len();
    // cut i (0 ..= n) lies just below group i
    let at = |i: usize| match i {
        0 => f64::NEG_INFINITY,
        i if i == n => f64::INFINITY,
        i => 0.5 * (groups[i - 1].0 + groups[i].0),
    };
    let mut prefix = vec![0.0; n + 1];
    for (i, g) in groups.iter().enumerate() {
        prefix[i + 1] = prefix[i] + g.1;
    }
    // the work of the rank between cuts lo and hi
    let work = |lo: usize, hi: usize| {
        let mut w = prefix[hi] - prefix[lo];
        if lo > 0 {
            let (a, b) = (at(lo), at(hi));
            for level in stripes {
                let first = level.partition_point(|s| s.0 < a);
                if first > 0 && first < level.len() && level[first].0 < b {
                    w += level[first - 1].1;
                }
            }
        }
        w
    };
    let fill = |limit: f64| -> Option<Vec<usize>> {
        let (mut cuts, mut lo) = (Vec::with_capacity(size - 1), 0);
        for _ in 1..size {
            let mut hi = lo;
            while hi < n && work(lo, hi + 1) <= limit {
                hi += 1;
            }
            cuts.push(hi);
            lo = hi;
        }
        (work(lo, n) <= limit).then_some(cuts)
    };
    let total = prefix[n];
    let (mut low, mut high) = (total / size as f64, total);
    for _ in 0..60 {
        let mid = 0.5 * (low + high);
        if fill(mid).is_some() {
            high = mid;
        } else {
            low = mid;
        }
    }
    fill(high).expect("all the work on one rank fits").into_iter().map(at).collect()
}

/// Height (Å) of the middle of stripe `s` of `n` of a level of shape `shape` (the last stripe
/// takes the rows left over).
fn stripe_middle(shape: &GridShape, s: usize, n: usize) -> f64 {
    let first = s * ROWS;
    let end = if s + 1 == n { shape.ny } else { (first + ROWS).min(shape.ny) };
    shape.origin.y + 0.5 * (first + end - 1) as f64 * shape.h
}

impl ContinuumShare {
    /// A share for levels of shapes `levels` with nodes numbered level by level and row by row
    /// (`cuttable[k]` false for a level every process runs whole), with `work[k][s]` points in
    /// stripe s of level k, `interface_y` the heights (Å) of the points at level interfaces, and
    /// `points` points. Every level is cut at the same heights (where the work of all, stripes
    /// and interface points, is balanced, with the stripe before a process's own on each level
    /// counted if `count_stripe_before`), so that an interface point's nodes on the levels
    /// around it mostly have one owner.
    pub(crate) fn new(
        comm: Arc<dyn Comm>,
        levels: &[GridShape],
        cuttable: &[bool],
        work: &[Vec<usize>],
        interface_y: &[f64],
        points: usize,
        count_stripe_before: bool,
    ) -> Self {
        let (rank, size) = (comm.rank(), comm.size());
        let cut_here = |k: usize| cuttable[k] && work[k].len() >= 2;
        let stripes: Vec<Vec<(f64, f64)>> = (0..levels.len())
            .filter(|&k| cut_here(k))
            .map(|k| {
                (0..work[k].len()).map(|s| (stripe_middle(&levels[k], s, work[k].len()), work[k][s] as f64)).collect()
            })
            .collect();
        let mut items: Vec<(f64, f64)> = interface_y.iter().map(|&y| (y, INTERFACE_POINT_WORK)).collect();
        items.extend(stripes.iter().flatten().copied());
        let cuts = common_cuts(items, if count_stripe_before { &stripes } else { &[] }, size);
        let mut bounds = Vec::new();
        let (mut bucket_stripe, mut computes_bucket, mut bucket_ranks) = (Vec::new(), Vec::new(), Vec::new());
        let (mut node_owner, mut halo) = (Vec::new(), Vec::new());
        for (k, (shape, w)) in levels.iter().zip(work).enumerate() {
            let (nx, ny, n) = (shape.nx, shape.ny, w.len());
            let b: Vec<usize> = if cut_here(k) {
                // (rank r takes the stripes whose middles lie between its cuts)
                let below = |y: f64| (0..n).filter(|&s| stripe_middle(shape, s, n) < y).count();
                std::iter::once(0).chain(cuts.iter().map(|&y| below(y))).chain(std::iter::once(n)).collect()
            } else {
                Vec::new()
            };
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
        let mut share = ContinuumShare {
            comm,
            rank,
            size,
            bounds,
            bucket_stripe,
            computes_bucket,
            bucket_place: Vec::new(),
            bucket_ranks,
            node_owner,
            halo,
            current: vec![true; points],
            active: vec![true; points],
            place: vec![EVERYWHERE; points],
            next_place: vec![EVERYWHERE; points],
            read_nodes: Vec::new(),
            lists: vec![Vec::new(); size],
            read_lists: vec![Vec::new(); size],
            lists_made: false,
            read_velocities: Vec::new(),
            read_sent: false,
            handing: Vec::new(),
            send: Vec::new(),
            recv: Vec::new(),
            counts: vec![0; size],
        };
        share.bucket_place = (0..share.bucket_stripe.len()).map(|b| share.place_of_bucket(b)).collect();
        share
    }

    /// The place of the points of bucket `b`: the bucket, or everywhere on a level every process
    /// runs whole.
    pub(crate) fn place_of_bucket(&self, b: usize) -> u32 {
        if self.bounds[self.bucket_stripe[b].0 as usize].is_empty() { EVERYWHERE } else { b as u32 }
    }

    /// Hands over the nodes `nodes` flags (one flag per node) too after each nodal phase, from
    /// their owners to all.
    pub(crate) fn hand_over_too(&mut self, nodes: &[bool]) {
        for ((h, &q), &n) in self.halo.iter_mut().zip(&self.node_owner).zip(nodes) {
            *h |= n && q != u32::MAX;
        }
        self.lists_made = false;
    }

    /// The nodes whose velocities a reader outside the solver needs on every process after
    /// each step: one flag per node, or empty.
    pub fn read_nodes(&self) -> &[bool] {
        &self.read_nodes
    }

    /// The rank that owns node `n` (computes its values and hands them over), or none where
    /// every process computes it.
    pub fn owner_of(&self, n: usize) -> Option<usize> {
        let q = self.node_owner[n];
        (q != u32::MAX).then_some(q as usize)
    }

    /// The flags of [`ContinuumShare::read_nodes`], to change.
    pub fn read_nodes_mut(&mut self) -> &mut Vec<bool> {
        self.lists_made = false;
        &mut self.read_nodes
    }

    /// True if one rank alone computes the points of `place`.
    pub(crate) fn one_rank(&self, place: u32) -> bool {
        matches!(self.computers(place), Computers::Range(lo, hi) if lo == hi)
    }

    /// The place of ranks `lo..=hi` (every process, if the ranks are too many to name).
    fn rank_range(&self, lo: usize, hi: usize) -> u32 {
        if self.size > RANGE_RANKS { EVERYWHERE } else { RANK_RANGE | ((lo as u32) << 15) | hi as u32 }
    }

    /// Who computes the points of `place`.
    fn computers(&self, place: u32) -> Computers {
        if place == EVERYWHERE {
            Computers::All
        } else if place & RANK_RANGE != 0 {
            Computers::Range(((place >> 15) & RANGE_RANKS as u32) as usize, (place & RANGE_RANKS as u32) as usize)
        } else if self.bounds[self.bucket_stripe[place as usize].0 as usize].is_empty() {
            Computers::All
        } else {
            let (owner, after) = self.bucket_ranks[place as usize];
            Computers::Bucket(owner, after)
        }
    }

    /// The place of a point at a level interface whose nodes lie in the rows `rows` (level,
    /// first row, last row) of their levels: the ranks that own any of those rows (every
    /// process if one of the levels is not cut).
    pub(crate) fn interface_place(&self, rows: impl Iterator<Item = (usize, usize, usize)>) -> u32 {
        let (mut lo, mut hi) = (usize::MAX, 0);
        for (k, j0, j1) in rows {
            let b = &self.bounds[k];
            if b.is_empty() {
                return EVERYWHERE;
            }
            let n = b[self.size];
            // the rank owning a row's stripe: the last whose range starts at or before it
            let owner = |j: usize| b.partition_point(|&start| start <= (j / ROWS).min(n - 1)) - 1;
            lo = lo.min(owner(j0));
            hi = hi.max(owner(j1));
        }
        if lo > hi { EVERYWHERE } else { self.rank_range(lo.min(self.size - 1), hi.min(self.size - 1)) }
    }

    /// True if rank `r` computes the points of `place`.
    pub(crate) fn computes(&self, place: u32, r: usize) -> bool {
        match self.computers(place) {
            Computers::All => true,
            Computers::Range(lo, hi) => (lo..=hi).contains(&r),
            Computers::Bucket(owner, after) => owner == r as u32 || after == r as u32,
        }
    }

    /// True if this process must hand a point it computed at `place` to others for `next`: it
    /// holds the state for `place` ([`ContinuumShare::state_owner`]), and a rank that does not
    /// compute `place` computes `next`.
    pub(crate) fn hands_over(&self, place: u32, next: u32) -> bool {
        // (a point that keeps its place goes to no process that did not compute it)
        if next == place || self.state_owner(place) != Some(self.rank) {
            return false;
        }
        let misses = |r: usize| !self.computes(place, r);
        match self.computers(next) {
            Computers::All => (0..self.size).any(misses),
            Computers::Range(lo, hi) => (lo..=hi).any(misses),
            Computers::Bucket(owner, after) => misses(owner as usize) || (after != u32::MAX && misses(after as usize)),
        }
    }

    /// The rank that hands the current state of a point at `place` to others (the owner of its
    /// bucket, the first rank of its range), or none where every process holds it.
    fn state_owner(&self, place: u32) -> Option<usize> {
        match self.computers(place) {
            Computers::All => None,
            Computers::Range(lo, _) => Some(lo),
            Computers::Bucket(owner, _) => Some(owner as usize),
        }
    }

    /// Makes the lists of the nodes handed over, if the flags have changed: those others'
    /// points may read (`halo`), and the other `read_nodes`.
    pub(crate) fn prepare_lists(&mut self) {
        if self.lists_made {
            return;
        }
        for l in self.lists.iter_mut().chain(&mut self.read_lists) {
            l.clear();
        }
        let read = |n: usize| self.read_nodes.get(n).copied().unwrap_or(false);
        for (n, (&need, &q)) in self.halo.iter().zip(&self.node_owner).enumerate() {
            if q == u32::MAX {
                continue;
            }
            if need {
                self.lists[q as usize].push(n as u32);
            } else if read(n) {
                self.read_lists[q as usize].push(n as u32);
            }
        }
        self.lists_made = true;
    }

    /// Hands the values of the listed nodes from their owners to all, first half: `pack(n, out)`
    /// appends node n's `width` numbers; `extra` (the same length on every process) follows
    /// each process's part. [`ContinuumShare::scatter_nodes`] takes them.
    pub(crate) fn gather_nodes(&mut self, width: usize, extra: &[f64], pack: impl Fn(usize, &mut Vec<f64>)) {
        self.gather_nodes_and_read(width, extra, pack, None);
    }

    /// As [`ContinuumShare::gather_nodes`], with the velocities (`velocity(n)`, of the owner's
    /// nodes) of the read nodes that no other process's points read if `velocity` is given;
    /// [`ContinuumShare::scatter_nodes`] keeps those for
    /// [`ContinuumShare::read_velocities`].
    pub(crate) fn gather_nodes_and_read(
        &mut self,
        width: usize,
        extra: &[f64],
        pack: impl Fn(usize, &mut Vec<f64>),
        velocity: Option<&dyn Fn(usize) -> nanoindent_core::Vec2>,
    ) {
        self.send.clear();
        for &n in &self.lists[self.rank] {
            pack(n as usize, &mut self.send);
        }
        let read = velocity.is_some();
        if let Some(velocity) = velocity {
            for &n in &self.read_lists[self.rank] {
                self.send.extend(velocity(n as usize).to_array());
            }
        }
        self.send.extend_from_slice(extra);
        for (c, (l, rl)) in self.counts.iter_mut().zip(self.lists.iter().zip(&self.read_lists)) {
            *c = l.len() * width + if read { 2 * rl.len() } else { 0 } + extra.len();
        }
        self.recv.resize(self.counts.iter().sum(), 0.0);
        self.comm.all_gather(&self.send, &self.counts, &mut self.recv);
        self.read_sent = read;
    }

    /// The second half of [`ContinuumShare::gather_nodes`]: `unpack(n, values)` takes the
    /// numbers of each node another process sent; returns every rank's `extra` (`extra_len`
    /// each), in rank order.
    pub(crate) fn scatter_nodes(
        &mut self,
        width: usize,
        extra_len: usize,
        mut unpack: impl FnMut(usize, &[f64]),
    ) -> Vec<f64> {
        let mut extras = Vec::with_capacity(self.size * extra_len);
        let mut at = 0;
        self.read_velocities.clear();
        for (r, (l, rl)) in self.lists.iter().zip(&self.read_lists).enumerate() {
            for &n in l {
                if r != self.rank {
                    unpack(n as usize, &self.recv[at..at + width]);
                }
                at += width;
            }
            if self.read_sent {
                for &n in rl {
                    if r != self.rank {
                        let v = &self.recv[at..at + 2];
                        self.read_velocities.push((n, nanoindent_core::Vec2::new(v[0], v[1])));
                    }
                    at += 2;
                }
            }
            extras.extend_from_slice(&self.recv[at..at + extra_len]);
            at += extra_len;
        }
        extras
    }

    /// The velocities (Å/ps) of the read nodes of other processes that no point of this one
    /// reads, as the last [`ContinuumShare::scatter_nodes`] after
    /// [`ContinuumShare::gather_nodes_and_read`] received them.
    pub fn read_velocities(&self) -> &[(u32, nanoindent_core::Vec2)] {
        &self.read_velocities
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
        let mut numbers: Vec<f64> = nodes.iter().flat_map(|&n| values[n as usize].to_array()).collect();
        self.share_node_numbers(nodes, 2, &mut numbers);
        for (&n, v) in nodes.iter().zip(numbers.chunks_exact(2)) {
            values[n as usize] = nanoindent_core::Vec2::new(v[0], v[1]);
        }
    }

    /// Hands `width` numbers per node of `nodes` (the same list on every process) from their
    /// owners to all: `numbers` holds them in the order of `nodes`, and the entries of the nodes
    /// another process owns are replaced by its numbers (a node every process computes keeps
    /// this process's).
    pub fn share_node_numbers(&mut self, nodes: &[u32], width: usize, numbers: &mut [f64]) {
        assert_eq!(numbers.len(), nodes.len() * width, "{width} numbers per node");
        let owners: Vec<u32> = nodes.iter().map(|&n| self.node_owner[n as usize]).collect();
        let rank = self.rank as u32;
        self.send.clear();
        for (e, &q) in numbers.chunks_exact(width).zip(&owners) {
            if q == rank {
                self.send.extend_from_slice(e);
            }
        }
        for (r, c) in self.counts.iter_mut().enumerate() {
            *c = width * owners.iter().filter(|&&q| q == r as u32).count();
        }
        self.recv.resize(self.counts.iter().sum(), 0.0);
        self.comm.all_gather(&self.send, &self.counts, &mut self.recv);
        let mut at = 0;
        for r in 0..self.size as u32 {
            for (e, &q) in numbers.chunks_exact_mut(width).zip(&owners) {
                if q == r {
                    if r != rank {
                        e.copy_from_slice(&self.recv[at..at + width]);
                    }
                    at += width;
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
    use nanoindent_core::Vec2;

    #[test]
    fn the_common_cuts_balance_the_work_in_order_of_height() {
        let items: Vec<(f64, f64)> = (0..10).map(|k| (k as f64, 1.0)).collect();
        assert_eq!(common_cuts(items.clone(), &[], 2), [4.5]);
        // in any order; the largest share as small as it can be (4 of 10 for 3 ranks)
        assert_eq!(common_cuts(items.iter().rev().copied().collect(), &[], 3), [3.5, 7.5]);
        // a heavy item is not split, nor are items of one height
        assert_eq!(common_cuts(vec![(0.0, 1.0), (1.0, 1.0), (2.0, 8.0)], &[], 2), [1.5]);
        assert_eq!(common_cuts(vec![(0.0, 3.0), (1.0, 1.0), (1.0, 1.0), (2.0, 1.0)], &[], 2), [0.5]);
        // ranks beyond the work get none
        assert_eq!(common_cuts(vec![(1.0, 1.0)], &[], 3), [f64::INFINITY, f64::INFINITY]);
    }

    #[test]
    fn the_common_cuts_count_the_stripe_before_a_ranks_first_one() {
        // two levels of ten stripes of 10 points each, the coarse one's stripes at 0, 10, … 90,
        // the fine one's at 40.5, 41.5, … 49.5; rank 1 also computes the stripe below its
        // first one on each level it owns stripes of
        let coarse: Vec<(f64, f64)> = (0..10).map(|s| (10.0 * s as f64, 10.0)).collect();
        let fine: Vec<(f64, f64)> = (0..10).map(|s| (40.5 + s as f64, 10.0)).collect();
        let stripes = vec![coarse, fine];
        let items: Vec<(f64, f64)> = stripes.iter().flatten().copied().collect();
        let cuts = common_cuts(items.clone(), &stripes, 2);
        // an even split of the 200 points (at 45) would give rank 1 its 100 and the two stripes
        // before them, 120: the cut moves up a fine stripe, to 46, where rank 0 has 110 and rank 1
        // 90 + 20
        let share = |lo: f64, hi: f64| items.iter().filter(|i| i.0 >= lo && i.0 < hi).map(|i| i.1).sum::<f64>();
        let (below, above) = (share(f64::NEG_INFINITY, cuts[0]), share(cuts[0], f64::INFINITY));
        assert!(below > above, "the rank above the cut has less of its own: {below} and {above} at {cuts:?}");
        assert_eq!((below, above, cuts[0]), (110.0, 90.0, 46.0));
        // without the stripes named, the plain even split
        assert_eq!(share(f64::NEG_INFINITY, common_cuts(items.clone(), &[], 2)[0]), 100.0);
    }

    #[test]
    fn a_point_that_keeps_its_place_is_handed_to_no_one() {
        let shape = |y0: f64, h: f64| GridShape { origin: Vec2::new(0.0, y0), h, nx: 5, ny: 16, periodic: [false; 2] };
        let levels = [shape(0.0, 4.0), shape(16.0, 2.0), shape(16.0, 1.0)];
        let work = vec![vec![10; 4], vec![10; 4], vec![10; 4]];
        for (rank, comm) in nanoindent_core::comm::ThreadGroup::new(3).into_iter().enumerate() {
            let share = ContinuumShare::new(Arc::new(comm), &levels, &[true, true, false], &work, &[], 0, false);
            let mut places: Vec<u32> = (0..share.bucket_stripe.len()).map(|b| share.place_of_bucket(b)).collect();
            places
                .extend((0..3).flat_map(|lo| (lo..3).map(move |hi| (lo, hi))).map(|(lo, hi)| share.rank_range(lo, hi)));
            places.push(EVERYWHERE);
            let mut handed = 0;
            for &p in &places {
                assert!(!share.hands_over(p, p), "rank {rank} hands over a point that stays at {p:#x}");
                handed += places.iter().filter(|&&q| share.hands_over(p, q)).count();
            }
            // (and some that move, where it holds their state: not a share that never hands over)
            assert!(handed > 0, "rank {rank} hands over no point");
        }
    }

    #[test]
    fn every_level_is_cut_at_the_same_height() {
        // a coarse level (stripes 16 Å high, middles at 6, 22, 38, 54 Å) and a fine one above
        // its lower part (stripes 8 Å high, middles at 19, 27, 35, 43 Å), ten points a stripe
        let shape = |y0: f64, h: f64| GridShape { origin: Vec2::new(0.0, y0), h, nx: 5, ny: 16, periodic: [false; 2] };
        let levels = [shape(0.0, 4.0), shape(16.0, 2.0)];
        let work = vec![vec![10; 4], vec![10; 4]];
        let comm: Arc<dyn Comm> = Arc::new(nanoindent_core::comm::ThreadGroup::new(2).remove(0));
        let share = |interface_y: &[f64], before: bool| {
            ContinuumShare::new(comm.clone(), &levels, &[true, true], &work, interface_y, 0, before)
        };
        // the halves meet at 31 Å: two stripes of each level below, two above
        assert_eq!(share(&[], false).bounds, [vec![0, 2, 4], vec![0, 2, 4]]);
        // interface points high up (30 units at 50 Å) move the cut up, to 40.5 Å, past a stripe
        // of each level (60 against 50)
        assert_eq!(share(&[50.0; 10], false).bounds, [vec![0, 3, 4], vec![0, 3, 4]]);
        // counting the stripe before its own, which rank 1 computes on both levels (at 22 and 27
        // Å), moves the first cut up to 36.5 Å, where each has 50
        assert_eq!(share(&[], true).bounds, [vec![0, 2, 4], vec![0, 3, 4]]);
        // and the second to 46 Å (70 against 40 and a coarse stripe before them; the fine level
        // is then rank 0's alone)
        assert_eq!(share(&[50.0; 10], true).bounds, [vec![0, 3, 4], vec![0, 4, 4]]);
    }
}
