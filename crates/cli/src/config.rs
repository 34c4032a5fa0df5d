//! The run configuration (TOML): schema, defaults, `--set` overrides and validation.
//!
//! Keys carry their units in their names. Unknown keys and wrong types are refused by the parser
//! (with the line and the valid keys); impossible values by [`Config::validate`], naming the key,
//! the value and what is allowed.

use anyhow::{Result, anyhow, bail};
use serde::{Deserialize, Serialize};

/// Which model runs.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// The whole workpiece atomistic.
    Md,
    /// Continuum only (GIMP).
    Gimp,
    /// MD under the indenter, GIMP around it.
    Coupled,
}

/// A whole run.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// The model: "md", "gimp" or "coupled".
    #[serde(default = "default_method")]
    pub method: Method,
    /// The material.
    #[serde(default)]
    pub material: Material,
    /// The workpiece.
    pub workpiece: Workpiece,
    /// Molecular-dynamics settings.
    #[serde(default)]
    pub md: Md,
    /// Continuum settings (used by "gimp" and "coupled").
    #[serde(default)]
    pub gimp: Gimp,
    /// Coupling settings (used by "coupled").
    #[serde(default)]
    pub coupling: Coupling,
    /// Discrete dislocations (used by "gimp").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dislocations: Option<DislocationsConfig>,
    /// The indenter (none: a relaxation or glide study, whose length `run.duration_ps` sets).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub indenter: Option<Indenter>,
    /// Temperature and thermostat.
    #[serde(default)]
    pub temperature: Temperature,
    /// The 0 K relaxation of the workpiece before indentation.
    #[serde(default)]
    pub relax: Relax,
    /// Run length when no indenter stage decides it.
    #[serde(default)]
    pub run: Run,
    /// Output.
    #[serde(default)]
    pub output: Output,
}

fn default_method() -> Method {
    Method::Md
}

/// `[material]`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// `builtin:Cu-zjw04` or a LAMMPS funcfl/setfl file.
    #[serde(default = "default_potential")]
    pub potential: String,
    /// Thickness of the modelled atomic layer, Å: converts 2D quantities to 3D ones (load per
    /// length = F/t). Default the Cu (111) spacing a/√3.
    #[serde(default = "default_thickness", rename = "layer_thickness_A")]
    pub layer_thickness_a: f64,
}

fn default_potential() -> String {
    nanoindent_md::eam::BUILTIN_ZJW04.to_string()
}
fn default_thickness() -> f64 {
    3.615 / 3f64.sqrt()
}

impl Default for Material {
    fn default() -> Self {
        Material { potential: default_potential(), layer_thickness_a: default_thickness() }
    }
}

/// Boundary of the workpiece sides.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Sides {
    /// Periodic in x.
    Periodic,
    /// Free side surfaces.
    Free,
}

/// `[workpiece]`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Workpiece {
    /// Width, nm.
    pub width_nm: f64,
    /// Height, nm.
    pub height_nm: f64,
    /// "periodic" or "free" sides.
    #[serde(default = "default_sides")]
    pub sides: Sides,
    /// Atoms lower than this above the lowest row are fixed, nm (default two cutoffs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fixed_bottom_nm: Option<f64>,
}

fn default_sides() -> Sides {
    Sides::Periodic
}

/// `[md]`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Md {
    /// Time step, fs.
    #[serde(default = "default_dt")]
    pub timestep_fs: f64,
    /// Neighbour-list skin, Å.
    #[serde(default = "default_skin", rename = "skin_A")]
    pub skin_a: f64,
    /// Width of the MD region of a coupled model, nm (ignored by "md").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub region_width_nm: Option<f64>,
    /// Height of the MD region of a coupled model, nm (ignored by "md").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub region_height_nm: Option<f64>,
}

fn default_dt() -> f64 {
    2.0
}
fn default_skin() -> f64 {
    1.0
}

impl Default for Md {
    fn default() -> Self {
        Md { timestep_fs: default_dt(), skin_a: default_skin(), region_width_nm: None, region_height_nm: None }
    }
}

/// Update scheme of the continuum.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum SchemeKind {
    /// Modified update stress last.
    Musl,
    /// Update stress last.
    Usl,
    /// Update stress first.
    Usf,
}

/// Constitutive law of the continuum.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ContinuumMaterial {
    /// Linear 2D elasticity with the lattice's C11, C12, C66.
    #[default]
    Linear,
    /// The Cauchy–Born energy of the EAM lattice at each point's deformation gradient.
    CauchyBorn,
}

