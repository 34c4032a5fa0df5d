//! The image force of the superposition method: an edge dislocation held at depth d below the
//! free surface of a GIMP workpiece feels, once the correction field has settled, the glide
//! component of μb²/(4π(1−ν)d) towards the surface; released, it glides out.

use nanoindent_core::{Sym2, Vec2};
use nanoindent_coupling::superposition::Superposition;
use nanoindent_dd::dynamics::{Body, Mobility};
use nanoindent_dd::{Dislocations, Isotropic, State};
use nanoindent_gimp::points::{SURFACE_LEFT, SURFACE_RIGHT, SURFACE_TOP};
use nanoindent_gimp::{Grid, GridShape, LinearElastic, Points, Solver};
use std::f64::consts::PI;

const R0: f64 = 2.44793;
const T: f64 = 2.0871;

fn copper() -> LinearElastic {
    let area = 0.5 * 3f64.sqrt() * R0 * R0;
    LinearElastic { c11: 5.17680, c12: 2.78109, c66: 1.19786, density: 63.546 / area }
}

/// A workpiece 24 d wide and 20 d tall (free sides and top, fixed bottom) on three levels whose
/// finest cells, d/6, cover the region above the dislocation; the dislocation on the 60° system
/// at depth `d` (Å) below the middle of the surface, its cut up to the surface.
fn model(d: f64, release_ps: f64) -> (Solver, Dislocations, Superposition, Body) {
    let h0 = 4.0 * d / 6.0;
    let (w, h) = (24.0 * d, 20.0 * d);
    let base =
        GridShape { origin: Vec2::new(-2.0 * h0, -2.0 * h0), h: h0, nx: 36 + 5, ny: 30 + 2 + 5, periodic: [false; 2] };
    let mid = 0.5 * w;
    let regions = [
        (Vec2::new(mid - 6.0 * d, h - 4.0 * d), Vec2::new(mid + 6.0 * d, h + 2.0 * h0)),
        (Vec2::new(mid - 3.0 * d, h - 2.0 * d), Vec2::new(mid + 3.0 * d, h + h0)),
    ];
    let mut grid = Grid::refined(base, &regions).unwrap();
    grid.fix_where(|x| x.y <= 1e-9);
    let points = Points::fill_rectangle(Vec2::ZERO, Vec2::new(w, h), h0, 2, copper().density);
    let mut solver = Solver::new(grid, points, copper());
    solver.refine_points();
    solver.track_nodal_stress = true;
    let m = copper();
    let mut dd = Dislocations::new(Isotropic::from_stiffness(m.c11, m.c12, m.c66, R0), R0);
    dd.add(Vec2::new(mid, h - d), 1, 1.0, -1.0, release_ps);
    let sup = Superposition::new(&solver, SURFACE_LEFT | SURFACE_RIGHT | SURFACE_TOP);
    let body = Body { lo: Vec2::ZERO, hi: Vec2::new(w, h), free: [true, true, false, true], no_birth: None };
    (solver, dd, sup, body)
}

/// Runs `steps` coupled steps; returns the glide force of the first dislocation at each.
fn run(
    solver: &mut Solver,
    dd: &mut Dislocations,
    sup: &mut Superposition,
    body: &Body,
    steps: usize,
    dt: f64,
) -> Vec<f64> {
    let mobility = Mobility { drag_pa_s: 1.5e-4, thickness_a: T, speed_cap_a_per_ps: 10.0 };
    let (mut query, mut hat) = (Vec::new(), Vec::<Sym2>::new());
    let mut forces = Vec::with_capacity(steps);
    for k in 0..steps {
        sup.apply(solver, dd, dt, None);
        solver.step(dt);
        sup.hat_stress(solver, dd, &mut query, &mut hat);
        dd.step(k as f64 * dt, dt, &hat, &mobility, body);
        forces.push(dd.list.first().map_or(0.0, |d| d.glide_force));
    }
    forces
}

#[test]
fn a_dislocation_under_a_free_surface_feels_its_image_force() {
    let m = copper();
    let iso = Isotropic::from_stiffness(m.c11, m.c12, m.c66, R0);
    for d_nm in [3.0, 8.0, 15.0] {
        let d = d_nm * 10.0;
        let (mut solver, mut dd, mut sup, body) = model(d, f64::INFINITY);
        let dt = 0.25 * (d / 6.0) / m.c_longitudinal();
        // damped so that the correction field settles within a few shear-wave transit times
        solver.damping_per_ps = 8.0 * m.c_shear() / (20.0 * d);
        let steps = 3000;
        let f = run(&mut solver, &mut dd, &mut sup, &body, steps, dt);
        // the mean of the last 500 steps, and how far it moved from the 500 before
        let mean = |a: usize| f[a..a + 500].iter().sum::<f64>() / 500.0;
        let settled = mean(steps - 500);
        let drift = (settled - mean(steps - 1000)).abs() / settled.abs();
        let image = iso.mu * R0 * R0 / (4.0 * PI * (1.0 - iso.nu) * d);
        // towards the surface: the 60° slip direction points up, so the glide force is positive
        let expect = image * dd.systems[1].s.y;
        println!(
            "d = {d_nm} nm: glide force {settled:.4e} eV/Å², expected {expect:.4e} ({:+.1} %), drift {drift:.1e}",
            100.0 * (settled / expect - 1.0)
        );
        assert!(drift < 0.01, "not settled: {drift}");
        assert!((settled / expect - 1.0).abs() < 0.10, "d = {d_nm} nm: {settled} vs {expect}");
    }
}

#[test]
fn released_it_glides_out_along_its_plane() {
    let d = 30.0;
    let (mut solver, mut dd, mut sup, body) = model(d, 0.0);
    let m = copper();
    let dt = 0.25 * (d / 6.0) / m.c_longitudinal();
    solver.damping_per_ps = 8.0 * m.c_shear() / (20.0 * d);
    let start = dd.list[0].x;
    let before = dd.total_burgers();
    run(&mut solver, &mut dd, &mut sup, &body, 3000, dt);
    let end = dd.list[0];
    assert_eq!(end.state, State::Exited, "at {}", end.x);
    assert!((end.x - start).perp_dot(dd.systems[1].s).abs() < 1e-9, "left its plane");
    assert!((dd.total_burgers() - before).length() < 1e-12);
}
