//! Scenario files: the TOML description of a run, its defaults, presets and validation.
//!
//! A scenario is read in three layers: a built-in preset or a file, then `--set
//! section.key=value` overrides, then defaults for everything left out. Unknown keys are
//! refused. After parsing, [`crate::validate::validate`] checks every value and reports the key, the
//! value and the allowed range. Units are reduced (`d = m = g = 1`, stiffness in `m g/d`)
//! unless `[units]` gives the particle diameter in metres, which lets the base frequency be
//! given in hertz.

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::fmt;

/// Built-in `default` scenario.
pub const DEFAULT_PRESET: &str = include_str!("../presets/default.toml");
/// Built-in `paper` scenario.
pub const PAPER_PRESET: &str = include_str!("../presets/paper.toml");
/// The paper's bed in a vibrated cylinder of the same area.
pub const CYLINDER_PRESET: &str = include_str!("../presets/cylinder.toml");

/// The paper's base frequency in reduced units: 100 Hz × √(d/g) for d = 5 mm, g = 9.81 m/s²
/// (1/τ).
pub const PAPER_BASE_FREQUENCY: f64 = 2.257_618_204_928_654_4;

/// Names of the built-in presets.
pub const PRESETS: &[&str] = &["default", "paper", "cylinder"];

/// The text of built-in preset `name`.
pub fn preset_text(name: &str) -> Option<&'static str> {
    match name {
        "default" => Some(DEFAULT_PRESET),
        "paper" => Some(PAPER_PRESET),
        "cylinder" => Some(CYLINDER_PRESET),
        _ => None,
    }
}

/// A whole run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name, used in the default output directory.
    #[serde(default = "default_name")]
    pub name: String,
    /// What the scenario is for.
    #[serde(default)]
    pub description: String,
    /// Seed of the random-number generator (initial velocities, polydispersity).
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Physical units, for inputs given in SI.
    #[serde(default)]
    pub units: Units,
    /// The particles and their initial placement.
    #[serde(default)]
    pub particles: Particles,
    /// The periodic box.
    #[serde(default, rename = "box")]
    pub domain: BoxSize,
    /// Particle–particle contact law.
    #[serde(default)]
    pub contact: Contact,
    /// The vibrating base.
    #[serde(default)]
    pub base: Base,
    /// The lid.
    #[serde(default)]
    pub lid: Lid,
    /// More boundaries: planes, cylinders, meshes (module `walls_spec`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub walls: Vec<crate::walls_spec::WallSpec>,
    /// Gravity.
    #[serde(default)]
    pub gravity: Gravity,
    /// Neighbour search.
    #[serde(default)]
    pub neighbour: Neighbour,
    /// The stages of the run, in order.
    #[serde(default = "default_stages")]
    pub stages: Vec<Stage>,
    /// What is written, and how often.
    #[serde(default)]
    pub output: Output,
    /// When checkpoints are written.
    #[serde(default)]
    pub checkpoint: CheckpointSettings,
    /// In-run analysis.
    #[serde(default)]
    pub analysis: AnalysisSettings,
    /// Resources the run may plan to use ([`crate::limits`]); printed only when not the defaults.
    #[serde(default, skip_serializing_if = "Limits::is_default")]
    pub limits: Limits,
    /// Time integration; printed only when not the default (velocity Verlet).
    #[serde(default, skip_serializing_if = "IntegratorSettings::is_default")]
    pub integrator: IntegratorSettings,
}

/// The time-integration scheme (`[integrator] scheme`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Scheme {
    /// Velocity Verlet (kick–drift–kick, as LAMMPS `fix nve/sphere`).
    #[default]
    VelocityVerlet,
    /// Gear's five-value predictor–corrector, with the coefficient for velocity-dependent
    /// forces (`dem_integrators::Gear`).
    Gear,
}

impl Scheme {
    /// The names a scenario may give, in order.
    pub const NAMES: [&'static str; 2] = ["velocity-verlet", "gear"];

    /// The scheme of a name in [`Scheme::NAMES`].
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "velocity-verlet" => Some(Scheme::VelocityVerlet),
            "gear" => Some(Scheme::Gear),
            _ => None,
        }
    }

    /// The name as scenarios and checkpoints spell it (`dem_integrators::Integrator::name`).
    pub fn name(self) -> &'static str {
        match self {
            Scheme::VelocityVerlet => "velocity-verlet",
            Scheme::Gear => "gear",
        }
    }
}

/// Time integration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct IntegratorSettings {
    /// The scheme: `velocity-verlet` (default) or `gear`.
    pub scheme: Scheme,
}

impl IntegratorSettings {
    /// Whether these are the defaults (then `[integrator]` is left out of the printed
    /// scenario, so that the presets print as they did).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }
}

