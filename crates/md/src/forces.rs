//! EAM energies, forces and per-atom virials over a half neighbour list, as LAMMPS `pair_style
//! eam` computes them: densities, then F'(ρ), then pair forces
//! f_ij = −[F'(ρ_i) f'(r) + F'(ρ_j) f'(r) + φ'(r)] r̂_ij.
//!
//! Each pair's distance and spline terms are computed once, in the density pass, and kept per pair
//! (f'(r)/r, φ'(r)/r) for the force pass, which then needs neither square roots, divisions nor
//! table look-ups. Both passes are branch-free: list pairs beyond the cutoff get zero terms.

use crate::atoms::Atoms;
use crate::decompose::{Exchange, ExchangeBuffers, Part, StripeShare};
use crate::eam::Eam;
use crate::neighbor::NeighborList;
use crate::parallel::SharedMut;
use nanoindent_core::comm::Comm;
use nanoindent_core::{Sym2, Vec2};
use rayon::prelude::*;
use std::sync::Arc;

/// What a force evaluation fills in besides forces and the total energy.
#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize)]
pub struct ForceOptions {
    /// Fill `Atoms::energy` (per-atom potential energy, eV).
    pub per_atom_energy: bool,
    /// Fill `Atoms::virial` (per-atom virial stress × area, eV).
    pub per_atom_virial: bool,
}

impl Default for ForceOptions {
    /// Forces and the total energy only.
    fn default() -> Self {
        ForceOptions { per_atom_energy: false, per_atom_virial: false }
    }
}

/// Spline terms of one list pair, zero beyond the cutoff.
#[derive(Clone, Copy, Debug, Default, serde::Serialize, serde::Deserialize)]
struct PairTerms {
    /// f'(r)/r, 1/Å².
    rhop_over_r: f64,
    /// φ'(r)/r, eV/Å².
    phip_over_r: f64,
}

/// The EAM force field with its per-atom and per-pair scratch arrays.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct EamForces {
    /// The potential.
    pub eam: Eam,
    /// Host electron density per atom (kept for diagnostics; with several processes and no
    /// per-atom energies asked, only for the atoms of this process's stripes and of the stripes
    /// before and after them).
    pub rho: Vec<f64>,
    /// Embedding derivative F'(ρ_i) per atom (for the same atoms as `rho`).
    pub fp: Vec<f64>,
    pairs: Vec<PairTerms>,
    /// Per stripe of the list: its pairs' energy and its atoms' embedding energy, eV
    /// (stripe s at 2s and 2s + 1), summed stripe by stripe into the total.
    #[serde(skip)]
    stripe_energy: Vec<f64>,
    /// Wall time spent so far in the density, embedding and force passes, s.
    pub pass_seconds: [f64; 3],
    /// The processes that share the pair work (none or one: this process computes it all).
    #[serde(skip)]
    pub comm: Option<Arc<dyn Comm>>,
    #[serde(skip)]
    share: Option<StripeShare>,
    /// With several processes: hand the others the forces of this process's first and last
    /// stripe only (all that their partial steps integrate of its atoms; see
    /// [`crate::system::MdSystem::partial`]), not of all its atoms. Per-atom energies and virials
    /// are still handed round for every atom.
    #[serde(skip)]
    pub boundary_forces_only: bool,
    #[serde(skip)]
    buffers: ExchangeBuffers,
    /// Per stripe, whether its owner's atoms have moved far (scratch of
    /// `compute_unless_moved_far`).
    #[serde(skip)]
    moved_flags: Vec<f64>,
}

/// Sets `v` to `n` zeros (in parallel: it is done at every step).
fn zeroed(v: &mut Vec<f64>, n: usize) {
    v.resize(n, 0.0);
    v.par_iter_mut().with_min_len(4096).for_each(|x| *x = 0.0);
}

/// Most list entries of one atom handled as one unit (more are split into several units).
const CAP: usize = 32;

/// Distances, roots and reciprocals of one atom's list entries (up to [`CAP`]).
struct Prepared {
    /// Atom.
    i: usize,
    /// Index of the first entry in the flat list (and in the per-pair arrays).
    slot0: usize,
    /// Number of entries.
    n: usize,
    js: [u32; CAP],
    rsq: [f64; CAP],
    r: [f64; CAP],
    recip: [f64; CAP],
}

impl Default for Prepared {
    fn default() -> Self {
        Prepared { i: 0, slot0: 0, n: 0, js: [0; CAP], rsq: [1.0; CAP], r: [1.0; CAP], recip: [1.0; CAP] }
    }
}

