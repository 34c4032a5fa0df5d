//! `nanoindent reproduce [--quick] [--only fig07,…] [--out DIR] [--jobs N]`: runs the studies of
//! the paper (several runs at a time), then writes a report folder — `report.md` and
//! `report.html` with each figure's plots (PNG and SVG), snapshot pictures, the paper's claims
//! beside our numbers, and the input files.

use crate::studies::{Claim, PlotKind, RunResult, RunSpec, Study};
use anyhow::{Context, Result, bail};
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;
use std::time::Instant;

/// Arguments of `reproduce`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Reduced sizes and depths (the whole set in about 7 minutes on 2 cores).
    #[arg(long)]
    pub quick: bool,
    /// Only these studies (comma-separated, e.g. fig07,fig10).
    #[arg(long, value_delimiter = ',')]
    pub only: Vec<String>,
    /// Report folder (default: `report-quick` or `report`). Finished runs in it are kept, and
    /// interrupted ones resume from their checkpoints.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Runs at a time (default: the number of cores); each gets cores / jobs threads.
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Check every run and print the plan and the expected time, without running.
    #[arg(long)]
    pub dry_run: bool,
    /// The folder of the scenario files.
    #[arg(long, default_value = "scenarios")]
    pub scenarios: PathBuf,
}

/// One run to make, with its estimated cost.
struct Job {
    spec: RunSpec,
    sets: Vec<String>,
    /// Estimated cost, atom-steps (continuum points counted at a fifth of an atom per MD step).
    cost: f64,
}

/// Atom-steps per second per thread of a coupled run on this kind of machine (measured: the
/// paper-size Fig. 7 run, 1.69e8 atom-steps in 37 s on 2 threads).
const ATOM_STEPS_PER_S: f64 = 2.6e6;

