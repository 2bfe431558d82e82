//! `dem run`: drives the stages of a scenario and writes its outputs.
//!
//! Output directory layout:
//!
//! | file | what |
//! |---|---|
//! | `scenario.toml` | the resolved scenario (every default filled in) |
//! | `energy.csv` | time series, one row every `energy_every` steps |
//! | `dumps/dump.<step>.lammpstrj` | snapshots in the LAMMPS text dump format |
//! | `summary.json` | what ran, how fast, and how it ended (`completed`, `stopped`, `failed`) |
//! | `checkpoint.bin`, `checkpoint.prev.bin` | the latest checkpoint and the one before it |
//! | `checkpoint.failed.bin` | the state at a failure, for inspection |
//! | `collisions.csv` | in-run collision records (`[analysis] collisions`), one row per collision |
//!
//! Whole files are written to a temporary name and renamed, so they are complete or absent;
//! `energy.csv` grows by whole rows and is flushed at least every few seconds and whenever the
//! run stops, including when it stops on an error.

use crate::build::{Built, ResolvedStage};
use crate::checkpoint::{
    CHECKPOINT_FILE, CheckpointHead, CheckpointIntegrator, CollisionTally, FAILED_CHECKPOINT_FILE,
    PREVIOUS_CHECKPOINT_FILE, RunPosition, encode, write_rotating,
};
use crate::csv_lines::CsvLines;
use crate::output::{EnergyLog, OutputError, atomic_write};
use crate::progress::{LinesProgress, Progress, Quiet};
use crate::rundir::{DirWatch, RunIdentity};
use crate::scenario::{CheckpointSettings, Scenario};
use crate::signals::{StopRequest, signal_name};
use crate::tables::{
    COLLISIONS_HEADER, DILUTE_PHI, DISTRIBUTION_BINS, DISTRIBUTION_RANGE, collision_row, distributions_csv,
    profiles_csv,
};
use dem_analysis::EnergySample;
use dem_analysis::distributions::VelocityDistributions;
use dem_analysis::dump::{DumpBox, write_frame};
use dem_analysis::insitu::Sampler;
use dem_analysis::kinetic_energies;
use dem_analysis::posthoc::{Body, Wall};
use dem_analysis::profiles::{BaseState, ContactAssignment, ProfileAccumulator, ProfileConfig};
use dem_analysis::steady_state::{SteadyStateCriterion, steady_state_onset};
use dem_analysis::tracker::{
    CollisionTracker, DEFAULT_HISTORY_CONTACT_TIMES, HistoryOutcome, TrackerConfig, max_history_steps_for,
};
use dem_contact::ContactModel;
use dem_contact::damping::restitution_from_coefficient;
use dem_core::{ContactObserver, NoObserver};
use dem_core::{SimulationError, Vec3};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Why a run did not complete.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Writing an output failed.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// The simulation became unstable.
    #[error("the simulation was stopped: {0}")]
    Simulation(#[from] SimulationError),
    /// The simulation could not be set up as asked (for example its threads).
    #[error("{0}")]
    Setup(String),
    /// The mechanical energy of a closed system grew.
    #[error(
        "the simulation was stopped at step {step}: the mechanical energy of this closed system (walls at rest) grew from {initial:.6e} to {now:.6e} (by {percent:.1} %, limit {limit_percent} %); no contact law here can add energy, so the time step (t_c/{dt_over_tc:.1}) is probably too large for the stiffness, or a contact parameter is wrong"
    )]
    EnergyGrowth {
        /// Step at which the growth was seen.
        step: u64,
        /// Energy at the start (mass length²/time²).
        initial: f64,
        /// Energy now.
        now: f64,
        /// Growth in percent.
        percent: f64,
        /// The limit in percent.
        limit_percent: f64,
        /// The time step as t_c/N: N.
        dt_over_tc: f64,
    },
}

/// Stops a run whose walls are all at rest (a closed system) once its mechanical energy
/// `Σ ½ m v² + ½ I ω² − m g·r` exceeds its initial value by [`EnergyGuard::LIMIT`] of the
/// initial kinetic-plus-potential scale. The contact laws of this project are passive (the
/// dashpots and Coulomb sliding only remove energy; an elastic contact conserves it to
/// Verlet's O((ω Δt)²)), so such growth means a numerical instability. Energy stored in the
/// springs is not counted: it is zero at the start (no initial overlaps) and small compared
/// with the limit.
#[derive(Clone, Copy, Debug)]
pub struct EnergyGuard {
    initial: f64,
    scale: f64,
}

impl EnergyGuard {
    /// Largest allowed relative growth.
    pub const LIMIT: f64 = 0.05;

    /// A guard for a system whose energy is `initial` now, with `scale` the sum of the
    /// magnitudes of its kinetic and potential parts (energy).
    pub fn new(initial: f64, scale: f64) -> Self {
        Self { initial, scale: scale.max(f64::MIN_POSITIVE) }
    }

    /// `Ok` or the relative growth, when `energy` is more than `LIMIT` of the scale above the
    /// initial energy (also for a non-finite energy).
    pub fn check(&self, energy: f64) -> Result<(), f64> {
        let growth = (energy - self.initial) / self.scale;
        if growth > Self::LIMIT || !energy.is_finite() { Err(growth) } else { Ok(()) }
    }
}

/// `(E, scale)`: mechanical energy `Σ ½ m v² + ½ I ω² − m g·r` and `Σ (½ m v² + ½ I ω² + |m g·r|)`.
fn mechanical_energy(particles: &[dem_core::Particle], g: Vec3) -> (f64, f64) {
    let (mut energy, mut scale) = (0.0, 0.0);
    for p in particles {
        let m = p.mass();
        let kinetic = 0.5 * m * p.velocity.norm_squared() + 0.5 * p.angular_velocity.norm_squared() / p.inverse_inertia;
        let potential = -m * g.dot(&p.position);
        energy += kinetic + potential;
        scale += kinetic + potential.abs();
    }
    (energy, scale)
}

/// How progress is reported.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProgressMode {
    /// Plain lines on standard error ([`crate::progress::LinesProgress`]; the `dem` binary's
    /// bar is its own `Progress`, given to [`execute_with`]).
    Auto,
    /// Nothing.
    Quiet,
}

