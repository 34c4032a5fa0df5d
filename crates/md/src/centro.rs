//! A slip indicator: the centro-symmetry parameter of the 2D triangular lattice (Kelchner, Plimpton
//! & Hamilton, PRB 58:11085, 1998), as LAMMPS `compute centro/atom 6` computes it. For the six
//! nearest neighbours, all 15 sums r_j + r_k are formed and the three smallest |r_j + r_k|² added.
//! Zero in a perfect (also homogeneously strained) crystal; about r0²/2 or more at a slipped row
//! and larger at surfaces. Reported divided by r0² (dimensionless).

use crate::atoms::Atoms;
use crate::neighbor::NeighborList;
use nanoindent_core::Vec2;
use rayon::prelude::*;

/// Centro-symmetry parameter / r0² of every atom, from the neighbour list `nl` (built for the
/// current positions) and the lattice spacing `r0_a`.
pub fn centro_symmetry(atoms: &Atoms, nl: &NeighborList, r0_a: f64) -> Vec<f64> {
    let n = atoms.len();
    // full neighbour vectors from the half list
    let mut full: Vec<Vec<Vec2>> = vec![Vec::new(); n];
    let reach = (1.5 * r0_a).powi(2);
    for i in 0..n {
        for &e in nl.entries(i) {
            let (j, shift) = nl.decode(e);
            let d = atoms.x[j] + shift - atoms.x[i];
            if d.length_squared() < reach {
                full[i].push(d);
                full[j].push(-d);
            }
        }
    }
    full.par_iter_mut()
        .map(|nb| {
            nb.sort_by(|a, b| a.length_squared().total_cmp(&b.length_squared()));
            nb.truncate(6);
            let mut sums: Vec<f64> = Vec::with_capacity(15);
            for j in 0..nb.len() {
                for k in j + 1..nb.len() {
                    sums.push((nb[j] + nb[k]).length_squared());
                }
            }
            sums.sort_by(f64::total_cmp);
            let missing = 6 - nb.len();
            // atoms with fewer than six neighbours (surfaces): count each missing one as a full bond
            let csp: f64 = sums.iter().take(nb.len() / 2).sum::<f64>() + missing as f64 * r0_a * r0_a;
            csp / (r0_a * r0_a)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simbox::SimBox;
    use nanoindent_core::TriangularLattice;

    #[test]
    fn perfect_and_strained_crystals_are_centrosymmetric() {
        let lat = TriangularLattice::new(2.5);
        let mut x = lat.block(12, 12);
        for p in x.iter_mut() {
            *p = Vec2::new(p.x * 1.03, p.y * 0.98); // homogeneous strain
        }
        let bx = SimBox::new(Vec2::ZERO, Vec2::new(12.0 * 2.5 * 1.03, 12.0 * lat.row_spacing() * 0.98), [true, true]);
        let atoms = Atoms::new(x, 63.5);
        let mut a = atoms.clone();
        let mut nl = NeighborList::new(4.0, 0.5);
        nl.build(&mut a.x, &bx).unwrap();
        let c = centro_symmetry(&a, &nl, 2.5);
        assert!(c.iter().all(|v| *v < 1e-20), "{:?}", c.iter().cloned().fold(0.0, f64::max));
        // a free surface is flagged
        let bx = SimBox::new(bx.lo, bx.hi, [true, false]);
        let mut b = atoms.clone();
        nl.build(&mut b.x, &bx).unwrap();
        let c = centro_symmetry(&b, &nl, 2.5);
        assert!(c[0] > 1.0 && c[c.len() / 2] < 1e-20);
    }
}
