//! `dem study`: the κ study of the seed paper as a grid of `dem run` + `dem analyze` points.
//!
//! A study directory holds:
//!
//! | path | what |
//! |---|---|
//! | `study.toml` | the resolved study file (what `--resume` continues) |
//! | `study.json` | each point's status, error, launch counters and times (written atomically) |
//! | `study.lock` | the pid of the `dem study` running points (a second one is refused) |
//! | `scenarios/<point>.toml` | the resolved scenario of each point: `dem run` reruns it anywhere |
//! | `points/<point>/` | the run directory of `dem run` (energy.csv, dumps/, summary.json, checkpoints) |
//! | `points/<point>/analysis/` | `dem analyze` of the bed frames (profiles, distributions, summary.json) |
//! | `points/<point>/analysis-collisions/` | `dem analyze` of the collision-window frames |
//! | `logs/<point>.log` | stderr of the point's processes |
//! | `jobs/slurm.sh` | with `--emit-jobs slurm`: a job array, one task per point |
//! | `report/` | `index.html`, `report.md`, the figures (PNG, SVG) and the sweep CSVs |
//!
//! Every point is a plain child process `dem run scenarios/<point>.toml --out points/<point>`
//! (or `dem run --resume points/<point>` when it has a checkpoint), then `dem analyze`. Points
//! run in parallel, up to `jobs` at a time.

pub mod report;

use crate::output::atomic_write;
use crate::rundir::DirLock;
use crate::scenario::{Scenario, Stage};
use crate::signals::{StopRequest, signal_name, terminate};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// Built-in `quick` study.
pub const QUICK_STUDY: &str = include_str!("../presets/study_quick.toml");
/// Built-in `paper` study.
pub const PAPER_STUDY: &str = include_str!("../presets/study_paper.toml");
/// Names of the built-in studies.
pub const STUDY_PRESETS: &[&str] = &["paper", "quick"];

/// Name of the stage appended for the collision window.
pub const COLLISION_STAGE: &str = "collisions";

/// The text of built-in study `name`.
pub fn study_preset_text(name: &str) -> Option<&'static str> {
    match name {
        "paper" => Some(PAPER_STUDY),
        "quick" => Some(QUICK_STUDY),
        _ => None,
    }
}

/// Arguments of `dem study`.
#[derive(clap::Args, Debug, Clone)]
pub struct StudyArgs {
    /// Study file (TOML); with --emit-jobs, an existing study directory instead.
    pub file: Option<PathBuf>,
    /// The `dem` binary that runs and analyses the points (default: this one). A program that
    /// calls [`study`] as a library must name it: its own executable is not `dem`.
    #[arg(long, value_name = "PATH")]
    pub dem: Option<PathBuf>,
    /// Built-in study: paper, quick.
    #[arg(long)]
    pub preset: Option<String>,
    /// Replace the kappa list: comma-separated numbers or fractions (2/7,3/4).
    #[arg(long, value_delimiter = ',')]
    pub kappa: Vec<String>,
    /// Replace the mu list: comma-separated numbers.
    #[arg(long, value_delimiter = ',')]
    pub mu: Vec<String>,
    /// Replace the list of contact models, each point (kappa, mu) run once per model:
    /// comma-separated registered names (lsd, hertz-mindlin, walton-fitted, walton). The
    /// hard-sphere models fit their operators to (walton-fitted) or take their TC time from
    /// (walton) the same soft contact as the lsd point.
    #[arg(long, value_delimiter = ',')]
    pub models: Vec<String>,
    /// An override for every point's scenario (after the study file's `set`), as in `dem run --set`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Points run at the same time (default: the study file's `jobs`, else the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Study directory (default studies/NAME-TIMESTAMP, the UTC time).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue the study in DIR: finished points are kept, interrupted ones resumed.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["file", "preset", "kappa", "mu", "models", "set", "out", "collect"])]
    pub resume: Option<PathBuf>,
    /// Rerun failed points (from scratch) when resuming.
    #[arg(long, requires = "resume")]
    pub retry_failed: bool,
    /// Write a job script instead of running: `slurm` (DIR/jobs/slurm.sh, one array task per point).
    #[arg(long, value_name = "SCHEDULER")]
    pub emit_jobs: Option<String>,
    /// Build the report of DIR from the points that finished, wherever they ran (analysing any
    /// completed run that lacks its analysis).
    #[arg(long, value_name = "DIR", conflicts_with_all = ["file", "preset", "kappa", "mu", "models", "set", "out", "emit_jobs"])]
    pub collect: Option<PathBuf>,
    /// Print the resolved study file and the points, and exit.
    #[arg(long)]
    pub print_config: bool,
    /// Fewer progress lines.
    #[arg(long, short)]
    pub quiet: bool,
}

/// A number in a study file: a TOML number or a string fraction such as "2/7".
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Number {
    /// A number.
    Float(f64),
    /// An integer.
    Int(i64),
    /// "a/b" or a number as text.
    Text(String),
}

impl Number {
    fn value(&self, key: &str) -> Result<f64, String> {
        match self {
            Number::Float(v) => Ok(*v),
            Number::Int(v) => Ok(*v as f64),
            Number::Text(s) => parse_number(s).map_err(|e| format!("{key}: {e}")),
        }
    }
}

/// Parses "0.75", "3/4".
pub fn parse_number(s: &str) -> Result<f64, String> {
    let t = s.trim();
    if let Some((a, b)) = t.split_once('/') {
        let (a, b): (f64, f64) = (
            a.trim().parse().map_err(|_| format!("'{s}' is not a number or a fraction a/b"))?,
            b.trim().parse().map_err(|_| format!("'{s}' is not a number or a fraction a/b"))?,
        );
        if b == 0.0 {
            return Err(format!("'{s}': division by zero"));
        }
        return Ok(a / b);
    }
    t.parse().map_err(|_| format!("'{s}' is not a number or a fraction a/b"))
}

/// Extra overrides for the points matching `kappa` and/or `mu` (both optional).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointOverride {
    /// Only points with this κ (to 1e-9).
    pub kappa: Option<Number>,
    /// Only points with this μ (to 1e-9).
    pub mu: Option<Number>,
    /// `section.key=value` overrides applied after the common ones.
    pub set: Vec<String>,
}

/// The collision window: a last stage at the production time step with dense frames, analysed
/// apart from the bed frames.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CollisionWindow {
    /// Steps (0: no window).
    pub steps: u64,
    /// Steps between frames.
    pub dump_every: u64,
}

/// The binary-collision sweep per κ.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SweepSettings {
    /// Make the sweeps.
    pub enabled: bool,
    /// Collisions per sweep.
    pub points: usize,
    /// Smallest X.
    pub x_min: f64,
    /// Largest X.
    pub x_max: f64,
}

