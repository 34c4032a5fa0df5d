//! The studies of the paper (Figs. 5–15) as runs of shipped scenarios, with the reduced sizes of
//! `reproduce --quick`, and the paper's claims set beside the numbers our runs give.

use std::path::PathBuf;

/// One run of a study: a scenario file and the overrides that make it this run.
#[derive(Clone, Debug)]
pub struct RunSpec {
    /// Folder name under `runs/` of the report (unique over all studies).
    pub name: String,
    /// Scenario file, relative to `scenarios/`.
    pub scenario: String,
    /// Legend text.
    pub label: String,
    /// Overrides of every run (`key=value`).
    pub sets: Vec<String>,
    /// Further overrides of `--quick` runs.
    pub quick: Vec<String>,
}

/// What a study plots.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PlotKind {
    /// Load (nN) against depth (Å).
    LoadDepth,
    /// Temperature (K) against time (ps).
    TemperatureTime,
    /// Indenter depth (Å) against time (ps): the velocity history.
    DepthTime,
}

/// A figure of the paper.
pub struct Study {
    /// Short id, e.g. `fig07`.
    pub id: &'static str,
    /// Title of the figure.
    pub title: &'static str,
    /// Its runs.
    pub runs: Vec<RunSpec>,
    /// Plots: a kind and the runs (indices into `runs`) in each plot, with a title.
    pub plots: Vec<(PlotKind, String, Vec<usize>)>,
    /// Whether the report shows the runs' snapshot pictures.
    pub snapshots: bool,
    /// The claims and our numbers.
    pub claims: fn(&[RunResult]) -> Vec<Claim>,
    /// What was chosen where the paper is silent, and how `--quick` differs.
    pub notes: &'static str,
}

/// What a finished run left: its curves and its summary.
#[derive(Clone, Debug, Default)]
pub struct RunResult {
    /// Its folder.
    pub dir: PathBuf,
    /// Legend text.
    pub label: String,
    /// (depth Å, load nN) of `load_depth.csv` (`load_mean_nN`).
    pub curve: Vec<(f64, f64)>,
    /// (time ps, depth Å) of `load_depth.csv`.
    pub time_depth: Vec<(f64, f64)>,
    /// (time ps, temperature K) of `thermo.csv`.
    pub temperature: Vec<(f64, f64)>,
    /// `summary.json`.
    pub summary: serde_json::Value,
    /// `log.txt`.
    pub log: String,
    /// MD time step, ps.
    pub timestep_ps: f64,
    /// Indenter radius of a cylinder (from the run's `config.toml`), Å.
    pub radius_a: Option<f64>,
    /// Why the run failed, if it did.
    pub failed: Option<String>,
}

impl RunResult {
    /// Depth of the first load drop, Å.
    pub fn first_drop(&self) -> Option<f64> {
        self.summary["first_load_drop"]["depth_A"].as_f64()
    }

    /// The loading part of the curve (up to the deepest point).
    pub fn loading(&self) -> &[(f64, f64)] {
        let deepest = self.curve.iter().enumerate().fold(0, |b, (k, p)| if p.0 > self.curve[b].0 { k } else { b });
        if self.curve.is_empty() { &[] } else { &self.curve[..=deepest] }
    }

    /// The load at `depth` on the loading part (linear between samples), nN.
    pub fn load_at(&self, depth: f64) -> Option<f64> {
        let c = self.loading();
        c.windows(2).find(|w| w[0].0 <= depth && depth <= w[1].0).map(|w| {
            let t = if w[1].0 > w[0].0 { (depth - w[0].0) / (w[1].0 - w[0].0) } else { 0.0 };
            w[0].1 + t * (w[1].1 - w[0].1)
        })
    }

    /// The deepest depth of the loading part, Å.
    pub fn max_depth(&self) -> f64 {
        self.loading().last().map_or(0.0, |p| p.0)
    }
}

/// One of the paper's claims beside our number.
#[derive(Clone, Debug)]
pub struct Claim {
    /// What the paper says.
    pub paper: String,
    /// What our runs give.
    pub ours: String,
    /// Whether ours agrees (None: nothing to decide, e.g. a missing run).
    pub agrees: Option<bool>,
}