/// `[gimp]`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Gimp {
    /// Cell size of the finest grid level, Å (default the lattice spacing r0); each coarser
    /// level doubles it.
    #[serde(default, rename = "cell_size_A", skip_serializing_if = "Option::is_none")]
    pub cell_size_a: Option<f64>,
    /// Material points per cell along each direction (on every level: a point splits into 2 × 2
    /// when it enters a finer level); default 2 for a continuum model, 1 for a coupled one (one
    /// point per cell of r0, about one per atom, in the transition region, where the atoms hold
    /// the cells' hourglass modes).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub points_per_direction: Option<usize>,
    /// MD steps per GIMP step: the GIMP step is this many `md.timestep_fs`.
    #[serde(default = "default_substeps")]
    pub md_steps_per_step: usize,
    /// "musl", "usl" or "usf".
    #[serde(default = "default_scheme")]
    pub scheme: SchemeKind,
    /// "linear" or "cauchy-born".
    #[serde(default)]
    pub material: ContinuumMaterial,
    /// Grid levels: 1 is a uniform grid; more refine towards the region under the indenter.
    #[serde(default = "default_levels")]
    pub levels: usize,
    /// Width of the finest level's region, centred under the indenter, nm (default
    /// `md.region_width_nm`, else a third of the workpiece's width).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refined_width_nm: Option<f64>,
    /// Depth of the finest level's region below the surface, nm (default
    /// `md.region_height_nm`, else 3/8 of the workpiece's height).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refined_depth_nm: Option<f64>,
    /// Cells of each coarser level between its region's edge and the next finer region.
    #[serde(default = "default_margin_cells")]
    pub margin_cells: usize,
}

fn default_margin_cells() -> usize {
    4
}
fn default_substeps() -> usize {
    5
}
fn default_scheme() -> SchemeKind {
    SchemeKind::Musl
}
fn default_levels() -> usize {
    1
}

impl Default for Gimp {
    fn default() -> Self {
        Gimp {
            cell_size_a: None,
            points_per_direction: None,
            md_steps_per_step: default_substeps(),
            scheme: default_scheme(),
            material: ContinuumMaterial::Linear,
            levels: default_levels(),
            refined_width_nm: None,
            refined_depth_nm: None,
            margin_cells: default_margin_cells(),
        }
    }
}

/// Indenter shape.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum ShapeKind {
    /// A cylinder.
    Cylinder,
    /// A wedge.
    Wedge,
}

/// Contact law.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum ContactKind {
    /// The paper's force-based contact, F = 2 m d/Δt².
    Force,
    /// Repulsive potential K dⁿ/n.
    Potential,
}

/// `[coupling]`: the handshake between the MD region and the continuum (`method = "coupled"`).
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Coupling {
    /// Width of the outer zone (atoms driven by the continuum), Å (default two cutoffs).
    #[serde(default, rename = "outer_width_A", skip_serializing_if = "Option::is_none")]
    pub outer_width_a: Option<f64>,
    /// Width of the incommunicado zone, Å (default four cutoffs).
    #[serde(default, rename = "incommunicado_width_A", skip_serializing_if = "Option::is_none")]
    pub incommunicado_width_a: Option<f64>,
    /// Width of the inner zone (material points driven by the atoms), Å (default one cutoff).
    #[serde(default, rename = "inner_width_A", skip_serializing_if = "Option::is_none")]
    pub inner_width_a: Option<f64>,
    /// Average the inner-zone atom velocities over each atom and its six nearest neighbours.
    #[serde(default = "default_true")]
    pub velocity_averaging: bool,
    /// Radius of that average, Å (default 1.2 r0: the atom and its six nearest neighbours; a
    /// larger radius takes further shells).
    #[serde(default, rename = "averaging_radius_A", skip_serializing_if = "Option::is_none")]
    pub averaging_radius_a: Option<f64>,
    /// Rate at which the incommunicado atoms' velocities relax towards the continuum's, 1/ps.
    #[serde(default = "default_band_damping")]
    pub band_damping_per_ps: f64,
    /// Window of the moving time average of the inner-zone atoms' motion handed to the grid,
    /// ps: their displacement over the window divided by it (0: over the last continuum step
    /// alone, the paper's scheme). Filters thermal vibrations out of what the continuum sees.
    #[serde(default, rename = "time_average_ps")]
    pub time_average_ps: f64,
    /// Kinematic viscosity of the continuum (a Kelvin–Voigt term 2 ρ ν sym ∇v in its stress),
    /// Å²/ps (0: none). It damps waves of wavenumber k at the rate ν k²: it drains the grid-scale
    /// noise that the atoms' thermal motion feeds into the continuum at finite temperature and
    /// leaves the smooth motion of an indentation alone.
    #[serde(default = "default_continuum_viscosity", rename = "continuum_viscosity_A2_per_ps")]
    pub continuum_viscosity_a2_per_ps: f64,
    /// Time constant of the material points' paths, ps: each point moves with the moving average
    /// of its grid velocity over about this time (velocities, strains and stresses keep the
    /// step's own), so that the atoms' thermal vibrations handed to the inner zone do not move
    /// the points (points moved by that noise press the continuum under the MD region together).
    /// Default: 0.5 ps at a finite `temperature.initial_K`, 0 at 0 K; 0: the points move with
    /// each step's grid velocity.
    #[serde(default, rename = "point_path_smoothing_ps", skip_serializing_if = "Option::is_none")]
    pub point_path_smoothing_ps: Option<f64>,
    /// MD steps between checks of the detection band (0: no band).
    #[serde(default = "default_detection_every")]
    pub detection_every_steps: u64,
    /// A band triangle holds a dislocation when its strain is within this fraction of a slip
    /// strain's norm of it (and nearer to it than to zero).
    #[serde(default = "default_detection_tolerance")]
    pub detection_tolerance: f64,
    /// Hand discrete dislocations driven into the MD region back to the atoms after they have
    /// been held at its border this long, ps (0: never, they stay held; experimental).
    #[serde(default = "default_return_after_held", rename = "return_after_held_ps")]
    pub return_after_held_ps: f64,
    /// How a dislocation found by the band is passed into the continuum, and a held one handed
    /// back.
    #[serde(default)]
    pub passing: Passing,
    /// Give the continuum the thermal expansion of the atoms: at an initial temperature above
    /// 0 K, every material point carries the thermal stress of the lattice at that temperature
    /// (measured by a short MD run of a periodic crystal before the equilibration), so that the
    /// continuum expands with the hot MD region instead of holding it at its 0 K size (false:
    /// the paper's scheme, a continuum of the 0 K lattice).
    #[serde(default = "default_true")]
    pub continuum_thermal_expansion: bool,
}

