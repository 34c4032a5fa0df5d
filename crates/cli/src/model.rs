//! From a validated configuration to a ready-to-run pure-MD indentation model.

use crate::config::{Config, ContactKind, ShapeKind, Sides, ThermostatKind};
use anyhow::{Context, Result};
use nanoindent_core::units::{FORCE_OVER_MASS_TO_A_PER_PS2, M_PER_S_TO_A_PER_PS, NM_TO_A};
use nanoindent_core::{Motion, Shape, Stage, StageEnd, Vec2};
use nanoindent_md::cauchy_born::{LatticeProperties, lattice_properties};
use nanoindent_md::minimize::{MinimizeReport, fire};
use nanoindent_md::thermal_stress::{ThermalStressRun, lattice_thermal_stress};
use nanoindent_md::thermostat::Thermostat;
use nanoindent_md::velocity::create_velocities;
use nanoindent_md::{Atoms, Eam, MdSystem, SimBox};

/// Mixed into the seed of the equilibration's Langevin noise (not the noise of a Langevin
/// thermostat of the run itself).
const EQUILIBRATION_SEED: u64 = 0x5EED_0FE0_11B0;

/// About what fraction of the slowest breathing mode's swing is left after `t_ps` of friction
/// with damping time `tau_ps`, for a mode whose critical damping time is `critical_ps`:
/// (1 + rt) e^(−rt) with r its decay rate under γ = 1/τ — γ/2 when under-damped,
/// γ/2 − √(γ²/4 − ω²) when over-damped, ω when critical (exact there).
pub fn breathing_swing_left(t_ps: f64, tau_ps: f64, critical_ps: f64) -> f64 {
    let (omega, gamma) = (1.0 / (2.0 * critical_ps), 1.0 / tau_ps);
    let rate = 0.5 * gamma - (0.25 * gamma * gamma - omega * omega).max(0.0).sqrt();
    let rt = t_ps * rate;
    (1.0 + rt) * (-rt).exp()
}

/// The contact law with its parameters.
#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize)]
pub enum ContactLaw {
    /// F = 2 m d/Δt².
    Force,
    /// K dⁿ/n.
    Potential {
        /// K, eV/Å^n.
        stiffness: f64,
        /// n.
        exponent: f64,
    },
}

/// A pure-MD indentation model (a coupled one with its continuum); all of it is saved in checkpoints.
#[derive(serde::Serialize, serde::Deserialize)]
pub struct MdModel {
    /// The atoms and their dynamics.
    pub sys: MdSystem,
    /// The relaxed lattice of the potential.
    pub lattice: LatticeProperties,
    /// Indenter shape (none: no indenter).
    pub shape: Option<Shape>,
    /// The continuum and handshake of a coupled model (`method = "coupled"`).
    pub coupling: Option<Box<crate::coupled::Coupling>>,
    /// Contact law.
    pub law: ContactLaw,
    /// Indenter motion.
    pub motion: Motion,
    /// Tip x, Å.
    pub tip_x: f64,
    /// Height of the relaxed surface (where the tip starts), Å.
    pub surface_y: f64,
    /// Thermostat.
    pub thermostat: Thermostat,
    /// Layer thickness, Å.
    pub thickness_a: f64,
    /// Result of the 0 K relaxation (None until relaxed).
    pub relax: Option<MinimizeReport>,
}

/// Largest stable time step of a material, fs: a fifteenth of the shortest vibration period
/// 2π/ω_max, with ω_max = 2 c_L/r0 (the zone-boundary frequency of a close-packed row).
pub fn max_timestep_fs(lat: &LatticeProperties, mass_amu: f64) -> f64 {
    let c_l = (lat.c11 * lat.lattice().area_per_atom() / mass_amu * FORCE_OVER_MASS_TO_A_PER_PS2).sqrt();
    let omega = 2.0 * c_l / lat.r0_a;
    std::f64::consts::TAU / omega / 15.0 * 1000.0
}

/// What `check` prints: the derived model.
#[derive(Debug, serde::Serialize)]
pub struct Derived {
    /// Atoms.
    pub atoms: usize,
    /// Fixed atoms.
    pub fixed_atoms: usize,
    /// Atoms per row.
    pub atoms_per_row: usize,
    /// Rows.
    pub rows: usize,
    /// r0 of the relaxed 2D lattice, Å.
    pub r0_a: f64,
    /// Time step, fs.
    pub timestep_fs: f64,
    /// Largest stable time step, fs.
    pub max_timestep_fs: f64,
    /// Simulated time, ps.
    pub duration_ps: f64,
    /// MD steps.
    pub steps: u64,
}

