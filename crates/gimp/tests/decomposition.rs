//! A GIMP model shared among processes (played by threads) gives the bits of one process: points
//! moving across the stripes the processes own, into finer levels (where they split) and across
//! level interfaces, with prescribed nodes whose points take the grid velocity, and under a rigid
//! indenter.

use nanoindent_core::Vec2;
use nanoindent_core::comm::{Comm, ThreadGroup};
use nanoindent_gimp::{Grid, GridShape, LinearElastic, Points, Solver};
use std::sync::Arc;

/// The 2D lattice of the built-in ZJW04 Cu: C11, C12, C66 (eV/Å²) and density m/A (amu/Å²).
fn copper() -> LinearElastic {
    let area = 0.5 * 3f64.sqrt() * 2.44793f64.powi(2);
    LinearElastic { c11: 5.17680, c12: 2.78109, c66: 1.19786, density: 63.546 / area }
}

/// A block 0–48 × 0–40 Å on a free three-level grid (cells of 4, 2 and 1 Å) whose interfaces cross
/// it, moving in a swirl of up to about 12 Å/ps, with a patch of prescribed nodes in the finest
/// level.
fn swirling_block() -> Solver {
    block_with_rows_above(0)
}

/// The swirling block with `rows` more rows of coarsest cells of block and grid above it: a
/// part of the block far from the finer levels.
fn block_with_rows_above(rows: usize) -> Solver {
    let base = GridShape { origin: Vec2::new(-8.0, -8.0), h: 4.0, nx: 17, ny: 16 + rows, periodic: [false, false] };
    let regions = [(Vec2::new(8.0, 8.0), Vec2::new(36.0, 48.0)), (Vec2::new(14.0, 16.0), Vec2::new(28.0, 44.0))];
    let mut grid = Grid::refined(base, &regions).unwrap();
    let patch = |x: Vec2| (18.0..=21.0).contains(&x.x) && (22.0..=25.0).contains(&x.y);
    grid.fix_where(|x| patch(x) && x.x.fract() == 0.0 && x.y.fract() == 0.0);
    let pic: Vec<bool> = (0..grid.node_count()).map(|n| grid.fixed[n]).collect();
    for n in 0..grid.node_count() {
        if grid.fixed[n] {
            grid.fixed_velocity[n] = Vec2::new(1.5, -2.5);
        }
    }
    let top = 40.0 + 4.0 * rows as f64;
    let points = Points::fill_rectangle(Vec2::ZERO, Vec2::new(48.0, top), 4.0, 2, copper().density);
    let mut s = Solver::new(grid, points, copper());
    s.pic_nodes = pic;
    s.refine_points();
    for (k, v) in s.points.v.iter_mut().enumerate() {
        let x = s.points.x[k];
        *v = Vec2::new(8.0 * (x.y / 9.0).sin(), -6.0 + 6.0 * (x.x / 11.0).cos()) + Vec2::new((k as f64).sin(), 0.0);
    }
    s
}

/// Every point's numbers, the grid velocities at `read` after each step, the share of the
/// points this process computed in the first step, and the most read nodes whose velocities
/// alone it received in a step.
type Outcome = (Vec<Vec<f64>>, Vec<Vec<Vec2>>, f64, usize);

/// Nodes a reader outside the solver names: every `k`th node.
fn read_nodes(s: &Solver, k: usize) -> Vec<u32> {
    (0..s.grid.node_count() as u32).step_by(k).collect()
}

/// `nodes` as one flag per node of `s`.
fn flags(s: &Solver, nodes: &[u32]) -> Vec<bool> {
    let mut f = vec![false; s.grid.node_count()];
    for &n in nodes {
        f[n as usize] = true;
    }
    f
}