/// Summary of one stage, in `summary.json`.
#[derive(Clone, Debug, Serialize)]
pub struct StageSummary {
    /// Stage name.
    pub name: String,
    /// Time step (τ).
    pub dt: f64,
    /// dt as a fraction of t_c (t_c/dt).
    pub dt_over_tc: f64,
    /// Steps requested.
    pub steps: u64,
    /// Steps done.
    pub steps_done: u64,
    /// For a stage run `until_steady`: the step (from the start of the run) at which its
    /// energy series became steady, if it did.
    pub steady_state_step: Option<u64>,
    /// For a stage run `until_steady`: `steady-state` or `max_steps`, what ended it.
    pub ended_by: Option<String>,
    /// Threads that stepped the stage in this invocation of `dem run` (null if it did not
    /// step it): the run's `--threads`, except 1 for a stage with in-run collision tracking
    /// (the tracker takes each step's contact events in order). The steps at which profiles
    /// are sampled are on one thread in either case.
    pub threads: Option<usize>,
}

/// `summary.json`.
#[derive(Clone, Debug, Serialize)]
pub struct RunSummary {
    /// Scenario name.
    pub scenario: String,
    /// `completed`, `stopped` (by `--stop-after` or a signal; resume with `--resume`) or
    /// `failed`.
    pub status: String,
    /// The signal that stopped the run (`SIGTERM`, `SIGINT`, `SIGHUP`), if one did.
    pub signal: Option<String>,
    /// The error that stopped the run, if any.
    pub error: Option<String>,
    /// Particles.
    pub particles: usize,
    /// Steps taken.
    pub steps: u64,
    /// Simulated time (τ).
    pub simulated_time: f64,
    /// Wall-clock seconds of the stepping loop.
    pub wall_s: f64,
    /// particles × steps / wall seconds.
    pub particle_steps_per_s: f64,
    /// Neighbour-list builds.
    pub neighbour_rebuilds: u64,
    /// Contact time t_c the stages refer to (τ).
    pub contact_time: f64,
    /// Energy unit of energy.csv.
    pub energy_unit: String,
    /// Stages.
    pub stages: Vec<StageSummary>,
    /// In-run collision tracking, if on.
    pub collisions: Option<CollisionSummary>,
    /// In-situ profiles and distributions, if sampled.
    pub insitu: Option<InSituSummary>,
}

/// How a run starts: fresh, or from a checkpoint's position.
#[derive(Clone, Debug, Default)]
pub struct RunControl {
    /// Continue from this position (the simulation must hold the checkpoint's state).
    pub resume: Option<RunPosition>,
    /// Stop, with a checkpoint, once this many steps in total have been taken.
    pub stop_after: Option<u64>,
    /// Stop, with a checkpoint, at the first step that reaches this simulated time (τ, from
    /// the start of the run), as with `stop_after`.
    pub stop_at_time: Option<f64>,
    /// The collision tracker of the checkpoint resumed from.
    pub resume_tracker: Option<CollisionTracker>,
    /// The in-situ sampler of the checkpoint resumed from.
    pub resume_sampler: Option<Sampler>,
    /// Stepping threads (1 or 2; the trajectory is the same, see `Simulation::set_threads`;
    /// 0 means 1). Steps with in-run collision tracking or sampling run on one thread.
    pub threads: usize,
    /// A request to stop (from a signal handler or another thread), polled between chunks of
    /// at most 1000 steps: the run then stops as with `stop_after`, with a checkpoint and the
    /// summary's status `stopped`.
    pub stop: Option<StopRequest>,
}

/// In-situ sampling of profiles and distributions.
struct InSitu {
    sampler: Sampler,
    every: u64,
    /// Whether each stage is sampled (the stages of `analysis.stages`, default the last).
    stages: Vec<bool>,
    frequency: f64,
    phase: f64,
}

impl InSitu {
    fn start<M: ContactModel, I: CheckpointIntegrator>(
        built: &Built<M, I>,
        scenario: &Scenario,
        control: &RunControl,
    ) -> Option<Self> {
        let a = &scenario.analysis;
        if a.sample_every == 0 {
            return None;
        }
        let stages = analysed_stages(&built.stages, scenario);
        let (frequency, phase) = scenario.base_phase_reference();
        let sampler = match &control.resume_sampler {
            Some(s) => s.clone(),
            None => new_sampler(
                scenario,
                &built.stages,
                &stages,
                built.velocity_scale,
                (built.simulation.domain().lx, built.simulation.domain().ly),
            ),
        };
        Some(Self { sampler, every: a.sample_every, stages, frequency, phase })
    }
}

/// The in-situ sampler of `scenario` with nothing sampled yet: its blocks span
/// `analysis.cycles_per_block` cycles at the time step of the first sampled stage (`sampled`
/// per stage of `stages`), velocities in units of `velocity_scale`, for the periodic
/// cross-section `periodic` (lx, ly). Shared by both engines.
pub(crate) fn new_sampler(
    scenario: &Scenario,
    stages: &[ResolvedStage],
    sampled: &[bool],
    velocity_scale: f64,
    periodic: (f64, f64),
) -> Sampler {
    let a = &scenario.analysis;
    let (frequency, _) = scenario.base_phase_reference();
    let u = velocity_scale;
    let area = scenario.cross_section();
    let bins = (a.profile_height / a.bin_width).ceil() as usize;
    let dt = stages.iter().zip(sampled).find(|(_, on)| **on).map_or(1.0, |(s, _)| s.dt);
    let samples_per_block = if frequency > 0.0 && scenario.base_wall_motion().peak_velocity() > 0.0 {
        (a.cycles_per_block / (frequency * a.sample_every as f64 * dt)).round().max(1.0) as usize
    } else {
        10
    };
    let config = ProfileConfig {
        bin_width: a.bin_width,
        bin_count: bins,
        area,
        base_peak_velocity: u,
        gravity: scenario.gravity.g,
        samples_per_block,
        phase_bins: a.phase_bins.max(1),
        volume_fraction: Default::default(),
        contact_assignment: ContactAssignment::LineSplit,
    };
    Sampler::new(
        ProfileAccumulator::new(config),
        VelocityDistributions::new(u, DISTRIBUTION_RANGE, DISTRIBUTION_BINS),
        periodic.0,
        periodic.1,
    )
}

/// Whether each stage is analysed: those named in `analysis.stages`, or the last one.
pub(crate) fn analysed_stages(stages: &[ResolvedStage], scenario: &Scenario) -> Vec<bool> {
    let names = &scenario.analysis.stages;
    let last = stages.len().saturating_sub(1);
    stages
        .iter()
        .enumerate()
        .map(|(k, st)| if names.is_empty() { k == last } else { names.contains(&st.name) })
        .collect()
}

