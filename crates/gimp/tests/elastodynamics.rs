//! GIMP transfers conserve mass and momentum; a uniform translation is carried exactly; plane
//! waves travel at c_L and c_T; free vibration conserves energy (MUSL); noisy prescribed nodal
//! velocities leave no mean strain; points on nodes marked for PIC move with them; points whose
//! paths are smoothed are not pressed together by a noisy band.

use nanoindent_core::Vec2;
use nanoindent_gimp::{Grid, LinearElastic, Points, Scheme, Solver};

/// The 2D lattice of the built-in ZJW04 Cu: C11, C12, C66 (eV/Å²) and density m/A (amu/Å²).
fn copper() -> LinearElastic {
    let area = 0.5 * 3f64.sqrt() * 2.44793f64.powi(2);
    LinearElastic { c11: 5.17680, c12: 2.78109, c66: 1.19786, density: 63.546 / area }
}

/// A periodic box of `nx` × `ny` cells of size `h` filled with 2 × 2 points per cell.
fn periodic_box(nx: usize, ny: usize, h: f64) -> Solver {
    let grid = Grid::new(Vec2::ZERO, h, nx, ny, [true, true]);
    let points = Points::fill_rectangle(Vec2::ZERO, Vec2::new(nx as f64 * h, ny as f64 * h), h, 2, copper().density);
    Solver::new(grid, points, copper())
}

#[test]
fn particle_to_grid_conserves_mass_and_momentum() {
    let mut s = periodic_box(16, 12, 3.0);
    for (k, v) in s.points.v.iter_mut().enumerate() {
        *v = Vec2::new((k as f64 * 0.37).sin(), (k as f64 * 0.11).cos());
    }
    // points off their lattice positions
    for (k, x) in s.points.x.iter_mut().enumerate() {
        *x += Vec2::new((k as f64 * 1.7).sin(), (k as f64 * 2.3).cos()) * 0.4;
    }
    let m: f64 = s.points.mass.iter().sum();
    let p = s.points.momentum();
    let (gm, gp) = s.grid_totals();
    assert!((gm - m).abs() < 1e-12 * m);
    assert!((gp - p).length() < 1e-12 * m);
    // a step without stresses or fixed nodes keeps the total momentum
    s.step(0.005);
    assert!((s.points.momentum() - p).length() < 1e-10 * m, "momentum after a step");
}

#[test]
fn uniform_translation_is_carried_exactly() {
    for scheme in [Scheme::Usf, Scheme::Usl, Scheme::Musl] {
        let mut s = periodic_box(10, 10, 3.0);
        s.scheme = scheme;
        let v0 = Vec2::new(1.3, -0.7);
        s.points.v.iter_mut().for_each(|v| *v = v0);
        let x0 = s.points.x.clone();
        for _ in 0..50 {
            s.step(0.004);
        }
        for (k, v) in s.points.v.iter().enumerate() {
            assert!((*v - v0).length() < 1e-12, "{scheme:?}: velocity of point {k}");
            assert!((s.points.x[k] - x0[k] - v0 * 0.2).length() < 1e-10);
            assert!(s.points.stress[k].norm() < 1e-12, "{scheme:?}: no stress from a translation");
        }
    }
}

/// Period of a standing wave of one wavelength along the box, from the first zero of its modal
/// velocity, with initial velocity `dir · A sin(kx)`; returns the measured speed (Å/ps).
fn wave_speed(dir: Vec2, scheme: Scheme) -> f64 {
    let (nx, h) = (64usize, 2.0);
    let mut s = periodic_box(nx, 4, h);
    s.scheme = scheme;
    let l = nx as f64 * h;
    let k = std::f64::consts::TAU / l;
    for (v, x) in s.points.v.iter_mut().zip(&s.points.x) {
        *v = dir * (0.01 * (k * x.x).sin());
    }
    let modal = |s: &Solver| -> f64 {
        s.points.v.iter().zip(&s.points.x).zip(&s.points.mass).map(|((v, x), m)| m * v.dot(dir) * (k * x.x).sin()).sum()
    };
    let dt = 0.2 * s.stable_dt();
    let (mut t, mut q_prev) = (0.0, modal(&s));
    loop {
        s.step(dt);
        t += dt;
        let q = modal(&s);
        if q <= 0.0 {
            // linear interpolation of the zero crossing: a quarter period
            let t0 = t - dt * q / (q - q_prev);
            let omega = std::f64::consts::FRAC_PI_2 / t0;
            return omega / k;
        }
        q_prev = q;
        assert!(t < 100.0, "no zero crossing");
    }
}