/// Whether `x` is zero (keys at a zero default are left out of the printed scenario).
fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

fn default_name() -> String {
    "run".into()
}
fn default_seed() -> u64 {
    1
}
fn default_stages() -> Vec<Stage> {
    vec![Stage {
        name: "main".into(),
        dt_over_tc: 10.0,
        steps: Some(10_000),
        cycles: None,
        energy_every: None,
        dump_every: None,
        until_steady: false,
        max_steps: None,
    }]
}

/// Physical units of the reduced system.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Units {
    /// Particle diameter `d` in metres; needed for `base.frequency_hz`.
    pub diameter_m: Option<f64>,
    /// Gravitational acceleration in m/s² (default 9.81).
    #[serde(default = "default_g_si")]
    pub gravity_m_s2: f64,
}

fn default_g_si() -> f64 {
    9.81
}

impl Default for Units {
    fn default() -> Self {
        Self { diameter_m: None, gravity_m_s2: default_g_si() }
    }
}

/// Particles and initial placement.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Particles {
    /// Number of particles.
    pub count: usize,
    /// Mean diameter (d).
    pub diameter: f64,
    /// Relative half-width of the uniform diameter distribution (0 = monodisperse).
    pub polydispersity: f64,
    /// Density (m/d³); `6/π` gives unit mass for unit diameter.
    pub density: f64,
    /// Height of the lowest layer of centres above the base's mean height (d).
    pub bottom: f64,
    /// Spacing of the initial layers, in largest diameters (≥ 1).
    pub layer_spacing: f64,
    /// Standard deviation of each initial velocity component (√(g d)).
    pub velocity_spread: f64,
    /// Start from the particles of this file instead of the lattice: a LAMMPS text dump (its
    /// last frame, or that of `from_step`) or a CSV file with the columns
    /// `id,radius,x,y,z,vx,vy,vz,omegax,omegay,omegaz` (module `start`). Relative to the
    /// scenario file's folder (else the working folder). It sets `count`, `diameter` and
    /// `polydispersity`; the lattice keys are then unused.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub from: Option<String>,
    /// The dump frame to start from (its step number); default the last.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub from_step: Option<u64>,
    /// How the particles are placed without `from`: on the lattice (default, clipped to the
    /// `[[walls]]`) or by random sequential insertion with the scenario's seed.
    #[serde(skip_serializing_if = "Placement::is_lattice")]
    pub placement: Placement,
    /// With `placement = "random"`: the height (d) of the region above `bottom` the centres are
    /// drawn in; default the height that the particles fill to a solid fraction of 0.25.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub random_height: Option<f64>,
    /// The particles read from `from` (filled when the scenario is loaded).
    #[serde(skip)]
    pub loaded: Option<Vec<dem_core::Particle>>,
}

impl Default for Particles {
    fn default() -> Self {
        Self {
            count: 400,
            diameter: 1.0,
            polydispersity: 0.0,
            density: 6.0 / PI,
            bottom: 0.75,
            layer_spacing: 1.5,
            velocity_spread: 1.0,
            from: None,
            from_step: None,
            placement: Placement::Lattice,
            random_height: None,
            loaded: None,
        }
    }
}

/// How a bed is placed (`[particles] placement`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Placement {
    /// A square lattice, layer by layer (`dem_core::LatticeBed::place_within`).
    #[default]
    Lattice,
    /// Random sequential insertion (`dem_core::LatticeBed::place_random`).
    Random,
}

impl Placement {
    fn is_lattice(&self) -> bool {
        *self == Placement::Lattice
    }
}

/// Periodic box.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BoxSize {
    /// Period along x (d), or the box's side along a walled x.
    pub lx: f64,
    /// Period along y (d), or the box's side along a walled y.
    pub ly: f64,
    /// Periodic along x (default); false: the box spans [0, lx) and `[[walls]]` close it.
    #[serde(skip_serializing_if = "is_true")]
    pub periodic_x: bool,
    /// Periodic along y (default); false: the box spans [0, ly) and `[[walls]]` close it.
    #[serde(skip_serializing_if = "is_true")]
    pub periodic_y: bool,
}

impl Default for BoxSize {
    fn default() -> Self {
        Self { lx: 10.0, ly: 10.0, periodic_x: true, periodic_y: true }
    }
}

/// Order of the tangential update.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Tangential {
    /// Rotate keeping the length, then increment; pair lever arm R − δ/2 (walls: R).
    #[default]
    Luding,
    /// LAMMPS gran/hooke/history: increment, project; lever arm R.
    LammpsClassic,
}

