//! Cell lists and half Verlet lists with a skin, coloured in stripes for deterministic threads.
//!
//! Atoms are binned in square-ish cells no smaller than `cutoff + skin`; each pair closer than that
//! is stored once (a half list), with the periodic image it was found through. The list is rebuilt
//! when any atom has moved more than half the skin since the last build; periodic coordinates are
//! wrapped only then, so stored image shifts stay valid between builds.
//!
//! **Stripe colouring.** The box is cut into horizontal stripes at least `cutoff + skin` high
//! (where y does not wrap, of even height either side of the height that halves the pair work of
//! the last build, so that two processes share the work evenly; see [`crate::decompose`]). A
//! pair is owned by one of its atoms: the lower index if both lie in one stripe, otherwise the atom
//! of the lower stripe (cyclically, for periodic y). So the owner's loop writes only to its own
//! stripe and the next one. Even stripes are processed in parallel, then odd ones; no two threads
//! write to the same atom, and every atom receives its contributions in the same order whatever
//! the number of threads — the sums are bitwise reproducible.
//!
//! Each atom's entries list the neighbours in its own stripe first, then those in the next
//! stripe ([`NeighborList::next_stripe_range`]): a process that computes a stripe only for the
//! contributions its pairs make to the next one can take those alone.
//!
//! Several processes can share a build ([`NeighborList::build_shared`]): each searches the
//! pairs of its run of the atoms, and they gather the runs.

use crate::decompose::{atom_work, reaching_work};
use crate::simbox::SimBox;
use nanoindent_core::Vec2;
use nanoindent_core::comm::Comm;
use rayon::prelude::*;

/// Bits of a list entry that hold the neighbour's index; the top 4 bits hold its image code.
pub const INDEX_BITS: u32 = 28;
const INDEX_MASK: u32 = (1 << INDEX_BITS) - 1;

/// Why a neighbour list could not be built.
#[derive(Debug, thiserror::Error)]
pub enum NeighborError {
    /// A periodic direction is shorter than three list cutoffs.
    #[error("the periodic box is {length:.3} Å long in {axis}, shorter than 3 × (cutoff + skin) = {min:.3} Å")]
    BoxTooSmall {
        /// "x" or "y".
        axis: &'static str,
        /// The box length, Å.
        length: f64,
        /// The smallest allowed length, Å.
        min: f64,
    },
    /// An atom's position is not finite, or the atoms spread far beyond what they fill: an atom
    /// has left the model (an unstable run).
    #[error(
        "atom {index} is at ({x:.4e}, {y:.4e}) Å, far from the others: the run became unstable \
         (a smaller time step, or a firmer boundary, may help)"
    )]
    AtomLost {
        /// Index of the atom farthest out.
        index: usize,
        /// Its position, Å.
        x: f64,
        /// Its position, Å.
        y: f64,
    },
    /// More atoms than a list entry can index.
    #[error("{0} atoms exceed the neighbour-list limit of 2^28")]
    TooManyAtoms(usize),
}

/// A half Verlet list (CSR layout) with its stripe colouring.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct NeighborList {
    /// Force cutoff, Å.
    pub cutoff_a: f64,
    /// Skin, Å.
    pub skin_a: f64,
    offsets: Vec<u32>,
    /// Per atom: where its entries into the next stripe start (between `offsets[i]` and
    /// `offsets[i + 1]`).
    next_stripe_starts: Vec<u32>,
    entries: Vec<u32>,
    shifts: [Vec2; 9],
    stripe_offsets: Vec<u32>,
    stripe_atoms: Vec<u32>,
    phase_stripes: [Vec<u32>; 2],
    /// Whether the stripes wrap around in y (the last one's pairs reach into the first).
    #[serde(default)]
    periodic_y: bool,
    x_at_build: Vec<Vec2>,
    /// Number of builds so far.
    pub builds: u64,
}

/// The stripes of a y extent that does not wrap: `below` bands of even height from `lo` up to
/// `split`, and `above` from there to the top, each at least one list radius high. `split` is
/// where the pair work of the last build is halved, so that two processes can share it evenly
/// at a stripe boundary (a uniform cut would leave them up to half a stripe apart, and the work
/// of a stripe moves as the atoms do).
#[derive(Clone, Copy, Debug)]
struct Bands {
    lo: f64,
    split: f64,
    below: usize,
    above: usize,
    /// Band heights below and above `split`, Å.
    h_below: f64,
    h_above: f64,
}

/// Bins of the histogram of work over height in [`Bands::new`].
const WORK_BINS: usize = 1024;

