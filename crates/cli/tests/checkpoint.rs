//! Checkpoint and restart: a run stopped by Ctrl-C (SIGINT) and resumed, or resumed from its last
//! periodic checkpoint after a crash, writes exactly the files of an uninterrupted run.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_nanoindent"))
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn tmp(tag: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("nanoindent-ckpt-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&p);
    p
}

/// A small pure-MD indentation at 300 K (Langevin thermostat, so the random streams must resume too).
const WARM_MD: [&str; 8] = [
    "method=\"md\"",
    "workpiece.sides=\"periodic\"",
    "workpiece.width_nm=16",
    "workpiece.height_nm=8",
    "indenter.radius_nm=2",
    "temperature.initial_K=300",
    "indenter.stages=[{velocity_m_per_s=72.0, to_depth_nm=1.0}, {velocity_m_per_s=-72.0, to_depth_nm=0.0}]",
    "output.dump_every_ps=5.0",
];

fn run(config: Option<&Path>, out: &Path, sets: &[&str]) -> std::process::Output {
    let mut cmd = bin();
    cmd.arg("run");
    if let Some(c) = config {
        cmd.arg(c);
    }
    cmd.arg("--out").arg(out);
    for s in sets {
        cmd.args(["--set", s]);
    }
    cmd.output().unwrap()
}

fn resume(dir: &Path, extra: &[&str]) -> std::process::Output {
    bin().arg("run").arg("--resume").arg(dir).args(extra).output().unwrap()
}

fn assert_same(a: &Path, b: &Path, files: &[&str]) {
    for f in files {
        let (x, y) = (std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap());
        assert!(x == y, "{f} differs between the uninterrupted and the resumed run");
    }
}

fn rows(path: &Path) -> usize {
    std::fs::read_to_string(path).map(|t| t.lines().count()).unwrap_or(0)
}

#[test]
fn a_run_stopped_by_ctrl_c_and_resumed_equals_the_uninterrupted_run() {
    let (whole, parts) = (tmp("whole"), tmp("parts"));
    let o = run(None, &whole, &WARM_MD);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let expected_rows = rows(&whole.join("load_depth.csv"));

    // the same run, sent SIGINT when a fifth of its rows are written
    let mut cmd = bin();
    cmd.arg("run").arg("--out").arg(&parts);
    for s in WARM_MD {
        cmd.args(["--set", s]);
    }
    let child = cmd.stdout(std::process::Stdio::null()).stderr(std::process::Stdio::piped()).spawn().unwrap();
    let t0 = Instant::now();
    while rows(&parts.join("load_depth.csv")) < expected_rows / 5 {
        assert!(t0.elapsed() < Duration::from_secs(120), "the run did not get going");
        std::thread::sleep(Duration::from_millis(20));
    }
    let k = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(k.success());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "the run was not interrupted: {err}");
    assert!(err.contains("--resume"), "{err}");
    assert!(rows(&parts.join("load_depth.csv")) < expected_rows, "interrupted after the end");
    assert!(parts.join("checkpoint.bin").exists());

    let o = resume(&parts, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_same(&whole, &parts, &["load_depth.csv", "thermo.csv", "atoms.lammpstrj"]);
    let log = std::fs::read_to_string(parts.join("log.txt")).unwrap();
    assert!(log.contains("interrupted") && log.contains("resumed from the checkpoint"), "{log}");
    std::fs::remove_dir_all(&whole).ok();
    std::fs::remove_dir_all(&parts).ok();
}

#[test]
fn a_three_scale_run_resumed_from_its_last_checkpoint_repeats_its_end_exactly() {
    // a finished run resumed from its last periodic checkpoint (as after a crash) cuts its files
    // back to that point and writes the rest again: the same bytes, passed dislocations included
    let out = tmp("three");
    let cfg = root().join("scenarios/default.toml");
    let o = run(
        Some(&cfg),
        &out,
        &["output.checkpoint_every_ps=10", "indenter.stages=[{velocity_m_per_s=72.0, to_depth_nm=1.7}]"],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let files = ["load_depth.csv", "thermo.csv", "atoms.lammpstrj", "dislocations.csv"];
    let copy = tmp("three-copy");
    std::fs::create_dir_all(&copy).unwrap();
    for f in files {
        std::fs::copy(out.join(f), copy.join(f)).unwrap();
    }
    let log = std::fs::read_to_string(out.join("log.txt")).unwrap();
    assert!(log.contains("passed into the continuum"), "no dislocation was passed: {log}");
    let o = resume(&out, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_same(&copy, &out, &files);
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert!(s["resumed_at_step"].as_u64().unwrap() > 0);
    std::fs::remove_dir_all(&out).ok();
    std::fs::remove_dir_all(&copy).ok();
}

#[test]
fn a_checkpoint_of_another_configuration_is_refused() {
    let out = tmp("other");
    let sets = [
        "method=\"md\"",
        "workpiece.sides=\"periodic\"",
        "workpiece.width_nm=8",
        "workpiece.height_nm=4",
        "indenter.radius_nm=1",
        "indenter.stages=[{velocity_m_per_s=72.0, to_depth_nm=0.2}]",
        "output.checkpoint_every_ps=0.5",
    ];
    let o = run(None, &out, &sets);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let before = std::fs::read(out.join("load_depth.csv")).unwrap();
    let o = resume(&out, &["--set", "indenter.radius_nm=1.5"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("another configuration"), "{err}");
    // nothing of the run was touched
    assert_eq!(std::fs::read(out.join("load_depth.csv")).unwrap(), before);
    // a folder without a checkpoint
    let empty = tmp("empty");
    std::fs::create_dir_all(&empty).unwrap();
    std::fs::copy(out.join("config.toml"), empty.join("config.toml")).unwrap();
    let o = resume(&empty, &[]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("no checkpoint.bin"));
    // a damaged checkpoint
    std::fs::write(empty.join("checkpoint.bin"), b"not a checkpoint").unwrap();
    let o = resume(&empty, &[]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("not a nanoindent checkpoint"));
    std::fs::remove_dir_all(&out).ok();
    std::fs::remove_dir_all(&empty).ok();
}

#[test]
fn a_continuum_run_with_dislocations_resumed_from_its_last_checkpoint_repeats_its_end_exactly() {
    let out = tmp("gimp");
    let cfg = root().join("tests/config/good/dislocation_glide.toml");
    let o = run(Some(&cfg), &out, &["output.checkpoint_every_ps=7"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let files = ["load_depth.csv", "thermo.csv", "dislocations.csv", "points.pvd", "dislocations.pvd"];
    let copy = tmp("gimp-copy");
    std::fs::create_dir_all(&copy).unwrap();
    for f in files {
        std::fs::copy(out.join(f), copy.join(f)).unwrap();
    }
    let o = resume(&out, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_same(&copy, &out, &files);
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["resumed_at_step"].as_u64(), Some(1400), "{s}");
    std::fs::remove_dir_all(&out).ok();
    std::fs::remove_dir_all(&copy).ok();
}
