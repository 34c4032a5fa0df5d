//! Velocity Verlet (NVE) for the mobile atoms; fixed atoms neither move nor change velocity.
//!
//! v(t+½Δt) = v(t) + ½Δt f(t)/m;  x(t+Δt) = x(t) + Δt v(t+½Δt);  [forces];  v(t+Δt) = v(t+½Δt) + ½Δt f(t+Δt)/m.

use crate::atoms::Atoms;
use crate::parallel::SharedMut;
use crate::system::AtomScope;
use nanoindent_core::Vec2;
use nanoindent_core::units::{BOLTZMANN_EV_PER_K, FORCE_OVER_MASS_TO_A_PER_PS2, MVV_TO_EV};
use rayon::prelude::*;

const MIN_LEN: usize = 4096;

/// First half: half-kick and drift of the mobile atoms over a step `dt_ps`.
pub fn initial_integrate(atoms: &mut Atoms, dt_ps: f64) {
    initial_integrate_tracking(atoms, dt_ps, &[]);
}

/// As [`initial_integrate`], and also returns the largest squared displacement (Å²) of any atom
/// from `reference` (positions at the last neighbour-list build; empty: not tracked, returns 0).
pub fn initial_integrate_tracking(atoms: &mut Atoms, dt_ps: f64, reference: &[Vec2]) -> f64 {
    initial_integrate_kept(atoms, dt_ps, reference, &AtomScope::ALL)
}

/// As [`initial_integrate_tracking`] for the atoms `scope` keeps only; the others neither move
/// nor count in the displacement.
pub fn initial_integrate_kept(atoms: &mut Atoms, dt_ps: f64, reference: &[Vec2], scope: &AtomScope) -> f64 {
    let h = 0.5 * dt_ps * FORCE_OVER_MASS_TO_A_PER_PS2 / atoms.mass_amu;
    let track = reference.len() == atoms.x.len();
    let step = |x: &mut Vec2, v: &mut Vec2, f: Vec2, fixed: bool, k: usize| {
        if !fixed {
            *v += f * h;
            *x += *v * dt_ps;
        }
        if track { (*x - reference[k]).length_squared() } else { 0.0 }
    };
    let Some(kept) = scope.kept_atoms_of(atoms.len()) else {
        return atoms
            .x
            .par_iter_mut()
            .with_min_len(MIN_LEN)
            .zip(atoms.v.par_iter_mut())
            .zip(atoms.f.par_iter())
            .zip(atoms.fixed.par_iter())
            .enumerate()
            .map(|(k, (((x, v), f), &fixed))| step(x, v, *f, fixed, k))
            .reduce(|| 0.0, f64::max);
    };
    let (xs, vs, f, fixed) = (SharedMut::new(&mut atoms.x), SharedMut::new(&mut atoms.v), &atoms.f, &atoms.fixed);
    kept.par_iter()
        .with_min_len(MIN_LEN)
        .map(|&k| {
            let k = k as usize;
            // SAFETY: the kept atoms are distinct, each moved by one thread.
            unsafe { step(xs.get(k), vs.get(k), f[k], fixed[k], k) }
        })
        .reduce(|| 0.0, f64::max)
}

/// Second half: half-kick of the mobile atoms with the new forces.
pub fn final_integrate(atoms: &mut Atoms, dt_ps: f64) {
    final_integrate_kept(atoms, dt_ps, &AtomScope::ALL);
}

/// As [`final_integrate`] for the atoms `scope` keeps only.
pub fn final_integrate_kept(atoms: &mut Atoms, dt_ps: f64, scope: &AtomScope) {
    let h = 0.5 * dt_ps * FORCE_OVER_MASS_TO_A_PER_PS2 / atoms.mass_amu;
    let Some(kept) = scope.kept_atoms_of(atoms.len()) else {
        atoms.v.par_iter_mut().with_min_len(MIN_LEN).zip(atoms.f.par_iter()).zip(atoms.fixed.par_iter()).for_each(
            |((v, f), &fixed)| {
                if !fixed {
                    *v += *f * h;
                }
            },
        );
        return;
    };
    let (vs, f, fixed) = (SharedMut::new(&mut atoms.v), &atoms.f, &atoms.fixed);
    kept.par_iter().with_min_len(MIN_LEN).for_each(|&k| {
        let k = k as usize;
        if !fixed[k] {
            // SAFETY: the kept atoms are distinct, each kicked by one thread.
            unsafe { *vs.get(k) += f[k] * h };
        }
    });
}

/// Kinetic energy of the mobile atoms, eV.
pub fn kinetic_energy(atoms: &Atoms) -> f64 {
    let v = &atoms.v;
    let fixed = &atoms.fixed;
    let s = crate::parallel::deterministic_sum(atoms.len(), |i| if fixed[i] { 0.0 } else { v[i].length_squared() });
    0.5 * atoms.mass_amu * MVV_TO_EV * s
}

/// Instantaneous temperature of the mobile atoms, K, with 2 degrees of freedom per mobile atom.
pub fn temperature(atoms: &Atoms) -> f64 {
    let dof = 2 * atoms.mobile_count();
    if dof == 0 {
        return 0.0;
    }
    2.0 * kinetic_energy(atoms) / (dof as f64 * BOLTZMANN_EV_PER_K)
}

/// Total momentum of the mobile atoms, amu·Å/ps.
pub fn momentum(atoms: &Atoms) -> Vec2 {
    let v = &atoms.v;
    let fixed = &atoms.fixed;
    let px = crate::parallel::deterministic_sum(atoms.len(), |i| if fixed[i] { 0.0 } else { v[i].x });
    let py = crate::parallel::deterministic_sum(atoms.len(), |i| if fixed[i] { 0.0 } else { v[i].y });
    Vec2::new(px, py) * atoms.mass_amu
}