/// `summary.json`'s `insitu`.
#[derive(Clone, Debug, Serialize)]
pub struct InSituSummary {
    /// Samples taken.
    pub samples: u64,
    /// Height h of the height-averaged kinetic energies (d).
    pub ke_height: Option<f64>,
    /// KE_T in the paper's height-averaged form (units of m u_b²).
    pub ke_t: Option<f64>,
    /// KE_R in the paper's height-averaged form.
    pub ke_r: Option<f64>,
    /// Number-weighted KE_T.
    pub ke_t_number_weighted: Option<f64>,
    /// Number-weighted KE_R.
    pub ke_r_number_weighted: Option<f64>,
    /// Variances S_x, S_y, S_z of V = v/u_b (docs/physics.md §7.5).
    pub s: [f64; 3],
    /// Third central moment of V_z as the paper prints it (u_b³).
    pub skew_vz_paper: f64,
    /// Standardised skewness of V_z.
    pub skew_vz_std: f64,
    /// S^Ω_x, S^Ω_y, S^Ω_z = 4 var(Ω_a), Ω = d ω/(2 u_b) (docs/physics.md §7.5).
    pub s_omega: [f64; 3],
    /// Mean coordination number (particle–particle contacts per particle).
    pub cn_mean: f64,
    /// P(CN = k) for k = 1, 2, … over the particle samples with CN ≥ 1.
    pub cn_distribution: Vec<f64>,
    /// What the numbers are.
    pub definition: String,
}

/// In-run collision tracking: the tracker, `collisions.csv` and the counts.
struct Tracking {
    tracker: CollisionTracker,
    log: EnergyLog,
    tally: CollisionTally,
    max_rows: u64,
    /// Whether each stage is tracked.
    stages: Vec<bool>,
    /// The engine's walls' names, by index (collisions.csv names the walls by them).
    wall_names: Vec<String>,
}

impl Tracking {
    /// Tracking for `scenario`, fresh or continued from `resume`; `None` if it is off.
    fn start<M: ContactModel, I: CheckpointIntegrator>(
        built: &Built<M, I>,
        scenario: &Scenario,
        out_dir: &Path,
        control: &RunControl,
    ) -> Result<Option<Self>, OutputError> {
        let a = &scenario.analysis;
        if !a.collisions {
            return Ok(None);
        }
        let stages = analysed_stages(&built.stages, scenario);
        let path = out_dir.join("collisions.csv");
        let (tracker, log, tally) = match (&control.resume, &control.resume_tracker) {
            (Some(position), Some(tracker)) => (
                tracker.clone(),
                EnergyLog::open_at(&path, position.collisions_bytes)?,
                position.collision_tally.clone().unwrap_or_default(),
            ),
            _ => {
                let c = &scenario.contact;
                let kappa = built.stiffness_ratio;
                let m_pair =
                    0.5 * scenario.particles.density * std::f64::consts::PI * scenario.particles.diameter.powi(3) / 6.0;
                let e = match (c.restitution, c.damping) {
                    (Some(e), _) => e,
                    (None, Some(damping)) => restitution_from_coefficient(c.kn, damping, m_pair),
                    (None, None) => c.gamma_n.map_or(0.95, |g| restitution_from_coefficient(c.kn, g * m_pair, m_pair)),
                };
                let mut config = TrackerConfig::new(
                    kappa,
                    c.mu,
                    e,
                    // Base, lid, then the `[[walls]]` by their index in the engine.
                    (0..built.wall_names.len())
                        .map(|w| match w {
                            0 => Wall::Base,
                            1 => Wall::Lid,
                            _ => Wall::Other(w.min(u8::MAX as usize) as u8),
                        })
                        .collect(),
                    built.stages.first().map_or(1.0, |s| s.dt),
                );
                config.force_history = a.force_history;
                config.min_phase_fraction = a.min_phase_fraction;
                let header = format!("{COLLISIONS_HEADER}\n");
                (
                    CollisionTracker::new(config),
                    EnergyLog::create_with_header(&path, &header)?,
                    CollisionTally::default(),
                )
            }
        };
        Ok(Some(Self { tracker, log, tally, max_rows: a.max_collisions, stages, wall_names: built.wall_names.clone() }))
    }

    /// Moves the completed collisions into collisions.csv and the counts.
    fn drain(&mut self) -> Result<(), OutputError> {
        for c in self.tracker.take_records() {
            self.tally.total += 1;
            if c.record.binary {
                self.tally.binary += 1;
                if matches!(c.record.i, Body::Particle(_)) {
                    self.tally.binary_pairs += 1;
                }
                if matches!(c.history, HistoryOutcome::Classified | HistoryOutcome::Enduring) {
                    *self.tally.binary_regimes.entry(c.regime_name().to_string()).or_insert(0) += 1;
                }
            }
            if c.history == HistoryOutcome::Enduring {
                self.tally.enduring += 1;
            }
            if self.tally.rows < self.max_rows {
                self.log.append(&collision_row(&c.record, c.regime_name(), &self.wall_names))?;
                self.tally.rows += 1;
            }
        }
        Ok(())
    }
}

/// `summary.json`'s `collisions`.
#[derive(Clone, Debug, Serialize)]
pub struct CollisionSummary {
    /// Collisions completed while tracking.
    pub n_collisions: u64,
    /// Binary ones.
    pub n_binary: u64,
    /// Binary particle–particle ones.
    pub n_binary_pairs: u64,
    /// Rows in collisions.csv.
    pub rows: u64,
    /// Contacts that outlasted the force-history bound (`regime = "enduring"`).
    pub n_enduring: u64,
    /// Force histories dropped at the run's cap on held histories (those collisions are
    /// `unclassified`).
    pub histories_dropped: u64,
    /// Fraction of the binary collisions in each regime (force-history classification).
    pub regime_fractions: std::collections::BTreeMap<String, f64>,
    /// Stages tracked.
    pub stages: Vec<String>,
    /// How the numbers are defined.
    pub definition: String,
}

/// Runs the stages of `built` (all of them, or from `control.resume` on), writing into
/// `out_dir` (which must exist). Returns the summary (also written to `summary.json`), or the
/// error that stopped the run after every output written so far has been flushed, a final
/// snapshot, a `checkpoint.failed.bin` of the state at the failure and the summary written.
///
/// Checkpoints (module [`crate::checkpoint`]) are written at the start, every
/// `checkpoint.every_steps` steps or `checkpoint.every_minutes` minutes, and at the end.
pub fn execute<M: ContactModel, I: CheckpointIntegrator>(
    built: &mut Built<M, I>,
    scenario: &Scenario,
    out_dir: &Path,
    mode: ProgressMode,
    control: &RunControl,
) -> Result<RunSummary, RunError>
where
    M::History: serde::Serialize,
{
    match mode {
        ProgressMode::Auto => {
            let mut lines = LinesProgress::default();
            execute_with(built, scenario, out_dir, &mut lines, control, &mut NoObserver)
        }
        ProgressMode::Quiet => execute_with(built, scenario, out_dir, &mut Quiet, control, &mut NoObserver),
    }
}

