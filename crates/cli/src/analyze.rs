//! `dem analyze`: the paper's analysis of saved frames (docs/physics.md §7).
//!
//! Reads LAMMPS text dumps (ours, or LAMMPS's own `dump custom` with `id x y z vx vy vz omegax
//! omegay omegaz`, with or without `radius`), takes the box from the dump and the time step and
//! the base's motion from a scenario file or from options, and writes into the output
//! directory:
//!
//! | file | what |
//! |---|---|
//! | `profiles.csv` | height profiles, one row per bin (`h` the bin centre), each with `_err` |
//! | `distributions.csv` | `quantity,bin_center,density` for `vx … omegaz` (V = v/u_b, Ω = dω/(2u_b)) |
//! | `collisions.csv` | collisions detected post hoc (seed Appendix A) |
//! | `frames.csv` | per frame: step, time, base height and velocity, kinetic energy, used |
//! | `summary.json` | bed averages with block errors, the definitions used and notes |
//! | `*.png`, `*.svg` | the figures |
//!
//! Frames are read twice (streamed, one frame in memory at a time): a first pass for the
//! time steps, the bed's height and the per-frame kinetic energy, a second for the statistics,
//! which use only the frames at or after the steady-state step.
//!
//! Frames are taken in time order: the dump files by their first time step, the frames of a
//! file in the file's order. A frame at the time step of the frame before (LAMMPS writes the
//! last frame of a run again as the first of the next) is left out, with a note; a frame before
//! it (a file whose frames go back in time, or files that overlap in time) is refused.
//!
//! Resources are bounded before anything large is allocated: dumps, `energy.csv` and the run's
//! other files are read line by line (lines of at most [`dem_analysis::dump::MAX_LINE_BYTES`]),
//! only regular files are read, and the profile's bins ([`MAX_PROFILE_BINS`]) and the time it
//! takes ([`MAX_PROFILE_WORK`]), the per-block profiles kept for the errors
//! ([`MAX_BLOCK_BIN_VALUES`]), the collision shell ([`MAX_EPSILON`]) and the overlapping pairs
//! of a frame ([`MAX_OVERLAPS_PER_ATOM`]) are limited; an input past a limit is refused with a
//! message that names the option or file, the value and the allowed range. Every output is the
//! same, byte for byte, for the same input (`collisions.csv` in the order the collisions end,
//! see [`dem_analysis::posthoc`]).

use crate::build::ResolvedStage;
use crate::output::atomic_write;
use dem_analysis::EnergySample;
use dem_analysis::coordination::{
    CoordinationOptions, CoordinationStatistics, PeriodicXY, coordination_numbers, for_each_pair_within,
};
use dem_analysis::distributions::VelocityDistributions;
use dem_analysis::dump::{DumpReader, Frame, ReadOptions};
use dem_analysis::dump::{LineError, short};
use dem_analysis::kinetic_energies::{height_averaged, height_where_dilute, number_weighted};
use dem_analysis::plot::{Figure, LegendPosition, Series, SeriesKind, write_figure};
use dem_analysis::posthoc::{Body, CollisionRecord, PosthocConfig, PosthocDetector, PosthocFrame};
use dem_analysis::profiles::{BaseState, ProfileAccumulator, ProfileBin, ProfileConfig, ProfileContact};
use dem_analysis::stats::RunningStats;
use dem_analysis::steady_state::{SteadyStateCriterion, steady_state_onset};
use dem_analysis::theory::{RegimeTheory, log_space};
use dem_core::Vec3;
use dem_scenario::csv_lines::CsvLines;
use dem_scenario::registry::Registry;
use dem_scenario::scenario::ScenarioError;
use dem_scenario::tables::{
    COLLISIONS_HEADER, DILUTE_PHI, DISTRIBUTION_BINS, DISTRIBUTION_RANGE, collision_row, distributions_csv,
    profiles_csv,
};
use serde_json::{Map, Value, json};
use std::f64::consts::{PI, TAU};
use std::fmt::Write as _;
use std::io::{BufReader, Read as _};
use std::path::{Path, PathBuf};

/// Most height bins of the profile (from the base to the highest particle centre of the
/// production frames, in steps of `--bin-width`); about 3 kB of accumulators each.
pub const MAX_PROFILE_BINS: usize = 50_000;

/// Most bin sums the profiles may take: each evaluation of a profile of `n` bins (one at the
/// end, three per complete block) sums the weight above every bin, `n (n − 1) / 2` sums; this
/// bounds the time (about 2 ns a sum).
pub const MAX_PROFILE_WORK: u128 = 4_000_000_000;

/// Most per-block profile values kept for the block errors: complete blocks times bins
/// (32 bytes each).
pub const MAX_BLOCK_BIN_VALUES: usize = 10_000_000;

/// Largest collision-detection shell `--epsilon`, as a fraction of the contact distance: the
/// pair search reaches `(1 + epsilon)` contact distances.
pub const MAX_EPSILON: f64 = 1.0;

/// Most overlapping neighbours per atom, on average over a frame (twice the overlapping pairs
/// over the atoms): a granular bed has about 6; many more means the positions or the sizes are
/// wrong, and the pair lists would grow as the square of the atoms.
pub const MAX_OVERLAPS_PER_ATOM: usize = 32;

/// Largest side file read whole (`summary.json`, the scenario file), bytes.
pub const MAX_SIDE_FILE_BYTES: u64 = 16 << 20;

/// Arguments of `dem analyze`.
#[derive(clap::Args, Debug, Clone)]
#[command(allow_negative_numbers = true)]
pub struct AnalyzeArgs {
    /// A run directory (its dumps/, scenario.toml and energy.csv) or one LAMMPS text dump file.
    pub input: PathBuf,
    /// Output directory (default DIR/analysis, or DUMPSTEM-analysis next to the DUMP, DUMPSTEM its file name without the extension).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Scenario file giving the time steps, the base's motion and the contact parameters
    /// (default DIR/scenario.toml when DIR is a run directory).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Ignore DIR/scenario.toml: take the time step, the base and the parameters from the options.
    #[arg(long, conflicts_with = "scenario")]
    pub no_scenario: bool,
    /// Time step (time = timestep x dt), without a scenario.
    #[arg(long)]
    pub dt: Option<f64>,
    /// Base amplitude A in z_b = height + A sin(2 pi f t + phase) (0: a fixed base), without a scenario.
    #[arg(long)]
    pub base_amplitude: Option<f64>,
    /// Base frequency f (1/time), without a scenario; needed when A > 0.
    #[arg(long)]
    pub base_frequency: Option<f64>,
    /// Base phase (radians; LAMMPS's `wiggle` starting at lo = -A is -pi/2), without a scenario.
    #[arg(long)]
    pub base_phase: Option<f64>,
    /// Mean base height (default 0), without a scenario.
    #[arg(long)]
    pub base_height: Option<f64>,
    /// Stiffness ratio kappa for psi1, psi2 (default 0.75), without a scenario.
    #[arg(long)]
    pub kappa: Option<f64>,
    /// Friction coefficient mu for psi1, psi2, X (default 0.5), without a scenario.
    #[arg(long)]
    pub mu: Option<f64>,
    /// Nominal normal restitution e_n for X (default 0.95), without a scenario.
    #[arg(long)]
    pub en: Option<f64>,
    /// Normal stiffness k_n for the contact part of the stress (LSD, from overlaps); without it
    /// (and without an LSD scenario) the stress is kinetic only.
    #[arg(long)]
    pub kn: Option<f64>,
    /// Particle diameter where the dump has no radius column (default 1), without a scenario.
    #[arg(long)]
    pub diameter: Option<f64>,
    /// Gravitational acceleration g (default 1), without a scenario.
    #[arg(long)]
    pub gravity: Option<f64>,
    /// Height of the profile bins (d).
    #[arg(long, default_value_t = 1.0)]
    pub bin_width: f64,
    /// Upper limit h of the height-averaged KE_T, KE_R (default: where phi first falls below 0.01
    /// above the densest bin).
    #[arg(long)]
    pub ke_height: Option<f64>,
    /// Frames per block for the standard errors (default: 10 base cycles if at least 4 such
    /// blocks fit, else an eighth of the production frames).
    #[arg(long)]
    pub block_frames: Option<usize>,
    /// Shell width epsilon of the collision detection, as a fraction of the contact distance.
    #[arg(long, default_value_t = 0.01)]
    pub epsilon: f64,
    /// No progress messages.
    #[arg(long, short)]
    pub quiet: bool,
}

/// What `dem analyze` wrote.
#[derive(Clone, Debug)]
pub struct AnalyzeReport {
    /// The output directory.
    pub out: PathBuf,
    /// Frames read and frames used for the statistics.
    pub frames: (usize, usize),
    /// Collisions detected.
    pub collisions: usize,
    /// Every file written.
    pub files: Vec<PathBuf>,
}

/// The base plane: z_b(t) = height + A sin(2π f t + phase).
#[derive(Clone, Copy, Debug, PartialEq)]
struct BaseMotion {
    height: f64,
    amplitude: f64,
    frequency: f64,
    phase: f64,
}

impl BaseMotion {
    fn moves(&self) -> bool {
        self.amplitude > 0.0 && self.frequency > 0.0
    }

    /// Height and velocity at time `t`.
    fn at(&self, t: f64) -> (f64, f64) {
        if !self.moves() {
            return (self.height, 0.0);
        }
        let arg = TAU * self.frequency * t + self.phase;
        (self.height + self.amplitude * arg.sin(), TAU * self.frequency * self.amplitude * arg.cos())
    }

