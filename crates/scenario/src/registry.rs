//! The registry: the contact laws, wall motions and boundary shapes that scenario files can
//! name, and the engine that runs each law.
//!
//! A contact law becomes usable in scenario files by implementing [`ScenarioModel`] for a
//! marker type: its name (`contact.model = "NAME"`), its own parameter table
//! (`[contact.parameters]`, deserialised into [`ScenarioModel::Parameters`] with unknown keys
//! refused), how to build its laws for the pairs, the base, the lid and the `[[walls]]`, what
//! its stage time steps are fractions of (the laws' [`ContactModel::contact_time`] at
//! [`ScenarioModel::impact_speed`]), and its checkpoint identity (the name, recorded in every
//! checkpoint, so that `--resume` finds the law again). [`Registry::register`] adds it; the
//! built-in `lsd` and `hertz-mindlin` ([`Lsd`], [`HertzMindlinModel`]) are registered the same
//! way by [`Registry::builtin`].
//!
//! Dispatch by name happens once per run, here: each registered law is wrapped in a
//! monomorphised [`TimeDriven`] entry (its [`ModelEngine`]), so the step loop runs the law's
//! own code with no dynamic dispatch. A law run by another engine implements [`ModelEngine`]
//! and is added with [`Registry::register_engine`]; [`Registry::engine`] names the engine of a
//! registered law.
//!
//! Motions ([`ScenarioMotion`], `motion = { kind = "KIND", ... }`) and boundary shapes
//! ([`ScenarioBoundary`], a `[[walls]]` entry of `kind = "KIND"` with its `parameters`)
//! register the same way ([`Registry::register_motion`], [`Registry::register_boundary`]); a
//! scenario naming a kind no registry knows is refused with the known kinds and the closest.
//!
//! ```
//! use dem_scenario::registry::{Laws, Registry, ScenarioModel};
//! use dem_scenario::scenario::{Scenario, ScenarioError};
//! use dem_scenario::validate::Checker;
//!
//! /// A linear spring-dashpot with its own stiffness key, `[contact.parameters] stiffness`.
//! struct Stiff;
//!
//! #[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
//! #[serde(deny_unknown_fields)]
//! struct StiffParameters {
//!     stiffness: f64,
//! }
//!
//! impl Default for StiffParameters {
//!     fn default() -> Self {
//!         Self { stiffness: 2.0e8 }
//!     }
//! }
//!
//! impl ScenarioModel for Stiff {
//!     const NAME: &'static str = "stiff";
//!     type Model = dem_contact::LinearSpringDashpot;
//!     type Parameters = StiffParameters;
//!
//!     fn validate(_: &Scenario, p: &StiffParameters, check: &Checker<'_>) -> Result<(), ScenarioError> {
//!         check.positive("contact.parameters.stiffness", p.stiffness)
//!     }
//!
//!     fn laws(s: &Scenario, p: &StiffParameters, source: &str) -> Result<Laws<Self::Model>, ScenarioError> {
//!         let mut lsd = dem_scenario::build::particle_lsd(s);
//!         lsd.normal_stiffness = p.stiffness;
//!         let law = lsd.build().map_err(|e| ScenarioError::Inconsistent { source_name: source.into(), message: e.to_string() })?;
//!         Laws::uniform(s, source, law)
//!     }
//! }
//!
//! let mut registry = Registry::builtin();
//! registry.register::<Stiff>();
//! let overrides = ["contact.model=\"stiff\"".to_string(), "contact.parameters.stiffness=3e8".into()];
//! let (scenario, _) = dem_scenario::load_scenario_with(&registry, None, Some("default"), &overrides).unwrap();
//! assert_eq!(scenario.contact.model, "stiff");
//! assert_eq!(registry.names(), ["lsd", "hertz-mindlin", "walton", "walton-fitted", "stiff"]);
//! ```

use crate::build::{Built, ResolvedStage, assemble, lid_law, wall_laws};
use crate::checkpoint::{CheckpointIntegrator, decode};
use crate::driver::{DriverError, Fresh, start_run};
use crate::progress::Progress;
use crate::run::{RunControl, RunSummary, execute_with};
use crate::scenario::{Scenario, ScenarioError, Scheme};
use crate::validate::Checker;
use dem_contact::{ContactModel, FittedOperator, WallLaw};
use dem_core::fit::FitOptions;
use dem_core::{ContactEvent, ContactObserver, ForceEvent, NoObserver, WallShape};
use dem_integrators::{Gear, Integrator, VelocityVerlet};
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::fmt::Debug;
use std::marker::PhantomData;
use std::path::Path;
use std::sync::Arc;

/// A contact law that scenario files can name. Implemented for a marker type (no value is
/// ever made of it); see the module example.
pub trait ScenarioModel: 'static {
    /// The name in `contact.model`, and the law's identity in checkpoints (a checkpoint of
    /// this law resumes only with a law registered under the same name).
    const NAME: &'static str;
    /// The `[[walls]]` contact keys (`kn`, `restitution`, `damping`, `gamma_n`, `kappa`, `mu`,
    /// `young`, `poisson`) that this law's walls read; a wall of `law = "particle"` that gives
    /// another is refused, naming it. Default: none. (The `[base]` keys are filled from
    /// `[contact]` for every law and are the law's to read or ignore: [`Laws::uniform`]
    /// ignores them.)
    const WALL_KEYS: &'static [&'static str] = &[];
    /// The law the engine runs, for the pairs and (as [`WallLaw::Model`]) the walls. Its
    /// history is checkpointed, so it must be serde-serialisable.
    type Model: ContactModel<History: Serialize + DeserializeOwned>;
    /// The law's own parameters, read from `[contact.parameters]`: give the struct
    /// `#[serde(deny_unknown_fields)]` so that a misspelt key is refused, and defaults for
    /// what may be left out. The resolved scenario (`scenario.toml`) prints them in full.
    type Parameters: Serialize + DeserializeOwned + Default + Clone + Debug;

    /// Checks the parameters (and any scenario keys the law reads) after the defaults are
    /// filled, with errors that name the key, the value and the allowed range. Default: no
    /// check beyond deserialisation.
    fn validate(
        _scenario: &Scenario,
        _parameters: &Self::Parameters,
        _check: &Checker<'_>,
    ) -> Result<(), ScenarioError> {
        Ok(())
    }

    /// The laws of the pairs, the base, the lid and each `[[walls]]` entry (see
    /// [`Laws::uniform`] for one law everywhere).
    fn laws(
        scenario: &Scenario,
        parameters: &Self::Parameters,
        source: &str,
    ) -> Result<Laws<Self::Model>, ScenarioError>;

    /// The approach speed at which the stages' contact time is evaluated (√(g d); laws whose
    /// contact time depends on it, as Hertz's does). Default 0.
    fn impact_speed(_scenario: &Scenario, _parameters: &Self::Parameters) -> f64 {
        0.0
    }

    /// The ratio κ of tangential to normal stiffness that the in-run collision quantities ψ₁,
    /// ψ₂ and X use. Default `contact.kappa`.
    fn stiffness_ratio(scenario: &Scenario, _parameters: &Self::Parameters) -> f64 {
        scenario.contact.kappa
    }

    /// The normal stiffness k_n (m g/d) if the normal force is the linear `k_n δ` (`dem
    /// analyze` then adds the contact part to the stress profiles); default `None`.
    fn linear_stiffness(_scenario: &Scenario, _parameters: &Self::Parameters) -> Option<f64> {
        None
    }
}