impl Default for SweepSettings {
    fn default() -> Self {
        Self { enabled: true, points: 200, x_min: 0.1, x_max: 20.0 }
    }
}

/// The time-step convergence study (κ = 3/4, μ = 0.5, the paper's appendix B).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ConvergenceSettings {
    /// Make it.
    pub enabled: bool,
    /// Collisions per sweep.
    pub points: usize,
    /// Resolutions N (Δt = t_c/N).
    pub resolutions: Vec<f64>,
    /// X up to which the largest change of β is reported.
    pub x_limit: f64,
}

impl Default for ConvergenceSettings {
    fn default() -> Self {
        Self { enabled: true, points: 60, resolutions: vec![20.0, 50.0, 100.0, 1000.0], x_limit: 4.0 }
    }
}

/// A study file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyFile {
    /// Short name (default output directory).
    #[serde(default = "default_study_name")]
    pub name: String,
    /// What it is for.
    #[serde(default)]
    pub description: String,
    /// Base scenario preset (`default`, `paper`); give this or `base_file`.
    pub base: Option<String>,
    /// Base scenario file, relative to the study file.
    pub base_file: Option<PathBuf>,
    /// Overrides common to every point, applied in order.
    #[serde(default)]
    pub set: Vec<String>,
    /// κ values.
    pub kappa: Vec<Number>,
    /// μ values.
    pub mu: Vec<Number>,
    /// Contact models (registered names), each point (κ, μ) run once per model; the first is
    /// the reference of the model comparison. Default (absent or empty): the base scenario's
    /// `contact.model` alone.
    #[serde(default)]
    pub models: Vec<String>,
    /// Points at the same time.
    pub jobs: Option<usize>,
    /// Per-point extra overrides.
    #[serde(default)]
    pub overrides: Vec<PointOverride>,
    /// The collision window (absent: none).
    pub collision_window: Option<CollisionWindow>,
    /// The binary-collision sweeps.
    #[serde(default)]
    pub sweep: SweepSettings,
    /// The time-step convergence study.
    #[serde(default)]
    pub convergence: ConvergenceSettings,
}

fn default_study_name() -> String {
    "study".into()
}

/// The soft model whose points keep the plain names `kappa<κ>_mu<μ>`.
pub const LSD: &str = "lsd";

/// One point of the grid.
#[derive(Clone, Debug)]
pub struct Point {
    /// `kappa<κ>_mu<μ>` for `lsd`, `<model>_kappa<κ>_mu<μ>` for the other models.
    pub name: String,
    /// The contact model (`contact.model`).
    pub model: String,
    /// κ.
    pub kappa: f64,
    /// μ.
    pub mu: f64,
    /// Its scenario, resolved and validated.
    pub scenario: Scenario,
}

/// A study ready to run: its settings and points.
#[derive(Clone, Debug)]
pub struct Study {
    /// The study file, with the lists as numbers and `base_file` absolute.
    pub file: StudyFile,
    /// κ values.
    pub kappas: Vec<f64>,
    /// μ values.
    pub mus: Vec<f64>,
    /// The contact models, the reference first.
    pub models: Vec<String>,
    /// The points, model-major, then κ, then μ.
    pub points: Vec<Point>,
}

fn short(v: f64) -> String {
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s.is_empty() || s == "-" { "0".into() } else { s.into() }
}

/// Name of the point (κ, μ).
pub fn point_name(kappa: f64, mu: f64) -> String {
    format!("kappa{}_mu{}", short(kappa), short(mu))
}

fn err_key(source: &str, key: &str, value: impl std::fmt::Display, allowed: &str) -> String {
    format!("{source}: {key} = {value}: allowed {allowed}")
}