/// First shear increment of a contact.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum FirstIncrement {
    /// Full v_s Δt (LAMMPS).
    #[default]
    Full,
    /// Weighted by the overlapped fraction of the step.
    OverlapWeighted,
}

/// Particle–particle contact parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Contact {
    /// The contact law, by its registered name: `lsd` (linear spring–dashpot with a
    /// Coulomb-truncated tangential spring), `hertz-mindlin` (needs `young` and `poisson`), or
    /// a law an outside crate registers (module [`crate::registry`]).
    pub model: String,
    /// Normal stiffness k_n (m g/d).
    pub kn: f64,
    /// Target normal restitution e_n ∈ (0, 1]; the dashpot uses each contact's effective mass.
    pub restitution: Option<f64>,
    /// Dimensional normal dashpot c_n (m √(g/d)), instead of `restitution`.
    pub damping: Option<f64>,
    /// LAMMPS per-unit-mass γ_n (1/τ), instead of `restitution`.
    pub gamma_n: Option<f64>,
    /// k_t/k_n.
    pub kappa: f64,
    /// Friction coefficient.
    pub mu: f64,
    /// Tangential dashpot c_t (m √(g/d)).
    pub tangential_damping: f64,
    /// Coefficient of rolling friction μ_r (dimensionless, ≥ 0) of the constant directional
    /// torque −μ_r R* F_n ω_r/|ω_r| (model A of Ai et al. 2011), for the particle pairs and
    /// the base; the lid has none. 0 (none) by default, and then not printed.
    #[serde(skip_serializing_if = "is_zero")]
    pub rolling_friction: f64,
    /// Tangential update order and lever arm.
    pub tangential: Tangential,
    /// First shear increment weighting.
    pub first_increment: FirstIncrement,
    /// Young's modulus of the particles for `hertz-mindlin` (m g/d²).
    pub young: Option<f64>,
    /// Poisson ratio of the particles for `hertz-mindlin`.
    pub poisson: Option<f64>,
    /// The soft law that `contact.model = "walton-fitted"` fits its hard-sphere operator to
    /// (a registered time-driven law: `lsd`, the default, or `hertz-mindlin`), built from the
    /// rest of `[contact]` and `[base]`. Read by `walton-fitted` alone; printed only when set.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fit_model: Option<String>,
    /// The engine of the hard-sphere models `walton` and `walton-fitted`: `"event-driven"`
    /// (their default) or `"time-driven"` (the operator as a contact law of the soft engine,
    /// `dem_contact::ImpulseLaw`, by velocity Verlet). A soft law is time-driven only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub engine: Option<String>,
    /// The parameters of a registered law that reads its own table, `[contact.parameters]`
    /// ([`crate::registry::ScenarioModel::Parameters`]); empty for the built-in laws, which
    /// read the keys above. Printed only when not empty.
    #[serde(skip_serializing_if = "toml::Table::is_empty")]
    pub parameters: toml::Table,
}

impl Default for Contact {
    fn default() -> Self {
        Self {
            model: "lsd".into(),
            kn: 1.0e8,
            restitution: None,
            damping: None,
            gamma_n: None,
            kappa: 0.75,
            mu: 0.5,
            tangential_damping: 0.0,
            rolling_friction: 0.0,
            tangential: Tangential::Luding,
            first_increment: FirstIncrement::Full,
            young: None,
            poisson: None,
            fit_model: None,
            engine: None,
            parameters: toml::Table::new(),
        }
    }
}

/// Vibrating base plate. Contact parameters left out take the particle values.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Base {
    /// Mean height (d).
    pub height: f64,
    /// Vibration amplitude A (d).
    pub amplitude: f64,
    /// Frequency f in reduced units (1/τ); default: the paper's 100 Hz for d = 5 mm.
    pub frequency: Option<f64>,
    /// Frequency in hertz; needs `units.diameter_m`.
    pub frequency_hz: Option<f64>,
    /// Phase φ in z_b = A sin(2π f t + φ) (radians).
    pub phase: f64,
    /// Normal stiffness (m g/d); default: contact.kn.
    pub kn: Option<f64>,
    /// Restitution; default: the particle value.
    pub restitution: Option<f64>,
    /// Dimensional dashpot; default: the particle value.
    pub damping: Option<f64>,
    /// Per-unit-mass γ_n; default: the particle value.
    pub gamma_n: Option<f64>,
    /// k_t/k_n; default: contact.kappa.
    pub kappa: Option<f64>,
    /// Friction coefficient; default: contact.mu.
    pub mu: Option<f64>,
    /// Young's modulus of the base for `hertz-mindlin` (m g/d²); default: contact.young.
    pub young: Option<f64>,
    /// Poisson ratio of the base for `hertz-mindlin`; default: contact.poisson.
    pub poisson: Option<f64>,
    /// The base's motion, if not the sinusoid of `amplitude`, `frequency` and `phase` (which
    /// are then unused): `{ kind = "fixed" | "sinusoidal" | "harmonics" | "table", ... }`
    /// (module `motion_spec`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub motion: Option<crate::motion_spec::MotionSpec>,
    /// `motion` built (its table read), when the scenario was loaded.
    #[serde(skip)]
    pub built_motion: Option<dem_core::WallMotion>,
}