#[test]
fn longitudinal_and_shear_waves_travel_at_their_speeds() {
    let m = copper();
    for scheme in [Scheme::Musl, Scheme::Usl] {
        let cl = wave_speed(Vec2::new(1.0, 0.0), scheme);
        let ct = wave_speed(Vec2::new(0.0, 1.0), scheme);
        eprintln!(
            "{scheme:?}: c_L {cl:.3} (theory {:.3}), c_T {ct:.3} (theory {:.3}) Å/ps",
            m.c_longitudinal(),
            m.c_shear()
        );
        assert!((cl / m.c_longitudinal() - 1.0).abs() < 0.01, "{scheme:?} c_L {cl}");
        assert!((ct / m.c_shear() - 1.0).abs() < 0.01, "{scheme:?} c_T {ct}");
    }
    // physics.md §1.5: 6387 m/s and 3072 m/s for ZJW04
    assert!((m.c_longitudinal() / 63.87 - 1.0).abs() < 2e-3 && (m.c_shear() / 30.72 - 1.0).abs() < 2e-3);
}

#[test]
fn free_vibration_conserves_energy_with_musl() {
    let mut s = periodic_box(32, 4, 2.0);
    let k = std::f64::consts::TAU / 64.0;
    for (v, x) in s.points.v.iter_mut().zip(&s.points.x) {
        *v = Vec2::new(0.01 * (k * x.x).sin(), 0.0);
    }
    let e0 = s.points.kinetic_energy() + s.strain_energy();
    let dt = 0.2 * s.stable_dt();
    let period = 64.0 / s.material.c_longitudinal();
    let steps = (3.0 * period / dt) as usize;
    let mut worst: f64 = 0.0;
    for _ in 0..steps {
        s.step(dt);
        let e = s.points.kinetic_energy() + s.strain_energy();
        worst = worst.max((e - e0).abs() / e0);
    }
    eprintln!("MUSL free vibration over 3 periods ({steps} steps): max |ΔE|/E = {worst:.2e}");
    assert!(worst < 0.02, "{worst}");
}

#[test]
fn rigid_contact_stops_approaching_material_without_adding_energy() {
    use nanoindent_core::Shape;
    use nanoindent_gimp::RigidIndenter;
    // a free block moving up into a resting cylinder whose tip is just inside the block's top
    let h = 3.0;
    let grid = Grid::new(Vec2::new(-15.0, -15.0), h, 40, 30, [false, false]);
    let mut points = Points::fill_rectangle(Vec2::ZERO, Vec2::new(60.0, 30.0), h, 2, copper().density);
    points.v.iter_mut().for_each(|v| *v = Vec2::new(0.0, 0.5));
    let mut s = Solver::new(grid, points, copper());
    let tip = Vec2::new(30.0, 29.0);
    s.indenter = Some(RigidIndenter { shape: Shape::Cylinder { radius_a: 20.0 }, tip, velocity: Vec2::ZERO });
    let e0 = s.points.kinetic_energy() + s.strain_energy();
    let p0 = s.points.momentum();
    let dt = 0.2 * s.stable_dt();
    let mut pushed = 0.0;
    for _ in 0..20 {
        s.step(dt);
        pushed += s.indenter_force.y * dt;
        let e = s.points.kinetic_energy() + s.strain_energy();
        assert!(e <= e0 * (1.0 + 1e-9), "contact must not create energy: {e} > {e0}");
    }
    assert!(pushed > 0.0, "the block pushes the indenter up");
    // the momentum the block lost is the impulse the indenter received (eV/Å·ps ↔ amu·Å/ps)
    let lost = (p0 - s.points.momentum()).y * nanoindent_core::units::MVV_TO_EV;
    assert!((lost - pushed).abs() < 1e-9 * lost.abs().max(1.0), "impulse {pushed} vs momentum loss {lost}");
}

#[test]
fn one_and_two_threads_give_the_same_bits() {
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| {
            let mut s = periodic_box(24, 40, 2.5);
            let k = std::f64::consts::TAU / 60.0;
            for (v, x) in s.points.v.iter_mut().zip(&s.points.x) {
                *v = Vec2::new((k * x.y).sin(), (k * x.x).cos()) * 0.05;
            }
            let dt = 0.2 * s.stable_dt();
            for _ in 0..40 {
                s.step(dt);
            }
            (s.points.x.clone(), s.points.v.clone(), s.points.stress.iter().map(|t| t.xy).collect::<Vec<f64>>())
        })
    };
    let (a, b) = (run(1), run(2));
    assert!(a.0 == b.0 && a.1 == b.1 && a.2 == b.2, "points differ between 1 and 2 threads");
}