    /// Phase of the cycle in [0, 1).
    fn cycle_phase(&self, t: f64) -> f64 {
        if self.moves() { (self.frequency * t + self.phase / TAU).rem_euclid(1.0) } else { 0.0 }
    }

    fn peak_velocity(&self) -> f64 {
        if self.moves() { TAU * self.frequency * self.amplitude } else { 0.0 }
    }
}

/// Time step number → time.
#[derive(Clone, Debug)]
enum TimeMap {
    /// The scenario's stages: (first step, time at it, dt) in order.
    Stages(Vec<(u64, f64, f64)>),
    /// time = step × dt.
    Constant(f64),
    /// From each frame's `ITEM: TIME`.
    FromDump,
    /// Not needed (fixed base): time is reported as NaN.
    Unneeded,
}

impl TimeMap {
    fn of_stages(stages: &[ResolvedStage]) -> Self {
        let mut out = Vec::with_capacity(stages.len());
        let (mut step, mut time) = (0u64, 0.0);
        for s in stages {
            out.push((step, time, s.dt));
            step += s.steps;
            time += s.steps as f64 * s.dt;
        }
        TimeMap::Stages(out)
    }

    fn time(&self, frame: &Frame, path: &Path) -> Result<f64, String> {
        match self {
            TimeMap::Stages(stages) => {
                // The last stage that starts at or before the step (a stage of zero steps is
                // skipped by the later one starting at the same step); steps past the end
                // continue with the last time step.
                let k = stages.iter().rposition(|&(s, _, _)| s <= frame.timestep).unwrap_or(0);
                let Some(&(s, t, dt)) = stages.get(k) else {
                    return Err(format!("{}: the scenario has no stages to give the time step", path.display()));
                };
                Ok(t + (frame.timestep - s.min(frame.timestep)) as f64 * dt)
            }
            TimeMap::Constant(dt) => Ok(frame.timestep as f64 * dt),
            TimeMap::FromDump => frame.time.ok_or_else(|| {
                format!(
                    "{}: the frame at time step {} has no `ITEM: TIME`: give --dt (or --scenario) for the base's motion",
                    path.display(),
                    frame.timestep
                )
            }),
            TimeMap::Unneeded => Ok(f64::NAN),
        }
    }

    fn describe(&self) -> String {
        match self {
            TimeMap::Stages(s) => {
                format!("the scenario's {} stage(s): time steps and lengths as `dem run` resolves them", s.len())
            }
            TimeMap::Constant(dt) => format!("time = timestep x dt, dt = {dt}"),
            TimeMap::FromDump => "ITEM: TIME of each frame".into(),
            TimeMap::Unneeded => "not needed (fixed base)".into(),
        }
    }
}

/// Everything the analysis needs besides the frames.
#[derive(Clone, Debug)]
struct Setup {
    time: TimeMap,
    base: BaseMotion,
    kappa: f64,
    mu: f64,
    en: f64,
    kn: Option<f64>,
    gravity: f64,
    read: ReadOptions,
    scenario: Option<String>,
    /// The scenario's `box.lx`, `box.ly` (length), which the dumps' box must match.
    scenario_box: Option<[f64; 2]>,
    notes: Vec<String>,
}

fn positive(name: &str, v: f64) -> Result<f64, String> {
    if v > 0.0 && v.is_finite() { Ok(v) } else { Err(format!("{name} = {}: must be a finite number > 0", short(v))) }
}

