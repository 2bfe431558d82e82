//! `contact.model = "walton"`: Walton's hard spheres run event by event ([`dem_event`]) on a
//! scenario's bed, registered like any law but with an engine of its own
//! ([`crate::registry::ModelEngine`]).
//!
//! ```toml
//! [contact]
//! model = "walton"
//! restitution = 0.95   # e_n (required)
//! mu = 0.5             # friction coefficient
//! kappa = 0.75         # only for the collision quantities (ψ₁, ψ₂, X)
//! [contact.parameters]
//! tc = 3.1e-4          # TC model's time (τ, required): a collision of a body that collided
//!                      # less than tc before is elastic and smooth (Luding and McNamara 1998)
//! beta0 = 0.35         # tangential restitution of sticking impacts; default: the β at X = 100
//!                      # of the soft `lsd` contact that [contact]'s kn, restitution, kappa and
//!                      # mu describe, measured by the binary-collision driver (dem_core::fit)
//! ```
//!
//! `contact.model = "walton-fitted"` ([`WaltonFitted`]) runs the same engine with the
//! [`FittedOperator`]: `β(X)` and `e_n(v_n)` measured by the binary-collision driver on the
//! soft law that `contact.fit_model` names (`"lsd"`, the default, or `"hertz-mindlin"`), built
//! from the rest of `[contact]` and `[base]` (pair tables from the particle law, wall tables
//! from the base law; [`crate::registry::fit_operator`]). The TC time is that soft law's
//! contact time (the one its stages' `dt_over_tc` divide); the stages last as long as that
//! soft run's. `[contact.parameters]` are the soft law's. The tables are written to
//! `fitted-operator.json` in the run directory with the parameter set they were fitted for; a
//! run into a directory whose `fitted-operator.json` has the same parameter set reads them
//! from there instead of fitting again (so `--overwrite` reruns and studies do not refit).
//!
//! ```toml
//! [contact]
//! model = "walton-fitted"
//! fit_model = "lsd"      # the soft law fitted (default "lsd")
//! kn = 1e8
//! restitution = 0.95     # required: the nominal e_n of X
//! kappa = 0.75
//! mu = 0.5
//! ```
//!
//! What a run does so far: the particles placed as the `lsd` run of the same scenario places
//! them, a base (its sinusoid or a built-in motion) and a smooth elastic lid, the box (periodic
//! unless closed along x or y);
//! each stage lasts as long in time as the `lsd` run's (its steps × dt), energy rows at the
//! same times as that run's (every `energy_every` × dt), `energy.csv` with the soft run's
//! columns (`step` the soft run's step at the row's time, as in the dumps; `contacts` and `wall_contacts` are 0: hard spheres have no
//! lasting contacts), `collisions.csv` with `time,i,j,binary,v_n,v_s,v_s_post,beta,psi1,psi2,x,
//! e_n_measured,regime,tc,z` (`z` the contact point's height) when `analysis.collisions` is on, and `summary.json`, dumps at the soft run's dump steps (copies of the particles advanced to
//! those instants), in-situ profiles and distributions sampled likewise (stresses kinetic
//! only), collisions and samples in the analysed stages. Checkpoints (`checkpoint.bin`, as
//! the soft engine writes them: at the start, every `checkpoint.every_steps` *events* or
//! `checkpoint.every_minutes`, at a stop and at the end) hold the engine's whole state
//! ([`EventState`]: each body's local time, flight, counter and predicted events, the cell
//! lists; the queue is rebuilt from them) and the instant reached; `--stop-after N` stops after
//! N events, `--stop-at-time T` with the clock at T, a signal between events; `--resume`
//! continues to the same bytes as a run never stopped (`crates/cli/tests/event_restart.rs`).
//! `[[walls]]` of kind `"plane"` and `"cylinder"` are hard walls of the event-driven engine
//! ([`dem_event::walls`]) with their motion (or the base's, `moves_with_base`): `law =
//! "particle"` collides by the particles' operator, `law = "smooth"` elastic and smooth (its
//! `kn` unused; a restitution below 1 refused). A box closed along x or y
//! (`box.periodic_x/periodic_y = false`) is closed by its `[[walls]]`, as in the soft run. Not
//! yet: walls of kind `"mesh"` or a registered kind (refused with a message, before anything is
//! written).
//!
//! `contact.engine = "time-driven"` runs either model in the soft engine instead, the operator
//! as a contact law ([`ImpulseLaw`], velocity Verlet only; docs/physics.md §10) timed by the
//! soft law's contact time: with everything a soft run has (walls, dumps, samples,
//! checkpoints). There is no TC model there: a time-driven bed cannot collapse.

use crate::build::ResolvedStage;
use crate::checkpoint::{
    CHECKPOINT_FILE, CheckpointHead, PREVIOUS_CHECKPOINT_FILE, RunPosition, decode_as, encode, write_rotating,
};
use crate::driver::{DriverError, Fresh};
use crate::output::{EnergyLog, OutputError, atomic_write};
use crate::progress::Progress;
use crate::registry::{
    Laws, Lsd, ModelEngine, RunObserver, ScenarioModel, TimeDriven, parameters_of_table, resume_laws, run_laws,
    write_parameters,
};
use crate::run::{ENERGY_HEADER, RunControl, RunError, RunSummary, StageSummary};
use crate::rundir::{DirWatch, RunIdentity, prepare_fresh};
use crate::scenario::{Scenario, ScenarioError};
use crate::signals::StopRequest;
use crate::validate::Checker;
use crate::walls_spec::{WallKind, WallLawKind, WallSpec};
use dem_analysis::EnergySample;
use dem_analysis::profiles::BaseState;
use dem_contact::{CollisionOperator, CollisionQuantities, FittedOperator, FittedTables, ImpulseLaw, WaltonOperator};
use dem_core::fit::FitOptions;
use dem_core::{WallFacing, WallMotion};
use dem_event::walls::{Cylinder, Plane, Wall};
use dem_event::{EventBox, EventSimulation, EventState, HardPlane, PlaneRule};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::Path;

/// The header of the event-driven `collisions.csv` (issue contract: columns are appended,
/// never renamed or moved). `z` (length, lab frame) is the height of the contact point at the
/// collision, `dem_event::CollisionRecord::contact_point`: the first body's centre plus its
/// radius along the normal (on a wall, the centre minus the radius towards it; between two
/// touching spheres, the point where they touch).
pub const EVENT_COLLISIONS_HEADER: &str =
    "time,i,j,binary,v_n,v_s,v_s_post,beta,psi1,psi2,x,e_n_measured,regime,tc,z\n";

/// `[contact.parameters]` of `walton`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WaltonParameters {
    /// Tangential restitution β₀ of sticking impacts (−1 ≤ β₀ ≤ 1); default: the soft `lsd`
    /// contact's β at X = 100 (module docs).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub beta0: Option<f64>,
    /// The TC model's time (τ, > 0; required).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tc: Option<f64>,
}

/// The registered model `walton`, run by the event-driven engine.
#[derive(Clone, Copy, Debug, Default)]
pub struct Walton;

fn parameters(s: &Scenario, source: &str) -> Result<WaltonParameters, ScenarioError> {
    parameters_of_table(&s.contact.parameters, "walton", source)
}

/// β₀ from the soft `lsd` contact of `[contact]`: the fitted pair table's value at its
/// largest X ([`crate::registry::fit_operator`], the fit `walton-fitted` runs).
fn fitted_beta0(s: &Scenario, source: &str) -> Result<f64, ScenarioError> {
    let operator = crate::registry::fit_operator::<Lsd>(&as_lsd(s), source, &FitOptions::default())?;
    Ok(operator.pair().tables().beta.last().copied().unwrap_or(-1.0))
}

