//! Energies, forces and per-atom virials against LAMMPS (`pair_style eam` / `eam/alloy`) on the
//! reference configurations of `tests/data/lammps` (made by `make_reference.sh` from the committed
//! LAMMPS inputs): a perturbed crystal, a free surface, a vacancy, a free cluster and a compressed
//! crystal, for Cu_u3 (funcfl), Mishin (setfl) and the built-in ZJW04 (written as setfl for LAMMPS).

mod common;
use nanoindent_core::Vec2;
use nanoindent_core::units::EV_PER_A3_TO_BAR;
use nanoindent_md::cauchy_born::energy_and_stress;
use nanoindent_md::{Atoms, Eam, EamForces, ForceOptions, NeighborList, SimBox};

/// LAMMPS's metal-unit conversion of eV/Å³ to bar (`nktv2p`), used by `compute stress/atom`.
const NKTV2P: f64 = 1.6021765e6;

const POTENTIALS: [(&str, &str); 3] =
    [("u3", "Cu_u3.eam"), ("mishin", "Cu_mishin1.eam.alloy"), ("zjw04", "builtin:Cu-zjw04")];
const CONFIGS: [&str; 5] = ["perturbed", "surface", "vacancy", "cluster", "compressed"];

fn load(file: &str) -> Eam {
    Eam::load(&common::potential(file)).unwrap()
}

#[test]
fn forces_energies_and_virials_match_lammps() {
    assert!((NKTV2P / EV_PER_A3_TO_BAR - 1.0).abs() < 1e-6);
    for (tag, file) in POTENTIALS {
        let eam = load(file);
        for config in CONFIGS {
            let path = common::data_dir().join(format!("lammps/ref_{config}_{tag}.dump"));
            let mut frame = nanoindent_io::lammps_dump::read(&path).unwrap().remove(0);
            frame.sort_by_id();
            let col = |c: &str| frame.column(c).unwrap();
            let (x, y) = (col("x"), col("y"));
            let pos: Vec<Vec2> = x.iter().zip(&y).map(|(a, b)| Vec2::new(*a, *b)).collect();
            let periodic = [frame.boundary[0] == "pp", frame.boundary[1] == "pp"];
            let bx = SimBox::new(
                Vec2::new(frame.bounds[0].0, frame.bounds[1].0),
                Vec2::new(frame.bounds[0].1, frame.bounds[1].1),
                periodic,
            );
            let mut atoms = Atoms::new(pos, eam.mass_amu);
            let mut nl = NeighborList::new(eam.cutoff_a, 0.3);
            nl.build(&mut atoms.x, &bx).unwrap();
            let mut ff = EamForces::new(eam.clone());
            let e = ff.compute(&mut atoms, &nl, ForceOptions { per_atom_energy: true, per_atom_virial: true });
            let (fx, fy, pe) = (col("fx"), col("fy"), col("c_pe"));
            let (sxx, syy, sxy) = (col("c_s[1]"), col("c_s[2]"), col("c_s[4]"));
            let n = atoms.len();
            let e_ref: f64 = pe.iter().sum();
            assert!((e - e_ref).abs() < 1e-8 * n as f64, "{tag}/{config}: total {e} vs {e_ref}");
            let mut worst = (0.0f64, 0.0f64, 0.0f64);
            for k in 0..n {
                worst.0 = worst.0.max((atoms.f[k].x - fx[k]).abs()).max((atoms.f[k].y - fy[k]).abs());
                worst.1 = worst.1.max((atoms.energy[k] - pe[k]).abs());
                let v = atoms.virial[k];
                let dv = [(v.xx, sxx[k]), (v.yy, syy[k]), (v.xy, sxy[k])]
                    .iter()
                    .map(|(ours, theirs)| (ours - theirs / NKTV2P).abs())
                    .fold(0.0, f64::max);
                worst.2 = worst.2.max(dv);
            }
            eprintln!(
                "{tag}/{config}: {n} atoms, max |Δf| {:.1e} eV/Å, |Δe| {:.1e} eV, |Δvirial| {:.1e} eV",
                worst.0, worst.1, worst.2
            );
            assert!(worst.0 < 1e-6, "{tag}/{config}: force differs by {}", worst.0);
            assert!(worst.1 < 1e-8, "{tag}/{config}: per-atom energy differs by {}", worst.1);
            assert!(worst.2 < 1e-6, "{tag}/{config}: per-atom virial differs by {}", worst.2);
        }
    }
}

/// Reads `name` (whitespace columns, `#` comments).
fn table(name: &str) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(common::data_dir().join("lammps").join(name)).unwrap();
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| l.split_whitespace().map(|w| w.parse().unwrap()).collect())
        .collect()
}

#[test]
fn splines_match_lammps_on_a_dimer_scan() {
    // E(r) = 2 F(f(r)) + φ(r) and the force on one atom, from 1 Å to beyond the cutoff
    for (tag, file) in POTENTIALS {
        let eam = load(file);
        let rows = table(&format!("dimer_{tag}.txt"));
        assert_eq!(rows.len(), 470);
        let bx = SimBox::new(Vec2::splat(-20.0), Vec2::splat(20.0), [false, false]);
        let (mut de, mut df) = (0.0f64, 0.0f64);
        for row in rows {
            let mut atoms = Atoms::new(vec![Vec2::ZERO, Vec2::new(row[0], 0.0)], eam.mass_amu);
            let mut nl = NeighborList::new(eam.cutoff_a, 0.3);
            nl.build(&mut atoms.x, &bx).unwrap();
            let e = EamForces::new(eam.clone()).compute(&mut atoms, &nl, ForceOptions::default());
            de = de.max((e - row[1]).abs() / row[1].abs().max(1.0));
            df = df.max((atoms.f[0].x - row[2]).abs() / row[2].abs().max(1.0));
        }
        eprintln!("{tag}: dimer max relative |ΔE| {de:.1e}, |Δf| {df:.1e}");
        assert!(de < 1e-10 && df < 1e-10, "{tag}: dimer energy {de}, force {df}");
    }
}

#[test]
fn embedding_spline_matches_lammps_on_lattice_scans() {
    // the perfect lattice at spacings 2.0–3.2 Å spans a wide range of host densities
    for (tag, file) in POTENTIALS {
        let eam = load(file);
        let mut worst = 0.0f64;
        for row in table(&format!("scale_{tag}.txt")) {
            let (e, _, _) = energy_and_stress(&eam, row[0], nanoindent_core::Mat2::IDENTITY);
            worst = worst.max((e - row[1]).abs());
        }
        eprintln!("{tag}: lattice-scan max |ΔE| {worst:.1e} eV/atom");
        assert!(worst < 1e-10, "{tag}: {worst}");
    }
}