/// Loads the potential and its lattice, and validates `cfg` against them.
pub fn load_material(cfg: &Config) -> Result<(Eam, LatticeProperties)> {
    let eam = Eam::load(&cfg.material.potential).with_context(|| "material.potential".to_string())?;
    let lat = lattice_properties(&eam);
    cfg.validate(eam.cutoff_a, max_timestep_fs(&lat, eam.mass_amu))?;
    Ok((eam, lat))
}

/// Simulated time of a run, ps.
pub fn duration_ps(cfg: &Config, motion: &Motion) -> f64 {
    let stages = if stage_configs(cfg).is_empty() { f64::INFINITY } else { motion.total_duration() };
    cfg.run.duration_ps.map_or(stages, |t| t.min(stages))
}

/// The indenter stages as configured (none without an indenter).
fn stage_configs(cfg: &Config) -> &[crate::config::StageConfig] {
    cfg.indenter.as_ref().map_or(&[], |i| &i.stages)
}

/// The indenter's shape in internal units.
pub fn indenter_shape(ind: &crate::config::Indenter) -> Shape {
    match ind.shape {
        ShapeKind::Cylinder => Shape::Cylinder { radius_a: ind.radius_nm.unwrap_or(0.0) * NM_TO_A },
        ShapeKind::Wedge => {
            Shape::Wedge { included_angle_deg: ind.included_angle_deg, tip_radius_a: ind.tip_radius_nm * NM_TO_A }
        }
    }
}

/// The indenter stages of a configuration in internal units.
pub fn stages(cfg: &Config) -> Vec<Stage> {
    stage_configs(cfg)
        .iter()
        .map(|s| Stage {
            velocity_a_per_ps: s.velocity_m_per_s * M_PER_S_TO_A_PER_PS,
            until: match (s.to_depth_nm, s.duration_ps) {
                (Some(d), _) => StageEnd::Depth(d * NM_TO_A),
                (None, Some(t)) => StageEnd::Duration(t),
                (None, None) => unreachable!("validated"),
            },
        })
        .collect()
}

/// Builds the model (not yet relaxed).
pub fn build(cfg: &Config) -> Result<(MdModel, Derived)> {
    let (eam, lat) = load_material(cfg)?;
    let geo = lat.lattice();
    let w = &cfg.workpiece;
    let nx = ((w.width_nm * NM_TO_A / geo.r0_a).round() as usize).max(1);
    let ny = (w.height_nm * NM_TO_A / geo.row_spacing()).floor() as usize + 1;
    let mut atoms = Atoms::new(geo.block(nx, ny), eam.mass_amu);
    let fixed_a = w.fixed_bottom_nm.map_or(2.0 * eam.cutoff_a, |f| f * NM_TO_A);
    for (x, fixed) in atoms.x.iter().zip(atoms.fixed.iter_mut()) {
        *fixed = x.y < fixed_a - 1e-9;
    }
    let n_fixed = atoms.fixed.iter().filter(|f| **f).count();
    let lx = nx as f64 * geo.r0_a;
    let top = (ny - 1) as f64 * geo.row_spacing();
    let periodic = [w.sides == Sides::Periodic, false];
    let bx = SimBox::new(Vec2::new(0.0, 0.0), Vec2::new(lx, top), periodic);
    let dt_ps = cfg.md.timestep_fs * 1e-3;
    let sys = MdSystem::new(atoms, bx, eam, cfg.md.skin_a, dt_ps)
        .with_context(|| format!("workpiece.width_nm = {}: too narrow for periodic sides", w.width_nm))?;
    let ind = cfg.indenter.as_ref();
    let shape = ind.map(indenter_shape);
    let law = match ind.map(|i| (i.contact, i.stiffness_ev_per_a3, i.exponent)) {
        Some((ContactKind::Potential, stiffness, exponent)) => ContactLaw::Potential { stiffness, exponent },
        _ => ContactLaw::Force,
    };
    let motion = Motion::new(stages(cfg));
    let t = &cfg.temperature;
    let target = t.target_k.unwrap_or(t.initial_k);
    let thermostat = match t.thermostat {
        ThermostatKind::None => Thermostat::None,
        ThermostatKind::Rescale => Thermostat::Rescale {
            target_k: target,
            every: t.rescale_every_steps,
            window_k: t.rescale_window_k,
            fraction: t.rescale_fraction,
        },
        ThermostatKind::Langevin => Thermostat::Langevin { target_k: target, damping_ps: t.damping_ps, seed: t.seed },
    };
    let duration = duration_ps(cfg, &motion);
    let n = sys.atoms.len();
    let derived = Derived {
        atoms: n,
        fixed_atoms: n_fixed,
        atoms_per_row: nx,
        rows: ny,
        r0_a: lat.r0_a,
        timestep_fs: cfg.md.timestep_fs,
        max_timestep_fs: max_timestep_fs(&lat, sys.atoms.mass_amu),
        duration_ps: duration,
        steps: (duration / dt_ps).ceil() as u64,
    };
    let tip_x = ind.and_then(|i| i.x_nm).map_or(0.5 * lx, |x| x * NM_TO_A);
    let model = MdModel {
        sys,
        lattice: lat,
        shape,
        coupling: None,
        law,
        motion,
        tip_x,
        surface_y: top,
        thermostat,
        thickness_a: cfg.material.layer_thickness_a,
        relax: None,
    };
    Ok((model, derived))
}

