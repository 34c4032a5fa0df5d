//! The share of the pair work that one process of a run computes, and the exchange of its results.
//!
//! The neighbour list cuts the box into horizontal stripes (see [`crate::neighbor`]); a stripe's
//! pairs write to its own atoms and to those of the next stripe. A process owns a contiguous range
//! of stripes, chosen so that every process has about the same number of pairs to compute, and
//! computes the pairs of its stripes and, of the stripe before them, those that reach into its
//! first stripe. Its own atoms then receive exactly the contributions, in exactly the order, that
//! a single process would give them, so the results are the same bits with any number of
//! processes. Each process hands the per-atom results of its own atoms (or, where the others need
//! no more, of its first and last stripe only) to all others.

use crate::neighbor::NeighborList;
use nanoindent_core::comm::Comm;
use nanoindent_core::partition::balanced_cut;
use std::ops::Range;

/// The work of an atom's own loop besides its pairs (its unit's set-up and its sums, and its
/// integration), counted in pairs: an atom that takes part in a share's pair work with `pairs`
/// pairs costs `atom_work(pairs)`. (In a 2-process `fig07a` run that shared the pairs evenly with
/// one unit per atom, the process that also computed the stripe before its own, whose every
/// atom there is a unit of a few pairs, took 2 % longer over the density passes and 4 % over
/// the force passes; with 4, the medians of both passes differed by under 0.3 % and 1.2 %.)
pub(crate) const ATOM_WORK: u64 = 4;

/// The work of an atom of a process's own stripes with `pairs` pairs.
pub(crate) fn atom_work(pairs: usize) -> u64 {
    pairs as u64 + ATOM_WORK
}

/// The work of an atom of the stripe before a process's own ones with `pairs` pairs reaching
/// into them (none if it has none: it is no unit of the pair loops).
pub(crate) fn reaching_work(pairs: usize) -> u64 {
    if pairs == 0 { 0 } else { atom_work(pairs) }
}

/// One process's share of the stripes of a neighbour list.
#[derive(Clone, Debug, Default)]
pub struct StripeShare {
    /// This process's rank.
    pub rank: usize,
    /// Stripe bounds of the ranks: rank r owns stripes `stripe_bounds[r]..stripe_bounds[r + 1]`.
    pub stripe_bounds: Vec<usize>,
    /// The stripe before this process's own ones, computed as well (if another rank owns it).
    pub before: Option<usize>,
    /// The stripe after this process's own ones (if another rank owns it), into which the pairs
    /// of its last stripe reach.
    pub after: Option<usize>,
    /// Per rank: whether another rank reads its first stripe (as the stripe after its own ones),
    /// and its last (as the stripe before its own ones).
    pub boundary_read: Vec<[bool; 2]>,
    /// The list build this share was made for ([`NeighborList::builds`]).
    pub builds: u64,
    /// Atoms of that list.
    pub atoms: usize,
}

/// Which of its atoms a process hands to the others in an [`Exchange`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Part {
    /// All the atoms of its stripes.
    All,
    /// The atoms of its first and last stripe, those of them that another process reads: all
    /// that the neighbouring processes' pair work reads of another process's atoms.
    Boundary,
}

impl StripeShare {
    /// The share of `rank` among `size` processes for the list `nl`.
    pub fn new(nl: &NeighborList, rank: usize, size: usize) -> Self {
        let offsets = nl.stripe_offsets();
        let n_stripes = nl.stripe_count();
        let n_atoms = offsets.last().copied().unwrap_or(0) as usize;
        let atoms = nl.stripe_atoms();
        let stripe = |s: usize| &atoms[offsets[s] as usize..offsets[s + 1] as usize];
        // the pairs of the stripe, and each atom's own loop
        let work: Vec<u64> = (0..n_stripes)
            .map(|s| stripe(s).iter().map(|&i| atom_work(nl.entry_range(i as usize).len())).sum())
            .collect();
        // of the stripe before a rank's first one: the pairs that reach into that one alone
        let reaching: Vec<u64> = (0..n_stripes)
            .map(|s| stripe(s).iter().map(|&i| reaching_work(nl.next_stripe_range(i as usize).len())).sum())
            .collect();
        let stripe_bounds = balanced_cut(&work, size, |s| nl.stripe_before(s).map_or(0, |b| reaching[b]));
        // (the stripe before a rank's own ones, and the one after them, if another rank owns it)
        let neighbours = |r: usize| {
            let own = stripe_bounds[r]..stripe_bounds[r + 1];
            if own.is_empty() {
                return (None, None);
            }
            let before = nl.stripe_before(own.start).filter(|s| !own.contains(s));
            let after = (0..n_stripes).find(|&t| nl.stripe_before(t) == Some(own.end - 1)).filter(|t| !own.contains(t));
            (before, after)
        };
        let (before, after) = neighbours(rank);
        let boundary_read = (0..size)
            .map(|r| {
                let (before, after) = neighbours(r);
                [before.is_some(), after.is_some()]
            })
            .collect();
        StripeShare { rank, stripe_bounds, before, after, boundary_read, builds: nl.builds, atoms: n_atoms }
    }