impl Prepared {
    /// Fills the unit (atom `i`, entries `chunk` starting at flat index `slot0`).
    #[inline(always)]
    fn prepare(&mut self, (i, slot0, chunk): (usize, usize, &[u32]), x: &[Vec2], nl: &NeighborList) {
        self.i = i;
        self.slot0 = slot0;
        self.n = chunk.len();
        let xi = x[i];
        for ((&e, j_slot), rsq_slot) in chunk.iter().zip(self.js.iter_mut()).zip(self.rsq.iter_mut()) {
            let (j, shift) = nl.decode(e);
            *j_slot = j as u32;
            // SAFETY: list entries index atoms (checked when the list was built).
            let xj = unsafe { *x.get_unchecked(j) };
            *rsq_slot = (xi - (xj + shift)).length_squared();
        }
        // an even count, so that the roots pair up in 2-wide registers
        let m2 = (self.n + 1) & !1;
        if m2 > self.n {
            self.rsq[self.n] = 1.0;
        }
        for ((&q, rr), rc) in self.rsq[..m2].iter().zip(self.r.iter_mut()).zip(self.recip.iter_mut()) {
            *rr = q.sqrt();
            *rc = 1.0 / *rr;
        }
    }
}

impl EamForces {
    /// A force field for `eam`.
    pub fn new(eam: Eam) -> Self {
        EamForces {
            eam,
            rho: Vec::new(),
            fp: Vec::new(),
            pairs: Vec::new(),
            stripe_energy: Vec::new(),
            pass_seconds: [0.0; 3],
            comm: None,
            share: None,
            boundary_forces_only: false,
            buffers: ExchangeBuffers::default(),
            moved_flags: Vec::new(),
        }
    }

    /// This process's share of the pair work for the list it was last computed with (none with
    /// one process, or before the first evaluation).
    pub fn share(&self) -> Option<&StripeShare> {
        let size = self.comm.as_ref().map_or(1, |c| c.size());
        self.share.as_ref().filter(|sh| size > 1 && sh.stripe_bounds.len() == size + 1)
    }

    /// Computes forces (and per-atom energies and virials if asked) of `atoms` with the list `nl`
    /// (built for these positions); returns the total potential energy, eV.
    pub fn compute(&mut self, atoms: &mut Atoms, nl: &NeighborList, opts: ForceOptions) -> f64 {
        self.compute_or_rebuild(atoms, nl, opts, None).expect("no process asks for a rebuild")
    }

    /// As [`EamForces::compute`], but each process also says whether one of its atoms has moved
    /// more than half the skin (`moved_far`, handed round with the densities, so that it costs
    /// no message of its own): if any has, it stops after the density pass and returns `None`
    /// (the list must be rebuilt, and the forces computed again). The forces are then untouched.
    pub fn compute_unless_moved_far(
        &mut self,
        atoms: &mut Atoms,
        nl: &NeighborList,
        opts: ForceOptions,
        moved_far: bool,
    ) -> Option<f64> {
        self.compute_or_rebuild(atoms, nl, opts, Some(moved_far))
    }

