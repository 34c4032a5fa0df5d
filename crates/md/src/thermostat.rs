//! Thermostats for the mobile atoms: velocity rescaling and Langevin.
//!
//! * Rescale (LAMMPS `fix temp/rescale`): every `every` steps, if |T − T₀| exceeds `window_k`, the
//!   velocities are scaled so that T moves by `fraction` of the way to T₀.
//! * Langevin (LAMMPS `fix langevin`): F += −m v/τ + √(2 m k_B T₀/(τ Δt)) ξ with ξ standard normal,
//!   drawn from the counter-based stream of (seed, step, atom id), so the noise does not depend on
//!   threads or atom order.
//!
//! Temperatures use 2 degrees of freedom per mobile atom.

use crate::atoms::Atoms;
use crate::integrate::temperature;
use nanoindent_core::Vec2;
use nanoindent_core::rng::Stream;
use nanoindent_core::units::{BOLTZMANN_EV_PER_K, MVV_TO_EV};
use rayon::prelude::*;

/// A thermostat.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Thermostat {
    /// None: NVE.
    None,
    /// Velocity rescaling.
    Rescale {
        /// Target temperature, K.
        target_k: f64,
        /// Steps between checks.
        every: u64,
        /// Tolerated deviation, K.
        window_k: f64,
        /// Fraction of the deviation removed at a check (1: all).
        fraction: f64,
    },
    /// Langevin dynamics.
    Langevin {
        /// Target temperature, K.
        target_k: f64,
        /// Damping time τ, ps.
        damping_ps: f64,
        /// Seed of the noise.
        seed: u64,
    },
}

impl Thermostat {
    /// Forces of the Langevin thermostat at step `step` (after the force evaluation).
    pub fn post_force(&self, atoms: &mut Atoms, dt_ps: f64, step: u64) {
        if let Thermostat::Langevin { target_k, damping_ps, seed } = *self {
            let m = atoms.mass_amu;
            let drag = m * MVV_TO_EV / damping_ps;
            let sigma = (2.0 * m * BOLTZMANN_EV_PER_K * target_k * MVV_TO_EV / (damping_ps * dt_ps)).sqrt();
            let step_seed = seed ^ step.wrapping_mul(0x9E37_79B9_7F4A_7C15);
            atoms
                .f
                .par_iter_mut()
                .with_min_len(2048)
                .zip(atoms.v.par_iter())
                .zip(atoms.id.par_iter())
                .zip(atoms.fixed.par_iter())
                .for_each(|(((f, v), &id), &fixed)| {
                    if !fixed {
                        let (a, b) = Stream::new(step_seed, id).normal_pair();
                        *f += -*v * drag + Vec2::new(a, b) * sigma;
                    }
                });
        }
    }

    /// Velocity rescaling at the end of step `step`.
    pub fn end_of_step(&self, atoms: &mut Atoms, step: u64) {
        if let Thermostat::Rescale { target_k, every, window_k, fraction } = *self {
            if every == 0 || !step.is_multiple_of(every) {
                return;
            }
            let t = temperature(atoms);
            if t <= 0.0 || (t - target_k).abs() <= window_k {
                return;
            }
            let t_new = t - fraction * (t - target_k);
            let s = (t_new / t).sqrt();
            atoms.v.par_iter_mut().with_min_len(2048).for_each(|v| *v *= s);
        }
    }
}
