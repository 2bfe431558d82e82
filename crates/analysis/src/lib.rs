//! Analysis of DEM runs: pure functions and accumulators over saved states, no files
//! (except reading dumps from any `BufRead`) and no command line.
//!
//! * [`dump`]: LAMMPS text dumps, written by [`dump::write_frame`] and streamed back by
//!   [`dump::DumpReader`] (columns by name; line-numbered errors, never a panic).
//! * [`energy`]: whole-bed kinetic energies of one instant ([`EnergySample`]).
//! * [`stats`]: means and block-averaging standard errors, fixed or automatic block length.
//! * [`profiles`]: height-binned φ, T, T_R, stress tensor (seed and moving-plane kinetic
//!   forms, contact virial), pressures and the weight above, with block errors and optional
//!   phase bins (docs/physics.md §7.4).
//! * [`kinetic_energies`]: KE_T and KE_R from a profile, height-averaged (the seed's form,
//!   explicit h) or number-weighted.
//! * [`distributions`]: histograms and moments of V and Ω; S_α, S^Ω_α, both skewness forms
//!   (docs/physics.md §7.5).
//! * [`coordination`]: coordination numbers, mean CN and P(CN = k) (docs/physics.md §7.3).
//! * [`steady_state`]: onset of the steady part of a time series.
//! * [`posthoc`]: collision detection over saved frames and the paper's collision quantities
//!   (seed Appendix A; docs/physics.md §7.2).
//! * `plot` (cargo feature `plot`): SVG/PNG figures.
//! * [`theory`]: regime theory lines (Walton's sliding line, Maw's boundaries) for the
//!   β–X and ψ₂–ψ₁ figures.

pub mod coordination;
pub mod distributions;
pub mod dump;
pub mod energy;
pub mod insitu;
pub mod kinetic_energies;
#[cfg(feature = "plot")]
pub mod plot;
pub mod posthoc;
pub mod profiles;
pub mod stats;
pub mod steady_state;
pub mod theory;
pub mod tracker;

pub use energy::EnergySample;

/// The examples of the crate's README.md, compiled and run as doctests.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