/// `reproduce`.
pub fn run(a: Args) -> Result<()> {
    let studies: Vec<Study> = crate::studies::all()
        .into_iter()
        .filter(|s| a.only.is_empty() || a.only.iter().any(|o| o.trim() == s.id))
        .collect();
    if studies.is_empty() {
        let ids: Vec<&str> = crate::studies::all().iter().map(|s| s.id).collect();
        bail!("--only {}: no such study (the studies: {})", a.only.join(","), ids.join(", "));
    }
    if !a.scenarios.join("fig05_cylinder.toml").exists() {
        bail!(
            "--scenarios {}: the scenario files are not there (run from the repository's root, or give --scenarios)",
            a.scenarios.display()
        );
    }
    let out = a.out.clone().unwrap_or_else(|| PathBuf::from(if a.quick { "report-quick" } else { "report" }));
    std::fs::create_dir_all(out.join("runs")).with_context(|| format!("cannot create {}", out.display()))?;
    let exe = std::env::current_exe().context("cannot find the nanoindent program itself")?;
    let cores = rayon::current_num_threads().max(1);
    let jobs_at_once = a.jobs.unwrap_or(cores).max(1);
    let threads = (cores / jobs_at_once).max(1);

    // the runs, each once, with their cost from `check`
    let mut jobs: Vec<Job> = Vec::new();
    for s in &studies {
        for r in &s.runs {
            if jobs.iter().any(|j| j.spec.name == r.name) {
                continue;
            }
            let mut sets = r.sets.clone();
            if a.quick {
                sets.extend(r.quick.iter().cloned());
            }
            let scenario = a.scenarios.join(&r.scenario);
            let mut cmd = Command::new(&exe);
            cmd.arg("check").arg(&scenario);
            for s in &sets {
                cmd.arg("--set").arg(s);
            }
            let o = cmd.output().with_context(|| format!("cannot check {}", scenario.display()))?;
            if !o.status.success() {
                bail!("{} ({}): {}", r.name, scenario.display(), String::from_utf8_lossy(&o.stderr).trim());
            }
            let d: serde_json::Value = serde_json::from_slice(&o.stdout)?;
            let steps = d["steps"].as_f64().unwrap_or(0.0);
            let cost = steps * (d["atoms"].as_f64().unwrap_or(0.0) + 0.2 * d["points"].as_f64().unwrap_or(0.0));
            jobs.push(Job { spec: r.clone(), sets, cost });
        }
    }
    let done = |j: &Job| out.join("runs").join(&j.spec.name).join("summary.json").exists();
    let todo: f64 = jobs.iter().filter(|j| !done(j)).map(|j| j.cost).sum();
    let rate = ATOM_STEPS_PER_S * (threads as f64).powf(0.85) * jobs_at_once as f64;
    eprintln!(
        "reproduce{}: {} studies, {} runs ({} already done); expected time about {:.0} min with {jobs_at_once} run(s) at a time, {threads} thread(s) each; report in {}",
        if a.quick { " --quick" } else { "" },
        studies.len(),
        jobs.len(),
        jobs.iter().filter(|j| done(j)).count(),
        (todo / rate / 60.0).ceil(),
        out.display()
    );
    if a.dry_run {
        for j in &jobs {
            let sets: Vec<String> = j.sets.iter().map(|s| format!("--set '{s}'")).collect();
            eprintln!("{:<14} {:.2e} atom-steps  {} {}", j.spec.name, j.cost, j.spec.scenario, sets.join(" "));
        }
        return Ok(());
    }
    // Ctrl-C reaches the runs too: they write their checkpoints, and no new run starts
    crate::checkpointing::catch_ctrl_c();
    let wall = Instant::now();
    // the costliest first, so that the long runs do not start last
    let mut queue: Vec<&Job> = jobs.iter().filter(|j| !done(j)).collect();
    queue.sort_by(|x, y| y.cost.total_cmp(&x.cost));
    let total = queue.len();
    let queue = Mutex::new(queue.into_iter().collect::<VecDeque<_>>());
    let failures = Mutex::new(Vec::<String>::new());
    let finished = Mutex::new(0usize);
    std::thread::scope(|sc| {
        for _ in 0..jobs_at_once.min(total.max(1)) {
            sc.spawn(|| {
                loop {
                    if crate::checkpointing::stop_requested() {
                        break;
                    }
                    let Some(j) = queue.lock().expect("queue").pop_front() else { break };
                    let t = Instant::now();
                    let r = make_run(&exe, &a.scenarios, &out, j, threads);
                    let mut n = finished.lock().expect("count");
                    *n += 1;
                    match r {
                        Ok(()) => eprintln!("[{n}/{total}] {} done in {:.0} s", j.spec.name, t.elapsed().as_secs_f64()),
                        Err(e) => {
                            eprintln!("[{n}/{total}] {} FAILED: {e:#}", j.spec.name);
                            failures.lock().expect("failures").push(format!("{}: {e:#}", j.spec.name));
                        }
                    }
                }
            });
        }
    });
    if crate::checkpointing::stop_requested() {
        bail!("interrupted: run `nanoindent reproduce` again with the same options to continue");
    }
    let run_seconds = wall.elapsed().as_secs_f64();
    write_report(&out, &studies, a.quick, run_seconds, &jobs)?;
    let failures = failures.into_inner().expect("failures");
    super::print_out(&out.join("report.html").display().to_string())?;
    if !failures.is_empty() {
        bail!("{} run(s) failed (the report shows them): {}", failures.len(), failures.join("; "));
    }
    Ok(())
}

/// Makes one run in `out/runs/NAME`: fresh, or resumed from its checkpoint.
fn make_run(exe: &Path, scenarios: &Path, out: &Path, j: &Job, threads: usize) -> Result<()> {
    let dir = out.join("runs").join(&j.spec.name);
    let log = std::fs::File::create(out.join("runs").join(format!("{}.stderr.txt", j.spec.name)))?;
    let mut cmd = Command::new(exe);
    cmd.arg("--threads").arg(threads.to_string()).arg("run");
    if dir.join(crate::checkpointing::FILE).exists() {
        cmd.arg("--resume").arg(&dir);
    } else {
        if dir.exists() {
            std::fs::remove_dir_all(&dir).with_context(|| format!("cannot clear {}", dir.display()))?;
        }
        cmd.arg(scenarios.join(&j.spec.scenario)).arg("--out").arg(&dir);
        for s in &j.sets {
            cmd.arg("--set").arg(s);
        }
    }
    let status = cmd.stdout(std::process::Stdio::null()).stderr(log).status()?;
    if !status.success() {
        let err =
            std::fs::read_to_string(out.join("runs").join(format!("{}.stderr.txt", j.spec.name))).unwrap_or_default();
        let last = err.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("").to_string();
        bail!("exit {status}: {last}");
    }
    Ok(())
}

