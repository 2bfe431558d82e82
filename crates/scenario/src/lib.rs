//! Scenario files for the DEM engine, as a library: the TOML schema and its presets
//! ([`scenario`]), validation with typed errors that name the field, the value and the allowed
//! range ([`validate`]), the build from a scenario to a [`dem_core::Simulation`] ([`build`]),
//! and the run driver with everything `dem run` does ([`run`], [`driver`]): stages, `energy.csv`
//! rows, dumps, in-run analysis, checkpoints, resume, a stop after a number of steps, and
//! `summary.json`. It has no command-line, plotting or allocator dependencies; the `dem`
//! binary (crate `dem-cli`) parses arguments and draws progress and figures on top of it.
//!
//! Run a built-in scenario, or a file, in a few lines:
//!
//! ```no_run
//! use dem_scenario::{load_scenario_with, driver::{Fresh, run_fresh}, progress::LinesProgress};
//! use dem_scenario::registry::Registry;
//!
//! let registry = Registry::builtin(); // and .register::<YourLaw>() (module `registry`)
//! let overrides = ["stages.0.steps=1000".to_string()];
//! let (scenario, source) = load_scenario_with(&registry, None, Some("default"), &overrides)?;
//! let mut progress = LinesProgress::default();
//! let fresh = Fresh { out: "runs/example".into(), overwrite: true, ..Fresh::default() };
//! let summary = run_fresh(&registry, &scenario, &source, &fresh, &mut progress, None)?;
//! println!("{} steps, {}", summary.steps, summary.status);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Loading and validating without running:
//!
//! ```
//! use dem_scenario::scenario::{parse_scenario, DEFAULT_PRESET};
//!
//! let mut s = parse_scenario(DEFAULT_PRESET, "preset 'default'", &["contact.mu=0.3".into()]).unwrap();
//! s.resolve();
//! dem_scenario::validate::validate(&s, "preset 'default'").unwrap();
//! assert_eq!(s.contact.mu, 0.3);
//! assert_eq!(s.base.mu, Some(0.3)); // the base takes the particle value unless given
//! ```

pub mod build;
pub mod checkpoint;
pub mod csv_lines;
pub mod driver;
pub mod event_run;
pub mod limits;
pub mod motion_spec;
pub mod output;
pub mod progress;
pub mod registry;
pub mod run;
pub mod rundir;
pub mod scenario;
pub mod signals;
pub mod start;
pub mod tables;
pub mod validate;
pub mod walls_spec;

use scenario::{Scenario, ScenarioError, parse_scenario, preset_text};
use std::path::Path;

/// Loads a scenario of a built-in contact law from `file` or the built-in `preset` (default:
/// `default`), applies `overrides`, fills the defaults and validates it. Returns the scenario
/// and the name of its source for messages.
pub fn load_scenario(
    file: Option<&Path>,
    preset: Option<&str>,
    overrides: &[String],
) -> Result<(Scenario, String), LoadError> {
    load_scenario_with(&registry::Registry::builtin(), file, preset, overrides)
}

/// [`load_scenario`] for a scenario whose contact law is one of `registry`'s (its
/// `[contact.parameters]` resolved and checked by that law).
pub fn load_scenario_with(
    registry: &registry::Registry,
    file: Option<&Path>,
    preset: Option<&str>,
    overrides: &[String],
) -> Result<(Scenario, String), LoadError> {
    let (text, source) = match (file, preset) {
        (Some(_), Some(_)) => return Err(LoadError::Usage("give a scenario FILE or --preset, not both".into())),
        (Some(path), None) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| LoadError::Read { path: path.display().to_string(), source: e })?;
            (text, path.display().to_string())
        }
        (None, name) => {
            let name = name.unwrap_or("default");
            let text = preset_text(name).ok_or_else(|| ScenarioError::UnknownPreset(name.into()))?;
            (text.to_string(), format!("preset '{name}'"))
        }
    };
    let mut scenario = parse_scenario(&text, &source, overrides)?;
    scenario.resolve();
    registry.resolve(&mut scenario, &source)?;
    // Relative paths in the file are relative to its folder, absolute from here on (the folder
    // of `bed.toml` is the empty path, the current directory).
    let base_dir = file.map(|f| match f.parent().filter(|d| !d.as_os_str().is_empty()) {
        Some(dir) => std::path::absolute(dir).unwrap_or_else(|_| dir.to_path_buf()),
        None => std::env::current_dir().unwrap_or_default(),
    });
    start::load(&mut scenario, base_dir.as_deref(), &source)?;
    load_motions_and_walls_with(registry, &mut scenario, base_dir.as_deref(), &source)?;
    validate::validate_with(registry, &scenario, &source)?;
    Ok((scenario, source))
}

/// Builds the base's `motion` and loads each `[[walls]]` entry (its motion, its mesh), with
/// relative paths taken from `base_dir` (the scenario file's folder) and made absolute. A
/// scenario read back from a checkpoint (its paths absolute already) goes through this too:
/// without it, a resumed run would drive the base by the shorthand sinusoid. Built-in motion
/// kinds only: [`load_motions_and_walls_with`] for registered ones.
pub fn load_motions_and_walls(
    scenario: &mut Scenario,
    base_dir: Option<&Path>,
    source: &str,
) -> Result<(), ScenarioError> {
    load_motions_and_walls_with(&registry::Registry::builtin(), scenario, base_dir, source)
}

/// [`load_motions_and_walls`] with the motion kinds of `registry`.
pub fn load_motions_and_walls_with(
    registry: &registry::Registry,
    scenario: &mut Scenario,
    base_dir: Option<&Path>,
    source: &str,
) -> Result<(), ScenarioError> {
    if let Some(spec) = &mut scenario.base.motion {
        scenario.base.built_motion = Some(spec.load(registry, base_dir, "base.motion", source)?);
    }
    for (k, wall) in scenario.walls.iter_mut().enumerate() {
        wall.resolve_paths(base_dir);
        wall.load_with(registry, base_dir, k, source)?;
    }
    Ok(())
}

/// Errors in loading a scenario.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The file cannot be read.
    #[error("cannot read scenario file {path}: {source}")]
    Read {
        /// The path.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Bad arguments.
    #[error("{0}")]
    Usage(String),
    /// Bad scenario.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
}

/// The examples of the crate's README.md, compiled and run as doctests.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
