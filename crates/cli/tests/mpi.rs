//! MPI runs (`cargo test --release --features mpi`; needs `mpirun` of Open MPI): the same scenario
//! serially, with threads and with 2 and 3 MPI processes (which share the continuum's points and
//! nodes, its discrete dislocations included) writes the same files, and a checkpoint written by
//! an MPI run restarts serially with the same result; likewise without discrete dislocations,
//! with frames and checkpoints every 2 ps, and for a continuum-only run.
#![cfg(feature = "mpi")]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_nanoindent")
}

fn tmp(tag: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("nanoindent-mpi-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&p);
    p
}

/// `nanoindent` with `args`, under `mpirun -n ranks` (with one thread each) unless `ranks` is 0,
/// with the system's temporary folder `scratch` if given.
fn nanoindent(ranks: usize, args: &[&str], scratch: Option<&Path>) -> Output {
    let mut cmd = if ranks == 0 {
        Command::new(bin())
    } else {
        let mut c = Command::new("mpirun");
        c.args(["--allow-run-as-root", "--oversubscribe", "-n", &ranks.to_string(), bin(), "--threads", "1"]);
        c
    };
    if let Some(t) = scratch {
        std::fs::create_dir_all(t).unwrap();
        cmd.env("TMPDIR", t);
    }
    let o = cmd.args(args).output().expect("mpirun (Open MPI) must be installed for the MPI tests");
    assert!(o.status.success(), "{args:?} on {ranks} ranks: {}", String::from_utf8_lossy(&o.stderr));
    o
}

/// The default three-scale scenario to past its first passing of a dislocation into the continuum.
const TO_FIRST_PASSING: [&str; 4] =
    ["--set", "indenter.stages=[{velocity_m_per_s=72.0, to_depth_nm=1.7}]", "--set", "output.dump_every_ps=5"];

const FILES: [&str; 4] = ["load_depth.csv", "thermo.csv", "dislocations.csv", "atoms.lammpstrj"];

fn run_into(out: &Path, ranks: usize, threads: Option<&str>, extra: &[&str], scratch: Option<&Path>) {
    let mut args: Vec<&str> = Vec::new();
    if let Some(t) = threads {
        args.extend(["--threads", t]);
    }
    let o = out.to_str().unwrap();
    args.extend(["run", "--out", o]);
    args.extend(TO_FIRST_PASSING);
    args.extend(extra);
    nanoindent(ranks, &args, scratch);
}

/// The dislocation events of a log: its lines without the wall-time figures.
fn events(dir: &Path) -> Vec<String> {
    let log = std::fs::read_to_string(dir.join("log.txt")).unwrap();
    log.lines().filter(|l| l.contains("dislocation")).map(str::to_string).collect()
}

/// The runs of the test below write checkpoints every 5 ps, all of them alike, so that the
/// 2-process run's last one can be resumed.
const CHECKPOINTS: [&str; 2] = ["--set", "output.checkpoint_every_ps=5"];

#[test]
fn serial_threads_and_two_and_three_processes_write_the_same_files_and_a_checkpoint_of_two_restarts_serially() {
    let serial = tmp("serial");
    run_into(&serial, 0, Some("1"), &CHECKPOINTS, None);
    let ev = events(&serial);
    assert!(ev.iter().any(|l| l.contains("passed into the continuum")), "no passing: {ev:?}");
    let threads = tmp("threads");
    run_into(&threads, 0, Some("2"), &CHECKPOINTS, None);
    let mut others = vec![threads];
    let scratch = tmp("scratch");
    for ranks in [2, 3] {
        let out = tmp(&format!("ranks{ranks}"));
        run_into(&out, ranks, None, &CHECKPOINTS, Some(&scratch));
        let s: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
        assert_eq!(s["processes"], ranks, "the run did not see its {ranks} processes");
        assert_eq!(s["continuum_shared"], true, "{ranks} processes: the continuum was not shared");
        others.push(out);
    }
    let frames = std::fs::read_dir(&serial)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .filter(|n| n.starts_with("points_"));
    let files: Vec<String> = FILES.iter().map(|f| f.to_string()).chain(frames).collect();
    assert!(files.len() > FILES.len() + 3, "point frames: {files:?}");
    let same_files = |dir: &Path, what: &str| {
        for f in &files {
            assert!(
                std::fs::read(dir.join(f)).unwrap() == std::fs::read(serial.join(f)).unwrap(),
                "{f} of {} ({what}) differs from the serial run",
                dir.display()
            );
        }
    };
    for o in &others {
        same_files(o, "as run");
        assert_eq!(events(o), ev, "dislocation events of {}", o.display());
    }
    let left = std::fs::read_dir(&scratch)
        .unwrap()
        .filter(|e| e.as_ref().unwrap().file_name().to_string_lossy().starts_with("nanoindent-rank"))
        .count();
    // rank 0 alone writes the run's folder; the others' scratch folders are gone
    assert_eq!(left, 0, "scratch folders of ranks other than 0 were left behind");
    // the 2-process run's last periodic checkpoint, resumed by one process: its files cut back
    // to that point and written again, equal to the serial run's
    let mpi = &others[1];
    nanoindent(0, &["run", "--resume", mpi.to_str().unwrap()], None);
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(mpi.join("summary.json")).unwrap()).unwrap();
    assert!(s["resumed_at_step"].as_u64().unwrap() > 0);
    assert_eq!(s["processes"], 1);
    same_files(mpi, "resumed serially");
    // resuming with several processes is refused with a message
    let o = Command::new("mpirun")
        .args(["--allow-run-as-root", "--oversubscribe", "-n", "2", bin(), "run", "--resume", mpi.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("resume serially"), "{}", String::from_utf8_lossy(&o.stderr));
    for o in &others {
        std::fs::remove_dir_all(o).ok();
    }
    std::fs::remove_dir_all(&serial).ok();
    std::fs::remove_dir_all(&scratch).ok();
}

/// The coupled default scenario without discrete dislocations, to 0.5 nm, frames and checkpoints
/// every 2 ps.
const SHARED_CONTINUUM: [&str; 10] = [
    "--set",
    "dislocations.enabled=false",
    "--set",
    "indenter.stages=[{velocity_m_per_s=72.0, to_depth_nm=0.5}]",
    "--set",
    "output.dump_every_ps=2",
    "--set",
    "output.checkpoint_every_ps=2",
    "--set",
    "output.snapshots=false",
];

/// The summary of the run in `out`.
fn summary(out: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap()
}

/// `args` (a `run` without `--out`) serially, then on 2 and 3 processes, each sharing the
/// continuum: `files` and the serial run's point frames (at least `frames`) are byte-equal
/// every time, and the 2-process run's last checkpoint, resumed by one process, writes them
/// again; `check` looks at the serial run's folder first. `tag` names the folders.
fn shared_runs_write_the_files_of_one(tag: &str, args: &[&str], files: &[&str], frames: usize, check: fn(&Path)) {
    let run = |out: &Path, ranks: usize| {
        let mut a = args.to_vec();
        a.extend(["--out", out.to_str().unwrap()]);
        nanoindent(ranks, &a, None);
        assert_eq!(summary(out)["continuum_shared"], ranks > 1, "{ranks} processes: whether the continuum was shared");
    };
    let serial = tmp(&format!("{tag}-serial"));
    run(&serial, 0);
    check(&serial);
    let mut files: Vec<String> = files.iter().map(|f| f.to_string()).collect();
    let known = files.len();
    files.extend(
        std::fs::read_dir(&serial)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
            .filter(|n| n.starts_with("points_")),
    );
    assert!(files.len() >= known + frames, "point frames: {files:?}");
    let same = |dir: &Path, what: &str| {
        for f in &files {
            assert!(
                std::fs::read(dir.join(f)).unwrap() == std::fs::read(serial.join(f)).unwrap(),
                "{what}: {f} differs"
            );
        }
    };
    for ranks in [2, 3] {
        let out = tmp(&format!("{tag}{ranks}"));
        run(&out, ranks);
        same(&out, &format!("{ranks} processes"));
        if ranks == 2 {
            nanoindent(0, &["run", "--resume", out.to_str().unwrap()], None);
            assert!(summary(&out)["resumed_at_step"].as_u64().unwrap() > 0);
            same(&out, "2 processes resumed serially");
        }
        std::fs::remove_dir_all(&out).ok();
    }
    std::fs::remove_dir_all(&serial).ok();
}

#[test]
fn processes_sharing_the_continuum_write_the_files_of_one_and_their_checkpoint_restarts_serially() {
    let mut args = vec!["run"];
    args.extend(SHARED_CONTINUUM);
    let files = ["load_depth.csv", "thermo.csv", "atoms.lammpstrj"];
    shared_runs_write_the_files_of_one("shared", &args, &files, 3, |_| {});
}

/// The indenter of the run in `out` pushed with more than 0.1 nN at more than five output rows.
fn pushed(out: &Path) {
    let load = std::fs::read_to_string(out.join("load_depth.csv")).unwrap();
    let rows = load.lines().skip(1).filter(|l| l.split(',').nth(3).unwrap().parse::<f64>().unwrap() > 0.1).count();
    assert!(rows > 5, "the indenter must push: {rows} rows over 0.1 nN");
}

/// A scenario file of the project.
fn scenario(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios").join(name).to_str().unwrap().to_string()
}

#[test]
fn a_continuum_only_run_shared_among_processes_writes_the_files_of_one_and_restarts_serially() {
    // the paper's workpiece as a four-level continuum (51,840 points) under a cylinder, to 3 Å
    let cfg = scenario("check_gimp_vs_md.toml");
    let args = [
        "run",
        cfg.as_str(),
        "--set",
        "method=\"gimp\"",
        "--set",
        "indenter.stages=[{velocity_m_per_s=72.0, to_depth_nm=0.3}]",
        "--set",
        "output.dump_every_ps=1",
        "--set",
        "output.checkpoint_every_ps=1",
    ];
    shared_runs_write_the_files_of_one("gimp", &args, &["load_depth.csv", "thermo.csv"], 3, pushed);
    // with discrete dislocations each process runs all of the continuum, to the same numbers
    let dd = scenario("dd_continuum_indent.toml");
    let short = ["--set", "indenter.stages=[{velocity_m_per_s=72.0, to_depth_nm=0.4}]"];
    let (one, two) = (tmp("dd-serial"), tmp("dd-two"));
    for (out, ranks) in [(&one, 0), (&two, 2)] {
        let mut args = vec!["run", dd.as_str(), "--out", out.to_str().unwrap()];
        args.extend(short);
        nanoindent(ranks, &args, None);
    }
    assert_eq!(summary(&two)["continuum_shared"], false);
    pushed(&one);
    for f in ["load_depth.csv", "thermo.csv", "dislocations.csv"] {
        assert!(
            std::fs::read(one.join(f)).unwrap() == std::fs::read(two.join(f)).unwrap(),
            "dislocations: {f} differs"
        );
    }
    std::fs::remove_dir_all(&one).ok();
    std::fs::remove_dir_all(&two).ok();
}