/// [`execute`], reporting progress to `progress` and every contact of every stage to
/// `observer` (module [`dem_core::observer`]; [`NoObserver`] for none). The trajectory and the
/// outputs are those of [`execute`]: an observer only watches. An active observer makes the
/// steps run on one thread (the engine reports events from one thread), which changes no
/// result either.
pub fn execute_with<M: ContactModel, I: CheckpointIntegrator, O: ContactObserver>(
    built: &mut Built<M, I>,
    scenario: &Scenario,
    out_dir: &Path,
    progress: &mut dyn Progress,
    control: &RunControl,
    observer: &mut O,
) -> Result<RunSummary, RunError>
where
    M::History: serde::Serialize,
{
    built.simulation.set_threads(control.threads.max(1)).map_err(|e| RunError::Setup(e.to_string()))?;
    let u = built.velocity_scale;
    let energy_unit = if dem_core::Boundary::motion(&built.simulation.walls()[built.base]).peak_velocity() > 0.0 {
        format!("m u_b^2 per particle, u_b = 2 pi A f = {u} sqrt(g d)")
    } else {
        "m g d per particle (the base does not move)".to_string()
    };
    let energy_path = out_dir.join("energy.csv");
    let dump_dir = out_dir.join("dumps");
    let total: u64 = built.stages.iter().map(|s| s.steps).sum();
    let mut stage_summaries: Vec<StageSummary> = built
        .stages
        .iter()
        .map(|st| StageSummary {
            name: st.name.clone(),
            dt: st.dt,
            dt_over_tc: built.contact_time / st.dt,
            steps: st.steps,
            steps_done: 0,
            steady_state_step: None,
            ended_by: None,
            threads: None,
        })
        .collect();
    let scenario_text = scenario.to_string();
    let identity = match &control.resume {
        Some(_) => RunIdentity::read(out_dir).map_err(RunError::Setup)?,
        None => {
            let identity = RunIdentity::new(&scenario_text);
            identity.write(out_dir)?;
            identity
        }
    };
    // Everything below writes into `out_dir`: notice if it is deleted or replaced meanwhile.
    let watch = DirWatch::new(out_dir)?;
    let record =
        RunRecord { scenario_text: &scenario_text, identity: &identity, threads: control.threads.max(1), out_dir };
    let (mut energy, first_stage, mut first_done, wall_before) = match &control.resume {
        Some(position) => {
            for (summary, &done) in stage_summaries.iter_mut().zip(&position.stage_steps_done) {
                summary.steps_done = done;
            }
            let log = EnergyLog::open_at(&energy_path, position.energy_bytes)?;
            (log, position.stage, position.done_in_stage, position.wall_s)
        }
        None => {
            let header = energy_header_of(built);
            let mut log = EnergyLog::create_with_header(&energy_path, &header)?;
            log.append(&row(built, u, "initial"))?;
            (log, 0, 0, 0.0)
        }
    };
    let mut tracking = Tracking::start(built, scenario, out_dir, control)?;
    let mut insitu = InSitu::start(built, scenario, control);
    progress.start(total, built.simulation.step_count(), scenario.output.progress_every_s);
    let start = Instant::now();
    let mut checkpoints = Checkpointer::new(&scenario.checkpoint, built.simulation.step_count());
    let position =
        |stage: usize, done: u64, summaries: &[StageSummary], energy_bytes: u64, t: &Option<Tracking>| RunPosition {
            stage,
            done_in_stage: done,
            stage_steps_done: summaries.iter().map(|s| s.steps_done).collect(),
            wall_s: wall_before + start.elapsed().as_secs_f64(),
            energy_bytes,
            collisions_bytes: t.as_ref().map_or(0, |t| t.log.bytes()),
            collision_tally: t.as_ref().map(|t| t.tally.clone()),
        };
    if control.resume.is_none() {
        energy.flush()?;
        if let Some(t) = &mut tracking {
            t.log.flush()?;
        }
        let at = position(0, 0, &stage_summaries, energy.bytes(), &tracking);
        write_checkpoint(built, &record, at, &tracking, &insitu, CHECKPOINT_FILE)?;
    }
    let closed = built.simulation.walls().iter().all(|w| dem_core::Boundary::motion(w).peak_velocity() == 0.0);
    let guard = closed.then(|| {
        let (energy, scale) = mechanical_energy(built.simulation.particles(), built.simulation.gravity());
        EnergyGuard::new(energy, scale)
    });
    let mut outcome: Result<(), RunError> = Ok(());
    let mut stopped = false;
    let mut stop_signal: Option<i32> = None;
    let mut current = (first_stage, first_done);

    'stages: for (k, stage) in built.stages.clone().iter().enumerate().skip(first_stage) {
        // A stage resumed part-way keeps its time origin (t = t_stage + k dt) from the
        // checkpoint; setting the step again would round the time differently.
        let resumed_mid_stage = k == first_stage && first_done > 0;
        if !resumed_mid_stage && let Err(e) = built.simulation.set_time_step(stage.dt) {
            // Validation makes this unreachable; report rather than panic.
            outcome = Err(RunError::Output(OutputError::Invalid(e.to_string())));
            break;
        }
        progress.stage(&stage.name, built.simulation.step_count());
        let tracked = tracking.as_ref().is_some_and(|t| t.stages[k]);
        let available = built.simulation.stepping_threads();
        // Contact events come from one thread: an in-run tracker or an active observer of the
        // caller's makes the stage step on one.
        stage_summaries[k].threads = Some(if tracked || O::ACTIVE { 1 } else { available });
        if tracked && available > 1 {
            progress
                .note(&format!("stage '{}' tracks collisions in-run ([analysis]): it steps on one thread", stage.name));
        } else if O::ACTIVE && available > 1 {
            progress.note(&format!("stage '{}' is watched by a contact observer: it steps on one thread", stage.name));
        }
        if tracked
            && !resumed_mid_stage
            && let Some(t) = &mut tracking
        {
            t.tracker.set_dt(stage.dt);
            // Force histories of contacts of at most 10 contact times (a resting contact would
            // otherwise grow one without bound); longer contacts end `enduring`.
            let bound = max_history_steps_for(DEFAULT_HISTORY_CONTACT_TIMES, built.contact_time, stage.dt);
            t.tracker.set_max_history_steps(bound.unwrap_or(u64::MAX));
            t.tracker.adopt_contacts_in_progress(&built.simulation);
        }
        let sampled = insitu.as_ref().is_some_and(|s| s.stages[k]);
        let sample_every = if sampled { insitu.as_ref().map_or(0, |s| s.every) } else { 0 };
        let base_chunk = chunk_length(stage, scenario.checkpoint.every_steps);
        let chunk = if sample_every > 0 { gcd(base_chunk, sample_every) } else { base_chunk };
        let mut done = if k == first_stage { first_done } else { 0 };
        first_done = 0;
        current = (k, done);
        // A stage run until steady watches ke_trans of its own energy rows (read back from
        // energy.csv when resumed part-way).
        let stage_start_step = built.simulation.step_count() - done;
        let mut series: Vec<f64> =
            if stage.until_steady && done > 0 { stage_series(&energy_path, &stage.name) } else { Vec::new() };
        let mut steady = false;
        while done < stage.steps || (stage.until_steady && !steady && done < stage.max_steps) {
            // Chunks end on multiples of `chunk`, also after a stop or resume part-way through one.
            let limit = if stage.until_steady { stage.max_steps } else { stage.steps };
            let mut n = (chunk - done % chunk).min(limit - done);
            if let Some(stop) = control.stop_after {
                let step = built.simulation.step_count();
                if step >= stop {
                    stopped = true;
                    break 'stages;
                }
                n = n.min(stop - step);
            }
            if let Some(t_stop) = control.stop_at_time {
                // The steps left to reach t_stop (at least one while short of it: the clock's
                // rounding may leave it a hair below after the computed count).
                let left = t_stop - built.simulation.time();
                if left <= 0.0 {
                    stopped = true;
                    break 'stages;
                }
                n = n.min(((left / stage.dt).ceil() as u64).max(1));
            }
            let tracker = if tracked { tracking.as_mut().map(|t| &mut t.tracker) } else { None };
            let sample = if sample_every > 0 && (done + n) % sample_every == 0 { insitu.as_mut() } else { None };
            if let Err(e) = step_chunk(built, n, tracker, sample, observer) {
                done += e.1;
                stage_summaries[k].steps_done = done;
                outcome = Err(RunError::Simulation(e.0));
                break 'stages;
            }
            if let Some(t) = &mut tracking {
                t.drain()?;
            }
            done += n;
            stage_summaries[k].steps_done = done;
            current = (k, done);
            let now = guard.map(|_| mechanical_energy(built.simulation.particles(), built.simulation.gravity()).0);
            if let (Some(guard), Some(now)) = (&guard, now)
                && let Err(growth) = guard.check(now)
            {
                outcome = Err(RunError::EnergyGrowth {
                    step: built.simulation.step_count(),
                    initial: guard.initial,
                    now,
                    percent: 100.0 * growth,
                    limit_percent: 100.0 * EnergyGuard::LIMIT,
                    dt_over_tc: built.contact_time / stage.dt,
                });
                break 'stages;
            }
            progress.advance(built.simulation.step_count(), total, &stage.name);
            if stage.energy_every > 0 && done % stage.energy_every == 0 {
                energy.append(&row(built, u, &stage.name))?;
                if stage.until_steady {
                    series.push(EnergySample::measure(built.simulation.particles(), u).ke_trans);
                    if done >= stage.steps
                        && let Some(onset) =
                            steady_state_onset(&series, &SteadyStateCriterion::new(stage.rows_per_cycle))
                    {
                        steady = true;
                        stage_summaries[k].steady_state_step =
                            Some(stage_start_step + onset as u64 * stage.energy_every);
                        stage_summaries[k].ended_by = Some("steady-state".into());
                    }
                }
            }
            if stage.dump_every > 0 && done % stage.dump_every == 0 {
                write_dump(built, scenario, &dump_dir)?;
            }
            if checkpoints.due(built.simulation.step_count()) {
                energy.flush()?;
                if let Some(t) = &mut tracking {
                    t.log.flush()?;
                }
                let at = position(k, done, &stage_summaries, energy.bytes(), &tracking);
                write_checkpoint(built, &record, at, &tracking, &insitu, CHECKPOINT_FILE)?;
                checkpoints.written(built.simulation.step_count());
            }
            watch.check()?;
            if let Some(signal) = control.stop.as_ref().and_then(StopRequest::requested) {
                stop_signal = Some(signal);
                stopped = true;
                break 'stages;
            }
        }
        if stage.until_steady && !steady && done >= stage.max_steps {
            stage_summaries[k].ended_by = Some("max_steps".into());
        }
        current = (k + 1, 0);
    }
    progress.finish();
    let wall_s = wall_before + start.elapsed().as_secs_f64();
    energy.flush()?;
    if (scenario.output.dump_final && !stopped) || outcome.is_err() {
        write_dump(built, scenario, &dump_dir)?;
    }
    if let Some(t) = &mut tracking {
        t.log.flush()?;
    }
    let at = position(current.0, current.1, &stage_summaries, energy.bytes(), &tracking);
    let name = if outcome.is_err() { FAILED_CHECKPOINT_FILE } else { CHECKPOINT_FILE };
    watch.check()?;
    write_checkpoint(built, &record, at, &tracking, &insitu, name)?;
    let insitu_summary = match &insitu {
        Some(s) => Some(write_insitu(&s.sampler, out_dir)?),
        None => None,
    };
    let collisions = tracking.as_ref().map(|t| CollisionSummary {
        n_collisions: t.tally.total,
        n_binary: t.tally.binary,
        n_binary_pairs: t.tally.binary_pairs,
        rows: t.tally.rows,
        n_enduring: t.tally.enduring,
        histories_dropped: t.tracker.histories_dropped(),
        regime_fractions: t
            .tally
            .binary_regimes
            .iter()
            .map(|(name, &n)| (name.clone(), n as f64 / t.tally.binary.max(1) as f64))
            .collect(),
        stages: built.stages.iter().zip(&t.stages).filter(|(_, on)| **on).map(|(s, _)| s.name.clone()).collect(),
        definition: "in-run tracking: pre-collision state at the last step before touching, post-collision at the first step after separating; regime from the force history (phases while f_n > 0, phases of at most analysis.min_phase_fraction of the contact merged), fractions over binary collisions (particle-particle and particle-wall)".into(),
    });
    let sim = &built.simulation;
    let status = match (&outcome, stopped) {
        (Err(_), _) => "failed",
        (Ok(()), true) => "stopped",
        (Ok(()), false) => "completed",
    };
    let summary = RunSummary {
        scenario: scenario.name.clone(),
        status: status.into(),
        signal: stop_signal.map(signal_name),
        error: outcome.as_ref().err().map(|e| e.to_string()),
        particles: sim.particles().len(),
        steps: sim.step_count(),
        simulated_time: sim.time(),
        wall_s,
        particle_steps_per_s: sim.particles().len() as f64 * sim.step_count() as f64 / wall_s.max(1e-12),
        neighbour_rebuilds: sim.neighbours().builds(),
        contact_time: built.contact_time,
        energy_unit,
        stages: stage_summaries,
        collisions,
        insitu: insitu_summary,
    };
    let json = serde_json::to_string_pretty(&summary).map_err(|e| OutputError::Invalid(e.to_string()))?;
    watch.check()?;
    atomic_write(&out_dir.join("summary.json"), json.as_bytes())?;
    outcome.map(|_| summary)
}

