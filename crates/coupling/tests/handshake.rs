//! The handshake pieces: zones, exact transfer of rigid motions and uniform strain rates between
//! atoms, grid and material points (on a grid with a level interface), and the neighbour
//! averaging of atom velocities.

use nanoindent_core::rng::Stream;
use nanoindent_core::{Mat2, TriangularLattice, Vec2};
use nanoindent_coupling::handshake::{
    VelocityAverager, Zone, Zones, atoms_to_nodes, averaged_velocities, fit_nodes, grid_to_point,
};
use nanoindent_gimp::{Grid, GridShape, NodeKind};

const R0: f64 = 2.44793;

#[test]
fn zones_follow_the_depth_into_the_atoms() {
    let z = Zones {
        lo: Vec2::new(100.0, 50.0),
        hi: Vec2::new(300.0, 200.0),
        outer_a: 10.0,
        incommunicado_a: 12.0,
        inner_a: 8.0,
    };
    assert_eq!(z.zone(Vec2::new(95.0, 150.0)), Zone::Continuum);
    assert_eq!(z.zone(Vec2::new(105.0, 150.0)), Zone::Outer);
    assert_eq!(z.zone(Vec2::new(200.0, 65.0)), Zone::Incommunicado);
    assert_eq!(z.zone(Vec2::new(295.0 - 20.0, 150.0)), Zone::Inner);
    assert_eq!(z.zone(Vec2::new(200.0, 150.0)), Zone::Atomistic);
    // the free surface is not an edge of the transition region
    assert_eq!(z.zone(Vec2::new(200.0, 199.0)), Zone::Atomistic);
}

/// A triangular crystal rotated by `angle` and strained by `f`, covering 0–120 × 0–100 Å.
fn crystal(angle: f64, f: Mat2) -> Vec<Vec2> {
    let lat = TriangularLattice::new(R0);
    let rot = Mat2::from_angle(angle);
    let mut x = Vec::new();
    for j in -80..80 {
        for i in -80..80 {
            let p = f * (rot * lat.site(i, j)) + Vec2::new(60.0, 50.0);
            if p.x >= 0.0 && p.x <= 120.0 && p.y >= 0.0 && p.y <= 100.0 {
                x.push(p);
            }
        }
    }
    x
}

#[test]
fn rigid_motion_and_uniform_strain_rate_pass_atoms_grid_atoms_exactly() {
    // two levels: cells of 2 r0 and r0, the interface crossing the crystal
    let base = GridShape {
        origin: Vec2::new(-2.0 * 2.0 * R0, -2.0 * 2.0 * R0),
        h: 2.0 * R0,
        nx: 34,
        ny: 30,
        periodic: [false; 2],
    };
    let h0 = base.h;
    let grid =
        Grid::refined(base, &[(base.origin + Vec2::new(8.0, 8.0) * h0, base.origin + Vec2::new(20.0, 22.0) * h0)])
            .unwrap();
    let (a, b) = (Vec2::new(0.4, -0.9), Mat2::from_cols(Vec2::new(0.011, -0.004), Vec2::new(0.006, -0.008)));
    let field = |x: Vec2| a + b * x;
    for angle in [0.0, 0.3, 1.1] {
        let x = crystal(angle, Mat2::from_cols(Vec2::new(1.01, 0.0), Vec2::new(0.02, 0.99)));
        let v: Vec<Vec2> = x.iter().map(|p| field(*p)).collect();
        let m = vec![63.546; x.len()];
        let all: Vec<usize> = (0..x.len()).collect();
        let mut scratch = Vec::new();
        let nodes = atoms_to_nodes(&grid, &x, &v, &m, &all, &mut scratch);
        let mut checked = 0;
        let mut node_v = vec![Vec2::ZERO; grid.node_count()];
        for &(n, vn) in &nodes {
            assert_eq!(grid.kind[n], NodeKind::Free);
            node_v[n] = vn;
            let xn = grid.node_position(n);
            // nodes whose support the crystal fills (at its edge the atoms may lie in a line,
            // and the fit falls back to their mean)
            if !(xn.x > h0 && xn.x < 120.0 - h0 && xn.y > h0 && xn.y < 100.0 - h0) {
                continue;
            }
            assert!((vn - field(xn)).length() < 1e-10, "angle {angle}: node {n} at {xn}: {vn} vs {}", field(xn));
            checked += 1;
        }
        assert!(checked > 400, "{checked} nodes");
        // back to atoms and to any point inside the covered region: the same field
        for p in
            x.iter().filter(|p| p.x > 2.0 * h0 && p.x < 120.0 - 2.0 * h0 && p.y > 2.0 * h0 && p.y < 100.0 - 2.0 * h0)
        {
            let back = grid_to_point(&grid, &node_v, *p);
            assert!((back - field(*p)).length() < 1e-10, "at {p}: {back}");
        }
    }
}

