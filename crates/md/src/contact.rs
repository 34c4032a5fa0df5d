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
use crate::parallel::SharedMut;
use crate::system::AtomScope;
use nanoindent_core::comm::Comm;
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
    /// Keep the force on the indenter of every step until [`ForceContact::resolve_loads`] (set
    /// for a run of partial steps, in which one process does not know it).
    #[serde(skip)]
    pub log_loads: bool,
    /// The steps since the last [`ForceContact::resolve_loads`] (with `log_loads`).
    #[serde(skip)]
    log: Vec<StepLoad>,
    /// The contact forces of this process's own atoms in the partial steps of `log` (atom, eV/Å),
    /// step by step, each step's in atom order.
    #[serde(skip)]
    pending: Vec<(u32, Vec2)>,
}

/// The force on the indenter in one logged step.
#[derive(Clone, Copy, Debug)]
enum StepLoad {
    /// Known (a full step), eV/Å.
    Known(Vec2),
    /// A partial step in which this many of this process's own atoms touched.
    Own(u32),
}

/// The force on the indenter from the contact forces `contacts` (atom, force on it in eV/Å) of
/// one step, in atom order: summed chunk by chunk as [`ForceContact::pre_kick`] sums them, so
/// that the result is the same bits.
pub fn load_of(contacts: &[(u32, Vec2)]) -> Vec2 {
    let (mut total, mut part, mut chunk) = (Vec2::ZERO, Vec2::ZERO, None);
    for &(i, f) in contacts {
        let c = i as usize / CHUNK;
        if chunk != Some(c) {
            if chunk.is_some() {
                total += part;
            }
            chunk = Some(c);
            part = Vec2::ZERO;
        }
        part -= f;
    }
    // (the chunks without contact add zeros, which change no sum that starts from +0)
    if chunk.is_some() { total + part } else { total }
}

impl ForceContact {
    /// A contact model for `n` atoms.
    pub fn new(n: usize) -> Self {
        ForceContact { force: vec![Vec2::ZERO; n], ..Default::default() }
    }

    /// Before the first half-kick: replaces last step's contact forces in `atoms.f` by this step's,
    /// for the indenter tip at `tip_end` (its position at the end of the step). Returns the force
    /// on the indenter, eV/Å.
    pub fn pre_kick(&mut self, shape: &Shape, tip_end: Vec2, atoms: &mut Atoms, dt_ps: f64) -> Vec2 {
        self.pre_kick_in(shape, tip_end, atoms, &AtomScope::ALL, dt_ps)
    }