/// The block with `rows` more rows (`block_with_rows_above`) over `steps` steps, every `k`th
/// node read.
fn run(comm: Option<Arc<dyn Comm>>, steps: usize, rows: usize, k: usize) -> Outcome {
    let mut s = block_with_rows_above(rows);
    if let Some(c) = comm {
        assert!(s.share_among(c, false), "the block can be shared");
    }
    let read = read_nodes(&s, k);
    let read_flags = flags(&s, &read);
    if let Some(share) = s.share.as_mut() {
        *share.read_nodes_mut() = read_flags;
    }
    let dt = 0.4 * s.stable_dt();
    let mut velocities = Vec::new();
    let (mut computed, mut velocity_only) = (1.0, 0);
    for k in 0..steps {
        s.step(dt);
        if let Some(share) = &s.share {
            if k == 0 {
                computed = share.computed_points() as f64 / s.points.len() as f64;
            }
            velocity_only = velocity_only.max(share.read_velocities().len());
        }
        velocities.push(read.iter().map(|&n| s.grid.velocity[n as usize]).collect());
        if k % 17 == 5 {
            // (an output in the middle: the steps after it share the work again)
            s.synchronize_points();
        }
    }
    let points = every_point(&mut s);
    (points, velocities, computed, velocity_only)
}

/// Every point's numbers (`Points::pack`), gathered from the processes that hold them.
fn every_point(s: &mut Solver) -> Vec<Vec<f64>> {
    s.synchronize_points();
    (0..s.points.len())
        .map(|p| {
            let mut out = Vec::new();
            s.points.pack(p, &mut out);
            out
        })
        .collect()
}

fn on_processes(size: usize, steps: usize, rows: usize, k: usize) -> Vec<Outcome> {
    on_threads(size, |c| run(Some(c), steps, rows, k))
}

/// `work` on each of `size` processes played by threads, its results in rank order.
fn on_threads<T: Send>(size: usize, work: impl Fn(Arc<dyn Comm>) -> T + Sync) -> Vec<T> {
    let work = &work;
    std::thread::scope(|sc| {
        let handles: Vec<_> =
            ThreadGroup::new(size).into_iter().map(|c| sc.spawn(move || work(Arc::new(c) as Arc<dyn Comm>))).collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    })
}

#[test]
fn two_three_and_four_processes_give_the_bits_of_one() {
    let steps = 250;
    let serial = run(None, steps, 0, 7);
    let start = swirling_block();
    assert!(serial.0.len() > start.points.len(), "points must split on the way");
    let moved = serial.0.iter().zip(&start.points.x).map(|(p, x)| (Vec2::new(p[0], p[1]) - *x).length());
    let most = moved.fold(0.0, f64::max);
    assert!(most > 5.0, "points must cross stripes of four rows: {most} Å");
    for size in [2, 3, 4] {
        for (rank, r) in on_processes(size, steps, 0, 7).iter().enumerate() {
            assert!(r.2 < 0.85, "{size} processes, rank {rank} computed {:.0} % of the points", 100.0 * r.2);
            assert_eq!(r.0.len(), serial.0.len(), "{size} processes, rank {rank}: number of points");
            for (p, (a, b)) in r.0.iter().zip(&serial.0).enumerate() {
                assert!(a == b, "{size} processes, rank {rank}: point {p}\n{a:?}\n{b:?}");
            }
            for (k, (a, b)) in r.1.iter().zip(&serial.1).enumerate() {
                assert!(a == b, "{size} processes, rank {rank}: grid velocities at the read nodes after step {k}");
            }
        }
    }
}

#[test]
fn read_nodes_that_no_other_process_reads_get_their_owners_velocities() {
    // a taller block, whose upper part lies far from the finer levels and from the cut, every
    // node read: the nodes of one process's points alone reach the other by their velocities
    let (steps, rows) = (60, 14);
    let serial = run(None, steps, rows, 1);
    let parts = on_processes(2, steps, rows, 1);
    let alone: Vec<usize> = parts.iter().map(|r| r.3).collect();
    assert!(alone.iter().any(|&n| n > 50), "nodes handed by their velocities alone: {alone:?}");
    for (rank, r) in parts.iter().enumerate() {
        for (k, (a, b)) in r.1.iter().zip(&serial.1).enumerate() {
            assert!(a == b, "rank {rank}: grid velocities at the read nodes after step {k}");
        }
        assert!(r.0 == serial.0, "rank {rank}: points");
    }
}