impl ModelEngine for Walton {
    fn name(&self) -> &'static str {
        "walton"
    }

    fn engine(&self) -> &'static str {
        "event-driven"
    }

    fn wall_keys(&self) -> &'static [&'static str] {
        &[]
    }

    fn resolve(&self, s: &mut Scenario, source: &str) -> Result<(), ScenarioError> {
        let mut p = parameters(s, source)?;
        if p.beta0.is_none() && p.tc.is_some() && s.contact.restitution.is_some() {
            p.beta0 = Some(fitted_beta0(s, source)?);
        }
        write_parameters(s, &p, "walton", source)
    }

    fn validate(&self, s: &Scenario, check: &Checker<'_>) -> Result<(), ScenarioError> {
        let p = parameters(s, check.source())?;
        let Some(tc) = p.tc else {
            return Err(check.inconsistent(
                "contact.model = \"walton\" needs contact.parameters.tc (the TC model's time, tau; \
                 a soft contact's duration, e.g. 3.1e-4 for kn = 1e8 on a wall)"
                    .into(),
            ));
        };
        check.positive("contact.parameters.tc", tc)?;
        if let Some(beta0) = p.beta0 {
            check.range("contact.parameters.beta0", beta0, (-1.0..=1.0).contains(&beta0), "-1 <= beta0 <= 1")?;
        }
        let Some(e) = s.contact.restitution else {
            return Err(check.inconsistent(
                "contact.model = \"walton\" needs contact.restitution (e_n; damping and gamma_n are soft-contact keys)"
                    .into(),
            ));
        };
        check.range("contact.restitution", e, e > 0.0 && e <= 1.0, "0 < e_n <= 1")?;
        check.non_negative("contact.mu", s.contact.mu)?;
        if s.contact.fit_model.is_some() {
            return Err(check.inconsistent(
                "contact.fit_model is read by contact.model = \"walton-fitted\" alone (walton takes e_n, beta0 and mu as given)"
                    .into(),
            ));
        }
        match engine_of(s, check.source())? {
            Engine::EventDriven => event_driven_limits(s, check, "walton"),
            Engine::TimeDriven => time_driven_limits(s, check, "walton"),
        }
    }

    /// The TC time `tc` event-driven; time-driven, the `lsd` contact time of `[contact]`, so
    /// that the steps are those of the soft run of the same file.
    fn contact_time(&self, s: &Scenario, source: &str) -> Result<f64, ScenarioError> {
        if engine_of(s, source)? == Engine::TimeDriven {
            return TimeDriven::<Lsd>::default().contact_time(&as_lsd(s), source);
        }
        parameters(s, source)?.tc.ok_or_else(|| ScenarioError::Inconsistent {
            source_name: source.into(),
            message: "contact.parameters.tc is required for contact.model = \"walton\"".into(),
        })
    }

    /// The stages of the `lsd` run of the same scenario: each lasts as long in time.
    fn build_stages(&self, s: &Scenario, source: &str) -> Result<(f64, Vec<ResolvedStage>), ScenarioError> {
        let (_, stages) = TimeDriven::<Lsd>::default().build_stages(&as_lsd(s), source)?;
        Ok((self.contact_time(s, source)?, stages))
    }

    fn stiffness_ratio(&self, s: &Scenario) -> f64 {
        s.contact.kappa
    }

    fn linear_stiffness(&self, _s: &Scenario) -> Option<f64> {
        None
    }

    fn run_fresh(
        &self,
        s: &Scenario,
        source: &str,
        fresh: &Fresh,
        progress: &mut dyn Progress,
        observer: Option<&mut dyn RunObserver>,
    ) -> Result<RunSummary, DriverError> {
        let refused = |e: ScenarioError| DriverError::Refused(e.to_string());
        let rule = walton_rule(s, source).map_err(refused)?;
        if engine_of(s, source).map_err(refused)? == Engine::TimeDriven {
            let laws = self.impulse_laws(s, source, rule).map_err(refused)?;
            return run_laws(s, source, "walton", laws, s.contact.kappa, fresh, progress, observer);
        }
        let setup = self.event_setup(s, source, rule).map_err(refused)?;
        drive(
            s,
            source,
            &fresh.out,
            setup,
            Start::Fresh { overwrite: fresh.overwrite },
            &fresh.control,
            progress,
            |_| Ok(()),
        )
    }

    fn resume(
        &self,
        s: &Scenario,
        source: &str,
        dir: &Path,
        checkpoint: (&[u8], &Path),
        control: &RunControl,
        progress: &mut dyn Progress,
        observer: Option<&mut dyn RunObserver>,
    ) -> Result<RunSummary, DriverError> {
        let refused = |e: ScenarioError| DriverError::Refused(e.to_string());
        let rule = walton_rule(s, source).map_err(refused)?;
        if engine_of(s, source).map_err(refused)? != Engine::TimeDriven {
            let start = resume_start(checkpoint)?;
            let setup = self.event_setup(s, source, rule).map_err(refused)?;
            return drive(s, source, dir, setup, start, control, progress, |_| Ok(()));
        }
        let laws = self.impulse_laws(s, source, rule).map_err(refused)?;
        resume_laws(s, source, "walton", laws, s.contact.kappa, dir, checkpoint, control, progress, observer)
    }
}

/// Walton's operator of `[contact]`: e_n, β₀ (resolved), μ.
fn walton_rule(s: &Scenario, source: &str) -> Result<WaltonOperator, ScenarioError> {
    let p = parameters(s, source)?;
    WaltonOperator::new(s.contact.restitution.unwrap_or(0.95), p.beta0.unwrap_or(-1.0), s.contact.mu)
        .map_err(|e| ScenarioError::Inconsistent { source_name: source.into(), message: e.to_string() })
}

/// `law` as the contact law of the time-driven engine with contact time `contact_time` (what
/// the stages' `dt_over_tc` divide): the pairs, the base and `[[walls]]` of `law =
/// "particle"`; the smooth elastic lid and smooth walls as for any law ([`Laws::uniform`]).
fn impulse_laws_of<O: CollisionOperator + Clone + std::fmt::Debug + Send + Sync>(
    s: &Scenario,
    source: &str,
    rule: O,
    contact_time: f64,
) -> Result<Laws<ImpulseLaw<O>>, ScenarioError> {
    let law = ImpulseLaw::new(rule, contact_time)
        .map_err(|e| ScenarioError::Inconsistent { source_name: source.into(), message: e.to_string() })?;
    Laws::uniform(s, source, law)
}

impl Walton {
    /// The event-driven run of `rule`: the TC time `tc`, the stages of the `lsd` run.
    fn event_setup(
        &self,
        s: &Scenario,
        source: &str,
        rule: WaltonOperator,
    ) -> Result<EventSetup<WaltonOperator>, ScenarioError> {
        let p = parameters(s, source)?;
        let (tc, beta0) = (p.tc.unwrap_or(0.0), p.beta0.unwrap_or(-1.0));
        let restitution = s.contact.restitution.unwrap_or(0.95);
        // The stages of the lsd run, whose contact time their dt_over_tc report.
        let (contact_time, stages) = TimeDriven::<Lsd>::default().build_stages(&as_lsd(s), source)?;
        Ok(EventSetup {
            model: "walton",
            rule,
            collapse_time: tc,
            contact_time,
            stages,
            restitution,
            kappa: s.contact.kappa,
            label: format!("walton (e_n {restitution}, beta0 {beta0}, mu {}, TC tc = {tc:e})", s.contact.mu),
            extra: serde_json::Map::new(),
        })
    }

    /// The time-driven laws: `rule` as an impulse law timed by the `lsd` contact time.
    fn impulse_laws(
        &self,
        s: &Scenario,
        source: &str,
        rule: WaltonOperator,
    ) -> Result<Laws<ImpulseLaw<WaltonOperator>>, ScenarioError> {
        impulse_laws_of(s, source, rule, self.contact_time(s, source)?)
    }
}

/// Which engine runs a hard-sphere model: `contact.engine`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Engine {
    EventDriven,
    TimeDriven,
}

fn engine_of(s: &Scenario, source: &str) -> Result<Engine, ScenarioError> {
    match s.contact.engine.as_deref() {
        None | Some("event-driven") => Ok(Engine::EventDriven),
        Some("time-driven") => Ok(Engine::TimeDriven),
        Some(other) => Err(ScenarioError::Inconsistent {
            source_name: source.into(),
            message: format!(
                "contact.engine = \"{other}\" is not an engine: allowed \"event-driven\" (the default) or \"time-driven\""
            ),
        }),
    }
}