/// The contact laws of a scenario: the particle pairs', the base's, the lid's and each
/// `[[walls]]` entry's.
pub struct Laws<M> {
    /// Particle pairs.
    pub particle: M,
    /// The base (the particles' law type, with its overrides).
    pub base: M,
    /// The lid.
    pub lid: WallLaw<M>,
    /// The `[[walls]]`, in order.
    pub walls: Vec<WallLaw<M>>,
}

impl<M: ContactModel> Laws<M> {
    /// `law` for the pairs, the base and every `[[walls]]` entry of `law = "particle"`; the
    /// project's smooth elastic lid (`lid.kn`, default `contact.kn`); the smooth law of each
    /// entry of `law = "smooth"`. Such a law reads no wall keys (leave
    /// [`ScenarioModel::WALL_KEYS`] empty).
    pub fn uniform(scenario: &Scenario, source: &str, law: M) -> Result<Self, ScenarioError> {
        let lid = lid_law(scenario).map_err(|e| crate::build::model_error(source, e))?;
        let walls = wall_laws(scenario, source, |_| Ok(law.clone()))?;
        Ok(Self { base: law.clone(), particle: law, lid: WallLaw::Smooth(lid), walls })
    }
}

/// The parameters of a law that takes all it needs from `[contact]` itself (the built-in
/// laws): `[contact.parameters]` must then be absent or empty.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoParameters {}

/// An observer of the contacts of a run, for runs dispatched by name (object-safe: any
/// [`ContactObserver`] is one). Each event is a dynamic call; a law run through the generic
/// [`run_model`] with a concrete observer has none.
pub trait RunObserver {
    /// Whether force events are wanted (a call per contact per step).
    fn wants_forces(&self) -> bool;
    /// A contact began.
    fn contact_begin(&mut self, event: &ContactEvent);
    /// A contact ended.
    fn contact_end(&mut self, event: &ContactEvent);
    /// The force of a contact in progress.
    fn contact_force(&mut self, event: &ForceEvent);
}

impl<O: ContactObserver> RunObserver for O {
    fn wants_forces(&self) -> bool {
        ContactObserver::wants_forces(self)
    }
    fn contact_begin(&mut self, event: &ContactEvent) {
        ContactObserver::contact_begin(self, event);
    }
    fn contact_end(&mut self, event: &ContactEvent) {
        ContactObserver::contact_end(self, event);
    }
    fn contact_force(&mut self, event: &ForceEvent) {
        ContactObserver::contact_force(self, event);
    }
}

/// A [`RunObserver`] as the engine's [`ContactObserver`].
struct Forward<'a>(&'a mut dyn RunObserver);

impl ContactObserver for Forward<'_> {
    fn wants_forces(&self) -> bool {
        self.0.wants_forces()
    }
    fn contact_begin(&mut self, event: &ContactEvent) {
        self.0.contact_begin(event);
    }
    fn contact_end(&mut self, event: &ContactEvent) {
        self.0.contact_end(event);
    }
    fn contact_force(&mut self, event: &ForceEvent) {
        self.0.contact_force(event);
    }
}

/// How a registered model is checked, timed and run: what the registry knows of a law behind
/// its name, and the engine that runs it. [`Registry::register`] wraps a [`ScenarioModel`] in
/// [`TimeDriven`] (the soft-contact engine of `dem_core::Simulation`: one monomorphised
/// implementation per law, so the step loop has no dynamic call); a model run by another
/// engine (an event-driven one for hard spheres, say) implements this trait itself and is
/// added with [`Registry::register_engine`]. The registry calls it once per run.
pub trait ModelEngine: Send + Sync {
    /// The model's name: `contact.model` and its identity in checkpoints.
    fn name(&self) -> &'static str;
    /// The engine that runs it, for messages and listings (`"time-driven"` for
    /// [`TimeDriven`]).
    fn engine(&self) -> &'static str;
    /// The `[[walls]]` override keys its laws read ([`ScenarioModel::WALL_KEYS`]).
    fn wall_keys(&self) -> &'static [&'static str];
    /// Reads `[contact.parameters]`, writing the defaults back into `s` (so the run
    /// directory's `scenario.toml` shows them).
    fn resolve(&self, s: &mut Scenario, source: &str) -> Result<(), ScenarioError>;
    /// Checks the model's keys, with errors that name them (through `check`).
    fn validate(&self, s: &Scenario, check: &Checker<'_>) -> Result<(), ScenarioError>;
    /// The contact time (time) the stages' `dt_over_tc` divide.
    fn contact_time(&self, s: &Scenario, source: &str) -> Result<f64, ScenarioError>;
    /// The contact time and the resolved stages (their time steps and step counts).
    fn build_stages(&self, s: &Scenario, source: &str) -> Result<(f64, Vec<ResolvedStage>), ScenarioError>;
    /// κ of the collision analysis (ψ₁, ψ₂, X).
    fn stiffness_ratio(&self, s: &Scenario) -> f64;
    /// The linear normal stiffness for `dem analyze`'s contact stress, if the law has one.
    fn linear_stiffness(&self, s: &Scenario) -> Option<f64>;
    /// Runs `s` from its start into `fresh.out`.
    fn run_fresh(
        &self,
        s: &Scenario,
        source: &str,
        fresh: &Fresh,
        progress: &mut dyn Progress,
        observer: Option<&mut dyn RunObserver>,
    ) -> Result<RunSummary, DriverError>;
    /// Goes on with the run in `dir` from `checkpoint` (its bytes and path), written by this
    /// model's `run_fresh` or `resume`.
    #[allow(clippy::too_many_arguments)]
    fn resume(
        &self,
        s: &Scenario,
        source: &str,
        dir: &Path,
        checkpoint: (&[u8], &Path),
        control: &RunControl,
        progress: &mut dyn Progress,
        observer: Option<&mut dyn RunObserver>,
    ) -> Result<RunSummary, DriverError>;
    /// The hard-sphere operator fitted to this model's contacts in `s` (the pair tables from
    /// its particle law, the wall tables from its base law; [`fit_operator`]), or `None` if
    /// the model has no soft contact to fit (the default). `walton-fitted` asks its
    /// `contact.fit_model` for it.
    fn fit(&self, s: &Scenario, source: &str, options: &FitOptions) -> Option<Result<FittedOperator, ScenarioError>> {
        let _ = (s, source, options);
        None
    }
}

