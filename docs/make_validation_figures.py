"""Draws the figures of docs/validation.md from run folders (matplotlib).

Usage: python3 make_validation_figures.py LAMMPS_TXT OURS_K10 FORCE K100 K1000
       python3 make_validation_figures.py --gimp MD_QS GIMP_LEVELS GIMP_UNIFORM GIMP_CAUCHY_BORN
       python3 make_validation_figures.py --coupled MD COUPLED
       python3 make_validation_figures.py --three-scale THREE [THREE ...] --md MD [MD ...] --drop DEPTH_A
(the first from `nanoindent run tests/data/lammps/indent/nanoindent.toml` with the contact
settings named in validation.md; the second from the runs of scenarios/check_gimp_vs_md.toml).
"""
import csv
import sys

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt

EV_PER_A_TO_NN = 1.602176634


def ours(folder, column="load_nN"):
    rows = list(csv.DictReader(open(f"{folder}/load_depth.csv")))
    return [float(r["depth_A"]) for r in rows], [float(r[column]) for r in rows]


def lammps(path):
    d, l = [], []
    for line in open(path):
        if line.startswith("#"):
            continue
        w = line.split()
        d.append(float(w[1]))
        l.append(float(w[2]) * EV_PER_A_TO_NN)
    return d, l


def load_figure(series, title, path):
    """Mean load against depth of several run folders: (folder, label, style) each."""
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for folder, label, style in series:
        d, l = ours(folder, "load_mean_nN")
        if style[0].isdigit():
            ax.plot(d, l, color=style, lw=1.0, label=label)
        else:
            ax.plot(d, l, style, lw=1.4, label=label)
    ax.set_xlabel("depth (Å)")
    ax.set_ylabel("load (nN per layer)")
    ax.legend()
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def gimp_figure(md, levels, uniform, cauchy_born):
    """Continuum against MD, quasi-static."""
    load_figure(
        [
            (md, "MD (96,915 atoms)", "k-"),
            (levels, "GIMP linear, 4 levels, cells 8 r0 to r0 (51,840 points)", "C3-"),
            (cauchy_born, "GIMP Cauchy–Born, the same grid", "C2-"),
            (uniform, "GIMP linear, 1 level, cells 2 r0 (84,728 points)", "C0--"),
        ],
        "86.8 nm × 57.8 nm workpiece, cylinder R = 7.2 nm, 7.2 m/s, ZJW04",
        "img/gimp_vs_md.png",
    )


def coupled_figure(md, coupled):
    """Coupled MD-GIMP against pure MD of the whole workpiece (paper Fig. 10)."""
    load_figure(
        [
            (md, "pure MD, whole workpiece (96,915 atoms)", "k-"),
            (coupled, "coupled: 12,154 atoms + 6,682 material points", "C3--"),
        ],
        "86.8 nm × 57.8 nm, MD region 28.9 nm × 21.7 nm, R = 7.2 nm, 72 m/s",
        "img/coupled_vs_md.png",
    )


def smoothed(folder, grid, half_width=0.5):
    """`load_mean_nN` of a run folder averaged over depth ± half_width (Å) at each grid depth."""
    d, l = ours(folder, "load_mean_nN")
    d, l = np.array(d), np.array(l)
    return np.array([l[np.abs(d - g) <= half_width].mean() for g in grid])


def percent_range(a, b, mask):
    p = 100 * (a / b - 1)[mask]
    return f"{p.min():+.1f} … {p.max():+.1f} %"