/// The checks of a hard-sphere model run time-driven (named `model` in the messages): its
/// impulse law is exact under velocity Verlet only.
fn time_driven_limits(s: &Scenario, check: &Checker<'_>, model: &str) -> Result<(), ScenarioError> {
    if s.integrator.scheme != crate::scenario::Scheme::VelocityVerlet {
        return Err(check.inconsistent(format!(
            "contact.model = \"{model}\" with contact.engine = \"time-driven\" needs integrator.scheme = \"velocity-verlet\": its impulse law (dem_contact::ImpulseLaw) applies each collision as one force over one step, which Gear's predictor-corrector does not"
        )));
    }
    Ok(())
}

/// The checks of what the event-driven engine does not take yet (shared by `walton` and
/// `walton-fitted`, named `model` in the messages).
fn event_driven_limits(s: &Scenario, check: &Checker<'_>, model: &str) -> Result<(), ScenarioError> {
    let not_yet = |what: &str| {
        check.inconsistent(format!("contact.model = \"{model}\" runs event-driven, which does not take {what} yet"))
    };
    for (k, w) in s.walls.iter().enumerate() {
        let key = WallSpec::key(k);
        if !matches!(w.kind, WallKind::Plane | WallKind::Cylinder) {
            return Err(not_yet(&format!(
                "[[walls]] of kind = \"{}\" ({key}, '{}'; it takes kind = \"plane\" and \"cylinder\")",
                w.kind.name(),
                w.name
            )));
        }
        // A smooth hard wall is elastic (PlaneRule::ElasticSmooth): a damping given must be none.
        let inelastic = w.restitution.is_some_and(|e| e != 1.0)
            || w.damping.is_some_and(|c| c != 0.0)
            || w.gamma_n.is_some_and(|g| g != 0.0);
        if w.law == WallLawKind::Smooth && inelastic {
            return Err(check.inconsistent(format!(
                "{key} ('{}'): contact.model = \"{model}\" runs event-driven, where a law = \"smooth\" wall is hard, elastic and smooth: remove its restitution, damping and gamma_n (or set restitution = 1)",
                w.name
            )));
        }
    }
    Ok(())
}

/// The start of an event-driven run resumed from `checkpoint` (its bytes and file).
fn resume_start(checkpoint: (&[u8], &Path)) -> Result<Start, DriverError> {
    let (head, payload) = decode_as::<EventCheckpoint>(checkpoint.0, checkpoint.1)
        .map_err(|e| DriverError::Refused(format!("{e} (an event-driven run's checkpoint was expected)")))?;
    Ok(Start::Resume { head: Box::new(head), checkpoint: Box::new(payload), path: checkpoint.1.to_path_buf() })
}

/// The name of the fitted tables' file in a run directory.
pub const FITTED_OPERATOR_FILE: &str = "fitted-operator.json";

/// The registered model `walton-fitted`: the [`FittedOperator`] of the soft law that
/// `contact.fit_model` names, run by the event-driven engine (module docs). The soft laws it
/// can fit are its sources: [`WaltonFitted::builtin`] knows `lsd` and `hertz-mindlin`; a
/// program with a law of its own adds it with [`WaltonFitted::fit_source`] and registers the
/// result in place of the built-in one:
///
/// ```
/// use dem_scenario::event_run::WaltonFitted;
/// use dem_scenario::registry::{Lsd, Registry, TimeDriven};
///
/// let mut registry = Registry::builtin();
/// // (A law of one's own in place of `Lsd`: any `ScenarioModel` wrapped in `TimeDriven`.)
/// registry.register_engine(WaltonFitted::builtin().fit_source(TimeDriven::<Lsd>::default()));
/// assert_eq!(registry.engine("walton-fitted"), Some("event-driven"));
/// ```
pub struct WaltonFitted {
    sources: Vec<Box<dyn ModelEngine>>,
}

impl std::fmt::Debug for WaltonFitted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WaltonFitted").field("sources", &self.source_names()).finish()
    }
}

impl WaltonFitted {
    /// The registered name.
    pub const NAME: &'static str = "walton-fitted";
    /// `contact.fit_model` when not given.
    pub const DEFAULT_FIT_MODEL: &'static str = "lsd";

    /// Fitting `lsd` and `hertz-mindlin`.
    pub fn builtin() -> Self {
        Self { sources: Vec::new() }
            .fit_source(TimeDriven::<Lsd>::default())
            .fit_source(TimeDriven::<crate::registry::HertzMindlinModel>::default())
    }

    /// Adds (or replaces, by name) a soft law that `contact.fit_model` may name: a model whose
    /// [`ModelEngine::fit`] gives an operator ([`TimeDriven`] of any `ScenarioModel` does).
    pub fn fit_source(mut self, model: impl ModelEngine + 'static) -> Self {
        self.sources.retain(|m| m.name() != model.name());
        self.sources.push(Box::new(model));
        self
    }

    /// The soft laws it can fit, by name.
    pub fn source_names(&self) -> Vec<&'static str> {
        self.sources.iter().map(|m| m.name()).collect()
    }

    fn fit_model_name(s: &Scenario) -> &str {
        s.contact.fit_model.as_deref().unwrap_or(Self::DEFAULT_FIT_MODEL)
    }

    /// The soft law `contact.fit_model` names.
    fn source(&self, s: &Scenario, source: &str) -> Result<&dyn ModelEngine, ScenarioError> {
        let name = Self::fit_model_name(s);
        self.sources.iter().find(|m| m.name() == name).map(|m| m.as_ref()).ok_or_else(|| {
            let names = self.source_names();
            let closest = crate::scenario::closest_name(name, &names);
            ScenarioError::Unknown {
                source_name: source.into(),
                key: "contact.fit_model".into(),
                value: name.into(),
                allowed: format!(
                    "one of the soft laws walton-fitted can fit {}{}",
                    names.iter().map(|n| format!("\"{n}\"")).collect::<Vec<_>>().join(", "),
                    closest.map(|c| format!(" (did you mean \"{c}\"?)")).unwrap_or_default()
                ),
            }
        })
    }

    /// `s` as the soft law's scenario: `contact.model = fit_model`, `fit_model` unset.
    fn soft(s: &Scenario) -> Scenario {
        let mut soft = s.clone();
        soft.contact.model = Self::fit_model_name(s).into();
        soft.contact.fit_model = None;
        soft.contact.engine = None;
        soft
    }

    /// The options of the fit: the scenario's particle (its mean diameter and mass) striking
    /// its like at rest; the rest [`FitOptions::default`].
    fn fit_options(s: &Scenario) -> FitOptions {
        let d = s.particles.diameter;
        FitOptions {
            radius: 0.5 * d,
            mass: s.particles.density * std::f64::consts::PI * d.powi(3) / 6.0,
            ..FitOptions::default()
        }
    }

    /// The event-driven run of the fitted operator `rule` (tables `record`, read from the run
    /// directory if `reused`): the soft law's contact time as the TC time, its stages.
    fn event_setup(
        &self,
        s: &Scenario,
        source: &str,
        rule: FittedOperator,
        record: &FittedRecord,
        reused: bool,
    ) -> Result<EventSetup<FittedOperator>, ScenarioError> {
        let (contact_time, stages) = self.build_stages(s, source)?;
        let restitution = s.contact.restitution.unwrap_or(1.0);
        let beta_max_x = record.pair.beta.last().copied().unwrap_or(-1.0);
        let mut extra = serde_json::Map::new();
        extra.insert("fit_model".into(), Self::fit_model_name(s).into());
        extra.insert("fitted_operator".into(), FITTED_OPERATOR_FILE.into());
        extra.insert("fit_reused".into(), reused.into());
        Ok(EventSetup {
            model: Self::NAME,
            rule,
            collapse_time: contact_time,
            contact_time,
            stages,
            restitution,
            kappa: self.stiffness_ratio(s),
            label: format!(
                "walton-fitted to {} (pair beta {beta_max_x:.4} at X = {:.0}; TC tc = {contact_time:e}; tables {})",
                Self::fit_model_name(s),
                record.pair.x.last().copied().unwrap_or(f64::NAN),
                if reused { "read from the run directory" } else { "fitted now" }
            ),
            extra,
        })
    }

    /// The fitted operator of `s` and its tables' record: read from `cached` (the
    /// `fitted-operator.json` found in the run directory before the run) when it was fitted
    /// for the same parameter set, else fitted now.
    fn operator(
        &self,
        s: &Scenario,
        source: &str,
        cached: Option<&[u8]>,
    ) -> Result<(FittedOperator, FittedRecord, bool), ScenarioError> {
        let soft = Self::soft(s);
        let options = Self::fit_options(s);
        let key = FitKey::of(&soft, &options);
        if let Some(record) = cached.and_then(|b| serde_json::from_slice::<FittedRecord>(b).ok())
            && record.key == key
            && let Ok(op) = FittedOperator::new(record.pair.clone(), record.wall.clone())
        {
            return Ok((op, record, true));
        }
        let model = self.source(s, source)?;
        let op = model.fit(&soft, source, &options).ok_or_else(|| ScenarioError::Inconsistent {
            source_name: source.into(),
            message: format!("contact.fit_model = \"{}\" has no soft contact to fit", model.name()),
        })??;
        let record = FittedRecord { key, pair: op.pair().tables().clone(), wall: op.wall().tables().clone() };
        Ok((op, record, false))
    }
}