/// The hard-sphere operator of law `E`'s contacts in `s` (issue 18): `β(X)` and `e_n(v_n)`
/// measured by the binary-collision driver ([`dem_core::fit::fit_tables`]) with the options
/// `options` (its `radius` and `mass` are the moving sphere's; the sphere it strikes is the
/// same, at rest), the pair tables from the particle law with `contact.mu`, κ
/// ([`ScenarioModel::stiffness_ratio`]) and `contact.restitution` as the nominal `ê` of `X`,
/// the wall tables from the base law with the base's `mu`, `kappa` and `restitution` where
/// `[base]` overrides them. `contact.restitution` is required: `X` is defined with it.
pub fn fit_operator<E: ScenarioModel>(
    s: &Scenario,
    source: &str,
    options: &FitOptions,
) -> Result<FittedOperator, ScenarioError> {
    let failed = |what: &str, e: &dyn std::fmt::Display| ScenarioError::Inconsistent {
        source_name: source.into(),
        message: format!("fitting a hard-sphere operator to contact.model = \"{}\" ({what}): {e}", E::NAME),
    };
    let p = parameters_of::<E>(s, source)?;
    let laws = E::laws(s, &p, source)?;
    let Some(restitution) = s.contact.restitution else {
        return Err(failed("the nominal e_n of X", &"contact.restitution is required"));
    };
    let kappa = E::stiffness_ratio(s, &p);
    let sphere = dem_core::collision::Target::sphere_at_rest(options.radius, options.mass);
    let pair = dem_core::fit::fit_tables(&laws.particle, sphere, s.contact.mu, kappa, restitution, options)
        .map_err(|e| failed("the pair tables", &e))?;
    let wall = dem_core::fit::fit_tables(
        &laws.base,
        dem_core::collision::Target::Wall,
        s.base.mu.unwrap_or(s.contact.mu),
        s.base.kappa.unwrap_or(kappa),
        s.base.restitution.unwrap_or(restitution),
        options,
    )
    .map_err(|e| failed("the wall tables", &e))?;
    FittedOperator::new(pair, wall).map_err(|e| failed("the tables", &e))
}

/// Law `E` run by the time-driven soft-contact engine (velocity Verlet or Gear, as the
/// scenario's `integrator` says): the [`ModelEngine`] that [`Registry::register`] adds.
pub struct TimeDriven<E>(PhantomData<fn() -> E>);

impl<E> Default for TimeDriven<E> {
    fn default() -> Self {
        Self(PhantomData)
    }
}

/// The parameters of `E` from the scenario's `[contact.parameters]`.
pub fn parameters_of<E: ScenarioModel>(s: &Scenario, source: &str) -> Result<E::Parameters, ScenarioError> {
    parameters_of_table(&s.contact.parameters, E::NAME, source)
}

/// Writes the parameters `p` of the model named `name` back into `[contact.parameters]`, so
/// that the run directory's `scenario.toml` shows their filled defaults.
pub fn write_parameters<P: Serialize>(s: &mut Scenario, p: &P, name: &str, source: &str) -> Result<(), ScenarioError> {
    s.contact.parameters = toml::Table::try_from(p).map_err(|e| ScenarioError::Parse {
        source_name: source.into(),
        message: format!("contact.parameters of '{name}' cannot be written back as TOML: {e}"),
    })?;
    Ok(())
}

/// `[contact.parameters]` (`table`) read as the parameters of the model named `name`.
pub fn parameters_of_table<P: DeserializeOwned>(
    table: &toml::Table,
    name: &str,
    source: &str,
) -> Result<P, ScenarioError> {
    P::deserialize(toml::Value::Table(table.clone())).map_err(|e| ScenarioError::Parse {
        source_name: source.into(),
        message: format!("contact.parameters (of contact.model = \"{name}\"): {}", e.to_string().trim_end()),
    })
}

/// Builds the engine of law `E` with integrator `I` for `s`.
pub fn build_model<E: ScenarioModel, I: Integrator>(
    s: &Scenario,
    source: &str,
    integrator: I,
) -> Result<Built<E::Model, I>, ScenarioError> {
    let p = parameters_of::<E>(s, source)?;
    assemble(s, source, E::NAME, E::laws(s, &p, source)?, E::impact_speed(s, &p), E::stiffness_ratio(s, &p), integrator)
}

/// Evaluates `$body` with `$I` the integrator type of `$scheme` and `$integrator` its value.
macro_rules! with_scheme {
    ($scheme:expr, |$integrator:ident: $I:ident| $body:expr) => {
        match $scheme {
            Scheme::VelocityVerlet => {
                type $I = VelocityVerlet;
                let $integrator = VelocityVerlet;
                $body
            }
            Scheme::Gear => {
                type $I = Gear;
                let $integrator = Gear::default();
                $body
            }
        }
    };
}

/// Runs the validated `s` with law `E` (statically: `observer`'s events are direct calls),
/// as [`crate::driver::run_fresh`] does for a law found by name.
pub fn run_model<E: ScenarioModel, O: ContactObserver>(
    s: &Scenario,
    source: &str,
    fresh: &Fresh,
    progress: &mut dyn Progress,
    observer: &mut O,
) -> Result<RunSummary, DriverError> {
    with_scheme!(s.integrator.scheme, |integrator: I| {
        let built = build_model::<E, I>(s, source, integrator).map_err(|e| DriverError::Refused(e.to_string()))?;
        start_run(built, s, fresh, progress, observer)?
    })
    .map_err(|source| DriverError::Failed { source, out: fresh.out.clone() })
}