impl Default for Base {
    fn default() -> Self {
        Self {
            height: 0.0,
            amplitude: 0.3,
            frequency: None,
            frequency_hz: None,
            phase: 0.0,
            kn: None,
            restitution: None,
            damping: None,
            gamma_n: None,
            kappa: None,
            mu: None,
            young: None,
            poisson: None,
            motion: None,
            built_motion: None,
        }
    }
}

/// Smooth elastic lid.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Lid {
    /// Height of the lid plane (d).
    pub height: f64,
    /// Normal stiffness (m g/d); default: contact.kn.
    pub kn: Option<f64>,
}

impl Default for Lid {
    fn default() -> Self {
        Self { height: 1000.0, kn: None }
    }
}

/// Gravity along −z.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Gravity {
    /// Magnitude (g; 1 in reduced units).
    pub g: f64,
}

impl Default for Gravity {
    fn default() -> Self {
        Self { g: 1.0 }
    }
}

/// Neighbour search.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Neighbour {
    /// Verlet skin (d).
    pub skin: f64,
    /// Re-order the particles in memory by neighbour cell every this many list builds, for
    /// cache locality (0: never). Part of the trajectory (summation order of forces).
    pub sort_every: u64,
}

impl Default for Neighbour {
    fn default() -> Self {
        Self { skin: 0.1, sort_every: 20 }
    }
}

/// One stage of the run: a time step and a length.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stage {
    /// Name shown in progress and outputs.
    #[serde(default = "default_stage_name")]
    pub name: String,
    /// Time step as a fraction of the contact time: dt = t_c / dt_over_tc (≥ 5).
    pub dt_over_tc: f64,
    /// Length in steps (give this or `cycles`).
    pub steps: Option<u64>,
    /// Length in base vibration cycles (give this or `steps`).
    pub cycles: Option<f64>,
    /// Energy-row interval for this stage (steps); default: output.energy_every.
    pub energy_every: Option<u64>,
    /// Snapshot interval for this stage (steps); default: output.dump_every.
    pub dump_every: Option<u64>,
    /// Go on past `steps`/`cycles` (then a minimum) until the energy series of this stage is
    /// steady (`dem_analysis::steady_state`, blocks of one base cycle of energy rows), at most to
    /// `max_steps`.
    #[serde(default)]
    pub until_steady: bool,
    /// Upper bound of a stage that runs `until_steady` (steps); default ten times its minimum.
    pub max_steps: Option<u64>,
}

fn default_stage_name() -> String {
    "stage".into()
}

/// Outputs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Output {
    /// Steps between rows of energy.csv (0: none).
    pub energy_every: u64,
    /// Simulated time (τ, > 0) between rows of energy.csv, in place of `energy_every` for the
    /// stages without an `energy_every` of their own: the soft engine writes a row every
    /// `round(T/Δt)` steps (at least one) of such a stage, the event-driven engine at every
    /// multiple of T from the stage's start and at its end. Printed only when set.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub energy_every_time: Option<f64>,
    /// Steps between snapshots (0: none).
    pub dump_every: u64,
    /// Write a snapshot at the end of the run (and when it fails).
    pub dump_final: bool,
    /// Seconds between progress lines when stderr is not a terminal.
    pub progress_every_s: f64,
    /// Keep the energy ledger (`dem_core::SimulationBuilder::energy_ledger`) and write its
    /// columns in energy.csv (`work_base` … `energy_residual`). Written into a run's
    /// scenario.toml only when off (the default is on).
    #[serde(skip_serializing_if = "is_true")]
    pub energy_ledger: bool,
}

fn is_true(value: &bool) -> bool {
    *value
}

impl Default for Output {
    fn default() -> Self {
        Self {
            energy_every: 1000,
            energy_every_time: None,
            dump_every: 0,
            dump_final: true,
            progress_every_s: 10.0,
            energy_ledger: true,
        }
    }
}

/// Checkpoints (`checkpoint.bin` in the output directory; `dem run --resume DIR` continues
/// from the last one). One is always written at the start and at the end of a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CheckpointSettings {
    /// Steps between checkpoints (0: by time only).
    pub every_steps: u64,
    /// Wall-clock minutes between checkpoints (0: by steps only). Checked between chunks of
    /// at most 1000 steps, so the state saved does not depend on when it is saved.
    pub every_minutes: f64,
}