#[test]
fn node_values_go_from_their_owners_to_all() {
    let value = |n: u32| Vec2::new(n as f64, -0.5 * n as f64);
    let results: Vec<Vec<Vec2>> = std::thread::scope(|sc| {
        let handles: Vec<_> = ThreadGroup::new(3)
            .into_iter()
            .map(|c| {
                sc.spawn(move || {
                    let mut s = swirling_block();
                    let rank = c.rank() as f64;
                    assert!(s.share_among(Arc::new(c), false));
                    // every process starts from its own numbers; the owners' reach all
                    let mut values = vec![Vec2::splat(rank); s.grid.node_count()];
                    let nodes: Vec<u32> = (0..s.grid.node_count() as u32).filter(|n| n % 5 == 2).collect();
                    for &n in &nodes {
                        values[n as usize] = value(n) * (1.0 + rank);
                    }
                    s.share.as_mut().unwrap().share_node_values(&nodes, &mut values);
                    nodes.iter().map(|&n| values[n as usize]).collect()
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert!(results.windows(2).all(|w| w[0] == w[1]), "the processes disagree on the shared values");
}

/// Every point's numbers at the end and the stresses (`Solver::stresses_at`) at places across
/// the grid after every step, of the swirling block with its nodal stresses tracked over
/// `steps` steps; at step `edit_at` every point is moved by a smooth field of up to 3 Å and
/// takes a stress ([`Solver::edit_points`]), as a dislocation passed into the continuum does.
fn run_with_stresses(comm: Option<Arc<dyn Comm>>, steps: usize, edit_at: usize) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let mut s = swirling_block();
    s.track_nodal_stress = true;
    if let Some(c) = comm {
        assert!(s.share_among(c, false), "the block can be shared with its nodal stresses tracked");
    }
    // (inside, across the level interfaces and beyond the block's edges)
    let places: Vec<Vec2> =
        (0..23).flat_map(|i| (0..21).map(move |j| Vec2::new(-3.0 + 2.5 * i as f64, -3.0 + 2.4 * j as f64))).collect();
    let dt = 0.4 * s.stable_dt();
    let (mut stresses, mut out) = (Vec::new(), Vec::new());
    for k in 0..steps {
        if k == edit_at {
            s.edit_points(|p| {
                for q in 0..p.len() {
                    let x = p.x[q];
                    p.x[q] += Vec2::new(3.0 * (x.y / 13.0).sin(), 2.0 * (x.x / 7.0).cos());
                    p.stress[q] += nanoindent_core::Sym2 { xx: 0.01 * x.x.sin(), yy: 0.0, xy: 0.02 * x.y.cos() };
                }
            });
        }
        s.step(dt);
        s.stresses_at(&places, &mut out);
        stresses.push(out.iter().flat_map(|t| [t.xx, t.yy, t.xy]).collect());
    }
    let points = every_point(&mut s);
    (points, stresses)
}

#[test]
fn shared_stresses_at_places_and_edited_points_are_the_bits_of_one_process() {
    let (steps, edit_at) = (90, 40);
    let serial = run_with_stresses(None, steps, edit_at);
    let nonzero = serial.1.last().unwrap().iter().filter(|v| v.abs() > 1e-6).count();
    assert!(nonzero > 500, "the places must see stress: {nonzero} nonzero components");
    for size in [2, 3] {
        let parts = on_threads(size, |c| run_with_stresses(Some(c), steps, edit_at));
        for (rank, r) in parts.iter().enumerate() {
            for (k, (a, b)) in r.1.iter().zip(&serial.1).enumerate() {
                assert!(a == b, "{size} processes, rank {rank}: stresses at the places after step {k}");
            }
            assert!(r.0 == serial.0, "{size} processes, rank {rank}: points");
        }
    }
}

/// The masses after each of `steps` steps at every third node of the taller block's upper part
/// (far from the finer levels and the cut), on every process, those nodes handed over if
/// `hand_over`.
fn masses_up_top(comm: Option<Arc<dyn Comm>>, steps: usize, hand_over: bool) -> Vec<Vec<f64>> {
    let mut s = block_with_rows_above(14);
    if let Some(c) = comm {
        assert!(s.share_among(c, false));
    }
    let nodes: Vec<usize> = (0..s.grid.node_count()).step_by(3).filter(|&n| s.grid.node_position(n).y > 70.0).collect();
    assert!(nodes.len() > 20, "nodes up top: {}", nodes.len());
    if hand_over {
        let mut flags = vec![false; s.grid.node_count()];
        nodes.iter().for_each(|&n| flags[n] = true);
        s.hand_over_nodes(&flags);
    }
    let dt = 0.4 * s.stable_dt();
    (0..steps)
        .map(|_| {
            s.step(dt);
            nodes.iter().map(|&n| s.grid.mass[n]).collect()
        })
        .collect()
}

#[test]
fn nodes_handed_over_have_their_masses_on_every_process() {
    let steps = 20;
    let serial = masses_up_top(None, steps, false);
    for hand_over in [true, false] {
        let parts: Vec<_> = std::thread::scope(|sc| {
            let handles: Vec<_> = ThreadGroup::new(2)
                .into_iter()
                .map(|c| sc.spawn(move || masses_up_top(Some(Arc::new(c) as Arc<dyn Comm>), steps, hand_over)))
                .collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        });
        let all_serial = parts.iter().all(|p| *p == serial);
        // (without the hand-over the process below holds none of those masses: the nodes are
        // out of its points' reach)
        assert_eq!(all_serial, hand_over, "with the hand-over: {hand_over}");
    }
}

/// The force on a cylinder (R = 12 Å) pressed at 20 Å/ps into the top of the swirling block
/// with `rows` more rows (`block_with_rows_above`), after every one of `steps` steps, and every
/// point's numbers at the end.
fn indented(comm: Option<Arc<dyn Comm>>, steps: usize, rows: usize) -> (Vec<[f64; 2]>, Vec<Vec<f64>>) {
    let mut s = block_with_rows_above(rows);
    if let Some(c) = comm {
        assert!(s.share_among(c, true), "the block can be shared with an indenter");
    }
    let dt = 0.4 * s.stable_dt();
    let velocity = Vec2::new(0.0, -20.0);
    let mut forces = Vec::new();
    for k in 0..steps {
        let tip = Vec2::new(22.0, 40.0 + 4.0 * rows as f64) + velocity * (dt * (k + 1) as f64);
        s.indenter = Some(nanoindent_gimp::RigidIndenter {
            shape: nanoindent_core::Shape::Cylinder { radius_a: 12.0 },
            tip,
            velocity,
        });
        s.step(dt);
        forces.push(s.indenter_force.to_array());
    }
    (forces, every_point(&mut s))
}

#[test]
fn an_indenter_on_a_shared_grid_feels_the_force_of_one_process() {
    let steps = 80;
    // on the finer levels (which the cut leaves whole here) and far above them, on the coarsest
    // level alone, whose top rows one process owns
    for rows in [0, 24] {
        let serial = indented(None, steps, rows);
        let pushing = serial.0.iter().filter(|f| f[1].abs() > 1e-3).count();
        assert!(pushing > steps / 2, "the indenter must push in most steps: {pushing} of {steps}");
        for size in [2, 3] {
            let parts = on_threads(size, |c| indented(Some(c), steps, rows));
            for (rank, r) in parts.iter().enumerate() {
                for (k, (a, b)) in r.0.iter().zip(&serial.0).enumerate() {
                    assert!(
                        a == b,
                        "{rows} rows, {size} processes, rank {rank}: force {a:?} against {b:?} after step {k}"
                    );
                }
                assert!(r.1 == serial.1, "{rows} rows, {size} processes, rank {rank}: points");
            }
        }
    }
}
