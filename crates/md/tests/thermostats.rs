//! The rescale and Langevin thermostats hold their target temperature on average within 2 %.

mod common;
use nanoindent_core::Vec2;
use nanoindent_md::cauchy_born::lattice_properties;
use nanoindent_md::integrate::temperature;
use nanoindent_md::system::AtomScope;
use nanoindent_md::thermostat::Thermostat;
use nanoindent_md::velocity::create_velocities;
use nanoindent_md::{Atoms, Eam, MdSystem, SimBox, StepHooks};

struct Hooks(Thermostat);

impl StepHooks for Hooks {
    fn post_force(&mut self, atoms: &mut Atoms, _scope: &AtomScope, dt_ps: f64, step: u64) -> f64 {
        self.0.post_force(atoms, dt_ps, step);
        0.0
    }
}

/// Mean temperature over the second half of a run of `steps` that starts at 0 K.
fn mean_temperature(thermostat: Thermostat, steps: u64) -> f64 {
    let eam = Eam::load("builtin:Cu-zjw04").unwrap();
    let lat = lattice_properties(&eam).lattice();
    let bx = SimBox::new(Vec2::ZERO, Vec2::new(24.0 * lat.r0_a, 24.0 * lat.row_spacing()), [true, true]);
    let mut atoms = Atoms::new(lat.block(24, 24), eam.mass_amu);
    for k in 0..24 {
        atoms.fixed[k] = true; // a fixed row, as in a workpiece
    }
    create_velocities(&mut atoms, 100.0, 9); // start away from the target
    let mut sys = MdSystem::new(atoms, bx, eam, 1.0, 0.002).unwrap();
    let mut hooks = Hooks(thermostat);
    let (mut sum, mut n) = (0.0, 0);
    for s in 0..steps {
        sys.step_with(&mut hooks).unwrap();
        thermostat.end_of_step(&mut sys.atoms, sys.step);
        if s >= steps / 2 {
            sum += temperature(&sys.atoms);
            n += 1;
        }
    }
    sum / n as f64
}

#[test]
fn rescale_holds_the_target_temperature() {
    let t = mean_temperature(Thermostat::Rescale { target_k: 300.0, every: 10, window_k: 0.0, fraction: 1.0 }, 10_000);
    eprintln!("rescale: mean T = {t:.1} K");
    assert!((t - 300.0).abs() < 0.02 * 300.0, "{t}");
}

#[test]
fn langevin_holds_the_target_temperature() {
    let t = mean_temperature(Thermostat::Langevin { target_k: 300.0, damping_ps: 0.1, seed: 4 }, 10_000);
    eprintln!("langevin: mean T = {t:.1} K");
    assert!((t - 300.0).abs() < 0.02 * 300.0, "{t}");
}
