//! From a validated scenario to a ready-to-run engine.

use crate::scenario::{FirstIncrement, Scenario, ScenarioError, Tangential};
use crate::validate::min_diameter;
use crate::walls_spec::{WallKind, WallLawKind, WallSpec};
use dem_contact::{
    ContactModel, ElasticMaterial, FrictionBound, HertzMindlin, HertzMindlinParameters, LinearSpringDashpot,
    LsdParameters, NormalDamping, TangentialOrdering, tangential::FirstIncrement as ModelFirstIncrement,
};
use dem_contact::{SmoothLinear, WallLaw};
use dem_core::{
    AnyWall, Boundary, Cylinder, LatticeBed, MeshWall, PeriodicBox, PlacementError, Plane, PlaneWall, Rng, ShapeWall,
    Simulation, Vec3, WallFacing, WallMotion,
};
use dem_integrators::{Integrator, VelocityVerlet};
use std::f64::consts::PI;

/// One stage with its time step and length resolved.
#[derive(Clone, Debug, PartialEq)]
pub struct ResolvedStage {
    /// Stage name.
    pub name: String,
    /// Time step (τ).
    pub dt: f64,
    /// Length in steps.
    pub steps: u64,
    /// Energy-row interval (steps; 0 = none).
    pub energy_every: u64,
    /// Snapshot interval (steps; 0 = none).
    pub dump_every: u64,
    /// Continue past `steps` until the energy series is steady, at most to `max_steps`.
    pub until_steady: bool,
    /// Upper bound of the stage's length (steps); `steps` unless `until_steady`.
    pub max_steps: u64,
    /// Energy rows per base cycle (at least 1): the block length of the steady-state test.
    pub rows_per_cycle: usize,
}

/// The walls of a scenario's engine: any built-in shape, each with its own law of the
/// particles' type or a smooth one.
pub type SceneWall<M> = AnyWall<WallLaw<M>>;

/// A simulation ready to run, with what the run loop needs to know about it, integrated by
/// `I` (velocity Verlet unless the scenario's `[integrator] scheme` says otherwise).
#[derive(Debug)]
pub struct Built<M: ContactModel, I: Integrator = VelocityVerlet> {
    /// The engine.
    pub simulation: Simulation<M, I, SceneWall<M>>,
    /// Contact time that the stages' time steps are fractions of (τ): the shortest of the
    /// pair and wall contact times at the smallest particle mass.
    pub contact_time: f64,
    /// Velocity scale of the energies (√(g d)): u_b = 2π A f, or 1 if the base is still.
    pub velocity_scale: f64,
    /// Index of the base among the walls.
    pub base: usize,
    /// Index of the lid among the walls.
    pub lid: usize,
    /// The walls' names, in the engine's order (`base`, `lid`, then the `[[walls]]`).
    pub wall_names: Vec<String>,
    /// The stages.
    pub stages: Vec<ResolvedStage>,
    /// Name of the particle contact model (`lsd`, `hertz-mindlin`, or a registered law's), as
    /// checkpoints record it.
    pub model_name: &'static str,
    /// κ = k_t/k_n of the in-run collision quantities ψ₁, ψ₂, X
    /// ([`crate::registry::ScenarioModel::stiffness_ratio`]).
    pub stiffness_ratio: f64,
}

fn damping_of(restitution: Option<f64>, damping: Option<f64>, gamma_n: Option<f64>) -> NormalDamping {
    match (restitution, damping, gamma_n) {
        (_, Some(c), _) => NormalDamping::Coefficient(c),
        (_, _, Some(g)) => NormalDamping::PerUnitMass(g),
        (Some(e), _, _) => NormalDamping::Restitution(e),
        (None, None, None) => NormalDamping::Restitution(0.95),
    }
}

