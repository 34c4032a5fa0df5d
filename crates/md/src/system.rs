//! An MD system: atoms in a box with a force field and a neighbour list, advanced by velocity
//! Verlet. One step, in order: half-kick and drift; rebuild the list if an atom moved more than
//! half the skin; forces; post-force hook (contact, coupling); half-kick.
//!
//! With several processes a step can be partial ([`MdSystem::partial`]): each process then
//! integrates only the atoms of its own stripes and of the two stripes next to them (its ghost
//! atoms, whose forces their owners hand it), and [`MdSystem::synchronize`] brings every atom up
//! to date when something needs them all.

use crate::atoms::Atoms;
use crate::decompose::{Exchange, ExchangeBuffers, Part};
use crate::eam::Eam;
use crate::forces::{EamForces, ForceOptions};
use crate::integrate::{final_integrate_kept, initial_integrate_kept};
use crate::neighbor::{NeighborError, NeighborList};
use crate::simbox::SimBox;
use nanoindent_core::Vec2;

/// Atoms, box, EAM force field and neighbour list, with the time step.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct MdSystem {
    /// The atoms.
    pub atoms: Atoms,
    /// The box.
    pub bx: SimBox,
    /// The force field.
    pub forces: EamForces,
    /// The neighbour list.
    pub nlist: NeighborList,
    /// Time step, ps.
    pub dt_ps: f64,
    /// What force evaluations fill in.
    pub options: ForceOptions,
    /// Potential energy after the last force evaluation, eV.
    pub potential_energy: f64,
    /// Steps taken.
    pub step: u64,
    /// With several processes sharing the pair work: take partial steps, in which this process
    /// integrates only the atoms of [`MdSystem::scope`] (its own stripes and the stripes before
    /// and after them) and receives from the others the forces of those ghost atoms alone. The
    /// other atoms go stale until [`MdSystem::synchronize`]; the kept atoms are bitwise those of
    /// a full step. The hooks must then act on the kept atoms only and count the own ones in sums.
    #[serde(skip)]
    pub partial: bool,
    /// The atoms this process keeps up to date in partial steps.
    #[serde(skip)]
    scope: AtomScope,
    /// Positions of atoms outside the scope are stale.
    #[serde(skip)]
    stale_positions: bool,
    /// Velocities of atoms outside the scope are stale.
    #[serde(skip)]
    stale_velocities: bool,
    /// Forces (and hook vectors) of atoms outside the scope are stale.
    #[serde(skip)]
    stale_forces: bool,
    #[serde(skip)]
    buffers: ExchangeBuffers,
}

/// What [`MdSystem::exchange_own_atoms`] hands round.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Handed {
    /// Positions.
    Positions,
    /// Positions and velocities.
    Motion,
    /// Positions, velocities, forces and the hooks' per-atom vectors.
    All,
}

/// The atoms one process keeps up to date in partial steps (empty masks: every atom, and each
/// is its own).
#[derive(Clone, Debug, Default)]
pub struct AtomScope {
    /// Per atom: integrated by this process (its own stripes and the two next to them).
    kept: Vec<bool>,
    /// Per atom: one of this process's own atoms (every atom is the own atom of one process).
    own: Vec<bool>,
    /// The kept atoms, in increasing index.
    kept_list: Vec<u32>,
    /// The list build and atom count the masks were made for.
    made_for: (u64, usize),
}

impl AtomScope {
    /// Every atom, each its own (one process, or full steps).
    pub const ALL: AtomScope = AtomScope { kept: Vec::new(), own: Vec::new(), kept_list: Vec::new(), made_for: (0, 0) };

    /// A scope from per-atom masks of the kept and the own atoms (every own atom must be kept).
    pub fn from_masks(kept: Vec<bool>, own: Vec<bool>) -> AtomScope {
        assert!(kept.len() == own.len() && own.iter().zip(&kept).all(|(&o, &k)| k || !o), "own atoms are kept");
        let kept_list = listed(&kept);
        AtomScope { kept, own, kept_list, made_for: (u64::MAX, 0) }
    }

    /// True if every atom is kept and owned.
    pub fn is_all(&self) -> bool {
        self.kept.is_empty()
    }