impl Bands {
    /// The bands for atoms at `x` between heights `lo` and `hi` (Å) with list radius `rl`, from
    /// the pairs of the last build, counted as the cut among processes counts them (`None`: one
    /// unit per atom). `None` if a side would be less than a list radius high.
    fn new(x: &[Vec2], lo: f64, hi: f64, rl: f64, last: Option<LastWork<'_>>) -> Option<Bands> {
        let len = hi - lo;
        if len < 2.0 * rl || x.is_empty() {
            return None;
        }
        // (the work of the pairs and atoms, as the cut among processes counts it)
        let work = |i: usize| last.as_ref().map_or(1, |w| atom_work((w.offsets[i + 1] - w.offsets[i]) as usize));
        let bin = |y: f64| (((y - lo) / len * WORK_BINS as f64) as usize).min(WORK_BINS - 1);
        let mut hist = [0u64; WORK_BINS];
        for (i, p) in x.iter().enumerate() {
            hist[bin(p.y)] += work(i);
        }
        let total: u64 = hist.iter().sum();
        // the height below which the work is `target`
        let height_of = |target: u64| {
            let (mut below, mut edge) = (0u64, 0usize);
            while edge < WORK_BINS && below + hist[edge] <= target {
                below += hist[edge];
                edge += 1;
            }
            // (the bin the target falls in goes to the side it is mostly on)
            if edge < WORK_BINS && target - below > below + hist[edge] - target {
                edge += 1;
            }
            (lo + len * edge as f64 / WORK_BINS as f64).clamp(lo + rl, hi - rl)
        };
        // the lower share is to equal the upper one with what its process computes of the stripe
        // below it (the pairs that cross the split): with the mean over the last build's stripe
        // boundaries first, then with those that cross there
        let split = match &last {
            Some(w) => height_of((total + w.crossing_at(x, height_of((total + w.mean_crossing()) / 2), rl)) / 2),
            None => height_of(total / 2),
        };
        let (below, above) = (((split - lo) / rl).floor() as usize, ((hi - split) / rl).floor() as usize);
        (below >= 1 && above >= 1).then(|| Bands {
            lo,
            split,
            below,
            above,
            h_below: ((split - lo) / below as f64).max(rl),
            h_above: ((hi - split) / above as f64).max(rl),
        })
    }

    /// Number of stripes.
    fn count(&self) -> usize {
        self.below + self.above
    }

    /// The stripe of height `y`, Å.
    fn of(&self, y: f64) -> u32 {
        let s = if y < self.split {
            (((y - self.lo) / self.h_below) as usize).min(self.below - 1)
        } else {
            self.below + (((y - self.split) / self.h_above) as usize).min(self.above - 1)
        };
        s as u32
    }
}

/// The per-atom layout of the last build, as [`Bands::new`] reads it.
struct LastWork<'a> {
    offsets: &'a [u32],
    next_starts: &'a [u32],
    entries: &'a [u32],
    /// Stripe boundaries of the last build that pairs cross.
    boundaries: usize,
}

impl LastWork<'_> {
    /// The work of the pairs that cross a stripe boundary, the mean over the boundaries.
    fn mean_crossing(&self) -> u64 {
        let n = self.next_starts.len();
        let crossing: u64 = (0..n).map(|i| reaching_work((self.offsets[i + 1] - self.next_starts[i]) as usize)).sum();
        crossing / self.boundaries.max(1) as u64
    }

    /// The work of the pairs of the last build that cross the height `y` (Å) for atoms at `x`,
    /// each pair taken by its lower atom, as a stripe boundary there would count it.
    fn crossing_at(&self, x: &[Vec2], y: f64, rl: f64) -> u64 {
        let mut count = vec![0u32; x.len()];
        for (a, p) in x.iter().enumerate().filter(|(_, p)| (p.y - y).abs() < rl) {
            for &e in &self.entries[self.offsets[a] as usize..self.offsets[a + 1] as usize] {
                // (y does not wrap: an image shift leaves heights alone)
                let b = (e & INDEX_MASK) as usize;
                let (low, high) = if p.y <= x[b].y { (a, b) } else { (b, a) };
                if x[low].y < y && x[high].y >= y {
                    count[low] += 1;
                }
            }
        }
        count.iter().map(|&c| reaching_work(c as usize)).sum()
    }
}