/// `ke_trans` of the rows of stage `name` in `energy.csv` (for resuming a stage run until
/// steady). The columns are found by the header's names: the ledger's columns follow `stage`
/// (stage names hold no comma: `validate`). Rows without a number there are left out; a file
/// that cannot be read ([`CsvLines`]: missing, not UTF-8 text, a line longer than
/// [`dem_analysis::dump::MAX_LINE_BYTES`]) gives no row.
fn stage_series(path: &Path, name: &str) -> Vec<f64> {
    let Ok(file) = std::fs::File::open(path) else {
        return Vec::new();
    };
    let mut lines = CsvLines::new(file);
    let Ok(Some(header)) = lines.header() else {
        return Vec::new();
    };
    let column = |wanted: &str| header.iter().position(|h| h == wanted);
    let (Some(stage), Some(ke_trans)) = (column("stage"), column("ke_trans")) else {
        return Vec::new();
    };
    let mut series = Vec::new();
    loop {
        match lines.next_record() {
            Ok(Some((_, cells))) => {
                if cells.get(stage) == Some(&name)
                    && let Some(v) = cells.get(ke_trans).and_then(|v| v.parse().ok())
                {
                    series.push(v);
                }
            }
            Ok(None) => return series,
            Err(_) => return Vec::new(),
        }
    }
}