#[test]
fn neighbour_averaging_keeps_smooth_fields_and_damps_thermal_noise() {
    let x = crystal(0.2, Mat2::from_cols(Vec2::new(1.02, 0.0), Vec2::new(0.0, 0.98)));
    let inner: Vec<usize> =
        (0..x.len()).filter(|&k| x[k].x > 10.0 && x[k].x < 110.0 && x[k].y > 10.0 && x[k].y < 90.0).collect();
    let (a, b) = (Vec2::new(0.4, -0.9), Mat2::from_cols(Vec2::new(0.011, -0.004), Vec2::new(0.006, -0.008)));
    let v: Vec<Vec2> = x.iter().map(|p| a + b * *p).collect();
    let avg = averaged_velocities(&x, &v, &inner, 1.2 * R0);
    for (k, &i) in inner.iter().enumerate() {
        // the six neighbours of a (uniformly strained) lattice site are centred on it
        assert!((avg[k] - v[i]).length() < 1e-12, "atom {i}");
    }
    // uncorrelated thermal velocities: the variance drops to a seventh
    let mut rng = Stream::new(4, 0);
    let noise: Vec<Vec2> = (0..x.len()).map(|_| Vec2::from(rng.normal_pair())).collect();
    let avg = averaged_velocities(&x, &noise, &inner, 1.2 * R0);
    let var = |s: &[Vec2]| s.iter().map(|u| u.length_squared()).sum::<f64>() / (2.0 * s.len() as f64);
    let before: Vec<Vec2> = inner.iter().map(|&i| noise[i]).collect();
    let ratio = var(&avg) / var(&before);
    assert!((ratio - 1.0 / 7.0).abs() < 0.015, "variance ratio {ratio}");
}

#[test]
fn the_kept_neighbour_search_gives_the_averages_bit_for_bit() {
    // a crystal whose atoms wander further and further (past half the skin, so that the
    // candidates are looked for again), against the search made afresh at every call and, now
    // and then, against all pairs
    let x0 = crystal(0.0, Mat2::IDENTITY);
    let select: Vec<usize> = (0..x0.len()).filter(|&k| x0[k].x > 30.0 && x0[k].x < 60.0 && x0[k].y > 20.0).collect();
    let mut rng = Stream::new(9, 1);
    let mut averager = VelocityAverager::default();
    let mut x = x0.clone();
    for call in 0..40 {
        let step = if call < 20 { 0.02 } else { 0.4 };
        for p in x.iter_mut() {
            *p += Vec2::from(rng.normal_pair()) * step;
        }
        let v: Vec<Vec2> = (0..x.len()).map(|_| Vec2::from(rng.normal_pair())).collect();
        let fresh = averaged_velocities(&x, &v, &select, 1.2 * R0);
        let kept = averager.average(&x, &v, &select, 1.2 * R0);
        if call % 13 == 0 {
            // the search made afresh finds every neighbour: against all pairs (another order)
            for (k, &a) in select.iter().enumerate() {
                let near: Vec<usize> = (0..x.len()).filter(|&o| (x[o] - x[a]).length() < 1.2 * R0).collect();
                let mean = near.iter().fold(Vec2::ZERO, |s, &o| s + v[o]) / near.len() as f64;
                assert!((mean - fresh[k]).length() < 1e-12, "call {call}, atom {a}");
            }
        }
        assert_eq!(fresh.len(), kept.len());
        for (k, (a, b)) in fresh.iter().zip(kept).enumerate() {
            assert!(a.x.to_bits() == b.x.to_bits() && a.y.to_bits() == b.y.to_bits(), "call {call}, atom {k}");
        }
    }
    // the first call looked for the candidates, the small steps kept them, and the large ones
    // made it look again
    assert!(averager.searches() > 1 && averager.searches() <= 21, "{} searches", averager.searches());
}