fn claim(paper: &str, ours: String, agrees: Option<bool>) -> Claim {
    Claim { paper: paper.to_string(), ours, agrees }
}

/// `indenter.stages` of one loading at `v` m/s to `depth_nm`, unloading at `v` if `unload`.
fn stages(v: f64, depth_nm: f64, unload: bool) -> String {
    let back = if unload { format!(", {{velocity_m_per_s=-{v:?}, to_depth_nm=0.0}}") } else { String::new() };
    format!("indenter.stages=[{{velocity_m_per_s={v:?}, to_depth_nm={depth_nm:?}}}{back}]")
}

/// The reduced coupled model of `--quick`: a 40 nm × 25 nm workpiece, a 13.3 nm × 10 nm MD
/// region, three levels.
fn quick_coupled(v: f64, depth_nm: f64, unload: bool) -> Vec<String> {
    vec![
        "workpiece.width_nm=40.0".into(),
        "workpiece.height_nm=25.0".into(),
        "md.region_width_nm=13.3".into(),
        "md.region_height_nm=10.0".into(),
        "gimp.levels=3".into(),
        stages(v, depth_nm, unload),
    ]
}

/// [`quick_coupled`] on a workpiece of `w` × `h` nm with an MD region of `mw` × `mh` nm.
fn quick_sized(v: f64, depth_nm: f64, [w, h, mw, mh]: [f64; 4]) -> Vec<String> {
    let mut s = quick_coupled(v, depth_nm, false);
    s[0] = format!("workpiece.width_nm={w:?}");
    s[1] = format!("workpiece.height_nm={h:?}");
    s[2] = format!("md.region_width_nm={mw:?}");
    s[3] = format!("md.region_height_nm={mh:?}");
    s
}

fn run(name: &str, scenario: &str, label: &str, sets: &[&str], quick: Vec<String>) -> RunSpec {
    RunSpec {
        name: name.into(),
        scenario: scenario.into(),
        label: label.into(),
        sets: sets.iter().map(|s| s.to_string()).collect(),
        quick,
    }
}

/// The constant C of P = C (h − h²/2R) (paper Eq. 11) fitted by least squares to the loading
/// curve between 1 Å and 80 % of the first drop (or of the deepest point), nN/Å.
pub fn elastic_constant(r: &RunResult, radius_a: f64) -> Option<f64> {
    let end = 0.8 * r.first_drop().unwrap_or(r.max_depth());
    let (mut num, mut den) = (0.0, 0.0);
    for &(h, p) in r.loading() {
        if h >= 1.0 && h <= end {
            let g = h - 0.5 * h * h / radius_a;
            num += g * p;
            den += g * g;
        }
    }
    (den > 0.0).then(|| num / den)
}

/// The largest |P₁ − P₂| over depths from 1 Å to `upto`, relative to P₂ at that depth.
pub fn max_relative_difference(a: &RunResult, b: &RunResult, upto: f64) -> Option<f64> {
    let mut worst: Option<f64> = None;
    for &(h, pb) in b.loading() {
        if h < 1.0 || h > upto || pb <= 0.0 {
            continue;
        }
        if let Some(pa) = a.load_at(h) {
            let d = (pa - pb).abs() / pb;
            worst = Some(worst.map_or(d, |w: f64| w.max(d)));
        }
    }
    worst
}

fn fmt_opt(x: Option<f64>, unit: &str) -> String {
    x.map_or("none".to_string(), |v| format!("{v:.2} {unit}"))
}

fn list(results: &[RunResult], f: impl Fn(&RunResult) -> String) -> String {
    results.iter().map(|r| format!("{}: {}", r.label, f(r))).collect::<Vec<_>>().join("; ")
}

/// "label: value unit; …" of one value per run.
fn list_values(results: &[RunResult], values: &[Option<f64>], unit: &str) -> String {
    results
        .iter()
        .zip(values)
        .map(|(r, v)| format!("{}: {}", r.label, fmt_opt(*v, unit)))
        .collect::<Vec<_>>()
        .join("; ")
}