#[test]
fn prescribed_point_forces_deliver_their_impulse() {
    // a free block (no fixed nodes, no periodic images) pushed by forces on its top points
    let h = 3.0;
    let grid = Grid::new(Vec2::new(-9.0, -9.0), h, 20, 16, [false, false]);
    let points = Points::fill_rectangle(Vec2::ZERO, Vec2::new(30.0, 24.0), h, 2, copper().density);
    let mut s = Solver::new(grid, points, copper());
    let top = s.points.x.iter().map(|x| x.y).fold(f64::MIN, f64::max);
    let mut total = Vec2::ZERO;
    for (f, x) in s.points.external_force.iter_mut().zip(&s.points.x) {
        if x.y > top - 1e-9 {
            *f = Vec2::new(0.02, -0.05); // eV/Å per point
            total += *f;
        }
    }
    let dt = 0.2 * s.stable_dt();
    let steps = 50;
    for _ in 0..steps {
        s.step(dt);
    }
    // momentum (amu·Å/ps) = impulse (eV/Å · ps) / mvv2e
    let expect = total * (steps as f64 * dt) / nanoindent_core::units::MVV_TO_EV;
    let got = s.points.momentum();
    // (nodes below the small-mass cutoff drop a few parts in 1e9 of it)
    assert!((got - expect).length() < 1e-7 * expect.length(), "{got} vs {expect}");
}

#[test]
fn noisy_prescribed_nodal_velocities_pump_no_mean_strain_into_the_points() {
    // every node of a periodic box fixed, its displacement drawn afresh each step (rms 0.01 Å
    // per component, like the thermal noise atoms hand to a coupled continuum): the points'
    // displacement field stays periodic and bounded, so its mean gradient, and the mean strain,
    // are zero. Strain increments from the velocity gradient at the start of each point's path
    // instead of its middle pump in an expansion of 1e-2 within these 1000 steps.
    use nanoindent_core::rng::Stream;
    for scheme in [Scheme::Musl, Scheme::Usl] {
        let mut s = periodic_box(16, 16, 2.55);
        s.scheme = scheme;
        let n = s.grid.node_count();
        s.grid.fixed.iter_mut().for_each(|f| *f = true);
        let (dt, rms) = (0.01, 0.01);
        let mut u = vec![Vec2::ZERO; n];
        let mut rng = Stream::new(7, 0);
        for _ in 0..1000 {
            for (k, u) in u.iter_mut().enumerate() {
                let (a, b) = rng.normal_pair();
                let next = Vec2::new(a, b) * rms;
                s.grid.fixed_velocity[k] = (next - *u) / dt;
                *u = next;
            }
            s.step(dt);
        }
        let np = s.points.len() as f64;
        let trace = s.points.strain.iter().map(|e| e.xx + e.yy).sum::<f64>() / np;
        let stress = s.points.stress.iter().map(|e| e.xx + e.yy).sum::<f64>() / np;
        eprintln!("{scheme:?}: mean trace of the strain {trace:.2e}, of the stress {stress:.2e} eV/Å²");
        // (the strain of one step's displacement alone: ~1e-2 at a point, 4e-4 averaged)
        assert!(trace.abs() < 5e-4, "{scheme:?}: {trace:.2e}");
        let c = s.material.c11 + s.material.c12;
        assert!((stress - c * trace).abs() < 1e-9, "{scheme:?}: the stress follows the strain");
    }
}

#[test]
fn points_on_nodes_of_prescribed_velocity_move_with_them() {
    // every node of a periodic box prescribed a uniform velocity that changes each step and
    // marked for PIC: the points move with it (velocity and position) and take no strain (with
    // FLIP their velocities would stay at zero: v_new = v_old at prescribed nodes)
    for scheme in [Scheme::Musl, Scheme::Usl, Scheme::Usf] {
        let mut s = periodic_box(8, 8, 2.55);
        s.scheme = scheme;
        s.grid.fixed.iter_mut().for_each(|f| *f = true);
        s.pic_nodes = vec![true; s.grid.node_count()];
        let x0 = s.points.x.clone();
        let (dt, mut shift) = (0.01, Vec2::ZERO);
        for step in 0..200 {
            let t = step as f64 * dt;
            let v = Vec2::new(
                0.5 * (std::f64::consts::TAU * t / 0.5).sin(),
                -0.3 * (std::f64::consts::TAU * t / 0.3).cos(),
            );
            s.grid.fixed_velocity.iter_mut().for_each(|u| *u = v);
            s.step(dt);
            shift += v * dt;
            for (k, p) in s.points.v.iter().enumerate() {
                assert!((*p - v).length() < 1e-12, "{scheme:?}, step {step}: point {k} moves at {p}, the nodes at {v}");
            }
        }
        for (k, x) in s.points.x.iter().enumerate() {
            assert!((*x - x0[k] - shift).length() < 1e-10, "{scheme:?}: position of point {k}");
            assert!(s.points.stress[k].norm() < 1e-12, "{scheme:?}: no stress from a translation");
        }
    }
}

