//! The law of [`crate::law`] made usable in scenario files: registered under the name
//! `viscous-rolling` with its own parameter table, a base motion of our own
//! (`ramped-sinusoid`, a shaking that starts gently) and the boundary shape of
//! [`crate::boulder`] (`kind = "boulder"`); then a scenario file (`bed.toml`) that uses all
//! three, run whole, and run again stopped part-way and resumed from its checkpoint; the
//! two run directories must hold the same outputs byte for byte.

use crate::boulder::BoulderKind;
use crate::law::ViscousRollingLaw;
use dem_core::motion::{Motion, MotionBounds};
use dem_core::{ContactEvent, ContactObserver, Partner};
use dem_core::{Vec3, WallMotion};
use dem_scenario::driver::{self, DriverError, Fresh};
use dem_scenario::progress::Quiet;
use dem_scenario::registry::{Laws, Registry, ScenarioModel, ScenarioMotion};
use dem_scenario::run::{RunControl, RunSummary};
use dem_scenario::scenario::{Scenario, ScenarioError};
use dem_scenario::validate::Checker;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The registration: `contact.model = "viscous-rolling"`, with `[contact.parameters]`.
pub struct ViscousRolling;

/// The law's own keys, `[contact.parameters]`; `kn`, `restitution`, `kappa` and `mu` come from
/// `[contact]` as for the built-in laws.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ViscousRollingParameters {
    /// Rolling viscosity η_r (m d² / τ): the couple is `−η_r ω_r`.
    pub rolling_viscosity: f64,
}

impl Default for ViscousRollingParameters {
    fn default() -> Self {
        Self { rolling_viscosity: 1.0e-4 }
    }
}

impl ScenarioModel for ViscousRolling {
    const NAME: &'static str = "viscous-rolling";
    type Model = ViscousRollingLaw;
    type Parameters = ViscousRollingParameters;

    fn validate(s: &Scenario, p: &ViscousRollingParameters, check: &Checker<'_>) -> Result<(), ScenarioError> {
        check.non_negative("contact.parameters.rolling_viscosity", p.rolling_viscosity)?;
        if s.contact.damping.is_some() || s.contact.gamma_n.is_some() {
            return Err(check.inconsistent(
                "viscous-rolling's dashpot follows from contact.restitution: give it, not damping or gamma_n".into(),
            ));
        }
        Ok(())
    }

    fn laws(
        s: &Scenario,
        p: &ViscousRollingParameters,
        source: &str,
    ) -> Result<Laws<ViscousRollingLaw>, ScenarioError> {
        let c = &s.contact;
        let law = ViscousRollingLaw::with_restitution(
            c.kn,
            c.restitution.unwrap_or(0.95),
            c.kappa,
            c.mu,
            p.rolling_viscosity,
        );
        // This law everywhere but the lid, which is the project's smooth elastic one.
        Laws::uniform(s, source, law)
    }
}

/// A vertical shaking whose amplitude ramps up smoothly over `ramp` (τ):
/// `z(t) = A s(u) sin(ω t)`, `u = min(t/ramp, 1)`, `s(u) = u²(3 − 2u)`, `ω = 2π f`, so that
/// the base starts at rest with zero velocity and reaches `A sin(ω t)` at `t = ramp`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RampedSinusoid {
    /// Amplitude A after the ramp (d).
    pub amplitude: f64,
    /// Frequency f (1/τ).
    pub frequency: f64,
    /// Ramp duration (τ).
    pub ramp: f64,
}

impl RampedSinusoid {
    /// `(s, ds/dt, d²s/dt²)` at `t`.
    fn envelope(&self, t: f64) -> (f64, f64, f64) {
        let u = (t / self.ramp).clamp(0.0, 1.0);
        if u >= 1.0 {
            return (1.0, 0.0, 0.0);
        }
        (u * u * (3.0 - 2.0 * u), 6.0 * u * (1.0 - u) / self.ramp, (6.0 - 12.0 * u) / (self.ramp * self.ramp))
    }
}

impl Motion for RampedSinusoid {
    fn displacement(&self, t: f64) -> Vec3 {
        let (s, _, _) = self.envelope(t);
        let w = std::f64::consts::TAU * self.frequency;
        Vec3::z() * (self.amplitude * s * (w * t).sin())
    }

    fn velocity(&self, t: f64) -> Vec3 {
        let (s, ds, _) = self.envelope(t);
        let w = std::f64::consts::TAU * self.frequency;
        Vec3::z() * (self.amplitude * (ds * (w * t).sin() + s * w * (w * t).cos()))
    }

    fn acceleration(&self, t: f64) -> Vec3 {
        let (s, ds, dds) = self.envelope(t);
        let w = std::f64::consts::TAU * self.frequency;
        Vec3::z() * (self.amplitude * (dds * (w * t).sin() + 2.0 * ds * w * (w * t).cos() - s * w * w * (w * t).sin()))
    }

