//! Several processes sharing the pair work (played by threads through `ThreadGroup`) give the same
//! bits as one: forces, energies, virials and whole trajectories across neighbour-list rebuilds.

use nanoindent_core::Vec2;
use nanoindent_core::comm::{Comm, ThreadGroup};
use nanoindent_md::cauchy_born::lattice_properties;
use nanoindent_md::system::AtomScope;
use nanoindent_md::velocity::create_velocities;
use nanoindent_md::{Atoms, Eam, ForceOptions, MdSystem, SimBox, StepHooks};
use std::sync::Arc;

/// A hot crystal of 30 × 48 atoms, periodic in x and, if asked, in y (else a slab with free faces).
fn system(periodic_y: bool) -> MdSystem {
    let eam = Eam::load("builtin:Cu-zjw04").unwrap();
    let lat = lattice_properties(&eam).lattice();
    let (nx, ny) = (30, 48);
    let bx =
        SimBox::new(Vec2::ZERO, Vec2::new(nx as f64 * lat.r0_a, ny as f64 * lat.row_spacing()), [true, periodic_y]);
    let mut atoms = Atoms::new(lat.block(nx, ny), eam.mass_amu);
    create_velocities(&mut atoms, 900.0, 5);
    MdSystem::new(atoms, bx, eam, 0.6, 0.002).unwrap()
}

/// What a run leaves: positions, velocities, forces, per-atom energies and virials, total
/// energy, how many list builds it crossed, and the total energy of its last step (forces only:
/// the processes exchange the densities of their boundary stripes only).
type State = (Vec<Vec2>, Vec<Vec2>, Vec<Vec2>, Vec<f64>, Vec<[f64; 3]>, f64, u64, f64);

fn run(mut sys: MdSystem, comm: Option<Arc<dyn Comm>>, steps: usize) -> State {
    sys.forces.comm = comm;
    for _ in 0..steps {
        sys.step().unwrap();
    }
    let last_step_energy = sys.potential_energy;
    sys.options = ForceOptions { per_atom_energy: true, per_atom_virial: true };
    sys.compute_forces();
    let a = &sys.atoms;
    let w = a.virial.iter().map(|w| [w.xx, w.yy, w.xy]).collect();
    (
        a.x.clone(),
        a.v.clone(),
        a.f.clone(),
        a.energy.clone(),
        w,
        sys.potential_energy,
        sys.nlist.builds,
        last_step_energy,
    )
}

/// `run` on `size` processes played by threads, each with its own copy of the system: every
/// process's result.
fn on_processes(size: usize, periodic_y: bool, steps: usize) -> Vec<State> {
    std::thread::scope(|s| {
        let handles: Vec<_> = ThreadGroup::new(size)
            .into_iter()
            .map(|c| s.spawn(move || run(system(periodic_y), Some(Arc::new(c) as Arc<dyn Comm>), steps)))
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    })
}

#[test]
fn two_and_three_processes_give_the_bits_of_one() {
    for periodic_y in [false, true] {
        let serial = run(system(periodic_y), None, 250);
        assert!(serial.6 > 1, "the test must cross neighbour-list rebuilds");
        for size in [2, 3] {
            let results = on_processes(size, periodic_y, 250);
            for (rank, r) in results.iter().enumerate() {
                let what = format!("periodic_y {periodic_y}, {size} processes, rank {rank}");
                assert_eq!(r.5.to_bits(), serial.5.to_bits(), "{what}: energy");
                assert_eq!(r.7.to_bits(), serial.7.to_bits(), "{what}: energy of a step without per-atom energies");
                assert!(r.0 == serial.0 && r.1 == serial.1, "{what}: trajectory");
                assert!(r.2 == serial.2 && r.3 == serial.3 && r.4 == serial.4, "{what}: forces, energies or virials");
            }
        }
    }
}

#[test]
fn a_share_without_atoms_still_takes_part() {
    // more processes than stripes with atoms: the extra ones own nothing and still exchange
    let serial = run(system(false), None, 20);
    let results = on_processes(40, false, 20);
    for r in &results {
        assert!(r.0 == serial.0 && r.2 == serial.2 && r.5.to_bits() == serial.5.to_bits());
    }
}

/// A contact-like hook: before the first half-kick each kept atom gets a force that depends on
/// its position and the step, kept per atom for the second half-kick (as the force-based contact
/// keeps its forces).
struct Push {
    force: Vec<Vec2>,
    top: f64,
}

impl Push {
    fn field(&self, x: Vec2, step: u64) -> Vec2 {
        // a weak field everywhere (so that atoms which change owner carry theirs) and a push
        // from the top
        let weak = Vec2::new((0.1 * x.x + 0.01 * step as f64).sin(), (0.13 * x.y).cos()) * 0.02;
        let depth = x.y - (self.top - 6.0 - 0.01 * step as f64);
        if depth > 0.0 { weak + Vec2::new(0.0, -0.4 * depth) } else { weak }
    }
}