/// Parses and validates a study file's text (`dir` resolves `base_file`) with the command-line
/// replacements, and builds every point's scenario.
pub fn load_study(text: &str, source: &str, dir: &Path, args: &StudyArgs) -> Result<Study, String> {
    let mut file: StudyFile = toml::from_str(text).map_err(|e| format!("{source}: {}", e.to_string().trim_end()))?;
    if !args.kappa.is_empty() {
        file.kappa = args.kappa.iter().map(|s| Number::Text(s.clone())).collect();
    }
    if !args.mu.is_empty() {
        file.mu = args.mu.iter().map(|s| Number::Text(s.clone())).collect();
    }
    if !args.models.is_empty() {
        file.models = args.models.iter().map(|m| m.trim().to_string()).collect();
    }
    // kappa and mu are the grid's axes: an override of either would be silently replaced by
    // the grid (in `set`) or would replace it (in --set).
    let axis = |entry: &str| {
        let key = entry.split_once('=').map_or(entry, |(k, _)| k).trim();
        ["contact.kappa", "contact.mu", "contact.model"].contains(&key).then(|| key.to_string())
    };
    for (entry, place) in args
        .set
        .iter()
        .map(|e| (e, "--set"))
        .chain(file.set.iter().map(|e| (e, "set")))
        .chain(file.overrides.iter().flat_map(|o| o.set.iter().map(|e| (e, "overrides.set"))))
    {
        if let Some(key) = axis(entry) {
            let flag = key.trim_start_matches("contact.");
            let flag = if flag == "model" { "models" } else { flag };
            return Err(format!(
                "{source}: {place} {entry}: {key} is an axis of the study grid (every point sets it); give its values with --{flag} or `{flag} = [...]` in the study file"
            ));
        }
    }
    file.set.extend(args.set.iter().cloned());
    if let Some(j) = args.jobs {
        file.jobs = Some(j);
    }
    let values = |list: &[Number], key: &str, lo: f64, hi: f64, allowed: &str| -> Result<Vec<f64>, String> {
        if list.is_empty() {
            return Err(err_key(source, key, "[]", &format!("a non-empty list of {allowed}")));
        }
        let mut out: Vec<f64> = Vec::new();
        for (k, n) in list.iter().enumerate() {
            let v = n.value(&format!("{key}[{k}]")).map_err(|e| format!("{source}: {e}"))?;
            if !(v.is_finite() && v > lo && v <= hi) {
                return Err(err_key(source, &format!("{key}[{k}]"), v, allowed));
            }
            if out.iter().any(|&o| (o - v).abs() < 1e-9) {
                return Err(err_key(source, &format!("{key}[{k}]"), v, "each value once"));
            }
            out.push(v);
        }
        Ok(out)
    };
    let kappas = values(&file.kappa, "kappa", 0.0, 10.0, "numbers in (0, 10]")?;
    let mus = values(&file.mu, "mu", -1e-300, 10.0, "numbers in [0, 10]")?;
    file.kappa = kappas.iter().map(|&v| Number::Float(v)).collect();
    file.mu = mus.iter().map(|&v| Number::Float(v)).collect();
    if let Some(j) = file.jobs.filter(|j| !(1..=1024).contains(j)) {
        return Err(err_key(source, "jobs", j, "1 to 1024"));
    }
    if let Some(w) =
        file.collision_window.as_ref().filter(|w| w.steps > 0 && (w.dump_every == 0 || w.dump_every > w.steps))
    {
        return Err(err_key(source, "collision_window.dump_every", w.dump_every, "1 to collision_window.steps"));
    }
    let s = &file.sweep;
    if s.enabled {
        if !(1..=100_000).contains(&s.points) {
            return Err(err_key(source, "sweep.points", s.points, "1 to 100000"));
        }
        if !(s.x_min > 0.0 && s.x_max >= s.x_min && s.x_max.is_finite()) {
            return Err(err_key(source, "sweep.x_min/x_max", format!("{}/{}", s.x_min, s.x_max), "0 < x_min <= x_max"));
        }
    }
    let c = &file.convergence;
    if c.enabled {
        if !(1..=10_000).contains(&c.points) {
            return Err(err_key(source, "convergence.points", c.points, "1 to 10000"));
        }
        if c.resolutions.is_empty() || c.resolutions.iter().any(|&n| !(5.0..=1e5).contains(&n)) {
            return Err(err_key(
                source,
                "convergence.resolutions",
                format!("{:?}", c.resolutions),
                "a list of N in [5, 1e5]",
            ));
        }
        if c.x_limit.is_nan() || c.x_limit <= 0.0 {
            return Err(err_key(source, "convergence.x_limit", c.x_limit, "> 0"));
        }
    }
    for (k, o) in file.overrides.iter().enumerate() {
        if let Some(v) = &o.kappa {
            v.value(&format!("overrides[{k}].kappa")).map_err(|e| format!("{source}: {e}"))?;
        }
        if let Some(v) = &o.mu {
            v.value(&format!("overrides[{k}].mu")).map_err(|e| format!("{source}: {e}"))?;
        }
    }
    let base_text = match (&file.base, &file.base_file) {
        (Some(_), Some(_)) => return Err(format!("{source}: give `base` or `base_file`, not both")),
        (None, None) => return Err(format!("{source}: give `base` (a preset: default, paper) or `base_file`")),
        (Some(name), None) => crate::scenario::preset_text(name)
            .ok_or_else(|| err_key(source, "base", format!("'{name}'"), "a preset: default, paper"))?
            .to_string(),
        (None, Some(path)) => {
            let p = if path.is_absolute() { path.clone() } else { dir.join(path) };
            let t = std::fs::read_to_string(&p).map_err(|e| format!("{source}: base_file {}: {e}", p.display()))?;
            file.base_file = Some(std::path::absolute(&p).unwrap_or(p));
            t
        }
    };
    let registry = dem_scenario::registry::Registry::builtin();
    if file.models.is_empty() {
        // The base scenario's own model (what a study ran before models were a list).
        let base = crate::scenario::parse_scenario(&base_text, source, &file.set).map_err(|e| e.to_string())?;
        file.models = vec![base.contact.model];
    }
    for (k, model) in file.models.iter().enumerate() {
        if !registry.contains(model) {
            let names = registry.names();
            let hint = crate::scenario::closest_name(model, &names)
                .map(|c| format!(" (did you mean \"{c}\"?)"))
                .unwrap_or_default();
            return Err(err_key(
                source,
                &format!("models[{k}]"),
                format!("\"{model}\""),
                &format!("a registered contact model: {}{hint}", names.join(", ")),
            ));
        }
        if file.models[..k].contains(model) {
            return Err(err_key(source, &format!("models[{k}]"), format!("\"{model}\""), "each model once"));
        }
    }
    let base_model =
        crate::scenario::parse_scenario(&base_text, source, &file.set).map_err(|e| e.to_string())?.contact.model;
    let mut points = Vec::new();
    for model in &file.models {
        for &kappa in &kappas {
            for &mu in &mus {
                points.push(study_point(&file, &base_text, source, model, &base_model, kappa, mu, &points)?);
            }
        }
    }
    let models = file.models.clone();
    Ok(Study { file, kappas, mus, models, points })
}

/// The point (κ, μ) of `model`: the base scenario with the study's overrides, κ and μ, the
/// per-point overrides, and the model. A hard-sphere model keeps the soft contact's keys
/// (`walton-fitted` fits its operator to them); plain `walton` takes as its TC time, unless
/// the overrides give `contact.parameters.tc`, the contact time of the point's contact as
/// `lsd`, which `walton-fitted` uses too. Points of the base scenario's own model
/// (`base_model`) keep the plain names `kappa<κ>_mu<μ>`; the others are prefixed by theirs.
#[allow(clippy::too_many_arguments)]
fn study_point(
    file: &StudyFile,
    base_text: &str,
    source: &str,
    model: &str,
    base_model: &str,
    kappa: f64,
    mu: f64,
    points: &[Point],
) -> Result<Point, String> {
    let name = if model == base_model { point_name(kappa, mu) } else { format!("{model}_{}", point_name(kappa, mu)) };
    if points.iter().any(|p: &Point| p.name == name) {
        return Err(format!(
            "{source}: two points would be named {name}: give kappa and mu values differing in their first 4 decimals"
        ));
    }
    let mut sets = file.set.clone();
    sets.push(format!("contact.kappa={kappa:?}"));
    sets.push(format!("contact.mu={mu:?}"));
    for o in &file.overrides {
        let matches =
            |n: &Option<Number>, v: f64| n.as_ref().is_none_or(|n| n.value("").is_ok_and(|x| (x - v).abs() < 1e-9));
        if matches(&o.kappa, kappa) && matches(&o.mu, mu) {
            sets.extend(o.set.iter().cloned());
        }
    }
    let psource = format!("{source}, point {name}");
    let mut scenario = crate::scenario::parse_scenario(base_text, &psource, &sets).map_err(|e| e.to_string())?;
    if model == "walton" && !scenario.contact.parameters.contains_key("tc") {
        // The TC time: the soft contact time of the point's own contact, as lsd.
        let mut soft = scenario.clone();
        soft.contact.model = LSD.into();
        soft.contact.parameters = toml::Table::new();
        soft.resolve();
        let tc = dem_scenario::registry::Registry::builtin()
            .contact_time(&soft, &psource)
            .map_err(|e| format!("{psource}: the TC time of walton (the lsd contact time): {e}"))?;
        scenario.contact.parameters.insert("tc".into(), toml::Value::Float(tc));
    }
    scenario.contact.model = model.to_string();
    // Hard spheres need a gap at the start; the lattice's rows touch across the periodic sides
    // when a side is a whole number of diameters (the presets' beds): an event-driven point
    // starts from the random placement instead (with the same seed), written in its scenario.
    let event_driven = dem_scenario::registry::Registry::builtin().engine(model) == Some("event-driven")
        && scenario.contact.engine.as_deref() != Some("time-driven");
    if event_driven
        && scenario.particles.from.is_none()
        && scenario.particles.placement == crate::scenario::Placement::Lattice
    {
        scenario.particles.placement = crate::scenario::Placement::Random;
    }
    scenario.name = name.clone();
    if let Some(w) = file.collision_window.as_ref().filter(|w| w.steps > 0) {
        let last = scenario.stages.last().map(|s| s.dt_over_tc).unwrap_or(100.0);
        scenario.stages.push(Stage {
            name: COLLISION_STAGE.into(),
            dt_over_tc: last,
            steps: Some(w.steps),
            cycles: None,
            energy_every: None,
            dump_every: Some(w.dump_every),
            until_steady: false,
            max_steps: None,
        });
    }
    scenario.resolve();
    crate::validate::validate(&scenario, &psource).map_err(|e| e.to_string())?;
    Ok(Point { name, model: model.to_string(), kappa, mu, scenario })
}