impl Default for CheckpointSettings {
    fn default() -> Self {
        Self { every_steps: 0, every_minutes: 10.0 }
    }
}

/// In-run analysis: collision tracking from the engine's contact events (`collisions.csv`,
/// and the collision summary in `summary.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AnalysisSettings {
    /// Track every particle–particle and particle–wall collision.
    pub collisions: bool,
    /// Record each contact's force history and classify its regime.
    pub force_history: bool,
    /// Stages (by name) in which to track; empty: the last stage.
    pub stages: Vec<String>,
    /// Rows of collisions.csv at most; later collisions are counted in the summary only.
    pub max_collisions: u64,
    /// Stick or slip phases of at most this fraction of the contact time are merged.
    pub min_phase_fraction: f64,
    /// Steps between in-situ samples of profiles and distributions in the analysed stages
    /// (0: none); `profiles.csv` and `distributions.csv` are written at the end.
    pub sample_every: u64,
    /// Height (d) up to which profiles are binned, above the moving base.
    pub profile_height: f64,
    /// Profile bin width (d).
    pub bin_width: f64,
    /// Vibration cycles per block of the block-averaging standard errors.
    pub cycles_per_block: f64,
    /// Phase bins of the base cycle for phase-resolved profiles (`profiles_phase<k>.csv`,
    /// k = 0 … n − 1 from the phase of z_b = A sin(2πft + φ)); 1: none.
    pub phase_bins: usize,
}

impl Default for AnalysisSettings {
    fn default() -> Self {
        Self {
            collisions: true,
            force_history: true,
            stages: Vec::new(),
            max_collisions: 1_000_000,
            min_phase_fraction: 0.01,
            sample_every: 0,
            profile_height: 50.0,
            bin_width: 1.0,
            cycles_per_block: 10.0,
            phase_bins: 1,
        }
    }
}

/// `[limits]`: the resources a run may plan to use, checked before it starts against the
/// estimate of [`crate::limits::estimate`]. Raise them for a larger machine or a longer run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Limits {
    /// Memory the run may plan to use at its peak, in GB (1e9 bytes); default
    /// [`crate::limits::DEFAULT_MEMORY_GB`].
    pub memory_gb: f64,
    /// Steps all stages together may plan (a stage run `until_steady` counts its `max_steps`);
    /// default [`crate::limits::DEFAULT_TOTAL_STEPS`].
    pub total_steps: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Self { memory_gb: crate::limits::DEFAULT_MEMORY_GB, total_steps: crate::limits::DEFAULT_TOTAL_STEPS }
    }
}

impl Limits {
    /// Whether these are the defaults (then `[limits]` is left out of the printed scenario, so
    /// that scenarios written before it existed print as they did).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }
}

/// A scenario error: always names where the problem is and what is allowed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    /// The TOML does not parse, or has unknown keys or wrong types.
    #[error("{source_name}: {message}")]
    Parse {
        /// File name or preset.
        source_name: String,
        /// What the parser said.
        message: String,
    },
    /// A value is out of range.
    #[error("{source_name}: {key} = {value} is out of range: allowed {allowed}")]
    OutOfRange {
        /// File name or preset.
        source_name: String,
        /// Dotted key.
        key: String,
        /// The value as written.
        value: String,
        /// The allowed range.
        allowed: String,
    },
    /// Values that are each fine but contradict one another.
    #[error("{source_name}: {message}")]
    Inconsistent {
        /// File name or preset.
        source_name: String,
        /// What contradicts what.
        message: String,
    },
    /// A `--set` override is malformed.
    #[error("--set {assignment}: {message}")]
    Override {
        /// The assignment as given.
        assignment: String,
        /// What is wrong.
        message: String,
    },
    /// A name (of a contact model) that nothing is registered under.
    #[error("{source_name}: {key} = \"{value}\" is not registered: allowed {allowed}")]
    Unknown {
        /// File name or preset.
        source_name: String,
        /// Dotted key.
        key: String,
        /// The name given.
        value: String,
        /// The registered names (and the closest, if one is close).
        allowed: String,
    },
    /// Unknown preset.
    #[error("unknown preset '{0}': available presets are {presets}", presets = PRESETS.join(", "))]
    UnknownPreset(String),
    /// The run would need more memory or steps than `[limits]` allows.
    #[error("{source_name}: {message}")]
    OverLimit {
        /// File name or preset.
        source_name: String,
        /// The estimate, its largest part, the limit and the keys that change them.
        message: String,
    },
}

