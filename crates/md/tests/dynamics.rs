//! Forces are −∇E; NVE conserves energy and momentum; threads do not change the numbers.

mod common;
use nanoindent_core::Vec2;
use nanoindent_core::rng::Stream;
use nanoindent_md::cauchy_born::lattice_properties;
use nanoindent_md::integrate::{kinetic_energy, momentum, temperature};
use nanoindent_md::velocity::create_velocities;
use nanoindent_md::{Atoms, Eam, EamForces, ForceOptions, MdSystem, NeighborList, SimBox};

/// A periodic crystal of `nx` × `ny` atoms at the relaxed spacing of `eam`.
fn crystal(eam: &Eam, nx: usize, ny: usize) -> (Atoms, SimBox) {
    let lat = lattice_properties(eam).lattice();
    let bx = SimBox::new(Vec2::ZERO, Vec2::new(nx as f64 * lat.r0_a, ny as f64 * lat.row_spacing()), [true, true]);
    (Atoms::new(lat.block(nx, ny), eam.mass_amu), bx)
}

fn energy(eam: &Eam, atoms: &mut Atoms, bx: &SimBox) -> f64 {
    let mut nl = NeighborList::new(eam.cutoff_a, 0.5);
    let keep = atoms.x.clone();
    nl.build(&mut atoms.x, bx).unwrap();
    let e = EamForces::new(eam.clone()).compute(atoms, &nl, ForceOptions::default());
    atoms.x = keep;
    e
}

#[test]
fn forces_are_minus_the_energy_gradient() {
    for file in ["builtin:Cu-zjw04", "Cu_u3.eam", "Cu_mishin1.eam.alloy"] {
        let eam = Eam::load(&common::potential(file)).unwrap();
        let (mut atoms, mut bx) = crystal(&eam, 8, 8);
        bx.periodic = [true, false]; // a free surface too
        let mut s = Stream::new(5, 0);
        for p in atoms.x.iter_mut() {
            *p += Vec2::new(s.uniform() - 0.5, s.uniform() - 0.5) * 0.3;
        }
        let _ = energy(&eam, &mut atoms, &bx);
        let mut probe = atoms.clone();
        let mut nl = NeighborList::new(eam.cutoff_a, 0.5);
        nl.build(&mut probe.x, &bx).unwrap();
        EamForces::new(eam.clone()).compute(&mut probe, &nl, ForceOptions::default());
        let h = 1e-5;
        let mut worst = 0.0f64;
        for k in [0usize, 9, 27, 40, 63] {
            for d in 0..2 {
                let mut plus = atoms.clone();
                let mut minus = atoms.clone();
                plus.x[k][d] += h;
                minus.x[k][d] -= h;
                let fd = -(energy(&eam, &mut plus, &bx) - energy(&eam, &mut minus, &bx)) / (2.0 * h);
                worst = worst.max((fd - probe.f[k][d]).abs());
            }
        }
        eprintln!("{file}: max |F + dE/dx| = {worst:.2e} eV/Å");
        assert!(worst < 1e-6, "{file}: {worst}");
    }
}

/// Runs NVE on a 300 K crystal and returns (total energies per atom over time, final system).
fn nve_run(file: &str, steps: usize) -> (Vec<f64>, MdSystem) {
    let eam = Eam::load(&common::potential(file)).unwrap();
    let (mut atoms, bx) = crystal(&eam, 20, 20);
    create_velocities(&mut atoms, 300.0, 11);
    let mut sys = MdSystem::new(atoms, bx, eam, 1.0, 0.002).unwrap();
    let n = sys.atoms.len() as f64;
    let mut e = Vec::with_capacity(steps + 1);
    e.push((sys.potential_energy + kinetic_energy(&sys.atoms)) / n);
    for _ in 0..steps {
        sys.step().unwrap();
        e.push((sys.potential_energy + kinetic_energy(&sys.atoms)) / n);
    }
    (e, sys)
}

#[test]
fn nve_conserves_energy_without_drift_and_keeps_zero_momentum() {
    for file in ["Cu_u3.eam", "builtin:Cu-zjw04"] {
        let (e, sys) = nve_run(file, 10_000);
        let e0 = e[0];
        let max_dev = e.iter().map(|x| (x - e0).abs()).fold(0.0, f64::max);
        // least-squares slope of E(t) over the second half (after the initial equipartition)
        let half = &e[e.len() / 2..];
        let n = half.len() as f64;
        let mean_t = (n - 1.0) / 2.0;
        let mean_e = half.iter().sum::<f64>() / n;
        let (mut num, mut den) = (0.0, 0.0);
        for (k, v) in half.iter().enumerate() {
            num += (k as f64 - mean_t) * (v - mean_e);
            den += (k as f64 - mean_t).powi(2);
        }
        let drift_over_run = num / den * e.len() as f64;
        let p = momentum(&sys.atoms).length();
        let t = temperature(&sys.atoms);
        eprintln!(
            "{file}: max |E − E0| = {max_dev:.2e} eV/atom, drift trend {drift_over_run:.2e} eV/atom per 20 ps, |P| = {p:.1e}, T = {t:.0} K, {} list builds",
            sys.nlist.builds
        );
        assert!(max_dev < 1e-4, "{file}: energy deviation {max_dev}");
        assert!(drift_over_run.abs() < 1e-5, "{file}: drift {drift_over_run}");
        assert!(p < 1e-9, "{file}: momentum {p}");
        assert!(t > 100.0 && t < 200.0, "{file}: equipartition should leave about half of 300 K, got {t}");
    }
}

#[test]
fn one_and_two_threads_give_the_same_bits() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let eam = Eam::load("builtin:Cu-zjw04").unwrap();
            let (mut atoms, bx) = crystal(&eam, 30, 48);
            create_velocities(&mut atoms, 600.0, 3);
            let mut sys = MdSystem::new(atoms, bx, eam, 0.6, 0.002).unwrap();
            for _ in 0..300 {
                sys.step().unwrap();
            }
            (sys.atoms.x.clone(), sys.atoms.v.clone(), sys.potential_energy, sys.nlist.builds, sys.nlist.stripe_count())
        })
    };
    let a = run(1);
    let b = run(2);
    assert!(a.4 >= 4, "the test needs several stripes to exercise the threads");
    assert!(a.3 > 1, "the test must cross neighbour-list rebuilds");
    assert_eq!(a.2.to_bits(), b.2.to_bits());
    assert!(a.0 == b.0 && a.1 == b.1, "positions or velocities differ between 1 and 2 threads");
}