fn monotone(v: &[Option<f64>], increasing: bool) -> Option<bool> {
    let v: Option<Vec<f64>> = v.iter().copied().collect();
    let v = v?;
    Some(v.windows(2).all(|w| if increasing { w[1] > w[0] } else { w[1] < w[0] }))
}

/// Speed claims of Fig. 7 for runs in increasing speed.
fn speed_claims(r: &[RunResult]) -> Vec<Claim> {
    let drops: Vec<Option<f64>> = r.iter().map(|x| x.first_drop()).collect();
    let probe = 0.5
        * drops
            .iter()
            .flatten()
            .fold(f64::MAX, |a, &b| a.min(b))
            .min(r.iter().map(|x| x.max_depth()).fold(f64::MAX, f64::min));
    let loads: Vec<Option<f64>> = r.iter().map(|x| x.load_at(probe)).collect();
    vec![
        claim(
            "the load is higher at a higher speed, at a fixed depth",
            format!("load at {probe:.1} Å — {}", list(r, |x| fmt_opt(x.load_at(probe), "nN"))),
            monotone(&loads, true),
        ),
        claim(
            "the first slip comes at a larger depth when the speed is lower",
            format!("first load drop — {}", list(r, |x| fmt_opt(x.first_drop(), "Å"))),
            monotone(&drops, false),
        ),
    ]
}

fn fig05_claims(r: &[RunResult]) -> Vec<Claim> {
    let x = &r[0];
    // elastic loading slope, and the slope of the constant-speed unloading
    let d1 = x.first_drop().unwrap_or(x.max_depth());
    let fit = |pts: &[(f64, f64)]| -> Option<f64> {
        let n = pts.len() as f64;
        if pts.len() < 3 {
            return None;
        }
        let (mx, my) = (pts.iter().map(|p| p.0).sum::<f64>() / n, pts.iter().map(|p| p.1).sum::<f64>() / n);
        let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
        let sxx: f64 = pts.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
        (sxx > 0.0).then(|| sxy / sxx)
    };
    let load: Vec<(f64, f64)> = x.loading().iter().copied().filter(|p| p.0 >= 0.3 * d1 && p.0 <= 0.8 * d1).collect();
    let n_load = x.loading().len();
    let turn = x.loading().last().map_or(0.0, |p| p.1);
    let unload: Vec<(f64, f64)> =
        x.curve[n_load..].iter().copied().filter(|p| p.1 > 0.2 * turn && p.1 < 0.6 * turn).collect();
    let (s_l, s_u) = (fit(&load), fit(&unload));
    let ratio = s_l.zip(s_u).map(|(a, b)| b / a);
    vec![
        claim(
            "the first load drop (B) marks the first dislocations under the indenter",
            format!("first load drop at {}", fmt_opt(x.first_drop(), "Å")),
            Some(x.first_drop().is_some()),
        ),
        claim(
            "in the constant-speed unloading the curve is parallel to the elastic loading",
            format!(
                "unloading slope {} vs elastic loading slope {}: ratio {}",
                fmt_opt(s_u, "nN/Å"),
                fmt_opt(s_l, "nN/Å"),
                fmt_opt(ratio, "")
            ),
            ratio.map(|q| (0.5..2.0).contains(&q)),
        ),
    ]
}

fn roughness(x: &RunResult) -> Option<f64> {
    // RMS deviation of the load from its ±1 Å running mean on the loading part
    let c = x.loading();
    if c.len() < 5 {
        return None;
    }
    let mut s = 0.0;
    for &(h, p) in c {
        let near: Vec<f64> = c.iter().filter(|q| (q.0 - h).abs() <= 1.0).map(|q| q.1).collect();
        let m = near.iter().sum::<f64>() / near.len() as f64;
        s += (p - m) * (p - m);
    }
    Some((s / c.len() as f64).sqrt())
}