/// The parameter set a fit is for: the soft law's scenario keys that the laws read and the
/// fit's options.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct FitKey {
    fit_model: String,
    contact: serde_json::Value,
    base: serde_json::Value,
    particles: serde_json::Value,
    options: String,
}

impl FitKey {
    fn of(soft: &Scenario, options: &FitOptions) -> Self {
        let json = |v: serde_json::Result<serde_json::Value>| v.unwrap_or(serde_json::Value::Null);
        Self {
            fit_model: soft.contact.model.clone(),
            contact: json(serde_json::to_value(&soft.contact)),
            base: json(serde_json::to_value(&soft.base)),
            particles: json(serde_json::to_value(&soft.particles)),
            options: format!("{options:?}"),
        }
    }
}

/// `fitted-operator.json`: the tables and the parameter set they were fitted for.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct FittedRecord {
    key: FitKey,
    pair: FittedTables,
    wall: FittedTables,
}

impl ModelEngine for WaltonFitted {
    fn name(&self) -> &'static str {
        Self::NAME
    }

    fn engine(&self) -> &'static str {
        "event-driven"
    }

    fn wall_keys(&self) -> &'static [&'static str] {
        &[]
    }

    /// Fills `contact.fit_model` and the soft law's `[contact.parameters]` defaults.
    fn resolve(&self, s: &mut Scenario, source: &str) -> Result<(), ScenarioError> {
        if s.contact.fit_model.is_none() {
            s.contact.fit_model = Some(Self::DEFAULT_FIT_MODEL.into());
        }
        let mut soft = Self::soft(s);
        self.source(s, source)?.resolve(&mut soft, source)?;
        s.contact.parameters = soft.contact.parameters;
        Ok(())
    }

    fn validate(&self, s: &Scenario, check: &Checker<'_>) -> Result<(), ScenarioError> {
        let model = self.source(s, check.source())?;
        let Some(e) = s.contact.restitution else {
            return Err(check.inconsistent(
                "contact.model = \"walton-fitted\" needs contact.restitution (the nominal e_n of X = (7/2) mu (1 + e_n) v_n/v_s)"
                    .into(),
            ));
        };
        check.range("contact.restitution", e, e > 0.0 && e <= 1.0, "0 < e_n <= 1")?;
        check.range(
            "contact.mu",
            s.contact.mu,
            s.contact.mu > 0.0,
            "mu > 0 (beta(X) is tabulated in X, which needs friction)",
        )?;
        model.validate(&Self::soft(s), check)?;
        match engine_of(s, check.source())? {
            Engine::EventDriven => event_driven_limits(s, check, Self::NAME),
            Engine::TimeDriven => time_driven_limits(s, check, Self::NAME),
        }
    }

    /// The soft law's contact time: the TC model's time and what `dt_over_tc` divides.
    fn contact_time(&self, s: &Scenario, source: &str) -> Result<f64, ScenarioError> {
        self.source(s, source)?.contact_time(&Self::soft(s), source)
    }

    /// The soft law's stages: each lasts as long in time as in the soft run.
    fn build_stages(&self, s: &Scenario, source: &str) -> Result<(f64, Vec<ResolvedStage>), ScenarioError> {
        self.source(s, source)?.build_stages(&Self::soft(s), source)
    }

    fn stiffness_ratio(&self, s: &Scenario) -> f64 {
        self.source(s, "").map_or(s.contact.kappa, |m| m.stiffness_ratio(&Self::soft(s)))
    }

    fn linear_stiffness(&self, _s: &Scenario) -> Option<f64> {
        None
    }

    fn run_fresh(
        &self,
        s: &Scenario,
        source: &str,
        fresh: &Fresh,
        progress: &mut dyn Progress,
        observer: Option<&mut dyn RunObserver>,
    ) -> Result<RunSummary, DriverError> {
        let refused = |e: ScenarioError| DriverError::Refused(e.to_string());
        // Read before the run directory is emptied (--overwrite), fitted before anything is
        // written: a soft collision that does not end stops the run here.
        let cached = std::fs::read(fresh.out.join(FITTED_OPERATOR_FILE)).ok();
        let (rule, record, reused) = self.operator(s, source, cached.as_deref()).map_err(refused)?;
        let record_json = serde_json::to_string_pretty(&record).map_err(|e| DriverError::Refused(e.to_string()))?;
        if engine_of(s, source).map_err(refused)? == Engine::TimeDriven {
            let laws =
                impulse_laws_of(s, source, rule, self.contact_time(s, source).map_err(refused)?).map_err(refused)?;
            let summary = run_laws(s, source, Self::NAME, laws, self.stiffness_ratio(s), fresh, progress, observer);
            // The tables beside the run's outputs (the run directory exists once it started).
            if fresh.out.is_dir() {
                atomic_write(&fresh.out.join(FITTED_OPERATOR_FILE), record_json.as_bytes())
                    .map_err(|e| DriverError::Refused(e.to_string()))?;
            }
            return summary;
        }
        let setup = self.event_setup(s, source, rule, &record, reused).map_err(refused)?;
        let start = Start::Fresh { overwrite: fresh.overwrite };
        drive(s, source, &fresh.out, setup, start, &fresh.control, progress, |out| {
            atomic_write(&out.join(FITTED_OPERATOR_FILE), record_json.as_bytes())
        })
    }

    /// Runs resume with the tables of the run directory's `fitted-operator.json` (fitted
    /// again, to the same bits, if it is missing or for another parameter set).
    fn resume(
        &self,
        s: &Scenario,
        source: &str,
        dir: &Path,
        checkpoint: (&[u8], &Path),
        control: &RunControl,
        progress: &mut dyn Progress,
        observer: Option<&mut dyn RunObserver>,
    ) -> Result<RunSummary, DriverError> {
        let refused = |e: ScenarioError| DriverError::Refused(e.to_string());
        let cached = std::fs::read(dir.join(FITTED_OPERATOR_FILE)).ok();
        let (rule, record, reused) = self.operator(s, source, cached.as_deref()).map_err(refused)?;
        if engine_of(s, source).map_err(refused)? != Engine::TimeDriven {
            let start = resume_start(checkpoint)?;
            let record_json = serde_json::to_string_pretty(&record).map_err(|e| DriverError::Refused(e.to_string()))?;
            let setup = self.event_setup(s, source, rule, &record, reused).map_err(refused)?;
            return drive(s, source, dir, setup, start, control, progress, |out| {
                atomic_write(&out.join(FITTED_OPERATOR_FILE), record_json.as_bytes())
            });
        }
        let laws = impulse_laws_of(s, source, rule, self.contact_time(s, source).map_err(refused)?).map_err(refused)?;
        resume_laws(s, source, Self::NAME, laws, self.stiffness_ratio(s), dir, checkpoint, control, progress, observer)
    }

    fn fit(
        &self,
        _s: &Scenario,
        _source: &str,
        _options: &FitOptions,
    ) -> Option<Result<FittedOperator, ScenarioError>> {
        None
    }
}