impl MdModel {
    /// Relaxes the workpiece at 0 K, puts the tip on the relaxed surface, then gives the atoms
    /// their initial temperature (and thermalises them, which moves depth zero to the
    /// thermalised surface); returns the height of the relaxed 0 K surface, Å.
    pub fn prepare(&mut self, cfg: &Config) -> Result<f64> {
        let rep = fire(&mut self.sys, cfg.relax.force_tolerance_ev_per_a, cfg.relax.max_iterations)?;
        self.relax = Some(rep);
        // the highest mobile atom (a coupled model's driven atoms reach the surface at its
        // corners, unrelaxed)
        let a = &self.sys.atoms;
        self.surface_y = (0..a.len()).filter(|&k| !a.fixed[k]).map(|k| a.x[k].y).fold(f64::MIN, f64::max);
        let relaxed_surface_y = self.surface_y;
        let t = &cfg.temperature;
        create_velocities(&mut self.sys.atoms, t.initial_k, t.seed);
        self.sys.compute_forces();
        if t.initial_k > 0.0
            && cfg.coupling.continuum_thermal_expansion
            && let Some(c) = self.coupling.as_mut()
        {
            // the continuum of the 0 K constants would hold the hot MD region at its 0 K size
            // (and pull it back there); the lattice's thermal stress lets it expand
            let run = ThermalStressRun::default();
            let stress = lattice_thermal_stress(&self.sys.forces.eam, self.lattice.r0_a, t.initial_k, t.seed, run)
                .context("measuring the lattice's thermal stress")?;
            c.solver.set_thermal_stress(stress);
        }
        if t.equilibrate_ps > 0.0 && t.initial_k > 0.0 {
            // Thermalise without the indenter (a coupled model with its continuum, which takes
            // up the thermal expansion of the MD region). The thermal pressure that appears in
            // the first tenth of a picosecond sets the whole workpiece breathing, its top rising
            // and falling by more than an ångström over the quarter-wave period 4H/c; undamped,
            // that swing is an error of as much in the depth. Langevin friction on the atoms
            // (and as much damping in the continuum) near the critical damping of the slowest
            // such mode lets the workpiece settle at its expanded shape.
            let damping_ps = t.equilibrate_damping_ps.unwrap_or_else(|| self.breathing_damping_ps(cfg));
            let hold = Thermostat::Langevin { target_k: t.initial_k, damping_ps, seed: t.seed ^ EQUILIBRATION_SEED };
            let mut steps = (t.equilibrate_ps / self.sys.dt_ps).round() as u64;
            let mut continuum_damping = None;
            if let Some(c) = self.coupling.as_mut() {
                steps = steps.div_ceil(c.substeps as u64) * c.substeps as u64;
                continuum_damping = Some(std::mem::replace(&mut c.solver.damping_per_ps, 1.0 / damping_ps));
            }
            for _ in 0..steps {
                crate::indent::thermalise_step(self, hold)?;
            }
            if let (Some(c), Some(d)) = (self.coupling.as_mut(), continuum_damping) {
                c.solver.damping_per_ps = d;
            }
            self.sys.step = 0;
            // depth zero is the mean height of the thermalised top row under the tip; the
            // force-based contact would fling out in one step any atom found inside the
            // indenter, so the tip starts just clear of the highest atom, at a negative depth
            let (mean, highest) = self.top_row_heights();
            self.surface_y = mean;
            self.motion.depth_a = mean - highest.max(mean);
        }
        Ok(relaxed_surface_y)
    }

    /// The Langevin damping time, ps, that damps the workpiece's slowest breathing mode
    /// critically: the quarter wave of its height over the fixed bottom, ω = π c / (2H), or
    /// with free sides the half wave of its width, π c / W, whichever is slower, with c =
    /// √(C11/ρ) the longitudinal wave speed of the layer; τ = 1/(2ω).
    pub fn breathing_damping_ps(&self, cfg: &Config) -> f64 {
        let lat = &self.lattice;
        let area_per_atom = 0.5 * 3f64.sqrt() * lat.r0_a * lat.r0_a;
        let density = self.sys.atoms.mass_amu / area_per_atom;
        let c = (lat.c11 / (density * nanoindent_core::units::MVV_TO_EV)).sqrt();
        let w = &cfg.workpiece;
        let mut omega = std::f64::consts::PI * c / (2.0 * w.height_nm * NM_TO_A);
        if w.sides == Sides::Free {
            omega = omega.min(std::f64::consts::PI * c / (w.width_nm * NM_TO_A));
        }
        1.0 / (2.0 * omega)
    }