fn fig06_claims(r: &[RunResult]) -> Vec<Claim> {
    let maxes: Vec<f64> = r.iter().map(|x| x.loading().iter().map(|p| p.1).fold(0.0, f64::max)).collect();
    let (lo, hi) = maxes.iter().fold((f64::MAX, f64::MIN), |(l, h), &m| (l.min(m), h.max(m)));
    let spread = (hi - lo) / hi.max(1e-12);
    let (r500, r1000) = (roughness(&r[1]), roughness(&r[2]));
    vec![
        claim(
            "the three contact laws give loads of similar magnitude",
            format!(
                "maximum loads {}; spread {:.1} %",
                list(r, |x| format!("{:.2} nN", x.loading().iter().map(|p| p.1).fold(0.0, f64::max))),
                100.0 * spread
            ),
            Some(spread < 0.25),
        ),
        claim(
            "the repulsive potential's curve is smoother for K = 500 than for K = 1000",
            format!("RMS load noise on loading: K = 500 {}, K = 1000 {}", fmt_opt(r500, "nN"), fmt_opt(r1000, "nN")),
            r500.zip(r1000).map(|(a, b)| a < b),
        ),
    ]
}

fn fig07_claims(r: &[RunResult]) -> Vec<Claim> {
    // runs 0..3: R = 3.6 nm at 7.2, 36, 72 m/s; 3..7: R = 7.2 nm at 1.8, 7.2, 36, 72 m/s
    let mut c = speed_claims(&r[..3]);
    for k in &mut c {
        k.paper = format!("(a, R = 3.6 nm) {}", k.paper);
    }
    let mut b = speed_claims(&r[4..]);
    for k in &mut b {
        k.paper = format!("(b, R = 7.2 nm, 7.2–72 m/s) {}", k.paper);
    }
    c.extend(b);
    let upto = r[3].first_drop().unwrap_or(r[3].max_depth()).min(r[4].first_drop().unwrap_or(r[4].max_depth()));
    let d = max_relative_difference(&r[3], &r[4], upto);
    c.push(claim(
        "(b) at 1.8 m/s the curve is almost identical to the one at 7.2 m/s (quasi-static)",
        format!(
            "largest difference from 1 Å to {upto:.1} Å: {}",
            d.map_or("n/a".into(), |v| format!("{:.1} %", 100.0 * v))
        ),
        d.map(|v| v < 0.05),
    ));
    c
}

fn fig08_claims(r: &[RunResult]) -> Vec<Claim> {
    let slopes: Vec<Option<f64>> = r.iter().map(|x| x.radius_a.and_then(|a| elastic_constant(x, a))).collect();
    vec![claim(
        "the elastic slope increases with the indenter radius (fixed workpiece)",
        format!("C of P = C(h − h²/2R) — {}", list_values(r, &slopes, "nN/Å")),
        monotone(&slopes, true),
    )]
}

fn fig09_claims(r: &[RunResult]) -> Vec<Claim> {
    let slopes: Vec<Option<f64>> = r.iter().map(|x| x.radius_a.and_then(|a| elastic_constant(x, a))).collect();
    let s: Vec<f64> = slopes.iter().flatten().copied().collect();
    let spread = if s.len() == r.len() && !s.is_empty() {
        let m = s.iter().sum::<f64>() / s.len() as f64;
        Some((s.iter().fold(f64::MIN, |a, &b| a.max(b)) - s.iter().fold(f64::MAX, |a, &b| a.min(b))) / m)
    } else {
        None
    };
    vec![claim(
        "with the workpiece scaled with the radius, the elastic slopes are the same",
        format!(
            "C of P = C(h − h²/2R) — {}; spread {}",
            list_values(r, &slopes, "nN/Å"),
            spread.map_or("n/a".into(), |v| format!("{:.1} %", 100.0 * v))
        ),
        spread.map(|v| v < 0.15),
    )]
}

fn fig10_claims(r: &[RunResult]) -> Vec<Claim> {
    let (c, m) = (&r[0], &r[1]);
    let upto = m.first_drop().unwrap_or(m.max_depth());
    let d = max_relative_difference(c, m, upto);
    vec![
        claim(
            "the coupled model agrees reasonably well with pure MD of the whole workpiece",
            format!(
                "largest difference from 1 Å to the first drop ({upto:.1} Å): {}",
                d.map_or("n/a".into(), |v| format!("{:.1} %", 100.0 * v))
            ),
            d.map(|v| v < 0.10),
        ),
        claim(
            "(same first slip)",
            format!(
                "first load drop: coupled {}, pure MD {}",
                fmt_opt(c.first_drop(), "Å"),
                fmt_opt(m.first_drop(), "Å")
            ),
            c.first_drop().zip(m.first_drop()).map(|(a, b)| (a - b).abs() < 0.1 * b),
        ),
    ]
}