fn resume_model<E: ScenarioModel, O: ContactObserver>(
    s: &Scenario,
    source: &str,
    dir: &Path,
    (bytes, path): (&[u8], &Path),
    control: &RunControl,
    progress: &mut dyn Progress,
    observer: &mut O,
) -> Result<RunSummary, DriverError> {
    with_scheme!(s.integrator.scheme, |integrator: I| {
        let mut built = build_model::<E, I>(s, source, integrator).map_err(|e| DriverError::Refused(e.to_string()))?;
        restore(&mut built, bytes, path)?;
        execute_with(&mut built, s, dir, progress, control, observer)
    })
    .map_err(|source| DriverError::Failed { source, out: dir.to_path_buf() })
}

/// Runs the validated `s` by velocity Verlet with the contact laws `laws`, made at run time
/// rather than by a [`ScenarioModel`] type (`walton`'s and `walton-fitted`'s time-driven runs:
/// an [`dem_contact::ImpulseLaw`] of an operator built from the scenario), under the model name
/// `name` (the checkpoint's identity) with κ `stiffness_ratio` for the collision quantities.
#[allow(clippy::too_many_arguments)]
pub fn run_laws<M: ContactModel<History: Serialize + DeserializeOwned>>(
    s: &Scenario,
    source: &str,
    name: &'static str,
    laws: Laws<M>,
    stiffness_ratio: f64,
    fresh: &Fresh,
    progress: &mut dyn Progress,
    observer: Option<&mut dyn RunObserver>,
) -> Result<RunSummary, DriverError> {
    let built = assemble(s, source, name, laws, 0.0, stiffness_ratio, VelocityVerlet)
        .map_err(|e| DriverError::Refused(e.to_string()))?;
    match observer {
        None => start_run(built, s, fresh, progress, &mut NoObserver)?,
        Some(o) => start_run(built, s, fresh, progress, &mut Forward(o))?,
    }
    .map_err(|source| DriverError::Failed { source, out: fresh.out.clone() })
}

/// Continues a run of [`run_laws`] in `dir` from `checkpoint` (its bytes and path), with the
/// same laws made again.
#[allow(clippy::too_many_arguments)]
pub fn resume_laws<M: ContactModel<History: Serialize + DeserializeOwned>>(
    s: &Scenario,
    source: &str,
    name: &'static str,
    laws: Laws<M>,
    stiffness_ratio: f64,
    dir: &Path,
    (bytes, path): (&[u8], &Path),
    control: &RunControl,
    progress: &mut dyn Progress,
    observer: Option<&mut dyn RunObserver>,
) -> Result<RunSummary, DriverError> {
    let mut built = assemble(s, source, name, laws, 0.0, stiffness_ratio, VelocityVerlet)
        .map_err(|e| DriverError::Refused(e.to_string()))?;
    restore(&mut built, bytes, path)?;
    match observer {
        None => execute_with(&mut built, s, dir, progress, control, &mut NoObserver),
        Some(o) => execute_with(&mut built, s, dir, progress, control, &mut Forward(o)),
    }
    .map_err(|source| DriverError::Failed { source, out: dir.to_path_buf() })
}

/// `built` given the state of the checkpoint in `bytes` (read from `path`).
fn restore<M: ContactModel<History: DeserializeOwned>, I: CheckpointIntegrator>(
    built: &mut Built<M, I>,
    bytes: &[u8],
    path: &Path,
) -> Result<(), DriverError> {
    let (_, state) = decode::<M::History, I::BodyState, dem_contact::WallLawHistory<M::History>>(bytes, path)
        .map_err(|e| DriverError::Refused(e.to_string()))?;
    built.simulation.restore(state).map_err(|e| DriverError::Refused(format!("{}: {e}", path.display())))
}

impl<E: ScenarioModel> ModelEngine for TimeDriven<E> {
    fn name(&self) -> &'static str {
        E::NAME
    }

    fn engine(&self) -> &'static str {
        "time-driven"
    }

    fn wall_keys(&self) -> &'static [&'static str] {
        E::WALL_KEYS
    }

    fn resolve(&self, s: &mut Scenario, source: &str) -> Result<(), ScenarioError> {
        let p = parameters_of::<E>(s, source)?;
        write_parameters(s, &p, E::NAME, source)
    }

    fn validate(&self, s: &Scenario, check: &Checker<'_>) -> Result<(), ScenarioError> {
        if let Some(engine) = s.contact.engine.as_deref().filter(|e| *e != "time-driven") {
            return Err(check.inconsistent(format!(
                "contact.engine = \"{engine}\": contact.model = \"{}\" is a soft contact law, run time-driven only (\"event-driven\" is for walton and walton-fitted)",
                E::NAME
            )));
        }
        if let Some(fit) = &s.contact.fit_model {
            return Err(check.inconsistent(format!(
                "contact.fit_model = \"{fit}\" is read by contact.model = \"walton-fitted\" alone; contact.model = \"{}\" is the soft law itself",
                E::NAME
            )));
        }
        E::validate(s, &parameters_of::<E>(s, check.source())?, check)
    }

    fn contact_time(&self, s: &Scenario, source: &str) -> Result<f64, ScenarioError> {
        let p = parameters_of::<E>(s, source)?;
        crate::build::checked_contact_time(s, source, &E::laws(s, &p, source)?, E::impact_speed(s, &p))
    }

    fn build_stages(&self, s: &Scenario, source: &str) -> Result<(f64, Vec<ResolvedStage>), ScenarioError> {
        build_model::<E, VelocityVerlet>(s, source, VelocityVerlet).map(|b| (b.contact_time, b.stages))
    }

    fn stiffness_ratio(&self, s: &Scenario) -> f64 {
        parameters_of::<E>(s, "").map_or(s.contact.kappa, |p| E::stiffness_ratio(s, &p))
    }

    fn linear_stiffness(&self, s: &Scenario) -> Option<f64> {
        parameters_of::<E>(s, "").ok().and_then(|p| E::linear_stiffness(s, &p))
    }

    fn run_fresh(
        &self,
        s: &Scenario,
        source: &str,
        fresh: &Fresh,
        progress: &mut dyn Progress,
        observer: Option<&mut dyn RunObserver>,
    ) -> Result<RunSummary, DriverError> {
        match observer {
            None => run_model::<E, _>(s, source, fresh, progress, &mut NoObserver),
            Some(o) => run_model::<E, _>(s, source, fresh, progress, &mut Forward(o)),
        }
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
        match observer {
            None => resume_model::<E, _>(s, source, dir, checkpoint, control, progress, &mut NoObserver),
            Some(o) => resume_model::<E, _>(s, source, dir, checkpoint, control, progress, &mut Forward(o)),
        }
    }

    fn fit(&self, s: &Scenario, source: &str, options: &FitOptions) -> Option<Result<FittedOperator, ScenarioError>> {
        Some(fit_operator::<E>(s, source, options))
    }
}

