//! `nanoindent lattice`: the relaxed 2D lattice of a potential as JSON.

use anyhow::Result;
use nanoindent_core::units::EV_PER_A2_TO_N_PER_M;
use nanoindent_md::Eam;
use nanoindent_md::cauchy_born::lattice_properties;

/// Arguments of `lattice`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// `builtin:Cu-zjw04` or a LAMMPS funcfl (*.eam) / setfl (*.eam.alloy) file.
    #[arg(long, default_value = nanoindent_md::eam::BUILTIN_ZJW04)]
    pub potential: String,
}

/// Prints r0_A, energy_eV, C11, C12, C66 (eV/Å² per layer), the same in N/m, and nu.
pub fn run(a: Args) -> Result<()> {
    let eam = Eam::load(&a.potential)?;
    let p = lattice_properties(&eam);
    let out = serde_json::json!({
        "potential": a.potential,
        "r0_A": p.r0_a,
        "energy_eV": p.energy_ev,
        "rho": p.rho,
        "C11": p.c11,
        "C12": p.c12,
        "C66": p.c66,
        "C11_N_per_m": p.c11 * EV_PER_A2_TO_N_PER_M,
        "C12_N_per_m": p.c12 * EV_PER_A2_TO_N_PER_M,
        "C66_N_per_m": p.c66 * EV_PER_A2_TO_N_PER_M,
        "nu": p.nu(),
    });
    super::print_out(&serde_json::to_string_pretty(&out)?)?;
    Ok(())
}
