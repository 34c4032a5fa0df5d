//! `nanoindent check` on the config fixtures, and what `nanoindent run` leaves behind.

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_nanoindent"))
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn tmp(tag: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("nanoindent-run-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&p);
    p
}

/// Runs the default scenario into `out` with the overrides `sets`; panics if it fails.
fn run_default(out: &Path, sets: &[&str]) {
    let mut cmd = bin();
    // (the pure-MD paths: the default scenario is the three-scale model)
    cmd.arg("run").arg("--out").arg(out).args(["--set", "method=\"md\"", "--set", "workpiece.sides=\"periodic\""]);
    for s in sets {
        cmd.args(["--set", s]);
    }
    let o = cmd.output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn toml_files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    v
}

#[test]
fn good_configs_pass_check() {
    let files = toml_files(&root().join("tests/config/good"));
    assert!(files.len() >= 4);
    for f in files {
        let o = bin().arg("check").arg(&f).output().unwrap();
        assert!(o.status.success(), "{}: {}", f.display(), String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let size = v["atoms"].as_u64().or(v["points"].as_u64()).unwrap_or(0);
        assert!(size > 0 && v["steps"].as_u64().unwrap() > 0, "{}", f.display());
    }
}

#[test]
fn bad_configs_fail_with_their_message_and_write_nothing() {
    let files = toml_files(&root().join("tests/config/bad"));
    assert!(files.len() >= 10);
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        let expected =
            text.lines().next().unwrap().strip_prefix("# error: ").expect("first line: # error: TEXT").trim();
        let o = bin().arg("check").arg(&f).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{} was accepted", f.display());
        assert!(err.contains(expected), "{}: expected '{expected}' in:\n{err}", f.display());
        let out = tmp("bad");
        let o = bin().arg("run").arg(&f).arg("--out").arg(&out).output().unwrap();
        assert!(!o.status.success());
        assert!(!out.exists(), "{}: a refused run wrote {}", f.display(), out.display());
    }
}

#[test]
fn every_shipped_scenario_passes_check() {
    for f in toml_files(&root().join("scenarios")) {
        let o = bin().arg("check").arg(&f).output().unwrap();
        assert!(o.status.success(), "{}: {}", f.display(), String::from_utf8_lossy(&o.stderr));
    }
}

#[test]
fn a_run_leaves_its_files_and_never_overwrites() {
    let out = tmp("files");
    let small = [
        "workpiece.width_nm=12",
        "workpiece.height_nm=6",
        "indenter.radius_nm=2",
        "indenter.stages=[{velocity_m_per_s=72.0, to_depth_nm=0.4}, {velocity_m_per_s=-72.0, to_depth_nm=0.0}]",
        "output.dump_every_ps=1.0",
    ];
    run_default(&out, &small);
    for f in [
        "load_depth.csv",
        "thermo.csv",
        "atoms.lammpstrj",
        "load_depth.svg",
        "load_depth.png",
        "summary.json",
        "config.toml",
        "log.txt",
    ] {
        assert!(out.join(f).metadata().map(|m| m.len() > 0).unwrap_or(false), "missing {f}");
    }
    let csv = std::fs::read_to_string(out.join("load_depth.csv")).unwrap();
    assert!(csv.starts_with("step,time_ps,depth_A,load_nN,load_N_per_m"));
    for file in ["load_depth.csv", "thermo.csv"] {
        let text = std::fs::read_to_string(out.join(file)).unwrap();
        let n = text.lines().next().unwrap().split(',').count();
        assert!(text.lines().all(|l| l.split(',').count() == n), "{file}: rows and header differ in length");
    }
    let thermo = std::fs::read_to_string(out.join("thermo.csv")).unwrap();
    assert!(thermo.starts_with("step,time_ps,temperature_K,potential_eV,kinetic_eV"));
    let png = std::fs::read(out.join("load_depth.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    for k in ["max_load_nN", "first_load_drop", "atom_steps_per_s", "wall_time_s"] {
        assert!(s.get(k).is_some(), "summary lacks {k}");
    }
    assert!(s["max_load_nN"].as_f64().unwrap() > 0.0);
    // the force evaluations are a part of the time loop, and most of it
    let (forces, whole) = (s["eam_forces_wall_s"].as_f64().unwrap(), s["time_loop_wall_s"].as_f64().unwrap());
    assert!(forces > 0.2 * whole && forces < whole, "{forces} s of {whole} s");
    // the resolved config runs again as it is
    let o = bin().arg("check").arg(out.join("config.toml")).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // the dump has the columns OVITO needs
    let dump = std::fs::read_to_string(out.join("atoms.lammpstrj")).unwrap();
    assert!(dump.contains("ITEM: ATOMS id type x y z vx vy c_pe c_csp"));
    assert!(dump.matches("ITEM: TIMESTEP").count() >= 3);
    // a second run into the same folder is refused
    let o = bin().arg("run").arg("--out").arg(&out).args(["--set", "run.duration_ps=0.1"]).output().unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("never overwrites"));
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn a_continuum_run_writes_paraview_files_and_an_elastic_curve() {
    let out = tmp("gimp");
    let cfg = root().join("tests/config/good/gimp_continuum.toml");
    let o = bin().arg("run").arg(&cfg).arg("--out").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["load_depth.csv", "thermo.csv", "points.pvd", "points_000000.vtu", "summary.json", "load_depth.png"] {
        assert!(out.join(f).exists(), "missing {f}");
    }
    let pvd = std::fs::read_to_string(out.join("points.pvd")).unwrap();
    assert!(pvd.matches("<DataSet").count() >= 2);
    let vtu = std::fs::read_to_string(out.join("points_000000.vtu")).unwrap();
    for field in ["velocity_A_per_ps", "stress_eV_per_A2", "level"] {
        assert!(vtu.contains(field), "vtu lacks {field}");
    }
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["method"], "gimp");
    // loaded 5 Å into an elastic block: a positive load of the order of the MD one (a few nN)
    let max = s["max_load_nN"].as_f64().unwrap();
    assert!(max > 1.0 && max < 50.0, "max load {max}");
    std::fs::remove_dir_all(&out).ok();
}

/// Runs `cfg` with `--set` overrides into `out` and returns its summary.
fn run_summary(cfg: &std::path::Path, out: &std::path::Path, sets: &[&str]) -> serde_json::Value {
    let mut cmd = bin();
    cmd.arg("run").arg(cfg).arg("--out").arg(out);
    for s in sets {
        cmd.arg("--set").arg(s);
    }
    let o = cmd.output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn a_refined_continuum_splits_its_points_and_loads_like_the_uniform_one() {
    let cfg = root().join("tests/config/good/gimp_continuum.toml");
    let max_load = |out: &std::path::Path, sets: &[&str]| run_summary(&cfg, out, sets)["max_load_nN"].as_f64().unwrap();
    let (uniform, refined) = (tmp("gimp-uniform"), tmp("gimp-refined"));
    let p1 = max_load(&uniform, &[]);
    // three levels: cells of 9.8, 4.9 and 2.45 Å, the finest around the contact
    let p3 = max_load(
        &refined,
        &["gimp.levels=3", "gimp.cell_size_A=2.45", "gimp.refined_width_nm=6", "gimp.refined_depth_nm=3"],
    );
    assert!((p3 / p1 - 1.0).abs() < 0.15, "uniform {p1} nN, refined {p3} nN");
    // the Cauchy–Born continuum: the same constants at small strain, stiffer under compression
    let cb = tmp("gimp-cb");
    let pc = max_load(&cb, &["gimp.material=\"cauchy-born\""]);
    assert!(pc > p1 && pc < 1.15 * p1, "linear {p1} nN, Cauchy–Born {pc} nN");
    std::fs::remove_dir_all(&cb).ok();
    // the points of the finest level are in the output
    let vtu = std::fs::read_to_string(refined.join("points_000000.vtu")).unwrap();
    let level = vtu.split("Name=\"level\"").nth(1).unwrap().split("</DataArray>").next().unwrap();
    let levels: std::collections::BTreeSet<&str> = level.split_whitespace().skip(2).collect();
    assert!(levels.contains("0") && levels.contains("1") && levels.contains("2"), "{levels:?}");
    std::fs::remove_dir_all(&uniform).ok();
    std::fs::remove_dir_all(&refined).ok();
}

#[test]
fn a_discrete_dislocation_indentation_shows_load_drops_and_a_residual_depth() {
    let cfg = root().join("scenarios/dd_continuum_indent.toml");
    let summary = |out: &std::path::Path, sets: &[&str]| run_summary(&cfg, out, sets);
    let (plastic, elastic) = (tmp("dd-on"), tmp("dd-off"));
    let p = summary(&plastic, &[]);
    let e = summary(&elastic, &["dislocations.enabled=false"]);
    let d = &p["dislocations"];
    assert!(d["nucleations"].as_u64().unwrap() > 10, "{d}");
    assert!(d["exits"].as_u64().unwrap() > 0, "{d}");
    // plastic: a load drop, and the indenter leaves the surface before depth 0
    assert!(!p["first_load_drop"].is_null(), "{p}");
    let residual = p["residual_depth_A"].as_f64().unwrap();
    assert!(residual > 1.0, "residual depth {residual} Å");
    // elastic (the same run without dislocations): no drop before the plastic run's, and the
    // surface springs back
    let drop_p = p["first_load_drop"]["depth_A"].as_f64().unwrap();
    let drop_e = e["first_load_drop"]["depth_A"].as_f64().unwrap_or(f64::INFINITY);
    assert!(drop_e > drop_p, "elastic drop at {drop_e} Å, plastic at {drop_p} Å");
    let back = e["residual_depth_A"].as_f64().unwrap_or(0.0);
    assert!(back < 0.5 * residual, "elastic residual {back} Å");
    let csv = std::fs::read_to_string(plastic.join("dislocations.csv")).unwrap();
    assert!(csv.starts_with("time_ps,id,x_A,y_A,slip_deg,sign,state,glide_force_N_per_m\n"));
    assert!(csv.contains(",exited,"));
    assert!(plastic.join("dislocations.pvd").exists());
    // every exit and annihilation is an event in the log, with its time and place
    let log = std::fs::read_to_string(plastic.join("log.txt")).unwrap();
    let lines = |what: &str| log.lines().filter(|l| l.contains(what) && l.starts_with("t = ")).count() as u64;
    assert_eq!(lines("exited through the surface at ("), d["exits"].as_u64().unwrap(), "{log}");
    assert_eq!(lines("annihilated at ("), d["annihilations"].as_u64().unwrap(), "{log}");
    std::fs::remove_dir_all(&plastic).ok();
    std::fs::remove_dir_all(&elastic).ok();
}

#[test]
fn without_an_indenter_a_released_dislocation_glides_out_under_its_image_force() {
    let out = tmp("glide");
    let s = run_summary(&root().join("tests/config/good/dislocation_glide.toml"), &out, &[]);
    assert_eq!(s["dislocations"]["exits"], 1, "{s}");
    assert_eq!(s["max_load_nN"].as_f64().unwrap(), 0.0);
    let csv = std::fs::read_to_string(out.join("dislocations.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv.lines().skip(1).map(|l| l.split(',').collect()).collect();
    // held until 1 ps at its initial place (10, 8) nm, then gone up its 60° plane to the surface
    let at = |r: &Vec<&str>| (r[0].parse::<f64>().unwrap(), r[2].parse::<f64>().unwrap(), r[3].parse::<f64>().unwrap());
    let (t0, x0, y0) = at(&rows[0]);
    assert!(t0 < 1.0 && (x0 - 100.0).abs() < 1e-9 && (y0 - 80.0).abs() < 1e-9, "{:?}", rows[0]);
    let last = rows.last().unwrap();
    let (_, x1, y1) = at(last);
    assert_eq!(last[6], "exited");
    assert!(((y1 - y0) / (x1 - x0) - 3f64.sqrt()).abs() < 1e-9, "along 60°: {last:?}");
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn the_coupled_model_indents_like_pure_md() {
    let cfg = root().join("tests/config/good/coupled_small.toml");
    let (coupled, md) = (tmp("coupled"), tmp("coupled-md"));
    let sc = run_summary(&cfg, &coupled, &[]);
    let sm = run_summary(&cfg, &md, &["method=\"md\""]);
    assert_eq!(sc["method"], "coupled");
    let drop = |s: &serde_json::Value| s["first_load_drop"]["depth_A"].as_f64().expect("a load drop");
    let (dc, dm) = (drop(&sc), drop(&sm));
    assert!((dc - dm).abs() <= 1.0, "first load drop at {dc} Å coupled, {dm} Å pure MD");
    let curve = |dir: &std::path::Path| -> Vec<(f64, f64)> {
        let text = std::fs::read_to_string(dir.join("load_depth.csv")).unwrap();
        text.lines()
            .skip(1)
            .map(|l| {
                let c: Vec<f64> = l.split(',').map(|v| v.parse().unwrap()).collect();
                (c[2], c[6])
            })
            .collect()
    };
    let (a, b) = (curve(&coupled), curve(&md));
    let mut compared = 0;
    for (p, q) in a.iter().zip(&b) {
        assert!((p.0 - q.0).abs() < 1e-9, "same depths");
        if p.0 >= 0.5 && p.0 < dm.min(dc) {
            assert!((p.1 / q.1 - 1.0).abs() < 0.03, "at {} Å: coupled {} nN, pure MD {} nN", p.0, p.1, q.1);
            compared += 1;
        }
    }
    assert!(compared > 10, "{compared} depths compared");
    // the detection band stays silent while the crystal is elastic: no dislocation is reported
    // before the first load drop (thermo.csv's column dislocations_detected counts them)
    let thermo = std::fs::read_to_string(coupled.join("thermo.csv")).unwrap();
    let column = thermo.lines().next().unwrap().split(',').position(|h| h == "dislocations_detected").unwrap();
    for ((line, p), _) in thermo.lines().skip(1).zip(&a).zip(&b) {
        if p.0 < dc {
            let found = line.split(',').nth(column).unwrap();
            assert_eq!(found, "0", "a dislocation reported at {} Å, before the drop: {line}", p.0);
        }
    }
    // the continuum is written beside the atoms
    assert!(coupled.join("points.pvd").exists() && coupled.join("atoms.lammpstrj").exists());
    std::fs::remove_dir_all(&coupled).ok();
    std::fs::remove_dir_all(&md).ok();
}

#[test]
fn equilibration_starts_the_indentation_at_the_initial_temperature() {
    let out = tmp("equil");
    let sets = [
        "workpiece.width_nm=10",
        "workpiece.height_nm=6",
        "indenter.radius_nm=2",
        "indenter.stages=[]",
        "run.duration_ps=0.2",
        "temperature.initial_K=300",
        "temperature.equilibrate_ps=2.0",
        "output.every_ps=0.02",
    ];
    run_default(&out, &sets);
    let thermo = std::fs::read_to_string(out.join("thermo.csv")).unwrap();
    let temps: Vec<f64> = thermo.lines().skip(1).map(|l| l.split(',').nth(2).unwrap().parse().unwrap()).collect();
    let mean = temps.iter().sum::<f64>() / temps.len() as f64;
    // without equilibration the lattice would absorb half the kinetic energy (about 150 K)
    assert!((mean - 300.0).abs() < 40.0, "mean temperature {mean} K");
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn the_continuums_wall_times_count_the_time_loop_alone() {
    let out = tmp("coupled-walls");
    let cfg = root().join("tests/config/good/coupled_small.toml");
    let sets = [
        "temperature.initial_K=300",
        "temperature.equilibrate_ps=2.0",
        "run.duration_ps=0.2",
        "indenter.stages=[]",
        "output.dump_every_ps=0",
    ];
    let s = run_summary(&cfg, &out, &sets);
    // (the equilibration is ten times longer than the time loop)
    let part = |k: &str| s[k].as_f64().unwrap_or_else(|| panic!("summary lacks {k}: {s}"));
    let (continuum, gimp, whole) =
        (part("continuum_and_handshake_wall_s"), part("gimp_step_wall_s"), part("time_loop_wall_s"));
    assert!(
        gimp > 0.0 && gimp <= continuum && continuum < whole,
        "continuum {continuum} s (GIMP {gimp} s) of {whole} s"
    );
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn every_run_of_reproduce_passes_check_in_both_modes() {
    for quick in [false, true] {
        let out = tmp(if quick { "plan-quick" } else { "plan" });
        let mut cmd = bin();
        cmd.current_dir(root()).args(["reproduce", "--dry-run", "--out"]).arg(&out);
        if quick {
            cmd.arg("--quick");
        }
        let o = cmd.output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{err}");
        assert!(err.contains("11 studies, 28 runs"), "{err}");
        for id in ["fig05", "fig06_K500", "fig07b_v1.8", "fig09_R14.4", "fig10_md", "fig11", "fig14_T300"] {
            assert!(err.contains(id), "{id} is not in the plan: {err}");
        }
        std::fs::remove_dir_all(&out).ok();
    }
    // a study that does not exist
    let o = bin().current_dir(root()).args(["reproduce", "--dry-run", "--only", "fig99"]).output().unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("no such study"));
}

#[test]
fn reproduce_writes_a_report_with_plots_and_the_papers_claims() {
    let out = tmp("report");
    let reproduce = || {
        bin().current_dir(root()).args(["reproduce", "--quick", "--only", "fig13", "--out"]).arg(&out).output().unwrap()
    };
    let o = reproduce();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("| the paper | our runs | agrees |"), "{md}");
    assert!(md.contains("the temperature rises fastest at 360 m/s"), "{md}");
    // the claim holds: the faster the indenter, the faster the heating
    assert!(md.contains("| yes |"), "{md}");
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>") && html.contains("<img class=\"plot\" src=\"fig13_1.png\""));
    assert_eq!(&std::fs::read(out.join("fig13_1.png")).unwrap()[1..4], b"PNG");
    assert!(out.join("fig13_1.svg").exists());
    for r in ["fig13_v36", "fig13_v72", "fig13_v360"] {
        assert!(out.join("runs").join(r).join("config.toml").exists(), "{r}");
    }
    // a second call keeps the finished runs and only writes the report again
    let t = std::time::Instant::now();
    let o = reproduce();
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("(3 already done)"));
    assert!(t.elapsed().as_secs() < 5);
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn a_three_scale_run_gives_the_same_numbers_with_one_two_and_three_threads() {
    // the default scenario (coupled MD-GIMP with discrete dislocations) to past its first
    // passing: every output file equal byte for byte, whatever the thread count
    let mut outs = Vec::new();
    for threads in ["1", "2", "3"] {
        let out = tmp(&format!("threads{threads}"));
        let o = bin()
            .args(["--threads", threads, "run", "--out"])
            .arg(&out)
            .args([
                "--set",
                "indenter.stages=[{velocity_m_per_s=72.0, to_depth_nm=1.7}]",
                "--set",
                "output.dump_every_ps=0",
            ])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        outs.push(out);
    }
    let log = std::fs::read_to_string(outs[0].join("log.txt")).unwrap();
    assert!(log.contains("passed into the continuum"), "no passing: {log}");
    // the counts in thermo.csv: one detected and passed, none known in the atoms, one in the continuum
    let thermo = std::fs::read_to_string(outs[0].join("thermo.csv")).unwrap();
    let head: Vec<&str> = thermo.lines().next().unwrap().split(',').collect();
    let last: Vec<&str> = thermo.lines().last().unwrap().split(',').collect();
    let col = |name: &str| last[head.iter().position(|h| *h == name).unwrap()].parse::<f64>().unwrap();
    let passed = log.matches("passed into the continuum").count() as f64;
    assert_eq!(col("dislocations_passed"), passed);
    assert_eq!(col("dislocations_in_md"), log.matches("kept in the atoms").count() as f64);
    assert_eq!(col("dislocations_in_continuum") + col("dislocations_exited"), passed);
    for f in ["load_depth.csv", "thermo.csv", "dislocations.csv", "atoms.lammpstrj"] {
        let first = std::fs::read(outs[0].join(f)).unwrap();
        for o in &outs[1..] {
            assert!(std::fs::read(o.join(f)).unwrap() == first, "{f} differs with another thread count");
        }
    }
    for o in outs {
        std::fs::remove_dir_all(o).ok();
    }
}