/// The columns `names` of a CSV file of ours.
fn read_columns(path: &Path, names: &[&str]) -> Result<Vec<Vec<f64>>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let idx: Vec<usize> = names
        .iter()
        .map(|n| header.iter().position(|h| h == n).with_context(|| format!("{}: no column {n}", path.display())))
        .collect::<Result<_>>()?;
    let mut cols = vec![Vec::new(); names.len()];
    for l in lines {
        let f: Vec<&str> = l.split(',').collect();
        for (c, &i) in cols.iter_mut().zip(&idx) {
            c.push(f.get(i).and_then(|v| v.parse().ok()).unwrap_or(f64::NAN));
        }
    }
    Ok(cols)
}

/// What run `spec` left in the report folder.
fn load_result(out: &Path, spec: &RunSpec) -> RunResult {
    let dir = out.join("runs").join(&spec.name);
    let mut r = RunResult { dir: dir.clone(), label: spec.label.clone(), ..Default::default() };
    let read = || -> Result<RunResult> {
        let mut r = r.clone();
        r.summary = serde_json::from_slice(&std::fs::read(dir.join("summary.json")).context("no summary.json")?)?;
        let c = read_columns(&dir.join("load_depth.csv"), &["depth_A", "load_mean_nN", "time_ps"])?;
        r.curve = c[0].iter().copied().zip(c[1].iter().copied()).collect();
        r.time_depth = c[2].iter().copied().zip(c[0].iter().copied()).collect();
        r.timestep_ps = cfg_timestep(&dir);
        let t = read_columns(&dir.join("thermo.csv"), &["time_ps", "temperature_K"])?;
        r.temperature = t[0].iter().copied().zip(t[1].iter().copied()).collect();
        r.log = std::fs::read_to_string(dir.join("log.txt")).unwrap_or_default();
        let cfg: toml::Table = std::fs::read_to_string(dir.join("config.toml"))?.parse()?;
        r.radius_a = cfg
            .get("indenter")
            .filter(|i| i.get("shape").and_then(|s| s.as_str()) == Some("cylinder"))
            .and_then(|i| i.get("radius_nm"))
            .and_then(|v| v.as_float())
            .map(|nm| nm * 10.0);
        Ok(r)
    };
    match read() {
        Ok(x) => x,
        Err(e) => {
            r.failed = Some(format!("{e:#}"));
            r
        }
    }
}

/// The snapshot pictures of a run: `prefix_NNNNNN.png`, in step order.
fn pictures(dir: &Path, prefix: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|d| {
            d.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    p.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.starts_with(prefix) && n.ends_with(".png"))
                })
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

/// Up to `n` items of `v`, evenly spread, first and last included.
fn spread<T: Clone>(v: &[T], n: usize) -> Vec<T> {
    if v.len() <= n {
        return v.to_vec();
    }
    (0..n).map(|k| v[k * (v.len() - 1) / (n - 1).max(1)].clone()).collect()
}

/// One section of the report.
struct Section {
    id: String,
    title: String,
    notes: String,
    /// (PNG path, SVG path) relative to the report.
    plots: Vec<(String, String)>,
    /// (picture path relative to the report, caption).
    pictures: Vec<(String, String)>,
    claims: Vec<Claim>,
    /// (run label, config path relative to the report, failure).
    inputs: Vec<(String, String, Option<String>)>,
}

fn rel(out: &Path, p: &Path) -> String {
    p.strip_prefix(out).unwrap_or(p).display().to_string()
}