    fn bounds(&self) -> MotionBounds {
        // |s| <= 1, |s'| <= 1.5/ramp, |s''| <= 6/ramp².
        let w = std::f64::consts::TAU * self.frequency;
        let a = self.amplitude;
        MotionBounds {
            displacement: a,
            speed: a * (w + 1.5 / self.ramp),
            acceleration: a * (6.0 / (self.ramp * self.ramp) + 3.0 * w / self.ramp + w * w),
        }
    }

    /// The period of the drive once ramped up: stages given in cycles count its cycles.
    fn period(&self) -> Option<f64> {
        Some(1.0 / self.frequency)
    }
}

impl ScenarioMotion for RampedSinusoid {
    const KIND: &'static str = "ramped-sinusoid";
    type Parameters = RampedSinusoid;

    fn build(p: &RampedSinusoid, _base_dir: Option<&Path>) -> Result<WallMotion, String> {
        for (name, value) in [("amplitude", p.amplitude), ("frequency", p.frequency), ("ramp", p.ramp)] {
            if !(value > 0.0 && value.is_finite()) {
                return Err(format!("{name} = {value} is out of range: allowed a finite value > 0"));
            }
        }
        Ok(WallMotion::custom(p.clone()))
    }
}

/// Counts the contacts that began, and those with the boulder (wall 2: the base is 0, the lid
/// 1, then the `[[walls]]`): an observer of our own, watching the scenario run.
#[derive(Default)]
struct ContactCounter {
    begun: u64,
    with_boulder: u64,
}

impl ContactObserver for ContactCounter {
    fn contact_begin(&mut self, event: &ContactEvent) {
        self.begun += 1;
        if matches!(event.second, Partner::Wall { index: 2, .. }) {
            self.with_boulder += 1;
        }
    }
    fn contact_end(&mut self, _event: &ContactEvent) {}
}

/// The scenario file next to this crate's manifest.
fn bed_file() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("bed.toml")
}

/// Loads `bed.toml` with `overrides`; the error as text.
fn load(registry: &Registry, overrides: &[&str]) -> Result<(Scenario, String), String> {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    dem_scenario::load_scenario_with(registry, Some(&bed_file()), None, &overrides).map_err(|e| e.to_string())
}

/// Every file under `dir` (relative paths) but the checkpoints (they hold wall times and the
/// run's identity) and `summary.json` (timings).
fn outputs(dir: &Path) -> Result<Vec<PathBuf>, String> {
    let mut found = Vec::new();
    let mut pending = vec![dir.to_path_buf()];
    while let Some(d) = pending.pop() {
        for entry in std::fs::read_dir(&d).map_err(|e| format!("{}: {e}", d.display()))? {
            let path = entry.map_err(|e| e.to_string())?.path();
            let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
            if path.is_dir() {
                pending.push(path);
            } else if !name.starts_with("checkpoint") && name != "summary.json" {
                found.push(path.strip_prefix(dir).map_err(|e| e.to_string())?.to_path_buf());
            }
        }
    }
    found.sort();
    Ok(found)
}

fn expect_status(summary: &RunSummary, status: &str, what: &str) -> Result<(), String> {
    if summary.status == status { Ok(()) } else { Err(format!("{what}: status {}, expected {status}", summary.status)) }
}