    fn compute_or_rebuild(
        &mut self,
        atoms: &mut Atoms,
        nl: &NeighborList,
        opts: ForceOptions,
        moved_far: Option<bool>,
    ) -> Option<f64> {
        let n = atoms.len();
        let eam = &self.eam;
        let cutsq = eam.cutoff_sq();
        zeroed(&mut self.rho, n);
        self.fp.resize(n, 0.0);
        self.pairs.resize(nl.pair_count(), PairTerms::default());
        self.stripe_energy.clear();
        self.stripe_energy.resize(2 * nl.stripe_count(), 0.0);
        let want_energy = opts.per_atom_energy;
        zeroed(&mut atoms.energy, n);
        // with several processes: this one's stripes (and the one before them) only
        let comm = self.comm.clone().filter(|c| c.size() > 1);
        let mut share = self.share.take().unwrap_or_default();
        if let Some(c) = &comm
            && !share.fits(nl, c.size())
        {
            share = StripeShare::new(nl, c.rank(), c.size());
        }
        let computes = |s: usize| comm.is_none() || share.computes(s);
        // the pairs of atom i that this process computes: in the stripe before its own ones,
        // only those reaching into its first stripe (the others write to atoms whose results
        // their owner hands over)
        let computed_pairs = |s: usize, i: usize| {
            if comm.is_some() && share.before == Some(s) { nl.next_stripe_range(i) } else { nl.entry_range(i) }
        };
        let x = &atoms.x;
        let t0 = std::time::Instant::now();

        // 1. densities, pair energies, and the spline terms of every pair
        let rho = SharedMut::new(&mut self.rho);
        let pairs = SharedMut::new(&mut self.pairs);
        let e_out = SharedMut::new(&mut atoms.energy);
        let stripe_e = SharedMut::new(&mut self.stripe_energy);
        nl.for_each_stripe_where(computes, |s, stripe| {
            // Software pipeline: the distances, roots and reciprocals of the next atom are
            // computed before the spline work of the current one, so that the slow divider
            // overlaps with table look-ups instead of stalling them.
            let mut buf_a = Prepared::default();
            let mut buf_b = Prepared::default();
            let (mut cur, mut next) = (&mut buf_a, &mut buf_b);
            let mut units = stripe.iter().flat_map(|&i| {
                let i = i as usize;
                let range = computed_pairs(s, i);
                let start = range.start;
                nl.entries_at(range).chunks(CAP).enumerate().map(move |(c, chunk)| (i, start + c * CAP, chunk))
            });
            let mut pair_energy = 0.0;
            let Some(first) = units.next() else { return };
            cur.prepare(first, x, nl);
            loop {
                let more = match units.next() {
                    Some(u) => {
                        next.prepare(u, x, nl);
                        true
                    }
                    None => false,
                };
                let mut rho_i = 0.0;
                let mut e_i = 0.0;
                for k in 0..cur.n.min(CAP) {
                    // Branch-free cutoff: list pairs beyond it (common at the third shell,
                    // which sits at the Cu_u3 cutoff) contribute zero.
                    let inside = f64::from(u8::from(cur.rsq[k] < cutsq));
                    let recip = cur.recip[k];
                    let (f, rhop, phi, phip) = eam.pair_all(cur.r[k], recip);
                    let f = f * inside;
                    let phi = phi * inside;
                    rho_i += f;
                    pair_energy += phi;
                    if want_energy {
                        e_i += 0.5 * phi;
                    }
                    let j = cur.js[k] as usize;
                    let terms = PairTerms { rhop_over_r: rhop * recip * inside, phip_over_r: phip * recip * inside };
                    // SAFETY: j is in i's stripe or the next; stripes of one colour are two apart,
                    // so no other thread touches j now (see neighbor.rs). The pair slot belongs
                    // to i alone.
                    unsafe {
                        *rho.get(j) += f;
                        if want_energy {
                            *e_out.get(j) += 0.5 * phi;
                        }
                        *pairs.get(cur.slot0 + k) = terms;
                    }
                }
                // SAFETY: i belongs to this stripe, processed by this thread only.
                unsafe {
                    *rho.get(cur.i) += rho_i;
                    if want_energy {
                        *e_out.get(cur.i) += e_i;
                    }
                }
                if !more {
                    break;
                }
                std::mem::swap(&mut cur, &mut next);
            }
            // SAFETY: slot 2s belongs to this stripe.
            unsafe { *stripe_e.get(2 * s) = pair_energy };
        });
        let mut moved = moved_far.unwrap_or(false);
        if let Some(c) = &comm {
            // the densities (and pair energies) from the processes that own the atoms: all of
            // them for per-atom energies, else those of the stripes next to this process's (all
            // that its pair work reads of other processes' atoms); and, one number per stripe,
            // whether their owners' atoms have moved far
            let mut flags = moved_far.map(|m| {
                let mut f = std::mem::take(&mut self.moved_flags);
                f.clear();
                f.resize(nl.stripe_count(), 0.0);
                for s in share.stripes_of(share.rank) {
                    f[s] = f64::from(u8::from(m));
                }
                f
            });
            let (rho, e) = (&mut self.rho, &mut atoms.energy);
            let (rho_in, e_in) = (SharedMut::new(rho), SharedMut::new(e));
            let part = if want_energy { Part::All } else { Part::Boundary };
            Exchange { comm: c.as_ref(), share: &share, nl }.run(
                (1 + usize::from(want_energy), part),
                // SAFETY (both closures): serial, and each atom is packed or unpacked once.
                |i, out| unsafe {
                    out[0] = *rho_in.get(i);
                    if want_energy {
                        out[1] = *e_in.get(i);
                    }
                },
                |i, v| unsafe {
                    *rho_in.get(i) = v[0];
                    if want_energy {
                        *e_in.get(i) = v[1];
                    }
                },
                (flags.as_deref_mut(), 1),
                &mut self.buffers,
            );
            if let Some(f) = flags {
                moved = f.iter().any(|&x| x != 0.0);
                self.moved_flags = f;
            }
        }
        if moved {
            self.share = Some(share);
            self.pass_seconds[0] += t0.elapsed().as_secs_f64();
            return None;
        }
        let t1 = std::time::Instant::now();

        // 2. embedding energies and derivatives (and forces zeroed for the pair pass) of the
        // atoms whose densities this process has: with several processes and no per-atom
        // energies, those of the stripes its pair work reads
        let reads = |s: usize| comm.is_none() || want_energy || share.reads(s);
        let (fp, energy, f) =
            (SharedMut::new(&mut self.fp), SharedMut::new(&mut atoms.energy), SharedMut::new(&mut atoms.f));
        let (rho, stripe_e) = (&self.rho, SharedMut::new(&mut self.stripe_energy));
        nl.for_each_stripe_where(reads, |s, stripe| {
            let mut embedding = 0.0;
            for &i in stripe {
                let i = i as usize;
                let (fe, d) = eam.embed(rho[i]);
                embedding += fe;
                // SAFETY: every atom lies in one stripe, and slot 2s + 1 belongs to stripe s.
                unsafe {
                    *fp.get(i) = d;
                    *energy.get(i) += fe;
                    *f.get(i) = Vec2::ZERO;
                }
            }
            // SAFETY: as above.
            unsafe { *stripe_e.get(2 * s + 1) = embedding };
        });
        let x = &atoms.x;
        let t2 = std::time::Instant::now();

        // 3. pair forces
        let want_virial = opts.per_atom_virial;
        if want_virial {
            atoms.virial.clear();
            atoms.virial.resize(n, Sym2::ZERO);
        }
        let f_out = SharedMut::new(&mut atoms.f);
        let v_out = SharedMut::new(&mut atoms.virial);
        let fp = &self.fp;
        let pairs = &self.pairs;
        nl.for_each_stripe_where(computes, |s, stripe| {
            for &i in stripe {
                let i = i as usize;
                let xi = x[i];
                let fpi = fp[i];
                let mut fi = Vec2::ZERO;
                let mut vi = Sym2::ZERO;
                let range = computed_pairs(s, i);
                let terms = &pairs[range.clone()];
                for (&e, t) in nl.entries_at(range).iter().zip(terms) {
                    let (j, shift) = nl.decode(e);
                    // SAFETY: list entries index atoms (checked when the list was built).
                    let (xj, fpj) = unsafe { (*x.get_unchecked(j), *fp.get_unchecked(j)) };
                    let d = xi - (xj + shift);
                    let fpair = -((fpi + fpj) * t.rhop_over_r + t.phip_over_r);
                    let fij = d * fpair;
                    fi += fij;
                    // SAFETY: as for the densities: j is written by this thread only.
                    unsafe { *f_out.get(j) -= fij };
                    if want_virial {
                        let w = Sym2::new(d.x * d.x, d.y * d.y, d.x * d.y) * (-0.5 * fpair);
                        vi += w;
                        // SAFETY: as above.
                        unsafe { *v_out.get(j) += w };
                    }
                }
                // SAFETY: i belongs to this stripe.
                unsafe {
                    *f_out.get(i) += fi;
                    if want_virial {
                        *v_out.get(i) += vi;
                    }
                }
            }
        });
        if let Some(c) = &comm {
            // every atom's force (and virial), or for a partial step those of the boundary
            // stripes, and every stripe's energies from their owners
            let (f_io, v_io) = (SharedMut::new(&mut atoms.f), SharedMut::new(&mut atoms.virial));
            let part =
                if self.boundary_forces_only && !want_virial && !want_energy { Part::Boundary } else { Part::All };
            Exchange { comm: c.as_ref(), share: &share, nl }.run(
                (2 + 3 * usize::from(want_virial), part),
                // SAFETY (both closures): serial, and each atom is packed or unpacked once.
                |i, out| unsafe {
                    let f = *f_io.get(i);
                    out[..2].copy_from_slice(&[f.x, f.y]);
                    if want_virial {
                        let w = *v_io.get(i);
                        out[2..].copy_from_slice(&[w.xx, w.yy, w.xy]);
                    }
                },
                |i, v| unsafe {
                    *f_io.get(i) = Vec2::new(v[0], v[1]);
                    if want_virial {
                        *v_io.get(i) = Sym2::new(v[2], v[3], v[4]);
                    }
                },
                (Some(&mut self.stripe_energy), 2),
                &mut self.buffers,
            );
        }
        self.share = Some(share);
        let t3 = std::time::Instant::now();
        self.pass_seconds[0] += (t1 - t0).as_secs_f64();
        self.pass_seconds[1] += (t2 - t1).as_secs_f64();
        self.pass_seconds[2] += (t3 - t2).as_secs_f64();
        // stripe by stripe, in stripe order: the same sum on any number of processes
        Some(self.stripe_energy.iter().sum())
    }
}
