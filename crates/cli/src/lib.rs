//! The `dem` command-line tool as a library: the commands that are not the scenario run
//! (`collide`, `analyze`, `bench`, `study`) and the terminal progress bar. Scenario files, their
//! validation, the build and the run driver are the crate `dem-scenario`, re-exported here
//! under their old paths (`dem_cli::scenario`, `dem_cli::run`, ...). The binary
//! (`src/main.rs`) parses arguments.
//!
//! ```
//! use dem_cli::scenario::{parse_scenario, DEFAULT_PRESET};
//!
//! let mut s = parse_scenario(DEFAULT_PRESET, "preset 'default'", &["contact.mu=0.3".into()]).unwrap();
//! s.resolve();
//! dem_cli::validate::validate(&s, "preset 'default'").unwrap();
//! assert_eq!(s.contact.mu, 0.3);
//! ```

pub mod analyze;
pub mod bench;
pub mod collide;
pub mod progress_bar;
pub mod study;

pub use dem_scenario::{
    LoadError, build, checkpoint, csv_lines, driver, limits, load_motions_and_walls, load_scenario, motion_spec,
    output, progress, registry, run, rundir, scenario, signals, start, tables, validate, walls_spec,
};

/// The examples of the crate's README.md, compiled and run as doctests.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