/// Status of a point in `study.json`.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct PointState {
    /// Point name.
    pub name: String,
    /// Contact model (absent in studies before models were a list: `lsd`).
    #[serde(default = "lsd_name")]
    pub model: String,
    /// κ.
    pub kappa: f64,
    /// μ.
    pub mu: f64,
    /// `pending`, `running`, `analyzing`, `finished`, `failed`.
    pub status: String,
    /// The error of a failed point.
    pub error: Option<String>,
    /// `dem run` launches (fresh or --resume) by this study.
    pub runs: u32,
    /// `dem analyze` launches.
    pub analyses: u32,
    /// Process id of the point's current child process.
    pub pid: Option<u32>,
    /// Seconds since the epoch when it last started.
    pub started: Option<f64>,
    /// Seconds since the epoch when it finished or failed.
    pub ended: Option<f64>,
}

/// `study.json`.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct StudyState {
    /// Study name.
    pub study: String,
    /// Version of dem.
    pub dem_version: String,
    /// Parallel points.
    pub jobs: usize,
    /// Seconds since the epoch of the last write.
    pub updated: f64,
    /// Each point.
    pub points: Vec<PointState>,
}

fn lsd_name() -> String {
    LSD.into()
}

fn now() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_secs_f64()).unwrap_or(0.0)
}

fn write_state(dir: &Path, state: &mut StudyState) -> Result<(), String> {
    state.updated = now();
    let text = serde_json::to_string_pretty(state).map_err(|e| e.to_string())?;
    atomic_write(&dir.join("study.json"), text.as_bytes()).map_err(|e| e.to_string())
}

fn read_json(path: &Path) -> Option<Value> {
    serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()
}

/// Where a point stands, from its files.
#[derive(Clone, Debug, PartialEq)]
pub enum DiskState {
    /// Run completed and analysed.
    Finished,
    /// Run completed, analysis missing.
    NeedsAnalysis,
    /// The run failed with this error.
    Failed(String),
    /// A checkpoint to continue from.
    Resumable,
    /// Nothing usable: start it.
    Fresh,
}

/// Paths of a point.
pub struct PointPaths {
    /// The run directory.
    pub run: PathBuf,
    /// Its scenario file.
    pub scenario: PathBuf,
    /// The log.
    pub log: PathBuf,
}

/// The paths of point `name` in study directory `dir`.
pub fn point_paths(dir: &Path, name: &str) -> PointPaths {
    PointPaths {
        run: dir.join("points").join(name),
        scenario: dir.join("scenarios").join(format!("{name}.toml")),
        log: dir.join("logs").join(format!("{name}.log")),
    }
}

/// The analysis directories a finished point has (`analysis`, and `analysis-collisions` with a
/// collision window).
fn analysis_dirs(run: &Path, window: bool) -> Vec<PathBuf> {
    let mut v = vec![run.join("analysis")];
    if window {
        v.push(run.join("analysis-collisions"));
    }
    v
}

/// Where point `run` stands on disk.
pub fn disk_state(run: &Path, window: bool) -> DiskState {
    let summary = read_json(&run.join("summary.json"));
    let status = summary.as_ref().and_then(|s| s.get("status")).and_then(Value::as_str).unwrap_or("");
    match status {
        "completed" => {
            if analysis_dirs(run, window).iter().all(|a| a.join("summary.json").is_file()) {
                DiskState::Finished
            } else {
                DiskState::NeedsAnalysis
            }
        }
        "failed" => DiskState::Failed(
            summary.as_ref().and_then(|s| s.get("error")).and_then(Value::as_str).unwrap_or("failed").to_string(),
        ),
        _ if run.join("checkpoint.bin").is_file() || run.join("checkpoint.prev.bin").is_file() => DiskState::Resumable,
        _ => DiskState::Fresh,
    }
}

/// Whether process `pid` is alive and its command line mentions `needle` (Linux /proc).
fn alive_with(pid: u32, needle: &str) -> bool {
    match std::fs::read(format!("/proc/{pid}/cmdline")) {
        Ok(bytes) => {
            let cmd = String::from_utf8_lossy(&bytes).replace('\0', " ");
            // A zombie has an empty command line.
            let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
            let zombie = stat.rsplit_once(')').is_some_and(|(_, rest)| rest.trim_start().starts_with('Z'));
            !zombie && cmd.contains(needle)
        }
        Err(_) => false,
    }
}

/// What a slot is doing.
enum Phase {
    Run,
    Analyze(usize),
}

enum Proc {
    Child(Child),
    /// A process of an earlier, killed study, still running: waited for by polling.
    Adopted(u32, String),
}

struct Task {
    point: usize,
    phase: Phase,
    proc: Proc,
    started: Instant,
}

fn log_file(path: &Path) -> Result<std::fs::File, String> {
    if let Some(p) = path.parent() {
        std::fs::create_dir_all(p).map_err(|e| format!("cannot create {}: {e}", p.display()))?;
    }
    std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(|e| format!("cannot open {}: {e}", path.display()))
}

fn spawn(dem: &Path, args: &[&std::ffi::OsStr], log: &Path) -> Result<Child, String> {
    let out = log_file(log)?;
    let err = out.try_clone().map_err(|e| e.to_string())?;
    let mut command = Command::new(dem);
    // Each child in a process group of its own: a Ctrl-C at the terminal reaches the study
    // alone, which then stops each child with one SIGTERM (a second signal would make the
    // child exit at once, without its checkpoint).
    #[cfg(unix)]
    std::os::unix::process::CommandExt::process_group(&mut command, 0);
    command
        .args(args)
        .stdin(Stdio::null())
        .stdout(out)
        .stderr(err)
        .spawn()
        .map_err(|e| format!("cannot start {}: {e}", dem.display()))
}

