//! Structured multilevel refinement: the composite grid functions keep partition of unity and
//! linear completeness on both sides of every level interface (patch tests), the maps conserve
//! mass and momentum, a uniform stress makes no force inside the material, points split as they
//! enter a finer level, and a plane wave crosses a level interface with little reflection.

use nanoindent_core::{Mat2, Sym2, Vec2};
use nanoindent_gimp::{Grid, GridShape, LinearElastic, Points, Solver};

/// The 2D lattice of the built-in ZJW04 Cu: C11, C12, C66 (eV/Å²) and density m/A (amu/Å²).
fn copper() -> LinearElastic {
    let area = 0.5 * 3f64.sqrt() * 2.44793f64.powi(2);
    LinearElastic { c11: 5.17680, c12: 2.78109, c66: 1.19786, density: 63.546 / area }
}

/// A block 0–48 × 0–40 Å inside a free three-level grid (cells of 4, 2 and 1 Å) whose level
/// interfaces cross the block, filled with `per_cell` × `per_cell` points per coarse cell and
/// split where they lie in finer levels.
fn three_level_block(per_cell: usize) -> Solver {
    let base = GridShape { origin: Vec2::new(-8.0, -8.0), h: 4.0, nx: 17, ny: 16, periodic: [false, false] };
    let regions = [(Vec2::new(8.0, 8.0), Vec2::new(36.0, 48.0)), (Vec2::new(14.0, 16.0), Vec2::new(28.0, 44.0))];
    let grid = Grid::refined(base, &regions).unwrap();
    let points = Points::fill_rectangle(Vec2::ZERO, Vec2::new(48.0, 40.0), 4.0, per_cell, copper().density);
    let mut s = Solver::new(grid, points, copper());
    s.refine_points();
    s
}

#[test]
fn composite_weights_reproduce_constants_and_linear_fields_across_interfaces() {
    for per_cell in [1, 2] {
        let mut s = three_level_block(per_cell);
        // move the points off their lattice sites, some across the interfaces
        for (k, x) in s.points.x.iter_mut().enumerate() {
            *x += Vec2::new((k as f64 * 1.7).sin(), (k as f64 * 2.3).cos()) * 0.3;
        }
        let weights = s.point_weights();
        let (a, b) = (Vec2::new(0.3, -1.1), Mat2::from_cols(Vec2::new(0.02, -0.013), Vec2::new(0.007, 0.031)));
        let field = |x: Vec2| a + b * x;
        let mut mixed = [0usize; 3];
        for (p, w) in weights.iter().enumerate() {
            let x = s.points.x[p];
            let (mut sum, mut grad, mut v, mut l, mut xs) = (0.0, Vec2::ZERO, Vec2::ZERO, Mat2::ZERO, Vec2::ZERO);
            let mut levels = std::collections::BTreeSet::new();
            for &(n, sn, gn) in w {
                let xn = s.grid.node_position(n);
                levels.insert(s.grid.locate(n).0);
                sum += sn;
                grad += gn;
                xs += xn * sn;
                v += field(xn) * sn;
                l += Mat2::from_cols(field(xn) * gn.x, field(xn) * gn.y);
            }
            assert!((sum - 1.0).abs() < 1e-12 && grad.length() < 1e-12, "partition of unity at point {p} {x}");
            assert!((xs - x).length() < 1e-12, "linear reproduction at point {p} {x}");
            assert!((v - field(x)).length() < 1e-12, "a uniform strain field at point {p} {x}");
            assert!((l - b).abs_diff_eq(Mat2::ZERO, 1e-12), "its gradient at point {p} {x}: {l:?}");
            if levels.len() > 1 {
                mixed[s.points.level[p] as usize] += 1;
            }
        }
        // points of every level draw on nodes of two levels: the interfaces were exercised
        assert!(mixed.iter().all(|&m| m > 10), "points at interfaces per level: {mixed:?}");
    }
}

#[test]
fn maps_conserve_mass_and_momentum_and_a_step_keeps_momentum() {
    let mut s = three_level_block(2);
    for (k, v) in s.points.v.iter_mut().enumerate() {
        *v = Vec2::new((k as f64 * 0.37).sin(), (k as f64 * 0.11).cos());
    }
    let m: f64 = s.points.mass.iter().sum();
    let p = s.points.momentum();
    let (gm, gp) = s.grid_totals();
    assert!((gm - m).abs() < 1e-12 * m);
    assert!((gp - p).length() < 1e-12 * m);
    s.points.stress.iter_mut().enumerate().for_each(|(k, st)| *st = Sym2::new((k as f64).sin(), 0.3, -0.2) * 0.01);
    s.step(0.002);
    assert!((s.points.momentum() - p).length() < 1e-10 * m, "momentum after a step");
}

#[test]
fn a_uniform_stress_makes_no_force_inside_the_material() {
    let mut s = three_level_block(2);
    let sigma = Sym2::new(0.05, -0.03, 0.02);
    s.points.stress.iter_mut().for_each(|st| *st = sigma);
    s.step(0.002);
    let mut inside = 0;
    for (k, x) in s.points.x.iter().enumerate() {
        // points whose nodes all lie more than a coarse cell from the block's edge
        if x.x > 10.0 && x.x < 38.0 && x.y > 10.0 && x.y < 30.0 {
            inside += 1;
            assert!(s.points.v[k].length() < 1e-12, "point {k} at {x} moved: {}", s.points.v[k]);
        }
    }
    assert!(inside > 500, "{inside}");
    // while the edges do feel the unbalanced stress
    assert!(s.points.v.iter().any(|v| v.length() > 1e-6));
}