/// Opens `path` for reading if it is a regular file (a device, pipe or directory is refused
/// before it is opened: `/dev/zero` never ends, a pipe may block).
fn open_regular(path: &Path, what: &str) -> Result<std::fs::File, String> {
    let meta = std::fs::metadata(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    if !meta.is_file() {
        return Err(format!(
            "{}: not a regular file ({what} must be a regular file, not a device, pipe or directory)",
            path.display()
        ));
    }
    std::fs::File::open(path).map_err(|e| format!("cannot read {}: {e}", path.display()))
}

/// The whole of a small side file, or `None` if it is missing, not a regular file, larger
/// than [`MAX_SIDE_FILE_BYTES`] or unreadable.
fn read_side_file(path: &Path) -> Option<String> {
    let meta = std::fs::metadata(path).ok()?;
    if !meta.is_file() || meta.len() > MAX_SIDE_FILE_BYTES {
        return None;
    }
    let mut text = String::new();
    std::fs::File::open(path).ok()?.take(MAX_SIDE_FILE_BYTES).read_to_string(&mut text).ok()?;
    Some(text)
}

fn resolve_setup(args: &AnalyzeArgs, input_is_dir: bool) -> Result<Setup, String> {
    positive("--bin-width", args.bin_width)?;
    if !(args.epsilon > 0.0 && args.epsilon <= MAX_EPSILON) {
        return Err(format!(
            "--epsilon = {}: must be in (0, {MAX_EPSILON}] (the collision shell as a fraction of the contact distance; \
             the seed's is 0.01)",
            short(args.epsilon)
        ));
    }
    if args.block_frames == Some(0) {
        return Err("--block-frames = 0: must be at least 1".into());
    }
    if let Some(h) = args.ke_height {
        positive("--ke-height", h)?;
    }
    let scenario_path = match &args.scenario {
        Some(p) => Some(p.clone()),
        None if input_is_dir && !args.no_scenario && args.input.join("scenario.toml").is_file() => {
            Some(args.input.join("scenario.toml"))
        }
        None => None,
    };
    let given: Vec<&str> = [
        ("--dt", args.dt.is_some()),
        ("--base-amplitude", args.base_amplitude.is_some()),
        ("--base-frequency", args.base_frequency.is_some()),
        ("--base-phase", args.base_phase.is_some()),
        ("--base-height", args.base_height.is_some()),
        ("--kappa", args.kappa.is_some()),
        ("--mu", args.mu.is_some()),
        ("--en", args.en.is_some()),
        ("--kn", args.kn.is_some()),
        ("--diameter", args.diameter.is_some()),
        ("--gravity", args.gravity.is_some()),
    ]
    .into_iter()
    .filter_map(|(name, set)| set.then_some(name))
    .collect();
    if let Some(path) = scenario_path {
        if !given.is_empty() {
            return Err(format!(
                "inconsistent options: {} cannot be combined with the scenario file {} (it gives them); \
                 leave them out, or give --no-scenario to take everything from the options",
                given.join(", "),
                path.display()
            ));
        }
        return setup_from_scenario(&path);
    }
    let mut notes = Vec::new();
    let amplitude = args.base_amplitude.ok_or_else(|| {
        format!(
            "{}: no base information: give --scenario FILE, or --base-amplitude A (0 for a fixed base) \
             with --base-frequency F and --dt DT for a moving one",
            args.input.display()
        )
    })?;
    if !(amplitude >= 0.0 && amplitude.is_finite()) {
        return Err(format!("--base-amplitude = {amplitude}: must be a finite number >= 0"));
    }
    let phase = args.base_phase.unwrap_or(0.0);
    let height = args.base_height.unwrap_or(0.0);
    if !phase.is_finite() || !height.is_finite() {
        return Err("--base-phase and --base-height must be finite numbers".into());
    }
    let frequency = match (amplitude > 0.0, args.base_frequency) {
        (true, Some(f)) => positive("--base-frequency", f)?,
        (true, None) => {
            return Err(format!(
                "--base-amplitude = {amplitude} > 0 needs --base-frequency (the base's motion is \
                 z_b = A sin(2 pi f t + phase))"
            ));
        }
        (false, Some(f)) => {
            positive("--base-frequency", f)?;
            notes.push("--base-frequency is ignored: the base does not move (--base-amplitude 0)".into());
            0.0
        }
        (false, None) => 0.0,
    };
    let dt = args.dt.map(|dt| positive("--dt", dt)).transpose()?;
    let time = match (dt, amplitude > 0.0) {
        (Some(dt), _) => TimeMap::Constant(dt),
        (None, true) => TimeMap::FromDump,
        (None, false) => TimeMap::Unneeded,
    };
    let kappa = positive("--kappa", args.kappa.unwrap_or(0.75))?;
    let mu = positive("--mu", args.mu.unwrap_or(0.5))?;
    let en = args.en.unwrap_or(0.95);
    if !(en > 0.0 && en <= 1.0) {
        return Err(format!("--en = {en}: must be in (0, 1]"));
    }
    let kn = args.kn.map(|k| positive("--kn", k)).transpose()?;
    let diameter = positive("--diameter", args.diameter.unwrap_or(1.0))?;
    let gravity = positive("--gravity", args.gravity.unwrap_or(1.0))?;
    Ok(Setup {
        time,
        base: BaseMotion { height, amplitude, frequency, phase },
        kappa,
        mu,
        en,
        kn,
        gravity,
        read: ReadOptions { default_diameter: diameter, density: 6.0 / PI },
        scenario: None,
        scenario_box: None,
        notes,
    })
}

/// The scenario at `path` read without building it (its law, a motion or a boundary kind is
/// not one `dem` registers: `unknown` says which), with the contact time and the stages the
/// run's `summary.json` recorded; the base's motion loaded if it is of a built-in kind.
fn unregistered_setup(
    path: &Path,
    summary: Option<&Value>,
    unknown: &ScenarioError,
) -> Result<(dem_scenario::scenario::Scenario, String, f64, Vec<ResolvedStage>), String> {
    let source = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {source}: {e}"))?;
    let mut s = dem_scenario::scenario::parse_scenario(&text, &source, &[]).map_err(|e| e.to_string())?;
    s.resolve();
    if let Some(spec) = &mut s.base.motion {
        let motion = spec
            .load(&Registry::builtin(), path.parent(), "base.motion", &source)
            .map_err(|e| format!("{e}: dem analyze follows only a fixed or sinusoidal base so far"))?;
        s.base.built_motion = Some(motion);
    }
    let Some(summary) = summary else {
        return Err(format!("{unknown}; without the run's summary.json next to it, its time steps are unknown"));
    };
    let contact_time = summary["contact_time"].as_f64().unwrap_or(f64::NAN);
    let recorded = summary["stages"].as_array().map(Vec::as_slice).unwrap_or_default();
    let mut stages = Vec::with_capacity(recorded.len());
    for (k, st) in recorded.iter().enumerate() {
        let (Some(name), Some(dt)) = (st["name"].as_str(), st["dt"].as_f64()) else {
            return Err(format!("{unknown}; the run's summary.json has no name and dt for stage {k}"));
        };
        let steps = st["steps_done"].as_u64().or(st["steps"].as_u64()).unwrap_or(0);
        stages.push(ResolvedStage {
            name: name.to_string(),
            dt,
            steps,
            energy_every: 0,
            dump_every: 0,
            until_steady: false,
            max_steps: steps,
            rows_per_cycle: 1,
        });
    }
    if stages.is_empty() {
        return Err(format!("{unknown}; the run's summary.json lists no stages"));
    }
    Ok((s, source, contact_time, stages))
}

fn setup_from_scenario(path: &Path) -> Result<Setup, String> {
    let meta = open_regular(path, "a scenario file")?
        .metadata()
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    if meta.len() > MAX_SIDE_FILE_BYTES {
        return Err(format!(
            "{}: {} bytes, larger than the {MAX_SIDE_FILE_BYTES} bytes a scenario file may have",
            path.display(),
            meta.len()
        ));
    }
    let registry = Registry::builtin();
    let summary: Option<Value> =
        path.parent().and_then(|d| read_side_file(&d.join("summary.json"))).and_then(|t| serde_json::from_str(&t).ok());
    let mut notes = Vec::new();
    let (s, source, contact_time, stages) = match crate::load_scenario(Some(path), None, &[]) {
        Ok((s, source)) => {
            let (contact_time, stages) = registry.build_stages(&s, &source).map_err(|e| e.to_string())?;
            (s, source, contact_time, stages)
        }
        // A run of a law, motion or boundary kind registered by another program: the scenario
        // is read without building it, the stages as the run's summary.json recorded them.
        Err(dem_scenario::LoadError::Scenario(e @ ScenarioError::Unknown { .. })) => {
            let (s, source, contact_time, stages) = unregistered_setup(path, summary.as_ref(), &e)?;
            notes.push(format!("{e}: the time steps are read from the run's summary.json"));
            (s, source, contact_time, stages)
        }
        Err(e) => return Err(e.to_string()),
    };
    // A stage run `until_steady` lasted as long as the run's summary.json says.
    let mut stages = stages;
    for (k, st) in stages.iter_mut().enumerate() {
        if st.until_steady {
            match summary.as_ref().and_then(|v| v["stages"][k]["steps_done"].as_u64()) {
                Some(done) => st.steps = done,
                None => notes.push(format!(
                    "stage '{}' runs until steady but the run has no summary.json yet: its minimum length {} is assumed for the time of later frames",
                    st.name, st.steps
                )),
            }
        }
    }
    notes.insert(
        0,
        format!(
            "time steps from {source}: t_c = {contact_time} as `dem run` computes it, stage dt = {}",
            stages.iter().map(|st| format!("{} ({} steps)", st.dt, st.steps)).collect::<Vec<_>>().join(", ")
        ),
    );
    let en = match s.contact.restitution {
        Some(e) => e,
        None => {
            notes.push("the scenario gives the normal damping, not e_n: X uses the nominal e_n = 0.95".into());
            0.95
        }
    };
    if s.base.kappa.is_some_and(|k| k != s.contact.kappa) || s.base.mu.is_some_and(|m| m != s.contact.mu) {
        notes.push("the base's kappa or mu differ from the particles': psi1, psi2, X of base collisions use the particles' values".into());
    }
    let kn = if registry.contains(&s.contact.model) { registry.linear_stiffness(&s) } else { None };
    if kn.is_none() {
        let why = if registry.contains(&s.contact.model) {
            "has no linear normal spring"
        } else {
            "is not one dem registers, its linear stiffness unknown"
        };
        notes.push(format!(
            "contact.model = \"{}\" {why}: no contact part in the stress (kinetic only)",
            s.contact.model
        ));
    }
    let (amplitude, frequency, phase) = match s.base_wall_motion() {
        dem_core::WallMotion::Fixed => (0.0, 0.0, 0.0),
        dem_core::WallMotion::Sinusoidal { amplitude, frequency, phase } => (amplitude, frequency, phase),
        dem_core::WallMotion::Custom(_) => {
            return Err(format!(
                "{source}: the base moves by base.motion (not a vertical sinusoid); dem analyze follows only a fixed or sinusoidal base so far"
            ));
        }
    };
    Ok(Setup {
        time: TimeMap::of_stages(&stages),
        base: BaseMotion {
            height: s.base.height,
            amplitude,
            frequency: if amplitude > 0.0 { frequency } else { 0.0 },
            phase,
        },
        kappa: s.contact.kappa,
        mu: s.contact.mu,
        en,
        kn,
        gravity: s.gravity.g,
        read: ReadOptions { default_diameter: s.particles.diameter, density: s.particles.density },
        scenario: Some(source),
        scenario_box: Some([s.domain.lx, s.domain.ly]),
        notes,
    })
}

/// The dump files of `input`: the file itself, or the dumps of a run directory (`DIR/dumps/`,
/// else `DIR` itself): names ending in `.lammpstrj` or starting with `dump.`, hidden files
/// left out.
fn dump_files(input: &Path) -> Result<Vec<PathBuf>, String> {
    let meta = std::fs::metadata(input).map_err(|e| format!("cannot read {}: {e}", input.display()))?;
    if !meta.is_dir() {
        open_regular(input, "a dump")?;
        return Ok(vec![input.to_path_buf()]);
    }
    let dir = if input.join("dumps").is_dir() { input.join("dumps") } else { input.to_path_buf() };
    let entries = std::fs::read_dir(&dir).map_err(|e| format!("cannot read {}: {e}", dir.display()))?;
    let mut files = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| format!("cannot read {}: {e}", dir.display()))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') || !(name.ends_with(".lammpstrj") || name.starts_with("dump.")) {
            continue;
        }
        if entry.path().is_file() {
            files.push(entry.path());
        }
    }
    files.sort();
    if files.is_empty() {
        return Err(format!("{}: no dump files (*.lammpstrj or dump.*) in it", dir.display()));
    }
    Ok(files)
}

/// Calls `f` on every frame of `path`.
fn for_each_frame(
    path: &Path,
    read: ReadOptions,
    mut f: impl FnMut(usize, Frame) -> Result<(), String>,
) -> Result<(), String> {
    let file = open_regular(path, "a dump")?;
    for (k, frame) in DumpReader::new(BufReader::new(file), read).enumerate() {
        let frame = frame.map_err(|e| format!("{}: {e}", path.display()))?;
        f(k, frame)?;
    }
    Ok(())
}

/// What the first pass learns of a frame.
#[derive(Clone, Copy, Debug)]
struct FrameInfo {
    file: usize,
    index: usize,
    timestep: u64,
    time: f64,
    ke_trans: f64,
    max_height: f64,
}

/// The box of the frames: periodic cross-section and area.
#[derive(Clone, Copy, Debug, PartialEq)]
struct BoxInfo {
    lengths: [f64; 2],
    periodic: [bool; 2],
}

impl BoxInfo {
    /// `lx x ly (x, y; periodic in x and y)`, for messages.
    fn describe(&self) -> String {
        let axes: Vec<&str> = ["x", "y"].into_iter().zip(self.periodic).filter_map(|(a, p)| p.then_some(a)).collect();
        let periodic = if axes.is_empty() {
            "periodic in neither".to_string()
        } else {
            format!("periodic in {}", axes.join(" and "))
        };
        format!("{} x {} (x, y; {periodic})", short(self.lengths[0]), short(self.lengths[1]))
    }

    fn periodic_xy(&self) -> PeriodicXY {
        let l = |k: usize| if self.periodic[k] { self.lengths[k] } else { f64::INFINITY };
        PeriodicXY { lx: l(0), ly: l(1) }
    }
}

/// Reads the steady-state onset from `energy.csv` (`step`, `ke_trans`): (onset step, rows).
///
/// Every row (blank lines aside) must have the header's columns (more only where the last
/// column is `stage`, a name that may hold commas), a time step after the row before's and a
/// finite `ke_trans`; a bad row is an error naming the file and the line. Fields are never
/// quoted ([`CsvLines`]): `"0.5"` is not a number.
fn energy_onset(path: &Path) -> Result<(Option<u64>, usize), String> {
    let file = open_regular(path, "energy.csv")?;
    let mut lines = CsvLines::new(file);
    let at = |e: LineError| format!("{}: {e}", path.display());
    let header: Vec<String> = lines.header().map_err(at)?.unwrap_or_else(|| vec![String::new()]);
    let col = |name: &str| {
        header.iter().position(|h| h == name).ok_or_else(|| format!("{}: line 1: no `{name}` column", path.display()))
    };
    let (c_step, c_ke) = (col("step")?, col("ke_trans")?);
    let open_last = header.last().is_some_and(|h| h == "stage");
    let mut steps: Vec<u64> = Vec::new();
    let mut ke = Vec::new();
    while let Some((n, fields)) = lines.next_record().map_err(at)? {
        if matches!(fields[..], [only] if only.trim().is_empty()) {
            continue;
        }
        if fields.len() < header.len() || (fields.len() > header.len() && !open_last) {
            return Err(format!(
                "{}: line {n}: {} comma-separated fields, but the header (line 1) has {} columns",
                path.display(),
                fields.len(),
                header.len()
            ));
        }
        let step: u64 = fields[c_step].trim().parse().map_err(|_| {
            format!(
                "{}: line {n}: column `step` holds `{}`, not a time step (non-negative integer)",
                path.display(),
                excerpt(fields[c_step])
            )
        })?;
        let e: f64 = fields[c_ke].trim().parse().ok().filter(|e: &f64| e.is_finite()).ok_or_else(|| {
            format!(
                "{}: line {n}: column `ke_trans` holds `{}`, not a finite number",
                path.display(),
                excerpt(fields[c_ke])
            )
        })?;
        if let Some(&before) = steps.last()
            && step <= before
        {
            return Err(format!(
                "{}: line {n}: time step {step} is not after the step {before} of the row before: the rows must be in time order",
                path.display()
            ));
        }
        steps.push(step);
        ke.push(e);
    }
    let onset = steady_state_onset(&ke, &SteadyStateCriterion::new((ke.len() / 16).max(1)));
    Ok((onset.map(|i| steps[i]), ke.len()))
}