/// LSD parameters of the particle contacts.
pub fn particle_lsd(s: &Scenario) -> LsdParameters {
    let c = &s.contact;
    LsdParameters {
        normal_stiffness: c.kn,
        normal_damping: damping_of(c.restitution, c.damping, c.gamma_n),
        stiffness_ratio: c.kappa,
        tangential_damping: c.tangential_damping,
        friction: c.mu,
        ordering: match c.tangential {
            Tangential::Luding => TangentialOrdering::Luding,
            Tangential::LammpsClassic => TangentialOrdering::LammpsClassic,
        },
        first_increment: match c.first_increment {
            FirstIncrement::Full => ModelFirstIncrement::Full,
            FirstIncrement::OverlapWeighted => ModelFirstIncrement::OverlapWeighted,
        },
        bound: FrictionBound::AbsoluteNormal,
        rolling_friction: c.rolling_friction,
    }
}

/// LSD parameters of the base contact (particle values where the base gives none; the
/// rolling friction is always the particles').
pub fn base_lsd(s: &Scenario) -> LsdParameters {
    overridden_lsd(s, &s.base.overrides())
}

/// The contact parameters a wall may set instead of the particles' (`[base]` and each
/// `[[walls]]` entry; `None`: the particles' value).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactOverrides {
    /// Normal stiffness (m g/d).
    pub kn: Option<f64>,
    /// Restitution.
    pub restitution: Option<f64>,
    /// Dimensional dashpot.
    pub damping: Option<f64>,
    /// Per-unit-mass γ_n.
    pub gamma_n: Option<f64>,
    /// k_t/k_n.
    pub kappa: Option<f64>,
    /// Friction coefficient.
    pub mu: Option<f64>,
    /// Young's modulus (hertz-mindlin).
    pub young: Option<f64>,
    /// Poisson ratio (hertz-mindlin).
    pub poisson: Option<f64>,
}

impl crate::scenario::Base {
    /// The base's contact overrides.
    pub fn overrides(&self) -> ContactOverrides {
        let b = self;
        ContactOverrides {
            kn: b.kn,
            restitution: b.restitution,
            damping: b.damping,
            gamma_n: b.gamma_n,
            kappa: b.kappa,
            mu: b.mu,
            young: b.young,
            poisson: b.poisson,
        }
    }
}

impl WallSpec {
    /// The entry's contact overrides.
    pub fn overrides(&self) -> ContactOverrides {
        ContactOverrides {
            kn: self.kn,
            restitution: self.restitution,
            damping: self.damping,
            gamma_n: self.gamma_n,
            kappa: self.kappa,
            mu: self.mu,
            young: self.young,
            poisson: self.poisson,
        }
    }
}

/// LSD parameters of a wall contact: the particles' where `b` gives none (the rolling friction
/// is always the particles').
pub fn overridden_lsd(s: &Scenario, b: &ContactOverrides) -> LsdParameters {
    let mut p = particle_lsd(s);
    p.normal_stiffness = b.kn.unwrap_or(p.normal_stiffness);
    if b.restitution.is_some() || b.damping.is_some() || b.gamma_n.is_some() {
        p.normal_damping = damping_of(b.restitution, b.damping, b.gamma_n);
    }
    p.stiffness_ratio = b.kappa.unwrap_or(p.stiffness_ratio);
    p.friction = b.mu.unwrap_or(p.friction);
    p
}

/// The lid's law: smooth (frictionless, no rolling friction) and elastic, of stiffness
/// `lid.kn` (default `contact.kn`).
pub fn lid_law(s: &Scenario) -> Result<SmoothLinear, dem_contact::ParameterError> {
    SmoothLinear::elastic(s.lid.kn.unwrap_or(s.contact.kn))
}

/// The smooth law of a `[[walls]]` entry: `kn` (default `contact.kn`) and its damping keys
/// (default restitution 1, elastic).
fn smooth_law(s: &Scenario, spec: &WallSpec) -> Result<SmoothLinear, dem_contact::ParameterError> {
    let damping = if spec.restitution.is_some() || spec.damping.is_some() || spec.gamma_n.is_some() {
        damping_of(spec.restitution, spec.damping, spec.gamma_n)
    } else {
        NormalDamping::Restitution(1.0)
    };
    SmoothLinear::smooth(spec.kn.unwrap_or(s.contact.kn), damping)
}

/// A law's parameter error as a scenario error.
pub(crate) fn model_error(source: &str, e: dem_contact::ParameterError) -> ScenarioError {
    ScenarioError::Inconsistent { source_name: source.into(), message: e.to_string() }
}

