//! The pure-MD indentation against LAMMPS `fix indent` on the same model (tests/data/lammps/indent:
//! the LAMMPS input, its output and our scenario), and the force-based contact against the
//! repulsive potential (paper Fig. 6).

use nanoindent_core::analysis::first_load_drop;
use nanoindent_core::units::EV_PER_A_TO_NN;
use std::path::{Path, PathBuf};
use std::process::Command;

fn data(p: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/data").join(p)
}

/// Runs the comparison scenario with `sets`; returns (depth Å, load nN) rows.
fn run(tag: &str, sets: &[&str]) -> Vec<(f64, f64)> {
    let out = std::env::temp_dir().join(format!("nanoindent-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_nanoindent"));
    cmd.arg("run").arg(data("lammps/indent/nanoindent.toml")).arg("--out").arg(&out);
    for s in sets {
        cmd.args(["--set", s]);
    }
    let o = cmd.output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = read_csv(&out.join("load_depth.csv"));
    std::fs::remove_dir_all(&out).ok();
    rows
}

fn read_csv(p: &Path) -> Vec<(f64, f64)> {
    let text = std::fs::read_to_string(p).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let (d, l) =
        (head.iter().position(|c| *c == "depth_A").unwrap(), head.iter().position(|c| *c == "load_nN").unwrap());
    lines
        .map(|line| {
            let w: Vec<f64> = line.split(',').map(|v| v.parse().unwrap()).collect();
            (w[d], w[l])
        })
        .collect()
}

fn drop_at(curve: &[(f64, f64)]) -> usize {
    let d: Vec<f64> = curve.iter().map(|p| p.0).collect();
    let l: Vec<f64> = curve.iter().map(|p| p.1).collect();
    first_load_drop(&d, &l).expect("the curve has a load drop")
}

#[test]
fn load_depth_curve_matches_lammps_fix_indent_up_to_the_first_drop() {
    let lammps: Vec<(f64, f64)> = std::fs::read_to_string(data("lammps/indent/lammps_indent.txt"))
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| {
            let w: Vec<f64> = l.split_whitespace().map(|v| v.parse().unwrap()).collect();
            (w[1], w[2] * EV_PER_A_TO_NN)
        })
        .skip(1) // step 0; our rows start at the first output interval
        .collect();
    let ours = run("vs-lammps", &[]);
    let k_drop = drop_at(&lammps);
    let (d_ref, d_ours) = (lammps[k_drop].0, ours[drop_at(&ours)].0);
    eprintln!("first load drop: LAMMPS {d_ref:.3} Å, ours {d_ours:.3} Å");
    assert!((d_ref - d_ours).abs() <= 0.3, "first drop at {d_ours} Å, LAMMPS at {d_ref} Å");
    let mut worst: f64 = 0.0;
    for (a, b) in ours.iter().zip(&lammps).take(k_drop + 1) {
        assert!((a.0 - b.0).abs() < 1e-6, "depths must line up: {} vs {}", a.0, b.0);
        let rel = (a.1 - b.1).abs() / b.1.abs().max(0.05);
        worst = worst.max(rel);
    }
    eprintln!("largest load difference up to the first drop: {:.2e} of the load", worst);
    assert!(worst < 0.01, "loads differ by {worst} of the LAMMPS load");
}

#[test]
fn force_based_contact_agrees_with_the_repulsive_potential_in_the_elastic_regime() {
    let force = run("contact-force", &["indenter.contact=\"force\""]);
    let pot = run("contact-k100", &["indenter.stiffness_eV_per_A3=100"]);
    let end = drop_at(&force).min(drop_at(&pot));
    let mut worst: f64 = 0.0;
    for (a, b) in force.iter().zip(&pot).take(end + 1) {
        if a.0 >= 1.0 {
            worst = worst.max((a.1 - b.1).abs() / b.1);
        }
    }
    eprintln!("force-based vs K = 100 eV/Å³: largest difference {worst:.3} from 1 Å to {:.2} Å", force[end].0);
    assert!(worst < 0.10, "elastic loading curves differ by {worst}");
}
