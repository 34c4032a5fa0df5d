//! Per-pass timing of the EAM force evaluation (density, embedding, force) on the 40,000-atom
//! Cu_u3 crystal of `bench md`. Run from the repository root:
//! `RAYON_NUM_THREADS=1 cargo run --release -p nanoindent-md --example prof`.

use nanoindent_core::Vec2;
use nanoindent_md::*;
use std::time::Instant;
fn main() {
    let eam = Eam::load("tests/data/potentials/Cu_u3.eam").unwrap();
    let lat = cauchy_born::lattice_properties(&eam).lattice();
    let bx = SimBox::new(Vec2::ZERO, Vec2::new(200.0 * lat.r0_a, 200.0 * lat.row_spacing()), [true, true]);
    let mut atoms = Atoms::new(lat.block(200, 200), eam.mass_amu);
    velocity::create_velocities(&mut atoms, 300.0, 1);
    let mut sys = MdSystem::new(atoms, bx, eam, 1.0, 0.002).unwrap();
    for _ in 0..50 {
        sys.step().unwrap();
    }
    let mut best = [f64::MAX; 4];
    for _ in 0..10 {
        sys.forces.pass_seconds = [0.0; 3];
        let n = 20;
        let t = Instant::now();
        for _ in 0..n {
            sys.step().unwrap();
        }
        let ts = t.elapsed().as_secs_f64() / n as f64;
        let p = sys.forces.pass_seconds;
        let v = [ts, p[0] / n as f64, p[1] / n as f64, p[2] / n as f64];
        for k in 0..4 {
            best[k] = best[k].min(v[k]);
        }
    }
    let a = 40000.0 / 1e9;
    println!(
        "min ns/atom: step {:.1} density {:.1} embed {:.1} force {:.1}",
        best[0] / a,
        best[1] / a,
        best[2] / a,
        best[3] / a
    );
}