/// Where the runs of atoms that `size` processes search in a shared build of `n` atoms start,
/// with `n` at the end: runs of about equal numbers of pairs in the last build `last` (its entry
/// offsets, if it was made for `n` atoms), else of equal numbers of atoms.
fn search_runs(n: usize, size: usize, last: &[u32]) -> Vec<usize> {
    if last.len() != n + 1 {
        return (0..=size).map(|r| n * r / size).collect();
    }
    let total = u64::from(last[n]);
    let start = |r: usize| last.partition_point(|&o| u64::from(o) * (size as u64) < total * r as u64).min(n);
    (0..=size).map(|r| if r == size { n } else { start(r) }).collect()
}

/// Two `u32` in the bits of one `f64` (which a gather among processes copies unchanged).
fn packed(a: u32, b: u32) -> f64 {
    f64::from_bits((u64::from(a) << 32) | u64::from(b))
}

/// The two `u32` of [`packed`].
fn unpacked(x: f64) -> [u32; 2] {
    let bits = x.to_bits();
    [(bits >> 32) as u32, bits as u32]
}

/// Every process's run of a shared build (`runs` from [`search_runs`]), gathered in rank order
/// (so in atom order): per atom its two entry counts, and all the entries.
fn gather_runs(comm: &dyn Comm, runs: &[usize], pieces: &[(Vec<[u32; 2]>, Vec<u32>)]) -> (Vec<[u32; 2]>, Vec<u32>) {
    let n = runs[comm.size()];
    let counts: Vec<f64> = pieces.iter().flat_map(|(c, _)| c.iter().map(|&[own, k]| packed(own, k))).collect();
    let lengths: Vec<usize> = runs.windows(2).map(|r| r[1] - r[0]).collect();
    let mut all_counts = vec![0.0; n];
    comm.all_gather(&counts, &lengths, &mut all_counts);
    let all_counts: Vec<[u32; 2]> = all_counts.into_iter().map(unpacked).collect();
    // each rank's entries two to a number (the last one padded)
    let entries: Vec<usize> =
        runs.windows(2).map(|r| all_counts[r[0]..r[1]].iter().map(|c| c[1] as usize).sum()).collect();
    let lengths: Vec<usize> = entries.iter().map(|e| e.div_ceil(2)).collect();
    let mut local = pieces.iter().flat_map(|(_, e)| e.iter().copied());
    let send: Vec<f64> =
        (0..lengths[comm.rank()]).map(|_| packed(local.next().unwrap_or(0), local.next().unwrap_or(0))).collect();
    let mut all = vec![0.0; lengths.iter().sum()];
    comm.all_gather(&send, &lengths, &mut all);
    let mut gathered = Vec::with_capacity(2 * all.len());
    let mut at = 0;
    for (&len, &count) in lengths.iter().zip(&entries) {
        gathered.extend(all[at..at + len].iter().flat_map(|&x| unpacked(x)).take(count));
        at += len;
    }
    (all_counts, gathered)
}

/// Image code of shifts (sx, sy) ∈ {−1, 0, 1}².
#[inline]
fn image_code(sx: i32, sy: i32) -> u32 {
    ((sx + 1) + 3 * (sy + 1)) as u32
}

impl NeighborList {
    /// An empty list for a force cutoff and skin (Å); call [`NeighborList::build`] before use.
    pub fn new(cutoff_a: f64, skin_a: f64) -> Self {
        NeighborList { cutoff_a, skin_a, ..Default::default() }
    }

    /// The list radius, cutoff + skin, Å.
    pub fn list_radius(&self) -> f64 {
        self.cutoff_a + self.skin_a
    }

    /// Positions at the last build (empty before the first).
    pub fn positions_at_build(&self) -> &[Vec2] {
        &self.x_at_build
    }

    /// True if a largest squared displacement `max_sq` (Å²) since the last build exceeds half the skin.
    pub fn exceeds_half_skin(&self, max_sq: f64) -> bool {
        max_sq > 0.25 * self.skin_a * self.skin_a
    }

    /// True if some atom has moved more than half the skin since the last build (or none was made).
    pub fn needs_rebuild(&self, x: &[Vec2]) -> bool {
        if self.x_at_build.len() != x.len() {
            return true;
        }
        let limit = 0.25 * self.skin_a * self.skin_a;
        x.par_iter().with_min_len(4096).zip(self.x_at_build.par_iter()).any(|(a, b)| (*a - *b).length_squared() > limit)
    }

