//! EAM energies, forces and per-atom virials over a half neighbour list, as LAMMPS `pair_style
//! eam` computes them: densities, then F'(ρ), then pair forces
//! f_ij = −[F'(ρ_i) f'(r) + F'(ρ_j) f'(r) + φ'(r)] r̂_ij.

use crate::atoms::Atoms;
use crate::eam::Eam;
use crate::neighbor::NeighborList;
use crate::parallel::{deterministic_sum, SharedMut};
use nanoindent_core::Sym2;
use rayon::prelude::*;

/// What a force evaluation fills in besides forces and per-atom energies.
#[derive(Clone, Copy, Debug, Default)]
pub struct ForceOptions {
    /// Fill `Atoms::virial` (per-atom virial stress × area, eV).
    pub per_atom_virial: bool,
}

/// The EAM force field with its per-atom scratch arrays (densities, embedding derivatives).
#[derive(Clone, Debug)]
pub struct EamForces {
    /// The potential.
    pub eam: Eam,
    /// Host electron density per atom (scratch, kept for diagnostics).
    pub rho: Vec<f64>,
    /// Embedding derivative F'(ρ_i) per atom.
    pub fp: Vec<f64>,
}

impl EamForces {
    /// A force field for `eam`.
    pub fn new(eam: Eam) -> Self {
        EamForces { eam, rho: Vec::new(), fp: Vec::new() }
    }

    /// Computes forces, per-atom energies (and virials if asked) of `atoms` with the list `nl`
    /// (built for these positions); returns the total potential energy, eV.
    pub fn compute(&mut self, atoms: &mut Atoms, nl: &NeighborList, opts: ForceOptions) -> f64 {
        let n = atoms.len();
        let eam = &self.eam;
        let cutsq = eam.cutoff_sq();
        self.rho.clear();
        self.rho.resize(n, 0.0);
        self.fp.resize(n, 0.0);
        let x = &atoms.x;

        // 1. densities
        let rho = SharedMut::new(&mut self.rho);
        nl.for_each_stripe(|stripe| {
            for &i in stripe {
                let i = i as usize;
                let xi = x[i];
                let mut rho_i = 0.0;
                for &e in nl.entries(i) {
                    let (j, shift) = nl.decode(e);
                    let d = xi - (x[j] + shift);
                    let rsq = d.length_squared();
                    if rsq < cutsq {
                        let f = eam.density(rsq.sqrt());
                        rho_i += f;
                        // SAFETY: j is in i's stripe or the next; stripes of one colour are
                        // two apart, so no other thread touches j now (see neighbor.rs).
                        unsafe { *rho.get(j) += f };
                    }
                }
                // SAFETY: i belongs to this stripe, processed by this thread only.
                unsafe { *rho.get(i) += rho_i };
            }
        });

        // 2. embedding energies and derivatives
        atoms.energy.resize(n, 0.0);
        self.fp
            .par_iter_mut()
            .with_min_len(4096)
            .zip(atoms.energy.par_iter_mut())
            .zip(self.rho.par_iter())
            .for_each(|((fp, e), &r)| {
                let (fe, d) = eam.embed(r);
                *fp = d;
                *e = fe;
            });

        // 3. pair forces
        let want_virial = opts.per_atom_virial;
        if want_virial {
            atoms.virial.clear();
            atoms.virial.resize(n, Sym2::ZERO);
        }
        atoms.f.iter_mut().for_each(|f| *f = nanoindent_core::Vec2::ZERO);
        let f_out = SharedMut::new(&mut atoms.f);
        let e_out = SharedMut::new(&mut atoms.energy);
        let v_out = SharedMut::new(&mut atoms.virial);
        let fp = &self.fp;
        nl.for_each_stripe(|stripe| {
            for &i in stripe {
                let i = i as usize;
                let xi = x[i];
                let fpi = fp[i];
                let mut fi = nanoindent_core::Vec2::ZERO;
                let mut ei = 0.0;
                let mut vi = Sym2::ZERO;
                for &e in nl.entries(i) {
                    let (j, shift) = nl.decode(e);
                    let d = xi - (x[j] + shift);
                    let rsq = d.length_squared();
                    if rsq < cutsq {
                        let r = rsq.sqrt();
                        let (rhop, phi, phip) = eam.pair_terms(r);
                        let psip = fpi * rhop + fp[j] * rhop + phip;
                        let fpair = -psip / r;
                        let fij = d * fpair;
                        fi += fij;
                        ei += 0.5 * phi;
                        // SAFETY: as for the densities: j is written by this thread only.
                        unsafe {
                            *f_out.get(j) -= fij;
                            *e_out.get(j) += 0.5 * phi;
                        }
                        if want_virial {
                            let w = Sym2::new(d.x * d.x, d.y * d.y, d.x * d.y) * (0.5 * fpair);
                            vi += w;
                            // SAFETY: as above.
                            unsafe { *v_out.get(j) += w };
                        }
                    }
                }
                // SAFETY: i belongs to this stripe.
                unsafe {
                    *f_out.get(i) += fi;
                    *e_out.get(i) += ei;
                    if want_virial {
                        *v_out.get(i) += vi;
                    }
                }
            }
        });
        let energy = &atoms.energy;
        deterministic_sum(n, |i| energy[i])
    }
}