/// What an event-driven run of the bed needs besides the scenario: the collision rule, the TC
/// time, the stages (from the soft run whose times it keeps) and the collision analysis'
/// constants.
struct EventSetup<R> {
    /// The registered model's name (the checkpoints').
    model: &'static str,
    rule: R,
    /// The TC model's time (the summary's `contact_time`).
    collapse_time: f64,
    /// The soft law's contact time, which the stages' `dt_over_tc` divide.
    contact_time: f64,
    stages: Vec<ResolvedStage>,
    restitution: f64,
    kappa: f64,
    label: String,
    extra: serde_json::Map<String, serde_json::Value>,
}

/// `particles` with their positions folded into the periodic cross-section `lx` × `ly` of
/// `s` along its periodic axes (along a closed one its walls keep them in place).
fn folded(s: &Scenario, particles: &[dem_core::Particle]) -> Vec<dem_core::Particle> {
    let (lx, ly) = (s.domain.lx, s.domain.ly);
    let (px, py) = (s.domain.periodic_x, s.domain.periodic_y);
    // rem_euclid can round up to the period itself: fold that onto 0.
    let wrap = |x: f64, l: f64| {
        let w = x.rem_euclid(l);
        if w >= l { 0.0 } else { w }
    };
    particles
        .iter()
        .map(|p| {
            let mut p = *p;
            if px {
                p.position.x = wrap(p.position.x, lx);
            }
            if py {
                p.position.y = wrap(p.position.y, ly);
            }
            p
        })
        .collect()
}

/// A dump of `particles` (taken at the soft run's step `step`) into `dir`, as the soft run
/// writes one (`dumps/dump.<step>.lammpstrj`), positions along the periodic axes brought into
/// the box (the event-driven engine lets a body fly up to one flight outside it).
fn write_event_dump(
    s: &Scenario,
    particles: &[dem_core::Particle],
    step: u64,
    dir: &Path,
) -> Result<(), crate::output::OutputError> {
    use crate::output::OutputError;
    std::fs::create_dir_all(dir).map_err(|e| OutputError::Io { path: dir.to_path_buf(), source: e })?;
    let inside = folded(s, particles);
    let bounds = dem_analysis::dump::DumpBox {
        lx: s.domain.lx,
        ly: s.domain.ly,
        periodic: [s.domain.periodic_x, s.domain.periodic_y],
        z_low: s.base.height - s.base_wall_motion().peak_displacement(),
        z_high: s.lid.height,
    };
    let mut text = Vec::with_capacity(inside.len() * 120);
    dem_analysis::dump::write_frame(&mut text, step, &bounds, &inside)
        .map_err(|e| OutputError::Io { path: dir.to_path_buf(), source: e })?;
    atomic_write(&dir.join(format!("dump.{step:010}.lammpstrj")), &text)
}

/// A scenario's bed of hard spheres, ready to run event by event.
pub struct EventBed<R> {
    /// The engine: the particles as the `lsd` run of the scenario places them, the base (its
    /// motion) and the lid as hard planes, the `[[walls]]` (planes and cylinders), the box
    /// (periodic along x and y unless closed there), the scenario's gravity.
    pub simulation: EventSimulation<R>,
    /// The velocity unit of the energy rows, `u_b = 2π A f` (√(g d)).
    pub velocity_scale: f64,
}

/// The settings of a scenario's event-driven engine (what a restored state needs again) and
/// the particles of its start.
struct BedFrame {
    particles: Vec<dem_core::Particle>,
    domain: EventBox,
    walls: Vec<HardPlane>,
    /// The `[[walls]]`, numbered after the base and the lid.
    shaped: Vec<Wall>,
    gravity: dem_core::Vec3,
    velocity_scale: f64,
}

fn bed_frame(s: &Scenario, source: &str) -> Result<BedFrame, ScenarioError> {
    // The placement of the soft run (it does not depend on the law).
    let soft = as_lsd(s);
    let built = crate::registry::build_model::<Lsd, dem_integrators::VelocityVerlet>(
        &soft,
        source,
        dem_integrators::VelocityVerlet,
    )?;
    let base_motion = s.base_wall_motion();
    let walls = vec![
        HardPlane {
            name: "base".into(),
            height: s.base.height,
            facing: WallFacing::Up,
            motion: base_motion.clone(),
            rule: dem_event::PlaneRule::Particles,
            rest_speed: 0.0,
        },
        // The soft engine's lid is smooth and elastic (issue 18).
        HardPlane {
            name: "lid".into(),
            height: s.lid.height,
            facing: WallFacing::Down,
            motion: WallMotion::Fixed,
            rule: dem_event::PlaneRule::ElasticSmooth,
            rest_speed: 0.0,
        },
    ];
    // Periodic along x and y unless the scenario closes the box there (its [[walls]] then keep
    // the particles in, as in the soft run); bounded along z by the base and the lid.
    let z_min = s.base.height - base_motion.peak_displacement();
    let domain = EventBox {
        origin: dem_core::Vec3::new(0.0, 0.0, z_min),
        lengths: dem_core::Vec3::new(s.domain.lx, s.domain.ly, s.lid.height - z_min),
        periodic: [s.domain.periodic_x, s.domain.periodic_y, false],
    };
    let shaped = s
        .walls
        .iter()
        .enumerate()
        .map(|(k, spec)| hard_wall(spec, k, &base_motion, source))
        .collect::<Result<_, _>>()?;
    Ok(BedFrame {
        particles: built.simulation.particles().to_vec(),
        domain,
        walls,
        shaped,
        gravity: built.simulation.gravity(),
        velocity_scale: built.velocity_scale,
    })
}

/// The hard wall of `[[walls]]` entry `k` (of kind plane or cylinder: `event_driven_limits`
/// refuses the others), moved by its motion or, `moves_with_base`, by the base's
/// (`base_motion`), colliding by the particles' operator or elastic and smooth (`law`).
fn hard_wall(spec: &WallSpec, k: usize, base_motion: &WallMotion, source: &str) -> Result<Wall, ScenarioError> {
    let key = WallSpec::key(k);
    let inconsistent = |message: String| ScenarioError::Inconsistent { source_name: source.into(), message };
    let motion = match (spec.moves_with_base, &spec.motion, &spec.built_motion) {
        (true, _, _) => base_motion.clone(),
        (false, None, _) => WallMotion::Fixed,
        (false, Some(_), Some(built)) => built.clone(),
        (false, Some(_), None) => {
            return Err(inconsistent(format!("{key}.motion was not built (the scenario must be loaded first)")));
        }
    };
    let rule = match spec.law {
        WallLawKind::Particle => PlaneRule::Particles,
        WallLawKind::Smooth => PlaneRule::ElasticSmooth,
    };
    let vector = |v: Option<[f64; 3]>| dem_core::Vec3::from(v.unwrap_or_default());
    let wall: Result<Wall, _> = match spec.kind {
        WallKind::Plane => Plane::new(spec.name.clone(), vector(spec.point), vector(spec.normal), motion)
            .map(|w| w.with_rule(rule).into()),
        WallKind::Cylinder => {
            Cylinder::new(spec.name.clone(), vector(spec.center), spec.radius.unwrap_or(f64::NAN), motion)
                .map(|w| w.with_rule(rule).into())
        }
        _ => {
            return Err(inconsistent(format!(
                "{key}: kind = \"{}\" is not a wall of the event-driven engine",
                spec.kind.name()
            )));
        }
    };
    wall.map_err(|e| inconsistent(format!("{key}: {e}")))
}

/// The bed of `s` with collision rule `rule` and TC time `collapse_time` (τ; 0: no TC).
/// Refuses a start where spheres touch or overlap (hard spheres need a gap).
pub fn event_bed<R: CollisionOperator>(
    s: &Scenario,
    source: &str,
    rule: R,
    collapse_time: f64,
) -> Result<EventBed<R>, ScenarioError> {
    let frame = bed_frame(s, source)?;
    let simulation = EventSimulation::with_walls(
        &frame.particles,
        frame.domain,
        frame.walls,
        frame.shaped,
        frame.gravity,
        rule,
        collapse_time,
    )
    .map_err(|e| ScenarioError::Inconsistent { source_name: source.into(), message: e.to_string() })?;
    Ok(EventBed { simulation, velocity_scale: frame.velocity_scale })
}

