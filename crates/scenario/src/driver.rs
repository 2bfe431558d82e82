//! The run driver: a validated scenario to a finished (or stopped) run directory, as `dem run`
//! does it. [`run_fresh`] builds the engine for the scenario's contact model (found by name in
//! a [`Registry`]) and integration scheme (each combination monomorphised: no dynamic
//! dispatch below this level), prepares
//! and locks the output directory and runs; [`resume`] continues a run directory from its
//! latest checkpoint after checking that the checkpoint, the directory's identity and its
//! `scenario.toml` belong together.

use crate::build::Built;
use crate::checkpoint::{CheckpointHead, CheckpointIntegrator, decode_head, read_latest};
use crate::output::{atomic_write, timestamp};
use crate::progress::Progress;
use crate::registry::{Registry, RunObserver};
use crate::run::{RunControl, RunError, RunSummary, execute_with};
use crate::rundir::{
    DirLock, IDENTITY_FILE, RUN_LOCK_FILE, RunIdentity, path_component, prepare_fresh, scenario_differences,
    scenario_hash,
};
use crate::scenario::{Scenario, Scheme, parse_scenario};
use crate::signals::StopRequest;
use dem_contact::ContactModel;
use dem_core::ContactObserver;
use std::path::{Path, PathBuf};

/// Why a run did not start, or stopped on an error.
#[derive(Debug, thiserror::Error)]
pub enum DriverError {
    /// The run could not start (the engine cannot be built, the output directory is refused,
    /// the checkpoint does not belong to the run directory...); nothing was run.
    #[error("{0}")]
    Refused(String),
    /// The run started and stopped on an error; what it wrote until then is kept in `out`.
    #[error("{source}\n(outputs written so far are in {})", out.display())]
    Failed {
        /// The error that stopped the run.
        source: RunError,
        /// The run directory.
        out: PathBuf,
    },
}

/// A fresh run: where it writes and how it is controlled.
#[derive(Clone, Debug, Default)]
pub struct Fresh {
    /// The run directory (created; an existing run directory is refused unless `overwrite`).
    pub out: PathBuf,
    /// Replace the run directory `out` (its outputs are deleted first).
    pub overwrite: bool,
    /// Threads, a stop after a number of steps, a stop request (its `resume` fields are
    /// ignored: a fresh run starts at step 0).
    pub control: RunControl,
}

fn refused(e: impl std::fmt::Display) -> DriverError {
    DriverError::Refused(e.to_string())
}

/// Runs the validated `scenario` (from `source`, for messages) into `fresh.out` with the law
/// of `registry` that its `contact.model` names: builds the engine, then (only then, so that a
/// scenario refused while placing its particles leaves nothing behind) creates and locks the
/// directory, writes the resolved `scenario.toml` and runs every stage
/// ([`crate::run::execute_with`]), with `observer` watching every contact. A program that
/// knows its law's type can call [`crate::registry::run_model`] instead (no dynamic call per
/// observed event).
pub fn run_fresh(
    registry: &Registry,
    scenario: &Scenario,
    source: &str,
    fresh: &Fresh,
    progress: &mut dyn Progress,
    observer: Option<&mut dyn RunObserver>,
) -> Result<RunSummary, DriverError> {
    registry.run_fresh(scenario, source, fresh, progress, observer)
}

/// Creates and locks `fresh.out`, writes the resolved scenario and runs `built`.
pub(crate) fn start_run<M: ContactModel, I: CheckpointIntegrator, O: ContactObserver>(
    mut built: Built<M, I>,
    scenario: &Scenario,
    fresh: &Fresh,
    progress: &mut dyn Progress,
    observer: &mut O,
) -> Result<Result<RunSummary, RunError>, DriverError>
where
    M::History: serde::Serialize,
{
    let out = fresh.out.as_path();
    let _lock = prepare_fresh(out, fresh.overwrite).map_err(DriverError::Refused)?;
    atomic_write(&out.join("scenario.toml"), scenario.to_string().as_bytes()).map_err(refused)?;
    progress.note(&format!(
        "{}: {} particles, t_c = {:.6e}, {} stage(s), {} steps; writing to {}\n  estimated peak {}",
        scenario.name,
        built.simulation.particles().len(),
        built.contact_time,
        built.stages.len(),
        built.stages.iter().map(|s| s.steps).sum::<u64>(),
        out.display(),
        crate::limits::estimate_at(scenario, Some(built.contact_time))
    ));
    let control = RunControl { resume: None, resume_tracker: None, resume_sampler: None, ..fresh.control.clone() };
    Ok(execute_with(&mut built, scenario, out, progress, &control, observer))
}