/// A `[[walls]]` entry's law error, naming the entry.
fn wall_model_error(source: &str, index: usize, e: dem_contact::ParameterError) -> ScenarioError {
    ScenarioError::Inconsistent { source_name: source.into(), message: format!("{}: {e}", WallSpec::key(index)) }
}

pub use crate::registry::Laws;

/// The laws of the `[[walls]]` entries, in order: `particle_law` of an entry with `law =
/// "particle"` (the particles' law type with the entry's overrides), the smooth law of one with
/// `law = "smooth"`; an error names the entry.
pub fn wall_laws<M>(
    s: &Scenario,
    source: &str,
    particle_law: impl Fn(&WallSpec) -> Result<M, dem_contact::ParameterError>,
) -> Result<Vec<WallLaw<M>>, ScenarioError> {
    let law = |spec: &WallSpec| match spec.law {
        WallLawKind::Particle => particle_law(spec).map(WallLaw::Model),
        WallLawKind::Smooth => smooth_law(s, spec).map(WallLaw::Smooth),
    };
    s.walls.iter().enumerate().map(|(k, spec)| law(spec).map_err(|e| wall_model_error(source, k, e))).collect()
}

/// The LSD laws of the pairs, the base, the lid and the walls.
pub(crate) fn lsd_models(s: &Scenario, source: &str) -> Result<Laws<LinearSpringDashpot>, ScenarioError> {
    let particle = particle_lsd(s).build().map_err(|e| model_error(source, e))?;
    let base = base_lsd(s).build().map_err(|e| model_error(source, e))?;
    let lid = WallLaw::Smooth(lid_law(s).map_err(|e| model_error(source, e))?);
    let walls = wall_laws(s, source, |spec| overridden_lsd(s, &spec.overrides()).build())?;
    Ok(Laws { particle, base, lid, walls })
}

/// Builds the LSD engine for a validated, resolved scenario.
pub fn build_lsd(s: &Scenario, source: &str) -> Result<Built<LinearSpringDashpot>, ScenarioError> {
    build_lsd_with(s, source, VelocityVerlet)
}

/// [`build_lsd`] with the integrator `integrator` (whatever the scenario's scheme says: the
/// caller dispatches on it).
pub fn build_lsd_with<I: Integrator>(
    s: &Scenario,
    source: &str,
    integrator: I,
) -> Result<Built<LinearSpringDashpot, I>, ScenarioError> {
    crate::registry::build_model::<crate::registry::Lsd, I>(s, source, integrator)
}

/// The contact time t_c that the stages' time steps are fractions of (τ), as the built engine
/// has it ([`Built::contact_time`]), without building it: the shortest of the pair, base and lid
/// contact times at the smallest particle mass. An error for a contact law that cannot be built
/// or has no finite contact time (overdamped).
/// The built-in laws only: [`crate::registry::Registry::contact_time`] for others.
pub fn contact_time(s: &Scenario, source: &str) -> Result<f64, ScenarioError> {
    crate::registry::Registry::builtin().contact_time(s, source)
}

/// The base's vibration period (τ), infinite if it does not vibrate.
pub fn base_period(s: &Scenario) -> f64 {
    s.base_wall_motion().period().unwrap_or(f64::INFINITY)
}

/// The length of a stage of `cycles` base cycles (steps, before rounding up): `cycles ×
/// period / dt`, as a float so that an absurd length (a period of 1e300 τ) stays a number to
/// report instead of saturating an integer.
pub fn cycles_to_steps(cycles: f64, period: f64, dt: f64) -> f64 {
    (cycles * period / dt).ceil()
}

/// Steps a stage plans at most: its `steps`, or its `cycles` in steps, or for a stage run
/// `until_steady` its `max_steps` (default ten times the minimum). A float: see
/// [`cycles_to_steps`].
pub fn planned_stage_steps(stage: &crate::scenario::Stage, period: f64, dt: f64) -> f64 {
    let minimum = match (stage.steps, stage.cycles) {
        (Some(n), _) => n as f64,
        (None, Some(c)) => cycles_to_steps(c, period, dt),
        (None, None) => 0.0,
    };
    match (stage.until_steady, stage.max_steps) {
        (true, Some(max)) => (max as f64).max(minimum),
        (true, None) => 10.0 * minimum,
        (false, _) => minimum,
    }
}