/// Writes `profiles.csv` and `distributions.csv` from the sampler; returns the summary.
pub(crate) fn write_insitu(sampler: &Sampler, out_dir: &Path) -> Result<InSituSummary, OutputError> {
    let bins = sampler.profile.profile();
    atomic_write(&out_dir.join("profiles.csv"), profiles_csv(&bins).as_bytes())?;
    let phases = sampler.profile.config().phase_bins;
    if phases > 1 {
        for k in 0..phases {
            if let Some(phase_bins) = sampler.profile.phase_profile(k) {
                let name = format!("profiles_phase{k}.csv");
                atomic_write(&out_dir.join(name), profiles_csv(&phase_bins).as_bytes())?;
            }
        }
    }
    atomic_write(&out_dir.join("distributions.csv"), distributions_csv(&sampler.distributions).as_bytes())?;
    let h = kinetic_energies::height_where_dilute(&bins, DILUTE_PHI);
    let averaged = h.and_then(|h| kinetic_energies::height_averaged(&bins, h));
    let weighted = h.and_then(|h| kinetic_energies::number_weighted(&bins, h));
    let d = &sampler.distributions;
    Ok(InSituSummary {
        samples: sampler.profile.samples(),
        ke_height: h,
        ke_t: averaged.map(|k| k.translational),
        ke_r: averaged.map(|k| k.rotational),
        ke_t_number_weighted: weighted.map(|k| k.translational),
        ke_r_number_weighted: weighted.map(|k| k.rotational),
        s: d.variance(),
        skew_vz_paper: d.skewness_paper()[2],
        skew_vz_std: d.skewness_standardised()[2],
        s_omega: d.rotational_variance(),
        cn_mean: sampler.coordination.mean(),
        cn_distribution: sampler.coordination.colliding_distribution(),
        definition: format!(
            "in-situ samples every analysis.sample_every steps; heights above the moving base; KE_T = (1/h) sum over bins below ke_height of T dz (the paper's height average, T = <|V'|^2>/2 with bin means removed) and the number-weighted form; stresses with each particle-particle contact's force as computed in the step, its virial split along the branch over the bins it spans (profiles.csv; sigma_zz in the moving-plane form); phi below {DILUTE_PHI} defines ke_height"
        ),
    })
}

/// When the next checkpoint is due (in the run's steps: the event-driven engine counts events).
pub(crate) struct Checkpointer {
    every_steps: u64,
    every: Option<Duration>,
    last_step: u64,
    last_time: Instant,
}

impl Checkpointer {
    pub(crate) fn new(settings: &CheckpointSettings, step: u64) -> Self {
        let every = (settings.every_minutes > 0.0).then(|| Duration::from_secs_f64(settings.every_minutes * 60.0));
        Self { every_steps: settings.every_steps, every, last_step: step, last_time: Instant::now() }
    }

    pub(crate) fn due(&self, step: u64) -> bool {
        (self.every_steps > 0 && step >= self.last_step + self.every_steps)
            || self.every.is_some_and(|every| self.last_time.elapsed() >= every)
    }

    /// The step at which the next checkpoint is due by steps, if they are counted.
    pub(crate) fn next_step(&self) -> Option<u64> {
        (self.every_steps > 0).then(|| self.last_step.saturating_add(self.every_steps))
    }

    pub(crate) fn written(&mut self, step: u64) {
        self.last_step = step;
        self.last_time = Instant::now();
    }
}

/// What every checkpoint of a run records besides the state, and where it goes.
struct RunRecord<'a> {
    scenario_text: &'a str,
    identity: &'a RunIdentity,
    threads: usize,
    out_dir: &'a Path,
}