    /// As [`ForceContact::pre_kick`] for the atoms `scope` keeps. In a partial step (a scope
    /// that is not all atoms) the force on the indenter is not known to one process: it returns
    /// the part from its own atoms, and keeps their contact forces until
    /// [`ForceContact::resolve_loads`].
    pub fn pre_kick_in(
        &mut self,
        shape: &Shape,
        tip_end: Vec2,
        atoms: &mut Atoms,
        scope: &AtomScope,
        dt_ps: f64,
    ) -> Vec2 {
        self.force.resize(atoms.len(), Vec2::ZERO);
        let m = atoms.mass_amu;
        let accel = FORCE_OVER_MASS_TO_A_PER_PS2 / m;
        let to_force = 2.0 * m * MVV_TO_EV / (dt_ps * dt_ps);
        let partial = !scope.is_all();
        // one atom: its contact force for this step, put in `f`; the force on the indenter
        // from it (if it touches and is counted here)
        let touch = |i: usize, f: &mut Vec2, fc: &mut Vec2, x: Vec2, v: Vec2, fixed: bool| {
            // interatomic force alone: take off last step's contact force (most atoms had none:
            // subtracting +0 changes no bit, so that is skipped)
            if (fc.x.to_bits() | fc.y.to_bits()) != 0 {
                *f -= *fc;
                *fc = Vec2::ZERO;
            }
            if fixed {
                return None;
            }
            let predicted = x + v * dt_ps + *f * (0.5 * dt_ps * dt_ps * accel);
            if predicted.y < tip_end.y {
                return None;
            }
            let (d, normal) = shape.penetration(tip_end, predicted)?;
            *fc = normal * (to_force * d);
            *f += *fc;
            (!partial || scope.owns(i)).then_some(*fc)
        };
        // chunk by chunk, each chunk's atoms in order (the sum of the load is the same bits
        // however many atoms a process keeps)
        let parts: Vec<(Vec2, Vec<(u32, Vec2)>)> = match scope.kept_atoms_of(atoms.len()) {
            None => atoms
                .f
                .par_chunks_mut(CHUNK)
                .zip(self.force.par_chunks_mut(CHUNK))
                .zip(atoms.x.par_chunks(CHUNK))
                .zip(atoms.v.par_chunks(CHUNK))
                .zip(atoms.fixed.par_chunks(CHUNK))
                .enumerate()
                .map(|(c, ((((f, fc), x), v), fixed))| {
                    let mut on_indenter = Vec2::ZERO;
                    for (k, ((((f, fc), x), v), &fixed)) in f.iter_mut().zip(fc).zip(x).zip(v).zip(fixed).enumerate() {
                        if let Some(fc) = touch(c * CHUNK + k, f, fc, *x, *v, fixed) {
                            on_indenter -= fc;
                        }
                    }
                    (on_indenter, Vec::new())
                })
                .collect(),
            Some(kept) => {
                let (fs, fcs) = (SharedMut::new(&mut atoms.f), SharedMut::new(&mut self.force));
                let (x, v, fixed) = (&atoms.x, &atoms.v, &atoms.fixed);
                (0..atoms.x.len().div_ceil(CHUNK))
                    .into_par_iter()
                    .map(|c| {
                        let (a, b) = (
                            kept.partition_point(|&i| (i as usize) < c * CHUNK),
                            kept.partition_point(|&i| (i as usize) < (c + 1) * CHUNK),
                        );
                        let (mut on_indenter, mut own) = (Vec2::ZERO, Vec::new());
                        for &i in &kept[a..b] {
                            let i = i as usize;
                            // SAFETY: the kept atoms are distinct and each chunk's are its own.
                            let (f, fc) = unsafe { (fs.get(i), fcs.get(i)) };
                            if let Some(fc) = touch(i, f, fc, x[i], v[i], fixed[i]) {
                                on_indenter -= fc;
                                own.push((i as u32, fc));
                            }
                        }
                        (on_indenter, own)
                    })
                    .collect()
            }
        };
        if partial {
            let start = self.pending.len();
            for (_, own) in &parts {
                self.pending.extend_from_slice(own);
            }
            self.log.push(StepLoad::Own((self.pending.len() - start) as u32));
        }
        let load = parts.into_iter().fold(Vec2::ZERO, |a, (b, _)| a + b);
        if !partial {
            self.log_known(load);
        }
        load
    }

    /// With `log_loads`: keeps `load` (eV/Å) as the force on the indenter of a step with no
    /// partial contact sum (a full step, or one without contact).
    pub fn log_known(&mut self, load: Vec2) {
        if self.log_loads {
            self.log.push(StepLoad::Known(load));
        }
    }

    /// After the force evaluation: adds this step's contact forces again, for the second half-kick.
    pub fn post_force(&self, atoms: &mut Atoms) {
        self.post_force_in(atoms, &AtomScope::ALL);
    }

    /// As [`ForceContact::post_force`] for the atoms `scope` keeps.
    pub fn post_force_in(&self, atoms: &mut Atoms, scope: &AtomScope) {
        let Some(kept) = scope.kept_atoms_of(atoms.len().min(self.force.len())) else {
            atoms.f.par_iter_mut().with_min_len(CHUNK).zip(self.force.par_iter()).for_each(|(f, fc)| *f += *fc);
            return;
        };
        let (fs, fc) = (SharedMut::new(&mut atoms.f), &self.force);
        kept.par_iter().with_min_len(CHUNK).for_each(|&i| {
            let i = i as usize;
            // SAFETY: the kept atoms are distinct, each written by one thread.
            unsafe { *fs.get(i) += fc[i] };
        });
    }

    /// The forces on the indenter of the steps logged since the last call (see `log_loads`), step
    /// by step, those of partial steps the same bits as full steps give: every process hands the
    /// others its own atoms' contact forces of those steps. Every process must call it at the
    /// same step.
    pub fn resolve_loads(&mut self, comm: &dyn Comm) -> Vec<Vec2> {
        let (size, steps) = (comm.size(), self.log.len());
        let mut counts = vec![0.0; steps * size];
        let local: Vec<f64> =
            self.log.iter().map(|l| if let StepLoad::Own(c) = *l { f64::from(c) } else { 0.0 }).collect();
        comm.all_gather(&local, &vec![steps; size], &mut counts);
        let per_rank: Vec<usize> = counts.chunks(steps.max(1)).map(|c| c.iter().map(|&n| n as usize).sum()).collect();
        let local: Vec<f64> = self.pending.iter().flat_map(|&(i, f)| [f64::from(i), f.x, f.y]).collect();
        let lengths: Vec<usize> = per_rank.iter().map(|n| 3 * n).collect();
        let mut all = vec![0.0; lengths.iter().sum()];
        comm.all_gather(&local, &lengths, &mut all);
        // where each rank's contacts of the next step start
        let mut at: Vec<usize> = lengths.iter().scan(0, |acc, &n| Some(std::mem::replace(acc, *acc + n))).collect();
        let mut loads = Vec::with_capacity(steps);
        let mut step_contacts = Vec::new();
        for j in 0..steps {
            step_contacts.clear();
            for r in 0..size {
                let n = counts[r * steps + j] as usize;
                for c in all[at[r]..at[r] + 3 * n].chunks_exact(3) {
                    step_contacts.push((c[0] as u32, Vec2::new(c[1], c[2])));
                }
                at[r] += 3 * n;
            }
            step_contacts.sort_unstable_by_key(|c| c.0);
            loads.push(match self.log[j] {
                StepLoad::Known(l) => l,
                StepLoad::Own(_) => load_of(&step_contacts),
            });
        }
        self.log.clear();
        self.pending.clear();
        loads
    }