#[test]
fn a_fit_of_some_nodes_from_the_atoms_that_reach_them_gives_their_bits_of_the_whole_fit() {
    // thermal velocities on a rotated crystal over a grid with a level interface; every third
    // node wanted, and only the atoms that reach one of them given (so some averages are left
    // out too)
    let base = GridShape { origin: Vec2::new(-8.0, -8.0), h: 2.0 * R0, nx: 30, ny: 26, periodic: [false; 2] };
    let at = |i: f64, j: f64| base.origin + Vec2::new(i, j) * base.h;
    let grid = Grid::refined(base, &[(at(8.0, 6.0), at(18.0, 16.0))]).unwrap();
    let x = crystal(0.4, Mat2::IDENTITY);
    let mut rng = Stream::new(11, 2);
    let v: Vec<Vec2> = (0..x.len()).map(|_| Vec2::from(rng.normal_pair())).collect();
    let m = vec![63.546; x.len()];
    let select: Vec<usize> = (0..x.len()).filter(|k| k % 5 != 0).collect();
    let mut averager = VelocityAverager::default();
    let avg_all = averager.average(&x, &v, &select, 1.2 * R0).to_vec();
    let all_x: Vec<Vec2> = select.iter().map(|&a| x[a]).collect();
    let order: Vec<usize> = (0..select.len()).collect();
    let mut scratch = Vec::new();
    let whole = atoms_to_nodes(&grid, &all_x, &avg_all, &m, &order, &mut scratch);
    let wanted = |n: usize| n.is_multiple_of(3);
    let weights: Vec<_> = all_x.iter().map(|&p| grid.hat_weights(p)).collect();
    let some: Vec<usize> = (0..select.len())
        .filter(|&k| weights[k].0[..weights[k].1].iter().any(|&(n, w)| w > 0.0 && wanted(n)))
        .collect();
    assert!(some.len() < select.len() && some.len() > select.len() / 2, "{} of {}", some.len(), select.len());
    let avg_some = averager.average_some(&x, &v, &select, 1.2 * R0, &some).to_vec();
    for (&k, u) in some.iter().zip(&avg_some) {
        assert_eq!(u.to_array().map(f64::to_bits), avg_all[k].to_array().map(f64::to_bits), "average of atom {k}");
    }
    let atoms = some.iter().zip(&avg_some).map(|(&k, &u)| (all_x[k], u, m[k], &weights[k]));
    let part = fit_nodes(&grid, atoms, wanted, &mut scratch);
    let expected: Vec<(usize, Vec2)> = whole.iter().copied().filter(|&(n, _)| wanted(n)).collect();
    assert!(expected.len() > 100, "{} nodes", expected.len());
    assert_eq!(part.len(), expected.len());
    for ((n, u), (n0, u0)) in part.iter().zip(&expected) {
        assert_eq!(n, n0);
        assert_eq!(u.to_array().map(f64::to_bits), u0.to_array().map(f64::to_bits), "node {n}");
    }
}