/// Reads a scenario from TOML text, applying `overrides` (`section.key=value`) first.
/// `source_name` names the file or preset in errors.
pub fn parse_scenario(text: &str, source_name: &str, overrides: &[String]) -> Result<Scenario, ScenarioError> {
    let mut table: toml::Table = text.parse().map_err(|e: toml::de::Error| toml_error(text, source_name, &e))?;
    for assignment in overrides {
        apply_override(&mut table, assignment)?;
    }
    check_tables(&table, source_name)?;
    check_scheme(&table, source_name)?;
    let scenario: Scenario = Scenario::deserialize(toml::Value::Table(table)).map_err(|e| ScenarioError::Parse {
        source_name: source_name.into(),
        message: with_suggestion(e.to_string().trim_end()),
    })?;
    Ok(scenario)
}

/// Refuses an `integrator.scheme` that is not one of [`Scheme::NAMES`], naming the key, the
/// value and the allowed values.
fn check_scheme(table: &toml::Table, source_name: &str) -> Result<(), ScenarioError> {
    let Some(value) = table.get("integrator").and_then(|t| t.get("scheme")) else {
        return Ok(());
    };
    if value.as_str().and_then(Scheme::from_name).is_some() {
        return Ok(());
    }
    Err(ScenarioError::OutOfRange {
        source_name: source_name.into(),
        key: "integrator.scheme".into(),
        value: value.to_string(),
        allowed: format!("one of {}", Scheme::NAMES.map(|n| format!("\"{n}\"")).join(", ")),
    })
}

/// The range of a TOML integer, for messages.
const TOML_INTEGER_RANGE: &str =
    "an integer from -9223372036854775808 to 9223372036854775807 (TOML integers are 64-bit)";

/// Whether `s` is written as a decimal integer (sign, digits, underscores), whatever its size.
fn is_integer_literal(s: &str) -> bool {
    let digits = s.strip_prefix(['+', '-']).unwrap_or(s);
    digits.starts_with(|c: char| c.is_ascii_digit()) && digits.chars().all(|c| c.is_ascii_digit() || c == '_')
}

/// A TOML syntax error as a scenario error: an integer too large for TOML (such as 2^64) is
/// reported as out of range under its dotted key, not as the parser's "invalid type".
fn toml_error(text: &str, source_name: &str, e: &toml::de::Error) -> ScenarioError {
    let literal = e.span().and_then(|span| Some((span.start, text.get(span)?.trim())));
    if let Some((at, literal)) = literal
        && is_integer_literal(literal)
        && literal.replace('_', "").parse::<i64>().is_err()
        && let Some(key) = key_at(text, at)
    {
        return ScenarioError::OutOfRange {
            source_name: source_name.into(),
            key,
            value: literal.to_string(),
            allowed: TOML_INTEGER_RANGE.into(),
        };
    }
    ScenarioError::Parse { source_name: source_name.into(), message: e.to_string() }
}

/// The dotted key of the `key = value` line holding byte `offset` of `text`: the key before `=`
/// under the last `[section]` or `[[array]]` header above it (`stages.2.steps` for the third
/// `[[stages]]`). `None` if the line has no `=`.
fn key_at(text: &str, offset: usize) -> Option<String> {
    let before = text.get(..offset)?;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let key = before[line_start..].split_once('=')?.0.trim().trim_matches(|c| c == '"' || c == '\'');
    if key.is_empty() {
        return None;
    }
    let mut section: Option<String> = None;
    let mut arrays: Vec<(String, usize)> = Vec::new();
    for line in text[..line_start].lines() {
        let t = line.trim();
        if let Some(name) = t.strip_prefix("[[").and_then(|r| r.split_once("]]")).map(|(n, _)| n.trim().to_string()) {
            let index = match arrays.iter_mut().find(|(n, _)| *n == name) {
                Some((_, count)) => {
                    *count += 1;
                    *count - 1
                }
                None => {
                    arrays.push((name.clone(), 1));
                    0
                }
            };
            section = Some(format!("{name}.{index}"));
        } else if let Some(name) = t.strip_prefix('[').and_then(|r| r.split_once(']')).map(|(n, _)| n.trim()) {
            section = Some(name.to_string());
        }
    }
    Some(match section {
        Some(section) => format!("{section}.{key}"),
        None => key.to_string(),
    })
}

/// The sections that are tables, and must not be given as another value: serde would read an
/// array into a table by position (`box = [5.0]` as `lx = 5`).
const TABLE_SECTIONS: &[&str] = &[
    "units",
    "particles",
    "box",
    "contact",
    "base",
    "lid",
    "gravity",
    "neighbour",
    "output",
    "checkpoint",
    "analysis",
    "limits",
    "integrator",
];