    /// True if atom `i` is kept up to date by this process.
    #[inline]
    pub fn keeps(&self, i: usize) -> bool {
        self.kept.is_empty() || self.kept[i]
    }

    /// True if atom `i` is one of this process's own atoms.
    #[inline]
    pub fn owns(&self, i: usize) -> bool {
        self.own.is_empty() || self.own[i]
    }

    /// The kept atoms in increasing index (none: all).
    pub fn kept_atoms(&self) -> Option<&[u32]> {
        (!self.is_all()).then_some(&self.kept_list[..])
    }

    /// [`AtomScope::kept_atoms`] for a system of `n` atoms: distinct indices below `n`, which
    /// loops that write the kept atoms from several threads rely on (panics if the scope was
    /// made for more atoms).
    pub fn kept_atoms_of(&self, n: usize) -> Option<&[u32]> {
        let kept = self.kept_atoms()?;
        assert!(kept.last().is_none_or(|&i| (i as usize) < n), "a scope of more atoms than {n}");
        Some(kept)
    }
}

/// The indices of the true entries of `mask`, in increasing order.
fn listed(mask: &[bool]) -> Vec<u32> {
    (0..mask.len() as u32).filter(|&i| mask[i as usize]).collect()
}

impl MdSystem {
    /// A system ready to step: builds the list and evaluates the initial forces.
    pub fn new(atoms: Atoms, bx: SimBox, eam: Eam, skin_a: f64, dt_ps: f64) -> Result<Self, NeighborError> {
        let nlist = NeighborList::new(eam.cutoff_a, skin_a);
        let mut s = MdSystem {
            atoms,
            bx,
            forces: EamForces::new(eam),
            nlist,
            dt_ps,
            options: ForceOptions::default(),
            potential_energy: 0.0,
            step: 0,
            partial: false,
            scope: AtomScope::default(),
            stale_positions: false,
            stale_velocities: false,
            stale_forces: false,
            buffers: ExchangeBuffers::default(),
        };
        s.nlist.build(&mut s.atoms.x, &s.bx)?;
        s.compute_forces();
        Ok(s)
    }

    /// Re-evaluates forces for the current positions (rebuilding the list if needed).
    pub fn compute_forces(&mut self) {
        self.assert_synchronized();
        self.potential_energy = self.forces.compute(&mut self.atoms, &self.nlist, self.options);
    }

    /// Rebuilds the neighbour list if any atom moved more than half the skin.
    pub fn update_neighbors(&mut self) -> Result<bool, NeighborError> {
        self.assert_synchronized();
        if self.nlist.needs_rebuild(&self.atoms.x) {
            self.nlist.build(&mut self.atoms.x, &self.bx)?;
            return Ok(true);
        }
        Ok(false)
    }

