//! An MD system: atoms in a box with a force field and a neighbour list, advanced by velocity
//! Verlet. One step, in order: half-kick and drift; rebuild the list if an atom moved more than
//! half the skin; forces; post-force hook (contact, coupling); half-kick.

use crate::atoms::Atoms;
use crate::eam::Eam;
use crate::forces::{EamForces, ForceOptions};
use crate::integrate::{final_integrate, initial_integrate_tracking};
use crate::neighbor::{NeighborError, NeighborList};
use crate::simbox::SimBox;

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
        };
        s.nlist.build(&mut s.atoms.x, &s.bx)?;
        s.compute_forces();
        Ok(s)
    }

    /// Re-evaluates forces for the current positions (rebuilding the list if needed).
    pub fn compute_forces(&mut self) {
        self.potential_energy = self.forces.compute(&mut self.atoms, &self.nlist, self.options);
    }

    /// Rebuilds the neighbour list if any atom moved more than half the skin.
    pub fn update_neighbors(&mut self) -> Result<bool, NeighborError> {
        if self.nlist.needs_rebuild(&self.atoms.x) {
            self.nlist.build(&mut self.atoms.x, &self.bx)?;
            return Ok(true);
        }
        Ok(false)
    }

    /// One velocity-Verlet step with hooks: `hooks.pre_kick` before the first half-kick (the
    /// forces of the current positions are in `atoms.f`), `hooks.post_force` after the force
    /// evaluation at the new positions.
    pub fn step_with(&mut self, hooks: &mut impl StepHooks) -> Result<(), NeighborError> {
        hooks.pre_kick(&mut self.atoms, self.dt_ps, self.step);
        let max_sq = initial_integrate_tracking(&mut self.atoms, self.dt_ps, self.nlist.positions_at_build());
        if self.nlist.positions_at_build().len() != self.atoms.len() || self.nlist.exceeds_half_skin(max_sq) {
            self.nlist.build(&mut self.atoms.x, &self.bx)?;
        }
        self.compute_forces();
        self.potential_energy += hooks.post_force(&mut self.atoms, self.dt_ps, self.step + 1);
        final_integrate(&mut self.atoms, self.dt_ps);
        self.step += 1;
        Ok(())
    }

    /// One plain NVE step.
    pub fn step(&mut self) -> Result<(), NeighborError> {
        self.step_with(&mut NoHooks)
    }
}

/// What a caller adds to a velocity-Verlet step (contact, thermostats, coupling).
pub trait StepHooks {
    /// Before the first half-kick of the step that starts at step number `step`; `atoms.f` holds
    /// the forces of the current positions and may be changed for this half-kick.
    fn pre_kick(&mut self, _atoms: &mut Atoms, _dt_ps: f64, _step: u64) {}
    /// After the interatomic forces at the new positions (step number `step`) are computed;
    /// may add forces. Returns potential energy it adds (eV).
    fn post_force(&mut self, _atoms: &mut Atoms, _dt_ps: f64, _step: u64) -> f64 {
        0.0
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