/// A wall motion that scenario files can name: `motion = { kind = "KIND", ... }` in `[base]` or
/// a `[[walls]]` entry, the table's other keys its parameters. Implemented for a marker type.
///
/// ```
/// use dem_core::{Vec3, WallMotion, motion::Sinusoid};
/// use dem_scenario::registry::{Registry, ScenarioMotion};
///
/// /// A vertical sinusoid given by its peak acceleration Γ g instead of its amplitude.
/// struct ShakenBy;
///
/// #[derive(Debug, serde::Serialize, serde::Deserialize)]
/// #[serde(deny_unknown_fields)]
/// struct Shake {
///     gamma: f64,
///     frequency: f64,
/// }
///
/// impl ScenarioMotion for ShakenBy {
///     const KIND: &'static str = "shaken-by-gamma";
///     type Parameters = Shake;
///     fn build(p: &Shake, _base_dir: Option<&std::path::Path>) -> Result<WallMotion, String> {
///         let amplitude = p.gamma / (std::f64::consts::TAU * p.frequency).powi(2); // g = 1
///         let motion = Sinusoid::new(Vec3::z(), amplitude, p.frequency, 0.0).map_err(|e| e.to_string())?;
///         Ok(WallMotion::custom(motion))
///     }
/// }
///
/// let mut registry = Registry::builtin();
/// registry.register_motion::<ShakenBy>();
/// let set = ["base.motion = { kind = \"shaken-by-gamma\", gamma = 60.0, frequency = 2.26 }".to_string()];
/// let (scenario, _) = dem_scenario::load_scenario_with(&registry, None, Some("default"), &set).unwrap();
/// let base = scenario.base.built_motion.unwrap();
/// assert!((base.peak_velocity() - 60.0 / (std::f64::consts::TAU * 2.26)).abs() < 1e-12);
/// ```
pub trait ScenarioMotion: 'static {
    /// The `kind` that names it (not one of the built-in kinds, which are looked up first).
    const KIND: &'static str;
    /// Its parameters: the motion table's keys other than `kind` (give the struct
    /// `#[serde(deny_unknown_fields)]` so that a misspelt key is refused).
    type Parameters: Serialize + DeserializeOwned + Debug;

    /// Makes the parameters' file paths absolute, relative to `base_dir` (the scenario file's
    /// folder, absolute; `None` for a preset, relative paths then being relative to the current
    /// directory, and for a scenario read back from a checkpoint, its paths absolute already).
    /// Default: nothing to resolve.
    fn resolve_paths(_parameters: &mut Self::Parameters, _base_dir: Option<&Path>) {}

    /// The engine's motion (a [`dem_core::motion::Motion`] of one's own goes in as
    /// `WallMotion::custom(..)`), or what is wrong with the parameters, naming them.
    fn build(parameters: &Self::Parameters, base_dir: Option<&Path>) -> Result<dem_core::WallMotion, String>;
}

/// A registered motion behind its kind.
trait RegisteredMotion: Send + Sync {
    fn kind(&self) -> &'static str;
    fn resolve(&self, parameters: &mut toml::Table, base_dir: Option<&Path>) -> Result<(), String>;
    fn build(&self, parameters: &toml::Table, base_dir: Option<&Path>) -> Result<dem_core::WallMotion, String>;
}

struct MotionEntry<E>(PhantomData<fn() -> E>);

impl<E: ScenarioMotion> RegisteredMotion for MotionEntry<E> {
    fn kind(&self) -> &'static str {
        E::KIND
    }

    fn resolve(&self, parameters: &mut toml::Table, base_dir: Option<&Path>) -> Result<(), String> {
        let mut p: E::Parameters = parameters_from(parameters)?;
        E::resolve_paths(&mut p, base_dir);
        *parameters = toml::Table::try_from(&p).map_err(|e| e.to_string())?;
        Ok(())
    }

    fn build(&self, parameters: &toml::Table, base_dir: Option<&Path>) -> Result<dem_core::WallMotion, String> {
        E::build(&parameters_from(parameters)?, base_dir)
    }
}

/// A boundary shape that scenario files can name: a `[[walls]]` entry with `kind = "KIND"`, its
/// geometry read from the entry's `parameters` table; the entry's `name`, `motion`,
/// `moves_with_base`, `law` and law overrides mean what they mean for the built-in kinds.
/// Implemented for a marker type. The shape is a [`WallShape`] trait object, called through a
/// pointer per particle near it per step ([`dem_core::ShapeWall`]); the contact law stays
/// inlined.
///
/// ```
/// use std::sync::Arc;
/// use dem_core::{Touch, Vec3, WallShape, WallState};
/// use dem_scenario::registry::{Registry, ScenarioBoundary};
///
/// /// A horizontal floor at `height` (d), the particles above it.
/// #[derive(Debug)]
/// struct Floor(f64);
///
/// impl WallShape for Floor {
///     fn touch(&self, state: &WallState, centre: &Vec3, radius: f64) -> Option<Touch> {
///         let overlap = radius - (centre.z - self.0 - state.displacement.z);
///         (overlap > 0.0).then(|| Touch { normal: -Vec3::z(), overlap })
///     }
///     fn clearance(&self, point: &Vec3) -> f64 { point.z - self.0 }
///     fn reference_height(&self) -> f64 { self.0 }
/// }
///
/// struct FloorKind;
///
/// #[derive(Debug, serde::Serialize, serde::Deserialize)]
/// #[serde(deny_unknown_fields)]
/// struct FloorParameters { height: f64 }
///
/// impl ScenarioBoundary for FloorKind {
///     const KIND: &'static str = "floor";
///     type Parameters = FloorParameters;
///     fn build(p: &FloorParameters, _: Option<&std::path::Path>) -> Result<Arc<dyn WallShape>, String> {
///         if !p.height.is_finite() {
///             return Err(format!("height = {} is out of range: allowed a finite height (d)", p.height));
///         }
///         Ok(Arc::new(Floor(p.height)))
///     }
/// }
///
/// let mut registry = Registry::builtin();
/// registry.register_boundary::<FloorKind>();
/// let set = ["walls = [{ name = \"step\", kind = \"floor\", parameters = { height = 0.2 } }]".to_string()];
/// let (scenario, _) = dem_scenario::load_scenario_with(&registry, None, Some("default"), &set).unwrap();
/// let shape = scenario.walls[0].built_shape.as_ref().unwrap();
/// assert_eq!(shape.0.clearance(&Vec3::new(0.0, 0.0, 1.0)), 0.8);
/// ```
pub trait ScenarioBoundary: 'static {
    /// The `kind` that names it (not `plane`, `cylinder` or `mesh`, which are looked up first).
    const KIND: &'static str;
    /// Its geometry: the entry's `parameters` table (give the struct
    /// `#[serde(deny_unknown_fields)]` so that a misspelt key is refused). Filled defaults are
    /// written back, so the run directory's `scenario.toml` shows them.
    type Parameters: Serialize + DeserializeOwned + Debug;

    /// Makes the parameters' file paths absolute, relative to `base_dir` (as
    /// [`ScenarioMotion::resolve_paths`]). Default: nothing to resolve.
    fn resolve_paths(_parameters: &mut Self::Parameters, _base_dir: Option<&Path>) {}

    /// The shape at its reference placement, or what is wrong with the parameters, naming
    /// them (the message is prefixed with the entry's key, `walls.2.parameters`).
    fn build(parameters: &Self::Parameters, base_dir: Option<&Path>) -> Result<Arc<dyn WallShape>, String>;
}