    /// One velocity-Verlet step with hooks: `hooks.pre_kick` before the first half-kick (the
    /// forces of the current positions are in `atoms.f`), `hooks.post_force` after the force
    /// evaluation at the new positions.
    ///
    /// With [`MdSystem::partial`] and several processes the step is partial (see there); the
    /// hooks get the scope of the kept atoms.
    pub fn step_with(&mut self, hooks: &mut impl StepHooks) -> Result<(), NeighborError> {
        // (a share exists only with several processes)
        let partial = self.partial && self.forces.share().is_some();
        if !partial {
            self.assert_synchronized();
        } else {
            self.refresh_scope();
        }
        let scope = if partial { std::mem::take(&mut self.scope) } else { AtomScope::ALL };
        hooks.pre_kick(&mut self.atoms, &scope, self.dt_ps, self.step);
        let max_sq = initial_integrate_kept(&mut self.atoms, self.dt_ps, self.nlist.positions_at_build(), &scope);
        let exceeds = self.nlist.exceeds_half_skin(max_sq);
        let new_count = self.nlist.positions_at_build().len() != self.atoms.len();
        self.forces.boundary_forces_only = partial;
        // in a partial step each process has looked at its own and ghost atoms only: whether
        // any has moved far goes round with the densities
        let energy = if partial && !new_count {
            self.forces.compute_unless_moved_far(&mut self.atoms, &self.nlist, self.options, exceeds)
        } else {
            None
        };
        self.potential_energy = match energy {
            Some(e) => e,
            None => {
                if partial || exceeds || new_count {
                    if partial {
                        // the list is made from every atom: all of them up to date first (the
                        // atoms' owners and ghosts change with the list); the processes share
                        // the search for its pairs
                        self.exchange_own_atoms(Handed::All, &mut hooks.per_atom_vectors());
                    }
                    match self.forces.comm.as_deref().filter(|_| partial) {
                        Some(comm) => self.nlist.build_shared(&mut self.atoms.x, &self.bx, comm)?,
                        None => self.nlist.build(&mut self.atoms.x, &self.bx)?,
                    }
                }
                self.forces.compute(&mut self.atoms, &self.nlist, self.options)
            }
        };
        self.forces.boundary_forces_only = false;
        let scope = if partial {
            // (the same masks unless the list was rebuilt in this step)
            self.scope = scope;
            self.refresh_scope();
            std::mem::take(&mut self.scope)
        } else {
            scope
        };
        self.potential_energy += hooks.post_force(&mut self.atoms, &scope, self.dt_ps, self.step + 1);
        final_integrate_kept(&mut self.atoms, self.dt_ps, &scope);
        if partial {
            self.scope = scope;
            self.stale_positions = true;
            self.stale_velocities = true;
            self.stale_forces = true;
        }
        self.step += 1;
        Ok(())
    }

    /// The atoms this process keeps up to date in partial steps ([`AtomScope::ALL`] if it takes
    /// full ones).
    pub fn scope(&self) -> &AtomScope {
        static ALL: AtomScope = AtomScope::ALL;
        if self.stale_positions || self.partial { &self.scope } else { &ALL }
    }

    /// After partial steps: every atom's position and velocity up to date on this process again
    /// (each process hands its own atoms' to all). Forces of atoms outside the scope stay stale;
    /// [`MdSystem::synchronize_all`] brings them too.
    pub fn synchronize(&mut self) {
        if self.stale_positions || self.stale_velocities {
            self.exchange_own_atoms(Handed::Motion, &mut []);
        }
    }

    /// As [`MdSystem::synchronize`] for the positions alone (half the numbers), for readers of
    /// positions only; the velocities of atoms outside the scope stay stale.
    pub fn synchronize_positions(&mut self) {
        if self.stale_positions {
            self.exchange_own_atoms(Handed::Positions, &mut []);
        }
    }

    /// As [`MdSystem::synchronize`], with the forces and the per-atom vectors `extra` (such as
    /// the contact forces kept between steps): after it every atom is as a full step leaves it,
    /// and full steps may follow.
    pub fn synchronize_all(&mut self, extra: &mut [&mut Vec<Vec2>]) {
        if self.stale_positions || self.stale_velocities || self.stale_forces {
            self.exchange_own_atoms(Handed::All, extra);
        }
    }