fn write_report(out: &Path, studies: &[Study], quick: bool, run_seconds: f64, jobs: &[Job]) -> Result<()> {
    let mut sections = Vec::new();
    for s in studies {
        let results: Vec<RunResult> = s.runs.iter().map(|r| load_result(out, r)).collect();
        let mut plots = Vec::new();
        for (k, (kind, title, idx)) in s.plots.iter().enumerate() {
            let stem = out.join(format!("{}_{}", s.id, k + 1));
            let series_data: Vec<(String, Vec<(f64, f64)>)> = idx
                .iter()
                .map(|&i| {
                    let r = &results[i];
                    let pts = match kind {
                        PlotKind::LoadDepth => r.curve.clone(),
                        PlotKind::TemperatureTime => r.temperature.clone(),
                        PlotKind::DepthTime => r.time_depth.clone(),
                    };
                    (r.label.clone(), pts)
                })
                .collect();
            let series: Vec<nanoindent_io::plot::Series> =
                series_data.iter().map(|(l, p)| nanoindent_io::plot::Series { label: l, points: p }).collect();
            let (xl, yl) = match kind {
                PlotKind::LoadDepth => ("depth (Å)", "load (nN per layer)"),
                PlotKind::TemperatureTime => ("time (ps)", "temperature (K)"),
                PlotKind::DepthTime => ("time (ps)", "depth (Å)"),
            };
            nanoindent_io::plot::line_plot(&stem, title, xl, yl, &series)?;
            plots.push((rel(out, &stem.with_extension("png")), rel(out, &stem.with_extension("svg"))));
        }
        let mut pics = Vec::new();
        if s.snapshots {
            for r in &results {
                let close = pictures(&r.dir, "closeup_");
                // the stages of a curve (Figs. 5, 12), or the last frame (Figs. 11, 15)
                let chosen: Vec<PathBuf> = match s.id {
                    "fig11" | "fig15" => close.last().cloned().into_iter().collect(),
                    _ => spread(&close, 5),
                };
                for p in chosen {
                    pics.push((rel(out, &p), format!("{}: {}", r.label, picture_caption(r, &p))));
                }
                if s.id == "fig11"
                    && let Some(p) = pictures(&r.dir, "snapshot_").last()
                {
                    pics.push((rel(out, p), format!("{}: the whole model, {}", r.label, picture_caption(r, p))));
                }
            }
        }
        let claims = if results.iter().any(|r| r.failed.is_some()) { Vec::new() } else { (s.claims)(&results) };
        let inputs = results
            .iter()
            .zip(&s.runs)
            .map(|(r, spec)| (spec.label.clone(), rel(out, &r.dir.join("config.toml")), r.failed.clone()))
            .collect();
        sections.push(Section {
            id: s.id.to_string(),
            title: s.title.to_string(),
            notes: s.notes.to_string(),
            plots,
            pictures: pics,
            claims,
            inputs,
        });
    }
    let atom_steps: f64 = jobs.iter().map(|j| j.cost).sum();
    // the runs' own wall times (some may come from an earlier call)
    let run_wall: f64 = jobs
        .iter()
        .filter_map(|j| {
            let p = out.join("runs").join(&j.spec.name).join("summary.json");
            let v: serde_json::Value = serde_json::from_slice(&std::fs::read(p).ok()?).ok()?;
            v["wall_time_s"].as_f64()
        })
        .sum();
    let head = format!(
        "{} of the paper's studies with nanoindent {}{}: {} runs, {:.2e} atom-steps, {:.1} min of run time in all \
         ({:.1} min of wall time in the last call of `nanoindent reproduce`, on {} cores).",
        sections.len(),
        env!("CARGO_PKG_VERSION"),
        if quick { " in quick mode (reduced sizes and depths: see each figure's note)" } else { "" },
        jobs.len(),
        atom_steps,
        run_wall / 60.0,
        run_seconds / 60.0,
        rayon::current_num_threads()
    );
    nanoindent_io::write_atomic(&out.join("report.md"), markdown(&head, &sections).as_bytes())?;
    nanoindent_io::write_atomic(&out.join("report.html"), html(&head, &sections).as_bytes())?;
    Ok(())
}

/// The MD time step of the run in `dir` (its `config.toml`), ps.
fn cfg_timestep(dir: &Path) -> f64 {
    std::fs::read_to_string(dir.join("config.toml"))
        .ok()
        .and_then(|t| t.parse::<toml::Table>().ok())
        .and_then(|c| c.get("md")?.get("timestep_fs")?.as_float())
        .unwrap_or(2.0)
        * 1e-3
}

/// "t = …, depth …" of a picture of run `r`, from the step number in its name.
fn picture_caption(r: &RunResult, p: &Path) -> String {
    let name = p.file_stem().and_then(|n| n.to_str()).unwrap_or("");
    let step = name.rsplit('_').next().and_then(|s| s.parse::<u64>().ok()).unwrap_or(0);
    let t = step as f64 * r.timestep_ps;
    let depth = r.time_depth.iter().min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs())).map(|x| x.1);
    match depth {
        Some(d) if step > 0 => format!("t = {t:.1} ps, depth {d:.1} Å"),
        _ => format!("t = {t:.1} ps"),
    }
}

fn verdict(c: &Claim) -> &'static str {
    match c.agrees {
        Some(true) => "yes",
        Some(false) => "no",
        None => "—",
    }
}