/// A registered boundary shape behind its kind.
trait RegisteredBoundary: Send + Sync {
    fn kind(&self) -> &'static str;
    fn resolve(&self, parameters: &mut toml::Table, base_dir: Option<&Path>) -> Result<(), String>;
    fn build(&self, parameters: &toml::Table, base_dir: Option<&Path>) -> Result<Arc<dyn WallShape>, String>;
}

struct BoundaryEntry<E>(PhantomData<fn() -> E>);

impl<E: ScenarioBoundary> RegisteredBoundary for BoundaryEntry<E> {
    fn kind(&self) -> &'static str {
        E::KIND
    }

    fn resolve(&self, parameters: &mut toml::Table, base_dir: Option<&Path>) -> Result<(), String> {
        let mut p: E::Parameters = parameters_from(parameters)?;
        E::resolve_paths(&mut p, base_dir);
        *parameters = toml::Table::try_from(&p).map_err(|e| e.to_string())?;
        Ok(())
    }

    fn build(&self, parameters: &toml::Table, base_dir: Option<&Path>) -> Result<Arc<dyn WallShape>, String> {
        E::build(&parameters_from(parameters)?, base_dir)
    }
}

/// A registered kind's parameters read from their table; serde's message, trimmed.
fn parameters_from<P: DeserializeOwned>(table: &toml::Table) -> Result<P, String> {
    P::deserialize(toml::Value::Table(table.clone())).map_err(|e| e.to_string().trim_end().to_string())
}

/// `KEY.kind = "KIND"` names neither a built-in kind nor a registered one: the error lists
/// them all, with the closest.
fn unknown_kind(kind: &str, kinds: &[&str], key: &str, source: &str) -> ScenarioError {
    let closest = crate::scenario::closest_name(kind, kinds);
    ScenarioError::Unknown {
        source_name: source.into(),
        key: format!("{key}.kind"),
        value: kind.into(),
        allowed: format!(
            "one of {}{}",
            kinds.iter().map(|n| format!("\"{n}\"")).collect::<Vec<_>>().join(", "),
            closest.map(|c| format!(" (did you mean \"{c}\"?)")).unwrap_or_default()
        ),
    }
}

/// The contact laws and wall motions and boundary shapes that scenario files may name, by name.
pub struct Registry {
    entries: Vec<Box<dyn ModelEngine>>,
    motions: Vec<Box<dyn RegisteredMotion>>,
    boundaries: Vec<Box<dyn RegisteredBoundary>>,
}

impl std::fmt::Debug for Registry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Registry")
            .field("models", &self.names())
            .field("motions", &self.motion_kinds())
            .field("boundaries", &self.boundary_kinds())
            .finish()
    }
}

impl Default for Registry {
    fn default() -> Self {
        Self::builtin()
    }
}

impl Registry {
    /// The built-in laws: `lsd` and `hertz-mindlin` (time-driven) and `walton` (event-driven,
    /// [`crate::event_run`]).
    pub fn builtin() -> Self {
        let mut r = Self { entries: Vec::new(), motions: Vec::new(), boundaries: Vec::new() };
        r.register::<Lsd>();
        r.register::<HertzMindlinModel>();
        r.register_engine(crate::event_run::Walton);
        r.register_engine(crate::event_run::WaltonFitted::builtin());
        r
    }

    /// Adds law `E` under [`ScenarioModel::NAME`], replacing a law registered under the same
    /// name before (so an outside crate may also replace a built-in law).
    pub fn register<E: ScenarioModel>(&mut self) -> &mut Self {
        self.register_engine(TimeDriven::<E>::default())
    }

    /// Adds a model with the engine that runs it ([`ModelEngine`]) under its name, replacing a
    /// model registered under the same name before.
    pub fn register_engine(&mut self, model: impl ModelEngine + 'static) -> &mut Self {
        self.entries.retain(|e| e.name() != model.name());
        self.entries.push(Box::new(model));
        self
    }