/// The start of `s`, for a message.
fn excerpt(s: &str) -> String {
    const MAX: usize = 40;
    if s.chars().count() > MAX { format!("{}...", s.chars().take(MAX).collect::<String>()) } else { s.to_string() }
}

/// Per-block values of the summary scalars.
const BLOCK_KEYS: [&str; 13] = [
    "ke_t",
    "ke_r",
    "ke_t_number_weighted",
    "ke_r_number_weighted",
    "s_x",
    "s_y",
    "s_z",
    "skew_vz_paper",
    "skew_vz_std",
    "s_omega_x",
    "s_omega_y",
    "s_omega_z",
    "cn_mean",
];

fn distribution_scalars(d: &VelocityDistributions) -> [f64; 8] {
    let s = d.variance();
    let so = d.rotational_variance();
    [s[0], s[1], s[2], d.skewness_paper()[2], d.skewness_standardised()[2], so[0], so[1], so[2]]
}

fn ke_scalars(profile: &[ProfileBin], h: f64) -> [f64; 4] {
    let a = height_averaged(profile, h);
    let w = number_weighted(profile, h);
    [
        a.map_or(f64::NAN, |k| k.translational),
        a.map_or(f64::NAN, |k| k.rotational),
        w.map_or(f64::NAN, |k| k.translational),
        w.map_or(f64::NAN, |k| k.rotational),
    ]
}

/// Accumulators of one block of frames.
struct Block {
    profile: ProfileAccumulator,
    distributions: VelocityDistributions,
    cn: CoordinationStatistics,
    frames: usize,
}

impl Block {
    fn new(config: ProfileConfig, u: f64) -> Self {
        Self {
            profile: ProfileAccumulator::new(ProfileConfig { samples_per_block: usize::MAX, ..config }),
            distributions: VelocityDistributions::new(u, DISTRIBUTION_RANGE, 1),
            cn: CoordinationStatistics::new(false),
            frames: 0,
        }
    }
}

/// A completed block: the parts of its profile the kinetic energies use (once h is known)
/// and its other scalars.
struct BlockResult {
    profile: Vec<KeBin>,
    scalars: [f64; 9],
}

/// What [`height_averaged`] and [`number_weighted`] read of a [`ProfileBin`].
#[derive(Clone, Copy, Debug)]
struct KeBin {
    height: f64,
    mean_count: f64,
    temperature: f64,
    rotational_temperature: f64,
}

impl KeBin {
    fn of(b: &ProfileBin) -> Self {
        Self {
            height: b.height,
            mean_count: b.mean_count,
            temperature: b.temperature,
            rotational_temperature: b.rotational_temperature,
        }
    }

    fn bin(&self) -> ProfileBin {
        ProfileBin {
            height: self.height,
            mean_count: self.mean_count,
            temperature: self.temperature,
            rotational_temperature: self.rotational_temperature,
            ..ProfileBin::default()
        }
    }
}

