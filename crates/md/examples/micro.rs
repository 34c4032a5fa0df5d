use nanoindent_core::Vec2;
use nanoindent_md::*;
use std::time::Instant;
fn main() {
    let eam = Eam::load("tests/data/potentials/Cu_u3.eam").unwrap();
    let lat = cauchy_born::lattice_properties(&eam).lattice();
    let bx = SimBox::new(Vec2::ZERO, Vec2::new(200.0 * lat.r0_a, 200.0 * lat.row_spacing()), [true, true]);
    let mut atoms = Atoms::new(lat.block(200, 200), eam.mass_amu);
    velocity::create_velocities(&mut atoms, 300.0, 1);
    let mut sys = MdSystem::new(atoms, bx, eam.clone(), 1.0, 0.002).unwrap();
    for _ in 0..50 { sys.step().unwrap(); }
    let x = &sys.atoms.x; let nl = &sys.nlist; let n = x.len();
    let cutsq = eam.cutoff_sq();
    let mut rho = vec![0.0f64; n];
    // flat arrays without image shifts (timing only)
    let mut offs = vec![0u32]; let mut js: Vec<u32> = Vec::new();
    for i in 0..n { for &e in nl.entries(i) { js.push(e & ((1<<28)-1)); } offs.push(js.len() as u32); }
    for variant in 0..10 {
        if variant >= 8 {
            let t = Instant::now();
            let reps = 100;
            for _ in 0..reps {
                for i in 0..n {
                    let xi = x[i];
                    let mut ri = 0.0;
                    for &j in &js[offs[i] as usize..offs[i+1] as usize] {
                        let d = xi - x[j as usize];
                        let rsq = d.length_squared();
                        if variant == 8 { ri += rsq; } else {
                            let m = f64::from(u8::from(rsq < cutsq));
                            ri += eam.density(rsq.sqrt()) * m;
                        }
                    }
                    rho[i] = ri;
                }
            }
            let dt = t.elapsed().as_secs_f64() / reps as f64;
            println!("variant {variant}: {:.2} ns/pair  (sum {})", dt * 1e9 / nl.pair_count() as f64, rho.iter().sum::<f64>());
            continue;
        }
        let t = Instant::now();
        let reps = 100;
        for _ in 0..reps {
            rho.iter_mut().for_each(|r| *r = 0.0);
            for i in 0..n {
                let xi = x[i];
                let mut ri = 0.0;
                for &e in nl.entries(i) {
                    let (j, shift) = nl.decode(e);
                    let d = xi - (x[j] + shift);
                    let rsq = d.length_squared();
                    if variant >= 6 {
                        let m = f64::from(u8::from(rsq < cutsq));
                        let f = eam.density(rsq.sqrt()) * m;
                        ri += f;
                        if variant == 6 { rho[j] += f; }
                    } else if rsq < cutsq {
                        let f = match variant {
                            0 => eam.density(rsq.sqrt()),
                            1 => eam.density(rsq.sqrt()),
                            2 => eam.density(rsq),
                            3 => rsq.sqrt(),
                            _ => rsq,
                        };
                        ri += f;
                        if variant != 1 && variant != 5 { rho[j] += f; }
                    }
                }
                rho[i] += ri;
            }
        }
        let dt = t.elapsed().as_secs_f64() / reps as f64;
        println!("variant {variant}: {:.2} ns/pair  (sum {})", dt * 1e9 / nl.pair_count() as f64, rho.iter().sum::<f64>());
    }
}