    /// The engine that runs the model registered as `name` ([`ModelEngine::engine`]).
    pub fn engine(&self, name: &str) -> Option<&'static str> {
        self.get(name).map(|e| e.engine())
    }

    /// Adds motion `E` under [`ScenarioMotion::KIND`], replacing one registered under the
    /// same kind before. A built-in kind (`fixed`, `sinusoidal`, `harmonics`, `table`) cannot
    /// be replaced: it is looked up first.
    pub fn register_motion<E: ScenarioMotion>(&mut self) -> &mut Self {
        self.motions.retain(|m| m.kind() != E::KIND);
        self.motions.push(Box::new(MotionEntry::<E>(PhantomData)));
        self
    }

    /// The kinds of the registered motions (the built-in ones not included).
    pub fn motion_kinds(&self) -> Vec<&'static str> {
        self.motions.iter().map(|m| m.kind()).collect()
    }

    fn motion(&self, kind: &str, key: &str, source: &str) -> Result<&dyn RegisteredMotion, ScenarioError> {
        self.motions.iter().find(|m| m.kind() == kind).map(|m| m.as_ref()).ok_or_else(|| {
            let mut kinds: Vec<&str> = crate::motion_spec::BUILTIN_KINDS.to_vec();
            kinds.extend(self.motion_kinds());
            unknown_kind(kind, &kinds, key, source)
        })
    }

    /// Resolves the paths of a registered motion's `parameters` (module `motion_spec`).
    pub(crate) fn resolve_motion(
        &self,
        kind: &str,
        parameters: &mut toml::Table,
        base_dir: Option<&Path>,
        key: &str,
        source: &str,
    ) -> Result<(), ScenarioError> {
        self.motion(kind, key, source)?
            .resolve(parameters, base_dir)
            .map_err(|m| ScenarioError::Parse { source_name: source.into(), message: format!("{key}: {m}") })
    }

    /// Builds a registered motion.
    pub(crate) fn build_motion(
        &self,
        kind: &str,
        parameters: &toml::Table,
        base_dir: Option<&Path>,
        key: &str,
        source: &str,
    ) -> Result<dem_core::WallMotion, ScenarioError> {
        self.motion(kind, key, source)?
            .build(parameters, base_dir)
            .map_err(|m| ScenarioError::Inconsistent { source_name: source.into(), message: format!("{key}: {m}") })
    }

    /// Adds boundary shape `E` under [`ScenarioBoundary::KIND`], replacing one registered
    /// under the same kind before. A built-in kind (`plane`, `cylinder`, `mesh`) cannot be
    /// replaced: it is looked up first.
    pub fn register_boundary<E: ScenarioBoundary>(&mut self) -> &mut Self {
        self.boundaries.retain(|b| b.kind() != E::KIND);
        self.boundaries.push(Box::new(BoundaryEntry::<E>(PhantomData)));
        self
    }

    /// The kinds of the registered boundary shapes (the built-in ones not included).
    pub fn boundary_kinds(&self) -> Vec<&'static str> {
        self.boundaries.iter().map(|b| b.kind()).collect()
    }

    fn boundary(&self, kind: &str, key: &str, source: &str) -> Result<&dyn RegisteredBoundary, ScenarioError> {
        self.boundaries.iter().find(|b| b.kind() == kind).map(|b| b.as_ref()).ok_or_else(|| {
            let mut kinds: Vec<&str> = crate::walls_spec::BUILTIN_KINDS.to_vec();
            kinds.extend(self.boundary_kinds());
            unknown_kind(kind, &kinds, key, source)
        })
    }

    /// Whether boundary `kind` is registered; if not, the error names the known kinds.
    pub(crate) fn check_boundary_kind(&self, kind: &str, key: &str, source: &str) -> Result<(), ScenarioError> {
        self.boundary(kind, key, source).map(|_| ())
    }

    /// Reads a registered boundary's `parameters` (filling defaults) and resolves their paths;
    /// `key` is the entry's (`walls.2`).
    pub(crate) fn resolve_boundary(
        &self,
        kind: &str,
        parameters: &mut toml::Table,
        base_dir: Option<&Path>,
        key: &str,
        source: &str,
    ) -> Result<(), ScenarioError> {
        self.boundary(kind, key, source)?
            .resolve(parameters, base_dir)
            .map_err(|m| ScenarioError::Parse { source_name: source.into(), message: format!("{key}.parameters: {m}") })
    }

    /// Builds a registered boundary's shape.
    pub(crate) fn build_boundary(
        &self,
        kind: &str,
        parameters: &toml::Table,
        base_dir: Option<&Path>,
        key: &str,
        source: &str,
    ) -> Result<Arc<dyn WallShape>, ScenarioError> {
        self.boundary(kind, key, source)?.build(parameters, base_dir).map_err(|m| ScenarioError::Inconsistent {
            source_name: source.into(),
            message: format!("{key}.parameters: {m}"),
        })
    }

    /// The registered names, in the order they were registered.
    pub fn names(&self) -> Vec<&'static str> {
        self.entries.iter().map(|e| e.name()).collect()
    }

    fn get(&self, name: &str) -> Option<&dyn ModelEngine> {
        self.entries.iter().find(|e| e.name() == name).map(|e| e.as_ref())
    }

    /// The law of `s`'s `contact.model`, or an error naming the key, the value, the
    /// registered names and the closest of them.
    fn entry(&self, s: &Scenario, source: &str) -> Result<&dyn ModelEngine, ScenarioError> {
        self.get(&s.contact.model).ok_or_else(|| self.unknown(&s.contact.model, source))
    }

    fn unknown(&self, name: &str, source: &str) -> ScenarioError {
        let names = self.names();
        let closest = crate::scenario::closest_name(name, &names);
        ScenarioError::Unknown {
            source_name: source.into(),
            key: "contact.model".into(),
            value: name.into(),
            allowed: format!(
                "one of the registered models {}{}",
                names.iter().map(|n| format!("\"{n}\"")).collect::<Vec<_>>().join(", "),
                closest.map(|c| format!(" (did you mean \"{c}\"?)")).unwrap_or_default()
            ),
        }
    }

    /// Whether `name` is registered.
    pub fn contains(&self, name: &str) -> bool {
        self.get(name).is_some()
    }

    /// Fills the defaults of `s`'s `[contact.parameters]` (its law's
    /// [`ScenarioModel::Parameters`]), refusing an unknown model or unknown parameter keys.
    pub fn resolve(&self, s: &mut Scenario, source: &str) -> Result<(), ScenarioError> {
        self.entry(s, source)?.resolve(s, source)
    }

    /// The law's own checks ([`ScenarioModel::validate`]).
    pub(crate) fn validate(&self, s: &Scenario, check: &Checker<'_>) -> Result<(), ScenarioError> {
        self.entry(s, check.source())?.validate(s, check)
    }

    /// The `[[walls]]` override keys the law of `s` reads.
    pub(crate) fn wall_keys(&self, s: &Scenario, source: &str) -> Result<&'static [&'static str], ScenarioError> {
        Ok(self.entry(s, source)?.wall_keys())
    }

    /// The contact time t_c that the stages' time steps are fractions of (τ), without
    /// building the engine (see [`crate::build::contact_time`]).
    pub fn contact_time(&self, s: &Scenario, source: &str) -> Result<f64, ScenarioError> {
        self.entry(s, source)?.contact_time(s, source)
    }

    /// Builds the engine of `s` (placing its particles) and returns its contact time and
    /// resolved stages.
    pub fn build_stages(&self, s: &Scenario, source: &str) -> Result<(f64, Vec<ResolvedStage>), ScenarioError> {
        self.entry(s, source)?.build_stages(s, source)
    }

    /// κ of the in-run collision quantities ([`ScenarioModel::stiffness_ratio`]).
    pub fn stiffness_ratio(&self, s: &Scenario) -> f64 {
        self.get(&s.contact.model).map_or(s.contact.kappa, |e| e.stiffness_ratio(s))
    }

    /// The linear normal stiffness of `s`'s law, if it has one ([`ScenarioModel::linear_stiffness`]).
    pub fn linear_stiffness(&self, s: &Scenario) -> Option<f64> {
        self.get(&s.contact.model).and_then(|e| e.linear_stiffness(s))
    }

    /// Runs `s` with the law it names (see [`crate::driver::run_fresh`]).
    pub fn run_fresh(
        &self,
        s: &Scenario,
        source: &str,
        fresh: &Fresh,
        progress: &mut dyn Progress,
        observer: Option<&mut dyn RunObserver>,
    ) -> Result<RunSummary, DriverError> {
        let entry = self.entry(s, source).map_err(|e| DriverError::Refused(e.to_string()))?;
        entry.run_fresh(s, source, fresh, progress, observer)
    }

    /// Continues a run of law `model` (the name its checkpoint records) from the checkpoint
    /// `bytes` read from `path` (see [`crate::driver::resume`]).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn resume(
        &self,
        model: &str,
        s: &Scenario,
        source: &str,
        dir: &Path,
        checkpoint: (&[u8], &Path),
        control: &RunControl,
        progress: &mut dyn Progress,
        observer: Option<&mut dyn RunObserver>,
    ) -> Result<RunSummary, DriverError> {
        let path = checkpoint.1;
        let entry = self.get(model).ok_or_else(|| {
            DriverError::Refused(format!(
                "{}: the checkpoint's contact model '{model}' is not registered here (registered: {}); a program that registers it can resume this run",
                path.display(),
                self.names().join(", ")
            ))
        })?;
        if model != s.contact.model {
            return Err(DriverError::Refused(format!(
                "{}: the checkpoint's contact model '{model}' differs from its scenario's contact.model = \"{}\"",
                path.display(),
                s.contact.model
            )));
        }
        entry.resume(s, source, dir, checkpoint, control, progress, observer)
    }
}