    /// True if this share was made for `nl` as it is now, among `size` processes.
    pub fn fits(&self, nl: &NeighborList, size: usize) -> bool {
        self.builds == nl.builds
            && self.atoms == nl.stripe_atoms().len()
            && self.stripe_bounds.len() == size + 1
            && self.stripe_bounds.last() == Some(&nl.stripe_count())
    }

    /// The stripes rank `r` owns.
    pub fn stripes_of(&self, r: usize) -> Range<usize> {
        self.stripe_bounds[r]..self.stripe_bounds[r + 1]
    }

    /// True if this process computes the pairs of stripe `s`.
    #[inline]
    pub fn computes(&self, s: usize) -> bool {
        self.stripes_of(self.rank).contains(&s) || self.before == Some(s)
    }

    /// True if this process's pair work reads the densities and embedding derivatives of the
    /// atoms of stripe `s`: its own stripes and those before and after them.
    #[inline]
    pub fn reads(&self, s: usize) -> bool {
        self.computes(s) || self.after == Some(s)
    }

    /// Positions in [`NeighborList::stripe_atoms`] of the atoms rank `r` owns.
    pub fn atoms_of(&self, nl: &NeighborList, r: usize) -> Range<usize> {
        let o = nl.stripe_offsets();
        let s = self.stripes_of(r);
        o[s.start] as usize..o[s.end] as usize
    }

    /// Positions in [`NeighborList::stripe_atoms`] of the atoms rank `r` hands to the others in
    /// an exchange of `part` (two ranges: for [`Part::Boundary`] its first stripe and its last,
    /// each if another rank reads it; else all, and an empty one).
    pub fn sent_by(&self, nl: &NeighborList, r: usize, part: Part) -> [Range<usize>; 2] {
        let o = nl.stripe_offsets();
        let s = self.stripes_of(r);
        let at = |k: usize| o[k] as usize;
        let [first, last] = self.boundary_read[r];
        match part {
            Part::Boundary if s.len() == 1 => [if first || last { self.atoms_of(nl, r) } else { 0..0 }, 0..0],
            Part::Boundary if s.len() > 1 => [
                if first { at(s.start)..at(s.start + 1) } else { 0..0 },
                if last { at(s.end - 1)..at(s.end) } else { 0..0 },
            ],
            _ => [self.atoms_of(nl, r), 0..0],
        }
    }
}

/// Send and receive buffers of [`exchange`], kept between calls.
#[derive(Clone, Debug, Default)]
pub struct ExchangeBuffers {
    send: Vec<f64>,
    recv: Vec<f64>,
    counts: Vec<usize>,
}

/// The processes, their shares and the list: what an [`Exchange::run`] needs besides the data.
pub struct Exchange<'a> {
    /// The processes.
    pub comm: &'a dyn Comm,
    /// This process's share.
    pub share: &'a StripeShare,
    /// The neighbour list the share was made for.
    pub nl: &'a NeighborList,
}