impl StepHooks for Push {
    fn pre_kick(&mut self, atoms: &mut Atoms, scope: &AtomScope, _dt_ps: f64, step: u64) {
        self.force.resize(atoms.len(), Vec2::ZERO);
        for i in (0..atoms.len()).filter(|&i| scope.keeps(i)) {
            atoms.f[i] -= self.force[i];
            self.force[i] = self.field(atoms.x[i], step);
            atoms.f[i] += self.force[i];
        }
    }
    fn post_force(&mut self, atoms: &mut Atoms, scope: &AtomScope, _dt_ps: f64, _step: u64) -> f64 {
        for i in (0..atoms.len()).filter(|&i| scope.keeps(i)) {
            atoms.f[i] += self.force[i];
        }
        0.0
    }
    fn per_atom_vectors(&mut self) -> Vec<&mut Vec<Vec2>> {
        vec![&mut self.force]
    }
}

/// Positions every seventh step and velocities every eleventh (after bringing all atoms' up to
/// date), then positions, velocities, forces, the pushes and the energy at the end, with partial
/// steps or not.
type Trajectory = (Vec<Vec<Vec2>>, Vec<Vec2>, Vec<Vec2>, Vec<Vec2>, Vec<Vec2>, f64, u64);

fn pushed(mut sys: MdSystem, comm: Option<Arc<dyn Comm>>, partial: bool, steps: u64) -> Trajectory {
    sys.forces.comm = comm;
    sys.partial = partial;
    let top = sys.atoms.x.iter().map(|x| x.y).fold(f64::MIN, f64::max);
    let mut push = Push { force: Vec::new(), top };
    let mut frames = Vec::new();
    for s in 1..=steps {
        sys.step_with(&mut push).unwrap();
        if s % 7 == 0 {
            sys.synchronize_positions();
            frames.push(sys.atoms.x.clone());
        }
        if s % 11 == 0 {
            sys.synchronize();
            frames.push(sys.atoms.v.clone());
        }
    }
    sys.synchronize_all(&mut [&mut push.force]);
    let a = &sys.atoms;
    (frames, a.x.clone(), a.v.clone(), a.f.clone(), push.force, sys.potential_energy, sys.nlist.builds)
}

#[test]
fn partial_steps_keep_the_bits_of_one_process() {
    for periodic_y in [false, true] {
        let serial = pushed(system(periodic_y), None, false, 200);
        assert!(serial.6 > 1, "the test must cross neighbour-list rebuilds");
        for size in [2, 3] {
            let results: Vec<Trajectory> = std::thread::scope(|s| {
                let handles: Vec<_> = ThreadGroup::new(size)
                    .into_iter()
                    .map(|c| s.spawn(move || pushed(system(periodic_y), Some(Arc::new(c) as Arc<dyn Comm>), true, 200)))
                    .collect();
                handles.into_iter().map(|h| h.join().unwrap()).collect()
            });
            for (rank, r) in results.iter().enumerate() {
                let what = format!("periodic_y {periodic_y}, {size} processes, rank {rank}");
                assert!(r.0 == serial.0, "{what}: positions or velocities after synchronize");
                assert!(r.1 == serial.1 && r.2 == serial.2, "{what}: final positions or velocities");
                assert!(r.3 == serial.3 && r.4 == serial.4, "{what}: forces or pushes");
                assert_eq!(r.5.to_bits(), serial.5.to_bits(), "{what}: energy");
                assert_eq!(r.6, serial.6, "{what}: list builds");
            }
        }
    }
}

#[test]
fn partial_steps_leave_far_atoms_stale_until_synchronized() {
    // the test above would pass if partial steps were full ones: check that they are not
    let results: Vec<(bool, bool)> = std::thread::scope(|s| {
        let handles: Vec<_> = ThreadGroup::new(3)
            .into_iter()
            .map(|c| {
                s.spawn(move || {
                    let mut full = system(false);
                    let mut part = system(false);
                    part.forces.comm = Some(Arc::new(c) as Arc<dyn Comm>);
                    part.partial = true;
                    for _ in 0..5 {
                        full.step().unwrap();
                        part.step().unwrap();
                    }
                    let kept = (0..part.atoms.len()).filter(|&i| part.scope().keeps(i)).count();
                    let stale = part.atoms.x != full.atoms.x && kept < part.atoms.len();
                    part.synchronize();
                    (stale, part.atoms.x == full.atoms.x && part.atoms.v == full.atoms.v)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (rank, (stale, synced)) in results.into_iter().enumerate() {
        assert!(stale, "rank {rank}: a partial step moved every atom");
        assert!(synced, "rank {rank}: synchronize did not bring the atoms up to date");
    }
}