fn fig11_claims(r: &[RunResult]) -> Vec<Claim> {
    let x = &r[0];
    let passed = x.log.matches("passed into the continuum").count();
    let detected = x.log.matches("dislocation detected").count();
    vec![claim(
        "dislocations from under the indenter form slip bands in MD and continue as discrete dislocations in the continuum",
        format!("{detected} detections in the band, {passed} dislocations passed into the continuum"),
        Some(passed > 0),
    )]
}

fn fig12_claims(r: &[RunResult]) -> Vec<Claim> {
    let x = &r[0];
    vec![claim(
        "with the wedge, slip starts shortly after contact, at about 4 Å",
        format!("first load drop at {}", fmt_opt(x.first_drop(), "Å")),
        x.first_drop().map(|d| d < 8.0),
    )]
}

fn fig13_claims(r: &[RunResult]) -> Vec<Claim> {
    let rise: Vec<Option<f64>> = r
        .iter()
        .map(|x| {
            // thermo.csv starts with the indentation (the equilibration comes before it)
            let (t0, start) = *x.temperature.first()?;
            let end = x.temperature.last()?.1;
            let span = x.temperature.last()?.0 - t0;
            (span > 0.0).then(|| (end - start) / span)
        })
        .collect();
    vec![claim(
        "the temperature rises fastest at 360 m/s",
        format!("mean rate of rise during indentation — {}", list_values(r, &rise, "K/ps")),
        monotone(&rise, true),
    )]
}

fn fig14_claims(r: &[RunResult]) -> Vec<Claim> {
    let upto = r.iter().map(|x| x.max_depth()).fold(f64::MAX, f64::min);
    let peak = r.iter().map(|x| x.loading().iter().map(|p| p.1).fold(0.0, f64::max)).fold(0.0, f64::max);
    let mut worst: f64 = 0.0;
    let mut h = 2.0;
    while h <= upto {
        let l: Vec<f64> = r.iter().filter_map(|x| x.load_at(h)).collect();
        if l.len() == r.len() {
            worst = worst.max(l.iter().fold(f64::MIN, |a, &b| a.max(b)) - l.iter().fold(f64::MAX, |a, &b| a.min(b)));
        }
        h += 0.5;
    }
    let drops: Vec<f64> = r.iter().filter_map(|x| x.first_drop()).collect();
    let drop_spread = (drops.len() == r.len() && !drops.is_empty())
        .then(|| drops.iter().fold(f64::MIN, |a, &b| a.max(b)) - drops.iter().fold(f64::MAX, |a, &b| a.min(b)));
    vec![
        claim(
            "the load-depth curves at the four temperatures overlap",
            format!(
                "largest spread of the load across temperatures from 2 Å to {upto:.1} Å: {:.1} % of the peak load",
                100.0 * worst / peak.max(1e-12)
            ),
            Some(worst / peak.max(1e-12) < 0.15),
        ),
        claim(
            "the onset of slip does not depend on the temperature (wedge)",
            format!("first load drop — {}", list(r, |x| fmt_opt(x.first_drop(), "Å"))),
            drop_spread.map(|s| s < 2.0),
        ),
    ]
}

fn fig15_claims(r: &[RunResult]) -> Vec<Claim> {
    vec![claim(
        "the slip patterns differ between temperatures although the loads are nearly the same",
        format!("final loads — {}; see the close-ups", list(r, |x| fmt_opt(x.curve.last().map(|p| p.1), "nN"))),
        None,
    )]
}