/// `coupling.passing`: how the atoms and the continuum take up a dislocation passed between them.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Passing {
    /// In one step: every atom, the driven ones too, takes the displacement jump of the core's
    /// move; the continuum's material points give up the old core's analytic field (or take over
    /// the returning one's) and its fixed boundary takes note; the discrete dislocation's ũ is
    /// present (or gone) at once.
    AtOnce,
    /// The free atoms jump; the continuum takes up the jump and the change of ũ over 0.5 ps.
    #[default]
    Ramped,
}

fn default_detection_every() -> u64 {
    10
}
fn default_detection_tolerance() -> f64 {
    0.3
}
fn default_return_after_held() -> f64 {
    0.5
}

fn default_band_damping() -> f64 {
    10.0
}
fn default_continuum_viscosity() -> f64 {
    30.0
}

impl Default for Coupling {
    fn default() -> Self {
        Coupling {
            outer_width_a: None,
            incommunicado_width_a: None,
            inner_width_a: None,
            velocity_averaging: true,
            averaging_radius_a: None,
            band_damping_per_ps: default_band_damping(),
            time_average_ps: 0.0,
            continuum_viscosity_a2_per_ps: default_continuum_viscosity(),
            point_path_smoothing_ps: None,
            detection_every_steps: default_detection_every(),
            detection_tolerance: default_detection_tolerance(),
            return_after_held_ps: default_return_after_held(),
            passing: Passing::default(),
            continuum_thermal_expansion: true,
        }
    }
}

/// `[dislocations]`: discrete dislocations in the continuum (superposition method).
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DislocationsConfig {
    /// Whether the dislocations take part (default true when the section is there).
    #[serde(default = "default_true")]
    pub enabled: bool,
    /// Drag coefficient B, Pa·s.
    #[serde(default = "default_drag", rename = "drag_Pa_s")]
    pub drag_pa_s: f64,
    /// Largest glide speed, m/s (default half the shear-wave speed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_cap_m_per_s: Option<f64>,
    /// Opposite dislocations on one plane closer than this many Burgers vectors annihilate.
    #[serde(default = "default_annihilation")]
    pub annihilation_b: f64,
    /// Point sources, placed at random on the ±60° systems.
    #[serde(default)]
    pub sources: SourcesConfig,
    /// Point obstacles, placed at random.
    #[serde(default)]
    pub obstacles: ObstaclesConfig,
    /// Seed of the source and obstacle positions and strengths.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Dislocations present from the start.
    #[serde(default)]
    pub initial: Vec<InitialDislocation>,
}

/// `[dislocations.sources]`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SourcesConfig {
    /// Sources per µm² of the workpiece (0: none).
    #[serde(default)]
    pub density_per_um2: f64,
    /// Mean strength τ_nuc, MPa.
    #[serde(default = "default_source_strength", rename = "strength_MPa")]
    pub strength_mpa: f64,
    /// Standard deviation of the strength, MPa.
    #[serde(default, rename = "strength_sd_MPa")]
    pub strength_sd_mpa: f64,
    /// Nucleation time, ps.
    #[serde(default = "default_nucleation")]
    pub nucleation_ps: f64,
    /// Keep sources this far from the workpiece's edges, nm.
    #[serde(default = "default_edge")]
    pub edge_nm: f64,
}

impl Default for SourcesConfig {
    fn default() -> Self {
        SourcesConfig {
            density_per_um2: 0.0,
            strength_mpa: default_source_strength(),
            strength_sd_mpa: 0.0,
            nucleation_ps: default_nucleation(),
            edge_nm: default_edge(),
        }
    }
}