/// Runs `dem analyze`.
pub fn analyze(args: &AnalyzeArgs) -> Result<AnalyzeReport, String> {
    let files = dump_files(&args.input)?;
    let input_is_dir = args.input.is_dir();
    let mut setup = resolve_setup(args, input_is_dir)?;
    let out = match &args.out {
        Some(o) => o.clone(),
        None if input_is_dir => args.input.join("analysis"),
        None => {
            let stem = args.input.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            args.input.with_file_name(format!("{stem}-analysis"))
        }
    };
    let u = if setup.base.moves() { setup.base.peak_velocity() } else { 1.0 };
    if !(u > 0.0 && u.is_finite()) {
        return Err(format!(
            "the base's amplitude A = {} and frequency f = {} give the velocity scale u_b = 2 pi A f = {}: it must be a finite number > 0",
            short(setup.base.amplitude),
            short(setup.base.frequency),
            short(u)
        ));
    }
    if !setup.base.moves() {
        setup
            .notes
            .push("the base does not move: velocities are scaled by 1 (sqrt(g d)) instead of u_b = 2 pi A f".into());
    }
    let say = |m: String| {
        if !args.quiet {
            eprintln!("{m}");
        }
    };

    // Pass 1: time steps, box, heights, kinetic energies.
    let mut infos: Vec<FrameInfo> = Vec::new();
    let mut box_info: Option<BoxInfo> = None;
    let mut particle_count: Option<usize> = None;
    for (fi, path) in files.iter().enumerate() {
        for_each_frame(path, setup.read, |k, frame| {
            let l = frame.bounds.lengths();
            let b = BoxInfo { lengths: [l[0], l[1]], periodic: [frame.bounds.periodic[0], frame.bounds.periodic[1]] };
            if !(b.lengths[0] > 0.0 && b.lengths[1] > 0.0 && b.lengths[0].is_finite() && b.lengths[1].is_finite()) {
                return Err(format!(
                    "{}: the frame at time step {} has an empty or infinite box cross-section ({} x {})",
                    path.display(),
                    frame.timestep,
                    short(b.lengths[0]),
                    short(b.lengths[1])
                ));
            }
            match box_info {
                None => {
                    if let (Some([lx, ly]), Some(source)) = (setup.scenario_box, &setup.scenario) {
                        let same = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(b.abs());
                        if !same(b.lengths[0], lx) || !same(b.lengths[1], ly) {
                            return Err(format!(
                                "{}: the frame at time step {} has a box of {} x {} (x, y), but the scenario {source} has \
                                 box.lx = {}, box.ly = {}: the dumps are not of this scenario (give the right one with \
                                 --scenario, or --no-scenario and the options)",
                                path.display(),
                                frame.timestep,
                                short(b.lengths[0]),
                                short(b.lengths[1]),
                                short(lx),
                                short(ly)
                            ));
                        }
                    }
                    box_info = Some(b);
                }
                Some(first) if first != b => {
                    return Err(format!(
                        "{}: the frame at time step {} has a box of {} but the frames before it {}: the box must not change",
                        path.display(),
                        frame.timestep,
                        b.describe(),
                        first.describe()
                    ));
                }
                _ => {}
            }
            if frame.particles.is_empty() {
                return Err(format!("{}: the frame at time step {} has no atoms", path.display(), frame.timestep));
            }
            particle_count.get_or_insert(frame.particles.len());
            let time = setup.time.time(&frame, path)?;
            if !matches!(setup.time, TimeMap::Unneeded) && !time.is_finite() {
                let how = match &setup.time {
                    TimeMap::Constant(dt) => format!("time step x --dt {}", short(*dt)),
                    TimeMap::Stages(_) => "from the scenario's stages".to_string(),
                    TimeMap::FromDump | TimeMap::Unneeded => "from ITEM: TIME".to_string(),
                };
                return Err(format!(
                    "{}: the frame at time step {} has the time {} ({how}): not a finite number",
                    path.display(),
                    frame.timestep,
                    short(time)
                ));
            }
            let (zb, ub) = setup.base.at(time);
            if !(zb.is_finite() && ub.is_finite()) {
                return Err(format!(
                    "{}: the frame at time step {} (time {}) has a base height {} and velocity {}: not finite numbers \
                     (base amplitude {}, frequency {}, phase {})",
                    path.display(),
                    frame.timestep,
                    short(time),
                    short(zb),
                    short(ub),
                    short(setup.base.amplitude),
                    short(setup.base.frequency),
                    short(setup.base.phase)
                ));
            }
            let max_height = frame.particles.iter().map(|p| p.position.z - zb).fold(f64::NEG_INFINITY, f64::max);
            let ke_trans = EnergySample::measure(&frame.particles, u).ke_trans;
            infos.push(FrameInfo { file: fi, index: k, timestep: frame.timestep, time, ke_trans, max_height });
            Ok(())
        })?;
    }
    let (Some(box_info), Some(_)) = (box_info, particle_count) else {
        return Err(format!("{}: no frames (the dump files are empty)", args.input.display()));
    };
    // Order: files by their first time step (then by name), frames in file order; a frame at
    // the time step of the frame before is left out, one before it refused.
    let mut first_step: Vec<Option<u64>> = vec![None; files.len()];
    for i in &infos {
        first_step[i.file].get_or_insert(i.timestep);
    }
    let mut file_order: Vec<usize> = (0..files.len()).filter(|&f| first_step[f].is_some()).collect();
    file_order.sort_by_key(|&f| first_step[f]);
    let mut by_file: Vec<Vec<FrameInfo>> = vec![Vec::new(); files.len()];
    for i in &infos {
        by_file[i.file].push(*i);
    }
    drop(infos);
    let mut ordered: Vec<FrameInfo> = Vec::new();
    let mut repeats: Vec<FrameInfo> = Vec::new();
    for &f in &file_order {
        for i in &by_file[f] {
            match ordered.last() {
                Some(last) if i.timestep == last.timestep => repeats.push(*i),
                Some(last) if i.timestep < last.timestep => {
                    return Err(if last.file == i.file {
                        format!(
                            "{}: frame {} is at time step {}, before the time step {} of the frame before it: \
                             the frames of a dump must be in time order",
                            files[f].display(),
                            i.index + 1,
                            i.timestep,
                            last.timestep
                        )
                    } else {
                        format!(
                            "{}: frame {} is at time step {}, before the time step {} of the frame before it in {}: \
                             the dump files overlap in time (dumps of two runs in one directory?)",
                            files[f].display(),
                            i.index + 1,
                            i.timestep,
                            last.timestep,
                            files[last.file].display()
                        )
                    });
                }
                _ => ordered.push(*i),
            }
        }
    }
    drop(by_file);
    if let Some(first) = repeats.first() {
        let note = format!(
            "{} frame(s) at the time step of the frame before were left out (the first: frame {} of {}, time step {})",
            repeats.len(),
            first.index + 1,
            files[first.file].display(),
            first.timestep
        );
        say(format!("warning: {note}"));
        setup.notes.push(note);
    }
    let frames_total = ordered.len();

    // Steady state.
    let energy_csv = input_is_dir.then(|| args.input.join("energy.csv")).filter(|p| p.is_file());
    let (onset, steady_source) = match &energy_csv {
        Some(path) => {
            let (onset, rows) = energy_onset(path)?;
            (onset, format!("energy.csv (ke_trans, {rows} rows, blocks of {} rows)", (rows / 16).max(1)))
        }
        None => {
            let ke: Vec<f64> = ordered.iter().map(|i| i.ke_trans).collect();
            let len = (ke.len() / 16).max(1);
            (
                steady_state_onset(&ke, &SteadyStateCriterion::new(len)).map(|k| ordered[k].timestep),
                format!("per-frame ke_trans of the dumps ({} frames, blocks of {len})", ke.len()),
            )
        }
    };
    let mut production: Vec<FrameInfo> = match onset {
        Some(step) => ordered.iter().copied().filter(|i| i.timestep >= step).collect(),
        None => {
            setup
                .notes
                .push(format!("steady state not reached by the criterion on {steady_source}: all frames are used"));
            ordered.clone()
        }
    };
    if production.is_empty() {
        setup.notes.push("no frame at or after the steady-state step: all frames are used".into());
        production = ordered.clone();
    }
    let n_prod = production.len();

    // Block length.
    let block_frames = match args.block_frames {
        Some(b) => b,
        None => {
            let span = production.last().map(|l| l.time).unwrap_or(0.0) - production[0].time;
            let spacing = if n_prod > 1 { span / (n_prod - 1) as f64 } else { f64::NAN };
            let per_ten_cycles = 10.0 / (setup.base.frequency * spacing);
            if setup.base.moves()
                && per_ten_cycles.is_finite()
                && per_ten_cycles > 0.0
                && n_prod as f64 >= 4.0 * per_ten_cycles.ceil()
            {
                per_ten_cycles.ceil() as usize
            } else {
                let b = (n_prod / 8).max(1);
                setup.notes.push(if setup.base.moves() {
                    format!(
                        "blocks of {b} frames (an eighth of the production frames): fewer than 40 base cycles were sampled, \
                         so blocks are shorter than the 10 cycles docs/physics.md section 7.4 advises and the errors may be underestimated"
                    )
                } else {
                    format!(
                        "blocks of {b} frames (an eighth of the production frames; the base does not move, so there is no cycle \
                         to block by): the errors are underestimated if the frames are correlated over longer than a block"
                    )
                });
                b
            }
        }
    };

    // Profile bins up to the highest centre.
    let highest = production.iter().copied().max_by(|a, b| a.max_height.total_cmp(&b.max_height));
    let max_height = production.iter().map(|i| i.max_height).fold(0.0, f64::max);
    let bins_needed = (max_height / args.bin_width).floor() + 1.0;
    if bins_needed.is_nan() || bins_needed > MAX_PROFILE_BINS as f64 {
        let at =
            highest.map_or(String::new(), |h| format!(" (time step {} of {})", h.timestep, files[h.file].display()));
        return Err(format!(
            "--bin-width = {}: the profile would need {} bins up to the highest particle, h = {} above the base{at}; \
             allowed at most {MAX_PROFILE_BINS} bins, i.e. --bin-width > {}",
            short(args.bin_width),
            short(bins_needed),
            short(max_height),
            short(max_height / MAX_PROFILE_BINS as f64)
        ));
    }
    let bin_count = bins_needed as usize;
    let complete_blocks = n_prod / block_frames;
    let default_blocks = if args.block_frames.is_some() { "" } else { " (the default)" };
    let work = (3 * complete_blocks as u128 + 1) * (bin_count as u128 * (bin_count as u128).saturating_sub(1) / 2);
    if work > MAX_PROFILE_WORK {
        return Err(format!(
            "--bin-width = {} with --block-frames = {block_frames}{default_blocks}: {bin_count} profile bins and \
             {complete_blocks} blocks of the {n_prod} production frames need {} evaluations of the profile of \
             {} sums each (the weight above each bin), {work} in all; allowed at most {MAX_PROFILE_WORK}: give a larger \
             --bin-width or --block-frames",
            short(args.bin_width),
            3 * complete_blocks as u128 + 1,
            bin_count as u128 * (bin_count as u128).saturating_sub(1) / 2
        ));
    }
    if complete_blocks.saturating_mul(bin_count) > MAX_BLOCK_BIN_VALUES {
        let max_blocks = MAX_BLOCK_BIN_VALUES / bin_count;
        return Err(format!(
            "--block-frames = {block_frames}{default_blocks}: {complete_blocks} blocks of the {n_prod} production frames x \
             {bin_count} profile bins (--bin-width = {}) = {} per-block values for the errors; allowed at most \
             {MAX_BLOCK_BIN_VALUES}: give --block-frames >= {} or a larger --bin-width",
            short(args.bin_width),
            complete_blocks as u128 * bin_count as u128,
            n_prod / (max_blocks + 1) + 1
        ));
    }
    let area = box_info.lengths[0] * box_info.lengths[1];
    let config = ProfileConfig {
        bin_width: args.bin_width,
        bin_count,
        area,
        base_peak_velocity: u,
        gravity: setup.gravity,
        samples_per_block: block_frames,
        phase_bins: 1,
        volume_fraction: Default::default(),
        contact_assignment: Default::default(),
    };

    // Pass 2: statistics over the production frames.
    let periodic = box_info.periodic_xy();
    let mut profile = ProfileAccumulator::new(config);
    let mut distributions = VelocityDistributions::new(u, DISTRIBUTION_RANGE, DISTRIBUTION_BINS);
    let mut cn = CoordinationStatistics::new(false);
    let mut detector = PosthocDetector::new(PosthocConfig {
        periodic,
        epsilon: args.epsilon,
        base: true,
        kappa: setup.kappa,
        mu: setup.mu,
        restitution: setup.en,
    });
    let mut block = Block::new(config, u);
    let mut blocks: Vec<BlockResult> = Vec::new();
    let mut contacts: Vec<ProfileContact> = Vec::new();
    let mut use_frame = vec![Vec::new(); files.len()];
    for i in &production {
        let v = &mut use_frame[i.file];
        if v.len() <= i.index {
            v.resize(i.index + 1, None);
        }
        v[i.index] = Some(i.time);
    }
    say(format!(
        "{}: {frames_total} frames, {n_prod} used (from step {}), blocks of {block_frames} frames",
        args.input.display(),
        production[0].timestep
    ));
    for &f in &file_order {
        if use_frame[f].iter().all(Option::is_none) {
            continue;
        }
        for_each_frame(&files[f], setup.read, |k, frame| {
            let Some(Some(time)) = use_frame[f].get(k).copied() else { return Ok(()) };
            let ps = &frame.particles;
            let (zb, ub) = setup.base.at(time);
            let base = BaseState { z: zb, velocity: ub };
            // Coordination first: it bounds the pairs the contact and collision lists hold.
            let c = coordination_numbers(ps, &CoordinationOptions { periodic, base: Some(zb), lid: None });
            let overlaps: u64 = c.particle.iter().map(|&k| u64::from(k)).sum();
            if overlaps > (MAX_OVERLAPS_PER_ATOM * ps.len()) as u64 {
                return Err(format!(
                    "{}: the frame at time step {} has {} overlapping pairs among its {} atoms, {} overlapping \
                     neighbours per atom on average (allowed at most {MAX_OVERLAPS_PER_ATOM}): the positions or the \
                     sizes (radius column, --diameter or the scenario's diameter) are not those of a granular bed",
                    files[f].display(),
                    frame.timestep,
                    overlaps / 2,
                    ps.len(),
                    short(overlaps as f64 / ps.len() as f64)
                ));
            }
            contacts.clear();
            if let Some(kn) = setup.kn {
                for_each_pair_within(ps, periodic, 0.0, |a, b, r| {
                    let dist = r.norm();
                    if dist > 0.0 {
                        let n: Vec3 = r / dist;
                        let overlap = ps[a].radius + ps[b].radius - dist;
                        contacts.push(ProfileContact {
                            start_z: ps[a].position.z,
                            point_z: ps[a].position.z + (ps[a].radius - 0.5 * overlap) * n.z,
                            branch: r,
                            force: n * (kn * overlap),
                        });
                    }
                });
            }
            let phase = setup.base.cycle_phase(time);
            profile.add_sample(ps, base, phase, &contacts);
            block.profile.add_sample(ps, base, phase, &contacts);
            distributions.add_particles(ps);
            block.distributions.add_particles(ps);
            cn.add(&c);
            block.cn.add(&c);
            detector.push(&PosthocFrame { timestep: frame.timestep, particles: ps, base_z: zb, base_velocity: ub });
            block.frames += 1;
            if block.frames == block_frames {
                let d = distribution_scalars(&block.distributions);
                let mut scalars = [0.0; 9];
                scalars[..8].copy_from_slice(&d);
                scalars[8] = block.cn.mean();
                blocks.push(BlockResult { profile: block.profile.profile().iter().map(KeBin::of).collect(), scalars });
                block = Block::new(config, u);
            }
            Ok(())
        })?;
    }
    let records = detector.finish();
    let bins = profile.profile();

    // KE height.
    let top = bin_count as f64 * args.bin_width;
    let (ke_height, ke_height_source) = match args.ke_height {
        Some(h) => (h, "given with --ke-height".to_string()),
        None => match height_where_dilute(&bins, DILUTE_PHI) {
            Some(h) if h > 0.0 => (h, format!("where phi first falls below {DILUTE_PHI} above the densest bin")),
            _ => (top, format!("the top of the profile (phi never falls below {DILUTE_PHI} above the densest bin)")),
        },
    };

    // Scalars with block errors.
    let mut all = [0.0; 13];
    all[..4].copy_from_slice(&ke_scalars(&bins, ke_height));
    all[4..12].copy_from_slice(&distribution_scalars(&distributions));
    all[12] = cn.mean();
    let mut errors = [RunningStats::default(); 13];
    let mut block_bins: Vec<ProfileBin> = Vec::with_capacity(bin_count);
    for b in &blocks {
        block_bins.clear();
        block_bins.extend(b.profile.iter().map(KeBin::bin));
        let ke = ke_scalars(&block_bins, ke_height);
        for (k, v) in ke.iter().chain(b.scalars.iter()).enumerate() {
            if v.is_finite() {
                errors[k].push(*v);
            }
        }
    }
    let mut notes = std::mem::take(&mut setup.notes);
    if blocks.len() < 2 {
        notes.push(format!(
            "only {} complete block(s) of {block_frames} frames: the standard errors (`_err`) are null",
            blocks.len()
        ));
    }
    notes.push(
        "steady_state_step, ke_height, n_collisions and the other counts are exact or chosen values, not averages: their `_err` is null".into(),
    );

    // Files.
    std::fs::create_dir_all(&out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let mut written = Vec::new();
    let mut write = |name: &str, bytes: &[u8]| -> Result<(), String> {
        let path = out.join(name);
        atomic_write(&path, bytes).map_err(|e| e.to_string())?;
        written.push(path);
        Ok(())
    };
    write("profiles.csv", profiles_csv(&bins).as_bytes())?;
    write("distributions.csv", distributions_csv(&distributions).as_bytes())?;
    write("collisions.csv", collisions_csv(&records).as_bytes())?;
    let first_used = production[0].timestep;
    let mut frames_csv = format!("{FRAMES_HEADER}\n");
    for i in &ordered {
        let (zb, ub) = setup.base.at(i.time);
        let _ = writeln!(frames_csv, "{},{},{zb},{ub},{},{}", i.timestep, i.time, i.ke_trans, i.timestep >= first_used);
    }
    write("frames.csv", frames_csv.as_bytes())?;

    let (below, above) = distributions
        .translational
        .iter()
        .chain(distributions.rotational.iter())
        .fold((0u64, 0u64), |(b, a), h| (b + h.outside().0, a + h.outside().1));
    if below + above > 0 {
        notes.push(format!(
            "{} of the component samples lie outside [-{DISTRIBUTION_RANGE}, {DISTRIBUTION_RANGE}) and are left out of distributions.csv (not of the moments)",
            below + above
        ));
    }
    let cn_distribution: Vec<Value> = cn
        .colliding_distribution()
        .iter()
        .enumerate()
        .skip(1)
        .map(|(k, p)| json!({ "k": k, "p": finite(*p) }))
        .collect();
    let n_binary = records.iter().filter(|r| r.binary).count();
    let n_base = records.iter().filter(|r| matches!(r.i, Body::Wall(_))).count();
    let mut summary = Map::new();
    let mut put = |k: &str, v: Value| {
        summary.insert(k.to_string(), v);
    };
    for (k, key) in BLOCK_KEYS.iter().enumerate() {
        put(key, finite(all[k]));
        let e = if blocks.len() >= 2 { errors[k].std_error() } else { f64::NAN };
        put(&format!("{key}_err"), finite(e));
    }
    put("ke_height", json!(ke_height));
    put("ke_height_err", Value::Null);
    put(
        "ke_definition",
        json!(format!(
            "height-averaged over 0 < h < ke_height = {ke_height} ({ke_height_source}): KE_T = (1/h) int T dz, \
             KE_R = (1/h) int T_R dz (the seed's form), T = <|V'|^2>/2, T_R = (2I/(m d^2)) <|Omega'|^2>, \
             fluctuations about the bin means, in m u_b^2 per particle; empty bins count as zero"
        )),
    );
    put(
        "ke_number_weighted_definition",
        json!(
            "number-weighted over the bins below ke_height: sum <n_b> T_b / sum <n_b> (fluctuating KE per particle, m u_b^2)"
        ),
    );
    put("s_definition", json!("S_a = var(V_a) over every particle of every production frame, V = v/u_b (1/N_s)"));
    put("s_omega_definition", json!("S^Omega_a = d^2 var(omega_a)/u_b^2 = 4 var(Omega_a), Omega = d omega/(2 u_b)"));
    put(
        "skew_vz_paper_definition",
        json!("third central moment of V_z, (N_s u_b^3)^-1 sum (v_z - mean)^3 (the seed's printed form)"),
    );
    put("skew_vz_std_definition", json!("standardised skewness m3/m2^(3/2) of V_z"));
    put(
        "cn_definition",
        json!(
            "mean over particles and production frames of the number of particles j with |r_ij| < R_i + R_j (base contacts not counted)"
        ),
    );
    put("cn_distribution", Value::Array(cn_distribution));
    put("cn_distribution_definition", json!("P(CN = k), k >= 1, over the particle samples with CN >= 1"));
    let in_run = if input_is_dir { in_run_regimes(&args.input.join("collisions.csv")) } else { None };
    match &in_run {
        Some((fractions, n)) => {
            put(
                "regime_fractions",
                json!(fractions.iter().map(|(k, v)| (k.clone(), json!(v.0))).collect::<Map<_, _>>()),
            );
            put(
                "regime_fractions_err",
                json!(fractions.iter().map(|(k, v)| (k.clone(), json!(v.1))).collect::<Map<_, _>>()),
            );
            put(
                "regime_definition",
                json!(format!(
                    "from the run's in-run collision tracking (collisions.csv of the run directory, force-history classification): fractions of its {n} binary collisions, binomial standard errors sqrt(p(1-p)/n); the collisions detected in the dumps are not classified"
                )),
            );
        }
        None => {
            put(
                "regime_fractions",
                json!({ "unclassified": if records.is_empty() { Value::Null } else { json!(1.0) } }),
            );
            put("regime_fractions_err", json!({ "unclassified": Value::Null }));
            put(
                "regime_definition",
                json!(
                    "collisions detected in dumps cannot be classified (no force history): every one is `unclassified`"
                ),
            );
        }
    }
    put("n_collisions", json!(records.len()));
    put("n_collisions_err", Value::Null);
    put("n_collisions_binary", json!(n_binary));
    put("n_collisions_base", json!(n_base));
    put("steady_state_step", onset.map_or(Value::Null, |s| json!(s)));
    put("steady_state_step_err", Value::Null);
    put("steady_state_source", json!(steady_source));
    put("frames_total", json!(frames_total));
    put("frames_used", json!(n_prod));
    put("block_frames", json!(block_frames));
    put("blocks", json!(blocks.len()));
    put(
        "error_method",
        json!(format!(
            "block averaging over the production frames: blocks of {block_frames} consecutive frames, the quantity computed from each \
             complete block, standard deviation of the block values over sqrt(blocks); the means use every production frame"
        )),
    );
    put("velocity_scale", json!(u));
    put("velocity_unit", json!(if setup.base.moves() { "u_b = 2 pi A f" } else { "sqrt(g d) (fixed base)" }));
    put(
        "sigma_zz_definition",
        json!(
            "moving-plane form: kinetic flux sum m v_z (v_z - u_base)/V_b plus the contact virial; sigma_zz_paper: bin-mean kinetic part sum m v_z'^2/V_b"
        ),
    );
    put(
        "stress_contact_part",
        json!(match setup.kn {
            Some(kn) => format!(
                "pair contacts only, F = k_n delta r_hat with k_n = {kn} reconstructed from the overlaps (dumps carry no forces: no dashpot, no tangential force, no base contacts)"
            ),
            None =>
                "none: kinetic stress only (no k_n; give --kn or an LSD scenario for the normal elastic contact part)"
                    .into(),
        }),
    );
    put(
        "base",
        json!({
            "height": setup.base.height,
            "amplitude": setup.base.amplitude,
            "frequency": setup.base.frequency,
            "phase": setup.base.phase,
        }),
    );
    put("time_source", json!(setup.time.describe()));
    put("scenario", setup.scenario.as_ref().map_or(Value::Null, |s| json!(s)));
    put("kappa", json!(setup.kappa));
    put("mu", json!(setup.mu));
    put("e_n", json!(setup.en));
    put("gravity", json!(setup.gravity));
    put("bin_width", json!(args.bin_width));
    put("box", json!({ "lx": box_info.lengths[0], "ly": box_info.lengths[1] }));

    // Figures.
    let theory = RegimeTheory { kappa: setup.kappa, e: setup.en };
    let mut figures: Vec<(Figure, &str)> = profile_figures(&bins);
    figures.extend(distribution_figures(&distributions));
    match collision_figures(&records, &theory, setup.mu) {
        Some(f) => figures.extend(f),
        None => notes.push("no collision with finite X > 0: the beta-X and psi2-psi1 figures are not drawn".into()),
    }
    let cn_points: Vec<(f64, f64)> =
        cn.colliding_distribution().iter().enumerate().skip(1).map(|(k, &p)| (k as f64, p)).collect();
    if cn_points.is_empty() {
        notes.push("no particle with CN >= 1: the CN distribution figure is not drawn".into());
    } else {
        figures.push((
            Figure {
                title: "coordination number of colliding particles".into(),
                x_label: "CN".into(),
                y_label: "P(CN = k | CN >= 1)".into(),
                y_range: Some((0.0, 1.05)),
                series: vec![Series::new("P(CN = k)", SeriesKind::LineAndMarkers, cn_points)],
                ..Figure::default()
            },
            "cn_distribution",
        ));
    }
    if let Some((fractions, n)) = &in_run {
        let points: Vec<(f64, f64)> = fractions.values().enumerate().map(|(k, v)| (k as f64, v.0)).collect();
        let names: Vec<String> = fractions.keys().enumerate().map(|(k, name)| format!("{k} = {name}")).collect();
        figures.push((
            Figure {
                title: format!("regime fractions of {n} binary collisions (in-run tracking)"),
                x_label: format!("regime ({})", names.join(", ")),
                y_label: "fraction of binary collisions".into(),
                x_range: Some((-0.5, fractions.len() as f64 - 0.5)),
                y_range: Some((0.0, 1.05)),
                series: vec![Series::markers("fraction", points)],
                ..Figure::default()
            },
            "regime_fractions",
        ));
    } else if records.is_empty() {
        notes.push("no collisions: the regime fractions figure is not drawn".into());
    } else {
        figures.push((
            Figure {
                title: "regime fractions (post-hoc detection: no force history, all unclassified)".into(),
                x_label: "regime (0 = unclassified)".into(),
                y_label: "fraction of collisions".into(),
                x_range: Some((-1.0, 1.0)),
                y_range: Some((0.0, 1.05)),
                series: vec![Series::markers("unclassified", vec![(0.0, 1.0)])],
                ..Figure::default()
            },
            "regime_fractions",
        ));
    }
    let names: Vec<String> = figures.iter().map(|(_, n)| n.to_string()).collect();
    put("figures", json!(names));
    put("notes", json!(notes));
    let json = serde_json::to_string_pretty(&Value::Object(summary)).map_err(|e| e.to_string())?;
    write("summary.json", json.as_bytes())?;
    for (fig, name) in &figures {
        let (png, svg) = write_figure(fig, &out.join(name))
            .map_err(|e| format!("{e} (the CSV and JSON files in {} were written)", out.display()))?;
        written.push(png);
        written.push(svg);
    }
    say(format!("{} collisions; outputs in {}", records.len(), out.display()));
    Ok(AnalyzeReport { out, frames: (frames_total, n_prod), collisions: records.len(), files: written })
}

/// A JSON number, or null when not finite.
fn finite(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

/// Header of `frames.csv`: one row per frame read, in time order; `ke_trans` in the units of
/// `energy.csv` (m u² per particle), `used` whether the statistics use it.
pub const FRAMES_HEADER: &str = "step,time,base_z,base_velocity,ke_trans,used";

/// Fraction and standard error per regime name.
type RegimeFractions = std::collections::BTreeMap<String, (f64, f64)>;

/// Regime fractions (and binomial standard errors) of the binary collisions in an in-run
/// `collisions.csv` (`dem run`'s tracking), or `None` if there is none or none is classified.
fn in_run_regimes(path: &Path) -> Option<(RegimeFractions, usize)> {
    let meta = std::fs::metadata(path).ok()?;
    if !meta.is_file() {
        return None;
    }
    let mut lines = CsvLines::new(std::fs::File::open(path).ok()?);
    let header = lines.header().ok()??;
    let (binary, regime) = (header.iter().position(|h| h == "binary")?, header.iter().position(|h| h == "regime")?);
    let mut counts: std::collections::BTreeMap<String, usize> = std::collections::BTreeMap::new();
    let mut n = 0;
    while let Some((_, cells)) = lines.next_record().ok()? {
        if cells.get(binary) == Some(&"true") && cells.get(regime).is_some_and(|r| *r != "unclassified") {
            *counts.entry(cells[regime].to_string()).or_insert(0) += 1;
            n += 1;
        }
    }
    (n > 0).then(|| {
        let fractions = counts
            .into_iter()
            .map(|(k, c)| {
                let p = c as f64 / n as f64;
                (k, (p, (p * (1.0 - p) / n as f64).sqrt()))
            })
            .collect();
        (fractions, n)
    })
}

fn collisions_csv(records: &[CollisionRecord]) -> String {
    let mut s = format!("{COLLISIONS_HEADER}\n");
    for r in records {
        s.push_str(&collision_row(r, "unclassified", &[]));
    }
    s
}

fn profile_figures(bins: &[ProfileBin]) -> Vec<(Figure, &'static str)> {
    let col = |f: fn(&ProfileBin) -> f64| bins.iter().map(|b| (b.height, f(b))).collect::<Vec<_>>();
    let line = |label: &str, f: fn(&ProfileBin) -> f64, c: usize| {
        Series::new(label, SeriesKind::LineAndMarkers, col(f)).with_color(c)
    };
    let h = "h (d, above the base)";
    vec![
        (
            Figure {
                title: "volume fraction".into(),
                x_label: h.into(),
                y_label: "phi".into(),
                series: vec![line("phi", |b| b.volume_fraction, 0)],
                ..Figure::default()
            },
            "profile_phi",
        ),
        (
            Figure {
                title: "granular temperatures".into(),
                x_label: h.into(),
                y_label: "T, T_R (m u_b^2)".into(),
                series: vec![line("T", |b| b.temperature, 0), line("T_R", |b| b.rotational_temperature, 1)],
                ..Figure::default()
            },
            "profile_temperature",
        ),
        (
            Figure {
                title: "stress and weight above".into(),
                x_label: h.into(),
                y_label: "stress (m g / d^2)".into(),
                series: vec![
                    line("p = tr sigma / 3", |b| b.pressure, 0),
                    line("sigma_zz (moving plane)", |b| b.sigma_zz, 1),
                    line("sigma_zz (paper, bin mean)", |b| b.sigma_zz_paper, 2),
                    Series::dashed("weight above", col(|b| b.weight_above)).with_color(7),
                ],
                ..Figure::default()
            },
            "profile_pressure",
        ),
    ]
}

fn distribution_figures(d: &VelocityDistributions) -> Vec<(Figure, &'static str)> {
    let series = |hs: &[dem_analysis::distributions::Histogram; 3], names: [&str; 3]| {
        hs.iter()
            .zip(names)
            .enumerate()
            .map(|(k, (h, n))| Series::line(n, h.centres().into_iter().zip(h.density()).collect()).with_color(k))
            .collect::<Vec<_>>()
    };
    vec![
        (
            Figure {
                title: "velocity distributions".into(),
                x_label: "V = v / u_b".into(),
                y_label: "probability density".into(),
                series: series(&d.translational, ["V_x", "V_y", "V_z"]),
                ..Figure::default()
            },
            "velocity_distributions",
        ),
        (
            Figure {
                title: "angular velocity distributions".into(),
                x_label: "Omega = d omega / (2 u_b)".into(),
                y_label: "probability density".into(),
                series: series(&d.rotational, ["Omega_x", "Omega_y", "Omega_z"]),
                ..Figure::default()
            },
            "angular_velocity_distributions",
        ),
    ]
}

/// Selects the collisions of one series of a figure.
type RecordFilter = fn(&CollisionRecord) -> bool;

/// The β–X and ψ₂–ψ₁ scatter figures with the theory lines; `None` if no collision has a
/// finite X > 0.
fn collision_figures(
    records: &[CollisionRecord],
    theory: &RegimeTheory,
    mu: f64,
) -> Option<Vec<(Figure, &'static str)>> {
    let usable: Vec<&CollisionRecord> =
        records.iter().filter(|r| r.quantities.x.is_finite() && r.quantities.x > 0.0).collect();
    if usable.is_empty() {
        return None;
    }
    let (x_lo, x_hi) =
        usable.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), r| (lo.min(r.quantities.x), hi.max(r.quantities.x)));
    let xs = log_space(x_lo, x_hi.max(x_lo * 1.0001), 400);
    let groups: [(&str, RecordFilter); 3] = [
        ("pair, binary", |r| r.binary && matches!(r.i, Body::Particle(_))),
        ("pair, not binary", |r| !r.binary && matches!(r.i, Body::Particle(_))),
        ("base", |r| matches!(r.i, Body::Wall(_))),
    ];
    let mut beta = Vec::new();
    let mut psi = Vec::new();
    for (k, (label, keep)) in groups.iter().enumerate() {
        let of: Vec<&&CollisionRecord> = usable.iter().filter(|r| keep(r)).collect();
        if of.is_empty() {
            continue;
        }
        beta.push(
            Series::markers(*label, of.iter().map(|r| (r.quantities.x, r.quantities.beta)).collect()).with_color(k),
        );
        psi.push(
            Series::markers(*label, of.iter().map(|r| (r.quantities.psi1, r.quantities.psi2)).collect()).with_color(k),
        );
    }
    beta.push(Series::dashed("sliding: beta = -1 + X", RegimeTheory::sliding_line(&xs)).with_color(7));
    let psi_lo = usable.iter().map(|r| r.quantities.psi1).filter(|p| *p > 0.0).fold(f64::INFINITY, f64::min);
    let psi_hi = usable.iter().map(|r| r.quantities.psi1).filter(|p| p.is_finite()).fold(0.0, f64::max);
    let start = theory.gross_sliding_boundary().unwrap_or(1.0).max(psi_lo);
    if psi_hi > start && start.is_finite() {
        psi.push(
            Series::dashed(
                "gross sliding: psi2 = psi1 - 2 chi (1+e)",
                theory.gross_sliding_line(&log_space(start, psi_hi, 200)),
            )
            .with_color(7),
        );
    }
    if theory.is_two_sevenths() {
        beta.push(
            Series::line(
                "kappa = 2/7, e = 1 closed form",
                xs.iter().map(|&x| (x, RegimeTheory::two_sevenths_beta(theory.x_of_psi1(x)))).collect(),
            )
            .with_color(8),
        );
    }
    let mut beta_lines = vec![(theory.x_of_psi1(1.0), "psi1 = 1".to_string())];
    let mut psi_lines = vec![(1.0, "psi1 = 1".to_string())];
    if let Some(b) = theory.gross_sliding_boundary() {
        beta_lines.push((theory.x_of_psi1(b), "psi1 = 4 chi - 1".to_string()));
        psi_lines.push((b, "psi1 = 4 chi - 1".to_string()));
    }
    let caption =
        format!("kappa {:.3}, mu {mu}, e_n {:.3}, {} collisions from dumps", theory.kappa, theory.e, usable.len());
    Some(vec![
        (
            Figure {
                title: format!("beta against X: {caption}"),
                x_label: "X = 3.5 mu (1 + e_n) v_n / v_s".into(),
                y_label: "beta".into(),
                log_x: true,
                y_range: Some((-1.05, 1.05)),
                series: beta,
                vertical_lines: beta_lines,
                legend: LegendPosition::LowerRight,
                ..Figure::default()
            },
            "collisions_beta_x",
        ),
        (
            Figure {
                title: format!("psi2 against psi1: {caption}"),
                x_label: "psi1 = kappa v_s / (mu v_n)".into(),
                y_label: "psi2 = -beta psi1".into(),
                log_x: true,
                series: psi,
                vertical_lines: psi_lines,
                legend: LegendPosition::UpperLeft,
                ..Figure::default()
            },
            "collisions_psi2_psi1",
        ),
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stage_time_map() {
        let stages = vec![
            ResolvedStage {
                name: "a".into(),
                dt: 0.1,
                steps: 10,
                energy_every: 0,
                dump_every: 0,
                until_steady: false,
                max_steps: 10,
                rows_per_cycle: 1,
            },
            ResolvedStage {
                name: "b".into(),
                dt: 0.01,
                steps: 100,
                energy_every: 0,
                dump_every: 0,
                until_steady: false,
                max_steps: 100,
                rows_per_cycle: 1,
            },
        ];
        let map = TimeMap::of_stages(&stages);
        let frame = |step| Frame {
            timestep: step,
            time: None,
            bounds: dem_analysis::dump::BoxBounds { lo: [0.0; 3], hi: [1.0; 3], periodic: [true, true, false] },
            particles: Vec::new(),
        };
        let p = Path::new("x");
        assert!((map.time(&frame(5), p).unwrap() - 0.5).abs() < 1e-12);
        assert!((map.time(&frame(10), p).unwrap() - 1.0).abs() < 1e-12);
        assert!((map.time(&frame(60), p).unwrap() - 1.5).abs() < 1e-12);
        assert!((map.time(&frame(210), p).unwrap() - 3.0).abs() < 1e-12);
        assert!(TimeMap::FromDump.time(&frame(1), p).is_err());
    }

    #[test]
    fn base_motion() {
        let b = BaseMotion { height: 1.0, amplitude: 0.5, frequency: 2.0, phase: -std::f64::consts::FRAC_PI_2 };
        let (z, v) = b.at(0.0);
        assert!((z - 0.5).abs() < 1e-12 && v.abs() < 1e-12);
        assert!((b.peak_velocity() - TAU).abs() < 1e-12);
        let still = BaseMotion { height: 2.0, amplitude: 0.0, frequency: 0.0, phase: 0.0 };
        assert_eq!(still.at(f64::NAN), (2.0, 0.0));
    }

    /// `text` written as `name` in a scratch folder of this test process.
    fn side_file(name: &str, text: &[u8]) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("dem-analyze-csv-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path
    }

    /// Steps and `ke_trans` by the header's names, across blank lines and `\r\n`; a `stage`
    /// last may hold more fields. Four rows are fewer than the 8 blocks a steady tail needs:
    /// no onset.
    #[test]
    fn energy_onset_reads_the_columns_by_name() {
        let text = "ke_trans,x,step,stage\r\n2,a,0,s\r\n\r\n  \n2,b,10,s,t\n2, c ,20, 30 \n2,d,30,s";
        let path = side_file("energy-good.csv", text.as_bytes());
        assert_eq!(energy_onset(&path).unwrap(), (None, 4));
    }

    /// A malformed energy.csv is refused with the file and the line (from 1, blank lines
    /// counted).
    #[test]
    fn energy_onset_refuses_a_bad_row_with_its_file_and_line() {
        let h = "step,time,ke_trans";
        let cases: Vec<(String, &str)> = vec![
            (
                format!("{h}\n0,0,1\n\n10,0.1\n"),
                "line 4: 2 comma-separated fields, but the header (line 1) has 3 columns",
            ),
            (format!("{h}\n0,0,1,9\n"), "line 2: 4 comma-separated fields, but the header (line 1) has 3 columns"),
            (
                format!("{h}\r\n0,0,1\r\n10,0.1,\"1\"\r\n"),
                "line 3: column `ke_trans` holds `\"1\"`, not a finite number",
            ),
            (format!("{h}\n\"0\",0,1\n"), "line 2: column `step` holds `\"0\"`, not a time step"),
            (format!("{h}\n0,0,\"1,5\"\n"), "line 2: 4 comma-separated fields"),
            (format!("{h}\n0,0,abc\n"), "line 2: column `ke_trans` holds `abc`, not a finite number"),
            (format!("{h}\n0,0,inf\n"), "line 2: column `ke_trans` holds `inf`, not a finite number"),
            (format!("{h}\n-1,0,1\n"), "line 2: column `step` holds `-1`, not a time step"),
            (format!("{h}\n5,0,1\n\n5,0,1\n"), "line 4: time step 5 is not after the step 5 of the row before"),
            (format!("\n{h}\n0,0,1\n"), "line 1: no `step` column"),
            ("step,time\n0,0\n".to_string(), "line 1: no `ke_trans` column"),
            (String::new(), "line 1: no `step` column"),
        ];
        for (k, (text, expected)) in cases.iter().enumerate() {
            let name = format!("energy-bad{k}.csv");
            let path = side_file(&name, text.as_bytes());
            let e = energy_onset(&path).unwrap_err();
            assert!(e.contains(&name) && e.contains(expected), "case {k}: expected `{expected}` in `{e}`");
        }
        let mut binary = format!("{h}\n0,0,1\n1,0,").into_bytes();
        binary.extend(b"\xff\n");
        let e = energy_onset(&side_file("energy-binary.csv", &binary)).unwrap_err();
        assert!(e.contains("energy-binary.csv: line 3: not UTF-8 text"), "{e}");
        let mut long = format!("{h}\n0,0,1\n").into_bytes();
        long.extend(std::iter::repeat_n(b'1', dem_analysis::dump::MAX_LINE_BYTES + 1));
        let e = energy_onset(&side_file("energy-long.csv", &long)).unwrap_err();
        assert!(e.contains("energy-long.csv: line 3: longer than 65536 bytes"), "{e}");
    }

    /// Fractions of the binary, classified collisions by regime (p and sqrt(p (1 - p) / n)),
    /// the columns found by name; no fractions without any.
    #[test]
    fn in_run_regimes_counts_binary_classified_collisions() {
        let text = "i,regime,binary\r\n0,slide,true\r\n1,roll,true\n\n2,slide,false\n3,unclassified,true\n\
                    4,slide,true\n5,\"roll\",true\n6,roll\n7,slide,true";
        let (fractions, n) = in_run_regimes(&side_file("collisions-good.csv", text.as_bytes())).unwrap();
        assert_eq!(n, 5);
        let expect = |p: f64| (p, (p * (1.0 - p) / 5.0).sqrt());
        let want: RegimeFractions = [
            ("slide".to_string(), expect(3.0 / 5.0)),
            ("roll".to_string(), expect(1.0 / 5.0)),
            ("\"roll\"".to_string(), expect(1.0 / 5.0)),
        ]
        .into_iter()
        .collect();
        assert_eq!(fractions, want);
        assert!(in_run_regimes(&side_file("collisions-none.csv", b"i,regime,binary\n0,slide,false\n")).is_none());
        assert!(in_run_regimes(&side_file("collisions-nocol.csv", b"i,binary\n0,true\n")).is_none());
        assert!(in_run_regimes(&side_file("collisions-empty.csv", b"")).is_none());
        assert!(in_run_regimes(&side_file("collisions-bin.csv", b"i,regime,binary\n0,slide,true\n\xff\n")).is_none());
    }
}