def three_scale_figure(threes, mds, drop_a):
    """Three-scale runs (realisations: the tip moved by hundredths of an Å) against pure-MD runs of
    the whole workpiece: prints each run and the mean of the three-scale runs against the mean of
    the pure-MD ones, before the first drop (1 Å to drop_a − 0.5) and after it (to the end), and
    draws all of them with both means."""
    end = min(max(ours(f)[0]) for f in threes + mds)
    grid = np.round(np.arange(1.0, end + 1e-9, 0.1), 3)
    md = [smoothed(f, grid) for f in mds]
    ts = [smoothed(f, grid) for f in threes]
    md_mean, ts_mean = np.mean(md, axis=0), np.mean(ts, axis=0)
    before, after = grid <= drop_a - 0.5, grid >= drop_a
    for name, runs, others in [("pure MD", zip(mds, md), True), ("three scales", zip(threes, ts), False)]:
        for f, l in runs:
            ref = np.mean([m for g, m in zip(mds, md) if g != f], axis=0) if others else md_mean
            what = "the other pure-MD runs' mean" if others else "the pure-MD mean"
            print(f"{name} {f}: against {what}: before {percent_range(l, ref, before)}, after {percent_range(l, ref, after)}")
    print(f"three-scale mean against pure-MD mean: before {percent_range(ts_mean, md_mean, before)}, "
          f"after {percent_range(ts_mean, md_mean, after)}")
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for k, l in enumerate(md):
        ax.plot(grid, l, color="0.65", lw=0.8, label=f"pure MD, {len(md)} realisations" if k == 0 else None)
    for k, l in enumerate(ts):
        ax.plot(grid, l, color="C3", alpha=0.35, lw=0.8, label=f"three scales, {len(ts)} realisations" if k == 0 else None)
    ax.plot(grid, md_mean, "k-", lw=1.6, label="pure MD, mean (96,915 atoms)")
    ax.plot(grid, ts_mean, "C3--", lw=1.6, label="three scales, mean (MD + GIMP + discrete dislocations)")
    ax.set_xlabel("depth (Å)")
    ax.set_ylabel("load (nN per layer), averaged over ±0.5 Å")
    ax.legend()
    ax.set_title("86.8 × 57.8 nm, MD region 28.9 × 21.7 nm, R = 3.6 nm, 72 m/s")
    fig.tight_layout()
    fig.savefig("img/three_scale_vs_md.png", dpi=120)


def contact_figures(lmp, k10, force, k100, k1000):
    fig, ax = plt.subplots(figsize=(7, 4.5))
    d, l = lammps(lmp)
    ax.plot(d, l, "k-", lw=3, alpha=0.35, label="LAMMPS fix indent, K = 10 eV/Å³")
    d, l = ours(k10)
    ax.plot(d, l, "C0-", lw=1.2, label="nanoindent, K = 10 eV/Å³")
    ax.set_xlabel("depth (Å)")
    ax.set_ylabel("load (nN per layer)")
    ax.set_xlim(0, 15)
    ax.legend()
    ax.set_title("Cu_u3 slab 19.9 nm × 10.2 nm, cylinder R = 3.6 nm, 72 m/s, 0 K")
    fig.tight_layout()
    fig.savefig("img/md_vs_lammps.png", dpi=120)

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for folder, label, style in [(force, "force-based, F = 2md/Δt²", "k-"), (k10, "potential, K = 10 eV/Å³", "C0-"),
                                 (k100, "potential, K = 100 eV/Å³", "C1-"), (k1000, "potential, K = 1000 eV/Å³", "C2-")]:
        d, l = ours(folder)
        ax.plot(d, l, style, lw=1.2, label=label)
    ax.set_xlabel("depth (Å)")
    ax.set_ylabel("load (nN per layer)")
    ax.set_xlim(0, 8)
    ax.set_ylim(0, 25)
    ax.legend()
    ax.set_title("contact laws before the first load drop (same model)")
    fig.tight_layout()
    fig.savefig("img/contact_laws.png", dpi=120)


if sys.argv[1] == "--gimp":
    gimp_figure(*sys.argv[2:6])
elif sys.argv[1] == "--coupled":
    coupled_figure(*sys.argv[2:4])
elif sys.argv[1] == "--three-scale":
    args = sys.argv[2:]
    at_md, at_drop = args.index("--md"), args.index("--drop")
    three_scale_figure(args[:at_md], args[at_md + 1:at_drop], float(args[at_drop + 1]))
else:
    contact_figures(*sys.argv[1:6])