impl Exchange<'_> {
    /// Hands every process's results for its atoms of `part` (`width` numbers per atom, written
    /// by `pack(atom, out)`) and for its own stripes (`stripe_values`, `stripe_width` numbers per
    /// stripe, stripe s at `s * stripe_width..`) to all: afterwards `unpack(atom, values)` has
    /// been called for every atom sent, with its owner's numbers, and `stripe_values` holds every
    /// owner's values.
    pub fn run(
        &self,
        (width, part): (usize, Part),
        pack: impl Fn(usize, &mut [f64]),
        mut unpack: impl FnMut(usize, &[f64]),
        (mut stripe_values, stripe_width): (Option<&mut [f64]>, usize),
        buf: &mut ExchangeBuffers,
    ) {
        let Exchange { comm, share, nl } = *self;
        assert!(width > 0, "at least one number per atom");
        let atoms = nl.stripe_atoms();
        let per_stripe = if stripe_values.is_some() { stripe_width } else { 0 };
        let size = share.stripe_bounds.len() - 1;
        let sent_atoms = |r: usize| share.sent_by(nl, r, part).iter().map(|a| a.len()).sum::<usize>();
        buf.counts.clear();
        buf.counts.extend((0..size).map(|r| sent_atoms(r) * width + share.stripes_of(r).len() * per_stripe));
        buf.send.clear();
        buf.send.resize(buf.counts[share.rank], 0.0);
        let (atom_part, stripe_part) = buf.send.split_at_mut(sent_atoms(share.rank) * width);
        let mine = share.sent_by(nl, share.rank, part);
        for (&i, out) in mine.into_iter().flat_map(|a| &atoms[a]).zip(atom_part.chunks_exact_mut(width)) {
            pack(i as usize, out);
        }
        let stripes = share.stripes_of(share.rank);
        if let Some(v) = stripe_values.as_deref() {
            stripe_part.copy_from_slice(&v[stripes.start * per_stripe..stripes.end * per_stripe]);
        }
        buf.recv.resize(buf.counts.iter().sum(), 0.0);
        comm.all_gather(&buf.send, &buf.counts, &mut buf.recv);
        let mut at = 0;
        for r in 0..size {
            let n = sent_atoms(r) * width;
            let theirs = share.sent_by(nl, r, part).into_iter().flat_map(|a| &atoms[a]);
            for (&i, vals) in theirs.zip(buf.recv[at..at + n].chunks_exact(width)) {
                unpack(i as usize, vals);
            }
            at += n;
            let stripes = share.stripes_of(r);
            let m = stripes.len() * per_stripe;
            if let Some(v) = stripe_values.as_deref_mut() {
                v[stripes.start * per_stripe..stripes.end * per_stripe].copy_from_slice(&buf.recv[at..at + m]);
            }
            at += m;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simbox::SimBox;
    use nanoindent_core::{TriangularLattice, Vec2};

    fn list(periodic_y: bool) -> (NeighborList, usize) {
        let lat = TriangularLattice::new(2.5);
        let (nx, ny) = (20, 60);
        let mut x = lat.block(nx, ny);
        let bx = SimBox::new(Vec2::ZERO, Vec2::new(nx as f64 * 2.5, ny as f64 * lat.row_spacing()), [true, periodic_y]);
        let mut nl = NeighborList::new(5.0, 1.0);
        nl.build(&mut x, &bx).unwrap();
        (nl, x.len())
    }

    /// Pairs (and the atoms' own loops) of each stripe.
    fn stripe_work(nl: &NeighborList) -> Vec<u64> {
        let (o, atoms) = (nl.stripe_offsets(), nl.stripe_atoms());
        (0..nl.stripe_count())
            .map(|s| {
                atoms[o[s] as usize..o[s + 1] as usize]
                    .iter()
                    .map(|&i| atom_work(nl.entry_range(i as usize).len()))
                    .sum()
            })
            .collect()
    }

    #[test]
    fn two_processes_share_the_pair_work_evenly_where_the_atoms_are_uneven() {
        // blocks whose upper part has every other atom missing, each built twice (the second
        // build lays its stripes out from the first one's pairs); cut at a stripe boundary of
        // stripes of even height, their shares would be up to 8 % apart
        let lat = TriangularLattice::new(2.5);
        for ny in [41, 44, 57, 64] {
            let nx = 20;
            let h = ny as f64 * lat.row_spacing();
            // (the heights spread, so that the work is not bunched in rows of atoms)
            let spread = |k: usize| Vec2::new(0.3 * (k as f64 * 0.7).sin(), 1.05 * (k as f64 * 1.37).sin());
            let mut x: Vec<Vec2> = lat
                .block(nx, ny)
                .into_iter()
                .enumerate()
                .filter(|(k, p)| p.y < 0.62 * h || k % 2 == 0)
                .map(|(k, p)| p + spread(k))
                .collect();
            let bx = SimBox::new(Vec2::ZERO, Vec2::new(nx as f64 * 2.5, h), [true, false]);
            let mut nl = NeighborList::new(5.0, 1.0);
            nl.build(&mut x, &bx).unwrap();
            nl.build(&mut x, &bx).unwrap();
            let (o, atoms) = (nl.stripe_offsets(), nl.stripe_atoms());
            let stripe = |s: usize| &atoms[o[s] as usize..o[s + 1] as usize];
            // each rank's work as the cut counts it: its stripes' pairs and atoms, and of the
            // stripe before them the pairs that reach into them
            let per_stripe = stripe_work(&nl);
            let work: Vec<u64> = (0..2)
                .map(|r| {
                    let sh = StripeShare::new(&nl, r, 2);
                    let own: u64 = sh.stripes_of(r).map(|s| per_stripe[s]).sum();
                    let before: u64 = sh.before.map_or(0, |b| {
                        stripe(b).iter().map(|&i| reaching_work(nl.next_stripe_range(i as usize).len())).sum()
                    });
                    own + before
                })
                .collect();
            let gap = work[0].abs_diff(work[1]) as f64 / (work[0] + work[1]) as f64;
            assert!(
                gap < 0.005,
                "{ny} rows: shares {work:?} ({:.2} % apart), {} stripes",
                100.0 * gap,
                nl.stripe_count()
            );
        }
    }

    #[test]
    fn every_stripe_and_atom_has_one_owner_and_the_shares_of_pairs_are_balanced() {
        for periodic_y in [false, true] {
            let (nl, n) = list(periodic_y);
            let work = stripe_work(&nl);
            let (total, widest) = (work.iter().sum::<u64>(), *work.iter().max().unwrap());
            for size in 1..=5 {
                let shares: Vec<StripeShare> = (0..size).map(|r| StripeShare::new(&nl, r, size)).collect();
                let mut owners = vec![0; nl.stripe_count()];
                let mut atoms = 0;
                for (r, sh) in shares.iter().enumerate() {
                    assert_eq!(sh.stripe_bounds, shares[0].stripe_bounds, "every rank cuts alike");
                    let own = sh.stripes_of(r);
                    for s in own.clone() {
                        owners[s] += 1;
                    }
                    atoms += sh.atoms_of(&nl, r).len();
                    // the pairs this rank computes: within twice the widest stripe of an even share
                    // (plus the stripe before, which it computes too)
                    let computed: u64 = (0..nl.stripe_count()).filter(|&s| sh.computes(s)).map(|s| work[s]).sum();
                    assert!(
                        computed <= total / size as u64 + 2 * widest,
                        "size {size} rank {r}: {computed} of {total} (widest stripe {widest})"
                    );
                    // the stripes before and after are computed or read, and another rank's
                    match sh.before {
                        Some(b) => assert!(!own.contains(&b) && sh.computes(b)),
                        None => assert!(own.is_empty() || (own.start == 0 && !periodic_y) || size == 1),
                    }
                    match sh.after {
                        Some(a) => assert!(!own.contains(&a) && sh.reads(a) && !sh.computes(a)),
                        None => assert!(own.is_empty() || (own.end == nl.stripe_count() && !periodic_y) || size == 1),
                    }
                    // the boundary part: of the own stripes, those and only those another rank
                    // reads, and no atom twice
                    let sent: Vec<u32> = sh
                        .sent_by(&nl, r, Part::Boundary)
                        .into_iter()
                        .flat_map(|a| nl.stripe_atoms()[a].to_vec())
                        .collect();
                    let mut read = Vec::new();
                    for s in own.clone() {
                        if shares.iter().enumerate().any(|(q, other)| q != r && other.reads(s)) {
                            let o = nl.stripe_offsets();
                            read.extend_from_slice(&nl.stripe_atoms()[o[s] as usize..o[s + 1] as usize]);
                        }
                    }
                    assert_eq!(sent, read, "size {size} rank {r}");
                    if size > 1 && !periodic_y && own.len() > 1 {
                        assert!(!sent.is_empty() && sent.len() < sh.atoms_of(&nl, r).len());
                    }
                }
                assert!(owners.iter().all(|&o| o == 1), "{owners:?}");
                assert_eq!(atoms, n);
            }
        }
    }
}