fn contact_time_of<M: ContactModel>(s: &Scenario, laws: &Laws<M>, impact_speed: f64) -> f64 {
    let d_min = min_diameter(s);
    let m_min = s.particles.density * PI * d_min.powi(3) / 6.0;
    let r_min = 0.5 * d_min;
    let pairs_and_plates = laws
        .particle
        .contact_time(0.5 * m_min, 0.5 * r_min, impact_speed)
        .min(laws.base.contact_time(m_min, r_min, impact_speed))
        .min(laws.lid.contact_time(m_min, r_min, impact_speed));
    laws.walls.iter().fold(pairs_and_plates, |t, law| t.min(law.contact_time(m_min, r_min, impact_speed)))
}

pub(crate) fn checked_contact_time<M: ContactModel>(
    s: &Scenario,
    source: &str,
    models: &Laws<M>,
    impact_speed: f64,
) -> Result<f64, ScenarioError> {
    let contact_time = contact_time_of(s, models, impact_speed);
    if !(contact_time.is_finite() && contact_time > 0.0) {
        return Err(ScenarioError::Inconsistent {
            source_name: source.into(),
            message: format!(
                "the contact is overdamped (no finite contact time, t_c = {contact_time}): lower contact.damping or gamma_n"
            ),
        });
    }
    Ok(contact_time)
}

fn material(young: Option<f64>, poisson: Option<f64>) -> ElasticMaterial {
    ElasticMaterial { youngs_modulus: young.unwrap_or(f64::NAN), poisson_ratio: poisson.unwrap_or(f64::NAN) }
}

fn hertz_parameters(s: &Scenario, wall: ElasticMaterial, restitution: f64, mu: f64) -> HertzMindlinParameters {
    let c = &s.contact;
    let mut p = HertzMindlinParameters::from_materials(material(c.young, c.poisson), wall, restitution, mu);
    p.ordering = particle_lsd(s).ordering;
    p.first_increment = particle_lsd(s).first_increment;
    p.rolling_friction = c.rolling_friction;
    p
}

/// Builds the Hertz–Mindlin engine: particle pairs of `contact.young`/`contact.poisson`; the
/// base of `base.young`/`base.poisson` (default the particles' material); a frictionless
/// elastic lid of the particles' material. Time steps are fractions of the elastic Hertz
/// contact time at twice the base's peak velocity (the largest relative speed a base impact
/// gives; t_c falls only as v^(-1/5)), or at 1 √(g d) if the base does not move.
pub fn build_hertz(s: &Scenario, source: &str) -> Result<Built<HertzMindlin>, ScenarioError> {
    build_hertz_with(s, source, VelocityVerlet)
}

/// [`build_hertz`] with the integrator `integrator`.
pub fn build_hertz_with<I: Integrator>(
    s: &Scenario,
    source: &str,
    integrator: I,
) -> Result<Built<HertzMindlin, I>, ScenarioError> {
    crate::registry::build_model::<crate::registry::HertzMindlinModel, I>(s, source, integrator)
}

/// The Hertz–Mindlin laws of the pairs, the base, the lid and the walls.
pub(crate) fn hertz_models(s: &Scenario, source: &str) -> Result<Laws<HertzMindlin>, ScenarioError> {
    let c = &s.contact;
    let b = &s.base;
    let e = c.restitution.unwrap_or(0.95);
    let particle = material(c.young, c.poisson);
    let model = hertz_parameters(s, particle, e, c.mu).build().map_err(|err| model_error(source, err))?;
    let base_material = material(b.young.or(c.young), b.poisson.or(c.poisson));
    let base_model = hertz_parameters(s, base_material, b.restitution.unwrap_or(e), b.mu.unwrap_or(c.mu))
        .build()
        .map_err(|err| model_error(source, err))?;
    let mut lid = hertz_parameters(s, particle, 1.0, 0.0);
    lid.rolling_friction = 0.0;
    let lid_model = lid.build().map_err(|err| model_error(source, err))?;
    let walls = wall_laws(s, source, |spec| {
        let wall_material = material(spec.young.or(c.young), spec.poisson.or(c.poisson));
        hertz_parameters(s, wall_material, spec.restitution.unwrap_or(e), spec.mu.unwrap_or(c.mu)).build()
    })?;
    // The Hertz lid: frictionless and elastic, of the particles' material.
    Ok(Laws { particle: model, base: base_model, lid: WallLaw::Model(lid_model), walls })
}