/// Writes the checkpoint `name` (rotating the previous one for `checkpoint.bin`).
fn write_checkpoint<M: ContactModel, I: CheckpointIntegrator>(
    built: &Built<M, I>,
    record: &RunRecord,
    position: RunPosition,
    tracking: &Option<Tracking>,
    insitu: &Option<InSitu>,
    name: &str,
) -> Result<(), OutputError>
where
    M::History: serde::Serialize,
{
    let head = CheckpointHead {
        dem_version: env!("CARGO_PKG_VERSION").into(),
        identity: record.identity.clone(),
        threads: record.threads,
        model: built.model_name.into(),
        integrator: built.simulation.integrator().name().into(),
        scenario: record.scenario_text.into(),
        position,
        tracker: tracking.as_ref().map(|t| t.tracker.clone()),
        sampler: insitu.as_ref().map(|s| s.sampler.clone()),
    };
    let bytes = encode(&head, &built.simulation.state())?;
    let previous = (name == CHECKPOINT_FILE).then_some(PREVIOUS_CHECKPOINT_FILE);
    write_rotating(record.out_dir, name, previous, &bytes)
}

/// Steps between output checks: the largest divisor-friendly chunk that never skips an
/// energy row or a snapshot.
fn chunk_length(stage: &ResolvedStage, checkpoint_every: u64) -> u64 {
    let mut chunk = 1000u64;
    for every in [stage.energy_every, stage.dump_every, checkpoint_every] {
        if every > 0 {
            chunk = gcd(chunk, every);
        }
    }
    chunk.max(1)
}

fn gcd(a: u64, b: u64) -> u64 {
    if b == 0 { a } else { gcd(b, a % b) }
}

/// Runs `n` steps, observed by `tracker` if given and by `observer`; with `sample`, the last
/// step is run with the sampler armed and sampled afterwards. On failure returns the error and
/// the steps completed.
fn step_chunk<M: ContactModel, I: CheckpointIntegrator, O: ContactObserver>(
    built: &mut Built<M, I>,
    n: u64,
    mut tracker: Option<&mut CollisionTracker>,
    sample: Option<&mut InSitu>,
    observer: &mut O,
) -> Result<(), (SimulationError, u64)> {
    let start = built.simulation.step_count();
    let sim = &mut built.simulation;
    let plain = if sample.is_some() { n.saturating_sub(1) } else { n };
    let mut result = match tracker.as_deref_mut() {
        Some(t) => sim.run_observed(plain, &mut (t, &mut *observer)),
        None => sim.run_observed(plain, observer),
    };
    if let (Ok(()), Some(s)) = (&result, sample)
        && n > 0
    {
        s.sampler.arm();
        result = match tracker {
            Some(t) => sim.run_observed(1, &mut (t, (&mut s.sampler, &mut *observer))),
            None => sim.run_observed(1, &mut (&mut s.sampler, &mut *observer)),
        };
        if result.is_ok() {
            let base = sim.wall_state(built.base);
            let phase = (s.frequency * sim.time() + s.phase / std::f64::consts::TAU).rem_euclid(1.0);
            s.sampler.sample(sim.particles(), BaseState { z: base.height, velocity: base.velocity.z }, phase);
        }
    }
    result.map_err(|e| (e, built.simulation.step_count() - start))
}

fn row<M: ContactModel, I: CheckpointIntegrator>(built: &Built<M, I>, u: f64, stage: &str) -> String {
    let sim = &built.simulation;
    let e = EnergySample::measure(sim.particles(), u);
    let stats = sim.statistics();
    let ledger = match sim.energy_ledger() {
        Some(books) => {
            let scale = sim.particles().iter().map(|p| p.mass()).sum::<f64>() * u * u;
            let mut columns = ledger_columns(&books, sim, scale, built.base, built.lid);
            for w in 2..sim.walls().len() {
                let work = books.wall_work.get(w).copied().unwrap_or(0.0) / scale;
                columns.push_str(&format!(",{}", work + 0.0));
            }
            columns
        }
        None => String::new(),
    };
    let mut walls = String::new();
    for w in moving_walls(built) {
        let state = sim.wall_state(w);
        let (d, v) = (state.displacement, state.velocity);
        walls.push_str(&format!(
            ",{},{},{},{},{},{}",
            d.x + 0.0,
            d.y + 0.0,
            d.z + 0.0,
            v.x + 0.0,
            v.y + 0.0,
            v.z + 0.0
        ));
    }
    format!(
        "{},{},{},{},{},{},{},{},{},{},{}{ledger}{walls}\n",
        sim.step_count(),
        sim.time(),
        sim.wall_state(built.base).height,
        e.ke_trans,
        e.ke_rot,
        e.ke_trans_fluct,
        e.ke_rot_fluct,
        stats.pair_contacts,
        e.z_cm,
        stats.wall_contacts,
        stage
    )
}

/// Header of energy.csv without the energy ledger.
pub const ENERGY_HEADER: &str =
    "step,time,base_z,ke_trans,ke_rot,ke_trans_fluct,ke_rot_fluct,contacts,z_cm,wall_contacts,stage\n";

/// The energy ledger's columns of energy.csv, after [`ENERGY_HEADER`]'s: cumulative work of the
/// base and of the lid on the particles, energy dissipated by the normal dashpots and by
/// friction (tangential and rolling), energy in the contact springs now, and the books'
/// residual `E − E₀ − W + D` (`O(Δt²)`: `dem_core::EnergyLedger::residual`), all since the
/// start of the run, per particle in `m̄ u_b²` like the kinetic energies.
pub const LEDGER_COLUMNS: &str =
    "work_base,work_lid,dissipated_normal,dissipated_friction,elastic_energy,energy_residual";

/// Header of energy.csv, with the ledger's columns if it is kept.
pub fn energy_header(ledger: bool) -> String {
    if ledger { format!("{},{LEDGER_COLUMNS}\n", ENERGY_HEADER.trim_end()) } else { ENERGY_HEADER.to_string() }
}

/// The `[[walls]]` entries (engine indices, from 2) that move: energy.csv gives their
/// displacement and velocity.
fn moving_walls<M: ContactModel, I: CheckpointIntegrator>(built: &Built<M, I>) -> Vec<usize> {
    let walls = built.simulation.walls();
    (2..walls.len())
        .filter(|&w| {
            let motion = dem_core::Boundary::motion(&walls[w]);
            motion.peak_displacement() > 0.0 || motion.peak_velocity() > 0.0
        })
        .collect()
}