/// `[dislocations.obstacles]`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ObstaclesConfig {
    /// Obstacles per µm² (0: none).
    #[serde(default)]
    pub density_per_um2: f64,
    /// Strength τ_obs, MPa.
    #[serde(default = "default_obstacle_strength", rename = "strength_MPa")]
    pub strength_mpa: f64,
}

impl Default for ObstaclesConfig {
    fn default() -> Self {
        ObstaclesConfig { density_per_um2: 0.0, strength_mpa: default_obstacle_strength() }
    }
}

/// `[[dislocations.initial]]`: one dislocation present from the start.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct InitialDislocation {
    /// Position from the workpiece's left edge, nm.
    pub x_nm: f64,
    /// Position above the workpiece's bottom, nm.
    pub y_nm: f64,
    /// Slip system: 0, 60 or 120 degrees.
    pub slip_deg: f64,
    /// +1 or −1.
    pub sign: f64,
    /// Held in place (feeling its force) until this time, ps.
    #[serde(default)]
    pub release_ps: f64,
}

fn default_true() -> bool {
    true
}
fn default_drag() -> f64 {
    1.5e-4
}
fn default_annihilation() -> f64 {
    6.0
}
fn default_source_strength() -> f64 {
    50.0
}
fn default_nucleation() -> f64 {
    10.0
}
fn default_edge() -> f64 {
    1.0
}
fn default_obstacle_strength() -> f64 {
    150.0
}
/// `[indenter]`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Indenter {
    /// "cylinder" or "wedge".
    pub shape: ShapeKind,
    /// Cylinder radius, nm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius_nm: Option<f64>,
    /// Wedge included angle, degrees.
    #[serde(default = "default_angle")]
    pub included_angle_deg: f64,
    /// Wedge tip radius, nm (0: sharp).
    #[serde(default)]
    pub tip_radius_nm: f64,
    /// "force" or "potential".
    #[serde(default = "default_contact")]
    pub contact: ContactKind,
    /// K of the repulsive potential, eV/Å³ (for n = 3; eV/Å^n in general).
    #[serde(default = "default_k", rename = "stiffness_eV_per_A3")]
    pub stiffness_ev_per_a3: f64,
    /// Energy exponent n of the repulsive potential (force ∝ d^(n−1)).
    #[serde(default = "default_exponent")]
    pub exponent: f64,
    /// Horizontal position of the tip, nm from the left edge (default: the middle).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x_nm: Option<f64>,
    /// Motion stages.
    #[serde(default)]
    pub stages: Vec<StageConfig>,
}

fn default_angle() -> f64 {
    120.0
}
fn default_contact() -> ContactKind {
    ContactKind::Force
}
fn default_k() -> f64 {
    10.0
}
fn default_exponent() -> f64 {
    3.0
}

/// One `[[indenter.stages]]` entry.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct StageConfig {
    /// Velocity into the surface, m/s (negative: unloading; 0: hold).
    pub velocity_m_per_s: f64,
    /// Ends at this depth, nm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub to_depth_nm: Option<f64>,
    /// Ends after this time, ps.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration_ps: Option<f64>,
}

/// Thermostat kind.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum ThermostatKind {
    /// NVE.
    None,
    /// Velocity rescaling.
    Rescale,
    /// Langevin.
    Langevin,
}

/// `[temperature]`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Temperature {
    /// Initial temperature, K.
    #[serde(default, rename = "initial_K")]
    pub initial_k: f64,
    /// Seed of the initial velocities and of the Langevin noise.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// "none", "rescale" or "langevin" (on the mobile atoms).
    #[serde(default = "default_thermostat")]
    pub thermostat: ThermostatKind,
    /// Thermostat target, K (default the initial temperature).
    #[serde(default, rename = "target_K", skip_serializing_if = "Option::is_none")]
    pub target_k: Option<f64>,
    /// Langevin damping time, ps.
    #[serde(default = "default_damping")]
    pub damping_ps: f64,
    /// Rescale: steps between checks.
    #[serde(default = "default_every")]
    pub rescale_every_steps: u64,
    /// Rescale: tolerated deviation, K.
    #[serde(default, rename = "rescale_window_K")]
    pub rescale_window_k: f64,
    /// Rescale: fraction of the deviation removed.
    #[serde(default = "default_fraction")]
    pub rescale_fraction: f64,
    /// Equilibration before indentation, ps: MD at `initial_K` with Langevin friction and the
    /// indenter held clear of the surface (0: none).
    #[serde(default)]
    pub equilibrate_ps: f64,
    /// Langevin damping time of the equilibration, ps (default: the critical damping of the
    /// workpiece's slowest breathing mode, τ = 1/(2ω); `MdModel::breathing_damping_ps`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub equilibrate_damping_ps: Option<f64>,
}