    /// The per-atom layout of the last build, if it was made for `n` atoms.
    fn last_work(&self, n: usize) -> Option<LastWork<'_>> {
        (self.offsets.len() == n + 1 && self.next_stripe_starts.len() == n).then(|| LastWork {
            offsets: &self.offsets,
            next_starts: &self.next_stripe_starts,
            entries: &self.entries,
            boundaries: self.stripe_count().saturating_sub(1),
        })
    }

    /// Wraps periodic coordinates into the box and rebuilds the list for positions `x`.
    pub fn build(&mut self, x: &mut [Vec2], bx: &SimBox) -> Result<(), NeighborError> {
        self.build_among(x, bx, None)
    }

    /// As [`NeighborList::build`], with the search for pairs shared among the processes of
    /// `comm`: each searches the pairs of a run of the atoms (in index order, of about equal
    /// numbers of pairs in the last build), and all gather the runs, so that every process holds
    /// the list one process would build, bit for bit.
    /// Every process must call it at once, with the same positions.
    pub fn build_shared(&mut self, x: &mut [Vec2], bx: &SimBox, comm: &dyn Comm) -> Result<(), NeighborError> {
        self.build_among(x, bx, (comm.size() > 1).then_some(comm))
    }

    /// [`NeighborList::build`], the pairs searched among the processes of `comm` if some.
    fn build_among(&mut self, x: &mut [Vec2], bx: &SimBox, comm: Option<&dyn Comm>) -> Result<(), NeighborError> {
        let n = x.len();
        if n >= INDEX_MASK as usize {
            return Err(NeighborError::TooManyAtoms(n));
        }
        let rl = self.list_radius();
        for p in x.iter_mut() {
            bx.wrap(p);
        }
        // extent of the binning region per direction
        let (mut lo, mut hi) = (Vec2::splat(f64::MAX), Vec2::splat(f64::MIN));
        for p in x.iter() {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        if n == 0 {
            lo = Vec2::ZERO;
            hi = Vec2::ONE;
        }
        let mut ncell = [1usize; 2];
        let mut origin = [0.0; 2];
        let mut width = [1.0; 2];
        for (d, axis) in [(0usize, "x"), (1, "y")] {
            if bx.periodic[d] {
                let len = bx.lengths()[d];
                if len < 3.0 * rl {
                    return Err(NeighborError::BoxTooSmall { axis, length: len, min: 3.0 * rl });
                }
                ncell[d] = (len / rl).floor() as usize;
                origin[d] = bx.lo[d];
                width[d] = len / ncell[d] as f64;
            } else {
                let len = (hi[d] - lo[d]).max(1e-9);
                ncell[d] = ((len / rl).floor() as usize).max(1);
                origin[d] = lo[d];
                width[d] = (len / ncell[d] as f64).max(rl);
            }
        }
        for (k, s) in self.shifts.iter_mut().enumerate() {
            let (sx, sy) = ((k % 3) as i32 - 1, (k / 3) as i32 - 1);
            *s = bx.image_shift(sx, sy);
        }
        let cell_of = |p: Vec2| -> (usize, usize) {
            let cx = (((p.x - origin[0]) / width[0]) as isize).clamp(0, ncell[0] as isize - 1) as usize;
            let cy = (((p.y - origin[1]) / width[1]) as isize).clamp(0, ncell[1] as isize - 1) as usize;
            (cx, cy)
        };
        // counting sort of atoms into cells (atoms of a cell in increasing index)
        let ncells = ncell[0].saturating_mul(ncell[1]);
        // a cell grid far larger than the atoms need (or a non-finite position) means an atom
        // has flown off: refuse instead of allocating it
        let non_finite = x.iter().position(|p| !p.is_finite());
        if ncells > 16 * n + 4096 || non_finite.is_some() {
            let centre = x.iter().fold(Vec2::ZERO, |s, p| s + *p) / n.max(1) as f64;
            let farthest = || (0..n).max_by(|&a, &b| (x[a] - centre).length().total_cmp(&(x[b] - centre).length()));
            let worst = non_finite.or_else(farthest).unwrap_or(0);
            return Err(NeighborError::AtomLost { index: worst, x: x[worst].x, y: x[worst].y });
        }
        let mut cell_start = vec![0u32; ncells + 1];
        let cells: Vec<usize> = x
            .iter()
            .map(|p| {
                let (cx, cy) = cell_of(*p);
                cx + ncell[0] * cy
            })
            .collect();
        for &c in &cells {
            cell_start[c + 1] += 1;
        }
        for c in 0..ncells {
            cell_start[c + 1] += cell_start[c];
        }
        let mut fill = cell_start.clone();
        let mut cell_atoms = vec![0u32; n];
        for (i, &c) in cells.iter().enumerate() {
            cell_atoms[fill[c] as usize] = i as u32;
            fill[c] += 1;
        }
        // stripes, each at least one list radius high: for periodic y, rows of cells grouped;
        // else bands of even height either side of the height that halves the pair work
        let periodic_y = bx.periodic[1];
        self.periodic_y = periodic_y;
        let bands = (!periodic_y).then(|| Bands::new(x, lo.y, hi.y, rl, self.last_work(n))).flatten();
        let mut nstripe = bands.as_ref().map_or(ncell[1], Bands::count);
        if periodic_y {
            if nstripe % 2 == 1 {
                nstripe -= 1;
            }
            if nstripe < 4 {
                nstripe = 1;
            }
        }
        let stripe_of_row = |cy: usize| -> usize { (cy * nstripe / ncell[1]).min(nstripe - 1) };
        let stripe: Vec<u32> = match &bands {
            Some(b) => x.iter().map(|p| b.of(p.y)).collect(),
            None => cells.iter().map(|&c| stripe_of_row(c / ncell[0]) as u32).collect(),
        };
        let next = |s: u32| -> u32 { if periodic_y { (s + 1) % nstripe as u32 } else { s + 1 } };
        // the half list, built over fixed chunks of atoms
        const CHUNK: usize = 2048;
        let ncell_i = [ncell[0] as isize, ncell[1] as isize];
        let rl2 = rl * rl;
        // (with several processes, this one's run of the atoms)
        let runs = comm.map(|c| search_runs(n, c.size(), &self.offsets));
        let searched = match (comm, &runs) {
            (Some(c), Some(p)) => p[c.rank()]..p[c.rank() + 1],
            _ => 0..n,
        };
        let pieces: Vec<(Vec<[u32; 2]>, Vec<u32>)> = (0..searched.len().div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let mut counts = Vec::with_capacity(CHUNK);
                let mut ents = Vec::with_capacity(CHUNK * 12);
                // (an atom's entries into the next stripe, appended after those in its own)
                let mut into_next = Vec::with_capacity(32);
                let start = searched.start + c * CHUNK;
                for i in start..(start + CHUNK).min(searched.end) {
                    let before = ents.len();
                    into_next.clear();
                    let xi = x[i];
                    let si = stripe[i];
                    let ci = cells[i];
                    let (cx, cy) = ((ci % ncell[0]) as isize, (ci / ncell[0]) as isize);
                    for dy in -1..=1isize {
                        let (mut ny, mut sy) = (cy + dy, 0i32);
                        if ny < 0 || ny >= ncell_i[1] {
                            if !bx.periodic[1] {
                                continue;
                            }
                            sy = if ny < 0 { -1 } else { 1 };
                            ny -= sy as isize * ncell_i[1];
                        }
                        for dx in -1..=1isize {
                            let (mut nx, mut sx) = (cx + dx, 0i32);
                            if nx < 0 || nx >= ncell_i[0] {
                                if !bx.periodic[0] {
                                    continue;
                                }
                                sx = if nx < 0 { -1 } else { 1 };
                                nx -= sx as isize * ncell_i[0];
                            }
                            let code = image_code(sx, sy);
                            let shift = self.shifts[code as usize];
                            let cj = nx as usize + ncell[0] * ny as usize;
                            for &j in &cell_atoms[cell_start[cj] as usize..cell_start[cj + 1] as usize] {
                                let ju = j as usize;
                                if ju == i && code == image_code(0, 0) {
                                    continue;
                                }
                                let sj = stripe[ju];
                                let owns = if nstripe == 1 || si == sj { i < ju } else { sj == next(si) };
                                if !owns {
                                    continue;
                                }
                                let d = xi - (x[ju] + shift);
                                if d.length_squared() < rl2 {
                                    let entry = j | (code << INDEX_BITS);
                                    if sj == si { ents.push(entry) } else { into_next.push(entry) }
                                }
                            }
                        }
                    }
                    let own = ents.len() - before;
                    ents.extend_from_slice(&into_next);
                    counts.push([own as u32, (ents.len() - before) as u32]);
                }
                (counts, ents)
            })
            .collect();
        self.offsets.clear();
        self.offsets.reserve(n + 1);
        self.offsets.push(0);
        self.next_stripe_starts.clear();
        self.next_stripe_starts.reserve(n);
        self.entries.clear();
        match comm {
            None => {
                for (counts, ents) in &pieces {
                    self.append(counts.iter().copied(), ents.iter().copied());
                }
            }
            Some(c) => {
                let (counts, ents) = gather_runs(c, runs.as_deref().expect("the runs"), &pieces);
                self.append(counts.into_iter(), ents.into_iter());
            }
        }
        // atoms of each stripe, in increasing index
        self.stripe_offsets = vec![0u32; nstripe + 1];
        for &s in &stripe {
            self.stripe_offsets[s as usize + 1] += 1;
        }
        for s in 0..nstripe {
            self.stripe_offsets[s + 1] += self.stripe_offsets[s];
        }
        let mut fill = self.stripe_offsets.clone();
        self.stripe_atoms = vec![0u32; n];
        for (i, &s) in stripe.iter().enumerate() {
            self.stripe_atoms[fill[s as usize] as usize] = i as u32;
            fill[s as usize] += 1;
        }
        self.phase_stripes = [
            (0..nstripe as u32).filter(|s| s % 2 == 0).collect(),
            (0..nstripe as u32).filter(|s| s % 2 == 1).collect(),
        ];
        self.x_at_build.clear();
        self.x_at_build.extend_from_slice(x);
        self.builds += 1;
        Ok(())
    }

    /// Appends atoms to the list under construction: per atom, its number of entries in its own
    /// stripe and in all, and then the entries of all of them.
    fn append(&mut self, counts: impl Iterator<Item = [u32; 2]>, entries: impl Iterator<Item = u32>) {
        for [own, k] in counts {
            let last = *self.offsets.last().unwrap();
            self.next_stripe_starts.push(last + own);
            self.offsets.push(last + k);
        }
        self.entries.extend(entries);
    }

    /// The stored neighbours of atom `i`: entries `j | image << 28`.
    #[inline(always)]
    pub fn entries(&self, i: usize) -> &[u32] {
        &self.entries[self.offsets[i] as usize..self.offsets[i + 1] as usize]
    }

    /// Position of atom `i`'s entries in the flat entry array (for per-pair scratch arrays).
    #[inline(always)]
    pub fn entry_range(&self, i: usize) -> std::ops::Range<usize> {
        self.offsets[i] as usize..self.offsets[i + 1] as usize
    }

    /// Position of atom `i`'s entries whose neighbours lie in the next stripe (the last of its
    /// entries) in the flat entry array.
    #[inline(always)]
    pub fn next_stripe_range(&self, i: usize) -> std::ops::Range<usize> {
        self.next_stripe_starts[i] as usize..self.offsets[i + 1] as usize
    }

    /// The entries at flat positions `range` (from [`NeighborList::entry_range`] or
    /// [`NeighborList::next_stripe_range`]).
    #[inline(always)]
    pub fn entries_at(&self, range: std::ops::Range<usize>) -> &[u32] {
        &self.entries[range]
    }

    /// Decodes an entry into (neighbour index, image shift to add to its position).
    #[inline(always)]
    pub fn decode(&self, e: u32) -> (usize, Vec2) {
        ((e & INDEX_MASK) as usize, self.shifts[(e >> INDEX_BITS) as usize])
    }

    /// Total number of stored pairs.
    pub fn pair_count(&self) -> usize {
        self.entries.len()
    }

    /// Number of stripes.
    pub fn stripe_count(&self) -> usize {
        self.stripe_offsets.len().saturating_sub(1)
    }

    /// Runs `work(s, atoms)` on the atoms of every stripe s: even stripes in parallel, then odd
    /// ones. Within `work`, writes may go to the stripe's own atoms and to neighbours found in the
    /// list (and to slot s of per-stripe arrays).
    pub fn for_each_stripe(&self, work: impl Fn(usize, &[u32]) + Sync) {
        for phase in &self.phase_stripes {
            phase.par_iter().for_each(|&s| {
                let s = s as usize;
                work(s, &self.stripe_atoms[self.stripe_offsets[s] as usize..self.stripe_offsets[s + 1] as usize]);
            });
        }
    }

    /// Runs `work` as [`NeighborList::for_each_stripe`] does, on the stripes s with `keep(s)` only
    /// (in the same order of phases, so that an atom whose contributing stripes are all kept
    /// receives the same sums, bit for bit).
    pub fn for_each_stripe_where(&self, keep: impl Fn(usize) -> bool + Sync, work: impl Fn(usize, &[u32]) + Sync) {
        for phase in &self.phase_stripes {
            phase.par_iter().filter(|&&s| keep(s as usize)).for_each(|&s| {
                let s = s as usize;
                work(s, &self.stripe_atoms[self.stripe_offsets[s] as usize..self.stripe_offsets[s + 1] as usize]);
            });
        }
    }

    /// Start of each stripe's atoms in [`NeighborList::stripe_atoms`], with the total at the end.
    pub fn stripe_offsets(&self) -> &[u32] {
        &self.stripe_offsets
    }

    /// The atoms stripe by stripe, each stripe's in increasing index.
    pub fn stripe_atoms(&self) -> &[u32] {
        &self.stripe_atoms
    }

    /// The stripe whose pairs reach into stripe `s` (`None` for the first of a non-periodic box,
    /// or with one stripe).
    pub fn stripe_before(&self, s: usize) -> Option<usize> {
        let n = self.stripe_count();
        match (s, self.periodic_y) {
            _ if n < 2 => None,
            (0, true) => Some(n - 1),
            (0, false) => None,
            _ => Some(s - 1),
        }
    }

    /// Calls `f(i, j, r_ij)` for every stored pair with |r_ij| < cutoff, where r_ij = x_i − x_j
    /// (serial; for diagnostics and tests).
    pub fn for_each_pair(&self, x: &[Vec2], mut f: impl FnMut(usize, usize, Vec2)) {
        let c2 = self.cutoff_a * self.cutoff_a;
        for i in 0..x.len() {
            for &e in self.entries(i) {
                let (j, shift) = self.decode(e);
                let d = x[i] - (x[j] + shift);
                if d.length_squared() < c2 {
                    f(i, j, d);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nanoindent_core::TriangularLattice;

    fn brute_force_pairs(x: &[Vec2], bx: &SimBox, rc: f64) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        for i in 0..x.len() {
            for j in i + 1..x.len() {
                let d = bx.minimum_image(x[i] - x[j]);
                if d.length() < rc {
                    out.push((i, j));
                }
            }
        }
        out
    }

    fn check(periodic: [bool; 2], nx: usize, ny: usize) {
        let lat = TriangularLattice::new(2.5);
        let mut x = lat.block(nx, ny);
        // jitter deterministically
        for (k, p) in x.iter_mut().enumerate() {
            let a = (k as f64 * 0.7).sin() * 0.3;
            let b = (k as f64 * 1.3).cos() * 0.3;
            *p += Vec2::new(a, b);
        }
        let bx = SimBox::new(
            Vec2::new(-0.1, -0.1),
            Vec2::new(nx as f64 * 2.5 - 0.1, ny as f64 * lat.row_spacing() - 0.1),
            periodic,
        );
        let mut nl = NeighborList::new(5.0, 1.0);
        nl.build(&mut x, &bx).unwrap();
        let mut got = Vec::new();
        nl.for_each_pair(&x, |i, j, _| got.push((i.min(j), i.max(j))));
        got.sort();
        let n_before = got.len();
        got.dedup();
        assert_eq!(n_before, got.len(), "a pair was stored twice");
        assert_eq!(got, brute_force_pairs(&x, &bx, 5.0));
    }

    #[test]
    fn half_list_equals_brute_force_for_every_boundary_kind() {
        check([true, false], 20, 20);
        check([false, false], 13, 17);
        check([true, true], 24, 40);
        check([false, true], 11, 48);
        check([true, true], 8, 10); // too few stripes: one stripe
    }

    #[test]
    fn an_atoms_entries_into_the_next_stripe_come_last_and_are_all_its_pairs_that_cross() {
        for periodic in [[true, false], [true, true]] {
            let lat = TriangularLattice::new(2.5);
            let mut x = lat.block(12, 48);
            let bx =
                SimBox::new(Vec2::new(-0.1, -0.1), Vec2::new(30.0 - 0.1, 48.0 * lat.row_spacing() - 0.1), periodic);
            let mut nl = NeighborList::new(5.0, 1.0);
            nl.build(&mut x, &bx).unwrap();
            assert!(nl.stripe_count() >= 4, "{}", nl.stripe_count());
            let mut stripe = vec![0; x.len()];
            let o = nl.stripe_offsets();
            for s in 0..nl.stripe_count() {
                for &i in &nl.stripe_atoms()[o[s] as usize..o[s + 1] as usize] {
                    stripe[i as usize] = s;
                }
            }
            let mut crossing = 0;
            for i in 0..x.len() {
                let (all, next) = (nl.entry_range(i), nl.next_stripe_range(i));
                assert!(all.start <= next.start && next.end == all.end);
                for (k, &e) in nl.entries(i).iter().enumerate() {
                    let j = nl.decode(e).0;
                    let into_next = all.start + k >= next.start;
                    assert_eq!(stripe[j] != stripe[i], into_next, "atom {i}, entry {k}");
                    if into_next {
                        assert_eq!(nl.stripe_before(stripe[j]), Some(stripe[i]));
                    }
                }
                crossing += next.len();
            }
            assert!(crossing > 0 && crossing < nl.pair_count() / 2, "{crossing} of {}", nl.pair_count());
        }
    }

    /// Everything a build makes: entry offsets and next-stripe starts, entries, stripe offsets
    /// and atoms, positions.
    type Layout = (Vec<u32>, Vec<u32>, Vec<u32>, Vec<u32>, Vec<u32>, Vec<Vec2>);

    /// The [`Layout`] of a list, to compare lists.
    fn layout(nl: &NeighborList) -> Layout {
        let (a, b) = (nl.offsets.clone(), nl.next_stripe_starts.clone());
        (a, b, nl.entries.clone(), nl.stripe_offsets.clone(), nl.stripe_atoms.clone(), nl.x_at_build.clone())
    }

    #[test]
    fn processes_that_share_a_build_each_hold_the_list_of_one() {
        use nanoindent_core::comm::ThreadGroup;
        for periodic in [[true, false], [true, true], [false, false]] {
            let lat = TriangularLattice::new(2.5);
            let x = lat.block(23, 40);
            let bx =
                SimBox::new(Vec2::new(-0.1, -0.1), Vec2::new(57.5 - 0.1, 40.0 * lat.row_spacing() - 0.1), periodic);
            // two builds, the second cut by the work of the first, after the atoms have moved
            let shaken = |x: &mut Vec<Vec2>| {
                for (k, p) in x.iter_mut().enumerate() {
                    *p += Vec2::new((k as f64 * 0.7).sin(), (k as f64 * 1.3).cos()) * 0.4;
                }
            };
            let builds = |comm: Option<&dyn Comm>| {
                let (mut x, mut nl) = (x.clone(), NeighborList::new(5.0, 1.0));
                nl.build_among(&mut x, &bx, comm).unwrap();
                shaken(&mut x);
                nl.build_among(&mut x, &bx, comm).unwrap();
                layout(&nl)
            };
            let one = builds(None);
            assert!(one.2.len() > 5 * x.len() && one.3.len() > 4, "{periodic:?}");
            for size in [2, 3] {
                let lists: Vec<_> = std::thread::scope(|s| {
                    let handles: Vec<_> =
                        ThreadGroup::new(size).into_iter().map(|c| s.spawn(move || builds(Some(&c)))).collect();
                    handles.into_iter().map(|h| h.join().unwrap()).collect()
                });
                for (rank, list) in lists.iter().enumerate() {
                    assert!(*list == one, "{periodic:?}: rank {rank} of {size}");
                }
            }
        }
    }

    #[test]
    fn an_atom_that_flew_off_is_an_error_not_a_huge_grid() {
        let lat = TriangularLattice::new(2.5);
        let bx = SimBox::new(Vec2::ZERO, Vec2::new(25.0, 10.0 * lat.row_spacing()), [true, false]);
        let mut nl = NeighborList::new(4.0, 1.0);
        for bad in [Vec2::new(3.0, 1e9), Vec2::new(f64::NAN, 0.0)] {
            let mut x = lat.block(10, 10);
            x[42] = bad;
            match nl.build(&mut x, &bx) {
                Err(NeighborError::AtomLost { index, .. }) => assert_eq!(index, 42),
                other => panic!("{bad}: {other:?}"),
            }
        }
    }

    #[test]
    fn rebuild_is_requested_after_half_a_skin() {
        let lat = TriangularLattice::new(2.5);
        let mut x = lat.block(10, 10);
        let bx = SimBox::new(Vec2::ZERO, Vec2::new(25.0, 10.0 * lat.row_spacing()), [true, false]);
        let mut nl = NeighborList::new(4.0, 1.0);
        nl.build(&mut x, &bx).unwrap();
        assert!(!nl.needs_rebuild(&x));
        x[17].x += 0.49;
        assert!(!nl.needs_rebuild(&x));
        x[17].x += 0.02;
        assert!(nl.needs_rebuild(&x));
    }

    #[test]
    fn too_small_periodic_box_is_an_error() {
        let mut x = vec![Vec2::ZERO];
        let bx = SimBox::new(Vec2::ZERO, Vec2::new(10.0, 10.0), [true, false]);
        let e = NeighborList::new(4.0, 1.0).build(&mut x, &bx).unwrap_err().to_string();
        assert!(e.contains("x") && e.contains("15.000"), "{e}");
    }
}