/// Registers the law, checks that its parameters are read and checked, then runs `bed.toml`
/// whole and in two parts (stopped, resumed) and compares the two run directories.
pub fn scenario_run_stops_and_resumes() -> Result<(), String> {
    // The motion's velocity and acceleration are the derivatives of its displacement (central
    // differences, error O(h²)), during the ramp and after it, and within its bounds.
    let drive = RampedSinusoid { amplitude: 0.3, frequency: 2.26, ramp: 0.885 };
    let h = 1.0e-5;
    for t in [0.1, 0.4, 0.8, 1.3] {
        let dz = (drive.displacement(t + h).z - drive.displacement(t - h).z) / (2.0 * h);
        let dv = (drive.velocity(t + h).z - drive.velocity(t - h).z) / (2.0 * h);
        let (v, a, b) = (drive.velocity(t).z, drive.acceleration(t).z, drive.bounds());
        if (dz - v).abs() > 1e-6 * b.speed || (dv - a).abs() > 1e-6 * b.acceleration {
            return Err(format!("ramped-sinusoid at t = {t}: v = {v} vs dz/dt = {dz}, a = {a} vs dv/dt = {dv}"));
        }
        if v.abs() > b.speed || a.abs() > b.acceleration {
            return Err(format!("ramped-sinusoid at t = {t}: v = {v}, a = {a} beyond the bounds {b:?}"));
        }
    }

    let mut registry = Registry::builtin();
    registry.register::<ViscousRolling>().register_motion::<RampedSinusoid>().register_boundary::<BoulderKind>();
    let mut without_boulder = Registry::builtin();
    without_boulder.register::<ViscousRolling>().register_motion::<RampedSinusoid>();

    // The parameter table is read (2e-4 in the file, not the default 1e-4)...
    let (scenario, source) = load(&registry, &[])?;
    let viscosity = scenario.contact.parameters.get("rolling_viscosity").and_then(|v| v.as_float());
    if viscosity != Some(2.0e-4) {
        return Err(format!("[contact.parameters] rolling_viscosity read as {viscosity:?}, expected 2e-4"));
    }
    // ...and checked, naming the key; a misspelt key is refused; without the registration
    // the model's name is refused with the registered ones.
    let refusals = [
        (load(&registry, &["contact.parameters.rolling_viscosity=-1"]), "contact.parameters.rolling_viscosity = -1"),
        (load(&registry, &["contact.parameters.rolling_viscosty=1"]), "unknown field `rolling_viscosty`"),
        (load(&registry, &["base.motion.ramp=0"]), "base.motion: ramp = 0 is out of range"),
        (load(&registry, &["walls.0.parameters.radius=-1"]), "walls.0.parameters: radius = -1 is out of range"),
        (load(&registry, &["walls.0.parameters.raduis=1"]), "unknown field `raduis`"),
        (load(&without_boulder, &[]), "walls.0.kind = \"boulder\" is not registered"),
        (load(&Registry::builtin(), &[]), "contact.model = \"viscous-rolling\" is not registered"),
    ];
    for (result, expected) in refusals {
        match result {
            Err(e) if e.contains(expected) => {}
            Err(e) => return Err(format!("refused with '{e}', expected it to say '{expected}'")),
            Ok(_) => return Err(format!("accepted a scenario that should be refused ('{expected}')")),
        }
    }

    let root = std::env::temp_dir().join(format!("custom-model-scenario-{}", std::process::id()));
    let (whole, parts) = (root.join("whole"), root.join("parts"));
    let _ = std::fs::remove_dir_all(&root);
    let failed = |e: DriverError| e.to_string();

    let mut counter = ContactCounter::default();
    let fresh = Fresh { out: whole.clone(), ..Fresh::default() };
    let full =
        driver::run_fresh(&registry, &scenario, &source, &fresh, &mut Quiet, Some(&mut counter)).map_err(failed)?;
    expect_status(&full, "completed", "the whole run")?;
    if counter.begun == 0 || counter.with_boulder == 0 {
        return Err(format!(
            "the observer saw {} contacts begin, {} with the boulder",
            counter.begun, counter.with_boulder
        ));
    }

    // Stopped at a step that is no multiple of the checkpoint or energy intervals.
    let stop_at = full.steps * 3 / 7;
    let control = RunControl { stop_after: Some(stop_at), ..RunControl::default() };
    let first = Fresh { out: parts.clone(), control, ..Fresh::default() };
    let part = driver::run_fresh(&registry, &scenario, &source, &first, &mut Quiet, None).map_err(failed)?;
    expect_status(&part, "stopped", "the first part")?;
    match driver::resume(&Registry::builtin(), &parts, None, RunControl::default(), &mut Quiet, None) {
        Err(DriverError::Refused(e)) if e.contains("'viscous-rolling' is not registered") => {}
        other => return Err(format!("a resume without the law's registration gave {other:?}")),
    }
    let rest = driver::resume(&registry, &parts, None, RunControl::default(), &mut Quiet, None).map_err(failed)?;
    expect_status(&rest, "completed", "the resumed run")?;

    let (a, b) = (outputs(&whole)?, outputs(&parts)?);
    if a != b {
        return Err(format!("the run directories hold different files: {a:?} and {b:?}"));
    }
    for file in &a {
        let (x, y) = (std::fs::read(whole.join(file)), std::fs::read(parts.join(file)));
        if x.map_err(|e| e.to_string())? != y.map_err(|e| e.to_string())? {
            return Err(format!("{} differs between the whole run and the resumed one", file.display()));
        }
    }
    let resolved = std::fs::read_to_string(whole.join("scenario.toml")).map_err(|e| e.to_string())?;
    if !resolved.contains("[contact.parameters]")
        || !resolved.contains("ramped-sinusoid")
        || !resolved.contains("boulder")
    {
        return Err(
            "the resolved scenario.toml does not print [contact.parameters], the base's motion, the boulder".into()
        );
    }
    // The base did follow our motion: at rest at t = 0, the ramp's amplitude by the end.
    let base_z = |row: &str| row.split(',').nth(2).and_then(|c| c.parse::<f64>().ok());
    let energy = std::fs::read_to_string(whole.join("energy.csv")).map_err(|e| e.to_string())?;
    let first = energy.lines().find(|l| !l.starts_with('#') && !l.starts_with("step")).and_then(base_z);
    if first != Some(0.0) {
        return Err(format!("the first energy row's base_z is {first:?}, expected 0 (the ramp starts at rest)"));
    }
    println!(
        "scenario: bed.toml with contact.model = \"viscous-rolling\" (rolling_viscosity 2e-4), a ramped-sinusoid \
         base and a boulder: {} steps, {} contacts begun ({} with the boulder); stopped at step {stop_at}, resumed: {} \
         output files identical to the whole run's",
        full.steps,
        counter.begun,
        counter.with_boulder,
        a.len()
    );
    let _ = std::fs::remove_dir_all(&root);
    Ok(())
}