/// The last `error:` line of a log, or its last line.
fn log_error(log: &Path) -> String {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    if let Some(k) = lines.iter().rposition(|l| l.starts_with("error:")) {
        return lines[k..].iter().take(3).copied().collect::<Vec<_>>().join(" ");
    }
    lines.last().map(|l| l.to_string()).unwrap_or_else(|| "no output".into())
}

/// The inputs of each analysis of a completed run: the run directory itself, or with a
/// collision window two directories of hard links (`frames-bed`, `frames-collisions`: the
/// scenario, energy.csv, summary.json and the dumps of the bed stages and of the window).
fn analysis_inputs(run: &Path, window: bool) -> Result<Vec<(PathBuf, PathBuf)>, String> {
    if !window {
        return Ok(vec![(run.to_path_buf(), run.join("analysis"))]);
    }
    let summary = read_json(&run.join("summary.json")).ok_or_else(|| format!("{}: no summary.json", run.display()))?;
    let stages = summary.get("stages").and_then(Value::as_array).cloned().unwrap_or_default();
    let before: u64 = stages
        .iter()
        .take(stages.len().saturating_sub(1))
        .filter_map(|s| s.get("steps_done").and_then(Value::as_u64))
        .sum();
    let mut bed = Vec::new();
    let mut coll = Vec::new();
    let dumps = run.join("dumps");
    for entry in std::fs::read_dir(&dumps).map_err(|e| format!("cannot read {}: {e}", dumps.display()))? {
        let entry = entry.map_err(|e| e.to_string())?;
        let name = entry.file_name().to_string_lossy().into_owned();
        let Some(step) =
            name.strip_prefix("dump.").and_then(|s| s.strip_suffix(".lammpstrj")).and_then(|s| s.parse::<u64>().ok())
        else {
            continue;
        };
        if step <= before { bed.push(name) } else { coll.push(name) }
    }
    let mut out = Vec::new();
    for (sub, names, analysis) in [("frames-bed", bed, "analysis"), ("frames-collisions", coll, "analysis-collisions")]
    {
        let d = run.join(sub);
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(d.join("dumps")).map_err(|e| format!("cannot create {}: {e}", d.display()))?;
        let link = |from: &Path, to: &Path| -> Result<(), String> {
            std::fs::hard_link(from, to)
                .or_else(|_| std::fs::copy(from, to).map(|_| ()))
                .map_err(|e| format!("cannot link {} to {}: {e}", from.display(), to.display()))
        };
        // summary.json gives the length of a stage run until steady (for the frames' times).
        for f in ["scenario.toml", "energy.csv", "summary.json"] {
            link(&run.join(f), &d.join(f))?;
        }
        for n in &names {
            link(&dumps.join(n), &d.join("dumps").join(n))?;
        }
        out.push((d, run.join(analysis)));
    }
    Ok(out)
}

fn say(quiet: bool, m: impl AsRef<str>) {
    if !quiet {
        eprintln!("{}", m.as_ref());
    }
}

fn hms(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    format!("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60)
}

/// Writes the study directory's files: study.toml and every point's scenario.
fn prepare_dir(dir: &Path, study: &Study) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let text = toml::to_string_pretty(&study.file).map_err(|e| e.to_string())?;
    atomic_write(&dir.join("study.toml"), text.as_bytes()).map_err(|e| e.to_string())?;
    for p in &study.points {
        let paths = point_paths(dir, &p.name);
        atomic_write(&paths.scenario, p.scenario.to_string().as_bytes()).map_err(|e| e.to_string())?;
    }
    Ok(())
}

fn load_dir_study(dir: &Path, args: &StudyArgs) -> Result<Study, String> {
    let path = dir.join("study.toml");
    let text =
        std::fs::read_to_string(&path).map_err(|e| format!("{} is not a study directory: {e}", dir.display()))?;
    let a = StudyArgs { kappa: vec![], mu: vec![], models: vec![], set: vec![], ..args.clone() };
    load_study(&text, &path.display().to_string(), dir, &a)
}

fn new_state(study: &Study, jobs: usize, old: Option<StudyState>) -> StudyState {
    let old = old.map(|s| s.points).unwrap_or_default();
    StudyState {
        study: study.file.name.clone(),
        dem_version: env!("CARGO_PKG_VERSION").into(),
        jobs,
        updated: now(),
        points: study
            .points
            .iter()
            .map(|p| {
                let o = old.iter().find(|o| o.name == p.name).cloned().unwrap_or_default();
                PointState {
                    name: p.name.clone(),
                    model: p.model.clone(),
                    kappa: p.kappa,
                    mu: p.mu,
                    status: "pending".into(),
                    ..o
                }
            })
            .collect(),
    }
}