/// A TOML value for messages: its kind and, if short, the value.
fn describe(value: &toml::Value) -> String {
    let kind = match value {
        toml::Value::String(_) => "a string",
        toml::Value::Integer(_) => "an integer",
        toml::Value::Float(_) => "a float",
        toml::Value::Boolean(_) => "a boolean",
        toml::Value::Datetime(_) => "a date-time",
        toml::Value::Array(_) => "an array",
        toml::Value::Table(_) => "a table",
    };
    let text = value.to_string();
    if text.chars().count() <= 40 { format!("{text} is {kind}") } else { format!("... is {kind}") }
}

/// Refuses a section given as anything but a table (`box = [5.0]`), and a stage that is not a
/// table (`stages = [1]`), naming the key.
fn check_tables(table: &toml::Table, source_name: &str) -> Result<(), ScenarioError> {
    let refuse = |message: String| Err(ScenarioError::Parse { source_name: source_name.into(), message });
    for &name in TABLE_SECTIONS {
        if let Some(value) = table.get(name)
            && !value.is_table()
        {
            return refuse(format!(
                "{name} = {} where a table is expected: give [{name}] with its keys, or {name} = {{ key = value, ... }}",
                describe(value)
            ));
        }
    }
    if let Some(toml::Value::Array(stages)) = table.get("stages") {
        for (k, stage) in stages.iter().enumerate() {
            if !stage.is_table() {
                return refuse(format!(
                    "stages.{k} = {} where a table is expected: give each stage as [[stages]] with its keys",
                    describe(stage)
                ));
            }
        }
    }
    Ok(())
}

/// Adds "did you mean `x`?" to serde's "unknown field `y`, expected one of `a`, `b`, ..." (or
/// "unknown variant") when one of the allowed names is within two edits of the given one.
fn with_suggestion(message: &str) -> String {
    let first_line = message.lines().next().unwrap_or("");
    let quoted: Vec<&str> = first_line.split('`').skip(1).step_by(2).collect();
    let unknown = first_line.contains("unknown field") || first_line.contains("unknown variant");
    if !unknown || quoted.len() < 2 {
        return message.to_string();
    }
    let given = quoted[0];
    match closest_name(given, &quoted[1..]) {
        Some(candidate) => {
            let rest = message.trim_end().strip_prefix(first_line).unwrap_or("");
            format!("{first_line} (did you mean `{candidate}`?){rest}")
        }
        None => message.to_string(),
    }
}

/// The name of `candidates` closest to `given`, if within two edits (and fewer edits than
/// `given` has characters), for "did you mean" suggestions.
pub fn closest_name<'a>(given: &str, candidates: &[&'a str]) -> Option<&'a str> {
    let best = candidates.iter().map(|c| (strsim::levenshtein(given, c), *c)).min_by_key(|(d, _)| *d);
    best.filter(|(d, _)| *d <= 2 && *d < given.chars().count()).map(|(_, c)| c)
}

/// Applies `section.key=value` to a TOML table. The value is parsed as TOML (a number, a
/// boolean, a quoted string, an array); a bare word is taken as a string. Array elements are
/// addressed by index, e.g. `stages.1.cycles=20`.
pub fn apply_override(table: &mut toml::Table, assignment: &str) -> Result<(), ScenarioError> {
    let err = |message: String| ScenarioError::Override { assignment: assignment.into(), message };
    let (path, raw) = assignment.split_once('=').ok_or_else(|| err("expected section.key=value".into()))?;
    let path = path.trim();
    let raw = raw.trim();
    if path.is_empty() {
        return Err(err("empty key".into()));
    }
    let value: toml::Value = match format!("v = {raw}").parse::<toml::Table>() {
        Ok(mut t) => t.remove("v").ok_or_else(|| err("no value".into()))?,
        Err(_) if is_integer_literal(raw) => {
            return Err(err(format!(
                "{raw} is an integer out of range: allowed {TOML_INTEGER_RANGE} (quote it for a string)"
            )));
        }
        Err(_) => toml::Value::String(raw.to_string()),
    };
    let parts: Vec<&str> = path.split('.').collect();
    let (first, rest) = parts.split_first().ok_or_else(|| err("empty key".into()))?;
    if rest.is_empty() {
        table.insert((*first).to_string(), value);
        return Ok(());
    }
    let mut current = table.entry((*first).to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
    for (k, part) in rest.iter().enumerate() {
        let last = k + 1 == rest.len();
        current = match current {
            toml::Value::Table(t) => {
                if last {
                    t.insert((*part).to_string(), value);
                    return Ok(());
                }
                t.entry((*part).to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()))
            }
            toml::Value::Array(a) => {
                let index: usize = part.parse().map_err(|_| err(format!("'{part}' is not an array index")))?;
                let len = a.len();
                let slot = a
                    .get_mut(index)
                    .ok_or_else(|| err(format!("index {index} is out of range (the array has {len} elements)")))?;
                if last {
                    *slot = value;
                    return Ok(());
                }
                slot
            }
            _ => return Err(err(format!("'{}' is a value, not a section", parts[..=k].join(".")))),
        };
    }
    Ok(())
}