impl WaltonFitted {
    /// The bed of `s` (a `walton-fitted` scenario) run event-driven with its fitted operator
    /// (fitted now, not cached) and the soft law's contact time as the TC time: what `dem run`
    /// runs, for benchmarks and programs that drive the engine themselves.
    pub fn event_bed(&self, s: &Scenario, source: &str) -> Result<EventBed<FittedOperator>, ScenarioError> {
        let (rule, _, _) = self.operator(s, source, None)?;
        event_bed(s, source, rule, self.contact_time(s, source)?)
    }
}

/// The scenario with `contact.model = "lsd"` and no parameters: the soft run whose placement
/// and stage times the event-driven run takes.
fn as_lsd(s: &Scenario) -> Scenario {
    let mut soft = s.clone();
    soft.contact.model = Lsd::NAME.into();
    soft.contact.parameters = toml::Table::new();
    soft.contact.engine = None;
    soft
}

/// Where an event-driven run stood at a checkpoint, besides the head's [`RunPosition`].
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
struct EventPosition {
    /// Instants ([`stage_marks`]) of the stage in progress already done.
    marks_done: usize,
    /// The soft run's step of the last dump written at an instant (for `output.dump_final`).
    last_dump: Option<u64>,
    /// The `step` of the last energy row written.
    last_row_step: u64,
    /// The model's own keys of `summary.json` at the run's start (JSON text; e.g. whether
    /// walton-fitted's tables were read from the run directory), kept by resumed runs.
    summary_extra: String,
}

/// What an event-driven checkpoint holds after its head: the position and the engine's state.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct EventCheckpoint {
    position: EventPosition,
    state: EventState,
}

/// How an event-driven run starts: afresh into a directory to prepare, or from a checkpoint of
/// the (locked) run directory.
enum Start {
    Fresh { overwrite: bool },
    Resume { head: Box<CheckpointHead>, checkpoint: Box<EventCheckpoint>, path: std::path::PathBuf },
}

/// The instants of stage `stage` (number `k`, starting at `t_stage`): (time, the soft run's
/// step there if it is one, whether an energy row is due), in time order, each once. Energy
/// rows at every `output.energy_every_time` from the stage's start, or at the soft run's every
/// `energy_every` steps; always at the stage's end; dumps and samples (every `sample_every`
/// steps) at the soft run's steps.
fn stage_marks(
    s: &Scenario,
    k: usize,
    stage: &ResolvedStage,
    t_stage: f64,
    sample_every: u64,
) -> Vec<(f64, Option<u64>, bool)> {
    let at_step = |steps: u64| t_stage + steps as f64 * stage.dt;
    let stage_end = at_step(stage.steps);
    let mut marks: Vec<(f64, Option<u64>, bool)> = vec![(stage_end, Some(stage.steps), true)];
    match s.output.energy_every_time.filter(|_| s.stages[k].energy_every.is_none()) {
        Some(interval) => {
            marks.extend(
                (1..).map(|j| t_stage + j as f64 * interval).take_while(|&t| t < stage_end).map(|t| (t, None, true)),
            );
        }
        None => {
            let every = if stage.energy_every > 0 { stage.energy_every } else { stage.steps.max(1) };
            marks.extend((1..=stage.steps / every).map(|j| (at_step(j * every), Some(j * every), true)));
        }
    }
    for every in [stage.dump_every, sample_every] {
        if let Some(count) = stage.steps.checked_div(every) {
            marks.extend((1..=count).map(|j| (at_step(j * every), Some(j * every), false)));
        }
    }
    marks.sort_by(|a, b| a.0.total_cmp(&b.0));
    // One instant once: an energy row if any mark there asks for one.
    marks.dedup_by(|later, earlier| {
        let same = later.0 == earlier.0;
        if same {
            earlier.1 = earlier.1.or(later.1);
            earlier.2 |= later.2;
        }
        same
    });
    marks
}

/// The constants of the collision rows.
struct CollisionColumns<'a> {
    kappa: f64,
    mu: f64,
    restitution: f64,
    wall_names: &'a [String],
}

/// The rows of `collisions.csv` for the collisions `sim` recorded since they were last taken.
fn collision_rows<R: CollisionOperator>(sim: &mut EventSimulation<R>, columns: &CollisionColumns<'_>) -> String {
    let mut lines = String::new();
    for c in sim.take_collisions() {
        let q = CollisionQuantities::measure(
            (&c.before.0, &c.before.1),
            (&c.after.0, &c.after.1),
            &c.normal,
            columns.kappa,
            columns.mu,
            columns.restitution,
        );
        let j = match c.second {
            Some(id) => id.to_string(),
            None => columns.wall_names.get(c.wall).cloned().unwrap_or_default(),
        };
        let regime = if c.tc {
            "tc"
        } else if c.sticking {
            "sticking"
        } else {
            "sliding"
        };
        let _ = writeln!(
            lines,
            "{},{},{j},true,{},{},{},{},{},{},{},{},{regime},{},{}",
            c.time,
            c.first,
            q.v_n,
            q.v_s,
            q.v_s_post,
            q.beta,
            q.psi1,
            q.psi2,
            q.x,
            q.e_n_measured,
            c.tc,
            c.contact_point.z
        );
    }
    lines
}

/// The run's CSV series and what every checkpoint records besides the state.
struct EventOutputs<'a> {
    out: &'a Path,
    energy: EnergyLog,
    collisions: Option<EnergyLog>,
    columns: CollisionColumns<'a>,
    identity: RunIdentity,
    scenario_text: String,
    model: &'static str,
    integrator: &'static str,
}

impl EventOutputs<'_> {
    /// Writes the collisions recorded so far to `collisions.csv`.
    fn drain<R: CollisionOperator>(&mut self, sim: &mut EventSimulation<R>) -> Result<(), OutputError> {
        if let Some(log) = self.collisions.as_mut() {
            let rows = collision_rows(sim, &self.columns);
            if !rows.is_empty() {
                log.append(&rows)?;
            }
        }
        Ok(())
    }

    /// Writes the checkpoint `name` of `sim` at `position` (the series flushed first, so that
    /// the byte counts it records hold exactly the rows up to it).
    fn checkpoint<R: CollisionOperator>(
        &mut self,
        sim: &mut EventSimulation<R>,
        mut position: RunPosition,
        event_position: EventPosition,
        sampler: &Option<dem_analysis::insitu::Sampler>,
        name: &str,
    ) -> Result<(), OutputError> {
        self.drain(sim)?;
        self.energy.flush()?;
        if let Some(log) = self.collisions.as_mut() {
            log.flush()?;
        }
        position.energy_bytes = self.energy.bytes();
        position.collisions_bytes = self.collisions.as_ref().map_or(0, EnergyLog::bytes);
        let head = CheckpointHead {
            dem_version: env!("CARGO_PKG_VERSION").into(),
            identity: self.identity.clone(),
            threads: 1,
            model: self.model.into(),
            integrator: self.integrator.into(),
            scenario: self.scenario_text.clone(),
            position,
            tracker: None,
            sampler: sampler.clone(),
        };
        let payload = EventCheckpoint { position: event_position, state: sim.state() };
        let bytes = encode(&head, &payload)?;
        let previous = (name == CHECKPOINT_FILE).then_some(PREVIOUS_CHECKPOINT_FILE);
        write_rotating(self.out, name, previous, &bytes)
    }
}

/// Events between two looks at the stop request, the directory and the checkpoint clock
/// (about a tenth of a second of the bed's events).
const POLL_EVENTS: u64 = 100_000;