/// Mean strain trace of the free points within two cells of a band of noisy prescribed nodes
/// and of those more than four cells from it, after `steps` steps of 0.01 ps of a periodic box
/// with the coupled continuum's viscosity (30 Å²/ps), the points' paths smoothed over
/// `smoothing_ps`.
fn strain_beside_a_noisy_band(scheme: Scheme, smoothing_ps: f64, steps: usize) -> (f64, f64) {
    use nanoindent_core::rng::Stream;
    let (nx, ny, h) = (24, 8, 2.55);
    let mut s = periodic_box(nx, ny, h);
    s.scheme = scheme;
    s.path_smoothing_ps = smoothing_ps;
    s.viscosity_a2_per_ps = 30.0;
    // node columns 10..=13 whose displacements are Ornstein–Uhlenbeck noise (rms 0.03 Å,
    // correlation time 0.1 ps, like the thermal vibrations the inner zone of a coupled continuum
    // hands it), their points taking the grid velocity (as the inner zone's do)
    let in_band: Vec<bool> = (0..s.grid.node_count()).map(|n| (10..=13).contains(&s.grid.locate(n).1)).collect();
    let nodes: Vec<usize> = (0..in_band.len()).filter(|&n| in_band[n]).collect();
    s.pic_nodes = in_band;
    for &n in &nodes {
        s.grid.fixed[n] = true;
    }
    let (dt, rms, tau): (f64, f64, f64) = (0.01, 0.03, 0.1);
    let keep = (-dt / tau).exp();
    let kick = rms * (1.0 - keep * keep).sqrt();
    let mut u = vec![Vec2::ZERO; nodes.len()];
    let (lo, hi) = (10.0 * h, 13.0 * h);
    let x0 = s.points.x.clone();
    for step in 0..steps {
        for (i, (u, &n)) in u.iter_mut().zip(&nodes).enumerate() {
            let (a, b) = Stream::new(11, (step * nodes.len() + i) as u64).normal_pair();
            let next = *u * keep + Vec2::new(a, b) * kick;
            s.grid.fixed_velocity[n] = (next - *u) / dt;
            *u = next;
        }
        s.step(dt);
    }
    let mean_trace = |within: &dyn Fn(f64) -> bool| {
        let t: Vec<f64> =
            (0..x0.len()).filter(|&k| within(x0[k].x)).map(|k| s.points.strain[k].xx + s.points.strain[k].yy).collect();
        t.iter().sum::<f64>() / t.len() as f64
    };
    let near = mean_trace(&|x| (x < lo && x > lo - 2.0 * h) || (x > hi && x < hi + 2.0 * h));
    let far = mean_trace(&|x| x < lo - 4.0 * h || x > hi + 4.0 * h);
    (near, far)
}

#[test]
fn points_moved_by_the_noise_of_a_band_press_the_continuum_together_unless_their_paths_are_smoothed() {
    // the free points of the box should keep no mean strain (the band's displacements stay
    // bounded). Moved by each step's grid velocity, which carries the band's noise, those beside
    // the band take a compression of 0.7-1 % within 100 ps (0.3 % far from it); moved with
    // their grid velocity averaged over 0.5 ps, a tenth of it (far from the band 0.16 %)
    for scheme in [Scheme::Musl, Scheme::Usl] {
        let (near_raw, far_raw) = strain_beside_a_noisy_band(scheme, 0.0, 10_000);
        let (near, far) = strain_beside_a_noisy_band(scheme, 0.5, 10_000);
        eprintln!(
            "{scheme:?}: mean strain trace beside the band {near_raw:.2e} and far from it {far_raw:.2e}; \
             with smoothed paths {near:.2e} and {far:.2e}"
        );
        assert!(near_raw < -5e-3, "{scheme:?}: the unsmoothed paths no longer compress the continuum: {near_raw:.2e}");
        assert!(near.abs() < 2.5e-3 && far.abs() < 2.5e-3, "{scheme:?}: {near:.2e}, {far:.2e}");
    }
}
