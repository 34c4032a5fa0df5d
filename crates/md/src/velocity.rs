//! Initial velocities at a temperature: Maxwell–Boltzmann, zero total momentum, exact temperature.

use crate::atoms::Atoms;
use crate::integrate::{momentum, temperature};
use nanoindent_core::Vec2;
use nanoindent_core::rng::Stream;
use nanoindent_core::units::{BOLTZMANN_EV_PER_K, MVV_TO_EV};

/// Gives the mobile atoms Maxwell–Boltzmann velocities at `temperature_k` (K): each component drawn
/// from N(0, k_B T/m) with the random stream of (`seed`, atom id), so the result depends neither on
/// thread count nor atom order; then the mean velocity is removed and all velocities are scaled so
/// that the instantaneous temperature (2 degrees of freedom per mobile atom) is exactly T.
/// Fixed atoms get zero velocity.
pub fn create_velocities(atoms: &mut Atoms, temperature_k: f64, seed: u64) {
    let sigma = (BOLTZMANN_EV_PER_K * temperature_k / (atoms.mass_amu * MVV_TO_EV)).sqrt();
    for ((v, &id), &fixed) in atoms.v.iter_mut().zip(&atoms.id).zip(&atoms.fixed) {
        *v = if fixed {
            Vec2::ZERO
        } else {
            let (a, b) = Stream::new(seed, id).normal_pair();
            Vec2::new(a, b) * sigma
        };
    }
    let nm = atoms.mobile_count();
    if nm == 0 || temperature_k <= 0.0 {
        atoms.v.iter_mut().for_each(|v| *v = Vec2::ZERO);
        return;
    }
    let vcm = momentum(atoms) / (atoms.mass_amu * nm as f64);
    for (v, &fixed) in atoms.v.iter_mut().zip(&atoms.fixed) {
        if !fixed {
            *v -= vcm;
        }
    }
    let t = temperature(atoms);
    if t > 0.0 {
        let s = (temperature_k / t).sqrt();
        atoms.v.iter_mut().for_each(|v| *v *= s);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_temperature_zero_momentum_and_reproducible() {
        let x: Vec<Vec2> = (0..500).map(|k| Vec2::new(k as f64, 0.0)).collect();
        let mut a = Atoms::new(x, 63.546);
        for k in 0..50 {
            a.fixed[k] = true;
        }
        create_velocities(&mut a, 300.0, 42);
        assert!((temperature(&a) - 300.0).abs() < 1e-9);
        assert!(momentum(&a).length() < 1e-10);
        assert!(a.v[..50].iter().all(|v| *v == Vec2::ZERO));
        let before = a.v.clone();
        create_velocities(&mut a, 300.0, 42);
        assert_eq!(before, a.v);
        create_velocities(&mut a, 300.0, 43);
        assert_ne!(before, a.v);
    }
}
