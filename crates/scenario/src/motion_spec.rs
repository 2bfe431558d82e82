//! Motions in scenario files: `[base] motion = { kind = "fixed" | "sinusoidal" | "harmonics" |
//! "table", ... }` (the `[[walls]]` entries of the open-engine work will take the same table),
//! turned into a wall motion of the engine ([`dem_core::WallMotion`], through
//! [`dem_core::motion`]).
//!
//! * `{ kind = "fixed" }`;
//! * `{ kind = "sinusoidal", amplitude, frequency, phase = 0, direction = [0, 0, 1] }`;
//! * `{ kind = "harmonics", terms = [{ amplitude, frequency, phase = 0 }, ...], direction }`;
//! * `{ kind = "table", file, end = "hold" | "repeat", direction }`: a CSV file with the header
//!   `time,displacement` (τ and d), times increasing, interpolated C1 by cubic Hermite;
//!   relative to the scenario file's folder.
//!
//! The z component of the direction moves the plane; x and y slide it in its plane. A vertical
//! sinusoid gives exactly the motion of `base.amplitude`, `frequency` and `phase`, bit for bit.
//!
//! Any other `kind` is looked up among the motions an outside crate registered
//! ([`crate::registry::ScenarioMotion`]): the table's other keys are that motion's parameters.

use crate::scenario::ScenarioError;
use dem_analysis::dump::CappedLines;
use dem_core::motion::{Harmonic, Harmonics, Sinusoid, TableEnd, TableMotion};
use dem_core::{Vec3, WallMotion};
use serde::{Deserialize, Serialize};
use std::io::BufReader;
use std::path::{Path, PathBuf};

fn up() -> [f64; 3] {
    [0.0, 0.0, 1.0]
}

/// One term of a harmonic drive, `amplitude sin(2π frequency t + phase)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HarmonicSpec {
    /// Amplitude (d).
    pub amplitude: f64,
    /// Frequency (1/τ).
    pub frequency: f64,
    /// Phase (radians).
    #[serde(default)]
    pub phase: f64,
}

/// What a table does past its last row.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TableEndSpec {
    /// Rests at its end rows.
    #[default]
    Hold,
    /// Repeats (the last displacement must equal the first).
    Repeat,
}

/// A motion as a scenario gives it (module docs): a built-in kind, or one a registry knows.
#[derive(Clone, Debug, PartialEq)]
pub enum MotionSpec {
    /// One of the built-in kinds.
    Builtin(BuiltinMotion),
    /// A kind registered by an outside crate ([`crate::registry::ScenarioMotion`]).
    Registered {
        /// Its `kind`.
        kind: String,
        /// The table's other keys.
        parameters: toml::Table,
    },
}

/// The built-in kinds' names.
pub const BUILTIN_KINDS: [&str; 4] = ["fixed", "sinusoidal", "harmonics", "table"];

impl Serialize for MotionSpec {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        match self {
            MotionSpec::Builtin(b) => b.serialize(serializer),
            MotionSpec::Registered { kind, parameters } => {
                let mut table = toml::Table::new();
                table.insert("kind".into(), toml::Value::String(kind.clone()));
                table.extend(parameters.iter().map(|(k, v)| (k.clone(), v.clone())));
                table.serialize(serializer)
            }
        }
    }
}

impl<'de> Deserialize<'de> for MotionSpec {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        use serde::de::Error as _;
        let mut table = toml::Table::deserialize(deserializer)?;
        let kind = match table.get("kind") {
            Some(toml::Value::String(kind)) => kind.clone(),
            Some(other) => return Err(D::Error::custom(format!("kind = {other} is not a string"))),
            None => return Err(D::Error::missing_field("kind")),
        };
        if BUILTIN_KINDS.contains(&kind.as_str()) {
            BuiltinMotion::deserialize(toml::Value::Table(table)).map(MotionSpec::Builtin).map_err(D::Error::custom)
        } else {
            table.remove("kind");
            Ok(MotionSpec::Registered { kind, parameters: table })
        }
    }
}

impl From<BuiltinMotion> for MotionSpec {
    fn from(b: BuiltinMotion) -> Self {
        MotionSpec::Builtin(b)
    }
}

/// A built-in motion as a scenario gives it (module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum BuiltinMotion {
    /// At rest.
    Fixed,
    /// `amplitude sin(2π frequency t + phase)` along `direction`.
    Sinusoidal {
        /// Amplitude (d).
        amplitude: f64,
        /// Frequency (1/τ).
        frequency: f64,
        /// Phase (radians).
        #[serde(default)]
        phase: f64,
        /// Direction (normalised); default up.
        #[serde(default = "up")]
        direction: [f64; 3],
    },
    /// A sum of harmonics along `direction`.
    Harmonics {
        /// The terms.
        terms: Vec<HarmonicSpec>,
        /// Direction (normalised); default up.
        #[serde(default = "up")]
        direction: [f64; 3],
    },
    /// A table of displacements read from `file`.
    Table {
        /// CSV file `time,displacement` (τ, d).
        file: String,
        /// Past the last row: hold or repeat.
        #[serde(default)]
        end: TableEndSpec,
        /// Direction (normalised); default up.
        #[serde(default = "up")]
        direction: [f64; 3],
    },
}

