//! `nanoindent forces`: EAM forces and energies of an extended XYZ configuration.

use anyhow::{Context, Result, bail};
use nanoindent_core::Vec2;
use nanoindent_md::{Atoms, Eam, EamForces, ForceOptions, NeighborList, SimBox};
use std::path::PathBuf;

/// Arguments of `forces`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// `builtin:Cu-zjw04` or a LAMMPS funcfl (*.eam) / setfl (*.eam.alloy) file.
    #[arg(long, default_value = nanoindent_md::eam::BUILTIN_ZJW04)]
    pub potential: String,
    /// Extended XYZ input (Lattice=, pbc=, Properties=species:S:1:pos:R:3; z is ignored).
    #[arg(long)]
    pub input: PathBuf,
    /// Extended XYZ output with forces:R:3 and energies:R:1 per atom.
    #[arg(long)]
    pub output: PathBuf,
}

/// Reads, computes, writes, and prints the total energy (eV).
pub fn run(a: Args) -> Result<()> {
    let eam = Eam::load(&a.potential)?;
    let frame = nanoindent_io::xyz::read(&a.input)?;
    let (atoms, bx) = atoms_from_frame(&frame, eam.mass_amu).with_context(|| format!("in {}", a.input.display()))?;
    let (energy, atoms) = evaluate(eam, atoms, bx)?;
    let forces: Vec<[f64; 3]> = atoms.f.iter().map(|f| [f.x, f.y, 0.0]).collect();
    let text = nanoindent_io::xyz::to_text_with_forces(&frame, &forces, &atoms.energy, energy);
    nanoindent_io::write_atomic(&a.output, text.as_bytes())
        .with_context(|| format!("writing {}", a.output.display()))?;
    super::print_out(&format!("{energy:.10}"))?;
    Ok(())
}

/// Atoms and box of an extended XYZ frame: x, y of every atom; a periodic direction needs its cell
/// vector along that axis.
pub fn atoms_from_frame(frame: &nanoindent_io::xyz::XyzFrame, mass_amu: f64) -> Result<(Atoms, SimBox)> {
    let x: Vec<Vec2> = frame.pos.iter().map(|p| Vec2::new(p[0], p[1])).collect();
    if let Some(s) = frame.species.iter().find(|s| **s != frame.species[0]) {
        bail!("one species is supported, found {} and {s}", frame.species[0]);
    }
    let periodic = [frame.pbc[0], frame.pbc[1]];
    let (lo, hi) = match frame.lattice {
        Some(l) => {
            for (d, axis) in [(0usize, "a"), (1, "b")] {
                let other = l[d][1 - d];
                if periodic[d] && other.abs() > 1e-12 {
                    bail!(
                        "periodic cell vector {axis} must lie along {} (orthogonal cells only)",
                        if d == 0 { "x" } else { "y" }
                    );
                }
            }
            let o = Vec2::new(frame.origin[0], frame.origin[1]);
            (o, o + Vec2::new(l[0][0], l[1][1]))
        }
        None => {
            if periodic[0] || periodic[1] {
                bail!("pbc is set but no Lattice= is given");
            }
            (Vec2::ZERO, Vec2::ONE)
        }
    };
    Ok((Atoms::new(x, mass_amu), SimBox::new(lo, hi, periodic)))
}

/// Forces, per-atom energies and total energy (eV) of `atoms`, positions left as given.
pub fn evaluate(eam: Eam, mut atoms: Atoms, bx: SimBox) -> Result<(f64, Atoms)> {
    let original = atoms.x.clone();
    let mut nl = NeighborList::new(eam.cutoff_a, 0.5);
    nl.build(&mut atoms.x, &bx)?;
    let mut ff = EamForces::new(eam);
    let e = ff.compute(&mut atoms, &nl, ForceOptions { per_atom_energy: true, per_atom_virial: true });
    atoms.x = original;
    Ok((e, atoms))
}