/// Runs `dem study`. With `stop`, a stop request (a signal) stops the points running (each
/// `dem run` gets SIGTERM and checkpoints), leaves the study resumable and returns the signal's
/// number; `Ok(None)` when the study ran to its end.
pub fn study(args: &StudyArgs, stop: Option<&StopRequest>) -> Result<Option<i32>, String> {
    let dem = || {
        args.dem.as_deref().ok_or_else(|| {
            "StudyArgs.dem is not set: name the dem binary that runs the points (the command line fills it with its own executable)".to_string()
        })
    };
    if let Some(dir) = &args.collect {
        let study = load_dir_study(dir, args)?;
        let jobs = args.jobs.or(study.file.jobs).unwrap_or_else(cores);
        analyse_finished(dem()?, dir, &study, jobs, args.quiet)?;
        refresh_state(dir, &study, jobs)?;
        let index = report::write_report(dir, &study, args.quiet)?;
        say(false, format!("report: {}", index.display()));
        return Ok(None);
    }
    if let Some(kind) = &args.emit_jobs {
        if kind != "slurm" {
            return Err(format!("--emit-jobs {kind}: allowed: slurm"));
        }
    }
    let (study, dir, resuming) = if let Some(dir) = &args.resume {
        (load_dir_study(dir, args)?, dir.clone(), true)
    } else if let Some(file) = args.file.as_ref().filter(|f| args.emit_jobs.is_some() && f.join("study.toml").is_file())
    {
        (load_dir_study(file, args)?, file.clone(), true)
    } else {
        let (text, source, base_dir) = match (&args.file, &args.preset) {
            (Some(_), Some(_)) => return Err("give a study FILE or --preset, not both".into()),
            (Some(f), None) => (
                std::fs::read_to_string(f).map_err(|e| format!("cannot read study file {}: {e}", f.display()))?,
                f.display().to_string(),
                f.parent().map(Path::to_path_buf).unwrap_or_default(),
            ),
            (None, p) => {
                let name = p.as_deref().unwrap_or("quick");
                let t = study_preset_text(name).ok_or_else(|| {
                    format!("--preset {name}: unknown study preset; allowed: {}", STUDY_PRESETS.join(", "))
                })?;
                (t.to_string(), format!("study preset '{name}'"), PathBuf::from("."))
            }
        };
        let study = load_study(&text, &source, &base_dir, args)?;
        let dir = args.out.clone().unwrap_or_else(|| {
            PathBuf::from("studies").join(format!(
                "{}-{}",
                crate::rundir::path_component(&study.file.name),
                crate::output::timestamp(std::time::SystemTime::now())
            ))
        });
        (study, dir, false)
    };
    if args.print_config {
        print!("{}", toml::to_string_pretty(&study.file).map_err(|e| e.to_string())?);
        for p in &study.points {
            println!("# point {}: model {}, kappa {}, mu {}", p.name, p.model, p.kappa, p.mu);
        }
        return Ok(None);
    }
    // The lock comes before anything is written: of two studies started at once on one
    // directory, the second is refused before it can write study.toml.
    std::fs::create_dir_all(&dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let _lock = DirLock::acquire(&dir, LOCK_FILE, "dem study").map_err(|e| e.to_string())?;
    if !resuming {
        if dir.join("study.toml").exists() {
            return Err(format!(
                "{} already holds a study: continue it with --resume {}",
                dir.display(),
                dir.display()
            ));
        }
        prepare_dir(&dir, &study)?;
    }
    if args.emit_jobs.is_some() {
        let script = emit_slurm(&dir, &study)?;
        say(false, format!("{} points; job array script {}", study.points.len(), script.display()));
        return Ok(None);
    }
    let jobs = args.jobs.or(study.file.jobs).unwrap_or_else(cores);
    if let Some(signal) = run_points(dem()?, &dir, &study, jobs, args.quiet, args.retry_failed, stop)? {
        say(
            false,
            format!(
                "study stopped by {}: the points that were running stopped with a checkpoint; continue with dem study --resume {}",
                signal_name(signal),
                dir.display()
            ),
        );
        return Ok(Some(signal));
    }
    let index = report::write_report(&dir, &study, args.quiet)?;
    let state: StudyState =
        read_json(&dir.join("study.json")).and_then(|v| serde_json::from_value(v).ok()).unwrap_or_default();
    let failed: Vec<&PointState> = state.points.iter().filter(|p| p.status == "failed").collect();
    say(false, format!("report: {}", index.display()));
    if !failed.is_empty() {
        return Err(format!(
            "{} of {} points failed: {} (the report covers the others)",
            failed.len(),
            state.points.len(),
            failed.iter().map(|p| p.name.as_str()).collect::<Vec<_>>().join(", ")
        ));
    }
    Ok(None)
}

/// The lock of a study directory: the pid of the `dem study` working on it
/// ([`crate::rundir::DirLock`]).
pub const LOCK_FILE: &str = "study.lock";

fn cores() -> usize {
    std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)
}