/// The built-in linear spring-dashpot (`contact.model = "lsd"`): every parameter in
/// `[contact]` (`kn`, `restitution` or `damping` or `gamma_n`, `kappa`, `mu`, ...), the base's
/// and walls' overrides in `[base]` and `[[walls]]`.
#[derive(Clone, Copy, Debug)]
pub struct Lsd;

impl ScenarioModel for Lsd {
    const NAME: &'static str = "lsd";
    const WALL_KEYS: &'static [&'static str] = &["kn", "restitution", "damping", "gamma_n", "kappa", "mu"];
    type Model = dem_contact::LinearSpringDashpot;
    type Parameters = NoParameters;

    fn laws(s: &Scenario, _: &NoParameters, source: &str) -> Result<Laws<Self::Model>, ScenarioError> {
        crate::build::lsd_models(s, source)
    }

    fn linear_stiffness(s: &Scenario, _: &NoParameters) -> Option<f64> {
        Some(s.contact.kn)
    }
}

/// The built-in Hertz–Mindlin law (`contact.model = "hertz-mindlin"`): `contact.young` and
/// `contact.poisson` (required), `restitution`, `mu`; the base's material in `base.young` /
/// `base.poisson` (default the particles').
#[derive(Clone, Copy, Debug)]
pub struct HertzMindlinModel;

impl ScenarioModel for HertzMindlinModel {
    const NAME: &'static str = "hertz-mindlin";
    const WALL_KEYS: &'static [&'static str] = &["restitution", "mu", "young", "poisson"];
    type Model = dem_contact::HertzMindlin;
    type Parameters = NoParameters;

    fn validate(s: &Scenario, _: &NoParameters, ck: &Checker<'_>) -> Result<(), ScenarioError> {
        let c = &s.contact;
        let (Some(young), Some(poisson)) = (c.young, c.poisson) else {
            return Err(ck.inconsistent(
                "contact.model = \"hertz-mindlin\" needs contact.young (Young's modulus, m g/d^2) and contact.poisson"
                    .into(),
            ));
        };
        ck.positive("contact.young", young)?;
        ck.range("contact.poisson", poisson, poisson > -1.0 && poisson <= 0.5, "-1 < nu <= 0.5")?;
        if c.damping.is_some() || c.gamma_n.is_some() || s.base.damping.is_some() || s.base.gamma_n.is_some() {
            return Err(ck.inconsistent(
                "hertz-mindlin's dashpots follow from the restitution: give contact.restitution (and base.restitution), not damping or gamma_n".into(),
            ));
        }
        if let Some(y) = s.base.young {
            ck.positive("base.young", y)?;
        }
        if let Some(nu) = s.base.poisson {
            ck.range("base.poisson", nu, nu > -1.0 && nu <= 0.5, "-1 < nu <= 0.5")?;
        }
        Ok(())
    }

    fn laws(s: &Scenario, _: &NoParameters, source: &str) -> Result<Laws<Self::Model>, ScenarioError> {
        crate::build::hertz_models(s, source)
    }

    /// Twice the base's peak velocity (the largest relative speed a base impact gives; t_c
    /// falls only as v^(-1/5)), or 1 √(g d) if the base does not move.
    fn impact_speed(s: &Scenario, _: &NoParameters) -> f64 {
        let u_b = s.base_wall_motion().peak_velocity();
        if u_b > 0.0 { 2.0 * u_b } else { 1.0 }
    }

    /// Mindlin's `k_t/k_n = 2(1 − ν)/(2 − ν)` of the particles' material.
    fn stiffness_ratio(s: &Scenario, _: &NoParameters) -> f64 {
        match s.contact.poisson {
            Some(nu) => 2.0 * (1.0 - nu) / (2.0 - nu),
            None => s.contact.kappa,
        }
    }
}