impl MotionSpec {
    /// Makes a table's file path absolute, relative to `base_dir` (the scenario file's folder)
    /// when it is relative (a registered motion's paths: [`MotionSpec::load`]).
    pub fn resolve_paths(&mut self, base_dir: Option<&Path>) {
        if let MotionSpec::Builtin(BuiltinMotion::Table { file, .. }) = self {
            let mut path = PathBuf::from(&*file);
            if path.is_relative()
                && let Some(dir) = base_dir
            {
                path = dir.join(path);
            }
            *file = std::path::absolute(&path).unwrap_or(path).display().to_string();
        }
    }

    /// The engine's wall motion of a built-in kind; `key` names the scenario key in errors
    /// (`base.motion`). A registered kind needs its registry: [`MotionSpec::load`].
    pub fn build(&self, key: &str, source: &str) -> Result<WallMotion, ScenarioError> {
        self.load_with(&crate::registry::Registry::builtin(), None, key, source)
    }

    /// Resolves the paths (relative to `base_dir`, the scenario file's folder, also those of a
    /// registered motion, written back so that the resolved scenario can be run from anywhere)
    /// and builds the engine's wall motion, a registered kind by `registry`.
    pub fn load(
        &mut self,
        registry: &crate::registry::Registry,
        base_dir: Option<&Path>,
        key: &str,
        source: &str,
    ) -> Result<WallMotion, ScenarioError> {
        self.resolve_paths(base_dir);
        if let MotionSpec::Registered { kind, parameters } = self {
            registry.resolve_motion(kind, parameters, base_dir, key, source)?;
        }
        self.load_with(registry, base_dir, key, source)
    }

    fn load_with(
        &self,
        registry: &crate::registry::Registry,
        base_dir: Option<&Path>,
        key: &str,
        source: &str,
    ) -> Result<WallMotion, ScenarioError> {
        let error = |message: String| ScenarioError::Inconsistent { source_name: source.into(), message };
        let motion_error = |e: dem_core::motion::MotionError| error(format!("{key}: {e}"));
        let builtin = match self {
            MotionSpec::Registered { kind, parameters } => {
                return registry.build_motion(kind, parameters, base_dir, key, source);
            }
            MotionSpec::Builtin(b) => b,
        };
        Ok(match builtin {
            BuiltinMotion::Fixed => WallMotion::Fixed,
            &BuiltinMotion::Sinusoidal { amplitude, frequency, phase, direction } => {
                if direction == up() {
                    // The engine's own vertical sinusoid: the same arithmetic as `base.amplitude`.
                    Sinusoid::new(Vec3::z(), amplitude, frequency, phase).map_err(motion_error)?;
                    WallMotion::Sinusoidal { amplitude, frequency, phase }
                } else {
                    WallMotion::custom(
                        Sinusoid::new(Vec3::from(direction), amplitude, frequency, phase).map_err(motion_error)?,
                    )
                }
            }
            BuiltinMotion::Harmonics { terms, direction } => {
                let terms = terms
                    .iter()
                    .map(|h| Harmonic { amplitude: h.amplitude, frequency: h.frequency, phase: h.phase })
                    .collect();
                WallMotion::custom(Harmonics::new(Vec3::from(*direction), terms).map_err(motion_error)?)
            }
            BuiltinMotion::Table { file, end, direction } => {
                let (times, values) = read_table(Path::new(file)).map_err(|m| error(format!("{key}.file: {m}")))?;
                let end = match end {
                    TableEndSpec::Hold => TableEnd::Hold,
                    TableEndSpec::Repeat => TableEnd::Repeat,
                };
                let table = TableMotion::new(Vec3::from(*direction), times, values, end)
                    .map_err(|e| error(format!("{key}.file {file}: {e}")))?;
                WallMotion::custom(table)
            }
        })
    }
}

/// The rows of a motion table: a header `time,displacement`, then one row per line.
fn read_table(path: &Path) -> Result<(Vec<f64>, Vec<f64>), String> {
    let meta = std::fs::metadata(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    if !meta.is_file() {
        return Err(format!("{} is not a regular file", path.display()));
    }
    let file = std::fs::File::open(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let mut lines = CappedLines::new(BufReader::new(file));
    let at = |e: dem_analysis::dump::LineError| format!("{}: {e}", path.display());
    let header = lines.next_line().map_err(at)?.map(|(_, l)| l.trim().to_string()).unwrap_or_default();
    if header != "time,displacement" {
        return Err(format!(
            "{}: line 1: the header is `{header}`; a motion table's is `time,displacement`",
            path.display()
        ));
    }
    let (mut times, mut values) = (Vec::new(), Vec::new());
    while let Some((n, line)) = lines.next_line().map_err(at)? {
        if line.trim().is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        let number = |k: usize, name: &str| -> Result<f64, String> {
            cells.get(k).and_then(|c| c.parse::<f64>().ok()).filter(|v| v.is_finite()).ok_or_else(|| {
                format!("{}: line {n}: {name} `{}` is not a finite number", path.display(), cells.get(k).unwrap_or(&""))
            })
        };
        if cells.len() != 2 {
            return Err(format!("{}: line {n}: {} fields, the header has 2", path.display(), cells.len()));
        }
        times.push(number(0, "time")?);
        values.push(number(1, "displacement")?);
    }
    Ok((times, values))
}