/// Header of energy.csv for `built`: [`energy_header`], then with the ledger the work of each
/// `[[walls]]` entry (`work_<name>`), then for each moving entry its displacement from its
/// reference placement and its velocity (`<name>_dx`, `_dy`, `_dz` in d, `<name>_vx`, `_vy`,
/// `_vz` in √(g d)). A scenario without `[[walls]]` has exactly [`energy_header`]'s columns.
pub fn energy_header_of<M: ContactModel, I: CheckpointIntegrator>(built: &Built<M, I>) -> String {
    let ledger = built.simulation.has_energy_ledger();
    let mut header = energy_header(ledger).trim_end().to_string();
    if ledger {
        for name in &built.wall_names[2..] {
            header.push_str(&format!(",work_{name}"));
        }
    }
    for w in moving_walls(built) {
        let name = &built.wall_names[w];
        for c in ["dx", "dy", "dz", "vx", "vy", "vz"] {
            header.push_str(&format!(",{name}_{c}"));
        }
    }
    header.push('\n');
    header
}

/// The ledger's columns of a row ([`LEDGER_COLUMNS`], each with a leading comma), energies
/// divided by `scale` (the total mass times `u_b²`); a law without spring energies leaves the
/// three columns that need them empty.
fn ledger_columns<M: ContactModel, I: CheckpointIntegrator, B: dem_core::Boundary>(
    books: &dem_core::EnergyLedger,
    sim: &dem_core::Simulation<M, I, B>,
    scale: f64,
    base: usize,
    lid: usize,
) -> String {
    let per = |x: f64| x / scale;
    // `+ 0.0` writes a zero as 0, not -0.
    let optional = |x: Option<f64>| x.map(|x| (per(x) + 0.0).to_string()).unwrap_or_default();
    let work = |w: usize| books.wall_work.get(w).copied().map(per).unwrap_or(0.0);
    format!(
        ",{},{},{},{},{},{}",
        work(base),
        work(lid),
        optional(books.dissipated_normal()),
        optional(books.dissipated_friction()),
        optional(books.elastic_total()),
        per(books.residual(sim.mechanical_energy()))
    )
}

fn write_dump<M: ContactModel, I: CheckpointIntegrator>(
    built: &Built<M, I>,
    scenario: &Scenario,
    dir: &Path,
) -> Result<(), OutputError> {
    std::fs::create_dir_all(dir).map_err(|e| OutputError::Io { path: dir.to_path_buf(), source: e })?;
    let sim = &built.simulation;
    let bounds = DumpBox {
        lx: sim.domain().lx,
        ly: sim.domain().ly,
        periodic: [sim.domain().periodic_x(), sim.domain().periodic_y()],
        z_low: scenario.base.height - scenario.base_wall_motion().peak_displacement(),
        z_high: scenario.lid.height,
    };
    let mut text = Vec::with_capacity(sim.particles().len() * 120);
    write_frame(&mut text, sim.step_count(), &bounds, sim.particles())
        .map_err(|e| OutputError::Io { path: dir.to_path_buf(), source: e })?;
    let path: PathBuf = dir.join(format!("dump.{:010}.lammpstrj", sim.step_count()));
    atomic_write(&path, &text)
}

#[cfg(test)]
mod tests {
    use super::{EnergyGuard, mechanical_energy, stage_series};
    use dem_core::{Particle, Vec3};

    /// E = ½ m v² + ½ I ω² + m g z, and the scale adds |m g z|, written out by hand.
    #[test]
    fn mechanical_energy_by_hand() {
        let mut a = Particle::solid_sphere(0, Vec3::new(1.0, 2.0, 3.0), Vec3::new(1.0, -2.0, 2.0), 0.5, 2.0);
        a.angular_velocity = Vec3::new(0.0, 4.0, 0.0);
        let b = Particle::solid_sphere(1, Vec3::new(0.0, 0.0, -1.0), Vec3::zeros(), 0.5, 1.0);
        let g = Vec3::new(0.0, 0.0, -9.0);
        let inertia = 0.4 * 2.0 * 0.25;
        let kinetic = 0.5 * 2.0 * 9.0 + 0.5 * inertia * 16.0;
        let (energy, scale) = mechanical_energy(&[a, b], g);
        // Potential m g z: +54 for a (z = 3), −9 for b (z = −1).
        assert!((energy - (kinetic + 54.0 - 9.0)).abs() < 1e-12, "{energy}");
        assert!((scale - (kinetic + 54.0 + 9.0)).abs() < 1e-12, "{scale}");
    }

    #[test]
    fn energy_guard_allows_loss_and_small_growth_only() {
        let guard = EnergyGuard::new(-100.0, 1000.0);
        assert!(guard.check(-100.0).is_ok());
        assert!(guard.check(-900.0).is_ok(), "dissipation is allowed");
        assert!(guard.check(-100.0 + 49.0).is_ok(), "4.9 % of the scale");
        let growth = guard.check(-100.0 + 51.0).unwrap_err();
        assert!((growth - 0.051).abs() < 1e-12, "{growth}");
        assert!(guard.check(f64::NAN).is_err());
        assert!(guard.check(f64::INFINITY).is_err());
    }

    /// The `ke_trans` of one stage's rows, the columns found by the header's names (the
    /// ledger's after `stage`), across blank lines and `\r\n`; rows without a number there left
    /// out; nothing from a file that is not text or lacks the columns.
    #[test]
    fn stage_series_reads_the_rows_of_one_stage() {
        let dir = std::env::temp_dir().join(format!("dem-stage-series-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("energy.csv");
        let text = "step,ke_trans,stage,work_base\r\n0,1.5,heat,0\r\n\r\n10,2.5,shake,0\n20,x,shake,0\n\
                    30,0.125,shake\n40\n50,\"3\",shake,0\n55,5,\"shake\",0\n60,4,shake,1";
        std::fs::write(&path, text).unwrap();
        assert_eq!(stage_series(&path, "shake"), vec![2.5, 0.125, 4.0]);
        assert_eq!(stage_series(&path, "heat"), vec![1.5]);
        assert!(stage_series(&path, "cool").is_empty());
        std::fs::write(&path, b"step,ke_trans,stage\n0,1,shake\n1,2,sh\xffake\n").unwrap();
        assert!(stage_series(&path, "shake").is_empty(), "not UTF-8 text");
        std::fs::write(&path, format!("step,ke_trans,stage\n0,1,shake\n1,2,shake{}\n", " ".repeat(70_000))).unwrap();
        assert!(stage_series(&path, "shake").is_empty(), "a line past the limit");
        std::fs::write(&path, "step,ke_trans\n0,1\n").unwrap();
        assert!(stage_series(&path, "shake").is_empty(), "no stage column");
        std::fs::remove_file(&path).unwrap();
        assert!(stage_series(&path, "shake").is_empty(), "no file");
    }
}