/// A bed that does not fit below the lid, blamed on the key at fault: a `layer_spacing` raised
/// from its default when the bed fits at the default spacing, a `bottom` raised from its default
/// above the highest allowed centre, else the count (with the box and the lid).
fn placement_error(s: &Scenario, source: &str, bed: &LatticeBed, e: PlacementError) -> ScenarioError {
    let defaults = crate::scenario::Particles::default();
    let p = &s.particles;
    let d_max = crate::validate::max_diameter(s);
    if let PlacementError::DoesNotFit { layers, per_layer, top, .. } = e {
        let room = top - bed.bottom;
        if p.bottom != defaults.bottom && room < 0.0 {
            return ScenarioError::OutOfRange {
                source_name: source.into(),
                key: "particles.bottom".into(),
                value: crate::validate::number(p.bottom),
                allowed: format!(
                    "below lid.height - base.height - largest diameter = {} (the first layer's centres must lie below the lid)",
                    top - s.base.height
                ),
            };
        }
        let span = layers.saturating_sub(1) as f64 * d_max;
        if p.layer_spacing > defaults.layer_spacing && room >= 0.0 && span * defaults.layer_spacing <= room {
            return ScenarioError::OutOfRange {
                source_name: source.into(),
                key: "particles.layer_spacing".into(),
                value: crate::validate::number(p.layer_spacing),
                allowed: format!(
                    "1 to {} here (largest diameters: the {layers} layers of {per_layer} particles must fit between z = {} and the highest allowed centre z = {top})",
                    room / span,
                    bed.bottom
                ),
            };
        }
    }
    ScenarioError::Inconsistent { source_name: source.into(), message: format!("particles.count = {}: {e}", p.count) }
}