fn default_seed() -> u64 {
    1
}
fn default_thermostat() -> ThermostatKind {
    ThermostatKind::None
}
fn default_damping() -> f64 {
    0.1
}
fn default_every() -> u64 {
    10
}
fn default_fraction() -> f64 {
    1.0
}

impl Default for Temperature {
    fn default() -> Self {
        Temperature {
            initial_k: 0.0,
            seed: default_seed(),
            thermostat: default_thermostat(),
            target_k: None,
            damping_ps: default_damping(),
            rescale_every_steps: default_every(),
            rescale_window_k: 0.0,
            rescale_fraction: default_fraction(),
            equilibrate_ps: 0.0,
            equilibrate_damping_ps: None,
        }
    }
}

/// `[relax]`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Relax {
    /// Largest residual force, eV/Å.
    #[serde(default = "default_ftol", rename = "force_tolerance_eV_per_A")]
    pub force_tolerance_ev_per_a: f64,
    /// Iteration limit.
    #[serde(default = "default_iters")]
    pub max_iterations: usize,
}

fn default_ftol() -> f64 {
    1e-4
}
fn default_iters() -> usize {
    20_000
}

impl Default for Relax {
    fn default() -> Self {
        Relax { force_tolerance_ev_per_a: default_ftol(), max_iterations: default_iters() }
    }
}

/// `[run]`.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Run {
    /// Run length, ps: ends the run (earlier than the stages, or when there are none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration_ps: Option<f64>,
}

/// `[output]`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Output {
    /// Output folder.
    #[serde(default = "default_dir")]
    pub dir: String,
    /// Interval of load_depth.csv and thermo.csv rows, ps.
    #[serde(default = "default_every_ps")]
    pub every_ps: f64,
    /// Interval of atoms.lammpstrj frames, ps (0: first and last only).
    #[serde(default = "default_dump_ps")]
    pub dump_every_ps: f64,
    /// Interval of checkpoints (`checkpoint.bin`, for `run --resume`), ps of simulated time (0:
    /// only when interrupted by Ctrl-C).
    #[serde(default = "default_checkpoint_ps")]
    pub checkpoint_every_ps: f64,
    /// Whether every trajectory frame also gets the pictures `snapshot_NNNNNN.png` (the whole
    /// model) and `closeup_NNNNNN.png` (the atoms under the indenter).
    #[serde(default = "default_snapshots")]
    pub snapshots: bool,
}

fn default_dir() -> String {
    "runs/out".to_string()
}
fn default_every_ps() -> f64 {
    0.1
}
fn default_dump_ps() -> f64 {
    5.0
}
fn default_checkpoint_ps() -> f64 {
    10.0
}
fn default_snapshots() -> bool {
    true
}

impl Default for Output {
    fn default() -> Self {
        Output {
            dir: default_dir(),
            every_ps: default_every_ps(),
            dump_every_ps: default_dump_ps(),
            checkpoint_every_ps: default_checkpoint_ps(),
            snapshots: default_snapshots(),
        }
    }
}

/// Applies `key=value` overrides (dotted keys; the value in TOML syntax, or a bare string) to a
/// parsed document.
pub fn apply_sets(doc: &mut toml::Table, sets: &[String]) -> Result<()> {
    for s in sets {
        let (key, value) =
            s.split_once('=').ok_or_else(|| anyhow!("--set {s}: expected key=value, e.g. indenter.radius_nm=7.2"))?;
        let key = key.trim();
        let value = value.trim();
        let parsed: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {value}")) {
            Ok(mut t) => t.remove("v").expect("parsed key"),
            Err(_) => toml::Value::String(value.to_string()),
        };
        let parts: Vec<&str> = key.split('.').collect();
        let mut table = &mut *doc;
        for p in &parts[..parts.len() - 1] {
            let entry = table.entry(p.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
            table = match entry {
                toml::Value::Table(t) => t,
                _ => bail!("--set {s}: '{p}' is not a section"),
            };
        }
        table.insert(parts[parts.len() - 1].to_string(), parsed);
    }
    Ok(())
}

impl Config {
    /// Material points per cell along each direction: `gimp.points_per_direction`, or its
    /// default for the method (1 coupled, 2 otherwise).
    pub fn points_per_direction(&self) -> usize {
        self.gimp.points_per_direction.unwrap_or(if self.method == Method::Coupled { 1 } else { 2 })
    }

    /// Time constant of a coupled continuum's point paths, ps: `coupling.point_path_smoothing_ps`,
    /// or its default (0.5 ps at a finite initial temperature, 0 at 0 K).
    pub fn point_path_smoothing_ps(&self) -> f64 {
        self.coupling.point_path_smoothing_ps.unwrap_or(if self.temperature.initial_k > 0.0 { 0.5 } else { 0.0 })
    }