/// Every study of the paper, in figure order.
pub fn all() -> Vec<Study> {
    let q = quick_coupled;
    let mut v = Vec::new();
    v.push(Study {
        id: "fig05",
        title: "Fig. 5 — load–depth curve of a cylindrical indenter, and the workpiece at its stages",
        runs: vec![run("fig05", "fig05_cylinder.toml", "R = 3.6 nm, 72 m/s", &[], q(72.0, 1.5, true))],
        plots: vec![(PlotKind::LoadDepth, "Fig. 5a: load–depth, cylinder R = 3.6 nm".into(), vec![0])],
        snapshots: true,
        claims: fig05_claims,
        notes: "R = 3.6 nm at 72 m/s to 2 nm and back (the paper does not give them). Quick: 40 nm × 25 nm, to 1.5 nm.",
    });
    let md_quick = |v: f64| -> Vec<String> {
        vec![
            "workpiece.width_nm=30.0".into(),
            "workpiece.height_nm=15.0".into(),
            format!(
                "indenter.stages=[{{velocity_m_per_s={v:?}, to_depth_nm=1.2}}, {{velocity_m_per_s=0.0, duration_ps=5.0}}, {{velocity_m_per_s=-{v:?}, to_depth_nm=0.0}}]"
            ),
        ]
    };
    v.push(Study {
        id: "fig06",
        title: "Fig. 6 — the force-based contact against the repulsive potential K d³",
        runs: vec![
            run("fig06_force", "fig06_contact_force.toml", "force-based contact", &[], md_quick(72.0)),
            run("fig06_K500", "fig06_contact_K500.toml", "K = 500 eV/Å³", &[], md_quick(72.0)),
            run("fig06_K1000", "fig06_contact_K1000.toml", "K = 1000 eV/Å³", &[], md_quick(72.0)),
        ],
        plots: vec![
            (PlotKind::DepthTime, "Fig. 6a: the indenter's history (72 m/s in, 5 ps hold, 72 m/s out)".into(), vec![0]),
            (PlotKind::LoadDepth, "Fig. 6b-d: contact laws".into(), vec![0, 1, 2]),
        ],
        snapshots: false,
        claims: fig06_claims,
        notes: "Pure MD of a 40 nm × 20 nm workpiece, R = 3.6 nm (the paper does not size these runs). Quick: 30 nm × 15 nm, to 1.2 nm.",
    });
    let mut r7 = Vec::new();
    for (v, vn) in [(7.2, "7.2"), (36.0, "36"), (72.0, "72")] {
        r7.push(run(
            &format!("fig07a_v{vn}"),
            &format!("fig07a_R3.6nm_v{vn}.toml"),
            &format!("R = 3.6 nm, {vn} m/s"),
            &[],
            q(v, 1.0, false),
        ));
    }
    for (v, vn) in [(1.8, "1.8"), (7.2, "7.2"), (36.0, "36"), (72.0, "72")] {
        // (an MD region wider than the cylinder)
        let quick = quick_sized(v, 1.0, [48.0, 25.0, 16.0, 10.0]);
        r7.push(run(
            &format!("fig07b_v{vn}"),
            &format!("fig07b_R7.2nm_v{vn}.toml"),
            &format!("R = 7.2 nm, {vn} m/s"),
            &[],
            quick,
        ));
    }
    v.push(Study {
        id: "fig07",
        title: "Fig. 7 — effect of the indentation speed",
        runs: r7,
        plots: vec![
            (PlotKind::LoadDepth, "Fig. 7a: R = 3.6 nm at 7.2, 36, 72 m/s".into(), vec![0, 1, 2]),
            (PlotKind::LoadDepth, "Fig. 7b: R = 7.2 nm at 1.8, 7.2, 36, 72 m/s".into(), vec![3, 4, 5, 6]),
        ],
        snapshots: false,
        claims: fig07_claims,
        notes: "The paper's coupled model, loading to 2 nm. Quick: 40 nm × 25 nm (R = 3.6 nm) and 48 nm × 25 nm with a 16 nm wide MD region (R = 7.2 nm), to 1 nm (the R = 7.2 nm runs then stay elastic).",
    });
    v.push(Study {
        id: "fig08",
        title: "Fig. 8 — effect of the indenter radius (fixed workpiece)",
        runs: [("3.6", 3.6), ("7.2", 7.2), ("14.4", 14.4)]
            .iter()
            .map(|(n, _)| {
                // one workpiece for all three, its MD region wider than the largest cylinder
                let quick = quick_sized(72.0, 1.0, [90.0, 40.0, 30.0, 12.0]);
                run(&format!("fig08_R{n}"), &format!("fig08_R{n}nm.toml"), &format!("R = {n} nm"), &[], quick)
            })
            .collect(),
        plots: vec![(PlotKind::LoadDepth, "Fig. 8: R = 3.6, 7.2, 14.4 nm at 72 m/s".into(), vec![0, 1, 2])],
        snapshots: false,
        claims: fig08_claims,
        notes: "72 m/s to 2 nm on the paper's workpiece. Quick: 90 nm × 40 nm with a 30 nm × 12 nm MD region, to 1 nm.",
    });
    let scaled = |f: f64, r: f64| -> Vec<String> {
        let mut s = quick_sized(72.0, 1.0, [40.0 * f, 25.0 * f, 13.3 * f, 10.0 * f]);
        s.push(format!("indenter.radius_nm={r:?}"));
        s
    };
    v.push(Study {
        id: "fig09",
        title: "Fig. 9 — workpiece scaled with the indenter radius",
        runs: vec![
            run("fig09_R3.6", "fig09_R3.6nm_scaled.toml", "R = 3.6 nm (quick: 3.6 nm)", &[], scaled(1.0, 3.6)),
            run("fig09_R7.2", "fig09_R7.2nm_scaled.toml", "R = 7.2 nm (quick: 5.4 nm)", &[], scaled(1.5, 5.4)),
            run("fig09_R14.4", "fig09_R14.4nm_scaled.toml", "R = 14.4 nm (quick: 7.2 nm)", &[], scaled(2.0, 7.2)),
        ],
        plots: vec![(PlotKind::LoadDepth, "Fig. 9: R and workpiece scaled together, 72 m/s".into(), vec![0, 1, 2])],
        snapshots: false,
        claims: fig09_claims,
        notes: "The R = 7.2 nm run is the paper's model; the others are it scaled by R / 7.2 nm. Quick: R = 3.6, 5.4, 7.2 nm on 40 × 25, 60 × 37.5, 80 × 50 nm (MD regions scaled from 13.3 nm × 10 nm: a smaller one would be all transition zones), to 1 nm.",
    });
    v.push(Study {
        id: "fig10",
        title: "Fig. 10 — the coupled model against pure MD of the whole workpiece",
        runs: vec![
            run("fig10_coupled", "fig10_coupled_vs_md.toml", "coupled MD–GIMP", &[], q(72.0, 1.2, false)),
            run("fig10_md", "fig10_coupled_vs_md.toml", "pure MD", &["method=\"md\""], q(72.0, 1.2, false)),
        ],
        plots: vec![(
            PlotKind::LoadDepth,
            "Fig. 10: coupled vs pure MD, R = 7.2 nm (quick: 3.6 nm)".into(),
            vec![0, 1],
        )],
        snapshots: false,
        claims: fig10_claims,
        notes: "R = 7.2 nm at 72 m/s to 2 nm. Quick: 40 nm × 25 nm, R = 3.6 nm, to 1.2 nm.",
    });
    if let Some(s) = v.last_mut() {
        for r in &mut s.runs {
            r.quick.push("indenter.radius_nm=3.6".into());
        }
    }
    v.push(Study {
        id: "fig11",
        title: "Fig. 11 — slip bands, discrete dislocations and σ_y (all three scales)",
        runs: vec![run("fig11", "fig11_slip_bands.toml", "three scales", &[], {
            let mut s = q(72.0, 1.8, false);
            s.push("gimp.levels=3".into());
            s
        })],
        plots: vec![(PlotKind::LoadDepth, "Fig. 11: the three-scale run".into(), vec![0])],
        snapshots: true,
        claims: fig11_claims,
        notes: "Passing dislocations from MD into DD is experimental (docs/validation.md). Quick: 40 nm × 25 nm, to 1.8 nm.",
    });
    v.push(Study {
        id: "fig12",
        title: "Fig. 12 — the 120° wedge",
        runs: vec![run("fig12", "fig12_wedge.toml", "wedge 120°, 72 m/s", &[], q(72.0, 1.2, true))],
        plots: vec![(PlotKind::LoadDepth, "Fig. 12a: wedge load–depth".into(), vec![0])],
        snapshots: true,
        claims: fig12_claims,
        notes: "Sharp apex, 72 m/s to 2 nm and back. Quick: 40 nm × 25 nm, to 1.2 nm.",
    });
    v.push(Study {
        id: "fig13",
        title: "Fig. 13 — temperature of 2337 atoms under a wedge at three speeds",
        runs: vec![
            run("fig13_v36", "fig13_temperature_v36.toml", "36 m/s", &[], vec![]),
            run("fig13_v72", "fig13_temperature_v72.toml", "72 m/s", &[], vec![]),
            run("fig13_v360", "fig13_temperature_v360.toml", "360 m/s", &[], vec![]),
        ],
        plots: vec![(PlotKind::TemperatureTime, "Fig. 13: temperature vs time".into(), vec![0, 1, 2])],
        snapshots: false,
        claims: fig13_claims,
        notes: "Pure MD, no thermostat, 300 K start with 5 ps of equilibration. The same in quick mode.",
    });
    // (Fig. 15 shows the last frames of Fig. 14's runs)
    let fig14_runs: Vec<RunSpec> = [0, 100, 200, 300]
        .iter()
        .map(|t| {
            run(&format!("fig14_T{t}"), &format!("fig14_wedge_T{t}K.toml"), &format!("{t} K"), &[], q(36.0, 1.2, false))
        })
        .collect();
    v.push(Study {
        id: "fig14",
        title: "Fig. 14 — wedge load–depth at four temperatures (36 m/s)",
        runs: fig14_runs.clone(),
        plots: vec![(PlotKind::LoadDepth, "Fig. 14: wedge at 0, 100, 200, 300 K".into(), vec![0, 1, 2, 3])],
        snapshots: false,
        claims: fig14_claims,
        notes: "The four temperatures are ours (the paper does not list them). Quick: 40 nm × 25 nm, to 1.2 nm.",
    });
    v.push(Study {
        id: "fig15",
        title: "Fig. 15 — slip patterns at four temperatures (the last frames of Fig. 14's runs)",
        runs: fig14_runs,
        plots: vec![],
        snapshots: true,
        claims: fig15_claims,
        notes: "The runs of Fig. 14: at 36 m/s the last frame is at 50 ps and 18 Å (quick: 12 Å).",
    });
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    fn curve(f: impl Fn(f64) -> f64) -> RunResult {
        RunResult { curve: (0..=100).map(|k| (k as f64 * 0.2, f(k as f64 * 0.2))).collect(), ..Default::default() }
    }

    #[test]
    fn the_elastic_constant_of_eq_11_is_recovered() {
        let r = 72.0;
        let x = curve(|h| 3.0 * (h - 0.5 * h * h / r));
        assert!((elastic_constant(&x, r).unwrap() - 3.0).abs() < 1e-12);
    }

    #[test]
    fn differences_and_loads_are_read_off_the_loading_part() {
        let a = curve(|h| 2.0 * h);
        let b = curve(|h| 2.2 * h);
        assert!((max_relative_difference(&a, &b, 10.0).unwrap() - (0.2 / 2.2)).abs() < 1e-12);
        assert!((a.load_at(3.1).unwrap() - 6.2).abs() < 1e-12);
        assert_eq!(a.max_depth(), 20.0);
    }

    #[test]
    fn run_names_are_unique_and_scenarios_exist() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
        let mut seen = std::collections::BTreeMap::new();
        for s in all() {
            for r in &s.runs {
                assert!(root.join(&r.scenario).exists(), "{}: no {}", s.id, r.scenario);
                if let Some(prev) = seen.insert(r.name.clone(), (r.scenario.clone(), r.sets.clone())) {
                    assert_eq!(prev, (r.scenario.clone(), r.sets.clone()), "{} names two different runs", r.name);
                }
            }
        }
    }
}
