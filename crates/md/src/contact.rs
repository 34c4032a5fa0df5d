//! Contact of a rigid indenter with atoms.
//!
//! * **Force-based** (the paper's): before the first half-kick of a step, each atom's position at
//!   the end of the step is predicted without contact, x* = x + Δt v + ½Δt² f/m. If x* lies inside
//!   the indenter (at its end-of-step position) by d along the outward normal n, the contact force
//!   F = 2 m d n/Δt² acts on the atom for the whole step (both half-kicks). With velocity Verlet
//!   the atom then ends the step at x* + d n, on the indenter surface.
//! * **Repulsive potential**: after the force evaluation, F = K d^(n−1) n with energy K dⁿ/n; with
//!   n = 3 this is LAMMPS `fix indent` (force K (R − r)², energy K (R − r)³/3).
//!
//! Both return the force on the indenter, −Σ F (eV/Å); its y component is the load.

use crate::atoms::Atoms;
use nanoindent_core::units::{FORCE_OVER_MASS_TO_A_PER_PS2, MVV_TO_EV};
use nanoindent_core::{Shape, Vec2};
use rayon::prelude::*;

/// Atoms per chunk of the contact loops (fixed, so that sums do not depend on threads).
const CHUNK: usize = 2048;

/// Sums per-chunk (force, energy) pairs in chunk order.
fn sum_chunks(parts: Vec<(Vec2, f64)>) -> (Vec2, f64) {
    parts.into_iter().fold((Vec2::ZERO, 0.0), |a, b| (a.0 + b.0, a.1 + b.1))
}

/// Repulsive-potential contact with stiffness `k` (eV/Å^n) and energy exponent `n` on the mobile
/// atoms, indenter tip at `tip`. Adds the forces to `atoms.f`; returns (force on the indenter in
/// eV/Å, contact energy in eV).
pub fn apply_potential(shape: &Shape, tip: Vec2, atoms: &mut Atoms, k: f64, n: f64) -> (Vec2, f64) {
    let parts: Vec<(Vec2, f64)> = atoms
        .f
        .par_chunks_mut(CHUNK)
        .zip(atoms.x.par_chunks(CHUNK))
        .zip(atoms.fixed.par_chunks(CHUNK))
        .map(|((f, x), fixed)| {
            let mut on_indenter = Vec2::ZERO;
            let mut energy = 0.0;
            for ((f, x), &fixed) in f.iter_mut().zip(x).zip(fixed) {
                if fixed || x.y < tip.y {
                    continue;
                }
                if let Some((d, normal)) = shape.penetration(tip, *x) {
                    let fc = normal * (k * d.powf(n - 1.0));
                    *f += fc;
                    on_indenter -= fc;
                    energy += k * d.powf(n) / n;
                }
            }
            (on_indenter, energy)
        })
        .collect();
    sum_chunks(parts)
}

/// Force-based contact forces of one step, kept per atom so that they act in both half-kicks.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct ForceContact {
    /// Contact force on each atom during the current step, eV/Å (zero for atoms not in contact).
    force: Vec<Vec2>,
}

impl ForceContact {
    /// A contact model for `n` atoms.
    pub fn new(n: usize) -> Self {
        ForceContact { force: vec![Vec2::ZERO; n] }
    }

    /// Before the first half-kick: replaces last step's contact forces in `atoms.f` by this step's,
    /// for the indenter tip at `tip_end` (its position at the end of the step). Returns the force
    /// on the indenter, eV/Å.
    pub fn pre_kick(&mut self, shape: &Shape, tip_end: Vec2, atoms: &mut Atoms, dt_ps: f64) -> Vec2 {
        self.force.resize(atoms.len(), Vec2::ZERO);
        let m = atoms.mass_amu;
        let accel = FORCE_OVER_MASS_TO_A_PER_PS2 / m;
        let to_force = 2.0 * m * MVV_TO_EV / (dt_ps * dt_ps);
        let parts: Vec<(Vec2, f64)> = atoms
            .f
            .par_chunks_mut(CHUNK)
            .zip(self.force.par_chunks_mut(CHUNK))
            .zip(atoms.x.par_chunks(CHUNK))
            .zip(atoms.v.par_chunks(CHUNK))
            .zip(atoms.fixed.par_chunks(CHUNK))
            .map(|((((f, fc), x), v), fixed)| {
                let mut on_indenter = Vec2::ZERO;
                for ((((f, fc), x), v), &fixed) in f.iter_mut().zip(fc).zip(x).zip(v).zip(fixed) {
                    // interatomic force alone: take off last step's contact force
                    *f -= *fc;
                    *fc = Vec2::ZERO;
                    if fixed {
                        continue;
                    }
                    let predicted = *x + *v * dt_ps + *f * (0.5 * dt_ps * dt_ps * accel);
                    if predicted.y < tip_end.y {
                        continue;
                    }
                    if let Some((d, normal)) = shape.penetration(tip_end, predicted) {
                        *fc = normal * (to_force * d);
                        *f += *fc;
                        on_indenter -= *fc;
                    }
                }
                (on_indenter, 0.0)
            })
            .collect();
        sum_chunks(parts).0
    }