/// Runs every unfinished point, `jobs` at a time, writing study.json at every change. When
/// `stop` is requested, sends SIGTERM to the processes running, waits for them (each `dem run`
/// writes a checkpoint), marks their points `pending` and returns the signal's number. The
/// points run as child processes of the binary `dem`.
pub fn run_points(
    dem: &Path,
    dir: &Path,
    study: &Study,
    jobs: usize,
    quiet: bool,
    retry_failed: bool,
    stop: Option<&StopRequest>,
) -> Result<Option<i32>, String> {
    let window = study.file.collision_window.as_ref().is_some_and(|w| w.steps > 0);
    let old: Option<StudyState> = read_json(&dir.join("study.json")).and_then(|v| serde_json::from_value(v).ok());
    let mut state = new_state(study, jobs, old.clone());
    let mut queue: Vec<usize> = Vec::new();
    let mut running: Vec<Task> = Vec::new();
    let t0 = Instant::now();
    for (k, p) in study.points.iter().enumerate() {
        let paths = point_paths(dir, &p.name);
        if !paths.scenario.is_file() {
            atomic_write(&paths.scenario, p.scenario.to_string().as_bytes()).map_err(|e| e.to_string())?;
        }
        // A process of a killed study still at work on this point: wait for it.
        let old_pid = old.as_ref().and_then(|o| o.points.iter().find(|o| o.name == p.name)).and_then(|o| o.pid);
        let needle = paths.run.display().to_string();
        if let Some(pid) = old_pid.filter(|&pid| alive_with(pid, &needle)) {
            say(quiet, format!("{}: adopting process {pid} left by an earlier study", p.name));
            state.points[k].status = "running".into();
            running.push(Task {
                point: k,
                phase: Phase::Run,
                proc: Proc::Adopted(pid, needle),
                started: Instant::now(),
            });
            continue;
        }
        state.points[k].pid = None;
        match disk_state(&paths.run, window) {
            DiskState::Finished => {
                state.points[k].status = "finished".into();
                state.points[k].error = None;
            }
            DiskState::Failed(e) if !retry_failed => {
                state.points[k].status = "failed".into();
                state.points[k].error = Some(e.clone());
                say(quiet, format!("{}: failed earlier ({e}); --retry-failed reruns it", p.name));
            }
            _ => queue.push(k),
        }
    }
    let total = study.points.len();
    let done0 = state.points.iter().filter(|p| p.status == "finished").count();
    say(
        quiet,
        format!("{}: {total} points, {done0} finished, {} to run, {jobs} at a time", dir.display(), queue.len()),
    );
    write_state(dir, &mut state)?;
    queue.reverse();
    loop {
        if let Some(signal) = stop.and_then(StopRequest::requested) {
            stop_points(dir, &mut state, &mut running, signal, t0, quiet)?;
            return Ok(Some(signal));
        }
        while running.len() < jobs {
            let Some(k) = queue.pop() else { break };
            let p = &study.points[k];
            let paths = point_paths(dir, &p.name);
            match start_point(dem, &paths, window, retry_failed) {
                Ok((phase, child, what)) => {
                    let ps = &mut state.points[k];
                    match phase {
                        Phase::Run => ps.runs += 1,
                        Phase::Analyze(_) => ps.analyses += 1,
                    }
                    ps.status = if matches!(phase, Phase::Run) { "running" } else { "analyzing" }.into();
                    ps.pid = Some(child.id());
                    ps.started = Some(now());
                    ps.error = None;
                    say(quiet, format!("[{}] started {} ({what})", hms(t0.elapsed().as_secs_f64()), p.name));
                    running.push(Task { point: k, phase, proc: Proc::Child(child), started: Instant::now() });
                }
                Err(e) => fail(&mut state, k, e, t0, quiet),
            }
            write_state(dir, &mut state)?;
        }
        if running.is_empty() {
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
        let mut k = 0;
        while k < running.len() {
            let exited = match &mut running[k].proc {
                Proc::Child(c) => match c.try_wait() {
                    Ok(Some(status)) => Some(status.success()),
                    Ok(None) => None,
                    Err(e) => return Err(format!("waiting for a point: {e}")),
                },
                Proc::Adopted(pid, needle) => (!alive_with(*pid, needle)).then_some(true),
            };
            let Some(success) = exited else {
                k += 1;
                continue;
            };
            let task = running.swap_remove(k);
            let p = &study.points[task.point];
            let paths = point_paths(dir, &p.name);
            let secs = task.started.elapsed().as_secs_f64();
            let next = match task.phase {
                Phase::Run => match disk_state(&paths.run, window) {
                    DiskState::NeedsAnalysis | DiskState::Finished => {
                        say(
                            quiet,
                            format!("[{}] {}: run done in {secs:.1} s", hms(t0.elapsed().as_secs_f64()), p.name),
                        );
                        Some(0)
                    }
                    DiskState::Failed(e) => {
                        fail(&mut state, task.point, e, t0, quiet);
                        None
                    }
                    DiskState::Resumable if matches!(task.proc, Proc::Adopted(..)) => {
                        // The adopted process ended without finishing (killed): resume it.
                        queue.push(task.point);
                        None
                    }
                    _ => {
                        let e = if success { "dem run ended without completing".into() } else { log_error(&paths.log) };
                        fail(&mut state, task.point, e, t0, quiet);
                        None
                    }
                },
                Phase::Analyze(i) => {
                    let written =
                        analysis_dirs(&paths.run, window).get(i).is_some_and(|a| a.join("summary.json").is_file());
                    if success {
                        Some(i + 1)
                    } else if written {
                        // Its data files were written; only the figures failed (e.g. no font).
                        say(
                            quiet,
                            format!("{}: dem analyze wrote its data but failed: {}", p.name, log_error(&paths.log)),
                        );
                        Some(i + 1)
                    } else {
                        fail(&mut state, task.point, format!("dem analyze: {}", log_error(&paths.log)), t0, quiet);
                        None
                    }
                }
            };
            if let Some(i) = next {
                match analysis_step(dem, &paths, window, i) {
                    Ok(Some(child)) => {
                        let ps = &mut state.points[task.point];
                        ps.analyses += 1;
                        ps.status = "analyzing".into();
                        ps.pid = Some(child.id());
                        running.push(Task {
                            point: task.point,
                            phase: Phase::Analyze(i),
                            proc: Proc::Child(child),
                            started: task.started,
                        });
                    }
                    Ok(None) => {
                        let ps = &mut state.points[task.point];
                        ps.status = "finished".into();
                        ps.pid = None;
                        ps.ended = Some(now());
                        let done = state.points.iter().filter(|p| p.status == "finished").count();
                        say(
                            quiet,
                            format!(
                                "[{}] finished {} in {:.1} s, run and analysis ({done}/{total} finished)",
                                hms(t0.elapsed().as_secs_f64()),
                                study.points[task.point].name,
                                task.started.elapsed().as_secs_f64()
                            ),
                        );
                    }
                    Err(e) => fail(&mut state, task.point, e, t0, quiet),
                }
            }
            write_state(dir, &mut state)?;
        }
    }
    let failed = state.points.iter().filter(|p| p.status == "failed").count();
    say(
        quiet,
        format!(
            "[{}] study done: {} finished, {failed} failed",
            hms(t0.elapsed().as_secs_f64()),
            state.points.iter().filter(|p| p.status == "finished").count()
        ),
    );
    Ok(None)
}

/// Stops the processes of `running` (SIGTERM; a `dem run` checkpoints and exits, a
/// `dem analyze` simply ends and is redone on resume), waits for them, and marks their points
/// `pending`.
fn stop_points(
    dir: &Path,
    state: &mut StudyState,
    running: &mut Vec<Task>,
    signal: i32,
    t0: Instant,
    quiet: bool,
) -> Result<(), String> {
    say(
        quiet,
        format!(
            "[{}] {}: stopping {} process(es)",
            hms(t0.elapsed().as_secs_f64()),
            signal_name(signal),
            running.len()
        ),
    );
    for task in running.iter() {
        match &task.proc {
            Proc::Child(c) => terminate(c.id()),
            Proc::Adopted(pid, _) => terminate(*pid),
        }
    }
    for mut task in running.drain(..) {
        match &mut task.proc {
            Proc::Child(c) => {
                let _ = c.wait();
            }
            Proc::Adopted(pid, needle) => {
                while alive_with(*pid, needle) {
                    std::thread::sleep(Duration::from_millis(50));
                }
            }
        }
        let ps = &mut state.points[task.point];
        ps.status = "pending".into();
        ps.pid = None;
    }
    write_state(dir, state)
}

fn fail(state: &mut StudyState, k: usize, e: String, t0: Instant, quiet: bool) {
    let ps = &mut state.points[k];
    ps.status = "failed".into();
    ps.pid = None;
    ps.ended = Some(now());
    say(quiet, format!("[{}] FAILED {}: {e}", hms(t0.elapsed().as_secs_f64()), ps.name));
    ps.error = Some(e);
}

/// Starts the next process of a point that is not finished: its run (fresh or resumed) or,
/// for a completed run, its first analysis.
fn start_point(
    dem: &Path,
    paths: &PointPaths,
    window: bool,
    retry_failed: bool,
) -> Result<(Phase, Child, &'static str), String> {
    let os = |s: &str| std::ffi::OsString::from(s);
    match disk_state(&paths.run, window) {
        DiskState::NeedsAnalysis | DiskState::Finished => {
            let child = analysis_step(dem, paths, window, 0)?.ok_or("nothing to analyse")?;
            Ok((Phase::Analyze(0), child, "analysis"))
        }
        DiskState::Resumable => {
            let args = [os("run"), os("--resume"), paths.run.clone().into_os_string(), os("--quiet")];
            let refs: Vec<&std::ffi::OsStr> = args.iter().map(|a| a.as_os_str()).collect();
            Ok((Phase::Run, spawn(dem, &refs, &paths.log)?, "dem run --resume"))
        }
        DiskState::Failed(e) if !retry_failed => Err(e),
        DiskState::Failed(_) | DiskState::Fresh => {
            // --overwrite: a failed run retried, or a directory with nothing usable, starts afresh.
            let args = [
                os("run"),
                paths.scenario.clone().into_os_string(),
                os("--out"),
                paths.run.clone().into_os_string(),
                os("--overwrite"),
                os("--quiet"),
            ];
            let refs: Vec<&std::ffi::OsStr> = args.iter().map(|a| a.as_os_str()).collect();
            Ok((Phase::Run, spawn(dem, &refs, &paths.log)?, "dem run"))
        }
    }
}

/// Starts analysis `i` of a completed run (None when every analysis is done).
fn analysis_step(dem: &Path, paths: &PointPaths, window: bool, i: usize) -> Result<Option<Child>, String> {
    let inputs = analysis_inputs(&paths.run, window)?;
    let Some((input, out)) = inputs.get(i) else { return Ok(None) };
    let args = [
        std::ffi::OsString::from("analyze"),
        input.clone().into_os_string(),
        "--out".into(),
        out.clone().into_os_string(),
        "--quiet".into(),
    ];
    let refs: Vec<&std::ffi::OsStr> = args.iter().map(|a| a.as_os_str()).collect();
    spawn(dem, &refs, &paths.log).map(Some)
}

/// `--collect`: analyses completed runs lacking their analysis (the points may have run
/// elsewhere), then leaves the rest as they are.
fn analyse_finished(dem: &Path, dir: &Path, study: &Study, jobs: usize, quiet: bool) -> Result<(), String> {
    let window = study.file.collision_window.as_ref().is_some_and(|w| w.steps > 0);
    let mut pending: Vec<&Point> = study
        .points
        .iter()
        .filter(|p| disk_state(&point_paths(dir, &p.name).run, window) == DiskState::NeedsAnalysis)
        .collect();
    let mut running: Vec<(&Point, usize, Child)> = Vec::new();
    loop {
        while running.len() < jobs.max(1) {
            let Some(p) = pending.pop() else { break };
            if let Some(c) = analysis_step(dem, &point_paths(dir, &p.name), window, 0)? {
                say(quiet, format!("analysing {}", p.name));
                running.push((p, 0, c));
            }
        }
        if running.is_empty() {
            return Ok(());
        }
        std::thread::sleep(Duration::from_millis(100));
        let mut k = 0;
        while k < running.len() {
            match running[k].2.try_wait().map_err(|e| e.to_string())? {
                None => k += 1,
                Some(status) => {
                    let (p, i, _) = running.swap_remove(k);
                    let run = point_paths(dir, &p.name).run;
                    let written = analysis_dirs(&run, window).get(i).is_some_and(|a| a.join("summary.json").is_file());
                    if !status.success() {
                        say(
                            false,
                            format!("{}: dem analyze failed: {}", p.name, log_error(&point_paths(dir, &p.name).log)),
                        );
                    }
                    // Data written but figures failed (e.g. no font): go on with the next analysis.
                    if status.success() || written {
                        if let Some(c) = analysis_step(dem, &point_paths(dir, &p.name), window, i + 1)? {
                            running.push((p, i + 1, c));
                        }
                    }
                }
            }
        }
    }
}

/// Sets each point's status in study.json from its files (after `--collect`: the points may
/// have run elsewhere); a failed point keeps its recorded error when its files have none.
fn refresh_state(dir: &Path, study: &Study, jobs: usize) -> Result<(), String> {
    let window = study.file.collision_window.as_ref().is_some_and(|w| w.steps > 0);
    let old: Option<StudyState> = read_json(&dir.join("study.json")).and_then(|v| serde_json::from_value(v).ok());
    let mut state = new_state(study, jobs, old);
    for (k, p) in study.points.iter().enumerate() {
        let ps = &mut state.points[k];
        ps.pid = None;
        match disk_state(&point_paths(dir, &p.name).run, window) {
            DiskState::Finished => {
                ps.status = "finished".into();
                ps.error = None;
            }
            DiskState::Failed(e) => {
                ps.status = "failed".into();
                ps.error = Some(e);
            }
            _ if ps.error.is_some() => ps.status = "failed".into(),
            _ => {}
        }
    }
    write_state(dir, &mut state)
}

fn sh_quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', "'\\''"))
}

