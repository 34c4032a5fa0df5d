//! The command-line contracts: `lattice`, `forces`, `potential`, `bench md`, output to a reader
//! that goes away, and a launch as several MPI processes of a build without MPI.

use std::path::PathBuf;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_nanoindent"))
}

fn data(p: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/data").join(p)
}

fn json(out: &std::process::Output) -> serde_json::Value {
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn lattice_prints_the_relaxed_lattice() {
    let v = json(&bin().args(["lattice", "--potential", "builtin:Cu-zjw04"]).output().unwrap());
    for k in ["r0_A", "energy_eV", "C11", "C12", "C66", "C11_N_per_m", "C12_N_per_m", "C66_N_per_m", "nu"] {
        assert!(v[k].is_f64(), "missing {k}");
    }
    assert!((v["r0_A"].as_f64().unwrap() - 2.44793).abs() < 1e-4);
    let c11 = v["C11"].as_f64().unwrap();
    assert!((v["C11_N_per_m"].as_f64().unwrap() / c11 - 16.02176634).abs() < 1e-9);
    let nu = v["C12"].as_f64().unwrap() / (c11 + v["C12"].as_f64().unwrap());
    assert!((v["nu"].as_f64().unwrap() - nu).abs() < 1e-15);
    let u3 = json(&bin().args(["lattice", "--potential"]).arg(data("potentials/Cu_u3.eam")).output().unwrap());
    assert!((u3["r0_A"].as_f64().unwrap() - 2.46052).abs() < 1e-4);
}

#[test]
fn output_cut_short_by_its_reader_is_not_an_error() {
    // `nanoindent lattice … | head -c 1`: the reader goes away after one byte
    use std::io::Read;
    let mut child = bin()
        .args(["lattice", "--potential", "builtin:Cu-zjw04"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let mut err = String::new();
    child.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    let status = child.wait().unwrap();
    assert!(status.success() && !err.contains("panicked"), "{status}: {err}");
}

#[test]
fn forces_round_trips_extended_xyz_and_matches_lammps() {
    // the LAMMPS reference "surface" configuration, written as extended XYZ
    let mut frame = nanoindent_io::lammps_dump::read(&data("lammps/ref_surface_u3.dump")).unwrap().remove(0);
    frame.sort_by_id();
    let (x, y) = (frame.column("x").unwrap(), frame.column("y").unwrap());
    let (lx, ly) = (frame.bounds[0].1 - frame.bounds[0].0, frame.bounds[1].1 - frame.bounds[1].0);
    let mut text = format!(
        "{}\nLattice=\"{lx} 0 0 0 {ly} 0 0 0 1\" Origin=\"{} {} -0.5\" Properties=species:S:1:pos:R:3 pbc=\"T F T\"\n",
        x.len(),
        frame.bounds[0].0,
        frame.bounds[1].0
    );
    for k in 0..x.len() {
        text.push_str(&format!("Cu {:.17} {:.17} 0.25\n", x[k], y[k]));
    }
    let dir = std::env::temp_dir().join(format!("nanoindent-forces-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (inp, outp) = (dir.join("in.xyz"), dir.join("out.xyz"));
    std::fs::write(&inp, text).unwrap();
    let out = bin()
        .args(["forces", "--potential"])
        .arg(data("potentials/Cu_u3.eam"))
        .arg("--input")
        .arg(&inp)
        .arg("--output")
        .arg(&outp)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let total: f64 = String::from_utf8_lossy(&out.stdout).trim().parse().unwrap();
    let e_ref: f64 = frame.column("c_pe").unwrap().iter().sum();
    assert!((total - e_ref).abs() < 1e-8, "{total} vs {e_ref}");
    let written = std::fs::read_to_string(&outp).unwrap();
    let header = written.lines().nth(1).unwrap();
    assert!(header.contains("forces:R:3") && header.contains("energies:R:1"), "{header}");
    let fx = frame.column("fx").unwrap();
    for (k, line) in written.lines().skip(2).enumerate() {
        let w: Vec<f64> = line.split_whitespace().skip(1).map(|s| s.parse().unwrap()).collect();
        assert!((w[3] - fx[k]).abs() < 1e-6, "atom {k}");
        assert_eq!(w[2], 0.25, "z is kept as given");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn forces_reports_a_bad_input_clearly() {
    let dir = std::env::temp_dir().join(format!("nanoindent-badxyz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let inp = dir.join("bad.xyz");
    std::fs::write(&inp, "2\nProperties=species:S:1:pos:R:3\nCu 0 0 0\nCu 1.0 oops 0\n").unwrap();
    let out = bin().args(["forces", "--input"]).arg(&inp).arg("--output").arg(dir.join("o.xyz")).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.xyz, line 4") && err.contains("'oops'"), "{err}");
    let out = bin().args(["lattice", "--potential", "/no/such/file.eam"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/no/such/file.eam"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bench_md_prints_one_json_line() {
    let out =
        bin().args(["--threads", "1", "bench", "md", "--nx", "20", "--ny", "20", "--steps", "20"]).output().unwrap();
    let v = json(&out);
    assert_eq!(v["atoms"].as_u64(), Some(400));
    assert_eq!(v["steps"].as_u64(), Some(20));
    assert!(v["seconds"].as_f64().unwrap() > 0.0);
    assert!(v["atom_steps_per_s"].as_f64().unwrap() > 0.0);
    let out = bin().args(["bench", "md", "--ny", "21"]).output().unwrap();
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("even"));
}

#[test]
fn bench_gimp_prints_one_json_line() {
    let v = json(&bin().args(["--threads", "1", "bench", "gimp", "--cells", "20", "--steps", "5"]).output().unwrap());
    assert_eq!(v["points"].as_u64(), Some(1600));
    assert!(v["point_updates_per_s"].as_f64().unwrap() > 0.0);
}

#[test]
fn the_written_builtin_potential_reads_back_identically() {
    let dir = std::env::temp_dir().join(format!("nanoindent-pot-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("zjw.eam.alloy");
    assert!(bin().args(["potential", "--write"]).arg(&f).status().unwrap().success());
    let a = json(&bin().args(["lattice", "--potential", "builtin:Cu-zjw04"]).output().unwrap());
    let b = json(&bin().args(["lattice", "--potential"]).arg(&f).output().unwrap());
    assert_eq!(a["C11"], b["C11"]);
    assert_eq!(a["r0_A"], b["r0_A"]);
    // and it is the file the LAMMPS references were made with
    assert_eq!(std::fs::read(&f).unwrap(), std::fs::read(data("lammps/Cu_zjw04_builtin.eam.alloy")).unwrap());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
#[cfg(not(feature = "mpi"))]
fn a_build_without_mpi_refuses_to_be_one_of_several_mpi_processes() {
    // as mpirun would start it (each process would otherwise run the whole scenario alone)
    let default = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/default.toml");
    let o = bin()
        .arg("check")
        .arg(&default)
        .env("OMPI_COMM_WORLD_SIZE", "2")
        .env("OMPI_COMM_WORLD_LOCAL_SIZE", "2")
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("this build has no MPI") && err.contains("--features mpi"), "{err}");
    // one process of one is a serial run
    let o = bin().arg("check").arg(&default).env("OMPI_COMM_WORLD_SIZE", "1").output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}