    /// After the force evaluation: adds this step's contact forces again, for the second half-kick.
    pub fn post_force(&self, atoms: &mut Atoms) {
        atoms.f.par_iter_mut().with_min_len(CHUNK).zip(self.force.par_iter()).for_each(|(f, fc)| *f += *fc);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrate::{final_integrate, initial_integrate};

    #[test]
    fn a_contacting_atom_ends_the_step_on_the_surface() {
        // a free atom flying upward into a cylinder that moves down
        let shape = Shape::Cylinder { radius_a: 20.0 };
        let mut atoms = Atoms::new(vec![Vec2::new(3.0, 0.25)], 63.546);
        atoms.v[0] = Vec2::new(0.4, 2.0);
        atoms.f[0] = Vec2::new(0.1, -0.3); // some interatomic force, constant here
        let dt = 0.002;
        let mut contact = ForceContact::new(1);
        let tip_end = Vec2::new(0.0, -0.01);
        let load = contact.pre_kick(&shape, tip_end, &mut atoms, dt);
        initial_integrate(&mut atoms, dt);
        let c = tip_end + Vec2::new(0.0, 20.0);
        assert!(((atoms.x[0] - c).length() - 20.0).abs() < 1e-12, "ends on the surface");
        assert!(load.y > 0.0, "the atom pushes the indenter up");
        // the second half-kick sees the same contact force
        atoms.f[0] = Vec2::new(0.1, -0.3);
        contact.post_force(&mut atoms);
        final_integrate(&mut atoms, dt);
        assert!((atoms.f[0] + load - Vec2::new(0.1, -0.3)).length() < 1e-12);
    }

    #[test]
    fn force_based_contact_on_a_wedge_lands_the_atom_on_the_face() {
        let shape = Shape::Wedge { included_angle_deg: 120.0, tip_radius_a: 0.0 };
        let mut atoms = Atoms::new(vec![Vec2::new(4.0, 2.4)], 63.546); // 0.09 Å inside the right face
        atoms.v[0] = Vec2::new(-0.3, 0.5);
        let dt = 0.002;
        let mut contact = ForceContact::new(1);
        let load = contact.pre_kick(&shape, Vec2::ZERO, &mut atoms, dt);
        let n_r = Vec2::new(0.5, -(3f64.sqrt()) / 2.0);
        assert!(atoms.f[0].normalize().abs_diff_eq(n_r, 1e-12), "pushed along the face normal");
        initial_integrate(&mut atoms, dt);
        let p = atoms.x[0];
        assert!((p.y - p.x * 30f64.to_radians().tan()).abs() < 1e-12, "ends on the face");
        assert!(load.y > 0.0 && load.x < 0.0);
    }

    #[test]
    fn potential_contact_matches_lammps_fix_indent_for_n_3() {
        let shape = Shape::Cylinder { radius_a: 10.0 };
        let tip = Vec2::ZERO;
        let p = Vec2::new(1.0, 0.4); // centre (0, 10): r = √(1 + 92.16)
        let mut atoms = Atoms::new(vec![p], 63.546);
        let k = 10.0;
        let (on_indenter, e) = apply_potential(&shape, tip, &mut atoms, k, 3.0);
        let r = (p - Vec2::new(0.0, 10.0)).length();
        let d = 10.0 - r;
        let expect = (p - Vec2::new(0.0, 10.0)) / r * (k * d * d);
        assert!((atoms.f[0] - expect).length() < 1e-12);
        assert!((on_indenter + expect).length() < 1e-12);
        assert!((e - k * d * d * d / 3.0).abs() < 1e-14);
        // n = 2: force K d, energy K d²/2
        let mut atoms = Atoms::new(vec![p], 63.546);
        let (_, e2) = apply_potential(&shape, tip, &mut atoms, k, 2.0);
        assert!((atoms.f[0].length() - k * d).abs() < 1e-12 && (e2 - k * d * d / 2.0).abs() < 1e-14);
    }

    #[test]
    fn wedge_contact_pushes_along_the_face_normal() {
        let shape = Shape::Wedge { included_angle_deg: 120.0, tip_radius_a: 0.0 };
        let mut atoms = Atoms::new(vec![Vec2::new(2.0, 1.5), Vec2::new(-2.0, 1.5), Vec2::new(0.0, -1.0)], 63.546);
        let (on_indenter, _) = apply_potential(&shape, Vec2::ZERO, &mut atoms, 5.0, 2.0);
        let n_r = Vec2::new(0.5, -(3f64.sqrt()) / 2.0);
        assert!(atoms.f[0].normalize().abs_diff_eq(n_r, 1e-12));
        assert!((atoms.f[1].x + atoms.f[0].x).abs() < 1e-12, "symmetric");
        assert_eq!(atoms.f[2], Vec2::ZERO, "below the tip: no contact");
        assert!(on_indenter.x.abs() < 1e-12 && on_indenter.y > 0.0);
    }
}