fn markdown(head: &str, sections: &[Section]) -> String {
    let mut s = format!("# The paper's studies, reproduced\n\n{head}\n\n| figure | claims that agree |\n|---|---|\n");
    for x in sections {
        let yes = x.claims.iter().filter(|c| c.agrees == Some(true)).count();
        s += &format!("| [{}](#{}) | {yes} of {} |\n", x.title, x.id, x.claims.len());
    }
    for x in sections {
        s += &format!("\n## {}\n\n{}\n\n", x.title, x.notes);
        for (png, svg) in &x.plots {
            s += &format!("![{}]({png}) ([SVG]({svg}))\n\n", x.id);
        }
        if !x.claims.is_empty() {
            s += "| the paper | our runs | agrees |\n|---|---|---|\n";
            for c in &x.claims {
                s += &format!("| {} | {} | {} |\n", c.paper, c.ours, verdict(c));
            }
            s += "\n";
        }
        for (p, cap) in &x.pictures {
            s += &format!("![{cap}]({p})\n*{cap}*\n\n");
        }
        s += "Inputs: ";
        s += &x
            .inputs
            .iter()
            .map(|(l, c, f)| match f {
                Some(e) => format!("{l} — FAILED: {e}"),
                None => format!("[{l}]({c})"),
            })
            .collect::<Vec<_>>()
            .join(", ");
        s += "\n";
    }
    s
}

fn esc(t: &str) -> String {
    t.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

fn html(head: &str, sections: &[Section]) -> String {
    let mut s = String::from(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>nanoindent: the paper's studies</title>\n<style>\n\
         body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222;line-height:1.45}\n\
         h1{font-size:1.7em}h2{margin-top:2.2em;border-bottom:1px solid #ccc;padding-bottom:.2em}\n\
         table{border-collapse:collapse;margin:1em 0;width:100%}td,th{border:1px solid #ccc;padding:.35em .6em;vertical-align:top;text-align:left}\n\
         th{background:#f2f2f2}td.yes{color:#137333;font-weight:600}td.no{color:#b3261e;font-weight:600}\n\
         img.plot{max-width:100%;border:1px solid #ddd}figure{display:inline-block;margin:.4em;max-width:48%}figure img{max-width:100%;border:1px solid #ddd}\n\
         figcaption{font-size:.85em;color:#555}.note{color:#444;font-style:italic}.failed{color:#b3261e}\n\
         </style></head><body>\n<h1>The paper's studies, reproduced</h1>\n",
    );
    s += &format!("<p>{}</p>\n<table><tr><th>figure</th><th>claims that agree</th></tr>\n", esc(head));
    for x in sections {
        let yes = x.claims.iter().filter(|c| c.agrees == Some(true)).count();
        s += &format!(
            "<tr><td><a href=\"#{}\">{}</a></td><td>{yes} of {}</td></tr>\n",
            x.id,
            esc(&x.title),
            x.claims.len()
        );
    }
    s += "</table>\n";
    for x in sections {
        s += &format!("<h2 id=\"{}\">{}</h2>\n<p class=\"note\">{}</p>\n", x.id, esc(&x.title), esc(&x.notes));
        for (png, svg) in &x.plots {
            s += &format!("<p><img class=\"plot\" src=\"{png}\" alt=\"{}\"><br><a href=\"{svg}\">SVG</a></p>\n", x.id);
        }
        if !x.claims.is_empty() {
            s += "<table><tr><th>the paper</th><th>our runs</th><th>agrees</th></tr>\n";
            for c in &x.claims {
                let v = verdict(c);
                s += &format!(
                    "<tr><td>{}</td><td>{}</td><td class=\"{v}\">{v}</td></tr>\n",
                    esc(&c.paper),
                    esc(&c.ours)
                );
            }
            s += "</table>\n";
        }
        for (p, cap) in &x.pictures {
            s += &format!(
                "<figure><img src=\"{p}\" alt=\"{}\"><figcaption>{}</figcaption></figure>\n",
                esc(cap),
                esc(cap)
            );
        }
        s += "<p>Inputs: ";
        s += &x
            .inputs
            .iter()
            .map(|(l, c, f)| match f {
                Some(e) => format!("<span class=\"failed\">{} — FAILED: {}</span>", esc(l), esc(e)),
                None => format!("<a href=\"{c}\">{}</a>", esc(l)),
            })
            .collect::<Vec<_>>()
            .join(", ");
        s += "</p>\n";
    }
    s += "</body></html>\n";
    s
}