/// Continues the run in `dir` from its latest checkpoint (falling back to the one before it if
/// the latest is damaged, with a note), on `threads` threads (default: those the run had),
/// with `control`'s stop settings (its `resume` fields are filled here), with the law of
/// `registry` that the checkpoint names.
///
/// Refused when the checkpoint belongs to another run (copied in), when the directory's
/// `scenario.toml` was changed since the run started, or when the checkpoint's contact model
/// is not registered or its integrator not known.
pub fn resume(
    registry: &Registry,
    dir: &Path,
    threads: Option<usize>,
    control: RunControl,
    progress: &mut dyn Progress,
    observer: Option<&mut dyn RunObserver>,
) -> Result<RunSummary, DriverError> {
    if !dir.is_dir() {
        return Err(DriverError::Refused(format!("--resume {}: no such directory", dir.display())));
    }
    let _lock = DirLock::acquire(dir, RUN_LOCK_FILE, "dem run").map_err(refused)?;
    let (bytes, path, skipped) = read_latest(dir).map_err(refused)?;
    if let Some(reason) = skipped {
        progress.warning(&format!("warning: {reason}; resuming from {}", path.display()));
    }
    let head = decode_head(&bytes, &path).map_err(refused)?;
    check_identity(dir, &path, &head).map_err(DriverError::Refused)?;
    let threads = threads.unwrap_or(head.threads.max(1));
    let source = format!("the scenario in checkpoint {}", path.display());
    let mut scenario = parse_scenario(&head.scenario, &source, &[]).map_err(refused)?;
    scenario.resolve();
    if !registry.contains(&head.model) {
        // Named before the scenario's own checks, which would only say that its model is unknown.
        return registry.resume(&head.model, &scenario, &source, dir, (&bytes, &path), &control, progress, observer);
    }
    registry.resolve(&mut scenario, &source).map_err(refused)?;
    crate::load_motions_and_walls_with(registry, &mut scenario, None, &source).map_err(refused)?;
    crate::validate::validate_with(registry, &scenario, &source).map_err(refused)?;
    let control = RunControl {
        threads,
        resume: Some(head.position.clone()),
        resume_tracker: head.tracker.clone(),
        resume_sampler: head.sampler.clone(),
        ..control
    };
    progress.note(&format!(
        "{}: resuming {} at step {} (stage {}, written by dem {})",
        scenario.name,
        dir.display(),
        head.position.stage_steps_done.iter().sum::<u64>(),
        head.position.stage,
        head.dem_version
    ));
    match Scheme::from_name(&head.integrator) {
        Some(scheme) if scheme == scenario.integrator.scheme => {}
        Some(scheme) => {
            return Err(DriverError::Refused(format!(
                "{}: the checkpoint's integrator '{}' differs from its scenario's integrator.scheme = \"{}\"",
                path.display(),
                scheme.name(),
                scenario.integrator.scheme.name()
            )));
        }
        None => {
            return Err(DriverError::Refused(format!(
                "{}: unknown integrator '{}' (allowed: {})",
                path.display(),
                head.integrator,
                Scheme::NAMES.join(", ")
            )));
        }
    }
    registry.resume(&head.model, &scenario, &source, dir, (&bytes, &path), &control, progress, observer)
}

/// Refuses a checkpoint that does not belong to the run in `dir` (another run's, copied in), or
/// a run directory whose `scenario.toml` was changed since the run started, saying what differs.
fn check_identity(dir: &Path, path: &Path, head: &CheckpointHead) -> Result<(), String> {
    let own = RunIdentity::read(dir)?;
    let scenario_path = dir.join("scenario.toml");
    let on_disk = std::fs::read_to_string(&scenario_path).ok();
    let differences = |text: &str| {
        let d = scenario_differences(text, &head.scenario, 6);
        if d.is_empty() {
            String::new()
        } else {
            format!(" (scenario.toml here -> the checkpoint's: {})", d.join("; "))
        }
    };
    if head.identity.run_id != own.run_id {
        let what = match &on_disk {
            Some(text) if scenario_hash(text) != head.identity.scenario_hash => {
                format!("of another scenario{}", differences(text))
            }
            Some(_) => "of the same scenario, started separately".to_string(),
            None => "of another run".to_string(),
        };
        return Err(format!(
            "{} belongs to run {}, not to the run of {} (run {}): it is a checkpoint {what}, copied in; resume each run from its own directory, or start this one afresh with --out {} --overwrite",
            path.display(),
            head.identity.run_id,
            dir.display(),
            own.run_id,
            dir.display()
        ));
    }
    if head.identity.scenario_hash != own.scenario_hash || scenario_hash(&head.scenario) != own.scenario_hash {
        return Err(format!(
            "{}: the checkpoint's scenario is not the one run {} started with ({})",
            path.display(),
            own.run_id,
            dir.join(IDENTITY_FILE).display()
        ));
    }
    match on_disk {
        Some(text) if scenario_hash(&text) != own.scenario_hash => Err(format!(
            "{} was changed since the run started{}: a resumed run continues the scenario it started with; restore the file (the checkpoint holds it: dem run --resume refuses to let the two disagree)",
            scenario_path.display(),
            differences(&text)
        )),
        Some(_) => Ok(()),
        None => Err(format!("{} is missing: the run directory is incomplete", scenario_path.display())),
    }
}

/// The signal that stopped the run, if one did (its number, from `control.stop`).
pub fn signal_of(summary: &RunSummary, control: &RunControl) -> Option<i32> {
    summary.signal.as_ref().and(control.stop.as_ref()).and_then(StopRequest::requested)
}

/// `runs/<name>-<UTC time>`, the name reduced to one path component, with `-2`, `-3`, ...
/// added when a run of the same name started in the same second.
pub fn default_out(name: &str) -> PathBuf {
    let stem = format!("{}-{}", path_component(name), timestamp(std::time::SystemTime::now()));
    let runs = PathBuf::from("runs");
    (1..)
        .map(|k| runs.join(if k == 1 { stem.clone() } else { format!("{stem}-{k}") }))
        .find(|p| !p.exists())
        .unwrap_or_else(|| runs.join(stem))
}