impl Scenario {
    /// The horizontal cross-section the particles fill (d²), which the profiles' packing
    /// fractions and stresses divide by: the box's `lx ly`, or `π R²` of the narrowest
    /// `[[walls]]` cylinder (it lies inside the box). Other walls (planes closing a walled box,
    /// meshes) are taken to leave the box's section.
    pub fn cross_section(&self) -> f64 {
        let cylinders = self.walls.iter().filter(|w| w.kind == crate::walls_spec::WallKind::Cylinder);
        let narrowest = cylinders.filter_map(|w| w.radius).fold(f64::INFINITY, f64::min);
        (std::f64::consts::PI * narrowest * narrowest).min(self.domain.lx * self.domain.ly)
    }

    /// The base's motion: `base.motion` if given (built when the scenario was loaded), else the
    /// sinusoid of `base.amplitude`, `frequency` and `phase` (fixed at amplitude 0).
    pub fn base_wall_motion(&self) -> dem_core::WallMotion {
        if let Some(motion) = &self.base.built_motion {
            return motion.clone();
        }
        let frequency = self.base_frequency().unwrap_or(0.0);
        if self.base.amplitude > 0.0 {
            dem_core::WallMotion::Sinusoidal { amplitude: self.base.amplitude, frequency, phase: self.base.phase }
        } else {
            dem_core::WallMotion::Fixed
        }
    }

    /// The base's frequency and phase for phase-resolved sampling: `base.frequency` and
    /// `phase` without `base.motion`; with it, the sinusoid's, or `1/T` and 0 for another
    /// periodic motion of period `T`, `(0, 0)` if it does not repeat.
    pub fn base_phase_reference(&self) -> (f64, f64) {
        if self.base.motion.is_none() {
            // As before `base.motion` existed, also at amplitude 0.
            return (self.base_frequency().unwrap_or(0.0), self.base.phase);
        }
        match self.base_wall_motion() {
            dem_core::WallMotion::Sinusoidal { frequency, phase, .. } => (frequency, phase),
            motion => motion.period().map_or((0.0, 0.0), |t| (1.0 / t, 0.0)),
        }
    }

    /// Base frequency in reduced units: `frequency`, or `frequency_hz × √(d/g)` in SI.
    /// Neither given: the paper's 100 Hz for d = 5 mm, [`PAPER_BASE_FREQUENCY`].
    pub fn base_frequency(&self) -> Option<f64> {
        match (self.base.frequency, self.base.frequency_hz, self.units.diameter_m) {
            (Some(f), None, _) => Some(f),
            (None, Some(hz), Some(d)) => Some(hz * (d / self.units.gravity_m_s2).sqrt()),
            (None, None, _) => Some(PAPER_BASE_FREQUENCY),
            _ => None,
        }
    }

    /// Fills in defaults that depend on other values (base contact parameters from the
    /// particle ones), so that the printed scenario shows what the run uses.
    pub fn resolve(&mut self) {
        if self.base.frequency.is_none() && self.base.frequency_hz.is_none() {
            self.base.frequency = Some(PAPER_BASE_FREQUENCY);
        }
        let c = &mut self.contact;
        if c.restitution.is_none() && c.damping.is_none() && c.gamma_n.is_none() {
            c.restitution = Some(0.95);
        }
        let b = &mut self.base;
        b.kn.get_or_insert(c.kn);
        b.kappa.get_or_insert(c.kappa);
        b.mu.get_or_insert(c.mu);
        if c.model == <crate::registry::HertzMindlinModel as crate::registry::ScenarioModel>::NAME {
            if let Some(y) = c.young {
                b.young.get_or_insert(y);
            }
            if let Some(nu) = c.poisson {
                b.poisson.get_or_insert(nu);
            }
        }
        if b.restitution.is_none() && b.damping.is_none() && b.gamma_n.is_none() {
            b.restitution = c.restitution;
            b.damping = c.damping;
            b.gamma_n = c.gamma_n;
        }
        self.lid.kn.get_or_insert(c.kn);
    }
}

impl fmt::Display for Scenario {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match toml::to_string_pretty(self) {
            Ok(s) => f.write_str(&s),
            Err(_) => Err(fmt::Error),
        }
    }
}