    /// The contact force on every atom in the current step (eV/Å), kept between steps.
    pub fn forces_mut(&mut self) -> &mut Vec<Vec2> {
        &mut self.force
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

    /// A 120 × 60 block of atoms (more than three chunks) with a cylinder pressed 4 Å into its top.
    fn pressed_block() -> (Atoms, Shape, Vec2) {
        let lat = nanoindent_core::TriangularLattice::new(2.556);
        // (shuffled, so that the atoms under the tip fall into several chunks)
        let block = lat.block(120, 60);
        let n = block.len();
        let mut atoms = Atoms::new((0..n).map(|k| block[(k * 7919) % n]).collect(), 63.546);
        let top = atoms.x.iter().map(|x| x.y).fold(f64::MIN, f64::max);
        for (k, v) in atoms.v.iter_mut().enumerate() {
            *v = Vec2::new((k as f64 * 0.37).sin(), (k as f64 * 0.73).cos()) * 3.0;
        }
        (atoms, Shape::Cylinder { radius_a: 36.0 }, Vec2::new(150.3, top - 4.0))
    }

    #[test]
    fn the_load_from_the_contacts_alone_is_the_bits_of_the_full_sum() {
        let (mut atoms, shape, tip) = pressed_block();
        let mut contact = ForceContact::new(atoms.len());
        let load = contact.pre_kick(&shape, tip, &mut atoms, 0.002);
        let contacts: Vec<(u32, Vec2)> =
            contact.force.iter().enumerate().filter(|(_, f)| **f != Vec2::ZERO).map(|(i, f)| (i as u32, *f)).collect();
        assert!(
            contacts.len() > 10
                && contacts.first().unwrap().0 as usize / CHUNK != contacts.last().unwrap().0 as usize / CHUNK,
            "contacts in several chunks"
        );
        assert_eq!(load_of(&contacts).to_array().map(f64::to_bits), load.to_array().map(f64::to_bits));
        assert_eq!(load_of(&[]), Vec2::ZERO);
    }

    #[test]
    fn partial_steps_resolve_the_loads_of_full_ones() {
        // two processes played by threads, owning alternate blocks of 500 atoms and keeping all;
        // three steps with the tip going deeper
        use nanoindent_core::comm::{Comm, ThreadGroup};
        let (atoms0, shape, tip) = pressed_block();
        let tips = [tip, tip - Vec2::new(0.0, 0.3), tip - Vec2::new(0.1, 0.6)];
        let full: Vec<Vec2> = {
            let (mut atoms, mut contact) = (atoms0.clone(), ForceContact::new(atoms0.len()));
            tips.iter().map(|&t| contact.pre_kick(&shape, t, &mut atoms, 0.002)).collect()
        };
        let resolved: Vec<Vec<Vec2>> = std::thread::scope(|s| {
            let handles: Vec<_> = ThreadGroup::new(2)
                .into_iter()
                .map(|c| {
                    let atoms0 = &atoms0;
                    s.spawn(move || {
                        let n = atoms0.len();
                        let own = (0..n).map(|i| (i / 500) % 2 == c.rank()).collect();
                        let scope = AtomScope::from_masks(vec![true; n], own);
                        let (mut atoms, mut contact) = (atoms0.clone(), ForceContact::new(n));
                        contact.log_loads = true;
                        for &t in &tips {
                            contact.pre_kick_in(&shape, t, &mut atoms, &scope, 0.002);
                        }
                        contact.resolve_loads(&c)
                    })
                })
                .collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        });
        for r in resolved {
            assert_eq!(r.len(), 3);
            for (a, b) in r.iter().zip(&full) {
                assert_eq!(a.to_array().map(f64::to_bits), b.to_array().map(f64::to_bits));
            }
        }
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