    /// Parses TOML text (`origin` names it in errors) with `--set` overrides applied.
    pub fn parse(origin: &str, text: &str, sets: &[String]) -> Result<Config> {
        if sets.is_empty() {
            return toml::from_str(text).map_err(|e| anyhow!("{origin}: {e}"));
        }
        let mut doc: toml::Table = toml::from_str(text).map_err(|e| anyhow!("{origin}: {e}"))?;
        apply_sets(&mut doc, sets)?;
        let merged = toml::to_string(&doc)?;
        toml::from_str(&merged).map_err(|e| anyhow!("{origin} with --set {}: {e}", sets.join(" --set ")))
    }

    /// The resolved configuration as TOML (every default written out).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("the configuration serialises")
    }

    /// The checks of `[indenter]` (`fixed`: height of the fixed bottom layer, nm).
    fn validate_indenter(&self, ind: &Indenter, fixed: f64) -> Result<()> {
        let positive = |key: &str, v: f64| -> Result<()> {
            if !(v.is_finite() && v > 0.0) {
                bail!("{key} = {v}: must be a positive number");
            }
            Ok(())
        };
        let w = &self.workpiece;
        match ind.shape {
            ShapeKind::Cylinder => {
                let r =
                    ind.radius_nm.ok_or_else(|| anyhow!("indenter.radius_nm is required for shape = \"cylinder\""))?;
                positive("indenter.radius_nm", r)?;
                if 2.0 * r >= w.width_nm {
                    bail!(
                        "indenter.radius_nm = {r}: the indenter (2R = {} nm) is wider than the workpiece (workpiece.width_nm = {})",
                        2.0 * r,
                        w.width_nm
                    );
                }
            }
            ShapeKind::Wedge => {
                let a = ind.included_angle_deg;
                if !(a > 0.0 && a < 180.0) {
                    bail!("indenter.included_angle_deg = {a}: must be between 0 and 180 degrees");
                }
                if !(ind.tip_radius_nm.is_finite() && ind.tip_radius_nm >= 0.0) {
                    bail!("indenter.tip_radius_nm = {}: must be 0 or more", ind.tip_radius_nm);
                }
            }
        }
        if let Some(x) = ind.x_nm
            && !(x > 0.0 && x < w.width_nm)
        {
            bail!("indenter.x_nm = {x}: must lie inside the workpiece (0 to {} nm)", w.width_nm);
        }
        if ind.contact == ContactKind::Potential {
            positive("indenter.stiffness_eV_per_A3", ind.stiffness_ev_per_a3)?;
            if !(ind.exponent.is_finite() && ind.exponent >= 2.0) {
                bail!("indenter.exponent = {}: must be at least 2 (2 or 3 in the literature)", ind.exponent);
            }
        }
        if ind.stages.is_empty() && self.run.duration_ps.is_none() {
            bail!("indenter.stages is empty and run.duration_ps is not set: nothing says how long to run");
        }
        let mut depth = 0.0;
        for (k, s) in ind.stages.iter().enumerate() {
            let key = format!("indenter.stages[{k}]");
            if !s.velocity_m_per_s.is_finite() {
                bail!("{key}.velocity_m_per_s = {}: must be a number", s.velocity_m_per_s);
            }
            match (s.to_depth_nm, s.duration_ps) {
                (Some(_), Some(_)) | (None, None) => {
                    bail!("{key}: give exactly one of to_depth_nm and duration_ps")
                }
                (Some(d), None) => {
                    if !d.is_finite() || d < 0.0 {
                        bail!("{key}.to_depth_nm = {d}: must be 0 or more");
                    }
                    let need = d - depth;
                    if need != 0.0 && need * s.velocity_m_per_s <= 0.0 {
                        bail!(
                            "{key}: velocity_m_per_s = {} never reaches to_depth_nm = {d} from {depth} nm (positive velocities load, negative ones unload)",
                            s.velocity_m_per_s
                        );
                    }
                    if d >= w.height_nm - fixed {
                        bail!(
                            "{key}.to_depth_nm = {d}: deeper than the mobile part of the workpiece ({} nm)",
                            w.height_nm - fixed
                        );
                    }
                    depth = d;
                }
                (None, Some(t)) => {
                    positive(&format!("{key}.duration_ps"), t)?;
                    depth += s.velocity_m_per_s * 1e-3 * t;
                }
            }
        }
        Ok(())
    }

    /// Checks values that parse but cannot be simulated. `r_cut_a` is the potential's cutoff and
    /// `max_timestep_fs` the largest stable time step of the material.
    pub fn validate(&self, r_cut_a: f64, max_timestep_fs: f64) -> Result<()> {
        let positive = |key: &str, v: f64| -> Result<()> {
            if !(v.is_finite() && v > 0.0) {
                bail!("{key} = {v}: must be a positive number");
            }
            Ok(())
        };
        let w = &self.workpiece;
        positive("workpiece.width_nm", w.width_nm)?;
        positive("workpiece.height_nm", w.height_nm)?;
        positive("material.layer_thickness_A", self.material.layer_thickness_a)?;
        let fixed = w.fixed_bottom_nm.unwrap_or(0.2 * r_cut_a);
        if !(fixed.is_finite() && fixed >= 0.0 && fixed < w.height_nm) {
            match w.fixed_bottom_nm {
                Some(_) => bail!(
                    "workpiece.fixed_bottom_nm = {fixed}: must be at least 0 and below workpiece.height_nm = {}",
                    w.height_nm
                ),
                None => bail!(
                    "workpiece.height_nm = {}: must exceed the fixed bottom layer (workpiece.fixed_bottom_nm, by default two cutoffs = {fixed:.3} nm)",
                    w.height_nm
                ),
            }
        }
        let md = &self.md;
        positive("md.timestep_fs", md.timestep_fs)?;
        if md.timestep_fs > max_timestep_fs {
            bail!(
                "md.timestep_fs = {}: unstable for this material; at most {:.2} fs (a fifteenth of the shortest vibration period)",
                md.timestep_fs,
                max_timestep_fs
            );
        }
        if !(md.skin_a.is_finite() && md.skin_a >= 0.0) {
            bail!("md.skin_A = {}: must be 0 or more", md.skin_a);
        }
        if self.method == Method::Coupled {
            let c = &self.coupling;
            if !(c.band_damping_per_ps.is_finite() && c.band_damping_per_ps >= 0.0) {
                bail!("coupling.band_damping_per_ps = {}: must be 0 or more", c.band_damping_per_ps);
            }
            if !(c.continuum_viscosity_a2_per_ps.is_finite() && c.continuum_viscosity_a2_per_ps >= 0.0) {
                bail!(
                    "coupling.continuum_viscosity_A2_per_ps = {}: must be 0 or more",
                    c.continuum_viscosity_a2_per_ps
                );
            }
            if !(c.return_after_held_ps.is_finite() && c.return_after_held_ps >= 0.0) {
                bail!("coupling.return_after_held_ps = {}: must be 0 (never) or more", c.return_after_held_ps);
            }
            if !(c.detection_tolerance.is_finite() && c.detection_tolerance > 0.0 && c.detection_tolerance < 0.5) {
                bail!(
                    "coupling.detection_tolerance = {}: must be above 0 and below 0.5 (half-way between no slip and a slip)",
                    c.detection_tolerance
                );
            }
            if let Some(t) = c.point_path_smoothing_ps
                && !(t.is_finite() && (0.0..=10.0).contains(&t))
            {
                bail!("coupling.point_path_smoothing_ps = {t}: must be between 0 and 10 ps");
            }
            if !(c.time_average_ps.is_finite() && (0.0..=10.0).contains(&c.time_average_ps)) {
                bail!("coupling.time_average_ps = {}: must be between 0 and 10 ps", c.time_average_ps);
            }
            for (key, v) in [
                ("coupling.outer_width_A", c.outer_width_a),
                ("coupling.incommunicado_width_A", c.incommunicado_width_a),
                ("coupling.inner_width_A", c.inner_width_a),
                ("coupling.averaging_radius_A", c.averaging_radius_a),
            ] {
                if let Some(v) = v {
                    positive(key, v)?;
                }
            }
            for (key, v) in [("md.region_width_nm", md.region_width_nm), ("md.region_height_nm", md.region_height_nm)] {
                if let Some(v) = v {
                    positive(key, v)?;
                }
            }
            let (rw, rh) =
                (md.region_width_nm.unwrap_or(w.width_nm / 3.0), md.region_height_nm.unwrap_or(0.375 * w.height_nm));
            if rw >= w.width_nm || rh >= w.height_nm - fixed {
                bail!(
                    "the MD region ({rw} × {rh} nm, md.region_width_nm × md.region_height_nm) must lie inside the workpiece above its fixed bottom ({} × {} nm)",
                    w.width_nm,
                    w.height_nm - fixed
                );
            }
        }
        // (pure MD ignores `[dislocations]`, so that one file runs all three methods)
        if let Some(d) = &self.dislocations
            && d.enabled
            && self.method != Method::Md
        {
            if w.sides != Sides::Free {
                bail!(
                    "[dislocations] with workpiece.sides = \"periodic\": the dislocation fields are those of an infinite medium and have no periodic images in this version; use workpiece.sides = \"free\""
                );
            }
            if self.gimp.material != ContinuumMaterial::Linear {
                bail!(
                    "[dislocations] with gimp.material = \"cauchy-born\": the superposition of dislocation fields needs the linear continuum"
                );
            }
            positive("dislocations.drag_Pa_s", d.drag_pa_s)?;
            positive("dislocations.annihilation_b", d.annihilation_b)?;
            if let Some(v) = d.speed_cap_m_per_s {
                positive("dislocations.speed_cap_m_per_s", v)?;
            }
            let (sr, ob) = (&d.sources, &d.obstacles);
            for (key, v) in [
                ("dislocations.sources.density_per_um2", sr.density_per_um2),
                ("dislocations.obstacles.density_per_um2", ob.density_per_um2),
                ("dislocations.sources.strength_sd_MPa", sr.strength_sd_mpa),
                ("dislocations.sources.edge_nm", sr.edge_nm),
            ] {
                if !(v.is_finite() && v >= 0.0) {
                    bail!("{key} = {v}: must be 0 or more");
                }
            }
            positive("dislocations.sources.strength_MPa", sr.strength_mpa)?;
            positive("dislocations.sources.nucleation_ps", sr.nucleation_ps)?;
            positive("dislocations.obstacles.strength_MPa", ob.strength_mpa)?;
            for (k, i) in d.initial.iter().enumerate() {
                let at = format!("dislocations.initial[{k}]");
                if ![0.0, 60.0, 120.0].contains(&i.slip_deg) {
                    bail!("{at}.slip_deg = {}: must be 0, 60 or 120", i.slip_deg);
                }
                if i.sign != 1.0 && i.sign != -1.0 {
                    bail!("{at}.sign = {}: must be 1 or -1", i.sign);
                }
                if !(i.x_nm > 0.0 && i.x_nm < w.width_nm && i.y_nm > 0.0 && i.y_nm < w.height_nm) {
                    bail!(
                        "{at}: ({}, {}) nm lies outside the workpiece ({} × {} nm)",
                        i.x_nm,
                        i.y_nm,
                        w.width_nm,
                        w.height_nm
                    );
                }
                if !(i.release_ps.is_finite() && i.release_ps >= 0.0) {
                    bail!("{at}.release_ps = {}: must be 0 or more", i.release_ps);
                }
            }
        }
        if self.method == Method::Gimp {
            let g = &self.gimp;
            if g.levels == 0 || g.levels > 8 {
                bail!("gimp.levels = {}: must be 1 (a uniform grid) to 8", g.levels);
            }
            if g.margin_cells == 0 {
                bail!("gimp.margin_cells = 0: must be at least 1");
            }
            if let Some(x) = g.refined_width_nm {
                positive("gimp.refined_width_nm", x)?;
            }
            if let Some(x) = g.refined_depth_nm {
                positive("gimp.refined_depth_nm", x)?;
            }
            if let Some(n) = g.points_per_direction
                && !(1..=4).contains(&n)
            {
                bail!("gimp.points_per_direction = {n}: must be 1 to 4");
            }
            if g.md_steps_per_step == 0 {
                bail!("gimp.md_steps_per_step = 0: must be at least 1");
            }
            if let Some(h) = g.cell_size_a {
                positive("gimp.cell_size_A", h)?;
            }
        }
        match &self.indenter {
            Some(ind) => self.validate_indenter(ind, fixed)?,
            None if self.run.duration_ps.is_none() => {
                bail!("there is no [indenter] and run.duration_ps is not set: nothing says how long to run")
            }
            None => {}
        }
        if let Some(t) = self.run.duration_ps {
            positive("run.duration_ps", t)?;
        }
        let t = &self.temperature;
        if !(t.initial_k.is_finite() && t.initial_k >= 0.0) {
            bail!("temperature.initial_K = {}: must be 0 or more", t.initial_k);
        }
        if let Some(tt) = t.target_k
            && !(tt.is_finite() && tt >= 0.0)
        {
            bail!("temperature.target_K = {tt}: must be 0 or more");
        }
        if !(t.equilibrate_ps.is_finite() && t.equilibrate_ps >= 0.0) {
            bail!("temperature.equilibrate_ps = {}: must be 0 or more", t.equilibrate_ps);
        }
        if let Some(d) = t.equilibrate_damping_ps {
            positive("temperature.equilibrate_damping_ps", d)?;
        }
        if t.thermostat == ThermostatKind::Langevin {
            positive("temperature.damping_ps", t.damping_ps)?;
        }
        if t.thermostat == ThermostatKind::Rescale {
            if t.rescale_every_steps == 0 {
                bail!("temperature.rescale_every_steps = 0: must be at least 1");
            }
            if !(t.rescale_fraction > 0.0 && t.rescale_fraction <= 1.0) {
                bail!("temperature.rescale_fraction = {}: must be in (0, 1]", t.rescale_fraction);
            }
        }
        positive("relax.force_tolerance_eV_per_A", self.relax.force_tolerance_ev_per_a)?;
        positive("output.every_ps", self.output.every_ps)?;
        if !(self.output.checkpoint_every_ps.is_finite() && self.output.checkpoint_every_ps >= 0.0) {
            bail!("output.checkpoint_every_ps = {}: must be 0 or more", self.output.checkpoint_every_ps);
        }
        if !(self.output.dump_every_ps.is_finite() && self.output.dump_every_ps >= 0.0) {
            bail!("output.dump_every_ps = {}: must be 0 or more", self.output.dump_every_ps);
        }
        Ok(())
    }
}
