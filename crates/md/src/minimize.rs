//! Energy minimisation by FIRE (Bitzek et al., PRL 97:170201, 2006): damped dynamics that mixes the
//! velocity towards the force direction, speeds up while the power F·v stays positive and stops
//! dead when it turns negative. Fixed atoms stay put.

use crate::integrate::kinetic_energy;
use crate::system::MdSystem;
use nanoindent_core::Vec2;
use nanoindent_core::units::FORCE_OVER_MASS_TO_A_PER_PS2;

/// Outcome of a minimisation.
#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize)]
pub struct MinimizeReport {
    /// Iterations taken.
    pub iterations: usize,
    /// Largest force component on a mobile atom at the end, eV/Å.
    pub max_force: f64,
    /// Potential energy at the end, eV.
    pub energy: f64,
    /// True if the force tolerance was met.
    pub converged: bool,
}

/// Minimises the potential energy of `sys` until every mobile atom feels less than `ftol`
/// (eV/Å) or `max_iter` iterations; velocities are zero afterwards.
pub fn fire(sys: &mut MdSystem, ftol: f64, max_iter: usize) -> Result<MinimizeReport, crate::neighbor::NeighborError> {
    let (n_min, f_inc, f_dec, alpha0, f_alpha) = (5, 1.1, 0.5, 0.1, 0.99);
    let dt_max = 10.0 * sys.dt_ps;
    let mut dt = sys.dt_ps;
    let mut alpha = alpha0;
    let mut since_negative = 0;
    let accel = FORCE_OVER_MASS_TO_A_PER_PS2 / sys.atoms.mass_amu;
    sys.atoms.v.iter_mut().for_each(|v| *v = Vec2::ZERO);
    sys.compute_forces();
    let max_force = |s: &MdSystem| {
        s.atoms
            .f
            .iter()
            .zip(&s.atoms.fixed)
            .filter(|(_, fx)| !**fx)
            .map(|(f, _)| f.x.abs().max(f.y.abs()))
            .fold(0.0, f64::max)
    };
    let mut it = 0;
    while it < max_iter {
        let fmax = max_force(sys);
        if fmax < ftol {
            break;
        }
        let a = &mut sys.atoms;
        let power: f64 = a.f.iter().zip(&a.v).zip(&a.fixed).filter(|(_, fx)| !**fx).map(|((f, v), _)| f.dot(*v)).sum();
        let vnorm = a.v.iter().map(|v| v.length_squared()).sum::<f64>().sqrt();
        let fnorm =
            a.f.iter().zip(&a.fixed).filter(|(_, fx)| !**fx).map(|(f, _)| f.length_squared()).sum::<f64>().sqrt();
        if power > 0.0 {
            for ((v, f), &fixed) in a.v.iter_mut().zip(&a.f).zip(&a.fixed) {
                if !fixed && fnorm > 0.0 {
                    *v = *v * (1.0 - alpha) + *f * (alpha * vnorm / fnorm);
                }
            }
            since_negative += 1;
            if since_negative > n_min {
                dt = (dt * f_inc).min(dt_max);
                alpha *= f_alpha;
            }
        } else {
            a.v.iter_mut().for_each(|v| *v = Vec2::ZERO);
            dt *= f_dec;
            alpha = alpha0;
            since_negative = 0;
        }
        // semi-implicit Euler step
        for ((x, v), (f, &fixed)) in a.x.iter_mut().zip(a.v.iter_mut()).zip(a.f.iter().zip(&a.fixed)) {
            if !fixed {
                *v += *f * (dt * accel);
                *x += *v * dt;
            }
        }
        sys.update_neighbors()?;
        sys.compute_forces();
        it += 1;
    }
    sys.atoms.v.iter_mut().for_each(|v| *v = Vec2::ZERO);
    let fmax = max_force(sys);
    debug_assert!(kinetic_energy(&sys.atoms) == 0.0);
    Ok(MinimizeReport { iterations: it, max_force: fmax, energy: sys.potential_energy, converged: fmax < ftol })
}