/// Runs (or resumes, `start`) the bed of `s` event-driven with `setup` into `out`, stopping
/// with a checkpoint as `control` says (`stop_after` counts events; `stop_at_time` stops with
/// the clock at that time; a stop request between events); `write_inputs` writes the run's own
/// input files into the run directory before the run.
///
/// Checkpoints, at the start, every `checkpoint.every_steps` events or
/// `checkpoint.every_minutes` minutes, at a stop and at the end, hold the engine's state
/// ([`EventState`]), the instant reached and the series' lengths: a resumed run writes the
/// same bytes as one never stopped. Dumps, energy rows and samples read copies of the
/// particles, so neither they nor the checkpoints change the trajectory.
#[allow(clippy::too_many_arguments)]
fn drive<R: CollisionOperator>(
    s: &Scenario,
    source: &str,
    out: &Path,
    setup: EventSetup<R>,
    start: Start,
    control: &RunControl,
    progress: &mut dyn Progress,
    write_inputs: impl FnOnce(&Path) -> Result<(), OutputError>,
) -> Result<RunSummary, DriverError> {
    let refused = |e: String| DriverError::Refused(e);
    let failed = |e: OutputError| DriverError::Failed { source: RunError::Output(e), out: out.to_path_buf() };
    let EventSetup { model, rule, collapse_time: tc, contact_time, stages, restitution, kappa, label, extra } = setup;
    let frame = bed_frame(s, source).map_err(|e| refused(e.to_string()))?;
    let n_particles = frame.particles.len();
    let wall_names: Vec<String> = frame
        .walls
        .iter()
        .map(|w| w.name.clone())
        .chain(frame.shaped.iter().map(|w| dem_event::HardWall::name(w).to_string()))
        .collect();
    let u = frame.velocity_scale;
    let collisions = s.analysis.collisions;
    // Collisions and in-situ samples in the analysed stages (`analysis.stages`, default the
    // last), as in the soft engine.
    let analysed = crate::run::analysed_stages(&stages, s);
    let scenario_text = s.to_string();
    let energy_path = out.join("energy.csv");
    let collisions_path = out.join("collisions.csv");
    let resumed = matches!(start, Start::Resume { .. });
    // Energy rows are numbered by the soft run's steps: an interval under one step would give
    // two rows one step (refused before anything is written).
    if let Some(interval) = s.output.energy_every_time
        && let Some(stage) = stages.iter().find(|st| interval < st.dt)
    {
        return Err(refused(format!(
            "{source}: output.energy_every_time = {interval} is out of range for an event-driven run: allowed at least one time step of every stage (stage '{}' has dt = {})",
            stage.name, stage.dt
        )));
    }
    let (mut sim, mut sampler, first, mut event_position, wall_before, _lock, identity, energy, collision_log) =
        match start {
            Start::Fresh { overwrite } => {
                let sim = EventSimulation::with_walls(
                    &frame.particles,
                    frame.domain,
                    frame.walls,
                    frame.shaped,
                    frame.gravity,
                    rule,
                    tc,
                )
                .map_err(|e| {
                    refused(
                        ScenarioError::Inconsistent { source_name: source.into(), message: e.to_string() }.to_string(),
                    )
                })?;
                let sampler = (s.analysis.sample_every > 0)
                    .then(|| crate::run::new_sampler(s, &stages, &analysed, u, (s.domain.lx, s.domain.ly)));
                let lock = prepare_fresh(out, overwrite).map_err(refused)?;
                atomic_write(&out.join("scenario.toml"), scenario_text.as_bytes())
                    .map_err(|e| refused(e.to_string()))?;
                write_inputs(out).map_err(|e| refused(e.to_string()))?;
                let identity = RunIdentity::new(&scenario_text);
                identity.write(out).map_err(|e| refused(e.to_string()))?;
                let energy = EnergyLog::create_with_header(&energy_path, ENERGY_HEADER).map_err(failed)?;
                let log = collisions
                    .then(|| EnergyLog::create_with_header(&collisions_path, EVENT_COLLISIONS_HEADER))
                    .transpose()
                    .map_err(failed)?;
                let position = EventPosition {
                    summary_extra: serde_json::Value::Object(extra.clone()).to_string(),
                    ..EventPosition::default()
                };
                (sim, sampler, (0, 0), position, 0.0, Some(lock), identity, energy, log)
            }
            Start::Resume { head, checkpoint, path } => {
                let EventCheckpoint { position, state } = *checkpoint;
                let sim = EventSimulation::from_state_with_walls(
                    state,
                    frame.domain,
                    frame.walls,
                    frame.shaped,
                    frame.gravity,
                    rule,
                    tc,
                )
                .map_err(|e| refused(format!("{}: {e}", path.display())))?;
                let sampler = match (s.analysis.sample_every > 0, head.sampler) {
                    (true, Some(sampler)) => Some(sampler),
                    (false, _) => None,
                    (true, None) => {
                        return Err(refused(format!(
                            "{}: the checkpoint holds no in-situ samples, but the scenario samples (analysis.sample_every = {})",
                            out.display(),
                            s.analysis.sample_every
                        )));
                    }
                };
                write_inputs(out).map_err(|e| refused(e.to_string()))?;
                let identity = RunIdentity::read(out).map_err(refused)?;
                let energy = EnergyLog::open_at(&energy_path, head.position.energy_bytes).map_err(failed)?;
                let log = collisions
                    .then(|| EnergyLog::open_at(&collisions_path, head.position.collisions_bytes))
                    .transpose()
                    .map_err(failed)?;
                let first = (head.position.stage, position.marks_done);
                (sim, sampler, first, position, head.position.wall_s, None, identity, energy, log)
            }
        };
    let watch = DirWatch::new(out).map_err(failed)?;
    let mut outputs = EventOutputs {
        out,
        energy,
        collisions: collision_log,
        columns: CollisionColumns { kappa, mu: s.contact.mu, restitution, wall_names: &wall_names },
        identity,
        scenario_text,
        model,
        integrator: s.integrator.scheme.name(),
    };
    let base_motion = s.base_wall_motion();
    let (frequency, phase_offset) = s.base_phase_reference();
    // Each stage's origin in time and in the soft run's steps, summed in order (the times of
    // its instants are computed from these, on every start alike).
    let mut origins = Vec::with_capacity(stages.len());
    let (mut t_end, mut total_steps) = (0.0f64, 0u64);
    for st in &stages {
        origins.push((t_end, total_steps));
        t_end += st.steps as f64 * st.dt;
        total_steps += st.steps;
    }
    progress.note(&format!(
        "{}: {n_particles} particles, {label}, event-driven, {} stage(s), {t_end:.6} tau; {} {}",
        s.name,
        stages.len(),
        if resumed { "resuming in" } else { "writing to" },
        out.display()
    ));
    // A row at time t, numbered by the soft run's step there (as the dumps are).
    let energy_row = |sim: &EventSimulation<R>, step: u64, t: f64, stage: &str| {
        let e = EnergySample::measure(&sim.particles_at(t), u);
        format!(
            "{step},{},{},{},{},{},{},0,{},0,{stage}\n",
            t,
            s.base.height + base_motion.displacement(t),
            e.ke_trans,
            e.ke_rot,
            e.ke_trans_fluct,
            e.ke_rot_fluct,
            e.z_cm
        )
    };
    // The soft run's steps done by the clock `t` in each stage, the stage in progress
    // being `at` (for the summary, the checkpoints and the progress bar).
    let steps_done = |at: usize, t: f64| -> Vec<u64> {
        stages
            .iter()
            .zip(&origins)
            .enumerate()
            .map(|(k, (st, &(t0, _)))| match k.cmp(&at) {
                std::cmp::Ordering::Less => st.steps,
                std::cmp::Ordering::Equal => (((t - t0) / st.dt).round().max(0.0) as u64).min(st.steps),
                std::cmp::Ordering::Greater => 0,
            })
            .collect()
    };
    let wall_start = std::time::Instant::now();
    let position_at = |at: (usize, usize), t: f64| {
        let done = steps_done(at.0, t);
        RunPosition {
            stage: at.0,
            done_in_stage: done.get(at.0).copied().unwrap_or(0),
            stage_steps_done: done,
            wall_s: wall_before + wall_start.elapsed().as_secs_f64(),
            energy_bytes: 0,
            collisions_bytes: 0,
            collision_tally: None,
        }
    };
    if !resumed {
        outputs.energy.append(&energy_row(&sim, 0, 0.0, "initial")).map_err(failed)?;
        let at = position_at((0, 0), 0.0);
        outputs.checkpoint(&mut sim, at, event_position.clone(), &sampler, CHECKPOINT_FILE).map_err(failed)?;
    }
    progress.start(total_steps, steps_done(first.0, sim.time()).iter().sum(), s.output.progress_every_s);
    let mut checkpoints = crate::run::Checkpointer::new(&s.checkpoint, sim.counts().events());
    let mut next_poll = sim.counts().events() + POLL_EVENTS;
    let (mut stopped, mut stop_signal) = (false, None);
    let mut current = first;
    'stages: for (k, (stage, &analysed)) in stages.iter().zip(&analysed).enumerate().skip(first.0) {
        let (t_stage, steps_before) = origins[k];
        let skip = if k == first.0 { first.1 } else { 0 };
        progress.stage(&stage.name, steps_before);
        sim.record_collisions(collisions && analysed);
        let sample_every = if analysed { s.analysis.sample_every } else { 0 };
        if stage.until_steady && skip == 0 {
            progress.note(&format!(
                "stage '{}' runs until steady with the soft engine; event-driven it runs its minimum length, {} steps' time",
                stage.name, stage.steps
            ));
        }
        for (m, &(t, step, energy_due)) in stage_marks(s, k, stage, t_stage, sample_every).iter().enumerate().skip(skip)
        {
            current = (k, m);
            // Events up to the instant, stopping where control says and looking at the stop
            // request and the checkpoint clock every POLL_EVENTS events.
            loop {
                let events = sim.counts().events();
                let time_up = control.stop_at_time.is_some_and(|ts| ts <= sim.time());
                if control.stop_after.is_some_and(|n| events >= n) || time_up {
                    stopped = true;
                    break 'stages;
                }
                let target = control.stop_at_time.filter(|&ts| ts < t).unwrap_or(t);
                let limit = control.stop_after.unwrap_or(u64::MAX).min(next_poll);
                let limit = checkpoints.next_step().map_or(limit, |c| limit.min(c));
                let reached = sim.run_until_or_after(target, limit).map_err(|e| refused(e.to_string()))?;
                if reached && target == t {
                    break;
                }
                if reached {
                    continue; // at stop_at_time: the loop's first test stops
                }
                let events = sim.counts().events();
                if checkpoints.due(events) {
                    let at = position_at(current, sim.time());
                    outputs
                        .checkpoint(&mut sim, at, event_position.clone(), &sampler, CHECKPOINT_FILE)
                        .map_err(failed)?;
                    checkpoints.written(events);
                }
                if events >= next_poll {
                    next_poll = events + POLL_EVENTS;
                    watch.check().map_err(failed)?;
                    if let Some(signal) = control.stop.as_ref().and_then(StopRequest::requested) {
                        (stopped, stop_signal) = (true, Some(signal));
                        break 'stages;
                    }
                    progress.advance(steps_done(k, sim.time()).iter().sum(), total_steps, &stage.name);
                }
            }
            let steps = step.unwrap_or(u64::MAX);
            if let Some(sampler) =
                sampler.as_mut().filter(|_| step.is_some() && sample_every > 0 && steps % sample_every == 0)
            {
                // A sample of copies at t, positions folded into the box (for the
                // coordination numbers); hard spheres have no lasting contacts, so the
                // profiles' stresses are kinetic only.
                let particles = folded(s, &sim.particles_at(t));
                let base = BaseState {
                    z: s.base.height + base_motion.displacement(t),
                    velocity: base_motion.state(s.base.height, t).velocity.z,
                };
                let phase = (frequency * t + phase_offset / std::f64::consts::TAU).rem_euclid(1.0);
                sampler.sample(&particles, base, phase);
            }
            if step.is_some() && stage.dump_every > 0 && steps % stage.dump_every == 0 {
                write_event_dump(s, &sim.particles_at(t), steps_before + steps, &out.join("dumps")).map_err(failed)?;
                event_position.last_dump = Some(steps_before + steps);
            }
            if energy_due {
                // The soft step of a row at a time between steps (output.energy_every_time) is the
                // nearest, and always after the row before's (an interval under one step).
                let at = step.unwrap_or_else(|| (((t - t_stage) / stage.dt).round() as u64).min(stage.steps));
                let row_step = (steps_before + at).max(event_position.last_row_step + 1);
                outputs.energy.append(&energy_row(&sim, row_step, t, &stage.name)).map_err(failed)?;
                event_position.last_row_step = row_step;
                outputs.drain(&mut sim).map_err(failed)?;
                progress.advance(steps_done(k, t).iter().sum(), total_steps, &stage.name);
            }
            current = (k, m + 1);
            event_position.marks_done = m + 1;
            if let Some(signal) = control.stop.as_ref().and_then(StopRequest::requested) {
                (stopped, stop_signal) = (true, Some(signal));
                break 'stages;
            }
        }
        current = (k + 1, 0);
        event_position.marks_done = 0;
    }
    // The instants done of the stage in progress (a stop inside one leaves them as they were).
    event_position.marks_done = current.1;
    progress.finish();
    outputs.drain(&mut sim).map_err(failed)?;
    if s.output.dump_final && !stopped && event_position.last_dump != Some(total_steps) {
        write_event_dump(s, &sim.particles_at(sim.time()), total_steps, &out.join("dumps")).map_err(failed)?;
    }
    let position = position_at(current, sim.time());
    let stage_steps_done = position.stage_steps_done.clone();
    let summary_extra = event_position.summary_extra.clone();
    watch.check().map_err(failed)?;
    outputs.checkpoint(&mut sim, position, event_position, &sampler, CHECKPOINT_FILE).map_err(failed)?;
    let insitu = match &sampler {
        Some(sampler) => Some(crate::run::write_insitu(sampler, out).map_err(failed)?),
        None => None,
    };
    let wall_s = wall_before + wall_start.elapsed().as_secs_f64();
    let counts = sim.counts();
    let collisions_total = counts.pair_collisions + counts.wall_collisions;
    let stage_summaries = stages
        .iter()
        .zip(&stage_steps_done)
        .map(|(stage, &done)| StageSummary {
            name: stage.name.clone(),
            dt: stage.dt,
            dt_over_tc: contact_time / stage.dt,
            steps: stage.steps,
            steps_done: done,
            steady_state_step: None,
            ended_by: None,
            threads: Some(1),
        })
        .collect();
    let summary = RunSummary {
        scenario: s.name.clone(),
        status: if stopped { "stopped" } else { "completed" }.into(),
        signal: stop_signal.map(crate::signals::signal_name),
        error: None,
        particles: n_particles,
        steps: counts.events(),
        simulated_time: sim.time(),
        wall_s,
        // The rate the soft engine would need for the same run (its steps are the stages'):
        // comparable with the other laws' runs.
        particle_steps_per_s: n_particles as f64 * stage_steps_done.iter().sum::<u64>() as f64 / wall_s.max(1e-9),
        neighbour_rebuilds: 0,
        contact_time: tc,
        energy_unit: format!("m u_b^2 per particle, u_b = 2 pi A f = {u} sqrt(g d)"),
        stages: stage_summaries,
        collisions: None,
        insitu,
    };
    let mut json = serde_json::to_value(&summary).map_err(|e| refused(e.to_string()))?;
    json["engine"] = "event-driven".into();
    json["events"] = serde_json::json!({
        "pair_collisions": counts.pair_collisions,
        "wall_collisions": counts.wall_collisions,
        "cell_crossings": counts.cell_crossings,
        "rechecks": counts.rechecks,
        "stale": counts.stale,
        "events_per_s": counts.events() as f64 / wall_s.max(1e-9),
        "simulated_time_per_wall_s": sim.time() / wall_s.max(1e-9),
    });
    // A resumed run reports the keys of its start (a fresh run's are `extra`).
    let extra = serde_json::from_str::<serde_json::Map<String, serde_json::Value>>(&summary_extra).unwrap_or(extra);
    for (key, value) in extra {
        json[key] = value;
    }
    json["tc_fraction"] =
        (if collisions_total > 0 { counts.tc_collisions as f64 / collisions_total as f64 } else { 0.0 }).into();
    let text = serde_json::to_string_pretty(&json).map_err(|e| refused(e.to_string()))?;
    atomic_write(&out.join("summary.json"), text.as_bytes()).map_err(failed)?;
    Ok(summary)
}
