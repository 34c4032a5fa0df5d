//! The share of the pair work that one process of a run computes, and the exchange of its results.
//!
//! The neighbour list cuts the box into horizontal stripes (see [`crate::neighbor`]); a stripe's
//! pairs write to its own atoms and to those of the next stripe. A process owns a contiguous range
//! of stripes, chosen so that every process has about the same number of atoms, and computes the
//! pairs of its stripes and of the stripe before them (whose pairs reach into its first stripe).
//! Its own atoms then receive exactly the contributions, in exactly the order, that a single
//! process would give them, so the results are the same bits with any number of processes. Each
//! process hands the per-atom results of its own atoms to all others.

use crate::neighbor::NeighborList;
use nanoindent_core::comm::Comm;
use std::ops::Range;

/// One process's share of the stripes of a neighbour list.
#[derive(Clone, Debug, Default)]
pub struct StripeShare {
    /// This process's rank.
    pub rank: usize,
    /// Stripe bounds of the ranks: rank r owns stripes `stripe_bounds[r]..stripe_bounds[r + 1]`.
    pub stripe_bounds: Vec<usize>,
    /// The stripe before this process's own ones, computed as well (if another rank owns it).
    pub before: Option<usize>,
    /// The list build this share was made for ([`NeighborList::builds`]).
    pub builds: u64,
    /// Atoms of that list.
    pub atoms: usize,
}

impl StripeShare {
    /// The share of `rank` among `size` processes for the list `nl`.
    pub fn new(nl: &NeighborList, rank: usize, size: usize) -> Self {
        let offsets = nl.stripe_offsets();
        let n_stripes = nl.stripe_count();
        let n_atoms = offsets.last().copied().unwrap_or(0) as usize;
        let stripe_bounds: Vec<usize> = (0..=size)
            .map(|r| match r {
                _ if r == size => n_stripes,
                // the first stripe at which r/size of the atoms lie below
                _ => (0..=n_stripes).find(|&s| offsets[s] as usize * size >= r * n_atoms).unwrap_or(n_stripes),
            })
            .collect();
        let own = stripe_bounds[rank]..stripe_bounds[rank + 1];
        let before = if own.is_empty() { None } else { nl.stripe_before(own.start).filter(|s| !own.contains(s)) };
        StripeShare { rank, stripe_bounds, before, builds: nl.builds, atoms: n_atoms }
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

    /// Positions in [`NeighborList::stripe_atoms`] of the atoms rank `r` owns.
    pub fn atoms_of(&self, nl: &NeighborList, r: usize) -> Range<usize> {
        let o = nl.stripe_offsets();
        let s = self.stripes_of(r);
        o[s.start] as usize..o[s.end] as usize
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
    /// Hands every process's results for its own atoms (`width` numbers per atom, written by
    /// `pack(atom, out)`) and for its own stripes (`stripe_values`, one number per stripe) to
    /// all: afterwards `unpack(atom, values)` has been called for every atom with its owner's
    /// numbers, and `stripe_values` holds every owner's values.
    pub fn run(
        &self,
        width: usize,
        pack: impl Fn(usize, &mut [f64]),
        mut unpack: impl FnMut(usize, &[f64]),
        mut stripe_values: Option<&mut [f64]>,
        buf: &mut ExchangeBuffers,
    ) {
        let Exchange { comm, share, nl } = *self;
        assert!(width > 0, "at least one number per atom");
        let atoms = nl.stripe_atoms();
        let per_stripe = usize::from(stripe_values.is_some());
        let size = share.stripe_bounds.len() - 1;
        buf.counts.clear();
        buf.counts
            .extend((0..size).map(|r| share.atoms_of(nl, r).len() * width + share.stripes_of(r).len() * per_stripe));
        buf.send.clear();
        let mine = share.atoms_of(nl, share.rank);
        buf.send.resize(buf.counts[share.rank], 0.0);
        let (atom_part, stripe_part) = buf.send.split_at_mut(mine.len() * width);
        for (&i, out) in atoms[mine].iter().zip(atom_part.chunks_exact_mut(width)) {
            pack(i as usize, out);
        }
        if let Some(v) = stripe_values.as_deref() {
            stripe_part.copy_from_slice(&v[share.stripes_of(share.rank)]);
        }
        buf.recv.resize(buf.counts.iter().sum(), 0.0);
        comm.all_gather(&buf.send, &buf.counts, &mut buf.recv);
        let mut at = 0;
        for r in 0..size {
            let theirs = share.atoms_of(nl, r);
            let n = theirs.len() * width;
            for (&i, vals) in atoms[theirs].iter().zip(buf.recv[at..at + n].chunks_exact(width)) {
                unpack(i as usize, vals);
            }
            at += n;
            let stripes = share.stripes_of(r);
            if let Some(v) = stripe_values.as_deref_mut() {
                v[stripes.clone()].copy_from_slice(&buf.recv[at..at + stripes.len()]);
            }
            at += stripes.len() * per_stripe;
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

    #[test]
    fn every_stripe_and_atom_has_one_owner_and_the_shares_are_balanced() {
        for periodic_y in [false, true] {
            let (nl, n) = list(periodic_y);
            for size in 1..=5 {
                let shares: Vec<StripeShare> = (0..size).map(|r| StripeShare::new(&nl, r, size)).collect();
                let mut owners = vec![0; nl.stripe_count()];
                let mut atoms = 0;
                for (r, sh) in shares.iter().enumerate() {
                    for s in sh.stripes_of(r) {
                        owners[s] += 1;
                    }
                    let k = sh.atoms_of(&nl, r).len();
                    atoms += k;
                    // within one stripe of an even share
                    let stripe = n / nl.stripe_count() + 1;
                    assert!(k.abs_diff(n / size) <= stripe, "size {size} rank {r}: {k} atoms of {n}");
                    // the stripe before is computed too, and is another rank's
                    let own = sh.stripes_of(r);
                    match sh.before {
                        Some(b) => assert!(!own.contains(&b) && sh.computes(b)),
                        None => assert!(own.is_empty() || (own.start == 0 && !periodic_y) || size == 1),
                    }
                }
                assert!(owners.iter().all(|&o| o == 1), "{owners:?}");
                assert_eq!(atoms, n);
            }
        }
    }
}