/// Writes `DIR/jobs/slurm.sh` (a job array, one task per point: `dem run` of the point's
/// scenario, `--resume` when it has a checkpoint, then `dem analyze`) and `DIR/jobs/points.txt`.
pub fn emit_slurm(dir: &Path, study: &Study) -> Result<PathBuf, String> {
    let abs = std::path::absolute(dir).unwrap_or_else(|_| dir.to_path_buf());
    let window = study.file.collision_window.as_ref().is_some_and(|w| w.steps > 0);
    let names: Vec<&str> = study.points.iter().map(|p| p.name.as_str()).collect();
    let mut s = String::new();
    let n = names.len();
    let _ = writeln!(s, "#!/bin/bash");
    let _ =
        writeln!(s, "# dem study '{}': {n} points, one array task each. Submit: sbatch jobs/slurm.sh", study.file.name);
    let _ = writeln!(s, "# from the study directory; afterwards: dem study --collect {}", abs.display());
    let _ = writeln!(s, "#SBATCH --job-name=dem-study-{}", study.file.name);
    let _ = writeln!(s, "#SBATCH --array=0-{}", n.saturating_sub(1));
    let _ = writeln!(s, "#SBATCH --cpus-per-task=1");
    let _ = writeln!(s, "#SBATCH --output={}/logs/slurm-%A_%a.log", abs.display());
    let _ = writeln!(s, "set -euo pipefail");
    let _ = writeln!(s, "DEM=${{DEM:-dem}}");
    let _ = writeln!(s, "STUDY={}", sh_quote(&abs.display().to_string()));
    let _ = writeln!(s, "POINTS=({})", names.join(" "));
    let _ = writeln!(s, "P=${{POINTS[$SLURM_ARRAY_TASK_ID]}}");
    let _ = writeln!(s, "RUN=\"$STUDY/points/$P\"");
    let _ = writeln!(
        s,
        "if [ -f \"$RUN/checkpoint.bin\" ] && ! grep -q '\"completed\"' \"$RUN/summary.json\" 2>/dev/null; then"
    );
    let _ = writeln!(s, "  \"$DEM\" run --resume \"$RUN\" --quiet");
    let _ = writeln!(s, "elif ! grep -q '\"completed\"' \"$RUN/summary.json\" 2>/dev/null; then");
    let _ = writeln!(s, "  \"$DEM\" run \"$STUDY/scenarios/$P.toml\" --out \"$RUN\" --overwrite --quiet");
    let _ = writeln!(s, "fi");
    if window {
        let _ =
            writeln!(s, "# the bed and collision-window frames are analysed apart by: dem study --collect \"$STUDY\"");
    } else {
        let _ = writeln!(s, "\"$DEM\" analyze \"$RUN\" --quiet");
    }
    // Slurm does not create the directory of --output.
    std::fs::create_dir_all(dir.join("logs")).map_err(|e| format!("cannot create {}/logs: {e}", dir.display()))?;
    let path = dir.join("jobs").join("slurm.sh");
    atomic_write(&path, s.as_bytes()).map_err(|e| e.to_string())?;
    let mut list = String::new();
    for (k, name) in names.iter().enumerate() {
        let _ = writeln!(list, "{k} {name} scenarios/{name}.toml");
    }
    atomic_write(&dir.join("jobs").join("points.txt"), list.as_bytes()).map_err(|e| e.to_string())?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let _ = std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755));
    }
    Ok(path)
}