#[test]
fn a_translating_block_splits_its_points_and_moves_rigidly() {
    let base = GridShape { origin: Vec2::new(-8.0, -8.0), h: 4.0, nx: 30, ny: 12, periodic: [false, false] };
    let grid = Grid::refined(base, &[(Vec2::new(40.0, 0.0), Vec2::new(80.0, 28.0))]).unwrap();
    let points = Points::fill_rectangle(Vec2::ZERO, Vec2::new(24.0, 20.0), 4.0, 2, copper().density);
    let mut s = Solver::new(grid, points, copper());
    let v0 = Vec2::new(4.0, 0.0);
    s.points.v.iter_mut().for_each(|v| *v = v0);
    let (m, n0) = (s.points.mass.iter().sum::<f64>(), s.points.len());
    let dt = 0.01;
    for _ in 0..700 {
        s.step(dt);
    }
    // the block is now at 28–52 Å: its part beyond 40 Å has split
    assert!(s.points.len() > n0 + 3 * 30, "{} points", s.points.len());
    assert!((s.points.mass.iter().sum::<f64>() - m).abs() < 1e-12 * m);
    assert!((s.points.momentum() - v0 * m).length() < 1e-10 * m);
    for k in 0..s.points.len() {
        assert!((s.points.v[k] - v0).length() < 1e-12, "velocity of point {k}");
        assert!(s.points.stress[k].norm() < 1e-12, "stress of point {k}");
    }
}

/// Energy (kinetic + strain) of the points below (`below`) or above `y`, eV.
fn energy_beyond(s: &Solver, y: f64, below: bool) -> f64 {
    let p = &s.points;
    (0..p.len())
        .filter(|&k| (p.x[k].y < y) == below)
        .map(|k| {
            0.5 * p.mass[k] * p.v[k].length_squared() * nanoindent_core::units::MVV_TO_EV
                + p.area0[k] * s.material.energy_density(p.strain[k])
        })
        .sum()
}

/// A longitudinal Gaussian pulse (half-width 12 Å, three coarse cells) in a column 400 Å tall
/// with a level interface at y = 200 Å (4 Å cells below, 2 Å above), launched at `y0` moving
/// up (`up`) or down, with `per_cell` points per cell along each direction; returns the fraction
/// of its energy on the side it came from once it has passed the interface (`refined`), or for
/// the same column without the finer level (what numerical dispersion alone leaves behind); and
/// the fraction that has arrived beyond the interface.
fn reflected_fraction(y0: f64, up: bool, refined: bool, per_cell: usize) -> (f64, f64) {
    // C12 = 0: a plane longitudinal wave then leaves the free sides traction-free, so the column
    // carries it exactly as a plane wave
    let material = LinearElastic { c12: 0.0, ..copper() };
    let base = GridShape { origin: Vec2::new(-8.0, -8.0), h: 4.0, nx: 9, ny: 106, periodic: [false, false] };
    let regions = if refined { vec![(Vec2::new(-4.0, 200.0), Vec2::new(20.0, 408.0))] } else { vec![] };
    let grid = Grid::refined(base, &regions).unwrap();
    let points = Points::fill_rectangle(Vec2::ZERO, Vec2::new(16.0, 400.0), 4.0, per_cell, material.density);
    let mut s = Solver::new(grid, points, material);
    s.refine_points();
    let c = material.c_longitudinal();
    let (width, amp) = (12.0, 0.01);
    for k in 0..s.points.len() {
        let f = amp * (-((s.points.x[k].y - y0) / width).powi(2)).exp();
        let eps = -f / c;
        s.points.v[k] = Vec2::new(0.0, if up { f } else { -f });
        s.points.strain[k] = Sym2::new(0.0, eps, 0.0);
        s.points.stress[k] = material.stress_increment(s.points.strain[k]);
        s.points.def_grad[k] = Mat2::from_cols(Vec2::X, Vec2::new(0.0, 1.0 + eps));
        s.points.area[k] = s.points.area0[k] * (1.0 + eps);
    }
    let e0 = energy_beyond(&s, 1e9, true);
    let dt = 0.005;
    let steps = (200.0 / c / dt).round() as usize;
    for _ in 0..steps {
        s.step(dt);
    }
    let (behind, ahead) = if up {
        (energy_beyond(&s, 160.0, true), energy_beyond(&s, 240.0, false))
    } else {
        (energy_beyond(&s, 240.0, false), energy_beyond(&s, 160.0, true))
    };
    (behind / e0, ahead / e0)
}

#[test]
fn a_plane_wave_crosses_a_level_interface_with_little_reflection() {
    for per_cell in [1, 2] {
        for (y0, up) in [(100.0, true), (300.0, false)] {
            let (refined, arrived) = reflected_fraction(y0, up, true, per_cell);
            let (uniform, _) = reflected_fraction(y0, up, false, per_cell);
            println!(
                "{per_cell} point(s) per cell, pulse from {y0} Å: left behind {refined:.2e} with the interface, {uniform:.2e} without"
            );
            assert!(refined < 0.02, "reflected {refined}");
            // and the pulse did cross
            assert!(arrived > 0.97, "arrived {arrived}");
        }
    }
}

#[test]
fn one_and_two_threads_give_the_same_bits_on_three_levels() {
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| {
            let mut s = three_level_block(2);
            for (k, v) in s.points.v.iter_mut().enumerate() {
                *v = Vec2::new((k as f64 * 0.37).sin(), (k as f64 * 0.11).cos());
            }
            for _ in 0..30 {
                s.step(0.002);
            }
            (s.points.x.clone(), s.points.v.clone(), s.points.stress.iter().map(|t| t.xx).collect::<Vec<_>>())
        })
    };
    let (a, b) = (run(1), run(2));
    assert!(a.0 == b.0 && a.1 == b.1 && a.2 == b.2, "points differ between 1 and 2 threads");
}