    /// Mean height of the top row of mobile atoms within 5 nm of the tip axis (all of the top
    /// row if none is that close), and the height of the highest mobile atom, Å.
    pub fn top_row_heights(&self) -> (f64, f64) {
        let a = &self.sys.atoms;
        let mobile = || (0..a.len()).filter(|&k| !a.fixed[k]);
        let highest = mobile().map(|k| a.x[k].y).fold(f64::MIN, f64::max);
        // the top row: within half a row spacing below the highest atom
        let floor = highest - 0.5 * self.lattice.lattice().row_spacing();
        let top: Vec<usize> = mobile().filter(|&k| a.x[k].y > floor).collect();
        let near: Vec<usize> = top.iter().copied().filter(|&k| (a.x[k].x - self.tip_x).abs() < 50.0).collect();
        let row = if near.is_empty() { &top } else { &near };
        (row.iter().map(|&k| a.x[k].y).sum::<f64>() / row.len() as f64, highest)
    }

    /// The tip position at depth `depth_a`, Å.
    pub fn tip(&self, depth_a: f64) -> Vec2 {
        Vec2::new(self.tip_x, self.surface_y - depth_a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Largest departure of the top row's mean height from the depth origin over 8 ps of NVE
    /// after thermalising a 10 nm × 12 nm workpiece at 300 K for `equilibrate_ps`, Å.
    fn surface_swing_after(equilibrate_ps: f64) -> f64 {
        let text = format!(
            "method = \"md\"\n[workpiece]\nwidth_nm = 10.0\nheight_nm = 12.0\n[run]\nduration_ps = 1.0\n\
             [temperature]\ninitial_K = 300.0\nequilibrate_ps = {equilibrate_ps}\n"
        );
        let cfg = Config::parse("test", &text, &[]).unwrap();
        let (mut model, _) = build(&cfg).unwrap();
        model.prepare(&cfg).unwrap();
        let zero = model.surface_y;
        let mut worst = 0.0f64;
        for k in 0..4000 {
            crate::indent::thermalise_step(&mut model, Thermostat::None).unwrap();
            if k % 50 == 0 {
                worst = worst.max((model.top_row_heights().0 - zero).abs());
            }
        }
        worst
    }

    #[test]
    fn a_thermalised_workpiece_does_not_breathe() {
        // The thermal pressure of 300 K lifts this workpiece's top by about 0.6 Å. Thermalised
        // for 2 ps (under a third of its 7.5 ps quarter-wave period; critical damping 0.60 ps)
        // the top is still swinging through its expanded height; after 10 ps it has settled
        // there, and the depth origin holds to the thermal scatter of the top row's mean (the
        // mode's own thermal amplitude √(kT/(m ω²)) is about 0.05 Å; the origin is one sample).
        let short = surface_swing_after(2.0);
        let settled = surface_swing_after(10.0);
        println!(
            "top row's mean height off the depth origin over 8 ps: at most {short:.3} Å after 2 ps, {settled:.3} Å after 10 ps"
        );
        assert!(short > 0.5, "{short} Å");
        assert!(settled < 0.3, "{settled} Å");
    }

    #[test]
    fn the_equilibration_damps_the_slowest_breathing_mode_critically() {
        let text = "method = \"md\"\n[workpiece]\nwidth_nm = 40.0\nheight_nm = 25.0\n[run]\nduration_ps = 1.0\n";
        let cfg = Config::parse("test", text, &[]).unwrap();
        let (model, _) = build(&cfg).unwrap();
        // c = √(C11/ρ) = 63.9 Å/ps for ZJW04 Cu; the quarter wave of 25 nm then has a period
        // 4H/c = 15.7 ps, as measured in a 300 K run of this workpiece (the top's swing
        // peaked at 3, 18, 34, 49 and 65 ps)
        let tau = model.breathing_damping_ps(&cfg);
        let period = 4.0 * std::f64::consts::PI * tau;
        assert!((period - 15.7).abs() < 0.2, "period {period} ps");
        // with free sides the 40 nm width (half wave, period 2W/c = 12.5 ps) is faster: the
        // height still sets it
        let free = Config::parse("test", text, &["workpiece.sides=\"free\"".into()]).unwrap();
        assert_eq!(model.breathing_damping_ps(&free), tau);
    }
}