/// Assembles walls, particles and stages for any contact law: `models` are the particle, base,
/// lid and walls' laws, `model_name` the law's name in checkpoints, `impact_speed` the speed at
/// which its contact time is evaluated (√(g d)), `stiffness_ratio` the κ of the in-run
/// collision quantities.
pub(crate) fn assemble<M: ContactModel, I: Integrator>(
    s: &Scenario,
    source: &str,
    model_name: &'static str,
    models: Laws<M>,
    impact_speed: f64,
    stiffness_ratio: f64,
    integrator: I,
) -> Result<Built<M, I>, ScenarioError> {
    let contact_time = checked_contact_time(s, source, &models, impact_speed)?;
    let Laws { particle: model, base: base_model, lid: lid_model, walls: wall_laws } = models;
    let motion = s.base_wall_motion();
    let mut walls = vec![
        AnyWall::Horizontal(PlaneWall {
            name: "base".into(),
            height: s.base.height,
            facing: WallFacing::Up,
            motion: motion.clone(),
            model: WallLaw::Model(base_model),
        }),
        AnyWall::Horizontal(PlaneWall {
            name: "lid".into(),
            height: s.lid.height,
            facing: WallFacing::Down,
            motion: WallMotion::Fixed,
            model: lid_model,
        }),
    ];
    for (k, (spec, law)) in s.walls.iter().zip(wall_laws).enumerate() {
        let motion = match (spec.moves_with_base, &spec.motion, &spec.built_motion) {
            (true, _, _) => motion.clone(),
            (false, None, _) => WallMotion::Fixed,
            (false, Some(_), Some(built)) => built.clone(),
            (false, Some(_), None) => {
                return Err(ScenarioError::Inconsistent {
                    source_name: source.into(),
                    message: format!("{}.motion was not built (the scenario must be loaded first)", WallSpec::key(k)),
                });
            }
        };
        walls.push(scene_wall(spec, motion, law).map_err(|e| ScenarioError::Inconsistent {
            source_name: source.into(),
            message: format!("{}: {e}", WallSpec::key(k)),
        })?);
    }
    let containers = &walls[2..];

    let domain = PeriodicBox::with_periodicity(s.domain.lx, s.domain.ly, s.domain.periodic_x, s.domain.periodic_y);
    let d_max = crate::validate::max_diameter(s);
    let bed = LatticeBed {
        count: s.particles.count,
        diameter: s.particles.diameter,
        polydispersity: s.particles.polydispersity,
        density: s.particles.density,
        bottom: s.base.height + s.particles.bottom,
        top: s.lid.height - d_max,
        layer_spacing: s.particles.layer_spacing,
        velocity_spread: s.particles.velocity_spread,
    };
    let particles = match &s.particles.loaded {
        // Read and checked when the scenario was loaded (module `start`).
        Some(particles) => particles.clone(),
        None => {
            let mut rng = Rng::seed_from(s.seed);
            // The lattice clipped to the `[[walls]]` (a cylinder's inside); the base and the
            // lid bound it through `bottom` and `top`.
            let inside = |centre: &Vec3, radius: f64| containers.iter().all(|w| w.contains(centre, radius));
            match s.particles.placement {
                crate::scenario::Placement::Lattice => bed.place_within(&domain, &mut rng, inside),
                crate::scenario::Placement::Random => {
                    let p = &s.particles;
                    let height = p.random_height.unwrap_or_else(|| {
                        // The height the particles fill to a solid fraction of 0.25.
                        let volume = p.count as f64 * PI * p.diameter.powi(3) / 6.0;
                        volume / (0.25 * s.cross_section())
                    });
                    bed.place_random(&domain, &mut rng, inside, height)
                }
            }
            .map_err(|e| placement_error(s, source, &bed, e))?
        }
    };
    // Every centre on the particles' side of every wall (a start from a file may hold any
    // positions; the engine then refuses overlaps beyond its limit).
    for (w, wall) in containers.iter().enumerate() {
        if let Some(p) = particles.iter().find(|p| !wall.contains(&p.position, 0.0)) {
            return Err(ScenarioError::Inconsistent {
                source_name: source.into(),
                message: format!(
                    "particle {} at ({}, {}, {}) is outside wall '{}' ({}): its centre must be on the particles' side",
                    p.id,
                    p.position.x,
                    p.position.y,
                    p.position.z,
                    wall.name(),
                    WallSpec::key(w)
                ),
            });
        }
    }

    let period = motion.period().unwrap_or(f64::INFINITY);
    let stages: Vec<ResolvedStage> = s
        .stages
        .iter()
        .enumerate()
        .map(|(k, st)| {
            let dt = contact_time / st.dt_over_tc;
            let steps = match (st.steps, st.cycles) {
                (Some(n), _) => n,
                (None, Some(c)) => cycles_to_steps(c, period, dt) as u64,
                (None, None) => 0,
            };
            let energy_every = st.energy_every.unwrap_or_else(|| match s.output.energy_every_time {
                Some(interval) => (interval / dt).round().max(1.0) as u64,
                None => s.output.energy_every,
            });
            let rows_per_cycle = if period.is_finite() && energy_every > 0 {
                ((period / dt) / energy_every as f64).round().max(1.0) as usize
            } else {
                1
            };
            let max_steps = if st.until_steady { st.max_steps.unwrap_or(steps.saturating_mul(10)) } else { steps };
            if max_steps < steps {
                // A length in cycles is known only here, so validation cannot catch this.
                return Err(ScenarioError::Inconsistent {
                    source_name: source.into(),
                    message: format!(
                        "stages.{k}.max_steps = {max_steps} is below the stage's minimum length of {steps} steps \
                         (allowed: at least the minimum)"
                    ),
                });
            }
            Ok(ResolvedStage {
                name: st.name.clone(),
                dt,
                steps,
                energy_every,
                dump_every: st.dump_every.unwrap_or(s.output.dump_every),
                until_steady: st.until_steady,
                max_steps,
                rows_per_cycle,
            })
        })
        .collect::<Result<_, _>>()?;
    // A base that moves farther in one step than the overlap the engine tolerates would stop
    // the run at its first contact: refuse it now, naming the stage (the paper's base moves
    // 2πAf Δt ≈ 1e-3 d per step at t_c/10).
    let mut moving: Vec<(String, f64)> = Vec::new();
    if s.base.motion.is_some() {
        moving.push(("base.motion".into(), motion.peak_velocity()));
    }
    for (k, spec) in s.walls.iter().enumerate() {
        if spec.motion.is_some() {
            moving.push((
                format!("{}.motion", WallSpec::key(k)),
                dem_core::Boundary::motion(&walls[2 + k]).peak_velocity(),
            ));
        }
    }
    for (key, speed) in moving {
        let reach = crate::validate::min_diameter(s) * dem_core::MAX_OVERLAP_FRACTION;
        if let Some((k, st)) = stages.iter().enumerate().find(|(_, st)| speed * st.dt > reach) {
            return Err(ScenarioError::Inconsistent {
                source_name: source.into(),
                message: format!(
                    "{key}: its peak speed {speed} moves the wall {} per step in stage {k} ('{}', dt = {}), more than the {} (the overlap limit, {} of the smallest diameter) a step may close: slow the motion or shorten the time step",
                    speed * st.dt,
                    st.name,
                    st.dt,
                    reach,
                    dem_core::MAX_OVERLAP_FRACTION
                ),
            });
        }
    }
    let walls_names: Vec<String> = walls.iter().map(|w| w.name().to_string()).collect();
    let first_dt = stages.first().map(|st| st.dt).unwrap_or(contact_time / 10.0);
    let simulation = Simulation::builder(particles, domain, model)
        .integrator(integrator)
        .walls(walls)
        .gravity(Vec3::new(0.0, 0.0, -s.gravity.g))
        .skin(s.neighbour.skin)
        .time_step(first_dt)
        .spatial_sort_interval(s.neighbour.sort_every)
        .energy_ledger(s.output.energy_ledger)
        .build()
        .map_err(|e| ScenarioError::Inconsistent { source_name: source.into(), message: e.to_string() })?;
    let u_b = motion.peak_velocity();
    Ok(Built {
        simulation,
        contact_time,
        velocity_scale: if u_b > 0.0 { u_b } else { 1.0 },
        base: 0,
        lid: 1,
        wall_names: walls_names,
        stages,
        model_name,
        stiffness_ratio,
    })
}