    /// Hands this process's own atoms' positions (and velocities, and their forces and `extra`
    /// vectors, as `what` says) to all processes, and takes theirs.
    fn exchange_own_atoms(&mut self, what: Handed, extra: &mut [&mut Vec<Vec2>]) {
        let (Some(comm), Some(share)) = (self.forces.comm.as_deref(), self.forces.share()) else {
            return;
        };
        let (velocities, forces) = (what != Handed::Positions, what == Handed::All);
        let width = match what {
            Handed::Positions => 2,
            Handed::Motion => 4,
            Handed::All => 6 + 2 * extra.len(),
        };
        let atoms = &mut self.atoms;
        let (x, v, f) = (
            nanoindent_core::parallel::SharedMut::new(&mut atoms.x),
            nanoindent_core::parallel::SharedMut::new(&mut atoms.v),
            nanoindent_core::parallel::SharedMut::new(&mut atoms.f),
        );
        let extra: Vec<_> = extra.iter_mut().map(|e| nanoindent_core::parallel::SharedMut::new(&mut e[..])).collect();
        Exchange { comm, share, nl: &self.nlist }.run(
            (width, Part::All),
            // SAFETY (both closures): serial, and each atom is packed or unpacked once.
            |i, out| unsafe {
                let xi = *x.get(i);
                out[..2].copy_from_slice(&[xi.x, xi.y]);
                if velocities {
                    let vi = *v.get(i);
                    out[2..4].copy_from_slice(&[vi.x, vi.y]);
                }
                if forces {
                    let fi = *f.get(i);
                    out[4..6].copy_from_slice(&[fi.x, fi.y]);
                    for (k, e) in extra.iter().enumerate() {
                        let ei = *e.get(i);
                        out[6 + 2 * k..8 + 2 * k].copy_from_slice(&[ei.x, ei.y]);
                    }
                }
            },
            |i, w| unsafe {
                *x.get(i) = Vec2::new(w[0], w[1]);
                if velocities {
                    *v.get(i) = Vec2::new(w[2], w[3]);
                }
                if forces {
                    *f.get(i) = Vec2::new(w[4], w[5]);
                    for (k, e) in extra.iter().enumerate() {
                        *e.get(i) = Vec2::new(w[6 + 2 * k], w[7 + 2 * k]);
                    }
                }
            },
            (None, 0),
            &mut self.buffers,
        );
        self.stale_positions = false;
        if velocities {
            self.stale_velocities = false;
        }
        if forces {
            self.stale_forces = false;
        }
    }

    /// Makes the masks of the kept and own atoms for the present share, if they are not.
    fn refresh_scope(&mut self) {
        let (nl, n) = (&self.nlist, self.atoms.len());
        let Some(share) = self.forces.share() else {
            self.scope = AtomScope::default();
            return;
        };
        if self.scope.made_for == (share.builds, n) && self.scope.kept.len() == n {
            return;
        }
        let (mut kept, mut own) = (vec![false; n], vec![false; n]);
        let mine = share.stripes_of(share.rank);
        let (o, atoms) = (nl.stripe_offsets(), nl.stripe_atoms());
        for s in 0..nl.stripe_count() {
            let (k, w) = (share.reads(s), mine.contains(&s));
            for &i in &atoms[o[s] as usize..o[s + 1] as usize] {
                kept[i as usize] = k;
                own[i as usize] = w;
            }
        }
        let kept_list = listed(&kept);
        self.scope = AtomScope { kept, own, kept_list, made_for: (share.builds, n) };
    }

    /// Panics if atoms are stale after partial steps (a full step or a force evaluation would use
    /// them).
    fn assert_synchronized(&self) {
        assert!(
            !self.stale_positions && !self.stale_velocities && !self.stale_forces,
            "atoms are stale after partial steps: synchronize_all first"
        );
    }

    /// One plain NVE step.
    pub fn step(&mut self) -> Result<(), NeighborError> {
        self.step_with(&mut NoHooks)
    }
}

/// What a caller adds to a velocity-Verlet step (contact, thermostats, coupling).
pub trait StepHooks {
    /// Before the first half-kick of the step that starts at step number `step`; `atoms.f` holds
    /// the forces of the current positions and may be changed for this half-kick. In a partial
    /// step only the atoms `scope` keeps count.
    fn pre_kick(&mut self, _atoms: &mut Atoms, _scope: &AtomScope, _dt_ps: f64, _step: u64) {}
    /// After the interatomic forces at the new positions (step number `step`) are computed;
    /// may add forces. Returns potential energy it adds (eV).
    fn post_force(&mut self, _atoms: &mut Atoms, _scope: &AtomScope, _dt_ps: f64, _step: u64) -> f64 {
        0.0
    }
    /// Per-atom vectors the hooks keep between steps (one entry per atom), which a partial step
    /// hands round with the atoms when their owners change.
    fn per_atom_vectors(&mut self) -> Vec<&mut Vec<Vec2>> {
        Vec::new()
    }
}

/// No hooks: plain NVE.
pub struct NoHooks;

impl StepHooks for NoHooks {}

impl MdSystem {
    /// Total energy, eV: potential (with hook energies of the last step) plus kinetic.
    pub fn total_energy(&self) -> f64 {
        self.potential_energy + crate::integrate::kinetic_energy(&self.atoms)
    }
}
