//! One step of a pure-MD indentation, in order: move the indenter (stages); force-based contact
//! forces for the step (if that law); velocity Verlet with the potential contact and the Langevin
//! forces after the force evaluation; velocity rescaling. Output is the caller's.

use crate::model::{ContactLaw, MdModel};
use nanoindent_core::{Shape, Vec2};
use nanoindent_md::contact::{ForceContact, apply_potential};
use nanoindent_md::system::AtomScope;
use nanoindent_md::thermostat::Thermostat;
use nanoindent_md::{Atoms, StepHooks};

/// The hooks of one indentation step.
pub struct IndentHooks<'a> {
    /// The continuum that drives the outer-zone atoms, with the fraction of its step at this MD
    /// step's middle (coupled models).
    pub drive: Option<(&'a crate::coupled::Coupling, f64)>,
    /// Indenter shape (none: no contact).
    pub shape: Option<Shape>,
    /// Tip position during this step (its end-of-step position), Å.
    pub tip: Vec2,
    /// Contact law.
    pub law: ContactLaw,
    /// State of the force-based contact.
    pub force_contact: &'a mut ForceContact,
    /// Thermostat.
    pub thermostat: Thermostat,
    /// Force on the indenter in this step, eV/Å.
    pub load: Vec2,
}

impl StepHooks for IndentHooks<'_> {
    fn pre_kick(&mut self, atoms: &mut Atoms, scope: &AtomScope, dt_ps: f64, step: u64) {
        if let Some((coupling, fraction)) = self.drive {
            coupling.drive(atoms, scope, fraction, dt_ps, step);
        }
        if let (ContactLaw::Force, Some(shape)) = (self.law, &self.shape) {
            self.load = self.force_contact.pre_kick_in(shape, self.tip, atoms, scope, dt_ps);
        } else {
            self.force_contact.log_known(Vec2::ZERO);
        }
    }

    fn post_force(&mut self, atoms: &mut Atoms, scope: &AtomScope, dt_ps: f64, step: u64) -> f64 {
        let mut energy = 0.0;
        match (self.law, &self.shape) {
            (_, None) => {}
            (ContactLaw::Force, Some(_)) => self.force_contact.post_force_in(atoms, scope),
            (ContactLaw::Potential { stiffness, exponent }, Some(shape)) => {
                let (load, e) = apply_potential(shape, self.tip, atoms, stiffness, exponent);
                self.load = load;
                energy = e;
            }
        }
        self.thermostat.post_force(atoms, dt_ps, step);
        energy
    }

    fn per_atom_vectors(&mut self) -> Vec<&mut Vec<Vec2>> {
        vec![self.force_contact.forces_mut()]
    }
}

/// True if the steps of `model` may be partial when several processes share its pair work
/// (`MdSystem::partial`): its hooks then act on each process's kept atoms alone. Not with the
/// repulsive-potential contact (its load and energy are sums over all atoms in every step) or
/// velocity rescaling (the temperature is one).
pub fn may_step_partially(model: &MdModel) -> bool {
    matches!(model.law, ContactLaw::Force) && !matches!(model.thermostat, Thermostat::Rescale { .. })
}

/// Advances the model by one step; returns (depth after the step in Å, force on the indenter in
/// eV/Å).
pub fn step(model: &mut MdModel, force_contact: &mut ForceContact) -> anyhow::Result<(f64, Vec2)> {
    step_with_indenter(model, force_contact, true)
}

/// One step of thermalisation: the indenter stays away and does not move, the continuum of a
/// coupled model runs; `hold` acts at the end of the step.
pub fn thermalise_step(model: &mut MdModel, hold: Thermostat) -> anyhow::Result<()> {
    let mut unused = ForceContact::new(0);
    let thermostat = std::mem::replace(&mut model.thermostat, hold);
    let result = step_with_indenter(model, &mut unused, false);
    model.thermostat = thermostat;
    result.map(|_| ())
}

fn step_with_indenter(
    model: &mut MdModel,
    force_contact: &mut ForceContact,
    indent: bool,
) -> anyhow::Result<(f64, Vec2)> {
    // coupled: a continuum step at the start of every `substeps` MD steps
    let mut fraction = 0.0;
    if let Some(c) = model.coupling.as_mut() {
        let k = model.sys.step % c.substeps as u64;
        if k == 0 {
            // (the continuum reads atoms of every process: their positions, and their
            // velocities at its first step)
            if c.reads_velocities() {
                model.sys.synchronize();
            } else {
                model.sys.synchronize_positions();
            }
            c.continuum_step(&model.sys.atoms, model.sys.scope());
        }
        fraction = (k as f64 + 0.5) / c.substeps as f64;
    }
    let depth = if indent { model.motion.advance(model.sys.dt_ps) } else { model.motion.depth_a };
    let tip = model.tip(depth);
    let mut hooks = IndentHooks {
        drive: model.coupling.as_deref().map(|c| (c, fraction)),
        shape: if indent { model.shape } else { None },
        tip,
        law: model.law,
        force_contact,
        thermostat: model.thermostat,
        load: Vec2::ZERO,
    };
    model.sys.step_with(&mut hooks)?;
    let load = hooks.load;
    model.thermostat.end_of_step(&mut model.sys.atoms, model.sys.step);
    Ok((depth, load))
}