/// The engine's boundary of a loaded `[[walls]]` entry with its law.
fn scene_wall<M: ContactModel>(
    spec: &WallSpec,
    motion: WallMotion,
    law: WallLaw<M>,
) -> Result<SceneWall<M>, dem_core::ShapeError> {
    let name = spec.name.clone();
    Ok(match &spec.kind {
        WallKind::Plane => AnyWall::Plane(Plane::new(
            name,
            Vec3::from(spec.point.unwrap_or_default()),
            Vec3::from(spec.normal.unwrap_or_default()),
            motion,
            law,
        )?),
        WallKind::Cylinder => AnyWall::Cylinder(Cylinder::new(
            name,
            Vec3::from(spec.center.unwrap_or_default()),
            spec.radius.unwrap_or(f64::NAN),
            motion,
            law,
        )?),
        WallKind::Mesh => match &spec.built_mesh {
            Some(mesh) => AnyWall::Mesh(MeshWall { name, mesh: mesh.0.clone(), motion, law }),
            None => {
                return Err(dem_core::ShapeError::OutOfRange {
                    name: "file",
                    value: f64::NAN,
                    allowed: "a mesh read when the scenario is loaded",
                });
            }
        },
        WallKind::Registered(_) => match &spec.built_shape {
            Some(shape) => AnyWall::Shape(ShapeWall { name, shape: shape.0.clone(), motion, law }),
            None => {
                return Err(dem_core::ShapeError::OutOfRange {
                    name: "parameters",
                    value: f64::NAN,
                    allowed: "a shape built when the scenario is loaded",
                });
            }
        },
    })
}
